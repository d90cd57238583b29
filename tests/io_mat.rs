//! The MAT v5 reader on every file of `../shared/data/` (CWRU and MFPT).
//!
//! Expected sample counts and values (first sample, sample 12345, last sample) were
//! obtained independently with SciPy 1.17.1 (`scipy.io.loadmat(f)[var].ravel()`, printed
//! with `repr`) and are hard-coded here, so these tests need no Python. Sample rates and
//! shaft speeds are checked against `labels.csv`.

use std::path::{Path, PathBuf};

use feeddiag::io::{read_record, ReadError, ReadOptions};
use feeddiag::record::Units;

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    if d.is_dir() {
        Some(d.to_path_buf())
    } else {
        eprintln!("skipping: data folder {} is absent", d.display());
        None
    }
}

/// (file, channel, samples, x[0], x[12345], x[last]) from SciPy.
const SCIPY: &[(&str, &str, usize, f64, f64, f64)] = &[
    (
        "cwru/105.mat",
        "DE",
        121265,
        -0.08300435129740519,
        -0.10574526946107785,
        0.26736822355289425,
    ),
    (
        "cwru/105.mat",
        "FE",
        121265,
        -0.40207454545454546,
        -0.36386,
        0.03307818181818182,
    ),
    (
        "cwru/105.mat",
        "BA",
        121265,
        0.06466148367952523,
        0.10799715133531158,
        -0.020158931750741845,
    ),
    (
        "cwru/118.mat",
        "DE",
        122571,
        -0.0027613972055888225,
        0.11435433133732535,
        0.021116566866267464,
    ),
    (
        "cwru/118.mat",
        "FE",
        122571,
        -0.24716181818181818,
        -0.2147,
        -0.16806181818181817,
    ),
    (
        "cwru/118.mat",
        "BA",
        122571,
        0.015531632047477748,
        0.012594302670623147,
        -0.06683430267062315,
    ),
    (
        "cwru/130.mat",
        "DE",
        121991,
        0.008527844311377245,
        1.3514602794411177,
        -0.10274021956087824,
    ),
    (
        "cwru/130.mat",
        "FE",
        121991,
        -0.40700545454545456,
        -0.5310999999999999,
        0.027325454545454545,
    ),
    (
        "cwru/130.mat",
        "BA",
        121991,
        -4.023738872403561e-05,
        0.007282967359050446,
        -0.010501958456973295,
    ),
    (
        "cwru/144.mat",
        "DE",
        122281,
        -0.16933862275449102,
        -0.4349200598802395,
        -1.161817265469062,
    ),
    (
        "cwru/144.mat",
        "FE",
        122281,
        0.12203999999999998,
        -0.011505454545454544,
        -0.059787272727272724,
    ),
    (
        "cwru/144.mat",
        "BA",
        122281,
        0.08574587537091989,
        -0.024705756676557864,
        -0.06550646884272998,
    ),
    (
        "cwru/156.mat",
        "DE",
        122281,
        -0.1020092614770459,
        0.4912038323353293,
        -0.010395848303393213,
    ),
    (
        "cwru/156.mat",
        "FE",
        122281,
        0.10539818181818181,
        -0.16621272727272726,
        0.11608181818181817,
    ),
    (
        "cwru/156.mat",
        "BA",
        122281,
        0.02281459940652819,
        -0.08200379821958458,
        0.07295038575667656,
    ),
    (
        "cwru/169.mat",
        "DE",
        121846,
        -0.22383560878243514,
        -0.09226315369261477,
        0.0030862674650698604,
    ),
    (
        "cwru/169.mat",
        "FE",
        121846,
        0.1103290909090909,
        0.06862181818181817,
        -0.005136363636363636,
    ),
    (
        "cwru/169.mat",
        "BA",
        121846,
        -0.055447121661721076,
        -0.03750124629080119,
        0.09318979228486649,
    ),
    (
        "cwru/185.mat",
        "DE",
        121846,
        -0.46781317365269465,
        0.014456726546906187,
        0.17786646706586826,
    ),
    (
        "cwru/185.mat",
        "FE",
        121846,
        0.09697454545454545,
        0.14422909090909092,
        -0.04663818181818182,
    ),
    (
        "cwru/185.mat",
        "BA",
        121846,
        0.0016497329376854602,
        0.02410219584569733,
        -0.0941152522255193,
    ),
    (
        "cwru/197.mat",
        "DE",
        121846,
        0.0022735329341317364,
        0.11716814371257485,
        -0.0262674251497006,
    ),
    (
        "cwru/197.mat",
        "FE",
        121846,
        0.12080727272727272,
        0.07211454545454546,
        -0.04663818181818182,
    ),
    (
        "cwru/197.mat",
        "BA",
        121846,
        -0.013560000000000001,
        0.027361424332344217,
        -0.013519762611275967,
    ),
    (
        "cwru/209.mat",
        "DE",
        122136,
        1.1894312375249503,
        0.20101347305389222,
        0.08649670658682634,
    ),
    (
        "cwru/209.mat",
        "FE",
        122136,
        0.21572727272727274,
        0.03965272727272728,
        -0.03246181818181818,
    ),
    (
        "cwru/209.mat",
        "BA",
        122136,
        -0.10674979228486647,
        0.07311133531157271,
        -0.041605459940652824,
    ),
    (
        "cwru/222.mat",
        "DE",
        121991,
        -0.007959321357285429,
        -0.046294011976047905,
        -0.023065788423153693,
    ),
    (
        "cwru/222.mat",
        "FE",
        121991,
        0.09122181818181817,
        -0.03143454545454545,
        0.03739272727272727,
    ),
    (
        "cwru/222.mat",
        "BA",
        121991,
        0.028649020771513354,
        0.06796094955489615,
        -0.020802729970326412,
    ),
    (
        "cwru/234.mat",
        "DE",
        122426,
        0.10436457085828342,
        -0.1441611776447106,
        -0.5863908183632734,
    ),
    (
        "cwru/234.mat",
        "FE",
        122426,
        0.10909636363636364,
        0.12327272727272726,
        0.03616,
    ),
    (
        "cwru/234.mat",
        "BA",
        122426,
        0.03557859545004946,
        0.00949835806132542,
        0.06906433234421366,
    ),
    (
        "cwru/246.mat",
        "DE",
        121701,
        0.03898443113772455,
        -0.28068790419161677,
        0.14229317365269462,
    ),
    (
        "cwru/246.mat",
        "FE",
        121701,
        -0.31208545454545455,
        0.004930909090909091,
        0.009861818181818182,
    ),
    (
        "cwru/246.mat",
        "BA",
        121701,
        0.08097752720079131,
        -0.17467319485657765,
        -0.11301436201780417,
    ),
    (
        "cwru/258.mat",
        "DE",
        121846,
        0.13238463073852297,
        0.05076097804391217,
        -0.07268972055888223,
    ),
    (
        "cwru/258.mat",
        "FE",
        121846,
        0.11690363636363636,
        -0.003698181818181818,
        -0.11895818181818181,
    ),
    (
        "cwru/258.mat",
        "BA",
        121846,
        0.01384166172106825,
        -0.03806456973293769,
        0.014203798219584571,
    ),
    (
        "cwru/3001.mat",
        "DE",
        120801,
        1.8379673,
        0.0394693,
        0.984698,
    ),
    (
        "cwru/3005.mat",
        "DE",
        120801,
        -0.2652988,
        1.1344372,
        -1.2597624,
    ),
    (
        "cwru/97.mat",
        "DE",
        243938,
        0.05319692307692307,
        -0.028371692307692306,
        0.04693846153846153,
    ),
    (
        "cwru/97.mat",
        "FE",
        243938,
        0.14566727272727273,
        -0.012943636363636362,
        0.09019454545454544,
    ),
    (
        "mfpt/InnerRaceFault_vload_1.mat",
        "gs",
        146484,
        -0.1762558,
        -0.7115451,
        -0.3933298,
    ),
    (
        "mfpt/OuterRaceFault_vload_1.mat",
        "gs",
        146484,
        -0.06989686,
        -1.212046,
        0.05329636,
    ),
    (
        "mfpt/OuterRaceFault_vload_4.mat",
        "gs",
        146484,
        -0.6417344,
        0.4289674,
        -1.351225,
    ),
];

fn opts(channel: &str) -> ReadOptions {
    ReadOptions {
        channel: Some(channel.to_string()),
        ..Default::default()
    }
}

#[test]
fn every_file_matches_scipy() {
    let Some(dir) = data_dir() else { return };
    for &(file, ch, n, first, mid, last) in SCIPY {
        let r =
            read_record(&dir.join(file), &opts(ch)).unwrap_or_else(|e| panic!("{file} {ch}: {e}"));
        assert_eq!(r.len(), n, "{file} {ch}");
        assert_eq!(r.samples[0].to_bits(), first.to_bits(), "{file} {ch} x[0]");
        assert_eq!(
            r.samples[12345].to_bits(),
            mid.to_bits(),
            "{file} {ch} x[12345]"
        );
        assert_eq!(
            r.samples[n - 1].to_bits(),
            last.to_bits(),
            "{file} {ch} x[last]"
        );
        assert_eq!(r.meta.units, Units::StandardGravity);
        assert_eq!(r.meta.channel, ch);
    }
}

/// Rates and speeds against labels.csv, for every row, with the default channel.
#[test]
fn rates_and_speeds_match_labels() {
    let Some(dir) = data_dir() else { return };
    let labels = std::fs::read_to_string(dir.join("labels.csv")).unwrap();
    let mut rows = 0;
    for line in labels.lines().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        let (file, fs) = (cols[0], cols[1].parse::<f64>().unwrap());
        let r = read_record(&dir.join(file), &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(r.meta.sample_rate_hz, fs, "{file}: {:?}", r.meta.warnings);
        // rpm_var: `X105RPM=1797`, `none`, or `bearing.rate=25 Hz (shaft)`.
        let rpm_var = line
            .split(',')
            .find(|c| c.contains("RPM=") || c.contains("rate=") || *c == "none")
            .unwrap();
        let want = if let Some((_, v)) = rpm_var.split_once("RPM=") {
            Some(v.parse::<f64>().unwrap() / 60.0)
        } else if rpm_var.starts_with("bearing.rate=") {
            Some(25.0)
        } else {
            None
        };
        assert_eq!(r.meta.shaft_speed_hz, want, "{file}");
        if file.starts_with("mfpt") {
            assert_eq!(r.meta.channel, "gs");
            assert!(r.meta.attributes.contains_key("load_lbf"));
        } else {
            assert_eq!(r.meta.channel, "DE");
            // The rate was inferred, and says so.
            assert!(
                r.meta.warnings.iter().any(|w| w.contains("inferred")),
                "{file}"
            );
        }
        rows += 1;
    }
    assert_eq!(rows, 19);
}

#[test]
fn fs_overrides_and_missing_channels_are_named() {
    let Some(dir) = data_dir() else { return };
    let p = dir.join("cwru/105.mat");
    let r = read_record(
        &p,
        &ReadOptions {
            sample_rate_hz: Some(48_000.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(r.meta.sample_rate_hz, 48_000.0);
    let e = read_record(&dir.join("cwru/3001.mat"), &opts("FE")).unwrap_err();
    assert!(matches!(e, ReadError::NoChannel { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("3001.mat") && msg.contains("'FE'") && msg.contains("DE"),
        "{msg}"
    );
    let r = read_record(&dir.join("cwru/3001.mat"), &ReadOptions::default()).unwrap();
    assert!(
        r.meta.warnings.iter().any(|w| w.contains("X056")),
        "{:?}",
        r.meta.warnings
    );
    let e = read_record(&dir.join("mfpt/InnerRaceFault_vload_1.mat"), &opts("DE")).unwrap_err();
    assert!(matches!(e, ReadError::NoChannel { .. }), "{e}");
}

#[test]
fn truncated_real_file_names_the_variable() {
    let Some(dir) = data_dir() else { return };
    let bytes = std::fs::read(dir.join("cwru/105.mat")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("cut.mat");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let msg = read_record(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("cut.mat") && msg.contains("expected"), "{msg}");
    // Compressed (MFPT) truncated too.
    let bytes = std::fs::read(dir.join("mfpt/OuterRaceFault_vload_1.mat")).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() - 100]).unwrap();
    let msg = read_record(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("variable #1") && msg.contains("expected"),
        "{msg}"
    );
}
