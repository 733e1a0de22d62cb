//! Every key expression of the rig, built in one place under `flywheel/v1/<rig id>/…`.
//!
//! | key (after the prefix)    | what                                                   |
//! |---------------------------|--------------------------------------------------------|
//! | `sample/fast`             | [`FastSample`](super::pb::FastSample), one per tick     |
//! | `sample/thermocouple`     | [`ThermocoupleSample`](super::pb::ThermocoupleSample)   |
//! | `truth`                   | [`GroundTruth`](super::pb::GroundTruth), decimated      |
//! | `status`                  | [`RigStatus`](super::pb::RigStatus)                     |
//! | `event`                   | [`RigEvent`](super::pb::RigEvent)                       |
//! | `command`                 | [`Command`](super::pb::Command), controller → rig       |
//! | `fault`                   | [`FaultRequest`](super::pb::FaultRequest) → [`FaultReply`](super::pb::FaultReply) |
//! | `control`                 | [`RigControl`](super::pb::RigControl)                   |
//! | `describe`                | queryable: [`RigDescription`](super::pb::RigDescription) |
//! | `alarm`                   | [`Alarm`](super::pb::Alarm), detectors → scorer         |
//! | `alive/rig`               | liveliness token of the rig                             |
//! | `alive/controller/<id>`   | liveliness token of a controller                        |

/// The prefix of every key, with the contract's version.
pub const PREFIX: &str = "flywheel/v1";

/// Why a rig or controller id cannot be used in a key expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("id `{id}`: {reason}")]
pub struct IdError {
    pub id: String,
    pub reason: &'static str,
}

/// Ids are one key chunk: non-empty, at most 64 characters of `[A-Za-z0-9_-]`, so they can
/// never inject `/`, `*`, `$` or `?` into a key expression.
pub fn check_id(id: &str) -> Result<(), IdError> {
    let err = |reason| Err(IdError { id: id.to_string(), reason });
    if id.is_empty() {
        return err("must not be empty");
    }
    if id.len() > 64 {
        return err("must be at most 64 characters");
    }
    if !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return err("may only hold letters, digits, `_` and `-`");
    }
    Ok(())
}

/// The keys of one rig.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RigKeys {
    base: String,
}

impl RigKeys {
    pub fn new(rig_id: &str) -> Result<Self, IdError> {
        check_id(rig_id)?;
        Ok(Self { base: format!("{PREFIX}/{rig_id}") })
    }
    fn key(&self, tail: &str) -> String {
        format!("{}/{tail}", self.base)
    }
    pub fn fast_sample(&self) -> String {
        self.key("sample/fast")
    }
    pub fn thermocouple(&self) -> String {
        self.key("sample/thermocouple")
    }
    pub fn truth(&self) -> String {
        self.key("truth")
    }
    pub fn status(&self) -> String {
        self.key("status")
    }
    pub fn event(&self) -> String {
        self.key("event")
    }
    pub fn command(&self) -> String {
        self.key("command")
    }
    pub fn fault(&self) -> String {
        self.key("fault")
    }
    pub fn control(&self) -> String {
        self.key("control")
    }
    pub fn describe(&self) -> String {
        self.key("describe")
    }
    pub fn alarm(&self) -> String {
        self.key("alarm")
    }
    pub fn alive_rig(&self) -> String {
        self.key("alive/rig")
    }
    pub fn alive_controller(&self, controller_id: &str) -> Result<String, IdError> {
        check_id(controller_id)?;
        Ok(self.key(&format!("alive/controller/{controller_id}")))
    }
    /// Every sample stream of this rig, for a recorder.
    /// Every controller's liveliness token (`alive/controller/*`).
    pub fn alive_controllers(&self) -> String {
        self.key("alive/controller/*")
    }
    pub fn all_samples(&self) -> String {
        self.key("**")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_sit_under_one_prefix_with_the_rig_id() {
        let k = RigKeys::new("rig-1").unwrap();
        assert_eq!(k.fast_sample(), "flywheel/v1/rig-1/sample/fast");
        assert_eq!(k.command(), "flywheel/v1/rig-1/command");
        assert_eq!(k.alive_controller("ref_ctl").unwrap(), "flywheel/v1/rig-1/alive/controller/ref_ctl");
        assert_eq!(k.all_samples(), "flywheel/v1/rig-1/**");
        let all = [
            k.fast_sample(),
            k.thermocouple(),
            k.truth(),
            k.status(),
            k.event(),
            k.command(),
            k.fault(),
            k.control(),
            k.describe(),
            k.alarm(),
            k.alive_rig(),
        ];
        let mut unique = all.to_vec();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), all.len(), "distinct keys");
    }

    #[test]
    fn ids_cannot_inject_key_syntax() {
        for bad in ["", "a/b", "*", "rig**", "x$y", "q?", &"x".repeat(65)] {
            assert!(RigKeys::new(bad).is_err(), "`{bad}` accepted");
        }
        assert!(RigKeys::new("rig-1").unwrap().alive_controller("c/2").is_err());
    }
}
