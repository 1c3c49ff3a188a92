//! `regler`: run the controller offline, reproduce the paper's figures, inspect poses.

mod args;
mod config;
mod cue;
mod experiments;
mod files;
mod interrupt;
mod live;
mod output;
mod paper;
mod plot;
mod pose;
mod quantile;
mod reach;
mod report;
mod rsi;
mod simulate;
mod view;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "regler",
    version,
    about = "Closed-loop, singularity-aware control of an industrial arm used as a motion simulator (6 axes; 7 or 8 with a rail and a cabin axis)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
    /// Write over the files of an earlier run (without it a command refuses to).
    #[arg(long, global = true)]
    force: bool,
    /// Options from a file, after the command: a TOML table (`kg = 0.2`, `trajectory =
    /// "eq10"`) or a run's JSON summary (replays the run); flags on the command line win.
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Simulate one run and write CSV, JSON summary and pictures.
    Simulate(simulate::SimulateArgs),
    /// Print the cabin pose, ω, ω′, det(J·Jᵀ) and limit distances at joint angles (deg).
    Pose(pose::PoseArgs),
    /// Reproduce the paper's figure set (eq. 10 and eq. 12 with ω′, ω and no objective).
    Paper(paper::PaperArgs),
    /// Best start pose (fig. 4): from a singular pose, climb (1 + ω1)·ω2 with the cabin level.
    Startpose(experiments::StartposeArgs),
    /// Largest sinusoid amplitude followed per direction and objective (bisection).
    Amplitude(experiments::AmplitudeArgs),
    /// Closed vs open loop against lagging, disturbed and mis-modelled plants (fig. 2/3).
    Loops(experiments::LoopsArgs),
    /// Grid over numeric options (k1, k2, kg, …), in parallel, with heat maps.
    Sweep(experiments::SweepArgs),
    /// Reachability bound: per sample the closest pose any controller inside the ranges could
    /// reach; `--compare RUN.csv` judges a run against it.
    Reach(reach::ReachArgs),
    /// Everything above into one self-contained HTML report.
    Report(report::ReportArgs),
    /// A run in 3-D: a self-contained HTML page (three.js bundled) animating the arm and cabin.
    View(view::ViewArgs),
    /// Motion cueing: a vehicle's motion through the classical washout into cabin poses, run
    /// through the controller, the cabin's perceived motion scored against the vehicle's.
    Cue(cue::CueArgs),
    /// The RSI control daemon: answers the robot's packets, one controller cycle per robot
    /// cycle, with RSI sessions, IPOC rules and plausibility checks.
    Serve(rsi::ServeArgs),
    /// Write the robot-side RSI configuration (ethernet XML, RSI objects, KRL) matching the
    /// daemon's defaults and the model's ranges.
    RobotConfig(rsi::RobotConfigArgs),
    /// A KUKA robot stand-in speaking RSI (for tests and demos).
    Emulate(rsi::EmulateArgs),
    /// Stream desired poses to the daemon (a stand-in for the experiment program).
    SendPoses(rsi::SendPosesArgs),
    /// Daemon and emulator together over loopback, in one command.
    Demo(rsi::DemoArgs),
}

fn main() -> ExitCode {
    // Output into a closed pipe (`regler … | head`) ends the program quietly, as other Unix
    // tools do, instead of a panic on the failed write.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let args = match config::expand(std::env::args_os().collect()) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("regler: error: {e}");
            return ExitCode::from(2);
        }
    };
    // A flag given twice (from --config and on the command line): the last one counts.
    let matches = Cli::command().mut_subcommands(|c| c.args_override_self(true)).get_matches_from(args);
    if let Err(e) = config::reject_ignored(&matches) {
        eprintln!("regler: error: {e}");
        return ExitCode::from(2);
    }
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    files::FORCE.store(cli.force, std::sync::atomic::Ordering::Relaxed);
    // The long offline commands stop at their next seam on Ctrl-C, with what is finished
    // written whole; the others end at once (their files are written whole or not at all).
    if matches!(cli.cmd, Cmd::Simulate(_) | Cmd::Paper(_) | Cmd::Sweep(_)) {
        interrupt::catch();
    }
    let r = match &cli.cmd {
        Cmd::Simulate(a) => simulate::cmd_simulate(a),
        Cmd::Pose(a) => pose::cmd_pose(a),
        Cmd::Paper(a) => paper::cmd_paper(a),
        Cmd::Startpose(a) => experiments::cmd_startpose(a).map(drop),
        Cmd::Amplitude(a) => experiments::cmd_amplitude(a).map(drop),
        Cmd::Loops(a) => experiments::cmd_loops(a).map(drop),
        Cmd::Sweep(a) => experiments::cmd_sweep(a),
        Cmd::Reach(a) => reach::cmd_reach(a),
        Cmd::Report(a) => report::cmd_report(a),
        Cmd::View(a) => view::cmd_view(a),
        Cmd::Cue(a) => cue::cmd_cue(a).map(drop),
        Cmd::Serve(a) => rsi::cmd_serve(a),
        Cmd::Emulate(a) => rsi::cmd_emulate(a),
        Cmd::SendPoses(a) => rsi::cmd_send_poses(a),
        Cmd::Demo(a) => rsi::cmd_demo(a),
        Cmd::RobotConfig(a) => rsi::cmd_robot_config(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if interrupt::requested() => {
            eprintln!("regler: stopped (Ctrl-C): {e}");
            ExitCode::from(interrupt::EXIT_STATUS)
        }
        Err(e) => {
            eprintln!("regler: error: {e}");
            ExitCode::from(2)
        }
    }
}
