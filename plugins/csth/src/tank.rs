//! The well-mixed tank: an energy balance, solved exactly over intervals of constant inputs.
//!
//! With constant level (volume V), inlet flow F at T_in, and steam heat Q, per unit ρc:
//!
//! ```text
//! V dT/dt = F (T_in − T) + q(u),    q(u) = k_q · max(u − u_crack, 0)    [cm³·°C/s]
//! ```
//!
//! Linearised at the operating point (u0, F0, T0) the steam-to-temperature path is first order
//! with gain k_q/F0 and time constant V/F0, so Table 5.1's gain K and time constant τ give
//! `k_q = K·F0` and `V = τ·F0` (τ = 70 s and F0 = 50 cm³/s: 3.5 L, 140 cm² at the 25 cm level).
//! The steam characteristic passes through the operating point, q(u0) = F0 (T0 − T_in), which
//! puts the valve's cracking point at `u_crack = u0 − (T0 − T_in)/K` (10.5 % for the thesis'
//! numbers): below it no steam flows, so a closed valve cools the tank to T_in rather than below.
//! The inlet flow enters the same balance, giving the disturbance path for free: gain
//! ∂T/∂F = −(T0 − T_in)/F0 = −0.6 °C per cm³/s, the same time constant, and the same dead time.
//!
//! For constant u and F the balance is linear in T, so over an interval h
//! `T(h) = T_ss + (T(0) − T_ss)·e^{−F h/V}` with `T_ss = T_in + q(u)/F`, exactly.

#[derive(Debug, Clone)]
pub struct Tank {
    /// V, cm³.
    volume: f64,
    /// k_q, cm³·°C/(s·%).
    heat_per_percent: f64,
    /// u_crack, %.
    crack: f64,
    /// T_in, °C.
    pub inlet_temperature: f64,
}

/// Where the tank is identified: Table 5.1's gain and time constant at the nominal point.
#[derive(Debug, Clone, Copy)]
pub struct OperatingPoint {
    /// °C/%.
    pub gain: f64,
    /// s.
    pub time_constant: f64,
    /// %.
    pub valve: f64,
    /// cm³/s.
    pub flow: f64,
    /// °C.
    pub temperature: f64,
    /// °C.
    pub inlet_temperature: f64,
}

impl Tank {
    pub fn identified(op: &OperatingPoint) -> Result<Tank, String> {
        let positive = [("gain", op.gain), ("time_constant", op.time_constant), ("nominal_flow", op.flow)];
        if let Some((name, v)) = positive.iter().find(|(_, v)| v.is_nan() || *v <= 0.0) {
            return Err(format!("{name} must be > 0, got {v}"));
        }
        if op.temperature <= op.inlet_temperature {
            return Err(format!(
                "the operating temperature ({} °C) must be above the inlet temperature ({} °C): steam only heats",
                op.temperature, op.inlet_temperature
            ));
        }
        Ok(Tank {
            volume: op.time_constant * op.flow,
            heat_per_percent: op.gain * op.flow,
            crack: op.valve - (op.temperature - op.inlet_temperature) / op.gain,
            inlet_temperature: op.inlet_temperature,
        })
    }

    /// Steam heat per unit ρc, cm³·°C/s.
    fn heat(&self, valve: f64) -> f64 {
        self.heat_per_percent * (valve - self.crack).max(0.0)
    }

    /// The temperature `h` seconds after `temperature`, with `valve`, `flow` and the current
    /// inlet temperature held.
    pub fn evolve(&self, temperature: f64, valve: f64, flow: f64, h: f64) -> f64 {
        self.evolve_with_inlet(temperature, valve, flow, self.inlet_temperature, h)
    }

    /// As [`Tank::evolve`], with the inlet water at `inlet` °C (a past interval's).
    pub fn evolve_with_inlet(&self, temperature: f64, valve: f64, flow: f64, inlet: f64, h: f64) -> f64 {
        let x = flow * h / self.volume;
        // (1 − e^{−x})/x, written to stay exact as the flow goes to zero.
        let fraction = if x > 0.0 { -(-x).exp_m1() / x } else { 1.0 };
        let rate = (flow * (inlet - temperature) + self.heat(valve)) / self.volume;
        temperature + rate * h * fraction
    }

    /// The temperature the tank settles at with `valve` and `flow` held (flow > 0).
    pub fn steady_state(&self, valve: f64, flow: f64) -> f64 {
        self.inlet_temperature + self.heat(valve) / flow
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_tank() -> Tank {
        Tank::identified(&OperatingPoint {
            gain: 0.76,
            time_constant: 70.0,
            valve: 50.0,
            flow: 50.0,
            temperature: 35.0,
            inlet_temperature: 5.0,
        })
        .unwrap()
    }

    #[test]
    fn identified_tank_reproduces_the_operating_point_and_table_5_1() {
        let tank = thesis_tank();
        assert!((tank.volume - 3500.0).abs() < 1e-9);
        assert!((tank.crack - (50.0 - 30.0 / 0.76)).abs() < 1e-12);
        assert!((tank.steady_state(50.0, 50.0) - 35.0).abs() < 1e-12);
        // Gain 0.76 degC/% and time constant 70 s about the operating point.
        assert!((tank.steady_state(51.0, 50.0) - 35.76).abs() < 1e-12);
        let after_tau = tank.evolve(35.0, 51.0, 50.0, 70.0);
        assert!((after_tau - (35.0 + 0.76 * (1.0 - (-1.0f64).exp()))).abs() < 1e-12);
        // Disturbance gain -(T0 - T_in)/F0 = -0.6 degC per cm³/s (linear part), exact steady state.
        assert!((tank.steady_state(50.0, 60.0) - (5.0 + 1500.0 / 60.0)).abs() < 1e-12);
    }

    #[test]
    fn closed_valve_cools_to_the_inlet_temperature_and_zero_flow_heats_linearly() {
        let tank = thesis_tank();
        assert_eq!(tank.steady_state(0.0, 50.0), 5.0);
        // No flow: V dT/dt = q(u), a ramp of q/V.
        let q = 0.76 * 50.0 * (50.0 - tank.crack);
        assert!((tank.evolve(35.0, 50.0, 0.0, 10.0) - (35.0 + q * 10.0 / 3500.0)).abs() < 1e-12);
        // Continuous in the flow near zero.
        assert!((tank.evolve(35.0, 50.0, 1e-12, 10.0) - tank.evolve(35.0, 50.0, 0.0, 10.0)).abs() < 1e-9);
    }

    #[test]
    fn splitting_an_interval_changes_nothing() {
        let tank = thesis_tank();
        let whole = tank.evolve(20.0, 80.0, 45.0, 8.0);
        let halves = tank.evolve(tank.evolve(20.0, 80.0, 45.0, 3.0), 80.0, 45.0, 5.0);
        assert!((whole - halves).abs() < 1e-12);
    }
}
