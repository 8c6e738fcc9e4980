//! Seed handling: named sub-streams and stateless per-cell hashing.
//!
//! Random *processes* (clump events, hand jitter, patch layouts) draw from a seeded
//! [`ChaCha8Rng`]. Spatial random *fields* (micro-texture, pores, fibres, annotation noise) are
//! stateless functions of a 64-bit seed and the cell's lattice coordinates (`hash_unit`), so
//! every row can be computed on any thread in any order with a bit-identical result.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A generator for the component `name` of a run seeded with `seed`.
///
/// The sub-seed mixes the seed with an FNV-1a hash of the name, so that components draw
/// independent streams and adding a component does not shift the others' numbers.
pub fn component_rng(seed: u64, name: &str) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(sub_seed(seed, name))
}

/// The 64-bit sub-seed of component `name` under `seed` (see [`component_rng`]).
pub fn sub_seed(seed: u64, name: &str) -> u64 {
    mix64(seed ^ mix64(name_hash(name)))
}

/// FNV-1a hash of a component name.
pub(crate) fn name_hash(name: &str) -> u64 {
    name.bytes()
        .fold(0xcbf2_9ce4_8422_2325_u64, |h, c| (h ^ u64::from(c)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// SplitMix64 finaliser: a bijective 64-bit mixer with full avalanche.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform value in `[-1, 1)` from a seed and two lattice coordinates.
pub(crate) fn hash_unit(seed: u64, i: i64, j: i64) -> f32 {
    // One mixing round over a seeded linear combination of the coordinates: enough for noise
    // lattices (the statistics are checked in the tests), and half the cost of two rounds.
    let h = mix64(seed ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (j as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f));
    // 24 high bits give an exactly representable f32 in [0, 1).
    ((h >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn named_streams_differ_and_repeat() {
        let a: u64 = component_rng(7, "spray").random();
        let b: u64 = component_rng(7, "spray").random();
        let c: u64 = component_rng(7, "roller").random();
        let d: u64 = component_rng(8, "spray").random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }

    #[test]
    fn hash_unit_is_uniform_in_range() {
        let n = 100_000;
        let mut sum = 0.0f64;
        let mut sum2 = 0.0f64;
        for k in 0..n {
            let v = hash_unit(3, k, -k / 3);
            assert!((-1.0..1.0).contains(&v));
            sum += f64::from(v);
            sum2 += f64::from(v) * f64::from(v);
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0 / 3.0).abs() < 0.01, "variance {var}");
    }
}
