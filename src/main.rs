//! `feeddiag` binary: a thin layer of clap commands over the engine crate
//! (`crates/feeddiag`, the library `feeddiag`); see [`cli`].

#![forbid(unsafe_code)]

mod cli;
mod serve;

fn main() -> std::process::ExitCode {
    cli::main()
}
