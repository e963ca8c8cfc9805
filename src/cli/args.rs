//! Flags and subcommands (clap derive).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use sfm_place::config::Overrides;
use sfm_place::model::{Boundary, ControllerKind, FeedbackKind};

use super::commands;

const EXAMPLES: &str = "\
Examples:
  sfm-place modes                                natural frequencies of the reference arm
  sfm-place modes --placement 0.1,0.3 --modes 4  another layout, four modes
  sfm-place modes --placement none               the bare beam
  sfm-place --study studies/paper.toml --out /tmp/run modes --boundary hub

Without --study the embedded reference study (studies/paper.toml) is used. Results go to
--out (default results/<study name>/), with the study actually used in study.resolved.toml.
Exit status: 0 success, 2 bad input (study or flags), 3 no valid closed-loop run (sweep,
optimize: every candidate's closed loop failed or is outside [limits]; study: a stage could
not rank for that reason, the other stages ran; files written, stderr names the keys to
change), 1 other failure.";

/// Placement of piezoelectric actuator pairs on a single flexible manipulator.
#[derive(Debug, Parser)]
#[command(name = "sfm-place", version, about, after_help = EXAMPLES)]
pub struct Cli {
    /// Flags shared by every command.
    #[command(flatten)]
    pub global: GlobalArgs,
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Flags shared by every command.
#[derive(Debug, Args)]
pub struct GlobalArgs {
    /// Study file (TOML); default: the embedded reference study.
    #[arg(long, global = true, value_name = "FILE")]
    pub study: Option<PathBuf>,
    /// Output folder; default: results/<study name>/.
    #[arg(long, global = true, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print only errors and warnings: no progress bars, notes or summaries.
    #[arg(long, short, global = true)]
    pub quiet: bool,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Natural frequencies and mode shapes of the arm with its pairs (modes.csv,
    /// mode_shapes.csv, modes.png).
    #[command(after_help = EXAMPLES)]
    Modes(commands::modes::ModesArgs),
    /// Exhaustive sweep of the pair starts over a grid (sweep.csv, sweep.json, plots).
    #[command(after_help = SWEEP_EXAMPLES)]
    Sweep(commands::sweep::SweepArgs),
    /// Join the shards of a sweep into sweep.csv, sweep.json and the plots.
    #[command(after_help = SWEEP_EXAMPLES)]
    Merge(commands::merge::MergeArgs),
    /// Search the pair layout that optimises one criterion (optimize.json, optimize.png,
    /// optimize_map.png, optimize.journal.csv for --resume).
    #[command(after_help = OPTIMIZE_EXAMPLES)]
    Optimize(commands::optimize::OptimizeArgs),
    /// Closed-loop run of a controller on the arm (simulation.csv, simulation.json,
    /// simulation.png; --compare overlays a second controller).
    #[command(after_help = commands::simulate::EXAMPLES)]
    Simulate(commands::simulate::SimulateArgs),
    /// The whole method on one study into one folder: modes, sweeps, Pareto set,
    /// optimisers, closed-loop runs, sensitivity, report.md and report.html (default
    /// folder results/<study name>/study/).
    #[command(after_help = STUDY_EXAMPLES)]
    Study(commands::study::StudyArgs),
}

const SWEEP_EXAMPLES: &str = "\
Examples:
  sfm-place sweep --pairs 1 --step 1mm           f1, f2 against the start of one pair
  sfm-place sweep --pairs 2                      two pairs on a 5 mm grid, heat maps
  sfm-place sweep --pairs 2 --criteria max-freq,controllability --study s.toml
  sfm-place sweep --pairs 2 --step 1mm --resume  continue an interrupted sweep
  sfm-place --out r sweep --pairs 2 --shard 3/8  one of eight slices (e.g. a job array)
  sfm-place --out r merge r/sweep.shard-*-of-8.csv

Ctrl-C stops a sweep with the finished rows saved (exit status 130); --resume continues.";

const STUDY_EXAMPLES: &str = "\
Examples:
  sfm-place study                                  the reference study into results/paper/study/
  sfm-place --out results/paper/study study        regenerate the committed report
  sfm-place study --quick --out /tmp/quick         coarse grids, about 20 s
  sfm-place study --study studies/paper-brake.toml the whole chain on another study

Writes report.md, report.html (figures inlined), summary.json, the CSV files and the
figures of every stage.";

const OPTIMIZE_EXAMPLES: &str = "\
Examples:
  sfm-place optimize --criterion max-freq                       two pairs, Nelder–Mead, 4 starts
  sfm-place optimize --criterion max-freq --pairs 3 --method pso --seed 7
  sfm-place optimize --criterion residual-vibration --pairs 1 --controller smc
  sfm-place optimize --criterion controllability --study studies/paper-damped.toml
  sfm-place optimize --criterion max-freq --method grid --step 1mm
  sfm-place optimize --criterion vibration-energy --resume      continue an interrupted search

Ctrl-C stops a search with the finished evaluations in optimize.journal.csv; --resume
continues it.";

/// Controller of a closed-loop run or criterion (`--controller`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// Fuzzy sliding-mode hub torque plus LQR on the modes (torque and PZT voltages).
    Composite,
    /// The sliding-mode hub torque alone.
    Smc,
    /// Sliding-mode torque plus collocated PZT rate feedback.
    #[value(name = "smc-pzt")]
    SmcPzt,
    /// No control (τ = U = 0).
    None,
}

impl From<ControllerArg> for ControllerKind {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::Composite => ControllerKind::Composite,
            ControllerArg::Smc => ControllerKind::Smc,
            ControllerArg::SmcPzt => ControllerKind::SmcPzt,
            ControllerArg::None => ControllerKind::None,
        }
    }
}

/// Root boundary condition (`--boundary`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BoundaryArg {
    /// The hub is held: w(0) = w'(0) = 0.
    Clamped,
    /// The hub turns freely (hub angle as a degree of freedom).
    Hub,
}

impl From<BoundaryArg> for Boundary {
    fn from(b: BoundaryArg) -> Self {
        match b {
            BoundaryArg::Clamped => Boundary::Clamped,
            BoundaryArg::Hub => Boundary::Hub,
        }
    }
}

/// Flags that override study keys; flatten into a command's `Args`.
#[derive(Debug, Clone, Args)]
pub struct StudyOverrideArgs {
    /// Pair starts a1,a2,… in m (overrides placement.pairs); `none` for the bare beam.
    #[arg(long, value_name = "A1,A2,…", value_parser = parse_placement, allow_hyphen_values = true)]
    pub placement: Option<Placement>,
    /// Target number of beam elements (overrides mesh.elements).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub elements: Option<usize>,
    /// Root boundary condition (overrides mesh.boundary).
    #[arg(long, value_enum)]
    pub boundary: Option<BoundaryArg>,
    /// Number of modes (overrides modes.count; modes.plant is raised to at least N).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub modes: Option<usize>,
    /// What the controller reads: the plant state or the sensors' estimates (overrides
    /// control.feedback).
    #[arg(long, value_enum)]
    pub feedback: Option<FeedbackArg>,
}

/// What the controller reads (`--feedback`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FeedbackArg {
    /// The exact plant state.
    State,
    /// Encoder angle and Kalman estimates from the [sensors].
    Output,
}

impl From<FeedbackArg> for FeedbackKind {
    fn from(f: FeedbackArg) -> Self {
        match f {
            FeedbackArg::State => FeedbackKind::State,
            FeedbackArg::Output => FeedbackKind::Output,
        }
    }
}

impl StudyOverrideArgs {
    /// The overrides for the study loader.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            placement: self.placement.clone().map(|p| p.0),
            elements: self.elements,
            boundary: self.boundary.map(Boundary::from),
            modes: self.modes,
            feedback: self.feedback.map(FeedbackKind::from),
        }
    }
}

/// Pair starts parsed from `--placement` (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Placement(pub Vec<f64>);

/// Parses `a1,a2,…` (m); `none` or an empty string is the bare beam. Values must be
/// finite; whether they fit on the beam is checked with the study.
pub fn parse_placement(s: &str) -> Result<Placement, String> {
    let t = s.trim();
    if t.is_empty() || t.eq_ignore_ascii_case("none") {
        return Ok(Placement(Vec::new()));
    }
    t.split(',')
        .map(|p| {
            let p = p.trim();
            match p.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(v) => Err(format!("pair start `{p}` = {v} is not a finite number")),
                Err(_) => Err(format!(
                    "`{p}` is not a number; expected pair starts in m separated by commas, e.g. 0.0,0.255"
                )),
            }
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Placement)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_placement_works() {
        assert_eq!(parse_placement("0.0, 0.255").unwrap().0, vec![0.0, 0.255]);
        assert!(parse_placement("none").unwrap().0.is_empty());
        assert!(parse_placement("").unwrap().0.is_empty());
        assert_eq!(parse_placement("-0.1").unwrap().0, vec![-0.1]);
    }

    #[test]
    fn parse_placement_captures_errors() {
        assert!(parse_placement("0.0,abc").unwrap_err().contains("`abc`"));
        assert!(parse_placement("0.0,,0.2").is_err());
        assert!(parse_placement("nan").is_err());
        assert!(parse_placement("inf").is_err());
    }
}
