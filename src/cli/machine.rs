//! `feeddiag machine`: derived constants of a machine.

use std::path::PathBuf;

use super::common::{print_json, MachineArgs, SpeedArgs};
use anyhow::Context;

/// Arguments of `feeddiag machine`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
    #[command(flatten)]
    machine: MachineArgs,
    #[command(flatten)]
    speed: SpeedArgs,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Subcommand)]
enum Action {
    /// Fit uncertain parameters to measured modal data and write a machine file.
    Calibrate(CalibrateArgs),
}

/// Arguments of `feeddiag machine calibrate`.
#[derive(Debug, clap::Args)]
struct CalibrateArgs {
    #[command(flatten)]
    machine: MachineArgs,
    /// Measured natural frequency, Hz (e.g. 272.7, the paper's impact test).
    #[arg(
        long,
        value_name = "HZ",
        required_unless_present = "frf",
        allow_negative_numbers = true
    )]
    natural_frequency: Option<f64>,
    /// Measured modal damping ratio.
    #[arg(
        long,
        value_name = "ZETA",
        conflicts_with_all = ["half_power", "frf"],
        allow_negative_numbers = true
    )]
    damping_ratio: Option<f64>,
    /// Half-power frequencies of the measured peak, Hz: ζ = (F2 − F1)/(2 f_n) (Eq 30).
    #[arg(
        long,
        num_args = 2,
        value_names = ["F1", "F2"],
        conflicts_with = "frf",
        allow_negative_numbers = true
    )]
    half_power: Option<Vec<f64>>,
    /// A measured FRF as CSV (columns frequency_hz and amplitude, or the first two
    /// columns): f_n and ζ from its peak and half-power points.
    #[arg(long, value_name = "FILE")]
    frf: Option<PathBuf>,
    /// Parameters to fit: stiffness or nut-mass, and damping [default: stiffness, plus
    /// damping when a damping ratio is given].
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    fit: Vec<String>,
    /// Which mode the measurement is of (1 = lowest).
    #[arg(long, default_value_t = 1)]
    mode: usize,
    /// Output machine file (TOML).
    #[arg(short, long, value_name = "FILE")]
    output: PathBuf,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
}

/// Largest FRF table read, bytes (a measured FRF is a few thousand rows).
const MAX_FRF_BYTES: u64 = 64 << 20;

fn read_frf(path: &std::path::Path) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let text = feeddiag::limits::read_to_string_bounded(path, MAX_FRF_BYTES, "an FRF table")
        .with_context(|| format!("cannot read FRF file '{}'", path.display()))?;
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header = lines
        .next()
        .with_context(|| format!("FRF file '{}' is empty", path.display()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let numeric_header = cols.iter().all(|c| c.parse::<f64>().is_ok());
    let fi = cols.iter().position(|c| c.starts_with("freq")).unwrap_or(0);
    let ai = cols
        .iter()
        .position(|c| c.starts_with("amp") || c.starts_with("mag"))
        .unwrap_or(1);
    let (mut f, mut a) = (vec![], vec![]);
    let rows = if numeric_header { Some(header) } else { None };
    for (i, line) in rows.into_iter().chain(lines).enumerate() {
        let v: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |k: usize, what: &str| -> anyhow::Result<f64> {
            let s = v.get(k).with_context(|| {
                format!(
                    "FRF file '{}', data row {}: no {what} column",
                    path.display(),
                    i + 1
                )
            })?;
            let x: f64 = s.parse().with_context(|| {
                format!(
                    "FRF file '{}', data row {}: {what} '{s}' is not a number",
                    path.display(),
                    i + 1
                )
            })?;
            if !x.is_finite() {
                anyhow::bail!(
                    "FRF file '{}', data row {}: {what} is {x}",
                    path.display(),
                    i + 1
                );
            }
            Ok(x)
        };
        f.push(get(fi, "frequency")?);
        a.push(get(ai, "amplitude")?);
    }
    if f.windows(2).any(|w| w[1] <= w[0]) {
        anyhow::bail!("FRF file '{}': frequencies must ascend", path.display());
    }
    Ok((f, a))
}

fn calibrate(c: &CalibrateArgs) -> anyhow::Result<()> {
    use feeddiag::machine::calibrate::{
        calibrate, frf_modal, half_power_damping, FitParameter, ModalTarget,
    };
    let m = c.machine.machine()?;
    if let Some(input) = &c.machine.machine {
        super::paths::refuse_same(&c.output, input, "-o", "--machine")?;
    }
    if let Some(frf) = &c.frf {
        super::paths::refuse_same(&c.output, frf, "-o", "--frf")?;
    }
    let (fn_hz, zeta) = if let Some(path) = &c.frf {
        let (f, a) = read_frf(path)?;
        let (fp, z) = frf_modal(&f, &a).with_context(|| format!("FRF '{}'", path.display()))?;
        (c.natural_frequency.unwrap_or(fp), Some(z))
    } else {
        let f = c
            .natural_frequency
            .context("--natural-frequency is required")?;
        let z = match (&c.half_power, c.damping_ratio) {
            (Some(hp), _) => {
                let (f1, f2) = (hp[0], hp[1]);
                if !(f1.is_finite() && f2.is_finite() && f1 < f && f < f2) {
                    anyhow::bail!(
                        "--half-power {f1} {f2}: expected F1 < natural frequency {f} < F2"
                    );
                }
                Some(half_power_damping(f1, f2, f))
            }
            (None, z) => z,
        };
        (f, z)
    };
    if c.mode == 0 || c.mode > 3 {
        anyhow::bail!("--mode {}: expected 1, 2 or 3", c.mode);
    }
    let fit: Vec<FitParameter> = if c.fit.is_empty() {
        let mut v = vec![FitParameter::Stiffness];
        if zeta.is_some() {
            v.push(FitParameter::Damping);
        }
        v
    } else {
        c.fit.iter().map(|s| s.parse()).collect::<Result<_, _>>()?
    };
    if let (Some(z), false) = (zeta, fit.contains(&FitParameter::Damping)) {
        anyhow::bail!(
            "a damping ratio ({z:.5}, from --damping-ratio, --half-power or --frf) is given but --fit {} does not fit damping: add damping to --fit, or drop the ratio",
            c.fit.join(",")
        );
    }
    let target = ModalTarget {
        natural_frequency_hz: fn_hz,
        damping_ratio: zeta,
        mode: c.mode - 1,
        nut_position_m: m.screw.nut_start_m,
    };
    let cal = calibrate(&m, &target, &fit)
        .with_context(|| format!("calibrating '{}' to mode {} at {fn_hz} Hz", m.name, c.mode))?;
    let text = format!(
        "# Calibrated by `feeddiag machine calibrate` to mode {} at {} Hz{}.\n# Fitted: {}\n{}",
        c.mode,
        fn_hz,
        zeta.map(|z| format!(", damping ratio {z:.6}"))
            .unwrap_or_default(),
        cal.fitted
            .iter()
            .map(|f| format!("{} {} -> {}", fit_name(f.parameter), f.before, f.after))
            .collect::<Vec<_>>()
            .join(", "),
        cal.machine.to_toml()
    );
    feeddiag::atomic::write_atomic(&c.output, |w| w.write_all(text.as_bytes()))?;
    if c.json {
        return print_json(&cal);
    }
    outln!(
        "mode {}: {:.4} Hz, ζ = {:.5} -> {}",
        c.mode,
        cal.natural_frequency_hz,
        cal.damping_ratio,
        c.output.display()
    )?;
    Ok(())
}

/// A fitted parameter as `--fit` spells it.
fn fit_name(p: feeddiag::machine::calibrate::FitParameter) -> String {
    serde_json::to_value(p)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{p:?}").to_lowercase())
}

/// Run `feeddiag machine`.
///
/// # Errors
/// A bad machine file or flag.
pub fn run(a: &Args) -> anyhow::Result<()> {
    if let Some(Action::Calibrate(c)) = &a.action {
        return calibrate(c);
    }
    let m = a.machine.machine()?;
    let w = a.speed.rad_s(16.0);
    // The model's range of motor speeds (`Problem::validate_operating`'s, as `simulate`
    // checks it).
    let (lo, hi) = feeddiag::documents::MOTOR_SPEED_RANGE_RAD_S;
    if !(w.is_finite() && (lo..=hi).contains(&w)) {
        let flag = if a.speed.rpm.is_some() {
            "--rpm"
        } else {
            "--speed"
        };
        anyhow::bail!(
            "{flag}: a motor speed of {w} rad/s (expected a speed in [{lo}, {hi}] rad/s)"
        );
    }
    let r = feeddiag::documents::machine_report(&m, w)?;
    let (d, modal) = (&r.derived, &r.modal);
    let ff = (r.bpfo_hz, r.bpfi_hz, r.bsf_hz, r.ftf_hz);
    if a.json {
        return print_json(&r);
    }
    outln!("{}", m.name)?;
    outln!(
        "  at ω_n = {w} rad/s: BPFO {:.4} Hz, BPFI {:.4} Hz, BSF {:.4} Hz, FTF {:.4} Hz",
        ff.0,
        ff.1,
        ff.2,
        ff.3
    )?;
    outln!(
        "  Hertz constants: K_b = {:.4e} N/m^1.5, K_n = {:.4e} N/m^1.5",
        d.k_bearing,
        d.k_nut
    )?;
    outln!(
        "  preload deflections: x_b0 = {:.4} µm, x_n0 = {:.4} µm (per ball {:.4} µm, {:.4} µm)",
        d.x_b0_m * 1e6,
        d.x_n0_m * 1e6,
        d.delta_b0_m * 1e6,
        d.delta_n0_m * 1e6
    )?;
    outln!(
        "  linear stiffness at X = {} m: bearing {:.4e}, screw {:.4e}, nut {:.4e} N/m",
        modal.nut_position_m,
        modal.k_bearing_linear_n_per_m,
        modal.k_screw_n_per_m,
        modal.k_nut_linear_n_per_m
    )?;
    for (f, z) in modal
        .natural_frequencies_hz
        .iter()
        .zip(&modal.damping_ratios)
    {
        outln!("  mode: {f:.2} Hz, ζ = {z:.5}")?;
    }
    Ok(())
}
