//! Property tests: format round trips, exact specifications of ADDF/SUBF/MPYF, and the
//! error bound of every operation against `f64`, in ulps of the 32-bit mantissa
//! (`ulp32` = 2^(e−31) at the stated exponent; a single-precision ulp is 256 ulp32).
//!
//! | operation | bound (stated and tested here) |
//! |---|---|
//! | ADDF | truncation toward −∞: `0 ≤ exact − r < max(ulp32(larger-exponent operand), ulp32(r))` (so `< 1 ulp32(r)` unless the sum cancels); an operand 32 or more binades down is dropped, `|exact − r| ≤ ulp32(larger)` |
//! | SUBF | the aligned smaller operand is truncated before subtracting: `|exact − r| ≤ max(ulp32(larger-exponent operand), ulp32(r))` |
//! | MPYF | truncation: `0 ≤ exact − r < 1 ulp32(r)` |
//! | NEGF, ABSF, FLOAT, LDF, FRIEEE (normal) | exact |
//! | FIX | exact floor for `|x| < 2^31` |
//! | RND | `−128 < (r − x)/ulp32(x) ≤ 128` (half a single ulp, ties up) |
//! | STF (`to_single`) | `0 ≤ x − stf(x) < 256 ulp32(x)` (truncation) |
//! | `F40::from_f64` | `|r − x| ≤ ½ ulp32(r)` |
//! | `Scalar::from_f64` | `|r − x| ≤ ½ single ulp(r)`, equal to the IEEE single rounding in the common range |
//! | `/`, `recip`, `sqrt` (2 NR steps + RND) | within 1 single ulp (256 ulp32) of the exact result; see `nr.rs` for the measured maxima |

mod common;

use c40::{Scalar, F40};
use common::*;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn single_round_trips_exactly(w in any::<u32>()) {
        prop_assert_eq!(F40::from_single(w).to_single(), w);
        prop_assert_eq!(<F40 as Scalar>::from_words([w, 0]).to_words(), [w, 0]);
    }

    #[test]
    fn extended_bits_round_trip(b in any::<u64>()) {
        let x = F40::from_bits(b);
        prop_assert_eq!(x.to_bits(), b & 0xFF_FFFF_FFFF);
        prop_assert_eq!(F40::from_parts(x.exp(), x.man()), x);
    }

    #[test]
    fn f64_round_trip_is_exact(x in any_f40()) {
        // to_f64 is exact and from_f64 finds the value again (zeros become canonical).
        prop_assert_eq!(F40::from_f64(x.to_f64()), x.canonical());
    }

    #[test]
    fn single_to_ieee_and_back_where_exact(w in any::<u32>()) {
        let x = F40::from_single(w);
        let v = x.to_f64();
        // IEEE single holds every C40 single of magnitude ≥ 2^−126 except −2^128; the
        // smaller ones would be IEEE denormals, which TOIEEE flushes to ±0.
        let ieee = x.to_ieee();
        if x.is_zero() {
            prop_assert_eq!(ieee.to_bits(), 0);
        } else if x == F40::MIN {
            prop_assert_eq!(ieee, f32::NEG_INFINITY);
        } else if v.abs() >= f32::MIN_POSITIVE as f64 {
            prop_assert_eq!(ieee as f64, v);
            prop_assert_eq!(F40::from_ieee(ieee), x);
        } else {
            prop_assert_eq!(ieee, 0.0);
            prop_assert_eq!(ieee.is_sign_negative(), x.is_negative());
        }
    }

    #[test]
    fn ieee_to_c40_and_back(bits in any::<u32>()) {
        let f = f32::from_bits(bits);
        let x = F40::frieee(bits);
        if f.is_normal() {
            prop_assert_eq!(x.to_f64(), f as f64);
            prop_assert_eq!(x.to_ieee().to_bits(), bits);
            prop_assert_eq!(x.man() & 0xFF, 0);
        } else if f == 0.0 || f.is_subnormal() {
            prop_assert_eq!(x, F40::ZERO);
        } else {
            prop_assert!(x == F40::MAX || x == F40::MIN);
        }
    }

    #[test]
    fn scalar_from_f64_is_ieee_single_rounding(x in -1e30f64..1e30) {
        let r = <F40 as Scalar>::from_f64(x);
        prop_assume!(x == 0.0 || x.abs() >= f32::MIN_POSITIVE as f64);
        prop_assert_eq!(r.to_f64(), x as f32 as f64);
        prop_assert_eq!(r.man() & 0xFF, 0);
    }

    #[test]
    fn from_f64_is_nearest(neg in any::<bool>(), m in 1.0f64..2.0, e in -126i32..127) {
        let x = if neg { -m } else { m } * 2f64.powi(e);
        let r = F40::from_f64(x);
        prop_assume!(r != F40::MAX && r != F40::MIN);
        prop_assert!((r.to_f64() - x).abs() <= 0.5 * ulp32(r), "{x:e} → {r:?}");
        let s = <F40 as Scalar>::from_f64(x);
        prop_assume!(!s.is_zero() && s.exp() < 127);
        prop_assert!((s.to_f64() - x).abs() <= 128.0 * ulp32(s), "{x:e} → {s:?}");
    }

    #[test]
    fn addf_matches_its_exact_specification(a in in_range(-40, 40), b in in_range(-40, 40)) {
        check_add_spec(a, b, a.addf(b), false);
        check_add_spec(a, b, a.subf(b), true);
    }

    #[test]
    fn addf_near_and_equal_exponents(e in -40i8..40, d in 0i8..3, ma in any::<u32>(), mb in any::<u32>()) {
        // Cancellation-heavy cases: exponents equal or adjacent.
        let a = F40::from_parts(e, ma);
        let b = F40::from_parts(e + d, mb);
        check_add_spec(a, b, a.addf(b), false);
        check_add_spec(a, b, a.subf(b), true);
        check_add_spec(b, a, b.subf(a), true);
    }

    #[test]
    fn mpyf_is_the_truncated_exact_product(a in in_range(-60, 60), b in in_range(-60, 60)) {
        let r = a.mpyf(b);
        let (pa, ka) = exact(a);
        let (pb, kb) = exact(b);
        let p = pa * pb; // exact, at exponent ka + kb
        // The result exponent is the one whose 31-bit grid floors p into the
        // normalised range.
        let mut found = false;
        for k in 0..3 {
            let q = p >> (31 + k);
            let normal = (q >= 1 << 31 && q < 1 << 32) || (q >= -(1i128 << 32) && q < -(1i128 << 31));
            if normal {
                prop_assert!(exact_eq(exact(r), (q, ka + kb + 31 + k as i32)), "{a:?}·{b:?} = {r:?}");
                found = true;
                break;
            }
        }
        prop_assert!(found);
        // And commutative.
        prop_assert_eq!(r, b.mpyf(a));
    }

    #[test]
    fn add_sub_mul_error_bounds_against_f64(a in in_range(-100, 100), b in in_range(-100, 100)) {
        let (x, y) = (a.to_f64(), b.to_f64());
        let emax = a.exp().max(b.exp());
        let g = 2f64.powi(emax as i32 - 31);
        // f64 rounds the exact results by at most 2^−53 relative: allow that.
        let slack = |v: f64| v.abs() * 2f64.powi(-52);
        let d = (a.exp() as i32 - b.exp() as i32).abs();
        // ADDF truncates toward −∞, 0 ≤ exact − r < max(ulp32(larger), ulp32(r)), except
        // that an operand 32 or more binades down is dropped: |exact − r| ≤ ulp32(larger).
        let r = a.addf(b);
        let exact = x + y;
        let bound = if r.is_zero() { g } else { g.max(ulp32(r)) };
        let err = exact - r.to_f64();
        if d < 32 {
            prop_assert!(err >= -slack(exact) && err < bound + slack(exact), "{a:?} + {b:?} = {r:?}");
        } else {
            prop_assert!(err.abs() <= g + slack(exact), "{a:?} + {b:?} = {r:?}");
        }
        // SUBF: |exact − r| ≤ max(ulp32(larger), ulp32(r)).
        let r = a.subf(b);
        let exact = x - y;
        let bound = if r.is_zero() { g } else { g.max(ulp32(r)) };
        let err = exact - r.to_f64();
        prop_assert!(err.abs() <= bound + slack(exact), "{a:?} - {b:?} = {r:?}");
        if (a.exp() as i32 + b.exp() as i32).abs() < 125 {
            let r = a.mpyf(b);
            let exact = x * y;
            let err = exact - r.to_f64();
            prop_assert!(err >= -slack(exact) && err < ulp32(r) + slack(exact), "{a:?}·{b:?} = {r:?}");
        }
    }

    #[test]
    fn negf_absf_are_exact(x in in_range(-126, 126)) {
        prop_assert_eq!(x.negf().to_f64(), -x.to_f64());
        prop_assert_eq!(x.absf().to_f64(), x.to_f64().abs());
        prop_assert_eq!(x.negf().negf(), x);
    }

    #[test]
    fn rnd_and_stf_bounds(x in in_range(-120, 120)) {
        let u = ulp32(x);
        let r = x.rnd();
        prop_assert_eq!(r.man() & 0xFF, 0);
        let d = (r.to_f64() - x.to_f64()) / u;
        prop_assert!(d > -128.0 && d <= 128.0, "RND {x:?} → {r:?}");
        let s = F40::from_single(x.to_single());
        let t = (x.to_f64() - s.to_f64()) / u;
        prop_assert!((0.0..256.0).contains(&t), "STF {x:?} → {s:?}");
    }

    #[test]
    fn fix_is_floor(x in in_range(-40, 30)) {
        prop_assert_eq!(x.fix() as f64, x.to_f64().floor());
    }

    #[test]
    fn float_is_exact(i in any::<i32>()) {
        prop_assert_eq!(F40::float(i).to_f64(), i as f64);
        prop_assert_eq!(F40::float(i).fix(), i);
    }

    #[test]
    fn norm_keeps_the_value(e in -90i8..100, m in any::<u32>()) {
        // NORM's operand: the mantissa field as a signed 1.31 number (implied bit =
        // sign bit), User's Guide reading (facts §5.3).
        let x = F40::from_parts(e, m);
        let v = (m as i32) as f64 * 2f64.powi(e as i32 - 31);
        let r = x.norm();
        prop_assert_eq!(r.to_f64(), v);
    }

    #[test]
    fn cmpf_order_is_the_instruction(a in any_f40(), b in any_f40()) {
        let f = a.cmpf_flags(b);
        let want = if f.z() {
            core::cmp::Ordering::Equal
        } else if f.n() {
            core::cmp::Ordering::Less
        } else {
            core::cmp::Ordering::Greater
        };
        prop_assert_eq!(a.partial_cmp(&b), Some(want));
    }

    #[test]
    fn cmpf_order_is_exact_above_2_pow_minus_96(a in in_range(-96, 127), b in in_range(-96, 127)) {
        prop_assert_eq!(a.partial_cmp(&b), a.to_f64().partial_cmp(&b.to_f64()));
        // Also near equality.
        let c = F40::from_parts(a.exp(), a.man() ^ 1);
        prop_assert_eq!(a.partial_cmp(&c), a.to_f64().partial_cmp(&c.to_f64()));
    }

    #[test]
    fn cmpf_with_tiny_operands(a in in_range(-128, -90), b in in_range(-128, -90)) {
        // Below 2^−96 the order is the instruction's (tested above); wherever the
        // difference does not underflow it is the exact order.
        let (_, f) = a.subf_flags(b);
        if !f.uf() {
            prop_assert_eq!(a.partial_cmp(&b), a.to_f64().partial_cmp(&b.to_f64()));
        }
    }

    #[test]
    fn fast_and_flag_paths_agree(a in any_f40(), b in any_f40()) {
        prop_assert_eq!(a.addf(b), a.addf_flags(b).0);
        prop_assert_eq!(a.subf(b), a.subf_flags(b).0);
        prop_assert_eq!(a.mpyf(b), a.mpyf_flags(b).0);
        prop_assert_eq!(a + b, a.addf(b));
        prop_assert_eq!(a - b, a.subf(b));
        prop_assert_eq!(a * b, a.mpyf(b));
        prop_assert_eq!(-a, a.negf_flags().0);
        prop_assert_eq!(a.rnd(), a.rnd_flags().0);
        prop_assert_eq!(a.norm(), a.norm_flags().0);
        prop_assert_eq!(a.fix(), a.fix_flags().0);
        prop_assert_eq!(a.rcpf(), a.rcpf_flags().0);
        prop_assert_eq!(a.rsqrf(), a.rsqrf_flags().0);
        prop_assert_eq!(a.absf(), a.absf_flags().0);
    }

    #[test]
    fn flags_describe_the_result(a in any_f40(), b in any_f40()) {
        for (r, f) in [a.addf_flags(b), a.subf_flags(b), a.mpyf_flags(b), a.negf_flags(), a.norm_flags()] {
            prop_assert_eq!(f.n(), r.is_negative());
            prop_assert_eq!(f.z(), r.is_zero());
            if f.v() {
                prop_assert!(r == F40::MAX || r == F40::MIN);
            }
            if f.uf() {
                prop_assert_eq!(r, F40::ZERO);
            }
            prop_assert!(!(f.v() && f.uf()));
        }
    }
}

/// ADDF / SUBF specification (facts §5.3): with `d = |ea − eb| < 32`, the
/// smaller-exponent operand's mantissa is floored to the grid of the larger exponent
/// (an arithmetic right shift) **before** the add or subtract, and the result is floored
/// once more if it carries into the next exponent; `d ≥ 32` returns the larger operand
/// (negated for a subtrahend). So ADDF floors the exact sum, while SUBF with the
/// smaller operand as subtrahend rounds the exact difference up.
fn check_add_spec(a: F40, b: F40, r: F40, sub: bool) {
    let (ma, _) = exact(a);
    let (mb, _) = exact(b);
    let (ea, eb) = (a.exp() as i32, b.exp() as i32);
    let (ehi, d) = (ea.max(eb), (ea - eb).abs());
    let op = if sub { '-' } else { '+' };
    if d >= 32 {
        let want = if ea > eb {
            a
        } else if sub {
            b.negf()
        } else {
            b
        };
        assert_eq!(r, want, "{a:?} {op} {b:?}");
        return;
    }
    let (ma, mb) = if ea >= eb {
        (ma, mb >> d)
    } else {
        (ma >> d, mb)
    };
    let t = if sub { ma - mb } else { ma + mb }; // at the grid 2^(ehi − 31)
    let want = if t == 0 {
        (0, 0)
    } else if t >= 1 << 32 || t < -(1i128 << 32) {
        (t >> 1, ehi - 30)
    } else {
        (t, ehi - 31)
    };
    assert!(
        exact_eq(exact(r), want),
        "{a:?} {op} {b:?} = {r:?}, want {want:?}"
    );
    // And ADDF is the floor of the exact sum on the result's grid.
    if !sub && !r.is_zero() {
        let (xa, ka) = exact(a);
        let (xb, kb) = exact(b);
        let k = ka.min(kb);
        let sum = (xa << (ka - k)) + (xb << (kb - k));
        let g = want.1 - k;
        assert_eq!(sum >> g, want.0, "ADDF floors the exact sum");
    }
}
