//! Loading a [`Chain`] from URDF with urdf-rs, with validation that names the file and the
//! element at fault.
//!
//! Accepted: joint types `revolute`, `continuous` (a revolute joint without position limits),
//! `prismatic` and `fixed`; `<origin>` with `xyz`/`rpy`; `<limit>` with `lower`, `upper` and
//! `velocity` (required on revolute and prismatic joints, `velocity` also on continuous
//! ones, because motions are timed against it). The movable joints must lie on one path from
//! the root; side branches of fixed joints only (extra frames) are kept as frames.
//! Collision geometry (box, cylinder, capsule, sphere, mesh) is read, meshes as their convex
//! hulls ([`crate::ConvexHull`]); visual geometry is ignored. Mesh references are resolved by
//! [`crate::mesh_path`] rules, never with ROS.
//! Xacro files are refused with the command that expands them.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

use crate::chain::{Chain, Frame, Joint, JointKind, JointLimits, SkippedMesh};
use crate::geometry::{Geometry, Shape};
use crate::{mesh_file, mesh_path};

/// Label used in errors for URDF text that did not come from a file.
const STRING_SOURCE: &str = "<urdf string>";

/// Errors while loading a URDF. Every message starts with the file (or `<urdf string>`).
#[derive(Debug, Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read the urdf file: {source}")]
    Io {
        /// The file.
        file: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A xacro file was given.
    #[error(
        "{file}: this is a xacro file, not plain urdf; expand it first with \
         `xacro in.urdf.xacro > out.urdf` (the command comes with ROS or with the pip package `xacro`: \
         `pip install xacro`)"
    )]
    Xacro {
        /// The file.
        file: String,
    },
    /// The XML is malformed or does not follow the URDF schema.
    #[error("{file}: invalid urdf: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What urdf-rs reported.
        message: String,
    },
    /// An element is invalid or the tree is not a serial chain.
    #[error("{file}: {element}: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// The element at fault, e.g. `joint 'joint_2'`.
        element: String,
        /// What is wrong.
        message: String,
    },
    /// A collision mesh could not be found.
    #[error(
        "{file}: link '{link}': collision mesh '{uri}' not found (searched: {}); \
         set ROS_PACKAGE_PATH to the directory holding the package, or load with \
         MissingMeshes::Skip",
        display_paths(.searched)
    )]
    MeshNotFound {
        /// The file.
        file: String,
        /// The link.
        link: String,
        /// The mesh reference as written.
        uri: String,
        /// Candidate paths that were tried.
        searched: Vec<PathBuf>,
    },
    /// A collision mesh was found but cannot be used.
    #[error("{file}: link '{link}': collision mesh {} {reason}", .path.display())]
    MeshUnusable {
        /// The file.
        file: String,
        /// The link.
        link: String,
        /// The mesh file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

fn display_paths(paths: &[PathBuf]) -> String {
    if paths.is_empty() {
        return "nothing: the reference names no local file".to_owned();
    }
    paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// What to do with a collision mesh that cannot be found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MissingMeshes {
    /// Fail with [`UrdfError::MeshNotFound`] (default).
    #[default]
    Error,
    /// Leave the geometry out and list it in [`Chain::skipped_meshes`].
    Skip,
}

/// Options of the URDF loader.
#[derive(Clone, Debug)]
pub struct UrdfOptions {
    /// Policy for collision meshes that cannot be found.
    pub missing_meshes: MissingMeshes,
    /// Directories searched for `package://` references before the URDF's own parent
    /// directories. [`UrdfOptions::default`] takes them from `ROS_PACKAGE_PATH`.
    pub package_dirs: Vec<PathBuf>,
    /// Directory that relative mesh paths refer to (set from the file by
    /// [`Chain::from_urdf_file_with`]; `None` for URDF text without a file).
    pub base_dir: Option<PathBuf>,
}

impl Default for UrdfOptions {
    fn default() -> Self {
        Self {
            missing_meshes: MissingMeshes::Error,
            package_dirs: mesh_path::ros_package_path(),
            base_dir: None,
        }
    }
}

impl Chain {
    /// Loads a chain from a URDF file with [`UrdfOptions::default`].
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Chain, UrdfError> {
        Self::from_urdf_file_with(path, &UrdfOptions::default())
    }

    /// Loads a chain from a URDF file; relative mesh paths refer to the file's directory.
    pub fn from_urdf_file_with(path: impl AsRef<Path>, options: &UrdfOptions) -> Result<Chain, UrdfError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        if is_xacro_name(path) {
            return Err(UrdfError::Xacro { file });
        }
        let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Io { file: file.clone(), source })?;
        let mut options = options.clone();
        let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        options.base_dir = absolute.parent().map(Path::to_path_buf);
        load(&text, &file, &options)
    }

    /// Loads a chain from URDF text with [`UrdfOptions::default`].
    pub fn from_urdf_str(urdf: &str) -> Result<Chain, UrdfError> {
        load(urdf, STRING_SOURCE, &UrdfOptions::default())
    }

    /// Loads a chain from URDF text with the given options.
    pub fn from_urdf_str_with(urdf: &str, options: &UrdfOptions) -> Result<Chain, UrdfError> {
        load(urdf, STRING_SOURCE, options)
    }
}

fn is_xacro_name(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.to_ascii_lowercase().ends_with(".xacro"))
}

fn is_xacro_text(text: &str) -> bool {
    text.contains("xmlns:xacro") || text.contains("<xacro:")
}

/// Builds the chain from URDF text labelled `file` in errors.
fn load(text: &str, file: &str, options: &UrdfOptions) -> Result<Chain, UrdfError> {
    if is_xacro_text(text) {
        return Err(UrdfError::Xacro { file: file.to_owned() });
    }
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| UrdfError::Parse { file: file.to_owned(), message: e.to_string() })?;
    Loader { file, options }.build(&robot)
}

struct Loader<'a> {
    file: &'a str,
    options: &'a UrdfOptions,
}

impl Loader<'_> {
    fn invalid(&self, element: String, message: impl Into<String>) -> UrdfError {
        UrdfError::Invalid { file: self.file.to_owned(), element, message: message.into() }
    }

    fn build(&self, robot: &urdf_rs::Robot) -> Result<Chain, UrdfError> {
        if robot.links.is_empty() {
            return Err(self.invalid(format!("robot '{}'", robot.name), "has no <link>"));
        }
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for (i, link) in robot.links.iter().enumerate() {
            if link_index.insert(link.name.as_str(), i).is_some() {
                return Err(self.invalid(format!("link '{}'", link.name), "is defined twice"));
            }
        }
        // parent_joint[link] = joint whose child it is; children[link] = joints it is parent of.
        let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
        let mut joint_names: HashMap<&str, usize> = HashMap::new();
        for (j, joint) in robot.joints.iter().enumerate() {
            let element = format!("joint '{}'", joint.name);
            if joint_names.insert(joint.name.as_str(), j).is_some() {
                return Err(self.invalid(element, "is defined twice"));
            }
            let parent = *link_index.get(joint.parent.link.as_str()).ok_or_else(|| {
                self.invalid(element.clone(), format!("parent link '{}' is not defined", joint.parent.link))
            })?;
            let child = *link_index.get(joint.child.link.as_str()).ok_or_else(|| {
                self.invalid(element.clone(), format!("child link '{}' is not defined", joint.child.link))
            })?;
            if parent == child {
                return Err(self.invalid(element, format!("link '{}' is its own parent (a loop)", joint.parent.link)));
            }
            if let Some(other) = parent_joint[child] {
                return Err(self.invalid(
                    element,
                    format!(
                        "link '{}' is already the child of joint '{}': a link has one parent in a tree \
                         (two parents make a loop)",
                        joint.child.link, robot.joints[other].name
                    ),
                ));
            }
            parent_joint[child] = Some(j);
            children[parent].push(j);
        }
        let roots: Vec<usize> = (0..robot.links.len()).filter(|&l| parent_joint[l].is_none()).collect();
        let root = match roots.as_slice() {
            [root] => *root,
            [] => {
                return Err(self.invalid(
                    format!("robot '{}'", robot.name),
                    "every link has a parent joint, so the joints form a loop and there is no root link",
                ));
            }
            several => {
                let names: Vec<&str> = several.iter().map(|&l| robot.links[l].name.as_str()).collect();
                return Err(self.invalid(
                    format!("robot '{}'", robot.name),
                    format!("several root links ({}): the links do not form one tree", names.join(", ")),
                ));
            }
        };
        // Breadth-first order from the root: parents before children, and the movable joints
        // (which lie on one path) in path order.
        let mut order = vec![root];
        let mut next = 0;
        while next < order.len() {
            let link = order[next];
            next += 1;
            order.extend(children[link].iter().map(|&j| link_index[robot.joints[j].child.link.as_str()]));
        }
        if order.len() != robot.links.len() {
            let unreachable: Vec<&str> = (0..robot.links.len())
                .filter(|l| !order.contains(l))
                .map(|l| robot.links[l].name.as_str())
                .collect();
            return Err(self.invalid(
                format!("link '{}'", unreachable[0]),
                format!(
                    "links {} are not connected to the root link '{}' (their joints form a loop)",
                    unreachable.join(", "),
                    robot.links[root].name
                ),
            ));
        }
        let kinds: Vec<Option<JointKind>> =
            robot.joints.iter().map(|joint| self.joint_kind(joint)).collect::<Result<_, _>>()?;
        self.check_serial(robot, &order, &children, &kinds, &link_index)?;

        let mut frame_of_link = vec![0; robot.links.len()];
        let mut frames = Vec::with_capacity(order.len());
        let mut joints = Vec::new();
        let mut skipped = Vec::new();
        for (index, &link) in order.iter().enumerate() {
            frame_of_link[link] = index;
            let urdf_link = &robot.links[link];
            let collision = self.collision(urdf_link, &mut skipped)?;
            let frame = match parent_joint[link] {
                None => Frame {
                    name: urdf_link.name.clone(),
                    parent: None,
                    parent_from_frame: Isometry3::identity(),
                    joint: None,
                    collision,
                },
                Some(j) => {
                    let urdf_joint = &robot.joints[j];
                    let parent = frame_of_link[link_index[urdf_joint.parent.link.as_str()]];
                    let origin = self.pose(&urdf_joint.origin, format!("joint '{}' <origin>", urdf_joint.name))?;
                    let joint = match kinds[j] {
                        None => None,
                        Some(kind) => {
                            joints.push(self.movable_joint(urdf_joint, kind, index)?);
                            Some(joints.len() - 1)
                        }
                    };
                    Frame { name: urdf_link.name.clone(), parent: Some(parent), parent_from_frame: origin, joint, collision }
                }
            };
            frames.push(frame);
        }
        Ok(Chain::from_parts(robot.name.clone(), frames, joints, skipped))
    }

    /// `None` for fixed joints, the kind for movable ones, an error for unsupported types.
    fn joint_kind(&self, joint: &urdf_rs::Joint) -> Result<Option<JointKind>, UrdfError> {
        let element = format!("joint '{}'", joint.name);
        if joint.mimic.is_some() {
            return Err(self.invalid(element, "mimic joints are not supported (a serial arm has independent joints)"));
        }
        match joint.joint_type {
            urdf_rs::JointType::Fixed => Ok(None),
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Ok(Some(JointKind::Revolute)),
            urdf_rs::JointType::Prismatic => Ok(Some(JointKind::Prismatic)),
            ref other => Err(self.invalid(
                element,
                format!("unsupported joint type '{other:?}' (supported: revolute, continuous, prismatic, fixed)")
                    .to_lowercase(),
            )),
        }
    }

    /// All movable joints must lie on one path from the root: no link may have two child
    /// subtrees that each contain a movable joint.
    fn check_serial(
        &self,
        robot: &urdf_rs::Robot,
        order: &[usize],
        children: &[Vec<usize>],
        kinds: &[Option<JointKind>],
        link_index: &HashMap<&str, usize>,
    ) -> Result<(), UrdfError> {
        let mut subtree_moves = vec![false; robot.links.len()];
        for &link in order.iter().rev() {
            subtree_moves[link] = children[link].iter().any(|&j| {
                kinds[j].is_some() || subtree_moves[link_index[robot.joints[j].child.link.as_str()]]
            });
        }
        for &link in order {
            let moving: Vec<&str> = children[link]
                .iter()
                .filter(|&&j| kinds[j].is_some() || subtree_moves[link_index[robot.joints[j].child.link.as_str()]])
                .map(|&j| robot.joints[j].name.as_str())
                .collect();
            if moving.len() > 1 {
                return Err(self.invalid(
                    format!("link '{}'", robot.links[link].name),
                    format!(
                        "the tree branches here into joints {} that each lead to movable joints; \
                         only serial chains are supported (side branches of fixed joints are fine)",
                        moving.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    fn movable_joint(&self, joint: &urdf_rs::Joint, kind: JointKind, frame: usize) -> Result<Joint, UrdfError> {
        let element = format!("joint '{}'", joint.name);
        let axis = Vector3::from(joint.axis.xyz.0);
        if !axis.iter().all(|v| v.is_finite()) || axis.norm() < 1e-12 {
            return Err(self.invalid(
                format!("{element} <axis>"),
                format!("xyz {:?} is not a finite non-zero vector", joint.axis.xyz.0),
            ));
        }
        let limit = &joint.limit;
        let velocity = limit.velocity;
        if !(velocity.is_finite() && velocity > 0.0) {
            return Err(self.invalid(
                format!("{element} <limit>"),
                format!(
                    "velocity is {velocity}, expected a finite value > 0 (is <limit> missing? \
                     motions are timed against the velocity limit)"
                ),
            ));
        }
        let continuous = joint.joint_type == urdf_rs::JointType::Continuous;
        let (lower, upper) = if continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let (lower, upper) = (limit.lower, limit.upper);
            if !(lower.is_finite() && upper.is_finite() && lower <= upper) {
                return Err(self.invalid(
                    format!("{element} <limit>"),
                    format!(
                        "lower {lower} and upper {upper} must be finite with lower <= upper \
                         (a {} joint needs position limits; use type 'continuous' for an unlimited one)",
                        if kind == JointKind::Revolute { "revolute" } else { "prismatic" }
                    ),
                ));
            }
            (lower, upper)
        };
        Ok(Joint {
            name: joint.name.clone(),
            kind,
            axis: Unit::new_normalize(axis),
            limits: JointLimits { lower, upper, velocity },
            frame,
        })
    }

    fn pose(&self, pose: &urdf_rs::Pose, element: String) -> Result<Isometry3<f64>, UrdfError> {
        let [x, y, z] = pose.xyz.0;
        let [roll, pitch, yaw] = pose.rpy.0;
        if ![x, y, z, roll, pitch, yaw].iter().all(|v| v.is_finite()) {
            return Err(self.invalid(element, format!("xyz {:?} rpy {:?} must be finite", pose.xyz.0, pose.rpy.0)));
        }
        Ok(Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        ))
    }

    fn collision(&self, link: &urdf_rs::Link, skipped: &mut Vec<SkippedMesh>) -> Result<Vec<Geometry>, UrdfError> {
        let mut out = Vec::new();
        for (i, collision) in link.collision.iter().enumerate() {
            let element = format!("link '{}' <collision> {}", link.name, i + 1);
            let origin = self.pose(&collision.origin, format!("{element} <origin>"))?;
            let positive = |values: &[f64]| values.iter().all(|v| v.is_finite() && *v > 0.0);
            let shape = match &collision.geometry {
                urdf_rs::Geometry::Box { size } if positive(&size.0) => Shape::Box { size_m: Vector3::from(size.0) },
                urdf_rs::Geometry::Cylinder { radius, length } if positive(&[*radius, *length]) => {
                    Shape::Cylinder { radius_m: *radius, length_m: *length }
                }
                urdf_rs::Geometry::Capsule { radius, length } if positive(&[*radius, *length]) => {
                    Shape::Capsule { radius_m: *radius, length_m: *length }
                }
                urdf_rs::Geometry::Sphere { radius } if positive(&[*radius]) => Shape::Sphere { radius_m: *radius },
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let scale = scale.map_or_else(|| Vector3::repeat(1.0), |s| Vector3::from(s.0));
                    if !positive(scale.as_slice()) {
                        return Err(self.invalid(element, format!("mesh scale {:?} must be positive", scale.as_slice())));
                    }
                    match mesh_path::resolve(filename, self.options.base_dir.as_deref(), &self.options.package_dirs) {
                        Ok(path) => match mesh_file::read_hull(&path, &scale) {
                            Ok(hull) => Shape::Mesh { path, scale, hull },
                            Err(reason) => {
                                return Err(UrdfError::MeshUnusable { file: self.file.to_owned(), link: link.name.clone(), path, reason });
                            }
                        },
                        Err(searched) => match self.options.missing_meshes {
                            MissingMeshes::Error => {
                                return Err(UrdfError::MeshNotFound {
                                    file: self.file.to_owned(),
                                    link: link.name.clone(),
                                    uri: filename.clone(),
                                    searched,
                                });
                            }
                            MissingMeshes::Skip => {
                                skipped.push(SkippedMesh { link: link.name.clone(), uri: filename.clone() });
                                continue;
                            }
                        },
                    }
                }
                other => {
                    return Err(self.invalid(element, format!("geometry {other:?} needs positive finite dimensions")));
                }
            };
            out.push(Geometry::new(origin, shape));
        }
        Ok(out)
    }
}
