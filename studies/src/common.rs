//! What every study shares: scene loading, the git revision, a progress display and
//! reference-data reading.
//!
//! # Where the `study` binary finds its files
//!
//! The reference tables of `studies/reference/` (experiments, literature values and numerical
//! cross-checks, each with its source in its header; that folder's `README.md` lists them) are
//! compiled into the binary ([`REFERENCE_TABLES`]), so the comparisons need no file at run time.
//!
//! Scenes (`studies/scenes/`, `studies/scenes/hard/`) and specs (`studies/specs/`) are read from
//! the repository root, the first of:
//!
//! 1. the `--root DIR` option (every study takes it);
//! 2. the environment variable `EXISPH_ROOT`;
//! 3. the repository the binary was built from (its compile-time manifest path), if it still
//!    holds `studies/scenes/`;
//! 4. the nearest directory holding `studies/scenes/` at or above the current directory, then
//!    at or above the executable's.
//!
//! A file missing there is an error naming the path tried and how the root was chosen.

use anyhow::{bail, Context, Result};
use exisph::config::Scene;
use exisph::runner::{self, Observer, RunOptions, RunOutcome};
use exisph::simulation::{Simulation, StepInfo};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

/// The repository root the scenes and specs are read from, and how it was chosen.
struct Root {
    path: PathBuf,
    chosen_by: String,
}

static ROOT: OnceLock<Root> = OnceLock::new();

impl Root {
    /// The root by the order of the module documentation; when no candidate holds
    /// `studies/scenes/`, the compile-time one, so that errors name the paths it gives.
    fn find(option: Option<PathBuf>) -> Self {
        if let Some(path) = option {
            return Self { path, chosen_by: "--root".into() };
        }
        if let Some(path) = std::env::var_os("EXISPH_ROOT").filter(|v| !v.is_empty()) {
            return Self { path: path.into(), chosen_by: "EXISPH_ROOT".into() };
        }
        let built = Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default();
        if holds_scenes(&built) {
            return Self { path: built, chosen_by: "the repository the binary was built from".into() };
        }
        let current = std::env::current_dir().ok();
        let executable = std::env::current_exe().ok();
        for (start, what) in [(current, "the current directory"), (executable, "the executable")] {
            if let Some(path) = start.as_deref().and_then(|s| s.ancestors().find(|a| holds_scenes(a))) {
                return Self { path: path.to_path_buf(), chosen_by: format!("found above {what}") };
            }
        }
        let chosen_by = "the repository the binary was built from, though neither it nor any directory above the \
                         current directory or the executable holds studies/scenes/"
            .into();
        Self { path: built, chosen_by }
    }
}

fn holds_scenes(dir: &Path) -> bool {
    dir.join("studies/scenes").is_dir()
}

/// Chooses the repository root from the `--root` option (`None`: by the rest of the order of
/// the module documentation). Call it before anything reads the root; later calls change nothing.
pub fn choose_repository_root(option: Option<PathBuf>) {
    ROOT.get_or_init(|| Root::find(option));
}

fn root() -> &'static Root {
    ROOT.get_or_init(|| Root::find(None))
}

/// The repository root (where `studies/` is found).
pub fn repository_root() -> &'static Path {
    &root().path
}

/// The file `relative` under the repository root, or an error naming the path tried and how
/// the root was chosen.
pub fn repository_file(relative: impl AsRef<Path>) -> Result<PathBuf> {
    let root = root();
    let path = root.path.join(relative);
    if !path.exists() {
        bail!(
            "{} does not exist (repository root {}, {}; `--root DIR` or EXISPH_ROOT names another)",
            path.display(),
            root.path.display(),
            root.chosen_by
        );
    }
    Ok(path)
}

/// A scene from `studies/scenes/<name>`.
pub fn scene(name: &str) -> Result<Scene> {
    let path = repository_file(Path::new("studies/scenes").join(name))?;
    Scene::from_file(&path).with_context(|| format!("loading scene {}", path.display()))
}

/// The revision of the code: the one this binary was built from (`studies/build.rs`), else
/// `git rev-parse HEAD` of the repository root at run time (with `-dirty` when the tree has
/// changes), if git is available.
pub fn git_revision() -> Option<String> {
    if let Some(built) = option_env!("EXISPH_BUILD_REVISION") {
        return Some(built.to_string());
    }
    let root = repository_root();
    let output = std::process::Command::new("git").arg("-C").arg(root).args(["rev-parse", "HEAD"]).output().ok()?;
    if !output.status.success() {
        return None;
    }
    let mut revision = String::from_utf8_lossy(&output.stdout).trim().to_string();
    let dirty = std::process::Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .map(|o| !o.stdout.is_empty())
        .unwrap_or(false);
    if dirty {
        revision.push_str("-dirty");
    }
    Some(revision)
}

/// The current UTC date and time as `YYYY-MM-DD HH:MM UTC` (from the system clock).
pub fn utc_now() -> String {
    let seconds = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rest) = ((seconds / 86_400) as i64, seconds % 86_400);
    // Howard Hinnant's days-to-civil algorithm.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02} {:02}:{:02} UTC", rest / 3600, rest % 3600 / 60)
}

/// A progress bar over simulated time: steps, particle-steps per second and ETA.
pub struct Progress {
    bar: ProgressBar,
    started: Instant,
    end: f64,
}

impl Progress {
    pub fn new(label: &str, end: f64) -> Self {
        let bar = ProgressBar::new(1000);
        bar.set_style(
            ProgressStyle::with_template("{prefix:>28} [{bar:30}] {msg} (ETA {eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(label.to_string());
        Self { bar, started: Instant::now(), end }
    }
}

impl<const D: usize> Observer<D> for Progress {
    fn step(&mut self, simulation: &Simulation<D>, info: &StepInfo) {
        if info.step % 20 != 0 {
            return;
        }
        let elapsed = self.started.elapsed().as_secs_f64().max(1e-9);
        let rate = simulation.world.fluid_count() as f64 * info.step as f64 / elapsed;
        self.bar.set_position((1000.0 * info.time / self.end) as u64);
        self.bar.set_message(format!(
            "t = {:.3} s, {} steps, {:.2} M particle-steps/s",
            info.time,
            info.step,
            rate / 1e6
        ));
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

/// Runs a scene in `D` dimensions under `dir` with a progress bar and any other observer;
/// prints the stage list and the stage table; a failed run is an error that names the
/// step, particle and field (its output stays on disk).
pub fn run_scene<const D: usize>(
    scene: &Scene,
    dir: &Path,
    label: &str,
    recorder: &mut dyn Observer<D>,
) -> Result<RunOutcome<D>> {
    run_scene_with(
        scene,
        &RunOptions { out_dir: dir.to_path_buf(), git_revision: git_revision(), restart: None },
        label,
        recorder,
    )
}

/// [`run_scene`] with every run option (a restart, say).
pub fn run_scene_with<const D: usize>(
    scene: &Scene,
    options: &RunOptions,
    label: &str,
    recorder: &mut dyn Observer<D>,
) -> Result<RunOutcome<D>> {
    struct Both<'a, const D: usize>(Progress, &'a mut dyn Observer<D>);
    impl<const D: usize> Observer<D> for Both<'_, D> {
        fn start(&mut self, s: &Simulation<D>) {
            self.1.start(s);
        }
        fn step(&mut self, s: &Simulation<D>, i: &StepInfo) {
            self.0.step(s, i);
            self.1.step(s, i);
        }
        fn sample(&mut self, s: &Simulation<D>, p: &exisph::output::probes::ProbeSet<D>) {
            self.1.sample(s, p);
        }
    }
    let dir = &options.out_dir;
    let mut observer = Both(Progress::new(label, scene.time.end), recorder);
    let outcome = runner::run::<D>(scene, options, &mut observer)?;
    drop(observer);
    let stages: Vec<&str> = outcome.simulation.stages().iter().map(|s| s.name()).collect();
    println!(
        "{label}: {} fluid particles, {} steps, {:.1} s wall, {:.2} M particle-steps/s; stages: {}",
        outcome.summary.particles,
        outcome.summary.steps,
        outcome.summary.wall_seconds,
        outcome.summary.particle_steps_per_second / 1e6,
        stages.join(", ")
    );
    if let Some(failure) = &outcome.failure {
        bail!("{label} failed: {failure} (output kept in {})", dir.display());
    }
    Ok(outcome)
}

/// The figures of a run's `summary.json` (written by [`exisph::output::summary::RunSummary`])
/// that the studies read; serde skips the rest, the resolved scene among them (JSON writes
/// its infinite thresholds, such as an `inf` Marrone veto, as null, which no `f64` reads).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct SummaryFigures {
    pub status: exisph::output::summary::RunStatus,
    pub failure: Option<String>,
    pub wall_seconds: f64,
    pub steps: u64,
    pub simulated_time: f64,
    pub particles: usize,
    /// Null for a run that failed before its first step.
    pub mean_dt: Option<f64>,
    pub mean_neighbours: f64,
    pub threads: usize,
    pub particle_steps_per_second: f64,
    pub git_revision: Option<String>,
    pub stages: Vec<StageShare>,
}

/// One stage's share of a run's step time, from its `summary.json`.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct StageShare {
    pub stage: String,
    pub share: f64,
}

impl SummaryFigures {
    /// Reads `dir/summary.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("summary.json");
        let text = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        serde_json::from_slice(&text).with_context(|| format!("parsing {}", path.display()))
    }

    /// The share of the step time spent in `stage`, if the run had that stage.
    pub fn share(&self, stage: exisph::stages::Stage) -> Option<f64> {
        self.stages.iter().find(|s| s.stage == stage.name()).map(|s| s.share)
    }
}

/// The tables of `studies/reference/`, by file name, compiled in (their `README.md` says what
/// each is and where it comes from).
pub const REFERENCE_TABLES: [(&str, &str); 10] = [
    ("cylinder_drag_low_re_correlations.csv", include_str!("../reference/cylinder_drag_low_re_correlations.csv")),
    ("cylinder_steady_re20_re40_literature.csv", include_str!("../reference/cylinder_steady_re20_re40_literature.csv")),
    ("dambreak2d_buchner2002_pressure.csv", include_str!("../reference/dambreak2d_buchner2002_pressure.csv")),
    ("dambreak2d_decourcy2024_sph_y160mm.csv", include_str!("../reference/dambreak2d_decourcy2024_sph_y160mm.csv")),
    ("dambreak2d_marrone2011_dsph_p1.csv", include_str!("../reference/dambreak2d_marrone2011_dsph_p1.csv")),
    ("dambreak2d_martin_moyce_surge_front.csv", include_str!("../reference/dambreak2d_martin_moyce_surge_front.csv")),
    (
        "dambreak2d_trixiparticles_dsph_y160mm.csv",
        include_str!("../reference/dambreak2d_trixiparticles_dsph_y160mm.csv"),
    ),
    ("dambreak3d_kleefsman2005_marin_exp.csv", include_str!("../reference/dambreak3d_kleefsman2005_marin_exp.csv")),
    ("ghia1982_u_centerline.csv", include_str!("../reference/ghia1982_u_centerline.csv")),
    ("ghia1982_v_centerline.csv", include_str!("../reference/ghia1982_v_centerline.csv")),
];

/// Reads a reference table of `studies/reference/` (lines starting with `#` are comments, then
/// a header): the named columns as numbers, column by column. A cell that is not a number is
/// an error naming the table, the line and the column.
pub fn read_reference(name: &str, columns: &[&str]) -> Result<Vec<Vec<f64>>> {
    let (label, rows) = reference_rows(name, columns)?;
    let mut out = vec![Vec::with_capacity(rows.len()); columns.len()];
    for (line, row) in &rows {
        for ((column, cell), heading) in out.iter_mut().zip(row).zip(columns) {
            column.push(number(cell, &label, *line, heading)?);
        }
    }
    Ok(out)
}

/// Reads a reference table of `studies/reference/` (lines starting with `#` are comments, then
/// a header): the named columns of each row, as text.
pub fn read_reference_text(name: &str, columns: &[&str]) -> Result<Vec<Vec<String>>> {
    Ok(reference_rows(name, columns)?.1.into_iter().map(|(_, row)| row).collect())
}

/// Rows, each with the line of the file it starts on.
type Numbered<T> = Vec<(u64, T)>;

/// The label of the reference table `name` and the named columns of each of its rows, with
/// the row's line in the file; a missing table or column, or a row too short for a column, is
/// an error naming them.
fn reference_rows(name: &str, columns: &[&str]) -> Result<(String, Numbered<Vec<String>>)> {
    let Some((_, text)) = REFERENCE_TABLES.iter().find(|(file, _)| *file == name) else {
        let names: Vec<&str> = REFERENCE_TABLES.iter().map(|(file, _)| *file).collect();
        bail!("no reference table studies/reference/{name}: the binary holds {}", names.join(", "));
    };
    let label = format!("studies/reference/{name}");
    let (header, records) = csv_records(text, &label, true)?;
    let index: Vec<usize> = columns
        .iter()
        .map(|c| header.iter().position(|h| h == *c).with_context(|| format!("{label}: no column {c}")))
        .collect::<Result<_>>()?;
    let rows = records
        .into_iter()
        .map(|(line, record)| {
            let row = index
                .iter()
                .zip(columns)
                .map(|(&i, c)| {
                    record.get(i).map(str::to_string).with_context(|| {
                        format!("{label}: line {line} has {} cells, too few for column {c}", record.len())
                    })
                })
                .collect::<Result<_>>()?;
            Ok((line, row))
        })
        .collect::<Result<_>>()?;
    Ok((label, rows))
}

/// The header and the records of CSV `text` (RFC 4180; rows may differ in length), each record
/// with the line it starts on. With `reference`, lines starting with `#` are comments and
/// cells are trimmed (the tables of `studies/reference/`). `what` names the text in errors;
/// text without a header is one.
fn csv_records(text: &str, what: &str, reference: bool) -> Result<(Vec<String>, Numbered<csv::StringRecord>)> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .comment(reference.then_some(b'#'))
        .trim(if reference { csv::Trim::All } else { csv::Trim::None })
        .from_reader(text.as_bytes());
    let header: Vec<String> =
        reader.headers().with_context(|| format!("{what}: reading the header"))?.iter().map(str::to_string).collect();
    if header.is_empty() {
        bail!("{what}: no header");
    }
    let records = reader
        .into_records()
        .map(|record| {
            let record = record.with_context(|| format!("{what}: reading a row"))?;
            Ok((record.position().map_or(0, |p| p.line()), record))
        })
        .collect::<Result<_>>()?;
    Ok((header, records))
}

/// The number in `cell` of the column `column`, or an error naming `what`, the line and the
/// column.
fn number(cell: &str, what: &str, line: u64, column: &str) -> Result<f64> {
    cell.parse().map_err(|_| anyhow::anyhow!("{what}: line {line}, column {column}: {cell:?} is not a number"))
}

/// Linear interpolation of `(x, y)` samples (x ascending) at `at`.
pub fn interpolate_linear(x: &[f64], y: &[f64], at: f64) -> f64 {
    match x.iter().position(|&v| v >= at) {
        Some(0) => y[0],
        Some(k) => {
            let t = (at - x[k - 1]) / (x[k] - x[k - 1]);
            y[k - 1] + t * (y[k] - y[k - 1])
        }
        None => *y.last().unwrap_or(&f64::NAN),
    }
}

/// One sample of a line probe: the coordinate along one axis, one velocity component and
/// the pressure at each point.
#[derive(Debug)]
pub struct Line {
    pub coordinate: Vec<f64>,
    pub value: Vec<f64>,
    pub pressure: Vec<f64>,
}

/// Every sample of a line-probe CSV, in time order: coordinate along `axis`, velocity
/// component `component` and pressure. A row too short for those columns, or a cell of them
/// that does not parse as a number, is an error naming the file, the line and the column (the
/// `NaN` written for a probe point in air parses, as NaN).
pub fn read_line_samples(path: &Path, axis: usize, component: usize) -> Result<Vec<(f64, Line)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let what = path.display().to_string();
    let (header, records) = csv_records(&text, &what, false)?;
    let names = ["time", ["x", "y", "z"][axis], ["u", "v", "w"][component], "p"];
    let mut index = [0; 4];
    for (slot, name) in index.iter_mut().zip(names) {
        *slot = header.iter().position(|h| h == name).with_context(|| format!("{what}: no column {name}"))?;
    }
    let needed = index.iter().max().map_or(0, |i| i + 1);
    let mut samples: Vec<(f64, Line)> = Vec::new();
    for (line, row) in records {
        if row.len() < needed {
            bail!(
                "{what}: line {line} has {} cells, the header {} (the columns read need {needed})",
                row.len(),
                header.len()
            );
        }
        let mut cells = [0.0; 4];
        for ((cell, &i), name) in cells.iter_mut().zip(&index).zip(names) {
            *cell = number(&row[i], &what, line, name)?;
        }
        let [time, coordinate, value, pressure] = cells;
        if samples.last().map(|s| s.0) != Some(time) {
            samples.push((time, Line { coordinate: vec![], value: vec![], pressure: vec![] }));
        }
        let line = &mut samples.last_mut().expect("pushed above").1;
        line.coordinate.push(coordinate);
        line.value.push(value);
        line.pressure.push(pressure);
    }
    Ok(samples)
}

/// A CSV file's header and rows, as text.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvText {
    pub headers: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl CsvText {
    /// The index of the column `name`, if the file has it.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }
}

/// Parses CSV text as `exisph_analysis::table::Table::to_csv` writes it (RFC 4180: fields
/// with commas, quotes or line breaks quoted, quotes doubled); every row must have as many
/// fields as the header, and the quotes must pair (an unclosed quoted field would run to the
/// end of the text). `what` names the text in errors (the file's path), with the line.
pub fn parse_csv(text: &str, what: &str) -> Result<CsvText> {
    let (headers, records) = csv_records(text, what, false)?;
    if text.matches('"').count() % 2 == 1 {
        let start = records.last().map_or(1, |(line, _)| *line);
        bail!("{what}: a quoted field opened on line {start} is not closed");
    }
    let mut rows = Vec::with_capacity(records.len());
    for (line, record) in records {
        if record.len() != headers.len() {
            bail!("{what}: line {line} has {} fields, the header {}", record.len(), headers.len());
        }
        rows.push(record.iter().map(str::to_string).collect());
    }
    Ok(CsvText { headers, rows })
}

/// Reads a CSV file with [`parse_csv`].
pub fn read_csv(path: &Path) -> Result<CsvText> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    parse_csv(&text, &path.display().to_string())
}

/// `--set KEY=VALUE` and `--unset KEY`: changes made to every scene a hand-written study
/// runs, after the study's own settings (its resolutions, end times, `--quick` reductions),
/// through [`crate::spec::apply_sets`]; the study names its runs or its directory with them
/// ([`SceneSets::label`]), so that they do not overwrite the unchanged study's.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SceneSets {
    /// Change every scene the study runs, after the study's own settings: `KEY=VALUE` with
    /// `KEY` a dotted path as in a spec's `set`, in the scene file's units (`time.end=10` [s],
    /// `time.cfl=0.2`, `kernel=wendland_c2`, `resolution.h_over_dx=1.5`,
    /// `stabilisation.shifting=1.0`, `scheme.jacobi_sweeps=4`); repeat for more.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Remove a key from every scene the study runs, before the `--set`s (a dotted path, e.g.
    /// `stabilisation.xsph_eps` for no XSPH); repeat for more.
    #[arg(long = "unset", value_name = "KEY")]
    pub unset: Vec<String>,
}

impl SceneSets {
    /// Whether there is no change.
    pub fn is_empty(&self) -> bool {
        self.set.is_empty() && self.unset.is_empty()
    }

    /// `scene` with the changes (itself without any); a key the scene cannot take, or a
    /// combination it refuses, is an error naming the option.
    pub fn apply(&self, scene: &Scene) -> Result<Scene> {
        if self.is_empty() {
            return Ok(scene.clone());
        }
        crate::spec::apply_sets(scene, &self.unset, &self.set)
    }

    /// The name suffix of the changes: empty without, else `_no-KEY` for each `--unset` and
    /// `_KEY=VALUE` for each `--set`, in order, safe as a file name
    /// ([`crate::spec::file_safe`]). A `--set` without `=` is an error quoting it.
    pub fn label(&self) -> Result<String> {
        let mut parts: Vec<String> = self.unset.iter().map(|key| format!("no-{}", key.trim())).collect();
        for set in &self.set {
            let (key, value) = crate::spec::parse_set(set)?;
            parts.push(format!("{key}={}", crate::spec::value_text(&value)));
        }
        Ok(parts.iter().map(|p| format!("_{}", crate::spec::file_safe(p))).collect())
    }

    /// The directory of the study `study` under `results`: `<study>` without changes, else
    /// `<study>` followed by [`SceneSets::label`].
    pub fn study_dir(&self, results: &Path, study: &str) -> Result<PathBuf> {
        Ok(results.join(format!("{study}{}", self.label()?)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_written_by_a_table_reads_back_field_for_field() {
        use exisph_analysis::table::{Cell, Table};
        let mut table = Table::new(["name", "value", "note"]);
        table.push_row(vec![Cell::text("a"), Cell::sig(0.125, 3), Cell::text("plain")]).unwrap();
        table.push_row(vec![Cell::text("b, c"), Cell::Empty, Cell::text("said \"no\"\non two lines")]).unwrap();
        let csv = parse_csv(&table.to_csv(), "test").unwrap();
        assert_eq!(csv.headers, ["name", "value", "note"]);
        assert_eq!(csv.rows[0], ["a", "0.125", "plain"]);
        assert_eq!(csv.rows[1], ["b, c", "", "said \"no\"\non two lines"]);
        assert_eq!(csv.column("note"), Some(2));
        let error = parse_csv("a,b\n1,2\n3\n", "t.csv").unwrap_err().to_string();
        assert!(error.contains("t.csv: line 3 has 1 fields, the header 2"), "{error}");
        let open = parse_csv("a,b\n1,2\n\"open,3\n", "t.csv").unwrap_err().to_string();
        assert!(open.contains("t.csv: a quoted field opened on line 3 is not closed"), "{open}");
        assert!(parse_csv("", "t.csv").unwrap_err().to_string().contains("no header"));
        let crlf = parse_csv("a,b\r\n1,\"x\"\"y\"\r\n", "t.csv").unwrap();
        assert_eq!(crlf.rows, vec![vec!["1".to_string(), "x\"y".to_string()]]);
    }

    #[test]
    fn scene_sets_change_the_scene_and_name_it_and_a_bad_key_is_named() {
        let base = scene("cylinder_re40.toml").unwrap();
        let none = SceneSets::default();
        assert_eq!(none.apply(&base).unwrap().time.end, base.time.end);
        assert_eq!(none.label().unwrap(), "");
        assert_eq!(none.study_dir(Path::new("r"), "cylinder").unwrap(), Path::new("r/cylinder"));
        let sets = SceneSets {
            set: vec!["time.end=3.5".into(), "scheme.jacobi_sweeps=4".into(), "kernel=wendland_c2".into()],
            unset: vec!["stabilisation.shifting".into()],
        };
        let changed = sets.apply(&base).unwrap();
        assert_eq!(changed.time.end, 3.5);
        assert!(matches!(
            changed.scheme,
            exisph::config::SchemeSpec::ExplicitIsph(exisph::config::ExplicitIsphConfig { jacobi_sweeps: 4, .. })
        ));
        assert_eq!(changed.kernel, exisph::KernelKind::WendlandC2);
        assert!(base.stabilisation.shifting.is_some() && changed.stabilisation.shifting.is_none());
        let label = "_no-stabilisation.shifting_time.end=3.5_scheme.jacobi_sweeps=4_kernel=wendland_c2";
        assert_eq!(sets.label().unwrap(), label);
        assert_eq!(sets.study_dir(Path::new("r"), "cavity").unwrap(), Path::new("r").join(format!("cavity{label}")));
        let table = SceneSets { set: vec!["scheme.solver={ kind = \"bicgstab\" }".into()], unset: vec![] };
        assert_eq!(table.label().unwrap(), "_scheme.solver=bicgstab");
        let typo = SceneSets { set: vec!["time.ned=3".into()], unset: vec![] };
        let error = typo.apply(&base).unwrap_err().to_string();
        assert!(error.contains("time.ned"), "{error}");
        let bare = SceneSets { set: vec!["time.end".into()], unset: vec![] };
        assert!(bare.label().unwrap_err().to_string().contains("KEY=VALUE"));
    }

    #[test]
    fn the_revision_is_the_builds_a_full_sha_with_its_dirt() {
        // Built from a git checkout (as CI and the README's commands are), the revision is the
        // build's: 40 hex digits, then `-dirty` if tracked files had changes.
        let Some(built) = option_env!("EXISPH_BUILD_REVISION") else { return };
        let revision = git_revision().unwrap();
        assert_eq!(revision, built);
        let sha = revision.strip_suffix("-dirty").unwrap_or(&revision);
        assert!(sha.len() == 40 && sha.chars().all(|c| c.is_ascii_hexdigit()), "{revision}");
    }

    #[test]
    fn a_short_or_unreadable_line_probe_row_is_an_error_naming_the_file_line_and_column() {
        let path = std::env::temp_dir().join(format!("exisph-short-row-{}.csv", std::process::id()));
        let read = |text: &str| {
            std::fs::write(&path, text).unwrap();
            read_line_samples(&path, 1, 0).map_err(|e| e.to_string())
        };
        let samples = read("time,y,u,v,p\n0,0,1,0,5\n0,0.5,2,0,6\n1,0,3,0,7\n").unwrap();
        assert_eq!(samples.len(), 2, "two times");
        assert_eq!((samples[0].1.coordinate.clone(), samples[0].1.value.clone()), (vec![0.0, 0.5], vec![1.0, 2.0]));
        assert_eq!((samples[1].0, samples[1].1.pressure.clone()), (1.0, vec![7.0]));
        let short = read("time,y,u,v,p\n0,0,1,0,5\n0,0.5,1\n").unwrap_err();
        assert!(short.contains(&format!("{}: line 3 has 3 cells", path.display())), "{short}");
        let unreadable = read("time,y,u,v,p\n0,0,1,0,5\n0,0.5,fast,0,5\n").unwrap_err();
        assert!(unreadable.contains(&format!("{}: line 3, column u: \"fast\"", path.display())), "{unreadable}");
        let air = read("time,y,u,v,p\n0,0,NaN,NaN,NaN\n").unwrap();
        assert!(air[0].1.value[0].is_nan(), "a probe point in air reads as NaN, as written");
        let unused = read("time,y,u,v,p\n0,0,1,?,5\n").unwrap();
        assert_eq!(unused[0].1.value, vec![1.0], "a column not read is not parsed");
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_run_summary_reads_back_as_its_figures_with_an_infinite_veto_and_no_steps() {
        use exisph::config::FreeSurfaceDetector;
        use exisph::output::summary::{RunStatus, RunSummary, StageTiming};
        let mut scene = scene("dam_break_2d.toml").unwrap();
        scene.free_surface.as_mut().unwrap().detector =
            FreeSurfaceDetector::Marrone { isolated_below: 0.2, interior_above: 0.75, compressed_above: f64::INFINITY };
        let mut summary = RunSummary::new(scene);
        summary.particles = 7200;
        summary.wall_seconds = 2.5;
        summary.stages = StageTiming::from_totals([("free_surface", 1.0, 3), ("pressure_poisson", 3.0, 3)]);
        summary.fail("step 0: blow-up");
        let dir = std::env::temp_dir().join(format!("exisph-summary-figures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        summary.write_json(&dir.join("summary.json")).unwrap();
        let figures = SummaryFigures::read(&dir).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(figures.status, RunStatus::Failed);
        assert_eq!(figures.failure.as_deref(), Some("step 0: blow-up"));
        assert_eq!((figures.particles, figures.steps, figures.wall_seconds), (7200, 0, 2.5));
        assert_eq!(figures.mean_dt, None, "no step: the mean time step is NaN, written as null");
        assert_eq!(figures.share(exisph::stages::Stage::FreeSurface), Some(0.25));
        assert_eq!(figures.share(exisph::stages::Stage::Viscosity), None);
    }

    #[test]
    fn every_table_of_studies_reference_is_compiled_in() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|name| name.ends_with(".csv"))
            .collect();
        on_disk.sort();
        let compiled: Vec<&str> = REFERENCE_TABLES.iter().map(|(name, _)| *name).collect();
        assert_eq!(on_disk, compiled, "every CSV of {} in REFERENCE_TABLES, by name", dir.display());
        for (name, text) in REFERENCE_TABLES {
            let (header, rows) = csv_records(text, name, true).unwrap();
            assert!(header.len() >= 2 && rows.len() >= 9, "{name}: {} columns, {} rows", header.len(), rows.len());
            assert!(
                rows.iter().all(|(_, row)| row.len() == header.len()),
                "{name}: every row is as wide as the header"
            );
        }
        let error = read_reference("ghia1982.csv", &["y"]).unwrap_err().to_string();
        assert!(
            error.contains("studies/reference/ghia1982.csv") && error.contains("ghia1982_u_centerline.csv"),
            "{error}"
        );
    }

    #[test]
    fn the_root_option_comes_first_and_a_missing_file_names_its_path() {
        let chosen = Root::find(Some(PathBuf::from("/elsewhere")));
        assert_eq!((chosen.path.as_path(), chosen.chosen_by.as_str()), (Path::new("/elsewhere"), "--root"));
        let error = repository_file("studies/scenes/no_such_scene.toml").unwrap_err().to_string();
        let tried = repository_root().join("studies/scenes/no_such_scene.toml");
        assert!(error.starts_with(&format!("{} does not exist", tried.display())), "{error}");
        assert!(error.contains("EXISPH_ROOT"), "{error}");
    }

    #[test]
    fn reference_tables_read_as_numbers_and_as_text() {
        let ghia = read_reference("ghia1982_u_centerline.csv", &["y", "u_Re100"]).unwrap();
        assert_eq!(ghia[0].len(), 17);
        assert_eq!((ghia[0][0], ghia[0][16]), (0.0, 1.0));
        assert_eq!(ghia[1][16], 1.0, "the lid");
        let rows = read_reference_text("dambreak2d_buchner2002_pressure.csv", &["source", "sensor"]).unwrap();
        assert!(rows.iter().any(|r| r[0] == "Buchner2002_Trixi" && r[1] == "P2"));
        assert!(read_reference("dambreak2d_buchner2002_pressure.csv", &["source"]).is_err(), "text is not a number");
        assert!(read_reference("ghia1982_u_centerline.csv", &["no_such_column"]).is_err());
        let text = read_reference("dambreak2d_buchner2002_pressure.csv", &["source"]).unwrap_err().to_string();
        assert!(
            text.contains("studies/reference/dambreak2d_buchner2002_pressure.csv: line ")
                && text.contains("column source"),
            "{text}"
        );
    }
}
