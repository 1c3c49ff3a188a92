//! One rule for a stream of numbered messages from one sender (the daemon's pose stream, live
//! vehicle samples): which `seq` to take, and when the stream starts again.
//!
//! A `seq` above the last accepted one, at most [`MAX_SEQ_JUMP`] ahead, is the next message. A
//! changed `session` starts the stream again at once; after [`RESTART_SILENCE_MS`] without an
//! accepted message any `seq` does (a restarted sender counts from 1 again). Otherwise a `seq`
//! further ahead is absurd, and one not above the last is stale: both are refused, and neither
//! becomes the reference.

/// Largest step of `seq` accepted from one message to the next (a million messages lost is no
/// stream: 17 min at 1 kHz); a larger one is refused, never obeyed.
pub const MAX_SEQ_JUMP: u64 = 1_000_000;

/// Silence (ms) after which a stream may start again from any `seq`.
pub const RESTART_SILENCE_MS: u64 = 500;

/// The verdict on one message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// The next message.
    Next,
    /// The stream starts again with this message (a new session, or after a silence).
    Restart,
    /// `seq` absurdly far ahead: refused.
    Absurd,
    /// `seq` not above the last: refused.
    Stale,
}

/// The verdict on `seq` after the last accepted `last`; `new_session`: the sender's `session`
/// changed; `quiet`: more than [`RESTART_SILENCE_MS`] since the last accepted message.
pub fn judge(last: u64, seq: u64, new_session: bool, quiet: bool) -> Step {
    if new_session {
        Step::Restart
    } else if seq > last && seq - last <= MAX_SEQ_JUMP {
        Step::Next
    } else if quiet {
        Step::Restart
    } else if seq > last {
        Step::Absurd
    } else {
        Step::Stale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_verdict_where_it_belongs() {
        assert_eq!(judge(10, 11, false, false), Step::Next);
        assert_eq!(judge(10, 10 + MAX_SEQ_JUMP, false, false), Step::Next);
        assert_eq!(judge(10, 11 + MAX_SEQ_JUMP, false, false), Step::Absurd);
        assert_eq!(judge(10, 10, false, false), Step::Stale);
        assert_eq!(judge(10, 1, false, true), Step::Restart);
        assert_eq!(judge(10, 11 + MAX_SEQ_JUMP, false, true), Step::Restart);
        // A new session restarts even where the seq would have been the next.
        assert_eq!(judge(10, 11, true, false), Step::Restart);
    }
}
