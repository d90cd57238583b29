//! `diagnose FILE` now runs through the streaming diagnoser (1 s windows, 50 % hop): its
//! running verdict on the real recordings must be the one that `tests/diagnose_real.rs`
//! pins for the whole-record diagnosis (CWRU files Smith & Randall rate Y by every
//! method, CWRU 3005 at the nominal speed, the healthy baseline, MFPT outer and inner
//! race). Skipped when `../shared/data/` is absent.

use std::path::PathBuf;

use feeddiag::diagnose::bearing::DiagnosisConfig;
use feeddiag::diagnose::stream::{StreamConfig, StreamingDiagnoser};
use feeddiag::io::{open_file_source, ReadOptions};
use feeddiag::machine::catalogue::lookup;

fn streamed_verdict(file: &str, bearing: &str, rpm: Option<f64>) -> Option<(String, u64)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if !dir.join("labels.csv").is_file() {
        eprintln!("skipping: {} not found", dir.display());
        return None;
    }
    let mut src = open_file_source(&dir.join(file), &ReadOptions::default()).unwrap();
    let mut cfg = DiagnosisConfig::new(lookup(bearing).unwrap().geometry);
    cfg.shaft_speed_hz = rpm.map(|r| r / 60.0);
    let mut d =
        StreamingDiagnoser::bearing(src.meta().clone(), StreamConfig::default(), cfg).unwrap();
    let mut buf = Vec::new();
    loop {
        buf.clear();
        if src.read_chunk(&mut buf, 8192).unwrap() == 0 {
            break;
        }
        d.push_with(&buf, |_| {}).unwrap();
    }
    d.finish().unwrap();
    let r = d.running();
    eprintln!(
        "{file}: {:?} (confidence {:.2}, {} windows)",
        r.class, r.confidence, r.windows
    );
    assert!((0.0..=1.0).contains(&r.confidence));
    Some((r.class.unwrap(), r.windows))
}

#[test]
fn streamed_verdicts_match_the_whole_record_ones() {
    let cases: &[(&str, &str, Option<f64>, &str)] = &[
        ("cwru/105.mat", "skf-6205", None, "inner_race"),
        ("cwru/130.mat", "skf-6205", None, "outer_race"),
        ("cwru/144.mat", "skf-6205", None, "outer_race"),
        ("cwru/156.mat", "skf-6205", None, "outer_race"),
        ("cwru/169.mat", "skf-6205", None, "inner_race"),
        ("cwru/209.mat", "skf-6205", None, "inner_race"),
        ("cwru/234.mat", "skf-6205", None, "outer_race"),
        ("cwru/246.mat", "skf-6205", None, "outer_race"),
        ("cwru/258.mat", "skf-6205", None, "outer_race"),
        ("cwru/3005.mat", "skf-6205", Some(1797.0), "rolling_element"),
        ("cwru/97.mat", "skf-6205", None, "healthy"),
        (
            "mfpt/OuterRaceFault_vload_1.mat",
            "mfpt-nice",
            None,
            "outer_race",
        ),
        (
            "mfpt/OuterRaceFault_vload_4.mat",
            "mfpt-nice",
            None,
            "outer_race",
        ),
        (
            "mfpt/InnerRaceFault_vload_1.mat",
            "mfpt-nice",
            None,
            "inner_race",
        ),
    ];
    for &(file, bearing, rpm, want) in cases {
        let Some((got, windows)) = streamed_verdict(file, bearing, rpm) else {
            return;
        };
        assert_eq!(got, want, "{file}");
        assert!(windows >= 5, "{file}: {windows} windows");
    }
}
