//! `regler simulate`: one run written as CSV, JSON summary and pictures; the run-and-write
//! step the other offline commands share.

use crate::args::*;
use crate::files::fresh_file;
use crate::{interrupt, output};
use clap::Args;
use regler::options::SimOptions;
use regler::sim::{PlantKind, SimSpec};
use regler::Model;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub(crate) struct SimulateArgs {
    #[command(flatten)]
    pub(crate) control: ControlArgs,
    /// Trajectory: eq10, eq12, centre, sin:AXIS:AMPLITUDE:FREQ_HZ (AXIS x,y,z in m; r,p,h in
    /// deg), or a CSV file path (columns t,x,y,z,r,p[,h] in s, m, rad).
    #[arg(long, default_value = "eq12")]
    pub(crate) trajectory: String,
    /// Duration (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    pub(crate) duration: f64,
    /// Plant model.
    #[arg(long, value_parser = crate::args::words(regler::options::PLANTS), default_value = "ideal")]
    pub(crate) plant: String,
    /// Lag plant: servo time constant (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.012)]
    pub(crate) tau: f64,
    /// Lag plant: dead time in cycles.
    #[arg(long, default_value_t = 3)]
    pub(crate) dead_cycles: usize,
    /// Closed or open loop.
    #[arg(long = "loop", value_parser = crate::args::words(regler::options::LOOPS), default_value = "closed")]
    pub(crate) loop_kind: String,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    pub(crate) out: PathBuf,
    /// File name prefix (default: from trajectory and objective).
    #[arg(long)]
    pub(crate) name: Option<String>,
    /// Write every CSV number with all its digits (the shortest form that reads back as the
    /// same f64), to compare runs bit for bit.
    #[arg(long)]
    pub(crate) exact: bool,
}

impl SimulateArgs {
    /// These flags as simulation options.
    pub(crate) fn options(&self) -> SimOptions {
        SimOptions {
            trajectory: self.trajectory.clone(),
            duration: self.duration,
            plant: self.plant.clone(),
            tau: self.tau,
            dead_cycles: self.dead_cycles,
            loop_kind: self.loop_kind.clone(),
        }
    }
}

pub(crate) fn run_and_write<const N: usize>(
    model: &Model<N>,
    spec: &SimSpec<N>,
    dir: &Path,
    name: &str,
    files: &output::RunFiles,
) -> Result<regler::sim::SimResult<N>, String> {
    run_with_and_write(model, spec, dir, name, files, || regler::sim::simulate_until(model, spec, interrupt::flag()))
}

/// [`run_and_write`] with the run made by `run` (`spec` describes it in the files).
pub(crate) fn run_with_and_write<const N: usize>(
    model: &Model<N>,
    spec: &SimSpec<N>,
    dir: &Path,
    name: &str,
    files: &output::RunFiles,
    run: impl FnOnce() -> Result<regler::sim::SimResult<N>, regler::sim::SimError>,
) -> Result<regler::sim::SimResult<N>, String> {
    let t0 = Instant::now();
    let r = run().map_err(|e| match e {
        regler::sim::SimError::Stopped { cycles } => format!(
            "{name}: stopped after {cycles} cycles ({:.1} of {} s); nothing of this run written",
            cycles as f64 * spec.controller.ts,
            spec.duration
        ),
        e => format!("{name}: {e}"),
    })?;
    let wall = t0.elapsed().as_secs_f64();
    output::write_run(dir, name, spec, &r, model, wall, files)?;
    let s = &r.summary;
    println!(
        "{name:<28} max err {:>8} mm (after 1 s), rms {:>7} mm, max angle err {:>6}°, min ω {:.4}, min ω′ {:.4}, limit contacts {:5} cycles{}, rate-shaped {:5}, slowed {:5}, out of reach {:5}, last-line {}{}, sim {:.1} ms",
        or_dash(s.max_pos_error_after_1s * 1e3, 3),
        or_dash(s.rms_pos_error_after_1s * 1e3, 3),
        or_dash(s.max_ang_error_after_1s.to_degrees(), 3),
        s.min_omega,
        s.min_omega_prime,
        s.contact_cycles,
        match s.contacts_per_joint(model) {
            j if j.is_empty() => String::new(),
            j => format!(" ({j})"),
        },
        s.rate_shaped_cycles,
        s.scaled_cycles,
        s.out_of_reach_cycles,
        s.last_line_interventions,
        match s.tilt_guard_cycles {
            0 => String::new(),
            n => format!(", tilt guard {n} (largest roll/pitch {:.1}°)", s.max_abs_roll_pitch.to_degrees()),
        },
        wall * 1e3
    );
    // ω = P·√det(J·Jᵀ) (eq. 11) printed as 0.0000: say which factor, and where.
    let smallest = r.samples.iter().filter(|x| x.omega.is_finite()).min_by(|a, b| a.omega.total_cmp(&b.omega));
    if let Some(x) = smallest.filter(|x| x.omega < 5e-5) {
        let p = regler::objective::limit_product(model, &x.q).0;
        // The joint nearest its range end (in range units), and how near, in its own unit.
        let nearest = regler::objective::smallest_limit_factor(model, &x.q).and_then(|(j, _)| {
            let joint = &model.joints[j];
            let (lo, hi) = joint.objective_range()?;
            let d = (x.q[j] - lo).min(hi - x.q[j]);
            Some(match joint.kind {
                regler::model::JointKind::Revolute => format!("{} {:.2}°", joint.name, d.to_degrees()),
                regler::model::JointKind::Prismatic => format!("{} {:.0} mm", joint.name, d * 1e3),
            })
        });
        let nearest = nearest.map_or(String::new(), |n| format!("; its smallest factor {n} from its range end"));
        println!(
            "{:<28} min ω {:.1e} at {:.2} s = P {p:.1e} (limit product{nearest}) × √det(J·Jᵀ) {:.3}",
            "",
            x.omega,
            x.t,
            x.det.max(0.0).sqrt()
        );
    }
    // A reduced task leaves pose components free: say what the whole pose did.
    let task = spec.controller.task;
    if (0..5).any(|c| !task.components().contains(&c)) {
        println!(
            "{:<28} the task follows {} only; full pose after 1 s: position {} mm, largest angle {}° (r, p, h)",
            "",
            task.name(),
            or_dash(s.max_full_pos_error_after_1s * 1e3, 3),
            or_dash(s.max_full_ang_error_after_1s.to_degrees(), 3)
        );
    }
    Ok(r)
}

pub(crate) fn cmd_simulate(a: &SimulateArgs) -> Result<(), String> {
    // The model's joint count chooses the controller's (the KR 500: 6; on a rail: 7 or 8).
    regler::with_model!(crate::args::load_any(&a.control.model)?, m => simulate_with(a, &*m))
}

pub(crate) fn simulate_with<const N: usize>(a: &SimulateArgs, model: &regler::Model<N>) -> Result<(), String> {
    let cfg = a.control.config()?;
    let spec = a.options().spec(cfg).map_err(|e| flag_message(&e))?;
    if let Some(w) = gain_warning(&spec.plant, cfg.k, cfg.ts) {
        eprintln!("regler: warning: {w}");
    }
    // What the trajectory asks beyond the limits, before it runs (sampled every 20 ms).
    if spec.duration.is_finite() && spec.duration > 0.0 && spec.duration / 0.02 < 1e6 {
        for f in regler::feasibility::check(model, &cfg.task, &spec.trajectory, spec.duration, 0.02) {
            eprintln!("regler: warning: {f}");
        }
    }
    let stem: String = a.trajectory.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
    let name = a.name.clone().unwrap_or_else(|| format!("{}_{}", stem.trim_start_matches('_'), cfg.objective.name()));
    // Runs with other options write other names (--name); the same name twice needs --force.
    fresh_file(&a.out.join(format!("{name}.csv")), "--out or --name")?;
    let files = output::RunFiles {
        digits: if a.exact { output::Digits::Exact } else { output::Digits::Fixed },
        options: merged(&[serde_json::to_value(a.control.options()), serde_json::to_value(a.options())]),
    };
    run_and_write(model, &spec, &a.out, &name, &files)?;
    println!("wrote {}/{name}.csv, .json and pictures", a.out.display());
    Ok(())
}

/// A warning when K leaves less than a gain margin of 2 on the plant's stability limit.
pub(crate) fn gain_warning<const N: usize>(plant: &PlantKind<N>, k: f64, ts: f64) -> Option<String> {
    let limit = regler::sim::stable_gain_limit(plant, ts);
    if k >= limit {
        Some(format!(
            "K = {k} 1/s is beyond the stability limit of this plant ({limit:.0} 1/s at Ts = {ts} s): the loop diverges; use K ≤ {:.0}",
            0.5 * limit
        ))
    } else if k > 0.5 * limit {
        Some(format!("K = {k} 1/s leaves less than a gain margin of 2 on this plant (stability limit {limit:.0} 1/s at Ts = {ts} s): the loop rings; use K ≤ {:.0}", 0.5 * limit))
    } else {
        None
    }
}
