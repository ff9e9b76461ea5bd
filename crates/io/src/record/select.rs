//! Pairing a record's channels as input and output ([`Record::select`]): the channel
//! choice, one rate, aligned starts, the common length, and the grid of stamped channels.

use super::{Channel, Record, Selected, align, jitter_error};
use crate::error::{Error, Result};

impl Record {
    /// Choose input and output. With neither named and exactly two channels, the first
    /// is the input (the report says so).
    pub fn select(&self, input: Option<&str>, output: Option<&str>) -> Result<Selected> {
        let p = self.pairing(input, output)?;
        let (u, y) = (&self.channels[p.u], &self.channels[p.y]);
        let us = u.values[p.u_from..p.u_from + p.n].to_vec();
        let ys = y.values[p.y_from..p.y_from + p.n].to_vec();
        self.selected(p, us, ys)
    }

    /// [`Record::select`], the samples moved into the pair rather than copied (for a
    /// record read only to be paired).
    pub fn into_selected(mut self, input: Option<&str>, output: Option<&str>) -> Result<Selected> {
        let p = self.pairing(input, output)?;
        let mut take = |k: usize, from: usize| {
            let mut v = std::mem::take(&mut self.channels[k].values);
            v.truncate(from + p.n);
            v.drain(..from);
            v
        };
        let us = take(p.u, p.u_from);
        let ys = take(p.y, p.y_from);
        self.selected(p, us, ys)
    }

    /// The pair of `p` with its samples `us` and `ys`.
    fn selected(&self, p: Pairing, us: Vec<f64>, ys: Vec<f64>) -> Result<Selected> {
        let (u, y) = (&self.channels[p.u], &self.channels[p.y]);
        let data = sysid::IoData::new(us, ys, p.timebase)
            .map_err(|source| Error::Data {
                path: self.path.clone(),
                source,
            })?
            .with_input(&u.name, u.unit.as_deref())
            .with_output(&y.name, y.unit.as_deref());
        Ok(Selected {
            data,
            notes: p.notes,
            physical_rate: self.physical_rate,
        })
    }

    /// Which channels [`Record::select`] pairs and which of their samples.
    fn pairing(&self, input: Option<&str>, output: Option<&str>) -> Result<Pairing> {
        let mut notes = self.notes.clone();
        let (u, y) = match (input, output) {
            (Some(i), Some(o)) => (
                self.find(i, "--input-channel")?,
                self.find(o, "--output-channel")?,
            ),
            (Some(i), None) | (None, Some(i)) => {
                let named = self.find(
                    i,
                    if input.is_some() {
                        "--input-channel"
                    } else {
                        "--output-channel"
                    },
                )?;
                let others: Vec<&Channel> = self
                    .channels
                    .iter()
                    .filter(|c| c.name != named.name)
                    .collect();
                if others.len() != 1 {
                    return Err(self.name_them(true));
                }
                notes.push(format!("took {} as the other channel", others[0].name));
                if input.is_some() {
                    (named, others[0])
                } else {
                    (others[0], named)
                }
            }
            (None, None) => {
                if self.channels.len() != 2 {
                    return Err(self.name_them(false));
                }
                notes.push(format!(
                    "two channels: took {} as the input and {} as the output (override with --input-channel/--output-channel)",
                    self.channels[0].name, self.channels[1].name
                ));
                (&self.channels[0], &self.channels[1])
            }
        };
        if (input.is_none() || output.is_none()) && !self.skipped.is_empty() {
            let left: Vec<String> = self
                .skipped
                .iter()
                .map(|s| format!("{} ({})", s.name, s.why))
                .collect();
            notes.push(format!("left out: {}", left.join("; ")));
        }
        if u.name == y.name {
            return Err(Error::SameChannel {
                path: self.path.clone(),
                channel: u.name.clone(),
            });
        }
        let stamped = u.stamps_s.is_some() || y.stamps_s.is_some();
        // Stamped channels' rates come from jittered stamps: they differ a little on a
        // short record, and the grid's rate is fitted to both (align).
        let rel = (u.sample_rate_hz - y.sample_rate_hz).abs() / u.sample_rate_hz;
        if rel > if stamped { 0.01 } else { 1e-6 } {
            return Err(Error::RatesDiffer {
                path: self.path.clone(),
                channels: (u.name.clone(), y.name.clone()),
                rates_hz: (u.sample_rate_hz, y.sample_rate_hz),
            });
        }
        let (fs, offset) = if stamped {
            self.grid(u, y, &mut notes)?
        } else {
            let ts = 1.0 / u.sample_rate_hz;
            (u.sample_rate_hz, align::start_after(y, u) / ts)
        };
        let ts = 1.0 / fs;
        let shift = offset.round();
        let tolerance = if stamped { align::MAX_FRACTION } else { 0.01 };
        if (offset - shift).abs() > tolerance {
            return Err(Error::NotAligned {
                path: self.path.clone(),
                channels: (u.name.clone(), y.name.clone()),
                offset_samples: offset,
            });
        }
        let (mut us, mut ys) = (&u.values[..], &y.values[..]);
        let shift = shift as i64;
        if shift > 0 {
            us = &us[(shift as usize).min(us.len())..];
            notes.push(format!(
                "{} starts {shift} samples after {}: dropped the first {shift} input samples",
                y.name, u.name
            ));
        } else if shift < 0 {
            ys = &ys[((-shift) as usize).min(ys.len())..];
            notes.push(format!(
                "{} starts {n} samples after {}: dropped the first {n} output samples",
                u.name,
                y.name,
                n = -shift
            ));
        }
        let n = us.len().min(ys.len());
        if us.len() != ys.len() {
            notes.push(format!(
                "lengths differ ({} input, {} output samples after alignment): kept the common {n}",
                us.len(),
                ys.len()
            ));
        }
        let timebase = plant::Timebase::discrete(ts).map_err(|source| Error::Timebase {
            path: self.path.clone(),
            source,
        })?;
        let index = |c: &Channel| {
            self.channels
                .iter()
                .position(|d| std::ptr::eq(c, d))
                .unwrap_or_default()
        };
        Ok(Pairing {
            u: index(u),
            y: index(y),
            u_from: u.values.len() - us.len(),
            y_from: y.values.len() - ys.len(),
            n,
            notes,
            timebase,
        })
    }

    /// The grid of stamped channels `u` and `y` (see [`align`]): its rate and where the
    /// output's grid starts after the input's, in samples; the jitter goes to `notes`.
    fn grid(&self, u: &Channel, y: &Channel, notes: &mut Vec<String>) -> Result<(f64, f64)> {
        let start = align::start_after(y, u);
        let chans = [(u, 0.0), (y, start)];
        let (fs, source) = align::grid_rate(&chans, self.nominal_rate_hz);
        let ts = 1.0 / fs;
        let fits = align::fits(&chans, ts);
        for (c, f) in chans.iter().zip(&fits) {
            if f.max > align::MAX_JITTER {
                return Err(jitter_error(&self.path, c.0, f, fs, &source));
            }
        }
        let offset = (fits[1].a_s - fits[0].a_s) / ts;
        if fits.iter().any(|f| f.max > 1e-6) || (offset - offset.round()).abs() > 1e-6 {
            notes.push(format!(
                "{} and {} stamped sample by sample: put on one uniform grid at {fs} Hz ({source}) \
                 by nearest sample, values as recorded; stamp jitter in % of the {:.6} s period: \
                 {} max {}, rms {}; {} max {}, rms {}; {}'s grid is {:.4} samples after {}'s",
                u.name,
                y.name,
                ts,
                u.name,
                align::pct(fits[0].max),
                align::pct(fits[0].rms),
                y.name,
                align::pct(fits[1].max),
                align::pct(fits[1].rms),
                y.name,
                offset,
                u.name
            ));
        }
        Ok((fs, offset))
    }
}

/// The channels [`Record::select`] pairs (indices into [`Record::channels`]), the first
/// sample of each it keeps, how many, what was done, and the pair's timebase.
struct Pairing {
    u: usize,
    y: usize,
    u_from: usize,
    y_from: usize,
    n: usize,
    notes: Vec<String>,
    timebase: plant::Timebase,
}
