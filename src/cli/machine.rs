//! `feeddiag machine`: derived constants of a machine.

use serde::Serialize;

use super::common::{print_json, MachineArgs, SpeedArgs};
use crate::machine::{Derived, Machine, Modal};

/// Arguments of `feeddiag machine`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    machine: MachineArgs,
    #[command(flatten)]
    speed: SpeedArgs,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Report<'a> {
    motor_speed_rad_s: f64,
    bpfo_hz: f64,
    bpfi_hz: f64,
    bsf_hz: f64,
    ftf_hz: f64,
    cage_speed_rad_s: f64,
    feed_speed_m_s: f64,
    k_bearing: f64,
    k_nut: f64,
    x_b0_m: f64,
    x_n0_m: f64,
    natural_frequencies_hz: &'a [f64],
    damping_ratios: &'a [f64],
    modal: &'a Modal,
    derived: &'a Derived,
    machine: &'a Machine,
}

/// Run `feeddiag machine`.
///
/// # Errors
/// A bad machine file or flag.
pub fn run(a: &Args) -> anyhow::Result<()> {
    let m = a.machine.machine()?;
    let w = a.speed.rad_s(16.0);
    if !(w.is_finite() && w >= 0.0) {
        anyhow::bail!("--speed {w}: expected a finite speed >= 0 rad/s");
    }
    let d = Derived::new(&m)?;
    let modal = d.modal(&m, m.screw.nut_start_m)?;
    let geo = m.bearing_geometry();
    let ff = geo.fault_frequencies(w / (2.0 * std::f64::consts::PI));
    let r = Report {
        motor_speed_rad_s: w,
        bpfo_hz: ff.bpfo_hz,
        bpfi_hz: ff.bpfi_hz,
        bsf_hz: ff.bsf_hz,
        ftf_hz: ff.ftf_hz,
        cage_speed_rad_s: geo.cage_speed_rad_s(w),
        feed_speed_m_s: m.feed_speed_m_s(w),
        k_bearing: d.k_bearing,
        k_nut: d.k_nut,
        x_b0_m: d.x_b0_m,
        x_n0_m: d.x_n0_m,
        natural_frequencies_hz: &modal.natural_frequencies_hz,
        damping_ratios: &modal.damping_ratios,
        modal: &modal,
        derived: &d,
        machine: &m,
    };
    if a.json {
        return print_json(&r);
    }
    println!("{}", m.name);
    println!(
        "  at ω_n = {w} rad/s: BPFO {:.4} Hz, BPFI {:.4} Hz, BSF {:.4} Hz, FTF {:.4} Hz",
        ff.bpfo_hz, ff.bpfi_hz, ff.bsf_hz, ff.ftf_hz
    );
    println!(
        "  Hertz constants: K_b = {:.4e} N/m^1.5, K_n = {:.4e} N/m^1.5",
        d.k_bearing, d.k_nut
    );
    println!(
        "  preload deflections: x_b0 = {:.4} µm, x_n0 = {:.4} µm (per ball {:.4} µm, {:.4} µm)",
        d.x_b0_m * 1e6,
        d.x_n0_m * 1e6,
        d.delta_b0_m * 1e6,
        d.delta_n0_m * 1e6
    );
    println!(
        "  linear stiffness at X = {} m: bearing {:.4e}, screw {:.4e}, nut {:.4e} N/m",
        modal.nut_position_m,
        modal.k_bearing_linear_n_per_m,
        modal.k_screw_n_per_m,
        modal.k_nut_linear_n_per_m
    );
    for (f, z) in modal
        .natural_frequencies_hz
        .iter()
        .zip(&modal.damping_ratios)
    {
        println!("  mode: {f:.2} Hz, ζ = {z:.5}");
    }
    Ok(())
}
