//! One file per command. Each has an `Args` struct and a `run` function.

pub mod merge;
pub mod modes;
pub mod optimize;
pub mod simulate;
pub mod study;
pub mod sweep;

use super::args::{Cli, Command};

/// Runs the parsed command.
pub fn dispatch(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Modes(args) => modes::run(&cli.global, args),
        Command::Sweep(args) => sweep::run(&cli.global, args),
        Command::Merge(args) => merge::run(&cli.global, args),
        Command::Optimize(args) => optimize::run(&cli.global, args),
        Command::Simulate(args) => simulate::run(&cli.global, args),
        Command::Study(args) => study::run(&cli.global, args),
    }
}
