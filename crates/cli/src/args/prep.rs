//! The data-preparation flags shared by `identify` and `compare`: which samples of a
//! record are used (`--range`), what trend is taken out (`--detrend`) and how many
//! samples at the start of a validation run are left out of the score (`--skip`).
//! The preparation itself is [`sysid::IoData::window`] and
//! [`sysid::IoData::detrended`]; the score is [`sysid::validate::CompareOptions`].

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use sysid::IoData;
use sysid::iddata::{Bound, Detrend, Trend, Window};

use crate::units;

/// `--detrend`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DetrendArg {
    /// Take each channel's mean out.
    Mean,
    /// Take each channel's least-squares straight line out (MATLAB `detrend`).
    Linear,
}

impl From<DetrendArg> for Detrend {
    fn from(d: DetrendArg) -> Detrend {
        match d {
            DetrendArg::Mean => Detrend::Mean,
            DetrendArg::Linear => Detrend::Linear,
        }
    }
}

/// One end of `--range`: a bare integer is a sample index, a number with a time unit
/// is a time from the record's start.
fn bound(s: &str) -> Result<Option<Bound>, String> {
    let t = s.trim();
    if t.is_empty() {
        return Ok(None);
    }
    if let Ok(i) = t.parse::<usize>() {
        return Ok(Some(Bound::Sample(i)));
    }
    let v = units::time_s(t).map_err(|e| format!("{e} (or a sample index: an integer)"))?;
    if v < 0.0 {
        return Err(format!("'{t}' is before the record's start"));
    }
    Ok(Some(Bound::Seconds(v)))
}

/// clap's parser of `--range START:END`.
pub fn window(s: &str) -> Result<Window, String> {
    let (a, b) = s.split_once(':').ok_or_else(|| {
        format!(
            "'{s}': expected START:END, each a sample index (1000) or a time (20ms), either may be left out (:0.5s)"
        )
    })?;
    Ok(Window {
        start: bound(a)?,
        end: bound(b)?,
    })
}

/// Which samples of a record are used and what is taken out of them.
#[derive(Debug, Clone, Args)]
pub struct PrepArgs {
    /// Use only the samples START:END of the record (END exclusive), each a sample index
    /// (`2000:30000`) or a time from the first sample with unit (`0.1s:0.5s`); either
    /// end may be left out (`:100ms`).
    #[arg(long, value_name = "START:END", value_parser = window)]
    pub range: Option<Window>,
    /// Take each channel's mean or straight line out before the work (after --range).
    #[arg(long, value_enum, value_name = "mean|linear")]
    pub detrend: Option<DetrendArg>,
    /// Samples at the start of the validation run left out of the fit % and RMS error
    /// (the simulation still runs over them): a start-up transient that no model of
    /// the plant explains.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub skip: usize,
}

impl PrepArgs {
    /// `data` cut to `window` (the flag's name in errors) and detrended as asked, with
    /// what was taken out (`None` when nothing).
    pub fn prepare(
        &self,
        data: IoData,
        window: Option<&Window>,
        flag: &str,
    ) -> Result<(IoData, Option<Trend>)> {
        let data = match window {
            Some(w) => data.window(w).with_context(|| flag.to_string())?,
            None => data,
        };
        Ok(match self.detrend {
            Some(d) => {
                let (data, t) = data.detrended(d.into());
                (data, Some(t))
            }
            None => (data, None),
        })
    }
}

/// The sentence a report notes for a prepared record.
pub fn prep_note(data: &IoData, window: Option<&Window>, trend: Option<&Trend>) -> Option<String> {
    let mut parts = Vec::new();
    if window.is_some() {
        parts.push(format!("{} samples used (--range)", data.len()));
    }
    if let Some(t) = trend {
        let (iu, ou) = (
            data.input().unit.as_deref().unwrap_or(""),
            data.output().unit.as_deref().unwrap_or(""),
        );
        parts.push(format!(
            "taken out (--detrend): input {:.6e} {iu} + {:.6e} {iu}/s t, output {:.6e} {ou} + {:.6e} {ou}/s t",
            t.u_offset, t.u_slope, t.y_offset, t.y_slope
        ));
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_in_samples_and_times() {
        assert_eq!(
            window("100:2000").unwrap(),
            Window {
                start: Some(Bound::Sample(100)),
                end: Some(Bound::Sample(2000))
            }
        );
        assert_eq!(
            window(":20ms").unwrap(),
            Window {
                start: None,
                end: Some(Bound::Seconds(0.02))
            }
        );
        assert_eq!(window("1.5s:").unwrap().start, Some(Bound::Seconds(1.5)));
        for bad in ["100", "1.5:2", "a:b", "-1ms:", "1kHz:"] {
            assert!(window(bad).is_err(), "{bad}");
        }
    }
}
