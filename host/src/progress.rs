//! A progress bar for simulated runs that last more than a moment, on a terminal only.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::cell::{Cell, RefCell};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Shown only after this much wall time, so quick runs print nothing.
const SHOW_AFTER: Duration = Duration::from_millis(400);

pub struct Progress {
    enabled: bool,
    total: Option<Duration>,
    started: Instant,
    bar: RefCell<Option<ProgressBar>>,
    calls: Cell<u32>,
}

impl Progress {
    pub fn new(wanted: bool, total: Option<Duration>) -> Progress {
        Progress {
            enabled: wanted && std::io::stderr().is_terminal(),
            total,
            started: Instant::now(),
            bar: RefCell::new(None),
            calls: Cell::new(0),
        }
    }

    /// Called every tick with the simulated time; cheap unless a redraw is due.
    pub fn update(&self, time: f64) {
        if !self.enabled {
            return;
        }
        let calls = self.calls.get().wrapping_add(1);
        self.calls.set(calls);
        if !calls.is_multiple_of(256) {
            return;
        }
        let mut bar = self.bar.borrow_mut();
        if bar.is_none() {
            if self.started.elapsed() < SHOW_AFTER {
                return;
            }
            let b = match self.total {
                Some(total) => ProgressBar::with_draw_target(Some(total.as_secs()), ProgressDrawTarget::stderr())
                    .with_style(
                        ProgressStyle::with_template(
                            "{spinner} simulated {pos}/{len} s [{bar:40}] {percent}% eta {eta}",
                        )
                        .expect("valid template")
                        .progress_chars("=> "),
                    ),
                None => ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr())
                    .with_style(ProgressStyle::with_template("{spinner} simulated {pos} s").expect("valid template")),
            };
            *bar = Some(b);
        }
        if let Some(b) = bar.as_ref() {
            b.set_position(time as u64);
        }
    }

    pub fn finish(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
}
