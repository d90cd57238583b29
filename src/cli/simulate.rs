//! `feeddiag simulate`: one time response of the model, written to CSV, with a JSON
//! summary.

use std::path::PathBuf;

use serde::Serialize;

use super::common::{print_json, ProblemArgs, SolverArgs};
use feeddiag::atomic::write_atomic;
use feeddiag::defect::Defect;
use feeddiag::features::time::TimeFeatures;
use feeddiag::model::OperatingPoint;
use feeddiag::simulate::{simulate, Quantity, SimulationSpec, Trajectory};
use feeddiag::solve::SolverStats;

/// Arguments of `feeddiag simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    problem: ProblemArgs,
    #[command(flatten)]
    solver: SolverArgs,
    /// Output file; its extension picks the format: .csv (t, x of Eq 33, q1, q2, q3 and
    /// more columns on request), .wav or .mcap (the output quantity with its metadata).
    #[arg(short, long, value_name = "FILE")]
    output_file: Option<PathBuf>,
    /// Add the nut's velocity and acceleration columns to the CSV (-o FILE.csv).
    #[arg(long)]
    kinematics: bool,
    /// Add white Gaussian measurement noise at this signal-to-noise ratio, dB, to the
    /// output quantity (CSV column and features).
    #[arg(long, value_name = "DB", allow_negative_numbers = true)]
    noise_snr: Option<f64>,
    /// Seed of the measurement noise (with --noise-snr) [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    /// Print the summary as one JSON document.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Summary<'a> {
    machine: &'a str,
    machine_file: Option<String>,
    machine_description: &'a feeddiag::machine::Machine,
    operating: &'a OperatingPoint,
    defects: &'a [Defect],
    worktable_mounted: bool,
    nut_start_m: f64,
    simulation: &'a SimulationSpec,
    output_quantity: Quantity,
    noise_snr_db: Option<f64>,
    seed: u64,
    samples: usize,
    bpfo_hz: f64,
    rms_m: f64,
    ptp_m: f64,
    mean_m: f64,
    peak_m: f64,
    crest_factor: f64,
    kurtosis: f64,
    output_features: TimeFeatures,
    rhs_evaluations: u64,
    solver: SolverStats,
    final_time_s: f64,
    output_file: Option<String>,
}

/// Run `feeddiag simulate`.
///
/// # Errors
/// Bad flags, an invalid problem, a solver failure, or an unwritable output.
pub fn run(a: &Args) -> anyhow::Result<()> {
    use anyhow::bail;
    let problem = a.problem.problem()?;
    let mut spec = a.solver.spec()?;
    let quantity = a.solver.quantity()?;
    // Everything the flags ask for is checked before the simulation runs.
    let ext = a.output_file.as_ref().map(|p| {
        p.extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase()
    });
    if let (Some(p), Some(e)) = (&a.output_file, ext.as_deref()) {
        if !matches!(e, "csv" | "wav" | "mcap") {
            bail!(
                "-o '{}': expected a .csv, .wav or .mcap file (the extension picks the format)",
                p.display()
            );
        }
        super::paths::writable(p, "-o")?;
        if let Some(m) = &a.problem.machine.machine {
            super::paths::refuse_same(p, m, "-o", "--machine")?;
        }
    }
    if a.kinematics {
        if ext.as_deref() != Some("csv") {
            bail!("--kinematics: adds columns to a CSV output (-o FILE.csv); WAV and MCAP carry the output quantity only (--output)");
        }
        spec.acceleration = true;
    }
    if let Some(snr) = a.noise_snr {
        if !snr.is_finite() || !(-40.0..=200.0).contains(&snr) {
            bail!("--noise-snr {snr}: expected a ratio in [-40, 200] dB");
        }
    }
    if let (Some(seed), None) = (a.seed, a.noise_snr) {
        bail!(
            "--seed {seed}: seeds the measurement noise, but there is none (give --noise-snr DB)"
        );
    }
    let seed = a.seed.unwrap_or(0);
    if let feeddiag::solve::Method::Rk4 { step_s, .. } = spec.method {
        check_rk4_step(&problem, step_s)?;
    }
    let traj = simulate(&problem, &spec).map_err(|e| match e {
        feeddiag::simulate::SimulationError::TooLarge(o) => anyhow::anyhow!(
            "--duration {} s at --fs {} Hz: {o}",
            a.solver.duration,
            a.solver.fs_hz
        ),
        other => other.into(),
    })?;
    if let feeddiag::solve::Method::Rk4 { step_s, .. } = spec.method {
        // A fixed step near the stability limit can grow without becoming infinite.
        let worst = traj.x().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if worst > DIVERGED_M {
            bail!(
                "--step {step_s} s: the RK4 solution diverged (|x| reached {worst:.3e} m, \
                 over {DIVERGED_M} m); take a smaller step"
            );
        }
    }
    let mut out_signal = traj
        .signal(quantity)
        .map(<[f64]>::to_vec)
        .ok_or_else(|| super::Internal("acceleration was not computed".into()))?;
    if let Some(snr) = a.noise_snr {
        feeddiag::noise::add_noise(&mut out_signal, snr, seed);
    }
    if let (Some(path), Some(ext)) = (&a.output_file, ext.as_deref()) {
        if ext == "csv" {
            let noisy = a.noise_snr.is_some();
            write_csv(path, &traj, a.kinematics, quantity, &out_signal, noisy)?;
        } else {
            // WAV and MCAP carry one channel: the output quantity, with its metadata.
            let mut rec = traj
                .record(&problem, quantity)
                .ok_or_else(|| super::Internal("output quantity was not computed".into()))?;
            rec.samples.clone_from(&out_signal);
            feeddiag::io::write_record(path, &rec)?;
        }
    }
    let x = TimeFeatures::compute(traj.x())?;
    let out = TimeFeatures::compute(&out_signal)?;
    let bpfo = problem
        .machine
        .bearing_geometry()
        .fault_frequencies(problem.operating.motor_speed_rad_s / (2.0 * std::f64::consts::PI))
        .bpfo_hz;
    let s = Summary {
        machine: &problem.machine.name,
        machine_file: a
            .problem
            .machine
            .machine
            .as_ref()
            .map(|p| p.display().to_string()),
        machine_description: &problem.machine,
        operating: &problem.operating,
        defects: &problem.defects,
        worktable_mounted: problem.machine.nut.worktable_mounted,
        nut_start_m: problem.machine.screw.nut_start_m,
        simulation: &spec,
        output_quantity: quantity,
        noise_snr_db: a.noise_snr,
        seed,
        samples: traj.x().len(),
        bpfo_hz: bpfo,
        rms_m: x.rms,
        ptp_m: x.ptp,
        mean_m: x.mean,
        peak_m: x.peak,
        crest_factor: x.crest_factor,
        kurtosis: x.kurtosis,
        output_features: out,
        rhs_evaluations: traj.stats.rhs_evaluations,
        solver: traj.stats,
        final_time_s: traj.final_time_s,
        output_file: a.output_file.as_ref().map(|p| p.display().to_string()),
    };
    if a.json {
        return print_json(&s);
    }
    outln!(
        "x over {} samples: RMS {:.6e} m, PtP {:.6e} m, crest factor {:.4}, kurtosis {:.4}",
        s.samples,
        s.rms_m,
        s.ptp_m,
        s.crest_factor,
        s.kurtosis
    )?;
    outln!(
        "solver: {} steps, {} rejected, {} right-hand sides, {} breakpoint restarts",
        s.solver.steps,
        s.solver.rejected_steps,
        s.solver.rhs_evaluations,
        s.solver.breakpoint_restarts
    )?;
    Ok(())
}

/// A nut displacement no model run reaches, m: a fixed step beyond stability grows the
/// solution by orders of magnitude before it turns infinite.
const DIVERGED_M: f64 = 1e-3;

/// RK4's stability bound on the imaginary axis, |λh| ≤ 2√2.
const RK4_STABILITY: f64 = 2.828;

/// Refuse a fixed step above RK4's stability limit for the machine's fastest mode (the
/// linearised modes of Eq 29 at the nut's start).
fn check_rk4_step(problem: &feeddiag::model::Problem, step_s: f64) -> anyhow::Result<()> {
    if !(step_s.is_finite() && step_s > 0.0) {
        anyhow::bail!("--step {step_s}: expected a finite step > 0 s");
    }
    let m = &problem.machine;
    let d = feeddiag::machine::Derived::new(m)?;
    let modal = d.modal(m, m.screw.nut_start_m)?;
    let Some(f_max) = modal
        .natural_frequencies_hz
        .iter()
        .copied()
        .filter(|f| f.is_finite())
        .reduce(f64::max)
    else {
        return Ok(());
    };
    let limit = RK4_STABILITY / (2.0 * std::f64::consts::PI * f_max);
    if step_s > limit {
        anyhow::bail!(
            "--step {step_s} s: above RK4's stability limit of {limit:.3e} s for the fastest \
             mode of '{}' ({f_max:.1} Hz): the solution would diverge (take --step {:.0e} or \
             smaller, or --method dopri5)",
            m.name,
            (limit / 2.0)
        );
    }
    Ok(())
}

fn write_csv(
    path: &std::path::Path,
    traj: &Trajectory,
    kinematics: bool,
    quantity: Quantity,
    out_signal: &[f64],
    noisy: bool,
) -> anyhow::Result<()> {
    write_atomic(path, |w| {
        write!(w, "t_s,x_m,q1_m,q2_m,q3_m")?;
        if kinematics {
            write!(w, ",v3_m_s,a3_m_s2")?;
        }
        let extra = noisy || quantity != Quantity::Displacement;
        if extra {
            write!(w, ",{}", output_column(quantity, noisy))?;
        }
        writeln!(w)?;
        let [q1, q2, q3] = &traj.positions;
        for k in 0..q3.len() {
            let t = traj.start_s + k as f64 / traj.sample_rate_hz;
            write!(w, "{t},{},{},{},{}", q3[k], q1[k], q2[k], q3[k])?;
            if kinematics {
                let a = traj.nut_acceleration.as_ref().map_or(f64::NAN, |a| a[k]);
                write!(w, ",{},{a}", traj.velocities[2][k])?;
            }
            if extra {
                write!(w, ",{}", out_signal[k])?;
            }
            writeln!(w)?;
        }
        Ok(())
    })?;
    Ok(())
}

fn output_column(q: Quantity, noisy: bool) -> String {
    let base = match q {
        Quantity::Displacement => "x_m",
        Quantity::Velocity => "v_m_s",
        Quantity::Acceleration => "a_m_s2",
    };
    if noisy {
        format!("{base}_noisy")
    } else {
        format!("{base}_out")
    }
}
