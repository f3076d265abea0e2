//! Renders a report: `cargo run -p mmuav-report --example render -- INPUT.json OUT_DIR`, or
//! `-- --demo OUT_DIR` for the synthetic two-sequence input of the tests.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

#[path = "../tests/common/mod.rs"]
mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, out] = args.as_slice() else {
        return Err("usage: render (INPUT.json | --demo) OUT_DIR".into());
    };
    let input = if input == "--demo" {
        common::synthetic_input()
    } else {
        mmuav_report::input_from_json(&std::fs::read_to_string(input)?)?
    };
    let summary = mmuav_report::write_report(&input, std::path::Path::new(out))?;
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    println!("{}", summary.index.display());
    Ok(())
}
