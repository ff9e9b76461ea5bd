//! Plots: stacked panels written as SVG or PNG (chosen by the file extension).
//!
//! The figure's geometry (axes, ticks, decimation, clipping, the legend's place) is
//! computed in [`geom`]; [`render`] draws it with plotters' primitives in pixels, so that
//! every line is clipped to its panel and no long record ever reaches the backend whole
//! (min/max decimation per pixel column). Text is rendered with the embedded DejaVu Sans
//! font, so plots look the same on any machine and need no system font library.

use std::path::Path;
use std::sync::Once;

use anyhow::{Context, Result, bail};
use plotters::prelude::*;

use piezo_io::atomic::write_atomic_via_path;

pub mod geom;
mod render;
#[cfg(test)]
pub(crate) mod tests;

pub use geom::Legend;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The embedded font is valid: failure here would be a build defect.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One line in a panel.
#[derive(Debug, Clone)]
pub struct Series<'a> {
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// Abscissa values (seconds on a [`Scale::Time`] axis).
    pub x: &'a [f64],
    /// Ordinate values (same length as `x`); a non-finite value breaks the line.
    pub y: &'a [f64],
    /// Colour index into the house palette.
    pub color: usize,
    /// Draw dashed (e.g. a reference or a limit).
    pub dashed: bool,
}

/// Axis scaling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear axis.
    Linear,
    /// Base-10 logarithmic axis (values that are not positive are left out).
    Log,
    /// Linear time axis: values in seconds, labelled in s, ms or us as the span reads
    /// best (the unit is appended to the axis label).
    Time,
}

/// A marked point (e.g. the critical point -1 of a Nyquist plot).
#[derive(Debug, Clone)]
pub struct Mark {
    /// Legend label (empty: none).
    pub label: String,
    /// Position in data units.
    pub at: (f64, f64),
    /// Colour index into the house palette.
    pub color: usize,
}

/// One chart in a stack of charts sharing the figure width.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Title drawn above the panel.
    pub title: String,
    /// Label of the x axis, with unit (without it on a [`Scale::Time`] axis).
    pub x_label: String,
    /// Label of the y axis, with unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series<'a>>,
    /// x axis scale.
    pub x_scale: Scale,
    /// y axis scale: [`Scale::Linear`] or [`Scale::Log`] (a time y axis is drawn linear).
    pub y_scale: Scale,
    /// Horizontal dashed lines (value, label) that the y range always includes (0 dB).
    pub hlines: Vec<(f64, String)>,
    /// Horizontal dashed lines (value, label) drawn only where they fall inside the range
    /// of the data (voltage limits far from the signal do not flatten it).
    pub limits: Vec<(f64, String)>,
    /// Marked points.
    pub marks: Vec<Mark>,
    /// Legend position.
    pub legend: Legend,
    /// One data unit as long in x as in y (Nyquist plots).
    pub equal_aspect: bool,
    /// Fixed y range instead of the data's.
    pub y_range: Option<(f64, f64)>,
}

impl<'a> Panel<'a> {
    /// A linear panel with no lines yet.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            x_scale: Scale::Linear,
            y_scale: Scale::Linear,
            hlines: Vec::new(),
            limits: Vec::new(),
            marks: Vec::new(),
            legend: Legend::Auto,
            equal_aspect: false,
            y_range: None,
        }
    }

    /// Put the legend at `pos`.
    pub fn legend_at(mut self, pos: Legend) -> Self {
        self.legend = pos;
        self
    }

    /// A time axis: `x` values in seconds (see [`Scale::Time`]).
    pub fn time_axis(mut self) -> Self {
        self.x_scale = Scale::Time;
        self
    }

    /// Add a solid line.
    pub fn line(
        mut self,
        label: impl Into<String>,
        x: &'a [f64],
        y: &'a [f64],
        color: usize,
    ) -> Self {
        self.series.push(Series {
            label: label.into(),
            x,
            y,
            color,
            dashed: false,
        });
        self
    }

    /// Add a dashed line.
    pub fn dashed(
        mut self,
        label: impl Into<String>,
        x: &'a [f64],
        y: &'a [f64],
        color: usize,
    ) -> Self {
        self.series.push(Series {
            label: label.into(),
            x,
            y,
            color,
            dashed: true,
        });
        self
    }
}

/// The house palette; none of its colours is a grey, so that no anti-aliased text pixel
/// ever has the colour of a line (the figure tests rely on it).
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x50, 0x5a, 0x6e),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Figure size in pixels for `n` panels.
pub fn figure_size(n: usize) -> (u32, u32) {
    (1000, 320 * n as u32 + 40)
}

/// Draw `panels` stacked vertically into `path` (`.svg` or `.png`), atomically.
pub fn draw(path: &Path, panels: &[Panel<'_>]) -> Result<()> {
    register_font();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if panels.is_empty() {
        bail!("nothing to plot");
    }
    let size = figure_size(panels.len());
    match ext.as_str() {
        "svg" => write_atomic_via_path(path, |tmp| {
            let root = SVGBackend::new(tmp, size).into_drawing_area();
            render::render(&root, panels, false)?;
            root.present().context("cannot finish the SVG")?;
            Ok(())
        })?,
        "png" => write_atomic_via_path(path, |tmp| {
            let root = BitMapBackend::new(tmp, size).into_drawing_area();
            render::render(&root, panels, true)?;
            root.present().context("cannot finish the PNG")?;
            Ok(())
        })?,
        other => bail!(
            "cannot plot to {}: unknown extension '{other}' (use .svg or .png)",
            path.display()
        ),
    }
    Ok(())
}
