//! Once a run is going, a tick makes no heap allocation on the control thread: not in the
//! plugins (through the ABI), the pool, the historian, the Rerun recorder's hand-off (drop mode,
//! the real-time policy), nor the Zenoh link's. allocation-counter replaces this test program's
//! global allocator and counts per thread, so the recorder's and Zenoh's own threads are not
//! counted.

use multicon::diag::Source;
use multicon::engine::{Driver, Engine};
use multicon::net::link::Link;
use multicon::observe::Observer;
use multicon::recorder::RerunRecorder;
use multicon::settings::rerun::{RerunSettings, WhenFull};
use multicon::wiring::{BuildOptions, build};
use std::path::Path;

/// Ticks to run before counting: the first ones size buffers (models, the queue's samples).
const WARM_UP: usize = 50;
const COUNTED: usize = 300;

/// Run `config_file` with a historian, a Rerun recorder and, with `zenoh`, a Zenoh link on a
/// loopback port, and count the control thread's allocations over [`COUNTED`] ticks.
fn allocations_per_counted_ticks(config_file: &str, zenoh: bool) {
    allocations_per_counted_ticks_of(config_file, zenoh, |text| text);
}

/// The same with the config's text changed by `edit` first; returns the engine after the run.
fn allocations_per_counted_ticks_of(config_file: &str, zenoh: bool, edit: impl Fn(String) -> String) -> Engine {
    let probe = allocation_counter::measure(|| drop(std::hint::black_box(vec![1u64; 4])));
    assert_eq!(probe.count_total, 1, "the counting allocator is not installed");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs").join(config_file);
    let mut text = edit(std::fs::read_to_string(&path).unwrap());
    if zenoh {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        text += &format!("\n[zenoh]\nlisten = [\"tcp/127.0.0.1:{port}\"]\n");
    }
    let system = build(Source::new(path.display().to_string(), text), Path::new("."), &BuildOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let system_zenoh = system.zenoh.clone();
    let dir = tempfile::tempdir().unwrap();
    let mut engine = Engine::new(system, Some(&dir.path().join("run.csv"))).unwrap();
    let settings =
        RerunSettings { save: Some(dir.path().join("run.rrd")), when_full: Some(WhenFull::Drop), ..Default::default() };
    let mut recorder = RerunRecorder::open(&settings, "no_alloc").unwrap();
    recorder.on_start(engine.info(), &engine.pool);
    engine.add_observer(Box::new(recorder));
    let mut link = system_zenoh.map(|z| Link::open(&z, &mut engine).unwrap());
    // As Engine::run_with drives them: the link before and after each tick.
    let mut tick = |engine: &mut Engine| {
        let (li, t) = engine.step_next().unwrap();
        if let Some(link) = link.as_mut() {
            link.before_tick(engine, li, t);
            link.after_tick(engine, li, t);
        }
    };
    for _ in 0..WARM_UP {
        tick(&mut engine);
    }
    let info = allocation_counter::measure(|| {
        for _ in 0..COUNTED {
            tick(&mut engine);
        }
    });
    if let Some(link) = link {
        link.close();
    }
    assert_eq!(
        (info.count_total, info.bytes_total),
        (0, 0),
        "{config_file}: {COUNTED} ticks allocated on the control thread"
    );
    engine
}

#[test]
fn the_default_job_ticks_without_allocating() {
    // The adaptive rls -> kfp -> mapc loop on the heater, with its [[summary]] entries.
    allocations_per_counted_ticks("default.toml", false);
}

#[test]
fn a_tick_that_publishes_over_zenoh_does_not_allocate_either() {
    allocations_per_counted_ticks("default.toml", true);
}

#[test]
fn a_tick_that_holds_a_task_and_publishes_its_outputs_stale_does_not_allocate() {
    // `sp` comes from another host and never arrives: every tick holds `mapc` (the heater runs
    // on the held valve), and the link publishes `valve` as stale.
    let remote_setpoint = |text: String| {
        text.replace(r#"alias = { y = "sp" }"#, r#"alias = { y = "sp_local" }"#)
            + "\n[variables]\nsp = { value = 1.0, remote = true }\n"
    };
    let engine = allocations_per_counted_ticks_of("default.toml", true, remote_setpoint);
    let valve = engine.pool.id("valve").unwrap();
    assert_eq!(engine.pool.reported_quality(valve), multicon::pool::Quality::Stale, "valve is held, published stale");
    assert_eq!(engine.loop_mode(0), multicon_sdk::Mode::Manual);
}

#[test]
fn the_csth_smith_pi_loop_ticks_without_allocating() {
    // Ticks 50-350 (400-2800 s): before its [[schedule]] entry at 3600 s, which allocates its
    // log line when it applies.
    allocations_per_counted_ticks("fig2_8.toml", false);
}

#[test]
fn the_gpc_loop_on_the_csth_ticks_without_allocating() {
    // Every tick GPC redoes both Diophantine identities for the whole horizon and the gain row.
    allocations_per_counted_ticks("gpc_csth.toml", false);
}

#[test]
fn the_identification_loop_with_two_estimators_ticks_without_allocating() {
    // Two csth plants and two rls estimators (one with a measured disturbance): the estimator's
    // step, with its Bierman update and outlier guard, allocates nothing.
    allocations_per_counted_ticks("identify_csth.toml", false);
}

#[test]
fn the_rac_loops_tick_without_allocating() {
    // Six loops (setpoint and five RACs on Rohrs plants): 300 engine ticks are 50 samples of each
    // loop, past the identification into the control law and the estimator's updates.
    allocations_per_counted_ticks("rac_delay.toml", false);
}

#[test]
fn the_mkfp_prediction_study_ticks_without_allocating() {
    // Three kfp predictors (the time-varying filter, N = 8, with free response, step response
    // and G_f every sample) on the ctf plant of section 4.2.4.
    allocations_per_counted_ticks("fig4_3.toml", false);
}

#[test]
fn the_steady_state_kfp_ticks_without_allocating_either() {
    // adaptive = false: the Riccati solution at the first tick (in the warm-up), then the fixed
    // gain.
    let steady = |text: String| {
        let edited = text.replace("n2 = 13 }", "n2 = 13, adaptive = false }");
        assert_ne!(edited, text, "fig4_3.toml changed");
        edited
    };
    let engine = allocations_per_counted_ticks_of("fig4_3.toml", false, steady);
    let gain = engine.pool.data(engine.pool.id("kfp_r120.gain").unwrap());
    assert!(gain.iter().all(|g| g.is_finite()) && gain[gain.len() - 1] > 0.0, "{gain:?}");
}

#[test]
fn an_autotune_relay_experiment_steps_without_allocating() {
    // Started at the first tick (its start is logged in the warm-up); 60 cycles to measure, so
    // the counted ticks are all relay steps: sampling, switching, checking the cycles.
    let engine = allocations_per_counted_ticks_of("autotune_csth.toml", false, |text| {
        // Only the first schedule entry (the later ones change modes, which would log).
        let first = text.find("[[schedule]]").unwrap();
        let second = first + 1 + text[first + 1..].find("[[schedule]]").unwrap();
        text[..second]
            .replacen("at = \"400s\"", "at = \"8s\"", 1)
            .replace("relay_amplitude = 5.0,", "relay_amplitude = 5.0, cycles = 60,")
            .replace("max_duration = 3000.0", "max_duration = 9000.0")
    });
    let state = engine.pool.data(engine.pool.id("tune.state").unwrap())[0];
    assert_eq!(state, 2.0, "the relay was running in the counted ticks");
}

#[test]
fn an_isolated_instance_steps_without_allocating_in_the_parent() {
    use multicon::act::{Act, Inputs, Outputs};
    use multicon::ffi::plugin::{PluginRegistry, Tick, default_search_path};
    use multicon::isolate::{IsolatedInstance, Isolation};
    use multicon_sdk::{Mode, Shape};
    let lib = PluginRegistry::new(default_search_path()).get("tf", Path::new(".")).unwrap();
    let params = [
        (Shape::vector(3), vec![0.0, 0.2, 0.1]),
        (Shape::vector(3), vec![1.0, -1.2, 0.35]),
        (Shape::scalar(), vec![1.0]),
        (Shape::scalar(), vec![0.1]),
        (Shape::scalar(), vec![7.0]),
    ];
    // Checkpoints every third step: both kinds of answer are counted.
    let mut isolation = Isolation::new(std::time::Duration::from_secs(5), 3);
    isolation.worker_exe = Some(env!("CARGO_BIN_EXE_multicon").into());
    let mut tf = IsolatedInstance::create(lib, "tf", &params, 1.0, &isolation).unwrap();
    let mut outputs = Outputs::for_shapes(tf.output_shapes());
    let mut tick = Tick { time: 0.0, period: 1.0, tick: 0, mode: Mode::Auto };
    let mut step = |outputs: &mut Outputs| {
        let u = [tick.tick as f64];
        tf.step(&tick, &Inputs::Slices(&[&u[..]]), outputs).unwrap();
        tick.tick += 1;
    };
    for _ in 0..WARM_UP {
        step(&mut outputs);
    }
    let info = allocation_counter::measure(|| {
        for _ in 0..COUNTED {
            step(&mut outputs);
        }
    });
    assert_eq!((info.count_total, info.bytes_total), (0, 0), "{COUNTED} isolated steps allocated in the parent");
}
