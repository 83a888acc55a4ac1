//! `multicon emulate csth`: the command line of the device emulator (see [`super::emulator`]).

use super::emulator::{self, EmulatorOptions, Endpoint};
use crate::modbus::line::{self as serial, LineSettings};
use clap::{Args, Subcommand};
use std::io::BufRead;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

#[derive(Subcommand, Debug)]
pub enum EmulateCommand {
    /// The stirred tank heater (thesis section 5.5) as a Modbus RTU slave: input registers
    /// 0 temperature, 1 flow, 2 valve applied; holding registers 0 valve, 1 inlet flow,
    /// 2 thermocouple (docs/serial.md). Fault commands on standard input: timeout N, crc N,
    /// garbage N, noise N, junk N, cut N, exception N, unplug SECONDS, clear.
    Csth(CsthArgs),
}

#[derive(Args, Debug)]
pub struct CsthArgs {
    /// Make a pseudo-terminal pair and link its far end here, e.g. /tmp/csth.tty: the host's
    /// `[[serial]] port` then names this path.
    #[arg(long, value_name = "LINK", conflicts_with = "port", required_unless_present = "port")]
    pty: Option<PathBuf>,
    /// Serve on an existing serial port instead (hardware, or one end of a socat pair).
    #[arg(long, value_name = "PATH")]
    port: Option<String>,
    #[arg(long, default_value_t = 19_200)]
    baud: u32,
    /// none, even or odd.
    #[arg(long, default_value = "even")]
    parity: String,
    #[arg(long = "stop-bits", default_value_t = 1)]
    stop_bits: i64,
    /// The unit address the device answers to.
    #[arg(long, default_value_t = 1)]
    slave: u8,
    /// Model seconds per wall second (the host's loop periods must be shortened to match).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// A csth parameter over its default, as NAME=TOML-VALUE, e.g. noise_std=0.02 (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Also look for the csth plugin here (before MULTICON_PLUGIN_PATH and the default).
    #[arg(long = "plugin-path", value_name = "DIR")]
    plugin_path: Vec<PathBuf>,
}

pub fn run(command: EmulateCommand) -> ExitCode {
    let EmulateCommand::Csth(args) = command;
    let options = match options(args) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register_conditional_shutdown(signal, 130, stop.clone());
        let _ = signal_hook::flag::register(signal, stop.clone());
    }
    // Fault commands, one per line; the emulator goes on when standard input closes.
    let (send, commands) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines().map_while(Result::ok) {
            if send.send(line).is_err() {
                break;
            }
        }
    });
    match emulator::run(&options, &commands, &stop, &mut crate::output::Stdout) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn options(args: CsthArgs) -> Result<EmulatorOptions, String> {
    let endpoint = match (args.pty, args.port) {
        (Some(link), _) => Endpoint::Pty(link),
        (None, Some(path)) => Endpoint::Port(LineSettings {
            path,
            baud: args.baud,
            parity: serial::parity(&args.parity)?,
            data_bits: serialport::DataBits::Eight,
            stop_bits: serial::stop_bits(args.stop_bits)?,
        }),
        (None, None) => return Err("give --pty LINK or --port PATH".into()),
    };
    let params = args.params.iter().map(|p| param(p)).collect::<Result<_, _>>()?;
    Ok(EmulatorOptions { endpoint, unit: args.slave, speed: args.speed, params, plugin_path: args.plugin_path })
}

/// `name=value`, the value in TOML (a number, an array).
fn param(text: &str) -> Result<(String, toml::Value), String> {
    let (name, value) = text.split_once('=').ok_or_else(|| format!("--param {text}: expected NAME=VALUE"))?;
    let table: toml::Table = toml::from_str(&format!("v = {value}")).map_err(|e| format!("--param {text}: {e}"))?;
    Ok((name.trim().to_string(), table["v"].clone()))
}
