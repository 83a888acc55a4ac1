//! Everything in the host that calls foreign code: plugin libraries, the OS clock, real-time
//! scheduling, a cache hint to the CPU ([`cache`]), the process's end when its output pipe
//! closes, and the pipe waits and standard stream moves of isolated instances' worker processes
//! ([`process`]). The rest of the host is safe Rust (`#![deny(unsafe_code)]` in lib.rs, lifted
//! only here).

pub mod cache;
pub mod clock;
pub mod elf;
pub mod pipe;
pub mod plugin;
pub mod process;
pub mod realtime;
