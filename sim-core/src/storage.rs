//! Time-series tables: OpenSim storage files (`.sto`, `.mot`) and CSV.
//!
//! OpenSim's format is a header of `key=value` lines ended by `endheader`, then a line of
//! tab-separated column labels, then one row per time. `inDegrees=yes` marks angles in degrees.
//! CSV files have the labels on their first line. The first column is time (`time` or
//! `time_s`).

use std::fmt::Write as _;
use std::path::Path;

use thiserror::Error;

/// Why a table could not be read.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TableError {
    /// The file could not be read.
    #[error("{path}: cannot read: {message}")]
    Io {
        /// File path.
        path: String,
        /// OS message.
        message: String,
    },
    /// There is no column header, or the first column is not time.
    #[error("{path}: {reason}")]
    Header {
        /// File path.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A row has the wrong number of values.
    #[error("{path}:{line}: row has {found} values, the header names {expected} columns")]
    RowLength {
        /// File path.
        path: String,
        /// 1-based line.
        line: usize,
        /// Columns in the header.
        expected: usize,
        /// Values in the row.
        found: usize,
    },
    /// A value is not a number.
    #[error("{path}:{line}: column '{column}' holds '{value}', expected a number")]
    NotANumber {
        /// File path.
        path: String,
        /// 1-based line.
        line: usize,
        /// Column label.
        column: String,
        /// The text found.
        value: String,
    },
    /// A value is NaN or infinite.
    #[error("{path}:{line}: column '{column}' is {value}, expected a finite number")]
    NotFinite {
        /// File path.
        path: String,
        /// 1-based line.
        line: usize,
        /// Column label.
        column: String,
        /// The value.
        value: f64,
    },
    /// The table holds no rows.
    #[error("{path}: the table has no data rows")]
    Empty {
        /// File path.
        path: String,
    },
}

/// The fields of a line split at `separator` (trimmed), or at whitespace when `None`.
fn split_fields(line: &str, separator: Option<char>) -> Vec<String> {
    match separator {
        Some(c) => line.split(c).map(|s| s.trim().to_string()).collect(),
        None => line.split_whitespace().map(str::to_string).collect(),
    }
}

/// A table of numbers with named columns; column 0 is time in seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Where it came from (path), for messages.
    pub origin: String,
    /// First header line of an OpenSim file (its name), or empty.
    pub name: String,
    /// Whether angles are in degrees (`inDegrees=yes`).
    pub in_degrees: bool,
    /// Column labels, `time` first.
    pub labels: Vec<String>,
    /// Rows of values, one per time.
    pub rows: Vec<Vec<f64>>,
    /// 1-based file line of each row, for messages.
    pub lines: Vec<usize>,
}

impl Table {
    /// An empty table with the given labels (the first should be `time`).
    pub fn new(name: &str, labels: Vec<String>) -> Self {
        Self {
            origin: String::new(),
            name: name.to_string(),
            in_degrees: false,
            labels,
            rows: Vec::new(),
            lines: Vec::new(),
        }
    }

    /// Reads an OpenSim `.sto`/`.mot` file or a CSV file.
    pub fn read(path: &Path) -> Result<Self, TableError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| TableError::Io {
            path: origin.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &origin)
    }

    /// Parses table text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self, TableError> {
        let lines: Vec<&str> = text.lines().collect();
        let mut table = Self::new("", Vec::new());
        table.origin = origin.to_string();
        let (labels_line, separator) = table.read_header(&lines)?;
        table.labels = split_fields(lines[labels_line], separator);
        while table.labels.last().is_some_and(|l| l.is_empty()) {
            table.labels.pop();
        }
        table.check_time_label()?;
        for (i, line) in lines.iter().enumerate().skip(labels_line + 1) {
            if line.trim().is_empty() {
                continue;
            }
            let row = table.parse_row(line, i + 1, separator)?;
            table.rows.push(row);
            table.lines.push(i + 1);
        }
        if table.rows.is_empty() {
            return Err(TableError::Empty {
                path: origin.to_string(),
            });
        }
        Ok(table)
    }

    /// Reads the OpenSim header (name, `inDegrees`) up to `endheader`, if there is one; returns
    /// the index of the line of column labels and the field separator (`None`: whitespace; a
    /// CSV file without header: a comma).
    fn read_header(&mut self, lines: &[&str]) -> Result<(usize, Option<char>), TableError> {
        let header_end = lines
            .iter()
            .position(|l| l.trim().eq_ignore_ascii_case("endheader"));
        let Some(end) = header_end else {
            let first = lines
                .iter()
                .position(|l| !l.trim().is_empty())
                .ok_or_else(|| TableError::Empty {
                    path: self.origin.clone(),
                })?;
            return Ok((first, lines[first].contains(',').then_some(',')));
        };
        self.name = lines
            .first()
            .map(|l| l.trim().to_string())
            .filter(|l| !l.contains('='))
            .unwrap_or_default();
        for line in &lines[..end] {
            if let Some((key, value)) = line.split_once('=')
                && key.trim().eq_ignore_ascii_case("inDegrees")
            {
                self.in_degrees = value.trim().eq_ignore_ascii_case("yes");
            }
        }
        let labels = (end + 1..lines.len())
            .find(|&i| !lines[i].trim().is_empty())
            .ok_or_else(|| TableError::Header {
                path: self.origin.clone(),
                reason: "no column labels after 'endheader'".into(),
            })?;
        Ok((labels, None))
    }

    /// The first column must be time in seconds (`time` or `time_s`, any case).
    fn check_time_label(&self) -> Result<(), TableError> {
        let time = self
            .labels
            .first()
            .map(|l| l.to_ascii_lowercase())
            .unwrap_or_default();
        if time != "time" && time != "time_s" {
            return Err(TableError::Header {
                path: self.origin.clone(),
                reason: format!(
                    "the first column must be 'time' (seconds), found '{}'",
                    self.labels.first().map(String::as_str).unwrap_or("")
                ),
            });
        }
        Ok(())
    }

    /// One data row at 1-based file line `line_number`: one finite number per label (empty
    /// trailing fields beyond them are dropped).
    fn parse_row(
        &self,
        line: &str,
        line_number: usize,
        separator: Option<char>,
    ) -> Result<Vec<f64>, TableError> {
        let mut fields = split_fields(line, separator);
        while fields.len() > self.labels.len() && fields.last().is_some_and(|f| f.is_empty()) {
            fields.pop();
        }
        if fields.len() != self.labels.len() {
            return Err(TableError::RowLength {
                path: self.origin.clone(),
                line: line_number,
                expected: self.labels.len(),
                found: fields.len(),
            });
        }
        let mut row = Vec::with_capacity(fields.len());
        for (field, label) in fields.iter().zip(&self.labels) {
            let value: f64 = field.parse().map_err(|_| TableError::NotANumber {
                path: self.origin.clone(),
                line: line_number,
                column: label.clone(),
                value: field.clone(),
            })?;
            if !value.is_finite() {
                return Err(TableError::NotFinite {
                    path: self.origin.clone(),
                    line: line_number,
                    column: label.clone(),
                    value,
                });
            }
            row.push(value);
        }
        Ok(row)
    }

    /// Index of the column labelled `label`.
    pub fn column(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }

    /// Times of the rows, s.
    pub fn times(&self) -> impl Iterator<Item = f64> + '_ {
        self.rows.iter().map(|r| r[0])
    }

    /// Appends a row (must have one value per label).
    pub fn push_row(&mut self, row: Vec<f64>) {
        debug_assert_eq!(row.len(), self.labels.len());
        self.rows.push(row);
    }

    /// The table as OpenSim storage text (version 1, tab-separated), readable by OpenSim's
    /// `TimeSeriesTable` and `Storage`.
    pub fn to_sto_string(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{}",
            if self.name.is_empty() {
                "gait-rl"
            } else {
                &self.name
            }
        );
        let _ = writeln!(out, "version=1");
        let _ = writeln!(out, "nRows={}", self.rows.len());
        let _ = writeln!(out, "nColumns={}", self.labels.len());
        let _ = writeln!(
            out,
            "inDegrees={}",
            if self.in_degrees { "yes" } else { "no" }
        );
        let _ = writeln!(out, "endheader");
        let _ = writeln!(out, "{}", self.labels.join("\t"));
        for row in &self.rows {
            let line: Vec<String> = row.iter().map(|v| format!("{v:.10e}")).collect();
            let _ = writeln!(out, "{}", line.join("\t"));
        }
        out
    }

    /// The table as CSV text.
    pub fn to_csv_string(&self) -> String {
        let mut out = self.labels.join(",");
        out.push('\n');
        for row in &self.rows {
            let line: Vec<String> = row.iter().map(|v| format!("{v:.10e}")).collect();
            out.push_str(&line.join(","));
            out.push('\n');
        }
        out
    }

    /// Writes the table, as CSV when `path` ends in `.csv`, else as OpenSim storage, creating
    /// missing parent directories.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let is_csv = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(
            path,
            if is_csv {
                self.to_csv_string()
            } else {
                self.to_sto_string()
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STO: &str = "demo\nversion=1\nnRows=2\nnColumns=3\ninDegrees=no\nendheader\ntime\ta\tb\t\n0\t1\t2\n0.01\t1.5\t2.5\n";

    #[test]
    fn reads_opensim_storage_with_trailing_tabs() {
        let t = Table::parse(STO, "demo.sto").unwrap();
        assert_eq!(t.labels, ["time", "a", "b"]);
        assert_eq!(t.rows[1], [0.01, 1.5, 2.5]);
        assert!(!t.in_degrees);
        assert_eq!(t.name, "demo");
    }

    #[test]
    fn round_trips_through_sto_and_csv() {
        let t = Table::parse(STO, "demo.sto").unwrap();
        let again = Table::parse(&t.to_sto_string(), "again.sto").unwrap();
        assert_eq!(again.rows, t.rows);
        let csv = Table::parse(&t.to_csv_string(), "again.csv").unwrap();
        assert_eq!(csv.rows, t.rows);
    }

    #[test]
    fn names_file_line_and_column_of_bad_values() {
        let err = Table::parse("time,hip\n0,0.1\n0.01,abc\n", "x.csv").unwrap_err();
        assert_eq!(
            err.to_string(),
            "x.csv:3: column 'hip' holds 'abc', expected a number"
        );
        let err = Table::parse("time,hip\n0,NaN\n", "x.csv").unwrap_err();
        assert!(
            err.to_string().contains("x.csv:2: column 'hip' is NaN"),
            "{err}"
        );
        let err = Table::parse("t,hip\n0,1\n", "x.csv").unwrap_err();
        assert!(
            err.to_string().contains("first column must be 'time'"),
            "{err}"
        );
    }
}
