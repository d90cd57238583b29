//! Kurtosis of every CWRU drive-end channel against Smith & Randall's (2015) published
//! values (`sr_kurt_DE` in `../shared/data/labels.csv`), through `read_record`.
//!
//! Skips, saying why, when the data folder is absent.

use std::path::PathBuf;

use feeddiag::features::TimeFeatures;
use feeddiag::io::{read_record, ReadOptions};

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

/// Split one CSV line, honouring double quotes.
fn split_csv(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

#[test]
fn drive_end_kurtosis_matches_smith_randall_within_one_percent() {
    let Some(dir) = data_dir() else { return };
    let text = std::fs::read_to_string(dir.join("labels.csv")).unwrap();
    let mut lines = text.lines();
    let header = split_csv(lines.next().unwrap());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (file_col, kurt_col) = (col("file"), col("sr_kurt_DE"));
    let mut checked = 0;
    let mut report = Vec::new();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let row = split_csv(line);
        if !row[file_col].starts_with("cwru/") {
            continue;
        }
        let want: f64 = row[kurt_col].parse().unwrap();
        let opts = ReadOptions {
            channel: Some("DE".into()),
            ..ReadOptions::default()
        };
        let rec = read_record(&dir.join(&row[file_col]), &opts).unwrap();
        let got = TimeFeatures::compute(&rec.samples).unwrap().kurtosis;
        let err = (got / want - 1.0) * 100.0;
        report.push(format!(
            "{} {got:.4} vs {want} ({err:+.3} %)",
            row[file_col]
        ));
        assert!(
            err.abs() < 1.0,
            "{}: kurtosis {got} vs {want}",
            row[file_col]
        );
        checked += 1;
    }
    eprintln!("{}", report.join("\n"));
    assert_eq!(checked, 16, "every CWRU file of labels.csv");
}
