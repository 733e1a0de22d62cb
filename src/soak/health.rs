//! The long-run health of a rig service, sampled: resident memory, the loop's TET p99, the depth
//! of the rig's queues and its dropped outputs, against wall time; the figures the long-run
//! targets are judged by, a CSV and a plot.
//!
//! The rig's status (ten a second) carries the TET p99 of the 0.1 s window it closes and the queue
//! depths at that moment. Between two samples the monitor keeps the statuses' worst queue depths
//! and the median of their TET p99s (of running windows only: a paused rig has none).

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Serialize;
use zenoh::Wait;

use super::{rss_mb_of, Result, SoakError};
use crate::transport::codec::Wire;
use crate::transport::{keys::RigKeys, pb};

/// One sample.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct HealthSample {
    /// Wall time since the monitor started [s].
    pub t_s: f64,
    pub rss_mb: f64,
    /// Median of the rig's 0.1 s-window TET p99s since the last sample [µs] (NaN: none ran).
    pub tet_p99_us: f64,
    /// Deepest outbox and answer queues seen since the last sample.
    pub outbox_depth_max: u64,
    pub answer_queue_depth_max: u64,
    /// The rig's dropped outputs so far.
    pub dropped_outputs: u64,
    /// Episodes done so far.
    pub episodes: u64,
}

#[derive(Default)]
struct Window {
    p99: Vec<f64>,
    outbox_max: u64,
    answers_max: u64,
    dropped: u64,
}

/// Samples a rig's health.
pub struct HealthMonitor {
    start: Instant,
    window: Arc<Mutex<Window>>,
    _status: zenoh::pubsub::Subscriber<()>,
    /// Whose resident memory is sampled: `self`, or the rig's process id.
    process: String,
    pub samples: Vec<HealthSample>,
}

impl HealthMonitor {
    /// Listens to rig `rig_id`'s status on `session`.
    pub fn start(session: &zenoh::Session, rig_id: &str) -> Result<Self> {
        let keys = RigKeys::new(rig_id)?;
        let window = Arc::new(Mutex::new(Window::default()));
        let w = window.clone();
        let status = session
            .declare_subscriber(keys.status())
            .callback(move |s| {
                let Ok(m) = pb::RigStatus::from_wire(s.payload().to_bytes().as_ref()) else { return };
                let Ok(mut w) = w.lock() else { return };
                if !m.paused && m.armed && m.tet_p99_us > 0.0 && w.p99.len() < 100_000 {
                    w.p99.push(m.tet_p99_us);
                }
                w.outbox_max = w.outbox_max.max(m.outbox_depth);
                w.answers_max = w.answers_max.max(m.answer_queue_depth);
                w.dropped = w.dropped.max(m.dropped_outputs);
            })
            .wait()
            .map_err(|e| SoakError::Zenoh { what: "subscribing to the status", reason: e.to_string() })?;
        Ok(Self {
            start: Instant::now(),
            window,
            _status: status,
            process: "self".into(),
            samples: Vec::new(),
        })
    }

    /// Samples the resident memory of process `pid` (a rig serving in its own process) instead
    /// of this one's.
    pub fn of_process(mut self, pid: u32) -> Self {
        self.process = pid.to_string();
        self
    }

    /// Closes the window: one sample.
    pub fn sample(&mut self, episodes: u64) -> HealthSample {
        let (p99, outbox, answers, dropped) = {
            let mut w = self.window.lock().unwrap_or_else(|e| e.into_inner());
            let p99 = median(&mut w.p99);
            w.p99.clear();
            let r = (p99, w.outbox_max, w.answers_max, w.dropped);
            (w.outbox_max, w.answers_max) = (0, 0);
            r
        };
        let s = HealthSample {
            t_s: self.start.elapsed().as_secs_f64(),
            rss_mb: rss_mb_of(&self.process),
            tet_p99_us: p99,
            outbox_depth_max: outbox,
            answer_queue_depth_max: answers,
            dropped_outputs: dropped,
            episodes,
        };
        self.samples.push(s);
        s
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The long-run figures.
#[derive(Debug, Clone, Serialize)]
pub struct HealthSummary {
    pub wall_s: f64,
    pub samples: usize,
    /// Resident memory at the end of the warm-up (the first `span_s`) and at the end [MB], and
    /// the largest departure from the warm value after the warm-up [%].
    pub rss_warm_mb: f64,
    pub rss_end_mb: f64,
    pub rss_max_departure_pct: f64,
    /// The span the first and last windows cover [s] (ten minutes, or a quarter of a short run).
    pub span_s: f64,
    /// Median TET p99 of the first and of the last span [µs], and last / first.
    pub tet_p99_first_us: f64,
    pub tet_p99_last_us: f64,
    pub tet_p99_ratio: f64,
    /// Deepest queues in the first and in the last span.
    pub outbox_depth_first: u64,
    pub outbox_depth_last: u64,
    pub answer_depth_first: u64,
    pub answer_depth_last: u64,
    pub dropped_outputs: u64,
    pub episodes: u64,
}

impl HealthSummary {
    /// The long-run targets: memory flat within 5% after warm-up, no queue deeper at the end
    /// than at the start (beyond a few messages of jitter), TET p99 of the last span within 10%
    /// of the first's. Each failed target, named.
    pub fn misses(&self) -> Vec<String> {
        let mut m = Vec::new();
        if self.rss_max_departure_pct > 5.0 {
            m.push(format!("RSS departs {:.1}% from its warm value", self.rss_max_departure_pct));
        }
        let grew = |first: u64, last: u64| last > first.max(1) * 2 + 16;
        if grew(self.outbox_depth_first, self.outbox_depth_last) {
            m.push(format!(
                "the outbox queue grew: {} → {}",
                self.outbox_depth_first, self.outbox_depth_last
            ));
        }
        if grew(self.answer_depth_first, self.answer_depth_last) {
            m.push(format!(
                "the answer queue grew: {} → {}",
                self.answer_depth_first, self.answer_depth_last
            ));
        }
        if !(self.tet_p99_ratio.is_finite() && (self.tet_p99_ratio - 1.0).abs() <= 0.10) {
            m.push(format!("TET p99 last/first = {:.3}", self.tet_p99_ratio));
        }
        m
    }
}

/// The figures of `samples`, with first and last spans of ten minutes (or a quarter of a run
/// shorter than 40 minutes).
pub fn summarize(samples: &[HealthSample]) -> HealthSummary {
    let wall_s = samples.last().map_or(0.0, |s| s.t_s);
    let span_s = (wall_s / 4.0).min(600.0);
    let first: Vec<&HealthSample> = samples.iter().filter(|s| s.t_s <= span_s).collect();
    let last: Vec<&HealthSample> = samples.iter().filter(|s| s.t_s >= wall_s - span_s).collect();
    let rss_warm_mb = first.last().map_or(f64::NAN, |s| s.rss_mb);
    let rss_max_departure_pct = samples
        .iter()
        .filter(|s| s.t_s > span_s)
        .map(|s| 100.0 * (s.rss_mb - rss_warm_mb).abs() / rss_warm_mb)
        .fold(0.0, f64::max);
    let tet = |v: &[&HealthSample]| {
        let mut p: Vec<f64> = v.iter().map(|s| s.tet_p99_us).filter(|x| x.is_finite()).collect();
        median(&mut p)
    };
    let deepest =
        |v: &[&HealthSample], f: fn(&HealthSample) -> u64| v.iter().map(|s| f(s)).max().unwrap_or(0);
    let (tet_p99_first_us, tet_p99_last_us) = (tet(&first), tet(&last));
    HealthSummary {
        wall_s,
        samples: samples.len(),
        rss_warm_mb,
        rss_end_mb: samples.last().map_or(f64::NAN, |s| s.rss_mb),
        rss_max_departure_pct,
        span_s,
        tet_p99_first_us,
        tet_p99_last_us,
        tet_p99_ratio: tet_p99_last_us / tet_p99_first_us,
        outbox_depth_first: deepest(&first, |s| s.outbox_depth_max),
        outbox_depth_last: deepest(&last, |s| s.outbox_depth_max),
        answer_depth_first: deepest(&first, |s| s.answer_queue_depth_max),
        answer_depth_last: deepest(&last, |s| s.answer_queue_depth_max),
        dropped_outputs: samples.last().map_or(0, |s| s.dropped_outputs),
        episodes: samples.last().map_or(0, |s| s.episodes),
    }
}

/// `health.csv` and `health.png` (RSS, TET p99, queue depths, dropped outputs against wall time)
/// in `dir`.
pub fn write(dir: &Path, samples: &[HealthSample]) -> std::result::Result<(), crate::output::OutputError> {
    use crate::output::OutputError;
    use crate::output::{plot_panels, Panel};
    let path = dir.join("health.csv");
    let csv_err = |source| OutputError::Csv { path: path.display().to_string(), source };
    let mut w = csv::Writer::from_path(&path).map_err(csv_err)?;
    for s in samples {
        w.serialize(s).map_err(csv_err)?;
    }
    w.flush().map_err(|source| OutputError::Io { path: path.display().to_string(), source })?;
    let min = |f: fn(&HealthSample) -> f64| samples.iter().map(|s| (s.t_s / 60.0, f(s))).collect::<Vec<_>>();
    let panels = [
        Panel { y_desc: "RSS (MB)", series: vec![("resident memory", min(|s| s.rss_mb))] },
        Panel {
            y_desc: "TET p99 (µs)",
            series: vec![("median of the 0.1 s windows' p99", min(|s| s.tet_p99_us))],
        },
        Panel {
            y_desc: "queue depth",
            series: vec![
                ("outbox (deepest)", min(|s| s.outbox_depth_max as f64)),
                ("answers (deepest)", min(|s| s.answer_queue_depth_max as f64)),
            ],
        },
        Panel { y_desc: "dropped outputs", series: vec![("so far", min(|s| s.dropped_outputs as f64))] },
    ];
    plot_panels(&dir.join("health.png"), "rig service health over a soak", "wall time (min)", &panels)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t_s: f64, rss_mb: f64, tet: f64, outbox: u64) -> HealthSample {
        HealthSample {
            t_s,
            rss_mb,
            tet_p99_us: tet,
            outbox_depth_max: outbox,
            answer_queue_depth_max: 1,
            dropped_outputs: 0,
            episodes: t_s as u64,
        }
    }

    #[test]
    fn the_summary_judges_memory_queues_and_tail_latency() {
        let flat: Vec<_> =
            (0..=400).map(|i| s(i as f64 * 10.0, 50.0 + (i % 3) as f64 * 0.1, 100.0, 3)).collect();
        let h = summarize(&flat);
        assert_eq!(h.span_s, 600.0);
        assert!((h.tet_p99_ratio - 1.0).abs() < 1e-12 && h.misses().is_empty(), "{h:?} {:?}", h.misses());
        // A leak, a growing queue, a slower tail: each named.
        let bad: Vec<_> = (0..=400)
            .map(|i| s(i as f64 * 10.0, 50.0 + i as f64 * 0.05, 100.0 + i as f64 * 0.1, 3 + i / 4))
            .collect();
        let m = summarize(&bad).misses();
        assert_eq!(m.len(), 3, "{m:?}");
        assert!(m[0].contains("RSS") && m[1].contains("outbox") && m[2].contains("TET"), "{m:?}");
    }
}
