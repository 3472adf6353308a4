//! The iceoryx2 node of an mmae process.

use iceoryx2::node::Node;
use iceoryx2::prelude::{NodeBuilder, NodeName, SignalHandlingMode};

use crate::Ipc;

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
/// outputs in a safe state first.
pub fn create_node(name: Option<&str>) -> Result<Node<Ipc>, NodeError> {
    let error = |reason: String| NodeError { name: name.unwrap_or_default().to_owned(), reason };
    let mut builder = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled);
    if let Some(name) = name {
        builder = builder.name(&NodeName::new(name).map_err(|e| error(format!("{e:?}")))?);
    }
    builder.create::<Ipc>().map_err(|e| error(format!("{e:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_and_unnamed_nodes() {
        let node = create_node(Some("node-test")).unwrap();
        assert_eq!(node.name().as_str(), "node-test");
        assert!(create_node(None).is_ok());
    }
}
