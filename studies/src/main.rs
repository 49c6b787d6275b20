//! `study`: the exisph study drivers. Each study runs the solver over a sweep, hands the
//! results to `exisph-analysis`, and writes `results/<study>/` (tables as CSV and Markdown,
//! plots as PNG and SVG).

mod operators;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "study", version, about = "exisph study drivers: sweeps, tables and plots")]
struct Cli {
    #[command(subcommand)]
    study: Study,
}

#[derive(Subcommand)]
enum Study {
    /// List the studies, one line each.
    List,
    /// Manufactured solutions for every SPH operator: errors and observed orders.
    Operators(CommonArgs),
}

/// Options every study takes.
#[derive(Args, Debug, Clone)]
pub struct CommonArgs {
    /// Run a reduced version (fewer resolutions) that finishes in about a minute.
    #[arg(long)]
    pub quick: bool,
    /// Directory under which `<study>/` is written.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
}

const STUDIES: [(&str, &str); 1] =
    [("operators", "manufactured solutions: error and observed order of each SPH operator, 2D and 3D")];

fn main() -> Result<()> {
    let cli = Cli::parse();
    let start = Instant::now();
    match cli.study {
        Study::List => {
            for (name, about) in STUDIES {
                println!("{name:<12} {about}");
            }
            return Ok(());
        }
        Study::Operators(args) => operators::run(&args)?,
    }
    println!("study finished in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
