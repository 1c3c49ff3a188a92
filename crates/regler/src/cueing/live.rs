//! Live vehicle samples: which to accept, and how much time each one stands for.
//!
//! A live stream must survive its sender, by the rule of [`crate::stream`] (the daemon's pose
//! stream follows it too): a sender that restarts (its `seq` back to a small number) is taken
//! again after a silence or at once when its `session` field changes; one absurd `seq` (more
//! than [`crate::stream::MAX_SEQ_JUMP`] ahead) is refused and counted, never taken as the new
//! reference (which would make every later sample stale). And lost samples are not swallowed:
//! a gap in `seq` or in `t` is stepped over in time (the cueing filters run on through the
//! missing steps with the last sample held, at most [`MAX_GAP_S`]), so the cabin's motion
//! keeps the vehicle's time base.

use super::vehicle::VehicleSample;
use crate::stream::{judge, Step, RESTART_SILENCE_MS};
/// The longest gap (s) stepped over; a longer one counts as this long.
pub const MAX_GAP_S: f64 = 1.0;

/// Why the stream starts again.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Restart {
    /// The first sample.
    First,
    /// After a silence (its length, ms) with a `seq` not above the last.
    Silence(u64),
    /// A new `session` value.
    Session,
}

/// The verdict on one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Taken: run the cueing `steps` steps (1 + the steps lost before it), the stream
    /// started again if `restart`.
    Accept {
        /// Cueing steps this sample stands for.
        steps: usize,
        /// Set where the stream starts again.
        restart: Option<Restart>,
    },
    /// A `seq` not above the last (a duplicate or a late datagram): dropped.
    Stale,
    /// A `seq` absurdly far ahead: dropped.
    Absurd,
}

/// The gate of a live stream at a sample period of `dt` s.
#[derive(Clone, Debug)]
pub struct Gate {
    dt: f64,
    /// Last accepted (seq, t, session, arrival s).
    last: Option<(u64, f64, Option<u64>, f64)>,
    /// Counters: accepted, stale, absurd, restarts, samples stepped over in gaps.
    pub accepted: u64,
    /// Dropped as stale.
    pub stale: u64,
    /// Dropped as absurd.
    pub absurd: u64,
    /// Restarts (after a silence or a new session).
    pub restarts: u64,
    /// Steps run over gaps (lost samples).
    pub stepped_over: u64,
}

impl Gate {
    /// A gate for samples every `dt` s.
    pub fn new(dt: f64) -> Gate {
        Gate { dt, last: None, accepted: 0, stale: 0, absurd: 0, restarts: 0, stepped_over: 0 }
    }

    /// Judge `s`, arrived at `now` s (any monotonic clock).
    pub fn offer(&mut self, s: &VehicleSample, now: f64) -> Verdict {
        let verdict = match self.last {
            None => Verdict::Accept { steps: 1, restart: Some(Restart::First) },
            Some((seq, t, session, at)) => {
                let new_session = s.session.is_some() && s.session != session;
                match judge(seq, s.seq, new_session, (now - at) * 1e3 > RESTART_SILENCE_MS as f64) {
                    Step::Next => {
                        let by_seq = s.seq - seq - 1;
                        let by_t = if s.t.is_finite() && t.is_finite() && s.t > t { ((s.t - t) / self.dt).round() as u64 } else { 1 };
                        let lost = by_seq.max(by_t.saturating_sub(1)).min((MAX_GAP_S / self.dt).round() as u64);
                        Verdict::Accept { steps: 1 + lost as usize, restart: None }
                    }
                    Step::Restart if new_session => Verdict::Accept { steps: 1, restart: Some(Restart::Session) },
                    Step::Restart => Verdict::Accept { steps: 1, restart: Some(Restart::Silence(((now - at) * 1e3).round() as u64)) },
                    Step::Absurd => Verdict::Absurd,
                    Step::Stale => Verdict::Stale,
                }
            }
        };
        match verdict {
            Verdict::Accept { steps, restart } => {
                self.last = Some((s.seq, s.t, s.session, now));
                self.accepted += 1;
                self.stepped_over += steps as u64 - 1;
                if matches!(restart, Some(Restart::Silence(_) | Restart::Session)) {
                    self.restarts += 1;
                }
            }
            Verdict::Stale => self.stale += 1,
            Verdict::Absurd => self.absurd += 1,
        }
        verdict
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(seq: u64, t: f64) -> VehicleSample {
        VehicleSample { seq, t, acc: [0.0; 3], omega: [0.0; 3], session: None, seq_from_t: false }
    }

    #[test]
    fn an_absurd_seq_is_refused_and_the_stream_goes_on() {
        let mut g = Gate::new(0.004);
        assert_eq!(g.offer(&s(1, 0.004), 0.0), Verdict::Accept { steps: 1, restart: Some(Restart::First) });
        assert_eq!(g.offer(&s(2, 0.008), 0.004), Verdict::Accept { steps: 1, restart: None });
        assert_eq!(g.offer(&s(1_000_000_000_000_000, 0.012), 0.008), Verdict::Absurd);
        // The next real sample is taken (the absurd one did not become the reference).
        assert_eq!(g.offer(&s(3, 0.012), 0.012), Verdict::Accept { steps: 1, restart: None });
        assert_eq!(g.offer(&s(3, 0.012), 0.013), Verdict::Stale);
        assert_eq!((g.accepted, g.stale, g.absurd), (3, 1, 1));
    }

    #[test]
    fn a_restarted_sender_is_taken_after_a_silence_or_a_new_session() {
        let mut g = Gate::new(0.004);
        for k in 1..=100 {
            g.offer(&s(k, k as f64 * 0.004), k as f64 * 0.004);
        }
        // seq back to 1 at once: stale (it could be a late datagram).
        assert_eq!(g.offer(&s(1, 0.004), 0.404), Verdict::Stale);
        // After 0.604 s of silence since the last accepted sample: the stream starts again.
        assert_eq!(g.offer(&s(1, 0.004), 1.004), Verdict::Accept { steps: 1, restart: Some(Restart::Silence(604)) });
        assert_eq!(g.offer(&s(2, 0.008), 1.008), Verdict::Accept { steps: 1, restart: None });
        // A new session field: at once.
        let mut x = s(1, 0.0);
        x.session = Some(7);
        assert_eq!(g.offer(&x, 1.012), Verdict::Accept { steps: 1, restart: Some(Restart::Session) });
        assert_eq!(g.restarts, 2);
    }

    #[test]
    fn a_gap_in_seq_or_in_t_is_stepped_over_in_time() {
        let mut g = Gate::new(0.004);
        g.offer(&s(1, 0.004), 0.0);
        // Samples 2–5 lost: seq 6 stands for 5 steps.
        assert_eq!(g.offer(&s(6, 0.024), 0.02), Verdict::Accept { steps: 5, restart: None });
        // A sender that paused 0.1 s (seq continuous, t jumped): 25 steps.
        assert_eq!(g.offer(&s(7, 0.124), 0.12), Verdict::Accept { steps: 25, restart: None });
        // At most a second.
        assert_eq!(g.offer(&s(100_000, 500.0), 0.13), Verdict::Accept { steps: 251, restart: None });
        assert_eq!(g.stepped_over, 4 + 24 + 250);
    }
}
