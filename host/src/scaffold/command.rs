//! `multicon new plugin NAME [--lang rust|c] [--dir DIR] [--sdk DIR]`: the command line of
//! [`super::new_plugin`].
//!
//! Exit codes: 0 created; 2 refused (nothing was written), with the reason.

use super::{Lang, Request, new_plugin};
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Subcommand, Debug)]
pub enum NewCommand {
    /// A new ACT plugin that builds, loads and runs at once: the code, its tests and a config
    /// (a controller with every kind of port, parameter ranges, a bumpless mode change and a
    /// saved state, to start from).
    Plugin(PluginArgs),
}

#[derive(Args, Debug)]
pub struct PluginArgs {
    /// The plugin's name, which configs use (plugin = "NAME"): lowercase letters, digits and _,
    /// starting with a letter.
    name: String,
    /// The language.
    #[arg(long, value_enum, default_value = "rust")]
    lang: Lang,
    /// Create the plugin in DIR/NAME (default: plugins/ inside a Multicon checkout, where a Rust
    /// plugin joins the workspace; the current directory elsewhere).
    #[arg(long, value_name = "DIR")]
    dir: Option<PathBuf>,
    /// Outside a Multicon checkout: the SDK to build against, the sdk/ directory of a checkout
    /// (default: the checkout this multicon was built from).
    #[arg(long, value_name = "DIR")]
    sdk: Option<PathBuf>,
}

pub fn run(command: NewCommand) -> ExitCode {
    let NewCommand::Plugin(args) = command;
    let request = Request { name: args.name, lang: args.lang, dir: args.dir, sdk: args.sdk };
    let cwd = match std::env::current_dir() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: the current directory: {e}");
            return ExitCode::from(2);
        }
    };
    match new_plugin(&request, &cwd) {
        Ok(created) => {
            let lang = if request.lang == Lang::Rust { "Rust" } else { "C" };
            println!("created {lang} plugin '{}' in {}:", request.name, created.dir.display());
            for file in &created.files {
                println!("  {}", file.display());
            }
            if let Some(manifest) = &created.member_of {
                println!("and added it to the workspace's members in {}", manifest.display());
            }
            println!("next, in {}:", created.run_from.display());
            for step in &created.steps {
                println!("  {step}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
