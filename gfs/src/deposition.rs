//! The deposition relation: which nozzle speed, stand-off and line spacing deposit a given
//! thickness.
//!
//! The source study determined nozzle speed and distance against deposited thickness
//! experimentally from test passes. This module fits the power law
//!
//! ```text
//! thickness_m = k / (speed_m_per_s^q * standoff_m^p) * (s_fit / s)
//! ```
//!
//! for a raster of lines `s` apart, by least squares on logarithms, from a table of test
//! rasters at line spacing `s_fit` ([`DepositionRelation::line_spacing_m`]).
//! The form follows from mass conservation: a nozzle delivering a volume flow `Q` (less
//! rebound `R`) moved at speed `v` leaves `Q (1 - R) / v` of material per metre of path, and
//! a raster of lines `s` apart spreads it over `s`: `h = Q (1 - R) / (v s)`, so `q = 1` and
//! the thickness is inversely proportional to the spacing, whatever the footprint (as long
//! as the footprints of neighbouring lines overlap, so that the layer is even). Rebound and
//! overspray past the measured area make it depend a little on the stand-off, hence `p`
//! is fitted; so is `q` when the table varies the speed.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of fitting or using a deposition relation.
#[derive(Debug, Error, PartialEq)]
pub enum DepositionError {
    /// A test pass has a value out of range.
    #[error("test pass {index}: {name} = {value} is invalid (expected a finite value > 0)")]
    BadPass {
        /// Row of the table.
        index: usize,
        /// Column name.
        name: &'static str,
        /// The value.
        value: f64,
    },
    /// Too few passes, or passes that do not vary what must be fitted.
    #[error("deposition fit needs at least {needed} test passes that vary the stand-off (got {got})")]
    TooFewPasses {
        /// Passes needed.
        needed: usize,
        /// Passes given.
        got: usize,
    },
    /// Nozzle limits are inconsistent.
    #[error("nozzle limits invalid: {reason}")]
    BadLimits {
        /// What is wrong.
        reason: String,
    },
    /// A relation (read from a file) has a value out of range.
    #[error("deposition relation: {name} = {value} is invalid ({expected})")]
    BadRelation {
        /// Field name.
        name: &'static str,
        /// The value.
        value: f64,
        /// The valid range.
        expected: &'static str,
    },
}

/// One test pass: a raster at constant speed, stand-off and line spacing, and the mean
/// thickness it left inside the raster (measured, e.g. by a scan before and after).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestPass {
    /// Nozzle traverse speed, m/s.
    pub speed_m_per_s: f64,
    /// Nozzle stand-off from the surface, m.
    pub standoff_m: f64,
    /// Distance between the raster's lines, m.
    pub line_spacing_m: f64,
    /// Mean deposited thickness inside the raster, m.
    pub thickness_m: f64,
}

/// The fitted relation `thickness = k / (speed^q * standoff^p) * (line_spacing_m / spacing)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepositionRelation {
    /// Coefficient `k` (units m^(1+q+p) / s^q).
    pub k: f64,
    /// Speed exponent `q`.
    pub speed_exponent: f64,
    /// Stand-off exponent `p`.
    pub standoff_exponent: f64,
    /// Line spacing `k` refers to (that of the test rasters), m.
    pub line_spacing_m: f64,
    /// RMS of the log residuals of the fit (0 for the built-in default).
    pub rms_log_residual: f64,
    /// Number of test passes fitted (0 for the built-in default).
    pub passes: usize,
}

impl Default for DepositionRelation {
    /// An assumed GFRC spray-up nozzle, until a relation is fitted from test passes:
    /// volume flow 5e-5 m^3/s (6 kg/min at 2000 kg/m^3, a typical GFRC spray-up output),
    /// rebound 15 % (10-30 % is typical for sprayed concrete, DESIGN.md), rasters of lines
    /// 80 mm apart, so `k = Q (1 - R) / 0.08 m = 5.31e-4`, `q = 1`, `p = 0` (mass
    /// conservation alone): 2.7 mm per raster at 0.2 m/s. This is an assumption, not a
    /// measurement.
    fn default() -> Self {
        let flow_m3_per_s = 5.0e-5;
        let rebound = 0.15;
        let line_spacing_m = 0.08;
        DepositionRelation {
            k: flow_m3_per_s * (1.0 - rebound) / line_spacing_m,
            speed_exponent: 1.0,
            standoff_exponent: 0.0,
            line_spacing_m,
            rms_log_residual: 0.0,
            passes: 0,
        }
    }
}

/// The nozzle's valid operating range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NozzleLimits {
    /// Slowest traverse speed, m/s.
    pub speed_min_m_per_s: f64,
    /// Fastest traverse speed, m/s.
    pub speed_max_m_per_s: f64,
    /// Closest stand-off, m.
    pub standoff_min_m: f64,
    /// Farthest stand-off, m.
    pub standoff_max_m: f64,
    /// Preferred stand-off, m (used whenever the speed alone can do it).
    pub standoff_nominal_m: f64,
    /// Most passes over one region in one correction.
    pub max_passes: u32,
    /// Line spacing of the rasters the settings are for, m.
    pub line_spacing_m: f64,
}

impl Default for NozzleLimits {
    /// Assumed limits of a robot-held spray nozzle: 0.05-0.5 m/s (slower risks sagging,
    /// faster is beyond a smooth raster of the IRB4600 at the stand-off), stand-off
    /// 0.2-0.5 m with 0.3 m preferred, at most 3 passes, lines 80 mm apart. Assumptions, to
    /// be set per cell.
    fn default() -> Self {
        NozzleLimits {
            speed_min_m_per_s: 0.05,
            speed_max_m_per_s: 0.5,
            standoff_min_m: 0.2,
            standoff_max_m: 0.5,
            standoff_nominal_m: 0.3,
            max_passes: 3,
            line_spacing_m: 0.08,
        }
    }
}

impl NozzleLimits {
    /// Checks that all values are finite, positive and ordered.
    pub fn validate(&self) -> Result<(), DepositionError> {
        let values = [
            self.speed_min_m_per_s,
            self.speed_max_m_per_s,
            self.standoff_min_m,
            self.standoff_max_m,
            self.standoff_nominal_m,
            self.line_spacing_m,
        ];
        let bad = |reason: String| Err(DepositionError::BadLimits { reason });
        if values.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return bad(format!("all speeds, stand-offs and the line spacing must be finite and > 0, got {values:?}"));
        }
        if self.speed_min_m_per_s > self.speed_max_m_per_s {
            return bad(format!(
                "speed_min {} m/s > speed_max {} m/s",
                self.speed_min_m_per_s, self.speed_max_m_per_s
            ));
        }
        if !(self.standoff_min_m..=self.standoff_max_m).contains(&self.standoff_nominal_m) {
            return bad(format!(
                "nominal stand-off {} m outside [{}, {}] m",
                self.standoff_nominal_m, self.standoff_min_m, self.standoff_max_m
            ));
        }
        if self.max_passes == 0 {
            return bad("max_passes must be at least 1".into());
        }
        Ok(())
    }
}

/// A nozzle setting that deposits a requested thickness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NozzleSetting {
    /// Traverse speed, m/s.
    pub speed_m_per_s: f64,
    /// Stand-off, m.
    pub standoff_m: f64,
    /// Number of passes.
    pub passes: u32,
    /// Line spacing of the raster, m.
    pub line_spacing_m: f64,
    /// Thickness each pass deposits, m.
    pub thickness_per_pass_m: f64,
}

/// Why no setting within the limits deposits a thickness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Infeasible {
    /// Less than the thinnest single pass (fastest and farthest).
    TooThin {
        /// Thinnest deposit within the limits, m.
        min_thickness_m: f64,
    },
    /// More than `max_passes` of the thickest pass (slowest and closest).
    TooThick {
        /// Thickest deposit within the limits and passes, m.
        max_thickness_m: f64,
    },
}

impl DepositionRelation {
    /// Fits the relation to test passes.
    ///
    /// The stand-off exponent always needs at least two stand-offs. The speed exponent is
    /// fitted when the speeds vary by more than 1 %; otherwise it is held at 1 (the mass
    /// conservation value).
    pub fn fit(passes: &[TestPass]) -> Result<Self, DepositionError> {
        for (index, p) in passes.iter().enumerate() {
            for (name, value) in
                [("speed_m_per_s", p.speed_m_per_s), ("standoff_m", p.standoff_m), ("line_spacing_m", p.line_spacing_m), ("thickness_m", p.thickness_m)]
            {
                if !(value.is_finite() && value > 0.0) {
                    return Err(DepositionError::BadPass { index, name, value });
                }
            }
        }
        let spread = |f: fn(&TestPass) -> f64| {
            let (lo, hi) = passes.iter().map(f).fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
            hi / lo
        };
        let vary_speed = spread(|p| p.speed_m_per_s) > 1.01;
        let vary_standoff = spread(|p| p.standoff_m) > 1.01;
        let needed = if vary_speed { 3 } else { 2 };
        if passes.len() < needed || !vary_standoff {
            return Err(DepositionError::TooFewPasses { needed, got: passes.len() });
        }
        // ln h = ln k - q ln v - p ln s, each thickness brought to the first pass's line
        // spacing by mass conservation.
        let line_spacing_m = passes[0].line_spacing_m;
        let rows: Vec<(nalgebra::DVector<f64>, f64)> = passes
            .iter()
            .map(|p| {
                let h = p.thickness_m * p.line_spacing_m / line_spacing_m;
                let (lv, ls, lh) = (p.speed_m_per_s.ln(), p.standoff_m.ln(), h.ln());
                if vary_speed {
                    (nalgebra::DVector::from_vec(vec![1.0, -lv, -ls]), lh)
                } else {
                    (nalgebra::DVector::from_vec(vec![1.0, -ls]), lh + lv)
                }
            })
            .collect();
        let n = rows[0].0.len();
        let mut ata = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut atb = nalgebra::DVector::<f64>::zeros(n);
        for (a, b) in &rows {
            ata += a * a.transpose();
            atb += a * *b;
        }
        let x = ata
            .cholesky()
            .map(|c| c.solve(&atb))
            .ok_or(DepositionError::TooFewPasses { needed, got: passes.len() })?;
        let rms = (rows.iter().map(|(a, b)| (a.dot(&x) - b).powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
        let (k, q, p) = if vary_speed { (x[0].exp(), x[1], x[2]) } else { (x[0].exp(), 1.0, x[1]) };
        Ok(DepositionRelation { k, speed_exponent: q, standoff_exponent: p, line_spacing_m, rms_log_residual: rms, passes: passes.len() })
    }

    /// Checks that the relation gives finite positive thicknesses: `k` and the line spacing
    /// finite and > 0, the exponents finite.
    pub fn validate(&self) -> Result<(), DepositionError> {
        for (name, value) in [("k", self.k), ("line_spacing_m", self.line_spacing_m)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DepositionError::BadRelation { name, value, expected: "finite and > 0" });
            }
        }
        for (name, value) in [("speed_exponent", self.speed_exponent), ("standoff_exponent", self.standoff_exponent)] {
            if !value.is_finite() {
                return Err(DepositionError::BadRelation { name, value, expected: "finite" });
            }
        }
        Ok(())
    }

    /// Mean thickness one raster pass deposits at `speed_m_per_s`, `standoff_m` and lines
    /// `line_spacing_m` apart.
    pub fn thickness_m(&self, speed_m_per_s: f64, standoff_m: f64, line_spacing_m: f64) -> f64 {
        self.k * (self.line_spacing_m / line_spacing_m) / (speed_m_per_s.powf(self.speed_exponent) * standoff_m.powf(self.standoff_exponent))
    }

    /// The thinnest pass within `limits`: at the fastest speed and whichever end of the
    /// stand-off range deposits less (a raster's thickness barely depends on the stand-off,
    /// and a fit may give it a small negative exponent).
    pub fn thinnest_m(&self, limits: &NozzleLimits) -> f64 {
        let (v, s) = (limits.speed_max_m_per_s, limits.line_spacing_m);
        self.thickness_m(v, limits.standoff_min_m, s).min(self.thickness_m(v, limits.standoff_max_m, s))
    }

    /// The thickest pass within `limits`: at the slowest speed and whichever end of the
    /// stand-off range deposits more.
    pub fn thickest_m(&self, limits: &NozzleLimits) -> f64 {
        let (v, s) = (limits.speed_min_m_per_s, limits.line_spacing_m);
        self.thickness_m(v, limits.standoff_min_m, s).max(self.thickness_m(v, limits.standoff_max_m, s))
    }

    /// The setting that deposits `thickness_m` within `limits`, on rasters of the limits'
    /// line spacing: the nominal stand-off and the speed that gives the thickness if that
    /// speed is in range; otherwise the speed limit and the stand-off that gives it; with as
    /// few passes as possible.
    pub fn setting_for(&self, thickness_m: f64, limits: &NozzleLimits) -> Result<NozzleSetting, Infeasible> {
        let (thinnest, thickest) = (self.thinnest_m(limits), self.thickest_m(limits));
        if thickness_m < thinnest {
            return Err(Infeasible::TooThin { min_thickness_m: thinnest });
        }
        let passes = (thickness_m / thickest).ceil().max(1.0);
        if passes > f64::from(limits.max_passes) {
            return Err(Infeasible::TooThick { max_thickness_m: thickest * f64::from(limits.max_passes) });
        }
        let h = thickness_m / passes;
        let (q, p) = (self.speed_exponent, self.standoff_exponent);
        // `k` at the limits' line spacing.
        let k = self.k * (self.line_spacing_m / limits.line_spacing_m);
        let speed_at = |s: f64| (k / (h * s.powf(p))).powf(1.0 / q);
        // Without a stand-off exponent the speed alone sets the thickness, and `h` between
        // the thinnest and the thickest keeps it in range up to rounding.
        let standoff_at = |v: f64| if p == 0.0 { limits.standoff_nominal_m } else { (k / (h * v.powf(q))).powf(1.0 / p) };
        let nominal_speed = speed_at(limits.standoff_nominal_m);
        let (speed, standoff) = if nominal_speed > limits.speed_max_m_per_s {
            (limits.speed_max_m_per_s, standoff_at(limits.speed_max_m_per_s))
        } else if nominal_speed < limits.speed_min_m_per_s {
            (limits.speed_min_m_per_s, standoff_at(limits.speed_min_m_per_s))
        } else {
            (nominal_speed, limits.standoff_nominal_m)
        };
        // h lies between thinnest and thickest, so the solved stand-off is within limits up
        // to rounding; clamp only that rounding.
        let standoff = standoff.clamp(limits.standoff_min_m, limits.standoff_max_m);
        Ok(NozzleSetting {
            speed_m_per_s: speed,
            standoff_m: standoff,
            passes: passes as u32,
            line_spacing_m: limits.line_spacing_m,
            thickness_per_pass_m: h,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rasters 80 mm apart, as the simulated cell's test passes.
    const SPACING_M: f64 = 0.08;

    fn deposited_m(relation: &DepositionRelation, s: &NozzleSetting) -> f64 {
        relation.thickness_m(s.speed_m_per_s, s.standoff_m, s.line_spacing_m) * f64::from(s.passes)
    }

    #[test]
    fn fit_recovers_a_known_power_law() {
        let truth = DepositionRelation {
            k: 9e-5,
            speed_exponent: 1.1,
            standoff_exponent: 1.4,
            line_spacing_m: SPACING_M,
            rms_log_residual: 0.0,
            passes: 0,
        };
        let mut passes = Vec::new();
        for (i, v) in [0.1, 0.2, 0.3, 0.4].iter().enumerate() {
            for (j, s) in [0.25, 0.3, 0.4].iter().enumerate() {
                // A deterministic +-2 % scatter.
                let noise = 1.0 + 0.02 * (((i * 3 + j) % 5) as f64 - 2.0) / 2.0;
                let thickness_m = truth.thickness_m(*v, *s, SPACING_M) * noise;
                passes.push(TestPass { speed_m_per_s: *v, standoff_m: *s, line_spacing_m: SPACING_M, thickness_m });
            }
        }
        let fit = DepositionRelation::fit(&passes).expect("fit");
        assert!((fit.speed_exponent - 1.1).abs() < 0.05, "{fit:?}");
        assert!((fit.standoff_exponent - 1.4).abs() < 0.08, "{fit:?}");
        let h = fit.thickness_m(0.25, 0.33, SPACING_M) / truth.thickness_m(0.25, 0.33, SPACING_M);
        assert!((h - 1.0).abs() < 0.02);
        assert_eq!(fit.passes, 12);
        assert_eq!(fit.line_spacing_m, SPACING_M);
    }

    #[test]
    fn constant_speed_fixes_the_speed_exponent_at_one() {
        let passes: Vec<TestPass> = [0.2, 0.3, 0.45]
            .iter()
            .map(|&s| TestPass { speed_m_per_s: 0.2, standoff_m: s, line_spacing_m: SPACING_M, thickness_m: 1e-4 / (0.2 * s * s) })
            .collect();
        let fit = DepositionRelation::fit(&passes).expect("fit");
        assert_eq!(fit.speed_exponent, 1.0);
        assert!((fit.standoff_exponent - 2.0).abs() < 1e-9);
        assert!((fit.k - 1e-4).abs() < 1e-12);
    }

    #[test]
    fn rasters_of_other_spacings_are_fitted_and_used_by_mass_conservation() {
        // Half the spacing, twice the thickness: a table that mixes 80 and 40 mm rasters of
        // one nozzle fits the same relation as the 80 mm rasters alone.
        let truth = DepositionRelation { line_spacing_m: SPACING_M, ..DepositionRelation::default() };
        let mut passes = Vec::new();
        for (k, (v, d)) in [(0.2, 0.3), (0.3, 0.4), (0.4, 0.25), (0.25, 0.35)].into_iter().enumerate() {
            let line_spacing_m = if k % 2 == 0 { SPACING_M } else { 0.5 * SPACING_M };
            // A stand-off exponent to fit: 3 % thicker per 0.1 m.
            let thickness_m = truth.thickness_m(v, d, line_spacing_m) * (1.0 + 0.3 * (d - 0.3));
            passes.push(TestPass { speed_m_per_s: v, standoff_m: d, line_spacing_m, thickness_m });
        }
        let fit = DepositionRelation::fit(&passes).expect("fit");
        assert_eq!(fit.line_spacing_m, SPACING_M);
        for p in &passes {
            let h = fit.thickness_m(p.speed_m_per_s, p.standoff_m, p.line_spacing_m);
            assert!((h / p.thickness_m - 1.0).abs() < 0.01, "{p:?}: {h}");
        }
        // A correction on 40 mm lines: the same thickness at twice the speed.
        let limits = NozzleLimits { speed_max_m_per_s: 1.0, standoff_nominal_m: 0.3, ..NozzleLimits::default() };
        let wide = fit.setting_for(2e-3, &limits).expect("80 mm");
        let narrow = fit.setting_for(2e-3, &NozzleLimits { line_spacing_m: 0.5 * SPACING_M, ..limits }).expect("40 mm");
        assert_eq!(narrow.line_spacing_m, 0.5 * SPACING_M);
        assert!((narrow.speed_m_per_s / wide.speed_m_per_s - 2f64.powf(1.0 / fit.speed_exponent)).abs() < 1e-9, "{wide:?} {narrow:?}");
        assert!((deposited_m(&fit, &narrow) - 2e-3).abs() < 1e-9);
    }

    #[test]
    fn bad_tables_are_rejected() {
        let pass = |speed_m_per_s: f64, standoff_m: f64, line_spacing_m: f64| TestPass { speed_m_per_s, standoff_m, line_spacing_m, thickness_m: 1e-3 };
        assert!(matches!(DepositionRelation::fit(&[pass(0.2, 0.3, SPACING_M)]), Err(DepositionError::TooFewPasses { .. })));
        assert_eq!(
            DepositionRelation::fit(&[pass(0.2, 0.3, SPACING_M), pass(-0.2, 0.4, SPACING_M)]),
            Err(DepositionError::BadPass { index: 1, name: "speed_m_per_s", value: -0.2 })
        );
        assert_eq!(
            DepositionRelation::fit(&[pass(0.2, 0.3, SPACING_M), pass(0.2, 0.4, 0.0)]),
            Err(DepositionError::BadPass { index: 1, name: "line_spacing_m", value: 0.0 })
        );
    }

    #[test]
    fn settings_deposit_the_requested_thickness_within_limits() {
        let relation = DepositionRelation::default();
        let limits = NozzleLimits::default();
        for h_mm in [1.1, 1.3, 3.0, 6.0, 12.0, 30.0] {
            let h = h_mm * 1e-3;
            let s = relation.setting_for(h, &limits).expect("feasible");
            assert!((deposited_m(&relation, &s) - h).abs() < 1e-9 * h.max(1e-3), "{h_mm} mm: {s:?}");
            assert!((limits.speed_min_m_per_s..=limits.speed_max_m_per_s).contains(&s.speed_m_per_s));
            assert!((limits.standoff_min_m..=limits.standoff_max_m).contains(&s.standoff_m));
        }
        assert!(matches!(relation.setting_for(1e-3, &limits), Err(Infeasible::TooThin { .. })));
        assert!(matches!(relation.setting_for(0.05, &limits), Err(Infeasible::TooThick { .. })));
    }

    #[test]
    fn a_relation_that_thickens_with_the_stand_off_is_used_within_limits_too() {
        // A fitted raster relation whose thickness barely depends on the stand-off, with a
        // small negative exponent (as the simulated cell's test passes give): its thinnest
        // deposit is at the closest stand-off, not the farthest.
        let relation = DepositionRelation {
            k: 9.1e-4,
            speed_exponent: 0.95,
            standoff_exponent: -0.004,
            line_spacing_m: SPACING_M,
            rms_log_residual: 0.04,
            passes: 9,
        };
        let limits = NozzleLimits { standoff_nominal_m: 0.2, ..NozzleLimits::default() };
        let at = |standoff_m: f64| relation.thickness_m(limits.speed_max_m_per_s, standoff_m, limits.line_spacing_m);
        let thinnest = at(limits.standoff_min_m);
        assert!(thinnest < at(limits.standoff_max_m));
        for h in [thinnest, 1.001 * thinnest, 3e-3, 9e-3] {
            let s = relation.setting_for(h, &limits).unwrap_or_else(|e| panic!("{h} m: {e:?}"));
            assert!((deposited_m(&relation, &s) - h).abs() < 1e-6 * h, "{h} m: {s:?}");
            assert!((limits.speed_min_m_per_s..=limits.speed_max_m_per_s).contains(&s.speed_m_per_s), "{s:?}");
            assert!((limits.standoff_min_m..=limits.standoff_max_m).contains(&s.standoff_m), "{s:?}");
        }
        assert!(matches!(relation.setting_for(0.99 * thinnest, &limits), Err(Infeasible::TooThin { .. })));
    }
}
