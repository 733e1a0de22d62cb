//! A campaign's journal (`journal.jsonl`): one JSON line per scored episode, written and synced
//! before the next is scored, so that a campaign whose process is killed can be resumed where it
//! stopped and still end with the reports an uninterrupted campaign writes.
//!
//! The first line is the header: the campaign itself (as TOML, overrides applied), its seed and
//! episode count, digests of the campaign, of the schedule drawn from it and of the rig's
//! configuration, the detector and the loop mode. A resume against another campaign is refused,
//! naming what differs. Every later line is an episode (its schedule position, the rig that ran
//! it, its record before any detector's alarms, the first contact exactly, and what each detector
//! said), a rig dropped from the campaign, or the end of a run that wrote its reports.
//!
//! A process killed while writing leaves at most its last line torn: a line without its newline,
//! or one that does not parse, is dropped on reading (the episode runs again); any other line
//! that does not parse is an error naming it.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::campaign::{Campaign, Episode};
use super::fleet::{RigJoin, RigLoss};
use super::score::EpisodeRecord;
use super::Heard;
use crate::rig::{LoopMode, RigConfig};
use crate::rig_params::RigParams;

/// The journal's file name in a campaign's output directory.
pub const FILE: &str = "journal.jsonl";

/// The journal's format; a journal of another format is refused.
pub const FORMAT: u32 = 1;

/// Why a journal cannot be written, read or resumed.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("{path}: {what}")]
    Io { path: String, what: &'static str, source: std::io::Error },
    #[error("{path}: {what}: {reason}")]
    Encode { path: String, what: &'static str, reason: String },
    #[error("{path}: no complete header line: the campaign never started; start it afresh")]
    NoHeader { path: String },
    #[error("{path}, line {line}: {reason}")]
    Corrupt { path: String, line: usize, reason: String },
    #[error("{path} was written by another campaign ({}); resume with the first run's options, or with none (the journal holds its campaign)", .differences.join("; "))]
    Mismatch { path: String, differences: Vec<String> },
}

type Result<T, E = JournalError> = std::result::Result<T, E>;

/// The journal's first line: what campaign it belongs to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    pub format: u32,
    pub seed: u64,
    /// Episodes the campaign holds.
    pub episodes: u32,
    /// Digest of the campaign (overrides applied).
    pub campaign_digest: String,
    /// Digest of the schedule drawn from it (guards against a build that draws another).
    pub schedule_digest: String,
    /// Digest of the rig's parameters and configuration (case applied).
    pub rig_digest: String,
    /// `reference`, `none` or `external`.
    pub detector: String,
    /// External detectors waited for at each episode's end.
    pub detector_ids: Vec<String>,
    pub mode: LoopMode,
    /// The campaign, as TOML (floats written exactly), so that a resume needs no `--campaign`.
    pub campaign: String,
    /// The rig configuration file the first run used (none: the bundled one), for messages.
    pub rig_config: Option<String>,
    /// The first run's `--set` overrides, for messages.
    pub rig_set: Vec<String>,
    /// The id the campaign's leases carry (`LeaseOptions::campaign_id`): a resume claims its rigs
    /// under it, so the leases its killed run left are its own, not another campaign's.
    #[serde(default)]
    pub campaign_id: String,
}

/// What a header is made from.
pub struct HeaderInput<'a> {
    pub campaign: &'a Campaign,
    pub schedule: &'a [Episode],
    pub params: &'a RigParams,
    pub cfg: &'a RigConfig,
    pub detector: &'a str,
    pub detector_ids: &'a [String],
    pub mode: LoopMode,
    pub rig_config: Option<&'a Path>,
    pub rig_set: &'a [String],
    pub campaign_id: &'a str,
}

/// FNV-1a (64 bit) of `bytes`, as 16 hex digits: stable across builds and platforms.
pub fn digest(bytes: &[u8]) -> String {
    use std::hash::Hasher;
    let mut h = fnv::FnvHasher::default();
    h.write(bytes);
    format!("{:016x}", h.finish())
}

fn json_digest<T: Serialize>(v: &T, what: &'static str) -> Result<String> {
    let s = serde_json::to_string(v).map_err(|e| JournalError::Encode {
        path: FILE.into(),
        what,
        reason: e.to_string(),
    })?;
    Ok(digest(s.as_bytes()))
}

impl Header {
    /// The header of the campaign `i` describes.
    pub fn new(i: &HeaderInput<'_>) -> Result<Header> {
        let campaign = toml::to_string(i.campaign).map_err(|e| JournalError::Encode {
            path: FILE.into(),
            what: "writing the campaign as TOML",
            reason: e.to_string(),
        })?;
        Ok(Header {
            format: FORMAT,
            seed: i.campaign.seed,
            episodes: i.campaign.episodes,
            campaign_digest: json_digest(i.campaign, "digesting the campaign")?,
            schedule_digest: json_digest(&i.schedule, "digesting the schedule")?,
            rig_digest: json_digest(&(i.params, i.cfg), "digesting the rig configuration")?,
            detector: i.detector.to_string(),
            detector_ids: i.detector_ids.to_vec(),
            mode: i.mode,
            campaign,
            rig_config: i.rig_config.map(|p| p.display().to_string()),
            rig_set: i.rig_set.to_vec(),
            campaign_id: i.campaign_id.to_string(),
        })
    }

    /// The campaign the header holds.
    pub fn campaign(&self) -> Result<Campaign, super::campaign::CampaignError> {
        Campaign::parse(&self.campaign, "the journal's campaign")
    }

    /// What differs between the journal's header (`self`) and this run's, each named; empty when
    /// they belong to the same campaign.
    pub fn differences(&self, here: &Header) -> Vec<String> {
        let mut d = Vec::new();
        let mut differ = |what: &str, journal: String, this: String| {
            if journal != this {
                d.push(format!("{what}: the journal's {journal}, this run's {this}"));
            }
        };
        differ("format", self.format.to_string(), here.format.to_string());
        differ("seed (--seed)", self.seed.to_string(), here.seed.to_string());
        differ("episodes (--episodes)", self.episodes.to_string(), here.episodes.to_string());
        differ("detector (--detector)", self.detector.clone(), here.detector.clone());
        differ(
            "detector ids (--detector-id)",
            format!("{:?}", self.detector_ids),
            format!("{:?}", here.detector_ids),
        );
        differ("loop mode (--mode)", format!("{:?}", self.mode), format!("{:?}", here.mode));
        if self.campaign_digest != here.campaign_digest {
            // Name the campaign's keys that differ (seed and episodes are named above).
            let keys = match (self.campaign(), here.campaign()) {
                (Ok(a), Ok(b)) => {
                    let (a, b) = (serde_json::to_value(&a).ok(), serde_json::to_value(&b).ok());
                    let (a, b) =
                        (a.as_ref().and_then(|v| v.as_object()), b.as_ref().and_then(|v| v.as_object()));
                    match (a, b) {
                        (Some(a), Some(b)) => a
                            .iter()
                            .filter(|(k, v)| *k != "seed" && *k != "episodes" && b.get(*k) != Some(*v))
                            .map(|(k, _)| if k == "faults" { "fault".to_string() } else { k.clone() })
                            .collect::<Vec<_>>(),
                        _ => Vec::new(),
                    }
                }
                _ => Vec::new(),
            };
            if !keys.is_empty() {
                d.push(format!("campaign (--campaign): its {} differ", keys.join(", ")));
            } else if self.seed == here.seed && self.episodes == here.episodes {
                d.push(format!(
                    "campaign digest: the journal's {}, this run's {}",
                    self.campaign_digest, here.campaign_digest
                ));
            }
        } else if self.schedule_digest != here.schedule_digest {
            d.push(format!(
                "schedule: the same campaign draws another schedule here (digest {}, the journal's {}): \
                 another build of flywheel-hil",
                here.schedule_digest, self.schedule_digest
            ));
        }
        if self.rig_digest != here.rig_digest {
            let source = |c: &Option<String>, s: &[String]| {
                format!(
                    "{}{}",
                    c.as_deref().unwrap_or("the bundled rig config"),
                    if s.is_empty() { String::new() } else { format!(" with --set {}", s.join(" --set ")) }
                )
            };
            d.push(format!(
                "rig configuration (--config, --set): the journal's digest {} ({}), this run's {} ({})",
                self.rig_digest,
                source(&self.rig_config, &self.rig_set),
                here.rig_digest,
                source(&here.rig_config, &here.rig_set)
            ));
        }
        d
    }
}

/// `Option<f64>` written as the shortest decimal that reads back to the same bits (a JSON
/// string: a JSON number could come back one ulp off).
mod exact {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => s.serialize_some(&format!("{x:?}")),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Option::<String>::deserialize(d)?
            .map(|t| t.parse::<f64>().map_err(|e| serde::de::Error::custom(format!("`{t}`: {e}"))))
            .transpose()
    }
}

/// One scored episode as the journal holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scored {
    /// The episode's position in the schedule (its index).
    pub episode: usize,
    /// The rig that ran it (its share of the rig tally).
    pub rig: String,
    /// Its record before any detector's alarms: label, length, end state.
    pub record: EpisodeRecord,
    /// The rig's first catcher-bearing contact [s], exactly (the record's label rounds it
    /// through JSON).
    #[serde(with = "exact")]
    pub first_contact_s: Option<f64>,
    /// What each detector said: its alarms and its last heartbeat.
    pub heard: BTreeMap<String, Heard>,
    /// The journal line it was read from (1-based; 0 when not read).
    #[serde(skip)]
    pub line: usize,
}

/// One line of the journal.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Line {
    /// The first line.
    Header(Header),
    /// An episode scored.
    Episode(Scored),
    /// A rig dropped mid-episode (its episode runs again).
    Lost(RigLoss),
    /// A rig taken in after the campaign's start got its first episode.
    Joined(RigJoin),
    /// A run wrote its reports after scoring this many episodes.
    End { episodes: u64 },
}

/// A journal as read back.
#[derive(Debug, Clone)]
pub struct Journal {
    pub path: PathBuf,
    pub header: Header,
    /// The episodes scored, in the order they were written.
    pub scored: Vec<Scored>,
    pub lost: Vec<RigLoss>,
    pub joined: Vec<RigJoin>,
    /// The last line is an end: the run that wrote it finished and wrote its reports.
    pub ended: bool,
    /// The torn last line dropped, if there was one.
    pub torn: Option<Torn>,
    /// Bytes of the journal up to the end of its last whole line.
    pub valid_len: u64,
}

/// A torn last line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Torn {
    /// Its line number (1-based).
    pub line: usize,
    pub bytes: usize,
    pub reason: String,
}

/// The journal's path in directory `dir`.
pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// Reads the journal at `path`, dropping a torn last line (see [`Journal::torn`]); a line before
/// it that does not parse, a missing header or an episode journaled twice is an error naming
/// the line.
pub fn read(path: &Path) -> Result<Journal> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| JournalError::Io {
        path: p.clone(),
        what: "reading the journal",
        source,
    })?;
    // (start, end without the newline, has its newline)
    let mut lines: Vec<(usize, usize, bool)> = Vec::new();
    let mut start = 0;
    while start < bytes.len() {
        match bytes[start..].iter().position(|&b| b == b'\n') {
            Some(n) => {
                lines.push((start, start + n, true));
                start += n + 1;
            }
            None => {
                lines.push((start, bytes.len(), false));
                start = bytes.len();
            }
        }
    }
    let mut parsed: Vec<Line> = Vec::with_capacity(lines.len());
    let mut torn = None;
    let mut valid_len = 0u64;
    for (i, &(s, e, newline)) in lines.iter().enumerate() {
        let last = i + 1 == lines.len();
        let r = std::str::from_utf8(&bytes[s..e])
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str::<Line>(t).map_err(|e| e.to_string()));
        match (r, newline) {
            (Ok(l), true) => {
                parsed.push(l);
                valid_len = (e + 1) as u64;
            }
            (_, false) => {
                let reason = "a partial line (no newline at its end)".to_string();
                torn = Some(Torn { line: i + 1, bytes: e - s, reason });
            }
            (Err(reason), true) if last => torn = Some(Torn { line: i + 1, bytes: e - s, reason }),
            (Err(reason), true) => return Err(JournalError::Corrupt { path: p, line: i + 1, reason }),
        }
    }
    let mut it = parsed.into_iter().enumerate();
    let header = match it.next() {
        Some((_, Line::Header(h))) => h,
        Some(_) => {
            let reason = "the first line is not the journal's header".to_string();
            return Err(JournalError::Corrupt { path: p, line: 1, reason });
        }
        None => return Err(JournalError::NoHeader { path: p }),
    };
    if header.format != FORMAT {
        let reason = format!("journal format {}, this build reads {FORMAT}", header.format);
        return Err(JournalError::Corrupt { path: p, line: 1, reason });
    }
    let mut j = Journal {
        path: path.to_path_buf(),
        header,
        scored: Vec::new(),
        lost: Vec::new(),
        joined: Vec::new(),
        ended: false,
        torn,
        valid_len,
    };
    for (i, l) in it {
        let line = i + 1;
        j.ended = matches!(l, Line::End { .. });
        match l {
            Line::Header(_) => {
                let reason = "a second header".to_string();
                return Err(JournalError::Corrupt { path: p, line, reason });
            }
            Line::Episode(mut s) => {
                if let Some(before) = j.scored.iter().find(|x| x.episode == s.episode) {
                    let reason = format!("episode {} again (first on line {})", s.episode, before.line);
                    return Err(JournalError::Corrupt { path: p, line, reason });
                }
                if s.episode >= j.header.episodes as usize {
                    let reason = format!("episode {}, but the campaign has {}", s.episode, j.header.episodes);
                    return Err(JournalError::Corrupt { path: p, line, reason });
                }
                s.line = line;
                j.scored.push(s);
            }
            Line::Lost(l) => j.lost.push(l),
            Line::Joined(r) => j.joined.push(r),
            Line::End { .. } => {}
        }
    }
    Ok(j)
}

/// Appends lines to a journal, each written, flushed and synced before the call returns.
pub struct Writer {
    file: File,
    path: PathBuf,
}

impl Writer {
    /// Creates (or empties) the journal at `path` and writes its header.
    pub fn create(path: &Path, header: &Header) -> Result<Writer> {
        let p = path.display().to_string();
        let file = File::create(path).map_err(|source| JournalError::Io {
            path: p.clone(),
            what: "creating the journal",
            source,
        })?;
        let mut w = Writer { file, path: path.to_path_buf() };
        w.write(&Line::Header(header.clone()))?;
        // The new file's directory entry, so that the journal outlives a crash of the host too.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            File::open(dir).and_then(|d| d.sync_all()).map_err(|source| JournalError::Io {
                path: p,
                what: "syncing the journal's directory",
                source,
            })?;
        }
        Ok(w)
    }

    /// Opens journal `j` to append to it, cutting a torn last line away.
    pub fn append(j: &Journal) -> Result<Writer> {
        let p = j.path.display().to_string();
        let io = |what: &'static str| {
            let p = p.clone();
            move |source| JournalError::Io { path: p, what, source }
        };
        let mut file = OpenOptions::new().write(true).open(&j.path).map_err(io("opening the journal"))?;
        file.set_len(j.valid_len).map_err(io("cutting the torn last line away"))?;
        file.sync_data().map_err(io("syncing the journal"))?;
        file.seek(SeekFrom::End(0)).map_err(io("seeking to the journal's end"))?;
        Ok(Writer { file, path: j.path.clone() })
    }

    /// Appends `line`: written, flushed and synced to the disk before returning.
    pub fn write(&mut self, line: &Line) -> Result<()> {
        let p = self.path.display().to_string();
        let mut text = serde_json::to_string(line).map_err(|e| JournalError::Encode {
            path: p.clone(),
            what: "encoding a line",
            reason: e.to_string(),
        })?;
        text.push('\n');
        let io = |what: &'static str| {
            let p = p.clone();
            move |source| JournalError::Io { path: p, what, source }
        };
        self.file.write_all(text.as_bytes()).map_err(io("appending a line"))?;
        self.file.flush().map_err(io("flushing the journal"))?;
        self.file.sync_data().map_err(io("syncing the journal"))
    }

    /// The journal's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
