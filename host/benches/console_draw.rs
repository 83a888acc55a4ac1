//! What a console redraw costs, to size the redraw cap (ratatui#1338: a redraw where most
//! cells change is CPU-heavy). Side by side in one run: (1) applying one new value to the model,
//! (2) drawing a 110×34 screen on a test backend after new values (the trend and the ports
//! change), (3) the same draw when nothing changed. The terminal's own cost (escape codes over
//! SSH) comes on top of (2) and is what the cap saves most.
//!
//! `cargo bench -p multicon --bench console_draw`

use criterion::{Criterion, criterion_group, criterion_main};
use multicon::console::demo::{fixture, value};
use multicon::console::ui::draw;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use std::hint::black_box;
use std::time::{Duration, Instant};

fn console(c: &mut Criterion) {
    let start = Instant::now();
    let mut app = fixture(start);
    // Follow y on the trend, with a full window of history.
    app.model.toggle_trend("multicon/demo/y", "y");
    for k in 0..600u64 {
        value(&mut app, "y", 35.0 + (k as f64 / 7.0).sin(), 1.0, start + Duration::from_millis(200 * k));
    }
    let mut terminal = Terminal::new(TestBackend::new(110, 34)).unwrap();
    let mut k = 600u64;
    c.bench_function("console: apply one value", |b| {
        b.iter(|| {
            k += 1;
            value(&mut app, "y", 35.0 + (k as f64 / 7.0).sin(), 1.0, start + Duration::from_millis(200 * k));
        })
    });
    c.bench_function("console: draw after new values (110x34)", |b| {
        b.iter(|| {
            k += 1;
            let now = start + Duration::from_millis(200 * k);
            for name in ["y", "u"] {
                value(&mut app, name, 35.0 + (k as f64 / 7.0).sin(), 1.0, now);
            }
            terminal.draw(|f| draw(f, &app, now)).unwrap();
            black_box(terminal.backend().buffer().area)
        })
    });
    let now = start + Duration::from_millis(200 * k);
    c.bench_function("console: draw with nothing changed (110x34)", |b| {
        b.iter(|| {
            terminal.draw(|f| draw(f, &app, now)).unwrap();
            black_box(terminal.backend().buffer().area)
        })
    });
}

criterion_group!(benches, console);
criterion_main!(benches);
