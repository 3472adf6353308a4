//! Closed-loop evaluation by time to collision, the measure of Sergeant et al. (ACRA 2015).
//!
//! A trained model drives the simulated robot from each start pose of a world until it touches
//! a wall or the cap is reached, in-process and far faster than real time. The pieces:
//! [`trial`] (one trial's record and the success rule), [`policy`] (the model under test as a
//! simulator policy: the engine alone, or the controller core with its dropout policy),
//! [`runner`] (jobs, seeds and the per-trial runner), [`lockstep`] (every trial of a run
//! stepped together), [`shard`] (trial sets split over machines and joined again), [`suite`] (many generated
//! worlds no model was trained on, every mode), and
//! [`paper`] (the paper's experiments, tables and report). The `mmae eval` commands are a thin
//! layer over this crate.

pub mod lockstep;
pub mod missing;
pub mod paper;
pub mod paths;
pub mod plot;
pub mod policy;
pub mod progress;
pub mod runner;
pub mod shard;
pub mod suite;
pub mod table;
pub mod trial;

pub use missing::{Missing, MissingIn};
pub use runner::{Job, RunObserver, Runner, StepLog, Unwatched, run_jobs, total_ticks, trial_seed};
pub use trial::{TrialRecord, is_success};
