//! The C40 floating-point formats and arithmetic, bit-exact (C4x User's Guide, "Data
//! formats" and "Floating-point operations"; `c40-facts.md` §5; `docs/number-formats.md`).
//!
//! Three formats share one idea: the value is `01.f × 2^e` for sign 0 and `10.f × 2^e`
//! for sign 1 (a two's-complement mantissa with an implied bit), and zero is the most
//! negative exponent, −128 (−8 in the short format).
//!
//! | format | where | type / functions |
//! |---|---|---|
//! | 40-bit extended | registers R0–R11 | [`F40`] |
//! | 32-bit single | memory words | [`F40::from_single`] (LDF), [`F40::to_single`] (STF) |
//! | 16-bit short | immediates | [`F40::from_short`], [`F40::to_short`] |
//! | IEEE-754 single | FRIEEE / TOIEEE | [`F40::frieee`], [`F40::toieee`] |
//!
//! # Two APIs for every operation
//! * Flag-free, the fast path the [`Scalar`](crate::scalar::Scalar) impl and the
//!   operators use: `a + b`, `a * b`, [`F40::addf`], [`F40::mpyf`], [`F40::rnd`],
//!   [`F40::fix`], …
//! * Flag-returning, for the emulator's instruction semantics: [`F40::addf_flags`],
//!   [`F40::mpyf_flags`], [`F40::rnd_flags`], … return the result and the [`Flags`] the
//!   instruction sets. Both are one implementation, so they cannot disagree.
//!
//! # The sub-modules
//! * `extended`: the [`F40`] type, its constants, exact `f64` conversions.
//! * `formats`: single, short and IEEE conversions.
//! * `arith`: ADDF, SUBF, MPYF, NEGF, ABSF, CMPF, NORM, RND, FIX, FLOAT.
//! * `nr`: RCPF and RSQRF seeds; reciprocal, division and square root by
//!   Newton–Raphson, with their C40 instruction sequences and cycle counts.
//! * `scalar_impl`: [`Scalar`](crate::scalar::Scalar) for [`F40`], the operator traits
//!   and CMPF ordering.

mod arith;
mod extended;
mod formats;
mod nr;
mod scalar_impl;

pub use extended::F40;

use crate::regs::St;

/// The condition flags one floating-point instruction produces.
///
/// `set` holds the flags that are set after the instruction (`St` masks, facts §4.2);
/// `affected` the non-latched flags the instruction writes (they are cleared first).
/// LV and LUF are latched: an instruction can set them but never clears them, so they
/// never appear in `affected`. C (carry) is never affected by a float instruction
/// (facts §5.2).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, Default)]
pub struct Flags {
    set: u32,
    affected: u32,
}

impl Flags {
    /// The flags ordinary float instructions write (ADDF, SUBF, MPYF, NEGF, ABSF, CMPF,
    /// NORM, FLOAT, FIX, RCPF, RSQRF, FRIEEE, TOIEEE, LDF): N, Z, V, UF (facts §5.2).
    pub const FLOAT_AFFECTED: u32 = St::N | St::Z | St::V | St::UF;
    /// The flags RND writes: N, V, UF. Z is unaffected (C3x User's Guide via facts
    /// §5.2; see `docs/number-formats.md`).
    pub const RND_AFFECTED: u32 = St::N | St::V | St::UF;

    /// Flags with the given set bits and affected mask. Set bits outside
    /// `affected | LV | LUF` are dropped.
    #[inline]
    pub const fn new(set: u32, affected: u32) -> Flags {
        let affected = affected & (St::N | St::Z | St::V | St::UF);
        Flags {
            set: set & (affected | St::LV | St::LUF),
            affected,
        }
    }
    /// The flags of an ordinary float instruction whose result is `r`: N from the sign,
    /// Z for zero, plus `range` (0, V|LV or UF|LUF).
    #[inline(always)]
    pub(crate) const fn of(r: F40, range: u32) -> Flags {
        let n = if r.is_negative() { St::N } else { 0 };
        let z = if r.is_zero() { St::Z } else { 0 };
        Flags {
            set: n | z | range,
            affected: Self::FLOAT_AFFECTED,
        }
    }
    /// The `St` bits set after the instruction.
    #[inline]
    pub const fn bits(self) -> u32 {
        self.set
    }
    /// The non-latched `St` bits the instruction writes.
    #[inline]
    pub const fn affected(self) -> u32 {
        self.affected
    }
    /// Whether every flag in `mask` is set.
    #[inline]
    pub const fn has(self, mask: u32) -> bool {
        self.set & mask == mask
    }
    /// N: the result is negative.
    #[inline]
    pub const fn n(self) -> bool {
        self.has(St::N)
    }
    /// Z: the result is zero.
    #[inline]
    pub const fn z(self) -> bool {
        self.has(St::Z)
    }
    /// V: the result overflowed (and saturated).
    #[inline]
    pub const fn v(self) -> bool {
        self.has(St::V)
    }
    /// UF: the result underflowed (and became zero).
    #[inline]
    pub const fn uf(self) -> bool {
        self.has(St::UF)
    }
    /// The status register after the instruction: the affected flags replaced, LV and
    /// LUF OR-ed in (latched), every other bit kept.
    #[inline]
    pub const fn apply(self, st: St) -> St {
        St((st.0 & !self.affected) | self.set)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apply_replaces_affected_flags_and_latches_lv_luf() {
        let st = St(St::C | St::Z | St::V | St::LUF | St::GIE);
        let f = Flags::of(F40::MINUS_ONE, 0);
        let after = f.apply(st);
        assert_eq!(after.0, St::C | St::N | St::LUF | St::GIE);
        let ov = Flags::of(F40::MAX, extended_overflow());
        assert_eq!(ov.apply(St(0)).0, St::V | St::LV);
        // A later clean result clears V but not LV.
        assert_eq!(Flags::of(F40::ONE, 0).apply(ov.apply(St(0))).0, St::LV);
        // RND leaves Z alone.
        let r = Flags::new(St::N | St::Z, Flags::RND_AFFECTED);
        assert_eq!(r.apply(St(St::Z)).0, St::Z | St::N);
        assert!(!r.z());
    }

    fn extended_overflow() -> u32 {
        St::V | St::LV
    }
}
