//! Running a study spec: every case in `<results>/<study>/<sweep>/<case>/` (the quick version
//! in `<results>/<study>-quick/`), finished cases skipped, the rest run in parallel jobs with
//! a progress display, then the results table, fits and plots.
//!
//! A case is finished when its `summary.json` says `completed` or `failed`, its `scene.toml`
//! is the case's resolved scene (a changed spec or base scene reruns it) and, when completed,
//! its `metrics.toml` has every column the spec asks for, measured by the metrics the spec
//! asks for now at their current definitions (`metrics.spec` lists them with their parameters
//! and versions, [`crate::metrics::version`]: a changed window, or a metric whose version was
//! bumped, reruns the case; a case written before that file existed is taken as it is, and
//! one written before the versions as measured by version 1 of each). A failed run is a result (the same
//! scene fails the same way); `--force` reruns everything. An interrupted study leaves the
//! case it was running without a summary, so running the study again resumes there.
//!
//! Across machines (a job array): `--list` prints the cases; `--shard i/N` runs only the cases
//! whose index is `i` modulo `N` and writes no table; a case being run holds a marker file
//! `<case dir>.running` (created exclusively), so two jobs never run it twice. A final run with
//! no shard runs what is left and gathers the table, fits and plots; it refuses to gather while
//! a case is held by a marker (a job still running it, or one that was killed: then remove the
//! marker). Runs are deterministic (`exisph::parallel`), so the gathered table does not depend on
//! how the cases were split. An `until_failure` axis stops at its first failure only within one
//! job: shards run their cases of it regardless.

use crate::common::{git_revision, utc_now, SummaryFigures};
use crate::spec::{value_text, Case, FitSpec, PlotSpec, StudySpec};
use anyhow::{bail, Context, Result};
use exisph::output::summary::RunStatus;
use exisph::runner::{self, Observer, RunOptions};
use exisph::simulation::{Simulation, StepInfo};
use exisph_analysis::convergence::{fit_order, richardson_three_grids};
use exisph_analysis::plot::{
    line_plot, loglog_convergence, ConvergencePlotOptions, ConvergenceSeries, LinePlotOptions, XySeries,
};
use exisph_analysis::table::{Cell, Table};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// How a spec is run.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The reduced version.
    pub quick: bool,
    /// Rerun finished cases.
    pub force: bool,
    /// Cases run at once.
    pub jobs: usize,
    /// Threads of each case (default: the machine's cores over `jobs`).
    pub threads_per_job: Option<usize>,
    /// Directory under which `<study>/` is written.
    pub results: PathBuf,
    /// No progress display (tests).
    pub quiet: bool,
    /// Run only this share of the cases and gather nothing.
    pub shard: Option<Shard>,
}

/// The `index`-th of `count` shares of a study's cases: those whose index is `index` modulo
/// `count` (written `i/N` on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Whether case `case` (its index among the study's cases) is in this share.
    pub fn owns(&self, case: usize) -> bool {
        case % self.count == self.index
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let parse = |part: &str| part.trim().parse::<usize>().map_err(|_| format!("`{text}`: expected i/N, e.g. 0/4"));
        let (index, count) = text.split_once('/').ok_or_else(|| format!("`{text}`: expected i/N, e.g. 0/4"))?;
        let (index, count) = (parse(index)?, parse(count)?);
        if count == 0 || index >= count {
            return Err(format!("`{text}`: the shard index must be below the shard count, which must be positive"));
        }
        Ok(Shard { index, count })
    }
}

/// A case claimed by this job: its marker file, removed when the claim is dropped.
struct Claim {
    marker: PathBuf,
}

impl Claim {
    /// The marker of the case in `case_dir`.
    fn marker_of(case_dir: &Path) -> PathBuf {
        PathBuf::from(format!("{}.running", case_dir.display()))
    }

    /// Claims the case in `case_dir`, or `None` when another job holds it.
    fn take(case_dir: &Path) -> Result<Option<Self>> {
        let marker = Self::marker_of(case_dir);
        if let Some(parent) = marker.parent() {
            std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
        }
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&marker) {
            Ok(mut file) => {
                use std::io::Write;
                writeln!(file, "process {} since {}", std::process::id(), utc_now())?;
                Ok(Some(Claim { marker }))
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(None),
            Err(e) => Err(e).with_context(|| format!("creating the marker {}", marker.display())),
        }
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.marker);
    }
}

/// What running a study did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SweepReport {
    pub cases: usize,
    /// Cases run by this invocation.
    pub ran: usize,
    /// Finished cases read back.
    pub skipped: usize,
    /// Cases left out because an earlier value of their `until_failure` axis failed.
    pub not_run: usize,
    /// Cases another job held (their marker existed) and this one left alone.
    pub held: usize,
    /// Where the study wrote.
    pub dir: PathBuf,
}

/// How a case ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    Completed,
    Failed,
    NotRun,
}

impl Status {
    fn name(self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Failed => "failed",
            Status::NotRun => "not_run",
        }
    }
}

/// One case's outcome.
#[derive(Debug, Clone)]
struct CaseResult {
    status: Status,
    summary: Option<SummaryFigures>,
    metrics: BTreeMap<String, Option<f64>>,
}

/// The columns every case has after its parameters, numeric ones first.
const RUN_COLUMNS: [&str; 9] = [
    "status",
    "t_reached",
    "steps",
    "wall_s",
    "particles",
    "mean_dt",
    "neighbours",
    "Mparticle_steps_per_s",
    "threads",
];

/// Every column of the results table of `cases`: `sweep`, the swept keys, the run columns,
/// the metric columns and `failure`.
pub fn columns(cases: &[Case]) -> Vec<String> {
    let mut columns = vec!["sweep".to_string()];
    let mut push = |c: String| {
        if !columns.contains(&c) {
            columns.push(c);
        }
    };
    cases.iter().flat_map(|c| c.parameters.iter().map(|p| p.0.clone())).for_each(&mut push);
    RUN_COLUMNS.iter().map(|c| c.to_string()).for_each(&mut push);
    cases.iter().flat_map(|c| c.metrics.iter().flat_map(|m| m.columns())).for_each(&mut push);
    push("revision".into());
    push("failure".into());
    columns
}

impl CaseResult {
    /// A column as a number (NaN-free), if it is one for this case.
    fn value(&self, case: &Case, column: &str) -> Option<f64> {
        if let Some((_, v)) = case.parameters.iter().find(|p| p.0 == column) {
            return v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        }
        let s = self.summary.as_ref();
        let v = match column {
            "t_reached" => s.map(|s| s.simulated_time),
            "steps" => s.map(|s| s.steps as f64),
            "wall_s" => s.map(|s| s.wall_seconds),
            "particles" => s.map(|s| s.particles as f64),
            "mean_dt" => s.and_then(|s| s.mean_dt),
            "neighbours" => s.map(|s| s.mean_neighbours),
            "Mparticle_steps_per_s" => s.map(|s| s.particle_steps_per_second / 1e6),
            "threads" => s.map(|s| s.threads as f64),
            _ => self.metrics.get(column).copied().flatten(),
        };
        v.filter(|v| v.is_finite())
    }

    /// A column as text (for grouping and the table).
    fn text(&self, case: &Case, column: &str) -> String {
        if let Some((_, v)) = case.parameters.iter().find(|p| p.0 == column) {
            return value_text(v);
        }
        match column {
            "sweep" => case.sweep.clone(),
            "status" => self.status.name().into(),
            "failure" => self.summary.as_ref().and_then(|s| s.failure.clone()).unwrap_or_default(),
            // The revision the case was run at (a resumed study may mix revisions).
            "revision" => {
                let revision = self.summary.as_ref().and_then(|s| s.git_revision.clone()).unwrap_or_default();
                let dirty = if revision.ends_with("-dirty") { "-dirty" } else { "" };
                format!("{}{dirty}", &revision[..revision.len().min(7)])
            }
            _ => self.value(case, column).map(|v| format!("{v}")).unwrap_or_default(),
        }
    }

    fn cell(&self, case: &Case, column: &str) -> Cell {
        if let Some((_, v)) = case.parameters.iter().find(|p| p.0 == column) {
            return match v {
                toml::Value::Integer(i) => Cell::Int(*i),
                toml::Value::Float(f) => Cell::sig(*f, 4),
                other => Cell::text(value_text(other)),
            };
        }
        match column {
            "sweep" | "status" | "failure" | "revision" => Cell::text(self.text(case, column)),
            "steps" | "particles" | "threads" => Cell::opt(self.value(case, column), |v| Cell::Int(v as i64)),
            "t_reached" => Cell::opt(self.value(case, column), |v| Cell::sig(v, 4)),
            "wall_s" | "neighbours" | "Mparticle_steps_per_s" => {
                Cell::opt(self.value(case, column), |v| Cell::fixed(v, 2))
            }
            _ => Cell::opt(self.value(case, column), |v| Cell::sig(v, 4)),
        }
    }
}

/// Reads a case's finished result from `dir`, if it is finished for `case` (see the module
/// documentation).
fn finished(case: &Case, dir: &Path) -> Option<CaseResult> {
    let summary = SummaryFigures::read(dir).ok()?;
    let written = std::fs::read_to_string(dir.join("scene.toml")).ok()?;
    if toml::to_string(&case.scene).ok()? != written {
        return None;
    }
    let status = match summary.status {
        RunStatus::Completed => Status::Completed,
        RunStatus::Failed => Status::Failed,
    };
    if let Ok(measured) = std::fs::read_to_string(dir.join("metrics.spec")) {
        if !measured_as(&metric_versions(case), &measured) {
            return None;
        }
    }
    let metrics: BTreeMap<String, Option<f64>> = if status == Status::Completed {
        let m: BTreeMap<String, f64> = toml::from_str(&std::fs::read_to_string(dir.join("metrics.toml")).ok()?).ok()?;
        if !case.metrics.iter().flat_map(|m| m.columns()).all(|c| m.contains_key(&c)) {
            return None;
        }
        m.into_iter().map(|(k, v)| (k, v.is_finite().then_some(v))).collect()
    } else {
        BTreeMap::new()
    };
    Some(CaseResult { status, summary: Some(summary), metrics })
}

/// The metrics of `case`: each with its parameters (`{metric:?}`) and the version of its
/// definition.
fn metric_versions(case: &Case) -> Vec<(String, u32)> {
    case.metrics.iter().map(|m| (format!("{m:?}"), m.version())).collect()
}

/// The text of `metrics.spec`: one metric a line, its parameters, a tab, `version <N>`.
fn metric_record(metrics: &[(String, u32)]) -> String {
    metrics.iter().map(|(metric, version)| format!("{metric}\tversion {version}\n")).collect()
}

/// Whether the `metrics.spec` text `record` names exactly `metrics`, in order, at their
/// versions; a line without a version (written before metrics had versions) is version 1, and
/// a version that does not parse matches none.
fn measured_as(metrics: &[(String, u32)], record: &str) -> bool {
    let written: Option<Vec<(&str, u32)>> = record
        .lines()
        .map(|line| match line.rsplit_once("\tversion ") {
            Some((metric, version)) => version.parse().ok().map(|v| (metric, v)),
            None => Some((line, 1)),
        })
        .collect();
    written.is_some_and(|w| w.len() == metrics.len() && w.iter().zip(metrics).all(|(a, b)| a.0 == b.0 && a.1 == b.1))
}

/// Advances a case's bar and the study's bar (1000 units per case) with simulated time.
struct CaseProgress {
    bar: ProgressBar,
    total: ProgressBar,
    end: f64,
    reported: u64,
}

impl CaseProgress {
    fn advance(&mut self, time: f64) {
        let position = ((1000.0 * time / self.end) as u64).min(1000);
        if position > self.reported {
            self.total.inc(position - self.reported);
            self.reported = position;
        }
        self.bar.set_position(position);
        self.bar.set_message(format!("t = {time:.4} / {} s", self.end));
    }
}

impl<const D: usize> Observer<D> for CaseProgress {
    fn step(&mut self, _simulation: &Simulation<D>, info: &StepInfo) {
        if info.step % 10 == 0 {
            self.advance(info.time);
        }
    }
}

/// Runs one case into `dir` (cleared first) and measures its metrics.
fn run_case<const D: usize>(case: &Case, dir: &Path, progress: &mut CaseProgress) -> Result<CaseResult> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    let options = RunOptions { out_dir: dir.to_path_buf(), git_revision: git_revision(), restart: None };
    let outcome = runner::run::<D>(&case.scene, &options, progress)
        .with_context(|| format!("{}/{}: the run could not start", case.sweep, case.name()))?;
    let mut metrics = BTreeMap::new();
    let status = if outcome.completed() {
        for metric in &case.metrics {
            let values = metric
                .evaluate(dir, &outcome.simulation)
                .with_context(|| format!("{}/{}: measuring {metric:?}", case.sweep, case.name()))?;
            metrics.extend(metric.columns().into_iter().zip(values));
        }
        Status::Completed
    } else {
        Status::Failed
    };
    std::fs::write(dir.join("metrics.spec"), metric_record(&metric_versions(case)))?;
    // Written last: a case is finished only once its metrics are on disk (TOML: its floats,
    // NaN included, read back exactly).
    std::fs::write(dir.join("metrics.toml"), toml::to_string(&metrics)?)?;
    let summary = SummaryFigures::read(dir)?;
    let metrics = metrics.into_iter().map(|(k, v)| (k, v.is_finite().then_some(v))).collect();
    Ok(CaseResult { status, summary: Some(summary), metrics })
}

/// The study directory of `spec` under the options' results.
pub fn study_dir(spec: &StudySpec, options: &SweepOptions) -> PathBuf {
    options.results.join(if options.quick { format!("{}-quick", spec.name) } else { spec.name.clone() })
}

/// Runs the study of the spec file at `path` (see the module documentation).
pub fn run_spec(path: &Path, options: &SweepOptions) -> Result<SweepReport> {
    let start = Instant::now();
    let spec = StudySpec::from_file(path)?;
    let cases = spec.cases(path, options.quick)?;
    if cases.is_empty() {
        bail!("study {} has no cases", spec.name);
    }
    let dir = study_dir(&spec, options);
    let jobs = options.jobs.max(1);
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let threads = options.threads_per_job.unwrap_or((cores / jobs).max(1));

    let mut results: Vec<Option<CaseResult>> =
        cases.iter().map(|c| if options.force { None } else { finished(c, &c.dir(&dir)) }).collect();
    let skipped = results.iter().filter(|r| r.is_some()).count();
    let first_failure: Mutex<HashMap<String, usize>> = Mutex::new(HashMap::new());
    for (case, result) in cases.iter().zip(&results) {
        if let (true, Some(CaseResult { status: Status::Failed, .. })) = (case.until_failure, result) {
            let mut map = first_failure.lock().expect("not poisoned");
            let entry = map.entry(case.sweep.clone()).or_insert(case.index);
            *entry = (*entry).min(case.index);
        }
    }
    let owned = |i: usize| options.shard.is_none_or(|shard| shard.owns(i));
    let pending: VecDeque<usize> = (0..cases.len()).filter(|&i| results[i].is_none() && owned(i)).collect();
    let share = options.shard.map(|s| format!(", shard {}/{}", s.index, s.count)).unwrap_or_default();
    println!(
        "{}: {} cases ({skipped} finished, {} to run{share}) in {}, {jobs} job(s) × {threads} thread(s)",
        spec.name,
        cases.len(),
        pending.len(),
        dir.display()
    );
    let held: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

    let multi = MultiProgress::with_draw_target(if options.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    });
    let style = |template: &str| {
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("=> ")
    };
    let total = multi.add(ProgressBar::new(1000 * pending.len() as u64));
    total.set_style(style("{prefix:>24} [{bar:30}] {msg} (ETA {eta})"));
    total.set_prefix(spec.name.clone());
    let done = Mutex::new(0usize);
    total.set_message(format!("0/{} cases", pending.len()));
    let n_pending = pending.len();
    let queue = Mutex::new(pending);
    let outcomes: Mutex<Vec<(usize, Result<CaseResult>)>> = Mutex::new(Vec::new());

    std::thread::scope(|scope| {
        for _ in 0..jobs.min(n_pending) {
            scope.spawn(|| {
                let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                    Ok(pool) => pool,
                    Err(e) => {
                        outcomes.lock().expect("not poisoned").push((usize::MAX, Err(e.into())));
                        return;
                    }
                };
                loop {
                    let Some(i) = queue.lock().expect("not poisoned").pop_front() else { break };
                    let case = &cases[i];
                    let failed_before =
                        first_failure.lock().expect("not poisoned").get(&case.sweep).is_some_and(|&f| f < case.index);
                    let claim = if case.until_failure && failed_before {
                        None
                    } else {
                        match Claim::take(&case.dir(&dir)) {
                            Ok(Some(claim)) => Some(claim),
                            Ok(None) => {
                                total.inc(1000);
                                held.lock().expect("not poisoned").push(Claim::marker_of(&case.dir(&dir)));
                                continue;
                            }
                            Err(e) => {
                                outcomes.lock().expect("not poisoned").push((i, Err(e)));
                                continue;
                            }
                        }
                    };
                    let result = if claim.is_none() {
                        total.inc(1000);
                        Ok(CaseResult { status: Status::NotRun, summary: None, metrics: BTreeMap::new() })
                    } else {
                        let bar = multi.add(ProgressBar::new(1000));
                        bar.set_style(style("{prefix:>40} [{bar:20}] {msg}"));
                        bar.set_prefix(format!("{}/{}", case.sweep, case.name()));
                        let mut progress =
                            CaseProgress { bar, total: total.clone(), end: case.scene.time.end, reported: 0 };
                        let dir = case.dir(&dir);
                        let result = pool.install(|| match case.scene.dimension {
                            2 => run_case::<2>(case, &dir, &mut progress),
                            _ => run_case::<3>(case, &dir, &mut progress),
                        });
                        progress.advance(case.scene.time.end);
                        progress.bar.finish_and_clear();
                        multi.remove(&progress.bar);
                        if let Ok(r) = &result {
                            let s = r.summary.as_ref();
                            let line = format!(
                                "{}/{}: {} at t = {:.4} s, {} steps, {:.1} s wall{}",
                                case.sweep,
                                case.name(),
                                r.status.name(),
                                s.map(|s| s.simulated_time).unwrap_or(0.0),
                                s.map(|s| s.steps).unwrap_or(0),
                                s.map(|s| s.wall_seconds).unwrap_or(0.0),
                                s.and_then(|s| s.failure.as_ref()).map(|f| format!(": {f}")).unwrap_or_default()
                            );
                            if multi.is_hidden() {
                                println!("{line}");
                            } else {
                                multi.println(line).ok();
                            }
                            if r.status == Status::Failed && case.until_failure {
                                let mut map = first_failure.lock().expect("not poisoned");
                                let entry = map.entry(case.sweep.clone()).or_insert(case.index);
                                *entry = (*entry).min(case.index);
                            }
                        }
                        result
                    };
                    drop(claim);
                    let mut count = done.lock().expect("not poisoned");
                    *count += 1;
                    total.set_message(format!("{count}/{n_pending} cases"));
                    outcomes.lock().expect("not poisoned").push((i, result));
                }
            });
        }
    });
    total.finish_and_clear();
    let mut ran = 0;
    for (i, result) in outcomes.into_inner().expect("not poisoned") {
        let result = result?;
        ran += usize::from(result.status != Status::NotRun);
        results[i] = Some(result);
    }
    let held = held.into_inner().expect("not poisoned");
    if let Some(shard) = options.shard {
        let not_run = results.iter().flatten().filter(|r| r.status == Status::NotRun).count();
        println!(
            "{}: shard {}/{} ran {ran}, {} held by other jobs; gather with the same command without --shard once \
             every shard has finished",
            spec.name,
            shard.index,
            shard.count,
            held.len()
        );
        return Ok(SweepReport { cases: cases.len(), ran, skipped, not_run, held: held.len(), dir });
    }
    if !held.is_empty() {
        let markers: Vec<String> = held.iter().map(|m| m.display().to_string()).collect();
        bail!(
            "{}: {} case(s) are held by other jobs, so the table is not gathered yet; run again when they finish \
             (a marker left by a job that was killed can be removed): {}",
            spec.name,
            held.len(),
            markers.join(", ")
        );
    }
    let results: Vec<CaseResult> =
        results.into_iter().map(|r| r.context("a case was not run")).collect::<Result<_>>()?;
    let not_run = results.iter().filter(|r| r.status == Status::NotRun).count();

    let wall = start.elapsed().as_secs_f64();
    write_outputs(&spec, &cases, &results, &dir, wall, (ran, skipped, not_run), (jobs, threads), options.quick)?;
    println!(
        "{}: wrote {} ({ran} run, {skipped} finished before, {not_run} not run; {wall:.1} s)",
        spec.name,
        dir.display()
    );
    Ok(SweepReport { cases: cases.len(), ran, skipped, not_run, held: 0, dir })
}

/// The cases of the spec at `path`, one line each: index, shard (with `options.shard`'s count),
/// directory and state (finished, running under a marker, or to run).
pub fn list_cases(path: &Path, options: &SweepOptions) -> Result<Vec<String>> {
    let spec = StudySpec::from_file(path)?;
    let dir = study_dir(&spec, options);
    let count = options.shard.map(|s| s.count);
    spec.cases(path, options.quick)?
        .iter()
        .enumerate()
        .map(|(i, case)| {
            let case_dir = case.dir(&dir);
            let state = if finished(case, &case_dir).is_some() {
                "finished"
            } else if Claim::marker_of(&case_dir).exists() {
                "running"
            } else {
                "to run"
            };
            let shard = count.map(|n| format!(" shard {}/{n}", i % n)).unwrap_or_default();
            Ok(format!("{i:>4}{shard}  {}/{}  {state}", case.sweep, case.name()))
        })
        .collect()
}

/// The cases of `rows` split by the text of the `by` columns (in first-seen order).
fn groups<'a>(rows: &[(&'a Case, &'a CaseResult)], by: &[String]) -> Vec<(String, Vec<(&'a Case, &'a CaseResult)>)> {
    let mut out: Vec<(String, Vec<(&Case, &CaseResult)>)> = Vec::new();
    for &(case, result) in rows {
        let label = by.iter().map(|c| result.text(case, c)).collect::<Vec<_>>().join(", ");
        match out.iter_mut().find(|g| g.0 == label) {
            Some(g) => g.1.push((case, result)),
            None => out.push((label, vec![(case, result)])),
        }
    }
    out
}

/// The completed `(x, y)` points of a group, sorted by x.
fn points(rows: &[(&Case, &CaseResult)], x: &str, y: &str) -> (Vec<f64>, Vec<f64>) {
    let mut p: Vec<(f64, f64)> = rows
        .iter()
        .filter(|(_, r)| r.status == Status::Completed)
        .filter_map(|(c, r)| Some((r.value(c, x)?, r.value(c, y)?)))
        .collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    p.into_iter().unzip()
}

/// The points not dominated by another (smaller x and smaller y are better), sorted by x.
fn pareto_front(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut front: Vec<(f64, f64)> = Vec::new();
    for (&xi, &yi) in x.iter().zip(y) {
        if !x.iter().zip(y).any(|(&xj, &yj)| xj <= xi && yj <= yi && (xj < xi || yj < yi)) {
            front.push((xi, yi));
        }
    }
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    front.into_iter().unzip()
}

/// `table.{csv,md}`, `orders.*`, `richardson.*`, `plots/` and `study.json`.
#[allow(clippy::too_many_arguments)]
fn write_outputs(
    spec: &StudySpec,
    cases: &[Case],
    results: &[CaseResult],
    dir: &Path,
    wall: f64,
    (ran, skipped, not_run): (usize, usize, usize),
    (jobs, threads): (usize, usize),
    quick: bool,
) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let columns = columns(cases);
    let mut table = Table::new(columns.iter().map(String::as_str));
    for (case, result) in cases.iter().zip(results) {
        table.push_row(columns.iter().map(|c| result.cell(case, c)).collect())?;
    }
    table.write_csv(dir.join("table.csv"))?;
    let revision = git_revision().unwrap_or_else(|| "unknown".into());
    let date = utc_now();
    let case_wall: f64 = results.iter().filter_map(|r| r.summary.as_ref()).map(|s| s.wall_seconds).sum();
    let mut markdown = format!("# {}{}\n\n{}\n\n", spec.name, if quick { " (quick)" } else { "" }, spec.description);
    markdown += &table.to_markdown();
    let rows: Vec<(&Case, &CaseResult)> = cases.iter().zip(results).collect();
    let stability = stability_lines(&rows);
    if !stability.is_empty() {
        markdown += &format!("\n## stability\n\n{}", stability.iter().map(|l| format!("- {l}\n")).collect::<String>());
        stability.iter().for_each(|l| println!("{l}"));
    }
    let orders = order_table(&spec.orders, &rows)?;
    let richardson = richardson_table(&spec.richardson, &rows)?;
    for (name, t) in [("orders", &orders), ("richardson", &richardson)] {
        if let Some(t) = t {
            t.write_csv(dir.join(format!("{name}.csv")))?;
            t.write_markdown(dir.join(format!("{name}.md")))?;
            markdown += &format!("\n## {name}\n\n{}", t.to_markdown());
        }
    }
    markdown += &format!(
        "\nThe study's cost: its cases' own wall times sum to {case_wall:.1} s. This invocation took {wall:.1} s \
         ({ran} cases run, {skipped} finished before, {not_run} not run; {jobs} job(s) × {threads} thread(s)). Table assembled at git revision {revision}, {date} \
         (each case's own revision is in its row).\n"
    );
    std::fs::write(dir.join("table.md"), markdown)?;
    let dirty = if revision.ends_with("-dirty") { "-dirty" } else { "" };
    let stamp = format!("{}{dirty} {}", &revision[..revision.len().min(7)], &date[..10.min(date.len())]);
    for plot in &spec.plots {
        draw(plot, &rows, &dir.join("plots"), &stamp)?;
    }
    let study = serde_json::json!({
        "study": spec.name, "quick": quick, "git_revision": revision, "date": date, "wall_seconds": wall,
        "cases": cases.len(), "ran": ran, "skipped": skipped, "not_run": not_run,
        "jobs": jobs, "threads_per_job": threads, "case_wall_seconds": case_wall,
    });
    std::fs::write(dir.join("study.json"), serde_json::to_vec_pretty(&study)?)?;
    Ok(())
}

/// For each one-key sweep that stops at its first failure or had a failing case: the last case that
/// completed with every case before it completed, the largest that completed at all, and
/// each failure with how it showed (the run's failure message).
fn stability_lines(rows: &[(&Case, &CaseResult)]) -> Vec<String> {
    let mut sweeps: Vec<&str> = Vec::new();
    for (case, result) in rows {
        let one_key = case.parameters.len() == 1;
        if one_key && (case.until_failure || result.status == Status::Failed) && !sweeps.contains(&case.sweep.as_str())
        {
            sweeps.push(&case.sweep);
        }
    }
    let describe =
        |c: &Case| c.parameters.iter().map(|(k, v)| format!("{k} = {}", value_text(v))).collect::<Vec<_>>().join(", ");
    let mut lines = Vec::new();
    for sweep in sweeps {
        let mut cases: Vec<&(&Case, &CaseResult)> = rows.iter().filter(|(c, _)| c.sweep == sweep).collect();
        cases.sort_by_key(|(c, _)| c.index);
        let leading = cases.iter().take_while(|(_, r)| r.status == Status::Completed).last();
        let completed = cases.iter().rfind(|(_, r)| r.status == Status::Completed);
        let failures: Vec<String> = cases
            .iter()
            .filter(|(_, r)| r.status == Status::Failed)
            .map(|(c, r)| {
                let message = r.summary.as_ref().and_then(|s| s.failure.clone()).unwrap_or_default();
                format!("{}: {message}", describe(c))
            })
            .collect();
        let name =
            |case: Option<&&(&Case, &CaseResult)>| case.map(|(c, _)| describe(c)).unwrap_or_else(|| "none".into());
        lines.push(format!(
            "`{sweep}`: stable up to {} (every case before it completed); largest completed {}; {}",
            name(leading),
            name(completed),
            if failures.is_empty() { "no failure".to_string() } else { format!("failed at {}", failures.join("; ")) }
        ));
    }
    lines
}

/// The order fits of `fits`, one row per group; `None` when the spec asks for none.
fn order_table(fits: &[FitSpec], rows: &[(&Case, &CaseResult)]) -> Result<Option<Table>> {
    if fits.is_empty() {
        return Ok(None);
    }
    let mut table = Table::new(["group", "quantity", "against", "levels", "order", "std_error", "ci95", "r_squared"]);
    for fit in fits {
        for (label, group) in groups(rows, &fit.by) {
            let (x, y) = points(&group, &fit.x, &fit.y);
            if x.is_empty() {
                continue;
            }
            let fitted = fit_order(&x, &y).ok();
            table.push_row(vec![
                Cell::text(label),
                Cell::text(&fit.y),
                Cell::text(&fit.x),
                Cell::Int(x.len() as i64),
                Cell::opt(fitted, |f| Cell::fixed(f.order, 3)),
                Cell::opt(fitted.and_then(|f| f.order_std_error), |e| Cell::fixed(e, 3)),
                Cell::opt(fitted.and_then(|f| f.ci95_half_width()), |e| Cell::fixed(e, 3)),
                Cell::opt(fitted, |f| Cell::fixed(f.r_squared, 4)),
            ])?;
        }
    }
    Ok(Some(table))
}

/// Richardson extrapolation and GCI on the three finest levels of each group; an unclean
/// sequence (oscillating, not converging, unequal ratios) is reported as such.
fn richardson_table(fits: &[FitSpec], rows: &[(&Case, &CaseResult)]) -> Result<Option<Table>> {
    if fits.is_empty() {
        return Ok(None);
    }
    let mut table = Table::new(["group", "quantity"].into_iter().chain(RICHARDSON_COLUMNS));
    for fit in fits {
        for (label, group) in groups(rows, &fit.by) {
            let (x, y) = points(&group, &fit.x, &fit.y);
            if x.is_empty() {
                continue;
            }
            if x.len() < 3 {
                table.push_row(vec![
                    Cell::text(label),
                    Cell::text(&fit.y),
                    Cell::Empty,
                    Cell::Empty,
                    Cell::Empty,
                    Cell::Empty,
                    Cell::Empty,
                    Cell::Empty,
                    Cell::Empty,
                    Cell::Empty,
                    Cell::text(format!("{} completed levels: three are needed", x.len())),
                ])?;
                continue;
            }
            let mut row = vec![Cell::text(label), Cell::text(&fit.y)];
            row.extend(richardson_cells([x[0], x[1], x[2]], [y[0], y[1], y[2]], fit.expected_order));
            table.push_row(row)?;
        }
    }
    Ok(Some(table))
}

/// The columns of [`richardson_cells`], after a table's own leading columns.
pub(crate) const RICHARDSON_COLUMNS: [&str; 9] = [
    "h_fine",
    "f_fine",
    "f_medium",
    "f_coarse",
    "observed_order",
    "extrapolated",
    "gci_fine",
    "asymptotic_ratio",
    "note",
];

/// The cells ([`RICHARDSON_COLUMNS`]) of Richardson extrapolation on the levels `h` (finest
/// first) with values `f`, the note judged against the `expected` order ([`richardson_note`]).
pub(crate) fn richardson_cells(h: [f64; 3], f: [f64; 3], expected: Option<f64>) -> Vec<Cell> {
    let grids = richardson_three_grids(h, f);
    let ok = grids.as_ref().ok();
    vec![
        Cell::sig(h[0], 4),
        Cell::sig(f[0], 5),
        Cell::sig(f[1], 5),
        Cell::sig(f[2], 5),
        Cell::opt(ok, |g| Cell::fixed(g.observed_order, 3)),
        Cell::opt(ok, |g| Cell::sig(g.extrapolated, 5)),
        Cell::opt(ok.and_then(|g| g.gci_fine), |v| Cell::sci(v, 3)),
        Cell::opt(ok.and_then(|g| g.asymptotic_ratio), |v| Cell::fixed(v, 3)),
        Cell::text(richardson_note(&grids, expected)),
    ]
}

/// The verdict on a three-grid sequence: clean, not clean (why), or not asymptotic when its
/// observed order is outside `[q/2, 2q]` around the `expected` order `q`.
pub(crate) fn richardson_note(
    grids: &exisph_analysis::Result<exisph_analysis::convergence::GridConvergence>,
    expected: Option<f64>,
) -> String {
    match (grids, expected) {
        (Ok(g), Some(q)) if !(0.5 * q..=2.0 * q).contains(&g.observed_order) => format!(
            "not asymptotic: observed order {:.2} outside [{:.2}, {:.2}] around the expected {q}",
            g.observed_order,
            0.5 * q,
            2.0 * q
        ),
        (Ok(_), _) => "clean".to_string(),
        (Err(e), _) => format!("not clean: {e}"),
    }
}

/// Draws one plot of the spec under `plots/`, its x label stamped with `stamp` (revision and
/// date).
fn draw(plot: &PlotSpec, rows: &[(&Case, &CaseResult)], plots: &Path, stamp: &str) -> Result<()> {
    let a = plot.axes();
    let rows: Vec<_> =
        rows.iter().copied().filter(|(c, _)| a.sweeps.is_empty() || a.sweeps.contains(&c.sweep)).collect();
    let title = a.title.clone();
    let x_label = format!("{}    [{stamp}]", a.x_label.clone().unwrap_or_else(|| a.x.clone()));
    let y_label = a.y_label.clone().unwrap_or_else(|| a.y.clone());
    let series: Vec<(String, Vec<f64>, Vec<f64>)> = groups(&rows, &a.by)
        .into_iter()
        .map(|(label, g)| {
            let (x, y) = points(&g, &a.x, &a.y);
            (label, x, y)
        })
        .filter(|s| !s.1.is_empty())
        .collect();
    if series.is_empty() {
        println!("plot {}: no completed case has both {} and {}; not drawn", a.name, a.x, a.y);
        return Ok(());
    }
    match plot {
        PlotSpec::Line { log_y, log_x, .. } => {
            let lines: Vec<XySeries> = series.into_iter().map(|(l, x, y)| XySeries::new(l, x, y)).collect();
            let options = LinePlotOptions::new(title, x_label, y_label).log_y(*log_y).log_x(*log_x);
            line_plot(plots, &a.name, &lines, &[], &options)?;
        }
        PlotSpec::Convergence { .. } => {
            let lines: Vec<ConvergenceSeries> = series
                .into_iter()
                .map(|(l, x, y)| {
                    let fit = fit_order(&x, &y).ok();
                    let s = ConvergenceSeries::new(l, x, y);
                    match fit {
                        Some(f) => s.with_fit(f),
                        None => s.without_fit(),
                    }
                })
                .collect();
            loglog_convergence(plots, &a.name, &lines, &ConvergencePlotOptions::new(title).labels(x_label, y_label))?;
        }
        PlotSpec::Scatter { pareto, log_y, log_x, .. } => {
            let points: Vec<XySeries> = series.iter().map(|(l, x, y)| XySeries::new(l, x.clone(), y.clone())).collect();
            let fronts: Vec<XySeries> = if *pareto {
                series
                    .iter()
                    .map(|(l, x, y)| {
                        let (fx, fy) = pareto_front(x, y);
                        XySeries::new(format!("{l}: Pareto front"), fx, fy)
                    })
                    .collect()
            } else {
                Vec::new()
            };
            // The front's points are the cases' markers already.
            let options = LinePlotOptions::new(title, x_label, y_label).log_y(*log_y).log_x(*log_x).marker_limit(0);
            line_plot(plots, &a.name, &fronts, &points, &options)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 × 10 Taylor–Green vortex for 0.05 s (a few dozen steps).
    const TINY_SCENE: &str = r#"
name = "tiny-taylor-green"
dimension = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
periodic = [true, true]
[resolution]
dx = 0.1
[fluid]
density = 1.0
blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
initial_velocity = { kind = "taylor_green", amplitude = 1.0 }
initial_pressure = { kind = "taylor_green" }
[physics]
viscosity = 0.01
[stabilisation]
shifting = 6.0
[time]
end = 0.05
"#;

    /// A 10 × 10 lid-driven cavity for 1 s.
    const TINY_CAVITY: &str = r#"
name = "tiny-cavity"
dimension = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
[resolution]
dx = 0.1
[fluid]
density = 1.0
blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
[physics]
viscosity = 0.01
[walls]
x_min = { condition = "no_slip" }
x_max = { condition = "no_slip" }
y_min = { condition = "no_slip" }
y_max = { condition = "no_slip", velocity = [1.0, 0.0] }
[time]
end = 1.0
"#;

    /// A fresh directory holding the tiny scenes and a spec whose one sweep runs `scene`
    /// with `sweep_body` after its header.
    fn setup_with(test: &str, scene: &str, sweep_body: &str) -> (PathBuf, PathBuf) {
        let dir = std::env::temp_dir().join(format!("exisph-sweep-{test}-{}", std::process::id()));
        if dir.exists() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("tiny.toml"), TINY_SCENE).unwrap();
        std::fs::write(dir.join("cavity.toml"), TINY_CAVITY).unwrap();
        let spec = format!(
            "name = \"tiny\"\ndescription = \"a tiny sweep\"\n[[sweep]]\nname = \"tg\"\nscene = \"{scene}\"\n{sweep_body}"
        );
        std::fs::write(dir.join("spec.toml"), spec).unwrap();
        (dir.join("spec.toml"), dir)
    }

    /// [`setup_with`] on the tiny Taylor–Green vortex.
    fn setup(test: &str, sweep_body: &str) -> (PathBuf, PathBuf) {
        setup_with(test, "tiny.toml", sweep_body)
    }

    fn options(dir: &Path) -> SweepOptions {
        SweepOptions {
            quick: false,
            force: false,
            jobs: 1,
            threads_per_job: Some(1),
            results: dir.join("results"),
            quiet: true,
            shard: None,
        }
    }

    #[test]
    fn the_repositorys_cheapest_quick_studies_run_end_to_end() {
        // The quick versions of these spec studies take 1–7 s each on one thread: CI runs them
        // from the repository's specs and scenes, as `study <name> --quick` does.
        let dir = std::env::temp_dir().join(format!("exisph-quick-studies-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for name in ["xsph-sweep", "kernel-sweep", "background-pressure", "cost-accuracy"] {
            let spec = crate::common::repository_root().join("studies/specs").join(format!("{name}.toml"));
            let report = run_spec(&spec, &SweepOptions { quick: true, ..options(&dir) }).unwrap();
            assert_eq!((report.ran, report.skipped, report.not_run), (report.cases, 0, 0), "{name}");
            assert!(report.cases >= 2, "{name}: {} cases", report.cases);
            let table = std::fs::read_to_string(report.dir.join("table.csv")).unwrap();
            assert_eq!(table.lines().count(), report.cases + 1, "{name}: one row per case");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unknown_sweep_key_is_an_error_naming_it() {
        let (spec, dir) = setup("unknown-key", "axes = [{ key = \"stabilisation.xsph_epz\", values = [0.1] }]\n");
        let error = run_spec(&spec, &options(&dir)).unwrap_err().to_string();
        assert!(error.contains("`stabilisation.xsph_epz`"), "{error}");
        assert!(error.contains("xsph_epz"), "{error}");
        assert!(!dir.join("results").exists(), "nothing ran");
        let (spec, dir) = setup("bad-path", "set = { \"kernel.kind\" = 1 }\n");
        let error = run_spec(&spec, &options(&dir)).unwrap_err().to_string();
        assert!(error.contains("`kernel.kind`"), "{error}");
        let (spec, dir) = setup("bad-value", "axes = [{ key = \"resolution.dx\", values = [-0.1] }]\n");
        let error = run_spec(&spec, &options(&dir)).unwrap_err().to_string();
        assert!(error.contains("`resolution.dx`"), "{error}");
    }

    #[test]
    fn a_plot_of_an_unknown_column_is_rejected_before_running() {
        let body = "axes = [{ key = \"time.cfl\", values = [0.1] }]\n[[plot]]\nkind = \"line\"\nname = \"p\"\n\
                    title = \"t\"\nx = \"time.cfl\"\ny = \"no_such_metric\"\n";
        let (spec, dir) = setup("bad-plot", body);
        let error = run_spec(&spec, &options(&dir)).unwrap_err().to_string();
        assert!(error.contains("no_such_metric"), "{error}");
        assert!(!dir.join("results").exists());
    }

    #[test]
    fn a_study_runs_end_to_end_and_a_second_run_skips_its_finished_cases() {
        let body = "axes = [{ key = \"time.cfl\", values = [0.1, 0.2] }, \
                    { zip = [\"kernel\", \"resolution.h_over_dx\"], values = [[\"cubic_spline\", 1.3], [\"wendland_c2\", 1.3]] }]\n\
                    metrics = [{ kind = \"taylor_green\" }, { kind = \"particle_disorder\" }, { kind = \"pressure\" }]\n\
                    [[plot]]\nkind = \"line\"\nname = \"error\"\ntitle = \"error\"\nx = \"time.cfl\"\ny = \"tg_l2_error\"\nby = [\"kernel\"]\n\
                    [[order]]\nx = \"time.cfl\"\ny = \"tg_l2_error\"\nby = [\"kernel\"]\n";
        let (spec, dir) = setup("resume", body);
        let first = run_spec(&spec, &options(&dir)).unwrap();
        assert_eq!((first.cases, first.ran, first.skipped), (4, 4, 0));
        let case_dir = first.dir.join("tg/time.cfl=0.1_kernel=cubic_spline_resolution.h_over_dx=1.3");
        let summary = std::fs::read_to_string(case_dir.join("summary.json")).unwrap();
        assert!(summary.contains("\"completed\""));
        let table = std::fs::read_to_string(first.dir.join("table.csv")).unwrap();
        assert_eq!(table.lines().count(), 5, "{table}");
        assert!(table.lines().next().unwrap().contains("tg_l2_error"));
        assert!(first.dir.join("plots/error.png").exists() && first.dir.join("plots/error.svg").exists());
        assert!(std::fs::read_to_string(first.dir.join("orders.md")).unwrap().contains("wendland_c2"));
        // The L2 error is measured, small and positive on this smooth flow.
        let l2_column = table.lines().next().unwrap().split(',').position(|c| c == "tg_l2_error").unwrap();
        for row in table.lines().skip(1) {
            let l2: f64 = row.split(',').nth(l2_column).unwrap().parse().unwrap();
            assert!(l2 > 0.0 && l2 < 0.5, "{row}");
        }
        let stamp = std::fs::metadata(case_dir.join("summary.json")).unwrap().modified().unwrap();

        let second = run_spec(&spec, &options(&dir)).unwrap();
        assert_eq!((second.ran, second.skipped), (0, 4));
        assert_eq!(std::fs::metadata(case_dir.join("summary.json")).unwrap().modified().unwrap(), stamp);
        assert_eq!(std::fs::read_to_string(second.dir.join("table.csv")).unwrap(), table, "same results read back");

        // An interrupted case (no summary) is run again, and only it.
        std::fs::remove_file(case_dir.join("summary.json")).unwrap();
        let third = run_spec(&spec, &options(&dir)).unwrap();
        assert_eq!((third.ran, third.skipped), (1, 3));
        let forced = run_spec(&spec, &SweepOptions { force: true, ..options(&dir) }).unwrap();
        assert_eq!((forced.ran, forced.skipped), (4, 0));
        // A case measured by other metrics than the spec's now is run again.
        std::fs::write(case_dir.join("metrics.spec"), "Pressure\n").unwrap();
        let changed = run_spec(&spec, &options(&dir)).unwrap();
        assert_eq!((changed.ran, changed.skipped), (1, 3));
        // So is one measured by an older definition of one of its metrics.
        let record = std::fs::read_to_string(case_dir.join("metrics.spec")).unwrap();
        let current = format!("TaylorGreen\tversion {}\n", crate::metrics::version::TAYLOR_GREEN);
        assert!(record.starts_with(&current), "{record}");
        let older = format!("TaylorGreen\tversion {}\n", crate::metrics::version::TAYLOR_GREEN - 1);
        std::fs::write(case_dir.join("metrics.spec"), record.replacen(&current, &older, 1)).unwrap();
        let outdated = run_spec(&spec, &options(&dir)).unwrap();
        assert_eq!((outdated.ran, outdated.skipped), (1, 3));
        assert_eq!(std::fs::read_to_string(case_dir.join("metrics.spec")).unwrap(), record, "rewritten as now");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The table's rows without the columns that time the run.
    fn table_without_timings(path: &Path) -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(path).unwrap();
        let rows: Vec<Vec<String>> = text.lines().map(|l| l.split(',').map(str::to_string).collect()).collect();
        let timing: Vec<usize> =
            rows[0].iter().enumerate().filter(|(_, c)| *c == "wall_s" || c.contains("per_s")).map(|(i, _)| i).collect();
        rows.into_iter()
            .map(|r| r.into_iter().enumerate().filter(|(i, _)| !timing.contains(i)).map(|(_, c)| c).collect())
            .collect()
    }

    #[test]
    fn two_shards_run_at_once_and_gathered_give_the_table_of_one_job() {
        let body =
            "axes = [{ key = \"time.cfl\", values = [0.1, 0.15, 0.2] }]\nmetrics = [{ kind = \"taylor_green\" }]\n";
        let (spec, dir) = setup("shards", body);
        let one = run_spec(&spec, &options(&dir.join("one"))).unwrap();
        assert_eq!(one.ran, 3);
        let sharded = options(&dir.join("sharded"));
        let reports: Vec<SweepReport> = std::thread::scope(|scope| {
            let jobs: Vec<_> = (0..2)
                .map(|index| {
                    let options = SweepOptions { shard: Some(Shard { index, count: 2 }), ..sharded.clone() };
                    let spec = &spec;
                    scope.spawn(move || run_spec(spec, &options).unwrap())
                })
                .collect();
            jobs.into_iter().map(|job| job.join().unwrap()).collect()
        });
        assert_eq!(reports.iter().map(|r| r.ran).collect::<Vec<_>>(), [2, 1], "cases 0 and 2, then case 1");
        assert!(!reports[0].dir.join("table.csv").exists(), "a shard gathers nothing");
        let gathered = run_spec(&spec, &sharded).unwrap();
        assert_eq!((gathered.ran, gathered.skipped), (0, 3));
        assert_eq!(
            table_without_timings(&gathered.dir.join("table.csv")),
            table_without_timings(&one.dir.join("table.csv")),
            "the same figures as one job's"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_case_held_by_another_jobs_marker_is_left_alone_and_the_table_waits_for_it() {
        let body = "axes = [{ key = \"time.cfl\", values = [0.1, 0.2] }]\nmetrics = [{ kind = \"taylor_green\" }]\n";
        let (spec, dir) = setup("held", body);
        let study = study_dir(&StudySpec::from_file(&spec).unwrap(), &options(&dir));
        let held_case = study.join("tg/time.cfl=0.2");
        let marker = Claim::marker_of(&held_case);
        std::fs::create_dir_all(marker.parent().unwrap()).unwrap();
        std::fs::write(&marker, "another job").unwrap();
        let listed = list_cases(&spec, &options(&dir)).unwrap();
        assert!(listed[1].ends_with("running") && listed[0].ends_with("to run"), "{listed:?}");
        let error = run_spec(&spec, &options(&dir)).unwrap_err().to_string();
        assert!(error.contains("held by other jobs") && error.contains("time.cfl=0.2.running"), "{error}");
        assert!(!held_case.exists(), "the held case was not touched");
        assert!(!study.join("table.csv").exists());
        std::fs::remove_file(&marker).unwrap();
        let report = run_spec(&spec, &options(&dir)).unwrap();
        assert_eq!((report.ran, report.skipped), (1, 1));
        assert!(!marker.exists(), "a finished case leaves no marker");
        assert!(list_cases(&spec, &options(&dir)).unwrap().iter().all(|l| l.ends_with("finished")));
        assert!("2/2".parse::<Shard>().is_err() && "1/0".parse::<Shard>().is_err() && "a/3".parse::<Shard>().is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn until_failure_stops_a_sweep_at_its_first_failing_case() {
        // At CFL 10 (the viscous limit lifted) the first step carries a particle out of the box.
        let body = "until_failure = true\nset = { \"time.cfl_viscous\" = 100.0 }\n\
                    axes = [{ key = \"time.cfl\", values = [0.1, 10.0, 30.0] }]\n";
        let (spec, dir) = setup_with("until-failure", "cavity.toml", body);
        let report = run_spec(&spec, &options(&dir)).unwrap();
        let table = std::fs::read_to_string(report.dir.join("table.csv")).unwrap();
        assert_eq!(report.not_run, 1, "{table}");
        assert_eq!(report.ran, 2);
        let rows: Vec<&str> = table.lines().skip(1).collect();
        assert!(rows[0].contains("completed") && rows[1].contains("failed") && rows[2].contains("not_run"), "{table}");
        let markdown = std::fs::read_to_string(report.dir.join("table.md")).unwrap();
        assert!(
            markdown.contains("`tg`: stable up to time.cfl = 0.1 (every case before it completed); largest completed time.cfl = 0.1; failed at time.cfl = 10: step 1"),
            "{markdown}"
        );
        assert!(rows[1].contains("outside the domain box"), "the run's failure message: {table}");
        // Resumed, the failed case stays a result and the case after it stays unrun.
        let again = run_spec(&spec, &options(&dir)).unwrap();
        assert_eq!((again.ran, again.skipped, again.not_run), (0, 2, 1));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_plateau_is_not_asymptotic_against_its_expected_order() {
        // Second-order values f = 1 + h²: clean; a plateau (differences 0.0127 then 0.00034,
        // the Taylor–Green u_max of `study convergence`) has an observed order of 5.2.
        let second = richardson_three_grids([0.01, 0.02, 0.04], [1.0001, 1.0004, 1.0016]);
        assert_eq!(richardson_note(&second, Some(2.0)), "clean");
        let plateau = richardson_three_grids([0.005, 0.01, 0.02], [0.99221, 0.99187, 0.97917]);
        assert_eq!(richardson_note(&plateau, None), "clean");
        let note = richardson_note(&plateau, Some(2.0));
        assert!(note.starts_with("not asymptotic: observed order 5.2"), "{note}");
        let oscillating = richardson_three_grids([0.01, 0.02, 0.04], [1.0, 1.1, 1.05]);
        assert!(richardson_note(&oscillating, Some(2.0)).starts_with("not clean"));
    }

    #[test]
    fn a_case_record_matches_only_the_metrics_and_versions_measured_now() {
        let now = vec![("TaylorGreen".to_string(), 3), ("Pressure".to_string(), 1)];
        let record = metric_record(&now);
        assert_eq!(record, "TaylorGreen\tversion 3\nPressure\tversion 1\n");
        assert!(measured_as(&now, &record));
        assert!(!measured_as(&now, "TaylorGreen\tversion 2\nPressure\tversion 1\n"), "an older definition");
        assert!(!measured_as(&now, "Pressure\tversion 1\nTaylorGreen\tversion 3\n"), "another order");
        assert!(!measured_as(&now, "TaylorGreen\tversion 3\n"), "a metric missing");
        assert!(!measured_as(&now, "TaylorGreen\tversion three\nPressure\tversion 1\n"), "unreadable");
        // A record from before the versions: every metric at version 1.
        let first = vec![("TaylorGreen".to_string(), 1), ("Pressure".to_string(), 1)];
        assert!(measured_as(&first, "TaylorGreen\nPressure\n"));
        assert!(!measured_as(&now, "TaylorGreen\nPressure\n"));
    }

    #[test]
    fn the_pareto_front_keeps_the_undominated_points() {
        let (x, y) = pareto_front(&[1.0, 2.0, 3.0, 2.5], &[3.0, 1.0, 0.5, 2.0]);
        assert_eq!(x, vec![1.0, 2.0, 3.0]);
        assert_eq!(y, vec![3.0, 1.0, 0.5]);
    }
}
