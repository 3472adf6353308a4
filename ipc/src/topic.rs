//! Opening a topic (a publish-subscribe service and its event service) with the crate's QoS,
//! and the publisher and subscriber that use both.

use core::fmt::Debug;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{LoanError, SendError as IoxSendError};
use iceoryx2::prelude::{EventId, FileDescriptor, FileDescriptorBased, PortFactory as _, SynchronousMultiplexing};
use iceoryx2::prelude::{ServiceName, ZeroCopySend, ipc};
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::error::{ConnectionError, OpenError, PublisherError, ReceiveError, SendError, SubscriberError, WaitError};
use crate::services::{Qos, Services, TopicNames};
use crate::{GroundTruth, LaserScan, NodeStatus, Odometry, VelocityCommand};

/// The iceoryx2 service type every mmae process uses: inter-process, shared memory.
pub type Ipc = ipc::Service;

/// A received message; dereferences to the payload and returns its memory when dropped.
pub type Sample<T> = iceoryx2::sample::Sample<Ipc, T, ()>;

/// The plain iceoryx2 publisher of a message type, as [`publish`] takes it.
pub type RawPublisher<T> = iceoryx2::port::publisher::Publisher<Ipc, T, ()>;

/// The event ids sent on a topic's event service.
///
/// [`Publisher::send`] sends [`SAMPLE`](events::SAMPLE) after each message. The others are sent
/// by iceoryx2 itself when a notifier (which every [`Publisher`] has) comes, goes, or is found
/// dead, so a subscriber learns that its publisher restarted or crashed.
pub mod events {
    use iceoryx2::prelude::EventId;

    /// A message was published.
    pub const SAMPLE: EventId = EventId::new(0);
    /// A publisher (its notifier) was created.
    pub const PUBLISHER_CREATED: EventId = EventId::new(1);
    /// A publisher (its notifier) was dropped.
    pub const PUBLISHER_DROPPED: EventId = EventId::new(2);
    /// A publisher's process died and its notifier was cleaned up.
    pub const PUBLISHER_DEAD: EventId = EventId::new(3);
    /// Largest event id the event services accept; room for ids added later.
    pub const MAX_ID: usize = 15;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for crate::LaserScan {}
    impl Sealed for crate::VelocityCommand {}
    impl Sealed for crate::Odometry {}
    impl Sealed for crate::NodeStatus {}
    impl Sealed for crate::GroundTruth {}
}

/// A message type of this crate: fixed size, `#[repr(C)]`, with explicit padding only.
pub trait Message: ZeroCopySend + Debug + Copy + Send + 'static + sealed::Sealed {
    /// The stable type name iceoryx2 checks when a service is opened, as in `#[type_name]`.
    const TYPE_NAME: &'static str;
    /// The topic's publish-subscribe service name without prefix, e.g. `mmae/scan`.
    const SERVICE: &'static str;
    /// The QoS of the message's services.
    const QOS: Qos;
    /// The message's topic under the given names.
    fn topic(services: &Services) -> &TopicNames;
}

impl Message for LaserScan {
    const TYPE_NAME: &'static str = "mmae::LaserScan";
    const SERVICE: &'static str = crate::services::SCAN;
    const QOS: Qos = Qos::SCAN;
    fn topic(services: &Services) -> &TopicNames {
        services.scan()
    }
}

impl Message for VelocityCommand {
    const TYPE_NAME: &'static str = "mmae::VelocityCommand";
    const SERVICE: &'static str = crate::services::CMD_VEL;
    const QOS: Qos = Qos::CMD_VEL;
    fn topic(services: &Services) -> &TopicNames {
        services.cmd_vel()
    }
}

impl Message for Odometry {
    const TYPE_NAME: &'static str = "mmae::Odometry";
    const SERVICE: &'static str = crate::services::ODOM;
    const QOS: Qos = Qos::ODOM;
    fn topic(services: &Services) -> &TopicNames {
        services.odom()
    }
}

impl Message for GroundTruth {
    const TYPE_NAME: &'static str = "mmae::GroundTruth";
    const SERVICE: &'static str = crate::services::GROUND_TRUTH;
    const QOS: Qos = Qos::GROUND_TRUTH;
    fn topic(services: &Services) -> &TopicNames {
        services.ground_truth()
    }
}

impl Message for NodeStatus {
    const TYPE_NAME: &'static str = "mmae::NodeStatus";
    const SERVICE: &'static str = crate::services::STATUS;
    const QOS: Qos = Qos::STATUS;
    fn topic(services: &Services) -> &TopicNames {
        services.status()
    }
}

/// The bytes of a message. Every message type has explicit padding only (checked by a const
/// assertion beside each type), so every byte is initialised.
pub(crate) fn bytes_of<T: Message>(value: &T) -> &[u8] {
    // SAFETY: `value` is a valid reference to `size_of::<T>()` initialised bytes (see above),
    // and the slice borrows it.
    unsafe { core::slice::from_raw_parts((value as *const T).cast::<u8>(), size_of::<T>()) }
}

/// An opened topic: the publish-subscribe service and its event service, both with `T::QOS`.
/// Make publishers and subscribers from it; the services live while any of them does.
#[derive(Debug)]
pub struct Topic<T: Message> {
    names: TopicNames,
    data: publish_subscribe::PortFactory<Ipc, T, ()>,
    event: event::PortFactory<Ipc>,
}

impl<T: Message> Topic<T> {
    /// Opens the topic of `T` under `services`, creating its services if no process has yet.
    pub fn open(node: &Node<Ipc>, services: &Services) -> Result<Self, OpenError> {
        Self::open_names(node, T::topic(services))
    }

    /// Opens a topic of `T` under explicit names, with `T::QOS`.
    pub fn open_names(node: &Node<Ipc>, names: &TopicNames) -> Result<Self, OpenError> {
        let q = T::QOS;
        let data = node
            .service_builder(&names.data)
            .publish_subscribe::<T>()
            .history_size(q.history_size)
            .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
            .subscriber_max_borrowed_samples(q.subscriber_max_borrowed_samples)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .enable_safe_overflow(q.enable_safe_overflow)
            .open_or_create()
            .map_err(|source| OpenError::PubSub { service: names.data.to_string(), source })?;
        check_pubsub_qos(&names.data, data.static_config(), &q)?;

        let event = node
            .service_builder(&names.event)
            .event()
            .max_notifiers(q.event_max_notifiers())
            .max_listeners(q.event_max_listeners())
            .max_nodes(q.max_nodes)
            .event_id_max_value(events::MAX_ID)
            .notifier_created_event(events::PUBLISHER_CREATED)
            .notifier_dropped_event(events::PUBLISHER_DROPPED)
            .notifier_dead_event(events::PUBLISHER_DEAD)
            .disable_deadline()
            .open_or_create()
            .map_err(|source| OpenError::Event { service: names.event.to_string(), source })?;
        check_event_qos(&names.event, event.static_config(), &q)?;

        Ok(Self { names: *names, data, event })
    }

    /// The names of the two services.
    pub fn names(&self) -> &TopicNames {
        &self.names
    }

    /// The publish-subscribe service, for what this crate does not wrap.
    pub fn data_service(&self) -> &publish_subscribe::PortFactory<Ipc, T, ()> {
        &self.data
    }

    /// The event service, for what this crate does not wrap.
    pub fn event_service(&self) -> &event::PortFactory<Ipc> {
        &self.event
    }

    /// A publisher with a notifier that wakes the subscribers after each message.
    pub fn publisher(&self) -> Result<Publisher<T>, PublisherError> {
        let publisher = self
            .data
            .publisher_builder()
            .max_loaned_samples(T::QOS.publisher_max_loaned_samples)
            .create()
            .map_err(|source| PublisherError::Publisher { service: self.names.data.to_string(), source })?;
        // Created after the publisher, so PUBLISHER_CREATED arrives when it can be used.
        let notifier = self
            .event
            .notifier_builder()
            .default_event_id(events::SAMPLE)
            .create()
            .map_err(|source| PublisherError::Notifier { service: self.names.event.to_string(), source })?;
        Ok(Publisher { publisher, notifier, names: self.names })
    }

    /// A subscriber with a listener to attach to a WaitSet.
    pub fn subscriber(&self) -> Result<Subscriber<T>, SubscriberError> {
        let subscriber = self
            .data
            .subscriber_builder()
            .buffer_size(T::QOS.subscriber_max_buffer_size)
            .create()
            .map_err(|source| SubscriberError::Subscriber { service: self.names.data.to_string(), source })?;
        let listener = self
            .event
            .listener_builder()
            .create()
            .map_err(|source| SubscriberError::Listener { service: self.names.event.to_string(), source })?;
        Ok(Subscriber { subscriber, listener, names: self.names })
    }
}

fn check_pubsub_qos(
    service: &ServiceName,
    found: &iceoryx2::service::static_config::publish_subscribe::StaticConfig,
    q: &Qos,
) -> Result<(), OpenError> {
    let checks = [
        ("history_size", q.history_size, found.history_size()),
        ("subscriber_max_buffer_size", q.subscriber_max_buffer_size, found.subscriber_max_buffer_size()),
        ("subscriber_max_borrowed_samples", q.subscriber_max_borrowed_samples, found.subscriber_max_borrowed_samples()),
        ("max_publishers", q.max_publishers, found.max_publishers()),
        ("max_subscribers", q.max_subscribers, found.max_subscribers()),
        ("max_nodes", q.max_nodes, found.max_nodes()),
        ("enable_safe_overflow", q.enable_safe_overflow as usize, found.has_safe_overflow() as usize),
    ];
    first_mismatch(service, &checks)
}

fn check_event_qos(
    service: &ServiceName,
    found: &iceoryx2::service::static_config::event::StaticConfig,
    q: &Qos,
) -> Result<(), OpenError> {
    let id = |e: Option<EventId>| e.map_or(usize::MAX, |e| e.as_value());
    let checks = [
        ("event max_notifiers", q.event_max_notifiers(), found.max_notifiers()),
        ("event max_listeners", q.event_max_listeners(), found.max_listeners()),
        ("event max_nodes", q.max_nodes, found.max_nodes()),
        ("event event_id_max_value", events::MAX_ID, found.event_id_max_value()),
        ("event notifier_created_event", events::PUBLISHER_CREATED.as_value(), id(found.notifier_created_event())),
        ("event notifier_dropped_event", events::PUBLISHER_DROPPED.as_value(), id(found.notifier_dropped_event())),
        ("event notifier_dead_event", events::PUBLISHER_DEAD.as_value(), id(found.notifier_dead_event())),
    ];
    first_mismatch(service, &checks)
}

fn first_mismatch(service: &ServiceName, checks: &[(&'static str, usize, usize)]) -> Result<(), OpenError> {
    match checks.iter().find(|(_, expected, found)| expected != found) {
        Some(&(setting, expected, found)) => {
            Err(OpenError::QosMismatch { service: service.to_string(), setting, expected, found })
        }
        None => Ok(()),
    }
}

/// Opens the [`LaserScan`] topic ([`SCAN`](crate::services::SCAN)) with [`Qos::SCAN`].
pub fn open_scan(node: &Node<Ipc>, services: &Services) -> Result<Topic<LaserScan>, OpenError> {
    Topic::open(node, services)
}

/// Opens the [`VelocityCommand`] topic ([`CMD_VEL`](crate::services::CMD_VEL)) with [`Qos::CMD_VEL`].
pub fn open_cmd_vel(node: &Node<Ipc>, services: &Services) -> Result<Topic<VelocityCommand>, OpenError> {
    Topic::open(node, services)
}

/// Opens the topic of executed [`VelocityCommand`]s
/// ([`CMD_VEL_EXECUTED`](crate::services::CMD_VEL_EXECUTED)) with [`Qos::CMD_VEL`].
pub fn open_cmd_vel_executed(node: &Node<Ipc>, services: &Services) -> Result<Topic<VelocityCommand>, OpenError> {
    Topic::open_names(node, services.cmd_vel_executed())
}

/// Opens the [`Odometry`] topic ([`ODOM`](crate::services::ODOM)) with [`Qos::ODOM`].
pub fn open_odom(node: &Node<Ipc>, services: &Services) -> Result<Topic<Odometry>, OpenError> {
    Topic::open(node, services)
}

/// Opens the [`NodeStatus`] topic ([`STATUS`](crate::services::STATUS)) with [`Qos::STATUS`].
pub fn open_status(node: &Node<Ipc>, services: &Services) -> Result<Topic<NodeStatus>, OpenError> {
    Topic::open(node, services)
}

/// Opens the [`GroundTruth`] topic ([`GROUND_TRUTH`](crate::services::GROUND_TRUTH)) with
/// [`Qos::GROUND_TRUTH`].
pub fn open_ground_truth(node: &Node<Ipc>, services: &Services) -> Result<Topic<GroundTruth>, OpenError> {
    Topic::open(node, services)
}

/// What [`publish`] can fail with, without a service name (the raw publisher does not know it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PublishError {
    /// No sample could be loaned.
    #[error("cannot loan a sample: {0}")]
    Loan(LoanError),
    /// The sample could not be delivered.
    #[error("cannot send: {0}")]
    Send(IoxSendError),
}

/// Publishes a copy of `msg` on a plain iceoryx2 publisher by the lowest-allocation path there
/// is in iceoryx2 0.10: `loan_uninit`, write, `send` (one small heap allocation per message,
/// inside `loan_uninit`; see the crate documentation). Returns the number of subscribers reached.
/// It does not notify; [`Publisher::send`] does both.
pub fn publish<T: Message>(publisher: &RawPublisher<T>, msg: &T) -> Result<usize, PublishError> {
    let sample = publisher.loan_uninit().map_err(PublishError::Loan)?;
    sample.write_payload(*msg).send().map_err(PublishError::Send)
}

/// Publishes a scan and wakes the subscribers: [`Publisher::send`] under its usual name.
pub fn publish_scan(publisher: &Publisher<LaserScan>, scan: &LaserScan) -> Result<usize, SendError> {
    publisher.send(scan)
}

/// A publisher and the notifier that wakes the topic's subscribers after each message.
#[derive(Debug)]
pub struct Publisher<T: Message> {
    // Dropped in this order: the publisher goes first, then the notifier announces it.
    publisher: RawPublisher<T>,
    notifier: Notifier<Ipc>,
    names: TopicNames,
}

impl<T: Message> Publisher<T> {
    /// Publishes a copy of `msg`, then sends [`events::SAMPLE`]. Returns the number of
    /// subscribers the message reached.
    ///
    /// Allocates once (inside iceoryx2's loan) and frees it again before returning; see the
    /// crate documentation.
    pub fn send(&self, msg: &T) -> Result<usize, SendError> {
        let sample = self.publisher.loan_uninit().map_err(|source| SendError::Loan { topic: T::SERVICE, source })?;
        let reached =
            sample.write_payload(*msg).send().map_err(|source| SendError::Send { topic: T::SERVICE, source })?;
        self.notifier.notify().map_err(|source| SendError::Notify { topic: T::SERVICE, source })?;
        Ok(reached)
    }

    /// Connects subscribers that appeared since the last send and hands them the history now,
    /// instead of at the next send.
    pub fn update_connections(&self) -> Result<(), ConnectionError> {
        self.publisher.update_connections().map_err(|source| ConnectionError { topic: T::SERVICE, source })
    }

    /// The topic's names.
    pub fn names(&self) -> &TopicNames {
        &self.names
    }

    /// The plain iceoryx2 publisher.
    pub fn raw(&self) -> &RawPublisher<T> {
        &self.publisher
    }

    /// The notifier on the event service.
    pub fn notifier(&self) -> &Notifier<Ipc> {
        &self.notifier
    }
}

/// Events collected by [`Subscriber::take_events`], by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EventCounts {
    /// [`events::SAMPLE`] notifications.
    pub samples: u64,
    /// Publishers created.
    pub publishers_created: u64,
    /// Publishers dropped.
    pub publishers_dropped: u64,
    /// Publishers whose process died.
    pub publishers_dead: u64,
    /// Any other event id (from a newer peer).
    pub other: u64,
}

impl EventCounts {
    /// Whether nothing was collected.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// A subscriber and the listener of the topic's event service.
///
/// Attach it to a WaitSet (`attach_notification`, or `attach_deadline` for "no message for
/// 120 ms"); when it fires, call [`take_events`](Self::take_events) so the listener is drained,
/// then [`receive`](Self::receive) until `None`.
#[derive(Debug)]
pub struct Subscriber<T: Message> {
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
    names: TopicNames,
}

impl<T: Message> Subscriber<T> {
    /// The next message in the queue, oldest first; `None` if there is none.
    pub fn receive(&self) -> Result<Option<Sample<T>>, ReceiveError> {
        self.subscriber.receive().map_err(|source| ReceiveError { topic: T::SERVICE, source })
    }

    /// Empties the queue and returns a copy of the newest message, with how many were taken.
    pub fn receive_latest(&self) -> Result<Option<(T, usize)>, ReceiveError> {
        let mut latest = None;
        let mut taken = 0;
        while let Some(sample) = self.receive()? {
            latest = Some(*sample);
            taken += 1;
        }
        Ok(latest.map(|msg| (msg, taken)))
    }

    /// Whether a message is waiting.
    pub fn has_samples(&self) -> Result<bool, ConnectionError> {
        self.subscriber.has_samples().map_err(|source| ConnectionError { topic: T::SERVICE, source })
    }

    /// Collects the pending events without blocking, which also clears the listener's wake-up.
    pub fn take_events(&self) -> Result<EventCounts, WaitError> {
        let mut counts = EventCounts::default();
        self.listener
            .try_wait(|activation| {
                let n = activation.count;
                match activation.id {
                    id if id == events::SAMPLE => counts.samples += n,
                    id if id == events::PUBLISHER_CREATED => counts.publishers_created += n,
                    id if id == events::PUBLISHER_DROPPED => counts.publishers_dropped += n,
                    id if id == events::PUBLISHER_DEAD => counts.publishers_dead += n,
                    _ => counts.other += n,
                }
            })
            .map_err(|source| WaitError { topic: T::SERVICE, source })?;
        Ok(counts)
    }

    /// The topic's names.
    pub fn names(&self) -> &TopicNames {
        &self.names
    }

    /// The plain iceoryx2 subscriber.
    pub fn raw(&self) -> &iceoryx2::port::subscriber::Subscriber<Ipc, T, ()> {
        &self.subscriber
    }

    /// The listener on the event service.
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }
}

impl<T: Message> FileDescriptorBased for Subscriber<T> {
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<T: Message> SynchronousMultiplexing for Subscriber<T> {}

#[cfg(test)]
mod tests {
    use super::*;

    fn check<T: Message>() {
        // SAFETY: `type_name` only returns the string given to `#[type_name]`.
        assert_eq!(unsafe { <T as ZeroCopySend>::type_name() }, T::TYPE_NAME);
        assert_eq!(T::topic(&Services::production()).data.as_str(), T::SERVICE);
    }

    #[test]
    fn type_names_and_services_agree() {
        check::<LaserScan>();
        check::<VelocityCommand>();
        check::<Odometry>();
        check::<NodeStatus>();
        check::<GroundTruth>();
    }
}
