//! The scorer against a case computed by hand, read from CSV text as a user would give it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::Path;

use mmuav_eval::{evaluate, EvalConfig, MissingPolicy};
use mmuav_io::csv::read_results;

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `dir/name`: a CSV of one row of seq0001 at time `t` (as written), at [1, 2, 3], class 2.
fn one_row_csv(dir: &Path, name: &str, t: &str) -> std::path::PathBuf {
    let text =
        format!("Sequence,Timestamp,Position,Classification\nseq0001,{t},\"[1.0, 2.0, 3.0]\",2\n");
    write(dir, name, &text)
}

const TRUTH: &str = "Sequence,Timestamp,Position,Classification
seq0001,1706255621.600227,\"[1.0, 2.0, 3.0]\",2
seq0001,1706255621.714190,\"[0.0, 0.0, 10.0]\",2
seq0001,1706255621.800000,\"[5.0, 5.0, 5.0]\",2
seq0002,1706255700.100000,\"[0.0, 3.0, 4.0]\",0
";

// Row 2's stem lost its trailing zero; row 3's is one microsecond off; seq0002 is missing.
const PRED: &str = "Sequence,Timestamp,Position,Classification
seq0001,1706255621.600227,\"[2.0, 2.0, 3.0]\",2
seq0001,1706255621.71419,\"[0.0, 3.0, 6.0]\",1
seq0001,1706255621.800001,\"[5.0, 5.0, 5.0]\",2
seq0003,1706255621.800001,\"[5.0, 5.0, 5.0]\",2
";

#[test]
fn matches_a_hand_computed_case() {
    let d = tempfile::tempdir().unwrap();
    let truth = read_results(&write(d.path(), "t.csv", TRUTH)).unwrap();
    let pred = read_results(&write(d.path(), "p.csv", PRED)).unwrap();
    let r = evaluate(&pred, &truth, EvalConfig::default()).unwrap();
    // Squared errors: 1, 3²+4² = 25, 0, and the missing seq0002 row scored at the origin: 3²+4² = 25.
    assert_eq!(r.rows, 4);
    assert_eq!(r.mse, (1.0 + 25.0 + 0.0 + 25.0) / 4.0);
    assert_eq!(r.rmse, (51.0f64 / 4.0).sqrt());
    // Classes: right, wrong, right, missing (wrong).
    assert_eq!(r.accuracy, 0.5);
    // M300 (2) twice as M300, once as M30 (1); the missing Mavic 3 row is not in the matrix.
    let mut want = [[0usize; 4]; 4];
    want[2][2] = 2;
    want[2][1] = 1;
    assert_eq!(r.confusion, want);
    let table = r.to_table();
    assert!(table.contains("confusion"), "{table}");
    assert_eq!(
        r.inexact_matches, 1,
        "only the microsecond-off row is inexact; the lost zero parses exactly"
    );
    assert_eq!(r.missing.len(), 1);
    assert_eq!(r.missing[0].sequence, "seq0002");
    assert_eq!(r.extra_rows, 1);
    let s1 = &r.per_sequence[0];
    assert_eq!(
        (s1.sequence.as_str(), s1.rows, s1.missing),
        ("seq0001", 3, 0)
    );
    assert_eq!(s1.mse, 26.0 / 3.0);
    assert_eq!(s1.max_error, 5.0);
    assert!((s1.accuracy - 2.0 / 3.0).abs() < 1e-15);

    let ex = evaluate(
        &pred,
        &truth,
        EvalConfig {
            missing: MissingPolicy::Exclude,
            ..EvalConfig::default()
        },
    )
    .unwrap();
    assert_eq!(ex.scored_rows, 3);
    assert_eq!(ex.mse, 26.0 / 3.0);
    assert!((ex.accuracy - 2.0 / 3.0).abs() < 1e-15);
    assert_eq!(ex.missing.len(), 1, "excluded rows are still listed");
}

#[test]
fn tolerance_is_respected() {
    let d = tempfile::tempdir().unwrap();
    let truth = read_results(&write(d.path(), "t.csv", TRUTH)).unwrap();
    let late = PRED.replace("1706255621.800001", "1706255621.802000");
    let pred = read_results(&write(d.path(), "p.csv", &late)).unwrap();
    let r = evaluate(&pred, &truth, EvalConfig::default()).unwrap();
    assert_eq!(r.missing.len(), 2, "2 ms off is beyond the 1 ms tolerance");
    let r = evaluate(
        &pred,
        &truth,
        EvalConfig {
            tolerance_us: 5_000,
            ..EvalConfig::default()
        },
    )
    .unwrap();
    assert_eq!(r.missing.len(), 1);
}

#[test]
fn perfect_prediction_scores_zero_and_duplicates_are_counted() {
    let d = tempfile::tempdir().unwrap();
    let truth = read_results(&write(d.path(), "t.csv", TRUTH)).unwrap();
    let mut twice = truth.clone();
    twice.push(truth[0].clone());
    let r = evaluate(&twice, &truth, EvalConfig::default()).unwrap();
    assert_eq!(
        (r.mse, r.accuracy, r.missing.len(), r.duplicate_rows),
        (0.0, 1.0, 0, 1)
    );
    assert!(r.to_table().contains("seq0002"));
}

/// A prediction at the far negative end of the time range and a truth row at the far positive
/// end are 2^64 - 2 µs apart: no tolerance may match them (a wrapping difference once made this
/// an inexact match within 1 ms scoring MSE 0).
#[test]
fn rows_at_opposite_ends_of_time_never_match() {
    let d = tempfile::tempdir().unwrap();
    let truth = read_results(&one_row_csv(d.path(), "t.csv", "9223372036854.775807")).unwrap();
    let pred = read_results(&one_row_csv(d.path(), "p.csv", "-9223372036854.775807")).unwrap();
    for tolerance_us in [1_000, i64::MAX] {
        let r = evaluate(
            &pred,
            &truth,
            EvalConfig {
                tolerance_us,
                ..EvalConfig::default()
            },
        )
        .unwrap();
        assert_eq!(r.inexact_matches, 0, "tolerance {tolerance_us}");
        assert_eq!(r.missing.len(), 1);
        assert_eq!(r.missing[0].t, "9223372036854.775807");
        assert!(r.missing[0].position && r.missing[0].class);
        assert_eq!(r.extra_rows, 1);
        // Scored at the origin: 1 + 4 + 9.
        assert_eq!(r.mse, 14.0);
        assert_eq!(r.accuracy, 0.0);
        let table = r.to_table();
        assert!(table.contains("missing    1 rows"), "{table}");
        assert!(table.contains("0 inexact"), "{table}");
    }
    // The other way round, and at i64::MIN µs itself.
    let truth_lo = read_results(&one_row_csv(d.path(), "t2.csv", "-9223372036854.775808")).unwrap();
    let pred_hi = read_results(&one_row_csv(d.path(), "p2.csv", "9223372036854.775807")).unwrap();
    let cfg = EvalConfig {
        tolerance_us: i64::MAX,
        ..EvalConfig::default()
    };
    let r = evaluate(&pred_hi, &truth_lo, cfg).unwrap();
    assert_eq!((r.missing.len(), r.extra_rows, r.mse), (1, 1, 14.0));
    // Equal extreme times still match exactly.
    let r = evaluate(&truth_lo, &truth_lo, EvalConfig::default()).unwrap();
    assert_eq!((r.missing.len(), r.inexact_matches, r.mse), (0, 0, 0.0));
}

#[test]
fn a_time_beyond_i64_microseconds_is_a_named_error() {
    let d = tempfile::tempdir().unwrap();
    let p = one_row_csv(d.path(), "t.csv", "9223372036854.775808");
    let msg = read_results(&p).unwrap_err().to_string();
    assert!(msg.contains("out of range"), "{msg}");
    assert!(msg.contains("9223372036854.775808"), "{msg}");
}

#[test]
fn a_non_finite_position_is_a_named_error() {
    use mmuav_core::{Point, Timestamp};
    use mmuav_eval::EvalError;
    use mmuav_io::csv::ResultRow;
    let row = |x: f64| ResultRow {
        sequence: "seq0001".into(),
        t: Timestamp::from_micros(5),
        position: Some(Point::new(x, 0.0, 0.0)),
        class: None,
    };
    let good = [row(1.0)];
    let err = evaluate(&[row(f64::NAN)], &good, EvalConfig::default()).unwrap_err();
    assert_eq!(
        err,
        EvalError::NonFinite {
            file: "prediction",
            sequence: "seq0001".into(),
            t: "0.000005".into(),
        }
    );
    let err = evaluate(&good, &[row(f64::INFINITY)], EvalConfig::default()).unwrap_err();
    assert!(
        err.to_string().contains("truth row seq0001 0.000005"),
        "{err}"
    );
    // The CSV reader refuses such a row before it gets here, naming the line.
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "p.csv",
        "Sequence,Timestamp,Position,Classification\nseq0001,1.0,\"[NaN, 0, 0]\",2\n",
    );
    let msg = read_results(&p).unwrap_err().to_string();
    assert!(msg.contains("not finite"), "{msg}");
}
