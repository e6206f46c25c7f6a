//! The socket side of one end: addresses as the flags give them ([`parse_addr`],
//! [`parse_plant`]), the bound socket ([`bind`]), and [`Endpoint`]: the socket, its peer, the
//! framing, the buffers (allocated once) and what crossed ([`Traffic`]).
//!
//! Addresses are numeric (`127.0.0.1:9000`, `[::1]:9000`): no name is looked up, so nothing is
//! sent anywhere but where the user said. A datagram from another sender than the peer is
//! counted ([`Traffic::foreign`]) and ignored, as is a malformed one (by reason).

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsFd;
use std::time::{Duration, Instant};

use anyhow::anyhow;
use nix::errno::Errno;
use nix::poll::{ppoll, PollFd, PollFlags};
use nix::sys::time::TimeSpec;
use serde::Serialize;

use super::wire::{self, Datagram, Framing, Kind, MalformedCounts, Reading};

/// What crossed the wire at one end. Each end counts what it received; the fields that only one
/// end has stay 0 at the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Traffic {
    /// Datagrams sent.
    pub sent: u64,
    /// Sends the OS refused (not fatal: the other end's silence is its watchdog's business).
    pub send_failed: u64,
    /// Datagrams received, every one.
    pub received: u64,
    /// Hellos received (the plant's end).
    pub hellos: u64,
    /// Valid datagrams applied: commands at the plant's end, measurements at the controller's.
    pub applied: u64,
    /// Datagrams with a sequence number already applied (a retransmission, a duplicate).
    pub duplicate: u64,
    /// Datagrams that came after their period: a command for a measurement the plant had
    /// stepped past, a measurement a newer one replaced before the controller ran.
    pub late: u64,
    /// Datagrams older than one already applied, or ahead of anything the other end was sent.
    pub out_of_order: u64,
    /// Periods that ran without a new valid datagram.
    pub missing: u64,
    /// Sequence numbers never received (the controller's end: measurements skipped).
    pub lost: u64,
    /// Datagrams sent again: a measurement for a duplicate command or a hello (the plant's end),
    /// the last datagram after the retry interval (the controller's end, in lockstep).
    pub resent: u64,
    /// Datagrams from another sender than the peer.
    pub foreign: u64,
    /// Malformed datagrams, by reason.
    pub malformed: MalformedCounts,
}

impl Traffic {
    /// Three lines for the table: what was sent and received, the periods and numbers that
    /// went missing, the malformed datagrams by reason.
    pub fn print(&self, out: &mut dyn io::Write) -> io::Result<()> {
        writeln!(
            out,
            "datagrams: sent {} ({} refused), received {}: {} applied, {} hellos, {} duplicate, \
{} late, {} out of order, {} foreign, {} malformed",
            self.sent,
            self.send_failed,
            self.received,
            self.applied,
            self.hellos,
            self.duplicate,
            self.late,
            self.out_of_order,
            self.foreign,
            self.malformed.total
        )?;
        writeln!(
            out,
            "periods missing {}, sequence numbers lost {}, datagrams resent {}",
            self.missing, self.lost, self.resent
        )?;
        let m = &self.malformed;
        writeln!(
            out,
            "malformed by reason: size {}, magic {}, version {}, kind {}, non-finite {}",
            m.size, m.magic, m.version, m.kind, m.non_finite
        )
    }
}

/// `text` as the numeric socket address a flag takes; the message names the flag and the text.
pub fn parse_addr(flag: &str, text: &str) -> anyhow::Result<SocketAddr> {
    text.parse::<SocketAddr>().map_err(|_| {
        anyhow!(
            "{flag} {text:?} is not an address: expected IP:PORT, like 127.0.0.1:9000 or \
[::1]:9000 (numeric; port 0 lets the OS choose)"
        )
    })
}

/// `--plant udp:IP:PORT` as the plant's address (its port must not be 0).
pub fn parse_plant(text: &str) -> anyhow::Result<SocketAddr> {
    let addr = text.strip_prefix("udp:").ok_or_else(|| {
        anyhow!("--plant {text:?}: expected udp:IP:PORT, like udp:127.0.0.1:9000")
    })?;
    let addr = parse_addr("--plant", addr)?;
    if addr.port() == 0 {
        return Err(anyhow!(
            "--plant {text:?}: port 0 names no plant; give the port the plant server printed"
        ));
    }
    Ok(addr)
}

/// The UDP socket bound at `addr` (`flag` names it in the message: the address, and why the OS
/// refused: in use, not permitted, not an address of this machine).
pub fn bind(flag: &str, addr: SocketAddr) -> anyhow::Result<UdpSocket> {
    UdpSocket::bind(addr).map_err(|e| anyhow!("{flag} {addr}: cannot bind a UDP socket there: {e}"))
}

/// The unspecified address of `peer`'s family with port 0: where an end binds when it is not
/// told (the OS chooses the port, and the interface by the route to `peer`).
pub fn any_port_for(peer: SocketAddr) -> SocketAddr {
    match peer {
        SocketAddr::V4(_) => SocketAddr::from(([0, 0, 0, 0], 0)),
        SocketAddr::V6(_) => SocketAddr::from(([0u16; 8], 0)),
    }
}

/// One end's socket, its peer and its traffic. Sending and receiving allocate nothing.
#[derive(Debug)]
pub struct Endpoint {
    socket: UdpSocket,
    framing: Framing,
    peer: Option<SocketAddr>,
    /// Whether the socket is in non-blocking mode now (switched only when it changes).
    nonblocking: bool,
    send_buf: [u8; wire::MAX_BYTES],
    /// The size of the datagram in `send_buf` (the last one sent).
    sent_len: usize,
    recv_buf: Box<[u8; wire::RECEIVE_BYTES]>,
    /// What crossed.
    pub traffic: Traffic,
}

impl Endpoint {
    /// `socket` speaking `framing`, to `peer` when it is known.
    pub fn new(socket: UdpSocket, framing: Framing, peer: Option<SocketAddr>) -> Self {
        Endpoint {
            socket,
            framing,
            peer,
            nonblocking: false,
            send_buf: [0; wire::MAX_BYTES],
            sent_len: 0,
            recv_buf: Box::new([0; wire::RECEIVE_BYTES]),
            traffic: Traffic::default(),
        }
    }

    /// The address the socket is bound to (with the port the OS chose).
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The framing.
    pub fn framing(&self) -> Framing {
        self.framing
    }

    /// The peer, once known.
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// Takes `from` as the peer if there is none yet.
    pub fn adopt(&mut self, from: SocketAddr) {
        if self.peer.is_none() {
            self.peer = Some(from);
        }
    }

    /// Sends the first `len` bytes of the send buffer to the peer (nothing without one).
    fn send_buffer(&mut self, len: usize) {
        self.sent_len = len;
        let Some(peer) = self.peer else { return };
        match self.socket.send_to(&self.send_buf[..len], peer) {
            Ok(_) => self.traffic.sent += 1,
            Err(_) => self.traffic.send_failed += 1,
        }
    }

    /// Sends measurement `seq` at `t_s`.
    pub fn send_measurement(&mut self, seq: u64, t_s: f64, reading: &Reading) {
        let len = wire::measurement(&mut self.send_buf, self.framing, seq, t_s, reading).len();
        self.send_buffer(len);
    }

    /// Sends the command `i_ma` for measurement `seq` (at `t_s`).
    pub fn send_command(&mut self, seq: u64, t_s: f64, i_ma: f64) {
        let len = wire::command(&mut self.send_buf, self.framing, seq, t_s, i_ma).len();
        self.send_buffer(len);
    }

    /// Sends a hello.
    pub fn send_hello(&mut self) {
        let len = wire::hello(&mut self.send_buf, self.framing).len();
        self.send_buffer(len);
    }

    /// Sends again the datagram sent last (or meant to be: one made before the peer was known).
    pub fn resend(&mut self) {
        self.traffic.resent += 1;
        self.send_buffer(self.sent_len);
    }

    fn set_nonblocking(&mut self, on: bool) -> io::Result<()> {
        if self.nonblocking != on {
            self.socket.set_nonblocking(on)?;
            self.nonblocking = on;
        }
        Ok(())
    }

    /// One datagram read: decoded if it is one of `takes` from the peer (or from anyone while
    /// there is no peer), else counted and None. `Err(WouldBlock | TimedOut)` when nothing came.
    fn read_one(&mut self, takes: &[Kind]) -> io::Result<Option<(Datagram, SocketAddr)>> {
        let (len, from) = self.socket.recv_from(&mut self.recv_buf[..])?;
        self.traffic.received += 1;
        if self.peer.is_some_and(|p| p != from) {
            self.traffic.foreign += 1;
            return Ok(None);
        }
        match wire::decode(&self.recv_buf[..len], self.framing, takes) {
            Ok(d) => Ok(Some((d, from))),
            Err(why) => {
                self.traffic.malformed.count(why);
                Ok(None)
            }
        }
    }

    /// Waits until `deadline` at the latest for a valid datagram of `takes` (malformed and
    /// foreign ones are counted on the way); None when the deadline passed without one.
    pub fn receive_until(
        &mut self,
        takes: &[Kind],
        deadline: Instant,
    ) -> io::Result<Option<(Datagram, SocketAddr)>> {
        loop {
            if let Some(got) = self.receive_now(takes)? {
                return Ok(Some(got));
            }
            let Some(left) = deadline
                .checked_duration_since(Instant::now())
                .filter(|d| !d.is_zero())
            else {
                return Ok(None);
            };
            self.wait_readable(left)?;
        }
    }

    /// Waits at most `left` for the socket to have a datagram (or a signal). `ppoll`, not the
    /// socket's read timeout: the kernel rounds that up to its scheduler tick (a wait of 50 us
    /// took about 9 ms here), where `ppoll`'s timeout is a high-resolution timer.
    fn wait_readable(&self, left: Duration) -> io::Result<()> {
        let mut fds = [PollFd::new(self.socket.as_fd(), PollFlags::POLLIN)];
        match ppoll(&mut fds, Some(TimeSpec::from_duration(left)), None) {
            Ok(_) | Err(Errno::EINTR) => Ok(()),
            Err(e) => Err(io::Error::from(e)),
        }
    }

    /// A valid datagram of `takes` that is already waiting, without waiting (invalid ones on the
    /// way are counted); None when none is.
    pub fn receive_now(&mut self, takes: &[Kind]) -> io::Result<Option<(Datagram, SocketAddr)>> {
        self.set_nonblocking(true)?;
        loop {
            match self.read_one(takes) {
                Ok(Some(got)) => return Ok(Some(got)),
                Ok(None) => {}
                Err(e) if is_nothing(&e) => return Ok(None),
                Err(e) => return Err(e),
            }
        }
    }
}

/// True for the errors that mean "nothing to read": a timeout, a would-block, an interrupted
/// call, and the port-unreachable report of an earlier send (the other end not up yet).
fn is_nothing(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock
            | io::ErrorKind::TimedOut
            | io::ErrorKind::Interrupted
            | io::ErrorKind::ConnectionRefused
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loopback() -> UdpSocket {
        bind("--bind", "127.0.0.1:0".parse().unwrap()).unwrap()
    }

    #[test]
    fn addresses_are_numeric_and_the_messages_name_the_flag() {
        assert_eq!(
            parse_addr("--bind", "127.0.0.1:0").unwrap(),
            SocketAddr::from(([127, 0, 0, 1], 0))
        );
        assert!(parse_addr("--bind", "[::1]:9000").unwrap().is_ipv6());
        for bad in [
            "localhost:9000",
            "127.0.0.1",
            "127.0.0.1:70000",
            "",
            "1.2.3.4:x",
        ] {
            let e = parse_addr("--bind", bad).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!(
                    "--bind {bad:?} is not an address: expected IP:PORT"
                )),
                "{e}"
            );
        }
        assert_eq!(parse_plant("udp:127.0.0.1:9000").unwrap().port(), 9000);
        let e = parse_plant("127.0.0.1:9000").unwrap_err().to_string();
        assert_eq!(
            e,
            "--plant \"127.0.0.1:9000\": expected udp:IP:PORT, like udp:127.0.0.1:9000"
        );
        let e = parse_plant("udp:127.0.0.1:0").unwrap_err().to_string();
        assert!(e.contains("port 0 names no plant"), "{e}");
        let e = parse_plant("udp:nowhere").unwrap_err().to_string();
        assert!(
            e.starts_with("--plant \"nowhere\" is not an address"),
            "{e}"
        );
    }

    #[test]
    fn binding_a_port_in_use_names_the_address() {
        let first = loopback();
        let addr = first.local_addr().unwrap();
        let e = bind("--bind", addr).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("--bind {addr}: cannot bind a UDP socket there: ")),
            "{e}"
        );
        assert!(e.to_lowercase().contains("in use"), "{e}");
    }

    #[test]
    fn datagrams_cross_and_strangers_and_garbage_are_counted() {
        let a = loopback();
        let b = loopback();
        let stranger = loopback();
        let (a_addr, b_addr) = (a.local_addr().unwrap(), b.local_addr().unwrap());
        let mut plant = Endpoint::new(a, Framing::Header, None);
        let mut controller = Endpoint::new(b, Framing::Header, Some(a_addr));
        controller.send_hello();
        stranger.send_to(b"garbage", a_addr).unwrap();
        let takes = [Kind::Command, Kind::Hello];
        let soon = || Instant::now() + Duration::from_secs(5);
        let (d, from) = plant.receive_until(&takes, soon()).unwrap().unwrap();
        assert_eq!((d, from), (Datagram::Hello, b_addr));
        plant.adopt(from);
        // The stranger's garbage is read next (without a peer it would be malformed); now it
        // is foreign.
        assert_eq!(plant.receive_until(&takes, Instant::now()).unwrap(), None);
        controller.send_command(4, 2e-4, -3.0);
        let (d, _) = plant.receive_until(&takes, soon()).unwrap().unwrap();
        assert_eq!(
            d,
            Datagram::Command {
                seq: Some(4),
                i_ma: -3.0
            }
        );
        assert_eq!(plant.traffic.received, 3);
        assert_eq!(plant.traffic.foreign, 1);
        assert_eq!(controller.traffic.sent, 2);
        // Nothing more: the wait ends at its deadline.
        let start = Instant::now();
        assert_eq!(
            plant
                .receive_until(&takes, start + Duration::from_millis(20))
                .unwrap(),
            None
        );
        assert!(start.elapsed() >= Duration::from_millis(20));
        assert_eq!(plant.receive_now(&takes).unwrap(), None);
        // Malformed from the peer: counted by reason.
        let raw = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut plant2 = Endpoint::new(
            bind("--bind", "127.0.0.1:0".parse().unwrap()).unwrap(),
            Framing::Header,
            Some(raw.local_addr().unwrap()),
        );
        let to = plant2.local_addr().unwrap();
        raw.send_to(&[0u8; 32], to).unwrap();
        raw.send_to(b"AMFC\x01\x00\x02\x00", to).unwrap();
        let mut nan = [0u8; wire::MAX_BYTES];
        let nan = wire::command(&mut nan, Framing::Header, 1, 0.0, f64::NAN).to_vec();
        raw.send_to(&nan, to).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(plant2.receive_now(&takes).unwrap(), None);
        let m = plant2.traffic.malformed;
        assert_eq!((m.total, m.magic, m.size, m.non_finite), (3, 1, 1, 1));
    }
}
