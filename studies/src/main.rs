//! `study`: the exisph study drivers. Each study runs the solver over a sweep, hands the
//! results to `exisph-analysis`, and writes `results/<study>/` (tables as CSV and Markdown,
//! plots as PNG and SVG).

mod box_at_rest;
mod cavity;
mod channel_flows;
mod common;
mod cylinder;
mod dam_break;
mod dam_break_3d;
mod free_surface;
mod hard_cases;
mod jacobi_lag;
mod metrics;
mod operators;
mod reading;
mod report;
mod scheme_cost;
mod spec;
mod sweep;
mod taylor_green;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "study", version, about = "exisph study drivers: sweeps, tables and plots")]
struct Cli {
    /// The repository root holding `studies/scenes/` and `studies/specs/` (default: $EXISPH_ROOT,
    /// else the repository the binary was built from, else the nearest one above the current
    /// directory or the executable).
    #[arg(long, global = true, value_name = "DIR")]
    root: Option<PathBuf>,
    /// Worker threads of each run (default: every core; with a spec study's `--jobs`, the
    /// threads of each job, default the cores over the jobs). Results do not depend on it:
    /// every reduction is summed in a fixed order.
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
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
    /// 3D dam break against a box (Kleefsman et al. 2005): pressures on the box and water heights against the experiment.
    #[command(name = "dam-break-3d")]
    DamBreak3d(dam_break_3d::DamBreak3dArgs),
    /// The three free-surface detectors against particle sets whose surface is known.
    FreeSurface(CommonArgs),
    /// The stability suite: hard cases at full size against their criteria, with wall times.
    HardCases(hard_cases::HardCasesArgs),
    /// Flow past a circular cylinder, Re = 10–100: drag curve, Cp(θ), wake length.
    Cylinder(cylinder::CylinderArgs),
    /// Any study spec file: its sweeps, table and plots under `results/<spec name>/`.
    Sweep(SweepArgs),
    /// CFL from 0.05 up to where the run fails, on the cavity and the 2D dam break.
    CflSweep(SpecArgs),
    /// XSPH ε from 0 to 1: error, particle disorder and stability.
    XsphSweep(SpecArgs),
    /// The four kernels at equal h/Δx and at equal neighbour count: error and cost.
    KernelSweep(SpecArgs),
    /// Resolution sweeps on Taylor–Green, Poiseuille and the cavity: orders, Richardson, GCI.
    Convergence(SpecArgs),
    /// The background pressure of eq 12 on the cavity and Taylor–Green: offset, minimum, disorder, error.
    BackgroundPressure(SpecArgs),
    /// Error against wall time by scheme, resolution and CFL on the cavity and the dam break: Pareto fronts.
    CostAccuracy(SpecArgs),
    /// The free-surface detectors and the intrinsic treatment on the dam break and the tank at rest: noise, error, cost.
    FreeSurfaceSweep(SpecArgs),
    /// Collect every study's table and plots into `results/REPORT.md` and `REPORT.html`.
    Report(ReportArgs),
}

/// Options of `study report`.
#[derive(Args, Debug, Clone)]
pub struct ReportArgs {
    /// Directory holding the studies' results (the report is written there).
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
}

/// Options of the studies driven by a spec in `studies/specs/`.
#[derive(Args, Debug, Clone)]
pub struct SpecArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Rerun cases that are already finished.
    #[arg(long)]
    pub force: bool,
    /// Cases run at once (each with `--threads` threads, default the machine's cores over
    /// `--jobs`).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run only the cases whose index is `i` modulo `N` (`i/N`, e.g. a job array's task) and
    /// gather nothing; a final run without `--shard` gathers.
    #[arg(long, value_name = "i/N")]
    pub shard: Option<sweep::Shard>,
    /// Print the cases (index, shard with `--shard`'s N, directory, state) and run nothing.
    #[arg(long)]
    pub list: bool,
}

/// Options of `study sweep`.
#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    /// The study spec (TOML).
    pub spec: PathBuf,
    #[command(flatten)]
    pub options: SpecArgs,
}

impl SpecArgs {
    fn options(&self) -> sweep::SweepOptions {
        sweep::SweepOptions {
            quick: self.common.quick,
            force: self.force,
            jobs: self.jobs,
            threads_per_job: THREADS.get().copied().flatten(),
            results: self.common.results.clone(),
            quiet: false,
            shard: self.shard,
        }
    }
}

/// Runs the spec at `path`, or lists its cases with `--list`.
fn run_or_list(path: &std::path::Path, args: &SpecArgs) -> Result<()> {
    if args.list {
        for line in sweep::list_cases(path, &args.options())? {
            println!("{line}");
        }
        return Ok(());
    }
    sweep::run_spec(path, &args.options()).map(|_| ())
}

/// Runs `studies/specs/<name>.toml`.
fn run_named_spec(name: &str, args: &SpecArgs) -> Result<()> {
    let path = common::repository_file(format!("studies/specs/{name}.toml"))?;
    run_or_list(&path, args)
}

/// Options of `study run`.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// The scene file (TOML); with `--restart`, optional (the checkpoint holds its scene), and
    /// it may change only `time.end`, `output` and `guards`.
    #[arg(required_unless_present = "restart")]
    pub scene: Option<PathBuf>,
    /// Continue from this checkpoint (written under `<run>/checkpoints/` when the scene sets
    /// `output.checkpoint_interval`); the continuation is written to `<run>-restart-step<N>/`.
    #[arg(long)]
    pub restart: Option<PathBuf>,
    /// With `--restart`: run to this end time [s] instead of the scene's `time.end`.
    #[arg(long, requires = "restart")]
    pub end: Option<f64>,
    /// Directory under which `run/<scene name>/` is written.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
    /// Change the scene: `KEY=VALUE` with `KEY` a dotted path as in a spec's `set`
    /// (`resolution.dx=0.01`, `walls.ghosts=fixed`, `scheme.solver={ kind = "bicgstab" }`);
    /// repeat for more. With `--restart` only `time.end`, `output` and `guards` may change.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Remove a key from the scene before the `--set`s (a dotted path, e.g. `free_surface` to
    /// run a free-surface scene with δ-SPH); repeat for more.
    #[arg(long = "unset", value_name = "KEY")]
    pub unset: Vec<String>,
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

/// Every study's name and one-line description, from the subcommands' own doc comments (so a
/// new study is listed by being a subcommand).
pub fn studies() -> Vec<(String, String)> {
    use clap::CommandFactory;
    Cli::command()
        .get_subcommands()
        .filter(|c| c.get_name() != "list")
        .map(|c| (c.get_name().to_string(), c.get_about().map(|a| a.to_string()).unwrap_or_default()))
        .collect()
}

/// `study run <scene>` or `study run --restart <checkpoint>`: dispatches on the scene's
/// dimension.
fn run_scene_file(args: &RunArgs) -> Result<()> {
    let checkpoint = match &args.restart {
        Some(path) => Some(exisph::checkpoint::Checkpoint::read(path)?),
        None => None,
    };
    let mut scene = match (&args.scene, &checkpoint) {
        (Some(path), _) => exisph::config::Scene::from_file(path)?,
        (None, Some(checkpoint)) => exisph::config::Scene::from_toml(&checkpoint.scene)?,
        (None, None) => anyhow::bail!("give a scene file or --restart <checkpoint>"),
    };
    if let Some(end) = args.end {
        scene.time.end = end;
        scene.validate()?;
    }
    if !args.set.is_empty() || !args.unset.is_empty() {
        scene = spec::apply_sets(&scene, &args.unset, &args.set)?;
    }
    let stem = args.scene.as_ref().and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().into_owned());
    let name = scene.name.clone().or(stem).unwrap_or_else(|| "scene".into());
    let dir = match &checkpoint {
        Some(checkpoint) => args.results.join("run").join(format!("{name}-restart-step{}", checkpoint.counters.step)),
        None => args.results.join("run").join(&name),
    };
    let options = exisph::runner::RunOptions {
        out_dir: dir.clone(),
        git_revision: common::git_revision(),
        restart: args.restart.clone(),
    };
    let mut silent = exisph::runner::Silent;
    let outcome = match scene.dimension {
        2 => common::run_scene_with::<2>(&scene, &options, &name, &mut silent).map(|o| o.simulation.timer.table()),
        _ => common::run_scene_with::<3>(&scene, &options, &name, &mut silent).map(|o| o.simulation.timer.table()),
    }?;
    println!("{outcome}wrote {}", dir.display());
    Ok(())
}

/// `--threads`, as given.
static THREADS: std::sync::OnceLock<Option<usize>> = std::sync::OnceLock::new();

fn main() -> Result<()> {
    let cli = Cli::parse();
    common::choose_repository_root(cli.root);
    THREADS.set(cli.threads).ok();
    if let Some(threads) = cli.threads {
        if threads == 0 {
            bail!("--threads 0: give at least one thread");
        }
        rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().context("setting up --threads")?;
    }
    let start = Instant::now();
    match cli.study {
        Study::List => {
            for (name, about) in studies() {
                println!("{name:<20} {about}");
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
        Study::DamBreak3d(args) => dam_break_3d::run(&args)?,
        Study::FreeSurface(args) => free_surface::run(&args)?,
        Study::HardCases(args) => hard_cases::run(&args)?,
        Study::Sweep(args) => run_or_list(&args.spec, &args.options)?,
        Study::CflSweep(args) => run_named_spec("cfl-sweep", &args)?,
        Study::XsphSweep(args) => run_named_spec("xsph-sweep", &args)?,
        Study::KernelSweep(args) => run_named_spec("kernel-sweep", &args)?,
        Study::Convergence(args) => run_named_spec("convergence", &args)?,
        Study::BackgroundPressure(args) => run_named_spec("background-pressure", &args)?,
        Study::CostAccuracy(args) => run_named_spec("cost-accuracy", &args)?,
        Study::FreeSurfaceSweep(args) => run_named_spec("free-surface-sweep", &args)?,
        Study::Report(args) => report::run(&args)?,
        Study::Cylinder(args) => cylinder::run(&args)?,
    }
    println!("study finished in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed_and_choices_are_checked() {
        // clap's own consistency checks: unique names (a study's flag against the global
        // `--root` and `--threads`), valid defaults.
        Cli::command().debug_assert();
        let typo = Cli::try_parse_from(["study", "dam-break", "--detector", "marone"]);
        assert!(typo.is_err(), "a misspelt detector is refused, not run as nothing");
        let cli = Cli::try_parse_from(["study", "--threads", "3", "cavity", "--quick"]).unwrap();
        assert_eq!(cli.threads, Some(3));
    }
}
