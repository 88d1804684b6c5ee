//! The 32-bit single format (memory), the 16-bit short format (immediates) and the
//! IEEE-754 single conversions FRIEEE / TOIEEE.

use super::extended::{OVERFLOW, UNDERFLOW};
use super::{Flags, F40};

impl F40 {
    /// LDF: a memory word in single format as an extended value (facts §5.1,
    /// "Register ↔ memory"). Exponent = bits 31–24, mantissa field = `word << 8` (the low
    /// 8 fraction bits are zero). Exact for every word, zeros included (a word with
    /// exponent byte 0x80 loads as a zero that keeps its mantissa bits).
    #[inline]
    pub const fn from_single(word: u32) -> F40 {
        F40::from_parts((word >> 24) as u8 as i8, word << 8)
    }

    /// STF: the single-format memory word of an extended value. The low 8 mantissa bits
    /// are **truncated**, not rounded (facts §5.1); on the two's-complement mantissa that
    /// is truncation toward −∞. Use [`F40::rnd`] first for rounding.
    #[inline]
    pub const fn to_single(self) -> u32 {
        ((self.exp() as u8 as u32) << 24) | (self.man() >> 8)
    }

    /// LDF with its condition flags: N and Z from the loaded value, V and UF cleared
    /// (facts §5.2, "Flags for float ops").
    #[inline]
    pub const fn from_single_flags(word: u32) -> (F40, Flags) {
        let x = F40::from_single(word);
        (x, Flags::of(x, 0))
    }

    /// A 16-bit short-format immediate as an extended value (facts §5.1): exponent =
    /// bits 15–12 sign-extended, the 12 sign and fraction bits become mantissa bits
    /// 31–20. Any short value with exponent −8 is zero and gives [`F40::ZERO`] (the
    /// canonical extended zero: its short fraction bits are not kept; a choice, see
    /// `docs/number-formats.md`).
    #[inline]
    pub const fn from_short(v: u16) -> F40 {
        let exp = (v as i16 >> 12) as i8;
        if exp == -8 {
            F40::ZERO
        } else {
            F40::from_parts(exp, (v as u32) << 20)
        }
    }

    /// The short-format encoding of the value, if it has one exactly (exponent in
    /// −7..=7 and at most 11 fraction bits); zero encodes as 0x8000.
    #[inline]
    pub const fn to_short(self) -> Option<u16> {
        if self.is_zero() {
            return Some(0x8000);
        }
        let e = self.exp();
        if e < -7 || e > 7 || self.man() & 0x000F_FFFF != 0 {
            return None;
        }
        Some((((e as u16) & 0xF) << 12) | (self.man() >> 20) as u16)
    }

    /// FRIEEE: an IEEE-754 single (given as its bits) in C40 format, with flags.
    ///
    /// Normal numbers convert exactly (facts §5.4): a positive `1.F × 2^(E−127)` gets
    /// exponent `E − 127` and fraction `F`; a negative one holds `−(1.F)` as `−2 + (1 −
    /// F)`: exponent `E − 128` and fraction 0 if `F = 0`, else exponent `E − 127` and the
    /// 23-bit two's complement of `F`. Special cases (C3x UG tables, facts §5.4; the C4x
    /// hardware's flags are UNCONFIRMED, the choices are in `docs/number-formats.md`):
    ///
    /// | IEEE | C40 | flags |
    /// |---|---|---|
    /// | ±0 | zero | Z |
    /// | denormal | zero | Z, UF, LUF |
    /// | +∞, NaN with sign 0 | [`F40::MAX`] | V, LV |
    /// | −∞, NaN with sign 1 | [`F40::MIN`] (−2^128) | N, V, LV |
    #[inline]
    pub const fn frieee_flags(bits: u32) -> (F40, Flags) {
        let neg = bits >> 31 != 0;
        let e = ((bits >> 23) & 0xFF) as i32;
        let f = bits & 0x7F_FFFF;
        let (x, range) = if e == 0xFF {
            (if neg { F40::MIN } else { F40::MAX }, OVERFLOW)
        } else if e == 0 {
            (F40::ZERO, if f == 0 { 0 } else { UNDERFLOW })
        } else if !neg {
            (F40::from_parts((e - 127) as i8, f << 8), 0)
        } else if f == 0 {
            (F40::from_parts((e - 128) as i8, 0x8000_0000), 0)
        } else {
            (
                F40::from_parts((e - 127) as i8, 0x8000_0000 | ((0x80_0000 - f) << 8)),
                0,
            )
        };
        (x, Flags::of(x, range))
    }

    /// FRIEEE without flags.
    #[inline]
    pub const fn frieee(bits: u32) -> F40 {
        F40::frieee_flags(bits).0
    }

    /// [`F40::frieee`] of an `f32`.
    #[inline]
    pub fn from_ieee(x: f32) -> F40 {
        F40::frieee(x.to_bits())
    }

    /// TOIEEE: the value as IEEE-754 single bits, with flags.
    ///
    /// The extended mantissa is first truncated to single precision, as STF does (the
    /// C4x's rounding here is UNCONFIRMED; truncation is the C40's rule everywhere
    /// else), and that single value converts exactly when IEEE can hold it. Special
    /// cases (C3x UG tables via facts §5.4; flags are choices, `docs/number-formats.md`):
    ///
    /// | C40 | IEEE | flags |
    /// |---|---|---|
    /// | zero (any encoding) | +0 | Z |
    /// | exponent −127 (below the IEEE normal range) | ±0, sign kept | Z, UF, LUF (N if negative) |
    /// | −2^128 (the most negative value, or a value that truncates to it) | −∞ | N, V, LV |
    ///
    /// N is set for a negative operand, Z when the result is ±0.
    #[inline]
    pub const fn toieee_flags(self) -> (u32, Flags) {
        use crate::regs::St;
        if self.is_zero() {
            return (0, Flags::new(St::Z, Flags::FLOAT_AFFECTED));
        }
        let w = self.to_single();
        let e = (w >> 24) as u8 as i8 as i32;
        let f = w & 0x7F_FFFF;
        let neg = w & 0x80_0000 != 0;
        let n = if neg { St::N } else { 0 };
        let sign = if neg { 0x8000_0000u32 } else { 0 };
        let (biased, frac) = if !neg {
            (e + 127, f)
        } else if f == 0 {
            (e + 128, 0) // −2 × 2^e = −1.0 × 2^(e+1)
        } else {
            (e + 127, 0x80_0000 - f) // |−2 + f| = 1 + (1 − f)
        };
        let (bits, range) = if biased <= 0 {
            (sign, St::Z | UNDERFLOW)
        } else if biased >= 0xFF {
            (sign | 0x7F80_0000, OVERFLOW)
        } else {
            (sign | (biased as u32) << 23 | frac, 0)
        };
        (bits, Flags::new(n | range, Flags::FLOAT_AFFECTED))
    }

    /// TOIEEE without flags.
    #[inline]
    pub const fn toieee(self) -> u32 {
        self.toieee_flags().0
    }

    /// [`F40::toieee`] as an `f32`.
    #[inline]
    pub fn to_ieee(self) -> f32 {
        f32::from_bits(self.toieee())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_immediates() {
        assert_eq!(F40::from_short(0x0000), F40::ONE);
        assert_eq!(F40::from_short(0x8000), F40::ZERO);
        assert_eq!(F40::from_short(0x8123), F40::ZERO);
        assert_eq!(F40::from_short(0x1000).to_f64(), 2.0);
        assert_eq!(F40::from_short(0xF000).to_f64(), 0.5);
        assert_eq!(F40::from_short(0x0400).to_f64(), 1.5);
        assert_eq!(F40::from_short(0xF800).to_f64(), -1.0);
        assert_eq!(
            F40::from_short(0x77FF).to_f64(),
            (2.0 - 2f64.powi(-11)) * 128.0
        );
        assert_eq!(F40::from_short(0x7800).to_f64(), -256.0);
        assert_eq!(F40::from_short(0x9000).to_f64(), 2f64.powi(-7));
        for v in 0..=u16::MAX {
            let x = F40::from_short(v);
            if v >> 12 != 8 {
                assert_eq!(x.to_short(), Some(v));
            } else {
                assert_eq!(x.to_short(), Some(0x8000));
            }
        }
        assert_eq!(F40::from_f64(0.1).to_short(), None);
        assert_eq!(F40::from_f64(512.0).to_short(), None);
    }

    #[test]
    fn ieee_special_cases() {
        assert_eq!(F40::from_ieee(0.0), F40::ZERO);
        assert_eq!(F40::from_ieee(-0.0), F40::ZERO);
        let (d, f) = F40::frieee_flags(1); // least denormal
        assert_eq!(d, F40::ZERO);
        assert!(f.uf() && f.z());
        let (p, f) = F40::frieee_flags(f32::INFINITY.to_bits());
        assert_eq!(p, F40::MAX);
        assert!(f.v() && !f.n());
        let (m, f) = F40::frieee_flags(f32::NEG_INFINITY.to_bits());
        assert_eq!(m, F40::MIN);
        assert!(f.v() && f.n());
        assert_eq!(F40::frieee(f32::NAN.to_bits()), F40::MAX);
        assert_eq!(F40::frieee((-f32::NAN).to_bits()), F40::MIN);
        assert_eq!(F40::ZERO.toieee(), 0);
        assert_eq!(F40::from_parts(-128, 0xFFFF_FFFF).toieee(), 0);
        let (b, f) = F40::MIN.toieee_flags();
        assert_eq!(b, f32::NEG_INFINITY.to_bits());
        assert!(f.v() && f.n());
        let (b, f) = F40::MIN_POSITIVE.toieee_flags();
        assert_eq!(b, 0);
        assert!(f.uf() && f.z());
        assert_eq!(F40::MAX_NEGATIVE.toieee(), 0x8000_0000);
        assert_eq!(F40::MAX.to_ieee(), f32::MAX);
        assert_eq!(F40::from_ieee(f32::MAX), F40::from_single(0x7F7F_FFFF));
        assert_eq!(
            F40::from_ieee(f32::MIN_POSITIVE).to_ieee(),
            f32::MIN_POSITIVE
        );
        assert_eq!(
            F40::from_ieee(-f32::MIN_POSITIVE).to_ieee(),
            -f32::MIN_POSITIVE
        );
        assert_eq!(F40::from_ieee(-1.0), F40::MINUS_ONE);
        assert_eq!(F40::from_ieee(-1.5), F40::from_single(0x00C0_0000));
    }
}
