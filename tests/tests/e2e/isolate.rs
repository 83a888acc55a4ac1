//! Isolated instances: real worker processes (the `multicon` binary in its worker mode) running
//! the `tf` plugin and a C plugin compiled here that crashes, aborts, exits, spins or fails on
//! command (tests/plugins/crash.c). What a crash costs is an error naming it, a restart from
//! the checkpoint, and no process left behind.

use multicon::act::{Act, Inputs, Outputs};
use multicon::ffi::plugin::{CreateError, Instance, PluginLibrary, PluginRegistry, Tick, default_search_path};
use multicon::isolate::{Backoff, IsolatedInstance, Isolation};
use multicon_sdk::{Mode, Shape};
use multicon_tests::{Csv, build, build_c_plugin, build_in, multicon_bin, workspace_root};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Long enough that a loaded machine never misses it by accident; the spin test's is shorter.
const DEADLINE: Duration = Duration::from_secs(5);
const MS: Duration = Duration::from_millis(1);

/// What the crash plugin's `fail` parameter tells its next step to do (crash.c).
const FAIL_SEGFAULT: f64 = 1.0;
const FAIL_ABORT: f64 = 2.0;
const FAIL_SPIN: f64 = 3.0;
const FAIL_EXIT: f64 = 4.0;
const FAIL_PRINT: f64 = 5.0;
const FAIL_ERROR: f64 = 6.0;
const FAIL_NO_SAVE: f64 = 7.0;

/// tests/plugins/crash.c built into `dir`.
fn build_crash_plugin(dir: &Path) -> std::path::PathBuf {
    let code = std::fs::read_to_string(workspace_root().join("tests/plugins/crash.c")).expect("crash.c");
    build_c_plugin(&code, "crash", dir, &[])
}

fn crash_library(dir: &Path) -> Arc<PluginLibrary> {
    let path = build_crash_plugin(dir);
    Arc::new(PluginLibrary::load(&path).unwrap_or_else(|e| panic!("{e}")))
}

/// A port's index in the plugin's table, by name (what `set_param` takes).
fn port(act: &dyn Act, name: &str) -> usize {
    act.library().port_index(name).unwrap_or_else(|| panic!("the crash plugin has no port '{name}'"))
}

fn crash_params(gain: f64, fail: f64) -> Vec<(Shape, Vec<f64>)> {
    vec![(Shape::scalar(), vec![gain]), (Shape::scalar(), vec![fail])]
}

/// Checkpoints every `checkpoint` steps, restarts 1 ms after a death (the tests count restarts,
/// not wait for them), workers from the `multicon` binary cargo built.
fn isolation(deadline: Duration, checkpoint: u64) -> Isolation {
    let mut isolation = Isolation::new(deadline, checkpoint);
    isolation.backoff = Backoff { first: MS, max: MS, healthy_steps: 1000 };
    isolation.worker_exe = Some(multicon_bin());
    isolation
}

fn crash_instance(dir: &Path, checkpoint: u64) -> IsolatedInstance {
    let isolation = isolation(DEADLINE, checkpoint);
    IsolatedInstance::create(crash_library(dir), "c1", &crash_params(2.0, 0.0), 0.01, &isolation)
        .unwrap_or_else(|e| panic!("{e}"))
}

fn tick(k: u64) -> Tick {
    Tick { time: k as f64 * 0.01, period: 0.01, tick: k, mode: Mode::Auto }
}

/// One step of the crash plugin with input `u`: (y, count).
fn step(act: &mut dyn Act, k: u64, u: f64) -> Result<(f64, f64), String> {
    let mut outputs = Outputs::zeros([1, 1]);
    let input = [u];
    act.step(&tick(k), &Inputs::Slices(&[&input[..]]), &mut outputs)?;
    Ok((outputs.get(0)[0], outputs.get(1)[0]))
}

/// The step count a crash state holds.
fn count_in(state: &[u8]) -> u64 {
    u64::from_ne_bytes(state.try_into().expect("8 bytes of state"))
}

/// Process `pid` is not a child of this one, not even a zombie: it was reaped.
fn assert_reaped(pid: u32) {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return; // gone
    };
    // pid (comm) state ppid ...: the fields after the last ')'.
    let fields: Vec<&str> = stat[stat.rfind(')').unwrap() + 1..].split_whitespace().collect();
    assert_ne!(fields[1].parse::<u32>().unwrap(), std::process::id(), "worker {pid} is still ours: {stat}");
}

/// The error of a call made while the process is down or starting again (not a new failure).
fn waiting(e: &str) -> bool {
    e.starts_with("the isolated process is down (it ") || e.starts_with("the isolated process is restarting (")
}

/// Step until a step fails other than by waiting for a restart; the error.
fn step_until_it_fails(act: &mut dyn Act, k: u64) -> String {
    let start = Instant::now();
    loop {
        match step(act, k, 1.0) {
            Ok(out) => panic!("step {k} succeeded: {out:?}"),
            Err(e) if waiting(&e) => {}
            Err(e) => return e,
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no failure within a minute");
        std::thread::sleep(MS);
    }
}

/// Call `f` until it stops saying the process is restarting; its result.
fn after_restart<T>(mut f: impl FnMut() -> Result<T, String>) -> Result<T, String> {
    let start = Instant::now();
    loop {
        match f() {
            Err(e) if waiting(&e) => {
                assert!(start.elapsed() < Duration::from_secs(60), "not restarted within a minute: {e}");
                std::thread::sleep(MS);
            }
            other => return other,
        }
    }
}

#[test]
fn an_isolated_tf_gives_the_in_process_outputs_bit_for_bit() {
    let lib = PluginRegistry::new(default_search_path()).get("tf", Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
    // Second order, two samples of delay, seeded output noise: every part of its state matters.
    let params = vec![
        (Shape::vector(3), vec![0.0, 0.2, 0.1]),
        (Shape::vector(3), vec![1.0, -1.2, 0.35]),
        (Shape::scalar(), vec![2.0]),
        (Shape::scalar(), vec![0.1]),
        (Shape::scalar(), vec![42.0]),
    ];
    let mut local = Instance::create(lib.clone(), "tf", &params, 0.5).unwrap();
    let mut isolated = IsolatedInstance::create(lib, "tf", &params, 0.5, &isolation(DEADLINE, 7)).unwrap();
    assert_eq!(Act::output_shapes(&isolated), Act::output_shapes(&local), "the model's open shape, as created");
    let mut outs = [Outputs::for_shapes(Act::output_shapes(&local)), Outputs::for_shapes(Act::output_shapes(&local))];
    let num = [0.0, 0.3, -0.05];
    for k in 0..3000u64 {
        let u = [(k as f64 * 0.37).sin() * 10.0 + if k % 97 == 0 { 1e-300 } else { 0.0 }];
        let mode = if (1000..1200).contains(&k) { Mode::Manual } else { Mode::Auto };
        let t = Tick { time: k as f64 * 0.5, period: 0.5, tick: k, mode };
        let acts: [&mut dyn Act; 2] = [&mut local, &mut isolated];
        for (act, out) in acts.into_iter().zip(outs.iter_mut()) {
            if k == 1000 || k == 1200 {
                act.set_mode(&t, &Inputs::Slices(&[&u[..]]), out).unwrap();
            }
            if k == 2000 {
                act.set_param(3, Shape::vector(3), &num).unwrap();
            }
            act.step(&t, &Inputs::Slices(&[&u[..]]), out).unwrap();
        }
        let bits = |o: &Outputs| o.values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&outs[1]), bits(&outs[0]), "step {k}");
    }
    assert_eq!(isolated.save_state().unwrap(), local.save_state().unwrap());
    assert!(outs[0].get(0)[0] != 0.0, "the filter ran");
    assert_eq!(isolated.restarts(), 0);
}

#[test]
fn a_segfault_an_abort_and_an_exit_are_errors_that_name_them() {
    let dir = tempfile::tempdir().unwrap();
    for (fail, ending) in
        [(FAIL_SEGFAULT, "died of SIGSEGV"), (FAIL_ABORT, "died of SIGABRT"), (FAIL_EXIT, "exited with status 7")]
    {
        let mut c = crash_instance(dir.path(), 1);
        assert_eq!(step(&mut c, 0, 1.5).unwrap(), (3.0, 1.0));
        let pid = c.pid().unwrap();
        c.set_param(port(&c, "fail"), Shape::scalar(), &[fail]).unwrap();
        let err = step(&mut c, 1, 1.0).unwrap_err();
        assert!(err.starts_with(&format!("the isolated process {ending}; restarting in")), "fail = {fail}: {err}");
        assert_eq!(c.pid(), None, "no process until the restart");
        assert_reaped(pid);
    }
}

#[test]
fn a_step_that_spins_is_killed_at_the_deadline_and_reaped() {
    let dir = tempfile::tempdir().unwrap();
    let deadline = Duration::from_millis(200);
    let mut c = IsolatedInstance::create(
        crash_library(dir.path()),
        "spinner",
        &crash_params(1.0, 0.0),
        0.2,
        &isolation(deadline, 1),
    )
    .unwrap();
    step(&mut c, 0, 1.0).unwrap();
    let pid = c.pid().unwrap();
    c.set_param(port(&c, "fail"), Shape::scalar(), &[FAIL_SPIN]).unwrap();
    let start = Instant::now();
    let err = step(&mut c, 1, 1.0).unwrap_err();
    let took = start.elapsed();
    assert!(err.starts_with("the isolated process did not answer within 200 ms; killed"), "{err}");
    assert!(took >= deadline, "it waited the deadline: {took:?}");
    assert!(took < Duration::from_secs(5), "it did not wait much longer than the deadline: {took:?}");
    assert_reaped(pid);
    // The new process replays the change to 3 and would spin again: the call that starts it
    // changes it back.
    after_restart(|| c.set_param(port(&c, "fail"), Shape::scalar(), &[0.0])).unwrap();
    assert_eq!(step(&mut c, 1, 1.0).unwrap(), (1.0, 2.0), "on from the checkpoint of step 0");
    assert_eq!(c.restarts(), 1);
}

#[test]
fn after_a_death_it_restarts_from_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = crash_instance(dir.path(), 10);
    for k in 0..25 {
        assert_eq!(step(&mut c, k, 1.0).unwrap().1, (k + 1) as f64);
    }
    // Killed from outside between steps: the checkpoint is the one of step 20.
    let pid = c.pid().unwrap();
    let killed = Command::new("kill").args(["-KILL", &pid.to_string()]).status().unwrap();
    assert!(killed.success());
    let err = step_until_it_fails(&mut c, 25);
    assert!(err.starts_with("the isolated process died of SIGKILL; restarting in"), "{err}");
    assert_reaped(pid);
    let (y, count) = after_restart(|| step(&mut c, 25, 4.0)).unwrap();
    assert_eq!((y, count), (8.0, 21.0), "gain 2 and the count of the checkpoint, stepped once");
    assert_eq!(c.restarts(), 1);
    assert_ne!(c.pid(), Some(pid));
    assert_eq!(step(&mut c, 26, 1.0).unwrap().1, 22.0);
}

#[test]
fn a_hundred_crashes_in_a_row_are_a_hundred_restarts() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = crash_instance(dir.path(), 1);
    for k in 0..5 {
        step(&mut c, k, 1.0).unwrap();
    }
    // The change is checkpointed with the state: every new process replays it, and crashes.
    c.set_param(port(&c, "fail"), Shape::scalar(), &[FAIL_SEGFAULT]).unwrap();
    let mut pids = vec![c.pid().unwrap()];
    for crash in 0..100 {
        let err = step_until_it_fails(&mut c, 5);
        assert!(err.contains("died of SIGSEGV"), "crash {crash}: {err}");
        assert_eq!(c.restarts(), crash, "crash {crash}");
        let pid = after_restart(|| c.set_param(port(&c, "gain"), Shape::scalar(), &[2.0]).map(|()| c.pid().unwrap()));
        pids.push(pid.unwrap());
    }
    assert_eq!(c.restarts(), 100);
    c.set_param(port(&c, "fail"), Shape::scalar(), &[0.0]).unwrap();
    assert_eq!(step(&mut c, 5, 1.5).unwrap(), (3.0, 6.0), "the count of step 5 goes on");
    assert_eq!(c.restarts(), 100);
    for pid in &pids[..100] {
        assert_reaped(*pid);
    }
    let distinct: std::collections::HashSet<_> = pids.iter().collect();
    assert_eq!(distinct.len(), 101, "a process per start");
}

#[test]
fn the_state_round_trips_through_the_worker() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = crash_instance(dir.path(), 0);
    for k in 0..7 {
        step(&mut c, k, 1.0).unwrap();
    }
    let state = c.save_state().unwrap();
    assert_eq!(count_in(&state), 7);
    for k in 7..10 {
        step(&mut c, k, 1.0).unwrap();
    }
    c.load_state(&state).unwrap();
    assert_eq!(step(&mut c, 10, 1.0).unwrap().1, 8.0);
    let err = c.load_state(&[1, 2, 3]).unwrap_err();
    assert_eq!(err, "the state of crash is its 8-byte step count");
    // The loaded state is the checkpoint: a restart goes on from it.
    c.load_state(&20u64.to_ne_bytes()).unwrap();
    let pid = c.pid().unwrap();
    Command::new("kill").args(["-TERM", &pid.to_string()]).status().unwrap();
    assert!(step_until_it_fails(&mut c, 11).contains("died of SIGTERM"));
    assert_eq!(after_restart(|| step(&mut c, 11, 1.0)).unwrap().1, 21.0);
}

/// Kill the worker from outside and step until the new one answers: its outputs.
fn kill_and_restart(c: &mut IsolatedInstance, k: u64, u: f64) -> (f64, f64) {
    let pid = c.pid().unwrap();
    Command::new("kill").args(["-TERM", &pid.to_string()]).status().unwrap();
    assert!(step_until_it_fails(c, k).contains("died of SIGTERM"));
    after_restart(|| step(c, k, u)).unwrap()
}

#[test]
fn changes_not_checkpointed_are_replayed_and_checkpointed_ones_are_created_with() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = crash_instance(dir.path(), 0);
    for k in 0..3 {
        step(&mut c, k, 1.0).unwrap();
    }
    // Saving fails from now on: both changes wait, in order, to be replayed on a new instance.
    c.set_param(port(&c, "fail"), Shape::scalar(), &[FAIL_NO_SAVE]).unwrap();
    c.set_param(port(&c, "gain"), Shape::scalar(), &[5.0]).unwrap();
    assert_eq!(step(&mut c, 3, 1.0).unwrap(), (5.0, 4.0));
    assert_eq!(kill_and_restart(&mut c, 4, 1.0), (5.0, 1.0), "gain 5 replayed on a fresh instance");
    assert!(c.save_state().unwrap_err().contains("asked not to save"), "fail = 7 replayed too");
    // Saved with the change: the checkpoint has gain 5, fail 0 and the count.
    c.set_param(port(&c, "fail"), Shape::scalar(), &[0.0]).unwrap();
    step(&mut c, 5, 1.0).unwrap();
    assert_eq!(kill_and_restart(&mut c, 6, 2.0), (10.0, 2.0), "created with gain 5, from the count of the change");
    assert_eq!(c.restarts(), 2);
}

#[test]
fn a_plugin_error_or_print_is_no_crash() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = crash_instance(dir.path(), 1);
    let pid = c.pid();
    c.set_param(port(&c, "fail"), Shape::scalar(), &[FAIL_ERROR]).unwrap();
    assert_eq!(step(&mut c, 0, 1.0).unwrap_err(), "asked to fail (fail = 6)");
    // What it prints goes to standard error, not into the protocol.
    c.set_param(port(&c, "fail"), Shape::scalar(), &[FAIL_PRINT]).unwrap();
    assert_eq!(step(&mut c, 1, 1.0).unwrap(), (2.0, 1.0));
    let refused = c.set_param(port(&c, "fail"), Shape::scalar(), &[9.0]).unwrap_err();
    assert_eq!(refused, "fail must be a whole number from 0 to 7");
    let mut outputs = Outputs::zeros([1, 1]);
    c.set_mode(&Tick { mode: Mode::Manual, ..tick(2) }, &Inputs::Slices(&[&[5.0][..]]), &mut outputs).unwrap();
    assert_eq!(outputs.values(), [10.0, 1.0], "set_mode writes the outputs through the worker");
    assert_eq!((c.pid(), c.restarts()), (pid, 0), "the same process throughout");
}

#[test]
fn a_refused_instance_is_refused_as_in_process() {
    let dir = tempfile::tempdir().unwrap();
    let lib = crash_library(dir.path());
    let params = crash_params(1.0, 9.0);
    let local = Instance::create(lib.clone(), "c", &params, 0.01).err().unwrap();
    let isolated = IsolatedInstance::create(lib, "c", &params, 0.01, &isolation(DEADLINE, 1)).err().unwrap();
    assert_eq!(isolated, local);
    assert!(matches!(isolated, CreateError::Refused(_)));
}

#[test]
fn dropping_the_instance_ends_its_process() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = crash_instance(dir.path(), 1);
    step(&mut c, 0, 1.0).unwrap();
    let pid = c.pid().unwrap();
    drop(c);
    assert_reaped(pid);
}

/// A worker whose parent is gone (its end of the requests pipe closed) ends even while its
/// plugin spins and nobody kills it.
#[test]
fn a_worker_stuck_in_its_plugin_ends_when_its_parent_goes() {
    use multicon::isolate::protocol::{self as p};
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let lib = crash_library(dir.path());
    let mut worker =
        Command::new(multicon_bin()).arg("worker").stdin(Stdio::piped()).stdout(Stdio::piped()).spawn().unwrap();
    let mut requests = worker.stdin.take().unwrap();
    let mut frame = Vec::new();
    p::encode_init(&mut frame, (&lib.path, "orphan", 0.01), &crash_params(1.0, FAIL_SPIN), None, &[]);
    requests.write_all(&frame).unwrap();
    // Its answer to INIT says it is ready (one request at a time); the step never answers.
    let mut answers = worker.stdout.take().unwrap();
    let mut header = [0u8; 5];
    std::io::Read::read_exact(&mut answers, &mut header).unwrap();
    assert_eq!(header[4], p::OK, "INIT answered");
    let mut rest = vec![0; u32::from_le_bytes(header[..4].try_into().unwrap()) as usize - 1];
    std::io::Read::read_exact(&mut answers, &mut rest).unwrap();
    p::begin(&mut frame, p::STEP);
    p::put_tick(&mut frame, tick(0));
    p::put_u8(&mut frame, 0);
    p::put_u32(&mut frame, 1);
    p::put_values(&mut frame, &[1.0]);
    p::put_u32(&mut frame, 2);
    p::put_values(&mut frame, &[0.0]);
    p::put_values(&mut frame, &[0.0]);
    p::finish(&mut frame);
    requests.write_all(&frame).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    assert!(worker.try_wait().unwrap().is_none(), "spinning in its step");
    drop(requests);
    let start = Instant::now();
    let status = loop {
        if let Some(status) = worker.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > Duration::from_secs(30) {
            worker.kill().unwrap();
            panic!("the orphaned worker still runs after 30 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(status.success(), "{status:?}");
}

// ---------------------------------------------------------------------------------------------
// Through the config and the engine: `isolate = true` on an [[instance]].

/// Two loops: `other` (a ramp, the host's other work, recorded) and `guarded`, the crash
/// plugin isolated; `run` is the `[run]` section's body, `periods` the two loops' periods,
/// `isolation` the isolated instance's own keys, and `rest` what follows (schedule entries).
fn guarded_config(run: &str, periods: (&str, &str), isolation: &str, rest: &str) -> String {
    let (other, guarded) = periods;
    format!(
        r#"
[system]
plugin_path = ["."]
[run]
{run}
[[instance]]
name = "ramp"
plugin = "signal"
params = {{ ramp_rate = 1.0 }}
alias = {{ y = "clock" }}
[[instance]]
name = "crash"
plugin = "crash"
isolate = true
{isolation}
alias = {{ u = "clock", y = "y", count = "count" }}
[[loop]]
name = "other"
period = "{other}"
tasks = ["ramp"]
[[loop]]
name = "guarded"
period = "{guarded}"
tasks = ["crash"]
[[historian]]
file = "other.csv"
loop = "other"
[[historian]]
file = "guarded.csv"
loop = "guarded"
variables = ["y", "count", "crash.restarts", "guarded.mode"]
{rest}"#
    )
}

/// The simulated guarded config: 1 s loops, and a deadline (5 s) far longer than the other
/// loop's period, so a host that waited for it on a death would overrun; restarts 1 to 4 ms
/// after a death.
fn guarded_engine(dir: &Path) -> multicon::engine::Engine {
    build_crash_plugin(dir);
    let isolation = "deadline = \"5s\"\ncheckpoint = 1\nbackoff = { first = \"1ms\", max = \"4ms\" }";
    let config = guarded_config("clock = \"sim\"", ("1s", "1s"), isolation, "");
    multicon::engine::Engine::new(build_in(&config, dir), None).unwrap()
}

fn set_fail(engine: &mut multicon::engine::Engine, fail: f64) -> Result<(), String> {
    let change = multicon::plan::ParamChange { instance: "crash".into(), param: "fail".into(), data: vec![fail] };
    engine.set_params(&[change])
}

#[test]
fn a_host_survives_a_hundred_crashes_of_an_isolated_instance_its_other_loop_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let mut engine = guarded_engine(dir.path());
    let (other, guarded) = (engine.loop_index("other").unwrap(), engine.loop_index("guarded").unwrap());
    let var = |e: &multicon::engine::Engine, name: &str| e.pool.data(e.pool.id(name).unwrap())[0];
    let (mut crashes, mut recovered, mut healthy) = (0u64, 0u64, 0u64);
    let mut counts_at_crash = Vec::new();
    // Restarts wait for processes to start: bounded by a generous time, not a tick count, which
    // a busy machine would run through faster than its workers start.
    let started = Instant::now();
    while recovered < 100 || healthy < 3 {
        assert!(started.elapsed() < Duration::from_secs(600), "stuck after {crashes} crashes");
        let (li, _) = engine.step_next().unwrap();
        if li != guarded {
            continue;
        }
        match engine.loop_mode(guarded) {
            Mode::Auto => {
                healthy += 1;
                if healthy == 3 && crashes < 100 {
                    counts_at_crash.push(var(&engine, "count"));
                    set_fail(&mut engine, FAIL_SEGFAULT).unwrap();
                    crashes += 1;
                }
            }
            // Down: the loop holds its outputs in manual until its process is back, then the
            // operator (this test) stops the crashes and returns it to auto.
            Mode::Manual if var(&engine, "crash.restarts") as u64 == crashes => {
                set_fail(&mut engine, 0.0).unwrap();
                engine.set_loop_mode(guarded, Mode::Auto).unwrap();
                (healthy, recovered) = (0, recovered + 1);
            }
            Mode::Manual => {}
        }
    }
    let report = engine.run(&multicon::engine::RunOptions::simulated(Duration::ZERO));
    let (o, g) = (&report.loops[other], &report.loops[guarded]);
    assert_eq!(g.restarts, [("crash".to_string(), 100)], "{g:?}");
    assert_eq!(g.faults.len(), 100, "each crash is a fault of the guarded loop");
    assert!(g.faults[0].contains("died of SIGSEGV"), "{:?}", g.faults[0]);
    assert_eq!(o.faults.len() + o.overruns as usize, 0, "the other loop: no fault, no overrun: {o:?}");
    let rows = Csv::read(&dir.path().join("other.csv")).rows;
    assert_eq!(rows.len() as u64, o.ticks, "a historian row for every tick of the other loop");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[1], k as f64, "the other loop's ramp at tick {k}");
    }
    let guarded_rows = Csv::read(&dir.path().join("guarded.csv"));
    assert_eq!(guarded_rows.column("crash.restarts").last(), Some(&100.0), "the restarts are recorded");
    // Each restart goes on from the checkpoint of the step before the crash: the count never
    // goes back further than that.
    let count = guarded_rows.column("count");
    assert!(count.windows(2).all(|w| w[1] >= w[0]), "the step count never goes back");
    assert!(count.last().unwrap() > counts_at_crash.last().unwrap());
}

#[test]
fn isolate_settings_are_checked_where_they_are_written() {
    let dir = tempfile::tempdir().unwrap();
    build_crash_plugin(dir.path());
    let config = |extra: &str| {
        format!(
            "[[instance]]\nname = \"c\"\nplugin = \"crash\"\n{extra}\n[[loop]]\nname = \"l\"\nperiod = \"1s\"\ntasks = [\"c\"]\n"
        )
    };
    for (extra, line, message) in [
        ("deadline = \"1s\"", 4, "add isolate = true"),
        ("isolate = true\ndeadline = \"1ms\"", 5, "shorter than 10ms"),
        ("isolate = true\ncheckpoint = 0", 5, "checkpoint: 0 is not a number of steps"),
        ("isolate = true\nbackoff = { first = \"1s\", max = \"10ms\" }", 5, "max (10ms) is below first (1s)"),
        ("isolate = true\nbackoff = { often = \"1s\" }", 5, "unknown key 'often'"),
    ] {
        let err = build(&config(extra), dir.path()).err().unwrap_or_else(|| panic!("{extra}: accepted")).to_string();
        assert!(err.contains(&format!("test.toml:{line}:")) && err.contains(message), "{extra}:\n{err}");
    }
}

/// `multicon run` in real time: an isolated instance told to spin is killed at its deadline, its
/// loop goes to manual with outputs held and, once its process is back, a scheduled switch to
/// auto resumes it; the run's summary says what happened, and the other loop's historian has a
/// row for every tick it ran. (The switch comes 2.7 s after the hang: time for the worker to
/// start again on a busy machine.)
#[test]
fn a_hanging_isolated_instance_is_killed_at_its_deadline_in_a_real_time_run() {
    let dir = tempfile::tempdir().unwrap();
    build_crash_plugin(dir.path());
    let schedule = "[[schedule]]\nat = \"300ms\"\nset = { \"crash.fail\" = 3 }\n\
                    [[schedule]]\nat = \"3s\"\nset = { \"crash.fail\" = 0 }\nmode = { guarded = \"auto\" }\n";
    let isolation = "deadline = \"30ms\"\nbackoff = { first = \"20ms\", max = \"20ms\" }";
    let config = guarded_config("clock = \"realtime\"\nduration = \"4s\"", ("10ms", "50ms"), isolation, schedule);
    std::fs::write(dir.path().join("hang.toml"), &config).unwrap();
    let out = Command::new(multicon_bin()).args(["run", "hang.toml"]).current_dir(dir.path()).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(3), "a task faulted: exit code 3\n{stdout}\n{stderr}");
    assert!(stdout.contains("fault: crash: the isolated process did not answer within 30 ms; killed"), "{stdout}");
    assert!(stdout.contains("restarts: isolated instance 'crash' started again 1 time(s)"), "{stdout}");
    let guarded = Csv::read(&dir.path().join("guarded.csv"));
    let (mode, restarts, y) = (guarded.column("guarded.mode"), guarded.column("crash.restarts"), guarded.column("y"));
    let t = guarded.column("t");
    let manual: Vec<usize> = (0..t.len()).filter(|&k| mode[k] == 0.0).collect();
    assert!(!manual.is_empty(), "the loop went to manual");
    let (first, last) = (manual[0], *manual.last().unwrap());
    assert!(
        t[first] >= 0.3 && t[last] < 3.0,
        "manual from the hang to the scheduled auto: {} to {}",
        t[first],
        t[last]
    );
    assert!(manual.iter().all(|&k| y[k] == y[first]), "outputs held while in manual");
    assert_eq!(restarts.last(), Some(&1.0));
    assert!(y.last().unwrap() > &y[first], "stepping again after the switch to auto");
    // The other loop: a row for every tick it ran (ticks it missed while the deadline ran out
    // are counted as overruns, not lost rows).
    let other = Csv::read(&dir.path().join("other.csv"));
    let line = stdout.lines().find(|l| l.starts_with("other ")).unwrap_or_else(|| panic!("{stdout}"));
    let ticks: usize = line.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert_eq!(other.rows.len(), ticks, "{line}");
}

/// configs/isolated_pi.toml computes, with its PI in a worker process, what the same config
/// computes with the PI in process, bit for bit: the historian files are equal byte for byte.
#[test]
fn the_shipped_isolated_config_computes_what_the_in_process_one_does() {
    let text = std::fs::read_to_string(workspace_root().join("configs/isolated_pi.toml")).unwrap();
    let in_process: String = text
        .lines()
        .filter(|l| !["isolate", "deadline", "checkpoint", "backoff"].iter().any(|k| l.starts_with(k)))
        .map(|l| l.replace(", \"pi.restarts\"", "") + "\n")
        .collect();
    assert_ne!(in_process, text);
    let run = |config: &str, name: &str| {
        let dir = tempfile::tempdir().unwrap();
        let mut system = build(config, dir.path()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let until = system.duration.unwrap();
        system.historians[0].file = dir.path().join("run.csv");
        let mut engine = multicon::engine::Engine::new(system, None).unwrap();
        let report = engine.run(&multicon::engine::RunOptions::simulated(until));
        assert!(report.loops[0].faults.is_empty() && report.loops[0].restarts.is_empty(), "{name}: {report:?}");
        Csv::read(&dir.path().join("run.csv"))
    };
    let (isolated, plain) = (run(&text, "isolated"), run(&in_process, "in process"));
    assert_eq!(isolated.rows.len(), 150);
    for column in ["sp", "y", "valve", "main.mode"] {
        let (a, b) = (isolated.column(column), plain.column(column));
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "{column} differs");
    }
    assert!(isolated.column("pi.restarts").iter().all(|&r| r == 0.0));
}

/// An isolated instance's worker logs as much as `multicon` does: the C gain plugin's debug line
/// on creation ("gain instance created") is printed with `-v` and not without, as it is when the
/// instance runs in process.
#[test]
fn an_isolated_instances_log_follows_the_command_lines_verbosity() {
    let dir = tempfile::tempdir().unwrap();
    multicon_tests::build_gain_plugin(dir.path());
    let config = "[system]\nplugin_path = [\".\"]\n[run]\nclock = \"simulated\"\nduration = \"3s\"\n\
                  [[instance]]\nname = \"g\"\nplugin = \"gain\"\nisolate = true\nparams = { gain = 2.0 }\n\
                  alias = { u = \"u\", y = \"y\", saturated = \"sat\" }\n\
                  [[loop]]\nname = \"l\"\nperiod = \"1s\"\ntasks = [\"g\"]\n[variables]\nu = 1.0\n";
    std::fs::write(dir.path().join("gain.toml"), config).unwrap();
    let run = |flags: &[&str]| {
        let out = Command::new(multicon_bin())
            .args(flags)
            .args(["run", "gain.toml"])
            .current_dir(dir.path())
            .env_remove("RUST_LOG")
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let verbose = run(&["-v"]);
    assert!(verbose.contains("gain instance created"), "the worker logs at debug with -v:\n{verbose}");
    let normal = run(&[]);
    assert!(!normal.contains("gain instance created"), "and not without:\n{normal}");
    let quiet = run(&["-q"]);
    assert!(!quiet.contains(" INFO "), "nor at info with -q:\n{quiet}");
}

/// A reloaded isolated instance (a new worker process, whose own count starts at 0) goes on
/// counting its restarts where the old one left off: `crash.restarts` and the loop's report
/// say 2 after a crash, a reload and another crash, not 1.
#[test]
fn restarts_are_counted_on_across_a_reload() {
    let dir = tempfile::tempdir().unwrap();
    let mut engine = guarded_engine(dir.path());
    let guarded = engine.loop_index("guarded").unwrap();
    let restarts = |e: &multicon::engine::Engine| e.pool.data(e.pool.id("crash.restarts").unwrap())[0];
    let crash_and_recover = |engine: &mut multicon::engine::Engine, expected: f64| {
        set_fail(engine, FAIL_SEGFAULT).unwrap();
        let started = Instant::now();
        while !(engine.loop_mode(guarded) == Mode::Manual && restarts(engine) == expected) {
            assert!(started.elapsed() < Duration::from_secs(120), "no restart {expected}: at {}", restarts(engine));
            engine.step_next().unwrap();
        }
        set_fail(engine, 0.0).unwrap();
        engine.set_loop_mode(guarded, Mode::Auto).unwrap();
        for _ in 0..4 {
            engine.step_next().unwrap();
        }
        assert_eq!(engine.loop_mode(guarded), Mode::Auto, "running again after restart {expected}");
    };
    crash_and_recover(&mut engine, 1.0);
    let message = engine.reload("crash", None).unwrap();
    assert!(message.contains("reloaded"), "{message}");
    crash_and_recover(&mut engine, 2.0);
    let report = engine.run(&multicon::engine::RunOptions::simulated(Duration::ZERO));
    assert_eq!(report.loops[guarded].restarts, [("crash".to_string(), 2)]);
}
