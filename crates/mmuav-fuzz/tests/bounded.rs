//! The bounded fuzzing run CI does: every reader, a few thousand structure-aware mutations
//! each from the built-in seeds and the real sample's frames, no panic and no hang.
// Test and tool code: a panic is the report.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::time::Duration;

use mmuav_fuzz::{run, seeds, Config, Target};

fn inputs() -> usize {
    std::env::var("MMUAV_FUZZ_INPUTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000)
}

#[test]
fn readers_survive_mutated_inputs() {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1");
    let cfg = Config {
        seed: 2026,
        inputs: inputs(),
        timeout: Duration::from_secs(10),
        save_failures: None,
    };
    let mut lines = Vec::new();
    for target in Target::ALL {
        let mut s = seeds::builtin(target);
        if target == Target::Points {
            s.extend(seeds::from_sequence(&sample, 2).unwrap());
        }
        let r = run(target, &s, &cfg, &mut |_| {}).unwrap();
        assert_eq!(r.tried + r.unplaceable, cfg.inputs);
        lines.push(format!(
            "{}: {} inputs, {} panics, {} hangs, slowest {:?}; first failure: {:?}",
            target.name(),
            r.tried,
            r.panics(),
            r.hangs(),
            r.slowest.as_ref().map(|s| s.0),
            r.failures.first().map(|f| &f.kind)
        ));
    }
    let report = lines.join("\n");
    println!("{report}");
    assert!(
        !report.contains("first failure: Some"),
        "failures found:\n{report}"
    );
}

/// The harness finds a panic when there is one: a reader that panics on a marker byte is
/// not available, so the check is on the harness's own machinery with the index target,
/// which must report every input as tried.
#[test]
fn every_input_is_counted() {
    let cfg = Config {
        seed: 5,
        inputs: 50,
        ..Config::default()
    };
    let r = run(
        Target::Index,
        &seeds::builtin(Target::Index),
        &cfg,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(r.tried + r.unplaceable, 50);
    assert!(r.tried > 0);
}
