//! The watch for a dead controller, on a thread of its own beside the bridge's loop.
//!
//! Finding the controller's node dead means listing the nodes attached to this robot's command
//! service, and iceoryx2 reads every node's details file for that (file I/O and about a
//! thousand allocations per listing). The loop must do neither, so a thread with a node of its
//! own lists them every `node_check_period_s`, logs what it finds, removes a dead controller's
//! stale resources, and counts deaths in an atomic; the loop reads the count each pass (no
//! lock, no allocation) and stops the robot, by its own clock, when the count moves. The thread
//! runs at normal priority even when the bridge runs realtime.
//!
//! Only the nodes at this robot's command service are watched: a controller of another robot
//! on the same machine (another service prefix) that dies must not stop this one.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::{NodeDetails, NodeView};
use iceoryx2::prelude::{CallbackProgression, NodeState, PortFactory};
use mmae_ipc::{Topic, TopicNames, VelocityCommand, create_node};

#[derive(Default)]
struct Shared {
    deaths: AtomicU64,
    stop: AtomicBool,
}

/// The running watch; dropping it ends the thread.
pub struct ControllerWatch {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for ControllerWatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerWatch").field("deaths", &self.deaths()).finish_non_exhaustive()
    }
}

impl ControllerWatch {
    /// Starts watching the nodes named `controller` at the command service `cmd_vel`, every
    /// `period`. Returns once the thread's node is up and the service open.
    pub fn start(cmd_vel: TopicNames, controller: String, period: Duration) -> Result<Self, String> {
        let shared = Arc::new(Shared::default());
        let (ready_tx, ready_rx) = mpsc::channel();
        let theirs = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("controller-watch".into())
            .spawn(move || {
                // Under systemd the bridge runs with SCHED_FIFO (CPUSchedulingPolicy=fifo), which a
                // new thread inherits; this one does no realtime work, so it gives that up.
                let normal = libc::sched_param { sched_priority: 0 };
                // SAFETY: sets this thread's own policy from a valid sched_param; lowering the
                // policy needs no privilege, and a failure leaves it as it was.
                let _ = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &normal) };
                let opened = create_node(None).map_err(|e| e.to_string()).and_then(|node| {
                    let topic = Topic::<VelocityCommand>::open_names(&node, &cmd_vel).map_err(|e| e.to_string())?;
                    Ok((node, topic))
                });
                let (_node, topic) = match opened {
                    Ok(v) => {
                        let _ = ready_tx.send(Ok(()));
                        v
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                let mut known = Vec::new();
                while !theirs.stop.load(Ordering::Relaxed) {
                    std::thread::park_timeout(period);
                    if theirs.stop.load(Ordering::Relaxed) {
                        break;
                    }
                    if check(&topic, &controller, &mut known) {
                        theirs.deaths.fetch_add(1, Ordering::Release);
                    }
                }
            })
            .map_err(|e| format!("starting the controller watch: {e}"))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self { shared, thread: Some(thread) }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(format!("controller watch: {e}"))
            }
            Err(_) => {
                let _ = thread.join();
                Err("controller watch: the thread ended before it was ready".into())
            }
        }
    }

    /// How many times the controller was found dead or gone since the start: the loop stops
    /// the robot whenever this moves.
    pub fn deaths(&self) -> u64 {
        self.shared.deaths.load(Ordering::Acquire)
    }
}

impl Drop for ControllerWatch {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            thread.thread().unpark();
            let _ = thread.join();
        }
    }
}

/// One listing: whether a controller seen alive before is now dead or gone. `known` holds the
/// controllers alive at the previous listing.
fn check(topic: &Topic<VelocityCommand>, name: &str, known: &mut Vec<UniqueNodeId>) -> bool {
    let named = |details: &Option<NodeDetails>| details.as_ref().is_some_and(|d| d.name().as_str() == name);
    let mut alive = Vec::new();
    let mut dead = Vec::new();
    let listed = topic.data_service().nodes(|state| {
        match state {
            NodeState::Alive(view) if named(view.details()) => alive.push(*view.id()),
            NodeState::Dead(view) if named(view.details()) => dead.push(view),
            _ => {}
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        tracing::debug!("listing iceoryx2 nodes: {e:?}");
        return false;
    }
    // A node seen alive that is now neither alive nor dead was cleaned up by someone else
    // (iceoryx2 removes dead nodes whenever a process creates a node): it died or exited.
    let vanished = known.iter().any(|id| !alive.contains(id) && !dead.iter().any(|d| d.id() == id));
    let mut died = false;
    if vanished && dead.is_empty() {
        tracing::warn!("the controller's node {name:?} is gone: stopping the robot until a newer command arrives");
        died = true;
    }
    for view in dead {
        tracing::warn!("the controller's node {name:?} is dead: stopping the robot, cleaning up its resources");
        died = true;
        if let Err(e) = view.try_remove_stale_resources() {
            tracing::debug!("cleaning up the dead controller: {e:?}");
        }
    }
    *known = alive;
    died
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_ipc::{Services, open_cmd_vel};
    use std::time::Instant;

    fn wait_for(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if done() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    #[test]
    fn a_controller_that_goes_away_is_counted_once_and_others_are_not() {
        let services = Services::new(&format!("watch-test-{}", std::process::id())).unwrap();
        let name = format!("watch-test-{}-controller", std::process::id());
        let controller = create_node(Some(&name)).unwrap();
        let topic = open_cmd_vel(&controller, &services).unwrap();
        let stranger = create_node(Some("watch-test-stranger")).unwrap();
        let stranger_topic = open_cmd_vel(&stranger, &services).unwrap();
        let watch = ControllerWatch::start(*topic.names(), name, Duration::from_millis(10)).unwrap();
        // Seen alive by a few listings; another node at the service going away does not count.
        std::thread::sleep(Duration::from_millis(100));
        drop((stranger_topic, stranger));
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(watch.deaths(), 0);
        drop((topic, controller));
        assert!(wait_for(Duration::from_secs(5), || watch.deaths() == 1), "{watch:?}");
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(watch.deaths(), 1, "gone is counted once");
    }
}
