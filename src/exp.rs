//! `e^x` for the per-point loops of the fit (`e^(−a(u+1))` at every
//! revolution, ≈ 10 million times for a million-revolution run).
//!
//! Natively this is the platform's `f64::exp`. In WebAssembly, `f64::exp`
//! is compiler-builtins' software `exp`, which took 16 % of the page's
//! analysis of a 1M-revolution run (node `--cpu-prof`); there [`exp`] is
//! [`table_exp`] instead, the table-driven algorithm of glibc's and musl's
//! `exp` (Szabolcs Nagy, Arm, 2018): x = k·ln2/128 + r, e^x = 2^(k/128)·e^r
//! with 2^(k/128) from a 128-entry table and e^r from a degree-5
//! polynomial: no division, no `round()` call (node microbenchmark:
//! 4.6 ns a call, against 11.5 for `f64::exp` and 6.9 for fdlibm's
//! rational `exp`, used here before). Error ≈ 0.51 ulp (checked
//! against the platform's `exp` over 4 million arguments by the test
//! below): results of the page and the command line may differ in the
//! last bits, as they already did (bench/README.md).

include!("exp_table.rs");

/// `e^x`: [`table_exp`] in WebAssembly, `f64::exp` elsewhere.
#[inline]
pub fn exp(x: f64) -> f64 {
    #[cfg(target_arch = "wasm32")]
    {
        table_exp(x)
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        x.exp()
    }
}

/// 128/ln 2 (0x1.71547652b82fep0 · 128).
const INV_LN2_N: f64 = std::f64::consts::LOG2_E * 128.0;
/// −ln 2/128 as hi + lo (−0x1.62e42fefa0000p-8, −0x1.cf79abc9e3b3ap-47);
/// hi's low 17 bits are zero, so k·hi is exact for |x| < 512 (|k| < 2¹⁷).
const NEG_LN2_HI_N: f64 = -f64::from_bits(0x3f76_2e42_fefa_0000);
const NEG_LN2_LO_N: f64 = -f64::from_bits(0x3d0c_f79a_bc9e_3b3a);
/// 1.5·2⁵²: adding it rounds to an integer, which then sits in the low bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;
/// e^r − 1 ≈ r + C2 r² + C3 r³ + C4 r⁴ + C5 r⁵ on |r| ≤ ln2/256
/// (0x1.ffffffffffdbdp-2, 0x1.555555555543cp-3, 0x1.55555cf172b91p-5,
/// 0x1.1111167a4d017p-7; absolute error 1.555·2⁻⁶⁶).
const C2: f64 = f64::from_bits(0x3fdf_ffff_ffff_fdbd);
const C3: f64 = f64::from_bits(0x3fc5_5555_5555_543c);
const C4: f64 = f64::from_bits(0x3fa5_5555_cf17_2b91);
const C5: f64 = f64::from_bits(0x3f81_1111_67a4_d017);

/// The biased exponent field of `x` (its top 12 bits less the sign).
#[inline]
fn exponent_field(x: f64) -> u32 {
    (x.to_bits() >> 52) as u32 & 0x7ff
}

/// glibc's and musl's `exp` algorithm: x = k·ln2/128 + r with
/// |r| ≤ ln2/256, 2^(k/128) = H (1 + T) from [`EXP_TABLE`], and
/// e^x ≈ s + s·(T + e^r − 1) with s = H·2^⌊k/128⌋ built in the exponent
/// bits. Error ≈ 0.51 ulp; subnormal results are rounded once.
#[inline]
pub fn table_exp(x: f64) -> f64 {
    let mut field = exponent_field(x);
    // |x| < 2⁻⁵⁴, |x| ≥ 512, infinities and NaN: one unlikely branch.
    const TINY: u32 = 0x3c9; // exponent field of 2⁻⁵⁴
    const LARGE: u32 = 0x408; // exponent field of 512
    if field.wrapping_sub(TINY) >= LARGE - TINY {
        if field < TINY {
            return 1.0 + x;
        }
        if field >= 0x409 {
            // |x| ≥ 1024: overflow, underflow, ±∞ and NaN (x + x keeps a
            // NaN's payload).
            return if x.is_nan() {
                x + x
            } else if x < 0.0 {
                0.0
            } else {
                f64::INFINITY
            };
        }
        // 512 ≤ |x| < 1024: the scale may leave the exponent's range,
        // handled after the polynomial.
        field = 0;
    }
    let kd = INV_LN2_N * x + SHIFT;
    let ki = kd.to_bits();
    let kd = kd - SHIFT;
    let r = x + kd * NEG_LN2_HI_N + kd * NEG_LN2_LO_N;
    let idx = 2 * (ki % 128) as usize;
    let tail = f64::from_bits(EXP_TABLE[idx]);
    let sbits = EXP_TABLE[idx + 1].wrapping_add(ki << (52 - 7));
    let r2 = r * r;
    let tmp = tail + r + r2 * (C2 + r * C3) + r2 * r2 * (C4 + r * C5);
    if field == 0 {
        return scaled_out_of_range(tmp, sbits, ki);
    }
    let scale = f64::from_bits(sbits);
    scale + scale * tmp
}

/// [`table_exp`]'s result when 2^⌊k/128⌋ alone would over- or underflow
/// (512 ≤ |x| < 1024): scale in two steps; a subnormal result is rounded
/// once, at the end.
#[cold]
fn scaled_out_of_range(tmp: f64, sbits: u64, ki: u64) -> f64 {
    if ki & 0x8000_0000 == 0 {
        // k > 0: the scale's exponent overflowed by at most 460.
        let scale = f64::from_bits(sbits.wrapping_sub(1009 << 52));
        return f64::from_bits(0x7f00_0000_0000_0000) * (scale + scale * tmp); // 2^1009
    }
    // k < 0: near or in the subnormal range.
    let scale = f64::from_bits(sbits.wrapping_add(1022 << 52));
    let mut y = scale + scale * tmp;
    if y < 1.0 {
        // Round y to the subnormal's precision before the final scaling,
        // avoiding a double rounding.
        let lo = scale - y + scale * tmp;
        let hi = 1.0 + y;
        let lo = 1.0 - hi + y + lo;
        y = (hi + lo) - 1.0;
        if y == 0.0 {
            y = 0.0;
        }
    }
    f64::from_bits(0x0010_0000_0000_0000) * y // 2^-1022
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        let key = crate::stats::total_order_key;
        key(a).abs_diff(key(b))
    }

    #[test]
    fn table_exp_is_within_one_ulp_of_the_platform_exp() {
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
            let (ours, reference) = (table_exp(x), x.exp());
            let d = ulps(ours, reference);
            assert!(d <= 1, "exp({x:e}): {ours:e} vs {reference:e}, {d} ulp");
            worst = worst.max(d);
        }
        assert!(worst <= 1);
    }

    #[test]
    fn table_exp_special_values() {
        assert_eq!(table_exp(0.0), 1.0);
        assert_eq!(table_exp(-0.0), 1.0);
        assert!(ulps(table_exp(1.0), std::f64::consts::E) <= 1);
        assert_eq!(table_exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(table_exp(f64::NEG_INFINITY), 0.0);
        assert!(table_exp(f64::NAN).is_nan());
        assert_eq!(table_exp(710.0), f64::INFINITY);
        assert_eq!(table_exp(-746.0), 0.0);
        assert!(ulps(table_exp(709.7), 709.7f64.exp()) <= 1);
        // Subnormal results.
        for x in [-708.5, -709.0, -720.0, -740.0, -744.5] {
            assert!(ulps(table_exp(x), f64::exp(x)) <= 1, "{x}");
        }
        for x in [1e-300, -1e-300, 1e-17, -1e-17] {
            assert_eq!(table_exp(x), 1.0, "{x}");
        }
    }
}
