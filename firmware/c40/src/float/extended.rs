//! The 40-bit extended-precision format of registers R0–R11, and the internal helpers
//! every operation shares (expanding a mantissa field, normalising, range checks).
//!
//! # The format (facts §5.1)
//! Bits 39–32 hold the exponent `e` (8-bit two's complement), bit 31 the sign `s` and
//! bits 30–0 the fraction `f`. The value is `01.f × 2^e` for `s = 0` and `10.f × 2^e`,
//! i.e. `(−2 + f) × 2^e`, for `s = 1`: a two's-complement mantissa whose implied bit is
//! the complement of the sign. Any value whose exponent is −128 is zero, whatever its
//! mantissa bits (facts §5.1, "MAME treats any value whose exponent is −128 as zero";
//! UG3 defines zero by `e = −128`).
//!
//! # The working form
//! To compute, a mantissa field is *expanded* (facts §5.3, "Representation") into a
//! signed 64-bit integer `m` with 31 fraction bits and the implied bit restored:
//! `m ∈ [2^31, 2^32)` for positive values and `m ∈ [−2^32, −2^31)` for negative ones,
//! and the value is `m × 2^(e − 31)`. A result is *normalised* back into that range and
//! *packed* by dropping the implied bit again.

use core::fmt;

/// A 40-bit extended-precision value: exponent in bits 39–32, sign in bit 31, fraction
/// in bits 30–0 (`c40-facts.md` §5.1, thesis Figure 7).
///
/// # Equality and order
/// `==` (and `Hash`) compare the 40 register bits: two encodings of zero (exponent −128
/// with different mantissa bits) are different register contents, which is what the
/// register file and a debugger need. `<`, `>`, `partial_cmp` follow the C40's CMPF
/// (see [`F40::cmpf_flags`]): every zero compares equal to every other zero.
///
/// # Storage
/// The fields are kept in the form the arithmetic works in, not as the register packs
/// them: the mantissa field with bit 31 inverted (the working mantissa's low word, so a
/// result packs by truncation) and the exponent sign-extended to a word. Both are
/// one-to-one with the register fields, which [`F40::man`], [`F40::exp`] and
/// [`F40::to_bits`] return; this only shortens a dependent chain of operations by the
/// unpacking and repacking between them.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct F40 {
    /// The low 32 bits of the working mantissa (see `expand`): the mantissa field with
    /// bit 31 inverted, so that packing a result is a truncation.
    low: u32,
    /// The exponent field, sign-extended (always in −128..=127): kept as a full word so
    /// that exponent arithmetic needs no byte extensions.
    exp: i32,
}

/// Exponent field value that means zero.
pub(crate) const ZERO_EXP: i8 = -128;

impl F40 {
    /// Zero: exponent −128 (the canonical zero has a zero mantissa field).
    pub const ZERO: F40 = F40::from_parts(ZERO_EXP, 0);
    /// 1.0 (exponent 0, mantissa field 0).
    pub const ONE: F40 = F40::from_parts(0, 0);
    /// −1.0 (exponent −1, mantissa field 0x8000_0000: `−2 × 2^−1`).
    pub const MINUS_ONE: F40 = F40::from_parts(-1, 0x8000_0000);
    /// The most positive value, `(2 − 2^−31) × 2^127`: where positive overflow saturates.
    pub const MAX: F40 = F40::from_parts(127, 0x7FFF_FFFF);
    /// The most negative value, `−2^128`: where negative overflow saturates.
    pub const MIN: F40 = F40::from_parts(127, 0x8000_0000);
    /// The least positive value, `2^−127`.
    pub const MIN_POSITIVE: F40 = F40::from_parts(-127, 0);
    /// The least negative value (closest to zero), `(−1 − 2^−31) × 2^−127`.
    pub const MAX_NEGATIVE: F40 = F40::from_parts(-127, 0xFFFF_FFFF);

    /// Builds a value from its exponent and its 32-bit mantissa field (sign and fraction).
    #[inline]
    pub const fn from_parts(exp: i8, man: u32) -> F40 {
        F40 {
            low: man ^ 0x8000_0000,
            exp: exp as i32,
        }
    }
    /// The exponent field.
    #[inline]
    pub const fn exp(self) -> i8 {
        self.exp as i8
    }
    /// The 32-bit mantissa field (sign in bit 31, fraction in bits 30–0).
    #[inline]
    pub const fn man(self) -> u32 {
        self.low ^ 0x8000_0000
    }
    /// The 40 register bits: exponent in bits 39–32, mantissa field in bits 31–0.
    #[inline]
    pub const fn to_bits(self) -> u64 {
        ((self.exp as u8 as u64) << 32) | self.man() as u64
    }
    /// A value from its 40 register bits (bits 63–40 of `bits` are ignored).
    #[inline]
    pub const fn from_bits(bits: u64) -> F40 {
        F40::from_parts((bits >> 32) as u8 as i8, bits as u32)
    }
    /// Whether the value is zero (exponent −128, any mantissa).
    #[inline]
    pub const fn is_zero(self) -> bool {
        self.exp == ZERO_EXP as i32
    }
    /// Whether the value is below zero (sign bit set and not zero).
    #[inline]
    pub const fn is_negative(self) -> bool {
        !self.is_zero() && self.low & 0x8000_0000 == 0
    }
    /// The value with every zero replaced by the canonical [`F40::ZERO`].
    #[inline]
    pub const fn canonical(self) -> F40 {
        if self.is_zero() {
            F40::ZERO
        } else {
            self
        }
    }

    /// The exact value as an `f64`. Every extended value is an `f64` value: the mantissa
    /// has 33 significant bits at most and `2^−159 ≤ |x| < 2^129` lies in the normal
    /// `f64` range.
    #[inline]
    pub const fn to_f64(self) -> f64 {
        if self.is_zero() {
            return 0.0;
        }
        // m × 2^(e − 31); e − 31 ∈ [−158, 96], so the power of two is a normal f64.
        expand(self.low) as f64 * pow2(self.exp - 31)
    }

    /// The extended value nearest to `x` (ties to an even mantissa), with saturation:
    /// beyond the range, `MAX` or `MIN`; `±∞` likewise; NaN saturates by its sign bit (as
    /// FRIEEE does, facts §5.4); `±0` gives [`F40::ZERO`]. Below the least magnitude the
    /// result is the nearer of zero and the least value of that sign (ties to zero).
    #[inline(always)]
    pub const fn from_f64(x: f64) -> F40 {
        from_f64_rounded(x, 31)
    }

    /// The single-precision value nearest to `x` (the fraction rounded to 23 bits, ties
    /// to even; same saturation rules as [`F40::from_f64`]) as an extended value with the
    /// low 8 mantissa bits zero. This is what the TI C compiler puts in the constant
    /// pool for a `float` or `double` literal (TI C for the C4x makes both 32-bit).
    #[inline(always)]
    pub const fn from_f64_single(x: f64) -> F40 {
        from_f64_rounded(x, 23)
    }
}

/// `2^k` for `k ∈ [−1022, 1023]`, exactly.
#[inline(always)]
pub(crate) const fn pow2(k: i32) -> f64 {
    f64::from_bits(((1023 + k) as u64) << 52)
}

/// The working mantissa from its low 32 bits (the stored form, [`F40`]'s `low`): a
/// signed integer with 31 fraction bits and the implied bit restored, in `[2^31, 2^32)`
/// for a positive value and `[−2^32, −2^31)` for a negative one. Facts §5.3 expand the
/// mantissa field by sign-extending it and inverting bit 31; the stored form has bit 31
/// inverted already, and bit 32 (the sign) is the inverse of its bit 31, so the same
/// value is a sign extension of the stored word with bits 63–32 inverted.
#[inline(always)]
pub(crate) const fn expand(low: u32) -> i64 {
    (low as i32 as i64) ^ !0xFFFF_FFFF
}

/// Normalises a non-zero working mantissa `s` (value `s × 2^(e − 31)`) into
/// `[2^31, 2^32)` or `[−2^32, −2^31)`, shifting left (exact) or right (arithmetic shift:
/// truncation toward −∞, facts §5.2) and adjusting the exponent. `s` must not be zero.
#[inline(always)]
pub(crate) const fn normalize(s: i64, e: i32) -> (i64, i32) {
    // Count the leading bits equal to the sign bit; a normalised value has exactly 32
    // (the 33-bit two's-complement mantissa sits in bits 32–0).
    let lz = (s ^ (s >> 63)).leading_zeros() as i32;
    let k = lz - 32; // > 0: shift left; < 0: shift right. k ∈ [−31, 32].
    let m = if k >= 0 { s << k } else { s >> -k };
    (m, e - k)
}

/// Flag bits of a range check: overflow (V and the latched LV) or underflow (UF and
/// the latched LUF). These are the `St` masks (facts §4.2).
pub(crate) const OVERFLOW: u32 = crate::regs::St::V | crate::regs::St::LV;
pub(crate) const UNDERFLOW: u32 = crate::regs::St::UF | crate::regs::St::LUF;

/// Packs a normalised working mantissa `m` at exponent `e`, applying the C40's range
/// rules (facts §5.2, §5.3 ADDF step 5): `e > 127` saturates to [`F40::MAX`] or
/// [`F40::MIN`] by sign and reports overflow; `e ≤ −128` gives zero and reports
/// underflow. Returns the value and the range flags (0, [`OVERFLOW`] or [`UNDERFLOW`]).
#[inline(always)]
pub(crate) const fn pack(m: i64, e: i32) -> (F40, u32) {
    // One compare for the common case: e ∈ [−127, 127] ⇔ (e + 127) as u32 ≤ 254.
    if ((e + 127) as u32) <= 254 {
        (
            F40 {
                low: m as u32,
                exp: e,
            },
            0,
        )
    } else if e > 127 {
        (if m < 0 { F40::MIN } else { F40::MAX }, OVERFLOW)
    } else {
        (F40::ZERO, UNDERFLOW)
    }
}

/// Normalise and pack a working mantissa; zero gives zero with no flags.
#[inline(always)]
pub(crate) const fn make(s: i64, e: i32) -> (F40, u32) {
    if s == 0 {
        return (F40::ZERO, 0);
    }
    let (m, e) = normalize(s, e);
    pack(m, e)
}

/// Normalise and pack a sum or difference of two aligned working mantissas (ADDF and
/// SUBF, facts §5.3 step 4); zero gives zero with no flags.
///
/// `s ∈ [−2^33, 2^33)`, so at most one right shift is needed. With `i` the position of
/// the highest bit that differs from the sign, the normalised mantissa is
/// `s × 2^(31 − i)`; for `i ≥ 1` that is `(s << 30) >> (i − 1)`: the left shift is exact
/// (`|s << 30| ≤ 2^63`) and the arithmetic right shift truncates toward −∞, exactly as
/// the hardware's one-bit right shift does. `i − 1` is the bit index of
/// `x1 = (s ^ sign) >> 1`, which is zero only for the four sums −2, −1, 0 and 1; those
/// take the general path. One bit scan and one variable shift keep ADDF's latency (and
/// a dependent chain of them) short.
#[inline(always)]
pub(crate) const fn make_sum(s: i64, e: i32) -> (F40, u32) {
    let x1 = (s >> 1) ^ (s >> 63);
    if x1 == 0 {
        return make(s, e);
    }
    // 63 − lz written as a xor, which x86 folds into BSR (the bit index itself).
    let j = (x1.leading_zeros() ^ 63) as i32; // i − 1 ∈ [0, 31]
    pack((s << 30) >> j, e + j - 30)
}

/// The working mantissa and exponent of a non-zero value.
#[inline(always)]
pub(crate) const fn parts(x: F40) -> (i64, i32) {
    (expand(x.low), x.exp)
}

/// Nearest value with `frac_bits` fraction bits (23 or 31), ties to even. Always
/// inlined: firmware converts mostly literal constants (`S::from_f64(1e-4)`), which then
/// fold at compile time instead of being converted on every call.
#[inline(always)]
const fn from_f64_rounded(x: f64, frac_bits: u32) -> F40 {
    let bits = x.to_bits();
    let neg = bits >> 63 != 0;
    let biased = ((bits >> 52) & 0x7FF) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    if biased == 0x7FF {
        // ±∞ and NaN saturate by the sign bit.
        return if neg { F40::MIN } else { F40::MAX };
    }
    if biased == 0 && frac == 0 {
        return F40::ZERO;
    }
    // |x| = M × 2^(k − 52) with M < 2^53 (subnormals have M < 2^52; normalise them).
    let (mut mag, mut k) = if biased == 0 {
        (frac, -1022)
    } else {
        (frac | (1 << 52), biased - 1023)
    };
    let lead = 63 - mag.leading_zeros() as i32; // position of the leading one
    if lead < 52 {
        mag <<= 52 - lead;
        k -= 52 - lead;
    }
    // Signed mantissa with 52 fraction bits at exponent k: X ∈ ±[2^52, 2^53).
    let xs = if neg { -(mag as i64) } else { mag as i64 };
    // Round to `frac_bits` fraction bits (a grid of 2^(52 − frac_bits) units), ties to
    // even, using floor division so that negative values round on the same grid.
    let drop = 52 - frac_bits;
    let unit = 1i64 << drop;
    let q = xs >> drop;
    let rem = xs & (unit - 1);
    let half = unit >> 1;
    let q = if rem > half || (rem == half && q & 1 != 0) {
        q + 1
    } else {
        q
    };
    // q × 2^(k − frac_bits); bring it to 31 fraction bits and normalise (a carry to
    // 2.0, or a negative mantissa of exactly −1.0, moves the exponent by one, exactly).
    let s = q << (31 - frac_bits);
    let (m, e) = normalize(s, k);
    if e <= -128 {
        // Below the least magnitude of this sign: the nearer of zero and that value
        // (compared at double the scale to keep the midpoint an integer; ties to zero).
        let least = if neg {
            // (−1 − 2^−frac_bits) × 2^−127: all fraction bits of the format set.
            F40::from_parts(-127, u32::MAX << (31 - frac_bits))
        } else {
            F40::MIN_POSITIVE
        };
        return if x.abs() > least.to_f64().abs() * 0.5 {
            least
        } else {
            F40::ZERO
        };
    }
    pack(m, e).0
}

impl fmt::Debug for F40 {
    /// `F40(0xEE_MMMMMMMM = value)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "F40({:#04x}_{:08x} = {:e})",
            self.exp as u8,
            self.man(),
            self.to_f64()
        )
    }
}

impl Default for F40 {
    /// Zero.
    fn default() -> F40 {
        F40::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expand_restores_the_implied_bit() {
        // The argument is the stored form, the mantissa field with bit 31 inverted.
        let x = |man: u32| expand(man ^ 0x8000_0000);
        assert_eq!(x(0), 1 << 31); // 1.0
        assert_eq!(x(0x8000_0000), -(1i64 << 32)); // −2.0
        assert_eq!(x(0x4000_0000), 3 << 30); // 1.5
        assert_eq!(x(0xC000_0000), -(3i64 << 30)); // −1.5
        for man in [0u32, 1, 0x7FFF_FFFF, 0x8000_0000, 0x8000_0001, 0xFFFF_FFFF] {
            let m = x(man);
            assert_eq!(m as u32 ^ 0x8000_0000, man, "{man:#x}");
            assert!((1i64 << 31..1 << 32).contains(&m) || (-(1i64 << 32)..-(1 << 31)).contains(&m));
        }
    }

    #[test]
    fn normalize_handles_both_directions() {
        assert_eq!(normalize(1, 31), (1 << 31, 0));
        assert_eq!(normalize(-1, 31), (-(1i64 << 32), -1));
        assert_eq!(normalize(1 << 32, 0), (1 << 31, 1));
        assert_eq!(normalize(-(1i64 << 31), 0), (-(1i64 << 32), -1));
        assert_eq!(normalize(-(3i64 << 32), 0), (-(3i64 << 30), 2));
        for s in [
            1i64,
            -1,
            2,
            -2,
            1 << 31,
            -(1 << 31),
            (1 << 32) - 1,
            1 << 32,
            -(1 << 32),
            (1 << 33) - 1,
            -(1 << 33),
            12345,
            -98765,
        ] {
            assert_eq!(make_sum(s, 7), make(s, 7), "{s}");
        }
        // Every bit position of both signs, and its neighbours, at the edges of the range.
        for b in 0..34 {
            for s in [1i64 << b, -(1i64 << b)] {
                for d in -2..=2 {
                    let s = (s + d).clamp(-(1 << 33), (1 << 33) - 1);
                    for e in [-128, -127, -1, 0, 1, 126, 127] {
                        assert_eq!(make_sum(s, e), make(s, e), "{s} {e}");
                    }
                }
            }
        }
        // Pseudo-random sums over the whole range (a 64-bit LCG; the top 34 bits).
        let mut g = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..200_000 {
            g = g
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let s = (g as i64) >> 30;
            let e = ((g >> 8) as u8 as i8) as i32;
            assert_eq!(make_sum(s, e), make(s, e), "{s} {e}");
        }
    }

    #[test]
    fn from_f64_rounds_to_nearest_and_saturates() {
        assert_eq!(F40::from_f64(1.0), F40::ONE);
        assert_eq!(F40::from_f64(-1.0), F40::MINUS_ONE);
        assert_eq!(F40::from_f64(1e300), F40::MAX);
        assert_eq!(F40::from_f64(-1e300), F40::MIN);
        assert_eq!(F40::from_f64(f64::NAN), F40::MAX);
        assert_eq!(F40::from_f64(-f64::NAN), F40::MIN);
        assert_eq!(F40::from_f64(-0.0), F40::ZERO);
        assert_eq!(F40::from_f64(1e-300), F40::ZERO);
        assert_eq!(F40::from_f64(-(2f64.powi(128))), F40::MIN);
        // 1 + 2^−32 is a tie between 1 and 1 + 2^−31: even mantissa (1.0).
        assert_eq!(F40::from_f64(1.0 + 2f64.powi(-32)), F40::ONE);
        assert_eq!(
            F40::from_f64(1.0 + 3.0 * 2f64.powi(-32)),
            F40::from_parts(0, 2)
        );
        // Below the least magnitude: the nearer of zero and the least value.
        assert_eq!(F40::from_f64(0.75 * 2f64.powi(-127)), F40::MIN_POSITIVE);
        assert_eq!(F40::from_f64(0.25 * 2f64.powi(-127)), F40::ZERO);
        assert_eq!(F40::from_f64(-(2f64.powi(-127))), F40::MAX_NEGATIVE);
    }

    #[test]
    fn conversions_are_const() {
        const TENTH: F40 = F40::from_f64_single(0.1);
        const TENTH_X: F40 = F40::from_f64(0.1);
        const BACK: f64 = TENTH.to_f64();
        assert_eq!(TENTH.to_single(), 0xFC4C_CCCD);
        assert_eq!(BACK, 0.1f32 as f64);
        assert_eq!(TENTH_X, F40::from_f64(core::hint::black_box(0.1)));
        assert_eq!(TENTH_X.man(), 0x4CCC_CCCD);
    }

    #[test]
    fn to_f64_is_exact_at_the_extremes() {
        assert_eq!(F40::MAX.to_f64(), (2.0 - 2f64.powi(-31)) * 2f64.powi(127));
        assert_eq!(F40::MIN.to_f64(), -(2f64.powi(128)));
        assert_eq!(F40::MIN_POSITIVE.to_f64(), 2f64.powi(-127));
        assert_eq!(
            F40::MAX_NEGATIVE.to_f64(),
            -(1.0 + 2f64.powi(-31)) * 2f64.powi(-127)
        );
        assert_eq!(F40::from_parts(-128, 0x1234_5678).to_f64(), 0.0);
    }
}
