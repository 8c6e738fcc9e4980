//! The geometric feedback system (GFS) of a robotic concrete spraying cell.
//!
//! This is the code that runs in the real cell. It sees only what a real cell gives it:
//! camera frames in the camera's own format, robot poses as the controller reports them,
//! calibration files and the design model. It never depends on the simulator.
//!
//! Foundation types: [`image::Image`] (row-major pixels), [`frame::RawFrame`] (a ToF frame
//! as the driver delivers it), [`camera::Intrinsics`] (pinhole + Brown–Conrady),
//! [`pose::ControllerPose`] (millimetres + quaternion at the controller edge),
//! [`cloud::OrganizedCloud`] (a point per pixel) and the file formats in [`io`].

pub mod acquisition;
pub mod calibration_file;
pub mod camera;
pub mod check_flags;
pub mod classifiers;
pub mod cli;
pub mod cloud;
pub mod deposition;
pub mod depth_compensation;
pub mod design;
pub mod design_grid;
pub mod features;
pub mod forest;
pub mod frame;
pub mod fusion;
pub mod georef;
pub mod hand_eye;
pub mod heatmap;
pub mod image;
pub mod io;
pub mod metrics;
pub mod model_file;
pub mod multipath;
pub mod plot;
pub mod pose;
pub mod postprocess;
pub mod profile_io;
pub mod quality;
pub mod radius_study;
pub mod reflectance;
pub mod regions;
pub mod roughness;
pub mod scan;
pub mod selection;
pub mod sphere;
pub mod steps;
pub mod surface_map;
pub mod texture_depth;
pub mod thickness;
pub mod training;
pub mod workflow;
