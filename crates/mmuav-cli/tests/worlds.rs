//! `mmuav simulate --world` and `mmuav worlds` as a user runs them: the world is printed and
//! recorded, an unknown one is refused by name, and the benchmark writes one row per world
//! with its oracle and the knobs outside the training ranges.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use common::mmuav;

#[test]
fn simulate_prints_and_records_its_world_and_refuses_an_unknown_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = out.to_str().unwrap();
    let args = [
        "simulate",
        "--no-images",
        "--out",
        o,
        "--train",
        "0",
        "--val",
        "0",
        "--test",
        "1",
    ];
    let (ok, _, err) = mmuav(
        &[
            &args[..],
            &["--seconds", "1", "--no-pad", "--world", "urban"],
        ]
        .concat(),
    );
    assert!(ok, "{err}");
    assert!(
        err.contains("world \"urban\"") && err.contains("walkers 6"),
        "{err}"
    );
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("test/world.json")).unwrap())
            .unwrap();
    assert_eq!(rec["world"]["name"], "urban");
    assert_eq!(rec["sequences"]["seq0001"]["walkers"], 6.0);
    let (ok, _, err) = mmuav(&[&args[..], &["--world", "mars"]].concat());
    assert!(!ok);
    assert!(
        err.contains("unknown world \"mars\"") && err.contains("dense-radar"),
        "{err}"
    );
}

#[test]
fn the_benchmark_writes_a_row_per_world_with_its_oracle() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("rows.json");
    let (ok, table, err) = mmuav(&[
        "worlds",
        "--out",
        dir.path().join("w").to_str().unwrap(),
        "--models",
        "builtin",
        "--test",
        "1",
        "--seconds",
        "3",
        "--worlds",
        "default,unseen",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        table.contains("oracle") && table.contains("unseen"),
        "{table}"
    );
    let rows: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["world"], "default");
    // The default world lies inside the training ranges, the unseen one outside on many knobs.
    assert_eq!(rows[0]["outside"].as_array().unwrap().len(), 0);
    assert!(rows[1]["outside"].as_array().unwrap().len() >= 8);
    for r in &rows {
        let mse = r["row"]["mse"].as_f64().unwrap();
        let oracle = r["row"]["oracle_mse"].as_f64().unwrap();
        assert!(mse.is_finite() && oracle.is_finite() && mse >= 0.0, "{r}");
    }
    // Each test world has its own seed.
    assert_ne!(rows[0]["seed"], rows[1]["seed"]);
}
