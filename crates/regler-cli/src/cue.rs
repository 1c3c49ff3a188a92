//! `regler cue`: vehicle motion → motion cueing → cabin trajectory → the controller (closed
//! loop) → the cabin's actual motion → perceived-motion score against the vehicle's.

use crate::args::ControlArgs;
use crate::output;
use crate::plot::Chart;
use clap::{Args, ValueEnum};
use regler::cueing::joint_mpc::{self, JointMpcParams};
use regler::cueing::mpc::{self, MpcParams};
use regler::cueing::score::{self, cabin_motion};
use regler::cueing::tuning;
use regler::cueing::vehicle::VehicleMotion;
use regler::cueing::vestibular::{Canals, Otoliths};
use regler::cueing::washout::{self, WashoutParams};
use regler::kinematics::Joints as Pose;
use regler::sim::{LoopKind, PlantKind, SimSpec};
use regler::trajectory::{centre_pose, Trajectory};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Algorithm {
    /// Model-predictive cueing on the arm's own joints (the default): every 0.1 s a QP over a
    /// 2 s horizon through the arm's exact kinematics, all six channels through the otolith
    /// and canal models, within every joint's range, velocity and acceleration limit and the
    /// cabin envelope (regler::cueing::joint_mpc).
    JointMpc,
    /// Classical washout with tilt coordination (Reid & Nahon).
    Washout,
    /// Linear model-predictive cueing: a QP per axis (x with pitch, y with roll) over a
    /// horizon, within a travel, tilt, tilt-rate and acceleration box around the neutral pose.
    Mpc,
}

/// What the MPC knows of the vehicle's future.
#[derive(Clone, Copy, ValueEnum)]
pub enum PreviewArg {
    /// The recorded future over the horizon.
    Perfect,
    /// None: the present motion held over the horizon.
    Constant,
    /// None: the present motion decaying to rest (time constant 0.5 s) over the horizon.
    Decaying,
}

#[derive(Args)]
pub struct CueArgs {
    #[command(flatten)]
    pub control: ControlArgs,
    /// Built-in vehicle motion: braking, lane-change, slalom, sweep, take-off, emergency-stop,
    /// city, roundabout, lane-change-120, turbulence.
    #[arg(long, default_value = "braking")]
    pub scenario: String,
    /// Vehicle motion from a CSV file instead: t_s; the specific force as an IMU measures it
    /// (fx/fy/fz_m_s2, gravity included) or a level vehicle's acceleration (ax/ay/az_m_s2,
    /// gravity excluded); wx/wy/wz_rad_s; vehicle frame x forward, y left, z up; equally spaced.
    #[arg(long, conflicts_with_all = ["flight", "drive"])]
    pub vehicle: Option<PathBuf>,
    /// A flight of JSBSim's Cessna 172 instead (level, climb, turn-30, turn-45,
    /// aileron-doublet, elevator-doublet, turbulence, take-off): flown by the Python package's
    /// regler.sources.jsbsim (the Python of $REGLER_PYTHON, else python3, with regler and
    /// jsbsim installed) and written to OUT/flight.csv before it is cued.
    #[arg(long, conflicts_with = "input")]
    pub flight: Option<String>,
    /// Length of the --flight (s); default: the flight's own (20-30 s).
    #[arg(long, requires = "flight")]
    pub flight_seconds: Option<f64>,
    /// A drive of a vehicle-dynamics model instead (lane-change, slalom, braking, turn-90):
    /// commonroad-vehicle-models' multi-body model of a BMW 320i, body roll and pitch on its
    /// suspension and tyre slip included, steered by a driver model (regler.sources.commonroad,
    /// with commonroad-vehicle-models installed) and written to OUT/drive.csv before it is cued.
    #[arg(long, conflicts_with_all = ["input", "flight"])]
    pub drive: Option<String>,
    /// Length of the --drive (s); default: the drive's own (8-12 s).
    #[arg(long, requires = "drive")]
    pub drive_seconds: Option<f64>,
    /// Cueing algorithm. Default: joint-mpc (live too, with --input).
    #[arg(long, value_enum)]
    pub algorithm: Option<Algorithm>,
    /// Joint-space MPC parameters (TOML; any subset of the fields of
    /// regler::cueing::joint_mpc::JointMpcParams).
    #[arg(long)]
    pub joint_mpc: Option<PathBuf>,
    /// Also find the best-possible bound on this arm (the joint-space MPC's problem over the
    /// whole manoeuvre, whole future known, its objective the score, iterated to convergence)
    /// and score it beside the algorithm, through the same controller.
    #[arg(long)]
    pub bound: bool,
    /// Iterations of the bound at most.
    #[arg(long, default_value_t = 40)]
    pub bound_iterations: usize,
    /// Washout parameters (TOML; any subset of the fields of regler::cueing::washout::WashoutParams).
    #[arg(long)]
    pub washout: Option<PathBuf>,
    /// MPC parameters (TOML; any subset of the fields of regler::cueing::mpc::MpcParams).
    #[arg(long)]
    pub mpc: Option<PathBuf>,
    /// What the MPC knows of the vehicle's future: `perfect` (the recorded future over its
    /// horizon, a scripted run) or `constant` (none: the present motion held, as live). Default:
    /// the parameter file's, else perfect.
    #[arg(long, value_enum)]
    pub preview: Option<PreviewArg>,
    /// Plant: a lagging KUKA-like servo (3 cycles dead time, 12 ms lag) instead of an ideal one.
    #[arg(long)]
    pub lag: bool,
    /// Tune the algorithm for this vehicle motion first, on level terms: every parameter that
    /// matters (regler::cueing::tuning's WASHOUT_SPACE and MPC_SPACE), `--tune-points`
    /// closed-loop runs for either algorithm, each scored on the cabin's actual path through
    /// the controller, off every joint range and within `--max-travel`; in parallel. Written to
    /// washout_tuned.toml or mpc_tuned.toml, and run.
    #[arg(long)]
    pub tune: bool,
    /// Closed-loop evaluations of `--tune` (the same for every algorithm).
    #[arg(long, default_value_t = 64)]
    pub tune_points: usize,
    /// Largest cabin travel from the neutral pose allowed while tuning (m).
    #[arg(long, default_value_t = 0.5)]
    pub max_travel: f64,
    /// Output folder.
    #[arg(long, default_value = "out/cue")]
    pub out: PathBuf,
    /// Live: read vehicle samples from UDP, `udp:PORT` (JSON datagrams
    /// {"seq", "t", "acc": [ax, ay, az], "omega": [wx, wy, wz]}, one per --dt), and send the
    /// cabin poses to `--to` as the daemon's pose stream.
    #[arg(long)]
    pub input: Option<String>,
    /// Live: where the cabin poses go (the daemon's `--poses` address).
    #[arg(long, default_value = "127.0.0.1:59153")]
    pub to: std::net::SocketAddr,
    /// Live: the vehicle samples' period (s).
    #[arg(long, default_value_t = 0.004)]
    pub dt: f64,
    /// Live, the joint-space MPC: how long a solve may take (s); it is asked for this long
    /// before its plan starts, and a late one is counted (the running plan runs on; three in
    /// a row hand the cabin to the washout).
    #[arg(long, default_value_t = crate::live::DEADLINE_S)]
    pub deadline: f64,
    /// Live: stop after this much silence (s); 0: never.
    #[arg(long, default_value_t = 0.0)]
    pub idle_exit: f64,
    /// Live: run the cueing on its own clock of this period (s, e.g. 0.004) and send a cabin
    /// pose every cycle, the latest vehicle sample held between arrivals (after 0.5 s without
    /// one fading to rest, after 5 s none sent), for simulators that send at their frame rate
    /// (5-60 Hz, with jitter) rather than every --dt; their rate, late and missing samples are
    /// printed. Without it: one pose per sample, every --dt.
    #[arg(long)]
    pub clock: Option<f64>,
}

/// The seed of `--tune`'s Latin hypercube (the same points for every run).
const TUNE_SEED: u64 = 2026;

/// One tuning evaluation: the closed-loop score of `poses`, None where the cabin touches a
/// joint range or travels beyond `max_travel`.
fn level<const N: usize>(
    model: &regler::Model<N>,
    cfg: &regler::controller::ControllerConfig,
    v: &VehicleMotion,
    poses: &[Pose],
    neutral: &Pose,
    max_travel: f64,
) -> Option<f64> {
    let e = tuning::closed_loop(model, cfg, v, poses, neutral).ok()?;
    (e.contact_cycles == 0 && e.travel <= max_travel && e.score.is_finite()).then_some(e.score)
}

/// [`level`] for planned joints: they go straight to the plant (as the run does), the actual
/// path scored.
fn level_joints<const N: usize>(
    model: &regler::Model<N>,
    cfg: &regler::controller::ControllerConfig,
    v: &VehicleMotion,
    q: &[regler::kinematics::JointsN<N>],
    neutral: &Pose,
    max_travel: f64,
) -> Option<f64> {
    let cfg = regler::controller::ControllerConfig { ts: v.dt, ..*cfg };
    let r = regler::sim::follow_joints(model, &cfg, q, PlantKind::Ideal).ok()?;
    let actual: Vec<Pose> = r.samples.iter().map(|s| s.actual).collect();
    let travel = actual.iter().map(|p| (p.fixed_rows::<3>(0) - neutral.fixed_rows::<3>(0)).norm()).fold(0.0, f64::max);
    let (vv, cabin) = score::along_path(v, &actual);
    let s = score::combined_score(&vv, &cabin, &Otoliths::default(), &Canals::default());
    (r.summary.contact_cycles == 0 && travel <= max_travel && s.is_finite()).then_some(s)
}

/// A vehicle-motion source of the Python package: a flight of JSBSim or a drive of the
/// vehicle-dynamics model.
#[derive(Clone, Copy)]
enum PythonSource {
    Flight,
    Drive,
}

impl PythonSource {
    /// (option, module, file written, what it needs installed, who made the motion)
    fn parts(self) -> (&'static str, &'static str, &'static str, &'static str, &'static str) {
        match self {
            PythonSource::Flight => ("--flight", "regler.sources.jsbsim", "flight.csv", "jsbsim", "JSBSim c172p"),
            PythonSource::Drive => {
                ("--drive", "regler.sources.commonroad", "drive.csv", "commonroad-vehicle-models", "commonroad MB (BMW 320i)")
            }
        }
    }
}

/// The source's motion `name` as the vehicle CSV in `out`, written by the Python package
/// (`python -m MODULE NAME OUT.csv [SECONDS]`, the Python of $REGLER_PYTHON or python3).
fn from_python(source: PythonSource, name: &str, seconds: Option<f64>, out: &std::path::Path) -> Result<PathBuf, String> {
    let (option, module, file, needs, who) = source.parts();
    let python = std::env::var("REGLER_PYTHON").unwrap_or_else(|_| "python3".into());
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let csv = out.join(file);
    let mut cmd = std::process::Command::new(&python);
    cmd.args(["-m", module, name]).arg(&csv);
    if let Some(s) = seconds {
        cmd.arg(s.to_string());
    }
    let o = cmd.output().map_err(|e| {
        format!("{option}: cannot run `{python}` ({e}); set REGLER_PYTHON to a Python with the regler package and {needs} installed")
    })?;
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        return Err(format!("{option} {name}: `{python} -m {module}` failed:\n{}", err.trim_end()));
    }
    println!("regler cue: {who} made {name}: {}", String::from_utf8_lossy(&o.stdout).trim_end());
    Ok(csv)
}

/// Parameters from `file` (TOML; errors name the file and line), or the defaults.
fn params_from<P: serde::de::DeserializeOwned + Default>(file: &Option<PathBuf>) -> Result<P, String> {
    match file {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            toml::from_str(&text).map_err(|e| format!("{}: {}", p.display(), e.to_string().trim_end()))
        }
        None => Ok(P::default()),
    }
}

/// The washout parameters: the defaults, or `--washout FILE.toml`.
fn washout_params(a: &CueArgs) -> Result<WashoutParams, String> {
    params_from(&a.washout)
}

/// Tuned parameters: said, written to `file` in the output folder with a header line saying
/// what they were tuned on, and used.
fn tuned<P: serde::Serialize>(a: &CueArgs, what: &str, t: regler::cueing::score::Tuned<P>, file: &str, name: &str) -> Result<P, String> {
    println!(
        "regler cue: tuned the {name} on {what}, scored on the cabin's closed-loop path: combined {:.3} (defaults {:.3}; a still cabin 1); {} of {} points off the ranges and within {} m",
        t.score, t.default_score, t.feasible, t.tried, a.max_travel
    );
    let text = toml::to_string(&t.params).map_err(|e| e.to_string())?;
    let header = format!("# regler cue --tune on {what}: score {:.3} (defaults {:.3})", t.score, t.default_score);
    crate::experiments::write(&a.out.join(file), &format!("{header}\n{text}"))?;
    Ok(t.params)
}

/// What a cue run wrote, for the report.
pub struct CueOutcome {
    /// The score table (markdown).
    pub markdown: String,
    /// The combined score (1: a still cabin, 0: perfect).
    pub combined: f64,
    /// A still cabin's combined score, computed (1 by construction).
    pub still: f64,
    /// The best-possible bound's combined score (with `--bound`).
    pub bound: Option<f64>,
    /// What the algorithm sees of the future.
    pub preview: String,
    /// The main channel (the active one the vehicle uses most).
    pub main: &'static str,
    /// The perceived-motion pictures, one per channel.
    pub pictures: Vec<PathBuf>,
}

impl CueArgs {
    /// The command's defaults for `scenario`, writing into `out` (for the report).
    pub fn for_scenario(control: ControlArgs, scenario: &str, out: PathBuf) -> CueArgs {
        CueArgs {
            control,
            scenario: scenario.to_string(),
            vehicle: None,
            flight: None,
            flight_seconds: None,
            drive: None,
            drive_seconds: None,
            algorithm: Some(Algorithm::Washout),
            joint_mpc: None,
            bound: false,
            bound_iterations: 40,
            washout: None,
            mpc: None,
            preview: None,
            lag: false,
            tune: false,
            tune_points: 64,
            max_travel: 0.5,
            out,
            input: None,
            to: "127.0.0.1:59153".parse().expect("address"),
            dt: 0.004,
            deadline: crate::live::DEADLINE_S,
            idle_exit: 0.0,
            clock: None,
        }
    }
}

/// `regler cue`.
pub fn cmd_cue(a: &CueArgs) -> Result<CueOutcome, String> {
    let algorithm = a.algorithm.unwrap_or(Algorithm::JointMpc);
    // A parameter file of an algorithm not run would be read and silently ignored.
    for (flag, file, owner, name) in [
        ("--washout", &a.washout, Algorithm::Washout, "washout"),
        ("--mpc", &a.mpc, Algorithm::Mpc, "mpc"),
        ("--joint-mpc", &a.joint_mpc, Algorithm::JointMpc, "joint-mpc"),
    ] {
        if let Some(p) = file {
            if algorithm != owner {
                return Err(format!(
                    "{flag} {}: the {name} algorithm's parameters, but --algorithm is {} (add --algorithm {name})",
                    p.display(),
                    algorithm_name(algorithm)
                ));
            }
        }
    }
    if let Some(spec) = &a.input {
        match algorithm {
            Algorithm::Washout => crate::live::cue_live::<6>(a, spec, &washout_params(a)?, None)?,
            Algorithm::JointMpc => regler::with_model!(crate::args::load_any(&a.control.model)?, m => cue_live_mpc(a, spec, &*m))?,
            Algorithm::Mpc => return Err(
                "--input with --algorithm mpc: live cueing runs the joint-space MPC or the washout (add --algorithm joint-mpc or washout)"
                    .into(),
            ),
        }
        return Ok(CueOutcome {
            markdown: String::new(),
            combined: f64::NAN,
            still: f64::NAN,
            bound: None,
            preview: "none".into(),
            main: "f_x",
            pictures: vec![],
        });
    }
    regler::with_model!(crate::args::load_any(&a.control.model)?, m => cue_with(a, algorithm, &*m))
}

/// `regler cue --input` through the joint-space MPC on an arm of N joints.
fn cue_live_mpc<const N: usize>(a: &CueArgs, spec: &str, model: &regler::Model<N>) -> Result<(), String> {
    let mut p: JointMpcParams = params_from(&a.joint_mpc)?;
    if let Some(pr) = a.preview {
        p.preview = match pr {
            PreviewArg::Perfect => return Err("--preview perfect: live, the future is not known (give constant or decaying)".into()),
            PreviewArg::Constant => mpc::Preview::Constant,
            PreviewArg::Decaying => mpc::Preview::Decaying,
        };
    }
    let setup = crate::live::live_setup(model, &p, a.clock.unwrap_or(a.dt), a.deadline)?;
    crate::live::cue_live(a, spec, &washout_params(a)?, Some(setup))
}

/// The `--algorithm` value of `a`.
fn algorithm_name(a: Algorithm) -> &'static str {
    match a {
        Algorithm::JointMpc => "joint-mpc",
        Algorithm::Washout => "washout",
        Algorithm::Mpc => "mpc",
    }
}

/// A cabin path through the controller: the run (start at `q0`), and its actual poses.
fn through_controller<const N: usize>(
    cfg: &regler::controller::ControllerConfig,
    vehicle: &VehicleMotion,
    poses: &[Pose],
    q0: &regler::kinematics::JointsN<N>,
    lag: bool,
) -> SimSpec<N> {
    let t: Vec<f64> = (0..poses.len()).map(|k| k as f64 * vehicle.dt).collect();
    SimSpec {
        controller: *cfg,
        trajectory: Trajectory::Table { t, x: poses.to_vec() },
        plant: if lag { PlantKind::kuka_like() } else { PlantKind::Ideal },
        loop_kind: LoopKind::Closed,
        duration: vehicle.duration(),
        start: Some(*q0),
        plant_model: None,
    }
}

fn cue_with<const N: usize>(a: &CueArgs, algorithm_kind: Algorithm, model: &regler::Model<N>) -> Result<CueOutcome, String> {
    crate::files::fresh_dir(&a.out, "--out")?;
    // The heading is a cue channel (yaw): the cabin follows the full pose unless a task other
    // than the default 5-D one is asked for.
    let mut control = a.control.clone();
    if control.task == "5d" {
        control.task = "6d".into();
    }
    let cfg = control.config_with_default_k(if a.lag { regler::controller::DEFAULT_K_LAGGING } else { regler::controller::DEFAULT_K })?;
    let dt = cfg.ts;
    let sourced = match (&a.flight, &a.drive) {
        (Some(name), _) => Some((from_python(PythonSource::Flight, name, a.flight_seconds, &a.out)?, PythonSource::Flight, name)),
        (_, Some(name)) => Some((from_python(PythonSource::Drive, name, a.drive_seconds, &a.out)?, PythonSource::Drive, name)),
        _ => None,
    };
    let flown = sourced.as_ref().map(|(csv, _, _)| csv);
    let (vehicle, what) = match flown.or(a.vehicle.as_ref()) {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            let v = VehicleMotion::from_csv_str(&text, &p.display().to_string()).map_err(|e| e.to_string())?;
            (resampled(&v, dt), p.display().to_string())
        }
        None => (VehicleMotion::scenario(&a.scenario, dt).map_err(|e| e.to_string())?, a.scenario.clone()),
    };
    let what = sourced.as_ref().map_or(what, |(_, source, name)| format!("{} {name}", source.parts().4));
    let params = washout_params(a)?;
    let mut mpc_params: MpcParams = params_from(&a.mpc)?;
    let mut joint_params: JointMpcParams = params_from(&a.joint_mpc)?;
    match (a.preview, algorithm_kind) {
        (Some(_), Algorithm::Washout) => {
            return Err("--preview is the MPCs' (the washout sees no future): add --algorithm joint-mpc or mpc".into())
        }
        (Some(pr), _) => {
            let pr = match pr {
                PreviewArg::Perfect => mpc::Preview::Perfect,
                PreviewArg::Constant => mpc::Preview::Constant,
                PreviewArg::Decaying => mpc::Preview::Decaying,
            };
            mpc_params.preview = pr;
            joint_params.preview = pr;
        }
        (None, _) => {}
    }
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let neutral = centre_pose();
    // Every algorithm starts from the same joints: the cabin at the neutral pose, level.
    let q0 = joint_mpc::neutral_joints(model).map_err(|e| format!("the neutral pose: {e}"))?;
    // The joint-space MPC plans the joints themselves: they go straight to the plant (the
    // controller's limits the last line); the other algorithms' poses go through the
    // controller.
    let mut joints: Option<Vec<regler::kinematics::JointsN<N>>> = None;
    let (poses, algorithm, preview, used) = match algorithm_kind {
        Algorithm::Washout => {
            let params = if a.tune {
                let points = tuning::sample(&params, &tuning::WASHOUT_SPACE, a.tune_points, TUNE_SEED).map_err(|e| e.to_string())?;
                let eval =
                    |p: &WashoutParams| level(model, &cfg, &vehicle, &washout::classical(&vehicle, p, &neutral), &neutral, a.max_travel);
                tuned(a, &what, score::search(&points, &params, eval), "washout_tuned.toml", "washout")?
            } else {
                params
            };
            (
                washout::classical(&vehicle, &params, &neutral),
                "classical washout".to_string(),
                "none".to_string(),
                serde_json::json!({"washout": params}),
            )
        }
        Algorithm::Mpc => {
            let mp = if a.tune {
                let points = tuning::sample(&mpc_params, &tuning::MPC_SPACE, a.tune_points, TUNE_SEED).map_err(|e| e.to_string())?;
                let eval = |p: &MpcParams| level(model, &cfg, &vehicle, &mpc::cue(&vehicle, p, &neutral).poses, &neutral, a.max_travel);
                tuned(a, &what, score::search(&points, &mpc_params, eval), "mpc_tuned.toml", "MPC")?
            } else {
                mpc_params
            };
            let run = mpc::cue(&vehicle, &mp, &neutral);
            println!("regler cue: linear MPC, horizon {} × {} s, {}", mp.horizon, mp.step, solve_summary(&run.solve_times));
            let h = mp.horizon as f64 * mp.step;
            (run.poses, format!("linear MPC (horizon {h:.1} s)"), mp.preview.describe(h), serde_json::json!({"mpc": mp}))
        }
        Algorithm::JointMpc => {
            let jp = if a.tune {
                let points =
                    tuning::sample(&joint_params, &tuning::JOINT_MPC_SPACE, a.tune_points, TUNE_SEED).map_err(|e| e.to_string())?;
                let eval = |p: &JointMpcParams| {
                    level_joints(model, &cfg, &vehicle, &joint_mpc::cue(model, &vehicle, p, &q0).q, &neutral, a.max_travel)
                };
                tuned(a, &what, score::search(&points, &joint_params, eval), "joint_mpc_tuned.toml", "joint-space MPC")?
            } else {
                joint_params
            };
            let run = joint_mpc::cue(model, &vehicle, &jp, &q0);
            let h = joint_mpc::schedule(&jp, dt).iter().sum::<f64>();
            println!(
                "regler cue: joint-space MPC, horizon {h:.2} s in {} nodes, {}; {} failed (the previous plan ran)",
                joint_mpc::schedule(&jp, dt).len(),
                solve_summary(&run.solve_times),
                run.failures
            );
            joints = Some(run.q);
            (run.poses, format!("joint-space MPC (horizon {h:.1} s)"), jp.preview.describe(h), serde_json::json!({"joint_mpc": jp}))
        }
    };
    let spec = through_controller(&cfg, &vehicle, &poses, &q0, a.lag);
    println!(
        "regler cue: {what} ({:.1} s) through the {algorithm} into {} on {}, task {}",
        vehicle.duration(),
        a.out.display(),
        model.name,
        cfg.task.name()
    );
    let mut options = used.clone();
    options["vehicle"] = serde_json::json!(what);
    let files = output::RunFiles { digits: output::Digits::Fixed, options };
    let plant = spec.plant;
    let r = match &joints {
        Some(q) => crate::simulate::run_with_and_write(model, &spec, &a.out, "cabin", &files, || {
            regler::sim::follow_joints(model, &cfg, q, plant)
        })?,
        None => crate::simulate::run_and_write(model, &spec, &a.out, "cabin", &files)?,
    };
    // The cabin's actual motion (the plant's poses, not the desired ones), scored.
    let actual: Vec<Pose> = r.samples.iter().map(|s| s.actual).collect();
    let (v, cabin) = score::along_path(&vehicle, &actual);
    let n = v.len();
    let (oto, canals) = (Otoliths::default(), Canals::default());
    let sc = score::score(&v, &cabin, &oto, &canals);
    // The anchors: a cabin that never moves (its combined figure is 1 by construction), and
    // the best-possible bound on this arm.
    let still = score::score(&v, &cabin_motion(&vec![neutral; n], dt), &oto, &canals);
    let bound = if a.bound {
        let t0 = std::time::Instant::now();
        let b = regler::cueing::bound::bound(model, &vehicle, &joint_params, &q0, a.bound_iterations);
        let run = regler::sim::follow_joints(model, &cfg, &b.q, plant).map_err(|e| format!("the bound: {e}"))?;
        let actual: Vec<Pose> = run.samples.iter().map(|s| s.actual).collect();
        let (bv, bc) = score::along_path(&vehicle, &actual);
        let bs = score::score(&bv, &bc, &oto, &canals);
        println!(
            "regler cue: the bound: {} iterations in {:.1} s, combined {:.3} as an ideal plant follows it (from the joint-space MPC's {:.3}), {:.3} on this run's plant; {} limit-contact cycles",
            b.scores.len() - 1,
            t0.elapsed().as_secs_f64(),
            b.scores.last().copied().unwrap_or(f64::NAN),
            b.scores[0],
            bs.combined,
            run.summary.contact_cycles
        );
        // The bound's joints and perceived motion, for the files and pictures.
        let q_csv = bound_joints_csv(model, &b.q, dt);
        crate::experiments::write(&a.out.join("bound_joints.csv"), &q_csv)?;
        Some((bs, score::perceived(&bv, &bc, &oto, &canals)))
    } else {
        None
    };
    let (bound, bound_perceived) = match bound {
        Some((s, p)) => (Some(s), Some(p)),
        None => (None, None),
    };
    let main = main_channel(&sc);
    let mut table = String::from(
        "| cabin | sees the future | combined (still = 1, perfect = 0) | main channel | its error / still's | correlation | delay (s) | false cues (s) | missed cues (s) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut rows = vec![("still (never moves)".to_string(), "—".to_string(), &still), (algorithm.clone(), preview.clone(), &sc)];
    if let Some(b) = &bound {
        rows.push(("bound (offline optimum on this arm)".into(), "all of it".into(), b));
    }
    for (who, pre, s) in rows {
        let c = s.channel(main).expect("channel");
        let _ = writeln!(
            table,
            "| {who} | {pre} | {:.3} | {main} | {:.3} | {} | {} | {:.2} | {:.2} |",
            s.combined,
            c.relative,
            finite(c.correlation, 3),
            delay(c.delay_s),
            c.false_cue_s,
            c.missed_cue_s
        );
    }
    table.push_str(
        "\n| channel | active | vehicle RMS | error RMS | error / still's | error max | correlation | delay (s) | false cues (s) | missed cues (s) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in &sc.channels {
        let _ = writeln!(
            table,
            "| {} | {} | {:.3} | {:.3} | {} | {:.3} | {} | {} | {:.2} | {:.2} |",
            c.name,
            if c.active { "yes" } else { "no" },
            c.rms_vehicle,
            c.rms_error,
            finite(c.relative, 3),
            c.max_error,
            finite(c.correlation, 3),
            delay(c.delay_s),
            c.false_cue_s,
            c.missed_cue_s
        );
    }
    let s = &r.summary;
    let envelope = envelope_use(&actual[..n], &neutral, model);
    let _ = writeln!(
        table,
        "\nCombined {:.3}: the active channels' perceived RMS error plus the silent channels' perceived motion above threshold, over a still cabin's error (each channel in units of its threshold). Limit contacts {} cycles; cabin within {:.3} m of the desired after 1 s; envelope used by the cabin's actual path: {envelope}.",
        sc.combined,
        s.contact_cycles,
        s.max_pos_error_after_1s
    );
    print!("{table}");
    crate::experiments::write(&a.out.join("cue.md"), &format!("# Motion cueing: {what}, {algorithm}\n\nf in m/s², w in rad/s, perceived through the vestibular models (canals of Telban & Cardullo 2005, otoliths of Young & Meiry 1968), as deviations from rest.\n\n{table}"))?;
    let mut json = serde_json::json!({"vehicle": what, "algorithm": algorithm, "preview": preview, "score": sc, "still_cabin": still, "limit_contact_cycles": s.contact_cycles, "envelope_use": envelope});
    if let Some(b) = &bound {
        json["bound"] = serde_json::json!(b);
    }
    for (k, v) in used.as_object().into_iter().flatten() {
        json[k] = v.clone();
    }
    crate::experiments::write(&a.out.join("cue.json"), &(serde_json::to_string_pretty(&json).expect("json") + "\n"))?;
    // Pictures: per channel, the vehicle's and the cabin's perceived signals.
    let per = score::perceived(&v, &cabin, &oto, &canals);
    let tt: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let mut pictures = Vec::new();
    for (c, (name, pv, pc)) in per.into_iter().enumerate() {
        let unit = if name.starts_with('f') { "m/s²" } else { "rad/s" };
        let title = format!("{what}: perceived {name} ({unit}), vehicle vs cabin");
        let mut lines = vec![("vehicle".to_string(), pv), ("cabin".to_string(), pc)];
        if let Some(b) = &bound_perceived {
            lines.push(("bound".to_string(), b[c].2[..n.min(b[c].2.len())].to_vec()));
        }
        let base = a.out.join(format!("perceived_{name}"));
        Chart::Series(&title, "t (s)", unit, &tt, &lines).save(&base, (1000, 450))?;
        pictures.push(crate::plot::with_ext(&base, "png"));
    }
    // How much of the arm and the envelope the cabin used.
    let title = format!("{what}: workspace and envelope used (%)");
    let names = ["span of the range used".to_string(), "reach toward the nearer end".to_string()];
    let panels = [("% of the limit".to_string(), use_groups(model, &r.samples[..n.min(r.samples.len())], &actual[..n], &neutral))];
    let base = a.out.join("use");
    Chart::GroupedBars(&title, &names, &panels).save(&base, (1000, 450))?;
    pictures.push(crate::plot::with_ext(&base, "png"));
    println!(
        "wrote {}/cue.md, cue.json, perceived_*.png, use.png{} and the cabin run (cabin.csv, .json, pictures)",
        a.out.display(),
        if a.bound { ", bound_joints.csv" } else { "" }
    );
    Ok(CueOutcome {
        markdown: table,
        combined: sc.combined,
        still: still.combined,
        bound: bound.map(|b| b.combined),
        preview,
        main,
        pictures,
    })
}

/// The bound's joint path as CSV: t_s and one column per joint (deg; m for a prismatic one).
fn bound_joints_csv<const N: usize>(model: &regler::Model<N>, q: &[regler::kinematics::JointsN<N>], dt: f64) -> String {
    use regler::model::JointKind;
    let mut s = String::from("t_s");
    for j in &model.joints {
        let _ = write!(s, ",{}_{}", j.name, if j.kind == JointKind::Prismatic { "m" } else { "deg" });
    }
    s.push('\n');
    for (k, x) in q.iter().enumerate() {
        let _ = write!(s, "{:.4}", k as f64 * dt);
        for (i, j) in model.joints.iter().enumerate() {
            let v = if j.kind == JointKind::Prismatic { x[i] } else { x[i].to_degrees() };
            let _ = write!(s, ",{v:.5}");
        }
        s.push('\n');
    }
    s
}

/// Solve times as "N solves: median … ms, p99 … ms, max … ms".
fn solve_summary(times: &[f64]) -> String {
    let t = crate::quantile::Sorted::new(times.to_vec());
    if t.is_empty() {
        return "no solves".into();
    }
    let at = |q: f64| t.at(q) * 1e3;
    format!("{} solves: median {:.2} ms, p99 {:.2} ms, max {:.2} ms", t.len(), at(0.5), at(0.99), at(1.0))
}

/// The vehicle motion resampled at step `dt` (linear interpolation).
fn resampled(v: &VehicleMotion, dt: f64) -> VehicleMotion {
    if (v.dt - dt).abs() < 1e-12 {
        return v.clone();
    }
    let n = (v.duration() / dt).floor() as usize + 1;
    let at = |s: &[[f64; 3]], t: f64| -> [f64; 3] {
        let x = t / v.dt;
        let k = (x.floor() as usize).min(s.len() - 1);
        let k1 = (k + 1).min(s.len() - 1);
        let u = x - k as f64;
        std::array::from_fn(|i| s[k][i] * (1.0 - u) + s[k1][i] * u)
    };
    VehicleMotion {
        dt,
        acc: (0..n).map(|k| at(&v.acc, k as f64 * dt)).collect(),
        omega: (0..n).map(|k| at(&v.omega, k as f64 * dt)).collect(),
    }
}

/// The active channel the vehicle uses most (its perceived RMS in units of the threshold);
/// f_x where none is active.
pub fn main_channel(s: &score::Score) -> &'static str {
    s.channels
        .iter()
        .filter(|c| c.active)
        .max_by(|a, b| (a.rms_vehicle / a.threshold).total_cmp(&(b.rms_vehicle / b.threshold)))
        .map_or("f_x", |c| c.name)
}

/// A delay, "≥ 1.00" (or "≤ −1.00") where the cross-correlation peaks at the edge of the
/// search: the delay is that or more.
fn delay(d: f64) -> String {
    if d.is_finite() && d.abs() >= score::MAX_DELAY_S - 1e-9 {
        format!("{} {:.2}", if d > 0.0 { "≥" } else { "≤" }, d)
    } else {
        finite(d, 2)
    }
}

/// `x` with `digits` decimals, or a dash where it is not finite.
fn finite(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "—".into()
    }
}

/// How much of the cabin envelope the poses use: largest roll and pitch against their
/// bounds, and the largest travel from the neutral pose.
/// Per joint with a range and for the cabin's roll and pitch (of its tilt limit), in %: the
/// span used (max − min over the range's width) and the reach toward the nearer end (100 %:
/// at the end; for the tilt, of the limit either side of level).
fn use_groups<const N: usize>(
    model: &regler::Model<N>,
    samples: &[regler::sim::Sample<N>],
    poses: &[Pose],
    neutral: &Pose,
) -> Vec<(String, Vec<f64>)> {
    let span = |v: &mut dyn Iterator<Item = f64>| v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
    let mut groups = Vec::new();
    for (i, j) in model.joints.iter().enumerate() {
        let Some((lo, hi)) = j.range else { continue };
        let (mn, mx) = span(&mut samples.iter().map(|s| s.q[i]));
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        groups.push((j.name.clone(), vec![100.0 * (mx - mn) / (hi - lo), 100.0 * ((mx - mid).abs().max((mn - mid).abs())) / half]));
    }
    for (name, i, limit) in [("roll", 3, model.cabin.max_roll), ("pitch", 4, model.cabin.max_pitch)] {
        let (mn, mx) = span(&mut poses.iter().map(|p| p[i] - neutral[i]));
        groups.push((name.to_string(), vec![100.0 * (mx - mn) / (2.0 * limit), 100.0 * mx.abs().max(mn.abs()) / limit]));
    }
    groups
}

fn envelope_use<const N: usize>(poses: &[Pose], neutral: &Pose, model: &regler::Model<N>) -> String {
    let max = |i: usize| poses.iter().map(|p| (p[i] - neutral[i]).abs()).fold(0.0, f64::max);
    let travel = poses.iter().map(|p| (p.fixed_rows::<3>(0) - neutral.fixed_rows::<3>(0)).norm()).fold(0.0, f64::max);
    format!(
        "roll {:.0} %, pitch {:.0} % of ±{:.0}°, travel {:.2} m",
        100.0 * max(3) / model.cabin.max_roll,
        100.0 * max(4) / model.cabin.max_pitch,
        model.cabin.max_roll.to_degrees(),
        travel
    )
}
