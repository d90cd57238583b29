//! The order-line detail the report draws (`Matcher::detail_combined`: the components
//! and the χ² profile over length) is of the very match the diagnosis answers with: its
//! least χ² is the estimate's best-fit χ², at the estimate's shape and length, and the
//! length interval spans the profile points under the cut (one search step wider).

use std::path::Path;

use feeddiag::diagnose::session::{library_session, LibraryRequest};
use feeddiag::io::{open_file_source, ReadOptions};
use feeddiag::library::SignatureLibrary;

fn check(file: &str, expect_defect: bool) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lib = SignatureLibrary::load(&root.join("signatures/liu2023/library.jsonl")).unwrap();
    let mut src = open_file_source(&root.join(file), &ReadOptions::default()).unwrap();
    let meta = src.meta().clone();
    let mut s = library_session(&lib, &LibraryRequest::default(), &meta, file).unwrap();
    let mut buf = Vec::new();
    loop {
        buf.clear();
        if src.read_chunk(&mut buf, 8192).unwrap() == 0 {
            break;
        }
        s.diagnoser.push(&buf).unwrap();
    }
    s.diagnoser.finish().unwrap();
    let summary = s.diagnoser.summary();
    let e = summary.combined.expect("a combined estimate");
    let d = s
        .diagnoser
        .estimator()
        .detail_combined(s.diagnoser.independent_windows())
        .expect("order-line detail");
    assert_eq!(e.defect, expect_defect, "{file}");
    let st = e.statistic.expect("order statistic");
    assert_eq!(d.dof, st.dof);
    assert_eq!(d.components.iter().filter(|c| c.compared).count(), st.dof);
    assert_eq!(d.profiles.len(), 3, "one profile per defect shape");
    let least = d
        .profiles
        .iter()
        .flat_map(|p| p.points.iter().map(|q| q.1))
        .fold(f64::INFINITY, f64::min);
    assert_eq!(least, d.chi2_least);
    if expect_defect {
        assert_eq!(
            d.chi2_least, st.chi2_best,
            "{file}: the profile's least χ² is the fit's"
        );
        assert_eq!(d.least_at.0, e.shape);
        assert_eq!(d.least_at.1, e.length_mm.estimate);
        assert_eq!(d.least_at.2, e.depth_mm.estimate);
        // The interval: the lengths whose profile is under the cut, one step (0.1 mm)
        // wider, clipped to the grid.
        let under: Vec<f64> = d
            .profiles
            .iter()
            .flat_map(|p| p.points.iter())
            .filter(|q| q.1 <= d.interval_cut)
            .map(|q| q.0)
            .collect();
        let lo = under.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = under.iter().copied().fold(0.0, f64::max);
        assert!(
            (e.length_mm.low - (lo - 0.1).max(1.0)).abs() < 1e-9,
            "{} vs {lo}",
            e.length_mm.low
        );
        assert!(
            (e.length_mm.high - (hi + 0.1).min(10.0)).abs() < 1e-9,
            "{} vs {hi}",
            e.length_mm.high
        );
        // The fit is near the record where it is compared.
        let fit_chi2: f64 = d
            .components
            .iter()
            .filter(|c| c.compared)
            .map(|c| (c.record - c.fit).powi(2) / (c.record_sd.powi(2) + c.fit_sd.powi(2)))
            .sum();
        assert!(
            (fit_chi2 - st.chi2_best).abs() <= 1e-6 * st.chi2_best.max(1.0),
            "{fit_chi2} vs {}",
            st.chi2_best
        );
    }
}

#[test]
fn detail_is_the_estimate_of_the_half_sine_example() {
    check("signatures/liu2023/examples/half-sine_4.3mm.mcap", true);
}

#[test]
fn detail_of_the_healthy_example() {
    check("signatures/liu2023/examples/healthy.mcap", false);
}
