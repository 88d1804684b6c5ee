//! Throughput of the bit-exact C40 arithmetic against native `f64` on one core.
//!
//! `cargo bench -p c40 --bench f40`. Every benchmark processes arrays of `N`
//! deterministic pseudo-random operands and reports elements per second; the figures
//! and the machine go into `docs/results.md` ("## f40-throughput"). Target
//! (`targets.md`, f40-throughput): ≥ 150 million C40 add plus multiply operations per
//! second on one core.
//!
//! * `add`, `mul`, `div`, `sqrt`: one operation per element, independent elements
//!   (throughput-bound).
//! * `mul_add`: `a·b + c` per element, independent elements: 2 operations per element
//!   (throughput is reported per element, so operations/s = 2 × elements/s).
//! * `mul_add_chain`: `acc = acc·a + b`, a dependent chain (latency-bound), 2 operations
//!   per element.

use c40::{Scalar, F40};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;

const N: usize = 4096;

/// A deterministic generator (64-bit LCG, high bits), so every run sees the same data.
struct Lcg(u64);
impl Lcg {
    fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

struct Data<S> {
    a: Vec<S>,
    b: Vec<S>,
    c: Vec<S>,
    out: Vec<S>,
}

fn data<S: Scalar>(seed: u64) -> Data<S> {
    let mut g = Lcg(seed);
    let mut v = |lo, hi| {
        (0..N)
            .map(|_| S::from_f64(g.range(lo, hi)))
            .collect::<Vec<S>>()
    };
    let a = v(0.5, 1.0); // multipliers of the chain stay below 1: it never overflows
    let b = v(-1000.0, 1000.0);
    let c = v(-1.0, 1.0);
    Data {
        a,
        b,
        c,
        out: vec![S::zero(); N],
    }
}

fn bench_type<S: Scalar>(c: &mut Criterion, name: &str) {
    let mut d = data::<S>(1);
    // Positive operands for sqrt; values whose magnitude varies over a few binades.
    let pos: Vec<S> = d.b.iter().map(|&x| x.abs() + S::one()).collect();

    let mut g = c.benchmark_group(format!("{name}"));
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("add", |bch| {
        bch.iter(|| {
            let (a, b) = (black_box(&d.a), black_box(&d.b));
            for i in 0..N {
                d.out[i] = a[i] + b[i];
            }
            black_box(&d.out);
        })
    });
    g.bench_function("mul", |bch| {
        bch.iter(|| {
            let (a, b) = (black_box(&d.a), black_box(&d.b));
            for i in 0..N {
                d.out[i] = a[i] * b[i];
            }
            black_box(&d.out);
        })
    });
    g.bench_function("div", |bch| {
        bch.iter(|| {
            let (a, b) = (black_box(&d.b), black_box(&pos));
            for i in 0..N {
                d.out[i] = a[i] / b[i];
            }
            black_box(&d.out);
        })
    });
    g.bench_function("sqrt", |bch| {
        bch.iter(|| {
            let a = black_box(&pos);
            for i in 0..N {
                d.out[i] = a[i].sqrt();
            }
            black_box(&d.out);
        })
    });
    g.bench_function("mul_add", |bch| {
        bch.iter(|| {
            let (a, b, cc) = (black_box(&d.a), black_box(&d.b), black_box(&d.c));
            for i in 0..N {
                d.out[i] = a[i] * b[i] + cc[i];
            }
            black_box(&d.out);
        })
    });
    g.bench_function("mul_add_chain", |bch| {
        bch.iter(|| {
            let (a, cc) = (black_box(&d.a), black_box(&d.c));
            let mut acc = S::zero();
            for i in 0..N {
                acc = acc * a[i] + cc[i];
            }
            black_box(acc)
        })
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    bench_type::<F40>(c, "c40");
    bench_type::<f64>(c, "f64");
}

criterion_group! {
    name = f40;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = benches
}
criterion_main!(f40);
