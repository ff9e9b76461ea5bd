//! The general form of a controller file: the controller's structure with its named
//! parts ([`control::controller`]) and a `[discrete]` table with the second-order
//! sections of `Cr(z)` and `Cy(z)` at the loop period, the law `u = Cr(z) r - Cy(z) y`
//! the sampled loop runs (documented in docs/controllers.md). A file with a `[pid]`
//! table is a PID-family file (format of `data/controllers/zn_pi.toml`).

use std::io::Write;
use std::path::Path;

use control::Pid;
use control::controller::{Controller, InnerLoop, Part, Section, Sos};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::{ControllerSpec, load_controller};
use crate::atomic::write_atomic;
use crate::error::{Error, Result};
use crate::plant_file::reader::sample_period;
use crate::plant_file::schema::MAX_MODEL_ORDER;
use crate::source::{Source, parse_toml};

/// A general controller file (format version 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneralFile {
    /// Format version (1).
    pub version: u32,
    /// Name of the controller.
    pub name: String,
    /// Where it came from (informative).
    #[serde(default)]
    pub source: String,
    /// `[discrete]`: the law's sections at the loop period.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discrete: Option<GeneralDiscrete>,
    /// `[[reference]]`: parts on the reference alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reference: Vec<Part>,
    /// `[[tracking]]`: parts in series on the error.
    #[serde(default)]
    pub tracking: Vec<Part>,
    /// `[inner]` with `[[inner.parts]]`: the inner loop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inner: Option<InnerLoop>,
}

/// Sections in scipy's `sos` layout, `[b0, b1, b2, a0, a1, a2]` per row with `a0 = 1`,
/// and a gain applied to the input: `H(z) = gain prod rows`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SosTable {
    /// Overall gain.
    pub gain: f64,
    /// One row per section.
    pub sections: Vec<[f64; 6]>,
}

/// The `[discrete]` table of a general file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneralDiscrete {
    /// Controller period (s).
    pub ts_s: f64,
    /// The law (informative): `u = Cr(z) r - Cy(z) y`.
    #[serde(default)]
    pub law: String,
    /// `Cr(z)`, on the reference.
    pub cr: SosTable,
    /// `Cy(z)`, on the measurement (subtracted).
    pub cy: SosTable,
}

impl SosTable {
    /// The table of `s`.
    pub fn of(s: &Sos) -> SosTable {
        SosTable {
            gain: s.gain,
            sections: s
                .sections
                .iter()
                .map(|x| [x.b[0], x.b[1], x.b[2], x.a[0], x.a[1], x.a[2]])
                .collect(),
        }
    }

    /// The cascade at `ts_s`.
    pub fn to_sos(&self, ts_s: f64) -> Sos {
        Sos {
            ts_s,
            gain: self.gain,
            sections: self
                .sections
                .iter()
                .map(|r| Section {
                    b: [r[0], r[1], r[2]],
                    a: [r[3], r[4], r[5]],
                })
                .collect(),
        }
    }
}

impl GeneralDiscrete {
    /// The table of `c` at `ts_s`.
    pub fn of(c: &Controller, ts_s: f64) -> Result<GeneralDiscrete> {
        let d = c.discretize(ts_s).map_err(|source| Error::Control {
            what: "the controller's discrete law".into(),
            source,
        })?;
        Ok(GeneralDiscrete {
            ts_s,
            law: "u = Cr(z) r - Cy(z) y".into(),
            cr: SosTable::of(&d.cr),
            cy: SosTable::of(&d.cy),
        })
    }
}

impl GeneralFile {
    /// The file of `c` with its `[discrete]` table at `ts_s`.
    pub fn new(c: &Controller, name: &str, source: &str, ts_s: f64) -> Result<GeneralFile> {
        Ok(GeneralFile {
            version: 1,
            name: name.into(),
            source: source.into(),
            discrete: Some(GeneralDiscrete::of(c, ts_s)?),
            reference: c.reference.clone(),
            tracking: c.tracking.clone(),
            inner: c.inner.clone(),
        })
    }

    /// The controller the file describes.
    pub fn controller(&self) -> Controller {
        Controller {
            reference: self.reference.clone(),
            tracking: self.tracking.clone(),
            inner: self.inner.clone(),
        }
    }

    /// The file's text.
    pub fn to_toml(&self) -> Result<String> {
        let body = toml::to_string(self).map_err(|e| Error::Control {
            what: "the controller file".into(),
            source: control::ControlError::BadModel(e.to_string()),
        })?;
        Ok(format!(
            "# piezoctl controller file, general form, format version 1 (docs/controllers.md).\n\
             # [discrete] holds the law the sampled loop runs at ts_s, u = Cr(z) r - Cy(z) y,\n\
             # as second-order sections (scipy sos rows b0 b1 b2 a0 a1 a2, the gain on the\n\
             # input); the parts below are what they were computed from.\n{body}"
        ))
    }
}

/// Write a general file atomically, never over one of `inputs`.
pub fn write_general(path: &Path, inputs: &[&Path], file: &GeneralFile) -> Result<()> {
    let body = file.to_toml()?;
    write_atomic(path, inputs, |w: &mut dyn Write| {
        w.write_all(body.as_bytes())?;
        Ok(())
    })
}

/// What a controller file holds.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerLaw {
    /// A PID-family controller (`[pid]`): runs with its anti-windup.
    Pid(Pid),
    /// A general controller.
    General(Controller),
}

/// A controller file of either form, checked.
#[derive(Debug, Clone)]
pub struct AnyController {
    /// Where it came from.
    pub source_name: String,
    /// Its `name`.
    pub name: String,
    /// Its `source` note.
    pub source: String,
    /// The controller.
    pub law: ControllerLaw,
    /// The period of its `[discrete]` table, when it has one.
    pub ts_s: Option<f64>,
    /// The PID file's own spec (for the PID-family commands).
    pub pid: Option<ControllerSpec>,
    /// Sections with a pole on or outside the unit circle other than an integrator's
    /// `z = 1`, in words.
    pub unstable_sections: Vec<String>,
    /// The sections holding an integrator (`z = 1`), in one sentence; `None` without.
    pub integrator_note: Option<String>,
}

impl AnyController {
    /// The controller as a general one (a PID as its single part).
    pub fn controller(&self) -> Controller {
        match &self.law {
            ControllerLaw::Pid(p) => Controller::from_pid(p),
            ControllerLaw::General(c) => c.clone(),
        }
    }

    /// What drives the sampled loop: a PID with its anti-windup, or the general law.
    pub fn drive(&self) -> control::sampled::Drive {
        match &self.law {
            ControllerLaw::Pid(p) => control::sampled::Drive::Closed(*p),
            ControllerLaw::General(c) => control::sampled::Drive::General(Box::new(c.clone())),
        }
    }

    /// Refuse a file whose `[discrete]` table was written for another rate than the
    /// loop's `ts_s` (set by `flag`), as [`ControllerSpec::check_rate`].
    pub fn check_rate(&self, ts_s: f64, flag: &str) -> Result<()> {
        match self.ts_s {
            Some(t) if (t - ts_s).abs() > 1e-9 * ts_s.abs() => Err(Error::RateMismatch {
                file: self.source_name.clone(),
                recorded_ts_s: t,
                loop_ts_s: ts_s,
                flag: flag.to_string(),
            }),
            _ => Ok(()),
        }
    }
}

/// Parse a controller file of either form: `[pid]` (PID family) or the general form.
pub fn load_any_controller(src: &Source) -> Result<AnyController> {
    let value: toml::Table = parse_toml(&src.name, &src.text)?;
    if value.contains_key("pid") {
        let spec = load_controller(src)?;
        return Ok(AnyController {
            source_name: spec.source_name.clone(),
            name: spec.name.clone(),
            source: spec.source.clone(),
            law: ControllerLaw::Pid(spec.pid),
            ts_s: spec.discrete.as_ref().map(|d| d.ts_s),
            pid: Some(spec),
            unstable_sections: vec![],
            integrator_note: None,
        });
    }
    let f: GeneralFile = parse_toml(&src.name, &src.text)?;
    if f.version != 1 {
        return Err(src.err_at(
            "",
            "version",
            format!("expected version 1, found {}", f.version),
        ));
    }
    if f.tracking.is_empty() && f.inner.is_none() {
        return Err(src.err_at(
            "",
            "tracking",
            "a controller file needs [pid], or [[tracking]] parts or an [inner] loop",
        ));
    }
    let c = f.controller();
    let mut unstable = Vec::new();
    let mut integrators = Vec::new();
    if let Some(d) = &f.discrete {
        sample_period(src, "discrete", "ts_s", d.ts_s)?;
        check_sections(src, d, &c, &mut unstable, &mut integrators)?;
    } else {
        // Check the parts at a nominal 50 kHz (the sections are computed at the loop's
        // rate when the file is used).
        c.discretize(20e-6)
            .map_err(|e| src.err_at("", "tracking", e))?;
    }
    Ok(AnyController {
        source_name: src.name.clone(),
        name: f.name,
        source: f.source,
        law: ControllerLaw::General(c),
        ts_s: f.discrete.as_ref().map(|d| d.ts_s),
        pid: None,
        unstable_sections: unstable,
        integrator_note: (!integrators.is_empty()).then(|| {
            format!(
                "an integrator (a pole at z = 1, kept exact in fixed point) in {}",
                integrators.join(", ")
            )
        }),
    })
}

/// The written sections: finite, `a0 = 1`, at most `MAX_MODEL_ORDER` of them, and the
/// law of the parts at `ts_s` (the response within 1e-6 on a grid up to Nyquist).
fn check_sections(
    src: &Source,
    d: &GeneralDiscrete,
    c: &Controller,
    unstable: &mut Vec<String>,
    integrators: &mut Vec<String>,
) -> Result<()> {
    let law = c
        .discretize(d.ts_s)
        .map_err(|e| src.err_at("", "tracking", e))?;
    for (key, t, want) in [("cr", &d.cr, &law.cr), ("cy", &d.cy, &law.cy)] {
        if t.sections.len() > MAX_MODEL_ORDER {
            return Err(src.err_at(
                "discrete",
                key,
                format!(
                    "{} sections: at most {MAX_MODEL_ORDER} are accepted",
                    t.sections.len()
                ),
            ));
        }
        let s = t.to_sos(d.ts_s);
        s.validate().map_err(|e| src.err_at("discrete", key, e))?;
        for (i, m) in s.unstable_sections() {
            let one = control::controller::Sos {
                sections: vec![s.sections[i - 1]],
                ..s.clone()
            };
            // An integrator's z = 1 is the law working: said once, where it helps (export).
            let integrator = one
                .poles()
                .iter()
                .filter(|p| p.norm() >= 1.0 - 1e-12)
                .all(|p| (p - 1.0).norm() <= 1e-9);
            if integrator {
                integrators.push(format!("{key} section {i}"));
                continue;
            }
            unstable.push(format!(
                "{key} section {i} has a pole at |z| = {m:.6} (on or outside the unit circle)"
            ));
        }
        let wn = std::f64::consts::PI / d.ts_s;
        for k in 1..=400 {
            let w = wn * (k as f64 / 400.0).powi(3) * (1.0 - 1e-9);
            let z = Complex64::from_polar(1.0, w * d.ts_s);
            let (a, b) = (s.eval(z), want.eval(z));
            if (a - b).norm() > 1e-6 * b.norm().max(1e-12) {
                return Err(src.err_at(
                    "discrete",
                    key,
                    format!(
                        "the sections are not the law of the file's parts at {} Hz: {:.6e} where the parts give {:.6e} (rewrite the file with piezoctl, or drop [discrete])",
                        w / std::f64::consts::TAU,
                        a.norm(),
                        b.norm()
                    ),
                ));
            }
        }
    }
    Ok(())
}
