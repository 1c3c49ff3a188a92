//! The options several commands share (the controller's, the model file) and the parsing of
//! angles and trajectories given on the command line.

use clap::{Args, ValueEnum};
use regler::controller::ControllerConfig;
use regler::kinematics::Joints;
use regler::options::ControlOptions;
use regler::trajectory::Trajectory;
use regler::Model;
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ObjectiveArg {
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
pub(crate) enum ModeArg {
    /// Gradient added unprojected (the paper's mode).
    Paper,
    /// Gradient projected into the task's null space.
    Nullspace,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum IntegrationArg {
    /// q_next = last set-point + Ts·q̇ (e and J at the measured q): rejects servo offsets.
    Setpoint,
    /// q_next = measured q + Ts·q̇ (the paper's literal form).
    Measured,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum PlantArg {
    /// Measured = commanded.
    Ideal,
    /// First-order lag behind a dead time (see --tau, --dead-cycles).
    Lag,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum LoopArg {
    /// Feed back the measured joints (Regelung).
    Closed,
    /// Integrate own commands, ignore the robot (Steuerung).
    Open,
}

/// The controller's defaults (one table: [`regler::controller::ControllerConfig::default`]).
fn defaults() -> regler::controller::ControllerConfig {
    regler::controller::ControllerConfig::default()
}

/// Options shared by every command that runs the controller.
#[derive(Args, Clone)]
pub(crate) struct ControlArgs {
    /// Robot model file: TOML, or URDF (with its side file: the same name ending in .regler.toml); default: the embedded KUKA KR 500.
    #[arg(long)]
    pub(crate) model: Option<PathBuf>,
    /// Objective climbed by the gradient term.
    #[arg(long, value_enum, default_value = "omega-prime")]
    pub(crate) objective: ObjectiveArg,
    /// How the gradient enters.
    #[arg(long, value_enum, default_value = "paper")]
    pub(crate) mode: ModeArg,
    /// Task: 5d (x,y,z,r,p), 6d, position, level, or a list like x,y,z,r.
    #[arg(long, default_value = "5d")]
    pub(crate) task: String,
    /// Task feedback gain K (1/s); needs 0 < K·Ts < 2. Default 50; 20 for `serve`, `demo`
    /// and `loops`, whose plants lag.
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) k: Option<f64>,
    /// Gradient gain k_g (paper mode).
    #[arg(long, allow_negative_numbers = true, default_value_t = defaults().k_g)]
    pub(crate) kg: f64,
    /// Gradient gain k_n (null-space mode).
    #[arg(long, allow_negative_numbers = true, default_value_t = defaults().k_n)]
    pub(crate) kn: f64,
    /// Joint-limit sharpness k1 of ω′ and ω_NK.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K1)]
    pub(crate) k1: f64,
    /// Singularity sharpness k2 of ω′.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K2)]
    pub(crate) k2: f64,
    /// Largest damping λ of the least-squares inverse.
    #[arg(long, allow_negative_numbers = true, default_value_t = defaults().damping.lambda_max)]
    pub(crate) lambda_max: f64,
    /// √det(J·Jᵀ) below which damping starts (paper solver).
    #[arg(long, allow_negative_numbers = true, default_value_t = defaults().damping.w_threshold)]
    pub(crate) w0: f64,
    /// Smallest singular value of a priority level below which the sns solver damps it.
    #[arg(long, allow_negative_numbers = true, default_value_t = defaults().damping.sigma_threshold)]
    pub(crate) sigma0: f64,
    /// Cycle time (s): 0.004 (KR C4) or 0.012 (KR C2).
    #[arg(long, allow_negative_numbers = true, default_value_t = defaults().ts)]
    pub(crate) ts: f64,
    /// What the step is added to.
    #[arg(long, value_enum, default_value = "setpoint")]
    pub(crate) integrate_from: IntegrationArg,
    /// Solver: sns (task priorities with the joint bounds inside the solve) or paper (the
    /// paper's unconstrained step, then clamped, under a tilt guard that hands a cycle to the
    /// sns step or brakes where the cabin would reach its ±roll/pitch bound).
    #[arg(long, value_enum, default_value = "sns")]
    pub(crate) solver: SolverArg,
    /// Priority levels of the task rows for the sns solver, highest first: levels separated by
    /// `;`, components by `,`.
    #[arg(long, default_value = "r,p;x,y,z;h")]
    pub(crate) priorities: String,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum SolverArg {
    /// Orientation, then position, then heading, each within the joint bounds (SNS).
    Sns,
    /// The paper's: unconstrained step, then the limit shaper.
    Paper,
}

/// The 6-joint model of a command that runs only such arms (all but `simulate`, `reach`,
/// `view`, `paper`, `amplitude` and `sweep`).
pub(crate) fn load_model(path: &Option<PathBuf>) -> Result<Model, String> {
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
    pub(crate) fn config(&self) -> Result<ControllerConfig, String> {
        self.config_with_default_k(regler::controller::DEFAULT_K)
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
pub(crate) fn merged(parts: &[serde_json::Result<serde_json::Value>]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for p in parts {
        if let Ok(serde_json::Value::Object(m)) = p {
            out.extend(m.clone());
        }
    }
    serde_json::Value::Object(out)
}

/// The word a flag's value stands for (the option's value).
pub(crate) fn word(v: &Option<clap::builder::PossibleValue>) -> String {
    v.as_ref().map(|p| p.get_name().to_string()).unwrap_or_default()
}

/// An options error as the command line says it: the field as its flag (`--lambda-max`).
pub(crate) fn flag_message(e: &regler::options::OptionsError) -> String {
    let text = e.to_string();
    match e.field() {
        Some(f) => format!("--{}{}", f.replace('_', "-"), &text[f.len()..]),
        None => text,
    }
}

/// Six comma-separated joint angles in degrees given with option `flag`, as radians.
pub(crate) fn parse_angles(flag: &str, s: &str) -> Result<Joints, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == 6 && v.iter().all(|x| x.is_finite()) => Ok(Joints::from_iterator(v.into_iter().map(f64::to_radians))),
        _ => Err(format!("{flag} `{s}`: expected six comma-separated finite angles in degrees, e.g. 0,-60,60,0,0,0")),
    }
}

/// A trajectory given on the command line (errors name the value; callers name the flag).
pub(crate) fn parse_trajectory(s: &str) -> Result<Trajectory, String> {
    Trajectory::parse(s).map_err(|e| e.to_string())
}

/// `v` with `prec` decimals, or "—" where there was nothing to measure (NaN).
pub(crate) fn or_dash(v: f64, prec: usize) -> String {
    if v.is_nan() {
        "—".to_string()
    } else {
        format!("{v:.prec$}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Only {
        #[command(flatten)]
        control: ControlArgs,
    }

    #[test]
    fn no_flag_is_the_core_s_default_and_its_options_default() {
        // One table of defaults: the flags unset give the core's ControllerConfig::default and
        // the options' default, field by field.
        let a = Only::try_parse_from(["regler"]).unwrap().control;
        assert_eq!(a.config().unwrap(), ControllerConfig::default());
        assert_eq!(a.options(), ControlOptions::default());
        let lag = a.config_with_default_k(regler::controller::DEFAULT_K_LAGGING).unwrap();
        assert_eq!(lag, ControllerConfig { k: regler::controller::DEFAULT_K_LAGGING, ..Default::default() });
    }
}
