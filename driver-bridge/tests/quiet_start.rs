//! A normal start says nothing about iceoryx2's configuration: both daemons of this crate start
//! as systemd starts them (`NOTIFY_SOCKET` set), create their iceoryx2 node and services, report
//! READY=1, and stop on SIGTERM, and their standard error carries no "No config file was
//! loaded" warning (mmae ships no iceoryx2 config file and runs on iceoryx2's defaults; see
//! `mmae_ipc::iceoryx2_config`).

use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Starts `program args` with `NOTIFY_SOCKET`, waits for READY=1, sends SIGTERM and returns its
/// standard error.
fn start_and_stop(program: &str, args: &[&str], dir: &Path) -> String {
    let socket = dir.join("notify");
    let systemd = UnixDatagram::bind(&socket).unwrap();
    systemd.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let log = dir.join("stderr.log");
    let mut child = Command::new(program)
        .args(args)
        .env("NOTIFY_SOCKET", &socket)
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut buf = [0u8; 1024];
    let mut ready = false;
    while !ready && Instant::now() < deadline && child.try_wait().unwrap().is_none() {
        if let Ok(n) = systemd.recv(&mut buf) {
            ready = buf[..n].split(|&b| b == b'\n').any(|line| line == b"READY=1");
        }
    }
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    let _ = nix::sys::signal::kill(pid, nix::sys::signal::SIGTERM);
    let deadline = Instant::now() + Duration::from_secs(5);
    while child.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let status = child.wait().unwrap();
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(ready, "{program} sent no READY=1 ({status}); stderr:\n{stderr}");
    assert!(status.success(), "{program} exited with {status} after SIGTERM; stderr:\n{stderr}");
    stderr
}

fn assert_quiet(stderr: &str) {
    assert!(!stderr.contains("No config file was loaded"), "iceoryx2 warned about its config:\n{stderr}");
    assert!(!stderr.contains("global_config"), "{stderr}");
}

#[test]
fn the_motor_bridge_starts_without_an_iceoryx2_config_warning() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("motor-bridge.toml");
    std::fs::write(&config, "").unwrap();
    let prefix = format!("quiet-bridge-{}", std::process::id());
    let port = dir.path().join("no-such-tty");
    let stderr = start_and_stop(
        env!("CARGO_BIN_EXE_mmae-motor-bridge"),
        &["--port", port.to_str().unwrap(), "--service-prefix", &prefix, "--config", config.to_str().unwrap()],
        dir.path(),
    );
    assert_quiet(&stderr);
}

#[test]
fn the_laser_driver_starts_without_an_iceoryx2_config_warning() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("laser-driver.toml");
    std::fs::write(&config, "").unwrap();
    let prefix = format!("quiet-laser-{}", std::process::id());
    let port = dir.path().join("no-such-tty");
    let stderr = start_and_stop(
        env!("CARGO_BIN_EXE_mmae-laser-driver"),
        &["--port", port.to_str().unwrap(), "--service-prefix", &prefix, "--config", config.to_str().unwrap()],
        dir.path(),
    );
    assert_quiet(&stderr);
}
