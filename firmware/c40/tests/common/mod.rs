//! Helpers shared by the integration tests: strategies over `F40` and exact oracles.
#![allow(dead_code)]

use c40::F40;
use proptest::prelude::*;

/// Special values every strategy mixes in.
pub const SPECIALS: &[F40] = &[
    F40::ZERO,
    F40::from_parts(-128, 0x8000_0000),
    F40::from_parts(-128, 0xFFFF_FFFF),
    F40::from_parts(-128, 1),
    F40::ONE,
    F40::MINUS_ONE,
    F40::MAX,
    F40::MIN,
    F40::MIN_POSITIVE,
    F40::MAX_NEGATIVE,
    F40::from_parts(127, 0),
    F40::from_parts(-127, 0x8000_0000),
    F40::from_parts(-127, 0x7FFF_FFFF),
    F40::from_parts(30, 0),
    F40::from_parts(31, 0),
    F40::from_parts(30, 0x8000_0000),
    F40::from_parts(0, 0x7FFF_FFFF),
    F40::from_parts(0, 0x8000_0001),
];

/// Any 40-bit pattern, with the special values over-represented.
pub fn any_f40() -> impl Strategy<Value = F40> {
    prop_oneof![
        6 => any::<u64>().prop_map(F40::from_bits),
        1 => prop::sample::select(SPECIALS),
    ]
}

/// Non-zero values with exponents in `lo..=hi` and any mantissa.
pub fn in_range(lo: i8, hi: i8) -> impl Strategy<Value = F40> {
    (lo..=hi, any::<u32>()).prop_map(|(e, m)| F40::from_parts(e, m))
}

/// The exact value `m · 2^k` of a non-zero value (zero gives (0, 0)).
pub fn exact(x: F40) -> (i128, i32) {
    if x.is_zero() {
        return (0, 0);
    }
    (
        ((x.man() as i32 as i128) ^ 0x8000_0000),
        x.exp() as i32 - 31,
    )
}

/// Whether two exact values are equal (exponents within 90 of each other).
pub fn exact_eq(a: (i128, i32), b: (i128, i32)) -> bool {
    if a.0 == 0 || b.0 == 0 {
        return a.0 == b.0;
    }
    let k = a.1.min(b.1);
    let (da, db) = ((a.1 - k) as u32, (b.1 - k) as u32);
    assert!(da < 90 && db < 90, "exponents too far apart for the oracle");
    (a.0 << da) == (b.0 << db)
}

/// The ulp of the 32-bit mantissa (31 fraction bits) at `x`'s exponent.
pub fn ulp32(x: F40) -> f64 {
    2f64.powi(x.exp() as i32 - 31)
}

/// The ulp of a `bits`-fraction-bit mantissa in the binade of a non-zero `y` (IEEE
/// binade: `2^floor(log2|y|)`).
pub fn ulp_of(y: f64, bits: i32) -> f64 {
    let e = ((y.abs().to_bits() >> 52) as i32) - 1023;
    2f64.powi(e - bits)
}

/// A deterministic 64-bit generator for table-style sweeps.
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A non-zero value with an exponent in `lo..=hi`.
    pub fn f40(&mut self, lo: i32, hi: i32) -> F40 {
        let r = self.next_u64();
        let span = (hi - lo + 1) as u64;
        F40::from_parts((lo + ((r >> 32) % span) as i32) as i8, r as u32)
    }
}
