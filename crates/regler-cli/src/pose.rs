//! `regler pose`: the cabin pose, ω, ω′, det(J·Jᵀ) and limit distances at joint angles.

use clap::Args;
use regler::kinematics::{forward, tool_pose};
use regler::Objective;
use std::path::PathBuf;

#[derive(Args)]
pub(crate) struct PoseArgs {
    /// Joint values A1 … An, one per joint of the model (deg; m for a prismatic joint).
    #[arg(num_args = 1.., required = true, value_names = ["A1", "A2"], allow_negative_numbers = true)]
    pub(crate) angles: Vec<f64>,
    /// Robot model file (TOML or URDF); default: the embedded KUKA KR 500.
    #[arg(long)]
    pub(crate) model: Option<PathBuf>,
    /// Task whose det(J·Jᵀ) is shown: 5d (x,y,z,r,p), 6d, position, level, or a list like x,y,z,r.
    #[arg(long, default_value = "5d")]
    pub(crate) task: String,
    /// Joint-limit sharpness k1 of the ω′ shown.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K1)]
    pub(crate) k1: f64,
    /// Singularity sharpness k2 of the ω′ shown.
    #[arg(long, allow_negative_numbers = true, default_value_t = regler::controller::DEFAULT_K2)]
    pub(crate) k2: f64,
}

pub(crate) fn cmd_pose(a: &PoseArgs) -> Result<(), String> {
    regler::with_model!(crate::args::load_any(&a.model)?, m => pose_with(a, &*m))
}

pub(crate) fn pose_with<const N: usize>(a: &PoseArgs, model: &regler::Model<N>) -> Result<(), String> {
    use regler::model::JointKind;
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
    let f = forward(model, &q);
    let x = tool_pose(&f);
    let tj = task.jacobian_with_derivatives(&f);
    let terms = regler::objective::Terms::new(model, &q, &tj, task.dim());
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
