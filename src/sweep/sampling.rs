//! Deterministic sampling for monte-carlo and Latin-hypercube axes.
//!
//! Every random value is a pure function of (sweep seed, axis key, sample index): no generator
//! state is carried from one instance to the next, so a value does not depend on instance order,
//! batch, shard or backend, and any instance can be rebuilt from its id alone. Latin-hypercube
//! strata come from a keyed bijection of `0..samples` (a Feistel network with cycle walking), so
//! no permutation table is ever stored: memory stays flat however many samples a sweep has.

use crate::hash::{fnv1a, splitmix};

/// Domain separators so the uniform stream and the stratum permutation never share keys.
const UNIFORM_TAG: u64 = 0x7072_736d_756e_6966; // "prsmunif"
const PERMUTE_TAG: u64 = 0x7072_736d_7065_726d; // "prsmperm"

/// Key of one axis's streams: depends on the seed and the axis key, not on the axis position.
pub fn axis_key(seed: u64, axis: &str) -> u64 {
    splitmix(splitmix(seed) ^ fnv1a(axis))
}

/// A uniform variate in the open interval (0, 1) for sample `s` of the axis keyed `key`.
pub fn uniform(key: u64, s: u64) -> f64 {
    let bits = splitmix(splitmix(key ^ UNIFORM_TAG) ^ s) >> 11;
    (bits as f64 + 0.5) / (1u64 << 53) as f64
}

/// A keyed permutation of `0..n`: a balanced Feistel network over the smallest even power of
/// two ≥ n, with cycle walking to stay inside `0..n`. O(1) memory; expected < 4 rounds of walking.
#[derive(Debug, Clone, Copy)]
pub struct Permutation {
    n: u64,
    half_bits: u32,
    key: u64,
}

const FEISTEL_ROUNDS: u64 = 6;

impl Permutation {
    /// The permutation of `0..n` keyed by `key`.
    pub fn new(n: u64, key: u64) -> Self {
        let bits = 64 - n.saturating_sub(1).leading_zeros();
        let half_bits = bits.div_ceil(2).max(1);
        Permutation {
            n,
            half_bits,
            key: splitmix(key ^ PERMUTE_TAG),
        }
    }

    fn round(&self, x: u64) -> u64 {
        let mask = (1u64 << self.half_bits) - 1;
        let (mut l, mut r) = (x >> self.half_bits, x & mask);
        for i in 0..FEISTEL_ROUNDS {
            let f = splitmix(self.key ^ (i << 56) ^ r) & mask;
            (l, r) = (r, l ^ f);
        }
        (l << self.half_bits) | r
    }

    /// The image of `i` (< n).
    pub fn apply(&self, i: u64) -> u64 {
        debug_assert!(i < self.n);
        let mut x = self.round(i);
        while x >= self.n {
            x = self.round(x);
        }
        x
    }
}

/// Inverse of the standard normal CDF, Φ⁻¹(p) for p in (0, 1) (Acklam's rational approximation,
/// relative error below 1.2e-9: far below any machining-tolerance input's own uncertainty).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutation_is_a_bijection() {
        for n in [1u64, 2, 3, 7, 16, 17, 1000] {
            let p = Permutation::new(n, 42);
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let j = p.apply(i) as usize;
                assert!(!seen[j], "n = {n}: {j} hit twice");
                seen[j] = true;
            }
        }
    }

    #[test]
    fn normal_quantile_known_values() {
        // Tabulated Φ⁻¹ values; the approximation is good to ~1e-9 relative.
        const TOL: f64 = 1e-8;
        assert!(normal_quantile(0.5).abs() < TOL);
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < TOL);
        assert!((normal_quantile(0.01) + 2.326_347_874_040_841).abs() < TOL);
        assert!((normal_quantile(1e-6) + 4.753_424_308_822_899).abs() < 1e-6);
    }

    #[test]
    fn uniform_is_open_unit_interval() {
        for s in 0..10_000 {
            let u = uniform(7, s);
            assert!(u > 0.0 && u < 1.0);
        }
    }
}
