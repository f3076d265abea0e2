//! One module per subcommand.

pub mod ablation;
pub mod bench;
pub mod demo;
pub mod eval;
pub mod output;
pub mod progress;
pub mod report;
pub mod run;
pub mod simulate;
pub mod stats;
pub mod train;
pub mod truth;
pub mod worlds;
