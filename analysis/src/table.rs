//! Result tables written as CSV (for machines) and GitHub Markdown (for people).
//!
//! ```
//! use exisph_analysis::table::{Cell, Table};
//!
//! let mut t = Table::new(["scheme", "N", "L2 error", "order"]);
//! t.push_row(vec!["ISPH".into(), 64.into(), Cell::sci(1.234e-4, 3), Cell::fixed(1.987, 2)])
//!     .unwrap();
//! assert!(t.to_markdown().contains("| 1.23e-04 |"));
//! assert!(t.to_csv().contains("ISPH,64,0.0001234,1.987"));
//! ```
//!
//! The `write_*` methods create missing parent directories of the output path themselves.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{AnalysisError, Result};

/// How a floating-point cell is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FloatFormat {
    /// Scientific notation with this many significant figures and a two-digit (at least)
    /// exponent, e.g. `Scientific(3)` shows `1.23e-04`. Good for errors.
    Scientific(usize),
    /// This many significant figures, in fixed notation when the decimal exponent is in
    /// `-4 ..< figures` and scientific otherwise (like C's `%#g`; trailing zeros are kept
    /// because they carry precision), e.g. `Significant(3)` shows `0.0123`, `123`, `1.23e+05`.
    Significant(usize),
    /// Fixed notation with this many decimals, e.g. `Fixed(2)` shows `1.99`. Good for orders.
    Fixed(usize),
}

impl FloatFormat {
    /// Formats `v` (NaN as `NaN`, infinities as `inf` / `-inf`).
    pub fn format(self, v: f64) -> String {
        if !v.is_finite() {
            return non_finite(v);
        }
        match self {
            FloatFormat::Scientific(sig) => scientific(v, sig.max(1)),
            FloatFormat::Fixed(dec) => format!("{v:.dec$}"),
            FloatFormat::Significant(sig) => {
                let sig = sig.max(1);
                if v == 0.0 {
                    return format!("{:.*}", sig - 1, 0.0);
                }
                // Exponent after rounding to `sig` figures (9.996 -> 1.00e1).
                let e = decimal_exponent(v, sig);
                if e < -4 || e >= sig as i32 {
                    scientific(v, sig)
                } else {
                    let dec = (sig as i32 - 1 - e).max(0) as usize;
                    format!("{v:.dec$}")
                }
            }
        }
    }
}

fn non_finite(v: f64) -> String {
    if v.is_nan() {
        "NaN".to_string()
    } else if v > 0.0 {
        "inf".to_string()
    } else {
        "-inf".to_string()
    }
}

/// Decimal exponent of `v` once rounded to `sig` significant figures.
fn decimal_exponent(v: f64, sig: usize) -> i32 {
    let s = format!("{:.*e}", sig - 1, v);
    s.rsplit_once('e').and_then(|(_, e)| e.parse().ok()).unwrap_or(0)
}

/// `1.23e-04` style: mantissa with `sig` figures, signed exponent of at least two digits.
fn scientific(v: f64, sig: usize) -> String {
    let s = format!("{:.*e}", sig - 1, v);
    match s.rsplit_once('e') {
        Some((mant, exp)) => {
            let (sign, digits) = match exp.strip_prefix('-') {
                Some(d) => ('-', d),
                None => ('+', exp),
            };
            format!("{mant}e{sign}{digits:0>2}")
        }
        None => s,
    }
}

/// Shortest representation that reads back to exactly `v`.
fn round_trip(v: f64) -> String {
    if !v.is_finite() {
        return non_finite(v);
    }
    let a = v.abs();
    if a != 0.0 && !(1e-4..1e15).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// One table cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// Text (left-aligned in Markdown).
    Text(String),
    /// An integer.
    Int(i64),
    /// A float with its display format.
    Float {
        /// The value.
        value: f64,
        /// How to show it.
        format: FloatFormat,
    },
    /// An empty cell (e.g. no order for the coarsest resolution).
    Empty,
}

impl Cell {
    /// A float in scientific notation with `sig` significant figures (`1.23e-04`).
    pub fn sci(value: f64, sig: usize) -> Cell {
        Cell::Float { value, format: FloatFormat::Scientific(sig) }
    }

    /// A float with `sig` significant figures (see [`FloatFormat::Significant`]).
    pub fn sig(value: f64, sig: usize) -> Cell {
        Cell::Float { value, format: FloatFormat::Significant(sig) }
    }

    /// A float with `decimals` digits after the point.
    pub fn fixed(value: f64, decimals: usize) -> Cell {
        Cell::Float { value, format: FloatFormat::Fixed(decimals) }
    }

    /// A text cell.
    pub fn text(s: impl Into<String>) -> Cell {
        Cell::Text(s.into())
    }

    /// `Some(x)` as `f(x)`, `None` as [`Cell::Empty`].
    pub fn opt<T>(x: Option<T>, f: impl FnOnce(T) -> Cell) -> Cell {
        x.map_or(Cell::Empty, f)
    }

    /// Whether the cell holds a number (right-aligned in Markdown).
    pub fn is_numeric(&self) -> bool {
        matches!(self, Cell::Int(_) | Cell::Float { .. })
    }

    /// The cell as displayed (floats in their chosen format).
    pub fn display(&self) -> String {
        match self {
            Cell::Text(s) => s.clone(),
            Cell::Int(i) => i.to_string(),
            Cell::Float { value, format } => format.format(*value),
            Cell::Empty => String::new(),
        }
    }
}

impl From<&str> for Cell {
    fn from(s: &str) -> Cell {
        Cell::Text(s.to_string())
    }
}
impl From<String> for Cell {
    fn from(s: String) -> Cell {
        Cell::Text(s)
    }
}
macro_rules! int_cell {
    ($($t:ty),*) => {$(
        impl From<$t> for Cell {
            fn from(i: $t) -> Cell {
                Cell::Int(i as i64)
            }
        }
    )*};
}
int_cell!(i8, i16, i32, i64, u8, u16, u32);
impl From<usize> for Cell {
    /// Values above `i64::MAX` (not a realistic table entry) become text.
    fn from(i: usize) -> Cell {
        i64::try_from(i).map_or_else(|_| Cell::Text(i.to_string()), Cell::Int)
    }
}
impl From<u64> for Cell {
    fn from(i: u64) -> Cell {
        i64::try_from(i).map_or_else(|_| Cell::Text(i.to_string()), Cell::Int)
    }
}
impl From<f64> for Cell {
    /// Uses [`FloatFormat::Significant`] with 4 figures.
    fn from(value: f64) -> Cell {
        Cell::sig(value, 4)
    }
}

/// How floats are written to CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CsvFloats {
    /// Shortest text that reads back to the exact `f64` (default): CSV is for further
    /// analysis, so no precision is thrown away.
    #[default]
    FullPrecision,
    /// The same text as the Markdown table (the cell's [`FloatFormat`]).
    AsDisplayed,
}

/// A table of named columns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    headers: Vec<String>,
    rows: Vec<Vec<Cell>>,
    csv_floats: CsvFloats,
}

impl Table {
    /// A table with these column headers and no rows.
    pub fn new<I, S>(headers: I) -> Table
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        Table {
            headers: headers.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
            csv_floats: CsvFloats::default(),
        }
    }

    /// Chooses how floats are written to CSV (default [`CsvFloats::FullPrecision`]).
    pub fn with_csv_floats(mut self, mode: CsvFloats) -> Table {
        self.csv_floats = mode;
        self
    }

    /// Appends a row; it must have one cell per column.
    pub fn push_row(&mut self, row: Vec<Cell>) -> Result<()> {
        if row.len() != self.headers.len() {
            return Err(AnalysisError::LengthMismatch {
                what: format!("table row {}", self.rows.len()),
                expected: self.headers.len(),
                found: row.len(),
            });
        }
        self.rows.push(row);
        Ok(())
    }

    /// The column headers.
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// The rows.
    pub fn rows(&self) -> &[Vec<Cell>] {
        &self.rows
    }

    /// Number of columns.
    pub fn n_cols(&self) -> usize {
        self.headers.len()
    }

    /// Number of rows (not counting the header).
    pub fn n_rows(&self) -> usize {
        self.rows.len()
    }

    /// The table as CSV (RFC 4180 quoting, `\n` line ends, header line first).
    ///
    /// A field is quoted if it contains a comma, a double quote, a line break, or leading or
    /// trailing whitespace; quotes inside are doubled.
    pub fn to_csv(&self) -> String {
        let mut out = String::new();
        let line = |out: &mut String, fields: &mut dyn Iterator<Item = String>| {
            let v: Vec<String> = fields.map(|f| csv_field(&f)).collect();
            out.push_str(&v.join(","));
            out.push('\n');
        };
        line(&mut out, &mut self.headers.iter().cloned());
        for row in &self.rows {
            line(
                &mut out,
                &mut row.iter().map(|c| match (c, self.csv_floats) {
                    (Cell::Float { value, .. }, CsvFloats::FullPrecision) => round_trip(*value),
                    _ => c.display(),
                }),
            );
        }
        out
    }

    /// The table as a GitHub-flavoured Markdown pipe table.
    ///
    /// Columns whose non-empty cells are all numbers are right-aligned (`---:`), others
    /// left-aligned; cells are padded so the raw text lines up too. `|` in text is escaped as
    /// `\|` and line breaks become spaces.
    pub fn to_markdown(&self) -> String {
        let n = self.headers.len();
        let header: Vec<String> = self.headers.iter().map(|h| md_escape(h)).collect();
        let body: Vec<Vec<String>> =
            self.rows.iter().map(|r| r.iter().map(|c| md_escape(&c.display())).collect()).collect();
        let numeric: Vec<bool> = (0..n)
            .map(|j| {
                let mut any = false;
                let all = self.rows.iter().all(|r| match &r[j] {
                    Cell::Empty => true,
                    c => {
                        any = true;
                        c.is_numeric()
                    }
                });
                all && any
            })
            .collect();
        let width: Vec<usize> = (0..n)
            .map(|j| body.iter().map(|r| r[j].chars().count()).chain([header[j].chars().count(), 3]).max().unwrap_or(3))
            .collect();
        let pad = |s: &str, j: usize| {
            let fill = width[j] - s.chars().count();
            if numeric[j] {
                format!("{}{s}", " ".repeat(fill))
            } else {
                format!("{s}{}", " ".repeat(fill))
            }
        };
        let mut out = String::new();
        let row_line = |out: &mut String, cells: &[String]| {
            out.push('|');
            for (j, c) in cells.iter().enumerate() {
                let _ = write!(out, " {} |", pad(c, j));
            }
            out.push('\n');
        };
        row_line(&mut out, &header);
        out.push('|');
        for j in 0..n {
            let dashes = "-".repeat(width[j] - 1);
            if numeric[j] {
                let _ = write!(out, " {dashes}: |");
            } else {
                let _ = write!(out, " :{dashes} |");
            }
        }
        out.push('\n');
        for r in &body {
            row_line(&mut out, r);
        }
        out
    }

    /// Writes [`to_csv`](Self::to_csv) to `path`, creating missing parent directories.
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<()> {
        write_text(path.as_ref(), &self.to_csv())
    }

    /// Writes [`to_markdown`](Self::to_markdown) to `path`, creating missing parent
    /// directories.
    pub fn write_markdown(&self, path: impl AsRef<Path>) -> Result<()> {
        write_text(path.as_ref(), &self.to_markdown())
    }
}

fn csv_field(s: &str) -> String {
    let needs =
        s.contains([',', '"', '\n', '\r']) || s.starts_with(char::is_whitespace) || s.ends_with(char::is_whitespace);
    if needs {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn md_escape(s: &str) -> String {
    s.replace("\r\n", " ").replace(['\n', '\r'], " ").replace('|', "\\|")
}

/// Writes `text` to `path`, creating missing parent directories.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| AnalysisError::io(parent, e))?;
    }
    std::fs::write(path, text).map_err(|e| AnalysisError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_formats() {
        assert_eq!(FloatFormat::Scientific(3).format(1.23456e-4), "1.23e-04");
        assert_eq!(FloatFormat::Scientific(2).format(-5.0e12), "-5.0e+12");
        assert_eq!(FloatFormat::Scientific(3).format(1.5e-123), "1.50e-123");
        assert_eq!(FloatFormat::Scientific(1).format(0.0), "0e+00");
        assert_eq!(FloatFormat::Fixed(2).format(1.987), "1.99");
        assert_eq!(FloatFormat::Fixed(0).format(2.5001), "3");
        assert_eq!(FloatFormat::Significant(3).format(0.012345), "0.0123");
        assert_eq!(FloatFormat::Significant(3).format(123.4), "123");
        assert_eq!(FloatFormat::Significant(3).format(9.996), "10.0");
        assert_eq!(FloatFormat::Significant(3).format(123456.0), "1.23e+05");
        assert_eq!(FloatFormat::Significant(3).format(0.00001234), "1.23e-05");
        assert_eq!(FloatFormat::Significant(3).format(2.0), "2.00");
        assert_eq!(FloatFormat::Significant(3).format(0.0), "0.00");
        assert_eq!(FloatFormat::Significant(3).format(f64::NAN), "NaN");
        assert_eq!(FloatFormat::Scientific(3).format(f64::NEG_INFINITY), "-inf");
        assert_eq!(round_trip(0.1), "0.1");
        let v = 1.2345678901234567e-7;
        assert!(round_trip(v).contains('e'));
        assert_eq!(round_trip(v).parse::<f64>().unwrap(), v);
        assert_eq!(round_trip(0.1 + 0.2).parse::<f64>().unwrap(), 0.1 + 0.2);
    }

    #[test]
    fn csv_quoting() {
        let mut t = Table::new(["name", "say \"hi\"", "x"]);
        t.push_row(vec!["a, b".into(), "He said \"no\"".into(), Cell::sci(0.5, 2)]).unwrap();
        t.push_row(vec!["line\nbreak".into(), " padded".into(), Cell::Empty]).unwrap();
        t.push_row(vec!["plain".into(), 7.into(), Cell::sci(1.0 / 3.0, 2)]).unwrap();
        let csv = t.to_csv();
        let expected = "name,\"say \"\"hi\"\"\",x\n\
                        \"a, b\",\"He said \"\"no\"\"\",0.5\n\
                        \"line\nbreak\",\" padded\",\n\
                        plain,7,0.3333333333333333\n";
        assert_eq!(csv, expected);
        let t = t.with_csv_floats(CsvFloats::AsDisplayed);
        assert!(t.to_csv().ends_with("plain,7,3.3e-01\n"));
    }

    #[test]
    fn markdown_layout() {
        let mut t = Table::new(["scheme", "N", "L2 error", "order"]);
        t.push_row(vec!["ISPH".into(), 32.into(), Cell::sci(4.0e-3, 3), Cell::Empty]).unwrap();
        t.push_row(vec!["EISPH | new".into(), 128.into(), Cell::sci(2.5e-4, 3), Cell::fixed(2.0, 2)]).unwrap();
        let md = t.to_markdown();
        let expected = "\
| scheme       |   N | L2 error | order |
| :----------- | --: | -------: | ----: |
| ISPH         |  32 | 4.00e-03 |       |
| EISPH \\| new | 128 | 2.50e-04 |  2.00 |
";
        assert_eq!(md, expected);
        // Every line has the same number of unescaped pipes.
        for line in md.lines() {
            assert_eq!(line.replace("\\|", "").matches('|').count(), 5, "{line}");
        }
    }

    #[test]
    fn row_length_checked_and_files_written() {
        let mut t = Table::new(["a", "b"]);
        assert!(matches!(t.push_row(vec![1.into()]), Err(AnalysisError::LengthMismatch { .. })));
        t.push_row(vec![1.into(), 2.5.into()]).unwrap();
        let dir = std::env::temp_dir().join(format!(
            "exisph-analysis-table-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let csv = dir.join("nested/t.csv");
        let md = dir.join("nested/t.md");
        t.write_csv(&csv).unwrap();
        t.write_markdown(&md).unwrap();
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "a,b\n1,2.5\n");
        assert!(std::fs::read_to_string(&md).unwrap().contains("|   1 | 2.500 |"));
        // Writing below a regular file fails with an I/O error, not a panic.
        let bad = csv.join("x.csv");
        assert!(matches!(t.write_csv(&bad), Err(AnalysisError::Io { .. })));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
