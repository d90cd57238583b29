//! Property tests: the feature path and the diagnosis never panic, whatever the samples,
//! the rate, the length or the shaft speed; they return features or an error value.

use feeddiag::diagnose::bearing::{diagnose, DiagnosisConfig};
use feeddiag::features::{extract, BandChoice, FeatureConfig};
use feeddiag::machine::catalogue::lookup;
use feeddiag::record::{Record, RecordMeta};
use proptest::prelude::*;

fn any_sample() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -10.0f64..10.0,
        1 => -1e150f64..1e150,
        1 => Just(0.0),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn features_and_diagnosis_never_panic(
        samples in prop::collection::vec(any_sample(), 0..3000),
        rate in prop_oneof![Just(12_000.0), Just(48_828.0), 1.0f64..200_000.0],
        shaft in prop_oneof![Just(None), (0.01f64..500.0).prop_map(Some), Just(Some(0.0)), Just(Some(f64::NAN))],
        band in prop_oneof![Just(BandChoice::Kurtogram), Just(BandChoice::Full), (0.0f64..100.0, 100.0f64..1e5).prop_map(|(low_hz, high_hz)| BandChoice::Fixed { low_hz, high_hz })],
        prewhiten in any::<bool>(),
        harmonics in 0u32..12,
    ) {
        let mut meta = RecordMeta::new(rate, "x");
        meta.shaft_speed_hz = shaft;
        let r = Record::new(samples, meta);
        let g = lookup("skf-6205").map(|e| e.geometry);
        let cfg = FeatureConfig { bearing: g, band, prewhiten, harmonics, ..FeatureConfig::default() };
        if let Ok(v) = extract(&r, &cfg) {
            prop_assert_eq!(v.values().len(), v.schema().len());
        }
        if let Some(g) = g {
            if let Ok(d) = diagnose(&r, &DiagnosisConfig::new(g)) {
                prop_assert!((0.0..=1.0).contains(&d.confidence));
            }
        }
    }
}
