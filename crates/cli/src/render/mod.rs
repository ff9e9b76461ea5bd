//! Rendering that several commands share: the loop report of `analyze` and `tune` as
//! text ([`loop_text`]) and as a figure ([`loop_figure`]), and writing to stdout
//! ([`emit`]).

use anyhow::{Result, anyhow};
use serde::Serialize;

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

/// A status or kind as its JSON name (the serde name: `converged_cost`, `max-iterations`,
/// the `status` of a tagged enum), never a Rust Debug name (`ConvergedCost`).
pub fn json_name<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        // Internally or adjacently tagged (`{"status": "infeasible", ..}`), else externally
        // (`{"infeasible": ..}`).
        Ok(serde_json::Value::Object(m)) => match m.get("status").and_then(|v| v.as_str()) {
            Some(s) => s.to_string(),
            None => m.keys().next().cloned().unwrap_or_default(),
        },
        _ => String::from("unknown"),
    }
}

/// [`json_name`] in words, as a person reads it in text: `converged cost`, `max iterations`.
pub fn words<T: Serialize>(v: &T) -> String {
    json_name(v).replace(['_', '-'], " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_read_as_words_not_rust_names() {
        assert_eq!(
            words(&sysid::pem::FitStatus::ConvergedCost),
            "converged cost"
        );
        assert_eq!(
            json_name(&sysid::pem::FitStatus::MaxIterations),
            "max_iterations"
        );
        assert_eq!(
            words(&control::tuning::ise::IseStatus::Unbounded),
            "unbounded"
        );
        let infeasible = control::tuning::ms::MsStatus::Infeasible("why".into());
        assert_eq!(words(&infeasible), "infeasible");
        assert_eq!(words(&hybas::SolveStatus::MaxIterations), "max iterations");
    }
}
