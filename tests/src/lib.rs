//! Helpers of the system tests: the stack launcher ([`mmae_stack`]) on the binaries built
//! beside the tests, with test conveniences (a service prefix per test, panics that carry the
//! processes' logs), and paths of the workspace.
//!
//! Every stack gets its own iceoryx2 service prefix and its own pty folder, so the tests run
//! in parallel.

use std::ops::{Deref, DerefMut};
use std::path::{Path, PathBuf};
use std::time::Duration;

pub use mmae_stack::{Daemon, Emulator, Programs, Reports, Role, StackOptions};
use serde_json::Value;

/// The workspace root (the folder of the root `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is inside the workspace").to_path_buf()
}

/// A binary of the workspace, built beside the running test (`target/<profile>/NAME`).
///
/// `cargo nextest run --workspace` and `cargo test --workspace` build every package's binaries
/// before running the tests; running this package alone needs `cargo build --bins` first.
pub fn binary(name: &str) -> PathBuf {
    let dir = mmae_stack::test_profile_dir().unwrap_or_else(|e| panic!("{e}"));
    mmae_stack::built(&dir.join(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// CLOCK_MONOTONIC now, nanoseconds: the clock of the emulator's `mono_ns` and every stamp.
pub fn now_ns() -> u64 {
    mmae_ipc::monotonic_now_ns()
}

/// [`mmae_stack::Stack`] started from the test binaries under a service prefix of the test's.
pub struct Stack(mmae_stack::Stack);

impl Stack {
    /// Starts everything; `name` makes the service prefix unique to the test. Relative weights
    /// are found from the workspace root.
    pub fn start(name: &str, options: &StackOptions) -> Stack {
        let mut options = options.clone();
        options.prefix = format!("systest-{}-{name}", std::process::id());
        if options.weights.is_relative() {
            options.weights = workspace_root().join(&options.weights);
        }
        let programs = Programs::beside_test().unwrap_or_else(|e| panic!("{e}"));
        Stack(mmae_stack::Stack::launch(&programs, &options).unwrap_or_else(|e| panic!("starting the stack: {e}")))
    }

    /// Waits until the robot is driving (a non-zero command reached the emulated motors).
    pub fn wait_until_driving(&self, timeout: Duration) -> Value {
        self.0
            .wait_until_driving(timeout)
            .unwrap_or_else(|| panic!("the robot did not start driving within {timeout:?}\n{}", self.logs()))
    }
}

impl Deref for Stack {
    type Target = mmae_stack::Stack;

    fn deref(&self) -> &mmae_stack::Stack {
        &self.0
    }
}

impl DerefMut for Stack {
    fn deref_mut(&mut self) -> &mut mmae_stack::Stack {
        &mut self.0
    }
}
