//! The systemd units: `systemd-analyze verify` accepts them (with the real binaries), they say
//! what the stack relies on, and the shipped configuration files are the daemons' defaults and
//! name every key of their configurations.

use std::collections::{BTreeSet, HashMap};
use std::path::PathBuf;
use std::process::Command;

use mmae_controller::config::ControllerConfig;
use mmae_driver_bridge::laser_driver::config::LaserDriverConfig;
use mmae_driver_bridge::motor_bridge::config::BridgeConfig;
use mmae_system_tests::{binary, workspace_root};

const DAEMONS: [&str; 3] = ["mmae-laser-driver", "mmae-controller", "mmae-motor-bridge"];

fn systemd_dir() -> PathBuf {
    workspace_root().join("systemd")
}

/// `key=value` lines of a unit, by key (every value of repeated keys).
fn unit_keys(name: &str) -> HashMap<String, Vec<String>> {
    let text = std::fs::read_to_string(systemd_dir().join(name)).unwrap_or_else(|e| panic!("reading {name}: {e}"));
    let mut keys: HashMap<String, Vec<String>> = HashMap::new();
    for line in text.lines().map(str::trim).filter(|l| !l.starts_with('#') && !l.starts_with('[')) {
        if let Some((k, v)) = line.split_once('=') {
            keys.entry(k.trim().to_owned()).or_default().push(v.trim().to_owned());
        }
    }
    keys
}

#[test]
fn systemd_analyze_verify_accepts_the_units() {
    let Ok(out) = Command::new("systemd-analyze").arg("--version").output() else {
        // A machine with only a Rust toolchain (a container) may have no systemd: skipped there,
        // but never under CI (the environment variable `CI` set), which must check the units.
        let ci = std::env::var_os("CI").is_some_and(|v| !v.is_empty() && v != "false" && v != "0");
        assert!(!ci, "systemd-analyze is not installed (apt-get install systemd); .ci/run installs it");
        eprintln!("skipped systemd_analyze_verify_accepts_the_units: systemd-analyze is not installed");
        return;
    };
    assert!(out.status.success());
    // Point ExecStart at the binaries just built, so verify checks real executables.
    let dir = tempfile::tempdir().unwrap();
    let mut units = Vec::new();
    for entry in std::fs::read_dir(systemd_dir()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !(name.ends_with(".service") || name.ends_with(".target")) {
            continue;
        }
        let mut text = std::fs::read_to_string(&path).unwrap();
        for daemon in DAEMONS {
            text = text.replace(&format!("/usr/local/bin/{daemon}"), &binary(daemon).display().to_string());
        }
        let copy = dir.path().join(&name);
        std::fs::write(&copy, text).unwrap();
        units.push(copy);
    }
    assert_eq!(units.len(), 4, "three services and the target");
    let out = Command::new("systemd-analyze")
        .args(["verify", "--man=no"])
        .args(&units)
        .env("SYSTEMD_LOG_LEVEL", "notice")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && stderr.trim().is_empty(), "systemd-analyze verify:\n{stderr}");
}

#[test]
fn the_services_are_notify_services_with_watchdog_restart_and_shared_ipc() {
    for daemon in DAEMONS {
        let unit = format!("{daemon}.service");
        let keys = unit_keys(&unit);
        let one = |k: &str| keys.get(k).and_then(|v| v.last()).map(String::as_str);
        assert_eq!(one("Type"), Some("notify"), "{unit}");
        assert!(one("WatchdogSec").is_some(), "{unit}: WatchdogSec");
        assert_eq!(one("Restart"), Some("on-failure"), "{unit}");
        assert_eq!(one("User"), Some("mmae"), "{unit}: one user for all daemons");
        assert_eq!(one("RemoveIPC"), Some("no"), "{unit}");
        assert_ne!(one("PrivateTmp"), Some("yes"), "{unit}: iceoryx2 keeps its files in /tmp/iceoryx2");
        if one("ProtectSystem") == Some("strict") {
            let rw = keys.get("ReadWritePaths").map(|v| v.join(" ")).unwrap_or_default();
            assert!(rw.contains("/tmp/iceoryx2") && rw.contains("/dev/shm"), "{unit}: ReadWritePaths {rw:?}");
        }
        assert_eq!(one("WantedBy"), Some("mmae.target"), "{unit}");
        assert!(one("ExecStart").unwrap().contains(&format!("/usr/local/bin/{daemon} ")), "{unit}");
    }
    for daemon in ["mmae-controller", "mmae-motor-bridge"] {
        let keys = unit_keys(&format!("{daemon}.service"));
        assert_eq!(keys["CPUSchedulingPolicy"], ["fifo"], "{daemon}: realtime scheduling");
        assert_eq!(keys["LimitMEMLOCK"], ["infinity"], "{daemon}");
        assert!(keys["ExecStart"][0].contains("--lock-memory"), "{daemon}: memory locking");
    }
    // The bridge's own watchdog stops the motors; it must not stop or restart with the controller.
    let bridge = unit_keys("mmae-motor-bridge.service");
    for key in ["Requires", "BindsTo", "PartOf", "Requisite"] {
        for value in bridge.get(key).into_iter().flatten() {
            assert!(!value.contains("mmae-controller"), "the bridge has {key}={value}");
        }
    }
    let sysusers = std::fs::read_to_string(systemd_dir().join("mmae-sysusers.conf")).unwrap();
    assert!(sysusers.lines().any(|l| l.starts_with("u mmae ")), "{sysusers}");
    let tmpfiles = std::fs::read_to_string(systemd_dir().join("mmae-tmpfiles.conf")).unwrap();
    assert!(tmpfiles.lines().any(|l| l.starts_with("d /tmp/iceoryx2 ")), "{tmpfiles}");
}

/// What the README's install steps (the `sudo install` lines of "Running on the robot
/// (systemd)") put on the robot: each installed path, and the repository file it comes from.
fn installed_by_the_readme() -> Vec<(String, String)> {
    let readme = std::fs::read_to_string(workspace_root().join("README.md")).unwrap();
    let section = readme.split("## Running on the robot (systemd)").nth(1).expect("the README's systemd section");
    let section = section.split("\n## ").next().unwrap().replace("\\\n", " ");
    let mut installed = Vec::new();
    for line in section.lines().filter_map(|l| l.trim().strip_prefix("sudo install ")) {
        let mut words = line.split('#').next().unwrap().split_whitespace();
        let (mut target, mut operands) = (None, Vec::new());
        while let Some(word) = words.next() {
            match word {
                "-t" => target = words.next(),
                "-m" => _ = words.next(),
                w if w.starts_with('-') => {}
                w => operands.push(w),
            }
        }
        // `install [-t DIR] SOURCE...`, `install SOURCE... DIR/` or `install SOURCE FILE`.
        let (dir, sources) = match target {
            Some(dir) => (dir, &operands[..]),
            None => {
                let (dest, sources) = operands.split_last().expect("an install line names its destination");
                if !dest.ends_with('/') {
                    installed.push(((*dest).to_owned(), sources[0].to_owned()));
                    continue;
                }
                (*dest, sources)
            }
        };
        for source in sources {
            let name = source.rsplit('/').next().unwrap();
            installed.push((format!("{}/{name}", dir.trim_end_matches('/')), (*source).to_owned()));
        }
    }
    installed
}

#[test]
fn the_units_documentation_is_a_file_the_install_steps_put_on_the_robot() {
    let installed = installed_by_the_readme();
    assert!(installed.iter().any(|(path, _)| path == "/usr/local/bin/mmae-controller"), "{installed:?}");
    for unit in ["mmae-laser-driver.service", "mmae-controller.service", "mmae-motor-bridge.service", "mmae.target"] {
        let keys = unit_keys(unit);
        let docs = keys.get("Documentation").unwrap_or_else(|| panic!("{unit}: no Documentation="));
        for doc in docs.iter().flat_map(|v| v.split_whitespace()) {
            let path = doc.strip_prefix("file:").unwrap_or_else(|| panic!("{unit}: {doc} is not a file: path"));
            let (_, source) = installed.iter().find(|(p, _)| p == path).unwrap_or_else(|| {
                panic!("{unit}: Documentation={doc}, which the README's install steps do not install")
            });
            assert!(
                workspace_root().join(source).is_file(),
                "{unit}: {path} is installed from {source}, which is missing"
            );
        }
    }
}

#[test]
fn the_shipped_configuration_files_are_the_documented_defaults() {
    for (daemon, file) in [
        ("mmae-laser-driver", "laser-driver.toml"),
        ("mmae-controller", "controller.toml"),
        ("mmae-motor-bridge", "motor-bridge.toml"),
    ] {
        let out = Command::new(binary(daemon)).arg("--print-config").output().unwrap();
        assert!(out.status.success(), "{daemon} --print-config: {}", String::from_utf8_lossy(&out.stderr));
        let printed = String::from_utf8(out.stdout).unwrap();
        let shipped_path = systemd_dir().join("etc/mmae").join(file);
        let shipped =
            std::fs::read_to_string(&shipped_path).unwrap_or_else(|e| panic!("{}: {e}", shipped_path.display()));
        assert_eq!(
            shipped,
            printed,
            "{} differs from `{daemon} --print-config`; regenerate it with that command",
            shipped_path.display()
        );
    }
}

/// Every key of `table` as a dotted path (`limits.max_linear_mps`); a table is no key.
fn key_paths(table: &toml::Table) -> BTreeSet<String> {
    let mut keys = BTreeSet::new();
    for (key, value) in table {
        match value {
            toml::Value::Table(t) => keys.extend(key_paths(t).into_iter().map(|k| format!("{key}.{k}"))),
            _ => _ = keys.insert(key.clone()),
        }
    }
    keys
}

/// Every key of a configuration struct, from its defaults serialized (`toml::Value::try_from`).
fn struct_keys(defaults: Result<toml::Value, toml::ser::Error>) -> BTreeSet<String> {
    match defaults {
        Ok(toml::Value::Table(t)) => key_paths(&t),
        other => panic!("the configuration does not serialize to a TOML table: {other:?}"),
    }
}

/// A daemon fills in a key left out of its file with the default (`serde(default)`), so reading
/// the shipped files back cannot tell that one is missing; comparing the key sets can. The files
/// are meant to show an operator every setting.
#[test]
fn the_shipped_configuration_files_name_every_key_and_no_other() {
    for (file, keys) in [
        ("laser-driver.toml", struct_keys(toml::Value::try_from(LaserDriverConfig::default()))),
        ("controller.toml", struct_keys(toml::Value::try_from(ControllerConfig::default()))),
        ("motor-bridge.toml", struct_keys(toml::Value::try_from(BridgeConfig::default()))),
    ] {
        let path = systemd_dir().join("etc/mmae").join(file);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let shipped = key_paths(&text.parse().unwrap_or_else(|e| panic!("{}: {e}", path.display())));
        let missing: Vec<_> = keys.difference(&shipped).collect();
        let unknown: Vec<_> = shipped.difference(&keys).collect();
        assert!(
            missing.is_empty() && unknown.is_empty(),
            "{}: missing {missing:?}, unknown {unknown:?}",
            path.display()
        );
        assert!(keys.contains("service_prefix"), "{file}: {keys:?}");
    }
}
