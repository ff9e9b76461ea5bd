//! Plots: stacked line-chart panels written as SVG or PNG (chosen by the file extension).
//!
//! Text is rendered with the embedded DejaVu Sans font, so plots look the same on any
//! machine and need no system font library.

use std::path::Path;
use std::sync::Once;

use anyhow::{Context, Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;

use piezo_io::atomic::write_atomic_via_path;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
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
    /// Legend label.
    pub label: String,
    /// Abscissa values.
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
    /// Base-10 logarithmic axis (all values must be positive).
    Log,
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Top right corner (the default).
    #[default]
    UpperRight,
    /// Top left corner (for curves that rise to the right).
    UpperLeft,
}

/// One chart in a stack of charts sharing the figure width.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Title drawn above the panel.
    pub title: String,
    /// Label of the x axis, with unit.
    pub x_label: String,
    /// Label of the y axis, with unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series<'a>>,
    /// x axis scale.
    pub x_scale: Scale,
    /// Horizontal lines (value, label) such as limits.
    pub hlines: Vec<(f64, String)>,
    /// Legend position.
    pub legend: Legend,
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
            hlines: Vec::new(),
            legend: Legend::UpperRight,
        }
    }

    /// Put the legend at `pos`.
    pub fn legend_at(mut self, pos: Legend) -> Self {
        self.legend = pos;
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

const PALETTE: [RGBColor; 6] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x55, 0x55, 0x55),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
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
    let size = (1000u32, 320u32 * panels.len() as u32 + 40);
    match ext.as_str() {
        "svg" => write_atomic_via_path(path, |tmp| {
            let root = SVGBackend::new(tmp, size).into_drawing_area();
            render(&root, panels)?;
            root.present().context("cannot finish the SVG")?;
            Ok(())
        })?,
        "png" => write_atomic_via_path(path, |tmp| {
            let root = BitMapBackend::new(tmp, size).into_drawing_area();
            render(&root, panels)?;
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

fn finite_range(vals: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in vals {
        if v.is_finite() && (!log || v > 0.0) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        return None;
    }
    if log {
        return Some((lo, if hi > lo { hi } else { lo * 10.0 }));
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        lo.abs().max(1.0) * 0.1
    };
    Some((lo - pad, hi + pad))
}

fn render<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, panels: &[Panel<'_>]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let log_x = panel.x_scale == Scale::Log;
        let (x0, x1) = finite_range(panel.series.iter().flat_map(|s| s.x.iter().copied()), log_x)
            .unwrap_or((0.0, 1.0));
        let (y0, y1) = finite_range(
            panel
                .series
                .iter()
                .flat_map(|s| s.y.iter().copied())
                .chain(panel.hlines.iter().map(|h| h.0)),
            false,
        )
        .unwrap_or((0.0, 1.0));
        let mut builder = ChartBuilder::on(area);
        builder
            .caption(&panel.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70);
        macro_rules! body {
            ($chart:ident) => {{
                $chart
                    .configure_mesh()
                    .x_desc(panel.x_label.as_str())
                    .y_desc(panel.y_label.as_str())
                    .label_style(("sans-serif", 14))
                    .axis_desc_style(("sans-serif", 15))
                    .light_line_style(RGBColor(235, 235, 235))
                    .draw()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                for (v, label) in &panel.hlines {
                    let style = ShapeStyle::from(&color(5)).stroke_width(1);
                    let anno = $chart
                        .draw_series(DashedLineSeries::new(vec![(x0, *v), (x1, *v)], 6, 4, style))
                        .map_err(|e| anyhow::anyhow!("{e}"))?;
                    // An empty label draws the line without a legend entry.
                    if !label.is_empty() {
                        anno.label(label.as_str()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 16, y)], style)
                        });
                    }
                }
                for s in &panel.series {
                    let c = color(s.color);
                    let style = ShapeStyle::from(&c).stroke_width(2);
                    // A non-finite sample breaks the line: each finite run is drawn
                    // on its own (masked bins stay blank instead of being bridged).
                    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                    for (x, y) in s.x.iter().zip(s.y) {
                        if x.is_finite() && y.is_finite() && (!log_x || *x > 0.0) {
                            runs.last_mut().expect("one run").push((*x, *y));
                        } else if !runs.last().expect("one run").is_empty() {
                            runs.push(Vec::new());
                        }
                    }
                    for (i, pts) in runs.into_iter().filter(|r| !r.is_empty()).enumerate() {
                        let anno = if s.dashed {
                            $chart
                                .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                                .map_err(|e| anyhow::anyhow!("{e}"))?
                        } else {
                            $chart
                                .draw_series(LineSeries::new(pts, style))
                                .map_err(|e| anyhow::anyhow!("{e}"))?
                        };
                        if i == 0 && !s.label.is_empty() {
                            anno.label(s.label.as_str()).legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 16, y)], style)
                            });
                        }
                    }
                }
                $chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 14))
                    .position(match panel.legend {
                        Legend::UpperRight => SeriesLabelPosition::UpperRight,
                        Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                    })
                    .draw()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            }};
        }
        if log_x {
            let mut chart = builder
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            body!(chart);
        } else {
            let mut chart = builder
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            body!(chart);
        }
    }
    Ok(())
}
