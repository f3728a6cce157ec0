//! What an unauthenticated peer may cost: a bounded number of connections
//! waiting in the handshake (in all and per address), and a growing delay
//! for an address whose proofs failed, so tokens cannot be guessed fast.
//!
//! A connection over a cap is closed at once, before a byte is read; a
//! connection from an address that failed recently waits out its delay
//! before the master answers it. Both hold only until the handshake ends.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Connections in the handshake at once, from all addresses.
pub const MAX_UNAUTHENTICATED: usize = 64;

/// Connections in the handshake at once from one address.
pub const MAX_UNAUTHENTICATED_PER_ADDRESS: usize = 16;

/// Delay after the first failed proof from an address; it doubles with
/// each further failure up to [`MAX_BACKOFF`].
pub const FIRST_BACKOFF: Duration = Duration::from_millis(100);

/// The longest delay, below the workers' handshake deadline so that an
/// honest worker sharing the address still gets through.
pub const MAX_BACKOFF: Duration = Duration::from_secs(5);

/// A failure record is forgotten after this long without failures.
const FORGET_AFTER: Duration = Duration::from_secs(600);

#[derive(Default)]
struct PerAddress {
    /// Connections from this address now in the handshake.
    pending: usize,
    /// Failed proofs in a row.
    failures: u32,
    /// When the last failure happened.
    last_failure: Option<Instant>,
}

/// The gate's state, shared by the accept loop and the connections.
#[derive(Default)]
pub struct Gate {
    inner: Mutex<GateInner>,
}

#[derive(Default)]
struct GateInner {
    pending: usize,
    by_address: HashMap<IpAddr, PerAddress>,
}

/// Why a connection was turned away at the door.
#[derive(Debug, PartialEq, Eq)]
pub enum Refusal {
    /// [`MAX_UNAUTHENTICATED`] connections are already in the handshake.
    Full,
    /// [`MAX_UNAUTHENTICATED_PER_ADDRESS`] from this address are.
    AddressFull,
}

/// A connection's place in the handshake, given back on drop.
pub struct Pass {
    gate: Arc<Gate>,
    addr: IpAddr,
    /// How long to wait before answering (the address's back-off).
    pub delay: Duration,
}

impl Gate {
    /// Admits a connection from `addr`, or says why not.
    pub fn admit(self: &Arc<Self>, addr: IpAddr, now: Instant) -> Result<Pass, Refusal> {
        let mut g = self.lock();
        if g.pending >= MAX_UNAUTHENTICATED {
            return Err(Refusal::Full);
        }
        if g.by_address.len() > 4 * MAX_UNAUTHENTICATED {
            g.by_address.retain(|_, a| {
                a.pending > 0 || a.last_failure.is_some_and(|t| now.saturating_duration_since(t) < FORGET_AFTER)
            });
        }
        let a = g.by_address.entry(addr).or_default();
        if a.pending >= MAX_UNAUTHENTICATED_PER_ADDRESS {
            return Err(Refusal::AddressFull);
        }
        a.pending += 1;
        let delay = match a.last_failure {
            Some(t) if a.failures > 0 => backoff(a.failures).saturating_sub(now.saturating_duration_since(t)),
            _ => Duration::ZERO,
        };
        g.pending += 1;
        Ok(Pass { gate: self.clone(), addr, delay })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, GateInner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Pass {
    /// The peer failed to prove the token: its address waits longer next time.
    pub fn failed(&self, now: Instant) {
        let mut g = self.gate.lock();
        if let Some(a) = g.by_address.get_mut(&self.addr) {
            a.failures = a.failures.saturating_add(1);
            a.last_failure = Some(now);
        }
    }

    /// The peer proved the token: its address is trusted again.
    pub fn succeeded(&self) {
        let mut g = self.gate.lock();
        if let Some(a) = g.by_address.get_mut(&self.addr) {
            a.failures = 0;
            a.last_failure = None;
        }
    }
}

impl Drop for Pass {
    fn drop(&mut self) {
        let mut g = self.gate.lock();
        g.pending = g.pending.saturating_sub(1);
        if let Some(a) = g.by_address.get_mut(&self.addr) {
            a.pending = a.pending.saturating_sub(1);
        }
    }
}

/// The delay after `failures` failed proofs in a row.
fn backoff(failures: u32) -> Duration {
    let doublings = failures.saturating_sub(1).min(16);
    FIRST_BACKOFF.saturating_mul(1 << doublings).min(MAX_BACKOFF)
}

/// How long the accept loop sleeps after its `n`-th error in a row (for
/// example out of file descriptors): growing, so a persistent error neither
/// spins nor floods the log.
pub fn accept_error_pause(n: u32) -> Duration {
    Duration::from_millis(10u64 << n.min(7)).min(Duration::from_secs(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn caps_hold_and_passes_are_given_back() {
        let gate = Arc::new(Gate::default());
        let now = Instant::now();
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let held: Vec<Pass> = (0..MAX_UNAUTHENTICATED_PER_ADDRESS).map(|_| gate.admit(a, now).unwrap()).collect();
        assert_eq!(gate.admit(a, now).err(), Some(Refusal::AddressFull));
        let mut others = Vec::new();
        for i in 0..(MAX_UNAUTHENTICATED - held.len()) {
            let ip = IpAddr::from([10, 1, (i / 256) as u8, (i % 256) as u8]);
            others.push(gate.admit(ip, now).unwrap());
        }
        assert_eq!(gate.admit("10.9.9.9".parse().unwrap(), now).err(), Some(Refusal::Full));
        drop(others);
        assert!(gate.admit("10.9.9.9".parse().unwrap(), now).is_ok());
        drop(held);
        assert!(gate.admit(a, now).is_ok());
    }

    #[test]
    fn failures_back_off_doubling_and_success_resets() {
        let gate = Arc::new(Gate::default());
        let t0 = Instant::now();
        let a: IpAddr = "192.0.2.7".parse().unwrap();
        let mut delays = Vec::new();
        for _ in 0..8 {
            let p = gate.admit(a, t0).unwrap();
            p.failed(t0);
            drop(p);
            delays.push(gate.admit(a, t0).unwrap().delay);
        }
        assert_eq!(delays[0], FIRST_BACKOFF);
        assert_eq!(delays[1], FIRST_BACKOFF * 2);
        assert_eq!(*delays.last().unwrap(), MAX_BACKOFF);
        // Time passing shortens the wait; another address is not affected.
        assert_eq!(gate.admit(a, t0 + Duration::from_secs(2)).unwrap().delay, Duration::from_secs(3));
        assert_eq!(gate.admit("192.0.2.8".parse().unwrap(), t0).unwrap().delay, Duration::ZERO);
        gate.admit(a, t0).unwrap().succeeded();
        assert_eq!(gate.admit(a, t0).unwrap().delay, Duration::ZERO);
    }

    #[test]
    fn accept_errors_pause_longer_each_time_up_to_a_second() {
        assert_eq!(accept_error_pause(0), Duration::from_millis(10));
        assert!(accept_error_pause(3) > accept_error_pause(2));
        assert_eq!(accept_error_pause(50), Duration::from_secs(1));
    }
}
