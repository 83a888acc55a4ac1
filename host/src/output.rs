//! What the `multicon` commands print on standard output, written so that a closed pipe ends
//! the command quietly, as it ends a Unix tool: `multicon ls | head` stops when `head` has its
//! lines, with no message and the status of a process killed by `SIGPIPE` (141 in the shell).
//! Any other write error (a full disk) is said once on standard error, with exit status 1.
//!
//! Use [`say!`](crate::output::say) where `println!` would be, and [`Stdout`] where a writer is
//! wanted.

use std::fmt;
use std::io::{self, Write};

/// Write formatted text to standard output; see the module docs for what happens on errors.
pub fn print(args: fmt::Arguments<'_>) {
    let result = io::stdout().lock().write_fmt(args);
    if let Err(e) = result {
        failed(&e);
    }
}

/// End the process after a failed write to standard output.
fn failed(e: &io::Error) -> ! {
    if e.kind() == io::ErrorKind::BrokenPipe {
        crate::ffi::pipe::die_of_broken_pipe();
    }
    eprintln!("error: cannot write to standard output: {e}");
    std::process::exit(1)
}

/// Standard output as a writer that never returns an error: it ends the process as [`print`]
/// does.
#[derive(Debug, Default, Clone, Copy)]
pub struct Stdout;

impl Write for Stdout {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match io::stdout().write(buf) {
            Ok(n) => Ok(n),
            Err(e) => failed(&e),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match io::stdout().flush() {
            Ok(()) => Ok(()),
            Err(e) => failed(&e),
        }
    }
}

/// `println!` for the commands' output: ends the process quietly when the reader has gone.
macro_rules! say {
    () => {
        $crate::output::print(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::output::print(format_args!("{}\n", format_args!($($arg)*)))
    };
}
pub(crate) use say;
