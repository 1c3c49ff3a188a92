//! The options several commands share (the controller's, the model file) and the parsing of
//! angles and trajectories given on the command line.

use clap::builder::{PossibleValue, PossibleValuesParser};
use clap::Args;
use regler::controller::ControllerConfig;
use regler::kinematics::Joints;
use regler::model::AnyModel;
use regler::options::{self, ControlOptions, Named};
use regler::trajectory::Trajectory;
use regler::Model;
use std::path::PathBuf;

/// The values of a word flag, with their help, from the core's table of them.
pub(crate) fn words<T>(table: &'static [Named<T>]) -> PossibleValuesParser {
    PossibleValuesParser::new(table.iter().map(|n| PossibleValue::new(n.word).help(n.help)))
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
    #[arg(long, value_parser = words(options::OBJECTIVES), default_value = "omega-prime")]
    pub(crate) objective: String,
    /// How the gradient enters.
    #[arg(long, value_parser = words(options::MODES), default_value = "paper")]
    pub(crate) mode: String,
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
    #[arg(long, value_parser = words(options::INTEGRATIONS), default_value = "setpoint")]
    pub(crate) integrate_from: String,
    /// Solver: sns (task priorities with the joint bounds inside the solve) or paper (the
    /// paper's unconstrained step, then clamped, under a tilt guard that hands a cycle to the
    /// sns step or brakes where the cabin would reach its ±roll/pitch bound).
    #[arg(long, value_parser = words(options::SOLVERS), default_value = "sns")]
    pub(crate) solver: String,
    /// Priority levels of the task rows for the sns solver, highest first: levels separated by
    /// `;`, components by `,`.
    #[arg(long, default_value = "r,p;x,y,z;h")]
    pub(crate) priorities: String,
}

/// The 6-joint model of a command that runs only such arms (all but `simulate`, `reach`,
/// `view`, `paper`, `amplitude`, `sweep` and `cue`).
pub(crate) fn load_model(path: &Option<PathBuf>) -> Result<Model, String> {
    let any = load_any(path)?;
    match any.six() {
        Some(m) => Ok((**m).clone()),
        None => Err(format!(
            "{}: the model has {} joints; this command runs 6-joint arms so far (`simulate`, `reach`, `view`, `paper`, `amplitude` and `sweep` run 7 and 8)",
            path.as_deref().map_or("<embedded kr500.toml>".to_string(), |p| p.display().to_string()),
            any.joints()
        )),
    }
}

/// The model file `path` as the model of its own joint count, 6, 7 or 8 (None: the embedded
/// KR 500); run it with [`regler::with_model!`].
pub(crate) fn load_any(path: &Option<PathBuf>) -> Result<AnyModel, String> {
    Model::load_any_or_kr500(path.as_deref()).map_err(|e| e.to_string())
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
            objective: self.objective.clone(),
            mode: self.mode.clone(),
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
            integrate_from: self.integrate_from.clone(),
            solver: self.solver.clone(),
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
    fn the_word_flags_take_the_core_s_words_and_each_means_what_the_core_says() {
        use clap::CommandFactory;
        let cmd = Only::command();
        for (flag, table) in [
            ("objective", options::OBJECTIVES.iter().map(|n| n.word).collect::<Vec<_>>()),
            ("mode", options::MODES.iter().map(|n| n.word).collect()),
            ("integrate_from", options::INTEGRATIONS.iter().map(|n| n.word).collect()),
            ("solver", options::SOLVERS.iter().map(|n| n.word).collect()),
        ] {
            let arg = cmd.get_arguments().find(|a| a.get_id() == flag).unwrap();
            let values: Vec<String> = arg.get_possible_values().iter().map(|v| v.get_name().to_string()).collect();
            assert_eq!(values, table, "--{flag}");
        }
        let a = Only::try_parse_from([
            "regler",
            "--objective",
            "omega-nk",
            "--mode",
            "nullspace",
            "--solver",
            "paper",
            "--integrate-from",
            "measured",
        ])
        .unwrap()
        .control;
        let c = a.config().unwrap();
        assert_eq!(c.objective, regler::objective::Objective::NelsonKhosla { k1: regler::controller::DEFAULT_K1 });
        assert_eq!(
            (c.mode, c.solver, c.integration),
            (regler::controller::Mode::NullSpace, regler::controller::Solver::Paper, regler::controller::Integration::Measured)
        );
        let e = Only::try_parse_from(["regler", "--objective", "fast"]).err().unwrap().to_string();
        assert!(e.contains("omega-prime") && e.contains("centre"), "{e}");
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
