//! The real-time board's wake-up lateness with a quiet host and under a request flood, over
//! loopback TCP: a benchmark figure, not a test.
//!
//! ```sh
//! cargo run --release -p pneubench-board --example flood_lateness [SECONDS]
//! ```
//!
//! For each case the board runs the law (a sine) for SECONDS (default 3) in real time; the
//! flooding host writes `_png` requests as fast as the socket takes them and drains the
//! replies. Printed: lateness p50, p99, max, overruns, requests answered and the most answered
//! in one period.

use pneubench_board::{Emulator, LinkSource, Pace};
use pneubench_link::Link;
use pneubench_protocol::{Framing, MAX_FRAME_LEN, Request};
use pneubench_sim::{Config, Experiment};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

struct Listener(TcpListener);

impl LinkSource<'static> for Listener {
    fn accept(&mut self) -> std::io::Result<Option<Box<dyn Link>>> {
        match self.0.accept() {
            Ok((s, _)) => {
                s.set_nodelay(true)?;
                Ok(Some(Box::new(s)))
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(e),
        }
    }
}

fn frame(request: Request) -> Vec<u8> {
    let f = request.encode(pneubench_board::DEFAULT_MAC).unwrap();
    let mut bytes = [0u8; MAX_FRAME_LEN];
    let n = f.encode(Framing::WithDataChecksum, &mut bytes).unwrap();
    bytes[..n].to_vec()
}

fn case(flood: bool, seconds: f64) {
    let config = Config::from_toml_str("[trajectory]\nkind = \"sine\"\n", "<bench>").unwrap();
    let experiment = Experiment::from_config(&config, "<bench>").unwrap();
    let mut emulator = Emulator::new(&experiment, Framing::WithDataChecksum, Pace::Realtime);
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let address = listener.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let board = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            emulator.run(&mut Listener(listener), &stop).unwrap();
            emulator
        })
    };
    let mut host = TcpStream::connect(address).unwrap();
    host.write_all(&frame(Request::Start { axis: 0 })).unwrap();
    let mut drain = host.try_clone().unwrap();
    let draining = std::thread::spawn(move || {
        let mut buf = [0u8; 65536];
        while let Ok(n) = drain.read(&mut buf) {
            if n == 0 {
                break;
            }
        }
    });
    let flooding = {
        let stop = Arc::clone(&stop);
        let mut host = host.try_clone().unwrap();
        std::thread::spawn(move || {
            let burst: Vec<u8> = (0..256).flat_map(|_| frame(Request::Ping)).collect();
            while flood && !stop.load(Ordering::Relaxed) {
                if host.write_all(&burst).is_err() {
                    break;
                }
            }
        })
    };
    std::thread::sleep(Duration::from_secs_f64(seconds));
    stop.store(true, Ordering::Relaxed);
    let emulator = board.join().unwrap();
    let _ = host.shutdown(std::net::Shutdown::Both);
    flooding.join().unwrap();
    draining.join().unwrap();
    // A refused `strt` would leave the board idle and the figures about an idle loop.
    assert!(
        emulator.firmware.board.is_running(),
        "the law is not running: the board refused `strt`"
    );
    let r = emulator.lateness().report();
    let e = emulator.events();
    println!(
        "{:<7} lateness p50 {} us, p99 {} us, max {} us, {} overruns in {} periods; \
         {} requests answered, at most {} in one period",
        if flood { "flood" } else { "quiet" },
        r.lateness_p50_us,
        r.lateness_p99_us,
        r.lateness_max_us,
        r.overruns,
        e.ticks,
        e.requests,
        e.max_requests_per_tick
    );
}

fn main() {
    let seconds = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    case(false, seconds);
    case(true, seconds);
}
