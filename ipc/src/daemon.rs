//! What every mmae daemon does around its loop (feature `daemon`; outside clients of the
//! messages do not need it): logging, the configuration file, the stop signal, the exit status.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;

use crate::{Services, ServicesError};

/// Logs to standard error for the journal: the level from `RUST_LOG` (info by default), colours
/// only on a terminal. A second call (a daemon run in-process twice) keeps the first setup.
pub fn init_logging() {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_target(false)
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .try_init();
}

/// The exit status of a daemon's run: an error is logged and told to systemd (`STATUS=`).
pub fn exit_code(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Status(&format!("failed: {e:#}"))]);
            ExitCode::FAILURE
        }
    }
}

/// A flag that SIGTERM and SIGINT raise; the loop checks it, puts its outputs in their safe
/// state and returns.
pub fn stop_on_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    Ok(stop)
}

/// The configuration: parsed from `explicit` if given, else from `default_path` if that file
/// exists, else the defaults. Errors name the file.
pub fn load_config<C: Default>(
    explicit: Option<&Path>,
    default_path: &str,
    parse: impl FnOnce(&str) -> anyhow::Result<C>,
) -> anyhow::Result<C> {
    let path: Option<PathBuf> = match explicit {
        Some(p) => Some(p.to_path_buf()),
        None => Path::new(default_path).exists().then(|| PathBuf::from(default_path)),
    };
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
            parse(&text).with_context(|| format!("in {}", p.display()))
        }
        None => Ok(C::default()),
    }
}

/// The service names under `prefix` (empty: the robot's own names).
pub fn services(prefix: &str) -> Result<Services, ServicesError> {
    if prefix.is_empty() { Ok(Services::production()) } else { Services::new(prefix) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, PartialEq)]
    struct Config(String);

    #[test]
    fn config_comes_from_the_file_given_the_default_file_or_the_defaults() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("x.toml");
        std::fs::write(&file, "a").unwrap();
        let parse = |t: &str| Ok(Config(t.to_owned()));
        assert_eq!(load_config(Some(&file), "/nonexistent", parse).unwrap(), Config("a".into()));
        assert_eq!(load_config(None, file.to_str().unwrap(), parse).unwrap(), Config("a".into()));
        assert_eq!(load_config(None, "/nonexistent/x.toml", parse).unwrap(), Config::default());
        let missing = dir.path().join("missing.toml");
        let err = load_config(Some(&missing), "/nonexistent", parse).unwrap_err();
        assert!(format!("{err:#}").contains("missing.toml"), "{err:#}");
        let err = load_config::<Config>(Some(&file), "", |_| anyhow::bail!("bad key")).unwrap_err();
        assert!(format!("{err:#}").contains("x.toml: bad key"), "{err:#}");
    }
}
