//! One robot's input state: the 5-frame laser window, which frames are real scans and the
//! PGCI commands to feed back. [`Engine`](crate::Engine) has one; the batched engine one per
//! robot, so both advance a window by the same code.

use mmae_weights::Normalisation;

use crate::buf::Buf;
use crate::engine::{BEAMS, COMMAND_LEN, FRAMES, LASER_LEN};
use crate::error::ScanError;
use crate::kernels::padded;

/// A window of normalised frames, oldest first, and the feedback that goes with it.
pub(crate) struct Window {
    /// Normalised laser window, oldest frame first, padded with zeros.
    pub(crate) laser: Buf<f32>,
    /// Which frames of the window are real scans.
    pub(crate) present: [bool; FRAMES],
    /// PGCI: the normalised commands generated while the four older frames were the newest.
    pub(crate) commands: [[f32; 2]; FRAMES - 1],
    /// PGCI: the command generated for the newest frame, once a step ran.
    pub(crate) generated: Option<[f32; 2]>,
}

impl Window {
    /// An empty window, as after load.
    pub(crate) fn new() -> Self {
        Self {
            laser: Buf::zeroed(padded(LASER_LEN)),
            present: [false; FRAMES],
            commands: [[0.0; 2]; FRAMES - 1],
            generated: None,
        }
    }

    /// Moves the window on by one frame: the oldest frame leaves, the newest slot is empty.
    fn shift(&mut self) {
        let x = self.laser.as_mut_slice();
        x.copy_within(BEAMS..LASER_LEN, 0);
        x[LASER_LEN - BEAMS..LASER_LEN].fill(0.0);
        self.present.copy_within(1.., 0);
        self.present[FRAMES - 1] = false;
        self.commands.copy_within(1.., 0);
        // A frame that was never stepped has no generated command: it feeds back as zero.
        self.commands[FRAMES - 2] = self.generated.take().unwrap_or([0.0; 2]);
    }

    /// See [`Engine::push_scan`](crate::Engine::push_scan).
    pub(crate) fn push_scan(
        &mut self,
        norm: &Normalisation,
        max_range_m: f32,
        ranges_m: &[f32; BEAMS],
    ) -> Result<(), ScanError> {
        if let Some((beam, &value)) = ranges_m.iter().enumerate().find(|(_, r)| !(r.is_finite() && **r >= 0.0)) {
            self.push_missing();
            return Err(ScanError::BadRange { beam, value });
        }
        self.shift();
        let (mean, std) = (norm.laser_mean, norm.laser_std);
        let newest = &mut self.laser.as_mut_slice()[LASER_LEN - BEAMS..LASER_LEN];
        for (z, r) in newest.iter_mut().zip(ranges_m) {
            *z = (r.min(max_range_m) - mean) / std;
        }
        self.present[FRAMES - 1] = true;
        Ok(())
    }

    /// See [`Engine::push_missing`](crate::Engine::push_missing).
    pub(crate) fn push_missing(&mut self) {
        self.shift();
    }

    /// See [`Engine::reset`](crate::Engine::reset).
    pub(crate) fn reset(&mut self) {
        self.laser.as_mut_slice().fill(0.0);
        self.present = [false; FRAMES];
        self.commands = [[0.0; 2]; FRAMES - 1];
        self.generated = None;
    }

    /// The command input of a PGCI step: the four fed-back commands, zero for the newest.
    pub(crate) fn command_input(&self) -> [f32; COMMAND_LEN] {
        let mut c = [0.0; COMMAND_LEN];
        for (k, cmd) in self.commands.iter().enumerate() {
            c[2 * k..2 * k + 2].copy_from_slice(cmd);
        }
        c
    }
}
