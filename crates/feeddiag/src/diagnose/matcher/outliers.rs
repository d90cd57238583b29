//! An order that no hypothesis explains: a foreign line on the order, left out.
//!
//! A foreign line within half a bin of an order of BPFO (a gear mesh, a pump, a
//! neighbouring machine's shaft — anything not named mains or shaft) cannot be told from
//! the order's own line by its frequency in one window ([`crate::features::orders`]),
//! and it is not masked. It then stands in the record's order `k` where the healthy
//! entry and every defect entry predict a line tens of dB weaker: detection stays
//! robust to it (the healthy entry must be rejected without the order that departs most
//! from it), but the best fit's `χ²` is enormous and the answer is `no_match` — for a
//! healthy machine with a tone near an order, or a defect with one. Measured (`feeddiag
//! eval --library signatures/liu2023/library.jsonl --cases 0 --healthy 400 --seed 9301
//! --tones 2`, development seed): 17 of 400 healthy records `no_match`, every one with a
//! foreign tone within a bin or two of an order of 2..8, one of them called defective.
//!
//! So a fit that fails (`no_match` at `match_quality` below `no_match_p`, the record's
//! level being right) is made again without the raw-spectrum components of one order
//! `k`, for each order, and the best of these fits is kept when it passes; if none does,
//! the same for every pair of orders ([`MAX_LEFT_OUT`]; a greedy second step, the first
//! order kept out, measured worse: with two tones on orders 3 and 7 of a healthy record,
//! the best single refit is a defect's, and the pair that fits never comes). The best of `m` fits fits better than any one would by chance, so
//! the kept fit's quality is its tail probability divided by the `m` fits tried (the
//! Bonferroni bound: it must pass `no_match_p` so divided), and the orders left out are
//! reported with a warning and in `masked_orders`. Order 1 is never left out: it is
//! every other order's phase reference, and a long defect's strongest line (measured:
//! with order 1's amplitude a candidate, a 6.6 mm × 0.42 mm triangle under pink noise,
//! a 2 % speed error and two tones, `no_match` at first, was called healthy once its
//! order 1 was left out; development seed 9245). A record whose every fit
//! fails keeps its first answer (`no_match`). Only failing fits pay for the refits.
//! (Detection is decided again on the refit: a healthy record with two foreign tones
//! on two orders is rejected by neither fit's healthy test once both are left out.)

use super::orders::{OrderModel, Query};
use super::{grid::Grid, Estimate, MatchError, MatcherConfig, OperatingPoint};

/// Orders left out at most.
pub const MAX_LEFT_OUT: usize = 2;

/// The refit of a failing estimate `first` without the orders no hypothesis explains:
/// the estimate and the orders left out, or `None` when no refit passes (module
/// documentation).
///
/// # Errors
/// As [`OrderModel::estimate`].
pub(super) fn refit(
    om: &OrderModel,
    grid: &Grid,
    config: &MatcherConfig,
    query: &Query<'_>,
    op: &OperatingPoint,
    first: &Estimate,
) -> Result<Option<(Estimate, Vec<u32>)>, MatchError> {
    let level_ok = first.statistic.as_ref().is_some_and(|s| {
        !s.level_ratio.is_finite() || config.level_ok(s.level_ratio, op.force_n.is_finite())
    });
    if !first.no_match || !level_ok {
        return Ok(None);
    }
    let candidates = om.raw_orders();
    // The classes at the operating point and every search point's terms, the same for
    // every refit.
    let at = om.at_op(grid, op)?;
    let terms = om.point_terms(grid, &at, query.y, query.noise_var);
    let mut y: Vec<f64> = query.y.to_vec();
    let mut tries = 0usize;
    for size in 1..=MAX_LEFT_OUT {
        // Every set of `size` orders (indices into `candidates`, increasing).
        let mut sets: Vec<Vec<usize>> = Vec::new();
        subsets(candidates.len(), size, &mut Vec::new(), &mut sets);
        let mut best: Option<(f64, f64, Vec<usize>, Estimate)> = None;
        for set in sets {
            let comps: Vec<usize> = set
                .iter()
                .flat_map(|&c| candidates[c].1.iter().copied())
                .collect();
            if comps.iter().all(|&j| !y[j].is_finite()) {
                continue;
            }
            for &j in &comps {
                y[j] = f64::NAN;
            }
            let q = Query {
                y: &y,
                noise_var: query.noise_var,
                rms: query.rms,
                detect: query.detect,
            };
            let e = om.estimate_at(grid, config, &q, op, &at, terms.as_ref());
            for &j in &comps {
                y[j] = query.y[j];
            }
            // A set whose removal leaves nothing to compare is no candidate.
            let Ok(e) = e else { continue };
            tries += 1;
            // The best fit: the greatest tail probability, then (bad fits all have 0
            // in floating point) the least χ².
            let chi2 = e.statistic.as_ref().map_or(f64::INFINITY, |s| s.chi2_best);
            let p = e.match_quality;
            if best
                .as_ref()
                .is_none_or(|b| p > b.0 || (p == b.0 && chi2 < b.1))
            {
                best = Some((p, chi2, set, e));
            }
        }
        let Some((p, _, set, mut e)) = best else {
            continue;
        };
        let adjusted = p / tries as f64;
        if adjusted >= config.no_match_p {
            e.match_quality = adjusted;
            e.no_match = false;
            let mut left_out: Vec<u32> = set.iter().map(|&c| candidates[c].0).collect();
            left_out.sort_unstable();
            return Ok(Some((e, left_out)));
        }
    }
    Ok(None)
}

/// Every increasing sequence of `size` indices below `n`, after `prefix`, into `out`.
fn subsets(n: usize, size: usize, prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    if prefix.len() == size {
        out.push(prefix.clone());
        return;
    }
    let from = prefix.last().map_or(0, |&l| l + 1);
    for i in from..n {
        prefix.push(i);
        subsets(n, size, prefix, out);
        prefix.pop();
    }
}
