//! Shared by the benchmarks.

use std::hint::black_box;
use std::time::Instant;

/// The machine's floor, measured in the same run as a benchmark: a fixed scalar workload (a
/// dependent chain of multiply-adds and one square root per step), so the other numbers can be
/// read against how fast this shared machine is right now [ns per step].
#[allow(dead_code)]
pub fn machine_floor_ns_per_op() -> f64 {
    let n = 20_000_000u64;
    let start = Instant::now();
    let mut x = black_box(1.000_000_1_f64);
    for _ in 0..n {
        x = (x * 1.000_000_01 + 1e-9).sqrt() + 0.5;
    }
    black_box(x);
    start.elapsed().as_secs_f64() * 1e9 / n as f64
}

/// The machine's own tail: `ticks` repetitions of a fixed workload of about `work_us` (the floor's
/// chain, its length calibrated from `floor_ns`), each timed like a rig tick; (p50, p99, max) in
/// µs. Whatever p99 and max add to p50 here, the shared machine adds to every tick's TET too.
#[allow(dead_code)]
pub fn machine_tail_us(floor_ns: f64, work_us: f64, ticks: usize) -> (f64, f64, f64) {
    let steps = (work_us * 1e3 / floor_ns).round().max(1.0) as u64;
    let mut x = black_box(1.000_000_1_f64);
    let mut t: Vec<f64> = (0..ticks)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..steps {
                x = (x * 1.000_000_01 + 1e-9).sqrt() + 0.5;
            }
            black_box(x);
            start.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    let at = |q: f64| t[((q * (t.len() - 1) as f64).round() as usize).min(t.len() - 1)];
    (at(0.5), at(0.99), at(1.0))
}

/// The value after `--name` on the command line (`cargo bench --bench X -- --name V`), or
/// `default` when absent or unreadable.
#[allow(dead_code)]
pub fn arg<T: std::str::FromStr>(name: &str, default: T) -> T {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Waits until something listens on loopback `port` (a process started by the bench), up to
/// 60 s; `what` names it in the failure.
#[allow(dead_code)]
pub fn wait_listening(port: u16, what: &str) {
    let up = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(up.elapsed().as_secs() < 60, "{what} never listened on 127.0.0.1:{port}");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}
