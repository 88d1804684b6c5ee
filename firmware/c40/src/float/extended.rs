//! The 40-bit extended-precision format of registers R0–R11.

/// A 40-bit extended-precision value: exponent in bits 39–32, sign in bit 31, fraction in
/// bits 30–0 (`c40-facts.md` §5.1, thesis Figure 7).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub struct F40 {
    man: u32,
    exp: i8,
}

impl F40 {
    /// Zero: exponent −128 (the canonical zero has a zero mantissa field).
    pub const ZERO: F40 = F40 { man: 0, exp: -128 };

    /// Builds a value from its exponent and its 32-bit mantissa field (sign and fraction).
    #[inline]
    pub const fn from_parts(exp: i8, man: u32) -> F40 {
        F40 { man, exp }
    }
    /// The exponent field.
    #[inline]
    pub const fn exp(self) -> i8 {
        self.exp
    }
    /// The 32-bit mantissa field (sign in bit 31, fraction in bits 30–0).
    #[inline]
    pub const fn man(self) -> u32 {
        self.man
    }
}
