//! Readings and headlines of a study's results, computed from its CSV tables for
//! `study report`. A reading is Markdown sentences, one a line (column and case names as
//! code, table text escaped); a headline ([`Headline`]) is one figure per study judged
//! against its target where the study sets one. Which headline a study has is its registry
//! entry's ([`crate::registry::Driver::headline`]).
//!
//! A study run from a spec is read through the spec's plots: for a line plot, the lowest and
//! the highest plotted y of each series and where they are; for a scatter plot with a Pareto
//! front, which series have points on the front of all its points; for another scatter plot,
//! the cases with the lowest and the highest y; for a convergence plot, the fitted orders of
//! `orders.csv`; then each sweep's failures (the first failing case, and whether every later
//! one failed too). A hand-written study is read by the [`Rule`]s of its registry entry
//! ([`crate::registry::Driver::reading_rules`]). Nothing is written by hand: every number
//! comes from the tables.

use crate::common::CsvText;
use crate::spec::{PlotSpec, StudySpec};
use exisph_analysis::table::Cell;

/// A number to 4 significant figures, without trailing zeros (`0.002`, `1.235e-05`).
fn number(v: f64) -> String {
    let text = Cell::sig(v, 4).display();
    let (mantissa, exponent) = match text.split_once('e') {
        Some((m, e)) => (m.to_string(), format!("e{e}")),
        None => (text, String::new()),
    };
    let mantissa = if mantissa.contains('.') {
        mantissa.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        mantissa
    };
    mantissa + &exponent
}

/// The cell of `row` in column `name` (empty when the table has no such column).
fn cell<'a>(csv: &'a CsvText, row: &'a [String], name: &str) -> &'a str {
    csv.column(name).map(|c| row[c].as_str()).unwrap_or("")
}

/// The cell of `row` in column `name` as a finite number.
fn value(csv: &CsvText, row: &[String], name: &str) -> Option<f64> {
    cell(csv, row, name).parse::<f64>().ok().filter(|v| v.is_finite())
}

/// The swept columns of a spec study's table: those between `sweep` and `status`.
fn parameters(csv: &CsvText) -> Vec<&str> {
    let (Some(first), Some(last)) = (csv.column("sweep"), csv.column("status")) else { return Vec::new() };
    csv.headers.get(first + 1..last).map(|h| h.iter().map(String::as_str).collect()).unwrap_or_default()
}

/// `name` as Markdown code (in as many backticks as it needs).
pub fn code(name: &str) -> String {
    if name.contains('`') {
        format!("`` {name} ``")
    } else {
        format!("`{name}`")
    }
}

/// `text` with Markdown's punctuation escaped, so that it reads as it is.
pub fn plain(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if "\\`*_[]<>#|!~&".contains(c) {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// A table's cell as a reading shows it: a fraction to 4 significant figures (the CSV keeps
/// every digit), an integer or a text as it is (Markdown).
fn shown(text: &str) -> String {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && text.parse::<i64>().is_err() => number(v),
        _ => plain(text),
    }
}

/// `` `k` = v, … `` of the named columns of `row` (Markdown).
fn describe(csv: &CsvText, row: &[String], columns: &[&str]) -> String {
    columns.iter().map(|c| format!("{} = {}", code(c), shown(cell(csv, row, c)))).collect::<Vec<_>>().join(", ")
}

/// `a`, `a and b`, `a, b and c`.
fn and_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

/// `n row` or `n rows`.
fn rows(n: usize) -> String {
    format!("{n} row{}", if n == 1 { "" } else { "s" })
}

/// The reading of a spec study's `table.csv` (and `orders.csv`, when the spec fits orders),
/// in Markdown sentences, one a line: one a plot, then the failures.
pub fn spec_reading(spec: &StudySpec, table: &CsvText, orders: Option<&CsvText>) -> String {
    let mut sentences = Vec::new();
    let completed = |row: &&Vec<String>| cell(table, row, "status") == "completed";
    for plot in &spec.plots {
        let a = plot.axes();
        let rows: Vec<&Vec<String>> = table
            .rows
            .iter()
            .filter(|r| a.sweeps.is_empty() || a.sweeps.iter().any(|s| s == cell(table, r, "sweep")))
            .filter(completed)
            .filter(|r| value(table, r, &a.x).is_some() && value(table, r, &a.y).is_some())
            .collect();
        if rows.is_empty() {
            continue;
        }
        let by: Vec<&str> = a.by.iter().map(String::as_str).collect();
        let group_of = |row: &[String]| by.iter().map(|c| cell(table, row, c)).collect::<Vec<_>>().join(", ");
        let mut groups: Vec<(String, Vec<&Vec<String>>)> = Vec::new();
        for row in rows.iter().copied() {
            let label = group_of(row);
            match groups.iter_mut().find(|g| g.0 == label) {
                Some(g) => g.1.push(row),
                None => groups.push((label, vec![row])),
            }
        }
        // A case is named by its sweep (when the plot shows several) and its swept keys.
        let sweeps: Vec<&str> = rows.iter().map(|r| cell(table, r, "sweep")).collect();
        let several = sweeps.iter().any(|s| *s != sweeps[0]);
        let keys = parameters(table);
        let name = |row: &[String]| {
            // A key another sweep of the table sweeps is empty in this row's cell.
            let set: Vec<&str> = keys.iter().copied().filter(|k| !cell(table, row, k).is_empty()).collect();
            let keys = describe(table, row, &set);
            match (several, keys.is_empty()) {
                (true, true) => format!("sweep {}", code(cell(table, row, "sweep"))),
                (true, false) => format!("sweep {} with {keys}", code(cell(table, row, "sweep"))),
                (false, _) => keys,
            }
        };
        let for_group = |label: &str| if label.is_empty() { String::new() } else { format!("for {}, ", code(label)) };
        let (xs, ys) = (code(&a.x), code(&a.y));
        let y = |row: &&Vec<String>| value(table, row, &a.y).unwrap_or(f64::NAN);
        let x = |row: &&Vec<String>| value(table, row, &a.x).unwrap_or(f64::NAN);
        let text = match plot {
            PlotSpec::Line { .. } => groups
                .iter()
                .map(|(label, group)| {
                    let (low, high) = extremes(group, y).expect("a group has a row");
                    format!(
                        "{}{ys} is lowest ({}) at {xs} = {} and highest ({}) at {xs} = {}",
                        for_group(label),
                        number(y(low)),
                        number(x(low)),
                        number(y(high)),
                        number(x(high))
                    )
                })
                .collect::<Vec<_>>()
                .join("; "),
            PlotSpec::Scatter { pareto: true, .. } => {
                let front: Vec<&&Vec<String>> = rows
                    .iter()
                    .filter(|p| !rows.iter().any(|q| x(q) <= x(p) && y(q) <= y(p) && (x(q) < x(p) || y(q) < y(p))))
                    .collect();
                let on: Vec<String> = groups
                    .iter()
                    .filter_map(|(label, group)| {
                        let n = front.iter().filter(|p| group_of(p) == *label).count();
                        let of = format!("{n} of {}", group.len());
                        (n > 0).then(|| if label.is_empty() { of } else { format!("{} ({of})", code(label)) })
                    })
                    .collect();
                let best = front.iter().min_by(|p, q| y(p).total_cmp(&y(q))).expect("a front has a point");
                format!(
                    "the Pareto front of {xs} and {ys} holds {}; its lowest {ys} is {} ({}, {xs} = {})",
                    on.join(", "),
                    number(y(best)),
                    name(best),
                    number(x(best))
                )
            }
            PlotSpec::Scatter { .. } => {
                let (low, high) = extremes(&rows, y).expect("rows are not empty");
                format!(
                    "{ys} is lowest ({}) for {}, {xs} = {}, and highest ({}) for {}, {xs} = {}",
                    number(y(low)),
                    name(low),
                    number(x(low)),
                    number(y(high)),
                    name(high),
                    number(x(high))
                )
            }
            PlotSpec::Convergence { .. } => match orders {
                Some(orders) => orders
                    .rows
                    .iter()
                    .filter(|r| cell(orders, r, "quantity") == a.y && cell(orders, r, "against") == a.x)
                    .filter_map(|r| {
                        let order = value(orders, r, "order")?;
                        let group = cell(orders, r, "group");
                        let of = if group.is_empty() { String::new() } else { format!(" for {}", code(group)) };
                        Some(format!("the observed order of {ys} is {}{of}", number(order)))
                    })
                    .collect::<Vec<_>>()
                    .join("; "),
                None => String::new(),
            },
        };
        if !text.is_empty() {
            sentences.push(format!("In {}, {text}.", code(&a.name)));
        }
    }
    sentences.push(failures(table));
    sentences.join("\n")
}

/// Each sweep's failed and unrun cases, as sentences one a line: the first failure, and
/// whether every later case of the sweep failed or was not run too.
fn failures(table: &CsvText) -> String {
    let keys = parameters(table);
    let mut sweeps: Vec<&str> = Vec::new();
    for row in &table.rows {
        let sweep = cell(table, row, "sweep");
        if !sweeps.contains(&sweep) {
            sweeps.push(sweep);
        }
    }
    let lines: Vec<String> = sweeps
        .iter()
        .filter_map(|sweep| {
            let rows: Vec<&Vec<String>> = table.rows.iter().filter(|r| cell(table, r, "sweep") == *sweep).collect();
            let status = |r: &&Vec<String>| cell(table, r, "status").to_string();
            let first = rows.iter().position(|r| status(r) == "failed")?;
            let failed = rows.iter().filter(|r| status(r) == "failed").count();
            let not_run = rows.iter().filter(|r| status(r) == "not_run").count();
            let all_after = rows[first..].iter().all(|r| status(r) != "completed");
            let unrun = if not_run > 0 { format!(", {not_run} not run") } else { String::new() };
            Some(format!(
                "Sweep {} {} {} ({failed} of {} failed{unrun}: {}).",
                code(sweep),
                if all_after { "fails from" } else { "first fails at" },
                describe(table, rows[first], &keys),
                rows.len(),
                plain(cell(table, rows[first], "failure"))
            ))
        })
        .collect();
    if lines.is_empty() {
        "Every case completed.".into()
    } else {
        lines.join("\n")
    }
}

/// Which end of a column a reading picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    Lowest,
    Highest,
    /// The value nearest zero (a signed deviation).
    NearestZero,
    /// The value farthest from zero.
    FarthestFromZero,
}

impl Goal {
    /// The score of `v` that the goal minimises.
    fn score(self, v: f64) -> f64 {
        match self {
            Goal::Lowest => v,
            Goal::Highest => -v,
            Goal::NearestZero => v.abs(),
            Goal::FarthestFromZero => -v.abs(),
        }
    }
}

/// How a hand-written study's table is read; a study's rules are in its registry entry
/// ([`crate::registry::DRIVERS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// The row at `goal` of `column` in `file`, per group of the `by` columns, named by its
    /// `label` columns.
    Extreme {
        file: &'static str,
        column: &'static str,
        goal: Goal,
        by: &'static [&'static str],
        label: &'static [&'static str],
    },
    /// How many rows of `file` have each value of `column` (its text before any `:`), with
    /// the rows whose value is one of `named` named by their `label` columns.
    Count { file: &'static str, column: &'static str, named: &'static [&'static str], label: &'static [&'static str] },
}

impl Rule {
    /// The file the rule reads.
    pub fn file(&self) -> &'static str {
        match self {
            Rule::Extreme { file, .. } | Rule::Count { file, .. } => file,
        }
    }

    /// The rule's clause on `csv` (the rule's file) in Markdown, to follow "In `file`, ", or
    /// why there is none.
    pub fn read(&self, csv: &CsvText) -> String {
        match *self {
            Rule::Extreme { column, goal, by, label, .. } => {
                if csv.column(column).is_none() {
                    return format!("there is no column {}", code(column));
                }
                let mut groups: Vec<(String, Vec<&Vec<String>>)> = Vec::new();
                for row in csv.rows.iter().filter(|r| value(csv, r, column).is_some()) {
                    let key = describe(csv, row, by);
                    match groups.iter_mut().find(|g| g.0 == key) {
                        Some(g) => g.1.push(row),
                        None => groups.push((key, vec![row])),
                    }
                }
                if groups.is_empty() {
                    return format!("no row has a value of {}", code(column));
                }
                let score = |row: &&Vec<String>| goal.score(value(csv, row, column).unwrap_or(f64::NAN));
                let what = match goal {
                    Goal::Lowest => "lowest",
                    Goal::Highest => "highest",
                    Goal::NearestZero => "nearest zero",
                    Goal::FarthestFromZero => "farthest from zero",
                };
                groups
                    .iter()
                    .map(|(key, rows_of)| {
                        let best =
                            rows_of.iter().min_by(|p, q| score(p).total_cmp(&score(q))).expect("a group has a row");
                        let at = describe(csv, best, label);
                        let at = if at.is_empty() { String::new() } else { format!(" at {at}") };
                        let prefix = if key.is_empty() { String::new() } else { format!("for {key}, ") };
                        let v = value(csv, best, column).unwrap_or(f64::NAN);
                        format!("{prefix}{} is {what} ({}){at} (of {})", code(column), number(v), rows(rows_of.len()))
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            }
            Rule::Count { column, named, label, .. } => {
                let Some(c) = csv.column(column) else { return format!("there is no column {}", code(column)) };
                let class = |row: &Vec<String>| row[c].split(':').next().unwrap_or("").trim().to_string();
                let mut counts: Vec<(String, usize)> = Vec::new();
                for row in &csv.rows {
                    let v = class(row);
                    match counts.iter_mut().find(|e| e.0 == v) {
                        Some(e) => e.1 += 1,
                        None => counts.push((v, 1)),
                    }
                }
                let counted: Vec<String> = counts
                    .iter()
                    .map(|(v, n)| format!("{} in {n}", if v.is_empty() { "empty".to_string() } else { plain(v) }))
                    .collect();
                let flagged: Vec<String> = csv
                    .rows
                    .iter()
                    .filter(|r| named.contains(&class(r).as_str()))
                    .map(|r| plain(&label.iter().map(|l| cell(csv, r, l)).collect::<Vec<_>>().join(" ")))
                    .collect();
                let mut text = format!("{} is {} of {}", code(column), and_list(&counted), rows(csv.rows.len()));
                if !flagged.is_empty() {
                    text += &format!(" ({}: {})", plain(&named.join("/")), flagged.join(", "));
                }
                text
            }
        }
    }
}

/// A study's headline: one figure from one of its CSV tables and, where the study sets one,
/// the target it is judged against. Every number comes from the table; only which column to
/// read, and which column holds the target, is written by hand, in the study's registry
/// entry ([`crate::registry::DRIVERS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Headline {
    /// The row at `goal` of `column` in `file`, per group of the `by` columns, named by its
    /// `label` columns (a spec study's swept keys when `label` is empty). Rows with a
    /// `status` other than `completed` are left out. With a `target`, the figure of each
    /// group must be at most that row's cell in the `target` column; a row whose cell is not
    /// a number has no target.
    Extreme {
        what: &'static str,
        file: &'static str,
        column: &'static str,
        goal: Goal,
        by: &'static [&'static str],
        label: &'static [&'static str],
        target: Option<&'static str>,
    },
    /// How many of the judged rows of `file` pass: a row is judged unless its `column` (the
    /// text before any `:`) is one of `ignore`, and passes when it is one of `pass`. The
    /// target is that every judged row passes; the rows that do not are named by `label`.
    Passing {
        what: &'static str,
        file: &'static str,
        column: &'static str,
        pass: &'static [&'static str],
        ignore: &'static [&'static str],
        label: &'static [&'static str],
    },
}

/// How a headline figure fares against its target.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Every figure with a target meets it.
    Met,
    /// A figure misses its target: by how much, and where.
    Missed(String),
    /// The study sets no target, or none at the settings run.
    NoTarget,
    /// The figure could not be read: why.
    NoFigure(String),
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Verdict::Met => write!(f, "met"),
            Verdict::Missed(by) => write!(f, "missed by {by}"),
            Verdict::NoTarget => write!(f, "no target"),
            Verdict::NoFigure(why) => write!(f, "no figure ({why})"),
        }
    }
}

/// A headline read from its table: the figure and the target in words (Markdown: names of
/// columns and cases in backticks) and the verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadlineReading {
    pub figure: String,
    pub target: String,
    pub verdict: Verdict,
}

impl Headline {
    /// The headline of a spec study whose figure is the lowest `column` of `table.csv` in
    /// each sweep, at the case's swept keys, without a target.
    pub const fn swept_lowest(what: &'static str, column: &'static str) -> Headline {
        Headline::Extreme {
            what,
            file: "table.csv",
            column,
            goal: Goal::Lowest,
            by: &["sweep"],
            label: &[],
            target: None,
        }
    }

    /// What the figure is, in words.
    pub fn what(&self) -> &'static str {
        match self {
            Headline::Extreme { what, .. } | Headline::Passing { what, .. } => what,
        }
    }

    /// The table the headline reads.
    pub fn file(&self) -> &'static str {
        match self {
            Headline::Extreme { file, .. } | Headline::Passing { file, .. } => file,
        }
    }

    /// The headline of `csv` (the headline's file).
    pub fn read(&self, csv: &CsvText) -> HeadlineReading {
        let missing = |column: &str| HeadlineReading {
            figure: String::new(),
            target: String::new(),
            verdict: Verdict::NoFigure(format!("no column `{column}` in `{}`", self.file())),
        };
        match *self {
            Headline::Extreme { column, goal, by, label, target, .. } => {
                if csv.column(column).is_none() {
                    return missing(column);
                }
                let completed = |row: &&Vec<String>| csv.column("status").is_none_or(|c| row[c] == "completed");
                let mut groups: Vec<(String, Vec<&Vec<String>>)> = Vec::new();
                for row in csv.rows.iter().filter(completed).filter(|r| value(csv, r, column).is_some()) {
                    let key = describe(csv, row, by);
                    match groups.iter_mut().find(|g| g.0 == key) {
                        Some(g) => g.1.push(row),
                        None => groups.push((key, vec![row])),
                    }
                }
                if groups.is_empty() {
                    return HeadlineReading {
                        figure: String::new(),
                        target: String::new(),
                        verdict: Verdict::NoFigure(format!("no completed row has a value of `{column}`")),
                    };
                }
                let score = |row: &&Vec<String>| goal.score(value(csv, row, column).unwrap_or(f64::NAN));
                let mut figures = Vec::new();
                let mut targets = Vec::new();
                let mut worst: Option<(f64, String)> = None;
                for (key, rows) in &groups {
                    let best = rows.iter().min_by(|p, q| score(p).total_cmp(&score(q))).expect("a group has a row");
                    let v = value(csv, best, column).unwrap_or(f64::NAN);
                    let named: Vec<&str> = if label.is_empty() {
                        parameters(csv).into_iter().filter(|k| !cell(csv, best, k).is_empty()).collect()
                    } else {
                        label.to_vec()
                    };
                    let at = describe(csv, best, &named);
                    let group = if key.is_empty() { String::new() } else { format!("{key}: ") };
                    let at_text = if at.is_empty() { String::new() } else { format!(" at {at}") };
                    figures.push(format!("{group}**{}**{at_text}", number(v)));
                    if let Some(limit) = target.and_then(|t| value(csv, best, t)) {
                        targets.push(format!("{group}≤ {}", number(limit)));
                        let excess = v - limit;
                        if excess > 0.0 && worst.as_ref().is_none_or(|w| excess > w.0) {
                            let place = if key.is_empty() { at } else { key.clone() };
                            worst = Some((
                                excess,
                                format!("{} ({place}: {} > {})", number(excess), number(v), number(limit)),
                            ));
                        }
                    }
                }
                let verdict = match (targets.is_empty(), worst) {
                    (true, _) => Verdict::NoTarget,
                    (false, None) => Verdict::Met,
                    (false, Some((_, by))) => Verdict::Missed(by),
                };
                let target = match target {
                    Some(t) if targets.is_empty() => format!("none at these settings (`{t}` is empty)"),
                    Some(_) => targets.join("; "),
                    None => "none set".into(),
                };
                HeadlineReading { figure: figures.join("; "), target, verdict }
            }
            Headline::Passing { column, pass, ignore, label, .. } => {
                let Some(c) = csv.column(column) else { return missing(column) };
                let class = |row: &Vec<String>| row[c].split(':').next().unwrap_or("").trim().to_string();
                let judged: Vec<&Vec<String>> =
                    csv.rows.iter().filter(|r| !ignore.contains(&class(r).as_str())).collect();
                if judged.is_empty() {
                    return HeadlineReading {
                        figure: format!("none of {} rows is judged", csv.rows.len()),
                        target: "none at these settings".into(),
                        verdict: Verdict::NoTarget,
                    };
                }
                let failing: Vec<String> = judged
                    .iter()
                    .filter(|r| !pass.contains(&class(r).as_str()))
                    .map(|r| label.iter().map(|l| cell(csv, r, l)).collect::<Vec<_>>().join(" "))
                    .collect();
                let n = judged.len();
                let verdict = if failing.is_empty() {
                    Verdict::Met
                } else {
                    Verdict::Missed(format!("{} of {n} ({})", failing.len(), failing.join(", ")))
                };
                HeadlineReading {
                    figure: format!("**{}** of {n} pass", n - failing.len()),
                    target: format!("all {n} pass"),
                    verdict,
                }
            }
        }
    }
}

/// The items of `items` with the lowest and the highest `key`; `None` when there is none.
fn extremes<T>(items: &[T], key: impl Fn(&T) -> f64) -> Option<(&T, &T)> {
    let low = items.iter().min_by(|p, q| key(p).total_cmp(&key(q)))?;
    let high = items.iter().max_by(|p, q| key(p).total_cmp(&key(q)))?;
    Some((low, high))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::parse_csv;

    const SPEC: &str = r#"
name = "s"
description = "d"
[[sweep]]
name = "a"
scene = "x.toml"
[[sweep]]
name = "b"
scene = "x.toml"
[[plot]]
kind = "line"
name = "error"
title = "t"
x = "time.cfl"
y = "err"
[[plot]]
kind = "scatter"
name = "cost"
title = "t"
x = "wall_s"
y = "err"
pareto = true
"#;

    const TABLE: &str = "sweep,time.cfl,status,wall_s,err,revision,failure\n\
        a,0.1,completed,10,0.004,abc,\n\
        a,0.3,completed,4,0.002,abc,\n\
        a,1,completed,2,0.05,abc,\n\
        a,3,failed,1,,abc,\"time step collapsed at t = 7.8 s, step 90\"\n\
        a,10,not_run,,,,\n\
        b,0.1,completed,3,0.01,abc,\n\
        b,1,failed,1,,abc,nan at step 3\n\
        b,3,completed,1,0.2,abc,\n";

    #[test]
    fn a_spec_reading_names_the_extremes_the_front_and_the_first_failures() {
        let spec: StudySpec = toml::from_str(SPEC).unwrap();
        let table = parse_csv(TABLE, "table.csv").unwrap();
        let reading = spec_reading(&spec, &table, None);
        assert!(
            reading.starts_with(
                "In `error`, for `a`, `err` is lowest (0.002) at `time.cfl` = 0.3 and highest (0.05) at `time.cfl` = 1; \
                 for `b`, `err` is lowest (0.01) at `time.cfl` = 0.1"
            ),
            "{reading}"
        );
        // Front: (1, 0.2) b, (2, 0.05) a, (3, 0.01) b, (4, 0.002) a.
        assert!(
            reading.contains(
                "In `cost`, the Pareto front of `wall_s` and `err` holds `a` (2 of 3), `b` (2 of 2); its lowest `err` \
                 is 0.002 (sweep `a` with `time.cfl` = 0.3, `wall_s` = 4)."
            ),
            "{reading}"
        );
        assert!(
            reading.contains(
                "Sweep `a` fails from `time.cfl` = 3 (1 of 5 failed, 1 not run: time step collapsed at t = 7.8 s, \
                 step 90).\nSweep `b` first fails at `time.cfl` = 1 (1 of 3 failed: nan at step 3)."
            ),
            "{reading}"
        );
        let clean =
            parse_csv("sweep,time.cfl,status,wall_s,err,revision,failure\na,1,completed,1,0.1,x,\n", "t").unwrap();
        assert!(spec_reading(&spec, &clean, None).ends_with(".\nEvery case completed."));
    }

    #[test]
    fn numbers_keep_four_figures_and_drop_trailing_zeros() {
        assert_eq!(number(0.002), "0.002");
        assert_eq!(number(1.0), "1");
        assert_eq!(number(123.456), "123.5");
        assert_eq!(number(1.23456e-5), "1.235e-05");
        assert_eq!(number(2.0e7), "2e+07");
    }

    #[test]
    fn driver_rules_pick_extremes_per_group_and_count_verdicts() {
        let csv = parse_csv(
            "case,flow,dev,result\nc1,cavity,-3,pass\nc2,cavity,1.5,FAIL\nc3,tgv,-0.5,pass\nc4,tgv,,failed: nan\n",
            "t.csv",
        )
        .unwrap();
        let nearest =
            Rule::Extreme { file: "t.csv", column: "dev", goal: Goal::NearestZero, by: &["flow"], label: &["case"] };
        assert_eq!(
            nearest.read(&csv),
            "for `flow` = cavity, `dev` is nearest zero (1.5) at `case` = c2 (of 2 rows); for `flow` = tgv, `dev` is \
             nearest zero (-0.5) at `case` = c3 (of 1 row)"
        );
        let farthest =
            Rule::Extreme { file: "t.csv", column: "dev", goal: Goal::FarthestFromZero, by: &[], label: &["case"] };
        assert_eq!(farthest.read(&csv), "`dev` is farthest from zero (-3) at `case` = c1 (of 3 rows)");
        let count =
            Rule::Count { file: "t.csv", column: "result", named: &["FAIL", "failed"], label: &["case", "flow"] };
        assert_eq!(
            count.read(&csv),
            "`result` is pass in 2, FAIL in 1 and failed in 1 of 4 rows (FAIL/failed: c2 cavity, c4 tgv)"
        );
        let missing = Rule::Count { file: "t.csv", column: "verdict", named: &[], label: &[] };
        assert_eq!(missing.read(&csv), "there is no column `verdict`");
    }

    #[test]
    fn a_headline_is_judged_against_each_rows_target_or_has_none() {
        let csv = parse_csv(
            "run,Re,rms,target,status\na,100,0.008,0.01,completed\nb,100,0.02,0.01,completed\n\
             c,1000,0.03,0.02,completed\nd,1000,0.001,,failed\n",
            "t.csv",
        )
        .unwrap();
        let cavity = |target| Headline::Extreme {
            what: "rms",
            file: "t.csv",
            column: "rms",
            goal: Goal::Lowest,
            by: &["Re"],
            label: &["run"],
            target,
        };
        // The failed row d is left out: Re 1000's lowest is c.
        let judged = cavity(Some("target")).read(&csv);
        assert_eq!(judged.figure, "`Re` = 100: **0.008** at `run` = a; `Re` = 1000: **0.03** at `run` = c");
        assert_eq!(judged.target, "`Re` = 100: ≤ 0.01; `Re` = 1000: ≤ 0.02");
        assert_eq!(judged.verdict, Verdict::Missed("0.01 (`Re` = 1000: 0.03 > 0.02)".into()));
        assert_eq!(judged.verdict.to_string(), "missed by 0.01 (`Re` = 1000: 0.03 > 0.02)");
        let met = parse_csv("run,Re,rms,target\na,100,0.008,0.01\n", "t.csv").unwrap();
        assert_eq!(cavity(Some("target")).read(&met).verdict, Verdict::Met);
        let unset = parse_csv("run,Re,rms,target\na,100,0.008,\n", "t.csv").unwrap();
        assert_eq!(cavity(Some("target")).read(&unset).verdict, Verdict::NoTarget);
        assert_eq!(cavity(None).read(&csv).verdict, Verdict::NoTarget);
        assert_eq!(cavity(None).read(&csv).target, "none set");
        let absent = parse_csv("run,Re\na,100\n", "t.csv").unwrap();
        assert_eq!(cavity(None).read(&absent).verdict, Verdict::NoFigure("no column `rms` in `t.csv`".into()));

        let passing = Headline::Passing {
            what: "cases",
            file: "t.csv",
            column: "ok",
            pass: &["yes"],
            ignore: &["-"],
            label: &["case"],
        };
        let cases = parse_csv("case,ok\na,yes\nb,no\nc,-\nd,failed: nan\n", "t.csv").unwrap();
        let read = passing.read(&cases);
        assert_eq!((read.figure.as_str(), read.target.as_str()), ("**1** of 3 pass", "all 3 pass"));
        assert_eq!(read.verdict.to_string(), "missed by 2 of 3 (b, d)");
        let unjudged = parse_csv("case,ok\nc,-\n", "t.csv").unwrap();
        assert_eq!(passing.read(&unjudged).verdict, Verdict::NoTarget);
    }
}
