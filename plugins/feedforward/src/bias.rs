//! The feedforward term and the bias that keeps the output continuous when it is switched,
//! retuned, or the loop returns to auto.

/// What the feedforward term depends on, apart from v.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    pub kff: f64,
    pub v_nominal: f64,
    pub enabled: bool,
}

impl Settings {
    /// Kff (v - V̄) when enabled, else 0.
    pub fn term(&self, v: f64) -> f64 {
        if self.enabled { self.kff * (v - self.v_nominal) } else { 0.0 }
    }
}

/// u = u_fb + term(v) + bias. A change of settings adds to the bias what the change would have
/// stepped the output by (term with the old settings minus term with the new, at the same v);
/// the bias then fades as exp(-t/fade_time). `fade_time` = ∞ keeps it (velocity-form
/// switching: only changes of v after the switch are fed forward); 0 means no bias at all.
#[derive(Debug, Clone)]
pub struct Feedforward {
    pub settings: Settings,
    /// The settings of the last output.
    applied: Settings,
    pub bias: f64,
    pub fade_time: f64,
}

pub fn check_fade_time(fade_time: f64) -> Result<(), String> {
    if fade_time >= 0.0 { Ok(()) } else { Err(format!("fade_time must be >= 0 (or infinite), got {fade_time}")) }
}

impl Feedforward {
    pub fn new(settings: Settings, fade_time: f64) -> Feedforward {
        Feedforward { settings, applied: settings, bias: 0.0, fade_time }
    }

    fn bumpless(&self) -> bool {
        self.fade_time > 0.0
    }

    /// This sample's output; fades the bias for the next one (sample time `ts`, s).
    pub fn output(&mut self, u_fb: f64, v: f64, ts: f64) -> f64 {
        let term = self.settings.term(v);
        if self.bumpless() {
            self.bias += self.applied.term(v) - term;
        } else {
            self.bias = 0.0;
        }
        self.applied = self.settings;
        let u = u_fb + term + self.bias;
        // exp(-ts/∞) = 1: an infinite fade time keeps the bias exactly.
        self.bias *= (-ts / self.fade_time).exp();
        u
    }

    /// Take over from an output whose current value is `u_now` (the operator's, back from
    /// manual): the bias makes up the difference.
    pub fn align(&mut self, u_now: f64, u_fb: f64, v: f64) {
        self.applied = self.settings;
        self.bias = if self.bumpless() { u_now - (u_fb + self.settings.term(v)) } else { 0.0 };
    }
}
