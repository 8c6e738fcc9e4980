//! Robot models for spraycell.
//!
//! `robots` knows nothing of concrete or cameras: it loads serial arms from URDF, computes
//! forward and inverse kinematics, plans and times motions (joint moves, linear moves,
//! raster passes over a surface patch at a stand-off) for any tool, models the difference
//! between the true and the reported pose of a real arm, and checks links against obstacles.
//!
//! Units are SI (metres, seconds, radians); frames are named `a_from_b`, so that
//! `base_from_tool0 * point_in_tool0` reads right.
//!
//! # Main types
//! - [`Chain`]: a serial chain from URDF ([`Chain::from_urdf_file`]); forward kinematics to
//!   every frame ([`Chain::fk`], [`Chain::frame_pose`]) and the geometric Jacobian.
//! - [`opw`]: analytic OPW inverse kinematics with parameters derived from the chain.
//! - [`Robot`]: chain + OPW + `tool0`; [`Robot::ik_tool0`] gives every solution within the
//!   joint limits, nearest to a seed first. [`Robot::irb4600_60_205`] is the bundled arm.
//! - [`Tool`] (TCP and collision shape of the spray nozzle, roller, trowel) and
//!   [`CameraRig`] (four cameras, `tool0_from_camera`).
//! - [`TrajectoryBuilder`] plans joint and linear moves into a [`Trajectory`], sampled at any
//!   time for joints and TCP pose; [`raster`] builds serpentine passes over a surface patch
//!   (or a region of it) and [`plan_raster`] turns them into moves.
//! - [`PoseErrorModel`]: true versus reported pose of an uncalibrated arm.
//! - [`CollisionModel`] and [`Obstacles`]: clearance of links and tool against the cell.

mod chain;
pub mod collision;
pub mod error_model;
mod geometry;
mod mesh_file;
mod mesh_path;
pub mod motion;
pub mod opw;
pub mod path;
mod robot;
pub mod tool;
mod urdf;

pub use chain::{Chain, ChainError, Frame, Joint, JointKind, JointLimits, SkippedMesh};
pub use collision::{Clearance, CollisionError, CollisionModel, Obstacles, PathClearance};
pub use error_model::{PoseErrorModel, PoseErrorSpec};
pub use geometry::{ConvexHull, Geometry, Shape};
pub use motion::{MotionError, MotionLimits, SegmentRole, SpeedWarning, Trajectory, TrajectoryBuilder, TrajectorySample};
pub use opw::{Branch, IkSolution, OpwError, OpwKinematics, OpwParameters};
pub use path::{Pass, PatchRegion, RasterPath, RasterSpec, follow_surface, plan_raster, raster};
pub use robot::{IRB4600_60_205_URDF, Robot, RobotError, TOOL0};
pub use tool::{Camera, CameraRig, Tool};
pub use urdf::{MissingMeshes, UrdfError, UrdfOptions};
