//! Trowelling (step IV).
//!
//! A trowel blade of width `width_m` (along TCP x) travels along TCP y, pitched so that it
//! bears on a strip of `contact_length_m` at its trailing edge (how a finisher holds a
//! trowel), pressed along TCP z on a compliant mount (see the `sweep` module). The blade rides at
//! the `level_quantile` of the bearing surface under it (assumption: a flexible steel blade on
//! plastic material settles on the bulk of the surface, not on its highest point) and flexes to
//! touch everything down to `blade_flex_m` below that level. Per pass a contact cell receives
//! the dose `w = p / p_ref`:
//! - *levelling*: material standing above the blade level is cut by the fraction
//!   `1 - exp(-k_l w)` and carried along with the blade; cells below the blade level (within
//!   `fill_depth_m`) are filled from the carried material; part of the carried material leaks
//!   past the blade ends per metre of travel (`side_leak_per_m`) and forms ridges beside the
//!   pass; what is left at the end of the path stays as a heap along the last line (a stop
//!   mark), slumped to the yield-stress profile of the paste, unless the finisher wipes it
//!   off (`wipe_at_end`, a hand finisher's habit). Mass is conserved (thickness, carried,
//!   ridge and carried-off volumes);
//! - micro-texture decays as `exp(-k_s w)`, open pores are filled with paste as
//!   `exp(-k_p w)`, the finish grade rises as `1 - (1 - f) exp(-k_f w)`, and the surface is
//!   wetted again (paste brought up).
//!
//! Failure modes: *trowel marks and ridges* (side ridges, stop marks, and chatter ripples of
//! wavelength `chatter_wavelength_m` when the trowel moves faster than `chatter_speed_m_per_s`);
//! *torn surface* when trowelling late in the open time (the stiffening paste tears: rough
//! texture, opened pores, the `torn` record); *unfilled pores* where the blade bridges valleys
//! or the pressure is too low. Material past its open time does not respond. All rates and
//! amplitudes are assumptions to be calibrated (see the README).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::error::{ProcessError, check_open_low, check_range};
use crate::material::{Layer, MaterialState};
use crate::noise::Fbm;
use crate::sweep::{LineTool, ToolReport, sweep};
use crate::tool_path::{TimedPose, validate_path};

/// The trowel.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrowelConfig {
    /// Blade width across the travel direction, metres.
    pub width_m: f64,
    /// Length of the bearing strip at the trailing edge, metres.
    pub contact_length_m: f64,
    /// Nominal pressing force, newtons.
    pub force_n: f64,
    /// Compliance stroke of the mount, metres.
    pub compliance_stroke_m: f64,
    /// Quantile of the bearing surface under the blade at which the blade rides, `[0, 1]`.
    pub level_quantile: f64,
    /// How far below its level the flexible blade still touches the surface, metres.
    pub blade_flex_m: f64,
    /// Pressure at which one pass gives the nominal dose `w = 1`, Pa.
    pub reference_pressure_pa: f64,
    /// Levelling rate `k_l` per unit dose.
    pub level_rate: f64,
    /// Micro-texture smoothing rate per unit dose.
    pub smoothing_rate: f64,
    /// Pore filling rate per unit dose.
    pub pore_fill_rate: f64,
    /// Finish rate per unit dose.
    pub finish_rate: f64,
    /// Deepest gap below the blade that carried material fills, metres.
    pub fill_depth_m: f64,
    /// Fraction of the carried material leaking past the blade ends per metre of travel.
    pub side_leak_per_m: f64,
    /// Width (Gaussian) of the side ridges, metres.
    pub ridge_width_m: f64,
    /// Speed above which the blade chatters, m/s.
    pub chatter_speed_m_per_s: f64,
    /// Chatter amplitude per unit of relative overspeed, metres.
    pub chatter_amplitude_m: f64,
    /// Chatter wavelength along the travel, metres.
    pub chatter_wavelength_m: f64,
    /// Tear severity added per pass at the very end of the open time.
    pub tear_rate: f64,
    /// RMS texture of a fully torn surface, metres.
    pub tear_rq_m: f64,
    /// Size (noise lattice) of the tear texture, metres.
    pub tear_scale_m: f64,
    /// Largest valid speed, m/s.
    pub max_speed_m_per_s: f64,
    /// Largest angle of the pressing axis from straight down, degrees.
    pub max_axis_tilt_deg: f64,
    /// Whether what the blade still carries at the end of a path leaves the part with it
    /// (a hand finisher wipes the blade on the hawk after each stroke) instead of staying as
    /// a stop heap (a robot-held trowel, which has no hawk). The wiped volume is reported
    /// (`ToolReport::carried_off_m3`).
    pub wipe_at_end: bool,
}

impl Default for TrowelConfig {
    /// Assumptions for a robot-held finishing trowel: 250 mm blade bearing on 40 mm, 50 N
    /// (about 5 kPa on the strip: dose 1 per pass).
    fn default() -> Self {
        Self {
            width_m: 0.25,
            contact_length_m: 0.04,
            force_n: 50.0,
            compliance_stroke_m: 0.01,
            level_quantile: 0.5,
            blade_flex_m: 1e-3,
            reference_pressure_pa: 5e3,
            level_rate: 1.0,
            smoothing_rate: 1.5,
            pore_fill_rate: 1.5,
            finish_rate: 1.2,
            fill_depth_m: 2e-3,
            side_leak_per_m: 0.3,
            ridge_width_m: 3e-3,
            chatter_speed_m_per_s: 0.25,
            chatter_amplitude_m: 0.1e-3,
            chatter_wavelength_m: 0.015,
            tear_rate: 1.0,
            tear_rq_m: 0.4e-3,
            tear_scale_m: 3e-3,
            max_speed_m_per_s: 1.0,
            max_axis_tilt_deg: 30.0,
            wipe_at_end: false,
        }
    }
}

impl TrowelConfig {
    /// Checks every parameter against its valid range.
    pub fn validate(&self) -> Result<(), ProcessError> {
        check_range("trowel.width_m", self.width_m, 0.01, 1.5, "[0.01, 1.5] m")?;
        check_range("trowel.contact_length_m", self.contact_length_m, 1e-3, 0.5, "[0.001, 0.5] m")?;
        check_open_low("trowel.force_n", self.force_n, 0.0, 2000.0, "(0, 2000] N")?;
        check_open_low("trowel.compliance_stroke_m", self.compliance_stroke_m, 0.0, 0.1, "(0, 0.1] m")?;
        check_range("trowel.level_quantile", self.level_quantile, 0.0, 1.0, "[0, 1]")?;
        check_range("trowel.blade_flex_m", self.blade_flex_m, 0.0, 0.01, "[0, 0.01] m")?;
        check_open_low("trowel.reference_pressure_pa", self.reference_pressure_pa, 0.0, 1e7, "(0, 1e7] Pa")?;
        for (name, v) in [
            ("trowel.level_rate", self.level_rate),
            ("trowel.smoothing_rate", self.smoothing_rate),
            ("trowel.pore_fill_rate", self.pore_fill_rate),
            ("trowel.finish_rate", self.finish_rate),
            ("trowel.tear_rate", self.tear_rate),
        ] {
            check_range(name, v, 0.0, 20.0, "[0, 20]")?;
        }
        check_range("trowel.fill_depth_m", self.fill_depth_m, 0.0, 0.02, "[0, 0.02] m")?;
        check_range("trowel.side_leak_per_m", self.side_leak_per_m, 0.0, 10.0, "[0, 10] per m")?;
        check_range("trowel.ridge_width_m", self.ridge_width_m, 2e-4, 0.02, "[0.0002, 0.02] m")?;
        check_open_low("trowel.chatter_speed_m_per_s", self.chatter_speed_m_per_s, 0.0, 5.0, "(0, 5] m/s")?;
        check_range("trowel.chatter_amplitude_m", self.chatter_amplitude_m, 0.0, 3e-3, "[0, 0.003] m")?;
        check_range("trowel.chatter_wavelength_m", self.chatter_wavelength_m, 1e-3, 0.2, "[0.001, 0.2] m")?;
        check_range("trowel.tear_rq_m", self.tear_rq_m, 0.0, 5e-3, "[0, 0.005] m")?;
        check_range("trowel.tear_scale_m", self.tear_scale_m, 2e-4, 0.05, "[0.0002, 0.05] m")?;
        check_open_low("trowel.max_speed_m_per_s", self.max_speed_m_per_s, 0.0, 5.0, "(0, 5] m/s")?;
        check_range("trowel.max_axis_tilt_deg", self.max_axis_tilt_deg, 0.0, 60.0, "[0, 60] deg")?;
        Ok(())
    }
}

impl MaterialState {
    /// Trowels along `poses` (true TCP poses: centre of the bearing edge, pressing along TCP z,
    /// blade edge along TCP x). Draws the tear texture seed from `rng`. Moves the clock to the
    /// last pose.
    pub fn trowel(&mut self, trowel: &TrowelConfig, poses: &[TimedPose], rng: &mut ChaCha8Rng) -> Result<ToolReport, ProcessError> {
        trowel.validate()?;
        validate_path(poses, trowel.max_axis_tilt_deg, trowel.max_speed_m_per_s)?;
        self.check_path_start(poses)?;
        let tool = LineTool {
            half_width_m: 0.5 * trowel.width_m,
            edge_zone_m: 3.0 * trowel.ridge_width_m,
            sink_depth_m: 0.0,
            level_quantile: Some(trowel.level_quantile),
            flex_m: trowel.blade_flex_m,
            stroke_m: trowel.compliance_stroke_m,
            force_n: trowel.force_n,
            contact_length_m: trowel.contact_length_m,
            min_quad_m: 0.25 * trowel.contact_length_m,
        };
        let tear = Fbm::new(rng.random(), trowel.tear_scale_m, 2);
        let hw = tool.half_width_m;
        let rw = trowel.ridge_width_m;
        let grid = *self.grid();
        let area = grid.cell_area_m2();
        let late_from = self.config().late_work_fraction;
        let min_layer = self.config().min_layer_m as f32;
        let mut carried_m3 = 0.0f64;
        // A cell of the part under the blade line of the latest quad (none once the blade has
        // run off the part): where a stop heap would land.
        let mut last_cell: Option<usize> = None;
        let mut last_time = 0.0;
        let mut report = sweep(self, &tool, poses, |state, quad, visits, report| {
            last_cell = visits.iter().find(|v| v.s_m.abs() <= hw && v.tau > 0.5).map(|v| v.i);
            last_time = quad.time_s;
            if quad.lifted {
                return;
            }
            let w = quad.pressure_pa / trowel.reference_pressure_pa;
            let chatter = trowel.chatter_amplitude_m * (quad.speed_m_per_s / trowel.chatter_speed_m_per_s - 1.0).max(0.0);
            let mut ridge_weights = 0.0f64;
            // The per-pass factors depend on the quad's dose only.
            let f = |rate: f64| (-rate * w).exp() as f32;
            let (keep, smooth, keep_pores, keep_rough) = (
                f(trowel.level_rate),
                f(trowel.smoothing_rate),
                f(trowel.pore_fill_rate),
                f(trowel.finish_rate),
            );
            for v in visits {
                if v.s_m.abs() > hw {
                    ridge_weights += ridge_profile(v.s_m.abs() - hw - rw, rw);
                    continue;
                }
                let Some(layer) = state.top_layer(v.i) else {
                    continue;
                };
                let phi = state.age_fraction(v.i, quad.time_s);
                if !v.in_contact {
                    // A gap under the blade: fill it from the carried material if it is shallow.
                    report.count(v, hw, phi, late_from);
                    let gap = -v.above_level_m - trowel.blade_flex_m;
                    if phi <= 1.0 && gap > 0.0 && gap <= trowel.fill_depth_m && carried_m3 > 0.0 {
                        let fill = gap * f64::from(1.0 - keep);
                        let add = fill.min(carried_m3 / area);
                        *state.truth.thickness_mut(layer, v.i) += add as f32;
                        carried_m3 -= add * area;
                    }
                    continue;
                }
                if !report.count(v, hw, phi, late_from) {
                    continue;
                }
                let i = v.i;
                let t = &mut state.truth;
                // Cut the bearing surface above the level and the lumps standing on it.
                let lump = t.clump_m[i] * (1.0 - keep);
                t.clump_m[i] -= lump;
                let cut_m = v.above_level_m.max(0.0) as f32 * (1.0 - keep) + lump;
                let th = t.thickness_mut(layer, i);
                let cut = cut_m.min((*th - min_layer).max(0.0));
                *th -= cut;
                carried_m3 += f64::from(cut) * area;
                t.mark_m[i] = (t.mark_m[i] - cut).max(0.0);
                t.texture_m[i] *= smooth;
                t.mark_m[i] *= smooth;
                t.voids[i] *= keep_pores;
                t.finish[i] = 1.0 - (1.0 - t.finish[i]) * keep_rough;
                if phi > late_from {
                    let inc = ((trowel.tear_rate * (phi - late_from) / (1.0 - late_from).max(1e-9)) * w.min(1.0)) as f32;
                    t.torn[i] = (t.torn[i] + inc).min(1.0);
                    let (x, y) = (grid.x_m(v.ix), grid.y_m(v.iy));
                    t.texture_m[i] += trowel.tear_rq_m as f32 * inc * tear.at(x, y);
                    t.voids[i] = (t.voids[i] + 0.5 * inc).min(1.0);
                    t.finish[i] *= 1.0 - inc.min(1.0);
                } else {
                    t.wet_time_s[i] = t.wet_time_s[i].max(quad.time_s as f32);
                }
                if chatter > 0.0 {
                    let ripple = (chatter * (std::f64::consts::TAU * v.travel_m / trowel.chatter_wavelength_m).sin()) as f32;
                    t.texture_m[i] += ripple;
                    t.mark_m[i] = t.mark_m[i].max(chatter as f32);
                }
            }
            // Side leak: ridges beside the blade ends.
            let leak = carried_m3 * (trowel.side_leak_per_m * quad.length_m).min(1.0);
            if leak > 0.0 && ridge_weights > 0.0 {
                for v in visits.iter().filter(|v| v.s_m.abs() > hw) {
                    let add = (leak * ridge_profile(v.s_m.abs() - hw - rw, rw) / ridge_weights / area) as f32;
                    deposit_ridge(state, v.i, add, quad.time_s);
                }
                carried_m3 -= leak;
            }
        });
        // What is still on the blade is wiped off, or stays where it lifts off the part (a
        // stop mark); what does not land on the part leaves with the blade.
        let landed_m3 = match (poses.last(), last_cell) {
            (Some(end), Some(cell)) if !trowel.wipe_at_end && carried_m3 > 0.0 => {
                let layer = self.top_layer(cell).unwrap_or(Layer::Concrete);
                let yield_depth_m = self.config().layer(layer).yield_depth_m();
                drop_stop_heap(self, end, hw, carried_m3, yield_depth_m, last_time)
            }
            _ => 0.0,
        };
        report.carried_off_m3 = carried_m3 - landed_m3;
        self.finish_path(poses);
        Ok(report)
    }
}

/// Leaves `volume_m3` of paste as a heap along the blade line of the `end` pose (half-width
/// `half_width_m` along the blade); returns the volume that lands on the grid.
///
/// Fresh paste is a yield-stress (Bingham) material: a heap slumps until the shear stress at
/// its base nowhere exceeds the yield stress. In the long-wave limit that gives the plastic
/// heap profile `h(x) = sqrt(2 d_c x)` at distance `x` from its edge, `d_c` the yield depth
/// (Nye's profile of a perfectly plastic heap; Roussel & Coussot, "Fifty-cent rheometer for
/// yield stress measurements: from slump to spreading flow", J. Rheol. 49, 2005). A heap of
/// cross-section `A` per metre of blade then has the half-width
/// `L = (3 A / (4 sqrt(2 d_c)))^(2/3)` across the line. That the paste is as stiff as the
/// sprayed mix and that it is left centred on the line are assumptions. Cells off the grid
/// take their share with them (the part's edge), as a pass run off the part does.
fn drop_stop_heap(state: &mut MaterialState, end: &TimedPose, half_width_m: f64, volume_m3: f64, yield_depth_m: f64, time_s: f64) -> f64 {
    let grid = *state.grid();
    let blade = end.world_from_tcp * nalgebra::Vector3::x();
    let along = nalgebra::Vector2::new(blade.x, blade.y).normalize();
    let across = nalgebra::Vector2::new(-along.y, along.x);
    let section_m2 = volume_m3 / (2.0 * half_width_m);
    let half_heap_m = (0.75 * section_m2 / (2.0 * yield_depth_m).sqrt()).powf(2.0 / 3.0).max(grid.cell_m);
    let centre = end.world_from_tcp.translation.vector.xy();
    // The cells of the heap's footprint (some may be off the grid) and their profile heights.
    let reach = half_width_m + half_heap_m;
    let (fx0, fy0) = grid.cell_coords(centre.x - reach, centre.y - reach);
    let (fx1, fy1) = grid.cell_coords(centre.x + reach, centre.y + reach);
    let mut cells = Vec::new();
    for iy in fy0.ceil() as i64..=fy1.floor() as i64 {
        for ix in fx0.ceil() as i64..=fx1.floor() as i64 {
            let x = grid.origin_m.x + ix as f64 * grid.cell_m - centre.x;
            let y = grid.origin_m.y + iy as f64 * grid.cell_m - centre.y;
            let (s, d) = (along.x * x + along.y * y, (across.x * x + across.y * y).abs());
            if s.abs() <= half_width_m && d < half_heap_m {
                cells.push((ix, iy, (half_heap_m - d).sqrt()));
            }
        }
    }
    let total: f64 = cells.iter().map(|c| c.2).sum();
    let per_weight_m = volume_m3 / (total * grid.cell_area_m2());
    let mut landed_m = 0.0;
    for (ix, iy, w) in cells {
        if (0..grid.nx as i64).contains(&ix) && (0..grid.ny as i64).contains(&iy) {
            let add = (w * per_weight_m) as f32;
            deposit_ridge(state, iy as usize * grid.nx + ix as usize, add, time_s);
            landed_m += f64::from(add);
        }
    }
    landed_m * grid.cell_area_m2()
}

fn ridge_profile(d: f64, width: f64) -> f64 {
    (-(d / width).powi(2)).exp()
}

/// Adds ridge material to the top layer (concrete where there is none yet).
fn deposit_ridge(state: &mut MaterialState, i: usize, add: f32, time_s: f64) {
    let layer = state.top_layer(i).unwrap_or(Layer::Concrete);
    let fresh = state.top_layer(i).is_none();
    let t = &mut state.truth;
    *t.thickness_mut(layer, i) += add;
    t.mark_m[i] += add;
    if fresh {
        match layer {
            Layer::Gfrc => t.gfrc_time_s[i] = time_s as f32,
            Layer::Concrete => t.concrete_time_s[i] = time_s as f32,
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Vector3};

    use super::*;
    use crate::grid::GridSpec;
    use crate::material::MaterialConfig;
    use crate::mould::Mould;

    /// Leaves 10 ml along a 0.1 m blade (100 mm² a metre) lying along x at `y_m` on a bare
    /// 0.2 x 0.1 m grid; returns the volume on the grid, the heap's peak and its width across
    /// the blade at the blade's centre, metres.
    fn heap(y_m: f64, yield_depth_m: f64) -> (f64, f64, f64) {
        let g = GridSpec::centred(Vector3::zeros(), [0.2, 0.1], 0.001).expect("grid");
        let mut s = MaterialState::new(Mould::flat(g), MaterialConfig::default(), 0.0, 1).expect("state");
        let end = TimedPose { time_s: 1.0, world_from_tcp: Isometry3::translation(0.0, y_m, 0.0) };
        let landed = drop_stop_heap(&mut s, &end, 0.05, 1e-5, yield_depth_m, 1.0);
        let h = &s.truth().concrete_m;
        let volume = h.iter().map(|v| f64::from(*v)).sum::<f64>() * g.cell_area_m2();
        assert!((landed - volume).abs() < 1e-6 * volume, "landed {landed} m³, on the grid {volume} m³");
        let column: Vec<f32> = (0..g.ny).map(|iy| h[iy * g.nx + g.nx / 2]).collect();
        let peak = f64::from(column.iter().copied().fold(0.0, f32::max));
        let width = column.iter().filter(|v| **v > 0.0).count() as f64 * g.cell_m;
        (volume, peak, width)
    }

    #[test]
    fn the_stop_heap_slumps_to_the_plastic_profile() {
        // Concrete's default yield depth, 600 Pa / (2300 kg/m³ g) = 26.6 mm: L = 4.74 mm,
        // peak sqrt(2 d_c L) = 15.9 mm.
        let d_c = MaterialConfig::default().concrete.yield_depth_m();
        let half = (0.75 * 1e-4 / (2.0 * d_c).sqrt()).powf(2.0 / 3.0);
        let (volume, peak, width) = heap(0.0, d_c);
        assert!((volume - 1e-5).abs() < 1e-9, "volume {volume}");
        // The highest cell centre lies within half a cell of the line.
        let profile = |d: f64| (2.0 * d_c * (half - d)).sqrt();
        assert!(peak > 0.98 * profile(0.5e-3) && peak < 1.02 * profile(0.0), "peak {peak} m, half-width {half} m");
        assert!((width - 2.0 * half).abs() <= 2e-3, "width {width} m, expected {}", 2.0 * half);
        // A paste four times as stiff stands 4^(1/3) times as tall on a narrower base.
        let (_, stiff_peak, stiff_width) = heap(0.0, 4.0 * d_c);
        assert!((stiff_peak / peak / 4f64.powf(1.0 / 3.0) - 1.0).abs() < 0.05, "{peak} -> {stiff_peak}");
        assert!(stiff_width < width);
        // On the grid's edge, the half beyond it goes with the blade.
        let (edge_volume, _, _) = heap(0.05, d_c);
        assert!((0.4e-5..0.6e-5).contains(&edge_volume), "{edge_volume}");
    }
}
