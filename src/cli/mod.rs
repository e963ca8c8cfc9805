//! Command-line front end (binary only; the library never sees clap).
//!
//! Adding a command: a file in `commands/` with an `Args` struct (clap derive) and a
//! `run(&Context, &Args) -> anyhow::Result<()>`, plus one variant in [`args::Command`] and
//! one arm in [`commands::dispatch`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;

/// `println!` that ends the program quietly on a closed pipe ([`write_stdout`]).
macro_rules! outln {
    () => {
        $crate::cli::write_stdout(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cli::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

pub mod args;
pub mod commands;
pub mod progress;

use args::Cli;
use sfm_place::config::{load_study_for, mesh_warnings, study_to_toml, Needs, Overrides};
use sfm_place::model::{ControllerKind, Study};
use sfm_place::output::{create_output_dir, CommitQueue};

/// Parses the command line and runs the command. Usage errors (and `--help`) are handled
/// by clap, which exits with status 2 (0 for help).
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    commands::dispatch(&cli)?;
    Ok(ExitCode::SUCCESS)
}

/// Exit status for an error: 130 when interrupted (Ctrl-C, work saved), 2 when bad input
/// caused it (a study value, a flag), 3 when no candidate of a sweep or an optimisation has
/// a valid closed-loop run, or a stage of a study could not rank for that reason (the
/// files are written), else 1.
pub fn exit_status(err: &anyhow::Error) -> u8 {
    if err.chain().any(|e| {
        matches!(
            e.downcast_ref(),
            Some(
                sfm_place::Error::NoValidClosedLoop { .. }
                    | sfm_place::Error::StagesNotRanked { .. }
            )
        )
    }) {
        return 3;
    }
    if err
        .chain()
        .any(|e| matches!(e.downcast_ref(), Some(sfm_place::Error::Interrupted)))
    {
        return 130;
    }
    let bad_input = err.chain().any(|e| {
        e.downcast_ref::<sfm_place::Error>()
            .is_some_and(|e| e.is_bad_input())
    });
    if bad_input {
        2
    } else {
        1
    }
}

/// The error message for stderr: the chain of causes joined by `: ` (like anyhow's `{:#}`),
/// leaving out a cause whose text the message already contains (library errors such as
/// `Error::Io` print their source themselves).
pub fn message(err: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in err.chain() {
        // Library errors name parameters logically; the command line names the flag.
        let text = match cause.downcast_ref::<sfm_place::Error>() {
            Some(e) => sfm_place::config::describe(e),
            None => cause.to_string(),
        };
        if msg.contains(&text) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&text);
    }
    msg
}

/// What every command gets: the checked study and where its results go.
pub struct Context {
    /// The study after overrides and validation.
    pub study: Study,
    /// Output folder (`--out`, default `results/<study name>/`).
    pub out: PathBuf,
    /// `--quiet`: no progress or tables on stdout.
    pub quiet: bool,
}

impl Context {
    /// Loads the study (embedded one unless `--study`) with the command's overrides and
    /// checks what the command uses (`needs`). Warns on stderr when the mesh cannot have
    /// `mesh.elements` elements for the study's layout. Creates nothing on disk: a bad
    /// study leaves no output behind.
    pub fn new(
        global: &args::GlobalArgs,
        overrides: &Overrides,
        needs: Needs,
    ) -> anyhow::Result<Self> {
        let study = load_study_for(global.study.as_deref(), overrides, needs)?;
        Self::from_study(global, study, needs)
    }

    /// The context of an already checked study (checked for `needs`).
    pub fn from_study(
        global: &args::GlobalArgs,
        study: Study,
        needs: Needs,
    ) -> anyhow::Result<Self> {
        if needs.layout {
            for w in mesh_warnings(&study) {
                eprintln!("warning: {w}");
            }
        }
        let out = global
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("results").join(&study.name));
        Ok(Context {
            study,
            out,
            quiet: global.quiet,
        })
    }

    /// Creates the output folder and writes `study.resolved.toml` into it. Call once the
    /// command's inputs are known to be good, before writing results.
    pub fn prepare_output(&self) -> anyhow::Result<()> {
        self.prepare_output_queued()?
            .finish()
            .with_context(|| "writing the resolved study")?;
        Ok(())
    }

    /// As [`Context::prepare_output`], with `study.resolved.toml` put in place through a
    /// fresh commit queue, returned for the command's other files (its `finish` waits for
    /// them all).
    pub fn prepare_output_queued(&self) -> anyhow::Result<CommitQueue> {
        create_output_dir(&self.out)?;
        let commits = CommitQueue::new(&self.out)?;
        let path = self.out.join("study.resolved.toml");
        commits
            .write(&path, study_to_toml(&self.study).as_bytes())
            .with_context(|| "writing the resolved study")?;
        Ok(commits)
    }

    /// The checks before a closed-loop command (on stderr, also with `--quiet`): with
    /// `with_move`, the move's feasibility against the torque limit, and for each of
    /// `controllers` the design-time check of its sampled loop, with the key changes that
    /// make an unstable design stable on this arm ([`sfm_place::sim::design_check`]). Both
    /// are made on the study's layout; a layout that does not fit the arm skips them (the
    /// command itself names `placement.pairs` if it needs the layout).
    pub fn closed_loop_checks(&self, controllers: &[ControllerKind], with_move: bool) {
        let study = &self.study;
        let layout = &study.layout;
        if layout.validate(&study.arm, study.min_gap).is_err() {
            return;
        }
        if with_move {
            let mut solver = sfm_place::fe::ModalSolver::new();
            if let Ok(plant) = sfm_place::sim::plant_model(study, layout, &mut solver) {
                if let Some(w) = sfm_place::sim::move_check(study, &plant).warning() {
                    eprintln!("warning: {w}");
                }
            }
        }
        for &c in controllers {
            if !matches!(c, ControllerKind::Composite | ControllerKind::SmcPzt) {
                continue;
            }
            if let Ok(check) = sfm_place::sim::design_check(study, layout, c) {
                if let Some(w) = check.warning() {
                    eprintln!("warning: {w}");
                }
            }
        }
    }

    /// Prints `note: text` on stderr unless `--quiet` (the note is also in the command's
    /// JSON or report).
    pub fn note(&self, text: impl std::fmt::Display) {
        if !self.quiet {
            eprintln!("note: {text}");
        }
    }

    /// Prints a line unless `--quiet`.
    pub fn say(&self, text: impl std::fmt::Display) {
        if !self.quiet {
            outln!("{text}");
        }
    }
}

/// Writes formatted text to stdout. A closed pipe (`sfm-place … | head -1`) ends the
/// program quietly with status 0: the reader has all it wants. Another write error is
/// reported on stderr and ends it with status 1.
pub fn write_stdout(args: std::fmt::Arguments) {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: writing to stdout: {e}");
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn message_works() {
        let io = std::io::Error::other("disk full");
        let err = anyhow::Error::new(sfm_place::Error::io("out/modes.csv", io)).context("writing");
        // The I/O error already prints its source: it is not repeated.
        assert_eq!(super::message(&err), "writing: out/modes.csv: disk full");
    }
    #[test]
    fn clap_definition_works() {
        use clap::CommandFactory;
        super::args::Cli::command().debug_assert();
    }
}
