//! What the tests that run the product's programs share: a child killed when dropped, a bounded
//! wait for its exit, a free loopback port.

use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

/// A child that is killed when dropped, so that no panic leaves a process behind.
pub struct Killed(pub Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A TCP port free on loopback now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Polls `child` until it exits or `deadline` passes (then `None`; the caller's guard kills it).
pub fn wait_until(child: &mut Child, deadline: Instant) -> Option<ExitStatus> {
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
