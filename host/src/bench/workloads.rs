//! The thesis-20 measurements: speed and fidelity (timed emulator at each quantum, the
//! functional backend beside it), and image accuracy, number formats, network sizes and
//! the calibration question.

use super::model::{
    median, AccuracySection, Calibration, FormatPoint, ProcessorPoint, QuantumPoint, SpeedSection,
};
use super::Config;
use crate::image::Image;
use crate::reference;
use crate::run::{self, Backend, RunOptions, RunSummary, ScalarKind};
use c40_sim::time::CYCLES_PER_SECOND;
use std::time::Instant;

/// The thesis's T: one processor, seconds (§6.1.2).
pub const THESIS_T_SECONDS: f64 = 8.5;

fn options(cfg: &Config, workers: u32, frames: u32) -> RunOptions {
    RunOptions {
        workers: Some(workers),
        frames: Some(frames),
        size: Some((cfg.width, cfg.height)),
        out: None,
        progress: false,
        ..RunOptions::default()
    }
}

/// Host CPU seconds (user + system, every thread) this process has used so far, from
/// `/proc/self/stat` (clock ticks of 1/100 s); 0 where there is no such file.
pub fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // The command name (field 2) is in parentheses and may hold spaces.
    let Some(rest) = stat.rfind(')').map(|i| &stat[i + 1..]) else {
        return 0.0;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    // After the name: state is field 3, utime field 14, stime field 15.
    let tick = |i: usize| {
        f.get(i - 3)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (tick(14) + tick(15)) / 100.0
}

fn go(o: &RunOptions, what: &str) -> Result<RunSummary, String> {
    go_cpu(o, what).map(|(s, _)| s)
}

/// A run and the host CPU seconds it took.
fn go_cpu(o: &RunOptions, what: &str) -> Result<(RunSummary, f64), String> {
    // In whole clock ticks: their difference over 100 is a short decimal, which the
    // bench file's JSON keeps exactly.
    let ticks = || (cpu_seconds() * 100.0).round() as u64;
    let c0 = ticks();
    let r = run::run(o).map_err(|e| format!("{what}: {e}"))?;
    Ok((r, ticks().saturating_sub(c0) as f64 / 100.0))
}

/// What the speed rounds collect.
#[derive(Default)]
struct SpeedRuns {
    functional: Vec<f64>,
    functional_cpu: Vec<f64>,
    pairs: Vec<f64>,
    paired_timed: Vec<f64>,
    paired_cpu: Vec<f64>,
    errors: Vec<String>,
    done: usize,
}

/// One round's functional run (f64, no timing), and when the functional backend cannot
/// run the animation, frame 1 of it paired with a timed frame-1 run right after. Returns
/// the functional wall time when it covered the workload's frames.
fn functional_round(
    cfg: &Config,
    default: u64,
    total: usize,
    overhead_frames: &mut u32,
    acc: &mut SpeedRuns,
) -> Option<f64> {
    let mut fwall = None;
    loop {
        let mut o = options(cfg, 3, *overhead_frames);
        o.backend = Backend::Functional;
        o.scalar = ScalarKind::F64;
        match go_cpu(&o, &format!("functional f64, {overhead_frames} frame(s)")) {
            Ok((s, cpu)) => {
                let w = s.report.host.wall_seconds;
                acc.functional_cpu.push(cpu);
                cfg.say(&format!(
                    "[speed {}/{total}] functional f64, {overhead_frames} frame(s): wall {w:.2} s",
                    acc.done + 1
                ));
                acc.functional.push(w);
                fwall = Some(w);
            }
            Err(e) if *overhead_frames > 1 => {
                acc.errors.push(format!(
                    "{e} — the overhead pairs are measured on frame 1 instead"
                ));
                *overhead_frames = 1;
                continue;
            }
            Err(e) => acc.errors.push(e),
        }
        break;
    }
    acc.done += 1;
    if *overhead_frames != cfg.frames {
        if let Some(fw) = fwall {
            let mut o = options(cfg, 3, *overhead_frames);
            o.quantum = Some(default);
            match go_cpu(&o, "timed c40, frame 1 (overhead pair)") {
                Ok((s, cpu)) => {
                    let w = s.report.host.wall_seconds;
                    acc.paired_cpu.push(cpu);
                    cfg.say(&format!(
                        "[speed] timed c40 quantum {default}, {overhead_frames} frame(s) (overhead pair): wall {w:.2} s, ratio {:.2}",
                        w / fw.max(1e-9)
                    ));
                    acc.paired_timed.push(w);
                    if fw > 0.0 {
                        acc.pairs.push(w / fw);
                    }
                }
                Err(e) => acc.errors.push(e),
            }
        }
    }
    fwall.filter(|_| *overhead_frames == cfg.frames)
}

/// Speed and fidelity: per round, the functional run (f64) and the timed run (C40) at
/// each quantum, so that every ratio compares runs made side by side. Odd rounds run
/// in the reverse order (the quanta from the largest down to the default, then the
/// functional run), so that no quantum always comes first or last after a build or a
/// cold cache; the default and the functional run stay neighbours, the overhead pair.
pub fn speed(cfg: &Config) -> SpeedSection {
    // The quantum `ppds run` gives this workload (thesis-20 on the PPDS, whole memories,
    // at the bench's image size).
    let pixels = u64::from(cfg.width) * u64::from(cfg.height);
    let default = crate::run::topology_for_workers(3).map_or(c40_sim::DEFAULT_QUANTUM, |t| {
        crate::run::plan_quantum(&t, &crate::run::VmPlan::whole("thesis-20"), pixels).0
    });
    let mut quanta = cfg.quanta.clone();
    quanta.push(c40_sim::WORD_TIME);
    quanta.push(default);
    quanta.sort_unstable();
    quanta.dedup();
    let reference = c40_sim::WORD_TIME;
    // Default first after the functional run: the overhead pair runs back to back.
    let mut order = vec![default];
    order.extend(quanta.iter().copied().filter(|&q| q != default));
    let mut points: Vec<QuantumPoint> = quanta
        .iter()
        .map(|&q| QuantumPoint {
            quantum: q,
            ..QuantumPoint::default()
        })
        .collect();
    let mut acc = SpeedRuns::default();
    let total = cfg.runs * (quanta.len() + 1);
    // The functional runs' frames: the workload's, unless the functional backend fails
    // on the animation; then frame 1, paired with a timed frame-1 run right after it.
    let mut overhead_frames = cfg.frames;
    for round in 0..cfg.runs {
        let reverse = round % 2 == 1;
        let mut fwall = if reverse {
            None
        } else {
            functional_round(cfg, default, total, &mut overhead_frames, &mut acc)
        };
        let mut default_wall = None;
        let round_order: Vec<u64> = if reverse {
            order.iter().rev().copied().collect()
        } else {
            order.clone()
        };
        for &q in &round_order {
            let mut o = options(cfg, 3, cfg.frames);
            o.quantum = Some(q);
            acc.done += 1;
            let Some(p) = points.iter_mut().find(|p| p.quantum == q) else {
                continue;
            };
            match go_cpu(&o, &format!("timed c40 quantum {q}")) {
                Ok((s, cpu)) => {
                    let h = &s.report.host;
                    cfg.say(&format!(
                        "[speed {}/{total}] timed c40 quantum {q}: emulated {:.3} s, wall {:.2} s, CPU {cpu:.2} s, RTF {:.2}",
                        acc.done, h.emulated_seconds, h.wall_seconds, h.real_time_factor
                    ));
                    p.cpu_seconds.push(cpu);
                    let cycles: Vec<u64> = s.report.frames.iter().map(|f| f.cycles).collect();
                    if round == 0 {
                        p.frame_cycles = cycles;
                        p.emulated_seconds = h.emulated_seconds;
                    } else if p.frame_cycles != cycles {
                        acc.errors.push(format!(
                            "quantum {q}: round {} gave other frame times than round 1 (the emulator should be deterministic)",
                            round + 1
                        ));
                    }
                    p.wall_seconds.push(h.wall_seconds);
                    if q == default {
                        default_wall = Some(h.wall_seconds);
                    }
                }
                Err(e) => acc.errors.push(e),
            }
        }
        if reverse {
            fwall = functional_round(cfg, default, total, &mut overhead_frames, &mut acc);
        }
        if let (Some(fw), Some(dw)) = (fwall, default_wall) {
            if fw > 0.0 {
                acc.pairs.push(dw / fw);
            }
        }
    }
    let SpeedRuns {
        functional,
        functional_cpu,
        pairs,
        paired_timed,
        paired_cpu,
        mut errors,
        ..
    } = acc;
    let ref_cycles = points
        .iter()
        .find(|p| p.quantum == reference)
        .map(|p| p.frame_cycles.clone())
        .unwrap_or_default();
    for p in &mut points {
        p.wall_median = median(&p.wall_seconds);
        p.cpu_median = median(&p.cpu_seconds);
        p.real_time_factor = if p.wall_median > 0.0 {
            p.emulated_seconds / p.wall_median
        } else {
            0.0
        };
        let errs: Vec<f64> = p
            .frame_cycles
            .iter()
            .zip(&ref_cycles)
            .map(|(&c, &r)| (c as f64 - r as f64).abs() / (r as f64).max(1.0) * 100.0)
            .collect();
        p.max_frame_error_pct = errs.iter().copied().fold(0.0, f64::max);
        p.mean_frame_error_pct = if errs.is_empty() {
            0.0
        } else {
            errs.iter().sum::<f64>() / errs.len() as f64
        };
        if p.frame_cycles.len() != ref_cycles.len() && !p.frame_cycles.is_empty() {
            errors.push(format!(
                "quantum {}: {} frames against the reference's {}",
                p.quantum,
                p.frame_cycles.len(),
                ref_cycles.len()
            ));
        }
    }
    SpeedSection {
        meta: Default::default(),
        workload: cfg.workload(3, cfg.frames),
        reference_quantum: reference,
        default_quantum: default,
        quanta: points,
        functional_wall_median: median(&functional),
        functional_wall_seconds: functional,
        overhead_pairs: pairs,
        overhead_frames,
        overhead_timed_wall_seconds: paired_timed,
        overhead_timed_cpu_seconds: paired_cpu,
        functional_cpu_seconds: functional_cpu,
        errors,
    }
}

fn compare(img: &Image, reference: &Image) -> (Option<f64>, usize, u8) {
    match img.compare(reference) {
        Ok(c) => (
            c.psnr.is_finite().then_some(c.psnr),
            c.differing,
            c.max_diff,
        ),
        Err(_) => (Some(0.0), img.data().len(), 255),
    }
}

/// The reference renderer's frame 1 of thesis-20 at the configured size, and its wall
/// seconds.
pub fn reference_frame(cfg: &Config) -> Result<(Image, f64), String> {
    let (scene, _, _) = run::load_scene(None).map_err(|e| e.to_string())?;
    let t = Instant::now();
    let img = reference::render(
        &scene,
        cfg.width,
        cfg.height,
        &reference::Options::default(),
    );
    Ok((img, t.elapsed().as_secs_f64()))
}

/// Image accuracy (frame 1 against the reference renderer), the three number formats on
/// both backends, 1–3 workers (bit-identity, Figure 28) and the calibration.
pub fn accuracy(cfg: &Config) -> AccuracySection {
    let mut errors = Vec::new();
    let (reference, ref_wall) = match reference_frame(cfg) {
        Ok(r) => r,
        Err(e) => {
            return AccuracySection {
                errors: vec![format!("the reference renderer: {e}")],
                ..AccuracySection::default()
            }
        }
    };
    cfg.say(&format!(
        "[accuracy] reference renderer {}x{}: {ref_wall:.2} s",
        cfg.width, cfg.height
    ));
    let mut formats = Vec::new();
    for backend in [Backend::Timed, Backend::Functional] {
        for scalar in [ScalarKind::C40, ScalarKind::F32, ScalarKind::F64] {
            let mut walls = Vec::new();
            let mut cpus = Vec::new();
            let mut point = None;
            for _ in 0..cfg.runs {
                let mut o = options(cfg, 3, 1);
                o.scalar = scalar;
                o.backend = backend;
                o.keep_frames = true;
                match go_cpu(&o, &format!("frame 1, {scalar} {backend}")) {
                    Ok((s, cpu)) => {
                        walls.push(s.report.host.wall_seconds);
                        cpus.push(cpu);
                        if point.is_none() {
                            let (psnr, differing, max_diff) = s
                                .frames
                                .first()
                                .map(|f| compare(&f.image, &reference))
                                .unwrap_or((Some(0.0), 0, 255));
                            point = Some(FormatPoint {
                                scalar: scalar.name().into(),
                                backend: backend.name().into(),
                                wall_seconds: 0.0,
                                cpu_seconds: 0.0,
                                emulated_seconds: (backend == Backend::Timed)
                                    .then(|| s.report.frames.first().map_or(0.0, |f| f.seconds)),
                                psnr_db: psnr,
                                differing,
                                max_diff,
                            });
                        }
                    }
                    Err(e) => {
                        errors.push(e);
                        break;
                    }
                }
            }
            if let Some(mut p) = point {
                p.wall_seconds = median(&walls);
                p.cpu_seconds = median(&cpus);
                cfg.say(&format!(
                    "[accuracy] frame 1 {scalar} {backend}: wall {:.2} s, CPU {:.2} s, PSNR {}, {} pixels differ",
                    p.wall_seconds,
                    p.cpu_seconds,
                    p.psnr_db.map_or("inf".into(), |v| format!("{v:.1} dB")),
                    p.differing
                ));
                formats.push(p);
            }
        }
    }
    let mut processors = Vec::new();
    let mut images: Vec<(u32, Vec<Image>)> = Vec::new();
    let mut calibration = None;
    for workers in [1u32, 2, 3] {
        let mut o = options(cfg, workers, cfg.frames);
        o.keep_frames = true;
        match go(&o, &format!("{workers} workers")) {
            Ok(s) => {
                let r = &s.report;
                let secs: Vec<f64> = r.frames.iter().map(|f| f.seconds).collect();
                let later: Vec<&crate::report::Period> = r.frames.iter().skip(1).collect();
                let later = if later.is_empty() {
                    r.frames.iter().collect()
                } else {
                    later
                };
                let n = later.len().max(1) as f64;
                let mean = later.iter().map(|f| f.seconds).sum::<f64>() / n;
                let pct = |f: &dyn Fn(&crate::report::Period) -> f64| {
                    later
                        .iter()
                        .map(|p| f(p) / (p.cycles as f64).max(1.0))
                        .sum::<f64>()
                        / n
                        * 100.0
                };
                let p = ProcessorPoint {
                    workers,
                    frame_seconds: secs,
                    mean_later_seconds: mean,
                    worker_compute_pct: pct(&|p| p.split.worker_compute),
                    printer_port_pct: pct(&|p| p.printer_port.busy_cycles as f64),
                    wall_seconds: r.host.wall_seconds,
                };
                cfg.say(&format!(
                    "[accuracy] {workers} worker(s), {} frames: {mean:.3} s per later frame, wall {:.1} s",
                    r.frames.len(),
                    r.host.wall_seconds
                ));
                if workers == 1 {
                    if let Some(f) = later.first() {
                        calibration = Some(Calibration {
                            one_worker_frame_seconds: f.seconds,
                            one_worker_compute_seconds: f.split.worker_compute
                                / CYCLES_PER_SECOND as f64,
                            printer_port_seconds: f.printer_port.bytes_over_rate_seconds,
                            thesis_t_seconds: THESIS_T_SECONDS,
                            ratio: f.seconds / THESIS_T_SECONDS,
                            width: cfg.width,
                            height: cfg.height,
                        });
                    }
                }
                processors.push(p);
                images.push((workers, s.frames.into_iter().map(|f| f.image).collect()));
            }
            Err(e) => errors.push(e),
        }
    }
    let mut differences = Vec::new();
    if let Some((w0, base)) = images.last() {
        for (w, imgs) in &images[..images.len() - 1] {
            if imgs.len() != base.len() {
                differences.push(format!(
                    "{w} workers gave {} frames, {w0} workers {}",
                    imgs.len(),
                    base.len()
                ));
            }
            for (k, (a, b)) in imgs.iter().zip(base).enumerate() {
                if a != b {
                    let d = a.compare(b).map_or(a.data().len(), |c| c.differing);
                    differences.push(format!(
                        "frame {}: {w} vs {w0} workers, {d} pixels differ",
                        k + 1
                    ));
                }
            }
        }
    }
    AccuracySection {
        meta: Default::default(),
        workload: cfg.workload(3, cfg.frames),
        reference_wall_seconds: ref_wall,
        formats,
        identical_across_workers: images.len() == 3 && differences.is_empty(),
        worker_differences: differences,
        processors,
        calibration,
        errors,
    }
}
