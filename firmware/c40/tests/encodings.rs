//! Table-driven tests of the C40 formats and the documented special cases
//! (`c40-facts.md` §5.1–5.4, `docs/number-formats.md`).

use c40::float::Flags;
use c40::regs::St;
use c40::{Scalar, F40};

/// Value, single-precision word (facts §5.1 and the DERIVED table there).
const SINGLE: &[(f64, u32)] = &[
    (1.0, 0x0000_0000),
    (-1.0, 0xFF80_0000),
    (2.0, 0x0100_0000),
    (-2.0, 0x0080_0000),
    (0.5, 0xFF00_0000),
    (-0.5, 0xFE80_0000),
    (1.5, 0x0040_0000),
    (-1.5, 0x00C0_0000),
    (3.0, 0x0140_0000),
    (-3.0, 0x01C0_0000),
    (0.75, 0xFF40_0000),
    (10.0, 0x0320_0000),
    (0.0, 0x8000_0000),
    // max single (2 − 2^−23)·2^127 and the most negative value −2^128
    (3.402_823_466_385_288_6e38, 0x7F7F_FFFF),
    (-3.402_823_669_209_385e38, 0x7F80_0000),
    // least positive 2^−127 and least negative (−1 − 2^−23)·2^−127
    (5.877_471_754_111_438e-39, 0x8100_0000),
    (-5.877_472_454_760_67e-39, 0x81FF_FFFF),
];

#[test]
fn known_single_encodings() {
    for &(v, w) in SINGLE {
        let x = F40::from_single(w);
        assert_eq!(x.to_f64(), v, "word {w:#010x}");
        assert_eq!(x.to_single(), w);
        assert_eq!(<F40 as Scalar>::from_f64(v).to_single(), w, "value {v:e}");
        assert_eq!(<F40 as Scalar>::from_f64(v).to_words(), [w, 0]);
        assert_eq!(<F40 as Scalar>::from_words([w, 0]), x);
    }
    // The extreme values in closed form.
    assert_eq!(
        F40::from_single(0x7F7F_FFFF).to_f64(),
        (2.0 - 2f64.powi(-23)) * 2f64.powi(127)
    );
    assert_eq!(F40::from_single(0x7F80_0000).to_f64(), -(2f64.powi(128)));
    assert_eq!(
        F40::from_single(0x81FF_FFFF).to_f64(),
        -(1.0 + 2f64.powi(-23)) * 2f64.powi(-127)
    );
}

#[test]
fn known_extended_encodings() {
    let table: &[(f64, u64)] = &[
        (1.0, 0x00_0000_0000),
        (-1.0, 0xFF_8000_0000),
        (0.5, 0xFF_0000_0000),
        (1.5, 0x00_4000_0000),
        (-1.5, 0x00_C000_0000),
        (0.0, 0x80_0000_0000),
        (1.0 + 1.0 / 2_147_483_648.0, 0x00_0000_0001), // 1 + 2^−31
        ((2.0 - 2f64.powi(-31)) * 2f64.powi(127), 0x7F_7FFF_FFFF),
        (-(2f64.powi(128)), 0x7F_8000_0000),
    ];
    for &(v, b) in table {
        assert_eq!(F40::from_f64(v).to_bits(), b, "{v:e}");
        assert_eq!(F40::from_bits(b).to_f64(), v);
        assert_eq!(
            F40::from_bits(b | 0xABCD << 40).to_bits(),
            b,
            "high bits ignored"
        );
    }
    assert_eq!(F40::from_parts(-1, 0x8000_0000), F40::MINUS_ONE);
    assert_eq!(F40::ONE.exp(), 0);
    assert_eq!(F40::MINUS_ONE.man(), 0x8000_0000);
}

#[test]
fn every_exponent_minus_128_is_zero() {
    for man in [0, 1, 0x8000_0000, 0xFFFF_FFFF, 0x1234_5678] {
        let z = F40::from_parts(-128, man);
        assert!(z.is_zero() && !z.is_negative());
        assert_eq!(z.to_f64(), 0.0);
        assert_eq!(z.canonical(), F40::ZERO);
        assert_eq!(z.fix(), 0);
        assert_eq!(z.toieee(), 0, "C40 zero → IEEE +0");
        assert_eq!(z.mpyf(F40::ONE), F40::ZERO);
        assert_eq!(F40::ONE.addf(z), F40::ONE);
        assert_eq!(z.negf(), F40::ZERO);
        assert!(z.partial_cmp(&F40::ZERO) == Some(core::cmp::Ordering::Equal));
    }
    // ADDF returns the other operand unchanged, bits included (facts §5.3 step 1).
    let odd_zero = F40::from_parts(-128, 0x55);
    assert_eq!(F40::ZERO.addf(odd_zero), odd_zero);
    assert_eq!(
        F40::from_single(0x8012_3456),
        F40::from_parts(-128, 0x1234_5600)
    );
}

#[test]
fn stf_truncates_and_rnd_rounds() {
    // 1 + 2^−24 + 2^−30: STF truncates to 1.0; RND rounds up to 1 + 2^−23.
    let x = F40::from_parts(0, 0x80 + 0x02);
    assert_eq!(x.to_single(), 0x0000_0000);
    assert_eq!(x.rnd().to_single(), 0x0000_0001);
    // Just below a half LSB: both give 1.0.
    let y = F40::from_parts(0, 0x7F);
    assert_eq!(y.to_single(), 0);
    assert_eq!(y.rnd().to_single(), 0);
    // Negative: STF truncates toward −∞ (the two's-complement mantissa): −(1 + 2^−30)
    // stores as −(1 + 2^−23); RND gives −1.0.
    let n = F40::from_f64(-(1.0 + 2f64.powi(-30)));
    assert_eq!(n.to_single(), 0x00FF_FFFF);
    assert_eq!(
        F40::from_single(0x00FF_FFFF).to_f64(),
        -(1.0 + 2f64.powi(-23))
    );
    assert_eq!(n.rnd().to_single(), 0xFF80_0000);
    // Scalar storage round trip is STF then LDF.
    let stored = <F40 as Scalar>::from_words(x.to_words());
    assert_eq!(stored, F40::ONE);
}

#[test]
fn rnd_special_cases() {
    let (r, f) = F40::ZERO.rnd_flags();
    assert_eq!(r, F40::ZERO);
    assert!(f.uf() && f.has(St::LUF), "RND of 0 sets UF");
    assert!(!f.z() && f.affected() & St::Z == 0, "RND leaves Z alone");
    let (r, f) = F40::MAX.rnd_flags();
    assert_eq!(r.to_single(), 0x7F7F_FFFF);
    assert!(f.v() && f.has(St::LV));
    // Carry out of the mantissa bumps the exponent: (2 − 2^−31) rounds to 2.0.
    assert_eq!(F40::from_parts(0, 0x7FFF_FFFF).rnd().to_f64(), 2.0);
    // −(1 + 2^−31)·2^−127 rounds to −2^−127, which is not representable: underflow.
    let (r, f) = F40::MAX_NEGATIVE.rnd_flags();
    assert_eq!(r, F40::ZERO);
    assert!(f.uf());
    assert!(F40::MINUS_ONE.rnd_flags().1.n());
}

#[test]
fn negf_special_cases() {
    let cases: &[(F40, F40, u32)] = &[
        (F40::ZERO, F40::ZERO, St::Z),
        (F40::from_parts(-128, 0x8000_0000), F40::ZERO, St::Z),
        // +1·2^e → −2·2^(e−1)
        (F40::ONE, F40::MINUS_ONE, St::N),
        (
            F40::from_parts(5, 0),
            F40::from_parts(4, 0x8000_0000),
            St::N,
        ),
        // −2·2^e → +1·2^(e+1)
        (F40::from_parts(4, 0x8000_0000), F40::from_parts(5, 0), 0),
        // a non-zero fraction: two's complement of the field, same exponent
        (
            F40::from_parts(3, 0x4000_0000),
            F40::from_parts(3, 0xC000_0000),
            St::N,
        ),
        (
            F40::from_parts(3, 0xC000_0000),
            F40::from_parts(3, 0x4000_0000),
            0,
        ),
        (
            F40::from_parts(0, 1),
            F40::from_parts(0, 0xFFFF_FFFF),
            St::N,
        ),
        // edges (choices): −2^128 overflows to MAX, 2^−127 underflows to zero
        (F40::MIN, F40::MAX, St::V | St::LV),
        (F40::MIN_POSITIVE, F40::ZERO, St::Z | St::UF | St::LUF),
        (F40::MAX, F40::from_parts(127, 0x8000_0001), St::N),
    ];
    for &(x, want, flags) in cases {
        let (r, f) = x.negf_flags();
        assert_eq!(r, want, "NEGF {x:?}");
        assert_eq!(f.bits(), flags, "NEGF {x:?} flags");
        assert_eq!(-x, want);
        if !x.is_zero() && f.bits() & (St::V | St::UF) == 0 {
            assert_eq!(r.to_f64(), -x.to_f64());
        }
    }
    // ABSF uses NEGF for negative values.
    assert_eq!(F40::MIN.absf_flags().0, F40::MAX);
    assert!(F40::MIN.absf_flags().1.v());
    assert_eq!(F40::from_f64(-2.5).absf().to_f64(), 2.5);
    assert_eq!(F40::from_f64(2.5).absf().to_f64(), 2.5);
    assert_eq!(F40::from_parts(-128, 0x8000_0000).absf(), F40::ZERO);
}

#[test]
fn fix_floor_and_saturation() {
    let table: &[(f64, i32, u32)] = &[
        (-1.5, -2, St::N),
        (1.5, 1, 0),
        (-0.5, -1, St::N),
        (0.5, 0, St::Z),
        (-2.0, -2, St::N),
        (2.0, 2, 0),
        (-1e-30, -1, St::N),
        (1e-30, 0, St::Z),
        (0.0, 0, St::Z),
        (2147483647.0, i32::MAX, 0),
        (-2147483648.0, i32::MIN, St::N),
        (2147483648.0, i32::MAX, St::V | St::LV),
        (-2147483649.0, i32::MIN, St::N | St::V | St::LV),
        (1e30, i32::MAX, St::V | St::LV),
        (-123456.75, -123457, St::N),
    ];
    for &(v, want, flags) in table {
        let (i, f) = F40::from_f64(v).fix_flags();
        assert_eq!((i, f.bits()), (want, flags), "FIX {v}");
        assert_eq!(<F40 as Scalar>::floor_to_i32(F40::from_f64(v)), want);
    }
    assert_eq!(F40::MAX.fix(), i32::MAX);
    assert_eq!(F40::MIN.fix(), i32::MIN);
}

#[test]
fn float_special_cases() {
    let (m1, f) = F40::float_flags(-1);
    assert_eq!(
        m1.to_bits(),
        0xFF_8000_0000,
        "FLOAT −1: mantissa 0x80000000, exponent −1"
    );
    assert_eq!(f.bits(), St::N);
    let (z, f) = F40::float_flags(0);
    assert_eq!(z, F40::ZERO);
    assert_eq!(f.bits(), St::Z);
    for i in [
        1,
        -2,
        3,
        1000,
        -1000,
        i32::MAX,
        i32::MIN,
        i32::MIN + 1,
        1 << 30,
        12345678,
    ] {
        let x = F40::float(i);
        assert_eq!(x.to_f64(), i as f64, "FLOAT {i}");
        assert_eq!(x.fix(), i, "FIX(FLOAT {i})");
        assert_eq!(<F40 as Scalar>::from_i32(i), x);
    }
}

#[test]
fn saturation_and_underflow_edges() {
    let two = F40::from_f64(2.0);
    let half = F40::from_f64(0.5);
    let ov = St::V | St::LV;
    let uf = St::UF | St::LUF;
    let cases: &[(&str, (F40, Flags), F40, u32)] = &[
        ("MAX+MAX", F40::MAX.addf_flags(F40::MAX), F40::MAX, ov),
        (
            "MIN+MIN",
            F40::MIN.addf_flags(F40::MIN),
            F40::MIN,
            St::N | ov,
        ),
        ("MAX−MIN", F40::MAX.subf_flags(F40::MIN), F40::MAX, ov),
        (
            "MIN−MAX",
            F40::MIN.subf_flags(F40::MAX),
            F40::MIN,
            St::N | ov,
        ),
        ("MAX·2", F40::MAX.mpyf_flags(two), F40::MAX, ov),
        ("MAX·−2", F40::MAX.mpyf_flags(-two), F40::MIN, St::N | ov),
        ("MIN·MIN", F40::MIN.mpyf_flags(F40::MIN), F40::MAX, ov),
        (
            "least·½",
            F40::MIN_POSITIVE.mpyf_flags(half),
            F40::ZERO,
            St::Z | uf,
        ),
        (
            "−least·½",
            F40::MAX_NEGATIVE.mpyf_flags(half),
            F40::ZERO,
            St::Z | uf,
        ),
        // 1.5·2^−127 − 2^−127 = 2^−128: below the range
        (
            "tiny diff",
            F40::from_parts(-127, 0x4000_0000).subf_flags(F40::MIN_POSITIVE),
            F40::ZERO,
            St::Z | uf,
        ),
        // an exact zero sum or difference is not an underflow (choice)
        (
            "x−x",
            F40::MIN_POSITIVE.subf_flags(F40::MIN_POSITIVE),
            F40::ZERO,
            St::Z,
        ),
        ("x+(−x)", two.addf_flags(-two), F40::ZERO, St::Z),
        // the largest exact results are not overflows
        ("MAX·1", F40::MAX.mpyf_flags(F40::ONE), F40::MAX, 0),
        (
            "−2^127·2",
            F40::from_parts(126, 0x8000_0000).mpyf_flags(two),
            F40::MIN,
            St::N,
        ),
        (
            "least·1",
            F40::MIN_POSITIVE.mpyf_flags(F40::ONE),
            F40::MIN_POSITIVE,
            0,
        ),
    ];
    for (name, (r, f), want, flags) in cases {
        assert_eq!(r, want, "{name}");
        assert_eq!(f.bits(), *flags, "{name} flags");
    }
    // from_f64 saturates and flushes.
    assert_eq!(F40::from_f64(1e39), F40::MAX);
    assert_eq!(F40::from_f64(f64::NEG_INFINITY), F40::MIN);
    assert_eq!(<F40 as Scalar>::from_f64(1e39).to_single(), 0x7F7F_FFFF);
    assert_eq!(<F40 as Scalar>::from_f64(-1e39).to_single(), 0x7F80_0000);
    assert_eq!(<F40 as Scalar>::from_f64(1e-45), F40::ZERO);
}

#[test]
fn exponents_32_apart_return_the_larger_operand() {
    let big = F40::from_f64(1.0);
    let small = F40::from_parts(-32, 0x8000_0000); // −2^−31
    assert_eq!(
        big.addf(small),
        big,
        "ADDF ignores an operand 32 binades down"
    );
    assert_eq!(small.addf(big), big);
    assert_eq!(big.subf(small), big);
    assert_eq!(
        small.subf(big),
        F40::MINUS_ONE,
        "SUBF gives NEGF of the larger"
    );
    // 31 apart still takes part (truncated toward −∞).
    let s31 = F40::from_parts(-31, 0x8000_0000); // −2^−30
    assert_eq!(big.addf(s31).to_f64(), 1.0 - 2f64.powi(-30));
    assert_eq!(
        F40::from_parts(0, 0).addf(F40::from_parts(-31, 0)).to_f64(),
        1.0 + 2f64.powi(-31)
    );
}

#[test]
fn ieee_conversions() {
    let table: &[(f32, u32)] = &[
        (1.0, 0x0000_0000),
        (-1.0, 0xFF80_0000),
        (-1.5, 0x00C0_0000),
        (0.1, 0xFC4C_CCCD),
        (f32::MAX, 0x7F7F_FFFF),
        (-f32::MAX, 0x7F80_0001),
        (f32::MIN_POSITIVE, 0x8200_0000),
        (-f32::MIN_POSITIVE, 0x8180_0000),
    ];
    for &(f, w) in table {
        assert_eq!(F40::from_ieee(f).to_single(), w, "FRIEEE {f:e}");
        assert_eq!(
            F40::from_single(w).to_ieee().to_bits(),
            f.to_bits(),
            "TOIEEE {w:#x}"
        );
    }
    // Special cases (facts §5.4).
    assert_eq!(F40::from_ieee(0.0), F40::ZERO);
    assert_eq!(F40::from_ieee(-0.0), F40::ZERO);
    assert_eq!(F40::from_ieee(1e-40), F40::ZERO, "denormal → zero");
    assert_eq!(F40::from_ieee(f32::INFINITY), F40::MAX);
    assert_eq!(F40::from_ieee(f32::NEG_INFINITY), F40::MIN);
    assert_eq!(F40::from_ieee(f32::NAN), F40::MAX);
    assert_eq!(F40::MIN.to_ieee(), f32::NEG_INFINITY, "most negative → −∞");
    assert_eq!(F40::ZERO.to_ieee().to_bits(), 0, "zero → +0");
    assert_eq!(
        F40::MIN_POSITIVE.to_ieee().to_bits(),
        0,
        "2^−127 flushes to +0"
    );
    assert_eq!(
        F40::from_single(0x81FF_FFFF).to_ieee().to_bits(),
        0x8000_0000
    );
    let (_, f) = F40::frieee_flags(f32::NAN.to_bits());
    assert!(f.v() && f.has(St::LV));
    let (_, f) = F40::frieee_flags(1e-40f32.to_bits());
    assert!(f.uf() && f.z());
    let (_, f) = F40::frieee_flags((-2.0f32).to_bits());
    assert_eq!(f.bits(), St::N);
}

#[test]
fn cmpf_flags() {
    let a = F40::from_f64(1.25);
    let b = F40::from_f64(-3.0);
    assert_eq!(a.cmpf_flags(b).bits(), 0);
    assert_eq!(b.cmpf_flags(a).bits(), St::N);
    assert_eq!(a.cmpf_flags(a).bits(), St::Z);
    assert_eq!(F40::MAX.cmpf_flags(F40::MIN).bits(), St::V | St::LV);
    assert!(a > b && b < a && a >= a && a <= a);
    assert!(F40::ZERO > F40::MAX_NEGATIVE && F40::ZERO < F40::from_parts(-96, 0));
}
