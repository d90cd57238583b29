//! The `feeddiag` command line: a thin layer of clap commands over the library.
//!
//! Each subcommand lives in its own module with an `Args` struct and a `run` function.
//! Exit codes: 0 the job completed (a fault found is a result), 2 bad usage or bad input,
//! 3 internal failure.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
mod plot;
mod progress;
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

/// Parse the command line, run it, and map the outcome to an exit code.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let outcome = std::panic::catch_unwind(|| run(cli));
    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            if is_broken_pipe(&e) {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {e:#}");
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
            println!("feeddiag {}", env!("CARGO_PKG_VERSION"));
            Ok(())
        }
        Command::Convert(args) => convert::run(&args),
        Command::Library(a) => library::run(&a),
        Command::Eval(a) => eval::run(&a),
        Command::Serve(a) => crate::serve::run(&a),
    }
}
