//! `sfm-place simulate`: one closed-loop run of docs/simulation.md#scenario on the study's arm and layout
//! (optionally a second controller overlaid). Writes `simulation.csv`,
//! `simulation_compare.csv` (with `--compare`), `simulation.json`, `simulation.png` and
//! `study.resolved.toml`, and prints a metrics table.

use anyhow::Context as _;
use clap::{Args, ValueEnum};

use sfm_place::config::Needs;
use sfm_place::model::{ControllerKind, FastDesign, LqrPreset};
use sfm_place::workflow::{SimulateRequest, SimulationReport, MAX_ROWS};

use crate::cli::args::{ControllerArg, GlobalArgs, StudyOverrideArgs};
use crate::cli::Context;

/// `simulate --help` examples.
pub const EXAMPLES: &str = "\
Examples:
  sfm-place simulate                                  composite controller, reference arm
  sfm-place simulate --controller smc                 sliding mode on the torque only
  sfm-place simulate --compare smc --preset bryson    composite (Bryson weights) against smc
  sfm-place simulate --fast-design coupled --preset bryson --plant-modes 3
  sfm-place simulate --placement 0.0,0.04 --controller smc-pzt --brake
  sfm-place --out /tmp/run --study s.toml simulate --duration 3

Writes simulation.csv (columns t_s, theta_d_rad, theta_rad, theta_tip_rad, error_rad, s, psi,
tau_nm, tau_s_nm, tau_f_nm, u1_v … up_v, q1 … qn, w_tip_m, energy_j), simulation_compare.csv
with --compare, simulation.json (design matrices, gains, loop_spectral_radius, metrics),
simulation.png and study.resolved.toml. A loop spectral radius ≥ 1 (unstable sampled loop)
is warned about. Exit status: 0 success, 2 bad input (study or flags), 1 other failure.";

/// Flags of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Study overrides (placement, mesh, modes).
    #[command(flatten)]
    pub overrides: StudyOverrideArgs,
    /// Controller to run.
    #[arg(long, value_enum, default_value_t = ControllerArg::Composite)]
    pub controller: ControllerArg,
    /// A second controller, run on the same arm and overlaid in the plots
    /// (simulation_compare.csv).
    #[arg(long, value_enum, value_name = "CONTROLLER")]
    pub compare: Option<ControllerArg>,
    /// LQR weight preset (overrides control.lqr.preset).
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
    /// Model of the fast design (overrides control.lqr.fast_design).
    #[arg(long, value_enum)]
    pub fast_design: Option<FastDesignArg>,
    /// Simulated plant modes (overrides modes.plant; at least modes.count).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub plant_modes: Option<usize>,
    /// Lock the hub at the end of the move (sets simulation.brake = true).
    #[arg(long)]
    pub brake: bool,
    /// Simulated time in s (overrides simulation.duration).
    #[arg(long, value_name = "T", allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Most rows of simulation.csv: every k-th control sample is recorded so that at most
    /// ROWS are (plus the final state); metrics always use every sample and sub-step.
    #[arg(long, value_name = "ROWS", default_value_t = MAX_ROWS, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub rows: usize,
    /// PZT rate-feedback gain k_r in V s/rad (overrides control.pzt.rate_gain).
    #[arg(long, value_name = "K", allow_hyphen_values = true)]
    pub rate_gain: Option<f64>,
}

/// `--preset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// Q and R from control.lqr.q, r_torque, r_voltage.
    Paper,
    /// Bryson's rule from control.lqr.bryson_*.
    Bryson,
}

/// `--fast-design`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FastDesignArg {
    /// Fast model with the hub free (the published method).
    Decoupled,
    /// Linearised arm with the slow loop's linear part closed.
    Coupled,
}

impl SimulateArgs {
    /// The simulate-specific study keys of the flags.
    fn request(&self) -> SimulateRequest {
        SimulateRequest {
            preset: self.preset.map(|p| match p {
                PresetArg::Paper => LqrPreset::Paper,
                PresetArg::Bryson => LqrPreset::Bryson,
            }),
            fast_design: self.fast_design.map(|d| match d {
                FastDesignArg::Decoupled => FastDesign::Decoupled,
                FastDesignArg::Coupled => FastDesign::Coupled,
            }),
            plant_modes: self.plant_modes,
            brake: self.brake,
            duration: self.duration,
            rate_gain: self.rate_gain,
        }
    }
}

/// Runs `simulate`.
pub fn run(global: &GlobalArgs, args: &SimulateArgs) -> anyhow::Result<()> {
    let study = args
        .request()
        .load_study(global.study.as_deref(), &args.overrides.overrides())?;
    let ctx = Context::from_study(global, study, Needs::ALL)?;
    let controller = ControllerKind::from(args.controller);
    let compare = args.compare.map(ControllerKind::from);
    if let Some(note) = sfm_place::workflow::boundary_note(&ctx.study) {
        ctx.note(note);
    }
    // The move's feasibility is among the run's warnings; the design check comes first.
    let designs: Vec<ControllerKind> = std::iter::once(controller).chain(compare).collect();
    ctx.closed_loop_checks(&designs, false);
    // Compute first: a failure leaves no output folder behind.
    let report = SimulationReport::run(&ctx.study, controller, compare, args.rows)
        .with_context(|| format!("simulating `{controller}`"))?;
    ctx.prepare_output()?;
    report.write_files(&ctx.out)?;
    ctx.say(report.table());
    ctx.say(format!(
        "wrote simulation.csv, {}simulation.json, {}study.resolved.toml to {}",
        if compare.is_some() {
            "simulation_compare.csv, "
        } else {
            ""
        },
        if cfg!(feature = "plot") {
            "simulation.png, "
        } else {
            ""
        },
        ctx.out.display()
    ));
    Ok(())
}
