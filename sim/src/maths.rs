//! Small special functions the physics needs (the standard library has no `erf`).

/// The error function, Abramowitz & Stegun 7.1.26 (absolute error below 1.5e-7).
pub(crate) fn erf(x: f64) -> f64 {
    let sign = if x < 0.0 { -1.0 } else { 1.0 };
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    sign * (1.0 - poly * (-x * x).exp())
}

/// `erf` on `[-4, 4]` by linear interpolation in a table (absolute error below 1e-5), for
/// inner loops; clamped to +-erf(4) outside.
pub(crate) struct ErfTable {
    values: Vec<f32>,
}

impl ErfTable {
    const HALF_RANGE: f32 = 4.0;
    const STEPS: usize = 2048;

    pub(crate) fn new() -> Self {
        let values = (0..=Self::STEPS)
            .map(|k| erf(f64::from(-Self::HALF_RANGE) + 2.0 * f64::from(Self::HALF_RANGE) * k as f64 / Self::STEPS as f64) as f32)
            .collect();
        Self { values }
    }

    #[inline]
    pub(crate) fn at(&self, x: f32) -> f32 {
        let f = ((x + Self::HALF_RANGE) * (Self::STEPS as f32 / (2.0 * Self::HALF_RANGE))).clamp(0.0, Self::STEPS as f32 - 1e-3);
        let k = f as usize;
        let u = f - k as f32;
        self.values[k] + (self.values[k + 1] - self.values[k]) * u
    }

    /// The standard normal CDF through the table.
    pub(crate) fn normal_cdf(&self, x: f32) -> f32 {
        0.5 * (1.0 + self.at(x * std::f32::consts::FRAC_1_SQRT_2))
    }
}

/// `x.floor()` without a libm call (the baseline x86-64 target has no rounding instruction);
/// exact for `|x| < 2^52`.
pub(crate) fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// Quintic smoothstep `6t^5 - 15t^4 + 10t^3` on `[0, 1]`.
pub(crate) fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_reference_values() {
        // Reference values from tables of erf (e.g. Abramowitz & Stegun table 7.1).
        for (x, want) in [
            (0.0, 0.0),
            (0.5, 0.520_499_877_8),
            (1.0, 0.842_700_792_9),
            (2.0, 0.995_322_265_0),
            (-1.5, -0.966_105_146_5),
        ] {
            assert!((erf(x) - want).abs() < 2e-7, "erf({x}) = {}", erf(x));
        }
        let t = ErfTable::new();
        for k in -500..=500 {
            let x = k as f64 * 0.01;
            assert!((f64::from(t.at(x as f32)) - erf(x)).abs() < 1e-5, "erf({x})");
        }
        assert!((f64::from(t.normal_cdf(1.0)) - 0.841_344_746).abs() < 1e-5);
        for x in [-2.5, -2.0, -0.0, 0.3, 7.0, 1e9 + 0.5] {
            assert_eq!(floor(x), x.floor());
        }
    }
}
