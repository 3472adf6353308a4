//! The emulator's ground truth on iceoryx2 (`mmae/ground_truth`): where the simulated robot
//! really is, 20 times a second, with the world it drives in, for `mmae view` and tests.

use std::path::Path;

use anyhow::{Context, Result};
use mmae_emulator::Emulator;
use mmae_ipc::{GroundTruth, Publisher, Services, open_ground_truth, truth_flags};

/// Seconds between two ground-truth messages (the SIPs come every 100 ms; the view moves the
/// robot between them).
pub const PERIOD_S: f64 = 0.05;

/// Publishes the emulator's state at [`PERIOD_S`].
pub struct TruthPublisher {
    // Dropped after the publisher.
    publisher: Publisher<GroundTruth>,
    _node: iceoryx2::node::Node<mmae_ipc::Ipc>,
    world: String,
    seq: u64,
    next_ns: u64,
    failed: bool,
}

impl TruthPublisher {
    /// Opens `mmae/ground_truth` under `services` for the world given as `world` on the
    /// command line (a built-in name, or a map file, which is named by its absolute path so a
    /// viewer started elsewhere finds it).
    pub fn open(services: &Services, world: &str) -> Result<Self> {
        let node = mmae_ipc::create_node(Some(mmae_ipc::node_names::EMULATOR))?;
        let publisher = open_ground_truth(&node, services)
            .with_context(|| format!("opening {}", services.ground_truth().data.as_str()))?
            .publisher()
            .context("creating the ground-truth publisher")?;
        let world = match std::fs::canonicalize(Path::new(world)) {
            Ok(path) if mmae_sim::World::builtin(world).is_none() => path.to_string_lossy().into_owned(),
            _ => world.to_owned(),
        };
        if world.len() > GroundTruth::WORLD_LEN {
            eprintln!(
                "the world's path is longer than {} bytes: viewers will not find its map",
                GroundTruth::WORLD_LEN
            );
        }
        Ok(Self { publisher, _node: node, world, seq: 0, next_ns: 0, failed: false })
    }

    /// Publishes the state at `now_ns` (CLOCK_MONOTONIC) if the period has passed.
    pub fn observe(&mut self, emulator: &Emulator, now_ns: u64) {
        if now_ns < self.next_ns {
            return;
        }
        self.next_ns = now_ns + (PERIOD_S * 1e9) as u64;
        self.seq += 1;
        let base = emulator.base();
        let (pose, velocity) = (base.pose(), base.velocity());
        let mut truth = GroundTruth::new(now_ns, self.seq, &self.world);
        truth.x_m = pose.x;
        truth.y_m = pose.y;
        truth.theta_rad = pose.theta;
        truth.distance_m = base.distance_m();
        truth.collisions = base.collisions();
        truth.linear_mps = velocity.linear_mps as f32;
        truth.angular_rps = velocity.angular_rps as f32;
        if base.in_contact() {
            truth.flags |= truth_flags::IN_CONTACT;
        }
        match self.publisher.send(&truth) {
            Ok(_) => self.failed = false,
            // Said once per run of failures: the devices matter more than the viewer.
            Err(e) if !self.failed => {
                self.failed = true;
                eprintln!("cannot publish the ground truth: {e}");
            }
            Err(_) => {}
        }
    }
}
