//! `multicon new plugin NAME`: a new ACT plugin from the templates in `host/templates/` that
//! builds, loads and runs at once, with its tests and a config.
//!
//! - Rust: a crate (`crate-type = ["cdylib", "rlib"]`) on `multicon-sdk`. Inside a Multicon
//!   checkout it goes to `plugins/NAME`, depends on the SDK through the workspace and joins the
//!   workspace's members; outside one, it is a workspace of its own with a path dependency on the
//!   SDK given by `--sdk` (default: the checkout this `multicon` was built from).
//! - C: `NAME.c` against `multicon.h`, a test program and a Makefile.
//!
//! Nothing is written unless everything can be: a bad name, an existing directory, a name a
//! workspace crate (or, outside a checkout, a plugin on the default plugin path) already has, an
//! SDK that is not one, are refused with the reason first.

pub mod command;
mod templates;
mod workspace;

use crate::ffi::plugin::{PluginRegistry, default_search_path, env_search_path, library_file_name};
use std::path::{Component, Path, PathBuf};
use workspace::Workspace;

/// The language of a new plugin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Lang {
    /// A Rust crate on `multicon-sdk`.
    Rust,
    /// A C file against `multicon.h`.
    C,
}

/// What `multicon new plugin` is asked for.
#[derive(Debug, Clone)]
pub struct Request {
    /// The plugin's name: configs say `plugin = "NAME"`.
    pub name: String,
    /// Rust or C.
    pub lang: Lang,
    /// The directory the plugin's directory `NAME` goes in (default: `plugins/` inside a
    /// Multicon checkout, else the current directory); relative to the current directory.
    pub dir: Option<PathBuf>,
    /// The SDK (a checkout's `sdk/` directory) for a plugin outside a Multicon checkout.
    pub sdk: Option<PathBuf>,
}

/// What was created.
#[derive(Debug)]
pub struct Created {
    /// The plugin's directory.
    pub dir: PathBuf,
    /// The files written, relative to `dir`.
    pub files: Vec<PathBuf>,
    /// The workspace manifest the plugin was added to as a member.
    pub member_of: Option<PathBuf>,
    /// Where to run [`Created::steps`] from.
    pub run_from: PathBuf,
    /// The commands that test, build and run the new plugin, in that order.
    pub steps: Vec<String>,
}

/// The SDK of the checkout this program was built from: the default for a plugin outside one.
pub fn built_from_sdk() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../sdk")
}

/// Create the plugin `request` asks for; `cwd` is the directory relative paths start from.
pub fn new_plugin(request: &Request, cwd: &Path) -> Result<Created, String> {
    let name = request.name.as_str();
    let type_name = check_name(name)?;
    let cwd = absolute(cwd)?;
    let base = match &request.dir {
        Some(dir) => cwd.join(dir),
        None => Workspace::containing(&cwd).map(|w| w.root.join("plugins")).unwrap_or_else(|| cwd.clone()),
    };
    let dir = absolute(&base)?.join(name);
    if dir.exists() {
        return Err(format!("{} already exists: choose another NAME or --dir", dir.display()));
    }
    let workspace = Workspace::containing(&dir);
    if workspace.is_none() {
        check_not_on_plugin_path(name)?;
    }
    let crate_name = format!("multicon-act-{name}");
    if let (Some(ws), Some(sdk)) = (&workspace, &request.sdk) {
        return Err(format!(
            "--sdk {} is for a plugin outside a Multicon checkout; {} is inside {}, whose sdk/ it uses",
            sdk.display(),
            dir.display(),
            ws.root.display()
        ));
    }
    // A Rust plugin joins the workspace it is created in; a C plugin is no crate.
    let member = match (&workspace, request.lang) {
        (Some(ws), Lang::Rust) => Some(member_entry(ws, &dir, &crate_name)?),
        _ => None,
    };
    let sdk = match &workspace {
        Some(ws) => ws.root.join("sdk"),
        None => outside_sdk(request.sdk.as_deref(), &cwd)?,
    };
    let layout = Layout::new(request.lang, name, &dir, workspace.as_ref(), &sdk);
    let values = layout.values(name, &type_name, &crate_name);
    let rendered = render_all(request.lang, &values)?;
    let manifest = match (&workspace, &member) {
        (Some(ws), Some(member)) => Some((ws.manifest_path(), ws.with_member(member)?)),
        _ => None,
    };
    write_all(&dir, &rendered)?;
    if let Some((path, text)) = &manifest
        && let Err(e) = write_atomically(path, text)
    {
        let _ = std::fs::remove_dir_all(&dir);
        return Err(format!("{}: {e}", path.display()));
    }
    Ok(Created {
        dir,
        files: rendered.into_iter().map(|(path, _)| path).collect(),
        member_of: manifest.map(|(path, _)| path),
        run_from: layout.run_from,
        steps: layout.steps,
    })
}

/// A plugin name is a lowercase identifier; its Rust type is the name in CamelCase, which must
/// not be one the template uses. Returns the type name.
fn check_name(name: &str) -> Result<String, String> {
    let valid = name.len() <= 40
        && name.starts_with(|c: char| c.is_ascii_lowercase())
        && name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !valid {
        return Err(format!(
            "'{name}' is not a plugin name: lowercase letters, digits and _, starting with a letter, at most 40 \
             (configs say plugin = \"NAME\"; the library is {})",
            library_file_name("NAME")
        ));
    }
    let type_name: String = name
        .split('_')
        .filter(|part| !part.is_empty())
        .map(|part| part[..1].to_ascii_uppercase() + &part[1..])
        .collect();
    // Names the template's code uses: a plugin type of that name would shadow them.
    const TAKEN: [&str; 20] = [
        "Act",
        "Err",
        "Harness",
        "Log",
        "Mode",
        "None",
        "Ok",
        "Option",
        "Params",
        "PluginInfo",
        "PortSpec",
        "Result",
        "Role",
        "Self",
        "Shape",
        "Some",
        "StepContext",
        "String",
        "ValueRef",
        "Vec",
    ];
    if TAKEN.contains(&type_name.as_str()) {
        return Err(format!("'{name}' would make the plugin's type {type_name}, a name the template's code uses"));
    }
    Ok(type_name)
}

/// Outside a checkout, a new plugin must not share its name with one a config would find on the
/// default plugin path (`MULTICON_PLUGIN_PATH`, next to this program): the two would shadow each
/// other. (Inside one, the workspace's crates are what must not clash: a plugin of the same name
/// left in `target/` by an earlier build is the file the new one's build replaces.)
fn check_not_on_plugin_path(name: &str) -> Result<(), String> {
    let search: Vec<PathBuf> = env_search_path().into_iter().chain(default_search_path()).collect();
    match PluginRegistry::new(search).available().into_iter().find(|(n, _)| n == name) {
        Some((_, file)) => {
            Err(format!("a plugin called '{name}' already exists ({}): choose another NAME", file.display()))
        }
        None => Ok(()),
    }
}

/// The workspace member entry for a plugin in `dir`, after checking the crate name is free.
fn member_entry(ws: &Workspace, dir: &Path, crate_name: &str) -> Result<String, String> {
    if let Some(member) = ws.member_named(crate_name) {
        return Err(format!("the workspace already has a crate {crate_name} ({member}): choose another NAME"));
    }
    let relative =
        dir.strip_prefix(&ws.root).map_err(|_| format!("{} is not below {}", dir.display(), ws.root.display()))?;
    Ok(relative.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/"))
}

/// The SDK for a plugin outside a checkout: `given`, or the one this program was built from.
fn outside_sdk(given: Option<&Path>, cwd: &Path) -> Result<PathBuf, String> {
    let (sdk, what) = match given {
        Some(path) => (cwd.join(path), "--sdk"),
        None => (built_from_sdk(), "the SDK this multicon was built from"),
    };
    let sdk = std::fs::canonicalize(&sdk).map_err(|e| {
        format!("{what} ({}): {e}; give --sdk DIR, the sdk/ directory of a Multicon checkout", sdk.display())
    })?;
    if !workspace::is_sdk(&sdk) {
        return Err(format!(
            "{what} ({}) is not the multicon-sdk crate (no Cargo.toml of multicon-sdk and include/multicon.h)",
            sdk.display()
        ));
    }
    Ok(sdk)
}

/// Where things are for one plugin: the paths its files name and the commands that use it.
struct Layout {
    package: String,
    sdk_dependency: String,
    tail: String,
    plugin_dir: String,
    include: String,
    /// Where the steps run, as the README says it.
    run_from_text: &'static str,
    run_from: PathBuf,
    steps: Vec<String>,
}

impl Layout {
    fn new(lang: Lang, name: &str, dir: &Path, workspace: Option<&Workspace>, sdk: &Path) -> Layout {
        let config = format!("{name}.toml");
        let plugins = format!("--plugin-path {}", if lang == Lang::C { "." } else { "target/debug" });
        let (run_from, include, plugin_dir, steps) = match (lang, workspace) {
            (Lang::Rust, Some(ws)) => {
                let up = relative_up(dir, &ws.root);
                let here = dir.strip_prefix(&ws.root).unwrap_or(dir).display().to_string();
                let crate_name = format!("multicon-act-{name}");
                let steps = vec![
                    format!("cargo test -p {crate_name}"),
                    format!("cargo build -p {crate_name}"),
                    format!("multicon plugins {name} --plugin-path target/debug"),
                    format!("multicon run {here}/{config}"),
                ];
                (ws.root.clone(), String::new(), format!("{up}target/debug"), steps)
            }
            (Lang::Rust, None) => {
                let steps = vec![
                    "cargo test".into(),
                    "cargo build".into(),
                    format!("multicon plugins {name} {plugins}"),
                    format!("multicon run {config}"),
                ];
                (dir.to_path_buf(), String::new(), "target/debug".into(), steps)
            }
            (Lang::C, ws) => {
                let include = match ws {
                    Some(ws) => format!("{}sdk/include", relative_up(dir, &ws.root)),
                    None => sdk.join("include").display().to_string(),
                };
                let steps = vec![
                    "make test".into(),
                    "make".into(),
                    format!("multicon plugins {name} {plugins}"),
                    format!("multicon run {config}"),
                ];
                (dir.to_path_buf(), include, ".".into(), steps)
            }
        };
        let (package, sdk_dependency, tail) = match workspace {
            Some(_) => (
                "version.workspace = true\nedition.workspace = true\nrust-version.workspace = true\nlicense.workspace = true"
                    .to_string(),
                "multicon-sdk.workspace = true".to_string(),
                "\n[lints]\nworkspace = true".to_string(),
            ),
            None => (
                "version = \"0.1.0\"\nedition = \"2024\"\nrust-version = \"1.95\"".to_string(),
                format!("multicon-sdk = {{ path = {:?} }}", sdk.display().to_string()),
                "\n# A workspace of its own, wherever it lies.\n[workspace]".to_string(),
            ),
        };
        let run_from_text = if lang == Lang::Rust && workspace.is_some() {
            "From the root of the workspace"
        } else {
            "From this directory"
        };
        Layout { package, sdk_dependency, tail, plugin_dir, include, run_from_text, run_from, steps }
    }

    fn values<'a>(&'a self, name: &'a str, type_name: &'a str, crate_name: &'a str) -> Vec<(&'a str, String)> {
        let steps = format!("```sh\n{}\n```", self.steps.join("\n"));
        vec![
            ("name", name.to_string()),
            ("Type", type_name.to_string()),
            ("crate", crate_name.to_string()),
            ("lib", crate_name.replace('-', "_")),
            ("package", self.package.clone()),
            ("sdk", self.sdk_dependency.clone()),
            ("tail", self.tail.clone()),
            ("plugin_dir", self.plugin_dir.clone()),
            ("include", self.include.clone()),
            ("steps", steps),
            ("where", self.run_from_text.to_string()),
        ]
    }
}

/// `../` once for every directory from `root` down to `dir`.
fn relative_up(dir: &Path, root: &Path) -> String {
    let depth = dir.strip_prefix(root).map(|r| r.components().count()).unwrap_or(0);
    "../".repeat(depth)
}

/// Every file of the template for `lang`, rendered: (path in the plugin's directory, text).
fn render_all(lang: Lang, values: &[(&str, String)]) -> Result<Vec<(PathBuf, String)>, String> {
    let values: Vec<(&str, &str)> = values.iter().map(|(k, v)| (*k, v.as_str())).collect();
    templates::files(lang)
        .iter()
        .map(|file| Ok((PathBuf::from(templates::render(file.path, &values)?), templates::render(file.text, &values)?)))
        .collect()
}

/// Write the files under `dir`, which must not exist yet; on a failure nothing is left behind.
fn write_all(dir: &Path, files: &[(PathBuf, String)]) -> Result<(), String> {
    let write = || -> std::io::Result<()> {
        for (path, text) in files {
            let path = dir.join(path);
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::write(&path, text)?;
        }
        Ok(())
    };
    write().map_err(|e| {
        let _ = std::fs::remove_dir_all(dir);
        format!("cannot write {}: {e}", dir.display())
    })
}

/// Replace `path` by `text` through a temporary file and a rename, so it is never half written.
fn write_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    let temporary = path.with_extension("toml.multicon-new");
    std::fs::write(&temporary, text)?;
    std::fs::rename(&temporary, path)
}

/// `path` made absolute against the current directory and with `.` and `..` folded (the
/// directory need not exist yet); symbolic links of its existing part are resolved so that a
/// workspace is recognised through them.
fn absolute(path: &Path) -> Result<PathBuf, String> {
    let path = std::path::absolute(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut folded = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                folded.pop();
            }
            Component::CurDir => {}
            c => folded.push(c),
        }
    }
    let existing = folded.ancestors().find(|a| a.exists()).unwrap_or(Path::new("/"));
    let rest = folded.strip_prefix(existing).unwrap_or(Path::new("")).to_path_buf();
    let resolved = std::fs::canonicalize(existing).map_err(|e| format!("{}: {e}", existing.display()))?;
    Ok(resolved.join(rest))
}

#[cfg(test)]
mod tests;
