//! Clearance between the robot (links and tool) and the cell's obstacles, with parry3d-f64.
//!
//! Link shapes come from the URDF collision geometry, the tool's from [`Tool::collision`]
//! (attached to tool0). Frames that no joint moves (the base) are left out: their clearance
//! is a property of the cell layout, and the base stands on the floor. Meshes, of bodies and
//! of obstacles, are checked as their convex hulls ([`crate::ConvexHull`]), which enclose
//! them: a concave obstacle such as a mould is better given as the parry shape it is
//! ([`Obstacles::add_shape`]). Contacts that belong to the process (a roller on the mould)
//! can be allowed per body and obstacle. Self-collisions of the arm are not checked.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d_f64::math::Pose;
use parry3d_f64::query::ClosestPoints;
use parry3d_f64::shape::SharedShape;
use thiserror::Error;

use crate::chain::ChainError;
use crate::geometry::{Geometry, Shape};
use crate::motion::{MotionError, Trajectory};
use crate::robot::Robot;
use crate::tool::Tool;

/// Errors of collision queries.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CollisionError {
    /// parry cannot compute the distance between these two shapes.
    #[error("no distance query between body '{body}' and obstacle '{obstacle}' in parry")]
    Unsupported {
        /// Robot body.
        body: String,
        /// Obstacle.
        obstacle: String,
    },
    /// Sampling the trajectory failed.
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// The joint vector is invalid.
    #[error(transparent)]
    Joints(#[from] ChainError),
}

/// A fixed obstacle of the cell.
#[derive(Clone)]
pub struct Obstacle {
    /// Name used in reports.
    pub name: String,
    /// Pose of the shape in the base frame.
    pub base_from_shape: Isometry3<f64>,
    /// The shape (any parry shape: boxes, height fields, meshes...).
    pub shape: SharedShape,
}

/// The cell's obstacles.
#[derive(Clone, Default)]
pub struct Obstacles {
    items: Vec<Obstacle>,
}

impl Obstacles {
    /// No obstacles.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a shape placed in the base frame (a mesh as its convex hull).
    pub fn add(&mut self, name: impl Into<String>, base_from_geometry: &Geometry) -> &mut Self {
        let (shape, correction) = to_parry(&base_from_geometry.shape);
        self.add_shape(name, base_from_geometry.frame_from_shape * correction, shape)
    }

    /// Adds a box of full edge lengths `size_m` centred at `base_from_box`.
    pub fn add_box(&mut self, name: impl Into<String>, base_from_box: Isometry3<f64>, size_m: Vector3<f64>) -> &mut Self {
        let half = size_m / 2.0;
        self.add_shape(name, base_from_box, SharedShape::cuboid(half.x, half.y, half.z))
    }

    /// Adds one obstacle made of many boxes, each of full edge lengths `size_m` centred at
    /// `base_from_box` (a parry compound: queries visit only the boxes near a body), e.g. a
    /// relief as columns. Adds nothing when `boxes` is empty.
    pub fn add_boxes(&mut self, name: impl Into<String>, boxes: impl IntoIterator<Item = (Isometry3<f64>, Vector3<f64>)>) -> &mut Self {
        let parts: Vec<(Pose, SharedShape)> =
            boxes.into_iter().map(|(pose, size)| (Pose::from(pose), SharedShape::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0))).collect();
        if parts.is_empty() {
            return self;
        }
        self.add_shape(name, Isometry3::identity(), SharedShape::compound(parts))
    }

    /// Adds any parry shape.
    pub fn add_shape(&mut self, name: impl Into<String>, base_from_shape: Isometry3<f64>, shape: SharedShape) -> &mut Self {
        self.items.push(Obstacle { name: name.into(), base_from_shape, shape });
        self
    }

    /// The obstacles.
    #[must_use]
    pub fn items(&self) -> &[Obstacle] {
        &self.items
    }
}

/// Closest approach between a robot body and an obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct Clearance {
    /// Distance (m); 0 when touching or penetrating.
    pub distance_m: f64,
    /// Link or tool name.
    pub body: String,
    /// Obstacle name.
    pub obstacle: String,
}

/// The smallest clearance along a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct PathClearance {
    /// The closest approach.
    pub clearance: Clearance,
    /// When it happens (s).
    pub time_s: f64,
}

#[derive(Clone)]
struct Body {
    name: String,
    frame: usize,
    frame_from_shape: Isometry3<f64>,
    shape: SharedShape,
}

impl Body {
    fn new(name: &str, frame: usize, geometry: &Geometry) -> Self {
        let (shape, correction) = to_parry(&geometry.shape);
        Self { name: name.to_owned(), frame, frame_from_shape: geometry.frame_from_shape * correction, shape }
    }
}

/// Slack of the bounded queries that skip a pair (m): a pair is measured exactly unless
/// parry finds it farther than the bound by more than this, so rounding in its bounded
/// query never hides the closest pair.
const PRUNE_MARGIN_M: f64 = 1e-6;

/// The robot's collision bodies (see the module docs).
#[derive(Clone)]
pub struct CollisionModel {
    bodies: Vec<Body>,
    allowed: Vec<(String, String)>,
}

impl CollisionModel {
    /// Bodies of the moving links of `robot` and of `tool` on tool0.
    #[must_use]
    pub fn new(robot: &Robot, tool: &Tool) -> Self {
        let frames = robot.chain().frames();
        let mut moving = vec![false; frames.len()];
        let mut bodies = Vec::new();
        let mut add = |name: &str, frame: usize, geometry: &Geometry| bodies.push(Body::new(name, frame, geometry));
        for (index, frame) in frames.iter().enumerate() {
            moving[index] = frame.joint.is_some() || frame.parent.is_some_and(|p| moving[p]);
            if moving[index] {
                for geometry in &frame.collision {
                    add(&frame.name, index, geometry);
                }
            }
        }
        for geometry in &tool.collision {
            add(&tool.name, robot.tool0(), geometry);
        }
        Self { bodies, allowed: Vec::new() }
    }

    /// Adds a body of `geometry` (in tool0) on tool0 besides the tool, e.g. the camera rig
    /// of the end-effector, reported under `name`.
    pub fn attach(&mut self, robot: &Robot, name: impl Into<String>, geometry: &[Geometry]) -> &mut Self {
        let name = name.into();
        self.bodies.extend(geometry.iter().map(|g| Body::new(&name, robot.tool0(), g)));
        self
    }

    /// Lets `body` touch `obstacle` (left out of the checks), e.g. the roller and the mould.
    pub fn allow_contact(&mut self, body: impl Into<String>, obstacle: impl Into<String>) -> &mut Self {
        self.allowed.push((body.into(), obstacle.into()));
        self
    }

    /// Smallest clearance at `joints` over all body-obstacle pairs that are not allowed to
    /// touch; `None` when there is no pair to check.
    pub fn clearance(&self, robot: &Robot, joints: &[f64; 6], obstacles: &Obstacles) -> Result<Option<Clearance>, CollisionError> {
        Ok(self.closest_within(robot, joints, obstacles, f64::INFINITY)?.map(|(distance_m, b, o)| Clearance {
            distance_m,
            body: self.bodies[b].name.clone(),
            obstacle: obstacles.items[o].name.clone(),
        }))
    }

    /// The closest body-obstacle pair at `joints` and its distance, if that distance is at
    /// most `bound`; the first such pair in body-then-obstacle order on ties, as
    /// [`Self::clearance`] reports it. A pair is measured exactly only when parry's bounded
    /// query (which prunes on bounding volumes, and the compound obstacles' trees) finds it
    /// within the bound found so far, so a trajectory's samples far from its closest
    /// approach cost little.
    fn closest_within(&self, robot: &Robot, joints: &[f64; 6], obstacles: &Obstacles, bound: f64) -> Result<Option<(f64, usize, usize)>, CollisionError> {
        let poses = robot.chain().fk(joints)?;
        let mut best: Option<(f64, usize, usize)> = None;
        for (b, body) in self.bodies.iter().enumerate() {
            let body_pose = Pose::from(poses[body.frame] * body.frame_from_shape);
            for (o, obstacle) in obstacles.items.iter().enumerate() {
                if self.allowed.iter().any(|(ab, ao)| *ab == body.name && *ao == obstacle.name) {
                    continue;
                }
                let obstacle_pose = Pose::from(obstacle.base_from_shape);
                let unsupported = |_| CollisionError::Unsupported { body: body.name.clone(), obstacle: obstacle.name.clone() };
                let limit = best.map_or(bound, |(d, _, _)| d.min(bound));
                if limit.is_finite() {
                    let near = parry3d_f64::query::closest_points(&body_pose, &*body.shape, &obstacle_pose, &*obstacle.shape, limit + PRUNE_MARGIN_M)
                        .map_err(unsupported)?;
                    if near == ClosestPoints::Disjoint {
                        continue;
                    }
                }
                let distance = parry3d_f64::query::distance(&body_pose, &*body.shape, &obstacle_pose, &*obstacle.shape).map_err(unsupported)?.distance;
                if distance <= bound && best.is_none_or(|(d, _, _)| distance < d) {
                    best = Some((distance, b, o));
                }
            }
        }
        Ok(best)
    }

    /// Smallest clearance along `trajectory`, sampled every `step_s` and at its end.
    pub fn trajectory_clearance(&self, trajectory: &Trajectory, obstacles: &Obstacles, step_s: f64) -> Result<Option<PathClearance>, CollisionError> {
        if !(step_s.is_finite() && step_s > 0.0) {
            return Err(MotionError::InvalidParameter { name: "step_s", value: step_s, expected: "finite and > 0" }.into());
        }
        let steps = (trajectory.duration_s() / step_s).ceil() as usize;
        let mut best: Option<(f64, usize, usize, f64)> = None;
        for i in 0..=steps {
            let time_s = (i as f64 * step_s).min(trajectory.duration_s());
            let joints = trajectory.joints_at(time_s)?;
            // Only a sample closer than the closest so far replaces it.
            let bound = best.as_ref().map_or(f64::INFINITY, |b| b.0);
            if let Some((distance_m, b, o)) = self.closest_within(trajectory.robot(), &joints, obstacles, bound)?
                && distance_m < bound
            {
                best = Some((distance_m, b, o, time_s));
            }
        }
        Ok(best.map(|(distance_m, b, o, time_s)| PathClearance {
            clearance: Clearance { distance_m, body: self.bodies[b].name.clone(), obstacle: obstacles.items[o].name.clone() },
            time_s,
        }))
    }
}

/// parry shape and the rotation from the URDF convention (cylinders along z) to parry's
/// (cylinders along y).
fn to_parry(shape: &Shape) -> (SharedShape, Isometry3<f64>) {
    let identity = Isometry3::identity();
    match shape {
        Shape::Box { size_m } => (SharedShape::cuboid(size_m.x / 2.0, size_m.y / 2.0, size_m.z / 2.0), identity),
        Shape::Cylinder { radius_m, length_m } => {
            let y_to_z = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
            (SharedShape::cylinder(length_m / 2.0, *radius_m), Isometry3::from_parts(Default::default(), y_to_z))
        }
        Shape::Capsule { radius_m, length_m } => (SharedShape::capsule_z(length_m / 2.0, *radius_m), identity),
        Shape::Sphere { radius_m } => (SharedShape::ball(*radius_m), identity),
        Shape::Mesh { hull, .. } => (hull.shape().clone(), identity),
    }
}
