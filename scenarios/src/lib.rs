//! Scenarios: the closed loop that wires the simulated cell (`sim`, `robots`) to the real
//! geometric feedback system (`gfs`), the scenario files that describe experiments, and the
//! reports that compare the GFS output with the simulator's ground truth.
//!
//! This is the only crate that sees both the truth and the GFS output.
//!
//! - [`scenario::Scenario`]: a scenario file (TOML) read and validated; [`overrides`]: keys
//!   set over a file's values for one run (`spraycell run --set`).
//! - [`cell::Cell`]: the simulated cell — robot with its pose errors, tools, camera rig,
//!   material, clock — that works and scans the part.
//! - [`inspection`]: what crosses into the GFS ([`inspection::CellData`]) and the GFS's
//!   checks on it ([`inspection::GfsStation`]).
//! - [`commissioning`]: calibration, deposition test passes and classifier training.
//! - [`production::run`]: the closed loop driven by the GFS's workflow; [`defects`]: patches
//!   of sample panels spoiled on purpose.
//! - [`metrics`] and [`report::Report`]: the GFS scored against the truth, `report.json`.
//! - [`recording::Recording`]: Rerun recordings for visual debugging.
//! - [`runner`]: running a scenario into a directory, for the CLI and for sweeps.
//! - [`sweep`]: parameter sweeps, local and on a cluster; [`validation`]: the twin held
//!   against real instruments; [`plot`]: PNG plots.

pub mod cell;
pub mod commissioning;
pub mod defects;
pub mod gfs_checks;
pub mod inspection;
pub mod metrics;
pub mod overrides;
pub mod plot;
pub mod production;
pub mod recording;
pub mod report;
pub mod runner;
pub mod scenario;
pub mod sweep;
pub mod validation;
