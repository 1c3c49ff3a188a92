//! `regler paper`: the paper's figure set (eq. 10 and eq. 12 with ω′, ω and no objective)
//! and its index page.

use crate::args::*;
use crate::files::fresh_dir;
use crate::simulate::run_and_write;
use crate::view;
use crate::{interrupt, output};
use clap::Args;
use regler::controller::ControllerConfig;
use regler::controller::Solver;
use regler::options::{ControlOptions, SimOptions};
use regler::sim::{LoopKind, PlantKind, SimSpec};
use regler::trajectory::Trajectory;
use regler::{Model, Objective};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub(crate) struct PaperArgs {
    #[command(flatten)]
    pub(crate) control: ControlArgs,
    /// Output folder.
    #[arg(long, default_value = "out/paper")]
    pub(crate) out: PathBuf,
    /// Duration of each run (s); the paper's trajectories have a 10 s period.
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    pub(crate) duration: f64,
}

pub(crate) struct PaperRun<const N: usize = 6> {
    pub(crate) name: String,
    pub(crate) trajectory: &'static str,
    pub(crate) objective: &'static str,
    pub(crate) solver: &'static str,
    pub(crate) summary: regler::sim::Summary<N>,
}

pub(crate) fn cmd_paper(a: &PaperArgs) -> Result<(), String> {
    regler::with_model!(crate::args::load_any(&a.control.model)?, m => paper_with(a, &*m))
}

pub(crate) fn paper_with<const N: usize>(a: &PaperArgs, model: &regler::Model<N>) -> Result<(), String> {
    fresh_dir(&a.out, "--out")?;
    let base = a.control.config()?;
    run_paper(model, &base, &a.control.options(), &a.out, a.duration)?;
    println!("index: {}/index.html and {}/index.md", a.out.display(), a.out.display());
    Ok(())
}

/// The paper figure set into `out`, with its index; returns the runs.
pub(crate) fn run_paper<const N: usize>(
    model: &Model<N>,
    base: &ControllerConfig,
    control: &ControlOptions,
    out: &Path,
    duration: f64,
) -> Result<Vec<PaperRun<N>>, String> {
    let (k1, k2) = (control.k1, control.k2);
    std::fs::create_dir_all(out).map_err(|e| format!("{}: cannot create output folder: {e}", out.display()))?;
    println!("regler paper: eq. 10 and eq. 12 on {}, {duration} s each, Ts = {} s, into {}", model.name, base.ts, out.display());
    let (model, base, a_out) = (model, *base, out);
    view::write_script(a_out)?;
    let mut runs = Vec::new();
    // Both solvers side by side: the default SNS and the paper's own (suffix `_paper_solver`).
    for (solver, suffix) in [(Solver::Sns, ""), (Solver::Paper, "_paper_solver")] {
        for (tname, traj) in [("eq10", Trajectory::eq10()), ("eq12", Trajectory::eq12())] {
            for (oname, obj) in [("omega_prime", Objective::Modified { k1, k2 }), ("omega", Objective::Classic), ("none", Objective::None)]
            {
                let spec = SimSpec {
                    controller: ControllerConfig { objective: obj, solver, ..base },
                    trajectory: traj.clone(),
                    plant: PlantKind::Ideal,
                    loop_kind: LoopKind::Closed,
                    duration,
                    start: None,
                    plant_model: None,
                };
                let name = format!("{tname}_{oname}{suffix}");
                let options = ControlOptions { objective: oname.replace('_', "-"), solver: solver.name().to_string(), ..control.clone() };
                let sim = SimOptions { trajectory: tname.to_string(), duration, ..Default::default() };
                let files = output::RunFiles {
                    digits: output::Digits::Fixed,
                    options: merged(&[serde_json::to_value(options), serde_json::to_value(sim)]),
                };
                let r = match run_and_write(model, &spec, a_out, &name, &files) {
                    Ok(r) => r,
                    Err(e) if interrupt::requested() => {
                        // Ctrl-C: the finished runs stay, whole, and the index lists them.
                        write_index(a_out, &runs, &base, model).map_err(|e| format!("{}: {e}", a_out.display()))?;
                        return Err(format!(
                            "{e}: stopped after {} of 12 runs ({name} not written); {}/index.html lists the finished ones",
                            runs.len(),
                            a_out.display()
                        ));
                    }
                    Err(e) => return Err(e),
                };
                view::write_beside(&a_out.join(format!("{name}.csv")), model)?;
                runs.push(PaperRun { name, trajectory: tname, objective: oname, solver: solver.name(), summary: r.summary });
            }
        }
    }
    write_index(a_out, &runs, &base, model).map_err(|e| format!("{}: {e}", a_out.display()))?;
    Ok(runs)
}

pub(crate) fn write_index<const N: usize>(
    dir: &Path,
    runs: &[PaperRun<N>],
    cfg: &ControllerConfig,
    model: &Model<N>,
) -> std::io::Result<()> {
    let mut md = String::new();
    md.push_str(&format!("# regler: the paper's trajectory experiments\n\nModel: {}. Task {} (heading free), closed loop, ideal plant, Ts = {} s, K = {} 1/s, k_g = {}, λ_max = {}, w₀ = {}, ω′ with k1 = {}, k2 = {}. Software: regler {}.\n\n",
        model.name, cfg.task.name(), cfg.ts, cfg.k, cfg.k_g, cfg.damping.lambda_max, cfg.damping.w_threshold,
        regler::sim::monitor_gains(&cfg.objective).0, regler::sim::monitor_gains(&cfg.objective).1, env!("CARGO_PKG_VERSION")));
    const HEADERS: [&str; 12] = [
        "run",
        "solver",
        "max pos. error after 1 s (mm)",
        "RMS (mm)",
        "max angle error (°)",
        "min ω",
        "min ω′",
        "limit-contact cycles",
        "closest to a limit (°)",
        "largest roll/pitch (°)",
        "last-line shaper cycles",
        "tilt-guard cycles",
    ];
    let cells = |r: &PaperRun<N>| -> [String; 12] {
        let s = &r.summary;
        [
            r.name.clone(),
            r.solver.to_string(),
            format!("{:.3}", s.max_pos_error_after_1s * 1e3),
            format!("{:.3}", s.rms_pos_error_after_1s * 1e3),
            format!("{:.3}", s.max_ang_error_after_1s.to_degrees()),
            format!("{:.5}", s.min_omega),
            format!("{:.4}", s.min_omega_prime),
            s.contact_cycles.to_string(),
            format!("{:.2}", s.min_limit_distance.to_degrees()),
            format!("{:.1}", s.max_abs_roll_pitch.to_degrees()),
            s.last_line_interventions.to_string(),
            s.tilt_guard_cycles.to_string(),
        ]
    };
    md.push_str(&format!("| {} |\n|{}\n", HEADERS.join(" | "), "---|".repeat(HEADERS.len())));
    for r in runs {
        md.push_str(&format!("| {} |\n", cells(r).join(" | ")));
    }
    md.push_str("\nRuns without a suffix use the default SNS solver (task priorities, joint bounds inside the solve); `_paper_solver` runs use the paper's own (unconstrained step, then clamped), under the tilt guard: where its step would tilt the cabin to the ±40° bound, the SNS step or braking replaces it (tilt-guard cycles).\n");
    md.push_str("\nEq. 10 passes through poses the joint ranges forbid: with ω′ the arm leaves the path there and keeps every joint off its range; without an objective it runs into the limits. Eq. 12 stays clear of them: ω′ is flat there and leaves the motion untouched, while ω is small.\n");
    let mut html = String::from("<!doctype html><html><head><meta charset=\"utf-8\"><title>regler: paper experiments</title><style>body{font-family:sans-serif;max-width:1200px;margin:auto}img{max-width:100%}table{border-collapse:collapse}td,th{border:1px solid #999;padding:3px 8px}</style></head><body>\n");
    html.push_str(&format!("<h1>regler: the paper's trajectory experiments</h1><p>{}</p>\n", md.lines().nth(2).unwrap_or("")));
    html.push_str(&format!("<table><tr>{}</tr>\n", HEADERS.iter().map(|h| format!("<th>{h}</th>")).collect::<String>()));
    for r in runs {
        let mut c = cells(r);
        c[0] = format!("<a href=\"#{0}\">{0}</a>", r.name);
        html.push_str(&format!("<tr>{}</tr>\n", c.iter().map(|c| format!("<td>{c}</td>")).collect::<String>()));
    }
    html.push_str("</table>\n");
    for r in runs {
        md.push_str(&format!("\n## {} ({} with objective {}, {} solver)\n\n", r.name, r.trajectory, r.objective, r.solver));
        html.push_str(&format!(
            "<h2 id=\"{0}\">{0} ({1} with objective {2}, {3} solver)</h2>\n<p><a href=\"{0}_view.html\">3-D view of the arm and cabin</a> (opens in the browser, works offline)</p>\n",
            r.name, r.trajectory, r.objective, r.solver
        ));
        md.push_str(&format!("[3-D view]({}_view.html)\n\n", r.name));
        for kind in ["path3d", "tracking", "objectives", "joints"] {
            md.push_str(&format!("![{kind}]({}_{kind}.png)\n", r.name));
            html.push_str(&format!("<p><img src=\"{}_{kind}.png\" alt=\"{} {kind}\"></p>\n", r.name, r.name));
        }
        md.push_str(&format!("\nData: [{0}.csv]({0}.csv), summary: [{0}.json]({0}.json)\n", r.name));
        html.push_str(&format!("<p>Data: <a href=\"{0}.csv\">{0}.csv</a>, summary: <a href=\"{0}.json\">{0}.json</a></p>\n", r.name));
    }
    html.push_str("</body></html>\n");
    crate::output::write_file(&dir.join("index.md"), md)?;
    crate::output::write_file(&dir.join("index.html"), html)
}
