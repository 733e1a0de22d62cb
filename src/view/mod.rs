//! Watching a rig: the display topics shared by the live Foxglove bridge and the recorder, and
//! the bridge itself.

pub mod bridge;
pub mod display;
pub mod viewer;
