//! `mmae view` through a WebSocket client that speaks the Foxglove protocol (foxglove.sdk.v1):
//! the emulated stack's scans decode as LaserScans, the map arrives, the run's MCAP log holds
//! it all, and the view goes on when a publisher goes away and another comes.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use foxglove::Decode;
use foxglove::messages::{Grid, LaserScan};
use mmae_ipc::{LaserScan as IpcScan, Services, monotonic_now_ns, open_scan};
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

fn mmae() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mmae"));
    c.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    c
}

/// A port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A Foxglove WebSocket client: the channels the server advertised and the messages of the
/// subscriptions, decoded from the protocol's binary frames by hand.
struct FoxgloveClient {
    socket: WebSocket<TcpStream>,
    /// Topic to channel id.
    channels: HashMap<String, u64>,
    /// Subscription id to topic.
    subscriptions: HashMap<u32, String>,
}

impl FoxgloveClient {
    /// Connects, retrying until `deadline` (the server may still be starting).
    fn connect(address: SocketAddr, deadline: Instant) -> Self {
        let stream = loop {
            match TcpStream::connect(address) {
                Ok(s) => break s,
                Err(e) if Instant::now() > deadline => panic!("cannot connect to {address}: {e}"),
                Err(_) => std::thread::sleep(Duration::from_millis(100)),
            }
        };
        stream.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
        let mut request = format!("ws://{address}").into_client_request().unwrap();
        request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (socket, response) = tungstenite::client(request, stream).expect("WebSocket handshake");
        assert_eq!(response.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");
        Self { socket, channels: HashMap::new(), subscriptions: HashMap::new() }
    }

    /// The next message, if one comes within the read timeout: (topic, log time, payload) for
    /// a binary frame; JSON frames are taken note of (advertise) and returned as None.
    fn next(&mut self) -> Option<(String, u64, Vec<u8>)> {
        match self.socket.read() {
            Ok(Message::Text(text)) => {
                let v: Value = serde_json::from_str(&text).unwrap();
                if v["op"] == "advertise" {
                    for c in v["channels"].as_array().unwrap() {
                        self.channels.insert(c["topic"].as_str().unwrap().into(), c["id"].as_u64().unwrap());
                    }
                }
                None
            }
            Ok(Message::Binary(bytes)) => {
                // op 0x01 message data: subscription id u32 LE, log time u64 LE, payload.
                assert_eq!(bytes[0], 0x01, "binary opcode");
                let id = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
                let time = u64::from_le_bytes(bytes[5..13].try_into().unwrap());
                Some((self.subscriptions[&id].clone(), time, bytes[13..].to_vec()))
            }
            Ok(_) => None,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                None
            }
            Err(e) => panic!("reading from the server: {e}"),
        }
    }

    /// Waits for the advertisement of `topics`, then subscribes to them.
    fn subscribe(&mut self, topics: &[&str], deadline: Instant) {
        while !topics.iter().all(|t| self.channels.contains_key(*t)) {
            assert!(Instant::now() < deadline, "not advertised: {topics:?}; got {:?}", self.channels.keys());
            self.next();
        }
        let mut subscriptions = Vec::new();
        for (i, topic) in topics.iter().enumerate() {
            let id = i as u32 + 1;
            self.subscriptions.insert(id, topic.to_string());
            subscriptions.push(json!({"id": id, "channelId": self.channels[*topic]}));
        }
        let request = json!({"op": "subscribe", "subscriptions": subscriptions}).to_string();
        self.socket.send(Message::Text(request.into())).unwrap();
    }
}

/// Standard error of a child, line by line, on a channel.
fn lines_of(child: &mut Child) -> mpsc::Receiver<String> {
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

fn wait_line(lines: &mpsc::Receiver<String>, want: &str, timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    let mut seen = Vec::new();
    while let Ok(line) = lines.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
        if line.contains(want) {
            return line;
        }
        seen.push(line);
    }
    panic!("no line with {want:?} within {timeout:?}; got:\n{}", seen.join("\n"));
}

#[test]
fn a_foxglove_client_gets_the_scans_and_the_map_of_the_emulated_stack_and_the_run_is_logged() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let address: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let mut demo = mmae()
        .args(["demo", "--duration", "12", "--view", "--listen", &address.to_string(), "--out"])
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let _stderr = lines_of(&mut demo);

    let deadline = Instant::now() + Duration::from_secs(60);
    let mut client = FoxgloveClient::connect(address, deadline);
    client.subscribe(&["/scan", "/map", "/cmd_vel_executed"], deadline);
    let (mut scan, mut map, mut executed) = (None, None, 0);
    while (scan.is_none() || map.is_none() || executed == 0) && Instant::now() < deadline {
        let Some((topic, _, payload)) = client.next() else { continue };
        match topic.as_str() {
            "/scan" => {
                let msg = LaserScan::decode(&payload[..]).expect("a foxglove.LaserScan");
                if msg.ranges.iter().any(|r| r.is_finite()) {
                    scan = Some(msg);
                }
            }
            "/map" => map = Some(Grid::decode(&payload[..]).expect("a foxglove.Grid")),
            "/cmd_vel_executed" => {
                let v: Value = serde_json::from_slice(&payload).unwrap();
                assert!(v["linear_mps"].is_number() && v["flag_names"].is_string(), "{v}");
                executed += 1;
            }
            _ => {}
        }
    }
    let scan = scan.expect("a scan with ranges from the emulated LMS200");
    assert_eq!(scan.frame_id, "laser");
    assert_eq!(scan.ranges.len(), 181);
    assert!((scan.start_angle + std::f64::consts::FRAC_PI_2).abs() < 1e-6);
    assert!(scan.ranges.iter().filter(|r| r.is_finite()).all(|&r| (0.0..=10.0).contains(&r)), "{:?}", scan.ranges);
    let map = map.expect("the emulator's world as a grid");
    assert_eq!(map.frame_id, "map");
    assert!(map.column_count > 100 && map.data.len() % map.column_count as usize == 0);
    assert!(map.data.iter().any(|&c| c as i8 == 100) && map.data.iter().any(|&c| c == 0));
    drop(client);

    let output = demo.wait_with_output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stdout));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("run.mcap"), "{stdout}");
    let bytes = std::fs::read(dir.path().join("run.mcap")).expect("demo-out/run.mcap");
    let mut counts: HashMap<String, usize> = HashMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        *counts.entry(message.unwrap().channel.topic.clone()).or_default() += 1;
    }
    // 12 s of driving (and the start) at the LMS200's 10 Hz or more, commands at 10 Hz.
    for (topic, at_least) in [
        ("/scan", 100),
        ("/cmd_vel", 50),
        ("/cmd_vel_executed", 50),
        ("/tf", 100),
        ("/odom", 50),
        ("/ground_truth/pose", 100),
        ("/status", 10),
        ("/map", 1),
        ("/footprint", 5),
    ] {
        let n = counts.get(topic).copied().unwrap_or(0);
        assert!(n >= at_least, "{topic}: {n} messages in run.mcap, expected at least {at_least}; {counts:?}");
    }
    let view_log = std::fs::read_to_string(dir.path().join("logs/view.log")).unwrap();
    assert!(view_log.contains("mmae/scan: publisher connected"), "{view_log}");
}

#[test]
fn the_view_goes_on_when_the_scan_publisher_goes_away_and_another_comes() {
    let prefix = format!("test-view-restart-{}", std::process::id());
    let mut view = mmae()
        .args(["view", "--service-prefix", &prefix, "--listen", "127.0.0.1:0", "--duration", "60"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = lines_of(&mut view);
    let serving = wait_line(&lines, "serving on ws://", Duration::from_secs(20));
    let address: SocketAddr =
        serving.split("ws://").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    let deadline = Instant::now() + Duration::from_secs(40);
    let mut client = FoxgloveClient::connect(address, deadline);
    client.subscribe(&["/scan"], deadline);

    let services = Services::new(&prefix).unwrap();
    // A scan publisher in a node of its own, as a laser driver would be, sending its own ranges
    // until the client has one.
    let publish_until_seen = |client: &mut FoxgloveClient, range: f32| {
        let node = mmae_ipc::create_node(Some("laser-driver")).unwrap();
        let publisher = open_scan(&node, &services).unwrap().publisher().unwrap();
        for seq in 1.. {
            assert!(Instant::now() < deadline, "no scan of {range} m reached the client");
            let mut scan = IpcScan::new_lms200(monotonic_now_ns(), seq);
            scan.ranges_m.fill(range);
            scan.recount_invalid();
            publisher.send(&scan).unwrap();
            let started = Instant::now();
            while started.elapsed() < Duration::from_millis(100) {
                if let Some((_, _, payload)) = client.next()
                    && LaserScan::decode(&payload[..]).unwrap().ranges[0] as f32 == range
                {
                    return (node, publisher);
                }
            }
        }
        unreachable!()
    };
    let first = publish_until_seen(&mut client, 1.25);
    wait_line(&lines, "mmae/scan: publisher connected", Duration::from_secs(10));
    drop(first); // the driver stops
    wait_line(&lines, "mmae/scan: no publisher any more", Duration::from_secs(10));
    let second = publish_until_seen(&mut client, 2.5);
    wait_line(&lines, "mmae/scan: publisher connected", Duration::from_secs(10));
    drop(second);

    // SAFETY: kill sends a signal to our own child.
    unsafe { libc::kill(view.id() as i32, libc::SIGTERM) };
    assert!(view.wait().unwrap().success());
}
