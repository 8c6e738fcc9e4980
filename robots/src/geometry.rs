//! Collision geometry attached to a frame: the primitives URDF knows (box, cylinder, capsule,
//! sphere) and meshes, read from their files and checked as their convex hulls.

use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::Vector;
use parry3d_f64::shape::{ConvexPolyhedron, Shape as _, SharedShape};

/// A collision shape in its own frame, URDF conventions: boxes centred on the origin,
/// cylinders and capsules along their z axis, centred on the origin.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Box with full edge lengths `size_m` (x, y, z).
    Box {
        /// Full edge lengths in metres.
        size_m: Vector3<f64>,
    },
    /// Cylinder along z.
    Cylinder {
        /// Radius in metres.
        radius_m: f64,
        /// Full length along z in metres.
        length_m: f64,
    },
    /// Capsule along z: a cylinder of `length_m` with hemispherical caps of `radius_m`.
    Capsule {
        /// Radius in metres.
        radius_m: f64,
        /// Length of the cylindrical part along z in metres.
        length_m: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius in metres.
        radius_m: f64,
    },
    /// Triangle mesh from a file, checked as its convex hull.
    Mesh {
        /// Resolved absolute or working-directory-relative path of the mesh file.
        path: PathBuf,
        /// Scale factors along x, y, z (already applied to `hull`).
        scale: Vector3<f64>,
        /// The convex hull of the scaled mesh.
        hull: ConvexHull,
    },
}

/// The convex hull of a mesh: the shape the collision checks use for it. The hull encloses
/// the mesh, so a clearance measured to it is never more than the mesh's own (a check errs
/// on the side of a collision); for the convex shells that robot URDFs usually give their
/// links as collision meshes, it is the mesh.
#[derive(Clone)]
pub struct ConvexHull {
    vertices: Vec<Point3<f64>>,
    shape: SharedShape,
}

impl ConvexHull {
    /// Smallest volume a hull must enclose (m³), that of a 0.1 mm cube: points that span
    /// less (all in one plane, on one line, up to rounding) have no inside to check.
    const MIN_VOLUME_M3: f64 = 1e-12;

    /// The hull of `points`; `None` when a coordinate is not finite or the points span no
    /// volume.
    #[must_use]
    pub fn of_points(points: &[Point3<f64>]) -> Option<Self> {
        if points.iter().any(|p| !p.coords.iter().all(|v| v.is_finite())) {
            return None;
        }
        let points: Vec<Vector> = points.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
        let polyhedron = ConvexPolyhedron::from_convex_hull(&points)?;
        if polyhedron.mass_properties(1.0).mass() < Self::MIN_VOLUME_M3 {
            return None;
        }
        let vertices = polyhedron.points().iter().map(|v| Point3::new(v.x, v.y, v.z)).collect();
        Some(Self { vertices, shape: SharedShape::new(polyhedron) })
    }

    /// The hull's corners.
    #[must_use]
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// The hull as a parry shape.
    pub(crate) fn shape(&self) -> &SharedShape {
        &self.shape
    }
}

impl PartialEq for ConvexHull {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices
    }
}

impl std::fmt::Debug for ConvexHull {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConvexHull").field("vertices", &self.vertices.len()).finish()
    }
}

/// A shape placed in a frame (a link or a tool).
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// Pose of the shape's own frame in the frame that carries it.
    pub frame_from_shape: Isometry3<f64>,
    /// The shape.
    pub shape: Shape,
}

impl Geometry {
    /// A shape placed at `frame_from_shape`.
    #[must_use]
    pub fn new(frame_from_shape: Isometry3<f64>, shape: Shape) -> Self {
        Self { frame_from_shape, shape }
    }
}
