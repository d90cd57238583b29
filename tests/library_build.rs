//! `feeddiag library`: the same grid built twice, with 1 and 2 threads, and as 3 shards
//! merged, gives the same bytes; damaged files exit 2 saying what is wrong; `info --json`
//! keys; grid errors name the field.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A grid small enough to build in well under a second: 26 cells, 52 points.
pub const TINY_GRID: &str = r#"
machine = "machine.toml"
[simulation]
settle_s = 0.05
duration_s = 0.1
sample_rate_hz = 5000
quantity = "displacement"
rtol = 1e-5
[defects]
shapes = ["none", "rectangle", "triangle"]
depths_mm = { from = 0.001, to = 0.1, count = 3, scale = "log" }
lengths_mm = [2.0, 5.0]
widths_mm = 3.0
[operating]
speeds_rad_s = [16.0, 24.0]
excitations_hz = 120.0
forces_n = [50.0, 100.0]
[noise]
snr_db = 30
seed = 7
[features]
keep = ["rms", "kurtosis", "env_bpfo_*", "band_*"]
[resonances]
from_hz = 100
to_hz = 160
step_hz = 20
min_window_s = 0.05
"#;

fn feeddiag(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
        .args(args)
        .output()
        .expect("run feeddiag");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let (code, out, err) = feeddiag(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    out
}

fn setup(grid: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let machine = Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023/machine.toml");
    std::fs::copy(machine, dir.path().join("machine.toml")).unwrap();
    let g = dir.path().join("grid.toml");
    std::fs::write(&g, grid).unwrap();
    (dir, g)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn builds_are_byte_identical_across_threads_and_shards() {
    let (dir, grid) = setup(TINY_GRID);
    let d = dir.path();
    let mut outputs = vec![];
    for threads in ["1", "2"] {
        for run in 0..2 {
            let out = d.join(format!("whole-{threads}-{run}.jsonl"));
            ok(&[
                "library",
                "build",
                s(&grid),
                "-o",
                s(&out),
                "--threads",
                threads,
                "--quiet",
            ]);
            assert!(!d
                .join(format!("whole-{threads}-{run}.jsonl.journal"))
                .exists());
            outputs.push(out);
        }
        let mut shards = vec![];
        for k in 1..=3 {
            let out = d.join(format!("shard-{threads}-{k}.jsonl"));
            let spec = format!("{k}/3");
            ok(&[
                "library",
                "build",
                s(&grid),
                "-o",
                s(&out),
                "--shard",
                &spec,
                "--threads",
                threads,
                "--quiet",
            ]);
            shards.push(out);
        }
        let merged = d.join(format!("merged-{threads}.jsonl"));
        // Order of the inputs does not matter.
        ok(&[
            "library",
            "merge",
            s(&shards[2]),
            s(&shards[0]),
            s(&shards[1]),
            "-o",
            s(&merged),
        ]);
        outputs.push(merged);
    }
    let reference = std::fs::read(&outputs[0]).unwrap();
    for o in &outputs[1..] {
        assert!(
            std::fs::read(o).unwrap() == reference,
            "{} differs",
            o.display()
        );
    }
    let lib = feeddiag::library::SignatureLibrary::load(&outputs[0]).unwrap();
    assert_eq!(lib.len(), 52);
    assert!(lib.is_complete());
    let shard = feeddiag::library::SignatureLibrary::load(&d.join("shard-1-2.jsonl")).unwrap();
    assert!(!shard.is_complete());
    // Shards are balanced: 26 cells of 2 points in 3 parts → 9, 9, 8 cells.
    assert_eq!(shard.len(), 18);
    // A shard is no library to diagnose against (it may lack the healthy entry every
    // match is judged against): refused, naming the merge; the merged one is matched.
    let e = feeddiag::diagnose::matcher::Matcher::new(&shard).unwrap_err();
    assert!(e.to_string().contains("merge the shards"), "{e}");
    assert!(feeddiag::diagnose::matcher::Matcher::new(&lib).is_ok());
}

#[test]
fn merge_refuses_incomplete_overlapping_and_foreign_shards() {
    let (dir, grid) = setup(TINY_GRID);
    let d = dir.path();
    let part = |k: usize, n: usize, g: &Path, name: &str| {
        let out = d.join(name);
        ok(&[
            "library",
            "build",
            s(g),
            "-o",
            s(&out),
            "--shard",
            &format!("{k}/{n}"),
            "--quiet",
        ]);
        out
    };
    let a = part(1, 2, &grid, "a.jsonl");
    let b = part(2, 2, &grid, "b.jsonl");
    let out = d.join("m.jsonl");
    let (code, _, err) = feeddiag(&["library", "merge", s(&a), "-o", s(&out)]);
    assert_eq!(code, 2);
    assert!(err.contains("incomplete"), "{err}");
    let (code, _, err) = feeddiag(&["library", "merge", s(&a), s(&b), s(&a), "-o", s(&out)]);
    assert_eq!(code, 2);
    assert!(err.contains("overlap"), "{err}");
    let other = d.join("other.toml");
    std::fs::write(&other, TINY_GRID.replace("seed = 7", "seed = 8")).unwrap();
    let c = part(2, 2, &other, "c.jsonl");
    let (code, _, err) = feeddiag(&["library", "merge", s(&a), s(&c), "-o", s(&out)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("different builds") && err.contains("grid"),
        "{err}"
    );
    assert!(!out.exists());
    ok(&["library", "merge", s(&b), s(&a), "-o", s(&out)]);
}

#[test]
fn damaged_files_exit_2_saying_which() {
    let (dir, grid) = setup(TINY_GRID);
    let d = dir.path();
    let lib = d.join("lib.jsonl");
    ok(&["library", "build", s(&grid), "-o", s(&lib), "--quiet"]);
    let text = std::fs::read_to_string(&lib).unwrap();
    let lines: Vec<&str> = text.lines().collect();

    let check = |name: &str, content: &str, expect: &str| {
        let p = d.join(name);
        std::fs::write(&p, content).unwrap();
        for args in [
            vec!["library", "info", s(&p), "--json"],
            vec!["library", "info", s(&p)],
        ] {
            let (code, _, err) = feeddiag(&args);
            assert_eq!(code, 2, "{name}: {err}");
            assert!(
                err.contains(expect),
                "{name}: expected '{expect}' in: {err}"
            );
        }
        assert!(feeddiag::library::SignatureLibrary::load(&p)
            .unwrap_err()
            .to_string()
            .contains(expect));
    };
    check(
        "v2.jsonl",
        &text.replacen("\"format_version\":1", "\"format_version\":2", 1),
        "format version 2",
    );
    let cut = text.len() - lines[lines.len() - 1].len() / 2;
    check("cut.jsonl", &text[..cut], "truncated");
    let whole_lines: usize = lines.len() - 5;
    let short: String = lines[..whole_lines]
        .iter()
        .map(|l| format!("{l}\n"))
        .collect();
    check("short.jsonl", &short, "truncated");
    let mut bad = lines.clone();
    let broken = bad[7].replacen("\"shape\":\"", "\"shape\":\"hexagon", 1);
    bad[7] = &broken;
    let bad_text: String = bad.iter().map(|l| format!("{l}\n")).collect();
    check("bad.jsonl", &bad_text, "bad entry at line 8");
    let mut altered = lines.clone();
    let changed = altered[3].replacen("\"force_n\":50.0", "\"force_n\":51.0", 1);
    assert_ne!(changed, altered[3]);
    altered[3] = &changed;
    let altered_text: String = altered.iter().map(|l| format!("{l}\n")).collect();
    check("altered.jsonl", &altered_text, "checksum mismatch");
    check("empty.jsonl", "", "not a signature library");
    check("other.jsonl", "{\"hello\":1}\n", "not a signature library");
}

#[test]
fn info_json_keys() {
    let (dir, grid) = setup(TINY_GRID);
    let lib = dir.path().join("lib.jsonl");
    ok(&["library", "build", s(&grid), "-o", s(&lib), "--quiet"]);
    let v: serde_json::Value =
        serde_json::from_str(&ok(&["library", "info", s(&lib), "--json"])).unwrap();
    assert_eq!(v["entries"], 52);
    assert_eq!(v["format_version"], 1);
    assert_eq!(v["whole"], true);
    assert_eq!(v["complete"], true);
    assert_eq!(v["engine_version"], env!("CARGO_PKG_VERSION"));
    assert!(v["size_bytes"].as_u64().unwrap() > 1000);
    let names: Vec<&str> = v["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(&names[..2], &["rms", "kurtosis"]);
    assert!(names.contains(&"env_bpfo_h1_db"));
    assert!(!names.contains(&"env_bpfi_h1_db"));
    assert_eq!(v["grid"]["operating"]["speeds_rad_s"][1], 24.0);
    assert!(v["machine"]["bearing"]["balls_per_row"].as_u64() == Some(13));
}

#[test]
fn grid_errors_name_the_field() {
    for (change, expect) in [
        (("widths_mm = 3.0", "widths_mm = 3.0\nwidth = 2"), "width"),
        (
            (
                "count = 3, scale = \"log\"",
                "count = 3, scale = \"log\", step = 1",
            ),
            "step",
        ),
        (("from = 0.001", "from = 0.0"), "defects.depths_mm"),
        (
            ("forces_n = [50.0, 100.0]", "forces_n = [50.0, -1.0]"),
            "operating.forces_n",
        ),
        (
            ("sample_rate_hz = 5000", "sample_rate_hz = -5"),
            "simulation.sample_rate_hz",
        ),
        (("\"band_*\"", "\"band_*\", \"nonsense\""), "features.keep"),
        (
            (
                "speeds_rad_s = [16.0, 24.0]",
                "speeds_rad_s = [16.0, 2400.0]",
            ),
            "operating.speeds_rad_s",
        ),
        (("shapes = [\"none\",", "shapes = [\"hexagon\","), "hexagon"),
        (
            (
                "min_window_s = 0.05",
                "min_window_s = 0.05\nlinear_below = 1.0",
            ),
            "resonances.linear_below",
        ),
        (
            (
                "min_window_s = 0.05",
                "min_window_s = 0.05\nlinear_scope = \"some\"",
            ),
            "linear_scope",
        ),
    ] {
        let (dir, grid) = setup(&TINY_GRID.replacen(change.0, change.1, 1));
        let out = dir.path().join("x.jsonl");
        let (code, _, err) = feeddiag(&["library", "build", s(&grid), "-o", s(&out), "--quiet"]);
        assert_eq!(code, 2, "{change:?}: {err}");
        assert!(
            err.contains(expect),
            "{change:?}: expected '{expect}' in: {err}"
        );
        assert!(!out.exists());
    }
    let (dir, grid) = setup(TINY_GRID);
    let out = dir.path().join("x.jsonl");
    let (code, _, err) = feeddiag(&[
        "library",
        "build",
        s(&grid),
        "-o",
        s(&out),
        "--shard",
        "4/3",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("shard"), "{err}");
}
