//! The deposition relation: which nozzle speed and stand-off deposit a given thickness.
//!
//! The source study determined nozzle speed and distance against deposited thickness
//! experimentally from test passes. This module fits the power law
//!
//! ```text
//! thickness_m = k / (speed_m_per_s^q * standoff_m^p)
//! ```
//!
//! by least squares on logarithms, from a table of test passes. The form follows from mass
//! conservation: a nozzle delivering a volume flow `Q` (less rebound `R`) over a footprint
//! of width `w` moved at speed `v` leaves `h = Q (1 - R) / (v w)`, so `q = 1`; the
//! footprint of a cone of half-angle `a` grows as `w = 2 s tan a`, so `p = 1` for a pure
//! cone (rebound and overspray change it, hence fitted). The speed exponent is fitted
//! too when the table varies the speed.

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
}

/// One test pass: a straight pass at constant speed and stand-off, and the thickness it
/// left (measured, e.g. by a scan before and after).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestPass {
    /// Nozzle traverse speed, m/s.
    pub speed_m_per_s: f64,
    /// Nozzle stand-off from the surface, m.
    pub standoff_m: f64,
    /// Deposited thickness at the pass centre line, m.
    pub thickness_m: f64,
}

/// The fitted relation `thickness = k / (speed^q * standoff^p)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepositionRelation {
    /// Coefficient `k` (units m^(1+q+p) / s^q).
    pub k: f64,
    /// Speed exponent `q`.
    pub speed_exponent: f64,
    /// Stand-off exponent `p`.
    pub standoff_exponent: f64,
    /// RMS of the log residuals of the fit (0 for the built-in default).
    pub rms_log_residual: f64,
    /// Number of test passes fitted (0 for the built-in default).
    pub passes: usize,
}

impl Default for DepositionRelation {
    /// An assumed GFRC spray-up nozzle, until a relation is fitted from test passes:
    /// volume flow 5e-5 m^3/s (6 kg/min at 2000 kg/m^3, a typical GFRC spray-up output),
    /// rebound 15 % (10-30 % is typical for sprayed concrete, DESIGN.md), cone half-angle
    /// 15 deg, so `k = Q (1 - R) / (2 tan 15 deg) = 7.93e-5`, `p = q = 1`: 1.3 mm per
    /// pass at 0.2 m/s and 0.3 m. This is an assumption, not a measurement.
    fn default() -> Self {
        let flow_m3_per_s = 5.0e-5;
        let rebound = 0.15;
        let half_angle_rad = 15f64.to_radians();
        DepositionRelation {
            k: flow_m3_per_s * (1.0 - rebound) / (2.0 * half_angle_rad.tan()),
            speed_exponent: 1.0,
            standoff_exponent: 1.0,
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
}

impl Default for NozzleLimits {
    /// Assumed limits of a robot-held spray nozzle: 0.05-0.5 m/s (slower risks sagging,
    /// faster is beyond a smooth raster of the IRB4600 at the stand-off), stand-off
    /// 0.2-0.5 m with 0.3 m preferred, at most 3 passes. Assumptions, to be set per cell.
    fn default() -> Self {
        NozzleLimits {
            speed_min_m_per_s: 0.05,
            speed_max_m_per_s: 0.5,
            standoff_min_m: 0.2,
            standoff_max_m: 0.5,
            standoff_nominal_m: 0.3,
            max_passes: 3,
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
        ];
        let bad = |reason: String| Err(DepositionError::BadLimits { reason });
        if values.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return bad(format!("all speeds and stand-offs must be finite and > 0, got {values:?}"));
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
                [("speed_m_per_s", p.speed_m_per_s), ("standoff_m", p.standoff_m), ("thickness_m", p.thickness_m)]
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
        // ln h = ln k - q ln v - p ln s.
        let rows: Vec<(nalgebra::DVector<f64>, f64)> = passes
            .iter()
            .map(|p| {
                let (lv, ls, lh) = (p.speed_m_per_s.ln(), p.standoff_m.ln(), p.thickness_m.ln());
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
        Ok(DepositionRelation { k, speed_exponent: q, standoff_exponent: p, rms_log_residual: rms, passes: passes.len() })
    }

    /// Thickness one pass deposits at `speed_m_per_s` and `standoff_m`.
    pub fn thickness_m(&self, speed_m_per_s: f64, standoff_m: f64) -> f64 {
        self.k / (speed_m_per_s.powf(self.speed_exponent) * standoff_m.powf(self.standoff_exponent))
    }

    /// The thinnest pass within `limits`: at the fastest speed and whichever end of the
    /// stand-off range deposits less (a raster's thickness barely depends on the stand-off,
    /// and a fit may give it a small negative exponent).
    pub fn thinnest_m(&self, limits: &NozzleLimits) -> f64 {
        let v = limits.speed_max_m_per_s;
        self.thickness_m(v, limits.standoff_min_m).min(self.thickness_m(v, limits.standoff_max_m))
    }

    /// The thickest pass within `limits`: at the slowest speed and whichever end of the
    /// stand-off range deposits more.
    pub fn thickest_m(&self, limits: &NozzleLimits) -> f64 {
        let v = limits.speed_min_m_per_s;
        self.thickness_m(v, limits.standoff_min_m).max(self.thickness_m(v, limits.standoff_max_m))
    }

    /// The setting that deposits `thickness_m` within `limits`: the nominal stand-off and
    /// the speed that gives the thickness if that speed is in range; otherwise the speed
    /// limit and the stand-off that gives it; with as few passes as possible.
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
        let speed_at = |s: f64| (self.k / (h * s.powf(p))).powf(1.0 / q);
        let standoff_at = |v: f64| (self.k / (h * v.powf(q))).powf(1.0 / p);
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
        Ok(NozzleSetting { speed_m_per_s: speed, standoff_m: standoff, passes: passes as u32, thickness_per_pass_m: h })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_known_power_law() {
        let truth = DepositionRelation { k: 9e-5, speed_exponent: 1.1, standoff_exponent: 1.4, rms_log_residual: 0.0, passes: 0 };
        let mut passes = Vec::new();
        for (i, v) in [0.1, 0.2, 0.3, 0.4].iter().enumerate() {
            for (j, s) in [0.25, 0.3, 0.4].iter().enumerate() {
                // A deterministic +-2 % scatter.
                let noise = 1.0 + 0.02 * (((i * 3 + j) % 5) as f64 - 2.0) / 2.0;
                passes.push(TestPass { speed_m_per_s: *v, standoff_m: *s, thickness_m: truth.thickness_m(*v, *s) * noise });
            }
        }
        let fit = DepositionRelation::fit(&passes).expect("fit");
        assert!((fit.speed_exponent - 1.1).abs() < 0.05, "{fit:?}");
        assert!((fit.standoff_exponent - 1.4).abs() < 0.08, "{fit:?}");
        let h = fit.thickness_m(0.25, 0.33) / truth.thickness_m(0.25, 0.33);
        assert!((h - 1.0).abs() < 0.02);
        assert_eq!(fit.passes, 12);
    }

    #[test]
    fn constant_speed_fixes_the_speed_exponent_at_one() {
        let passes: Vec<TestPass> = [0.2, 0.3, 0.45]
            .iter()
            .map(|&s| TestPass { speed_m_per_s: 0.2, standoff_m: s, thickness_m: 1e-4 / (0.2 * s * s) })
            .collect();
        let fit = DepositionRelation::fit(&passes).expect("fit");
        assert_eq!(fit.speed_exponent, 1.0);
        assert!((fit.standoff_exponent - 2.0).abs() < 1e-9);
        assert!((fit.k - 1e-4).abs() < 1e-12);
    }

    #[test]
    fn bad_tables_are_rejected() {
        let one = [TestPass { speed_m_per_s: 0.2, standoff_m: 0.3, thickness_m: 1e-3 }];
        assert!(matches!(DepositionRelation::fit(&one), Err(DepositionError::TooFewPasses { .. })));
        let negative = [
            TestPass { speed_m_per_s: 0.2, standoff_m: 0.3, thickness_m: 1e-3 },
            TestPass { speed_m_per_s: -0.2, standoff_m: 0.4, thickness_m: 1e-3 },
        ];
        assert_eq!(
            DepositionRelation::fit(&negative),
            Err(DepositionError::BadPass { index: 1, name: "speed_m_per_s", value: -0.2 })
        );
    }

    #[test]
    fn settings_deposit_the_requested_thickness_within_limits() {
        let relation = DepositionRelation::default();
        let limits = NozzleLimits::default();
        for h_mm in [0.4, 1.0, 1.3, 3.0, 6.0, 12.0] {
            let h = h_mm * 1e-3;
            let s = relation.setting_for(h, &limits).expect("feasible");
            let deposited = relation.thickness_m(s.speed_m_per_s, s.standoff_m) * f64::from(s.passes);
            assert!((deposited - h).abs() < 1e-9 * h.max(1e-3), "{h_mm} mm: {s:?}");
            assert!((limits.speed_min_m_per_s..=limits.speed_max_m_per_s).contains(&s.speed_m_per_s));
            assert!((limits.standoff_min_m..=limits.standoff_max_m).contains(&s.standoff_m));
        }
        assert!(matches!(relation.setting_for(1e-5, &limits), Err(Infeasible::TooThin { .. })));
        assert!(matches!(relation.setting_for(0.05, &limits), Err(Infeasible::TooThick { .. })));
    }

    #[test]
    fn a_relation_that_thickens_with_the_stand_off_is_used_within_limits_too() {
        // A fitted raster relation whose thickness barely depends on the stand-off, with a
        // small negative exponent (as the simulated cell's test passes give): its thinnest
        // deposit is at the closest stand-off, not the farthest.
        let relation = DepositionRelation { k: 9.1e-4, speed_exponent: 0.95, standoff_exponent: -0.004, rms_log_residual: 0.04, passes: 9 };
        let limits = NozzleLimits { standoff_nominal_m: 0.2, ..NozzleLimits::default() };
        let thinnest = relation.thickness_m(limits.speed_max_m_per_s, limits.standoff_min_m);
        assert!(thinnest < relation.thickness_m(limits.speed_max_m_per_s, limits.standoff_max_m));
        for h in [thinnest, 1.001 * thinnest, 3e-3, 9e-3] {
            let s = relation.setting_for(h, &limits).unwrap_or_else(|e| panic!("{h} m: {e:?}"));
            let deposited = relation.thickness_m(s.speed_m_per_s, s.standoff_m) * f64::from(s.passes);
            assert!((deposited - h).abs() < 1e-6 * h, "{h} m: {s:?}");
            assert!((limits.speed_min_m_per_s..=limits.speed_max_m_per_s).contains(&s.speed_m_per_s), "{s:?}");
            assert!((limits.standoff_min_m..=limits.standoff_max_m).contains(&s.standoff_m), "{s:?}");
        }
        assert!(matches!(relation.setting_for(0.99 * thinnest, &limits), Err(Infeasible::TooThin { .. })));
    }
}
