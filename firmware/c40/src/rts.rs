//! A small compiler runtime-support library: the `math.h` functions the ray tracer
//! needs, generic over [`Scalar`] and built only from its operations, so that a
//! [`Metered`](crate::scalar::Metered) scalar charges every ADDF, MPYF, CMPF, FIX,
//! constant load and runtime division the function performs, as the TI C runtime's
//! routines would have cost on a C40.
//!
//! The algorithms are the textbook ones, written for this crate: Cody–Waite range
//! reduction with a two-part constant (the first part has 12 significant bits, so
//! `k × part` is exact in single precision for `|k| < 4096`), then a Taylor polynomial
//! of the reduced argument evaluated by Horner's rule. Constants go through
//! [`Scalar::from_f64`], so on the C40 they are single-precision constant-pool values.
//! Integer bookkeeping (the quadrant of `sin`, the bits of an exponent) is host integer
//! work and is not charged; firmware that wants it charged adds
//! [`Overhead::Bookkeeping`](crate::cost::Overhead::Bookkeeping).
//!
//! # Accuracy (measured against `f64`'s libm by `tests/rts.rs`, 20 000 points each)
//!
//! Measured maxima, with the bound each test asserts in parentheses.
//!
//! | function | domain | `F40` | `f32` | `f64` |
//! |---|---|---|---|---|
//! | `sin`, `cos` (abs.) | \|x\| ≤ 100 | 1.4e−9 (5e−9) | 7.7e−8 (3e−7) | 1.8e−9 (5e−9) |
//! | `tan` (rel.) | \|x\| ≤ 1.5 | 6.0e−8 (3e−7) | 1.6e−7 (1e−6) | 2.6e−9 (1e−8) |
//! | `exp` (rel.) | \|x\| ≤ 80 | 8.2e−10 (5e−9) | 8.7e−8 (5e−7) | 2.7e−10 (1e−9) |
//! | `ln` (abs.) | 1e−3 ≤ x ≤ 1e3 | 1.7e−8 (1e−7) | 3.1e−7 (1e−6) | 7.1e−10 (5e−9) |
//! | `ln` (rel., \|x − 1\| ≥ ½) | 1e−30 ≤ x ≤ 1e30 | 3.0e−8 (1e−7) | 9.7e−8 (3e−7) | — |
//! | `pow` (rel.) | 1e−3 ≤ x ≤ 1, 0 < y ≤ 20, result ≥ 1e−30 | 3.0e−7 (1e−6) | 5.6e−6 (1e−5) | 1.4e−8 (5e−8) |
//! | `floor` | \|x\| < 2^31 | exact | exact | exact |
//!
//! `F40` beats `f32` because its registers carry 31 fraction bits; only the constants
//! are single precision. The `f64` column is the polynomials' truncation error: these
//! are single-precision routines (TI C's `double` is 32-bit), not an `f64` libm.
//!
//! # Cost
//! C40 cycles per call with the costs of [`crate::cost::op`] (constant loads, ADDF,
//! MPYF, CMPF, FIX, FLOAT, the runtime division), measured through
//! [`Metered`](crate::scalar::Metered) by `tests/rts.rs`: `sin` 26–29, `cos` 27, `tan`
//! 60, `exp` 43–49, `ln` 76–82, `pow` 115 (`pow(0.9, 3.08)`), `floor` 5.

use crate::scalar::Scalar;

/// `π/2` in two parts: 12 significant bits, and the remainder.
const PIO2_1: f64 = 1.570_800_781_25;
const PIO2_2: f64 = -4.454_455_103_442_001e-6;
const TWO_OVER_PI: f64 = core::f64::consts::FRAC_2_PI;
/// `ln 2` in two parts: 12 significant bits, and the remainder.
const LN2_1: f64 = 0.693_115_234_375;
const LN2_2: f64 = 3.194_618_494_528_623e-5;
const LOG2_E: f64 = core::f64::consts::LOG2_E;
const SQRT_2: f64 = core::f64::consts::SQRT_2;
/// What `ln` returns for `x ≤ 0` and `pow` for `0^y` with `y < 0`: ∓ the single
/// maximum (the C runtime's `HUGE_VAL` is the single maximum when `double` is 32-bit).
const HUGE: f64 = 3.402_823_466_385_288_6e38;

/// `2^p` exactly, for `|p| ≤ 1022` (`core` has no `f64::powi`).
#[inline(always)]
const fn pow2(p: i32) -> f64 {
    f64::from_bits(((1023 + p) as u64) << 52)
}

#[inline(always)]
fn c<S: Scalar>(x: f64) -> S {
    S::from_f64(x)
}

/// Horner's rule: `coeffs[0] + z·(coeffs[1] + z·(…))`.
#[inline(always)]
fn horner<S: Scalar>(z: S, coeffs: &[f64]) -> S {
    let n = coeffs.len();
    let mut p: S = c(coeffs[n - 1]);
    let mut i = n - 1;
    while i > 0 {
        i -= 1;
        p = p * z + c(coeffs[i]);
    }
    p
}

/// `floor(x)`: FIX then FLOAT. For `|x| ≥ 2^31` (where FIX would saturate) `x` itself
/// is returned: every `F40` and `f32` value there is an integer already (an `f64` may
/// not be; `f64` callers get `x`).
#[inline]
pub fn floor<S: Scalar>(x: S) -> S {
    if x.abs() < c(2_147_483_648.0) {
        S::from_i32(x.floor_to_i32())
    } else {
        x
    }
}

/// `x = k·π/2 + r`: returns `r` (|r| ≤ π/4 plus rounding) and `k mod 4`.
#[inline(always)]
fn reduce_pio2<S: Scalar>(x: S) -> (S, u32) {
    let k = (x * c(TWO_OVER_PI) + c(0.5)).floor_to_i32();
    let kf = S::from_i32(k);
    let r = (x - kf * c(PIO2_1)) - kf * c(PIO2_2);
    (r, (k & 3) as u32)
}

/// sin r for |r| ≤ π/4: r + r·z·(−1/3! + z/5! − z²/7! + z³/9!), z = r². Truncation
/// error below (π/4)^11/11! ≈ 1.8e−9.
#[inline(always)]
fn sin_poly<S: Scalar>(r: S, z: S) -> S {
    const S: [f64; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
    r + r * z * horner(z, &S)
}

/// cos r for |r| ≤ π/4: 1 − z/2! + z²/4! − … + z⁵/10!. Truncation error below
/// (π/4)^12/12! ≈ 1.1e−10.
#[inline(always)]
fn cos_poly<S: Scalar>(z: S) -> S {
    const C: [f64; 6] = [
        1.0,
        -0.5,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
    ];
    horner(z, &C)
}

/// `sin x` (radians). Accurate for |x| up to a few thousand; beyond 2^31·π/2 the
/// reduction saturates and the result is meaningless (but finite for `F40`).
pub fn sin<S: Scalar>(x: S) -> S {
    let (r, q) = reduce_pio2(x);
    let z = r * r;
    match q {
        0 => sin_poly(r, z),
        1 => cos_poly(z),
        2 => -sin_poly(r, z),
        _ => -cos_poly(z),
    }
}

/// `cos x` (radians), same accuracy and range as [`sin`].
pub fn cos<S: Scalar>(x: S) -> S {
    let (r, q) = reduce_pio2(x);
    let z = r * r;
    match q {
        0 => cos_poly(z),
        1 => -sin_poly(r, z),
        2 => -cos_poly(z),
        _ => sin_poly(r, z),
    }
}

/// `tan x` (radians): `sin r / cos r` or `−cos r / sin r` by quadrant, one runtime
/// division. Near the poles the result is as large as the division gives (saturating
/// for `F40`).
pub fn tan<S: Scalar>(x: S) -> S {
    let (r, q) = reduce_pio2(x);
    let z = r * r;
    let (s, co) = (sin_poly(r, z), cos_poly(z));
    if q & 1 == 0 {
        s / co
    } else {
        -(co / s)
    }
}

/// `2^k` by multiplying constants: `2^±64` while `|k| ≥ 64` (at most 17 times), then
/// the set bits of the rest. Saturates (`F40`), overflows to ∞ or underflows (IEEE)
/// naturally.
#[inline(always)]
fn scale2<S: Scalar>(mut y: S, k: i32) -> S {
    let neg = k < 0;
    let mut n = k.unsigned_abs();
    let step = |p: u32| -> S {
        c(if neg {
            pow2(-(p as i32))
        } else {
            pow2(p as i32)
        })
    };
    let mut guard = 0;
    while n >= 64 && guard < 17 {
        y *= step(64);
        n -= 64;
        guard += 1;
    }
    let mut bit = 32;
    while bit > 0 {
        if n & bit != 0 {
            y *= step(bit);
        }
        bit >>= 1;
    }
    y
}

/// `e^x`. `x` is clamped to the `f64` range [−745.2, 709.8] first; for `F40` and `f32`
/// results beyond their range saturate (`F40`: the maximum, or zero) or overflow.
pub fn exp<S: Scalar>(x: S) -> S {
    let x = x.max(c(-745.2)).min(c(709.8));
    let k = (x * c(LOG2_E) + c(0.5)).floor_to_i32();
    let kf = S::from_i32(k);
    let r = (x - kf * c(LN2_1)) - kf * c(LN2_2); // |r| ≤ ln2/2 + rounding
                                                 // e^r = Σ r^n/n!, n ≤ 8: truncation below 0.347^9/9! ≈ 2e−10.
    const E: [f64; 9] = [
        1.0,
        1.0,
        0.5,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40_320.0,
    ];
    scale2(horner(r, &E), k)
}

/// `ln x`. `x ≤ 0` (and NaN) gives −3.4028235e38, the C runtime's `−HUGE_VAL`.
///
/// `x = m·2^k` with `m ∈ [√½, √2]` is found by comparisons with powers of two (the
/// generic code cannot read the exponent field), then `ln m = 2·atanh(s)` with
/// `s = (m − 1)/(m + 1)`, `|s| ≤ 0.172`: `2s·(1 + s²/3 + s⁴/5 + s⁶/7 + s⁸/9)`
/// (truncation below 7e−10).
// `!(x > 0)` on purpose: a NaN (f64 scalars) takes the domain-error path too.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn ln<S: Scalar>(x: S) -> S {
    let zero = S::zero();
    if !(x > zero) {
        return c(-HUGE);
    }
    let mut m = x;
    let mut k = 0i32;
    // Down to m < 2: 2^64 steps (at most 16 for an f64), then 32, 16, …, 1.
    let mut guard = 0;
    while m >= c(pow2(64)) && guard < 16 {
        m *= c(pow2(-64));
        k += 64;
        guard += 1;
    }
    for p in [32, 16, 8, 4, 2, 1] {
        if m >= c(pow2(p)) {
            m *= c(pow2(-p));
            k += p;
        }
    }
    // Up to m ≥ 1: 2^64 steps while m < 2^−63 (at most 17 for an f64), then m < 2^(1−p)
    // → m·2^p for p = 32, …, 1 (each step keeps m ∈ [2^(1−p), 2)).
    let mut guard = 0;
    while m < c(pow2(-63)) && guard < 17 {
        m *= c(pow2(64));
        k -= 64;
        guard += 1;
    }
    for p in [32, 16, 8, 4, 2, 1] {
        if m < c(pow2(1 - p)) {
            m *= c(pow2(p));
            k -= p;
        }
    }
    // m ∈ [1, 2): centre it on 1.
    if m > c(SQRT_2) {
        m *= c(0.5);
        k += 1;
    }
    let one = S::one();
    let s = (m - one) / (m + one);
    let z = s * s;
    const L: [f64; 5] = [2.0, 2.0 / 3.0, 2.0 / 5.0, 2.0 / 7.0, 2.0 / 9.0];
    let lnm = s * horner(z, &L);
    if k == 0 {
        return lnm;
    }
    let kf = S::from_i32(k);
    kf * c(LN2_1) + (kf * c(LN2_2) + lnm)
}

/// `x^y` for `x ≥ 0`, as `e^(y·ln x)` (MTV's Phong highlight: `pow(R·L, shine)`).
/// `0^y` is 0 for `y > 0`, 1 for `y = 0` and 3.4028235e38 for `y < 0`; a negative `x`
/// gives 0 (a domain error in C; the ray tracer never passes one).
pub fn pow<S: Scalar>(x: S, y: S) -> S {
    let zero = S::zero();
    if x > zero {
        exp(y * ln(x))
    } else if x < zero || y > zero {
        zero
    } else if y < zero {
        c(HUGE)
    } else {
        S::one()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::F40;

    #[test]
    fn simple_values() {
        assert_eq!(sin(0.0f64), 0.0);
        assert_eq!(cos(0.0f64), 1.0);
        assert_eq!(exp(0.0f64), 1.0);
        assert_eq!(ln(1.0f64), 0.0);
        assert_eq!(floor(-1.5f64), -2.0);
        assert_eq!(floor(F40::from_f64(-1.5)).to_f64(), -2.0);
        assert_eq!(
            floor(F40::from_f64(3e9)).to_f64(),
            F40::from_f64(3e9).to_f64()
        );
        assert_eq!(pow(0.0f64, 2.0), 0.0);
        assert_eq!(pow(0.0f64, 0.0), 1.0);
        assert_eq!(pow(-1.0f64, 0.5), 0.0);
        assert_eq!(ln(0.0f64), -HUGE);
        assert_eq!(ln(F40::ZERO).to_f64(), -HUGE);
        assert!((pow(2.0f64, 10.0) - 1024.0).abs() < 1e-5);
    }
}
