//! `regler reach`: the reachability bound of a trajectory, and a run judged against it.

use crate::args::{parse_trajectory, ControlArgs};
use clap::Args;
use regler::experiments::reach::{self, ReachOptions, ReachSample};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ReachArgs {
    #[command(flatten)]
    pub control: ControlArgs,
    /// Trajectory (as for `simulate`).
    #[arg(long, default_value = "eq10")]
    pub trajectory: String,
    /// Duration (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    pub duration: f64,
    /// Time between bound samples (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.02)]
    pub stride: f64,
    /// Judge from this time on (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    pub after: f64,
    /// A run's CSV (from `simulate` or `paper`) to compare with the bound.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Also the kinodynamic bound: the closest path the joints can drive within their ranges
    /// and their velocity and acceleration limits (regler::experiments::reach_dynamic; nodes
    /// 20 ms apart, at most 40 QPs): the best any controller could do is at most its RMS.
    #[arg(long)]
    pub dynamic: bool,
    /// The kinodynamic bound's price of an angle error in m per rad: 1 weighs a radian as a
    /// metre; 100 puts orientation first, as the controller's task priority does (a degree
    /// costs as much as 1.75 m).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    pub angle_weight: f64,
    /// Output folder.
    #[arg(long, default_value = "out/reach")]
    pub out: PathBuf,
}

/// (t, position error m, angle error rad) per line of a run's CSV.
fn read_run(path: &Path) -> Result<Vec<(f64, f64, f64)>, String> {
    let rows = crate::output::read_columns(path, &["t_s", "pos_error_m", "ang_error_deg"])?;
    Ok(rows.iter().map(|r| (r[0], r[1], r[2].to_radians())).collect())
}

/// The run's errors at the bound's sample times (nearest run sample at or before each time).
fn at_samples<const N: usize>(run: &[(f64, f64, f64)], bound: &[ReachSample<N>]) -> Vec<Option<(f64, f64)>> {
    bound
        .iter()
        .map(|b| {
            let k = run.partition_point(|r| r.0 <= b.t + 1e-9);
            (k > 0).then(|| (run[k - 1].1, run[k - 1].2))
        })
        .collect()
}

pub fn cmd_reach(a: &ReachArgs) -> Result<(), String> {
    regler::with_model!(crate::args::load_any(&a.control.model)?, m => reach_with(a, &*m))
}

fn reach_with<const N: usize>(a: &ReachArgs, model: &regler::Model<N>) -> Result<(), String> {
    // One file, often next to the run it judges.
    crate::files::fresh_file(&a.out.join("reach.csv"), "--out")?;
    let cfg = a.control.config()?;
    let traj = parse_trajectory(&a.trajectory)?;
    for (n, v) in [("duration", a.duration), ("stride", a.stride)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("--{n} must be a positive number of seconds, got {v}"));
        }
    }
    if a.duration / a.stride > 1e6 {
        return Err(format!("--duration / --stride = {} samples is more than 10⁶", a.duration / a.stride));
    }
    let run = a.compare.as_deref().map(read_run).transpose()?;
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: cannot create output folder: {e}", a.out.display()))?;
    let t0 = std::time::Instant::now();
    let o = ReachOptions { stride: a.stride, ..ReachOptions::default() };
    let bound = reach::bound(model, &cfg, &traj, a.duration, &o);
    let (bp, ba) = reach::max_after(&bound, a.after);
    println!(
        "regler reach: {} on {}, task {}: closest reachable pose, {} samples in {:.2} s",
        traj.describe(),
        model.name,
        cfg.task.name(),
        bound.len(),
        t0.elapsed().as_secs_f64()
    );
    println!("  bound after {} s: position {:.1} mm, angle {:.3}°", a.after, bp * 1e3, ba.to_degrees());
    let dynamic = if a.dynamic {
        let t1 = std::time::Instant::now();
        let start = bound.first().map(|b| b.q).ok_or("no bound sample")?;
        if !(a.angle_weight.is_finite() && a.angle_weight > 0.0) {
            return Err(format!("--angle-weight must be a positive number of m per rad, got {}", a.angle_weight));
        }
        let d = regler::experiments::reach_dynamic::bound(model, &cfg, &traj, a.duration, 0.02, &start, 40, a.angle_weight)?;
        let ((rp, ra), (mp, ma)) = (d.rms_after(a.after), d.max_after(a.after));
        println!(
            "  kinodynamic bound after {} s (ranges, velocity and acceleration limits; {} QPs in {:.1} s): the joints can drive a path with RMS position {:.1} mm, angle {:.3}° (the best possible is at most this); that path's largest: {:.1} mm, {:.3}°",
            a.after,
            d.objective.len() - 1,
            t1.elapsed().as_secs_f64(),
            rp * 1e3,
            ra.to_degrees(),
            mp * 1e3,
            ma.to_degrees()
        );
        Some(d)
    } else {
        None
    };
    let matched = run.as_deref().map(|r| at_samples(r, &bound));
    let mut csv = String::from("t_s,bound_pos_error_m,bound_ang_error_deg");
    if matched.is_some() {
        csv.push_str(",run_pos_error_m,run_ang_error_deg");
    }
    csv.push('\n');
    for (k, b) in bound.iter().enumerate() {
        let _ = write!(csv, "{:.4},{:.6},{:.5}", b.t, b.pos_error, b.ang_error.to_degrees());
        if let Some(m) = &matched {
            match m[k] {
                Some((p, an)) => {
                    let _ = write!(csv, ",{p:.6},{:.5}", an.to_degrees());
                }
                None => csv.push_str(",,"),
            }
        }
        csv.push('\n');
    }
    let path = a.out.join("reach.csv");
    crate::output::write_file(&path, csv).map_err(|e| format!("{}: {e}", path.display()))?;
    if let Some(d) = &dynamic {
        let mut csv = String::from("t_s,kinodynamic_pos_error_m,kinodynamic_ang_error_deg\n");
        for k in 0..d.t.len() {
            let _ = writeln!(csv, "{:.4},{:.6},{:.5}", d.t[k], d.pos_error[k], d.ang_error[k].to_degrees());
        }
        let path = a.out.join("reach_dynamic.csv");
        crate::output::write_file(&path, csv).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let (Some(run), Some(file)) = (&run, &a.compare) {
        let (rp, ra) = run.iter().filter(|r| r.0 >= a.after).fold((0.0f64, 0.0f64), |(p, an), r| (p.max(r.1), an.max(r.2)));
        // A ratio to a bound of (nearly) zero says nothing: below 0.1 mm the path is reachable.
        let ratio = if bp >= 1e-4 { format!("{:.2} × the bound", rp / bp) } else { "the bound is 0: the path is reachable".to_string() };
        println!(
            "  run {}: position {:.3} mm ({ratio}; 3 × + 50 mm = {:.1} mm, 1.25 × + 20 mm = {:.1} mm), angle {:.3}°",
            file.display(),
            rp * 1e3,
            (3.0 * bp + 0.05) * 1e3,
            (1.25 * bp + 0.02) * 1e3,
            ra.to_degrees()
        );
        if let Some(d) = &dynamic {
            let sel: Vec<&(f64, f64, f64)> = run.iter().filter(|r| r.0 >= a.after).collect();
            let m = sel.len().max(1) as f64;
            let (rr, rra) = (sel.iter().map(|r| r.1 * r.1).sum::<f64>() / m, sel.iter().map(|r| r.2 * r.2).sum::<f64>() / m);
            let (dp, da) = d.rms_after(a.after);
            println!(
                "  run RMS: position {:.1} mm, angle {:.3}° against the kinodynamic bound's {:.1} mm, {:.3}°",
                rr.sqrt() * 1e3,
                rra.sqrt().to_degrees(),
                dp * 1e3,
                da.to_degrees()
            );
        }
    }
    println!("wrote {}", path.display());
    Ok(())
}
