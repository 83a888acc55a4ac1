//! The config's sections for what runs beside the loops, checked: where each error is written,
//! before anything runs. They sit low, with the config, so the wiring (and anything else) can
//! use them without importing the drivers and recorders that act on them.
//!
//! - [`rerun`]: `[rerun]`, what to stream to Rerun ([`crate::recorder`] streams it).
//! - [`zenoh`]: `[zenoh]`, the session it opens; [`keys`]: the key space,
//!   `<prefix>/<system>/<variable>` ([`crate::net`] links and commands over it).
//! - [`serial`]: `[[serial]]`, the process I/O devices, checked against the loops
//!   ([`crate::io`] runs them).

pub mod keys;
pub mod rerun;
pub mod serial;
pub mod zenoh;
