//! Parameter sweeps: a grid over numeric controller options, one simulation per cell.

use crate::controller::ControllerConfig;
use crate::model::{Model, N_JOINTS};
use crate::objective::Objective;
use crate::sim::{simulate_until, SimError, SimSpec, Summary};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Names of the numeric options a sweep can vary.
pub const PARAMETERS: [&str; 8] = ["k", "kg", "kn", "k1", "k2", "lambda_max", "w0", "ts"];

/// Why a sweep cannot run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A parameter the sweep does not know.
    #[error("unknown sweep parameter `{0}` (one of {list})", list = PARAMETERS.join(", "))]
    Unknown(String),
    /// k1 or k2 with an objective that has no such constant.
    #[error("{name} has no effect on objective {objective}")]
    NoEffect {
        /// The parameter.
        name: &'static str,
        /// The objective's name.
        objective: &'static str,
    },
    /// A cell's configuration is refused.
    #[error("cell {cell:?}: {source}")]
    Config {
        /// The cell's parameter values.
        cell: Vec<f64>,
        /// Why.
        source: crate::controller::ConfigError,
    },
    /// A cell's simulation did not run.
    #[error("cell {cell:?}: {source}")]
    Sim {
        /// The cell's parameter values.
        cell: Vec<f64>,
        /// Why.
        source: SimError,
    },
}

/// Set option `name` of `cfg` to `value`; k1/k2 apply to the objective that has them.
pub fn set_parameter(cfg: &mut ControllerConfig, name: &str, value: f64) -> Result<(), SweepError> {
    match name {
        "k" => cfg.k = value,
        "kg" => cfg.k_g = value,
        "kn" => cfg.k_n = value,
        "lambda_max" => cfg.damping.lambda_max = value,
        "w0" => cfg.damping.w_threshold = value,
        "ts" => cfg.ts = value,
        "k1" => match &mut cfg.objective {
            Objective::Modified { k1, .. } | Objective::NelsonKhosla { k1 } => *k1 = value,
            o => return Err(SweepError::NoEffect { name: "k1", objective: o.name() }),
        },
        "k2" => match &mut cfg.objective {
            Objective::Modified { k2, .. } => *k2 = value,
            o => return Err(SweepError::NoEffect { name: "k2", objective: o.name() }),
        },
        _ => return Err(SweepError::Unknown(name.to_string())),
    }
    Ok(())
}

/// A grid: parameter names and their values.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// (name, values) per axis of the grid.
    pub axes: Vec<(String, Vec<f64>)>,
}

impl Grid {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.1.len()).product()
    }
    /// True if the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The parameter values of cell `i` (row-major: the last axis varies fastest).
    pub fn cell(&self, mut i: usize) -> Vec<f64> {
        let mut v = vec![0.0; self.axes.len()];
        for (k, (_, vals)) in self.axes.iter().enumerate().rev() {
            v[k] = vals[i % vals.len()];
            i /= vals.len();
        }
        v
    }
    /// The configuration of cell `i`.
    pub fn config(&self, base: &ControllerConfig, i: usize) -> Result<ControllerConfig, SweepError> {
        let mut cfg = *base;
        for ((name, _), v) in self.axes.iter().zip(self.cell(i)) {
            set_parameter(&mut cfg, name, v)?;
        }
        cfg.validate().map_err(|source| SweepError::Config { cell: self.cell(i), source })?;
        Ok(cfg)
    }
}

/// Result of one cell.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SweepCell<const N: usize = N_JOINTS> {
    /// Parameter values, in grid axis order.
    pub values: Vec<f64>,
    /// Summary of its run.
    pub summary: Summary<N>,
}

/// Run every cell of `grid` in parallel on `spec` (whose controller is the base); `progress`
/// is called once per finished cell.
pub fn run<const N: usize>(
    model: &Model<N>,
    spec: &SimSpec<N>,
    grid: &Grid,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepCell<N>>, SweepError> {
    run_until(model, spec, grid, progress, &AtomicBool::new(false))
}

/// [`run`], stopped early when `stop` turns true (Ctrl-C in a front end): the cells finished
/// by then are returned in grid order, the others (not begun, or stopped part-way) left out.
pub fn run_until<const N: usize>(
    model: &Model<N>,
    spec: &SimSpec<N>,
    grid: &Grid,
    progress: &(dyn Fn() + Sync),
    stop: &AtomicBool,
) -> Result<Vec<SweepCell<N>>, SweepError> {
    let cfgs: Vec<ControllerConfig> = (0..grid.len()).map(|i| grid.config(&spec.controller, i)).collect::<Result<_, _>>()?;
    let cells = cfgs
        .par_iter()
        .enumerate()
        .map(|(i, cfg)| {
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            match simulate_until(model, &SimSpec { controller: *cfg, ..spec.clone() }, stop) {
                Ok(r) => {
                    progress();
                    Ok(Some(SweepCell { values: grid.cell(i), summary: r.summary }))
                }
                Err(SimError::Stopped { .. }) => Ok(None),
                Err(source) => Err(SweepError::Sim { cell: grid.cell(i), source }),
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(cells.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_cells_enumerate_row_major() {
        let g = Grid { axes: vec![("k1".into(), vec![1.0, 2.0]), ("kg".into(), vec![0.1, 0.2, 0.3])] };
        assert_eq!(g.len(), 6);
        assert_eq!(g.cell(0), vec![1.0, 0.1]);
        assert_eq!(g.cell(2), vec![1.0, 0.3]);
        assert_eq!(g.cell(4), vec![2.0, 0.2]);
        let c = g.config(&ControllerConfig::default(), 5).unwrap();
        assert_eq!(c.k_g, 0.3);
        assert!(matches!(c.objective, Objective::Modified { k1, .. } if k1 == 2.0));
        let mut cfg = ControllerConfig { objective: Objective::Classic, ..Default::default() };
        assert_eq!(set_parameter(&mut cfg, "k2", 1.0).unwrap_err().to_string(), "k2 has no effect on objective omega");
        assert!(set_parameter(&mut cfg, "speed", 1.0)
            .unwrap_err()
            .to_string()
            .starts_with("unknown sweep parameter `speed` (one of k, kg"));
    }
}
