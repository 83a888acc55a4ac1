//! The data pool over Zenoh (docs/zenoh.md): every variable is a key, loops in different
//! processes are linked through them, and operators command a running host. The `[zenoh]`
//! section and the key space are in [`crate::settings::zenoh`] and [`crate::settings::keys`].
//!
//! - [`wire`]: the versioned binary encoding of a value.
//! - [`link`]: the run's driver: publishes, subscribes, flags stale values, serves commands.
//! - [`publisher`]: the thread that puts a tick's values on the network, off the control thread.
//! - [`protocol`], [`commands`]: operator requests and replies, and what a host does with them.
//! - [`operator`]: the client side, `multicon ls|get|watch|set|mode|pause|resume|quit`.

pub mod commands;
pub mod link;
pub mod operator;
pub mod protocol;
pub mod publisher;
pub mod wire;
