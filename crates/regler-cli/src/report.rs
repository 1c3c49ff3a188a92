//! `regler report`: the paper figure set, start pose, amplitude table and loops comparison in
//! one folder, with one self-contained HTML page (pictures embedded) to send to a colleague.

use crate::args::{load_model, ControlArgs};
use crate::experiments::{self, AmplitudeArgs, LoopsArgs, StartposeArgs};
use crate::paper::run_paper;
use base64::Engine;
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct ReportArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// Output folder (the page is `report.html` in it).
    #[arg(long, default_value = "out/report")]
    out: PathBuf,
    /// Duration of each trajectory run (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    duration: f64,
    /// Iterations of the best-possible cueing bound at most (as `regler cue --bound-iterations`;
    /// 0 leaves the bound out).
    #[arg(long, default_value_t = 40)]
    bound_iterations: usize,
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The small markdown subset the experiments write (paragraphs and pipe tables) as HTML.
fn md_to_html(md: &str) -> String {
    let mut html = String::new();
    let mut in_table = false;
    for line in md.lines() {
        let l = line.trim();
        if l.starts_with('|') {
            if l.starts_with("|---") {
                continue;
            }
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            let tag = if in_table { "td" } else { "th" };
            if !in_table {
                html.push_str("<table>");
                in_table = true;
            }
            html.push_str("<tr>");
            for c in cells {
                let _ = write!(html, "<{tag}>{}</{tag}>", escape(c));
            }
            html.push_str("</tr>\n");
        } else {
            if in_table {
                html.push_str("</table>\n");
                in_table = false;
            }
            if !l.is_empty() && !l.starts_with("![") {
                let _ = writeln!(html, "<p>{}</p>", escape(l));
            }
        }
    }
    if in_table {
        html.push_str("</table>\n");
    }
    html
}

fn embed(path: &Path) -> Result<String, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(format!(
        "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"><figcaption>{0}</figcaption></figure>\n",
        escape(&path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()),
        base64::engine::general_purpose::STANDARD.encode(bytes)
    ))
}

pub fn cmd_report(a: &ReportArgs) -> Result<(), String> {
    crate::files::fresh_dir(&a.out, "--out")?;
    let t0 = Instant::now();
    let model = load_model(&a.control.model)?;
    let base = a.control.config()?;
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: cannot create output folder: {e}", a.out.display()))?;
    println!("regler report into {}: 1/5 paper figure set", a.out.display());
    let runs = run_paper(&model, &base, &a.control.options(), &a.out.join("paper"), a.duration)?;
    println!("2/5 start pose");
    let sp = experiments::cmd_startpose(&StartposeArgs::defaults(a.out.join("startpose")).with_model(a.control.model.clone()))?;
    println!("3/5 amplitude table");
    let amp = experiments::cmd_amplitude(&AmplitudeArgs {
        control: a.control.clone(),
        frequency: 0.1,
        tol_mm: 5.0,
        tol_deg: 0.5,
        periods: 2.0,
        axes: "x,y,z,r,p".into(),
        fixed_gains: false,
        max_position_m: 1.5,
        out: a.out.join("amplitude"),
    })?;
    println!("4/5 closed vs open loop");
    let lp = experiments::cmd_loops(&LoopsArgs {
        control: a.control.clone(),
        trajectory: "eq12".into(),
        duration: a.duration,
        out: a.out.join("loops"),
    })?;

    println!("5/5 motion cueing");
    let mut cues = Vec::new();
    for sc in ["braking", "lane-change", "slalom", "sweep", "take-off"] {
        let args = crate::cue::CueArgs::for_scenario(a.control.clone(), sc, a.out.join("cue").join(sc));
        let washout = crate::cue::cmd_cue(&args)?;
        let mpc_args = crate::cue::CueArgs {
            algorithm: Some(crate::cue::Algorithm::Mpc),
            out: a.out.join("cue").join(format!("{sc}_mpc")),
            ..crate::cue::CueArgs::for_scenario(a.control.clone(), sc, a.out.clone())
        };
        let mpc = crate::cue::cmd_cue(&mpc_args)?;
        let joint_args = crate::cue::CueArgs {
            algorithm: Some(crate::cue::Algorithm::JointMpc),
            bound: a.bound_iterations > 0,
            bound_iterations: a.bound_iterations,
            out: a.out.join("cue").join(format!("{sc}_joint_mpc")),
            ..crate::cue::CueArgs::for_scenario(a.control.clone(), sc, a.out.clone())
        };
        let joint = crate::cue::cmd_cue(&joint_args)?;
        cues.push((sc, washout, mpc, joint));
    }
    let mut h = String::from(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>regler report</title><style>\
         body{font-family:sans-serif;max-width:1150px;margin:auto;padding:0 1em}img{max-width:100%}\
         table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #999;padding:3px 8px;font-size:90%}\
         figure{margin:1em 0}figcaption{color:#555;font-size:85%}pre{background:#f4f4f4;padding:0.6em;overflow:auto}</style></head><body>\n",
    );
    let _ = writeln!(
        h,
        "<h1>regler report</h1><p>regler {} — model: {} — generated in {:.1} s.</p>",
        env!("CARGO_PKG_VERSION"),
        escape(&model.name),
        0.0
    );
    // Table of contents: the sections and every paper run.
    h.push_str("<nav><h2>Contents</h2><ol><li><a href=\"#parameters\">Parameters</a></li>\n<li><a href=\"#paper\">Trajectory following and objective traces (eq. 10, eq. 12)</a><ul>\n");
    for r in &runs {
        let _ = writeln!(h, "<li><a href=\"#{0}\">{0}</a></li>", escape(&r.name));
    }
    h.push_str(
        "</ul></li><li><a href=\"#startpose\">Best start pose</a></li><li><a href=\"#amplitude\">Reachable amplitude</a></li>\
<li><a href=\"#loops\">Closed vs open loop</a></li>\n<li><a href=\"#cueing\">Motion cueing (classical washout, linear and joint-space MPC)</a></li></ol></nav>\n",
    );
    // Parameters as a table: one row per controller field (nested values as JSON).
    let _ = writeln!(
        h,
        "<h2 id=\"parameters\">Parameters</h2><p>Task {} (pose components followed; the others are free).</p><table><tr><th>parameter</th><th>value</th></tr>",
        escape(&base.task.name())
    );
    if let serde_json::Value::Object(fields) = serde_json::to_value(base).expect("json") {
        for (k, v) in fields {
            let v = match v {
                serde_json::Value::String(s) => s,
                other => other.to_string(),
            };
            let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", escape(&k), escape(&v));
        }
    }
    h.push_str("</table>\n");
    h.push_str("<h2 id=\"paper\">1. Trajectory following and objective traces (eq. 10, eq. 12)</h2>\n");
    h.push_str(&md_to_html(
        &std::fs::read_to_string(a.out.join("paper/index.md"))
            .map_err(|e| e.to_string())?
            .lines()
            .skip(4)
            .take(8)
            .collect::<Vec<_>>()
            .join("\n"),
    ));
    for r in &runs {
        let _ = writeln!(
            h,
            "<h3 id=\"{0}\">{0} ({1} with objective {2}, {3} solver)</h3>",
            escape(&r.name),
            r.trajectory,
            r.objective,
            r.solver
        );
        let _ = writeln!(h, "<p><a href=\"paper/{0}_view.html\">3-D view of the arm and cabin</a></p>", escape(&r.name));
        for kind in ["path3d", "tracking", "objectives", "joints"] {
            h.push_str(&embed(&a.out.join(format!("paper/{}_{kind}.png", r.name)))?);
        }
    }
    h.push_str("<h2 id=\"startpose\">2. Best start pose</h2>\n");
    h.push_str(&md_to_html(&sp.markdown));
    for p in &sp.pictures {
        h.push_str(&embed(p)?);
    }
    let _ = writeln!(h, "<p>Same optimum from every start: {}.</p>", if sp.same_optimum { "yes" } else { "no" });
    h.push_str("<h2 id=\"amplitude\">3. Reachable amplitude</h2>\n");
    h.push_str(&md_to_html(&amp.markdown));
    for p in &amp.pictures {
        h.push_str(&embed(p)?);
    }
    h.push_str("<h2 id=\"loops\">4. Closed vs open loop</h2>\n");
    h.push_str(&md_to_html(&lp.markdown));
    for p in &lp.pictures {
        h.push_str(&embed(p)?);
    }
    h.push_str("<h2 id=\"cueing\">5. Motion cueing (classical washout, linear MPC, joint-space MPC)</h2>\n<p>Each scenario through the classical washout, the linear MPC and the joint-space MPC (default parameters, none tuned) and the vestibular models, scored on the cabin's actual path (the washout's and the linear MPC's poses through the controller, closed loop, full pose; the joint-space MPC's joints straight to the plant, the controller's limits the last line). The combined figure is anchored at both ends: 1 for a cabin that never moves, 0 for one felt exactly as the vehicle; above 1 is worse than standing still. The washout sees no future; both MPCs here see the recorded future over their horizons (a scripted run). The bound is the best any cueing could do on this arm: the joint-space MPC's problem solved offline over the whole manoeuvre with all of the future known, its objective the score (<code>regler cue --bound</code>); no algorithm can beat it. The pictures of each: its main channel, and how much of the joints' ranges and of the cabin's tilt it used.</p>\n<table><tr><th>scenario</th><th>still cabin</th><th>washout (no preview)</th><th>linear MPC (perfect preview)</th><th>joint-space MPC (perfect preview)</th><th>bound (all of the future)</th></tr>\n");
    for (sc, w, m, j) in &cues {
        let bound = j.bound.map_or("—".to_string(), |b| format!("{b:.3}"));
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#cue-{sc}\">{sc}</a></td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{bound}</td></tr>",
            w.still, w.combined, m.combined, j.combined
        );
    }
    h.push_str("</table>\n");
    for (sc, w, m, j) in &cues {
        let main = format!("perceived_{}", w.main);
        for (c, name, id) in [(w, "washout", ""), (m, "linear MPC", "-mpc"), (j, "joint-space MPC", "-joint-mpc")] {
            let _ = writeln!(h, "<h3 id=\"cue-{sc}{id}\">{sc}, {name} (sees the future: {})</h3>", c.preview);
            h.push_str(&md_to_html(&c.markdown));
            for want in [main.as_str(), "use.png"] {
                if let Some(p) = c.pictures.iter().find(|p| p.to_string_lossy().contains(want)) {
                    h.push_str(&embed(p)?);
                }
            }
        }
    }
    h.push_str("<p>Data of every run (CSV, JSON) are in the sub-folders paper/, startpose/, amplitude/, loops/ and cue/ next to this page.</p></body></html>\n");
    let h = h.replacen("generated in 0.0 s", &format!("generated in {:.1} s", t0.elapsed().as_secs_f64()), 1);
    let page = a.out.join("report.html");
    crate::output::write_file(&page, h).map_err(|e| format!("{}: {e}", page.display()))?;
    println!("report: {} ({:.1} s)", page.display(), t0.elapsed().as_secs_f64());
    Ok(())
}
