//! The feature extractor on synthetic records: a ball-screw-like record at 10 kHz (the
//! signature library's case: BPFO ≈ 14.126 Hz, 120 Hz excitation, 1.5 s) and other rates.

use std::f64::consts::PI;

use feeddiag::features::{
    extract, BandChoice, FeatureConfig, FeatureError, FeatureExtractor, FeatureVector,
};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::{Record, RecordMeta, Units};

struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (2.0 * PI * self.uniform()).cos()
    }
}

/// A 120 Hz excitation (amplitude 1), Gaussian noise (σ = 0.05) and, if `impact_hz`, a
/// train of impacts ringing a 2 kHz resonance (damping 3 %, amplitude `impact`).
fn ball_screw_like(
    fs: f64,
    seconds: f64,
    impact_hz: Option<f64>,
    impact: f64,
    seed: u64,
) -> Record {
    let n = (fs * seconds) as usize;
    let mut rng = Rng(seed | 1);
    let mut x: Vec<f64> = (0..n)
        .map(|i| (2.0 * PI * 120.0 * i as f64 / fs).sin() + 0.05 * rng.gauss())
        .collect();
    if let Some(f) = impact_hz {
        let (fr, zeta) = (2000.0, 0.03);
        let mut t0 = 0.01;
        while t0 < seconds {
            let start = (t0 * fs) as usize;
            for (j, v) in x
                .iter_mut()
                .skip(start)
                .take((0.02 * fs) as usize)
                .enumerate()
            {
                let t = j as f64 / fs;
                *v += impact * (-zeta * 2.0 * PI * fr * t).exp() * (2.0 * PI * fr * t).sin();
            }
            t0 += 1.0 / f;
        }
    }
    let mut meta = RecordMeta::new(fs, "x");
    meta.units = Units::Metre;
    meta.shaft_speed_hz = Some(16.0 / (2.0 * PI));
    Record::new(x, meta)
}

fn paper_config() -> FeatureConfig {
    FeatureConfig {
        bearing: Some(lookup("ntn-7206").unwrap().geometry),
        ..FeatureConfig::default()
    }
}

#[test]
fn outer_race_impacts_show_at_bpfo_in_a_ball_screw_like_record() {
    let g = lookup("ntn-7206").unwrap().geometry;
    let bpfo = g.fault_frequencies(16.0 / (2.0 * PI)).bpfo_hz;
    assert!((bpfo - 14.126).abs() < 1e-3);
    let faulty = extract(
        &ball_screw_like(10_000.0, 1.5, Some(bpfo), 0.5, 7),
        &paper_config(),
    )
    .unwrap();
    let healthy = extract(
        &ball_screw_like(10_000.0, 1.5, None, 0.0, 7),
        &paper_config(),
    )
    .unwrap();
    let f = |v: &FeatureVector, k: &str| v.get(k).unwrap_or_else(|| panic!("{k} undefined"));
    assert!(
        f(&faulty, "env_bpfo_h1_db") > 15.0,
        "{}",
        f(&faulty, "env_bpfo_h1_db")
    );
    assert!(f(&faulty, "env_bpfo_h2_db") > 15.0);
    assert!((f(&faulty, "env_bpfo_h1_hz") / bpfo - 1.0).abs() <= 0.021);
    assert!(
        f(&healthy, "env_bpfo_h1_db") < 12.0,
        "{}",
        f(&healthy, "env_bpfo_h1_db")
    );
    assert!(f(&faulty, "kurtosis") > f(&healthy, "kurtosis"));
    // The kurtogram band holds the 2 kHz resonance.
    let (lo, hi) = (f(&faulty, "band_low_hz"), f(&faulty, "band_high_hz"));
    assert!(lo <= 2000.0 && 2000.0 <= hi, "{lo}..{hi}");
    assert_eq!(faulty.unit("rms"), Some("m"));
    assert_eq!(faulty.unit("env_bpfo_h1_amp"), Some("m^2"));
    assert_eq!(faulty.unit("env_bpfo_h1_db"), Some("dB"));
}

#[test]
fn schema_is_stable_and_named() {
    let r = ball_screw_like(10_000.0, 1.0, None, 0.0, 1);
    let ex = FeatureExtractor::for_record(paper_config(), &r).unwrap();
    let names = &ex.schema().names;
    assert_eq!(
        &names[..10],
        &[
            "mean",
            "rms",
            "ptp",
            "peak",
            "crest_factor",
            "kurtosis",
            "skewness",
            "impulse_factor",
            "shape_factor",
            "clearance_factor"
        ]
    );
    assert_eq!(
        &names[10..14],
        &["band_low_hz", "band_high_hz", "band_sk", "band_level"]
    );
    assert_eq!(
        &names[14..20],
        &["shaft_hz", "bpfo_hz", "bpfi_hz", "bsf_hz", "2bsf_hz", "ftf_hz"]
    );
    assert_eq!(
        &names[20..24],
        &[
            "env_bpfo_h1_hz",
            "env_bpfo_h1_amp",
            "env_bpfo_h1_energy",
            "env_bpfo_h1_db"
        ]
    );
    assert!(names.contains(&"env_bpfi_h3_sb_db".to_string()));
    // 10 time + 4 band + 6 frequencies + 5 series × 3 harmonics × 4 + 3 sidebands.
    assert_eq!(names.len(), 10 + 4 + 6 + 60 + 3);
    let plain = FeatureExtractor::for_record(FeatureConfig::default(), &r).unwrap();
    assert_eq!(plain.schema().len(), 14);
}

#[test]
fn one_extractor_many_windows_gives_the_same_as_fresh_ones() {
    let a = ball_screw_like(10_000.0, 1.0, Some(14.126), 0.5, 2);
    let b = ball_screw_like(10_000.0, 1.0, None, 0.0, 3);
    let mut ex = FeatureExtractor::for_record(paper_config(), &a).unwrap();
    let fa = ex.extract(&a).unwrap();
    let fb = ex.extract(&b).unwrap();
    let fa2 = ex.extract(&a).unwrap();
    assert_eq!(format!("{fa:?}"), format!("{fa2:?}"));
    assert_eq!(
        format!("{:?}", extract(&b, &paper_config()).unwrap()),
        format!("{fb:?}")
    );
    let mut reused = FeatureVector::new(ex.schema().clone());
    ex.analyse(&a).unwrap();
    ex.fill(&mut reused);
    assert_eq!(format!("{reused:?}"), format!("{fa:?}"));
}

#[test]
fn any_rate_and_length_works() {
    for (fs, secs) in [
        (10_000.0, 1.0),
        (12_000.0, 2.0),
        (25_600.0, 0.5),
        (48_828.0, 1.0),
        (1_000.0, 4.0),
    ] {
        let r = ball_screw_like(fs, secs, Some(14.126), 0.5, 4);
        for band in [BandChoice::Kurtogram, BandChoice::Full] {
            for prewhiten in [false, true] {
                let cfg = FeatureConfig {
                    band,
                    prewhiten,
                    ..paper_config()
                };
                let v = extract(&r, &cfg).unwrap_or_else(|e| panic!("{fs} Hz: {e}"));
                assert!(
                    v.get("kurtosis").is_some() && v.get("env_bpfo_h1_db").is_some(),
                    "{fs} Hz"
                );
            }
        }
    }
}

#[test]
fn errors_are_values() {
    let r = ball_screw_like(10_000.0, 1.0, None, 0.0, 5);
    let mut ex = FeatureExtractor::for_record(paper_config(), &r).unwrap();
    let short = Record::new(r.samples[..100].to_vec(), r.meta.clone());
    assert!(matches!(
        ex.extract(&short),
        Err(FeatureError::PlanMismatch { .. })
    ));
    let mut no_speed = r.clone();
    no_speed.meta.shaft_speed_hz = None;
    assert_eq!(
        ex.extract(&no_speed).unwrap_err(),
        FeatureError::MissingShaftSpeed
    );
    let mut nan = r.clone();
    nan.samples[10] = f64::NAN;
    assert!(matches!(
        ex.extract(&nan),
        Err(FeatureError::NonFinite { index: 10, .. })
    ));
    let tiny = Record::new(vec![0.0; 10], r.meta.clone());
    assert!(matches!(
        extract(&tiny, &paper_config()),
        Err(FeatureError::TooShort { .. })
    ));
    let bad = FeatureConfig {
        harmonics: 0,
        ..paper_config()
    };
    assert!(matches!(
        extract(&r, &bad),
        Err(FeatureError::BadConfig { .. })
    ));
    let band = FeatureConfig {
        band: BandChoice::Fixed {
            low_hz: 100.0,
            high_hz: 9000.0,
        },
        ..paper_config()
    };
    assert!(matches!(
        extract(&r, &band),
        Err(FeatureError::BadConfig { .. })
    ));
}

#[test]
fn feature_vector_json_round_trip() {
    let r = ball_screw_like(10_000.0, 1.0, Some(14.126), 0.5, 6);
    let v = extract(&r, &paper_config()).unwrap();
    let j = serde_json::to_string(&v).unwrap();
    let back: FeatureVector = serde_json::from_str(&j).unwrap();
    assert_eq!(back.schema().names, v.schema().names);
    for ((a, b), n) in back.values().iter().zip(v.values()).zip(&v.schema().names) {
        assert!(a == b || (a.is_nan() && b.is_nan()), "{n}");
    }
}
