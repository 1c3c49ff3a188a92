//! Run options by name: what the command line's flags and the Python package's keyword
//! arguments mean, in one place, so that both build the same [`ControllerConfig`] and
//! [`SimSpec`] from the same words (the Python controller's set-points equal the CLI's bit for
//! bit because both go through [`ControlOptions::config`]).
//!
//! Names and defaults are the CLI's (`regler simulate --help`): `kg` is k_g, `w0` is w_0,
//! `sigma0` is σ₀. Units: s, 1/s, rad, m. Both structs deserialise with serde from any format
//! (TOML, JSON, a Python dict), every field optional, unknown fields refused by name.

use crate::controller::{ControllerConfig, Damping, Integration, Mode, Solver, DEFAULT_K1, DEFAULT_K2};
use crate::objective::Objective;
use crate::sim::{LoopKind, PlantKind, SimSpec};
use crate::task::{Priorities, Task};
use crate::trajectory::Trajectory;
use serde::{Deserialize, Serialize};

/// An option that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OptionsError {
    /// A word option with a value it does not know.
    #[error("{field}: `{value}` is not one of {expected}")]
    UnknownValue {
        /// Option name.
        field: &'static str,
        /// What was given.
        value: String,
        /// The values it takes.
        expected: String,
    },
    /// A number that must be finite is not.
    #[error("{field} must be a finite number, got {value}")]
    NotFinite {
        /// Option name.
        field: &'static str,
        /// What was given.
        value: f64,
    },
    /// A number that must be finite and ≥ 0 is not.
    #[error("{field} must be a finite number ≥ 0, got {value}")]
    Negative {
        /// Option name.
        field: &'static str,
        /// What was given.
        value: f64,
    },
    /// The numbers make no valid controller.
    #[error("controller configuration: {0}")]
    Config(#[from] crate::controller::ConfigError),
    /// The trajectory cannot be used.
    #[error(transparent)]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
}

impl OptionsError {
    /// The option the error is about, if it is about one (its message starts with the name).
    pub fn field(&self) -> Option<&'static str> {
        match self {
            OptionsError::UnknownValue { field, .. } | OptionsError::NotFinite { field, .. } | OptionsError::Negative { field, .. } => {
                Some(field)
            }
            _ => None,
        }
    }
}

/// Controller options (the CLI's shared flags).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlOptions {
    /// Objective: none, omega, omega-nk, omega-prime, yoshikawa, centre (`_` for `-` too).
    pub objective: String,
    /// How the gradient enters: paper or nullspace.
    pub mode: String,
    /// Task: 5d, 6d, position, level, or components like x,y,z,r.
    pub task: String,
    /// Task feedback gain K (1/s); `None`: the command's default (50, or 20 with a lagging plant).
    pub k: Option<f64>,
    /// Gradient gain k_g (paper mode).
    pub kg: f64,
    /// Gradient gain k_n (null-space mode).
    pub kn: f64,
    /// Joint-limit sharpness k1 of ω′ and ω_NK.
    pub k1: f64,
    /// Singularity sharpness k2 of ω′.
    pub k2: f64,
    /// Largest damping λ_max of the least-squares inverse.
    pub lambda_max: f64,
    /// √det(J·Jᵀ) below which the paper solver damps.
    pub w0: f64,
    /// Smallest singular value of a level below which the SNS solver damps.
    pub sigma0: f64,
    /// Cycle time Ts (s).
    pub ts: f64,
    /// What the step is added to: setpoint or measured.
    pub integrate_from: String,
    /// Solver: sns or paper.
    pub solver: String,
    /// SNS priority levels, highest first (`;` between levels, `,` between components).
    pub priorities: String,
}

impl Default for ControlOptions {
    /// [`ControllerConfig::default`]'s values, by name.
    fn default() -> Self {
        let c = ControllerConfig::default();
        ControlOptions {
            objective: "omega-prime".into(),
            mode: "paper".into(),
            task: "5d".into(),
            k: None,
            kg: c.k_g,
            kn: c.k_n,
            k1: DEFAULT_K1,
            k2: DEFAULT_K2,
            lambda_max: c.damping.lambda_max,
            w0: c.damping.w_threshold,
            sigma0: c.damping.sigma_threshold,
            ts: c.ts,
            integrate_from: "setpoint".into(),
            solver: "sns".into(),
            priorities: "r,p;x,y,z;h".into(),
        }
    }
}

/// `value` with `_` read as `-`, matched against `(name, result)` pairs.
fn word<T: Copy>(field: &'static str, value: &str, table: &[Named<T>]) -> Result<T, OptionsError> {
    let v = value.trim().replace('_', "-");
    table.iter().find(|n| n.word == v || n.alias == Some(v.as_str())).map(|n| n.value).ok_or_else(|| OptionsError::UnknownValue {
        field,
        value: value.to_string(),
        expected: table.iter().map(|n| n.word).collect::<Vec<_>>().join(", "),
    })
}

/// One value a word option takes: the word (`_` may stand for `-`), another spelling it
/// accepts, what it means (the CLI's help for it) and what it is. Each option's table below is
/// the one list of its values: the CLI's flags, these options, the Python package and the
/// `--config` files all read it.
#[derive(Clone, Copy, Debug)]
pub struct Named<T: 'static> {
    /// The word.
    pub word: &'static str,
    /// Another spelling, if any.
    pub alias: Option<&'static str>,
    /// What it means.
    pub help: &'static str,
    /// What it is.
    pub value: T,
}

const fn named<T>(word: &'static str, help: &'static str, value: T) -> Named<T> {
    Named { word, alias: None, help, value }
}

/// The objective a word names, given the options' k1 and k2.
pub type ObjectiveOf = fn(f64, f64) -> Objective;

/// `objective`.
pub const OBJECTIVES: &[Named<ObjectiveOf>] = &[
    named("none", "No objective", |_, _| Objective::None),
    named("omega", "ω (eq. 11) = P·√det(J·Jᵀ)", |_, _| Objective::Classic),
    named("omega-nk", "ω_NK (eq. 8) = (1 − e^(−k1·P))·√det(J·Jᵀ)", |k1, _| Objective::NelsonKhosla { k1 }),
    named("omega-prime", "ω′ (eq. 9) = (1 − e^(−k1·P))·(1 − e^(−k2·det(J·Jᵀ)))", |k1, k2| Objective::Modified { k1, k2 }),
    named("yoshikawa", "ω2 (eq. 5) = √det(J·Jᵀ)", |_, _| Objective::Yoshikawa),
    Named { word: "centre", alias: Some("center"), help: "ω1 (eq. 4): distance from the range centres", value: |_, _| Objective::Centre },
];

/// `mode`.
pub const MODES: &[Named<Mode>] = &[
    named("paper", "Gradient added unprojected (the paper's mode)", Mode::Paper),
    named("nullspace", "Gradient projected into the task's null space", Mode::NullSpace),
];

/// `integrate_from`.
pub const INTEGRATIONS: &[Named<Integration>] = &[
    named("setpoint", "q_next = last set-point + Ts·q̇ (e and J at the measured q): rejects servo offsets", Integration::Setpoint),
    named("measured", "q_next = measured q + Ts·q̇ (the paper's literal form)", Integration::Measured),
];

/// `solver`.
pub const SOLVERS: &[Named<Solver>] = &[
    named("sns", "Orientation, then position, then heading, each within the joint bounds (SNS)", Solver::Sns),
    named("paper", "The paper's: unconstrained step, then the limit shaper", Solver::Paper),
];

/// `plant` (true: the lagging plant).
pub const PLANTS: &[Named<bool>] =
    &[named("ideal", "Measured = commanded", false), named("lag", "First-order lag behind a dead time (see --tau, --dead-cycles)", true)];

/// `loop`.
pub const LOOPS: &[Named<LoopKind>] = &[
    named("closed", "Feed back the measured joints (Regelung)", LoopKind::Closed),
    named("open", "Integrate own commands, ignore the robot (Steuerung)", LoopKind::Open),
];

fn finite(field: &'static str, value: f64) -> Result<f64, OptionsError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(OptionsError::NotFinite { field, value })
    }
}

impl ControlOptions {
    /// The objective these options name (with their k1, k2).
    pub fn objective(&self) -> Result<Objective, OptionsError> {
        Ok(word("objective", &self.objective, OBJECTIVES)?(self.k1, self.k2))
    }

    /// The controller configuration, K defaulting to `default_k` (1/s); validated.
    pub fn config(&self, default_k: f64) -> Result<ControllerConfig, OptionsError> {
        let k = self.k.unwrap_or(default_k);
        for (n, v) in [
            ("k", k),
            ("kg", self.kg),
            ("kn", self.kn),
            ("k1", self.k1),
            ("k2", self.k2),
            ("lambda_max", self.lambda_max),
            ("w0", self.w0),
            ("sigma0", self.sigma0),
            ("ts", self.ts),
        ] {
            finite(n, v)?;
        }
        let unknown =
            |e: crate::task::ParseError| OptionsError::UnknownValue { field: e.what, value: e.value, expected: e.expected.to_string() };
        let task = Task::parse(&self.task).map_err(unknown)?;
        let priorities = Priorities::parse(&self.priorities).map_err(unknown)?;
        let cfg = ControllerConfig {
            task,
            mode: word("mode", &self.mode, MODES)?,
            objective: self.objective()?,
            k,
            k_g: self.kg,
            k_n: self.kn,
            damping: Damping { lambda_max: self.lambda_max, w_threshold: self.w0, sigma_threshold: self.sigma0 },
            ts: self.ts,
            integration: word("integrate_from", &self.integrate_from, INTEGRATIONS)?,
            solver: word("solver", &self.solver, SOLVERS)?,
            priorities,
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Simulation options (the flags of `regler simulate` besides the controller's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimOptions {
    /// Trajectory: eq10, eq12, centre, sin:AXIS:AMPLITUDE:FREQ_HZ, or a CSV file path.
    pub trajectory: String,
    /// Duration (s).
    pub duration: f64,
    /// Plant: ideal or lag.
    pub plant: String,
    /// Lag plant: servo time constant (s).
    pub tau: f64,
    /// Lag plant: dead time in cycles.
    pub dead_cycles: usize,
    /// Loop: closed or open.
    #[serde(rename = "loop")]
    pub loop_kind: String,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            trajectory: "eq12".into(),
            duration: 20.0,
            plant: "ideal".into(),
            tau: 0.012,
            dead_cycles: 3,
            loop_kind: "closed".into(),
        }
    }
}

impl SimOptions {
    /// The plant these options name.
    pub fn plant<const N: usize>(&self) -> Result<PlantKind<N>, OptionsError> {
        match word("plant", &self.plant, PLANTS)? {
            false => Ok(PlantKind::Ideal),
            true => {
                if !(self.tau.is_finite() && self.tau >= 0.0) {
                    return Err(OptionsError::Negative { field: "tau", value: self.tau });
                }
                Ok(PlantKind::Lag { tau: self.tau, dead_cycles: self.dead_cycles, disturbance: [0.0; N], disturbance_start: 0.0 })
            }
        }
    }

    /// The simulation of `controller` these options describe (start by IK).
    pub fn spec<const N: usize>(&self, controller: ControllerConfig) -> Result<SimSpec<N>, OptionsError> {
        let trajectory = Trajectory::parse(&self.trajectory)?;
        Ok(SimSpec {
            controller,
            trajectory,
            plant: self.plant()?,
            loop_kind: word("loop", &self.loop_kind, LOOPS)?,
            duration: finite("duration", self.duration)?,
            start: None,
            plant_model: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_controller_defaults() {
        let cfg = ControlOptions::default().config(50.0).unwrap();
        assert_eq!(cfg, ControllerConfig::default());
    }

    #[test]
    fn words_take_underscores_and_name_the_field_when_wrong() {
        let o = ControlOptions { objective: "omega_nk".into(), k1: 7.0, ..Default::default() };
        assert_eq!(o.objective().unwrap(), Objective::NelsonKhosla { k1: 7.0 });
        let e = ControlOptions { solver: "fast".into(), ..Default::default() }.config(50.0).unwrap_err();
        assert_eq!(e.to_string(), "solver: `fast` is not one of sns, paper");
        let e = ControlOptions { kg: f64::NAN, ..Default::default() }.config(50.0).unwrap_err();
        assert!(e.to_string().starts_with("kg must be a finite number"), "{e}");
    }

    #[test]
    fn unknown_fields_are_refused_by_name() {
        let e = serde_json::from_str::<ControlOptions>(r#"{"kk": 3}"#).unwrap_err().to_string();
        assert!(e.contains("unknown field `kk`"), "{e}");
        let o: ControlOptions = toml::from_str("k = 20\nobjective = \"none\"").unwrap();
        assert_eq!(o.config(50.0).unwrap().k, 20.0);
    }

    #[test]
    fn sim_options_build_the_cli_defaults() {
        let s = SimOptions::default().spec::<6>(ControllerConfig::default()).unwrap();
        assert_eq!(s.duration, 20.0);
        assert_eq!(s.trajectory, Trajectory::eq12());
        assert_eq!(s.plant, PlantKind::Ideal);
        let e = SimOptions { trajectory: "eq99".into(), ..Default::default() }.spec::<6>(ControllerConfig::default()).unwrap_err();
        assert!(e.to_string().contains("eq99"), "{e}");
    }
}
