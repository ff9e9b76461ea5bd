//! The figure test (issue 12 item 5): every kind of figure piezoctl draws, from a fixed
//! case, as PNG and as SVG, looked at as a person would: every pixel (PNG) or point (SVG)
//! in the colour of a line lies inside a panel's frame (nothing strays over a title, a
//! label or another panel: plotters issue #549 drew long records across the figure), and
//! every panel shows a line. The finer checks (legend boxes off the data's extreme
//! points, equal axes on the Nyquist panel) are in the cli's plot tests, which see the
//! layout; this one sees only the files.

use std::path::{Path, PathBuf};

use crate::common::ok_at_root;

/// The house palette (crates/cli/src/plot/mod.rs, `PALETTE`): no grey in it, so that
/// anti-aliased text is never taken for a line.
const PALETTE: [[u8; 3]; 6] = [
    [0x1f, 0x77, 0xb4],
    [0xd6, 0x27, 0x28],
    [0x2c, 0xa0, 0x2c],
    [0xff, 0x7f, 0x0e],
    [0x94, 0x67, 0xbd],
    [0x50, 0x5a, 0x6e],
];

/// A panel's frame in pixels, borders included.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Frame {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Frame {
    fn contains(&self, x: f64, y: f64, tol: f64) -> bool {
        x >= self.x0 - tol && x <= self.x1 + tol && y >= self.y0 - tol && y <= self.y1 + tol
    }
}

/// The frames of a PNG: pairs of black rows at least half the image wide (text and
/// legend boxes are shorter), with the same ends.
fn png_frames(rgb: &[u8], w: usize) -> Vec<Frame> {
    let mut rows: Vec<(usize, usize, usize)> = Vec::new();
    for (y, row) in rgb.chunks_exact(3 * w).enumerate() {
        let mut x = 0;
        while x < w {
            let black = |x: usize| row[3 * x..3 * x + 3] == [0, 0, 0];
            if !black(x) {
                x += 1;
                continue;
            }
            let start = x;
            while x < w && black(x) {
                x += 1;
            }
            if x - start >= w / 2 {
                rows.push((y, start, x - 1));
            }
        }
    }
    rows.chunks_exact(2)
        .map(|p| {
            assert_eq!((p[0].1, p[0].2), (p[1].1, p[1].2), "frame rows {p:?}");
            Frame {
                x0: p[0].1 as f64,
                y0: p[0].0 as f64,
                x1: p[0].2 as f64,
                y1: p[1].0 as f64,
            }
        })
        .collect()
}

/// Check a PNG figure of `panels` panels; the palette pixels counted per frame.
fn check_png(path: &Path, panels: usize) -> Vec<usize> {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let (w, h) = (info.width as usize, info.height as usize);
    let rgb = &buf[..w * h * 3];
    let frames = png_frames(rgb, w);
    assert_eq!(
        frames.len(),
        panels,
        "{}: frames {frames:?}",
        path.display()
    );
    let mut seen = vec![0; panels];
    let mut outside = Vec::new();
    for (k, px) in rgb.chunks_exact(3).enumerate() {
        if PALETTE.iter().any(|c| c == px) {
            let (x, y) = ((k % w) as f64, (k / w) as f64);
            match frames.iter().position(|f| f.contains(x, y, 0.0)) {
                Some(i) => seen[i] += 1,
                None => outside.push((x, y)),
            }
        }
    }
    assert!(
        outside.is_empty(),
        "{}: {} line pixels outside every panel, first {:?}",
        path.display(),
        outside.len(),
        &outside[..outside.len().min(5)]
    );
    for (i, n) in seen.iter().enumerate() {
        assert!(
            *n > 50,
            "{}: panel {i} shows no line ({n} pixels)",
            path.display()
        );
    }
    seen
}

/// Attribute `name="..."` of an SVG element's text.
fn attr<'a>(el: &'a str, name: &str) -> Option<&'a str> {
    let k = el.find(&format!(" {name}=\""))? + name.len() + 3;
    Some(&el[k..k + el[k..].find('"')?])
}

/// Check an SVG figure of `panels` panels: the frames are the black unfilled rectangles
/// at least half the figure wide; every point of a line in a palette colour is in one.
fn check_svg(path: &Path, panels: usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let hex: Vec<String> = PALETTE
        .iter()
        .map(|c| format!("#{:02X}{:02X}{:02X}", c[0], c[1], c[2]))
        .collect();
    let num = |el: &str, a: &str| attr(el, a).and_then(|v| v.parse::<f64>().ok());
    let mut frames = Vec::new();
    let mut lines = Vec::new();
    for el in text.split('<').skip(1) {
        if el.starts_with("rect") && attr(el, "stroke") == Some("#000000") {
            let (x, y) = (num(el, "x").unwrap(), num(el, "y").unwrap());
            let (w, h) = (num(el, "width").unwrap(), num(el, "height").unwrap());
            if w >= 500.0 {
                frames.push(Frame {
                    x0: x,
                    y0: y,
                    x1: x + w,
                    y1: y + h,
                });
            }
        } else if el.starts_with("polyline") {
            let stroke = attr(el, "stroke").unwrap_or("").to_ascii_uppercase();
            if hex.contains(&stroke) {
                lines.push(attr(el, "points").unwrap_or("").to_string());
            }
        }
    }
    assert_eq!(
        frames.len(),
        panels,
        "{}: frames {frames:?}",
        path.display()
    );
    let mut seen = vec![0; panels];
    for pts in &lines {
        for p in pts.split_whitespace() {
            let (x, y) = p.split_once(',').unwrap();
            let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
            let i = frames.iter().position(|f| f.contains(x, y, 1.0));
            assert!(
                i.is_some(),
                "{}: a line point ({x}, {y}) outside every panel",
                path.display()
            );
            seen[i.unwrap()] += 1;
        }
    }
    assert!(
        seen.iter().all(|n| *n > 0),
        "{}: points per panel {seen:?}",
        path.display()
    );
}

/// Run `piezoctl ARGS... --plot DIR/NAME.{png,svg}` and check both figures.
fn figure(dir: &Path, name: &str, args: &[&str], panels: usize) -> PathBuf {
    for ext in ["png", "svg"] {
        let p = dir.join(format!("{name}.{ext}"));
        let mut a = args.to_vec();
        a.extend(["--plot", p.to_str().unwrap()]);
        ok_at_root(&a);
        if ext == "png" {
            check_png(&p, panels);
        } else {
            check_svg(&p, panels);
        }
    }
    dir.join(format!("{name}.png"))
}

/// Where to keep the figures to look at them (`PIEZOCTL_FIGURES=dir`), else a temporary
/// directory.
fn figure_dir() -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var_os("PIEZOCTL_FIGURES") {
        Some(d) => {
            std::fs::create_dir_all(&d).unwrap();
            (None, PathBuf::from(d))
        }
        None => {
            let t = tempfile::tempdir().unwrap();
            let p = t.path().to_path_buf();
            (Some(t), p)
        }
    }
}

#[test]
fn loop_figures_of_analyze_and_tune() {
    let (_t, dir) = figure_dir();
    figure(
        &dir,
        "analyze",
        &["analyze", "--controller", "data/controllers/zn_pi.toml"],
        5,
    );
    figure(
        &dir,
        "tune",
        &["tune", "--method", "zn", "--thesis-variant"],
        5,
    );
}

#[test]
fn identify_bode() {
    let (_t, dir) = figure_dir();
    let args = ["identify", "data/records/ident.mcap", "--structure", "arx"];
    figure(&dir, "identify", &args, 3);
}

#[test]
fn simulate_step_staircase_and_a_long_record() {
    let (_t, dir) = figure_dir();
    figure(
        &dir,
        "step",
        &["simulate", "--controller", "data/controllers/zn_pi.toml"],
        2,
    );
    figure(&dir, "staircase", &["simulate", "--staircase", "0.25um"], 2);
    // 2^19 samples of a chirp: the record of issue 12 item 1.
    let chirp = dir.join("chirp.mcap");
    let c = chirp.to_str().unwrap();
    ok_at_root(&[
        "excite",
        "--signal",
        "chirp",
        "--samples",
        "524288",
        "-o",
        c,
    ]);
    let args = [
        "simulate",
        "--input",
        c,
        "--plant",
        "data/plant/actuator_bj.toml",
    ];
    figure(&dir, "recorded", &args, 2);
}

#[test]
fn hybas_figures() {
    let (_t, dir) = figure_dir();
    let args = [
        "hybas",
        "--active",
        "eap",
        "--voltage",
        "200Vrms",
        "--points",
        "11",
    ];
    figure(&dir, "hybas_beam", &args, 1);
    figure(&dir, "hybas_study", &["hybas", "--trade-study"], 5);
}

#[test]
fn budget_figure() {
    let (_t, dir) = figure_dir();
    figure(&dir, "budget", &["budget", "--controller", "zn-pi"], 1);
}

#[test]
fn compare_figure() {
    // Measured and simulated output, the residual, and the residual tests with their
    // bounds (issue 12 item 4), on the shipped validation record (2^19 samples).
    let (_t, dir) = figure_dir();
    let args = [
        "compare",
        "data/plant/actuator_bj.toml",
        "data/records/valid.mcap",
    ];
    figure(&dir, "compare", &args, 4);
}
