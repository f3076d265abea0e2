//! The challenge's CSV files: the query file (`test_timestamps.csv`), the truth file (same
//! four columns, filled in) and the submission (`mmaud_results.csv`).
//!
//! Format: header `Sequence,Timestamp,Position,Classification`, rows such as
//! `seq0001,1706255621.600227,"[x, y, z]",2`. Position and Classification may be empty (the
//! query file). Timestamps are parsed exactly to microseconds; a third-party file whose stems lost
//! trailing zeros (`1706255621.71419`) parses to the padded value, and matching against other
//! rows tolerates a small difference (see `mmuav-eval`). Every malformed row is an error naming
//! the file and line.

use std::io::Write;
use std::path::Path;

use mmuav_core::{Point, Timestamp, UavType};

use crate::{atomic, IoError};

/// The header every challenge CSV starts with.
pub const HEADER: [&str; 4] = ["Sequence", "Timestamp", "Position", "Classification"];

/// One row of a query, truth or submission file.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultRow {
    pub sequence: String,
    pub t: Timestamp,
    pub position: Option<Point>,
    pub class: Option<UavType>,
}

/// Formats a position as the challenge writes it: `[x, y, z]`. Rust's shortest round-trip
/// float formatting keeps every digit needed to read the same f64 back.
pub fn format_position(p: &Point) -> String {
    format!("[{:?}, {:?}, {:?}]", p.x, p.y, p.z)
}

/// Parses `[x, y, z]` (brackets optional, commas or whitespace between numbers).
pub fn parse_position(text: &str) -> Result<Option<Point>, String> {
    let s = text.trim();
    if s.is_empty() {
        return Ok(None);
    }
    let inner = s
        .strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .unwrap_or(s);
    // Three numbers, no more: read without collecting (this runs once per row of files of
    // millions of rows).
    let mut parts = inner
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|p| !p.is_empty());
    let (Some(x), Some(y), Some(z), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(format!("position {text:?} does not have three numbers"));
    };
    let num = |v: &str| {
        v.parse::<f64>()
            .map_err(|_| format!("position {text:?}: {v:?} is not a number"))
    };
    let (x, y, z) = (num(x)?, num(y)?, num(z)?);
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        return Err(format!("position {text:?} is not finite"));
    }
    Ok(Some(Point::new(x, y, z)))
}

/// Reads a query, truth or submission CSV.
pub fn read_results(path: &Path) -> Result<Vec<ResultRow>, IoError> {
    let mut rows = Vec::new();
    read_each(path, |_, r| rows.push(r))?;
    Ok(rows)
}

/// A truth CSV as read by [`read_truth`]: every row, and which of them lack a position.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    pub rows: Vec<ResultRow>,
    /// The file's line numbers of the rows with an empty Position (they cannot be scored for
    /// pose; a scorer reports them rather than dropping them silently).
    pub lines_without_position: Vec<u64>,
}

impl Truth {
    /// A one-line note on the rows without a position, `None` where every row has one.
    pub fn position_note(&self, path: &Path) -> Option<String> {
        let n = self.lines_without_position.len();
        let first = self.lines_without_position.first()?;
        Some(format!(
            "{}: {n} of {} truth rows have an empty Position (first on line {first}); they are not scored for pose",
            path.display(),
            self.rows.len()
        ))
    }
}

/// Reads a truth CSV: like [`read_results`], and the file must hold at least one row with a
/// position (a header-only or position-less truth file is an error naming the file); the rows
/// with an empty Position are counted in [`Truth::lines_without_position`].
pub fn read_truth(path: &Path) -> Result<Truth, IoError> {
    let mut rows = Vec::new();
    let mut lines_without_position = Vec::new();
    read_each(path, |line, r| {
        if r.position.is_none() {
            lines_without_position.push(line);
        }
        rows.push(r);
    })?;
    let err = |reason: String| IoError::Csv {
        path: path.to_path_buf(),
        line: 1,
        reason,
    };
    if rows.is_empty() {
        return Err(err("a truth file with no rows after the header".into()));
    }
    if lines_without_position.len() == rows.len() {
        return Err(err(format!(
            "none of the truth file's {} rows has a Position",
            rows.len()
        )));
    }
    Ok(Truth {
        rows,
        lines_without_position,
    })
}

/// Each row of a challenge CSV with its line number, in order, handed to `row`. One record
/// buffer serves every row.
fn read_each(path: &Path, mut row: impl FnMut(u64, ResultRow)) -> Result<(), IoError> {
    let mut rdr = ::csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(::csv::Trim::All)
        .from_reader(crate::file::open_regular(path)?);
    let header = rdr.headers().map_err(|e| csv_err(path, &e, 1))?.clone();
    let got: Vec<&str> = header
        .iter()
        .map(|h| h.trim_start_matches('\u{feff}'))
        .collect();
    if got != HEADER {
        return Err(IoError::Csv {
            path: path.to_path_buf(),
            line: 1,
            reason: format!("header {got:?} is not {HEADER:?}"),
        });
    }
    let mut rec = ::csv::StringRecord::new();
    while rdr
        .read_record(&mut rec)
        .map_err(|e| csv_err(path, &e, 0))?
    {
        let line = rec.position().map_or(0, |p| p.line());
        let bad = |reason: String| IoError::Csv {
            path: path.to_path_buf(),
            line,
            reason,
        };
        if rec.len() != 4 {
            return Err(bad(format!("{} fields, expected 4", rec.len())));
        }
        let field = |i: usize| rec.get(i).unwrap_or_default();
        let sequence = field(0).to_string();
        if sequence.is_empty() {
            return Err(bad("empty Sequence".into()));
        }
        let t = Timestamp::parse(field(1)).map_err(|e| bad(e.to_string()))?;
        let position = parse_position(field(2)).map_err(bad)?;
        let class = match field(3) {
            "" => None,
            c => {
                let i: i64 = c
                    .parse()
                    .map_err(|_| bad(format!("Classification {c:?} is not an integer")))?;
                Some(UavType::from_index(i).map_err(|e| bad(e.to_string()))?)
            }
        };
        row(
            line,
            ResultRow {
                sequence,
                t,
                position,
                class,
            },
        );
    }
    Ok(())
}

fn csv_err(path: &Path, e: &::csv::Error, fallback_line: u64) -> IoError {
    let line = e.position().map_or(fallback_line, |p| p.line());
    IoError::Csv {
        path: path.to_path_buf(),
        line,
        reason: e.to_string(),
    }
}

/// Writes rows in the challenge format, atomically.
pub fn write_results(path: &Path, rows: &[ResultRow]) -> Result<(), IoError> {
    atomic::write_atomic(path, |w| {
        writeln!(w, "{}", HEADER.join(","))?;
        for r in rows {
            let pos = r
                .position
                .as_ref()
                .map(|p| format!("\"{}\"", format_position(p)))
                .unwrap_or_default();
            let class = r.class.map(|c| c.index().to_string()).unwrap_or_default();
            writeln!(w, "{},{},{},{}", r.sequence, r.t, pos, class)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_challenge_format_and_reads_it_back() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.csv");
        let rows = vec![
            ResultRow {
                sequence: "seq0001".into(),
                t: Timestamp::parse("1706255621.600227").unwrap(),
                position: Some(Point::new(1.5, -0.25, 3.0)),
                class: Some(UavType::M300),
            },
            ResultRow {
                sequence: "seq0002".into(),
                t: Timestamp::from_micros(5),
                position: None,
                class: None,
            },
        ];
        write_results(&p, &rows).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            text,
            "Sequence,Timestamp,Position,Classification\nseq0001,1706255621.600227,\"[1.5, -0.25, 3.0]\",2\nseq0002,0.000005,,\n"
        );
        assert_eq!(read_results(&p).unwrap(), rows);
    }

    #[test]
    fn position_parsing() {
        assert_eq!(
            parse_position(" [1, 2.5,-3e-1] ").unwrap(),
            Some(Point::new(1.0, 2.5, -0.3))
        );
        assert_eq!(parse_position("").unwrap(), None);
        assert!(parse_position("[1, 2]").is_err());
        assert!(parse_position("[1, x, 2]").is_err());
        assert!(parse_position("[nan, 1, 2]").is_err());
    }
}
