//! Closed vs open loop (paper fig. 2 and 3): the same trajectory against imperfect plants,
//! with feedback of the measured joints (Regelung) and without (Steuerung).

use crate::controller::ControllerConfig;
use crate::model::{Model, N_JOINTS};
use crate::sim::{simulate, LoopKind, PlantKind, SimError, SimResult, SimSpec};
use crate::trajectory::Trajectory;

/// One plant of the comparison.
#[derive(Clone, Debug)]
pub struct PlantCase {
    /// Short name used in files.
    pub name: &'static str,
    /// What it models.
    pub description: String,
    /// Servo model.
    pub plant: PlantKind,
    /// True kinematics, if they differ from the controller's model.
    pub plant_model: Option<Model>,
}

/// The standard cases: lag + dead time; the same with a load offset on A2 and A3 from 2 s
/// on; and a forearm 10 mm longer than the controller's model.
pub fn standard_cases(model: &Model) -> Vec<PlantCase> {
    let lag = PlantKind::kuka_like();
    let mut d = [0.0; N_JOINTS];
    d[1] = 0.5f64.to_radians();
    d[2] = -0.3f64.to_radians();
    let disturbed = PlantKind::Lag { tau: 0.012, dead_cycles: 3, disturbance: d, disturbance_start: 2.0 };
    let mut long = model.clone();
    long.joints[4].origin.x += 0.010;
    vec![
        PlantCase { name: "lag", description: "servo lag 12 ms behind 3 cycles dead time".into(), plant: lag, plant_model: None },
        PlantCase {
            name: "disturbed",
            description: "lag + dead time, and from t = 2 s a load offset of +0.5° on A2 and −0.3° on A3".into(),
            plant: disturbed,
            plant_model: None,
        },
        PlantCase {
            name: "long_forearm",
            description: "lag + dead time, and a forearm 10 mm longer than the controller's model".into(),
            plant: lag,
            plant_model: Some(long),
        },
    ]
}

/// Closed- and open-loop result of one case.
#[derive(Clone, Debug)]
pub struct LoopComparison {
    /// The case.
    pub case: PlantCase,
    /// With feedback.
    pub closed: SimResult,
    /// Without.
    pub open: SimResult,
}

/// Run one case both ways.
pub fn compare(
    model: &Model,
    cfg: &ControllerConfig,
    trajectory: &Trajectory,
    duration: f64,
    case: PlantCase,
) -> Result<LoopComparison, SimError> {
    let spec = |loop_kind| SimSpec {
        controller: *cfg,
        trajectory: trajectory.clone(),
        plant: case.plant,
        loop_kind,
        duration,
        start: None,
        plant_model: case.plant_model.clone(),
    };
    let closed = simulate(model, &spec(LoopKind::Closed))?;
    let open = simulate(model, &spec(LoopKind::Open))?;
    Ok(LoopComparison { case, closed, open })
}
