//! How much memory a recorded run holds as it gets longer: the default job (four instances, one
//! 8 s loop, simulated time, every tick recorded) saved to an .rrd, with the process's resident
//! set (VmRSS) and its peak (VmHWM) after 10^4, 10^5 and 10^6 ticks. Flat is right: the
//! recording's file grows, the host does not (see `multicon::recorder::segments`).
//!
//! `cargo bench -p multicon --bench rerun_memory` (about a minute in release).

use multicon::diag::Source;
use multicon::engine::Engine;
use multicon::observe::Observer;
use multicon::recorder::RerunRecorder;
use multicon::recorder::segments::segment_path;
use multicon::settings::rerun::RerunSettings;
use multicon::wiring::{BuildOptions, build};
use std::path::Path;
use std::time::Instant;

const CHECKPOINTS: [u64; 3] = [10_000, 100_000, 1_000_000];

/// `VmRSS` and `VmHWM` of this process, in MB.
fn memory_mb() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let field = |name: &str| -> f64 {
        let line = status.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("{name} in status"));
        let kb: f64 = line.split_whitespace().nth(1).and_then(|v| v.parse().ok()).expect("a number of kB");
        kb / 1024.0
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// Bytes written so far, over every segment.
fn recorded_mb(first: &Path) -> f64 {
    let sizes = (0..).map(|i| std::fs::metadata(segment_path(first, i))).take_while(Result::is_ok);
    sizes.map(|m| m.unwrap().len() as f64).sum::<f64>() / 1e6
}

fn main() {
    // `cargo bench` passes --bench (`cargo test --benches` does not: a million ticks is no
    // test); a filter that excludes this bench skips it.
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !args.iter().any(|a| a == "--bench")
        || args.iter().any(|a| !a.starts_with('-') && !"rerun_memory".contains(a.as_str()))
    {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let source = Source::new(multicon::DEFAULT_CONFIG_NAME, multicon::DEFAULT_CONFIG);
    let system = build(source, Path::new("."), &BuildOptions::default()).unwrap();
    let mut engine = Engine::new(system, Some(&dir.path().join("run.csv"))).unwrap();
    let rrd = dir.path().join("run.rrd");
    let settings = RerunSettings { save: Some(rrd.clone()), ..RerunSettings::default() };
    let mut recorder = RerunRecorder::open(&settings, "default").unwrap();
    // Engine::run would call this; step_next runs single ticks.
    recorder.on_start(engine.info(), &engine.pool);
    engine.add_observer(Box::new(recorder));

    let (rss, _) = memory_mb();
    println!("default job recorded to an .rrd (segments of {} chunks)", settings.segment_chunks);
    println!("{:>10} {:>10} {:>10} {:>12} {:>10}", "ticks", "RSS MB", "peak MB", "file MB", "wall s");
    println!("{:>10} {rss:>10.1}", 0);
    let started = Instant::now();
    let mut ticks = 0u64;
    for checkpoint in CHECKPOINTS {
        while ticks < checkpoint {
            engine.step_next();
            ticks += 1;
        }
        let (rss, peak) = memory_mb();
        let wall = started.elapsed().as_secs_f64();
        println!("{ticks:>10} {rss:>10.1} {peak:>10.1} {:>12.1} {wall:>10.1}", recorded_mb(&rrd));
    }
    drop(engine); // ends the recorder: the last segment's footer
    let (rss, peak) = memory_mb();
    let segments = (0..).take_while(|&i| segment_path(&rrd, i).exists()).count();
    println!("finished: RSS {rss:.1} MB, peak {peak:.1} MB, {:.1} MB in {segments} segment(s)", recorded_mb(&rrd));
}
