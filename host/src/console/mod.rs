//! `multicon console`: the operator's screen over the Zenoh operator protocol (the successor of
//! MULTICON's `sys_poc` and its `graph` task; docs/console.md).
//!
//! - [`model`]: what is known of the hosts, their values and the trends;
//! - [`app`]: focus, selection, editing, staged changes, confirmations; keys become requests;
//! - [`ui`]: draws the model on any ratatui backend (a `TestBackend` in tests);
//! - [`feed`]: the network thread (Zenoh client session, polls, subscription, requests);
//! - this module: the terminal and the loop that joins them, with redraws capped.

pub mod app;
pub mod demo;
pub mod feed;
pub mod model;
#[cfg(test)]
mod tests;
pub mod ui;

/// The key events the console takes (crossterm's, as ratatui re-exports them).
pub use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

use crate::duration::parse_duration;
use crate::net::operator::Target;
use app::App;
use clap::Args;
use model::{Model, Update};
use ratatui::crossterm::event::{self, Event, KeyEventKind};
use std::process::ExitCode;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct ConsoleArgs {
    #[command(flatten)]
    pub target: Target,
    /// The shortest time between two redraws that new data causes (keys redraw at once).
    #[arg(long, default_value = "250ms", value_parser = parse_duration)]
    pub refresh: Duration,
}

/// Redraw at least this often, so ages ("lost 12 s") move on while nothing arrives.
const IDLE_REDRAW: Duration = Duration::from_secs(1);

pub fn run(args: ConsoleArgs) -> ExitCode {
    let endpoint = args.target.connect.join(", ");
    for e in &args.target.connect {
        if let Err(e) = crate::settings::zenoh::check_endpoint(e) {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    let (tx, updates) = std::sync::mpsc::channel();
    let feed = feed::Feed::start(args.target.clone(), tx);
    let app = App::new(Model::new(&args.target.prefix, &endpoint, Instant::now()));
    let mut terminal = ratatui::init();
    let result = event_loop(&mut terminal, app, &updates, &feed, args.refresh);
    ratatui::restore();
    drop(feed);
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: the terminal: {e}");
            ExitCode::from(1)
        }
    }
}

/// Keys, updates and redraws until the operator leaves. A redraw follows a key at once, and new
/// data at most every `refresh`: ratatui redraws are CPU-heavy when most cells change, and a
/// console over SSH must not send a screen per value.
fn event_loop(
    terminal: &mut ratatui::DefaultTerminal,
    mut app: App,
    updates: &Receiver<Update>,
    feed: &feed::Feed,
    refresh: Duration,
) -> std::io::Result<()> {
    let mut last_draw: Option<Instant> = None;
    let mut data_changed = true;
    let mut key_pressed = false;
    while !app.exit {
        let now = Instant::now();
        let due = last_draw.map_or(now, |t| t + if data_changed { refresh } else { IDLE_REDRAW });
        if key_pressed || now >= due {
            terminal.draw(|frame| ui::draw(frame, &app, now))?;
            last_draw = Some(now);
            (data_changed, key_pressed) = (false, false);
        }
        let wait = due.saturating_duration_since(Instant::now()).clamp(Duration::from_millis(10), refresh);
        if event::poll(wait)? {
            match event::read()? {
                Event::Key(key) if key.kind == KeyEventKind::Press => {
                    for request in app.on_key(key) {
                        feed.send(request);
                    }
                    key_pressed = true;
                }
                // The next draw takes the new size (ratatui resizes its buffers in `draw`).
                Event::Resize(..) => key_pressed = true,
                _ => {}
            }
        }
        let now = Instant::now();
        while let Ok(update) = updates.try_recv() {
            data_changed |= app.apply(update, now);
        }
    }
    Ok(())
}
