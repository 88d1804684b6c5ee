//! The coherence section of `ppds bench` (issue 6; targets.md `coherence-speedup`; the
//! thesis's Figures 26–27, §6.1.1, §6.2.1, §6.2.3, §6.2.5).
//!
//! Everything comes from `ppds run` itself ([`crate::run::run`], the printer-port card
//! at 166 KB/s in the loop), never from the test harness:
//!
//! * **thesis-20, speed 1 and speed 5** (all twenty spheres moving, seed 1, the bench's
//!   size and frames): runs with `--coherence` (mode `coherence`), with `--coherence
//!   --local-first` (speed 1, mode `local-first`) and full re-renders of the same motion
//!   (mode `full`); per frame the emulated time, the pixels re-traced, the coherence
//!   (1 − traced ÷ image), the error against the ground truth — the host's reference
//!   renderer on the frame's object positions as the firmware holds them (method plus
//!   arithmetic) — and against the full re-render of the same frame (the method's own
//!   error).
//! * **Figure 31 on thesis-20**: speed 1 with 1, 5 and 10 of the 20 spheres moving.
//! * **the target figure**: emulated time of frames 2.. in full ÷ with coherence, speed
//!   1 (targets.md: ≥ 15×, reported whatever it is, with the error beside it).
//! * **the many-moving-objects crossover** (§6.2.3: "at some large number of moving
//!   objects … the algorithm exceeding the time required for ray tracing without
//!   picture coherence"; the thesis could not find it): thesis-N (the sweep's scene of N
//!   spheres), `--moving M` for growing M, the mean speed-up of frames 2.. against M,
//!   and the first M where it drops below 1.

use super::model::{CoherenceFrame, CoherenceRun, CoherenceSection, CrossPoint, Crossover};
use super::Config;
use crate::image::{Comparison, Image};
use crate::pc::motion::{frame_scenes, Motion};
use crate::reference;
use crate::run::{self, RunOptions, RunSummary};
use c40::F40;
use std::path::PathBuf;
use std::time::Instant;

/// Seed of the random motion (the harness's thesis-20 tests use 1 too).
const SEED: u32 = 1;

/// What the runs' errors are measured against.
pub const GROUND_TRUTH: &str = "the reference renderer (f64) on each frame's object positions as the firmware holds them (the root's random motion reproduced bit for bit); differing_from_full: against the full re-render of the same frame, same arithmetic";

fn opts(cfg: &Config, scene: Option<PathBuf>, frames: u32, speed: f64) -> RunOptions {
    RunOptions {
        scene,
        frames: Some(frames),
        size: Some((cfg.width, cfg.height)),
        seed: SEED,
        speed,
        keep_frames: true,
        ..RunOptions::default()
    }
}

fn go(o: &RunOptions, what: &str) -> Result<(RunSummary, f64), String> {
    let t = Instant::now();
    let s = run::run(o).map_err(|e| format!("{what}: {e}"))?;
    Ok((s, t.elapsed().as_secs_f64()))
}

fn psnr(c: &Comparison) -> Option<f64> {
    c.psnr.is_finite().then_some(c.psnr)
}

/// One frame as a run produced it.
struct Got {
    image: Image,
    seconds: f64,
    retraced: u64,
    coherence: f64,
}

fn frames_of(s: &RunSummary) -> Vec<Got> {
    s.frames
        .iter()
        .zip(&s.report.frames)
        .map(|(f, p)| Got {
            image: f.image.clone(),
            seconds: p.seconds,
            retraced: p.pixels_received.unwrap_or(0),
            coherence: p.coherence.unwrap_or(0.0),
        })
        .collect()
}

/// The full re-render frame by frame, for when the full animation cannot finish: frame
/// `k ≥ 2` is frame 2 of a two-frame full run whose motion script puts every moving
/// sphere at its frame-`k` centre (`at`, written exactly: a C40 single printed as an
/// f64 reads back as itself), so it is re-rendered in full after the same MOVEDATA,
/// NFRAME and rebuild as in the animation; frame 1 is those runs' frame 1.
fn full_by_frames(
    cfg: &Config,
    base: &RunOptions,
    moves: &crate::pc::motion::FrameMoves,
) -> Result<Vec<Got>, String> {
    let dir = std::env::temp_dir().join(format!("ppds-bench-full-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut out = Vec::new();
    for (j, m) in moves.iter().enumerate() {
        let k = j + 2;
        let text: String = m
            .iter()
            .map(|(id, c)| format!("2 {id} at {} {} {}\n", c.x, c.y, c.z))
            .collect();
        let path = dir.join(format!("frame-{k}.txt"));
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        let o = RunOptions {
            frames: Some(2),
            moving: None,
            motion: Some(path),
            ..base.clone()
        };
        cfg.say(&format!("coherence:   full re-render of frame {k} alone"));
        let (s, _) = go(&o, &format!("full re-render of frame {k}"))?;
        let mut f = frames_of(&s);
        if f.len() != 2 {
            return Err(format!(
                "full re-render of frame {k}: {} frames of 2",
                f.len()
            ));
        }
        let second = f.pop();
        if out.is_empty() {
            out.extend(f.pop());
        }
        out.extend(second);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(out)
}

/// The thesis-20 runs at `speed` with `moving` spheres moving (20: all): full re-render
/// first, then each mode, every frame compared with the ground truth and with the full
/// re-render.
fn runs(
    cfg: &Config,
    speed: f64,
    moving: u32,
    modes: &[&str],
    moves: &crate::pc::motion::FrameMoves,
    truth: &mut dyn FnMut(usize) -> Result<Image, String>,
    notes: &mut Vec<String>,
) -> Result<Vec<CoherenceRun>, String> {
    let base = RunOptions {
        moving: (moving < 20).then_some(moving),
        ..opts(cfg, None, cfg.frames, speed)
    };
    let what = |m: &str| format!("thesis-20 speed {speed}, {moving} moving, {m}");
    cfg.say(&format!("coherence: {}", what("full")));
    let t = Instant::now();
    let full = match go(&base, &what("full")) {
        Ok((s, _)) => frames_of(&s),
        Err(e) => {
            notes.push(format!(
                "{e}; the full re-render is measured frame by frame instead (each frame k >= 2 as frame 2 of a 2-frame full run with a motion script placing the spheres at frame k's centres)"
            ));
            full_by_frames(cfg, &base, moves)?
        }
    };
    let full_wall = t.elapsed().as_secs_f64();
    let mut all = vec![("full", full_wall, None)];
    for &m in modes {
        let o = RunOptions {
            coherence: true,
            local_first: m == "local-first",
            ..base.clone()
        };
        cfg.say(&format!("coherence: {}", what(m)));
        let (s, wall) = go(&o, &what(m))?;
        all.push((m, wall, Some(frames_of(&s))));
    }
    let mut out = Vec::new();
    for (mode, wall, got) in all {
        let got = got.as_ref().unwrap_or(&full);
        if got.len() != cfg.frames as usize || full.len() != cfg.frames as usize {
            return Err(format!(
                "{}: {} frames of {}",
                what(mode),
                got.len(),
                cfg.frames
            ));
        }
        let mut frames = Vec::new();
        for (k, f) in got.iter().enumerate() {
            let t = truth(k)?;
            let g = f.image.compare(&t).map_err(|e| e.to_string())?;
            let vs = f.image.compare(&full[k].image).map_err(|e| e.to_string())?;
            frames.push(CoherenceFrame {
                seconds: f.seconds,
                retraced: f.retraced,
                coherence: f.coherence,
                differing: g.differing,
                max_diff: g.max_diff,
                psnr_db: psnr(&g),
                differing_from_full: Some(vs.differing),
                psnr_from_full_db: psnr(&vs),
            });
        }
        out.push(CoherenceRun {
            mode: mode.into(),
            speed,
            moving,
            workers: 3,
            frames,
            wall_seconds: wall,
        });
    }
    Ok(out)
}

/// Objects of the crossover's scene, its image size and frames (smaller than the
/// animations': each point is two runs).
const CROSS_OBJECTS: u32 = 160;
const CROSS_SIZE: (u32, u32) = (160, 120);
const CROSS_FRAMES: u32 = 4;

fn crossover(cfg: &Config) -> Result<Crossover, String> {
    let (w, h) = if cfg.quick { (64, 48) } else { CROSS_SIZE };
    let n = CROSS_OBJECTS;
    let dir = std::env::temp_dir().join(format!("ppds-bench-coherence-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path = dir.join(format!("thesis-{n}.nff"));
    std::fs::write(&path, crate::sweep::scenes::thesis_n(n))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let c = Config {
        width: w,
        height: h,
        ..cfg.clone()
    };
    let counts: &[u32] = if cfg.quick {
        &[10, 80, 160]
    } else {
        &[5, 10, 20, 40, 80, 120, 160]
    };
    let mut points = Vec::new();
    for &m in counts {
        cfg.say(&format!(
            "coherence: crossover, thesis-{n} {w}x{h}, {m} moving"
        ));
        let full_o = RunOptions {
            moving: Some(m),
            ..opts(&c, Some(path.clone()), CROSS_FRAMES, 1.0)
        };
        let coh_o = RunOptions {
            coherence: true,
            ..full_o.clone()
        };
        let (rc, _) = go(&coh_o, &format!("thesis-{n}, {m} moving, coherence"))?;
        let (rf, _) = go(&full_o, &format!("thesis-{n}, {m} moving, full re-render"))?;
        let k = (CROSS_FRAMES - 1) as f64;
        let later =
            |s: &RunSummary| s.report.frames[1..].iter().map(|p| p.seconds).sum::<f64>() / k;
        let (coh_s, full_s) = (later(&rc), later(&rf));
        let max_differing = rc
            .frames
            .iter()
            .zip(&rf.frames)
            .skip(1)
            .filter_map(|(a, b)| a.image.compare(&b.image).ok())
            .map(|x| x.differing)
            .max()
            .unwrap_or(0);
        points.push(CrossPoint {
            moving: m,
            coherence_seconds: coh_s,
            full_seconds: full_s,
            speedup: full_s / coh_s,
            coherence: rc.report.frames[1..]
                .iter()
                .filter_map(|p| p.coherence)
                .sum::<f64>()
                / k,
            max_differing,
        });
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(Crossover {
        scene: format!("thesis-{n}"),
        objects: n,
        width: w,
        height: h,
        frames: CROSS_FRAMES,
        speed: 1.0,
        crossover_moving: points.iter().find(|p| p.speedup < 1.0).map(|p| p.moving),
        points,
    })
}

/// Measures the section (its `meta` is filled in by the caller).
pub fn measure(cfg: &Config) -> CoherenceSection {
    let mut s = CoherenceSection {
        workload: cfg.workload(3, cfg.frames),
        ground_truth: GROUND_TRUTH.into(),
        ..CoherenceSection::default()
    };
    if cfg.frames < 2 {
        s.status = "not measured: coherence needs at least 2 frames (--frames)".into();
        return s;
    }
    for speed in [1.0, 5.0] {
        // The ground truth of each frame, rendered once per speed.
        let scene = match run::load_scene(None) {
            Ok((sc, _, _)) => sc,
            Err(e) => {
                s.errors.push(e.to_string());
                continue;
            }
        };
        let moves = |moving: Option<u32>| {
            Motion::Random {
                seed: SEED,
                speed,
                moving,
            }
            .frame_moves::<F40>(&scene, cfg.frames)
            .map_err(|e| e.to_string())
        };
        let mut plan: Vec<(u32, Vec<&str>)> = vec![(
            20,
            if speed == 1.0 {
                vec!["coherence", "local-first"]
            } else {
                vec!["coherence"]
            },
        )];
        if speed == 1.0 && !cfg.quick {
            for m in [1, 5, 10] {
                plan.push((m, vec!["coherence"]));
            }
        }
        for (moving, modes) in plan {
            let m = match moves((moving < 20).then_some(moving)) {
                Ok(v) => v,
                Err(e) => {
                    s.errors.push(e);
                    continue;
                }
            };
            let scenes = frame_scenes(&scene, &m);
            let mut cache: Vec<Option<Image>> = vec![None; scenes.len()];
            let mut truth = |k: usize| -> Result<Image, String> {
                if cache[k].is_none() {
                    cache[k] = Some(reference::render(
                        &scenes[k],
                        cfg.width,
                        cfg.height,
                        &reference::Options::default(),
                    ));
                }
                cache[k].clone().ok_or_else(|| "no reference".to_string())
            };
            let mut notes = Vec::new();
            match runs(cfg, speed, moving, &modes, &m, &mut truth, &mut notes) {
                Ok(r) => s.runs.extend(r),
                Err(e) => s.errors.push(e),
            }
            s.errors.extend(notes);
        }
    }
    match crossover(cfg) {
        Ok(c) => s.crossover = Some(c),
        Err(e) => s.errors.push(format!("crossover: {e}")),
    }
    s.status = match (s.run("full", 1.0), s.run("coherence", 1.0)) {
        (Some(_), Some(_)) => "measured".into(),
        _ => format!(
            "not measured: {}",
            s.errors.first().cloned().unwrap_or_default()
        ),
    };
    s
}
