//! The binary's own smoke test. (Having an integration test here also makes `cargo test` build
//! the `multicon` binary that the end-to-end tests in tests/ run.)

use std::process::Command;

#[test]
fn help_lists_the_subcommands_and_a_bad_flag_exits_2() {
    let bin = env!("CARGO_BIN_EXE_multicon");
    let out = Command::new(bin).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for cmd in ["run", "check", "plugins"] {
        assert!(text.contains(cmd), "--help does not mention {cmd}:\n{text}");
    }
    let out = Command::new(bin).args(["run", "--no-such-flag"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
