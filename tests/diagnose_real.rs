//! The library-free diagnosis on real recordings (CWRU, MFPT), through `read_record`.
//!
//! Pins the verdicts that issue 4 requires: every CWRU file that Smith & Randall (2015)
//! rate Y by every method, the MFPT outer- and inner-race files, and the healthy CWRU
//! baseline. Only the file, the bearing's name, and `--rpm` where the file has no speed.

use std::path::PathBuf;

use feeddiag::diagnose::bearing::{diagnose, DiagnosisConfig, Fault};
use feeddiag::io::{read_record, ReadOptions};
use feeddiag::machine::catalogue::lookup;

fn data_dir() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if d.join("labels.csv").is_file() {
        Some(d)
    } else {
        eprintln!(
            "skipping: {} not found (the CWRU/MFPT data set)",
            d.display()
        );
        None
    }
}

fn verdict(file: &str, bearing: &str, rpm: Option<f64>) -> Option<Fault> {
    let dir = data_dir()?;
    let rec = read_record(&dir.join(file), &ReadOptions::default()).unwrap();
    let mut cfg = DiagnosisConfig::new(lookup(bearing).unwrap().geometry);
    cfg.shaft_speed_hz = rpm.map(|r| r / 60.0);
    let d = diagnose(&rec, &cfg).unwrap();
    eprintln!(
        "{file}: {} (confidence {:.2})",
        d.fault.as_str(),
        d.confidence
    );
    assert!((0.0..=1.0).contains(&d.confidence));
    Some(d.fault)
}

fn check(cases: &[(&str, Fault)], bearing: &str, rpm: Option<f64>) {
    for &(file, want) in cases {
        if let Some(got) = verdict(file, bearing, rpm) {
            assert_eq!(got, want, "{file}");
        }
    }
}

#[test]
fn cwru_files_rated_y_by_every_method() {
    use Fault::*;
    check(
        &[
            ("cwru/105.mat", InnerRace),
            ("cwru/130.mat", OuterRace),
            ("cwru/144.mat", OuterRace),
            ("cwru/156.mat", OuterRace),
            ("cwru/169.mat", InnerRace),
            ("cwru/209.mat", InnerRace),
            ("cwru/234.mat", OuterRace),
            ("cwru/246.mat", OuterRace),
            ("cwru/258.mat", OuterRace),
        ],
        "skf-6205",
        None,
    );
}

#[test]
fn cwru_3005_ball_fault_given_the_nominal_speed() {
    // 3005 carries no RPM variable: the nominal 1797 rpm, as labels.csv gives it.
    check(
        &[("cwru/3005.mat", Fault::RollingElement)],
        "skf-6205",
        Some(1797.0),
    );
}

#[test]
fn cwru_healthy_baseline_is_healthy() {
    check(&[("cwru/97.mat", Fault::Healthy)], "skf-6205", None);
}

#[test]
fn mfpt_outer_and_inner_race() {
    check(
        &[
            ("mfpt/OuterRaceFault_vload_1.mat", Fault::OuterRace),
            ("mfpt/OuterRaceFault_vload_4.mat", Fault::OuterRace),
            ("mfpt/InnerRaceFault_vload_1.mat", Fault::InnerRace),
        ],
        "mfpt-nice",
        None,
    );
}
