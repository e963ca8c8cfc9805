//! One file per command. Each has an `Args` struct and a `run` function.

pub mod modes;
pub mod optimize;

use super::args::{Cli, Command};

/// Runs the parsed command.
pub fn dispatch(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Modes(args) => modes::run(&cli.global, args),
        Command::Optimize(args) => optimize::run(&cli.global, args),
    }
}
