//! `mmae view`: the running stack in Foxglove, live over Foxglove's WebSocket protocol, and
//! optionally into an MCAP log.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use foxglove::messages::log::Level;
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelId, SinkId};
use mmae_ipc::Services;
use mmae_sim::World;

use super::view_bridge::Bridge;
use crate::stack::Daemon;
use crate::viz::live::{LiveScene, TimeBase};
use crate::viz::mcap_file::McapFile;
use crate::viz::scene::LaserMount;
use crate::viz::topics::Topics;

/// Show the running stack in Foxglove: every mmae service on a Foxglove WebSocket server.
///
/// Serves every mmae service of a running stack (robot, emulator or simulator bridge) to
/// Foxglove over its WebSocket protocol: in Foxglove, "Open connection", "Foxglove WebSocket",
/// ws://127.0.0.1:8765 (the address of --listen), and import the layout
/// foxglove/mmae-stack.json of the repository.
///
/// Topics: /scan (LaserScan in frame laser, on base_link as --laser-mount says), /tf
/// (odom->base_link from the odometry, base_link->laser, and map->odom when the emulator runs),
/// /odom/pose and /odom/path, /odom (odometry numbers), /cmd_vel and /cmd_vel_executed
/// (velocities, confidence, latency and each flag, to plot), /status (every node's health),
/// /footprint (the P3-DX's outline), /log (what happened); when the emulator runs, also /map
/// (its world as a Grid), /ground_truth/pose, /ground_truth/path and /ground_truth; /services
/// (what the viewer sees, once a second).
///
/// It subscribes once and keeps its subscriptions, so it goes on when a daemon stops, crashes
/// or restarts, and says on standard error (and on /log) which services have publishers, when
/// that changes, and which nodes start, restart or change state.
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Prefix of the iceoryx2 service names, as the daemons were given it [default: none].
    #[arg(long)]
    service_prefix: Option<String>,
    /// Address the WebSocket server listens on (port 0: any free port, printed at start).
    #[arg(long, default_value = "127.0.0.1:8765")]
    listen: SocketAddr,
    /// Also write everything served to this MCAP file (through FILE.partial; closed on Ctrl-C
    /// or SIGTERM).
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// Serve nothing, only write the MCAP file.
    #[arg(long, requires = "mcap")]
    no_server: bool,
    /// Draw this world's map when no emulator names one: a built-in name or a map_server YAML
    /// file (the map must be in the frame odometry starts in for the scan to line up).
    #[arg(long)]
    world: Option<String>,
    /// Where the LMS200 sits on base_link: x,y in metres and yaw in degrees; 0,0,0 is the centre
    /// of the footprint, facing forward, where the simulator and the emulator put it. Measure
    /// it on your robot.
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    laser_mount: LaserMount,
    /// Stop after this many seconds [default: run until Ctrl-C or SIGTERM].
    #[arg(long)]
    duration: Option<f64>,
}

/// What a client's subscription asks of the main loop: the latched messages of a channel.
struct Subscribed {
    sink: SinkId,
    channel: ChannelId,
}

/// Hands subscriptions over to the main loop (the server calls it from its own threads).
struct SubscriptionListener(std::sync::Mutex<mpsc::Sender<Subscribed>>);

impl ServerListener for SubscriptionListener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if let (Some(sink), Ok(tx)) = (client.sink_id(), self.0.lock()) {
            let _ = tx.send(Subscribed { sink, channel: channel.id() });
        }
    }
}

pub fn run(args: Args) -> Result<()> {
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    let services = Services::new(args.service_prefix.as_deref().unwrap_or_default()).context("--service-prefix")?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    let context = foxglove::Context::new();
    let topics = Topics::new(&context)?;
    let mcap = args.mcap.as_deref().map(|path| McapFile::create(&context, path)).transpose()?;
    let (tx, subscriptions) = mpsc::channel();
    let server = if args.no_server {
        None
    } else {
        let server = context
            .websocket_server()
            .name(format!("mmae {services}"))
            .bind(args.listen.ip().to_string(), args.listen.port())
            .listener(Arc::new(SubscriptionListener(std::sync::Mutex::new(tx))))
            .start_blocking()
            .with_context(|| format!("starting the WebSocket server on {}", args.listen))?;
        Some(server)
    };
    let mut scene = LiveScene::new(topics, TimeBase::now(), args.laser_mount);
    if let Some(spec) = &args.world {
        let world = World::resolve(spec).with_context(|| format!("loading the world {spec:?}"))?;
        scene.set_world(spec, &world);
    }
    let mut bridge = Bridge::open(&services)?;
    eprintln!("view: subscribed to {}", bridge.service_names().join(", "));
    if let Some(server) = &server {
        let address = SocketAddr::new(args.listen.ip(), server.port());
        // Tests and scripts read this line for the port.
        eprintln!("view: serving on ws://{address} (Foxglove: Open connection, Foxglove WebSocket)");
    }
    if let Some(path) = &args.mcap {
        eprintln!("view: writing {}", path.display());
    }

    let started = Instant::now();
    while !stop.load(Ordering::Relaxed) && args.duration.is_none_or(|d| started.elapsed().as_secs_f64() < d) {
        let received = bridge.poll(&mut scene)?;
        while let Ok(s) = subscriptions.try_recv() {
            scene.resend(s.channel, s.sink);
        }
        scene.tick();
        if received == 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    scene.say(Level::Info, "stopping".into());
    if let Some(server) = server {
        server.stop().wait_blocking();
    }
    if let Some(mcap) = mcap {
        let path = mcap.finish()?;
        eprintln!("view: wrote {}", path.display());
    }
    Ok(())
}

/// Starts `mmae view` for the demo: recording to `mcap`, and serving on `listen` if given;
/// standard error goes to `logs/view.log`. Returns once it has subscribed.
pub fn start_for_demo(prefix: &str, mcap: &Path, listen: Option<SocketAddr>, logs: &Path) -> Result<Daemon> {
    let exe = std::env::current_exe().context("finding the mmae executable")?;
    let mut args: Vec<std::ffi::OsString> =
        vec!["view".into(), "--service-prefix".into(), prefix.into(), "--mcap".into(), mcap.into()];
    match listen {
        Some(address) => args.extend(["--listen".into(), address.to_string().into()]),
        None => args.push("--no-server".into()),
    }
    let mut process = Daemon::start("view", &exe, &args, logs).context("starting mmae view")?;
    let log_path = process.log.clone();
    // Subscribed before the daemons start, so the log has their first messages.
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        if text.contains("view: subscribed") && (listen.is_none() || text.contains("view: serving")) {
            return Ok(process);
        }
        if let Some(status) = process.exited() {
            bail!("mmae view exited ({status}): {}", text.trim());
        }
        if Instant::now() > deadline {
            process.terminate(Duration::from_secs(1));
            bail!("mmae view did not start within 10 s (see {})", log_path.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
