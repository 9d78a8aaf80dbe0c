//! `e^x` for the per-point loops of the fit (`e^(−a(u+1))` at every
//! revolution, ≈ 10 million times for a million-revolution run).
//!
//! Natively this is the platform's `f64::exp`. In WebAssembly, `f64::exp`
//! is compiler-builtins' port of musl's table-driven `exp`, which took 16 %
//! of the page's analysis of a 1M-revolution run (node `--cpu-prof`); there
//! [`exp`] is FreeBSD's `e_exp.c` (fdlibm) instead: argument reduction by
//! ln 2 in two parts, a degree-5 minimax rational approximation, no table
//! and no `round()` call (software in wasm). Its error is below 1 ulp
//! (fdlibm's bound; checked against the platform's `exp` over 4 million
//! arguments by the test below), against musl's 0.52 ulp: results of the
//! page and the command line may differ in the last bits, as they already
//! did (bench/README.md).
#![allow(clippy::excessive_precision)]

/// `e^x`: [`fdlibm_exp`] in WebAssembly, `f64::exp` elsewhere.
#[inline]
pub fn exp(x: f64) -> f64 {
    #[cfg(target_arch = "wasm32")]
    {
        fdlibm_exp(x)
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        x.exp()
    }
}

// fdlibm's constants as its source prints them (each rounds to the double
// it means; clippy's excessive_precision would have them shortened).
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
/// 1/ln 2 (fdlibm's `invln2`, the same double).
const INV_LN2: f64 = std::f64::consts::LOG2_E;
const P1: f64 = 1.666_666_666_666_660_190_37e-1;
const P2: f64 = -2.777_777_777_701_559_338_42e-3;
const P3: f64 = 6.613_756_321_437_934_361_17e-5;
const P4: f64 = -1.653_390_220_546_525_153_90e-6;
const P5: f64 = 4.138_136_797_057_238_460_39e-8;
/// Above this, e^x overflows.
const OVERFLOW: f64 = 7.097_827_128_933_839_730_96e2;
/// Below this, e^x underflows to zero.
const UNDERFLOW: f64 = -7.451_332_191_019_411_084_20e2;
/// 1.5·2⁵²: adding and subtracting it rounds to the nearest integer.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// fdlibm's `exp` (Sun Microsystems 1993, as in FreeBSD `e_exp.c`):
/// x = k ln2 + r with |r| ≤ ln2/2, e^r = 1 + r + r·c/(2 − c) with
/// c = r − r²·P(r²), then scaled by 2^k. Error < 1 ulp.
#[inline]
pub fn fdlibm_exp(x: f64) -> f64 {
    if !(x < OVERFLOW) {
        // +inf, NaN and overflow; x + x keeps a NaN's payload.
        return if x.is_nan() { x + x } else { f64::INFINITY };
    }
    if x < UNDERFLOW {
        return 0.0;
    }
    let k = (x * INV_LN2 + ROUNDER) - ROUNDER;
    let hi = x - k * LN2_HI;
    let lo = k * LN2_LO;
    let r = hi - lo;
    let t = r * r;
    let c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))));
    let y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    let k = k as i32;
    if k >= -1021 {
        if k == 1024 {
            return y * 2.0 * f64::from_bits(0x7fe0_0000_0000_0000);
        }
        y * f64::from_bits(((0x3ff + k) as u64) << 52)
    } else {
        // A subnormal result: scale in two steps.
        y * f64::from_bits(((0x3ff + k + 1000) as u64) << 52) * f64::from_bits((0x3ff - 1000) << 52)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        let key = crate::ingest::total_order_key;
        key(a).abs_diff(key(b))
    }

    #[test]
    fn fdlibm_exp_is_within_one_ulp_of_the_platform_exp() {
        let mut bits = crate::test_rng::xorshift64(0x853c49e6748fea9bu64);
        let mut next = move || (bits() >> 11) as f64 / (1u64 << 53) as f64;
        let mut worst = 0;
        for i in 0..4_000_000 {
            // The fit's range (−2a ≤ x ≤ 0) densely, then every finite result.
            let x = match i % 4 {
                0 => -2.0 * next(),
                1 => -50.0 * next(),
                2 => -745.0 * next(),
                _ => -745.0 + 1454.7 * next(),
            };
            let (ours, reference) = (fdlibm_exp(x), x.exp());
            let d = ulps(ours, reference);
            assert!(d <= 1, "exp({x:e}): {ours:e} vs {reference:e}, {d} ulp");
            worst = worst.max(d);
        }
        assert!(worst <= 1);
    }

    #[test]
    fn fdlibm_exp_special_values() {
        assert_eq!(fdlibm_exp(0.0), 1.0);
        assert_eq!(fdlibm_exp(-0.0), 1.0);
        assert!(ulps(fdlibm_exp(1.0), std::f64::consts::E) <= 1);
        assert_eq!(fdlibm_exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(fdlibm_exp(f64::NEG_INFINITY), 0.0);
        assert!(fdlibm_exp(f64::NAN).is_nan());
        assert_eq!(fdlibm_exp(710.0), f64::INFINITY);
        assert_eq!(fdlibm_exp(-746.0), 0.0);
        assert!(ulps(fdlibm_exp(709.7), 709.7f64.exp()) <= 1);
        // Subnormal results.
        for x in [-708.5, -709.0, -720.0, -740.0, -744.5] {
            assert!(ulps(fdlibm_exp(x), f64::exp(x)) <= 1, "{x}");
        }
        for x in [1e-300, -1e-300, 1e-17, -1e-17] {
            assert_eq!(fdlibm_exp(x), 1.0, "{x}");
        }
    }
}
