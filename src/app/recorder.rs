//! The recorder's body.

use std::path::Path;

use anyhow::Result;

use super::net::{rig_presence_line, run_for, ZenohArgs};
use crate::transport::node;

/// The recorder's body: records `rig_id` to `path` for `duration_s` (or until killed), split
/// into parts as `split` says.
pub fn record_job(
    z: &ZenohArgs,
    rig_id: &str,
    path: &Path,
    duration_s: Option<f64>,
    split: crate::record::Split,
) -> Result<()> {
    let session = z.open()?;
    let rec = crate::record::Recorder::start_split(&session, rig_id, path, split)?;
    let _rig = node::watch_rig(&session, rig_id, rig_presence_line("recorder".into(), rig_id.into()))?;
    run_for(duration_s)?;
    let stats = rec.finish()?;
    out!("{}", serde_json::to_string_pretty(&stats)?);
    Ok(())
}
