//! Pole placement over random stable, coprime 2×2 models of orders 1–3.

use controller::arx::{ArxModel, OutputUnit};
use controller::design::{AxisPoles, DesignSpec, design};
use nalgebra::DMatrix;
use proptest::prelude::*;

/// A random 2×2 ARX(na, nb) θ: stable diagonal dynamics with small coupling, random B.
fn model_strategy() -> impl Strategy<Value = (usize, usize, Vec<f64>, Vec<f64>)> {
    (1usize..=3, 1usize..=3).prop_flat_map(|(na, nb)| {
        (
            Just(na),
            Just(nb),
            prop::collection::vec(-1.0f64..1.0, 2 * 2 * na),
            prop::collection::vec(-1.0f64..1.0, 2 * 2 * nb),
        )
    })
}

fn build(na: usize, nb: usize, a: &[f64], b: &[f64]) -> Option<ArxModel> {
    let mut theta = DMatrix::zeros(2, 2 * (na + nb));
    for i in 0..2 {
        for j in 0..2 {
            for l in 0..na {
                // Diagonal entries: a stable-ish polynomial; off-diagonal: coupling of 0.2.
                let scale = if i == j { 0.6 } else { 0.2 };
                theta[(i, j * na + l)] = scale * a[(i * 2 + j) * na + l];
            }
            for l in 0..nb {
                let scale = if i == j { 1.0 } else { 0.3 };
                theta[(i, 2 * na + j * nb + l)] = scale * b[(i * 2 + j) * nb + l];
            }
        }
    }
    ArxModel::new(2, na, nb, theta, OutputUnit::Mm, 400.0).ok()
}

fn min_distance(p: &[nalgebra::Complex<f64>], q: &[nalgebra::Complex<f64>]) -> f64 {
    let mut d = f64::INFINITY;
    for a in p {
        for b in q {
            d = d.min((a - b).norm());
        }
    }
    d
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn achieved_poles_equal_desired_on_random_coprime_models(
        (na, nb, a, b) in model_strategy(),
        d in 1usize..=3,
        z1 in 0.3f64..1.2, w1 in 50.0f64..400.0,
        z2 in 0.3f64..1.2, w2 in 50.0f64..400.0,
    ) {
        let model = build(na, nb, &a, &b).unwrap();
        let poles = model.poles();
        // Stable models only.
        prop_assume!(poles.iter().all(|p| p.norm() < 0.98));
        // Coprime: no transmission zero near a pole, and B not degenerate. Checked independently
        // of the solver, on the roots of det A and det B.
        let zeros = model.zeros();
        let det_b = model.b_poly().det().unwrap();
        prop_assume!(det_b.max_abs() > 1e-3);
        prop_assume!(zeros.is_empty() || min_distance(&poles, &zeros) > 0.05);
        let spec = DesignSpec {
            poles: vec![
                AxisPoles { zeta: z1, wn_rad_per_s: w1 },
                AxisPoles { zeta: z2, wn_rad_per_s: w2 },
            ],
            d,
            ..DesignSpec::default()
        };
        let report = design(&model, &spec);
        prop_assert!(report.is_ok(), "design failed: {:?}", report.err());
        let report = report.unwrap();
        // Well-posed problems only for the 1e-9 claim: the condition number bounds the error.
        prop_assume!(report.rst.condition < 1e6);
        prop_assert!(report.pole_error() < 1e-9,
            "pole error {} (cond {})", report.pole_error(), report.rst.condition);
        // All other poles sit exactly at the origin.
        let nonzero = report.closed_loop_poles.iter().filter(|p| p.norm() > 1e-9).count();
        prop_assert_eq!(nonzero, 4);
        let nc = na + nb + d - 1;
        prop_assert_eq!(report.closed_loop_poles.len(), 2 * nc);
    }
}
