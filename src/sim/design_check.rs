//! The design-time check of a controller before any run: the spectral radius of its
//! linearised sampled loop at rest on one layout ([`sampled_loop`], full-state feedback,
//! the study's drives), and — when that radius is ≥ 1, so every run of the design would
//! fail the loop check — which single change of a study key makes it stable on this arm.
//!
//! The changes tried are the ones that act on the sampled loop: the Bryson-scaled LQR
//! weights instead of the published ones (`control.lqr.preset = "bryson"`), or Bryson
//! weights 10 and 100 times lighter (`control.lqr.bryson_scale`), a two and four times
//! faster control rate (`simulation.control_rate`), and for `smc-pzt` a rate gain 2, 10,
//! 100, 1000 and 10000 times smaller (`control.pzt.rate_gain`). Each is checked by
//! computing the radius again with it; of each family the smallest change that brings it
//! below 1 is advised.

use crate::control::{sampled_loop, Feedback, Reference};
use crate::error::Result;
use crate::fe::ModalSolver;
use crate::model::{ControllerKind, Layout, LqrPreset, Study};

use super::evaluation::{build_controller, plant_model};

/// The outcome of [`design_check`].
#[derive(Debug, Clone, PartialEq)]
pub struct DesignCheck {
    /// The controller checked.
    pub controller: ControllerKind,
    /// Spectral radius of its linearised sampled loop at rest (< 1: stable).
    pub radius: f64,
    /// When unstable: the single changes (`key = value`) that make it stable, with the
    /// radius each gives; empty when stable or when none does.
    pub fixes: Vec<(String, f64)>,
}

impl DesignCheck {
    /// True when the sampled loop is stable at rest (radius < 1).
    pub fn is_stable(&self) -> bool {
        self.radius < 1.0
    }

    /// The advice for an unstable design, `None` when stable.
    pub fn warning(&self) -> Option<String> {
        if self.is_stable() {
            return None;
        }
        let head = format!(
            "the {} design's sampled loop is unstable on the study's layout (spectral radius \
             {:.6} ≥ 1): every run would fail the loop check",
            self.controller, self.radius
        );
        Some(if self.fixes.is_empty() {
            format!(
                "{head}; none of `control.lqr.preset = \"bryson\"`, a smaller \
                 `control.lqr.bryson_scale`, a faster `simulation.control_rate` or a smaller \
                 `control.pzt.rate_gain` alone makes it stable on this arm"
            )
        } else {
            let fixes: Vec<String> = self
                .fixes
                .iter()
                .map(|(k, r)| format!("`{k}` (radius {r:.6})"))
                .collect();
            format!(
                "{head}; on this arm each of these makes it stable: {}",
                fixes.join(", ")
            )
        })
    }
}

/// The sampled-loop radius of `controller` of `study` on `layout` (full-state feedback,
/// the study's drives, at rest at the end of the move).
///
/// Errors: the FE modes, the design or the loop matrix fail.
pub fn loop_radius(
    study: &Study,
    layout: &Layout,
    controller: ControllerKind,
    solver: &mut ModalSolver,
) -> Result<f64> {
    let plant = plant_model(study, layout, solver)?;
    let mut c = build_controller(controller, study, &plant)?;
    let period = 1.0 / study.simulation.control_rate;
    let rest = Reference {
        angle: study.trajectory.theta_end,
        rate: 0.0,
        accel: 0.0,
    };
    let t = study.trajectory.t_end.max(0.0) + period;
    Ok(sampled_loop(
        &plant,
        c.as_mut(),
        rest,
        t,
        period,
        &study.drives,
        Feedback::State,
    )?
    .radius)
}

/// Checks `controller` of `study` on `layout` before any run (see the module docs).
///
/// Errors: as [`loop_radius`] for the study itself (a failing variant is skipped).
pub fn design_check(
    study: &Study,
    layout: &Layout,
    controller: ControllerKind,
) -> Result<DesignCheck> {
    let mut solver = ModalSolver::new();
    let radius = loop_radius(study, layout, controller, &mut solver)?;
    let mut fixes = Vec::new();
    if radius >= 1.0 {
        for family in variants(study, controller) {
            for (key, variant) in family {
                if let Ok(r) = loop_radius(&variant, layout, controller, &mut solver) {
                    if r < 1.0 {
                        fixes.push((key, r));
                        break;
                    }
                }
            }
        }
    }
    Ok(DesignCheck {
        controller,
        radius,
        fixes,
    })
}

/// The single-key changes tried by [`design_check`], each with its study, in families
/// ordered from the smallest change to the largest: only the first of a family that
/// makes the loop stable is advised.
fn variants(study: &Study, controller: ControllerKind) -> Vec<Vec<(String, Study)>> {
    let mut out = Vec::new();
    let with = |f: &dyn Fn(&mut Study)| {
        let mut s = study.clone();
        f(&mut s);
        s
    };
    if controller == ControllerKind::Composite {
        if study.control.lqr.preset == LqrPreset::Paper {
            out.push(vec![(
                "control.lqr.preset = \"bryson\"".to_string(),
                with(&|s| s.control.lqr.preset = LqrPreset::Bryson),
            )]);
        } else {
            let scales = [10.0, 100.0].map(|k| {
                let v = study.control.lqr.bryson_scale / k;
                (
                    format!("control.lqr.bryson_scale = {v}"),
                    with(&|s| s.control.lqr.bryson_scale = v),
                )
            });
            out.push(scales.to_vec());
        }
    }
    let rates = [2.0, 4.0].map(|k| {
        let rate = k * study.simulation.control_rate;
        (
            format!("simulation.control_rate = {rate}"),
            with(&|s| s.simulation.control_rate = rate),
        )
    });
    out.push(rates.to_vec());
    if controller == ControllerKind::SmcPzt {
        let gains = [2.0, 10.0, 100.0, 1000.0, 10000.0].map(|k| {
            let g = study.control.pzt.rate_gain / k;
            (
                format!("control.pzt.rate_gain = {g}"),
                with(&|s| s.control.pzt.rate_gain = g),
            )
        });
        out.push(gains.to_vec());
    }
    out
}
