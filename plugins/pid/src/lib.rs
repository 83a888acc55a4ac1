//! `pid`: velocity-form PID with the three setpoint structures of thesis section 2.4, output
//! limits with anti-windup, bumpless auto/manual and bumpless on-line tuning.
//!
//! Gains are those of the parallel positional form (eq. 2.4.1, the form of the thesis's worked
//! Cohen-Coon example in section 2.6):
//!
//! ```text
//! u(t) = K_c e(t) + K_i T_s Σ_{i<=t} e(i) + K_d/T_s (e(t) - e(t-1)),   e = sp - y
//! ```
//!
//! Differencing gives the increment this ACT applies, T_s being the loop period:
//!
//! ```text
//! structure 0, setpoint on PID (eq. 2.4.2 corrected: the e(t-1) coefficient is K_c + 2K_d/T_s):
//!   Δu = (K_c + K_i T_s + K_d/T_s) e(t) - (K_c + 2K_d/T_s) e(t-1) + K_d/T_s e(t-2)
//! structure 1, setpoint on PI (eq. 2.4.3):
//!   Δu = K_c (e(t) - e(t-1)) + K_i T_s e(t) + K_d/T_s (-y(t) + 2y(t-1) - y(t-2))
//! structure 2, setpoint on I only (eq. 2.4.4):
//!   Δu = K_c (-y(t) + y(t-1)) + K_i T_s e(t) + K_d/T_s (-y(t) + 2y(t-1) - y(t-2))
//! ```
//!
//! With `deriv_tau` = T_f > 0 the derivative term becomes K_d s/(T_f s + 1), discretised by the
//! backward difference: its K_d/T_s (x(t) - x(t-1)) turns into K_d s(t) with
//! s(t) = β s(t-1) + (x(t) - x(t-1))/(T_f + T_s), β = T_f/(T_f + T_s).
//!
//! Then, in auto, u(t) = clamp(u(t-1) + Δu, u_min, u_max), where u(t-1) is the output's current
//! value (what the host pre-fills: the last output, or the operator's value after manual). The
//! increment always starts from the clamped value, so the integral cannot wind up: the output
//! leaves a limit as soon as Δu changes sign.
//!
//! External reset (`track` on): when the limit is downstream of the controller (feedforward
//! added, a valve bias, the valve's own travel), the controller's own clamp does not see it and
//! u would wind up beyond what is applied. With `track`, the increment starts from the input
//! `u_track` instead, the value actually applied over the last period expressed in u's units
//! (e.g. the plant's `valve_applied` minus the bias and the feedforward):
//! u(t) = clamp(u_track + Δu, u_min, u_max). Then u leaves the downstream limit as soon as Δu
//! changes sign, whatever that limit is. Off (the default), `u_track` is not read.
//!
//! Setpoint tracking (`sp_track` on, thesis Appendix 2 "setpoint tracking" in manual): in manual
//! the working setpoint `sp_work` follows y every sample, so e = 0 in the memories and the
//! return to auto starts with no integral action on an old error. Back in auto the working
//! setpoint stays at the last tracked value until the `sp` input next changes (from its value at
//! the last manual sample); from then on it follows `sp` (a setpoint step, kicked or not as the
//! structure says). Off (the default), `sp_work` is `sp` at every sample.
//!
//! Modes: in manual the output is not written (the operator owns it); the memories still follow
//! the working setpoint and y every sample, so the first sample back in auto moves the output from the operator's
//! value by that sample's increment only. At the first sample, and after any gap in the samples
//! (the task was stopped by a fault), the controller starts at rest at the current sample: no
//! proportional or derivative kick.
//!
//! The `model` output is C(z^-1) from e to u of the setpoint-on-PID form with the current
//! gains, which is also the feedback path (-y to u) of every structure: see [`law::controller_tf`].

mod law;
#[cfg(test)]
mod tests;

use law::{Gains, Memory, Structure, VelocityPid};
use multicon_sdk::{Act, Log, Mode, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};

const PORTS: &[PortSpec] = &[
    PortSpec::input("sp", Shape::scalar()).unit("=y").describe("setpoint, in the units of y"),
    PortSpec::input("y", Shape::scalar()).describe("measurement (controlled variable)"),
    PortSpec::input("u_track", Shape::scalar())
        .unit("=u")
        .default(&[0.0])
        .describe("with track on: the value applied over the last period, in u's units (external reset)"),
    PortSpec::output("u", Shape::scalar())
        .describe("manipulated variable, within [u_min, u_max]; not written in manual"),
    PortSpec::output("model", Shape::transfer_function(3, 3))
        .describe("C(z^-1) from e = sp - y to u, setpoint-on-PID form (the feedback path of every structure)"),
    PortSpec::output("sp_work", Shape::scalar())
        .unit("=y")
        .describe("working setpoint: sp, or with sp_track y in manual and the tracked value after it"),
    PortSpec::parameter("kc", Shape::scalar()).default(&[1.0]).describe("proportional gain K_c (u per unit of e)"),
    PortSpec::parameter("ki", Shape::scalar())
        .unit("1/s")
        .default(&[0.0])
        .describe("integral gain K_i = K_c/T_i (parallel form, eq. 2.4.1)"),
    PortSpec::parameter("kd", Shape::scalar())
        .unit("s")
        .default(&[0.0])
        .describe("derivative gain K_d = K_c T_d (parallel form, eq. 2.4.1)"),
    PortSpec::parameter("structure", Shape::scalar())
        .default(&[0.0])
        .describe("0: setpoint on PID, 1: on PI (D on -y), 2: on I only (P and D on -y)"),
    PortSpec::parameter("u_min", Shape::scalar())
        .unit("=u")
        .default(&[f64::NEG_INFINITY])
        .non_finite()
        .describe("low output limit (thesis cntl); -inf: none"),
    PortSpec::parameter("u_max", Shape::scalar())
        .unit("=u")
        .default(&[f64::INFINITY])
        .non_finite()
        .describe("high output limit (thesis cnth); inf: none"),
    PortSpec::parameter("deriv_tau", Shape::scalar())
        .unit("s")
        .default(&[0.0])
        .describe("time constant of the derivative filter K_d s/(T_f s + 1); 0: unfiltered"),
    PortSpec::parameter("track", Shape::flag())
        .default(&[0.0])
        .describe("external reset: start each increment from u_track (a limit downstream)"),
    PortSpec::parameter("sp_track", Shape::flag())
        .default(&[0.0])
        .describe("in manual the working setpoint follows y (bumpless return, no old integral)"),
];

const IN_SP: usize = port(PORTS, Role::Input, "sp");
const IN_Y: usize = port(PORTS, Role::Input, "y");
const IN_U_TRACK: usize = port(PORTS, Role::Input, "u_track");
const OUT_U: usize = port(PORTS, Role::Output, "u");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");
const OUT_SP_WORK: usize = port(PORTS, Role::Output, "sp_work");

const PORT_KC: usize = port(PORTS, Role::Parameter, "kc");
const PORT_KI: usize = port(PORTS, Role::Parameter, "ki");
const PORT_KD: usize = port(PORTS, Role::Parameter, "kd");
const PORT_STRUCTURE: usize = port(PORTS, Role::Parameter, "structure");
const PORT_U_MIN: usize = port(PORTS, Role::Parameter, "u_min");
const PORT_U_MAX: usize = port(PORTS, Role::Parameter, "u_max");
const PORT_DERIV_TAU: usize = port(PORTS, Role::Parameter, "deriv_tau");
const PORT_TRACK: usize = port(PORTS, Role::Parameter, "track");
const PORT_SP_TRACK: usize = port(PORTS, Role::Parameter, "sp_track");

/// The tick (8 bytes) and eight f64: see `save_state` below.
const STATE_BYTES: usize = 8 + 8 * 8;

pub struct Pid {
    law: VelocityPid,
    u_min: f64,
    u_max: f64,
    /// Tick of the last step; a step at any other tick than the next one restarts at rest.
    last_tick: Option<u64>,
    /// External reset: the increment starts from `u_track`, not from the held output.
    track: bool,
    working: WorkingSetpoint,
}

/// The setpoint the law works on: `sp`, or, with tracking, y in manual and the last tracked
/// value after it until `sp` changes.
#[derive(Debug, Clone, Copy, Default)]
struct WorkingSetpoint {
    tracking: bool,
    /// After tracking in manual: (the tracked setpoint, the `sp` input at that sample).
    tracked: Option<(f64, f64)>,
}

impl WorkingSetpoint {
    fn next(&mut self, sp: f64, y: f64, mode: Mode) -> f64 {
        if !self.tracking {
            self.tracked = None;
            return sp;
        }
        if mode == Mode::Manual {
            self.tracked = Some((y, sp));
            return y;
        }
        match self.tracked {
            Some((held, sp_then)) if sp == sp_then => held,
            _ => {
                self.tracked = None;
                sp
            }
        }
    }
}

fn check_limits(u_min: f64, u_max: f64) -> Result<(), String> {
    if u_min.is_nan() || u_max.is_nan() || u_min > u_max {
        return Err(format!("limits must satisfy u_min <= u_max, got u_min = {u_min}, u_max = {u_max}"));
    }
    Ok(())
}

impl Pid {
    /// What the increment is added to: the held output, or with external reset the applied value.
    fn increment_base(&self, ctx: &StepContext<'_>) -> Result<f64, String> {
        if !self.track {
            return Ok(ctx.held(OUT_U));
        }
        let applied = ctx.scalar(IN_U_TRACK);
        if !applied.is_finite() {
            return Err(format!("u_track {applied} is not finite"));
        }
        Ok(applied)
    }
}

impl Act for Pid {
    const INFO: PluginInfo = PluginInfo {
        name: "pid",
        version: env!("CARGO_PKG_VERSION"),
        description: "Velocity-form PID (setpoint on PID/PI/I), limits with anti-windup, bumpless auto/manual",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, log: &Log<'_>) -> Result<Self, String> {
        let gains = Gains {
            kc: params.scalar("kc")?,
            ki: params.scalar("ki")?,
            kd: params.scalar("kd")?,
            deriv_tau: params.scalar("deriv_tau")?,
        };
        gains.check()?;
        let structure = Structure::from_code(params.scalar("structure")?)?;
        let (u_min, u_max) = (params.get("u_min")?.scalar(), params.get("u_max")?.scalar());
        check_limits(u_min, u_max)?;
        if structure == Structure::SetpointOnI && gains.ki == 0.0 {
            log.warn("structure 2 (setpoint on I only) with ki = 0: the setpoint has no effect on u");
        }
        Ok(Pid {
            law: VelocityPid::new(gains, structure),
            u_min,
            u_max,
            last_tick: None,
            track: params.flag("track")?,
            working: WorkingSetpoint { tracking: params.flag("sp_track")?, tracked: None },
        })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let (sp, y) = (ctx.scalar(IN_SP), ctx.scalar(IN_Y));
        if !(sp.is_finite() && y.is_finite()) {
            return Err(format!("setpoint {sp} or measurement {y} is not finite"));
        }
        if self.last_tick.and_then(|t| t.checked_add(1)) != Some(ctx.tick) {
            self.law.restart();
        }
        self.last_tick = Some(ctx.tick);
        let sp_work = self.working.next(sp, y, ctx.mode);
        let du = self.law.increment(sp_work, y, ctx.period);
        if ctx.mode == Mode::Auto {
            let u = (self.increment_base(ctx)? + du).clamp(self.u_min, self.u_max);
            ctx.set(OUT_U, u);
        }
        ctx.set(OUT_SP_WORK, sp_work);
        let model = law::controller_tf(&self.law.gains, ctx.period);
        ctx.output(OUT_MODEL).copy_from_slice(&model);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.scalar();
        let mut gains = self.law.gains;
        match port {
            PORT_KC => gains.kc = v,
            PORT_KI => gains.ki = v,
            PORT_KD => gains.kd = v,
            PORT_DERIV_TAU => gains.deriv_tau = v,
            PORT_STRUCTURE => {
                self.law.structure = Structure::from_code(v)?;
                return Ok(());
            }
            PORT_TRACK => {
                self.track = value.flag();
                return Ok(());
            }
            PORT_SP_TRACK => {
                self.working = WorkingSetpoint { tracking: value.flag(), tracked: None };
                return Ok(());
            }
            PORT_U_MIN | PORT_U_MAX => {
                let (lo, hi) = if port == PORT_U_MIN { (v, self.u_max) } else { (self.u_min, v) };
                check_limits(lo, hi)?;
                (self.u_min, self.u_max) = (lo, hi);
                return Ok(());
            }
            _ => return Err(Self::INFO.not_changeable(port)),
        }
        gains.check()?;
        self.law.gains = gains;
        Ok(())
    }

    /// State: the last tick (u64), then as f64: a flag for "memories valid" and sp, y, de, dy,
    /// then a flag for "a tracked setpoint is held" and that setpoint and the sp it was held at.
    fn save_state(&self) -> Vec<u8> {
        let mut bytes = self.last_tick.unwrap_or(u64::MAX).to_le_bytes().to_vec();
        let memory = match self.law.memory {
            Some(m) => [1.0, m.sp, m.y, m.de, m.dy],
            None => [0.0; 5],
        };
        let tracked = match self.working.tracked {
            Some((held, sp_then)) => [1.0, held, sp_then],
            None => [0.0; 3],
        };
        for v in memory.into_iter().chain(tracked) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        if bytes.len() != STATE_BYTES {
            return Err(format!("pid state is {STATE_BYTES} bytes, got {}", bytes.len()));
        }
        let tick = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
        let v: Vec<f64> =
            bytes[8..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err("pid state holds a non-finite value".into());
        }
        self.last_tick = (tick != u64::MAX).then_some(tick);
        self.law.memory = (v[0] != 0.0).then_some(Memory { sp: v[1], y: v[2], de: v[3], dy: v[4] });
        self.working.tracked = (v[5] != 0.0).then_some((v[6], v[7]));
        Ok(())
    }
}

multicon_sdk::export_act!(Pid);
