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
    assert!(map.data.iter().any(|&c| c as i8 == 100) && map.data.contains(&0));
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
    scans_land_on_the_walls(&bytes);
    let view_log = std::fs::read_to_string(dir.path().join("logs/view.log")).unwrap();
    assert!(view_log.contains("mmae/scan: publisher connected"), "{view_log}");
}

/// x, y, yaw.
type Pose2 = (f64, f64, f64);

fn compose(a: Pose2, b: Pose2) -> Pose2 {
    let (s, c) = a.2.sin_cos();
    (a.0 + c * b.0 - s * b.1, a.1 + s * b.0 + c * b.1, a.2 + b.2)
}

fn nanos(t: Option<foxglove::messages::Timestamp>) -> u64 {
    t.map_or(0, |t| t.total_nanos())
}

/// The transform `parent`→`child` at `t`, interpolated between the two around it.
fn lookup(tfs: &HashMap<(String, String), Vec<(u64, Pose2)>>, parent: &str, child: &str, t: u64) -> Option<Pose2> {
    let v = tfs.get(&(parent.to_string(), child.to_string()))?;
    let i = v.iter().position(|(ti, _)| *ti >= t)?;
    let (t1, p1) = v[i];
    let (t0, p0) = *v.get(i.checked_sub(1)?)?;
    let f = if t1 > t0 { (t - t0) as f64 / (t1 - t0) as f64 } else { 0.0 };
    let turn = (p1.2 - p0.2 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    Some((p0.0 + f * (p1.0 - p0.0), p0.1 + f * (p1.1 - p0.1), p0.2 + f * turn))
}

/// Every beam of every scan, carried through the logged transforms (map→odom→base_link→laser)
/// at the scan's time, ends at a wall of the logged map: the frames are right and in time.
fn scans_land_on_the_walls(bytes: &[u8]) {
    let mut map = None;
    let mut tfs: HashMap<(String, String), Vec<(u64, Pose2)>> = HashMap::new();
    let mut scans = Vec::new();
    for message in mcap::MessageStream::new(bytes).unwrap() {
        let m = message.unwrap();
        match m.channel.topic.as_str() {
            "/map" => map = Some(Grid::decode(&m.data[..]).unwrap()),
            "/scan" => scans.push(LaserScan::decode(&m.data[..]).unwrap()),
            "/tf" => {
                let tf = foxglove::messages::FrameTransform::decode(&m.data[..]).unwrap();
                let (p, q) = (tf.translation.unwrap(), tf.rotation.unwrap());
                let yaw = 2.0 * q.z.atan2(q.w);
                tfs.entry((tf.parent_frame_id, tf.child_frame_id))
                    .or_default()
                    .push((nanos(tf.timestamp), (p.x, p.y, yaw)));
            }
            _ => {}
        }
    }
    for v in tfs.values_mut() {
        v.sort_by_key(|(t, _)| *t);
    }
    let map = map.unwrap();
    let origin = map.pose.unwrap().position.unwrap();
    let cell = map.cell_size.unwrap().x;
    let columns = map.column_count as i64;
    let rows = map.data.len() as i64 / columns;
    let occupied = |x: f64, y: f64| {
        let (i, j) = (((x - origin.x) / cell).floor() as i64, ((y - origin.y) / cell).floor() as i64);
        !(0..columns).contains(&i) || !(0..rows).contains(&j) || map.data[(j * columns + i) as usize] as i8 == 100
    };
    let near_wall = |x: f64, y: f64| {
        let reach = (0.06 / cell).ceil() as i64;
        (-reach..=reach).any(|di| (-reach..=reach).any(|dj| occupied(x + di as f64 * cell, y + dj as f64 * cell)))
    };
    let mount = tfs[&("base_link".to_string(), "laser".to_string())][0].1;
    let (mut beams, mut on_walls, mut placed) = (0usize, 0usize, 0usize);
    for scan in &scans {
        let t = nanos(scan.timestamp);
        let (Some(map_odom), Some(odom_base)) = (lookup(&tfs, "map", "odom", t), lookup(&tfs, "odom", "base_link", t))
        else {
            continue;
        };
        placed += 1;
        let laser = compose(compose(map_odom, odom_base), mount);
        let increment = (scan.end_angle - scan.start_angle) / (scan.ranges.len() - 1) as f64;
        for (k, &r) in scan.ranges.iter().enumerate() {
            if r.is_finite() {
                let end = compose(
                    laser,
                    (
                        r * (scan.start_angle + k as f64 * increment).cos(),
                        r * (scan.start_angle + k as f64 * increment).sin(),
                        0.0,
                    ),
                );
                beams += 1;
                on_walls += near_wall(end.0, end.1) as usize;
            }
        }
    }
    assert!(placed > 80, "only {placed} of {} scans could be placed in the map", scans.len());
    let share = on_walls as f64 / beams as f64;
    assert!(share > 0.99, "{on_walls} of {beams} beams end within 6 cm of a wall ({:.1}%)", share * 100.0);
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
