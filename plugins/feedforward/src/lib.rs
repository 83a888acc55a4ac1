//! `feedforward`: static feedforward from a measured disturbance (Appendix 2A eq. 5, printed as
//! U(t) = U(t) + K_ff (V(t) - V̄); the left U is the total, the right one the feedback output):
//!
//! ```text
//! u(t) = u_fb(t) + K_ff (v(t) - V̄) + b(t)
//! ```
//!
//! For cancellation of a disturbance with steady-state gain K_v on y by a process of gain K_p,
//! K_ff = -K_v/K_p (eq. 4.4.16 at s = 0, with the ratio the right way up: docs/thesis-notes.md).
//! A dynamic feedforward is a `filter` instance on v in front of this one.
//!
//! b(t) is a bias for bumpless switching; it is 0 as long as nothing is switched. When `enabled`,
//! `kff` or `v_nominal` change, b takes up the step the change would cause, and when the loop
//! returns to auto, b takes up the difference between the operator's output and
//! u_fb + K_ff (v - V̄); then b fades with the time constant `fade_time`. The default ∞ keeps it:
//! switching on then feeds forward the changes of v from the moment of switching, and switching
//! off freezes the contribution, which is what differencing the formula (the velocity form the
//! thesis's loops use) gives; the feedback controller's integral action has already absorbed
//! the disturbance's effect up to that moment, so adding K_ff (v - V̄) in one step would be a
//! bump the feedback would then have to undo. `fade_time = 0` gives the formula without bias.
//!
//! In manual the output is not written (the operator owns it). Each instance keeps its own
//! state: chain instances (u of one into u_fb of the next) for several disturbances.

mod bias;
#[cfg(test)]
mod tests;

use bias::{Feedforward, Settings};
use multicon_sdk::{Act, Log, Mode, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};

const PORTS: &[PortSpec] =
    &[
        PortSpec::input("u_fb", Shape::scalar()).describe("feedback controller output"),
        PortSpec::input("v", Shape::scalar()).describe("measured disturbance"),
        PortSpec::output("u", Shape::scalar())
            .unit("=u_fb")
            .describe("u_fb + kff (v - v_nominal) + switching bias; not written in manual"),
        PortSpec::parameter("kff", Shape::scalar()).default(&[0.0]).describe("feedforward gain (u per unit of v)"),
        PortSpec::parameter("v_nominal", Shape::scalar())
            .unit("=v")
            .default(&[0.0])
            .describe("nominal disturbance V̄ (units of v)"),
        PortSpec::parameter("enabled", Shape::flag()).default(&[1.0]).describe("feedforward on/off"),
        PortSpec::parameter("fade_time", Shape::scalar()).unit("s").default(&[f64::INFINITY]).non_finite().describe(
            "time constant of the switching bias; ∞: kept (velocity-form switching), 0: no bumpless switching",
        ),
    ];

const IN_U_FB: usize = port(PORTS, Role::Input, "u_fb");
const IN_V: usize = port(PORTS, Role::Input, "v");
const OUT_U: usize = port(PORTS, Role::Output, "u");

const PORT_KFF: usize = port(PORTS, Role::Parameter, "kff");
const PORT_V_NOMINAL: usize = port(PORTS, Role::Parameter, "v_nominal");
const PORT_ENABLED: usize = port(PORTS, Role::Parameter, "enabled");
const PORT_FADE_TIME: usize = port(PORTS, Role::Parameter, "fade_time");

pub struct FeedforwardAct {
    ff: Feedforward,
}

fn finite(name: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() { Ok(v) } else { Err(format!("{name} must be finite, got {v}")) }
}

impl Act for FeedforwardAct {
    const INFO: PluginInfo = PluginInfo {
        name: "feedforward",
        version: env!("CARGO_PKG_VERSION"),
        description: "Static feedforward u = u_fb + kff (v - v_nominal), bumpless on/off",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let settings = Settings {
            kff: params.scalar("kff")?,
            v_nominal: params.scalar("v_nominal")?,
            enabled: params.flag("enabled")?,
        };
        let fade_time = params.get("fade_time")?.scalar();
        bias::check_fade_time(fade_time)?;
        Ok(FeedforwardAct { ff: Feedforward::new(settings, fade_time) })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        if ctx.mode == Mode::Manual {
            return Ok(());
        }
        let (u_fb, v) = (ctx.scalar(IN_U_FB), ctx.scalar(IN_V));
        if !(u_fb.is_finite() && v.is_finite()) {
            return Err(format!("input u_fb = {u_fb} or v = {v} is not finite"));
        }
        let u = self.ff.output(u_fb, v, ctx.period);
        ctx.set(OUT_U, u);
        Ok(())
    }

    fn set_mode(&mut self, mode: Mode, ctx: &mut StepContext<'_>) -> Result<(), String> {
        if mode == Mode::Auto {
            let (u_fb, v) = (ctx.scalar(IN_U_FB), ctx.scalar(IN_V));
            if u_fb.is_finite() && v.is_finite() {
                self.ff.align(ctx.held(OUT_U), u_fb, v);
            }
        }
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let s = &mut self.ff.settings;
        match port {
            PORT_KFF => s.kff = finite("kff", value.scalar())?,
            PORT_V_NOMINAL => s.v_nominal = finite("v_nominal", value.scalar())?,
            PORT_ENABLED => s.enabled = value.flag(),
            PORT_FADE_TIME => {
                bias::check_fade_time(value.scalar())?;
                self.ff.fade_time = value.scalar();
            }
            _ => return Err(Self::INFO.not_changeable(port)),
        }
        Ok(())
    }

    /// State: the bias (f64). The settings are parameters, restored by the host.
    fn save_state(&self) -> Vec<u8> {
        self.ff.bias.to_le_bytes().to_vec()
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let bias = f64::from_le_bytes(
            bytes.try_into().map_err(|_| format!("feedforward state is 8 bytes, got {}", bytes.len()))?,
        );
        self.ff.bias = finite("bias", bias)?;
        Ok(())
    }
}

multicon_sdk::export_act!(FeedforwardAct);
