//! The iceoryx2 node of an mmae process, and the iceoryx2 configuration every process shares.

use std::path::PathBuf;
use std::sync::Once;

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::prelude::{LogLevel, NodeBuilder, NodeName, SignalHandlingMode, set_log_level};

use crate::Ipc;

/// The iceoryx2 configuration of every mmae process (the daemons, `mmae`, the tests, and any
/// outside client that takes iceoryx2's global configuration): iceoryx2's own lookup, the first
/// of `config/iceoryx2.toml` under the working directory, `~/.config/iceoryx2/iceoryx2.toml` and
/// `/etc/iceoryx2/iceoryx2.toml`, else iceoryx2's defaults. Where the shared memory lives and
/// what it is called follow from it, so every process takes it the same way; mmae ships no
/// file and runs on the defaults.
///
/// iceoryx2 warns on every start that no config file was loaded when there is none, which is
/// the normal case here. So when none of those files exists, the lookup runs with iceoryx2's
/// log level at errors and then puts it back at iceoryx2's default (info; mmae never changes
/// it). With a file present the lookup logs as iceoryx2 always does, and a damaged file is
/// reported.
pub fn iceoryx2_config() -> &'static Config {
    static LOOKUP: Once = Once::new();
    LOOKUP.call_once(|| {
        if config_file_present() {
            let _ = Config::global_config();
        } else {
            set_log_level(LogLevel::Error);
            let _ = Config::global_config();
            set_log_level(LogLevel::Info);
        }
    });
    Config::global_config()
}

/// Whether one of the files iceoryx2 looks for exists (the user's, under `$HOME`).
fn config_file_present() -> bool {
    let user = std::env::var_os("HOME").map(|home| PathBuf::from(home).join(".config/iceoryx2/iceoryx2.toml"));
    [Some(PathBuf::from("config/iceoryx2.toml")), user, Some(PathBuf::from("/etc/iceoryx2/iceoryx2.toml"))]
        .into_iter()
        .flatten()
        .any(|path| path.exists())
}

/// Creating a process's iceoryx2 node failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot create the iceoryx2 node {name:?}: {reason}")]
pub struct NodeError {
    /// The name asked for (empty for an unnamed node).
    pub name: String,
    /// iceoryx2's reason.
    pub reason: String,
}

/// A node as every mmae process makes one: named after the daemon (so `Node::list` shows who
/// it is, and the bridge can find a dead controller), or unnamed for a tool; and with iceoryx2's
/// own SIGINT/SIGTERM handling off, since the process handles those signals itself to put its
/// outputs in a safe state first. Its configuration is [`iceoryx2_config`].
pub fn create_node(name: Option<&str>) -> Result<Node<Ipc>, NodeError> {
    let error = |reason: String| NodeError { name: name.unwrap_or_default().to_owned(), reason };
    let mut builder = NodeBuilder::new().config(iceoryx2_config()).signal_handling_mode(SignalHandlingMode::Disabled);
    if let Some(name) = name {
        builder = builder.name(&NodeName::new(name).map_err(|e| error(format!("{e:?}")))?);
    }
    builder.create::<Ipc>().map_err(|e| error(format!("{e:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_node_has_the_global_configuration() {
        let node = create_node(None).unwrap();
        assert!(std::ptr::eq(iceoryx2_config(), Config::global_config()));
        assert_eq!(node.config(), Config::global_config());
    }

    #[test]
    fn named_and_unnamed_nodes() {
        let node = create_node(Some("node-test")).unwrap();
        assert_eq!(node.name().as_str(), "node-test");
        assert!(create_node(None).is_ok());
    }
}
