//! `study hard-cases`: the stability suite of `studies/scenes/hard/cases.toml` at full size
//! (`--quick`: the small size the tests run). Each case runs under `results/hard-cases/<case>/`
//! (its scene, summary, probes); `table.{csv,md}` has one row per criterion — bound, measured
//! value, pass or fail — and `cases.{csv,md}` one row per case with its wall time, steps,
//! particles, throughput and the health check's share of the step.

use crate::common::{git_revision, repository_root, Progress};
use crate::CommonArgs;
use anyhow::{bail, Context, Result};
use clap::Args;
use exisph::runner::{self, Observer, RunOptions};
use exisph::scene::Scene;
use exisph::simulation::{Simulation, StepInfo};
use exisph::stability::{HardCase, HardCases, StabilityRecorder};
use exisph_analysis::table::{Cell, Table};
use std::path::Path;

/// The progress bar and the stability recorder together.
struct Watch(Progress, StabilityRecorder);

impl Observer<2> for Watch {
    fn start(&mut self, simulation: &Simulation<2>) {
        Observer::<2>::start(&mut self.1, simulation);
    }
    fn step(&mut self, simulation: &Simulation<2>, info: &StepInfo) {
        Observer::<2>::step(&mut self.0, simulation, info);
        self.1.step(simulation, info);
    }
}

/// What one case gave.
struct CaseResult {
    rows: Vec<Vec<Cell>>,
    summary: Vec<Cell>,
    passed: bool,
}

fn run_case(case: &HardCase, scene: &Scene, dir: &Path) -> Result<CaseResult> {
    if let Some(phrase) = &case.refused_with {
        let error = match Simulation::<2>::new(scene) {
            Ok(_) => "the scene was accepted".to_string(),
            Err(error) => error.to_string(),
        };
        let passed = error.contains(phrase.as_str());
        println!("{}: refused at setup: {error}", case.name);
        let rows = vec![vec![
            Cell::text(&case.name),
            Cell::text("refused at setup"),
            Cell::text(format!("error containing {phrase:?}")),
            Cell::text(error),
            Cell::text(if passed { "pass" } else { "FAIL" }),
        ]];
        let mut summary = vec![Cell::text(&case.name), Cell::text(if passed { "pass" } else { "FAIL" })];
        summary.extend((0..7).map(|_| Cell::text("")));
        return Ok(CaseResult { rows, summary, passed });
    }
    let options = RunOptions { out_dir: dir.to_path_buf(), git_revision: git_revision(), restart: None };
    let mut watch = Watch(Progress::new(&case.name, scene.time.end), StabilityRecorder::new(1));
    let outcome = runner::run::<2>(scene, &options, &mut watch)?;
    let Watch(progress, mut recorder) = watch;
    drop(progress);
    recorder.finish(&outcome.simulation);
    let completed = outcome.completed();
    let put_backs = outcome.simulation.world.wall_put_backs;
    let mut rows = Vec::new();
    let mut passed = true;
    for criterion in &case.criteria {
        let verdict = criterion.judge(&recorder, completed, put_backs);
        passed &= verdict.passed;
        rows.push(vec![
            Cell::text(&case.name),
            Cell::text(criterion.name()),
            Cell::text(&verdict.bound),
            Cell::sig(verdict.measured, 4),
            Cell::text(if verdict.passed { "pass" } else { "FAIL" }),
        ]);
    }
    let s = &outcome.summary;
    let failure = outcome.failure.as_ref().map(|f| f.to_string()).unwrap_or_default();
    println!(
        "{}: {} ({} particles, {} steps, {:.1} s wall){}",
        case.name,
        if passed { "pass" } else { "FAIL" },
        s.particles,
        s.steps,
        s.wall_seconds,
        if failure.is_empty() { String::new() } else { format!(": {failure}") }
    );
    let summary = vec![
        Cell::text(&case.name),
        Cell::text(if passed { "pass" } else { "FAIL" }),
        Cell::sig(scene.resolution.dx, 3),
        Cell::Int(s.particles as i64),
        Cell::Int(s.steps as i64),
        Cell::sig(s.simulated_time, 4),
        Cell::fixed(s.wall_seconds, 1),
        Cell::sig(s.particle_steps_per_second / 1e6, 3),
        Cell::fixed(100.0 * s.health_check_share, 2),
    ];
    Ok(CaseResult { rows, summary, passed })
}

/// Options of `study hard-cases`.
#[derive(Args, Debug, Clone)]
pub struct HardCasesArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Run only these cases (by name; default: every case of the manifest); the tables then
    /// hold only these.
    #[arg(long = "case")]
    pub cases: Vec<String>,
}

pub fn run(args: &HardCasesArgs) -> Result<()> {
    let (quick, only) = (args.common.quick, &args.cases);
    let hard = repository_root().join("studies/scenes/hard");
    let manifest = hard.join("cases.toml");
    let text = std::fs::read_to_string(&manifest).with_context(|| format!("reading {}", manifest.display()))?;
    let cases: HardCases = toml::from_str(&text).with_context(|| format!("parsing {}", manifest.display()))?;
    if let Some(unknown) = only.iter().find(|name| !cases.case.iter().any(|c| &c.name == *name)) {
        let names: Vec<&str> = cases.case.iter().map(|c| c.name.as_str()).collect();
        bail!("no hard case `{unknown}` in {}: the cases are {}", manifest.display(), names.join(", "));
    }
    let dir = args.common.results.join("hard-cases");
    std::fs::create_dir_all(&dir)?;
    let mut table = Table::new(["case", "criterion", "bound", "measured", "result"]);
    let mut summary = Table::new([
        "case",
        "result",
        "dx",
        "particles",
        "steps",
        "t_end_s",
        "wall_s",
        "Mparticle_steps_per_s",
        "health_check_%",
    ]);
    let mut failed = Vec::new();
    for case in cases.case.iter().filter(|c| only.is_empty() || only.contains(&c.name)) {
        let path = hard.join(&case.scene);
        let scene = Scene::from_file(&path).with_context(|| format!("loading {}", path.display()))?;
        let scene = case.sized(scene, if quick { case.small } else { case.full });
        let result = run_case(case, &scene, &dir.join(&case.name))?;
        for row in result.rows {
            table.push_row(row)?;
        }
        summary.push_row(result.summary)?;
        // Written after every case, so an interrupted study keeps the cases it finished.
        table.write_csv(dir.join("table.csv"))?;
        table.write_markdown(dir.join("table.md"))?;
        summary.write_csv(dir.join("cases.csv"))?;
        summary.write_markdown(dir.join("cases.md"))?;
        if !result.passed {
            failed.push(match &case.known_failure {
                Some(reason) if quick => format!("{} (known at this size: {reason})", case.name),
                _ => case.name.clone(),
            });
        }
    }
    println!("{}", summary.to_markdown());
    println!("{}", table.to_markdown());
    if failed.is_empty() {
        println!("every hard case passed");
    } else {
        println!("failed: {}", failed.join(", "));
    }
    println!("wrote {}", dir.display());
    Ok(())
}
