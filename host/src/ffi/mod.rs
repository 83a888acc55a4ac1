//! Everything in the host that calls foreign code: plugin libraries, the OS clock and real-time
//! scheduling. The rest of the host is safe Rust (`#![deny(unsafe_code)]` in lib.rs, lifted only
//! here).

pub mod clock;
pub mod plugin;
pub mod realtime;
