//! Model constants typed into the shipped configs agree with the models the plants compute, so a
//! number copied by hand cannot drift from the plant it describes (thermocouple 1's model at
//! 8 s was written a = 0.8919921, b = 0.0820860 in three configs; e^{-8/70} = 0.8920031 and
//! 0.76 (1 - a) = 0.0820777).
//!
//! Which constants are model values needs no marking: a discrete model in a config (the `num`
//! and `den` of a `tf`, `smith` or `filter` instance) that lies within 2 % of a plant's model is
//! that model typed by hand, and then every digit written must be right. The plants' models are
//! what their own `model` outputs give, through the ABI: the `csth`'s thermocouples 1-3 (with
//! the heater's defaults and with the parameters of every `csth` instance in the configs) at
//! every loop period of the shipped configs (a config may sample faster than its model, as
//! `serial_csth.toml` does against the emulator at 10 times the thesis' pace), and every `ctf`
//! instance at its loop's period.

use multicon::engine::Engine;
use multicon::wiring::System;
use multicon_sdk::{Kind, Role};
use multicon_tests::{build, workspace_root};
use std::collections::BTreeSet;

/// A discrete model as coefficient lists, leading and trailing zeros of the numerator removed
/// (delays and padding are conventions of each plugin, not constants).
#[derive(Debug, Clone, PartialEq)]
struct Model {
    num: Vec<f64>,
    den: Vec<f64>,
    /// Where it comes from, for messages.
    source: String,
}

impl Model {
    fn new(num: &[f64], den: &[f64], source: String) -> Model {
        let first = num.iter().position(|&c| c != 0.0).unwrap_or(num.len());
        let last = num.iter().rposition(|&c| c != 0.0).map_or(first, |i| i + 1);
        Model { num: num[first..last].to_vec(), den: den.to_vec(), source }
    }

    /// A transfer-function value as a `model` output holds it: num, den, sample time.
    fn from_value(data: &[f64], n_num: usize, n_den: usize, source: String) -> Model {
        Model::new(&data[..n_num], &data[n_num..n_num + n_den], source)
    }

    fn coefficients(&self) -> impl Iterator<Item = &f64> {
        self.num.iter().chain(&self.den)
    }

    /// Largest difference of a coefficient from `other`'s, relative to `other`'s; `None` when
    /// the two are not of one structure.
    fn distance(&self, other: &Model) -> Option<f64> {
        if self.num.len() != other.num.len() || self.den.len() != other.den.len() {
            return None;
        }
        let relative = |(a, b): (&f64, &f64)| (a - b).abs() / b.abs().max(1e-300);
        Some(self.coefficients().zip(other.coefficients()).map(relative).fold(0.0, f64::max))
    }
}

/// Within this distance (every coefficient within 2 % of a plant's) a typed model is that
/// model typed by hand. Coefficients written to fewer digits are within it when correctly
/// rounded to 2 or more significant digits; the thermocouples' models differ from one another
/// by more (their gains by 1.3 % and more, their dead times' fractions by whole seconds), and
/// controllers' and filters' by far more (a PI's den is 1 - z^-1).
const SAME_MODEL: f64 = 0.02;

/// The shipped configs: name and text.
fn shipped() -> Vec<(String, String)> {
    let mut configs: Vec<(String, String)> = std::fs::read_dir(workspace_root().join("configs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&p).unwrap()))
        .collect();
    configs.sort();
    configs
}

fn built(name: &str, text: &str) -> System {
    let dir = tempfile::tempdir().unwrap();
    build(text, dir.path()).unwrap_or_else(|e| panic!("{name} does not build:\n{e}"))
}

/// Build and tick once every loop of `text`; the `model` outputs of its instances of `plugin`.
fn plant_models(name: &str, text: &str, plugin: &str) -> Vec<(Model, f64)> {
    let system = built(name, text);
    let mut outputs = Vec::new();
    for l in &system.loops {
        for t in &l.tasks {
            let lib = &t.instance.library();
            if lib.name != plugin {
                continue;
            }
            let mut out_ports = lib.ports.iter().filter(|p| p.role == Role::Output);
            let k = out_ports.position(|p| p.name == "model").expect("a plant has a model output");
            outputs.push((t.instance.name().to_string(), l.name.clone(), t.outputs[k]));
        }
    }
    let periods: Vec<(String, f64)> = system.loops.iter().map(|l| (l.name.clone(), l.period.as_secs_f64())).collect();
    let mut engine = Engine::new(system, None).unwrap();
    for _ in 0..periods.len() {
        engine.step_next();
    }
    outputs
        .iter()
        .map(|(instance, loop_name, var)| {
            let period = periods.iter().find(|(n, _)| n == loop_name).unwrap().1;
            let v = engine.pool.get(*var);
            assert_eq!(v.shape.kind, Kind::TransferFunction, "{instance}.model");
            let (n_num, n_den) = (v.shape.dim0 as usize, v.shape.dim1 as usize);
            (Model::from_value(engine.pool.data(*var), n_num, n_den, format!("{name}: {instance}.model")), period)
        })
        .collect()
}

/// Thermocouple `k`'s model from a csth created with `params` (an inline TOML table), at `period`.
fn thermocouple_model(params: &str, k: u32, period: f64) -> Model {
    let text = format!(
        "[[instance]]\nname = \"tc\"\nplugin = \"signal\"\nparams = {{ initial = {k} }}\nalias = {{ y = \"tc\" }}\n\
         [[instance]]\nname = \"heater\"\nplugin = \"csth\"\nparams = {params}\nalias = {{ thermocouple = \"tc\" }}\n\
         [[loop]]\nname = \"m\"\nperiod = {period}\ntasks = [\"tc\", \"heater\"]\n"
    );
    let (mut m, _) = plant_models("csth", &text, "csth").remove(0);
    let with = if params == "{}" { String::new() } else { format!(" {params}") };
    m.source = format!("csth{with}: thermocouple {k} at {period} s");
    m
}

/// The literals of a TOML array as written, e.g. `[0.0, 0.0820777]` -> ["0.0", "0.0820777"].
fn literals(array: &str) -> Vec<String> {
    let inner = array.trim().trim_start_matches('[').trim_end_matches(']');
    inner.split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect()
}

/// Half a unit of a literal's last written digit: how far the true value may be from it when
/// every digit written is right (0.0820777 -> 5e-8; 2e-3 -> 5e-4; 1 -> 0.5).
fn half_last_digit(literal: &str) -> f64 {
    let (mantissa, exponent) = match literal.split_once(['e', 'E']) {
        Some((m, e)) => (m, e.parse::<i32>().expect("an exponent")),
        None => (literal, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, f)| f.len()) as i32;
    0.5 * 10f64.powi(exponent - decimals)
}

/// A typed model in a config: the instance, its loop's period, its coefficients and their
/// literals (num then den).
struct Typed {
    config: String,
    instance: String,
    period: f64,
    model: Model,
    literals: Vec<String>,
}

fn typed_models(name: &str, text: &str) -> Vec<Typed> {
    let source = multicon::diag::Source::new(name, text);
    let config = multicon::config::parse(&source).unwrap();
    let system = built(name, text);
    let mut found = Vec::new();
    for section in &config.instances {
        if !["tf", "smith", "filter"].contains(&section.plugin.get_ref().as_str()) {
            continue;
        }
        let param = |key: &str| section.params.iter().find(|(k, _)| k.get_ref() == key).map(|(_, v)| v);
        let (Some(num), Some(den)) = (param("num"), param("den")) else { continue };
        let instance = section.name.get_ref().clone();
        let Some(l) = system.loops.iter().find(|l| l.tasks.iter().any(|t| t.instance.name() == instance)) else {
            continue;
        };
        // The numbers as the host reads them.
        let numbers = |v| multicon::values::value_of_own_shape(v).expect("numbers").1;
        let (num_v, den_v) = (numbers(num.get_ref()), numbers(den.get_ref()));
        let mut written = literals(&text[num.span()]);
        written.extend(literals(&text[den.span()]));
        assert_eq!(written.len(), num_v.len() + den_v.len(), "{name}: {instance}'s literals");
        // The stripped model's literals: drop those of the numerator's leading and trailing zeros.
        let model = Model::new(&num_v, &den_v, format!("{name}: {instance}"));
        let first = num_v.iter().position(|&c| c != 0.0).unwrap_or(0);
        let kept: Vec<String> =
            written[first..first + model.num.len()].iter().chain(&written[num_v.len()..]).cloned().collect();
        found.push(Typed { config: name.into(), instance, period: l.period.as_secs_f64(), model, literals: kept });
    }
    found
}

#[test]
fn every_model_constant_in_a_shipped_config_is_the_plants_to_the_digits_written() {
    let configs = shipped();
    // The plants' models.
    let mut csth_params: BTreeSet<String> = BTreeSet::from(["{}".to_string()]);
    let mut periods: BTreeSet<u64> = BTreeSet::new();
    let mut references: Vec<(Model, f64)> = Vec::new();
    for (name, text) in &configs {
        let config = multicon::config::parse(&multicon::diag::Source::new(name.as_str(), text.as_str())).unwrap();
        for section in config.instances.iter().filter(|s| s.plugin.get_ref() == "csth") {
            let params: Vec<String> =
                section.params.iter().map(|(k, v)| format!("{} = {}", k.get_ref(), v.get_ref())).collect();
            csth_params.insert(if params.is_empty() { "{}".into() } else { format!("{{ {} }}", params.join(", ")) });
        }
        for l in built(name, text).loops {
            periods.insert(l.period.as_nanos() as u64);
        }
        references.extend(plant_models(name, text, "ctf"));
    }
    for params in &csth_params {
        for &period in &periods {
            let period = period as f64 / 1e9;
            for k in 1..=3 {
                references.push((thermocouple_model(params, k, period), period));
            }
        }
    }

    let mut checked = Vec::new();
    for (name, text) in &configs {
        for typed in typed_models(name, text) {
            let nearest = references
                .iter()
                .filter_map(|(m, _)| typed.model.distance(m).map(|d| (d, m)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let Some((distance, plant)) = nearest.filter(|(d, _)| *d <= SAME_MODEL) else { continue };
            assert_eq!(typed.model.den[0], 1.0, "{}: {}: a model constant's den[0] is 1", typed.config, typed.instance);
            for ((written, value), computed) in
                typed.literals.iter().zip(typed.model.coefficients()).zip(plant.coefficients())
            {
                let allowed = half_last_digit(written) * (1.0 + 1e-9);
                assert!(
                    (value - computed).abs() <= allowed,
                    "{}: {} (period {} s) types {written} where {} computes {computed:.10} ({:.3} % from it: \
                     the model typed by hand, so every digit written must be right, to ±{allowed:.1e})",
                    typed.config,
                    typed.instance,
                    typed.period,
                    plant.source,
                    distance * 100.0
                );
            }
            checked.push(format!("{}: {}", typed.config, typed.instance));
        }
    }
    // The test is for these: the thermocouple-1 models of the Smith and serial configs.
    for expected in ["fig2_8.toml: smith", "serial_csth.toml: smith"] {
        assert!(checked.iter().any(|c| c == expected), "{expected} was not recognised as a model: {checked:?}");
    }
    println!("model constants checked: {checked:?}");
}

#[test]
fn a_typed_digit_is_half_a_unit_of_its_place() {
    assert_eq!(literals(" [0.0, 0.0820777] "), ["0.0", "0.0820777"]);
    assert!((half_last_digit("0.0820777") - 5e-8).abs() < 1e-20);
    assert!((half_last_digit("2e-3") - 5e-4).abs() < 1e-18);
    assert!((half_last_digit("8.2e-2") - 5e-4).abs() < 1e-18);
    assert_eq!(half_last_digit("1"), 0.5);
}
