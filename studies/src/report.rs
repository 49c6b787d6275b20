//! `study report`: collects what has been run under the results directory into
//! `REPORT.md` (each study's `table.md` and links to its plots) and `REPORT.html`, a
//! self-contained page with the PNG plots embedded as base64 data, both stamped with the git
//! revision and date they were assembled. A study's full results are used when present, else
//! its quick ones (`<study>-quick/`).

use crate::common::{git_revision, utc_now};
use crate::ReportArgs;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One study's section: its directory, its Markdown table and its PNG plots.
struct Section {
    name: String,
    dir: PathBuf,
    markdown: String,
    plots: Vec<PathBuf>,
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

/// The studies under `results` that wrote a `table.md`, full results preferred to quick.
fn sections(results: &Path) -> Result<Vec<Section>> {
    let mut names: Vec<String> = std::fs::read_dir(results)
        .with_context(|| format!("reading {}", results.display()))?
        .flatten()
        .filter(|e| e.path().join("table.md").is_file())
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
        let markdown = std::fs::read_to_string(dir.join("table.md"))?;
        // Plots under `plots/`; the per-case directories hold none.
        let plots = pngs(&dir.join("plots"));
        out.push(Section { name: name.clone(), dir, markdown, plots });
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
        // The study's own headings move one level down.
        for line in section.markdown.lines() {
            if line.starts_with('#') {
                let _ = writeln!(md, "##{line}");
            } else {
                let _ = writeln!(md, "{line}");
            }
        }
        let _ = write!(html, "<h2>{}</h2>\n{}", escape(&section.name), markdown_to_html(&section.markdown));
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
    fn markdown_tables_become_html_tables() {
        let html = markdown_to_html("# t\n\n| a | b |\n| :- | -: |\n| 1 | <2 |\n\ntext\n");
        assert!(html.contains("<h3>t</h3>"), "{html}");
        assert!(html.contains("<tr><th>a</th><th>b</th></tr>"), "{html}");
        assert!(html.contains("<tr><td>1</td><td>&lt;2</td></tr>"), "{html}");
        assert!(html.contains("</table>\n<p>text</p>"), "{html}");
    }
}
