//! `feeddiag sweep`: amplitude–frequency curves, their resonances, and parameter studies.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{bail, Context as _};
use serde::Serialize;

use super::common::{print_json, ProblemArgs};
use feeddiag::atomic::write_atomic;
use feeddiag::defect::Shape;
use feeddiag::model::Problem;
use feeddiag::response::{study, Directions, Study, SweepPoint, SweepSpec, WindowRule};
use feeddiag::solve::Method;

/// Arguments of `feeddiag sweep`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    problem: ProblemArgs,
    /// First excitation frequency, Hz.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 50.0,
        allow_negative_numbers = true
    )]
    from: f64,
    /// Last excitation frequency, Hz.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 400.0,
        allow_negative_numbers = true
    )]
    to: f64,
    /// Frequency step, Hz.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    step: f64,
    /// up, down or both (continuation from point to point; both reports hysteresis).
    #[arg(long, default_value = "up")]
    direction: String,
    /// A stated measurement window, s (default: whole periods of BPFO and the excitation,
    /// at least --min-window).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    window: Option<f64>,
    /// Shortest automatic window, s [default: 0.1] (not with --window).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    min_window: Option<f64>,
    /// Successive windows agree when RMS and PtP differ by less than this fraction.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    settle_tol: f64,
    /// Windows per frequency before a point is reported as not settled.
    #[arg(long, default_value_t = 8)]
    max_windows: usize,
    /// Sample rate of the simulated windows, Hz.
    #[arg(
        long = "fs",
        value_name = "HZ",
        default_value_t = 10_000.0,
        allow_negative_numbers = true
    )]
    fs_hz: f64,
    /// Relative tolerance of the adaptive integrator.
    #[arg(long, default_value_t = 1e-6, allow_negative_numbers = true)]
    rtol: f64,
    /// Skip the healthy reference curve (no fault-induced typing).
    #[arg(long)]
    no_healthy: bool,
    /// Parameter study: NAME=V1,V2,... with NAME one of depth, length, width (mm), shape,
    /// speed (rad/s), force (N). One curve per value, in parallel.
    #[arg(long, value_name = "NAME=VALUES")]
    vary: Option<String>,
    /// CSV of every curve.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// SVG plot: the curve(s) with resonances marked; a heat map for a speed study.
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// Logarithmic amplitude axis in the plot.
    #[arg(long)]
    log: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

/// One curve of a study: a parameter value and what the sweep found.
#[derive(Debug, Serialize)]
pub struct Curve {
    /// Varied parameter (or `none`).
    pub parameter: String,
    /// Its value as given.
    pub value: String,
    /// The sweep.
    #[serde(flatten)]
    pub study: Study,
}

#[derive(Serialize)]
struct Report<'a> {
    machine: &'a str,
    problem: &'a Problem,
    sweep: &'a SweepSpec,
    direction: Directions,
    #[serde(flatten)]
    study: &'a Study,
}

#[derive(Serialize)]
struct FamilyReport<'a> {
    machine: &'a str,
    problem: &'a Problem,
    sweep: &'a SweepSpec,
    direction: Directions,
    parameter: &'a str,
    curves: &'a [Curve],
}

fn directions(s: &str) -> anyhow::Result<Directions> {
    Ok(match s {
        "up" => Directions::Up,
        "down" => Directions::Down,
        "both" => Directions::Both,
        o => bail!("--direction {o}: expected up, down or both"),
    })
}

/// Apply `name = value` to a problem.
fn apply(p: &mut Problem, name: &str, value: &str) -> anyhow::Result<()> {
    let num = || {
        value
            .trim()
            .parse::<f64>()
            .with_context(|| format!("--vary {name}: '{value}' is not a number"))
    };
    let defect = |p: &mut Problem| -> anyhow::Result<()> {
        if p.defects.is_empty() {
            bail!("--vary {name}: the problem has no defect (give --shape)");
        }
        Ok(())
    };
    match name {
        "depth" => {
            defect(p)?;
            p.defects[0].depth_mm = num()?;
        }
        "length" => {
            defect(p)?;
            p.defects[0].length_mm = num()?;
        }
        "width" => {
            defect(p)?;
            p.defects[0].width_mm = num()?;
        }
        "shape" => {
            defect(p)?;
            p.defects[0].shape = value.trim().parse::<Shape>()?;
        }
        "speed" => p.operating.motor_speed_rad_s = num()?,
        "force" => p.operating.force_n = num()?,
        o => bail!("--vary {o}: expected depth, length, width, shape, speed or force"),
    }
    p.validate_operating()?;
    Ok(())
}

/// Run `feeddiag sweep`.
///
/// # Errors
/// Bad flags, an invalid problem, a solver failure or an unwritable output.
pub fn run(a: &Args) -> anyhow::Result<()> {
    if let Some(f) = a.problem.freq_hz {
        bail!("--freq {f}: a sweep varies the excitation frequency itself (--from, --to, --step)");
    }
    if let (Some(w), Some(m)) = (a.window, a.min_window) {
        bail!("--min-window {m}: applies to the automatic window, but --window {w} states one");
    }
    let min_window = a.min_window.unwrap_or(0.1);
    if a.log && a.plot.is_none() {
        bail!("--log: sets the plot's amplitude axis (give --plot FILE.svg)");
    }
    if let (Some(o), Some(p)) = (&a.output, &a.plot) {
        super::paths::refuse_same(p, o, "--plot", "-o")?;
    }
    for out in [&a.output, &a.plot].into_iter().flatten() {
        if let Some(m) = &a.problem.machine.machine {
            super::paths::refuse_same(out, m, "output", "--machine")?;
        }
    }
    let problem = a.problem.problem()?;
    let dirs = directions(&a.direction)?;
    let spec = SweepSpec {
        from_hz: a.from,
        to_hz: a.to,
        step_hz: a.step,
        window: match a.window {
            Some(length_s) => {
                if !(length_s.is_finite() && length_s > 0.0) {
                    bail!("--window {length_s}: expected a length > 0 s");
                }
                WindowRule::Fixed { length_s }
            }
            None => {
                if !(min_window.is_finite() && min_window > 0.0) {
                    bail!("--min-window {min_window}: expected a length > 0 s");
                }
                WindowRule::WholePeriods { min_s: min_window }
            }
        },
        rel_tol: a.settle_tol,
        max_windows: a.max_windows,
        sample_rate_hz: a.fs_hz,
        method: Method::Dopri5 {
            rtol: a.rtol,
            breakpoints: true,
        },
    };
    let n_points = spec.frequencies(feeddiag::response::Direction::Up)?.len();
    check_window(a)?;
    let (param, values): (String, Vec<String>) = match &a.vary {
        None => ("none".into(), vec![String::new()]),
        Some(v) => {
            let (name, list) = v
                .split_once('=')
                .with_context(|| format!("--vary '{v}': expected NAME=V1,V2,..."))?;
            let values: Vec<String> = list.split(',').map(|s| s.trim().to_string()).collect();
            if values.is_empty() || values.iter().any(String::is_empty) {
                bail!("--vary '{v}': empty value");
            }
            (name.trim().to_string(), values)
        }
    };
    let mut problems = vec![];
    for v in &values {
        let mut p = problem.clone();
        if param != "none" {
            apply(&mut p, &param, v)?;
        }
        problems.push(p);
    }
    let branches = if dirs == Directions::Both { 2 } else { 1 };
    let healthy = !a.no_healthy && !problem.defects.is_empty();
    // Every curve (and its healthy twin) runs in parallel, each with one window of
    // samples in memory.
    let longest = window_longest_s(a, &problem);
    let n_window = (longest * a.fs_hz).ceil();
    let curves_at_once = (problems.len() * if healthy { 2 } else { 1 }) as f64;
    feeddiag::limits::budget()
        .check(
            format!(
                "--fs {} Hz: the sweep's windows ({n_window} samples each, {curves_at_once} curve(s) at once)",
                a.fs_hz
            ),
            n_window * 8.0 * 4.0 * curves_at_once,
        )
        .map_err(anyhow::Error::from)?;
    let total = n_points * branches * problems.len() * if healthy { 2 } else { 1 };
    let bar = super::progress::bar(total as u64, a.quiet, "sweep");
    let tick = || bar.inc(1);
    use rayon::prelude::*;
    let curves: Vec<anyhow::Result<Curve>> = problems
        .par_iter()
        .zip(values.par_iter())
        .map(|(p, v)| {
            let s = study(p, &spec, dirs, !a.no_healthy, &tick)?;
            Ok(Curve {
                parameter: param.clone(),
                value: v.clone(),
                study: s,
            })
        })
        .collect();
    bar.finish_and_clear();
    let curves: Vec<Curve> = curves.into_iter().collect::<anyhow::Result<_>>()?;
    if let Some(path) = &a.output {
        write_curves(path, &curves)?;
    }
    if let Some(path) = &a.plot {
        super::plot::sweep_plot(path, &curves, &param, a.log)?;
    }
    if a.json {
        if param == "none" {
            return print_json(&Report {
                machine: &problem.machine.name,
                problem: &problem,
                sweep: &spec,
                direction: dirs,
                study: &curves[0].study,
            });
        }
        return print_json(&FamilyReport {
            machine: &problem.machine.name,
            problem: &problem,
            sweep: &spec,
            direction: dirs,
            parameter: &param,
            curves: &curves,
        });
    }
    for c in &curves {
        if param != "none" {
            outln!("{} = {}:", c.parameter, c.value)?;
        }
        for r in &c.study.resonances {
            outln!(
                "  {:>9.2} Hz  {:>12.4e} m  {:<13} {:<4}  {}",
                r.frequency_hz,
                r.rms_m,
                kind_name(r.kind),
                direction_name(r.direction),
                r.explanation
            )?;
        }
        let unsettled = c.study.points.iter().filter(|p| !p.settled).count();
        if unsettled > 0 {
            eprintln!(
                "warning: {unsettled} of {} points did not settle within --max-windows",
                c.study.points.len()
            );
        }
    }
    Ok(())
}

/// A resonance kind as the JSON spells it.
fn kind_name(k: feeddiag::response::ResonanceKind) -> String {
    serde_json::to_value(k)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{k:?}").to_lowercase())
}

fn direction_name(d: feeddiag::response::Direction) -> &'static str {
    match d {
        feeddiag::response::Direction::Up => "up",
        feeddiag::response::Direction::Down => "down",
    }
}

/// The longest measurement window the sweep will use, s.
fn window_longest_s(a: &Args, problem: &Problem) -> f64 {
    let min_window = a.min_window.unwrap_or(0.1);
    match a.window {
        Some(w) => w,
        None => {
            let shaft = problem.operating.motor_speed_rad_s / (2.0 * std::f64::consts::PI);
            let bpfo = problem
                .machine
                .bearing_geometry()
                .fault_frequencies(shaft)
                .bpfo_hz;
            if bpfo > 0.0 {
                (min_window * bpfo).ceil().max(1.0) / bpfo
            } else {
                min_window
            }
        }
    }
}

/// Shortest window that measures a point: one period of the lowest excitation and
/// [`MIN_WINDOW_SAMPLES`] samples.
const MIN_WINDOW_SAMPLES: f64 = 32.0;

/// Refuse a window too short to measure a point (an RMS over less than one period of the
/// excitation, or over a handful of samples, says nothing about the response).
fn check_window(a: &Args) -> anyhow::Result<()> {
    let (flag, w) = match a.window {
        Some(w) => ("--window", w),
        None => ("--min-window", a.min_window.unwrap_or(0.1)),
    };
    let period = 1.0 / a.from;
    let need = period.max(MIN_WINDOW_SAMPLES / a.fs_hz);
    if w < need * (1.0 - 1e-9) {
        bail!(
            "{flag} {w} s: too short to measure a point: it holds {:.3} periods of the lowest \
             excitation ({} Hz) and {:.0} samples at --fs {} Hz; expected at least one period \
             and {MIN_WINDOW_SAMPLES} samples ({need:.3e} s)",
            w / period,
            a.from,
            (w * a.fs_hz).floor(),
            a.fs_hz
        );
    }
    Ok(())
}

fn write_curves(path: &std::path::Path, curves: &[Curve]) -> anyhow::Result<()> {
    write_atomic(path, |w| {
        writeln!(
            w,
            "parameter,value,reference,frequency_hz,direction,rms_m,ptp_m,crest_factor,kurtosis,impulse_factor,shape_factor,windows,settled"
        )?;
        for c in curves {
            let rows =
                |w: &mut dyn Write, pts: &[SweepPoint], reference: &str| -> std::io::Result<()> {
                    for p in pts {
                        let f = &p.features;
                        writeln!(
                            w,
                            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                            c.parameter,
                            c.value,
                            reference,
                            p.frequency_hz,
                            match p.direction {
                                feeddiag::response::Direction::Up => "up",
                                feeddiag::response::Direction::Down => "down",
                            },
                            p.rms_m,
                            p.ptp_m,
                            f.crest_factor,
                            f.kurtosis,
                            f.impulse_factor,
                            f.shape_factor,
                            p.windows,
                            p.settled
                        )?;
                    }
                    Ok(())
                };
            rows(w, &c.study.points, "model")?;
            rows(w, &c.study.healthy_points, "healthy")?;
        }
        Ok(())
    })?;
    Ok(())
}
