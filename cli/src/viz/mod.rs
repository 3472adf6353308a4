//! What mmae shows in Foxglove, live (`mmae view`, over Foxglove's WebSocket protocol) and in
//! MCAP logs (demo runs, live recordings, exported data sets, evaluation trials).
//!
//! Built on the official `foxglove` crate: its standard messages (LaserScan, FrameTransform,
//! PoseInFrame, PosesInFrame, SceneUpdate, Grid, Log) where Foxglove has one, JSON with a JSON
//! Schema for mmae's own (velocity commands with their flags and confidence, odometry, node
//! status, ground truth), its WebSocket server and its MCAP writer. One set of topics
//! ([`topics`]) serves every use, so a layout made for the live view opens every log too.

pub mod json;
pub mod live;
pub mod mcap_file;
pub mod scene;
pub mod topics;
pub mod trial;

/// Unix time now, nanoseconds.
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}
