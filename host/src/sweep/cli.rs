//! `ppds sweep`'s command line (kept here, beside the sweep, so `main.rs` only
//! dispatches).

use super::{Emit, SweepOptions};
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
    /// Only these runs, by index: for example 0,3-5.
    #[arg(long, value_name = "LIST", value_parser = parse_list)]
    pub only: Option<Vec<usize>>,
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

fn parse_list(s: &str) -> Result<Vec<usize>, String> {
    crate::trace::parse_list(s)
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
    if a.list {
        print!("{}", super::list(&sweep));
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(e) = a.emit {
        let how = match e {
            EmitArg::Parallel => Emit::Parallel,
            EmitArg::Slurm => Emit::Slurm,
        };
        let text = super::emit(&sweep, how, &a.bin, &a.file, &out);
        match &a.output {
            Some(p) => {
                std::fs::write(p, &text)
                    .map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
                if !a.quiet {
                    eprintln!(
                        "ppds: {} jobs written to {} (results go to {})",
                        sweep.runs.len(),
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
    let summary = super::run_sweep(
        &sweep,
        &SweepOptions {
            out: out.clone(),
            jobs: a.jobs,
            only: a.only.clone(),
            skip_existing: a.skip_existing,
            keep_traces: a.keep_traces,
            progress: !a.quiet,
        },
    )?;
    if !a.quiet {
        print!("{}", summary.table());
        eprintln!("ppds: results in {}", out.display());
    }
    for e in &summary.write_errors {
        eprintln!("ppds: error: {e}");
    }
    // A sweep whose runs failed still did its job (their results say why); only results
    // that could not be written make it fail.
    Ok(if summary.write_errors.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
