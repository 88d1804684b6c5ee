//! Where the numerical methods fail: division and square root against the number of
//! Newton–Raphson steps, the ray–sphere test far from the origin and at grazing angles,
//! and shadow acne against the self-intersection epsilon — each in C40 arithmetic and in
//! IEEE `f64` (and `f32` where it tells something).

use super::model::{AcneRow, NrRow, SphereRow, StabilitySection};
use super::Config;
use crate::run::{self, Backend, RunOptions, ScalarKind};
use c40::cost::op;
use c40::{Scalar, F40};

/// A deterministic generator (64-bit LCG, high bits).
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    /// `±m·2^e`, `m ∈ [1, 2)`, `e` uniform in `lo..hi`, rounded to the C40's registers.
    fn operand(&mut self, lo: i32, hi: i32, positive: bool) -> F40 {
        let e = lo + ((self.unit() * (hi - lo) as f64) as i32).min(hi - lo - 1);
        let m = 1.0 + self.unit();
        let s = if positive || self.unit() < 0.5 {
            1.0
        } else {
            -1.0
        };
        F40::from_f64(s * m * 2f64.powi(e))
    }
}

/// One ulp of a single-precision mantissa (23 fraction bits) in `x`'s binade.
fn single_ulp(x: f64) -> f64 {
    2f64.powi(x.abs().log2().floor() as i32 - 23)
}

/// One ulp of `f64` at `x`.
fn f64_ulp(x: f64) -> f64 {
    2f64.powi(x.abs().log2().floor() as i32 - 52)
}

fn bits(rel: f64) -> f64 {
    if rel <= 0.0 {
        53.0
    } else {
        (-rel.log2()).min(53.0)
    }
}

/// The Newton–Raphson table: C40 (`F40::div_nr`, `recip_nr`, `sqrt_nr`: the runtime's
/// bit-exact sequences) and the same iteration from the same 8-bit seeds in `f64`.
pub fn newton_raphson(operands: u32) -> Vec<NrRow> {
    let mut rows = Vec::new();
    for op_name in ["a/b", "1/b", "sqrt"] {
        for steps in 0..=3u32 {
            let mut g = Lcg(0x5eed + steps as u64);
            let (mut c_max, mut c_sum, mut c_rel) = (0.0f64, 0.0f64, 0.0f64);
            let (mut f_max, mut f_rel) = (0.0f64, 0.0f64);
            for _ in 0..operands {
                let a = g.operand(-30, 30, false);
                let b = g.operand(-30, 30, op_name == "sqrt");
                let (exact, c40, f) = match op_name {
                    "a/b" => {
                        let exact = a.to_f64() / b.to_f64();
                        let mut x = b.rcpf().to_f64();
                        for _ in 0..steps {
                            x *= 2.0 - b.to_f64() * x;
                        }
                        (exact, a.div_nr(b, steps).to_f64(), a.to_f64() * x)
                    }
                    "1/b" => {
                        let exact = 1.0 / b.to_f64();
                        let mut x = b.rcpf().to_f64();
                        for _ in 0..steps {
                            x *= 2.0 - b.to_f64() * x;
                        }
                        (exact, b.recip_nr(steps).to_f64(), x)
                    }
                    _ => {
                        let v = b.to_f64();
                        let exact = v.sqrt();
                        let mut y = b.rsqrf().to_f64();
                        let h = 0.5 * v;
                        for _ in 0..steps {
                            y *= 1.5 - h * y * y;
                        }
                        (exact, b.sqrt_nr(steps).to_f64(), v * y)
                    }
                };
                let ce = (c40 - exact).abs();
                c_max = c_max.max(ce / single_ulp(exact));
                c_sum += ce / single_ulp(exact);
                c_rel = c_rel.max(ce / exact.abs());
                let fe = (f - exact).abs();
                f_max = f_max.max(fe / f64_ulp(exact));
                f_rel = f_rel.max(fe / exact.abs());
            }
            rows.push(NrRow {
                op: op_name.into(),
                steps,
                c40_max_single_ulps: c_max,
                c40_mean_single_ulps: c_sum / operands.max(1) as f64,
                c40_bits: bits(c_rel),
                f64_max_ulps: f_max,
                f64_bits: bits(f_rel),
                c40_cycles: match op_name {
                    "a/b" => op::div_cycles(steps),
                    "1/b" => op::recip_cycles(steps),
                    _ => op::sqrt_cycles(steps),
                } as u64,
            });
        }
    }
    rows
}

type V3 = [f64; 3];

/// The value as memory holds it (STF for the C40: truncated to single precision).
fn stored<S: Scalar>(x: f64) -> S {
    S::from_words(S::from_f64(x).to_words())
}

/// The firmware's sphere test (`ppds_raytrace` `prim::sphere_hit`, evaluated in `S`):
/// the direction normalised in `S` (`v · (1/|v|)`, as `Vec3::normalize`), `a = D·D`,
/// `disc = b² − a·(V·V − r²)`, `t = (b − √disc)/a`. With `unit_a` the contract's form
/// (`a = 1` assumed). Returns `t` and the hit point, in `f64`.
fn sphere_hit<S: Scalar>(o: V3, dir: V3, c: V3, r: f64, unit_a: bool) -> Option<(f64, V3)> {
    let o: [S; 3] = o.map(stored::<S>);
    let c: [S; 3] = c.map(stored::<S>);
    let r2: S = stored::<S>(r * r);
    let d: [S; 3] = dir.map(S::from_f64);
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let rcp = S::one() / len;
    let d = d.map(|x| x * rcp);
    let v = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
    let dot = |p: &[S; 3], q: &[S; 3]| p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
    let a = if unit_a { S::one() } else { dot(&d, &d) };
    let b = dot(&v, &d);
    let disc = b * b - a * (dot(&v, &v) - r2);
    if disc < S::zero() {
        return None;
    }
    let t = (b - disc.sqrt()) / a;
    let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
    Some((t.to_f64(), p.map(|x| x.to_f64())))
}

fn unit(v: V3) -> V3 {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// One case: `rays` random directions; the sphere (radius 1) at `distance` along each,
/// offset sideways by `1 − grazing` radii. Exact `t` and the surface distance of the
/// hit are computed in `f64` from the inputs as `S` stores them, with the
/// cancellation-free geometric form.
fn sphere_case<S: Scalar>(
    case: &str,
    distance: f64,
    grazing: f64,
    rays: u32,
    unit_a: bool,
    name: &str,
) -> SphereRow {
    let mut g = Lcg(0xC40 + (distance as u64) + (grazing * 1e9) as u64);
    let r = 1.0;
    let eps = 1e-4;
    let mut row = SphereRow {
        case: case.into(),
        distance,
        grazing,
        scalar: name.into(),
        rays,
        ..SphereRow::default()
    };
    for _ in 0..rays {
        let o = [g.unit() * 20.0 - 10.0, g.unit() * 20.0 - 10.0, 60.0];
        let dir = [g.unit() - 0.5, g.unit() - 0.5, -1.0];
        let du = unit(dir);
        let side = unit(cross(du, [0.3, 1.0, 0.1]));
        let off = r * (1.0 - grazing);
        let c = [0, 1, 2].map(|k| o[k] + distance * du[k] + off * side[k]);
        // The inputs as this arithmetic stores them, exactly, in f64: the error measured
        // is the arithmetic's, not the input's rounding.
        let of = o.map(|x| stored::<S>(x).to_f64());
        let cf = c.map(|x| stored::<S>(x).to_f64());
        let dir_f = dir.map(|x| S::from_f64(x).to_f64());
        let d = unit(dir_f);
        let v = [cf[0] - of[0], cf[1] - of[1], cf[2] - of[2]];
        let b = v[0] * d[0] + v[1] * d[1] + v[2] * d[2];
        let perp = [v[0] - b * d[0], v[1] - b * d[1], v[2] - b * d[2]];
        let p2 = perp[0] * perp[0] + perp[1] * perp[1] + perp[2] * perp[2];
        let r2 = stored::<S>(r * r).to_f64();
        let h2 = (r2.sqrt() - p2.sqrt()) * (r2.sqrt() + p2.sqrt());
        if h2 < 0.0 {
            continue; // the stored inputs miss: not a case
        }
        let t_exact = b - h2.sqrt();
        match sphere_hit::<S>(o, dir, c, r, unit_a) {
            None => row.misses += 1,
            Some((t, p)) => {
                let e = (t - t_exact).abs();
                row.max_t_error = row.max_t_error.max(e);
                row.max_rel_t_error = row.max_rel_t_error.max(e / t_exact.abs());
                let q = [p[0] - cf[0], p[1] - cf[1], p[2] - cf[2]];
                let dist = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt() - r2.sqrt();
                if dist < -eps {
                    row.inside_by_more_than_eps += 1;
                }
            }
        }
    }
    row
}

/// The ray–sphere table: head-on at growing distances, and grazing at thesis-20's
/// camera distance (60), for C40, `f32` and `f64`, with the firmware's form (`a = D·D`)
/// and the contract's (`a = 1`).
pub fn spheres(rays: u32) -> Vec<SphereRow> {
    let mut rows = Vec::new();
    let mut each = |case: &str, d: f64, gz: f64| {
        for unit_a in [false, true] {
            let suffix = if unit_a { " (a = 1)" } else { "" };
            rows.push(sphere_case::<F40>(
                case,
                d,
                gz,
                rays,
                unit_a,
                &format!("c40{suffix}"),
            ));
            rows.push(sphere_case::<f32>(
                case,
                d,
                gz,
                rays,
                unit_a,
                &format!("f32{suffix}"),
            ));
            rows.push(sphere_case::<f64>(
                case,
                d,
                gz,
                rays,
                unit_a,
                &format!("f64{suffix}"),
            ));
        }
    };
    for d in [10.0, 100.0, 1e3, 1e4, 1e5] {
        each("far", d, 1.0);
    }
    for gz in [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6] {
        each("grazing", 60.0, gz);
    }
    rows
}

/// Shadow acne: frame 1 of thesis-20 on the functional backend at each ε, in each
/// format, against the reference renderer at its ε = 1e-4.
pub fn acne(cfg: &Config, size: (u32, u32), errors: &mut Vec<String>) -> Vec<AcneRow> {
    let (scene, _, _) = match run::load_scene(None) {
        Ok(s) => s,
        Err(e) => {
            errors.push(e.to_string());
            return Vec::new();
        }
    };
    let reference = crate::reference::render(
        &scene,
        size.0,
        size.1,
        &crate::reference::Options::default(),
    );
    let mut rows = Vec::new();
    for eps in [0.0, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1] {
        for scalar in [ScalarKind::C40, ScalarKind::F32, ScalarKind::F64] {
            let o = RunOptions {
                frames: Some(1),
                size: Some(size),
                scalar,
                backend: Backend::Functional,
                epsilon: eps,
                keep_frames: true,
                ..RunOptions::default()
            };
            match run::run(&o) {
                Ok(s) => {
                    let Some(f) = s.frames.first() else {
                        errors.push(format!("acne ε {eps} {scalar}: no frame"));
                        continue;
                    };
                    let (psnr, differing, max_diff) = match f.image.compare(&reference) {
                        Ok(c) => (
                            c.psnr.is_finite().then_some(c.psnr),
                            c.differing,
                            c.max_diff,
                        ),
                        Err(e) => {
                            errors.push(format!("acne ε {eps} {scalar}: {e}"));
                            continue;
                        }
                    };
                    let darker = f
                        .image
                        .data()
                        .iter()
                        .zip(reference.data())
                        .filter(|(a, b)| (**a as i32) < (**b as i32) - 8)
                        .count();
                    cfg.say(&format!(
                        "[stability] acne ε {eps:e} {scalar}: {differing} pixels differ, {darker} darker"
                    ));
                    rows.push(AcneRow {
                        epsilon: eps,
                        scalar: scalar.name().into(),
                        differing,
                        max_diff,
                        psnr_db: psnr,
                        darker,
                    });
                }
                Err(e) => errors.push(format!("acne ε {eps} {scalar}: {e}")),
            }
        }
    }
    rows
}

/// The whole section.
pub fn stability(cfg: &Config) -> StabilitySection {
    let operands = if cfg.quick { 20_000 } else { 200_000 };
    let rays = if cfg.quick { 2_000 } else { 20_000 };
    cfg.say(&format!(
        "[stability] Newton–Raphson, {operands} operands per row; ray–sphere, {rays} rays per row"
    ));
    let nr = newton_raphson(operands);
    let sphere = spheres(rays);
    let size = if cfg.quick { (160, 120) } else { (640, 480) };
    let mut errors = Vec::new();
    let acne = acne(cfg, size, &mut errors);
    StabilitySection {
        meta: Default::default(),
        nr_operands: operands,
        nr,
        sphere,
        acne_size: size,
        acne,
        errors,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_steps_reach_single_precision_and_f64_keeps_converging() {
        let rows = newton_raphson(2000);
        let get = |op: &str, s: u32| rows.iter().find(|r| r.op == op && r.steps == s).unwrap();
        for op in ["a/b", "1/b", "sqrt"] {
            assert!(get(op, 0).c40_bits < 9.5, "{op}: the seed has 8 bits");
            assert!(get(op, 1).c40_bits > 14.0 && get(op, 1).c40_bits < 19.0);
            assert!(get(op, 2).c40_max_single_ulps <= 1.0, "{op}");
            // f64 doubles its bits each step until 53.
            assert!(get(op, 3).f64_bits > 50.0, "{op}: {}", get(op, 3).f64_bits);
            assert!(get(op, 2).f64_bits < 36.0);
        }
        assert_eq!(get("a/b", 2).c40_cycles, 17);
        assert_eq!(get("sqrt", 2).c40_cycles, 20);
    }

    #[test]
    fn the_sphere_test_degrades_far_away_and_f64_does_not() {
        let c40 = sphere_case::<F40>("far", 1e4, 1.0, 200, false, "c40");
        let f64r = sphere_case::<f64>("far", 1e4, 1.0, 200, false, "f64");
        assert!(c40.max_rel_t_error > 1e-8, "{c40:?}");
        assert!(f64r.max_rel_t_error < 1e-9, "{f64r:?}");
        let near = sphere_case::<F40>("far", 10.0, 1.0, 200, false, "c40");
        assert_eq!(near.misses, 0);
        assert!(near.max_rel_t_error < 1e-6, "{near:?}");
    }
}
