//! The bridge on TCP: the side a robot plays for 3D Slicer's OpenIGTLinkIF (Slicer connects
//! as a client). One peer at a time; a second is told it is busy and closed.
//!
//! The loop polls the stage at the pose rate (and, after a move starts, not before every board
//! has had three control periods to run it) whether or not a peer is connected (the board's
//! watchdog stays fed and its supervisor keeps the stage safe; a move in progress finishes),
//! streams the pose to a connected peer, and sends the state STATUS on every change and once
//! a second (while the board does not answer, STATUS 7 instead). Replies use the header version the peer last spoke (1 until it sends version 2).
//! A peer whose header announces a body above the limit gets a STATUS error and is closed:
//! OpenIGTLink has no marker to find the next message by.

use crate::bridge::Bridge;
use crate::stage::Stage;
use pneubench_igtl::{Parser, Timestamp};
use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

/// Receive buffer: one message.
const BUFFER: usize = 1 << 20;

struct Peer {
    stream: TcpStream,
    parser: Box<Parser<BUFFER>>,
    version: u16,
    address: String,
}

fn now() -> Timestamp {
    let since = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    Timestamp::from_secs_f64(since.as_secs_f64())
}

impl Peer {
    fn send(&mut self, reply: &crate::Reply) -> io::Result<()> {
        self.stream.write_all(&reply.encode(self.version, now()))
    }
}

/// Serves `listener` until `stop` is raised; log lines go to `log`.
pub fn serve<S: Stage>(
    listener: &TcpListener,
    bridge: &mut Bridge<S>,
    stop: &AtomicBool,
    log: &mut dyn FnMut(&str),
) -> io::Result<()> {
    listener.set_nonblocking(true)?;
    let pose_period = Duration::from_secs_f64(1.0 / bridge.config().pose_rate_hz);
    let limit = bridge.config().max_body_bytes;
    let slowest_period_s = bridge
        .config()
        .axes
        .iter()
        .map(|a| a.supervisor.period_s)
        .fold(0.0, f64::max);
    let settle = Duration::from_secs_f64(3.0 * slowest_period_s);
    let mut peer: Option<Peer> = None;
    let mut next_pose = Instant::now();
    let mut next_state = Instant::now();
    let mut buf = vec![0u8; 64 * 1024];
    let mut stage_error: Option<String> = None;
    while !stop.load(Ordering::Relaxed) {
        // The peer is read before a new connection is accepted: a peer that closed is seen
        // gone first, so a client that reconnects right after closing is not told busy.
        let mut idle = true;
        if let Some(p) = peer.as_mut() {
            let moves = bridge.moves();
            match read_peer(p, bridge, &mut buf, limit, log) {
                Ok(read) => idle = !read,
                Err(why) => {
                    log(&format!("peer {} dropped: {why}", p.address));
                    peer = None;
                }
            }
            if bridge.moves() != moves {
                // A board's sample is that of its last period: the first poll after a start
                // waits until every board has run a few periods since `strt`, or a sample from
                // before it would read as a law that stopped.
                next_pose = next_pose.max(Instant::now() + settle);
            }
        }
        match listener.accept() {
            Ok((stream, address)) => {
                if peer.is_some() {
                    log(&format!("refused {address}: a peer is connected"));
                    let mut stream = stream;
                    let busy = crate::bridge::busy_status();
                    let _ = stream.write_all(&busy.encode(1, now()));
                } else {
                    stream.set_nonblocking(true)?;
                    stream.set_nodelay(true)?;
                    log(&format!("peer {address} connected"));
                    let mut p = Peer {
                        stream,
                        parser: Box::new(Parser::new(limit)),
                        version: 1,
                        address: address.to_string(),
                    };
                    if p.send(&bridge.state_status()).is_ok() {
                        peer = Some(p);
                        bridge.streaming = true;
                        next_state = Instant::now() + Duration::from_secs(1);
                    }
                }
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
            Err(e) => log(&format!("accept: {e}")),
        }
        let now_instant = Instant::now();
        if now_instant >= next_pose {
            next_pose += pose_period;
            if next_pose < now_instant {
                next_pose = now_instant + pose_period;
            }
            let changed = match bridge.poll() {
                Ok(changed) => {
                    if stage_error.take().is_some() {
                        log("stage answers again");
                    }
                    changed
                }
                Err(e) => {
                    let text = format!("the board does not answer: {e}");
                    if stage_error.as_deref() != Some(text.as_str()) {
                        log(&text);
                        stage_error = Some(text);
                        next_state = now_instant;
                    }
                    None
                }
            };
            if let Some(p) = peer.as_mut() {
                let mut out = vec![];
                if bridge.streaming {
                    out.extend(bridge.pose());
                }
                if let Some(status) = changed {
                    out.push(status);
                    next_state = now_instant + Duration::from_secs(1);
                } else if now_instant >= next_state {
                    out.push(match &stage_error {
                        Some(text) => crate::bridge::link_lost_status(text),
                        None => bridge.state_status(),
                    });
                    next_state = now_instant + Duration::from_secs(1);
                }
                if let Err(e) = out.iter().try_for_each(|r| p.send(r)) {
                    log(&format!("peer {} dropped: {e}", p.address));
                    peer = None;
                }
            }
        }
        if idle {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    Ok(())
}

/// Reads what the peer sent and answers it; `Ok(true)` if bytes came, `Err` to drop the peer.
fn read_peer<S: Stage>(
    p: &mut Peer,
    bridge: &mut Bridge<S>,
    buf: &mut [u8],
    limit: usize,
    log: &mut dyn FnMut(&str),
) -> Result<bool, String> {
    let n = match p.stream.read(buf) {
        Ok(0) => return Err("closed".into()),
        Ok(n) => n,
        Err(e)
            if e.kind() == io::ErrorKind::WouldBlock || e.kind() == io::ErrorKind::Interrupted =>
        {
            return Ok(false);
        }
        Err(e) => return Err(e.to_string()),
    };
    let mut rest = &buf[..n];
    let mut replies = vec![];
    let state = bridge.state();
    while !rest.is_empty() {
        let (taken, event) = p.parser.feed(rest);
        rest = &rest[taken..];
        let Some(event) = event else { continue };
        match &event {
            Ok(packet) => p.version = packet.header.version,
            Err(rejected) => log(&format!(
                "dropped a message from {}: {}",
                p.address, rejected.error
            )),
        }
        replies.extend(bridge.handle(&event));
        if p.parser.skipping() > limit as u64 {
            for reply in &replies {
                let _ = p.send(reply);
            }
            return Err(format!(
                "a body of more than {limit} bytes announced; OpenIGTLink cannot resynchronise"
            ));
        }
    }
    if bridge.state() != state {
        replies.push(bridge.state_status());
    }
    for reply in &replies {
        p.send(reply).map_err(|e| e.to_string())?;
    }
    Ok(true)
}
