//! The real `rtrt-relay` binary between a client and an echo server.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Kills the relay when the test ends, passed or not.
struct Relay(Child);
impl Drop for Relay {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts a relay to `to` with `delay_ms` on a port the OS picks, and
/// returns it once it listens, with its address (from the line it prints).
/// Not a port probed free beforehand: another test could take that port
/// between the probe and the relay's bind, and the readiness check would
/// then see the other test's listener.
fn start_relay(to: &str, delay_ms: u32) -> (Relay, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rtrt-relay"))
        .args(["--listen", "127.0.0.1:0", "--to", to, "--delay-ms", &delay_ms.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let relay = Relay(child);
    let addr =
        line.trim().strip_prefix("listening on ").unwrap_or_else(|| panic!("relay printed {line:?}")).to_string();
    (relay, addr)
}

/// An echo server that serves one line-based connection at a time.
fn echo_server() -> String {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        for s in l.incoming().flatten() {
            std::thread::spawn(move || {
                let mut w = s.try_clone().unwrap();
                let mut r = BufReader::new(s);
                let mut line = String::new();
                while r.read_line(&mut line).map(|n| n > 0).unwrap_or(false) {
                    if w.write_all(line.as_bytes()).is_err() {
                        return;
                    }
                    line.clear();
                }
            });
        }
    });
    addr
}

#[test]
fn round_trip_costs_twice_the_delay_and_bytes_arrive_intact() {
    let echo = echo_server();
    let (_relay, addr) = start_relay(&echo, 60);
    let s = TcpStream::connect(&addr).unwrap();
    s.set_nodelay(true).unwrap();
    let mut w = s.try_clone().unwrap();
    let mut r = BufReader::new(s);
    // The connect itself is not delayed; time a few full round trips.
    let payload: String = (0..100_000).map(|i| char::from(b'a' + (i % 26) as u8)).collect();
    for _ in 0..3 {
        let t = Instant::now();
        w.write_all(format!("{payload}\n").as_bytes()).unwrap();
        let mut back = String::new();
        r.read_line(&mut back).unwrap();
        let rtt = t.elapsed();
        assert_eq!(back.trim_end(), payload, "bytes changed on the way");
        assert!(rtt >= Duration::from_millis(120), "round trip {rtt:?} is shorter than 2 x 60 ms");
        assert!(rtt < Duration::from_secs(5), "round trip {rtt:?}");
    }
}

#[test]
fn a_closed_server_closes_the_client() {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let target = l.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        // Every connection (the relay's readiness probe included) gets "bye", then a close.
        for mut s in l.incoming().flatten() {
            let _ = s.write_all(b"bye");
        }
    });
    let (_relay, addr) = start_relay(&target, 10);
    let mut s = TcpStream::connect(&addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut got = Vec::new();
    s.read_to_end(&mut got).expect("the relay passes the close on");
    assert_eq!(got, b"bye");
}
