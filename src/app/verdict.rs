//! The verdict a run's report gives on a bearing failure: did the rotor stay levitated until it
//! and touch down after it, and how the loop kept time. `demo` and `serve --out` print it.

use crate::transport::service;

/// What a demo run showed: one line, and the reason it does not show the failure's drop.
pub struct Verdict {
    pub line: String,
    pub failure: Option<String>,
}

/// Reads a rig run's report against its failure time.
pub fn verdict(r: &service::ServiceReport, fail_at_s: f64) -> Verdict {
    let o = r.levitated_max_orbit_um;
    let timing = format!(
        "mode {} (d = {}), real-time factor {:.2}, late commands {} of {}",
        r.run.status.mode,
        r.run.status.command_delay_ticks,
        r.run.realtime_factor,
        r.run.status.late_commands,
        r.run.status.commands_due
    );
    let contact = r.first_contact_s;
    let failure = if !r.run.status.valid {
        Some(format!(
            "The run was invalid ({}), so what it shows is not the failure's drop; `--mode paced` never misses a command.",
            r.run.status.invalid_reason.as_deref().unwrap_or("overload")
        ))
    } else if let Some(t) = contact.filter(|&t| t < fail_at_s) {
        Some(format!(
            "The rotor touched the catcher bearings at {t:.4} s, before the failure at {fail_at_s} s, so this run does not show the failure's drop."
        ))
    } else if contact.is_none() {
        Some(format!("The rotor never touched the catcher bearings after the failure at {fail_at_s} s."))
    } else {
        None
    };
    let line = match (contact, &failure) {
        (Some(t), None) => format!(
            "verdict: levitated until the failure at {fail_at_s} s (max orbit {:.1} µm top, {:.1} µm bottom); first contact {:.1} ms after it; {timing}",
            o.top,
            o.bottom,
            (t - fail_at_s) * 1e3
        ),
        _ => format!("verdict: NOT SHOWN; {timing}"),
    };
    Verdict { line, failure }
}

#[cfg(test)]
mod tests {
    use super::verdict;
    use crate::rig::runner::{LoopStatus, RunReport};
    use crate::transport::service::{Orbit, ServiceReport};

    fn report(valid: bool, contact: Option<f64>) -> ServiceReport {
        let status = LoopStatus {
            mode: "paced".into(),
            command_delay_ticks: 3,
            valid,
            invalid_reason: (!valid)
                .then(|| "11 late commands in a row: the command held 1.1 ms (limit 1.0 ms)".into()),
            commands_due: 9998,
            ..Default::default()
        };
        ServiceReport {
            run: RunReport { status, realtime_factor: 0.8, ..Default::default() },
            first_contact_s: contact,
            levitated_max_orbit_um: Orbit { top: 9.5, bottom: 9.7 },
            ..Default::default()
        }
    }

    #[test]
    fn the_verdict_shows_the_drop_only_when_the_failure_caused_it() {
        let v = verdict(&report(true, Some(0.3118)), 0.3);
        assert!(v.failure.is_none());
        assert!(
            v.line.contains("levitated until the failure at 0.3 s (max orbit 9.5 µm top, 9.7 µm bottom)"),
            "{}",
            v.line
        );
        assert!(
            v.line.contains("first contact 11.8 ms after it") && v.line.contains("mode paced (d = 3)"),
            "{}",
            v.line
        );
        // Touchdown before the failure, an invalid run, or no touchdown at all: never shown.
        let early = verdict(&report(true, Some(0.12)), 0.3);
        assert!(early.failure.as_deref().is_some_and(|w| w.contains("at 0.1200 s, before the failure")));
        let invalid = verdict(&report(false, Some(0.3118)), 0.3);
        assert!(invalid.failure.as_deref().is_some_and(|w| w.contains("invalid (11 late commands in a row")));
        assert!(invalid.line.starts_with("verdict: NOT SHOWN"));
        let none = verdict(&report(true, None), 0.3);
        assert!(none.failure.as_deref().is_some_and(|w| w.contains("never touched")));
    }
}
