//! The `ppds run` job as a library function: a scene in, frames and a report out
//! (`docs/host.md`).
//!
//! [`run`] loads the scene (an NFF file, or the built-in thesis-20 scene), picks the
//! topology, checks that every worker's share of the scene fits its memory *before*
//! rendering, builds the emulated network — the root program on the topology's root,
//! workers on the other nodes, the route tables from the topology, the printer-port card
//! with the PC program on the root's card port — runs it, writes the frames as PNGs and
//! returns the [`Report`].
//!
//! What runs on the nodes is a [`Firmware`]: [`Thesis`] is the project's root and worker
//! programs; tests plug in small fakes.

use crate::image::{Image, PixelFormat};
use crate::nff;
use crate::pc::card::{Card, PRINTER_PORT_BYTES_PER_SECOND};
use crate::pc::encode::{self, flags, EncodeError, EncodeOptions, StartParams};
use crate::pc::motion::{self, Motion, MotionError, MotionScript};
use crate::pc::program::{Frame, FrameWriter, PcConfig, PcProgram, PcResults, Written};
use crate::report::{self, HostFigures, NodeEnd, Report, ReportInputs, ReportSink, RunInfo};
use crate::scene::{Scene, Shape};
use c40::memmap::{MemoryMap, LOCAL_SRAM_BASE};
use c40::{Machine, Metered, Scalar, F40};
use c40_sim::commport::LinkTiming;
use c40_sim::functional::FunctionalNetwork;
use c40_sim::meter::SimMeter;
use c40_sim::topology::{self, RootAt, Topology, TopologyError};
use c40_sim::trace::file::FileSink;
use c40_sim::trace::{TraceEvent, TraceHeader, TraceSink};
use c40_sim::{Cycle, Network, Program, SimConfig};
use ppds_protocol::{NetConfig, MAX_NODES, NO_ROUTE};
use ppds_root::Tiles;
use std::cell::RefCell;
use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::str::FromStr;
use std::time::Instant;

/// The built-in scene: the thesis's test of §6.1 (`scenes/thesis-20.nff`).
pub const THESIS_20: &str = include_str!("../../scenes/thesis-20.nff");

/// The name the built-in scene goes by in reports.
pub const THESIS_20_NAME: &str = "built-in thesis-20";

/// Frames of a run of the built-in scene unless told otherwise (the thesis's animation).
pub const THESIS_FRAMES: u32 = 10;

/// The most pixels an image may have (the PC holds the frame; 8192 × 8192).
pub const MAX_PIXELS: u64 = 1 << 26;

/// `name()`, `Display` and `FromStr` for a choice given on the command line and named
/// in reports, from one table of its variants' names; `what` names the choice in the
/// error for an unknown name.
macro_rules! named_choice {
    ($ty:ident, $what:literal, { $($v:ident => $n:literal),+ $(,)? }) => {
        impl $ty {
            /// The name on the command line and in reports.
            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$v => $n,)+
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                $(if s == $n {
                    return Ok($ty::$v);
                })+
                Err(format!(
                    "unknown {} {s:?} (use {})",
                    $what,
                    one_of(&[$($n),+])
                ))
            }
        }
    };
}

/// `a`, `a or b`, `a, b or c`: the names a choice accepts, for an error message.
fn one_of(names: &[&str]) -> String {
    match names.split_last() {
        Some((last, [])) => last.to_string(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// The scalar format the firmware computes in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ScalarKind {
    /// The C40's own 40-bit arithmetic, single-precision memory (the default).
    #[default]
    C40,
    /// IEEE single precision, timed as the C40.
    F32,
    /// IEEE double precision, timed as the C40 (two words per stored scalar).
    F64,
}

named_choice!(ScalarKind, "scalar format", { C40 => "c40", F32 => "f32", F64 => "f64" });

/// Which emulator runs the firmware.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Backend {
    /// The timed emulator (`c40_sim::Network`): every operation, access and word charged
    /// to the node's clock, per-frame emulated times (the default).
    #[default]
    Timed,
    /// The functional backend (`c40_sim::functional::FunctionalNetwork`): the same
    /// firmware, comm ports, DMA and card with no time, the firmware's arithmetic
    /// unmetered (native). The report has frames and images but no emulated times.
    Functional,
}

named_choice!(Backend, "backend", { Timed => "timed", Functional => "functional" });

/// The workers' virtual memory (`docs/raytrace-firmware.md`, "Virtual memory").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Vm {
    /// The thesis's (§4.4.2): a remote worker's whole permanent memory per request,
    /// cached for the frame, the cache emptied when full.
    Whole,
    /// Pages of a remote hierarchy ([`ppds_raytrace::pager`]): a request brings the top
    /// of a subtree, at most the page budget's words.
    Pages,
}

named_choice!(Vm, "virtual memory", { Whole => "whole", Pages => "pages" });

/// The page budget unless told otherwise, in words. Measured on balls-4 on the PPDS
/// (`docs/raytrace-firmware.md`, "Virtual memory"): with 512-word pages one pixel at
/// 32×24 needs more pages than the 11K-word cache holds; 256 and 128 render 64×48, 256
/// slightly faster.
pub const DEFAULT_PAGE_WORDS: u32 = 256;

/// The virtual memory a run uses, and why ([`plan_vm`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VmPlan {
    /// Which.
    pub vm: Vm,
    /// The page budget in words (0 with whole memories).
    pub page_words: u32,
    /// Why, for the user.
    pub reason: String,
}

impl VmPlan {
    /// The thesis's whole-memory virtual memory.
    pub fn whole(reason: &str) -> VmPlan {
        VmPlan {
            vm: Vm::Whole,
            page_words: 0,
            reason: reason.to_string(),
        }
    }

    /// One line: which and why.
    pub fn describe(&self) -> String {
        match self.vm {
            Vm::Whole => format!("whole remote memories (the thesis's): {}", self.reason),
            Vm::Pages => format!(
                "pages of at most {} words: {}",
                self.page_words, self.reason
            ),
        }
    }
}

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// The NFF scene; `None` renders the built-in thesis-20 scene.
    pub scene: Option<PathBuf>,
    /// Worker nodes (the root comes on top); `None` with no topology: the PPDS (3).
    pub workers: Option<u32>,
    /// A topology file (exclusive with `workers`).
    pub topology: Option<PathBuf>,
    /// Frames; `None`: 10 for the built-in scene, 1 for a scene file.
    pub frames: Option<u32>,
    /// Image size; `None`: the scene's resolution.
    pub size: Option<(u32, u32)>,
    /// The seed (default 0).
    pub seed: u32,
    /// Where to write the PNG frames; `None` writes none.
    pub out: Option<PathBuf>,
    /// The firmware's scalar format.
    pub scalar: ScalarKind,
    /// The scheduler's quantum in cycles; `None`: the default.
    pub quantum: Option<Cycle>,
    /// Record the run's trace to this file.
    pub trace: Option<PathBuf>,
    /// Write the report as JSON to this file.
    pub json: Option<PathBuf>,
    /// Print progress on stderr.
    pub progress: bool,
    /// Keep the frames in memory (in [`RunSummary::frames`]).
    pub keep_frames: bool,
    /// RGB pixels (else grey, as the thesis sent).
    pub rgb: bool,
    /// Speed of the random motion, scene units per frame.
    pub speed: f64,
    /// The printer port's rate, bytes per second.
    pub printer_rate: u64,
    /// Rows per block of the first frame.
    pub block_rows: u32,
    /// Pixels per block afterwards.
    pub max_pixels: u32,
    /// Which emulator runs the firmware.
    pub backend: Backend,
    /// The self-intersection epsilon sent in START, scene units.
    pub epsilon: f64,
    /// Motion picture coherence (START flag bit 2; thesis §5.2, `docs/coherence.md`):
    /// frames after the first re-trace only the pixels the moved objects can change.
    /// Off: every frame is re-rendered in full (the exact result the method is judged
    /// against).
    pub coherence: bool,
    /// Spheres the random motion moves (START's optional count: the first `n` of the
    /// root's mover table); `None`: all of them.
    pub moving: Option<u32>,
    /// The illumination nets' threshold (START's optional scalar); `None`: the root's
    /// default, `ppds_root::DEFAULT_NET_THRESHOLD`.
    pub net_threshold: Option<f64>,
    /// A motion script (`pc::motion`), sent by the PC as MOTION messages; `None`: the
    /// root's seeded random motion.
    pub motion: Option<PathBuf>,
    /// The thesis's local-first search of remote spaces (START flag bit 1).
    pub local_first: bool,
    /// With `coherence`: run the same motion again as a full re-render and report each
    /// frame against it (time, speed-up, differing pixels, PSNR).
    pub check_against_full: bool,
    /// The workers' virtual memory; `None`: whole memories, unless a worker's cache
    /// cannot hold the other workers' memories at once ([`plan_vm`]).
    pub vm: Option<Vm>,
    /// The page budget in words; `None`: [`DEFAULT_PAGE_WORDS`] (raised to the
    /// smallest page the scene allows).
    pub page_words: Option<u32>,
    /// Set from outside (the CLI's Ctrl-C handler) to stop the run: it ends as a failed
    /// run with [`c40_sim::SimError::Interrupted`], keeping its frames, report and trace.
    pub stop: Option<StopFlag>,
    /// Counts the frames finished, for a watcher on another thread (`ppds sweep`).
    pub frame_count: Option<crate::pc::program::FrameCount>,
}

/// A flag that asks a run to stop, shared with whoever sets it.
#[derive(Clone, Debug, Default)]
pub struct StopFlag(pub std::sync::Arc<std::sync::atomic::AtomicBool>);

/// The exit status of a command stopped by Ctrl-C (128 + SIGINT, as shells report it).
pub const INTERRUPTED_EXIT: u8 = 130;

impl StopFlag {
    /// Whether the run was asked to stop.
    pub fn is_set(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// A flag that Ctrl-C sets, for a command of the CLI: the first Ctrl-C sets it and
    /// prints `what` (what the command keeps as it stops), a second quits at once with
    /// [`INTERRUPTED_EXIT`]. A SIGINT that comes within half a second of the first is
    /// the same interrupt sent twice (GNU `timeout -s INT` signals the process and then
    /// its group), not a second Ctrl-C. The handler runs on the `ctrlc` crate's thread;
    /// a process has one, so the first call installs it and later ones only get a flag
    /// (that nothing sets).
    pub fn on_ctrl_c(what: &'static str) -> StopFlag {
        let stop = StopFlag::default();
        let flag = stop.0.clone();
        let mut first: Option<std::time::Instant> = None;
        let _ = ctrlc::set_handler(move || match first {
            Some(t) if t.elapsed().as_secs_f64() > 0.5 => {
                std::process::exit(INTERRUPTED_EXIT as i32)
            }
            Some(_) => {}
            None => {
                first = Some(std::time::Instant::now());
                flag.store(true, std::sync::atomic::Ordering::Relaxed);
                eprintln!("ppds: stopping: {what} (Ctrl-C again quits at once)");
            }
        });
        stop
    }
}

/// Two flags are equal when they are the same flag.
impl PartialEq for StopFlag {
    fn eq(&self, other: &StopFlag) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for StopFlag {}

impl Default for RunOptions {
    fn default() -> Self {
        let st = StartParams::default();
        RunOptions {
            scene: None,
            workers: None,
            topology: None,
            frames: None,
            size: None,
            seed: 0,
            out: None,
            scalar: ScalarKind::C40,
            quantum: None,
            trace: None,
            json: None,
            progress: false,
            keep_frames: false,
            rgb: false,
            speed: st.speed,
            printer_rate: PRINTER_PORT_BYTES_PER_SECOND,
            block_rows: st.block_rows,
            max_pixels: st.max_pixels,
            backend: Backend::Timed,
            epsilon: st.epsilon,
            coherence: false,
            moving: None,
            net_threshold: None,
            motion: None,
            local_first: false,
            check_against_full: false,
            vm: None,
            page_words: None,
            stop: None,
            frame_count: None,
        }
    }
}

/// What a run produced.
#[derive(Debug)]
pub struct RunSummary {
    /// The report.
    pub report: Report,
    /// The frames, when [`RunOptions::keep_frames`].
    pub frames: Vec<Frame>,
    /// The PNG files written.
    pub written: Written,
    /// Warnings from reading the scene, and about the output directory (frame files an
    /// earlier, longer run left there).
    pub scene_warnings: Vec<String>,
}

impl RunSummary {
    /// The report as a table: [`Report::table`] for a timed run; for a functional run
    /// (no time), the setup, the frames, the words per link and the wall time.
    pub fn table(&self) -> String {
        let r = &self.report;
        if r.run.backend != Backend::Functional.name() {
            return r.table();
        }
        let i = &r.run;
        let mut out = format!(
            "ppds run (functional backend, untimed: no emulated times): {} on {} ({} nodes), {}x{} {}, {} arithmetic, seed {}\n",
            i.scene, i.topology, i.nodes, i.width, i.height, i.pixels, i.scalar, i.seed
        );
        out += &format!(
            "frames completed: {} of {}; printer-port bytes to the board {}, to the PC {}\n",
            r.outcome.frames_completed, i.frames, r.card.bytes_to_board, r.card.bytes_to_pc
        );
        out += &format!(
            "wall time: {:.3} s{}\n",
            r.host.wall_seconds,
            r.host.peak_rss_kib.map_or(String::new(), |k| format!(
                ", peak RSS {:.1} MB",
                k as f64 / 1024.0
            ))
        );
        out
    }
}

/// A worker's share of the scene that does not fit its memory.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MemoryShortfall {
    /// The worker.
    pub node: usize,
    /// Objects assigned to it.
    pub objects: u64,
    /// Words it needs.
    pub needed: u64,
    /// Words it has for the scene (of 65 536).
    pub available: u64,
    /// Where the words go.
    pub detail: String,
}

impl fmt::Display for MemoryShortfall {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the scene does not fit: node {} needs {} words for its {} objects but has {} available (of {} words of local memory): {}",
            self.node,
            self.needed,
            self.objects,
            self.available,
            c40::memmap::LOCAL_SRAM_WORDS,
            self.detail
        )
    }
}

/// Why a run could not be done, or did not finish.
#[derive(Debug)]
pub enum RunError {
    /// The scene file is bad (boxed: the reader's error, with its file and line, is the
    /// largest variant, and every `Result` of a run would carry its size).
    Scene(Box<nff::NffError>),
    /// The scene is beyond what the firmware takes.
    SceneLimit(String),
    /// The topology file is bad or the generator refused.
    Topology(TopologyError),
    /// The options do not make sense.
    Options(String),
    /// The scene could not be encoded.
    Encode(EncodeError),
    /// A worker's share of the scene does not fit.
    Memory(MemoryShortfall),
    /// Output files could not be created.
    Io(String),
    /// The network could not be built.
    Setup(String),
    /// The motion script is bad (file, line, what).
    Motion(MotionError),
    /// The run started but did not finish cleanly; what it produced is kept (frames
    /// finished before the failure are written).
    Failed(Box<RunSummary>),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Scene(e) => write!(f, "{e}"),
            RunError::SceneLimit(e)
            | RunError::Options(e)
            | RunError::Io(e)
            | RunError::Setup(e) => f.write_str(e),
            RunError::Topology(e) => write!(f, "{e}"),
            RunError::Encode(e) => write!(f, "{e}"),
            RunError::Memory(e) => write!(f, "{e}"),
            RunError::Motion(e) => write!(f, "{e}"),
            RunError::Failed(s) => {
                let o = &s.report.outcome;
                write!(
                    f,
                    "the run failed after {} of {} frames",
                    o.frames_completed, s.report.run.frames
                )?;
                if let Some(e) = &o.error {
                    write!(f, ": {e}")?;
                }
                if let Some(e) = o.pc_errors.first() {
                    write!(f, "; PC: {e}")?;
                    if o.pc_errors.len() > 1 {
                        write!(f, " (and {} more)", o.pc_errors.len() - 1)?;
                    }
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for RunError {}

// ---------------------------------------------------------------------------------------
// Firmware
// ---------------------------------------------------------------------------------------

/// What runs on the nodes.
pub trait Firmware {
    /// The format the PC encodes scalars in: the firmware's scalar without its meter.
    type Wire: Scalar;

    /// Adds node `cfg.me` to `net` (nodes are added in id order): the root program when
    /// `cfg.me == cfg.root`, else a worker.
    fn add_node(&self, net: &mut Network, cfg: NetConfig, tiles: Tiles);

    /// Adds node `cfg.me` to a functional (untimed) network, the firmware computing in
    /// its unmetered scalar.
    ///
    /// # Errors
    /// This firmware has no functional version (the default).
    fn add_functional_node(
        &self,
        _net: &mut FunctionalNetwork,
        _cfg: NetConfig,
        _tiles: Tiles,
    ) -> Result<(), RunError> {
        Err(RunError::Options(
            "this firmware cannot run on the functional backend".into(),
        ))
    }

    /// The words of local SRAM the program keeps for itself below the scene, for the
    /// memory table: `(root, worker)`.
    fn reserved_words(&self) -> (u32, u32) {
        (0, 0)
    }

    /// Checks, before rendering, that every worker's share of the scene fits its memory.
    ///
    /// # Errors
    /// The first worker (in id order) whose share does not fit.
    fn preflight(&self, _scene: &Scene, _topology: &Topology) -> Result<(), RunError> {
        Ok(())
    }

    /// [`Firmware::add_node`] with the run's virtual memory (by default ignored: the
    /// firmware has one).
    fn add_node_vm(&self, net: &mut Network, cfg: NetConfig, tiles: Tiles, vm: &VmPlan) {
        let _ = vm;
        self.add_node(net, cfg, tiles)
    }

    /// [`Firmware::add_functional_node`] with the run's virtual memory.
    ///
    /// # Errors
    /// As [`Firmware::add_functional_node`].
    fn add_functional_node_vm(
        &self,
        net: &mut FunctionalNetwork,
        cfg: NetConfig,
        tiles: Tiles,
        vm: &VmPlan,
    ) -> Result<(), RunError> {
        let _ = vm;
        self.add_functional_node(net, cfg, tiles)
    }

    /// The virtual memory the run uses ([`plan_vm`] for the project's firmware; by
    /// default whole memories, whatever was asked).
    ///
    /// # Errors
    /// Options that do not go together.
    fn plan_vm(
        &self,
        _scene: &Scene,
        _topology: &Topology,
        _opts: &RunOptions,
    ) -> Result<VmPlan, RunError> {
        Ok(VmPlan::whole("this firmware has no other"))
    }

    /// [`Firmware::preflight`] with the run's virtual memory and frames.
    ///
    /// # Errors
    /// As [`Firmware::preflight`].
    fn preflight_vm(
        &self,
        scene: &Scene,
        topology: &Topology,
        vm: &VmPlan,
        frames: Frames,
    ) -> Result<(), RunError> {
        let _ = (vm, frames);
        self.preflight(scene, topology)
    }

    /// Checks, before rendering, every later frame of an animation of `frames` frames
    /// with `motion` (by default nothing: the thesis firmware's tables are its own).
    ///
    /// # Errors
    /// The first frame whose tables or memory would overflow on some worker.
    fn preflight_animation(
        &self,
        scene: &Scene,
        topology: &Topology,
        vm: &VmPlan,
        motion: &Motion,
        frames: u32,
        coherence: bool,
    ) -> Result<(), RunError> {
        let _ = (scene, topology, vm, motion, frames, coherence);
        Ok(())
    }
}

/// Image pixels per cycle of quantum on a fully connected network with whole memories:
/// the quantum is an eighth of a cycle per pixel, between [`c40_sim::EXCHANGE_QUANTUM`]
/// and [`c40_sim::DEFAULT_QUANTUM`].
///
/// Why it scales with the image: a node that runs ahead takes an interrupt up to a
/// quantum late, and each frame has a handful of interrupt-driven exchanges on its
/// critical path (MOVEDATA, PIXLIST, the last job requests), whatever its size; a
/// coherent frame lasts about 150 cycles per image pixel on three workers. So a fixed
/// quantum costs a small image's frames proportionally more: 100 000 cycles keeps
/// thesis-20's coherent frames within 0.72 % at 640×480 but lengthens them by up to
/// 5.7 % at 160×120, and 2 000 by up to 1.4 % at 64×48 (measured against quantum 5,
/// 2026-12-15, `docs/execution-model.md`, "The default quantum"). At one cycle per 8
/// pixels the worst measured coherent frame is 0.42 % off (64×48 at 500; 160×120 at
/// 2 400 with 1–3 workers 0.19 %, 320×240 at 9 600 0.17 %, 640×480 at 38 400 0.22 %),
/// and a full 640×480 frame costs 0.13 % more host instructions at 38 400 than at
/// 100 000.
pub const QUANTUM_PIXELS_PER_CYCLE: u64 = 8;

/// The scheduler's quantum of a run given no `--quantum`, and why (one line for the
/// user), for an image of `pixels` pixels: on a fully connected network with whole
/// memories, [`QUANTUM_PIXELS_PER_CYCLE`]'s share of the image within
/// [`c40_sim::EXCHANGE_QUANTUM`] … [`c40_sim::DEFAULT_QUANTUM`];
/// [`c40_sim::EXCHANGE_QUANTUM`] when workers wait on round trips through busy nodes —
/// page requests, or messages forwarded hop by hop on a network that is not fully
/// connected (`docs/execution-model.md`, "The default quantum", has the measurements).
pub fn plan_quantum(topology: &Topology, vm: &VmPlan, pixels: u64) -> (Cycle, String) {
    if vm.vm == Vm::Pages {
        return (
            c40_sim::EXCHANGE_QUANTUM,
            "pages: every page is a round trip answered by a busy worker's interrupt routine"
                .to_string(),
        );
    }
    if !fully_connected(topology) {
        return (
            c40_sim::EXCHANGE_QUANTUM,
            "messages are forwarded by the interrupt routines of intermediate nodes".to_string(),
        );
    }
    (
        scaled_quantum(pixels),
        format!(
            "whole memories on a fully connected network: a cycle per {QUANTUM_PIXELS_PER_CYCLE} image pixels, {} to {}",
            c40_sim::EXCHANGE_QUANTUM,
            c40_sim::DEFAULT_QUANTUM
        ),
    )
}

/// The quantum of an image of `pixels` pixels on a fully connected network with whole
/// memories: [`QUANTUM_PIXELS_PER_CYCLE`]'s share of the image, within
/// [`c40_sim::EXCHANGE_QUANTUM`] … [`c40_sim::DEFAULT_QUANTUM`].
fn scaled_quantum(pixels: u64) -> Cycle {
    (pixels / QUANTUM_PIXELS_PER_CYCLE).clamp(c40_sim::EXCHANGE_QUANTUM, c40_sim::DEFAULT_QUANTUM)
}

/// `ppds run --help`'s line for `--quantum`: [`plan_quantum`]'s rule, formatted from its
/// constants.
pub fn quantum_help() -> String {
    let (lo, hi) = (c40_sim::EXCHANGE_QUANTUM, c40_sim::DEFAULT_QUANTUM);
    let vga = scaled_quantum(640 * 480);
    format!(
        "The scheduler's quantum in H1 cycles ({}, one comm-port word, is the reference) \
         [default: chosen per run: with whole memories on a fully connected network such as \
         the PPDS a cycle per {QUANTUM_PIXELS_PER_CYCLE} image pixels, {lo} to {hi} ({vga} at \
         640x480); {lo} with pages or on a network that forwards messages]",
        c40_sim::WORD_TIME
    )
}

/// Whether every message goes straight to its destination: the routes the firmware is
/// given ([`Topology::routes`], the `NetConfig` route tables) take one link between every
/// pair of nodes (the PPDS), so no node forwards.
fn fully_connected(topology: &Topology) -> bool {
    let routes = topology.routes();
    let n = topology.node_count();
    (0..n).all(|a| (0..n).all(|b| a == b || routes.hops(a, b) == Some(1)))
}

/// The project's root and worker firmware (`ppds-root`, `ppds-node`), computing in `T`
/// and charged as the C40: `Thesis<F40>` is the C40 itself.
pub struct Thesis<T>(PhantomData<fn() -> T>);

impl<T> Thesis<T> {
    /// The firmware.
    pub fn new() -> Self {
        Thesis(PhantomData)
    }
}

impl<T> Default for Thesis<T> {
    fn default() -> Self {
        Thesis::new()
    }
}

struct RootProgram<S>(ppds_root::RootConfig, PhantomData<fn() -> S>);
impl<S: Scalar> Program for RootProgram<S> {
    fn run<M: Machine>(self, m: &mut M) {
        ppds_root::Root::<S>::new(self.0).run(m)
    }
}

/// A worker and its page budget (0: whole memories).
struct WorkerProgram<S>(ppds_node::WorkerConfig, u32, PhantomData<fn() -> S>);
impl<S: Scalar> Program for WorkerProgram<S> {
    fn run<M: Machine>(self, m: &mut M) {
        ppds_node::Worker::<S>::new(self.0)
            .with_pages(self.1)
            .run(m)
    }
}

impl<T: Scalar> Firmware for Thesis<T> {
    type Wire = T;

    fn add_node(&self, net: &mut Network, cfg: NetConfig, tiles: Tiles) {
        self.add_node_vm(net, cfg, tiles, &VmPlan::whole("the default"))
    }

    fn add_node_vm(&self, net: &mut Network, cfg: NetConfig, tiles: Tiles, vm: &VmPlan) {
        let map = MemoryMap::PPDS;
        if cfg.me == cfg.root {
            net.add_node(
                map,
                RootProgram::<Metered<T, SimMeter>>(
                    ppds_root::RootConfig { net: cfg, tiles },
                    PhantomData,
                ),
            );
        } else {
            net.add_node(
                map,
                WorkerProgram::<Metered<T, SimMeter>>(
                    ppds_node::WorkerConfig { net: cfg, tiles },
                    vm.page_words,
                    PhantomData,
                ),
            );
        }
    }

    fn add_functional_node(
        &self,
        net: &mut FunctionalNetwork,
        cfg: NetConfig,
        tiles: Tiles,
    ) -> Result<(), RunError> {
        self.add_functional_node_vm(net, cfg, tiles, &VmPlan::whole("the default"))
    }

    fn add_functional_node_vm(
        &self,
        net: &mut FunctionalNetwork,
        cfg: NetConfig,
        tiles: Tiles,
        vm: &VmPlan,
    ) -> Result<(), RunError> {
        let map = MemoryMap::PPDS;
        if cfg.me == cfg.root {
            net.add_node(
                map,
                RootProgram::<T>(ppds_root::RootConfig { net: cfg, tiles }, PhantomData),
            );
        } else {
            net.add_node(
                map,
                WorkerProgram::<T>(
                    ppds_node::WorkerConfig { net: cfg, tiles },
                    vm.page_words,
                    PhantomData,
                ),
            );
        }
        Ok(())
    }

    fn reserved_words(&self) -> (u32, u32) {
        (
            ppds_root::END - LOCAL_SRAM_BASE,
            ppds_node::layout::MEMORY_BASE - LOCAL_SRAM_BASE,
        )
    }

    fn preflight(&self, scene: &Scene, topology: &Topology) -> Result<(), RunError> {
        self.preflight_vm(scene, topology, &VmPlan::whole("the default"), Frames::One)
    }

    fn plan_vm(
        &self,
        scene: &Scene,
        topology: &Topology,
        opts: &RunOptions,
    ) -> Result<VmPlan, RunError> {
        plan_vm::<T>(scene, topology, opts)
    }

    fn preflight_vm(
        &self,
        scene: &Scene,
        topology: &Topology,
        vm: &VmPlan,
        frames: Frames,
    ) -> Result<(), RunError> {
        check_root_limits::<T>(scene)?;
        let tiles = partition_run::<T>(scene, topology, frames);
        check_tile_widths(scene, &tiles)?;
        for need in worker_memory_run::<T>(scene, topology, &tiles, vm.page_words, frames) {
            if !need.fits {
                return Err(RunError::Memory(need.shortfall()));
            }
        }
        Ok(())
    }

    fn preflight_animation(
        &self,
        scene: &Scene,
        topology: &Topology,
        vm: &VmPlan,
        motion: &Motion,
        frames: u32,
        coherence: bool,
    ) -> Result<(), RunError> {
        check_animation::<T>(scene, topology, motion, frames, vm.page_words, coherence)
    }
}

/// The largest primitive record of `scene`, in words with `w`-word scalars.
fn largest_record(scene: &Scene, w: u32) -> u32 {
    use ppds_raytrace::footprint::object_words;
    scene
        .objects
        .iter()
        .map(|o| object_words(shape_size(&o.shape), w).min(u32::MAX as u64) as u32)
        .max()
        .unwrap_or(0)
}

/// The animation's tables and memory, frame by frame, before the run. A worker takes at
/// most `ppds_node::layout::MAX_MOVED` moved spheres a frame (its MOVEDATA table) and
/// `MAX_XFER` transfers (its XFER inbox), and rebuilds its hierarchy every frame over
/// the objects it holds then, below its animation tables; each of these used to stop a
/// run in the frame it overflowed ("more moved objects in a frame than the worker's
/// buffer" for balls-3 with every sphere moving, "XFER inbox full" for balls-3 with
/// `--moving 200` in frame 2). The PC replays who holds which sphere in every frame
/// ([`crate::holders::replay`]: the motion, the workers' containment checks and the
/// root's holder bits, in the firmware's scalar) and names the first frame and worker
/// that would overflow. `page_words` and `coherence` are the run's (they size the
/// animation tables).
///
/// # Errors
/// The first frame in which a worker would get more than `MAX_MOVED` moved spheres or
/// `MAX_XFER` transfers, or would hold more than its memory rebuilds; a motion script
/// that does not fit the scene.
fn check_animation<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    motion: &Motion,
    frames: u32,
    page_words: u32,
    coherence: bool,
) -> Result<(), RunError> {
    use ppds_node::layout::{MAX_MOVED, MAX_XFER};
    if frames < 2 {
        return Ok(());
    }
    let run = Frames::of(frames, coherence);
    let tiles = partition_run::<W>(scene, topology, run);
    let needs = worker_memory_run::<W>(scene, topology, &tiles, page_words, run);
    // What the user can change: the random motion's count and speed, or the script.
    let fewer = match motion {
        Motion::Random { .. } => "move fewer spheres (--moving N)",
        Motion::Script(_) => "move fewer spheres in that frame of the motion script",
    };
    let slower = match motion {
        Motion::Random { .. } => {
            "move fewer spheres (--moving N) or move them more slowly (--speed)"
        }
        Motion::Script(_) => {
            "move fewer spheres, or move them by less, in that frame of the motion script"
        }
    };
    for f in holders_on::<W>(scene, topology, &tiles, motion, frames)? {
        if let Some((node, &h)) = f.moved.iter().enumerate().find(|&(_, &h)| h > MAX_MOVED) {
            return Err(RunError::Options(format!(
                "frame {} moves {} spheres, and node {node} holds {h} of them, more than the {MAX_MOVED} a worker takes in a frame (its MOVEDATA table); {fewer} or spread the scene over more workers (--nodes)",
                f.frame, f.moved_total
            )));
        }
        if let Some((node, &x)) = f
            .transfers_in
            .iter()
            .enumerate()
            .find(|&(_, &x)| x > MAX_XFER)
        {
            return Err(RunError::Options(format!(
                "in frame {}, node {node} would receive {x} transfers of moving spheres from its neighbours (one per sender and sphere), more than the {MAX_XFER} a worker takes in a frame (its XFER inbox); {slower}",
                f.frame
            )));
        }
        // A worker that cannot hold the first frame is the check before the run's to
        // refuse (`Firmware::preflight_vm`), not this one's.
        for need in needs.iter().filter(|n| n.fits) {
            if let Some(Some(held)) = f.held.get(need.node) {
                let later = need.holding(held);
                if !later.fits {
                    let mut e = later.shortfall();
                    e.detail = format!(
                        "in frame {}, when it holds {} objects ({} at the start; {fewer}): {}",
                        f.frame, held.objects, need.objects, e.detail
                    );
                    return Err(RunError::Memory(e));
                }
            }
        }
    }
    Ok(())
}

/// Who holds which moving sphere in frames 2 to `frames` of `motion` on `topology`, with
/// or without `coherence` ([`crate::holders::replay`] over the run's division of space,
/// the root's bounds and its first assignment of the objects).
///
/// # Errors
/// A motion script that does not fit the scene or the run.
pub fn animation_holders<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    motion: &Motion,
    frames: u32,
    coherence: bool,
) -> Result<Vec<crate::holders::FrameHolders>, RunError> {
    let tiles = partition_run::<W>(scene, topology, Frames::of(frames, coherence));
    holders_on::<W>(scene, topology, &tiles, motion, frames)
}

/// [`animation_holders`] over the division of space `tiles` (the run's, already chosen).
fn holders_on<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    tiles: &Tiles,
    motion: &Motion,
    frames: u32,
) -> Result<Vec<crate::holders::FrameHolders>, RunError> {
    let moves = motion
        .frame_moves::<W>(scene, frames)
        .map_err(RunError::Motion)?;
    let bounds = root_bounds::<W>(scene);
    let initial: Vec<u128> = scene
        .objects
        .iter()
        .map(|o| ppds_root::assign::<W>(&bounds, tiles, &root_box::<W>(&o.shape)))
        .collect();
    Ok(crate::holders::replay::<W>(
        scene, topology, tiles, &bounds, &initial, &moves,
    ))
}

/// The frames a run renders: `opts.frames`, else thesis-20's ten for the built-in scene
/// and one for a scene file.
pub fn run_frames(opts: &RunOptions) -> u32 {
    opts.frames.unwrap_or(if opts.scene.is_none() {
        THESIS_FRAMES
    } else {
        1
    })
}

/// The virtual memory a run of `scene` on `topology` uses: what `opts.vm` forces, else
/// the thesis's whole memories unless some worker's cache (of the run's frames: an
/// animated worker keeps its animation tables and object list, `worker_memory_run`)
/// cannot hold the other workers' permanent memories all at once (one of them larger
/// than the cache: a
/// whole-memory transfer cannot fit at all; together larger: a pixel whose rays cross
/// every space cannot have them all) — then pages, as the balanced split is used when
/// the equal one does not fit. The page budget is
/// `opts.page_words` or [`DEFAULT_PAGE_WORDS`], at least the smallest page the scene
/// allows ([`ppds_raytrace::pager::min_budget`]).
///
/// # Errors
/// A page budget below the smallest page or above `MAX_PAGE_WORDS`, pages with
/// motion picture coherence (its nets tell remote records by the whole memory that
/// holds them), or a page budget with whole memories (forced or chosen).
pub fn plan_vm<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    opts: &RunOptions,
) -> Result<VmPlan, RunError> {
    use ppds_raytrace::pager::{min_budget, MAX_PAGE_WORDS};
    let w = W::WORDS as u32;
    let least = min_budget(w, largest_record(scene, w));
    let budget = match opts.page_words {
        Some(b) if b < least || b > MAX_PAGE_WORDS => {
            return Err(RunError::Options(format!(
                "--page-words {b}: a page must hold a composite with four of the scene's largest records ({least} words here) and at most {MAX_PAGE_WORDS} words"
            )))
        }
        Some(b) => b,
        None => DEFAULT_PAGE_WORDS.max(least),
    };
    if opts.vm == Some(Vm::Whole) && opts.page_words.is_some() {
        return Err(RunError::Options(
            "--page-words sets the page budget of --vm pages; --vm whole sends whole memories"
                .into(),
        ));
    }
    let pages = |reason: String| VmPlan {
        vm: Vm::Pages,
        page_words: budget,
        reason,
    };
    let plan = match opts.vm {
        Some(Vm::Whole) => VmPlan::whole("--vm whole"),
        Some(Vm::Pages) => pages("--vm pages".into()),
        None => {
            let frames = Frames::of(run_frames(opts), opts.coherence);
            let tiles = partition_run::<W>(scene, topology, frames);
            let needs = worker_memory_run::<W>(scene, topology, &tiles, 0, frames);
            // The worst pair: the largest excess of a permanent memory over a cache.
            let mut worst: Option<(usize, u64, usize, u64)> = None;
            for a in &needs {
                for b in needs.iter().filter(|b| b.node != a.node) {
                    let excess = b.permanent_words as i128 - a.cache_words as i128;
                    if excess > 0 && worst.is_none_or(|(_, p, _, c)| excess > p as i128 - c as i128)
                    {
                        worst = Some((b.node, b.permanent_words, a.node, a.cache_words));
                    }
                }
            }
            // Else the worker whose cache cannot hold all the others' memories at once
            // (a pixel whose rays cross every space would empty it again and again).
            let all = needs.iter().map(|n| n.permanent_words).sum::<u64>();
            let crowded = needs
                .iter()
                .map(|a| (a.node, all - a.permanent_words, a.cache_words))
                .filter(|&(_, others, cache)| others > cache)
                .max_by_key(|&(_, others, cache)| others - cache);
            match (worst, crowded) {
                (Some((owner, words, at, cache)), _) => pages(format!(
                    "node {owner}'s permanent memory ({words} words) is larger than node {at}'s cache ({cache} words), so a whole-memory transfer cannot fit (force either with --vm)"
                )),
                (None, Some((at, others, cache))) => pages(format!(
                    "the other workers' permanent memories ({others} words) do not fit node {at}'s cache ({cache} words) at once, so a pixel whose rays cross their spaces cannot have them all (force either with --vm)"
                )),
                (None, None) => VmPlan::whole(
                    "every worker's cache holds all the other workers' permanent memories",
                ),
            }
        }
    };
    if let (Vm::Whole, Some(b)) = (plan.vm, opts.page_words) {
        // Chosen, not forced (that is refused above): a budget that nothing would use.
        return Err(RunError::Options(format!(
            "--page-words {b} sets the page budget of pages, but this run sends whole memories ({}); add --vm pages to render with pages",
            plan.reason
        )));
    }
    if plan.vm == Vm::Pages && opts.coherence {
        return Err(RunError::Options(format!(
            "pages ({}) do not go with --coherence: its nets tell which worker holds a remote record by the whole memory it came in; use --vm whole, or render without --coherence",
            plan.reason
        )));
    }
    Ok(plan)
}

/// What the NFF reader accepts in f64 may be degenerate in the firmware's scalar: a
/// radius of 1e-39 is 0 as a C40 or IEEE single, `from` and `at` 1e-8 apart coincide.
/// The firmware would stop at run time ("sphere radius must be > 0" on some worker);
/// here the same checks, in the same arithmetic on the values as the wire carries them
/// (`ppds_raytrace::store_sphere`, `store_cone`, `Scene::set_view`), refuse the scene
/// before the run, naming the object and the scalar.
// `!(x > 0)` as the firmware writes it: a NaN is degenerate too.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn check_degenerate_in<W: Scalar>(scene: &Scene) -> Result<(), RunError> {
    use ppds_raytrace::Vec3;
    let v = |p: glam::DVec3| Vec3::new(stored::<W>(p.x), stored::<W>(p.y), stored::<W>(p.z));
    let zero = W::zero();
    let refuse = |what: String| {
        Err(RunError::SceneLimit(format!(
            "{what} in {} arithmetic (the firmware would refuse it at run time); use --scalar f64 or move the values apart",
            W::NAME
        )))
    };
    let c = &scene.camera;
    let view = v(c.at) - v(c.from);
    if !(view.length() > zero) {
        return refuse(format!(
            "the view's from {} and at {} coincide",
            c.from, c.at
        ));
    }
    if !(view.normalize().cross(v(c.up)).length() > zero) {
        return refuse(format!(
            "the view's up {} is zero or parallel to the view direction",
            c.up
        ));
    }
    for o in &scene.objects {
        match &o.shape {
            Shape::Sphere { radius, .. } if !(stored::<W>(*radius) > zero) => {
                return refuse(format!(
                    "object {} (a sphere) has radius {radius:e}, which is 0",
                    o.id
                ));
            }
            Shape::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
            } => {
                let (rb, ra) = (stored::<W>(*base_radius), stored::<W>(*apex_radius));
                if !(rb > zero || ra > zero) {
                    return refuse(format!(
                        "object {} (a cone) has radii {base_radius:e} and {apex_radius:e}, both 0",
                        o.id
                    ));
                }
                if !((v(*apex) - v(*base)).length() > zero) {
                    return refuse(format!(
                        "object {} (a cone) has its base {base} and apex {apex} at one point",
                        o.id
                    ));
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// The scene against the root's buffers: lights, surfaces, and the largest object
/// message (`ppds_root::MAX_LIGHTS`, `MAX_SURFACES`, `MAX_OBJECT_WORDS`).
///
/// # Errors
/// The first limit the scene passes, naming the object.
pub fn check_root_limits<W: Scalar>(scene: &Scene) -> Result<(), RunError> {
    check_degenerate_in::<W>(scene)?;
    let w = W::WORDS as u64;
    if scene.lights.len() as u64 > ppds_root::MAX_LIGHTS as u64 {
        return Err(RunError::SceneLimit(format!(
            "the scene has {} lights; the root takes at most {}",
            scene.lights.len(),
            ppds_root::MAX_LIGHTS
        )));
    }
    if scene.surfaces.len() as u64 > ppds_root::MAX_SURFACES as u64 {
        return Err(RunError::SceneLimit(format!(
            "the scene has {} surfaces; the root takes at most {}",
            scene.surfaces.len(),
            ppds_root::MAX_SURFACES
        )));
    }
    // The root keeps an object message from the PC in a ring slot of `MAX_OBJECT_WORDS`
    // words (the kind, the message, its length: at most `MAX_OBJECT_WORDS - 2` message
    // words, or it stops with "object message longer than the root's buffer"), and
    // forwards it to its workers as an OBJ, in OBJP parts when it is longer than a
    // landing buffer. Only a polygon's message grows: POLY is id, surface, count and
    // the vertices, 3 + 3nw words.
    let ring = ppds_root::MAX_OBJECT_WORDS as u64 - 2;
    // The largest OBJ (kind and the ring's message) must fit a worker's OBJP stage.
    const { assert!(ppds_root::MAX_OBJECT_WORDS - 1 <= ppds_node::layout::OBJ_STAGE_WORDS) };
    for o in &scene.objects {
        if let Shape::Polygon { vertices } = &o.shape {
            let poly = 3 + 3 * w * vertices.len() as u64;
            if poly > ring {
                return Err(RunError::SceneLimit(format!(
                    "object {} (a polygon of {} vertices) is too large for the root: its POLY message has {poly} words and the root's object buffer holds {ring}; at most {} vertices with {} scalars",
                    o.id,
                    vertices.len(),
                    (ring - 3) / (3 * w),
                    W::NAME
                )));
            }
        }
    }
    Ok(())
}

/// The root hands out blocks of whole rows of a tile, at most `ppds_root::MAX_BLOCK`
/// pixels (a worker's IMAGE buffer, the root's relay buffer): a tile wider than that
/// cannot be handed out (the root would stop with "an image tile wider than the largest
/// block").
///
/// # Errors
/// [`RunError::SceneLimit`] naming the image width, the tile's and the limit.
pub fn check_tile_widths(scene: &Scene, tiles: &Tiles) -> Result<(), RunError> {
    let (width, height) = scene.camera.resolution;
    for t in 0..tiles.count() {
        let (x0, x1, _, _) = tiles.image_rect(t, width, height);
        if x1 - x0 > ppds_root::MAX_BLOCK {
            return Err(RunError::SceneLimit(format!(
                "the image is {width} pixels wide and tile {t} {} pixels: a block is whole rows of a tile, at most {} pixels (ppds_root::MAX_BLOCK); use a narrower image",
                x1 - x0,
                ppds_root::MAX_BLOCK
            )));
        }
    }
    Ok(())
}

/// A worker's memory budget for a scene.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WorkerNeed {
    /// The worker.
    pub node: usize,
    /// Objects the root will send it.
    pub objects: u64,
    /// Words of the scene record (view, lights, surfaces, shadow cache).
    pub scene_words: u64,
    /// Words of the stand-ins for every node's space.
    pub stand_in_words: u64,
    /// Words of the object list (the firmware gives it a sixteenth of what is left, at
    /// least 64).
    pub list_words: u64,
    /// Words the objects and their hierarchy take at the build's peak.
    pub peak_words: u64,
    /// Words the permanent objects and hierarchy keep after the build.
    pub permanent_words: u64,
    /// Words the worker has for all of this (`ppds_node::layout::available_words`).
    pub available: u64,
    /// Words of the page buffer (with pages: `ppds_node::layout::PAGE_BUF_HEADER` and
    /// the budget; 0 with whole memories).
    pub page_buffer_words: u64,
    /// Words of the cache of remote memories or pages, once the hierarchy is built:
    /// everything above the permanent memory but the page buffer and the animation
    /// tables.
    pub cache_words: u64,
    /// Words of the animation tables a run of more than one frame keeps for good
    /// (`ppds_node::layout::anim_words` of the worker's net slots; 0 for one frame).
    pub animation_words: u64,
    /// The run has more than one frame: the page buffer and the animation tables are
    /// taken from the permanent arena before the build, not laid over the object list
    /// after it.
    pub animated: bool,
    /// Whether it fits.
    pub fits: bool,
}

impl WorkerNeed {
    /// Words needed: the scene record, the stand-ins, the object list and the build's
    /// peak (when animating, with the page buffer and the animation tables below it).
    pub fn needed(&self) -> u64 {
        if self.animated {
            return self.scene_words
                + self.stand_in_words
                + self.list_words.max(self.objects)
                + self.page_buffer_words
                + self.animation_words
                + self.peak_words;
        }
        (self.scene_words
            + self.stand_in_words
            + self.list_words.max(self.objects)
            + self.peak_words)
            .max(
                self.scene_words
                    + self.stand_in_words
                    + self.permanent_words
                    + self.page_buffer_words,
            )
    }

    /// This need when the worker holds `held` in a later frame of the animation: its
    /// object list, animation tables and page buffer stay where the first frame put them,
    /// and the hierarchy is rebuilt below them over what it holds then
    /// (`ppds_node::anim::next_scene`, step 6).
    pub fn holding(&self, held: &ppds_raytrace::footprint::Footprint) -> WorkerNeed {
        let below = self.available.saturating_sub(
            self.scene_words
                + self.stand_in_words
                + self.list_words
                + self.page_buffer_words
                + self.animation_words,
        );
        WorkerNeed {
            objects: held.objects,
            peak_words: held.peak(),
            permanent_words: held.permanent(),
            cache_words: below.saturating_sub(held.permanent()),
            fits: self.fits && held.peak() <= below && held.objects <= self.list_words,
            ..self.clone()
        }
    }

    fn shortfall(&self) -> MemoryShortfall {
        MemoryShortfall {
            node: self.node,
            objects: self.objects,
            needed: self.needed(),
            available: self.available,
            detail: format!(
                "scene record {} + stand-ins {} + object list {}{} + objects and hierarchy at the build's peak {} words; use more workers (--nodes) so that each holds a smaller part of the scene{}",
                self.scene_words,
                self.stand_in_words,
                self.list_words.max(self.objects),
                if self.animated {
                    format!(
                        " + page buffer {} + animation tables {}",
                        self.page_buffer_words, self.animation_words
                    )
                } else {
                    String::new()
                },
                self.peak_words,
                if self.animated { ", or render one frame" } else { "" }
            ),
        }
    }
}

/// The scene's bounds as the root holds them (from the PC's `scene_bounds`, in the
/// firmware's scalar): what `ppds_root::assign` divides into the workers' spaces.
fn root_bounds<W: Scalar>(scene: &Scene) -> ppds_root::Bounds<W> {
    let sb = encode::scene_bounds(scene);
    [
        [stored::<W>(sb.min.x), stored::<W>(sb.max.x)],
        [stored::<W>(sb.min.y), stored::<W>(sb.max.y)],
        [stored::<W>(sb.min.z), stored::<W>(sb.max.z)],
    ]
}

/// Numbers of `scene` that the firmware's scalar `W` cannot hold: beyond its range
/// (they saturate, `F40::from_f64`: the C40's and f32's largest is about 3.4e38) or so
/// small they become zero. The PC sends them as the board holds them, so the frames
/// are not of the scene as written; one warning per number, naming where it is (the
/// run prints them with the scene's other warnings and keeps them in its summary).
pub fn scene_range_warnings<W: Scalar>(scene: &Scene) -> Vec<String> {
    fn check<W: Scalar>(out: &mut Vec<String>, what: String, x: f64) {
        let largest = stored::<W>(f64::MAX).to_f64();
        let held = stored::<W>(x).to_f64();
        let name = W::NAME;
        // Saturated or overflowed: held far from the value, which rounding never does (a
        // stored number keeps 24 bits; the C40's most negative number, −2^128, is one
        // beyond the most positive, so the test is on the held value, not on `largest`).
        let saturated = x.is_finite()
            && (held.is_infinite() || (x.abs() > 1.0 && (held - x).abs() > 1e-6 * x.abs()));
        if saturated {
            // The C40 saturates (`largest` is its largest number); IEEE formats overflow.
            let range = if largest.is_finite() {
                format!(" (about ±{largest:.3e})")
            } else {
                String::new()
            };
            out.push(format!(
                "warning: {what}: {x:e} is beyond the range of {name} numbers{range}: the board holds {held:.3e}, so the frames are not of the scene as written"
            ));
        } else if x != 0.0 && held == 0.0 {
            out.push(format!(
                "warning: {what}: {x:e} is too small for {name} numbers: the board holds 0"
            ));
        }
    }
    fn point<W: Scalar>(out: &mut Vec<String>, what: &str, v: glam::DVec3) {
        for (axis, x) in ["x", "y", "z"].into_iter().zip([v.x, v.y, v.z]) {
            check::<W>(out, format!("{what} {axis}"), x);
        }
    }
    let mut out = Vec::new();
    let c = &scene.camera;
    point::<W>(&mut out, "view `from`", c.from);
    point::<W>(&mut out, "view `at`", c.at);
    point::<W>(&mut out, "view `up`", c.up);
    check::<W>(&mut out, "view `hither`".into(), c.hither);
    check::<W>(&mut out, "view `angle`".into(), c.angle);
    point::<W>(&mut out, "background `b`", scene.background);
    for (i, l) in scene.lights.iter().enumerate() {
        point::<W>(&mut out, &format!("light {}", i + 1), l.position);
    }
    for (i, f) in scene.surfaces.iter().enumerate() {
        let what = |field: &str| format!("surface {} `f` {field}", i + 1);
        point::<W>(&mut out, &what("colour"), f.color);
        for (field, x) in [
            ("Kd", f.kd),
            ("Ks", f.ks),
            ("Shine", f.shine),
            ("T", f.kt),
            ("ior", f.ior),
        ] {
            check::<W>(&mut out, what(field), x);
        }
    }
    let before_objects = out.len();
    for o in &scene.objects {
        let name = |part: &str| format!("object {} ({}) {part}", o.id, o.shape.kind_name());
        match &o.shape {
            Shape::Sphere { center, radius } => {
                point::<W>(&mut out, &name("centre"), *center);
                check::<W>(&mut out, name("radius"), *radius);
            }
            Shape::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
            } => {
                point::<W>(&mut out, &name("base"), *base);
                check::<W>(&mut out, name("base radius"), *base_radius);
                point::<W>(&mut out, &name("apex"), *apex);
                check::<W>(&mut out, name("apex radius"), *apex_radius);
            }
            Shape::Polygon { vertices } => {
                for (k, v) in vertices.iter().enumerate() {
                    point::<W>(&mut out, &name(&format!("vertex {}", k + 1)), *v);
                }
            }
            Shape::Patch { vertices, normals } => {
                for (k, (v, n)) in vertices.iter().zip(normals).enumerate() {
                    point::<W>(&mut out, &name(&format!("vertex {}", k + 1)), *v);
                    point::<W>(&mut out, &name(&format!("normal {}", k + 1)), *n);
                }
            }
        }
    }
    // The bounds the PC derives from the objects (`encode::scene_bounds`), when every
    // field is in range: a sphere at 3e38 of radius 1e38 still reaches beyond.
    if out.len() == before_objects && !scene.objects.is_empty() {
        let b = encode::scene_bounds(scene);
        point::<W>(&mut out, "the scene's bounds (from its objects) min", b.min);
        point::<W>(&mut out, "the scene's bounds (from its objects) max", b.max);
    }
    out
}

/// What a worker's memory sees of an object: its kind and, for a polygon, its vertex
/// count (`ppds_raytrace::footprint`).
pub(crate) fn shape_size(shape: &Shape) -> ppds_raytrace::footprint::ShapeSize {
    use ppds_raytrace::footprint::ShapeSize;
    match shape {
        Shape::Sphere { .. } => ShapeSize::Sphere,
        Shape::Cone { .. } => ShapeSize::Cone,
        Shape::Polygon { vertices } => ShapeSize::Polygon {
            vertices: vertices.len() as u32,
        },
        Shape::Patch { .. } => ShapeSize::Patch,
    }
}

/// `x` as the firmware holds it after loading it from a message.
pub(crate) fn stored<W: Scalar>(x: f64) -> W {
    W::from_words(W::from_f64(x).to_words())
}

/// The box the root computes for an object (its `object_box`): centre ± radius for
/// spheres and for both discs of a cone, the vertices of polygons and patches.
fn root_box<W: Scalar>(shape: &Shape) -> ppds_root::Bounds<W> {
    let mut b = [[W::from_f64(f64::MAX), W::from_f64(-f64::MAX)]; 3];
    let mut grow = |c: glam::DVec3, r: W| {
        for (k, x) in [c.x, c.y, c.z].into_iter().enumerate() {
            let x = stored::<W>(x);
            b[k][0] = b[k][0].min(x - r);
            b[k][1] = b[k][1].max(x + r);
        }
    };
    match shape {
        Shape::Sphere { center, radius } => grow(*center, stored::<W>(*radius).abs()),
        Shape::Cone {
            base,
            base_radius,
            apex,
            apex_radius,
        } => {
            grow(*base, stored::<W>(*base_radius).abs());
            grow(*apex, stored::<W>(*apex_radius).abs());
        }
        Shape::Polygon { vertices } => vertices.iter().for_each(|v| grow(*v, W::zero())),
        Shape::Patch { vertices, .. } => vertices.iter().for_each(|v| grow(*v, W::zero())),
    }
    b
}

/// Each worker's memory budget for `scene` on `topology`, predicting the root's
/// assignment of objects to workers exactly (`ppds_root::assign` in the firmware's own
/// arithmetic) and the worker's layout (`ppds_node::layout`).
pub fn worker_memory<W: Scalar>(scene: &Scene, topology: &Topology) -> Vec<WorkerNeed> {
    worker_memory_on::<W>(scene, topology, &partition::<W>(scene, topology))
}

/// The division of space the run uses (`ppds_protocol::tiles`): the thesis's equal split
/// (§4.4.2) when every worker's part fits its memory, else the balanced split by object
/// count (`Tiles::balanced`, over the objects' box centres as the root computes them).
pub fn partition<W: Scalar>(scene: &Scene, topology: &Topology) -> Tiles {
    partition_run::<W>(scene, topology, Frames::One)
}

/// [`partition`] for a run of `frames`: the equal split when every worker's part fits
/// the memory it has in such a run (an animated worker keeps its animation tables for
/// good, [`worker_memory_run`]), else the balanced split. An animation whose equal split
/// fits one frame but not the tables was refused before, though the balanced split
/// could hold it.
pub fn partition_run<W: Scalar>(scene: &Scene, topology: &Topology, frames: Frames) -> Tiles {
    let (n, root) = (topology.node_count() as u32, topology.root() as u32);
    let plain = Tiles::for_network(n, root);
    if worker_memory_run::<W>(scene, topology, &plain, 0, frames)
        .iter()
        .all(|w| w.fits)
    {
        return plain;
    }
    let mut centres: Vec<(f64, f64)> = scene
        .objects
        .iter()
        .map(|o| {
            let b = root_box::<W>(&o.shape);
            let c = |k: usize| (b[k][0].to_f64() + b[k][1].to_f64()) / 2.0;
            (c(0), c(1))
        })
        .collect();
    Tiles::balanced(n, root, &mut centres)
}

/// [`worker_memory`] for the division of space `tiles`.
pub fn worker_memory_on<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    tiles: &Tiles,
) -> Vec<WorkerNeed> {
    worker_memory_vm::<W>(scene, topology, tiles, 0)
}

/// How many frames a run renders, as a worker's memory sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frames {
    /// One frame: nothing is kept for the next.
    One,
    /// More than one: each worker keeps the animation tables (and, with coherence, its
    /// net table) for good.
    Animated {
        /// Motion picture coherence (the nets).
        coherence: bool,
    },
}

impl Frames {
    /// The frames of a run of `frames` frames, with or without coherence.
    pub fn of(frames: u32, coherence: bool) -> Frames {
        if frames > 1 {
            Frames::Animated { coherence }
        } else {
            Frames::One
        }
    }
}

/// [`worker_memory_on`] with pages of `page_words` words (0: whole memories), for one
/// frame: the page buffer goes at the top of memory once the hierarchy is built, over
/// the object list (`ppds_node`).
pub fn worker_memory_vm<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    tiles: &Tiles,
    page_words: u32,
) -> Vec<WorkerNeed> {
    worker_memory_run::<W>(scene, topology, tiles, page_words, Frames::One)
}

/// [`worker_memory_vm`] for a run of `frames`. An animated worker first takes the page
/// buffer (with pages) and its animation tables from the top of the permanent arena, for
/// good, and builds its hierarchy in what is left (`ppds_node`, `Worker::run`; the net
/// slots by the worker's own rule, `ppds_node::layout::animation_net_slots`). This is
/// the first frame's need; the objects later frames bring are `check_animation`'s
/// (through [`WorkerNeed::holding`]).
pub fn worker_memory_run<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    tiles: &Tiles,
    page_words: u32,
    frames: Frames,
) -> Vec<WorkerNeed> {
    use ppds_raytrace::footprint::{footprint, scene_words, ShapeSize};
    let n = topology.node_count();
    let root = topology.root();
    let tiles = *tiles;
    let bounds = root_bounds::<W>(scene);
    let mut shapes: Vec<Vec<ShapeSize>> = vec![Vec::new(); n];
    for o in &scene.objects {
        let mask = ppds_root::assign::<W>(&bounds, &tiles, &root_box::<W>(&o.shape));
        let size = shape_size(&o.shape);
        for (node, s) in shapes.iter_mut().enumerate().take(n.min(128)) {
            if node != root && mask & (1u128 << node) != 0 {
                s.push(size);
            }
        }
    }
    let w = W::WORDS as u32;
    let available = ppds_node::layout::available_words() as u64;
    let sw = scene_words(
        scene.lights.len() as u32,
        scene.surfaces.len() as u32,
        ppds_raytrace::MAX_LEVEL,
        w,
    );
    let stand_ins = n as u64 * ppds_raytrace::layout::obj::header(w) as u64;
    (0..n)
        .filter(|&node| node != root)
        .map(|node| {
            let f = footprint(shapes[node].iter().copied(), w);
            let rest = available.saturating_sub(sw + stand_ins);
            let list = (rest / 16).max(64);
            let perm = rest.saturating_sub(list);
            let page_buffer = if page_words == 0 {
                0
            } else {
                (ppds_node::layout::PAGE_BUF_HEADER + page_words) as u64
            };
            let (animated, animation, fits, cache) = match frames {
                Frames::One => {
                    let after = rest.saturating_sub(f.permanent());
                    let fits = f.peak() <= perm && page_buffer <= after;
                    (false, 0, fits, after.saturating_sub(page_buffer))
                }
                Frames::Animated { coherence } => {
                    let free = perm.saturating_sub(page_buffer);
                    // The worker sizes its net table once its object records are in the
                    // arena: what is free then is below them too.
                    let slots = ppds_node::layout::animation_net_slots(
                        coherence,
                        f.objects,
                        free.saturating_sub(f.object_words),
                        w,
                    );
                    let animation = ppds_node::layout::anim_words(slots) as u64;
                    let below = free.saturating_sub(animation);
                    let fits = page_buffer + animation <= perm && f.peak() <= below;
                    (true, animation, fits, below.saturating_sub(f.permanent()))
                }
            };
            let fits = fits && sw + stand_ins <= available && f.objects <= list;
            WorkerNeed {
                node,
                objects: f.objects,
                scene_words: sw,
                stand_in_words: stand_ins,
                list_words: list,
                peak_words: f.peak(),
                permanent_words: f.permanent(),
                available,
                page_buffer_words: page_buffer,
                cache_words: cache,
                animation_words: animation,
                animated,
                fits,
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// Topologies
// ---------------------------------------------------------------------------------------

/// The topology for `workers` workers: the PPDS wiring with its first `workers + 1`
/// nodes for 1 to 3, else the most cube-like 3-D grid of `workers + 1` nodes (a 2-D grid
/// or a line when the count does not factor into three sides), root in a corner.
///
/// # Errors
/// No workers, or more nodes than the firmware supports.
pub fn topology_for_workers(workers: u32) -> Result<Topology, RunError> {
    if workers == 0 {
        return Err(RunError::Options(
            "--nodes must be at least 1: the root traces nothing, so a run needs a worker".into(),
        ));
    }
    let n = workers as usize + 1;
    if n > MAX_NODES {
        return Err(RunError::Options(format!(
            "--nodes {workers}: the firmware supports at most {} workers ({MAX_NODES} nodes with the root)",
            MAX_NODES - 1
        )));
    }
    if workers <= 3 {
        let full = topology::ppds();
        if workers == 3 {
            return Ok(full);
        }
        let mut spec = full.into_spec();
        spec.name = format!("ppds-{workers}w");
        spec.nodes = n;
        spec.links.retain(|l| l.a.node < n && l.b.node < n);
        return Topology::new(spec).map_err(RunError::Topology);
    }
    // The sides x ≥ y ≥ z with x·y·z = n and the smallest x + y + z.
    let mut best = (n, 1, 1);
    for z in 1..=n {
        if z * z * z > n {
            break;
        }
        if !n.is_multiple_of(z) {
            continue;
        }
        for y in z..=n / z {
            if y * y > n / z {
                break;
            }
            if (n / z).is_multiple_of(y) {
                let x = n / z / y;
                if x + y + z < best.0 + best.1 + best.2 {
                    best = (x, y, z);
                }
            }
        }
    }
    let (x, y, z) = best;
    let t = if z > 1 {
        topology::grid3d(x, y, z, RootAt::Corner)
    } else {
        topology::grid2d(x, y, RootAt::Corner)
    };
    t.map_err(RunError::Topology)
}

/// Each node's view of the network: its id, the root, the route table and (on the root)
/// the card's port.
///
/// # Errors
/// More nodes than the firmware's route table holds.
pub fn net_configs(t: &Topology) -> Result<Vec<NetConfig>, RunError> {
    let n = t.node_count();
    if n > MAX_NODES {
        return Err(RunError::Options(format!(
            "topology {} has {n} nodes; the firmware supports at most {MAX_NODES}",
            t.name()
        )));
    }
    // Refuse a network whose routes can deadlock (rings) before anything runs.
    crate::routes::check(t).map_err(RunError::Options)?;
    let routes = t.routes();
    let card = t.printer_port();
    Ok((0..n)
        .map(|me| {
            let mut table = [NO_ROUTE; MAX_NODES];
            for (d, e) in table.iter_mut().enumerate().take(n) {
                if let Some(p) = routes.next_port(me, d) {
                    *e = p.number();
                }
            }
            NetConfig {
                me: me as u32,
                root: t.root() as u32,
                nodes: n as u32,
                routes: table,
                pc_port: if me == t.root() {
                    card.port.number()
                } else {
                    NO_ROUTE
                },
            }
        })
        .collect())
}

// ---------------------------------------------------------------------------------------
// The run
// ---------------------------------------------------------------------------------------

/// The report sink and, when asked, the trace file, as one sink.
struct Sinks {
    report: Rc<RefCell<ReportSink>>,
    file: Option<Rc<RefCell<FileSink>>>,
}

impl TraceSink for Sinks {
    fn begin(&mut self, h: &TraceHeader) {
        self.report.borrow_mut().begin(h);
        if let Some(f) = &self.file {
            f.borrow_mut().begin(h);
        }
    }
    fn event(&mut self, e: &TraceEvent) {
        self.report.borrow_mut().event(e);
        if let Some(f) = &self.file {
            f.borrow_mut().event(e);
        }
    }
    fn finish(&mut self) {
        self.report.borrow_mut().finish();
        if let Some(f) = &self.file {
            f.borrow_mut().finish();
        }
    }
    /// The trace file keeps every event; the report alone needs no FIFO accesses.
    fn wants_accesses(&self) -> bool {
        self.file.is_some() || self.report.borrow().wants_accesses()
    }
}

/// Loads the scene: `(scene, name, warnings)`.
///
/// # Errors
/// The NFF reader's error (`file:line`).
pub fn load_scene(path: Option<&Path>) -> Result<(Scene, String, Vec<String>), RunError> {
    let (parsed, name) = match path {
        Some(p) => (
            nff::read_file(p).map_err(|e| RunError::Scene(Box::new(e)))?,
            p.display().to_string(),
        ),
        None => (
            nff::parse_str(THESIS_20, "thesis-20.nff").map_err(|e| RunError::Scene(Box::new(e)))?,
            THESIS_20_NAME.to_string(),
        ),
    };
    let warnings = parsed.warnings.iter().map(|w| w.to_string()).collect();
    Ok((parsed.scene, name, warnings))
}

/// Runs `opts` with the project's firmware in the scalar format it names.
///
/// # Errors
/// See [`RunError`]; a run that started and failed gives [`RunError::Failed`] with what
/// it produced.
pub fn run(opts: &RunOptions) -> Result<RunSummary, RunError> {
    match opts.scalar {
        ScalarKind::C40 => run_with(opts, &Thesis::<F40>::new()),
        ScalarKind::F32 => run_with(opts, &Thesis::<f32>::new()),
        ScalarKind::F64 => run_with(opts, &Thesis::<f64>::new()),
    }
}

/// Runs `opts` with `firmware` on the nodes; with `check_against_full`, runs the same
/// motion again as a full re-render and adds the comparison to the report.
///
/// # Errors
/// See [`RunError`].
pub fn run_with<F: Firmware>(opts: &RunOptions, firmware: &F) -> Result<RunSummary, RunError> {
    check_paths(opts)?;
    if !opts.check_against_full {
        return run_once(opts, firmware, true);
    }
    if !opts.coherence {
        return Err(RunError::Options(
            "--check-against-full compares a coherence run with the full re-render of the same motion: add --coherence".into(),
        ));
    }
    let first = RunOptions {
        json: None,
        keep_frames: true,
        ..opts.clone()
    };
    let mut summary = match run_once(&first, firmware, true) {
        Ok(s) => s,
        Err(RunError::Failed(s)) => {
            write_json(opts, &s.report)?;
            return Err(RunError::Failed(s));
        }
        Err(e) => return Err(e),
    };
    if opts.progress {
        eprintln!("ppds: --check-against-full: the same motion again, re-rendered in full");
    }
    let full = RunOptions {
        coherence: false,
        check_against_full: false,
        out: None,
        trace: None,
        json: None,
        keep_frames: true,
        ..opts.clone()
    };
    // The scene's warnings were shown with the first run.
    match run_once(&full, firmware, false) {
        Ok(f) => {
            let errors: Vec<_> = summary
                .frames
                .iter()
                .zip(&f.frames)
                .filter_map(|(a, b)| a.image.compare(&b.image).ok())
                .collect();
            summary.report.add_check(&f.report, &errors);
        }
        Err(e) => {
            let what = format!("--check-against-full: the full re-render did not finish: {e}");
            summary.report.outcome.ok = false;
            summary.report.outcome.error = Some(what);
            write_json(opts, &summary.report)?;
            return Err(RunError::Failed(Box::new(summary)));
        }
    }
    if !opts.keep_frames {
        summary.frames.clear();
    }
    write_json(opts, &summary.report)?;
    Ok(summary)
}

fn write_json(opts: &RunOptions, rep: &Report) -> Result<(), RunError> {
    if let Some(path) = &opts.json {
        std::fs::write(path, rep.to_json() + "\n").map_err(|e| {
            RunError::Io(format!("{}: cannot write the report: {e}", path.display()))
        })?;
    }
    Ok(())
}

/// The motion `opts` asks for, checked against the scene: the [`Motion`] and the
/// spheres that can move.
fn motion_of(opts: &RunOptions, scene: &Scene) -> Result<(Motion, u32), RunError> {
    let movers = motion::movers(scene).len() as u32;
    let m = match &opts.motion {
        Some(path) => {
            if opts.moving.is_some() {
                return Err(RunError::Options(
                    "--moving sets how many spheres the random motion moves; a motion script (--motion) names the objects it moves".into(),
                ));
            }
            Motion::Script(MotionScript::read_file(path).map_err(RunError::Motion)?)
        }
        None => {
            if let Some(n) = opts.moving {
                if n == 0 || n > movers {
                    return Err(RunError::Options(format!(
                        "--moving {n}: the scene has {movers} sphere(s) that can move (only spheres move, the first {}); give 1 to {movers}",
                        ppds_protocol::motion::MAX_MOVERS
                    )));
                }
            }
            Motion::Random {
                seed: opts.seed,
                speed: opts.speed,
                moving: opts.moving,
            }
        }
    };
    Ok((m, movers))
}

/// The files a run writes must not be one another, nor a file it reads: `--json s.nff`
/// would overwrite the scene, `--json x --trace x` lose one of the two. Paths are
/// compared as the file system resolves them (a file that does not exist yet by its
/// absolute path), so `./a` and `a` are the same file.
fn check_paths(opts: &RunOptions) -> Result<(), RunError> {
    fn resolved(p: &Path) -> PathBuf {
        std::fs::canonicalize(p)
            .or_else(|_| std::path::absolute(p))
            .unwrap_or_else(|_| p.to_path_buf())
    }
    let inputs = [
        ("the scene", &opts.scene),
        ("the topology", &opts.topology),
        ("the motion script", &opts.motion),
    ];
    let outputs = [("--json", &opts.json), ("--trace", &opts.trace)];
    for (i, (name, path)) in outputs.iter().enumerate() {
        let Some(path) = path else { continue };
        let r = resolved(path);
        for (input, other) in &inputs {
            if other.as_deref().is_some_and(|o| resolved(o) == r) {
                return Err(RunError::Options(format!(
                    "{name} {} is {input} file: the run would overwrite its own input",
                    path.display()
                )));
            }
        }
        for (other_name, other) in &outputs[i + 1..] {
            if other.as_deref().is_some_and(|o| resolved(o) == r) {
                return Err(RunError::Options(format!(
                    "{name} and {other_name} name the same file, {}: one would overwrite the other",
                    path.display()
                )));
            }
        }
    }
    Ok(())
}

/// A warning when `dir` holds frame files past this run's `frames` (from an earlier,
/// longer run into the same directory): they are left alone, but must not be taken for
/// this run's.
fn stale_frames(dir: &Path, frames: u32) -> Option<String> {
    let mut stale: Vec<u32> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            let k: u32 = name
                .strip_prefix("frame-")?
                .strip_suffix(".png")?
                .parse()
                .ok()?;
            (k > frames).then_some(k)
        })
        .collect();
    stale.sort_unstable();
    let (first, last) = (*stale.first()?, *stale.last()?);
    Some(format!(
        "warning: {} holds {} frame file(s) from an earlier run ({} … {}); this run writes {frames} and leaves them",
        dir.display(),
        stale.len(),
        crate::pc::program::frame_file_name(first),
        crate::pc::program::frame_file_name(last)
    ))
}

/// One run of `opts` (no comparison run); with progress on, the scene's warnings are
/// shown when `show_warnings` (a comparison run of the same scene does not repeat them).
fn run_once<F: Firmware>(
    opts: &RunOptions,
    firmware: &F,
    show_warnings: bool,
) -> Result<RunSummary, RunError> {
    let (mut scene, scene_name, mut scene_warnings) = load_scene(opts.scene.as_deref())?;
    scene_warnings.extend(scene_range_warnings::<F::Wire>(&scene));
    if opts.progress && show_warnings {
        for w in &scene_warnings {
            eprintln!("{w}");
        }
    }
    let (width, height) = opts.size.unwrap_or(scene.camera.resolution);
    if width == 0 || height == 0 || width as u64 * height as u64 > MAX_PIXELS {
        return Err(RunError::Options(format!(
            "image size {width}x{height}: each side must be at least 1 and the image at most {MAX_PIXELS} pixels"
        )));
    }
    scene.camera.resolution = (width, height);
    let frames = run_frames(opts);
    if frames == 0 {
        return Err(RunError::Options("--frames must be at least 1".into()));
    }
    if !(opts.epsilon.is_finite() && opts.epsilon >= 0.0) {
        return Err(RunError::Options(format!(
            "epsilon {} must be a finite number of scene units, at least 0",
            opts.epsilon
        )));
    }
    if opts.backend == Backend::Functional {
        if opts.trace.is_some() {
            return Err(RunError::Options(
                "--trace needs the timed backend: the functional backend has no time to record"
                    .into(),
            ));
        }
        if opts.quantum.is_some() {
            return Err(RunError::Options(
                "--quantum is a setting of the timed backend; the functional backend has no time"
                    .into(),
            ));
        }
    }
    if !opts.speed.is_finite() {
        return Err(RunError::Options(format!(
            "motion speed {} is not a number",
            opts.speed
        )));
    }
    if let Some(t) = opts.net_threshold {
        if !(t.is_finite() && t >= 0.0) {
            return Err(RunError::Options(format!(
                "net threshold {t} must be a finite weight, at least 0"
            )));
        }
    }
    let (motion, movers) = motion_of(opts, &scene)?;
    let motion_name = match &motion {
        Motion::Script(s) => format!("script {}", s.name),
        Motion::Random { .. } => "random".to_string(),
    };
    let topology = match (&opts.topology, opts.workers) {
        (Some(_), Some(_)) => {
            return Err(RunError::Options(
                "give --nodes or --topology, not both".into(),
            ))
        }
        (Some(path), None) => Topology::from_file(path).map_err(RunError::Topology)?,
        (None, w) => topology_for_workers(w.unwrap_or(3))?,
    };
    if topology.node_count() < 2 {
        return Err(RunError::Options(format!(
            "topology {} has no worker: the root traces nothing, so a run needs at least 2 nodes",
            topology.name()
        )));
    }
    let configs = net_configs(&topology)?;
    let root = topology.root();
    let card_at = topology.printer_port();
    let format = if opts.rgb {
        PixelFormat::Rgb
    } else {
        PixelFormat::Grey
    };
    let mut start_flags = if opts.rgb { flags::RGB } else { 0 };
    if opts.motion.is_none() {
        start_flags |= flags::RANDOM_MOTION;
    }
    if opts.coherence {
        start_flags |= flags::COHERENCE;
    }
    if opts.local_first {
        start_flags |= flags::LOCAL_FIRST;
    }
    let start = StartParams {
        moving: opts.moving,
        net_threshold: opts.net_threshold,
        frames,
        flags: start_flags,
        block_rows: opts.block_rows,
        max_pixels: opts.max_pixels,
        epsilon: opts.epsilon,
        seed: opts.seed,
        speed: opts.speed,
    };
    let stream = encode::encode_scene::<F::Wire>(
        &scene,
        &EncodeOptions {
            root: root as u32,
            size: Some((width, height)),
            start,
        },
    )
    .map_err(RunError::Encode)?;
    let vm = firmware.plan_vm(&scene, &topology, opts)?;
    firmware.preflight_vm(&scene, &topology, &vm, Frames::of(frames, opts.coherence))?;
    firmware.preflight_animation(&scene, &topology, &vm, &motion, frames, opts.coherence)?;
    if opts.progress {
        eprintln!("ppds: virtual memory: {}", vm.describe());
    }

    // Outputs.
    if let Some(dir) = &opts.out {
        if let Some(w) = stale_frames(dir, frames) {
            if opts.progress {
                eprintln!("{w}");
            }
            scene_warnings.push(w);
        }
    }
    let writer = match &opts.out {
        Some(dir) => Some(FrameWriter::spawn(dir).map_err(RunError::Io)?),
        None => None,
    };
    let file = match &opts.trace {
        Some(p) => {
            Some(Rc::new(RefCell::new(FileSink::create(p).map_err(|e| {
                RunError::Io(format!("the trace file: {e}"))
            })?)))
        }
        None => None,
    };
    let wall = Instant::now();
    // The PC's MOTION messages, one per frame after the first (scripted motion only).
    let motion_messages: Vec<Vec<u32>> = match &motion {
        Motion::Script(_) => motion
            .frame_moves::<F::Wire>(&scene, frames)
            .map_err(RunError::Motion)?
            .iter()
            .enumerate()
            .map(|(k, m)| encode::motion::<F::Wire>(root as u32, k as u32 + 1, m))
            .collect::<Result<_, _>>()
            .map_err(RunError::Encode)?,
        Motion::Random { .. } => Vec::new(),
    };
    let pc = PcProgram::new(
        PcConfig {
            root: root as u32,
            width,
            height,
            format,
            frames,
            progress: opts.progress,
            keep_frames: opts.keep_frames,
        },
        stream,
        writer.as_ref().and_then(FrameWriter::sender),
    )
    .with_motion(motion_messages)
    .with_frame_count(opts.frame_count.clone());
    let card = Card::new(pc, opts.printer_rate).map_err(RunError::Options)?;
    let tiles = partition_run::<F::Wire>(&scene, &topology, Frames::of(frames, opts.coherence));

    if opts.backend == Backend::Functional {
        let info = RunInfo {
            scene: scene_name,
            topology: topology.name().to_string(),
            nodes: topology.node_count(),
            root,
            card: (card_at.node, card_at.port.number()),
            scalar: <F::Wire as Scalar>::NAME.to_string(),
            backend: Backend::Functional.name().to_string(),
            quantum: 0,
            quantum_reason: "the functional backend has no time".to_string(),
            seed: opts.seed,
            width,
            height,
            pixels: format.to_string(),
            frames,
            epsilon: opts.epsilon,
            printer_port_bytes_per_second: opts.printer_rate,
            cycles_per_second: c40_sim::time::CYCLES_PER_SECOND,
            link_word_cycles: 0,
            coherence: opts.coherence,
            motion: motion_name.clone(),
            moving: opts.moving,
            movers,
            net_threshold: opts.net_threshold,
            local_first: opts.local_first,
            vm: vm.vm.name().to_string(),
            page_words: (vm.vm == Vm::Pages).then_some(vm.page_words),
            vm_reason: vm.reason.clone(),
            scene_warnings: scene_warnings.clone(),
        };
        return run_functional(
            firmware,
            FunctionalSetup {
                configs: &configs,
                vm: vm.clone(),
                tiles,
                topology: &topology,
                card,
                info,
                wall,
                writer,
                json: opts.json.as_deref(),
                scene_warnings,
                stop: opts.stop.clone(),
            },
        );
    }

    // The network.
    let (quantum, quantum_reason) = match opts.quantum {
        Some(q) => (q, "--quantum".to_string()),
        None => plan_quantum(&topology, &vm, u64::from(width) * u64::from(height)),
    };
    if opts.progress {
        eprintln!("ppds: quantum: {quantum} cycles ({quantum_reason})");
    }
    let mut net = Network::new(
        SimConfig::default()
            .with_quantum(quantum)
            .without_link_events()
            .without_annotations(),
    );
    for cfg in &configs {
        firmware.add_node_vm(&mut net, *cfg, tiles, &vm);
    }
    let timing = LinkTiming::default();
    net.wire(&topology, timing)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    net.attach_device(card_at.node, card_at.port.number(), Box::new(card))
        .map_err(|e| RunError::Setup(e.to_string()))?;
    let sink = Rc::new(RefCell::new(ReportSink::new()));
    let info = RunInfo {
        scene: scene_name,
        topology: topology.name().to_string(),
        nodes: topology.node_count(),
        root,
        card: (card_at.node, card_at.port.number()),
        scalar: <F::Wire as Scalar>::NAME.to_string(),
        backend: Backend::Timed.name().to_string(),
        quantum,
        quantum_reason,
        seed: opts.seed,
        width,
        height,
        pixels: format.to_string(),
        frames,
        epsilon: opts.epsilon,
        printer_port_bytes_per_second: opts.printer_rate,
        cycles_per_second: c40_sim::time::CYCLES_PER_SECOND,
        link_word_cycles: timing.word_cycles,
        coherence: opts.coherence,
        motion: motion_name,
        moving: opts.moving,
        movers,
        net_threshold: opts.net_threshold,
        local_first: opts.local_first,
        vm: vm.vm.name().to_string(),
        page_words: (vm.vm == Vm::Pages).then_some(vm.page_words),
        vm_reason: vm.reason.clone(),
        scene_warnings: scene_warnings.clone(),
    };
    let header = TraceHeader {
        seed: opts.seed as u64,
        config: vec![
            ("scene".into(), info.scene.clone()),
            ("topology".into(), info.topology.clone()),
            ("scalar".into(), info.scalar.clone()),
            ("quantum".into(), quantum.to_string()),
            ("size".into(), format!("{width}x{height}")),
            ("pixels".into(), info.pixels.clone()),
            ("frames".into(), frames.to_string()),
            (
                "printer-port-bytes-per-second".into(),
                opts.printer_rate.to_string(),
            ),
            // What makes two animations differ (a trace of one is not another's).
            ("epsilon".into(), opts.epsilon.to_string()),
            ("coherence".into(), opts.coherence.to_string()),
            ("motion".into(), info.motion.clone()),
            ("speed".into(), opts.speed.to_string()),
            (
                "moving".into(),
                opts.moving.map_or("all".to_string(), |n| n.to_string()),
            ),
            ("vm".into(), info.vm.clone()),
        ],
        ..TraceHeader::default()
    };
    net.set_trace(
        Box::new(Sinks {
            report: sink.clone(),
            file: file.clone(),
        }),
        header,
    );

    // Run.
    if let Some(stop) = &opts.stop {
        net.set_stop(stop.0.clone());
    }
    let mut outcome = net.run();
    let mut pc_results = PcResults::default();
    let mut card_stats = Default::default();
    for d in outcome.devices.iter_mut() {
        if let Some(c) = d.as_any().downcast_mut::<Card<PcProgram>>() {
            pc_results = c.pc_mut().take_results();
            card_stats = c.stats();
        }
    }
    let written = writer.map(FrameWriter::finish).unwrap_or_default();
    let mut trace_error = None;
    if let Some(f) = &file {
        if let Err(e) = f.borrow_mut().close() {
            trace_error = Some(format!("the trace file: {e}"));
        }
    }
    let wall_seconds = wall.elapsed().as_secs_f64();
    let nodes: Vec<NodeEnd> = outcome
        .nodes
        .iter()
        .map(|n| NodeEnd {
            time: n.time,
            finished: n.finished,
            compute: n.stats().compute,
            wait: n.stats().wait,
            interrupt: n.stats().interrupt,
        })
        .collect();
    let frames_kept = std::mem::take(&mut pc_results.frames);
    let error = outcome
        .result
        .as_ref()
        .err()
        .map(|e| e.to_string())
        .or_else(|| output_error(&written, trace_error));
    let (reserved_root, reserved_worker) = firmware.reserved_words();
    let sink_ref = sink.borrow();
    let rep = Report::build(ReportInputs {
        info,
        sink: &sink_ref,
        nodes,
        local_words: MemoryMap::PPDS.local_sram_words,
        reserved: (reserved_root, reserved_worker),
        pc: &pc_results,
        card: card_stats,
        error,
        host: host_figures(wall_seconds, &written),
    });
    drop(sink_ref);
    conclude(
        rep,
        opts.json.as_deref(),
        pc_results.stop_sent,
        frames_kept,
        written,
        scene_warnings,
    )
}

/// A run whose emulation ended cleanly fails all the same when its output could not be
/// written (a full disk, a frame file that cannot be replaced, a trace that cannot be
/// written): the error names the files. `None` when everything was written.
fn output_error(written: &Written, trace: Option<String>) -> Option<String> {
    let parts: Vec<String> = written
        .error()
        .map(|e| format!("writing frames: {e}"))
        .into_iter()
        .chain(trace)
        .collect();
    (!parts.is_empty()).then(|| format!("its output could not be written: {}", parts.join("; ")))
}

/// The host's figures a run knows when it ends (the peak RSS is read last, by
/// [`conclude`]).
fn host_figures(wall_seconds: f64, written: &Written) -> HostFigures {
    HostFigures {
        wall_seconds,
        frames_written: written
            .paths
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        ..HostFigures::default()
    }
}

/// The end of every run, timed or functional: the peak RSS into the report, the report
/// written as JSON when asked, and the summary as the result: `Ok` when the run finished
/// and the PC sent STOP, else [`RunError::Failed`] with everything it produced.
fn conclude(
    mut rep: Report,
    json: Option<&Path>,
    stop_sent: bool,
    frames: Vec<Frame>,
    written: Written,
    scene_warnings: Vec<String>,
) -> Result<RunSummary, RunError> {
    rep.host.peak_rss_kib = report::peak_rss_kib();
    if let Some(path) = json {
        std::fs::write(path, rep.to_json() + "\n").map_err(|e| {
            RunError::Io(format!("{}: cannot write the report: {e}", path.display()))
        })?;
    }
    let ok = rep.outcome.ok && stop_sent;
    let summary = RunSummary {
        report: rep,
        frames,
        written,
        scene_warnings,
    };
    if ok {
        Ok(summary)
    } else {
        Err(RunError::Failed(Box::new(summary)))
    }
}

/// What a functional run needs from [`run_with`]'s set-up.
struct FunctionalSetup<'a> {
    configs: &'a [NetConfig],
    vm: VmPlan,
    tiles: Tiles,
    topology: &'a Topology,
    card: Card<PcProgram>,
    info: RunInfo,
    wall: Instant,
    writer: Option<FrameWriter>,
    json: Option<&'a Path>,
    scene_warnings: Vec<String>,
    stop: Option<StopFlag>,
}

/// The run on the functional backend: the same nodes, links and card with no time. The
/// report has the frames the PC received and the wall time; its cycles and emulated
/// times are zero and `run.backend` says `functional`.
fn run_functional<F: Firmware>(
    firmware: &F,
    s: FunctionalSetup<'_>,
) -> Result<RunSummary, RunError> {
    let card_at = s.topology.printer_port();
    let mut net = FunctionalNetwork::new();
    for cfg in s.configs {
        firmware.add_functional_node_vm(&mut net, *cfg, s.tiles, &s.vm)?;
    }
    net.wire(s.topology)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    net.attach_device(card_at.node, card_at.port.number(), Box::new(s.card))
        .map_err(|e| RunError::Setup(e.to_string()))?;
    if let Some(stop) = &s.stop {
        net.set_stop(stop.0.clone());
    }
    let mut outcome = net.run();
    let mut pc_results = PcResults::default();
    let mut card_stats = card_stats_untimed(Default::default());
    for d in outcome.devices.iter_mut() {
        if let Some(c) = d.as_any().downcast_mut::<Card<PcProgram>>() {
            pc_results = c.pc_mut().take_results();
            card_stats = card_stats_untimed(c.stats());
        }
    }
    let written = s.writer.map(FrameWriter::finish).unwrap_or_default();
    let wall_seconds = s.wall.elapsed().as_secs_f64();
    let finished = outcome.result.is_ok();
    let nodes = vec![
        NodeEnd {
            finished,
            ..NodeEnd::default()
        };
        s.topology.node_count()
    ];
    let frames_kept = std::mem::take(&mut pc_results.frames);
    let error = outcome
        .result
        .as_ref()
        .err()
        .map(|e| e.to_string())
        .or_else(|| output_error(&written, None));
    let (reserved_root, reserved_worker) = firmware.reserved_words();
    let sink = ReportSink::new();
    let mut rep = Report::build(ReportInputs {
        info: s.info,
        sink: &sink,
        nodes,
        local_words: MemoryMap::PPDS.local_sram_words,
        reserved: (reserved_root, reserved_worker),
        pc: &pc_results,
        card: card_stats,
        error,
        host: host_figures(wall_seconds, &written),
    });
    // No time: the PC's frame timings count the card's own clock, not the board's.
    rep.host.emulated_seconds = 0.0;
    rep.host.real_time_factor = 0.0;
    conclude(
        rep,
        s.json,
        pc_results.stop_sent,
        frames_kept,
        written,
        s.scene_warnings,
    )
}

/// The card's counts without its clock: bytes and runs stay, cycles go (a functional
/// run's card runs on its own clock, which measures nothing about the board).
fn card_stats_untimed(mut c: crate::pc::card::CardStats) -> crate::pc::card::CardStats {
    c.busy_cycles = 0;
    c.stall_cycles = 0;
    c.first_byte = None;
    c.last_byte = 0;
    c
}

/// The frames of a summary as images (a convenience for tests).
pub fn images(s: &RunSummary) -> Vec<&Image> {
    s.frames.iter().map(|f| &f.image).collect()
}

#[cfg(test)]
mod quantum_plan_tests {
    use super::*;

    #[test]
    fn numbers_the_board_cannot_hold_are_named_and_the_rest_are_not() {
        let text = "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\n\
                    resolution 8 8\nl 1 1 1\nf 1 1 1 1 0 0 0 1\n\
                    s 0 0 0 1e39\ns 1e-40 0 0 1\ns 3e38 -3e38 1e-30 2.5\n\
                    s -3.4028236e38 0 0 1\n";
        let scene = nff::parse_str(text, "t.nff").unwrap().scene;
        let c40 = scene_range_warnings::<F40>(&scene);
        assert_eq!(c40.len(), 2, "{c40:?}");
        assert!(
            c40[0].starts_with("warning: object 1 (sphere) radius: 1e39 is beyond the range of c40 numbers (about ±3.403e38): the board holds 3.403e38"),
            "{}",
            c40[0]
        );
        assert_eq!(
            c40[1],
            "warning: object 2 (sphere) centre x: 1e-40 is too small for c40 numbers: the board holds 0"
        );
        assert!(scene_range_warnings::<f64>(&scene).is_empty());
        let f32s = scene_range_warnings::<f32>(&scene);
        assert!(f32s[0].contains("object 1 (sphere) radius"), "{f32s:?}");
        // The background and the surfaces go to the board too.
        let text = "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\n\
                    resolution 8 8\nb 1e39 0 0\nl 1 1 1\nf 1 1 1 1 0 1e39 0 1\ns 0 0 0 1\n";
        let scene = nff::parse_str(text, "t.nff").unwrap().scene;
        let w: Vec<String> = scene_range_warnings::<F40>(&scene)
            .iter()
            .map(|w| w.split(':').nth(1).unwrap_or("").trim().to_string())
            .collect();
        assert_eq!(w, ["background `b` x", "surface 1 `f` Shine"]);
        // Each field in range, the bounds beyond.
        let text = "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\n\
                    resolution 8 8\nl 1 1 1\nf 1 1 1 1 0 0 0 1\ns 3e38 0 0 1e38\n";
        let scene = nff::parse_str(text, "t.nff").unwrap().scene;
        let w = scene_range_warnings::<F40>(&scene);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("warning: the scene's bounds (from its objects) max x: 4e38"),
            "{w:?}"
        );
    }

    #[test]
    fn choices_parse_their_names_and_list_them_when_unknown() {
        for k in [ScalarKind::C40, ScalarKind::F32, ScalarKind::F64] {
            assert_eq!(k.name().parse::<ScalarKind>(), Ok(k));
            assert_eq!(k.to_string(), k.name());
        }
        for b in [Backend::Timed, Backend::Functional] {
            assert_eq!(b.name().parse::<Backend>(), Ok(b));
        }
        for v in [Vm::Whole, Vm::Pages] {
            assert_eq!(v.name().parse::<Vm>(), Ok(v));
        }
        assert_eq!(
            "f16".parse::<ScalarKind>(),
            Err("unknown scalar format \"f16\" (use c40, f32 or f64)".to_string())
        );
        assert_eq!(
            "x".parse::<Backend>(),
            Err("unknown backend \"x\" (use timed or functional)".to_string())
        );
        assert_eq!(one_of(&["a"]), "a");
        assert_eq!(one_of(&[]), "");
    }

    #[test]
    fn the_quantum_scales_with_the_image_only_without_pages_or_forwarding() {
        let whole = VmPlan::whole("test");
        let pages = VmPlan {
            vm: Vm::Pages,
            page_words: 256,
            reason: "test".to_string(),
        };
        // The PPDS with 1, 2 and 3 workers: every node linked to every other.
        for workers in 1..=3 {
            let t = topology_for_workers(workers).unwrap();
            // A cycle per 8 pixels: 640x480 → 38 400, 160x120 → 2 400.
            assert_eq!(plan_quantum(&t, &whole, 640 * 480).0, 38_400, "{workers}");
            assert_eq!(plan_quantum(&t, &whole, 160 * 120).0, 2_400, "{workers}");
            // Tiny images get the exchange quantum, huge ones the cap.
            assert_eq!(
                plan_quantum(&t, &whole, 64 * 48).0,
                c40_sim::EXCHANGE_QUANTUM
            );
            assert_eq!(
                plan_quantum(&t, &whole, 4096 * 4096).0,
                c40_sim::DEFAULT_QUANTUM
            );
            assert_eq!(
                plan_quantum(&t, &pages, 640 * 480).0,
                c40_sim::EXCHANGE_QUANTUM
            );
        }
        // A grid forwards the root's messages through its nodes.
        let grid = topology_for_workers(8).unwrap();
        let (q, why) = plan_quantum(&grid, &whole, 640 * 480);
        assert_eq!(q, c40_sim::EXCHANGE_QUANTUM);
        assert!(why.contains("forwarded"), "{why}");
        const { assert!(c40_sim::EXCHANGE_QUANTUM < c40_sim::DEFAULT_QUANTUM) };
        // `ppds run --help` states the rule with the PPDS's quantum at 640x480.
        let help = quantum_help();
        let vga = plan_quantum(&topology_for_workers(3).unwrap(), &whole, 640 * 480).0;
        assert!(help.contains(&format!("({vga} at 640x480)")), "{help}");
        assert!(help.contains(&format!(
            "a cycle per {QUANTUM_PIXELS_PER_CYCLE} image pixels"
        )));
    }
}
