//! Energy conservation of the nonlinear rigid–flexible model (docs/model.md, *Energy*).
//!
//! With τ = U = 0 and ζ = 0 the energy `E = ½ [θ' q']ᵀ M(q) [θ' q'] + ½ qᵀ K q` is
//! conserved. Free motion from q(0) = [0.001, 0], θ'(0) = 0.5 rad/s, RK4 at h = 1e-4 s
//! over 3 s (30 000 steps). RK4's energy error per step is O(h⁵ ω⁵ E): with ω_2 h ≈ 0.03
//! the drift is far below the 1e-6 relative tolerance checked here; a wrong Coriolis term
//! (counted twice) would change E at first order in θ' qᵀq' and fail it.

use sfm_place::dynamics::ReducedModel;
use sfm_place::sim::{PlantRhs, Rk4};

/// Integrates the free arm and returns (max relative energy drift, final state).
pub fn drift(model: &ReducedModel, brake_at: Option<usize>) -> (f64, Vec<f64>, f64) {
    let n = model.modes();
    let mut x = vec![0.0; 2 * n + 2];
    x[1] = 0.001;
    x[n + 1] = 0.5;
    let u = vec![0.0; model.pairs()];
    let mut rk = Rk4::new(x.len());
    let h = 1e-4;
    let mut e0 = model.energy(&x);
    let mut worst: f64 = 0.0;
    let mut removed = 0.0;
    let mut braked = false;
    for k in 0..30_000 {
        if brake_at == Some(k) {
            let before = model.energy(&x);
            // Independent value of the removed energy: ½ θ'⁻² (J_0 + qᵀq − |m_θq|²).
            let thd = x[n + 1];
            let qq: f64 = x[1..=n].iter().map(|v| v * v).sum();
            let expected = 0.5 * thd * thd * (model.j0 + qq - model.m_theta_q.norm_squared());
            removed = model.lock_hub(&mut x);
            e0 = model.energy(&x);
            // Round-off on differences of O(1e-3 J) energies.
            assert!((before - e0 - expected).abs() < 1e-12 * before);
            assert!((removed - expected).abs() < 1e-12 * before);
            braked = true;
        }
        let rhs = PlantRhs {
            model,
            tau: 0.0,
            u: &u,
            braked,
        };
        rk.step(&rhs, k as f64 * h, &mut x, h);
        worst = worst.max((model.energy(&x) - e0).abs() / e0);
    }
    (worst, x, removed)
}

#[test]
fn free_arm_conserves_energy_works() {
    let (worst, x, _) = drift(&ReducedModel::hand_made(), None);
    println!("hand-made model: max relative energy drift over 3 s = {worst:.3e}");
    assert!(worst < 1e-6, "drift {worst:e}");
    // The arm did move (the test is not vacuous): θ advanced by roughly θ'(0)·3 s·J-ratio.
    assert!(x[0].abs() > 0.1);
}

#[test]
fn braked_arm_conserves_energy_works() {
    // Lock after 1 s: the energy jump equals the removed kinetic energy; afterwards the
    // flexible energy ½ q'ᵀq' + ½ qᵀKq is constant.
    let (worst, x, removed) = drift(&ReducedModel::hand_made(), Some(10_000));
    println!("hand-made model, braked at 1 s: drift {worst:.3e}, removed {removed:.6e} J");
    assert!(worst < 1e-6, "drift {worst:e}");
    assert!(removed > 0.0 && x[3].abs() < 1e-300);
}

/// The same free motion with the default closed-loop integrator, ETDRK4 at one control
/// period (h = 5e-4 s, 6000 steps over 3 s): the linear part is exact and the error comes
/// from the small nonlinear hub coupling only (order four), so the energy still holds to
/// 1e-6 relative at a five times longer step than the RK4 above.
#[test]
fn free_arm_conserves_energy_with_etdrk4_works() {
    use sfm_place::sim::Etdrk4;
    let model = ReducedModel::hand_made();
    let n = model.modes();
    let mut x = vec![0.0; 2 * n + 2];
    x[1] = 0.001;
    x[n + 1] = 0.5;
    let u = vec![0.0; model.pairs()];
    let rhs = PlantRhs {
        model: &model,
        tau: 0.0,
        u: &u,
        braked: false,
    };
    let mut etd = Etdrk4::new();
    etd.load(&model, 0);
    let h = 5e-4;
    let e0 = model.energy(&x);
    let mut worst: f64 = 0.0;
    for k in 0..6000 {
        etd.step(&rhs, k as f64 * h, &mut x, h, false);
        worst = worst.max((model.energy(&x) - e0).abs() / e0);
    }
    println!("hand-made model, ETDRK4 h = 5e-4 s: max relative energy drift = {worst:.3e}");
    assert!(worst < 1e-6, "drift {worst:e}");
    assert!(x[0].abs() > 0.1);
}
