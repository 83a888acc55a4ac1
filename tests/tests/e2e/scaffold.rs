//! `multicon new plugin`, as a user runs it outside a checkout: the printed next steps (test,
//! build, show, run) run as printed and succeed; the plugin loads through the ABI, runs its
//! law in a closed loop, and refuses an out-of-range parameter with the reason. The Rust and
//! the C template are the same controller: their runs agree bit for bit. (Inside a checkout:
//! the tutorial's test, tutorial.rs.)

use multicon_tests::steps::{run_script, shell};
use multicon_tests::{Csv, workspace_root};
use std::path::{Path, PathBuf};

/// `multicon new plugin ARGS` in `dir`; the created directory and the steps it prints.
fn scaffold(dir: &Path, args: &str) -> (PathBuf, Vec<String>) {
    let out = run_script(&format!("multicon new plugin {args}"), dir, &dir.join("unused-target"));
    let stdout = String::from_utf8(out.stdout).unwrap();
    let created = stdout.lines().next().and_then(|l| l.split(" in ").nth(1)).and_then(|l| l.strip_suffix(':'));
    let created = PathBuf::from(created.unwrap_or_else(|| panic!("no directory in:\n{stdout}")));
    let steps = stdout.lines().skip_while(|l| !l.starts_with("next, in ")).skip(1).map(|l| l.trim().to_string());
    (created, steps.collect())
}

/// Every row of the template's run follows its law u = clamp(bias + kc (sp - y), u_min, u_max),
/// and y settles where a P controller leaves it on a plant of gain 1: kc/(1 + kc) of the step.
fn check_template_run(csv: &Csv) {
    let (kc, bias) = (4.0, 0.0);
    let (sp, y, u) = (csv.column("sp"), csv.column("y"), csv.column("u"));
    for i in 0..csv.rows.len() {
        assert_eq!(u[i], (bias + kc * (sp[i] - y[i])).clamp(-100.0, 100.0), "row {i}");
        assert_eq!(csv.column("controller.terms[0]")[i], kc * (sp[i] - y[i]), "row {i}");
    }
    // The closed loop's poles have |z| = sqrt(0.4): after 80 ticks the transient is below 1e-15.
    let last = csv.rows.len() - 1;
    assert!((y[last] - kc / (1.0 + kc) * 10.0).abs() < 1e-12, "y = {}", y[last]);
}

#[test]
fn a_rust_and_a_c_plugin_from_the_templates_build_test_load_and_run_alike() {
    let tmp = tempfile::tempdir().unwrap();
    let sdk = workspace_root().join("sdk");
    let mut runs = Vec::new();
    for (name, lang) in [("demo", "rust"), ("cdemo", "c")] {
        let (dir, steps) = scaffold(tmp.path(), &format!("{name} --lang {lang} --sdk {}", sdk.display()));
        assert_eq!(dir, std::fs::canonicalize(tmp.path()).unwrap().join(name));
        assert_eq!(steps.len(), 4, "test, build, show, run: {steps:?}");
        let target = dir.join("target");
        let outputs: Vec<String> =
            steps.iter().map(|s| String::from_utf8(run_script(s, &dir, &target).stdout).unwrap()).collect();
        let abi = format!("(ABI {}.{})", multicon_sdk::abi::MC_ABI_MAJOR, multicon_sdk::abi::MC_ABI_MINOR);
        assert!(outputs[2].contains(&format!("{name} 0.1.0 {abi}")), "{}", outputs[2]);
        assert!(outputs[2].contains("terms            output     vector[2]"), "{}", outputs[2]);
        assert!(outputs[3].contains("historian: "), "{}", outputs[3]);
        let csv = Csv::read(&dir.join(format!("{name}.csv")));
        check_template_run(&csv);
        runs.push(csv.rows);

        // Through the ABI: a value outside the declared range is refused at create time, with
        // the reason and the instance's place in the config.
        let config = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        std::fs::write(dir.join("bad.toml"), config.replace("kc = 4.0", "kc = 250.0")).unwrap();
        let out = shell(&dir, &target).arg("-c").arg("multicon check bad.toml").output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("parameter 'kc' must be within [0, 100], got 250"), "{stderr}");
        assert!(stderr.contains("bad.toml:"), "placed in the config: {stderr}");
    }
    assert_eq!(runs[0], runs[1], "the Rust and the C template run the same controller");
}

#[test]
fn a_bad_name_or_an_existing_directory_is_refused_with_the_reason_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("taken")).unwrap();
    let sdk = workspace_root().join("sdk");
    for (args, reason) in [
        ("My-Plugin", "'My-Plugin' is not a plugin name"),
        ("taken", "already exists"),
        ("tf", "a plugin called 'tf' already exists"),
        ("fine --lang fortran", "invalid value 'fortran'"),
    ] {
        let out = shell(tmp.path(), &tmp.path().join("target"))
            .arg("-c")
            .arg(format!("multicon new plugin {args} --sdk {}", sdk.display()))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(reason), "{args}: {stderr}");
    }
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(left, ["taken"], "nothing written");
}
