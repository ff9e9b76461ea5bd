//! Progress bars on stderr: drawn on a terminal, hidden elsewhere unless asked for
//! (`--progress`), then written as plain lines (no cursor movement), one per update.

use indicatif::{ProgressDrawTarget, TermLike};

/// Plain lines on stderr, for a log rather than a terminal.
#[derive(Debug)]
struct Lines;

impl TermLike for Lines {
    fn width(&self) -> u16 {
        80
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        use std::io::Write;
        writeln!(std::io::stderr(), "{s}")
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        use std::io::Write;
        write!(std::io::stderr(), "{s}")
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        use std::io::Write;
        std::io::stderr().flush()
    }
}

/// Where a bar draws: the terminal when stderr is one, plain lines on stderr (at most
/// one a second) when `forced` and it is not, else nowhere (`None`).
pub fn target(forced: bool) -> Option<ProgressDrawTarget> {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        Some(ProgressDrawTarget::stderr())
    } else if forced {
        Some(ProgressDrawTarget::term_like_with_hz(Box::new(Lines), 1))
    } else {
        None
    }
}
