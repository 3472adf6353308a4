//! Time, injected: the daemon runs on the monotonic clock, tests on a simulated one they step.
//! The clock is shared by every mmae daemon, so it lives in `mmae-ipc`.

pub use mmae_ipc::clock::{Clock, MonotonicClock, SimClock, monotonic_now_ns};
