//! ADDF, SUBF, MPYF, NEGF, ABSF, CMPF, NORM, RND, FIX and FLOAT with the C40's
//! semantics (facts §5.2, and the algorithms of §5.3, re-derived here from their
//! description; NORM follows the User's Guide reading of §5.3).
//!
//! Each operation has one `*_core` implementation returning the value and its range
//! flags; the flag-free method and the `*_flags` method both call it, so the fast path
//! and the instruction semantics cannot drift apart.
//!
//! Common rules (facts §5.2): no rounding anywhere — every bit that falls off the
//! 31-bit fraction is discarded, which on a two's-complement mantissa truncates toward
//! −∞; overflow saturates to [`F40::MAX`] or [`F40::MIN`] and sets V and LV; underflow
//! (a result exponent ≤ −128) gives zero and sets UF and LUF.

use super::extended::{make, make_sum, normalize, pack, parts, OVERFLOW, UNDERFLOW};
use super::{Flags, F40};
use crate::regs::St;

/// ADDF. A zero operand returns the other operand unchanged, bits included (facts §5.3
/// step 1). Exponents 32 or more apart return the larger-exponent operand unchanged
/// (step 2). Otherwise the smaller operand's mantissa is aligned by an arithmetic right
/// shift (truncation), the sum normalised (one right shift, truncating, or left shifts,
/// exact) and range-checked. An exact zero sum gives [`F40::ZERO`] **without** UF (the
/// hardware's behaviour is UNCONFIRMED; see `docs/number-formats.md`).
#[inline(always)]
fn add_core(a: F40, b: F40) -> (F40, u32) {
    if a.is_zero() {
        return (b, 0);
    }
    if b.is_zero() {
        return (a, 0);
    }
    let (ma, ea) = parts(a);
    let (mb, eb) = parts(b);
    // Align both operands to the larger exponent: one of the two shifts is 0, so there
    // is no operand swap (and no branch to mispredict on which one is larger).
    let e = if ea > eb { ea } else { eb };
    let (da, db) = (e - ea, e - eb);
    if da | db >= 32 {
        return (if da == 0 { a } else { b }, 0);
    }
    make_sum((ma >> da) + (mb >> db), e)
}

/// SUBF `a − b`. Like ADDF (facts §5.3): `b` zero returns `a` unchanged; `a` zero, or
/// `a`'s exponent 32 or more below `b`'s, returns NEGF(`b`); `b`'s exponent 32 or more
/// below returns `a`. The smaller-exponent operand is truncated by the alignment shift
/// *before* the subtraction, as the facts describe the algorithm, so when that operand
/// is the subtrahend the difference is rounded up, not down (the one C40 operation that
/// can round toward +∞). An exact zero difference does not set UF.
#[inline(always)]
fn sub_core(a: F40, b: F40) -> (F40, u32) {
    if b.is_zero() {
        return (a, 0);
    }
    if a.is_zero() {
        return neg_core(b);
    }
    let (ma, ea) = parts(a);
    let (mb, eb) = parts(b);
    let e = if ea > eb { ea } else { eb };
    let (da, db) = (e - ea, e - eb);
    if da | db >= 32 {
        return if da == 0 { (a, 0) } else { neg_core(b) };
    }
    make_sum((ma >> da) - (mb >> db), e)
}

/// MPYF: the C40 multiplies the full 32-bit mantissas (sign and 31 fraction bits, with
/// the implied bit: a 1.31 × 1.31 product; facts §5.2, GCC c4x.md) and truncates the
/// product to the 31-bit fraction of the normalised result (toward −∞). The C4x's
/// treatment of the low product bits is UNCONFIRMED; truncation is by analogy with the
/// C3x (facts §5.3). A zero operand gives [`F40::ZERO`].
#[inline(always)]
fn mul_core(a: F40, b: F40) -> (F40, u32) {
    if a.is_zero() || b.is_zero() {
        return (F40::ZERO, 0);
    }
    let (ma, ea) = parts(a);
    let (mb, eb) = parts(b);
    // |ma|, |mb| ∈ [2^31, 2^32]: the product has 62 fraction bits and |product| > 2^62
    // (or is 2^64 for −2 × −2), so p ∈ [2^31, 2^33] or [−2^33, −2^31) and only a right
    // shift of 0, 1 or 2 normalises it (facts §5.3 MPYF step 4). That shift is exactly
    // |p >> 32| with the sign folded away: t = p >> 32 ∈ {−2, −1, 0, 1, 2} and
    // t ^ (t >> 63) ∈ {1, 0, 0, 1, 2}. Truncating again on that shift composes with the
    // first truncation: the result is the exact product floored to the result's grid.
    // The product's bits 31 and up are the high half of (ma·2^31)·(mb·2^2), both
    // operands still in i64 (|ma·2^31| ≤ 2^63): one widening multiply, no 128-bit shift.
    let p = (((ma << 31) as i128 * (mb << 2) as i128) >> 64) as i64;
    let t = p >> 32;
    let k = (t ^ (t >> 63)) as u32;
    pack(p >> k, ea + eb + k as i32)
}

/// NEGF: the exact negation, re-normalised (facts §5.3): zero gives [`F40::ZERO`]; a
/// non-zero fraction negates the mantissa field (two's complement) at the same
/// exponent; `+1 × 2^e` becomes `−2 × 2^(e−1)` and `−2 × 2^e` becomes `+1 × 2^(e+1)`.
/// Two edges MAME does not flag are choices here: NEGF(−2^128) overflows and saturates
/// to [`F40::MAX`] with V and LV, and NEGF(2^−127) underflows to zero with UF and LUF
/// (−2^−127 is not representable).
#[inline(always)]
fn neg_core(x: F40) -> (F40, u32) {
    if x.is_zero() {
        return (F40::ZERO, 0);
    }
    let (m, e) = parts(x);
    if x.man() & 0x7FFF_FFFF != 0 {
        // The common case: the negated mantissa stays normalised.
        return (F40::from_parts(x.exp(), x.man().wrapping_neg()), 0);
    }
    let (m, e) = normalize(-m, e);
    pack(m, e)
}

/// NORM (User's Guide reading, facts §5.3): the operand is an unnormalised value whose
/// implied bit equals its sign bit, i.e. the mantissa field is a signed 1.31 number
/// `man as i32 / 2^31` at exponent `e`. NORM keeps that value and normalises it (the UG
/// example: `0x00001001` at exponent 0 becomes `0x00080000` at exponent −19). A zero
/// mantissa gives zero; a non-zero mantissa at exponent −128 (or any result exponent
/// ≤ −128) underflows to zero with UF and LUF.
#[inline(always)]
fn norm_core(x: F40) -> (F40, u32) {
    let s = x.man() as i32 as i64;
    if s == 0 {
        return (F40::ZERO, 0);
    }
    if x.is_zero() {
        return (F40::ZERO, UNDERFLOW);
    }
    make(s, x.exp() as i32)
}

/// The single-precision maximum `(2 − 2^−23) × 2^127`, where RND saturates.
const SINGLE_MAX: F40 = F40::from_single(0x7F7F_FFFF);

/// RND (facts §5.2): add half a single-precision LSB (0x80 in the 32-bit mantissa
/// field), clear the low 8 bits, renormalise. Positive overflow saturates to the single
/// maximum (mantissa 0x7FFFFF00, exponent 127) with V and LV. RND of zero gives zero and
/// sets UF (the documented quirk) and LUF. Returns (value, N/V/UF/LV/LUF bits).
#[inline(always)]
fn rnd_core(x: F40) -> (F40, u32) {
    if x.is_zero() {
        return (F40::ZERO, UNDERFLOW);
    }
    let (m, e) = parts(x);
    // |m| ≥ 2^31, so the rounded mantissa is non-zero.
    let (m, e) = normalize((m + 0x80) & !0xFF, e);
    if e > 127 {
        return (SINGLE_MAX, OVERFLOW); // only a positive value can carry out
    }
    pack(m, e)
}

/// FIX (facts §5.2, §5.3): floor to a 32-bit integer. Exponent ≥ 31 saturates to
/// `i32::MAX` or `i32::MIN` by sign with V and LV; a negative exponent gives 0 or −1
/// (floor). Zero (any encoding) gives 0.
#[inline(always)]
fn fix_core(x: F40) -> (i32, u32) {
    if x.is_zero() {
        return (0, 0);
    }
    let (m, e) = parts(x);
    if e >= 31 {
        return (if m < 0 { i32::MIN } else { i32::MAX }, OVERFLOW);
    }
    // e ≤ 30: shift ≥ 1 brings m into the i32 range; an arithmetic shift is floor.
    let sh = (31 - e).min(63);
    ((m >> sh) as i32, 0)
}

/// FLOAT (facts §5.3): exact, never overflows. 0 gives [`F40::ZERO`]; −1 gives mantissa
/// field 0x80000000 at exponent −1.
#[inline(always)]
fn float_core(i: i32) -> F40 {
    // The integer is a mantissa with 31 fraction bits at exponent 31.
    make(i as i64, 31).0
}

impl F40 {
    /// ADDF `self + b` (see the module notes and `add_core` for the exact rules).
    #[inline]
    pub fn addf(self, b: F40) -> F40 {
        add_core(self, b).0
    }
    /// ADDF with flags: N, Z; V and LV on overflow; UF and LUF on underflow.
    #[inline]
    pub fn addf_flags(self, b: F40) -> (F40, Flags) {
        let (r, f) = add_core(self, b);
        (r, Flags::of(r, f))
    }
    /// SUBF `self − b`.
    #[inline]
    pub fn subf(self, b: F40) -> F40 {
        sub_core(self, b).0
    }
    /// SUBF with flags.
    #[inline]
    pub fn subf_flags(self, b: F40) -> (F40, Flags) {
        let (r, f) = sub_core(self, b);
        (r, Flags::of(r, f))
    }
    /// MPYF `self × b`: 32-bit mantissas, truncated product.
    #[inline]
    pub fn mpyf(self, b: F40) -> F40 {
        mul_core(self, b).0
    }
    /// MPYF with flags.
    #[inline]
    pub fn mpyf_flags(self, b: F40) -> (F40, Flags) {
        let (r, f) = mul_core(self, b);
        (r, Flags::of(r, f))
    }
    /// NEGF `−self`.
    #[inline]
    pub fn negf(self) -> F40 {
        neg_core(self).0
    }
    /// NEGF with flags.
    #[inline]
    pub fn negf_flags(self) -> (F40, Flags) {
        let (r, f) = neg_core(self);
        (r, Flags::of(r, f))
    }
    /// ABSF `|self|`: NEGF of a negative value (so ABSF(−2^128) saturates to
    /// [`F40::MAX`] with V), the value itself otherwise, [`F40::ZERO`] for zero.
    #[inline]
    pub fn absf(self) -> F40 {
        self.absf_flags().0
    }
    /// ABSF with flags.
    #[inline]
    pub fn absf_flags(self) -> (F40, Flags) {
        let (r, f) = if self.is_negative() {
            neg_core(self)
        } else {
            (self.canonical(), 0)
        };
        (r, Flags::of(r, f))
    }
    /// CMPF `self − b`: the flags of SUBF without the result (compare instructions
    /// always set flags, facts §4.2). `self < b` ⇔ N; `self == b` ⇔ Z. A difference
    /// that underflows (both operands below about 2^−96 and closer than 2^−127) sets Z
    /// and UF, so such operands compare equal, as the flag rules say (UNCONFIRMED).
    #[inline]
    pub fn cmpf_flags(self, b: F40) -> Flags {
        let (r, f) = sub_core(self, b);
        Flags::of(r, f)
    }
    /// NORM (User's Guide reading; see `norm_core`).
    #[inline]
    pub fn norm(self) -> F40 {
        norm_core(self).0
    }
    /// NORM with flags: N, Z, UF and LUF on underflow (never V).
    #[inline]
    pub fn norm_flags(self) -> (F40, Flags) {
        let (r, f) = norm_core(self);
        (r, Flags::of(r, f))
    }
    /// RND: round to single-precision mantissa width (half-LSB up, then truncate).
    #[inline]
    pub fn rnd(self) -> F40 {
        rnd_core(self).0
    }
    /// RND with flags: N, V (LV), UF (LUF) — UF also for a zero operand. Z is not
    /// affected (C3x User's Guide via facts §5.2).
    #[inline]
    pub fn rnd_flags(self) -> (F40, Flags) {
        let (r, f) = rnd_core(self);
        let n = if r.is_negative() { St::N } else { 0 };
        (r, Flags::new(n | f, Flags::RND_AFFECTED))
    }
    /// FIX: floor to `i32`, saturating. The instruction writes only the low 32 bits of
    /// its destination register; the caller keeps the exponent field (facts §5.2).
    #[inline]
    pub fn fix(self) -> i32 {
        fix_core(self).0
    }
    /// FIX with flags: N and Z from the integer, V and LV on saturation, UF cleared.
    #[inline]
    pub fn fix_flags(self) -> (i32, Flags) {
        let (i, f) = fix_core(self);
        let n = if i < 0 { St::N } else { 0 };
        let z = if i == 0 { St::Z } else { 0 };
        (i, Flags::new(n | z | f, Flags::FLOAT_AFFECTED))
    }
    /// FLOAT: `i` as an extended value, exactly.
    #[inline]
    pub fn float(i: i32) -> F40 {
        float_core(i)
    }
    /// FLOAT with flags: N and Z (V and UF never set).
    #[inline]
    pub fn float_flags(i: i32) -> (F40, Flags) {
        let r = float_core(i);
        (r, Flags::of(r, 0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(x: f64) -> F40 {
        F40::from_f64(x)
    }

    #[test]
    fn small_sums_and_products_are_exact() {
        assert_eq!(f(1.5).addf(f(2.25)).to_f64(), 3.75);
        assert_eq!(f(1.5).subf(f(2.25)).to_f64(), -0.75);
        assert_eq!(f(-1.5).mpyf(f(2.25)).to_f64(), -3.375);
        assert_eq!(f(-2.0).mpyf(f(-2.0)).to_f64(), 4.0);
        assert_eq!(f(3.0).subf(f(3.0)), F40::ZERO);
        assert!(!f(3.0).subf_flags(f(3.0)).1.uf());
        assert!(!f(3.0).addf_flags(f(-3.0)).1.uf());
    }

    #[test]
    fn negf_special_cases() {
        assert_eq!(F40::ONE.negf(), F40::MINUS_ONE);
        assert_eq!(F40::MINUS_ONE.negf(), F40::ONE);
        assert_eq!(F40::ZERO.negf(), F40::ZERO);
        let (r, fl) = F40::MIN.negf_flags();
        assert_eq!(r, F40::MAX);
        assert!(fl.v() && fl.has(St::LV));
        let (r, fl) = F40::MIN_POSITIVE.negf_flags();
        assert_eq!(r, F40::ZERO);
        assert!(fl.uf() && fl.z());
        assert_eq!(f(1.25).negf().to_f64(), -1.25);
    }

    #[test]
    fn norm_user_guide_example() {
        let (r, fl) = F40::from_parts(0, 0x0000_1001).norm_flags();
        assert_eq!(r, F40::from_parts(-19, 0x0008_0000));
        assert!(!fl.n() && !fl.z() && !fl.uf());
        assert_eq!(F40::from_parts(5, 0).norm(), F40::ZERO);
        let (r, fl) = F40::from_parts(-128, 1).norm_flags();
        assert_eq!(r, F40::ZERO);
        assert!(fl.uf());
        // A negative unnormalised mantissa: 0xFFFF_F000 = −2^12 / 2^31 = −2^−19.
        assert_eq!(
            F40::from_parts(0, 0xFFFF_F000).norm().to_f64(),
            -(2f64.powi(-19))
        );
    }

    #[test]
    fn fix_and_float() {
        assert_eq!(f(-1.5).fix(), -2);
        assert_eq!(f(1.5).fix(), 1);
        assert_eq!(f(-0.25).fix(), -1);
        assert_eq!(f(0.25).fix(), 0);
        assert_eq!(
            f(-(2f64.powi(31))).fix_flags(),
            (i32::MIN, Flags::new(St::N, Flags::FLOAT_AFFECTED))
        );
        let (i, fl) = f(2f64.powi(31)).fix_flags();
        assert_eq!(i, i32::MAX);
        assert!(fl.v() && fl.has(St::LV));
        assert_eq!(F40::float(-1), F40::from_parts(-1, 0x8000_0000));
        assert_eq!(F40::float(0), F40::ZERO);
        assert!(F40::float_flags(0).1.z());
        assert_eq!(F40::float(i32::MIN).to_f64(), -(2f64.powi(31)));
        assert_eq!(F40::float(i32::MAX).to_f64(), i32::MAX as f64);
    }

    #[test]
    fn rnd_rounds_and_saturates() {
        let (r, fl) = F40::ZERO.rnd_flags();
        assert_eq!(r, F40::ZERO);
        assert!(fl.uf() && !fl.z());
        assert_eq!(F40::MAX.rnd_flags().0, SINGLE_MAX);
        assert!(F40::MAX.rnd_flags().1.v());
        // 1 + 2^−24 rounds up to 1 + 2^−23; 1 + 2^−25 rounds down.
        assert_eq!(F40::from_parts(0, 0x80).rnd(), F40::from_parts(0, 0x100));
        assert_eq!(F40::from_parts(0, 0x40).rnd(), F40::ONE);
        // A negative value just below −1 rounds up to −1 (renormalised).
        assert_eq!(F40::from_parts(0, 0xFFFF_FFC0).rnd(), F40::MINUS_ONE);
    }
}
