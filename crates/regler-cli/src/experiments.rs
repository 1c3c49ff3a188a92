//! `regler startpose`, `amplitude`, `loops`, `sweep`: the experiments beyond single runs.

use crate::args::{load_model, parse_angles, parse_trajectory, ControlArgs};
use crate::output;
use crate::plot::{Chart, Figure};
use clap::{Args, ValueEnum};
use regler::experiments::amplitude::{self, AmplitudeOptions, GainChoice, CALIBRATION_MAX_GAIN};
use regler::experiments::loops;
use regler::experiments::startpose::{self, SingularStart, StartPoseOptions};
use regler::experiments::sweep::{self, Grid, SweepCell};
use regler::kinematics::{forward, tool_pose, Joints};
use regler::sim::SimSpec;
use regler::task::AXIS_NAMES;
use regler::{Model, Objective};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn mkdir(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create output folder: {e}", dir.display()))
}

pub(crate) fn write(path: &Path, text: &str) -> Result<(), String> {
    crate::output::write_file(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn deg(q: &Joints) -> Vec<f64> {
    q.iter().map(|v| (v.to_degrees() * 1e4).round() / 1e4).collect()
}

// ---------------------------------------------------------------- startpose

#[derive(Clone, Copy, ValueEnum)]
pub enum FromArg {
    /// A5 = 0 (wrist singularity), A2 = −60°, A3 = 60°, cabin level.
    Wrist,
    /// A3 = +3.07° (stretched elbow), cabin level.
    Elbow,
    /// The angles given with --angles.
    Angles,
}

#[derive(Args)]
pub struct StartposeArgs {
    /// Robot model file: TOML, or URDF (with its side file: the same name ending in .regler.toml); default: the embedded KR 500.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Singular configuration to start from [default: wrist; angles when --angles is given].
    #[arg(long, value_enum)]
    from: Option<FromArg>,
    /// Start angles A1..A6 in degrees, comma separated (implies --from angles).
    #[arg(long, allow_hyphen_values = true)]
    angles: Option<String>,
    /// Random level starts for the global search (0: none).
    #[arg(long, default_value_t = 8)]
    global: usize,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Iteration limit of one climb.
    #[arg(long, default_value_t = 20000)]
    max_iterations: usize,
    /// Output folder.
    #[arg(long, default_value = "out/startpose")]
    out: PathBuf,
}

/// Result of the start-pose command, for the report.
pub struct StartposeOutcome {
    pub same_optimum: bool,
    pub markdown: String,
    pub pictures: Vec<PathBuf>,
}

fn at_limit(model: &Model, q: &Joints) -> Vec<String> {
    model
        .joints
        .iter()
        .enumerate()
        .filter_map(|(i, j)| j.range.filter(|(lo, hi)| (q[i] - lo).abs() < 1e-6 || (hi - q[i]).abs() < 1e-6).map(|_| j.name.clone()))
        .collect()
}

pub fn cmd_startpose(a: &StartposeArgs) -> Result<StartposeOutcome, String> {
    crate::files::fresh_dir(&a.out, "--out")?;
    let model = load_model(&a.model)?;
    let start = match a.start_kind()? {
        FromArg::Wrist => SingularStart::Wrist,
        FromArg::Elbow => SingularStart::Elbow,
        FromArg::Angles => {
            SingularStart::Given(parse_angles("--angles", a.angles.as_deref().ok_or("--from angles needs --angles A1,A2,A3,A4,A5,A6")?)?)
        }
    };
    let opts = StartPoseOptions { max_iterations: a.max_iterations, ..Default::default() };
    mkdir(&a.out)?;
    let q0 = start.joints(&model).map_err(|e| e.to_string())?;
    println!("regler startpose: from {:?} = {:?}° on {}, climbing (1 + ω1)·ω2 with the cabin level", a.start_name(), deg(&q0), model.name);
    let t0 = Instant::now();
    let main = startpose::climb(&model, &q0, &opts);
    let pose = tool_pose(&forward(&model, &main.q));
    let mut md = String::new();
    let _ = writeln!(md, "Start {:?}: {:?}° (pushed 10⁻⁴ rad off the singularity)\n", a.start_name(), deg(&q0));
    let _ = writeln!(
        md,
        "Final joints {:?}° after {} iterations ({}), (1 + ω1)·ω2 = {:.6} (start {:.3e}); cabin at ({:.4}, {:.4}, {:.4}) m, r = {:.4}°, p = {:.4}°, h = {:.4}°.\n",
        deg(&main.q),
        main.history.len() - 1,
        if main.converged { "converged" } else { "iteration limit" },
        main.value(),
        main.history[0],
        pose[0],
        pose[1],
        pose[2],
        pose[3].to_degrees(),
        pose[4].to_degrees(),
        pose[5].to_degrees()
    );
    print!("{md}");
    let global = if a.global > 0 { startpose::global_search(&model, a.global, a.seed, &opts).map_err(|e| e.to_string())? } else { vec![] };
    let best = global.iter().map(|r| r.value()).fold(main.value(), f64::max);
    let same_optimum = (best - main.value()).abs() <= 1e-6 * best;
    if !global.is_empty() {
        let _ = writeln!(
            md,
            "Global search, {} starts (the two singular presets and {} random level poses):\n",
            global.len(),
            global.len() - 2
        );
        let _ = writeln!(md, "| start | final (1 + ω1)·ω2 | final joints (°) | joints at a range limit |\n|---|---|---|---|");
        for (i, r) in global.iter().enumerate() {
            let lim = at_limit(&model, &r.q);
            let _ = writeln!(
                md,
                "| {} | {:.6} | {:?} | {} |",
                if i == 0 {
                    "wrist".into()
                } else if i == 1 {
                    "elbow".into()
                } else {
                    format!("random {}", i - 1)
                },
                r.value(),
                deg(&r.q).iter().map(|v| (v * 10.0).round() / 10.0).collect::<Vec<_>>(),
                if lim.is_empty() { "none".into() } else { lim.join(", ") }
            );
        }
        let _ = writeln!(
            md,
            "\n{}\n",
            if same_optimum {
                "The global search found no better optimum: the climb from the singular start ends at the best pose found.".to_string()
            } else {
                format!("The global search found a higher value ({best:.6}) than the climb from the singular start ({:.6}): the start-pose climb ends at a local maximum. Where the better poses sit on a range limit (see the table) they are no use as a start pose.", main.value())
            }
        );
        print!("{}", md.split("Global search").nth(1).map(|s| format!("Global search{s}")).unwrap_or_default());
    }
    // Data, then pictures.
    let mut csv = String::from("iteration,objective\n");
    for (i, v) in main.history.iter().enumerate() {
        let _ = writeln!(csv, "{i},{v:.10}");
    }
    write(&a.out.join("startpose.csv"), &csv)?;
    let json = serde_json::json!({
        "start_deg": deg(&q0),
        "final_deg": deg(&main.q),
        "objective": main.value(),
        "iterations": main.history.len() - 1,
        "converged": main.converged,
        "cabin_pose": {"x_m": pose[0], "y_m": pose[1], "z_m": pose[2], "r_deg": pose[3].to_degrees(), "p_deg": pose[4].to_degrees(), "h_deg": pose[5].to_degrees()},
        "global": global.iter().map(|r| serde_json::json!({"start_deg": deg(&r.start), "final_deg": deg(&r.q), "objective": r.value(), "at_limit": at_limit(&model, &r.q)})).collect::<Vec<_>>(),
        "same_optimum": same_optimum,
        "options": opts,
        "wall_time_s": t0.elapsed().as_secs_f64(),
    });
    write(&a.out.join("startpose.json"), &(serde_json::to_string_pretty(&json).expect("json") + "\n"))?;
    let x: Vec<f64> = (0..main.history.len()).map(|i| i as f64).collect();
    let lines = vec![("(1 + ω1)·ω2".to_string(), main.history.clone())];
    let base = a.out.join("startpose_objective");
    Chart::Series("start-pose search: (1 + ω1)·ω2 with the cabin level", "iteration", "(1 + ω1)·ω2", &x, &lines).save(&base, (900, 500))?;
    write(&a.out.join("startpose.md"), &format!("# Best start pose\n\n{md}\n![objective](startpose_objective.png)\n"))?;
    println!("wrote {}/startpose.csv, .json, .md, startpose_objective.png/.svg", a.out.display());
    Ok(StartposeOutcome { same_optimum, markdown: md, pictures: vec![crate::plot::with_ext(&base, "png")] })
}

impl StartposeArgs {
    /// The start: --from, or angles when only --angles is given.
    fn start_kind(&self) -> Result<FromArg, String> {
        match (self.from, &self.angles) {
            (None, Some(_)) => Ok(FromArg::Angles),
            (None, None) => Ok(FromArg::Wrist),
            (Some(FromArg::Angles), _) | (Some(_), None) => Ok(self.from.expect("given")),
            (Some(f), Some(_)) => Err(format!(
                "--angles starts the search at those angles, --from {} at a preset: give one of them",
                f.to_possible_value().map(|p| p.get_name().to_string()).unwrap_or_default()
            )),
        }
    }
    fn start_name(&self) -> &'static str {
        match self.start_kind().unwrap_or(FromArg::Wrist) {
            FromArg::Wrist => "wrist",
            FromArg::Elbow => "elbow",
            FromArg::Angles => "angles",
        }
    }
    /// The command's defaults, writing into `out`.
    pub fn defaults(out: PathBuf) -> StartposeArgs {
        StartposeArgs { model: None, from: None, angles: None, global: 8, seed: 1, max_iterations: 20000, out }
    }
    /// With a model file.
    pub fn with_model(self, model: Option<PathBuf>) -> StartposeArgs {
        StartposeArgs { model, ..self }
    }
}

// ---------------------------------------------------------------- amplitude

#[derive(Args)]
pub struct AmplitudeArgs {
    #[command(flatten)]
    pub control: ControlArgs,
    /// Sinusoid frequency (Hz).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.1)]
    pub frequency: f64,
    /// Position tolerance (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 5.0)]
    pub tol_mm: f64,
    /// Orientation tolerance (deg).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.5)]
    pub tol_deg: f64,
    /// Periods simulated (the first is not judged).
    #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
    pub periods: f64,
    /// Directions, comma separated, from x,y,z,r,p,h.
    #[arg(long, default_value = "x,y,z,r,p")]
    pub axes: String,
    /// Use --kg for every objective instead of calibrating the smallest gain that keeps eq. 10
    /// off every range limit.
    #[arg(long)]
    pub fixed_gains: bool,
    /// Largest position amplitude searched (m); a rail reaches further than the arm.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.5)]
    pub max_position_m: f64,
    /// Output folder.
    #[arg(long, default_value = "out/amplitude")]
    pub out: PathBuf,
}

/// Result of the amplitude command, for the report.
pub struct AmplitudeOutcome {
    pub markdown: String,
    pub pictures: Vec<PathBuf>,
}

fn fmt_amp(axis: usize, v: f64) -> String {
    if axis < 3 {
        format!("{:.1} mm", v * 1e3)
    } else {
        format!("{:.2}°", v.to_degrees())
    }
}

pub fn cmd_amplitude(a: &AmplitudeArgs) -> Result<AmplitudeOutcome, String> {
    regler::with_model!(crate::args::load_any(&a.control.model)?, m => amplitude_with(a, &*m))
}

fn amplitude_with<const N: usize>(a: &AmplitudeArgs, model: &regler::Model<N>) -> Result<AmplitudeOutcome, String> {
    crate::files::fresh_dir(&a.out, "--out")?;
    let base = a.control.config()?;
    let axes: Vec<usize> = a
        .axes
        .split(',')
        .map(|s| AXIS_NAMES.iter().position(|n| *n == s.trim()).ok_or_else(|| format!("--axes: `{s}` is not one of x,y,z,r,p,h")))
        .collect::<Result<_, _>>()?;
    for (n, v) in [
        ("frequency", a.frequency),
        ("tol-mm", a.tol_mm),
        ("tol-deg", a.tol_deg),
        ("periods", a.periods),
        ("max-position-m", a.max_position_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("--{n} must be a positive number, got {v}"));
        }
    }
    let o = AmplitudeOptions {
        frequency: a.frequency,
        tol_position: a.tol_mm * 1e-3,
        tol_angle: a.tol_deg.to_radians(),
        periods: a.periods,
        max_position: a.max_position_m,
        ..Default::default()
    };
    mkdir(&a.out)?;
    let t0 = Instant::now();
    let objectives = [
        Objective::None,
        Objective::Classic,
        Objective::NelsonKhosla { k1: a.control.k1 },
        Objective::Modified { k1: a.control.k1, k2: a.control.k2 },
    ];
    println!(
        "regler amplitude: sinusoids at {} Hz about (1.74, -0.01, 3.95) m, tolerance {} mm / {}°, judged after the first of {} periods",
        a.frequency, a.tol_mm, a.tol_deg, a.periods
    );
    let mut md = String::new();
    let mut sims = 0;
    let mut gains = Vec::new();
    let _ = writeln!(md, "| objective | gain k_g | how chosen |\n|---|---|---|");
    for obj in objectives {
        let (g, choice) = amplitude::choose_gain(model, &base, obj, a.fixed_gains.then_some(a.control.kg), a.control.kg);
        sims += choice.runs();
        let how = match choice {
            GainChoice::NoGradient => "no gradient".to_string(),
            GainChoice::Fixed => "fixed by --kg".to_string(),
            GainChoice::Calibrated { runs } => format!("smallest gain keeping eq. 10 off every range limit ({runs} runs)"),
            GainChoice::NotFound { runs } => {
                format!("no gain up to {CALIBRATION_MAX_GAIN} keeps eq. 10 off the limits ({runs} runs); --kg used")
            }
        };
        println!("  {:<12} k_g = {g:.4}  ({how})", obj.name());
        let _ = writeln!(md, "| {} | {g:.4} | {how} |", obj.name());
        gains.push((obj, g));
    }
    let cells = amplitude::table(model, &base, &axes, &gains, &o);
    sims += cells.iter().map(|c| c.simulations).sum::<usize>();
    let seconds = t0.elapsed().as_secs_f64();
    let _ = writeln!(md, "\nLargest amplitude followed within tolerance without touching a range limit:\n");
    let _ = writeln!(md, "| direction | {} |\n|---|{}", objectives.map(|o| o.name()).join(" | "), "---|".repeat(objectives.len()));
    let mut csv = String::from("axis,objective,k_g,amplitude,unit,first_fail,simulations\n");
    let mut bars = Vec::new();
    for &axis in &axes {
        let mut row = format!("| {} |", AXIS_NAMES[axis]);
        for obj in objectives {
            let c = cells.iter().find(|c| c.axis == axis && c.objective == obj.name()).expect("cell");
            let _ = write!(row, " {}{} |", fmt_amp(axis, c.amplitude), if c.first_fail.is_none() { " (search maximum)" } else { "" });
            let (v, unit) = if axis < 3 { (c.amplitude, "m") } else { (c.amplitude.to_degrees(), "deg") };
            let ff = c.first_fail.map(|f| if axis < 3 { f } else { f.to_degrees() });
            let _ = writeln!(
                csv,
                "{},{},{},{v},{unit},{},{}",
                AXIS_NAMES[axis],
                c.objective,
                c.k_g,
                ff.map_or("".into(), |f| f.to_string()),
                c.simulations
            );
            bars.push((axis, if axis < 3 { c.amplitude * 1e3 } else { c.amplitude.to_degrees() }));
        }
        let _ = writeln!(md, "{row}");
    }
    let _ = writeln!(md, "\n{sims} simulations in {seconds:.1} s ({:.0} simulations/s).", sims as f64 / seconds);
    println!("{}", md.split("Largest amplitude").nth(1).map(|s| format!("Largest amplitude{s}")).unwrap_or_default());
    write(&a.out.join("amplitude.csv"), &csv)?;
    write(
        &a.out.join("amplitude.md"),
        &format!("# Reachable amplitude per direction and objective\n\n{md}\n![amplitudes](amplitude_bars.png)\n"),
    )?;
    let json = serde_json::json!({"options": o, "gains": gains.iter().map(|(o, g)| serde_json::json!({"objective": o.name(), "k_g": g})).collect::<Vec<_>>(), "cells": cells, "simulations": sims, "wall_time_s": seconds});
    write(&a.out.join("amplitude.json"), &(serde_json::to_string_pretty(&json).expect("json") + "\n"))?;
    let base_pic = a.out.join("amplitude_bars");
    // Grouped by direction, one colour per objective; positions and angles in their own panels.
    let names: Vec<String> = objectives.iter().map(|&o| short(o).to_string()).collect();
    let group = |axes_in: &[usize]| -> Vec<(String, Vec<f64>)> {
        axes.iter()
            .filter(|a| axes_in.contains(a))
            .map(|&a| (AXIS_NAMES[a].to_string(), bars.iter().filter(|b| b.0 == a).map(|b| b.1).collect()))
            .collect()
    };
    let mut panels = Vec::new();
    for (label, dirs) in [("amplitude (mm)", [0, 1, 2]), ("amplitude (°)", [3, 4, 5])] {
        let g = group(&dirs);
        if !g.is_empty() {
            panels.push((label.to_string(), g));
        }
    }
    Chart::GroupedBars("largest amplitude followed per direction", &names, &panels).save(&base_pic, (1200, 600))?;
    println!("wrote {}/amplitude.csv, .md, .json, amplitude_bars.png/.svg", a.out.display());
    Ok(AmplitudeOutcome { markdown: md, pictures: vec![crate::plot::with_ext(&base_pic, "png")] })
}

// ---------------------------------------------------------------- loops

#[derive(Args)]
pub struct LoopsArgs {
    #[command(flatten)]
    pub control: ControlArgs,
    /// Trajectory (as for simulate).
    #[arg(long, default_value = "eq12")]
    pub trajectory: String,
    /// Duration (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    pub duration: f64,
    /// Output folder.
    #[arg(long, default_value = "out/loops")]
    pub out: PathBuf,
}

/// Result of the loops command, for the report.
pub struct LoopsOutcome {
    pub markdown: String,
    pub pictures: Vec<PathBuf>,
}

fn max_after(r: &regler::sim::SimResult, t: f64) -> f64 {
    r.samples.iter().filter(|s| s.t >= t).map(|s| s.pos_error).fold(0.0, f64::max)
}

pub fn cmd_loops(a: &LoopsArgs) -> Result<LoopsOutcome, String> {
    crate::files::fresh_dir(&a.out, "--out")?;
    let model = load_model(&a.control.model)?;
    let cfg = a.control.config_with_default_k(regler::controller::DEFAULT_K_LAGGING)?;
    let traj = parse_trajectory(&a.trajectory)?;
    mkdir(&a.out)?;
    println!(
        "regler loops: {} against imperfect plants, closed loop (measured joints fed back) vs open loop, K = {}",
        traj.describe(),
        cfg.k
    );
    let half = a.duration / 2.0;
    let mut md = format!("| plant | closed loop: max error after {half} s (mm) | open loop: max error after {half} s (mm) | closed: RMS after 1 s (mm) | open: RMS after 1 s (mm) |\n|---|---|---|---|---|\n");
    let mut pictures = Vec::new();
    for case in loops::standard_cases(&model) {
        let c = loops::compare(&model, &cfg, &traj, a.duration, case).map_err(|e| e.to_string())?;
        let (ec, eo) = (max_after(&c.closed, half), max_after(&c.open, half));
        println!("  {:<14} closed {:8.3} mm   open {:8.3} mm   ({})", c.case.name, ec * 1e3, eo * 1e3, c.case.description);
        let _ = writeln!(
            md,
            "| {}: {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            c.case.name,
            c.case.description,
            ec * 1e3,
            eo * 1e3,
            c.closed.summary.rms_pos_error_after_1s * 1e3,
            c.open.summary.rms_pos_error_after_1s * 1e3
        );
        for (lk, r) in [("closed", &c.closed), ("open", &c.open)] {
            let p = a.out.join(format!("loops_{}_{lk}.csv", c.case.name));
            output::write_csv(&p, r, &model, output::Digits::Fixed).map_err(|e| format!("{}: {e}", p.display()))?;
        }
        let base = a.out.join(format!("loops_{}", c.case.name));
        let title = format!("{}: closed vs open loop", c.case.description);
        Figure::Loops(&title, &c.closed.samples, &c.open.samples).save(&base, (1100, 800))?;
        pictures.push(crate::plot::with_ext(&base, "png"));
    }
    md.push_str("\nFeedback of the measured joints removes the lag error and the load offset. A wrong link length is invisible to joint feedback (the joints are where they were told to be; the arm is not what the model says): closed and open loop are equally wrong, and only Cartesian feedback (a tracker) or calibration would fix it.\n");
    write(
        &a.out.join("loops.md"),
        &format!(
            "# Closed vs open loop\n\n{md}\n{}",
            pictures.iter().map(|p| format!("![loops]({})\n", p.file_name().unwrap().to_string_lossy())).collect::<String>()
        ),
    )?;
    println!("wrote {}/loops.md, loops_*.csv and loops_*.png/.svg", a.out.display());
    Ok(LoopsOutcome { markdown: md, pictures })
}

// ---------------------------------------------------------------- sweep

#[derive(Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub control: ControlArgs,
    /// Trajectory (as for simulate).
    #[arg(long, default_value = "eq10")]
    pub trajectory: String,
    /// Duration of each run (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    pub duration: f64,
    /// A grid axis NAME=V1,V2,… (repeat for more axes); NAME one of k, kg, kn, k1, k2,
    /// lambda_max, w0, ts. Default: k1 and k2 and kg over three values each.
    #[arg(long = "grid")]
    pub grid: Vec<String>,
    /// Output folder.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
}

fn parse_grid(items: &[String]) -> Result<Grid, String> {
    let defaults = ["k1=5000,20000,50000".to_string(), "k2=5,20,50".to_string(), "kg=0.05,0.1,0.3".to_string()];
    let items = if items.is_empty() { &defaults[..] } else { items };
    let mut axes = Vec::new();
    for it in items {
        let (name, vals) = it.split_once('=').ok_or_else(|| format!("--grid `{it}`: expected NAME=V1,V2,…"))?;
        let name = name.trim();
        if !sweep::PARAMETERS.contains(&name) {
            return Err(format!("--grid `{it}`: unknown parameter `{name}` (one of {})", sweep::PARAMETERS.join(", ")));
        }
        let v: Vec<f64> = vals
            .split(',')
            .map(|x| {
                x.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| format!("--grid `{it}`: `{x}` is not a finite number"))
            })
            .collect::<Result<_, _>>()?;
        if axes.iter().any(|(n, _): &(String, Vec<f64>)| n == name) {
            return Err(format!("--grid: `{name}` given twice"));
        }
        axes.push((name.to_string(), v));
    }
    Ok(Grid { axes })
}

pub fn sweep_spec<const N: usize>(a: &SweepArgs) -> Result<(SimSpec<N>, Grid), String> {
    let cfg = a.control.config()?;
    let traj = parse_trajectory(&a.trajectory)?;
    let grid = parse_grid(&a.grid)?;
    let spec = SimSpec { duration: a.duration, ..SimSpec::new(cfg, traj) };
    Ok((spec, grid))
}

pub fn cmd_sweep(a: &SweepArgs) -> Result<(), String> {
    regler::with_model!(crate::args::load_any(&a.control.model)?, m => sweep_with(a, &*m))
}

fn sweep_with<const N: usize>(a: &SweepArgs, model: &regler::Model<N>) -> Result<(), String> {
    crate::files::fresh_dir(&a.out, "--out")?;
    let (spec, grid) = sweep_spec::<N>(a)?;
    mkdir(&a.out)?;
    println!(
        "regler sweep: {} cells over {} on {} ({} s each), {} threads",
        grid.len(),
        grid.axes.iter().map(|(n, v)| format!("{n} ∈ {v:?}")).collect::<Vec<_>>().join(", "),
        spec.trajectory.describe(),
        spec.duration,
        rayon::current_num_threads()
    );
    let pb = indicatif::ProgressBar::with_draw_target(Some(grid.len() as u64), indicatif::ProgressDrawTarget::hidden());
    pb.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} cells, {elapsed} elapsed, about {eta} left").expect("template"),
    );
    let t0 = Instant::now();
    let shown = std::sync::atomic::AtomicBool::new(false);
    let progress = || {
        // Show the bar only for sweeps that take longer than a second.
        if t0.elapsed().as_secs_f64() > 1.0 && !shown.swap(true, std::sync::atomic::Ordering::Relaxed) {
            pb.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        pb.inc(1);
    };
    let cells = sweep::run_until(model, &spec, &grid, &progress, crate::interrupt::flag()).map_err(|e| e.to_string())?;
    pb.finish_and_clear();
    let names: Vec<&str> = grid.axes.iter().map(|(n, _)| n.as_str()).collect();
    let mut csv = format!(
        "{},max_pos_error_after_1s_mm,rms_pos_error_after_1s_mm,max_ang_error_after_1s_deg,min_omega_prime,limit_contact_cycles\n",
        names.join(",")
    );
    for c in &cells {
        let s = &c.summary;
        let _ = writeln!(
            csv,
            "{},{:.6},{:.6},{:.6},{:.6},{}",
            c.values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","),
            s.max_pos_error_after_1s * 1e3,
            s.rms_pos_error_after_1s * 1e3,
            s.max_ang_error_after_1s.to_degrees(),
            s.min_omega_prime,
            s.contact_cycles
        );
    }
    write(&a.out.join("sweep.csv"), &csv)?;
    if crate::interrupt::requested() && cells.len() < grid.len() {
        // Ctrl-C: the finished cells are written (in grid order), the heat maps are not.
        return Err(format!(
            "{} of {} cells finished in {:.2} s, written to {}/sweep.csv; no heat maps",
            cells.len(),
            grid.len(),
            t0.elapsed().as_secs_f64(),
            a.out.display()
        ));
    }
    println!("{} cells in {:.2} s; wrote {}/sweep.csv", cells.len(), t0.elapsed().as_secs_f64(), a.out.display());
    if grid.axes.len() >= 2 {
        // One heat map per metric and per value combination of the axes beyond the first two.
        let (xs, ys) = (&grid.axes[1].1, &grid.axes[0].1);
        let rest = grid.len() / (xs.len() * ys.len());
        for r in 0..rest {
            let pick: Vec<&SweepCell<N>> = cells.iter().enumerate().filter(|(i, _)| i % rest == r).map(|(_, c)| c).collect();
            let extra: Vec<String> =
                grid.axes[2..].iter().enumerate().map(|(k, (n, _))| format!("{n}={}", pick[0].values[k + 2])).collect();
            let suffix = if extra.is_empty() { String::new() } else { format!("_{}", extra.join("_")) };
            for (metric, label, f) in [
                (
                    "max_error",
                    "max position error after 1 s (mm)",
                    (|s: &regler::sim::Summary<N>| s.max_pos_error_after_1s * 1e3) as fn(&regler::sim::Summary<N>) -> f64,
                ),
                ("contacts", "limit-contact cycles", |s| s.contact_cycles as f64),
                ("min_omega_prime", "min ω′", |s| s.min_omega_prime),
            ] {
                let z: Vec<Vec<f64>> = (0..ys.len()).map(|j| (0..xs.len()).map(|i| f(&pick[j * xs.len() + i].summary)).collect()).collect();
                let title = format!(
                    "sweep {}{}",
                    spec.trajectory.describe(),
                    if extra.is_empty() { String::new() } else { format!(", {}", extra.join(", ")) }
                );
                let base = a.out.join(format!("sweep_{metric}{suffix}"));
                Chart::Heatmap(&title, &grid.axes[1].0, xs, &grid.axes[0].0, ys, &z, label).save(&base, (900, 700))?;
            }
        }
        println!("wrote heat maps {}/sweep_*.png/.svg", a.out.display());
    }
    Ok(())
}

/// The objective's symbol in pictures.
fn short(o: Objective) -> &'static str {
    match o {
        Objective::None => "none",
        Objective::Classic => "ω",
        Objective::NelsonKhosla { .. } => "ω_NK",
        Objective::Modified { .. } => "ω′",
        _ => "?",
    }
}
