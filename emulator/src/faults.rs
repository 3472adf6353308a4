//! Faults an emulated serial line can be told to have, for tests of the drivers' recovery.
//!
//! Each line (the LMS200's, the P3-DX's) has its own [`LineFaults`]: bytes from the device can
//! be dropped or corrupted at random, random garbage can be injected between telegrams, the
//! device can stall (hold its output, then deliver it late in one burst), stop answering
//! altogether, the laser can be dazzled (every beam invalid), or the line unplugged (the pty hangs up, handled by the emulator). Random choices come
//! from a seeded generator, so a fault run repeats exactly.

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The fault switches of one line, and what they did.
#[derive(Debug, Clone)]
pub struct LineFaults {
    /// Probability that a byte from the device is lost.
    pub drop_probability: f64,
    /// Probability that a byte from the device arrives with one bit flipped.
    pub corrupt_probability: f64,
    /// Random bytes injected every tenth of a second between the device's bytes.
    pub garbage: bool,
    /// Until this emulator time, the device's output is held back (then sent in one burst).
    pub stalled_until_s: f64,
    /// The device ignores what it receives and sends nothing.
    pub silent: bool,
    /// The laser is dazzled: every beam of every scan reads as invalid (a scan full of NaN).
    pub dazzle: bool,
    rng: ChaCha8Rng,
    held: Vec<u8>,
    next_garbage_s: f64,
    /// Bytes dropped so far.
    pub dropped: u64,
    /// Bytes corrupted so far.
    pub corrupted: u64,
    /// Garbage bytes injected so far.
    pub injected: u64,
}

impl LineFaults {
    /// A healthy line; `seed` drives its random faults.
    pub fn new(seed: u64) -> Self {
        Self {
            drop_probability: 0.0,
            corrupt_probability: 0.0,
            garbage: false,
            stalled_until_s: 0.0,
            silent: false,
            dazzle: false,
            rng: ChaCha8Rng::seed_from_u64(seed),
            held: Vec::new(),
            next_garbage_s: 0.0,
            dropped: 0,
            corrupted: 0,
            injected: 0,
        }
    }

    /// Clears every switch (counters stay).
    pub fn clear(&mut self) {
        self.drop_probability = 0.0;
        self.corrupt_probability = 0.0;
        self.garbage = false;
        self.stalled_until_s = 0.0;
        self.silent = false;
        self.dazzle = false;
    }

    /// Whether any switch is on at `now_s`.
    pub fn any(&self, now_s: f64) -> bool {
        self.drop_probability > 0.0
            || self.corrupt_probability > 0.0
            || self.garbage
            || self.silent
            || self.dazzle
            || self.stalled_until_s > now_s
    }

    /// Filters bytes from the host to the device: a silent device hears nothing.
    pub fn to_device<'a>(&self, bytes: &'a [u8]) -> &'a [u8] {
        if self.silent { &[] } else { bytes }
    }

    /// Applies the faults to `bytes` the device sends at `now_s`; returns what reaches the host.
    /// Garbage goes in only while the line is otherwise idle (`line_idle`: nothing more of the
    /// device's is on its way), so it falls between telegrams, as noise on a quiet line does.
    pub fn from_device(&mut self, bytes: &[u8], now_s: f64, line_idle: bool) -> Vec<u8> {
        if self.silent {
            return Vec::new();
        }
        let mut out = Vec::with_capacity(bytes.len() + 16);
        for &b in bytes {
            if self.drop_probability > 0.0 && self.rng.random_bool(self.drop_probability.min(1.0)) {
                self.dropped += 1;
                continue;
            }
            if self.corrupt_probability > 0.0 && self.rng.random_bool(self.corrupt_probability.min(1.0)) {
                self.corrupted += 1;
                out.push(b ^ (1 << self.rng.random_range(0..8)));
                continue;
            }
            out.push(b);
        }
        if self.garbage && line_idle && now_s >= self.next_garbage_s {
            self.next_garbage_s = now_s + 0.1;
            let n = self.rng.random_range(1..24);
            for _ in 0..n {
                out.push(self.rng.random());
            }
            self.injected += n as u64;
        }
        if now_s < self.stalled_until_s {
            self.held.extend_from_slice(&out);
            return Vec::new();
        }
        if !self.held.is_empty() {
            let mut burst = std::mem::take(&mut self.held);
            burst.extend_from_slice(&out);
            return burst;
        }
        out
    }
}

/// One fault switch, as given on the emulator's control input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Lose each byte with this probability.
    Drop(f64),
    /// Flip a bit of each byte with this probability.
    Corrupt(f64),
    /// Inject random bytes, or stop doing so.
    Garbage(bool),
    /// Hold all output for this many seconds.
    Stall(f64),
    /// Stop answering, or answer again.
    Silent(bool),
    /// Dazzle the laser (every beam invalid), or not.
    Dazzle(bool),
    /// Unplug the line (the pty hangs up).
    HangUp,
    /// Plug the line back in.
    PlugIn,
    /// Clear every switch and plug the line in.
    Clear,
}

impl Fault {
    /// Parses `drop 0.1`, `corrupt 0.01`, `garbage on`, `stall 1.5`, `silent on`, `hangup`,
    /// `dazzle on`, `plug`, `clear`.
    pub fn parse(words: &[&str]) -> Result<Fault, String> {
        let number = |w: Option<&&str>, what: &str| -> Result<f64, String> {
            let w = w.ok_or_else(|| format!("{what} needs a number"))?;
            w.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("{what}: {w:?} is not a non-negative number"))
        };
        let switch = |w: Option<&&str>, what: &str| -> Result<bool, String> {
            match w.copied() {
                Some("on") | None => Ok(true),
                Some("off") => Ok(false),
                Some(other) => Err(format!("{what}: {other:?} is neither on nor off")),
            }
        };
        let probability = |w: Option<&&str>, what: &str| -> Result<f64, String> {
            let p = number(w, what)?;
            if p > 1.0 { Err(format!("{what}: a probability is at most 1, got {p}")) } else { Ok(p) }
        };
        match words.first().copied() {
            Some("drop") => Ok(Fault::Drop(probability(words.get(1), "drop")?)),
            Some("corrupt") => Ok(Fault::Corrupt(probability(words.get(1), "corrupt")?)),
            Some("garbage") => Ok(Fault::Garbage(switch(words.get(1), "garbage")?)),
            Some("stall") => Ok(Fault::Stall(number(words.get(1), "stall")?)),
            Some("silent") => Ok(Fault::Silent(switch(words.get(1), "silent")?)),
            Some("dazzle") => Ok(Fault::Dazzle(switch(words.get(1), "dazzle")?)),
            Some("hangup") => Ok(Fault::HangUp),
            Some("plug") => Ok(Fault::PlugIn),
            Some("clear") => Ok(Fault::Clear),
            Some(other) => Err(format!(
                "unknown fault {other:?}: expected drop P, corrupt P, garbage on|off, stall SECONDS, silent on|off, dazzle on|off, hangup, plug or clear"
            )),
            None => Err("a fault is missing: drop, corrupt, garbage, stall, silent, hangup, plug or clear".into()),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let on_off = |b: bool| if b { "on" } else { "off" };
        match self {
            Fault::Drop(p) => write!(f, "drop {p}"),
            Fault::Corrupt(p) => write!(f, "corrupt {p}"),
            Fault::Garbage(b) => write!(f, "garbage {}", on_off(*b)),
            Fault::Stall(s) => write!(f, "stall {s}"),
            Fault::Silent(b) => write!(f, "silent {}", on_off(*b)),
            Fault::Dazzle(b) => write!(f, "dazzle {}", on_off(*b)),
            Fault::HangUp => f.write_str("hangup"),
            Fault::PlugIn => f.write_str("plug"),
            Fault::Clear => f.write_str("clear"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_healthy_line_passes_bytes_untouched() {
        let mut line = LineFaults::new(1);
        let bytes: Vec<u8> = (0..=255).collect();
        assert_eq!(line.from_device(&bytes, 0.0, true), bytes);
        assert_eq!(line.to_device(&bytes), &bytes[..]);
        assert!(!line.any(0.0));
    }

    #[test]
    fn drop_and_corrupt_count_what_they_did_and_repeat_with_the_seed() {
        let bytes = vec![0u8; 10_000];
        let run = || {
            let mut line = LineFaults::new(7);
            line.drop_probability = 0.1;
            line.corrupt_probability = 0.05;
            let out = line.from_device(&bytes, 0.0, true);
            (out, line.dropped, line.corrupted)
        };
        let (out, dropped, corrupted) = run();
        assert_eq!(out.len() as u64, 10_000 - dropped);
        assert_eq!(out.iter().filter(|&&b| b != 0).count() as u64, corrupted);
        assert!((800..1200).contains(&dropped), "{dropped}");
        assert!((300..700).contains(&corrupted), "{corrupted}");
        assert_eq!(run().0, out);
    }

    #[test]
    fn a_stall_holds_output_and_releases_it_in_order() {
        let mut line = LineFaults::new(1);
        line.stalled_until_s = 1.0;
        assert!(line.from_device(&[1, 2], 0.5, true).is_empty());
        assert!(line.from_device(&[3], 0.9, true).is_empty());
        assert_eq!(line.from_device(&[4], 1.0, true), vec![1, 2, 3, 4]);
    }

    #[test]
    fn a_silent_device_neither_hears_nor_speaks() {
        let mut line = LineFaults::new(1);
        line.silent = true;
        assert!(line.from_device(&[1, 2, 3], 0.0, true).is_empty());
        assert!(line.to_device(&[1, 2, 3]).is_empty());
        line.clear();
        assert_eq!(line.from_device(&[1], 0.0, true), vec![1]);
    }

    #[test]
    fn garbage_is_injected_ten_times_a_second() {
        let mut line = LineFaults::new(3);
        line.garbage = true;
        let mut total = 0;
        for i in 0..100 {
            total += line.from_device(&[], i as f64 * 0.01, true).len();
        }
        assert_eq!(line.injected as usize, total);
        assert!(total >= 10, "{total}");
        // Never inside a telegram: only while the line is idle.
        let before = line.injected;
        for i in 100..200 {
            assert_eq!(line.from_device(&[7], i as f64 * 0.01, false), vec![7]);
        }
        assert_eq!(line.injected, before);
    }

    #[test]
    fn faults_parse_with_clear_errors() {
        assert_eq!(Fault::parse(&["drop", "0.5"]), Ok(Fault::Drop(0.5)));
        assert_eq!(Fault::parse(&["garbage"]), Ok(Fault::Garbage(true)));
        assert_eq!(Fault::parse(&["silent", "off"]), Ok(Fault::Silent(false)));
        assert_eq!(Fault::parse(&["stall", "2"]), Ok(Fault::Stall(2.0)));
        assert_eq!(Fault::parse(&["hangup"]), Ok(Fault::HangUp));
        assert!(Fault::parse(&["drop", "2"]).unwrap_err().contains("at most 1"));
        assert!(Fault::parse(&["drop"]).unwrap_err().contains("needs a number"));
        assert!(Fault::parse(&["melt"]).unwrap_err().contains("unknown fault"));
        for fault in [Fault::Drop(0.25), Fault::Garbage(false), Fault::Stall(1.5), Fault::HangUp, Fault::Clear] {
            let text = fault.to_string();
            assert_eq!(Fault::parse(&text.split(' ').collect::<Vec<_>>()), Ok(fault));
        }
    }
}
