//! `multicon worker`: the child side of an isolated instance. It reads `INIT` from its standard
//! input, loads the library and creates the instance in this process, and then answers its
//! parent's requests one at a time until the parent closes the pipe (or dies).
//!
//! Its standard output is the answers pipe only until it starts: it moves both pipes to private
//! descriptors and points standard output at standard error, so that a plugin that prints
//! cannot corrupt the protocol. A watchdog thread ends the worker shortly after its parent's
//! end of the requests pipe closes, even while the main thread is stuck in the plugin (a
//! spinning step whose parent died: nobody else would kill it).

use super::channel::{Failure, Inbox, send};
use super::protocol::{self as p, ErrorKind, Init, Malformed, Reader};
use crate::ffi::plugin::{CreateError, Instance, PluginLibrary};
use crate::ffi::process::{redirect, wait_hangup};
use std::fs::File;
use std::os::fd::AsFd;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// How long the watchdog lets the main thread end on its own after the parent went away.
const ORPHAN_GRACE: Duration = Duration::from_millis(100);

/// Serve one instance; the exit code is 0 when the parent closed the pipe, 2 on a broken
/// protocol or I/O error (with the reason on standard error).
pub fn run() -> ExitCode {
    match serve() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("multicon worker: {e}");
            ExitCode::from(2)
        }
    }
}

fn serve() -> Result<(), String> {
    let (mut requests, mut answers) = take_pipes().map_err(|e| format!("cannot set up its pipes: {e}"))?;
    let watched = requests.try_clone().map_err(|e| e.to_string())?;
    std::thread::spawn(move || {
        if wait_hangup(watched.as_fd()).is_ok() {
            std::thread::sleep(ORPHAN_GRACE);
            std::process::exit(0);
        }
    });
    let mut inbox = Inbox::default();
    let mut out = Vec::new();
    match inbox.receive(&mut requests, None) {
        Ok(()) => {}
        Err(Failure::Closed) => return Ok(()),
        Err(e) => return Err(format!("reading INIT: {e}")),
    }
    let Some(mut served) = start(inbox.frame(), &mut out).map_err(|e| e.to_string())? else {
        return answer(&mut answers, &out);
    };
    answer(&mut answers, &out)?;
    loop {
        match inbox.receive(&mut requests, None) {
            Ok(()) => {}
            Err(Failure::Closed) => return Ok(()),
            Err(e) => return Err(format!("reading a request: {e}")),
        }
        served.handle(inbox.frame(), &mut out).map_err(|e| e.to_string())?;
        answer(&mut answers, &out)?;
    }
}

/// The protocol's pipes on private descriptors (not inherited by what a plugin might start),
/// and the standard streams away from them.
fn take_pipes() -> std::io::Result<(File, File)> {
    let requests = File::from(std::io::stdin().as_fd().try_clone_to_owned()?);
    let answers = File::from(std::io::stdout().as_fd().try_clone_to_owned()?);
    redirect(std::io::stderr().as_fd(), 1)?;
    redirect(File::open("/dev/null")?.as_fd(), 0)?;
    Ok((requests, answers))
}

fn answer(to: &mut File, frame: &[u8]) -> Result<(), String> {
    send(to, frame, &mut 0, None).map_err(|e| format!("writing an answer: {e}"))
}

/// Create the instance `INIT` asks for; the answer is in `out` either way, and `None` when the
/// worker is to end after sending it (it could not create the instance).
fn start(frame: &[u8], out: &mut Vec<u8>) -> Result<Option<Served>, Malformed> {
    let mut r = Reader::new(frame);
    if r.u8()? != p::INIT {
        return Err(Malformed("the first request is not INIT"));
    }
    let init = match p::decode_init(&mut r)? {
        Ok(init) => init,
        Err(refusal) => {
            p::encode_err(out, ErrorKind::Worker, &refusal);
            return Ok(None);
        }
    };
    match create(init) {
        Ok(served) => {
            p::begin(out, p::OK);
            p::put_shapes(out, served.instance.input_shapes());
            p::put_shapes(out, served.instance.output_shapes());
            p::finish(out);
            Ok(Some(served))
        }
        Err((kind, reason)) => {
            p::encode_err(out, kind, &reason);
            Ok(None)
        }
    }
}

/// Load, create, restore the checkpoint and replay the changes made since, as `INIT` says.
fn create(init: Init) -> Result<Served, (ErrorKind, String)> {
    let library = PluginLibrary::load(&init.library).map_err(|e| (ErrorKind::Worker, e.to_string()))?;
    let library = Arc::new(library);
    let mut instance =
        Instance::create(library.clone(), &init.name, &init.params, init.period).map_err(|e| match e {
            CreateError::Refused(m) => (ErrorKind::Refused, m),
            CreateError::TooLarge(m) => (ErrorKind::TooLarge, m),
        })?;
    if let Some(state) = &init.state {
        instance.load_state(state).map_err(|e| (ErrorKind::Refused, format!("restoring the checkpoint: {e}")))?;
    }
    for change in &init.replay {
        let port = library.ports.get(change.port).map_or("?", |p| p.name.as_str());
        instance
            .set_param(change.port, change.shape, &change.data)
            .map_err(|e| (ErrorKind::Refused, format!("replaying the change of '{port}': {e}")))?;
    }
    let inputs = instance.input_shapes().iter().map(|s| vec![0.0; s.len()]).collect();
    let outputs = instance.output_shapes().iter().map(|s| vec![0.0; s.len()]).collect();
    Ok(Served { instance, inputs, outputs, param: Vec::new() })
}

/// The instance this worker serves, with the buffers its calls reuse.
struct Served {
    instance: Instance,
    inputs: Vec<Vec<f64>>,
    outputs: Vec<Vec<f64>>,
    param: Vec<f64>,
}

impl Served {
    /// Answer one request into `out`.
    fn handle(&mut self, frame: &[u8], out: &mut Vec<u8>) -> Result<(), Malformed> {
        let mut r = Reader::new(frame);
        match r.u8()? {
            tag @ (p::STEP | p::SET_MODE) => self.step(tag, &mut r, out),
            p::SET_PARAM => {
                let (port, shape) = (r.u32()? as usize, r.shape()?);
                r.values()?.read_into(&mut self.param);
                let save = r.u8()? != 0;
                r.end()?;
                if port >= self.instance.library.ports.len() {
                    return Err(Malformed("a port beyond the port table"));
                }
                match self.instance.set_param(port, shape, &self.param) {
                    Ok(()) => {
                        p::begin(out, p::OK);
                        self.put_state(save, out);
                        p::finish(out);
                    }
                    Err(e) => p::encode_err(out, ErrorKind::Refused, &e),
                }
                Ok(())
            }
            p::SAVE_STATE => {
                r.end()?;
                match self.instance.save_state() {
                    Ok(bytes) => {
                        p::begin(out, p::OK);
                        p::put_bytes(out, &bytes);
                        p::finish(out);
                    }
                    Err(e) => p::encode_err(out, ErrorKind::Refused, &e),
                }
                Ok(())
            }
            p::LOAD_STATE => {
                let bytes = r.bytes()?;
                r.end()?;
                match self.instance.load_state(bytes) {
                    Ok(()) => {
                        p::begin(out, p::OK);
                        p::finish(out);
                    }
                    Err(e) => p::encode_err(out, ErrorKind::Refused, &e),
                }
                Ok(())
            }
            _ => Err(Malformed("an unknown request")),
        }
    }

    /// `STEP` or `SET_MODE`: the tick, the inputs and the outputs' current values in; the
    /// outputs (and the state, when asked) out.
    fn step(&mut self, tag: u8, r: &mut Reader<'_>, out: &mut Vec<u8>) -> Result<(), Malformed> {
        let tick = r.tick()?;
        let save = r.u8()? != 0;
        read_values(r, &mut self.inputs, false)?;
        read_values(r, &mut self.outputs, true)?;
        r.end()?;
        let inputs = &self.inputs;
        let input = |i: usize| &inputs[i][..];
        let result = if tag == p::STEP {
            self.instance.step(tick, input, &mut self.outputs)
        } else {
            self.instance.set_mode(tick, input, &mut self.outputs)
        };
        match result {
            Ok(()) => {
                p::begin(out, p::OK);
                p::put_u32(out, self.outputs.len() as u32);
                self.outputs.iter().for_each(|o| p::put_values(out, o));
                self.put_state(save, out);
                p::finish(out);
            }
            Err(e) => p::encode_err(out, ErrorKind::Refused, &e),
        }
        Ok(())
    }

    fn put_state(&mut self, save: bool, out: &mut Vec<u8>) {
        if !save {
            return p::put_state(out, None);
        }
        match self.instance.save_state() {
            Ok(bytes) => p::put_state(out, Some(Ok(&bytes))),
            Err(e) => p::put_state(out, Some(Err(&e))),
        }
    }
}

/// A list of values into `into`, one per port: as many as it has ports; with `exact`, each of
/// its port's length (outputs: the plugin writes them in place).
fn read_values(r: &mut Reader<'_>, into: &mut [Vec<f64>], exact: bool) -> Result<(), Malformed> {
    if r.u32()? as usize != into.len() {
        return Err(Malformed("another number of values than the instance has ports"));
    }
    for v in into.iter_mut() {
        let values = r.values()?;
        if exact { values.copy_to(v)? } else { values.read_into(v) }
    }
    Ok(())
}
