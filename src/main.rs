//! The `sfm-place` command line.

use std::process::ExitCode;

fn main() -> ExitCode {
    eprintln!("sfm-place: not yet wired");
    ExitCode::from(1)
}
