//! Hot swap (`Engine::reload`, the operator's `reload`): a running instance replaced by its
//! rebuilt plugin at a tick boundary, in closed loop on the simulated stirred-tank heater, its
//! loop never stopped. The same build takes over without a trace (every value of the run equals
//! the run without the swap, bit for bit); a changed build takes over bumplessly (its first
//! output differs from the last by its own control action only); a replacement that does not
//! load, has other ports, or refuses the state leaves the old instance running.

use multicon::engine::Engine;
use multicon_tests::{build, build_c_plugin, workspace_root};
use std::path::Path;

/// The values of every variable after each of `ticks` ticks, with `at_tick(engine, n)` called
/// before tick `n`.
fn run_ticks(engine: &mut Engine, ticks: u64, mut at_tick: impl FnMut(&mut Engine, u64)) -> Vec<Vec<u64>> {
    let mut out = Vec::new();
    for n in 0..ticks {
        at_tick(engine, n);
        engine.step_next().expect("a loop to tick");
        out.push(engine.pool.iter().flat_map(|(id, _)| engine.pool.data(id).iter().map(|x| x.to_bits())).collect());
    }
    out
}

fn fig2_8(dir: &Path) -> Engine {
    let text = std::fs::read_to_string(workspace_root().join("configs/fig2_8.toml")).unwrap();
    let mut system = build(&text, dir).unwrap();
    system.historians.clear();
    Engine::new(system, None).unwrap()
}

#[test]
fn the_same_build_reloaded_in_closed_loop_leaves_no_trace() {
    let dir = tempfile::tempdir().unwrap();
    let plain = run_ticks(&mut fig2_8(dir.path()), 400, |_, _| {});
    let mut messages = Vec::new();
    let swapped = run_ticks(&mut fig2_8(dir.path()), 400, |e, n| {
        // The PI (its integral carried over in its state) at 100 and 250; the plant (noise
        // generator and pipe history) at 300.
        let instance = match n {
            100 | 250 => "pi",
            300 => "plant",
            _ => return,
        };
        messages.push(e.reload(instance, None).unwrap_or_else(|err| panic!("tick {n}: {err}")));
    });
    assert!(messages[0].contains("instance 'pi' (loop 'main') reloaded at t = 800 s: plugin pid"), "{messages:?}");
    for (n, (a, b)) in plain.iter().zip(&swapped).enumerate() {
        assert!(a == b, "tick {n}: the run with reloads differs from the run without");
    }
}

/// A PI controller in C, `u = SCALE kc e + I`, `I += ki T e`; on a switch to auto (a reload
/// included) it sets I so that the output it finds is its output: bumpless. SCALE and the state's
/// size come from `-D` flags, so tests can build a "changed" controller and an incompatible one.
const PI_C: &str = r#"
#include "multicon.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
typedef struct { double kc, ki, period, integral; } Pi;
#define SCALAR {MC_KIND_SCALAR, 1, 1}
static const double KC = 1.0, KI = 0.01, BIAS = 50.0;
static const McPortDesc PORTS[] = {
    {"sp", MC_ROLE_INPUT, 0, SCALAR, 0, "degC", "setpoint", NULL, 0},
    {"y", MC_ROLE_INPUT, 0, SCALAR, 0, "degC", "measurement", NULL, 0},
    {"u", MC_ROLE_OUTPUT, 0, SCALAR, 0, "%", "valve", NULL, 0},
    {"kc", MC_ROLE_PARAMETER, 0, SCALAR, 0, "", "gain", &KC, 1},
    {"ki", MC_ROLE_PARAMETER, 0, SCALAR, 0, "1/s", "integral gain", &KI, 1},
    {"bias", MC_ROLE_PARAMETER, MC_PORT_FIXED, SCALAR, 0, "%", "initial integral", &BIAS, 1},
};
static int32_t create(const McValue *p, size_t n, const McHost *h, void **out, McErrorBuf e) {
    (void)n; (void)e;
    Pi *pi = calloc(1, sizeof(Pi));
    pi->kc = p[0].data[0]; pi->ki = p[1].data[0]; pi->integral = p[2].data[0]; pi->period = h->period;
    *out = pi;
    return MC_OK;
}
static double error_of(const McStepContext *c) { return c->inputs[0].data[0] - c->inputs[1].data[0]; }
static int32_t step(void *s, const McStepContext *c, McErrorBuf e) {
    (void)e;
    Pi *pi = s;
    if (c->mode == MC_MODE_AUTO) {
        pi->integral += pi->ki * pi->period * error_of(c);
        c->outputs[0].data[0] = SCALE * pi->kc * error_of(c) + pi->integral;
    }
    return MC_OK;
}
static int32_t set_mode(void *s, uint32_t mode, const McStepContext *c, McErrorBuf e) {
    (void)e;
    Pi *pi = s;
    if (mode == MC_MODE_AUTO) pi->integral = c->outputs[0].data[0] - SCALE * pi->kc * error_of(c);
    return MC_OK;
}
static int32_t set_param(void *s, uint32_t port, const McValue *v, McErrorBuf e) {
    (void)e;
    Pi *pi = s;
    if (port == 3) pi->kc = v->data[0];
    if (port == 4) pi->ki = v->data[0];
    return MC_OK;
}
static void destroy(void *s) { free(s); }
static int32_t save(void *s, uint8_t *buf, size_t cap, size_t *needed, McErrorBuf e) {
    (void)e;
    *needed = STATE_BYTES;
    if (cap < STATE_BYTES) return MC_ERR_BUFFER_TOO_SMALL;
    memset(buf, 0, STATE_BYTES);
    memcpy(buf, &((Pi *)s)->integral, sizeof(double));
    return MC_OK;
}
static int32_t load(void *s, const uint8_t *buf, size_t len, McErrorBuf e) {
    if (len != STATE_BYTES) {
        snprintf(e.ptr, e.cap, "a state of %zu bytes; this build keeps %d", len, STATE_BYTES);
        return MC_ERR;
    }
    memcpy(&((Pi *)s)->integral, buf, sizeof(double));
    return MC_OK;
}
static const McPluginDescriptor D = {
    .abi_major = MC_ABI_MAJOR, .abi_minor = MC_ABI_MINOR,
    .size = sizeof(McPluginDescriptor), .port_desc_size = sizeof(McPortDesc),
    .name = "cpi", .version = VERSION, .description = "PI in C, bumpless",
    .ports = PORTS, .n_ports = 6, .create = create, .step = step, .set_param = set_param,
    .set_mode = set_mode, .save_state = save, .load_state = load, .destroy = destroy,
};
const McPluginDescriptor *multicon_plugin_descriptor(void) { return &D; }
"#;

fn cpi(dir: &Path, version: &str, scale: f64, state_bytes: usize) -> std::path::PathBuf {
    build_c_plugin(
        PI_C,
        "cpi",
        dir,
        &[&format!("-DVERSION=\"{version}\""), &format!("-DSCALE={scale:?}"), &format!("-DSTATE_BYTES={state_bytes}")],
    )
}

/// The C PI on the heater: setpoint steps 35 → 37 °C at 900 s, 60 s before the swap, measured through thermocouple 1.
const CSTH_PI: &str = r#"
[run]
clock = "sim"
[variables]
tc = 1.0
[[instance]]
name = "setpoint"
plugin = "signal"
params = { initial = 35.0, step_times = [900.0], step_values = [37.0] }
alias = { y = "sp" }
[[instance]]
name = "plant"
plugin = "csth"
params = { noise_std = 0.0 }
alias = { valve = { var = "valve", delay = 1 }, thermocouple = "tc", temperature = "y" }
[[instance]]
name = "pi"
plugin = "cpi"
params = { kc = 4.0, ki = 0.02 }
alias = { sp = "sp", y = "y", u = "valve" }
[[loop]]
name = "main"
period = "8s"
tasks = ["setpoint", "plant", "pi"]
"#;

fn csth_pi(dir: &Path) -> Engine {
    Engine::new(build(CSTH_PI, dir).unwrap(), None).unwrap()
}

fn value(engine: &Engine, name: &str) -> f64 {
    engine.pool.data(engine.pool.id(name).unwrap())[0]
}

#[test]
fn a_changed_controller_takes_over_bumplessly_and_a_broken_one_leaves_the_loop_running() {
    let dir = tempfile::tempdir().unwrap();
    cpi(dir.path(), "1.0", 1.0, 8);
    // The changed build (a proportional action twice as strong) and the broken ones, each in a
    // directory of its own (the loader keeps a library per path).
    let build_in = |name: &str, version: &str, scale: f64, state: usize| {
        let d = dir.path().join(name);
        std::fs::create_dir(&d).unwrap();
        cpi(&d, version, scale, state)
    };
    let changed = build_in("changed", "2.0", 2.0, 8);
    let other_state = build_in("other_state", "3.0", 1.0, 16);
    let not_a_library = dir.path().join("notes.so");
    std::fs::write(&not_a_library, "not a library").unwrap();
    let other_ports = multicon_tests::build_gain_plugin(&dir.path().join("changed"));

    let mut engine = csth_pi(dir.path());
    let mut valve = Vec::new();
    let mut errors = Vec::new();
    for n in 0..500u64 {
        if n == 120 {
            // Broken replacements first: each is refused, and the loop runs on with the old one.
            for (path, why) in [
                (&not_a_library, "does not load"),
                (&other_ports, "is plugin 'gain', not 'cpi'"),
                (
                    &other_state,
                    "refused the running instance's state (8 bytes): a state of 8 bytes; this build keeps 16",
                ),
            ] {
                let e = engine.reload("pi", Some(path)).unwrap_err();
                assert!(e.contains(why), "{}: {e}", path.display());
            }
            let message = engine.reload("pi", Some(&changed)).unwrap();
            assert!(message.contains("cpi 1.0 → cpi 2.0"), "{message}");
        }
        engine.step_next().unwrap();
        valve.push(value(&engine, "valve"));
        errors.push(value(&engine, "sp") - value(&engine, "y"));
    }
    let (kc, ki, period) = (4.0, 0.02, 8.0);
    // Before the swap, build 1's law; from the swap on, build 2's velocity form: each output is
    // the last plus 2 kc Δe + ki T e. A swap that skipped the bumpless hand-over would instead
    // jump by (2 - 1) kc e at tick 120.
    for n in 1..500 {
        let scale = if n < 120 { 1.0 } else { 2.0 };
        let own_action = scale * kc * (errors[n] - errors[n - 1]) + ki * period * errors[n];
        let step = valve[n] - valve[n - 1];
        assert!(
            (step - own_action).abs() < 1e-9,
            "tick {n}: the valve moved by {step}, the controller's own action is {own_action}"
        );
    }
    assert!(errors[119].abs() > 0.05, "the swap happens while the controller is acting (e = {})", errors[119]);
    assert!(
        errors[499].abs() < errors[119].abs() / 10.0,
        "the new controller brings the temperature to the setpoint (e = {} at the swap, {} at the end)",
        errors[119],
        errors[499]
    );
}
