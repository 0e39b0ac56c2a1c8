//! # pneubench-link
//!
//! A [`Link`] is a byte stream with a read timeout: what a Bowler host and board exchange
//! frames over. Implemented for TCP ([`std::net::TcpStream`]), serial ports and
//! pseudo-terminals ([`serialport::TTYPort`]), and an in-memory pair ([`memory_pair`]).
//! [`connect`] opens one from a URL: `tcp://HOST:PORT` or `serial:///dev/ttyX?baud=N`.

use std::io::{self, Read, Write};
use std::sync::mpsc;
use std::time::Duration;

/// A byte stream with a read timeout.
pub trait Link: Read + Write + Send {
    /// Makes `read` wait at most `timeout` for a byte (then it fails with `TimedOut` or
    /// `WouldBlock`). A zero timeout is raised to 1 us.
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()>;

    /// Makes `read` return at once (`WouldBlock`) when no byte is waiting; undone by the next
    /// [`Link::set_read_timeout`]. Socket timeouts are rounded up to the kernel's tick (often
    /// 4 ms), so a loop with sub-millisecond deadlines polls this way and sleeps itself.
    fn set_nonblocking(&mut self) -> io::Result<()>;

    /// Drops bytes written but not yet taken by the peer, where the link can (a
    /// pseudo-terminal whose host stopped reading); a no-op elsewhere.
    fn discard_output(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Link for std::net::TcpStream {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        std::net::TcpStream::set_nonblocking(self, false)?;
        std::net::TcpStream::set_read_timeout(self, Some(timeout.max(Duration::from_micros(1))))
    }

    fn set_nonblocking(&mut self) -> io::Result<()> {
        std::net::TcpStream::set_nonblocking(self, true)
    }
}

impl Link for serialport::TTYPort {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        serialport::SerialPort::set_timeout(self, timeout).map_err(io::Error::other)
    }

    fn set_nonblocking(&mut self) -> io::Result<()> {
        serialport::SerialPort::set_timeout(self, Duration::ZERO).map_err(io::Error::other)
    }

    fn discard_output(&mut self) -> io::Result<()> {
        serialport::SerialPort::clear(self, serialport::ClearBuffer::Output)
            .map_err(io::Error::other)
    }
}

impl Link for Box<dyn Link> {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        (**self).set_read_timeout(timeout)
    }

    fn set_nonblocking(&mut self) -> io::Result<()> {
        (**self).set_nonblocking()
    }

    fn discard_output(&mut self) -> io::Result<()> {
        (**self).discard_output()
    }
}

impl<T: Link + ?Sized> Link for &mut T {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        (**self).set_read_timeout(timeout)
    }

    fn set_nonblocking(&mut self) -> io::Result<()> {
        (**self).set_nonblocking()
    }

    fn discard_output(&mut self) -> io::Result<()> {
        (**self).discard_output()
    }
}

/// Whether an I/O error is a read timeout (not a failure).
pub fn is_timeout(error: &io::Error) -> bool {
    matches!(
        error.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
    )
}

/// One end of an in-memory link.
#[derive(Debug)]
pub struct MemoryLink {
    tx: mpsc::Sender<Vec<u8>>,
    rx: mpsc::Receiver<Vec<u8>>,
    pending: Vec<u8>,
    timeout: Option<Duration>,
}

/// Two connected in-memory ends.
pub fn memory_pair() -> (MemoryLink, MemoryLink) {
    let (a_tx, b_rx) = mpsc::channel();
    let (b_tx, a_rx) = mpsc::channel();
    let end = |tx, rx| MemoryLink {
        tx,
        rx,
        pending: Vec::new(),
        timeout: Some(Duration::from_secs(1)),
    };
    (end(a_tx, a_rx), end(b_tx, b_rx))
}

impl Read for MemoryLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.pending.is_empty() {
            let received = match self.timeout {
                Some(timeout) => self.rx.recv_timeout(timeout),
                None => self.rx.try_recv().map_err(|e| match e {
                    mpsc::TryRecvError::Empty => mpsc::RecvTimeoutError::Timeout,
                    mpsc::TryRecvError::Disconnected => mpsc::RecvTimeoutError::Disconnected,
                }),
            };
            match received {
                Ok(bytes) => self.pending = bytes,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    return Err(io::ErrorKind::WouldBlock.into());
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(0),
            }
        }
        let n = buf.len().min(self.pending.len());
        buf[..n].copy_from_slice(&self.pending[..n]);
        self.pending.drain(..n);
        Ok(n)
    }
}

impl Write for MemoryLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.tx
            .send(buf.to_vec())
            .map_err(|_| io::Error::from(io::ErrorKind::BrokenPipe))?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Link for MemoryLink {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.timeout = Some(timeout.max(Duration::from_micros(1)));
        Ok(())
    }

    fn set_nonblocking(&mut self) -> io::Result<()> {
        self.timeout = None;
        Ok(())
    }
}

/// A link URL could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    /// The URL is not `tcp://HOST:PORT` or `serial://PATH?baud=N`.
    #[error(
        "invalid link URL `{url}`: {why} (expected tcp://HOST:PORT or serial:///dev/ttyX?baud=N)"
    )]
    Url {
        /// The URL.
        url: String,
        /// What is wrong.
        why: String,
    },
    /// Nothing answered or the device could not be opened.
    #[error("cannot open {url}: {cause}")]
    Open {
        /// The URL.
        url: String,
        /// Why.
        cause: String,
    },
}

/// Opens a link from a URL.
pub fn connect(url: &str, timeout: Duration) -> Result<Box<dyn Link>, ConnectError> {
    let bad = |why: &str| ConnectError::Url {
        url: url.to_string(),
        why: why.to_string(),
    };
    let open_error = |cause: String| ConnectError::Open {
        url: url.to_string(),
        cause,
    };
    if let Some(address) = url.strip_prefix("tcp://") {
        use std::net::ToSocketAddrs;
        let addresses: Vec<_> = address
            .to_socket_addrs()
            .map_err(|e| bad(&format!("`{address}` is not HOST:PORT ({e})")))?
            .collect();
        let mut last = String::from("no address");
        for a in addresses {
            match std::net::TcpStream::connect_timeout(&a, timeout) {
                Ok(stream) => {
                    stream
                        .set_nodelay(true)
                        .map_err(|e| open_error(e.to_string()))?;
                    return Ok(Box::new(stream));
                }
                Err(e) => last = e.to_string(),
            }
        }
        return Err(open_error(last));
    }
    if let Some(rest) = url.strip_prefix("serial://") {
        let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
        if path.is_empty() {
            return Err(bad("no device path"));
        }
        let mut baud = 115_200;
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            match pair.split_once('=') {
                Some(("baud", value)) => {
                    baud = value
                        .parse()
                        .map_err(|_| bad(&format!("baud `{value}` is not a number")))?
                }
                _ => return Err(bad(&format!("unknown parameter `{pair}` (only baud)"))),
            }
        }
        let port = serialport::new(path, baud)
            .timeout(timeout)
            .open_native()
            .map_err(|e| open_error(e.to_string()))?;
        return Ok(Box::new(port));
    }
    Err(bad("unknown scheme"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_pair_carries_bytes_and_times_out() {
        let (mut a, mut b) = memory_pair();
        a.write_all(&[1, 2, 3]).unwrap();
        let mut buf = [0u8; 2];
        assert_eq!(b.read(&mut buf).unwrap(), 2);
        assert_eq!(b.read(&mut buf).unwrap(), 1);
        b.set_read_timeout(Duration::from_millis(5)).unwrap();
        assert!(is_timeout(&b.read(&mut buf).unwrap_err()));
    }

    #[test]
    fn urls_are_checked() {
        for (url, expected) in [
            ("udp://x", "unknown scheme"),
            ("tcp://nohostport", "HOST:PORT"),
            ("serial://", "no device path"),
            ("serial:///dev/null?speed=9", "unknown parameter"),
            ("serial:///dev/null?baud=fast", "not a number"),
        ] {
            let message = connect(url, Duration::from_millis(50))
                .err()
                .unwrap()
                .to_string();
            assert!(message.contains(expected), "{url}: {message}");
        }
    }

    /// A pseudo-terminal passes all 256 byte values both ways.
    #[test]
    fn pty_passes_every_byte() {
        let (mut master, slave) = serialport::TTYPort::pair().unwrap();
        let path = serialport::SerialPort::name(&slave).unwrap();
        let mut host = connect(
            &format!("serial://{path}?baud=460800"),
            Duration::from_secs(1),
        )
        .unwrap();
        let all: Vec<u8> = (0..=255).collect();
        host.write_all(&all).unwrap();
        let mut got = vec![0u8; 256];
        Link::set_read_timeout(&mut master, Duration::from_secs(1)).unwrap();
        master.read_exact(&mut got).unwrap();
        assert_eq!(got, all);
        master.write_all(&all).unwrap();
        host.read_exact(&mut got).unwrap();
        assert_eq!(got, all);
    }
}
