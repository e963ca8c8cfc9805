//! What each command uses of the study.

/// What a command uses of the study, so that it validates only that: a key the command
/// does not use never stops it. The arm, mesh, mode counts, damping and trajectory are
/// always checked; every key that is set must also hold a value of the right kind
/// (finite, positive, …) whatever the command.
///
/// # Examples
///
/// ```
/// use sfm_place::config::{parse_study, Needs};
/// // A 0.2 m beam: the reference layout (a pair at 0.255 m) does not fit, but a
/// // frequency sweep does not use a layout.
/// let raw = parse_study("[beam]\nlength = 0.2\n", "short.toml").unwrap();
/// assert!(raw.clone().resolve("short.toml", Needs::NONE).is_ok());
/// let err = raw.resolve("short.toml", Needs::ALL).unwrap_err().to_string();
/// assert!(err.contains("placement.pairs"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Needs {
    /// The study's own layout `placement.pairs` (simulate, modes).
    pub layout: bool,
    /// The closed-loop controller (`[control]`, Q and R of the fast LQR).
    pub controller: bool,
    /// The time simulation (`[simulation]`: step, initial state).
    pub simulation: bool,
}

impl Needs {
    /// Nothing beyond the arm and its modes (frequency sweeps and searches).
    pub const NONE: Needs = Needs {
        layout: false,
        controller: false,
        simulation: false,
    };
    /// Everything (simulate, the study pipeline).
    pub const ALL: Needs = Needs {
        layout: true,
        controller: true,
        simulation: true,
    };
    /// `modes`: the layout, no controller.
    pub const MODES: Needs = Needs {
        layout: true,
        controller: false,
        simulation: false,
    };

    /// A sweep or search: closed-loop criteria simulate the controlled arm; the layouts
    /// are the search's own.
    pub fn for_criteria(closed_loop: bool) -> Needs {
        Needs {
            layout: false,
            controller: closed_loop,
            simulation: closed_loop,
        }
    }
}
