//! The `ppds` command line (`docs/host.md`, "The command line").
//!
//! ```text
//! ppds run [SCENE.nff] [--nodes N] [--frames K] [--size WxH] [--seed S] [--out DIR]
//!          [--scalar c40|f32|f64] [--quantum Q] [--topology FILE] [--trace FILE]
//!          [--json FILE] [--rgb] [--speed X] [--quiet] [--backend timed|functional]
//!          [--epsilon E] [--coherence] [--moving N] [--net-threshold X]
//!          [--motion FILE] [--local-first] [--check-against-full]
//!          [--vm whole|pages] [--page-words N]
//! ppds trace vcd FILE [-o OUT.vcd] [--nodes LIST] [--ports LIST] [--from T] [--to T]
//! ppds trace perfetto FILE [-o OUT.json] [--words] [--no-counters]
//! ppds trace summary FILE
//! ppds trace list FILE [--node LIST] [--port LIST] [--type T,…] [--from T] [--to T]
//! ```

use clap::{Args, Parser, Subcommand, ValueEnum};
use ppds_host::run::{self, Backend, RunError, RunOptions, ScalarKind, Vm};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

/// A TI PPDS of four TMS320C40s, emulated, running the parallel ray tracer of a 1994
/// thesis, driven by a PC over a 166 KB/s printer port.
#[derive(Debug, Parser)]
#[command(name = "ppds", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Render a scene on the emulated board: PNG frames and a per-frame report.
    ///
    /// With no scene, renders the built-in thesis-20 scene (20 spheres, 640x480, 10
    /// frames) on the PPDS (root and 3 workers): the thesis's run.
    Run(RunArgs),
    /// Inspect and export a recorded trace (VCD, Perfetto, summary, message list).
    Trace(TraceArgs),
    /// Run a sweep of configurations from a sweep file (TOML), one result file per run.
    Sweep(ppds_host::sweep::cli::SweepArgs),
    /// Measure every target of targets.md on the reference workloads; print the figures
    /// and write them as JSON (results/bench.json).
    Bench(ppds_host::bench::BenchArgs),
    /// Turn a bench file into SVG charts (results/charts/) and, with --results, the
    /// results page (docs/results.md).
    Chart(ppds_host::chart::ChartArgs),
    /// Fit and test the communication cost models on sweep results (Equation 5 and the
    /// resource model), with charts.
    Model(ppds_host::model::cli::ModelArgs),
    /// Write a generated scene as an NFF file: the SPD sphereflake ("balls") at any size
    /// factor, for example the balls-4 workload of targets.md.
    Scene(SceneArgs),
}

#[derive(Debug, Args)]
struct SceneArgs {
    #[command(subcommand)]
    kind: SceneKind,
}

#[derive(Debug, Subcommand)]
enum SceneKind {
    /// The SPD sphereflake (Eric Haines's "balls"): size factor N has the sum of 9^k
    /// spheres for k = 0..N (2: 91, 3: 820, 4: 7381) plus SPD's floor, lights and view.
    ///
    /// `ppds scene balls 4 --out balls-4.nff && ppds run balls-4.nff --size 64x48`
    /// renders balls-4 on the PPDS (with page-granular virtual memory, which the run
    /// chooses itself).
    Balls {
        /// The size factor (0 to 7).
        #[arg(default_value_t = 4)]
        size_factor: u32,
        /// Write the file here instead of to standard output.
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
}

fn scene_command(a: &SceneArgs) -> ExitCode {
    let result = match &a.kind {
        SceneKind::Balls { size_factor, out } => ppds_host::spd::balls_nff(*size_factor)
            .map_err(|e| format!("balls: {e}"))
            .and_then(|text| match out {
                Some(path) => std::fs::write(path, text.as_bytes())
                    .map(|()| {
                        eprintln!(
                            "ppds: wrote {} ({} spheres, size factor {size_factor})",
                            path.display(),
                            ppds_host::spd::balls_sphere_count(*size_factor)
                        )
                    })
                    .map_err(|e| format!("cannot write {}: {e}", path.display())),
                None => {
                    let mut stdout = std::io::stdout().lock();
                    stdout
                        .write_all(text.as_bytes())
                        .and_then(|()| stdout.flush())
                        .map_err(|e| format!("cannot write the scene to standard output: {e}"))
                }
            }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ppds: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The firmware's arithmetic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ScalarArg {
    /// The C40's own 40-bit floating point (single precision in memory).
    C40,
    /// IEEE single precision, timed as the C40.
    F32,
    /// IEEE double precision, timed as the C40.
    F64,
}

impl From<ScalarArg> for ScalarKind {
    fn from(s: ScalarArg) -> ScalarKind {
        match s {
            ScalarArg::C40 => ScalarKind::C40,
            ScalarArg::F32 => ScalarKind::F32,
            ScalarArg::F64 => ScalarKind::F64,
        }
    }
}

/// The workers' virtual memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum VmArg {
    /// The thesis's: a remote worker's whole permanent memory per request.
    Whole,
    /// Pages of a remote hierarchy, fetched as the search reaches them.
    Pages,
}

impl From<VmArg> for Vm {
    fn from(v: VmArg) -> Vm {
        match v {
            VmArg::Whole => Vm::Whole,
            VmArg::Pages => Vm::Pages,
        }
    }
}

/// Which emulator runs the firmware.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum BackendArg {
    /// The timed emulator: per-frame emulated times.
    Timed,
    /// The functional backend: the same firmware with no time (untimed report).
    Functional,
}

impl From<BackendArg> for Backend {
    fn from(b: BackendArg) -> Backend {
        match b {
            BackendArg::Timed => Backend::Timed,
            BackendArg::Functional => Backend::Functional,
        }
    }
}

#[derive(Debug, Args)]
struct RunArgs {
    /// The scene, an NFF file [default: the built-in thesis-20 scene].
    #[arg(value_name = "SCENE.nff")]
    scene: Option<PathBuf>,
    /// Worker nodes: 1 to 3 use the PPDS wiring, more a 3-D (or 2-D) grid [default: 3].
    #[arg(long, value_name = "N", conflicts_with = "topology",
          value_parser = clap::value_parser!(u32).range(1..=127))]
    nodes: Option<u32>,
    /// Frames to render [default: 10 for the built-in scene, 1 for a scene file].
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=ppds_host::sweep::file::MAX_FRAMES as i64))]
    frames: Option<u32>,
    /// Image size, for example 640x480 [default: the scene's resolution].
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    size: Option<(u32, u32)>,
    /// The seed of the run (random motion), written into the report and trace.
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u32,
    /// Directory for the PNG frames (frame-0001.png, …).
    #[arg(long, value_name = "DIR", default_value = "out")]
    out: PathBuf,
    /// The firmware's arithmetic.
    #[arg(long, value_enum, default_value_t = ScalarArg::C40)]
    scalar: ScalarArg,
    // The help text is formatted from the rule's constants (`run::quantum_help`), so
    // it cannot drift from what `run::plan_quantum` does.
    #[arg(long, value_name = "Q", help = run::quantum_help())]
    quantum: Option<u64>,
    /// A topology file (TOML, docs/topology.md) instead of --nodes.
    #[arg(long, value_name = "FILE")]
    topology: Option<PathBuf>,
    /// Record every link word, handover, wait and printer-port byte to a trace file.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Write the report as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// RGB pixels instead of the thesis's 8-bit grey.
    #[arg(long)]
    rgb: bool,
    /// Speed of the random motion, scene units per frame.
    // A negative number goes to the parser, which says what a speed is (clap took
    // "-1" for an option and suggested "-- -1").
    #[arg(long, value_name = "X", default_value_t = 1.0, value_parser = parse_speed, allow_negative_numbers = true)]
    speed: f64,
    /// No progress lines on stderr.
    #[arg(long, short)]
    quiet: bool,
    /// The emulator: timed, or functional (no time; the firmware's arithmetic unmetered).
    #[arg(long, value_enum, default_value_t = BackendArg::Timed)]
    backend: BackendArg,
    /// The self-intersection epsilon sent in START, scene units [default: 1e-4].
    #[arg(long, value_name = "E", value_parser = parse_epsilon, allow_negative_numbers = true)]
    epsilon: Option<f64>,
    /// Motion picture coherence (thesis §5.2): after the first frame re-trace only the
    /// pixels the moved objects can change [default: every frame re-rendered in full].
    #[arg(long)]
    coherence: bool,
    /// Spheres the random motion moves: the scene's first N spheres [default: all].
    #[arg(long, value_name = "N", conflicts_with = "motion",
          value_parser = clap::value_parser!(u32).range(1..))]
    moving: Option<u32>,
    /// The illumination nets' threshold: a reflected or refracted contribution above
    /// this weight puts its source on the net [default: the root's, 0.01].
    #[arg(long, value_name = "X", value_parser = parse_threshold)]
    net_threshold: Option<f64>,
    /// A motion script (docs/coherence.md, "Motion scripts"): per line FRAME OBJECT
    /// at X Y Z, or FRAME OBJECT by DX DY DZ [default: the root's random motion from
    /// --seed and --speed].
    #[arg(long, value_name = "FILE")]
    motion: Option<PathBuf>,
    /// The thesis's local-first search: trace into remote spaces only after a miss in
    /// the node's own space (START flag bit 1) [default: the true nearest hit over every
    /// space a ray reaches].
    #[arg(long)]
    local_first: bool,
    /// With --coherence: run the same motion again as a full re-render and report each
    /// frame against it (its time, the speed-up, differing pixels, PSNR).
    #[arg(long, requires = "coherence")]
    check_against_full: bool,
    /// The workers' virtual memory (docs/raytrace-firmware.md, "Virtual memory"): whole
    /// remote memories (the thesis's) or pages of remote hierarchies [default: whole,
    /// pages when a worker's cache cannot hold the other workers' memories at once].
    #[arg(long, value_enum, value_name = "VM")]
    vm: Option<VmArg>,
    // The default is formatted from `run::DEFAULT_PAGE_WORDS` (it said 512 while runs
    // used 256).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..),
          help = format!("With pages: the most words a page holds [default: {}, or the smallest page the scene allows]", run::DEFAULT_PAGE_WORDS))]
    page_words: Option<u32>,
}

#[derive(Debug, Args)]
struct TraceArgs {
    #[command(subcommand)]
    command: TraceCommand,
    /// Read a trace that has no end record (a run that was killed, a file that was cut)
    /// up to its last whole record, with a warning, instead of refusing it.
    #[arg(long, global = true)]
    partial: bool,
}

/// A list such as `0,2-3` (nodes or ports).
#[derive(Clone, Debug, PartialEq, Eq)]
struct List(Vec<usize>);

fn parse_list(s: &str) -> Result<List, String> {
    ppds_host::trace::parse_list(s).map(List)
}

fn ports(l: &Option<List>) -> Result<Option<Vec<u8>>, String> {
    match l {
        None => Ok(None),
        Some(List(v)) => v
            .iter()
            .map(|&p| {
                u8::try_from(p)
                    .ok()
                    .filter(|&p| p <= 5)
                    .ok_or_else(|| format!("port {p}: ports are 0 to 5"))
            })
            .collect::<Result<Vec<u8>, String>>()
            .map(Some),
    }
}

/// Cycles (`40000`) or a time (`12.5us`).
fn parse_time(s: &str) -> Result<u64, String> {
    ppds_host::trace::parse_time(s)
}

#[derive(Debug, Subcommand)]
enum TraceCommand {
    /// A VCD waveform of the comm ports (CREQ, CACK, CSTRB, CRDY, data, token, FIFO
    /// levels) and the printer port, for GTKWave or Surfer.
    Vcd {
        /// The trace file (from `ppds run --trace`).
        file: PathBuf,
        /// The VCD to write [default: standard output].
        #[arg(short, long, value_name = "OUT.vcd")]
        output: Option<PathBuf>,
        /// Only these nodes' ports, for example 0,2-3.
        #[arg(long, alias = "node", value_name = "LIST", value_parser = parse_list)]
        nodes: Option<List>,
        /// Only these port numbers, for example 0,3.
        #[arg(long, alias = "port", value_name = "LIST", value_parser = parse_list)]
        ports: Option<List>,
        /// Start of the window: cycles, or a time such as 12.5us.
        #[arg(long, value_name = "T", value_parser = parse_time)]
        from: Option<u64>,
        /// End of the window [default: the end of the trace].
        #[arg(long, value_name = "T", value_parser = parse_time)]
        to: Option<u64>,
        /// Leave out the printer port.
        #[arg(long)]
        no_printer: bool,
        /// Re-run every link from reset (a slower check of the default resumption).
        #[arg(long)]
        from_reset: bool,
    },
    /// Chrome trace-event JSON for Perfetto (ui.perfetto.dev): a timeline per node.
    Perfetto {
        /// The trace file.
        file: PathBuf,
        /// The JSON to write [default: standard output].
        #[arg(short, long, value_name = "OUT.json")]
        output: Option<PathBuf>,
        /// A slice per word inside each message (large for long runs).
        #[arg(long)]
        words: bool,
        /// Leave out the FIFO-level counters.
        #[arg(long)]
        no_counters: bool,
    },
    /// Tables per link direction, per message type and per node.
    Summary {
        /// The trace file.
        file: PathBuf,
    },
    /// One line per decoded message.
    List {
        /// The trace file.
        file: PathBuf,
        /// Only messages sent or received by these nodes.
        #[arg(long, alias = "nodes", value_name = "LIST", value_parser = parse_list)]
        node: Option<List>,
        /// Only messages sent or received on these port numbers.
        #[arg(long, alias = "ports", value_name = "LIST", value_parser = parse_list)]
        port: Option<List>,
        /// Only these message types: names (pack, image) or codes (0x206), comma-separated.
        #[arg(long = "type", value_name = "T,…", value_delimiter = ',')]
        types: Option<Vec<String>>,
        /// Only messages that end at or after this time.
        #[arg(long, value_name = "T", value_parser = parse_time)]
        from: Option<u64>,
        /// Only messages that start at or before this time.
        #[arg(long, value_name = "T", value_parser = parse_time)]
        to: Option<u64>,
    },
}

/// `WxH` with both sides 1 to 65 536.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?} is not a size: write WIDTHxHEIGHT, for example 640x480");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let side = |t: &str, what: &str| -> Result<u32, String> {
        let t = t.trim();
        if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        match t.parse::<u32>() {
            Ok(v) if (1..=65_536).contains(&v) => Ok(v),
            _ => Err(format!("{s:?}: the {what} must be 1 to 65536")),
        }
    };
    Ok((side(w, "width")?, side(h, "height")?))
}

/// A finite speed, at least 0.
fn parse_speed(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "{s:?} is not a speed (a number of scene units per frame, at least 0)"
        )),
    }
}

/// A finite threshold, at least 0.
fn parse_threshold(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "{s:?} is not a net threshold (a weight, at least 0)"
        )),
    }
}

/// A finite epsilon, at least 0.
fn parse_epsilon(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "{s:?} is not an epsilon (a distance in scene units, at least 0)"
        )),
    }
}

impl RunArgs {
    fn options(&self) -> RunOptions {
        RunOptions {
            scene: self.scene.clone(),
            workers: self.nodes,
            topology: self.topology.clone(),
            frames: self.frames,
            size: self.size,
            seed: self.seed,
            out: Some(self.out.clone()),
            scalar: self.scalar.into(),
            quantum: self.quantum,
            trace: self.trace.clone(),
            json: self.json.clone(),
            progress: !self.quiet,
            keep_frames: false,
            rgb: self.rgb,
            speed: self.speed,
            backend: self.backend.into(),
            epsilon: self
                .epsilon
                .unwrap_or_else(|| RunOptions::default().epsilon),
            coherence: self.coherence,
            moving: self.moving,
            net_threshold: self.net_threshold,
            motion: self.motion.clone(),
            local_first: self.local_first,
            check_against_full: self.check_against_full,
            vm: self.vm.map(Vm::from),
            page_words: self.page_words,
            ..RunOptions::default()
        }
    }
}

fn run_command(a: &RunArgs) -> ExitCode {
    let mut opts = a.options();
    let functional = opts.backend == Backend::Functional;
    // The PC's progress lines give emulated times, which a functional run has not.
    opts.progress &= !functional;
    if !a.quiet {
        eprintln!(
            "ppds: rendering {} on {} ({} arithmetic{}); frames go to {}",
            opts.scene
                .as_ref()
                .map_or(run::THESIS_20_NAME.to_string(), |p| p.display().to_string()),
            match (&opts.topology, opts.workers) {
                (Some(t), _) => t.display().to_string(),
                (None, Some(n)) => format!("{n} worker(s)"),
                (None, None) => "the PPDS (3 workers)".to_string(),
            },
            opts.scalar,
            if functional {
                ", functional backend: untimed"
            } else {
                ""
            },
            a.out.display()
        );
    }
    // Ctrl-C asks the run to stop (it keeps what it produced, as a failed run does); a
    // second one quits at once.
    let stop = run::StopFlag::on_ctrl_c("the frames so far, the report and the trace are kept");
    opts.stop = Some(stop.clone());
    // -q drops the progress lines, not the warnings: the run prints these at its start
    // only when it shows progress (not with -q, nor on the functional backend).
    let warn = |s: &run::RunSummary| {
        if !opts.progress {
            for w in &s.scene_warnings {
                eprintln!("{w}");
            }
        }
    };
    match run::run(&opts) {
        Ok(s) => {
            warn(&s);
            print!("{}", s.table());
            if let Some(j) = &opts.json {
                eprintln!("ppds: report written to {}", j.display());
            }
            ExitCode::SUCCESS
        }
        Err(RunError::Failed(s)) => {
            warn(&s);
            print!("{}", s.table());
            if let Some(j) = &opts.json {
                eprintln!("ppds: report written to {}", j.display());
            }
            eprintln!("ppds: error: {}", RunError::Failed(s));
            if stop.is_set() {
                return ExitCode::from(run::INTERRUPTED_EXIT);
            }
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("ppds: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Where an export goes: a file, or standard output.
fn output(path: &Option<PathBuf>) -> Result<Box<dyn Write>, String> {
    Ok(match path {
        Some(p) => Box::new(BufWriter::new(
            File::create(p).map_err(|e| format!("{}: cannot create: {e}", p.display()))?,
        )),
        None => Box::new(BufWriter::new(std::io::stdout().lock())),
    })
}

fn trace(cmd: &TraceCommand, partial: bool) -> Result<(), String> {
    use ppds_host::trace::{
        list, perfetto, summary, vcd, ExportError, TraceErrorKind, TraceReader,
    };
    let file = match cmd {
        TraceCommand::Vcd { file, .. }
        | TraceCommand::Perfetto { file, .. }
        | TraceCommand::Summary { file }
        | TraceCommand::List { file, .. } => file,
    };
    let mut reader = TraceReader::open(file).map_err(|e| e.to_string())?;
    reader.allow_unfinished(partial);
    // A long export says how far it has read (stderr, every 2 s).
    ppds_host::trace::show_progress(true);
    // A reader that went away (`ppds trace list F | head`) ends the export, not as an
    // error: the empty message tells `trace_command` so.
    let err = |e: ExportError| match &e {
        _ if e.is_broken_pipe() => String::new(),
        ExportError::Trace(t) if matches!(t.kind, TraceErrorKind::Truncated { .. }) => {
            format!("{e} (`--partial` reads it up to its last whole record)")
        }
        _ => e.to_string(),
    };
    match cmd {
        TraceCommand::Vcd {
            output: o,
            nodes,
            ports: p,
            from,
            to,
            no_printer,
            from_reset,
            ..
        } => {
            let opts = vcd::VcdOptions {
                nodes: nodes.clone().map(|l| l.0),
                ports: ports(p)?,
                from: from.unwrap_or(0),
                to: *to,
                printer: !no_printer,
                from_reset: *from_reset,
            };
            let mut out = output(o)?;
            let stats = vcd::write_vcd(&mut reader, &opts, &mut out).map_err(err)?;
            out.flush()
                .or_else(quiet_pipe)
                .map_err(|e| format!("writing the VCD: {e}"))?;
            if o.is_some() {
                eprintln!(
                    "ppds: VCD of cycles {}–{}: {} links, {} printer-port bytes",
                    stats.from,
                    stats.to,
                    stats.links.len(),
                    stats.printer_bytes
                );
            }
        }
        TraceCommand::Perfetto {
            output: o,
            words,
            no_counters,
            ..
        } => {
            let opts = perfetto::PerfettoOptions {
                words: *words,
                counters: !no_counters,
            };
            let mut out = output(o)?;
            let stats = perfetto::write_perfetto(&mut reader, &opts, &mut out).map_err(err)?;
            out.flush()
                .or_else(quiet_pipe)
                .map_err(|e| format!("writing the JSON: {e}"))?;
            if o.is_some() {
                eprintln!(
                    "ppds: {} trace events ({} slices, {} flows)",
                    stats.events, stats.slices, stats.flows
                );
            }
        }
        TraceCommand::Summary { .. } => {
            let mut out = output(&None)?;
            summary::write_summary(&mut reader, &mut out).map_err(err)?;
            out.flush().or_else(quiet_pipe).map_err(|e| e.to_string())?;
        }
        TraceCommand::List {
            node,
            port,
            types,
            from,
            to,
            ..
        } => {
            let opts = list::ListOptions {
                nodes: node.clone().map(|l| l.0),
                ports: ports(port)?,
                types: types.clone(),
                from: from.unwrap_or(0),
                to: *to,
            };
            let mut out = output(&None)?;
            list::write_list(&mut reader, &opts, &mut out).map_err(err)?;
            out.flush().or_else(quiet_pipe).map_err(|e| e.to_string())?;
        }
    }
    if let Some(at) = reader.unfinished_at() {
        eprintln!(
            "ppds: warning: {}: no end record (the run was stopped before the trace was closed, or the file was cut): read {} events, up to byte {at}",
            file.display(),
            reader.events_read()
        );
    }
    Ok(())
}

/// A broken pipe on flushing the output is the reader going away, not a failure.
fn quiet_pipe(e: std::io::Error) -> std::io::Result<()> {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        Ok(())
    } else {
        Err(e)
    }
}

fn trace_command(a: &TraceArgs) -> ExitCode {
    match trace(&a.command, a.partial) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is_empty() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ppds: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match &cli.command {
        Command::Run(a) => run_command(a),
        Command::Trace(a) => trace_command(a),
        Command::Sweep(a) => ppds_host::sweep::cli::command(a),
        Command::Bench(a) => ppds_host::bench::command(a),
        Command::Chart(a) => ppds_host::chart::command(a),
        Command::Model(a) => ppds_host::model::cli::command(a),
        Command::Scene(a) => scene_command(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("ppds").chain(args.iter().copied()))
    }

    fn run_args(args: &[&str]) -> RunArgs {
        match parse(args).unwrap().command {
            Command::Run(a) => a,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_command_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn scene_balls_writes_the_generator_output_and_refuses_bad_sizes() {
        match parse(&["scene", "balls"]).unwrap().command {
            Command::Scene(SceneArgs {
                kind: SceneKind::Balls { size_factor, out },
            }) => assert_eq!((size_factor, out), (4, None)),
            other => panic!("{other:?}"),
        }
        let dir = std::env::temp_dir().join(format!("ppds-scene-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("balls-2.nff");
        let a = SceneArgs {
            kind: SceneKind::Balls {
                size_factor: 2,
                out: Some(path.clone()),
            },
        };
        assert_eq!(scene_command(&a), ExitCode::SUCCESS);
        // The file is the generator's text, the same as the committed scenes/balls-2.nff.
        let written = std::fs::read_to_string(&path).unwrap();
        assert_eq!(written, ppds_host::spd::balls_nff(2).unwrap());
        // A size factor above the generator's limit, and a path that cannot be written,
        // fail with an error, not a panic.
        let too_big = SceneArgs {
            kind: SceneKind::Balls {
                size_factor: 8,
                out: Some(dir.join("x.nff")),
            },
        };
        assert_eq!(scene_command(&too_big), ExitCode::FAILURE);
        let unwritable = SceneArgs {
            kind: SceneKind::Balls {
                size_factor: 1,
                out: Some(dir.join("no-such-dir").join("x.nff")),
            },
        };
        assert_eq!(scene_command(&unwritable), ExitCode::FAILURE);
        assert!(parse(&["scene", "balls", "x"]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn run_with_no_arguments_is_the_thesis_run() {
        let o = run_args(&["run"]).options();
        assert_eq!(o.scene, None);
        assert_eq!((o.workers, o.frames, o.size, o.seed), (None, None, None, 0));
        assert_eq!(o.out, Some(PathBuf::from("out")));
        assert_eq!(o.scalar, ScalarKind::C40);
        assert!(o.progress && !o.rgb);
        assert_eq!(o.backend, Backend::Timed);
        assert_eq!(o.epsilon, 1e-4);
    }

    #[test]
    fn every_option_parses() {
        let a = run_args(&[
            "run",
            "s.nff",
            "--nodes",
            "8",
            "--frames",
            "3",
            "--size",
            "64x48",
            "--seed",
            "7",
            "--out",
            "o",
            "--scalar",
            "f64",
            "--quantum",
            "50",
            "--trace",
            "t.ppdstrace",
            "--json",
            "r.json",
            "--rgb",
            "--speed",
            "5",
            "-q",
            "--backend",
            "functional",
            "--epsilon",
            "0.001",
        ]);
        let o = a.options();
        assert_eq!(o.scene, Some(PathBuf::from("s.nff")));
        assert_eq!(
            (o.workers, o.frames, o.size, o.seed),
            (Some(8), Some(3), Some((64, 48)), 7)
        );
        assert_eq!(o.scalar, ScalarKind::F64);
        assert_eq!(o.quantum, Some(50));
        assert_eq!(o.trace, Some(PathBuf::from("t.ppdstrace")));
        assert_eq!(o.json, Some(PathBuf::from("r.json")));
        assert!(o.rgb && !o.progress);
        assert_eq!(o.speed, 5.0);
        assert_eq!(o.backend, Backend::Functional);
        assert_eq!(o.epsilon, 0.001);
        let t = run_args(&["run", "--topology", "grid.toml"]).options();
        assert_eq!(t.topology, Some(PathBuf::from("grid.toml")));
    }

    #[test]
    fn bad_arguments_are_clear_errors() {
        let msg = |args: &[&str]| parse(args).unwrap_err().to_string();
        assert!(msg(&["run", "--size", "640"]).contains("write WIDTHxHEIGHT"));
        assert!(msg(&["run", "--size", "0x480"]).contains("the width must be 1 to 65536"));
        assert!(msg(&["run", "--size", "64x-1"]).contains("is not a size"));
        assert!(msg(&["run", "--size", "64x99999999999"]).contains("the height must be"));
        assert!(msg(&["run", "--nodes", "0"]).contains("--nodes"));
        assert!(msg(&["run", "--nodes", "500"]).contains("--nodes"));
        assert!(msg(&["run", "--nodes", "two"]).contains("invalid value"));
        assert!(msg(&["run", "--frames", "0"]).contains("--frames"));
        assert!(msg(&["run", "--scalar", "f16"]).contains("possible values: c40, f32, f64"));
        assert!(msg(&["run", "--quantum", "-5"]).contains("'-5'"));
        assert!(msg(&["run", "--quantum", "1.5"]).contains("--quantum"));
        assert!(msg(&["run", "--speed", "nan"]).contains("is not a speed"));
        assert!(msg(&["run", "--backend", "fast"]).contains("possible values: timed, functional"));
        assert!(msg(&["run", "--epsilon=-1"]).contains("is not an epsilon"));
        // A negative value reaches the parser rather than being taken for an option.
        assert!(msg(&["run", "--speed", "-1"]).contains("is not a speed"));
        assert!(msg(&["run", "--epsilon", "-1"]).contains("is not an epsilon"));
        assert!(
            msg(&["run", "--nodes", "2", "--topology", "t.toml"]).contains("cannot be used with")
        );
        assert!(msg(&["run", "a.nff", "b.nff"]).contains("unexpected argument"));
        assert!(msg(&["run", "--bogus"]).contains("unexpected argument"));
        assert!(msg(&["fly"]).contains("unrecognized subcommand"));
    }

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("640x480"), Ok((640, 480)));
        assert_eq!(parse_size("1X1"), Ok((1, 1)));
        assert_eq!(parse_size("65536x2"), Ok((65536, 2)));
        assert!(parse_size("x").is_err());
        assert!(parse_size("+3x4").is_err());
        assert!(parse_size("3x4x5").is_err());
        assert!(parse_size("65537x1").is_err());
    }

    #[test]
    fn trace_commands_parse() {
        match parse(&[
            "trace",
            "vcd",
            "run.trace",
            "-o",
            "x.vcd",
            "--nodes",
            "0,2-3",
            "--from",
            "12.5us",
        ])
        .unwrap()
        .command
        {
            Command::Trace(TraceArgs {
                command:
                    TraceCommand::Vcd {
                        file,
                        output,
                        nodes,
                        from,
                        to,
                        ..
                    },
                ..
            }) => {
                assert_eq!(file, PathBuf::from("run.trace"));
                assert_eq!(output, Some(PathBuf::from("x.vcd")));
                assert_eq!(nodes, Some(List(vec![0, 2, 3])));
                assert_eq!((from, to), (Some(312), None));
            }
            other => panic!("{other:?}"),
        }
        match parse(&["trace", "list", "t", "--type", "pack,IMAGE", "--port", "3"])
            .unwrap()
            .command
        {
            Command::Trace(TraceArgs {
                command: TraceCommand::List { types, port, .. },
                partial: false,
            }) => {
                assert_eq!(types, Some(vec!["pack".to_string(), "IMAGE".to_string()]));
                assert_eq!(ports(&port), Ok(Some(vec![3])));
            }
            other => panic!("{other:?}"),
        }
        assert!(ports(&Some(List(vec![6])))
            .unwrap_err()
            .contains("ports are 0 to 5"));
        let e = parse(&["trace", "vcd", "t", "--from", "3 parsecs"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown unit"), "{e}");
        assert!(parse(&["trace", "summary"]).is_err());
        // --partial goes before or after the subcommand.
        for args in [
            &["trace", "--partial", "summary", "t"][..],
            &["trace", "summary", "t", "--partial"][..],
        ] {
            match parse(args).unwrap().command {
                Command::Trace(TraceArgs { partial, .. }) => assert!(partial, "{args:?}"),
                other => panic!("{other:?}"),
            }
        }
        assert!(parse(&["trace", "dance", "t"]).is_err());
    }
}
