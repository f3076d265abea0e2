//! A long fuzzing run: `cargo run --release -p mmuav-fuzz --example fuzz -- [INPUTS] [SEED]
//! [SEQUENCE] [SAVE_DIR]`. Prints, per reader, the inputs tried, panics, hangs and the slowest
//! input, then the process's peak memory; failing inputs are saved to SAVE_DIR.
// Test and tool code: a panic is the report.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::time::Duration;

use mmuav_fuzz::{peak_memory_mib, run, seeds, Config, Target};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let inputs = args.get(1).and_then(|v| v.parse().ok()).unwrap_or(100_000);
    let seed = args.get(2).and_then(|v| v.parse().ok()).unwrap_or(1);
    let seq = PathBuf::from(
        args.get(3)
            .cloned()
            .unwrap_or_else(|| "../shared/data/mmaud-val-seq1".into()),
    );
    let save = args.get(4).map(PathBuf::from);
    let cfg = Config {
        seed,
        inputs,
        timeout: Duration::from_secs(10),
        save_failures: save,
    };
    for target in Target::ALL {
        let mut s = seeds::builtin(target);
        if target == Target::Points {
            s.extend(seeds::from_sequence(&seq, 5).unwrap());
        }
        let step = (inputs / 20).max(1);
        let r = run(target, &s, &cfg, &mut |n| {
            if n % step == 0 {
                eprint!("\r{}: {n}/{inputs}", target.name());
            }
        })
        .unwrap();
        eprintln!();
        println!(
            "{:14} {:>8} inputs ({} refused by the file system) {:>4} panics {:>4} hangs  slowest {:>10.3?}  ({:.1} s)",
            target.name(),
            r.tried,
            r.unplaceable,
            r.panics(),
            r.hangs(),
            r.slowest.as_ref().map_or(Duration::ZERO, |s| s.0),
            r.elapsed.as_secs_f64()
        );
        for f in r.failures.iter().take(5) {
            println!("  input {}: {:?}", f.index, f.kind);
        }
    }
    if let Some(mib) = peak_memory_mib() {
        println!("peak memory {mib:.1} MiB");
    }
}
