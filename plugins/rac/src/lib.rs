//! `rac`: the Robust Adaptive Controller of thesis chapter 3 (MULTICON's `rac` task, Appendix 2B),
//! in the modified form of section 3.5: minimum-variance control of an augmented process, from a
//! CARIMA predictor with an integrator whose F' and G a normalised projection estimator with a
//! dead-zone identifies on line.
//!
//! With k = d̂ = `delay` + 1 (the model delay counting the hold) and u = U(t−1) the input read:
//!
//! ```text
//! Z(t)      = P Y(t) + Q U(t−k)                  P = Pn/Pd, Q = Qn/Qd        eq. 3.5.2
//! T'        = T Pn Qd = Tn Pn Qd / Td;  Z^f = Z/T',  U^f = U/T'               eq. 3.5.17
//! Z*(t+k)   = F' ΔZ^f(t) + G ΔU^f(t) + T'(1) Z^f(t)                           eq. 3.5.17
//! law       : R Ysp = F' ΔZ^f(t) + G ΔU^f(t) + T'(1) Z^f(t), solved for ΔU^f(t) (g0), eq. 3.5.18
//!             U(t) = T' U^f(t), clamped to [u_min, u_max]
//! estimator : ψ(t) = Z(t) − T'(1) Z^f(t−k) = θᵀ φ(t−k)                          eq. 3.5.19
//!             φ = [ΔZ^f(t−k) .. ΔZ^f(t−k−nf+1), ΔU^f(t−k) .. ΔU^f(t−k−ng+1)], θ = [F', G]
//!             normalised by n(t) = max(c, |Z(t−j)|, |U(t−1−j)| over the regressor's span),
//!             updated by the projection rule with dead-zone of section 3.3
//! ```
//!
//! The integrator F = F'Δ + T'(1) (eq. 3.5.15, exact since F(1) = C'(1)) makes the prediction
//! unbiased at rest whatever θ is, so the loop tracks without offset while the dead-zone has
//! frozen θ. `integrator = false` runs the law of eq. 3.5.12 instead (F estimated whole), whose
//! offset under a frozen estimate is what Figs. 3.4-3.5 show.
//!
//! U^f is always made from the input read (the applied U): a clamp here or downstream goes back
//! into the U^f history at the next sample, so the law cannot wind up, and the return from
//! manual starts from the operator's value. The details, every parameter and the tuning
//! guidance: docs/rac.md.

pub mod core;
mod history;
#[cfg(test)]
mod tests;
pub mod weights;

use crate::core::{Rac, Structure, Tuning};
use multicon_control::augmented::{WeightingLengths, augmented_transfer, controller_orders};
use multicon_control::{Coefficients, DeadZone, Polynomial, dead_zone_for_fractional_error};
use multicon_sdk::{
    Act, Log, Mode, ModelOutput, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port,
};
use weights::{Weightings, Which};

const PORTS: &[PortSpec] = &[
    PortSpec::input("sp", Shape::scalar()).describe("setpoint Ysp"),
    PortSpec::input("y", Shape::scalar()).describe("measurement Y(t)"),
    PortSpec::input("u", Shape::scalar())
        .describe("the input applied over the last period, U(t-1): the plant's applied value, or mv with delay = 1"),
    PortSpec::output("mv", Shape::scalar())
        .describe("manipulated variable U(t), within [u_min, u_max]; not written in manual"),
    PortSpec::output("f", Shape::vector(0)).describe("estimate of F' (or of F with integrator = false)"),
    PortSpec::output("g", Shape::vector(0)).describe("estimate of G = E B'"),
    PortSpec::output("g0", Shape::scalar()).describe("G's leading coefficient, which the law divides by"),
    PortSpec::output("z", Shape::scalar()).describe("augmented output Z(t) = P Y(t) + Q U(t-k)"),
    PortSpec::output("z_f", Shape::scalar()).describe("filtered augmented output Z^f(t) = Z(t)/T'"),
    PortSpec::output("sp_filtered", Shape::scalar()).describe("R Ysp, the law's target for Z*(t+k) (y while tracking)"),
    PortSpec::output("error", Shape::scalar()).describe("a-priori normalised prediction error e^n (eq. 3.3.1)"),
    PortSpec::output("norm", Shape::scalar()).describe("the normaliser n(t) of eq. 3.5.22"),
    PortSpec::output("in_dead_zone", Shape::flag())
        .describe("no estimator update this sample (dead-zone, or estimate off)"),
    PortSpec::output("identifying", Shape::flag()).describe("the initial identification sequence is running"),
    PortSpec::output("augmented", Shape::transfer_function(0, 0)).describe(
        "augmented process Z/U of the nominal model a, b: (z^-(1+nominal_delay) Pn Qd B + z^-k Pd Qn A)/(Pd Qd A)",
    ),
    PortSpec::parameter("delay", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("model delay d beyond the hold (k = d^ = d + 1, docs/adaptive.md)"),
    PortSpec::parameter("na", Shape::scalar()).default(&[1.0]).fixed().describe("model order of A (for nf, ng)"),
    PortSpec::parameter("nb", Shape::scalar()).default(&[1.0]).fixed().describe("coefficients of B (for nf, ng)"),
    PortSpec::parameter("nf", Shape::scalar())
        .default(&[-1.0])
        .fixed()
        .describe("coefficients of F' to estimate; -1: from na, nb and the weightings' lengths"),
    PortSpec::parameter("ng", Shape::scalar())
        .default(&[-1.0])
        .fixed()
        .describe("coefficients of G to estimate; -1: from na, nb and the weightings' lengths"),
    PortSpec::parameter("p_num", Shape::vector(0)).default(&[1.0]).describe("Pn, ascending z^-1 (length fixed)"),
    PortSpec::parameter("p_den", Shape::vector(0)).default(&[1.0]).describe("Pd (stable)"),
    PortSpec::parameter("q_num", Shape::vector(0)).default(&[0.0]).describe("Qn, e.g. [5, -5] for Q = 5 Delta"),
    PortSpec::parameter("q_den", Shape::vector(0)).default(&[1.0]).describe("Qd (stable)"),
    PortSpec::parameter("r_num", Shape::vector(0)).default(&[1.0]).describe("Rn, setpoint filter numerator"),
    PortSpec::parameter("r_den", Shape::vector(0)).default(&[1.0]).describe("Rd (stable)"),
    PortSpec::parameter("t_num", Shape::vector(0))
        .default(&[1.0])
        .describe("Tn, the T-filter (stable, e.g. [1, -0.8])"),
    PortSpec::parameter("t_den", Shape::vector(0)).default(&[1.0]).describe("Td (stable)"),
    PortSpec::parameter("dead_zone", Shape::scalar())
        .default(&[0.05])
        .describe("dead-zone Delta_b on the normalised error (0: none)"),
    PortSpec::parameter("fractional_error", Shape::scalar())
        .default(&[0.0])
        .describe("if > 0: Delta_b = fractional_error / 2 (section 3.7.2), overriding dead_zone"),
    PortSpec::parameter("zeta_lower", Shape::scalar()).default(&[0.0]).describe("zeta_l of eqs. 3.3.5-3.3.9"),
    PortSpec::parameter("zeta_upper", Shape::scalar()).default(&[10.0]).describe("zeta_u of eqs. 3.3.5-3.3.9"),
    PortSpec::parameter("norm_floor", Shape::scalar()).default(&[1.0]).describe("c of eq. 3.5.22, > 0"),
    PortSpec::parameter("norm_window", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("extra past samples in the normaliser (MULTICON's phiHi)"),
    PortSpec::parameter("g0_min", Shape::scalar())
        .default(&[1e-4])
        .describe("|g0| is kept at least this (estimator guard); below it the step fails"),
    PortSpec::parameter("estimate", Shape::flag()).default(&[1.0]).describe("estimator on/off"),
    PortSpec::parameter("integrator", Shape::flag())
        .default(&[1.0])
        .fixed()
        .describe("F = F' Delta + T'(1) (eq. 3.5.15); off: F estimated whole (eq. 3.5.12)"),
    PortSpec::parameter("theta0", Shape::vector(0)).fixed().describe("initial [F', G]; empty: all ones (section 3.7)"),
    PortSpec::parameter("ident_samples", Shape::scalar())
        .unit("samples")
        .default(&[20.0])
        .fixed()
        .describe("initial identification: samples of step changes before automatic control"),
    PortSpec::parameter("ident_hold", Shape::scalar())
        .unit("samples")
        .default(&[5.0])
        .describe("samples each identification step is held"),
    PortSpec::parameter("ident_amplitude", Shape::scalar())
        .default(&[1.0])
        .describe("identification steps: +/- this about the input at their start"),
    PortSpec::parameter("u_min", Shape::scalar())
        .default(&[f64::NEG_INFINITY])
        .non_finite()
        .describe("low output limit"),
    PortSpec::parameter("u_max", Shape::scalar()).default(&[f64::INFINITY]).non_finite().describe("high output limit"),
    PortSpec::parameter("a", Shape::vector(0)).describe("nominal model A = 1 + a1 z^-1 + ... for `augmented` only"),
    PortSpec::parameter("b", Shape::vector(0)).describe("nominal model B = b1 + b2 z^-1 + ... for `augmented` only"),
    PortSpec::parameter("nominal_delay", Shape::scalar())
        .unit("samples")
        .default(&[-1.0])
        .fixed()
        .describe("the nominal model's delay beyond the hold; -1: the model delay"),
];

const IN_SP: usize = port(PORTS, Role::Input, "sp");
const IN_Y: usize = port(PORTS, Role::Input, "y");
const IN_U: usize = port(PORTS, Role::Input, "u");
const OUT_MV: usize = port(PORTS, Role::Output, "mv");
const OUT_F: usize = port(PORTS, Role::Output, "f");
const OUT_G: usize = port(PORTS, Role::Output, "g");
const OUT_G0: usize = port(PORTS, Role::Output, "g0");
const OUT_Z: usize = port(PORTS, Role::Output, "z");
const OUT_Z_F: usize = port(PORTS, Role::Output, "z_f");
const OUT_SP_FILTERED: usize = port(PORTS, Role::Output, "sp_filtered");
const OUT_ERROR: usize = port(PORTS, Role::Output, "error");
const OUT_NORM: usize = port(PORTS, Role::Output, "norm");
const OUT_IN_DEAD_ZONE: usize = port(PORTS, Role::Output, "in_dead_zone");
const OUT_IDENTIFYING: usize = port(PORTS, Role::Output, "identifying");
const OUT_AUGMENTED: usize = port(PORTS, Role::Output, "augmented");

/// Port-table indices of the parameters changed on line.
/// The weighting polynomials' parameter names, in the port table's order.
const WEIGHTING_PARAMS: [(&str, Which, Polynomial); 8] = [
    ("p_num", Which::P, Polynomial::Num),
    ("p_den", Which::P, Polynomial::Den),
    ("q_num", Which::Q, Polynomial::Num),
    ("q_den", Which::Q, Polynomial::Den),
    ("r_num", Which::R, Polynomial::Num),
    ("r_den", Which::R, Polynomial::Den),
    ("t_num", Which::T, Polynomial::Num),
    ("t_den", Which::T, Polynomial::Den),
];
const PORT_P_NUM: usize = port(PORTS, Role::Parameter, "p_num");
const PORT_DEAD_ZONE: usize = port(PORTS, Role::Parameter, "dead_zone");
const PORT_FRACTIONAL_ERROR: usize = port(PORTS, Role::Parameter, "fractional_error");
const PORT_ZETA_LOWER: usize = port(PORTS, Role::Parameter, "zeta_lower");
const PORT_ZETA_UPPER: usize = port(PORTS, Role::Parameter, "zeta_upper");
const PORT_NORM_FLOOR: usize = port(PORTS, Role::Parameter, "norm_floor");
const PORT_G0_MIN: usize = port(PORTS, Role::Parameter, "g0_min");
const PORT_ESTIMATE: usize = port(PORTS, Role::Parameter, "estimate");
const PORT_IDENT_HOLD: usize = port(PORTS, Role::Parameter, "ident_hold");
const PORT_IDENT_AMPLITUDE: usize = port(PORTS, Role::Parameter, "ident_amplitude");
const PORT_U_MIN: usize = port(PORTS, Role::Parameter, "u_min");
const PORT_U_MAX: usize = port(PORTS, Role::Parameter, "u_max");
const PORT_A: usize = port(PORTS, Role::Parameter, "a");
const PORT_B: usize = port(PORTS, Role::Parameter, "b");

/// The nominal process model of the `augmented` output.
#[derive(Debug, Clone, PartialEq)]
struct Nominal {
    /// A with its leading 1.
    a: Vec<f64>,
    /// B, [0] when not given.
    b: Vec<f64>,
    delay: usize,
}

pub struct RacAct {
    rac: Rac,
    nominal: Nominal,
    /// The dead-zone as given, and the fractional error that overrides it when positive.
    dead_zone: f64,
    fractional_error: f64,
    augmented: ModelOutput,
    augmented_shape: Shape,
}

impl RacAct {
    fn effective_dead_zone(dead_zone: f64, fractional_error: f64) -> Result<f64, String> {
        if fractional_error > 0.0 {
            dead_zone_for_fractional_error(fractional_error).map_err(|e| e.to_string())
        } else {
            Ok(dead_zone)
        }
    }

    fn augmented_value(nominal: &Nominal, w: &Weightings, k: usize) -> (Vec<f64>, Vec<f64>) {
        augmented_transfer(&nominal.a, &nominal.b, nominal.delay, k, (&w.p.num, &w.p.den), (&w.q.num, &w.q.den))
    }

    fn retune(&mut self, change: impl FnOnce(&mut Tuning)) -> Result<(), String> {
        let mut tuning = self.rac.tuning;
        change(&mut tuning);
        self.rac.set_tuning(tuning)
    }
}

fn nominal_from(a: &[f64], b: &[f64], delay: usize) -> Nominal {
    let mut full_a = vec![1.0];
    full_a.extend_from_slice(a);
    Nominal { a: full_a, b: if b.is_empty() { vec![0.0] } else { b.to_vec() }, delay }
}

/// A `-1`-means-derived count parameter.
fn count_or_derived(params: &Params<'_>, name: &str, derived: usize) -> Result<usize, String> {
    if params.get(name)?.scalar() == -1.0 { Ok(derived) } else { params.count(name) }
}

impl Act for RacAct {
    const INFO: PluginInfo = PluginInfo {
        name: "rac",
        version: env!("CARGO_PKG_VERSION"),
        description: "Robust Adaptive Controller (thesis ch. 3): augmented process P Y + Q U, CARIMA predictor with \
                      integrator, projection estimator with dead-zone",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, log: &Log<'_>) -> Result<Self, String> {
        let k = params.count("delay")? + 1;
        let (na, nb) = (params.count("na")?, params.count("nb")?);
        let c = |num: &str, den: &str| -> Result<Coefficients, String> {
            Ok(Coefficients::new(params.vector(num)?, params.vector(den)?))
        };
        let weightings = Weightings {
            p: c("p_num", "p_den")?,
            q: c("q_num", "q_den")?,
            r: c("r_num", "r_den")?,
            t: c("t_num", "t_den")?,
        };
        let q_is_zero = weightings.q.num.iter().all(|&x| x == 0.0);
        let lengths = WeightingLengths {
            p_num: weightings.p.num.len(),
            p_den: weightings.p.den.len(),
            q_num: if q_is_zero { 0 } else { weightings.q.num.len() },
            q_den: weightings.q.den.len(),
            t_num: weightings.t.num.len(),
        };
        let integrator = params.flag("integrator")?;
        let (nf_derived, ng_derived) = controller_orders(na, nb, k, lengths);
        let nf = count_or_derived(params, "nf", nf_derived + usize::from(!integrator))?;
        let ng = count_or_derived(params, "ng", ng_derived)?;
        let theta0 = match params.vector("theta0")? {
            [] => vec![1.0; nf + ng],
            given => given.to_vec(),
        };
        let (dead_zone, fractional_error) = (params.scalar("dead_zone")?, params.scalar("fractional_error")?);
        let tuning = Tuning {
            dead_zone: DeadZone {
                delta_b: Self::effective_dead_zone(dead_zone, fractional_error)?,
                zeta_lower: params.scalar("zeta_lower")?,
                zeta_upper: params.scalar("zeta_upper")?,
            },
            norm_floor: params.scalar("norm_floor")?,
            g0_min: params.scalar("g0_min")?,
            estimate: params.flag("estimate")?,
            ident_hold: params.count("ident_hold")?,
            ident_amplitude: params.scalar("ident_amplitude")?,
            u_min: params.get("u_min")?.scalar(),
            u_max: params.get("u_max")?.scalar(),
        };
        let structure = Structure {
            k,
            nf,
            ng,
            integrator,
            norm_window: params.count("norm_window")?,
            ident_samples: params.count("ident_samples")?,
        };
        let (p1, q1) = weightings.gains_at_one();
        if (p1 - 1.0).abs() > 1e-9 {
            log.warn(&format!("P(1) = {p1}, not 1: y settles at R(1)/P(1) times the setpoint (section 3.5.3)"));
        }
        if q1.abs() > 1e-9 {
            log.warn(&format!("Q(1) = {q1}, not 0: the steady state has an offset proportional to U (section 3.5.6)"));
        }
        let rac = Rac::new(structure, tuning, weightings, &theta0)?;
        let nominal_delay = count_or_derived(params, "nominal_delay", k - 1)?;
        let nominal = nominal_from(params.vector("a")?, params.vector("b")?, nominal_delay);
        let (num, den) = Self::augmented_value(&nominal, rac.weightings(), k);
        let augmented_shape = Shape::transfer_function(num.len() as u32, den.len() as u32);
        Ok(RacAct { rac, nominal, dead_zone, fractional_error, augmented: ModelOutput::default(), augmented_shape })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        let s = &self.rac.structure;
        match PORTS[port].name {
            "f" => Some(Shape::vector(s.nf.max(1) as u32)),
            "g" => Some(Shape::vector(s.ng as u32)),
            "augmented" => Some(self.augmented_shape),
            _ => None,
        }
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let (sp, y, u) = (ctx.scalar(IN_SP), ctx.scalar(IN_Y), ctx.scalar(IN_U));
        let auto = ctx.mode == Mode::Auto;
        let sample = self.rac.step(y, u, sp, auto, ctx.tick).map_err(|f| f.message().to_string())?;
        if let Some(mv) = sample.u {
            ctx.set(OUT_MV, mv);
        }
        let nf = self.rac.structure.nf;
        let (f, g) = self.rac.theta().split_at(nf);
        ctx.output(OUT_F)[..nf].copy_from_slice(f);
        ctx.output(OUT_G).copy_from_slice(g);
        ctx.set(OUT_G0, g[0]);
        ctx.set(OUT_Z, sample.z);
        ctx.set(OUT_Z_F, sample.z_f);
        ctx.set(OUT_SP_FILTERED, sample.sp_filtered);
        ctx.set(OUT_ERROR, sample.error);
        ctx.set(OUT_NORM, sample.norm);
        ctx.set(OUT_IN_DEAD_ZONE, f64::from(u8::from(sample.in_dead_zone)));
        ctx.set(OUT_IDENTIFYING, f64::from(u8::from(sample.identifying)));
        let (nominal, weightings, k) = (&self.nominal, self.rac.weightings(), self.rac.structure.k);
        let value = self.augmented.get(ctx.period, || Self::augmented_value(nominal, weightings, k));
        ctx.output(OUT_AUGMENTED).copy_from_slice(value);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.scalar();
        if let Some(&(_, which, part)) = port.checked_sub(PORT_P_NUM).and_then(|i| WEIGHTING_PARAMS.get(i)) {
            let w = self.rac.weightings().replacing(which, part, value.as_slice());
            self.rac.set_weightings(w)?;
            self.augmented.invalidate();
            return Ok(());
        }
        match port {
            PORT_DEAD_ZONE | PORT_FRACTIONAL_ERROR => {
                let (dz, fe) = if port == PORT_DEAD_ZONE { (v, 0.0) } else { (self.dead_zone, v) };
                let delta_b = Self::effective_dead_zone(dz, fe)?;
                self.retune(|t| t.dead_zone.delta_b = delta_b)?;
                (self.dead_zone, self.fractional_error) = (dz, fe);
                Ok(())
            }
            PORT_ZETA_LOWER => self.retune(|t| t.dead_zone.zeta_lower = v),
            PORT_ZETA_UPPER => self.retune(|t| t.dead_zone.zeta_upper = v),
            PORT_NORM_FLOOR => self.retune(|t| t.norm_floor = v),
            PORT_G0_MIN => self.retune(|t| t.g0_min = v),
            PORT_ESTIMATE => self.retune(|t| t.estimate = value.flag()),
            PORT_IDENT_AMPLITUDE => self.retune(|t| t.ident_amplitude = v),
            PORT_IDENT_HOLD => {
                if !(v >= 1.0 && v.fract() == 0.0) {
                    return Err(format!("ident_hold must be a whole number of samples >= 1, got {v}"));
                }
                self.retune(|t| t.ident_hold = v as usize)
            }
            PORT_U_MIN => self.retune(|t| t.u_min = v),
            PORT_U_MAX => self.retune(|t| t.u_max = v),
            PORT_A | PORT_B => {
                let (a, b) = (&self.nominal.a[1..], self.nominal.b.as_slice());
                let (a, b) = if port == PORT_A { (value.as_slice(), b) } else { (a, value.as_slice()) };
                if a.iter().chain(b).any(|x| !x.is_finite()) {
                    return Err("the nominal model must be finite".into());
                }
                self.nominal = nominal_from(a, b, self.nominal.delay);
                self.augmented.invalidate();
                Ok(())
            }
            _ => Err(format!("parameter '{}' cannot be changed on line", PORTS[port].name)),
        }
    }

    fn set_mode(&mut self, mode: Mode, _ctx: &mut StepContext<'_>) -> Result<(), String> {
        if mode == Mode::Auto {
            self.rac.return_to_auto();
        }
        Ok(())
    }

    fn save_state(&self) -> Vec<u8> {
        multicon_sdk::state_to_bytes(&self.rac.save())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.rac.load(&multicon_sdk::state_from_bytes(bytes, "rac")?)
    }
}

multicon_sdk::export_act!(RacAct);
