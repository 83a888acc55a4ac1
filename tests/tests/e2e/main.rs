//! Multicon's end-to-end tests, as one test program: real plugin libraries through the ABI, a C
//! plugin compiled here, real runs of the `multicon` binary, real Zenoh sessions, Rerun
//! recordings read back with Rerun's own reader, and a serial line on pseudo-terminals.
//!
//! One program rather than one per file: each links the host with Rerun and Zenoh (about 200 MB
//! in a debug build), so sixteen programs cost sixteen long links and gigabytes of disk.
//! Run one area with a filter, e.g. `cargo test -p multicon-tests --test e2e serial_`.

mod abi;
mod analysis;
mod anti_windup;
mod autotune;
mod cli;
mod closed_loop;
mod console;
mod engine_control;
mod estimation;
mod faults;
mod fuzz;
mod hot_swap;
mod isolate;
mod mkfp;
mod model_constants;
mod multistep_scenarios;
mod rac;
mod reproduce;
mod rerun;
mod resume;
mod scaffold;
mod scenarios;
mod serial_config;
mod serial_faults;
mod serial_loop;
mod summary;
mod tutorial;
mod validation;
mod zenoh_operator;
mod zenoh_pool;
mod zenoh_python;
mod zenoh_router;
mod zenoh_two_hosts;

/// The control crate's reference data (sdk/control/tests/reference/make_reference.py).
#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("../../../sdk/control/tests/reference/reference_data.rs");
}
