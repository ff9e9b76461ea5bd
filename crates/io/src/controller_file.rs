//! Controller files (TOML, format version 1; documented in
//! `data/controllers/zn_pi.toml`) and the embedded controllers.

use std::path::Path;

use control::Pid;
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::source::{Source, parse_toml};

/// The embedded controllers: ZN-PI (Eq 5.6), ISE-PI (Eq 4.6), PI-D (Eqs 4.9, 4.10).
pub const CONTROLLERS: [(&str, &str, &str); 3] = [
    (
        "zn-pi",
        "<embedded data/controllers/zn_pi.toml>",
        include_str!("../../../data/controllers/zn_pi.toml"),
    ),
    (
        "ise-pi",
        "<embedded data/controllers/ise_pi.toml>",
        include_str!("../../../data/controllers/ise_pi.toml"),
    ),
    (
        "pi-d",
        "<embedded data/controllers/pi_d.toml>",
        include_str!("../../../data/controllers/pi_d.toml"),
    ),
];

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct ControllerToml {
    version: u32,
    name: String,
    #[serde(default)]
    source: String,
    pid: Pid,
    #[serde(default)]
    discrete: Option<toml::Value>,
}

/// A controller file, checked.
#[derive(Debug, Clone)]
pub struct ControllerSpec {
    /// Where it came from.
    pub source_name: String,
    /// Its `name`.
    pub name: String,
    /// The controller.
    pub pid: Pid,
}

/// Parse a controller file.
pub fn load_controller(src: &Source) -> Result<ControllerSpec> {
    let c: ControllerToml = parse_toml(&src.name, &src.text)?;
    if c.version != 1 {
        return Err(src.err_at(
            "",
            "version",
            format!("expected version 1, found {}", c.version),
        ));
    }
    c.pid.validate().map_err(|e| src.err_at("pid", "kp", e))?;
    let _ = (&c.source, &c.discrete);
    Ok(ControllerSpec {
        source_name: src.name.clone(),
        name: c.name,
        pid: c.pid,
    })
}

/// Resolve a controller argument: an embedded name (zn-pi, ise-pi, pi-d) or a file.
pub fn controller_source(arg: &str) -> Result<Source> {
    if let Some((_, name, text)) = CONTROLLERS.iter().find(|(k, _, _)| *k == arg) {
        return Ok(Source::embedded(name, text));
    }
    let p = Path::new(arg);
    if !p.exists() {
        return Err(Error::UnknownController {
            arg: arg.to_string(),
            known: CONTROLLERS.iter().map(|c| c.0.to_string()).collect(),
        });
    }
    Source::read(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_controllers_load() {
        for (_, name, text) in CONTROLLERS {
            load_controller(&Source::embedded(name, text)).unwrap();
        }
    }
}
