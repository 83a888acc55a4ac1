//! What drivers (network links, operator commands, process I/O) do to a running engine:
//! atomic parameter sets, writes of outside variables, and inputs of bad quality.

use multicon::engine::Engine;
use multicon::plan::ParamChange;
use multicon::pool::Quality;
use multicon_sdk::Mode;
use multicon_tests::build;

const CONFIG: &str = r#"
[variables]
a = 1.0
x = [1.0, 2.0]

[[instance]]
name = "s"
plugin = "sum"
alias = { a = "a", y = "out" }

[[instance]]
name = "p"
plugin = "probe"
alias = { x = "x", steps = "steps" }

[[loop]]
name = "l"
period = 1
tasks = ["s", "p"]
"#;

fn engine() -> (Engine, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let system = build(CONFIG, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    (Engine::new(system, None).unwrap(), dir)
}

fn value(engine: &Engine, name: &str) -> f64 {
    engine.pool.data(engine.pool.id(name).unwrap())[0]
}

fn change(instance: &str, param: &str, v: f64) -> ParamChange {
    ParamChange { instance: instance.into(), param: param.into(), data: vec![v] }
}

#[test]
fn a_set_of_parameters_applies_whole_or_not_at_all() {
    let (mut e, _dir) = engine();
    e.step_next();
    assert_eq!(value(&e, "out"), 1.0);
    e.set_params(&[change("s", "ka", 3.0), change("s", "bias", 0.5)]).unwrap();
    assert_eq!(value(&e, "s.ka"), 3.0, "the parameter's pool variable follows");
    e.step_next();
    assert_eq!(value(&e, "out"), 3.5);
    // The third change is refused by the plugin (lo above hi): the first two are undone.
    let err = e.set_params(&[change("s", "ka", 10.0), change("s", "lo", 5.0), change("s", "hi", 1.0)]).unwrap_err();
    assert!(err.starts_with("s.hi: limits must satisfy lo <= hi"), "{err}");
    assert_eq!((value(&e, "s.ka"), value(&e, "s.lo")), (3.0, f64::NEG_INFINITY));
    e.step_next();
    assert_eq!(value(&e, "out"), 3.5, "old parameters still in force");
    // Unknown instance, unknown or fixed parameter, wrong size: refused before anything changes.
    assert!(e.set_params(&[change("nope", "ka", 1.0)]).unwrap_err().contains("no running instance 'nope'"));
    assert!(e.set_params(&[change("s", "gain", 1.0)]).unwrap_err().contains("has no parameter 'gain'"));
    assert!(e.set_params(&[change("p", "n", 3.0)]).unwrap_err().contains("fixed"));
    let wide = ParamChange { instance: "s".into(), param: "ka".into(), data: vec![1.0, 2.0] };
    assert!(e.set_params(&[change("s", "ka", 7.0), wide]).unwrap_err().contains("got 2 numbers"));
    assert_eq!(value(&e, "s.ka"), 3.0);
}

fn limits(engine: &Engine) -> (f64, f64) {
    (value(engine, "s.lo"), value(engine, "s.hi"))
}

#[test]
fn a_set_is_judged_by_its_end_state_not_by_the_order_of_its_changes() {
    let (mut e, _dir) = engine();
    let narrow = [change("s", "lo", -1.0), change("s", "hi", 1.0)];
    e.set_params(&narrow).unwrap();
    // Raising both limits past each other: lower first would pass through lo 5 > hi 1.
    let raise = [change("s", "lo", 5.0), change("s", "hi", 10.0)];
    let mut reversed = raise.clone();
    reversed.reverse();
    let mut ends = Vec::new();
    for order in [&raise, &reversed] {
        e.set_params(&narrow).unwrap();
        e.set_params(order).unwrap_or_else(|err| panic!("{order:?} refused: {err}"));
        e.step_next();
        ends.push((limits(&e), value(&e, "out")));
    }
    assert_eq!(ends[0], ends[1], "both orders end in the same state");
    assert_eq!(ends[0].0, (5.0, 10.0));
    // a = 1 is clamped up to the new lower limit: the plugin runs with both changes.
    assert_eq!(ends[0].1, 5.0);
    // No order makes lo 20 > hi 10 valid: refused whole, the accepted changes undone.
    let impossible = [change("s", "ka", 7.0), change("s", "lo", 20.0), change("s", "hi", 10.0)];
    let err = e.set_params(&impossible).unwrap_err();
    assert!(err.starts_with("s.lo: limits must satisfy lo <= hi"), "{err}");
    assert_eq!((limits(&e), value(&e, "s.ka")), ((5.0, 10.0), 1.0), "nothing changed");
    e.step_next();
    assert_eq!(value(&e, "out"), 5.0, "the plugin still has the old parameters");
}

#[test]
fn only_variables_nothing_local_writes_can_be_written_from_outside() {
    let (mut e, _dir) = engine();
    let a = e.pool.id("a").unwrap();
    e.write_variable(a, &[4.0], Quality::Good).unwrap();
    e.step_next();
    assert_eq!(value(&e, "out"), 4.0);
    let out = e.pool.id("out").unwrap();
    assert!(e.write_variable(out, &[1.0], Quality::Good).unwrap_err().contains("written by output s.y"));
    assert!(e.write_variable(a, &[1.0, 2.0], Quality::Good).unwrap_err().contains("got 2 numbers"));
    assert!(e.write_variable(a, &[f64::NAN], Quality::Good).unwrap_err().contains("not a finite number"));
}

#[test]
fn a_stale_input_holds_its_task_and_puts_the_loop_in_manual() {
    let (mut e, _dir) = engine();
    for _ in 0..3 {
        e.step_next();
    }
    assert_eq!(value(&e, "steps"), 3.0);
    let x = e.pool.id("x").unwrap();
    e.write_variable(x, &[1.0, 2.0], Quality::Stale).unwrap();
    for _ in 0..4 {
        e.step_next();
    }
    assert_eq!(value(&e, "steps"), 3.0, "the task reading the stale input is held");
    assert_eq!(e.loop_mode(0), Mode::Manual);
    assert_eq!(value(&e, "l.mode"), 0.0);
    assert_eq!(value(&e, "out"), 1.0, "tasks with good inputs go on");
    // Auto while the input is stale would show auto with the task still held: refused.
    let why = e.set_loop_mode(0, Mode::Auto).unwrap_err();
    assert_eq!(why, "loop 'l' stays in manual: input 'x' of instance 'p' is stale (its remote value is not fresh)");
    assert_eq!((e.loop_mode(0), value(&e, "l.mode")), (Mode::Manual, 0.0));
    // Fresh data: the task runs again; auto comes back when the driver says so.
    e.write_variable(x, &[1.0, 2.0], Quality::Good).unwrap();
    e.step_next();
    assert_eq!(value(&e, "steps"), 4.0);
    assert_eq!(e.loop_mode(0), Mode::Manual);
    e.set_loop_mode(0, Mode::Auto).expect("good inputs");
    assert_eq!(value(&e, "l.mode"), 1.0);
}

#[test]
fn a_schedule_applies_at_the_first_tick_boundary_at_or_after_its_time() {
    let schedule = r#"
[[schedule]]
at = "4s"
set = { "s.ka" = 10.0, "s.lo" = 5.0, "s.hi" = 1.0 }   # the plugin refuses lo > hi: nothing changes

[[schedule]]
at = 2
set = { "s.ka" = 3.0, "s.bias" = 0.5 }

[[schedule]]
at = 2.5
mode = { l = "manual" }

[[schedule]]
at = 5
mode = { l = "auto" }
"#;
    let dir = tempfile::tempdir().unwrap();
    let system = build(&format!("{CONFIG}{schedule}"), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let mut e = Engine::new(system, None).unwrap();
    let mut seen = Vec::new();
    for _ in 0..7 {
        let (_, time) = e.step_next().unwrap();
        seen.push((time, value(&e, "out"), value(&e, "s.ka"), value(&e, "l.mode")));
    }
    let expected = [
        (0.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 1.0),
        // Before the tick at t = 2: both parameters at once.
        (2.0, 3.5, 3.0, 1.0),
        // 2.5 s falls between ticks: the tick at 3 s is the first at or after it.
        (3.0, 3.5, 3.0, 0.0),
        // The refused set changes nothing, ka included.
        (4.0, 3.5, 3.0, 0.0),
        (5.0, 3.5, 3.0, 1.0),
        (6.0, 3.5, 3.0, 1.0),
    ];
    assert_eq!(seen, expected);
    assert_eq!(value(&e, "s.lo"), f64::NEG_INFINITY);
}

#[test]
fn a_refused_scheduled_change_is_in_the_run_report() {
    let schedule = "[[schedule]]\nat = 1\nset = { \"s.lo\" = 5.0, \"s.hi\" = 1.0 }\n";
    let dir = tempfile::tempdir().unwrap();
    let report = multicon_tests::run_sim(&format!("{CONFIG}{schedule}"), dir.path(), std::time::Duration::from_secs(3));
    assert_eq!(report.schedule_refused.len(), 1, "{:?}", report.schedule_refused);
    let refused = &report.schedule_refused[0];
    assert!(refused.contains("test.toml:") && refused.contains("at t = 1 s: s.lo: limits must satisfy"), "{refused}");
    assert_eq!(report.loops[0].ticks, 3, "the run goes on");
}

/// Inputs read with `delay = 1` are the variables' values as the tick began, whoever reads them
/// and wherever they lie among the loop's copies: two counters fed back to the tasks that write
/// them and read by others with and without the delay, before and after the writer, and a
/// vector written between ticks from outside.
#[test]
fn delayed_inputs_are_the_values_the_tick_began_with() {
    let config = r#"
[variables]
v = [1.0, 2.0]

[[instance]]
name = "early"
plugin = "sum"
alias = { a = { var = "n", delay = 1 }, y = "early" }

[[instance]]
name = "count"
plugin = "sum"
params = { bias = 1.0 }
alias = { a = { var = "n", delay = 1 }, y = "n" }

[[instance]]
name = "v_then"
plugin = "probe"
alias = { x = { var = "v", delay = 1 }, y = "v_then", steps = "then_steps" }

[[instance]]
name = "by_tens"
plugin = "sum"
params = { bias = 10.0 }
alias = { a = { var = "m", delay = 1 }, y = "m" }

[[instance]]
name = "late"
plugin = "sum"
params = { kb = 1.0 }
alias = { a = { var = "n", delay = 1 }, b = { var = "m", delay = 1 }, y = "late" }

[[instance]]
name = "now"
plugin = "sum"
params = { kb = 1.0 }
alias = { a = "n", b = "m", y = "now" }

[[loop]]
name = "l"
period = 1
tasks = ["early", "count", "v_then", "by_tens", "late", "now"]
"#;
    let dir = tempfile::tempdir().unwrap();
    let system = build(config, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let mut e = Engine::new(system, None).unwrap();
    let data = |e: &Engine, name: &str| e.pool.data(e.pool.id(name).unwrap()).to_vec();
    let v = e.pool.id("v").unwrap();
    for k in 1..=5 {
        let written = [f64::from(k), -f64::from(k)];
        e.write_variable(v, &written, Quality::Good).unwrap();
        e.step_next();
        let (began, now) = (f64::from(k - 1), f64::from(k));
        assert_eq!((data(&e, "n"), data(&e, "m")), (vec![now], vec![10.0 * now]), "tick {k}");
        assert_eq!(data(&e, "early"), [began], "tick {k}");
        assert_eq!(data(&e, "late"), [began + 10.0 * began], "tick {k}");
        assert_eq!(data(&e, "now"), [now + 10.0 * now], "tick {k}");
        assert_eq!(data(&e, "v_then"), written, "tick {k}");
    }
}
