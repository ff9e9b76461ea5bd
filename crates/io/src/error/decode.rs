//! The error of decoding one MCAP message, with its chain of contexts.

use std::fmt;

/// Why a message of an MCAP channel cannot be decoded, with what it came from (e.g.
/// `message 12 (log time .. ns)` caused by `truncated: needs 8 bytes ..`).
#[derive(Debug)]
pub struct DecodeError {
    what: String,
    cause: Option<Box<DecodeError>>,
}

impl DecodeError {
    /// An error saying `what`.
    pub fn new(what: impl Into<String>) -> DecodeError {
        DecodeError {
            what: what.into(),
            cause: None,
        }
    }

    /// `cause`, in the context `what` (which message, which block).
    pub fn context(what: impl Into<String>, cause: DecodeError) -> DecodeError {
        DecodeError {
            what: what.into(),
            cause: Some(Box::new(cause)),
        }
    }
}

/// `{}` is this error's own message; `{:#}` adds its causes, `: `-separated.
impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.what)?;
        if f.alternate() {
            if let Some(c) = &self.cause {
                write!(f, ": {c:#}")?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for DecodeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.cause
            .as_deref()
            .map(|c| c as &(dyn std::error::Error + 'static))
    }
}
