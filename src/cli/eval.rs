//! `feeddiag eval --library LIB --cases N --seed S`: the matcher scored on simulated
//! cases off the grid nodes ([`feeddiag::diagnose::eval`]).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use super::common::print_json;
use feeddiag::diagnose::eval::{EvalError, EvalReport, EvalSpec, Evaluation, OperatingDraw};
use feeddiag::diagnose::matcher::Components;
use feeddiag::library::SignatureLibrary;
use feeddiag::noise::NoiseColour;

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
    /// Error of the speed reported to the matcher, %: PCT draws it uniform in ±PCT, LO:HI
    /// its magnitude uniform in [LO, HI] with a random sign.
    #[arg(long = "speed-error", value_name = "PCT|LO:HI")]
    pub speed_error: Option<String>,
    /// Colour of the measurement noise (its total variance at --snr).
    #[arg(long, default_value = "white", value_parser = ["white", "pink", "brown"])]
    pub noise: String,
    /// Foreign sinusoids per record (5-500 Hz, 1-30 % of the record's RMS).
    #[arg(long, default_value_t = 0)]
    pub tones: usize,
    /// Force F0 uniform in [LO, HI] N (0 allowed) instead of the library's nodes.
    #[arg(long = "force-range", value_name = "LO:HI")]
    pub force_range: Option<String>,
    /// Nut position X0 uniform in [LO, HI] m instead of the machine's.
    #[arg(long = "nut-position", value_name = "LO:HI")]
    pub nut_position: Option<String>,
    /// Give the matcher neither --freq nor --force: it looks for the excitation.
    #[arg(long = "unknown-excitation")]
    pub unknown_excitation: bool,
    /// Measure the order lines as before issue 12 (kinematic BPFO, no foreign lines,
    /// global noise floor), for comparison.
    #[arg(long = "plain-lines")]
    pub plain_lines: bool,
    /// Give the matcher no speed: it is estimated from each record's defect lines, or
    /// refused (a healthy record's speed is not observable).
    #[arg(long)]
    pub tacholess: bool,
}

/// `LO:HI` (or, with `single`, a lone `HI` meaning `0:HI`) of flag `flag`.
fn parse_range(flag: &str, v: &str, single: bool) -> Result<[f64; 2]> {
    let num = |t: &str| -> Result<f64> {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| anyhow::anyhow!("{flag} {v}: '{t}' is not a finite number"))
    };
    let r = match v.split_once(':') {
        Some((a, b)) => [num(a)?, num(b)?],
        None if single => [0.0, num(v)?],
        None => bail!("{flag} {v}: expected LO:HI"),
    };
    if r[0] > r[1] {
        bail!("{flag} {v}: expected LO <= HI");
    }
    Ok(r)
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
    // Its errors name the file.
    let library = SignatureLibrary::load(&a.library).context("--library")?;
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
    let speed_error_pct = match &a.speed_error {
        Some(v) => parse_range("--speed-error", v, true)?,
        None => [0.0, 0.0],
    };
    let force_range_n = a
        .force_range
        .as_deref()
        .map(|v| parse_range("--force-range", v, false))
        .transpose()?;
    let nut_position_m = a
        .nut_position
        .as_deref()
        .map(|v| parse_range("--nut-position", v, false))
        .transpose()?;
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
        speed_error_pct,
        noise: NoiseColour::from_name(&a.noise).unwrap_or_default(),
        tones: a.tones,
        force_range_n,
        nut_position_m,
        plain_lines: a.plain_lines,
        unknown_excitation: a.unknown_excitation,
        tacholess: a.tacholess,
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
    let mut nuisances = Vec::new();
    if s.speed_error_pct[1] > 0.0 {
        nuisances.push(format!(
            "speed error {}-{} %",
            s.speed_error_pct[0], s.speed_error_pct[1]
        ));
    }
    if s.noise != NoiseColour::White {
        nuisances.push(format!("{} noise", s.noise.name()));
    }
    if s.tones > 0 {
        nuisances.push(format!("{} foreign tones", s.tones));
    }
    if let Some([lo, hi]) = s.force_range_n {
        nuisances.push(format!("force {lo}-{hi} N"));
    }
    if let Some([lo, hi]) = s.nut_position_m {
        nuisances.push(format!("nut position {lo}-{hi} m"));
    }
    if s.unknown_excitation {
        nuisances.push("excitation not given".into());
    }
    if s.plain_lines {
        nuisances.push("plain order lines (before issue 12)".into());
    }
    if s.tacholess {
        nuisances.push("no speed given (tacholess)".into());
    }
    if !nuisances.is_empty() {
        outln!("nuisances: {}", nuisances.join(", "))?;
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
    if r.length_undetermined > 0 {
        outln!(
            "                    and {} detected by the first mode's band alone, length not determined (not in the length error)",
            r.length_undetermined
        )?;
    }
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
    if s.tacholess {
        outln!(
            "speed refused       healthy {}, defects {} (drop >= {} mm: {}); speed error of the estimates, %: median {:.3}, p90 {:.3}, max {:.3} (n {})",
            r.speed_refused[0],
            r.speed_refused[2],
            s.min_drop_mm,
            r.speed_refused[1],
            r.speed_error_pct.median,
            r.speed_error_pct.p90,
            r.speed_error_pct.max,
            r.speed_error_pct.n
        )?;
    }
    outln!(
        "warned              {:.3}; confident wrong answers {} (matched, unwarned, length interval missing the truth or a healthy case called defective)",
        r.warned_rate, r.confident_wrong
    )?;
    Ok(())
}
