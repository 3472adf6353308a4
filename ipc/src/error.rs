//! One error enum per operation; each names the service it failed on.
//!
//! Errors of setting up (opening a topic, creating ports) carry the full service name, prefix
//! included. Errors of the realtime path (send, receive, wait) are small and `Copy` and carry
//! the topic's unprefixed name, a `&'static str`, so making one allocates nothing.

use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError as IoxReceiveError, SendError as IoxSendError};
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

/// A wire value that is not one of the enum's variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("field {field} holds {value}, which is not a known value")]
pub struct UnknownValue {
    /// Which field, as `Type::field`.
    pub field: &'static str,
    /// The value found.
    pub value: u64,
}

/// Opening (or creating) a topic's two services failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OpenError {
    /// The publish-subscribe service could not be opened or created.
    #[error("cannot open publish-subscribe service \"{service}\": {}", describe_pubsub(.source))]
    PubSub {
        /// The service's name.
        service: String,
        /// iceoryx2's error.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The paired event service could not be opened or created.
    #[error("cannot open event service \"{service}\": {}", describe_event(.source))]
    Event {
        /// The service's name.
        service: String,
        /// iceoryx2's error.
        source: EventOpenOrCreateError,
    },
    /// The service exists with a QoS setting that iceoryx2 accepted but that differs from this
    /// crate's (it only refuses values smaller than requested).
    #[error(
        "service \"{service}\" has {setting} = {found} but mmae-ipc uses {expected}: QoS mismatch, \
         it was created by a process with other settings; every process must use the same QoS"
    )]
    QosMismatch {
        /// The service's name.
        service: String,
        /// Which setting, named as in [`Qos`](crate::Qos) (booleans as 0 and 1).
        setting: &'static str,
        /// This crate's value.
        expected: usize,
        /// The existing service's value.
        found: usize,
    },
}

/// Creating a publisher (and its notifier) failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PublisherError {
    /// The publisher port could not be created.
    #[error("cannot create a publisher on \"{service}\": {source}")]
    Publisher {
        /// The publish-subscribe service's name.
        service: String,
        /// iceoryx2's error.
        source: PublisherCreateError,
    },
    /// The notifier port on the event service could not be created.
    #[error("cannot create a notifier on \"{service}\": {source}")]
    Notifier {
        /// The event service's name.
        service: String,
        /// iceoryx2's error.
        source: NotifierCreateError,
    },
}

/// Creating a subscriber (and its listener) failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SubscriberError {
    /// The subscriber port could not be created.
    #[error("cannot create a subscriber on \"{service}\": {source}")]
    Subscriber {
        /// The publish-subscribe service's name.
        service: String,
        /// iceoryx2's error.
        source: SubscriberCreateError,
    },
    /// The listener port on the event service could not be created.
    #[error("cannot create a listener on \"{service}\": {source}")]
    Listener {
        /// The event service's name.
        service: String,
        /// iceoryx2's error.
        source: ListenerCreateError,
    },
}

/// Publishing a message failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SendError {
    /// No sample could be loaned (all in use, or the publisher is gone).
    #[error("cannot loan a sample on {topic}: {source}")]
    Loan {
        /// The topic's service name without prefix, e.g. `mmae/scan`.
        topic: &'static str,
        /// iceoryx2's error.
        source: LoanError,
    },
    /// The sample could not be delivered.
    #[error("cannot send on {topic}: {source}")]
    Send {
        /// The topic's service name without prefix.
        topic: &'static str,
        /// iceoryx2's error.
        source: IoxSendError,
    },
    /// The sample was sent but the listeners could not be woken.
    #[error("sent on {topic}, but cannot notify its event service: {source}")]
    Notify {
        /// The topic's service name without prefix.
        topic: &'static str,
        /// iceoryx2's error.
        source: NotifierNotifyError,
    },
}

/// Receiving a message failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cannot receive on {topic}: {source}")]
pub struct ReceiveError {
    /// The topic's service name without prefix.
    pub topic: &'static str,
    /// iceoryx2's error.
    pub source: IoxReceiveError,
}

/// Collecting the pending events of a listener failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cannot collect the events of {topic}: {source}")]
pub struct WaitError {
    /// The topic's service name without prefix.
    pub topic: &'static str,
    /// iceoryx2's error.
    pub source: ListenerWaitError,
}

/// Updating a port's connections (to deliver history, or to see new peers) failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cannot update the connections on {topic}: {source}")]
pub struct ConnectionError {
    /// The topic's service name without prefix.
    pub topic: &'static str,
    /// iceoryx2's error.
    pub source: ConnectionFailure,
}

const SAME_QOS: &str = "QoS mismatch, every process must open it with the same mmae-ipc QoS";

fn describe_pubsub(e: &PublishSubscribeOpenOrCreateError) -> &'static str {
    use PublishSubscribeOpenError as O;
    match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(open) => match open {
            O::IncompatibleTypes => {
                "it carries another payload type (type name, size or alignment differ): \
                 build every process against the same mmae-ipc"
            }
            O::DoesNotSupportRequestedMinHistorySize => {
                "it was created with a smaller history_size than mmae-ipc uses: QoS mismatch, \
                 every process must open it with the same mmae-ipc QoS"
            }
            O::DoesNotSupportRequestedMinBufferSize => {
                "it was created with a smaller subscriber_max_buffer_size than mmae-ipc uses: QoS mismatch, \
                 every process must open it with the same mmae-ipc QoS"
            }
            O::DoesNotSupportRequestedMinSubscriberBorrowedSamples => {
                "it was created with a smaller subscriber_max_borrowed_samples than mmae-ipc uses: QoS mismatch, \
                 every process must open it with the same mmae-ipc QoS"
            }
            O::DoesNotSupportRequestedAmountOfPublishers => {
                "it was created with a smaller max_publishers than mmae-ipc uses: QoS mismatch, \
                 every process must open it with the same mmae-ipc QoS"
            }
            O::DoesNotSupportRequestedAmountOfSubscribers => {
                "it was created with a smaller max_subscribers than mmae-ipc uses: QoS mismatch, \
                 every process must open it with the same mmae-ipc QoS"
            }
            O::DoesNotSupportRequestedAmountOfNodes => {
                "it was created with a smaller max_nodes than mmae-ipc uses: QoS mismatch, \
                 every process must open it with the same mmae-ipc QoS"
            }
            O::IncompatibleOverflowBehavior => {
                "it was created with another enable_safe_overflow than mmae-ipc uses: QoS mismatch, \
                 every process must open it with the same mmae-ipc QoS"
            }
            O::IncompatibleMessagingPattern => "a service of another messaging pattern has this name",
            O::ExceedsMaxNumberOfNodes => "as many processes as it admits have it open already",
            O::InsufficientPermissions => "permission denied: run every process as the same user",
            O::ServiceInCorruptedState | O::HangsInCreation => {
                "its files in /dev/shm or /tmp/iceoryx2 are stale or corrupt (a process died while \
                 creating it): remove the stale resources and retry"
            }
            O::IsMarkedForDestruction => "it is being removed right now: retry",
            O::VersionMismatch => "it was created by another iceoryx2 version",
            _ => "iceoryx2 refused to open it",
        },
        PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(create) => match create {
            PublishSubscribeCreateError::InsufficientPermissions => {
                "permission denied while creating it: run every process as the same user"
            }
            PublishSubscribeCreateError::SubscriberBufferMustBeLargerThanHistorySize => {
                "its history is larger than its subscriber buffer"
            }
            _ => "iceoryx2 could not create it",
        },
        PublishSubscribeOpenOrCreateError::SystemInFlux => {
            "another process creates and removes it over and over: retry"
        }
    }
}

fn describe_event(e: &EventOpenOrCreateError) -> &'static str {
    use EventOpenError as O;
    match e {
        EventOpenOrCreateError::EventOpenError(open) => match open {
            O::DoesNotSupportRequestedAmountOfNotifiers
            | O::DoesNotSupportRequestedAmountOfListeners
            | O::DoesNotSupportRequestedMaxEventId
            | O::DoesNotSupportRequestedAmountOfNodes
            | O::IncompatibleDeadline
            | O::IncompatibleNotifierCreatedEvent
            | O::IncompatibleNotifierDroppedEvent
            | O::IncompatibleNotifierDeadEvent => SAME_QOS,
            O::IncompatibleMessagingPattern => "a service of another messaging pattern has this name",
            O::ExceedsMaxNumberOfNodes => "as many processes as it admits have it open already",
            O::InsufficientPermissions => "permission denied: run every process as the same user",
            O::ServiceInCorruptedState | O::HangsInCreation => {
                "its files in /dev/shm or /tmp/iceoryx2 are stale or corrupt: remove the stale resources and retry"
            }
            O::IsMarkedForDestruction => "it is being removed right now: retry",
            O::VersionMismatch => "it was created by another iceoryx2 version",
            _ => "iceoryx2 refused to open it",
        },
        EventOpenOrCreateError::EventCreateError(create) => match create {
            EventCreateError::InsufficientPermissions => {
                "permission denied while creating it: run every process as the same user"
            }
            _ => "iceoryx2 could not create it",
        },
        EventOpenOrCreateError::SystemInFlux => "another process creates and removes it over and over: retry",
    }
}
