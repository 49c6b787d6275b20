//! `study`: the exisph study drivers. Each study runs the solver over a sweep, hands the
//! results to `exisph-analysis`, and writes `results/<study>/` (tables as CSV and Markdown,
//! plots as PNG and SVG).

mod box_at_rest;
mod cavity;
mod channel_flows;
mod common;
mod cylinder;
mod dam_break;
mod free_surface;
mod jacobi_lag;
mod operators;
mod scheme_cost;
mod taylor_green;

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
    /// Run one scene file and write its output under `results/run/<scene name>/`.
    Run(RunArgs),
    /// Taylor–Green vortex, Re = 100: decay and L2 error against the exact solution.
    TaylorGreen(CommonArgs),
    /// Lid-driven cavity at Re = 100 and 1000 against Ghia et al. (1982).
    Cavity(cavity::CavityArgs),
    /// Start-up Poiseuille and Couette flow against their series solutions.
    ChannelFlows(CommonArgs),
    /// A closed box full of water at rest under gravity for 20 s: it must stay at rest.
    BoxAtRest(CommonArgs),
    /// Explicit ISPH against semi-implicit ISPH and δ-SPH on the cavity: cost against N and accuracy.
    SchemeCost(CommonArgs),
    /// The explicit scheme's pressure against the exact PPE solution, by CFL, Δx and sweeps.
    JacobiLag(CommonArgs),
    /// 2D dam break against a wall: wall pressure against Buchner (2002), surge front against Martin & Moyce.
    DamBreak(dam_break::DamBreakArgs),
    /// The three free-surface detectors against particle sets whose surface is known.
    FreeSurface(CommonArgs),
    /// Flow past a circular cylinder, Re = 10–100: drag curve, Cp(θ), wake length.
    Cylinder(cylinder::CylinderArgs),
}

/// Options of `study run`.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// The scene file (TOML).
    pub scene: PathBuf,
    /// Directory under which `run/<scene name>/` is written.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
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

const STUDIES: [(&str, &str); 11] = [
    ("operators", "manufactured solutions: error and observed order of each SPH operator, 2D and 3D"),
    ("run", "run one scene file: snapshots, probes, run summary and stage timings"),
    ("taylor-green", "Taylor–Green vortex Re = 100: decay and L2 error against the exact solution, by resolution"),
    ("cavity", "lid-driven cavity Re = 100 and 1000: centre-line profiles against Ghia et al. (1982)"),
    ("channel-flows", "start-up Poiseuille and Couette flow (Morris 1997) against their series solutions"),
    ("box-at-rest", "closed box of water at rest under gravity, 20 s: spurious speed and hydrostatic pressure"),
    ("scheme-cost", "cavity Re = 100: explicit vs semi-implicit ISPH vs δ-SPH, cost against N and Ghia accuracy"),
    (
        "jacobi-lag",
        "explicit pressure vs the exact PPE solution by CFL, dx, sweeps; PPE MMS and Jacobi spectral radius",
    ),
    (
        "dam-break",
        "2D dam break: wall pressure vs Buchner 2002 and surge front vs Martin & Moyce, per detector and scheme",
    ),
    ("free-surface", "free-surface detectors on known surfaces: precision, recall, normal error, time per particle"),
    ("cylinder", "flow past a cylinder Re = 10–100: drag curve vs literature and correlations, Cp(θ), wake length"),
];

/// `study run <scene>`: dispatches on the scene's dimension.
fn run_scene_file(args: &RunArgs) -> Result<()> {
    let scene = exisph::scene::Scene::from_file(&args.scene)?;
    let name = scene.name.clone().unwrap_or_else(|| {
        args.scene.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into())
    });
    let dir = args.results.join("run").join(&name);
    let mut silent = exisph::runner::Silent;
    let outcome = match scene.dimension {
        2 => common::run_scene::<2>(&scene, &dir, &name, &mut silent).map(|o| o.simulation.timer.table()),
        _ => common::run_scene::<3>(&scene, &dir, &name, &mut silent).map(|o| o.simulation.timer.table()),
    }?;
    println!("{outcome}wrote {}", dir.display());
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let start = Instant::now();
    match cli.study {
        Study::List => {
            for (name, about) in STUDIES {
                println!("{name:<14} {about}");
            }
            return Ok(());
        }
        Study::Operators(args) => operators::run(&args)?,
        Study::Run(args) => run_scene_file(&args)?,
        Study::TaylorGreen(args) => taylor_green::run(&args)?,
        Study::Cavity(args) => cavity::run(&args)?,
        Study::ChannelFlows(args) => channel_flows::run(&args)?,
        Study::BoxAtRest(args) => box_at_rest::run(&args)?,
        Study::SchemeCost(args) => scheme_cost::run(&args)?,
        Study::JacobiLag(args) => jacobi_lag::run(&args)?,
        Study::DamBreak(args) => dam_break::run(&args)?,
        Study::FreeSurface(args) => free_surface::run(&args)?,
        Study::Cylinder(args) => cylinder::run(&args)?,
    }
    println!("study finished in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
