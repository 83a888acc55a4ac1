//! The Multicon host: loads ACT plugins through the SDK's C ABI, wires their ports to pool
//! variables as a TOML config says, and runs them in loops.
//!
//! Layers, bottom up:
//! - [`ffi`]: the only unsafe code: plugin libraries ([`ffi::plugin`]) and the OS clock.
//! - [`config`], [`diag`], [`duration`]: the config as written, with places for errors.
//! - [`pool`]: named variables of any shape.
//! - [`wiring`]: config → checked [`wiring::System`] (instances created, aliases resolved);
//!   [`units`]: the units the wiring implies.
//! - [`engine`]: runs loops, handles faults, feeds the [`historian`] and [`observe`]rs, and
//!   applies the config's [`schedule`].
//! - [`handoff`]: bounded, allocation-free hand-off from the control thread to a worker thread.
//! - [`recorder`]: an observer streaming a run to Rerun, off the control path.
//! - [`net`]: the pool over Zenoh: keys, wire format, the link driver, operator commands.
//! - [`io`]: process I/O over serial lines (Modbus RTU): the driver, and the device emulator.
//! - [`analysis`]: open-loop frequency response and margins of a wired loop.
//! - [`chart`]: line charts of (x, y) series as PNG (plotters), for reports.
//! - [`reproduce`]: the thesis's figures and claims, run, judged and drawn as a report.
//! - [`study`]: a config run several times with parameters varied, reduced to a table.
//! - [`console`]: `multicon console`, the operator's terminal screen over the Zenoh commands.
//! - [`autotune`]: starting, watching and confirming the `autotune` ACT's experiments.
//! - [`scaffold`]: `multicon new plugin`, a new plugin from the templates in `host/templates/`.
//! - [`cli`]: the `multicon` command; [`output`]: what it prints, ending quietly on a closed pipe.

#![deny(unsafe_code)]

pub mod analysis;
pub mod autotune;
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
pub mod locus;
pub mod net;
pub mod observe;
pub mod output;
pub mod plan;
pub mod pool;
mod progress;
pub mod recorder;
pub mod reproduce;
pub mod scaffold;
pub mod schedule;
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
