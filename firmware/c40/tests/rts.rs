//! Accuracy of the runtime-support math against `f64` (std's libm), for the C40 type,
//! `f32` and `f64`, and its cost in C40 cycles through `Metered`. Print the measured
//! figures with `cargo test -p c40 --test rts -- --nocapture`.

mod common;

use c40::rts;
use c40::{Meter, Metered, Scalar, F40};
use common::Lcg;
use std::cell::Cell;

std::thread_local! {
    static CYCLES: Cell<u64> = const { Cell::new(0) };
}

#[derive(Clone, Copy, Debug, Default)]
struct Count;
impl Meter for Count {
    fn charge(c: u32) {
        CYCLES.with(|x| x.set(x.get() + c as u64));
    }
}

/// Maximum absolute and relative error of `f` against `reference` over `n` points of
/// `[lo, hi]` (uniform, deterministic), for one scalar type. Inputs are first rounded
/// to `S` so that the error is the function's, not the argument's.
fn worst<S: Scalar>(
    f: impl Fn(S) -> S,
    reference: impl Fn(f64) -> f64,
    lo: f64,
    hi: f64,
    n: usize,
) -> (f64, f64) {
    let mut g = Lcg(42);
    let (mut abs, mut rel) = (0f64, 0f64);
    for _ in 0..n {
        let x = S::from_f64(lo + (hi - lo) * g.unit());
        let want = reference(x.to_f64());
        let got = f(x).to_f64();
        let e = (got - want).abs();
        abs = abs.max(e);
        if want != 0.0 {
            rel = rel.max(e / want.abs());
        }
    }
    (abs, rel)
}

/// (abs, rel) bounds for F40, f32, f64 respectively.
struct Case {
    name: &'static str,
    lo: f64,
    hi: f64,
    abs: [f64; 3],
    rel: [f64; 3],
}

fn check<S: Scalar>(k: usize, c: &Case, f: impl Fn(S) -> S, reference: impl Fn(f64) -> f64) {
    let (a, r) = worst(f, reference, c.lo, c.hi, 20_000);
    println!(
        "{:6} {:4} [{:>8}, {:>8}]  abs {:9.3e}  rel {:9.3e}",
        c.name,
        S::NAME,
        c.lo,
        c.hi,
        a,
        r
    );
    assert!(
        a <= c.abs[k],
        "{} {}: abs error {a:e} > {:e}",
        c.name,
        S::NAME,
        c.abs[k]
    );
    assert!(
        r <= c.rel[k],
        "{} {}: rel error {r:e} > {:e}",
        c.name,
        S::NAME,
        c.rel[k]
    );
}

macro_rules! all_types {
    ($case:expr, |$x:ident| $body:expr, $reference:expr) => {{
        let case = $case;
        check::<F40>(0, &case, |$x| $body, $reference);
        check::<f32>(1, &case, |$x| $body, $reference);
        check::<f64>(2, &case, |$x| $body, $reference);
    }};
}

const INF: f64 = f64::INFINITY;

#[test]
fn sin_cos_tan_accuracy() {
    let small = Case {
        name: "sin",
        lo: -100.0,
        hi: 100.0,
        abs: [5e-9, 3e-7, 5e-9],
        rel: [INF; 3],
    };
    all_types!(small, |x| rts::sin(x), f64::sin);
    let small = Case {
        name: "cos",
        lo: -100.0,
        hi: 100.0,
        abs: [5e-9, 3e-7, 5e-9],
        rel: [INF; 3],
    };
    all_types!(small, |x| rts::cos(x), f64::cos);
    let t = Case {
        name: "tan",
        lo: -1.5,
        hi: 1.5,
        abs: [INF; 3],
        rel: [3e-7, 1e-6, 1e-8],
    };
    all_types!(t, |x| rts::tan(x), f64::tan);
}

#[test]
fn exp_ln_pow_accuracy() {
    let e = Case {
        name: "exp",
        lo: -80.0,
        hi: 80.0,
        abs: [INF; 3],
        rel: [5e-9, 5e-7, 1e-9],
    };
    all_types!(e, |x| rts::exp(x), f64::exp);
    let l = Case {
        name: "ln",
        lo: 1e-3,
        hi: 1e3,
        abs: [1e-7, 1e-6, 5e-9],
        rel: [INF; 3],
    };
    all_types!(l, |x| rts::ln(x), f64::ln);
    // Relative error away from 1, over a wide range of magnitudes (log-uniform).
    let mut g = Lcg(7);
    let mut worst_rel = [0f64; 2];
    for _ in 0..20_000 {
        let x = 10f64.powf(-30.0 + 60.0 * g.unit());
        if (x - 1.0).abs() < 0.5 {
            continue;
        }
        let a = F40::from_f64_single(x);
        let want = a.to_f64().ln();
        worst_rel[0] = worst_rel[0].max((rts::ln(a).to_f64() - want).abs() / want.abs());
        let b = x as f32;
        let want = (b as f64).ln();
        worst_rel[1] = worst_rel[1].max((rts::ln(b) as f64 - want).abs() / want.abs());
    }
    println!(
        "ln     wide relative error (|x − 1| ≥ 0.5): c40 {:.3e}, f32 {:.3e}",
        worst_rel[0], worst_rel[1]
    );
    assert!(worst_rel[0] <= 1e-7 && worst_rel[1] <= 3e-7);
    // pow over the Phong use: base in [1e−3, 1], exponent in (0, 20].
    let mut g = Lcg(9);
    let mut w = [0f64; 3];
    for _ in 0..20_000 {
        let x = 1e-3 + (1.0 - 1e-3) * g.unit();
        let y = 20.0 * g.unit() + 1e-6;
        if x.powf(y) < 1e-30 {
            continue; // below the single range: F40 and f32 flush it to zero
        }
        let (xc, yc) = (F40::from_f64_single(x), F40::from_f64_single(y));
        let want = xc.to_f64().powf(yc.to_f64());
        w[0] = w[0].max((rts::pow(xc, yc).to_f64() - want).abs() / want);
        let (xs, ys) = (x as f32, y as f32);
        let want = (xs as f64).powf(ys as f64);
        w[1] = w[1].max((rts::pow(xs, ys) as f64 - want).abs() / want);
        let want = x.powf(y);
        w[2] = w[2].max((rts::pow(x, y) - want).abs() / want);
    }
    println!(
        "pow    rel error c40 {:.3e}  f32 {:.3e}  f64 {:.3e}",
        w[0], w[1], w[2]
    );
    assert!(w[0] <= 1e-6 && w[1] <= 1e-5 && w[2] <= 5e-8, "{w:?}");
    // The thesis's highlight exponent.
    let r = rts::pow(F40::from_f64_single(0.9), F40::from_f64_single(3.08)).to_f64();
    assert!((r - 0.9f64.powf(3.08)).abs() < 1e-6);
}

#[test]
fn floor_is_exact() {
    let mut g = Lcg(3);
    for _ in 0..10_000 {
        let x = (g.unit() - 0.5) * 1e9;
        let c = F40::from_f64_single(x);
        assert_eq!(rts::floor(c).to_f64(), c.to_f64().floor());
        let f = x as f32;
        assert_eq!(rts::floor(f), f.floor());
        assert_eq!(rts::floor(x), x.floor());
    }
    assert_eq!(rts::floor(F40::MAX), F40::MAX);
    assert_eq!(rts::floor(-3.0e10f32), -3.0e10f32);
}

#[test]
fn special_inputs_never_panic_and_are_documented() {
    for bits in [
        0u64,
        0x80_0000_0000,
        0x7F_7FFF_FFFF,
        0x7F_8000_0000,
        0x81_0000_0000,
        0x1E_1234_5678,
    ] {
        let x = F40::from_bits(bits);
        let _ = (
            rts::sin(x),
            rts::cos(x),
            rts::tan(x),
            rts::exp(x),
            rts::ln(x),
            rts::pow(x, x),
            rts::floor(x),
        );
    }
    for x in [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -0.0,
        1e308,
        -1e308,
        5e-324,
    ] {
        let _ = (
            rts::sin(x),
            rts::cos(x),
            rts::tan(x),
            rts::exp(x),
            rts::ln(x),
            rts::pow(x, 2.5),
            rts::floor(x),
        );
        let y = x as f32;
        let _ = (
            rts::sin(y),
            rts::cos(y),
            rts::tan(y),
            rts::exp(y),
            rts::ln(y),
            rts::pow(y, 2.5),
            rts::floor(y),
        );
    }
    assert_eq!(rts::exp(F40::from_f64(200.0)), F40::MAX);
    assert_eq!(rts::exp(F40::from_f64(-200.0)), F40::ZERO);
    assert_eq!(rts::exp(1000.0f64), f64::INFINITY);
    assert!(rts::ln(-1.0f64) < -3e38);
    assert_eq!(rts::pow(0.0f64, -1.0), 3.402_823_466_385_288_6e38);
    assert!((rts::ln(1e-300f64) - 1e-300f64.ln()).abs() < 1e-6);
    assert!((rts::ln(1e300f64) - 1e300f64.ln()).abs() < 1e-6);
}

/// C40 cycles one call costs through `Metered<F40, _>`.
fn cycles(f: impl Fn(Metered<F40, Count>) -> Metered<F40, Count>, x: f64) -> u64 {
    let x = Metered::<F40, Count>::new(F40::from_f64_single(x));
    CYCLES.with(|c| c.set(0));
    let _ = f(x);
    CYCLES.with(|c| c.get())
}

#[test]
fn op_counts_are_modest() {
    type M = Metered<F40, Count>;
    let table: &[(&str, fn(M) -> M, f64, u64)] = &[
        ("sin", rts::sin, 1.0, 30),
        ("cos", rts::cos, 1.0, 30),
        ("sin", rts::sin, 100.0, 30),
        ("tan", rts::tan, 1.0, 62),
        ("exp", rts::exp, 1.0, 50),
        ("exp", rts::exp, -20.0, 50),
        ("ln", rts::ln, 0.3, 85),
        ("ln", rts::ln, 1e20, 85),
        ("ln", rts::ln, 1e-30, 85),
        ("floor", rts::floor, -2.5, 5),
        (
            "pow",
            |x| rts::pow(x, M::new(F40::from_f64_single(3.08))),
            0.9,
            120,
        ),
    ];
    for &(name, f, x, bound) in table {
        let n = cycles(f, x);
        println!("{name:6}({x}) = {n} cycles");
        assert!(n <= bound, "{name}({x}): {n} cycles > {bound}");
    }
}
