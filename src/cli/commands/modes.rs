//! `sfm-place modes`: natural frequencies and mode shapes of the arm with its pairs,
//! compared with the bare beam. Writes `modes.csv`, `mode_shapes.csv`, `modes.png` and
//! `study.resolved.toml` into the output folder.

use clap::{Args, ValueEnum};
use sfm_place::config::Needs;
use sfm_place::workflow::{FrequencyMethod, ModesReport};

use crate::cli::args::{GlobalArgs, StudyOverrideArgs};
use crate::cli::Context;

/// Flags of `modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Study overrides.
    #[command(flatten)]
    pub overrides: StudyOverrideArgs,
    /// How the frequencies are computed (the shapes always come from the FE model).
    #[arg(long, value_enum, default_value_t = MethodArg::Fe)]
    pub method: MethodArg,
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Finite elements (mesh.elements elements).
    Fe,
    /// Exact stepped-beam solution (transfer matrices, root-found on the frequency).
    Exact,
}

/// Runs `modes`.
pub fn run(global: &GlobalArgs, args: &ModesArgs) -> anyhow::Result<()> {
    let ctx = Context::new(global, &args.overrides.overrides(), Needs::MODES)?;
    let method = match args.method {
        MethodArg::Fe => FrequencyMethod::Fe,
        MethodArg::Exact => FrequencyMethod::Exact,
    };
    // Compute first: a failure leaves no output folder behind.
    let report = ModesReport::from_study(&ctx.study, method)?;
    ctx.prepare_output()?;
    report.write_files(&ctx.out)?;
    ctx.say(report.table());
    ctx.say(format!(
        "wrote modes.csv, mode_shapes.csv, {}study.resolved.toml to {}",
        if cfg!(feature = "plot") {
            "modes.png, "
        } else {
            ""
        },
        ctx.out.display()
    ));
    Ok(())
}
