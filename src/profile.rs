//! Stage timing for `rangesim bench --verbose` and `--profile`: named spans add their wall time
//! to a global table while profiling is on, and cost one relaxed atomic load while it is off.
//!
//! Spans nest on a thread: each row holds a stage's whole time and its own time (the whole less
//! the spans opened inside it on the same thread), so the own times of a thread's spans add up
//! to its wall time without counting anything twice. A *frame* span (a sensor's frame in
//! `render`) is a container: its own time is the part of the frame no stage inside it names,
//! which is what [`Table::named_share`] reports.
//!
//! GPU work is asynchronous, so while profiling is on each compute dispatch waits for the
//! queue to drain: a pass's time is then its own, at the cost of the overlap between passes.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

static ENABLED: AtomicBool = AtomicBool::new(false);
static TABLE: Mutex<Vec<Row>> = Mutex::new(Vec::new());
static MAIN: Mutex<Option<std::thread::ThreadId>> = Mutex::new(None);

thread_local! {
    /// Each open span of this thread, innermost last: the time of the spans closed inside it,
    /// and its stage when it is a frame span.
    static OPEN: RefCell<Vec<(Duration, Option<String>)>> = const { RefCell::new(Vec::new()) };
}

/// One stage of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// `name` or `name: detail`.
    pub stage: String,
    /// The stage of the innermost frame span it ran in on its thread, if any.
    pub frame_of: Option<String>,
    /// Whole time, seconds.
    pub total_s: f64,
    /// Own time (the whole less the stages inside it on its thread), seconds.
    pub self_s: f64,
    /// Times the stage ran.
    pub calls: u64,
    /// Whole time of the calls made outermost on the thread that turned profiling on, seconds.
    pub outer_s: f64,
    /// A frame span: its own time is time no stage names.
    pub frame: bool,
}

/// The profile of one operation: its rows in first-seen order.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub rows: Vec<Row>,
}

impl Table {
    /// The share of `wall_s` (the time of the operation on the thread that turned profiling
    /// on) that named stages account for: the wall less the time outside every outermost
    /// span and less the frame spans' own time.
    pub fn named_share(&self, wall_s: f64) -> f64 {
        let outer: f64 = self.rows.iter().map(|r| r.outer_s).sum();
        let unnamed: f64 =
            self.rows.iter().filter(|r| r.frame).map(|r| r.self_s).sum::<f64>() + (wall_s - outer).max(0.0);
        (1.0 - unnamed / wall_s.max(1e-12)).clamp(0.0, 1.0)
    }
}

/// Turns profiling on or off; turning it on clears the table and makes the calling thread the
/// one whose outermost spans [`Row::outer_s`] counts.
pub fn enable(on: bool) {
    if on {
        take();
        *MAIN.lock().unwrap_or_else(|e| e.into_inner()) = Some(std::thread::current().id());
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
    frame: bool,
}

fn key(name: &'static str, detail: Option<String>) -> String {
    match detail {
        Some(d) => format!("{name}: {d}"),
        None => name.to_string(),
    }
}

fn open(name: &'static str, detail: Option<String>, frame: bool) -> Span {
    let start = enabled();
    if start {
        let label = frame.then(|| key(name, detail.clone()));
        OPEN.with(|o| o.borrow_mut().push((Duration::ZERO, label)));
    }
    Span { name, detail, start: start.then(Instant::now), frame }
}

/// Starts a span named `name` (a no-op while profiling is off).
pub fn span(name: &'static str) -> Span {
    open(name, None, false)
}

/// Starts a span named `name: detail` (the detail is only formatted while profiling is on).
pub fn span_with(name: &'static str, detail: impl FnOnce() -> String) -> Span {
    open(name, enabled().then(detail), false)
}

/// Starts a frame span named `name: detail`, whose own time counts as unnamed.
pub fn frame_span(name: &'static str, detail: impl FnOnce() -> String) -> Span {
    open(name, enabled().then(detail), true)
}

impl Drop for Span {
    fn drop(&mut self) {
        let Some(start) = self.start else { return };
        let elapsed = start.elapsed();
        let (inner, outermost, frame_of) = OPEN.with(|o| {
            let mut o = o.borrow_mut();
            let inner = o.pop().map(|(d, _)| d).unwrap_or_default();
            if let Some((parent, _)) = o.last_mut() {
                *parent += elapsed;
            }
            (inner, o.is_empty(), o.iter().rev().find_map(|(_, label)| label.clone()))
        });
        let on_main = *MAIN.lock().unwrap_or_else(|e| e.into_inner()) == Some(std::thread::current().id());
        let stage = key(self.name, self.detail.take());
        let (total_s, self_s) = (elapsed.as_secs_f64(), elapsed.saturating_sub(inner).as_secs_f64());
        let outer_s = if outermost && on_main { total_s } else { 0.0 };
        let mut table = TABLE.lock().unwrap_or_else(|e| e.into_inner());
        match table.iter_mut().find(|r| r.stage == stage && r.frame_of == frame_of) {
            Some(row) => {
                row.total_s += total_s;
                row.self_s += self_s;
                row.outer_s += outer_s;
                row.calls += 1;
            }
            None => table.push(Row { stage, frame_of, total_s, self_s, calls: 1, outer_s, frame: self.frame }),
        }
    }
}

/// The table so far, in first-seen order; clears it.
pub fn take() -> Table {
    let mut table = TABLE.lock().unwrap_or_else(|e| e.into_inner());
    Table { rows: std::mem::take(&mut *table) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row<'a>(t: &'a Table, stage: &str) -> &'a Row {
        t.rows.iter().find(|r| r.stage == stage).unwrap_or_else(|| panic!("{stage} recorded: {t:?}"))
    }

    // One test, since the table is global.
    #[test]
    fn spans_nest_and_add_up_only_while_enabled() {
        enable(true);
        let wall = Instant::now();
        for _ in 0..3 {
            let _s = span("stage a");
            std::thread::sleep(Duration::from_millis(2));
        }
        drop(span_with("stage b", || "detail".into()));
        {
            let _f = frame_span("frame", || "camera".into());
            std::thread::sleep(Duration::from_millis(3));
            let _inner = span("inner");
            std::thread::sleep(Duration::from_millis(6));
        }
        std::thread::sleep(Duration::from_millis(4));
        let wall_s = wall.elapsed().as_secs_f64();
        enable(false);
        drop(span("stage c"));
        let t = take();
        let a = row(&t, "stage a");
        assert_eq!(a.calls, 3);
        assert!(a.total_s >= 0.006 && a.self_s == a.total_s && a.outer_s == a.total_s, "{a:?}");
        assert_eq!(row(&t, "stage b: detail").calls, 1);
        assert!(!t.rows.iter().any(|r| r.stage == "stage c"), "nothing is recorded while disabled");
        let (frame, inner) = (row(&t, "frame: camera"), row(&t, "inner"));
        assert!(frame.frame && !inner.frame);
        assert_eq!(inner.frame_of.as_deref(), Some("frame: camera"));
        assert_eq!(a.frame_of, None);
        assert!(inner.total_s >= 0.006 && inner.outer_s == 0.0, "{inner:?}");
        assert!((frame.total_s - frame.self_s - inner.total_s).abs() < 1e-9, "{frame:?} {inner:?}");
        assert!(frame.self_s >= 0.003 && frame.self_s < 0.006, "{frame:?}");
        // Unnamed: the frame's own 3 ms and the 4 ms outside every span, of about 19 ms.
        let unnamed = (1.0 - t.named_share(wall_s)) * wall_s;
        assert!((unnamed - frame.self_s - 0.004).abs() < 0.002, "unnamed {unnamed} s of {wall_s} s");
    }
}
