//! `feeddiag library build|merge|info`: signature libraries.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use super::common::print_json;
use feeddiag::library::{self, format, BuildOptions, Grid, LibraryError, Shard, SignatureLibrary};

/// Arguments of `feeddiag library`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Build a library (or one shard of it) from a grid spec.
    Build(BuildArgs),
    /// Merge shards into one library (byte-identical to a build of the whole grid).
    Merge(MergeArgs),
    /// Describe a library file and check that it is whole.
    Info(InfoArgs),
}

/// Arguments of `feeddiag library build`.
#[derive(Debug, clap::Args)]
struct BuildArgs {
    /// Grid spec (TOML); its `machine` path is relative to it.
    grid: PathBuf,
    /// Library file to write (JSON Lines); the journal is OUTPUT.journal.
    #[arg(short, long, value_name = "LIB")]
    output: PathBuf,
    /// Build only the K-th of N disjoint, balanced parts of the grid.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Continue an interrupted build from its journal.
    #[arg(long)]
    resume: bool,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Print a JSON report of the build.
    #[arg(long)]
    json: bool,
}

/// Arguments of `feeddiag library merge`.
#[derive(Debug, clap::Args)]
struct MergeArgs {
    /// Library files (shards) to join.
    #[arg(required = true, num_args = 1..)]
    inputs: Vec<PathBuf>,
    /// Library file to write.
    #[arg(short, long, value_name = "LIB")]
    output: PathBuf,
    /// Print a JSON report.
    #[arg(long)]
    json: bool,
}

/// Arguments of `feeddiag library info`.
#[derive(Debug, clap::Args)]
struct InfoArgs {
    /// Library file.
    library: PathBuf,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

fn lib_err(e: LibraryError) -> anyhow::Error {
    if e.is_internal() {
        super::Internal(e.to_string()).into()
    } else {
        e.into()
    }
}

/// Run `feeddiag library`.
///
/// # Errors
/// Bad arguments, grid or files (exit 2); an internal failure (exit 3).
pub fn run(args: &Args) -> Result<()> {
    match &args.command {
        Command::Build(a) => build(a),
        Command::Merge(a) => merge(a),
        Command::Info(a) => info(a),
    }
}

fn build(a: &BuildArgs) -> Result<()> {
    let shard = match &a.shard {
        Some(s) => s.parse::<Shard>().context("--shard")?,
        None => Shard::WHOLE,
    };
    if let Some(n) = a
        .threads
        .filter(|n| !(1..=super::common::MAX_THREADS).contains(n))
    {
        bail!(
            "--threads {n}: expected 1 to {}",
            super::common::MAX_THREADS
        );
    }
    super::paths::refuse_same(&a.output, &a.grid, "-o", "grid")?;
    let grid = Grid::load(&a.grid).map_err(lib_err)?;
    let machine = a
        .grid
        .parent()
        .map(std::path::Path::to_path_buf)
        .unwrap_or_default()
        .join(&grid.spec.machine);
    super::paths::refuse_same(&a.output, &machine, "-o", "machine of the grid")?;
    let journal = library::journal::journal_path(&a.output);
    super::paths::refuse_same(&journal, &a.grid, "the journal", "grid")?;
    if a.resume && !journal.exists() {
        eprintln!(
            "warning: --resume: no journal '{}' to resume; building afresh",
            journal.display()
        );
    }
    let bar = super::progress::bar(0, a.quiet, "library");
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let options = BuildOptions {
        shard,
        resume: a.resume,
        threads: a.threads,
    };
    let report = library::build_library(&grid, &a.output, &options, &progress);
    bar.finish_and_clear();
    let report = report.map_err(lib_err)?;
    if a.json {
        print_json(&report)?;
    } else {
        let dropped = match report.journal_frames_dropped {
            0 => String::new(),
            n => format!(
                ", {n} journal frame{} dropped as damaged or cut (rebuilt)",
                if n == 1 { "" } else { "s" }
            ),
        };
        eprintln!(
            "{}: {} entries ({} cells, {} resumed{dropped}, shard {}) in {:.1} s",
            report.output.display(),
            report.entries,
            report.cells,
            report.cells_resumed,
            report.shard,
            report.elapsed_s
        );
    }
    Ok(())
}

fn merge(a: &MergeArgs) -> Result<()> {
    for input in &a.inputs {
        super::paths::refuse_same(&a.output, input, "-o", "library")?;
    }
    let report = library::merge_files(&a.inputs, &a.output).map_err(lib_err)?;
    if a.json {
        print_json(&report)?;
    } else {
        eprintln!(
            "{}: {} entries from {} files",
            report.output.display(),
            report.entries,
            report.inputs.len()
        );
    }
    Ok(())
}

fn info(a: &InfoArgs) -> Result<()> {
    let (header, size) = format::read_header(&a.library).map_err(lib_err)?;
    let loaded = SignatureLibrary::load(&a.library);
    let problem = loaded.as_ref().err().map(ToString::to_string);
    let whole = loaded.is_ok();
    let complete = loaded.as_ref().is_ok_and(SignatureLibrary::is_complete);
    if a.json {
        let file = a.library.display().to_string();
        let ctx = feeddiag::documents::LibraryInfoContext {
            file: &file,
            size_bytes: size,
            problem: problem.as_deref(),
            complete,
        };
        print_json(&feeddiag::documents::library_info(&ctx, &header))?;
    } else {
        outln!("file            {}", a.library.display())?;
        outln!("size            {size} bytes")?;
        outln!(
            "format          {} v{} (engine {})",
            header.format,
            header.format_version,
            header.engine_version
        )?;
        outln!(
            "entries         {} of {} grid points{}",
            header.entries,
            header.grid_points,
            header
                .shard
                .map(|s| format!(" (shard {s})"))
                .unwrap_or_default()
        )?;
        outln!("whole           {whole}")?;
        outln!("features        {}", header.features.len())?;
        outln!("machine         {}", header.machine.name)?;
    }
    match loaded {
        Ok(_) => Ok(()),
        Err(e) => Err(lib_err(e)),
    }
}
