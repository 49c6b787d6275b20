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
mod examples;
mod free_surface;
mod hard_cases;
mod jacobi_lag;
mod metrics;
mod operators;
mod reading;
mod registry;
mod report;
mod scheme_cost;
mod spec;
mod sweep;
mod taylor_green;

use anyhow::{bail, Context, Result};
use clap::{Args, Command, FromArgMatches};
use std::path::PathBuf;
use std::time::Instant;

/// The options every command takes.
#[derive(Args, Debug, Clone)]
struct Globals {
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
}

/// The `study` command line: the global options, `list`, then one subcommand per entry of
/// [`registry::DRIVERS`].
fn command() -> Command {
    // The description after the options: their struct's doc comment would replace it.
    Globals::augment_args(Command::new("study"))
        .version(env!("CARGO_PKG_VERSION"))
        .about("exisph study drivers: sweeps, tables and plots")
        .long_about(None)
        .subcommand_required(true)
        .arg_required_else_help(true)
        .subcommand(Command::new("list").about("List the studies, one line each."))
        .subcommands(registry::DRIVERS.iter().map(|d| d.command()))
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

/// `study sweep <spec>`: runs the spec, or lists its cases with `--list`.
pub(crate) fn run_sweep(args: &SweepArgs) -> Result<()> {
    run_or_list(&args.spec, &args.options)
}

/// Runs `studies/specs/<name>.toml`.
pub(crate) fn run_named_spec(name: &str, args: &SpecArgs) -> Result<()> {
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

/// Options of a hand-written study without options of its own that runs scenes.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    #[command(flatten)]
    pub sets: common::SceneSets,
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

/// `study run <scene>` or `study run --restart <checkpoint>`: dispatches on the scene's
/// dimension.
pub(crate) fn run_scene_file(args: &RunArgs) -> Result<()> {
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
    let matches = command().get_matches();
    let globals = Globals::from_arg_matches(&matches)?;
    common::choose_repository_root(globals.root);
    THREADS.set(globals.threads).ok();
    if globals.threads == Some(0) {
        bail!("--threads 0: give at least one thread");
    }
    // The main thread is one of the pool's workers, so that a run's parallel loops start
    // without handing work to another thread and waiting for it.
    rayon::ThreadPoolBuilder::new()
        .num_threads(globals.threads.unwrap_or(0))
        .use_current_thread()
        .build_global()
        .context("setting up the worker threads (--threads)")?;
    let Some((name, options)) = matches.subcommand() else { bail!("give a study: `study list` lists them") };
    if name == "list" {
        for d in registry::DRIVERS {
            println!("{:<20} {}", d.name(), d.description());
        }
        return Ok(());
    }
    let driver = registry::driver(name).with_context(|| format!("no study `{name}`: `study list` lists them"))?;
    let start = Instant::now();
    driver.run(options)?;
    println!("study finished in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_is_well_formed_and_choices_are_checked() {
        // clap's own consistency checks: unique names (a study's flag against the global
        // `--root` and `--threads`), valid defaults.
        command().debug_assert();
        let typo = command().try_get_matches_from(["study", "dam-break", "--detector", "marone"]);
        assert!(typo.is_err(), "a misspelt detector is refused, not run as nothing");
        for line in [["study", "--threads", "3", "cavity", "--quick"], ["study", "cavity", "--quick", "--threads", "3"]]
        {
            let matches = command().try_get_matches_from(line).unwrap();
            assert_eq!(Globals::from_arg_matches(&matches).unwrap().threads, Some(3), "{line:?}");
            let (name, options) = matches.subcommand().unwrap();
            let args = cavity::CavityArgs::from_arg_matches(options).unwrap();
            assert!(name == "cavity" && args.common.quick);
        }
    }

    #[test]
    fn every_study_that_runs_scenes_takes_set_and_unset_and_one_analyse_only_flag() {
        let command = command();
        let takes = |study: &str, id: &str| {
            command.find_subcommand(study).unwrap().get_arguments().any(|a| a.get_id().as_str() == id)
        };
        let scene_studies = [
            "run",
            "taylor-green",
            "cavity",
            "channel-flows",
            "box-at-rest",
            "scheme-cost",
            "jacobi-lag",
            "dam-break",
            "dam-break-3d",
            "hard-cases",
            "cylinder",
        ];
        for d in registry::DRIVERS {
            let scenes = scene_studies.contains(&d.name());
            assert_eq!(takes(d.name(), "set") && takes(d.name(), "unset"), scenes, "{}", d.name());
            // The scene overrides `--set` replaced are gone; these remain study parameters:
            // `run --end` (a restart's end [s]), dam-break's added shifted runs and CFL list.
            let parameters = [("run", "end"), ("dam-break", "shifting"), ("dam-break", "cfl")];
            for old in ["wake_only", "from", "end", "kernel", "cfl", "shifting", "background_pressure", "xsph_eps"] {
                let parameter = parameters.contains(&(d.name(), old));
                assert_eq!(takes(d.name(), old), parameter, "{} --{old}", d.name());
            }
        }
        let parse = |line: &[&str]| {
            let matches = command.clone().try_get_matches_from(line)?;
            let (_, options) = matches.subcommand().unwrap();
            dam_break_3d::DamBreak3dArgs::from_arg_matches(options)
        };
        assert_eq!(parse(&["study", "dam-break-3d"]).unwrap().analyse_only, None);
        assert_eq!(parse(&["study", "dam-break-3d", "--analyse-only"]).unwrap().analyse_only, Some(None));
        let from = parse(&["study", "dam-break-3d", "--analyse-only", "results/run/x"]).unwrap().analyse_only;
        assert_eq!(from, Some(Some(PathBuf::from("results/run/x"))));
        assert!(parse(&["study", "dam-break-3d", "--from", "x"]).is_err(), "--from is gone");
        let cavity = command.clone().try_get_matches_from(["study", "cavity", "--dx", "0.01,0.02", "--re", "1000"]);
        let (_, options) = cavity.as_ref().unwrap().subcommand().unwrap();
        let args = cavity::CavityArgs::from_arg_matches(options).unwrap();
        assert_eq!((args.dx, args.re), (vec![0.01, 0.02], vec![cavity::Reynolds::Re1000]));
        assert!(command.clone().try_get_matches_from(["study", "cavity", "--re", "400"]).is_err());
    }
}
