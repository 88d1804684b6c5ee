//! `ppds sweep`'s command line (kept here, beside the sweep, so `main.rs` only
//! dispatches).

use super::{Emit, Status, SweepOptions};
use clap::{Args, ValueEnum};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Where to emit the runs as jobs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EmitArg {
    /// A GNU parallel command list: one `ppds sweep FILE --only K` per line.
    Parallel,
    /// A Slurm job-array script.
    Slurm,
}

/// `ppds sweep FILE [--out DIR] [--jobs N] [--only LIST] [--emit parallel|slurm] …`
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The sweep file (TOML; examples in scenes/sweeps/).
    #[arg(value_name = "SWEEP.toml")]
    pub file: PathBuf,
    /// Directory for the result files [default: the file's `out`, else sweep-NAME].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Runs at once [default: the machine's cores].
    #[arg(long, short, value_name = "N", default_value_t = 0)]
    pub jobs: usize,
    /// Only these runs, by index: for example 0,3-5 (also with --list and --emit).
    #[arg(long, value_name = "LIST", value_parser = parse_list)]
    pub only: Option<RunList>,
    /// Skip runs whose result file is there, ok, with the same configuration.
    #[arg(long)]
    pub skip_existing: bool,
    /// Keep the trace files of traced runs (DIR/ID.trace).
    #[arg(long)]
    pub keep_traces: bool,
    /// List the runs and stop.
    #[arg(long, conflicts_with = "emit")]
    pub list: bool,
    /// Write the runs as independent jobs instead of running them.
    #[arg(long, value_enum, value_name = "ENGINE")]
    pub emit: Option<EmitArg>,
    /// Where to write the emitted jobs [default: standard output].
    #[arg(short = 'o', long = "output", value_name = "FILE", requires = "emit")]
    pub output: Option<PathBuf>,
    /// The ppds binary the emitted jobs call.
    #[arg(long, value_name = "PATH", default_value = "ppds", requires = "emit")]
    pub bin: String,
    /// No progress lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `--only`'s run indices. A newtype, not a `Vec<usize>`: clap takes an
/// `Option<Vec<T>>` field for an option given many times, each value a `T`, and
/// `parse_list` gives the whole list from one value (clap panicked with "Mismatch
/// between definition and access" on every `--only`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunList(pub Vec<usize>);

fn parse_list(s: &str) -> Result<RunList, String> {
    let v = crate::trace::parse_list(s)?;
    if v.is_empty() {
        return Err(format!("{s:?} names no run (for example 0,3-5)"));
    }
    Ok(RunList(v))
}

/// Runs `ppds sweep`.
pub fn command(a: &SweepArgs) -> ExitCode {
    match go(a) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("ppds: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn go(a: &SweepArgs) -> Result<ExitCode, String> {
    let sweep = super::file::read(&a.file).map_err(|e| e.to_string())?;
    let out = a
        .out
        .clone()
        .or_else(|| sweep.out.clone())
        .unwrap_or_else(|| PathBuf::from(format!("sweep-{}", sweep.name)));
    let only = a.only.as_ref().map(|l| l.0.as_slice());
    if a.list {
        print!("{}", super::list(&sweep, only)?);
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(e) = a.emit {
        let how = match e {
            EmitArg::Parallel => Emit::Parallel,
            EmitArg::Slurm => Emit::Slurm,
        };
        let indices = super::selected(&sweep, only)?;
        let text = super::emit_runs(&sweep, &indices, how, &a.bin, &a.file, &out);
        match &a.output {
            Some(p) => {
                std::fs::write(p, &text)
                    .map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
                if !a.quiet {
                    eprintln!(
                        "ppds: {} jobs written to {} (results go to {})",
                        indices.len(),
                        p.display(),
                        out.display()
                    );
                }
            }
            None => {
                let mut so = std::io::stdout().lock();
                so.write_all(text.as_bytes()).map_err(|e| e.to_string())?;
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    // Ctrl-C stops the runs under way as `ppds run` does and starts no more; a second
    // one quits at once.
    let stop = crate::run::StopFlag::on_ctrl_c(
        "the runs under way stop and write their results; no more start",
    );
    let summary = super::run_sweep(
        &sweep,
        &SweepOptions {
            out: out.clone(),
            jobs: a.jobs,
            only: only.map(<[usize]>::to_vec),
            skip_existing: a.skip_existing,
            keep_traces: a.keep_traces,
            progress: !a.quiet,
            stop: Some(stop),
        },
    )?;
    if !a.quiet {
        print!("{}", summary.table());
        eprintln!("ppds: results in {}", out.display());
    }
    for e in &summary.write_errors {
        eprintln!("ppds: error: {e}");
    }
    if summary.interrupted {
        let ok = summary.runs.iter().filter(|r| r.2 == Status::Ok).count();
        eprintln!(
            "ppds: the sweep was stopped with {ok} of its runs done; run it again with --skip-existing to do the rest (results in {})",
            out.display()
        );
        return Ok(ExitCode::from(crate::run::INTERRUPTED_EXIT));
    }
    // Like `ppds run`, a sweep with a run that did not end ok fails (exit status 1), and
    // says so on stderr even with -q (emitted jobs run with -q); the results of every
    // run are written all the same, failed ones with their error and partial report.
    let not_ok = summary.runs.iter().filter(|r| r.2 != Status::Ok).count();
    if not_ok > 0 || !summary.write_errors.is_empty() {
        eprintln!(
            "ppds: error: {not_ok} of {} runs not ok{} (results in {})",
            summary.runs.len(),
            if summary.write_errors.is_empty() {
                String::new()
            } else {
                format!(", {} results not written", summary.write_errors.len())
            },
            out.display()
        );
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
