//! Non-dominated sets on hand-made point sets whose fronts are known by inspection:
//! single objective, two objectives of either sense, mixed senses, ties, NaN, and a
//! brute-force check on a random set against the definition.

use sfm_place::placement::{dominates, pareto_front, Sense};
use Sense::{Max, Min};

#[test]
fn single_objective_works() {
    // One objective to maximise: the front is the set of maxima (ties kept).
    let p = [[1.0], [3.0], [2.0], [3.0]];
    assert_eq!(pareto_front(&p, &[Max]), [1, 3]);
    assert_eq!(pareto_front(&p, &[Min]), [0]);
}

#[test]
fn two_maximised_objectives_work() {
    // Staircase (4,1) (3,2) (2,3) (1,4) is the front; (2,2), (1,1), (3,1) lie under it.
    let p = [
        [4.0, 1.0],
        [2.0, 2.0],
        [3.0, 2.0],
        [1.0, 1.0],
        [2.0, 3.0],
        [3.0, 1.0],
        [1.0, 4.0],
    ];
    assert_eq!(pareto_front(&p, &[Max, Max]), [0, 2, 4, 6]);
    // Both minimised: the front is (1,1) alone.
    assert_eq!(pareto_front(&p, &[Min, Min]), [3]);
}

#[test]
fn mixed_senses_work() {
    // max f, min J (the study's max_freq vs J_vib): (1.2, 5) beats (1.1, 6); (1.0, 2)
    // is the cheapest; (1.3, 9) the stiffest; (1.0, 3) is dominated by (1.0, 2).
    let p = [[1.2, 5.0], [1.1, 6.0], [1.0, 2.0], [1.3, 9.0], [1.0, 3.0]];
    assert_eq!(pareto_front(&p, &[Max, Min]), [0, 2, 3]);
    // Three objectives: max, max, min. (1, 1, 1) is dominated by (1, 2, 1) only through
    // the second objective; (0, 5, 9) survives on the second alone.
    let q = [
        [1.0, 1.0, 1.0],
        [1.0, 2.0, 1.0],
        [0.0, 5.0, 9.0],
        [2.0, 0.0, 4.0],
        [0.5, 0.5, 0.5],
    ];
    assert_eq!(pareto_front(&q, &[Max, Max, Min]), [1, 2, 3, 4]);
}

#[test]
fn ties_work() {
    // Equal points do not dominate each other: both stay; a point equal in one objective
    // and worse in the other is dominated.
    let p = [[2.0, 2.0], [2.0, 2.0], [2.0, 1.0], [1.0, 2.0]];
    assert_eq!(pareto_front(&p, &[Max, Max]), [0, 1]);
    assert!(!dominates(&p[0], &p[1], &[Max, Max]));
    assert!(dominates(&p[0], &p[2], &[Max, Max]));
    assert!(dominates(&p[2], &p[0], &[Max, Min]));
    // All points equal: all on the front.
    assert_eq!(pareto_front(&[[1.0, 1.0]; 3], &[Min, Max]), [0, 1, 2]);
}

#[test]
fn nan_and_empty_work() {
    // A failed evaluation (NaN) is never on the front and never dominates.
    let p = [[f64::NAN, 10.0], [1.0, 1.0], [0.5, 0.5]];
    assert_eq!(pareto_front(&p, &[Max, Max]), [1]);
    let q = [[f64::NAN, 10.0], [0.5, 0.5]];
    assert_eq!(pareto_front(&q, &[Max, Max]), [1]);
    let empty: [[f64; 2]; 0] = [];
    assert!(pareto_front(&empty, &[Max, Max]).is_empty());
}

#[test]
fn random_set_matches_definition_works() {
    // A deterministic pseudo-random set on a coarse lattice (many ties), checked against
    // the definition written out independently: i is on the front iff no j is ≥ in all
    // (sense-adjusted) objectives and > in one.
    let mut state = 12345u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) % 7) as f64
    };
    let pts: Vec<Vec<f64>> = (0..300).map(|_| vec![next(), next(), next()]).collect();
    let senses = [Max, Min, Max];
    let sign = [1.0, -1.0, 1.0];
    let front = pareto_front(&pts, &senses);
    let expected: Vec<usize> = (0..pts.len())
        .filter(|&i| {
            !(0..pts.len()).any(|j| {
                let ge = (0..3).all(|k| sign[k] * pts[j][k] >= sign[k] * pts[i][k]);
                let gt = (0..3).any(|k| sign[k] * pts[j][k] > sign[k] * pts[i][k]);
                ge && gt
            })
        })
        .collect();
    assert_eq!(front, expected);
    assert!(!front.is_empty() && front.len() < pts.len());
}

#[test]
#[should_panic(expected = "one sense per objective")]
fn length_mismatch_panics() {
    pareto_front(&[[1.0, 2.0]], &[Max]);
}
