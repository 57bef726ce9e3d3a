//! Printing that cannot panic. `println!` panics when stdout is a closed pipe
//! (`mavplan dem info x.tif | head -1`), which ends the process with 101 and, for
//! `plan`, after its files were written: a script would see a failure for a success.
//! Every line the CLI prints goes through [`outln!`] instead, which hands the write
//! error back; `main` ends quietly with 0 on a closed pipe and with
//! [`Exit::Output`](crate::error::Exit::Output) on any other failed write.

use std::io::Write;

use crate::error::{CliResult, Exit, Failure};

/// One line on stdout, or the write error as a failure.
pub fn line(args: std::fmt::Arguments) -> CliResult {
    let mut out = std::io::stdout().lock();
    out.write_fmt(args)
        .and_then(|()| out.write_all(b"\n"))
        .map_err(|e| Failure::new(Exit::Output, anyhow::Error::new(e).context("stdout")))
}

/// One line on stderr; a closed stderr is ignored (there is nowhere left to report).
pub fn err_line(args: std::fmt::Arguments) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
}

/// `println!` that returns a [`CliResult`] instead of panicking: `outln!("x {y}")?;`.
macro_rules! outln {
    ($($t:tt)*) => {
        $crate::cli::out::line(format_args!($($t)*))
    };
}

/// `eprintln!` that never panics.
macro_rules! errln {
    ($($t:tt)*) => {
        $crate::cli::out::err_line(format_args!($($t)*))
    };
}
