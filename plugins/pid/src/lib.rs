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
//! Modes: in manual the output is not written (the operator owns it); the memories still follow
//! sp and y every sample, so the first sample back in auto moves the output from the operator's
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
use multicon_sdk::{Act, Log, Mode, Params, PluginInfo, PortSpec, Shape, StepContext, ValueRef};

const IN_SP: usize = 0;
const IN_Y: usize = 1;
const OUT_U: usize = 0;
const OUT_MODEL: usize = 1;

const PORT_KC: usize = 4;
const PORT_KI: usize = 5;
const PORT_KD: usize = 6;
const PORT_STRUCTURE: usize = 7;
const PORT_U_MIN: usize = 8;
const PORT_U_MAX: usize = 9;
const PORT_DERIV_TAU: usize = 10;

pub struct Pid {
    law: VelocityPid,
    u_min: f64,
    u_max: f64,
    /// Tick of the last step; a step at any other tick than the next one restarts at rest.
    last_tick: Option<u64>,
}

fn check_limits(u_min: f64, u_max: f64) -> Result<(), String> {
    if u_min.is_nan() || u_max.is_nan() || u_min > u_max {
        return Err(format!("limits must satisfy u_min <= u_max, got u_min = {u_min}, u_max = {u_max}"));
    }
    Ok(())
}

impl Act for Pid {
    const INFO: PluginInfo = PluginInfo {
        name: "pid",
        version: env!("CARGO_PKG_VERSION"),
        description: "Velocity-form PID (setpoint on PID/PI/I), limits with anti-windup, bumpless auto/manual",
        ports: &[
            PortSpec::input("sp", Shape::scalar()).describe("setpoint, in the units of y"),
            PortSpec::input("y", Shape::scalar()).describe("measurement (controlled variable)"),
            PortSpec::output("u", Shape::scalar())
                .describe("manipulated variable, within [u_min, u_max]; not written in manual"),
            PortSpec::output("model", Shape::transfer_function(3, 3))
                .describe("C(z^-1) from e = sp - y to u, setpoint-on-PID form (the feedback path of every structure)"),
            PortSpec::parameter("kc", Shape::scalar())
                .default(&[1.0])
                .describe("proportional gain K_c (u per unit of e)"),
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
                .default(&[f64::NEG_INFINITY])
                .describe("low output limit (thesis cntl)"),
            PortSpec::parameter("u_max", Shape::scalar())
                .default(&[f64::INFINITY])
                .describe("high output limit (thesis cnth)"),
            PortSpec::parameter("deriv_tau", Shape::scalar())
                .unit("s")
                .default(&[0.0])
                .describe("time constant of the derivative filter K_d s/(T_f s + 1); 0: unfiltered"),
        ],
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
        Ok(Pid { law: VelocityPid::new(gains, structure), u_min, u_max, last_tick: None })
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
        let du = self.law.increment(sp, y, ctx.period);
        if ctx.mode == Mode::Auto {
            let u = (ctx.held(OUT_U) + du).clamp(self.u_min, self.u_max);
            ctx.set(OUT_U, u);
        }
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
            PORT_U_MIN | PORT_U_MAX => {
                let (lo, hi) = if port == PORT_U_MIN { (v, self.u_max) } else { (self.u_min, v) };
                check_limits(lo, hi)?;
                (self.u_min, self.u_max) = (lo, hi);
                return Ok(());
            }
            _ => return Err(format!("parameter '{}' cannot be changed on line", Self::INFO.ports[port].name)),
        }
        gains.check()?;
        self.law.gains = gains;
        Ok(())
    }

    /// State: the last tick (u64), then a flag for "memories valid" and sp, y, de, dy (f64).
    fn save_state(&self) -> Vec<u8> {
        let mut bytes = self.last_tick.unwrap_or(u64::MAX).to_le_bytes().to_vec();
        let m = self.law.memory;
        let values = match m {
            Some(m) => [1.0, m.sp, m.y, m.de, m.dy],
            None => [0.0; 5],
        };
        for v in values {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        if bytes.len() != 48 {
            return Err(format!("pid state is 48 bytes, got {}", bytes.len()));
        }
        let tick = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
        let v: Vec<f64> =
            bytes[8..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err("pid state holds a non-finite value".into());
        }
        self.last_tick = (tick != u64::MAX).then_some(tick);
        self.law.memory = (v[0] != 0.0).then_some(Memory { sp: v[1], y: v[2], de: v[3], dy: v[4] });
        Ok(())
    }
}

multicon_sdk::export_act!(Pid);
