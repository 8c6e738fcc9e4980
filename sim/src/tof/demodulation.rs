//! Demodulation of a frame's noisy phasors, eight pixels at a time: each modulation
//! frequency's phase, the mean amplitude, and the radial range, unwrapped from two
//! frequencies.
//!
//! Every frame of every acquisition passes each of its 300 000 pixels through this, so it
//! runs on SIMD lanes. The lanes repeat the scalar arithmetic operation for operation (no
//! fused multiply–adds, `f32::round`'s ties away from zero), so a pixel's range does not
//! depend on the lane it lands in.

use std::f32::consts::{FRAC_PI_2, PI, TAU};

use wide::f32x8;

use super::camera::SPEED_OF_LIGHT_M_PER_S;

/// Pixels demodulated together.
pub(super) const LANES: usize = 8;

/// Phase of `x + i y` in `[0, 2π)`, radians, per lane: `atan2` by octant reduction and the
/// polynomial of Abramowitz & Stegun 4.4.49 (`|error| ≤ 2e-8` rad for the polynomial; f32
/// rounding dominates, about 2e-7 rad, i.e. 5 µm of range at 120 MHz). Much faster than
/// libm's `atan2f`, and without the octant's unpredictable branches. The phase of `0` is 0.
pub(super) fn phase_rad(y: f32x8, x: f32x8) -> f32x8 {
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay.simd_gt(ax);
    let (num, den) = (swap.select(ax, ay), swap.select(ay, ax));
    let t = num / den;
    let t2 = t * t;
    let c = f32x8::splat;
    let poly = c(1.0)
        + t2 * (c(-0.333_331_45)
            + t2 * (c(0.199_935_5)
                + t2 * (c(-0.142_089)
                    + t2 * (c(0.106_562_64) + t2 * (c(-0.075_289_64) + t2 * (c(0.042_909_614) + t2 * (c(-0.016_165_737) + t2 * c(0.002_866_225_7))))))));
    let a = t * poly;
    let a = swap.select(c(FRAC_PI_2) - a, a);
    let a = x.simd_lt(f32x8::ZERO).select(c(PI) - a, a);
    let a = y.simd_lt(f32x8::ZERO).select(c(TAU) - a, a);
    // `den == 0` (the origin) gave 0 / 0 above.
    (a.simd_ge(c(TAU)) | den.simd_eq(f32x8::ZERO)).select(f32x8::ZERO, a)
}

/// The phase of one phasor `x + i y` (see [`phase_rad`]).
pub(super) fn phase_of(y: f32, x: f32) -> f32 {
    phase_rad(f32x8::splat(y), f32x8::splat(x)).to_array()[0]
}

/// `f32::round` per lane: the nearest integer, ties away from zero. `x − trunc(x)` is exact
/// in floating point, so the comparison with one half is too.
fn round(x: f32x8) -> f32x8 {
    let t = x.trunc();
    let frac = x - t;
    let half = f32x8::splat(0.5);
    let up = frac.simd_ge(half).select(t + f32x8::ONE, t);
    frac.simd_le(-half).select(t - f32x8::ONE, up)
}

/// Phase-to-range conversion of one camera mode: with two frequencies, the lookup over the
/// wrap counts of the higher frequency within the common unambiguous range, then an
/// inverse-variance weighted mean of the two ranges.
pub(super) struct Demodulator {
    /// Half wavelength `c / (2 f)` per frequency, metres.
    half_wavelength_m: Vec<f32>,
    /// Unambiguous range of the pair, metres.
    unambiguous_m: f32,
    /// Wrap counts of the first frequency within the unambiguous range.
    wraps: u32,
}

impl Demodulator {
    /// The demodulator of a mode with one or two modulation frequencies `freqs`, Hz.
    pub(super) fn new(freqs: &[f64]) -> Self {
        let half_wavelength_m: Vec<f32> = freqs.iter().map(|f| (SPEED_OF_LIGHT_M_PER_S / (2.0 * f)) as f32).collect();
        let common = freqs.iter().map(|f| f.round() as u64).fold(0, |a, b| {
            let (mut a, mut b) = (a, b);
            while b != 0 {
                (a, b) = (b, a % b);
            }
            a
        });
        Self {
            unambiguous_m: (SPEED_OF_LIGHT_M_PER_S / (2.0 * common as f64)) as f32,
            wraps: (freqs[0].round() as u64 / common.max(1)) as u32,
            half_wavelength_m,
        }
    }

    /// Radial range, metres, and mean amplitude of eight pixels from their noisy phasors
    /// `re + i im` per frequency (the entries past the mode's frequencies are ignored).
    pub(super) fn range_and_amplitude(&self, re: &[f32x8; 2], im: &[f32x8; 2]) -> ([f32; LANES], [f32; LANES]) {
        let n_freq = self.half_wavelength_m.len();
        let mut phase = [f32x8::ZERO; 2];
        let mut amp = f32x8::ZERO;
        for f in 0..n_freq {
            phase[f] = phase_rad(im[f], re[f]);
            amp += (re[f] * re[f] + im[f] * im[f]).sqrt();
        }
        let amp = amp * f32x8::splat(1.0 / n_freq as f32);
        if n_freq == 1 {
            let m_per_rad = self.half_wavelength_m[0] / TAU;
            return ((phase[0] * f32x8::splat(m_per_rad)).to_array(), amp.to_array());
        }
        (self.unwrap(&phase), amp.to_array())
    }

    /// The range of two frequencies' phases.
    fn unwrap(&self, phase: &[f32x8; 2]) -> [f32; LANES] {
        let (l1, l2) = (self.half_wavelength_m[0], self.half_wavelength_m[1]);
        let (b1, b2) = (phase[0] / f32x8::splat(TAU) * f32x8::splat(l1), phase[1] / f32x8::splat(TAU) * f32x8::splat(l2));
        let (mut best, mut best_r1, mut best_r2) = (f32x8::splat(f32::INFINITY), f32x8::ZERO, f32x8::ZERO);
        for n1 in 0..self.wraps {
            let r1 = b1 + f32x8::splat(n1 as f32 * l1);
            let n2 = round((r1 - b2) / f32x8::splat(l2));
            let r2 = b2 + n2 * f32x8::splat(l2);
            let err = (r1 - r2).abs();
            let better = err.simd_lt(best);
            best = better.select(err, best);
            best_r1 = better.select(r1, best_r1);
            best_r2 = better.select(r2, best_r2);
        }
        // Range variance is proportional to the half wavelength squared.
        let (w1, w2) = (1.0 / (l1 * l1), 1.0 / (l2 * l2));
        let mean = (f32x8::splat(w1) * best_r1 + f32x8::splat(w2) * best_r2) / f32x8::splat(w1 + w2);
        // Within the unambiguous range (nearly always) `rem_euclid` is the identity; its
        // scalar `fmod` is only paid beyond.
        mean.to_array().map(|r| if (0.0..self.unambiguous_m).contains(&r) { r } else { r.rem_euclid(self.unambiguous_m) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_frequency_unwrapping_recovers_ranges_beyond_the_first_wrap() {
        for (freqs, max) in [([120e6, 90e6], 4.99), ([90e6, 72e6], 8.3)] {
            let d = Demodulator::new(&freqs);
            for k in 1..60 {
                let r = max * k as f64 / 60.0;
                let phasor = |f: usize| {
                    let phase = 4.0 * std::f64::consts::PI * freqs[f] * r / SPEED_OF_LIGHT_M_PER_S;
                    (f32x8::splat(phase.cos() as f32 * 100.0), f32x8::splat(phase.sin() as f32 * 100.0))
                };
                let ((re0, im0), (re1, im1)) = (phasor(0), phasor(1));
                let (range, amp) = d.range_and_amplitude(&[re0, re1], &[im0, im1]);
                for (got, a) in range.iter().zip(amp) {
                    assert!((f64::from(*got) - r).abs() < 1e-4, "{freqs:?} {r} -> {got}");
                    assert!((a - 100.0).abs() < 1e-3, "{a}");
                }
            }
        }
    }

    #[test]
    fn fast_phase_matches_atan2() {
        let mut worst = 0.0f32;
        for i in 0..20_000 {
            let a = i as f32 * 0.000_314_159_27 * 1.000_3;
            for r in [1e-3f32, 1.0, 7.5e5] {
                let (x, y) = (r * a.cos(), r * a.sin());
                let want = y.atan2(x).rem_euclid(TAU);
                let d = (phase_of(y, x) - want).abs();
                worst = worst.max(d.min(TAU - d));
            }
        }
        assert!(worst < 1e-6, "{worst}");
        assert_eq!(phase_of(0.0, 0.0), 0.0);
        assert_eq!(phase_of(-0.0, -0.0), 0.0);
    }

    #[test]
    fn lanes_round_as_f32_round() {
        let mut values: Vec<f32> = (-4000..4000).map(|i| i as f32 * 0.25).collect();
        values.extend([0.5f32.next_down(), -0.5f32.next_down(), 0.5f32.next_up(), -0.3, 2.5e7, -8388609.0, 1.5e-30]);
        for chunk in values.chunks(LANES) {
            let lanes: [f32; LANES] = std::array::from_fn(|l| chunk.get(l).copied().unwrap_or(0.0));
            let got = round(f32x8::new(lanes)).to_array();
            for (x, g) in lanes.iter().zip(got) {
                assert_eq!(g.to_bits(), x.round().to_bits(), "{x}");
            }
        }
    }
}
