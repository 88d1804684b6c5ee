//! Coherent runs in every scalar format and pixel format. The fault tests and the other
//! coherence tests all run the C40 scalar (one word per scalar, `w = 1`) with grey
//! pixels, so a message-length formula written for one word where it takes `w` (f64
//! scalars take two, `docs/protocol.md`) would pass them. Here `ppds run`'s library
//! path (`ppds_host::run::run`) animates thesis-20 at 64×48 with motion picture coherence
//! (random motion, seed 1, speed 2, all twenty spheres, four frames) with `--scalar c40`,
//! `f32` and `f64`, grey on the PPDS's 3 workers and `--rgb` on 2 workers, and again
//! re-rendered in full. For each format:
//!
//! * the run completes without a fault, and the frames after the first re-trace far
//!   fewer pixels than the full frames (the run really exercises coherence: MOVEDATA,
//!   XFER, PIXLIST, NETMAP and the shadow/illumination net messages all go by);
//! * every coherence frame is the full re-render's frame of the same format, pixel for
//!   pixel (the method's own error, zero on this scene: `coherence_animation.rs`);
//! * every coherence frame is within the format's bound of the host's reference renderer
//!   on the frame's scene (the centres `pc::motion` reproduces with the same scalar),
//!   the C40 run's measured error being the yardstick;
//! * MOVEDATA carries whole `(id, centre)` entries of `1 + 3w` words, and f32 and f64
//!   move the same objects and re-trace the same pixels as C40, up to rounding.
//!
//! The tests can fail (tried on a copy of the tree): with f64, MOVEDATA's entry
//! written `1 + 3` words on both sides (219 pixels off the reference, 58 entries
//! against C40's 62), an XFER sent at half its f64 length (the receiver's length check
//! faults) and the moved sphere's old box left out of its PIXLIST (133 pixels differ
//! from the full re-render) each fail them; the C40 and grey tests elsewhere cannot see
//! any of the three.
//!
//! `cargo test -p ppds-integration --test coherence_formats -- --nocapture` prints the
//! figures.

use c40::F40;
use ppds_host::image::{Comparison, Image, PixelFormat};
use ppds_host::pc::motion::{frame_scenes, Motion};
use ppds_host::reference;
use ppds_host::run::{self, RunOptions, RunSummary, ScalarKind};
use ppds_protocol::HEADER_WORDS;
use std::sync::OnceLock;

const W: u32 = 64;
const H: u32 = 48;
const IMAGE: u64 = (W * H) as u64;
const FRAMES: u32 = 4;
const SEED: u32 = 1;
/// Speed 2 rather than 1: in four frames a sphere then crosses into a neighbour's space
/// (an XFER) with 2 workers as well as with 3 (measured: at speed 1 the 2-worker runs
/// transfer nothing).
const SPEED: f64 = 2.0;

/// The C40's error against the f64 reference, per frame: at most this many pixels
/// differ, by at most `C40_MAX_DIFF` levels. Measured here (seed 1 at speeds 1 and 2,
/// seed 0 at speed 1; grey and RGB: 24 frames): at most 3 pixels, at most 4 levels
/// (this motion: 1 pixel by 1 level in grey frames 2 and 3, 3 pixels by 2 levels in RGB
/// frame 2). The documented C40 error is 16–34 pixels of 307 200 at 640×480
/// (`docs/coherence.md`), a pixel or less at 64×48; the bound leaves room for a few
/// pixels crossing a rounding boundary, and is far below what a broken format path costs
/// (a sphere left at its old place, or not drawn at its new one, is 10–20 pixels at full
/// contrast; a misread block, up to 256).
const C40_MAX_PIXELS: usize = 6;
const C40_MAX_DIFF: u8 = 8;

/// IEEE f32 (single-precision registers) has shadow acne on thesis-20: 55 pixels off by
/// up to 223 levels in frame 1, 27.2 dB (`docs/raytrace-firmware.md`, "Accuracy"; the
/// full re-render of every frame has it too). Measured here 50–62 pixels, 25.1–28.0 dB
/// per frame (50–68 pixels over the three motions tried); the bounds are
/// `raytrace_vs_reference.rs`'s 24 dB for f32 and a third more pixels than measured.
const F32_MIN_PSNR_DB: f64 = 24.0;
const F32_MAX_PIXELS: usize = 90;

/// f32 and f64 against C40: pixels re-traced per frame may differ by at most this much.
/// The three trace the same boxes up to rounding of the centres; rounding can move one
/// edge of one projected sphere box by a pixel, and a radius-1 sphere's box is at most 6
/// pixels across at 64×48. Measured: identical counts, frame by frame, in every setup
/// tried (the three motions, grey and RGB).
const RETRACED_SLACK: u64 = 8;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Format {
    scalar: ScalarKind,
    rgb: bool,
}

const C40: Format = Format {
    scalar: ScalarKind::C40,
    rgb: false,
};
const F32: Format = Format {
    scalar: ScalarKind::F32,
    rgb: false,
};
const F64: Format = Format {
    scalar: ScalarKind::F64,
    rgb: false,
};
const C40_RGB: Format = Format {
    scalar: ScalarKind::C40,
    rgb: true,
};
const F32_RGB: Format = Format {
    scalar: ScalarKind::F32,
    rgb: true,
};
const F64_RGB: Format = Format {
    scalar: ScalarKind::F64,
    rgb: true,
};
const FORMATS: [Format; 6] = [C40, F32, F64, C40_RGB, F32_RGB, F64_RGB];

impl Format {
    fn name(self) -> String {
        format!(
            "--scalar {}{}",
            self.scalar,
            if self.rgb { " --rgb" } else { "" }
        )
    }
    /// Grey on the full PPDS, RGB on 2 workers (both worker counts get covered).
    fn workers(self) -> u32 {
        if self.rgb {
            2
        } else {
            3
        }
    }
    /// Words per stored scalar (`Scalar::WORDS`).
    fn w(self) -> u64 {
        match self.scalar {
            ScalarKind::F64 => 2,
            ScalarKind::C40 | ScalarKind::F32 => 1,
        }
    }
    fn options(self, coherence: bool) -> RunOptions {
        RunOptions {
            workers: Some(self.workers()),
            size: Some((W, H)),
            frames: Some(FRAMES),
            seed: SEED,
            speed: SPEED,
            scalar: self.scalar,
            rgb: self.rgb,
            coherence,
            keep_frames: true,
            ..RunOptions::default()
        }
    }
    /// The same run on the command line, for a failure message.
    fn command(self, coherence: bool) -> String {
        format!(
            "ppds run --size {W}x{H} --frames {FRAMES} --seed {SEED} --speed {SPEED} --nodes {} {}{}",
            self.workers(),
            self.name(),
            if coherence { " --coherence" } else { "" }
        )
    }
}

/// A format's two runs and the ground truth of its frames.
struct Measured {
    coherent: RunSummary,
    full: RunSummary,
    /// The reference renderer on each frame's scene.
    truth: Vec<Image>,
}

impl Measured {
    fn retraced(&self, k: usize) -> u64 {
        self.coherent.report.frames[k].pixels_received.unwrap()
    }
    /// The coherent run's messages of a type over the whole run: (messages, words).
    fn messages(&self, kind: &str) -> (u64, u64) {
        self.coherent
            .report
            .totals
            .messages
            .iter()
            .find(|m| m.kind == kind)
            .map_or((0, 0), |m| (m.messages, m.words))
    }
}

fn ok(f: Format, coherence: bool) -> RunSummary {
    let s = run::run(&f.options(coherence))
        .unwrap_or_else(|e| panic!("`{}` failed: {e}", f.command(coherence)));
    let o = &s.report.outcome;
    assert!(
        o.ok && o.error.is_none() && o.pc_errors.is_empty() && o.frames_completed == FRAMES,
        "`{}`: {o:?}",
        f.command(coherence)
    );
    s
}

fn measure(f: Format) -> Measured {
    let scene = run::load_scene(None).unwrap().0;
    let motion = Motion::Random {
        seed: SEED,
        speed: SPEED,
        moving: None,
    };
    // The root's random motion, reproduced bit for bit with the run's scalar.
    let moves = match f.scalar {
        ScalarKind::C40 => motion.frame_moves::<F40>(&scene, FRAMES),
        ScalarKind::F32 => motion.frame_moves::<f32>(&scene, FRAMES),
        ScalarKind::F64 => motion.frame_moves::<f64>(&scene, FRAMES),
    }
    .unwrap();
    let options = reference::Options {
        format: if f.rgb {
            PixelFormat::Rgb
        } else {
            PixelFormat::Grey
        },
        ..Default::default()
    };
    Measured {
        coherent: ok(f, true),
        full: ok(f, false),
        truth: frame_scenes(&scene, &moves)
            .iter()
            .map(|s| reference::render(s, W, H, &options))
            .collect(),
    }
}

/// Each format measured once, whichever test asks first.
fn measured(f: Format) -> &'static Measured {
    static CACHE: [OnceLock<Measured>; FORMATS.len()] = [const { OnceLock::new() }; 6];
    let i = FORMATS.iter().position(|&g| g == f).unwrap();
    CACHE[i].get_or_init(|| measure(f))
}

fn compare(a: &Image, b: &Image) -> Comparison {
    a.compare(b).unwrap()
}

fn check(f: Format) {
    let m = measured(f);
    let cmd = f.command(true);
    println!(
        "{cmd}: frame | re-traced | coherence ≠ full | coherence vs reference: differ, max, PSNR"
    );
    for k in 0..FRAMES as usize {
        let coh = &m.coherent.frames[k].image;
        let full = &m.full.frames[k].image;
        let (method, truth) = (compare(coh, full), compare(coh, &m.truth[k]));
        println!(
            "  {} | {:4} | {:3} | {:3} {:3} {:6.1}",
            k + 1,
            m.retraced(k),
            method.differing,
            truth.differing,
            truth.max_diff,
            truth.psnr
        );

        // Coherence is really at work: frame 1 and every full frame are traced in full,
        // the later coherence frames re-trace a small part (measured 14–15 %).
        let period = &m.coherent.report.frames[k];
        let per_node: u64 = period.nodes.iter().map(|n| n.pixels).sum();
        assert_eq!(per_node, m.retraced(k), "`{cmd}`, frame {}", k + 1);
        assert_eq!(
            m.full.report.frames[k].pixels_received,
            Some(IMAGE),
            "the full re-render traces every pixel"
        );
        if k == 0 {
            assert_eq!(m.retraced(k), IMAGE, "`{cmd}`: frame 1 is traced in full");
        } else {
            assert!(
                m.retraced(k) > 0 && m.retraced(k) < IMAGE / 4,
                "`{cmd}`, frame {}: {} of {IMAGE} pixels re-traced",
                k + 1,
                m.retraced(k)
            );
        }

        // The method adds no error on this scene: the coherence frame is the full
        // re-render's frame in the same format, exactly.
        assert!(
            method.differing == 0,
            "`{cmd}`, frame {}: {} pixels differ from the full re-render (max {})",
            k + 1,
            method.differing,
            method.max_diff
        );

        // And both are near the truth.
        match f.scalar {
            // f64 computes the reference's formulas: it must do at least as well as the
            // C40 yardstick (measured: identical to the reference).
            ScalarKind::C40 | ScalarKind::F64 => assert!(
                truth.differing <= C40_MAX_PIXELS && truth.max_diff <= C40_MAX_DIFF,
                "`{cmd}`, frame {}: {} pixels differ from the reference (max {}, {:.1} dB)",
                k + 1,
                truth.differing,
                truth.max_diff,
                truth.psnr
            ),
            ScalarKind::F32 => assert!(
                truth.differing <= F32_MAX_PIXELS && truth.psnr >= F32_MIN_PSNR_DB,
                "`{cmd}`, frame {}: {} pixels differ from the reference ({:.1} dB)",
                k + 1,
                truth.differing,
                truth.psnr
            ),
        }
    }

    // The coherence messages went by (their lengths were checked on arrival).
    for kind in ["MOVEDATA", "XFER", "PIXLIST", "NETMAP"] {
        assert!(m.messages(kind).0 > 0, "`{cmd}`: no {kind}");
    }
    assert!(
        m.messages("SHADOWS").0 + m.messages("LUXES").0 > 0,
        "`{cmd}`: no net entry crossed to another node"
    );
    let (n, words) = m.messages("MOVEDATA");
    let payload = words - n * HEADER_WORDS as u64;
    assert_eq!(
        payload % (1 + 3 * f.w()),
        0,
        "`{cmd}`: MOVEDATA carries {payload} words in {n} messages: not whole (id, centre) entries of 1 + 3·{} words",
        f.w()
    );
}

/// MOVEDATA's `(id, centre)` entries in the coherent run.
fn moved_entries(f: Format) -> u64 {
    let (n, words) = measured(f).messages("MOVEDATA");
    (words - n * HEADER_WORDS as u64) / (1 + 3 * f.w())
}

#[test]
fn c40_grey_coherence_is_the_full_rerender_and_near_the_reference() {
    check(C40);
}

#[test]
fn f32_grey_coherence_is_the_full_rerender_and_near_the_reference() {
    check(F32);
}

#[test]
fn f64_grey_coherence_is_the_full_rerender_and_near_the_reference() {
    check(F64);
}

#[test]
fn c40_rgb_coherence_is_the_full_rerender_and_near_the_reference() {
    check(C40_RGB);
}

#[test]
fn f32_rgb_coherence_is_the_full_rerender_and_near_the_reference() {
    check(F32_RGB);
}

#[test]
fn f64_rgb_coherence_is_the_full_rerender_and_near_the_reference() {
    check(F64_RGB);
}

/// The same motion in f32 and f64 moves the same objects to the same workers (MOVEDATA
/// entries) and re-traces the same pixels as C40, up to rounding.
#[test]
fn f32_and_f64_move_and_retrace_what_c40_does() {
    for (base, other) in [
        (C40, F32),
        (C40, F64),
        (C40_RGB, F32_RGB),
        (C40_RGB, F64_RGB),
    ] {
        let (b, o) = (measured(base), measured(other));
        assert_eq!(
            moved_entries(other),
            moved_entries(base),
            "`{}` against `{}`: MOVEDATA entries",
            other.command(true),
            base.command(true)
        );
        for k in 1..FRAMES as usize {
            assert!(
                b.retraced(k).abs_diff(o.retraced(k)) <= RETRACED_SLACK,
                "`{}`, frame {}: {} pixels re-traced, `{}` {}",
                other.command(true),
                k + 1,
                o.retraced(k),
                base.command(true),
                b.retraced(k)
            );
        }
    }
}
