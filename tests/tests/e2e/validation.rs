//! Every validation error names the file, line and column of the mistake and says what was
//! expected. Each case marks the line it expects with `#!`.

use multicon_tests::{build, build_c_plugin};

/// Build `config` and expect exactly one error, on the line marked `#!`, containing `needle`.
fn expect_error(config: &str, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    expect_error_in(config, needle, dir.path());
}

fn expect_error_in(config: &str, needle: &str, dir: &std::path::Path) {
    let expected_line = config.lines().position(|l| l.contains("#!")).expect("a #! marker") + 1;
    let errors = match build(config, dir) {
        Ok(_) => panic!("config was accepted, expected an error containing {needle:?}:\n{config}"),
        Err(e) => e,
    };
    assert_eq!(errors.0.len(), 1, "expected one error, got:\n{errors}");
    let e = &errors.0[0];
    assert!(e.message.contains(needle), "message {:?} does not contain {needle:?}", e.message);
    assert_eq!(e.line, expected_line, "error on line {} (expected {expected_line}): {e}", e.line);
    assert!(e.file.ends_with("test.toml"), "{e}");
    assert!(e.column >= 1);
    assert_eq!(e.to_string(), format!("{}:{}:{}: {}", e.file, e.line, e.column, e.message));
}

/// A closed loop that builds: setpoint, plant (reading last tick's u), error and "controller".
const GOOD: &str = r#"
[[instance]]
name = "sp"
plugin = "signal"
alias = { y = "sp" }

[[instance]]
name = "plant"
plugin = "tf"
params = { num = [0.0, 0.5], den = [1.0, -0.5] }
alias = { u = { var = "u", delay = 1 }, y = "y" }

[[instance]]
name = "err"
plugin = "sum"
alias = { a = "sp", b = "y", y = "u" }

[[loop]]
name = "main"
period = 1
tasks = ["sp", "plant", "err"]
"#;

#[test]
fn the_reference_config_builds() {
    let dir = tempfile::tempdir().unwrap();
    let system = build(GOOD, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(system.loops.len(), 1);
    assert_eq!(system.loops[0].tasks.len(), 3);
}

#[test]
fn unknown_plugin() {
    expect_error(&GOOD.replace("plugin = \"sum\"", "plugin = \"summ\" #!"), "unknown plugin 'summ'");
}

#[test]
fn unknown_port_in_an_alias() {
    expect_error(
        &GOOD.replace("alias = { y = \"sp\" }", "alias = { out = \"sp\" } #!"),
        "plugin 'signal' has no port 'out'",
    );
}

#[test]
fn unknown_parameter() {
    expect_error(
        &GOOD.replace("params = { num = [0.0, 0.5], den = [1.0, -0.5] }", "params = { num = [0.0, 0.5], gain = 2 } #!"),
        "plugin 'tf' has no parameter 'gain'",
    );
}

#[test]
fn an_input_given_as_a_parameter() {
    expect_error(
        &GOOD.replace("params = { num = [0.0, 0.5], den = [1.0, -0.5] }", "params = { u = 1 } #!"),
        "'u' is an input",
    );
}

#[test]
fn unknown_instance_in_a_loop() {
    expect_error(
        &GOOD.replace("tasks = [\"sp\", \"plant\", \"err\"]", "tasks = [\"sp\", \"plant\", \"err\", \"pid\"] #!"),
        "unknown instance 'pid'",
    );
}

#[test]
fn an_instance_twice_in_loops() {
    let config = format!("{GOOD}\n[[loop]]\nname = \"other\"\nperiod = 2\ntasks = [\"sp\"] #!\n");
    expect_error(&config, "instance 'sp' is already a task in loop 'main'");
}

#[test]
fn type_mismatch_between_writer_and_reader() {
    let config = GOOD
        .replace("alias = { a = \"sp\", b = \"y\", y = \"u\" }", "alias = { a = \"v\", b = \"y\", y = \"u\" } #!")
        + "\n[variables]\nv = [1.0, 2.0]\n";
    expect_error(&config, "input 'err.a' is a scalar but 'v' is a vector[2]");
}

#[test]
fn vector_length_mismatch_between_writer_and_reader() {
    let config = r#"
[[instance]]
name = "three"
plugin = "probe"
params = { n = 3 }
alias = { y = "w" }

[[instance]]
name = "two"
plugin = "probe"
params = { n = 2 }
alias = { x = "w" } #!

[[loop]]
name = "main"
period = 1
tasks = ["three", "two"]
"#;
    expect_error(config, "input 'two.x' is a vector[2] but 'w' is a vector[3] (written by output three.y)");
}

#[test]
fn two_writers_of_one_variable() {
    let config = GOOD.replace(
        "[[loop]]",
        "[[instance]]\nname = \"err2\"\nplugin = \"sum\"\nalias = { a = \"sp\", y = \"u\" } #!\n\n[[loop]]",
    );
    expect_error(&config, "variable 'u' has two writers: output err.y and output err2.y");
}

#[test]
fn a_declared_variable_that_an_output_writes() {
    let config = format!("{GOOD}\n[variables]\ny = 0.0 #!\n");
    expect_error(&config, "variable 'y' is declared in [variables] but output plant.y writes it already");
}

#[test]
fn a_declared_variable_with_a_unit_and_description_is_checked() {
    let good = format!("{GOOD}\n[variables]\nt = {{ value = [1.0, 2.0], unit = \"degC\", description = \"room\" }}\n");
    let dir = tempfile::tempdir().unwrap();
    let system = build(&good, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let id = system.pool.id("t").unwrap();
    let t = system.pool.get(id);
    assert_eq!((t.unit.as_str(), t.description.as_str(), system.pool.data(id)), ("degC", "room", &[1.0, 2.0][..]));
    for (entry, reason) in [
        ("{ value = 1.0, unit = 3 } #!", "variable 't': unit must be a string, got an integer"),
        ("{ value = 1.0, units = \"K\" } #!", "variable 't': unknown key 'units' (a declared variable has value,"),
        ("{ value = \"hot\" } #!", "variable 't': a string is not a value"),
    ] {
        expect_error(&format!("{GOOD}\n[variables]\nt = {entry}\n"), reason);
    }
}

#[test]
fn a_remote_variable_starts_stale_and_needs_zenoh_and_no_local_writer() {
    let zenoh = "\n[zenoh]\nlisten = []\n";
    let good = format!(
        "{GOOD}{zenoh}\n[variables]\nt = {{ value = 1.0, remote = true }}\nk = {{ value = 2.0 }}\n\
         h = {{ value = 3.0, hold_readers = false }}\n"
    );
    let dir = tempfile::tempdir().unwrap();
    let mut system = build(&good, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let quality = |name: &str| system.pool.quality(system.pool.id(name).unwrap());
    assert_eq!(quality("t"), multicon::pool::Quality::Stale, "a remote variable is not good before it arrives");
    assert_eq!(quality("k"), multicon::pool::Quality::Good, "without the flag a declared variable is good");
    let t = system.pool.id("t").unwrap();
    assert!(system.pool.holds_readers(t), "the readers of a remote variable are held until it arrives");
    let h = system.pool.id("h").unwrap();
    system.pool.set_quality(h, multicon::pool::Quality::Stale);
    assert!(!system.pool.holds_readers(h), "hold_readers = false: its readers run on it while it is stale");
    for (extra, entry, reason) in [
        (
            "",
            "t = { value = 1.0, remote = true } #!",
            "variable 't': remote and hold_readers are about values from other hosts, but this config has no [zenoh]",
        ),
        (
            zenoh,
            "y = { value = 0.0, remote = true } #!",
            "variable 'y' is remote (published by another host) but output plant.y writes it here",
        ),
        (zenoh, "t = { value = 1.0, remote = \"yes\" } #!", "variable 't': remote must be true or false, got a string"),
        ("", "t = { value = 1.0, hold_readers = false } #!", "this config has no [zenoh] section"),
        (zenoh, "t = { value = 1.0, remote = true, hold_readers = false } #!", "hold_readers = false never does"),
    ] {
        expect_error(&format!("{GOOD}{extra}\n[variables]\n{entry}\n"), reason);
    }
}

#[test]
fn reading_what_a_later_task_writes_needs_an_explicit_delay() {
    let config =
        GOOD.replace("alias = { u = { var = \"u\", delay = 1 }, y = \"y\" }", "alias = { u = \"u\", y = \"y\" } #!");
    expect_error(&config, "input 'plant.u' reads 'u' before 'err', a later task of loop 'main' writes it");
    // The message says how to fix it.
    let dir = tempfile::tempdir().unwrap();
    let e = build(&config, dir.path()).err().unwrap();
    assert!(e.0[0].message.contains("u = { var = \"u\", delay = 1 }"), "{e}");
}

#[test]
fn reading_your_own_output_needs_an_explicit_delay() {
    let config =
        GOOD.replace("alias = { a = \"sp\", b = \"y\", y = \"u\" }", "alias = { a = \"sp\", b = \"u\", y = \"u\" } #!");
    let config = config
        .replace("alias = { u = { var = \"u\", delay = 1 }, y = \"y\" }", "alias = { u = { var = \"u\", delay = 1 } }");
    expect_error(&config, "before the same task of loop 'main' writes it");
}

#[test]
fn a_delay_other_than_one_tick() {
    expect_error(
        &GOOD.replace("{ var = \"u\", delay = 1 }, y = \"y\" }", "{ var = \"u\", delay = 2 }, y = \"y\" } #!"),
        "delay must be 0 or 1",
    );
}

#[test]
fn zero_period() {
    expect_error(&GOOD.replace("period = 1", "period = 0 #!"), "period must be positive");
}

#[test]
fn negative_period() {
    expect_error(&GOOD.replace("period = 1", "period = \"-10ms\" #!"), "must be positive");
}

#[test]
fn a_period_that_is_not_a_duration() {
    expect_error(&GOOD.replace("period = 1", "period = \"fast\" #!"), "unknown unit 'fast'");
}

#[test]
fn duplicate_instance_names() {
    let config = GOOD.replace("name = \"err\"", "name = \"sp\" #!").replace("\"plant\", \"err\"]", "\"plant\"]");
    expect_error(&config, "duplicate name 'sp': already used by the instance at line 3");
}

#[test]
fn a_loop_named_like_an_instance() {
    expect_error(
        &GOOD.replace("name = \"main\"", "name = \"plant\" #!"),
        "duplicate name 'plant': already used by the instance",
    );
}

#[test]
fn a_parameter_of_the_wrong_type() {
    expect_error(
        &GOOD.replace("num = [0.0, 0.5]", "num = \"0.5\"").replace("den = [1.0, -0.5] }", "den = [1.0, -0.5] } #!"),
        "parameter 'num' of 'plant': expected an array of numbers, got a string",
    );
}

#[test]
fn a_parameter_the_plugin_refuses() {
    expect_error(
        &GOOD.replace("name = \"plant\"", "name = \"plant\" #!").replace("den = [1.0, -0.5]", "den = [0.0, 1.0]"),
        "plugin 'tf' refused instance 'plant'",
    );
}

#[test]
fn an_unknown_key() {
    expect_error(&GOOD.replace("period = 1", "period = 1\nprio = 3 #!"), "unknown field `prio`");
}

#[test]
fn a_toml_syntax_error() {
    expect_error(&GOOD.replace("tasks = [\"sp\", \"plant\", \"err\"]", "tasks = [\"sp\", \"plant\" #!"), "");
}

#[test]
fn an_input_reading_a_variable_nothing_writes() {
    expect_error(
        &GOOD.replace("a = \"sp\"", "a = \"setpoint\"").replace("b = \"y\", y = \"u\" }", "b = \"y\", y = \"u\" } #!"),
        "reads 'setpoint', but nothing writes it",
    );
}

#[test]
fn a_historian_of_an_unknown_variable_or_loop() {
    expect_error(
        &format!("{GOOD}\n[[historian]]\nfile = \"h.csv\"\nloop = \"main\"\nvariables = [\"y\", \"yy\"] #!\n"),
        "historian: unknown variable 'yy'",
    );
    expect_error(
        &format!("{GOOD}\n[[historian]]\nfile = \"h.csv\"\nloop = \"mian\" #!\n"),
        "unknown loop 'mian' (loops: main)",
    );
}

#[test]
fn a_library_from_an_older_abi_is_refused_at_the_plugin_line() {
    let dir = tempfile::tempdir().unwrap();
    build_c_plugin(
        multicon_tests::MINIMAL_C_PLUGIN,
        "old",
        dir.path(),
        &["-DPLUGIN_NAME=\"old\"", "-DABI_MAJOR=0", "-DABI_MINOR=0"],
    );
    let config = GOOD.replace("plugin = \"sum\"", "plugin = \"old\" #!");
    let host = format!("this host speaks ABI 1.{}", multicon_sdk::abi::MC_ABI_MINOR);
    expect_error_in(&config, &format!("plugin was built for ABI 0.0, {host}"), dir.path());
}

#[test]
fn all_errors_are_reported_in_one_pass() {
    let config = GOOD.replace("plugin = \"sum\"", "plugin = \"summ\"").replace("period = 1", "period = 0");
    let dir = tempfile::tempdir().unwrap();
    let e = build(&config, dir.path()).err().unwrap();
    assert_eq!(e.0.len(), 2, "{e}");
    assert!(e.0[0].line < e.0[1].line, "errors come in file order: {e}");
}

#[test]
fn a_scalar_feeds_a_one_element_vector_input_and_nothing_longer() {
    let config = r#"
[variables]
s = 2.0

[[instance]]
name = "one"
plugin = "probe"
params = { n = 1 }
alias = { x = "s" }

[[loop]]
name = "main"
period = 1
tasks = ["one"]
"#;
    let dir = tempfile::tempdir().unwrap();
    build(config, dir.path()).unwrap_or_else(|e| panic!("scalar into vector[1] must be accepted: {e}"));
    expect_error(
        &config
            .replace("params = { n = 1 }", "params = { n = 2 }")
            .replace("alias = { x = \"s\" }", "alias = { x = \"s\" } #!"),
        "is a vector[2] but 's' is a scalar",
    );
}

/// GOOD with a `[[schedule]]` entry of the given lines (the #! marker among them).
fn with_schedule(lines: &str) -> String {
    format!("{GOOD}\n[[schedule]]\n{lines}\n")
}

#[test]
fn schedule_entries_name_what_they_change_correctly() {
    let cases = [
        ("at = 10\nset = { \"nope.kc\" = 1.0 } #!", "schedule: unknown instance 'nope'"),
        ("at = 10\nset = { \"plant.kc\" = 1.0 } #!", "'plant' (tf) has no parameter 'kc' (parameters: num, den"),
        ("at = 10\nset = { \"sp.prbs_order\" = 3 } #!", "sp.prbs_order is fixed once the instance is created"),
        ("at = 10\nset = { \"err.ka\" = [1.0, 2.0] } #!", "schedule: err.ka: expected a number, got an array"),
        ("at = 10\nset = { kc = 1.0 } #!", "'kc' is not INSTANCE.PARAMETER"),
        ("at = 10\nmode = { mian = \"auto\" } #!", "schedule: unknown loop 'mian' (loops: main)"),
        ("at = 10\nmode = { main = \"on\" } #!", "a loop's mode is \"auto\" or \"manual\", not \"on\""),
        ("at = \"soon\" #!\nmode = { main = \"auto\" }", "schedule.at"),
        ("at = 10 #!", "a schedule entry needs `set` or `mode`"),
        ("at = 10\nset = { \"err.ka\" = 1.0 }\nwhen = 3 #!", "unknown field `when`"),
    ];
    for (lines, needle) in cases {
        expect_error(&with_schedule(lines), needle);
    }
}

#[test]
fn a_schedule_entry_for_an_instance_in_no_loop_is_refused() {
    let config = GOOD.replace("tasks = [\"sp\", \"plant\", \"err\"]", "tasks = [\"sp\", \"plant\"]")
        + "\n[[schedule]]\nat = 1\nset = { \"err.ka\" = 2.0 } #!\n";
    expect_error(&config, "instance 'err' is in no loop");
}

#[test]
fn a_good_schedule_is_planned_in_time_order() {
    let dir = tempfile::tempdir().unwrap();
    let config = with_schedule("at = \"20s\"\nset = { \"err.ka\" = 2.0, \"err.bias\" = 1 }")
        + "\n[[schedule]]\nat = 5\nmode = { main = \"manual\" }\n";
    let system = build(&config, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let times: Vec<f64> = system.schedule.iter().map(|s| s.at.as_secs_f64()).collect();
    assert_eq!(times, [5.0, 20.0]);
    let later = &system.schedule[1];
    let set: Vec<(&str, &str, &[f64])> =
        later.set.iter().map(|c| (c.instance.as_str(), c.param.as_str(), c.data.as_slice())).collect();
    assert_eq!(set, [("err", "bias", &[1.0][..]), ("err", "ka", &[2.0][..])]);
    let line = config.lines().position(|l| l == "at = \"20s\"").unwrap() + 1;
    assert!(later.origin.ends_with(&format!("test.toml:{line}")), "{} (line {line})", later.origin);
}

#[test]
fn real_time_scheduling_settings_are_checked() {
    expect_error(&format!("[run]\npriority = 0 #!\n{GOOD}"), "run.priority is a SCHED_FIFO priority, 1 to 99, got 0");
    expect_error(&format!("[run]\npriority = 120 #!\n{GOOD}"), "1 to 99, got 120");
    expect_error(&format!("[run]\ncpu_dma_latency_us = -1 #!\n{GOOD}"), "0 to 1000000 µs, got -1");
    expect_error(&format!("[run]\nlock_memory = \"yes\" #!\n{GOOD}"), "invalid type");
    // A CPU the process may not run on (this one's are listed as taskset lists them).
    let allowed = multicon::ffi::realtime::allowed_cpus().unwrap();
    let missing = (0..multicon::ffi::realtime::CPU_SET_SIZE).find(|c| !allowed.contains(c)).unwrap();
    expect_error(
        &format!("[run]\ncpu = {missing} #!\n{GOOD}"),
        &format!("run.cpu = {missing} is not a CPU this process may run on (it may use "),
    );
    expect_error(&format!("[run]\ncpu = -1 #!\n{GOOD}"), "run.cpu = -1 is not a CPU");
}

// --- Hardening: values that used to abort, hang or fail only at run time (issue 15) ---

/// GOOD with the plant's parameters replaced.
fn with_plant_params(params: &str) -> String {
    GOOD.replace("params = { num = [0.0, 0.5], den = [1.0, -0.5] }", params)
        .replace("name = \"plant\"", "name = \"plant\" #!")
}

#[test]
fn a_delay_line_too_large_to_allocate_is_refused_at_the_instance() {
    // 10^12 samples: an 8 TB allocation that aborted the process.
    expect_error(
        &with_plant_params("params = { num = [0.0, 0.5], den = [1.0, -0.5], delay = 1e12 }"),
        "plugin 'tf' refused instance 'plant': parameter 'delay' = 1000000000000 is more than a count may be (1048576, \
         the most numbers a port holds)",
    );
}

/// The shipped Rohrs config with `from` replaced by `to` (the #! marker in `to`).
fn rohrs_with(from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(multicon_tests::workspace_root().join("configs/rohrs.toml")).unwrap();
    assert!(text.contains(from), "{from} not in configs/rohrs.toml");
    text.replace(from, to)
}

#[test]
fn a_dead_time_of_more_samples_than_an_instance_may_hold_is_refused() {
    expect_error(
        &rohrs_with("name = \"plant\"", "name = \"plant\" #!").replace("dead_time = 0.3", "dead_time = 1e9"),
        "plugin 'ctf' refused instance 'plant': a dead time of 1000000000 s at a period of 0.3 s (3333333334 samples) \
         needs 26.7 GB",
    );
}

#[test]
fn periods_outside_1_us_to_10_to_the_6_s_are_refused_at_the_period() {
    // 1 ns on the Rohrs process: a 2.4 GB delay line and 1.2e11 ticks.
    expect_error(
        &rohrs_with("period = \"0.3s\"", "period = 1e-9 #!"),
        "period must be from 1 µs to 1000000 s, got 1e-9 s",
    );
    // Below 1 ns it used to tick every 1 ns ("0ns"); 2^64 ns and above wrapped.
    for (period, shown) in [
        ("1e-10", "1e-10 s"),
        ("\"100ns\"", "'100ns'"),
        ("1e11", "1e11 s"),
        ("18446744074", "1.8446744074e10 s"),
        ("\"5000000h\"", "'5000000h'"),
    ] {
        expect_error(&GOOD.replace("period = 1", &format!("period = {period} #!")), &format!("got {shown}"));
    }
    // The ends of the range are periods.
    for period in ["\"1us\"", "1000000"] {
        let dir = tempfile::tempdir().unwrap();
        build(&GOOD.replace("period = 1", &format!("period = {period}")), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn a_continuous_model_above_order_20_is_refused_at_once() {
    // A 1000-coefficient den took 32.5 s to check (three matrix exponentials and the roots of
    // a 999th-order polynomial); it is refused before any of that work.
    let den = vec!["1.0"; 1000].join(", ");
    expect_error(
        &rohrs_with("name = \"plant\"", "name = \"plant\" #!")
            .replace("den = [1.0, 31.0, 259.0, 229.0]", &format!("den = [{den}]")),
        "a continuous model of order 999 (den has 1000 coefficients): the exact ZOH supports order 20 at most",
    );
}

/// A C plugin with one input and `N_OUT` outputs of open length, each `port_shape` answering
/// the parameter `n` (any value, 0xFFFFFFFF included): what a buggy or hostile plugin may ask.
/// `-DDECLARED_DIM0=...` declares the first output's length in the port table instead.
const ASKING_C_PLUGIN: &str = r#"
#include <stdlib.h>
#include "multicon.h"
#define N_OUT 5
#ifndef DECLARED_DIM0
#define DECLARED_DIM0 0
#endif
static const double ONE = 1.0;
static const McPortDesc PORTS[N_OUT + 2] = {
    {"u", MC_ROLE_INPUT, 0, {MC_KIND_SCALAR, 1, 1}, 0, "", "", NULL, 0},
    {"y0", MC_ROLE_OUTPUT, 0, {MC_KIND_VECTOR, DECLARED_DIM0, 1}, 0, "", "", NULL, 0},
    {"y1", MC_ROLE_OUTPUT, 0, {MC_KIND_VECTOR, 0, 1}, 0, "", "", NULL, 0},
    {"y2", MC_ROLE_OUTPUT, 0, {MC_KIND_VECTOR, 0, 1}, 0, "", "", NULL, 0},
    {"y3", MC_ROLE_OUTPUT, 0, {MC_KIND_VECTOR, 0, 1}, 0, "", "", NULL, 0},
    {"y4", MC_ROLE_OUTPUT, 0, {MC_KIND_VECTOR, 0, 1}, 0, "", "", NULL, 0},
    {"n", MC_ROLE_PARAMETER, 0, {MC_KIND_SCALAR, 1, 1}, 0, "", "length asked for", &ONE, 1},
};
static int32_t create(const McValue *p, size_t n, const McHost *h, void **out, McErrorBuf e) {
    (void)h; (void)e;
    uint32_t *len = malloc(sizeof *len);
    *len = (n == 1 && p[0].len == 1) ? (uint32_t)p[0].data[0] : 1;
    *out = len;
    return MC_OK;
}
static int32_t shape(void *i, uint32_t port, McShape *s) {
    (void)port;
    s->kind = MC_KIND_VECTOR; s->dim0 = *(uint32_t *)i; s->dim1 = 1;
    return MC_OK;
}
static int32_t step(void *i, const McStepContext *c, McErrorBuf e) { (void)i; (void)c; (void)e; return MC_OK; }
static void destroy(void *i) { free(i); }
static const McPluginDescriptor D = {
    .abi_major = MC_ABI_MAJOR, .abi_minor = MC_ABI_MINOR, .size = sizeof(McPluginDescriptor),
    .port_desc_size = sizeof(McPortDesc), .name = "asking", .version = "0.0.1", .description = "asks for ports",
    .ports = PORTS, .n_ports = N_OUT + 2, .create = create, .port_shape = shape, .step = step, .destroy = destroy,
};
const McPluginDescriptor *multicon_plugin_descriptor(void) { return &D; }
"#;

#[test]
fn a_plugin_asking_for_ports_larger_than_the_abi_allows_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    build_c_plugin(ASKING_C_PLUGIN, "asking", dir.path(), &[]);
    let config = |n: &str| {
        format!(
            "[[instance]]\nname = \"greedy\" #!\nplugin = \"asking\"\nparams = {{ n = {n} }}\n\n[[loop]]\nname = \"l\"\nperiod = 1\ntasks = [\"greedy\"]\n"
        )
    };
    // dim0 = 0xFFFFFFFF: the host allocated 32 GiB for it and aborted.
    expect_error_in(
        &config("4294967295"),
        "instance 'greedy' of plugin 'asking' is refused: port 'y0' is a vector[4294967295] of 4294967295 numbers; \
         a port holds at most 1048576 (MC_MAX_PORT_VALUES)",
        dir.path(),
    );
    // Each port within the bound, all five together (pool variables and step buffers) not.
    expect_error_in(
        &config("1048576"),
        "instance 'greedy' of plugin 'asking' is refused: its ports need 10485762 numbers in all, more than an \
         instance may hold (8388608: MC_MAX_INSTANCE_BYTES)",
        dir.path(),
    );
    let system = build(&config("1000").replace(" #!", ""), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(system.pool.data(system.pool.id("greedy.y4").unwrap()).len(), 1000);
}

#[test]
fn a_plugin_declaring_a_port_larger_than_the_abi_allows_is_refused_when_loaded() {
    let dir = tempfile::tempdir().unwrap();
    build_c_plugin(ASKING_C_PLUGIN, "asking", dir.path(), &["-DDECLARED_DIM0=0xFFFFFFFFu"]);
    let config = "[[instance]]\nname = \"greedy\"\nplugin = \"asking\" #!\n";
    expect_error_in(
        config,
        "malformed plugin descriptor: port 1: port 'y0' is a vector[4294967295] of 4294967295 numbers; a port holds at \
         most 1048576 (MC_MAX_PORT_VALUES)",
        dir.path(),
    );
}

#[test]
fn historian_files_that_cannot_be_written_are_refused_at_their_line() {
    let long = "x".repeat(300);
    let deep = vec!["d"; 2100].join("/");
    for (file, needle) in [
        ("/".to_string(), "'/' is a directory: give the historian a file name"),
        (String::new(), "the historian's file name is empty"),
        ("/proc/run.csv".into(), "is in /proc, the kernel's virtual file system"),
        ("/sys/kernel/run.csv".into(), "is in /sys"),
        (format!("{long}.csv"), "is 304 bytes, longer than a file or directory name may be (255)"),
        (format!("{deep}/run.csv"), "longer than a path may be (4095)"),
        ("FILE/run.csv".into(), "test.toml' is not a directory, so '"),
        ("out/".into(), "'out/' is a directory"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        // A file where the historian's directory would be.
        std::fs::write(dir.path().join("test.toml"), "").unwrap();
        let file = file.replace("FILE", &dir.path().join("test.toml").display().to_string());
        let config = format!("{GOOD}\n[[historian]]\nfile = \"{file}\" #!\nloop = \"main\"\n");
        expect_error_in(&config, needle, dir.path());
    }
}

#[test]
fn a_malformed_zenoh_endpoint_is_refused_at_its_line() {
    expect_error(
        &format!("{GOOD}\n[zenoh]\nlisten = [\"tcp/-inf.0.1:7448\"] #!\n"),
        "'tcp/-inf.0.1:7448': '-inf.0.1' is neither an IP address nor a host name",
    );
    expect_error(&format!("{GOOD}\n[zenoh]\nconnect = [\"tcp/127.0.0.1:99999\"] #!\n"), "'99999' is not a TCP port");
}

#[test]
fn non_finite_values_are_refused_unless_the_port_gives_them_a_meaning() {
    // sum's limits declare infinity meaningful (no limit); its weights do not.
    let err = |params: &str| GOOD.replace("plugin = \"sum\"", &format!("plugin = \"sum\"\nparams = {params} #!"));
    let dir = tempfile::tempdir().unwrap();
    let system =
        build(&err("{ lo = -inf, hi = inf }").replace(" #!", ""), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(system.pool.data(system.pool.id("err.hi").unwrap()), [f64::INFINITY]);
    expect_error(&err("{ ka = nan }"), "parameter 'ka' of 'err': expected a finite number, got NaN");
    expect_error(&err("{ bias = -inf }"), "parameter 'bias' of 'err': expected a finite number, got -inf");
    // The plugin judges a flagged port's value itself: NaN is no limit.
    expect_error(
        &err("{ hi = nan }").replace(" #!", "").replace("name = \"err\"", "name = \"err\" #!"),
        "plugin 'sum' refused instance 'err': limits must satisfy lo <= hi, got lo = -inf, hi = NaN",
    );
    // A schedule is checked as the config is.
    expect_error(
        &with_schedule("at = 2\nset = { \"err.ka\" = inf } #!"),
        "schedule: err.ka: expected a finite number, got inf",
    );
    let dir = tempfile::tempdir().unwrap();
    build(&with_schedule("at = 2\nset = { \"err.hi\" = inf }"), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    // A serial input's value before its first read is an input's value too.
    let serial = "\n[[serial]]\nname = \"dev\"\nport = \"/dev/null\"\n[[serial.input]]\nvar = \"t_in\"\nregister = 0\n\
                  raw = [0, 4000]\neng = [0.0, 100.0]\ninitial = nan #!\n";
    let reads_t_in =
        GOOD.replace("alias = { a = \"sp\", b = \"y\", y = \"u\" }", "alias = { a = \"t_in\", b = \"y\", y = \"u\" }");
    expect_error(&format!("{reads_t_in}{serial}"), "serial input 't_in': initial must be a finite number, got NaN");
}

#[test]
fn an_operator_set_is_held_to_the_same_rule_as_the_config() {
    let dir = tempfile::tempdir().unwrap();
    let system = build(GOOD, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let mut engine = multicon::engine::Engine::new(system, None).unwrap();
    let change = |param: &str, v: f64| multicon::plan::ParamChange {
        instance: "err".into(),
        param: param.into(),
        data: vec![v],
    };
    let refused = engine.set_params(&[change("ka", f64::NAN)]).unwrap_err();
    assert_eq!(refused, "err.ka: NaN is not a finite number");
    engine.set_params(&[change("hi", f64::INFINITY), change("lo", 0.0)]).unwrap();
    let hi = engine.pool.id("err.hi").unwrap();
    assert_eq!(engine.pool.data(hi), [f64::INFINITY]);
}

#[test]
fn plugin_files_that_are_no_library_say_the_system_s_reason() {
    let dir = tempfile::tempdir().unwrap();
    // The sum plugin's library, which cargo builds into the multicon binary's deps/ (and copies
    // next to the binary when it builds the library itself).
    let bin = multicon_tests::multicon_bin();
    let file = multicon::ffi::plugin::library_file_name("sum");
    let built = bin.parent().unwrap();
    let sum = [built.join("deps").join(&file), built.join(&file)]
        .iter()
        .find_map(|p| std::fs::read(p).ok())
        .expect("the sum plugin's library is built by cargo test --workspace");
    let noise: Vec<u8> = (0..3000u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect();
    for (name, bytes, reason) in [
        ("empty", Vec::new(), "not a loadable shared library: file too short"),
        ("noise", noise, "not a loadable shared library: invalid ELF header"),
        ("text", b"this is not a library\n".repeat(10), "not a loadable shared library: invalid ELF header"),
        ("cut", sum[..5000].to_vec(), "not a loadable shared library: the file is truncated: 5000 bytes"),
        ("half", sum[..sum.len() / 2].to_vec(), "the file is truncated"),
    ] {
        std::fs::write(dir.path().join(multicon::ffi::plugin::library_file_name(name)), bytes).unwrap();
        let config = GOOD.replace("plugin = \"sum\"", &format!("plugin = \"{name}\" #!"));
        expect_error_in(&config, reason, dir.path());
    }
}
