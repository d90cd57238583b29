//! A build killed with SIGKILL at random moments (seeded) and resumed gives the same file
//! as an uninterrupted build: the journal loses no finished cell and redoes none.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const GRID: &str = r#"
machine = "machine.toml"
[simulation]
settle_s = 0.05
duration_s = 0.1
sample_rate_hz = 5000
rtol = 1e-5
[defects]
shapes = ["none", "rectangle", "half-sine", "triangle"]
depths_mm = { from = 0.001, to = 0.1, count = 4, scale = "log" }
lengths_mm = [2.0, 5.0]
widths_mm = 3.0
[operating]
speeds_rad_s = [16.0, 24.0]
excitations_hz = 120.0
forces_n = 50.0
[noise]
snr_db = 30
seed = 11
[features]
keep = ["rms", "kurtosis", "env_bpfo_*"]
[resonances]
from_hz = 100
to_hz = 160
step_hz = 20
min_window_s = 0.05
"#;

fn build(grid: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_feeddiag"));
    c.args(["library", "build"])
        .arg(grid)
        .arg("-o")
        .arg(out)
        .args(["--quiet", "--threads", "2"])
        .args(extra);
    c
}

/// xorshift64*: a seeded, portable source of kill times.
fn next(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn sigkill_and_resume_gives_the_uninterrupted_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let machine = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023/machine.toml");
    std::fs::copy(machine, d.join("machine.toml")).unwrap();
    let grid = d.join("grid.toml");
    std::fs::write(&grid, GRID).unwrap();

    let reference = d.join("reference.jsonl");
    let t0 = Instant::now();
    let st = build(&grid, &reference, &[]).status().unwrap();
    assert!(st.success());
    let full_s = t0.elapsed().as_secs_f64();

    let out = d.join("killed.jsonl");
    let journal = d.join("killed.jsonl.journal");
    let mut rng = 0x9E37_79B9_7F4A_7C15u64 ^ 2023;
    let mut kills = 0;
    let mut journal_sizes = vec![];
    for round in 0..3 {
        let extra: &[&str] = if round == 0 { &[] } else { &["--resume"] };
        let mut child = build(&grid, &out, extra).spawn().unwrap();
        // Somewhere in the first 80 % of an uninterrupted build's time.
        let wait = Duration::from_secs_f64((0.05 + 0.75 * next(&mut rng)) * full_s);
        std::thread::sleep(wait);
        match child.try_wait().unwrap() {
            Some(st) => {
                assert!(st.success(), "round {round}: {st:?}");
                break;
            }
            None => {
                child.kill().unwrap(); // SIGKILL on Unix
                let st = child.wait().unwrap();
                assert!(!st.success());
                kills += 1;
                assert!(!out.exists() || journal.exists());
                if journal.exists() {
                    journal_sizes.push(std::fs::metadata(&journal).unwrap().len());
                }
            }
        }
    }
    // Finish.
    if !out.exists() {
        let o = build(&grid, &out, &["--resume", "--json"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        eprintln!("{kills} kills, journal sizes {journal_sizes:?}, final run: {report}");
        if kills > 0 && journal_sizes.iter().any(|&s| s > 200) {
            assert!(report["cells_resumed"].as_u64().unwrap() > 0, "{report}");
        }
    }
    eprintln!("{kills} kills; journal sizes after them (bytes): {journal_sizes:?}");
    assert!(kills > 0, "the build always finished before the kill");
    assert!(!journal.exists());
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(&reference).unwrap(),
        "resumed build differs from the uninterrupted one"
    );
}

#[test]
fn a_journal_in_the_way_needs_resume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let machine = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023/machine.toml");
    std::fs::copy(machine, d.join("machine.toml")).unwrap();
    let grid = d.join("grid.toml");
    std::fs::write(&grid, GRID).unwrap();
    let out = d.join("lib.jsonl");
    std::fs::write(d.join("lib.jsonl.journal"), "garbage").unwrap();
    let o = build(&grid, &out, &[]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = build(&grid, &out, &["--resume"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("journal"));
    // A journal of another shard is refused too.
    std::fs::remove_file(d.join("lib.jsonl.journal")).unwrap();
    let mut child = build(&grid, &out, &["--shard", "1/2"]).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(150));
    let _ = child.kill();
    let _ = child.wait();
    if d.join("lib.jsonl.journal").exists() {
        let o = build(&grid, &out, &["--resume"]).output().unwrap();
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("another build"));
    }
}
