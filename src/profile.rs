//! Stage timing for `rangesim bench --verbose`: named spans add their wall time to a global
//! table while profiling is on, and cost one relaxed atomic load while it is off.
//!
//! GPU work is asynchronous, so while profiling is on each compute dispatch waits for the
//! queue to drain: a pass's time is then its own, at the cost of the overlap between passes.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

static ENABLED: AtomicBool = AtomicBool::new(false);
static TABLE: Mutex<Vec<(String, Duration, u64)>> = Mutex::new(Vec::new());

/// Turns profiling on or off; turning it on clears the table.
pub fn enable(on: bool) {
    if on {
        take();
    }
    ENABLED.store(on, Ordering::Relaxed);
}

/// True while profiling is on.
pub fn enabled() -> bool {
    ENABLED.load(Ordering::Relaxed)
}

/// A running span: its time is added under its name when it is dropped.
pub struct Span {
    name: &'static str,
    detail: Option<String>,
    start: Option<Instant>,
}

/// Starts a span named `name` (a no-op while profiling is off).
pub fn span(name: &'static str) -> Span {
    Span { name, detail: None, start: enabled().then(Instant::now) }
}

/// Starts a span named `name: detail` (the detail is only formatted while profiling is on).
pub fn span_with(name: &'static str, detail: impl FnOnce() -> String) -> Span {
    let on = enabled();
    Span { name, detail: on.then(detail), start: on.then(Instant::now) }
}

impl Drop for Span {
    fn drop(&mut self) {
        let Some(start) = self.start else { return };
        let elapsed = start.elapsed();
        let key = match self.detail.take() {
            Some(d) => format!("{}: {d}", self.name),
            None => self.name.to_string(),
        };
        let mut table = TABLE.lock().unwrap_or_else(|e| e.into_inner());
        match table.iter_mut().find(|(k, _, _)| *k == key) {
            Some(row) => {
                row.1 += elapsed;
                row.2 += 1;
            }
            None => table.push((key, elapsed, 1)),
        }
    }
}

/// The table so far, in first-seen order: (stage, seconds, calls); clears it.
pub fn take() -> Vec<(String, f64, u64)> {
    let mut table = TABLE.lock().unwrap_or_else(|e| e.into_inner());
    std::mem::take(&mut *table).into_iter().map(|(k, d, n)| (k, d.as_secs_f64(), n)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_add_up_only_while_enabled() {
        enable(true);
        for _ in 0..3 {
            let _s = span("stage a");
            std::thread::sleep(Duration::from_millis(2));
        }
        drop(span_with("stage b", || "detail".into()));
        enable(false);
        drop(span("stage c"));
        let t = take();
        let a = t.iter().find(|r| r.0 == "stage a").expect("stage a recorded");
        assert_eq!(a.2, 3);
        assert!(a.1 >= 0.006, "three 2 ms sleeps: {} s", a.1);
        assert!(t.iter().any(|r| r.0 == "stage b: detail" && r.2 == 1));
        assert!(!t.iter().any(|r| r.0 == "stage c"), "nothing is recorded while disabled");
    }
}
