//! `feeddiag eval --library LIB --cases N --seed S`: the matcher scored on simulated
//! cases off the grid nodes ([`feeddiag::diagnose::eval`]).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use super::common::print_json;
use feeddiag::diagnose::eval::{EvalError, EvalReport, EvalSpec, Evaluation, OperatingDraw};
use feeddiag::diagnose::matcher::Components;
use feeddiag::library::SignatureLibrary;

/// Score the library matcher on random simulated cases.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The signature library.
    #[arg(long, value_name = "LIB")]
    pub library: PathBuf,
    /// Defect cases (random shape, length and depth off the grid nodes).
    #[arg(long, default_value_t = 200)]
    pub cases: usize,
    /// Healthy cases [default: as many as --cases].
    #[arg(long)]
    pub healthy: Option<usize>,
    /// Seed of the draws and of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Measurement noise: signal-to-noise ratio, dB.
    #[arg(
        long = "snr",
        value_name = "DB",
        default_value_t = 20.0,
        allow_negative_numbers = true
    )]
    pub snr_db: f64,
    /// Operating points: random (between the grid's nodes) or nodes.
    #[arg(long, default_value = "random", value_parser = ["random", "nodes"])]
    pub operating: String,
    /// Library windows per case (their features are averaged).
    #[arg(long, default_value_t = 1)]
    pub windows: usize,
    /// Defects with a drop H(B, L) at least this deep, mm, count towards detection_rate.
    #[arg(long = "min-drop", value_name = "MM", default_value_t = 0.005)]
    pub min_drop_mm: f64,
    /// Sample rate of the simulated records, Hz [default: the library's]; they are
    /// resampled to the library's rate before matching.
    #[arg(long, value_name = "HZ")]
    pub fs: Option<f64>,
    /// What the simulated records are: must be the library's quantity (displacement,
    /// velocity or acceleration) [default: the library's].
    #[arg(long, value_parser = ["displacement", "velocity", "acceleration"])]
    pub quantity: Option<String>,
    /// Order-line blocks matched: all the library holds, the raw-spectrum orders only,
    /// or the squared-envelope orders only.
    #[arg(long, default_value = "all", value_parser = ["all", "raw", "envelope"])]
    pub components: String,
    /// Match the raw orders of a velocity or acceleration library as they are, not
    /// divided by (2πkf)^p.
    #[arg(long)]
    pub no_integrate: bool,
    /// Draw the estimated against the true lengths (SVG).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Write the evaluation report: one self-contained HTML page (settings, scores,
    /// confusion, charts, provenance).
    #[arg(long, value_name = "FILE.html")]
    pub report: Option<PathBuf>,
    /// Worker threads [default: all cores]; the result does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print the whole report, every case included, as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Most cases of either kind.
const MAX_CASES: usize = 10_000_000;

/// Run `feeddiag eval`.
pub fn run(a: &Args) -> Result<()> {
    if let Some(n) = a
        .threads
        .filter(|n| !(1..=super::common::MAX_THREADS).contains(n))
    {
        bail!(
            "--threads {n}: expected 1 to {}",
            super::common::MAX_THREADS
        );
    }
    if !(a.min_drop_mm.is_finite() && a.min_drop_mm >= 0.0) {
        bail!("--min-drop {}: expected a depth >= 0 mm", a.min_drop_mm);
    }
    if let Some(p) = &a.plot {
        super::paths::refuse_same(p, &a.library, "--plot", "--library")?;
    }
    if let Some(r) = &a.report {
        let mut inputs = vec![(a.library.as_path(), "--library")];
        inputs.extend(a.plot.as_deref().map(|p| (p, "--plot")));
        super::report::check_path(r, &inputs)?;
    }
    let healthy = a.healthy.unwrap_or(a.cases);
    for (flag, n) in [("--cases", a.cases), ("--healthy", healthy)] {
        if n > MAX_CASES {
            bail!("{flag} {n}: expected at most {MAX_CASES} (each case is a simulation)");
        }
    }
    if !(a.snr_db.is_finite() && (-40.0..=200.0).contains(&a.snr_db)) {
        bail!("--snr {}: expected a ratio in [-40, 200] dB", a.snr_db);
    }
    let library = SignatureLibrary::load(&a.library)
        .with_context(|| format!("library '{}'", a.library.display()))?;
    if let Some(q) = &a.quantity {
        let lib = library.header().quantity.name();
        if q != lib {
            bail!(
                "--quantity {q}: the library '{}' holds {lib} (build one with quantity = \"{q}\" in its grid's [simulation])",
                a.library.display()
            );
        }
    }
    // Each worker simulates one case at a time: the library's settle time and --windows
    // windows of its samples.
    let h = library.header();
    let rate = a.fs.unwrap_or(h.sample_rate_hz);
    let per_case = (h.grid.simulation.settle_s * rate
        + a.windows as f64 * h.window_samples as f64 * rate / h.sample_rate_hz)
        * feeddiag::simulate::BYTES_PER_SAMPLE;
    let workers = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    feeddiag::limits::budget()
        .check(
            format!(
                "--windows {} of {} samples per case, {workers} cases at once",
                a.windows, h.window_samples
            ),
            per_case * workers as f64,
        )
        .map_err(anyhow::Error::from)?;
    let spec = EvalSpec {
        cases: a.cases,
        healthy,
        seed: a.seed,
        snr_db: a.snr_db,
        operating: if a.operating == "nodes" {
            OperatingDraw::Nodes
        } else {
            OperatingDraw::Random
        },
        windows: a.windows,
        min_drop_mm: a.min_drop_mm,
        record_rate_hz: a.fs,
        components: match a.components.as_str() {
            "raw" => Components::Raw,
            "envelope" => Components::Envelope,
            _ => Components::All,
        },
        integrate: !a.no_integrate,
    };
    let eval = Evaluation::new(&library, spec).map_err(|e| match e {
        // A setting's own message names it (--windows, --cases, --snr).
        EvalError::Spec(m) => anyhow::anyhow!("--{m}"),
        e => anyhow::anyhow!("library '{}': {e}", a.library.display()),
    })?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("thread pool")?;
    let report = pool.install(|| eval.run())?;
    if let Some(p) = &a.plot {
        feeddiag::diagnose::plot::eval_plot(p, &report)
            .with_context(|| format!("--plot '{}'", p.display()))?;
    }
    if let Some(out) = &a.report {
        let file = a.library.display().to_string();
        let provenance = feeddiag::report::Provenance {
            file: file.clone(),
            file_sha256: None,
            machine: Vec::new(),
            operating_point: Vec::new(),
            library: Some(feeddiag::report::LibraryInfo::of(
                &file,
                &a.library,
                library.header(),
            )),
            engine_version: feeddiag::report::Provenance::engine_version(),
            command_line: super::report::command_line(),
        };
        let html = feeddiag::report::eval_html(&report, &provenance);
        super::report::write(out, &html)?;
    }
    if a.json {
        print_json(&report)
    } else {
        print_summary(&report)
    }
}

fn print_summary(r: &EvalReport) -> Result<()> {
    let s = &r.spec;
    outln!(
        "{} defect + {} healthy cases, SNR {} dB, {} window(s), operating points {}, seed {}",
        s.cases,
        s.healthy,
        s.snr_db,
        s.windows,
        match s.operating {
            OperatingDraw::Random => "random",
            OperatingDraw::Nodes => "nodes",
        },
        s.seed
    )?;
    if let Some(fs) = s.record_rate_hz {
        outln!("records at {fs} Hz, resampled to the library's rate before matching")?;
    }
    outln!(
        "detection rate      {:.3} (drop >= {} mm, {} cases); all defects {:.3}",
        r.detection_rate,
        s.min_drop_mm,
        r.detection_cases,
        r.detection_rate_all
    )?;
    outln!(
        "false-alarm rate    {:.4} (95 % upper bound {:.4})",
        r.false_alarm_rate,
        r.false_alarm_upper95
    )?;
    outln!(
        "length error, mm    median {:.3}, p90 {:.3}, max {:.3} (n {}); coverage {:.3}",
        r.length_error_mm.median,
        r.length_error_mm.p90,
        r.length_error_mm.max,
        r.length_error_mm.n,
        r.length_coverage
    )?;
    outln!(
        "depth error, mm     median {:.4}, p90 {:.4} (n {}, below saturation); coverage {:.3}; reported saturated {:.3}",
        r.depth_error_mm.median,
        r.depth_error_mm.p90,
        r.depth_error_mm.n,
        r.depth_coverage,
        r.saturated_share
    )?;
    outln!(
        "shape accuracy      {:.3} (below saturation {:.3}); confusion {:?} over {:?}",
        r.shape_accuracy,
        r.shape_accuracy_unsaturated,
        r.shape_confusion,
        r.shapes
    )?;
    outln!("no good match       {:.3}", r.no_match_rate)?;
    Ok(())
}
