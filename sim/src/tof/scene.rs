//! What the camera's rays can hit: the cell's [`SurfaceGrid`] (mould and material) plus
//! primitives (finite planes, boxes, spheres, capsules for robot links, triangle meshes),
//! each with a [`Material`]. Ray casting lives in [`raycast`](super::raycast).

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};

use super::error::{check_in, check_positive};
use super::raycast::HeightfieldIndex;
use super::TofError;
use crate::surface::SurfaceGrid;

/// Optical surface state of a primitive (the [`SurfaceGrid`] carries its own per cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Diffuse (Lambertian) reflectance at 850 nm of the material itself, in `[0, 1]`; a water
    /// film darkens it further (see [`radiometry`](super::radiometry)).
    pub albedo: f32,
    /// Water-film coverage in `[0, 1]` (0 dry, 1 closed film).
    pub water_film: f32,
}

impl Material {
    /// A validated material.
    pub fn new(albedo: f32, water_film: f32) -> Result<Self, TofError> {
        check_in("albedo", f64::from(albedo), 0.0, 1.0)?;
        check_in("water_film", f64::from(water_film), 0.0, 1.0)?;
        Ok(Self { albedo, water_film })
    }

    /// A dry matte material.
    pub fn matte(albedo: f32) -> Result<Self, TofError> {
        Self::new(albedo, 0.0)
    }
}

/// A triangle mesh in the world frame (a mould from a CAD file, a robot link), with a BVH
/// for ray casting (parry3d-f64).
#[derive(Clone)]
pub struct TriangleMesh {
    pub(crate) mesh: parry3d_f64::shape::TriMesh,
}

impl std::fmt::Debug for TriangleMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TriangleMesh")
            .field("triangles", &self.mesh.indices().len())
            .finish()
    }
}

impl TriangleMesh {
    /// A mesh from world-frame vertices and triangles (vertex indices); `name` appears in
    /// errors.
    pub fn new(name: &str, vertices_m: &[Point3<f64>], triangles: &[[u32; 3]]) -> Result<Self, TofError> {
        let err = |message: String| TofError::Mesh {
            name: name.into(),
            message,
        };
        if let Some(v) = vertices_m.iter().find(|v| !v.coords.iter().all(|c| c.is_finite())) {
            return Err(err(format!("vertex {v} is not finite")));
        }
        if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i as usize >= vertices_m.len())) {
            return Err(err(format!("triangle {t:?} indexes past the {} vertices", vertices_m.len())));
        }
        let vertices = vertices_m
            .iter()
            .map(|p| parry3d_f64::math::Vector::new(p.x, p.y, p.z))
            .collect();
        let mesh = parry3d_f64::shape::TriMesh::new(vertices, triangles.to_vec())
            .map_err(|e| err(e.to_string()))?;
        Ok(Self { mesh })
    }
}

/// The geometry of a primitive, in the world frame.
#[derive(Debug, Clone)]
pub enum Shape {
    /// A finite plane: the rectangle `|x| ≤ hx, |y| ≤ hy` of the local `z = 0` plane.
    Rectangle {
        /// World from the rectangle's local frame (local z is its normal).
        world_from_local: Isometry3<f64>,
        /// Half extents along local x and y, metres.
        half_extents_m: [f64; 2],
    },
    /// A finite plane like [`Shape::Rectangle`] printed with a checkerboard (a calibration
    /// board): square `(⌊x / s⌋, ⌊y / s⌋)` of the local frame is dark, with albedo
    /// `dark_albedo`, when the sum of its indices is even, and bright (the object's
    /// [`Material::albedo`]) when it is odd. The pattern changes only the albedo; the water
    /// film is the material's everywhere.
    Checkerboard {
        /// World from the board's local frame (local z is its normal).
        world_from_local: Isometry3<f64>,
        /// Half extents along local x and y, metres.
        half_extents_m: [f64; 2],
        /// Edge length of a square, metres.
        square_m: f64,
        /// Albedo of the dark squares, in `[0, 1]`.
        dark_albedo: f32,
    },
    /// A box, `|x| ≤ hx, |y| ≤ hy, |z| ≤ hz` in its local frame.
    Cuboid {
        /// World from the box's local frame.
        world_from_local: Isometry3<f64>,
        /// Half extents, metres.
        half_extents_m: Vector3<f64>,
    },
    /// A sphere.
    Sphere {
        /// Centre, world frame.
        centre_m: Point3<f64>,
        /// Radius, metres.
        radius_m: f64,
    },
    /// A capsule (robot link): points within `radius_m` of the segment `a_m`–`b_m`.
    Capsule {
        /// One end of the axis, world frame.
        a_m: Point3<f64>,
        /// The other end of the axis, world frame.
        b_m: Point3<f64>,
        /// Radius, metres.
        radius_m: f64,
    },
    /// A triangle mesh.
    Mesh(Arc<TriangleMesh>),
}

impl Shape {
    fn check(&self) -> Result<(), TofError> {
        match self {
            Self::Rectangle { half_extents_m, .. } => {
                check_positive("rectangle.half_extent_m", half_extents_m[0])?;
                check_positive("rectangle.half_extent_m", half_extents_m[1])
            }
            Self::Checkerboard {
                half_extents_m,
                square_m,
                dark_albedo,
                ..
            } => {
                check_positive("checkerboard.half_extent_m", half_extents_m[0])?;
                check_positive("checkerboard.half_extent_m", half_extents_m[1])?;
                check_positive("checkerboard.square_m", *square_m)?;
                check_in("checkerboard.dark_albedo", f64::from(*dark_albedo), 0.0, 1.0)
            }
            Self::Cuboid { half_extents_m, .. } => half_extents_m
                .iter()
                .try_for_each(|&h| check_positive("box.half_extent_m", h)),
            Self::Sphere { centre_m, radius_m } => {
                check_finite_point("sphere.centre_m", centre_m)?;
                check_positive("sphere.radius_m", *radius_m)
            }
            Self::Capsule { a_m, b_m, radius_m } => {
                check_finite_point("capsule.a_m", a_m)?;
                check_finite_point("capsule.b_m", b_m)?;
                check_positive("capsule.radius_m", *radius_m)
            }
            Self::Mesh(_) => Ok(()),
        }
    }

    /// A sphere that encloses the shape: a ray that misses it cannot hit the shape.
    fn bounding_sphere(&self) -> BoundingSphere {
        let (centre_m, radius_m) = match self {
            Self::Rectangle { world_from_local, half_extents_m } | Self::Checkerboard { world_from_local, half_extents_m, .. } => {
                (Point3::from(world_from_local.translation.vector), half_extents_m[0].hypot(half_extents_m[1]))
            }
            Self::Cuboid { world_from_local, half_extents_m } => (Point3::from(world_from_local.translation.vector), half_extents_m.norm()),
            Self::Sphere { centre_m, radius_m } => (*centre_m, *radius_m),
            Self::Capsule { a_m, b_m, radius_m } => (nalgebra::center(a_m, b_m), 0.5 * (b_m - a_m).norm() + radius_m),
            Self::Mesh(mesh) => {
                let aabb = mesh.mesh.local_aabb();
                let (c, h) = (aabb.center(), aabb.half_extents());
                (Point3::new(c.x, c.y, c.z), Vector3::new(h.x, h.y, h.z).norm())
            }
        };
        // Padded by a micrometre (and a relative 1e-9) so that rounding in the exact test
        // never finds a hit the bound ruled out.
        BoundingSphere {
            centre_m,
            radius_m: radius_m * (1.0 + 1e-9) + 1e-6,
        }
    }
}

/// A sphere enclosing a primitive, kept beside it in the [`Scene`]: most of a camera's rays
/// miss most primitives, and this test (a dot product) rules them out before the exact one
/// (a change of frame and a slab or quadric test).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoundingSphere {
    centre_m: Point3<f64>,
    radius_m: f64,
}

impl BoundingSphere {
    /// Whether the ray of unit direction `dir` from `origin` certainly has no point of the
    /// sphere at a range below `t_max`.
    pub(crate) fn excludes(&self, origin: &Point3<f64>, dir: &Vector3<f64>, t_max: f64) -> bool {
        let v = self.centre_m - origin;
        let along = v.dot(dir);
        let r2 = self.radius_m * self.radius_m;
        let d2 = v.norm_squared();
        if d2 <= r2 {
            return false; // the origin is inside
        }
        // Behind the origin, beyond the range limit, or passing wide of the sphere.
        along <= 0.0 || along - self.radius_m >= t_max || d2 - along * along > r2
    }
}

fn check_finite_point(key: &str, p: &Point3<f64>) -> Result<(), TofError> {
    match p.coords.iter().find(|c| !c.is_finite()) {
        Some(&c) => Err(TofError::range(key, c, "finite coordinates")),
        None => Ok(()),
    }
}

/// A primitive with its material.
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// Geometry.
    pub shape: Shape,
    /// Optical surface state.
    pub material: Material,
}

/// Everything a camera can see: optionally the cell's surface grid (borrowed, with a
/// ray-casting index built once) and any number of primitives.
#[derive(Debug, Clone, Default)]
pub struct Scene<'g> {
    pub(crate) surface: Option<HeightfieldIndex<'g>>,
    pub(crate) objects: Vec<SceneObject>,
    /// One per primitive, in the same order.
    pub(crate) bounds: Vec<BoundingSphere>,
}

impl<'g> Scene<'g> {
    /// An empty scene.
    pub fn new() -> Self {
        Self::default()
    }

    /// A scene made of the cell's surface grid.
    pub fn with_surface(grid: &'g SurfaceGrid) -> Self {
        Self {
            surface: Some(grid.ray_index()),
            objects: Vec::new(),
            bounds: Vec::new(),
        }
    }

    /// Adds a primitive after checking its dimensions.
    pub fn push(&mut self, object: SceneObject) -> Result<(), TofError> {
        object.shape.check()?;
        check_in("albedo", f64::from(object.material.albedo), 0.0, 1.0)?;
        check_in("water_film", f64::from(object.material.water_film), 0.0, 1.0)?;
        self.bounds.push(object.shape.bounding_sphere());
        self.objects.push(object);
        Ok(())
    }

    /// Adds several primitives.
    pub fn extend(&mut self, objects: impl IntoIterator<Item = SceneObject>) -> Result<(), TofError> {
        objects.into_iter().try_for_each(|o| self.push(o))
    }

    /// The surface grid, if the scene has one.
    pub fn surface(&self) -> Option<&'g SurfaceGrid> {
        self.surface.as_ref().map(HeightfieldIndex::grid)
    }

    /// The primitives.
    pub fn objects(&self) -> &[SceneObject] {
        &self.objects
    }
}

/// The first surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance from the ray origin, metres (the ray direction is a unit vector).
    pub range_m: f64,
    /// Hit point, world frame.
    pub point_world: Point3<f64>,
    /// Unit surface normal, world frame, on the side the ray came from.
    pub normal_world: Vector3<f64>,
    /// Cell id of the [`SurfaceGrid`] cell hit (nearest cell centre), or `u32::MAX` for a
    /// primitive.
    pub cell_id: u32,
    /// Diffuse reflectance at the hit.
    pub albedo: f32,
    /// Water-film coverage at the hit.
    pub water_film: f32,
}

impl Hit {
    /// Cosine of the incidence angle for a ray of unit direction `dir_world`.
    pub fn cos_incidence(&self, dir_world: &Vector3<f64>) -> f64 {
        (-dir_world.dot(&self.normal_world)).clamp(0.0, 1.0)
    }
}
