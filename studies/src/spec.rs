//! Study specs: a study as a TOML file in `studies/specs/<name>.toml`.
//!
//! A spec names one or more sweeps; each sweep takes a base scene, sets fixed scene keys, and
//! sweeps others by their dotted key path (`time.cfl`, `kernel`, `stabilisation.xsph_eps`,
//! `resolution.dx`, `fluid.blocks[0].max[0]`). Axes combine by cartesian product; an axis
//! with several keys (`zip`) steps them together. Every case is resolved by editing the base
//! scene's TOML at the key paths and parsing the result with the strict scene parser, so a
//! key the scene does not have is an error naming the key, found before anything runs.
//!
//! ```toml
//! name = "cfl-sweep"
//! description = "CFL from 0.05 up to where the run fails"
//!
//! [[sweep]]
//! name = "cavity"
//! scene = "../scenes/cavity_re100.toml"   # relative to the spec file
//! set = { "time.end" = 10.0, "resolution.dx" = 0.02 }
//! until_failure = true                     # one axis: stop at its first failing value
//! axes = [{ key = "time.cfl", values = [0.05, 0.1, 0.2] }]
//! metrics = [{ kind = "ghia_rms", reynolds = 100, component = "u" }]
//! quick = { set = { "time.end" = 2.0 }, axes = [{ key = "time.cfl", values = [0.1, 0.5] }] }
//!
//! [[plot]]
//! kind = "line"
//! name = "error_vs_cfl"
//! x = "time.cfl"
//! y = "ghia_rms_u"
//! ```

use crate::metrics::Metric;
use anyhow::Context;
use exisph::config::Scene;
use serde::Deserialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a spec was rejected.
#[derive(Debug, Error)]
pub enum SpecError {
    #[error("cannot read {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("malformed study spec {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("study spec {path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error("sweep `{sweep}`: scene key `{key}` = {value}: {message}")]
    Key { sweep: String, key: String, value: String, message: String },
    #[error("sweep `{sweep}`: the case {keys}: {message}")]
    Case { sweep: String, keys: String, message: String },
}

/// A whole study spec, as read from TOML.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// The study's name (its directory under the results).
    pub name: String,
    /// One line on what the study measures.
    pub description: String,
    #[serde(rename = "sweep")]
    pub sweeps: Vec<Sweep>,
    /// Plots drawn from the results table.
    #[serde(default, rename = "plot")]
    pub plots: Vec<PlotSpec>,
    /// Convergence-order fits (`orders.csv`, `orders.md`).
    #[serde(default, rename = "order")]
    pub orders: Vec<FitSpec>,
    /// Richardson extrapolation and GCI on the three finest levels (`richardson.csv`, `.md`).
    #[serde(default)]
    pub richardson: Vec<FitSpec>,
}

/// One base scene and the keys swept on it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// The sweep's name (a column of the table and a directory of the results).
    pub name: String,
    /// The base scene, relative to the spec file.
    pub scene: PathBuf,
    /// Scene keys set for every case, by dotted path.
    #[serde(default)]
    pub set: toml::Table,
    /// Scene keys removed from the base scene for every case (each must be in it).
    #[serde(default)]
    pub unset: Vec<String>,
    /// The swept keys, combined by cartesian product.
    #[serde(default)]
    pub axes: Vec<Axis>,
    /// What is measured on each case (status, wall time, steps … always are).
    #[serde(default)]
    pub metrics: Vec<Metric>,
    /// With one axis: once a case fails, the later values of the axis are not run.
    #[serde(default)]
    pub until_failure: bool,
    /// The reduced version run by `--quick`.
    #[serde(default)]
    pub quick: Option<Quick>,
}

/// How `--quick` reduces a sweep.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quick {
    /// Keys set on top of the sweep's `set`.
    #[serde(default)]
    pub set: toml::Table,
    /// Axes replacing the sweep's (when given).
    #[serde(default)]
    pub axes: Option<Vec<Axis>>,
    /// Whether the quick study runs this sweep at all.
    #[serde(default = "yes")]
    pub include: bool,
}

fn yes() -> bool {
    true
}

/// One swept key (`key` with scalar `values`) or several keys stepped together (`zip` with
/// one array of as many entries per value).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    #[serde(default)]
    pub key: Option<String>,
    #[serde(default)]
    pub zip: Option<Vec<String>>,
    pub values: Vec<toml::Value>,
    /// With `key`: the value that stands for the key left out of the scene (an optional
    /// effect switched off, e.g. `absent = 0.0` for `stabilisation.xsph_eps`); the case keeps
    /// the value in its name and its table row.
    #[serde(default)]
    pub absent: Option<toml::Value>,
}

/// A plot of two columns of the results table, one series per group.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlotSpec {
    /// Lines of `y` against `x` (sorted by `x`), one per group of `by`.
    Line {
        #[serde(flatten)]
        axes: PlotAxes,
        #[serde(default)]
        log_y: bool,
        #[serde(default)]
        log_x: bool,
    },
    /// Log–log `y` against `x` with a fitted power law per group.
    Convergence {
        #[serde(flatten)]
        axes: PlotAxes,
    },
    /// Points of `y` against `x`, one marker shape per group (and the Pareto front of each
    /// group drawn as a line: `pareto = true`, smaller is better on both axes).
    Scatter {
        #[serde(flatten)]
        axes: PlotAxes,
        #[serde(default)]
        pareto: bool,
        #[serde(default)]
        log_y: bool,
        #[serde(default)]
        log_x: bool,
    },
}

/// What every plot names: its file, title, columns, labels and grouping.
#[derive(Debug, Clone, Deserialize)]
pub struct PlotAxes {
    /// File name (without extension) under `plots/`.
    pub name: String,
    pub title: String,
    /// Column on the x axis (a swept key or a measured column).
    pub x: String,
    /// Column on the y axis.
    pub y: String,
    #[serde(default)]
    pub x_label: Option<String>,
    #[serde(default)]
    pub y_label: Option<String>,
    /// Columns whose values split the cases into series (default: the sweep).
    #[serde(default = "by_sweep")]
    pub by: Vec<String>,
    /// Only these sweeps (default: all).
    #[serde(default)]
    pub sweeps: Vec<String>,
}

impl PlotSpec {
    /// The columns, labels and grouping of the plot.
    pub fn axes(&self) -> &PlotAxes {
        match self {
            PlotSpec::Line { axes, .. } | PlotSpec::Convergence { axes } | PlotSpec::Scatter { axes, .. } => axes,
        }
    }
}

fn by_sweep() -> Vec<String> {
    vec!["sweep".into()]
}

/// A fit of column `y` against column `x` for each group of `by`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSpec {
    pub x: String,
    pub y: String,
    #[serde(default = "by_sweep")]
    pub by: Vec<String>,
    /// The order the discretisation should show (Richardson tables only): a sequence whose
    /// observed order is outside `[q/2, 2q]` is reported as not in the asymptotic range, not as
    /// clean (three values that reach a plateau give any large order).
    #[serde(default)]
    pub expected_order: Option<f64>,
}

/// One case of a study: a sweep's scene with one value of each axis.
#[derive(Debug, Clone)]
pub struct Case {
    /// The sweep it belongs to.
    pub sweep: String,
    /// Its position in the sweep (axis values in order).
    pub index: usize,
    /// The swept keys and their values, in axis order.
    pub parameters: Vec<(String, toml::Value)>,
    /// The resolved scene.
    pub scene: Scene,
    /// What is measured on it.
    pub metrics: Vec<Metric>,
    /// Whether a failure stops the later cases of its sweep.
    pub until_failure: bool,
}

/// A key to set, or to leave out of the scene.
#[derive(Debug, Clone)]
struct Edit {
    key: String,
    value: toml::Value,
    remove: bool,
}

impl Case {
    /// The directory name of the case, from its parameters: `key=value` joined by `_`
    /// (`time.cfl=0.1_resolution.dx=0.01`), `base` for a sweep without axes.
    pub fn name(&self) -> String {
        case_name(&self.parameters)
    }

    /// The case's directory under the study's results.
    pub fn dir(&self, study_dir: &Path) -> PathBuf {
        study_dir.join(&self.sweep).join(self.name())
    }
}

/// `key=value` pairs joined by `_`, each value written without spaces and every character
/// outside `[A-Za-z0-9.,=+-]` replaced by `-` (stable and safe on any filesystem).
pub fn case_name(parameters: &[(String, toml::Value)]) -> String {
    if parameters.is_empty() {
        return "base".into();
    }
    let raw: Vec<String> = parameters.iter().map(|(k, v)| format!("{k}={}", value_text(v))).collect();
    file_safe(&raw.join("_"))
}

/// `text` with every character outside `[A-Za-z0-9.,=+_-]` replaced by `-` (a file name safe
/// on any filesystem).
pub fn file_safe(text: &str) -> String {
    text.chars().map(|c| if c.is_ascii_alphanumeric() || ".,=+-_".contains(c) { c } else { '-' }).collect()
}

/// A TOML value as short text: numbers in their shortest form, strings bare, arrays and
/// tables (`key-value`, a `kind` first and bare) joined by `,`.
pub fn value_text(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => d.to_string(),
        toml::Value::Array(a) => a.iter().map(value_text).collect::<Vec<_>>().join(","),
        toml::Value::Table(t) => {
            // A tagged table (`{ kind = "wcsph", density_diffusion = 0.1 }`) leads with its kind.
            let kind = t.get("kind").map(value_text);
            let rest = t.iter().filter(|(k, _)| *k != "kind").map(|(k, v)| format!("{k}-{}", value_text(v)));
            kind.into_iter().chain(rest).collect::<Vec<_>>().join(",")
        }
    }
}

/// One segment of a key path: a table key, optionally followed by array indices.
fn segments(path: &str) -> Result<Vec<(String, Vec<usize>)>, String> {
    if path.is_empty() {
        return Err("empty key path".into());
    }
    path.split('.')
        .map(|part| {
            let (name, rest) = part.split_at(part.find('[').unwrap_or(part.len()));
            if name.is_empty() {
                return Err(format!("empty segment in `{path}`"));
            }
            let mut indices = Vec::new();
            let mut rest = rest;
            while let Some(stripped) = rest.strip_prefix('[') {
                let close = stripped.find(']').ok_or_else(|| format!("unclosed `[` in `{path}`"))?;
                indices.push(stripped[..close].parse().map_err(|_| format!("bad index in `{path}`"))?);
                rest = &stripped[close + 1..];
            }
            if !rest.is_empty() {
                return Err(format!("unexpected `{rest}` in `{path}`"));
            }
            Ok((name.to_string(), indices))
        })
        .collect()
}

/// Sets `value` at the dotted `path` of `table`, creating missing tables on the way. An
/// index past the end of an array, or a path through a value that is not a table or an
/// array, is an error.
pub fn set_path(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let segments = segments(path)?;
    let mut current = table;
    for (n, (name, indices)) in segments.iter().enumerate() {
        let last = n + 1 == segments.len();
        if last && indices.is_empty() {
            current.insert(name.clone(), value);
            return Ok(());
        }
        let mut slot = current.entry(name.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        for (k, &index) in indices.iter().enumerate() {
            let array = slot.as_array_mut().ok_or_else(|| format!("`{name}` is not an array"))?;
            let length = array.len();
            slot = array.get_mut(index).ok_or_else(|| format!("`{name}[{index}]`: the array has {length} entries"))?;
            if last && k + 1 == indices.len() {
                *slot = value;
                return Ok(());
            }
        }
        current = slot.as_table_mut().ok_or_else(|| format!("`{name}` is not a table"))?;
    }
    unreachable!("the last segment returns")
}

/// One `--set KEY=VALUE`: the trimmed key and the value, a TOML value (`0.01`, `[1.0, 0.0]`,
/// `{ kind = "bicgstab" }`) or else a bare word taken as a string (`fixed`). Text without `=`
/// is an error quoting it.
pub fn parse_set(set: &str) -> anyhow::Result<(String, toml::Value)> {
    let (key, text) = set
        .split_once('=')
        .ok_or_else(|| anyhow::anyhow!("--set `{set}`: expected KEY=VALUE, e.g. resolution.dx=0.01"))?;
    let (key, text) = (key.trim(), text.trim());
    let value = match toml::from_str::<toml::Table>(&format!("value = {text}")) {
        Ok(mut parsed) => parsed.remove("value").unwrap_or(toml::Value::String(text.into())),
        Err(_) => toml::Value::String(text.into()),
    };
    Ok((key.to_string(), value))
}

/// `scene` without each dotted key of `unsets` (as a spec's `unset`, e.g. `free_surface`) and
/// with each `KEY=VALUE` of `sets` made, in order, through the strict scene parser: `KEY` a
/// dotted path as in a spec's `set` (`resolution.dx`, `walls.x_min.condition`,
/// `bodies[0].radius`), `VALUE` a TOML value (`0.01`, `[1.0, 0.0]`, `{ kind = "bicgstab" }`) or
/// a bare word taken as a string (`fixed`). An error names the key.
pub fn apply_sets(scene: &Scene, unsets: &[String], sets: &[String]) -> anyhow::Result<Scene> {
    let toml::Value::Table(mut table) = toml::Value::try_from(scene)? else {
        anyhow::bail!("the scene does not serialise to a table");
    };
    for key in unsets {
        remove_path(&mut table, key).map_err(|m| anyhow::anyhow!("--unset `{key}`: {m}"))?;
    }
    for set in sets {
        let (key, value) = parse_set(set)?;
        set_path(&mut table, &key, value).map_err(|m| anyhow::anyhow!("--set `{key}`: {m}"))?;
        // A key the scene cannot hold is this set's error; a combination is judged at the end.
        if let Err(e @ exisph::config::SceneError::Parse { .. }) = Scene::from_toml(&toml::to_string(&table)?) {
            anyhow::bail!("--set `{}`: {e}", set.trim());
        }
    }
    let changes: Vec<String> =
        unsets.iter().map(|k| format!("--unset {k}")).chain(sets.iter().map(|s| format!("--set {s}"))).collect();
    Scene::from_toml(&toml::to_string(&table)?).with_context(|| format!("the scene with {}", changes.join(", ")))
}

impl StudySpec {
    /// Reads and parses a spec file (its cases are resolved by [`StudySpec::cases`]).
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|source| SpecError::Io { path: path.into(), source })?;
        toml::from_str(&text).map_err(|e| SpecError::Parse { path: path.into(), message: e.to_string() })
    }

    /// Every case of the study (the quick version with `quick`), each scene resolved and
    /// validated, with the plots' and fits' columns checked against the table's. `path` is
    /// the spec file (scene paths are relative to its directory).
    pub fn cases(&self, path: &Path, quick: bool) -> Result<Vec<Case>, SpecError> {
        let invalid = |message: String| SpecError::Invalid { path: path.into(), message };
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut names = BTreeSet::new();
        let mut cases = Vec::new();
        for sweep in &self.sweeps {
            if !names.insert(&sweep.name) {
                return Err(invalid(format!("two sweeps are named `{}`", sweep.name)));
            }
            if quick && sweep.quick.as_ref().is_some_and(|q| !q.include) {
                continue;
            }
            let scene_path = dir.join(&sweep.scene);
            let text = std::fs::read_to_string(&scene_path)
                .map_err(|source| SpecError::Io { path: scene_path.clone(), source })?;
            let base: toml::Table = toml::from_str(&text)
                .map_err(|e| SpecError::Parse { path: scene_path.clone(), message: format!("scene: {e}") })?;
            let mut set: Vec<(String, toml::Value)> = sweep.set.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
            let mut axes = &sweep.axes;
            if let (true, Some(q)) = (quick, &sweep.quick) {
                set.extend(q.set.iter().map(|(k, v)| (k.clone(), v.clone())));
                if let Some(a) = &q.axes {
                    axes = a;
                }
            }
            if sweep.until_failure && axes.len() != 1 {
                return Err(invalid(format!("sweep `{}`: until_failure needs exactly one axis", sweep.name)));
            }
            let mut base = base;
            for key in &sweep.unset {
                remove_path(&mut base, key).map_err(|message| SpecError::Key {
                    sweep: sweep.name.clone(),
                    key: key.clone(),
                    value: "(unset)".into(),
                    message,
                })?;
            }
            let axes: Vec<Vec<Vec<Edit>>> = axes
                .iter()
                .map(|a| expand_axis(a).map_err(|m| invalid(format!("sweep `{}`: {m}", sweep.name))))
                .collect::<Result<_, _>>()?;
            let set: Vec<Edit> = set.into_iter().map(|(key, value)| Edit { key, value, remove: false }).collect();
            for (index, edits) in product(&axes).into_iter().enumerate() {
                let all: Vec<Edit> = set.iter().cloned().chain(edits.iter().cloned()).collect();
                // When the case is rejected, a key the scene cannot hold on its own (an unknown
                // key, a value of the wrong type) is named as the cause.
                let scene = resolve(&sweep.name, &base, &all).map_err(|combined| {
                    all.iter().find_map(|edit| structural(&sweep.name, &base, edit)).unwrap_or(combined)
                })?;
                let parameters = edits.into_iter().map(|e| (e.key, e.value)).collect();
                for metric in &sweep.metrics {
                    metric.check(&scene).map_err(|m| invalid(format!("sweep `{}`: metric: {m}", sweep.name)))?;
                }
                cases.push(Case {
                    sweep: sweep.name.clone(),
                    index,
                    parameters,
                    scene,
                    metrics: sweep.metrics.clone(),
                    until_failure: sweep.until_failure,
                });
            }
        }
        let mut dirs = BTreeSet::new();
        for case in &cases {
            if !dirs.insert((case.sweep.clone(), case.name())) {
                return Err(invalid(format!("sweep `{}`: two cases are named `{}`", case.sweep, case.name())));
            }
        }
        // Plots and fits are checked against the full study's columns (a quick study may
        // leave out the sweeps that fill some of them; those are then not drawn).
        let full;
        let all_cases = if quick {
            full = self.cases(path, false)?;
            &full
        } else {
            &cases
        };
        let columns = crate::sweep::columns(all_cases);
        let known = |c: &String| columns.contains(c);
        for plot in &self.plots {
            let a = plot.axes();
            if let Some(c) = [&a.x, &a.y].into_iter().chain(&a.by).find(|c| !known(c)) {
                return Err(invalid(format!("plot `{}`: no column `{c}` (columns: {})", a.name, columns.join(", "))));
            }
        }
        for fit in self.orders.iter().chain(&self.richardson) {
            if let Some(c) = [&fit.x, &fit.y].into_iter().chain(&fit.by).find(|c| !known(c)) {
                return Err(invalid(format!("fit of `{}`: no column `{c}` (columns: {})", fit.y, columns.join(", "))));
            }
        }
        if let Some(fit) = self.orders.iter().find(|f| f.expected_order.is_some()) {
            return Err(invalid(format!("order fit of `{}`: `expected_order` belongs to [[richardson]] only", fit.y)));
        }
        if let Some((fit, q)) = self
            .richardson
            .iter()
            .find_map(|f| f.expected_order.filter(|q| !(q.is_finite() && *q > 0.0)).map(|q| (f, q)))
        {
            return Err(invalid(format!("richardson of `{}`: `expected_order` must be positive, got {q}", fit.y)));
        }
        Ok(cases)
    }
}

/// The edits of one axis, one list per value.
fn expand_axis(axis: &Axis) -> Result<Vec<Vec<Edit>>, String> {
    if axis.values.is_empty() {
        return Err("an axis has no values".into());
    }
    let edit = |key: &String, value: &toml::Value| Edit {
        key: key.clone(),
        value: value.clone(),
        remove: axis.absent.as_ref() == Some(value),
    };
    match (&axis.key, &axis.zip) {
        (Some(key), None) => Ok(axis.values.iter().map(|v| vec![edit(key, v)]).collect()),
        (None, Some(_)) if axis.absent.is_some() => Err("`absent` is for a single-key axis".into()),
        (None, Some(keys)) if !keys.is_empty() => axis
            .values
            .iter()
            .map(|v| match v.as_array() {
                Some(items) if items.len() == keys.len() => {
                    Ok(keys.iter().zip(items).map(|(k, v)| edit(k, v)).collect())
                }
                _ => Err(format!("each value of the zipped axis {keys:?} must be an array of {} entries", keys.len())),
            })
            .collect(),
        _ => Err("an axis needs either `key` or a non-empty `zip`".into()),
    }
}

/// The cartesian product of the axes (the last axis varying fastest).
fn product(axes: &[Vec<Vec<Edit>>]) -> Vec<Vec<Edit>> {
    axes.iter().fold(vec![Vec::new()], |acc, axis| {
        acc.iter()
            .flat_map(|prefix| {
                axis.iter().map(move |values| prefix.iter().cloned().chain(values.iter().cloned()).collect())
            })
            .collect()
    })
}

/// Removes the dotted `path` from `table`; an error when it is not there.
pub fn remove_path(table: &mut toml::Table, path: &str) -> Result<(), String> {
    let (parent, last) = match path.rsplit_once('.') {
        Some((parent, last)) => (Some(parent), last),
        None => (None, path),
    };
    let mut current = table;
    if let Some(parent) = parent {
        for name in parent.split('.') {
            current = current
                .get_mut(name)
                .and_then(toml::Value::as_table_mut)
                .ok_or_else(|| format!("`{path}` is not in the base scene"))?;
        }
    }
    current.remove(last).map(|_| ()).ok_or_else(|| format!("`{path}` is not in the base scene"))
}

/// The error of `edit` made alone on `base`, if the scene cannot hold it whatever the other
/// keys (a path through a value that is not a table, an unknown key, a wrong type).
fn structural(sweep: &str, base: &toml::Table, edit: &Edit) -> Option<SpecError> {
    let mut table = base.clone();
    let error = |message: String| SpecError::Key {
        sweep: sweep.into(),
        key: edit.key.clone(),
        value: edit.value.to_string(),
        message,
    };
    if edit.remove {
        return None;
    }
    if let Err(message) = set_path(&mut table, &edit.key, edit.value.clone()) {
        return Some(error(message));
    }
    match toml::to_string(&table).map(|text| Scene::from_toml(&text)) {
        Err(e) => Some(error(e.to_string())),
        Ok(Err(e @ exisph::config::SceneError::Parse { .. })) => Some(error(e.to_string())),
        Ok(_) => None,
    }
}

/// The scene `base` with `edits` made, through the strict scene parser (a key to leave out
/// that the base does not have is already absent).
fn resolve(sweep: &str, base: &toml::Table, edits: &[Edit]) -> Result<Scene, SpecError> {
    let error = |edit: &Edit, message: String| SpecError::Key {
        sweep: sweep.into(),
        key: edit.key.clone(),
        value: if edit.remove { "(absent)".into() } else { edit.value.to_string() },
        message,
    };
    let mut table = base.clone();
    for edit in edits {
        if edit.remove {
            remove_path(&mut table, &edit.key).ok();
        } else {
            set_path(&mut table, &edit.key, edit.value.clone()).map_err(|m| error(edit, m))?;
        }
    }
    let text = toml::to_string(&table).map_err(|e| error(&edits[0], e.to_string()))?;
    Scene::from_toml(&text).map_err(|e| match edits {
        [edit] => error(edit, e.to_string()),
        _ => {
            let keys: Vec<String> = edits.iter().map(|e| format!("{} = {}", e.key, value_text(&e.value))).collect();
            SpecError::Case { sweep: sweep.into(), keys: keys.join(", "), message: e.to_string() }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_line_sets_change_the_scene_by_dotted_path_and_name_a_bad_key() {
        let base =
            Scene::from_file(&crate::common::repository_root().join("studies/scenes/dam_break_2d.toml")).unwrap();
        let sets = [
            "resolution.dx=0.02",
            "walls.ghosts=fixed",
            "scheme = { kind = \"explicit_isph\", jacobi_sweeps = 2 }",
            "time.end=0.5",
        ];
        let scene = apply_sets(&base, &[], &sets.map(String::from)).unwrap();
        assert_eq!(scene.resolution.dx, 0.02);
        assert_eq!(scene.walls.ghosts, exisph::config::WallGhosts::Fixed);
        assert!(matches!(
            scene.scheme,
            exisph::config::SchemeSpec::ExplicitIsph(exisph::config::ExplicitIsphConfig { jacobi_sweeps: 2, .. })
        ));
        assert_eq!(scene.time.end, 0.5);
        let unknown = apply_sets(&base, &[], &["resolution.dz=0.02".into()]).unwrap_err().to_string();
        assert!(unknown.contains("resolution.dz"), "{unknown}");
        let wrong = apply_sets(&base, &[], &["resolution.dx=fine".into()]).unwrap_err().to_string();
        assert!(wrong.contains("resolution.dx"), "{wrong}");
        assert!(apply_sets(&base, &[], &["resolution.dx".into()]).unwrap_err().to_string().contains("KEY=VALUE"));
        // A combination the scene refuses (δ-SPH with a free-surface detector) is judged last.
        let wcsph = ["scheme = { kind = \"wcsph\" }".to_string()];
        let refused = apply_sets(&base, &[], &wcsph).unwrap_err();
        assert!(format!("{refused:#}").contains("free_surface"), "{refused:#}");
        // Without the detector it is a δ-SPH-ready scene; a key that is not there is named.
        let delta = apply_sets(&base, &["free_surface".into()], &wcsph).unwrap();
        assert!(delta.free_surface.is_none() && matches!(delta.scheme, exisph::config::SchemeSpec::Wcsph(_)));
        let absent = apply_sets(&base, &["damping_zone".into()], &[]).unwrap_err().to_string();
        assert!(absent.contains("--unset `damping_zone`"), "{absent}");
    }

    #[test]
    fn case_names_are_stable_and_filesystem_safe() {
        let p = |k: &str, v: toml::Value| (k.to_string(), v);
        assert_eq!(
            case_name(&[p("time.cfl", toml::Value::Float(0.1)), p("resolution.dx", toml::Value::Float(0.01))]),
            "time.cfl=0.1_resolution.dx=0.01"
        );
        assert_eq!(case_name(&[p("time.cfl", toml::Value::Float(1.0))]), "time.cfl=1");
        assert_eq!(case_name(&[p("kernel", toml::Value::String("wendland_c2".into()))]), "kernel=wendland_c2");
        assert_eq!(case_name(&[p("name", toml::Value::String("a b/c".into()))]), "name=a-b-c");
        assert_eq!(case_name(&[]), "base");
        let scheme: toml::Value = toml::from_str::<toml::Table>("s = { kind = \"wcsph\", density_diffusion = 0.1 }")
            .unwrap()
            .remove("s")
            .unwrap();
        assert_eq!(case_name(&[p("scheme", scheme)]), "scheme=wcsph,density_diffusion-0.1");
    }

    #[test]
    fn every_spec_of_the_repository_resolves_full_and_quick_and_is_listed() {
        let dir = crate::common::repository_root().join("studies/specs");
        let mut count = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let spec = StudySpec::from_file(&path).unwrap();
            assert_eq!(Some(spec.name.as_str()), path.file_stem().and_then(|s| s.to_str()), "{}", path.display());
            assert!(crate::registry::driver(&spec.name).is_some(), "{} is not in the registry", spec.name);
            for quick in [false, true] {
                let cases = spec.cases(&path, quick).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(!cases.is_empty());
            }
            count += 1;
        }
        assert!(count >= 6, "{count} specs");
    }

    #[test]
    fn an_expected_order_belongs_to_richardson_and_must_be_positive() {
        let path = crate::common::repository_root().join("studies/specs/convergence.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let check = |edited: String| {
            let spec: StudySpec = toml::from_str(&edited).unwrap();
            spec.cases(&path, true).map(|_| ()).map_err(|e| e.to_string())
        };
        assert_eq!(check(text.clone()), Ok(()));
        let on_order = text.replacen("y = \"tg_l2_error\"\n", "y = \"tg_l2_error\"\nexpected_order = 2.0\n", 1);
        assert!(check(on_order).unwrap_err().contains("`expected_order` belongs to [[richardson]] only"));
        let negative = text.replacen("expected_order = 2.0", "expected_order = -1.0", 1);
        assert!(check(negative).unwrap_err().contains("`expected_order` must be positive"));
    }

    #[test]
    fn removed_keys_must_be_in_the_base_scene() {
        let mut t: toml::Table = toml::from_str("[a]\nb = 1\nc = 2\n").unwrap();
        remove_path(&mut t, "a.b").unwrap();
        assert!(t["a"].get("b").is_none() && t["a"].get("c").is_some());
        assert!(remove_path(&mut t, "a.b").unwrap_err().contains("`a.b` is not in the base scene"));
        assert!(remove_path(&mut t, "x.y").is_err());
    }

    #[test]
    fn key_paths_set_nested_tables_and_array_entries() {
        let mut t: toml::Table = toml::from_str("a = 1\n[b]\nc = [[1.0, 2.0]]\n").unwrap();
        set_path(&mut t, "b.c[0][1]", toml::Value::Float(5.0)).unwrap();
        set_path(&mut t, "d.e", toml::Value::Integer(3)).unwrap();
        assert_eq!(t["b"]["c"][0][1].as_float(), Some(5.0));
        assert_eq!(t["d"]["e"].as_integer(), Some(3));
        assert!(set_path(&mut t, "a.x", toml::Value::Integer(1)).unwrap_err().contains("`a` is not a table"));
        assert!(set_path(&mut t, "b.c[3]", toml::Value::Integer(1)).unwrap_err().contains("1 entries"));
        assert!(set_path(&mut t, "b..c", toml::Value::Integer(1)).is_err());
    }
}
