//! Exit codes and the one error type the CLI reports.
//!
//! Library modules have their own `thiserror` enums; the CLI attaches an [`Exit`]
//! code to each failure with [`OrExit::or_exit`] and `main` prints it in one place.

use std::fmt;

/// Process exit codes, documented in `--help` and the README.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Success.
    Ok = 0,
    /// The command line was malformed (clap also uses 2).
    Usage = 2,
    /// An input file or value is bad: unreadable DEM, malformed mission, bad coordinate.
    BadInput = 3,
    /// No safe plan: the planner or the checker refuses the mission.
    NoSafePlan = 4,
    /// The MAVLink link or the vehicle failed.
    Link = 5,
    /// An output could not be written: a file (disk full, no permission) or stdout
    /// itself. A closed stdout (`| head -1`) is not this: it ends the run quietly, 0.
    Output = 6,
}

impl Exit {
    pub fn code(self) -> i32 {
        self as i32
    }
}

impl From<crate::pipeline::ErrorKind> for Exit {
    fn from(k: crate::pipeline::ErrorKind) -> Exit {
        use crate::pipeline::ErrorKind;
        match k {
            ErrorKind::BadInput => Exit::BadInput,
            ErrorKind::NoSafePlan => Exit::NoSafePlan,
            ErrorKind::Output => Exit::Output,
        }
    }
}

/// A failure with the exit code the process should end with.
pub struct Failure {
    pub exit: Exit,
    pub error: anyhow::Error,
}

impl Failure {
    pub fn new(exit: Exit, error: impl Into<anyhow::Error>) -> Self {
        Failure {
            exit,
            error: error.into(),
        }
    }

    pub fn msg(exit: Exit, message: impl fmt::Display) -> Self {
        Failure {
            exit,
            error: anyhow::anyhow!("{message}"),
        }
    }
}

impl Failure {
    /// The reader of our stdout went away (`| head -1`, `| grep -q`): there is nobody
    /// left to tell anything, and the reader got what it wanted, so the run ends
    /// quietly with 0, as ripgrep does.
    pub fn is_closed_stdout(&self) -> bool {
        let broken = |io: &std::io::Error| io.kind() == std::io::ErrorKind::BrokenPipe;
        // anyhow reaches through its own context wrappers; the chain, through others.
        self.error
            .downcast_ref::<std::io::Error>()
            .is_some_and(broken)
            || self
                .error
                .chain()
                .any(|e| e.downcast_ref::<std::io::Error>().is_some_and(broken))
    }
}

impl fmt::Debug for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#} (exit {})", self.error, self.exit.code())
    }
}

/// Attach an exit code to any error.
pub trait OrExit<T> {
    fn or_exit(self, exit: Exit) -> Result<T, Failure>;
}

impl<T, E: Into<anyhow::Error>> OrExit<T> for Result<T, E> {
    fn or_exit(self, exit: Exit) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(exit, e))
    }
}

pub type CliResult<T = ()> = Result<T, Failure>;
