//! [`IsolatedInstance`]: an instance whose plugin runs in a worker process, seen by the engine
//! as any other [`Act`]. Its process may crash, hang or break the protocol; the call that sees
//! it says why, the process is killed and reaped, and a later call starts a new one from the
//! last checkpoint.

use super::backoff::{Backoff, Restarts};
use super::channel::{Failure, Inbox};
use super::child::{self, Worker};
use super::protocol::{self as p, ErrorKind, Malformed, ParamChange, Reader};
use crate::act::{Act, Inputs, Outputs};
use crate::ffi::plugin::{CreateError, PluginLibrary, Tick};
use multicon_sdk::{Role, Shape};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How an instance is isolated: what [`IsolatedInstance::create`] takes besides what
/// `Instance::create` does.
#[derive(Debug, Clone)]
pub struct Isolation {
    /// The longest a call waits for the process (the loop's period): a process that has not
    /// answered by then is killed, and the call fails.
    pub deadline: Duration,
    /// Steps between checkpoints (the state saved in the parent, for a restart): 1 saves after
    /// every step (a restart loses nothing, each step carries the state across the pipe); N
    /// loses up to N - 1 steps of state; 0 saves only after `set_param`, `load_state` and
    /// `save_state`.
    pub checkpoint: u64,
    pub backoff: Backoff,
    /// How long a new process may take to load its plugin and create the instance: `create`
    /// waits this long; after a death, calls return errors until it is ready or this passes.
    pub start_timeout: Duration,
    /// The `multicon` executable to start workers from; `None`: `MULTICON_WORKER_EXE`, else the
    /// running executable.
    pub worker_exe: Option<PathBuf>,
}

impl Isolation {
    /// `deadline` and `checkpoint` as above; the default back-off, a 10 s start, the running
    /// executable (or `MULTICON_WORKER_EXE`).
    pub fn new(deadline: Duration, checkpoint: u64) -> Isolation {
        Isolation {
            deadline,
            checkpoint,
            backoff: Backoff::default(),
            start_timeout: Duration::from_secs(10),
            worker_exe: None,
        }
    }
}

/// Where the instance's process is.
enum Process {
    Running(Worker),
    /// Started again: `INIT` (in the request buffer) sent up to `sent` bytes, not answered yet.
    Starting {
        worker: Worker,
        started: Instant,
        sent: usize,
    },
    /// Gone, for `reason`; the next call at or after `retry_at` starts a new one.
    Down {
        retry_at: Instant,
        reason: String,
    },
}

/// What a new process starts from: the parameters as they were when `state` was saved.
struct Checkpoint {
    params: Vec<(Shape, Vec<f64>)>,
    state: Vec<u8>,
    saved: bool,
}

/// What the state part of an answer came to.
enum StateAnswer {
    NotAsked,
    /// The bytes are in the spare buffer.
    Saved,
    Failed(String),
}

/// An instance of a plugin run in a child process (`multicon worker`): a plugin that crashes
/// takes down its process, not the host.
///
/// The parent keeps the library it loaded itself for the port table, and the child loads the
/// same file: a plugin whose loading itself crashes (its initialisers, its descriptor function)
/// is not isolated, since the parent loads it first.
///
/// Each call waits for the process until [`Isolation::deadline`] at most. A process that died
/// (a signal, an exit), broke the protocol or did not answer in time is killed if need be and
/// reaped, and the call returns the reason ("the isolated process died of SIGSEGV; restarting
/// in 10 ms", "the isolated process did not answer within 10 ms; killed; restarting in 10
/// ms"). The first call after the back-off ([`Backoff`]) starts a new process, which creates
/// the instance with the parameters of the last checkpoint, loads its state and replays the
/// parameter changes made since, and then does what the call asks if at least half the
/// deadline is left (a request with less could be killed for lack of time). Calls before that
/// fail at once ("the isolated process is down (it died of SIGSEGV); restarting in 4 ms") or
/// when the new process has not answered by the deadline ("the isolated process is restarting
/// (started 2 ms ago, not ready yet)"). The engine must therefore keep calling a faulted
/// isolated instance for it to come back.
///
/// The process ends with the instance (Drop: its pipe is closed, then it is killed and reaped)
/// and without its parent: the worker ends when its requests pipe closes.
pub struct IsolatedInstance {
    name: String,
    library: Arc<PluginLibrary>,
    period: f64,
    deadline: Duration,
    checkpoint_every: u64,
    start_timeout: Duration,
    exe: PathBuf,
    input_shapes: Vec<Shape>,
    output_shapes: Vec<Shape>,
    process: Process,
    backoff: Restarts,
    restarts: u64,
    /// The parameters now: the ones created with, changes applied.
    params: Vec<(Shape, Vec<f64>)>,
    checkpoint: Checkpoint,
    /// Changes applied since the checkpoint (a checkpoint after a change failed).
    since: Vec<ParamChange>,
    steps_since_checkpoint: u64,
    /// Buffers every call reuses: the request, the answer, a state being received.
    request: Vec<u8>,
    inbox: Inbox,
    spare: Vec<u8>,
}

impl IsolatedInstance {
    /// Create an instance of `library` in a new worker process: `params` (one value per
    /// parameter port, in port-table order) and `period` as `Instance::create` takes them.
    /// Waits for the process up to [`Isolation::start_timeout`].
    pub fn create(
        library: Arc<PluginLibrary>,
        name: &str,
        params: &[(Shape, Vec<f64>)],
        period: f64,
        isolation: &Isolation,
    ) -> Result<IsolatedInstance, CreateError> {
        let refused = |what: String| CreateError::Refused(format!("its isolated process {what}"));
        let exe = child::worker_exe(isolation.worker_exe.as_deref())
            .map_err(|e| refused(format!("has no executable to run in ({e})")))?;
        let mut worker = Worker::spawn(&exe).map_err(|e| refused(format!("could not be started ({e})")))?;
        let mut request = Vec::new();
        p::encode_init(&mut request, (&library.path, name, period), params, None, &[]);
        let until = Instant::now() + isolation.start_timeout;
        let mut inbox = Inbox::default();
        if let Err(failure) = worker.send(&request, &mut 0, until).and_then(|()| worker.receive(&mut inbox, until)) {
            return Err(refused(failed(worker, failure, isolation.start_timeout)));
        }
        let (input_shapes, output_shapes) = match init_answer(inbox.frame()) {
            Ok(Ok(shapes)) => shapes,
            Ok(Err((kind, message))) => {
                worker.kill();
                return Err(match kind {
                    ErrorKind::Refused => CreateError::Refused(message),
                    ErrorKind::TooLarge => CreateError::TooLarge(message),
                    ErrorKind::Worker => refused(format!("refused: {message}")),
                });
            }
            Err(m) => {
                worker.kill();
                return Err(refused(format!("broke the protocol ({m}); killed")));
            }
        };
        Ok(IsolatedInstance {
            name: name.to_string(),
            period,
            deadline: isolation.deadline,
            checkpoint_every: isolation.checkpoint,
            start_timeout: isolation.start_timeout,
            exe,
            input_shapes,
            output_shapes,
            process: Process::Running(worker),
            backoff: Restarts::new(isolation.backoff),
            restarts: 0,
            params: params.to_vec(),
            checkpoint: Checkpoint { params: params.to_vec(), state: Vec::new(), saved: false },
            since: Vec::new(),
            steps_since_checkpoint: 0,
            request,
            inbox,
            spare: Vec::new(),
            library,
        })
    }

    /// The process id of the worker while one runs (for tests and diagnostics).
    pub fn pid(&self) -> Option<u32> {
        match &self.process {
            Process::Running(w) | Process::Starting { worker: w, .. } => Some(w.pid()),
            Process::Down { .. } => None,
        }
    }

    /// Make sure a process is running, starting one when the back-off has passed; the error
    /// says why there is none (yet).
    fn ready(&mut self, until: Instant) -> Result<(), String> {
        loop {
            match &mut self.process {
                Process::Running(_) => return Ok(()),
                Process::Down { retry_at, reason } => {
                    let now = Instant::now();
                    if now < *retry_at {
                        let wait = ms(*retry_at - now);
                        return Err(format!("the isolated process is down (it {reason}); restarting in {wait}"));
                    }
                    self.restart(now)?;
                }
                Process::Starting { worker, started, sent } => {
                    let answered =
                        worker.send(&self.request, sent, until).and_then(|()| worker.receive(&mut self.inbox, until));
                    match answered {
                        Ok(()) => {
                            self.started()?;
                            // A first request with little time left could be killed for it.
                            if until.saturating_duration_since(Instant::now()) < self.deadline / 2 {
                                return Err("the isolated process is restarting (ready now, too late in this \
                                            call to use it)"
                                    .into());
                            }
                        }
                        Err(Failure::TimedOut) if started.elapsed() < self.start_timeout => {
                            return Err(format!(
                                "the isolated process is restarting (started {} ago, not ready yet)",
                                ms(started.elapsed())
                            ));
                        }
                        Err(failure) => {
                            let Process::Starting { worker, .. } = self.take_process() else { unreachable!() };
                            let reason = match failure {
                                Failure::TimedOut => {
                                    worker.kill();
                                    format!("did not start within {}; killed", ms(self.start_timeout))
                                }
                                other => failed(worker, other, self.start_timeout),
                            };
                            return Err(self.down(reason));
                        }
                    }
                }
            }
        }
    }

    /// Start a new process with the checkpoint (its `INIT` is sent by [`Self::ready`]).
    fn restart(&mut self, now: Instant) -> Result<(), String> {
        let worker = match Worker::spawn(&self.exe) {
            Ok(worker) => worker,
            Err(e) => return Err(self.down(format!("could not be started again ({e})"))),
        };
        self.restarts += 1;
        if let Process::Down { reason, .. } = &self.process {
            tracing::warn!(
                "instance '{}': starting its isolated process again (restart {}; the last one {reason})",
                self.name,
                self.restarts
            );
        }
        let state = self.checkpoint.saved.then_some(&self.checkpoint.state[..]);
        let init = (self.library.path.as_path(), self.name.as_str(), self.period);
        p::encode_init(&mut self.request, init, &self.checkpoint.params, state, &self.since);
        self.inbox.reset();
        self.process = Process::Starting { worker, started: now, sent: 0 };
        Ok(())
    }

    /// The new process answered `INIT`: running, or down again with its reason.
    fn started(&mut self) -> Result<(), String> {
        let Process::Starting { worker, .. } = self.take_process() else { unreachable!() };
        let reason = match init_answer(self.inbox.frame()) {
            Ok(Ok((inputs, outputs))) if inputs == self.input_shapes && outputs == self.output_shapes => {
                self.process = Process::Running(worker);
                return Ok(());
            }
            Ok(Ok(_)) => "came back with other port shapes than the instance has".to_string(),
            Ok(Err((_, message))) => format!("could not be restarted: {message}"),
            Err(m) => format!("broke the protocol ({m}); killed"),
        };
        worker.kill();
        Err(self.down(reason))
    }

    /// Send the request and read the answer by `until`: `Ok` when the instance did what was
    /// asked (the answer's fields follow its tag in the inbox), the plugin's reason when it
    /// refused, or the process's end.
    fn exchange(&mut self, until: Instant) -> Result<(), String> {
        let Process::Running(worker) = &mut self.process else { unreachable!("ready() before exchange()") };
        if let Err(failure) =
            worker.send(&self.request, &mut 0, until).and_then(|()| worker.receive(&mut self.inbox, until))
        {
            let Process::Running(worker) = self.take_process() else { unreachable!() };
            let reason = failed(worker, failure, self.deadline);
            return Err(self.down(reason));
        }
        let mut r = Reader::new(self.inbox.frame());
        match r.u8() {
            Ok(p::OK) => Ok(()),
            Ok(p::ERR) => match refusal(&mut r) {
                Ok((_, message)) => Err(message),
                Err(m) => Err(self.broke(m)),
            },
            _ => Err(self.broke(Malformed("an unknown answer"))),
        }
    }

    /// The process sent what the protocol does not allow: kill it.
    fn broke(&mut self, m: Malformed) -> String {
        if let Process::Running(worker) = self.take_process() {
            worker.kill();
        }
        self.down(format!("broke the protocol ({m}); killed"))
    }

    /// The process is gone for `reason`: wait before the next start, and say so.
    fn down(&mut self, reason: String) -> String {
        let wait = self.backoff.died();
        self.inbox.reset();
        tracing::warn!("instance '{}': its isolated process {reason}; restarting in {}", self.name, ms(wait));
        let message = format!("the isolated process {reason}; restarting in {}", ms(wait));
        self.process = Process::Down { retry_at: Instant::now() + wait, reason };
        message
    }

    fn take_process(&mut self) -> Process {
        std::mem::replace(&mut self.process, Process::Down { retry_at: Instant::now(), reason: String::new() })
    }

    /// The state the spare buffer holds is the checkpoint now, taken with the current
    /// parameters (`params_changed`: a change was just applied).
    fn checkpointed(&mut self, params_changed: bool) {
        std::mem::swap(&mut self.checkpoint.state, &mut self.spare);
        self.checkpoint.saved = true;
        if params_changed || !self.since.is_empty() {
            self.checkpoint.params.clone_from(&self.params);
            self.since.clear();
        }
        self.steps_since_checkpoint = 0;
    }

    /// `STEP` or `SET_MODE` with the inputs and the outputs' current values; the outputs
    /// written back, and the state, if `save`, in the spare buffer.
    fn call_step(
        &mut self,
        tag: u8,
        tick: Tick,
        save: bool,
        inputs: &Inputs<'_>,
        outputs: &mut Outputs,
    ) -> Result<StateAnswer, String> {
        if outputs.len() != self.output_shapes.len() {
            return Err(format!("{} output buffers for {} outputs", outputs.len(), self.output_shapes.len()));
        }
        let until = Instant::now() + self.deadline;
        self.ready(until)?;
        let buf = &mut self.request;
        p::begin(buf, tag);
        p::put_tick(buf, tick);
        p::put_u8(buf, save as u8);
        p::put_u32(buf, self.input_shapes.len() as u32);
        (0..self.input_shapes.len()).for_each(|i| p::put_values(buf, inputs.get(i)));
        p::put_u32(buf, outputs.len() as u32);
        outputs.iter().for_each(|o| p::put_values(buf, o));
        p::finish(buf);
        self.exchange(until)?;
        step_answer(self.inbox.frame(), outputs, &mut self.spare).map_err(|m| self.broke(m))
    }
}

impl Act for IsolatedInstance {
    fn name(&self) -> &str {
        &self.name
    }

    fn library(&self) -> &Arc<PluginLibrary> {
        &self.library
    }

    fn input_shapes(&self) -> &[Shape] {
        &self.input_shapes
    }

    fn output_shapes(&self) -> &[Shape] {
        &self.output_shapes
    }

    fn step(&mut self, tick: &Tick, inputs: &Inputs<'_>, outputs: &mut Outputs) -> Result<(), String> {
        let save = self.checkpoint_every > 0 && self.steps_since_checkpoint + 1 >= self.checkpoint_every;
        let saved = self.call_step(p::STEP, *tick, save, inputs, outputs)?;
        self.backoff.healthy_step();
        match saved {
            StateAnswer::NotAsked => self.steps_since_checkpoint += 1,
            StateAnswer::Saved => self.checkpointed(false),
            StateAnswer::Failed(reason) => {
                tracing::warn!("instance '{}': no checkpoint at tick {}: {reason}", self.name, tick.tick);
                self.steps_since_checkpoint = 0;
            }
        }
        Ok(())
    }

    fn set_mode(&mut self, tick: &Tick, inputs: &Inputs<'_>, outputs: &mut Outputs) -> Result<(), String> {
        self.call_step(p::SET_MODE, *tick, false, inputs, outputs).map(drop)
    }

    fn set_param(&mut self, port: usize, shape: Shape, data: &[f64]) -> Result<(), String> {
        let Some(meta) = self.library.ports.get(port) else {
            return Err(format!("plugin '{}' has no port {port}", self.library.name));
        };
        let ordinal = (meta.role == Role::Parameter)
            .then(|| self.library.ports[..port].iter().filter(|p| p.role == Role::Parameter).count());
        let until = Instant::now() + self.deadline;
        self.ready(until)?;
        let buf = &mut self.request;
        p::begin(buf, p::SET_PARAM);
        p::put_u32(buf, port as u32);
        p::put_shape(buf, shape);
        p::put_values(buf, data);
        p::put_u8(buf, 1);
        p::finish(buf);
        self.exchange(until)?;
        let saved = state_answer(self.inbox.frame(), &mut self.spare).map_err(|m| self.broke(m))?;
        if let Some(k) = ordinal.filter(|&k| k < self.params.len()) {
            self.params[k] = (shape, data.to_vec());
        }
        match saved {
            StateAnswer::Saved => self.checkpointed(true),
            StateAnswer::NotAsked | StateAnswer::Failed(_) => {
                self.since.push(ParamChange { port, shape, data: data.to_vec() })
            }
        }
        Ok(())
    }

    fn save_state(&mut self) -> Result<Vec<u8>, String> {
        let until = Instant::now() + self.deadline;
        self.ready(until)?;
        p::begin(&mut self.request, p::SAVE_STATE);
        p::finish(&mut self.request);
        self.exchange(until)?;
        let mut r = Reader::new(&self.inbox.frame()[1..]);
        let state = r.bytes().and_then(|b| r.end().map(|()| b.to_vec()));
        let state = state.map_err(|m| self.broke(m))?;
        self.spare.clear();
        self.spare.extend_from_slice(&state);
        self.checkpointed(false);
        Ok(state)
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let until = Instant::now() + self.deadline;
        self.ready(until)?;
        p::begin(&mut self.request, p::LOAD_STATE);
        p::put_bytes(&mut self.request, bytes);
        p::finish(&mut self.request);
        self.exchange(until)?;
        Reader::new(&self.inbox.frame()[1..]).end().map_err(|m| self.broke(m))?;
        self.spare.clear();
        self.spare.extend_from_slice(bytes);
        self.checkpointed(false);
        Ok(())
    }

    fn restarts(&self) -> u64 {
        self.restarts
    }

    fn revive(&mut self) -> bool {
        // A millisecond at most: the control thread does not wait for a process to start; a
        // later call finds it ready.
        let _ = self.ready(Instant::now() + Duration::from_millis(1).min(self.deadline));
        matches!(self.process, Process::Running(_))
    }
}

impl Drop for IsolatedInstance {
    fn drop(&mut self) {
        match self.take_process() {
            Process::Running(worker) => worker.end(self.deadline),
            Process::Starting { worker, .. } => {
                worker.kill();
            }
            Process::Down { .. } => {}
        }
    }
}

/// Why a worker failed to answer, once it is killed (if need be) and reaped.
fn failed(worker: Worker, failure: Failure, waited: Duration) -> String {
    let what = match failure {
        Failure::Closed => return child::describe(worker.kill()),
        Failure::TimedOut => format!("did not answer within {}", ms(waited)),
        Failure::Malformed(m) => format!("broke the protocol ({m})"),
        Failure::Io(e) => format!("could not be reached ({e})"),
    };
    worker.kill();
    format!("{what}; killed")
}

/// An `ERR` answer's kind and reason (after its tag).
fn refusal(r: &mut Reader<'_>) -> Result<(ErrorKind, String), Malformed> {
    let kind = match r.u8()? {
        0 => ErrorKind::Refused,
        1 => ErrorKind::TooLarge,
        2 => ErrorKind::Worker,
        _ => return Err(Malformed("an unknown kind of refusal")),
    };
    let message = r.text()?;
    r.end()?;
    Ok((kind, message))
}

type Shapes = (Vec<Shape>, Vec<Shape>);

/// The answer to `INIT`: the instance's input and output shapes, or why it was not created.
fn init_answer(frame: &[u8]) -> Result<Result<Shapes, (ErrorKind, String)>, Malformed> {
    let mut r = Reader::new(frame);
    match r.u8()? {
        p::OK => {
            let shapes = (r.shapes()?, r.shapes()?);
            r.end()?;
            Ok(Ok(shapes))
        }
        p::ERR => Ok(Err(refusal(&mut r)?)),
        _ => Err(Malformed("an unknown answer to INIT")),
    }
}

/// An `OK` answer to `STEP` or `SET_MODE`: the outputs into `outputs`, the state (if any) into
/// `spare`.
fn step_answer(frame: &[u8], outputs: &mut Outputs, spare: &mut Vec<u8>) -> Result<StateAnswer, Malformed> {
    let mut r = Reader::new(&frame[1..]);
    if r.u32()? as usize != outputs.len() {
        return Err(Malformed("another number of outputs than the instance has"));
    }
    for i in 0..outputs.len() {
        r.values()?.copy_to(outputs.get_mut(i))?;
    }
    read_state(&mut r, spare)
}

/// An `OK` answer to `SET_PARAM`: the state, if saved, into `spare`.
fn state_answer(frame: &[u8], spare: &mut Vec<u8>) -> Result<StateAnswer, Malformed> {
    read_state(&mut Reader::new(&frame[1..]), spare)
}

fn read_state(r: &mut Reader<'_>, spare: &mut Vec<u8>) -> Result<StateAnswer, Malformed> {
    let saved = match r.state()? {
        None => StateAnswer::NotAsked,
        Some(Ok(bytes)) => {
            spare.clear();
            spare.extend_from_slice(bytes);
            StateAnswer::Saved
        }
        Some(Err(reason)) => StateAnswer::Failed(reason),
    };
    r.end()?;
    Ok(saved)
}

/// A duration for a message: "10 ms", "0.25 ms".
fn ms(d: Duration) -> String {
    let ms = d.as_secs_f64() * 1e3;
    if ms >= 1.0 { format!("{ms:.0} ms") } else { format!("{ms:.2} ms") }
}
