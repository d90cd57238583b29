//! WAV and CSV through the public entry points: bit-exact round trips, every PCM depth,
//! and the errors that bad files give.

use std::path::Path;

use feeddiag::io::{read_record, wav, write_record, ReadError, ReadOptions, WriteError};
use feeddiag::record::{Record, RecordMeta, Units};

fn sample_record() -> Record {
    let mut meta = RecordMeta::new(48_828.0, "gs");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(25.0);
    meta.attributes.insert("load_lbf".into(), "150".into());
    // Values that stress formatting: subnormals, thirds, negative zero, large and tiny.
    let mut x: Vec<f64> = (0..5000)
        .map(|i| (i as f64 * 0.37).sin() * 1.0e-3 + (i as f64) / 3.0)
        .collect();
    x.extend([5e-324, -0.0, f64::MAX, f64::MIN_POSITIVE, 1.0 / 3.0]);
    Record::new(x, meta)
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn wav_and_csv_round_trips_are_bit_exact() {
    let dir = tempfile::tempdir().unwrap();
    let rec = sample_record();
    for ext in ["wav", "csv"] {
        let p = dir.path().join(format!("r.{ext}"));
        write_record(&p, &rec).unwrap();
        let back = read_record(&p, &ReadOptions::default()).unwrap();
        assert!(same_bits(&back.samples, &rec.samples), "{ext}");
        assert_eq!(
            back.meta.sample_rate_hz.to_bits(),
            rec.meta.sample_rate_hz.to_bits()
        );
        assert_eq!(back.meta.channel, "gs", "{ext}");
        assert_eq!(back.meta.units, Units::StandardGravity, "{ext}");
        assert_eq!(back.meta.shaft_speed_hz, Some(25.0), "{ext}");
        assert_eq!(back.meta.attributes, rec.meta.attributes, "{ext}");
        // Written again, the bytes are the same.
        let p2 = dir.path().join(format!("r2.{ext}"));
        let mut again = back.clone();
        again.meta.source = rec.meta.source.clone();
        write_record(&p2, &again).unwrap();
        assert_eq!(
            std::fs::read(&p).unwrap(),
            std::fs::read(&p2).unwrap(),
            "{ext}"
        );
    }
}

#[test]
fn pcm_and_float32_wavs_read() {
    let dir = tempfile::tempdir().unwrap();
    let x = [0.0, 0.5, -0.25, -1.0];
    for bits in [8u16, 16, 24, 32] {
        let p = dir.path().join(format!("p{bits}.wav"));
        std::fs::write(&p, wav::encode_pcm(&x, 12_000, bits)).unwrap();
        let r = read_record(&p, &ReadOptions::default()).unwrap();
        assert_eq!(r.samples, x, "{bits}");
        assert_eq!(r.meta.sample_rate_hz, 12_000.0);
    }
    // IEEE float 32, stereo, hand-built: channel 1 picked by index.
    let mut b = Vec::new();
    let frames: [[f32; 2]; 3] = [[0.5, -0.5], [0.25, 1.5], [-2.0, 3.0]];
    let data: Vec<u8> = frames
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    b.extend(b"RIFF");
    b.extend((36 + data.len() as u32).to_le_bytes());
    b.extend(b"WAVEfmt ");
    b.extend(16u32.to_le_bytes());
    b.extend(3u16.to_le_bytes());
    b.extend(2u16.to_le_bytes());
    b.extend(1000u32.to_le_bytes());
    b.extend(8000u32.to_le_bytes());
    b.extend(8u16.to_le_bytes());
    b.extend(32u16.to_le_bytes());
    b.extend(b"data");
    b.extend((data.len() as u32).to_le_bytes());
    b.extend(&data);
    let p = dir.path().join("f32.wav");
    std::fs::write(&p, &b).unwrap();
    let opts = ReadOptions {
        channel: Some("1".into()),
        ..Default::default()
    };
    let r = read_record(&p, &opts).unwrap();
    assert_eq!(r.samples, [-0.5, 1.5, 3.0]);
    let opts = ReadOptions {
        channel: Some("2".into()),
        ..Default::default()
    };
    assert!(matches!(
        read_record(&p, &opts),
        Err(ReadError::NoChannel { .. })
    ));
    // Truncated: names the data chunk.
    std::fs::write(&p, &b[..b.len() - 3]).unwrap();
    let msg = read_record(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("f32.wav") && msg.contains("chunk 'data'"),
        "{msg}"
    );
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8]); 6] = [
        ("empty.csv", b""),
        ("header_only.csv", b"time,x\n"),
        ("words.csv", b"time,x\n0,1\n1,abc\n"),
        ("nan.csv", b"# sample_rate_hz=10\nx\n1\nNaN\n"),
        ("empty.wav", b""),
        ("empty.mat", b""),
    ];
    for (name, bytes) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = read_record(&p, &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains(name), "{name}: {e}");
    }
    // NaN in a float WAV (written past the writer's check) and an infinity in a MAT file:
    // the record's validation names the sample.
    let nan = Record::new(vec![0.0, 1.0, f64::NAN], RecordMeta::new(10.0, "x"));
    let mut b = Vec::new();
    wav::write_wav(&mut b, &nan).unwrap();
    let p = dir.path().join("nan_in.wav");
    std::fs::write(&p, b).unwrap();
    let e = read_record(&p, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(e, ReadError::Record(_)) && e.to_string().contains("sample 2"),
        "{e}"
    );
    let mut m = vec![b' '; 128];
    m[..10].copy_from_slice(b"MATLAB 5.0");
    m[126..128].copy_from_slice(b"IM");
    let el = |typ: u32, d: &[u8]| {
        let mut v = typ.to_le_bytes().to_vec();
        v.extend((d.len() as u32).to_le_bytes());
        v.extend(d);
        while !v.len().is_multiple_of(8) {
            v.push(0);
        }
        v
    };
    let mut body = el(6, &[6, 0, 0, 0, 0, 0, 0, 0]);
    body.extend(el(5, &[2, 0, 0, 0, 1, 0, 0, 0]));
    body.extend(el(1, b"X105_DE_time"));
    body.extend(el(
        9,
        &[1.0f64.to_le_bytes(), f64::INFINITY.to_le_bytes()].concat(),
    ));
    m.extend(el(14, &body));
    let p = dir.path().join("105.mat");
    std::fs::write(&p, &m).unwrap();
    let e = read_record(&p, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("sample 1 is inf"), "{e}");
    // Non-numeric MAT data where samples are expected.
    let mut body = el(6, &[4, 0, 0, 0, 0, 0, 0, 0]);
    body.extend(el(5, &[1, 0, 0, 0, 2, 0, 0, 0]));
    body.extend(el(1, b"X105_DE_time"));
    body.extend(el(4, &[b'h', 0, b'i', 0]));
    let mut m2 = m[..128].to_vec();
    m2.extend(el(14, &body));
    std::fs::write(&p, &m2).unwrap();
    let e = read_record(&p, &ReadOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("variable 'X105_DE_time'") && msg.contains("char 1x2"),
        "{msg}"
    );
    let e = read_record(Path::new("/nonexistent/x.csv"), &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, ReadError::Io { .. }));
    // Writing NaN or to an unknown extension fails and leaves nothing.
    let bad = Record::new(vec![1.0, f64::NAN], RecordMeta::new(10.0, "x"));
    let p = dir.path().join("nan.wav");
    assert!(matches!(
        write_record(&p, &bad),
        Err(WriteError::InvalidRecord { .. })
    ));
    assert!(!p.exists());
    let p = dir.path().join("x.xyz");
    assert!(matches!(
        write_record(&p, &sample_record()),
        Err(WriteError::UnsupportedFormat { .. })
    ));
}

#[test]
fn cwru_file_survives_wav_and_csv() {
    let d = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/cwru/105.mat"
    ));
    if !d.exists() {
        eprintln!("skipping: {} is absent", d.display());
        return;
    }
    let rec = read_record(d, &ReadOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for ext in ["wav", "csv"] {
        let p = dir.path().join(format!("105.{ext}"));
        write_record(&p, &rec).unwrap();
        let back = read_record(&p, &ReadOptions::default()).unwrap();
        assert!(same_bits(&back.samples, &rec.samples), "{ext}");
        assert_eq!(back.meta.shaft_speed_hz, rec.meta.shaft_speed_hz);
    }
}
