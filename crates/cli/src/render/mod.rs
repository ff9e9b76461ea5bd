//! Rendering that several commands share: the loop report of `analyze` and `tune` as
//! text ([`loop_text`]) and as a figure ([`loop_figure`]), and writing to stdout
//! ([`emit`]).

use anyhow::{Result, anyhow};

pub mod loop_figure;
pub mod loop_text;
pub mod progress;

/// Write to stdout; a closed pipe (`piezoctl ... | head`) ends the output quietly instead
/// of panicking.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow!("cannot write to stdout: {e}"))
        }
        _ => Ok(()),
    }
}
