//! One-line readings of a study's results, computed from its CSV tables for `study report`.
//!
//! A study run from a spec is read through the spec's plots: for a line plot, the lowest and
//! the highest plotted y of each series and where they are; for a scatter plot with a Pareto
//! front, which series have points on the front of all its points; for another scatter plot,
//! the cases with the lowest and the highest y; for a convergence plot, the fitted orders of
//! `orders.csv`; then each sweep's failures (the first failing case, and whether every later
//! one failed too). A hand-written study is read by the [`Rule`]s listed for it in
//! [`driver_rules`]. Nothing is written by hand: every number comes from the tables.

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

/// `k = v, …` of the named columns of `row`.
fn describe(csv: &CsvText, row: &[String], columns: &[&str]) -> String {
    columns.iter().map(|c| format!("{c} = {}", cell(csv, row, c))).collect::<Vec<_>>().join(", ")
}

/// The reading of a spec study's `table.csv` (and `orders.csv`, when the spec fits orders).
pub fn spec_reading(spec: &StudySpec, table: &CsvText, orders: Option<&CsvText>) -> String {
    let mut parts = Vec::new();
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
            if several {
                format!("`{}` {keys}", cell(table, row, "sweep"))
            } else {
                keys
            }
        };
        let y = |row: &&Vec<String>| value(table, row, &a.y).unwrap_or(f64::NAN);
        let x = |row: &&Vec<String>| value(table, row, &a.x).unwrap_or(f64::NAN);
        let text = match plot {
            PlotSpec::Line { .. } => groups
                .iter()
                .map(|(label, group)| {
                    let (low, high) = extremes(group, y).expect("a group has a row");
                    format!(
                        "`{label}`: {} lowest {} at {} = {}, highest {} at {} = {}",
                        a.y,
                        number(y(low)),
                        a.x,
                        number(x(low)),
                        number(y(high)),
                        a.x,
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
                        (n > 0).then(|| format!("{label} ({n} of {})", group.len()))
                    })
                    .collect();
                let best = front.iter().min_by(|p, q| y(p).total_cmp(&y(q))).expect("a front has a point");
                format!(
                    "on the Pareto front of {} and {}: {}; lowest {} {} ({}, {} = {})",
                    a.x,
                    a.y,
                    on.join(", "),
                    a.y,
                    number(y(best)),
                    name(best),
                    a.x,
                    number(x(best))
                )
            }
            PlotSpec::Scatter { .. } => {
                let (low, high) = extremes(&rows, y).expect("rows are not empty");
                format!(
                    "{} lowest {} ({}, {} = {}), highest {} ({}, {} = {})",
                    a.y,
                    number(y(low)),
                    name(low),
                    a.x,
                    number(x(low)),
                    number(y(high)),
                    name(high),
                    a.x,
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
                        Some(format!("`{}`: observed order {}", cell(orders, r, "group"), number(order)))
                    })
                    .collect::<Vec<_>>()
                    .join("; "),
                None => String::new(),
            },
        };
        if !text.is_empty() {
            parts.push(format!("{}: {text}", a.name));
        }
    }
    parts.push(failures(table));
    parts.join(". ") + "."
}

/// Each sweep's failed and unrun cases: the first failure, and whether every later case of
/// the sweep failed or was not run too.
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
                "`{sweep}` {} {} ({failed} of {} failed{unrun}: {})",
                if all_after { "fails from" } else { "first fails at" },
                describe(table, rows[first], &keys),
                rows.len(),
                cell(table, rows[first], "failure")
            ))
        })
        .collect();
    if lines.is_empty() {
        "every case completed".into()
    } else {
        lines.join("; ")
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

/// How a hand-written study's table is read.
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

    /// The rule's phrase on `csv` (the rule's file), or why there is none.
    pub fn read(&self, csv: &CsvText) -> String {
        match *self {
            Rule::Extreme { column, goal, by, label, .. } => {
                if csv.column(column).is_none() {
                    return format!("no column `{column}`");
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
                    return format!("no value of `{column}`");
                }
                let score = |row: &&Vec<String>| {
                    let v = value(csv, row, column).unwrap_or(f64::NAN);
                    match goal {
                        Goal::Lowest => v,
                        Goal::Highest => -v,
                        Goal::NearestZero => v.abs(),
                        Goal::FarthestFromZero => -v.abs(),
                    }
                };
                let what = match goal {
                    Goal::Lowest => "lowest",
                    Goal::Highest => "highest",
                    Goal::NearestZero => "nearest zero",
                    Goal::FarthestFromZero => "farthest from zero",
                };
                groups
                    .iter()
                    .map(|(key, rows)| {
                        let best = rows.iter().min_by(|p, q| score(p).total_cmp(&score(q))).expect("a group has a row");
                        let at = describe(csv, best, label);
                        let prefix = if key.is_empty() { String::new() } else { format!("{key}: ") };
                        let v = value(csv, best, column).unwrap_or(f64::NAN);
                        format!("{prefix}{column} {what} {} ({at}; {} rows)", number(v), rows.len())
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            }
            Rule::Count { column, named, label, .. } => {
                let Some(c) = csv.column(column) else { return format!("no column `{column}`") };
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
                    .map(|(v, n)| format!("{n} {}", if v.is_empty() { "(empty)" } else { v.as_str() }))
                    .collect();
                let flagged: Vec<String> = csv
                    .rows
                    .iter()
                    .filter(|r| named.contains(&class(r).as_str()))
                    .map(|r| label.iter().map(|l| cell(csv, r, l)).collect::<Vec<_>>().join(" "))
                    .collect();
                let mut text = format!("{column}: {} of {} rows", counted.join(", "), csv.rows.len());
                if !flagged.is_empty() {
                    text += &format!(" ({}: {})", named.join("/"), flagged.join(", "));
                }
                text
            }
        }
    }
}

/// The rules of the hand-written studies, by study name.
pub fn driver_rules(study: &str) -> &'static [Rule] {
    use Goal::*;
    use Rule::*;
    match study {
        "jacobi-lag" => &[
            Extreme {
                file: "table.csv",
                column: "late_lag_l2",
                goal: Lowest,
                by: &["flow"],
                label: &["dx", "cfl", "sweeps"],
            },
            Extreme {
                file: "table.csv",
                column: "late_lag_l2",
                goal: Highest,
                by: &["flow"],
                label: &["dx", "cfl", "sweeps"],
            },
            Count { file: "table.csv", column: "status", named: &["failed"], label: &["case"] },
        ],
        "dam-break" => &[
            Extreme {
                file: "table.csv",
                column: "peak_error_pct",
                goal: NearestZero,
                by: &[],
                label: &["scheme", "detector", "dx"],
            },
            Extreme {
                file: "table.csv",
                column: "p1_rms",
                goal: Lowest,
                by: &[],
                label: &["scheme", "detector", "dx"],
            },
            Count {
                file: "table.csv",
                column: "meets_target",
                named: &["failed", "no"],
                label: &["scheme", "detector", "dx"],
            },
        ],
        "free-surface" => &[Count { file: "best.csv", column: "best (F1)", named: &[], label: &[] }],
        "hard-cases" => &[
            Count { file: "cases.csv", column: "result", named: &["FAIL"], label: &["case"] },
            Count { file: "table.csv", column: "result", named: &["FAIL"], label: &["case", "criterion"] },
        ],
        "cylinder" => &[
            Extreme {
                file: "table.csv",
                column: "dev_vs_Wu2009_pct",
                goal: FarthestFromZero,
                by: &[],
                label: &["Re", "D_over_dx"],
            },
            Extreme {
                file: "table.csv",
                column: "dev_vs_Wu2009_pct",
                goal: NearestZero,
                by: &[],
                label: &["Re", "D_over_dx"],
            },
        ],
        "scheme-cost" => &[
            Extreme { file: "accuracy.csv", column: "rms_u_vs_ghia", goal: Lowest, by: &["dx"], label: &["scheme"] },
            Extreme { file: "cost.csv", column: "wall_s", goal: Lowest, by: &["dx"], label: &["scheme"] },
        ],
        "cavity" => &[
            Extreme { file: "table.csv", column: "rms_u_vs_ghia", goal: Lowest, by: &["Re"], label: &["run"] },
            Count { file: "table.csv", column: "meets_target", named: &["no"], label: &["run"] },
        ],
        "taylor-green" => &[Extreme {
            file: "table.csv",
            column: "L2 rel error at t_end",
            goal: Lowest,
            by: &[],
            label: &["case", "dx"],
        }],
        "channel-flows" => &[Extreme {
            file: "table.csv",
            column: "max_profile_error_%_of_steady",
            goal: Lowest,
            by: &["flow"],
            label: &["dx"],
        }],
        "box-at-rest" => &[Extreme {
            file: "table.csv",
            column: "max_speed/sqrt(gH)",
            goal: Highest,
            by: &[],
            label: &["dx", "t_end"],
        }],
        "operators" => &[Extreme {
            file: "orders.csv",
            column: "order_L2",
            goal: Lowest,
            by: &["dim"],
            label: &["operator", "field", "lattice", "h_scaling"],
        }],
        _ => &[],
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
            reading.contains("error: `a`: err lowest 0.002 at time.cfl = 0.3, highest 0.05 at time.cfl = 1"),
            "{reading}"
        );
        assert!(reading.contains("`b`: err lowest 0.01 at time.cfl = 0.1"), "{reading}");
        // Front: (1, 0.2) b, (2, 0.05) a, (3, 0.01) b, (4, 0.002) a.
        assert!(reading.contains("cost: on the Pareto front of wall_s and err: a (2 of 3), b (2 of 2)"), "{reading}");
        assert!(reading.contains("lowest err 0.002 (`a` time.cfl = 0.3, wall_s = 4)"), "{reading}");
        assert!(
            reading.contains(
                "`a` fails from time.cfl = 3 (1 of 5 failed, 1 not run: time step collapsed at t = 7.8 s, step 90)"
            ),
            "{reading}"
        );
        assert!(reading.contains("`b` first fails at time.cfl = 1 (1 of 3 failed: nan at step 3)"), "{reading}");
        let clean =
            parse_csv("sweep,time.cfl,status,wall_s,err,revision,failure\na,1,completed,1,0.1,x,\n", "t").unwrap();
        assert!(spec_reading(&spec, &clean, None).ends_with("every case completed."));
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
            "flow = cavity: dev nearest zero 1.5 (case = c2; 2 rows); flow = tgv: dev nearest zero -0.5 (case = c3; 1 rows)"
        );
        let farthest =
            Rule::Extreme { file: "t.csv", column: "dev", goal: Goal::FarthestFromZero, by: &[], label: &["case"] };
        assert_eq!(farthest.read(&csv), "dev farthest from zero -3 (case = c1; 3 rows)");
        let count =
            Rule::Count { file: "t.csv", column: "result", named: &["FAIL", "failed"], label: &["case", "flow"] };
        assert_eq!(count.read(&csv), "result: 2 pass, 1 FAIL, 1 failed of 4 rows (FAIL/failed: c2 cavity, c4 tgv)");
        let missing = Rule::Count { file: "t.csv", column: "verdict", named: &[], label: &[] };
        assert_eq!(missing.read(&csv), "no column `verdict`");
    }
}
