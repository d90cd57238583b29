//! The `machine` and `simulate` commands as scripts use them: JSON keys, exit codes and
//! messages on bad input.

mod common;
use common::feeddiag;

fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = feeddiag(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}): {out}"))
}

#[test]
fn machine_json_keys() {
    let v = json(&["machine", "--json"]);
    for key in [
        "bpfo_hz",
        "bpfi_hz",
        "bsf_hz",
        "ftf_hz",
        "k_bearing",
        "k_nut",
        "x_b0_m",
        "x_n0_m",
    ] {
        assert!(
            v[key].as_f64().is_some_and(|x| x > 0.0),
            "{key}: {}",
            v[key]
        );
    }
    assert!((v["bpfo_hz"].as_f64().unwrap() - 14.126).abs() < 1e-3);
    let f: Vec<f64> = v["natural_frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(f.len(), 3);
    assert!(f.windows(2).all(|w| w[0] < w[1]), "ascending: {f:?}");
    assert_eq!(v["damping_ratios"].as_array().unwrap().len(), 3);
    // The worktable lowers the first mode; so does moving the nut away from the bearing.
    let wt = json(&["machine", "--json", "--worktable"]);
    assert!(wt["natural_frequencies_hz"][0].as_f64().unwrap() < f[0]);
    let far = json(&["machine", "--json", "--nut-position", "0.7"]);
    assert!(far["natural_frequencies_hz"][0].as_f64().unwrap() < f[0]);
    let slow = json(&["machine", "--json", "--speed", "8"]);
    assert!((slow["bpfo_hz"].as_f64().unwrap() - 14.126 / 2.0).abs() < 1e-3);
}

#[test]
fn simulate_json_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let v = json(&[
        "simulate",
        "--shape",
        "half-sine",
        "--duration",
        "0.2",
        "--settle",
        "0.1",
        "--kinematics",
        "-o",
        csv.to_str().unwrap(),
        "--json",
    ]);
    for key in ["rms_m", "ptp_m", "crest_factor", "kurtosis"] {
        assert!(v[key].as_f64().is_some_and(|x| x > 0.0), "{key}");
    }
    assert!(v["rhs_evaluations"].as_u64().unwrap() > 1000);
    assert_eq!(v["samples"].as_u64(), Some(2000));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,x_m,q1_m,q2_m,q3_m,v3_m_s,a3_m_s2"));
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(first.len(), 7);
    assert!(
        (first[0] - 0.1).abs() < 1e-12,
        "window starts after --settle"
    );
    assert_eq!(text.lines().count(), 2001);
    // Same inputs, same bytes.
    let csv2 = dir.path().join("run2.csv");
    let _ = json(&[
        "simulate",
        "--shape",
        "half-sine",
        "--duration",
        "0.2",
        "--settle",
        "0.1",
        "--kinematics",
        "-o",
        csv2.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(std::fs::read(&csv).unwrap(), std::fs::read(&csv2).unwrap());
}

/// Bad input exits 2 with a message naming what was wrong, and leaves no output file.
#[test]
fn bad_input_exits_2_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let misspelt = dir.path().join("misspelt.toml");
    let text = feeddiag::machine::Machine::liu2023().to_toml();
    std::fs::write(&misspelt, text.replace("lead_mm", "leed_mm")).unwrap();
    let negative = dir.path().join("negative.toml");
    std::fs::write(&negative, text.replace("mass_kg = 10.6", "mass_kg = -10.6")).unwrap();
    let garbage = dir.path().join("garbage.toml");
    std::fs::write(&garbage, b"\x00\xff not toml [[[").unwrap();
    let out = dir.path().join("never.csv");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["simulate", "--shape", "hexagon", "-o", o], "hexagon"),
        (
            vec!["simulate", "--shape", "half-sine", "--depth", "-1", "-o", o],
            "depth",
        ),
        (
            vec!["simulate", "--machine", "/no/such/machine.toml", "-o", o],
            "/no/such/machine.toml",
        ),
        (
            vec!["simulate", "--machine", misspelt.to_str().unwrap(), "-o", o],
            "leed_mm",
        ),
        (
            vec!["simulate", "--machine", negative.to_str().unwrap(), "-o", o],
            "screw.mass_kg",
        ),
        (
            vec!["machine", "--machine", garbage.to_str().unwrap()],
            "garbage.toml",
        ),
        (vec!["simulate", "--duration", "30", "-o", o], "screw's end"),
        (vec!["simulate", "--speed", "-5", "-o", o], "motor speed"),
        (
            vec!["simulate", "--freq", "nan", "-o", o],
            "excitation frequency",
        ),
        (vec!["simulate", "--fs", "0", "-o", o], "sample rate"),
        (vec!["simulate", "--method", "euler", "-o", o], "euler"),
        (
            vec!["simulate", "--nut-position", "2", "-o", o],
            "nut_start_m",
        ),
        (
            vec!["simulate", "--defect", "shape=rectangle,depht=1", "-o", o],
            "depht",
        ),
        (vec!["simulate", "--output", "jerk", "-o", o], "jerk"),
        (vec!["simulate", "--no-such-flag"], "no-such-flag"),
    ];
    for (args, needle) in cases {
        let (code, _, err) = feeddiag(&args);
        assert_eq!(code, 2, "{args:?} exited {code}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: message does not name '{needle}': {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left an output file");
    }
}

/// `version` names the engine and the version of the library format the shipped library
/// carries (a user with a library of another version can tell which engine reads it).
#[test]
fn version_names_the_file_formats() {
    let (code, out, err) = feeddiag(&["version"]);
    assert_eq!(code, 0, "{err}");
    let lib =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023/library.jsonl");
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(std::fs::File::open(lib).unwrap()),
        &mut first,
    )
    .unwrap();
    let header: serde_json::Value = serde_json::from_str(&first).unwrap();
    let want = format!(
        "{} version {}",
        header["format"].as_str().unwrap(),
        header["format_version"]
    );
    assert!(out.contains(&want), "expected '{want}' in: {out}");
    assert!(out.starts_with("feeddiag "), "{out}");
}
