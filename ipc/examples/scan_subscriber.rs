//! Prints the scans on `mmae/scan` (under `--prefix`), and says so when none come.
//!
//! ```sh
//! cargo run -p mmae-ipc --example scan_subscriber -- --prefix demo --count 10
//! ```
//!
//! Stops after `--count` scans (0: never) or on Ctrl-C.

use std::time::Duration;

use iceoryx2::prelude::*;
use mmae_ipc::{LaserScan, Services, monotonic_now_ns, open_scan, scan_flags};

struct Args {
    prefix: String,
    count: u64,
    deadline: Duration,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args { prefix: String::new(), count: 0, deadline: Duration::from_millis(500) };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--prefix" => args.prefix = value()?,
            "--count" => args.count = value()?.parse().map_err(|e| format!("--count: {e}"))?,
            "--deadline-ms" => {
                let ms: u64 = value()?.parse().map_err(|e| format!("--deadline-ms: {e}"))?;
                if ms == 0 {
                    return Err("--deadline-ms must be positive".into());
                }
                args.deadline = Duration::from_millis(ms);
            }
            "--help" | "-h" => {
                return Err(
                    "usage: scan_subscriber [--prefix P] [--count N (0: forever)] [--deadline-ms MS (500)]".into()
                );
            }
            other => return Err(format!("unknown argument {other:?}; try --help")),
        }
    }
    Ok(args)
}

fn describe(scan: &LaserScan) -> String {
    let nearest =
        scan.ranges_m.iter().enumerate().filter(|&(_, &r)| scan.is_valid_range(r)).min_by(|a, b| a.1.total_cmp(b.1));
    let nearest = match nearest {
        Some((i, r)) => format!("{r:.2} m at {:+.0} deg", scan.beam_angle_rad(i).unwrap_or(0.0).to_degrees()),
        None => "none".to_string(),
    };
    let age_ms = monotonic_now_ns().saturating_sub(scan.stamp_ns) as f64 / 1e6;
    format!(
        "scan {} age {age_ms:.3} ms: nearest {nearest}, ahead {:.2} m, {} invalid, flags {}",
        scan.seq,
        scan.ranges_m[LaserScan::BEAMS / 2],
        scan.invalid_beams,
        scan_flags::display(scan.flags)
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args().map_err(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    })?;
    let services = Services::new(&args.prefix)?;
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let topic = open_scan(&node, &services)?;
    let subscriber = topic.subscriber()?;

    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    // Wakes for every notification, and once per deadline without one.
    let guard = waitset.attach_deadline(&subscriber, args.deadline)?;
    println!("waiting for scans on {}", topic.names().data);

    let mut received = 0u64;
    let mut failure: Option<Box<dyn std::error::Error>> = None;
    waitset.wait_and_process(|id| {
        if id.has_missed_deadline(&guard) {
            println!("no scan for {} ms", args.deadline.as_millis());
        }
        if id.has_event_from(&guard)
            && let Err(e) = subscriber.take_events()
        {
            failure = Some(e.into());
            return CallbackProgression::Stop;
        }
        // A late start may find the history scan without any notification: always look.
        loop {
            match subscriber.receive() {
                Ok(Some(scan)) => {
                    println!("{}", describe(&scan));
                    received += 1;
                    if args.count != 0 && received >= args.count {
                        return CallbackProgression::Stop;
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    failure = Some(e.into());
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    })?;
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
