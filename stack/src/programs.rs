//! Where the stack's programs are: the `mmae` tool runs every part itself (`mmae emulate`,
//! `mmae __daemon NAME`); the system tests run the installed-style binaries built beside them.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::error::StartError;

/// A process of the stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// `mmae emulate`: the world, the emulated LMS200 and P3-DX.
    Emulator,
    /// `mmae-laser-driver`.
    LaserDriver,
    /// `mmae-controller`.
    Controller,
    /// `mmae-motor-bridge`.
    MotorBridge,
}

impl Role {
    /// The three daemons.
    pub const DAEMONS: [Role; 3] = [Role::LaserDriver, Role::Controller, Role::MotorBridge];

    /// The short name of logs and messages (and of `mmae __daemon NAME`).
    pub fn name(self) -> &'static str {
        match self {
            Role::Emulator => "emulator",
            Role::LaserDriver => "laser-driver",
            Role::Controller => "controller",
            Role::MotorBridge => "motor-bridge",
        }
    }

    /// The installed binary's file name.
    pub fn binary(self) -> &'static str {
        match self {
            Role::Emulator => "mmae",
            Role::LaserDriver => "mmae-laser-driver",
            Role::Controller => "mmae-controller",
            Role::MotorBridge => "mmae-motor-bridge",
        }
    }
}

/// How the stack's processes are started.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Programs {
    /// One executable that is every part: `EXE emulate ARGS`, `EXE __daemon NAME ARGS` (the
    /// `mmae` tool, so `cargo run --bin mmae` is all that needs building).
    MultiCall(PathBuf),
    /// The separate binaries in one folder: `DIR/mmae emulate ARGS`, `DIR/mmae-controller
    /// ARGS`, ... (as installed, or as cargo builds them in `target/<profile>/`).
    Folder(PathBuf),
}

impl Programs {
    /// The running executable as the multi-call `mmae`.
    pub fn this_executable() -> Result<Programs, StartError> {
        let exe = std::env::current_exe().map_err(|source| StartError::Io {
            what: "finding",
            path: "the running executable".into(),
            source,
        })?;
        Ok(Programs::MultiCall(exe))
    }

    /// The binaries cargo built beside the running test: a test runs from
    /// `target/<profile>/deps/`, the binaries are in `target/<profile>/`. Checks that they are
    /// built (`cargo nextest run --workspace` and `cargo test --workspace` build them; running
    /// one package's tests alone needs `cargo build --bins` first).
    pub fn beside_test() -> Result<Programs, StartError> {
        let dir = test_profile_dir()?;
        for role in [Role::Emulator, Role::LaserDriver, Role::Controller, Role::MotorBridge] {
            built(&dir.join(role.binary()))?;
        }
        Ok(Programs::Folder(dir))
    }

    /// The executable and the leading arguments that start `role`.
    pub fn command(&self, role: Role) -> (PathBuf, Vec<OsString>) {
        match (self, role) {
            (Programs::MultiCall(exe), Role::Emulator) => (exe.clone(), vec!["emulate".into()]),
            (Programs::MultiCall(exe), _) => (exe.clone(), vec!["__daemon".into(), role.name().into()]),
            (Programs::Folder(dir), Role::Emulator) => (dir.join(role.binary()), vec!["emulate".into()]),
            (Programs::Folder(dir), _) => (dir.join(role.binary()), Vec::new()),
        }
    }
}

/// `target/<profile>/` of the running test binary (`target/<profile>/deps/<test>`).
pub fn test_profile_dir() -> Result<PathBuf, StartError> {
    let exe = std::env::current_exe().map_err(|source| StartError::Io {
        what: "finding",
        path: "the running test binary".into(),
        source,
    })?;
    exe.parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .ok_or(StartError::NotBuilt { path: exe, hint: "a test binary runs from target/<profile>/deps/" })
}

/// `Ok(path)` if `path` exists.
pub fn built(path: &Path) -> Result<PathBuf, StartError> {
    if path.exists() {
        Ok(path.to_path_buf())
    } else {
        Err(StartError::NotBuilt {
            path: path.to_path_buf(),
            hint: "run the tests with `cargo nextest run --workspace`, or `cargo build --bins` first",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_multi_call_tool_runs_daemons_by_name_and_a_folder_by_binary() {
        let multi = Programs::MultiCall("/x/mmae".into());
        assert_eq!(multi.command(Role::Emulator), ("/x/mmae".into(), vec!["emulate".into()]));
        assert_eq!(
            multi.command(Role::MotorBridge),
            ("/x/mmae".into(), vec![OsString::from("__daemon"), "motor-bridge".into()])
        );
        let folder = Programs::Folder("/t/debug".into());
        assert_eq!(folder.command(Role::Controller), ("/t/debug/mmae-controller".into(), vec![]));
        assert_eq!(folder.command(Role::Emulator), ("/t/debug/mmae".into(), vec!["emulate".into()]));
    }

    #[test]
    fn a_missing_binary_says_how_to_build_it() {
        let err = built(Path::new("/nonexistent/mmae-controller")).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/mmae-controller") && err.contains("cargo build --bins"), "{err}");
    }
}
