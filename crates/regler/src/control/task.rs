//! Tasks: which components of the pose x = (x, y, z, r, p, h) the controller follows.
//!
//! A task Jacobian is stored as a 6×6 matrix whose first `m` rows are the selected rows and
//! whose remaining rows are zero, so every task size uses the same fixed-size code.

use crate::euler;
use crate::kinematics::{self, Frames, Jacobian, JointsN};
use crate::model::N_JOINTS;
use nalgebra::{Matrix3, Vector3, Vector6};

/// Pose components, in the order of the pose vector.
pub const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "r", "p", "h"];

/// Which Jacobian the task rows come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JacobianKind {
    /// Rows map q̇ to (ẋ, ẏ, ż, ṙ, ṗ, ḣ): J_A = diag(I, E(φ))·J_geo.
    Analytic,
    /// Rows map q̇ to (v, ω) in the base frame.
    Geometric,
}

/// A task or a priority list that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} `{value}` is not {expected}")]
pub struct ParseError {
    /// What was being read ("task", "priorities").
    pub what: &'static str,
    /// The text given.
    pub value: String,
    /// What is accepted.
    pub expected: &'static str,
}

/// What a task name may be.
pub const TASK_FORMS: &str = "5d, 6d, position, level, or components like x,y,z,r";
/// What a priority list may be.
pub const PRIORITY_FORMS: &str = "levels like r,p;x,y,z (each component once)";

/// A selection of pose components.
///
/// Serialised as its name (`"x,y,z,r,p"`) for the analytic Jacobian, and as
/// `{ components = "x,y,z", jacobian = "geometric" }` otherwise; both forms read back.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "TaskRepr", into = "TaskRepr")]
pub struct Task {
    rows: [usize; 6],
    m: usize,
    /// Which Jacobian the rows are taken from.
    pub kind: JacobianKind,
}

/// The serialised form of a [`Task`].
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
enum TaskRepr {
    Name(String),
    Rows { components: String, jacobian: JacobianKind },
}

impl From<Task> for TaskRepr {
    fn from(t: Task) -> TaskRepr {
        match t.kind {
            JacobianKind::Analytic => TaskRepr::Name(t.name()),
            kind => TaskRepr::Rows { components: t.name(), jacobian: kind },
        }
    }
}

impl TryFrom<TaskRepr> for Task {
    type Error = ParseError;
    fn try_from(r: TaskRepr) -> Result<Task, ParseError> {
        match r {
            TaskRepr::Name(s) => Task::parse(&s),
            TaskRepr::Rows { components, jacobian } => Ok(Task { kind: jacobian, ..Task::parse(&components)? }),
        }
    }
}

impl Task {
    /// A task from a list of pose component indices (0 = x … 5 = h), strictly increasing.
    pub fn from_components(components: &[usize], kind: JacobianKind) -> Result<Task, ParseError> {
        if components.is_empty() || components.windows(2).any(|w| w[0] >= w[1]) || components.iter().any(|&c| c > 5) {
            return Err(ParseError {
                what: "task components",
                value: format!("{components:?}"),
                expected: "a strictly increasing list of pose components 0 (x) … 5 (h)",
            });
        }
        let mut rows = [0; 6];
        rows[..components.len()].copy_from_slice(components);
        Ok(Task { rows, m: components.len(), kind })
    }
    /// Full 6-D pose (analytic Jacobian).
    pub fn full() -> Task {
        Task::from_components(&[0, 1, 2, 3, 4, 5], JacobianKind::Analytic).unwrap()
    }
    /// The paper's 5-D test task: x, y, z, r, p; heading free.
    pub fn five_d() -> Task {
        Task::from_components(&[0, 1, 2, 3, 4], JacobianKind::Analytic).unwrap()
    }
    /// Position only.
    pub fn position() -> Task {
        Task::from_components(&[0, 1, 2], JacobianKind::Analytic).unwrap()
    }
    /// Roll and pitch only (keep the cabin level, position free): the start-pose search.
    pub fn level() -> Task {
        Task::from_components(&[3, 4], JacobianKind::Analytic).unwrap()
    }
    /// Parse a name: `6d`, `5d`, `position`, `level`, or a list such as `x,y,z,r`.
    pub fn parse(s: &str) -> Result<Task, ParseError> {
        let err = || ParseError { what: "task", value: s.to_string(), expected: TASK_FORMS };
        match s {
            "6d" | "full" => Ok(Task::full()),
            "5d" => Ok(Task::five_d()),
            "position" | "xyz" => Ok(Task::position()),
            "level" | "rp" => Ok(Task::level()),
            _ => {
                let mut c: Vec<usize> = Vec::new();
                for part in s.split(',') {
                    c.push(AXIS_NAMES.iter().position(|n| *n == part.trim()).ok_or_else(err)?);
                }
                c.sort_unstable();
                Task::from_components(&c, JacobianKind::Analytic).map_err(|_| err())
            }
        }
    }
    /// Number of task rows m.
    pub fn dim(&self) -> usize {
        self.m
    }
    /// Selected pose components.
    pub fn components(&self) -> &[usize] {
        &self.rows[..self.m]
    }
    /// The components as a bit mask (bit c = component c).
    pub fn select_mask(&self) -> u8 {
        self.components().iter().fold(0u8, |m, &c| m | (1 << c))
    }
    /// Compact selected entries of a 6-vector into the first m entries (rest zero).
    pub fn select(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let mut out = Vector6::zeros();
        for (r, &c) in self.components().iter().enumerate() {
            out[r] = v[c];
        }
        out
    }
    /// Task error e = x_d − x for the selected components, angles wrapped to (−π, π].
    pub fn error(&self, desired: &Vector6<f64>, actual: &Vector6<f64>) -> Vector6<f64> {
        let mut e = Vector6::zeros();
        for (r, &c) in self.components().iter().enumerate() {
            let d = desired[c] - actual[c];
            e[r] = if c >= 3 { euler::wrap(d) } else { d };
        }
        e
    }
    /// Position error |p_d − p| over the task's position rows (m) and the largest angle error
    /// over its angle rows (rad), from a task error `e` of [`Task::error`].
    pub fn error_norms(&self, e: &Vector6<f64>) -> (f64, f64) {
        let mut pos2 = 0.0;
        let mut ang: f64 = 0.0;
        for (r, &c) in self.components().iter().enumerate() {
            if c < 3 {
                pos2 += e[r] * e[r];
            } else {
                ang = ang.max(e[r].abs());
            }
        }
        (pos2.sqrt(), ang)
    }
    /// Name such as "x,y,z,r,p".
    pub fn name(&self) -> String {
        self.components().iter().map(|&c| AXIS_NAMES[c]).collect::<Vec<_>>().join(",")
    }
}

/// Priority levels of the task rows for the constrained solver: each level a set of pose
/// components (bit c = component c), highest priority first. Components the task does not
/// follow are dropped; task components in no level form a last level of their own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Priorities {
    masks: [u8; 6],
    n: usize,
}

impl Default for Priorities {
    /// The cabin hierarchy: (1) orientation r, p; (2) position x, y, z; (3) heading h.
    fn default() -> Self {
        Priorities::parse("r,p;x,y,z;h").expect("valid default")
    }
}

impl From<Priorities> for String {
    fn from(p: Priorities) -> String {
        p.name()
    }
}

impl TryFrom<String> for Priorities {
    type Error = ParseError;
    fn try_from(s: String) -> Result<Priorities, ParseError> {
        Priorities::parse(&s)
    }
}

impl Priorities {
    /// Parse levels separated by `;`, components by `,` (e.g. `r,p;x,y,z`); each component at
    /// most once.
    pub fn parse(s: &str) -> Result<Priorities, ParseError> {
        let err = || ParseError { what: "priorities", value: s.to_string(), expected: PRIORITY_FORMS };
        let mut p = Priorities { masks: [0; 6], n: 0 };
        let mut seen = 0u8;
        for level in s.split(';').map(str::trim).filter(|l| !l.is_empty()) {
            let mut mask = 0u8;
            for part in level.split(',') {
                let c = AXIS_NAMES.iter().position(|n| *n == part.trim()).ok_or_else(err)?;
                if seen & (1 << c) != 0 {
                    return Err(err());
                }
                seen |= 1 << c;
                mask |= 1 << c;
            }
            p.masks[p.n] = mask;
            p.n += 1;
        }
        if p.n > 0 {
            Ok(p)
        } else {
            Err(err())
        }
    }
    /// Name such as `r,p;x,y,z;h`.
    pub fn name(&self) -> String {
        self.masks[..self.n]
            .iter()
            .map(|m| (0..6).filter(|c| m & (1 << c) != 0).map(|c| AXIS_NAMES[c]).collect::<Vec<_>>().join(","))
            .collect::<Vec<_>>()
            .join(";")
    }
    /// The levels for `task` as component masks (at most 6; unlisted task components last).
    pub fn levels(&self, task: &Task) -> ([u8; 6], usize) {
        let tmask = task.components().iter().fold(0u8, |m, &c| m | (1 << c));
        let mut out = [0u8; 6];
        let mut n = 0;
        let mut covered = 0u8;
        for &m in &self.masks[..self.n] {
            let l = m & tmask;
            covered |= m;
            if l != 0 {
                out[n] = l;
                n += 1;
            }
        }
        let rest = tmask & !covered;
        if rest != 0 && n < 6 {
            out[n] = rest;
            n += 1;
        }
        (out, n)
    }
}

/// The task Jacobian (first m rows used) and its exact partial derivatives ∂J/∂q_k.
#[derive(Clone, Copy, Debug)]
pub struct TaskJacobian<const N: usize = N_JOINTS> {
    /// Task Jacobian.
    pub j: Jacobian<N>,
    /// `d[k] = ∂J/∂q_k`.
    pub d: [Jacobian<N>; N],
}

/// Full 6×6 Jacobian of the given kind (rows x, y, z, r, p, h or v, ω).
pub fn full_jacobian<const N: usize>(f: &Frames<N>, kind: JacobianKind) -> Jacobian<N> {
    let mut j = kinematics::geometric_jacobian(f);
    if kind == JacobianKind::Analytic {
        let (e, _, _) = euler::rate_map(&f.tool_euler);
        let ew = e * j.fixed_view::<3, N>(3, 0);
        j.fixed_view_mut::<3, N>(3, 0).copy_from(&ew);
    }
    j
}

fn compact<const N: usize>(task: &Task, full: &Jacobian<N>) -> Jacobian<N> {
    let mut out = Jacobian::<N>::zeros();
    for (r, &c) in task.components().iter().enumerate() {
        out.set_row(r, &full.row(c));
    }
    out
}

impl Task {
    /// Task Jacobian at `f` (no derivatives).
    pub fn jacobian<const N: usize>(&self, f: &Frames<N>) -> Jacobian<N> {
        compact(self, &full_jacobian(f, self.kind))
    }
    /// The task rows of a full Jacobian from [`full_jacobian`].
    pub fn rows_of<const N: usize>(&self, full: &Jacobian<N>) -> Jacobian<N> {
        compact(self, full)
    }
    /// Visit every derivative column: `visit(k, i, col)` gets ∂(column i of the full 6-row
    /// Jacobian)/∂q_k as (x, y, z, r, p, h) rows; returns the compact task Jacobian.
    ///
    /// Column i of the geometric Jacobian is (J_v,i, z_i); its derivatives follow
    /// [`kinematics::geometric_jacobian_derivatives`]; the analytic rotation rows are E·z_i with
    /// ∂(E·z_i)/∂q_k = (∂E/∂p·ṗ_k + ∂E/∂h·ḣ_k)·z_i + E·∂z_i/∂q_k, where (ṙ, ṗ, ḣ)_k = E·z_k.
    fn derivative_columns<const N: usize>(&self, f: &Frames<N>, mut visit: impl FnMut(usize, usize, &[f64; 6])) -> Jacobian<N> {
        let z = &f.axis;
        let rev = &f.revolute;
        // Linear and angular columns of the geometric Jacobian (a prismatic joint: (z, 0)).
        let jv: [Vector3<f64>; N] = std::array::from_fn(|i| if rev[i] { z[i].cross(&(f.tool_pos - f.origin[i])) } else { z[i] });
        let w: [Vector3<f64>; N] = std::array::from_fn(|i| if rev[i] { z[i] } else { Vector3::zeros() });
        let analytic = self.kind == JacobianKind::Analytic;
        let (e, de_dp, de_dh) =
            if analytic { euler::rate_map(&f.tool_euler) } else { (Matrix3::identity(), Matrix3::zeros(), Matrix3::zeros()) };
        let ez: [Vector3<f64>; N] = std::array::from_fn(|i| if analytic { e * w[i] } else { w[i] });
        let comps = self.components();
        let mut j = Jacobian::<N>::zeros();
        for i in 0..N {
            for (r, &c) in comps.iter().enumerate() {
                j[(r, i)] = if c < 3 { jv[i][c] } else { ez[i][c - 3] };
            }
        }
        let needs_rot = comps.iter().any(|&c| c >= 3);
        for (k, ezk) in ez.iter().enumerate() {
            // ∂E/∂q_k through the Euler rates (ṙ, ṗ, ḣ)_k = E·ω_k.
            let de = de_dp * ezk.y + de_dh * ezk.z;
            for (i, wi) in w.iter().enumerate() {
                let mut col = [0.0f64; 6];
                let (dv, dw) = kinematics::column_derivative(z, &jv, rev, k, i);
                col[..3].copy_from_slice(dv.as_slice());
                if needs_rot {
                    let drot = if analytic { de * wi + e * dw } else { dw };
                    col[3..].copy_from_slice(drot.as_slice());
                }
                visit(k, i, &col);
            }
        }
        j
    }

    /// Task Jacobian and its exact derivatives with respect to every joint.
    pub fn jacobian_with_derivatives<const N: usize>(&self, f: &Frames<N>) -> TaskJacobian<N> {
        let mut d = [Jacobian::<N>::zeros(); N];
        let comps = self.components();
        let j = self.derivative_columns(f, |k, i, col| {
            for (r, &c) in comps.iter().enumerate() {
                d[k][(r, i)] = col[c];
            }
        });
        TaskJacobian { j, d }
    }

    /// ⟨W, ∂J/∂q_k⟩ for every k (J the compact task Jacobian), without storing ∂J/∂q_k:
    /// with W = 2·adj(J·Jᵀ)·J this is ∇det(J·Jᵀ).
    pub fn derivative_dots<const N: usize>(&self, f: &Frames<N>, w: &Jacobian<N>) -> JointsN<N> {
        let comps = self.components();
        let mut g = JointsN::<N>::zeros();
        self.derivative_columns(f, |k, i, col| {
            let mut s = 0.0;
            for (r, &c) in comps.iter().enumerate() {
                s += w[(r, i)] * col[c];
            }
            g[k] += s;
        });
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{forward, tool_pose};
    use crate::model::Model;
    use crate::testutil::{assert_close, random_joints};

    #[test]
    fn analytic_jacobian_matches_pose_differences() {
        let m = Model::kr500();
        let task = Task::full();
        for q in random_joints(&m, 50, 3) {
            let j = task.jacobian(&forward(&m, &q));
            let h = 1e-6;
            for k in 0..6 {
                let (qp, qm) = crate::testutil::nudged(&q, k, h);
                let xp = tool_pose(&forward(&m, &qp));
                let xm = tool_pose(&forward(&m, &qm));
                let mut fd = (xp - xm) / (2.0 * h);
                for a in 3..6 {
                    fd[a] = euler::wrap(xp[a] - xm[a]) / (2.0 * h);
                }
                let pitch = tool_pose(&forward(&m, &q))[4];
                if pitch.cos().abs() > 0.05 {
                    assert_close(&j.column(k).into_owned(), &fd, 1e-6 / pitch.cos().powi(2));
                }
            }
        }
    }

    #[test]
    fn task_derivatives_match_finite_differences() {
        for m in crate::testutil::models_with_rails() {
            for task in
                [Task::five_d(), Task::full(), Task::level(), Task::from_components(&[0, 1, 2, 3, 4, 5], JacobianKind::Geometric).unwrap()]
            {
                for q in random_joints(&m, 20, 5) {
                    let tj = task.jacobian_with_derivatives(&forward(&m, &q));
                    let h = 1e-6;
                    for k in 0..6 {
                        let (qp, qm) = crate::testutil::nudged(&q, k, h);
                        let fd = (task.jacobian(&forward(&m, &qp)) - task.jacobian(&forward(&m, &qm))) / (2.0 * h);
                        let scale = 1.0 + tj.d[k].abs().max();
                        assert_close(&(tj.d[k] / scale), &(fd / scale), 1e-6);
                    }
                }
            }
        }
    }

    #[test]
    fn derivative_dots_equal_stored_derivatives() {
        for m in crate::testutil::models_with_rails() {
            for task in [Task::five_d(), Task::level(), Task::from_components(&[0, 1, 2, 3, 4, 5], JacobianKind::Geometric).unwrap()] {
                for q in random_joints(&m, 10, 9) {
                    let f = forward(&m, &q);
                    let tj = task.jacobian_with_derivatives(&f);
                    let w = nalgebra::Matrix6::from_fn(|r, c| ((r * 7 + c * 3) % 5) as f64 - 2.0);
                    let dots = task.derivative_dots(&f, &w);
                    for k in 0..6 {
                        let want = w.dot(&tj.d[k]);
                        assert!((dots[k] - want).abs() < 1e-12 * (1.0 + want.abs()), "{} k {k}", task.name());
                    }
                }
            }
        }
    }

    #[test]
    fn gimbal_lock_gives_finite_jacobian() {
        // Pitch the cabin by 90°: A5 = -90° with the flange level beforehand (A2 + A3 = 0).
        let m = Model::kr500();
        let q = Vector6::new(0.0, -1.0, 1.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0);
        let f = forward(&m, &q);
        assert!((tool_pose(&f)[4].abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        let tj = Task::five_d().jacobian_with_derivatives(&f);
        assert!(tj.j.iter().all(|x| x.is_finite()));
        assert!(tj.d.iter().all(|d| d.iter().all(|x| x.is_finite())));
    }

    #[test]
    fn priorities_follow_the_task() {
        let p = Priorities::default();
        assert_eq!(p.name(), "r,p;x,y,z;h");
        let (l, n) = p.levels(&Task::five_d());
        assert_eq!((n, l[0], l[1]), (2, 0b11000, 0b00111));
        let (l, n) = Priorities::parse("x,y,z").unwrap().levels(&Task::five_d());
        assert_eq!((n, l[0], l[1]), (2, 0b00111, 0b11000), "unlisted rows form a last level");
        assert!(Priorities::parse("r,p;p").is_err());
        assert!(Priorities::parse("r,q").is_err());
        let json = serde_json::to_string(&p).unwrap();
        assert_eq!(serde_json::from_str::<Priorities>(&json).unwrap(), p);
    }

    #[test]
    fn parse_and_error_wrap() {
        assert_eq!(Task::parse("5d").unwrap().name(), "x,y,z,r,p");
        assert_eq!(Task::parse("z, x").unwrap().components(), &[0, 2]);
        assert!(Task::parse("x,w").is_err());
        assert!(Task::parse("x,x").is_err());
        let t = Task::five_d();
        let e = t.error(&Vector6::new(0.0, 0.0, 0.0, 3.1, 0.0, 0.0), &Vector6::new(0.0, 0.0, 0.0, -3.1, 0.0, 0.0));
        assert!((e[3] - (6.2 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
    }
}
