//! `autotune`: PID auto-tuning by a relay-feedback experiment (Åström and Hägglund 1984) or a
//! step test, on a running loop; the result is proposed, never applied by the ACT itself
//! (docs/autotune.md).
//!
//! # Wiring
//!
//! The ACT sits between the controller and the actuator: `u_in` is the controller's output,
//! `u` goes to the plant (read with `delay = 1`, as every sampled plant reads its input), and
//! `u_track` goes back to the `pid`'s external reset (`track = true`, `u_track` read with
//! `delay = 1`). Idle, `u = u_in` and `u_track = u`: the loop runs as if the ACT were not there.
//!
//! # An experiment
//!
//! Started by the operator setting `run` (1 relay, 2 step; `multicon autotune start`), stopped
//! by `run = 0`. The output at that moment, u0, is the operating point:
//!
//! 1. **Quiet phase**, `quiet_samples` samples at u0: y0 is the mean of y, and the noise's
//!    σ is measured from successive differences; the hysteresis is ε = `hysteresis`, or 3σ
//!    when that is 0, so noise alone cannot switch the relay.
//! 2. **Relay**: u = u0 + d·direction (driving y up) after y − y0 < −ε was seen last, and
//!    u0 − d·direction after y − y0 exceeded +ε; `direction` is the sign of the process gain. d = `relay_amplitude` is the full relay swing about u0 (the relay's
//!    output has a peak-to-peak of 2d). After each switch up (a completed cycle), the last
//!    `cycles` cycles (the first cycle is never used: it starts from the initial push) are
//!    checked: their periods and half-amplitudes agree within `tolerance` (plus one sample, plus
//!    3σ), and the time spent high equals the time spent low within `tolerance` of the period
//!    plus one sample (an asymmetric cycle means a load disturbance or an operating point that
//!    is not at rest). Then P_u is the mean period over those cycles, a the amplitude of the
//!    fundamental of y over them (a Fourier coefficient over exactly those cycles: the peak would
//!    carry the harmonics and the noise), and K_u = 4d/(π√(a² − ε²)), the describing function
//!    of the relay with hysteresis.
//! 3. **Step**: u = u0 + `step_size` until y has settled; K, τ, θ are fitted by least squares
//!    (`multicon_control::identify::fit_fopdt_step`).
//!
//! Then the gains of `rule` for `controller` are computed, in the `pid` ACT's parallel form
//! (`multicon_control::tuning`), put on the outputs with `state` = 4 (proposed), and logged.
//! Applying them is the operator's: one atomic `set` of the `pid`'s kc, ki and kd
//! (`multicon autotune confirm`).
//!
//! **Bumpless in and out.** The experiment starts from the output the plant has (u0) and ends
//! on it: the last value written is u0, and while it runs `u_track` holds u0, so the `pid`'s
//! next output is u0 plus one increment.
//!
//! **Limits.** `relay_amplitude` and `step_size` may not exceed `max_swing` (refused when set);
//! the output must stay within [`u_min`, `u_max`]; an experiment aborts when y leaves
//! y0 ± `band`, when it lasts longer than `max_duration` without a settled result, when y is
//! not finite, when the loop's mode changes (the operator or a fault took over), or on `run = 0`.
//! An aborted experiment writes u0 and goes back to passing `u_in` through: the loop is where
//! it was (its mode never changed). `state` says what happened: 0 idle, 1 quiet phase, 2 relay,
//! 3 step, 4 proposed, 5 aborted, 6 finished without a result.
//!
//! Steps allocate nothing: the experiment's buffers are sized when `run` is set (between
//! ticks), and log lines are written into a buffer sized at create time.

mod experiment;
#[cfg(test)]
mod tests;

use experiment::{Abort, Experiment, Finding, Kind, Outcome, Settings};
use multicon_control::tuning::{Controller, Fopdt, PidGains, Rule, tune_fopdt, tune_ultimate};
use multicon_sdk::{Act, Log, Mode, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};
use std::fmt::Write;

const PORTS: &[PortSpec] = &[
    PortSpec::input("y", Shape::scalar()).describe("measurement (the loop's controlled variable)"),
    PortSpec::input("u_in", Shape::scalar()).describe("the controller's output, passed through when idle"),
    PortSpec::output("u", Shape::scalar())
        .describe("to the actuator: u_in when idle, the relay or the step during an experiment"),
    PortSpec::output("u_track", Shape::scalar())
        .describe("for the pid's external reset (u_track, delay = 1): u0 during an experiment, u otherwise"),
    PortSpec::output("state", Shape::scalar())
        .describe("0 idle, 1 quiet phase, 2 relay, 3 step, 4 proposed, 5 aborted, 6 no result"),
    PortSpec::output("ku", Shape::scalar()).describe("ultimate gain found by the relay: 4d/(pi sqrt(a^2 - eps^2))"),
    PortSpec::output("pu", Shape::scalar()).unit("s").describe("ultimate period found by the relay"),
    PortSpec::output("amplitude", Shape::scalar()).describe("amplitude a of the fundamental of y in the limit cycle"),
    PortSpec::output("hysteresis_used", Shape::scalar())
        .describe("the relay's hysteresis eps (3 sigma of the noise when automatic)"),
    PortSpec::output("noise", Shape::scalar()).describe("standard deviation of y measured in the quiet phase"),
    PortSpec::output("gain", Shape::scalar()).describe("FOPDT gain K (step test, or the relay with process_gain)"),
    PortSpec::output("time_constant", Shape::scalar()).unit("s").describe("FOPDT time constant tau"),
    PortSpec::output("dead_time", Shape::scalar()).unit("s").describe("FOPDT dead time theta"),
    PortSpec::output("kc", Shape::scalar()).describe("proposed proportional gain (pid kc)"),
    PortSpec::output("ki", Shape::scalar()).unit("1/s").describe("proposed integral gain (pid ki = kc/Ti)"),
    PortSpec::output("kd", Shape::scalar()).unit("s").describe("proposed derivative gain (pid kd = kc Td)"),
    PortSpec::parameter("run", Shape::scalar())
        .default(&[0.0])
        .describe("1 starts a relay experiment, 2 a step test, 0 stops (aborts) one"),
    PortSpec::parameter("relay_amplitude", Shape::scalar())
        .default(&[5.0])
        .describe("relay amplitude d in u's units: the output goes u0 + d and u0 - d"),
    PortSpec::parameter("hysteresis", Shape::scalar())
        .default(&[0.0])
        .describe("relay hysteresis eps in y's units; 0: 3 sigma of the noise measured first"),
    PortSpec::parameter("step_size", Shape::scalar()).default(&[5.0]).describe("step test: u0 + step_size"),
    PortSpec::parameter("direction", Shape::scalar())
        .default(&[1.0])
        .describe("+1: y rises with u (heating); -1: y falls with u"),
    PortSpec::parameter("quiet_samples", Shape::scalar())
        .unit("samples")
        .default(&[10.0])
        .describe("samples at u0 first, for y0 and the noise (at least 2)"),
    PortSpec::parameter("cycles", Shape::scalar())
        .default(&[4.0])
        .describe("limit-cycle periods measured (after one to settle)"),
    PortSpec::parameter("tolerance", Shape::scalar())
        .default(&[0.05])
        .describe("relative spread allowed between cycles and between half periods"),
    PortSpec::parameter("max_duration", Shape::scalar())
        .unit("s")
        .default(&[3600.0])
        .describe("abort an experiment without a settled result after this long"),
    PortSpec::parameter("band", Shape::scalar())
        .default(&[10.0])
        .describe("abort when y leaves y0 +- band (y's units)"),
    PortSpec::parameter("max_swing", Shape::scalar())
        .default(&[10.0])
        .describe("largest |u - u0| an experiment may use (relay_amplitude, step_size)"),
    PortSpec::parameter("u_min", Shape::scalar())
        .default(&[f64::NEG_INFINITY])
        .non_finite()
        .describe("lowest output an experiment may write"),
    PortSpec::parameter("u_max", Shape::scalar())
        .default(&[f64::INFINITY])
        .non_finite()
        .describe("highest output an experiment may write"),
    PortSpec::parameter("rule", Shape::scalar())
        .default(&[0.0])
        .describe("0 Ziegler-Nichols, 1 Cohen-Coon, 2 SIMC, 3 AMIGO"),
    PortSpec::parameter("controller", Shape::scalar()).default(&[1.0]).describe("0 P, 1 PI, 2 PID"),
    PortSpec::parameter("process_gain", Shape::scalar())
        .default(&[0.0])
        .describe("static gain K for the model-based rules after a relay test (0: unknown)"),
];

const IN_Y: usize = port(PORTS, Role::Input, "y");
const IN_U: usize = port(PORTS, Role::Input, "u_in");
const OUT_U: usize = port(PORTS, Role::Output, "u");
const OUT_TRACK: usize = port(PORTS, Role::Output, "u_track");
const OUT_STATE: usize = port(PORTS, Role::Output, "state");
const OUT_KU: usize = port(PORTS, Role::Output, "ku");
const OUT_PU: usize = port(PORTS, Role::Output, "pu");
const OUT_AMPLITUDE: usize = port(PORTS, Role::Output, "amplitude");
const OUT_EPS: usize = port(PORTS, Role::Output, "hysteresis_used");
const OUT_NOISE: usize = port(PORTS, Role::Output, "noise");
const OUT_GAIN: usize = port(PORTS, Role::Output, "gain");
const OUT_TAU: usize = port(PORTS, Role::Output, "time_constant");
const OUT_THETA: usize = port(PORTS, Role::Output, "dead_time");
const OUT_KC: usize = port(PORTS, Role::Output, "kc");
const OUT_KI: usize = port(PORTS, Role::Output, "ki");
const OUT_KD: usize = port(PORTS, Role::Output, "kd");

const P_RUN: usize = port(PORTS, Role::Parameter, "run");
const P_RELAY: usize = port(PORTS, Role::Parameter, "relay_amplitude");
const P_HYSTERESIS: usize = port(PORTS, Role::Parameter, "hysteresis");
const P_STEP: usize = port(PORTS, Role::Parameter, "step_size");
const P_DIRECTION: usize = port(PORTS, Role::Parameter, "direction");
const P_QUIET: usize = port(PORTS, Role::Parameter, "quiet_samples");
const P_CYCLES: usize = port(PORTS, Role::Parameter, "cycles");
const P_TOLERANCE: usize = port(PORTS, Role::Parameter, "tolerance");
const P_DURATION: usize = port(PORTS, Role::Parameter, "max_duration");
const P_BAND: usize = port(PORTS, Role::Parameter, "band");
const P_SWING: usize = port(PORTS, Role::Parameter, "max_swing");
const P_U_MIN: usize = port(PORTS, Role::Parameter, "u_min");
const P_U_MAX: usize = port(PORTS, Role::Parameter, "u_max");
const P_RULE: usize = port(PORTS, Role::Parameter, "rule");
const P_CONTROLLER: usize = port(PORTS, Role::Parameter, "controller");
const P_PROCESS_GAIN: usize = port(PORTS, Role::Parameter, "process_gain");

/// The `state` output's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Idle = 0,
    Quiet = 1,
    Relay = 2,
    Step = 3,
    Proposed = 4,
    Aborted = 5,
    NoResult = 6,
}

/// Every value of [`State`], for reading one back from a saved state.
const STATES: [State; 7] =
    [State::Idle, State::Quiet, State::Relay, State::Step, State::Proposed, State::Aborted, State::NoResult];

/// Why a running experiment is to stop at the next step (index 0: it is not).
const ABORT_REASONS: [&str; 4] =
    ["", "the loop went to manual", "the loop went to auto", "stopped by the operator (run = 0)"];

/// Every parameter, as set.
#[derive(Debug, Clone, Copy)]
struct Config {
    relay_amplitude: f64,
    hysteresis: f64,
    step_size: f64,
    direction: f64,
    quiet_samples: usize,
    cycles: usize,
    tolerance: f64,
    max_duration: f64,
    band: f64,
    max_swing: f64,
    u_min: f64,
    u_max: f64,
    rule: Rule,
    controller: Controller,
    process_gain: f64,
}

/// An experiment of `config`'s settings at `period`, its buffers sized for `max_duration`: refused
/// when that is more samples than an instance may hold.
fn new_experiment(config: &Config, kind: Kind, period: f64) -> Result<Experiment, String> {
    let max = (config.max_duration / period).ceil();
    if max.is_nan() || max > 1e7 {
        return Err(format!("max_duration {} s is {max} samples at this period: too many", config.max_duration));
    }
    let samples = max as usize + config.quiet_samples + 1;
    multicon_sdk::limits::check_values(&format!("an experiment of {samples} samples"), samples.saturating_mul(2))?;
    Ok(Experiment::new(config.settings(kind, period), period))
}

impl Config {
    /// Everything that can be checked before an experiment starts.
    fn check(&self, kind: Option<Kind>) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(format!("{name} must be finite and > 0, got {v}")) }
        };
        positive("relay_amplitude", self.relay_amplitude)?;
        positive("max_duration", self.max_duration)?;
        positive("band", self.band)?;
        positive("max_swing", self.max_swing)?;
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(format!("tolerance must be in (0, 1), got {}", self.tolerance));
        }
        if !(self.hysteresis.is_finite() && self.hysteresis >= 0.0) {
            return Err(format!("hysteresis must be >= 0 (0: from the noise), got {}", self.hysteresis));
        }
        if !(self.step_size.is_finite() && self.step_size != 0.0) {
            return Err(format!("step_size must be finite and non-zero, got {}", self.step_size));
        }
        if self.direction != 1.0 && self.direction != -1.0 {
            return Err(format!("direction must be 1 or -1, got {}", self.direction));
        }
        if self.quiet_samples < 2 {
            return Err(format!("quiet_samples must be at least 2, got {}", self.quiet_samples));
        }
        if self.cycles < 2 {
            return Err(format!("cycles must be at least 2, got {}", self.cycles));
        }
        if self.u_min.is_nan() || self.u_max.is_nan() || self.u_min >= self.u_max {
            return Err(format!("u_min must be below u_max, got {} and {}", self.u_min, self.u_max));
        }
        if !self.process_gain.is_finite() {
            return Err(format!("process_gain must be finite (0: unknown), got {}", self.process_gain));
        }
        if self.rule == Rule::Amigo && self.controller == Controller::P {
            return Err("AMIGO has rules for PI and PID only (controller = 1 or 2)".into());
        }
        match kind {
            Some(Kind::Relay) if self.relay_amplitude > self.max_swing => Err(format!(
                "relay_amplitude {} exceeds max_swing {}: the experiment may not move u that far",
                self.relay_amplitude, self.max_swing
            )),
            Some(Kind::Step) if self.step_size.abs() > self.max_swing => Err(format!(
                "step_size {} exceeds max_swing {}: the experiment may not move u that far",
                self.step_size, self.max_swing
            )),
            Some(Kind::Relay) if self.rule != Rule::ZieglerNichols && self.process_gain == 0.0 => Err(format!(
                "rule {} needs a FOPDT model: run the step test (run = 2), or give process_gain for the relay test",
                self.rule.name()
            )),
            _ => Ok(()),
        }
    }

    fn settings(&self, kind: Kind, period: f64) -> Settings {
        Settings {
            kind,
            relay_amplitude: self.relay_amplitude,
            hysteresis: self.hysteresis,
            step_size: self.step_size,
            direction: self.direction,
            quiet_samples: self.quiet_samples,
            cycles: self.cycles,
            tolerance: self.tolerance,
            max_samples: (self.max_duration / period).ceil() as usize,
            band: self.band,
            u_min: self.u_min,
            u_max: self.u_max,
        }
    }
}

/// What the last experiment found and proposed.
#[derive(Debug, Clone, Copy, Default)]
struct Results {
    ku: f64,
    pu: f64,
    amplitude: f64,
    eps: f64,
    noise: f64,
    model: Option<Fopdt>,
    gains: Option<PidGains>,
}

pub struct Autotune {
    config: Config,
    /// Asked for by `run` (its buffers sized then), started at the next step.
    requested: Option<Experiment>,
    running: Option<Experiment>,
    /// The loop's mode when the experiment started: a change aborts it.
    mode_at_start: Mode,
    /// Set by `run = 0` or a mode change; carried out at the next step.
    abort: Option<&'static str>,
    state: State,
    results: Results,
    /// The period of the last step (the experiment's buffers are sized with it).
    period: f64,
    /// Log lines are written here: sized at create, so a step does not allocate for them.
    message: String,
}

impl Autotune {
    fn log(&self, log: &Log<'_>) {
        log.info(&self.message);
    }

    /// Start what `run` asked for, from the output now applied.
    fn start(&mut self, mut experiment: Experiment, ctx: &StepContext<'_>) {
        let u0 = ctx.held(OUT_U);
        let kind = experiment.settings.kind;
        experiment.begin(u0);
        self.running = Some(experiment);
        self.mode_at_start = ctx.mode;
        self.state = State::Quiet;
        self.results = Results::default();
        self.message.clear();
        let what = match kind {
            Kind::Relay => "relay experiment",
            Kind::Step => "step test",
        };
        let _ = write!(
            self.message,
            "autotune: {what} started at u0 = {u0}; {} quiet samples first",
            self.config.quiet_samples
        );
    }

    /// End the experiment: the output back to u0; `why` logged.
    fn stop(&mut self, state: State, why: Option<Abort>, reason: Option<&str>, ctx: &mut StepContext<'_>) {
        let Some(e) = self.running.take() else { return };
        ctx.set(OUT_U, e.u0);
        ctx.set(OUT_TRACK, e.u0);
        self.state = state;
        self.message.clear();
        let _ = write!(self.message, "autotune: aborted after {} samples, u back to {}: ", e.samples(), e.u0);
        match (why, reason) {
            (_, Some(r)) => self.message.push_str(r),
            (Some(Abort::NotFinite(y)), _) => {
                let _ = write!(self.message, "the measurement is {y}");
            }
            (Some(Abort::OutOfBand { y, y0, band }), _) => {
                let _ = write!(self.message, "y = {y} left the band y0 {y0} +- {band}");
            }
            (Some(Abort::OutputLimits { u, u_min, u_max }), _) => {
                let _ = write!(self.message, "the experiment needs u = {u}, outside [{u_min}, {u_max}]");
            }
            (Some(Abort::TooLong { samples, cycles }), _) => {
                let _ = write!(
                    self.message,
                    "no settled, symmetric result within max_duration ({samples} samples, {cycles} relay cycles)"
                );
            }
            (Some(Abort::NoOscillation { amplitude, hysteresis }), _) => {
                let _ = write!(
                    self.message,
                    "the oscillation's amplitude {amplitude} does not exceed the hysteresis {hysteresis}: raise relay_amplitude"
                );
            }
            (Some(Abort::Fit), _) => {
                self.message.push_str("no first-order-plus-dead-time model fits the step response")
            }
            (None, None) => {}
        }
        ctx.log.warn(&self.message);
    }

    /// The experiment found something: tune, propose, log.
    fn finish(&mut self, finding: Finding, ctx: &mut StepContext<'_>) {
        let Some(e) = self.running.take() else { return };
        ctx.set(OUT_U, e.u0);
        ctx.set(OUT_TRACK, e.u0);
        let c = self.config;
        let mut results = Results { noise: e.sigma, ..Results::default() };
        let tuned = match finding {
            Finding::Relay { ultimate, amplitude, hysteresis } => {
                (results.ku, results.pu, results.amplitude, results.eps) =
                    (ultimate.gain, ultimate.period, amplitude, hysteresis);
                if c.rule == Rule::ZieglerNichols {
                    tune_ultimate(c.rule, c.controller, ultimate)
                } else {
                    // The ultimate point of the sampled loop holds the hold's half sample.
                    Fopdt::through_ultimate(c.process_gain, ultimate, e.period / 2.0).and_then(|m| {
                        results.model = Some(m);
                        tune_fopdt(c.rule, c.controller, m, e.period)
                    })
                }
            }
            Finding::Step { fit } => {
                results.model = Some(fit);
                tune_fopdt(c.rule, c.controller, fit, e.period)
            }
        };
        self.message.clear();
        let _ = write!(self.message, "autotune: ");
        match finding {
            Finding::Relay { ultimate, amplitude, hysteresis } => {
                let _ = write!(
                    self.message,
                    "relay d = {} (u0 = {}, y0 = {}), eps = {hysteresis} (noise sigma {}), a = {amplitude}: Ku = {}, Pu = {} s",
                    c.relay_amplitude, e.u0, e.y0, e.sigma, ultimate.gain, ultimate.period
                );
            }
            Finding::Step { fit } => {
                let _ = write!(
                    self.message,
                    "step {} from u0 = {}: K = {}, tau = {} s, theta = {} s",
                    c.step_size, e.u0, fit.gain, fit.time_constant, fit.dead_time
                );
            }
        }
        match tuned {
            Ok(g) => {
                results.gains = Some(g);
                self.state = State::Proposed;
                let _ = write!(
                    self.message,
                    "; proposed {} {}: kc = {}, ki = {}, kd = {} (apply with multicon autotune confirm)",
                    c.rule.name(),
                    c.controller.name(),
                    g.kc,
                    g.ki,
                    g.kd
                );
            }
            Err(err) => {
                self.state = State::NoResult;
                let _ = write!(self.message, "; no gains: {err}");
            }
        }
        self.results = results;
        self.log(&ctx.log);
    }

    fn write_results(&self, ctx: &mut StepContext<'_>) {
        let r = &self.results;
        let model = r.model.unwrap_or(Fopdt { gain: 0.0, time_constant: 0.0, dead_time: 0.0 });
        let gains = r.gains.unwrap_or(PidGains { kc: 0.0, ki: 0.0, kd: 0.0 });
        for (port, v) in [
            (OUT_STATE, self.state as u8 as f64),
            (OUT_KU, r.ku),
            (OUT_PU, r.pu),
            (OUT_AMPLITUDE, r.amplitude),
            (OUT_EPS, r.eps),
            (OUT_NOISE, r.noise),
            (OUT_GAIN, model.gain),
            (OUT_TAU, model.time_constant),
            (OUT_THETA, model.dead_time),
            (OUT_KC, gains.kc),
            (OUT_KI, gains.ki),
            (OUT_KD, gains.kd),
        ] {
            ctx.set(port, v);
        }
    }
}

impl Act for Autotune {
    const INFO: PluginInfo = PluginInfo {
        name: "autotune",
        version: env!("CARGO_PKG_VERSION"),
        description: "PID auto-tuning: relay feedback (Ku, Pu) or a step test (FOPDT), gains proposed by \
                      Ziegler-Nichols, Cohen-Coon, SIMC or AMIGO",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let config = Config {
            relay_amplitude: params.scalar("relay_amplitude")?,
            hysteresis: params.scalar("hysteresis")?,
            step_size: params.scalar("step_size")?,
            direction: params.scalar("direction")?,
            quiet_samples: params.count("quiet_samples")?,
            cycles: params.count("cycles")?,
            tolerance: params.scalar("tolerance")?,
            max_duration: params.scalar("max_duration")?,
            band: params.scalar("band")?,
            max_swing: params.scalar("max_swing")?,
            u_min: params.get("u_min")?.scalar(),
            u_max: params.get("u_max")?.scalar(),
            rule: Rule::from_code(params.scalar("rule")?)?,
            controller: Controller::from_code(params.scalar("controller")?)?,
            process_gain: params.scalar("process_gain")?,
        };
        config.check(None)?;
        let period = params.period().unwrap_or(1.0);
        let requested = match params.scalar("run")? {
            0.0 => None,
            code => {
                let kind = kind(code)?;
                config.check(Some(kind))?;
                Some(new_experiment(&config, kind, period)?)
            }
        };
        Ok(Autotune {
            config,
            requested,
            running: None,
            mode_at_start: Mode::Auto,
            abort: None,
            state: State::Idle,
            results: Results::default(),
            period,
            message: String::with_capacity(1024),
        })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        self.period = ctx.period;
        let (y, u_in) = (ctx.scalar(IN_Y), ctx.scalar(IN_U));
        if let Some(experiment) = self.requested.take() {
            self.start(experiment, ctx);
            self.log(&ctx.log);
        }
        if let Some(reason) = self.abort.take() {
            self.stop(State::Aborted, None, Some(reason), ctx);
        }
        match self.running.as_mut().map(|e| e.sample(y)) {
            None => {
                ctx.set(OUT_U, u_in);
                ctx.set(OUT_TRACK, u_in);
            }
            Some(Outcome::Output(u)) => {
                let e = self.running.as_ref().expect("running");
                self.state = if e.in_quiet_phase() {
                    State::Quiet
                } else if e.settings.kind == Kind::Relay {
                    State::Relay
                } else {
                    State::Step
                };
                (self.results.noise, self.results.eps) = (e.sigma, e.eps);
                ctx.set(OUT_U, u);
                ctx.set(OUT_TRACK, e.u0);
            }
            Some(Outcome::Done(finding)) => self.finish(finding, ctx),
            Some(Outcome::Aborted(why)) => {
                let state = if matches!(why, Abort::TooLong { .. } | Abort::NoOscillation { .. } | Abort::Fit) {
                    State::NoResult
                } else {
                    State::Aborted
                };
                self.stop(state, Some(why), None, ctx);
            }
        }
        self.write_results(ctx);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.scalar();
        if port == P_RUN {
            return self.run(v);
        }
        let mut c = self.config;
        let whole = |v: f64| {
            if v >= 0.0 && v.fract() == 0.0 && v < 1e9 {
                Ok(v as usize)
            } else {
                Err(format!("must be a whole number, got {v}"))
            }
        };
        match port {
            P_RELAY => c.relay_amplitude = v,
            P_HYSTERESIS => c.hysteresis = v,
            P_STEP => c.step_size = v,
            P_DIRECTION => c.direction = v,
            P_QUIET => c.quiet_samples = whole(v).map_err(|e| format!("quiet_samples {e}"))?,
            P_CYCLES => c.cycles = whole(v).map_err(|e| format!("cycles {e}"))?,
            P_TOLERANCE => c.tolerance = v,
            P_DURATION => c.max_duration = v,
            P_BAND => c.band = v,
            P_SWING => c.max_swing = v,
            P_U_MIN => c.u_min = v,
            P_U_MAX => c.u_max = v,
            P_RULE => c.rule = Rule::from_code(v)?,
            P_CONTROLLER => c.controller = Controller::from_code(v)?,
            P_PROCESS_GAIN => c.process_gain = v,
            _ => return Err(format!("parameter '{}' cannot be changed on line", PORTS[port].name)),
        }
        if self.running.is_some() {
            return Err("an experiment is running: stop it first (run = 0), then change its settings".into());
        }
        // Asked for and not started (`run` in the same set): it starts with the new settings.
        let kind = self.requested.as_ref().map(|e| e.settings.kind);
        c.check(kind)?;
        self.config = c;
        if let Some(kind) = kind {
            self.requested = Some(new_experiment(&c, kind, self.period)?);
        }
        Ok(())
    }

    /// A mode change while an experiment runs means someone else took over: abort it.
    fn set_mode(&mut self, mode: Mode, _ctx: &mut StepContext<'_>) -> Result<(), String> {
        if self.running.is_some() && mode != self.mode_at_start {
            self.abort = Some(match mode {
                Mode::Manual => ABORT_REASONS[1],
                Mode::Auto => ABORT_REASONS[2],
            });
        }
        Ok(())
    }

    /// `[state, mode at start, pending abort, results, period, then the requested and the running
    /// experiment, each as a flag and its state]`: an experiment carries on where it was.
    fn save_state(&self) -> Vec<u8> {
        let r = &self.results;
        let abort = self.abort.and_then(|a| ABORT_REASONS.iter().position(|&b| b == a)).unwrap_or(0);
        let mut s = vec![
            self.state as u8 as f64,
            if self.mode_at_start == Mode::Auto { 1.0 } else { 0.0 },
            abort as f64,
            r.ku,
            r.pu,
            r.amplitude,
            r.eps,
            r.noise,
        ];
        match r.model {
            Some(m) => s.extend([1.0, m.gain, m.time_constant, m.dead_time]),
            None => s.extend([0.0; 4]),
        }
        match r.gains {
            Some(g) => s.extend([1.0, g.kc, g.ki, g.kd]),
            None => s.extend([0.0; 4]),
        }
        s.push(self.period);
        for e in [&self.requested, &self.running] {
            match e {
                Some(e) => {
                    s.push(1.0);
                    e.save(&mut s);
                }
                None => s.push(0.0),
            }
        }
        multicon_sdk::state_to_bytes(&s)
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s = multicon_sdk::state_from_bytes(bytes, "autotune")?;
        let bad = || "an autotune state cut short or not one this version wrote".to_string();
        if s.len() < 18 {
            return Err(bad());
        }
        let state = STATES.iter().copied().find(|&st| st as u8 as f64 == s[0]).ok_or_else(bad)?;
        let abort = match s[2] {
            0.0 => None,
            c if c.fract() == 0.0 && (c as usize) < ABORT_REASONS.len() => Some(ABORT_REASONS[c as usize]),
            _ => return Err(bad()),
        };
        let results = Results {
            ku: s[3],
            pu: s[4],
            amplitude: s[5],
            eps: s[6],
            noise: s[7],
            model: (s[8] == 1.0).then_some(Fopdt { gain: s[9], time_constant: s[10], dead_time: s[11] }),
            gains: (s[12] == 1.0).then_some(PidGains { kc: s[13], ki: s[14], kd: s[15] }),
        };
        let mut at = 17;
        let mut experiments = [None, None];
        for slot in &mut experiments {
            match s.get(at) {
                Some(0.0) => at += 1,
                Some(1.0) => {
                    let (e, used) = Experiment::load(&s[at + 1..])?;
                    *slot = Some(e);
                    at += 1 + used;
                }
                _ => return Err(bad()),
            }
        }
        if at != s.len() {
            return Err(bad());
        }
        let [requested, running] = experiments;
        (self.state, self.abort, self.results, self.period) = (state, abort, results, s[16]);
        self.mode_at_start = if s[1] == 1.0 { Mode::Auto } else { Mode::Manual };
        (self.requested, self.running) = (requested, running);
        Ok(())
    }
}

impl Autotune {
    /// `run`: start (1 relay, 2 step) or stop (0).
    fn run(&mut self, code: f64) -> Result<(), String> {
        if code == 0.0 {
            if self.running.is_some() {
                self.abort = Some(ABORT_REASONS[3]);
            }
            self.requested = None;
            return Ok(());
        }
        let kind = kind(code)?;
        if self.running.is_some() || self.requested.is_some() {
            return Err("an experiment is already running: stop it first (run = 0)".into());
        }
        self.config.check(Some(kind))?;
        self.requested = Some(new_experiment(&self.config, kind, self.period)?);
        Ok(())
    }
}

fn kind(code: f64) -> Result<Kind, String> {
    match code {
        1.0 => Ok(Kind::Relay),
        2.0 => Ok(Kind::Step),
        _ => Err(format!("run must be 0 (stop), 1 (relay experiment) or 2 (step test), got {code}")),
    }
}

multicon_sdk::export_act!(Autotune);
