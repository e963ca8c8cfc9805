//! The text of the study report: a [`Document`] built from a [`StudySummary`], read top to
//! bottom — headline findings, parameters and assumptions, modes, the one- and two-pair
//! sweeps, the trade-off between criteria, the optimisers, the closed-loop runs, the
//! sensitivity of the choice, and how the folder was made.

use super::document::Document;
use crate::output::{ClosedLoopRun, SensitivityRow, StudySummary, Tradeoff};
use crate::sim::check_loop;

/// `(a1, a2) m` with millimetre resolution.
fn layout(p: &[f64]) -> String {
    let parts: Vec<String> = p.iter().map(|v| format!("{v:.3}")).collect();
    format!("({}) m", parts.join(", "))
}

fn layout_bare(p: &[f64]) -> String {
    let parts: Vec<String> = p.iter().map(|v| format!("{v:.3}")).collect();
    parts.join(", ")
}

/// The rows of a table, one per item.
fn rows<I: IntoIterator>(items: I, row: impl FnMut(I::Item) -> Vec<String>) -> Vec<Vec<String>> {
    items.into_iter().map(row).collect()
}

/// A table header from its column names.
fn cols(names: &[&str]) -> Vec<String> {
    names.iter().map(|n| n.to_string()).collect()
}

/// The frequency columns of a study with `n` modes: `f1_hz` … `fn_hz`.
fn mode_columns(n: usize) -> Vec<String> {
    (1..=n).map(|k| format!("f{k}_hz")).collect()
}

/// The header cells `f1 (Hz)` … `fn (Hz)`.
fn mode_headers(n: usize) -> Vec<String> {
    (1..=n).map(|k| format!("f{k} (Hz)")).collect()
}

/// `f1 = 6.4 Hz, f2 = 47 Hz, …` for every value of `hz` (`sup` after each `f`).
fn list_hz(hz: &[f64], sup: &str) -> String {
    hz.iter()
        .enumerate()
        .map(|(k, v)| format!("f{}{sup} = {v:.4} Hz", k + 1))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The cells f1 … fn (Hz), `max_freq`, controllability and J_vib of one layout, `g` giving a
/// column's value.
fn grid_cells(n: usize, g: impl Fn(&str) -> f64) -> Vec<String> {
    mode_columns(n)
        .iter()
        .map(|c| format!("{:.4}", g(c)))
        .chain([
            format!("{:.5}", g("max_freq")),
            sci(g("controllability")),
            sci(g("j_vib")),
        ])
        .collect()
}

/// Header of [`grid_cells`] after `first`, then `last`.
fn grid_headers(first: &str, n: usize, last: &[&str]) -> Vec<String> {
    std::iter::once(first.to_string())
        .chain(mode_headers(n))
        .chain(["max_freq", "controllability", "J_vib (J s)"].map(String::from))
        .chain(last.iter().map(|s| s.to_string()))
        .collect()
}

fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4e}")
    } else {
        "–".into()
    }
}

/// A criterion's value: `max_freq` in fixed point, the others in exponent notation.
fn crit_value(criterion: &str, v: f64) -> String {
    if criterion == "max-freq" {
        format!("{v:.5}")
    } else {
        sci(v)
    }
}

fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{v:+.1} %")
    } else {
        "–".into()
    }
}

fn mm(v: f64) -> String {
    format!("{:.1}", v * 1e3)
}

/// What the trade-off says about frequency-based placement, in words.
fn verdict(t: &Tradeoff) -> String {
    let same = t.layout_distance_m < 5e-4;
    let mut s = if same {
        format!(
            "**The frequency-based optimum is also the closed-loop optimum**: the two-pair layout \
             with the highest `max_freq`, a = {}, is the one with the lowest vibration energy \
             (J_vib = {} J s).",
            layout(&t.max_freq_best.placement),
            sci(t.j_vib_best.value)
        )
    } else {
        format!(
            "**The frequency-based optimum is not the closed-loop optimum**: the highest \
             `max_freq` is at a = {} with J_vib = {} J s, the lowest J_vib at a = {} \
             (J_vib = {} J s): {} more vibration energy, layouts {} mm apart.",
            layout(&t.max_freq_best.placement),
            sci(t.j_vib_at_max_freq_best),
            layout(&t.j_vib_best.placement),
            sci(t.j_vib_best.value),
            pct(t.j_vib_loss_of_max_freq_best_percent),
            mm(t.layout_distance_m)
        )
    };
    if let (Some(j), Some(l)) = (t.rule_j_vib, t.rule_j_vib_loss_percent) {
        s.push_str(&format!(
            " The placement rule's layout has J_vib = {} J s, {} against the best.",
            sci(j),
            pct(l)
        ));
    }
    if let (Some(j), Some(l)) = (t.reference_j_vib, t.reference_j_vib_loss_percent) {
        s.push_str(&format!(
            " The study's own layout has J_vib = {} J s ({}).",
            sci(j),
            pct(l)
        ));
    }
    s
}

/// Whether one closed-loop run may be ranked in the text.
#[derive(Debug, Clone, PartialEq)]
enum RunStatus {
    /// The run may be compared.
    Valid,
    /// The run is not to be ranked, with the reason.
    Invalid(String),
}

/// The status of one run: the single place where the narrative reads per-run validity —
/// the run's own record (`rejected`: unstable loop or outside `[limits]`), and the
/// loop-health check of the sampled closed loop ([`check_loop`]) for a summary written
/// without one. Every comparison in the text follows it.
fn run_status(r: &ClosedLoopRun) -> RunStatus {
    if let Some(why) = &r.rejected {
        return RunStatus::Invalid(why.clone());
    }
    match check_loop(&r.metrics) {
        Ok(()) => RunStatus::Valid,
        Err(e) => RunStatus::Invalid(e.to_string()),
    }
}

/// Composite against SMC over the chosen layouts, in words; only layouts where both runs
/// are valid ([`run_status`]) are compared, the others are named as left out.
fn controller_verdict(s: &StudySummary) -> Option<String> {
    let all: Vec<(&ClosedLoopRun, &ClosedLoopRun)> = s
        .closed_loop
        .iter()
        .filter(|r| r.controller == "composite")
        .filter_map(|c| {
            s.closed_loop
                .iter()
                .find(|r| r.controller == "smc" && r.layout == c.layout)
                .map(|m| (c, m))
        })
        .collect();
    let (pairs, invalid): (Vec<_>, Vec<_>) = all
        .into_iter()
        .partition(|(c, m)| run_status(c) == RunStatus::Valid && run_status(m) == RunStatus::Valid);
    let left_out = if invalid.is_empty() {
        String::new()
    } else {
        format!(
            " Left out of the comparison (a run is not valid): {}.",
            invalid
                .iter()
                .map(|(c, m)| {
                    let why = [run_status(c), run_status(m)]
                        .into_iter()
                        .zip(["composite", "smc"])
                        .filter_map(|(st, n)| match st {
                            RunStatus::Invalid(e) => Some(format!("{n}: {e}")),
                            RunStatus::Valid => None,
                        })
                        .collect::<Vec<_>>()
                        .join("; ");
                    format!("{} ({why})", c.layout)
                })
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    if pairs.is_empty() {
        return (!left_out.is_empty())
            .then(|| format!("No layout has two valid runs to compare.{left_out}"));
    }
    let better = pairs
        .iter()
        .filter(|(c, m)| c.metrics.j_vib < m.metrics.j_vib)
        .count();
    let peak_u = pairs
        .iter()
        .map(|(c, _)| c.metrics.peak_voltage_v)
        .fold(0.0, f64::max);
    let limit = s.parameters.max_voltage_v;
    let mut t = format!(
        "The composite controller gives a lower J_vib than sliding mode alone at {better} of the {} chosen layouts.",
        pairs.len()
    );
    if peak_u < 0.01 * limit {
        t.push_str(&format!(
            " Its PZT voltages peak at {peak_u:.2e} V, {:.1e} of the {limit} V limit: with this \
             study's controller settings (`control.lqr`) the pairs hardly act, and the difference \
             between the two controllers comes from the hub torque.",
            peak_u / limit
        ));
    } else {
        t.push_str(&format!(
            " Its PZT voltages peak at {peak_u:.1} V (limit {limit} V)."
        ));
    }
    t.push_str(&left_out);
    Some(t)
}

/// The report of a study run.
pub fn document(s: &StudySummary) -> Document {
    let p = &s.parameters;
    let mut d = Document::new(format!(
        "PZT pair placement on the `{}` arm: the whole method in one run",
        s.study
    ));
    d.paragraph(format!(
        "Written by `{} {}` (`sfm-place study`{}) in {:.1} s on {} thread{}. Everything below \
         comes from the files in this folder; `summary.json` holds every number of this report.",
        s.software.name,
        s.software.version,
        if s.plan.quick { " --quick" } else { "" },
        s.wall_s,
        s.threads,
        if s.threads == 1 { "" } else { "s" }
    ));

    // --- Headline. ---
    d.heading(2, "Findings");
    let mut items = Vec::new();
    if !s.modes.patched_hz.is_empty() {
        items.push(format!(
            "Bare beam ({} root): {}. With the study's pairs at a = {}: {}.",
            s.modes.boundary,
            list_hz(&s.modes.bare_hz, "⁰"),
            layout(&s.modes.placement),
            list_hz(&s.modes.patched_hz, ""),
        ));
    }
    if let Some(r) = &s.one_pair.rule {
        items.push(format!(
            "One pair ({} mm grid): f1 peaks at a = {:.3} m ({:.4} Hz), the best interior maximum of f2 is at a = {:.3} m ({:.4} Hz); the **placement rule gives a = {}**{}.",
            mm(s.one_pair.step_m),
            r.f1_peak_m,
            r.f1_hz,
            r.f2_interior_maximum_m,
            r.f2_hz,
            layout(&r.placement),
            if r.feasible { "" } else { " (not feasible: the pairs overlap)" }
        ));
    }
    let higher: Vec<String> = (3..=s.parameters.modes)
        .filter_map(|k| {
            s.one_pair.best.get(&format!("f{k}_hz")).map(|b| {
                format!(
                    "f{k} is highest at a = {} ({:.4} Hz)",
                    layout(&b.placement),
                    b.value
                )
            })
        })
        .collect();
    if !higher.is_empty() {
        items.push(format!(
            "One pair, the higher modes of the study: {}.",
            higher.join("; ")
        ));
    }
    if let Some(t) = &s.tradeoff {
        items.push(format!(
            "Two pairs ({} mm grid, {} layouts, {} failed): best `max_freq` = {:.5} at a = {}; lowest J_vib = {} J s at a = {}.",
            mm(s.two_pair.step_m),
            s.two_pair.rows,
            s.two_pair.failed,
            t.max_freq_best.value,
            layout(&t.max_freq_best.placement),
            sci(t.j_vib_best.value),
            layout(&t.j_vib_best.placement)
        ));
        items.push(verdict(t));
    } else if let Some(b) = s.two_pair.best.get("max_freq") {
        items.push(format!(
            "Two pairs ({} mm grid, {} layouts): best `max_freq` = {:.5} at a = {}; no layout has a valid closed-loop run, so J_vib ranks none (see *Stages that could not rank*).",
            mm(s.two_pair.step_m),
            s.two_pair.rows,
            b.value,
            layout(&b.placement),
        ));
    }
    if !s.not_ranked.is_empty() {
        items.push(format!(
            "**Not every stage could rank**: {} had no valid closed-loop run; the frequency-based results stand.",
            s.not_ranked
                .iter()
                .map(|n| n.stage.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if let Some(f) = s.pareto.first() {
        items.push(format!(
            "Pareto set of (max `max_freq`, min J_vib): {} layout{}; adding the controllability index: {} layout{}.",
            f.layouts.len(),
            if f.layouts.len() == 1 { "" } else { "s" },
            s.pareto.get(1).map_or(0, |f| f.layouts.len()),
            if s.pareto.get(1).map_or(0, |f| f.layouts.len()) == 1 { "" } else { "s" },
        ));
    }
    if let Some(rho) = s.two_pair.rank_correlation.get("max_freq/j_vib").copied() {
        let per_mode: Vec<String> = (1..=s.parameters.modes)
            .filter_map(|k| {
                s.two_pair
                    .rank_correlation
                    .get(&format!("f{k}_hz/j_vib"))
                    .map(|r| format!("f{k} and J_vib {r:.3}"))
            })
            .collect();
        items.push(format!(
            "Over the grid, `max_freq` and J_vib have Spearman rank correlation {rho:.3}{}.",
            if per_mode.is_empty() {
                String::new()
            } else {
                format!("; {}", per_mode.join(", "))
            }
        ));
    }
    let comp = s.closed_loop.iter().find(|r| {
        (r.layout.contains("vibration-energy") || r.layout.contains("every criterion"))
            && r.controller == "composite"
    });
    let smc = comp.and_then(|c| {
        s.closed_loop
            .iter()
            .find(|r| r.layout == c.layout && r.controller == "smc")
    });
    let both_valid = |c: &ClosedLoopRun, m: &ClosedLoopRun| {
        run_status(c) == RunStatus::Valid && run_status(m) == RunStatus::Valid
    };
    let pair = match (comp, smc) {
        (Some(c), Some(m)) if both_valid(c, m) => Some((c, m)),
        _ => None,
    };
    if let Some((c, m)) = pair {
        items.push(format!(
            "At the J_vib optimum a = {}, the composite controller (fuzzy SMC + LQR on the modes with the PZT voltages) leaves J_vib = {} J s and a residual tip vibration of {:.3} mm, against {} J s and {:.3} mm with sliding mode on the hub alone ({} J_vib).",
            layout(&c.placement),
            sci(c.metrics.j_vib),
            1e3 * c.metrics.residual_tip_m,
            sci(m.metrics.j_vib),
            1e3 * m.metrics.residual_tip_m,
            pct(100.0 * (c.metrics.j_vib / m.metrics.j_vib - 1.0)),
        ));
    }
    if let Some(v) = controller_verdict(s) {
        items.push(v);
    }
    if s.sensitivity.len() > 1 {
        let worst_j = s
            .sensitivity
            .iter()
            .filter(|r| r.j_vib_best_shift_m.is_some())
            .max_by(|a, b| {
                let v = |r: &SensitivityRow| r.j_vib_best_shift_m.unwrap_or(0.0);
                v(a).total_cmp(&v(b))
            });
        let worst_f = s
            .sensitivity
            .iter()
            .max_by(|a, b| a.max_freq_best_shift_m.total_cmp(&b.max_freq_best_shift_m))
            .expect("rows");
        let moved = |v: f64, who: &str| {
            if v < 5e-4 {
                "stays within 0.5 mm".to_string()
            } else {
                format!("moves by up to {} mm ({who})", mm(v))
            }
        };
        let rule_moves: Vec<String> = s
            .sensitivity
            .iter()
            .skip(1)
            .filter(|r| match (&r.rule, &s.sensitivity[0].rule) {
                (Some(a), Some(b)) => crate::output::distance(a, b) >= 5e-4,
                (a, b) => a.is_some() != b.is_some(),
            })
            .map(|r| {
                format!(
                    "{}: {}",
                    r.variant,
                    r.rule.as_deref().map_or("none".into(), layout)
                )
            })
            .collect();
        items.push(format!(
            "Sensitivity ({} variants of d31, tip mass, damping, boundary): the J_vib optimum {}, the `max_freq` optimum {}; the placement rule's layout {}.",
            s.sensitivity.len() - 1,
            worst_j.map_or("has no valid closed-loop run to rank".to_string(), |w| moved(
                w.j_vib_best_shift_m.unwrap_or(0.0),
                &w.variant
            )),
            moved(worst_f.max_freq_best_shift_m, &worst_f.variant),
            if rule_moves.is_empty() {
                "does not move".to_string()
            } else {
                format!("moves with {}", rule_moves.join("; "))
            }
        ));
    }
    d.list(items);

    // --- Parameters. ---
    d.heading(2, "Parameters and assumptions");
    let zeta_note = if (p.controllability_zeta - p.damping_ratio).abs() > 1e-15 {
        "assumed: the index needs ζ > 0 (Gramian of an undamped model is unbounded)"
    } else {
        "the study's"
    };
    let trajectory = format!("{} → {}", p.theta0_rad, p.theta_end_rad);
    let move_note = format!("quintic rest-to-rest move in t_e = {} s", p.t_end_s);
    let step_note = format!("RK4 step {} s", p.step_s);
    // One row per line: quantity, value, unit, note.
    #[rustfmt::skip]
    let params: Vec<(&str, String, &str, &str)> = vec![
        ("beam length L", p.beam_length_m.to_string(), "m", ""),
        ("patch length L_p", p.patch_length_m.to_string(), "m", "one pair = two collocated patches"),
        ("d31", format!("{:.3e}", p.d31_m_per_v), "m/V", "sets the PZT moment per volt κ"),
        ("voltage limit", p.max_voltage_v.to_string(), "V", "PZT voltages saturate here"),
        ("torque limit", p.max_torque_nm.to_string(), "N m", "hub motor"),
        ("tip mass", p.tip_mass_kg.to_string(), "kg", ""),
        ("modal damping ζ", p.damping_ratio.to_string(), "–", "every mode, closed-loop runs"),
        ("ζ of the controllability index", p.controllability_zeta.to_string(), "–", zeta_note),
        ("root boundary (frequencies)", p.boundary.clone(), "–", "closed-loop model: clamped assumed modes with the hub angle as a coordinate, i.e. the free hub in the dynamics, whatever this key (docs/model.md#assumed-modes)"),
        ("FE mesh", p.elements.to_string(), "elements", "target count"),
        ("modes (controller, criteria)", p.modes.to_string(), "–", ""),
        ("modes (simulated plant)", p.plant_modes.to_string(), "–", ""),
        ("trajectory", trajectory, "rad", &move_note),
        ("simulated time", p.duration_s.to_string(), "s", &step_note),
        ("control rate", p.control_rate_hz.to_string(), "Hz", "zero-order hold"),
        ("least gap between pairs", p.min_gap_m.to_string(), "m", ""),
        ("the study's layout", layout_bare(&p.reference_placement), "m", "pair starts"),
    ];
    d.table(
        "Inputs of this run (the full study is in `study.resolved.toml`).",
        cols(&["quantity", "value", "unit", "note"]),
        params
            .into_iter()
            .map(|(k, v, u, note)| vec![k.to_string(), v, u.to_string(), note.to_string()])
            .collect(),
    );
    d.paragraph(
        "Criteria (docs/simulation.md#placement-criteria): `max_freq` = Σ_k w_k f_k / f_k⁰ with equal weights (maximise); \
         `controllability` = Hac–Liu index of the modal Gramian (maximise); `J_vib` = ∫ ½ (q'ᵀq' + qᵀKq) dt \
         over the closed-loop run of the composite controller (minimise); `J_res` the same \
         integral after the move (minimise). A layout whose sampled closed loop is unstable is \
         not ranked (it is marked failed in the sweep).",
    );

    // --- Modes. ---
    d.heading(2, "Modes of the arm");
    let mrows: Vec<Vec<String>> = s
        .modes
        .bare_hz
        .iter()
        .zip(&s.modes.patched_hz)
        .enumerate()
        .map(|(k, (b, f))| {
            vec![
                format!("{}", k + 1),
                format!("{b:.4}"),
                format!("{f:.4}"),
                format!("{:+.2}", 100.0 * (f / b - 1.0)),
            ]
        })
        .collect();
    d.table(
        format!(
            "Natural frequencies, {} root, bare beam against the study's pairs at a = {}.",
            s.modes.boundary,
            layout(&s.modes.placement)
        ),
        cols(&["mode", "bare f⁰ (Hz)", "with pairs f (Hz)", "change (%)"]),
        mrows,
    );
    d.figure(
        "modes/modes.png",
        "Mode shapes of the arm with the study's pairs (normalised to unit maximum; pair spans shaded).",
    );

    // --- One pair. ---
    d.heading(2, "One pair: where the frequencies peak");
    d.paragraph(format!(
        "A single pair is moved along the beam in {} mm steps ({} layouts, `sweep-1pair/`). \
         The reference study's rule puts the first pair where f1 peaks and the second at the \
         best interior local maximum of f2.",
        mm(s.one_pair.step_m),
        s.one_pair.rows
    ));
    d.figure(
        "sweep-1pair/sweep.png",
        "One pair: frequencies, `max_freq` and the closed-loop J_vib against the pair start a (bare beam dashed, local maxima marked, the rule's two starts dotted).",
    );
    let lm: Vec<String> = s
        .one_pair
        .local_maxima
        .iter()
        .map(|(k, v)| {
            format!(
                "`{k}`: local maxima at a = {} m",
                v.iter()
                    .map(|a| format!("{a:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .chain(s.one_pair.best.get("j_vib").map(|b| {
            format!(
                "`j_vib`: lowest at a = {:.3} m ({} J s)",
                b.placement[0],
                sci(b.value)
            )
        }))
        .collect();
    d.list(lm);

    // --- Two pairs. ---
    d.heading(2, "Two pairs: every criterion over the grid");
    d.paragraph(format!(
        "Every ordered, non-overlapping layout of two pairs with starts on a {} mm grid: {} \
         layouts, each with an FE modal solve, the controllability index and a closed-loop \
         run of the composite controller ({:.1} s, `sweep-2pair/`).",
        mm(s.two_pair.step_m),
        s.two_pair.rows,
        s.two_pair.wall_s
    ));
    let n_modes = s.parameters.modes;
    let order: Vec<String> = mode_columns(n_modes)
        .into_iter()
        .chain(
            ["max_freq", "controllability", "j_vib", "j_res"]
                .iter()
                .map(|c| c.to_string()),
        )
        .collect();
    let brows: Vec<Vec<String>> = order
        .iter()
        .filter_map(|c| s.two_pair.best.get(c).map(|b| (c, b)))
        .map(|(c, b)| {
            vec![
                format!("`{c}`"),
                if c.starts_with("j_") { "min" } else { "max" }.to_string(),
                layout_bare(&b.placement),
                if c.ends_with("_hz") {
                    format!("{:.4}", b.value)
                } else if c == "max_freq" {
                    format!("{:.5}", b.value)
                } else {
                    sci(b.value)
                },
            ]
        })
        .collect();
    d.table(
        "Best two-pair layout of the grid per column.",
        cols(&["column", "sense", "a1, a2 (m)", "value"]),
        brows,
    );
    if !s.two_pair.named.is_empty() {
        let nrows = rows(&s.two_pair.named, |(n, v)| {
            let g = |c: &str| v.get(c).copied().unwrap_or(f64::NAN);
            let name = if n == "reference" {
                "study's layout"
            } else {
                "placement rule"
            };
            let mut row = vec![name.to_string()];
            row.extend(grid_cells(n_modes, g));
            row.push(sci(g("j_res")));
            row
        });
        d.table(
            "The study's layout and the placement rule's on the same grid.",
            grid_headers("layout", n_modes, &["J_res (J s)"]),
            nrows,
        );
    }
    for k in 1..=n_modes {
        d.figure(
            format!("sweep-2pair/sweep_f{k}.png"),
            if k == 1 {
                "f1 over the two pair starts (blank: the pairs overlap).".to_string()
            } else {
                format!("f{k} over the two pair starts.")
            },
        );
    }
    for (file, caption) in [
        ("sweep_j_vib.png", "Closed-loop vibration energy J_vib of the composite controller over the two pair starts."),
        ("sweep_controllability.png", "Hac–Liu controllability index over the two pair starts."),
    ] {
        d.figure(format!("sweep-2pair/{file}"), caption);
    }

    // --- Trade-off. ---
    d.heading(
        2,
        "Trade-off: frequency against closed-loop vibration energy",
    );
    d.paragraph(s.tradeoff.as_ref().map_or_else(
        || {
            "No two-pair layout has a valid closed-loop run, so the frequency criterion cannot \
             be weighed against J_vib (see *Stages that could not rank*)."
                .to_string()
        },
        verdict,
    ));
    let rc = &s.two_pair.rank_correlation;
    let per_mode: Vec<(usize, f64)> = (1..=n_modes)
        .filter_map(|k| rc.get(&format!("f{k}_hz/j_vib")).map(|r| (k, *r)))
        .collect();
    if per_mode.len() >= 2 {
        let &(closer, c) = per_mode
            .iter()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .expect("two or more modes");
        let others: Vec<String> = per_mode
            .iter()
            .filter(|(k, _)| *k != closer)
            .map(|(k, r)| format!("f{k} (ρ = {r:.3})"))
            .collect();
        d.paragraph(format!(
            "Why: over the grid, J_vib follows f{closer} (Spearman ρ = {c:.3}) more closely \
             than {}. A layout that stiffens the f{closer} mode lowers the vibration energy of \
             the move.{}",
            others.join(", "),
            if closer == 1 {
                " The placement rule puts the second pair at the interior maximum of f2, \
                 which costs f1 and therefore J_vib."
            } else {
                ""
            }
        ));
    }
    // Drawn only when J_vib ranks some layout (else the front is max_freq against
    // controllability, in the table below).
    if s.pareto
        .first()
        .is_some_and(|f| f.objectives.iter().any(|o| o.0 == "j_vib"))
    {
        d.figure(
            "pareto.png",
            "Every two-pair layout of the grid: `max_freq` against J_vib, coloured by the controllability index; the Pareto set ringed.",
        );
    }
    for f in &s.pareto {
        let frows = rows(&f.layouts, |l| {
            let g = |c: &str| l.values.get(c).copied().unwrap_or(f64::NAN);
            let mut row = vec![layout_bare(&l.placement)];
            row.extend(grid_cells(n_modes, g));
            row
        });
        d.table(
            format!(
                "Pareto set of ({}) over the grid: {} non-dominated layout{}.",
                f.objectives
                    .iter()
                    .map(|(n, s)| format!("{s} `{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                f.layouts.len(),
                if f.layouts.len() == 1 { "" } else { "s" }
            ),
            grid_headers("a1, a2 (m)", n_modes, &[]),
            frows,
        );
    }
    let crows: Vec<Vec<String>> = s
        .two_pair
        .rank_correlation
        .iter()
        .map(|(k, v)| vec![format!("`{}`", k.replace('/', "` – `")), format!("{v:.3}")])
        .collect();
    d.table(
        "Spearman rank correlation between columns over the grid (−1: one rises exactly as the other falls).",
        cols(&["columns", "ρ"]),
        crows,
    );

    // --- Optimisers. ---
    d.heading(2, "Optimisers under each criterion");
    d.paragraph(format!(
        "Each criterion is searched again by the optimiser of `sfm-place optimize --method grid`: \
         a coarse {} mm grid, then Nelder–Mead from its best layout on the feasible \
         reparametrisation of two pairs (docs/simulation.md#optimisers; placement resolution 0.1 mm, so the refined \
         layout may lie between grid points). Its result is compared with the best of the {} mm \
         sweep above.",
        mm(s.plan.optimise_grid_step_m),
        mm(s.two_pair.step_m)
    ));
    let orows = rows(&s.optimise, |o| {
        vec![
            format!("`{}`", o.criterion),
            o.sense.clone(),
            layout_bare(&o.best.placement),
            crit_value(&o.criterion, o.best.value),
            o.grid_best
                .as_ref()
                .map_or("–".into(), |g| layout_bare(&g.placement)),
            o.grid_best
                .as_ref()
                .map_or("–".into(), |g| crit_value(&o.criterion, g.value)),
            format!("{}", o.evaluations),
            format!("{:.1}", o.wall_s),
        ]
    });
    d.table(
        "Optimiser best against grid best (`optimize.csv`).",
        cols(&[
            "criterion",
            "sense",
            "optimiser a1, a2 (m)",
            "value",
            "grid a1, a2 (m)",
            "grid value",
            "evaluations",
            "time (s)",
        ]),
        orows,
    );

    // --- Closed loop. ---
    d.heading(2, "Closed loop: composite controller against sliding mode");
    d.paragraph(
        "Each chosen layout is run with the composite controller (fuzzy sliding mode on the hub \
         torque plus a discrete LQR on the modes driving the hub torque and the PZT voltages) and \
         with the sliding-mode hub torque alone (`smc`, PZT voltages zero). Layouts within 0.5 mm \
         of each other are one row (names joined by `=`).",
    );
    let lrows = rows(&s.closed_loop, |r| {
        let m = &r.metrics;
        vec![
            r.layout.clone(),
            layout_bare(&r.placement),
            r.controller.clone(),
            sci(m.j_vib),
            sci(m.j_res),
            format!("{:.3}", 1e3 * m.rms_error_rad),
            format!("{:.3}", 1e3 * m.residual_tip_m),
            format!("{:.3}", m.settling_time_s),
            format!("{:.2}", m.peak_torque_nm),
            if m.peak_voltage_v.abs() < f64::MIN_POSITIVE {
                "0".into()
            } else {
                format!("{:.2e}", m.peak_voltage_v)
            },
            if r.rejected.is_some() {
                "rejected".into()
            } else {
                "ok".into()
            },
        ]
    });
    d.table(
        "Closed-loop metrics (`closed_loop.csv`): J in J s, RMS tracking error in mrad, residual tip vibration (max |w_L| after the move) in mm, 2 % settling time of the tip after the move in s, peak torque in N m, peak voltage in V.",
        cols(&["layout", "a1, a2 (m)", "controller", "J_vib", "J_res", "RMS error", "residual tip", "settling", "peak τ", "peak U", "validity"]),
        lrows,
    );
    if let Some(v) = controller_verdict(s) {
        d.paragraph(v);
    }
    let drawn = !s
        .not_ranked
        .iter()
        .any(|n| n.stage.ends_with("simulation.png"));
    if let Some(c) = comp.filter(|_| drawn) {
        d.figure(
            "simulation.png",
            format!(
                "The move at the J_vib optimum a = {} (as `sfm-place simulate --compare smc` draws it): composite controller solid, SMC alone dashed — switching gain, torques, PZT voltages, hub and tip angles, tracking error, modal coordinates, tip deflection, mechanical energy, and the surface strain along the beam over time.",
                layout(&c.placement)
            ),
        );
    }

    // --- Sensitivity. ---
    d.heading(2, "Sensitivity of the chosen layout");
    d.paragraph(format!(
        "One input changed at a time; for each variant the placement rule is re-read from a \
         one-pair scan ({} mm), the `max_freq` optimum is a grid search on {} mm refined by \
         Nelder–Mead, the J_vib optimum a grid search on {} mm refined by Nelder–Mead. The \
         closed-loop model uses clamped modes whatever the boundary of the frequency model, so \
         the boundary variant moves the frequency-based choices only.",
        mm(s.plan.one_pair_step_m),
        mm(s.plan.two_pair_step_m),
        mm(s.plan.sensitivity_step_m)
    ));
    let srows = rows(&s.sensitivity, |r| {
        vec![
            r.variant.clone(),
            r.rule.as_deref().map_or("–".into(), |p| {
                format!(
                    "{}{}",
                    layout_bare(p),
                    if r.rule_feasible { "" } else { " (overlap)" }
                )
            }),
            layout_bare(&r.max_freq_best.placement),
            format!("{:.5}", r.max_freq_best.value),
            r.j_vib_best
                .as_ref()
                .map_or("–".into(), |p| layout_bare(&p.placement)),
            r.j_vib_best.as_ref().map_or("–".into(), |p| sci(p.value)),
            match (&r.j_vib_best, r.j_vib_at_max_freq_best) {
                (Some(p), Some(j)) => pct(100.0 * (j / p.value - 1.0)),
                _ => "–".into(),
            },
            match (&r.j_vib_best, r.j_vib_at_rule) {
                (Some(p), Some(j)) => pct(100.0 * (j / p.value - 1.0)),
                _ => "–".into(),
            },
            format!(
                "{} / {}",
                mm(r.max_freq_best_shift_m),
                r.j_vib_best_shift_m.map_or("–".into(), mm)
            ),
        ]
    });
    d.table(
        "Chosen layouts per variant (`sensitivity.csv`). ΔJ_vib: extra vibration energy of the `max_freq` optimum and of the rule's layout over the J_vib optimum; shift: largest change of a pair start of the `max_freq` / J_vib optimum against the first row.",
        cols(&["variant", "rule a (m)", "max_freq opt. a (m)", "max_freq", "J_vib opt. a (m)", "J_vib (J s)", "ΔJ_vib max_freq opt.", "ΔJ_vib rule", "shift (mm)"]),
        srows,
    );

    // --- What could not be ranked. ---
    if !s.not_ranked.is_empty() {
        d.heading(2, "Stages that could not rank");
        d.paragraph(
            "These stages (or criteria) had no valid closed-loop run, so they rank no layout; \
             the stages after them ran on what they could (frequencies, `max_freq`, \
             controllability). The study exits with status 3.",
        );
        let nrows = rows(&s.not_ranked, |n| {
            vec![n.stage.clone(), n.reason.clone(), n.advice.clone()]
        });
        d.table(
            "Stages without a valid closed-loop run (`summary.json` `not_ranked`).",
            cols(&["stage", "cause", "what to change"]),
            nrows,
        );
    }
    if !s.rejected.is_empty() {
        d.heading(2, "Rejected candidates");
        d.paragraph(
            "Closed-loop runs that are never ranked: an unstable sampled loop (`closed loop \
             failed`) or a run outside the physical limits of `[limits]` (`invalid`). Their \
             frequency columns are kept.",
        );
        let rrows = rows(&s.rejected, |r| {
            let (a, why) = r
                .examples
                .first()
                .map_or(("–".to_string(), String::new()), |(p, w)| {
                    (layout_bare(p), w.clone())
                });
            vec![
                r.stage.clone(),
                r.controller.clone(),
                format!("{} of {}", r.rejected, r.of),
                a,
                why,
            ]
        });
        d.table(
            "Rejected closed-loop candidates per stage (`summary.json` `rejected`, with up to three examples each): the first one and its reason.",
            cols(&["stage", "controller", "rejected", "first a (m)", "reason"]),
            rrows,
        );
    }

    // --- Reproduction. ---
    d.heading(2, "How this folder was made");
    d.code(s.command.clone());
    let trows: Vec<Vec<String>> = s
        .stage_seconds
        .iter()
        .map(|(k, v)| vec![k.clone(), format!("{v:.1}")])
        .chain(std::iter::once(vec![
            "**total**".to_string(),
            format!("{:.1}", s.wall_s),
        ]))
        .collect();
    d.table(
        "Wall time per stage (s); the machine may have been shared.",
        cols(&["stage", "time (s)"]),
        trows,
    );
    d.list([
        "`modes/`: `modes.csv`, `mode_shapes.csv`, `modes.png` of the study's layout.",
        "`sweep-1pair/`, `sweep-2pair/`: `sweep.csv` (every layout), `sweep.json` (best, local maxima, rule, mode identity), maps; each as `sfm-place sweep` writes them.",
        "`pareto.csv`: the Pareto set of (`max_freq`, J_vib, controllability); `pareto.png`.",
        "`optimize.csv`, `closed_loop.csv`, `sensitivity.csv`; `simulation.png` (the `simulate` figure at the J_vib optimum).",
        "`summary.json`: every number of this report; `study.resolved.toml`: the study used.",
    ]);
    d
}
