//! `study report`: collects what has been run under the results directory into
//! `REPORT.md` (each study's `table.md` and links to its plots) and `REPORT.html`, a
//! self-contained page with the PNG plots embedded as base64 data, both stamped with the git
//! revision and date they were assembled. A study's full results are used when present, else
//! its quick ones (`<study>-quick/`).
//!
//! A study run from a spec contributes its `table.md`; a hand-written driver the Markdown files
//! [`driver_files`] lists for it (e.g. `jacobi-lag`: `summary.md`, then `table.md`). Every
//! section opens with a one-line reading computed from the study's CSV tables
//! ([`crate::reading`]).

use crate::common::{git_revision, read_csv, repository_root, utc_now};
use crate::reading::{driver_rules, spec_reading};
use crate::spec::StudySpec;
use crate::ReportArgs;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One study's section: its directory, its reading, its Markdown tables and its PNG plots.
struct Section {
    name: String,
    dir: PathBuf,
    reading: Option<String>,
    markdown: String,
    plots: Vec<PathBuf>,
}

/// The Markdown files of a hand-written study's directory that the report shows, in order
/// (none for a study run from a spec, whose `table.md` holds everything, and for a name the
/// registry does not hold): its [`crate::registry::Driver::report_files`].
fn driver_files(study: &str) -> &'static [&'static str] {
    crate::registry::driver(study).map_or(&[], |d| d.report_files())
}

/// The Markdown files of the study `name` in `dir` that exist, in the report's order.
fn markdown_files(name: &str, dir: &Path) -> Vec<PathBuf> {
    let study = name.strip_suffix("-quick").unwrap_or(name);
    let listed = driver_files(study);
    let files: &[&str] = if listed.is_empty() { &["table.md"] } else { listed };
    files.iter().map(|f| dir.join(f)).filter(|p| p.is_file()).collect()
}

/// The reading of the study `name` from the CSV tables in `dir`: through its spec when
/// `studies/specs/<name>.toml` exists, else by its driver's rules; `None` for a study with
/// neither. A table that cannot be read is said in the reading.
fn reading(name: &str, dir: &Path) -> Option<String> {
    let study = name.strip_suffix("-quick").unwrap_or(name);
    let spec_path = repository_root().join("studies/specs").join(format!("{study}.toml"));
    if spec_path.is_file() {
        let text = StudySpec::from_file(&spec_path).map_err(anyhow::Error::from).and_then(|spec| {
            let table = read_csv(&dir.join("table.csv"))?;
            let orders = dir.join("orders.csv");
            let orders = if orders.is_file() { Some(read_csv(&orders)?) } else { None };
            Ok(spec_reading(&spec, &table, orders.as_ref()))
        });
        return Some(text.unwrap_or_else(|e| format!("no reading: {e:#}")));
    }
    let rules = driver_rules(study);
    if rules.is_empty() {
        return None;
    }
    // The phrases of consecutive rules on one file follow its name once.
    let mut phrases: Vec<(&str, Vec<String>)> = Vec::new();
    for rule in rules {
        let phrase = match read_csv(&dir.join(rule.file())) {
            Ok(csv) => rule.read(&csv),
            Err(e) => format!("no reading ({e:#})"),
        };
        match phrases.last_mut() {
            Some((file, list)) if *file == rule.file() => list.push(phrase),
            _ => phrases.push((rule.file(), vec![phrase])),
        }
    }
    let text: Vec<String> = phrases.iter().map(|(file, list)| format!("{file}: {}", list.join("; "))).collect();
    Some(text.join(". ") + ".")
}

/// The `.png` files under `dir` (recursively), sorted.
fn pngs(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else { return out };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            out.extend(pngs(&path));
        } else if path.extension().is_some_and(|e| e == "png") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// The studies under `results` with Markdown tables to show, full results preferred to quick.
fn sections(results: &Path) -> Result<Vec<Section>> {
    let mut names: Vec<String> = std::fs::read_dir(results)
        .with_context(|| format!("reading {}", results.display()))?
        .flatten()
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            !markdown_files(&name, &e.path()).is_empty()
        })
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut out = Vec::new();
    for name in &names {
        if let Some(full) = name.strip_suffix("-quick") {
            if names.iter().any(|n| n == full) {
                continue;
            }
        }
        let dir = results.join(name);
        let mut markdown = String::new();
        for (k, file) in markdown_files(name, &dir).iter().enumerate() {
            let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
            // A file that opens without a heading gets its name as one (after the first).
            if k > 0 && !text.trim_start().starts_with('#') {
                let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                let _ = write!(markdown, "\n# {stem}\n\n");
            } else if k > 0 {
                markdown.push('\n');
            }
            markdown.push_str(&text);
        }
        // Plots under `plots/`; the per-case directories hold none.
        let plots = pngs(&dir.join("plots"));
        out.push(Section { name: name.clone(), reading: reading(name, &dir), dir, markdown, plots });
    }
    Ok(out)
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The HTML of a Markdown text made of headings, pipe tables and paragraphs (what the
/// studies write).
fn markdown_to_html(markdown: &str) -> String {
    let mut html = String::new();
    let mut in_table = false;
    for line in markdown.lines() {
        let trimmed = line.trim();
        let is_row = trimmed.starts_with('|');
        if in_table && !is_row {
            html.push_str("</table>\n");
            in_table = false;
        }
        if is_row {
            let cells: Vec<&str> = trimmed.trim_matches('|').split('|').map(str::trim).collect();
            if cells.iter().all(|c| !c.is_empty() && c.chars().all(|ch| "-:".contains(ch))) {
                continue;
            }
            let tag = if in_table { "td" } else { "th" };
            if !in_table {
                html.push_str("<table>\n");
                in_table = true;
            }
            html.push_str("<tr>");
            for cell in cells {
                let _ = write!(html, "<{tag}>{}</{tag}>", escape(cell));
            }
            html.push_str("</tr>\n");
        } else if let Some(heading) = trimmed.strip_prefix('#') {
            let level = 3 + heading.chars().take_while(|&c| c == '#').count();
            let _ = writeln!(html, "<h{level}>{}</h{level}>", escape(heading.trim_start_matches('#').trim()));
        } else if !trimmed.is_empty() {
            let _ = writeln!(html, "<p>{}</p>", escape(trimmed));
        }
    }
    if in_table {
        html.push_str("</table>\n");
    }
    html
}

/// Writes `REPORT.md` and `REPORT.html` under `args.results`.
pub fn run(args: &ReportArgs) -> Result<()> {
    let results = &args.results;
    let sections = sections(results)?;
    let revision = git_revision().unwrap_or_else(|| "unknown".into());
    let date = utc_now();
    let mut md = format!(
        "# exisph study report\n\nAssembled {date} at git revision {revision} from the studies under `{}` \
         ({} studies; each table says when and at which revision it was made).\n",
        results.display(),
        sections.len()
    );
    let mut html = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>exisph study report</title>\n<style>body{{font-\
         family:sans-serif;max-width:1200px;margin:auto}}table{{border-collapse:collapse;font-size:12px}}td,th{{\
         border:1px solid #ccc;padding:2px 6px}}img{{max-width:100%}}</style></head><body>\n<h1>exisph study \
         report</h1>\n<p>Assembled {} at git revision {} ({} studies).</p>\n",
        escape(&date),
        escape(&revision),
        sections.len()
    );
    for section in &sections {
        let _ = write!(md, "\n## {}\n\n", section.name);
        if let Some(reading) = &section.reading {
            let _ = write!(md, "**Reading** (computed from the tables): {reading}\n\n");
        }
        // The study's own headings move one level down.
        for line in section.markdown.lines() {
            if line.starts_with('#') {
                let _ = writeln!(md, "##{line}");
            } else {
                let _ = writeln!(md, "{line}");
            }
        }
        let _ = writeln!(html, "<h2>{}</h2>", escape(&section.name));
        if let Some(reading) = &section.reading {
            let _ = writeln!(html, "<p><b>Reading</b> (computed from the tables): {}</p>", escape(reading));
        }
        html.push_str(&markdown_to_html(&section.markdown));
        for plot in &section.plots {
            let relative = plot.strip_prefix(results).unwrap_or(plot);
            let title = plot.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let _ = write!(md, "\n![{title}]({})\n", relative.display());
            let bytes = std::fs::read(plot).with_context(|| format!("reading {}", plot.display()))?;
            let _ = writeln!(
                html,
                "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"><figcaption>{0}</figcaption></figure>",
                escape(&title),
                base64(&bytes)
            );
        }
        println!("report: {} ({} plots) from {}", section.name, section.plots.len(), section.dir.display());
    }
    html.push_str("</body></html>\n");
    std::fs::write(results.join("REPORT.md"), md)?;
    std::fs::write(results.join("REPORT.html"), html)?;
    println!("wrote {} and REPORT.html", results.join("REPORT.md").display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_4648_examples() {
        for (input, expected) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("foobar", "Zm9vYmFy")]
        {
            assert_eq!(base64(input.as_bytes()), expected);
        }
    }

    #[test]
    fn a_hand_written_study_shows_its_own_files_with_a_reading_and_full_results_win() {
        let results = std::env::temp_dir().join(format!("exisph-report-{}", std::process::id()));
        let lag = results.join("jacobi-lag");
        std::fs::create_dir_all(&lag).unwrap();
        std::fs::write(lag.join("summary.md"), "# Jacobi lag\n\nsummary text\n").unwrap();
        std::fs::write(lag.join("table.md"), "| case |\n| :- |\n| a |\n").unwrap();
        std::fs::write(
            lag.join("table.csv"),
            "case,flow,dx,cfl,sweeps,late_lag_l2,status\na,cavity,0.02,0.1,1,0.5,completed\n\
             b,cavity,0.01,0.1,1,0.25,failed: nan\n",
        )
        .unwrap();
        for name in ["cfl-sweep", "cfl-sweep-quick"] {
            std::fs::create_dir_all(results.join(name)).unwrap();
            std::fs::write(results.join(name).join("table.md"), format!("# {name}\n")).unwrap();
        }
        let sections = sections(&results).unwrap();
        std::fs::remove_dir_all(&results).unwrap();
        let names: Vec<&str> = sections.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["cfl-sweep", "jacobi-lag"]);
        let lag = &sections[1];
        let (summary, table) = (lag.markdown.find("summary text").unwrap(), lag.markdown.find("# table").unwrap());
        assert!(summary < table, "{}", lag.markdown);
        let reading = lag.reading.as_deref().unwrap();
        assert!(
            reading.contains("flow = cavity: late_lag_l2 lowest 0.25 (dx = 0.01, cfl = 0.1, sweeps = 1; 2 rows)"),
            "{reading}"
        );
        assert!(reading.contains("status: 1 completed, 1 failed of 2 rows (failed: b)"), "{reading}");
        // A spec study without its CSV says so instead of failing the report.
        assert!(sections[0].reading.as_deref().unwrap().starts_with("no reading"), "{:?}", sections[0].reading);
    }

    #[test]
    fn markdown_tables_become_html_tables() {
        let html = markdown_to_html("# t\n\n| a | b |\n| :- | -: |\n| 1 | <2 |\n\ntext\n");
        assert!(html.contains("<h3>t</h3>"), "{html}");
        assert!(html.contains("<tr><th>a</th><th>b</th></tr>"), "{html}");
        assert!(html.contains("<tr><td>1</td><td>&lt;2</td></tr>"), "{html}");
        assert!(html.contains("</table>\n<p>text</p>"), "{html}");
    }
}
