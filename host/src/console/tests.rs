//! The console without a terminal: updates in, keys in, requests out, and the screen read off a
//! `TestBackend`. (tests/tests/e2e/console.rs drives it against a real host, and in tmux.)

use super::app::{App, Confirm, Pane, Request, Status};
use super::demo::{fixture, host_info, scalar, value};
use super::model::{Freshness, Update};
use super::ui::screen_text;
use crate::net::protocol::Assignment;
use crate::pool::Quality;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use std::time::{Duration, Instant};

pub fn key(code: KeyCode) -> KeyEvent {
    KeyEvent::new(code, KeyModifiers::NONE)
}

fn type_text(app: &mut App, text: &str) -> Vec<Request> {
    text.chars().flat_map(|c| app.on_key(key(KeyCode::Char(c)))).collect()
}

/// The selected port of the `pi` instance whose name is `name`.
fn select_port(app: &mut App, name: &str) {
    app.focus = Pane::Ports;
    app.port_sel = 0;
    while app.selected_port().is_some_and(|(_, _, p)| p.name != name) {
        let before = app.port_sel;
        app.on_key(key(KeyCode::Down));
        assert_ne!(before, app.port_sel, "no port {name}");
    }
}

#[test]
fn the_screen_shows_loops_timing_ports_values_units_and_quality() {
    let now = Instant::now();
    let app = fixture(now);
    let screen = screen_text(&app, 110, 30, now);
    let line =
        |text: &str| screen.lines().find(|l| l.contains(text)).unwrap_or_else(|| panic!("no {text:?} in\n{screen}"));
    let main = line("demo/ctl");
    for cell in ["main", "auto", "8 s", "42", "31 µs/44 µs/61 µs", "180 µs/420 µs"] {
        assert!(main.contains(cell), "{cell:?} not in {main:?}\n{screen}");
    }
    assert!(line("pi (pid) · loop main").contains("Ports") || screen.contains("pi (pid) · loop main · demo/ctl"));
    let kc = line("│kc ");
    assert!(kc.contains("param") && kc.contains("pi.kc") && kc.contains(" 3 ") && kc.contains("fresh"), "{kc}");
    let ki = line("│ki ");
    assert!(ki.contains("0.019") && ki.contains("1/s"), "{ki}");
    let y = line("│y ");
    assert!(y.contains("35.2") && y.contains("degC") && y.contains("in"), "{y}");
    assert!(line("│sp ").contains("35") && line("│sp ").contains("fresh"), "a held [variables] value stays fresh");
    // Inputs first, then outputs, then parameters.
    let order: Vec<usize> =
        ["│sp ", "│u ", "│kc "].iter().map(|t| screen.find(&line(t).to_string()).unwrap()).collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{screen}");
}

#[test]
fn values_go_stale_after_three_periods_and_bad_ones_show_bad() {
    let now = Instant::now();
    let mut app = fixture(now);
    let host = app.model.hosts[0].clone();
    assert_eq!(app.model.freshness(&host, "y", now + Duration::from_secs(23)), Freshness::Fresh);
    assert_eq!(app.model.freshness(&host, "y", now + Duration::from_secs(25)), Freshness::Stale, "3 × 8 s");
    assert_eq!(app.model.freshness(&host, "sp", now + Duration::from_secs(3600)), Freshness::Fresh, "held");
    app.apply(Update::Value { key: "multicon/demo/u".into(), value: scalar(1.0, 8.0, Quality::Bad) }, now);
    assert_eq!(app.model.freshness(&host, "u", now), Freshness::Bad);
    app.apply(Update::Value { key: "multicon/demo/u".into(), value: scalar(1.0, 8.0, Quality::Stale) }, now);
    assert_eq!(app.model.freshness(&host, "u", now), Freshness::Stale);
    assert_eq!(app.model.freshness(&host, "nothing", now), Freshness::Missing);
}

#[test]
fn typed_values_are_staged_and_sent_as_one_atomic_set() {
    let now = Instant::now();
    let mut app = fixture(now);
    select_port(&mut app, "kc");
    assert!(app.on_key(key(KeyCode::Enter)).is_empty());
    assert!(type_text(&mut app, "2.5").is_empty());
    assert!(screen_text(&app, 110, 30, now).contains("2.5▏"), "the typed text shows in the row");
    app.on_key(key(KeyCode::Enter));
    select_port(&mut app, "ki");
    app.on_key(key(KeyCode::Enter));
    type_text(&mut app, "0.05");
    app.on_key(key(KeyCode::Enter));
    // Typing kc again replaces its staged value.
    select_port(&mut app, "kc");
    app.on_key(key(KeyCode::Enter));
    type_text(&mut app, "2.75");
    app.on_key(key(KeyCode::Enter));
    let screen = screen_text(&app, 110, 30, now);
    assert!(screen.contains("staged: pi.ki = 0.05, pi.kc = 2.75"), "{screen}");
    assert!(screen.lines().any(|l| l.contains("│kc ") && l.contains("3 → 2.75")), "{screen}");
    let sent = app.on_key(key(KeyCode::Char('s')));
    let expected = vec![
        Assignment { param: "pi.ki".into(), value: "0.05".into() },
        Assignment { param: "pi.kc".into(), value: "2.75".into() },
    ];
    assert_eq!(sent, vec![Request::Set { system: "demo".into(), host: "ctl".into(), changes: expected }]);
    // The host refuses: the reason is shown and the staged changes are kept for another try.
    let reason = "host 'ctl' refused: pi.kc: kc must be finite, got NaN; nothing was changed";
    app.apply(Update::Reply { what: "set".into(), result: Err(reason.into()) }, now);
    assert_eq!(app.status, Status::Error(reason.into()));
    assert_eq!(app.staged.len(), 2);
    assert!(screen_text(&app, 110, 30, now).contains("refused: pi.kc: kc must be finite"));
    app.on_key(key(KeyCode::Char('s')));
    app.apply(Update::Reply { what: "set".into(), result: Ok("set pi.ki = 0.05, pi.kc = 2.75".into()) }, now);
    assert!(app.staged.is_empty(), "an accepted set clears the staged changes");
}

#[test]
fn outputs_cannot_be_edited_and_escape_cancels_an_edit() {
    let now = Instant::now();
    let mut app = fixture(now);
    select_port(&mut app, "u");
    app.on_key(key(KeyCode::Enter));
    assert!(app.editing.is_none());
    assert!(matches!(&app.status, Status::Error(e) if e.contains("pi.u is an output: only parameters can be set")));
    select_port(&mut app, "kc");
    app.on_key(key(KeyCode::Enter));
    type_text(&mut app, "9");
    app.on_key(key(KeyCode::Esc));
    assert!(app.editing.is_none() && app.staged.is_empty());
    assert!(app.on_key(key(KeyCode::Char('s'))).is_empty(), "nothing staged, nothing sent");
}

#[test]
fn modes_pause_resume_and_quit_with_confirmation() {
    let now = Instant::now();
    let mut app = fixture(now);
    let mode =
        |m: &str| Request::Mode { system: "demo".into(), host: "ctl".into(), loop_name: "main".into(), mode: m.into() };
    assert_eq!(app.on_key(key(KeyCode::Char('m'))), vec![mode("manual")], "the selected instance's loop");
    app.focus = Pane::Loops;
    assert_eq!(app.on_key(key(KeyCode::Char('a'))), vec![mode("auto")]);
    assert_eq!(app.on_key(key(KeyCode::Char('p'))), vec![Request::Pause { system: "demo".into(), host: "ctl".into() }]);
    assert_eq!(
        app.on_key(key(KeyCode::Char('r'))),
        vec![Request::Resume { system: "demo".into(), host: "ctl".into() }]
    );
    assert!(app.on_key(key(KeyCode::Char('Q'))).is_empty());
    assert_eq!(app.confirm, Some(Confirm::QuitHost { system: "demo".into(), host: "ctl".into() }));
    assert!(screen_text(&app, 110, 30, now).contains("End the run of host 'ctl' (system 'demo')?"));
    assert!(app.on_key(key(KeyCode::Char('n'))).is_empty(), "anything but y declines");
    app.on_key(key(KeyCode::Char('Q')));
    assert_eq!(app.on_key(key(KeyCode::Char('y'))), vec![Request::Quit { system: "demo".into(), host: "ctl".into() }]);
    assert!(!app.exit);
    // Leaving with staged changes asks first.
    select_port(&mut app, "kc");
    app.on_key(key(KeyCode::Enter));
    type_text(&mut app, "1");
    app.on_key(key(KeyCode::Enter));
    app.on_key(key(KeyCode::Char('q')));
    assert_eq!(app.confirm, Some(Confirm::Leave));
    app.on_key(key(KeyCode::Char('y')));
    assert!(app.exit);
}

#[test]
fn a_lost_host_is_shown_lost_with_stale_values_and_comes_back() {
    let now = Instant::now();
    let mut app = fixture(now);
    let later = now + Duration::from_secs(5);
    app.apply(Update::Hosts(vec![]), later);
    let screen = screen_text(&app, 110, 30, later + Duration::from_secs(7));
    assert!(screen.contains("demo/ctl LOST 7s"), "{screen}");
    assert!(screen.contains("1 host(s) lost"), "{screen}");
    let host = app.model.hosts[0].clone();
    assert_eq!(app.model.freshness(&host, "y", later), Freshness::Stale);
    app.apply(Update::Unreachable("cannot reach".into()), later);
    assert!(screen_text(&app, 110, 30, later + Duration::from_secs(3)).contains("DISCONNECTED for 3 s"));
    let (info, _) = host_info();
    app.apply(Update::Hosts(vec![info]), later + Duration::from_secs(4));
    value(&mut app, "y", 35.3, 8.0, later + Duration::from_secs(4));
    let screen = screen_text(&app, 110, 30, later + Duration::from_secs(4));
    assert!(!screen.contains("LOST") && screen.contains("connected"), "{screen}");
}

#[test]
fn trends_follow_picked_scalars() {
    let now = Instant::now();
    let mut app = fixture(now);
    select_port(&mut app, "y");
    app.on_key(key(KeyCode::Char('t')));
    select_port(&mut app, "u");
    app.on_key(key(KeyCode::Char('t')));
    for k in 1..=20 {
        let t = now + Duration::from_secs(k);
        value(&mut app, "y", 35.0 + (k as f64 / 3.0).sin(), 1.0, t);
        value(&mut app, "u", 50.0 + k as f64, 1.0, t);
    }
    assert_eq!(app.model.trends.len(), 2);
    assert_eq!(app.model.trends[0].points.len(), 20);
    let screen = screen_text(&app, 110, 34, now + Duration::from_secs(20));
    assert!(screen.contains("Trend (last 120 s)"), "{screen}");
    assert!(
        screen.contains('⠀') || screen.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)),
        "braille plot:\n{screen}"
    );
    assert!(screen.lines().any(|l| l.contains("│y ~")), "a followed port is marked");
    app.on_key(key(KeyCode::Char('t')));
    assert_eq!(app.model.trends.len(), 1, "t again stops following");
}

#[test]
fn every_size_draws_without_panicking_and_a_resize_redraws_the_whole_screen() {
    let now = Instant::now();
    let mut app = fixture(now);
    app.on_key(key(KeyCode::Char('Q')));
    for (w, h) in [(1, 1), (20, 5), (40, 12), (80, 24), (110, 30), (200, 60)] {
        let screen = screen_text(&app, w, h, now);
        assert_eq!(screen.lines().count(), h as usize);
    }
    let mut terminal = ratatui::Terminal::new(ratatui::backend::TestBackend::new(80, 24)).unwrap();
    terminal.draw(|f| super::ui::draw(f, &app, now)).unwrap();
    terminal.backend_mut().resize(120, 40);
    terminal.draw(|f| super::ui::draw(f, &app, now)).unwrap();
    let screen = super::ui::buffer_text(terminal.backend().buffer());
    assert_eq!(screen.lines().count(), 40);
    assert!(screen.lines().next().unwrap().contains("Multicon console"), "{screen}");
    assert!(screen.contains("End the run of host 'ctl'"), "{screen}");
}

#[test]
fn staged_changes_for_two_hosts_are_not_sent_as_one_set() {
    let now = Instant::now();
    let mut app = fixture(now);
    let (mut other, variables) = host_info();
    other.host = "ctl2".into();
    app.apply(Update::Hosts(vec![host_info().0, other]), now);
    app.apply(Update::Variables { system: "demo".into(), host: "ctl2".into(), variables }, now);
    select_port(&mut app, "kc");
    app.on_key(key(KeyCode::Enter));
    type_text(&mut app, "1");
    app.on_key(key(KeyCode::Enter));
    app.focus = Pane::Instances;
    app.on_key(key(KeyCode::Down));
    app.on_key(key(KeyCode::Down));
    assert_eq!(app.selected_task().map(|(h, t)| (h, t.instance.as_str())), Some((1, "pi")));
    select_port(&mut app, "kc");
    app.on_key(key(KeyCode::Enter));
    type_text(&mut app, "2");
    app.on_key(key(KeyCode::Enter));
    assert!(app.on_key(key(KeyCode::Char('s'))).is_empty());
    assert!(
        matches!(&app.status, Status::Error(e) if e.contains("span hosts demo/ctl and demo/ctl2")),
        "{:?}",
        app.status
    );
    let screen = screen_text(&app, 110, 34, now);
    assert!(screen.contains("demo/ctl2"), "both hosts are shown:\n{screen}");
}

/// The README's screenshot is this fixture drawn at 100×32: regenerate it with
/// `MULTICON_BLESS=1 cargo test -p multicon console::tests::readme`.
#[test]
fn readme_screenshot_is_the_fixture_as_drawn() {
    let now = Instant::now();
    let mut app = fixture(now);
    select_port(&mut app, "y");
    app.on_key(key(KeyCode::Char('t')));
    for k in 0..=60u64 {
        let t = now + Duration::from_secs(2 * k);
        let y = 35.0 + 0.8 * (1.0 - (-(k as f64) / 12.0).exp()) + 0.1 * (k as f64 / 2.0).sin();
        value(&mut app, "y", y, 8.0, t);
    }
    let shown = now + Duration::from_secs(120);
    for (name, v) in [("u", 52.5), ("pi.kc", 3.0), ("pi.ki", 0.019)] {
        value(&mut app, name, v, 8.0, shown);
    }
    select_port(&mut app, "kc");
    app.on_key(key(KeyCode::Enter));
    type_text(&mut app, "2.5");
    app.on_key(key(KeyCode::Enter));
    let screen = screen_text(&app, 100, 32, shown);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/console-screen.txt");
    if std::env::var_os("MULTICON_BLESS").is_some() {
        std::fs::write(&path, &screen).unwrap();
    }
    let saved = std::fs::read_to_string(&path).unwrap_or_default();
    assert_eq!(saved, screen, "docs/console-screen.txt is out of date: run with MULTICON_BLESS=1");
    let readme = std::fs::read_to_string(path.with_file_name("../README.md")).unwrap_or_default();
    assert!(readme.contains(screen.lines().nth(2).unwrap()), "README.md shows docs/console-screen.txt");
}
