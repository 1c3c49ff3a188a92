//! When a datagram arrived, by the kernel's receive timestamp rather than by the moment the
//! daemon read it: a daemon thread preempted for 3 ms reads two robot packets 1 ms apart,
//! and the clock would say the robot skipped no cycle where its IPOC says it skipped one.
//!
//! Linux: `SO_TIMESTAMPNS` turns the stamps on and `recvmsg` hands each datagram's stamp
//! over as a control message (socket(7); `SIOCGSTAMPNS` is not served by every kernel); the
//! stamp is CLOCK_REALTIME, taken to an [`Instant`] by its age against CLOCK_REALTIME now.
//! Elsewhere (or if refused) the moment of reading.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant, SystemTime};

/// Receiving with the kernel's stamps on one socket (the control-message buffer made once:
/// no allocation per packet).
#[derive(Debug)]
pub struct Arrivals {
    on: bool,
    /// Datagrams whose arrival came from the kernel's stamp (the kernel may stamp none for
    /// the first milliseconds after the stamps are turned on: it switches them on lazily).
    pub stamped: u64,
    #[cfg(target_os = "linux")]
    cmsg: Vec<u8>,
}

/// The oldest stamp believed (older: a clock step, not the datagram's age).
const MAX_AGE: Duration = Duration::from_millis(500);

impl Arrivals {
    /// Turn the stamps on for `sock`; `Err` says why they are off (the moment of reading is
    /// then used).
    pub fn on(sock: &UdpSocket) -> (Arrivals, Result<(), String>) {
        #[cfg(target_os = "linux")]
        {
            use nix::sys::socket::{setsockopt, sockopt::ReceiveTimestampns};
            let cmsg = nix::cmsg_space!(nix::sys::time::TimeSpec);
            match setsockopt(sock, ReceiveTimestampns, &true) {
                Ok(()) => (Arrivals { on: true, stamped: 0, cmsg }, Ok(())),
                Err(e) => (Arrivals { on: false, stamped: 0, cmsg }, Err(format!("SO_TIMESTAMPNS refused: {e}"))),
            }
        }
        #[cfg(not(target_os = "linux"))]
        {
            let _ = sock;
            (Arrivals { on: false, stamped: 0 }, Err("kernel receive stamps are only used on Linux".into()))
        }
    }

    /// Off: the moment of reading.
    pub fn off() -> Arrivals {
        Arrivals {
            on: false,
            stamped: 0,
            #[cfg(target_os = "linux")]
            cmsg: Vec::new(),
        }
    }

    /// `recv_from` on `sock` (its blocking mode and timeout as set), with when the datagram
    /// arrived: the kernel's stamp, or the moment of reading where there is none.
    pub fn recv_from(&mut self, sock: &UdpSocket, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr, Instant)> {
        #[cfg(target_os = "linux")]
        if self.on {
            use nix::sys::socket::{recvmsg, ControlMessageOwned, MsgFlags, SockaddrStorage};
            use std::os::fd::AsRawFd;
            let mut iov = [std::io::IoSliceMut::new(buf)];
            let msg = recvmsg::<SockaddrStorage>(sock.as_raw_fd(), &mut iov, Some(&mut self.cmsg), MsgFlags::empty())
                .map_err(std::io::Error::from)?;
            let read = Instant::now();
            let wall = SystemTime::now();
            let from = msg
                .address
                .and_then(|a| {
                    a.as_sockaddr_in()
                        .map(|v4| SocketAddr::V4((*v4).into()))
                        .or_else(|| a.as_sockaddr_in6().map(|v6| SocketAddr::V6((*v6).into())))
                })
                .ok_or_else(|| std::io::Error::other("a datagram without a sender's address"))?;
            let age = msg.cmsgs().into_iter().flatten().find_map(|c| match c {
                ControlMessageOwned::ScmTimestampns(ts) => wall.duration_since(SystemTime::UNIX_EPOCH + Duration::from(ts)).ok(),
                _ => None,
            });
            let at = match age.filter(|a| *a <= MAX_AGE).and_then(|a| read.checked_sub(a)) {
                Some(t) => {
                    self.stamped += 1;
                    t
                }
                None => read,
            };
            return Ok((msg.bytes, from, at));
        }
        let (n, from) = sock.recv_from(buf)?;
        Ok((n, from, Instant::now()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_datagram_read_late_is_stamped_when_it_arrived() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let (mut a, r) = Arrivals::on(&rx);
        let mut buf = [0u8; 4];
        // The kernel turns its stamps on lazily: datagrams until one is stamped (a second at most).
        for _ in 0..50 {
            tx.send_to(b"w", rx.local_addr().unwrap()).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            a.recv_from(&rx, &mut buf).unwrap();
            if a.stamped > 0 || r.is_err() {
                break;
            }
        }
        let before = Instant::now();
        tx.send_to(b"x", rx.local_addr().unwrap()).unwrap();
        let sent = Instant::now();
        std::thread::sleep(Duration::from_millis(30));
        let stamped = a.stamped;
        let (n, from, at) = a.recv_from(&rx, &mut buf).unwrap();
        let read = Instant::now();
        assert_eq!((n, from), (1, tx.local_addr().unwrap()));
        if cfg!(target_os = "linux") {
            r.unwrap();
            assert_eq!(a.stamped, stamped + 1, "the datagram was not stamped by the kernel");
            // Read 30 ms after it came; stamped while it was sent (1 ms for the clocks).
            assert!(read.duration_since(sent) >= Duration::from_millis(30));
            let ms = Duration::from_millis(1);
            assert!(
                at + ms >= before && at <= sent + ms,
                "stamped {:?} after the send began, {:?} before reading",
                at.saturating_duration_since(before),
                read - at
            );
        } else {
            assert_eq!(at, read);
        }
        // Off: stamped when read.
        tx.send_to(b"y", rx.local_addr().unwrap()).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        let (_, _, at) = Arrivals::off().recv_from(&rx, &mut buf).unwrap();
        assert!(at.duration_since(sent) >= Duration::from_millis(30));
    }
}
