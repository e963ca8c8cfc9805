//! The `sfm-place` command line. The binary is thin: parse the flags, run the command,
//! map the error to an exit status (0 success, 2 bad input, 1 other failure).

use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(err) => {
            // Several study errors come one per line: each gets its own prefix.
            for line in cli::message(&err).lines() {
                eprintln!("error: {line}");
            }
            ExitCode::from(cli::exit_status(&err))
        }
    }
}
