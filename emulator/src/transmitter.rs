//! The output side of an emulated serial line: bytes leave at the line's rate, one after
//! another, as a UART shifts them out.
//!
//! A device queues bytes with the rate they are sent at and the earliest time they may start;
//! they start once the line is free, and byte `i` of a burst is on the line (all ten bits of
//! 8N1) `(i + 1) * 10 / rate` seconds after the burst started. [`take_due`](Transmitter::take_due)
//! hands over the bytes that are complete by a given time, so a reader of the pty sees a
//! telegram arrive over its line time, as it would from a real device. Bytes keep the rate they
//! were queued with: a rate change affects only what is queued after it.

use std::collections::VecDeque;

/// Bits on the line per byte: start, 8 data, stop.
pub const BITS_PER_BYTE: f64 = 10.0;

/// Seconds `bytes` bytes take on the line at `bits_per_second`.
pub fn line_time_s(bytes: usize, bits_per_second: u32) -> f64 {
    bytes as f64 * BITS_PER_BYTE / f64::from(bits_per_second.max(1))
}

#[derive(Debug, Clone)]
struct Burst {
    bytes: Vec<u8>,
    start_s: f64,
    bits_per_second: u32,
    byte_s: f64,
    /// Bytes already handed over.
    sent: usize,
}

impl Burst {
    fn end_s(&self) -> f64 {
        self.start_s + self.bytes.len() as f64 * self.byte_s
    }
}

/// Bytes queued on one line; see the module documentation.
#[derive(Debug, Clone, Default)]
pub struct Transmitter {
    bursts: VecDeque<Burst>,
    /// When the last byte ever queued is on the line.
    last_end_s: f64,
}

impl Transmitter {
    /// An idle line.
    pub fn new() -> Self {
        Self::default()
    }

    /// When the last byte queued is on the line (`None`: nothing queued).
    pub fn busy_until_s(&self) -> Option<f64> {
        self.bursts.back().map(Burst::end_s)
    }

    /// When a burst queued now, to start no earlier than `earliest_s`, would start.
    pub fn free_at_s(&self, earliest_s: f64) -> f64 {
        self.last_end_s.max(earliest_s)
    }

    /// Queues `bytes` at `bits_per_second`, to start at `earliest_s` or when the line is free,
    /// whichever is later; returns when the burst starts and when its last byte is on the line.
    pub fn send(&mut self, bytes: &[u8], bits_per_second: u32, earliest_s: f64) -> (f64, f64) {
        let start_s = self.free_at_s(earliest_s);
        let burst =
            Burst { bytes: bytes.to_vec(), start_s, bits_per_second, byte_s: line_time_s(1, bits_per_second), sent: 0 };
        let end_s = burst.end_s();
        if !bytes.is_empty() {
            self.bursts.push_back(burst);
            self.last_end_s = end_s;
        }
        (start_s, end_s)
    }

    /// Appends to `out` every byte completely on the line by `now_s`.
    pub fn take_due(&mut self, now_s: f64, out: &mut Vec<u8>) {
        self.take_due_with_rate(now_s, |bytes, _| out.extend_from_slice(bytes));
    }

    /// Hands every byte completely on the line by `now_s` to `f`, with the rate it was sent at
    /// (a host at another rate hears it as noise).
    pub fn take_due_with_rate(&mut self, now_s: f64, mut f: impl FnMut(&[u8], u32)) {
        while let Some(burst) = self.bursts.front_mut() {
            // Byte i is complete at start + (i + 1) * byte time; a hair of slack absorbs the
            // rounding of a caller that wakes exactly at a burst's end.
            let complete = ((now_s - burst.start_s) / burst.byte_s + 1e-6).floor();
            let due = (complete.max(0.0) as usize).min(burst.bytes.len());
            if due > burst.sent {
                f(&burst.bytes[burst.sent..due], burst.bits_per_second);
                burst.sent = due;
            }
            if burst.sent < burst.bytes.len() {
                break;
            }
            self.bursts.pop_front();
        }
    }

    /// When the burst being sent now ends: a caller that wakes then hands over its last byte on
    /// time (`None`: nothing queued).
    pub fn current_end_s(&self) -> Option<f64> {
        self.bursts.front().map(Burst::end_s)
    }

    /// Forgets everything queued (the line was unplugged or the device reset); the line is
    /// free from `now_s`.
    pub fn clear(&mut self, now_s: f64) {
        self.bursts.clear();
        self.last_end_s = now_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_arrive_over_their_line_time_one_burst_after_another() {
        let mut tx = Transmitter::new();
        // 372 bytes at 38400 baud: 96.875 ms.
        let telegram = vec![0x55u8; 372];
        let (start, end) = tx.send(&telegram, 38400, 1.0);
        assert_eq!(start, 1.0);
        assert!((end - 1.096875).abs() < 1e-12);
        let mut out = Vec::new();
        tx.take_due(0.5, &mut out);
        assert!(out.is_empty());
        tx.take_due(1.0 + 10.0 / 38400.0, &mut out);
        assert_eq!(out.len(), 1);
        tx.take_due(1.05, &mut out);
        assert_eq!(out.len(), (0.05 * 3840.0) as usize);
        tx.take_due(end, &mut out);
        assert_eq!(out.len(), 372);
        assert_eq!(tx.busy_until_s(), None);
        // A reply queued while a burst is on the line waits for it, at its own rate.
        tx.send(&telegram, 38400, 2.0);
        let (start, end) = tx.send(&[1, 2, 3], 9600, 2.01);
        assert!((start - 2.096875).abs() < 1e-12);
        assert!((end - start - 3.0 * 10.0 / 9600.0).abs() < 1e-12);
        out.clear();
        tx.take_due(end - 1e-4, &mut out);
        assert_eq!(out.len(), 372 + 2);
        tx.take_due(end, &mut out);
        assert_eq!(&out[372..], &[1, 2, 3]);
    }

    #[test]
    fn a_late_caller_gets_everything_due_at_once_and_clear_drops_the_rest() {
        let mut tx = Transmitter::new();
        tx.send(&[9; 100], 500_000, 0.0);
        let mut out = Vec::new();
        tx.take_due(0.001, &mut out);
        assert_eq!(out.len(), 50);
        tx.clear(0.001);
        tx.take_due(1.0, &mut out);
        assert_eq!(out.len(), 50);
        assert_eq!(tx.free_at_s(3.0), 3.0);
        assert_eq!(tx.free_at_s(0.0), 0.001);
    }
}
