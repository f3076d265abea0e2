//! A corpus of bad inputs: each one gives an error that names the file and the problem, or a
//! counted skip. Nothing panics. The files are built byte by byte here, independently of the
//! crate's own writer.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::fs;

mod common;

use common::{assert_names, write};
use mmuav_core::Modality;
use mmuav_io::{npy, Dataset, Sequence};

fn npy_bytes(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
    mmuav_io::npy::raw_v1(descr, fortran, shape, data)
}

fn le(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn truncated_file() {
    let d = tempfile::tempdir().unwrap();
    let mut b = npy_bytes("<f8", false, "(4, 3)", &le(&[1.0; 12]));
    b.truncate(b.len() - 20);
    let p = write(d.path(), "1.0.npy", &b);
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "truncated");
    // Cut inside the header too.
    let p = write(d.path(), "2.0.npy", &b[..30]);
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "not a valid .npy");
}

#[test]
fn wrong_magic() {
    let d = tempfile::tempdir().unwrap();
    let mut b = npy_bytes("<f8", false, "(1, 3)", &le(&[1.0, 2.0, 3.0]));
    b[1] = b'X';
    let p = write(d.path(), "1.0.npy", &b);
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "not a valid .npy");
    let p = write(d.path(), "3.0.npy", b"hello, not numpy at all");
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "not a valid .npy");
}

#[test]
fn big_endian_and_float32_are_read() {
    let d = tempfile::tempdir().unwrap();
    let be: Vec<u8> = [1.5f64, -2.0, 3.25]
        .iter()
        .flat_map(|x| x.to_be_bytes())
        .collect();
    let p = write(d.path(), "1.0.npy", &npy_bytes(">f8", false, "(1, 3)", &be));
    let c = npy::read_points(&p).unwrap();
    assert_eq!(c.points, vec![mmuav_core::Point::new(1.5, -2.0, 3.25)]);
    let f32s: Vec<u8> = [1.5f32, -2.0, 3.25, 0.0, 0.0, 0.0]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let p = write(
        d.path(),
        "2.0.npy",
        &npy_bytes("<f4", false, "(2, 3)", &f32s),
    );
    let c = npy::read_points(&p).unwrap();
    assert_eq!(c.points.len(), 1);
    assert!(c.notes.float32);
    assert_eq!(c.notes.padding_rows, 1);
}

#[test]
fn fortran_order_is_transposed() {
    let d = tempfile::tempdir().unwrap();
    // Two points (1,2,3) and (4,5,6) stored column by column.
    let p = write(
        d.path(),
        "1.0.npy",
        &npy_bytes("<f8", true, "(2, 3)", &le(&[1.0, 4.0, 2.0, 5.0, 3.0, 6.0])),
    );
    let c = npy::read_points(&p).unwrap();
    assert_eq!(
        c.points,
        vec![
            mmuav_core::Point::new(1.0, 2.0, 3.0),
            mmuav_core::Point::new(4.0, 5.0, 6.0)
        ]
    );
}

#[test]
fn wrong_shapes() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "1.0.npy",
        &npy_bytes("<f8", false, "(3, 2)", &le(&[1.0; 6])),
    );
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "shape");
    let p = write(
        d.path(),
        "2.0.npy",
        &npy_bytes("<f8", false, "(6,)", &le(&[1.0; 6])),
    );
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "shape");
    let p = write(
        d.path(),
        "3.0.npy",
        &npy_bytes("<f8", false, "(2, 3)", &le(&[1.0; 6])),
    );
    assert_names(&npy::read_position(&p).unwrap_err(), &p, "shape");
    let p = write(
        d.path(),
        "4.0.npy",
        &npy_bytes("<i8", false, "(2,)", &[0u8; 16]),
    );
    assert_names(&npy::read_class(&p).unwrap_err(), &p, "one element");
    let p = write(
        d.path(),
        "5.0.npy",
        &npy_bytes("<f8", false, "(1,)", &le(&[2.0])),
    );
    assert_names(&npy::read_class(&p).unwrap_err(), &p, "integer");
    let p = write(
        d.path(),
        "6.0.npy",
        &npy_bytes("<i8", false, "(1,)", &7i64.to_le_bytes()),
    );
    assert_names(&npy::read_class(&p).unwrap_err(), &p, "not one of");
    let p = write(
        d.path(),
        "7.0.npy",
        &npy_bytes("<U3", false, "(1, 3)", &[0u8; 36]),
    );
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "dtype");
}

#[test]
fn extra_columns_and_empty_shapes() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "1.0.npy",
        &npy_bytes("<f8", false, "(1, 4)", &le(&[1.0, 2.0, 3.0, 99.0])),
    );
    let c = npy::read_points(&p).unwrap();
    assert_eq!(c.points, vec![mmuav_core::Point::new(1.0, 2.0, 3.0)]);
    assert_eq!(c.notes.extra_columns, 1);
    for shape in ["(0,)", "(0, 3)"] {
        let p = write(d.path(), "2.0.npy", &npy_bytes("<f8", false, shape, &[]));
        assert!(npy::read_points(&p).unwrap().points.is_empty());
    }
}

#[test]
fn nan_rows_are_dropped_and_counted() {
    let d = tempfile::tempdir().unwrap();
    let v = [
        1.0,
        2.0,
        3.0,
        f64::NAN,
        0.0,
        1.0,
        4.0,
        f64::INFINITY,
        1.0,
        0.0,
        0.0,
        0.0,
    ];
    let p = write(
        d.path(),
        "1.0.npy",
        &npy_bytes("<f8", false, "(4, 3)", &le(&v)),
    );
    let c = npy::read_points(&p).unwrap();
    assert_eq!(c.points.len(), 1);
    assert_eq!(c.notes.non_finite_rows, 2);
    assert_eq!(c.notes.padding_rows, 1);
    let p = write(
        d.path(),
        "2.0.npy",
        &npy_bytes("<f8", false, "(3,)", &le(&[1.0, f64::NAN, 2.0])),
    );
    assert_names(&npy::read_position(&p).unwrap_err(), &p, "non-finite");
}

#[test]
fn odd_file_names_are_counted_skips() {
    let d = tempfile::tempdir().unwrap();
    let lidar = d.path().join("lidar_360");
    fs::create_dir(&lidar).unwrap();
    let good = npy_bytes("<f8", false, "(1, 3)", &le(&[1.0, 2.0, 3.0]));
    write(&lidar, "1706255621.600227.npy", &good);
    write(&lidar, "1706255621.6002270.npy", &good); // 7 decimals
    write(&lidar, "frame_001.npy", &good);
    write(&lidar, "1706255621.7.npy", &good);
    write(&lidar, "1706255621.700000.npy", &good); // duplicate time of the line above
    write(&lidar, "notes.txt", b"x");
    write(&lidar, ".DS_Store", b"x");
    let seq = Sequence::open(d.path()).unwrap();
    let frames = seq.frames(Modality::Lidar360);
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1].t.to_string(), "1706255621.700000");
    let skipped: Vec<_> = seq.skipped().collect();
    assert_eq!(skipped.len(), 5, "{skipped:?}");
    assert!(skipped.iter().any(|s| s.reason.contains("same time")));
    assert!(skipped
        .iter()
        .any(|s| s.path.ends_with("frame_001.npy") && s.reason.contains("not a timestamp")));
}

#[test]
fn empty_and_missing_modality_folders() {
    let d = tempfile::tempdir().unwrap();
    // No modality folder at all: a clear layout error.
    let err = Sequence::open(d.path()).unwrap_err();
    assert_names(&err, d.path(), "no modality folder");
    let err = Dataset::open(d.path()).unwrap_err();
    assert_names(&err, d.path(), "no sequence folders");
    // A missing path.
    let missing = d.path().join("nope");
    assert_names(
        &Dataset::open(&missing).unwrap_err(),
        &missing,
        "no such file",
    );
    // An empty modality folder is an empty stream; absent ones are absent.
    fs::create_dir(d.path().join("livox_avia")).unwrap();
    fs::create_dir(d.path().join("gt")).unwrap();
    let seq = Sequence::open(d.path()).unwrap();
    assert!(seq.has(Modality::Avia) && seq.frames(Modality::Avia).is_empty());
    assert!(
        seq.has(Modality::GroundTruth),
        "gt/ is the alias of ground_truth/"
    );
    assert!(!seq.has(Modality::Lidar360));
    assert!(seq.load_points(Modality::Lidar360).unwrap().0.is_empty());
}

#[test]
fn corrupt_frame_inside_a_sequence_names_it() {
    let d = tempfile::tempdir().unwrap();
    let lidar = d.path().join("lidar_360");
    fs::create_dir(&lidar).unwrap();
    write(
        &lidar,
        "1.000000.npy",
        &npy_bytes("<f8", false, "(1, 3)", &le(&[1.0, 2.0, 3.0])),
    );
    let bad = write(&lidar, "2.000000.npy", b"\x93NUMPY garbage");
    let seq = Sequence::open(d.path()).unwrap();
    assert_names(
        &seq.load_points(Modality::Lidar360).unwrap_err(),
        &bad,
        "not a valid .npy",
    );
}

#[test]
fn malformed_csv_rows() {
    let d = tempfile::tempdir().unwrap();
    let h = "Sequence,Timestamp,Position,Classification\n";
    let cases = [
        (
            "bad_header.csv",
            "Seq,Time,Pos,Class\nseq0001,1.0,,\n".to_string(),
            "line 1",
            "header",
        ),
        (
            "bad_time.csv",
            format!("{h}seq0001,1.0,,\nseq0001,12:00,,\n"),
            "line 3",
            "timestamp",
        ),
        (
            "bad_pos.csv",
            format!("{h}seq0001,1.0,\"[1, 2]\",0\n"),
            "line 2",
            "three numbers",
        ),
        (
            "bad_class.csv",
            format!("{h}seq0001,1.0,\"[1, 2, 3]\",x\n"),
            "line 2",
            "integer",
        ),
        (
            "bad_class_range.csv",
            format!("{h}seq0001,1.0,\"[1, 2, 3]\",9\n"),
            "line 2",
            "not one of",
        ),
        (
            "short_row.csv",
            format!("{h}seq0001,1.0\n"),
            "line 2",
            "fields",
        ),
        (
            "no_seq.csv",
            format!("{h},1.0,,\n"),
            "line 2",
            "empty sequence",
        ),
    ];
    for (name, text, line, needle) in cases {
        let p = write(d.path(), name, text.as_bytes());
        let msg = mmuav_io::csv::read_results(&p).unwrap_err().to_string();
        assert!(
            msg.contains(&p.display().to_string()) && msg.contains(line),
            "{name}: {msg}"
        );
        assert!(msg.to_lowercase().contains(needle), "{name}: {msg}");
    }
}
