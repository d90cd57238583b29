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
    // The classes at the operating point, the same for every refit.
    let at = om.at_op(grid, op)?;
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
            // A set that cannot beat the best so far is counted without its fit.
            if let Some(b) = &best {
                match cannot_win(om, grid, &q, op, &at, (b.0, b.1)) {
                    Some(true) => {
                        for &j in &comps {
                            y[j] = query.y[j];
                        }
                        tries += 1;
                        continue;
                    }
                    // Nothing left to compare: no candidate (as the fit's error).
                    None => {
                        for &j in &comps {
                            y[j] = query.y[j];
                        }
                        continue;
                    }
                    Some(false) => {}
                }
            }
            let e = om.estimate_at(grid, config, &q, op, &at);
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

/// Whether the fit of query `q` cannot be kept over the best so far, of tail
/// probability `best_p` and `χ²` `best_chi2` (the rule of [`refit`]: a greater
/// probability, or an equal one and a smaller `χ²`), shown without the fit: its
/// probability is at most `Q(dof, χ²)` of its `χ²`, which is the healthy entry's at `nu`
/// degrees of freedom or its best point's at `nu − 2 −` (profiled blocks) (a fit at
/// the wrong level has probability 0, still less). With no search point at or below
/// the `χ²` at which the defect's probability falls under `best_p`
/// ([`OrderModel::fit_floor`]), and the healthy entry's probability under it too, the
/// fit cannot win; when both probabilities are 0 (as `best_p` then is), nor can it
/// with a `χ²` not below `best_chi2`. `None`: nothing is left to compare (the fit
/// would be an error).
fn cannot_win(
    om: &OrderModel,
    grid: &Grid,
    q: &Query<'_>,
    op: &OperatingPoint,
    at: &super::orders::AtOp,
    (best_p, best_chi2): (f64, f64),
) -> Option<bool> {
    use crate::numeric::gamma::{chi2_isf, chi2_sf};
    // The bound: where the defect fit's probability is below best_p (checked, not
    // assumed from the inverse), else best_chi2 when that probability is 0 there.
    let (nu, d2_healthy, _) = om.fit_floor(grid, q, op, at, f64::NAN)?;
    let dof_defect = nu.saturating_sub(2 + om.profiled_blocks()).max(1) as f64;
    let bound = if best_p > 0.0 {
        let b = chi2_isf(dof_defect, best_p) * (1.0 + 1e-6);
        if !(b.is_finite() && chi2_sf(dof_defect, b) < best_p) {
            return Some(false);
        }
        b
    } else {
        if !(best_chi2.is_finite() && chi2_sf(dof_defect, best_chi2) == 0.0) {
            return Some(false);
        }
        best_chi2
    };
    let p_healthy = chi2_sf(nu as f64, d2_healthy);
    let healthy_loses = if best_p > 0.0 {
        p_healthy < best_p
    } else {
        p_healthy == 0.0 && d2_healthy >= best_chi2
    };
    if !healthy_loses {
        return Some(false);
    }
    let (_, _, below) = om.fit_floor(grid, q, op, at, bound)?;
    // No point at or below the bound: every point's χ² is above it, so its
    // probability is below best_p (or 0 with a χ² above best_chi2).
    Some(!below)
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
