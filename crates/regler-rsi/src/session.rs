//! The RSI session lifecycle: which robot packets start a session, which run a controller
//! cycle, which are answered again, which are dropped, and when the robot is told to stop.
//!
//! ```text
//!            first packet                 step known (8 IPOC steps)
//!   Idle ───────────────────▶ Starting ─────────────────────────▶ Running
//!    ▲                           │  ▲                               │  ▲
//!    │ silence > gap             │  │ plausible again               │  │ plausible again
//!    │ (from any state)          ▼  │                               ▼  │
//!    │                          Holding ◀──────────────────────────────┘
//!    │                           │        implausible measurement (brake)
//!    │                           │ N implausible cycles in a row, a cycle mismatch, shutdown
//!    │                           ▼
//!    └──────────────────────── Ended   (braking; the responder raises the stop flag at rest)
//!
//!   From any state but Idle, a new session starts (back to Starting, fresh reference) on:
//!   a packet after silence longer than the gap, or a new session number. A new session
//!   whose first packet has ASPos and AIPos apart goes to Refused: nothing is answered until
//!   the robot goes silent.
//! ```
//!
//! Rules per packet of the locked sender (address and port of the session's first sender,
//! or address only), in this order:
//! * silence since the sender's last packet longer than `gap`: the old session is over (the
//!   robot's own late-packet limit, at most the gap, has stopped its RSI program), so this
//!   packet starts a new one. Every packet counts, stale ones too: a robot that still sends
//!   (an IPOC that stepped back a little, all stale) still runs its RSI program, with its
//!   reference.
//! * IPOC equal to the last one seen: answered again with the same reply, no new cycle.
//! * IPOC older: dropped and counted, unless older by more than the jump bound (a reset).
//! * A reset, or an IPOC newer by more than the jump bound (a jump), is not answered. If the
//!   next packet continues it, the IPOC is re-based and the session goes on with its
//!   reference (without a silence or a new session number the robot's RSI program has not
//!   restarted); if the next packet continues the old session instead, the odd one was a
//!   stray. No reply is safe either way: the robot holds its set-point for a cycle (HOLDON),
//!   where a zero correction would move a running robot to its RSI start pose.
//! * IPOC newer by less than one robot cycle (an extra packet): answered with the last
//!   correction, no controller cycle: at most one cycle per robot cycle, so the velocity and
//!   acceleration limits hold per robot cycle whatever arrives.
//! * otherwise one controller cycle; skipped robot cycles are reported so that the
//!   controller resumes from the set-point the robot held.
//!
//! A new session takes its reference from ASPos (else AIPos) and begins at rest: its replies
//! are a zero correction until the IPOC step per robot cycle is known (8 steps, at least 8
//! cycle times: 32 ms on KR C4), since only then is it known which packets are robot cycles. The IPOC step per robot cycle is detected after the first 8
//! steps and 8 cycle times: the IPOC rate over the arrival time, in units per robot cycle
//! (immune to extra packets). Packets arriving at another cycle than the configured one end
//! the session before any motion. An IPOC step other than the configured one is a warning; the
//! detected step is used when the packets' most frequent step agrees (a client counting +1
//! per cycle under `--cycle kr-c4`), so the session clock (s) stays right.
//!
//! Plausibility: measured axes (AIPos) outside the model's range by more than
//! `range_margin_deg`, or moved since the last plausible measurement by more than
//! `jump_factor` × velocity limit × elapsed robot time (+ 0.01°), are not used: the cycle
//! brakes from the controller's own set-point (Holding). After `max_implausible` such cycles
//! in a row the session ends and every reply carries the stop flag. A session whose start
//! measurement (or reference) is implausible begins in Holding: it stays at rest and is
//! stopped the same way.

use std::net::{IpAddr, SocketAddr};
use std::time::{Duration, Instant};

/// Session state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// No session.
    Idle,
    /// A session began; its IPOC step is not yet known.
    Starting,
    /// Normal cycles.
    Running,
    /// The measurement is implausible: braking from the controller's own set-point.
    Holding,
    /// The daemon told the robot to stop; braking until the robot goes silent.
    Ended,
    /// The session's first packet did not show the robot standing at its start (ASPos and
    /// AIPos apart): its RSI reference is unknown, so nothing is answered (the robot holds
    /// its set-point, HOLDON, and stops after its late-packet limit) until it goes silent.
    Refused,
}

impl State {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            State::Idle => "idle",
            State::Starting => "starting",
            State::Running => "running",
            State::Holding => "holding",
            State::Ended => "ended",
            State::Refused => "refused",
        }
    }
}

/// Why a measurement was implausible.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Implausible {
    /// Axis (0-based) at `value_deg`, outside the range by more than the margin.
    OutsideRange {
        /// Axis index (0 = A1).
        axis: usize,
        /// Measured value (deg).
        value_deg: f64,
    },
    /// At the session start the robot's set-point (ASPos) and measurement (AIPos) of this
    /// axis differ by `diff_deg`: the robot is not at rest, or ASPos is not its set-point.
    StartMismatch {
        /// Axis index.
        axis: usize,
        /// |ASPos − AIPos| (deg).
        diff_deg: f64,
    },
    /// Axis moved by `step_deg` where at most `allowed_deg` is possible.
    Jump {
        /// Axis index.
        axis: usize,
        /// Measured change (deg).
        step_deg: f64,
        /// Largest plausible change (deg).
        allowed_deg: f64,
    },
}

/// Why the state changed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// First packet the daemon saw.
    FirstPacket,
    /// No packet from the robot for this long (ms).
    Silence {
        /// Silence (ms).
        ms: u64,
    },
    /// IPOC went back from `from` to `to` by more than the jump bound.
    IpocReset {
        /// Last IPOC.
        from: u64,
        /// New IPOC.
        to: u64,
    },
    /// IPOC jumped ahead from `from` to `to` by more than the jump bound.
    IpocJump {
        /// Last IPOC.
        from: u64,
        /// New IPOC.
        to: u64,
    },
    /// The session number changed.
    SessionNumber {
        /// Last number.
        from: i64,
        /// New number.
        to: i64,
    },
    /// The IPOC step per robot cycle is known.
    StepDetected {
        /// Detected IPOC units per cycle.
        step: u64,
        /// Configured (from the cycle option).
        configured: u64,
    },
    /// A measurement was implausible.
    Implausible(Implausible),
    /// Measurements are plausible again.
    PlausibleAgain,
    /// This many implausible cycles in a row: the robot is told to stop.
    StopSent {
        /// Implausible cycles in a row.
        cycles: u32,
    },
    /// The robot's packets come at another cycle than the configured one: the robot is told
    /// to stop before any motion.
    CycleMismatch {
        /// Robot cycle measured from the packet arrivals (µs).
        measured_us: u64,
        /// Configured cycle (µs).
        configured_us: u64,
    },
    /// The daemon is shutting down: braking to rest, then the robot is told to stop.
    Shutdown,
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Reason::FirstPacket => write!(f, "first robot packet"),
            Reason::Silence { ms } => write!(f, "no robot packet for {ms} ms"),
            Reason::IpocReset { from, to } => {
                write!(f, "IPOC went back from {from} to {to} without a silence: the same RSI session, its reference kept")
            }
            Reason::IpocJump { from, to } => {
                write!(f, "IPOC jumped ahead from {from} to {to} without a silence: the same RSI session, its reference kept")
            }
            Reason::SessionNumber { from, to } => write!(f, "session number {from} → {to}"),
            Reason::StepDetected { step, configured } if step == configured => write!(f, "IPOC step {step} per cycle, as configured"),
            Reason::StepDetected { step, configured } => write!(
                f,
                "WARNING: the robot's IPOC advances by {step} per robot cycle, the configured cycle expects {configured} (check --cycle); \
                 the session clock uses {step} where the packets' own steps agree"
            ),
            Reason::Implausible(Implausible::OutsideRange { axis, value_deg }) => {
                write!(f, "measured A{} = {value_deg:.3}° is outside the model's range by more than the margin", axis + 1)
            }
            Reason::Implausible(Implausible::StartMismatch { axis, diff_deg }) => {
                write!(f, "at the session start ASPos and AIPos of A{} differ by {diff_deg:.3}° (robot not at rest?)", axis + 1)
            }
            Reason::Implausible(Implausible::Jump { axis, step_deg, allowed_deg }) => {
                write!(f, "measured A{} moved {step_deg:.3}° in one step, at most {allowed_deg:.3}° is possible", axis + 1)
            }
            Reason::PlausibleAgain => write!(f, "measurements plausible again"),
            Reason::StopSent { cycles } => {
                write!(f, "{cycles} implausible cycles in a row: braking to rest, then telling the robot to stop")
            }
            Reason::CycleMismatch { measured_us, configured_us } => {
                let flag = if measured_us > configured_us { "--cycle kr-c2 (12 ms)" } else { "--cycle kr-c4 (4 ms)" };
                write!(
                    f,
                    "ERROR: the robot sends a packet every {:.1} ms, regler runs a {:.1} ms cycle: telling the robot to stop \
                     before any motion; run regler serve with {flag}, matching RSI_ON's #IPO_FAST (4 ms) or #IPO (12 ms)",
                    measured_us as f64 / 1000.0,
                    configured_us as f64 / 1000.0
                )
            }
            Reason::Shutdown => write!(f, "shutting down: braking to rest, then telling the robot to stop"),
        }
    }
}

/// One state change.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Transition {
    /// IPOC of the packet that caused it (0 for a timeout).
    pub ipoc: u64,
    /// Old state.
    pub from: State,
    /// New state.
    pub to: State,
    /// Why.
    pub reason: Reason,
}

/// Which part of the sender's address a session is locked to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lock {
    /// Address and port of the session's first sender (default).
    AddressAndPort,
    /// Address only.
    Address,
}

/// Session rules.
#[derive(Clone, Debug)]
pub struct SessionConfig {
    /// Robot cycle (s): 0.004 on KR C4, 0.012 on KR C2.
    pub cycle_s: f64,
    /// IPOC units per robot cycle expected from the configured cycle (4 on KR C4, 1 on KR C2).
    pub ipoc_step: u64,
    /// Silence that ends a session. It must exceed the time after which the robot stops RSI
    /// by itself (late-packet limit × cycle), so that a new reference is never taken while
    /// the old RSI program still runs.
    pub gap: Duration,
    /// IPOC jumps (ahead or back) beyond this many robot cycles start a new session; as for
    /// `gap`, at least the robot's late-packet limit.
    pub jump_cycles: u64,
    /// Sender lock.
    pub lock: Lock,
    /// Only this address is served (None: any, locked per session).
    pub robot: Option<IpAddr>,
    /// Model ranges (deg; ±∞ for unlimited).
    pub range_deg: [(f64, f64); 6],
    /// Velocity limits (deg/s).
    pub v_max_deg: [f64; 6],
    /// Measurements outside a range by more than this (deg) are implausible.
    pub range_margin_deg: f64,
    /// Measured moves beyond this factor × the velocity limit are implausible.
    pub jump_factor: f64,
    /// Implausible cycles in a row before the robot is told to stop.
    pub max_implausible: u32,
    /// Largest |ASPos − AIPos| (deg) at a session start (the robot stands still there).
    pub start_tolerance_deg: f64,
}

/// Robot cycles of silence that end a session, and of IPOC jump that start one, by
/// default: 125 (500 ms on KR C4), above the late-packet limit of 100 in the shipped
/// robot-side configuration.
pub const DEFAULT_GAP_CYCLES: u64 = 125;

impl SessionConfig {
    /// Defaults for a model and a robot cycle: gap and jump bound 125 cycles, sender lock on
    /// address and port, range margin 40° (KUKA's home A3 = 90° and ROS-Industrial's start
    /// A5 = 90° lie 12° and 32° outside the KR 500 simulator's ranges: they are eased in,
    /// not refused), jump factor 2, stop after 25 implausible cycles (100 ms on KR C4),
    /// ASPos and AIPos within 2° of each other at a session start.
    pub fn new(model: &regler::Model, cycle_s: f64, ipoc_step: u64) -> SessionConfig {
        let (lo, hi) = model.range_arrays();
        SessionConfig {
            cycle_s,
            ipoc_step: ipoc_step.max(1),
            gap: Duration::from_secs_f64(DEFAULT_GAP_CYCLES as f64 * cycle_s),
            jump_cycles: DEFAULT_GAP_CYCLES,
            lock: Lock::AddressAndPort,
            robot: None,
            range_deg: std::array::from_fn(|i| (lo[i].to_degrees(), hi[i].to_degrees())),
            v_max_deg: std::array::from_fn(|i| model.joints[i].max_velocity.to_degrees()),
            range_margin_deg: regler::controller::RESET_MARGIN_DEG,
            jump_factor: 2.0,
            max_implausible: 25,
            start_tolerance_deg: 2.0,
        }
    }
}

/// What to do with a packet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Drop it (counted by the session).
    Drop(Dropped),
    /// Answer again with the last reply (same IPOC): no cycle.
    Resend,
    /// Answer with the last correction echoing this IPOC: no cycle (an extra packet).
    Hold,
    /// A new session: reset the controller at `reference` (deg) and answer a zero correction.
    Start {
        /// Reference axis angles (deg): ASPos, else AIPos.
        reference: [f64; 6],
    },
    /// One controller cycle with the measurement; `skipped`: robot cycles skipped since the
    /// last one (their packets never came: restart from rest); `t`: session time (s).
    Cycle {
        /// Robot cycles skipped since the last cycle.
        skipped: u64,
        /// Session time (s).
        t: f64,
    },
    /// One braking cycle from the controller's own set-point (the measurement is not used);
    /// `skipped` as for [`Verdict::Cycle`].
    Brake {
        /// Robot cycles skipped since the last cycle.
        skipped: u64,
        /// Session time (s).
        t: f64,
    },
    /// Stay at rest: answer the last correction, no controller cycle (a session that began
    /// with an implausible measurement and never ran a cycle).
    Rest,
}

/// Why a packet was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dropped {
    /// Not from the robot's address.
    Address,
    /// From the locked address on another port (or from another address) during a session.
    Lock,
    /// Older IPOC than the last one seen.
    Stale,
    /// An IPOC reset or jump not yet confirmed by the next packet (no reply).
    Unconfirmed,
    /// The session was refused at its start ([`State::Refused`]): no reply.
    Refused,
}

/// Counters of a session's rules (over all sessions).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SessionCounters {
    /// Sessions started.
    pub sessions: u64,
    /// Packets from another address than the robot's.
    pub wrong_address: u64,
    /// Packets from another sender than the session's locked one.
    pub wrong_sender: u64,
    /// Older IPOCs dropped.
    pub stale: u64,
    /// Repeated IPOCs answered again.
    pub repeated: u64,
    /// Extra packets within one robot cycle (answered, no cycle).
    pub extra: u64,
    /// Cycles after skipped robot cycles.
    pub skipped: u64,
    /// Implausible measurements.
    pub implausible: u64,
    /// Sessions the daemon told to stop.
    pub stops: u64,
    /// IPOC resets or jumps not answered, waiting for the next packet.
    pub unconfirmed: u64,
    /// Of those, strays: the next packet continued the old session.
    pub strays: u64,
    /// Of those, confirmed by the next packet: the IPOC re-based, the session and its
    /// reference kept.
    pub rebased: u64,
    /// Packets not answered because their session was refused at its start.
    pub refused: u64,
}

/// Most transitions kept (the first ones; all are logged to stderr).
pub const MAX_TRANSITIONS: usize = 256;

/// Number of IPOC steps from which the step per cycle is detected.
const STEP_SAMPLES: usize = 8;

/// The session state machine. Allocation-free after construction.
#[derive(Clone, Debug)]
pub struct Session {
    cfg: SessionConfig,
    state: State,
    sender: Option<SocketAddr>,
    last_sender: Option<SocketAddr>,
    last_heard: Option<Instant>,
    /// Highest IPOC seen in the session (repeat and stale rules).
    last_seen: u64,
    /// IPOC of the last controller cycle (one cycle per robot cycle).
    last_cycle: u64,
    session_number: Option<i64>,
    /// An IPOC reset or jump waiting for confirmation: its IPOC and reason.
    pending: Option<(u64, Reason)>,
    /// First IPOC of the session and its arrival.
    first: Option<(u64, Instant)>,
    steps: [u64; STEP_SAMPLES],
    n_steps: usize,
    step: u64,
    t: f64,
    /// Last plausible measurement (deg) and its IPOC.
    last_plausible: Option<([f64; 6], u64)>,
    implausible_run: u32,
    /// The session ran a controller cycle (braking makes sense).
    ran: bool,
    /// The IPOC step per robot cycle is known.
    detected: bool,
    /// Newer packets since the session's first (for the robot's cycle).
    packets: u64,
    /// Counters.
    pub counters: SessionCounters,
    transitions: Vec<Transition>,
}

/// The fields of a robot packet the session reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PacketView {
    /// IPOC.
    pub ipoc: u64,
    /// Measured axes (deg).
    pub aipos: [f64; 6],
    /// Axis set-points (deg), if sent.
    pub aspos: Option<[f64; 6]>,
    /// Session number, if configured and sent.
    pub session: Option<i64>,
}

impl Session {
    /// A session machine in state Idle.
    pub fn new(cfg: SessionConfig) -> Session {
        let step = cfg.ipoc_step.max(1);
        Session {
            cfg,
            state: State::Idle,
            sender: None,
            last_sender: None,
            last_heard: None,
            last_seen: 0,
            last_cycle: 0,
            session_number: None,
            pending: None,
            first: None,
            steps: [0; STEP_SAMPLES],
            n_steps: 0,
            step,
            t: 0.0,
            last_plausible: None,
            implausible_run: 0,
            ran: false,
            detected: false,
            packets: 0,
            counters: SessionCounters::default(),
            transitions: Vec::with_capacity(MAX_TRANSITIONS),
        }
    }

    /// Current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The robot is to be told to stop (the stop flag of the reply).
    pub fn stop_requested(&self) -> bool {
        self.state == State::Ended
    }

    /// End the session: brake to rest, then tell the robot to stop (e.g. the daemon is
    /// shutting down). Nothing happens without an active session.
    pub fn end(&mut self, reason: Reason) -> Option<Transition> {
        if matches!(self.state, State::Idle | State::Ended | State::Refused) {
            return None;
        }
        Some(self.go(State::Ended, self.last_seen, reason))
    }

    /// IPOC units per robot cycle in use (detected, else configured).
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The sender of the last session (also after it ended).
    pub fn last_sender(&self) -> Option<SocketAddr> {
        self.last_sender
    }

    /// The transitions so far (the first [`MAX_TRANSITIONS`]).
    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }

    /// A session is active (not Idle).
    pub fn active(&self) -> bool {
        self.state != State::Idle
    }

    /// Time since the last packet of the session's sender (stale, unanswered and refused ones
    /// too: a robot that still sends has not stopped its RSI program).
    pub fn silence(&self, now: Instant) -> Option<Duration> {
        self.last_heard.map(|t| now.saturating_duration_since(t))
    }

    fn go(&mut self, to: State, ipoc: u64, reason: Reason) -> Transition {
        let tr = Transition { ipoc, from: self.state, to, reason };
        self.state = to;
        if self.transitions.len() < MAX_TRANSITIONS {
            self.transitions.push(tr);
        }
        tr
    }

    /// Called without a packet (e.g. on a receive timeout): ends a session silent for longer
    /// than the gap. Returns the transition, if any.
    pub fn on_timeout(&mut self, now: Instant) -> Option<Transition> {
        let silence = self.silence(now)?;
        if self.active() && silence > self.cfg.gap {
            let ms = silence.as_millis() as u64;
            self.sender = None;
            return Some(self.go(State::Idle, 0, Reason::Silence { ms }));
        }
        None
    }

    /// Check the sender before parsing: None if it may be served, else why not.
    pub fn check_sender(&mut self, now: Instant, from: SocketAddr) -> Option<Dropped> {
        if self.cfg.robot.is_some_and(|ip| ip != from.ip()) {
            self.counters.wrong_address += 1;
            return Some(Dropped::Address);
        }
        let over = self.silence(now).is_none_or(|s| s > self.cfg.gap);
        match self.sender {
            Some(s) if !over => {
                let same = match self.cfg.lock {
                    Lock::AddressAndPort => s == from,
                    Lock::Address => s.ip() == from.ip(),
                };
                if same {
                    None
                } else {
                    self.counters.wrong_sender += 1;
                    Some(Dropped::Lock)
                }
            }
            _ => None,
        }
    }

    /// Judge one parsed packet of an accepted sender (after [`Session::check_sender`]).
    /// `log` receives every transition.
    pub fn on_packet(&mut self, now: Instant, from: SocketAddr, p: &PacketView, mut log: impl FnMut(&Transition)) -> Verdict {
        let mut new_session = None;
        if let Some(s) = self.silence(now) {
            if self.active() && s > self.cfg.gap {
                new_session = Some(Reason::Silence { ms: s.as_millis() as u64 });
            }
        }
        if !self.active() && new_session.is_none() {
            new_session = Some(if self.counters.sessions == 0 {
                Reason::FirstPacket
            } else {
                Reason::Silence { ms: self.silence(now).map_or(0, |s| s.as_millis() as u64) }
            });
        }
        // Every packet of the sender is a sign of life, answered or not: only a robot that has
        // gone quiet for the gap has stopped its RSI program (its late-packet limit), and only
        // then may a new reference be taken.
        self.last_heard = Some(now);
        if new_session.is_none() {
            if let (Some(old), Some(new)) = (self.session_number, p.session) {
                if old != new {
                    new_session = Some(Reason::SessionNumber { from: old, to: new });
                }
            }
        }
        if new_session.is_none() && self.state == State::Refused {
            // The robot still runs the refused session: answer nothing until it goes silent.
            self.counters.refused += 1;
            return Verdict::Drop(Dropped::Refused);
        }
        let jump = self.cfg.jump_cycles.saturating_mul(self.step);
        if new_session.is_none() {
            let mut rebased = false;
            if let Some((at, reason)) = self.pending {
                if p.ipoc > at && p.ipoc - at <= jump {
                    // The odd IPOC is continued, without a silence and under the same session
                    // number: the robot's RSI program runs on with its reference (a new one
                    // is taken only after the robot really restarted). Re-base the IPOC: the
                    // unanswered packet at `at` was a robot cycle (in which the robot held: the
                    // responder counts it), on the session clock too.
                    self.pending = None;
                    self.counters.rebased += 1;
                    self.last_seen = at;
                    self.last_cycle = at;
                    if self.ran {
                        self.t += self.cfg.cycle_s;
                    }
                    if let Some((q, _)) = self.last_plausible {
                        self.last_plausible = Some((q, at.saturating_sub(self.step)));
                    }
                    rebased = true;
                    if !self.detected {
                        // Measure the IPOC step again from the re-based IPOC.
                        let cycle = Duration::from_secs_f64(self.cfg.cycle_s);
                        self.first = Some((at, now.checked_sub(cycle).unwrap_or(now)));
                        self.n_steps = 0;
                        self.packets = 0;
                    }
                    log(&self.go(self.state, at, reason));
                }
            }
            let odd = if rebased {
                None
            } else if p.ipoc == self.last_seen {
                self.counters.repeated += 1;
                return Verdict::Resend;
            } else if p.ipoc < self.last_seen {
                if self.last_seen - p.ipoc <= jump {
                    self.counters.stale += 1;
                    return Verdict::Drop(Dropped::Stale);
                }
                Some(Reason::IpocReset { from: self.last_seen, to: p.ipoc })
            } else if p.ipoc - self.last_seen > jump {
                Some(Reason::IpocJump { from: self.last_seen, to: p.ipoc })
            } else {
                None
            };
            if let Some(reason) = odd {
                self.pending = Some((p.ipoc, reason));
                self.counters.unconfirmed += 1;
                return Verdict::Drop(Dropped::Unconfirmed);
            }
            if !rebased && self.pending.take().is_some() {
                self.counters.strays += 1;
            }
        }
        if p.session.is_some() {
            self.session_number = p.session;
        }
        if let Some(reason) = new_session {
            return self.begin(now, from, p, reason, &mut log);
        }
        // A newer IPOC within the jump bound.
        self.record_step(now, p.ipoc - self.last_seen, &mut log);
        self.last_seen = p.ipoc;
        let since_cycle = p.ipoc - self.last_cycle;
        if since_cycle < self.step {
            // An extra packet (before the step is known: by the configured step).
            self.counters.extra += 1;
            return Verdict::Hold;
        }
        self.last_cycle = p.ipoc;
        // Until the step per robot cycle is known the session stays at rest: which packets
        // are robot cycles is not yet known.
        let mut skipped = 0;
        if self.detected {
            let cycles = since_cycle / self.step;
            // The session clock starts with the first cycle (t = 0 there).
            if self.ran {
                self.t += (cycles * self.step) as f64 * self.unit_s();
            }
            skipped = cycles - 1;
            if skipped > 0 {
                self.counters.skipped += 1;
            }
            if self.state == State::Ended {
                return self.brake_or_rest(skipped);
            }
        }
        match self.plausibility(&p.aipos, p.ipoc) {
            None => {
                self.last_plausible = Some((p.aipos, p.ipoc));
                self.implausible_run = 0;
                if self.state == State::Holding {
                    let to = if self.detected { State::Running } else { State::Starting };
                    log(&self.go(to, p.ipoc, Reason::PlausibleAgain));
                }
                if !self.detected {
                    return Verdict::Rest;
                }
                self.ran = true;
                Verdict::Cycle { skipped, t: self.t }
            }
            Some(why) => self.implausible(p.ipoc, why, skipped, &mut log),
        }
    }

    fn unit_s(&self) -> f64 {
        self.cfg.cycle_s / self.step as f64
    }

    fn begin(&mut self, now: Instant, from: SocketAddr, p: &PacketView, reason: Reason, log: &mut impl FnMut(&Transition)) -> Verdict {
        self.counters.sessions += 1;
        self.last_sender = Some(from);
        self.first = Some((p.ipoc, now));
        self.pending = None;
        self.sender = Some(from);
        self.last_seen = p.ipoc;
        self.last_cycle = p.ipoc;
        self.n_steps = 0;
        self.packets = 0;
        self.step = self.cfg.ipoc_step.max(1);
        self.t = 0.0;
        self.implausible_run = 0;
        self.ran = false;
        self.detected = false;
        self.last_plausible = None;
        let reference = p.aspos.unwrap_or(p.aipos);
        log(&self.go(State::Starting, p.ipoc, reason));
        let tol = self.cfg.start_tolerance_deg;
        let mismatch = p.aspos.and_then(|a| {
            (0..6)
                .find(|&i| (a[i] - p.aipos[i]).abs() > tol)
                .map(|i| Implausible::StartMismatch { axis: i, diff_deg: (a[i] - p.aipos[i]).abs() })
        });
        if let Some(why) = mismatch {
            // Not standing at its start: the robot's RSI reference is not known, and a zero
            // correction could move it there. Answer nothing (the robot holds, HOLDON, and
            // stops at its late-packet limit) until it goes silent.
            self.counters.implausible += 1;
            self.counters.refused += 1;
            log(&self.go(State::Refused, p.ipoc, Reason::Implausible(why)));
            return Verdict::Drop(Dropped::Refused);
        }
        let why = self.plausibility(&p.aipos, p.ipoc).or_else(|| self.outside_range(&reference));
        match why {
            None => self.last_plausible = Some((p.aipos, p.ipoc)),
            Some(why) => {
                // Begin at rest and stay there: the controller is reset at the reference and
                // every cycle brakes until the measurement is plausible, or the stop.
                self.counters.implausible += 1;
                self.implausible_run = 1;
                log(&self.go(State::Holding, p.ipoc, Reason::Implausible(why)));
            }
        }
        Verdict::Start { reference }
    }

    fn record_step(&mut self, now: Instant, d: u64, log: &mut impl FnMut(&Transition)) {
        if self.n_steps >= STEP_SAMPLES || d == 0 {
            return;
        }
        self.steps[self.n_steps] = d;
        self.n_steps += 1;
        self.packets += 1;
        let Some((ipoc0, t0)) = self.first else { return };
        let elapsed = now.saturating_duration_since(t0).as_secs_f64();
        if self.n_steps < STEP_SAMPLES {
            return;
        }
        if elapsed < (STEP_SAMPLES as f64 - 0.5) * self.cfg.cycle_s {
            // Packets faster than the robot's clock (a backlog): wait for more time. Half a
            // cycle short counts as on time: the steps span exactly STEP_SAMPLES cycles, and
            // the arrivals' jitter (µs with the kernel's stamps) must not decide the cycle
            // the session starts running in.
            self.n_steps -= 1;
            return;
        }
        // IPOC units per robot cycle from the robot's IPOC rate over the arrival time, and
        // the most frequent step (ties: the smaller); the rate is immune to extra packets.
        let by_rate = (((self.last_seen + d - ipoc0) as f64 / elapsed) * self.cfg.cycle_s).round().max(1.0) as u64;
        let mut mode = (0usize, u64::MAX);
        for &x in &self.steps {
            let n = self.steps.iter().filter(|&&y| y == x).count();
            if n > mode.0 || (n == mode.0 && x < mode.1) {
                mode = (n, x);
            }
        }
        let configured = self.cfg.ipoc_step.max(1);
        self.detected = true;
        // The robot's cycle from the packet arrivals: another cycle than configured (a 12 ms
        // `#IPO` robot under a 4 ms daemon, or the reverse) would make every cycle count as
        // skipped or as extra. Refuse it before any motion, naming the flag.
        let interval = elapsed / self.packets as f64;
        let ratio = interval / self.cfg.cycle_s;
        if ratio > 1.6 || (ratio < 0.625 && by_rate != configured) {
            let reason = Reason::CycleMismatch {
                measured_us: (interval * 1e6).round() as u64,
                configured_us: (self.cfg.cycle_s * 1e6).round() as u64,
            };
            self.counters.stops += 1;
            log(&self.go(State::Ended, self.last_seen + d, reason));
            return;
        }
        // Another step than configured is used only when the rate and the steps agree.
        self.step = if by_rate != configured && by_rate == mode.1 { by_rate } else { configured };
        let reason = Reason::StepDetected { step: if by_rate == configured { configured } else { by_rate }, configured };
        let to = if self.state == State::Starting { State::Running } else { self.state };
        log(&self.go(to, self.last_seen + d, reason));
    }

    fn outside_range(&self, q: &[f64; 6]) -> Option<Implausible> {
        let m = self.cfg.range_margin_deg;
        (0..6).find_map(|i| {
            let (lo, hi) = self.cfg.range_deg[i];
            let ok = q[i] >= lo - m && q[i] <= hi + m;
            (!ok).then_some(Implausible::OutsideRange { axis: i, value_deg: q[i] })
        })
    }

    fn plausibility(&self, q: &[f64; 6], ipoc: u64) -> Option<Implausible> {
        if let Some(why) = self.outside_range(q) {
            return Some(why);
        }
        let (last, at) = self.last_plausible?;
        let dt = (ipoc.saturating_sub(at)) as f64 * self.unit_s();
        (0..6).find_map(|i| {
            let step = (q[i] - last[i]).abs();
            let allowed = self.cfg.jump_factor * self.cfg.v_max_deg[i] * dt + 0.01;
            (step > allowed).then_some(Implausible::Jump { axis: i, step_deg: step, allowed_deg: allowed })
        })
    }

    fn implausible(&mut self, ipoc: u64, why: Implausible, skipped: u64, log: &mut impl FnMut(&Transition)) -> Verdict {
        self.counters.implausible += 1;
        self.implausible_run += 1;
        if self.state != State::Holding {
            log(&self.go(State::Holding, ipoc, Reason::Implausible(why)));
        }
        if self.implausible_run >= self.cfg.max_implausible {
            self.counters.stops += 1;
            log(&self.go(State::Ended, ipoc, Reason::StopSent { cycles: self.implausible_run }));
        }
        self.brake_or_rest(skipped)
    }

    fn brake_or_rest(&self, skipped: u64) -> Verdict {
        if self.ran {
            Verdict::Brake { skipped, t: self.t }
        } else {
            Verdict::Rest
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> SessionConfig {
        SessionConfig::new(&regler::Model::kr500(), 0.004, 4)
    }

    const ROBOT: &str = "10.0.0.2:6008";

    fn packet(ipoc: u64, q: [f64; 6]) -> PacketView {
        PacketView { ipoc, aipos: q, aspos: Some(q), session: None }
    }

    const Q: [f64; 6] = [0.0, -90.0, 60.0, 0.0, 30.0, 0.0];

    struct Run {
        s: Session,
        t0: Instant,
        log: Vec<Transition>,
    }

    impl Run {
        fn new(c: SessionConfig) -> Run {
            Run { s: Session::new(c), t0: Instant::now(), log: Vec::new() }
        }
        fn at(&mut self, ms: u64, ipoc: u64, q: [f64; 6]) -> Verdict {
            self.send(ms, ROBOT, packet(ipoc, q))
        }
        fn send(&mut self, ms: u64, from: &str, p: PacketView) -> Verdict {
            let now = self.t0 + Duration::from_millis(ms);
            let from: SocketAddr = from.parse().unwrap();
            if let Some(d) = self.s.check_sender(now, from) {
                return Verdict::Drop(d);
            }
            let log = &mut self.log;
            self.s.on_packet(now, from, &p, |t| log.push(*t))
        }
    }

    #[test]
    fn a_session_starts_at_rest_then_runs_one_cycle_per_robot_cycle() {
        let mut r = Run::new(cfg());
        assert_eq!(r.at(0, 1000, Q), Verdict::Start { reference: Q });
        // At rest until the step is known: 8 steps and 8 cycle times (the packet that
        // completes them runs the first cycle).
        for k in 1..=7u64 {
            assert_eq!(r.at(4 * k, 1000 + 4 * k, Q), Verdict::Rest, "{k}");
        }
        for k in 8..=30u64 {
            match r.at(4 * k, 1000 + 4 * k, Q) {
                Verdict::Cycle { skipped: 0, t } => assert!((t - 0.004 * (k - 8) as f64).abs() < 1e-12),
                v => panic!("cycle {k}: {v:?}"),
            }
        }
        assert_eq!(r.s.state(), State::Running);
        assert_eq!(r.log[0].reason, Reason::FirstPacket);
        assert_eq!(r.log[1].reason, Reason::StepDetected { step: 4, configured: 4 });
    }

    #[test]
    fn repeated_ipoc_is_answered_again_and_older_ones_are_dropped() {
        let mut r = Run::new(cfg());
        r.at(0, 1000, Q);
        r.at(4, 1004, Q);
        assert_eq!(r.at(5, 1004, Q), Verdict::Resend);
        assert_eq!(r.at(6, 1000, Q), Verdict::Drop(Dropped::Stale));
        assert_eq!(r.at(8, 1008, Q), Verdict::Rest);
        assert_eq!((r.s.counters.repeated, r.s.counters.stale), (1, 1));
    }

    #[test]
    fn extra_packets_within_a_robot_cycle_run_no_cycle() {
        let mut r = Run::new(cfg());
        r.at(0, 1000, Q);
        // Every robot cycle, two packets arrive with in-between IPOCs.
        for k in 1..=50u64 {
            let mut cycles = 0;
            for (ms, ip) in [(4 * k, 1000 + 4 * k), (4 * k + 1, 1000 + 4 * k + 1), (4 * k + 2, 1000 + 4 * k + 2)] {
                if matches!(r.at(ms, ip, Q), Verdict::Cycle { .. }) {
                    cycles += 1;
                }
            }
            assert!(cycles <= 1, "robot cycle {k}: {cycles} controller cycles");
            if k > 10 {
                assert_eq!(cycles, 1, "robot cycle {k}");
            }
        }
        assert_eq!(r.s.step(), 4, "the IPOC rate gives the step, whatever the extra packets");
    }

    #[test]
    fn a_stray_far_ahead_ipoc_is_not_answered_and_the_old_session_goes_on() {
        let mut r = Run::new(cfg());
        r.at(0, 1000, Q);
        for k in 1..10 {
            r.at(4 * k, 1000 + 4 * k, Q);
        }
        assert_eq!(r.at(40, 9_000_000, Q), Verdict::Drop(Dropped::Unconfirmed));
        // The real robot goes on: the same session, no new reference.
        assert!(matches!(r.at(41, 1040, Q), Verdict::Cycle { .. }));
        assert!(matches!(r.at(44, 1044, Q), Verdict::Cycle { .. }));
        assert_eq!((r.s.counters.sessions, r.s.counters.strays), (1, 1));
        // A stray reset (IPOC 0) likewise.
        assert_eq!(r.at(45, 0, Q), Verdict::Drop(Dropped::Unconfirmed));
        assert!(matches!(r.at(48, 1048, Q), Verdict::Cycle { .. }));
        assert_eq!((r.s.counters.sessions, r.s.counters.strays), (1, 2));
    }

    #[test]
    fn a_confirmed_ipoc_jump_or_reset_without_silence_keeps_the_session_and_its_reference() {
        let mut r = Run::new(cfg());
        r.at(0, 1000, Q);
        for k in 1..=10 {
            r.at(4 * k, 1000 + 4 * k, Q);
        }
        let q2 = [0.1, -90.0, 60.0, 0.0, 30.0, 0.0];
        // The robot's IPOC jumps ahead while its RSI program runs on: the odd packet is not
        // answered, the next one continues it: the same session, no new reference, one held
        // cycle.
        assert_eq!(r.at(44, 900_000, q2), Verdict::Drop(Dropped::Unconfirmed));
        assert!(matches!(r.at(48, 900_004, q2), Verdict::Cycle { skipped: 0, .. }), "{:?}", r.log);
        assert!(r.log.iter().any(|t| t.reason == Reason::IpocJump { from: 1040, to: 900_000 } && t.to == State::Running));
        // Back by a second (1000 ms), as a robot whose IPOC counter steps back.
        assert_eq!(r.at(52, 899_004, q2), Verdict::Drop(Dropped::Unconfirmed));
        assert!(matches!(r.at(56, 899_008, q2), Verdict::Cycle { skipped: 0, .. }));
        assert!(matches!(r.at(60, 899_012, q2), Verdict::Cycle { skipped: 0, .. }));
        assert!(r.log.iter().any(|t| t.reason == Reason::IpocReset { from: 900_004, to: 899_004 }));
        assert_eq!((r.s.counters.sessions, r.s.counters.rebased, r.s.counters.strays), (1, 2, 0));
        assert!(!r.log.iter().any(|t| t.to == State::Starting && t.ipoc > 1000), "no new session: {:?}", r.log);
        // The session clock runs on, a held cycle counted at each re-base: cycles at IPOC 1032
        // (t = 0), 1036, 1040, 900 004 (+2), 899 008 (+2), 899 012, 899 016: 8 cycles.
        match r.at(64, 899_016, q2) {
            Verdict::Cycle { t, .. } => assert!((t - 0.004 * 8.0).abs() < 1e-9, "{t}"),
            v => panic!("{v:?}"),
        }
    }

    #[test]
    fn a_robot_at_another_cycle_is_told_to_stop_before_any_motion() {
        // A 12 ms robot (IPOC +12 per packet) under a 4 ms daemon.
        let mut r = Run::new(cfg());
        assert!(matches!(r.at(0, 1000, Q), Verdict::Start { .. }));
        for k in 1..=20u64 {
            let v = r.at(12 * k, 1000 + 12 * k, Q);
            assert_eq!(v, Verdict::Rest, "{k}: never a cycle");
        }
        assert!(r.s.stop_requested());
        let why = r.log.iter().find(|t| matches!(t.reason, Reason::CycleMismatch { .. })).expect("a cycle mismatch");
        assert_eq!(why.reason, Reason::CycleMismatch { measured_us: 12_000, configured_us: 4_000 });
        assert!(why.reason.to_string().contains("--cycle kr-c2"), "{}", why.reason);
        // A 4 ms robot under a 12 ms daemon.
        let mut r = Run::new(SessionConfig::new(&regler::Model::kr500(), 0.012, 1));
        r.at(0, 0, Q);
        for k in 1..=40u64 {
            assert_eq!(r.at(4 * k, 4 * k, Q), Verdict::Rest, "{k}");
        }
        let why = r.log.iter().find(|t| matches!(t.reason, Reason::CycleMismatch { .. })).expect("a cycle mismatch");
        assert!(why.reason.to_string().contains("--cycle kr-c4"), "{}", why.reason);
    }

    #[test]
    fn silence_longer_than_the_gap_ends_a_session_and_the_next_packet_starts_one() {
        let mut r = Run::new(cfg());
        r.at(0, 1000, Q);
        r.at(4, 1004, Q);
        let q2 = [10.0, -80.0, 50.0, 0.0, 20.0, 0.0];
        // 600 ms later (gap 500 ms), a rising IPOC: a new session with a fresh reference.
        assert_eq!(r.at(604, 1604, q2), Verdict::Start { reference: q2 });
        assert!(matches!(r.log.last().unwrap().reason, Reason::Silence { ms } if ms >= 500));
        // on_timeout ends it without a packet too.
        let later = r.t0 + Duration::from_millis(1200);
        assert_eq!(r.s.on_timeout(later).map(|t| t.to), Some(State::Idle));
    }

    #[test]
    fn stale_only_traffic_is_no_silence() {
        // A robot whose IPOC stepped back a little sends only stale packets: it still runs its
        // RSI program, so no new reference is taken however long that lasts (a zero correction
        // would throw it to its RSI start pose); only real silence ends the session.
        let mut r = Run::new(cfg());
        r.at(0, 5000, Q);
        for k in 1..250 {
            // Older than 5000 but within the jump bound (500): stale, not a reset.
            assert_eq!(r.at(4 * k, 4501 + k, Q), Verdict::Drop(Dropped::Stale), "{k}");
        }
        assert_eq!(r.s.counters.sessions, 1);
        assert!(r.s.on_timeout(r.t0 + Duration::from_millis(996 + 400)).is_none(), "400 ms after the last packet");
        // The robot goes quiet beyond the gap: the next packet starts a new session.
        assert!(matches!(r.at(996 + 600, 4800, Q), Verdict::Start { .. }));
        assert_eq!(r.s.counters.sessions, 2);
    }

    #[test]
    fn ipoc_plus_one_under_kr_c4_is_detected_and_the_clock_is_right() {
        let mut r = Run::new(cfg());
        r.at(0, 0, Q);
        let mut t_last = 0.0;
        for k in 1..=100u64 {
            if let Verdict::Cycle { t, .. } = r.at(4 * k, k, Q) {
                t_last = t;
            }
        }
        assert_eq!(r.s.step(), 1);
        assert!(r.log.iter().any(|t| t.reason == Reason::StepDetected { step: 1, configured: 4 }));
        assert!(r.log.iter().any(|t| t.reason.to_string().contains("WARNING")));
        // 100 robot cycles of 4 ms, less the few at rest before the step is known: about
        // 0.4 s (a 4× slow clock would give 0.1 s).
        assert!(t_last > 0.36 && t_last <= 0.4 + 1e-9, "{t_last}");
    }

    #[test]
    fn second_sender_on_the_same_address_is_refused_during_a_session() {
        let mut r = Run::new(cfg());
        r.at(0, 1000, Q);
        assert_eq!(r.send(2, "10.0.0.2:7000", packet(1004, Q)), Verdict::Drop(Dropped::Lock));
        assert_eq!(r.at(4, 1004, Q), Verdict::Rest);
        assert_eq!(r.s.counters.wrong_sender, 1);
        // Address-only lock accepts it.
        let mut c = cfg();
        c.lock = Lock::Address;
        let mut r = Run::new(c);
        r.at(0, 1000, Q);
        assert_eq!(r.send(4, "10.0.0.2:7000", packet(1004, Q)), Verdict::Rest);
    }

    #[test]
    fn implausible_measurements_brake_and_stop_after_n() {
        let mut r = Run::new(cfg());
        r.at(0, 1000, Q);
        for k in 1..10 {
            r.at(4 * k, 1000 + 4 * k, Q);
        }
        for (i, bad) in [1e308, 720.0, -3600.0].into_iter().enumerate() {
            let mut q = Q;
            q[i] = bad;
            assert!(matches!(r.at(40 + 4 * i as u64, 1040 + 4 * i as u64, q), Verdict::Brake { .. }));
        }
        assert_eq!(r.s.state(), State::Holding);
        // Plausible again: running.
        assert!(matches!(r.at(52, 1052, Q), Verdict::Cycle { .. }));
        assert_eq!(r.s.state(), State::Running);
        // A jump of 5° in one cycle (A1 allows 2 × v_max × 4 ms): braking.
        let mut q = Q;
        q[0] += 5.0;
        assert!(matches!(r.at(56, 1056, q), Verdict::Brake { .. }));
        assert!(matches!(r.log.last().unwrap().reason, Reason::Implausible(Implausible::Jump { axis: 0, .. })));
        // 720° for 25 cycles in a row: stop.
        let mut q = Q;
        q[3] = 720.0;
        for k in 1..25u64 {
            let v = r.at(56 + 4 * k, 1056 + 4 * k, q);
            assert!(matches!(v, Verdict::Brake { .. }), "{k}: {v:?}");
        }
        assert_eq!(r.s.state(), State::Ended);
        assert!(r.s.stop_requested());
        assert!(matches!(r.log.last().unwrap().reason, Reason::StopSent { cycles: 25 }));
        assert!(matches!(r.at(200, 1200, Q), Verdict::Brake { .. }), "ended: braking until silence");
    }

    #[test]
    fn a_start_far_outside_the_range_is_refused_and_one_within_the_margin_eased_in() {
        let mut r = Run::new(cfg());
        // KUKA home: A3 = 90° (12° outside the range [-30, 78]): accepted, eased in by the
        // controller.
        let home = [0.0, -90.0, 90.0, 0.0, 0.0, 0.0];
        assert_eq!(r.at(0, 1000, home), Verdict::Start { reference: home });
        for k in 1..=7 {
            assert_eq!(r.at(4 * k, 1000 + 4 * k, home), Verdict::Rest);
        }
        assert!(matches!(r.at(32, 1032, home), Verdict::Cycle { .. }));
        // A start with A5 = 150° (92° outside): held at rest, then stopped.
        let mut r = Run::new(cfg());
        let far = [0.0, -90.0, 60.0, 0.0, 150.0, 0.0];
        assert!(matches!(r.at(0, 1000, far), Verdict::Start { .. }));
        assert_eq!(r.s.state(), State::Holding);
        for k in 1..30 {
            assert_eq!(r.at(4 * k, 1000 + 4 * k, far), Verdict::Rest, "never moved");
        }
        assert!(r.s.stop_requested());
    }

    #[test]
    fn a_start_with_aspos_far_from_aipos_is_not_answered_until_the_robot_goes_silent() {
        let mut r = Run::new(cfg());
        let mut p = packet(1000, Q);
        let mut a = Q;
        a[1] += 5.0;
        p.aspos = Some(a);
        assert_eq!(r.send(0, ROBOT, p), Verdict::Drop(Dropped::Refused));
        assert_eq!(r.s.state(), State::Refused);
        assert!(matches!(r.log.last().unwrap().reason, Reason::Implausible(Implausible::StartMismatch { axis: 1, .. })));
        for k in 1..50u64 {
            p.ipoc = 1000 + 4 * k;
            assert_eq!(r.send(4 * k, ROBOT, p), Verdict::Drop(Dropped::Refused), "{k}");
        }
        // The robot stopped (its late-packet limit) and starts again, standing at its start.
        assert!(matches!(r.at(200 + 600, 5000, Q), Verdict::Start { .. }));
        assert_eq!(r.s.counters.refused, 50);
    }

    #[test]
    fn a_new_session_number_starts_a_new_session() {
        let mut r = Run::new(cfg());
        let mut p = packet(1000, Q);
        p.session = Some(1);
        assert!(matches!(r.send(0, ROBOT, p), Verdict::Start { .. }));
        p.ipoc = 1004;
        assert_eq!(r.send(4, ROBOT, p), Verdict::Rest, "the same number: the same session");
        // The robot restarted RSI within the gap, IPOC only 10 cycles on: the number tells.
        p.session = Some(2);
        p.ipoc = 1044;
        assert!(matches!(r.send(44, ROBOT, p), Verdict::Start { .. }));
        assert!(r.log.iter().any(|t| t.reason == Reason::SessionNumber { from: 1, to: 2 }));
        assert_eq!(r.s.counters.sessions, 2);
    }
}
