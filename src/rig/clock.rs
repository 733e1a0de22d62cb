//! Time for the rig loop, injected: a real monotonic clock for `realtime` runs and a mock clock
//! that tests and `free`/`lockstep` runs advance by hand. Tick time is an integer count of
//! nanoseconds so it never drifts.

use std::cell::Cell;
use std::time::{Duration, Instant};

/// A source of monotonic time in nanoseconds since the clock started.
pub trait Clock {
    fn now_ns(&self) -> u64;
    /// Waits until `t_ns` (returns at once if it has passed).
    fn sleep_until_ns(&self, t_ns: u64);
    /// CPU time of the calling thread [ns], for splitting a tick's time between its own work and
    /// the machine's; 0 where the clock has none.
    fn cpu_ns(&self) -> u64 {
        0
    }
}

/// The machine's monotonic clock.
#[derive(Debug, Clone, Copy)]
pub struct RealClock {
    start: Instant,
}

impl RealClock {
    pub fn new() -> Self {
        Self { start: Instant::now() }
    }
}

impl Default for RealClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for RealClock {
    fn now_ns(&self) -> u64 {
        self.start.elapsed().as_nanos() as u64
    }
    /// The OS sleep while more than its wake-up slack remains, then yielding (so that a
    /// controller sharing the core still runs) until the deadline.
    fn sleep_until_ns(&self, t_ns: u64) {
        let now = self.now_ns();
        if t_ns > now + SLACK_NS {
            std::thread::sleep(Duration::from_nanos(t_ns - now - SLACK_NS));
        }
        while self.now_ns() < t_ns {
            std::thread::yield_now();
        }
    }
    fn cpu_ns(&self) -> u64 {
        thread_cpu_ns()
    }
}

impl RealClock {
    /// How long from now until `t_ns` on this clock (zero once it has passed).
    pub fn until(&self, t_ns: u64) -> Duration {
        Duration::from_nanos(t_ns.saturating_sub(self.now_ns()))
    }
}

/// What an OS sleep may overshoot by on a loaded machine: the rest of a wait is spent yielding.
pub const SLACK_NS: u64 = 150_000;

/// The calling thread's CPU time [ns] (0 where the OS cannot tell).
pub fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A clock that only moves when told to (or, for `sleep_until_ns`, jumps to the deadline).
#[derive(Default)]
pub struct MockClock {
    t_ns: Cell<u64>,
}

impl MockClock {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn advance_ns(&self, dt_ns: u64) {
        self.t_ns.set(self.t_ns.get() + dt_ns);
    }
}

impl Clock for MockClock {
    fn now_ns(&self) -> u64 {
        self.t_ns.get()
    }
    fn sleep_until_ns(&self, t_ns: u64) {
        if t_ns > self.t_ns.get() {
            self.t_ns.set(t_ns);
        }
    }
}
