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
        expected: &'static str,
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
fn word<T: Copy>(field: &'static str, value: &str, expected: &'static str, table: &[(&str, T)]) -> Result<T, OptionsError> {
    let v = value.trim().replace('_', "-");
    table.iter().find(|(n, _)| *n == v).map(|(_, t)| *t).ok_or_else(|| OptionsError::UnknownValue {
        field,
        value: value.to_string(),
        expected,
    })
}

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
        let (k1, k2) = (self.k1, self.k2);
        word(
            "objective",
            &self.objective,
            "none, omega, omega-nk, omega-prime, yoshikawa, centre",
            &[
                ("none", Objective::None),
                ("omega", Objective::Classic),
                ("omega-nk", Objective::NelsonKhosla { k1 }),
                ("omega-prime", Objective::Modified { k1, k2 }),
                ("yoshikawa", Objective::Yoshikawa),
                ("centre", Objective::Centre),
                ("center", Objective::Centre),
            ],
        )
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
        let unknown = |e: crate::task::ParseError| OptionsError::UnknownValue { field: e.what, value: e.value, expected: e.expected };
        let task = Task::parse(&self.task).map_err(unknown)?;
        let priorities = Priorities::parse(&self.priorities).map_err(unknown)?;
        let cfg = ControllerConfig {
            task,
            mode: word("mode", &self.mode, "paper, nullspace", &[("paper", Mode::Paper), ("nullspace", Mode::NullSpace)])?,
            objective: self.objective()?,
            k,
            k_g: self.kg,
            k_n: self.kn,
            damping: Damping { lambda_max: self.lambda_max, w_threshold: self.w0, sigma_threshold: self.sigma0 },
            ts: self.ts,
            integration: word(
                "integrate_from",
                &self.integrate_from,
                "setpoint, measured",
                &[("setpoint", Integration::Setpoint), ("measured", Integration::Measured)],
            )?,
            solver: word("solver", &self.solver, "sns, paper", &[("sns", Solver::Sns), ("paper", Solver::Paper)])?,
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
        match word("plant", &self.plant, "ideal, lag", &[("ideal", false), ("lag", true)])? {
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
            loop_kind: word("loop", &self.loop_kind, "closed, open", &[("closed", LoopKind::Closed), ("open", LoopKind::Open)])?,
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
