//! The search bounds against the point-by-point search ([`super::bounds`]).

use super::*;
use crate::simulate::Quantity;

/// Against every point of the search, formed one by one without any pruning, on
/// the shipped displacement library (no profiled block: `point_chi2`'s term-by-term
/// path) and the accelerometer library (profiled blocks: `point_chi2_fitted`), at
/// an operating point between the nodes, for records made of entries plus noise:
/// - a cell's lower bound is at most the `χ²` of each of its points;
/// - the probe never abandons a point at a bound at or above its `χ²`;
/// - a refit's estimate from the terms formed once equals the point-by-point one.
#[test]
fn bounds_hold_on_every_point() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../signatures/liu2023");
    for (file, quantity) in [
        ("library.jsonl", Quantity::Displacement),
        ("library-acceleration.jsonl", Quantity::Acceleration),
    ] {
        let library = SignatureLibrary::load(&dir.join(file)).unwrap();
        let grid = Grid::new(&library);
        let config = MatcherConfig::default();
        let om = OrderModel::new(&library, &grid, &config).unwrap();
        let op = OperatingPoint {
            speed_rad_s: 15.0,
            excitation_hz: 113.0,
            force_n: 50.0,
            quantity,
        };
        let at = om.at_op(&grid, &op).unwrap();
        let mut g = crate::noise::Gaussian::new(4242);
        let (nl, nd) = (grid.lengths.len(), grid.depths.len());
        let entries = library.entries().len();
        let mut checked = 0usize;
        for q in 0..4 {
            let e = (q * 701 + 37) % entries;
            let vq: Vec<f64> = om.v[e].iter().map(|v| v.max(1e-30) * 4.0).collect();
            let yq: Vec<f64> = om.y[e]
                .iter()
                .zip(&vq)
                .map(|(y, v)| y + v.sqrt() * g.sample())
                .collect();
            let mask = om.compared(&yq, &op);
            let (probe, run_start) = om.probe_order(&yq, &vq, &mask);
            let (mut yi, mut vi) = (Vec::new(), Vec::new());
            for &shape in &om.shapes {
                for a in 0..(nl - 1) * SEARCH_STEPS.0 + 1 {
                    let (li, t) = search_step(a, nl, SEARCH_STEPS.0);
                    for b in 0..(nd - 1) * SEARCH_STEPS.1 + 1 {
                        let (di, u) = search_step(b, nd, SEARCH_STEPS.1);
                        let corner = |dl: usize, dd: usize| {
                            om.grid
                                .get(&(shape, di + dd, li + dl))
                                .and_then(|&c| at.yc[c].as_ref())
                        };
                        let (Some(c00), Some(c10), Some(c01), Some(c11)) =
                            (corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1))
                        else {
                            continue;
                        };
                        let cs = [c00, c10, c01, c11];
                        let w = [(1.0 - t) * (1.0 - u), t * (1.0 - u), (1.0 - t) * u, t * u];
                        let g2 = (4.0 * (t * (1.0 - t)).powi(2), 4.0 * (u * (1.0 - u)).powi(2));
                        let chi2 = om.point_chi2(
                            &cs,
                            &w,
                            g2,
                            (&yq, &vq),
                            &mask,
                            (&mut yi, &mut vi),
                            f64::INFINITY,
                        );
                        let lb = om.cell_lower_bound(&cs, (&yq, &vq), &mask);
                        assert!(
                            lb <= chi2,
                            "{file}: cell bound {lb} above the point's {chi2}"
                        );
                        for bound in [chi2, chi2 * 1.5, chi2 * 10.0] {
                            assert!(
                                probe.is_empty()
                                    || !om.probe_exceeds(
                                        &cs,
                                        &w,
                                        g2,
                                        (&yq, &vq),
                                        &probe,
                                        &run_start,
                                        bound
                                    ),
                                "{file}: probe abandons a point of χ² {chi2} at {bound}"
                            );
                        }
                        checked += 1;
                    }
                }
            }
            // A refit's estimate from the terms formed once equals the one searched
            // point by point: orders 2 and 3 left out, then 5.
            let terms = om.point_terms(&grid, &at, &yq, &vq);
            assert_eq!(terms.is_some(), quantity == Quantity::Displacement);
            for left_out in [[2u32, 3], [5, 5]] {
                let y: Vec<f64> = (0..om.len())
                    .map(|j| {
                        if om.raw_block[om.block[j]] && left_out.contains(&om.order[j]) {
                            f64::NAN
                        } else {
                            yq[j]
                        }
                    })
                    .collect();
                let query = Query {
                    y: &y,
                    noise_var: &vq,
                    rms: 1.0,
                    detect: None,
                };
                let plain = om
                    .estimate_at(&grid, &config, &query, &op, &at, None)
                    .unwrap();
                let summed = om
                    .estimate_at(&grid, &config, &query, &op, &at, terms.as_ref())
                    .unwrap();
                assert_eq!(format!("{plain:?}"), format!("{summed:?}"), "{file}");
            }
        }
        assert!(checked > 30_000, "{checked}");
    }
}
