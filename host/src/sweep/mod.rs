//! `ppds sweep`: many runs of `ppds run`, in parallel, one JSON result each — the data
//! the communication cost model is fitted to (issue 9; thesis §6.1.2, Equations 4–5, and
//! its footnote 11: "the number of processors available was not enough to fully
//! demonstrate this phenomenon"). `docs/cost-model.md`, "Sweeps", is the user's page.
//!
//! A sweep file ([`file`]) lists configurations — node count and topology, scene,
//! object count, motion speed, coherence on or off, seed, image size, frames. [`run_sweep`]
//! runs them on the machine's cores, each run on its own thread (a run is single-threaded
//! and deterministic, so the results do not depend on how many run at once), and writes
//! `DIR/<id>.json` for each: the configuration, the status, and the run report that
//! `ppds run --json` writes (partial for a failed run). [`emit`] writes the same runs as
//! independent jobs — a GNU parallel command list or a Slurm array script — each job
//! being `ppds sweep FILE --only K`, so a cluster produces the very same files.

pub mod cli;
pub mod file;
pub mod scenes;
pub mod tracestats;

use crate::pc::program::FrameCount;
use crate::run::{self, RunError, RunOptions, ScalarKind, StopFlag, Vm};
use c40_sim::topology::{self, RootAt, Topology};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};

pub use file::{SweepFile, SweepFileError};

/// Whether this build's `ppds run` has the coherence switch (issue 6). Until it has, a
/// sweep file asking for `coherence = true` is refused when it is read.
pub const COHERENCE_AVAILABLE: bool = true;

/// The result file format's name, written into every result.
pub const FORMAT: &str = "ppds-sweep-result";
/// The result file format's version.
pub const VERSION: u32 = 1;

/// The scene of a run.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SceneChoice {
    /// The built-in thesis-20 scene (or thesis-N with `objects`).
    #[default]
    Thesis20,
    /// An NFF file.
    File(PathBuf),
}

/// Where a grid's root is, for the topologies a sweep builds from a node count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RootChoice {
    /// At the grid's corner (node 0).
    #[default]
    Corner,
    /// At the grid's centre.
    Centre,
}

impl RootChoice {
    fn at(self) -> RootAt {
        match self {
            RootChoice::Corner => RootAt::Corner,
            RootChoice::Centre => RootAt::Centre,
        }
    }
}

/// How a run's network is chosen.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TopologyChoice {
    /// As `ppds run --nodes`: the PPDS wiring for 1 to 3 workers, else the most
    /// cube-like 3-D grid (a 2-D grid or line when the node count does not factor),
    /// with the root where `root` says.
    #[default]
    Auto,
    /// The most cube-like X×Y×Z grid of `workers + 1` nodes (sides may be 1).
    Grid3d,
    /// The most square W×H grid of `workers + 1` nodes.
    Grid2d,
    /// A generator's name (`grid-3x3x3-centre`, `ring-8`, `ppds`; `docs/topology.md`).
    Named(String),
    /// A topology file.
    File(PathBuf),
}

impl TopologyChoice {
    /// Parses a sweep file's `topology` value; file paths are relative to `dir`.
    ///
    /// # Errors
    /// An unknown generator name or a missing file.
    pub fn parse(s: &str, dir: &Path) -> Result<TopologyChoice, String> {
        Ok(match s {
            "auto" => TopologyChoice::Auto,
            "grid3d" => TopologyChoice::Grid3d,
            "grid2d" => TopologyChoice::Grid2d,
            _ if ppds_workers(s).is_some() => TopologyChoice::Named(s.to_string()),
            _ if s.ends_with(".toml") => {
                let p = dir.join(s);
                if !p.is_file() {
                    return Err(format!("topology {s:?}: no such file ({})", p.display()));
                }
                TopologyChoice::File(p)
            }
            _ => {
                topology::generate(s).map_err(|e| {
                    format!("topology {s:?}: {e} (use auto, grid3d, grid2d, ppds-1w, ppds-2w, a generator name such as ppds or grid-3x3x3-centre, or a .toml file)")
                })?;
                TopologyChoice::Named(s.to_string())
            }
        })
    }
}

/// `ppds-1w` → 1, `ppds-2w` → 2, `ppds-3w` → 3: the PPDS with some of its workers, as
/// `ppds run --nodes N` wires them (so a `[vary] topology` list can hold the PPDS with
/// 1 to 3 workers beside the grids).
pub fn ppds_workers(name: &str) -> Option<u32> {
    let n = name.strip_prefix("ppds-")?.strip_suffix('w')?;
    match n {
        "1" => Some(1),
        "2" => Some(2),
        "3" => Some(3),
        _ => None,
    }
}

/// One run of a sweep, fully specified.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// The scene.
    pub scene: SceneChoice,
    /// thesis-N: the built-in scene with this many spheres (`scenes::thesis_n`).
    pub objects: Option<u32>,
    /// Workers as the sweep file gave them (with `auto`, `grid3d`, `grid2d`).
    pub workers: Option<u32>,
    /// How the network is chosen.
    pub topology: TopologyChoice,
    /// Where a generated grid's root is.
    pub root: RootChoice,
    /// Image width and height.
    pub size: (u32, u32),
    /// Frames.
    pub frames: u32,
    /// The seed.
    pub seed: u32,
    /// Motion speed, scene units per frame.
    pub speed: f64,
    /// Motion picture coherence.
    pub coherence: bool,
    /// The firmware's arithmetic.
    #[serde(with = "scalar_name")]
    pub scalar: ScalarKind,
    /// Record a trace and keep its message statistics ([`tracestats`]).
    pub trace: bool,
    /// The workers' virtual memory the file forces (`vm = "whole"` or `"pages"`);
    /// `None` (no `vm`, or `vm = "auto"`): what `ppds run` picks without `--vm`
    /// ([`run::plan_vm`]: whole memories unless a worker's cache cannot hold the other
    /// workers' memories). Not written when `None`, so the results of files without
    /// `vm` are as before.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "vm_name")]
    pub vm: Option<Vm>,
    /// The topology's name, once resolved.
    pub topology_name: String,
    /// Nodes, root included, once resolved.
    pub nodes: usize,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            scene: SceneChoice::Thesis20,
            objects: None,
            workers: None,
            topology: TopologyChoice::Auto,
            root: RootChoice::Corner,
            size: (160, 120),
            frames: 3,
            seed: 0,
            speed: 1.0,
            coherence: false,
            scalar: ScalarKind::C40,
            trace: false,
            vm: None,
            topology_name: String::new(),
            nodes: 0,
        }
    }
}

/// `ScalarKind` as its name (`c40`, `f32`, `f64`) in result files.
mod scalar_name {
    use crate::run::ScalarKind;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(k: &ScalarKind, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(k.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<ScalarKind, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// An optional `Vm` as its name (`whole`, `pages`) in result files.
mod vm_name {
    use crate::run::Vm;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(k: &Option<Vm>, s: S) -> Result<S::Ok, S::Error> {
        match k {
            Some(v) => s.serialize_str(v.name()),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vm>, D::Error> {
        match Option::<String>::deserialize(d)? {
            Some(s) => s.parse().map(Some).map_err(serde::de::Error::custom),
            None => Ok(None),
        }
    }
}

impl RunConfig {
    /// Workers (nodes less the root), once resolved.
    pub fn worker_count(&self) -> usize {
        self.nodes.saturating_sub(1)
    }

    /// The scene's name in ids and charts: `thesis-20`, `thesis-N`, or the file stem.
    pub fn scene_name(&self) -> String {
        match (&self.scene, self.objects) {
            (SceneChoice::Thesis20, None) => "thesis-20".into(),
            (SceneChoice::Thesis20, Some(n)) => format!("thesis-{n}"),
            (SceneChoice::File(p), _) => p
                .file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy().into_owned()),
        }
    }

    /// A file-name-safe id, unique within a sweep: the index and the settings.
    pub fn id(&self, index: usize) -> String {
        let raw = format!(
            "{index:03}-w{}-{}-{}-s{}-{}-seed{}-{}x{}-f{}{}{}",
            self.worker_count(),
            self.topology_name,
            self.scene_name(),
            self.speed,
            if self.coherence { "coh" } else { "full" },
            self.seed,
            self.size.0,
            self.size.1,
            self.frames,
            if self.scalar == ScalarKind::C40 {
                String::new()
            } else {
                format!("-{}", self.scalar)
            },
            self.vm.map_or(String::new(), |v| format!("-vm{v}"))
        );
        raw.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    }

    /// The topology the run uses.
    ///
    /// # Errors
    /// The generator refuses the size, or the file is bad.
    pub fn build_topology(&self) -> Result<Topology, String> {
        let workers = self.workers.unwrap_or(3);
        let n = workers as usize + 1;
        match &self.topology {
            TopologyChoice::Auto => {
                if workers <= 3 || self.root == RootChoice::Corner {
                    run::topology_for_workers(workers).map_err(|e| e.to_string())
                } else {
                    let (x, y, z) = cube_sides(n);
                    if z > 1 {
                        topology::grid3d(x, y, z, RootAt::Centre)
                    } else {
                        topology::grid2d(x, y, RootAt::Centre)
                    }
                    .map_err(|e| e.to_string())
                }
            }
            TopologyChoice::Grid3d => {
                let (x, y, z) = cube_sides(n);
                topology::grid3d(x, y, z, self.root.at()).map_err(|e| e.to_string())
            }
            TopologyChoice::Grid2d => {
                let (w, h) = square_sides(n);
                topology::grid2d(w, h, self.root.at()).map_err(|e| e.to_string())
            }
            TopologyChoice::Named(s) => match ppds_workers(s) {
                Some(w) => run::topology_for_workers(w).map_err(|e| e.to_string()),
                None => topology::generate(s).map_err(|e| e.to_string()),
            },
            TopologyChoice::File(p) => Topology::from_file(p).map_err(|e| e.to_string()),
        }
    }
}

/// The sides `x ≥ y ≥ z` with `x·y·z = n` and the smallest `x + y + z`.
pub fn cube_sides(n: usize) -> (usize, usize, usize) {
    let mut best = (n.max(1), 1, 1);
    let mut z = 1;
    while z * z * z <= n {
        if n.is_multiple_of(z) {
            let m = n / z;
            let mut y = z;
            while y * y <= m {
                if m.is_multiple_of(y) {
                    let x = m / y;
                    if x + y + z < best.0 + best.1 + best.2 {
                        best = (x, y, z);
                    }
                }
                y += 1;
            }
        }
        z += 1;
    }
    best
}

/// The sides `w ≥ h` with `w·h = n` and the smallest `w + h`.
pub fn square_sides(n: usize) -> (usize, usize) {
    let mut best = (n.max(1), 1);
    let mut h = 1;
    while h * h <= n {
        if n.is_multiple_of(h) {
            best = (n / h, h);
        }
        h += 1;
    }
    best
}

/// Sets `topology_name` and `nodes`, checking that the topology can be built and that
/// `workers` agrees with a named or file topology.
pub(crate) fn resolve_topology(c: &mut RunConfig) -> Result<(), String> {
    let t = c.build_topology()?;
    if matches!(
        c.topology,
        TopologyChoice::Named(_) | TopologyChoice::File(_)
    ) {
        if let Some(w) = c.workers {
            if w as usize + 1 != t.node_count() {
                return Err(format!(
                    "workers = {w} but topology {} has {} nodes ({} workers)",
                    t.name(),
                    t.node_count(),
                    t.node_count().saturating_sub(1)
                ));
            }
        }
    }
    if t.node_count() < 2 {
        return Err(format!(
            "topology {} has no worker (the root traces nothing)",
            t.name()
        ));
    }
    if t.node_count() > ppds_protocol::MAX_NODES {
        return Err(format!(
            "topology {} has {} nodes; the firmware supports at most {}",
            t.name(),
            t.node_count(),
            ppds_protocol::MAX_NODES
        ));
    }
    c.topology_name = t.name().to_string();
    c.nodes = t.node_count();
    Ok(())
}

/// `WxH`, both sides 1 to 65 536.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("size {s:?}: write WIDTHxHEIGHT, for example \"160x120\"");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let side = |t: &str| -> Result<u32, String> {
        let t = t.trim();
        if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        t.parse::<u32>()
            .ok()
            .filter(|v| (1..=65_536).contains(v))
            .ok_or_else(|| format!("size {s:?}: each side must be 1 to 65536"))
    };
    Ok((side(w)?, side(h)?))
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Every frame arrived and the run stopped cleanly.
    Ok,
    /// The run started and did not finish (a deadlock, a fault); its report is partial.
    Failed,
    /// The run could not start (bad scene, memory check, options); no report.
    Error,
}

/// One run's result file (`DIR/<id>.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunResult {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The sweep's name.
    pub sweep: String,
    /// The run's index in the sweep file.
    pub index: usize,
    /// The run's id (its file name without `.json`).
    pub id: String,
    /// The configuration.
    pub config: RunConfig,
    /// How it ended.
    pub status: Status,
    /// Why it failed, if it did.
    pub error: Option<String>,
    /// Host wall seconds of the run, trace analysis included (not deterministic).
    pub wall_seconds: f64,
    /// The run report (`ppds run --json`'s), partial for a failed run; `null` for a run
    /// that could not start.
    pub report: Option<serde_json::Value>,
    /// The trace's message statistics, when the run was traced.
    pub trace: Option<tracestats::TraceStats>,
}

/// Where a sweep's runs go and how.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SweepOptions {
    /// The directory for result files (created).
    pub out: PathBuf,
    /// Runs at once; 0: the machine's cores.
    pub jobs: usize,
    /// Only these run indices (`None`: all).
    pub only: Option<Vec<usize>>,
    /// Skip runs whose result file exists with the same configuration and status ok.
    pub skip_existing: bool,
    /// Keep trace files (`DIR/<id>.trace`) instead of deleting them after analysis.
    pub keep_traces: bool,
    /// Progress lines on stderr.
    pub progress: bool,
    /// Set from outside (the CLI's Ctrl-C handler) to stop the sweep: the runs under
    /// way stop as a run does (their results are written, failed, and their traces are
    /// closed and removed as usual), and no further run starts.
    pub stop: Option<StopFlag>,
}

/// What a sweep did.
#[derive(Clone, Debug, Default)]
pub struct SweepSummary {
    /// Per run done (not skipped): index, id, status, mean frame seconds (frames after
    /// the first), wall seconds.
    pub runs: Vec<(usize, String, Status, Option<f64>, f64)>,
    /// Runs skipped because their result was there.
    pub skipped: usize,
    /// Result files that could not be written.
    pub write_errors: Vec<String>,
    /// The sweep was stopped ([`SweepOptions::stop`]) before all its runs were done.
    pub interrupted: bool,
}

impl SweepSummary {
    /// Runs that did not end [`Status::Ok`], or whose result was not written.
    pub fn failures(&self) -> usize {
        self.runs.iter().filter(|r| r.2 != Status::Ok).count() + self.write_errors.len()
    }

    /// A table of the runs.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>5}  {:<58} {:>7} {:>14} {:>8}",
            "run", "id", "status", "frame ms (2+)", "wall s"
        );
        for (i, id, st, f, w) in &self.runs {
            let _ = writeln!(
                s,
                "{:>5}  {:<58} {:>7} {:>14} {:>8.1}",
                i,
                id,
                match st {
                    Status::Ok => "ok",
                    Status::Failed => "FAILED",
                    Status::Error => "ERROR",
                },
                f.map_or("-".to_string(), |f| format!("{:.1}", f * 1000.0)),
                w
            );
        }
        let _ = writeln!(
            s,
            "{} runs, {} not ok, {} skipped (result already there)",
            self.runs.len(),
            self.failures(),
            self.skipped
        );
        s
    }
}

/// The run options of `c` (PNG frames are not written; a trace goes to `trace`).
///
/// # Errors
/// A generated scene or topology file that cannot be written into `dir`.
pub fn run_options(
    c: &RunConfig,
    dir: &Path,
    trace: Option<PathBuf>,
) -> Result<RunOptions, String> {
    let scene = match (&c.scene, c.objects) {
        (SceneChoice::Thesis20, None) => None,
        (SceneChoice::Thesis20, Some(n)) => {
            let p = dir.join("scenes").join(format!("thesis-{n}.nff"));
            write_once(&p, &scenes::thesis_n(n))?;
            Some(p)
        }
        (SceneChoice::File(p), _) => Some(p.clone()),
    };
    let (workers, topology) = match &c.topology {
        TopologyChoice::Auto if c.workers.unwrap_or(3) <= 3 || c.root == RootChoice::Corner => {
            (Some(c.workers.unwrap_or(3)), None)
        }
        TopologyChoice::File(p) => (None, Some(p.clone())),
        TopologyChoice::Named(s) if ppds_workers(s).is_some() => (ppds_workers(s), None),
        _ => {
            let t = c.build_topology()?;
            let p = dir.join("topologies").join(format!("{}.toml", t.name()));
            write_once(&p, &t.to_toml())?;
            (None, Some(p))
        }
    };
    Ok(RunOptions {
        scene,
        workers,
        topology,
        frames: Some(c.frames),
        size: Some(c.size),
        seed: c.seed,
        out: None,
        scalar: c.scalar,
        quantum: None,
        trace,
        json: None,
        progress: false,
        keep_frames: false,
        rgb: false,
        speed: c.speed,
        coherence: c.coherence,
        vm: c.vm,
        ..RunOptions::default()
    })
}

/// Writes `text` to `path` unless it holds it already; through a temporary file and a
/// rename, so runs on other threads never read half a file.
fn write_once(path: &Path, text: &str) -> Result<(), String> {
    if std::fs::read_to_string(path).is_ok_and(|t| t == text) {
        return Ok(());
    }
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
    }
    static N: AtomicUsize = AtomicUsize::new(0);
    let tmp = path.with_extension(format!(
        "tmp{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&tmp, text).map_err(|e| format!("{}: cannot write: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

fn mean_frame_seconds(report: &serde_json::Value) -> Option<f64> {
    let frames = report.get("frames")?.as_array()?;
    let v: Vec<f64> = frames
        .iter()
        .skip(1)
        .filter_map(|f| f.get("seconds")?.as_f64())
        .collect();
    if v.is_empty() {
        frames.first()?.get("seconds")?.as_f64()
    } else {
        Some(v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// Runs one configuration and returns its result (never panics: a panic inside the run
/// becomes a failed result).
pub fn run_one(
    sweep: &str,
    index: usize,
    c: &RunConfig,
    dir: &Path,
    keep_trace: bool,
) -> RunResult {
    run_one_watched(sweep, index, c, dir, keep_trace, None, None)
}

/// [`run_one`], stopped early (as a failed run) when `stop` is set, counting the frames
/// it finishes in `count` (for a progress line from another thread).
pub fn run_one_watched(
    sweep: &str,
    index: usize,
    c: &RunConfig,
    dir: &Path,
    keep_trace: bool,
    stop: Option<&StopFlag>,
    count: Option<&FrameCount>,
) -> RunResult {
    let id = c.id(index);
    let wall = Instant::now();
    // The run writes its trace to a temporary name, `DIR/<id>.trace.tmp`; it becomes
    // `DIR/<id>.trace` only when kept. A temporary left by an interrupted sweep is
    // removed when the same run runs again (here, and by [`run_sweep`] for its runs), and
    // must go first in any case: a run that fails before it writes a trace would read
    // the stale one's statistics as its own.
    let trace_path = c.trace.then(|| trace_temporary(dir, &id));
    if let Some(tp) = &trace_path {
        let _ = std::fs::remove_file(tp);
    }
    let mut result = RunResult {
        format: FORMAT.into(),
        version: VERSION,
        sweep: sweep.into(),
        index,
        id: id.clone(),
        config: c.clone(),
        status: Status::Error,
        error: None,
        wall_seconds: 0.0,
        report: None,
        trace: None,
    };
    let opts = match run_options(c, dir, trace_path.clone()) {
        Ok(o) => RunOptions {
            stop: stop.cloned(),
            frame_count: count.cloned(),
            ..o
        },
        Err(e) => {
            result.error = Some(e);
            return result;
        }
    };
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run::run(&opts)));
    match outcome {
        Ok(Ok(s)) => {
            result.status = Status::Ok;
            result.report = serde_json::to_value(&s.report).ok();
        }
        Ok(Err(RunError::Failed(s))) => {
            result.status = Status::Failed;
            result.report = serde_json::to_value(&s.report).ok();
            result.error = Some(RunError::Failed(s).to_string());
        }
        Ok(Err(e)) => result.error = Some(e.to_string()),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic".into());
            result.status = Status::Failed;
            result.error = Some(format!("the run panicked: {msg}"));
        }
    }
    if let Some(tp) = &trace_path {
        if tp.exists() {
            match tracestats::read_file(tp) {
                Ok(s) => result.trace = Some(s),
                Err(e) => {
                    let note = format!("trace analysis: {e}");
                    result.error = Some(match result.error.take() {
                        Some(x) => format!("{x}; {note}"),
                        None => note,
                    });
                }
            }
        }
        let kept = dir.join(format!("{id}.trace"));
        if keep_trace && tp.exists() {
            if let Err(e) = std::fs::rename(tp, &kept) {
                let note = format!("{}: cannot keep the trace: {e}", kept.display());
                result.error = Some(match result.error.take() {
                    Some(x) => format!("{x}; {note}"),
                    None => note,
                });
            }
        } else {
            // Also a trace an earlier --keep-traces run of this id kept: it would not
            // be this result's (a sweep has always deleted it here).
            let _ = std::fs::remove_file(tp);
            let _ = std::fs::remove_file(&kept);
        }
    }
    result.wall_seconds = wall.elapsed().as_secs_f64();
    result
}

/// Where run `id` writes its trace while it runs: `DIR/<id>.trace.tmp`.
pub fn trace_temporary(dir: &Path, id: &str) -> PathBuf {
    dir.join(format!("{id}.trace.tmp"))
}

/// Removes what an interrupted run of `ids` left in `dir`: its temporary trace
/// (`<id>.trace.tmp`) and half-written result (`<id>.tmp…`). Only these runs' files:
/// emitted jobs of the same sweep may be running other runs into `dir` at the same time.
fn remove_stale_temporaries(dir: &Path, ids: &[String]) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let ids: std::collections::HashSet<&str> = ids.iter().map(String::as_str).collect();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let stale = name
            .strip_suffix(".trace.tmp")
            .is_some_and(|id| ids.contains(id))
            || name.rsplit_once(".tmp").is_some_and(|(id, n)| {
                !n.is_empty()
                    && n.bytes().all(|b| b.is_ascii_digit() || b == b'-')
                    && ids.contains(id)
            });
        if stale && e.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Writes a result to `DIR/<id>.json` (through a temporary file and a rename).
///
/// # Errors
/// The file cannot be written.
pub fn write_result(dir: &Path, r: &RunResult) -> Result<PathBuf, String> {
    let p = dir.join(format!("{}.json", r.id));
    let text = serde_json::to_string_pretty(r).map_err(|e| e.to_string())? + "\n";
    write_once(&p, &text)?;
    Ok(p)
}

/// Reads a result file.
///
/// # Errors
/// The file cannot be read or is not a sweep result (the message names the file, and
/// the line and column of a JSON error).
pub fn read_result(path: &Path) -> Result<RunResult, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let r: RunResult = serde_json::from_str(&text).map_err(|e| {
        format!(
            "{}:{}:{}: not a ppds sweep result: {e}",
            path.display(),
            e.line(),
            e.column()
        )
    })?;
    if r.format != FORMAT {
        return Err(format!(
            "{}: format {:?} is not {FORMAT:?}",
            path.display(),
            r.format
        ));
    }
    if r.version > VERSION {
        return Err(format!(
            "{}: result version {} is newer than this ppds reads ({VERSION})",
            path.display(),
            r.version
        ));
    }
    Ok(r)
}

/// The indices of the runs `only` names (all of them with `None`), in its order.
///
/// # Errors
/// `only` names a run the sweep has not.
pub fn selected(sweep: &SweepFile, only: Option<&[usize]>) -> Result<Vec<usize>, String> {
    match only {
        None => Ok((0..sweep.runs.len()).collect()),
        Some(v) => {
            if let Some(&bad) = v.iter().find(|&&i| i >= sweep.runs.len()) {
                return Err(format!(
                    "--only {bad}: the sweep {} has runs 0 to {}",
                    sweep.name,
                    sweep.runs.len().saturating_sub(1)
                ));
            }
            let mut seen = std::collections::BTreeSet::new();
            Ok(v.iter().copied().filter(|&i| seen.insert(i)).collect())
        }
    }
}

/// Runs the sweep's runs (those `opts.only` names) on `opts.jobs` threads, writing a
/// result file for each as it finishes; a failed run keeps its partial result and the
/// sweep goes on.
///
/// # Errors
/// The output directory cannot be created, or `only` names a run the sweep has not.
pub fn run_sweep(sweep: &SweepFile, opts: &SweepOptions) -> Result<SweepSummary, String> {
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| format!("{}: cannot create: {e}", opts.out.display()))?;
    let indices = selected(sweep, opts.only.as_deref())?;
    let ids: Vec<String> = indices.iter().map(|&i| sweep.runs[i].id(i)).collect();
    remove_stale_temporaries(&opts.out, &ids);
    let mut summary = SweepSummary::default();
    let todo: Vec<usize> = indices
        .into_iter()
        .filter(|&i| {
            let c = &sweep.runs[i];
            let skip = opts.skip_existing
                && read_result(&opts.out.join(format!("{}.json", c.id(i))))
                    .is_ok_and(|r| r.status == Status::Ok && r.config == *c);
            if skip {
                summary.skipped += 1;
            }
            !skip
        })
        .collect();
    let jobs = if opts.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.jobs
    }
    .clamp(1, todo.len().max(1));
    if opts.progress {
        eprintln!(
            "ppds sweep {}: {} runs on {} thread{} into {}{}",
            sweep.name,
            todo.len(),
            jobs,
            if jobs == 1 { "" } else { "s" },
            opts.out.display(),
            if summary.skipped > 0 {
                format!(" ({} already done)", summary.skipped)
            } else {
                String::new()
            }
        );
    }
    let next = AtomicUsize::new(0);
    let stop = opts.stop.clone().unwrap_or_default();
    let started = Instant::now();
    let (tx, rx) = mpsc::channel::<(RunResult, Result<PathBuf, String>)>();
    // What each thread is running (id, frames, frames done), for the progress line.
    let running: Mutex<Vec<Option<(String, u32, FrameCount)>>> = Mutex::new(vec![None; jobs]);
    std::thread::scope(|s| {
        for t in 0..jobs {
            let tx = tx.clone();
            let (next, stop, todo, running) = (&next, &stop, &todo, &running);
            s.spawn(move || loop {
                if stop.is_set() {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&i) = todo.get(k) else { break };
                // Again: a Ctrl-C between the check above and here would start a run
                // that stops at once and overwrites its result file.
                if stop.is_set() {
                    break;
                }
                let c = &sweep.runs[i];
                let count = FrameCount::default();
                if let Ok(mut r) = running.lock() {
                    r[t] = Some((c.id(i), c.frames, count.clone()));
                }
                let r = run_one_watched(
                    &sweep.name,
                    i,
                    c,
                    &opts.out,
                    opts.keep_traces,
                    Some(stop),
                    Some(&count),
                );
                if let Ok(mut r) = running.lock() {
                    r[t] = None;
                }
                let w = write_result(&opts.out, &r);
                if tx.send((r, w)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        let mut done = 0;
        let mut wall_sum = 0.0;
        loop {
            let (r, w) = match rx.recv_timeout(SWEEP_PROGRESS_EVERY) {
                Ok(m) => m,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if opts.progress {
                        let now: Vec<(String, u32, u32)> = running
                            .lock()
                            .map(|r| {
                                r.iter()
                                    .flatten()
                                    .map(|(id, n, c)| (id.clone(), c.get(), *n))
                                    .collect()
                            })
                            .unwrap_or_default();
                        if let Some(line) = running_line(&now, done, todo.len(), started.elapsed())
                        {
                            eprintln!("{line}");
                        }
                    }
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            };
            done += 1;
            wall_sum += r.wall_seconds;
            let frame = r.report.as_ref().and_then(mean_frame_seconds);
            if let Err(e) = &w {
                summary.write_errors.push(e.clone());
            }
            if opts.progress {
                let elapsed = started.elapsed().as_secs_f64();
                let left = todo.len() - done;
                let eta = if done > 0 {
                    elapsed / done as f64 * left as f64
                } else {
                    0.0
                };
                let frames_done = r
                    .report
                    .as_ref()
                    .and_then(|v| v.pointer("/outcome/frames_completed")?.as_u64())
                    .unwrap_or(0);
                eprintln!(
                    "[{done}/{}] {}: {} — {frames_done}/{} frames{}, wall {:.1} s; elapsed {:.0} s, about {:.0} s left{}",
                    todo.len(),
                    r.id,
                    match r.status {
                        Status::Ok => "ok".to_string(),
                        Status::Failed => format!(
                            "FAILED ({})",
                            r.error.as_deref().unwrap_or("").lines().next().unwrap_or("")
                        ),
                        Status::Error => format!(
                            "ERROR ({})",
                            r.error.as_deref().unwrap_or("").lines().next().unwrap_or("")
                        ),
                    },
                    r.config.frames,
                    frame.map_or(String::new(), |f| format!(", {:.1} ms a frame", f * 1000.0)),
                    r.wall_seconds,
                    elapsed,
                    eta,
                    match &w {
                        Ok(_) => String::new(),
                        Err(e) => format!("; RESULT NOT WRITTEN: {e}"),
                    }
                );
            }
            summary
                .runs
                .push((r.index, r.id.clone(), r.status, frame, r.wall_seconds));
        }
        let _ = wall_sum;
    });
    summary.runs.sort_by_key(|r| r.0);
    // Interrupted: a run did not start, or one that started did not end ok (a Ctrl-C as
    // the last run wrapped up leaves nothing to do again).
    summary.interrupted = stop.is_set()
        && (summary.runs.len() < todo.len() || summary.runs.iter().any(|r| r.2 != Status::Ok));
    Ok(summary)
}

/// How often a sweep says where its runs are while none finishes.
pub const SWEEP_PROGRESS_EVERY: Duration = Duration::from_secs(10);

/// The line a sweep shows between results: each run under way with its frames (done of
/// all), and the sweep's count; `None` when nothing runs.
pub fn running_line(
    running: &[(String, u32, u32)],
    done: usize,
    total: usize,
    elapsed: Duration,
) -> Option<String> {
    if running.is_empty() {
        return None;
    }
    let runs: Vec<String> = running
        .iter()
        .map(|(id, f, n)| format!("{id} ({f} of {n} frames done)"))
        .collect();
    Some(format!(
        "ppds sweep: running {}; {done} of {total} runs done, elapsed {:.0} s",
        runs.join(", "),
        elapsed.as_secs_f64()
    ))
}

/// A batch engine to emit jobs for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emit {
    /// One command per line, for `parallel < FILE` (GNU parallel) or `xargs`.
    Parallel,
    /// A Slurm job-array script, one array task per run.
    Slurm,
}

fn quote(s: &str) -> String {
    if !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_./=:+,".contains(&b))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The sweep's runs as independent jobs: each is `BIN sweep FILE --only K --out DIR -q`,
/// which writes the same `DIR/<id>.json` as a local sweep.
pub fn emit(sweep: &SweepFile, how: Emit, bin: &str, file: &Path, out: &Path) -> String {
    let all: Vec<usize> = (0..sweep.runs.len()).collect();
    emit_runs(sweep, &all, how, bin, file, out)
}

/// [`emit`] for the runs `indices` (from [`selected`]) only.
pub fn emit_runs(
    sweep: &SweepFile,
    indices: &[usize],
    how: Emit,
    bin: &str,
    file: &Path,
    out: &Path,
) -> String {
    let n = indices.len();
    let cmd = |k: &str| {
        format!(
            "{} sweep {} --only {k} --out {} --jobs 1 -q",
            quote(bin),
            quote(&file.display().to_string()),
            quote(&out.display().to_string())
        )
    };
    match how {
        Emit::Parallel => {
            let mut s = String::new();
            for k in indices {
                s.push_str(&cmd(&k.to_string()));
                s.push('\n');
            }
            s
        }
        Emit::Slurm => {
            let mut s = String::new();
            let _ = writeln!(s, "#!/bin/bash");
            let _ = writeln!(
                s,
                "# ppds sweep {}: {n} runs as a Slurm job array (ppds sweep --emit slurm).",
                sweep.name
            );
            let _ = writeln!(
                s,
                "# Submit from the directory the paths below are relative to: sbatch THIS_FILE"
            );
            let _ = writeln!(s, "#SBATCH --job-name=ppds-{}", sweep.name);
            let _ = writeln!(s, "#SBATCH --array={}", array_list(indices));
            let _ = writeln!(s, "#SBATCH --ntasks=1");
            let _ = writeln!(s, "#SBATCH --cpus-per-task=1");
            let _ = writeln!(s, "#SBATCH --mem=1G");
            let _ = writeln!(s, "#SBATCH --output={}/slurm-%A_%a.out", out.display());
            let _ = writeln!(s, "set -euo pipefail");
            let _ = writeln!(s, "mkdir -p {}", quote(&out.display().to_string()));
            let _ = writeln!(s, "{}", cmd("\"$SLURM_ARRAY_TASK_ID\""));
            s
        }
    }
}

/// `0-4`, `1,3,7-9`: the indices as a Slurm `--array` list.
fn array_list(indices: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut k = 0;
    while k < indices.len() {
        let mut j = k;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if j == k {
            indices[k].to_string()
        } else {
            format!("{}-{}", indices[k], indices[j])
        });
        k = j + 1;
    }
    parts.join(",")
}

/// The runs of a sweep that `only` names (all with `None`), one line each
/// (`ppds sweep --list`).
///
/// # Errors
/// `only` names a run the sweep has not.
pub fn list(sweep: &SweepFile, only: Option<&[usize]>) -> Result<String, String> {
    let indices = selected(sweep, only)?;
    let mut s = String::new();
    for i in indices.iter().copied() {
        let c = &sweep.runs[i];
        let _ = writeln!(
            s,
            "{:>4}  {}  ({} nodes, {}, {} frames{}{}{})",
            i,
            c.id(i),
            c.nodes,
            c.topology_name,
            c.frames,
            if c.coherence { ", coherence" } else { "" },
            if c.trace { ", traced" } else { "" },
            c.vm.map_or(String::new(), |v| format!(", vm {v}"))
        );
    }
    if indices.len() == sweep.runs.len() {
        let _ = writeln!(s, "{} runs", sweep.runs.len());
    } else {
        let _ = writeln!(s, "{} of {} runs", indices.len(), sweep.runs.len());
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_progress_line_names_each_run_under_way_and_its_frames() {
        assert_eq!(running_line(&[], 3, 8, Duration::from_secs(5)), None);
        let now = [
            ("ppds-001".to_string(), 4, 10),
            ("ppds-002".to_string(), 0, 10),
        ];
        assert_eq!(
            running_line(&now, 3, 8, Duration::from_millis(61_400)).as_deref(),
            Some("ppds sweep: running ppds-001 (4 of 10 frames done), ppds-002 (0 of 10 frames done); 3 of 8 runs done, elapsed 61 s")
        );
    }

    #[test]
    fn a_watched_run_counts_its_frames_where_the_watcher_sees_them() {
        let c = RunConfig {
            frames: 2,
            size: (16, 12),
            ..RunConfig::default()
        };
        let count = FrameCount::default();
        let dir = std::env::temp_dir().join(format!("ppds-watched-{}", std::process::id()));
        let r = run_one_watched("t", 0, &c, &dir, false, None, Some(&count));
        assert_eq!(r.status, Status::Ok, "{:?}", r.error);
        assert_eq!(count.get(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn cube_and_square_sides() {
        assert_eq!(cube_sides(27), (3, 3, 3));
        assert_eq!(cube_sides(8), (2, 2, 2));
        assert_eq!(cube_sides(64), (4, 4, 4));
        assert_eq!(cube_sides(12), (3, 2, 2));
        assert_eq!(cube_sides(7), (7, 1, 1));
        assert_eq!(cube_sides(1), (1, 1, 1));
        assert_eq!(square_sides(9), (3, 3));
        assert_eq!(square_sides(12), (4, 3));
        assert_eq!(square_sides(7), (7, 1));
    }

    #[test]
    fn ppds_with_fewer_workers() {
        assert_eq!(ppds_workers("ppds-1w"), Some(1));
        assert_eq!(ppds_workers("ppds-3w"), Some(3));
        assert_eq!(ppds_workers("ppds-4w"), None);
        assert_eq!(ppds_workers("ppds"), None);
        for (name, nodes, topo) in [
            ("ppds-1w", 2, "ppds-1w"),
            ("ppds-2w", 3, "ppds-2w"),
            ("ppds-3w", 4, "ppds"),
        ] {
            let mut c = RunConfig {
                topology: TopologyChoice::parse(name, Path::new(".")).unwrap(),
                ..RunConfig::default()
            };
            resolve_topology(&mut c).unwrap();
            assert_eq!((c.nodes, c.topology_name.as_str()), (nodes, topo));
            let o = run_options(&c, Path::new("/nonexistent"), None).unwrap();
            assert_eq!(
                (o.workers, o.topology.is_none()),
                (Some(nodes as u32 - 1), true)
            );
        }
    }

    #[test]
    fn quoting() {
        assert_eq!(quote("a/b.toml"), "a/b.toml");
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), "'it'\\''s'");
        assert_eq!(quote(""), "''");
    }
}
