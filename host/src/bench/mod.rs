//! `ppds bench`: the reference workloads of `../shared/design/targets.md`, measured, and
//! every target's figure printed and written as JSON (`results/bench.json`) for
//! `ppds chart` and `docs/results.md`.
//!
//! The measurements come in sections ([`Section`]); `--only` runs some of them and the
//! others keep what the file already holds, so a long section can be re-measured alone.
//! Every section records the machine (cores, CPU model, load), the commit, the date and
//! the command that produced it. Timings are medians over `--runs` runs, and every ratio
//! compares runs made side by side in the same invocation.

pub mod coherence;
pub mod external;
pub mod model;
pub mod stability;
pub mod targets;
pub mod workloads;

use clap::Args;
use model::{BenchFile, CoherenceSection, Machine, Meta, Workload};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// A part of the bench, measured as one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Section {
    /// speed-rtf, speed-overhead, fidelity-error, fidelity-speed.
    Speed,
    /// image-accuracy, the number formats, 1–3 workers, the calibration.
    Accuracy,
    /// coherence-speedup.
    Coherence,
    /// memory.
    Memory,
    /// f40-throughput.
    F40,
    /// link-equivalence.
    Link,
    /// ci.
    Ci,
    /// Newton–Raphson, ray–sphere, shadow acne.
    Stability,
}

impl Section {
    /// Every section, in the order they run.
    pub const ALL: [Section; 8] = [
        Section::Stability,
        Section::Link,
        Section::Speed,
        Section::Accuracy,
        Section::Coherence,
        Section::Memory,
        Section::F40,
        Section::Ci,
    ];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Section::Speed => "speed",
            Section::Accuracy => "accuracy",
            Section::Coherence => "coherence",
            Section::Memory => "memory",
            Section::F40 => "f40",
            Section::Link => "link",
            Section::Ci => "ci",
            Section::Stability => "stability",
        }
    }

    /// A section by its name or by the id of a target it measures.
    ///
    /// # Errors
    /// An unknown name, listing the known ones.
    pub fn parse(s: &str) -> Result<Section, String> {
        Ok(match s.trim() {
            "speed" | "speed-rtf" | "speed-overhead" | "fidelity" | "fidelity-error"
            | "fidelity-speed" => Section::Speed,
            "accuracy" | "image-accuracy" | "formats" | "processors" | "calibration" => {
                Section::Accuracy
            }
            "coherence" | "coherence-speedup" => Section::Coherence,
            "memory" => Section::Memory,
            "f40" | "f40-throughput" => Section::F40,
            "link" | "link-equivalence" => Section::Link,
            "ci" => Section::Ci,
            "stability" | "nr" | "acne" | "sphere" => Section::Stability,
            other => {
                return Err(format!(
                    "unknown section {other:?}: use speed, accuracy, coherence, memory, f40, link, ci, stability (or a target id such as speed-rtf)"
                ))
            }
        })
    }
}

/// A comma-separated list on the command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct List<T>(pub Vec<T>);

fn parse_sections(s: &str) -> Result<List<Section>, String> {
    s.split(',')
        .filter(|p| !p.trim().is_empty())
        .map(Section::parse)
        .collect::<Result<Vec<_>, _>>()
        .map(List)
}

fn parse_quanta(s: &str) -> Result<List<u64>, String> {
    s.split(',')
        .map(|p| {
            p.trim()
                .parse::<u64>()
                .map_err(|_| format!("{p:?} is not a quantum (a whole number of cycles)"))
        })
        .collect::<Result<Vec<_>, _>>()
        .map(List)
}

/// `ppds bench [--only LIST] [--skip LIST] [--quick] [--runs N] [--out FILE] …`
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Only these sections (or target ids), comma-separated: speed, accuracy, coherence,
    /// memory, f40, link, ci, stability [default: all; --quick leaves out ci].
    #[arg(long, value_name = "LIST", value_parser = parse_sections)]
    pub only: Option<List<Section>>,
    /// Leave out these sections.
    #[arg(long, value_name = "LIST", value_parser = parse_sections)]
    pub skip: Option<List<Section>>,
    /// Smaller images, fewer frames and runs (160x120, 3 frames, 1 run): a check that
    /// everything runs, not figures for docs/results.md. Written to
    /// results/bench-quick.json unless --out says otherwise.
    #[arg(long)]
    pub quick: bool,
    /// Runs per configuration (timings are medians) [default: 3, quick 1].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=50))]
    pub runs: Option<u32>,
    /// The scheduler quanta of the fidelity sweep, cycles (the reference
    /// c40_sim::WORD_TIME and the default quantum are always added).
    #[arg(long, value_name = "LIST", value_parser = parse_quanta,
          default_value = DEFAULT_QUANTA)]
    pub quanta: List<u64>,
    /// Image size of the thesis-20 runs [default: 640x480, quick 160x120].
    #[arg(long, value_name = "WxH", value_parser = crate::bench::parse_size)]
    pub size: Option<(u32, u32)>,
    /// Frames of the thesis-20 runs [default: 10, quick 3].
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub frames: Option<u32>,
    /// The bench file to write (sections not measured now are kept from it)
    /// [default: results/bench.json, quick results/bench-quick.json].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Start a new file instead of keeping the sections of the existing one.
    #[arg(long)]
    pub fresh: bool,
    /// The workspace for the cargo-run sections (f40, link, ci) [default: the one this
    /// ppds was built from].
    #[arg(long, value_name = "DIR")]
    pub workspace: Option<PathBuf>,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The fidelity sweep's quanta when `--quanta` is not given: from the reference (one
/// comm-port word) to far beyond the default.
pub const DEFAULT_QUANTA: &str = "5,50,500,2000,10000,100000,1000000";

/// `WxH`, both sides 1 to 4096.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?} is not a size: write WIDTHxHEIGHT, for example 640x480");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let side = |t: &str| -> Result<u32, String> {
        match t.trim().parse::<u32>() {
            Ok(v) if (1..=4096).contains(&v) => Ok(v),
            _ => Err(bad()),
        }
    };
    Ok((side(w)?, side(h)?))
}

/// What the measurements need.
#[derive(Clone, Debug)]
pub struct Config {
    /// Quick mode.
    pub quick: bool,
    /// Runs per configuration.
    pub runs: usize,
    /// thesis-20 image width.
    pub width: u32,
    /// thesis-20 image height.
    pub height: u32,
    /// thesis-20 frames.
    pub frames: u32,
    /// Fidelity sweep quanta.
    pub quanta: Vec<u64>,
    /// Workspace of the cargo-run sections.
    pub workspace: PathBuf,
    /// The cargo to run.
    pub cargo: PathBuf,
    /// Progress on stderr.
    pub progress: bool,
}

impl Config {
    /// From the command line.
    pub fn from_args(a: &BenchArgs) -> Config {
        let (w, h) = a
            .size
            .unwrap_or(if a.quick { (160, 120) } else { (640, 480) });
        Config {
            quick: a.quick,
            runs: a.runs.map_or(if a.quick { 1 } else { 3 }, |r| r as usize),
            width: w,
            height: h,
            frames: a.frames.unwrap_or(if a.quick { 3 } else { 10 }),
            quanta: a.quanta.0.clone(),
            workspace: a.workspace.clone().unwrap_or_else(default_workspace),
            cargo: std::env::var_os("CARGO").map_or_else(|| PathBuf::from("cargo"), PathBuf::from),
            progress: !a.quiet,
        }
    }

    /// A progress line.
    pub fn say(&self, s: &str) {
        if self.progress {
            eprintln!("{s}");
        }
    }

    /// The thesis-20 workload of a section.
    pub fn workload(&self, workers: u32, frames: u32) -> Workload {
        Workload {
            scene: "thesis-20".into(),
            width: self.width,
            height: self.height,
            frames,
            workers,
            runs: self.runs,
        }
    }
}

/// The workspace this binary was built from, if it is still there, else the current
/// directory.
fn default_workspace() -> PathBuf {
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    if built.join("Cargo.toml").is_file() {
        built
    } else {
        PathBuf::from(".")
    }
}

/// The machine: cores, CPU model, current load.
pub fn machine() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let load_before = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()));
    Machine {
        nproc: std::thread::available_parallelism().map_or(1, |n| n.get()),
        cpu,
        load_before,
    }
}

/// `git rev-parse --short HEAD` of `dir`, with `-dirty` when tracked files changed.
pub fn commit(dir: &Path) -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .current_dir(dir)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short", "HEAD"]) {
        Some(c) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{c}-dirty")
            } else {
                c
            }
        }
        None => "unknown".into(),
    }
}

/// UTC `YYYY-MM-DD hh:mm` of now.
pub fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}",
        rem / 3600,
        (rem % 3600) / 60
    )
}

/// The command that re-measures `section` as `cfg` did: every option that differs from
/// its default is written out.
pub fn section_command(section: Section, cfg: &Config) -> String {
    let mut c = format!(
        "cargo run --release -p ppds-host -- bench --only {}",
        section.name()
    );
    if cfg.quick {
        c += " --quick";
    }
    let (size, frames, runs) = if cfg.quick {
        ((160, 120), 3, 1)
    } else {
        ((640, 480), 10, 3)
    };
    if (cfg.width, cfg.height) != size {
        c += &format!(" --size {}x{}", cfg.width, cfg.height);
    }
    if cfg.frames != frames {
        c += &format!(" --frames {}", cfg.frames);
    }
    if cfg.runs != runs {
        c += &format!(" --runs {}", cfg.runs);
    }
    let default_quanta = parse_quanta(DEFAULT_QUANTA)
        .map(|l| l.0)
        .unwrap_or_default();
    if section == Section::Speed && cfg.quanta != default_quanta {
        let q: Vec<String> = cfg.quanta.iter().map(u64::to_string).collect();
        c += &format!(" --quanta {}", q.join(","));
    }
    c
}

fn meta(section: Section, cfg: &Config, started: Instant, machine: Machine, commit: &str) -> Meta {
    Meta {
        machine,
        commit: commit.to_string(),
        date: now_utc(),
        command: section_command(section, cfg),
        seconds: started.elapsed().as_secs_f64(),
        quick: cfg.quick,
    }
}

/// The coherence section (`bench::coherence`).
fn coherence(cfg: &Config) -> CoherenceSection {
    coherence::measure(cfg)
}

/// Runs `sections` and merges them into `file`; after each section, `save` gets the
/// file so far (a long bench that stops keeps what it measured).
pub fn measure(
    cfg: &Config,
    sections: &[Section],
    file: &mut BenchFile,
    save: &mut dyn FnMut(&BenchFile),
) {
    let commit = commit(&cfg.workspace);
    for &s in sections {
        let started = Instant::now();
        let machine = machine();
        cfg.say(&format!("ppds bench: {} …", s.name()));
        let m = |started| meta(s, cfg, started, machine.clone(), &commit);
        match s {
            Section::Speed => {
                let mut x = workloads::speed(cfg);
                x.meta = m(started);
                file.speed = Some(x);
            }
            Section::Accuracy => {
                let mut x = workloads::accuracy(cfg);
                x.meta = m(started);
                file.accuracy = Some(x);
            }
            Section::Coherence => {
                let mut x = coherence(cfg);
                x.meta = m(started);
                file.coherence = Some(x);
            }
            Section::Memory => {
                let mut x = external::memory(cfg);
                x.meta = m(started);
                file.memory = Some(x);
            }
            Section::F40 => {
                let mut x = external::f40(cfg);
                x.meta = m(started);
                file.f40 = Some(x);
            }
            Section::Link => {
                let mut x = external::link(cfg);
                x.meta = m(started);
                file.link_equivalence = Some(x);
            }
            Section::Ci => {
                let mut x = external::ci(cfg);
                x.meta = m(started);
                file.ci = Some(x);
            }
            Section::Stability => {
                let mut x = stability::stability(cfg);
                x.meta = m(started);
                file.stability = Some(x);
            }
        }
        save(file);
    }
}

/// Copies `sections` from `from` into `into` (the sections measured now; the others stay).
pub fn merge(into: &mut BenchFile, from: &BenchFile, sections: &[Section]) {
    for s in sections {
        match s {
            Section::Speed => into.speed.clone_from(&from.speed),
            Section::Accuracy => into.accuracy.clone_from(&from.accuracy),
            Section::Coherence => into.coherence.clone_from(&from.coherence),
            Section::Memory => into.memory.clone_from(&from.memory),
            Section::F40 => into.f40.clone_from(&from.f40),
            Section::Link => into.link_equivalence.clone_from(&from.link_equivalence),
            Section::Ci => into.ci.clone_from(&from.ci),
            Section::Stability => into.stability.clone_from(&from.stability),
        }
    }
}

/// The sections the arguments select.
pub fn selected(a: &BenchArgs) -> Vec<Section> {
    let mut v: Vec<Section> = match &a.only {
        Some(only) => Section::ALL
            .iter()
            .copied()
            .filter(|s| only.0.contains(s))
            .collect(),
        None => Section::ALL
            .iter()
            .copied()
            .filter(|&s| !(a.quick && s == Section::Ci))
            .collect(),
    };
    if let Some(skip) = &a.skip {
        v.retain(|s| !skip.0.contains(s));
    }
    v
}

/// Runs `ppds bench`.
pub fn command(a: &BenchArgs) -> ExitCode {
    let cfg = Config::from_args(a);
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(if a.quick {
            "results/bench-quick.json"
        } else {
            "results/bench.json"
        })
    });
    let mut file = if a.fresh || !out.exists() {
        BenchFile::new()
    } else {
        match BenchFile::read(&out) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("ppds: error: {e} (pass --fresh to start a new file)");
                return ExitCode::FAILURE;
            }
        }
    };
    let sections = selected(a);
    if sections.is_empty() {
        eprintln!("ppds: error: no section left to measure (--only and --skip)");
        return ExitCode::from(2);
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("ppds: error: {}: cannot create: {e}", dir.display());
            return ExitCode::FAILURE;
        }
    }
    if cfg.quick {
        eprintln!(
            "ppds bench: QUICK mode ({}x{}, {} frames, {} run(s)): a check, not figures for docs/results.md",
            cfg.width, cfg.height, cfg.frames, cfg.runs
        );
    }
    let mut failed = None;
    let fresh = a.fresh;
    let mut done = 0;
    measure(&cfg, &sections, &mut file, &mut |f| {
        done += 1;
        // Merge into the file as it is now, so that benches of other sections running
        // at the same time keep what they saved meanwhile.
        let mut now = if fresh {
            BenchFile::new()
        } else {
            BenchFile::read(&out).unwrap_or_else(|_| f.clone())
        };
        merge(&mut now, f, &sections[..done.min(sections.len())]);
        if let Err(e) = std::fs::write(&out, now.to_json() + "\n") {
            failed = Some(format!("{}: cannot write: {e}", out.display()));
        }
    });
    if let Some(e) = failed {
        eprintln!("ppds: error: {e}");
        return ExitCode::FAILURE;
    }
    print!("{}", targets::table(&file));
    eprintln!("ppds bench: written to {}", out.display());
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_parse_by_name_and_target() {
        assert_eq!(
            parse_sections("speed-rtf,memory,f40-throughput"),
            Ok(List(vec![Section::Speed, Section::Memory, Section::F40]))
        );
        assert!(parse_sections("warp")
            .unwrap_err()
            .contains("unknown section"));
        assert_eq!(parse_quanta("5, 20"), Ok(List(vec![5, 20])));
        assert!(parse_quanta("5,x").unwrap_err().contains("not a quantum"));
        assert!(parse_size("0x10").is_err());
        assert_eq!(parse_size("64x48"), Ok((64, 48)));
        assert!(parse_quanta(DEFAULT_QUANTA).is_ok());
    }

    #[test]
    fn the_recorded_command_names_every_option_that_is_not_the_default() {
        let mut cfg = Config {
            quick: false,
            runs: 3,
            width: 640,
            height: 480,
            frames: 10,
            quanta: parse_quanta(DEFAULT_QUANTA).unwrap().0,
            workspace: PathBuf::from("."),
            cargo: PathBuf::from("cargo"),
            progress: false,
        };
        assert_eq!(
            section_command(Section::Speed, &cfg),
            "cargo run --release -p ppds-host -- bench --only speed"
        );
        cfg.frames = 3;
        cfg.runs = 2;
        cfg.width = 320;
        cfg.height = 240;
        cfg.quanta = vec![5, 2000];
        assert_eq!(
            section_command(Section::Speed, &cfg),
            "cargo run --release -p ppds-host -- bench --only speed --size 320x240 --frames 3 --runs 2 --quanta 5,2000"
        );
        assert!(!section_command(Section::Memory, &cfg).contains("--quanta"));
    }

    #[test]
    fn merging_copies_only_the_sections_measured() {
        let mut a = BenchFile::new();
        a.memory = Some(model::MemorySection::default());
        let mut b = BenchFile::new();
        b.speed = Some(model::SpeedSection::default());
        b.link_equivalence = Some(model::LinkSection::default());
        merge(&mut a, &b, &[Section::Speed]);
        assert!(a.speed.is_some() && a.memory.is_some());
        assert!(a.link_equivalence.is_none());
    }

    #[test]
    fn dates_are_civil() {
        let d = now_utc();
        assert_eq!(d.len(), 16, "{d}");
        assert!(d.starts_with("20"), "{d}");
    }
}
