//! Ray casting against the scene.
//!
//! The surface grid is a heightfield whose cell centres are the vertices of a triangulated
//! surface: two triangles per quad of four neighbouring centres, split along the
//! `(i, j)`–`(i+1, j+1)` diagonal where `i + j` is even and along the `(i+1, j)`–`(i, j+1)`
//! one where it is odd ([`quad_split`]). One diagonal everywhere would make the surface
//! anisotropic at the cell scale: for independent vertex heights the slope variance of a
//! piecewise-planar surface is σ²/c² along that diagonal, 2σ²/c² along the grid axes and
//! 3σ²/c² along the other diagonal, so a camera whose image rows lie along one diagonal
//! reads a micro-texture some 38 % rougher in RΔq than one whose rows lie along the other
//! (RMS slopes at 0.86 mm steps, the Helios2 pixel at 0.4 m: 0.31 against 0.23). A real
//! isotropic surface looks the same from any azimuth; alternating the split makes the
//! slope variance along both diagonals that of the axes (test
//! `micro_slopes_do_not_depend_on_direction`).
//!
//! [`HeightfieldIndex`] traverses it with a two-level 2D DDA (Amanatides & Woo 1987): over
//! 8 x 8-quad tiles whose maximum height lets a ray skip a whole tile while it passes above
//! it, then over the quads of the tiles it may hit. A ray is first clipped to the grid's
//! bounding box, heights included, so near-vertical rays from a camera above the mould visit
//! only a few tiles.
//!
//! Primitives are intersected analytically (rectangle, box, sphere, capsule) or with
//! parry3d-f64's BVH (triangle meshes).

use nalgebra::{Point3, Vector3};
use parry3d_f64::query::RayCast;
use rayon::prelude::*;

use super::scene::{Hit, Scene, SceneObject, Shape};
use crate::surface::SurfaceGrid;

/// Quads per tile side of the heightfield index.
const TILE: usize = 8;

/// Geometric tolerance of the heightfield traversal, metres.
const SLACK_M: f64 = 1e-9;

/// A ray with a unit direction, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: Point3<f64>,
    /// Unit direction.
    pub dir: Vector3<f64>,
}

/// Ray-casting index of a [`SurfaceGrid`]: per-tile maximum heights.
#[derive(Debug, Clone)]
pub struct HeightfieldIndex<'g> {
    grid: &'g SurfaceGrid,
    tiles_x: usize,
    tiles_y: usize,
    tile_max: Vec<f32>,
    z_min: f64,
    z_max: f64,
}

impl SurfaceGrid {
    /// Builds the ray-casting index of this grid (one pass over the heights).
    pub fn ray_index(&self) -> HeightfieldIndex<'_> {
        HeightfieldIndex::new(self)
    }
}

impl<'g> HeightfieldIndex<'g> {
    fn new(grid: &'g SurfaceGrid) -> Self {
        let quads_x = grid.nx.saturating_sub(1);
        let quads_y = grid.ny.saturating_sub(1);
        let tiles_x = quads_x.div_ceil(TILE);
        let tiles_y = quads_y.div_ceil(TILE);
        // A tile's maximum covers its quads' vertices, both boundary rows and columns.
        let tile_max: Vec<f32> = (0..tiles_x * tiles_y)
            .into_par_iter()
            .map(|t| {
                let (x0, y0) = ((t % tiles_x) * TILE, (t / tiles_x) * TILE);
                let (x1, y1) = ((x0 + TILE).min(grid.nx - 1), (y0 + TILE).min(grid.ny - 1));
                (y0..=y1)
                    .flat_map(|iy| grid.height_m[iy * grid.nx + x0..=iy * grid.nx + x1].iter())
                    .fold(f32::NEG_INFINITY, |m, &h| m.max(h))
            })
            .collect();
        let (lo, hi) = grid
            .height_m
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &h| (lo.min(h), hi.max(h)));
        Self {
            grid,
            tiles_x,
            tiles_y,
            tile_max,
            z_min: f64::from(lo),
            z_max: f64::from(hi),
        }
    }

    /// The indexed grid.
    pub fn grid(&self) -> &'g SurfaceGrid {
        self.grid
    }

    /// The first hit of `ray` on the surface with range in `(0, t_max)`.
    pub fn cast(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let g = self.grid;
        if self.tiles_x == 0 || self.tiles_y == 0 {
            return None;
        }
        let c = g.cell_m;
        // Local metric frame: origin at cell (0, 0) at height 0.
        let o = ray.origin.coords - g.origin_m;
        let d = ray.dir;
        // A nanometre of slack keeps rays that graze a flat grid from being lost to rounding.
        let hi = [(g.nx - 1) as f64 * c + SLACK_M, (g.ny - 1) as f64 * c + SLACK_M, self.z_max + SLACK_M];
        let lo = [-SLACK_M, -SLACK_M, self.z_min - SLACK_M];
        let (mut t0, mut t1) = (1e-9_f64, t_max);
        for k in 0..3 {
            if d[k].abs() < 1e-15 {
                if o[k] < lo[k] || o[k] > hi[k] {
                    return None;
                }
            } else {
                let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        if t0 > t1 {
            return None;
        }
        let tile_m = TILE as f64 * c;
        let hit = dda(&o, &d, tile_m, t0, t1, [self.tiles_x, self.tiles_y], |tx, ty, ta, tb| {
            let z_low = (o.z + d.z * ta).min(o.z + d.z * tb);
            if z_low > f64::from(self.tile_max[ty * self.tiles_x + tx]) + SLACK_M {
                return None;
            }
            let start = [tx * TILE, ty * TILE];
            let size = [
                TILE.min(g.nx - 1 - start[0]),
                TILE.min(g.ny - 1 - start[1]),
            ];
            let oq = o - Vector3::new(start[0] as f64 * c, start[1] as f64 * c, 0.0);
            dda(&oq, &d, c, ta, tb, size, |qx, qy, qa, qb| {
                self.quad_hit(&o, &d, start[0] + qx, start[1] + qy, qa, qb)
            })
        })?;
        let (t, i, j, k) = hit;
        Some(self.triangle_hit(ray, t, i, j, k))
    }

    /// The hit of `ray` at range `t` on triangle `k` of quad `(i, j)` ([`quad_split`]):
    /// point, the triangle's normal facing the ray, and the nearest cell's id and optical
    /// state.
    pub(crate) fn triangle_hit(&self, ray: &Ray, t: f64, i: usize, j: usize, k: usize) -> Hit {
        let g = self.grid;
        let point_world = ray.origin + ray.dir * t;
        let fu = (point_world.x - g.origin_m.x) / g.cell_m - i as f64;
        let fv = (point_world.y - g.origin_m.y) / g.cell_m - j as f64;
        let ix = if fu < 0.5 { i } else { i + 1 };
        let iy = if fv < 0.5 { j } else { j + 1 };
        let id = iy * g.nx + ix;
        let mut normal = self.triangle_normal(i, j, k).normalize();
        if normal.dot(&ray.dir) > 0.0 {
            normal = -normal;
        }
        Hit {
            range_m: t,
            point_world,
            normal_world: normal,
            cell_id: u32::try_from(id).unwrap_or(u32::MAX),
            albedo: g.albedo[id],
            water_film: g.water_film[id],
        }
    }

    /// Unnormalised upward normal of triangle `k` of quad `(i, j)` ([`quad_split`]).
    fn triangle_normal(&self, i: usize, j: usize, k: usize) -> Vector3<f64> {
        let g = self.grid;
        let h = |x: usize, y: usize| f64::from(g.height_m[y * g.nx + x]);
        let c = g.cell_m;
        match (quad_split(i, j), k) {
            (QuadSplit::Main, 0) => Vector3::new(-(h(i + 1, j) - h(i, j)) * c, (h(i + 1, j) - h(i + 1, j + 1)) * c, c * c),
            (QuadSplit::Main, _) => Vector3::new((h(i, j + 1) - h(i + 1, j + 1)) * c, -(h(i, j + 1) - h(i, j)) * c, c * c),
            (QuadSplit::Anti, 0) => Vector3::new(-(h(i + 1, j) - h(i, j)) * c, -(h(i, j + 1) - h(i, j)) * c, c * c),
            (QuadSplit::Anti, _) => Vector3::new((h(i, j + 1) - h(i + 1, j + 1)) * c, -(h(i + 1, j + 1) - h(i + 1, j)) * c, c * c),
        }
    }

    /// Lowest and highest surface height above the grid origin, metres.
    pub(crate) fn height_range_m(&self) -> (f64, f64) {
        (self.z_min, self.z_max)
    }

    /// Intersects the two triangles of quad `(i, j)` for `t` in `[ta, tb]` (with a small
    /// tolerance); returns `(t, i, j, triangle)` of the nearer hit.
    fn quad_hit(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
        i: usize,
        j: usize,
        ta: f64,
        tb: f64,
    ) -> Option<(f64, usize, usize, usize)> {
        let g = self.grid;
        let h = |x: usize, y: usize| f64::from(g.height_m[y * g.nx + x]);
        let (h00, h10, h01, h11) = (h(i, j), h(i + 1, j), h(i, j + 1), h(i + 1, j + 1));
        let z_low = (o.z + d.z * ta).min(o.z + d.z * tb);
        if z_low > h00.max(h10).max(h01).max(h11) + SLACK_M {
            return None;
        }
        let c = g.cell_m;
        let split = quad_split(i, j);
        // A vertex of both triangles: p00 on the main diagonal's split, p10 on the other.
        let shared = match split {
            QuadSplit::Main => Vector3::new(i as f64 * c, j as f64 * c, h00),
            QuadSplit::Anti => Vector3::new((i + 1) as f64 * c, j as f64 * c, h10),
        };
        let eps = 1e-9 * (1.0 + tb);
        let mut best: Option<(f64, usize)> = None;
        for k in 0..2 {
            let n = self.triangle_normal(i, j, k);
            let denom = n.dot(d);
            if denom.abs() < 1e-18 {
                continue;
            }
            let t = n.dot(&(shared - o)) / denom;
            if t < ta - eps || t > tb + eps || t <= 0.0 {
                continue;
            }
            let q = o + d * t;
            let fu = q.x / c - i as f64;
            let fv = q.y / c - j as f64;
            let tol = 1e-9;
            let inside = fu >= -tol && fv >= -tol && fu <= 1.0 + tol && fv <= 1.0 + tol;
            let in_tri = match (split, k) {
                (QuadSplit::Main, 0) => fu >= fv - tol,
                (QuadSplit::Main, _) => fv >= fu - tol,
                (QuadSplit::Anti, 0) => fu + fv <= 1.0 + tol,
                (QuadSplit::Anti, _) => fu + fv >= 1.0 - tol,
            };
            if inside && in_tri && best.is_none_or(|b| t < b.0) {
                best = Some((t, k));
            }
        }
        best.map(|(t, k)| (t, i, j, k))
    }
}

/// Which diagonal splits a quad of the surface grid into its two triangles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum QuadSplit {
    /// Along `(i, j)`–`(i+1, j+1)`: triangle 0 is `p00 p10 p11`, triangle 1 `p00 p11 p01`.
    Main,
    /// Along `(i+1, j)`–`(i, j+1)`: triangle 0 is `p00 p10 p01`, triangle 1 `p10 p11 p01`.
    Anti,
}

/// The split of quad `(i, j)`: alternating in a checkerboard, so that neither diagonal is a
/// preferred direction of the surface (module docs).
pub(crate) fn quad_split(i: usize, j: usize) -> QuadSplit {
    if (i + j).is_multiple_of(2) { QuadSplit::Main } else { QuadSplit::Anti }
}

/// 2D DDA over square cells of side `cell` in the xy plane of the local frame whose cell
/// `(0, 0)` starts at the origin, for ray parameter `t` in `[t0, t1]`, over `count` cells;
/// calls `visit(ix, iy, ta, tb)` front to back until it returns `Some`.
fn dda<R>(
    o: &Vector3<f64>,
    d: &Vector3<f64>,
    cell: f64,
    t0: f64,
    t1: f64,
    count: [usize; 2],
    mut visit: impl FnMut(usize, usize, f64, f64) -> Option<R>,
) -> Option<R> {
    let start = o + d * t0;
    let mut idx = [0i64; 2];
    let mut step = [0i64; 2];
    let mut t_next = [f64::INFINITY; 2];
    let mut t_delta = [f64::INFINITY; 2];
    for k in 0..2 {
        let last = count[k] as i64 - 1;
        idx[k] = ((start[k] / cell).floor() as i64).clamp(0, last);
        if d[k] > 1e-15 {
            step[k] = 1;
            t_next[k] = ((idx[k] + 1) as f64 * cell - o[k]) / d[k];
            t_delta[k] = cell / d[k];
        } else if d[k] < -1e-15 {
            step[k] = -1;
            t_next[k] = (idx[k] as f64 * cell - o[k]) / d[k];
            t_delta[k] = -cell / d[k];
        }
    }
    let mut ta = t0;
    loop {
        let k = if t_next[0] < t_next[1] { 0 } else { 1 };
        let tb = t_next[k].min(t1);
        if let Some(r) = visit(idx[0] as usize, idx[1] as usize, ta, tb) {
            return Some(r);
        }
        if t_next[k] >= t1 {
            return None;
        }
        idx[k] += step[k];
        if idx[k] < 0 || idx[k] >= count[k] as i64 {
            return None;
        }
        ta = t_next[k];
        t_next[k] += t_delta[k];
    }
}

impl SceneObject {
    /// The first hit of `ray` on this primitive with range in `(0, t_max)`.
    pub fn cast(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let (t, normal) = self.shape.cast(ray, t_max)?;
        let normal = if normal.dot(&ray.dir) > 0.0 { -normal } else { normal };
        let point_world = ray.origin + ray.dir * t;
        let albedo = match &self.shape {
            Shape::Checkerboard {
                world_from_local,
                square_m,
                dark_albedo,
                ..
            } => {
                let p = world_from_local.inverse_transform_point(&point_world);
                let parity = ((p.x / square_m).floor() + (p.y / square_m).floor()).rem_euclid(2.0);
                if parity < 0.5 { *dark_albedo } else { self.material.albedo }
            }
            _ => self.material.albedo,
        };
        Some(Hit {
            range_m: t,
            point_world,
            normal_world: normal,
            cell_id: u32::MAX,
            albedo,
            water_film: self.material.water_film,
        })
    }
}

impl Shape {
    /// Range and unit outward normal of the first hit of `ray` in `(0, t_max)`.
    pub fn cast(&self, ray: &Ray, t_max: f64) -> Option<(f64, Vector3<f64>)> {
        let hit = match self {
            Self::Rectangle {
                world_from_local,
                half_extents_m,
            }
            | Self::Checkerboard {
                world_from_local,
                half_extents_m,
                ..
            } => {
                let o = world_from_local.inverse_transform_point(&ray.origin);
                let d = world_from_local.inverse_transform_vector(&ray.dir);
                if d.z.abs() < 1e-15 {
                    return None;
                }
                let t = -o.z / d.z;
                let p = o + d * t;
                (p.x.abs() <= half_extents_m[0] && p.y.abs() <= half_extents_m[1])
                    .then(|| (t, world_from_local.rotation * Vector3::z()))
            }
            Self::Cuboid {
                world_from_local,
                half_extents_m,
            } => {
                let o = world_from_local.inverse_transform_point(&ray.origin);
                let d = world_from_local.inverse_transform_vector(&ray.dir);
                let (t, n) = slab(&o.coords, &d, half_extents_m)?;
                Some((t, world_from_local.rotation * n))
            }
            Self::Sphere { centre_m, radius_m } => {
                let t = sphere(&(ray.origin - centre_m), &ray.dir, *radius_m)?;
                Some((t, (ray.origin + ray.dir * t - centre_m) / *radius_m))
            }
            Self::Capsule { a_m, b_m, radius_m } => capsule(ray, a_m, b_m, *radius_m),
            Self::Mesh(mesh) => {
                let v = |p: Vector3<f64>| parry3d_f64::math::Vector::new(p.x, p.y, p.z);
                let r = parry3d_f64::query::Ray::new(v(ray.origin.coords), v(ray.dir));
                let hit = mesh.mesh.cast_local_ray_and_get_normal(&r, t_max, false)?;
                let n = Vector3::new(hit.normal.x, hit.normal.y, hit.normal.z);
                Some((hit.time_of_impact, n.normalize()))
            }
        }?;
        (hit.0 > 1e-9 && hit.0 < t_max).then_some(hit)
    }
}

/// Entry (or, from inside, exit) of a ray into the box `|p_k| ≤ h_k`.
fn slab(o: &Vector3<f64>, d: &Vector3<f64>, h: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut n_in, mut n_out) = (Vector3::zeros(), Vector3::zeros());
    for k in 0..3 {
        if d[k].abs() < 1e-15 {
            if o[k].abs() > h[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((-h[k] - o[k]) / d[k], (h[k] - o[k]) / d[k]);
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        let mut axis = Vector3::zeros();
        axis[k] = -d[k].signum();
        if near > t_in {
            t_in = near;
            n_in = axis;
        }
        if far < t_out {
            t_out = far;
            n_out = -axis;
        }
    }
    if t_in > t_out || t_out <= 0.0 {
        None
    } else if t_in > 0.0 {
        Some((t_in, n_in))
    } else {
        Some((t_out, n_out))
    }
}

/// First positive root of `|o + t d|² = r²` (`d` unit).
fn sphere(o: &Vector3<f64>, d: &Vector3<f64>, r: f64) -> Option<f64> {
    let b = o.dot(d);
    let c = o.norm_squared() - r * r;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    [-b - s, -b + s].into_iter().find(|&t| t > 1e-9)
}

/// First hit on a capsule: the nearest of its cylinder body and its two end spheres (the
/// first entry into a union of convex parts is the nearest first entry).
fn capsule(ray: &Ray, a: &Point3<f64>, b: &Point3<f64>, r: f64) -> Option<(f64, Vector3<f64>)> {
    let axis = b - a;
    let len2 = axis.norm_squared();
    let closest_on_axis = |p: &Point3<f64>| {
        let s = if len2 > 0.0 { ((p - a).dot(&axis) / len2).clamp(0.0, 1.0) } else { 0.0 };
        a + axis * s
    };
    let mut best: Option<f64> = None;
    let mut consider = |t: Option<f64>| {
        if let Some(t) = t
            && best.is_none_or(|b| t < b)
        {
            best = Some(t);
        }
    };
    consider(sphere(&(ray.origin - a), &ray.dir, r));
    consider(sphere(&(ray.origin - b), &ray.dir, r));
    if len2 > 0.0 {
        // Infinite cylinder in coordinates perpendicular to the axis.
        let u = axis / len2.sqrt();
        let oa = ray.origin - a;
        let d_perp = ray.dir - u * ray.dir.dot(&u);
        let o_perp = oa - u * oa.dot(&u);
        let qa = d_perp.norm_squared();
        if qa > 1e-15 {
            let qb = o_perp.dot(&d_perp);
            let qc = o_perp.norm_squared() - r * r;
            let disc = qb * qb - qa * qc;
            if disc >= 0.0 {
                let s = disc.sqrt();
                let t = [(-qb - s) / qa, (-qb + s) / qa].into_iter().find(|&t| {
                    let y = (oa + ray.dir * t).dot(&u);
                    t > 1e-9 && y >= 0.0 && y * y <= len2
                });
                consider(t);
            }
        }
    }
    let t = best?;
    let p = ray.origin + ray.dir * t;
    Some((t, (p - closest_on_axis(&p)) / r))
}

impl Scene<'_> {
    /// The nearest hit of `ray` on the surface grid or any primitive, range in `(0, t_max)`.
    pub fn cast(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let surface = self.surface.as_ref().and_then(|s| s.cast(ray, t_max));
        self.cast_objects(ray, surface, t_max)
    }

    /// The nearest of `nearest` (a hit found otherwise, e.g. on the surface grid) and the
    /// primitives' hits of `ray`, range in `(0, t_max)`.
    pub(crate) fn cast_objects(&self, ray: &Ray, nearest: Option<Hit>, t_max: f64) -> Option<Hit> {
        let mut best = nearest;
        for (object, bound) in self.objects.iter().zip(&self.bounds) {
            let limit = best.map_or(t_max, |h| h.range_m);
            if bound.excludes(&ray.origin, &ray.dir, limit) {
                continue;
            }
            if let Some(h) = object.cast(ray, limit) {
                best = Some(h);
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tof::scene::Material;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use rand::RngExt;
    use std::sync::Arc;

    fn ray(o: [f64; 3], d: [f64; 3]) -> Ray {
        Ray {
            origin: Point3::from(o),
            dir: Vector3::from(d).normalize(),
        }
    }

    /// A grid whose height is the plane `z = a x + b y + c` (the triangulation is exact).
    fn tilted(nx: usize, ny: usize, cell: f64, a: f64, b: f64, c: f64) -> SurfaceGrid {
        let heights = (0..ny)
            .flat_map(|iy| (0..nx).map(move |ix| (a * ix as f64 * cell + b * iy as f64 * cell + c) as f32))
            .collect();
        SurfaceGrid::new(
            Vector3::new(0.5, -0.2, 0.1),
            cell,
            nx,
            ny,
            heights,
            vec![0.5; nx * ny],
            vec![0.0; nx * ny],
        )
        .expect("grid")
    }

    /// Slopes of the cast surface between points 0.86 mm apart (the Helios2 pixel at 0.4 m)
    /// along a direction, over a grid of independent vertex heights: with the alternating
    /// split they are the same along the axes and both diagonals (with one split they were
    /// 0.23 along it, 0.29 along the axes and 0.31 along the other diagonal).
    #[test]
    fn micro_slopes_do_not_depend_on_direction() {
        let (n, cell, step) = (400usize, 0.001, 0.00086);
        // Heights uniform in ±0.5 mm, independent from vertex to vertex.
        let mut rng = crate::rng::component_rng(7, "micro-slopes");
        let heights: Vec<f32> = (0..n * n).map(|_| (rng.random::<f32>() - 0.5) * 1e-3).collect();
        let g = SurfaceGrid::new(Vector3::zeros(), cell, n, n, heights, vec![0.5; n * n], vec![0.0; n * n]).expect("grid");
        let idx = g.ray_index();
        let rms_slope = |deg: f64| {
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            let (mut sum, mut count) = (0.0, 0usize);
            // 150 parallel lines over the middle 0.2 m, each shifted by a further 0.37 mm so
            // that they cross the cells at every sub-cell offset, not at one.
            for line in 0..150 {
                let across = -0.1 + 0.2 * f64::from(line) / 150.0 + 0.000_37 * f64::from(line);
                let mut previous: Option<f64> = None;
                for k in 0..230 {
                    let along = -0.1 + step * f64::from(k);
                    let (x, y) = (0.2 + c * along - s * across, 0.2 + s * along + c * across);
                    let z = idx.cast(&ray([x, y, 0.5], [0.0, 0.0, -1.0]), 10.0).map(|h| h.point_world.z);
                    if let (Some(a), Some(b)) = (previous, z) {
                        sum += ((b - a) / step).powi(2);
                        count += 1;
                    }
                    previous = z;
                }
            }
            (sum / count as f64).sqrt()
        };
        let slopes: Vec<f64> = [0.0, 45.0, 90.0, 135.0].into_iter().map(rms_slope).collect();
        let (lo, hi) = slopes.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        // 1.01 apart with the alternating split, 1.38 with one diagonal for every quad.
        assert!(hi / lo < 1.04, "RMS slopes along 0°, 45°, 90°, 135°: {slopes:?}");
    }

    #[test]
    fn heightfield_hits_a_tilted_plane_exactly() {
        let g = tilted(301, 201, 0.002, 0.2, -0.1, 0.03);
        let idx = g.ray_index();
        let plane_z = |x: f64, y: f64| 0.1 + 0.2 * (x - 0.5) - 0.1 * (y + 0.2) + 0.03;
        let mut n_hits = 0;
        for k in 0..200 {
            let (x, y) = (0.52 + 0.0027 * k as f64, -0.18 + 0.0019 * k as f64);
            let dir = [0.3 * (k as f64 * 0.1).sin(), 0.2 * (k as f64 * 0.07).cos(), -1.0];
            let r = ray([x, y, 0.6], dir);
            if let Some(h) = idx.cast(&r, 10.0) {
                n_hits += 1;
                let p = h.point_world;
                assert!((p.z - plane_z(p.x, p.y)).abs() < 1e-7, "off plane at {p}");
                let n = Vector3::new(-0.2, 0.1, 1.0).normalize();
                assert!((h.normal_world - n).norm() < 1e-4);
                let (ix, iy) = ((h.cell_id as usize) % g.nx, (h.cell_id as usize) / g.nx);
                let c = g.cell_centre_world(ix, iy);
                assert!((c.x - p.x).abs() <= 0.001 + 1e-9 && (c.y - p.y).abs() <= 0.001 + 1e-9);
            }
        }
        assert!(n_hits > 150, "{n_hits}");
    }

    #[test]
    fn heightfield_finds_the_first_of_two_crossings_and_skips_tiles() {
        // A ridge: a grazing ray must stop at its near face, not the far one.
        let (nx, ny, cell) = (200, 40, 0.001);
        let heights = (0..ny)
            .flat_map(|_| (0..nx).map(|ix| if (90..110).contains(&ix) { 0.01 } else { 0.0 }))
            .collect();
        let g = SurfaceGrid::new(Vector3::zeros(), cell, nx, ny, heights, vec![0.5; nx * ny], vec![0.0; nx * ny])
            .expect("grid");
        let idx = g.ray_index();
        let r = ray([0.0, 0.02, 0.005], [1.0, 0.0, 0.0]);
        let h = idx.cast(&r, 1.0).expect("hits the ridge");
        assert!((h.point_world.x - 0.0895).abs() < 1e-6, "{}", h.point_world);
        assert!(h.normal_world.x < -0.9);
        // Above the ridge: no hit.
        assert!(idx.cast(&ray([0.0, 0.02, 0.011], [1.0, 0.0, 0.0]), 1.0).is_none());
        // Vertical rays.
        let down = idx.cast(&ray([0.1, 0.02, 0.5], [0.0, 0.0, -1.0]), 1.0).expect("hit");
        assert!((down.range_m - 0.49).abs() < 1e-9);
        let off = idx.cast(&ray([0.3, 0.02, 0.5], [0.0, 0.0, -1.0]), 1.0);
        assert!(off.is_none());
    }

    #[test]
    fn primitives_return_range_and_normal() {
        let m = Material::matte(0.5).expect("material");
        let sphere = SceneObject {
            shape: Shape::Sphere {
                centre_m: Point3::new(0.0, 0.0, 1.0),
                radius_m: 0.1,
            },
            material: m,
        };
        let h = sphere.cast(&ray([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), 10.0).expect("hit");
        assert!((h.range_m - 0.9).abs() < 1e-12 && (h.normal_world.z + 1.0).abs() < 1e-12);
        assert_eq!(h.cell_id, u32::MAX);

        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 2.0),
            UnitQuaternion::from_euler_angles(0.3, 0.0, 0.0),
        );
        let rect = Shape::Rectangle {
            world_from_local: pose,
            half_extents_m: [0.5, 0.5],
        };
        let (t, n) = rect.cast(&ray([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), 10.0).expect("hit");
        assert!((t - 2.0).abs() < 1e-12 && (n.norm() - 1.0).abs() < 1e-12);
        assert!(rect.cast(&ray([2.0, 0.0, 0.0], [0.0, 0.0, 1.0]), 10.0).is_none());

        let board = SceneObject {
            shape: Shape::Checkerboard {
                world_from_local: pose,
                half_extents_m: [0.5, 0.5],
                square_m: 0.016,
                dark_albedo: 0.1,
            },
            material: Material::matte(0.8).expect("material"),
        };
        // Local (x, y) of a hit: the ray along world z through (x, y cos 0.3) meets the
        // board (rotated 0.3 rad about x) at local (x, y).
        let albedo_at = |x: f64, y: f64| {
            let h = board.cast(&ray([x, y * 0.3f64.cos(), 0.0], [0.0, 0.0, 1.0]), 10.0).expect("board hit");
            assert!((h.normal_world.norm() - 1.0).abs() < 1e-12);
            h.albedo
        };
        // Square (0, 0) dark, its neighbours bright, the diagonal one dark again; negative
        // indices follow the same parity.
        assert_eq!(albedo_at(0.008, 0.008), 0.1);
        assert_eq!(albedo_at(0.024, 0.008), 0.8);
        assert_eq!(albedo_at(0.008, 0.024), 0.8);
        assert_eq!(albedo_at(0.024, 0.024), 0.1);
        assert_eq!(albedo_at(-0.008, 0.008), 0.8);
        assert_eq!(albedo_at(-0.008, -0.008), 0.1);
        assert!(board.cast(&ray([0.6, 0.0, 0.0], [0.0, 0.0, 1.0]), 10.0).is_none());

        let cuboid = Shape::Cuboid {
            world_from_local: Isometry3::translation(0.0, 0.0, 1.0),
            half_extents_m: Vector3::new(0.1, 0.2, 0.3),
        };
        let (t, n) = cuboid.cast(&ray([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), 10.0).expect("hit");
        assert!((t - 0.7).abs() < 1e-12 && (n.z + 1.0).abs() < 1e-12);

        let capsule = Shape::Capsule {
            a_m: Point3::new(-0.5, 0.0, 1.0),
            b_m: Point3::new(0.5, 0.0, 1.0),
            radius_m: 0.05,
        };
        let (t, n) = capsule.cast(&ray([0.2, 0.0, 0.0], [0.0, 0.0, 1.0]), 10.0).expect("body");
        assert!((t - 0.95).abs() < 1e-12 && (n.z + 1.0).abs() < 1e-12);
        let (t, _) = capsule.cast(&ray([-2.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 10.0).expect("cap");
        assert!((t - 1.45).abs() < 1e-12);

        let mesh = crate::tof::scene::TriangleMesh::new(
            "quad",
            &[
                Point3::new(-1.0, -1.0, 3.0),
                Point3::new(1.0, -1.0, 3.0),
                Point3::new(1.0, 1.0, 3.0),
                Point3::new(-1.0, 1.0, 3.0),
            ],
            &[[0, 1, 2], [0, 2, 3]],
        )
        .expect("mesh");
        let (t, n) = Shape::Mesh(Arc::new(mesh))
            .cast(&ray([0.1, 0.2, 0.0], [0.0, 0.0, 1.0]), 10.0)
            .expect("mesh hit");
        assert!((t - 3.0).abs() < 1e-9 && n.z.abs() > 0.999);
    }

    #[test]
    fn bounding_spheres_never_hide_a_hit() {
        // Every kind of primitive, some overlapping, cast from inside and outside them with
        // range limits that cut some hits: the scene's answer (bounds first) must be the
        // exact tests' answer for every ray.
        let m = Material::matte(0.5).expect("material");
        let tilt = UnitQuaternion::from_euler_angles(0.4, -0.2, 0.9);
        let mesh = crate::tof::scene::TriangleMesh::new(
            "wedge",
            &[Point3::new(0.3, -0.3, 0.9), Point3::new(0.6, -0.3, 1.1), Point3::new(0.45, 0.0, 1.0)],
            &[[0, 1, 2]],
        )
        .expect("mesh");
        let shapes = [
            Shape::Sphere { centre_m: Point3::new(0.0, 0.0, 1.0), radius_m: 0.1 },
            Shape::Rectangle { world_from_local: Isometry3::from_parts(Translation3::new(0.1, 0.2, 1.3), tilt), half_extents_m: [0.3, 0.1] },
            Shape::Checkerboard {
                world_from_local: Isometry3::from_parts(Translation3::new(-0.2, 0.0, 1.5), tilt.inverse()),
                half_extents_m: [0.2, 0.4],
                square_m: 0.02,
                dark_albedo: 0.1,
            },
            Shape::Cuboid { world_from_local: Isometry3::from_parts(Translation3::new(0.05, -0.1, 1.05), tilt), half_extents_m: Vector3::new(0.02, 0.03, 0.2) },
            Shape::Capsule { a_m: Point3::new(-0.4, -0.2, 0.8), b_m: Point3::new(0.2, 0.3, 1.2), radius_m: 0.04 },
            Shape::Mesh(Arc::new(mesh)),
        ];
        let mut scene = Scene::new();
        let objects: Vec<SceneObject> = shapes.into_iter().map(|shape| SceneObject { shape, material: m }).collect();
        scene.extend(objects.iter().cloned()).expect("valid shapes");
        let exact = |r: &Ray, t_max: f64| {
            objects.iter().fold(None::<Hit>, |best, o| o.cast(r, best.map_or(t_max, |h| h.range_m)).or(best))
        };
        let mut hits = 0;
        for k in 0..20_000 {
            let f = k as f64;
            // Origins in front of the objects and inside some of them (the sphere's centre,
            // the cuboid's), directions over a wide cone.
            let origin = match k % 4 {
                0 => [0.0, 0.0, 1.0],
                1 => [0.05, -0.1, 1.05],
                _ => [0.3 * (f * 0.37).sin(), 0.3 * (f * 0.11).cos(), 0.2 * (f * 0.05).sin()],
            };
            let dir = [0.6 * (f * 0.013).sin(), 0.6 * (f * 0.0071).cos(), if k % 7 == 0 { -1.0 } else { 1.0 }];
            let r = ray(origin, dir);
            let t_max = if k % 3 == 0 { 0.9 + 0.5 * (f * 0.003).sin() } else { 10.0 };
            let want = exact(&r, t_max);
            hits += usize::from(want.is_some());
            assert_eq!(scene.cast(&r, t_max), want, "ray {k}: {r:?}, t_max {t_max}");
        }
        assert!(hits > 5_000, "only {hits} rays hit anything");
    }

    #[test]
    fn scene_returns_the_nearest_surface() {
        let g = tilted(101, 101, 0.01, 0.0, 0.0, 0.0);
        let mut scene = Scene::with_surface(&g);
        scene
            .push(SceneObject {
                shape: Shape::Sphere {
                    centre_m: Point3::new(1.0, 0.3, 0.2),
                    radius_m: 0.05,
                },
                material: Material::matte(0.9).expect("material"),
            })
            .expect("valid sphere");
        let through = scene.cast(&ray([1.0, 0.3, 1.0], [0.0, 0.0, -1.0]), 10.0).expect("hit");
        assert!((through.range_m - 0.75).abs() < 1e-9 && through.albedo == 0.9);
        let beside = scene.cast(&ray([1.2, 0.3, 1.0], [0.0, 0.0, -1.0]), 10.0).expect("hit");
        assert!((beside.point_world.z - 0.1).abs() < 1e-9 && beside.cell_id != u32::MAX);
    }
}
