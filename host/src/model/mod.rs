//! `ppds model fit`: the communication cost models of `docs/cost-model.md` ("The
//! communication cost model"), fitted to sweep results (`ppds sweep`) and tested on runs
//! not used for fitting.
//!
//! * **Equation 5** of the thesis (§6.1.2): `Q = T/P + S·Z·(P−1)·(1 − coherence)`, with
//!   `T` the time of the same frame on one processor and `S` found as footnote 13 says:
//!   the equation solved for `S` at every measured frame (the thesis had 9), and the
//!   expected value (the mean) taken. The first frame is left out (footnote 12) unless
//!   [`FitOptions::from_frame`] says otherwise. `T` is an input of the equation, not a
//!   parameter: it is the group's single-worker time, from a training run when there is
//!   one, else from the group's held-out single-worker run.
//! * **The resource model** ([`Resource`]): a frame takes as long as its busiest resource
//!   — `Q = max(printer port, worker)`. The printer-port term is the bytes the port
//!   carries in the frame (both ways: it is half-duplex) times its cycles per byte,
//!   measured on the traces' printer-port bytes. The worker term is the compute of its
//!   share of the pixels (compute per pixel measured on the training runs at that worker
//!   count, or the nearest one), the greedy scheduler's tail (the last block, thesis
//!   §4.4.2's blocks are handed out on request), the Hockney cost `α + β·n` of every
//!   message hop a worker waits for (`RQ`/`PACK` per block, `REQMEM`/`OBJR` per remote
//!   memory) with α and β of each message type fitted to the hops the traces recorded
//!   (`sweep::tracestats`), and the drain of the last block's pixels through the
//!   printer port.
//!
//! Both models predict each frame of a test run from what the run's configuration and
//! its counts say — the worker count `P`, the scene's objects `Z`, the frame's measured
//! coherence (Equation 5) or its pixel, block, byte and message counts (the resource
//! model); neither sees a test run's times.

pub mod chart;
pub mod cli;

use crate::sweep::tracestats::TypeStats;
use crate::sweep::{self, RunResult, SceneChoice};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// H1 cycles per second.
const HZ: f64 = c40_sim::time::CYCLES_PER_SECOND as f64;

/// One measured frame: what the models see and what they must predict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point {
    /// The run's result id.
    pub run: String,
    /// Whether the run is in the training set.
    pub train: bool,
    /// The group of runs that share everything but the network (scene, size, speed,
    /// coherence, seed, scalar): `T` comes from the group's single-worker run.
    pub group: String,
    /// The frame (from 1).
    pub frame: u32,
    /// Workers: the thesis's P (its root is dedicated, footnote 15).
    pub workers: usize,
    /// The topology's name.
    pub topology: String,
    /// Objects in the scene: the thesis's Z.
    pub objects: usize,
    /// The measured frame time, seconds: the thesis's Q.
    pub seconds: f64,
    /// Pixels traced in the frame (by the root's frames).
    pub pixels: u64,
    /// Pixels in the image.
    pub image_pixels: u64,
    /// Frame-to-frame coherence: 1 − traced ÷ image pixels (thesis §6.1).
    pub coherence: f64,
    /// Words the printer port carried to the PC in the frame (bytes ÷ 4).
    pub words_to_pc: f64,
    /// Bytes the printer port carried in the frame, both ways.
    pub printer_bytes: f64,
    /// Blocks traced.
    pub blocks: u64,
    /// Σ worker compute cycles in the frame.
    pub worker_compute: f64,
    /// The busiest worker's compute cycles.
    pub worker_compute_max: f64,
    /// Messages and words of each type, over all hops.
    pub messages: BTreeMap<String, (u64, u64)>,
}

/// Reads result files; directories are read for their `*.json` files (sorted).
///
/// # Errors
/// A file that cannot be read or is not a sweep result (naming the file).
pub fn read_results(paths: &[PathBuf]) -> Result<Vec<RunResult>, String> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: cannot read: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|x| x.extension().is_some_and(|e| e == "json"))
                .collect();
            v.sort();
            files.extend(v);
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        return Err("no result files (give sweep result files or directories)".into());
    }
    files.iter().map(|f| sweep::read_result(f)).collect()
}

fn objects_of(r: &RunResult) -> usize {
    match (&r.config.scene, r.config.objects) {
        (SceneChoice::Thesis20, Some(n)) => n as usize,
        (SceneChoice::Thesis20, None) => 20,
        (SceneChoice::File(p), _) => crate::nff::read_file(p)
            .map(|s| s.scene.objects.len())
            .unwrap_or(0),
    }
}

/// The group key of a run: everything but the network.
pub fn group_of(r: &RunResult) -> String {
    let c = &r.config;
    format!(
        "{} {}x{} speed {} {} seed {} {}",
        c.scene_name(),
        c.size.0,
        c.size.1,
        c.speed,
        if c.coherence { "coherence" } else { "full" },
        c.seed,
        c.scalar
    )
}

fn u(v: &serde_json::Value, k: &str) -> u64 {
    v.get(k).and_then(|x| x.as_u64()).unwrap_or(0)
}

/// The frames of the results as points. Frames of failed runs that the PC received in
/// full are kept (a run that deadlocked in frame 3 measured frames 1 and 2).
pub fn points(results: &[RunResult], train: &dyn Fn(&RunResult) -> bool) -> Vec<Point> {
    let mut out = Vec::new();
    for r in results {
        let Some(rep) = &r.report else { continue };
        let Some(frames) = rep.get("frames").and_then(|f| f.as_array()) else {
            continue;
        };
        let image = r.config.size.0 as u64 * r.config.size.1 as u64;
        let z = objects_of(r);
        let is_train = train(r);
        for f in frames {
            let nodes = f.get("nodes").and_then(|n| n.as_array());
            let workers: Vec<&serde_json::Value> = nodes
                .map(|n| {
                    n.iter()
                        .filter(|x| x.get("role").and_then(|r| r.as_str()) == Some("worker"))
                        .collect()
                })
                .unwrap_or_default();
            let pixels: u64 = workers.iter().map(|w| u(w, "pixels")).sum();
            let blocks: u64 = workers.iter().map(|w| u(w, "blocks")).sum();
            let comp: Vec<f64> = workers.iter().map(|w| u(w, "compute") as f64).collect();
            let mut messages = BTreeMap::new();
            if let Some(ms) = f.get("messages").and_then(|m| m.as_array()) {
                for m in ms {
                    if let Some(t) = m.get("type").and_then(|t| t.as_str()) {
                        messages.insert(t.to_string(), (u(m, "messages"), u(m, "words")));
                    }
                }
            }
            let seconds = f.get("seconds").and_then(|s| s.as_f64()).unwrap_or(0.0);
            let to_pc = f
                .get("printer_port")
                .map(|p| u(p, "bytes_to_pc"))
                .unwrap_or(0);
            let both = f
                .get("printer_port")
                .map(|p| u(p, "bytes_to_pc") + u(p, "bytes_to_board"))
                .unwrap_or(0);
            if seconds <= 0.0 || image == 0 {
                continue;
            }
            out.push(Point {
                run: r.id.clone(),
                train: is_train,
                group: group_of(r),
                frame: u(f, "frame") as u32,
                workers: r.config.worker_count(),
                topology: r.config.topology_name.clone(),
                objects: z,
                seconds,
                pixels,
                image_pixels: image,
                coherence: 1.0 - (pixels as f64 / image as f64).min(1.0),
                words_to_pc: to_pc as f64 / 4.0,
                printer_bytes: both as f64,
                blocks,
                worker_compute: comp.iter().sum(),
                worker_compute_max: comp.iter().cloned().fold(0.0, f64::max),
                messages,
            });
        }
    }
    out
}

/// What a fit counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct FitOptions {
    /// The first frame counted (2: the thesis left frame 1, which loads the scene, out of
    /// its averages, footnote 12; 1 counts it too, for runs that stopped after frame 1).
    pub from_frame: u32,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { from_frame: 2 }
    }
}

/// `T` of each group: the mean time of its single-worker frames from `from_frame` on,
/// from the training runs where the group has one, else from its held-out ones (`T` is
/// an input of Equation 5, as the coherence is). Returns T and whether it came from
/// training runs.
pub fn single_worker_times(points: &[Point], from_frame: u32) -> BTreeMap<String, (f64, bool)> {
    let mut acc: BTreeMap<String, [(f64, f64); 2]> = BTreeMap::new();
    for p in points
        .iter()
        .filter(|p| p.workers == 1 && p.frame >= from_frame)
    {
        let e = &mut acc.entry(p.group.clone()).or_default()[usize::from(p.train)];
        e.0 += p.seconds;
        e.1 += 1.0;
    }
    acc.into_iter()
        .map(|(g, [test, train])| {
            if train.1 > 0.0 {
                (g, (train.0 / train.1, true))
            } else {
                (g, (test.0 / test.1.max(1.0), false))
            }
        })
        .collect()
}

/// Equation 5 fitted as footnote 13 says.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Eq5 {
    /// The expected value of the per-frame S values, seconds per object.
    pub s: f64,
    /// Their standard deviation.
    pub s_std: f64,
    /// How many S values (counted frames of training runs with P > 1 and coherence < 1).
    pub n: usize,
    /// T per group, seconds.
    pub t: BTreeMap<String, f64>,
    /// The groups whose T came from a held-out single-worker run.
    pub t_held_out: Vec<String>,
    /// T of each frame of a group, where its single-worker run has that frame: the same
    /// frame (the same seeded motion, so the same pixels to trace) on one processor. A
    /// prediction uses it, and the group's mean T for frames the single-worker run lacks.
    #[serde(skip)]
    pub t_frame: BTreeMap<(String, u32), f64>,
    /// The S values, with the run and frame each came from.
    pub values: Vec<(String, u32, f64)>,
}

impl Eq5 {
    /// Fits S on the training points (frames from `from_frame`, P > 1).
    pub fn fit(points: &[Point], from_frame: u32) -> Eq5 {
        let tt = single_worker_times(points, from_frame);
        let t: BTreeMap<String, f64> = tt.iter().map(|(g, (v, _))| (g.clone(), *v)).collect();
        let t_held_out = tt
            .iter()
            .filter(|(_, (_, train))| !train)
            .map(|(g, _)| g.clone())
            .collect();
        // Per frame: from the same runs the group's T came from.
        let mut tf: BTreeMap<(String, u32), (f64, f64)> = BTreeMap::new();
        for p in points.iter().filter(|p| {
            p.workers == 1
                && p.frame >= from_frame
                && tt.get(&p.group).is_some_and(|x| x.1 == p.train)
        }) {
            let e = tf.entry((p.group.clone(), p.frame)).or_default();
            e.0 += p.seconds;
            e.1 += 1.0;
        }
        let t_frame: BTreeMap<(String, u32), f64> =
            tf.into_iter().map(|(k, (a, n))| (k, a / n)).collect();
        let mut values = Vec::new();
        for p in points
            .iter()
            .filter(|p| p.train && p.workers > 1 && p.frame >= from_frame)
        {
            let Some(&tg) = t_frame
                .get(&(p.group.clone(), p.frame))
                .or_else(|| t.get(&p.group))
            else {
                continue;
            };
            let pp = p.workers as f64;
            let d = p.objects as f64 * (pp - 1.0) * (1.0 - p.coherence);
            if d > 0.0 {
                values.push((p.run.clone(), p.frame, (p.seconds - tg / pp) / d));
            }
        }
        let n = values.len();
        let s = if n > 0 {
            values.iter().map(|v| v.2).sum::<f64>() / n as f64
        } else {
            0.0
        };
        let s_std = if n > 1 {
            (values.iter().map(|v| (v.2 - s).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Eq5 {
            s,
            s_std,
            n,
            t,
            t_held_out,
            t_frame,
            values,
        }
    }

    /// Q = T/P + S·Z·(P−1)·(1 − c), for a frame of `group` (None without its T).
    pub fn predict_for(&self, group: &str, p: f64, z: f64, coherence: f64) -> Option<f64> {
        let t = *self.t.get(group)?;
        Some(t / p + self.s * z * (p - 1.0) * (1.0 - coherence))
    }

    /// The prediction for a measured frame: with the same frame's single-worker time
    /// where there is one.
    pub fn predict(&self, pt: &Point) -> Option<f64> {
        let p = pt.workers as f64;
        match self.t_frame.get(&(pt.group.clone(), pt.frame)) {
            Some(&t) => Some(t / p + self.s * pt.objects as f64 * (p - 1.0) * (1.0 - pt.coherence)),
            None => self.predict_for(&pt.group, p, pt.objects as f64, pt.coherence),
        }
    }
}

/// A straight line `t = α + β·n` (cycles against words) fitted to one message type's
/// hops: the transfer time of a hop (end − start less the cycles its words waited for
/// the receiver) where the trace statistics keep the stall sums, else the whole hop
/// time; and the mean stall per hop beside it (queueing, not transfer).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Hockney {
    /// The type.
    pub kind: String,
    /// Hops fitted.
    pub hops: u64,
    /// Cycles per hop at zero words.
    pub alpha: f64,
    /// Cycles per word.
    pub beta: f64,
    /// The mean words per hop.
    pub mean_words: f64,
    /// The mean cycles a hop's words waited for the receiver.
    pub stall: f64,
    /// Whether α and β fit the transfer time without the stalls.
    pub transfer_only: bool,
}

/// Least squares of t on n from the sums; with one length only (no slope to see), β is
/// `pooled_beta` and α the mean hop time less β·n.
pub fn hockney_from(s: &TypeStats, pooled_beta: f64) -> Hockney {
    let n = s.messages as f64;
    let sw = s.words as f64;
    let (st, swt) = match s.words_stall {
        Some(ws) => (s.cycles.saturating_sub(s.stall) as f64, s.words_cycles - ws),
        None => (s.cycles as f64, s.words_cycles),
    };
    let den = n * s.words_sq - sw * sw;
    let (alpha, beta) = if n >= 2.0 && den > 1e-9 * n * s.words_sq.max(1.0) {
        let b = (n * swt - sw * st) / den;
        ((st - b * sw) / n, b)
    } else if n > 0.0 {
        ((st - pooled_beta * sw) / n, pooled_beta)
    } else {
        (0.0, pooled_beta)
    };
    Hockney {
        kind: s.kind.clone(),
        hops: s.messages,
        alpha,
        beta,
        mean_words: if n > 0.0 { sw / n } else { 0.0 },
        stall: if n > 0.0 && s.words_stall.is_some() {
            s.stall as f64 / n
        } else {
            0.0
        },
        transfer_only: s.words_stall.is_some(),
    }
}

/// The common slope of several types' lines, each with its own intercept (least squares
/// on the within-type deviations): the cycles a word adds to a hop, whatever the type.
/// `None` when no type has messages of different lengths.
pub fn pooled_slope(types: &[&TypeStats]) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for s in types {
        let n = s.messages as f64;
        if n < 2.0 {
            continue;
        }
        let sw = s.words as f64;
        let (st, swt) = match s.words_stall {
            Some(ws) => (s.cycles.saturating_sub(s.stall) as f64, s.words_cycles - ws),
            None => (s.cycles as f64, s.words_cycles),
        };
        num += swt - sw * st / n;
        den += s.words_sq - sw * sw / n;
    }
    (den > 1e-9).then(|| num / den)
}

/// The message types a worker waits for, per block and per remote memory.
pub const CRITICAL: [&str; 4] = ["RQ", "PACK", "REQMEM", "OBJR"];

/// The resource model's parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Resource {
    /// Printer-port cycles per byte (Σ cycles ÷ Σ bytes of the traces' printer-port
    /// bytes, both ways).
    pub printer_cycles_per_byte: f64,
    /// Card-link cycles per word to the PC (the traces' IMAGE hops on the card link), for
    /// comparison: four bytes and the card's handling.
    pub printer_cycles_per_word: f64,
    /// Hockney α, β of each message type on comm-port links (from the traces).
    pub hockney: Vec<Hockney>,
    /// The common β of the comm-port hops whose lengths vary (`pooled_slope`), cycles
    /// per word (for comparison: DMA-sent messages move slower than the wire).
    pub pooled_beta: f64,
    /// The link's word time, cycles (the β of types whose messages all have one length).
    pub wire_beta: f64,
    /// Worker compute cycles per traced pixel, by worker count (all training runs).
    pub cycles_per_pixel: BTreeMap<usize, f64>,
    /// The same per group of runs (scene, size, speed, coherence, seed, scalar): the
    /// prediction uses its group's figure at the nearest worker count, and the figure
    /// of all training runs for a group with no training frame.
    pub group_cycles_per_pixel: BTreeMap<String, BTreeMap<usize, f64>>,
    /// Busiest ÷ mean worker compute, by worker count (training runs; reported, not used:
    /// a printer-bound run hands its blocks out unevenly without costing time).
    pub imbalance: BTreeMap<usize, f64>,
    /// Traced runs the α, β and printer figures come from.
    pub traced_runs: usize,
}

/// What the resource model predicts for a frame, term by term (seconds).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Terms {
    /// Printer-port bytes × its cycles per byte.
    pub printer: f64,
    /// The workers' compute: their share, W/P.
    pub compute: f64,
    /// The greedy scheduler's tail: (1 − 1/P) of a mean block's compute.
    pub tail: f64,
    /// The messages a worker waits for, per worker.
    pub messages: f64,
    /// The last block's pixels through the printer port after the workers finish.
    pub drain: f64,
    /// max(printer, compute + tail + messages + drain).
    pub total: f64,
}

fn nearest(m: &BTreeMap<usize, f64>, k: usize) -> Option<f64> {
    m.iter()
        .min_by_key(|(x, _)| (x.abs_diff(k), **x))
        .map(|(_, v)| *v)
}

/// Per message type, hop counts and words over a frame: type → (hops, words).
pub type Counts = BTreeMap<String, (u64, u64)>;

impl Resource {
    /// Derives the parameters: α, β and the printer port's cycles per byte from the
    /// traced training runs, compute per pixel from the training frames.
    pub fn fit(
        results: &[RunResult],
        points: &[Point],
        train: &dyn Fn(&RunResult) -> bool,
        from_frame: u32,
    ) -> Resource {
        let mut by: BTreeMap<(bool, String), TypeStats> = BTreeMap::new();
        let mut traced = 0;
        let (mut pbytes, mut pcycles) = (0u64, 0u64);
        for r in results.iter().filter(|r| train(r)) {
            if let Some(t) = &r.trace {
                traced += 1;
                pbytes += t.printer_bytes;
                pcycles = pcycles.saturating_add(t.printer_cycles);
                for s in &t.types {
                    by.entry((s.card, s.kind.clone()))
                        .or_insert_with(|| TypeStats {
                            kind: s.kind.clone(),
                            card: s.card,
                            ..TypeStats::default()
                        })
                        .merge(s);
                }
            }
        }
        // The slope for types whose messages all have one length (no slope to see): the
        // link's word time, as the runs' reports give it (5 cycles at the default timing).
        let wire_beta = results
            .iter()
            .filter_map(|r| {
                r.report
                    .as_ref()?
                    .pointer("/run/link_word_cycles")?
                    .as_f64()
            })
            .next()
            .unwrap_or(5.0);
        let link: Vec<&TypeStats> = by.iter().filter(|((c, _), _)| !c).map(|(_, s)| s).collect();
        let pooled_beta = pooled_slope(&link).unwrap_or(wire_beta);
        let hockney = by
            .iter()
            .filter(|((card, _), _)| !card)
            .map(|(_, s)| hockney_from(s, wire_beta))
            .collect();
        // No trace: the nominal rate.
        let nominal_byte = HZ / crate::pc::card::PRINTER_PORT_BYTES_PER_SECOND as f64;
        let printer_cycles_per_byte = if pbytes > 0 {
            pcycles as f64 / pbytes as f64
        } else {
            nominal_byte
        };
        let printer_cycles_per_word = by
            .get(&(true, "IMAGE".to_string()))
            .filter(|s| s.words > 0)
            .map_or(4.0 * nominal_byte, |s| s.cycles as f64 / s.words as f64);
        let mut cpp: BTreeMap<usize, (f64, f64)> = BTreeMap::new();
        let mut gcpp: BTreeMap<String, BTreeMap<usize, (f64, f64)>> = BTreeMap::new();
        let mut imb: BTreeMap<usize, (f64, f64)> = BTreeMap::new();
        for p in points
            .iter()
            .filter(|p| p.train && p.frame >= from_frame && p.pixels > 0)
        {
            let e = cpp.entry(p.workers).or_default();
            e.0 += p.worker_compute;
            e.1 += p.pixels as f64;
            let e = gcpp
                .entry(p.group.clone())
                .or_default()
                .entry(p.workers)
                .or_default();
            e.0 += p.worker_compute;
            e.1 += p.pixels as f64;
            if p.worker_compute > 0.0 {
                let i = imb.entry(p.workers).or_default();
                i.0 += p.worker_compute_max / (p.worker_compute / p.workers as f64);
                i.1 += 1.0;
            }
        }
        Resource {
            printer_cycles_per_byte,
            printer_cycles_per_word,
            hockney,
            pooled_beta,
            wire_beta,
            cycles_per_pixel: cpp.into_iter().map(|(k, (a, b))| (k, a / b)).collect(),
            group_cycles_per_pixel: gcpp
                .into_iter()
                .map(|(g, m)| (g, m.into_iter().map(|(k, (a, b))| (k, a / b)).collect()))
                .collect(),
            imbalance: imb.into_iter().map(|(k, (a, b))| (k, a / b)).collect(),
            traced_runs: traced,
        }
    }

    /// α (with the mean stall: the worker waits for both) and β of a type.
    fn hop(&self, kind: &str) -> (f64, f64) {
        self.hockney
            .iter()
            .find(|h| h.kind == kind)
            .map_or((0.0, self.wire_beta), |h| (h.alpha + h.stall, h.beta))
    }

    /// Compute cycles per pixel for `group` at `p` workers: the group's own figure at
    /// the nearest trained worker count, else that of all training runs.
    pub fn cycles_per_pixel_for(&self, group: &str, p: usize) -> Option<f64> {
        self.group_cycles_per_pixel
            .get(group)
            .and_then(|m| nearest(m, p))
            .or_else(|| nearest(&self.cycles_per_pixel, p))
    }

    /// The terms for a frame of `group` with `p` workers, `pixels` traced in `blocks`
    /// blocks, `printer_bytes` on the printer port and `messages` (type → (hops,
    /// words)). `None` without a compute-per-pixel figure (no training frame).
    pub fn terms(
        &self,
        group: &str,
        p: usize,
        pixels: f64,
        blocks: f64,
        printer_bytes: f64,
        messages: &Counts,
    ) -> Option<Terms> {
        let cpp = self.cycles_per_pixel_for(group, p)?;
        let pw = p.max(1) as f64;
        let printer = printer_bytes * self.printer_cycles_per_byte / HZ;
        let work = cpp * pixels / HZ;
        let compute = work / pw;
        let block = if blocks > 0.0 { work / blocks } else { 0.0 };
        let tail = block * (1.0 - 1.0 / pw);
        let mut msg = 0.0;
        for k in CRITICAL {
            if let Some(&(n, w)) = messages.get(k) {
                let (a, b) = self.hop(k);
                msg += (a * n as f64 + b * w as f64) / pw;
            }
        }
        let messages = msg / HZ;
        // The last block's pixels, one word each, still to cross the printer port.
        let drain = if blocks > 0.0 {
            4.0 * pixels / blocks * self.printer_cycles_per_byte / HZ
        } else {
            0.0
        };
        Some(Terms {
            printer,
            compute,
            tail,
            messages,
            drain,
            total: printer.max(compute + tail + messages + drain),
        })
    }

    /// The prediction for a measured frame.
    pub fn predict(&self, pt: &Point) -> Option<Terms> {
        self.terms(
            &pt.group,
            pt.workers,
            pt.pixels as f64,
            pt.blocks as f64,
            pt.printer_bytes,
            &pt.messages,
        )
    }
}

/// Errors of a model on a set of frames.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Errors {
    /// Frames predicted.
    pub n: usize,
    /// Median |predicted − measured| ÷ measured, %.
    pub median_abs_pct: f64,
    /// Mean of the same, %.
    pub mean_abs_pct: f64,
    /// Largest of the same, %.
    pub max_abs_pct: f64,
    /// Root mean square of predicted − measured, seconds.
    pub rmse: f64,
}

impl Errors {
    /// From (measured, predicted) pairs.
    pub fn of(pairs: &[(f64, f64)]) -> Errors {
        if pairs.is_empty() {
            return Errors::default();
        }
        let mut pct: Vec<f64> = pairs
            .iter()
            .map(|(m, p)| ((p - m) / m).abs() * 100.0)
            .collect();
        pct.sort_by(f64::total_cmp);
        let n = pct.len();
        let median = if n % 2 == 1 {
            pct[n / 2]
        } else {
            (pct[n / 2 - 1] + pct[n / 2]) / 2.0
        };
        Errors {
            n,
            median_abs_pct: median,
            mean_abs_pct: pct.iter().sum::<f64>() / n as f64,
            max_abs_pct: pct[n - 1],
            rmse: (pairs.iter().map(|(m, p)| (p - m).powi(2)).sum::<f64>() / n as f64).sqrt(),
        }
    }
}

/// One frame's measured and predicted times.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Residual {
    /// The run.
    pub run: String,
    /// The frame.
    pub frame: u32,
    /// Workers.
    pub workers: usize,
    /// Training or test.
    pub train: bool,
    /// Measured seconds.
    pub measured: f64,
    /// Equation 5's prediction.
    pub eq5: Option<f64>,
    /// The resource model's prediction, term by term.
    pub resource: Option<Terms>,
}

/// One message type's share of a run's link traffic (from its trace).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TypeShare {
    /// The type.
    pub kind: String,
    /// Hops per frame (messages × links crossed).
    pub hops_per_frame: f64,
    /// Words per frame over all hops.
    pub words_per_frame: f64,
    /// Share of all comm-port link words, %.
    pub word_share_pct: f64,
    /// Σ hop time per frame (link busy time, stalls included), seconds.
    pub hop_seconds_per_frame: f64,
}

/// Which messages fill a traced run's comm-port links.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Traffic {
    /// The run.
    pub run: String,
    /// Its topology.
    pub topology: String,
    /// Workers.
    pub workers: usize,
    /// Frames the trace covers (the PC received).
    pub frames: u32,
    /// Printer-port busy seconds per frame (from the trace).
    pub printer_seconds_per_frame: f64,
    /// Types by word share, largest first.
    pub types: Vec<TypeShare>,
}

/// The traffic of each traced result.
pub fn traffic(results: &[RunResult]) -> Vec<Traffic> {
    let mut out = Vec::new();
    for r in results {
        let Some(t) = &r.trace else { continue };
        let frames = r
            .report
            .as_ref()
            .and_then(|v| v.pointer("/outcome/frames_completed")?.as_u64())
            .unwrap_or(0)
            .max(1) as f64;
        let link: Vec<&TypeStats> = t.types.iter().filter(|s| !s.card).collect();
        let total: f64 = link.iter().map(|s| s.words as f64).sum::<f64>().max(1.0);
        let mut types: Vec<TypeShare> = link
            .iter()
            .map(|s| TypeShare {
                kind: s.kind.clone(),
                hops_per_frame: s.messages as f64 / frames,
                words_per_frame: s.words as f64 / frames,
                word_share_pct: s.words as f64 / total * 100.0,
                hop_seconds_per_frame: s.cycles as f64 / HZ / frames,
            })
            .collect();
        types.sort_by(|a, b| b.words_per_frame.total_cmp(&a.words_per_frame));
        out.push(Traffic {
            run: r.id.clone(),
            topology: r.config.topology_name.clone(),
            workers: r.config.worker_count(),
            frames: frames as u32,
            printer_seconds_per_frame: t.printer_cycles as f64 / HZ / frames,
            types,
        });
    }
    out
}

/// A fit and its evaluation (`ppds model fit`'s JSON).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fit {
    /// `ppds-model-fit`.
    pub format: &'static str,
    /// Result files read.
    pub runs: usize,
    /// How runs were split.
    pub split: String,
    /// What was counted.
    pub options: FitOptions,
    /// Equation 5.
    pub eq5: Eq5,
    /// The resource model.
    pub resource: Resource,
    /// Errors on training frames (counted frames, P > 1): (Equation 5, resource).
    pub train_errors: (Errors, Errors),
    /// Errors on held-out frames (counted frames, P > 1), on the frames both models
    /// predict.
    pub test_errors: (Errors, Errors),
    /// Every frame.
    pub residuals: Vec<Residual>,
    /// Which messages fill the links of each traced run.
    pub traffic: Vec<Traffic>,
}

/// A rule that puts runs in the training set: `KEY=VALUES` clauses separated by `;`,
/// values by `,` (`seed=0;workers=1-3`); a run is taken when every clause holds. Keys:
/// `seed`, `workers`, `speed`, `frames`, `objects`, `topology`, `scene`, `size`,
/// `coherence` (`on`/`off`). An empty rule takes every run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Split {
    clauses: Vec<(String, Vec<String>)>,
}

/// The keys of a `--train` rule.
pub(crate) const KEYS: [&str; 9] = [
    "seed",
    "workers",
    "speed",
    "frames",
    "objects",
    "topology",
    "scene",
    "size",
    "coherence",
];

impl Split {
    /// Parses a rule.
    ///
    /// # Errors
    /// An unknown key or a clause without `=`.
    pub fn parse(s: &str) -> Result<Split, String> {
        let mut clauses = Vec::new();
        for c in s.split(';').map(str::trim).filter(|c| !c.is_empty()) {
            let (k, v) = c
                .split_once('=')
                .ok_or_else(|| format!("--train {c:?}: write KEY=VALUES, for example seed=0"))?;
            let k = k.trim();
            if !KEYS.contains(&k) {
                return Err(format!(
                    "--train: unknown key {k:?} (one of {})",
                    KEYS.join(", ")
                ));
            }
            if v.trim().is_empty() {
                return Err(format!("--train {c:?}: no values after ="));
            }
            let vals: Vec<String> = if matches!(k, "seed" | "workers" | "frames" | "objects") {
                crate::trace::parse_list(v)
                    .map_err(|e| format!("--train {k}: {e}"))?
                    .into_iter()
                    .map(|x| x.to_string())
                    .collect()
            } else {
                v.split(',').map(|x| x.trim().to_string()).collect()
            };
            if k == "coherence" {
                if let Some(bad) = vals.iter().find(|x| !matches!(x.as_str(), "on" | "off")) {
                    return Err(format!("--train coherence={bad}: use on or off"));
                }
            }
            if k == "speed" {
                if let Some(bad) = vals.iter().find(|x| x.parse::<f64>().is_err()) {
                    return Err(format!("--train speed={bad}: not a number"));
                }
            }
            clauses.push((k.to_string(), vals));
        }
        Ok(Split { clauses })
    }

    /// Whether the rule takes `r`.
    pub fn takes(&self, r: &RunResult) -> bool {
        let c = &r.config;
        self.clauses.iter().all(|(k, vals)| {
            let v = match k.as_str() {
                "seed" => c.seed.to_string(),
                "workers" => c.worker_count().to_string(),
                "speed" => c.speed.to_string(),
                "frames" => c.frames.to_string(),
                "objects" => objects_of(r).to_string(),
                "coherence" => (if c.coherence { "on" } else { "off" }).to_string(),
                "topology" => c.topology_name.clone(),
                "scene" => c.scene_name(),
                _ => format!("{}x{}", c.size.0, c.size.1),
            };
            vals.iter()
                .any(|x| x == &v || (k == "speed" && x.parse::<f64>().ok() == Some(c.speed)))
        })
    }
}

/// Fits both models on the runs `split` takes and evaluates them on all.
pub fn fit(results: &[RunResult], split: &Split, split_text: &str, opts: FitOptions) -> Fit {
    let train = |r: &RunResult| split.takes(r);
    let pts = points(results, &train);
    let eq5 = Eq5::fit(&pts, opts.from_frame);
    let resource = Resource::fit(results, &pts, &train, opts.from_frame);
    let residuals: Vec<Residual> = pts
        .iter()
        .map(|p| Residual {
            run: p.run.clone(),
            frame: p.frame,
            workers: p.workers,
            train: p.train,
            measured: p.seconds,
            eq5: eq5.predict(p),
            resource: resource.predict(p),
        })
        .collect();
    let errs = |train: bool| {
        let both: Vec<&Residual> = residuals
            .iter()
            .filter(|r| {
                r.train == train
                    && r.frame >= opts.from_frame
                    && r.workers > 1
                    && r.eq5.is_some()
                    && r.resource.is_some()
            })
            .collect();
        let a: Vec<(f64, f64)> = both
            .iter()
            .map(|r| (r.measured, r.eq5.unwrap_or(0.0)))
            .collect();
        let b: Vec<(f64, f64)> = both
            .iter()
            .map(|r| (r.measured, r.resource.map_or(0.0, |t| t.total)))
            .collect();
        (Errors::of(&a), Errors::of(&b))
    };
    Fit {
        format: "ppds-model-fit",
        runs: results.len(),
        split: split_text.to_string(),
        options: opts,
        train_errors: errs(true),
        test_errors: errs(false),
        eq5,
        resource,
        residuals,
        traffic: traffic(results),
    }
}

impl Fit {
    /// A readable account of the fit.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} result files; training runs: {}; frames counted: {} on",
            self.runs,
            if self.split.is_empty() {
                "all"
            } else {
                &self.split
            },
            self.options.from_frame
        );
        let _ = writeln!(
            s,
            "\nEquation 5 (thesis §6.1.2): Q = T/P + S·Z·(P−1)·(1 − coherence)"
        );
        let _ = writeln!(
            s,
            "  S = {:.6} s (expected value of {} per-frame values, footnote 13; sd {:.6}); thesis: 0.1209 (T = 8.5 s, 640x480, coherence 95 %)",
            self.eq5.s, self.eq5.n, self.eq5.s_std
        );
        for (g, t) in &self.eq5.t {
            let held = self.eq5.t_held_out.contains(g);
            let _ = writeln!(
                s,
                "  T = {t:.4} s  [{g}]{}",
                if held { " (from a held-out run)" } else { "" }
            );
        }
        let r = &self.resource;
        let _ = writeln!(
            s,
            "\nResource model: Q = max(printer port, worker compute + tail + messages waited for + drain)"
        );
        let _ = writeln!(
            s,
            "  printer port: {:.2} cycles per byte ({:.0} bytes/s), {:.1} card-link cycles per IMAGE word; from {} traced training runs",
            r.printer_cycles_per_byte,
            HZ / r.printer_cycles_per_byte.max(1e-9),
            r.printer_cycles_per_word,
            r.traced_runs
        );
        let _ = writeln!(
            s,
            "  comm-port hops (Hockney t = α + β·n from the traces; β = the wire's {:.0} cycles a word where a type has one length; common slope of the others {:.2}):",
            r.wire_beta, r.pooled_beta
        );
        let _ = writeln!(
            s,
            "    {:<10} {:>8} {:>10} {:>8} {:>10} {:>12}",
            "type", "hops", "α cycles", "β c/w", "mean words", "stall/hop"
        );
        for h in &r.hockney {
            let _ = writeln!(
                s,
                "    {:<10} {:>8} {:>10.1} {:>8.2} {:>10.1} {:>12}",
                h.kind,
                h.hops,
                h.alpha,
                h.beta,
                h.mean_words,
                if h.transfer_only {
                    format!("{:.1}", h.stall)
                } else {
                    "(in α)".into()
                }
            );
        }
        for (p, c) in &r.cycles_per_pixel {
            let _ = writeln!(
                s,
                "  P = {p}: {c:.0} worker cycles per pixel (busiest ÷ mean worker {:.3})",
                r.imbalance.get(p).copied().unwrap_or(1.0)
            );
        }
        let e = |s: &mut String, name: &str, (a, b): &(Errors, Errors)| {
            let _ = writeln!(
                s,
                "\n{name} (frames ≥ {}, P > 1, {} frames):",
                self.options.from_frame, a.n
            );
            if a.n == 0 {
                // No frame to test on: no error to report (not a perfect 0.0 %).
                let _ = writeln!(s, "  none: no frames to measure the error on");
                return;
            }
            for (m, x) in [("Equation 5", a), ("resource", b)] {
                let _ = writeln!(
                    s,
                    "  {m:<11} median |error| {:6.1} %, mean {:6.1} %, max {:6.1} %, RMSE {:.4} s",
                    x.median_abs_pct, x.mean_abs_pct, x.max_abs_pct, x.rmse
                );
            }
        };
        e(&mut s, "training frames", &self.train_errors);
        e(&mut s, "held-out frames", &self.test_errors);
        s
    }

    /// The message types that fill the links, per traced run (the three largest by words).
    pub fn traffic_table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<62} {:>3} {:>9}  largest link traffic per frame (words, share, Σ hop ms)",
            "run", "P", "printer s"
        );
        for t in &self.traffic {
            let top: Vec<String> = t
                .types
                .iter()
                .take(3)
                .map(|x| {
                    format!(
                        "{} {:.0} ({:.0} %, {:.1} ms)",
                        x.kind,
                        x.words_per_frame,
                        x.word_share_pct,
                        x.hop_seconds_per_frame * 1000.0
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "{:<62} {:>3} {:>9.4}  {}",
                t.run,
                t.workers,
                t.printer_seconds_per_frame,
                top.join(", ")
            );
        }
        s
    }

    /// The fit as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// Reads, fits, and returns the fit (for `ppds model fit`).
///
/// # Errors
/// Unreadable results, a bad split, a split that takes no run or every run's frames,
/// or no run with one worker for a group with training frames (Equation 5 needs T).
pub fn fit_files(
    paths: &[PathBuf],
    split: &str,
    opts: FitOptions,
) -> Result<(Vec<RunResult>, Fit), String> {
    if opts.from_frame == 0 {
        return Err("--from-frame counts frames from 1".into());
    }
    let results = read_results(paths)?;
    let sp = Split::parse(split)?;
    let f = fit(&results, &sp, split, opts);
    let counted = |train: bool| {
        f.residuals
            .iter()
            .filter(|r| r.train == train && r.frame >= opts.from_frame)
            .count()
    };
    if counted(true) == 0 {
        return Err(format!(
            "no training frame: --train {split:?} takes no run with a frame from {} on ({} result files; {} with frames)",
            opts.from_frame,
            results.len(),
            results.iter().filter(|r| r.report.is_some()).count()
        ));
    }
    if f.eq5.t.is_empty() {
        return Err(format!(
            "no run with one worker has a frame from {} on: Equation 5 needs T (add workers = 1 runs)",
            opts.from_frame
        ));
    }
    Ok((results, f))
}

/// The default output directory of charts.
pub fn default_chart_dir(first: &Path) -> PathBuf {
    if first.is_dir() {
        first.join("charts")
    } else {
        first.parent().unwrap_or(Path::new(".")).join("charts")
    }
}
