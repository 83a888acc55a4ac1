//! The Multicon host: loads ACT plugins through the SDK's C ABI, wires their ports to pool
//! variables as a TOML config says, and runs them in loops.
//!
//! Layers, bottom up: config → plan → engine → drivers and observers → CLI. A module imports
//! only from its own layer and the ones below; a type two layers use lives in the lower one.
//! - Foundations: [`ffi`], the only unsafe code: plugin libraries ([`ffi::plugin`]) and the OS
//!   clock; [`act`]: what the engine steps, an instance wherever it runs; [`isolate`]: an
//!   instance in a child process (`multicon worker`), restarted when it dies; [`pool`]: named
//!   variables of any shape, and what records them ([`historian`],
//!   [`summary`]); [`outputs`] (a step's output buffers in one allocation), [`stats`], [`handoff`] (bounded, allocation-free hand-off from the control
//!   thread to a worker thread), [`bytes`] (the binary format snapshots are written in),
//!   [`output`] (what the CLI prints, ending quietly on a closed pipe), [`chart`] (line charts
//!   as PNG), [`modbus`] (Modbus RTU frames, register plans, scaling, the serial line: what
//!   process I/O is made of, running nothing).
//! - Config: [`config`], [`diag`], [`duration`]: the config as written, with places for errors;
//!   [`values`]: its values made port values and durations; [`settings`]: the sections of what
//!   runs beside the loops, checked (`[rerun]`, `[zenoh]` and its key space, `[[serial]]`).
//! - Plan: [`plan`]: the loops, tasks and bindings a run is made of; [`wiring`]: config →
//!   checked [`wiring::System`] (instances created, aliases resolved), with [`units`] (the
//!   units the wiring implies) and [`schedule`] (the `[[schedule]]` entries).
//! - Engine: [`engine`] runs loops, handles faults, applies the schedule, writes and resumes
//!   snapshots and swaps instances for rebuilt plugins; [`observe`]: the one way everything
//!   that watches a run is told of it (the historians, the summaries, the Rerun recorder, the
//!   Zenoh link's publishing are all [`observe::Observer`]s); [`report`]: what a run came to.
//! - Drivers and observers, and what runs the engine: [`recorder`] (a run streamed to Rerun,
//!   off the control path); [`net`] (the pool over Zenoh: keys, wire format, the link driver,
//!   operator commands); [`io`] (process I/O over serial lines, Modbus RTU: the driver, and the
//!   device emulator); [`autotune`] (the `autotune` ACT's experiments, started, watched and
//!   confirmed); [`analysis`] (open-loop frequency response and margins of a wired loop);
//!   [`locus`] (the zeros of RAC's augmented process as λ grows); [`study`] (a config run several times with parameters varied, reduced to a
//!   table); [`reproduce`] (the thesis's figures and claims, run, judged and drawn as a
//!   report); [`console`] (`multicon console`, the operator's terminal screen over the Zenoh
//!   commands); [`scaffold`] (`multicon new plugin`, from the templates in `host/templates/`).
//! - CLI: [`cli`], the `multicon` command.

#![deny(unsafe_code)]

pub mod act;
pub mod analysis;
pub mod autotune;
pub mod bytes;
pub mod chart;
pub mod cli;
pub mod config;
pub mod console;
pub mod diag;
pub mod duration;
pub mod engine;
#[allow(unsafe_code)]
pub mod ffi;
pub mod handoff;
pub mod historian;
pub mod io;
pub mod isolate;
pub mod locus;
pub mod modbus;
pub mod net;
pub mod observe;
pub mod output;
pub mod outputs;
pub mod plan;
pub mod pool;
mod progress;
pub mod recorder;
pub mod report;
pub mod reproduce;
pub mod scaffold;
pub mod schedule;
pub mod settings;
pub mod stats;
pub mod study;
pub mod summary;
pub mod units;
pub mod values;
pub mod wiring;

/// The default job's config, built into the binary so `multicon run` works anywhere.
pub const DEFAULT_CONFIG: &str = include_str!("../../configs/default.toml");
/// The name errors in the built-in config are reported against.
pub const DEFAULT_CONFIG_NAME: &str = "configs/default.toml (built in)";
