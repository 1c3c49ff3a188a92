//! `regler`: run the controller offline, reproduce the paper's figures, inspect poses.

/// `$run::<N>(args…)` with N the joint count of the model file `$path` (`&Option<PathBuf>`;
/// None: the embedded KR 500, 6 joints), for the commands that run arms of 6, 7 or 8 joints.
macro_rules! with_joint_count {
    ($path:expr, $run:ident ( $($arg:expr),* )) => {
        match crate::joint_count($path)? {
            6 => $run::<6>($($arg),*),
            7 => $run::<7>($($arg),*),
            8 => $run::<8>($($arg),*),
            n => Err(format!("the model has {n} joints; this command runs arms of 6, 7 or 8 joints")),
        }
    };
}

mod config;
mod cue;
mod experiments;
mod interrupt;
mod live;
mod output;
mod plot;
mod quantile;
mod reach;
mod report;
mod rsi;
mod view;

use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use regler::controller::ControllerConfig;
use regler::controller::Solver;
use regler::kinematics::{forward, tool_pose, Joints};
use regler::options::{ControlOptions, SimOptions};
use regler::sim::{LoopKind, PlantKind, SimSpec};
use regler::trajectory::Trajectory;
use regler::{Model, Objective};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "regler", version, about = "Closed-loop, singularity-aware control of a 6-axis arm used as a motion simulator")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
    /// Write over the files of an earlier run (without it a command refuses to).
    #[arg(long, global = true)]
    force: bool,
    /// Options from a file, after the command: a TOML table (`kg = 0.2`, `trajectory =
    /// "eq10"`) or a run's JSON summary (replays the run); flags on the command line win.
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
}

/// `--force` was given.
static FORCE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Refuse to write into `dir` if it already holds files (an earlier run), unless `--force`.
pub(crate) fn fresh_dir(dir: &Path, what: &str) -> Result<(), String> {
    if FORCE.load(std::sync::atomic::Ordering::Relaxed) {
        return Ok(());
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    let mut names: Vec<String> = entries.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    if names.is_empty() {
        return Ok(());
    }
    names.sort();
    Err(format!(
        "{}: the folder already holds an earlier run ({} entries, e.g. {}); pass --force to overwrite, or choose another {what}",
        dir.display(),
        names.len(),
        names[0]
    ))
}

/// Refuse to write `path` if it exists (an earlier run), unless `--force`.
pub(crate) fn fresh_file(path: &Path, what: &str) -> Result<(), String> {
    if path.exists() && !FORCE.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(format!("{} exists (an earlier run); pass --force to overwrite, or choose another {what}", path.display()));
    }
    Ok(())
}

#[derive(Subcommand)]
enum Cmd {
    /// Simulate one run and write CSV, JSON summary and pictures.
    Simulate(SimulateArgs),
    /// Print the cabin pose, ω, ω′, det(J·Jᵀ) and limit distances at joint angles (deg).
    Pose(PoseArgs),
    /// Reproduce the paper's figure set (eq. 10 and eq. 12 with ω′, ω and no objective).
    Paper(PaperArgs),
    /// Best start pose (fig. 4): from a singular pose, climb (1 + ω1)·ω2 with the cabin level.
    Startpose(experiments::StartposeArgs),
    /// Largest sinusoid amplitude followed per direction and objective (bisection).
    Amplitude(experiments::AmplitudeArgs),
    /// Closed vs open loop against lagging, disturbed and mis-modelled plants (fig. 2/3).
    Loops(experiments::LoopsArgs),
    /// Grid over numeric options (k1, k2, kg, …), in parallel, with heat maps.
    Sweep(experiments::SweepArgs),
    /// Reachability bound: per sample the closest pose any controller inside the ranges could
    /// reach; `--compare RUN.csv` judges a run against it.
    Reach(reach::ReachArgs),
    /// Everything above into one self-contained HTML report.
    Report(report::ReportArgs),
    /// A run in 3-D: a self-contained HTML page (three.js bundled) animating the arm and cabin.
    View(view::ViewArgs),
    /// Motion cueing: a vehicle's motion through the classical washout into cabin poses, run
    /// through the controller, the cabin's perceived motion scored against the vehicle's.
    Cue(cue::CueArgs),
    /// The RSI control daemon: answers the robot's packets, one controller cycle per robot
    /// cycle, with RSI sessions, IPOC rules and plausibility checks.
    Serve(rsi::ServeArgs),
    /// Write the robot-side RSI configuration (ethernet XML, RSI objects, KRL) matching the
    /// daemon's defaults and the model's ranges.
    RobotConfig(rsi::RobotConfigArgs),
    /// A KUKA robot stand-in speaking RSI (for tests and demos).
    Emulate(rsi::EmulateArgs),
    /// Stream desired poses to the daemon (a stand-in for the experiment program).
    SendPoses(rsi::SendPosesArgs),
    /// Daemon and emulator together over loopback, in one command.
    Demo(rsi::DemoArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum ObjectiveArg {
    /// No objective.
    None,
    /// ω (eq. 11) = P·√det(J·Jᵀ).
    Omega,
    /// ω_NK (eq. 8) = (1 − e^(−k1·P))·√det(J·Jᵀ).
    OmegaNk,
    /// ω′ (eq. 9) = (1 − e^(−k1·P))·(1 − e^(−k2·det(J·Jᵀ))).
    OmegaPrime,
    /// ω2 (eq. 5) = √det(J·Jᵀ).
    Yoshikawa,
    /// ω1 (eq. 4): distance from the range centres.
    Centre,
}

#[derive(Clone, Copy, ValueEnum)]
enum ModeArg {
    /// Gradient added unprojected (the paper's mode).
    Paper,
    /// Gradient projected into the task's null space.
    Nullspace,
}

#[derive(Clone, Copy, ValueEnum)]
enum IntegrationArg {
    /// q_next = last set-point + Ts·q̇ (e and J at the measured q): rejects servo offsets.
    Setpoint,
    /// q_next = measured q + Ts·q̇ (the paper's literal form).
    Measured,
}

#[derive(Clone, Copy, ValueEnum)]
enum PlantArg {
    /// Measured = commanded.
    Ideal,
    /// First-order lag behind a dead time (see --tau, --dead-cycles).
    Lag,
}

#[derive(Clone, Copy, ValueEnum)]
enum LoopArg {
    /// Feed back the measured joints (Regelung).
    Closed,
    /// Integrate own commands, ignore the robot (Steuerung).
    Open,
}

/// Options shared by every command that runs the controller.
#[derive(Args, Clone)]
struct ControlArgs {
    /// Robot model file: TOML, or URDF (with its side file: the same name ending in .regler.toml); default: the embedded KUKA KR 500.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Objective climbed by the gradient term.
    #[arg(long, value_enum, default_value = "omega-prime")]
    objective: ObjectiveArg,
    /// How the gradient enters.
    #[arg(long, value_enum, default_value = "paper")]
    mode: ModeArg,
    /// Task: 5d (x,y,z,r,p), 6d, position, level, or a list like x,y,z,r.
    #[arg(long, default_value = "5d")]
    task: String,
    /// Task feedback gain K (1/s); needs 0 < K·Ts < 2. Default 50; 20 for `serve`, `demo`
    /// and `loops`, whose plants lag.
    #[arg(long, allow_negative_numbers = true)]
    k: Option<f64>,
    /// Gradient gain k_g (paper mode).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.1)]
    kg: f64,
    /// Gradient gain k_n (null-space mode).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    kn: f64,
    /// Joint-limit sharpness k1 of ω′ and ω_NK.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K1)]
    k1: f64,
    /// Singularity sharpness k2 of ω′.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K2)]
    k2: f64,
    /// Largest damping λ of the least-squares inverse.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.2)]
    lambda_max: f64,
    /// √det(J·Jᵀ) below which damping starts (paper solver).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.5)]
    w0: f64,
    /// Smallest singular value of a priority level below which the sns solver damps it.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_SIGMA_THRESHOLD)]
    sigma0: f64,
    /// Cycle time (s): 0.004 (KR C4) or 0.012 (KR C2).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.004)]
    ts: f64,
    /// What the step is added to.
    #[arg(long, value_enum, default_value = "setpoint")]
    integrate_from: IntegrationArg,
    /// Solver: sns (task priorities with the joint bounds inside the solve) or paper (the
    /// paper's unconstrained step, then clamped, under a tilt guard that hands a cycle to the
    /// sns step or brakes where the cabin would reach its ±roll/pitch bound).
    #[arg(long, value_enum, default_value = "sns")]
    solver: SolverArg,
    /// Priority levels of the task rows for the sns solver, highest first: levels separated by
    /// `;`, components by `,`.
    #[arg(long, default_value = "r,p;x,y,z;h")]
    priorities: String,
}

#[derive(Clone, Copy, ValueEnum)]
enum SolverArg {
    /// Orientation, then position, then heading, each within the joint bounds (SNS).
    Sns,
    /// The paper's: unconstrained step, then the limit shaper.
    Paper,
}

#[derive(Args)]
struct SimulateArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// Trajectory: eq10, eq12, centre, sin:AXIS:AMPLITUDE:FREQ_HZ (AXIS x,y,z in m; r,p,h in
    /// deg), or a CSV file path (columns t,x,y,z,r,p[,h] in s, m, rad).
    #[arg(long, default_value = "eq12")]
    trajectory: String,
    /// Duration (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    duration: f64,
    /// Plant model.
    #[arg(long, value_enum, default_value = "ideal")]
    plant: PlantArg,
    /// Lag plant: servo time constant (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.012)]
    tau: f64,
    /// Lag plant: dead time in cycles.
    #[arg(long, default_value_t = 3)]
    dead_cycles: usize,
    /// Closed or open loop.
    #[arg(long = "loop", value_enum, default_value = "closed")]
    loop_kind: LoopArg,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    out: PathBuf,
    /// File name prefix (default: from trajectory and objective).
    #[arg(long)]
    name: Option<String>,
    /// Write every CSV number with all its digits (the shortest form that reads back as the
    /// same f64), to compare runs bit for bit.
    #[arg(long)]
    exact: bool,
}

impl SimulateArgs {
    /// These flags as simulation options.
    fn options(&self) -> SimOptions {
        SimOptions {
            trajectory: self.trajectory.clone(),
            duration: self.duration,
            plant: word(&self.plant.to_possible_value()),
            tau: self.tau,
            dead_cycles: self.dead_cycles,
            loop_kind: word(&self.loop_kind.to_possible_value()),
        }
    }
}

#[derive(Args)]
struct PoseArgs {
    /// Joint values A1 … An, one per joint of the model (deg; m for a prismatic joint).
    #[arg(num_args = 1.., required = true, value_names = ["A1", "A2"], allow_negative_numbers = true)]
    angles: Vec<f64>,
    /// Robot model file (TOML or URDF); default: the embedded KUKA KR 500.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Task whose det(J·Jᵀ) is shown: 5d (x,y,z,r,p), 6d, position, level, or a list like x,y,z,r.
    #[arg(long, default_value = "5d")]
    task: String,
    /// Joint-limit sharpness k1 of the ω′ shown.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K1)]
    k1: f64,
    /// Singularity sharpness k2 of the ω′ shown.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K2)]
    k2: f64,
}

#[derive(Args)]
struct PaperArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// Output folder.
    #[arg(long, default_value = "out/paper")]
    out: PathBuf,
    /// Duration of each run (s); the paper's trajectories have a 10 s period.
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    duration: f64,
}

/// The 6-joint model of a command that runs only such arms (all but `simulate`, `reach`,
/// `view`, `paper`, `amplitude` and `sweep`).
fn load_model(path: &Option<PathBuf>) -> Result<Model, String> {
    match joint_count(path)? {
        6 => load_model_n(path),
        n => Err(format!(
            "{}: the model has {n} joints; this command runs 6-joint arms so far (`simulate`, `reach`, `view`, `paper`, `amplitude` and `sweep` run 7 and 8)",
            path.as_deref().map_or("<embedded kr500.toml>".to_string(), |p| p.display().to_string())
        )),
    }
}

/// The joint count of the model file `path` (None: the embedded KR 500, 6).
pub(crate) fn joint_count(path: &Option<PathBuf>) -> Result<usize, String> {
    match path {
        Some(p) => Model::joint_count_of(p).map_err(|e| e.to_string()),
        None => Ok(6),
    }
}

/// The model file `path` with N joints (None: the embedded KR 500).
pub(crate) fn load_model_n<const N: usize>(path: &Option<PathBuf>) -> Result<Model<N>, String> {
    match path {
        Some(p) => Model::<N>::load(p).map_err(|e| e.to_string()),
        None => Model::<N>::parse_toml(regler::model::KR500_TOML, "<embedded kr500.toml>").map_err(|e| e.to_string()),
    }
}

impl ControlArgs {
    fn config(&self) -> Result<ControllerConfig, String> {
        self.config_with_default_k(50.0)
    }
    pub(crate) fn config_with_default_k(&self, default_k: f64) -> Result<ControllerConfig, String> {
        // The flag names in messages: the options' field names with `-` for `_`.
        self.options().config(default_k).map_err(|e| flag_message(&e))
    }
    /// These flags as run options (the words are the flags' values).
    pub(crate) fn options(&self) -> ControlOptions {
        ControlOptions {
            objective: word(&self.objective.to_possible_value()),
            mode: word(&self.mode.to_possible_value()),
            task: self.task.clone(),
            k: self.k,
            kg: self.kg,
            kn: self.kn,
            k1: self.k1,
            k2: self.k2,
            lambda_max: self.lambda_max,
            w0: self.w0,
            sigma0: self.sigma0,
            ts: self.ts,
            integrate_from: word(&self.integrate_from.to_possible_value()),
            solver: word(&self.solver.to_possible_value()),
            priorities: self.priorities.clone(),
        }
    }
}

/// JSON objects merged into one (later keys win).
fn merged(parts: &[serde_json::Result<serde_json::Value>]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for p in parts {
        if let Ok(serde_json::Value::Object(m)) = p {
            out.extend(m.clone());
        }
    }
    serde_json::Value::Object(out)
}

/// The word a flag's value stands for (the option's value).
fn word(v: &Option<clap::builder::PossibleValue>) -> String {
    v.as_ref().map(|p| p.get_name().to_string()).unwrap_or_default()
}

/// An options error as the command line says it: the field as its flag (`--lambda-max`).
fn flag_message(e: &regler::options::OptionsError) -> String {
    let text = e.to_string();
    match e.field() {
        Some(f) => format!("--{}{}", f.replace('_', "-"), &text[f.len()..]),
        None => text,
    }
}

/// Six comma-separated joint angles in degrees given with option `flag`, as radians.
fn parse_angles(flag: &str, s: &str) -> Result<Joints, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == 6 && v.iter().all(|x| x.is_finite()) => Ok(Joints::from_iterator(v.into_iter().map(f64::to_radians))),
        _ => Err(format!("{flag} `{s}`: expected six comma-separated finite angles in degrees, e.g. 0,-60,60,0,0,0")),
    }
}

/// A trajectory given on the command line (errors name the value; callers name the flag).
fn parse_trajectory(s: &str) -> Result<Trajectory, String> {
    Trajectory::parse(s).map_err(|e| e.to_string())
}

pub(crate) fn run_and_write<const N: usize>(
    model: &Model<N>,
    spec: &SimSpec<N>,
    dir: &Path,
    name: &str,
    files: &output::RunFiles,
) -> Result<regler::sim::SimResult<N>, String> {
    run_with_and_write(model, spec, dir, name, files, || regler::sim::simulate_until(model, spec, interrupt::flag()))
}

/// [`run_and_write`] with the run made by `run` (`spec` describes it in the files).
pub(crate) fn run_with_and_write<const N: usize>(
    model: &Model<N>,
    spec: &SimSpec<N>,
    dir: &Path,
    name: &str,
    files: &output::RunFiles,
    run: impl FnOnce() -> Result<regler::sim::SimResult<N>, regler::sim::SimError>,
) -> Result<regler::sim::SimResult<N>, String> {
    let t0 = Instant::now();
    let r = run().map_err(|e| match e {
        regler::sim::SimError::Stopped { cycles } => format!(
            "{name}: stopped after {cycles} cycles ({:.1} of {} s); nothing of this run written",
            cycles as f64 * spec.controller.ts,
            spec.duration
        ),
        e => format!("{name}: {e}"),
    })?;
    let wall = t0.elapsed().as_secs_f64();
    output::write_run(dir, name, spec, &r, model, wall, files)?;
    let s = &r.summary;
    println!(
        "{name:<28} max err {:>8} mm (after 1 s), rms {:>7} mm, max angle err {:>6}°, min ω {:.4}, min ω′ {:.4}, limit contacts {:5} cycles{}, rate-shaped {:5}, slowed {:5}, out of reach {:5}, last-line {}{}, sim {:.1} ms",
        or_dash(s.max_pos_error_after_1s * 1e3, 3),
        or_dash(s.rms_pos_error_after_1s * 1e3, 3),
        or_dash(s.max_ang_error_after_1s.to_degrees(), 3),
        s.min_omega,
        s.min_omega_prime,
        s.contact_cycles,
        match s.contacts_per_joint(model) {
            j if j.is_empty() => String::new(),
            j => format!(" ({j})"),
        },
        s.rate_shaped_cycles,
        s.scaled_cycles,
        s.out_of_reach_cycles,
        s.last_line_interventions,
        match s.tilt_guard_cycles {
            0 => String::new(),
            n => format!(", tilt guard {n} (largest roll/pitch {:.1}°)", s.max_abs_roll_pitch.to_degrees()),
        },
        wall * 1e3
    );
    // A reduced task leaves pose components free: say what the whole pose did.
    let task = spec.controller.task;
    if (0..5).any(|c| !task.components().contains(&c)) {
        println!(
            "{:<28} the task follows {} only; full pose after 1 s: position {} mm, largest angle {}° (r, p, h)",
            "",
            task.name(),
            or_dash(s.max_full_pos_error_after_1s * 1e3, 3),
            or_dash(s.max_full_ang_error_after_1s.to_degrees(), 3)
        );
    }
    Ok(r)
}

/// `v` with `prec` decimals, or "—" where there was nothing to measure (NaN).
fn or_dash(v: f64, prec: usize) -> String {
    if v.is_nan() {
        "—".to_string()
    } else {
        format!("{v:.prec$}")
    }
}

fn cmd_simulate(a: &SimulateArgs) -> Result<(), String> {
    // The model's joint count chooses the controller's (the KR 500: 6; on a rail: 7 or 8).
    with_joint_count!(&a.control.model, simulate_with(a))
}

fn simulate_with<const N: usize>(a: &SimulateArgs) -> Result<(), String> {
    let model: Model<N> = load_model_n(&a.control.model)?;
    let cfg = a.control.config()?;
    let spec = a.options().spec(cfg).map_err(|e| flag_message(&e))?;
    if let Some(w) = gain_warning(&spec.plant, cfg.k, cfg.ts) {
        eprintln!("regler: warning: {w}");
    }
    // What the trajectory asks beyond the limits, before it runs (sampled every 20 ms).
    if spec.duration.is_finite() && spec.duration > 0.0 && spec.duration / 0.02 < 1e6 {
        for f in regler::feasibility::check(&model, &cfg.task, &spec.trajectory, spec.duration, 0.02) {
            eprintln!("regler: warning: {f}");
        }
    }
    let stem: String = a.trajectory.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
    let name = a.name.clone().unwrap_or_else(|| format!("{}_{}", stem.trim_start_matches('_'), cfg.objective.name()));
    // Runs with other options write other names (--name); the same name twice needs --force.
    fresh_file(&a.out.join(format!("{name}.csv")), "--out or --name")?;
    let files = output::RunFiles {
        digits: if a.exact { output::Digits::Exact } else { output::Digits::Fixed },
        options: merged(&[serde_json::to_value(a.control.options()), serde_json::to_value(a.options())]),
    };
    run_and_write(&model, &spec, &a.out, &name, &files)?;
    println!("wrote {}/{name}.csv, .json and pictures", a.out.display());
    Ok(())
}

/// A warning when K leaves less than a gain margin of 2 on the plant's stability limit.
fn gain_warning<const N: usize>(plant: &PlantKind<N>, k: f64, ts: f64) -> Option<String> {
    let limit = regler::sim::stable_gain_limit(plant, ts);
    if k >= limit {
        Some(format!(
            "K = {k} 1/s is beyond the stability limit of this plant ({limit:.0} 1/s at Ts = {ts} s): the loop diverges; use K ≤ {:.0}",
            0.5 * limit
        ))
    } else if k > 0.5 * limit {
        Some(format!("K = {k} 1/s leaves less than a gain margin of 2 on this plant (stability limit {limit:.0} 1/s at Ts = {ts} s): the loop rings; use K ≤ {:.0}", 0.5 * limit))
    } else {
        None
    }
}

fn cmd_pose(a: &PoseArgs) -> Result<(), String> {
    with_joint_count!(&a.model, pose_with(a))
}

fn pose_with<const N: usize>(a: &PoseArgs) -> Result<(), String> {
    use regler::model::JointKind;
    let model: Model<N> = load_model_n(&a.model)?;
    let task = regler::Task::parse(&a.task).map_err(|e| format!("--{e}"))?;
    for (n, v) in [("k1", a.k1), ("k2", a.k2)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("--{n} must be a finite positive number, got {v}"));
        }
    }
    let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
    if a.angles.len() != N {
        return Err(format!(
            "{} has {N} joints ({}): give {N} values (deg; m for a prismatic joint), got {}",
            model.name,
            names.join(", "),
            a.angles.len()
        ));
    }
    if let Some(bad) = a.angles.iter().find(|v| !v.is_finite()) {
        return Err(format!("joint values must be finite numbers, got {bad}"));
    }
    let prismatic = |i: usize| model.joints[i].kind == JointKind::Prismatic;
    // deg → rad for a revolute joint; a prismatic joint's value is in m already.
    let q = regler::kinematics::JointsN::<N>::from_fn(|i, _| if prismatic(i) { a.angles[i] } else { a.angles[i].to_radians() });
    // A joint value, its range end or distance in the joint's own unit.
    let shown = |i: usize, v: f64| if prismatic(i) { v } else { v.to_degrees() };
    let unit = |i: usize| if prismatic(i) { " m" } else { "°" };
    let digits = |i: usize| if prismatic(i) { 3 } else { 1 };
    let f = forward(&model, &q);
    let x = tool_pose(&f);
    let tj = task.jacobian_with_derivatives(&f);
    let terms = regler::objective::Terms::new(&model, &q, &tj, task.dim());
    let (k1, k2) = (a.k1, a.k2);
    let (w, _) = regler::objective::evaluate(&Objective::Classic, &terms);
    let (wp, _) = regler::objective::evaluate(&Objective::Modified { k1, k2 }, &terms);
    println!("model          {}", model.name);
    println!("cabin position x {:.4}  y {:.4}  z {:.4} m", x[0], x[1], x[2]);
    println!("cabin angles   r {:.3}  p {:.3}  h {:.3} deg (KUKA C, B, A)", x[3].to_degrees(), x[4].to_degrees(), x[5].to_degrees());
    println!("flange         x {:.4}  y {:.4}  z {:.4} m", f.flange_pos.x, f.flange_pos.y, f.flange_pos.z);
    println!("det(J·Jᵀ)      {:.6e}  (task {})", terms.d, task.name());
    // P, ω and ω′ are defined inside the ranges the objectives use (P < 0 outside).
    let outside: Vec<String> = model
        .joints
        .iter()
        .enumerate()
        .filter_map(|(i, j)| {
            let (lo, hi) = j.objective_range()?;
            let u = unit(i);
            let p = digits(i);
            (q[i] < lo || q[i] > hi)
                .then(|| format!("{} = {:.p$}{u} beyond [{:.p$}, {:.p$}]{u}", j.name, a.angles[i], shown(i, lo), shown(i, hi)))
        })
        .collect();
    if outside.is_empty() {
        println!("ω  (eq. 11)    {w:.6e}");
        println!("ω′ (eq. 9)     {wp:.6}  (k1 {k1}, k2 {k2})");
        println!("P              {:.6e}", terms.p);
    } else {
        let why = format!("outside range ({})", outside.join(", "));
        println!("ω  (eq. 11)    {why}");
        println!("ω′ (eq. 9)     {why}");
        println!("P              {why}");
    }
    for (i, j) in model.joints.iter().enumerate() {
        let (v, u) = (a.angles[i], unit(i));
        match j.range {
            Some((lo, hi)) => {
                let (lo, hi, p) = (shown(i, lo), shown(i, hi), digits(i));
                let state = if v < lo || v > hi { "  OUTSIDE RANGE" } else { "" };
                println!(
                    "{:<3} {v:9.3}{u}  range [{lo:.p$}, {hi:.p$}]{u}  to min {:8.3}{u}  to max {:8.3}{u}{state}",
                    j.name,
                    v - lo,
                    hi - v
                );
            }
            None => println!("{:<3} {v:9.3}{u}  unlimited", j.name),
        }
    }
    Ok(())
}

pub(crate) struct PaperRun<const N: usize = 6> {
    name: String,
    trajectory: &'static str,
    objective: &'static str,
    solver: &'static str,
    summary: regler::sim::Summary<N>,
}

fn cmd_paper(a: &PaperArgs) -> Result<(), String> {
    with_joint_count!(&a.control.model, paper_with(a))
}

fn paper_with<const N: usize>(a: &PaperArgs) -> Result<(), String> {
    fresh_dir(&a.out, "--out")?;
    let model: Model<N> = load_model_n(&a.control.model)?;
    let base = a.control.config()?;
    run_paper(&model, &base, &a.control.options(), &a.out, a.duration)?;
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

fn write_index<const N: usize>(dir: &Path, runs: &[PaperRun<N>], cfg: &ControllerConfig, model: &Model<N>) -> std::io::Result<()> {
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

fn main() -> ExitCode {
    // Output into a closed pipe (`regler … | head`) ends the program quietly, as other Unix
    // tools do, instead of a panic on the failed write.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let args = match config::expand(std::env::args_os().collect()) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("regler: error: {e}");
            return ExitCode::from(2);
        }
    };
    // A flag given twice (from --config and on the command line): the last one counts.
    let matches = Cli::command().mut_subcommands(|c| c.args_override_self(true)).get_matches_from(args);
    if let Err(e) = config::reject_ignored(&matches) {
        eprintln!("regler: error: {e}");
        return ExitCode::from(2);
    }
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    FORCE.store(cli.force, std::sync::atomic::Ordering::Relaxed);
    // The long offline commands stop at their next seam on Ctrl-C, with what is finished
    // written whole; the others end at once (their files are written whole or not at all).
    if matches!(cli.cmd, Cmd::Simulate(_) | Cmd::Paper(_) | Cmd::Sweep(_)) {
        interrupt::catch();
    }
    let r = match &cli.cmd {
        Cmd::Simulate(a) => cmd_simulate(a),
        Cmd::Pose(a) => cmd_pose(a),
        Cmd::Paper(a) => cmd_paper(a),
        Cmd::Startpose(a) => experiments::cmd_startpose(a).map(drop),
        Cmd::Amplitude(a) => experiments::cmd_amplitude(a).map(drop),
        Cmd::Loops(a) => experiments::cmd_loops(a).map(drop),
        Cmd::Sweep(a) => experiments::cmd_sweep(a),
        Cmd::Reach(a) => reach::cmd_reach(a),
        Cmd::Report(a) => report::cmd_report(a),
        Cmd::View(a) => view::cmd_view(a),
        Cmd::Cue(a) => cue::cmd_cue(a).map(drop),
        Cmd::Serve(a) => rsi::cmd_serve(a),
        Cmd::Emulate(a) => rsi::cmd_emulate(a),
        Cmd::SendPoses(a) => rsi::cmd_send_poses(a),
        Cmd::Demo(a) => rsi::cmd_demo(a),
        Cmd::RobotConfig(a) => rsi::cmd_robot_config(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if interrupt::requested() => {
            eprintln!("regler: stopped (Ctrl-C): {e}");
            ExitCode::from(interrupt::EXIT_STATUS)
        }
        Err(e) => {
            eprintln!("regler: error: {e}");
            ExitCode::from(2)
        }
    }
}
