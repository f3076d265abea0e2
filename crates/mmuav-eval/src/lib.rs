//! Scoring a submission against the truth, the way the challenge reads it: pose MSE = mean over
//! the truth rows of the squared 3-D Euclidean error (m²), RMSE = its square root, and type
//! accuracy = fraction of truth rows whose class is right.
//!
//! Matching: a prediction answers a truth row when it names the same sequence and its time is
//! the same or within `tolerance_us` (default 1 ms; third-party files lose trailing zeros or a
//! microsecond on the way through floats). The nearest one wins; exact matches first.
//!
//! Time differences are computed exactly ([`Timestamp::abs_diff`]), so rows however far apart
//! never wrap round into the tolerance. Positions must be finite: a non-finite one (which
//! `mmuav_io::csv::read_results` already refuses) is an [`EvalError::NonFinite`] naming the row.
//!
//! Missing predictions (no row, or a row with an empty Position/Classification) are never
//! skipped silently: they are listed, counted, and scored by the [`MissingPolicy`]: by default a
//! missing position counts as the rig's origin `[0, 0, 0]` and a missing class as wrong, the
//! penalty a submission without that row would earn.

use std::collections::BTreeMap;

use mmuav_core::{Point, Timestamp, UavType};
use mmuav_io::csv::ResultRow;

/// How rows that the prediction lacks are scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum MissingPolicy {
    /// Position taken as the rig's origin, class wrong (the default).
    #[default]
    Origin,
    /// Left out of MSE and accuracy (still listed and counted).
    Exclude,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EvalConfig {
    pub tolerance_us: i64,
    pub missing: MissingPolicy,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            tolerance_us: 1_000,
            missing: MissingPolicy::Origin,
        }
    }
}

/// A truth row that the prediction did not answer (fully).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MissingRow {
    pub sequence: String,
    pub t: String,
    pub position: bool,
    pub class: bool,
}

/// Scores of one sequence.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SequenceScore {
    pub sequence: String,
    pub rows: usize,
    pub missing: usize,
    pub mse: f64,
    pub rmse: f64,
    pub max_error: f64,
    pub accuracy: f64,
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalReport {
    pub config: EvalConfig,
    /// Truth rows with a position.
    pub rows: usize,
    /// Truth rows with a position scored (all of them with `Origin`).
    pub scored_rows: usize,
    pub mse: f64,
    pub rmse: f64,
    /// Truth rows with a class.
    pub class_rows: usize,
    pub accuracy: f64,
    /// Rows per true type (row, in [`UavType::index`] order) and predicted type (column);
    /// rows whose prediction has no class are not in it (they are listed as missing).
    pub confusion: [[usize; 4]; 4],
    /// Prediction rows matched within the tolerance but not exactly.
    pub inexact_matches: usize,
    pub missing: Vec<MissingRow>,
    /// Prediction rows that answer no truth row.
    pub extra_rows: usize,
    /// Prediction rows for a time that another row already answered.
    pub duplicate_rows: usize,
    pub per_sequence: Vec<SequenceScore>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EvalError {
    #[error("the truth has no row with a position")]
    EmptyTruth,
    /// A row whose position has a NaN or infinite coordinate (it could score nothing).
    #[error("{file} row {sequence} {t} has a non-finite position")]
    NonFinite {
        /// `"truth"` or `"prediction"`.
        file: &'static str,
        sequence: String,
        t: String,
    },
}

/// The first row of `rows` with a non-finite position, as an error.
fn check_finite(rows: &[ResultRow], file: &'static str) -> Result<(), EvalError> {
    let bad = rows.iter().find(|r| {
        r.position
            .is_some_and(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
    });
    match bad {
        Some(r) => Err(EvalError::NonFinite {
            file,
            sequence: r.sequence.clone(),
            t: r.t.to_string(),
        }),
        None => Ok(()),
    }
}

#[derive(Default)]
struct Acc {
    rows: usize,
    scored: usize,
    sq: f64,
    max: f64,
    class_rows: usize,
    class_scored: usize,
    correct: usize,
    confusion: [[usize; 4]; 4],
    missing: usize,
}

impl Acc {
    fn mse(&self) -> f64 {
        if self.scored == 0 {
            f64::NAN
        } else {
            self.sq / self.scored as f64
        }
    }
    fn accuracy(&self) -> f64 {
        if self.class_scored == 0 {
            f64::NAN
        } else {
            self.correct as f64 / self.class_scored as f64
        }
    }
}

/// Scores `pred` against `truth`.
pub fn evaluate(
    pred: &[ResultRow],
    truth: &[ResultRow],
    cfg: EvalConfig,
) -> Result<EvalReport, EvalError> {
    check_finite(truth, "truth")?;
    check_finite(pred, "prediction")?;
    // Predictions per sequence, sorted by time, first row of a time kept.
    let mut by_seq: BTreeMap<&str, Vec<(Timestamp, &ResultRow)>> = BTreeMap::new();
    for r in pred {
        by_seq
            .entry(r.sequence.as_str())
            .or_default()
            .push((r.t, r));
    }
    let mut duplicate_rows: usize = 0;
    for v in by_seq.values_mut() {
        v.sort_by_key(|(t, _)| *t);
        let before = v.len();
        v.dedup_by_key(|(t, _)| *t);
        duplicate_rows = duplicate_rows.saturating_add(before.saturating_sub(v.len()));
    }
    let mut used: BTreeMap<&str, Vec<bool>> = by_seq
        .iter()
        .map(|(k, v)| (*k, vec![false; v.len()]))
        .collect();

    let mut total = Acc::default();
    let mut per: BTreeMap<&str, Acc> = BTreeMap::new();
    let mut missing = Vec::new();
    let mut inexact: usize = 0;
    for tr in truth {
        let cands = by_seq
            .get(tr.sequence.as_str())
            .map_or(&[][..], |v| v.as_slice());
        let found = nearest(cands, tr.t, cfg.tolerance_us);
        let m = found.and_then(|i| cands.get(i).map(|(t, r)| (i, *t, *r)));
        if let Some((i, t, _)) = m {
            if t != tr.t {
                inexact = inexact.saturating_add(1);
            }
            if let Some(u) = used
                .get_mut(tr.sequence.as_str())
                .and_then(|u| u.get_mut(i))
            {
                *u = true;
            }
        }
        let pred_pos = m.and_then(|(_, _, r)| r.position);
        let pred_class = m.and_then(|(_, _, r)| r.class);
        let lacks_pos = tr.position.is_some() && pred_pos.is_none();
        let lacks_class = tr.class.is_some() && pred_class.is_none();
        let seq = per.entry(tr.sequence.as_str()).or_default();
        if lacks_pos || lacks_class {
            missing.push(MissingRow {
                sequence: tr.sequence.clone(),
                t: tr.t.to_string(),
                position: lacks_pos,
                class: lacks_class,
            });
            seq.missing = seq.missing.saturating_add(1);
            total.missing = total.missing.saturating_add(1);
        }
        for acc in [&mut total, &mut *seq] {
            if let Some(tp) = tr.position {
                acc.rows = acc.rows.saturating_add(1);
                let p = match (pred_pos, cfg.missing) {
                    (Some(p), _) => Some(p),
                    (None, MissingPolicy::Origin) => Some(Point::origin()),
                    (None, MissingPolicy::Exclude) => None,
                };
                if let Some(p) = p {
                    let e2 = (p - tp).norm_squared();
                    acc.sq += e2;
                    acc.scored = acc.scored.saturating_add(1);
                    acc.max = acc.max.max(e2.sqrt());
                }
            }
            if let (Some(tc), Some(pc)) = (tr.class, pred_class) {
                acc.confusion[usize::from(tc.index())][usize::from(pc.index())] += 1;
            }
            if let Some(tc) = tr.class {
                acc.class_rows = acc.class_rows.saturating_add(1);
                if pred_class.is_some() || cfg.missing == MissingPolicy::Origin {
                    acc.class_scored = acc.class_scored.saturating_add(1);
                    if pred_class == Some(tc) {
                        acc.correct = acc.correct.saturating_add(1);
                    }
                }
            }
        }
    }
    if total.rows == 0 {
        return Err(EvalError::EmptyTruth);
    }
    let extra_rows = used.values().flatten().filter(|u| !**u).count();
    let per_sequence = per
        .iter()
        .map(|(name, a)| SequenceScore {
            sequence: name.to_string(),
            rows: a.rows,
            missing: a.missing,
            mse: a.mse(),
            rmse: a.mse().sqrt(),
            max_error: a.max,
            accuracy: a.accuracy(),
        })
        .collect();
    Ok(EvalReport {
        config: cfg,
        rows: total.rows,
        scored_rows: total.scored,
        mse: total.mse(),
        rmse: total.mse().sqrt(),
        class_rows: total.class_rows,
        accuracy: total.accuracy(),
        confusion: total.confusion,
        inexact_matches: inexact,
        missing,
        extra_rows,
        duplicate_rows,
        per_sequence,
    })
}

/// Index of the prediction nearest to `t` within the tolerance (exact first, then the earlier).
/// The distance is exact in `u64`, so no gap wraps into the tolerance; a negative tolerance
/// matches nothing.
fn nearest(cands: &[(Timestamp, &ResultRow)], t: Timestamp, tol_us: i64) -> Option<usize> {
    let tol_us = u64::try_from(tol_us).ok()?;
    let i = cands.partition_point(|(ct, _)| *ct < t);
    let mut best: Option<(u64, usize)> = None;
    for j in [i.checked_sub(1), Some(i)].into_iter().flatten() {
        if let Some((ct, _)) = cands.get(j) {
            let d = ct.abs_diff(t);
            if d <= tol_us && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, j));
            }
        }
    }
    best.map(|(_, j)| j)
}

impl EvalReport {
    /// A human-readable summary and per-sequence table.
    pub fn to_table(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "pose MSE   {:.4} m²   (RMSE {:.4} m, {} of {} rows scored)",
            self.mse, self.rmse, self.scored_rows, self.rows
        );
        let _ = writeln!(
            s,
            "type acc   {:.4}      ({} rows with a class)",
            self.accuracy, self.class_rows
        );
        if self.confusion.iter().flatten().any(|&n| n > 0) {
            let _ = writeln!(s, "confusion  rows: true type, columns: predicted");
            let _ = write!(s, "{:>12}", "");
            for t in UavType::ALL {
                let _ = write!(s, " {:>9}", t.name());
            }
            let _ = writeln!(s);
            for (t, row) in UavType::ALL.iter().zip(&self.confusion) {
                let _ = write!(s, "{:>12}", t.name());
                for n in row {
                    let _ = write!(s, " {n:>9}");
                }
                let _ = writeln!(s);
            }
        }
        let policy = match self.config.missing {
            MissingPolicy::Origin => "scored as position [0, 0, 0] and a wrong class",
            MissingPolicy::Exclude => "left out of the scores",
        };
        let _ = writeln!(s, "missing    {} rows ({policy})", self.missing.len());
        let _ = writeln!(
            s,
            "matching   {} inexact (within {} µs), {} extra, {} duplicate prediction rows",
            self.inexact_matches, self.config.tolerance_us, self.extra_rows, self.duplicate_rows
        );
        let _ = writeln!(
            s,
            "\n{:<12} {:>6} {:>8} {:>10} {:>9} {:>9} {:>8}",
            "sequence", "rows", "missing", "MSE m²", "RMSE m", "max m", "acc"
        );
        for q in &self.per_sequence {
            let _ = writeln!(
                s,
                "{:<12} {:>6} {:>8} {:>10.4} {:>9.4} {:>9.3} {:>8.3}",
                q.sequence, q.rows, q.missing, q.mse, q.rmse, q.max_error, q.accuracy
            );
        }
        if !self.missing.is_empty() {
            let _ = writeln!(s, "\nmissing rows:");
            for m in self.missing.iter().take(50) {
                let what = match (m.position, m.class) {
                    (true, true) => "position and class",
                    (true, false) => "position",
                    _ => "class",
                };
                let _ = writeln!(s, "  {} {} ({what})", m.sequence, m.t);
            }
            if self.missing.len() > 50 {
                let _ = writeln!(s, "  … and {} more", self.missing.len().saturating_sub(50));
            }
        }
        s
    }
}
