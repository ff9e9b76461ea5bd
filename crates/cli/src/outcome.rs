//! The exit codes of `piezoctl` and the one error that is not the user's input.
//!
//! | code | meaning |
//! |---|---|
//! | 0 | the work ran and its result is an ordinary success |
//! | 2 | bad input or usage: a file, a flag or a value is unusable (nothing was written) |
//! | 3 | the work ran but its result failed: an unstable or diverging loop, a fit that did not converge when convergence was asked for (the outputs asked for are written, the report says what failed) |
//!
//! clap's own usage errors also exit with 2. A command that ran but failed returns
//! [`Failed`] after writing its report and outputs; `main` maps it to [`EXIT_FAILED`].

use std::fmt;

/// Exit code of bad input or usage.
pub const EXIT_INPUT: u8 = 2;
/// Exit code of a result that ran but failed (see [`Failed`]).
pub const EXIT_FAILED: u8 = 3;

/// The work ran to the end but its result is a failure (an unstable loop, a diverged
/// run, a fit that did not converge when the user asked for convergence). The message
/// says what failed, in words a person reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failed(pub String);

impl Failed {
    /// A failure described by `what`.
    pub fn new(what: impl Into<String>) -> Self {
        Self(what.into())
    }
}

impl fmt::Display for Failed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Failed {}

/// The exit code of an error that reached `main`.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    if err.downcast_ref::<Failed>().is_some() {
        EXIT_FAILED
    } else {
        EXIT_INPUT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_result_exits_3_and_bad_input_2() {
        let failed: anyhow::Error = Failed::new("the loop is unstable").into();
        assert_eq!(exit_code(&failed), EXIT_FAILED);
        let wrapped = failed.context("simulate");
        assert_eq!(exit_code(&wrapped), EXIT_FAILED);
        let input = anyhow::anyhow!("no such file");
        assert_eq!(exit_code(&input), EXIT_INPUT);
    }
}
