//! Scenario files: a TOML description of one experiment in the cell.
//!
//! A scenario reads like the experiment it describes: the mould and the design, the
//! materials, the process and the strategy, the robot and the scanning rig, the conditions,
//! the GFS's settings and the seed. Every section but `[scenario]` and `[mould]` has defaults;
//! unknown keys and out-of-range values are errors that name the key.
//!
//! ```toml
//! [scenario]
//! name = "quickstart"
//! description = "A small flat panel through all four steps with every check."
//! seed = 7
//!
//! [mould]
//! kind = "flat"                 # flat | irregular | mesh
//! size_m = [0.4, 0.3]
//! centre_m = [1.3, 0.0, 0.5]    # top surface centre, robot base frame
//! cell_m = 0.001
//!
//! [design]                      # target thicknesses and the thickness tolerance
//! gfrc_thickness_m = 0.012
//! concrete_thickness_m = 0.025
//! tolerance_low_m = -0.002      # below: too little (spray more)
//! tolerance_high_m = 0.004      # above: too much (stop for a human)
//!
//! [process.spray]               # GFRC and concrete spraying
//! speed_m_per_s = 0.3
//! standoff_m = 0.4
//! line_spacing_m = 0.08
//!
//! [strategy]
//! kind = "feedback"             # feedback (the GFS decides) | naive (fixed passes)
//! ```
//!
//! The full set of keys is documented on the types below (sweeps: `scenarios/README.md`).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::overrides::Override;

/// The scenario every `spraycell run` without a file runs: `scenarios/quickstart.toml`,
/// compiled in so that the binary works from any directory.
pub const QUICKSTART: &str = include_str!("../quickstart.toml");

/// Why a scenario could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key or a value of the wrong type.
    #[error("invalid scenario {origin}: {message}")]
    Parse {
        /// The file, or `<built-in quickstart>`.
        origin: String,
        /// The parser's message (it names the key and the line).
        message: String,
    },
    /// A value is out of range.
    #[error("invalid scenario {origin}: `{key}` is {value}, expected {valid}")]
    Value {
        /// The file.
        origin: String,
        /// The key path.
        key: String,
        /// The value, in words.
        value: String,
        /// The valid range.
        valid: String,
    },
    /// A `--set KEY=VALUE` cannot be applied to the file.
    #[error("invalid scenario {origin}: {source}")]
    Override {
        /// The file, or `<built-in quickstart>`.
        origin: String,
        /// What is wrong.
        source: crate::overrides::OverrideError,
    },
}

/// One experiment.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// What the experiment is.
    pub scenario: About,
    /// The mould.
    pub mould: MouldSpec,
    /// The design: target thicknesses and tolerances.
    #[serde(default)]
    pub design: DesignSpec,
    /// The materials' behaviour (open time, wetting, texture).
    #[serde(default)]
    pub material: sim::material::MaterialConfig,
    /// The tools and how they are moved.
    #[serde(default)]
    pub process: ProcessSpec,
    /// The production strategy.
    #[serde(default)]
    pub strategy: StrategySpec,
    /// The robot.
    #[serde(default)]
    pub robot: RobotSpec,
    /// How the part is scanned.
    #[serde(default)]
    pub scan: ScanSpec,
    /// Conditions in the cell.
    #[serde(default)]
    pub conditions: ConditionsSpec,
    /// What the GFS calibrates before production.
    #[serde(default)]
    pub commissioning: CommissioningSpec,
    /// The GFS's settings.
    #[serde(default)]
    pub gfs: GfsSpec,
    /// The classifiers of the surface check.
    #[serde(default)]
    pub classifiers: ClassifierSpec,
    /// Faults planted in the cell, to see how the GFS reacts.
    #[serde(default)]
    pub faults: FaultSpec,
    /// Patches the experimenter has the robot work badly on purpose (sample panels).
    pub defects: Option<DefectSpec>,
    /// What is written.
    #[serde(default)]
    pub outputs: OutputSpec,
    /// A second panel the same commissioned cell produces, to see how the classifiers
    /// trained on manual flat samples transfer to it.
    pub transfer: Option<TransferSpec>,
    /// Where the file was read from (relative paths resolve against it).
    #[serde(skip)]
    pub dir: PathBuf,
    /// The keys set over the file's values for this run (`spraycell run --set`), as
    /// `key = value`, in order; the report records them.
    #[serde(skip)]
    pub overrides: Vec<String>,
}

/// `[scenario]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct About {
    /// Short name (used in reports).
    pub name: String,
    /// What the experiment shows.
    #[serde(default)]
    pub description: String,
    /// Seed of every random process in the run.
    #[serde(default)]
    pub seed: u64,
}

/// `[mould]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MouldSpec {
    /// `flat`, `irregular` or `mesh`.
    pub kind: MouldKind,
    /// Extent along world x and y, metres (flat and irregular).
    #[serde(default = "default_size")]
    pub size_m: [f64; 2],
    /// Centre of the mould's top surface, robot base frame, metres.
    #[serde(default = "default_centre")]
    pub centre_m: [f64; 3],
    /// Grid cell size, metres (1 mm or finer for the surface check). The process model's
    /// textures and the classifiers are calibrated at 1 mm: on a finer grid they differ
    /// (README, limitations), and the manual samples keep their own
    /// `classifiers.manual.cell_m`.
    #[serde(default = "default_cell")]
    pub cell_m: f64,
    /// Spectral parameters of an irregular mould.
    #[serde(default)]
    pub irregular: sim::mould::IrregularMouldConfig,
    /// The mesh of a `mesh` mould.
    pub mesh: Option<MeshSpec>,
}

fn default_size() -> [f64; 2] {
    [1.0, 1.0]
}

fn default_centre() -> [f64; 3] {
    [1.3, 0.0, 0.5]
}

fn default_cell() -> f64 {
    1e-3
}

/// The kind of mould.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MouldKind {
    /// A flat table.
    Flat,
    /// Sharp peaks and deep valleys from a seed and spectral parameters.
    Irregular,
    /// A triangle mesh (OBJ or STL), rasterised onto the grid.
    Mesh,
}

/// `[transfer]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferSpec {
    /// The second panel's mould (e.g. irregular after a flat first panel); it is produced
    /// with the same strategy, calibration and classifiers.
    pub mould: MouldSpec,
}

/// `[mould.mesh]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    /// The file, relative to the scenario file.
    pub path: PathBuf,
    /// The unit of its coordinates.
    #[serde(default)]
    pub unit: sim::mesh_io::LengthUnit,
}

/// `[design]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DesignSpec {
    /// GFRC face layer thickness, metres.
    pub gfrc_thickness_m: f64,
    /// Concrete back-up layer thickness, metres.
    pub concrete_thickness_m: f64,
    /// Deviation below which a cell has too little material, metres (negative).
    pub tolerance_low_m: f64,
    /// Deviation above which a cell has too much material, metres (positive).
    pub tolerance_high_m: f64,
    /// Cell size of the GFS's design grid (the fused thickness map), metres.
    pub check_cell_m: f64,
    /// Thickness is designed and scored along the normal of the mould smoothed by a Gaussian
    /// of this standard deviation, metres; 0 takes the mould's own normal (see
    /// [`sim::design::DesignModel::normal_smoothing_m`]). For a face texture finer than the
    /// layer.
    pub normal_smoothing_m: f64,
}

impl DesignSpec {
    /// The design model the cell's CAD export is made from.
    pub fn model(&self) -> sim::design::DesignModel {
        sim::design::DesignModel {
            gfrc_thickness_m: self.gfrc_thickness_m,
            concrete_thickness_m: self.concrete_thickness_m,
            normal_smoothing_m: self.normal_smoothing_m,
        }
    }
}

impl Default for DesignSpec {
    /// 12 mm GFRC and 25 mm concrete (sim's design defaults), −2 / +4 mm tolerance and a 5 mm
    /// check grid (assumptions for architectural precast panels).
    fn default() -> Self {
        Self {
            gfrc_thickness_m: 0.012,
            concrete_thickness_m: 0.025,
            tolerance_low_m: -0.002,
            tolerance_high_m: 0.004,
            check_cell_m: 0.005,
            normal_smoothing_m: 0.0,
        }
    }
}

/// `[process]`.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessSpec {
    /// Spraying (steps I and III).
    pub spray: SprayProcess,
    /// Compaction (step II).
    pub compaction: RollerProcess,
    /// Trowelling (step IV).
    pub trowel: TrowelProcess,
}

/// `[process.spray]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SprayProcess {
    /// Nozzle traverse speed of a full pass, m/s: the naive strategy's speed, and the
    /// slowest the GFS-driven strategy goes (it sets each full pass as fast as the fitted
    /// deposition relation allows for the layer, so a slow value here does not pile
    /// material up under feedback).
    pub speed_m_per_s: f64,
    /// Nozzle stand-off from the design surface, metres.
    pub standoff_m: f64,
    /// Distance between raster lines, metres.
    pub line_spacing_m: f64,
    /// Stand-off of the GFS's corrective sprays, metres (default: `standoff_m`). The
    /// footprint narrows with the stand-off (a cone), so a closer correction puts less of
    /// its material on the sound surface around a thin patch; its raster lines are closer
    /// by the same ratio (neighbouring footprints overlap as on a full pass) and the GFS may
    /// drive it faster by the inverse ratio (the same area per second as a full pass at the
    /// fastest speed). See [`SprayProcess::correction_line_spacing_m`].
    pub correction_standoff_m: Option<f64>,
    /// Hold the nozzle square to the mould's relief (default: off, every pass a straight
    /// line over the panel's plane with the nozzle vertical): the mould smoothed with a
    /// Gaussian of this standard deviation, metres, is the surface each pass follows, the
    /// nozzle on its normal at the stand-off, the jet's landing point at the pass's speed
    /// (`robots::follow_surface`). A nozzle held square to the surface loses least to
    /// rebound (ACI 506R), and on a relief a vertical nozzle meets the slopes at their
    /// angle. The smoothed relief must curve less tightly than the stand-off (its concave
    /// radius above it; else the nozzle's positions along the normals cross and the run
    /// fails naming where), and the wrist must keep up with the turning axis (speed
    /// warnings otherwise): on thickness_convergence_irregular at 0.4 m, 0.1 m works and
    /// 0.06 m folds (RESULTS.md).
    pub follow_relief_m: Option<f64>,
    /// The nozzle and its delivery.
    pub nozzle: sim::deposition::NozzleConfig,
}

impl Default for SprayProcess {
    /// 0.3 m/s at 0.4 m stand-off, lines 80 mm apart (assumptions of a robotic GFRC raster).
    fn default() -> Self {
        Self {
            speed_m_per_s: 0.3,
            standoff_m: 0.4,
            line_spacing_m: 0.08,
            correction_standoff_m: None,
            follow_relief_m: None,
            nozzle: sim::deposition::NozzleConfig::default(),
        }
    }
}

impl SprayProcess {
    /// Stand-off of a corrective spray, metres.
    pub fn correction_standoff_m(&self) -> f64 {
        self.correction_standoff_m.unwrap_or(self.standoff_m)
    }

    /// A corrective spray's stand-off over the full passes' (exactly 1 unless
    /// `correction_standoff_m` is set): the scale of its footprint and of its line spacing.
    pub fn correction_scale(&self) -> f64 {
        self.correction_standoff_m() / self.standoff_m
    }

    /// Line spacing of a corrective spray's raster: the full passes' spacing scaled with
    /// the stand-off, metres.
    pub fn correction_line_spacing_m(&self) -> f64 {
        self.line_spacing_m * self.correction_scale()
    }
}

/// `[process.compaction]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RollerProcess {
    /// Roller speed, m/s.
    pub speed_m_per_s: f64,
    /// Distance between passes, metres (less than the roller width for overlap).
    pub line_spacing_m: f64,
    /// The roller.
    pub roller: sim::compaction::RollerConfig,
}

impl Default for RollerProcess {
    /// 0.15 m/s, passes 80 mm apart with the 100 mm roller (assumptions).
    fn default() -> Self {
        Self {
            speed_m_per_s: 0.15,
            line_spacing_m: 0.08,
            roller: sim::compaction::RollerConfig::default(),
        }
    }
}

/// `[process.trowel]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrowelProcess {
    /// Trowel speed, m/s.
    pub speed_m_per_s: f64,
    /// Distance between passes, metres (less than the blade width for overlap).
    pub line_spacing_m: f64,
    /// The trowel.
    pub trowel: sim::trowel::TrowelConfig,
}

impl Default for TrowelProcess {
    /// 0.15 m/s, passes 200 mm apart with the 250 mm blade (assumptions).
    fn default() -> Self {
        Self {
            speed_m_per_s: 0.15,
            line_spacing_m: 0.2,
            trowel: sim::trowel::TrowelConfig::default(),
        }
    }
}

/// `[strategy]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrategySpec {
    /// `feedback`: the GFS's decisions drive the corrections; `naive`: a fixed number of
    /// full passes per layer, no corrections (the checks still run and are reported).
    pub kind: StrategyKind,
    /// Full spray passes of the GFRC layer (step I) in the naive strategy, at the default
    /// speed and stand-off.
    pub naive_gfrc_passes: usize,
    /// Full spray passes of the concrete layer (step III) in the naive strategy.
    pub naive_concrete_passes: usize,
    /// Production steps to run, in order (a prefix of I, II, III, IV).
    pub steps: Vec<String>,
    /// With `feedback`, also produce an identical panel (same seed) with the naive strategy
    /// and report it as the baseline.
    pub compare_naive: bool,
    /// Where the feedback strategy's first passes of a layer aim above its design thickness,
    /// as a fraction of the GFS's correction target (the middle of the tolerance band): 0 aims
    /// at the design, 1 at the middle of the band, a negative value below the design (the
    /// corrections, measured, then lay the rest).
    pub first_pass_aim: f64,
    /// The experimenter overrides the GFS's stops for human intervention (too much
    /// material, no convergence, open time) and goes on with the next step, to obtain
    /// samples of every step of a panel, as the study's robotic samples were made; every
    /// override is logged with the GFS's reason. A stop for unusable sensor data is never
    /// overridden.
    pub override_stops: bool,
}

impl Default for StrategySpec {
    fn default() -> Self {
        Self {
            kind: StrategyKind::Feedback,
            naive_gfrc_passes: 5,
            naive_concrete_passes: 9,
            steps: vec!["I".into(), "II".into(), "III".into(), "IV".into()],
            compare_naive: false,
            first_pass_aim: 0.5,
            override_stops: false,
        }
    }
}

/// The production strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrategyKind {
    /// The GFS decides.
    Feedback,
    /// Fixed passes without feedback.
    Naive,
}

/// `[robot]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSpec {
    /// Whether the arm is uncalibrated: its true pose differs from the reported one by the
    /// error model (about 0.5 mm absolute, 0.06 mm repeatability).
    pub pose_errors: bool,
    /// The arm's URDF, relative to the scenario file (default: the bundled ABB IRB
    /// 4600-60/2.05): a six-axis arm of OPW kinematics with a `tool0` frame, e.g. a cell's
    /// own description of its arm. Its collision geometry is what the cell's checks use:
    /// boxes, cylinders, capsules and spheres, and STL or OBJ meshes as their convex hulls
    /// (`package://` references resolve through `ROS_PACKAGE_PATH` or the file's
    /// directories, without ROS).
    pub urdf: Option<PathBuf>,
    /// What to do with a collision mesh of `urdf` that cannot be found: `"error"` (default)
    /// or `"skip"`, which runs without it; its link is then not checked for collisions, and
    /// the report and the summary list what was skipped (`robot.skipped_meshes`).
    pub missing_meshes: MissingMeshes,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self { pose_errors: true, urdf: None, missing_meshes: MissingMeshes::default() }
    }
}

/// `robot.missing_meshes`: the policy for collision meshes the URDF names but that cannot
/// be found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingMeshes {
    /// Loading the arm fails, naming the mesh and where it was searched.
    #[default]
    Error,
    /// The mesh is left out: its link goes unchecked against the cell's obstacles.
    Skip,
}

/// `[scan]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScanSpec {
    /// Distance of the rig's camera ring from the design surface, metres (study: about 0.4).
    pub standoff_m: f64,
    /// Frames averaged per camera and pose (study: 30).
    pub frames: usize,
    /// Overlap of neighbouring scan poses, as a fraction of the footprint.
    pub overlap: f64,
    /// Views of each area: 1, or 2 (a second pose set shifted so that every area is also
    /// seen obliquely, for wet concrete).
    pub views: usize,
    /// Seconds per scan pose for robot motion and settling (study: about 5 s per pose
    /// including the 1 s acquisition).
    pub pose_time_s: f64,
    /// The ToF cameras (every key optional: Helios2 defaults).
    pub camera: sim::tof::scene_file::CameraSpec,
    /// Whether the true camera mounts differ from the nominal ones by a seeded error.
    pub mount_errors: bool,
}

impl Default for ScanSpec {
    fn default() -> Self {
        Self {
            standoff_m: 0.4,
            frames: 30,
            overlap: 0.2,
            views: 1,
            pose_time_s: 5.0,
            camera: sim::tof::scene_file::CameraSpec::default(),
            mount_errors: true,
        }
    }
}

/// `[conditions]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConditionsSpec {
    /// Sensor temperature at the start, °C (the cameras' calibration temperature by default).
    pub sensor_temperature_c: Option<f64>,
    /// Linear sensor temperature drift, K per hour.
    pub temperature_drift_k_per_h: f64,
}

impl Default for ConditionsSpec {
    fn default() -> Self {
        Self {
            sensor_temperature_c: None,
            temperature_drift_k_per_h: 0.0,
        }
    }
}

/// `[commissioning]`: the camera calibrations the GFS runs before production. Reflectance
/// calibration always runs (the surface check needs reflectance).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommissioningSpec {
    /// Fit the depth error compensation from plane captures at known distances.
    pub depth_compensation: bool,
    /// Estimate each camera's mount (hand–eye) from the sphere target seen from many robot
    /// poses; without it the GFS knows the mounts from the drawing only.
    pub hand_eye: bool,
    /// Also run every thickness check with the uncalibrated camera models (drawing mounts,
    /// no depth compensation) and report both errors: the calibration's effect.
    pub compare_uncalibrated: bool,
    /// Robot poses per camera for the hand–eye calibration (sphere target views). Default
    /// 96: with 24 the mounts came out up to 0.94 mm / 0.11° off, with 96 within 0.43 mm /
    /// 0.041° of the mount that suits the reported intrinsics (scenarios/README.md,
    /// Calibration); the commissioning of four cameras then takes about two minutes of wall
    /// time on a 2-core machine.
    pub hand_eye_poses: usize,
    /// Frames averaged per calibration capture (plane, reflectance target, sphere target).
    pub calibration_frames: usize,
}

impl Default for CommissioningSpec {
    fn default() -> Self {
        Self {
            depth_compensation: false,
            hand_eye: false,
            compare_uncalibrated: false,
            hand_eye_poses: 96,
            calibration_frames: 10,
        }
    }
}

/// `[gfs]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GfsSpec {
    /// Reject near-orthogonal observations when the surface is wet: in the thickness
    /// fusion and in the surface check (training views included).
    pub wet_rejection: bool,
    /// Incidence below which wet observations are rejected, degrees (study: about 10).
    pub wet_min_incidence_deg: f64,
    /// Tool footprint: smaller regions trigger no action, square metres.
    pub footprint_m2: f64,
    /// Spatial sigma of the bilateral filter of the class probabilities, pixels.
    pub bilateral_sigma_px: f64,
    /// Correct each view's one-bounce multipath from its own measured surface
    /// (`gfs::multipath`) with the cameras' modulation frequencies. Off by default.
    pub multipath_correction: bool,
    /// The decision logic's limits.
    pub workflow: gfs::workflow::WorkflowConfig,
}

impl GfsSpec {
    /// The incidence below which wet observations are rejected, radians; `None` without
    /// the rejection.
    pub fn wet_min_incidence_rad(&self) -> Option<f64> {
        self.wet_rejection.then(|| self.wet_min_incidence_deg.to_radians())
    }
}

impl Default for GfsSpec {
    fn default() -> Self {
        Self {
            wet_rejection: true,
            wet_min_incidence_deg: 10.0,
            footprint_m2: 2.5e-3,
            bilateral_sigma_px: gfs::quality::QualityOptions::default().bilateral_sigma_px,
            multipath_correction: false,
            workflow: gfs::workflow::WorkflowConfig::default(),
        }
    }
}

/// `[classifiers]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassifierSpec {
    /// Whether the surface checks run at all (without them only thickness drives the loop).
    pub enabled: bool,
    /// Number of manual flat training samples made by the professional (study: 20, covering
    /// the six surface types).
    pub manual_samples: usize,
    /// Search radius of the features, metres (study: best about 15 mm).
    pub radius_m: f64,
    /// Hyper-parameter sets tried by the randomized search.
    pub search_iterations: usize,
    /// Largest number of training pixels per step.
    pub max_training_samples: usize,
    /// The manual professional's samples.
    pub manual: sim::manual::ManualConfig,
    /// Classifiers trained elsewhere, one model file per checked step, relative to the
    /// scenario file: from `gfs train` on a real cell's manual samples, or from an earlier
    /// run (`DIR/models/classifier_<step>.json`). The GFS then loads them instead of
    /// training its own, no manual samples are made (`manual_samples`, `radius_m`,
    /// `search_iterations`, `max_training_samples` and `manual` are not used, and the
    /// report has no `manual_flat_validation`), and each model's own radius is the
    /// surface check's. Every step the run checks needs its file.
    pub models: ModelFiles,
}

/// `[classifiers.models]`: a model file per checked step (`I`, `II`, `IV`).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFiles {
    /// Step I's (GFRC sprayed).
    #[serde(rename = "I")]
    pub i: Option<PathBuf>,
    /// Step II's (compacted).
    #[serde(rename = "II")]
    pub ii: Option<PathBuf>,
    /// Step IV's (trowelled).
    #[serde(rename = "IV")]
    pub iv: Option<PathBuf>,
}

impl ModelFiles {
    /// The file given for `step`, as written in the scenario.
    pub fn get(&self, step: gfs::steps::CheckedStep) -> Option<&Path> {
        use gfs::steps::CheckedStep;
        match step {
            CheckedStep::I => self.i.as_deref(),
            CheckedStep::II => self.ii.as_deref(),
            CheckedStep::IV => self.iv.as_deref(),
        }
    }

    /// Whether no file is given: the classifiers are trained in the run.
    pub fn is_empty(&self) -> bool {
        self.i.is_none() && self.ii.is_none() && self.iv.is_none()
    }
}

impl Default for ClassifierSpec {
    fn default() -> Self {
        Self {
            enabled: true,
            manual_samples: 20,
            radius_m: 0.015,
            search_iterations: 4,
            max_training_samples: 60_000,
            manual: sim::manual::ManualConfig::default(),
            models: ModelFiles::default(),
        }
    }
}

/// `[faults]`: faults planted in the simulated cell. The GFS is not told; its checks must
/// find them.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultSpec {
    /// Actual pump delivery over the set one (a miscalibrated or surging pump): the nozzle
    /// sprays this multiple of its configured flux. 1 is a healthy pump.
    pub pump_flow_factor: f64,
    /// The camera windows are splashed with slurry: an opaque grey film a few millimetres in
    /// front of every lens, so no camera sees the part.
    pub slurry_on_windows: bool,
}

impl Default for FaultSpec {
    fn default() -> Self {
        Self { pump_flow_factor: 1.0, slurry_on_windows: false }
    }
}

/// `[defects]`: after the work of the surface-checked steps it names (I, II, IV), the
/// experimenter has the robot work some patches of the panel badly on purpose (planted
/// surface faults, or sample panels), one extra pass each with the
/// tool mis-set as the professional mis-set it for the manual samples
/// ([`sim::manual::Defect::setting_factor`]): a sample panel then shows both surface types
/// in clear patches, as the study's samples did, not only the few marginal defects a good
/// production leaves (see [`crate::defects`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DefectSpec {
    /// Edge of a patch, metres: the panel is divided into the whole number of patches
    /// closest to it along each side.
    pub patch_size_m: f64,
    /// Probability that a patch is worked badly after a step.
    pub probability: f64,
    /// Range of the defects' severity, within `[0, 1]`.
    pub severity: [f64; 2],
    /// The steps whose work is spoiled: any of `"I"`, `"II"`, `"IV"`.
    pub steps: Vec<String>,
}

impl Default for DefectSpec {
    /// Patches of 12 cm, each spoiled with probability 0.3, severities of the manual
    /// samples (0.2 to 1), after each of steps I, II and IV.
    fn default() -> Self {
        Self {
            patch_size_m: 0.12,
            probability: 0.3,
            severity: [0.2, 1.0],
            steps: vec!["I".into(), "II".into(), "IV".into()],
        }
    }
}

/// `[outputs]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Thickness and quality maps as PNG.
    pub maps: bool,
    /// Fused thickness clouds as PLY.
    pub clouds: bool,
    /// The classifiers the run trained, as model files (`models/classifier_<step>.json`,
    /// the format `gfs train` writes): for `gfs classify` and `gfs surface`, or for another
    /// run's `classifiers.models`.
    pub models: bool,
    /// Every scan's views as the cell's camera scan directories
    /// (`scan_<step>_<k>/view_<nnn>_<camera>/`: meta.json, pose.json and the averaged
    /// depth, intensity and uncertainty, 3.7 MB a 640 × 480 view), for `gfs thickness --scan` and
    /// `gfs surface --scan` with the run's `calibration/` files and design exports, and
    /// `gfs_checks.sh`, the `gfs` commands that redo the run's checks from them.
    pub scans: bool,
    /// With `scans`, each view as the camera delivered it instead: its raw frames
    /// (`frame_<nn>_depth_c16.npy`, `_intensity.npy`, `_confidence.npy`, Coord3D_C16
    /// counts with meta.json's depth scale and offset; 1.8 MB a 640 × 480 frame, 55 MB a
    /// view of 30 frames), so that the `gfs` tools also redo the GFS's averaging.
    pub scan_frames: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self { maps: true, clouds: true, models: true, scans: false, scan_frames: false }
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        Self::load(Some(path), &[])
    }

    /// The built-in quickstart scenario.
    pub fn quickstart() -> Result<Self, ScenarioError> {
        Self::load(None, &[])
    }

    /// The scenario in `file` (the built-in quickstart without one) with `overrides` set
    /// over its values ([`crate::overrides`]), read and validated as a file is; errors name
    /// the file and, after an override, the keys set.
    pub fn load(file: Option<&Path>, overrides: &[Override]) -> Result<Self, ScenarioError> {
        let (text, origin, dir) = match file {
            Some(path) => (
                std::fs::read_to_string(path).map_err(|source| ScenarioError::Read { path: path.to_owned(), source })?,
                path.display().to_string(),
                path.parent().map(Path::to_path_buf).unwrap_or_default(),
            ),
            None => (QUICKSTART.to_owned(), "<built-in quickstart>".to_owned(), PathBuf::from(".")),
        };
        if overrides.is_empty() {
            return Self::from_str(&text, &origin, dir);
        }
        let mut table: toml::Table =
            text.parse().map_err(|e: toml::de::Error| ScenarioError::Parse { origin: origin.clone(), message: e.to_string() })?;
        crate::overrides::apply(&mut table, overrides).map_err(|source| ScenarioError::Override { origin: origin.clone(), source })?;
        let set: Vec<String> = overrides.iter().map(ToString::to_string).collect();
        let mut scenario = Self::from_table(&table, &format!("{origin} with --set {}", set.join(", ")), &dir)?;
        scenario.overrides = set;
        Ok(scenario)
    }

    /// Reads a scenario from an already parsed TOML table (e.g. with a sweep's values
    /// substituted); `dir` resolves relative paths. Errors name the key but no line: the
    /// table is not a file the user could look the line up in.
    pub fn from_table(table: &toml::Table, origin: &str, dir: &Path) -> Result<Self, ScenarioError> {
        let parsed = toml::Value::Table(table.clone()).try_into().map_err(|e: toml::de::Error| ScenarioError::Parse {
            origin: origin.to_owned(),
            message: e.message().to_owned(),
        });
        Self::validated(parsed?, origin, dir.to_owned())
    }

    fn from_str(text: &str, origin: &str, dir: PathBuf) -> Result<Self, ScenarioError> {
        let parsed = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_owned(),
            message: e.to_string(),
        });
        Self::validated(parsed?, origin, dir)
    }

    /// `self` read from `dir`, checked.
    fn validated(mut self, origin: &str, dir: PathBuf) -> Result<Self, ScenarioError> {
        self.dir = dir;
        self.validate(origin)?;
        Ok(self)
    }

    /// The classifiers of `[classifiers.models]`, read from their files, for every
    /// step this run checks (the scenario's check reads them to find a bad file before the
    /// run; the commissioning reads them again to use them); an error `(key, value, valid)` for a step the run checks
    /// without a file, or a file that cannot be read as that step's model. Empty when the
    /// classifiers are trained in the run.
    pub(crate) fn classifier_models(&self) -> Result<Vec<(gfs::steps::CheckedStep, gfs::model_file::SurfaceModel)>, (String, String, String)> {
        let files = &self.classifiers.models;
        if files.is_empty() {
            return Ok(Vec::new());
        }
        let mut models = Vec::new();
        for step in self.steps().into_iter().filter_map(gfs::steps::ProductionStep::surface_check) {
            let key = format!("classifiers.models.{}", step.name());
            let Some(file) = files.get(step) else {
                return Err((key, "missing".into(), format!("a model file: the run checks step {}'s surface (or no `[classifiers.models]`, to train the classifiers in the run)", step.name())));
            };
            let path = self.dir.join(file);
            let model = gfs::model_file::SurfaceModel::load(&path, Some(step))
                .map_err(|e| (key, format!("{:?}", path.display().to_string()), format!("a step {} model file ({e})", step.name())))?;
            models.push((step, model));
        }
        Ok(models)
    }

    /// The same experiment on another mould (the transfer panel).
    pub fn with_mould(&self, mould: MouldSpec) -> Self {
        Self { mould, transfer: None, ..self.clone() }
    }

    /// The same experiment with the naive strategy (the baseline of `compare_naive`).
    pub fn naive_baseline(&self) -> Self {
        let mut s = self.clone();
        s.strategy.kind = StrategyKind::Naive;
        s.strategy.compare_naive = false;
        s.transfer = None;
        s
    }

    /// The production steps to run.
    pub fn steps(&self) -> Vec<gfs::steps::ProductionStep> {
        use gfs::steps::ProductionStep;
        self.strategy
            .steps
            .iter()
            .filter_map(|s| ProductionStep::ALL.into_iter().find(|p| p.name() == s))
            .collect()
    }

    fn validate(&self, origin: &str) -> Result<(), ScenarioError> {
        let err = |key: &str, value: String, valid: &str| ScenarioError::Value {
            origin: origin.to_owned(),
            key: key.to_owned(),
            value,
            valid: valid.to_owned(),
        };
        if self.outputs.scan_frames && !self.outputs.scans {
            return Err(err("outputs.scan_frames", "true".into(), "false unless outputs.scans is true (it says how the scans are written)"));
        }
        let range = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(err(key, v.to_string(), &format!("a number in [{lo}, {hi}]")))
            }
        };
        let mould = |key: &str, m: &MouldSpec| {
            range(&format!("{key}.size_m[0]"), m.size_m[0], 0.05, 2.5)?;
            range(&format!("{key}.size_m[1]"), m.size_m[1], 0.05, 1.5)?;
            for (i, v) in m.centre_m.iter().enumerate() {
                range(&format!("{key}.centre_m[{i}]"), *v, -3.0, 3.0)?;
            }
            range(&format!("{key}.cell_m"), m.cell_m, 2e-4, 5e-3)?;
            if m.kind == MouldKind::Mesh && m.mesh.is_none() {
                return Err(err(&format!("{key}.mesh"), "missing".into(), "a mesh table with `path` for kind = \"mesh\""));
            }
            Ok(())
        };
        mould("mould", &self.mould)?;
        if let Some(t) = &self.transfer {
            mould("transfer.mould", &t.mould)?;
            if !self.classifiers.enabled {
                return Err(err("transfer", "given".into(), "classifiers.enabled = true (the transfer panel is there for the classifiers)"));
            }
        }
        range("design.tolerance_low_m", self.design.tolerance_low_m, -0.05, 0.0)?;
        range("design.tolerance_high_m", self.design.tolerance_high_m, 0.0, 0.05)?;
        if self.design.tolerance_high_m <= self.design.tolerance_low_m {
            return Err(err(
                "design.tolerance_high_m",
                self.design.tolerance_high_m.to_string(),
                "a band: above `design.tolerance_low_m`",
            ));
        }
        range("design.check_cell_m", self.design.check_cell_m, self.mould.cell_m, 0.05)?;
        range("design.normal_smoothing_m", self.design.normal_smoothing_m, 0.0, 0.5)?;
        range("strategy.first_pass_aim", self.strategy.first_pass_aim, -2.0, 2.0)?;
        let p = &self.process;
        range("process.spray.speed_m_per_s", p.spray.speed_m_per_s, 0.01, p.spray.nozzle.max_speed_m_per_s)?;
        range("process.spray.standoff_m", p.spray.standoff_m, p.spray.nozzle.min_standoff_m, p.spray.nozzle.max_standoff_m)?;
        range("process.spray.line_spacing_m", p.spray.line_spacing_m, 0.005, 0.5)?;
        // Gaussian footprints d apart sum to a layer that ripples by about
        // 2 exp(-2 pi^2 sigma^2 / d^2) of its mean: 58 % at 4 sigma, 90 % (bare stripes between
        // the lines) at 5. The commissioning's test rasters then miss their gauge.
        let widest = 4.0 * p.spray.nozzle.footprint_sigma_m(p.spray.standoff_m);
        if p.spray.line_spacing_m > widest {
            return Err(err(
                "process.spray.line_spacing_m",
                p.spray.line_spacing_m.to_string(),
                &format!("at most 4 footprint sigmas at the stand-off ({widest:.3} m): lines farther apart leave bare stripes"),
            ));
        }
        if let Some(d) = p.spray.correction_standoff_m {
            // Within the GFS's nozzle limits (`gfs::deposition::NozzleLimits`: 0.2-0.5 m)
            // and the nozzle's own.
            let (lo, hi) = (p.spray.nozzle.min_standoff_m.max(0.2), p.spray.nozzle.max_standoff_m.min(0.5));
            range("process.spray.correction_standoff_m", d, lo, hi)?;
        }
        if let Some(sigma) = p.spray.follow_relief_m {
            // At least two mould cells (a smoother path than the grid), at most a metre.
            range("process.spray.follow_relief_m", sigma, 2.0 * self.mould.cell_m, 1.0)?;
        }
        range("process.compaction.speed_m_per_s", p.compaction.speed_m_per_s, 0.01, 2.0)?;
        range("process.compaction.line_spacing_m", p.compaction.line_spacing_m, 0.005, 0.5)?;
        range("process.trowel.speed_m_per_s", p.trowel.speed_m_per_s, 0.01, 2.0)?;
        range("process.trowel.line_spacing_m", p.trowel.line_spacing_m, 0.005, 0.5)?;
        for (key, passes) in [
            ("strategy.naive_gfrc_passes", self.strategy.naive_gfrc_passes),
            ("strategy.naive_concrete_passes", self.strategy.naive_concrete_passes),
        ] {
            if !(1..=30).contains(&passes) {
                return Err(err(key, passes.to_string(), "1 to 30"));
            }
        }
        let names: Vec<&str> = gfs::steps::ProductionStep::ALL.iter().map(|s| s.name()).collect();
        let steps = &self.strategy.steps;
        if steps.is_empty() || steps.len() > 4 || steps.iter().zip(&names).any(|(a, b)| a != b) {
            return Err(err(
                "strategy.steps",
                format!("{steps:?}"),
                "a non-empty prefix of [\"I\", \"II\", \"III\", \"IV\"]",
            ));
        }
        range("scan.standoff_m", self.scan.standoff_m, 0.2, 1.5)?;
        if !(1..=200).contains(&self.scan.frames) {
            return Err(err("scan.frames", self.scan.frames.to_string(), "1 to 200"));
        }
        range("scan.overlap", self.scan.overlap, 0.0, 0.8)?;
        if !(6..=100).contains(&self.commissioning.hand_eye_poses) {
            return Err(err("commissioning.hand_eye_poses", self.commissioning.hand_eye_poses.to_string(), "6 to 100"));
        }
        if !(1..=100).contains(&self.commissioning.calibration_frames) {
            return Err(err("commissioning.calibration_frames", self.commissioning.calibration_frames.to_string(), "1 to 100"));
        }
        if !(1..=2).contains(&self.scan.views) {
            return Err(err("scan.views", self.scan.views.to_string(), "1 or 2"));
        }
        range("scan.pose_time_s", self.scan.pose_time_s, 1.0, 60.0)?;
        if let Some(t) = self.conditions.sensor_temperature_c {
            range("conditions.sensor_temperature_c", t, -10.0, 80.0)?;
        }
        range("conditions.temperature_drift_k_per_h", self.conditions.temperature_drift_k_per_h, -20.0, 20.0)?;
        range("faults.pump_flow_factor", self.faults.pump_flow_factor, 0.1, 10.0)?;
        if let Some(d) = &self.defects {
            range("defects.patch_size_m", d.patch_size_m, 0.02, 1.0)?;
            range("defects.probability", d.probability, 0.0, 1.0)?;
            range("defects.severity[0]", d.severity[0], 0.0, 1.0)?;
            range("defects.severity[1]", d.severity[1], d.severity[0], 1.0)?;
            if let Some(bad) = d.steps.iter().find(|s| gfs::steps::CheckedStep::parse(s).is_err()) {
                return Err(err("defects.steps", format!("{bad:?}"), "steps with a surface check: \"I\", \"II\" or \"IV\""));
            }
        }
        range("gfs.wet_min_incidence_deg", self.gfs.wet_min_incidence_deg, 0.0, 45.0)?;
        range("gfs.footprint_m2", self.gfs.footprint_m2, 1e-6, 0.5)?;
        range("gfs.bilateral_sigma_px", self.gfs.bilateral_sigma_px, 0.5, 50.0)?;
        self.gfs
            .workflow
            .validate()
            .map_err(|e| err("gfs.workflow", e.to_string(), "valid workflow limits"))?;
        let c = &self.classifiers;
        if c.enabled && c.models.is_empty() && !(6..=60).contains(&c.manual_samples) {
            return Err(err(
                "classifiers.manual_samples",
                c.manual_samples.to_string(),
                "6 to 60 (at least one desired and one undesired sample per checked step)",
            ));
        }
        range("classifiers.radius_m", c.radius_m, 0.002, 0.2)?;
        // The radius of the surface check: the classifiers' own when they are loaded.
        let mut radii = vec![("classifiers.radius_m".to_owned(), c.radius_m)];
        if c.enabled && !c.models.is_empty() {
            radii = self.classifier_models().map_err(|(key, value, valid)| err(&key, value, &valid))?.into_iter().map(|(step, model)| (format!("classifiers.models.{}", step.name()), model.radius_m)).collect();
        }
        // The surface check judges only the cells a radius inside the outline.
        for (key, m) in std::iter::once(("mould", &self.mould)).chain(self.transfer.as_ref().map(|t| ("transfer.mould", &t.mould))) {
            let narrowest = m.size_m[0].min(m.size_m[1]);
            for (radius_key, radius_m) in radii.iter().filter(|_| c.enabled) {
                if 2.0 * radius_m >= narrowest {
                    return Err(err(
                        radius_key,
                        if radius_key.starts_with("classifiers.models") { format!("a model of radius {radius_m} m") } else { radius_m.to_string() },
                        &format!("less than half of `{key}.size_m`'s shorter side, {narrowest} m (the surface check judges only the cells a radius inside the outline)"),
                    ));
                }
            }
        }
        if c.search_iterations == 0 {
            return Err(err("classifiers.search_iterations", "0".into(), "at least 1"));
        }
        self.validate_process_models(origin)
    }

    /// The simulator's own range checks of the tables this file passes to it, run here so
    /// that a bad value stops the run before it starts (not in step II, with step I's maps
    /// written), and named by its key in this file: the simulator's
    /// `roller.width_m` is this file's `process.compaction.roller.width_m`.
    fn validate_process_models(&self, origin: &str) -> Result<(), ScenarioError> {
        let value = |table: &str, key: &str, value: String, valid: String| {
            // The simulator names a key after its own table (`roller.`, `nozzle.`, ...).
            let within = key.split_once('.').map_or(key, |(_, rest)| rest);
            ScenarioError::Value { origin: origin.to_owned(), key: format!("{table}.{within}"), value, valid }
        };
        let process = |table: &'static str| {
            move |e: sim::error::ProcessError| match e {
                sim::error::ProcessError::Parameter { name, value: v, valid } => value(table, name, v.to_string(), valid.to_owned()),
                other => ScenarioError::Value {
                    origin: origin.to_owned(),
                    key: table.to_owned(),
                    value: other.to_string(),
                    valid: "valid parameters".into(),
                },
            }
        };
        self.material.validate().map_err(process("material"))?;
        self.mould.irregular.validate().map_err(process("mould.irregular"))?;
        if let Some(t) = &self.transfer {
            t.mould.irregular.validate().map_err(process("transfer.mould.irregular"))?;
        }
        self.design.model().validate().map_err(process("design"))?;
        let p = &self.process;
        p.spray.nozzle.validate().map_err(process("process.spray.nozzle"))?;
        let mut faulty = p.spray.nozzle.clone();
        faulty.flux_kg_per_s *= self.faults.pump_flow_factor;
        faulty.validate().map_err(|e| ScenarioError::Value {
            origin: origin.to_owned(),
            key: "faults.pump_flow_factor".into(),
            value: self.faults.pump_flow_factor.to_string(),
            valid: format!("a factor that leaves the nozzle valid ({e})"),
        })?;
        p.compaction.roller.validate().map_err(process("process.compaction.roller"))?;
        p.trowel.trowel.validate().map_err(process("process.trowel.trowel"))?;
        let manual = &self.classifiers.manual;
        manual.validate().map_err(process("classifiers.manual"))?;
        manual.judgement.validate().map_err(process("classifiers.manual.judgement"))?;
        self.scan.camera.config().map_err(|e| match e {
            sim::tof::TofError::OutOfRange { key, value: v, valid } => value("scan.camera", &key, v.to_string(), valid),
            sim::tof::TofError::UnknownValue { key, value: v, valid } => value("scan.camera", &key, format!("{v:?}"), format!("one of {valid}")),
            other => ScenarioError::Value {
                origin: origin.to_owned(),
                key: "scan.camera".into(),
                value: other.to_string(),
                valid: "a valid camera".into(),
            },
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quickstart_parses_and_validates() {
        let s = Scenario::quickstart().expect("the built-in scenario is valid");
        assert_eq!(s.scenario.name, "quickstart");
        assert_eq!(s.steps().len(), 4);
    }

    #[test]
    fn every_shipped_scenario_parses_and_describes_itself() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut names = Vec::new();
        for entry in std::fs::read_dir(dir).expect("scenarios/") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "toml") && path.file_name().is_some_and(|n| n != "Cargo.toml") {
                let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
                assert!(!s.scenario.description.is_empty(), "{} has no description", path.display());
                assert_eq!(path.file_stem().and_then(|n| n.to_str()), Some(s.scenario.name.as_str()));
                names.push(s.scenario.name);
            }
        }
        names.sort();
        let expected = [
            "calibration",
            "calibration_wet_irregular",
            "classifier_transfer",
            "quickstart",
            "thickness_convergence_flat",
            "thickness_convergence_irregular",
            "wet_two_views",
        ];
        assert_eq!(names, expected);
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_key() {
        let bad = QUICKSTART.replace("[mould]", "[mould]\ncolour = \"grey\"");
        let err = Scenario::from_str(&bad, "x.toml", PathBuf::new()).expect_err("unknown key");
        assert!(err.to_string().contains("colour"), "{err}");
        let bad = QUICKSTART.replace("frames = 30", "frames = 0");
        let err = Scenario::from_str(&bad, "x.toml", PathBuf::new()).expect_err("zero frames");
        assert!(err.to_string().contains("scan.frames"), "{err}");
        for (table, line, key) in [
            ("[design]", "normal_smoothing_m = -0.01", "design.normal_smoothing_m"),
            ("[strategy]", "first_pass_aim = 3.0", "strategy.first_pass_aim"),
            ("[process.spray]", "correction_standoff_m = 0.15", "process.spray.correction_standoff_m"),
            ("[process.spray]", "follow_relief_m = 0.0", "process.spray.follow_relief_m"),
        ] {
            let bad = QUICKSTART.replace(table, &format!("{table}\n{line}"));
            let err = Scenario::from_str(&bad, "x.toml", PathBuf::new()).expect_err(key);
            assert!(err.to_string().contains(key), "{err}");
        }
        for (line, key) in [
            ("steps = [\"III\"]", "defects.steps"),
            ("severity = [0.8, 0.5]", "defects.severity[1]"),
            ("probability = 1.5", "defects.probability"),
        ] {
            let bad = format!("{QUICKSTART}\n[defects]\n{line}\n");
            let err = Scenario::from_str(&bad, "x.toml", PathBuf::new()).expect_err(key);
            assert!(err.to_string().contains(key), "{err}");
        }
        // Raw frames say how the scans are written: without scans, an error naming it.
        let frames = format!("{QUICKSTART}\n[outputs]\nscan_frames = true\n");
        let err = Scenario::from_str(&frames, "x.toml", PathBuf::new()).expect_err("frames without scans");
        assert!(err.to_string().contains("outputs.scan_frames"), "{err}");
        assert!(Scenario::from_str(&format!("{frames}scans = true\n"), "x.toml", PathBuf::new()).is_ok());
        let planted = format!("{QUICKSTART}\n[defects]\nsteps = [\"II\"]\n");
        let s = Scenario::from_str(&planted, "x.toml", PathBuf::new()).expect("a valid [defects] table");
        assert_eq!(s.defects.map(|d| d.steps), Some(vec!["II".to_owned()]));
    }

    /// The simulator's tables are checked when the file is read, under this file's keys:
    /// before, a bad roller width stopped the run in step II with step I's maps written,
    /// and the message named `roller.width_m`.
    #[test]
    fn classifier_model_files_are_read_with_the_scenario_and_every_checked_step_needs_one() {
        let load = |sets: &[&str]| {
            let o: Vec<Override> = sets.iter().map(|s| s.parse().expect("override")).collect();
            Scenario::load(None, &o).map(|_| ()).map_err(|e| e.to_string())
        };
        // A file that is not there names the key and the path.
        let err = load(&["classifiers.models.I=\"no/such/model.json\""]).expect_err("missing file");
        assert!(err.contains("`classifiers.models.I`") && err.contains("no/such/model.json") && err.contains("cannot read model"), "{err}");
        // Step II's file alone, while the run checks step I too: step I's key is named.
        let err = load(&["strategy.steps=[\"I\", \"II\"]", "classifiers.models.II=\"no/such/model.json\""]).expect_err("no step I file");
        assert!(err.contains("`classifiers.models.I` is missing") && err.contains("checks step I's surface"), "{err}");
        // Step III has no surface check, so no classifier.
        let err = load(&["classifiers.models.III=\"model.json\""]).expect_err("step III");
        assert!(err.contains("III") && err.contains("expected one of `I`, `II`, `IV`"), "{err}");
        // Without surface checks the files are not needed, nor read.
        assert_eq!(load(&["classifiers.enabled=false", "classifiers.models.I=\"no/such/model.json\""]), Ok(()));
    }

    #[test]
    fn the_simulators_tables_are_checked_on_reading_under_the_files_keys() {
        for (set, key) in [
            ("design.gfrc_thickness_m=0.0", "`design.gfrc_thickness_m` is 0"),
            ("design.concrete_thickness_m=0.5", "`design.concrete_thickness_m` is 0.5"),
            ("material.open_time_s=-1.0", "`material.open_time_s` is -1"),
            ("mould.irregular.rms_height_m=1.0", "`mould.irregular.rms_height_m` is 1"),
            ("process.spray.nozzle.flux_kg_per_s=-1.0", "`process.spray.nozzle.flux_kg_per_s` is -1"),
            ("process.spray.nozzle.clumps.rate_per_s=1e9", "`process.spray.nozzle.clumps.rate_per_s` is 1000000000"),
            ("process.compaction.roller.width_m=-1.0", "`process.compaction.roller.width_m` is -1"),
            ("process.trowel.trowel.width_m=5.0", "`process.trowel.trowel.width_m` is 5"),
            ("classifiers.manual.hand.standoff_m=3.0", "`classifiers.manual.hand.standoff_m` is 3"),
            ("classifiers.manual.judgement.radius_m=1.0", "`classifiers.manual.judgement.radius_m` is 1"),
            ("scan.camera.hfov_deg=500.0", "`scan.camera.hfov_deg` is 500"),
            ("scan.camera.mode=\"fast\"", "`scan.camera.mode` is \"fast\""),
        ] {
            let o: Override = set.parse().expect("override");
            let err = Scenario::load(None, &[o]).expect_err(set).to_string();
            assert!(err.contains(key) && err.contains("quickstart"), "{set}: {err}");
        }
        // Values each in range that together leave nothing to do, found at the edges of the
        // ranges: they stopped the run at its first check or in commissioning.
        for (sets, key) in [
            (&["design.tolerance_low_m=0.0", "design.tolerance_high_m=0.0"][..], "`design.tolerance_high_m` is 0"),
            (&["process.spray.line_spacing_m=0.5"][..], "`process.spray.line_spacing_m` is 0.5, expected at most 4 footprint sigmas"),
            (&["classifiers.radius_m=0.2"][..], "`classifiers.radius_m` is 0.2, expected less than half of `mould.size_m`"),
        ] {
            let o: Vec<Override> = sets.iter().map(|s| s.parse().expect("override")).collect();
            let err = Scenario::load(None, &o).expect_err(key).to_string();
            assert!(err.contains(key), "{sets:?}: {err}");
        }
        let mut strong = Scenario::quickstart().expect("quickstart");
        strong.process.spray.nozzle.flux_kg_per_s = 1.0;
        strong.faults.pump_flow_factor = 10.0;
        let err = strong.validate("x.toml").expect_err("10 kg/s").to_string();
        assert!(err.contains("faults.pump_flow_factor") && err.contains("nozzle.flux_kg_per_s"), "{err}");
    }
}
