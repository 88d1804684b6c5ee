//! [`Scalar`] for [`F40`], the operator traits, and the CMPF order.
//!
//! The operators are the flag-free fast paths: `+` ADDF, `-` SUBF, `*` MPYF, unary `-`
//! NEGF, `/` the runtime division ([`F40::div_nr`] with
//! [`RUNTIME_NR_STEPS`](crate::cost::op::RUNTIME_NR_STEPS) steps). None of them panics,
//! for any operands.

use super::F40;
use crate::cost::op::RUNTIME_NR_STEPS;
use crate::scalar::Scalar;
use core::cmp::Ordering;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

macro_rules! binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $imp:expr) => {
        impl $tr for F40 {
            type Output = F40;
            #[inline]
            fn $f(self, rhs: F40) -> F40 {
                let imp: fn(F40, F40) -> F40 = $imp;
                imp(self, rhs)
            }
        }
        impl $atr for F40 {
            #[inline]
            fn $af(&mut self, rhs: F40) {
                *self = $tr::$f(*self, rhs);
            }
        }
    };
}

binop!(Add, add, AddAssign, add_assign, F40::addf);
binop!(Sub, sub, SubAssign, sub_assign, F40::subf);
binop!(Mul, mul, MulAssign, mul_assign, F40::mpyf);
binop!(Div, div, DivAssign, div_assign, |a, b| a
    .div_nr(b, RUNTIME_NR_STEPS));

impl Neg for F40 {
    type Output = F40;
    /// NEGF.
    #[inline]
    fn neg(self) -> F40 {
        self.negf()
    }
}

/// A key whose integer order is the order of the values, read off the register bits:
/// 0 for zero; `(e + 128)·2^31 + f` for a positive value `(1 + f·2^−31)·2^e`; and
/// `−(e + 128)·2^31 + f` for a negative value `(−2 + f·2^−31)·2^e` (facts §5.1), whose
/// magnitude grows with the exponent and shrinks as the fraction grows. Positive keys
/// are at least 2^31 and negative ones at most −1, and every value has one encoding, so
/// equal values get equal keys.
#[inline(always)]
fn order_key(x: F40) -> i64 {
    if x.is_zero() {
        return 0;
    }
    let sgn = (x.man() as i32 >> 31) as i64; // 0 or −1
    let scale = (x.exp() as i64 + 128) << 31;
    ((scale ^ sgn) - sgn) + (x.man() & 0x7FFF_FFFF) as i64
}

impl F40 {
    /// The outcome of CMPF `self − other` as an ordering: `Less` when N is set,
    /// `Equal` when Z is set, `Greater` otherwise.
    ///
    /// This is the exact order of the values, except where CMPF's subtraction
    /// underflows: operands both below 2^−96 whose difference (truncated) is below
    /// 2^−127 compare `Equal` (for instance 0 and 2^−127, since NEGF(2^−127)
    /// underflows). Outside that corner a fast integer comparison gives the same answer
    /// (proved in the tests against [`F40::cmpf_flags`]).
    #[inline(always)]
    pub fn cmpf(self, other: F40) -> Ordering {
        if self.exp().max(other.exp()) < -96 {
            // The difference may underflow: ask the instruction itself.
            let f = self.cmpf_flags(other);
            return if f.z() {
                Ordering::Equal
            } else if f.n() {
                Ordering::Less
            } else {
                Ordering::Greater
            };
        }
        // With an exponent ≥ −96 the difference is zero or a non-zero multiple of
        // 2^(−96−31) with the exact sign (truncation never crosses the other operand),
        // so CMPF's N and Z are the exact order.
        order_key(self).cmp(&order_key(other))
    }
}

impl PartialOrd for F40 {
    /// CMPF semantics ([`F40::cmpf`]); always `Some`. Note that `==` compares register
    /// bits, so two encodings of zero are `Equal` here but not `==`.
    #[inline(always)]
    fn partial_cmp(&self, other: &F40) -> Option<Ordering> {
        Some(self.cmpf(*other))
    }
    // The operators, written out so that they inline too: the provided methods are
    // ordinary calls, and the ray tracer's slab tests and priority queue compare on
    // every step. Same results as the provided methods (they test `partial_cmp`).
    #[inline(always)]
    fn lt(&self, other: &F40) -> bool {
        self.cmpf(*other) == Ordering::Less
    }
    #[inline(always)]
    fn le(&self, other: &F40) -> bool {
        self.cmpf(*other) != Ordering::Greater
    }
    #[inline(always)]
    fn gt(&self, other: &F40) -> bool {
        self.cmpf(*other) == Ordering::Greater
    }
    #[inline(always)]
    fn ge(&self, other: &F40) -> bool {
        self.cmpf(*other) != Ordering::Less
    }
}

impl Scalar for F40 {
    const WORDS: usize = 1;
    const NAME: &'static str = "c40";

    /// The nearest **single**-precision value, as an extended value: what the TI C
    /// compiler's constant pool holds (TI C makes `float` and `double` 32-bit).
    /// Note that the inherent [`F40::from_f64`] gives the nearest *extended* value.
    #[inline(always)]
    fn from_f64(x: f64) -> F40 {
        F40::from_f64_single(x)
    }
    /// Exact.
    #[inline]
    fn to_f64(self) -> f64 {
        F40::to_f64(self)
    }
    /// FLOAT.
    #[inline]
    fn from_i32(i: i32) -> F40 {
        F40::float(i)
    }
    /// FIX (floor, saturating).
    #[inline]
    fn floor_to_i32(self) -> i32 {
        self.fix()
    }
    /// ABSF.
    #[inline]
    fn abs(self) -> F40 {
        self.absf()
    }
    /// [`F40::sqrt_nr`] with the runtime's steps (negative and zero operands give 0).
    #[inline]
    fn sqrt(self) -> F40 {
        self.sqrt_nr(RUNTIME_NR_STEPS)
    }
    /// [`F40::recip_nr`] with the runtime's steps (zero gives the single maximum).
    #[inline]
    fn recip(self) -> F40 {
        self.recip_nr(RUNTIME_NR_STEPS)
    }
    /// LDF of `words[0]`.
    #[inline]
    fn from_words(words: [u32; 2]) -> F40 {
        F40::from_single(words[0])
    }
    /// STF (truncating) into `words[0]`.
    #[inline]
    fn to_words(self) -> [u32; 2] {
        [self.to_single(), 0]
    }
    #[inline]
    fn zero() -> F40 {
        F40::ZERO
    }
    #[inline]
    fn one() -> F40 {
        F40::ONE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operators_and_order() {
        let a = <F40 as Scalar>::from_f64(1.5);
        let b = <F40 as Scalar>::from_f64(-2.25);
        assert_eq!((a + b).to_f64(), -0.75);
        assert_eq!((a - b).to_f64(), 3.75);
        assert_eq!((a * b).to_f64(), -3.375);
        assert_eq!((-a).to_f64(), -1.5);
        assert_eq!((b / a).to_f64(), -1.5);
        let mut c = a;
        c += a;
        c *= a;
        c -= a;
        assert_eq!(c.to_f64(), 3.0);
        assert!(b < a && a > b && a >= a && F40::ZERO < a && b < F40::ZERO);
        assert_eq!(
            F40::from_parts(-128, 5).partial_cmp(&F40::ZERO),
            Some(Ordering::Equal)
        );
        assert!(F40::MIN < F40::MAX_NEGATIVE && F40::MIN_POSITIVE < F40::MAX);
        // The documented underflow corner: 0 and 2^−127 compare equal under CMPF.
        assert_eq!(F40::ZERO.cmpf(F40::MIN_POSITIVE), Ordering::Equal);
        assert_eq!(
            <F40 as Scalar>::from_f64(0.1),
            F40::from_single(0xFC4C_CCCD)
        );
        assert_eq!(<F40 as Scalar>::min(a, b), b);
    }
}
