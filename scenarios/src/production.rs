//! The closed loop: a production in the simulated cell driven by the real GFS.
//!
//! Commissioning first (camera calibrations, deposition test passes, classifier
//! training), then the workflow's instructions one after the other: the cell works the part
//! with the robot, scans it with the rig, hands the frames and the *reported* poses to the
//! GFS, and the GFS's decision says what happens next. The clock advances with the robot
//! motion, the acquisitions, the GFS's processing and the material's drying. Every check is
//! scored against the truth on the side.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use gfs::deposition::NozzleLimits;
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::fusion::FusionConfig;
use gfs::georef::CameraModel;
use gfs::quality::QualityOptions;
use gfs::steps::{CheckedStep, ProductionStep};
use gfs::thickness::ThicknessConfig;
use gfs::workflow::{CheckResults, Instruction, WorkRegion, Workflow, WorkflowConfig};
use indicatif::{ProgressBar, ProgressStyle};
use sim::design::DesignStage;
use sim::material::Layer;
use sim::tof::ThermalState;

use crate::cell::{Area, Cell, PassSetting, ScanOutcome, SprayMask, WorkOutcome};
use crate::commissioning::{self, LabelledView};
use crate::defects;
use crate::gfs_checks::CheckScript;
use crate::inspection::{AveragedView, Design, GfsStation, Inspection, cell_data};
use crate::metrics;
use crate::recording::Recording;
use crate::report::{ClassificationScore, ClassifierOrigin, ClassifierSource, CommissioningReport, CommissioningTiming, DecisionEntry, DeliberateDefectEntry, Report, SkippedMeshReport, ThicknessCheckReport};
use crate::scenario::{Scenario, StrategyKind};

/// Modelled GFS processing time per view, seconds, added to the cell clock so that runs stay
/// deterministic (the measured wall time goes to the report): the performance targets of
/// the thickness check (0.05 s per view) and the surface check (0.3 s per view).
const THICKNESS_S_PER_VIEW: f64 = 0.05;
const SURFACE_S_PER_VIEW: f64 = 0.3;

/// Options of a run besides the scenario.
#[derive(Default)]
pub struct RunOptions<'a> {
    /// Show progress bars on the terminal.
    pub progress: bool,
    /// A Rerun recording to log into.
    pub recording: Option<&'a Recording>,
}

/// Runs the production of `scenario`, writing maps and clouds into `out_dir`: commissioning,
/// the panel, and the naive baseline and the transfer panel when the scenario asks for them
/// (in `naive/` and `transfer/`). First of all the robot's work on both panels is planned
/// without moving ([`Cell::preflight`]), so that a panel out of reach fails before the
/// commissioning, not after it.
pub fn run(scenario: &Scenario, out_dir: &Path, options: &RunOptions) -> Result<Report> {
    let wall = Instant::now();
    let mut report = Report::new(scenario);
    let mut cell = Cell::new(scenario)?;
    report.robot.skipped_meshes = cell
        .robot()
        .chain()
        .skipped_meshes()
        .iter()
        .map(|m| SkippedMeshReport { link: m.link.clone(), uri: m.uri.clone() })
        .collect();
    for m in &report.robot.skipped_meshes {
        tracing::warn!("link '{}': collision mesh '{}' not found; the link is not checked for collisions (robot.missing_meshes = \"skip\")", m.link, m.uri);
    }
    preflight(scenario, &cell)?;
    // The transfer panel's cell is built now, to be planned with the first, and kept for its
    // production.
    let transfer = scenario
        .transfer
        .as_ref()
        .map(|t| -> Result<(Scenario, Cell)> {
            let other = scenario.with_mould(t.mould.clone());
            let cell = Cell::new(&other)?;
            preflight(&other, &cell).context("the transfer panel ([transfer])")?;
            Ok((other, cell))
        })
        .transpose()?;
    let bar = progress_bar(options.progress);
    bar.set_message("commissioning: calibration, test passes, classifier training");
    let (mut station, commissioning, timing) = commission(scenario, &mut cell, out_dir, &bar)?;
    report.commissioning = commissioning;
    report.timing.commissioning = timing;
    report.timing.commissioning_wall_s = wall.elapsed().as_secs_f64();
    let mut script = if scenario.outputs.scans {
        Some(CheckScript::new(scenario, &station, out_dir, &report.commissioning.classifiers)?)
    } else {
        None
    };
    produce(scenario, &mut cell, &station, &mut report, out_dir, options.recording, &bar, script.as_mut())?;
    if scenario.strategy.compare_naive && scenario.strategy.kind == StrategyKind::Feedback {
        let naive = scenario.naive_baseline();
        let dir = out_dir.join("naive");
        bar.set_message("naive baseline");
        let panel = produce_panel(&naive, Cell::new(&naive)?, &mut station, &dir, &bar, script.as_mut())
            .context("producing the naive baseline's panel (strategy.compare_naive)")?;
        report.baseline = Some(report.absorb_panel(panel, &naive));
    }
    if let Some((other, transfer_cell)) = transfer {
        let dir = out_dir.join("transfer");
        bar.set_message("transfer panel");
        let panel = produce_panel(&other, transfer_cell, &mut station, &dir, &bar, script.as_mut()).context("producing the transfer panel ([transfer])")?;
        report.transfer = Some(report.absorb_panel(panel, &other));
    }
    bar.finish_and_clear();
    if let Some(script) = &script {
        script.write(scenario)?;
    }
    report.timing.total_wall_s = wall.elapsed().as_secs_f64();
    Ok(report)
}

/// Produces another panel, in its fresh `cell`, with the commissioned station (its design
/// exported for this panel's mould) into `dir`.
fn produce_panel(scenario: &Scenario, mut cell: Cell, station: &mut GfsStation, dir: &Path, bar: &ProgressBar, script: Option<&mut CheckScript>) -> Result<Report> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    (station.design_gfrc, station.design_total) = designs(scenario, &cell, dir)?;
    let mut report = Report::new(scenario);
    produce(scenario, &mut cell, station, &mut report, dir, None, bar, script)?;
    Ok(report)
}

/// One panel through the workflow's instructions, from the first step to the end; each
/// check that exports its scan goes into `script`.
#[allow(clippy::too_many_arguments)]
fn produce(
    scenario: &Scenario,
    cell: &mut Cell,
    station: &GfsStation,
    report: &mut Report,
    out_dir: &Path,
    recording: Option<&Recording>,
    bar: &ProgressBar,
    mut script: Option<&mut CheckScript>,
) -> Result<()> {
    let wall = Instant::now();
    if let Some(rec) = recording {
        rec.log_mould(cell)?;
    }
    let steps = scenario.steps();
    let mut workflow = Workflow::new(workflow_config(scenario), cell.clock_s).context("starting the workflow")?;
    loop {
        let instruction = workflow.instruction().clone();
        match instruction {
            Instruction::Work { step } if !steps.contains(&step) => break,
            Instruction::Work { step } => {
                bar.set_message(format!("step {} ({}): work", step.name(), step.description()));
                let outcome = work_full(scenario, cell, station, step)?;
                record_work(step, &outcome, report);
                if let Some(rec) = recording {
                    rec.log_work(cell, step, &outcome)?;
                }
                if let Some(spec) = &scenario.defects {
                    let planned = defects::plan(spec, step, cell.panel_area(), scenario.scenario.seed);
                    if let Some(rec) = recording.filter(|_| !planned.is_empty()) {
                        rec.log_defects(cell, step, &planned)?;
                    }
                    for planned in planned {
                        let outcome = defects::make(cell, scenario, step, &planned)
                            .with_context(|| format!("spoiling a patch of step {} on purpose ({:?})", step.name(), planned.defect))?;
                        record_work(step, &outcome, report);
                        report.deliberate_defects.push(DeliberateDefectEntry::new(cell.clock_s, step, &planned));
                        if let Some(rec) = recording {
                            rec.log_work(cell, step, &outcome)?;
                        }
                    }
                }
                workflow.work_done(cell.clock_s)?;
            }
            Instruction::Rework { step, regions } => {
                bar.set_message(format!("step {}: rework {} region(s)", step.name(), regions.len()));
                for region in &regions {
                    let outcome = rework(cell, station, step, region)?;
                    record_work(step, &outcome, report);
                    if let Some(rec) = recording {
                        rec.log_work(cell, step, &outcome)?;
                    }
                }
                workflow.work_done(cell.clock_s)?;
            }
            Instruction::Check { thickness: false, surface: false, .. } => {
                // Nothing to check after this step (no classifiers): no scan.
                workflow.checks_done(cell.clock_s, &CheckResults::default())?;
            }
            Instruction::Check { step, thickness, surface } => {
                bar.set_message(format!("step {}: scan and check", step.name()));
                let frames_dir = (scenario.outputs.scans && scenario.outputs.scan_frames).then(|| scan_dir(out_dir, step, report.timing.step(step).scans));
                let (scan, inspection, data) = scan_and_inspect(station, cell, step, thickness, surface, report, frames_dir.as_deref())?;
                let views = data.len() as f64;
                let processing = if thickness { THICKNESS_S_PER_VIEW * views } else { 0.0 }
                    + if inspection.surface.is_some() { SURFACE_S_PER_VIEW * views } else { 0.0 };
                cell.wait(processing)?;
                score(scenario, cell, station, &scan, &data, &inspection, step, report, out_dir, script.as_deref_mut())?;
                report.timing.add_wall(step, inspection.thickness_wall_s, inspection.surface_wall_s);
                if let Some(rec) = recording {
                    rec.log_scan(cell, step, &scan, &data, &inspection, station)?;
                }
                let results = CheckResults {
                    thickness: inspection.thickness.as_ref(),
                    surface: inspection.surface.as_ref(),
                    sensor_problem: inspection.sensor_problem.as_deref(),
                };
                let naive = scenario.strategy.kind == StrategyKind::Naive;
                let may_override = scenario.strategy.override_stops && results.sensor_problem.is_none();
                let verdict = if naive || may_override { Some(workflow.clone().checks_done(cell.clock_s, &results)?.clone()) } else { None };
                match verdict {
                    // The naive strategy runs the checks for the record and goes on.
                    Some(verdict) if naive => workflow.override_and_continue(
                        cell.clock_s,
                        format!("naive strategy: no corrections (the GFS would have decided {})", verdict.summary()),
                    )?,
                    Some(verdict @ Instruction::Stop { .. }) => workflow.override_and_continue(
                        cell.clock_s,
                        format!("experimenter: every step is produced for its samples (the GFS would have decided {})", verdict.summary()),
                    )?,
                    _ => workflow.checks_done(cell.clock_s, &results)?,
                };
            }
            Instruction::Finished | Instruction::Stop { .. } => break,
        }
        bar.tick();
    }
    report.decisions = workflow.decisions().iter().map(DecisionEntry::from).collect();
    report.outcome = match workflow.instruction() {
        Instruction::Finished => "finished".to_owned(),
        Instruction::Stop { .. } => "stopped for human intervention".to_owned(),
        _ => format!("stopped after the scenario's last step ({})", steps.last().map_or("-", |s| s.name())),
    };
    report.finish(cell, scenario, wall.elapsed().as_secs_f64());
    Ok(())
}

/// The workflow of `scenario`: its `[gfs.workflow]`, with surface checks when it has
/// classifiers.
fn workflow_config(scenario: &Scenario) -> WorkflowConfig {
    WorkflowConfig { surface_checks: scenario.classifiers.enabled, ..scenario.gfs.workflow }
}

/// [`Cell::preflight`] for the steps `scenario` produces, scanning after those the
/// workflow checks.
fn preflight(scenario: &Scenario, cell: &Cell) -> Result<()> {
    let config = workflow_config(scenario);
    cell.preflight(&scenario.steps(), |step| {
        let (thickness, surface) = config.checks_after(step);
        thickness || surface
    })
}

fn record_work(step: ProductionStep, outcome: &WorkOutcome, report: &mut Report) {
    let t = report.timing.step(step);
    t.robot_s += outcome.duration_s;
    t.passes += 1;
    report.material.sprayed_kg += outcome.sprayed_kg;
    report.material.deposited_kg += outcome.deposited_kg;
    report.add_sprayed(step, outcome.sprayed_kg);
    if outcome.set_fraction > 0.0 {
        report.material.worked_after_open_time.push((step.name().to_owned(), outcome.set_fraction));
    }
    report.robot.speed_warnings += outcome.speed_warnings;
    if let Some(c) = outcome.min_clearance_m {
        report.robot.min_clearance_m = Some(report.robot.min_clearance_m.map_or(c, |m: f64| m.min(c)));
    }
}

fn progress_bar(show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new_spinner();
    if let Ok(style) = ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}") {
        bar.set_style(style);
    }
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// Commissions the GFS: design exports, depth compensation and hand–eye (when the scenario
/// asks), reflectance calibration, deposition relation, classifiers.
fn commission(
    scenario: &Scenario,
    cell: &mut Cell,
    out_dir: &Path,
    bar: &ProgressBar,
) -> Result<(GfsStation, CommissioningReport, CommissioningTiming)> {
    let seed = scenario.scenario.seed;
    let spec = &scenario.commissioning;
    let mut report = CommissioningReport::default();
    let (design_gfrc, design_total) = designs(scenario, cell, out_dir)?;
    let mut timing = CommissioningTiming::default();
    let mut stage = Instant::now();
    let mut lap = move || std::mem::replace(&mut stage, Instant::now()).elapsed().as_secs_f64();
    let thermal = ThermalState { sensor_temperature_c: cell.rig.cameras[0].camera.config().systematic.calibration_temperature_c };
    let depth = if spec.depth_compensation {
        bar.set_message("commissioning: depth compensation");
        commissioning::calibrate_depth(&cell.rig, &thermal, spec.calibration_frames, sim::rng::sub_seed(seed, "depth"))?
    } else {
        Vec::new()
    };
    report.depth_compensation = depth.iter().map(|d| d.report.clone()).collect();
    let compensations: Vec<Option<&gfs::depth_compensation::DepthCompensation>> =
        (0..cell.rig.cameras.len()).map(|i| depth.get(i).map(|d| &d.compensation)).collect();
    bar.set_message("commissioning: reflectance calibration");
    let reflectance = commissioning::calibrate_reflectance(
        &cell.rig,
        &thermal,
        spec.calibration_frames,
        compensations[0],
        sim::rng::sub_seed(seed, "reflectance"),
    )?;
    report.reflectance_rms_log_residual = reflectance.rms_log_residual;
    let hand_eye = if spec.hand_eye {
        bar.set_message("commissioning: hand-eye calibration");
        let h = commissioning::calibrate_hand_eye(
            cell,
            &compensations,
            &thermal,
            spec.hand_eye_poses,
            spec.calibration_frames,
            sim::rng::sub_seed(seed, "hand-eye"),
        )?;
        report.hand_eye = h.iter().map(|h| h.report.clone()).collect();
        h
    } else {
        Vec::new()
    };
    let models = |calibrated: bool| {
        cell.rig
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let meta = c.camera.reported_intrinsics();
                let intrinsics = gfs::camera::Intrinsics {
                    width: meta.width as usize,
                    height: meta.height as usize,
                    fx: meta.fx,
                    fy: meta.fy,
                    cx: meta.cx,
                    cy: meta.cy,
                    distortion: gfs::camera::BrownConrady::from(meta.distortion.as_array()),
                };
                // Without hand-eye calibration the GFS knows the mounts from the drawing only.
                let mount = match hand_eye.get(i).filter(|_| calibrated) {
                    Some(h) => h.calibration.tool0_from_camera,
                    None => c.tool0_from_camera_nominal,
                };
                let mut model = CameraModel::new(&c.name, intrinsics, mount)?.with_reflectance(reflectance.clone());
                if scenario.gfs.multipath_correction {
                    // The operating mode the cell configured gives the modulation frequencies.
                    let frequencies = c.camera.config().mode.modulation_hz().to_vec();
                    model = model.with_multipath_correction(gfs::multipath::MultipathCorrection::new(frequencies))?;
                }
                Ok(match depth.get(i).filter(|_| calibrated) {
                    Some(d) => model.with_depth_compensation(d.compensation.clone())?,
                    None => model,
                })
            })
            .collect::<Result<Vec<_>>>()
    };
    let cameras = models(true)?;
    let uncalibrated = if spec.compare_uncalibrated { Some(models(false)?) } else { None };
    timing.calibration_wall_s = lap();
    bar.set_message("commissioning: deposition test passes");
    let (deposition, passes) = commissioning::deposition_test_passes(scenario, sim::rng::sub_seed(seed, "test-passes"))?;
    timing.test_passes_wall_s = lap();
    commissioning::write_calibration_files(&out_dir.join("calibration"), &cameras, &hand_eye, &deposition)?;
    report.deposition = Some(deposition);
    report.test_passes = passes;
    let footprint = scenario.gfs.footprint_m2;
    let quality = QualityOptions {
        footprint_m2: footprint,
        bilateral_sigma_px: scenario.gfs.bilateral_sigma_px,
        wet_min_incidence_rad: scenario.gfs.wet_min_incidence_rad(),
        ..QualityOptions::default()
    };
    let models = if !scenario.classifiers.enabled {
        Vec::new()
    } else if !scenario.classifiers.models.is_empty() {
        bar.set_message("commissioning: loading the classifiers");
        let models = scenario.classifier_models().map_err(|(key, value, valid)| anyhow!("`{key}` is {value}, expected {valid}"))?;
        for (step, model) in &models {
            let file = scenario.classifiers.models.get(*step).map(|f| scenario.dir.join(f).display().to_string());
            report.classifiers.push(ClassifierSource { step: step.name().to_owned(), source: ClassifierOrigin::Loaded, file, radius_m: model.radius_m });
        }
        timing.training_wall_s = lap();
        models
    } else {
        bar.set_message("commissioning: manual samples and classifier training");
        let views = manual_views(scenario, cell, &cameras[0], &thermal)?;
        timing.manual_samples_wall_s = lap();
        let outcomes = commissioning::train_classifiers(&views, scenario)?;
        for (step, outcome) in &outcomes {
            if let Some(v) = &outcome.model.validation {
                let images = commissioning::labelled_images(&views, *step);
                let [_, filtered] = gfs::quality::held_out_confusion(&outcome.model, &images, &outcome.held_out, &quality)
                    .with_context(|| format!("scoring the step {} classifier's held-out pixels after the bilateral filter", step.name()))?;
                report.manual_validation.push(ClassificationScore {
                    step: step.name().to_owned(),
                    sample_set: "manual_flat_validation".to_owned(),
                    accuracy_before: v.accuracy,
                    accuracy_after: Some(filtered.balanced_accuracy()),
                    // The held-out blocks cut the patches the footprint filter measures.
                    accuracy_after_footprint: None,
                    images: views.iter().filter(|x| x.step == *step).count(),
                    confusion: v.confusion.clone(),
                    checks: Vec::new(),
                });
            }
        }
        timing.training_wall_s = lap();
        let models = commissioning::models(&outcomes);
        if scenario.outputs.models {
            let dir = out_dir.join("models");
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        for (step, model) in &models {
            let file = if scenario.outputs.models {
                let name = format!("models/classifier_{}.json", step.name());
                model.save(&out_dir.join(&name)).with_context(|| format!("writing the step {} classifier", step.name()))?;
                Some(name)
            } else {
                None
            };
            report.classifiers.push(ClassifierSource { step: step.name().to_owned(), source: ClassifierOrigin::Trained, file, radius_m: model.radius_m });
        }
        models
    };
    let spray = &scenario.process.spray;
    // Corrections at their own stand-off, on lines closer by its ratio to the full passes'
    // (1 unless `correction_standoff_m` is set); the fastest speed rises by the inverse
    // ratio, so that the thinnest correction sweeps as much area per second as a full pass.
    let correction_ratio = spray.correction_scale();
    let limits = NozzleLimits {
        standoff_nominal_m: spray.correction_standoff_m().clamp(0.2, 0.5),
        speed_max_m_per_s: (full_pass_speed_max_m_per_s(spray) / correction_ratio).min(spray.nozzle.max_speed_m_per_s),
        line_spacing_m: spray.correction_line_spacing_m(),
        ..NozzleLimits::default()
    };
    let station = GfsStation {
        cameras,
        uncalibrated,
        acquisition: gfs::acquisition::AcquisitionConfig::default(),
        fusion: FusionConfig {
            wet: scenario.gfs.wet_rejection,
            wet_min_incidence_rad: scenario.gfs.wet_min_incidence_deg.to_radians(),
            ..FusionConfig::default()
        },
        thickness: ThicknessConfig {
            low_m: scenario.design.tolerance_low_m,
            high_m: scenario.design.tolerance_high_m,
            target_m: Some(0.5 * scenario.design.tolerance_high_m.min(-scenario.design.tolerance_low_m).max(0.0)),
            min_region_area_m2: footprint,
            // A correction's gun opens over its region grown by half its line spacing
            // (`rework`), and the footprint, which scales with the stand-off, spreads the
            // spray a radius beyond that.
            correction_reach_m: 0.5 * limits.line_spacing_m + correction_ratio * (footprint / std::f64::consts::PI).sqrt(),
            nozzle: limits,
        },
        deposition,
        design_gfrc,
        design_total,
        models,
        quality,
    };
    Ok((station, report, timing))
}

/// The design surfaces of `cell`'s panel as the GFS gets them: exported to STL in `out_dir`
/// (a CAD export), read back, and gridded at the check cell size.
fn designs(scenario: &Scenario, cell: &Cell, out_dir: &Path) -> Result<(Design, Design)> {
    let design_model = scenario.design.model();
    let design = |stage: DesignStage, name: &str| -> Result<Design> {
        let stride = ((scenario.design.check_cell_m / scenario.mould.cell_m).round() as usize).max(1);
        let mesh = design_model.mesh(cell.material.mould(), stage, stride).context("exporting the design")?;
        let path = out_dir.join(name);
        mesh.write_stl(&path).with_context(|| format!("writing {}", path.display()))?;
        // The GFS reads the design as a real cell gets it: a CAD export on disk.
        let mesh = DesignMesh::from_file(&path)?;
        let grid = DesignGrid::new(&mesh, scenario.design.check_cell_m)?;
        Ok(Design { mesh, grid })
    };
    Ok((design(DesignStage::Gfrc, design_file(ProductionStep::I))?, design(DesignStage::Total, design_file(ProductionStep::IV))?))
}

/// The name of the design export that the checks of `step` compare with (in a panel's
/// directory): the surface after the GFRC layer for I and II, the finished part's for III
/// and IV (as [`GfsStation::design`]).
pub fn design_file(step: ProductionStep) -> &'static str {
    match step {
        ProductionStep::I | ProductionStep::II => "design_gfrc.stl",
        ProductionStep::III | ProductionStep::IV => "design_total.stl",
    }
}

/// The manual samples, rendered and labelled for training.
fn manual_views(scenario: &Scenario, cell: &Cell, camera: &CameraModel, thermal: &ThermalState) -> Result<Vec<LabelledView>> {
    let seed = scenario.scenario.seed;
    let samples = sim::manual::training_set(&scenario.classifiers.manual, seed, scenario.classifiers.manual_samples)
        .context("making the manual samples")?;
    samples
        .iter()
        .enumerate()
        .map(|(k, sample)| {
            let noise = sim::rng::sub_seed(seed, &format!("manual-view-{k}"));
            commissioning::manual_view(sample, &cell.rig, camera, scenario, thermal, noise)
        })
        .collect()
}

/// The first passes of a step over the whole part.
fn work_full(scenario: &Scenario, cell: &mut Cell, station: &GfsStation, step: ProductionStep) -> Result<WorkOutcome> {
    let default = cell.default_setting(step);
    if !matches!(step, ProductionStep::I | ProductionStep::III) {
        return cell.work(step, None, default, None);
    }
    if scenario.strategy.kind == StrategyKind::Naive {
        let mut total = WorkOutcome::default();
        let passes = if step == ProductionStep::I {
            scenario.strategy.naive_gfrc_passes
        } else {
            scenario.strategy.naive_concrete_passes
        };
        for _ in 0..passes {
            total = merge(total, cell.work(step, None, default, None)?);
        }
        return Ok(total);
    }
    // Feedback: full passes at the scenario's stand-off, no slower than its speed, as few
    // as the fitted deposition relation allows, each pass sped up so that together they
    // deposit the design thickness plus `first_pass_aim` of the GFS's correction target
    // (by default half: a quarter of the way into the band's upper part): enough that the
    // spread of the layer rarely falls below the band, little enough that what falls short
    // is left to the corrections (the half was chosen from runs of
    // thickness_convergence_flat: aiming at the design left 75 % of layer III within
    // tolerance, at the middle of the band used more material than the naive passes). An
    // operator who cannot check must aim higher.
    let layer = if step == ProductionStep::I {
        scenario.design.gfrc_thickness_m
    } else {
        scenario.design.concrete_thickness_m
    };
    let target = layer + scenario.strategy.first_pass_aim * station.thickness.target_m.unwrap_or(0.0);
    let limits = NozzleLimits {
        speed_min_m_per_s: default.speed_m_per_s,
        standoff_min_m: default.standoff_m,
        standoff_nominal_m: default.standoff_m,
        speed_max_m_per_s: full_pass_speed_max_m_per_s(&scenario.process.spray),
        line_spacing_m: default.line_spacing_m,
        // A whole layer takes many passes; the GFS's limit is for one correction.
        max_passes: 30,
        ..station.thickness.nozzle
    };
    let s = station.deposition.setting_for(target, &limits).map_err(|reason| {
        anyhow::anyhow!(
            "the fitted deposition relation has no nozzle setting within limits for the {:.1} mm first passes of step {}: {reason:?}",
            target * 1e3,
            step.name()
        )
    })?;
    let setting = PassSetting::from(s);
    let mut total = WorkOutcome::default();
    for _ in 0..s.passes {
        total = merge(total, cell.work(step, None, setting, None)?);
    }
    Ok(total)
}

/// The fastest a full spray pass may go: the nozzle's limit, at most 0.5 m/s (the GFS's
/// assumed limit, `gfs::deposition::NozzleLimits::default`).
fn full_pass_speed_max_m_per_s(spray: &crate::scenario::SprayProcess) -> f64 {
    spray.nozzle.max_speed_m_per_s.min(0.5)
}

/// Works one region again: the GFS's nozzle setting for a thickness correction, a thin
/// coat for a sprayed surface's defects, the default for the line tools. The raster covers
/// the region's bounding box grown by half its line spacing; a spray correction opens the
/// gun only over the region's cells grown by the same margin.
fn rework(cell: &mut Cell, station: &GfsStation, step: ProductionStep, region: &WorkRegion) -> Result<WorkOutcome> {
    let setting = match (region.spray, step) {
        (Some(s), _) => PassSetting::from(s),
        // A surface correction: a spray step's undesired surface gets the thinnest coat the
        // nozzle limits allow (fastest pass at the nominal stand-off, on the corrections'
        // lines), which covers defects without overshooting; the line tools their default.
        (None, ProductionStep::I | ProductionStep::III) => {
            let nozzle = &station.thickness.nozzle;
            PassSetting { speed_m_per_s: nozzle.speed_max_m_per_s, standoff_m: nozzle.standoff_nominal_m, line_spacing_m: nozzle.line_spacing_m }
        }
        (None, ProductionStep::II | ProductionStep::IV) => cell.default_setting(step),
    };
    let [lo, hi] = region.geometry.bounds_base_m;
    let margin = 0.5 * setting.line_spacing_m;
    let area = Area {
        min_x_m: lo[0] - margin,
        max_x_m: hi[0] + margin,
        min_y_m: lo[1] - margin,
        max_y_m: hi[1] + margin,
    };
    match region.spray {
        Some(s) => {
            let grid = &station.design(step).grid;
            let points = region.cells.iter().filter_map(|&i| grid.design_point(i as usize)).map(|p| [p.x, p.y]);
            let mask = SprayMask::new(points, grid.cell_size_m(), margin);
            let mut total = WorkOutcome::default();
            for _ in 0..s.passes {
                total = merge(total, cell.work(step, Some(area), setting, Some(&mask))?);
            }
            Ok(total)
        }
        None => cell.work(step, Some(area), setting, None),
    }
}

fn merge(a: WorkOutcome, b: WorkOutcome) -> WorkOutcome {
    let mut tcp_path_m = a.tcp_path_m;
    tcp_path_m.extend(b.tcp_path_m);
    WorkOutcome {
        duration_s: a.duration_s + b.duration_s,
        sprayed_kg: a.sprayed_kg + b.sprayed_kg,
        deposited_kg: a.deposited_kg + b.deposited_kg,
        rebound_kg: a.rebound_kg + b.rebound_kg,
        set_fraction: a.set_fraction.max(b.set_fraction),
        speed_warnings: a.speed_warnings + b.speed_warnings,
        min_clearance_m: match (a.min_clearance_m, b.min_clearance_m) {
            (Some(x), Some(y)) => Some(x.min(y)),
            (x, y) => x.or(y),
        },
        tcp_path_m,
    }
}

/// The directory of the scan number `index` after `step` in a panel's `out_dir`.
fn scan_dir(out_dir: &Path, step: ProductionStep, index: usize) -> std::path::PathBuf {
    out_dir.join(format!("scan_{}_{index}", step.name()))
}

/// The directory of view number `k` (by `camera`) in a scan's directory.
fn view_dir(scan_dir: &Path, k: usize, camera: &str) -> std::path::PathBuf {
    scan_dir.join(format!("view_{k:03}_{camera}"))
}

/// Scans the part after `step` and hands every shot to the GFS as it is taken (only what a
/// real cell delivers crosses), which averages its frames; then runs the step's checks.
/// With `frames_dir`, each shot's raw frames are written there first, as the cell's
/// camera scan directories.
#[allow(clippy::too_many_arguments)]
fn scan_and_inspect(
    station: &GfsStation,
    cell: &mut Cell,
    step: ProductionStep,
    thickness: bool,
    surface: bool,
    report: &mut Report,
    frames_dir: Option<&Path>,
) -> Result<(ScanOutcome, Inspection, Vec<AveragedView>)> {
    let names: Vec<String> = cell.rig.cameras.iter().map(|c| c.name.clone()).collect();
    let mut data = Vec::new();
    let (mut averaging_s, mut writing_s) = (0.0, 0.0);
    let start = Instant::now();
    let scan = cell.scan(step, |shot| {
        let averaging = Instant::now();
        let name = &names[shot.camera];
        let delivered = cell_data(shot, name)?;
        let mut written_s = 0.0;
        if let Some(dir) = frames_dir {
            let writing = Instant::now();
            let path = view_dir(dir, data.len(), name);
            gfs::scan::write_frames(&path, &delivered.scan_meta(), &delivered.frames).with_context(|| format!("writing the scan {}", path.display()))?;
            written_s = writing.elapsed().as_secs_f64();
        }
        data.push(station.average(delivered)?);
        averaging_s += averaging.elapsed().as_secs_f64() - written_s;
        writing_s += written_s;
        Ok(())
    })?;
    let t = report.timing.step(step);
    // The simulator's frames: the scan's wall time but the GFS's averaging and the export.
    t.acquisition_wall_s += start.elapsed().as_secs_f64() - averaging_s - writing_s;
    t.averaging_wall_s += averaging_s;
    let surface = surface && !station.models.is_empty();
    let inspection = station.inspect(step, &data, thickness, surface)?;
    Ok((scan, inspection, data))
}

/// Scores one round of checks against the truth and writes its maps.
#[allow(clippy::too_many_arguments)]
fn score(
    scenario: &Scenario,
    cell: &Cell,
    station: &GfsStation,
    scan: &ScanOutcome,
    data: &[AveragedView],
    inspection: &Inspection,
    step: ProductionStep,
    report: &mut Report,
    out_dir: &Path,
    script: Option<&mut CheckScript>,
) -> Result<()> {
    let t = report.timing.step(step);
    t.scan_s += scan.duration_s;
    t.scans += 1;
    let scan_index = t.scans - 1;
    let maps_written = scenario.outputs.maps || scenario.outputs.clouds;
    let mut thickness_outputs = None;
    if let (Some(check), Some(fused)) = (&inspection.thickness, &inspection.fused) {
        let design = match step {
            ProductionStep::I | ProductionStep::II => &station.design_gfrc,
            _ => &station.design_total,
        };
        let truth = metrics::true_deviation_m(&design.grid, &cell.material, cell.clock_s);
        let error = metrics::thickness_error(fused, &truth);
        // The same scan through the uncalibrated cameras: the calibration's effect.
        let error_uncalibrated =
            station.fuse_uncalibrated(step, data)?.map(|f| metrics::thickness_error(&f, &truth));
        let (layers, design_m) = layers_of(scenario, step);
        let d = &scenario.design;
        let shares = metrics::tolerance_shares(&cell.material, layers, &cell.thickness_cosines, design_m, d.tolerance_low_m, d.tolerance_high_m);
        let iteration = report.thickness_checks(step).len();
        let name = format!("thickness_{}_{iteration}", step.name());
        if maps_written {
            let dir = out_dir.join(&name);
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            gfs::thickness::write_outputs(&dir, &design.grid, fused, check).context("writing the thickness maps")?;
            thickness_outputs = Some(dir);
        }
        report.push_thickness_check(
            step,
            ThicknessCheckReport {
                iteration,
                decision: format!("{:?}", check.decision),
                gfs_areas_m2: check.areas,
                error,
                error_uncalibrated,
                true_fraction_within_tolerance: shares.within,
                true_fraction_too_little: shares.too_little,
                true_fraction_too_much: shares.too_much,
                outputs: name,
            },
        );
    }
    let mut surface_outputs = None;
    if let Some(map) = inspection.surface.as_ref().filter(|_| maps_written) {
        let dir = out_dir.join(format!("quality_{}_{scan_index}", step.name()));
        gfs::surface_map::write_outputs(&dir, &station.design(step).grid, map).context("writing the surface quality map")?;
        surface_outputs = Some(dir);
    }
    if scenario.outputs.scans {
        let dir = scan_dir(out_dir, step, scan_index);
        // The raw frames were written as they arrived (`outputs.scan_frames`).
        for (k, view) in data.iter().enumerate().filter(|_| !scenario.outputs.scan_frames) {
            let path = view_dir(&dir, k, &view.camera_id);
            gfs::scan::write_averaged(&path, &view.scan_meta(), &view.averaged).with_context(|| format!("writing the scan {}", path.display()))?;
        }
        if let Some(script) = script {
            script.push(step, out_dir, &dir, thickness_outputs.as_deref(), surface_outputs.as_deref())?;
        }
    }
    if let Some(checked) = step.surface_check().filter(|_| inspection.surface.is_some()) {
        // The annotation noise's stream is named by the step and the check's index within
        // it, not by the clock: variants of a scenario that take other times (a scan plan,
        // a speed) are then scored, check for check, against the same draw (common random
        // numbers), and so are the flat and irregular panels of one seed.
        let labels = sim::professional::judge(
            &cell.material,
            professional_step(checked),
            &scenario.classifiers.manual.judgement,
            &mut sim::rng::component_rng(scenario.scenario.seed, &format!("judge-{}-{scan_index}", step.name())),
        )
        .context("the professional's judgement")?;
        let sample_set = match scenario.mould.kind {
            crate::scenario::MouldKind::Flat => "robotic_flat",
            _ => "robotic_irregular",
        };
        let mut scored = Vec::new();
        for (view, map) in &inspection.quality_maps {
            let truth = labels
                .to_image(&scan.views[*view].truth_cell_id)
                .context("projecting the professional's labels into the view")?;
            let smoothed = gfs::postprocess::labels_from_probability(&map.p_desired_filtered);
            let score = |labels: &[u8]| metrics::balanced_accuracy(&truth, labels);
            if let (Some((b, confusion)), Some((a, _)), Some((f, _))) = (score(&map.label.data), score(&smoothed.data), score(&map.label_filtered.data)) {
                scored.push(([b, a, f], confusion));
            }
        }
        report.push_classification(checked, sample_set, cell.clock_s, &scored);
    }
    Ok(())
}

fn professional_step(step: CheckedStep) -> sim::professional::Step {
    match step {
        CheckedStep::I => sim::professional::Step::I,
        CheckedStep::II => sim::professional::Step::II,
        CheckedStep::IV => sim::professional::Step::IV,
    }
}

/// The layers a thickness check covers and their design thickness.
fn layers_of(scenario: &Scenario, step: ProductionStep) -> (&'static [Layer], f64) {
    let d = &scenario.design;
    match step {
        ProductionStep::I | ProductionStep::II => (&[Layer::Gfrc], d.gfrc_thickness_m),
        ProductionStep::III | ProductionStep::IV => (&[Layer::Gfrc, Layer::Concrete], d.gfrc_thickness_m + d.concrete_thickness_m),
    }
}
