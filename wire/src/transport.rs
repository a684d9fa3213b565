//! Where MAVLink bytes go: UDP (listening or sending to a known address) or a serial port.
//! URLs follow MAVSDK/mavproxy: `udpin:0.0.0.0:14550`, `udpout:127.0.0.1:14550`,
//! `serial:/dev/ttyTHS0:921600`.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::Duration;

use crate::WireError as Error;

/// A byte pipe to the autopilot. Both ends are blocking with a bounded wait, so the link
/// task never stalls the scheduler for longer than the wait it asked for.
pub trait Transport: Send {
    /// Sends one buffer of whole frames (one datagram on UDP).
    fn send(&mut self, bytes: &[u8]) -> Result<(), Error>;
    /// Waits up to `timeout` for bytes; 0 means none came.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, Error>;
    fn describe(&self) -> String;
    /// Each `recv` is one whole datagram (UDP) rather than a slice of a byte stream.
    fn is_datagram(&self) -> bool;
}

/// A parsed link URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Bind here and answer whoever sent last (how PX4 SITL's onboard port is reached).
    UdpIn(SocketAddr),
    /// Send to this host:port from an ephemeral port.
    UdpOut(String),
    Serial {
        path: String,
        baud: u32,
    },
}

const FORMS: &str = "udpin:ADDR:PORT, udpout:HOST:PORT or serial:PATH:BAUD";

impl Endpoint {
    pub fn parse(url: &str) -> Result<Self, Error> {
        let bad = |why: &str| Error::Link(format!("link url {url:?}: {why} (expected {FORMS})"));
        let (scheme, rest) = url.split_once(':').ok_or_else(|| bad("no scheme"))?;
        match scheme {
            "udpin" => rest
                .parse::<SocketAddr>()
                .map(Endpoint::UdpIn)
                .map_err(|e| bad(&format!("not an ADDR:PORT to bind ({e})"))),
            "udpout" | "udp" => {
                let (host, port) = rest.rsplit_once(':').ok_or_else(|| bad("no port"))?;
                if host.is_empty() || port.parse::<u16>().is_err() {
                    return Err(bad("expected HOST:PORT with a port in 1..65535"));
                }
                Ok(Endpoint::UdpOut(rest.to_string()))
            }
            "serial" => {
                let (path, baud) = rest.rsplit_once(':').ok_or_else(|| bad("no baud rate"))?;
                let baud = baud
                    .parse::<u32>()
                    .ok()
                    .filter(|b| *b > 0)
                    .ok_or_else(|| bad("the baud rate is not a positive integer"))?;
                if path.is_empty() {
                    return Err(bad("no device path"));
                }
                Ok(Endpoint::Serial {
                    path: path.to_string(),
                    baud,
                })
            }
            other => Err(bad(&format!("unknown scheme {other:?}"))),
        }
    }

    pub fn open(&self) -> Result<Box<dyn Transport>, Error> {
        match self {
            Endpoint::UdpIn(addr) => Ok(Box::new(Udp::bind_in(*addr)?)),
            Endpoint::UdpOut(target) => Ok(Box::new(Udp::send_to(target)?)),
            Endpoint::Serial { path, baud } => Ok(Box::new(Serial::open(path, *baud)?)),
        }
    }
}

#[derive(Debug)]
pub struct Udp {
    socket: UdpSocket,
    /// Where frames go: fixed for udpout, the last sender for udpin (none until one speaks).
    peer: Option<SocketAddr>,
    fixed_peer: bool,
}

impl Udp {
    pub fn bind_in(addr: SocketAddr) -> Result<Self, Error> {
        let socket = UdpSocket::bind(addr)
            .map_err(|e| Error::Link(format!("udpin:{addr}: cannot bind: {e}")))?;
        Ok(Self {
            socket,
            peer: None,
            fixed_peer: false,
        })
    }

    pub fn send_to(target: &str) -> Result<Self, Error> {
        let peer = target
            .to_socket_addrs()
            .map_err(|e| Error::Link(format!("udpout:{target}: cannot resolve: {e}")))?
            .next()
            .ok_or_else(|| Error::Link(format!("udpout:{target}: no address")))?;
        let any: SocketAddr = if peer.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            ([0u16; 8], 0).into()
        };
        let socket = UdpSocket::bind(any)
            .map_err(|e| Error::Link(format!("udpout:{target}: cannot bind: {e}")))?;
        Ok(Self {
            socket,
            peer: Some(peer),
            fixed_peer: true,
        })
    }

    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }
}

impl Transport for Udp {
    fn send(&mut self, bytes: &[u8]) -> Result<(), Error> {
        let Some(peer) = self.peer else {
            // udpin before anyone spoke: there is nobody to send to yet.
            return Ok(());
        };
        match self.socket.send_to(bytes, peer) {
            Ok(_) => Ok(()),
            // A peer not (yet) listening: ICMP unreachable surfaces here; the link's heartbeat
            // timeout, not an error, is what says the autopilot is gone.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => Ok(()),
            Err(e) => Err(Error::Link(format!("udp send to {peer}: {e}"))),
        }
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, Error> {
        self.socket
            .set_read_timeout(Some(timeout.max(Duration::from_micros(1))))
            .map_err(|e| Error::Link(format!("udp: {e}")))?;
        match self.socket.recv_from(buf) {
            Ok((n, from)) => {
                if !self.fixed_peer {
                    self.peer = Some(from);
                }
                Ok(n)
            }
            // EINTR (a signal, e.g. the operator's first Ctrl-C) is no failure: nothing came.
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock
                        | ErrorKind::TimedOut
                        | ErrorKind::ConnectionRefused
                        | ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(Error::Link(format!("udp receive: {e}"))),
        }
    }

    fn is_datagram(&self) -> bool {
        true
    }

    fn describe(&self) -> String {
        match (self.fixed_peer, self.peer, self.local_addr()) {
            (true, Some(peer), _) => format!("udpout:{peer}"),
            (_, _, Some(local)) => format!("udpin:{local}"),
            _ => "udp".to_string(),
        }
    }
}

pub struct Serial {
    port: Box<dyn serialport::SerialPort>,
    path: String,
}

impl std::fmt::Debug for Serial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Serial").field("path", &self.path).finish()
    }
}

impl Serial {
    pub fn open(path: &str, baud: u32) -> Result<Self, Error> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|e| Error::Link(format!("serial:{path}:{baud}: cannot open: {e}")))?;
        Ok(Self {
            port,
            path: path.to_string(),
        })
    }
}

impl Transport for Serial {
    fn send(&mut self, bytes: &[u8]) -> Result<(), Error> {
        self.port
            .write_all(bytes)
            .map_err(|e| Error::Link(format!("serial:{}: write: {e}", self.path)))
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, Error> {
        self.port
            .set_timeout(timeout.max(Duration::from_micros(1)))
            .map_err(|e| Error::Link(format!("serial:{}: {e}", self.path)))?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::Interrupted) => Ok(0),
            Err(e) => Err(Error::Link(format!("serial:{}: read: {e}", self.path))),
        }
    }

    fn is_datagram(&self) -> bool {
        false
    }

    fn describe(&self) -> String {
        format!("serial:{}", self.path)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn urls_parse_or_say_what_is_wrong() {
        assert_eq!(
            Endpoint::parse("udpin:0.0.0.0:14550").unwrap(),
            Endpoint::UdpIn(([0, 0, 0, 0], 14550).into())
        );
        assert_eq!(
            Endpoint::parse("udpout:px4.local:14580").unwrap(),
            Endpoint::UdpOut("px4.local:14580".into())
        );
        assert_eq!(
            Endpoint::parse("serial:/dev/ttyTHS0:921600").unwrap(),
            Endpoint::Serial {
                path: "/dev/ttyTHS0".into(),
                baud: 921_600
            }
        );
        for (url, why) in [
            ("14550", "no scheme"),
            ("tcp:1.2.3.4:5760", "unknown scheme"),
            ("udpin:localhost", "ADDR:PORT"),
            ("udpout:host:99999", "port"),
            ("serial:/dev/ttyUSB0:fast", "baud"),
        ] {
            let e = Endpoint::parse(url).unwrap_err().to_string();
            assert!(e.contains(url) && e.contains(why), "{url}: {e}");
        }
    }

    #[test]
    fn udp_in_answers_whoever_spoke_last() {
        let mut server = Udp::bind_in(([127, 0, 0, 1], 0).into()).unwrap();
        let port = server.local_addr().unwrap().port();
        // Nobody has spoken yet: sending is a no-op, not an error.
        server.send(b"lost").unwrap();
        let mut client = Udp::send_to(&format!("127.0.0.1:{port}")).unwrap();
        client.send(b"ping").unwrap();
        let mut buf = [0u8; 16];
        let n = server.recv(&mut buf, Duration::from_secs(2)).unwrap();
        assert_eq!(&buf[..n], b"ping");
        server.send(b"pong").unwrap();
        let n = client.recv(&mut buf, Duration::from_secs(2)).unwrap();
        assert_eq!(&buf[..n], b"pong");
        assert_eq!(client.recv(&mut buf, Duration::from_millis(5)).unwrap(), 0);
        let missing = Serial::open("/dev/halo-no-such-port", 57_600).unwrap_err();
        assert!(missing.to_string().contains("/dev/halo-no-such-port"));
    }
}
