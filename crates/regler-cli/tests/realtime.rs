//! The `regler` command against the wall clock: live cueing, the daemon with the robot
//! stand-in, Ctrl-C. Their verdicts (solves within a deadline, a reply every 4 ms, an end
//! within seconds) need the machine's cores, so these tests run one at a time, and cargo
//! runs this file apart from `cli.rs`'s heavy commands (paper, report, sweep).

mod common;

use common::{regler, stderr, tmp};
use std::process::{Command, Output};

/// Held for a whole test: one real-time test at a time (a failed one does not stop the rest).
fn alone() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

#[test]
fn demo_runs_daemon_and_emulator_over_loopback() {
    let _alone = alone();
    let d = tmp("demo");
    let o = regler(&["demo", "--duration", "2", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("daemon: 500 replies"), "{out}");
    assert!(out.contains("emulator: 500 cycles"), "{out}");
    let daemon_log = std::fs::read_to_string(d.join("daemon.csv")).unwrap();
    assert_eq!(daemon_log.lines().count(), 501);
    assert!(daemon_log.starts_with("ipoc,t_s,latency_us"));
    assert_eq!(std::fs::read_to_string(d.join("emulator.csv")).unwrap().lines().count(), 501);
}

#[test]
fn serve_stops_on_sigterm_and_keeps_its_log() {
    let _alone = alone();
    // A daemon with an emulator, then SIGTERM: it must flush the log and print its counters.
    let d = tmp("serve");
    std::fs::create_dir_all(&d).unwrap();
    let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port().to_string();
    let log = d.join("daemon.csv");
    let serve = Command::new(env!("CARGO_BIN_EXE_regler"))
        .args(["serve", "--bind", "127.0.0.1", "--port", &port, "--playback", "eq12", "--log", log.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Packets sent before the daemon binds count as missed replies at the emulator.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let e = regler(&["emulate", "--target", &format!("127.0.0.1:{port}"), "--duration", "1", "--plant", "ideal"]);
    assert!(e.status.success(), "{}", stderr(&e));
    // SAFETY: sending SIGTERM to our own child.
    unsafe { libc::kill(serve.id() as i32, libc::SIGTERM) };
    let out = serve.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let replies: usize = text.split("daemon: ").nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse().ok()).expect(&text);
    assert!(replies > 150 && replies <= 250, "{text}");
    assert_eq!(std::fs::read_to_string(&log).unwrap().lines().count(), replies + 1, "header + one line per answered cycle");
}

/// `regler cue --input` through the washout on a free port, its poses to a socket of ours:
/// (input port, the pose socket, the child).
fn live_cue() -> (u16, std::net::UdpSocket, std::process::Child) {
    live_cue_with(&["--algorithm", "washout"])
}

/// As [`live_cue`], with `extra` options (the cue ends after 1 s without samples, unless
/// they say `--idle-exit`).
fn live_cue_with(extra: &[&str]) -> (u16, std::net::UdpSocket, std::process::Child) {
    use std::net::UdpSocket;
    let inp = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let poses = UdpSocket::bind("127.0.0.1:0").unwrap();
    poses.set_read_timeout(Some(std::time::Duration::from_secs(5))).unwrap();
    let to = poses.local_addr().unwrap().to_string();
    let child = Command::new(env!("CARGO_BIN_EXE_regler"))
        .args(["cue", "--input", &format!("udp:{inp}"), "--to", &to])
        .args(if extra.contains(&"--idle-exit") { &[][..] } else { &["--idle-exit", "1"][..] })
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    (inp, poses, child)
}

/// The first `n` poses that come to `poses`.
fn poses_received(poses: &std::net::UdpSocket, n: usize) -> Vec<regler_rsi::pose_stream::PoseMessage> {
    let mut buf = [0u8; 2048];
    (0..n)
        .map(|_| {
            let (len, _) = poses.recv_from(&mut buf).expect("a pose for every accepted sample");
            regler_rsi::pose_stream::parse_pose(&buf[..len]).unwrap()
        })
        .collect()
}

#[test]
fn live_cueing_turns_vehicle_datagrams_into_pose_datagrams_and_drops_bad_ones() {
    let _alone = alone();
    let (inp, poses, child) = live_cue();
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let send = |s: &str| tx.send_to(s.as_bytes(), ("127.0.0.1", inp)).unwrap();
    for seq in 1..=50u64 {
        send(&format!("{{\"seq\": {seq}, \"t\": {}, \"acc\": [-6.0, 0.0, 0.0], \"omega\": [0.0, 0.0, 0.0]}}", seq as f64 * 0.004));
        if seq == 20 {
            send("{\"seq\": 5, \"acc\": [1.0, 0.0, 0.0]}"); // stale
            send("{\"seq\": 99, \"acc\": [1.0, 0.0]}"); // malformed
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let got = poses_received(&poses, 50);
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(
            "50 vehicle samples accepted and sent as cabin poses, 1 stale, 0 absurd, 1 invalid; 0 restarts, 0 lost samples stepped over"
        ),
        "{text}"
    );
    assert!(got.windows(2).all(|w| w[1].seq > w[0].seq));
    // Braking: the cabin starts backwards from the paper's centre.
    assert!(got[49].pose[0] < got[0].pose[0] && (got[0].pose[0] - 1.74).abs() < 0.01, "{:?} {:?}", got[0], got[49]);
}

/// Sends `n` braking samples (−6 m/s² from the 25th) every 4 ms to `inp` and takes the poses
/// that come back: (poses, stdout, stderr).
fn live_braking(extra: &[&str], n: u64) -> (Vec<regler_rsi::pose_stream::PoseMessage>, String, String) {
    let (inp, poses, child) = live_cue_with(extra);
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let t0 = std::time::Instant::now();
    let got = std::thread::scope(|s| {
        let rx = s.spawn(|| poses_received(&poses, n as usize));
        for seq in 1..=n {
            let ax = if seq > 25 { -6.0 } else { 0.0 };
            let msg = format!("{{\"seq\": {seq}, \"t\": {}, \"acc\": [{ax}, 0.0, 0.0]}}", seq as f64 * 0.004);
            tx.send_to(msg.as_bytes(), ("127.0.0.1", inp)).unwrap();
            let next = std::time::Duration::from_micros(4000 * seq);
            if let Some(d) = next.checked_sub(t0.elapsed()) {
                std::thread::sleep(d);
            }
        }
        rx.join().unwrap()
    });
    let out = child.wait_with_output().unwrap();
    (got, String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// The largest per-cycle change of any pose coordinate, and of its per-cycle change (m, rad).
fn steps_and_jolts(got: &[regler_rsi::pose_stream::PoseMessage]) -> (f64, f64) {
    let d = |k: usize, i: usize| got[k + 1].pose[i] - got[k].pose[i];
    let step = (0..got.len() - 1).flat_map(|k| (0..6).map(move |i| d(k, i).abs())).fold(0.0, f64::max);
    let jolt = (0..got.len() - 2).flat_map(|k| (0..6).map(move |i| (d(k + 1, i) - d(k, i)).abs())).fold(0.0, f64::max);
    (step, jolt)
}

#[test]
fn live_cueing_runs_the_joint_space_mpc_by_default_and_hands_over_to_the_washout_when_solves_are_late() {
    let _alone = alone();
    // Real time, 4 ms samples: the MPC's plans are adopted (its solver has 24 ms), and the
    // cabin brakes backwards and pitches, smoothly.
    let (got, out, err) = live_braking(&[], 400);
    assert!(out.contains("live through the joint-space MPC (horizon 2.02 s, decaying prediction, deadline 24 ms)"), "{out}");
    assert!(out.contains("400 vehicle samples accepted"), "{out}\n{err}");
    let answered: usize = out.split("MPC ").nth(2).and_then(|s| s.split(' ').next()).and_then(|n| n.parse().ok()).unwrap_or(0);
    assert!(answered >= 14, "{out}");
    assert!(got[399].pose[0] < got[0].pose[0] - 0.02 && got[399].pose[4] > got[0].pose[4] + 0.01, "{:?} {:?}", got[0], got[399]);
    let (step, jolt) = steps_and_jolts(&got);
    // The envelope's 1 m/s and 2 m/s² at 4 ms: 4 mm a cycle, 0.03 mm a cycle².
    assert!(step < 0.004 && jolt < 1e-4, "step {step}, jolt {jolt}");
    // Every solve late (a deadline of 0): the running plan runs on, then the washout takes over
    // where the cabin came to rest; no jump on the way.
    let (got, out, err) = live_braking(&["--deadline", "0"], 400);
    assert!(err.contains("3 MPC solves in a row late or failed") && err.contains("the washout runs from here"), "{err}");
    assert!(out.contains("3 late, 0 failed; handed over to the washout"), "{out}");
    let (step, jolt) = steps_and_jolts(&got);
    assert!(step < 0.004 && jolt < 1e-3, "step {step}, jolt {jolt}");
}

#[test]
fn live_cueing_survives_an_absurd_seq_a_restarted_sender_and_lost_samples() {
    let _alone = alone();
    // One datagram with seq 10^15, then the stream goes on; a gap of one sample is stepped
    // over; after 0.7 s of silence the sender starts again at seq 1 and is taken; then a new
    // session field restarts it at once.
    let (inp, poses, child) = live_cue();
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let send = |seq: u64, session: u64| {
        let s = format!("{{\"seq\": {seq}, \"t\": {}, \"acc\": [-6.0, 0.0, 0.0], \"session\": {session}}}", seq as f64 * 0.004);
        tx.send_to(s.as_bytes(), ("127.0.0.1", inp)).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(2));
    };
    for seq in 1..=30 {
        send(seq, 1);
    }
    send(1_000_000_000_000_000, 1);
    for seq in (31..=50).filter(|&s| s != 41) {
        send(seq, 1);
    }
    std::thread::sleep(std::time::Duration::from_millis(700));
    for seq in 1..=10 {
        send(seq, 1);
    }
    for seq in 1..=10 {
        send(seq, 2);
    }
    let got = poses_received(&poses, 69);
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        text.contains(
            "69 vehicle samples accepted and sent as cabin poses, 0 stale, 1 absurd, 0 invalid; 2 restarts, 1 lost samples stepped over"
        ),
        "{text}\n{err}"
    );
    assert!(
        err.contains("started again after") && err.contains("a new session") && err.contains("1 vehicle samples lost before seq 42"),
        "{err}"
    );
    // The cabin stream's own seq never steps back, across the sender's restarts.
    assert!(got.windows(2).all(|w| w[1].seq == w[0].seq + 1), "{:?}", got.iter().map(|p| p.seq).collect::<Vec<_>>());
}

/// `regler ARGS` started, Ctrl-C (SIGINT) sent after `after`; its output and how long it took
/// to end after the signal.
fn interrupted(args: &[&str], after: std::time::Duration) -> (Output, std::time::Duration) {
    let child = Command::new(env!("CARGO_BIN_EXE_regler"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0, "the command ended before Ctrl-C");
    let t0 = std::time::Instant::now();
    let out = child.wait_with_output().unwrap();
    (out, t0.elapsed())
}

#[test]
fn ctrl_c_stops_a_long_sweep_at_once_and_writes_the_finished_cells_whole() {
    let _alone = alone();
    let dir = tmp("ctrl-c-sweep");
    let k1: Vec<String> = (1..=40).map(|i| (1000 * i).to_string()).collect();
    let grid = format!("k1={}", k1.join(","));
    // 80 cells of 600 s each: tens of seconds of work on one thread.
    let (o, took) = interrupted(
        &["sweep", "--grid", &grid, "--grid", "kg=0.1,0.2", "--duration", "600", "--out", dir.to_str().unwrap()],
        std::time::Duration::from_millis(1500),
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(took < std::time::Duration::from_secs(3), "ended {took:?} after Ctrl-C");
    assert!(err.contains("stopped (Ctrl-C)") && err.contains("of 80 cells finished"), "{err}");
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines.len() < 81, "all cells finished: {} lines", lines.len());
    let columns = lines[0].split(',').count();
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), columns, "a cut row: {l}");
        assert!(l.split(',').all(|v| v.parse::<f64>().is_ok()), "{l}");
    }
    let names: Vec<String> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["sweep.csv"], "heat maps or partial files left");
}

#[test]
fn ctrl_c_stops_a_long_simulate_and_writes_nothing_half() {
    let _alone = alone();
    let dir = tmp("ctrl-c-simulate");
    let (o, took) = interrupted(&["simulate", "--duration", "3000", "--out", dir.to_str().unwrap()], std::time::Duration::from_millis(800));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(took < std::time::Duration::from_secs(2), "ended {took:?} after Ctrl-C");
    assert!(err.contains("stopped (Ctrl-C)") && err.contains("nothing of this run written"), "{err}");
    let names: Vec<String> =
        std::fs::read_dir(&dir).map(|d| d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()).unwrap_or_default();
    assert!(names.is_empty(), "{names:?}");
}

#[test]
fn live_cueing_on_its_own_clock_sends_a_pose_every_cycle_from_samples_at_5_hz() {
    let _alone = alone();
    // A simulator at its frame rate: a sample every 200 ms (seq 6 lost). The cueing holds the
    // latest one and sends a pose every 4 ms; the rate and the lost sample are printed.
    let (inp, poses, child) = live_cue_with(&["--algorithm", "washout", "--clock", "0.004"]);
    poses.set_read_timeout(Some(std::time::Duration::from_millis(20))).unwrap();
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let t0 = std::time::Instant::now();
    let (mut next, mut seq, mut got) = (0.0, 0u64, Vec::new());
    let mut buf = [0u8; 2048];
    while t0.elapsed().as_secs_f64() < 2.0 {
        if t0.elapsed().as_secs_f64() >= next {
            seq += 1;
            if seq != 6 {
                let s = format!("{{\"seq\": {seq}, \"t\": {}, \"acc\": [-3.0, 0.0, 0.0], \"omega\": [0.0, 0.0, 0.0]}}", seq as f64 * 0.2);
                tx.send_to(s.as_bytes(), ("127.0.0.1", inp)).unwrap();
            }
            next += 0.2;
        }
        if let Ok((n, _)) = poses.recv_from(&mut buf) {
            got.push(regler_rsi::pose_stream::parse_pose(&buf[..n]).unwrap());
        }
    }
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    // About 500 in 2 s (a pose every 4 ms from the first sample on), in order, on the 4 ms grid.
    assert!(got.len() > 400, "{} poses in 2 s\n{text}", got.len());
    assert!(got.windows(2).all(|w| {
        let cycles = (w[1].t - w[0].t) / 0.004;
        w[1].seq == w[0].seq + 1 && cycles > 0.5 && (cycles - cycles.round()).abs() < 1e-6
    }));
    // The cabin moves on between samples (the washout's pose changes every cycle).
    let moved = got.windows(2).filter(|w| w[1].pose != w[0].pose).count();
    assert!(moved > got.len() / 2, "{moved} of {} poses moved", got.len());
    assert!(text.contains("9 vehicle samples at 5.0 Hz") && text.contains("1 missing (gaps in seq)"), "{text}");
}

#[test]
fn live_cueing_on_its_own_clock_fades_to_rest_through_a_simulator_s_pause() {
    let _alone = alone();
    // Braking samples at 5 Hz for 1 s, then 2 s of silence (a simulator loading scenery),
    // then 0.6 s more: a pose every 4 ms throughout (the daemon never sees the stream stop);
    // in the silence the held sample fades and the cabin's tilt goes back toward neutral.
    let (inp, poses, child) = live_cue_with(&["--algorithm", "washout", "--clock", "0.004", "--idle-exit", "2.5"]);
    poses.set_read_timeout(Some(std::time::Duration::from_millis(20))).unwrap();
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let t0 = std::time::Instant::now();
    let (mut next, mut seq, mut got) = (0.0, 0u64, Vec::new());
    let mut buf = [0u8; 2048];
    while t0.elapsed().as_secs_f64() < 3.6 {
        let now = t0.elapsed().as_secs_f64();
        if now >= next && !(1.0..3.0).contains(&now) {
            seq += 1;
            let s = format!("{{\"seq\": {seq}, \"t\": {}, \"acc\": [-3.0, 0.0, 0.0], \"omega\": [0.0, 0.0, 0.0]}}", seq as f64 * 0.2);
            tx.send_to(s.as_bytes(), ("127.0.0.1", inp)).unwrap();
            next += 0.2;
        } else if now >= next {
            next += 0.2;
        }
        if let Ok((n, _)) = poses.recv_from(&mut buf) {
            got.push((t0.elapsed().as_secs_f64(), regler_rsi::pose_stream::parse_pose(&buf[..n]).unwrap()));
        }
    }
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    // No hole in the stream: the largest gap between poses stays far below the daemon's
    // 100 ms stream timeout.
    let gap = got.windows(2).map(|w| w[1].0 - w[0].0).fold(0.0, f64::max);
    assert!(gap < 0.05, "a {:.0} ms hole in the pose stream\n{text}", gap * 1e3);
    assert!(got.len() > 700, "{} poses\n{text}", got.len());
    let pitch_at = |t: f64| got.iter().find(|(at, _)| *at >= t).unwrap().1.pose[4];
    // The tilt for -3 m/s² climbs at its rate limit while the sample lasts (0.07 rad by
    // 1.5 s, its target 0.3 rad); faded, it turns before the pause ends and comes down.
    let trace: Vec<f64> = (0..15).map(|k| pitch_at(0.2 * k as f64 + 0.1)).collect();
    let (top, peak) = trace.iter().enumerate().fold((0, f64::MIN), |b, (k, &p)| if p > b.1 { (k, p) } else { b });
    assert!(peak > 0.05 && 0.2 * top as f64 + 0.1 < 2.6 && trace[14] < 0.85 * peak, "pitch every 0.2 s: {trace:?}");
    assert!(text.contains("fading to rest") && !text.contains(" 0 fading"), "{text}");
}
