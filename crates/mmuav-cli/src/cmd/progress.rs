//! Progress bars shared by the commands.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over `n` items with a label; hidden when stderr is not a terminal.
pub fn bar(n: usize, label: &str) -> ProgressBar {
    let b = ProgressBar::new(n as u64);
    let style = ProgressStyle::with_template(&format!(
        "{label:>10} {{bar:30}} {{pos}}/{{len}} {{elapsed}} {{msg}}"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    b.set_style(style);
    b
}
