//! Streaming sources: the samples do not depend on the chunk size, a file read as a
//! stream equals the file read whole, and streams from a pipe carry the same metadata.

use std::io::Cursor;

use feeddiag::io::{
    collect, open_file_source, open_stream, read_record, write_record, ReadOptions, SampleSource,
    StreamFormat,
};
use feeddiag::record::{Record, RecordMeta, Units};

fn record() -> Record {
    let mut meta = RecordMeta::new(25_600.0, "nut");
    meta.units = Units::MetrePerSecondSquared;
    meta.shaft_speed_hz = Some(16.0 / std::f64::consts::TAU);
    let x = (0..40_000)
        .map(|i| ((i as f64) * 0.003).sin() * 1e-3)
        .collect();
    Record::new(x, meta)
}

fn drain(src: &mut dyn SampleSource, chunk: usize) -> Vec<f64> {
    let mut out = Vec::new();
    loop {
        let before = out.len();
        let n = src.read_chunk(&mut out, chunk).unwrap();
        assert!(n <= chunk && out.len() == before + n);
        if n == 0 {
            return out;
        }
    }
}

#[test]
fn chunking_does_not_change_the_samples() {
    let dir = tempfile::tempdir().unwrap();
    let rec = record();
    for ext in ["mcap", "csv", "wav"] {
        let p = dir.path().join(format!("s.{ext}"));
        write_record(&p, &rec).unwrap();
        let whole = read_record(&p, &ReadOptions::default()).unwrap();
        for chunk in [1, 7, 1000, 1 << 20] {
            let mut src = open_file_source(&p, &ReadOptions::default()).unwrap();
            assert_eq!(src.meta().sample_rate_hz, rec.meta.sample_rate_hz, "{ext}");
            assert_eq!(src.meta().channel, "nut", "{ext}");
            let got = drain(src.as_mut(), chunk);
            assert_eq!(got.len(), whole.len(), "{ext} {chunk}");
            assert!(
                got.iter()
                    .zip(&whole.samples)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{ext} {chunk}"
            );
        }
        // A whole-file source reports the file's warnings once.
        let mut src = open_file_source(&p, &ReadOptions::default()).unwrap();
        let c = collect(src.as_mut()).unwrap();
        assert_eq!(c.meta.warnings, whole.meta.warnings, "{ext}");
    }
}

#[test]
fn pipes_give_what_files_give() {
    let dir = tempfile::tempdir().unwrap();
    let rec = record();
    for (ext, fmt) in [("mcap", StreamFormat::Mcap), ("csv", StreamFormat::Csv)] {
        let p = dir.path().join(format!("p.{ext}"));
        write_record(&p, &rec).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let mut src = open_stream(
            Box::new(Cursor::new(bytes)),
            fmt,
            &ReadOptions::default(),
            "stdin",
        )
        .unwrap();
        let got = collect(src.as_mut()).unwrap();
        let mut want = read_record(&p, &ReadOptions::default()).unwrap();
        want.meta.source = "stdin".into();
        assert_eq!(got, want, "{ext}");
    }
    // Raw f32le needs --fs, and says so.
    let raw: Vec<u8> = [0.5f32, -0.25, 8.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let e = open_stream(
        Box::new(Cursor::new(raw.clone())),
        StreamFormat::F32Le,
        &ReadOptions::default(),
        "stdin",
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("--fs"), "{e}");
    let opts = ReadOptions {
        sample_rate_hz: Some(1000.0),
        ..Default::default()
    };
    let fmt: StreamFormat = "f32le".parse().unwrap();
    let mut src = open_stream(Box::new(Cursor::new(raw)), fmt, &opts, "stdin").unwrap();
    assert_eq!(collect(src.as_mut()).unwrap().samples, [0.5, -0.25, 8.0]);
}
