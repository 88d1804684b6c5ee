//! The scalar trait that firmware math is written against, and the cycle meter.
//!
//! One firmware source runs with C40 precision ([`F40`](crate::float::F40): 40-bit
//! registers, 32-bit single-precision memory, no IEEE rounding) or with IEEE precision
//! (`f32`, `f64`) for comparison runs (architecture brief §2.2).
//!
//! Cost is orthogonal to precision: [`Metered<T, K>`] wraps any scalar and charges the
//! C40 cycle cost of each operation to a [`Meter`] `K`. The emulator supplies a meter
//! that adds to the running node's clock; the functional backend uses [`NoMeter`]. So
//! `Metered<F40, _>` is the C40 itself, and `Metered<f64, _>` is "a C40 program timed as
//! a C40 but computed in f64" — the number-format comparison changes precision only.

use crate::cost::op;
use core::fmt::Debug;
use core::marker::PhantomData;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Arithmetic firmware is written against.
///
/// # What implementations must guarantee
/// * Every operation is deterministic: the same inputs give the same bits, on every host.
/// * No operation panics, whatever the operands (division by zero, square root of a
///   negative number and overflow give the implementation's documented saturated or
///   special value).
/// * `from_words(to_words(x))` is what storing `x` to C40 memory and loading it back
///   gives: exact for `f32` and `f64`, the truncated single-precision value for `F40`
///   (the C40's STF truncates; facts §5.1).
pub trait Scalar:
    Copy
    + Debug
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + 'static
{
    /// Words of C40 memory one stored value occupies: 1 for the C40 single format and
    /// `f32`, 2 for `f64`.
    const WORDS: usize;
    /// A short name for reports ("c40", "f32", "f64").
    const NAME: &'static str;

    /// A constant from the firmware source. For the C40 this is what the TI compiler
    /// puts in the constant pool: the nearest single-precision value (TI C for the C4x
    /// makes `float` and `double` both 32-bit single precision).
    fn from_f64(x: f64) -> Self;
    /// The value as an `f64` (exact for every implementation here).
    fn to_f64(self) -> f64;
    /// Integer to float (the C40's FLOAT).
    fn from_i32(i: i32) -> Self;
    /// Float to integer, rounding towards −∞ and saturating (the C40's FIX).
    fn floor_to_i32(self) -> i32;
    /// Absolute value (ABSF).
    fn abs(self) -> Self;
    /// Square root. Negative operands give zero.
    fn sqrt(self) -> Self;
    /// Reciprocal `1/x`. Zero gives the most positive (or most negative) value.
    fn recip(self) -> Self;
    /// Loads a stored value from its memory words (only the first [`Scalar::WORDS`]
    /// words are read).
    fn from_words(words: [u32; 2]) -> Self;
    /// The memory words that store the value (only the first [`Scalar::WORDS`] words are
    /// meaningful; the rest are zero).
    fn to_words(self) -> [u32; 2];

    /// Zero.
    #[inline]
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    /// One.
    #[inline]
    fn one() -> Self {
        Self::from_f64(1.0)
    }
    /// The smaller of two values (a CMPF and a conditional load).
    #[inline]
    fn min(self, other: Self) -> Self {
        if other < self {
            other
        } else {
            self
        }
    }
    /// The larger of two values.
    #[inline]
    fn max(self, other: Self) -> Self {
        if other > self {
            other
        } else {
            self
        }
    }
}

impl Scalar for f64 {
    const WORDS: usize = 2;
    const NAME: &'static str = "f64";
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn from_i32(i: i32) -> Self {
        i as f64
    }
    #[inline]
    fn floor_to_i32(self) -> i32 {
        // `as` saturates and maps NaN to 0: no panic for any input.
        libm_floor(self) as i32
    }
    #[inline]
    fn abs(self) -> Self {
        f64::from_bits(self.to_bits() & !(1 << 63))
    }
    #[inline]
    fn sqrt(self) -> Self {
        if self > 0.0 {
            sqrt_f64(self)
        } else {
            0.0
        }
    }
    #[inline]
    fn recip(self) -> Self {
        1.0 / self
    }
    #[inline]
    fn from_words(w: [u32; 2]) -> Self {
        f64::from_bits((w[1] as u64) << 32 | w[0] as u64)
    }
    #[inline]
    fn to_words(self) -> [u32; 2] {
        let b = self.to_bits();
        [b as u32, (b >> 32) as u32]
    }
}

impl Scalar for f32 {
    const WORDS: usize = 1;
    const NAME: &'static str = "f32";
    #[inline]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn from_i32(i: i32) -> Self {
        i as f32
    }
    #[inline]
    fn floor_to_i32(self) -> i32 {
        libm_floor(self as f64) as i32
    }
    #[inline]
    fn abs(self) -> Self {
        f32::from_bits(self.to_bits() & !(1 << 31))
    }
    #[inline]
    fn sqrt(self) -> Self {
        if self > 0.0 {
            sqrt_f64(self as f64) as f32
        } else {
            0.0
        }
    }
    #[inline]
    fn recip(self) -> Self {
        1.0 / self
    }
    #[inline]
    fn from_words(w: [u32; 2]) -> Self {
        f32::from_bits(w[0])
    }
    #[inline]
    fn to_words(self) -> [u32; 2] {
        [self.to_bits(), 0]
    }
}

/// `floor` without `std`: `core` has no float rounding functions on stable Rust.
#[inline]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must take the early return
fn libm_floor(x: f64) -> f64 {
    if !(x.abs() < 4_503_599_627_370_496.0) {
        return x; // |x| ≥ 2^52 (already integral), infinite or NaN
    }
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// Correctly rounded square root of a positive `f64` without `std`.
///
/// On x86_64 this is the SQRTSD instruction (SSE2 is part of the x86_64 baseline), so
/// the IEEE comparison runs pay what native code pays. Elsewhere an exact integer
/// method gives the same correctly rounded result.
#[inline]
#[allow(unsafe_code)]
fn sqrt_f64(x: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::{_mm_cvtsd_f64, _mm_set_sd, _mm_sqrt_sd};
        // SAFETY: SSE2 is always available on x86_64; the intrinsic has no other
        // precondition.
        unsafe { _mm_cvtsd_f64(_mm_sqrt_sd(_mm_set_sd(x), _mm_set_sd(x))) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        sqrt_f64_exact(x)
    }
}

/// Exact, correctly rounded square root by integer arithmetic (for targets without a
/// square-root instruction reachable from `core`, and as the test oracle).
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must take the early return
fn sqrt_f64_exact(x: f64) -> f64 {
    if !(x > 0.0) || x.is_infinite() {
        return if x > 0.0 { x } else { 0.0 };
    }
    let bits = x.to_bits();
    let (mut m, mut e) = if bits >> 52 == 0 {
        // Subnormal: normalise the mantissa.
        let m = bits & ((1 << 52) - 1);
        let shift = m.leading_zeros() - 11;
        (m << shift, -1074 - shift as i64)
    } else {
        (
            (bits & ((1 << 52) - 1)) | (1 << 52),
            ((bits >> 52) as i64) - 1075,
        )
    };
    // x = m · 2^e with m < 2^53. Make e even, then sqrt(x) = sqrt(m · 2^52) · 2^((e−52)/2).
    if e & 1 != 0 {
        m <<= 1;
        e -= 1;
    }
    let n = (m as u128) << 52;
    // Integer square root of n (n < 2^106), bit by bit.
    let mut r: u128 = 0;
    let mut bit: u128 = 1 << 106;
    let mut rem = n;
    while bit > rem {
        bit >>= 2;
    }
    while bit != 0 {
        if rem >= r + bit {
            rem -= r + bit;
            r = (r >> 1) + bit;
        } else {
            r >>= 1;
        }
        bit >>= 2;
    }
    // Round to nearest: rem > r means n > (r + 1/2)^2 (no ties: (r + 1/2)^2 is not an
    // integer).
    if rem > r {
        r += 1;
    }
    let mut y = r as f64; // r ≤ 2^53: exact
    let mut k = (e - 52) / 2;
    while k > 0 {
        y *= 2.0;
        k -= 1;
    }
    while k < 0 {
        y *= 0.5;
        k += 1;
    }
    y
}

/// Something that accumulates C40 cycles as operations execute.
///
/// # What implementations must guarantee
/// `charge` never panics and is cheap: it runs once per arithmetic operation.
pub trait Meter: Copy + Debug + Default + 'static {
    /// Adds `cycles` to the running node's clock.
    fn charge(cycles: u32);
}

/// A meter that discards every charge (the functional backend, host-side tools).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoMeter;

impl Meter for NoMeter {
    #[inline(always)]
    fn charge(_cycles: u32) {}
}

/// A scalar that charges the C40 cycle cost of every operation to a [`Meter`].
///
/// The costs are those of [`crate::cost::op`]: one cycle for ADDF, SUBF, MPYF, NEGF,
/// ABSF, CMPF, FIX, FLOAT and a constant load; the compiler runtime's sequences for
/// division and square root. The charge depends only on the operation, never on the
/// precision of `T`.
#[derive(Clone, Copy, Debug, Default)]
#[repr(transparent)]
pub struct Metered<T, K>(pub T, PhantomData<K>);

impl<T, K> Metered<T, K> {
    /// Wraps a value without charging (a value already in a register).
    #[inline(always)]
    pub const fn new(v: T) -> Self {
        Metered(v, PhantomData)
    }
    /// The wrapped value.
    #[inline(always)]
    pub fn get(self) -> T {
        self.0
    }
}

impl<T: PartialEq, K> PartialEq for Metered<T, K> {
    #[inline(always)]
    fn eq(&self, other: &Self) -> bool {
        // No charge: equality is used by tests and bookkeeping, not by firmware math
        // (firmware compares with <, >, which charge a CMPF).
        self.0 == other.0
    }
}

impl<T: PartialOrd, K: Meter> PartialOrd for Metered<T, K> {
    #[inline(always)]
    fn partial_cmp(&self, other: &Self) -> Option<core::cmp::Ordering> {
        K::charge(op::CMPF);
        self.0.partial_cmp(&other.0)
    }
    #[inline(always)]
    fn lt(&self, other: &Self) -> bool {
        K::charge(op::CMPF);
        self.0 < other.0
    }
    #[inline(always)]
    fn le(&self, other: &Self) -> bool {
        K::charge(op::CMPF);
        self.0 <= other.0
    }
    #[inline(always)]
    fn gt(&self, other: &Self) -> bool {
        K::charge(op::CMPF);
        self.0 > other.0
    }
    #[inline(always)]
    fn ge(&self, other: &Self) -> bool {
        K::charge(op::CMPF);
        self.0 >= other.0
    }
}

macro_rules! metered_binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $cost:expr) => {
        impl<T: Scalar, K: Meter> $tr for Metered<T, K> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, rhs: Self) -> Self {
                K::charge($cost);
                Metered::new(self.0.$f(rhs.0))
            }
        }
        impl<T: Scalar, K: Meter> $atr for Metered<T, K> {
            #[inline(always)]
            fn $af(&mut self, rhs: Self) {
                *self = $tr::$f(*self, rhs);
            }
        }
    };
}

metered_binop!(Add, add, AddAssign, add_assign, op::ADDF);
metered_binop!(Sub, sub, SubAssign, sub_assign, op::SUBF);
metered_binop!(Mul, mul, MulAssign, mul_assign, op::MPYF);

impl<T: Scalar, K: Meter> Div for Metered<T, K> {
    type Output = Self;
    #[inline(always)]
    fn div(self, rhs: Self) -> Self {
        K::charge(op::DIV);
        Metered::new(self.0 / rhs.0)
    }
}

impl<T: Scalar, K: Meter> Neg for Metered<T, K> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        K::charge(op::NEGF);
        Metered::new(-self.0)
    }
}

impl<T: Scalar, K: Meter> Scalar for Metered<T, K> {
    const WORDS: usize = T::WORDS;
    const NAME: &'static str = T::NAME;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        K::charge(op::LOAD_CONSTANT);
        Metered::new(T::from_f64(x))
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.0.to_f64()
    }
    #[inline(always)]
    fn from_i32(i: i32) -> Self {
        K::charge(op::FLOAT);
        Metered::new(T::from_i32(i))
    }
    #[inline(always)]
    fn floor_to_i32(self) -> i32 {
        K::charge(op::FIX);
        self.0.floor_to_i32()
    }
    #[inline(always)]
    fn abs(self) -> Self {
        K::charge(op::ABSF);
        Metered::new(self.0.abs())
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        K::charge(op::SQRT);
        Metered::new(self.0.sqrt())
    }
    #[inline(always)]
    fn recip(self) -> Self {
        K::charge(op::RECIP);
        Metered::new(self.0.recip())
    }
    #[inline(always)]
    fn from_words(w: [u32; 2]) -> Self {
        // The load itself is a memory access, charged by the machine that read the words.
        Metered::new(T::from_words(w))
    }
    #[inline(always)]
    fn to_words(self) -> [u32; 2] {
        self.0.to_words()
    }
    #[inline(always)]
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    #[inline(always)]
    fn one() -> Self {
        Self::from_f64(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::cell::Cell;

    std::thread_local! {
        static CYCLES: Cell<u64> = const { Cell::new(0) };
    }

    #[derive(Clone, Copy, Debug, Default)]
    struct TestMeter;
    impl Meter for TestMeter {
        fn charge(c: u32) {
            CYCLES.with(|x| x.set(x.get() + c as u64));
        }
    }

    type M64 = Metered<f64, TestMeter>;

    #[test]
    fn metered_ops_charge_the_cost_table() {
        CYCLES.with(|c| c.set(0));
        let a = M64::new(3.0);
        let b = M64::new(4.0);
        let s = (a * a + b * b).sqrt();
        assert_eq!(s.get(), 5.0);
        let expect = 2 * op::MPYF + op::ADDF + op::SQRT;
        assert_eq!(CYCLES.with(|c| c.get()), expect as u64);
        let _ = a < b;
        assert_eq!(CYCLES.with(|c| c.get()), (expect + op::CMPF) as u64);
    }

    #[test]
    fn f64_and_f32_round_trip_through_words() {
        for x in [0.0, -0.0, 1.5, -3.25e-7, f64::MAX, 1e300] {
            assert_eq!(f64::from_words(x.to_words()).to_bits(), x.to_bits());
            let y = x as f32;
            assert_eq!(f32::from_words(y.to_words()).to_bits(), y.to_bits());
        }
    }

    #[test]
    fn floor_and_sqrt_without_std_match_std() {
        for x in [-2.5, -1.0, -0.5, 0.0, 0.5, 1.0, 2.5, 1e10, -1e10, 123.999] {
            assert_eq!(libm_floor(x), x.floor(), "{x}");
        }
        for x in [0.25, 2.0, 3.0, 1e-300, 1e300, 12345.678, 5e-324, 2.2e-308] {
            assert_eq!(sqrt_f64(x), x.sqrt(), "{x}");
            assert_eq!(sqrt_f64_exact(x), x.sqrt(), "{x}");
        }
        assert_eq!(<f64 as Scalar>::sqrt(-4.0), 0.0);
        assert_eq!((-1.5f64).floor_to_i32(), -2);
        assert_eq!(f64::NAN.floor_to_i32(), 0);
        assert_eq!(1e30f64.floor_to_i32(), i32::MAX);
    }
}
