//! Scoring a detector's alarms against the ground-truth labels of a campaign.
//!
//! Rules (per detector):
//! - only raised alarms count; an alarm belongs to the episode (epoch) of the sample it names;
//! - in a fault episode, the first raised alarm at or after the onset tick is the detector's
//!   verdict: it fills the confusion matrix (injected class → alarmed class, or `none`); the first
//!   alarm *of the injected class* at or after the onset is the detection, its latency is
//!   `(alarm tick − onset tick) / tick rate`;
//! - raised alarms before the onset, and every raised alarm of a fault-free episode, are false
//!   alarms; their rate is per hour of fault-free exposure (fault-free episodes plus the time
//!   before each onset);
//! - an episode the detector was absent for (it did not report to the episode's end) is left out
//!   of its score and counted as absent, never as missed.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The truth of one episode, as the scorer needs it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Label {
    pub class: String,
    pub location: String,
    /// The first tick whose physics ran with the fault active.
    pub onset_tick: u64,
    /// The observable consequence: first catcher-bearing contact [s of simulated time], if any.
    pub first_contact_s: Option<f64>,
}

/// One alarm as scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlarmRecord {
    pub tick: u64,
    pub class: String,
    pub location: String,
    pub raised: bool,
}

/// What one detector did in one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    pub index: u32,
    pub ticks: u64,
    pub tick_rate_hz: f64,
    pub label: Option<Label>,
    pub alarms: Vec<AlarmRecord>,
    /// The detector reported up to the episode's end.
    pub present: bool,
    /// Digest of the rig's state at the episode's end (equal digests: bit-identical runs).
    pub state_digest: u64,
}

/// Per fault class.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ClassScore {
    pub injected: u64,
    pub detected: u64,
    pub latency_s_p50: Option<f64>,
    pub latency_s_p95: Option<f64>,
    pub latency_s_max: Option<f64>,
    /// Episodes of this class whose fault reached the catcher bearings (first contact).
    pub touched_down: u64,
}

/// One detector's score.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Score {
    pub detector: String,
    pub scored_episodes: u64,
    pub absent_episodes: u64,
    pub absent_time_s: f64,
    pub classes: BTreeMap<String, ClassScore>,
    pub false_alarms: u64,
    pub false_alarms_per_hour: f64,
    pub fault_free_exposure_s: f64,
    /// injected class → alarmed class (`none`: no alarm after the onset) → count.
    pub confusion: BTreeMap<String, BTreeMap<String, u64>>,
    /// Every detection latency by class [s], for the report's plot.
    #[serde(skip)]
    pub latencies: BTreeMap<String, Vec<f64>>,
}

/// Nearest-rank percentile of sorted values.
fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    Some(sorted[rank - 1])
}

/// Scores `episodes` for `detector`.
pub fn score(detector: &str, episodes: &[EpisodeRecord]) -> Score {
    let mut s = Score { detector: detector.into(), ..Default::default() };
    for e in episodes {
        let dt = 1.0 / e.tick_rate_hz;
        if !e.present {
            s.absent_episodes += 1;
            s.absent_time_s += e.ticks as f64 * dt;
            continue;
        }
        s.scored_episodes += 1;
        let raised = e.alarms.iter().filter(|a| a.raised);
        match &e.label {
            None => {
                s.false_alarms += raised.count() as u64;
                s.fault_free_exposure_s += e.ticks as f64 * dt;
            }
            Some(l) => {
                let c = s.classes.entry(l.class.clone()).or_default();
                c.injected += 1;
                if l.first_contact_s.is_some() {
                    c.touched_down += 1;
                }
                s.fault_free_exposure_s += l.onset_tick.min(e.ticks) as f64 * dt;
                let mut verdict = "none".to_string();
                let mut detection = None;
                for a in raised {
                    if a.tick < l.onset_tick {
                        s.false_alarms += 1;
                        continue;
                    }
                    if verdict == "none" {
                        verdict = a.class.clone();
                    }
                    if detection.is_none() && a.class == l.class {
                        detection = Some((a.tick - l.onset_tick) as f64 * dt);
                    }
                }
                if let Some(lat) = detection {
                    c.detected += 1;
                    s.latencies.entry(l.class.clone()).or_default().push(lat);
                }
                *s.confusion.entry(l.class.clone()).or_default().entry(verdict).or_default() += 1;
            }
        }
    }
    for (class, c) in s.classes.iter_mut() {
        let mut v = s.latencies.get(class).cloned().unwrap_or_default();
        v.sort_by(f64::total_cmp);
        c.latency_s_p50 = percentile(&v, 0.5);
        c.latency_s_p95 = percentile(&v, 0.95);
        c.latency_s_max = v.last().copied();
    }
    s.false_alarms_per_hour = if s.fault_free_exposure_s > 0.0 {
        s.false_alarms as f64 * 3600.0 / s.fault_free_exposure_s
    } else {
        0.0
    };
    s
}
