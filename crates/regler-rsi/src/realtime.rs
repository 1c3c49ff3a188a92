//! Real-time scheduling for the control thread (Linux): SCHED_FIFO priority and locked
//! memory, so that neither other processes nor page faults delay a reply.

/// Put the calling thread under SCHED_FIFO with `priority` (1–99) and lock all current and
/// future memory. Returns what was done, or why it was refused (needs root or
/// CAP_SYS_NICE / CAP_IPC_LOCK; the daemon then runs without).
pub fn make_realtime(priority: i32) -> Result<String, String> {
    if !(1..=99).contains(&priority) {
        return Err(format!("real-time priority must be 1 … 99, got {priority}"));
    }
    #[cfg(target_os = "linux")]
    {
        let mut done = Vec::new();
        // SAFETY: plain syscalls on the calling thread with valid arguments.
        let lock = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if lock == 0 {
            done.push("memory locked".to_string());
        } else {
            done.push(format!("memory not locked ({})", std::io::Error::last_os_error()));
        }
        let param = libc::sched_param { sched_priority: priority };
        // SAFETY: as above; pid 0 is the calling thread.
        let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if r != 0 {
            return Err(format!("SCHED_FIFO {priority} refused: {} ({})", std::io::Error::last_os_error(), done.join(", ")));
        }
        done.insert(0, format!("SCHED_FIFO priority {priority}"));
        Ok(done.join(", "))
    }
    #[cfg(not(target_os = "linux"))]
    {
        Err("real-time scheduling is only implemented on Linux".into())
    }
}

/// The calling thread's scheduling policy and priority (Linux), for checks.
#[cfg(target_os = "linux")]
pub fn current_policy() -> (i32, i32) {
    // SAFETY: plain syscalls on the calling thread.
    unsafe {
        let policy = libc::sched_getscheduler(0);
        let mut p = libc::sched_param { sched_priority: 0 };
        libc::sched_getparam(0, &mut p);
        (policy, p.sched_priority)
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn fifo_is_applied_or_refused_with_a_reason() {
        assert!(make_realtime(0).unwrap_err().contains("1 … 99"));
        // In a thread of its own, so the test runner's threads keep their policy.
        std::thread::spawn(|| match make_realtime(10) {
            Ok(msg) => {
                assert!(msg.starts_with("SCHED_FIFO priority 10"));
                assert_eq!(current_policy(), (libc::SCHED_FIFO, 10));
            }
            Err(e) => assert!(e.contains("refused"), "{e}"),
        })
        .join()
        .unwrap();
    }
}
