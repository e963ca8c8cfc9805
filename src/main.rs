//! The `sfm-place` command line. The binary is thin: parse the flags, run the command,
//! map the error to an exit status (0 success, 2 bad input, 1 other failure).

use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {}", cli::message(&err));
            ExitCode::from(cli::exit_status(&err))
        }
    }
}
