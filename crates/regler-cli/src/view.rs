//! `regler view RUN.csv`: a self-contained HTML page with the run in 3-D (three.js, bundled
//! into the page: it works offline from a file).
//!
//! The page's script is `assets/viewer.js`, built from `viewer/src/main.js` by
//! `cd viewer && npm ci && npm run build`. The data it shows is computed here with regler's
//! forward kinematics from the run's joint angles: every joint origin, the flange and the
//! cabin point per frame (base frame, m), the cabin orientation, ω′ and each joint's distance
//! to its range limits.

use clap::Args;
use regler::kinematics::{placements, Joints, JointsN};
use regler::model::JointKind;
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
    /// Follow a live daemon log (`regler serve --log FILE`) instead: serve the page on
    /// http://127.0.0.1:PORT/ and stream the log's new cycles to it as they are written.
    #[arg(long)]
    pub follow: bool,
    /// Port of `--follow`'s page (on 127.0.0.1 only).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
}

/// What the page shows, read from a run's CSV or a daemon log.
pub struct ViewData<const N: usize = 6> {
    t: Vec<f64>,
    q: Vec<JointsN<N>>,
    omega_prime: Vec<f64>,
    desired: Vec<[f64; 3]>,
    actual: Vec<[f64; 3]>,
}

impl<const N: usize> Default for ViewData<N> {
    fn default() -> Self {
        ViewData { t: vec![], q: vec![], omega_prime: vec![], desired: vec![], actual: vec![] }
    }
}

/// The columns the page needs, from a run's CSV of `model` (joint angles in deg, a rail in m).
pub fn read_run<const N: usize>(path: &Path, model: &Model<N>) -> Result<ViewData<N>, String> {
    let prismatic: [bool; N] = std::array::from_fn(|i| model.joints[i].kind == JointKind::Prismatic);
    let mut names = vec!["t_s".to_string(), "omega_prime".to_string()];
    names.extend((1..=N).map(|i| format!("q{i}_{}", if prismatic[i - 1] { "m" } else { "deg" })));
    names.extend(["x", "y", "z"].iter().map(|c| format!("desired_{c}_m")));
    names.extend(["x", "y", "z"].iter().map(|c| format!("actual_{c}_m")));
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let rows = crate::output::read_columns(path, &refs).map_err(|e| {
        // A run of another arm (more joints, a rail) has other joint columns.
        let other = std::fs::read_to_string(path).ok().and_then(|t| t.lines().next().map(run_joint_count));
        match other {
            Some(n) if n != N => format!("{e}: the run has {n} joints, the model {N} ({}); give the run's model with --model", model.name),
            _ => e,
        }
    })?;
    if rows.is_empty() {
        return Err(format!("{}: the run has no samples", path.display()));
    }
    let (d, a) = (2 + N, 5 + N);
    Ok(ViewData {
        t: rows.iter().map(|r| r[0]).collect(),
        omega_prime: rows.iter().map(|r| r[1]).collect(),
        q: rows.iter().map(|r| JointsN::<N>::from_fn(|i, _| if prismatic[i] { r[2 + i] } else { r[2 + i].to_radians() })).collect(),
        desired: rows.iter().map(|r| [r[d], r[d + 1], r[d + 2]]).collect(),
        actual: rows.iter().map(|r| [r[a], r[a + 1], r[a + 2]]).collect(),
    })
}

/// The joint count of a run CSV's header (its `qK_deg` / `qK_m` columns).
fn run_joint_count(header: &str) -> usize {
    header.split(',').filter(|c| c.trim().strip_prefix('q').is_some_and(|r| r.starts_with(|ch: char| ch.is_ascii_digit()))).count()
}

/// The page's data from a daemon log (`regler serve --log`): measured joints (AIPos) and the
/// desired cabin position per cycle; ω′ (default k1, k2, 5-D task) and the actual cabin from
/// the model. `text` is whole lines only; `file` names them in errors, `first_line` is the
/// 1-based line of the first.
pub fn read_log(model: &Model, text: &str, header: &str, file: &str, first_line: usize) -> Result<ViewData, String> {
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut names = vec!["t_s".to_string()];
    names.extend((1..=6).map(|i| format!("aipos{i}_deg")));
    names.extend(["x_m", "y_m", "z_m"].map(String::from));
    let at: Vec<usize> = names
        .iter()
        .map(|n| cols.iter().position(|c| c == n).ok_or_else(|| format!("{file}:1: no column `{n}` (not a regler serve --log file)")))
        .collect::<Result<_, _>>()?;
    let mut d = ViewData::default();
    let task = regler::Task::five_d();
    let omega = regler::Objective::Modified { k1: regler::controller::DEFAULT_K1, k2: regler::controller::DEFAULT_K2 };
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let v: Vec<f64> = at
            .iter()
            .zip(&names)
            .map(|(&c, n)| {
                let x = f.get(c).ok_or_else(|| format!("{file}:{}: column `{n}` missing", first_line + i))?;
                x.trim().parse::<f64>().map_err(|_| format!("{file}:{}: column `{n}`: `{x}` is not a number", first_line + i))
            })
            .collect::<Result<_, _>>()?;
        let q = Joints::from_fn(|k, _| v[1 + k].to_radians());
        let frames = regler::kinematics::forward(model, &q);
        let tj = task.jacobian_with_derivatives(&frames);
        let terms = regler::objective::Terms::new(model, &q, &tj, task.dim());
        d.t.push(v[0]);
        d.q.push(q);
        d.omega_prime.push(regler::objective::evaluate(&omega, &terms).0);
        d.desired.push([v[7], v[8], v[9]]);
        d.actual.push([frames.tool_pos.x, frames.tool_pos.y, frames.tool_pos.z]);
    }
    Ok(d)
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
fn limit_distance<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> [f64; N] {
    std::array::from_fn(|i| match model.joints[i].range {
        Some((lo, hi)) => ((q[i] - lo).min(hi - q[i]) / (0.5 * (hi - lo))).clamp(0.0, 1.0),
        None => 1.0,
    })
}

/// Every `every`-th sample of `d` from `from` on, and the last (frame indices into `d`).
fn frame_indices<const N: usize>(d: &ViewData<N>, from: usize, every: usize) -> Vec<usize> {
    let n = d.t.len();
    let mut frames: Vec<usize> = (from..n).step_by(every.max(1)).collect();
    if n > from && frames.last() != Some(&(n - 1)) {
        frames.push(n - 1);
    }
    frames
}

/// Samples per frame for [`FRAME_RATE`] (from the sample spacing).
fn frame_step<const N: usize>(d: &ViewData<N>) -> usize {
    let n = d.t.len();
    let ts = if n > 1 { ((d.t[n - 1] - d.t[0]) / (n - 1) as f64).max(1e-6) } else { 1.0 };
    ((1.0 / FRAME_RATE) / ts).round().max(1.0) as usize
}

/// The per-frame arrays of the given frames as JSON members (`"t":[…],"points":[…],…`).
fn frames_json<const N: usize>(model: &Model<N>, d: &ViewData<N>, frames: &[usize]) -> String {
    let mut points = Vec::with_capacity(frames.len() * (N + 2) * 3);
    let mut rot = Vec::with_capacity(frames.len() * 9);
    let mut dist = Vec::with_capacity(frames.len() * N);
    let mut limiting = Vec::with_capacity(frames.len());
    for &k in frames {
        let p = placements(model, &d.q[k]);
        for o in p.origin.iter().chain([&p.flange_pos, &p.tool_pos]) {
            points.extend([o.x, o.y, o.z]);
        }
        for i in 0..3 {
            rot.extend([p.tool_rot[(i, 0)], p.tool_rot[(i, 1)], p.tool_rot[(i, 2)]]);
        }
        let ld = limit_distance(model, &d.q[k]);
        limiting.push((0..N).fold(0, |b, i| if ld[i] < ld[b] { i } else { b }) as f64);
        dist.extend(ld);
    }
    let mut s = String::from("\"t\":");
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
    s
}

/// Paths as JSON members (`"desired":[[x,y,z],…],"actual":[…]`) over the samples `idx`.
fn paths_json<const N: usize>(d: &ViewData<N>, idx: &[usize]) -> String {
    let mut s = String::new();
    for (key, v) in [("desired", &d.desired), ("actual", &d.actual)] {
        let _ = write!(s, ",\"{key}\":[");
        for (n, &i) in idx.iter().enumerate() {
            if n > 0 {
                s.push(',');
            }
            let c = v[i];
            let _ = write!(s, "[{:.6},{:.6},{:.6}]", c[0], c[1], c[2]);
        }
        s.push(']');
    }
    s
}

/// The page's data as JSON (`follow`: the page polls `/frames` for more).
pub fn data_json<const N: usize>(name: &str, model: &Model<N>, d: &ViewData<N>, follow: bool) -> String {
    let n = d.t.len();
    let frames = frame_indices(d, 0, frame_step(d));
    let path_every = n.div_ceil(MAX_PATH_POINTS).max(1);
    let mut path_idx: Vec<usize> = (0..n).step_by(path_every).collect();
    if n > 0 && path_idx.last() != Some(&(n - 1)) {
        path_idx.push(n - 1);
    }
    let mut s = String::new();
    let _ = write!(s, "{{\"name\":{},\"model\":{},\"n_joints\":{N},\"follow\":{follow},", json_string(name), json_string(&model.name));
    let names: Vec<String> = model.joints.iter().map(|j| json_string(&j.name)).collect();
    let _ = write!(s, "\"joint_names\":[{}],\"point_names\":[{},\"flange\",\"cabin\"],", names.join(","), names.join(","));
    s.push_str("\"cabin_size\":[1.0,1.0,0.8],");
    s.push_str(&frames_json(model, d, &frames));
    s.push_str(&paths_json(d, &path_idx));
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
pub fn page<const N: usize>(name: &str, model: &Model<N>, d: &ViewData<N>, script: Script, follow: bool) -> String {
    let data = data_json(name, model, d, follow).replace("</", "<\\/");
    let script = match script {
        Script::Inline => format!("<script>{VIEWER_JS}</script>"),
        Script::Beside => format!("<script src=\"{SCRIPT_FILE}\"></script>"),
    };
    let title = escape_html(&format!("{name} on {} — regler 3-D view", model.name));
    format!(
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title><link rel="icon" href="data:,">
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
<label id="live-label" style="display:none"><input id="live" type="checkbox" checked> live (show the newest cycle)</label>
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

/// The file name of `path` without its extension (`default` if it has none).
fn stem(path: &Path, default: &str) -> String {
    path.file_stem().map_or(default.to_string(), |s| s.to_string_lossy().into_owned())
}

/// `regler view`.
pub fn cmd_view(a: &ViewArgs) -> Result<(), String> {
    if a.follow {
        // A daemon log has the six axes of RSI.
        return follow(a, &crate::args::load_model(&a.model)?);
    }
    regler::with_model!(crate::args::load_any(&a.model)?, m => view_with(a, &*m))
}

fn view_with<const N: usize>(a: &ViewArgs, model: &regler::Model<N>) -> Result<(), String> {
    let d = read_run(&a.run, model)?;
    let name = stem(&a.run, "run");
    let out = a.out.clone().unwrap_or_else(|| a.run.with_file_name(format!("{name}_view.html")));
    crate::files::fresh_file(&out, "--out")?;
    crate::output::write_file(&out, page(&name, model, &d, Script::Inline, false)).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {} ({} samples, model {})", out.display(), d.t.len(), model.name);
    Ok(())
}

/// A log being followed: what has been read of it and the frames found so far.
struct Followed {
    file: std::fs::File,
    name: String,
    /// Bytes consumed (whole lines only).
    offset: u64,
    /// Lines consumed (for error messages).
    lines: usize,
    header: Option<String>,
    data: ViewData,
    /// Sample index of every frame so far.
    frames: Vec<usize>,
    /// Samples per frame (from the first samples' spacing).
    every: Option<usize>,
}

impl Followed {
    /// Read the log's new whole lines.
    fn poll(&mut self, model: &Model) -> Result<(), String> {
        use std::io::{Read, Seek, SeekFrom};
        let mut buf = Vec::new();
        self.file.seek(SeekFrom::Start(self.offset)).map_err(|e| format!("{}: {e}", self.name))?;
        self.file.read_to_end(&mut buf).map_err(|e| format!("{}: {e}", self.name))?;
        let Some(end) = buf.iter().rposition(|&b| b == b'\n') else { return Ok(()) };
        let text = String::from_utf8_lossy(&buf[..=end]).into_owned();
        self.offset += end as u64 + 1;
        let mut body = text.as_str();
        if self.header.is_none() {
            let (h, rest) = body.split_once('\n').unwrap_or((body, ""));
            self.header = Some(h.trim_end().to_string());
            self.lines += 1;
            body = rest;
        }
        let header = self.header.clone().unwrap_or_default();
        let new = read_log(model, body, &header, &self.name, self.lines + 1)?;
        self.lines += body.lines().count();
        let d = &mut self.data;
        d.t.extend(new.t);
        d.q.extend(new.q);
        d.omega_prime.extend(new.omega_prime);
        d.desired.extend(new.desired);
        d.actual.extend(new.actual);
        if self.every.is_none() && d.t.len() >= 10 {
            self.every = Some(frame_step(d));
        }
        if let Some(every) = self.every {
            let mut next = self.frames.last().map_or(0, |f| f + every);
            while next < d.t.len() {
                self.frames.push(next);
                next += every;
            }
        }
        Ok(())
    }

    /// Frames from number `from` on, with their path points, as a JSON object.
    fn chunk(&self, model: &Model, from: usize) -> String {
        let idx: Vec<usize> = self.frames.get(from..).unwrap_or(&[]).to_vec();
        format!("{{\"from\":{from},{}{}}}", frames_json(model, &self.data, &idx), paths_json(&self.data, &idx))
    }
}

/// One HTTP request on `stream`: the page at `/`, new frames at `/frames?from=N`.
fn answer(mut stream: std::net::TcpStream, page: &str, f: &Followed, model: &Model) -> std::io::Result<()> {
    use std::io::{Read, Write};
    stream.set_nonblocking(false)?;
    stream.set_read_timeout(Some(std::time::Duration::from_secs(2)))?;
    let mut req = [0u8; 4096];
    let n = stream.read(&mut req)?;
    let line = String::from_utf8_lossy(&req[..n]);
    let path = line.split_whitespace().nth(1).unwrap_or("/");
    let (status, kind, body) = if path == "/" || path == "/index.html" {
        ("200 OK", "text/html; charset=utf-8", page.to_string())
    } else if let Some(q) = path.strip_prefix("/frames?from=") {
        let from = q.parse::<usize>().unwrap_or(0);
        ("200 OK", "application/json", f.chunk(model, from))
    } else {
        ("404 Not Found", "text/plain", "not here: / (the page) and /frames?from=N (new frames)\n".to_string())
    };
    write!(
        stream,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    stream.write_all(body.as_bytes())
}

/// `regler view --follow LOG`: the page on 127.0.0.1:PORT, fed with the log's new cycles.
fn follow(a: &ViewArgs, model: &Model) -> Result<(), String> {
    let name = a.run.display().to_string();
    let file = std::fs::File::open(&a.run).map_err(|e| format!("{name}: cannot open the log to follow: {e}"))?;
    let mut f =
        Followed { file, name: name.clone(), offset: 0, lines: 0, header: None, data: ViewData::default(), frames: vec![], every: None };
    f.poll(model)?;
    let listener = std::net::TcpListener::bind(("127.0.0.1", a.port)).map_err(|e| format!("--port {}: {e}", a.port))?;
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    let stem = stem(&a.run, "log");
    // The page starts empty and asks for every frame itself.
    let page = page(&stem, model, &ViewData::default(), Script::Inline, true);
    println!("regler view: following {name} on http://127.0.0.1:{}/ (Ctrl-C to stop)", a.port);
    let mut last_poll = std::time::Instant::now();
    loop {
        match listener.accept() {
            Ok((stream, _)) => {
                if let Err(e) = answer(stream, &page, &f, model) {
                    eprintln!("regler view: a request failed: {e}");
                }
                continue;
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(std::time::Duration::from_millis(10)),
            Err(e) => return Err(format!("--port {}: {e}", a.port)),
        }
        if last_poll.elapsed() > std::time::Duration::from_millis(50) {
            f.poll(model)?;
            last_poll = std::time::Instant::now();
        }
    }
}

/// Write the view page of a run next to its CSV; it loads the shared script `viewer.js` from
/// the same folder ([`write_script`]). For `paper` and `report`.
pub fn write_beside<const N: usize>(csv: &Path, model: &Model<N>) -> Result<(), String> {
    let d = read_run(csv, model)?;
    let name = stem(csv, "run");
    let out = csv.with_file_name(format!("{name}_view.html"));
    crate::output::write_file(&out, page(&name, model, &d, Script::Beside, false)).map_err(|e| format!("{}: {e}", out.display()))
}

/// Write the shared script `viewer.js` into `dir`, once for all the pages of [`write_beside`].
pub fn write_script(dir: &Path) -> Result<(), String> {
    let js = dir.join(SCRIPT_FILE);
    crate::output::write_file(&js, VIEWER_JS).map_err(|e| format!("{}: {e}", js.display()))
}
