//! Run what a user types: shell commands with the built `multicon` and the running `cargo` on
//! `PATH`, building plugins outside this build (their own target directory, offline, without
//! the outer cargo's jobserver, which would deadlock on this build's lock), and the marked steps
//! of a Markdown page (the tutorial).

use crate::{multicon_bin, workspace_root};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

/// A shell for commands as a user writes them, run in `dir`: `multicon` is the binary
/// `cargo test` built, `cargo` the one running the tests, and cargo builds go to
/// `target_dir` without the network (every dependency is already on this machine).
pub fn shell(dir: &Path, target_dir: &Path) -> Command {
    let mut path = vec![multicon_bin().parent().expect("bin dir").to_path_buf()];
    if let Some(cargo) = std::env::var_os("CARGO").map(PathBuf::from)
        && let Some(bin) = cargo.parent()
    {
        path.push(bin.to_path_buf());
    }
    path.extend(std::env::var_os("PATH").map(|p| std::env::split_paths(&p).collect::<Vec<_>>()).unwrap_or_default());
    let mut cmd = Command::new("sh");
    cmd.current_dir(dir)
        .env("PATH", std::env::join_paths(path).expect("PATH"))
        .env("CARGO_TARGET_DIR", target_dir)
        .env("CARGO_NET_OFFLINE", "true")
        .env("CARGO_INCREMENTAL", "0")
        .env_remove("RUST_LOG")
        .env_remove("MULTICON_PLUGIN_PATH");
    // The outer cargo's jobserver and target directory are not the inner builds'.
    for inherited in ["CARGO_MAKEFLAGS", "MAKEFLAGS", "MFLAGS", "CARGO_BUILD_TARGET_DIR"] {
        cmd.env_remove(inherited);
    }
    cmd
}

/// Run `script` (`sh -e`: the first failing command fails it) in `dir`; panics with its output
/// unless it succeeds; its output otherwise. Prints how long it took (`--nocapture`).
pub fn run_script(script: &str, dir: &Path, target_dir: &Path) -> Output {
    let started = Instant::now();
    let out = shell(dir, target_dir).arg("-ec").arg(script).output().expect("run sh");
    eprintln!("{:>6.1} s  {}", started.elapsed().as_secs_f64(), script.trim().replace('\n', "; "));
    assert!(
        out.status.success(),
        "in {}: {script}\nfailed ({}):\n--- stdout ---\n{}\n--- stderr ---\n{}",
        dir.display(),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// One marked step of a Markdown page.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// `<!-- test: run -->` before a fenced block: its lines are shell commands.
    Run(String),
    /// `<!-- test: file PATH -->` before a fenced block: its text is the file PATH.
    File {
        /// The path, relative to where the commands run.
        path: String,
        /// The file's text.
        text: String,
    },
}

/// The marked steps of `markdown`, in order. Panics on a marker not followed by a fenced block.
pub fn marked_steps(markdown: &str) -> Vec<Step> {
    let mut steps = Vec::new();
    let mut lines = markdown.lines().enumerate();
    while let Some((n, line)) = lines.next() {
        let Some(marker) = line.trim().strip_prefix("<!-- test:").and_then(|m| m.strip_suffix("-->")) else {
            continue;
        };
        let marker = marker.trim();
        let fence = lines.find(|(_, l)| !l.trim().is_empty()).map(|(_, l)| l.trim());
        assert!(fence.is_some_and(|f| f.starts_with("```")), "line {}: a marker not followed by a ``` block", n + 1);
        let mut text = String::new();
        for (_, l) in lines.by_ref().take_while(|(_, l)| l.trim() != "```") {
            text.push_str(l);
            text.push('\n');
        }
        steps.push(match marker.strip_prefix("file ") {
            Some(path) => Step::File { path: path.trim().to_string(), text },
            None if marker == "run" => Step::Run(text),
            None => panic!("line {}: unknown marker '{marker}'", n + 1),
        });
    }
    steps
}

/// Copy the workspace's sources (everything but `target*`, `.git` and other dot files) to `to`:
/// a checkout as a user has it, before any build.
pub fn copy_workspace(to: &Path) {
    fn copy(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap_or_else(|e| panic!("{}: {e}", to.display()));
        for entry in std::fs::read_dir(from).unwrap_or_else(|e| panic!("{}: {e}", from.display())).flatten() {
            let name = entry.file_name();
            let name_text = name.to_string_lossy();
            if name_text.starts_with('.') || name_text.starts_with("target") {
                continue;
            }
            let (source, dest) = (entry.path(), to.join(&name));
            if entry.file_type().is_ok_and(|t| t.is_dir()) {
                copy(&source, &dest);
            } else {
                std::fs::copy(&source, &dest).unwrap_or_else(|e| panic!("{}: {e}", source.display()));
            }
        }
    }
    copy(&workspace_root(), to);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_take_the_next_fenced_block() {
        let page = "intro\n<!-- test: run -->\n```sh\na\nb\n```\n\n```sh\nnot marked\n```\n\
                    <!-- test: file x/y.rs -->\n\n```rust\nfn f() {}\n```\n";
        assert_eq!(
            marked_steps(page),
            [Step::Run("a\nb\n".into()), Step::File { path: "x/y.rs".into(), text: "fn f() {}\n".into() }]
        );
    }
}
