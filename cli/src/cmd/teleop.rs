//! `mmae teleop`: drive the robot from the keyboard, publishing commands as the controller does.

use std::io::{BufRead, IsTerminal, Write};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use mmae_ipc::{ControlMode, Services, VelocityCommand, monotonic_now_ns, node_names, open_cmd_vel};

/// Drives the robot from the keyboard in a terminal: the velocity commands go out on the
/// iceoryx2 service mmae/cmd_vel ten times a second, exactly as the controller's do, so the
/// motor bridge and its watchdog treat them the same way. Do not run the controller at the same
/// time.
///
/// Keys: Up/W faster, Down/S slower (or backwards), Left/A turn left, Right/D turn right, each by
/// one speed step; Space stops; +/- make the steps larger or smaller; Q, Esc or Ctrl-C quit (a
/// stop command is sent first).
///
/// When standard input is not a terminal, it reads one command a line instead, for scripts:
/// w, s, a, d, stop, `set LINEAR ANGULAR` (m/s, rad/s), quit.
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Fastest forward (and backward) speed, m/s.
    #[arg(long, default_value_t = 0.5)]
    max_linear: f32,
    /// Fastest turn, rad/s.
    #[arg(long, default_value_t = 1.0)]
    max_angular: f32,
    /// Linear speed step per key press, m/s.
    #[arg(long, default_value_t = 0.05)]
    linear_step: f32,
    /// Angular speed step per key press, rad/s.
    #[arg(long, default_value_t = 0.1)]
    angular_step: f32,
    /// Prefix of the iceoryx2 service names [default: none, the robot's services].
    #[arg(long)]
    service_prefix: Option<String>,
}

/// One key's meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Key {
    /// Faster forward.
    Faster,
    /// Slower, then backwards.
    Slower,
    /// More to the left.
    Left,
    /// More to the right.
    Right,
    /// Stop at once.
    Stop,
    /// Larger steps.
    BiggerSteps,
    /// Smaller steps.
    SmallerSteps,
    /// Set both velocities.
    Set(f32, f32),
    /// Stop and leave.
    Quit,
}

/// The commanded velocity and how keys change it.
#[derive(Debug, Clone, PartialEq)]
pub struct Teleop {
    /// Commanded forward velocity, m/s.
    pub linear_mps: f32,
    /// Commanded turn rate, rad/s.
    pub angular_rps: f32,
    max_linear: f32,
    max_angular: f32,
    linear_step: f32,
    angular_step: f32,
}

impl Teleop {
    /// Standing still, with these limits and steps.
    pub fn new(max_linear: f32, max_angular: f32, linear_step: f32, angular_step: f32) -> Self {
        Self { linear_mps: 0.0, angular_rps: 0.0, max_linear, max_angular, linear_step, angular_step }
    }

    /// Applies one key; `false` when it asks to quit (the velocities are then zero).
    pub fn apply(&mut self, key: Key) -> bool {
        match key {
            Key::Faster => self.linear_mps += self.linear_step,
            Key::Slower => self.linear_mps -= self.linear_step,
            Key::Left => self.angular_rps += self.angular_step,
            Key::Right => self.angular_rps -= self.angular_step,
            Key::Stop => (self.linear_mps, self.angular_rps) = (0.0, 0.0),
            Key::BiggerSteps => {
                self.linear_step = (self.linear_step * 2.0).min(self.max_linear);
                self.angular_step = (self.angular_step * 2.0).min(self.max_angular);
            }
            Key::SmallerSteps => {
                self.linear_step = (self.linear_step / 2.0).max(0.005);
                self.angular_step = (self.angular_step / 2.0).max(0.01);
            }
            Key::Set(v, w) => (self.linear_mps, self.angular_rps) = (v, w),
            Key::Quit => {
                (self.linear_mps, self.angular_rps) = (0.0, 0.0);
                return false;
            }
        }
        self.linear_mps = clean(self.linear_mps).clamp(-self.max_linear, self.max_linear);
        self.angular_rps = clean(self.angular_rps).clamp(-self.max_angular, self.max_angular);
        true
    }

    /// One status line for the terminal.
    pub fn describe(&self) -> String {
        format!(
            "linear {:+.2} m/s (max {:.2}, step {:.3})  angular {:+.2} rad/s (max {:.2}, step {:.3})",
            self.linear_mps, self.max_linear, self.linear_step, self.angular_rps, self.max_angular, self.angular_step
        )
    }
}

/// Rounds away the float dust of repeated steps, so a stop by steps is an exact zero.
fn clean(v: f32) -> f32 {
    let r = (v * 1000.0).round() / 1000.0;
    if r.is_finite() { r } else { 0.0 }
}

/// Parses a script line (non-terminal input).
pub fn parse_line(line: &str) -> Result<Option<Key>, String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let key = match words.as_slice() {
        [] => return Ok(None),
        ["w"] | ["up"] => Key::Faster,
        ["s"] | ["down"] => Key::Slower,
        ["a"] | ["left"] => Key::Left,
        ["d"] | ["right"] => Key::Right,
        ["stop"] | ["space"] | [" "] => Key::Stop,
        ["+"] => Key::BiggerSteps,
        ["-"] => Key::SmallerSteps,
        ["q"] | ["quit"] => Key::Quit,
        ["set", v, w] => {
            let v: f32 = v.parse().map_err(|_| format!("set: {v:?} is not a linear velocity in m/s"))?;
            let w: f32 = w.parse().map_err(|_| format!("set: {w:?} is not an angular velocity in rad/s"))?;
            Key::Set(v, w)
        }
        _ => return Err(format!("unknown command {line:?}: w, s, a, d, stop, +, -, set LINEAR ANGULAR, quit")),
    };
    Ok(Some(key))
}

fn key_of(event: &crossterm::event::KeyEvent) -> Option<Key> {
    use crossterm::event::{KeyCode, KeyModifiers};
    if event.modifiers.contains(KeyModifiers::CONTROL) && event.code == KeyCode::Char('c') {
        return Some(Key::Quit);
    }
    Some(match event.code {
        KeyCode::Up | KeyCode::Char('w') | KeyCode::Char('W') => Key::Faster,
        KeyCode::Down | KeyCode::Char('s') | KeyCode::Char('S') => Key::Slower,
        KeyCode::Left | KeyCode::Char('a') | KeyCode::Char('A') => Key::Left,
        KeyCode::Right | KeyCode::Char('d') | KeyCode::Char('D') => Key::Right,
        KeyCode::Char(' ') => Key::Stop,
        KeyCode::Char('+') | KeyCode::Char('=') => Key::BiggerSteps,
        KeyCode::Char('-') => Key::SmallerSteps,
        KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => Key::Quit,
        _ => return None,
    })
}

/// Restores the terminal when teleop ends, however it ends.
struct RawMode;

impl RawMode {
    fn enter() -> Result<Self> {
        crossterm::terminal::enable_raw_mode().context("switching the terminal to raw mode")?;
        Ok(RawMode)
    }
}

impl Drop for RawMode {
    fn drop(&mut self) {
        let _ = crossterm::terminal::disable_raw_mode();
    }
}

pub fn run(args: Args) -> Result<()> {
    for (name, v) in [
        ("--max-linear", args.max_linear),
        ("--max-angular", args.max_angular),
        ("--linear-step", args.linear_step),
        ("--angular-step", args.angular_step),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name} must be a positive number, got {v}");
        }
    }
    let services = match &args.service_prefix {
        Some(prefix) => Services::new(prefix).context("the service prefix")?,
        None => Services::production(),
    };
    let node = mmae_ipc::create_node(Some(node_names::TELEOP))?;
    let publisher =
        open_cmd_vel(&node, &services).context("opening mmae/cmd_vel")?.publisher().context("the command publisher")?;
    let mut teleop = Teleop::new(args.max_linear, args.max_angular, args.linear_step, args.angular_step);
    let interactive = std::io::stdin().is_terminal();
    let lines = if interactive { None } else { Some(lines_from_stdin()?) };
    let _raw = if interactive { Some(RawMode::enter()?) } else { None };
    let mut err = std::io::stderr();
    if interactive {
        write!(
            err,
            "teleop on {}: arrows/WASD drive, space stops, +/- steps, q quits\r\n",
            services.cmd_vel().data.as_str()
        )?;
    } else {
        eprintln!("teleop on {}: reading commands from standard input", services.cmd_vel().data.as_str());
    }
    let period = Duration::from_millis(100);
    let mut next = Instant::now();
    let mut seq = 0u64;
    let mut running = true;
    while running {
        // Take every key that arrives before the next command is due.
        loop {
            let now = Instant::now();
            if now >= next {
                break;
            }
            let key = match &lines {
                Some(rx) => match rx.recv_timeout(next - now) {
                    Ok(line) => match parse_line(&line) {
                        Ok(key) => key,
                        Err(e) => {
                            eprintln!("{e}");
                            None
                        }
                    },
                    Err(mpsc::RecvTimeoutError::Timeout) => None,
                    // End of the script: stop and leave, never keep driving unattended.
                    Err(mpsc::RecvTimeoutError::Disconnected) => Some(Key::Quit),
                },
                None => {
                    if crossterm::event::poll(next - now)?
                        && let crossterm::event::Event::Key(event) = crossterm::event::read()?
                        && event.kind != crossterm::event::KeyEventKind::Release
                    {
                        key_of(&event)
                    } else {
                        None
                    }
                }
            };
            if let Some(key) = key {
                running = teleop.apply(key);
                if interactive {
                    write!(err, "\r\x1b[2K{}", teleop.describe())?;
                } else {
                    eprintln!("{}", teleop.describe());
                }
                if !running {
                    break;
                }
            }
        }
        next += period;
        seq += 1;
        let now_ns = monotonic_now_ns();
        let command = if running {
            VelocityCommand::new(now_ns, seq, teleop.linear_mps, teleop.angular_rps, ControlMode::Teleop)
        } else {
            VelocityCommand::stop(now_ns, seq, ControlMode::Teleop)
        };
        publisher.send(&command).context("publishing the command")?;
    }
    if interactive {
        write!(err, "\r\nstopped\r\n")?;
    } else {
        eprintln!("stopped");
    }
    Ok(())
}

fn lines_from_stdin() -> Result<mpsc::Receiver<String>> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new().name("teleop-input".into()).spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    })?;
    Ok(rx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_step_clamp_and_stop_exactly() {
        let mut t = Teleop::new(0.5, 1.0, 0.05, 0.1);
        for _ in 0..3 {
            t.apply(Key::Faster);
        }
        assert_eq!(t.linear_mps, 0.15);
        for _ in 0..3 {
            t.apply(Key::Slower);
        }
        assert_eq!(t.linear_mps, 0.0, "stepping back down lands on an exact zero");
        for _ in 0..30 {
            t.apply(Key::Left);
        }
        assert_eq!(t.angular_rps, 1.0, "clamped to the limit");
        t.apply(Key::Set(2.0, -3.0));
        assert_eq!((t.linear_mps, t.angular_rps), (0.5, -1.0));
        t.apply(Key::Stop);
        assert_eq!((t.linear_mps, t.angular_rps), (0.0, 0.0));
        t.apply(Key::Faster);
        assert!(!t.apply(Key::Quit));
        assert_eq!((t.linear_mps, t.angular_rps), (0.0, 0.0));
    }

    #[test]
    fn script_lines_parse() {
        assert_eq!(parse_line("w"), Ok(Some(Key::Faster)));
        assert_eq!(parse_line("  "), Ok(None));
        assert_eq!(parse_line("set 0.3 -0.2"), Ok(Some(Key::Set(0.3, -0.2))));
        assert!(parse_line("set fast 0").unwrap_err().contains("linear velocity"));
        assert!(parse_line("jump").unwrap_err().contains("unknown command"));
    }
}
