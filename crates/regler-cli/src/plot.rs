//! Pictures of a simulation run, each as PNG and SVG. The font is embedded (DejaVu Sans), so
//! no system font is needed.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use regler::sim::Sample;
use regler::Model;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans.ttf");
        // Registration only fails on a malformed font, which the embedded one is not.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

type DrawResult = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

const DESIRED: RGBColor = RGBColor(120, 120, 120);
const ACTUAL: RGBColor = RGBColor(200, 40, 40);
const OMEGA: RGBColor = RGBColor(30, 90, 200);

/// `base` with `.ext` appended (not replacing: names may contain dots, e.g. `kg=0.05`).
pub fn with_ext(base: &Path, ext: &str) -> std::path::PathBuf {
    let mut s = base.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    s.into()
}

/// Panels of grouped bars: (y label, groups of (group name, one value per series)).
pub type BarPanels = [(String, Vec<(String, Vec<f64>)>)];

/// One picture.
pub enum Figure<'a, const N: usize = 6> {
    /// Desired vs actual path in 3-D.
    Path3d(&'a str, &'a [Sample<N>]),
    /// Desired vs actual per task component.
    Tracking(&'a str, &'a [Sample<N>], &'a [usize]),
    /// ω and ω′ over time.
    Objectives(&'a str, &'a [Sample<N>]),
    /// Joints against their ranges.
    Joints(&'a str, &'a [Sample<N>], &'a Model<N>),
    /// Grouped bars: title, the series (one colour each), and panels of (y label, groups of
    /// (group name, one value per series)).
    GroupedBars(&'a str, &'a [String], &'a BarPanels),
    /// Named series against an x axis: title, x label, y label, x values, lines.
    Series(&'a str, &'a str, &'a str, &'a [f64], &'a [(String, Vec<f64>)]),
    /// Closed vs open loop per task axis and the position error.
    Loops(&'a str, &'a [Sample<N>], &'a [Sample<N>]),
    /// Heat map: title, x name and values, y name and values, z\[y]\[x], z label.
    Heatmap(&'a str, &'a str, &'a [f64], &'a str, &'a [f64], &'a [Vec<f64>], &'a str),
}

/// The figures that draw no run (bars, series, heat maps): their joint count is irrelevant.
pub type Chart<'a> = Figure<'a, 6>;

impl<const N: usize> Figure<'_, N> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult {
        match self {
            Figure::Path3d(t, s) => path3d(area, t, s),
            Figure::Tracking(t, s, c) => tracking(area, t, s, c),
            Figure::Objectives(t, s) => objectives(area, t, s),
            Figure::Joints(t, s, m) => joints(area, t, s, m),
            Figure::GroupedBars(t, names, panels) => grouped_bars(area, t, names, panels),
            Figure::Series(t, xl, yl, x, lines) => series(area, t, xl, yl, x, lines),
            Figure::Loops(t, closed, open) => loops(area, t, closed, open),
            Figure::Heatmap(t, xn, xs, yn, ys, z, zl) => heatmap(area, t, (xn, xs), (yn, ys), z, zl),
        }
    }

    /// Render into `<base>.png` and `<base>.svg`.
    pub fn save(&self, base: &Path, size: (u32, u32)) -> DrawResult {
        register_font();
        let png = with_ext(base, "png");
        let svg = with_ext(base, "svg");
        // Each picture is drawn beside its name and renamed when whole (output::write_whole).
        crate::output::write_whole(
            &png,
            |part| {
                let root = BitMapBackend::new(part, size).into_drawing_area();
                root.fill(&WHITE).map_err(err)?;
                self.draw(&root)?;
                root.present().map_err(|e| format!("{}: {e}", png.display()))
            },
            |e| format!("{}: {e}", png.display()),
        )?;
        crate::output::write_whole(
            &svg,
            |part| {
                let root = SVGBackend::new(part, size).into_drawing_area();
                root.fill(&WHITE).map_err(err)?;
                self.draw(&root)?;
                root.present().map_err(|e| format!("{}: {e}", svg.display()))
            },
            |e| format!("{}: {e}", svg.display()),
        )
    }
}

fn range_of(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

/// A generic time-series panel with one or two lines.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    ylabel: &str,
    t: &[f64],
    lines: &[(&str, RGBColor, Vec<f64>)],
    bands: &[(f64, f64)],
) -> DrawResult {
    panel_x(area, title, "t (s)", ylabel, t, lines, bands)
}

/// A panel with a chosen x label.
fn panel_x<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    t: &[f64],
    lines: &[(&str, RGBColor, Vec<f64>)],
    bands: &[(f64, f64)],
) -> DrawResult {
    let tmax = t.last().copied().unwrap_or(1.0).max(1e-3);
    let tmin = t.first().copied().unwrap_or(0.0).min(tmax - 1e-3);
    let mut all: Vec<f64> = lines.iter().flat_map(|l| l.2.iter().copied()).collect();
    for (a, b) in bands {
        all.push(*a);
        all.push(*b);
    }
    let (lo, hi) = range_of(all.into_iter());
    // The caption says which line is which (no legend box over the data) when every line's
    // colour has a name; the desired curve is dashed and drawn last, on top.
    let keys: Option<Vec<String>> = lines
        .iter()
        .map(|l| if l.0 == "desired" { Some("dashed: desired".to_string()) } else { colour_name(l.1).map(|c| format!("{c}: {}", l.0)) })
        .collect();
    let keyed = lines.len() > 1 && keys.is_some();
    let caption = match (&keys, keyed) {
        (Some(k), true) => {
            // With the desired curve and one other line, "solid" says enough.
            let k: Vec<String> = if lines.len() == 2 && lines.iter().any(|l| l.0 == "desired") {
                k.iter()
                    .map(|s| if s.starts_with("dashed") { s.clone() } else { format!("solid: {}", s.split(": ").nth(1).unwrap_or("")) })
                    .collect()
            } else {
                k.clone()
            };
            format!("{title}   ({})", k.join(", "))
        }
        _ => title.to_string(),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(tmin..tmax, lo..hi)
        .map_err(err)?;
    let (xd, yd) = (decimals(tmax - tmin), decimals(hi - lo));
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .x_label_formatter(&|v| tick(*v, xd))
        .y_label_formatter(&|v| tick(*v, yd))
        .label_style(("sans-serif", 12))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    for (a, b) in bands {
        chart.draw_series(std::iter::once(Rectangle::new([(0.0, *a), (tmax, *b)], RGBColor(255, 220, 220).filled()))).map_err(err)?;
    }
    let mut order: Vec<&(&str, RGBColor, Vec<f64>)> = lines.iter().collect();
    order.sort_by_key(|l| l.0 == "desired");
    for (name, color, ys) in order {
        let c = *color;
        let points = t.iter().copied().zip(ys.iter().copied());
        let series = if *name == "desired" {
            chart.draw_series(DashedLineSeries::new(points, 7, 5, c.stroke_width(2)))
        } else {
            chart.draw_series(LineSeries::new(points, c.stroke_width(2)))
        };
        series.map_err(err)?.label(*name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    if lines.len() > 1 && !keyed {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// Decimals for tick labels over a span: enough to tell neighbouring ticks apart.
fn decimals(span: f64) -> usize {
    match span.abs() {
        s if s >= 20.0 => 0,
        s if s >= 2.0 => 1,
        s if s >= 0.2 => 2,
        s if s >= 0.02 => 3,
        _ => 4,
    }
}

/// The name of a line colour, for keys in captions.
fn colour_name(c: RGBColor) -> Option<&'static str> {
    match c {
        ACTUAL => Some("red"),
        OMEGA => Some("blue"),
        DESIRED => Some("grey"),
        _ => None,
    }
}

/// A tick label with `d` decimals, never "-0.0".
fn tick(v: f64, d: usize) -> String {
    let s = format!("{v:.d$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// Desired vs actual cabin path (m): top (x–y), side (x–z) and front (y–z) views at equal
/// scale, and a 3-D view turned so that the path is seen as open as possible (not edge-on).
/// The desired path is dashed and drawn on top; the key is in the caption.
pub fn path3d<DB: DrawingBackend, const N: usize>(area: &DrawingArea<DB, Shift>, title: &str, s: &[Sample<N>]) -> DrawResult {
    let area = area.titled(&format!("{title}   (dashed grey: desired, solid red: actual)"), ("sans-serif", 17)).map_err(err)?;
    let cells = area.split_evenly((2, 2));
    for (cell, (a, b, name)) in cells.iter().zip([(0, 1, "top view"), (0, 2, "side view"), (1, 2, "front view")]) {
        ortho_view(cell, name, s, a, b)?;
    }
    view3d(&cells[3], s)
}

const AXIS_LABELS: [&str; 3] = ["x (m)", "y (m)", "z (m)"];

/// One orthographic view of the path onto pose components `a` (right) and `b` (up), both axes
/// at the same scale.
fn ortho_view<DB: DrawingBackend, const N: usize>(
    area: &DrawingArea<DB, Shift>,
    name: &str,
    s: &[Sample<N>],
    a: usize,
    b: usize,
) -> DrawResult {
    let r = |i: usize| range_of(s.iter().flat_map(|x| [x.desired[i], x.actual[i]]));
    let (mut ra, mut rb) = (r(a), r(b));
    // Equal scale: widen the narrower range to the plot's aspect (label areas taken off).
    let (w, h) = area.dim_in_pixel();
    let (pw, ph) = ((w as f64 - 70.0).max(10.0), (h as f64 - 60.0).max(10.0));
    let (sa, sb) = (ra.1 - ra.0, rb.1 - rb.0);
    let per_px = (sa / pw).max(sb / ph);
    let grow = |r: (f64, f64), span: f64| {
        let c = 0.5 * (r.0 + r.1);
        (c - 0.5 * span, c + 0.5 * span)
    };
    ra = grow(ra, per_px * pw);
    rb = grow(rb, per_px * ph);
    let mut chart = ChartBuilder::on(area)
        .caption(name, ("sans-serif", 14))
        .margin(6)
        .x_label_area_size(30)
        .y_label_area_size(54)
        .build_cartesian_2d(ra.0..ra.1, rb.0..rb.1)
        .map_err(err)?;
    let (da, db) = (decimals(ra.1 - ra.0), decimals(rb.1 - rb.0));
    chart
        .configure_mesh()
        .x_desc(AXIS_LABELS[a])
        .y_desc(AXIS_LABELS[b])
        .x_label_formatter(&|v| tick(*v, da))
        .y_label_formatter(&|v| tick(*v, db))
        .x_labels(6)
        .y_labels(6)
        .label_style(("sans-serif", 11))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    chart.draw_series(LineSeries::new(s.iter().map(|p| (p.actual[a], p.actual[b])), ACTUAL.stroke_width(2))).map_err(err)?;
    chart.draw_series(DashedLineSeries::new(s.iter().map(|p| (p.desired[a], p.desired[b])), 7, 5, DESIRED.stroke_width(2))).map_err(err)?;
    Ok(())
}

/// Yaw and pitch (rad) of the 3-D view that shows the closed path `pts` (plotter axes: x, up,
/// depth) with the largest projected area; a standard view when the path has no area.
fn best_view(pts: &[(f64, f64, f64)]) -> (f64, f64) {
    const DEFAULT: (f64, f64) = (0.6, 0.45);
    if pts.len() < 3 {
        return DEFAULT;
    }
    // Each axis mapped onto [0, 1000], as the chart maps its ranges onto the box.
    let span = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        let (lo, hi) = pts.iter().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        (lo, (hi - lo).max(1e-9))
    };
    let (sx, sy, sz) = (span(&|p| p.0), span(&|p| p.1), span(&|p| p.2));
    let step = (pts.len() / 400).max(1);
    let cube: Vec<(f64, f64, f64)> = pts
        .iter()
        .step_by(step)
        .map(|p| (1000.0 * (p.0 - sx.0) / sx.1, 1000.0 * (p.1 - sy.0) / sy.1, 1000.0 * (p.2 - sz.0) / sz.1))
        .collect();
    let area = |yaw: f64, pitch: f64| {
        let mut b = plotters::coord::ranged3d::ProjectionMatrixBuilder::new();
        b.yaw = yaw;
        b.pitch = pitch;
        b.scale = 1.0;
        b.set_pivot((500, 500, 500), (0, 0));
        let m = b.into_matrix();
        let q: Vec<(f64, f64)> = cube.iter().map(|&p| m * p).map(|(x, y)| (x as f64, y as f64)).collect();
        let n = q.len();
        (0..n).map(|i| q[i].0 * q[(i + 1) % n].1 - q[(i + 1) % n].0 * q[i].1).sum::<f64>().abs() * 0.5
    };
    let mut best = (area(DEFAULT.0, DEFAULT.1), DEFAULT);
    for yi in -8..=8 {
        // Pitch at most 35°: z stays recognisably up.
        for pi in 4..=10 {
            let (yaw, pitch) = (yi as f64 * 0.1, pi as f64 * 0.05);
            let a = area(yaw, pitch);
            if a > best.0 * 1.02 {
                best = (a, (yaw, pitch));
            }
        }
    }
    // A path without area (a line): keep the standard view.
    if best.0 < 1e3 {
        DEFAULT
    } else {
        best.1
    }
}

/// The path in 3-D (plotters' axes: x, z up, y into the picture), turned by [`best_view`].
fn view3d<DB: DrawingBackend, const N: usize>(area: &DrawingArea<DB, Shift>, s: &[Sample<N>]) -> DrawResult {
    let r = |i: usize| range_of(s.iter().flat_map(|x| [x.desired[i], x.actual[i]]));
    let (x, y, z) = (r(0), r(1), r(2));
    let desired: Vec<(f64, f64, f64)> = s.iter().map(|p| (p.desired[0], p.desired[2], p.desired[1])).collect();
    let (yaw, pitch) = best_view(&desired);
    let mut chart = ChartBuilder::on(area)
        .caption("3-D view: x and y across, z up (m)", ("sans-serif", 14))
        .margin(6)
        .build_cartesian_3d(x.0..x.1, z.0..z.1, y.0..y.1)
        .map_err(err)?;
    chart.with_projection(|mut p| {
        p.pitch = pitch;
        p.yaw = yaw;
        p.scale = 0.75;
        p.into_matrix()
    });
    let (dx, dy, dz) = (decimals(x.1 - x.0), decimals(y.1 - y.0), decimals(z.1 - z.0));
    chart
        .configure_axes()
        .x_formatter(&|v| tick(*v, dx))
        .y_formatter(&|v| tick(*v, dz))
        .z_formatter(&|v| tick(*v, dy))
        .x_labels(4)
        .y_labels(4)
        .z_labels(4)
        .label_style(("sans-serif", 10))
        .draw()
        .map_err(err)?;
    chart.draw_series(LineSeries::new(s.iter().map(|p| (p.actual[0], p.actual[2], p.actual[1])), ACTUAL.stroke_width(2))).map_err(err)?;
    chart.draw_series(LineSeries::new(desired.iter().copied().step_by(4), DESIRED.stroke_width(1))).map_err(err)?;
    chart.draw_series(desired.iter().step_by(25).map(|&p| Circle::new(p, 2, DESIRED.filled()))).map_err(err)?;
    Ok(())
}

/// Desired vs actual per task axis (x, y, z in m; r, p, h in deg).
pub fn tracking<DB: DrawingBackend, const N: usize>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    s: &[Sample<N>],
    comps: &[usize],
) -> DrawResult {
    let t: Vec<f64> = s.iter().map(|x| x.t).collect();
    let areas = area.titled(title, ("sans-serif", 18)).map_err(err)?.split_evenly((comps.len().div_ceil(2), 2));
    for (a, &c) in areas.iter().zip(comps) {
        let (scale, unit) = if c < 3 { (1.0, "m") } else { (180.0 / std::f64::consts::PI, "deg") };
        let name = regler::task::AXIS_NAMES[c];
        let des: Vec<f64> = s.iter().map(|x| x.desired[c] * scale).collect();
        let act: Vec<f64> = s.iter().map(|x| x.actual[c] * scale).collect();
        panel(a, name, unit, &t, &[("desired", DESIRED, des), ("actual", ACTUAL, act)], &[])?;
    }
    Ok(())
}

/// ω (eq. 11) and ω′ (eq. 9) over time.
pub fn objectives<DB: DrawingBackend, const N: usize>(area: &DrawingArea<DB, Shift>, title: &str, s: &[Sample<N>]) -> DrawResult {
    let t: Vec<f64> = s.iter().map(|x| x.t).collect();
    let areas = area.titled(title, ("sans-serif", 18)).map_err(err)?.split_evenly((2, 1));
    panel(&areas[0], "ω = P·√det(J·Jᵀ) (eq. 11)", "ω", &t, &[("ω", OMEGA, s.iter().map(|x| x.omega).collect())], &[])?;
    panel(
        &areas[1],
        "ω′ = (1 − e^(−k1·P))·(1 − e^(−k2·det(J·Jᵀ))) (eq. 9)",
        "ω′",
        &t,
        &[("ω′", ACTUAL, s.iter().map(|x| x.omega_prime).collect())],
        &[],
    )
}

/// Joint set-points against their ranges (deg); the shaded bands are outside the range.
pub fn joints<DB: DrawingBackend, const N: usize>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    s: &[Sample<N>],
    model: &Model<N>,
) -> DrawResult {
    let t: Vec<f64> = s.iter().map(|x| x.t).collect();
    let areas = area.titled(title, ("sans-serif", 18)).map_err(err)?.split_evenly((N.div_ceil(2), 2));
    for (i, a) in areas.iter().enumerate().take(N) {
        let j = &model.joints[i];
        // Degrees for a revolute joint, metres for a prismatic one (a rail).
        let (scale, unit) = if j.kind == regler::model::JointKind::Prismatic { (1.0, "m") } else { (180.0 / std::f64::consts::PI, "deg") };
        let q: Vec<f64> = s.iter().map(|x| x.q_cmd[i] * scale).collect();
        let bands: Vec<(f64, f64)> = match j.range {
            Some((lo, hi)) => {
                let (lo, hi) = (lo * scale, hi * scale);
                let w = (hi - lo) * 0.06;
                vec![(lo - w, lo), (hi, hi + w)]
            }
            None => vec![],
        };
        let label = if j.range.is_some() { format!("{} (shaded: outside range)", j.name) } else { format!("{} (unlimited)", j.name) };
        panel(a, &label, unit, &t, &[(j.name.as_str(), OMEGA, q)], &bands)?;
    }
    Ok(())
}

/// Bar chart of labelled values.
/// Bars grouped by name, one colour per series with the key in the caption, one panel per
/// unit; a zero bar is marked with a 0 so that it does not read as missing.
pub fn grouped_bars<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, title: &str, names: &[String], panels: &BarPanels) -> DrawResult {
    let key: Vec<String> = names.iter().enumerate().map(|(i, n)| format!("{}: {n}", PALETTE_NAMES[i % PALETTE.len()])).collect();
    let area = area.titled(&format!("{title}   ({})", key.join(", ")), ("sans-serif", 16)).map_err(err)?;
    let widths: Vec<usize> = panels.iter().map(|p| p.1.len().max(1)).collect();
    let total: usize = widths.iter().sum();
    let (w, _) = area.dim_in_pixel();
    let mut rest = area.clone();
    for (k, (ylabel, groups)) in panels.iter().enumerate() {
        let (cell, r) = if k + 1 < panels.len() {
            let px = (w as usize * widths[k] / total) as i32;
            let (a, b) = rest.split_horizontally(px);
            (a, b)
        } else {
            (rest.clone(), rest.clone())
        };
        rest = r;
        let ns = names.len().max(1);
        let hi = groups.iter().flat_map(|g| g.1.iter().copied()).fold(0.0, f64::max).max(1e-9) * 1.15;
        // x: group i spans [i, i + 1); its bars fill the middle 80 %.
        let mut chart = ChartBuilder::on(&cell)
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..groups.len() as f64, 0.0..hi)
            .map_err(err)?;
        let yd = decimals(hi);
        chart
            .configure_mesh()
            .y_desc(ylabel.as_str())
            .disable_x_mesh()
            .x_labels(groups.len() * 2 + 1)
            .x_label_formatter(&|v| {
                let i = v.floor() as usize;
                if (v - i as f64 - 0.5).abs() < 1e-6 && i < groups.len() {
                    groups[i].0.clone()
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| tick(*v, yd))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        for (gi, (_, vals)) in groups.iter().enumerate() {
            let bw = 0.8 / ns as f64;
            for (si, v) in vals.iter().enumerate() {
                let x0 = gi as f64 + 0.1 + si as f64 * bw;
                let c = PALETTE[si % PALETTE.len()];
                chart.draw_series(std::iter::once(Rectangle::new([(x0, 0.0), (x0 + bw * 0.9, *v)], c.filled()))).map_err(err)?;
                if *v == 0.0 {
                    let style = ("sans-serif", 12).into_font().color(&c);
                    chart.draw_series(std::iter::once(Text::new("0", (x0 + bw * 0.3, hi * 0.02), style))).map_err(err)?;
                }
            }
        }
    }
    Ok(())
}

/// Colour names of [`PALETTE`], for keys in captions.
const PALETTE_NAMES: [&str; 6] = ["red", "blue", "green", "orange", "purple", "grey"];

const PALETTE: [RGBColor; 6] = [
    RGBColor(200, 40, 40),
    RGBColor(30, 90, 200),
    RGBColor(20, 150, 60),
    RGBColor(230, 140, 0),
    RGBColor(130, 60, 170),
    RGBColor(90, 90, 90),
];

/// Several series against a shared x axis.
pub fn series<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xl: &str,
    yl: &str,
    x: &[f64],
    lines: &[(String, Vec<f64>)],
) -> DrawResult {
    let l: Vec<(&str, RGBColor, Vec<f64>)> =
        lines.iter().enumerate().map(|(i, (n, v))| (n.as_str(), PALETTE[i % PALETTE.len()], v.clone())).collect();
    panel_x(area, title, xl, yl, x, &l, &[])
}

/// Desired, closed-loop and open-loop cabin position per axis, and both position errors.
pub fn loops<DB: DrawingBackend, const N: usize>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    closed: &[Sample<N>],
    open: &[Sample<N>],
) -> DrawResult {
    let t: Vec<f64> = closed.iter().map(|x| x.t).collect();
    let areas = area.titled(title, ("sans-serif", 18)).map_err(err)?.split_evenly((2, 2));
    for (c, a) in areas.iter().take(3).enumerate() {
        let name = regler::task::AXIS_NAMES[c];
        panel(
            a,
            name,
            "m",
            &t,
            &[
                ("desired", DESIRED, closed.iter().map(|x| x.desired[c]).collect()),
                ("closed loop", ACTUAL, closed.iter().map(|x| x.actual[c]).collect()),
                ("open loop", OMEGA, open.iter().map(|x| x.actual[c]).collect()),
            ],
            &[],
        )?;
    }
    panel(
        &areas[3],
        "position error",
        "mm",
        &t,
        &[
            ("closed loop", ACTUAL, closed.iter().map(|x| x.pos_error * 1e3).collect()),
            ("open loop", OMEGA, open.iter().map(|x| x.pos_error * 1e3).collect()),
        ],
        &[],
    )
}

fn heat_colour(u: f64) -> RGBColor {
    // Blue (low) to yellow (high).
    let u = if u.is_finite() { u.clamp(0.0, 1.0) } else { 1.0 };
    RGBColor((30.0 + 225.0 * u) as u8, (60.0 + 170.0 * u) as u8, (160.0 - 130.0 * u) as u8)
}

/// A heat map of z over two parameters, with each cell's value written in it.
pub fn heatmap<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x: (&str, &[f64]),
    y: (&str, &[f64]),
    z: &[Vec<f64>],
    zl: &str,
) -> DrawResult {
    let (nx, ny) = (x.1.len(), y.1.len());
    let vals: Vec<f64> = z.iter().flatten().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let span = if hi > lo { hi - lo } else { 1.0 };
    // Integers (counts) print as integers; other values with the decimals their spread needs.
    let integral = vals.iter().all(|v| v.fract() == 0.0);
    let fmt = |v: f64| if integral { format!("{v:.0}") } else { format!("{v:.*}", decimals(span).max(2)) };
    let area = area.titled(&format!("{title} — {zl}"), ("sans-serif", 18)).map_err(err)?;
    let (w, _) = area.dim_in_pixel();
    let (map, bar) = area.split_horizontally(w as i32 - 110);
    let mut chart = ChartBuilder::on(&map)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)
        .map_err(err)?;
    let (xs, ys) = (x.1.to_vec(), y.1.to_vec());
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x.0)
        .y_desc(y.0)
        .x_labels(nx * 2 + 1)
        .y_labels(ny * 2 + 1)
        .x_label_formatter(&|v| {
            let i = v.floor() as usize;
            if (v - i as f64 - 0.5).abs() < 1e-6 && i < xs.len() {
                format!("{}", xs[i])
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|v| {
            let i = v.floor() as usize;
            if (v - i as f64 - 0.5).abs() < 1e-6 && i < ys.len() {
                format!("{}", ys[i])
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(err)?;
    let centred = |c: &RGBColor| ("sans-serif", 13).into_font().color(c).pos(Pos::new(HPos::Center, VPos::Center));
    for (j, row) in z.iter().enumerate() {
        for (i, v) in row.iter().enumerate() {
            let (i, j) = (i as f64, j as f64);
            chart
                .draw_series(std::iter::once(Rectangle::new([(i, j), (i + 1.0, j + 1.0)], heat_colour((v - lo) / span).filled())))
                .map_err(err)?;
            let label = if v.is_finite() { fmt(*v) } else { "—".to_string() };
            // White on the dark end of the scale, black elsewhere.
            let ink = if (v - lo) / span < 0.35 { WHITE } else { BLACK };
            chart.draw_series(std::iter::once(Text::new(label, (i + 0.5, j + 0.5), centred(&ink)))).map_err(err)?;
        }
    }
    // Colour bar: the value scale of the cells, low at the bottom.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(12)
        .margin_bottom(52)
        .margin_right(8)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, lo..lo + span)
        .map_err(err)?;
    // Integer scales tick at integers only.
    let bar_labels = if integral { (span as usize).min(5) + 1 } else { 6 };
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&|v| if integral && (v - v.round()).abs() > 1e-9 { String::new() } else { fmt(*v) })
        .y_labels(bar_labels)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(err)?;
    let steps = 60;
    cb.draw_series((0..steps).map(|k| {
        let (a, b) = (lo + span * k as f64 / steps as f64, lo + span * (k + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], heat_colour((k as f64 + 0.5) / steps as f64).filled())
    }))
    .map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tick_tests {
    use super::*;

    #[test]
    fn ticks_never_read_minus_zero() {
        assert_eq!(tick(-0.0001, 2), "0.00");
        assert_eq!(tick(-0.0, 1), "0.0");
        assert_eq!(tick(-0.25, 2), "-0.25");
        assert_eq!(tick(3.0, 0), "3");
        assert_eq!(decimals(0.5), 2);
        assert_eq!(decimals(300.0), 0);
    }
}
