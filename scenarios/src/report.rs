//! The run report (`report.json`) and the short summary on the terminal.
//!
//! Keys (stable; sweeps collect metrics by these paths):
//! - `thickness.<step>` for steps I and III: `iterations` (thickness checks that asked for
//!   more material), `fraction_within_tolerance`, `fraction_too_little` and
//!   `fraction_too_much` (true, at the end), `rmse_mm` (GFS versus
//!   true deviation at the last check), `material_used_over_design`, and every `checks` entry;
//! - `classification.<step>.<sample set>` for classifiers I, II, IV and the sample sets
//!   `manual_flat_validation`, `robotic_flat`, `robotic_irregular`: `accuracy_before` and
//!   `accuracy_after` the bilateral filter and `accuracy_after_footprint` the footprint
//!   filter too (mean per-class recall), `images`, `confusion` (pixel counts before
//!   post-processing, truth desired / undesired by row), and for the robotic sets `checks`
//!   (per surface check: `time_s`, `images`, `accuracy_before`, `undesired_fraction`,
//!   `confusion`);
//! - `commissioning.classifiers`: per checked step, whether its classifier was `trained` in
//!   the run (and the model file it wrote, under `models/`) or `loaded` from
//!   `classifiers.models` (the file read; no `manual_flat_validation` then), and its radius;
//! - `commissioning.depth_compensation` and `commissioning.hand_eye` (per camera, when
//!   calibrated) and, per thickness check, `error_uncalibrated` next to `error` (with
//!   `commissioning.compare_uncalibrated`);
//! - `decisions`: the workflow's decisions with reasons and simulated times;
//! - `deliberate_defects` (with `[defects]`): the patches the experimenter spoiled;
//! - `timing`: wall time per stage (commissioning's under `timing.commissioning`), simulated
//!   time per step;
//! - `baseline` (with `strategy.compare_naive`) and `transfer` (with `[transfer]`): the other
//!   panel's `outcome`, `thickness`, `decisions`, `material` and simulated time, same keys.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use gfs::deposition::{DepositionRelation, TestPass};
use gfs::metrics::ConfusionMatrix;
use gfs::steps::{CheckedStep, ProductionStep};
use gfs::thickness::ClassAreas;
use gfs::workflow::{Decision, Instruction};
use serde::Serialize;
use sim::material::Layer;

use crate::cell::Cell;
use crate::defects::PlannedDefect;
use crate::metrics::{self, ThicknessError};
use crate::scenario::Scenario;

/// One thickness check.
#[derive(Debug, Clone, Serialize)]
pub struct ThicknessCheckReport {
    /// Index of the check within the step.
    pub iteration: usize,
    /// The GFS's decision.
    pub decision: String,
    /// Area per class as the GFS measured it.
    pub gfs_areas_m2: ClassAreas,
    /// GFS versus true deviation.
    pub error: ThicknessError,
    /// The same scan fused with the uncalibrated camera models (drawing mounts, no depth
    /// compensation), versus the true deviation (`commissioning.compare_uncalibrated`).
    pub error_uncalibrated: Option<ThicknessError>,
    /// True share of the mould within tolerance at the time of the check.
    pub true_fraction_within_tolerance: f64,
    /// True share of the mould too thin at the time of the check.
    pub true_fraction_too_little: f64,
    /// True share of the mould too thick at the time of the check.
    pub true_fraction_too_much: f64,
    /// The directory with its maps and cloud.
    pub outputs: String,
}

/// The thickness outcome of a step.
#[derive(Debug, Clone, Serialize)]
pub struct ThicknessSummary {
    /// Thickness checks that asked for more material.
    pub iterations: usize,
    /// True share of the mould within tolerance at the end of the run, after every later
    /// step (layer I after its compaction, layer III after its trowelling where the run goes
    /// on to step IV); each check's
    /// own share is its `true_fraction_within_tolerance`.
    pub fraction_within_tolerance: f64,
    /// True share of the mould too thin at the end of the run.
    pub fraction_too_little: f64,
    /// True share of the mould too thick at the end of the run.
    pub fraction_too_much: f64,
    /// GFS versus true deviation at the last check, mm.
    pub rmse_mm: f64,
    /// Sprayed material over the design volume of the layer.
    pub material_used_over_design: f64,
    /// Every check.
    pub checks: Vec<ThicknessCheckReport>,
}

impl ThicknessSummary {
    /// The summary's words for the true share within tolerance: at the end of the run and,
    /// if the step was checked, at its last check.
    fn within_tolerance(&self) -> String {
        let end = format!(
            "{:.1} % within tolerance at the end of the run, {:.1} % too thin, {:.1} % too thick",
            self.fraction_within_tolerance * 100.0,
            self.fraction_too_little * 100.0,
            self.fraction_too_much * 100.0
        );
        match self.checks.last() {
            Some(c) => format!("{end} ({:.1} % at the step's last check; true thickness)", c.true_fraction_within_tolerance * 100.0),
            None => format!("{end} (true thickness)"),
        }
    }
}

/// One classifier on one sample set.
#[derive(Debug, Clone, Serialize)]
pub struct ClassificationScore {
    /// The classifier's step.
    pub step: String,
    /// The sample set.
    pub sample_set: String,
    /// Mean per-class recall before post-processing.
    pub accuracy_before: f64,
    /// After the bilateral filter, the study's post-processing of the probabilities. For
    /// the manual validation, the held-out pixels filtered among themselves (the training
    /// blocks blanked, `gfs::quality::held_out_confusion`) and pooled over the images.
    pub accuracy_after: Option<f64>,
    /// After the bilateral and the footprint filter: the map at the tool's scale that
    /// drives the actions. Patches smaller than the footprint are merged into their
    /// surroundings, so against pixel-scale labels this is expected to be lower. Not for
    /// the manual validation, whose held-out blocks cut the patches.
    pub accuracy_after_footprint: Option<f64>,
    /// Images scored.
    pub images: usize,
    /// Pixels before post-processing, summed over the images: truth (row: desired,
    /// undesired) by prediction. Shows which class the errors fall in and how much of the
    /// set the professional judged undesired.
    pub confusion: ConfusionMatrix,
    /// The robotic sets' scores per surface check, in order (empty for the manual
    /// validation): how the accuracy changes as the GFS has the surface worked again.
    pub checks: Vec<CheckScore>,
}

/// The classification score of one surface check's views.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckScore {
    /// Simulated time of the check, seconds.
    pub time_s: f64,
    /// Views scored.
    pub images: usize,
    /// Mean per-class recall before post-processing, averaged over the views.
    pub accuracy_before: f64,
    /// Share of the scored pixels the professional judged undesired.
    pub undesired_fraction: f64,
    /// Pixels before post-processing, summed over the views.
    pub confusion: ConfusionMatrix,
}

/// How the GFS got a classifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClassifierOrigin {
    /// Trained from the run's manual samples; its file is the model the run wrote, relative
    /// to the output directory.
    Trained,
    /// Loaded from `classifiers.models`; its file is the one read.
    Loaded,
}

/// Where the GFS's classifier of one checked step came from.
#[derive(Debug, Clone, Serialize)]
pub struct ClassifierSource {
    /// The checked step (`I`, `II`, `IV`).
    pub step: String,
    /// Trained in the run or loaded from a file.
    pub source: ClassifierOrigin,
    /// The model file, if any (a run with `outputs.models = false` writes none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// The features' search radius, metres.
    pub radius_m: f64,
}

/// The commissioning's results.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CommissioningReport {
    /// RMS of the log residual of the reflectance fit.
    pub reflectance_rms_log_residual: f64,
    /// The fitted deposition relation.
    pub deposition: Option<DepositionRelation>,
    /// The test passes it was fitted to.
    pub test_passes: Vec<TestPass>,
    /// Held-out accuracy of each classifier on the manual samples.
    pub manual_validation: Vec<ClassificationScore>,
    /// Where each surface classifier came from and its file.
    pub classifiers: Vec<ClassifierSource>,
    /// Depth error compensation per camera (`commissioning.depth_compensation`).
    pub depth_compensation: Vec<DepthCompensationReport>,
    /// Hand–eye calibration per camera (`commissioning.hand_eye`).
    pub hand_eye: Vec<HandEyeReport>,
}

/// The depth error compensation of one camera: residual of the plane captures against the
/// true planes before and after the fitted compensation.
#[derive(Debug, Clone, Serialize)]
pub struct DepthCompensationReport {
    /// Camera.
    pub camera: String,
    /// Plane captures fitted.
    pub captures: usize,
    /// RMS depth residual before compensation, mm.
    pub rms_before_mm: f64,
    /// RMS depth residual after compensation, mm.
    pub rms_after_mm: f64,
    /// Fitted period of the cyclic error, mm.
    pub cycle_period_mm: f64,
}

/// The hand–eye calibration of one camera, scored against the true mount.
#[derive(Debug, Clone, Serialize)]
pub struct HandEyeReport {
    /// Camera.
    pub camera: String,
    /// Robot poses planned, reached, and views in which spheres were fitted.
    pub poses_planned: usize,
    /// Poses the robot reached.
    pub poses_reached: usize,
    /// Sphere centres used (point observations).
    pub observations: usize,
    /// Drawing (nominal) mount versus the true mount: translation, mm.
    pub nominal_error_mm: f64,
    /// Drawing mount versus the true mount: rotation, degrees.
    pub nominal_error_deg: f64,
    /// Estimated mount versus the true mount: translation, mm.
    pub estimated_error_mm: f64,
    /// Estimated mount versus the true mount: rotation, degrees.
    pub estimated_error_deg: f64,
    /// Rotation equivalent to the camera's factory intrinsics error (true versus reported
    /// lens, best-fit over the central field): a fit with the reported intrinsics absorbs it
    /// into the mount, so it is part of `estimated_error_deg`. Degrees.
    pub lens_rotation_deg: f64,
    /// Estimated mount versus the true mount turned by that rotation (the mount that is right
    /// for the reported intrinsics): translation, mm.
    pub lens_corrected_error_mm: f64,
    /// The same, rotation, degrees.
    pub lens_corrected_error_deg: f64,
    /// RMS residual of the sphere centres in the base frame, mm.
    pub rms_residual_mm: f64,
    /// Largest residual, mm.
    pub max_residual_mm: f64,
    /// First-order standard uncertainty of the translation (norm over the axes), mm.
    pub translation_sigma_mm: f64,
    /// First-order standard uncertainty of the rotation (norm over the axes), degrees.
    pub rotation_sigma_deg: f64,
}

/// A patch the experimenter had the robot spoil (`[defects]`).
#[derive(Debug, Clone, Serialize)]
pub struct DeliberateDefectEntry {
    /// Simulated time when it was made, seconds.
    pub time_s: f64,
    /// The step whose work it spoiled.
    pub step: String,
    /// The defect.
    pub defect: String,
    /// Its severity, `[0, 1]`.
    pub severity: f64,
    /// The patch, world `[[min x, min y], [max x, max y]]`, metres.
    pub area_m: [[f64; 2]; 2],
}

impl DeliberateDefectEntry {
    /// The entry of a patch spoiled after `step` at `time_s`.
    pub fn new(time_s: f64, step: ProductionStep, planned: &PlannedDefect) -> Self {
        let a = &planned.area;
        Self {
            time_s,
            step: step.name().to_owned(),
            defect: format!("{:?}", planned.defect),
            severity: planned.severity,
            area_m: [[a.min_x_m, a.min_y_m], [a.max_x_m, a.max_y_m]],
        }
    }
}

/// One logged decision.
#[derive(Debug, Clone, Serialize)]
pub struct DecisionEntry {
    /// Simulated time, seconds.
    pub time_s: f64,
    /// Step.
    pub step: String,
    /// Corrective iteration.
    pub iteration: usize,
    /// What was decided.
    pub decision: String,
    /// Why.
    pub reason: String,
    /// The full instruction.
    pub instruction: Instruction,
}

impl From<&Decision> for DecisionEntry {
    fn from(d: &Decision) -> Self {
        Self {
            time_s: d.time_s,
            step: d.step.name().to_owned(),
            iteration: d.iteration,
            decision: d.instruction.summary(),
            reason: d.reason.clone(),
            instruction: d.instruction.clone(),
        }
    }
}

/// Time spent per step.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StepRecord {
    /// Robot time working the part, simulated seconds.
    pub robot_s: f64,
    /// Scanning time, simulated seconds.
    pub scan_s: f64,
    /// Full and corrective tool passes.
    pub passes: usize,
    /// Scans.
    pub scans: usize,
    /// Wall time of simulating the scans' ToF frames, seconds (the simulator's own cost).
    pub acquisition_wall_s: f64,
    /// Wall time of the GFS averaging each view's frames as they arrive, seconds.
    pub averaging_wall_s: f64,
    /// Wall time of georeferencing the views and of the thickness checks, seconds.
    pub thickness_wall_s: f64,
    /// Wall time of the surface checks, seconds.
    pub surface_wall_s: f64,
}

/// Wall times of commissioning's stages, seconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CommissioningTiming {
    /// Depth compensation, reflectance and hand-eye calibration.
    pub calibration_wall_s: f64,
    /// The deposition test passes and the fit of their relation.
    pub test_passes_wall_s: f64,
    /// Making, labelling and imaging the manual samples.
    pub manual_samples_wall_s: f64,
    /// Training the classifiers and scoring them on the held-out pixels (or loading them,
    /// with `classifiers.models`).
    pub training_wall_s: f64,
}

/// Timing of the run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timing {
    /// Wall time of commissioning (calibration, test passes, training), seconds.
    pub commissioning_wall_s: f64,
    /// Commissioning's stages.
    pub commissioning: CommissioningTiming,
    /// Wall time of the whole run, seconds.
    pub total_wall_s: f64,
    /// Simulated time of the production, seconds.
    pub simulated_s: f64,
    /// Per step.
    pub steps: BTreeMap<String, StepRecord>,
}

impl Timing {
    /// The record of a step.
    pub fn step(&mut self, step: ProductionStep) -> &mut StepRecord {
        self.steps.entry(step.name().to_owned()).or_default()
    }

    /// Adds measured GFS wall time.
    pub fn add_wall(&mut self, step: ProductionStep, thickness_s: f64, surface_s: f64) {
        let r = self.step(step);
        r.thickness_wall_s += thickness_s;
        r.surface_wall_s += surface_s;
    }
}

/// Material balance.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MaterialReport {
    /// Material that left the nozzle, kg.
    pub sprayed_kg: f64,
    /// Material that stayed on the part, kg.
    pub deposited_kg: f64,
    /// Steps that worked material past its open time, with the share that had set.
    pub worked_after_open_time: Vec<(String, f64)>,
}

/// Robot figures.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RobotReport {
    /// Linear moves that could not reach their requested speed.
    pub speed_warnings: usize,
    /// Smallest clearance over the work's rasters of the arm, the tool and the camera rig to
    /// the cell's obstacles (the floor, the table and the mould with the part at its
    /// greatest design thickness), metres; a roller's or trowel's own contact with the part
    /// and the table is left out, as they press on it.
    pub min_clearance_m: Option<f64>,
    /// Collision meshes of the scenario's URDF that were not found and left out
    /// (`robot.missing_meshes = "skip"`): their links were not checked.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub skipped_meshes: Vec<SkippedMeshReport>,
}

/// A collision mesh left out of the checks.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SkippedMeshReport {
    /// The link that names it.
    pub link: String,
    /// The mesh as the URDF writes it.
    pub uri: String,
}

/// Another panel produced by the same commissioned cell: the naive baseline or the transfer
/// panel.
#[derive(Debug, Clone, Serialize)]
pub struct PanelReport {
    /// The mould's kind.
    pub mould: String,
    /// The strategy.
    pub strategy: String,
    /// How its production ended.
    pub outcome: String,
    /// Thickness outcome per checked step.
    pub thickness: BTreeMap<String, ThicknessSummary>,
    /// The workflow's decisions.
    pub decisions: Vec<DecisionEntry>,
    /// The patches the experimenter had the robot spoil on purpose.
    pub deliberate_defects: Vec<DeliberateDefectEntry>,
    /// Material.
    pub material: MaterialReport,
    /// Simulated time of its production, seconds.
    pub simulated_s: f64,
}

/// `report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The scenario's name.
    pub scenario: String,
    /// What it shows.
    pub description: String,
    /// Its seed.
    pub seed: u64,
    /// The keys set over the scenario file's values (`spraycell run --set`), as
    /// `key = value`; empty for the file as written.
    pub overrides: Vec<String>,
    /// How the production ended.
    pub outcome: String,
    /// Commissioning.
    pub commissioning: CommissioningReport,
    /// Thickness outcome per checked step.
    pub thickness: BTreeMap<String, ThicknessSummary>,
    /// Classification accuracy per classifier and sample set.
    pub classification: BTreeMap<String, BTreeMap<String, ClassificationScore>>,
    /// The workflow's decisions.
    pub decisions: Vec<DecisionEntry>,
    /// Timing.
    pub timing: Timing,
    /// Material.
    pub material: MaterialReport,
    /// Robot.
    pub robot: RobotReport,
    /// The patches the experimenter had the robot spoil on purpose (`[defects]`).
    pub deliberate_defects: Vec<DeliberateDefectEntry>,
    /// The naive strategy on an identical panel, when asked for.
    pub baseline: Option<PanelReport>,
    /// The transfer panel, when the scenario has one.
    pub transfer: Option<PanelReport>,
    #[serde(skip)]
    sprayed_by_step: BTreeMap<String, f64>,
}

impl Report {
    /// An empty report for `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            scenario: scenario.scenario.name.clone(),
            description: scenario.scenario.description.clone(),
            seed: scenario.scenario.seed,
            overrides: scenario.overrides.clone(),
            outcome: String::new(),
            commissioning: CommissioningReport::default(),
            thickness: BTreeMap::new(),
            classification: BTreeMap::new(),
            decisions: Vec::new(),
            timing: Timing::default(),
            material: MaterialReport::default(),
            robot: RobotReport::default(),
            deliberate_defects: Vec::new(),
            baseline: None,
            transfer: None,
            sprayed_by_step: BTreeMap::new(),
        }
    }

    /// Records material sprayed in a step.
    pub fn add_sprayed(&mut self, step: ProductionStep, kg: f64) {
        *self.sprayed_by_step.entry(step.name().to_owned()).or_default() += kg;
    }

    /// The thickness checks of a step so far.
    pub fn thickness_checks(&self, step: ProductionStep) -> &[ThicknessCheckReport] {
        self.thickness.get(step.name()).map_or(&[], |s| s.checks.as_slice())
    }

    /// Adds a thickness check.
    pub fn push_thickness_check(&mut self, step: ProductionStep, check: ThicknessCheckReport) {
        let s = self.thickness.entry(step.name().to_owned()).or_insert_with(|| ThicknessSummary {
            iterations: 0,
            fraction_within_tolerance: 0.0,
            fraction_too_little: 0.0,
            fraction_too_much: 0.0,
            rmse_mm: f64::NAN,
            material_used_over_design: 0.0,
            checks: Vec::new(),
        });
        if check.decision == "SprayMore" {
            s.iterations += 1;
        }
        s.rmse_mm = check.error.rmse_mm;
        s.checks.push(check);
    }

    /// Adds one view's classification scores (before post-processing, after the bilateral
    /// filter, after the footprint filter too), averaging over views, and its confusion
    /// matrix before post-processing, summing over views.
    pub fn push_classification(&mut self, step: CheckedStep, sample_set: &str, time_s: f64, views: &[([f64; 3], ConfusionMatrix)]) {
        let Some(n_classes) = views.first().map(|(_, c)| c.n_classes) else {
            return;
        };
        let mut confusion = ConfusionMatrix { n_classes, counts: vec![0; n_classes * n_classes] };
        for (_, c) in views {
            for (a, b) in confusion.counts.iter_mut().zip(&c.counts) {
                *a += b;
            }
        }
        let total: u64 = confusion.counts.iter().sum();
        // The last row: truth undesired.
        let undesired: u64 = confusion.counts[(n_classes - 1) * n_classes..].iter().sum();
        let mean = |k: usize| views.iter().map(|(s, _)| s[k]).sum::<f64>() / views.len() as f64;
        let check = CheckScore {
            time_s,
            images: views.len(),
            accuracy_before: mean(0),
            undesired_fraction: undesired as f64 / total.max(1) as f64,
            confusion: confusion.clone(),
        };
        self.add_classification(&ClassificationScore {
            step: step.name().to_owned(),
            sample_set: sample_set.to_owned(),
            accuracy_before: mean(0),
            accuracy_after: Some(mean(1)),
            accuracy_after_footprint: Some(mean(2)),
            images: views.len(),
            confusion,
            checks: vec![check],
        });
    }

    /// Adds a score over `images` images, averaging with what the set already has.
    fn add_classification(&mut self, score: &ClassificationScore) {
        let entry = self
            .classification
            .entry(score.step.clone())
            .or_default()
            .entry(score.sample_set.clone())
            .or_insert_with(|| ClassificationScore {
                images: 0,
                confusion: ConfusionMatrix { n_classes: score.confusion.n_classes, counts: vec![0; score.confusion.counts.len()] },
                checks: Vec::new(),
                ..score.clone()
            });
        let (n, m) = (entry.images as f64, score.images as f64);
        let mean = |a: f64, b: f64| (a * n + b * m) / (n + m);
        entry.accuracy_before = mean(entry.accuracy_before, score.accuracy_before);
        entry.accuracy_after = entry.accuracy_after.zip(score.accuracy_after).map(|(a, b)| mean(a, b));
        entry.accuracy_after_footprint = entry.accuracy_after_footprint.zip(score.accuracy_after_footprint).map(|(a, b)| mean(a, b));
        for (a, b) in entry.confusion.counts.iter_mut().zip(&score.confusion.counts) {
            *a += b;
        }
        entry.images += score.images;
        entry.checks.extend(score.checks.iter().cloned());
    }

    /// Takes in the production of another panel: its classification scores join this
    /// report's (by sample set), the rest is kept as a [`PanelReport`].
    pub fn absorb_panel(&mut self, other: Report, scenario: &Scenario) -> PanelReport {
        for score in other.classification.values().flat_map(BTreeMap::values) {
            self.add_classification(score);
        }
        self.material.worked_after_open_time.extend(other.material.worked_after_open_time.iter().cloned());
        self.robot.speed_warnings += other.robot.speed_warnings;
        PanelReport {
            mould: format!("{:?}", scenario.mould.kind).to_lowercase(),
            strategy: format!("{:?}", scenario.strategy.kind).to_lowercase(),
            outcome: other.outcome,
            thickness: other.thickness,
            decisions: other.decisions,
            deliberate_defects: other.deliberate_defects,
            material: other.material,
            simulated_s: other.timing.simulated_s,
        }
    }

    /// Final figures at the end of the run.
    pub fn finish(&mut self, cell: &Cell, scenario: &Scenario, wall_s: f64) {
        self.timing.total_wall_s = wall_s;
        self.timing.simulated_s = cell.clock_s;
        for score in &self.commissioning.manual_validation {
            self.classification
                .entry(score.step.clone())
                .or_default()
                .insert(score.sample_set.clone(), score.clone());
        }
        let d = &scenario.design;
        let cosines = &cell.thickness_cosines;
        let density = |layer: Layer| scenario.material.layer(layer).density_kg_per_m3;
        for (step, layers, design_m, layer_m, layer) in [
            ("I", &[Layer::Gfrc][..], d.gfrc_thickness_m, d.gfrc_thickness_m, Layer::Gfrc),
            ("III", &[Layer::Gfrc, Layer::Concrete][..], d.gfrc_thickness_m + d.concrete_thickness_m, d.concrete_thickness_m, Layer::Concrete),
        ] {
            let Some(summary) = self.thickness.get_mut(step) else { continue };
            let shares = metrics::tolerance_shares(&cell.material, layers, cosines, design_m, d.tolerance_low_m, d.tolerance_high_m);
            summary.fraction_within_tolerance = shares.within;
            summary.fraction_too_little = shares.too_little;
            summary.fraction_too_much = shares.too_much;
            let design_kg = metrics::design_volume_m3(&cell.material, cosines, layer_m) * density(layer);
            let sprayed = self.sprayed_by_step.get(step).copied().unwrap_or(0.0);
            summary.material_used_over_design = sprayed / design_kg;
        }
    }

    /// A few lines for the terminal.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let set: String = self.overrides.iter().map(|o| format!(", {o}")).collect();
        let _ = writeln!(s, "scenario {} (seed {}{set}): {}", self.scenario, self.seed, self.outcome);
        for (step, t) in &self.thickness {
            let _ = writeln!(
                s,
                "  thickness of step {step}: {}, GFS error {:.2} mm RMS, {} correction(s), material {:.2} x design",
                t.within_tolerance(),
                t.rmse_mm,
                t.iterations,
                t.material_used_over_design
            );
            if let Some(u) = t.checks.last().and_then(|c| c.error_uncalibrated.map(|u| (c.error, u))) {
                let _ = writeln!(
                    s,
                    "    last check: GFS error {:.2} mm RMS (bias {:+.2} mm) calibrated, {:.2} mm RMS (bias {:+.2} mm) uncalibrated",
                    u.0.rmse_mm, u.0.bias_mm, u.1.rmse_mm, u.1.bias_mm
                );
            }
        }
        if !self.robot.skipped_meshes.is_empty() {
            let list: Vec<String> = self.robot.skipped_meshes.iter().map(|m| format!("{} ({})", m.link, m.uri)).collect();
            let _ = writeln!(
                s,
                "  warning: {} collision mesh(es) not found and left out of the collision checks (robot.missing_meshes = \"skip\"): {}",
                list.len(),
                list.join(", ")
            );
        }
        let c = &self.commissioning;
        if !c.depth_compensation.is_empty() {
            let mean = |f: fn(&DepthCompensationReport) -> f64| {
                c.depth_compensation.iter().map(f).sum::<f64>() / c.depth_compensation.len() as f64
            };
            let _ = writeln!(
                s,
                "  depth compensation ({} cameras): plane residual {:.2} mm RMS before, {:.2} mm after (mean over cameras)",
                c.depth_compensation.len(),
                mean(|d| d.rms_before_mm),
                mean(|d| d.rms_after_mm)
            );
        }
        for h in &c.hand_eye {
            let _ = writeln!(
                s,
                "  hand-eye {}: mount error {:.2} mm / {:.3} deg ({:.2} mm / {:.3} deg after the lens's {:.3} deg; drawing: {:.2} mm / {:.3} deg), residual {:.2} mm RMS, {} sphere(s) from {} pose(s)",
                h.camera,
                h.estimated_error_mm,
                h.estimated_error_deg,
                h.lens_corrected_error_mm,
                h.lens_corrected_error_deg,
                h.lens_rotation_deg,
                h.nominal_error_mm,
                h.nominal_error_deg,
                h.rms_residual_mm,
                h.observations,
                h.poses_reached
            );
        }
        let loaded: Vec<String> = c.classifiers.iter().filter(|m| m.source == ClassifierOrigin::Loaded).map(|m| format!("{} from {}", m.step, m.file.as_deref().unwrap_or("?"))).collect();
        if !loaded.is_empty() {
            let _ = writeln!(s, "  classifiers loaded (classifiers.models), not trained in the run: {}", loaded.join(", "));
        }
        for (step, sets) in &self.classification {
            for (set, c) in sets {
                let pct = |a: Option<f64>| a.map_or("-".to_owned(), |a| format!("{:.1} %", a * 100.0));
                let _ = writeln!(
                    s,
                    "  classifier {step} on {set}: {:.1} % before, {} after the bilateral filter, {} at the tool footprint ({} image(s))",
                    c.accuracy_before * 100.0,
                    pct(c.accuracy_after),
                    pct(c.accuracy_after_footprint),
                    c.images
                );
            }
        }
        for (label, panel) in [("naive baseline", &self.baseline), ("transfer panel", &self.transfer)] {
            let Some(p) = panel else { continue };
            let _ = writeln!(s, "  {label} ({} mould, {} strategy): {}", p.mould, p.strategy, p.outcome);
            for (step, t) in &p.thickness {
                let _ = writeln!(
                    s,
                    "    thickness of step {step}: {}, material {:.2} x design",
                    t.within_tolerance(),
                    t.material_used_over_design
                );
            }
        }
        let steps = self.timing.steps.values();
        let simulating: f64 = steps.clone().map(|t| t.acquisition_wall_s).sum();
        let gfs: f64 = steps.map(|t| t.averaging_wall_s + t.thickness_wall_s + t.surface_wall_s).sum();
        let _ = writeln!(
            s,
            "  {} decision(s); simulated {:.1} min; wall {:.1} s (commissioning {:.1} s, ToF frames of the scans {:.1} s, GFS checks {:.1} s)",
            self.decisions.len(),
            self.timing.simulated_s / 60.0,
            self.timing.total_wall_s,
            self.timing.commissioning_wall_s,
            simulating,
            gfs
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sets_confusion_is_the_sum_over_its_images_its_accuracy_the_mean_and_each_check_is_kept() {
        let mut report = Report::new(&Scenario::quickstart().expect("the built-in scenario"));
        let first = ConfusionMatrix { n_classes: 2, counts: vec![90, 10, 1, 4] };
        let second = ConfusionMatrix { n_classes: 2, counts: vec![50, 0, 5, 5] };
        let third = ConfusionMatrix { n_classes: 2, counts: vec![10, 0, 0, 10] };
        report.push_classification(CheckedStep::I, "robotic_flat", 100.0, &[([0.8, 0.8, 0.7], first), ([0.7, 0.6, 0.5], second)]);
        report.push_classification(CheckedStep::I, "robotic_flat", 200.0, &[([1.0, 1.0, 1.0], third)]);
        let score = &report.classification["I"]["robotic_flat"];
        assert_eq!(score.images, 3);
        assert_eq!(score.confusion.counts, vec![150, 10, 6, 19]);
        assert!((score.accuracy_before - 2.5 / 3.0).abs() < 1e-12);
        assert!((score.accuracy_after_footprint.expect("scored") - 2.2 / 3.0).abs() < 1e-12);
        // Per check: the first check's two views, then the second's one.
        let checks: Vec<(f64, usize)> = score.checks.iter().map(|c| (c.time_s, c.images)).collect();
        assert_eq!(checks, [(100.0, 2), (200.0, 1)]);
        assert_eq!(score.checks[0].confusion.counts, vec![140, 10, 6, 9]);
        assert!((score.checks[0].accuracy_before - 0.75).abs() < 1e-12);
        assert!((score.checks[0].undesired_fraction - 15.0 / 165.0).abs() < 1e-12);
        assert!((score.checks[1].undesired_fraction - 0.5).abs() < 1e-12);
    }

    #[test]
    fn skipped_collision_meshes_are_a_warning_in_the_summary_and_listed_in_the_report() {
        let mut report = Report::new(&Scenario::quickstart().expect("the built-in scenario"));
        assert!(!report.summary().contains("warning"));
        assert!(serde_json::to_value(&report).expect("json")["robot"].get("skipped_meshes").is_none());
        report.robot.skipped_meshes.push(SkippedMeshReport { link: "link_3".into(), uri: "package://arm/link_3.stl".into() });
        let summary = report.summary();
        assert!(summary.contains("warning: 1 collision mesh(es) not found") && summary.contains("link_3 (package://arm/link_3.stl)"), "{summary}");
        let json = serde_json::to_value(&report).expect("json");
        assert_eq!(json["robot"]["skipped_meshes"][0]["link"], "link_3");
    }
}
