//! Whole-image fast path for the surface grid: instead of tracing every sub-ray through the
//! heightfield, the grid's triangles (the same triangulation as [`raycast`](super::raycast))
//! are projected through the camera's true lens and rasterised into the sub-ray sample grid
//! with a depth buffer; each covered sample then gets the exact intersection of *its own*
//! ray with the triangle's plane. The result is the same as ray casting (tested against
//! [`HeightfieldIndex::cast`]) at a fraction of the cost: a 1 mm grid seen from 0.4 m has
//! about 2.5 samples per triangle, so setting up a triangle is cheaper than traversing rays.
//!
//! Watertightness: vertices are projected once and shared by their triangles, edge
//! functions are evaluated in a canonical vertex order (so that a shared edge gives exactly
//! opposite values to its two triangles) and samples on an edge go to one side by a top-left
//! rule, so no sample falls between two triangles. Only the grid cells inside the camera's
//! frustum (cut by the slab of the grid's heights) are visited. Vertices behind the camera or
//! beyond the lens's calibrated field are dropped with their triangles (they cannot be in
//! the image).

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use super::camera::Intrinsics;
use super::raycast::{HeightfieldIndex, QuadSplit, Ray, quad_split};
use super::scene::{Hit, Scene};

/// A scene sampled along a camera's ray table: the surface grid rasterised once, the
/// primitives ray-cast per ray (they may occlude the grid).
pub(crate) struct SampledRays<'s, 'g> {
    scene: &'s Scene<'g>,
    world_from_camera: Isometry3<f64>,
    rays: &'s [[f32; 3]],
    surface: Option<Vec<Option<SurfaceSample>>>,
    max_range_m: f64,
}

impl<'s, 'g> SampledRays<'s, 'g> {
    /// Samples `scene` along `rays` (camera frame, `n x n` per pixel of `lens`).
    pub(crate) fn new(
        scene: &'s Scene<'g>,
        lens: &Intrinsics,
        world_from_camera: &Isometry3<f64>,
        n: usize,
        rays: &'s [[f32; 3]],
        max_range_m: f64,
    ) -> Self {
        let surface = scene
            .surface
            .as_ref()
            .map(|index| rasterize(index, lens, world_from_camera, n, rays));
        Self {
            scene,
            world_from_camera: *world_from_camera,
            rays,
            surface,
            max_range_m,
        }
    }

    /// The nearest hit of ray `i` and the ray's world direction.
    pub(crate) fn hit(&self, i: usize) -> (Option<Hit>, Vector3<f64>) {
        let d = self.rays[i];
        let dir = self.world_from_camera.rotation * Vector3::new(f64::from(d[0]), f64::from(d[1]), f64::from(d[2]));
        let ray = Ray {
            origin: nalgebra::Point3::from(self.world_from_camera.translation.vector),
            dir,
        };
        let surface = match (&self.surface, &self.scene.surface) {
            (Some(samples), Some(index)) => samples[i].map(|s| {
                index.triangle_hit(&ray, s.range_m, s.quad[0] as usize, s.quad[1] as usize, usize::from(s.triangle))
            }),
            _ => None,
        };
        (self.scene.cast_objects(&ray, surface, self.max_range_m), dir)
    }
}

/// A sample the surface grid covers: range along the sample's ray and triangle `k` of quad
/// `(i, j)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SurfaceSample {
    pub range_m: f64,
    pub quad: [u32; 2],
    pub triangle: u8,
}

#[derive(Debug, Clone, Copy)]
struct Vertex {
    /// Position in sample-grid coordinates (sample `(c, r)` sits at `(c, r)`).
    s: [f64; 2],
    /// Position in the camera optical frame.
    p: Vector3<f64>,
    valid: bool,
}

/// Rasterises the grid into the sample grid of `n x n` samples per pixel whose unit ray
/// directions (camera frame, per pixel then row-major within the pixel) are `rays`.
/// Returns one entry per ray, in the same order.
pub(crate) fn rasterize(
    index: &HeightfieldIndex<'_>,
    lens: &Intrinsics,
    world_from_camera: &Isometry3<f64>,
    n: usize,
    rays: &[[f32; 3]],
) -> Vec<Option<SurfaceSample>> {
    let (w, h) = (lens.width as usize, lens.height as usize);
    let mut out = vec![None; w * h * n * n];
    let g = index.grid();
    if g.nx < 2 || g.ny < 2 {
        return out;
    }
    let Some(([i0, i1], [j0, j1])) = visible_quads(index, world_from_camera, w, h, n, rays) else {
        return out;
    };
    let r2_max = field_limit_r2(lens);
    // Project the vertices of the visible quads.
    let (vw, vh) = (i1 - i0 + 2, j1 - j0 + 2);
    let camera_from_world = world_from_camera.inverse();
    let mut verts = vec![
        Vertex {
            s: [0.0; 2],
            p: Vector3::zeros(),
            valid: false,
        };
        vw * vh
    ];
    verts.par_chunks_mut(vw).enumerate().for_each(|(vj, row)| {
        for (vi, vertex) in row.iter_mut().enumerate() {
            let world = g.cell_centre_world(i0 + vi, j0 + vj);
            let p = camera_from_world * world;
            let (x, y) = (p.x / p.z, p.y / p.z);
            if !(p.z > 1e-6 && x * x + y * y <= r2_max) {
                continue;
            }
            let [xd, yd] = lens.distortion.distort(x, y);
            let (u, v) = (lens.fx * xd + lens.cx, lens.fy * yd + lens.cy);
            *vertex = Vertex {
                s: [(u + 0.5) * n as f64 - 0.5, (v + 0.5) * n as f64 - 0.5],
                p: p.coords,
                valid: true,
            };
        }
    });
    let n2 = n * n;
    // Macro-tiles of quads with the sample-row range of their vertices, so that each band
    // of image rows visits only the tiles that can reach it.
    const MACRO: usize = 16;
    let (mx, my) = ((vw - 1).div_ceil(MACRO), (vh - 1).div_ceil(MACRO));
    let macro_rows: Vec<(f64, f64)> = (0..mx * my)
        .into_par_iter()
        .map(|m| {
            let (ti, tj) = ((m % mx) * MACRO, (m / mx) * MACRO);
            let mut range = (f64::INFINITY, f64::NEG_INFINITY);
            for vj in tj..(tj + MACRO + 1).min(vh) {
                for v in &verts[vj * vw + ti..vj * vw + (ti + MACRO + 1).min(vw)] {
                    if v.valid {
                        range = (range.0.min(v.s[1]), range.1.max(v.s[1]));
                    }
                }
            }
            range
        })
        .collect();
    // Bands of pixel rows, each a contiguous chunk of the output, rasterised in parallel.
    let rows_per_band = h.div_ceil(4 * rayon::current_num_threads()).max(1);
    out.par_chunks_mut(rows_per_band * w * n2).enumerate().for_each(|(index, chunk)| {
        let sr0 = index * rows_per_band * n;
        let sr1 = sr0 + chunk.len() / (w * n);
        let mut band = Band {
            sr0,
            sr1,
            sw: w * n,
            depth: vec![f64::INFINITY; chunk.len()],
            // Offsets of a sample within the chunk: by sample column and by sample row.
            col_offset: (0..w * n).map(|sc| (sc / n) * n2 + sc % n).collect(),
            row_offset: (0..sr1 - sr0).map(|r| (r / n) * w * n2 + (r % n) * n).collect(),
            rays: &rays[index * rows_per_band * w * n2..][..chunk.len()],
            out: chunk,
        };
        for (m, &(row_lo, row_hi)) in macro_rows.iter().enumerate() {
            if row_hi < sr0 as f64 || row_lo > (sr1 - 1) as f64 {
                continue;
            }
            let (ti, tj) = ((m % mx) * MACRO, (m / mx) * MACRO);
            for qj in tj..(tj + MACRO).min(vh - 1) {
                for qi in ti..(ti + MACRO).min(vw - 1) {
                    let id = |di: usize, dj: usize| (qj + dj) * vw + qi + di;
                    let (a, b, c, d) = (id(0, 0), id(1, 0), id(0, 1), id(1, 1));
                    let quad = [(i0 + qi) as u32, (j0 + qj) as u32];
                    let triangles = match quad_split(quad[0] as usize, quad[1] as usize) {
                        QuadSplit::Main => [[a, b, d], [a, d, c]],
                        QuadSplit::Anti => [[a, b, c], [b, d, c]],
                    };
                    for (k, tri) in triangles.into_iter().enumerate() {
                        let v = [&verts[tri[0]], &verts[tri[1]], &verts[tri[2]]];
                        if v[0].valid && v[1].valid && v[2].valid {
                            band.triangle(v, tri, quad, k as u8);
                        }
                    }
                }
            }
        }
    });
    out
}

/// The samples of one band of pixel rows and their depth buffer.
struct Band<'a> {
    /// First and one-past-last sample row.
    sr0: usize,
    sr1: usize,
    /// Sample columns.
    sw: usize,
    depth: Vec<f64>,
    col_offset: Vec<usize>,
    row_offset: Vec<usize>,
    rays: &'a [[f32; 3]],
    out: &'a mut [Option<SurfaceSample>],
}

impl Band<'_> {
    /// Rasterises one triangle (vertices `v`, global vertex ids `ids`) into the band.
    fn triangle(&mut self, v: [&Vertex; 3], ids: [usize; 3], quad: [u32; 2], k: u8) {
        // Integer sample ranges (`ceil` of the minimum, `floor` of the maximum).
        let lo = |a: f64, b: f64, c: f64| ceil_i64(a.min(b).min(c));
        let hi = |a: f64, b: f64, c: f64| floor_i64(a.max(b).max(c));
        let y0 = lo(v[0].s[1], v[1].s[1], v[2].s[1]).max(self.sr0 as i64);
        let y1 = hi(v[0].s[1], v[1].s[1], v[2].s[1]).min(self.sr1 as i64 - 1);
        let x0 = lo(v[0].s[0], v[1].s[0], v[2].s[0]).max(0);
        let x1 = hi(v[0].s[0], v[1].s[0], v[2].s[0]).min(self.sw as i64 - 1);
        if y0 > y1 || x0 > x1 {
            return;
        }
        let area = edge(&v[0].s, &v[1].s, &v[2].s);
        if area == 0.0 {
            return;
        }
        let orient = area.signum();
        // Edges in canonical order (lower global vertex index first), so that a shared edge
        // gives its two triangles exactly opposite values; ties go to top-left edges.
        let mut ea = [[0.0f64; 2]; 3];
        let mut eb = [[0.0f64; 2]; 3];
        let mut es = [0.0f64; 3];
        let mut top_left = [false; 3];
        for (e, (e0, e1)) in [(0usize, 1usize), (1, 2), (2, 0)].into_iter().enumerate() {
            let (lo, hi, sign) = if ids[e0] < ids[e1] { (e0, e1, orient) } else { (e1, e0, -orient) };
            ea[e] = v[lo].s;
            eb[e] = v[hi].s;
            es[e] = sign;
            let dx = (v[e1].s[0] - v[e0].s[0]) * orient;
            let dy = (v[e1].s[1] - v[e0].s[1]) * orient;
            top_left[e] = dy < 0.0 || (dy == 0.0 && dx > 0.0);
        }
        let mut plane: Option<(Vector3<f64>, f64)> = None;
        for sr in y0 as usize..=y1 as usize {
            for sc in x0 as usize..=x1 as usize {
                let q = [sc as f64, sr as f64];
                let inside = (0..3).all(|e| {
                    let d = es[e] * edge(&ea[e], &eb[e], &q);
                    d > 0.0 || (d == 0.0 && top_left[e])
                });
                if !inside {
                    continue;
                }
                let (normal, offset) = *plane.get_or_insert_with(|| {
                    let normal = (v[1].p - v[0].p).cross(&(v[2].p - v[0].p));
                    (normal, normal.dot(&v[0].p))
                });
                let local = self.row_offset[sr - self.sr0] + self.col_offset[sc];
                let r = self.rays[local];
                let dir = Vector3::new(f64::from(r[0]), f64::from(r[1]), f64::from(r[2]));
                let denom = normal.dot(&dir);
                if denom == 0.0 {
                    continue;
                }
                let t = offset / denom;
                if t > 1e-9 && t < self.depth[local] {
                    self.depth[local] = t;
                    self.out[local] = Some(SurfaceSample {
                        range_m: t,
                        quad,
                        triangle: k,
                    });
                }
            }
        }
    }
}

/// `floor(x)` as an integer (saturating), without a libm call.
fn floor_i64(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x { i - 1 } else { i }
}

/// `ceil(x)` as an integer (saturating), without a libm call.
fn ceil_i64(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) < x { i + 1 } else { i }
}

/// Edge function: twice the signed area of `(a, b, p)`.
fn edge(a: &[f64; 2], b: &[f64; 2], p: &[f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// The range of quads `([i0, i1], [j0, j1])` (inclusive) that the camera can see: the
/// bounding box of the image border rays' intersections with the bottom and top planes of
/// the grid's height slab, plus two cells, or the whole grid when a border ray does not meet
/// both planes in front of the camera. `None` when the box misses the grid.
fn visible_quads(
    index: &HeightfieldIndex<'_>,
    world_from_camera: &Isometry3<f64>,
    w: usize,
    h: usize,
    n: usize,
    rays: &[[f32; 3]],
) -> Option<([usize; 2], [usize; 2])> {
    let g = index.grid();
    let (qx, qy) = (g.nx - 2, g.ny - 2);
    let whole = Some(([0, qx], [0, qy]));
    let (z_lo, z_hi) = index.height_range_m();
    let origin = world_from_camera.translation.vector;
    let n2 = n * n;
    let step = 8;
    let border = (0..w)
        .step_by(step)
        .chain([w - 1])
        .flat_map(|c| [(c, 0, 0), (c, h - 1, n2 - 1)])
        .chain((0..h).step_by(step).chain([h - 1]).flat_map(|r| [(0, r, 0), (w - 1, r, n2 - 1)]));
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (c, r, s) in border {
        let d = rays[(r * w + c) * n2 + s];
        let dir = world_from_camera.rotation * Vector3::new(f64::from(d[0]), f64::from(d[1]), f64::from(d[2]));
        for z in [z_lo, z_hi] {
            let t = (g.origin_m.z + z - origin.z) / dir.z;
            if !(t.is_finite() && t > 0.0) {
                return whole;
            }
            for k in 0..2 {
                let x = origin[k] + t * dir[k];
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
    }
    let to_quad = |x: f64, k: usize, last: usize, round: fn(f64) -> f64| -> f64 {
        (round((x - g.origin_m[k]) / g.cell_m)).clamp(-1.0, last as f64 + 1.0)
    };
    let (i0, i1) = (to_quad(lo[0], 0, qx, f64::floor) - 2.0, to_quad(hi[0], 0, qx, f64::ceil) + 2.0);
    let (j0, j1) = (to_quad(lo[1], 1, qy, f64::floor) - 2.0, to_quad(hi[1], 1, qy, f64::ceil) + 2.0);
    if i1 < 0.0 || j1 < 0.0 || i0 > qx as f64 || j0 > qy as f64 {
        return None;
    }
    let clamp = |v: f64, last: usize| v.clamp(0.0, last as f64) as usize;
    Some(([clamp(i0, qx), clamp(i1, qx)], [clamp(j0, qy), clamp(j1, qy)]))
}

/// Squared normalised radius beyond which vertices are dropped: 1.5 times the image corners'
/// (squared), or less where the lens polynomial stops being monotonic (it would fold far
/// points back into the image).
fn field_limit_r2(lens: &Intrinsics) -> f64 {
    let (w, h) = (f64::from(lens.width), f64::from(lens.height));
    let corner_r2 = [(0.0, 0.0), (w - 1.0, 0.0), (0.0, h - 1.0), (w - 1.0, h - 1.0)]
        .iter()
        .map(|&(u, v)| {
            let d = lens.ray_direction(u, v);
            d.x * d.x + d.y * d.y
        })
        .fold(0.0, f64::max);
    let limit = 1.5 * corner_r2;
    let k = &lens.distortion;
    let radius = |r: f64| {
        let r2 = r * r;
        r * (1.0 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3)))
    };
    let steps = 1000;
    let r_max = limit.sqrt();
    let mut prev = 0.0;
    for i in 1..=steps {
        let r = r_max * f64::from(i) / f64::from(steps);
        let now = radius(r);
        if now <= prev {
            return (r_max * f64::from(i - 1) / f64::from(steps)).powi(2);
        }
        prev = now;
    }
    limit
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::SurfaceGrid;
    use crate::tof::raycast::Ray;
    use crate::tof::rig::look_at;
    use crate::tof::{Camera, CameraConfig};
    use nalgebra::Point3;

    #[test]
    fn rasterisation_matches_ray_casting_on_a_rough_grid() {
        // A rough, partly self-occluding surface seen obliquely.
        let (nx, ny, cell) = (301, 301, 0.002);
        let heights = (0..nx * ny)
            .map(|i| {
                let (x, y) = ((i % nx) as f64 * cell, (i / nx) as f64 * cell);
                (0.01 * (x * 90.0).sin() * (y * 70.0).cos() + 0.004 * (x * 400.0 + y * 230.0).sin()) as f32
            })
            .collect();
        let grid = SurfaceGrid::new(Vector3::new(-0.3, -0.3, 0.0), cell, nx, ny, heights, vec![0.5; nx * ny], vec![0.0; nx * ny])
            .expect("grid");
        let index = grid.ray_index();
        let mut cfg = CameraConfig::default();
        cfg.reported = Intrinsics::from_fov(80, 60, 69f64.to_radians(), 51f64.to_radians(), cfg.reported.distortion)
            .expect("fov");
        cfg.sub_rays_per_axis = 2;
        let camera = Camera::new(cfg, 3).expect("camera");
        let pose = look_at(&Point3::new(0.1, -0.25, 0.3), &Point3::new(0.0, 0.05, 0.0), &Vector3::z()).expect("pose");
        let samples = rasterize(&index, camera.true_intrinsics(), &pose, 2, &camera.sub_rays);
        let origin = Point3::from(pose.translation.vector);
        let (mut hits, mut both) = (0, 0);
        for (s, d) in samples.iter().zip(&camera.sub_rays) {
            let dir = pose.rotation * Vector3::new(f64::from(d[0]), f64::from(d[1]), f64::from(d[2]));
            let cast = index.cast(&Ray { origin, dir }, 10.0);
            match (s, cast) {
                (Some(s), Some(c)) => {
                    both += 1;
                    assert!((s.range_m - c.range_m).abs() < 1e-7, "{} vs {}", s.range_m, c.range_m);
                }
                (None, None) => {}
                (s, c) => panic!("raster {s:?} vs cast {c:?}"),
            }
            hits += usize::from(s.is_some());
        }
        assert!(both > 12_000 && hits == both, "{hits} hits");
    }
}
