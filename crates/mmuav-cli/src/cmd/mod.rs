//! One module per subcommand.

pub mod eval;
pub mod simulate;
pub mod stats;
pub mod truth;
