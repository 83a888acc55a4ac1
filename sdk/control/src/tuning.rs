//! PID tuning rules, with gains in the `pid` ACT's parallel form (thesis eq. 2.4.1):
//!
//! ```text
//! u = K_c e + K_i ∫e dt + K_d de/dt,     K_i = K_c/T_i,  K_d = K_c T_d
//! ```
//!
//! (K_i and K_d are *not* multiplied by K_c again; docs/thesis-notes.md, section 2.4.) Every
//! rule below is written for the ideal (ISA) form K_c (1 + 1/(T_i s) + T_d s) unless it says
//! otherwise, and converted with the two identities above.
//!
//! From the ultimate point (K_u, P_u) of a relay experiment:
//! - **Ziegler–Nichols** (1942, the closed-loop method): P K_c = 0.5 K_u; PI 0.45 K_u,
//!   T_i = P_u/1.2; PID 0.6 K_u, T_i = P_u/2, T_d = P_u/8.
//!
//! From a first-order-plus-dead-time model K e^{-θs}/(τs + 1), with r = θ/τ:
//! - **Ziegler–Nichols** (the reaction-curve method): P K_c = τ/(Kθ); PI 0.9 τ/(Kθ),
//!   T_i = θ/0.3; PID 1.2 τ/(Kθ), T_i = 2θ, T_d = θ/2.
//! - **Cohen–Coon** (1953; as thesis section 2.5 uses it, and as its section 2.6 example
//!   computes K_c = 1.103, K_i = 0.019, K_d = 10.81 for 2.16 e^{-30s}/(48s + 1)):
//!   P K_c = τ/(Kθ) (1 + r/3); PI τ/(Kθ) (0.9 + r/12), T_i = θ (30 + 3r)/(9 + 20r);
//!   PID τ/(Kθ) (4/3 + r/4), T_i = θ (32 + 6r)/(13 + 8r), T_d = 4θ/(11 + 2r).
//! - **SIMC** (Skogestad 2003), closed-loop time constant τ_c = θ ("tight control"):
//!   PI K_c = τ/(K (τ_c + θ)), T_i = min(τ, 4 (τ_c + θ)). PID: the improved SIMC rule for a
//!   FOPDT process (Grimholt and Skogestad 2018), in series form K_c' (1 + 1/(τ_I s))(1 + τ_D s)
//!   with K_c' = (τ + θ/3)/(K (τ_c + θ)), τ_I = min(τ + θ/3, 4 (τ_c + θ)), τ_D = θ/3; in parallel
//!   form K_c = K_c' (1 + τ_D/τ_I), K_i = K_c'/τ_I, K_d = K_c' τ_D.
//! - **AMIGO** (Åström and Hägglund 2004): PI K_c = 0.15/K + (0.35 − θτ/(θ + τ)²) τ/(Kθ),
//!   T_i = 0.35θ + 13θτ²/(τ² + 12θτ + 7θ²); PID K_c = (0.2 + 0.45 τ/θ)/K,
//!   T_i = θ (0.4θ + 0.8τ)/(θ + 0.1τ), T_d = 0.5θτ/(0.3θ + τ). (AMIGO has no P rule.)
//!
//! **Sampling.** A PID run every T_s seconds behind a zero-order hold sees about T_s/2 more
//! dead time than the process has; the model-based rules take θ + T_s/2 when given the sample
//! time (`configs/fig2_1.toml` tunes its Cohen–Coon PID so). With T_s = 0 they are the
//! continuous rules, which reproduce the thesis's example. The ultimate point of a relay
//! experiment on the sampled loop already holds the hold's lag.

use crate::error::ControlError;
use std::f64::consts::PI;

/// First-order plus dead time: K e^{-θs}/(τs + 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fopdt {
    /// Static gain K (output units per input unit).
    pub gain: f64,
    /// Time constant τ, seconds.
    pub time_constant: f64,
    /// Dead time θ, seconds.
    pub dead_time: f64,
}

/// The ultimate gain and period: where a proportional controller K_u puts the loop on the
/// edge of stability, oscillating with period P_u.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ultimate {
    /// The ultimate gain K_u.
    pub gain: f64,
    /// Seconds.
    pub period: f64,
}

/// Gains of the parallel form u = K_c e + K_i ∫e + K_d de/dt (the `pid` ACT's kc, ki, kd).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain K_c.
    pub kc: f64,
    /// 1/s.
    pub ki: f64,
    /// s.
    pub kd: f64,
}

impl PidGains {
    /// From the ideal form K_c (1 + 1/(T_i s) + T_d s); `ti` = ∞ for no integral action.
    pub fn from_ideal(kc: f64, ti: f64, td: f64) -> PidGains {
        PidGains { kc, ki: if ti.is_infinite() { 0.0 } else { kc / ti }, kd: kc * td }
    }
}

/// Which terms the controller has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Controller {
    /// Proportional only.
    P,
    /// Proportional and integral.
    Pi,
    /// Proportional, integral and derivative.
    Pid,
}

impl Controller {
    /// 0: P, 1: PI, 2: PID (the `autotune` ACT's `controller` parameter).
    pub fn from_code(code: f64) -> Result<Controller, String> {
        match code {
            0.0 => Ok(Controller::P),
            1.0 => Ok(Controller::Pi),
            2.0 => Ok(Controller::Pid),
            _ => Err(format!("controller must be 0 (P), 1 (PI) or 2 (PID), got {code}")),
        }
    }

    /// The controller's name, for reports.
    pub const fn name(self) -> &'static str {
        match self {
            Controller::P => "P",
            Controller::Pi => "PI",
            Controller::Pid => "PID",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
/// A published tuning rule.
pub enum Rule {
    /// Ziegler–Nichols (1942): closed loop from K_u, P_u; reaction curve from a FOPDT.
    ZieglerNichols,
    /// Cohen–Coon (1953), from a FOPDT.
    CohenCoon,
    /// Skogestad's SIMC (2003), from a FOPDT.
    Simc,
    /// Åström and Hägglund's AMIGO (2004), from a FOPDT.
    Amigo,
}

impl Rule {
    /// 0: Ziegler–Nichols, 1: Cohen–Coon, 2: SIMC, 3: AMIGO (the `autotune` ACT's `rule`).
    pub fn from_code(code: f64) -> Result<Rule, String> {
        match code {
            0.0 => Ok(Rule::ZieglerNichols),
            1.0 => Ok(Rule::CohenCoon),
            2.0 => Ok(Rule::Simc),
            3.0 => Ok(Rule::Amigo),
            _ => Err(format!("rule must be 0 (Ziegler-Nichols), 1 (Cohen-Coon), 2 (SIMC) or 3 (AMIGO), got {code}")),
        }
    }

    /// The rule's name, for reports.
    pub const fn name(self) -> &'static str {
        match self {
            Rule::ZieglerNichols => "Ziegler-Nichols",
            Rule::CohenCoon => "Cohen-Coon",
            Rule::Simc => "SIMC",
            Rule::Amigo => "AMIGO",
        }
    }
}

fn invalid(name: &'static str, value: f64, reason: &'static str) -> ControlError {
    ControlError::InvalidParameter { name, value, reason }
}

impl Fopdt {
    /// Check the model can be tuned for: finite non-zero gain, τ > 0, θ >= 0.
    pub fn check(&self) -> Result<(), ControlError> {
        if !(self.gain.is_finite() && self.gain != 0.0) {
            return Err(invalid("gain", self.gain, "must be finite and non-zero"));
        }
        if !(self.time_constant.is_finite() && self.time_constant > 0.0) {
            return Err(invalid("time_constant", self.time_constant, "must be finite and > 0"));
        }
        if !(self.dead_time.is_finite() && self.dead_time >= 0.0) {
            return Err(invalid("dead_time", self.dead_time, "must be finite and >= 0"));
        }
        Ok(())
    }

    /// The FOPDT with static gain `gain` through the ultimate point: |G(jω_u)| = 1/K_u and
    /// arg G(jω_u) = −π, ω_u = 2π/P_u, so τ = √((K K_u)² − 1)/ω_u and
    /// θ = (π − atan(ω_u τ))/ω_u. Needs |K| K_u > 1 (otherwise a first-order lag cannot reach
    /// the point); `hold` seconds of the dead time found (T_s/2 of a sampled loop) are removed.
    pub fn through_ultimate(gain: f64, ultimate: Ultimate, hold: f64) -> Result<Fopdt, ControlError> {
        let loop_gain = gain.abs() * ultimate.gain;
        if !(loop_gain.is_finite() && loop_gain > 1.0) {
            return Err(invalid("gain", gain, "|K| Ku must exceed 1 for a FOPDT through the ultimate point"));
        }
        let w = 2.0 * PI / ultimate.period;
        let tau = (loop_gain * loop_gain - 1.0).sqrt() / w;
        let theta = ((PI - (w * tau).atan()) / w - hold).max(0.0);
        let model = Fopdt { gain, time_constant: tau, dead_time: theta };
        model.check()?;
        Ok(model)
    }
}

/// Gains from the ultimate point. Only Ziegler–Nichols is an ultimate-point rule here; the
/// model-based rules need a FOPDT (see [`Fopdt::through_ultimate`]).
pub fn tune_ultimate(rule: Rule, controller: Controller, u: Ultimate) -> Result<PidGains, ControlError> {
    if !(u.gain.is_finite() && u.gain > 0.0) {
        return Err(invalid("ultimate gain", u.gain, "must be finite and > 0"));
    }
    if !(u.period.is_finite() && u.period > 0.0) {
        return Err(invalid("ultimate period", u.period, "must be finite and > 0"));
    }
    if rule != Rule::ZieglerNichols {
        return Err(invalid("rule", rule as u8 as f64, "only Ziegler-Nichols tunes from the ultimate point"));
    }
    let (ku, pu) = (u.gain, u.period);
    Ok(match controller {
        Controller::P => PidGains::from_ideal(0.5 * ku, f64::INFINITY, 0.0),
        Controller::Pi => PidGains::from_ideal(0.45 * ku, pu / 1.2, 0.0),
        Controller::Pid => PidGains::from_ideal(0.6 * ku, pu / 2.0, pu / 8.0),
    })
}

/// Gains from a FOPDT model for a controller sampled every `ts` seconds (0: continuous).
pub fn tune_fopdt(rule: Rule, controller: Controller, model: Fopdt, ts: f64) -> Result<PidGains, ControlError> {
    model.check()?;
    if !(ts.is_finite() && ts >= 0.0) {
        return Err(invalid("sample time", ts, "must be finite and >= 0"));
    }
    let (k, tau) = (model.gain, model.time_constant);
    let theta = model.dead_time + ts / 2.0;
    if theta <= 0.0 {
        return Err(invalid("dead_time", theta, "model-based rules need a dead time (or a sample time) > 0"));
    }
    let r = theta / tau;
    let reaction = tau / (k * theta);
    let gains = match (rule, controller) {
        (Rule::ZieglerNichols, Controller::P) => PidGains::from_ideal(reaction, f64::INFINITY, 0.0),
        (Rule::ZieglerNichols, Controller::Pi) => PidGains::from_ideal(0.9 * reaction, theta / 0.3, 0.0),
        (Rule::ZieglerNichols, Controller::Pid) => PidGains::from_ideal(1.2 * reaction, 2.0 * theta, 0.5 * theta),
        (Rule::CohenCoon, Controller::P) => PidGains::from_ideal(reaction * (1.0 + r / 3.0), f64::INFINITY, 0.0),
        (Rule::CohenCoon, Controller::Pi) => {
            PidGains::from_ideal(reaction * (0.9 + r / 12.0), theta * (30.0 + 3.0 * r) / (9.0 + 20.0 * r), 0.0)
        }
        (Rule::CohenCoon, Controller::Pid) => PidGains::from_ideal(
            reaction * (4.0 / 3.0 + r / 4.0),
            theta * (32.0 + 6.0 * r) / (13.0 + 8.0 * r),
            4.0 * theta / (11.0 + 2.0 * r),
        ),
        (Rule::Simc, Controller::P) => PidGains::from_ideal(tau / (k * 2.0 * theta), f64::INFINITY, 0.0),
        (Rule::Simc, Controller::Pi) => {
            let tau_c = theta;
            PidGains::from_ideal(tau / (k * (tau_c + theta)), tau.min(4.0 * (tau_c + theta)), 0.0)
        }
        (Rule::Simc, Controller::Pid) => {
            let tau_c = theta;
            let kc_series = (tau + theta / 3.0) / (k * (tau_c + theta));
            let tau_i = (tau + theta / 3.0).min(4.0 * (tau_c + theta));
            let tau_d = theta / 3.0;
            PidGains { kc: kc_series * (1.0 + tau_d / tau_i), ki: kc_series / tau_i, kd: kc_series * tau_d }
        }
        (Rule::Amigo, Controller::P) => {
            return Err(invalid("controller", 0.0, "AMIGO has rules for PI and PID only"));
        }
        (Rule::Amigo, Controller::Pi) => {
            let kc = 0.15 / k + (0.35 - theta * tau / (theta + tau).powi(2)) * tau / (k * theta);
            let ti = 0.35 * theta + 13.0 * theta * tau * tau / (tau * tau + 12.0 * theta * tau + 7.0 * theta * theta);
            PidGains::from_ideal(kc, ti, 0.0)
        }
        (Rule::Amigo, Controller::Pid) => {
            let kc = (0.2 + 0.45 * tau / theta) / k;
            let ti = theta * (0.4 * theta + 0.8 * tau) / (theta + 0.1 * tau);
            let td = 0.5 * theta * tau / (0.3 * theta + tau);
            PidGains::from_ideal(kc, ti, td)
        }
    };
    Ok(gains)
}

/// The ultimate gain from a relay experiment with hysteresis: the relay's describing function
/// N(a) = 4d/(πa²) (√(a² − ε²) − jε) puts the limit cycle where G(jω) = −1/N(a), i.e.
/// Re G = −π√(a² − ε²)/(4d), Im G = −πε/(4d); the gain that brings that point's real part to
/// −1 is K_u = 4d/(π√(a² − ε²)) (= 4d/(πa) without hysteresis).
///
/// `d` is the relay's amplitude: its output switches between u0 + d and u0 − d, so d is half the
/// peak-to-peak swing of the relay output, the *full* swing about the operating point (the
/// widely copied Arduino library used half of it and found K_u half as large). `a` is the
/// amplitude of the oscillation of the measurement (half its peak-to-peak, or its fundamental),
/// `eps` the hysteresis (the relay switches at y0 ± ε).
pub fn relay_ultimate_gain(d: f64, a: f64, eps: f64) -> Result<f64, ControlError> {
    if !(d.is_finite() && d > 0.0) {
        return Err(invalid("relay amplitude", d, "must be finite and > 0"));
    }
    if !(eps.is_finite() && eps >= 0.0) {
        return Err(invalid("hysteresis", eps, "must be finite and >= 0"));
    }
    if !(a.is_finite() && a > eps) {
        return Err(invalid("oscillation amplitude", a, "must exceed the hysteresis"));
    }
    Ok(4.0 * d / (PI * (a * a - eps * eps).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Thesis section 2.6: Cohen-Coon PID for 2.16 e^{-30s}/(48s + 1), continuous. Recomputed
    /// by hand: r = 0.625, K_c = 48/(2.16·30)·(4/3 + 0.15625) = 1.10340, T_i = 30·35.75/18 =
    /// 59.583 s, T_d = 120/12.25 = 9.7959 s; K_i = 0.018519 (printed 0.019), K_d = 10.8089
    /// (printed 10.810).
    #[test]
    fn cohen_coon_reproduces_the_thesis_example() {
        let model = Fopdt { gain: 2.16, time_constant: 48.0, dead_time: 30.0 };
        let g = tune_fopdt(Rule::CohenCoon, Controller::Pid, model, 0.0).unwrap();
        let kc = 48.0 / (2.16 * 30.0) * (4.0 / 3.0 + 0.625 / 4.0);
        let ti = 30.0 * 35.75 / 18.0;
        let td = 120.0 / 12.25;
        assert!((g.kc - kc).abs() < 1e-12 && (g.kc - 1.1034).abs() < 1e-4, "{g:?}");
        assert!((g.ki - kc / ti).abs() < 1e-12 && (g.ki - 0.019).abs() < 5e-4, "{g:?}");
        assert!((g.kd - kc * td).abs() < 1e-12 && (g.kd - 10.81).abs() < 2e-3, "{g:?}");
    }

    /// configs/fig2_1.toml's PID: thermocouple 2 (0.76, 70 s, 46 s) at T = 10 s, θ + T/2 = 51 s.
    #[test]
    fn cohen_coon_with_the_hold_gives_the_fig2_1_gains() {
        let model = Fopdt { gain: 0.76, time_constant: 70.0, dead_time: 46.0 };
        let g = tune_fopdt(Rule::CohenCoon, Controller::Pid, model, 10.0).unwrap();
        assert!((g.kc - 2.74).abs() < 5e-3 && (g.ki - 0.0278).abs() < 5e-5 && (g.kd - 44.8).abs() < 0.05, "{g:?}");
    }

    #[test]
    fn ziegler_nichols_ultimate_and_the_parallel_form() {
        let u = Ultimate { gain: 10.0, period: 40.0 };
        let pid = tune_ultimate(Rule::ZieglerNichols, Controller::Pid, u).unwrap();
        assert_eq!(pid, PidGains { kc: 6.0, ki: 6.0 / 20.0, kd: 6.0 * 5.0 });
        let pi = tune_ultimate(Rule::ZieglerNichols, Controller::Pi, u).unwrap();
        assert!((pi.kc - 4.5).abs() < 1e-12 && (pi.ki - 4.5 * 1.2 / 40.0).abs() < 1e-12 && pi.kd == 0.0);
        assert!(tune_ultimate(Rule::Simc, Controller::Pi, u).is_err());
    }

    /// SIMC PI for K = 1, τ = 10, θ = 1: K_c = 10/2 = 5, T_i = min(10, 8) = 8 (Skogestad 2003,
    /// his example E1 in the same form). Improved SIMC PID in series form with τ_D = 1/3.
    #[test]
    fn simc_pi_and_improved_pid() {
        let m = Fopdt { gain: 1.0, time_constant: 10.0, dead_time: 1.0 };
        let pi = tune_fopdt(Rule::Simc, Controller::Pi, m, 0.0).unwrap();
        assert!((pi.kc - 5.0).abs() < 1e-12 && (pi.ki - 5.0 / 8.0).abs() < 1e-12);
        let pid = tune_fopdt(Rule::Simc, Controller::Pid, m, 0.0).unwrap();
        let kc = (10.0 + 1.0 / 3.0) / 2.0;
        let (ti, td) = (8.0, 1.0 / 3.0);
        // Series → parallel: expand K(1 + 1/(ti s))(1 + td s) = K(1 + td/ti) + K/(ti s) + K td s.
        assert!((pid.kc - kc * (1.0 + td / ti)).abs() < 1e-12);
        assert!((pid.ki - kc / ti).abs() < 1e-12 && (pid.kd - kc * td).abs() < 1e-12);
    }

    /// AMIGO for K = 1, τ = 1, θ = 1 (Åström and Hägglund's normalised form), by hand.
    #[test]
    fn amigo_pi_and_pid() {
        let m = Fopdt { gain: 1.0, time_constant: 1.0, dead_time: 1.0 };
        let pi = tune_fopdt(Rule::Amigo, Controller::Pi, m, 0.0).unwrap();
        let kc = 0.15 + (0.35 - 0.25) * 1.0;
        let ti = 0.35 + 13.0 / 20.0;
        assert!((pi.kc - kc).abs() < 1e-12 && (pi.ki - kc / ti).abs() < 1e-12, "{pi:?}");
        let pid = tune_fopdt(Rule::Amigo, Controller::Pid, m, 0.0).unwrap();
        let (kc, ti, td) = (0.65, 1.2 / 1.1, 0.5 / 1.3);
        assert!((pid.kc - kc).abs() < 1e-12 && (pid.ki - kc / ti).abs() < 1e-12 && (pid.kd - kc * td).abs() < 1e-12);
        assert!(tune_fopdt(Rule::Amigo, Controller::P, m, 0.0).is_err());
    }

    /// The FOPDT through the ultimate point has that point: |G(jω_u)| = 1/K_u, arg = −π.
    #[test]
    fn a_fopdt_through_the_ultimate_point_has_it() {
        let u = Ultimate { gain: 4.0, period: 30.0 };
        let m = Fopdt::through_ultimate(0.8, u, 0.0).unwrap();
        let w = 2.0 * PI / u.period;
        let mag = m.gain / (1.0 + (w * m.time_constant).powi(2)).sqrt();
        let phase = -(w * m.time_constant).atan() - w * m.dead_time;
        assert!((mag - 0.25).abs() < 1e-12 && (phase + PI).abs() < 1e-12, "{m:?}");
        assert!(Fopdt::through_ultimate(0.2, u, 0.0).is_err(), "K Ku = 0.8 < 1");
    }

    #[test]
    fn relay_gain_uses_the_full_swing_and_the_hysteresis() {
        // d = 5 (the relay goes u0 ± 5), a = 2: 4·5/(2π) = 3.183; half the swing would give half.
        assert!((relay_ultimate_gain(5.0, 2.0, 0.0).unwrap() - 10.0 / PI).abs() < 1e-12);
        let with = relay_ultimate_gain(5.0, 2.0, 0.5).unwrap();
        assert!((with - 20.0 / (PI * (4.0f64 - 0.25).sqrt())).abs() < 1e-12);
        assert!(relay_ultimate_gain(5.0, 0.4, 0.5).is_err());
        assert!(relay_ultimate_gain(0.0, 2.0, 0.0).is_err());
    }

    #[test]
    fn bad_models_are_refused_with_the_reason() {
        for m in [
            Fopdt { gain: 0.0, time_constant: 1.0, dead_time: 1.0 },
            Fopdt { gain: 1.0, time_constant: -1.0, dead_time: 1.0 },
            Fopdt { gain: 1.0, time_constant: 1.0, dead_time: f64::NAN },
        ] {
            assert!(tune_fopdt(Rule::CohenCoon, Controller::Pi, m, 1.0).is_err(), "{m:?}");
        }
        let no_delay = Fopdt { gain: 1.0, time_constant: 1.0, dead_time: 0.0 };
        assert!(tune_fopdt(Rule::CohenCoon, Controller::Pi, no_delay, 0.0).is_err());
        assert!(tune_fopdt(Rule::CohenCoon, Controller::Pi, no_delay, 1.0).is_ok(), "the hold gives θ = T/2");
    }
}
