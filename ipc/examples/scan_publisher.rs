//! Publishes synthetic LMS200 scans of a 2 m wide corridor, as the laser driver would.
//!
//! ```sh
//! cargo run -p mmae-ipc --example scan_publisher -- --prefix demo --rate-hz 10 --count 50
//! ```
//!
//! Stops after `--count` scans (0: never) or on Ctrl-C.

use std::time::Duration;

use iceoryx2::prelude::*;
use mmae_ipc::{LaserScan, Services, monotonic_now_ns, open_scan, publish_scan, scan_flags};

struct Args {
    prefix: String,
    rate_hz: f64,
    count: u64,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args { prefix: String::new(), rate_hz: 10.0, count: 0 };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--prefix" => args.prefix = value()?,
            "--rate-hz" => {
                args.rate_hz = value()?.parse().map_err(|e| format!("--rate-hz: {e}"))?;
                if !(args.rate_hz > 0.0 && args.rate_hz <= 1000.0) {
                    return Err("--rate-hz must be in (0, 1000]".into());
                }
            }
            "--count" => args.count = value()?.parse().map_err(|e| format!("--count: {e}"))?,
            "--help" | "-h" => {
                return Err("usage: scan_publisher [--prefix P] [--rate-hz HZ (10)] [--count N (0: forever)]".into());
            }
            other => return Err(format!("unknown argument {other:?}; try --help")),
        }
    }
    Ok(args)
}

/// The scan of a robot on the centre line of a corridor 2 m wide, facing along it: the walls are
/// 1 m to either side, straight ahead there is nothing within range.
fn corridor_scan(stamp_ns: u64, seq: u64) -> LaserScan {
    let mut scan = LaserScan::new_lms200(stamp_ns, seq);
    for i in 0..LaserScan::BEAMS {
        let angle = scan.beam_angle_rad(i).unwrap_or(0.0);
        let to_wall = 1.0 / angle.sin().abs();
        scan.ranges_m[i] = if to_wall <= scan.range_max_m { to_wall } else { f32::INFINITY };
    }
    scan.flags |= scan_flags::FROM_EMULATOR;
    scan.recount_invalid();
    scan
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args().map_err(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    })?;
    let services = Services::new(&args.prefix)?;
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let topic = open_scan(&node, &services)?;
    let publisher = topic.publisher()?;

    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let tick = waitset.attach_interval(Duration::from_secs_f64(1.0 / args.rate_hz))?;
    println!("publishing on {} at {} Hz", topic.names().data, args.rate_hz);

    let mut seq = 0u64;
    let mut failure = None;
    waitset.wait_and_process(|id| {
        if id.has_event_from(&tick) {
            seq += 1;
            let scan = corridor_scan(monotonic_now_ns(), seq);
            match publish_scan(&publisher, &scan) {
                Ok(reached) => println!("scan {seq}: {} invalid beams, {reached} subscribers", scan.invalid_beams),
                Err(e) => {
                    failure = Some(e);
                    return CallbackProgression::Stop;
                }
            }
            if args.count != 0 && seq >= args.count {
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })?;
    match failure {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}
