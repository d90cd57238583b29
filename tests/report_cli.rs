//! `diagnose --report` and `eval --report` on the command line: the same inputs give the
//! same bytes, the page is written whole (temporary file + rename), and bad paths are
//! refused with exit status 2 naming the flag.

use std::path::Path;
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_feeddiag")
}

fn repo(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(rel)
        .to_string_lossy()
        .into_owned()
}

fn diagnose_report(out: &Path) -> std::process::Output {
    Command::new(bin())
        .args([
            "diagnose",
            &repo("signatures/liu2023/examples/healthy.mcap"),
            "--library",
            &repo("signatures/liu2023/library.jsonl"),
            "--report",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap()
}

#[test]
fn same_inputs_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("r.html");
    let o = diagnose_report(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let first = std::fs::read(&a).unwrap();
    let o = diagnose_report(&a);
    assert!(o.status.success());
    assert_eq!(first, std::fs::read(&a).unwrap());
    let html = String::from_utf8(first).unwrap();
    assert!(html.contains("Healthy: no defect detected"));
    assert!(html.ends_with("</html>\n"));
    // Nothing left beside it.
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
}

#[test]
fn bad_report_paths_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let o = diagnose_report(&d.path().join("r.svg"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--report"));
    let input = repo("signatures/liu2023/examples/healthy.mcap");
    let o = Command::new(bin())
        .args([
            "diagnose",
            &input,
            "--library",
            &repo("signatures/liu2023/library.jsonl"),
            "--report",
            &input,
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        std::fs::metadata(&input).unwrap().len() > 1000,
        "the input is intact"
    );
    let o = Command::new(bin())
        .args([
            "eval",
            "--library",
            &repo("signatures/liu2023/library.jsonl"),
            "--cases",
            "1",
            "--report",
            d.path().join("e.txt").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--report"));
}
