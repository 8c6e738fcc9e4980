//! The manual skilled professional: hand-made training samples on flat moulds.
//!
//! The source study trained its classifiers on 20 manual samples covering the six surface
//! types A–F, made by a skilled professional who worked patches of each sample well or
//! deliberately badly, then labelled the scans. [`manual_sample`] does the same with the
//! process models: a flat panel (default 0.3 m x 0.3 m at 1 mm) is divided into a grid of
//! patches; each patch is *intended* desired or undesired and, if undesired, gets a defect
//! mode of the step with a random severity. The professional then works each patch with the
//! real tool models along hand-held paths (seeded jitter of stand-off, lateral position, speed
//! and tilt), so patch borders blur as real ones do, and the labels come from the
//! professional's judgement ([`crate::professional::judge`]) of the resulting true state, not
//! from the intent: a mildly bad patch can be judged desired and vice versa.
//!
//! Defect modes: step I *thin* (fast single pass), *lumpy* (a lumpy mix), *open* (sprayed from
//! too far); step II *not rolled*, *light rolling*, *late rolling* (near the end of the open
//! time: fibres pulled out), *over-rolled* (excess force: marks and pulled fibres); step IV
//! *not trowelled*, *fast trowel* (chatter), *late trowel* (torn), *light trowel* (unfilled
//! pores).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::compaction::RollerConfig;
use crate::deposition::NozzleConfig;
use crate::error::{ProcessError, check_open_low, check_range};
use crate::grid::GridSpec;
use crate::material::{Layer, MaterialConfig, MaterialState};
use crate::mould::Mould;
use crate::professional::{DESIRED, JudgementConfig, LabelGrid, Step, UNDESIRED, judge};
use crate::rng::{component_rng, sub_seed};
use crate::tool_path::{TimedPose, line_pass};
use crate::trowel::TrowelConfig;

/// How a hand moves a tool.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HandConfig {
    /// Spray stand-off held by hand, metres.
    pub standoff_m: f64,
    /// RMS wander of the stand-off, metres.
    pub standoff_jitter_m: f64,
    /// RMS lateral wander across the pass, metres.
    pub lateral_jitter_m: f64,
    /// Relative RMS of the speed.
    pub speed_jitter: f64,
    /// RMS tilt of the spray gun's axis, radians.
    pub tilt_jitter_rad: f64,
    /// Typical period of the wander, seconds.
    pub jitter_period_s: f64,
    /// Pose sampling interval, seconds.
    pub sample_dt_s: f64,
    /// Spray speed, m/s.
    pub spray_speed_m_per_s: f64,
    /// Roller speed, m/s.
    pub roll_speed_m_per_s: f64,
    /// Trowel speed, m/s.
    pub trowel_speed_m_per_s: f64,
}

impl Default for HandConfig {
    /// Assumptions for a skilled hand: centimetre-level wander with periods of about a second.
    fn default() -> Self {
        Self {
            standoff_m: 0.3,
            standoff_jitter_m: 0.02,
            lateral_jitter_m: 0.004,
            speed_jitter: 0.12,
            tilt_jitter_rad: 0.04,
            jitter_period_s: 1.2,
            sample_dt_s: 0.02,
            spray_speed_m_per_s: 0.25,
            roll_speed_m_per_s: 0.15,
            trowel_speed_m_per_s: 0.12,
        }
    }
}

/// The manual sample generator.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ManualConfig {
    /// Centre of the panel (world), metres.
    pub centre_m: [f64; 3],
    /// Edge length of the square panel, metres.
    pub panel_size_m: f64,
    /// Grid cell size, metres.
    pub cell_m: f64,
    /// Patches along each side.
    pub patches_per_side: usize,
    /// Probability that a patch is meant to be undesired.
    pub undesired_probability: f64,
    /// Smallest defect severity, `[0, 1]`.
    pub severity_min: f64,
    /// Largest defect severity, `[0, 1]`.
    pub severity_max: f64,
    /// Hand movement.
    pub hand: HandConfig,
    /// The hand spray gun.
    pub nozzle: NozzleConfig,
    /// The hand roller.
    pub roller: RollerConfig,
    /// The hand trowel.
    pub trowel: TrowelConfig,
    /// The mix.
    pub material: MaterialConfig,
    /// The professional's judgement.
    pub judgement: JudgementConfig,
}

impl Default for ManualConfig {
    fn default() -> Self {
        Self {
            centre_m: [1.3, 0.0, 0.5],
            panel_size_m: 0.3,
            cell_m: 0.001,
            patches_per_side: 3,
            undesired_probability: 0.5,
            severity_min: 0.2,
            severity_max: 1.0,
            hand: HandConfig::default(),
            nozzle: NozzleConfig {
                flux_kg_per_s: 0.08,
                cone_half_angle_rad: 0.15,
                nominal_standoff_m: 0.3,
                ..NozzleConfig::default()
            },
            roller: RollerConfig {
                width_m: 0.08,
                ..RollerConfig::default()
            },
            trowel: TrowelConfig {
                width_m: 0.12,
                wipe_at_end: true,
                ..TrowelConfig::default()
            },
            material: MaterialConfig::default(),
            judgement: JudgementConfig::default(),
        }
    }
}

impl ManualConfig {
    /// Checks the generator's own parameters (the tools check theirs when used).
    pub fn validate(&self) -> Result<(), ProcessError> {
        check_range("manual.panel_size_m", self.panel_size_m, 0.05, 2.0, "[0.05, 2] m")?;
        check_range("manual.patches_per_side", self.patches_per_side as f64, 1.0, 10.0, "1 to 10")?;
        check_range("manual.undesired_probability", self.undesired_probability, 0.0, 1.0, "[0, 1]")?;
        check_range("manual.severity_min", self.severity_min, 0.0, 1.0, "[0, 1]")?;
        check_range("manual.severity_max", self.severity_max, self.severity_min, 1.0, "[severity_min, 1]")?;
        let h = &self.hand;
        check_range("manual.hand.standoff_m", h.standoff_m, 0.1, 1.0, "[0.1, 1] m")?;
        check_range("manual.hand.standoff_jitter_m", h.standoff_jitter_m, 0.0, 0.1, "[0, 0.1] m")?;
        check_range("manual.hand.lateral_jitter_m", h.lateral_jitter_m, 0.0, 0.05, "[0, 0.05] m")?;
        check_range("manual.hand.speed_jitter", h.speed_jitter, 0.0, 0.5, "[0, 0.5]")?;
        check_range("manual.hand.tilt_jitter_rad", h.tilt_jitter_rad, 0.0, 0.3, "[0, 0.3] rad")?;
        check_open_low("manual.hand.jitter_period_s", h.jitter_period_s, 0.0, 60.0, "(0, 60] s")?;
        check_open_low("manual.hand.sample_dt_s", h.sample_dt_s, 0.0, 1.0, "(0, 1] s")?;
        for (name, v) in [
            ("manual.hand.spray_speed_m_per_s", h.spray_speed_m_per_s),
            ("manual.hand.roll_speed_m_per_s", h.roll_speed_m_per_s),
            ("manual.hand.trowel_speed_m_per_s", h.trowel_speed_m_per_s),
        ] {
            check_open_low(name, v, 0.0, 1.0, "(0, 1] m/s")?;
        }
        Ok(())
    }
}

/// A deliberate defect of a patch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Defect {
    /// Step I: one fast pass, too little material.
    Thin,
    /// Step I: a lumpy mix.
    Lumpy,
    /// Step I: sprayed from too far (open, rough, porous).
    Open,
    /// Step II: left unrolled.
    NotRolled,
    /// Step II: rolled with too little force.
    LightRolling,
    /// Step II: rolled near the end of the open time.
    LateRolling,
    /// Step II: rolled with excess force.
    OverRolled,
    /// Step IV: left untrowelled.
    NotTrowelled,
    /// Step IV: trowelled too fast (chatter).
    FastTrowel,
    /// Step IV: trowelled near the end of the open time (torn).
    LateTrowel,
    /// Step IV: trowelled with too little force (unfilled pores).
    LightTrowel,
}

impl Defect {
    /// How far the defect's tool setting is from a good one at `severity` (`[0, 1]`), as a
    /// multiple of the good value: *thin*, the spray speed; *lumpy*, the mix's lump rate;
    /// *open*, the spray stand-off; *light* and *over-rolled*, the roller force; *fast
    /// trowel*, the trowel's chatter speed; *light trowel*, the trowel force; *late* rolling
    /// or trowelling, the share of the open time gone when the tool works; *not* rolled or
    /// trowelled, 0 (the tool leaves the patch alone). Assumptions, chosen so that severity
    /// 0.2 is a mild defect the professional may judge desired and 1 a plain one; the robotic
    /// sample panels' deliberate defects use the same settings.
    pub fn setting_factor(self, severity: f64) -> f64 {
        match self {
            Self::Thin => 2.0 + 3.0 * severity,
            Self::Lumpy => 10.0 + 40.0 * severity,
            Self::Open => 1.4 + 0.8 * severity,
            Self::NotRolled | Self::NotTrowelled => 0.0,
            Self::LightRolling => 0.1 + 0.3 * (1.0 - severity),
            Self::LateRolling | Self::LateTrowel => 0.8 + 0.19 * severity,
            Self::OverRolled => 2.0 + 3.0 * severity,
            Self::FastTrowel => 1.5 + 1.5 * severity,
            Self::LightTrowel => 0.05 + 0.2 * (1.0 - severity),
        }
    }

    fn modes(step: Step) -> &'static [Defect] {
        match step {
            Step::I => &[Self::Thin, Self::Lumpy, Self::Open],
            Step::II => &[Self::NotRolled, Self::LightRolling, Self::LateRolling, Self::OverRolled],
            Step::IV => &[Self::NotTrowelled, Self::FastTrowel, Self::LateTrowel, Self::LightTrowel],
        }
    }
}

/// One patch of a manual sample and what the professional meant to do with it.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    /// World x range, metres.
    pub x_range_m: [f64; 2],
    /// World y range, metres.
    pub y_range_m: [f64; 2],
    /// The defect made on purpose, `None` for a patch worked well.
    pub defect: Option<Defect>,
    /// Severity of the defect, `[0, 1]`.
    pub severity: f64,
}

/// A manual training sample: the worked panel, the intent and the professional's labels.
#[derive(Debug, Clone)]
pub struct ManualSample {
    /// The checked step the sample is for.
    pub step: Step,
    /// The panel with its material (the ground truth).
    pub state: MaterialState,
    /// The patches.
    pub patches: Vec<Patch>,
    /// Intended label per cell ([`DESIRED`] / [`UNDESIRED`] by patch).
    pub intended: Vec<u8>,
    /// The professional's labels of the result.
    pub labels: LabelGrid,
}

/// Makes one manual sample for `step`, drawing everything from `rng`.
pub fn manual_sample(step: Step, config: &ManualConfig, rng: &mut ChaCha8Rng) -> Result<ManualSample, ProcessError> {
    config.validate()?;
    let c = Vector3::from(config.centre_m);
    let grid = GridSpec::centred(c, [config.panel_size_m; 2], config.cell_m).map_err(|_| ProcessError::Parameter {
        name: "manual.cell_m",
        value: config.cell_m,
        valid: "a cell size giving a valid grid ([0.0001, 0.01] m, at most 16 M cells)",
    })?;
    let mut state = MaterialState::new(Mould::flat(grid), config.material.clone(), 0.0, rng.random())?;
    let patches = layout(step, config, rng);
    let mut hand = Hand { config, rng };
    let t_judge = match step {
        Step::I => {
            // The deliberate defects first, then the good patches, whose spray overlaps the
            // defects' borders as it would when a professional tidies around them.
            let mut t = 0.0;
            for p in patches.iter().filter(|p| p.defect.is_some()).chain(patches.iter().filter(|p| p.defect.is_none())) {
                t = hand.spray_patch(&mut state, p, t)?;
            }
            t + 60.0
        }
        Step::II => {
            let t = hand.spray_panel(&mut state, Layer::Gfrc, 0.0)?;
            hand.roll_patches(&mut state, &patches, t + 120.0, 0.0)?
        }
        Step::IV => {
            let t = hand.spray_panel(&mut state, Layer::Gfrc, 0.0)?;
            let good: Vec<Patch> = patches.iter().map(|p| Patch { defect: None, ..p.clone() }).collect();
            let t = hand.roll_patches(&mut state, &good, t + 120.0, 0.0)?;
            let concrete_s = t + 120.0;
            let t = hand.spray_panel(&mut state, Layer::Concrete, concrete_s)?;
            hand.trowel_patches(&mut state, &patches, t + 180.0, concrete_s)?
        }
    };
    state.advance_to(t_judge.max(state.now_s()))?;
    let labels = judge(&state, step, &config.judgement, hand.rng)?;
    let mut intended = vec![DESIRED; grid.len()];
    for p in patches.iter().filter(|p| p.defect.is_some()) {
        for (i, v) in intended.iter_mut().enumerate() {
            let (x, y) = (grid.x_m(i % grid.nx), grid.y_m(i / grid.nx));
            if x >= p.x_range_m[0] && x < p.x_range_m[1] && y >= p.y_range_m[0] && y < p.y_range_m[1] {
                *v = UNDESIRED;
            }
        }
    }
    Ok(ManualSample {
        step,
        state,
        patches,
        intended,
        labels,
    })
}

/// The study's training set: `count` manual samples (the study made 20) split over the
/// checked steps in the study's proportions (20 gives 7 for step I, 7 for II, 6 for IV),
/// sample `k` drawn from the component stream `manual-k` of `seed`.
pub fn training_set(config: &ManualConfig, seed: u64, count: usize) -> Result<Vec<ManualSample>, ProcessError> {
    let per_step = (count * 7 + 10) / 20;
    (0..count)
        .map(|k| {
            let step = if k < per_step {
                Step::I
            } else if k < 2 * per_step {
                Step::II
            } else {
                Step::IV
            };
            manual_sample(step, config, &mut component_rng(sub_seed(seed, "manual"), &format!("manual-{k}")))
        })
        .collect()
}

fn layout(step: Step, config: &ManualConfig, rng: &mut ChaCha8Rng) -> Vec<Patch> {
    let n = config.patches_per_side;
    let size = config.panel_size_m / n as f64;
    let (x0, y0) = (config.centre_m[0] - 0.5 * config.panel_size_m, config.centre_m[1] - 0.5 * config.panel_size_m);
    let modes = Defect::modes(step);
    let mut patches: Vec<Patch> = (0..n * n)
        .map(|k| {
            let (px, py) = ((k % n) as f64, (k / n) as f64);
            let bad = rng.random_bool(config.undesired_probability);
            let mode = modes[rng.random_range(0..modes.len())];
            let severity = rng.random_range(config.severity_min..=config.severity_max);
            Patch {
                x_range_m: [x0 + px * size, x0 + (px + 1.0) * size],
                y_range_m: [y0 + py * size, y0 + (py + 1.0) * size],
                defect: bad.then_some(mode),
                severity,
            }
        })
        .collect();
    // Every sample shows both classes, as the study's samples did.
    if n * n > 1 {
        let bad = patches.iter().filter(|p| p.defect.is_some()).count();
        if bad == 0 || bad == n * n {
            let k = rng.random_range(0..n * n);
            patches[k].defect = if bad == 0 { Some(modes[rng.random_range(0..modes.len())]) } else { None };
        }
    }
    patches
}

/// The professional's hands: paths with jitter, and the tool calls per patch.
struct Hand<'a> {
    config: &'a ManualConfig,
    rng: &'a mut ChaCha8Rng,
}

/// A smooth random wander: two sinusoids with random phases and periods.
#[derive(Clone, Copy)]
struct Wander {
    comps: [(f64, f64, f64); 2],
}

impl Wander {
    fn new(rng: &mut ChaCha8Rng, rms: f64, period_s: f64) -> Self {
        // Two equal components of amplitude a have RMS a; each draws a period within +-40 %.
        let mut comp = || {
            let period = period_s * rng.random_range(0.6..1.4);
            (rms, std::f64::consts::TAU / period, rng.random::<f64>() * std::f64::consts::TAU)
        };
        Self { comps: [comp(), comp()] }
    }

    fn at(&self, t: f64) -> f64 {
        self.comps.iter().map(|(a, w, p)| a * (w * t + p).sin()).sum()
    }
}

impl Hand<'_> {
    /// A hand-held straight pass: a line pass with wander in height, across the pass, speed and
    /// tilt (a pressed tool is kept flat on the surface by feel, so its passes use no height or
    /// tilt wander).
    fn pass(&mut self, from: Point3<f64>, to: Point3<f64>, speed: f64, start_s: f64, vertical_rms: f64, tilt_rms: f64) -> Result<Vec<TimedPose>, ProcessError> {
        let h = &self.config.hand;
        let ideal = line_pass(from, to, speed, h.sample_dt_s, start_s)?;
        let lateral = Wander::new(self.rng, h.lateral_jitter_m / 2f64.sqrt(), h.jitter_period_s);
        let vertical = Wander::new(self.rng, vertical_rms / 2f64.sqrt(), h.jitter_period_s);
        let pace = Wander::new(self.rng, h.speed_jitter / 2f64.sqrt(), h.jitter_period_s);
        let tilt_a = Wander::new(self.rng, tilt_rms / 2f64.sqrt(), h.jitter_period_s);
        let tilt_b = Wander::new(self.rng, tilt_rms / 2f64.sqrt(), h.jitter_period_s);
        let dir = (to - from).normalize();
        let across = Vector3::new(-dir.y, dir.x, 0.0);
        let mut t = start_s;
        let mut out = Vec::with_capacity(ideal.len());
        for (k, p) in ideal.iter().enumerate() {
            if k > 0 {
                let dt = p.time_s - ideal[k - 1].time_s;
                t += dt / (1.0 + pace.at(p.time_s)).max(0.5);
            }
            let s = p.time_s;
            let pos = p.position() + across * lateral.at(s) + Vector3::z() * vertical.at(s);
            let tilt = UnitQuaternion::from_scaled_axis(dir * tilt_a.at(s) + across * tilt_b.at(s));
            out.push(TimedPose {
                time_s: t,
                world_from_tcp: Isometry3::from_parts(Translation3::from(pos.coords), tilt * p.world_from_tcp.rotation),
            });
        }
        Ok(out)
    }

    /// Mean smooth surface height (world z) over a rectangle.
    fn surface_z(state: &MaterialState, xr: [f64; 2], yr: [f64; 2]) -> f64 {
        let g = *state.grid();
        let (mut sum, mut n) = (0.0, 0usize);
        for i in 0..g.len() {
            let (x, y) = (g.x_m(i % g.nx), g.y_m(i / g.nx));
            if x >= xr[0] && x <= xr[1] && y >= yr[0] && y <= yr[1] {
                sum += f64::from(state.smooth_height(i));
                n += 1;
            }
        }
        g.origin_m.z + if n > 0 { sum / n as f64 } else { 0.0 }
    }

    /// Sprays a raster over a rectangle with `passes` crossing passes; returns the end time.
    #[allow(clippy::too_many_arguments)]
    fn spray_area(&mut self, state: &mut MaterialState, layer: Layer, nozzle: &NozzleConfig, xr: [f64; 2], yr: [f64; 2], passes: usize, speed: f64, standoff: f64, start_s: f64) -> Result<f64, ProcessError> {
        let sigma = nozzle.footprint_sigma_m(standoff);
        let spacing = 1.5 * sigma;
        let z = Self::surface_z(state, xr, yr) + standoff;
        let mut t = start_s;
        for pass in 0..passes {
            let along_x = pass % 2 == 0;
            let (a, b) = if along_x { (xr, yr) } else { (yr, xr) };
            let lines = ((b[1] - b[0]) / spacing).ceil().max(1.0) as usize;
            let mut path: Vec<TimedPose> = Vec::new();
            for l in 0..lines {
                let v = b[0] + (l as f64 + 0.5) * (b[1] - b[0]) / lines as f64;
                let (s, e) = if l % 2 == 0 { (a[0] - sigma, a[1] + sigma) } else { (a[1] + sigma, a[0] - sigma) };
                let (from, to) = if along_x { (Point3::new(s, v, z), Point3::new(e, v, z)) } else { (Point3::new(v, s, z), Point3::new(v, e, z)) };
                let start = path.last().map_or(t, |p| p.time_s + 0.3);
                let (jitter, tilt) = (self.config.hand.standoff_jitter_m, self.config.hand.tilt_jitter_rad);
                path.extend(self.pass(from, to, speed, start, jitter, tilt)?);
            }
            state.spray(layer, nozzle, &path, self.rng)?;
            t = state.now_s() + 1.0;
        }
        Ok(t)
    }

    fn spray_panel(&mut self, state: &mut MaterialState, layer: Layer, start_s: f64) -> Result<f64, ProcessError> {
        let (xr, yr) = panel_ranges(self.config);
        let h = self.config.hand.clone();
        let nozzle = self.config.nozzle.clone();
        self.spray_area(state, layer, &nozzle, xr, yr, 2, h.spray_speed_m_per_s, h.standoff_m, start_s)
    }

    fn spray_patch(&mut self, state: &mut MaterialState, p: &Patch, start_s: f64) -> Result<f64, ProcessError> {
        let h = self.config.hand.clone();
        let mut nozzle = self.config.nozzle.clone();
        let (mut passes, mut speed, mut standoff) = (2, h.spray_speed_m_per_s, h.standoff_m);
        match p.defect {
            Some(d @ Defect::Thin) => {
                passes = 1;
                speed = (speed * d.setting_factor(p.severity)).min(0.7 * nozzle.max_speed_m_per_s);
            }
            Some(d @ Defect::Lumpy) => nozzle.clumps.rate_per_s *= d.setting_factor(p.severity),
            Some(d @ Defect::Open) => {
                standoff *= d.setting_factor(p.severity);
                speed *= 1.2;
            }
            _ => {}
        }
        let spray_to = standoff.min(nozzle.max_standoff_m * 0.95);
        self.spray_area(state, Layer::Gfrc, &nozzle, p.x_range_m, p.y_range_m, passes, speed, spray_to, start_s)
    }

    /// Tool passes along x covering a patch with a tool of `width`, back and forth `repeats`
    /// times; returns the end time.
    #[allow(clippy::too_many_arguments)]
    fn tool_patch(
        &mut self,
        state: &mut MaterialState,
        p: &Patch,
        width: f64,
        speed: f64,
        repeats: usize,
        start_s: f64,
        mut apply: impl FnMut(&mut MaterialState, &[TimedPose], &mut ChaCha8Rng) -> Result<(), ProcessError>,
    ) -> Result<f64, ProcessError> {
        let (xr, yr) = (p.x_range_m, p.y_range_m);
        let lanes = ((yr[1] - yr[0]) / (0.8 * width)).ceil().max(1.0) as usize;
        let mut t = start_s;
        for r in 0..repeats {
            for l in 0..lanes {
                let y = yr[0] + (l as f64 + 0.5) * (yr[1] - yr[0]) / lanes as f64;
                let z = Self::surface_z(state, xr, [y - 0.5 * width, y + 0.5 * width]);
                let (s, e) = if (r + l) % 2 == 0 { (xr[0], xr[1]) } else { (xr[1], xr[0]) };
                let path = self.pass(Point3::new(s, y, z), Point3::new(e, y, z), speed, t.max(state.now_s()), 0.0, 0.0)?;
                apply(state, &path, self.rng)?;
                t = state.now_s() + 0.5;
            }
        }
        Ok(t)
    }

    /// Rolls every patch as its intent says; `layer_start_s` is when the GFRC was sprayed.
    fn roll_patches(&mut self, state: &mut MaterialState, patches: &[Patch], start_s: f64, layer_start_s: f64) -> Result<f64, ProcessError> {
        let open = self.config.material.open_time_s;
        let speed = self.config.hand.roll_speed_m_per_s;
        let mut t = start_s;
        // Late patches last, so the clock can move forward to their working time.
        let mut order: Vec<&Patch> = patches.iter().filter(|p| p.defect != Some(Defect::LateRolling)).collect();
        order.extend(patches.iter().filter(|p| p.defect == Some(Defect::LateRolling)));
        for p in order {
            let mut roller = self.config.roller.clone();
            let mut repeats = 2;
            match p.defect {
                Some(Defect::NotRolled) => continue,
                Some(d @ Defect::LightRolling) => {
                    roller.force_n *= d.setting_factor(p.severity);
                    repeats = 1;
                }
                Some(d @ Defect::LateRolling) => t = t.max(layer_start_s + open * d.setting_factor(p.severity)),
                Some(d @ Defect::OverRolled) => roller.force_n *= d.setting_factor(p.severity),
                _ => {}
            }
            let width = roller.width_m;
            t = self.tool_patch(state, p, width, speed, repeats, t, |s, path, _| s.roll(&roller, path).map(|_| ()))?;
        }
        Ok(t + 30.0)
    }

    /// Trowels every patch as its intent says; `layer_start_s` is when the concrete was sprayed.
    fn trowel_patches(&mut self, state: &mut MaterialState, patches: &[Patch], start_s: f64, layer_start_s: f64) -> Result<f64, ProcessError> {
        let open = self.config.material.open_time_s;
        let mut t = start_s;
        let mut order: Vec<&Patch> = patches.iter().filter(|p| p.defect != Some(Defect::LateTrowel)).collect();
        order.extend(patches.iter().filter(|p| p.defect == Some(Defect::LateTrowel)));
        for p in order {
            let mut trowel = self.config.trowel.clone();
            let mut speed = self.config.hand.trowel_speed_m_per_s;
            match p.defect {
                Some(Defect::NotTrowelled) => continue,
                Some(d @ Defect::FastTrowel) => speed = (trowel.chatter_speed_m_per_s * d.setting_factor(p.severity)).min(0.6 * trowel.max_speed_m_per_s),
                Some(d @ Defect::LateTrowel) => t = t.max(layer_start_s + open * d.setting_factor(p.severity)),
                Some(d @ Defect::LightTrowel) => trowel.force_n *= d.setting_factor(p.severity),
                _ => {}
            }
            let width = trowel.width_m;
            t = self.tool_patch(state, p, width, speed, 2, t, |s, path, rng| s.trowel(&trowel, path, rng).map(|_| ()))?;
        }
        Ok(t + 30.0)
    }
}

fn panel_ranges(config: &ManualConfig) -> ([f64; 2], [f64; 2]) {
    let h = 0.5 * config.panel_size_m;
    (
        [config.centre_m[0] - h, config.centre_m[0] + h],
        [config.centre_m[1] - h, config.centre_m[1] + h],
    )
}
