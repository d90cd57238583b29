//! The `feeddiag` command line: a thin layer of clap commands over the library.
//!
//! Each subcommand lives in its own module with an `Args` struct and a `run` function.
//! Exit codes: 0 the job completed (a fault found is a result), 2 bad usage or bad input,
//! 3 internal failure.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `println!` that returns the write's error instead of panicking (a closed pipe, as in
/// `feeddiag simulate | head -1`, ends the command quietly: see `is_broken_pipe`).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
    }};
}

pub mod bearings;
pub mod common;
pub mod convert;
pub mod diagnose;
pub mod eval;
pub mod features;
pub mod input;
pub mod library;
mod machine;
mod matching;
mod paths;
mod plot;
mod progress;
mod report;
mod simulate;
pub mod stream;
mod sweep;

/// Condition monitoring and diagnostics of ball-screw feed systems.
#[derive(Debug, Parser)]
#[command(name = "feeddiag", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once per process
enum Command {
    /// Derived constants of a machine: Hertz constants, preload, natural frequencies,
    /// defect frequencies.
    Machine(machine::Args),
    /// Simulate one time response of the feed-system model.
    Simulate(simulate::Args),
    /// Amplitude–frequency curves (up, down or both), their resonances, and parameter
    /// studies.
    Sweep(sweep::Args),
    /// Features of a recorded or simulated file (time, kurtogram band, envelope metrics).
    Features(features::Args),
    /// Library-free bearing diagnosis of a recorded file.
    Diagnose(diagnose::Args),
    /// The bearing catalogue.
    Bearings(bearings::Args),
    /// Diagnosis of a stream of samples on stdin: one JSON line per analysis window.
    Stream(stream::Args),
    /// Print the version of the engine and of its file formats.
    Version,
    /// Convert a recording between MCAP, WAV and CSV (or from MAT), bit-exact.
    Convert(convert::Args),
    /// Signature libraries: build (in shards, resumably), merge, info.
    Library(library::Args),
    /// Score the library matcher on simulated cases off the grid nodes.
    Eval(eval::Args),
    /// A monitoring service on MQTT: many sensors diagnosed continuously, results
    /// published (see `feeddiag serve --help` and the README's MQTT section).
    Serve(crate::serve::Args),
}

/// An error that is the engine's fault, not the input's: exit status 3.
#[derive(Debug, thiserror::Error)]
#[error("internal error: {0}")]
pub struct Internal(pub String);

/// The limits of this machine, for `--help`.
fn limits_help() -> String {
    let b = feeddiag::limits::budget();
    format!(
        "Limits on this machine: what an input decides (a recording read whole, a \
         simulation's samples, an analysis window's plans, a library's entries) may take at \
         most {} of memory ({}; FEEDDIAG_MEMORY_LIMIT=BYTES sets it); a MAT file is read \
         whole up to {}; machine and grid files up to {}. Beyond a limit, a command exits 2 \
         naming the input and the limit.",
        feeddiag::limits::human(b.bytes),
        b.basis,
        feeddiag::limits::human(feeddiag::io::max_in_memory_file_bytes()),
        feeddiag::limits::human(feeddiag::limits::MAX_SPEC_FILE_BYTES),
    )
}

/// The command line with the machine's limits in every command's `--help`.
fn command() -> clap::Command {
    use clap::CommandFactory;
    fn add(cmd: clap::Command, text: &str) -> clap::Command {
        let names: Vec<String> = cmd
            .get_subcommands()
            .map(|s| s.get_name().to_string())
            .collect();
        let mut cmd = cmd.after_help(text.to_string());
        for n in names {
            cmd = cmd.mut_subcommand(n, |s| add(s, text));
        }
        cmd
    }
    add(Cli::command(), &limits_help())
}

/// The error and its causes, each printed once: a cause whose text its parent's message
/// already holds (`cannot read 'x': No such file or directory` over the I/O error) is
/// not repeated.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let t = cause.to_string();
        if t.is_empty() || out.contains(&t) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&t);
    }
    out
}

/// On SIGINT, SIGTERM or SIGHUP: remove the temporary files of the outputs being written
/// (a library build's journal stays, for `--resume`) and exit with 128 + the signal.
fn install_signal_cleanup() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            let n = feeddiag::atomic::remove_temporaries();
            if n > 0 {
                eprintln!("interrupted: removed {n} unfinished output file(s)");
            }
            std::process::exit(128 + sig);
        }
    });
}

/// Parse the command line, run it, and map the outcome to an exit code.
pub fn main() -> ExitCode {
    use clap::FromArgMatches;
    let parsed = command()
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    // `serve` handles SIGTERM and SIGINT itself: it finishes the windows in hand, publishes
    // them and closes its archives (each renamed into place) before it exits.
    if !matches!(cli.command, Command::Serve(_)) {
        install_signal_cleanup();
    }
    let outcome = std::panic::catch_unwind(|| run(cli));
    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            if is_broken_pipe(&e) {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {}", error_text(&e));
            if e.chain().any(|c| c.is::<Internal>()) {
                ExitCode::from(3)
            } else {
                ExitCode::from(2)
            }
        }
        Err(_) => {
            eprintln!("error: internal failure (panic); please report it with the command line");
            ExitCode::from(3)
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Machine(a) => machine::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Sweep(a) => sweep::run(&a),
        Command::Features(a) => features::run(&a),
        Command::Diagnose(a) => diagnose::run(&a),
        Command::Bearings(a) => bearings::run(&a),
        Command::Stream(a) => stream::run(&a),
        Command::Version => {
            use feeddiag::{documents, io::mcap_write, library};
            outln!("feeddiag {}", env!("CARGO_PKG_VERSION"))?;
            outln!(
                "signature library: {} version {}",
                library::format::FORMAT,
                library::FORMAT_VERSION
            )?;
            outln!(
                "library build journal: {}",
                library::journal::JOURNAL_FORMAT
            )?;
            outln!(
                "MCAP vibration blocks: schema {}, record metadata {}",
                mcap_write::VIBRATION_SCHEMA_NAME,
                mcap_write::RECORD_METADATA_NAME
            )?;
            outln!(
                "diagnosis documents: schemas {} and {}",
                documents::DIAGNOSIS_SCHEMA_NAME,
                documents::SUMMARY_SCHEMA_NAME
            )?;
            Ok(())
        }
        Command::Convert(args) => convert::run(&args),
        Command::Library(a) => library::run(&a),
        Command::Eval(a) => eval::run(&a),
        Command::Serve(a) => crate::serve::run(&a),
    }
}
