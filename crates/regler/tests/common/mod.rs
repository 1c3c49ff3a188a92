//! Checks shared by the integration tests.

use regler::limits::JointLimits;
use regler::model::Model;
use regler::sim::SimResult;

/// Every set-point of a run inside the model's ranges, velocity and acceleration limits
/// (cycle `ts` s), from the run's start at rest.
pub fn assert_limits<const N: usize>(model: &Model<N>, r: &SimResult<N>, ts: f64) {
    let l = JointLimits::of(model);
    let mut q_prev = r.start;
    let mut v_prev = nalgebra::SVector::<f64, N>::zeros();
    for s in &r.samples {
        let v = (s.q_cmd - q_prev) / ts;
        for i in 0..N {
            assert!(s.q_cmd[i] >= l.q_min[i] && s.q_cmd[i] <= l.q_max[i], "t {} joint {i} outside its range", s.t);
            assert!(v[i].abs() <= l.v_max[i] * (1.0 + 1e-9), "t {} joint {i} too fast", s.t);
            assert!(((v[i] - v_prev[i]) / ts).abs() <= l.a_max[i] * (1.0 + 1e-6) + 1e-9, "t {} joint {i} accelerates too hard", s.t);
        }
        v_prev = v;
        q_prev = s.q_cmd;
    }
}
