//! The sweep of a line-contact tool (roller, trowel) over the heightfield.
//!
//! Shared by [`crate::compaction`] and [`crate::trowel`]. The tool is a straight contact line
//! along TCP x through the TCP origin, pressed along TCP z, travelling along TCP y. Between two
//! consecutive (sub-sampled) poses the line sweeps a parallelogram (*quad*); every cell in it
//! is visited once per pass, so the effect of a pass does not depend on the pose sampling.
//!
//! Contact follows a compliant mount (assumption: spring or pneumatic compliance, as hand and
//! robot finishing tools have): the line rests on the highest point of the bearing surface
//! under it (the smooth layer surface; micro-texture and lumps are soft and squashed) and sinks
//! `sink_depth_m` into the fresh material; cells whose bearing surface reaches that level are
//! in contact, so a rigid straight tool bridges valleys (uncompacted, unfilled areas). A blade
//! (the trowel) instead rides at a quantile of the bearing surface under it (the median by
//! default) and, being flexible, touches everything down to `flex_m` below that level: it cuts
//! what stands above the level and fills what lies below its reach. The force is
//! nominal when the surface is at the TCP line and changes linearly with the spring
//! deflection: zero (lifted) `compliance_stroke_m` below, twice nominal (bottomed out) as far
//! above. The pressure is the force over the contact cells times the contact length.

use nalgebra::{Matrix2, Vector2};

use crate::material::MaterialState;
use crate::tool_path::TimedPose;

/// Geometry and mount of a line-contact tool, SI units.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LineTool {
    pub(crate) half_width_m: f64,
    /// Extra band beyond each end of the line that a pass visits (for edge ridges).
    pub(crate) edge_zone_m: f64,
    pub(crate) sink_depth_m: f64,
    /// `None`: a rigid tool resting on the highest point (contact level `max - sink`);
    /// `Some(q)`: a blade riding at the `q` quantile of the bearing surface under it (it cuts
    /// what stands above and fills what lies below).
    pub(crate) level_quantile: Option<f64>,
    /// How far below the contact level a flexible blade still touches, metres.
    pub(crate) flex_m: f64,
    pub(crate) stroke_m: f64,
    pub(crate) force_n: f64,
    pub(crate) contact_length_m: f64,
    /// Poses are sub-sampled so that quads are at least this long.
    pub(crate) min_quad_m: f64,
}

/// One cell visited by a quad.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Visit {
    pub(crate) i: usize,
    pub(crate) ix: usize,
    pub(crate) iy: usize,
    /// Coordinate along the tool line from its centre, metres.
    pub(crate) s_m: f64,
    /// Fraction of the quad's travel at the cell, `[0, 1)`.
    pub(crate) tau: f64,
    /// Path length travelled when the line passes the cell, metres.
    pub(crate) travel_m: f64,
    /// Whether the cell is under the line (not in the edge zone) and touched by it.
    pub(crate) in_contact: bool,
    /// Height of the cell's bearing surface above the contact level (negative: below it),
    /// metres.
    pub(crate) above_level_m: f64,
}

/// One quad of the sweep.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Quad {
    pub(crate) time_s: f64,
    pub(crate) speed_m_per_s: f64,
    pub(crate) length_m: f64,
    pub(crate) pressure_pa: f64,
    pub(crate) lifted: bool,
}

/// What the tool met, counted over cell visits (a cell passed twice counts twice).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ToolReport {
    /// Cell visits under the tool line where there was material.
    pub swept_cells: usize,
    /// Of those, visits in contact with the tool.
    pub contact_cells: usize,
    /// Of the contact visits, those where the material had passed its open time (no effect).
    pub set_cells: usize,
    /// Of the contact visits, those in the late part of the open time (harmful working).
    pub late_cells: usize,
    /// `set_cells / contact_cells` (0 without contact): the share of the worked footprint that
    /// had set. A scenario that runs past the open time reports this.
    pub set_fraction: f64,
    /// `1 - contact_cells / swept_cells`: the share bridged by the tool (valleys, gaps).
    pub uncontacted_fraction: f64,
    /// Quads where the tool did not touch (surface beyond the compliance stroke below).
    pub lifted_quads: usize,
    /// Quads where the compliance was exhausted (surface beyond the stroke above).
    pub bottomed_quads: usize,
    /// Quads skipped because the tool moved along its own line (skidding).
    pub skidded_quads: usize,
    /// Mean contact pressure over the quads in contact, Pa.
    pub mean_pressure_pa: f64,
    /// Material the tool took off the part with it at the end of the path, m³: a trowel's
    /// load that was wiped off or that went over the part's edge (0 for the other tools).
    pub carried_off_m3: f64,
}

impl ToolReport {
    /// Adds the cell counts of one visit and returns whether the tool acts on the cell:
    /// material in contact that has not set. `age_fraction` is the top layer's age over the
    /// open time, `late_from` the late-work fraction.
    pub(crate) fn count(&mut self, v: &Visit, half_width_m: f64, age_fraction: f64, late_from: f64) -> bool {
        if v.s_m.abs() <= half_width_m {
            self.swept_cells += 1;
        }
        if !v.in_contact {
            return false;
        }
        self.contact_cells += 1;
        if age_fraction > 1.0 {
            self.set_cells += 1;
            return false;
        }
        if age_fraction > late_from {
            self.late_cells += 1;
        }
        true
    }

    fn finish(&mut self) {
        self.set_fraction = if self.contact_cells == 0 { 0.0 } else { self.set_cells as f64 / self.contact_cells as f64 };
        self.uncontacted_fraction = if self.swept_cells == 0 { 0.0 } else { 1.0 - self.contact_cells as f64 / self.swept_cells as f64 };
    }
}

/// Sweeps `tool` along `poses`, calling `per_quad` with each quad, its visits in order and the
/// report (for [`ToolReport::count`]); returns the completed report.
pub(crate) fn sweep(
    state: &mut MaterialState,
    tool: &LineTool,
    poses: &[TimedPose],
    mut per_quad: impl FnMut(&mut MaterialState, &Quad, &[Visit], &mut ToolReport),
) -> ToolReport {
    let grid = *state.grid();
    let datum = grid.origin_m.z;
    let mut report = ToolReport::default();
    let (mut pressure_sum, mut pressure_quads) = (0.0, 0usize);
    let kept = subsample(poses, tool.min_quad_m);
    let mut visits = Vec::new();
    let mut travel = 0.0;
    for w in kept.windows(2) {
        let (pa, pb) = (&poses[w[0]], &poses[w[1]]);
        let (oa, ob) = (pa.position(), pb.position());
        let axle3 = pa.x_axis();
        let axle = Vector2::new(axle3.x, axle3.y);
        let u = Vector2::new(ob.x - oa.x, ob.y - oa.y);
        let len = u.norm();
        let seg3 = (ob - oa).norm();
        if len < 1e-9 || axle.norm() < 1e-6 {
            travel += seg3;
            continue;
        }
        let axle_unit = axle / axle.norm();
        // Height of the line per metre of s (TCP x may be tilted).
        let line_slope = axle3.z / axle.norm();
        if (axle_unit.perp(&u) / len).abs() < 0.1 {
            report.skidded_quads += 1;
            travel += seg3;
            continue;
        }
        // Contact level from the relief under the line at the first pose.
        let hw = tool.half_width_m;
        let steps = (2.0 * hw / grid.cell_m).ceil().max(1.0) as usize;
        let mut under = Vec::with_capacity(steps + 1);
        for k in 0..=steps {
            let s = -hw + 2.0 * hw * k as f64 / steps as f64;
            let p = Vector2::new(oa.x, oa.y) + axle_unit * s;
            if let Some((ix, iy)) = grid.nearest_cell(p.x, p.y) {
                let h = datum + f64::from(state.support_height(iy * grid.nx + ix));
                under.push(h - (oa.z + line_slope * s));
            }
        }
        let max_up = under.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lifted = under.is_empty() || max_up < -tool.stroke_m;
        if lifted {
            report.lifted_quads += 1;
        }
        if max_up > tool.stroke_m {
            report.bottomed_quads += 1;
        }
        let force = tool.force_n * (1.0 + max_up / tool.stroke_m).clamp(0.0, 2.0);
        let level = match tool.level_quantile {
            None => max_up - tool.sink_depth_m,
            Some(q) if !under.is_empty() => {
                let mut sorted = under.clone();
                sorted.sort_by(f64::total_cmp);
                sorted[((sorted.len() - 1) as f64 * q).round() as usize]
            }
            Some(_) => max_up,
        };
        let n_contact = under.iter().filter(|d| **d >= level - tool.flex_m).count().max(1);
        let pressure = force / (n_contact as f64 * grid.cell_m * tool.contact_length_m);
        if !lifted {
            pressure_sum += pressure;
            pressure_quads += 1;
        }
        // Cells of the parallelogram oa + s axle + tau u.
        let m = Matrix2::from_columns(&[axle_unit, u]);
        let Some(inv) = m.try_inverse() else {
            continue;
        };
        let reach = hw + tool.edge_zone_m;
        visits.clear();
        let corners = [
            Vector2::new(oa.x, oa.y) - axle_unit * reach,
            Vector2::new(oa.x, oa.y) + axle_unit * reach,
            Vector2::new(ob.x, ob.y) - axle_unit * reach,
            Vector2::new(ob.x, ob.y) + axle_unit * reach,
        ];
        let ylo = corners.iter().map(|c| c.y).fold(f64::INFINITY, f64::min);
        let yhi = corners.iter().map(|c| c.y).fold(f64::NEG_INFINITY, f64::max);
        let xlo = corners.iter().map(|c| c.x).fold(f64::INFINITY, f64::min);
        let xhi = corners.iter().map(|c| c.x).fold(f64::NEG_INFINITY, f64::max);
        let (fx0, fy0) = grid.cell_coords(xlo, ylo);
        let (fx1, fy1) = grid.cell_coords(xhi, yhi);
        let iy0 = fy0.ceil().max(0.0) as usize;
        let iy1 = fy1.floor().min((grid.ny - 1) as f64);
        let ix0 = fx0.ceil().max(0.0) as usize;
        let ix1 = fx1.floor().min((grid.nx - 1) as f64);
        // A quad wholly off the grid (below its first row or column) visits nothing, but it
        // is still a quad: the tool has left the material (a blade run off the edge carries
        // its load with it), so the callback sees it with no visits.
        let rows = if iy1 < 0.0 || ix1 < 0.0 { 0..0 } else { iy0..(iy1 as usize + 1) };
        for iy in rows {
            let dy = grid.y_m(iy) - oa.y;
            for ix in ix0..=(ix1 as usize) {
                let dx = grid.x_m(ix) - oa.x;
                let st = inv * Vector2::new(dx, dy);
                let (s, tau) = (st.x, st.y);
                if s.abs() > reach || !(0.0..1.0).contains(&tau) {
                    continue;
                }
                let i = iy * grid.nx + ix;
                let h = datum + f64::from(state.support_height(i));
                let above = h - (oa.z + line_slope * s) - level;
                visits.push(Visit {
                    i,
                    ix,
                    iy,
                    s_m: s,
                    tau,
                    travel_m: travel + tau * seg3,
                    in_contact: !lifted && s.abs() <= hw && above >= -tool.flex_m,
                    above_level_m: above,
                });
            }
        }
        let dt = pb.time_s - pa.time_s;
        let quad = Quad {
            time_s: pa.time_s + 0.5 * dt,
            speed_m_per_s: seg3 / dt,
            length_m: len,
            pressure_pa: if lifted { 0.0 } else { pressure },
            lifted,
        };
        per_quad(state, &quad, &visits, &mut report);
        travel += seg3;
    }
    report.mean_pressure_pa = if pressure_quads == 0 { 0.0 } else { pressure_sum / pressure_quads as f64 };
    report.finish();
    report
}

/// Indices of the poses kept so that consecutive kept poses are at least `min_m` apart (the
/// last pose is always kept).
fn subsample(poses: &[TimedPose], min_m: f64) -> Vec<usize> {
    let mut kept = vec![0];
    for (k, p) in poses.iter().enumerate().skip(1) {
        let last = &poses[kept[kept.len() - 1]];
        if (p.position() - last.position()).norm() >= min_m || k + 1 == poses.len() {
            kept.push(k);
        }
    }
    kept
}

