//! The link: a [`Driver`] that shares the pool over Zenoh, and its publishing [`Observer`].
//!
//! - After each tick of a loop, every variable the loop writes (its tasks' outputs and
//!   parameters, its mode and overrun count) is published on its key, by the observer the link
//!   adds to the engine (the one way everything watches a run). Within the process the
//!   loop's fast path is unchanged: later tasks of a tick read the pool directly.
//! - Variables declared in `[variables]` (the ones no local instance writes) are subscribed;
//!   received values enter the pool between ticks through [`Engine::write_variable`]. One
//!   declared `remote = true` starts stale (never received), so its readers start held.
//! - A received value that is older than `stale_after` periods is flagged stale: the engine then
//!   holds the tasks reading it and puts their loop in manual. When every remote input of a loop
//!   this link put in manual is fresh again, the link puts it back in auto (a loop the operator
//!   put in manual stays there).
//! - The outputs of a task held by a stale or bad input are published with that input's
//!   quality ([`crate::pool::Pool::reported_quality`]), so no reader elsewhere takes them as fresh.
//! - Between ticks the link answers `get` queries on `<prefix>/<system>/**` with the current
//!   values, and operator commands on `<prefix>/<system>/@cmd/<host>` (see [`super::commands`]).
//!
//! Bad input never stops the loops: a malformed payload, a value of the wrong shape or a
//! non-finite number is logged with its key and dropped; the variable keeps its last value and
//! goes stale if nothing good follows.

use super::publisher::PublisherThread;
use super::wire;
use crate::engine::{Driver, Engine};
use crate::observe::{LoopInfo, Observer, TickEvent};
use crate::pool::{Pool, Quality, VarId, Writer};
use crate::settings::keys;
use crate::settings::zenoh::ZenohSettings;
use multicon_sdk::{Mode, Role};
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::rc::Rc;
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::key_expr::KeyExpr;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::query::{Query, Queryable};
use zenoh::sample::Sample;

/// A subscribed variable.
struct Remote {
    var: VarId,
    key: String,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    /// Shortest period of the loops that read it (seconds): its age is measured in these.
    consumer_period: f64,
    /// The last value taken: the writer's time and period.
    last: Option<(i64, f64)>,
}

pub struct Link {
    session: zenoh::Session,
    settings: ZenohSettings,
    /// What the link and its publishing observer share.
    shared: Rc<Shared>,
    remote: Vec<Remote>,
    /// Per loop: indices into `remote` of the variables its tasks read.
    remote_inputs: Vec<Vec<usize>>,
    /// Per variable: its key.
    keys: Vec<KeyExpr<'static>>,
    values: Queryable<FifoChannelHandler<Query>>,
    commands: Queryable<FifoChannelHandler<Query>>,
    command_key: String,
    /// Loops this link saw go to manual because a remote input was not good.
    held: Vec<bool>,
    /// Whether each loop was in auto before its current tick.
    was_auto: Vec<bool>,
    buf: Vec<u8>,
    scratch: Vec<f64>,
}

/// What the link (answering `get`s, closing) and its [`Publishing`] observer share, both on the
/// control thread.
struct Shared {
    /// Puts each tick's values on the network; `None` once closed.
    publisher: RefCell<Option<PublisherThread>>,
    /// Per variable: when it was last published, with its writer's period.
    written: RefCell<Vec<(i64, f64)>>,
}

/// The link's part in watching the run: after each tick, what the loop writes goes onto its
/// keys, through the publisher thread. An [`Observer`], as the historians and the recorder are;
/// [`Link::open`] adds it to the engine.
struct Publishing {
    /// Per loop: the variables its ticks write, in the order of their publishers.
    published: Vec<Vec<VarId>>,
    periods: Vec<f64>,
    shared: Rc<Shared>,
}

impl Observer for Publishing {
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        let li = event.loop_index;
        let now = now_ns();
        let period = self.periods[li];
        let vars = &self.published[li];
        let Some(publisher) = &*self.shared.publisher.borrow() else { return };
        publisher.push(|batch| {
            batch.loop_index = li;
            batch.bytes.clear();
            batch.ends.clear();
            for &var in vars {
                let v = pool.get(var);
                wire::append(v.shape, pool.data(var), pool.reported_quality(var), now, period, &mut batch.bytes);
                batch.ends.push(batch.bytes.len());
            }
        });
        let mut written = self.shared.written.borrow_mut();
        for &var in vars {
            written[var] = (now, period);
        }
    }
}

impl Link {
    /// Open the Zenoh session and declare every publisher, subscriber and queryable; the
    /// engine gets the link's publishing observer.
    pub fn open(settings: &ZenohSettings, engine: &mut Engine) -> Result<Link, String> {
        let pool = &engine.pool;
        let bad: Vec<String> = pool.iter().filter_map(|(_, v)| keys::check_variable(&v.name).err()).collect();
        if !bad.is_empty() {
            return Err(bad.join("; "));
        }
        let config = settings.session_config()?;
        let session = zenoh::open(config).wait().map_err(|e| format!("cannot open the Zenoh session: {e}"))?;
        let key_of = |id: VarId| settings.keys.variable(&pool.get(id).name);
        let info = engine.info();
        let (published, publishers): (Vec<Vec<VarId>>, Vec<Vec<Publisher<'static>>>) =
            declare_publishers(&session, settings, engine)?.into_iter().map(|l| l.into_iter().unzip()).unzip();
        // Batches big enough for the largest tick, so encoding into them never allocates.
        let tick_bytes = |vars: &Vec<VarId>| vars.iter().map(|&v| wire::encoded_len(pool.data(v).len())).sum();
        let batch_bytes = published.iter().map(tick_bytes).max().unwrap_or(0);
        let batch_values = published.iter().map(Vec::len).max().unwrap_or(0);
        let periods: Vec<f64> = info.loops.iter().map(|l| l.period.as_secs_f64()).collect();
        let (remote, remote_inputs) = declare_subscribers(&session, settings, engine, &periods)?;
        let keys = (0..pool.len())
            .map(|id| KeyExpr::try_from(key_of(id)).map_err(|e| format!("{}: {e}", key_of(id))))
            .collect::<Result<Vec<_>, _>>()?;
        let all = settings.keys.all_variables();
        let values = session.declare_queryable(all.clone()).wait().map_err(|e| declare_error("queryable", &all, &e))?;
        let command_key = settings.keys.commands(&settings.host);
        let commands = session
            .declare_queryable(command_key.clone())
            .wait()
            .map_err(|e| declare_error("queryable", &command_key, &e))?;
        let loops = info.loops.len();
        tracing::info!(
            "zenoh: {} on {:?}, connecting to {:?}; publishing {} key(s), subscribing {}, commands on {command_key}",
            settings.mode.name(),
            settings.listen,
            settings.connect,
            published.iter().map(Vec::len).sum::<usize>(),
            remote.len()
        );
        let shared = Rc::new(Shared {
            publisher: RefCell::new(Some(PublisherThread::start(publishers, batch_bytes, batch_values))),
            written: RefCell::new(vec![(now_ns(), 0.0); pool.len()]),
        });
        let publishing = Publishing { published, periods: periods.clone(), shared: shared.clone() };
        engine.add_observer(Box::new(publishing));
        Ok(Link {
            session,
            settings: settings.clone(),
            shared,
            remote,
            remote_inputs,
            keys,
            values,
            commands,
            command_key,
            held: vec![false; loops],
            was_auto: vec![true; loops],
            buf: Vec::new(),
            scratch: Vec::new(),
        })
    }

    /// Take every value received since the last call into the pool; returns how many were
    /// taken. Called before each tick and while idle.
    pub fn receive(&mut self, engine: &mut Engine) -> usize {
        let mut taken = 0;
        for r in 0..self.remote.len() {
            while let Ok(Some(sample)) = self.remote[r].subscriber.try_recv() {
                let bytes = sample.payload().to_bytes();
                taken += usize::from(self.take(engine, r, &bytes));
            }
        }
        taken
    }

    /// One received payload: decoded, checked against the variable's shape, written with its
    /// quality (stale already if it is too old). False when it was refused (and logged).
    fn take(&mut self, engine: &mut Engine, r: usize, bytes: &[u8]) -> bool {
        let remote = &self.remote[r];
        let value = match wire::decode(bytes) {
            Ok(v) => v,
            Err(e) => {
                tracing::warn!("{}: malformed value ignored: {e}", remote.key);
                return false;
            }
        };
        let var = engine.pool.get(remote.var);
        if value.shape != var.shape {
            tracing::warn!("{}: '{}' is a {}, got a {}; ignored", remote.key, var.name, var.shape, value.shape);
            return false;
        }
        let was = engine.pool.quality(remote.var);
        let too_old = self.too_old(r, value.time_ns, value.period, now_ns());
        let quality = if too_old { Quality::Stale } else { value.quality };
        if let Err(e) = engine.write_variable(remote.var, &value.data, quality) {
            tracing::warn!("{}: {e}; ignored", remote.key);
            return false;
        }
        if !too_old && was == Quality::Good && engine.pool.holds_readers(remote.var) {
            // Fresh, but held upstream. If this host is the process side of a loop closed across
            // hosts, the two sides now hold each other for good: say how to break the cycle.
            tracing::warn!(
                "{}: arrives fresh but its publisher reports it {} (held or failed upstream); the tasks \
                 reading it are held. If this host is the process side of a loop closed across \
                 hosts, declare it `hold_readers = false` (docs/zenoh.md, Staleness)",
                remote.key,
                quality.name()
            );
        }
        if was != Quality::Good && quality == Quality::Good {
            let again = if remote.last.is_some() { "again" } else { "(the first received)" };
            tracing::info!("{}: fresh value {again}", remote.key);
        }
        let remote = &mut self.remote[r];
        remote.last = Some((value.time_ns, value.period));
        self.shared.written.borrow_mut()[remote.var] = (value.time_ns, value.period);
        true
    }

    /// A periodic value is too old past `stale_after` of the longer of its writer's and its
    /// readers' periods; a held value (period 0) never is.
    fn too_old(&self, r: usize, time_ns: i64, period: f64, now: i64) -> bool {
        period > 0.0 && (now - time_ns) as f64 / 1e9 > self.allowed_age(r, period)
    }

    fn allowed_age(&self, r: usize, period: f64) -> f64 {
        self.settings.stale_after * period.max(self.remote[r].consumer_period)
    }

    /// Flag stale the remote values that have aged past their limit.
    fn check_ages(&mut self, engine: &mut Engine) {
        let now = now_ns();
        for r in 0..self.remote.len() {
            let Some((time, period)) = self.remote[r].last else { continue };
            let var = self.remote[r].var;
            if engine.pool.quality(var) != Quality::Good || !self.too_old(r, time, period, now) {
                continue;
            }
            tracing::warn!(
                "{}: no fresh value for {:.0} ms (allowed {:.0} ms): stale; tasks reading it hold their outputs",
                self.remote[r].key,
                (now - time) as f64 / 1e6,
                self.allowed_age(r, period) * 1e3
            );
            self.scratch.clear();
            self.scratch.extend_from_slice(engine.pool.data(var));
            engine.write_variable(var, &self.scratch, Quality::Stale).expect("a declared variable, its own data");
        }
    }

    fn inputs_good(&self, engine: &Engine, li: usize) -> bool {
        self.remote_inputs[li].iter().all(|&r| !engine.pool.holds_readers(self.remote[r].var))
    }

    /// Answer pending `get` queries and operator commands.
    fn serve(&mut self, engine: &mut Engine) {
        while let Ok(Some(query)) = self.values.try_recv() {
            for (id, key) in self.keys.iter().enumerate() {
                if !key.intersects(query.key_expr()) {
                    continue;
                }
                let v = engine.pool.get(id);
                let (time, period) = self.shared.written.borrow()[id];
                wire::encode(
                    v.shape,
                    engine.pool.data(id),
                    engine.pool.reported_quality(id),
                    time,
                    period,
                    &mut self.buf,
                );
                if let Err(e) = query.reply(key.clone(), self.buf.as_slice()).wait() {
                    tracing::warn!("{key}: reply to a get not sent: {e}");
                }
            }
        }
        while let Ok(Some(query)) = self.commands.try_recv() {
            let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
            let outcome = super::commands::handle(engine, &payload, &self.settings.keys, &self.settings.host);
            if let Some(li) = outcome.mode_set {
                self.held[li] = false;
            }
            let reply = &outcome.reply;
            match (&reply.error, &reply.message) {
                (Some(e), _) => tracing::warn!("operator command refused: {e}"),
                (None, Some(m)) if m != "hello" && m != "variables" => tracing::info!("operator: {m}"),
                _ => {}
            }
            let json = serde_json::to_vec(reply).expect("replies serialise");
            if let Err(e) = query.reply(self.command_key.clone(), json).wait() {
                tracing::warn!("{}: reply to the operator not sent: {e}", self.command_key);
            }
        }
    }

    /// Close the session, sending what is still queued (the reply to a `quit`).
    pub fn close(self) {
        if let Some(dropped) = self.shared.publisher.take().map(PublisherThread::finish)
            && dropped > 0
        {
            tracing::warn!("zenoh: {dropped} tick(s) not published: the network could not keep up");
        }
        let Link { session, .. } = self;
        if let Err(e) = session.close().wait() {
            tracing::warn!("zenoh: closing the session: {e}");
        }
    }
}

impl Driver for Link {
    fn before_tick(&mut self, engine: &mut Engine, li: usize, _time: f64) {
        self.receive(engine);
        self.check_ages(engine);
        if self.held[li] && self.inputs_good(engine, li) {
            if engine.loop_mode(li) == Mode::Auto {
                self.held[li] = false;
            } else if engine.set_loop_mode(li, Mode::Auto).is_ok() {
                self.held[li] = false;
                tracing::info!("loop '{}' back in auto: its remote inputs are fresh", engine.info().loops[li].name);
            }
            // Else another source (a faulted serial device) still holds the loop: the link
            // keeps it and tries again next tick.
        }
        self.was_auto[li] = engine.loop_mode(li) == Mode::Auto;
    }

    fn after_tick(&mut self, engine: &mut Engine, li: usize, _time: f64) {
        if self.was_auto[li] && engine.loop_mode(li) == Mode::Manual && !self.inputs_good(engine, li) {
            self.held[li] = true;
            tracing::warn!(
                "loop '{}' in manual with outputs held until its remote inputs are fresh",
                engine.info().loops[li].name
            );
        }
        self.serve(engine);
    }

    fn idle(&mut self, engine: &mut Engine) {
        self.receive(engine);
        self.check_ages(engine);
        self.serve(engine);
    }
}

/// Per loop, a publisher for every variable its ticks write: its tasks' outputs and parameters,
/// its mode and overrun count.
fn declare_publishers(
    session: &zenoh::Session,
    settings: &ZenohSettings,
    engine: &Engine,
) -> Result<Vec<Vec<(VarId, Publisher<'static>)>>, String> {
    let mut published = Vec::new();
    for l in &engine.info().loops {
        let mut written = BTreeSet::from([l.mode_var, l.overruns_var]);
        for t in &l.tasks {
            written.extend(t.ports.iter().filter(|p| p.1 != Role::Input).map(|p| p.2));
        }
        let mut publishers = Vec::new();
        for var in written {
            let key = settings.keys.variable(&engine.pool.get(var).name);
            let publisher = session
                .declare_publisher(key.clone())
                // Never block the control thread; the values of one tick share a batch (express
                // would give each its own, and overflow the two-batch queue on a busy machine).
                .congestion_control(zenoh::qos::CongestionControl::Drop)
                .wait()
                .map_err(|e| declare_error("publisher", &key, &e))?;
            publishers.push((var, publisher));
        }
        published.push(publishers);
    }
    Ok(published)
}

/// A subscriber for every variable declared in `[variables]`, and per loop the indices of those
/// its tasks read.
fn declare_subscribers(
    session: &zenoh::Session,
    settings: &ZenohSettings,
    engine: &Engine,
    periods: &[f64],
) -> Result<(Vec<Remote>, Vec<Vec<usize>>), String> {
    let loops = &engine.info().loops;
    let mut remote = Vec::new();
    let mut remote_inputs = vec![Vec::new(); loops.len()];
    for (var, v) in engine.pool.iter().filter(|(_, v)| v.writer == Writer::Declared) {
        let reads = |l: &LoopInfo| l.tasks.iter().any(|t| t.ports.iter().any(|p| p.1 == Role::Input && p.2 == var));
        let readers: Vec<usize> = (0..loops.len()).filter(|&li| reads(&loops[li])).collect();
        for &li in &readers {
            remote_inputs[li].push(remote.len());
        }
        let key = settings.keys.variable(&v.name);
        let subscriber =
            session.declare_subscriber(key.clone()).wait().map_err(|e| declare_error("subscriber", &key, &e))?;
        if engine.pool.quality(var) == Quality::Stale {
            tracing::info!("{key}: remote, never received: the tasks reading it hold until its first fresh value");
        }
        remote.push(Remote { var, key, subscriber, consumer_period: shortest_period(&readers, periods), last: None });
    }
    Ok((remote, remote_inputs))
}

fn declare_error(what: &str, key: &str, e: &zenoh::Error) -> String {
    format!("cannot declare the {what} of {key}: {e}")
}

/// The shortest period of the loops `readers`; of all loops when none reads (1 s without loops).
fn shortest_period(readers: &[usize], periods: &[f64]) -> f64 {
    let candidates: Vec<f64> =
        if readers.is_empty() { periods.to_vec() } else { readers.iter().map(|&li| periods[li]).collect() };
    let shortest = candidates.into_iter().fold(f64::INFINITY, f64::min);
    if shortest.is_finite() { shortest } else { 1.0 }
}

/// Wall-clock time, ns since the Unix epoch: comparable between hosts whose clocks agree.
pub fn now_ns() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0)
}
