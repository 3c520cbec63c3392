//! `sin`/`cos` in single-precision arithmetic only, for the `f32` path.
//!
//! Why: without `std`, `f32::sin_cos` resolves (nalgebra -> num-traits ->
//! `libm`) to `libm::sincosf`, which evaluates its range reduction and
//! polynomials in `f64`. On a Cortex-M4F (single-precision FPU only) every
//! one of those operations becomes a software double-precision call
//! (`__aeabi_dmul`, `__aeabi_dadd`, ...): under QEMU one `sincosf` took about
//! 1,450 instructions, and the FWNN's ten wavelets made the `f32` BSDFC step
//! about 16,700 instructions instead of about 2,200. This routine does the
//! same job with `f32` operations and integer arithmetic, no `f64` anywhere.
//!
//! How: the argument is reduced modulo `pi/2` with a three-part Cody-Waite
//! constant for `|x| < 8192` (each product `j * C1`, `j * C2` is exact for
//! `|j| < 2^13`), and with the integer table reduction of Szabolcs Nagy's
//! `sinf`/`cosf` (glibc, musl, ARM optimized-routines; 96 bits of `2/pi`) for
//! larger `|x|`, so every finite input is reduced correctly; the
//! large-argument remainder is multiplied by `pi/2` in `i128` and rounded to
//! `f32` once. `sin` and `cos` of the remainder `|r| <= pi/4` come from the
//! Cephes single-precision minimax polynomials. Accuracy against `f64` (unit
//! tests): within 1.5 ulp for `|x| < 8192` and within 2 ulp beyond, or 1e-11
//! absolute next to a zero of `sin`/`cos` away from 0; NaN for NaN or
//! infinite input.
//!
//! Used by [`crate::scalar::sin_cos`] for `T = f32` only (with or without
//! `std`, so host `f32` runs compute what the microcontroller computes);
//! `f64` keeps the library routine, so `f64` results are bit-for-bit what
//! they were.

/// `pi/2` in three parts: `C1` and `C2` have few significant bits, so
/// `j * C1` and `j * C2` are exact for `|j| < 2^13`.
const PIO2_1: f32 = 1.570_312_5; // 0x3fc90000
const PIO2_2: f32 = 4.837_513e-4; // 0x39fda000
const PIO2_3: f32 = 7.549_79e-8; // 0x33a22169
/// `2/pi`.
const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
/// Below this `|x|` the Cody-Waite reduction is exact enough (`|j| <= 5216`).
const CODY_WAITE_LIMIT: f32 = 8192.0;
/// `pi/2 * 2^62`, rounded: [`reduce_large`] multiplies its 62-bit fixed-point
/// remainder by it in integers, so the remainder is rounded to `f32` once.
const PIO2_Q62: i128 = 0x6487_ed51_10b4_611a;
/// `2^-124`, the scale of that product (exact in `f32`).
const TWO_POW_M124: f32 = 4.701_977_4e-38;

/// Bits of `2/pi`, each word starting 8 bits after the previous one (the
/// table `__inv_pio4` of the routines cited above).
const INV_PIO4: [u32; 24] = [
    0xa2, 0xa2f9, 0xa2f983, 0xa2f9836e, 0xf9836e4e, 0x836e4e44, 0x6e4e4415, 0x4e441529, 0x441529fc,
    0x1529fc27, 0x29fc2757, 0xfc2757d1, 0x2757d1f5, 0x57d1f534, 0xd1f534dd, 0xf534ddc0, 0x34ddc0db,
    0xddc0db62, 0xc0db6295, 0xdb629599, 0x6295993c, 0x95993c43, 0x993c4390, 0x3c439041,
];

/// `sin(r)` for `|r| <= pi/4` (Cephes `sinf` polynomial).
#[inline(always)]
fn sin_kernel(r: f32) -> f32 {
    let z = r * r;
    ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r
}

/// `cos(r)` for `|r| <= pi/4` (Cephes `cosf` polynomial).
#[inline(always)]
fn cos_kernel(r: f32) -> f32 {
    let z = r * r;
    let p = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z;
    p - 0.5 * z + 1.0
}

/// `x mod pi/2` for finite `x >= 64` (exponent field >= 133) from the bits
/// of `x`: returns the quadrant `n` (0..=3) and the remainder in `[-pi/4, pi/4]`.
/// Integer arithmetic only (the fixed-point product of the significand with
/// 96 bits of `2/pi` selected by the exponent).
#[inline(never)]
fn reduce_large(bits: u32) -> (u32, f32) {
    let base = ((bits >> 26) & 15) as usize;
    let word = |k: usize| INV_PIO4.get(base + k).copied().unwrap_or(0);
    let shift = (bits >> 23) & 7;
    let xi = ((bits & 0x00ff_ffff) | 0x0080_0000) << shift;
    let res0 = u64::from(xi.wrapping_mul(word(0)));
    let res1 = u64::from(xi) * u64::from(word(4));
    let res2 = u64::from(xi) * u64::from(word(8));
    let mut res = (res2 >> 32) | (res0 << 32);
    res = res.wrapping_add(res1);
    let n = res.wrapping_add(1 << 61) >> 62;
    res = res.wrapping_sub(n << 62);
    // Two's-complement reinterpretation of the 62-bit signed remainder
    // (a fraction of a quadrant, scaled by 2^62), times pi/2 exactly in i128.
    let r = (i128::from(res as i64) * PIO2_Q62) as f32 * TWO_POW_M124;
    (n as u32, r)
}

/// `(sin x, cos x)` in `f32` arithmetic.
#[inline]
pub(crate) fn sin_cos(x: f32) -> (f32, f32) {
    let ax = x.abs();
    let (n, r) = if ax <= core::f32::consts::FRAC_PI_4 {
        (0, ax)
    } else if ax < CODY_WAITE_LIMIT {
        // Round to nearest; |ax * 2/pi| < 5216, so the cast is exact.
        let j = (ax * FRAC_2_PI + 0.5) as u32;
        let jf = j as f32;
        (j & 3, ((ax - jf * PIO2_1) - jf * PIO2_2) - jf * PIO2_3)
    } else if ax.is_finite() {
        reduce_large(ax.to_bits())
    } else {
        return (f32::NAN, f32::NAN);
    };
    let (s, c) = (sin_kernel(r), cos_kernel(r));
    let (sin_ax, cos_ax) = match n & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    // sin is odd (this also keeps sin(-0) = -0), cos even.
    (
        if x.is_sign_negative() {
            -sin_ax
        } else {
            sin_ax
        },
        cos_ax,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::sin_cos;

    /// Absolute error accepted whatever the ulp (a result next to a zero of
    /// `sin` or `cos` away from 0, where the ulp is tiny).
    const ABS_FLOOR: f64 = 1e-11;

    /// Error in units of the last place of the `f32` nearest to `exact`,
    /// or 0 if within [`ABS_FLOOR`].
    fn ulps(got: f32, exact: f64) -> f64 {
        let err = (f64::from(got) - exact).abs();
        if err <= ABS_FLOOR {
            return 0.0;
        }
        let e = exact as f32;
        let ulp = f64::from(f32::from_bits(e.abs().to_bits() + 1) - e.abs());
        err / ulp
    }

    fn check(x: f32) -> f64 {
        let (s, c) = sin_cos(x);
        let xd = f64::from(x);
        ulps(s, xd.sin()).max(ulps(c, xd.cos()))
    }

    /// The worst error over `xs` (and their negatives), with where it is.
    fn worst(xs: impl Iterator<Item = f32>) -> (f64, f32) {
        let mut w = (0.0, 0.0);
        for x in xs.filter(|x| x.is_finite()) {
            for v in [x, -x] {
                let u = check(v);
                if u > w.0 {
                    w = (u, v);
                }
            }
        }
        w
    }

    #[test]
    fn within_1_5_ulp_where_the_controller_works() {
        // dense near 0 and over the first periods (the FWNN's arguments)
        let near = worst((0..200_000).map(|k| k as f32 * 1e-4));
        // the Cody-Waite range and across its limit
        let mid = worst(
            (0..100_000)
                .map(|k| k as f32 * 0.0823)
                .chain((-2000..2000).map(|k| 8192.0 + k as f32 * 0.001_953_125)),
        );
        for (name, (u, x)) in [("|x| < 20", near), ("|x| <= 8232", mid)] {
            assert!(u <= 1.5, "{name}: {u} ulp at x = {x:e}");
        }
    }

    #[test]
    fn within_2_ulp_for_large_arguments() {
        // every exponent, pseudo-random significands (xorshift32)
        let mut state: u32 = 0x1234_5678;
        let xs = core::iter::from_fn(|| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            Some(f32::from_bits(state & 0x7fff_ffff))
        })
        .take(300_000)
        .chain([f32::MAX, f32::MIN_POSITIVE, 1e-40]);
        let (u, x) = worst(xs);
        assert!(u <= 2.0, "{u} ulp at x = {x:e}");
    }

    #[test]
    fn special_values() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert!(sin_cos(-0.0).0.is_sign_negative());
        for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan());
        }
        for x in [1e-3f32, 0.3, 2.0, 1e4, 1e20, f32::MAX] {
            let (s, c) = sin_cos(x);
            assert!((s * s + c * c - 1.0).abs() < 1e-6, "{x}");
        }
    }
}
