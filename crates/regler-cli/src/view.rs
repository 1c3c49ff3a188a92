//! `regler view RUN.csv`: a self-contained HTML page with the run in 3-D (three.js, bundled
//! into the page: it works offline from a file).
//!
//! The page's script is `assets/viewer.js`, built from `viewer/src/main.js` by
//! `cd viewer && npm ci && npm run build`. The data it shows is computed here with regler's
//! forward kinematics from the run's joint angles: every joint origin, the flange and the
//! cabin point per frame (base frame, m), the cabin orientation, ω′ and each joint's distance
//! to its range limits.

use crate::load_model;
use clap::Args;
use regler::kinematics::{placements, Joints};
use regler::Model;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The bundled page script (three.js and the viewer).
const VIEWER_JS: &str = include_str!("../assets/viewer.js");

/// Frames per second of run time the page animates.
const FRAME_RATE: f64 = 50.0;

/// Most points of each drawn path.
const MAX_PATH_POINTS: usize = 5000;

#[derive(Args)]
pub struct ViewArgs {
    /// A run's CSV (from `simulate`, `paper`, `loops`, …).
    pub run: PathBuf,
    /// Robot model of the run (TOML or URDF); default: the embedded KUKA KR 500.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The page to write (default: the run's name with `_view.html`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// What the page shows, read from a run's CSV.
pub struct ViewData {
    t: Vec<f64>,
    q: Vec<Joints>,
    omega_prime: Vec<f64>,
    desired: Vec<[f64; 3]>,
    actual: Vec<[f64; 3]>,
}

/// The columns the page needs, from a run's CSV.
pub fn read_run(path: &Path) -> Result<ViewData, String> {
    let mut names = vec!["t_s".to_string(), "omega_prime".to_string()];
    names.extend((1..=6).map(|i| format!("q{i}_deg")));
    names.extend(["x", "y", "z"].iter().map(|c| format!("desired_{c}_m")));
    names.extend(["x", "y", "z"].iter().map(|c| format!("actual_{c}_m")));
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let rows = crate::output::read_columns(path, &refs)?;
    if rows.is_empty() {
        return Err(format!("{}: the run has no samples", path.display()));
    }
    Ok(ViewData {
        t: rows.iter().map(|r| r[0]).collect(),
        omega_prime: rows.iter().map(|r| r[1]).collect(),
        q: rows.iter().map(|r| Joints::from_fn(|i, _| r[2 + i].to_radians())).collect(),
        desired: rows.iter().map(|r| [r[8], r[9], r[10]]).collect(),
        actual: rows.iter().map(|r| [r[11], r[12], r[13]]).collect(),
    })
}

fn list(out: &mut String, v: impl IntoIterator<Item = f64>, decimals: usize) {
    out.push('[');
    for (i, x) in v.into_iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        // JSON has no NaN: an undefined value (e.g. ω′ outside the ranges) is written as 0.
        let x = if x.is_finite() { x } else { 0.0 };
        let _ = write!(out, "{x:.decimals$}");
    }
    out.push(']');
}

fn json_string(s: &str) -> String {
    serde_json::to_string(s).expect("a string serialises")
}

/// Each joint's distance to the nearer end of its range as a share of half the range (1 at
/// the centre, 0 at a limit; 1 for an unlimited joint).
fn limit_distance(model: &Model, q: &Joints) -> [f64; 6] {
    std::array::from_fn(|i| match model.joints[i].range {
        Some((lo, hi)) => ((q[i] - lo).min(hi - q[i]) / (0.5 * (hi - lo))).clamp(0.0, 1.0),
        None => 1.0,
    })
}

/// The page's data as JSON.
pub fn data_json(name: &str, model: &Model, d: &ViewData) -> String {
    let n = d.t.len();
    let ts = if n > 1 { (d.t[n - 1] - d.t[0]) / (n - 1) as f64 } else { 1.0 };
    let every = ((1.0 / FRAME_RATE) / ts).round().max(1.0) as usize;
    let mut frames: Vec<usize> = (0..n).step_by(every).collect();
    if frames.last() != Some(&(n - 1)) {
        frames.push(n - 1);
    }
    let mut points = Vec::with_capacity(frames.len() * 8 * 3);
    let mut rot = Vec::with_capacity(frames.len() * 9);
    let mut dist = Vec::with_capacity(frames.len() * 6);
    let mut limiting = Vec::with_capacity(frames.len());
    for &k in &frames {
        let p = placements(model, &d.q[k]);
        for o in p.origin.iter().chain([&p.flange_pos, &p.tool_pos]) {
            points.extend([o.x, o.y, o.z]);
        }
        for i in 0..3 {
            rot.extend([p.tool_rot[(i, 0)], p.tool_rot[(i, 1)], p.tool_rot[(i, 2)]]);
        }
        let ld = limit_distance(model, &d.q[k]);
        limiting.push((0..6).fold(0, |b, i| if ld[i] < ld[b] { i } else { b }) as f64);
        dist.extend(ld);
    }
    let path_every = n.div_ceil(MAX_PATH_POINTS).max(1);
    let path = |v: &[[f64; 3]]| -> Vec<f64> { v.iter().step_by(path_every).chain(v.last()).flat_map(|p| *p).collect() };
    let mut s = String::new();
    let _ = write!(s, "{{\"name\":{},\"model\":{},\"n_joints\":6,", json_string(name), json_string(&model.name));
    let names: Vec<String> = model.joints.iter().map(|j| json_string(&j.name)).collect();
    let _ = write!(s, "\"joint_names\":[{}],", names.join(","));
    let _ = write!(
        s,
        "\"point_names\":[{},\"flange\",\"cabin\"],",
        model.joints.iter().map(|j| json_string(&j.name)).collect::<Vec<_>>().join(",")
    );
    s.push_str("\"cabin_size\":[1.0,1.0,0.8],\"t\":");
    list(&mut s, frames.iter().map(|&k| d.t[k]), 4);
    s.push_str(",\"points\":");
    list(&mut s, points, 6);
    s.push_str(",\"tool_rot\":");
    list(&mut s, rot, 6);
    s.push_str(",\"omega_prime\":");
    list(&mut s, frames.iter().map(|&k| d.omega_prime[k]), 5);
    s.push_str(",\"limit_distance\":");
    list(&mut s, dist, 4);
    s.push_str(",\"limiting\":");
    list(&mut s, limiting, 0);
    for (key, v) in [("desired", &d.desired), ("actual", &d.actual)] {
        let _ = write!(s, ",\"{key}\":[");
        let flat = path(v);
        for (i, c) in flat.chunks(3).enumerate() {
            if i > 0 {
                s.push(',');
            }
            let _ = write!(s, "[{:.6},{:.6},{:.6}]", c[0], c[1], c[2]);
        }
        s.push(']');
    }
    s.push('}');
    s
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Where a page's script is.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Script {
    /// In the page (one self-contained file).
    Inline,
    /// In `viewer.js` beside the page (many pages in one folder share it).
    Beside,
}

/// The file name of the shared script ([`Script::Beside`]).
pub const SCRIPT_FILE: &str = "viewer.js";

/// The whole page.
pub fn page(name: &str, model: &Model, d: &ViewData, script: Script) -> String {
    let data = data_json(name, model, d).replace("</", "<\\/");
    let script = match script {
        Script::Inline => format!("<script>{VIEWER_JS}</script>"),
        Script::Beside => format!("<script src=\"{SCRIPT_FILE}\"></script>"),
    };
    let title = escape_html(&format!("{name} on {} — regler 3-D view", model.name));
    format!(
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 12px; color: #222; }}
#bar {{ display: flex; gap: 10px; align-items: center; flex-wrap: wrap; margin: 6px 0; }}
#slider {{ flex: 1; min-width: 200px; }}
#readout {{ font-variant-numeric: tabular-nums; }}
#view {{ width: 100%; border: 1px solid #ccc; box-sizing: border-box; overflow: hidden; }}
html, body {{ overflow-x: hidden; }}
.key {{ color: #555; font-size: 0.9em; }}
</style></head>
<body>
<h2>{title}</h2>
<div id="bar">
<button id="play">play</button>
<label>speed <select id="speed"><option value="0.25">0.25×</option><option value="0.5">0.5×</option><option value="1" selected>1×</option><option value="2">2×</option><option value="4">4×</option></select></label>
<input id="slider" type="range" min="0" max="0" value="0" aria-label="time">
<label>colour by <select id="colour"><option value="omega_prime">ω′ (green 1, red 0)</option><option value="limits">joint limits (red at a limit, limiting joint larger)</option></select></label>
</div>
<div id="readout"></div>
<div id="view"></div>
<p class="key">Arm: links from joint to joint, flange, cabin (a 1 m box around the cabin point, its axes x red, y green, z blue). Paths: desired dashed black, actual blue. Base frame, z up, grid 0.5 m. Drag to turn, scroll to zoom.</p>
<script id="regler-data" type="application/json">{data}</script>
{script}
</body></html>
"#
    )
}

/// `regler view`.
pub fn cmd_view(a: &ViewArgs) -> Result<(), String> {
    let model = load_model(&a.model)?;
    let d = read_run(&a.run)?;
    let name = a.run.file_stem().map_or("run".to_string(), |s| s.to_string_lossy().into_owned());
    let out = a.out.clone().unwrap_or_else(|| a.run.with_file_name(format!("{name}_view.html")));
    crate::fresh_file(&out, "--out")?;
    std::fs::write(&out, page(&name, &model, &d, Script::Inline)).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {} ({} samples, model {})", out.display(), d.t.len(), model.name);
    Ok(())
}

/// Write the view page of a run next to its CSV, with the shared script `viewer.js` in the
/// same folder (for `paper` and `report`); the page's file name.
pub fn write_beside(csv: &Path, model: &Model) -> Result<String, String> {
    let d = read_run(csv)?;
    let name = csv.file_stem().map_or("run".to_string(), |s| s.to_string_lossy().into_owned());
    let file = format!("{name}_view.html");
    let out = csv.with_file_name(&file);
    std::fs::write(&out, page(&name, model, &d, Script::Beside)).map_err(|e| format!("{}: {e}", out.display()))?;
    let js = csv.with_file_name(SCRIPT_FILE);
    std::fs::write(&js, VIEWER_JS).map_err(|e| format!("{}: {e}", js.display()))?;
    Ok(file)
}
