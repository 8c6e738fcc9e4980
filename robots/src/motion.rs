//! Timed motions: joint moves and Cartesian linear moves of a tool's TCP, planned into a
//! [`Trajectory`] that can be sampled at any time for joints and TCP pose.
//!
//! # Time parametrisation
//! Every move runs along a geometric path with a path parameter s in [0, 1] and a trapezoidal
//! profile of s(t): constant acceleration from rest, a cruise at constant rate, constant
//! deceleration to rest. Moves start and stop at rest (stop-and-go at waypoints; raster
//! passes run past the patch edges so that the constant-speed part covers the patch).
//! - Joint moves interpolate linearly in joint space; the cruise rate is the largest that
//!   keeps every joint within `velocity_scale` x its velocity limit.
//! - Linear moves interpolate the TCP position linearly and its orientation by the shortest
//!   rotation. The joints along the path come from IK on a grid (every 2 mm and 0.5°), each
//!   the solution nearest the previous one on the start's branch; a branch change, an
//!   unreachable point or a jump is an error naming where. The cruise TCP speed is the
//!   requested one unless a joint would exceed its velocity limit somewhere on the path
//!   (with a 2 % margin for the grid), in which case the whole move runs slower and a
//!   [`SpeedWarning`] records the achieved speed and the limiting joint.
//! - Path moves ([`TrajectoryBuilder::path_move`]) are linear moves through several
//!   waypoints under one profile, the path parameter shared out by the length travelled by a
//!   chosen point on the TCP's z axis (where a spray jet lands), whose speed is the requested
//!   one: a pass bent onto a relief keeps its speed on the surface.
//!
//! # Acceleration model (an assumption: ABB does not publish axis accelerations)
//! Each joint may accelerate at `velocity limit / joint_ramp_time_s`, the TCP at
//! `tcp_acceleration_m_per_s2`. On linear moves the bound uses the largest dq/ds along the
//! path and neglects the curvature term d²q/ds² (ds/dt)²; during cruise no acceleration
//! limit is applied to the joints.

use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

use crate::opw::Branch;
use crate::robot::Robot;
use crate::tool::Tool;

/// Grid step of linear moves along the TCP path (m).
const GRID_STEP_M: f64 = 0.002;
/// Grid step of linear moves in TCP orientation (rad, 0.5°).
const GRID_STEP_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// Largest joint change between two grid points before the path counts as discontinuous (rad).
const MAX_GRID_JOINT_STEP_RAD: f64 = 0.1;
/// Share of the joint velocity limits that linear moves plan to, leaving room for the
/// variation of dq/ds between grid points.
const LINEAR_VELOCITY_MARGIN: f64 = 0.98;

/// Errors of motion planning and sampling.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MotionError {
    /// A parameter is out of its valid range.
    #[error("{name} is {value}, expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The value.
        value: f64,
        /// The valid range.
        expected: &'static str,
    },
    /// The start or target configuration violates the joint limits.
    #[error("{what} joints {joints:?} are outside the joint limits")]
    OutsideLimits {
        /// Which configuration (start, target).
        what: &'static str,
        /// The joints.
        joints: [f64; 6],
    },
    /// A target pose of a joint move has no IK solution within the limits.
    #[error("segment {segment}: target tcp position {position_m:?} m is out of reach within the joint limits")]
    TargetUnreachable {
        /// Index of the segment being planned.
        segment: usize,
        /// TCP position.
        position_m: [f64; 3],
    },
    /// A point of a linear move is out of reach.
    #[error("segment {segment}: the linear move leaves the reachable space at {percent:.1} % of its length (tcp at {position_m:?} m)")]
    Unreachable {
        /// Index of the segment being planned.
        segment: usize,
        /// Where along the move (0-100 %).
        percent: f64,
        /// TCP position there.
        position_m: [f64; 3],
    },
    /// A linear move would need to change the IK branch (pass a singularity).
    #[error("segment {segment}: the linear move would flip the arm configuration (branch {from:?} to {to:?}) at {percent:.1} % of its length (tcp at {position_m:?} m)")]
    BranchFlip {
        /// Index of the segment being planned.
        segment: usize,
        /// Where along the move (0-100 %).
        percent: f64,
        /// TCP position there.
        position_m: [f64; 3],
        /// Branch at the start of the move.
        from: Branch,
        /// Branch of the nearest solution there.
        to: Branch,
    },
    /// Joints jump between neighbouring path points (near a singularity or a joint limit).
    #[error("segment {segment}: joint '{joint}' jumps by {step_rad:.3} rad at {percent:.1} % of the linear move (tcp at {position_m:?} m), too close to a singularity or joint limit")]
    Discontinuous {
        /// Index of the segment being planned.
        segment: usize,
        /// Where along the move (0-100 %).
        percent: f64,
        /// TCP position there.
        position_m: [f64; 3],
        /// The joint.
        joint: String,
        /// The jump.
        step_rad: f64,
    },
    /// A sample time is NaN or infinite.
    #[error("sample time is {value} s, expected a finite number")]
    NonFiniteTime {
        /// The time.
        value: f64,
    },
    /// The joints at a sample time between two grid points could not be found.
    #[error("no ik solution on the planned branch at t = {time_s} s of segment {segment}")]
    SampleFailed {
        /// Sample time.
        time_s: f64,
        /// Segment.
        segment: usize,
    },
}

/// Velocity and acceleration limits used by the planner (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Share of each joint's velocity limit that moves may use, in (0, 1].
    pub velocity_scale: f64,
    /// Time for a joint to reach its full speed from rest (s); joint acceleration limit =
    /// velocity limit / this. Assumption: 0.25 s.
    pub joint_ramp_time_s: f64,
    /// TCP acceleration limit on linear moves (m/s²). Assumption: 4 m/s².
    pub tcp_acceleration_m_per_s2: f64,
}

impl Default for MotionLimits {
    fn default() -> Self {
        Self { velocity_scale: 1.0, joint_ramp_time_s: 0.25, tcp_acceleration_m_per_s2: 4.0 }
    }
}

/// What a segment is for; lets the cell decide, for instance, when the nozzle sprays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentRole {
    /// Free motion between tasks.
    Transit,
    /// Approach to the first pass.
    Approach,
    /// A working pass over the surface (index in the raster).
    Pass(usize),
    /// Sideways step between two passes, outside the patch.
    Turnaround,
    /// Retract after the last pass.
    Retract,
}

/// Why a linear move runs slower than requested.
#[derive(Clone, Debug, PartialEq)]
pub enum SpeedLimitCause {
    /// The named joint would exceed its velocity limit.
    JointVelocity {
        /// Joint name.
        joint: String,
    },
    /// The move is too short to reach the speed within the acceleration limits.
    Acceleration,
}

/// A linear move whose requested TCP speed is not reached.
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedWarning {
    /// Segment index.
    pub segment: usize,
    /// Requested TCP speed (m/s).
    pub requested_m_per_s: f64,
    /// Highest TCP speed the move reaches (m/s).
    pub achieved_m_per_s: f64,
    /// What limits it.
    pub cause: SpeedLimitCause,
}

/// Trapezoidal profile of the path parameter s in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
struct Profile {
    duration_s: f64,
    ramp_s: f64,
    /// Path acceleration (1/s²).
    accel: f64,
    /// Cruise rate (1/s).
    rate: f64,
}

impl Profile {
    fn new(max_rate: f64, max_accel: f64) -> Self {
        if max_rate * max_rate >= max_accel {
            let rate = max_accel.sqrt();
            let ramp_s = rate / max_accel;
            Self { duration_s: 2.0 * ramp_s, ramp_s, accel: max_accel, rate }
        } else {
            let ramp_s = max_rate / max_accel;
            Self { duration_s: 1.0 / max_rate + ramp_s, ramp_s, accel: max_accel, rate: max_rate }
        }
    }

    fn s_at(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration_s);
        let s = if t < self.ramp_s {
            0.5 * self.accel * t * t
        } else if t > self.duration_s - self.ramp_s {
            let left = self.duration_s - t;
            1.0 - 0.5 * self.accel * left * left
        } else {
            0.5 * self.accel * self.ramp_s * self.ramp_s + self.rate * (t - self.ramp_s)
        };
        s.clamp(0.0, 1.0)
    }
}

/// One straight piece of a Cartesian path: linear position, shortest-rotation orientation,
/// over the path parameters `[s0, s1]`.
#[derive(Clone, Debug, PartialEq)]
struct Piece {
    from_tcp: Isometry3<f64>,
    to_tcp: Isometry3<f64>,
    rotation_axis: Option<Unit<Vector3<f64>>>,
    rotation_angle: f64,
    s0: f64,
    s1: f64,
}

impl Piece {
    fn new(from_tcp: Isometry3<f64>, to_tcp: Isometry3<f64>) -> Self {
        let delta = from_tcp.rotation.inverse() * to_tcp.rotation;
        let (rotation_axis, rotation_angle) = delta.axis_angle().map_or((None, 0.0), |(a, angle)| (Some(a), angle));
        Self { from_tcp, to_tcp, rotation_axis, rotation_angle, s0: 0.0, s1: 1.0 }
    }

    /// The pose at fraction `u` of the piece.
    fn tcp_at(&self, u: f64) -> Isometry3<f64> {
        let position = self.from_tcp.translation.vector.lerp(&self.to_tcp.translation.vector, u);
        let rotation = match self.rotation_axis {
            Some(axis) => self.from_tcp.rotation * UnitQuaternion::from_axis_angle(&axis, u * self.rotation_angle),
            None => self.from_tcp.rotation,
        };
        Isometry3::from_parts(Translation3::from(position), rotation)
    }

    fn length_m(&self) -> f64 {
        (self.to_tcp.translation.vector - self.from_tcp.translation.vector).norm()
    }
}

/// TCP path of a linear move: straight pieces through its waypoints (one piece for a single
/// target), the path parameter shared out by the length of the path of its speed point (by
/// rotation where that path has no length).
#[derive(Clone, Debug, PartialEq)]
struct LinearPath {
    pieces: Vec<Piece>,
    /// Length of the path of the point whose speed the move's speed is, metres.
    speed_length_m: f64,
    /// Joints on a uniform grid of s (grid.len() >= 2).
    grid: Vec<[f64; 6]>,
    branch: Branch,
}

impl LinearPath {
    /// The path from `from_tcp` through `waypoints` (at least one); its speed point lies
    /// `speed_point_m` along the TCP's z axis.
    fn new(from_tcp: Isometry3<f64>, waypoints: &[Isometry3<f64>], speed_point_m: f64, branch: Branch) -> Self {
        let mut pieces: Vec<Piece> = Vec::with_capacity(waypoints.len());
        let mut previous = from_tcp;
        for w in waypoints {
            pieces.push(Piece::new(previous, *w));
            previous = *w;
        }
        let point = |pose: &Isometry3<f64>| pose.translation.vector + pose.rotation * Vector3::z() * speed_point_m;
        let lengths: Vec<f64> = pieces.iter().map(|p| (point(&p.to_tcp) - point(&p.from_tcp)).norm()).collect();
        let speed_length_m = lengths.iter().sum::<f64>();
        if pieces.len() > 1 {
            let weights = if speed_length_m > 0.0 { lengths } else { pieces.iter().map(|p| p.rotation_angle).collect() };
            let total: f64 = weights.iter().sum();
            let mut s = 0.0;
            let count = pieces.len();
            for (i, (piece, w)) in pieces.iter_mut().zip(&weights).enumerate() {
                piece.s0 = s;
                s = if i + 1 == count { 1.0 } else if total > 0.0 { s + w / total } else { (i + 1) as f64 / count as f64 };
                piece.s1 = s;
            }
        }
        Self { pieces, speed_length_m, grid: Vec::new(), branch }
    }

    fn tcp_at(&self, s: f64) -> Isometry3<f64> {
        let k = self.pieces.partition_point(|p| p.s1 < s).min(self.pieces.len() - 1);
        let p = &self.pieces[k];
        let u = if p.s1 > p.s0 { ((s - p.s0) / (p.s1 - p.s0)).clamp(0.0, 1.0) } else { 1.0 };
        p.tcp_at(u)
    }

    fn length_m(&self) -> f64 {
        self.pieces.iter().map(Piece::length_m).sum()
    }

    fn rotation_angle(&self) -> f64 {
        self.pieces.iter().map(|p| p.rotation_angle).sum()
    }

    /// Joints interpolated on the grid at s (the IK seed for samples between grid points).
    fn grid_seed(&self, s: f64) -> [f64; 6] {
        let intervals = self.grid.len() - 1;
        let f = s * intervals as f64;
        let i = (f.floor() as usize).min(intervals - 1);
        let u = f - i as f64;
        std::array::from_fn(|j| self.grid[i][j] + u * (self.grid[i + 1][j] - self.grid[i][j]))
    }
}

#[derive(Clone, Debug, PartialEq)]
enum SegmentPath {
    Joint { from: [f64; 6], to: [f64; 6] },
    Linear(LinearPath),
}

#[derive(Clone, Debug, PartialEq)]
struct Segment {
    start_s: f64,
    profile: Profile,
    role: SegmentRole,
    path: SegmentPath,
}

/// Public summary of one segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentInfo {
    /// Start time (s).
    pub start_s: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// What it is for.
    pub role: SegmentRole,
    /// Whether it is a Cartesian linear move (else a joint move).
    pub linear: bool,
}

/// The state of a trajectory at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectorySample {
    /// Time (s), clamped to the trajectory.
    pub time_s: f64,
    /// Index of the segment (`None` for a trajectory without segments).
    pub segment: Option<usize>,
    /// Role of the segment (`Transit` for a trajectory without segments).
    pub role: SegmentRole,
    /// Joints (rad).
    pub joints: [f64; 6],
    /// Nominal flange pose.
    pub base_from_tool0: Isometry3<f64>,
    /// Nominal TCP pose.
    pub base_from_tcp: Isometry3<f64>,
}

/// Plans moves one after the other from a start configuration (see the module docs).
#[derive(Clone, Debug)]
pub struct TrajectoryBuilder {
    robot: Arc<Robot>,
    tool: Tool,
    limits: MotionLimits,
    start: [f64; 6],
    current: [f64; 6],
    segments: Vec<Segment>,
    warnings: Vec<SpeedWarning>,
    time_s: f64,
}

impl TrajectoryBuilder {
    /// Starts planning at `start` (within the joint limits) with `tool`.
    pub fn new(robot: Arc<Robot>, tool: Tool, start: [f64; 6], limits: MotionLimits) -> Result<Self, MotionError> {
        check_range("velocity_scale", limits.velocity_scale, "in (0, 1]", |v| v > 0.0 && v <= 1.0)?;
        check_range("joint_ramp_time_s", limits.joint_ramp_time_s, "finite and > 0", |v| v > 0.0)?;
        check_range("tcp_acceleration_m_per_s2", limits.tcp_acceleration_m_per_s2, "finite and > 0", |v| v > 0.0)?;
        if !start.iter().all(|v| v.is_finite()) || !robot.within_limits(&start) {
            return Err(MotionError::OutsideLimits { what: "start", joints: start });
        }
        Ok(Self { robot, tool, limits, start, current: start, segments: Vec::new(), warnings: Vec::new(), time_s: 0.0 })
    }

    /// Joints at the end of the moves planned so far.
    #[must_use]
    pub fn current_joints(&self) -> [f64; 6] {
        self.current
    }

    /// TCP pose at the end of the moves planned so far.
    #[must_use]
    pub fn current_tcp(&self) -> Isometry3<f64> {
        self.robot.base_from_tool0(&self.current) * self.tool.tool0_from_tcp
    }

    /// Moves linearly in joint space to `target`. A move to the current joints adds nothing.
    pub fn joint_move(&mut self, target: [f64; 6], role: SegmentRole) -> Result<&mut Self, MotionError> {
        if !target.iter().all(|v| v.is_finite()) || !self.robot.within_limits(&target) {
            return Err(MotionError::OutsideLimits { what: "target", joints: target });
        }
        let mut max_rate = f64::INFINITY;
        let mut max_accel = f64::INFINITY;
        for (j, limit) in self.robot.limits().iter().enumerate() {
            let delta = (target[j] - self.current[j]).abs();
            if delta > 0.0 {
                let velocity = self.limits.velocity_scale * limit.velocity;
                max_rate = max_rate.min(velocity / delta);
                max_accel = max_accel.min(velocity / self.limits.joint_ramp_time_s / delta);
            }
        }
        if max_rate.is_finite() {
            let path = SegmentPath::Joint { from: self.current, to: target };
            self.push(Profile::new(max_rate, max_accel), role, path);
            self.current = target;
        }
        Ok(self)
    }

    /// Joint move to the IK solution for `base_from_tcp` nearest the current joints.
    pub fn joint_move_to_pose(&mut self, base_from_tcp: &Isometry3<f64>, role: SegmentRole) -> Result<&mut Self, MotionError> {
        let tool0 = base_from_tcp * self.tool.tool0_from_tcp.inverse();
        let solutions = self.robot.ik_tool0(&tool0, &self.current);
        let Some(best) = solutions.first() else {
            return Err(MotionError::TargetUnreachable {
                segment: self.segments.len(),
                position_m: base_from_tcp.translation.vector.into(),
            });
        };
        self.joint_move(best.joints, role)
    }

    /// Moves the TCP on a straight line to `base_from_tcp` at `speed_m_per_s` (see the module
    /// docs). A move to the current pose adds nothing.
    pub fn linear_move(&mut self, base_from_tcp: &Isometry3<f64>, speed_m_per_s: f64, role: SegmentRole) -> Result<&mut Self, MotionError> {
        self.path_move(std::slice::from_ref(base_from_tcp), speed_m_per_s, 0.0, role)
    }

    /// Moves the TCP through `waypoints` on straight lines between them as one move: at
    /// rest only at its start and its end (a controller's linear moves blended through their
    /// waypoints; the direction changes at a waypoint without a blend radius, so the
    /// waypoints should be close and the turns small, as on a path that follows a smooth
    /// surface). `speed_m_per_s` is the speed of the point `speed_point_m` along the TCP's z
    /// axis (0: the TCP itself; a spray nozzle's stand-off: where its jet lands, which on a
    /// curved path moves at another speed than the nozzle). Otherwise as
    /// [`Self::linear_move`].
    pub fn path_move(&mut self, waypoints: &[Isometry3<f64>], speed_m_per_s: f64, speed_point_m: f64, role: SegmentRole) -> Result<&mut Self, MotionError> {
        check_range("speed_m_per_s", speed_m_per_s, "finite and > 0", |v| v > 0.0)?;
        check_range("speed_point_m", speed_point_m, "finite", f64::is_finite)?;
        if waypoints.is_empty() {
            return Ok(self);
        }
        let segment = self.segments.len();
        let branch = self.robot.branch(&self.current);
        let mut path = LinearPath::new(self.current_tcp(), waypoints, speed_point_m, branch);
        let speed_length_m = path.speed_length_m;
        let length_m = path.length_m();
        let intervals = ((length_m / GRID_STEP_M).ceil().max((path.rotation_angle() / GRID_STEP_RAD).ceil()).max(1.0)) as usize;
        let tcp_from_tool0 = self.tool.tool0_from_tcp.inverse();
        let names = self.robot.chain().joints();
        let mut grid = Vec::with_capacity(intervals + 1);
        grid.push(self.current);
        let mut max_dq_ds = [0.0f64; 6];
        for i in 1..=intervals {
            let s = i as f64 / intervals as f64;
            let tcp = path.tcp_at(s);
            let where_ = (100.0 * s, <[f64; 3]>::from(tcp.translation.vector));
            let previous = grid[i - 1];
            let solutions = self.robot.ik_tool0(&(tcp * tcp_from_tool0), &previous);
            let Some(first) = solutions.first() else {
                return Err(MotionError::Unreachable { segment, percent: where_.0, position_m: where_.1 });
            };
            let same_branch = solutions.iter().find(|s| s.branch == branch);
            let jump = |joints: &[f64; 6]| {
                (0..6).map(|j| (j, (joints[j] - previous[j]).abs())).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
            };
            let next = match same_branch {
                // The nearest solution is on another branch and staying on ours means a jump:
                // the path crosses a singularity.
                Some(next) if first.branch != branch && jump(&next.joints).1 > MAX_GRID_JOINT_STEP_RAD => None,
                other => other,
            };
            let Some(next) = next else {
                return Err(MotionError::BranchFlip { segment, percent: where_.0, position_m: where_.1, from: branch, to: first.branch });
            };
            let (worst, step) = jump(&next.joints);
            if step > MAX_GRID_JOINT_STEP_RAD {
                return Err(MotionError::Discontinuous {
                    segment,
                    percent: where_.0,
                    position_m: where_.1,
                    joint: names[worst].name.clone(),
                    step_rad: step,
                });
            }
            for j in 0..6 {
                max_dq_ds[j] = max_dq_ds[j].max((next.joints[j] - previous[j]).abs() * intervals as f64);
            }
            grid.push(next.joints);
        }
        let mut rate_joint = f64::INFINITY;
        let mut accel = if length_m > 0.0 { self.limits.tcp_acceleration_m_per_s2 / length_m } else { f64::INFINITY };
        let mut limiting = 0;
        for (j, limit) in self.robot.limits().iter().enumerate() {
            if max_dq_ds[j] > 0.0 {
                let velocity = self.limits.velocity_scale * limit.velocity;
                let rate = LINEAR_VELOCITY_MARGIN * velocity / max_dq_ds[j];
                if rate < rate_joint {
                    rate_joint = rate;
                    limiting = j;
                }
                accel = accel.min(velocity / self.limits.joint_ramp_time_s / max_dq_ds[j]);
            }
        }
        let rate_tcp = if speed_length_m > 0.0 { speed_m_per_s / speed_length_m } else { f64::INFINITY };
        let rate = rate_tcp.min(rate_joint);
        if !rate.is_finite() {
            return Ok(self);
        }
        let profile = Profile::new(rate, accel);
        if speed_length_m > 0.0 {
            let achieved = profile.rate * speed_length_m;
            if achieved < speed_m_per_s * (1.0 - 1e-9) {
                let cause = if profile.rate < rate {
                    SpeedLimitCause::Acceleration
                } else {
                    SpeedLimitCause::JointVelocity { joint: names[limiting].name.clone() }
                };
                self.warnings.push(SpeedWarning { segment, requested_m_per_s: speed_m_per_s, achieved_m_per_s: achieved, cause });
            }
        }
        self.current = grid[intervals];
        path.grid = grid;
        self.push(profile, role, SegmentPath::Linear(path));
        Ok(self)
    }

    fn push(&mut self, profile: Profile, role: SegmentRole, path: SegmentPath) {
        self.segments.push(Segment { start_s: self.time_s, profile, role, path });
        self.time_s += profile.duration_s;
    }

    /// The planned trajectory.
    #[must_use]
    pub fn build(self) -> Trajectory {
        Trajectory {
            robot: self.robot,
            tool: self.tool,
            start: self.start,
            segments: self.segments,
            warnings: self.warnings,
            duration_s: self.time_s,
        }
    }
}

fn check_range(name: &'static str, value: f64, expected: &'static str, ok: impl Fn(f64) -> bool) -> Result<(), MotionError> {
    if value.is_finite() && ok(value) { Ok(()) } else { Err(MotionError::InvalidParameter { name, value, expected }) }
}

/// A timed motion of a robot with a tool (see the module docs). Sampling clamps the time to
/// [0, duration]: before the start and after the end the robot stands still.
#[derive(Clone, Debug)]
pub struct Trajectory {
    robot: Arc<Robot>,
    tool: Tool,
    start: [f64; 6],
    segments: Vec<Segment>,
    warnings: Vec<SpeedWarning>,
    duration_s: f64,
}

impl Trajectory {
    /// Total duration (s).
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// Linear moves that run slower than requested.
    #[must_use]
    pub fn warnings(&self) -> &[SpeedWarning] {
        &self.warnings
    }

    /// The robot.
    #[must_use]
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The tool.
    #[must_use]
    pub fn tool(&self) -> &Tool {
        &self.tool
    }

    /// Summaries of the segments in time order.
    #[must_use]
    pub fn segments(&self) -> Vec<SegmentInfo> {
        self.segments
            .iter()
            .map(|s| SegmentInfo {
                start_s: s.start_s,
                duration_s: s.profile.duration_s,
                role: s.role,
                linear: matches!(s.path, SegmentPath::Linear(_)),
            })
            .collect()
    }

    /// Joints at the end.
    #[must_use]
    pub fn final_joints(&self) -> [f64; 6] {
        match self.segments.last().map(|s| &s.path) {
            None => self.start,
            Some(SegmentPath::Joint { to, .. }) => *to,
            Some(SegmentPath::Linear(path)) => path.grid[path.grid.len() - 1],
        }
    }

    /// Segment index and path parameter at a (clamped) time.
    fn locate(&self, time_s: f64) -> Result<Option<(usize, f64)>, MotionError> {
        if !time_s.is_finite() {
            return Err(MotionError::NonFiniteTime { value: time_s });
        }
        if self.segments.is_empty() {
            return Ok(None);
        }
        let t = time_s.clamp(0.0, self.duration_s);
        let index = self.segments.partition_point(|s| s.start_s <= t).saturating_sub(1);
        let segment = &self.segments[index];
        Ok(Some((index, segment.profile.s_at(t - segment.start_s))))
    }

    /// Nominal TCP pose at `time_s`. Cheap on linear moves (interpolation only) and one FK on
    /// joint moves, for dense sampling (deposition at 1 kHz).
    pub fn tcp_pose_at(&self, time_s: f64) -> Result<Isometry3<f64>, MotionError> {
        Ok(match self.locate(time_s)? {
            None => self.robot.base_from_tool0(&self.start) * self.tool.tool0_from_tcp,
            Some((index, s)) => match &self.segments[index].path {
                SegmentPath::Joint { from, to } => self.robot.base_from_tool0(&lerp(from, to, s)) * self.tool.tool0_from_tcp,
                SegmentPath::Linear(path) => path.tcp_at(s),
            },
        })
    }

    /// Joints at `time_s`; on linear moves from IK at the exact TCP pose, on the planned
    /// branch, seeded from the planning grid.
    pub fn joints_at(&self, time_s: f64) -> Result<[f64; 6], MotionError> {
        match self.locate(time_s)? {
            None => Ok(self.start),
            Some((index, s)) => self.joints_in(index, s, time_s),
        }
    }

    fn joints_in(&self, index: usize, s: f64, time_s: f64) -> Result<[f64; 6], MotionError> {
        match &self.segments[index].path {
            SegmentPath::Joint { from, to } => Ok(lerp(from, to, s)),
            SegmentPath::Linear(path) => {
                let seed = path.grid_seed(s);
                let tool0 = path.tcp_at(s) * self.tool.tool0_from_tcp.inverse();
                self.robot
                    .ik_tool0(&tool0, &seed)
                    .into_iter()
                    .find(|sol| {
                        sol.branch == path.branch
                            && sol.joints.iter().zip(&seed).all(|(a, b)| (a - b).abs() <= MAX_GRID_JOINT_STEP_RAD)
                    })
                    .map(|sol| sol.joints)
                    .ok_or(MotionError::SampleFailed { time_s, segment: index })
            }
        }
    }

    /// Everything at `time_s`: joints, flange and TCP poses, segment and role.
    pub fn sample(&self, time_s: f64) -> Result<TrajectorySample, MotionError> {
        let located = self.locate(time_s)?;
        let (segment, role, joints) = match located {
            None => (None, SegmentRole::Transit, self.start),
            Some((index, s)) => (Some(index), self.segments[index].role, self.joints_in(index, s, time_s)?),
        };
        let base_from_tool0 = self.robot.base_from_tool0(&joints);
        Ok(TrajectorySample {
            time_s: time_s.clamp(0.0, self.duration_s),
            segment,
            role,
            joints,
            base_from_tool0,
            base_from_tcp: base_from_tool0 * self.tool.tool0_from_tcp,
        })
    }

    /// Largest joint speed over the trajectory as a fraction of each joint's velocity limit,
    /// from joints sampled every `step_s` (finite differences).
    pub fn joint_speed_usage(&self, step_s: f64) -> Result<[f64; 6], MotionError> {
        check_range("step_s", step_s, "finite and > 0", |v| v > 0.0)?;
        let mut usage = [0.0f64; 6];
        let steps = (self.duration_s / step_s).ceil() as usize;
        let mut previous = self.joints_at(0.0)?;
        for i in 1..=steps {
            let t = (i as f64 * step_s).min(self.duration_s);
            let dt = t - ((i - 1) as f64 * step_s);
            let joints = self.joints_at(t)?;
            for j in 0..6 {
                let speed = (joints[j] - previous[j]).abs() / dt;
                usage[j] = usage[j].max(speed / self.robot.limits()[j].velocity);
            }
            previous = joints;
        }
        Ok(usage)
    }
}

fn lerp(from: &[f64; 6], to: &[f64; 6], s: f64) -> [f64; 6] {
    std::array::from_fn(|j| from[j] + s * (to[j] - from[j]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_reaches_one_at_the_end_with_bounded_rate_and_acceleration() {
        for (rate, accel) in [(0.5, 2.0), (3.0, 2.0), (1.0, 1.0)] {
            let profile = Profile::new(rate, accel);
            assert_eq!(profile.s_at(0.0), 0.0);
            assert!((profile.s_at(profile.duration_s) - 1.0).abs() < 1e-12);
            let dt = 1e-4;
            let mut previous_rate: f64 = 0.0;
            let steps = (profile.duration_s / dt) as usize;
            for i in 0..steps {
                let t = i as f64 * dt;
                let r = (profile.s_at(t + dt) - profile.s_at(t)) / dt;
                assert!(r <= rate + 1e-9 && r >= -1e-12, "rate {r} at {t}");
                assert!((r - previous_rate).abs() / dt <= accel * 1.01 + 1e-6 || i == 0, "acceleration at {t}");
                previous_rate = r;
            }
        }
        // Short move: triangular, peak rate sqrt(accel) below the cruise limit.
        let triangular = Profile::new(3.0, 2.0);
        assert!((triangular.rate - 2.0f64.sqrt()).abs() < 1e-12);
        assert!((triangular.duration_s - 2.0 / 2.0f64.sqrt()).abs() < 1e-12);
    }
}
