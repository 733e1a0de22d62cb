//! Commissioning a controller on the rig: the sensitivity test of ISO 14839-3.
//!
//! The standard grades an AMB control loop by the peak of its sensitivity function, measured by
//! adding a sine e to the position signal at the controller's input, one axis at a time with the
//! others closed, and taking S = w / e with w the signal the controller reads (the probe's output
//! plus e). Zones by the peak: A below 3 (9.5 dB), B below 4 (12 dB), C below 5 (14 dB), D above.
//!
//! [`Sweep`] is the measurement as a state machine fed the samples a controller sees: it asks for
//! each excitation (the rig's `excite` fault) to start a little ahead, lets the loop settle, takes
//! the record in blocks of whole periods under a Hann window, asks for the excitation to be
//! cleared and goes on to the next frequency. The excitation's value at a sample is known from the
//! sample's time alone (e_k = s A sin(2π f t_k), phase from rig time 0), so the same machine serves
//! an in-process rig and one across the network, where samples may be missed or repeated.

use nalgebra::Complex;
use serde::Serialize;

use crate::model::flywheel::amb_axis;

/// The axes' names, as the rig's excitation spec and `describe` write them.
pub const AXES: [&str; amb_axis::COUNT] = amb_axis::NAMES;

/// ISO 14839-3's zone of a sensitivity peak [dB].
pub fn zone(peak_db: f64) -> char {
    let peak = 10f64.powf(peak_db / 20.0);
    if peak < 3.0 {
        'A'
    } else if peak < 4.0 {
        'B'
    } else if peak < 5.0 {
        'C'
    } else {
        'D'
    }
}

/// What to measure and how long to look.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPlan {
    pub axes: Vec<usize>,
    pub frequencies_hz: Vec<f64>,
    /// Excitation amplitude as a displacement at the probe [m].
    pub amplitude_m: f64,
    /// Each axis's probe sensitivity [V/m] (the excitation in volts is s A).
    pub probe_v_per_m: [f64; amb_axis::COUNT],
    /// Record blocks per frequency (the coherence needs at least 2).
    pub blocks: u32,
    /// A block's length: at least this many periods, and at least `min_block_s`.
    pub block_periods: f64,
    pub min_block_s: f64,
    /// Settling before the record: this many periods, and at least `min_settle_s`.
    pub settle_periods: f64,
    pub min_settle_s: f64,
    /// How far ahead of the present sample an excitation is asked to start [s] (simulated): room
    /// for the request to reach a rig across the network.
    pub lead_s: f64,
    /// The rotor's once-per-revolution frequency [Hz], when spinning: the unbalance response
    /// there is larger than the excitation's, so a block is made long enough to hold it
    /// [`SYNC_BINS`] bins away from the excitation (up to [`MAX_BLOCK_S`]).
    pub synchronous_hz: Option<f64>,
}

/// Bins between the excitation and the synchronous response a block is made long enough for:
/// the Hann window's leakage there is below −60 dB.
pub const SYNC_BINS: f64 = 8.0;
/// The longest block the synchronous response may ask for [s].
pub const MAX_BLOCK_S: f64 = 0.5;

impl SweepPlan {
    /// `points` frequencies spaced logarithmically from `from_hz` to `to_hz`.
    pub fn log_frequencies(from_hz: f64, to_hz: f64, points: usize) -> Vec<f64> {
        match points {
            0 => return Vec::new(),
            1 => return vec![from_hz],
            _ => {}
        }
        (0..points).map(|i| from_hz * (to_hz / from_hz).powf(i as f64 / (points - 1) as f64)).collect()
    }

    fn block_s(&self, f: f64) -> f64 {
        let mut periods = self.block_periods.max(self.min_block_s * f);
        if let Some(fs) = self.synchronous_hz.filter(|fs| *fs > 0.0) {
            let apart = (f - fs).abs().max(SYNC_BINS / MAX_BLOCK_S);
            periods = periods.max(SYNC_BINS * f / apart);
        }
        periods.ceil() / f
    }

    fn settle_s(&self, f: f64) -> f64 {
        (self.settle_periods / f).max(self.min_settle_s)
    }

    /// The simulated time the sweep takes, without the ticks between points [s].
    pub fn duration_s(&self) -> f64 {
        let one: f64 = self
            .frequencies_hz
            .iter()
            .map(|&f| self.lead_s + self.settle_s(f) + self.blocks as f64 * self.block_s(f))
            .sum();
        one * self.axes.len() as f64
    }

    /// Checks the plan against the rig's tick rate: every frequency below Nyquist, the amplitude
    /// and the blocks sensible.
    pub fn check(&self, tick_rate_hz: f64) -> Result<(), String> {
        if self.axes.is_empty() || self.frequencies_hz.is_empty() {
            return Err("nothing to measure: no axes or no frequencies".into());
        }
        for &f in &self.frequencies_hz {
            if !(f.is_finite() && f > 0.0 && f < 0.5 * tick_rate_hz) {
                return Err(format!(
                    "frequency {f} Hz: must be > 0 and below the rig's Nyquist frequency {} Hz",
                    0.5 * tick_rate_hz
                ));
            }
        }
        if !(self.amplitude_m.is_finite() && self.amplitude_m > 0.0 && self.amplitude_m <= 1e-4) {
            return Err(format!("amplitude {} m: must be in (0, 1e-4] m", self.amplitude_m));
        }
        if self.blocks < 2 {
            return Err(format!("{} blocks: the coherence needs at least 2", self.blocks));
        }
        Ok(())
    }
}

/// One measured point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measured {
    pub axis: &'static str,
    pub frequency_hz: f64,
    pub magnitude: f64,
    pub magnitude_db: f64,
    pub phase_deg: f64,
    /// Ordinary coherence between excitation and response over the blocks, 0…1.
    pub coherence: f64,
    /// Samples that went into the estimate.
    pub samples: u64,
}

/// What the sweep asks of the rig.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Inject this fault spec (an `excite` entry with its start time).
    Inject(String),
    /// Clear the fault acknowledged for the running point.
    Clear(u32),
}

#[derive(Debug, Clone)]
struct Running {
    axis: usize,
    f: f64,
    record_from_s: f64,
    block_s: f64,
    id: Option<u32>,
    block: u32,
    w: Complex<f64>,
    e: Complex<f64>,
    cross: Complex<f64>,
    ee: f64,
    ww: f64,
    samples: u64,
    last_t: f64,
}

/// The measurement: feed it every sample ([`Sweep::on_sample`]), do what it asks, tell it the id
/// an injection was given ([`Sweep::acknowledge`]).
#[derive(Debug, Clone)]
pub struct Sweep {
    plan: SweepPlan,
    points: Vec<(usize, f64)>,
    next: usize,
    running: Option<Running>,
    pub results: Vec<Measured>,
}

impl Sweep {
    pub fn new(plan: SweepPlan) -> Self {
        let points =
            plan.axes.iter().flat_map(|&a| plan.frequencies_hz.iter().map(move |&f| (a, f))).collect();
        Self { plan, points, next: 0, running: None, results: Vec::new() }
    }

    pub fn plan(&self) -> &SweepPlan {
        &self.plan
    }

    /// Every point measured and its excitation cleared.
    pub fn done(&self) -> bool {
        self.next >= self.points.len() && self.running.is_none()
    }

    /// (points measured, points in all).
    pub fn progress(&self) -> (usize, usize) {
        (self.results.len(), self.points.len())
    }

    /// The id the rig acknowledged the last injection with.
    pub fn acknowledge(&mut self, id: u32) {
        if let Some(r) = &mut self.running {
            r.id = Some(id);
        }
    }

    /// One sample at simulated time `t_s`, the controller's inputs `w_v` (probe volts less their
    /// offsets, the excitation included); returns what to do now, if anything. A sample at or
    /// before the last one taken (a repeat) is ignored.
    pub fn on_sample(&mut self, t_s: f64, w_v: &[f64; amb_axis::COUNT]) -> Option<Action> {
        let Some(r) = &mut self.running else {
            let &(axis, f) = self.points.get(self.next)?;
            self.next += 1;
            let start = t_s + self.plan.lead_s;
            let record_from_s = start + self.plan.settle_s(f);
            self.running = Some(Running {
                axis,
                f,
                record_from_s,
                block_s: self.plan.block_s(f),
                id: None,
                block: 0,
                w: Complex::default(),
                e: Complex::default(),
                cross: Complex::default(),
                ee: 0.0,
                ww: 0.0,
                samples: 0,
                last_t: t_s,
            });
            return Some(Action::Inject(format!(
                "excite:{}:{f}:{}@{start}",
                AXES[axis], self.plan.amplitude_m
            )));
        };
        if t_s <= r.last_t {
            return None;
        }
        r.last_t = t_s;
        let into = t_s - r.record_from_s;
        if into < 0.0 {
            return None;
        }
        let b = (into / r.block_s).floor() as u32;
        // Close the blocks this sample has passed (a gap may pass more than one).
        while r.block < b.min(self.plan.blocks) {
            r.cross += r.e.conj() * r.w;
            r.ee += r.e.norm_sqr();
            r.ww += r.w.norm_sqr();
            r.w = Complex::default();
            r.e = Complex::default();
            r.block += 1;
        }
        if r.block >= self.plan.blocks {
            let h = r.cross / r.ee;
            let coherence = if r.ee > 0.0 && r.ww > 0.0 { r.cross.norm_sqr() / (r.ee * r.ww) } else { 0.0 };
            self.results.push(Measured {
                axis: AXES[r.axis],
                frequency_hz: r.f,
                magnitude: h.norm(),
                magnitude_db: 20.0 * h.norm().log10(),
                phase_deg: h.arg().to_degrees(),
                coherence,
                samples: r.samples,
            });
            let id = r.id;
            self.running = None;
            return id.map(Action::Clear);
        }
        let w = w_v[r.axis];
        if !w.is_finite() {
            return None;
        }
        let phase = (into - r.block as f64 * r.block_s) / r.block_s;
        let hann = 0.5 * (1.0 - (std::f64::consts::TAU * phase).cos());
        let omega_t = std::f64::consts::TAU * r.f * t_s;
        let rot = Complex::from_polar(hann, -omega_t);
        let e = self.plan.probe_v_per_m[r.axis] * self.plan.amplitude_m * omega_t.sin();
        r.w += rot * w;
        r.e += rot * e;
        r.samples += 1;
        None
    }
}

/// Per axis: the measured points, their peak and zone.
#[derive(Debug, Clone, Serialize)]
pub struct AxisResult {
    pub axis: &'static str,
    pub points: Vec<Measured>,
    pub peak_db: f64,
    pub peak_hz: f64,
    pub zone: char,
}

/// The measured points grouped by axis, in the plan's order.
pub fn by_axis(results: &[Measured]) -> Vec<AxisResult> {
    let mut out: Vec<AxisResult> = Vec::new();
    for m in results {
        let slot = match out.iter_mut().find(|a| a.axis == m.axis) {
            Some(s) => s,
            None => {
                out.push(AxisResult {
                    axis: m.axis,
                    points: Vec::new(),
                    peak_db: f64::NEG_INFINITY,
                    peak_hz: 0.0,
                    zone: 'A',
                });
                out.last_mut().expect("just pushed")
            }
        };
        slot.points.push(*m);
        if m.magnitude_db > slot.peak_db {
            slot.peak_db = m.magnitude_db;
            slot.peak_hz = m.frequency_hz;
        }
        slot.zone = zone(slot.peak_db);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zones_follow_the_standard_s_limits() {
        assert_eq!(zone(20.0 * 2.99f64.log10()), 'A');
        assert_eq!(zone(20.0 * 3.01f64.log10()), 'B');
        assert_eq!(zone(20.0 * 4.5f64.log10()), 'C');
        assert_eq!(zone(14.5), 'D');
    }

    /// A known linear response, w = e + g e(t − τ): the sweep finds 1 + g e^(−iωτ) exactly, with a
    /// coherence of 1, and asks to inject and clear each point once.
    #[test]
    fn the_sweep_measures_a_known_response_and_clears_each_excitation() {
        let rate = 10_000.0;
        let plan = SweepPlan {
            axes: vec![0, 4],
            frequencies_hz: SweepPlan::log_frequencies(50.0, 1000.0, 4),
            amplitude_m: 5e-6,
            probe_v_per_m: [7870.0; 5],
            blocks: 3,
            block_periods: 4.0,
            min_block_s: 0.01,
            settle_periods: 3.0,
            min_settle_s: 0.01,
            lead_s: 0.002,
            synchronous_hz: None,
        };
        plan.check(rate).unwrap();
        let (g, tau) = (0.8, 3e-4);
        let mut sweep = Sweep::new(plan.clone());
        let mut active: Option<(usize, f64, f64, u32)> = None;
        let (mut injected, mut cleared) = (0, 0);
        for k in 0..200_000u64 {
            let t = k as f64 / rate;
            let mut w = [0.0; 5];
            if let Some((axis, f, start, _)) = active {
                if t >= start {
                    let e = |t: f64| 7870.0 * 5e-6 * (std::f64::consts::TAU * f * t).sin();
                    w[axis] = e(t) + g * e(t - tau);
                }
            }
            match sweep.on_sample(t, &w) {
                Some(Action::Inject(spec)) => {
                    let (f, at) = crate::rig::faults::parse_fault(&spec).unwrap();
                    let crate::rig::faults::Fault::Excitation { axis, frequency_hz, .. } = f else {
                        panic!("{spec}")
                    };
                    injected += 1;
                    active = Some((axis.index(), frequency_hz, at.unwrap(), injected));
                    sweep.acknowledge(injected);
                }
                Some(Action::Clear(id)) => {
                    assert_eq!(Some(id), active.map(|a| a.3));
                    cleared += 1;
                    active = None;
                }
                None => {}
            }
            if sweep.done() {
                break;
            }
        }
        assert!(sweep.done());
        assert_eq!((injected, cleared), (8, 8));
        for m in &sweep.results {
            let want = Complex::new(1.0, 0.0)
                + g * Complex::from_polar(1.0, -std::f64::consts::TAU * m.frequency_hz * tau);
            let got = Complex::from_polar(m.magnitude, m.phase_deg.to_radians());
            assert!((got - want).norm() < 2e-3 * want.norm(), "{m:?} vs {want}");
            assert!(m.coherence > 0.999, "{m:?}");
        }
        let axes = by_axis(&sweep.results);
        assert_eq!(axes.len(), 2);
        assert_eq!(axes[0].points.len(), 4);
    }
}
