//! Real iceoryx2 shared memory in one process: each test under service names of its own.

mod common;

use std::time::{Duration, Instant};

use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};
use mmae_ipc::{
    ControlMode, LaserScan, LifecycleState, NodeStatus, Odometry, OpenError, PublisherError, Qos, Topic,
    VelocityCommand, cmd_flags, open_cmd_vel, open_odom, open_scan, open_status, publish, publish_scan,
};

use common::{node, unique_services, varied_scan};

/// Generous bound for waits that normally end within microseconds; never a speed assertion.
const PATIENCE: Duration = Duration::from_secs(10);

#[test]
fn scan_round_trip_is_bit_identical() {
    let node = node();
    let services = unique_services("scan_round_trip");
    let topic = open_scan(&node, &services).unwrap();
    let subscriber = topic.subscriber().unwrap();
    let publisher = topic.publisher().unwrap();

    for seq in 1..=3 {
        let scan = varied_scan(seq);
        assert_eq!(publish_scan(&publisher, &scan).unwrap(), 1, "one subscriber reached");
        let sample = subscriber.receive().unwrap().expect("a scan was sent");
        assert_eq!(sample.as_bytes(), scan.as_bytes(), "scan {seq} changed on the way");
        assert_eq!(sample.ranges_m[2].to_bits(), 0x7fc0_1234, "NaN payload kept");
        assert_eq!(sample.invalid_beams, 3);
        sample.validate().unwrap();
    }
    assert!(subscriber.receive().unwrap().is_none());
    assert_eq!(subscriber.take_events().unwrap().samples, 3);
}

#[test]
fn every_topic_carries_its_message() {
    let node = node();
    let services = unique_services("every_topic");

    let cmd_topic = open_cmd_vel(&node, &services).unwrap();
    let (sub, publ) = (cmd_topic.subscriber().unwrap(), cmd_topic.publisher().unwrap());
    let mut cmd = VelocityCommand::new(5, 6, 0.31, -0.42, ControlMode::Pgci);
    cmd.input_stamp_ns = 4;
    cmd.confidence = 0.75;
    cmd.flags = cmd_flags::DEGRADED | cmd_flags::CLAMPED;
    publ.send(&cmd).unwrap();
    let got = *sub.receive().unwrap().unwrap();
    assert_eq!(got.as_bytes(), cmd.as_bytes());
    assert_eq!(got.mode(), Ok(ControlMode::Pgci));

    let odom_topic = open_odom(&node, &services).unwrap();
    let (sub, publ) = (odom_topic.subscriber().unwrap(), odom_topic.publisher().unwrap());
    let mut odom = Odometry::new(7, 8);
    odom.x_m = 12.5;
    odom.theta_rad = -3.0;
    odom.battery_v = 12.9;
    odom.bumpers = 0x0102;
    publ.send(&odom).unwrap();
    assert_eq!(sub.receive().unwrap().unwrap().as_bytes(), odom.as_bytes());

    let status_topic = open_status(&node, &services).unwrap();
    let (sub, publ) = (status_topic.subscriber().unwrap(), status_topic.publisher().unwrap());
    let mut status = NodeStatus::new(mmae_ipc::node_names::CONTROLLER, std::process::id(), 9);
    status.set_state(LifecycleState::Degraded);
    status.set_last_error("no scan for 120 ms");
    status.cycles = 1234;
    publ.send(&status).unwrap();
    let got = *sub.receive().unwrap().unwrap();
    assert_eq!(got, status);
    assert_eq!(got.node_name(), "controller");
    assert_eq!(got.last_error(), "no scan for 120 ms");
}

#[test]
fn late_subscriber_gets_the_last_scan() {
    let node = node();
    let services = unique_services("late_subscriber");
    let topic = open_scan(&node, &services).unwrap();
    let publisher = topic.publisher().unwrap();
    for seq in 1..=3 {
        publish_scan(&publisher, &varied_scan(seq)).unwrap();
    }

    // A second process would open the topic itself; a second node stands in for it.
    let late_node = common::node();
    let late_topic = open_scan(&late_node, &services).unwrap();
    let subscriber = late_topic.subscriber().unwrap();
    // iceoryx2 hands the history over from the publisher's side, at its next send or here.
    publisher.update_connections().unwrap();

    let sample = subscriber.receive().unwrap().expect("history delivers the newest scan");
    assert_eq!(sample.as_bytes(), varied_scan(3).as_bytes());
    drop(sample);
    assert!(subscriber.receive().unwrap().is_none(), "history 1: only the newest");
}

#[test]
fn late_motor_bridge_gets_no_old_command() {
    let node = node();
    let services = unique_services("late_cmd_vel");
    let topic = open_cmd_vel(&node, &services).unwrap();
    let publisher = topic.publisher().unwrap();
    publisher.send(&VelocityCommand::new(1, 1, 0.4, 0.0, ControlMode::Zci)).unwrap();

    let subscriber = topic.subscriber().unwrap();
    publisher.update_connections().unwrap();
    assert!(subscriber.receive().unwrap().is_none(), "cmd_vel has no history");

    publisher.send(&VelocityCommand::stop(2, 2, ControlMode::Zci)).unwrap();
    let cmd = subscriber.receive().unwrap().unwrap();
    assert_eq!(cmd.seq, 2);
    assert!(cmd.demands_stop());
}

#[test]
fn both_sides_open_with_identical_qos() {
    let services = unique_services("identical_qos");
    let (a, b) = (node(), node());
    let first = open_scan(&a, &services).unwrap();
    let second = open_scan(&b, &services).unwrap();
    for topic in [&first, &second] {
        let c = topic.data_service().static_config();
        assert_eq!(c.history_size(), Qos::SCAN.history_size);
        assert_eq!(c.subscriber_max_buffer_size(), Qos::SCAN.subscriber_max_buffer_size);
        assert_eq!(c.max_publishers(), Qos::SCAN.max_publishers);
        assert_eq!(c.max_subscribers(), Qos::SCAN.max_subscribers);
        assert_eq!(c.max_nodes(), Qos::SCAN.max_nodes);
        assert!(c.has_safe_overflow());
        let e = topic.event_service().static_config();
        assert_eq!(e.max_notifiers(), Qos::SCAN.max_publishers);
        assert_eq!(e.max_listeners(), Qos::SCAN.max_subscribers);
        assert_eq!(e.notifier_dead_event(), Some(mmae_ipc::events::PUBLISHER_DEAD));
    }
}

#[test]
fn smaller_existing_qos_is_a_clear_error() {
    let node = node();
    let services = unique_services("qos_smaller");
    // Another client created the scan service with the right QoS but iceoryx2's default
    // history of 0.
    let _other = node
        .service_builder(&services.scan().data)
        .publish_subscribe::<LaserScan>()
        .history_size(0)
        .subscriber_max_buffer_size(8)
        .max_publishers(2)
        .max_subscribers(8)
        .max_nodes(16)
        .open_or_create()
        .unwrap();

    let err = open_scan(&node, &services).unwrap_err();
    match &err {
        OpenError::PubSub {
            service,
            source:
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::DoesNotSupportRequestedMinHistorySize,
                ),
        } => assert_eq!(service, services.scan().data.as_str()),
        other => panic!("unexpected error {other:?}"),
    }
    let text = err.to_string();
    assert!(text.contains(services.scan().data.as_str()), "{text}");
    assert!(text.contains("history_size") && text.contains("QoS mismatch"), "{text}");
}

#[test]
fn larger_existing_qos_is_refused_too() {
    let node = node();
    let services = unique_services("qos_larger");
    // iceoryx2 accepts a larger buffer than requested; this crate does not.
    let _other = node
        .service_builder(&services.scan().data)
        .publish_subscribe::<LaserScan>()
        .history_size(1)
        .subscriber_max_buffer_size(16)
        .max_publishers(2)
        .max_subscribers(8)
        .max_nodes(16)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .open_or_create()
        .unwrap();

    let err = open_scan(&node, &services).unwrap_err();
    assert!(
        matches!(err, OpenError::QosMismatch { setting: "subscriber_max_buffer_size", expected: 8, found: 16, .. }),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(text.contains(services.scan().data.as_str()) && text.contains("QoS mismatch"), "{text}");
}

#[test]
fn event_service_qos_mismatch_names_the_event_service() {
    let node = node();
    let services = unique_services("qos_event");
    let _other = node.service_builder(&services.odom().event).event().max_listeners(2).open_or_create().unwrap();

    let err = open_odom(&node, &services).unwrap_err();
    assert!(
        matches!(err, OpenError::Event { ref service, .. } if service == services.odom().event.as_str()),
        "{err:?}"
    );
    assert!(err.to_string().contains("mmae/odom/event"), "{err}");
}

#[test]
fn another_payload_type_is_a_clear_error() {
    let node = node();
    let services = unique_services("wrong_type");
    let _other = node.service_builder(&services.cmd_vel().data).publish_subscribe::<u64>().open_or_create().unwrap();

    let err = open_cmd_vel(&node, &services).unwrap_err();
    assert!(
        matches!(
            err,
            OpenError::PubSub {
                source: PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleTypes
                ),
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("payload type"), "{err}");
}

#[test]
fn third_cmd_vel_publisher_is_refused_by_name() {
    let node = node();
    let services = unique_services("max_publishers");
    let topic = open_cmd_vel(&node, &services).unwrap();
    let _controller = topic.publisher().unwrap();
    let _teleop = topic.publisher().unwrap();
    let err = topic.publisher().unwrap_err();
    assert!(
        matches!(err, PublisherError::Publisher { source: PublisherCreateError::ExceedsMaxSupportedPublishers, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("mmae/cmd_vel"), "{err}");
}

#[test]
fn raw_publish_reaches_wrapped_subscriber() {
    let node = node();
    let services = unique_services("raw_publish");
    let topic: Topic<LaserScan> = Topic::open(&node, &services).unwrap();
    let subscriber = topic.subscriber().unwrap();
    let raw = topic.data_service().publisher_builder().create().unwrap();
    publish(&raw, &varied_scan(9)).unwrap();
    let (latest, taken) = subscriber.receive_latest().unwrap().unwrap();
    assert_eq!((latest.seq, taken), (9, 1));
    // publish() does not notify; only the wrapper's send does.
    assert_eq!(subscriber.take_events().unwrap().samples, 0);
}

#[test]
fn notification_wakes_a_waiting_waitset() {
    let services = unique_services("waitset_wake");
    let node = node();
    let topic = open_scan(&node, &services).unwrap();
    let subscriber = topic.subscriber().unwrap();

    let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let guard = waitset.attach_notification(&subscriber).unwrap();

    // The publisher lives in another thread with its own node, as it would in another process;
    // it publishes while the WaitSet blocks.
    let publisher_services = services.clone();
    let publisher_thread = std::thread::spawn(move || {
        let node = common::node();
        let topic = open_scan(&node, &publisher_services).unwrap();
        let publisher = topic.publisher().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        publish_scan(&publisher, &varied_scan(42)).unwrap();
    });

    let started = Instant::now();
    let mut got = None;
    while got.is_none() && started.elapsed() < PATIENCE {
        let mut woke = false;
        waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    woke |= id.has_event_from(&guard);
                    CallbackProgression::Continue
                },
                PATIENCE,
            )
            .unwrap();
        if woke {
            subscriber.take_events().unwrap();
            got = subscriber.receive().unwrap().map(|s| *s);
        }
    }
    publisher_thread.join().unwrap();
    let scan = got.expect("the WaitSet woke for the scan");
    assert_eq!(scan.as_bytes(), varied_scan(42).as_bytes());
}

#[test]
fn events_report_publishers_and_samples() {
    let node = node();
    let services = unique_services("events");
    let topic = open_status(&node, &services).unwrap();
    let subscriber = topic.subscriber().unwrap();
    assert!(subscriber.take_events().unwrap().is_empty());

    let publisher = topic.publisher().unwrap();
    publisher.send(&NodeStatus::new("a", 1, 1)).unwrap();
    publisher.send(&NodeStatus::new("a", 1, 2)).unwrap();
    let events = subscriber.take_events().unwrap();
    assert_eq!((events.publishers_created, events.samples, events.publishers_dropped), (1, 2, 0), "{events:?}");

    drop(publisher);
    let events = subscriber.take_events().unwrap();
    assert_eq!(events.publishers_dropped, 1, "{events:?}");
    assert!(subscriber.take_events().unwrap().is_empty(), "taking drains the listener");
}

#[test]
fn deadline_reports_a_missing_scan() {
    let node = node();
    let services = unique_services("deadline");
    let topic = open_scan(&node, &services).unwrap();
    let subscriber = topic.subscriber().unwrap();
    let _publisher = topic.publisher().unwrap(); // alive but silent
    subscriber.take_events().unwrap();

    let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let guard = waitset.attach_deadline(&subscriber, Duration::from_millis(30)).unwrap();
    let mut missed = false;
    let started = Instant::now();
    while !missed && started.elapsed() < PATIENCE {
        waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    missed |= id.has_missed_deadline(&guard);
                    CallbackProgression::Continue
                },
                PATIENCE,
            )
            .unwrap();
    }
    assert!(missed, "no scan within the deadline is reported");
}
