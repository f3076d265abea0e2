//! Hostile inputs found by a mutation campaign (issue 12): zero-size and overflowing shapes,
//! headers that declare more than the file holds, frames that are not regular files (a FIFO
//! would block forever), oversized frames, a modality "folder" that is a file, and truth CSVs
//! without rows or positions. Each one is an error naming the file, a counted skip or an empty
//! cloud; nothing panics or blocks. The files are written byte by byte here.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::fs;

mod common;

use common::{assert_names, mkfifo, write};
use mmuav_core::Modality;
use mmuav_io::{csv, file, npy, Sequence};

fn npy_bytes(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    npy::raw_v1(descr, false, shape, data)
}

#[test]
fn zero_size_shapes_are_empty_clouds() {
    let d = tempfile::tempdir().unwrap();
    for (i, shape) in ["(0, 0)", "(0, 1)", "(0, 3)", "(0, 7)"].iter().enumerate() {
        let p = write(
            d.path(),
            &format!("{i}.0.npy"),
            &npy_bytes("<f8", shape, &[]),
        );
        let c = npy::read_points(&p).unwrap_or_else(|e| panic!("{shape}: {e}"));
        assert!(c.points.is_empty(), "{shape}");
        assert_eq!(c.notes.stored_rows, 0, "{shape}");
    }
}

#[test]
fn overflowing_and_zero_column_shapes_are_named_errors() {
    let d = tempfile::tempdir().unwrap();
    // 8 * 2^61 wraps to 0 in usize: the chunk width the old reader panicked on.
    for shape in ["(0, 2305843009213693952)", "(0, 65537)"] {
        let p = write(d.path(), "1.0.npy", &npy_bytes("<f8", shape, &[]));
        assert_names(&npy::read_points(&p).unwrap_err(), &p, "shape");
    }
    // Rows with zero columns: no data, but no x, y, z either.
    let p = write(d.path(), "2.0.npy", &npy_bytes("<f8", "(5, 0)", &[]));
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "shape");
    // rows * cols * 8 overflows u64: a named error, not a wrap that matches a short file.
    let p = write(
        d.path(),
        "3.0.npy",
        &npy_bytes("<f8", "(4611686018427387904, 4)", &[0; 32]),
    );
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "too large");
    // A huge row count over a short data block.
    let p = write(
        d.path(),
        "4.0.npy",
        &npy_bytes("<f8", "(1000000000, 3)", &[0; 24]),
    );
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "truncated");
}

#[test]
fn header_length_beyond_the_file_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    // Version 2.0: a u32 header length of ~4 GiB in a 20-byte file.
    let mut b = b"\x93NUMPY\x02\x00".to_vec();
    b.extend_from_slice(&u32::MAX.to_le_bytes());
    b.extend_from_slice(b"{'descr'");
    let p = write(d.path(), "1.0.npy", &b);
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "header declares");
    let p = write(d.path(), "gt.npy", &b);
    assert_names(&npy::read_position(&p).unwrap_err(), &p, "header declares");
    // Version 1.0 with a u16 length past the end.
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&60000u16.to_le_bytes());
    b.extend_from_slice(b"{'descr': '<f8'");
    let p = write(d.path(), "2.0.npy", &b);
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "header declares");
}

#[test]
fn a_fifo_frame_is_refused_without_blocking() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("1.000000.npy");
    if mkfifo(&p).is_none() {
        return;
    }
    // Run the read on a thread so a regression fails the test instead of hanging it.
    let (tx, rx) = std::sync::mpsc::channel();
    let q = p.clone();
    std::thread::spawn(move || {
        let _ = tx.send(npy::read_points(&q).map(|_| ()).map_err(|e| e.to_string()));
    });
    let got = rx
        .recv_timeout(std::time::Duration::from_secs(5))
        .expect("reading a FIFO blocked");
    let msg = got.unwrap_err();
    assert!(msg.contains(&p.display().to_string()), "{msg}");
    assert!(msg.contains("not a regular file (a FIFO)"), "{msg}");
    let msg = csv::read_results(&p).unwrap_err().to_string();
    assert!(msg.contains("not a regular file (a FIFO)"), "{msg}");
}

#[test]
fn non_regular_entries_are_counted_skips() {
    let d = tempfile::tempdir().unwrap();
    let lidar = d.path().join(Modality::Lidar360.folder());
    fs::create_dir(&lidar).unwrap();
    let good = npy_bytes("<f8", "(1, 3)", &[0x3f; 24]);
    write(&lidar, "1.000000.npy", &good);
    fs::create_dir(lidar.join("2.000000.npy")).unwrap();
    std::os::unix::fs::symlink(lidar.join("1.000000.npy"), lidar.join("3.000000.npy")).unwrap();
    std::os::unix::fs::symlink(lidar.join("missing"), lidar.join("4.000000.npy")).unwrap();
    let fifo = mkfifo(&lidar.join("5.000000.npy")).is_some();
    let seq = Sequence::open(d.path()).unwrap();
    let times: Vec<String> = seq
        .frames(Modality::Lidar360)
        .iter()
        .map(|f| f.t.to_string())
        .collect();
    assert_eq!(times, ["1.000000", "3.000000"], "a link to a file is read");
    let reasons: Vec<(String, String)> = seq
        .skipped()
        .map(|s| {
            let name = s.path.file_name().unwrap().to_string_lossy().into_owned();
            (name, s.reason.clone())
        })
        .collect();
    assert_eq!(reasons.len(), 2 + usize::from(fifo), "{reasons:?}");
    assert!(reasons[0].0 == "2.000000.npy" && reasons[0].1.contains("a folder"));
    assert!(reasons[1].0 == "4.000000.npy" && reasons[1].1.contains("broken link"));
    if fifo {
        assert!(reasons[2].0 == "5.000000.npy" && reasons[2].1.contains("a FIFO"));
    }
    let (clouds, _) = seq.load_points(Modality::Lidar360).unwrap();
    assert_eq!(clouds.len(), 2);
}

#[test]
fn oversized_files_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("1.0.npy");
    let f = fs::File::create(&p).unwrap();
    // Sparse: no disk is used for the hole.
    f.set_len(file::MAX_CLOUD_BYTES + 1).unwrap();
    assert_names(&npy::read_points(&p).unwrap_err(), &p, "over the limit");
    let f = fs::File::create(d.path().join("gt.npy")).unwrap();
    f.set_len(file::MAX_LABEL_BYTES + 1).unwrap();
    let g = d.path().join("gt.npy");
    assert_names(&npy::read_position(&g).unwrap_err(), &g, "over the limit");
    let mut buf = Vec::new();
    let small = write(d.path(), "small", b"0123456789");
    file::read_capped(&small, 10, &mut buf).unwrap();
    assert_eq!(buf, b"0123456789");
    assert_names(
        &file::read_capped(&small, 9, &mut buf).unwrap_err(),
        &small,
        "limit",
    );
}

#[test]
fn a_modality_name_that_is_a_file_is_a_counted_skip() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), Modality::Lidar360.folder(), b"not a folder");
    let livox = d.path().join(Modality::Avia.folder());
    fs::create_dir(&livox).unwrap();
    let seq = Sequence::open(d.path()).unwrap();
    assert!(!seq.has(Modality::Lidar360));
    assert!(seq.has(Modality::Avia));
    let skips: Vec<_> = seq.skipped().collect();
    assert_eq!(skips.len(), 1, "{skips:?}");
    assert_eq!(skips[0].path, d.path().join(Modality::Lidar360.folder()));
    assert!(skips[0].reason.contains("lidar_360"), "{}", skips[0].reason);
    let stats = mmuav_io::stats::sequence_stats(d.path()).unwrap();
    assert_eq!(stats.skipped_files, 1);
}

const HEAD: &str = "Sequence,Timestamp,Position,Classification\n";

#[test]
fn a_header_only_truth_names_the_file() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "truth.csv", HEAD.as_bytes());
    assert_names(&csv::read_truth(&p).unwrap_err(), &p, "no rows");
    let none = format!("{HEAD}seq0001,1.000000,,1\n");
    let p = write(d.path(), "none.csv", none.as_bytes());
    assert_names(&csv::read_truth(&p).unwrap_err(), &p, "has a position");
}

#[test]
fn truth_rows_without_a_position_are_counted() {
    let d = tempfile::tempdir().unwrap();
    let text = format!(
        "{HEAD}seq0001,1.000000,\"[1, 2, 3]\",1\nseq0001,2.000000,,1\nseq0001,3.000000,\"[1, 2, 3]\",\nseq0002,4.000000,,\n"
    );
    let p = write(d.path(), "truth.csv", text.as_bytes());
    let t = csv::read_truth(&p).unwrap();
    assert_eq!(t.rows.len(), 4);
    assert_eq!(t.lines_without_position, [3, 5]);
    let note = t.position_note(&p).unwrap();
    assert!(
        note.contains("truth.csv") && note.contains("2 of 4") && note.contains("line 3"),
        "{note}"
    );
    assert_eq!(t.rows, csv::read_results(&p).unwrap());
}
