//! The emulator's reports (one JSON object a line on its standard output), read on a thread
//! of their own and kept in order, so callers can wait for an event after a mark.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, mpsc};
use std::time::{Duration, Instant};

use serde_json::Value;

/// The reports so far, shared with the thread that reads them.
///
/// Positions ([`mark`](Reports::mark)) count every report since the start, so they stay valid
/// after [`forget_before`](Reports::forget_before) drops old ones (a long soak keeps only what
/// it still looks at).
#[derive(Clone)]
pub struct Reports {
    shared: Arc<(Mutex<Log>, Condvar)>,
}

struct Log {
    /// Position of `kept[0]`.
    first: usize,
    kept: VecDeque<Value>,
    /// Where new reports go instead, once [`Reports::take_channel`] was called.
    forward: Option<mpsc::Sender<Value>>,
    ended: bool,
}

impl Reports {
    /// Starts reading JSON lines from `output` (lines that are not JSON are skipped).
    pub fn read_from(output: impl Read + Send + 'static) -> Reports {
        let reports = Reports {
            shared: Arc::new((
                Mutex::new(Log { first: 0, kept: VecDeque::new(), forward: None, ended: false }),
                Condvar::new(),
            )),
        };
        let sink = reports.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(output).lines() {
                let Ok(line) = line else { break };
                if let Ok(value) = serde_json::from_str::<Value>(&line) {
                    sink.push(value);
                }
            }
            sink.log().ended = true;
            sink.shared.1.notify_all();
        });
        reports
    }

    fn log(&self) -> MutexGuard<'_, Log> {
        // A reader that panicked holding the lock left whole reports only.
        self.shared.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn push(&self, value: Value) {
        let mut log = self.log();
        match &log.forward {
            Some(tx) => {
                let _ = tx.send(value);
            }
            None => log.kept.push_back(value),
        }
        drop(log);
        self.shared.1.notify_all();
    }

    /// From now on new reports go to the returned channel and are no longer kept (for a
    /// consumer that reads them all, such as the demo's display).
    pub fn take_channel(&self) -> mpsc::Receiver<Value> {
        let (tx, rx) = mpsc::channel();
        let mut log = self.log();
        if !log.ended {
            log.forward = Some(tx);
        }
        rx
    }

    /// The position after the newest report: a later [`wait_for_after`](Self::wait_for_after)
    /// sees only what came after it.
    pub fn mark(&self) -> usize {
        let log = self.log();
        log.first + log.kept.len()
    }

    /// Whether the emulator's output has ended (it exited).
    pub fn ended(&self) -> bool {
        self.log().ended
    }

    /// The first report at or after position `from` that satisfies `want`, waiting up to
    /// `timeout` for it.
    pub fn wait_for_after(&self, from: usize, timeout: Duration, want: impl Fn(&Value) -> bool) -> Option<Value> {
        let deadline = Instant::now() + timeout;
        let mut log = self.log();
        let mut next = from;
        loop {
            let start = next.saturating_sub(log.first);
            if let Some(v) = log.kept.iter().skip(start).find(|v| want(v)) {
                return Some(v.clone());
            }
            next = log.first + log.kept.len();
            if log.ended {
                return None;
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            log = self.shared.1.wait_timeout(log, left).unwrap_or_else(|e| e.into_inner()).0;
        }
    }

    /// Every report kept, oldest first.
    pub fn all(&self) -> Vec<Value> {
        self.log().kept.iter().cloned().collect()
    }

    /// The reports kept from position `from` on.
    pub fn since(&self, from: usize) -> Vec<Value> {
        let log = self.log();
        log.kept.iter().skip(from.saturating_sub(log.first)).cloned().collect()
    }

    /// The newest kept report satisfying `want`.
    pub fn last(&self, want: impl Fn(&Value) -> bool) -> Option<Value> {
        self.log().kept.iter().rev().find(|v| want(v)).cloned()
    }

    /// Drops the reports before position `mark`.
    pub fn forget_before(&self, mark: usize) {
        let mut log = self.log();
        while log.first < mark && log.kept.pop_front().is_some() {
            log.first += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_are_kept_in_order_and_found_after_a_mark() {
        let input = b"{\"n\":1}\nnot json\n{\"n\":2}\n{\"n\":3}\n".to_vec();
        let reports = Reports::read_from(std::io::Cursor::new(input));
        let third = reports.wait_for_after(0, Duration::from_secs(5), |v| v["n"] == 3).unwrap();
        assert_eq!(third["n"], 3);
        assert_eq!(reports.mark(), 3);
        assert!(reports.wait_for_after(1, Duration::from_secs(5), |v| v["n"] == 1).is_none(), "1 is before 1");
        reports.forget_before(2);
        assert_eq!(reports.all(), vec![serde_json::json!({"n": 3})]);
        assert_eq!(reports.since(0).len(), 1);
        assert_eq!(reports.mark(), 3, "positions survive forgetting");
        assert!(reports.ended());
        // The output ended: waiting for more returns at once.
        let t = Instant::now();
        assert!(reports.wait_for_after(3, Duration::from_secs(5), |_| true).is_none());
        assert!(t.elapsed() < Duration::from_secs(1));
    }

    #[test]
    fn a_waiter_wakes_when_the_report_arrives() {
        let (reader, mut writer) = std::io::pipe().unwrap();
        let reports = Reports::read_from(reader);
        let mark = reports.mark();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            std::io::Write::write_all(&mut writer, b"{\"event\":\"commanded\"}\n").unwrap();
        });
        let got = reports.wait_for_after(mark, Duration::from_secs(5), |v| v["event"] == "commanded");
        assert!(got.is_some());
        t.join().unwrap();
    }

    #[test]
    fn a_taken_channel_gets_the_new_reports() {
        let (reader, mut writer) = std::io::pipe().unwrap();
        let reports = Reports::read_from(reader);
        let rx = reports.take_channel();
        std::io::Write::write_all(&mut writer, b"{\"n\":7}\n").unwrap();
        assert_eq!(rx.recv_timeout(Duration::from_secs(5)).unwrap()["n"], 7);
        assert!(reports.all().is_empty());
    }
}
