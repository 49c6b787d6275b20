//! `study hard-cases`: the stability suite of `studies/scenes/hard/cases.toml` at full size
//! (`--quick`: the small size the tests run). Each case runs under `results/hard-cases/<case>/`
//! (its scene, summary, probes); `table.{csv,md}` has one row per criterion — bound, measured
//! value, pass or fail — and `cases.{csv,md}` one row per case with its wall time, steps,
//! particles, throughput and the health check's share of the step. With `--case`, the rows of
//! the cases run replace theirs in the existing tables and the other cases' rows are kept.

use crate::common::{git_revision, read_csv, repository_file, CsvText, Progress, SceneSets};
use crate::CommonArgs;
use anyhow::{bail, Context, Result};
use clap::Args;
use exisph::config::Scene;
use exisph::runner::{self, Observer, RunOptions};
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
        summary.extend((0..7).map(|_| Cell::Empty));
        return Ok(CaseResult { rows, summary, passed });
    }
    let options = RunOptions { out_dir: dir.to_path_buf(), git_revision: git_revision(), restart: None };
    let mut watch = Watch(Progress::new(&case.name, scene.time.end), case.recorder());
    let outcome = runner::run::<2>(scene, &options, &mut watch)?;
    let Watch(progress, mut recorder) = watch;
    drop(progress);
    recorder.finish(&outcome.simulation);
    // What the criteria were judged on, with when and where the pressure extremes were seen.
    std::fs::write(dir.join("stability.json"), serde_json::to_string_pretty(&recorder)?)?;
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
    /// Run only these cases (by name; default: every case of the manifest); their rows replace
    /// theirs in the existing tables, whose other rows are kept.
    #[arg(long = "case", value_delimiter = ',')]
    pub cases: Vec<String>,
    // E.g. `--set time.cfl=C`, a diagnostic of how the measured values move with Δt: each
    // case's rows and run directory are named `<case>` followed by the changes.
    #[command(flatten)]
    pub sets: SceneSets,
}

/// How a column of the tables is shown, to read a row written before back into the same
/// cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Column {
    Text,
    Int,
    Significant(usize),
    Fixed(usize),
}

impl Column {
    /// The cell of `text` as written to the CSV by a cell of this column (text that is not
    /// the column's kind of number stays text).
    fn read(self, text: &str) -> Cell {
        if text.is_empty() {
            return Cell::Empty;
        }
        let number = text.parse::<f64>().ok();
        match (self, number) {
            (Column::Int, _) => text.parse().map(Cell::Int).unwrap_or_else(|_| Cell::text(text)),
            (Column::Significant(n), Some(v)) => Cell::sig(v, n),
            (Column::Fixed(n), Some(v)) => Cell::fixed(v, n),
            _ => Cell::text(text),
        }
    }
}

/// The criteria table: one row per criterion of each case.
const CRITERIA_COLUMNS: [(&str, Column); 5] = [
    ("case", Column::Text),
    ("criterion", Column::Text),
    ("bound", Column::Text),
    ("measured", Column::Significant(4)),
    ("result", Column::Text),
];

/// The cases table: one row per case.
const CASE_COLUMNS: [(&str, Column); 9] = [
    ("case", Column::Text),
    ("result", Column::Text),
    ("dx", Column::Significant(3)),
    ("particles", Column::Int),
    ("steps", Column::Int),
    ("t_end_s", Column::Significant(4)),
    ("wall_s", Column::Fixed(1)),
    ("Mparticle_steps_per_s", Column::Significant(3)),
    ("health_check_%", Column::Fixed(2)),
];

/// Rows of a table keyed by their case (the first column), kept in the manifest's order.
struct CaseRows {
    columns: &'static [(&'static str, Column)],
    rows: Vec<(String, Vec<Cell>)>,
}

impl CaseRows {
    fn new(columns: &'static [(&'static str, Column)]) -> Self {
        CaseRows { columns, rows: Vec::new() }
    }

    /// The rows of a table written before, read back from its CSV; `None` when its columns are
    /// not these.
    fn from_csv(columns: &'static [(&'static str, Column)], csv: &CsvText) -> Option<Self> {
        if !csv.headers.iter().map(String::as_str).eq(columns.iter().map(|c| c.0)) {
            return None;
        }
        let rows = csv
            .rows
            .iter()
            .map(|row| (row[0].clone(), row.iter().zip(columns).map(|(text, (_, column))| column.read(text)).collect()))
            .collect();
        Some(CaseRows { columns, rows })
    }

    /// Replaces the rows of `case` by `rows`, ordered as `order` lists the cases (cases it does
    /// not list last, in their order).
    fn replace(&mut self, case: &str, rows: Vec<Vec<Cell>>, order: &[&str]) {
        self.rows.retain(|(name, _)| name != case);
        self.rows.extend(rows.into_iter().map(|row| (case.to_string(), row)));
        let rank = |name: &str| order.iter().position(|n| *n == name).unwrap_or(order.len());
        self.rows.sort_by_key(|(name, _)| rank(name));
    }

    fn table(&self) -> Result<Table> {
        let mut table = Table::new(self.columns.iter().map(|c| c.0));
        for (_, row) in &self.rows {
            table.push_row(row.clone())?;
        }
        Ok(table)
    }
}

/// The rows of `dir/<name>.csv` to merge the cases run into (none when it is missing or has
/// other columns, which is said).
fn existing(dir: &Path, name: &str, columns: &'static [(&'static str, Column)]) -> Result<CaseRows> {
    let path = dir.join(format!("{name}.csv"));
    if !path.is_file() {
        return Ok(CaseRows::new(columns));
    }
    let csv = read_csv(&path)?;
    Ok(CaseRows::from_csv(columns, &csv).unwrap_or_else(|| {
        println!("{}: other columns than this version writes; its rows are not kept", path.display());
        CaseRows::new(columns)
    }))
}

pub fn run(args: &HardCasesArgs) -> Result<()> {
    let (quick, only) = (args.common.quick, &args.cases);
    let hard = repository_file("studies/scenes/hard")?;
    let manifest = hard.join("cases.toml");
    let text = std::fs::read_to_string(&manifest).with_context(|| format!("reading {}", manifest.display()))?;
    let cases: HardCases = toml::from_str(&text).with_context(|| format!("parsing {}", manifest.display()))?;
    if let Some(unknown) = only.iter().find(|name| !cases.case.iter().any(|c| &c.name == *name)) {
        let names: Vec<&str> = cases.case.iter().map(|c| c.name.as_str()).collect();
        bail!("no hard case `{unknown}` in {}: the cases are {}", manifest.display(), names.join(", "));
    }
    let order: Vec<&str> = cases.case.iter().map(|c| c.name.as_str()).collect();
    let suffix = args.sets.label()?;
    let dir = args.common.results.join("hard-cases");
    std::fs::create_dir_all(&dir)?;
    // A run of every case starts the tables afresh; a run of some merges into them.
    let (mut table, mut summary) = if only.is_empty() {
        (CaseRows::new(&CRITERIA_COLUMNS), CaseRows::new(&CASE_COLUMNS))
    } else {
        (existing(&dir, "table", &CRITERIA_COLUMNS)?, existing(&dir, "cases", &CASE_COLUMNS)?)
    };
    let mut failed = Vec::new();
    for case in cases.case.iter().filter(|c| only.is_empty() || only.contains(&c.name)) {
        let path = hard.join(&case.scene);
        let scene = Scene::from_file(&path).with_context(|| format!("loading {}", path.display()))?;
        let scene = case.sized(scene, if quick { case.small } else { case.full });
        let scene = args.sets.apply(&scene).with_context(|| format!("hard case {}", case.name))?;
        let mut case = case.clone();
        case.name.push_str(&suffix);
        let result = run_case(&case, &scene, &dir.join(&case.name))?;
        table.replace(&case.name, result.rows, &order);
        summary.replace(&case.name, vec![result.summary], &order);
        // Written after every case, so an interrupted study keeps the cases it finished.
        let (t, s) = (table.table()?, summary.table()?);
        t.write_csv(dir.join("table.csv"))?;
        t.write_markdown(dir.join("table.md"))?;
        s.write_csv(dir.join("cases.csv"))?;
        s.write_markdown(dir.join("cases.md"))?;
        if !result.passed {
            failed.push(match &case.known_failure {
                Some(reason) if quick => format!("{} (known at this size: {reason})", case.name),
                _ => case.name.clone(),
            });
        }
    }
    println!("{}", summary.table()?.to_markdown());
    println!("{}", table.table()?.to_markdown());
    if failed.is_empty() {
        println!("every hard case run passed");
    } else {
        println!("failed: {}", failed.join(", "));
    }
    println!("wrote {}", dir.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_back_from_the_csv_are_the_cells_written() {
        let row = vec![
            Cell::text("tank-long"),
            Cell::text("pass"),
            Cell::sig(0.02, 3),
            Cell::Int(1250),
            Cell::Int(24100),
            Cell::sig(20.0, 4),
            Cell::fixed(31.25, 1),
            Cell::sig(0.9312, 3),
            Cell::fixed(1.234, 2),
        ];
        let mut rows = CaseRows::new(&CASE_COLUMNS);
        rows.replace("tank-long", vec![row.clone()], &[]);
        let table = rows.table().unwrap();
        let csv = crate::common::parse_csv(&table.to_csv(), "cases.csv").unwrap();
        let back = CaseRows::from_csv(&CASE_COLUMNS, &csv).unwrap();
        assert_eq!(back.rows, vec![("tank-long".to_string(), row)]);
        assert_eq!(back.table().unwrap().to_markdown(), table.to_markdown());
        let other = crate::common::parse_csv("case,result\nx,pass\n", "cases.csv").unwrap();
        assert!(CaseRows::from_csv(&CASE_COLUMNS, &other).is_none(), "other columns are not read as these");
    }

    #[test]
    fn a_case_run_alone_replaces_its_rows_and_keeps_the_others_in_manifest_order() {
        let row = |case: &str, criterion: &str| {
            vec![Cell::text(case), Cell::text(criterion), Cell::text("< 1"), Cell::sig(0.5, 4), Cell::text("pass")]
        };
        let order = ["a", "b", "c"];
        let mut rows = CaseRows::new(&CRITERIA_COLUMNS);
        rows.replace("c", vec![row("c", "speed")], &order);
        rows.replace("a", vec![row("a", "speed"), row("a", "pressure")], &order);
        rows.replace("b", vec![row("b", "speed")], &order);
        let csv = crate::common::parse_csv(&rows.table().unwrap().to_csv(), "table.csv").unwrap();
        let mut merged = CaseRows::from_csv(&CRITERIA_COLUMNS, &csv).unwrap();
        merged.replace("a", vec![row("a", "walls")], &order);
        let kept: Vec<(String, String)> =
            merged.rows.iter().map(|(case, cells)| (case.clone(), cells[1].display())).collect();
        let pair = |a: &str, b: &str| (a.to_string(), b.to_string());
        assert_eq!(kept, vec![pair("a", "walls"), pair("b", "speed"), pair("c", "speed")]);
    }
}
