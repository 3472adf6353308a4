//! Runs an [`Emulator`] in real time: the loop of `mmae emulate`.
//!
//! The loop wakes every millisecond (the base moves less than a millimetre in that time), and
//! in between exactly when a telegram's last byte is due or the scanner's next telegram starts,
//! so bytes reach the ptys at their line time to within the scheduler's wake-up latency. It
//! reads control commands that a reader thread takes from standard input, steps the emulator on
//! the monotonic clock and prints its reports as JSON lines.

use std::io::{self, BufRead, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use mmae_ipc::clock::Clock;
use serde_json::Value;

use super::{Control, Emulator, Report};

/// The longest sleep of the loop, seconds.
const TICK_S: f64 = 0.001;

/// How long and how chatty the run is.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Seconds between status reports.
    pub status_period_s: f64,
    /// Stop after this many seconds; `None`: run until told to stop.
    pub duration_s: Option<f64>,
    /// Stop at the first collision.
    pub stop_on_collision: bool,
}

/// Why the run ended, and the last status.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// `quit`, `signal`, `duration` or `collision`.
    pub reason: &'static str,
    /// The status at the end.
    pub status: Value,
}

/// Runs until `stop` is raised, `quit` arrives on `control`, the duration passes or (if asked)
/// the robot collides. Reports go to `out`, one JSON line each.
pub fn run<C: Clock>(
    emulator: &mut Emulator,
    options: RunOptions,
    clock: &C,
    control: &mpsc::Receiver<String>,
    stop: &AtomicBool,
    out: &mut dyn Write,
) -> io::Result<RunSummary> {
    run_observed(emulator, options, clock, control, stop, out, &mut |_, _| {})
}

/// [`run`], calling `observe` with the emulator and the clock's time after every step, for
/// outputs of the caller's own (the ground truth on iceoryx2).
pub fn run_observed<C: Clock>(
    emulator: &mut Emulator,
    options: RunOptions,
    clock: &C,
    control: &mpsc::Receiver<String>,
    stop: &AtomicBool,
    out: &mut dyn Write,
    observe: &mut dyn FnMut(&Emulator, u64),
) -> io::Result<RunSummary> {
    let start_ns = clock.now_ns();
    emulator.set_mono_origin_ns(start_ns);
    let elapsed = |now_ns: u64| now_ns.saturating_sub(start_ns) as f64 * 1e-9;
    writeln!(out, "{}", Report::Ready(emulator.endpoints()).to_json_line(start_ns))?;
    out.flush()?;
    let mut reports = Vec::new();
    let mut next_status_s = 0.0;
    let reason = loop {
        let now_ns = clock.now_ns();
        let now_s = elapsed(now_ns);
        if stop.load(Ordering::Relaxed) {
            break "signal";
        }
        let mut quit = false;
        while let Ok(line) = control.try_recv() {
            if line.trim().is_empty() {
                continue;
            }
            let reply = match Control::parse(&line) {
                Ok(command) => {
                    quit |= command == Control::Quit;
                    emulator.control(&command, now_s)
                }
                Err(e) => Report::Reply(serde_json::json!({"ok": false, "error": e, "line": line.trim()})),
            };
            writeln!(out, "{}", reply.to_json_line(now_ns))?;
        }
        if quit {
            break "quit";
        }
        emulator.step(now_s, &mut reports);
        observe(emulator, now_ns);
        let collided = reports.iter().any(|r| matches!(r, Report::Event(v) if v["event"] == "collision"));
        for report in reports.drain(..) {
            writeln!(out, "{}", report.to_json_line(now_ns))?;
        }
        if now_s >= next_status_s {
            next_status_s = now_s + options.status_period_s.max(0.01);
            writeln!(out, "{}", Report::Status(emulator.status(now_s)).to_json_line(now_ns))?;
        }
        out.flush()?;
        if collided && options.stop_on_collision {
            break "collision";
        }
        if options.duration_s.is_some_and(|d| now_s >= d) {
            break "duration";
        }
        let now_s = elapsed(clock.now_ns());
        let next_s = emulator.next_event_s(now_s).map_or(now_s + TICK_S, |t| t.min(now_s + TICK_S));
        std::thread::sleep(Duration::from_secs_f64((next_s - now_s).clamp(0.0, TICK_S)));
    };
    let now_ns = clock.now_ns();
    let status = emulator.status(elapsed(now_ns));
    let mut last = status.clone();
    last["reason"] = reason.into();
    writeln!(out, "{}", Report::Status(last).to_json_line(now_ns))?;
    out.flush()?;
    Ok(RunSummary { reason, status })
}

/// Reads standard input on a thread and hands each line over. When the input ends (started
/// with `</dev/null`, or the parent closed it) the emulator simply runs on.
pub fn control_from_stdin() -> io::Result<mpsc::Receiver<String>> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new().name("control-input".into()).spawn(move || {
        for line in io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    })?;
    Ok(rx)
}
