//! `regler cue --input udp:PORT`: live cueing. Vehicle samples in (UDP, JSON), cabin poses out
//! to the daemon's pose stream, one per sample (or, with `--clock`, one per cycle of its own
//! clock from the latest sample: [`clocked`]), through the joint-space MPC (the default) or
//! the washout.
//!
//! Samples are judged by [`regler::cueing::live::Gate`]: stale ones (a `seq` not above the
//! last) and absurd ones (a `seq` more than 10⁶ ahead) are dropped and counted, a restarted
//! sender is taken again after 0.5 s of silence or a new `session`, and a gap in `seq` or `t`
//! is stepped over in time (the cueing runs through the lost steps on the last sample).
//! Malformed or non-finite samples are dropped and counted. Each is reported (1st, 10th,
//! 100th …). Without samples nothing is sent: the daemon's pose-stream timeout then holds the
//! cabin.
//!
//! The joint-space MPC live: no future is known, so it predicts it (`--preview`, decaying by
//! default). A solver thread solves each step's QP; the step asks for it `lead` cycles before
//! the plan starts, from the state the running plan reaches then, so a solve has that long
//! (the deadline) and an adopted plan starts exactly where the arm is. A late (or failed)
//! solve is counted and printed, and the running plan, shifted, runs on: it ends at rest
//! inside every bound. After [`LATE_IN_A_ROW`] late solves in a row the MPC gives up: the cabin
//! finishes the running plan to its rest, and from there the washout takes over, around that
//! pose (no jump: both at rest there).

use crate::cue::CueArgs;
use regler::cueing::joint_mpc::{Request, Setup, Stepper};
use regler::cueing::live::{Gate, Restart, Verdict};
use regler::cueing::ocp::{Node, Workspace};
use regler::cueing::vehicle::VehicleSample;
use regler::cueing::washout::{Washout, WashoutParams};
use regler::kinematics::{forward, tool_pose, Joints as Pose};
use regler::trajectory::centre_pose;
use regler_rsi::pose_stream::PoseMessage;
use std::sync::mpsc;

/// Late solves in a row after which the live MPC hands the cabin to the washout.
pub const LATE_IN_A_ROW: u32 = 3;

/// The default deadline of a live MPC solve (s): a quarter of the MPC step.
pub const DEADLINE_S: f64 = 0.024;

/// A solver thread's answer: the request's id, its nodes (None: failed), the solve's time (s).
type Answer<const N: usize> = (u64, Option<Vec<Node<N>>>, f64);

/// The joint-space MPC live: the stepper, its solver thread, the washout it hands over to.
struct LiveMpc<const N: usize> {
    stepper: Stepper<N>,
    ask: mpsc::Sender<Request<N>>,
    answers: mpsc::Receiver<Answer<N>>,
    ready: Vec<Answer<N>>,
    late_in_a_row: u32,
    /// Late (not there at the deadline), failed; solve times (s).
    late: u64,
    failed: u64,
    solve_times: Vec<f64>,
    /// Given up: the running plan to its rest, then the washout around where it stopped.
    given_up: bool,
    washout: Option<Washout>,
    washout_params: WashoutParams,
    dt: f64,
    lead: usize,
}

impl<const N: usize> LiveMpc<N> {
    fn new(setup: Setup<N>, lead: usize, washout_params: &WashoutParams) -> LiveMpc<N> {
        let (ask, inbox) = mpsc::channel::<Request<N>>();
        let (reply, answers) = mpsc::channel::<Answer<N>>();
        let solver = setup.clone();
        std::thread::spawn(move || {
            let mut qp = Workspace::every_output();
            while let Ok(mut r) = inbox.recv() {
                // Only the newest request is worth solving.
                while let Ok(newer) = inbox.try_recv() {
                    r = newer;
                }
                let t0 = std::time::Instant::now();
                let nodes = solver.solve(&r, &mut qp).ok().map(|p| p.nodes);
                if reply.send((r.id, nodes, t0.elapsed().as_secs_f64())).is_err() {
                    break;
                }
            }
        });
        let dt = setup.dt;
        LiveMpc {
            stepper: Stepper::new(setup, lead),
            ask,
            answers,
            ready: Vec::new(),
            late_in_a_row: 0,
            late: 0,
            failed: 0,
            solve_times: Vec::new(),
            given_up: false,
            washout: None,
            washout_params: *washout_params,
            dt,
            lead,
        }
    }

    /// One cycle with the vehicle's sample: the cabin pose.
    fn step(&mut self, acc: &[f64; 3], omega: &[f64; 3]) -> Pose {
        if let Some(w) = &mut self.washout {
            return w.step(acc, omega);
        }
        let st = &mut self.stepper;
        let x = st.node();
        let pose = tool_pose(&forward(&st.setup().model, &x.q));
        let yv = [acc[0], acc[1], acc[2] + regler::cueing::G, omega[0], omega[1], omega[2]];
        // Live, the future is unknown: the recorded future is the present (a perfect preview
        // would hold it; the decaying prediction does not look).
        if let Some(r) = st.sense(yv, &|_| yv) {
            if !self.given_up {
                let _ = self.ask.send(r);
            }
        }
        if st.due() {
            while let Ok(a) = self.answers.try_recv() {
                self.solve_times.push(a.2);
                self.ready.push(a);
            }
            // The answer to this step's request, if it is there.
            let asked = st.asked();
            let mine = self.ready.iter().position(|a| Some(a.0) == asked).map(|i| self.ready.swap_remove(i));
            self.ready.clear();
            if self.given_up {
                st.adopt(None);
            } else {
                let failed = matches!(mine, Some((_, None, _)));
                if st.adopt(mine.and_then(|(id, nodes, _)| nodes.map(|n| (id, n)))) {
                    self.late_in_a_row = 0;
                } else {
                    if failed {
                        self.failed += 1;
                    } else {
                        self.late += 1;
                    }
                    self.late_in_a_row += 1;
                    let n = self.late + self.failed;
                    if [1, 10, 100, 1000].contains(&n) {
                        eprintln!(
                            "regler cue: MPC solve {} (#{n} late or failed; deadline {:.0} ms): the running plan runs on",
                            if failed { "failed" } else { "late" },
                            1e3 * self.dt * self.lead as f64
                        );
                    }
                    if self.late_in_a_row >= LATE_IN_A_ROW {
                        self.given_up = true;
                        eprintln!(
                            "regler cue: {LATE_IN_A_ROW} MPC solves in a row late or failed: the cabin finishes the running plan to rest, then the washout takes over there"
                        );
                    }
                }
            }
        }
        if self.given_up && at_rest(&st.node()) {
            eprintln!("regler cue: the cabin is at rest at the running plan's end; the washout runs from here");
            self.washout = Some(Washout::new(&self.washout_params, self.dt, &pose));
        }
        st.advance();
        pose
    }
}

/// At rest: no joint velocity or acceleration to speak of (a plan's last node keeps its
/// rest to the solver's tolerance: below 1e-4 rad/s, a cabin 3 m out moves 0.3 mm/s).
fn at_rest<const N: usize>(x: &Node<N>) -> bool {
    x.qd.amax() < 1e-4 && x.qdd.amax() < 1e-3
}

/// What turns a vehicle sample into a cabin pose.
enum Engine<const N: usize> {
    Washout(Box<Washout>),
    Mpc(Box<LiveMpc<N>>),
}

impl<const N: usize> Engine<N> {
    fn step(&mut self, acc: &[f64; 3], omega: &[f64; 3]) -> Pose {
        match self {
            Engine::Washout(w) => w.step(acc, omega),
            Engine::Mpc(m) => m.step(acc, omega),
        }
    }
}

/// The live MPC's set-up on `model` at `dt`: the joint-space MPC's parameters with a
/// prediction (a perfect preview is impossible live: decaying then), the lead in cycles.
pub fn live_setup<const N: usize>(
    model: &regler::Model<N>,
    p: &regler::cueing::joint_mpc::JointMpcParams,
    dt: f64,
    deadline_s: f64,
) -> Result<(Setup<N>, usize), String> {
    let mut p = *p;
    if p.preview == regler::cueing::mpc::Preview::Perfect {
        p.preview = regler::cueing::mpc::Preview::Decaying;
    }
    let q0 = regler::cueing::joint_mpc::neutral_joints(model).map_err(|e| format!("the neutral pose: {e}"))?;
    let per = regler::cueing::joint_mpc::cycles_per_step(p.step, dt);
    let lead = (deadline_s / dt).round() as usize;
    if !(deadline_s.is_finite() && deadline_s >= 0.0) || lead >= per {
        return Err(format!(
            "--deadline {deadline_s}: a solve's deadline must be at least 0 and less than the MPC step ({:.3} s)",
            per as f64 * dt
        ));
    }
    Ok((Setup::new(model, &p, dt, &q0), lead))
}

/// `regler cue --input udp:PORT` with the joint-space MPC on `model` (`Some`) or the washout.
pub fn cue_live<const N: usize>(
    a: &CueArgs,
    spec: &str,
    washout_params: &WashoutParams,
    mpc: Option<(Setup<N>, usize)>,
) -> Result<(), String> {
    let port: u16 = spec
        .strip_prefix("udp:")
        .and_then(|p| p.parse().ok())
        .ok_or_else(|| format!("--input `{spec}`: expected udp:PORT, e.g. udp:59160"))?;
    if !(a.dt.is_finite() && a.dt > 0.0) {
        return Err(format!("--dt must be a positive number of seconds, got {}", a.dt));
    }
    let sock = std::net::UdpSocket::bind(("0.0.0.0", port)).map_err(|e| format!("--input udp:{port}: {e}"))?;
    sock.set_read_timeout(Some(std::time::Duration::from_millis(50))).map_err(|e| e.to_string())?;
    let out = std::net::UdpSocket::bind("0.0.0.0:0").map_err(|e| e.to_string())?;
    let neutral = centre_pose();
    let what = match &mpc {
        Some((s, lead)) => format!(
            "the joint-space MPC (horizon {:.2} s, {} prediction, deadline {:.0} ms)",
            s.steps.iter().sum::<f64>(),
            format!("{:?}", s.params.preview).to_lowercase(),
            *lead as f64 * s.dt * 1e3
        ),
        None => "the washout".to_string(),
    };
    let mut engine: Engine<N> = match mpc {
        Some((setup, lead)) => Engine::Mpc(Box::new(LiveMpc::new(setup, lead, washout_params))),
        None => Engine::Washout(Box::new(Washout::new(washout_params, a.clock.unwrap_or(a.dt), &neutral))),
    };
    let mut last_pose: Option<Pose> = None;
    let mut gate = Gate::new(a.dt);
    let mut held: Option<VehicleSample> = None;
    let t0 = std::time::Instant::now();
    // A new stream for the daemon each time this runs: it accepts a restarted cue at once.
    let session = regler_rsi::pose_stream::new_session_id();
    let (mut invalid, mut gaps) = (0u64, 0u64);
    let mut last_heard = std::time::Instant::now();
    let report = |what: &str, n: u64, why: &str| {
        if [1, 10, 100, 1000, 10000].contains(&n) || n % 100_000 == 0 {
            eprintln!("regler cue: dropped {what} vehicle sample #{n}: {why}");
        }
    };
    if let Some(clock) = a.clock {
        if !(clock.is_finite() && clock >= 0.001) {
            return Err(format!("--clock must be a period of at least 0.001 s, got {clock}"));
        }
        println!("regler cue: live through {what}, vehicle samples on udp:{port} at any rate, a cabin pose every {clock} s to {}", a.to);
        return clocked(a, &sock, &out, &mut engine, clock, session);
    }
    println!("regler cue: live through {what}, vehicle samples on udp:{port} every {} s, cabin poses to {}", a.dt, a.to);
    let mut buf = [0u8; 2048];
    loop {
        let n = match sock.recv_from(&mut buf) {
            Ok((n, _)) => n,
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                if a.idle_exit > 0.0 && last_heard.elapsed().as_secs_f64() > a.idle_exit {
                    break;
                }
                continue;
            }
            Err(e) => return Err(format!("--input udp:{port}: {e}")),
        };
        last_heard = std::time::Instant::now();
        let sample = match parse_sample(&buf[..n]) {
            Ok(s) => s,
            Err(why) => {
                invalid += 1;
                report("invalid", invalid, &why);
                continue;
            }
        };
        let steps = match gate.offer(&sample, t0.elapsed().as_secs_f64()) {
            Verdict::Stale => {
                report("stale", gate.stale, &format!("seq {} not above the last accepted", sample.seq));
                continue;
            }
            Verdict::Absurd => {
                report("absurd", gate.absurd, &format!("seq {} more than 10⁶ ahead of the last accepted", sample.seq));
                continue;
            }
            Verdict::Accept { steps, restart } => {
                match restart {
                    Some(Restart::Silence(ms)) => {
                        eprintln!("regler cue: the vehicle stream started again after {ms} ms of silence (seq {})", sample.seq)
                    }
                    Some(Restart::Session) => eprintln!("regler cue: the vehicle stream started again: a new session (seq {})", sample.seq),
                    _ => {}
                }
                if steps > 1 {
                    gaps += 1;
                    if [1, 10, 100, 1000, 10000].contains(&gaps) {
                        eprintln!(
                            "regler cue: gap #{gaps}: {} vehicle samples lost before seq {}, stepped over in time",
                            steps - 1,
                            sample.seq
                        );
                    }
                }
                steps
            }
        };
        // Lost samples: the cueing runs on through them with the last sample held.
        if let Some(h) = &held {
            for _ in 1..steps {
                engine.step(&h.acc, &h.omega);
            }
        }
        held = Some(sample);
        let pose = engine.step(&sample.acc, &sample.omega);
        let vel = last_pose.map_or(Pose::zeros(), |l| (pose - l) / (a.dt * steps as f64));
        last_pose = Some(pose);
        // Our own seq: the vehicle sender's may start again, the cabin stream does not.
        let msg = PoseMessage { seq: gate.accepted, t: sample.t, pose: pose.into(), vel: vel.into(), session: Some(session) };
        out.send_to(serde_json::to_string(&msg).expect("json").as_bytes(), a.to).map_err(|e| format!("sending to {}: {e}", a.to))?;
    }
    println!(
        "regler cue: {} vehicle samples accepted and sent as cabin poses, {} stale, {} absurd, {invalid} invalid; {} restarts, {} lost samples stepped over",
        gate.accepted, gate.stale, gate.absurd, gate.restarts, gate.stepped_over
    );
    if let Engine::Mpc(m) = &engine {
        let t = crate::quantile::Sorted::new(m.solve_times.clone());
        let at = |q: f64| 1e3 * t.at(q);
        println!(
            "regler cue: MPC {} solves answered (median {:.2} ms, p99 {:.2} ms, max {:.2} ms); {} late, {} failed; {}",
            t.len(),
            at(0.5),
            at(0.99),
            at(1.0),
            m.late,
            m.failed,
            match (m.given_up, m.washout.is_some()) {
                (false, _) => "the MPC ran throughout".to_string(),
                (true, true) => "handed over to the washout".to_string(),
                (true, false) => "given up, the cabin coming to rest on the last plan".to_string(),
            }
        );
    }
    Ok(())
}

/// One vehicle datagram as a sample: at most 1024 bytes of JSON, every number finite; else
/// why not.
fn parse_sample(datagram: &[u8]) -> Result<VehicleSample, String> {
    match serde_json::from_slice::<VehicleSample>(&datagram[..datagram.len().min(1024)]) {
        Ok(s) if datagram.len() <= 1024 && s.is_finite() => Ok(s),
        Ok(_) => Err("a NaN or infinite value, or over 1024 bytes".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// Silence (s) up to which the clocked cueing holds the latest sample as it is.
const CLOCKED_HOLD_S: f64 = 0.5;
/// Beyond [`CLOCKED_HOLD_S`] the held sample fades to rest (no acceleration, no rotation)
/// with this time constant (s): the cueing runs on and brings the cabin back toward its
/// neutral pose within its limits, rather than leaving a simulator's pause (FlightGear's
/// frames come up to a second apart) to the daemon's stream timeout, which brakes.
const CLOCKED_FADE_TAU_S: f64 = 0.5;
/// Silence (s) after which the clocked cueing stops sending (the sender is gone: the
/// daemon's stream timeout then holds the cabin, by then at rest near its neutral pose)
/// until samples come again.
const CLOCKED_SILENCE_S: f64 = 5.0;

/// The share of the held sample the clocked cueing uses after `silent` s without one: 1 up
/// to [`CLOCKED_HOLD_S`], then fading with [`CLOCKED_FADE_TAU_S`].
fn held_share(silent: f64) -> f64 {
    (-(silent - CLOCKED_HOLD_S).max(0.0) / CLOCKED_FADE_TAU_S).exp()
}

/// `--clock`: the cueing on its own clock of `clock` s, a pose every cycle from the latest
/// vehicle sample (held between arrivals, fading to rest in a longer silence:
/// [`held_share`]; judged by the same [`Gate`]); the samples' rate, their late and missing
/// ones and the cycles the loop woke late are printed at the end.
///
/// Held, not interpolated: interpolating needs the next sample, so it plays the vehicle late.
/// Measured offline (`tools/flightgear/holds.py`: JSBSim flights sampled as FlightGear
/// delivers them, median 237 ms apart, cued live by the joint-space MPC), playing the samples
/// 0.3 s late and interpolating felt 0.86 on an aileron doublet where holding felt 0.66 (a
/// sample every 4 ms: 0.54); extrapolating the last two samples felt 0.61 there but worse
/// under the washout (0.78 against 0.72).
fn clocked<const N: usize>(
    a: &CueArgs,
    sock: &std::net::UdpSocket,
    out: &std::net::UdpSocket,
    engine: &mut Engine<N>,
    clock: f64,
    session: u64,
) -> Result<(), String> {
    let mut gate = Gate::new(a.dt);
    sock.set_nonblocking(true).map_err(|e| e.to_string())?;
    let t0 = std::time::Instant::now();
    let mut held: Option<VehicleSample> = None;
    // Samples missing by seq (a sender at its frame rate has no fixed --dt to judge t by).
    let mut missing = 0u64;
    let mut without_seq = false;
    let (mut heard, mut cycle) = (f64::NEG_INFINITY, 0u64);
    let (mut sent, mut late_cycles, mut skipped, mut silent, mut invalid, mut faded) = (0u64, 0u64, 0u64, 0u64, 0u64, 0u64);
    let mut arrivals: Vec<f64> = Vec::new();
    let mut last_pose: Option<Pose> = None;
    let mut buf = [0u8; 2048];
    loop {
        let now = t0.elapsed().as_secs_f64();
        let due = cycle as f64 * clock;
        if now >= due {
            // Woken more than a cycle late: counted; more than 25 behind: skipped ahead.
            if now - due > clock {
                late_cycles += 1;
            }
            let behind = ((now - due) / clock) as u64;
            if behind > 25 {
                skipped += behind;
                cycle += behind;
            }
            match &held {
                Some(h) if now - heard <= CLOCKED_SILENCE_S => {
                    let share = held_share(now - heard);
                    faded += u64::from(share < 1.0);
                    let pose = engine.step(&h.acc.map(|x| x * share), &h.omega.map(|x| x * share));
                    let vel = last_pose.map_or(Pose::zeros(), |l| (pose - l) / clock);
                    last_pose = Some(pose);
                    sent += 1;
                    let msg = PoseMessage { seq: sent, t: due, pose: pose.into(), vel: vel.into(), session: Some(session) };
                    out.send_to(serde_json::to_string(&msg).expect("json").as_bytes(), a.to)
                        .map_err(|e| format!("sending to {}: {e}", a.to))?;
                }
                Some(_) => silent += 1,
                None => {}
            }
            cycle += 1;
            continue;
        }
        if a.idle_exit > 0.0 && now - heard.max(0.0) > a.idle_exit && (held.is_some() || now > a.idle_exit) {
            break;
        }
        // Samples are read without blocking and the loop sleeps at most 0.5 ms at a time
        // (nanosleep, to the microsecond): a socket's receive timeout would wake a tick late.
        let n = match sock.recv_from(&mut buf) {
            Ok((n, _)) => n,
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                std::thread::sleep(std::time::Duration::from_secs_f64((due - now).clamp(0.0, 5e-4)));
                continue;
            }
            Err(e) => return Err(format!("--input: {e}")),
        };
        let at = t0.elapsed().as_secs_f64();
        let Ok(sample) = parse_sample(&buf[..n]) else {
            invalid += 1;
            continue;
        };
        if let Verdict::Accept { restart, .. } = gate.offer(&sample, at) {
            match (restart, &held) {
                (None, Some(h)) if !sample.seq_from_t => missing += sample.seq.saturating_sub(h.seq + 1),
                _ => {}
            }
            without_seq |= sample.seq_from_t;
            held = Some(sample);
            heard = at;
            arrivals.push(at);
        }
    }
    let gaps = crate::quantile::Sorted::new(arrivals.windows(2).map(|w| w[1] - w[0]).collect());
    let at = |q: f64| gaps.at(q);
    let median = at(0.5);
    let late = gaps.values().iter().filter(|&&g| g > 1.5 * median).count();
    println!(
        "regler cue: {} vehicle samples at {:.1} Hz (between arrivals: median {:.1} ms, p99 {:.1} ms), {late} late (over 1.5 × the median), {} missing (gaps in seq), {} stale, {} absurd, {invalid} invalid; {sent} cabin poses sent every {} s, {late_cycles} cycles woken late, {skipped} skipped, {faded} fading to rest (no sample for {CLOCKED_HOLD_S} s), {silent} with none for {CLOCKED_SILENCE_S} s (none sent)",
        gate.accepted,
        1.0 / median,
        median * 1e3,
        at(0.99) * 1e3,
        if without_seq { "? (no seq sent: numbered by time)".to_string() } else { missing.to_string() },
        gate.stale,
        gate.absurd,
        clock
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_sample_fades_to_rest_after_half_a_second() {
        assert_eq!(held_share(0.0), 1.0);
        assert_eq!(held_share(CLOCKED_HOLD_S), 1.0);
        assert!((held_share(CLOCKED_HOLD_S + CLOCKED_FADE_TAU_S) - (-1.0f64).exp()).abs() < 1e-12);
        // Within the silence that stops the sending, the held motion is all but gone.
        assert!(held_share(CLOCKED_SILENCE_S) < 1e-3);
    }
}
