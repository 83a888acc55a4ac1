//! `probe`: a plugin for the test suite. It has a vector input and output of a length set by a
//! parameter, reports the mode it is stepped in, and fails on demand (an error, a panic, or a
//! NaN output) at a chosen tick, so the host's fault handling can be tested through the ABI.

use multicon_sdk::{Act, Log, Mode, Params, PluginInfo, PortSpec, Role, Shape, StepContext, port, table_index};

const PORTS: &[PortSpec] = &[
    PortSpec::input("x", Shape::vector(0)).describe("input of length n"),
    PortSpec::output("y", Shape::vector(0)).describe("gain * x"),
    PortSpec::output("steps", Shape::scalar()).describe("steps taken"),
    PortSpec::output("auto", Shape::flag()).describe("1 when stepped in auto"),
    PortSpec::parameter("n", Shape::scalar()).default(&[2.0]).fixed().describe("vector length"),
    PortSpec::parameter("gain", Shape::scalar()).default(&[1.0]),
    PortSpec::parameter("fault", Shape::scalar()).default(&[0.0]).describe("0 none, 1 error, 2 panic, 3 NaN output"),
    PortSpec::parameter("fault_at", Shape::scalar()).default(&[1e9]).describe("tick of the fault"),
    PortSpec::parameter("work_ms", Shape::scalar())
        .unit("ms")
        .default(&[0.0])
        .describe("time each step takes (sleeps), to provoke overruns"),
];

const IN_X: usize = port(PORTS, Role::Input, "x");
const OUT_Y: usize = port(PORTS, Role::Output, "y");
const OUT_STEPS: usize = port(PORTS, Role::Output, "steps");
const OUT_AUTO: usize = port(PORTS, Role::Output, "auto");

/// Port-table indices, for `port_shape` and `set_param`.
const PORT_X: usize = table_index(PORTS, Role::Input, "x");
const PORT_Y: usize = table_index(PORTS, Role::Output, "y");
const PORT_GAIN: usize = port(PORTS, Role::Parameter, "gain");

/// What `fault` asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    Error,
    Panic,
    NotANumber,
}

pub struct Probe {
    n: usize,
    gain: f64,
    fault: Fault,
    fault_at: u64,
    work: std::time::Duration,
    steps: u64,
    /// Mode changes seen through set_mode, kept in the state.
    mode_changes: u64,
}

impl Act for Probe {
    const INFO: PluginInfo = PluginInfo {
        name: "probe",
        version: env!("CARGO_PKG_VERSION"),
        description: "Test plugin: y = gain x on vectors, faults on demand",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, log: &Log<'_>) -> Result<Self, String> {
        let n = params.count("n")?;
        if n == 0 {
            return Err("n must be at least 1".into());
        }
        let fault = match params.count("fault")? {
            0 => Fault::None,
            1 => Fault::Error,
            2 => Fault::Panic,
            3 => Fault::NotANumber,
            other => return Err(format!("fault must be 0..=3, got {other}")),
        };
        log.info(&format!("probe with n = {n}"));
        Ok(Probe {
            n,
            gain: params.scalar("gain")?,
            fault,
            fault_at: params.whole("fault_at")?,
            work: std::time::Duration::try_from_secs_f64(params.scalar("work_ms")? / 1e3)
                .map_err(|e| format!("work_ms: {e}"))?,
            steps: 0,
            mode_changes: 0,
        })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        matches!(port, PORT_X | PORT_Y).then_some(Shape::vector(self.n as u32))
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let failing = ctx.tick >= self.fault_at;
        match self.fault {
            Fault::Error if failing => return Err(format!("probe error at tick {}", ctx.tick)),
            Fault::Panic if failing => panic!("probe panic at tick {}", ctx.tick),
            _ => {}
        }
        if !self.work.is_zero() {
            std::thread::sleep(self.work);
        }
        let x = ctx.input(IN_X).as_slice().to_vec();
        let nan = self.fault == Fault::NotANumber && failing;
        for (y, x) in ctx.output(OUT_Y).iter_mut().zip(x) {
            *y = if nan { f64::NAN } else { self.gain * x };
        }
        self.steps += 1;
        ctx.set(OUT_STEPS, self.steps as f64);
        ctx.set(OUT_AUTO, if ctx.mode == Mode::Auto { 1.0 } else { 0.0 });
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: multicon_sdk::ValueRef<'_>) -> Result<(), String> {
        match port {
            PORT_GAIN if value.scalar().is_finite() => {
                self.gain = value.scalar();
                Ok(())
            }
            PORT_GAIN => Err("gain must be finite".into()),
            _ => Err(Self::INFO.not_changeable(port)),
        }
    }

    fn set_mode(&mut self, _mode: Mode, _ctx: &mut StepContext<'_>) -> Result<(), String> {
        self.mode_changes += 1;
        Ok(())
    }

    fn save_state(&self) -> Vec<u8> {
        [self.steps, self.mode_changes].iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        if bytes.len() != 16 {
            return Err(format!("probe state is 16 bytes, got {}", bytes.len()));
        }
        self.steps = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
        self.mode_changes = u64::from_le_bytes(bytes[8..].try_into().expect("8 bytes"));
        Ok(())
    }
}

multicon_sdk::export_act!(Probe);
