//! The skilled professional's judgement: per-cell ground-truth labels for the checked steps.
//!
//! After steps I, II and IV the professional of the source study labelled every pixel of a
//! scan as desired or undesired (surface types A/B, C/D, E/F). This module reproduces that
//! judgement from the true state with explicit criteria, evaluated on window means over a
//! square of half-size `radius_m` (a person judges a patch, not a millimetre cell; windows are
//! clamped at the grid edge, as the study padded its images):
//!
//! | step | undesired if (any) |
//! |---|---|
//! | I (A/B) | GFRC thinner than `min_cover_m` (an open, patchy cover through which the mould shows), mean lump height above `max_clump_m`, open pores above `max_voids`, micro-texture Rq above `max_rq_m` |
//! | II (C/D) | compaction below `min_compaction`, fibre exposure above `max_fibre_exposure`, tool marks above `max_mark_m`, Rq above `max_rq_m` |
//! | IV (E/F) | concrete thinner than `min_cover_m`, Rq above `max_rq_m`, marks above `max_mark_m`, pores above `max_voids`, torn above `max_torn` |
//!
//! Each criterion gives a ratio that is 1 at its threshold; the cell's *badness* is the largest
//! ratio. Rq is the window standard deviation of the micro-texture (the mould's shape and the
//! gentle thickness gradients of the spray pattern do not count; lumps and tool marks have
//! their own criteria).
//!
//! Annotation noise: the badness is multiplied by `exp(noise_amplitude * n(x, y))` with `n` a
//! smooth unit-variance field of correlation `noise_scale_m`, seeded. This moves class borders
//! by a few millimetres where the badness is near 1 and leaves clear cases alone, as a
//! human's uncertain strokes along a border would. Optionally, cells whose noisy badness is
//! within `ignore_band` (in log units) of 1 are left unlabelled.
//!
//! Labels follow ARCHITECTURE.md: 0 ignore, 1 desired, 2 undesired. For steps II and IV cells
//! without material are ignored; after step I they are undesired (not covered).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::error::{ProcessError, check_range};
use crate::grid::GridSpec;
use crate::material::MaterialState;
use crate::noise::Fbm;

/// Label value: unlabelled or invalid.
pub const IGNORE: u8 = 0;
/// Label value: desired surface (types A, C, E).
pub const DESIRED: u8 = 1;
/// Label value: undesired surface (types B, D, F).
pub const UNDESIRED: u8 = 2;

/// A checked production step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
pub enum Step {
    /// After spraying GFRC: types A (desired) and B (undesired).
    I,
    /// After compacting: types C and D.
    II,
    /// After trowelling: types E and F.
    IV,
}

impl Step {
    /// The surface-type letters `(desired, undesired)` of the step.
    pub fn surface_types(self) -> (char, char) {
        match self {
            Self::I => ('A', 'B'),
            Self::II => ('C', 'D'),
            Self::IV => ('E', 'F'),
        }
    }
}

/// Criteria after step I.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepICriteria {
    /// Thinnest acceptable GFRC, metres.
    pub min_cover_m: f64,
    /// Largest acceptable window-mean lump height, metres.
    pub max_clump_m: f64,
    /// Largest acceptable open-pore fraction.
    pub max_voids: f64,
    /// Largest acceptable micro-texture Rq, metres.
    pub max_rq_m: f64,
}

impl Default for StepICriteria {
    fn default() -> Self {
        Self {
            min_cover_m: 5e-3,
            max_clump_m: 0.3e-3,
            max_voids: 0.11,
            max_rq_m: 0.5e-3,
        }
    }
}

/// Criteria after step II.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepIICriteria {
    /// Lowest acceptable degree of compaction.
    pub min_compaction: f64,
    /// Largest acceptable fibre exposure.
    pub max_fibre_exposure: f64,
    /// Largest acceptable window-mean tool-mark height, metres.
    pub max_mark_m: f64,
    /// Largest acceptable micro-texture Rq, metres.
    pub max_rq_m: f64,
}

impl Default for StepIICriteria {
    fn default() -> Self {
        Self {
            min_compaction: 0.8,
            max_fibre_exposure: 0.12,
            max_mark_m: 0.2e-3,
            max_rq_m: 0.35e-3,
        }
    }
}

/// Criteria after step IV.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepIVCriteria {
    /// Thinnest acceptable concrete, metres.
    pub min_cover_m: f64,
    /// Largest acceptable micro-texture Rq, metres.
    pub max_rq_m: f64,
    /// Largest acceptable window-mean tool-mark height, metres.
    pub max_mark_m: f64,
    /// Largest acceptable open-pore fraction.
    pub max_voids: f64,
    /// Largest acceptable torn-surface severity.
    pub max_torn: f64,
}

impl Default for StepIVCriteria {
    fn default() -> Self {
        Self {
            min_cover_m: 2e-3,
            max_rq_m: 0.15e-3,
            max_mark_m: 0.08e-3,
            max_voids: 0.03,
            max_torn: 0.1,
        }
    }
}

/// How the professional judges.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JudgementConfig {
    /// Half-size of the judged window, metres.
    pub radius_m: f64,
    /// RMS of the annotation noise on the log badness.
    pub noise_amplitude: f64,
    /// Correlation length of the annotation noise, metres.
    pub noise_scale_m: f64,
    /// Log-badness band around the border left unlabelled (0: label everything).
    pub ignore_band: f64,
    /// Step I criteria.
    pub step_i: StepICriteria,
    /// Step II criteria.
    pub step_ii: StepIICriteria,
    /// Step IV criteria.
    pub step_iv: StepIVCriteria,
}

impl Default for JudgementConfig {
    /// Assumptions: a 2 cm window, borders jittered by 15 % in badness over 1.5 cm.
    ///
    /// The window is the scale at which the professional marks an area desired or not. A
    /// person annotating a scan paints areas, not the millimetre around each lump; the
    /// source study's classifiers did best at a 15 mm feature radius, presumably the scale
    /// at which its labels were coherent. A 1 cm window (the value before) labelled the gaps
    /// between a lumpy patch's lumps desired, which no 15 mm feature can separate:
    /// classifier I then reached 74 % on the manual validation against the study's 85 %;
    /// with 2 cm, 84.7 % (`classifier_transfer.toml`, seed 21). A 3 cm window gives 85 %
    /// (before the surface check's wet rejection), and a classifier IV that finds the side
    /// ridges and stop marks each re-trowel leaves anew: quickstart then stops after five
    /// re-trowels (with 2 cm step IV passes at its first check).
    fn default() -> Self {
        Self {
            radius_m: 0.010,
            noise_amplitude: 0.15,
            noise_scale_m: 0.015,
            ignore_band: 0.0,
            step_i: StepICriteria::default(),
            step_ii: StepIICriteria::default(),
            step_iv: StepIVCriteria::default(),
        }
    }
}

impl JudgementConfig {
    /// Checks every parameter against its valid range.
    pub fn validate(&self) -> Result<(), ProcessError> {
        check_range("judgement.radius_m", self.radius_m, 0.0, 0.1, "[0, 0.1] m")?;
        check_range("judgement.noise_amplitude", self.noise_amplitude, 0.0, 2.0, "[0, 2]")?;
        check_range("judgement.noise_scale_m", self.noise_scale_m, 1e-3, 1.0, "[0.001, 1] m")?;
        check_range("judgement.ignore_band", self.ignore_band, 0.0, 2.0, "[0, 2]")?;
        let (a, b, c) = (&self.step_i, &self.step_ii, &self.step_iv);
        let pos = |name, v| crate::error::check_open_low(name, v, 0.0, 1.0, "(0, 1]");
        pos("judgement.step_i.min_cover_m", a.min_cover_m)?;
        pos("judgement.step_i.max_clump_m", a.max_clump_m)?;
        pos("judgement.step_i.max_voids", a.max_voids)?;
        pos("judgement.step_i.max_rq_m", a.max_rq_m)?;
        check_range("judgement.step_ii.min_compaction", b.min_compaction, 0.0, 0.999, "[0, 0.999]")?;
        pos("judgement.step_ii.max_fibre_exposure", b.max_fibre_exposure)?;
        pos("judgement.step_ii.max_mark_m", b.max_mark_m)?;
        pos("judgement.step_ii.max_rq_m", b.max_rq_m)?;
        pos("judgement.step_iv.min_cover_m", c.min_cover_m)?;
        pos("judgement.step_iv.max_rq_m", c.max_rq_m)?;
        pos("judgement.step_iv.max_mark_m", c.max_mark_m)?;
        pos("judgement.step_iv.max_voids", c.max_voids)?;
        pos("judgement.step_iv.max_torn", c.max_torn)?;
        Ok(())
    }
}

/// Per-cell labels of one step on the material grid.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelGrid {
    /// The grid (the material state's).
    pub grid: GridSpec,
    /// The judged step.
    pub step: Step,
    /// Label per cell: [`IGNORE`], [`DESIRED`] or [`UNDESIRED`].
    pub labels: Vec<u8>,
    /// Badness per cell before annotation noise (1 at the thresholds; infinite where
    /// uncovered after step I, 0 where ignored).
    pub badness: Vec<f32>,
}

impl LabelGrid {
    /// Fraction of the labelled cells that are undesired (0 if none is labelled).
    pub fn undesired_fraction(&self) -> f64 {
        let labelled = self.labels.iter().filter(|l| **l != IGNORE).count();
        let bad = self.labels.iter().filter(|l| **l == UNDESIRED).count();
        if labelled == 0 { 0.0 } else { bad as f64 / labelled as f64 }
    }

    /// A label image aligned with a camera view: `cell_ids[p]` is the cell seen by pixel `p`
    /// (the ToF model's per-pixel truth), `u32::MAX` where the pixel sees no surface cell
    /// (label [`IGNORE`]). An id beyond the grid is an error.
    pub fn to_image(&self, cell_ids: &[u32]) -> Result<Vec<u8>, ProcessError> {
        cell_ids
            .iter()
            .enumerate()
            .map(|(pixel, &id)| {
                if id == u32::MAX {
                    Ok(IGNORE)
                } else {
                    self.labels.get(id as usize).copied().ok_or(ProcessError::CellId {
                        pixel,
                        cell_id: id,
                        cells: self.labels.len(),
                    })
                }
            })
            .collect()
    }
}

/// Labels every cell of `state` for `step`, drawing the annotation noise seed from `rng`.
pub fn judge(state: &MaterialState, step: Step, config: &JudgementConfig, rng: &mut ChaCha8Rng) -> Result<LabelGrid, ProcessError> {
    config.validate()?;
    let grid = *state.grid();
    let t = state.truth();
    let n = grid.len();
    let r = (config.radius_m / grid.cell_m).round() as usize;
    let window = Window::new(&grid, r);
    let present: Vec<bool> = (0..n).map(|i| state.top_layer(i).is_some()).collect();
    let mut bad = vec![0.0f32; n];
    let mut worse = |values: Vec<f32>| {
        for (b, v) in bad.iter_mut().zip(values) {
            *b = b.max(v);
        }
    };
    let above = |field: &[f32], limit: f64| -> Vec<f32> { window.mean(field).into_iter().map(|m| (m / limit) as f32).collect() };
    let below = |field: &[f32], limit: f64| -> Vec<f32> { window.mean(field).into_iter().map(|m| (limit / m.max(1e-12)) as f32).collect() };
    let rq = |limit: f64| -> Vec<f32> { window.std(&t.texture_m).into_iter().map(|s| (s / limit) as f32).collect() };
    match step {
        Step::I => {
            let c = &config.step_i;
            worse(below(&t.gfrc_m, c.min_cover_m));
            worse(above(&t.clump_m, c.max_clump_m));
            worse(above(&t.voids, c.max_voids));
            worse(rq(c.max_rq_m));
        }
        Step::II => {
            let c = &config.step_ii;
            let loose: Vec<f32> = t.compaction.iter().map(|c| 1.0 - c).collect();
            worse(above(&loose, 1.0 - c.min_compaction));
            worse(above(&t.fibre_exposure, c.max_fibre_exposure));
            worse(above(&t.mark_m, c.max_mark_m));
            worse(rq(c.max_rq_m));
        }
        Step::IV => {
            let c = &config.step_iv;
            worse(below(&t.concrete_m, c.min_cover_m));
            worse(rq(c.max_rq_m));
            worse(above(&t.mark_m, c.max_mark_m));
            worse(above(&t.voids, c.max_voids));
            worse(above(&t.torn, c.max_torn));
        }
    }
    let noise = Fbm::new(rng.random(), config.noise_scale_m, 2);
    let mut labels = vec![IGNORE; n];
    for i in 0..n {
        if !present[i] {
            if step == Step::I {
                bad[i] = f32::INFINITY;
                labels[i] = UNDESIRED;
            } else {
                bad[i] = 0.0;
            }
            continue;
        }
        let (x, y) = (grid.x_m(i % grid.nx), grid.y_m(i / grid.nx));
        let log_bad = f64::from(bad[i]).max(1e-9).ln() + config.noise_amplitude * f64::from(noise.at(x, y));
        labels[i] = if log_bad.abs() < config.ignore_band {
            IGNORE
        } else if log_bad >= 0.0 {
            UNDESIRED
        } else {
            DESIRED
        };
    }
    Ok(LabelGrid {
        grid,
        step,
        labels,
        badness: bad,
    })
}

/// Window means over squares of half-size `r` cells, clamped at the grid edge, by summed-area
/// tables.
struct Window {
    nx: usize,
    ny: usize,
    r: usize,
}

impl Window {
    fn new(grid: &GridSpec, r: usize) -> Self {
        Self { nx: grid.nx, ny: grid.ny, r }
    }

    fn table(&self, f: impl Fn(usize) -> f64) -> Vec<f64> {
        let w = self.nx + 1;
        let mut s = vec![0.0f64; w * (self.ny + 1)];
        for iy in 0..self.ny {
            let mut row = 0.0;
            for ix in 0..self.nx {
                row += f(iy * self.nx + ix);
                s[(iy + 1) * w + ix + 1] = s[iy * w + ix + 1] + row;
            }
        }
        s
    }

    fn apply(&self, s: &[f64]) -> Vec<f64> {
        let w = self.nx + 1;
        let mut out = vec![0.0; self.nx * self.ny];
        for iy in 0..self.ny {
            let (y0, y1) = (iy.saturating_sub(self.r), (iy + self.r + 1).min(self.ny));
            for ix in 0..self.nx {
                let (x0, x1) = (ix.saturating_sub(self.r), (ix + self.r + 1).min(self.nx));
                let sum = s[y1 * w + x1] - s[y0 * w + x1] - s[y1 * w + x0] + s[y0 * w + x0];
                out[iy * self.nx + ix] = sum / ((y1 - y0) * (x1 - x0)) as f64;
            }
        }
        out
    }

    fn mean(&self, field: &[f32]) -> Vec<f64> {
        self.apply(&self.table(|i| f64::from(field[i])))
    }

    fn std(&self, field: &[f32]) -> Vec<f64> {
        let m = self.mean(field);
        let m2 = self.apply(&self.table(|i| f64::from(field[i]).powi(2)));
        m.iter().zip(m2).map(|(a, b)| (b - a * a).max(0.0).sqrt()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_mean_and_std_are_exact_on_a_ramp() {
        let g = GridSpec::new(nalgebra::Vector3::zeros(), 0.001, 20, 10).expect("grid");
        let w = Window::new(&g, 2);
        let f: Vec<f32> = (0..g.len()).map(|i| (i % g.nx) as f32).collect();
        let m = w.mean(&f);
        assert!((m[5 * 20 + 10] - 10.0).abs() < 1e-9);
        assert!((m[5 * 20] - 1.0).abs() < 1e-9, "clamped window at the edge: mean of 0, 1, 2");
        let s = w.std(&f);
        assert!((s[5 * 20 + 10] - 2.0f64.sqrt()).abs() < 1e-9);
    }
}
