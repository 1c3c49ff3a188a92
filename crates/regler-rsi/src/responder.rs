//! The daemon's answer to one robot packet, without a socket: the session machine's verdict
//! turned into a controller cycle (or a hold, a brake, a resend) and the correction the reply
//! carries. [`crate::daemon`] wraps it in the socket loop; tests and the soak drive it with
//! scripted robots and a simulated clock.
//!
//! What the robot is sent, and why:
//! * **Absolute corrections** are relative to the session's reference, taken once at a real
//!   session start ([`crate::session`]): an IPOC that steps back or ahead while RSI runs keeps
//!   the reference, so no reply ever means "back to the RSI start pose" to a running robot.
//! * **A reply the robot did not apply** (its `Delay` rose) or a robot cycle whose packet
//!   never came: the robot held its set-point (HOLDON). The controller continues from the held
//!   set-point with the velocity the servo can still have: the last set-point velocity braked
//!   by the acceleration limits over the held cycles ([`regler::Controller::resume_at`]).
//! * **Never two steps at once, whatever the inference**: which of our replies the robot applied
//!   is inferred from its `Delay` and the IPOCs, and garbled or stray packets can mislead that
//!   inference. So the responder also keeps, per axis, the span of set-points the robot may
//!   hold (one point while the inference is certain; the older and the newer set-point when
//!   it is not, e.g. a garbled IPOC and a lost reply in one interval, or a `Delay` that went
//!   down) and never sends a set-point farther than one velocity limit's step from any point
//!   of it: the robot's applied set-point moves by at most v_max·Ts per cycle even where the
//!   inference guessed wrong. Sessions whose packets carry no `Delay` give nothing to check:
//!   there the inference is trusted (our robot files send `Delay`).
//! * **Stop in a safe order**: when the session ends (implausible measurements, a cycle
//!   mismatch, the daemon shutting down) the set-point is braked to rest within the limits
//!   first, and the stop flag (`ExitMoveCorr` on the robot: it leaves sensor-guided motion at
//!   that instant) is raised only once the set-point stands still.
//! * **A slow first approach**: each session starts at a fraction of the joints' velocity and
//!   acceleration limits (`approach`, default 10 %); once the cabin is within 10 mm and 1° of
//!   the desired pose the full limits apply. A desired pose that moves faster than the slow
//!   approach allows is never reached: when the approach has not closed in for 1 s, the limits
//!   ramp up to 100 % in 2 s instead.

use crate::protocol::CorrectionMode;
use crate::session::{Dropped, PacketView, Reason, Session, SessionConfig, State, Transition, Verdict};
use nalgebra::Vector6;
use regler::controller::{ControllerConfig, CycleInput};
use regler::kinematics::Joints;
use regler::{Controller, Model};
use std::net::SocketAddr;
use std::time::Instant;

/// A desired pose and its rate (m, rad; m/s, rad/s).
pub type Desired = (Vector6<f64>, Vector6<f64>);

/// Position (m) and orientation (rad) error from the desired pose within which the approach
/// counts as arrived (10 mm, 1°).
pub const APPROACH_ARRIVED: (f64, f64) = (0.010, 0.0174533);
/// Time (s) without closing in on the desired pose after which the slow approach gives way.
pub const APPROACH_STALL_S: f64 = 1.0;
/// Time (s) over which the limits then ramp from the approach fraction to 100 %.
pub const APPROACH_RAMP_S: f64 = 2.0;

/// The robot packet fields the responder reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Packet {
    /// The session machine's view (IPOC, AIPos, ASPos, session number).
    pub view: PacketView,
    /// The robot's late-packet counter, if sent.
    pub delay: Option<u64>,
}

/// What to send: the correction (deg) echoing the packet's IPOC, and the stop flag.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Answer {
    /// Axis corrections (deg), absolute or relative as configured.
    pub ak: [f64; 6],
    /// Raise the stop flag.
    pub stop: bool,
    /// What this packet ran.
    pub kind: AnswerKind,
}

/// What a packet ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnswerKind {
    /// The first packet of a session (zero correction).
    Start,
    /// At rest (a session's first packets, or a session that never moved).
    Rest,
    /// One controller cycle toward the desired pose.
    Cycle,
    /// One braking cycle (no fresh pose, an implausible measurement, or the session ending).
    Brake,
    /// An extra packet within one robot cycle: the last correction, no cycle.
    Hold,
    /// A repeated IPOC: the same reply again.
    Resend,
}

/// One answered packet's record for the log (angles deg).
#[derive(Clone, Copy, Debug)]
pub struct CycleRecord {
    /// Session time (s; NaN at rest).
    pub t: f64,
    /// Set-point (deg).
    pub setpoint: [f64; 6],
    /// Desired pose, if one was followed.
    pub desired: Option<Vector6<f64>>,
    /// A braking cycle.
    pub braking: bool,
    /// The desired pose was out of reach (followed as closely as the limits allow).
    pub out_of_reach: bool,
}

/// Counters of the responder (over all sessions).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ResponderCounters {
    /// Controller cycles run (normal and braking).
    pub cycles: u64,
    /// Packets answered at rest without a cycle.
    pub resting: u64,
    /// Sessions started.
    pub starts: u64,
    /// Sessions whose reference the controller refused (answered at rest throughout).
    pub refused_starts: u64,
    /// Cycles after which the robot's Delay counter rose (the robot held its set-point).
    pub delayed: u64,
    /// Cycles run as braking.
    pub braking: u64,
    /// Controller faults flagged (NaN/∞ input).
    pub faults: u64,
    /// Cycles whose desired pose was out of reach.
    pub out_of_reach: u64,
    /// Stop flags sent.
    pub stop_replies: u64,
    /// Set-points held back to one velocity step from every set-point the robot may hold
    /// (the inference of applied replies was uncertain).
    pub guarded: u64,
    /// Controller cycles on packets without a `Delay` (which replies the robot applied is
    /// then unknown).
    pub without_delay: u64,
}

/// What the robot has applied: the set-point of our last reply and the newest set-point known
/// applied (a later packet without a Delay rise confirms a reply).
#[derive(Clone, Copy)]
struct Applied {
    last_sent: Joints,
    /// The set-point velocity with which `last_sent` was reached.
    last_sent_v: Joints,
    confirmed: Joints,
    confirmed_v: Joints,
}

impl Applied {
    fn at_rest(q: Joints) -> Applied {
        Applied { last_sent: q, last_sent_v: Joints::zeros(), confirmed: q, confirmed_v: Joints::zeros() }
    }
}

/// Per axis, the interval of set-points (rad) the robot may hold.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Span {
    lo: Joints,
    hi: Joints,
}

impl Span {
    fn at(q: Joints) -> Span {
        Span { lo: q, hi: q }
    }

    /// The span that also holds `q`.
    fn with(self, q: Joints) -> Span {
        Span { lo: self.lo.zip_map(&q, f64::min), hi: self.hi.zip_map(&q, f64::max) }
    }

    /// `q` moved, per axis, to within `step` of every point of the span (the middle where the
    /// span is wider than two steps, which it never is: each point sent is within one step).
    fn reach(&self, q: &Joints, step: &Joints) -> Joints {
        Joints::from_fn(|i, _| {
            let (from, to) = (self.hi[i] - step[i], self.lo[i] + step[i]);
            if from <= to {
                q[i].clamp(from, to)
            } else {
                0.5 * (from + to)
            }
        })
    }
}

/// How far inside one velocity step the span guard keeps a set-point (rad; 3·10⁻⁶°: the
/// replies carry 6 decimals of a degree).
const SPAN_MARGIN: f64 = 3e-6 * std::f64::consts::PI / 180.0;

/// The approach phase of a session.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Approach {
    /// At the approach fraction of the limits; `best`: the smallest distance to the desired
    /// pose so far (m, with 1° counted as 10 mm), `since`: seconds without closing in on it.
    Slow { best: f64, since: f64 },
    /// The slow approach stopped closing in: the limits ramp up to 100 %.
    Ramp,
    /// Full speed.
    Done,
}

/// The per-packet logic of the daemon. Allocation-free per packet after construction.
pub struct Responder {
    ctl: Controller,
    session: Session,
    mode: CorrectionMode,
    approach_fraction: f64,
    approach: Approach,
    /// Answer every packet with the session's reference (no motion): a link test.
    hold_only: bool,
    /// The controller refused this session's reference (beyond its margin outside a range,
    /// with a session margin wider than it): every cycle is answered at rest.
    start_refused: bool,
    /// Session reference (rad), last set-point (rad), last correction (deg).
    q0: Joints,
    prev_set: Joints,
    last_ak: [f64; 6],
    last_sent: [f64; 6],
    last_stop: bool,
    /// The robot's last `Delay` (kept across packets without one) and whether the session's
    /// packets carry it.
    last_delay: Option<u64>,
    delay_seen: bool,
    applied: Applied,
    /// Where the robot may stand before our last reply: one point while the replies applied
    /// are known, the hull of the candidates when not.
    span: Span,
    out_of_reach: bool,
    /// Arrival of the last packet of the session's sender.
    last_arrival: Option<Instant>,
    /// Robot cycles since the last cycle whose packet was dropped unanswered (stale: an IPOC
    /// that stepped back; unconfirmed: an IPOC reset or jump), each a cycle in which the robot
    /// held.
    unanswered: u64,
    /// Arrival of the packet of the last controller cycle (or answer at rest).
    last_cycle_arrival: Option<Instant>,
    /// Arrival of the last packet counted in `unanswered`.
    last_unanswered: Option<Instant>,
    /// A robot cycle was answered with the last set-point again (a repeated IPOC, an extra
    /// packet, a packet at rest) since the last controller cycle: which reply the robot
    /// applied is then uncertain.
    resent_as_cycle: bool,
    /// Counters.
    pub counters: ResponderCounters,
}

impl Responder {
    /// A responder for `model` and `controller`, with session rules `session`, correction
    /// `mode`, and the first approach of each session at `approach` (0.01–1) of the limits.
    pub fn new(
        model: Model,
        controller: ControllerConfig,
        session: SessionConfig,
        mode: CorrectionMode,
        approach: f64,
    ) -> Result<Responder, regler::controller::ConfigError> {
        let ctl = Controller::new(model, controller)?;
        Ok(Responder {
            ctl,
            session: Session::new(session),
            mode,
            approach_fraction: regler::controller::speed_fraction(approach),
            approach: Approach::Done,
            hold_only: false,
            start_refused: false,
            q0: Joints::zeros(),
            prev_set: Joints::zeros(),
            last_ak: [0.0; 6],
            last_sent: [0.0; 6],
            last_stop: false,
            last_delay: None,
            delay_seen: false,
            applied: Applied::at_rest(Joints::zeros()),
            span: Span::at(Joints::zeros()),
            out_of_reach: false,
            last_arrival: None,
            unanswered: 0,
            last_unanswered: None,
            last_cycle_arrival: None,
            resent_as_cycle: false,
            counters: ResponderCounters::default(),
        })
    }

    /// A link test: every packet is judged by the session's rules as usual but answered with
    /// the correction of the session's start (the robot does not move).
    pub fn hold_only(mut self) -> Responder {
        self.hold_only = true;
        self
    }

    /// Hold (answer with the session's reference, no motion) or not: the daemon holds until
    /// the operator's go.
    pub fn set_hold(&mut self, hold: bool) {
        self.hold_only = hold;
    }

    /// Every packet is answered with the held correction ([`Responder::hold_only`]).
    pub fn holding(&self) -> bool {
        self.hold_only
    }

    /// The session machine.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Mutable session machine (timeouts).
    pub fn session_mut(&mut self) -> &mut Session {
        &mut self.session
    }

    /// The fraction of the limits in force (below 1 during a session's approach).
    pub fn speed_fraction(&self) -> f64 {
        self.ctl.speed_fraction()
    }

    /// The last desired pose was out of reach.
    pub fn out_of_reach(&self) -> bool {
        self.out_of_reach
    }

    /// The last reply carried the stop flag.
    pub fn stop_sent(&self) -> bool {
        self.last_stop
    }

    /// End the session: brake to rest, then raise the stop flag (the daemon is shutting
    /// down). Returns the transition, if a session was active.
    pub fn shut_down(&mut self) -> Option<Transition> {
        self.session.end(Reason::Shutdown)
    }

    /// Check the sender before parsing ([`Session::check_sender`]).
    pub fn check_sender(&mut self, now: Instant, from: SocketAddr) -> Option<Dropped> {
        self.session.check_sender(now, from)
    }

    fn at_rest(&self) -> bool {
        self.ctl.last_setpoint().is_none_or(|(_, v)| v.iter().all(|&x| x == 0.0))
    }

    /// Answer one parsed packet of an accepted sender. `poses(t, now)` gives the desired
    /// pose at session time `t` (None: no fresh pose, the cycle brakes); `log` receives every
    /// session transition. Err: the packet is dropped without a reply.
    pub fn on_packet(
        &mut self,
        now: Instant,
        from: SocketAddr,
        p: &Packet,
        mut poses: impl FnMut(f64, Instant) -> Option<Desired>,
        log: impl FnMut(&Transition),
    ) -> Result<(Answer, Option<CycleRecord>), Dropped> {
        let verdict = match self.session.on_packet(now, from, &p.view, log) {
            // A link test, or a start the controller refused: the session's rules run, the
            // robot is only ever told to stay.
            Verdict::Cycle { .. } | Verdict::Brake { .. } if self.hold_only || self.start_refused => Verdict::Rest,
            v => v,
        };
        // A packet half a cycle or more after the previous one is a robot cycle of its own (a
        // duplicate or a reordered packet comes in a burst with another).
        let own_cycle = self.last_arrival.is_none_or(|t| now.saturating_duration_since(t).as_secs_f64() >= 0.5 * self.ctl.config().ts);
        if !matches!(verdict, Verdict::Drop(Dropped::Address | Dropped::Lock)) {
            self.last_arrival = Some(now);
        }
        let q_meas = Joints::from_fn(|i, _| p.view.aipos[i].to_radians());
        // An answered packet within half a cycle of an unanswered one counted as a robot cycle:
        // that one was an extra datagram (a stray), not the robot's packet of the cycle.
        if !matches!(verdict, Verdict::Drop(_)) {
            let half = 0.5 * self.ctl.config().ts;
            if self.last_unanswered.take().is_some_and(|t| now.saturating_duration_since(t).as_secs_f64() < half) {
                self.unanswered = self.unanswered.saturating_sub(1);
            }
        }
        let mut record = CycleRecord { t: f64::NAN, setpoint: [0.0; 6], desired: None, braking: false, out_of_reach: false };
        let (set, kind) = match verdict {
            Verdict::Drop(d) => {
                if matches!(d, Dropped::Stale | Dropped::Unconfirmed) && own_cycle {
                    self.unanswered += 1;
                    self.last_unanswered = Some(now);
                }
                return Err(d);
            }
            Verdict::Resend => {
                // The robot's IPOC counts its cycles: a repeated IPOC is the same cycle's packet
                // again (a client that resends when no reply came, however late it reads here),
                // never a cycle of its own. Its answer is the same set-point: the next packet's
                // Delay says whether the robot applied it or held.
                let a = Answer { ak: self.last_sent, stop: self.last_stop, kind: AnswerKind::Resend };
                return Ok((a, None));
            }
            Verdict::Hold => {
                // An extra packet: the last correction (absolute) or none (relative), no cycle.
                if own_cycle {
                    self.resent_as_cycle = true;
                }
                let ak = match self.mode {
                    CorrectionMode::Absolute => self.last_ak,
                    CorrectionMode::Relative => [0.0; 6],
                };
                self.last_sent = ak;
                let a = Answer { ak, stop: self.last_stop, kind: AnswerKind::Hold };
                return Ok((a, None));
            }
            Verdict::Start { reference } => {
                self.q0 = Joints::from_fn(|i, _| reference[i].to_radians());
                // Beyond the controller's margin: the arm stays at rest for the whole session
                // (the session's own margin, by default the same, then stops the robot).
                self.start_refused = self.ctl.reset(self.q0).is_err();
                if self.start_refused {
                    self.counters.refused_starts += 1;
                }
                self.ctl.set_speed_fraction(self.approach_fraction);
                self.approach =
                    if self.approach_fraction < 1.0 { Approach::Slow { best: f64::INFINITY, since: 0.0 } } else { Approach::Done };
                self.prev_set = self.q0;
                self.applied = Applied::at_rest(self.q0);
                self.span = Span::at(self.q0);
                self.counters.starts += 1;
                self.last_delay = p.delay;
                self.delay_seen = p.delay.is_some();
                self.out_of_reach = false;
                self.unanswered = 0;
                self.resent_as_cycle = false;
                self.last_cycle_arrival = Some(now);
                record.t = 0.0;
                (self.q0, AnswerKind::Start)
            }
            Verdict::Cycle { skipped, t } => {
                record.t = t;
                self.resync(now, p.delay, skipped);
                self.counters.cycles += 1;
                match poses(t, now) {
                    Some((x, v)) => {
                        let out = self.ctl.cycle(&CycleInput { q: q_meas, x_desired: x, xd_desired: v });
                        let set = self.within_span(out.q_setpoint);
                        if out.status.fault.is_some() {
                            self.counters.faults += 1;
                        }
                        self.out_of_reach = out.status.out_of_reach;
                        if out.status.out_of_reach {
                            self.counters.out_of_reach += 1;
                        }
                        self.step_approach(&x, &out.pose);
                        record.desired = Some(x);
                        record.out_of_reach = out.status.out_of_reach;
                        (set, AnswerKind::Cycle)
                    }
                    None => {
                        self.counters.braking += 1;
                        record.braking = true;
                        let set = self.ctl.brake(&q_meas).q;
                        (self.within_span(set), AnswerKind::Brake)
                    }
                }
            }
            Verdict::Rest => {
                self.counters.resting += 1;
                self.last_cycle_arrival = Some(now);
                self.unanswered = 0;
                self.resent_as_cycle = true;
                if self.delay_rise(p.delay).0 > 0 {
                    self.counters.delayed += 1;
                }
                (self.prev_set, AnswerKind::Rest)
            }
            Verdict::Brake { skipped, t } => {
                // The measurement is not used: brake from the controller's own set-point (the
                // one the robot holds, if it missed replies).
                record.t = t;
                self.resync(now, p.delay, skipped);
                self.counters.cycles += 1;
                self.counters.braking += 1;
                record.braking = true;
                let set = self.ctl.brake(&self.prev_set).q;
                (self.within_span(set), AnswerKind::Brake)
            }
        };
        let ak_rad = match self.mode {
            CorrectionMode::Absolute => set - self.q0,
            CorrectionMode::Relative => set - self.prev_set,
        };
        self.prev_set = set;
        self.applied.last_sent = set;
        self.applied.last_sent_v = match kind {
            AnswerKind::Cycle | AnswerKind::Brake => self.ctl.last_setpoint().map_or(Joints::zeros(), |(_, v)| v),
            _ => Joints::zeros(),
        };
        let ak = std::array::from_fn(|i| ak_rad[i].to_degrees());
        // The stop flag only once the set-point stands still: with ExitMoveCorr the robot
        // leaves sensor-guided motion at the reply that carries it.
        let stop = self.session.stop_requested() && self.at_rest();
        if stop {
            self.counters.stop_replies += 1;
        }
        self.last_ak = ak;
        self.last_sent = ak;
        self.last_stop = stop;
        record.setpoint = std::array::from_fn(|i| set[i].to_degrees());
        Ok((Answer { ak, stop, kind }, Some(record)))
    }

    /// After a packet: every robot cycle without our reply in time counts in the robot's
    /// Delay, and in each of them the robot held what it had. Of those, the cycles whose packet
    /// never reached us (`skipped`, from the IPOC) or came and went unanswered explain the
    /// rise; a rise beyond them means our last reply was not applied either: the robot holds
    /// the newest confirmed set-point, however many replies in a row it missed. Without a Delay
    /// the explained cycles count as held. Continue from the held set-point with the velocity
    /// its servo can still have; an IPOC that skips ahead without a Delay rise held nothing.
    ///
    /// The explained cycles are the larger of the IPOC skips and the unanswered packets, not
    /// their sum: a packet with a garbled IPOC is both (its cycle is missing from the IPOCs,
    /// and it was dropped), and the sum took a lost reply for applied (a double step, found by
    /// the fuzz bench). The clock is no count here: a packet 2 ms late in a 4 ms cycle shifts
    /// it by one (the property test's `Late`).
    ///
    /// The inference is then checked against bounds: the robot cycles without our reply
    /// before this packet are at least the fewer and at most the more of the counts from the
    /// IPOC, the unanswered packets and the clock. A rise within them leaves both answers open
    /// (our last reply applied, or not): the robot may stand at either set-point, and
    /// [`Responder::within_span`] keeps the next one within a step of both.
    fn resync(&mut self, now: Instant, delay: Option<u64>, skipped: u64) {
        if delay.is_none() {
            self.counters.without_delay += 1;
        }
        let (rise, delay_ok) = self.delay_rise(delay);
        if rise > 0 {
            self.counters.delayed += 1;
        }
        let unanswered = std::mem::take(&mut self.unanswered);
        let resent = std::mem::take(&mut self.resent_as_cycle);
        // Robot cycles since the last controller cycle by the clock (a bound only: a lost
        // packet just before an IPOC reset leaves no trace in the IPOC).
        let ts = self.ctl.config().ts;
        let by_clock = self
            .last_cycle_arrival
            .replace(now)
            .map_or(0, |t| ((now.saturating_duration_since(t).as_secs_f64() / ts).round() as u64).saturating_sub(1));
        let explained = skipped.max(unanswered);
        let held = if delay.is_some() { rise } else { explained };
        let (fewest, most) = (skipped.min(by_clock), (skipped + unanswered).max(by_clock));
        let trusted = delay_ok && !resent && rise <= most + 1;
        self.span = if trusted && rise <= fewest {
            Span::at(self.applied.last_sent)
        } else if trusted && rise > most {
            self.span
        } else {
            self.span.with(self.applied.last_sent)
        };
        let a = &mut self.applied;
        if rise > explained && !resent {
            // Our last reply was not applied.
            self.ctl.resume_at(a.confirmed, a.confirmed_v, rise);
            self.prev_set = a.confirmed;
        } else {
            a.confirmed = a.last_sent;
            a.confirmed_v = a.last_sent_v;
            if held > 0 {
                self.ctl.resume_at(a.confirmed, a.confirmed_v, held);
                self.prev_set = a.confirmed;
            }
        }
    }

    /// `set` held to within one velocity step (at the full limits) of every set-point the
    /// robot may stand at; the controller continues from the set-point sent.
    fn within_span(&mut self, set: Joints) -> Joints {
        let ts = self.ctl.config().ts;
        let v_max = self.ctl.full_limits().v_max;
        // Where the robot's set-point is known, the controller's own steps are within the
        // limits already: only a span of candidates needs the margin (and the guard).
        let point = self.span.lo == self.span.hi;
        let step = Joints::from_fn(|i, _| if point { v_max[i] * ts * (1.0 + 1e-9) } else { v_max[i] * ts - SPAN_MARGIN });
        let held = self.span.reach(&set, &step);
        if held != set {
            self.counters.guarded += 1;
            let v = (held - self.prev_set) / ts;
            self.ctl.resume_at(held, v, 0);
        }
        held
    }

    /// How far the robot's Delay counter rose since its last value, and whether the value
    /// is consistent (it did not go down, and did not vanish in a session that sends it).
    fn delay_rise(&mut self, delay: Option<u64>) -> (u64, bool) {
        let Some(d) = delay else { return (0, !self.delay_seen) };
        let out = match self.last_delay {
            Some(l) if d >= l => (d - l, true),
            Some(_) => (0, false),
            None => (0, !self.delay_seen),
        };
        self.last_delay = Some(d);
        self.delay_seen = true;
        out
    }

    /// The approach: slow until the cabin is at the desired pose, then the full limits; or, if
    /// the slow approach stops closing in (a path that moves faster than it allows), the
    /// limits ramp up to 100 % in [`APPROACH_RAMP_S`].
    fn step_approach(&mut self, desired: &Vector6<f64>, pose: &Vector6<f64>) {
        let ts = self.ctl.config().ts;
        match self.approach {
            Approach::Done => {}
            Approach::Slow { best, since } => {
                let task = &self.ctl.config().task;
                let (pos, rot) = task.error_norms(&task.error(desired, pose));
                if pos < APPROACH_ARRIVED.0 && rot < APPROACH_ARRIVED.1 {
                    self.approach = Approach::Done;
                    self.ctl.set_speed_fraction(1.0);
                    return;
                }
                // Closing in: 1 mm (or 0.1°) nearer than the best so far.
                let d = pos + rot * 0.573;
                self.approach = if d < best - 1e-3 {
                    Approach::Slow { best: d, since: 0.0 }
                } else if since + ts >= APPROACH_STALL_S {
                    Approach::Ramp
                } else {
                    Approach::Slow { best, since: since + ts }
                };
            }
            Approach::Ramp => {
                let f = self.ctl.speed_fraction() + (1.0 - self.approach_fraction) * ts / APPROACH_RAMP_S;
                self.ctl.set_speed_fraction(f.min(1.0));
                if f >= 1.0 {
                    self.approach = Approach::Done;
                }
            }
        }
    }

    /// The state of the session.
    pub fn state(&self) -> State {
        self.session.state()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_point_held_to_the_span_is_within_one_step_of_every_point_of_it() {
        // Random spans up to one step wide and random targets: the result is within one step
        // of both ends on every axis, and a target already within reach is left alone.
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..10_000 {
            let step = Joints::from_fn(|_, _| 1e-4 + 1e-2 * rnd());
            let a = Joints::from_fn(|_, _| rnd() - 0.5);
            let b = a + Joints::from_fn(|i, _| (2.0 * rnd() - 1.0) * step[i]);
            let span = Span::at(a).with(b);
            let q = a + Joints::from_fn(|i, _| (6.0 * rnd() - 3.0) * step[i]);
            let r = span.reach(&q, &step);
            for i in 0..6 {
                assert!((r[i] - a[i]).abs() <= step[i] * (1.0 + 1e-12) && (r[i] - b[i]).abs() <= step[i] * (1.0 + 1e-12));
                if (q[i] - a[i]).abs() <= step[i] && (q[i] - b[i]).abs() <= step[i] {
                    assert_eq!(r[i], q[i]);
                }
            }
        }
    }
}
