//! The velocity-form PID law: one increment Δu(t) per sample, from the setpoint, the measurement
//! and the previous sample's memories. No limits, no modes: those belong to the ACT.
//!
//! The law is written on signals, not on past errors: the memories are the previous setpoint and
//! measurement and the previous (filtered) derivatives of e and of y. Every structure can be
//! formed from them, so a structure, gain or filter change takes effect on the next increment
//! without a kick (the gains multiply increments only).

/// Where the setpoint enters the controller (thesis section 2.4, Appendix 2A `SPmod`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Structure {
    /// P, I and D act on e = sp - y (eq. 2.4.2).
    SetpointOnPid,
    /// P and I on e, D on -y: no derivative kick (eq. 2.4.3).
    SetpointOnPi,
    /// I on e, P and D on -y: no proportional or derivative kick (eq. 2.4.4).
    SetpointOnI,
}

impl Structure {
    pub fn from_code(code: f64) -> Result<Structure, String> {
        match code {
            0.0 => Ok(Structure::SetpointOnPid),
            1.0 => Ok(Structure::SetpointOnPi),
            2.0 => Ok(Structure::SetpointOnI),
            _ => Err(format!("structure must be 0 (setpoint on PID), 1 (on PI) or 2 (on I only), got {code}")),
        }
    }
}

/// Parallel-form gains of eq. 2.4.1, plus the derivative filter's time constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub kc: f64,
    /// 1/s.
    pub ki: f64,
    /// s.
    pub kd: f64,
    /// Time constant T_f (s) of the derivative filter K_d s/(T_f s + 1); 0 is the thesis's
    /// unfiltered backward difference.
    pub deriv_tau: f64,
}

impl Gains {
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [("kc", self.kc), ("ki", self.ki), ("kd", self.kd)] {
            if !v.is_finite() {
                return Err(format!("{name} must be finite, got {v}"));
            }
        }
        if !(self.deriv_tau.is_finite() && self.deriv_tau >= 0.0) {
            return Err(format!("deriv_tau must be finite and >= 0, got {}", self.deriv_tau));
        }
        Ok(())
    }
}

/// What the law remembers of the previous sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Memory {
    pub sp: f64,
    pub y: f64,
    /// Filtered derivative of e at the previous sample (1/s times the units of e).
    pub de: f64,
    /// Filtered derivative of y at the previous sample.
    pub dy: f64,
}

/// Backward-difference derivative through the first-order filter 1/(T_f s + 1):
/// s(t) = β s(t-1) + (x(t) - x(t-1))/(T_f + T_s), β = T_f/(T_f + T_s). With T_f = 0 this is
/// exactly (x(t) - x(t-1))/T_s.
fn filtered_derivative(previous: f64, x: f64, x_previous: f64, ts: f64, tau: f64) -> f64 {
    (tau * previous + (x - x_previous)) / (tau + ts)
}

#[derive(Debug, Clone)]
pub struct VelocityPid {
    pub gains: Gains,
    pub structure: Structure,
    /// `None`: the next sample starts the controller at rest (its memories are that sample).
    pub memory: Option<Memory>,
}

impl VelocityPid {
    pub fn new(gains: Gains, structure: Structure) -> VelocityPid {
        VelocityPid { gains, structure, memory: None }
    }

    /// Forget the past: the next sample is taken as a steady state, so its increment holds no
    /// proportional or derivative part (used at start and after a gap in the samples).
    pub fn restart(&mut self) {
        self.memory = None;
    }

    /// Δu(t) for this sample (sample time `ts`, s), and remember the sample.
    ///
    /// Δu = K_c Δp + K_i T_s e(t) + K_d Δs, where p is e (setpoint on PID or PI) or -y (on I),
    /// and s is the filtered derivative of e (on PID) or of -y (on PI or I).
    pub fn increment(&mut self, sp: f64, y: f64, ts: f64) -> f64 {
        let m = self.memory.unwrap_or(Memory { sp, y, de: 0.0, dy: 0.0 });
        let Gains { kc, ki, kd, deriv_tau } = self.gains;
        let (e, e_prev) = (sp - y, m.sp - m.y);
        let de = filtered_derivative(m.de, e, e_prev, ts, deriv_tau);
        let dy = filtered_derivative(m.dy, y, m.y, ts, deriv_tau);
        let proportional = match self.structure {
            Structure::SetpointOnPid | Structure::SetpointOnPi => e - e_prev,
            Structure::SetpointOnI => -(y - m.y),
        };
        let derivative = match self.structure {
            Structure::SetpointOnPid => de - m.de,
            Structure::SetpointOnPi | Structure::SetpointOnI => -(dy - m.dy),
        };
        self.memory = Some(Memory { sp, y, de, dy });
        kc * proportional + ki * ts * e + kd * derivative
    }
}

/// C(z^-1) = K_c + K_i T_s/(1 - z^-1) + K_d/(T_f + T_s) · (1 - z^-1)/(1 - β z^-1), from e to u,
/// over the common denominator (1 - z^-1)(1 - β z^-1), laid out as a transfer-function value
/// (num[3] ++ den[3] ++ [ts]). With T_f = 0 (β = 0) the numerator is the corrected eq. 2.4.2:
/// [K_c + K_i T_s + K_d/T_s, -(K_c + 2 K_d/T_s), K_d/T_s], and den = [1, -1, 0].
pub fn controller_tf(gains: &Gains, ts: f64) -> [f64; 7] {
    let Gains { kc, ki, kd, deriv_tau } = *gains;
    let beta = deriv_tau / (deriv_tau + ts);
    let kd_eff = kd / (deriv_tau + ts);
    let ki_ts = ki * ts;
    [
        kc + ki_ts + kd_eff,
        -kc * (1.0 + beta) - ki_ts * beta - 2.0 * kd_eff,
        kc * beta + kd_eff,
        1.0,
        -(1.0 + beta),
        beta,
        ts,
    ]
}
