//! Helpers shared by the command-line tests.

use std::process::Command;

#[allow(dead_code)] // not every test binary that includes this module uses it
/// Run the `feeddiag` binary with `args`: (exit code, stdout, stderr).
pub fn feeddiag(args: &[&str]) -> (i32, String, String) {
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

/// The Python interpreter with the `mcap` package (`$PYTHON`, default `python3`), or `None`
/// with a message saying why the caller's test is skipped. Under `CI=true` a missing
/// package is a failure, not a skip: `.ci/run` installs it.
#[allow(dead_code)] // not every test binary that includes this module uses it
pub fn python_with_mcap() -> Option<String> {
    let py = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", "import mcap.reader, mcap.writer"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(py);
    }
    let msg = format!("{py} with the `mcap` package is not available (pip install mcap)");
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true and {msg}");
    }
    eprintln!("skipping: {msg}");
    None
}
