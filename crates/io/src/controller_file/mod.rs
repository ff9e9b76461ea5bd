//! Controller files (TOML, format version 1; documented in
//! `data/controllers/zn_pi.toml`) and the embedded controllers.

use std::io::Write;
use std::path::Path;

use control::discrete::DiscretePid;
use control::{AntiWindup, DerivativeOn, Pid};
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::error::{Error, Result};
use crate::plant_file::reader::{magnitude, sample_period};
use crate::plant_file::schema::MAX_MODEL_ORDER;
use crate::source::{Source, parse_toml};

mod c_header;
mod general;
mod pid_check;
pub use c_header::{FixedLaw, c_header, fixed_law};
pub use general::{
    AnyController, ControllerLaw, GeneralDiscrete, GeneralFile, SosTable, load_any_controller,
    write_general,
};

/// The embedded controllers: ZN-PI (Eq 5.6), ISE-PI (Eq 4.6), PI-D (Eqs 4.9, 4.10).
pub const CONTROLLERS: [(&str, &str, &str); 3] = [
    (
        "zn-pi",
        "<embedded data/controllers/zn_pi.toml>",
        include_str!("../../../../data/controllers/zn_pi.toml"),
    ),
    (
        "ise-pi",
        "<embedded data/controllers/ise_pi.toml>",
        include_str!("../../../../data/controllers/ise_pi.toml"),
    ),
    (
        "pi-d",
        "<embedded data/controllers/pi_d.toml>",
        include_str!("../../../../data/controllers/pi_d.toml"),
    ),
];

/// A controller file as written and read (format version 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFile {
    /// Format version (1).
    pub version: u32,
    /// Name of the controller.
    pub name: String,
    /// Where it came from (informative).
    #[serde(default)]
    pub source: String,
    /// The continuous controller.
    pub pid: Pid,
    /// The discretisation at the controller rate (written by `piezoctl tune`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discrete: Option<DiscreteTable>,
}

/// The `[discrete]` table: the law of [`control::discrete`] at `ts_s`, as difference
/// equations in powers of `z^-1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscreteTable {
    /// Controller period (s).
    pub ts_s: f64,
    /// The integrator's discretisation (`forward_euler`: `Ki Ts z^-1 / (1 - z^-1)`).
    #[serde(default)]
    pub integrator: String,
    /// The derivative's (`backward_euler`: `Kd (1 - z^-1) / ((Tf + Ts) - Tf z^-1)`).
    #[serde(default)]
    pub derivative: String,
    /// Error path `C1(z)`, numerator.
    #[serde(default)]
    pub num_z: Vec<f64>,
    /// Error path `C1(z)`, denominator (`den_z[0] = 1`).
    #[serde(default)]
    pub den_z: Vec<f64>,
    /// Derivative on the measurement `C2(z)` (subtracted from u), numerator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measurement_num_z: Option<Vec<f64>>,
    /// Its denominator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measurement_den_z: Option<Vec<f64>>,
    /// The same law as the general form's `u = Cr(z) r - Cy(z) y`: `Cr = C1` as
    /// second-order sections (files before issue 13 have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cr: Option<SosTable>,
    /// `Cy = C1 + C2` as second-order sections.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<SosTable>,
}

impl DiscreteTable {
    /// The table of `pid` at `ts_s`: the coefficients of the law the loop runs.
    pub fn of(pid: &Pid, ts_s: f64) -> Result<DiscreteTable> {
        let c = DiscretePid::new(pid, ts_s)
            .map_err(|source| Error::Control {
                what: "the discrete controller law".into(),
                source,
            })?
            .coefficients();
        let g = GeneralDiscrete::of(&control::controller::Controller::from_pid(pid), ts_s)?;
        let (measurement_num_z, measurement_den_z) = match c.measurement {
            Some(m) => (Some(m.num), Some(m.den)),
            None => (None, None),
        };
        Ok(DiscreteTable {
            ts_s,
            integrator: "forward_euler".into(),
            derivative: "backward_euler".into(),
            num_z: c.error.num,
            den_z: c.error.den,
            measurement_num_z,
            measurement_den_z,
            cr: Some(g.cr),
            cy: Some(g.cy),
        })
    }
}

impl ControllerFile {
    /// The file for `pid` with its `[discrete]` table at `ts_s`.
    pub fn new(pid: &Pid, name: &str, source: &str, ts_s: f64) -> Result<ControllerFile> {
        Ok(ControllerFile {
            version: 1,
            name: name.to_string(),
            source: source.to_string(),
            pid: *pid,
            discrete: Some(DiscreteTable::of(pid, ts_s)?),
        })
    }

    /// The file's text, with the comments that say what the numbers are (the layout of
    /// `data/controllers/zn_pi.toml`; floats in their shortest round-trip form).
    pub fn to_toml(&self) -> String {
        let pid = &self.pid;
        let esc = |s: &str| s.replace('\\', "\\\\").replace('"', "\\\"");
        let mut s = String::new();
        s.push_str(
            "# piezoctl controller file, format version 1 (see data/controllers/zn_pi.toml).\n",
        );
        s.push_str("# Written by `piezoctl tune`; [discrete] records the difference equations\n");
        s.push_str(
            "# the sampled loop runs from [pid] at ts_s (a loop at another --rate refuses it).\n",
        );
        s.push_str(&format!("version = {}\n", self.version));
        s.push_str(&format!("name = \"{}\"\n", esc(&self.name)));
        s.push_str(&format!("source = \"{}\"\n\n", esc(&self.source)));
        s.push_str("[pid]\n");
        s.push_str(&format!("kp = {:?}\n", pid.kp));
        s.push_str(&format!("ki = {:?}\n", pid.ki));
        s.push_str(&format!("kd = {:?}\n", pid.kd));
        s.push_str(&format!("tf_s = {:?}\n", pid.tf_s));
        s.push_str(&format!(
            "derivative_on = \"{}\"\n",
            match pid.derivative_on {
                DerivativeOn::Error => "error",
                DerivativeOn::Measurement => "measurement",
            }
        ));
        s.push_str(&match pid.anti_windup {
            AntiWindup::None => "anti_windup = { kind = \"none\" }\n".to_string(),
            AntiWindup::Clamping => "anti_windup = { kind = \"clamping\" }\n".to_string(),
            AntiWindup::BackCalculation { tt_s } => {
                format!("anti_windup = {{ kind = \"back_calculation\", tt_s = {tt_s:?} }}\n")
            }
        });
        if let Some(d) = &self.discrete {
            s.push_str(&discrete_text(d));
        }
        s
    }
}

fn toml_list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

fn discrete_text(d: &DiscreteTable) -> String {
    let mut s = String::from("\n[discrete]\n");
    s.push_str(&format!("ts_s = {:?}\n", crate::numfmt::tidy(d.ts_s)));
    s.push_str(&format!(
        "integrator = \"{}\"  # Ki Ts z^-1 / (1 - z^-1)\n",
        d.integrator
    ));
    s.push_str(&format!(
        "derivative = \"{}\"  # Kd (1 - z^-1) / ((Tf + Ts) - Tf z^-1)\n",
        d.derivative
    ));
    s.push_str("# error path C1(z) = num_z / den_z, coefficients of z^0, z^-1, ...\n");
    s.push_str(&format!("num_z = {}\n", toml_list(&d.num_z)));
    s.push_str(&format!("den_z = {}\n", toml_list(&d.den_z)));
    if let (Some(n), Some(dd)) = (&d.measurement_num_z, &d.measurement_den_z) {
        s.push_str("# derivative on the measurement C2(z) (subtracted from u)\n");
        s.push_str(&format!("measurement_num_z = {}\n", toml_list(n)));
        s.push_str(&format!("measurement_den_z = {}\n", toml_list(dd)));
    }
    for (key, t, what) in [
        ("cr", &d.cr, "Cr = C1 (on r)"),
        ("cy", &d.cy, "Cy = C1 + C2 (on y)"),
    ] {
        let Some(t) = t else { continue };
        s.push_str(&format!(
            "# u = Cr(z) r - Cy(z) y: {what}, sections [b0, b1, b2, a0, a1, a2], gain on the input\n"
        ));
        let rows: Vec<String> = t.sections.iter().map(|r| toml_list(r)).collect();
        s.push_str(&format!(
            "{key} = {{ gain = {:?}, sections = [{}] }}\n",
            t.gain,
            rows.join(", ")
        ));
    }
    s
}

/// Write `file` to `path` atomically, never over one of `inputs`.
pub fn write_controller(path: &Path, inputs: &[&Path], file: &ControllerFile) -> Result<()> {
    let body = file.to_toml();
    write_atomic(path, inputs, |w: &mut dyn Write| {
        w.write_all(body.as_bytes())?;
        Ok(())
    })
}

/// A controller file, checked.
#[derive(Debug, Clone)]
pub struct ControllerSpec {
    /// Where it came from.
    pub source_name: String,
    /// Its `name`.
    pub name: String,
    /// Its `source` note.
    pub source: String,
    /// The controller.
    pub pid: Pid,
    /// Its `[discrete]` table, when it has one.
    pub discrete: Option<DiscreteTable>,
}

impl ControllerSpec {
    /// Refuse a file whose `[discrete]` table was written for another controller rate
    /// than the loop's `ts_s` (set by `flag`): its coefficients are not the law the loop
    /// would run.
    pub fn check_rate(&self, ts_s: f64, flag: &str) -> Result<()> {
        let Some(d) = &self.discrete else {
            return Ok(());
        };
        if (d.ts_s - ts_s).abs() <= 1e-9 * ts_s.abs() {
            return Ok(());
        }
        Err(Error::RateMismatch {
            file: self.source_name.clone(),
            recorded_ts_s: d.ts_s,
            loop_ts_s: ts_s,
            flag: flag.to_string(),
        })
    }
}

/// The gains and times a controller file may give, in magnitude (0 allowed): gains
/// 1e-12 to 1e12, times 1e-12 s to 1e6 s. kp, ki or tf_s of 1e308 or 1e-308 broke the
/// frequency grids of every command that reads a controller.
pub const PID_GAIN_RANGE: (f64, f64) = (1e-12, 1e12);
/// See [`PID_GAIN_RANGE`].
pub const PID_TIME_RANGE_S: (f64, f64) = (1e-12, 1e6);

fn pid_ranges(src: &Source, pid: &Pid) -> Result<()> {
    for (key, v) in [("kp", pid.kp), ("ki", pid.ki), ("kd", pid.kd)] {
        magnitude(src, "pid", key, v, PID_GAIN_RANGE, true)?;
    }
    magnitude(src, "pid", "tf_s", pid.tf_s, PID_TIME_RANGE_S, true)?;
    if let AntiWindup::BackCalculation { tt_s } = pid.anti_windup {
        magnitude(src, "pid", "anti_windup", tt_s, PID_TIME_RANGE_S, false)?;
    }
    Ok(())
}

/// Parse a controller file.
pub fn load_controller(src: &Source) -> Result<ControllerSpec> {
    let c: ControllerFile = parse_toml(&src.name, &src.text)?;
    if c.version != 1 {
        return Err(src.err_at(
            "",
            "version",
            format!("expected version 1, found {}", c.version),
        ));
    }
    pid_ranges(src, &c.pid)?;
    c.pid.validate().map_err(|e| src.err_at("pid", "kp", e))?;
    if let Some(d) = &c.discrete {
        if !(d.ts_s > 0.0 && d.ts_s.is_finite()) {
            return Err(src.err_at(
                "discrete",
                "ts_s",
                format!("expected a positive period in seconds, found {}", d.ts_s),
            ));
        }
        sample_period(src, "discrete", "ts_s", d.ts_s)?;
        let polys = [
            ("num_z", Some(&d.num_z)),
            ("den_z", Some(&d.den_z)),
            ("measurement_num_z", d.measurement_num_z.as_ref()),
            ("measurement_den_z", d.measurement_den_z.as_ref()),
        ];
        for (key, v) in polys {
            let Some(v) = v else { continue };
            if v.len() > MAX_MODEL_ORDER + 1 {
                return Err(src.err_at(
                    "discrete",
                    key,
                    format!(
                        "{} coefficients: at most {} are accepted",
                        v.len(),
                        MAX_MODEL_ORDER + 1
                    ),
                ));
            }
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && x.abs() <= 1e300)) {
                return Err(src.err_at(
                    "discrete",
                    key,
                    format!("entry {i} is {}, expected a finite number", v[i]),
                ));
            }
        }
    }
    if let Some(d) = &c.discrete {
        pid_check::check(src, &c.pid, d)?;
    }
    Ok(ControllerSpec {
        source_name: src.name.clone(),
        name: c.name,
        source: c.source,
        pid: c.pid,
        discrete: c.discrete,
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
mod tests;
