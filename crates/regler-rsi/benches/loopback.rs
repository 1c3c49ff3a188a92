//! Loopback latency benchmark: the daemon and the emulator at 4 ms, real timing (not
//! lockstep), 60 s = 15 000 cycles by default (`REGLER_BENCH_SECONDS` to change), eq. 12
//! played back. Reports the daemon's receive-to-reply latency, the emulator's round trip
//! and the late replies.
//!
//! `cargo bench -p regler-rsi --bench loopback` (both threads under SCHED_FIFO where allowed;
//! `REGLER_BENCH_RT=0` for ordinary scheduling). With two or more CPUs the daemon runs on
//! CPU 0 and the emulator on CPU 1, as the PC and the robot controller are two machines (the
//! emulator spins the last 200 µs before each tick at a higher priority; on a shared CPU that
//! delays the daemon). `REGLER_BENCH_PIN=0` leaves the threads unpinned.

use regler::controller::ControllerConfig;
use regler::trajectory::Trajectory;
use regler::{Model, Task};
use regler_rsi::daemon::{self, DaemonConfig, PoseSource};
use regler_rsi::emulator::{self, EmulatorConfig};
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Pin the calling thread to `cpu` (Linux); false if refused.
fn pin(cpu: usize) -> bool {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET writes inside it; the call reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

fn main() {
    let pinned =
        std::env::var("REGLER_BENCH_PIN").as_deref() != Ok("0") && std::thread::available_parallelism().map_or(1, |n| n.get()) >= 2;
    let seconds: f64 = std::env::var("REGLER_BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60.0);
    // REGLER_BENCH_RT=0 runs both threads without SCHED_FIFO.
    let rt = if std::env::var("REGLER_BENCH_RT").as_deref() == Ok("0") { None } else { Some(80) };
    let m = Model::kr500();
    let tr = Trajectory::eq12();
    let start = regler::ik::start_configuration(&m, &Task::five_d(), &tr.sample(0.0).0, None).expect("start");
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let addr = sock.local_addr().expect("addr");
    let mut cfg = DaemonConfig::new(addr, m.clone(), ControllerConfig { k: 20.0, ..Default::default() }, PoseSource::Playback(tr), 4);
    cfg.session.robot = Some("127.0.0.1".parse().expect("ip"));
    cfg.log = Some(std::env::temp_dir().join("regler-bench-daemon.csv"));
    cfg.rt_priority = rt;
    // REGLER_BENCH_SPIN_US (default 300, 0: off): the daemon's spin window before a packet is due.
    let spin_us: u64 = std::env::var("REGLER_BENCH_SPIN_US").ok().and_then(|s| s.parse().ok()).unwrap_or(300);
    cfg.spin = (spin_us > 0).then(|| std::time::Duration::from_micros(spin_us));
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let d = std::thread::spawn(move || {
        if pinned && !pin(0) {
            eprintln!("could not pin the daemon to CPU 0");
        }
        daemon::run_on(sock, &cfg, s2).expect("daemon")
    });
    if pinned && !pin(1) {
        eprintln!("could not pin the emulator to CPU 1");
    }
    let cycles = (seconds / 0.004).round() as u64;
    let mut e = EmulatorConfig::kr_c4(addr, m, start, cycles);
    e.rt_priority = rt.map(|p| p + 1);
    // The robot controller polls for the reply in real time (1 ms).
    e.spin_reply = (spin_us > 0).then(|| std::time::Duration::from_millis(1));
    let er = emulator::run(&e, Arc::new(AtomicBool::new(false))).expect("emulator");
    stop.store(true, Ordering::Relaxed);
    let dr = d.join().expect("daemon thread");
    let l = dr.latency;
    let r = er.round_trip;
    println!("real-time scheduling: {}", rt.map_or("off".to_string(), |p| format!("SCHED_FIFO daemon {p}, emulator {}", p + 1)));
    println!("threads pinned to CPUs 0 (daemon) and 1 (emulator): {pinned}");
    println!("daemon spin window: {spin_us} µs before a packet is due (0: blocks); emulator polls its reply: {}", spin_us > 0);
    println!(
        "loopback {seconds} s at 4 ms: {} cycles, {} replies, {} late ({} of them answered within 4 ms of a packet the emulator sent late), stopped: {:?}",
        er.cycles, dr.replies, er.late, er.late_sent_late, er.stopped
    );
    let sd = er.send_delay;
    println!("emulator send delay after its tick: p50 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs", sd.p50_us, sd.p999_us, sd.max_us);
    println!(
        "daemon receive→reply: p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs (with per-cycle CSV logging)",
        l.p50_us, l.p99_us, l.p999_us, l.max_us
    );
    println!(
        "daemon: {} cycles, {} at rest, session counters {:?}, Delay rose {}, braking {}, log records dropped {}",
        dr.cycles, dr.resting, dr.session, dr.delayed, dr.braking_cycles, dr.log_dropped
    );
    println!(
        "emulator send→reply round trip: p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs",
        r.p50_us, r.p99_us, r.p999_us, r.max_us
    );
}
