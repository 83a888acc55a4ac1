//! What `multicon new plugin` writes and refuses, in temporary directories. Building, testing
//! and running what it writes is the end-to-end test's (tests/tests/e2e/scaffold.rs).

use super::*;

fn request(name: &str, lang: Lang) -> Request {
    Request { name: name.into(), lang, dir: None, sdk: None }
}

/// This checkout's SDK.
fn our_sdk() -> PathBuf {
    std::fs::canonicalize(built_from_sdk()).unwrap()
}

/// A minimal Multicon workspace in `root`: a manifest with members and an sdk/ that is the SDK.
fn fake_workspace(root: &Path, members: &str) {
    std::fs::create_dir_all(root.join("sdk/include")).unwrap();
    std::fs::write(root.join("Cargo.toml"), format!("[workspace]\nmembers = [\n    \"sdk\",{members}\n]\n")).unwrap();
    std::fs::write(root.join("sdk/Cargo.toml"), "[package]\nname = \"multicon-sdk\"\n").unwrap();
    std::fs::write(root.join("sdk/include/multicon.h"), "").unwrap();
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn names_are_lowercase_identifiers_whose_type_names_are_free() {
    assert_eq!(check_name("imc_pi").unwrap(), "ImcPi");
    assert_eq!(check_name("pid2").unwrap(), "Pid2");
    for bad in ["", "Pid", "2pid", "my-plugin", "pi d", "_x", "é", &"a".repeat(41)] {
        let e = check_name(bad).unwrap_err();
        assert!(e.contains("is not a plugin name"), "{bad}: {e}");
    }
    assert!(check_name("log").unwrap_err().contains("type Log, a name the template's code uses"));
    assert!(check_name("value_ref").is_err());
}

#[test]
fn outside_a_checkout_a_rust_plugin_is_a_workspace_of_its_own_on_the_given_sdk() {
    let tmp = tempfile::tempdir().unwrap();
    let mut r = request("demo", Lang::Rust);
    r.sdk = Some(our_sdk());
    let created = new_plugin(&r, tmp.path()).unwrap();
    let dir = std::fs::canonicalize(tmp.path()).unwrap().join("demo");
    assert_eq!(created.dir, dir);
    assert_eq!(created.member_of, None);
    let names: Vec<String> = created.files.iter().map(|f| f.display().to_string()).collect();
    assert_eq!(names, ["Cargo.toml", "src/lib.rs", "src/tests.rs", "README.md", "demo.toml"]);
    let manifest = read(&dir.join("Cargo.toml"));
    let table: toml::Table = toml::from_str(&manifest).unwrap();
    assert_eq!(table["package"]["name"].as_str(), Some("multicon-act-demo"));
    assert_eq!(table["lib"]["crate-type"].as_array().unwrap().len(), 2);
    assert_eq!(table["dependencies"]["multicon-sdk"]["path"].as_str(), Some(our_sdk().to_str().unwrap()));
    assert!(table.contains_key("workspace"), "its own workspace");
    let lib = read(&dir.join("src/lib.rs"));
    assert!(lib.contains("pub struct Demo {") && lib.contains("name: \"demo\"") && lib.contains("export_act!(Demo)"));
    let config: toml::Table = toml::from_str(&read(&dir.join("demo.toml"))).unwrap();
    assert_eq!(config["system"]["plugin_path"][0].as_str(), Some("target/debug"));
    assert_eq!(created.steps[0], "cargo test");
    assert!(read(&dir.join("README.md")).contains("```sh\ncargo test\ncargo build\n"));
    let again = new_plugin(&r, tmp.path()).unwrap_err();
    assert!(again.contains("already exists"), "{again}");
}

#[test]
fn inside_a_checkout_a_rust_plugin_goes_to_plugins_and_joins_the_workspace() {
    let tmp = tempfile::tempdir().unwrap();
    let root = std::fs::canonicalize(tmp.path()).unwrap();
    fake_workspace(&root, "");
    std::fs::create_dir_all(root.join("plugins")).unwrap();
    // Run from anywhere inside: the default directory is the workspace's plugins/.
    let created = new_plugin(&request("imc_pi", Lang::Rust), &root.join("sdk/include")).unwrap();
    assert_eq!(created.dir, root.join("plugins/imc_pi"));
    assert_eq!(created.member_of, Some(root.join("Cargo.toml")));
    assert_eq!(read(&root.join("Cargo.toml")), "[workspace]\nmembers = [\n    \"sdk\",\n    \"plugins/imc_pi\",\n]\n");
    let table: toml::Table = toml::from_str(&read(&created.dir.join("Cargo.toml"))).unwrap();
    assert_eq!(table["dependencies"]["multicon-sdk"]["workspace"].as_bool(), Some(true));
    assert_eq!(table["package"]["version"]["workspace"].as_bool(), Some(true));
    assert!(!table.contains_key("workspace"), "a member, not a workspace");
    let config: toml::Table = toml::from_str(&read(&created.dir.join("imc_pi.toml"))).unwrap();
    assert_eq!(config["system"]["plugin_path"][0].as_str(), Some("../../target/debug"));
    assert_eq!(created.run_from, root);
    assert_eq!(created.steps[0], "cargo test -p multicon-act-imc_pi");
    assert_eq!(created.steps.last().unwrap(), "multicon run plugins/imc_pi/imc_pi.toml");
    assert!(read(&created.dir.join("README.md")).contains("From the root of the workspace:"));
    // Inside a checkout only its crates' names are taken: a library of the name left next to
    // this program by an earlier build is what the new plugin's build replaces.
    assert!(new_plugin(&request("tf", Lang::Rust), &root).is_ok(), "this workspace has no tf crate");
}

#[test]
fn inside_a_checkout_a_taken_crate_name_or_an_sdk_path_is_refused_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let root = std::fs::canonicalize(tmp.path()).unwrap();
    fake_workspace(&root, "\n    \"elsewhere/x\",");
    std::fs::create_dir_all(root.join("elsewhere/x")).unwrap();
    std::fs::write(root.join("elsewhere/x/Cargo.toml"), "[package]\nname = \"multicon-act-x\"\n").unwrap();
    let manifest = read(&root.join("Cargo.toml"));
    let e = new_plugin(&request("x", Lang::Rust), &root).unwrap_err();
    assert!(e.contains("already has a crate multicon-act-x (elsewhere/x)"), "{e}");
    let mut r = request("y", Lang::Rust);
    r.sdk = Some(our_sdk());
    assert!(new_plugin(&r, &root).unwrap_err().contains("--sdk"));
    assert!(!root.join("plugins").exists(), "nothing written");
    assert_eq!(read(&root.join("Cargo.toml")), manifest);
}

#[test]
fn a_c_plugin_is_a_source_a_test_and_a_makefile_against_the_header() {
    let tmp = tempfile::tempdir().unwrap();
    let mut r = request("cdemo", Lang::C);
    r.dir = Some(tmp.path().join("new/place"));
    r.sdk = Some(our_sdk());
    let created = new_plugin(&r, Path::new("/")).unwrap();
    let names: Vec<String> = created.files.iter().map(|f| f.display().to_string()).collect();
    assert_eq!(names, ["cdemo.c", "test_cdemo.c", "Makefile", "README.md", "cdemo.toml"]);
    let makefile = read(&created.dir.join("Makefile"));
    assert!(makefile.contains(&format!("MULTICON_INCLUDE ?= {}", our_sdk().join("include").display())));
    assert!(makefile.contains("libmulticon_act_cdemo.so: cdemo.c"));
    assert!(read(&created.dir.join("cdemo.c")).contains(".name = \"cdemo\""));
    assert_eq!(created.steps[..2], ["make test", "make"]);

    // Inside a checkout the header is found relative to the plugin, and no member is added.
    let ws = tempfile::tempdir().unwrap();
    let root = std::fs::canonicalize(ws.path()).unwrap();
    fake_workspace(&root, "");
    let created = new_plugin(&request("cdemo", Lang::C), &root).unwrap();
    assert!(read(&created.dir.join("Makefile")).contains("MULTICON_INCLUDE ?= ../../sdk/include"));
    assert_eq!(created.member_of, None);
}

#[test]
fn an_sdk_that_is_not_one_or_a_name_on_the_plugin_path_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let mut r = request("demo", Lang::Rust);
    r.sdk = Some(tmp.path().to_path_buf());
    let e = new_plugin(&r, tmp.path()).unwrap_err();
    assert!(e.contains("is not the multicon-sdk crate"), "{e}");
    r.sdk = Some(tmp.path().join("missing"));
    assert!(new_plugin(&r, tmp.path()).unwrap_err().contains("No such file"));
    // The workspace's plugins are built next to this test program (target/debug/deps).
    r.name = "tf".into();
    r.sdk = Some(our_sdk());
    let e = new_plugin(&r, tmp.path()).unwrap_err();
    assert!(e.contains("a plugin called 'tf' already exists"), "{e}");
    assert!(!tmp.path().join("demo").exists() && !tmp.path().join("tf").exists());
}

#[test]
fn every_template_renders_with_every_placeholder_given() {
    let tmp = tempfile::tempdir().unwrap();
    for lang in [Lang::Rust, Lang::C] {
        let layout = Layout::new(lang, "x", &tmp.path().join("x"), None, &our_sdk());
        let rendered = render_all(lang, &layout.values("x", "X", "multicon-act-x")).unwrap();
        assert!(rendered.iter().all(|(_, text)| !text.contains("{{name}}")));
    }
}
