//! `ppds model`'s command line (kept here, beside the models, so `main.rs` only
//! dispatches).

use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// `ppds model fit RESULTS… [--train RULE] [--from-frame N] [--json FILE] [--charts DIR]
/// [--residuals] [--traffic]`
#[derive(Debug, Args)]
pub struct ModelArgs {
    #[command(subcommand)]
    /// The model command.
    pub command: ModelCommand,
}

/// The model commands.
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Fit Equation 5 (as the thesis's footnote 13 does) and the resource model to
    /// sweep results; print parameters, residuals and held-out errors.
    Fit {
        /// Result files or directories of them (from `ppds sweep`).
        #[arg(required = true, value_name = "RESULTS")]
        results: Vec<PathBuf>,
        /// Which runs to fit on (the help is formatted from the rule parser's own keys,
        /// `model::KEYS`, so it cannot leave one out again).
        #[arg(long, value_name = "RULE", default_value = "seed=0",
              help = format!("Which runs to fit on: KEY=VALUES clauses joined by `;` (keys {}); the others are held out", super::KEYS.join(", ")))]
        train: String,
        /// Write the fit (parameters, errors, every frame's residual) as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Write the SVG charts into this directory.
        #[arg(long, value_name = "DIR")]
        charts: Option<PathBuf>,
        /// Print every frame's residual.
        #[arg(long)]
        residuals: bool,
        /// Print the message types that fill each traced run's links.
        #[arg(long)]
        traffic: bool,
        /// The first frame counted: 2 leaves out frame 1, which loads the scene, as the
        /// thesis did (footnote 12); 1 counts it (runs that stopped after frame 1).
        #[arg(long, value_name = "N", default_value_t = 2)]
        from_frame: u32,
    },
}

/// Runs `ppds model`.
pub fn command(a: &ModelArgs) -> ExitCode {
    match go(a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ppds: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn go(a: &ModelArgs) -> Result<(), String> {
    let ModelCommand::Fit {
        results,
        train,
        json,
        charts,
        residuals,
        traffic,
        from_frame,
    } = &a.command;
    let opts = super::FitOptions {
        from_frame: *from_frame,
    };
    let (runs, fit) = super::fit_files(results, train, opts)?;
    print!("{}", fit.table());
    if *traffic {
        println!();
        print!("{}", fit.traffic_table());
    }
    if *residuals {
        println!(
            "\n{:<62} {:>5} {:>3} {:>5} {:>9} {:>9} {:>9}",
            "run", "frame", "P", "set", "measured", "eq5", "resource"
        );
        for r in &fit.residuals {
            println!(
                "{:<62} {:>5} {:>3} {:>5} {:>9.4} {:>9} {:>9}",
                r.run,
                r.frame,
                r.workers,
                if r.train { "train" } else { "test" },
                r.measured,
                r.eq5.map_or("-".into(), |v| format!("{v:.4}")),
                r.resource.map_or("-".into(), |v| format!("{:.4}", v.total))
            );
        }
    }
    if let Some(p) = json {
        std::fs::write(p, fit.to_json() + "\n")
            .map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
        eprintln!("ppds: fit written to {}", p.display());
    }
    if let Some(dir) = charts {
        let sp = super::Split::parse(train)?;
        let pts = super::points(&runs, &|r| sp.takes(r));
        let source = format!(
            "ppds model fit {} --train '{}'{} --charts {}",
            results
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" "),
            train,
            if *from_frame == 2 {
                String::new()
            } else {
                format!(" --from-frame {from_frame}")
            },
            dir.display()
        );
        let files = super::chart::write_charts(&fit, &pts, dir, &source)?;
        for f in files {
            eprintln!("ppds: chart {}", f.display());
        }
    }
    Ok(())
}
