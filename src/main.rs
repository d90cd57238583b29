//! `feeddiag` binary: everything lives in the library; see [`feeddiag::cli`].

fn main() -> std::process::ExitCode {
    feeddiag::cli::main()
}
