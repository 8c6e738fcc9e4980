//! The production workflow: the cell's decision logic over the four production steps.
//!
//! The study's process: I spray GFRC, II compact, III spray concrete, IV trowel. The
//! thickness is checked after I and III, the surface after I, II and IV. After each check the
//! cell continues, works again only where needed (spray more where too thin, re-compact or
//! re-trowel where undesired), or stops for a human: too much material (removal needs a
//! person), a correction no nozzle setting can make, no convergence within the allowed
//! iterations, material past its open time, or sensor data that cannot be judged.
//!
//! [`Workflow`] is a small state machine driven by the cell: it hands out an
//! [`Instruction`], the cell carries it out and reports back ([`Workflow::work_done`],
//! [`Workflow::checks_done`]), and every decision is logged with its reason and time.

use serde::Serialize;

use crate::deposition::NozzleSetting;
use crate::regions::RegionGeometry;
use crate::steps::ProductionStep;
use crate::surface_map::SurfaceMap;
use crate::thickness::{Action, Decision as ThicknessDecision, ThicknessReport};

/// Why the workflow refused a call.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WorkflowError {
    /// The cell reported something the current instruction did not ask for.
    #[error("the workflow expected {expected} but was told {got}")]
    OutOfOrder {
        /// What the current instruction expects.
        expected: &'static str,
        /// What was reported.
        got: &'static str,
    },
    /// A configuration value is out of range.
    #[error("workflow parameter `{name}` is {value}, expected {valid}")]
    Parameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The valid range.
        valid: &'static str,
    },
}

/// Limits of the workflow.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkflowConfig {
    /// Largest number of corrective iterations (work again, then check) per step before a
    /// human is called.
    pub max_iterations: usize,
    /// The mix's open time, seconds: compaction and trowelling of older material are refused
    /// (DESIGN.md: of the order of 30 min).
    pub open_time_s: f64,
    /// Smallest share of the design area a scan must observe to be judged at all.
    pub min_observed_fraction: f64,
    /// Whether the cell runs the surface checks (after I, II and IV). A cell without trained
    /// classifiers checks thickness only; this follows the scenario's classifiers.
    #[serde(skip_deserializing, default = "yes")]
    pub surface_checks: bool,
}

fn yes() -> bool {
    true
}

impl Default for WorkflowConfig {
    /// Five iterations, 30 min open time, 80 % coverage (assumptions for a cell operator's
    /// settings).
    fn default() -> Self {
        Self {
            max_iterations: 5,
            open_time_s: 1800.0,
            min_observed_fraction: 0.8,
            surface_checks: true,
        }
    }
}

impl WorkflowConfig {
    /// The checks the workflow asks for after `step` is worked: `(thickness, surface)`.
    pub fn checks_after(&self, step: ProductionStep) -> (bool, bool) {
        (step.thickness_checked(), self.surface_checks && step.surface_check().is_some())
    }

    /// Checks the values.
    pub fn validate(&self) -> Result<(), WorkflowError> {
        let bad = |name, value: f64, valid| Err(WorkflowError::Parameter { name, value, valid });
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "at least 1");
        }
        if !(self.open_time_s.is_finite() && self.open_time_s > 0.0) {
            return bad("open_time_s", self.open_time_s, "a positive number of seconds");
        }
        if !(0.0..=1.0).contains(&self.min_observed_fraction) {
            return bad("min_observed_fraction", self.min_observed_fraction, "a fraction in [0, 1]");
        }
        Ok(())
    }
}

/// An area the tool is to work again.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorkRegion {
    /// Where it lies.
    #[serde(flatten)]
    pub geometry: RegionGeometry,
    /// For a thickness correction: the nozzle setting that deposits the missing material.
    pub spray: Option<NozzleSetting>,
    /// For a thickness correction: the mean thickness missing, metres.
    pub missing_thickness_m: Option<f64>,
    /// For a thickness correction: the region's cells in the checked design grid (row-major
    /// indices), so that the cell can switch the nozzle on over the region only.
    #[serde(skip)]
    pub cells: Vec<u32>,
}

/// Why the cell must stop for a human.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum StopReason {
    /// Too much material: removal needs a person.
    TooMuchMaterial {
        /// Largest excess over the upper threshold, metres.
        excess_m: f64,
        /// Area of the regions with too much material, square metres.
        area_m2: f64,
    },
    /// Material is missing but no nozzle setting within limits deposits it.
    CannotCorrect {
        /// Mean thickness missing in the worst such region, metres.
        missing_m: f64,
    },
    /// Material is missing over at least a footprint, but any correction would push more
    /// of the surroundings it reaches over the upper threshold than it brings in.
    Uncorrectable {
        /// Mean thickness missing in the worst such region, metres.
        missing_m: f64,
        /// Area of those regions, square metres.
        area_m2: f64,
    },
    /// The checks did not pass within the allowed iterations.
    NoConvergence {
        /// Iterations done.
        iterations: usize,
    },
    /// The material to be worked is older than its open time.
    OpenTimeExceeded {
        /// Age of the material, seconds.
        age_s: f64,
        /// The open time, seconds.
        open_time_s: f64,
    },
    /// The sensor data cannot be judged; no action is taken on them.
    SensorUnusable {
        /// What is wrong.
        detail: String,
    },
}

/// What the cell is to do next.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "instruction", rename_all = "snake_case")]
pub enum Instruction {
    /// Work the whole design surface with the step's tool.
    Work {
        /// The step.
        step: ProductionStep,
    },
    /// Work again only these regions.
    Rework {
        /// The step.
        step: ProductionStep,
        /// The regions.
        regions: Vec<WorkRegion>,
    },
    /// Scan the part and run the step's checks.
    Check {
        /// The step.
        step: ProductionStep,
        /// Whether to check the thickness.
        thickness: bool,
        /// Whether to check the surface.
        surface: bool,
    },
    /// All four steps are done and every check passed.
    Finished,
    /// Stop for human intervention.
    Stop {
        /// The step during which the cell stopped.
        step: ProductionStep,
        /// Why.
        #[serde(flatten)]
        reason: StopReason,
    },
}

impl Instruction {
    /// A one-line description, e.g. `rework step I (2 regions)`.
    pub fn summary(&self) -> String {
        match self {
            Self::Work { step } => format!("work step {}", step.name()),
            Self::Rework { step, regions } => format!("rework step {} ({} region(s))", step.name(), regions.len()),
            Self::Check { step, .. } => format!("check step {}", step.name()),
            Self::Finished => "finished".to_owned(),
            Self::Stop { step, reason } => format!("stop in step {} ({reason:?})", step.name()),
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            Self::Work { .. } => "work",
            Self::Rework { .. } => "rework",
            Self::Check { .. } => "check",
            Self::Finished => "finished",
            Self::Stop { .. } => "stop",
        }
    }
}

/// One logged decision.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    /// Cell clock, seconds.
    pub time_s: f64,
    /// The step it concerns.
    pub step: ProductionStep,
    /// Corrective iteration within the step (0: the first pass).
    pub iteration: usize,
    /// What was decided.
    pub instruction: Instruction,
    /// Why, in words.
    pub reason: String,
}

/// The results of one round of checks, as the GFS computed them.
#[derive(Debug, Clone, Copy, Default)]
pub struct CheckResults<'a> {
    /// The thickness check, if the step has one.
    pub thickness: Option<&'a ThicknessReport>,
    /// The surface check on the part, if the step has one.
    pub surface: Option<&'a SurfaceMap>,
    /// A problem with the sensor data found before the checks (e.g. all frames invalid).
    pub sensor_problem: Option<&'a str>,
}

/// The production state machine.
#[derive(Debug, Clone)]
pub struct Workflow {
    config: WorkflowConfig,
    step: ProductionStep,
    iteration: usize,
    current: Instruction,
    /// When the layer that the next fresh-material step works was first applied.
    layer_applied_s: Option<f64>,
    log: Vec<Decision>,
}

impl Workflow {
    /// Starts a production at `time_s`: the first instruction is to spray GFRC.
    pub fn new(config: WorkflowConfig, time_s: f64) -> Result<Self, WorkflowError> {
        config.validate()?;
        let mut w = Self {
            config,
            step: ProductionStep::I,
            iteration: 0,
            current: Instruction::Finished,
            layer_applied_s: None,
            log: Vec::new(),
        };
        w.decide(
            time_s,
            Instruction::Work { step: ProductionStep::I },
            "production starts: spray GFRC over the design surface".to_owned(),
        );
        Ok(w)
    }

    /// What the cell is to do now.
    pub fn instruction(&self) -> &Instruction {
        &self.current
    }

    /// Every decision so far, oldest first.
    pub fn decisions(&self) -> &[Decision] {
        &self.log
    }

    /// The step in progress.
    pub fn step(&self) -> ProductionStep {
        self.step
    }

    /// The cell finished the work it was told to do at `time_s`; the next instruction is
    /// the step's checks.
    pub fn work_done(&mut self, time_s: f64) -> Result<&Instruction, WorkflowError> {
        let step = match &self.current {
            Instruction::Work { step } | Instruction::Rework { step, .. } => *step,
            other => {
                return Err(WorkflowError::OutOfOrder {
                    expected: other.kind(),
                    got: "work done",
                });
            }
        };
        if matches!(step, ProductionStep::I | ProductionStep::III) && self.iteration == 0 {
            self.layer_applied_s = Some(time_s);
        }
        let (thickness, surface) = self.config.checks_after(step);
        self.decide(
            time_s,
            Instruction::Check { step, thickness, surface },
            format!("step {} ({}) worked: scan and check", step.name(), step.description()),
        );
        Ok(&self.current)
    }

    /// The checks the current instruction asked for were run at `time_s` with `results`;
    /// returns the next instruction.
    pub fn checks_done(&mut self, time_s: f64, results: &CheckResults) -> Result<&Instruction, WorkflowError> {
        let Instruction::Check { step, thickness, surface } = self.current else {
            return Err(WorkflowError::OutOfOrder {
                expected: self.current.kind(),
                got: "checks done",
            });
        };
        if let Some(problem) = results.sensor_problem {
            return Ok(self.stop(time_s, step, StopReason::SensorUnusable { detail: problem.to_owned() }));
        }
        if (thickness && results.thickness.is_none()) || (surface && results.surface.is_none()) {
            return Err(WorkflowError::OutOfOrder {
                expected: "the results of every check of the step",
                got: "checks done with a result missing",
            });
        }
        if let Some(report) = results.thickness.filter(|_| thickness) {
            let areas = &report.areas;
            let design = areas.unobserved_m2 + areas.too_little_m2 + areas.sufficient_m2 + areas.too_much_m2;
            let observed = if design > 0.0 { 1.0 - areas.unobserved_m2 / design } else { 0.0 };
            if observed < self.config.min_observed_fraction {
                let detail = format!(
                    "the thickness scan observed {:.0} % of the design area, at least {:.0} % is needed",
                    observed * 100.0,
                    self.config.min_observed_fraction * 100.0
                );
                return Ok(self.stop(time_s, step, StopReason::SensorUnusable { detail }));
            }
            match report.decision {
                ThicknessDecision::StopForHuman => {
                    let reason = thickness_stop_reason(report);
                    return Ok(self.stop(time_s, step, reason));
                }
                ThicknessDecision::SprayMore => {
                    let regions: Vec<WorkRegion> = report
                        .actions
                        .iter()
                        .filter_map(|a| match a {
                            Action::SprayMore { region, missing_thickness_m, setting } => {
                                let r = &report.regions[*region];
                                Some(WorkRegion {
                                    geometry: RegionGeometry {
                                        area_m2: r.area_m2,
                                        centroid_base_m: r.centroid_base_m,
                                        bounds_base_m: r.bounds_base_m,
                                    },
                                    spray: Some(*setting),
                                    missing_thickness_m: Some(*missing_thickness_m),
                                    cells: r.cells.clone(),
                                })
                            }
                            _ => None,
                        })
                        .collect();
                    let area: f64 = regions.iter().map(|r| r.geometry.area_m2).sum();
                    let reason = format!(
                        "{} region(s) with too little material ({:.4} m²): spray more there",
                        regions.len(),
                        area
                    );
                    return Ok(self.rework(time_s, step, regions, reason));
                }
                ThicknessDecision::Rescan => {
                    return Ok(self.recheck(time_s, step, "large areas were not observed: scan again".to_owned()));
                }
                ThicknessDecision::Continue => {}
            }
        }
        if let Some(map) = results.surface.filter(|_| surface) {
            let observed = map.observed_fraction();
            if observed < self.config.min_observed_fraction {
                let detail = format!(
                    "the surface scan observed {:.0} % of the design area, at least {:.0} % is needed",
                    observed * 100.0,
                    self.config.min_observed_fraction * 100.0
                );
                return Ok(self.stop(time_s, step, StopReason::SensorUnusable { detail }));
            }
            let regions: Vec<WorkRegion> = map
                .regions
                .iter()
                .filter(|r| r.actionable)
                .map(|r| WorkRegion {
                    geometry: r.geometry,
                    spray: None,
                    missing_thickness_m: None,
                    cells: Vec::new(),
                })
                .collect();
            if !regions.is_empty() {
                let area: f64 = regions.iter().map(|r| r.geometry.area_m2).sum();
                let reason = format!(
                    "{} undesired surface region(s) ({:.4} m², {:.1} % desired): {} again there",
                    regions.len(),
                    area,
                    map.desired_fraction() * 100.0,
                    step.description()
                );
                return Ok(self.rework(time_s, step, regions, reason));
            }
        }
        Ok(self.advance(time_s, step, None))
    }

    /// The operator overrides the checks' outcome and goes on with the next step (a cell run
    /// without feedback, e.g. a fixed-pass baseline); `reason` is logged. Open time is still
    /// enforced.
    pub fn override_and_continue(&mut self, time_s: f64, reason: String) -> Result<&Instruction, WorkflowError> {
        let Instruction::Check { step, .. } = self.current else {
            return Err(WorkflowError::OutOfOrder {
                expected: self.current.kind(),
                got: "an override of the checks",
            });
        };
        Ok(self.advance(time_s, step, Some(reason)))
    }

    fn decide(&mut self, time_s: f64, instruction: Instruction, reason: String) {
        if let Instruction::Work { step } | Instruction::Rework { step, .. } | Instruction::Check { step, .. } =
            &instruction
        {
            self.step = *step;
        }
        self.log.push(Decision {
            time_s,
            step: self.step,
            iteration: self.iteration,
            instruction: instruction.clone(),
            reason,
        });
        self.current = instruction;
    }

    fn stop(&mut self, time_s: f64, step: ProductionStep, reason: StopReason) -> &Instruction {
        let text = match &reason {
            StopReason::TooMuchMaterial { excess_m, area_m2 } => format!(
                "too much material ({:.1} mm over the upper threshold on {area_m2:.4} m²): removal needs a human",
                excess_m * 1e3
            ),
            StopReason::CannotCorrect { missing_m } => format!(
                "{:.1} mm missing cannot be deposited by any nozzle setting within limits",
                missing_m * 1e3
            ),
            StopReason::Uncorrectable { missing_m, area_m2 } => format!(
                "{:.1} mm missing on {area_m2:.4} m² that no correction can lay without putting more of the surroundings over the upper threshold",
                missing_m * 1e3
            ),
            StopReason::NoConvergence { iterations } => {
                format!("the checks did not pass within {iterations} iterations")
            }
            StopReason::OpenTimeExceeded { age_s, open_time_s } => format!(
                "the material is {:.0} min old, past its open time of {:.0} min",
                age_s / 60.0,
                open_time_s / 60.0
            ),
            StopReason::SensorUnusable { detail } => format!("sensor data unusable: {detail}; no action taken"),
        };
        self.decide(time_s, Instruction::Stop { step, reason }, text);
        &self.current
    }

    fn open_time_exceeded(&self, time_s: f64, step: ProductionStep) -> Option<StopReason> {
        let applied = self.layer_applied_s.filter(|_| step.needs_fresh_material())?;
        let age_s = time_s - applied;
        (age_s > self.config.open_time_s).then_some(StopReason::OpenTimeExceeded {
            age_s,
            open_time_s: self.config.open_time_s,
        })
    }

    fn rework(&mut self, time_s: f64, step: ProductionStep, regions: Vec<WorkRegion>, reason: String) -> &Instruction {
        if self.iteration >= self.config.max_iterations {
            let iterations = self.iteration;
            return self.stop(time_s, step, StopReason::NoConvergence { iterations });
        }
        if let Some(reason) = self.open_time_exceeded(time_s, step) {
            return self.stop(time_s, step, reason);
        }
        self.iteration += 1;
        self.decide(time_s, Instruction::Rework { step, regions }, reason);
        &self.current
    }

    fn recheck(&mut self, time_s: f64, step: ProductionStep, reason: String) -> &Instruction {
        if self.iteration >= self.config.max_iterations {
            let iterations = self.iteration;
            return self.stop(time_s, step, StopReason::NoConvergence { iterations });
        }
        self.iteration += 1;
        let (thickness, surface) = self.config.checks_after(step);
        self.decide(time_s, Instruction::Check { step, thickness, surface }, reason);
        &self.current
    }

    /// Goes on after `step`: its checks passed, or an operator's `overridden` reason.
    fn advance(&mut self, time_s: f64, step: ProductionStep, overridden: Option<String>) -> &Instruction {
        let why = overridden.unwrap_or_else(|| format!("step {} passed its checks", step.name()));
        let Some(next) = step.next() else {
            let reason = format!("{why}: every step done");
            self.decide(time_s, Instruction::Finished, reason);
            return &self.current;
        };
        if let Some(reason) = self.open_time_exceeded(time_s, next) {
            return self.stop(time_s, next, reason);
        }
        self.iteration = 0;
        let reason = format!("{why}: go on with step {} ({})", next.name(), next.description());
        self.decide(time_s, Instruction::Work { step: next }, reason);
        &self.current
    }
}

/// The stop reason of a thickness report whose decision is to stop.
fn thickness_stop_reason(report: &ThicknessReport) -> StopReason {
    // The largest value and the summed area of the regions behind one kind of stop.
    let worst = |current: Option<(f64, f64)>, value: f64, region: usize| {
        let (v, a) = current.unwrap_or((f64::NEG_INFINITY, 0.0));
        Some((v.max(value), a + report.regions[region].area_m2))
    };
    let (mut excess, mut missing, mut uncorrectable) = (None, None, None);
    for action in &report.actions {
        match *action {
            Action::StopForHuman { region, excess_thickness_m } => excess = worst(excess, excess_thickness_m, region),
            Action::CannotSpray { region, missing_thickness_m, .. } => missing = worst(missing, missing_thickness_m, region),
            Action::Uncorrectable { region, missing_thickness_m } => uncorrectable = worst(uncorrectable, missing_thickness_m, region),
            _ => {}
        }
    }
    match (excess, missing, uncorrectable) {
        (Some((excess_m, area_m2)), _, _) => StopReason::TooMuchMaterial { excess_m, area_m2 },
        (None, Some((missing_m, _)), _) => StopReason::CannotCorrect { missing_m },
        (None, None, Some((missing_m, area_m2))) => StopReason::Uncorrectable { missing_m, area_m2 },
        (None, None, None) => StopReason::CannotCorrect { missing_m: f64::NAN },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deposition::NozzleLimits;
    use crate::surface_map::{SurfaceAreas, SurfaceRegion};
    use crate::thickness::{CheckMode, ClassAreas, Region, ThicknessClass, ThicknessConfig};

    fn geometry(area_m2: f64) -> RegionGeometry {
        RegionGeometry {
            area_m2,
            centroid_base_m: [1.3, 0.0, 0.5],
            bounds_base_m: [[1.2, -0.1, 0.5], [1.4, 0.1, 0.5]],
        }
    }

    fn thickness(decision: ThicknessDecision, actions: Vec<Action>, regions: Vec<Region>, unobserved_m2: f64) -> ThicknessReport {
        ThicknessReport {
            mode: CheckMode::Deviation,
            config: ThicknessConfig {
                low_m: -0.002,
                high_m: 0.003,
                target_m: None,
                min_region_area_m2: 0.001,
                correction_reach_m: 0.0,
                nozzle: NozzleLimits::default(),
            },
            target_m: 0.0,
            value_m: vec![],
            uncertainty_m: vec![],
            classes: vec![],
            regions,
            actions,
            decision,
            areas: ClassAreas { unobserved_m2, too_little_m2: 0.0, sufficient_m2: 1.0, too_much_m2: 0.0 },
        }
    }

    fn region(class: ThicknessClass, value: f64) -> Region {
        let g = geometry(0.01);
        Region {
            class,
            cells: vec![],
            cell_count: 10,
            area_m2: g.area_m2,
            centroid_base_m: g.centroid_base_m,
            bounds_base_m: g.bounds_base_m,
            mean_value_m: value,
            extreme_value_m: value,
            near_value_m: value,
            lift_m: f64::NAN,
            actionable: true,
        }
    }

    fn good_surface() -> SurfaceMap {
        SurfaceMap {
            label: vec![],
            regions: vec![],
            areas: SurfaceAreas { desired_m2: 1.0, undesired_m2: 0.0, unobserved_m2: 0.0 },
        }
    }

    fn ok_thickness() -> ThicknessReport {
        thickness(ThicknessDecision::Continue, vec![], vec![], 0.0)
    }

    /// Runs the work–check cycle of the current step once with the given results.
    fn cycle<'a>(w: &'a mut Workflow, t: f64, results: &CheckResults) -> &'a Instruction {
        w.work_done(t).expect("work was asked for");
        w.checks_done(t + 10.0, results).expect("checks were asked for")
    }

    #[test]
    fn without_surface_checks_only_the_thickness_is_asked_for() {
        let config = WorkflowConfig { surface_checks: false, ..WorkflowConfig::default() };
        let mut w = Workflow::new(config, 0.0).expect("valid");
        assert_eq!(w.work_done(10.0).expect("in order"), &Instruction::Check { step: ProductionStep::I, thickness: true, surface: false });
        let t = ok_thickness();
        let next = w.checks_done(20.0, &CheckResults { thickness: Some(&t), ..CheckResults::default() }).expect("in order").clone();
        assert_eq!(next, Instruction::Work { step: ProductionStep::II });
        w.work_done(30.0).expect("in order");
        assert_eq!(w.instruction(), &Instruction::Check { step: ProductionStep::II, thickness: false, surface: false });
        let next = w.checks_done(31.0, &CheckResults::default()).expect("in order").clone();
        assert_eq!(next, Instruction::Work { step: ProductionStep::III });
    }

    #[test]
    fn passing_checks_run_all_four_steps_to_the_end() {
        let mut w = Workflow::new(WorkflowConfig::default(), 0.0).expect("valid");
        let (t, s) = (ok_thickness(), good_surface());
        let both = CheckResults { thickness: Some(&t), surface: Some(&s), sensor_problem: None };
        assert_eq!(cycle(&mut w, 100.0, &both), &Instruction::Work { step: ProductionStep::II });
        assert_eq!(cycle(&mut w, 200.0, &both), &Instruction::Work { step: ProductionStep::III });
        assert_eq!(cycle(&mut w, 300.0, &both), &Instruction::Work { step: ProductionStep::IV });
        assert_eq!(cycle(&mut w, 400.0, &both), &Instruction::Finished);
        // start, then per step: check + next.
        assert_eq!(w.decisions().len(), 9);
    }

    #[test]
    fn too_little_material_asks_to_spray_more_only_there_until_the_limit() {
        let config = WorkflowConfig { max_iterations: 2, ..WorkflowConfig::default() };
        let mut w = Workflow::new(config, 0.0).expect("valid");
        let setting = NozzleSetting { speed_m_per_s: 0.4, standoff_m: 0.3, passes: 1, line_spacing_m: 0.08, thickness_per_pass_m: 0.002 };
        let thin = thickness(
            ThicknessDecision::SprayMore,
            vec![Action::SprayMore { region: 0, missing_thickness_m: 0.002, setting }],
            vec![region(ThicknessClass::TooLittle, -0.004)],
            0.0,
        );
        let s = good_surface();
        let results = CheckResults { thickness: Some(&thin), surface: Some(&s), sensor_problem: None };
        for _ in 0..2 {
            match cycle(&mut w, 100.0, &results) {
                Instruction::Rework { step: ProductionStep::I, regions } => {
                    assert_eq!(regions.len(), 1);
                    assert_eq!(regions[0].spray, Some(setting));
                }
                other => panic!("expected a rework, got {other:?}"),
            }
        }
        assert!(matches!(
            cycle(&mut w, 300.0, &results),
            Instruction::Stop { reason: StopReason::NoConvergence { iterations: 2 }, .. }
        ));
    }

    #[test]
    fn too_much_material_stops_for_a_human() {
        let mut w = Workflow::new(WorkflowConfig::default(), 0.0).expect("valid");
        let thick = thickness(
            ThicknessDecision::StopForHuman,
            vec![Action::StopForHuman { region: 0, excess_thickness_m: 0.004 }],
            vec![region(ThicknessClass::TooMuch, 0.007)],
            0.0,
        );
        let s = good_surface();
        let results = CheckResults { thickness: Some(&thick), surface: Some(&s), sensor_problem: None };
        match cycle(&mut w, 100.0, &results) {
            Instruction::Stop { step: ProductionStep::I, reason: StopReason::TooMuchMaterial { excess_m, area_m2 } } => {
                assert_eq!(*excess_m, 0.004);
                assert_eq!(*area_m2, 0.01);
            }
            other => panic!("expected a stop, got {other:?}"),
        }
        assert!(w.work_done(200.0).is_err(), "a stopped cell takes no more work");
    }

    #[test]
    fn a_deficit_no_correction_can_help_stops_for_a_human() {
        let mut w = Workflow::new(WorkflowConfig::default(), 0.0).expect("valid");
        let thin = thickness(
            ThicknessDecision::StopForHuman,
            vec![Action::Uncorrectable { region: 0, missing_thickness_m: 0.003 }],
            vec![region(ThicknessClass::TooLittle, -0.004)],
            0.0,
        );
        let s = good_surface();
        let results = CheckResults { thickness: Some(&thin), surface: Some(&s), sensor_problem: None };
        assert!(matches!(
            cycle(&mut w, 100.0, &results),
            Instruction::Stop { step: ProductionStep::I, reason: StopReason::Uncorrectable { missing_m, area_m2 } } if *missing_m == 0.003 && *area_m2 == 0.01
        ));
    }

    #[test]
    fn unusable_sensor_data_never_leads_to_spraying() {
        let mut w = Workflow::new(WorkflowConfig::default(), 0.0).expect("valid");
        let thin_but_blind = thickness(
            ThicknessDecision::SprayMore,
            vec![Action::SprayMore {
                region: 0,
                missing_thickness_m: 0.002,
                setting: NozzleSetting { speed_m_per_s: 0.4, standoff_m: 0.3, passes: 1, line_spacing_m: 0.08, thickness_per_pass_m: 0.002 },
            }],
            vec![region(ThicknessClass::TooLittle, -0.004)],
            9.0,
        );
        let s = good_surface();
        let results = CheckResults { thickness: Some(&thin_but_blind), surface: Some(&s), sensor_problem: None };
        assert!(matches!(
            cycle(&mut w, 100.0, &results),
            Instruction::Stop { reason: StopReason::SensorUnusable { .. }, .. }
        ));
        let mut w = Workflow::new(WorkflowConfig::default(), 0.0).expect("valid");
        let results = CheckResults { sensor_problem: Some("every frame is invalid"), ..CheckResults::default() };
        assert!(matches!(
            cycle(&mut w, 100.0, &results),
            Instruction::Stop { reason: StopReason::SensorUnusable { .. }, .. }
        ));
    }

    #[test]
    fn undesired_surface_is_worked_again_and_open_time_is_enforced() {
        let config = WorkflowConfig { open_time_s: 1000.0, ..WorkflowConfig::default() };
        let mut w = Workflow::new(config, 0.0).expect("valid");
        let (t, s) = (ok_thickness(), good_surface());
        let both = CheckResults { thickness: Some(&t), surface: Some(&s), sensor_problem: None };
        cycle(&mut w, 100.0, &both); // I done at t = 100: the GFRC layer's clock starts.
        let bad = SurfaceMap {
            label: vec![],
            regions: vec![
                SurfaceRegion { geometry: geometry(0.02), cells: vec![], actionable: true },
                SurfaceRegion { geometry: geometry(1e-5), cells: vec![], actionable: false },
            ],
            areas: SurfaceAreas { desired_m2: 0.9, undesired_m2: 0.1, unobserved_m2: 0.0 },
        };
        let surface_only = CheckResults { surface: Some(&bad), ..CheckResults::default() };
        match cycle(&mut w, 500.0, &surface_only) {
            Instruction::Rework { step: ProductionStep::II, regions } => assert_eq!(regions.len(), 1),
            other => panic!("expected re-compaction, got {other:?}"),
        }
        // Past the open time (1000 s after t = 100) re-compaction is refused.
        match cycle(&mut w, 1200.0, &surface_only) {
            Instruction::Stop { step: ProductionStep::II, reason: StopReason::OpenTimeExceeded { age_s, .. } } => {
                assert_eq!(*age_s, 1110.0);
            }
            other => panic!("expected an open-time stop, got {other:?}"),
        }
    }

    #[test]
    fn out_of_order_reports_are_refused() {
        let mut w = Workflow::new(WorkflowConfig::default(), 0.0).expect("valid");
        assert!(matches!(
            w.checks_done(1.0, &CheckResults::default()),
            Err(WorkflowError::OutOfOrder { .. })
        ));
        assert!(Workflow::new(WorkflowConfig { max_iterations: 0, ..WorkflowConfig::default() }, 0.0).is_err());
    }
}
