//! RCPF/RSQRF seed accuracy, and the error of division, reciprocal and square root
//! against the number of Newton–Raphson steps (the table of `docs/number-formats.md`;
//! print it with `cargo test -p c40 --test nr -- --nocapture`).

mod common;

use c40::{Scalar, F40};
use common::*;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, ..ProptestConfig::default() })]

    #[test]
    fn rcpf_seed_is_8_bits(x in in_range(-126, 126)) {
        let s = x.rcpf();
        prop_assert_eq!(s.man() & 0x7F_FFFF, 0, "8 fraction bits");
        // s has 9 significant bits and x 33: the product is exact in f64.
        let p = s.to_f64() * x.to_f64();
        prop_assert!((p - 1.0).abs() < 2f64.powi(-8), "{x:?} → {s:?}: {p}");
        // The model: 1/x floored to 8 fraction bits (two's complement).
        if x.is_negative() {
            prop_assert!((1.0..1.0 + 2f64.powi(-8)).contains(&p));
        } else {
            prop_assert!(p > 1.0 - 2f64.powi(-8) && p <= 1.0);
        }
    }

    #[test]
    fn rsqrf_seed_is_8_bits(x in in_range(-127, 127).prop_map(|x| F40::from_parts(x.exp(), x.man() & 0x7FFF_FFFF))) {
        let s = x.rsqrf();
        prop_assert_eq!(s.man() & 0x7F_FFFF, 0, "8 fraction bits");
        // s²·x is exact in f64 (18 + 33 bits), and s·√x ∈ (1 − 2^−8, 1].
        let q = s.to_f64() * s.to_f64() * x.to_f64();
        let lo = (1.0 - 2f64.powi(-8)) * (1.0 - 2f64.powi(-8));
        prop_assert!(q > lo && q <= 1.0, "{x:?} → {s:?}: {q}");
    }

    #[test]
    fn runtime_division_and_sqrt_are_within_one_single_ulp(a in in_range(-60, 60), b in in_range(-60, 60)) {
        // The runtime's two steps and RND (the `/`, `recip` and `sqrt` of `Scalar`).
        let q = a / b;
        let exact = a.to_f64() / b.to_f64();
        prop_assert!((q.to_f64() - exact).abs() <= ulp_of(exact, 23), "{a:?}/{b:?} = {q:?}");
        let r = <F40 as Scalar>::recip(b);
        let exact = 1.0 / b.to_f64();
        prop_assert!((r.to_f64() - exact).abs() <= ulp_of(exact, 23), "1/{b:?} = {r:?}");
        let v = a.absf();
        let s = <F40 as Scalar>::sqrt(v);
        let exact = v.to_f64().sqrt();
        prop_assert!((s.to_f64() - exact).abs() <= ulp_of(exact, 23), "√{v:?} = {s:?}");
    }
}

/// Maximum errors over a deterministic sample: (division, reciprocal, square root),
/// each in single-precision ulps of the exact result's binade, and the reciprocal
/// iteration before its RND in ulp32.
fn measure(steps: u32, n: usize) -> [f64; 4] {
    let mut g = Lcg(0x5EED + steps as u64);
    let mut worst = [0f64; 4];
    for _ in 0..n {
        let a = g.f40(-30, 30);
        let b = g.f40(-30, 30);
        let exact = a.to_f64() / b.to_f64();
        let e = (a.div_nr(b, steps).to_f64() - exact).abs() / ulp_of(exact, 23);
        worst[0] = worst[0].max(e);
        let exact = 1.0 / b.to_f64();
        let e = (b.recip_nr(steps).to_f64() - exact).abs() / ulp_of(exact, 23);
        worst[1] = worst[1].max(e);
        let v = b.absf();
        let exact = v.to_f64().sqrt();
        let e = (v.sqrt_nr(steps).to_f64() - exact).abs() / ulp_of(exact, 23);
        worst[2] = worst[2].max(e);
        // The iteration itself, before RND: the same sequence through the public ops.
        let mut x = b.rcpf();
        for _ in 0..steps {
            x = x.mpyf(F40::from_f64(2.0).subf(b.mpyf(x)));
        }
        let e = (x.to_f64() - exact_recip(b)).abs() / ulp_of(exact_recip(b), 31);
        worst[3] = worst[3].max(e);
    }
    worst
}

fn exact_recip(b: F40) -> f64 {
    1.0 / b.to_f64()
}

#[test]
fn error_versus_newton_raphson_steps() {
    const N: usize = 200_000;
    // Upper bounds (single ulps, and ulp32 for the iteration before RND), each a little
    // above the measured maximum; the table printed below is what docs/ quotes.
    let bounds: [[f64; 4]; 4] = [
        [65536.0, 32768.0, 65536.0, 2f64.powi(23)], // 0 steps: the 8-bit seed itself
        [260.0, 130.0, 400.0, 33_000.0],            // 1 step: ≈ 16 bits
        [0.53, 0.53, 0.53, 6.0],                    // 2 steps: the runtime's choice
        [0.53, 0.53, 0.53, 6.0],                    // 3 steps: no better than 2
    ];
    println!("| NR steps | a/b (single ulps) | 1/b (single ulps) | √v (single ulps) | 1/b before RND (ulp32) |");
    println!("|---|---|---|---|---|");
    for steps in 0..4 {
        let w = measure(steps, N);
        println!(
            "| {steps} | {:.4} | {:.4} | {:.4} | {:.4} |",
            w[0], w[1], w[2], w[3]
        );
        for k in 0..4 {
            assert!(
                w[k] <= bounds[steps as usize][k],
                "steps {steps}, column {k}: {} > {}",
                w[k],
                bounds[steps as usize][k]
            );
        }
    }
    // Each step improves on the previous one until MPYF's truncation is the limit.
    assert!(measure(1, 1000)[3] < measure(0, 1000)[3] / 100.0);
    assert!(measure(2, 1000)[3] < measure(1, 1000)[3] / 1000.0);
}
