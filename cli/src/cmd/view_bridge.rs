//! The iceoryx2 side of `mmae view` (and of `mmae record --live --mcap`): a subscriber on every
//! mmae service under the prefix, fed into the Foxglove scene, and a watch on who publishes.
//!
//! The subscribers are opened once and kept. A daemon that stops or crashes leaves them
//! connected to nothing; when it starts again it opens the same services and its new publisher
//! reaches them, so the view goes on without reconnecting. Once a second the bridge counts each
//! service's publishers and says what changed, cleans up after processes that died (so their
//! restarted successors find the services free), and lists any other `mmae/` service under the
//! prefix that it does not know how to show.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use foxglove::messages::log::Level;
use iceoryx2::config::Config as IoxConfig;
use iceoryx2::node::NodeView as _;
use iceoryx2::prelude::{CallbackProgression, Node, NodeState, PortFactory as _, ipc};
use iceoryx2::service::Service as _;
use mmae_ipc::{
    GroundTruth, Ipc, LaserScan, Message, NodeStatus, Odometry, Services, Subscriber, Topic, TopicNames,
    VelocityCommand,
};
use serde_json::json;

use crate::viz::live::LiveScene;
use crate::viz::{topics, unix_now_ns};

/// One service and its subscriber.
struct Watched<T: Message> {
    topic: Topic<T>,
    subscriber: Subscriber<T>,
    publishers: usize,
    messages: u64,
    since_check: u64,
    rate_hz: f64,
}

impl<T: Message> Watched<T> {
    fn open(node: &Node<Ipc>, names: &TopicNames) -> Result<Self> {
        let topic = Topic::<T>::open_names(node, names).with_context(|| format!("opening {}", names.data.as_str()))?;
        let subscriber = topic.subscriber().with_context(|| format!("subscribing to {}", names.data.as_str()))?;
        Ok(Self { topic, subscriber, publishers: 0, messages: 0, since_check: 0, rate_hz: 0.0 })
    }

    /// Hands every waiting message to `f`; returns how many.
    fn drain(&mut self, mut f: impl FnMut(&T)) -> Result<usize> {
        // The wake-ups are for a WaitSet; this polls, so it only clears them.
        let _ = self.subscriber.take_events();
        let mut n = 0;
        while let Some(sample) = self.subscriber.receive()? {
            f(&sample);
            n += 1;
        }
        self.messages += n as u64;
        self.since_check += n as u64;
        Ok(n)
    }

    fn name(&self) -> &str {
        self.topic.names().data.as_str()
    }

    /// Counts the publishers and the rate; returns the count before if it changed.
    fn check(&mut self, elapsed_s: f64) -> Option<usize> {
        let now = self.topic.data_service().dynamic_config().number_of_publishers();
        self.rate_hz = self.since_check as f64 / elapsed_s.max(1e-3);
        self.since_check = 0;
        let before = std::mem::replace(&mut self.publishers, now);
        (before != now).then_some(before)
    }
}

/// A watched service, whatever its message.
trait Seen {
    fn name(&self) -> &str;
    /// The service's row on /services.
    fn row(&self) -> serde_json::Value;
}

impl<T: Message> Seen for Watched<T> {
    fn name(&self) -> &str {
        Watched::name(self)
    }

    fn row(&self) -> serde_json::Value {
        json!({"service": self.name(), "publishers": self.publishers, "messages": self.messages,
               "rate_hz": (self.rate_hz * 10.0).round() / 10.0, "shown": true})
    }
}

/// The subscribers of every known service.
pub struct Bridge {
    scan: Watched<LaserScan>,
    cmd_vel: Watched<VelocityCommand>,
    cmd_vel_executed: Watched<VelocityCommand>,
    odom: Watched<Odometry>,
    status: Watched<NodeStatus>,
    truth: Watched<GroundTruth>,
    /// Other `mmae/` services seen under the prefix, each said once.
    unknown: BTreeMap<String, bool>,
    prefix: String,
    last_check: Instant,
    // Dropped last: the ports above belong to it.
    _node: Node<Ipc>,
}

impl Bridge {
    /// How often the publishers are counted.
    pub const CHECK_PERIOD: Duration = Duration::from_secs(1);

    /// Subscribes to every service under `services` (creating those no daemon has yet).
    pub fn open(services: &Services) -> Result<Self> {
        let node = mmae_ipc::create_node(None)?;
        Ok(Self {
            scan: Watched::open(&node, services.scan())?,
            cmd_vel: Watched::open(&node, services.cmd_vel())?,
            cmd_vel_executed: Watched::open(&node, services.cmd_vel_executed())?,
            odom: Watched::open(&node, services.odom())?,
            status: Watched::open(&node, services.status())?,
            truth: Watched::open(&node, services.ground_truth())?,
            unknown: BTreeMap::new(),
            prefix: services.prefix().to_owned(),
            last_check: Instant::now(),
            _node: node,
        })
    }

    fn all(&self) -> [&dyn Seen; 6] {
        [&self.scan, &self.cmd_vel, &self.cmd_vel_executed, &self.odom, &self.status, &self.truth]
    }

    /// The names of the services subscribed to.
    pub fn service_names(&self) -> Vec<String> {
        self.all().map(|w| w.name().to_string()).to_vec()
    }

    /// Feeds every waiting message into `scene`; returns how many there were. Odometry and
    /// ground truth go first, so the scans of this round land where the robot is now.
    pub fn poll(&mut self, scene: &mut LiveScene) -> Result<usize> {
        let mut n = self.odom.drain(|m| scene.odometry(m))?;
        n += self.truth.drain(|m| scene.ground_truth(m))?;
        n += self.scan.drain(|m| scene.scan(m))?;
        n += self.cmd_vel.drain(|m| scene.command(m, false))?;
        n += self.cmd_vel_executed.drain(|m| scene.command(m, true))?;
        n += self.status.drain(|m| scene.status(m))?;
        if self.last_check.elapsed() >= Self::CHECK_PERIOD {
            self.check(scene);
        }
        Ok(n)
    }

    /// Counts the publishers, says what changed, cleans up dead processes, looks for services
    /// it does not know, and logs the list on /services.
    fn check(&mut self, scene: &LiveScene) {
        let elapsed_s = self.last_check.elapsed().as_secs_f64();
        self.last_check = Instant::now();
        self.remove_dead_nodes(scene);
        let say = |name: &str, before: usize, now: usize| {
            let line = match (before, now) {
                (0, 1) => format!("{name}: publisher connected"),
                (0, n) => format!("{name}: {n} publishers connected"),
                (_, 0) => format!("{name}: no publisher any more (waiting for one)"),
                (b, n) => format!("{name}: {n} publishers (was {b})"),
            };
            scene.say(if now == 0 { Level::Warning } else { Level::Info }, line);
        };
        macro_rules! check {
            ($($w:ident),+) => {$(
                if let Some(before) = self.$w.check(elapsed_s) {
                    say(self.$w.name(), before, self.$w.publishers);
                }
            )+};
        }
        check!(scan, cmd_vel, cmd_vel_executed, odom, status, truth);
        self.find_unknown(scene);
        let mut rows: Vec<_> = self.all().map(|w| w.row()).to_vec();
        for name in self.unknown.keys() {
            rows.push(json!({"service": name, "publishers": null, "messages": 0, "rate_hz": 0.0, "shown": false}));
        }
        let now = unix_now_ns();
        let message = json!({"timestamp": {"sec": now / 1_000_000_000, "nsec": now % 1_000_000_000}, "services": rows});
        topics::log_json(&scene.topics().services, &message, now);
    }

    /// Says which processes died and removes what they left, so a restarted daemon finds its
    /// services' publisher slots free.
    fn remove_dead_nodes(&self, scene: &LiveScene) {
        let mut dead = Vec::new();
        let listed = Node::<ipc::Service>::list(IoxConfig::global_config(), |state| {
            if let NodeState::Dead(view) = state {
                dead.push(view);
            }
            CallbackProgression::Continue
        });
        if listed.is_err() {
            return;
        }
        for view in dead {
            let name = view.details().as_ref().map_or_else(|| "unnamed".to_string(), |d| d.name().to_string());
            scene.say(Level::Warning, format!("a process died (iceoryx2 node {name}); cleaning up after it"));
            let _ = view.try_remove_stale_resources();
        }
    }

    /// Other publish-subscribe services named `PREFIX/mmae/...`.
    fn find_unknown(&mut self, scene: &LiveScene) {
        let base = if self.prefix.is_empty() { "mmae/".to_string() } else { format!("{}/mmae/", self.prefix) };
        let known = self.service_names();
        let mut found = Vec::new();
        let _ = ipc::Service::list(IoxConfig::global_config(), |details| {
            let name = details.static_details.name().as_str();
            if name.starts_with(&base)
                && !name.ends_with(mmae_ipc::services::EVENT_SUFFIX)
                && !known.iter().any(|k| k == name)
            {
                found.push(name.to_string());
            }
            CallbackProgression::Continue
        });
        for name in found {
            if self.unknown.insert(name.clone(), true).is_none() {
                scene.say(Level::Info, format!("{name}: seen, but of a type this viewer does not show"));
            }
        }
    }
}
