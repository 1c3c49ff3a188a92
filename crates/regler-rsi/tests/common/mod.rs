//! Shared by the loopback tests: one test at a time, a daemon on a loopback port.

use regler::controller::ControllerConfig;
use regler::Model;
use regler_rsi::daemon::{self, DaemonConfig, DaemonReport, PoseSource};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// The tests measure real time: run them one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A KR C4 daemon (IPOC in ms) on a free loopback port, K = 20/s, serving 127.0.0.1 only.
pub fn daemon_config(m: &Model, poses: PoseSource) -> DaemonConfig {
    let mut cfg =
        DaemonConfig::new("127.0.0.1:0".parse().unwrap(), m.clone(), ControllerConfig { k: 20.0, ..Default::default() }, poses, 4);
    cfg.session.robot = Some("127.0.0.1".parse().unwrap());
    // Full speed from the first cycle: these tests are about the session rules; the slow
    // first approach has its own test.
    cfg.approach = 1.0;
    cfg
}

pub struct Running {
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    handle: JoinHandle<DaemonReport>,
}

pub fn start_daemon(cfg: DaemonConfig) -> Running {
    let sock = UdpSocket::bind(cfg.bind).unwrap();
    let addr = sock.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let handle = std::thread::spawn(move || daemon::run_on(sock, &cfg, s2).unwrap());
    Running { addr, stop, handle }
}

impl Running {
    /// Ask the daemon to stop (as Ctrl-C does) without waiting for it.
    #[allow(dead_code)] // used by some of the test files
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }
    pub fn finish(self) -> DaemonReport {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.join().unwrap()
    }
}
