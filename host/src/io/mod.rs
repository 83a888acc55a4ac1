//! Process I/O over serial lines (thesis section 5.5.2: the Opto-22 on an RS-422 line, served
//! by the `opto_drv` task), here as Modbus RTU. See docs/serial.md.
//!
//! What runs devices; the Modbus frames, register plans, scaling and the serial line they use
//! are below, in [`crate::modbus`], and the `[[serial]]` sections, checked, in
//! [`crate::settings::serial`].
//!
//! The host's side: [`client`] (one transaction on a port, within a time-out), [`backoff`]
//! (when to reopen a lost port), [`driver`] (the engine [`crate::engine::Driver`]).
//!
//! The emulated device's side (`multicon emulate csth`): [`slave`] (the Modbus slave's
//! framing), [`plant`] (the csth model and the register map), [`faults`] (injected on
//! command), [`pty`] (a pseudo-terminal pair at a fixed path), [`emulator`] (the serving loop),
//! [`command`] (its command line).

pub mod backoff;
pub mod client;
pub mod command;
pub mod driver;
pub mod emulator;
pub mod faults;
pub mod plant;
pub mod pty;
pub mod slave;
