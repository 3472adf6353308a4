//! Missing frames in a trial: which scans the controller does not get, and how they are lost.
//!
//! The paper's Table 4 empties the same slots of every window (the oldest frame, the middle
//! three, ...). A controller fed a stream of scans can never see that, because a frame that
//! arrives passes through every slot of its window; so the runtime dropout policy, which judges
//! the stream, is evaluated on the stream analogue of each case: the scans of the named ticks
//! of every five are lost, so every window of five consecutive ticks misses as many frames as
//! the case names.

use mmae_sim::BEAMS;
use mmae_sim::trial::{MissingFrames, WINDOW};

/// Where the frames of a named case go missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MissingIn {
    /// The named slots of every window are empty, as in the paper (network input only).
    Window,
    /// The scans of the named ticks of every five never arrive (what a controller sees).
    Stream,
}

/// Frames the controller does not get.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Missing {
    /// Every scan arrives.
    None,
    /// The same slots of every window (oldest first) are empty.
    Window {
        /// The paper's name of the case.
        case: &'static str,
        /// Empty slots, oldest first.
        slots: [bool; WINDOW],
    },
    /// The scan of tick `t` is lost when `lost[t % 5]`.
    Stream {
        /// The paper's name of the case.
        case: &'static str,
        /// Lost ticks of every five.
        lost: [bool; WINDOW],
    },
    /// Each scan is lost with this probability, independently (seeded).
    Random {
        /// Probability of losing a scan, 0..1.
        probability: f64,
    },
}

impl Missing {
    /// Parses `none`, a case of [`MissingFrames::PAPER_CASES`] (placed by `missing_in`) or
    /// `random:P`.
    pub fn parse(spec: &str, missing_in: MissingIn) -> Result<Self, String> {
        if let Some(p) = spec.strip_prefix("random:") {
            let probability: f64 = p.parse().map_err(|e| format!("--missing {spec}: {e}"))?;
            if !(0.0..=1.0).contains(&probability) {
                return Err(format!("--missing {spec}: the probability must be in 0..1"));
            }
            return Ok(Self::Random { probability });
        }
        if spec == "none" {
            return Ok(Self::None);
        }
        let case = MissingFrames::PAPER_CASES.iter().copied().find(|c| *c == spec).ok_or_else(|| {
            format!("--missing {spec}: expected none, random:P or one of {}", MissingFrames::PAPER_CASES.join(", "))
        })?;
        Ok(Self::case(case, missing_in))
    }

    /// A paper case by its name in [`MissingFrames::PAPER_CASES`].
    pub fn case(case: &'static str, missing_in: MissingIn) -> Self {
        let Some(MissingFrames::Slots(slots)) = MissingFrames::paper_case(case) else {
            unreachable!("{case} is one of the paper's cases")
        };
        match missing_in {
            MissingIn::Window => Self::Window { case, slots },
            MissingIn::Stream => Self::Stream { case, lost: slots },
        }
    }

    /// What the simulator itself drops (random loss); the other kinds are applied by the driver.
    pub fn sim_frames(&self) -> MissingFrames {
        match *self {
            Self::Random { probability } => MissingFrames::Random { probability },
            _ => MissingFrames::None,
        }
    }

    /// The window slots to empty at every step, for [`Missing::Window`].
    pub fn window_mask(&self) -> Option<[bool; WINDOW]> {
        match *self {
            Self::Window { slots, .. } => Some(slots),
            _ => None,
        }
    }

    /// Whether the scan of tick `tick` is lost on its way, for [`Missing::Stream`].
    pub fn stream_lost(&self, tick: u64) -> bool {
        match self {
            Self::Stream { lost, .. } => lost[(tick % WINDOW as u64) as usize],
            _ => false,
        }
    }

    /// The scan the controller gets at tick `tick` when the simulator gave it `scan`: none
    /// when [`Missing::Stream`] loses it on its way.
    pub fn received<'a>(&self, tick: u64, scan: Option<&'a [f32; BEAMS]>) -> Option<&'a [f32; BEAMS]> {
        if self.stream_lost(tick) { None } else { scan }
    }

    /// A short label: `none`, `oldest3 (window)`, `middle (stream)`, `random 0.1`.
    pub fn label(&self) -> String {
        match self {
            Self::None => "none".into(),
            Self::Window { case, .. } => format!("{case} (window)"),
            Self::Stream { case, .. } => format!("{case} (stream)"),
            Self::Random { probability } => format!("random {probability}"),
        }
    }
}

impl Missing {
    /// The setting a [`Missing::label`] names.
    pub fn from_label(label: &str) -> Option<Self> {
        if label == "none" {
            return Some(Self::None);
        }
        if let Some(p) = label.strip_prefix("random ") {
            return p.parse().ok().map(|probability| Self::Random { probability });
        }
        let (case, place) = label.split_once(' ')?;
        let case = MissingFrames::PAPER_CASES.iter().copied().find(|c| *c == case)?;
        match place {
            "(window)" => Some(Self::case(case, MissingIn::Window)),
            "(stream)" => Some(Self::case(case, MissingIn::Stream)),
            _ => None,
        }
    }
}

/// The paper's words for a case: `oldest3` is "oldest 3", `newest` is "most recent".
pub fn case_title(case: &str) -> String {
    let (base, three) = case.strip_suffix('3').map_or((case, false), |b| (b, true));
    let base = if base == "newest" { "most recent" } else { base };
    if three { format!("{base} 3") } else { base.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases_parse_into_window_or_stream() {
        let w = Missing::parse("middle3", MissingIn::Window).unwrap();
        assert_eq!(w.window_mask(), Some([false, true, true, true, false]));
        assert!(!w.stream_lost(2));
        let s = Missing::parse("newest", MissingIn::Stream).unwrap();
        assert_eq!(s.window_mask(), None);
        let lost: Vec<bool> = (0..10).map(|t| s.stream_lost(t)).collect();
        assert_eq!(lost.iter().filter(|l| **l).count(), 2);
        assert!(lost[4] && lost[9]);
        assert_eq!(Missing::parse("none", MissingIn::Window).unwrap(), Missing::None);
        assert_eq!(
            Missing::parse("random:0.25", MissingIn::Window).unwrap().sim_frames(),
            MissingFrames::Random { probability: 0.25 }
        );
        assert!(Missing::parse("random:2", MissingIn::Window).is_err());
        assert!(Missing::parse("sideways", MissingIn::Window).unwrap_err().contains("oldest3"));
        for m in [w, s, Missing::None, Missing::Random { probability: 0.25 }] {
            assert_eq!(Missing::from_label(&m.label()), Some(m));
        }
    }

    #[test]
    fn case_titles_use_the_papers_words() {
        assert_eq!(case_title("oldest"), "oldest");
        assert_eq!(case_title("middle3"), "middle 3");
        assert_eq!(case_title("newest3"), "most recent 3");
    }
}
