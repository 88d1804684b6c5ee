//! The bench file (`results/bench.json`): what `ppds bench` measured, section by section,
//! each with the machine, commit, date and command that produced it. `ppds chart` reads
//! it back; every figure of `docs/results.md` comes from here.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file's format name.
pub const FORMAT: &str = "ppds-bench";
/// The file's version.
pub const VERSION: u32 = 1;

/// Where and when a section was measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// The machine.
    pub machine: Machine,
    /// `git rev-parse --short HEAD` of the working directory (`-dirty` with local
    /// changes), or `unknown`.
    pub commit: String,
    /// UTC date and time, `YYYY-MM-DD hh:mm`.
    pub date: String,
    /// The command that measured it.
    pub command: String,
    /// Host seconds the section took.
    pub seconds: f64,
    /// Whether it ran in quick mode (smaller images, fewer frames and runs).
    pub quick: bool,
}

/// The host machine.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// Cores the process may use (`nproc`).
    pub nproc: usize,
    /// `model name` of `/proc/cpuinfo`.
    pub cpu: String,
    /// `/proc/loadavg`'s 1-minute load when the section started (other jobs on the
    /// machine).
    pub load_before: Option<f64>,
}

/// The workload a section ran.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Workload {
    /// `thesis-20` (the built-in scene).
    pub scene: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Frames per run.
    pub frames: u32,
    /// Worker nodes.
    pub workers: u32,
    /// Runs per configuration (medians are over these).
    pub runs: usize,
}

/// One quantum of the fidelity sweep.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QuantumPoint {
    /// The scheduler's quantum, cycles.
    pub quantum: u64,
    /// Emulated cycles of each frame (deterministic).
    pub frame_cycles: Vec<u64>,
    /// Emulated seconds of the whole run.
    pub emulated_seconds: f64,
    /// Wall seconds of each run.
    pub wall_seconds: Vec<f64>,
    /// Their median.
    pub wall_median: f64,
    /// Host CPU seconds (user + system) of each run: what the run cost the host, less
    /// sensitive than wall time to the other jobs of a shared machine.
    #[serde(default)]
    pub cpu_seconds: Vec<f64>,
    /// Their median.
    #[serde(default)]
    pub cpu_median: f64,
    /// The largest per-frame difference from the reference quantum, % of the reference
    /// frame's time.
    pub max_frame_error_pct: f64,
    /// The mean of the per-frame differences, %.
    pub mean_frame_error_pct: f64,
    /// Emulated ÷ median wall seconds.
    pub real_time_factor: f64,
}

/// Speed and fidelity: thesis-20 at each quantum on the timed emulator and on the
/// functional backend, interleaved run by run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SpeedSection {
    /// Where and when.
    pub meta: Meta,
    /// What ran.
    pub workload: Workload,
    /// `c40_sim::sched::WORD_TIME`.
    pub reference_quantum: u64,
    /// The quantum `ppds run` chooses for the workload (`run::plan_quantum`).
    pub default_quantum: u64,
    /// One per quantum, ascending.
    pub quanta: Vec<QuantumPoint>,
    /// Wall seconds of each functional run (f64, untimed).
    pub functional_wall_seconds: Vec<f64>,
    /// Their median.
    pub functional_wall_median: f64,
    /// Host CPU seconds of each functional run.
    #[serde(default)]
    pub functional_cpu_seconds: Vec<f64>,
    /// Per run: wall(timed, C40, default quantum) ÷ wall(functional, f64).
    pub overhead_pairs: Vec<f64>,
    /// Frames of the functional runs and of the timed runs paired with them: the
    /// workload's, or 1 when the functional backend cannot run the animation (the pair
    /// is then frame 1 on both, run back to back).
    #[serde(default)]
    pub overhead_frames: u32,
    /// Wall seconds of the timed runs (C40, default quantum) paired with the functional
    /// runs when those ran fewer frames than the sweep (else empty: the sweep's runs at
    /// the default quantum are the pairs).
    #[serde(default)]
    pub overhead_timed_wall_seconds: Vec<f64>,
    /// Host CPU seconds of the timed runs paired with the functional runs (the sweep's
    /// default-quantum runs when `overhead_timed_wall_seconds` is empty).
    #[serde(default)]
    pub overhead_timed_cpu_seconds: Vec<f64>,
    /// Failed runs (configuration and error), if any.
    pub errors: Vec<String>,
}

/// One scalar format on one backend.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FormatPoint {
    /// `c40`, `f32`, `f64`.
    pub scalar: String,
    /// `timed` or `functional`.
    pub backend: String,
    /// Median wall seconds of the run.
    pub wall_seconds: f64,
    /// Median host CPU seconds of the run.
    #[serde(default)]
    pub cpu_seconds: f64,
    /// Emulated seconds of frame 1 (timed runs).
    pub emulated_seconds: Option<f64>,
    /// Frame 1 against the reference renderer: PSNR, dB (`null` when identical).
    pub psnr_db: Option<f64>,
    /// Pixels that differ.
    pub differing: usize,
    /// The largest difference, grey levels.
    pub max_diff: u8,
}

/// One network size.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessorPoint {
    /// Workers.
    pub workers: u32,
    /// Emulated seconds of each frame.
    pub frame_seconds: Vec<f64>,
    /// Mean over frames 2… (the thesis's Figure 28 leaves out the first).
    pub mean_later_seconds: f64,
    /// Mean over the workers of the compute share of frames 2… (%).
    pub worker_compute_pct: f64,
    /// Printer-port busy share of frames 2… (%).
    pub printer_port_pct: f64,
    /// Wall seconds of the run.
    pub wall_seconds: f64,
}

/// The calibration question: one full frame on one worker against the thesis's T.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Emulated seconds of a full frame on one worker (frame 2: no scene loading).
    pub one_worker_frame_seconds: f64,
    /// The same frame's worker compute, seconds.
    pub one_worker_compute_seconds: f64,
    /// Seconds the frame's bytes need at 166 KB/s (the printer-port bound).
    pub printer_port_seconds: f64,
    /// The thesis's T (§6.1.2).
    pub thesis_t_seconds: f64,
    /// Emulated ÷ thesis.
    pub ratio: f64,
    /// Frame size of the measurement.
    pub width: u32,
    /// Frame size of the measurement.
    pub height: u32,
}

/// Image accuracy, number formats, network sizes and the calibration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AccuracySection {
    /// Where and when.
    pub meta: Meta,
    /// What ran (frames: of the network-size runs; the formats run frame 1).
    pub workload: Workload,
    /// Wall seconds of the reference renderer (one thread).
    pub reference_wall_seconds: f64,
    /// Per format and backend.
    pub formats: Vec<FormatPoint>,
    /// 1, 2, 3 workers, C40, default quantum.
    pub processors: Vec<ProcessorPoint>,
    /// Whether every frame is bit-identical on 1, 2 and 3 workers.
    pub identical_across_workers: bool,
    /// Frames that differ between network sizes (`frame: workers a vs b, n pixels`).
    pub worker_differences: Vec<String>,
    /// One worker against the thesis.
    pub calibration: Option<Calibration>,
    /// Failed runs, if any.
    pub errors: Vec<String>,
}

/// One frame of a coherence run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CoherenceFrame {
    /// Emulated seconds of the frame.
    pub seconds: f64,
    /// Pixels re-traced (all of them in a full re-render).
    pub retraced: u64,
    /// Frame-to-frame coherence as the thesis defines it (§6.1): pixels not tagged for
    /// recomputation ÷ all pixels (0 for a full re-render).
    pub coherence: f64,
    /// Pixels that differ from the ground truth (the frame fully re-rendered with the
    /// same arithmetic, or the reference renderer: the section says which).
    pub differing: usize,
    /// The largest difference, grey levels.
    pub max_diff: u8,
    /// PSNR against the ground truth, dB (`null` when identical).
    pub psnr_db: Option<f64>,
    /// Pixels that differ from the full re-render of the same frame with the same
    /// arithmetic (the method's own error, without the arithmetic's; `null` when not
    /// compared, and 0 for the full re-render itself).
    #[serde(default)]
    pub differing_from_full: Option<usize>,
    /// PSNR against that full re-render, dB (`null` when identical or not compared).
    #[serde(default)]
    pub psnr_from_full_db: Option<f64>,
}

/// One animation run of the coherence section.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CoherenceRun {
    /// `full` (re-render every frame), `coherence` (the thesis's method), `local-first`
    /// (with the thesis's remote-space shortcut), or another variant's name.
    pub mode: String,
    /// Motion speed, scene units per frame.
    pub speed: f64,
    /// Moving objects (the scene's count when all move).
    pub moving: u32,
    /// Worker nodes.
    #[serde(default)]
    pub workers: u32,
    /// Each frame, in order (frame 1 first).
    pub frames: Vec<CoherenceFrame>,
    /// Wall seconds of the run.
    pub wall_seconds: f64,
}

impl CoherenceRun {
    /// Emulated seconds of frames 2… (the frames coherence can speed up).
    pub fn later_seconds(&self) -> f64 {
        self.frames.iter().skip(1).map(|f| f.seconds).sum()
    }

    /// Mean emulated seconds of frames 2… (the thesis's Figure 28 and 31 average).
    pub fn mean_later_seconds(&self) -> f64 {
        let n = self.frames.len().saturating_sub(1);
        if n == 0 {
            0.0
        } else {
            self.later_seconds() / n as f64
        }
    }

    /// Mean pixels differing from the ground truth over frames 2….
    pub fn mean_later_differing(&self) -> f64 {
        let n = self.frames.len().saturating_sub(1);
        if n == 0 {
            0.0
        } else {
            self.frames
                .iter()
                .skip(1)
                .map(|f| f.differing as f64)
                .sum::<f64>()
                / n as f64
        }
    }

    /// The worst (lowest) PSNR of frames 2…, dB (`None` when every frame is identical).
    pub fn worst_later_psnr(&self) -> Option<f64> {
        self.frames
            .iter()
            .skip(1)
            .filter_map(|f| f.psnr_db)
            .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.min(x))))
    }
}

/// Coherence: speed-up against image error, when the firmware and `ppds run` have it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CoherenceSection {
    /// Where and when.
    pub meta: Meta,
    /// `measured` or why not.
    pub status: String,
    /// What ran (frames, size; each run gives its own speed, moving count and mode).
    #[serde(default)]
    pub workload: Workload,
    /// What the runs' pixel errors are measured against (for example "the full
    /// re-render of the same frame, C40").
    #[serde(default)]
    pub ground_truth: String,
    /// The runs: full re-render and the coherence variants at speed 1 and 5 (Figures
    /// 26–27, 30), and at several moving counts (Figure 31).
    #[serde(default)]
    pub runs: Vec<CoherenceRun>,
    /// Failed runs, if any.
    #[serde(default)]
    pub errors: Vec<String>,
    /// The many-moving-objects crossover (issue 6, thesis §6.2.3), on a larger scene.
    #[serde(default)]
    pub crossover: Option<Crossover>,
}

/// Speed-up of coherence against the number of moving objects on a scene with many
/// spheres: where coherence stops paying (thesis §6.2.3 could not find it).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Crossover {
    /// The scene (`thesis-N`, `sweep::scenes::thesis_n`).
    pub scene: String,
    /// Spheres in it.
    pub objects: u32,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Frames per run.
    pub frames: u32,
    /// Motion speed.
    pub speed: f64,
    /// One per moving count.
    pub points: Vec<CrossPoint>,
    /// The first moving count whose speed-up is below 1 (`null`: none measured).
    pub crossover_moving: Option<u32>,
}

/// One moving count of a [`Crossover`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CrossPoint {
    /// Spheres moving.
    pub moving: u32,
    /// Mean emulated seconds of frames 2.. with coherence.
    pub coherence_seconds: f64,
    /// Mean emulated seconds of frames 2.. re-rendered in full.
    pub full_seconds: f64,
    /// `full_seconds ÷ coherence_seconds`.
    pub speedup: f64,
    /// Mean coherence of frames 2...
    pub coherence: f64,
    /// The most pixels of a frame (2..) that differ from the full re-render.
    pub max_differing: usize,
}

impl CoherenceSection {
    /// The run of `mode` at `speed` with the most moving objects (all of them).
    pub fn run(&self, mode: &str, speed: f64) -> Option<&CoherenceRun> {
        self.runs
            .iter()
            .filter(|r| r.mode == mode && (r.speed - speed).abs() < 1e-9)
            .max_by_key(|r| r.moving)
    }
}

/// Peak memory of a traced run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MemorySection {
    /// Where and when.
    pub meta: Meta,
    /// What ran.
    pub workload: Workload,
    /// Peak resident memory (VmHWM) of the `ppds run --trace` process, MB (10^6 bytes).
    pub peak_rss_mb: Option<f64>,
    /// The same run without a trace, MB.
    pub untraced_peak_rss_mb: Option<f64>,
    /// Bytes of the trace file.
    pub trace_bytes: u64,
    /// Trace events the report sink saw.
    pub trace_events: u64,
    /// Wall seconds of the traced run.
    pub wall_seconds: f64,
    /// Why not measured, if not.
    pub error: Option<String>,
}

/// One criterion benchmark of `firmware/c40/benches/f40.rs`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct F40Row {
    /// `add`, `mul`, `div`, `sqrt`, `mul_add`, `mul_add_chain`.
    pub bench: String,
    /// C40 (`F40`), million elements per second (criterion's point estimate).
    pub c40_melem_s: f64,
    /// `f64`, million elements per second.
    pub f64_melem_s: f64,
    /// Operations per element (2 for the `mul_add`s).
    pub ops_per_element: u32,
}

/// C40 arithmetic throughput.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct F40Section {
    /// Where and when.
    pub meta: Meta,
    /// One per benchmark.
    pub rows: Vec<F40Row>,
    /// Why not measured, if not.
    pub error: Option<String>,
}

/// The link model against the signal-level reference.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkSection {
    /// Where and when.
    pub meta: Meta,
    /// Generated cases.
    pub cases: u64,
    /// Cases identical: word-level against signal-level.
    pub identical: u64,
    /// Cases identical: ends one word time apart against lockstep.
    pub lazy_identical: u64,
    /// The example's coverage line.
    pub covered: String,
    /// Why not measured, if not.
    pub error: Option<String>,
}

/// `cargo test --workspace` from a clean checkout.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CiSection {
    /// Where and when.
    pub meta: Meta,
    /// Seconds, build included.
    pub seconds: f64,
    /// Whether it passed.
    pub passed: bool,
    /// Tests that passed (the sum of cargo's `test result` lines).
    pub tests_passed: u64,
    /// Tests that failed.
    pub tests_failed: u64,
    /// Why not measured, if not.
    pub error: Option<String>,
}

/// Newton–Raphson error for one operation and step count.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NrRow {
    /// `a/b`, `1/b`, `sqrt`.
    pub op: String,
    /// Newton–Raphson steps after the 8-bit seed.
    pub steps: u32,
    /// C40: largest error, ulps of a single-precision mantissa of the exact result.
    pub c40_max_single_ulps: f64,
    /// C40: mean error, single ulps.
    pub c40_mean_single_ulps: f64,
    /// C40: correct bits, `−log2(max relative error)`.
    pub c40_bits: f64,
    /// The same iteration from the same seed in `f64`: largest error, `f64` ulps.
    pub f64_max_ulps: f64,
    /// `f64`: correct bits.
    pub f64_bits: f64,
    /// C40 cycles of the runtime sequence.
    pub c40_cycles: u64,
}

/// Ray–sphere intersection at one distance or grazing offset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SphereRow {
    /// `far` (sphere at `distance`, ray through its centre) or `grazing` (ray passing
    /// `1 − grazing` radii from the centre, at thesis-20's camera distance).
    pub case: String,
    /// Distance from the ray origin to the centre, scene units.
    pub distance: f64,
    /// `1 − offset/radius`: 1 for the far cases (through the centre), small for grazing.
    pub grazing: f64,
    /// `c40`, `f32`, `f64`.
    pub scalar: String,
    /// Rays tried.
    pub rays: u32,
    /// Rays that missed although they hit.
    pub misses: u32,
    /// Largest |t − t_exact| over the hits, scene units.
    pub max_t_error: f64,
    /// Largest relative error of t.
    pub max_rel_t_error: f64,
    /// Hit points more than ε = 1e-4 inside the sphere (they shadow themselves).
    pub inside_by_more_than_eps: u32,
}

/// Shadow acne against the self-intersection epsilon.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AcneRow {
    /// ε, scene units.
    pub epsilon: f64,
    /// `c40`, `f32`, `f64`.
    pub scalar: String,
    /// Frame 1 against the reference renderer at its ε = 1e-4: pixels that differ.
    pub differing: usize,
    /// Largest difference.
    pub max_diff: u8,
    /// PSNR, dB (`null` when identical).
    pub psnr_db: Option<f64>,
    /// Pixels darker than the reference by more than 8 levels (acne darkens).
    pub darker: usize,
}

/// Numerical stability.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StabilitySection {
    /// Where and when.
    pub meta: Meta,
    /// Operands per Newton–Raphson row.
    pub nr_operands: u32,
    /// Division, reciprocal and square root.
    pub nr: Vec<NrRow>,
    /// Ray–sphere intersection.
    pub sphere: Vec<SphereRow>,
    /// Image size of the acne runs.
    pub acne_size: (u32, u32),
    /// Shadow acne.
    pub acne: Vec<AcneRow>,
    /// Failed runs, if any.
    pub errors: Vec<String>,
}

/// The whole bench file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BenchFile {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// Speed and fidelity.
    pub speed: Option<SpeedSection>,
    /// Image accuracy, formats, network sizes, calibration.
    pub accuracy: Option<AccuracySection>,
    /// Coherence.
    pub coherence: Option<CoherenceSection>,
    /// Peak memory.
    pub memory: Option<MemorySection>,
    /// C40 arithmetic throughput.
    pub f40: Option<F40Section>,
    /// Link equivalence.
    pub link_equivalence: Option<LinkSection>,
    /// CI time.
    pub ci: Option<CiSection>,
    /// Numerical stability.
    pub stability: Option<StabilitySection>,
}

impl BenchFile {
    /// An empty file.
    pub fn new() -> BenchFile {
        BenchFile {
            format: FORMAT.into(),
            version: VERSION,
            ..BenchFile::default()
        }
    }

    /// Reads a bench file.
    ///
    /// # Errors
    /// The file cannot be read, is not JSON of this format, or is another version; the
    /// message names the file (and the line and column for bad JSON).
    pub fn read(path: &Path) -> Result<BenchFile, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses a bench file's text.
    ///
    /// # Errors
    /// Not JSON, not a bench file, or another version.
    pub fn parse(text: &str) -> Result<BenchFile, String> {
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
        match v.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            Some(other) => {
                return Err(format!(
                    "a {other:?} file, not a bench file ({FORMAT:?}, written by ppds bench)"
                ))
            }
            None => return Err(format!("no \"format\": {FORMAT:?} (written by ppds bench)")),
        }
        match v.get("version").and_then(|f| f.as_u64()) {
            Some(x) if x == VERSION as u64 => {}
            Some(x) => {
                return Err(format!(
                "bench file version {x}; this ppds reads version {VERSION}: run ppds bench again"
            ))
            }
            None => return Err("no \"version\"".into()),
        }
        // From the text, not the value: serde_json then says where (line and column).
        serde_json::from_str(text).map_err(|e| format!("not a valid bench file: {e}"))
    }

    /// The file as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// The median of `v` (the mean of the middle two for an even count; 0 for none).
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return 0.0;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}
