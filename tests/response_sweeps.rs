//! Amplitude–frequency curves of the model against independent predictions: the
//! linearised modes (small force), the harmonic-balance backbone (large force), and the
//! healthy machine (defect findings). Numbers quoted in the doc comments were measured
//! with the default settings (`feeddiag sweep ...` as in each test).

use feeddiag::defect::{Defect, Shape};
use feeddiag::machine::Derived;
use feeddiag::model::Problem;
use feeddiag::response::backbone::backbone;
use feeddiag::response::{
    study, Direction, Directions, ResonanceKind, Study, SweepPoint, SweepSpec,
};
use feeddiag::simulate::{simulate, SimulationSpec};

fn spec(from: f64, to: f64, step: f64) -> SweepSpec {
    SweepSpec {
        from_hz: from,
        to_hz: to,
        step_hz: step,
        ..SweepSpec::default()
    }
}

fn run(p: &Problem, s: &SweepSpec, d: Directions, healthy: bool) -> Study {
    study(p, s, d, healthy, &|| ()).expect("sweep")
}

fn branch(st: &Study, dir: Direction) -> Vec<&SweepPoint> {
    let mut v: Vec<&SweepPoint> = st.points.iter().filter(|p| p.direction == dir).collect();
    v.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    v
}

fn peak<'a>(pts: &[&'a SweepPoint]) -> &'a SweepPoint {
    pts.iter()
        .copied()
        .max_by(|a, b| a.rms_m.total_cmp(&b.rms_m))
        .unwrap()
}

fn forced(f0: f64) -> Problem {
    let mut p = Problem::liu2023(vec![]);
    p.operating.force_n = f0;
    p
}

/// F0 = 1 N: the healthy primary peak lies within one half-power width of the linearised
/// first natural frequency at the nut positions the windows cover, and the up and down
/// branches agree (the response is linear). Measured: peak 458.0 Hz, width 6.7 Hz,
/// linearised 455.8–458.3 Hz; branches agree to 0.3 %.
#[test]
fn small_force_primary_peak_and_branches_agree() {
    let st = run(
        &forced(1.0),
        &spec(440.0, 476.0, 1.0),
        Directions::Both,
        false,
    );
    let primary = st
        .resonances
        .iter()
        .find(|r| {
            r.kind == ResonanceKind::Primary && r.direction == Direction::Up && r.mode == Some(1)
        })
        .expect("a primary resonance of mode 1");
    let width = primary.half_power_width_hz.expect("a half-power width");
    let [lo, hi] = st.natural_ranges_hz[0];
    let dist = if primary.frequency_hz < lo {
        lo - primary.frequency_hz
    } else {
        (primary.frequency_hz - hi).max(0.0)
    };
    assert!(
        dist <= width,
        "peak {} Hz, width {width}, linearised {lo}–{hi}",
        primary.frequency_hz
    );
    // The width is that of the first mode's modal damping: 2ζf ≈ 6 Hz.
    let m = &Problem::liu2023(vec![]).machine;
    let z = Derived::new(m)
        .unwrap()
        .modal(m, 0.41)
        .unwrap()
        .damping_ratios[0];
    assert!(
        (width / (2.0 * z * primary.frequency_hz) - 1.0).abs() < 0.25,
        "width {width}, ζ {z}"
    );
    let (up, down) = (branch(&st, Direction::Up), branch(&st, Direction::Down));
    for (a, b) in up.iter().zip(&down) {
        let d = (a.rms_m - b.rms_m).abs() / a.rms_m.max(b.rms_m);
        assert!(
            d < 0.02,
            "{} Hz: up {} down {}",
            a.frequency_hz,
            a.rms_m,
            b.rms_m
        );
    }
    assert!(st.branch_differences.iter().all(|b| b.max_ratio < 1.1));
}

/// Loss of preload contact bends the resonance. The bearing rows' preload deflection is
/// x_b0 = 3.77 µm; beyond it a row unloads each cycle. The harmonic-balance backbone says
/// the mode first softens (to 444 Hz at 13 µm of x, −14 Hz from linear), then stiffens
/// (472 Hz at 50 µm). Measured: at F0 = 20 N the down branch peaks at 444 Hz with RMS
/// 9.2 µm (backbone at √2·RMS: 444.0 Hz) and the branches part over 444–449 Hz (jumps);
/// at F0 = 100 N the up branch peaks at 471 Hz, above the linear 458 Hz.
#[test]
fn large_force_peak_follows_the_backbone() {
    let m = Problem::liu2023(vec![]).machine;
    let linear = 458.0;
    // Softening at 20 N.
    let st = run(
        &forced(20.0),
        &spec(430.0, 462.0, 1.0),
        Directions::Both,
        false,
    );
    let down = branch(&st, Direction::Down);
    let pk = peak(&down);
    let x_mid = 0.5 * (pk.nut_span_m[0] + pk.nut_span_m[1]);
    let bb = backbone(&m, x_mid, 0, &[std::f64::consts::SQRT_2 * pk.rms_m]).unwrap()[0];
    assert!(
        bb.bearing_contact_lost,
        "the bearing rows lose contact at this amplitude"
    );
    assert!(
        pk.frequency_hz < linear - 5.0,
        "softening: peak {} Hz",
        pk.frequency_hz
    );
    assert!(
        (pk.frequency_hz - bb.frequency_hz).abs() < 0.01 * bb.frequency_hz,
        "peak {} Hz vs backbone {} Hz",
        pk.frequency_hz,
        bb.frequency_hz
    );
    let hysteresis = st.branch_differences.iter().any(|b| b.max_ratio > 1.5);
    assert!(
        hysteresis,
        "up and down differ where it jumps: {:?}",
        st.branch_differences
    );
    assert!(st.resonances.iter().any(|r| r.kind == ResonanceKind::Jump));
    // Stiffening at 100 N.
    let st = run(
        &forced(100.0),
        &spec(450.0, 480.0, 1.0),
        Directions::Up,
        false,
    );
    let up = branch(&st, Direction::Up);
    let pk = peak(&up);
    let x_mid = 0.5 * (pk.nut_span_m[0] + pk.nut_span_m[1]);
    let bb = backbone(&m, x_mid, 0, &[std::f64::consts::SQRT_2 * pk.rms_m]).unwrap()[0];
    assert!(
        pk.frequency_hz > linear + 5.0,
        "stiffening: peak {} Hz",
        pk.frequency_hz
    );
    assert!(
        (pk.frequency_hz - bb.frequency_hz).abs() < 0.015 * bb.frequency_hz,
        "peak {} Hz vs backbone {} Hz",
        pk.frequency_hz,
        bb.frequency_hz
    );
}

/// The default defect at F0 = 50 N adds response the healthy curve lacks where the
/// excitation approaches the softened primary: the jump to the upper branch comes earlier,
/// and the defective curve exceeds the healthy one by up to ~3.5× near 436 Hz (typed
/// fault-induced). Away from it the defect adds ~2 % RMS and ~20 % PtP (impulses at BPFO).
#[test]
fn defect_adds_a_fault_induced_band() {
    let p = Problem::liu2023(vec![Defect::liu2023_default()]);
    let st = run(&p, &spec(420.0, 446.0, 1.0), Directions::Up, true);
    let fault: Vec<_> = st
        .resonances
        .iter()
        .filter(|r| r.kind == ResonanceKind::FaultInduced)
        .collect();
    assert!(!fault.is_empty(), "{:#?}", st.resonances);
    let r = fault[0];
    assert!(
        (425.0..445.0).contains(&r.frequency_hz),
        "{}",
        r.frequency_hz
    );
    assert!(r.rms_m > 2.0 * r.healthy_rms_m.unwrap());
    // Off resonance: PtP up, RMS barely.
    let h = branch(&st, Direction::Up);
    let healthy: Vec<&SweepPoint> = {
        let mut v: Vec<&SweepPoint> = st.healthy_points.iter().collect();
        v.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        v
    };
    let (a, b) = (h[0], healthy[0]);
    assert!(
        a.ptp_m > 1.1 * b.ptp_m && a.rms_m < 1.2 * b.rms_m,
        "{} {} / {} {}",
        a.ptp_m,
        b.ptp_m,
        a.rms_m,
        b.rms_m
    );
}

fn ptp(defects: Vec<Defect>) -> (f64, f64) {
    let p = Problem::liu2023(defects);
    let s = SimulationSpec::default();
    let t = simulate(&p, &s).unwrap();
    let f = feeddiag::features::time::TimeFeatures::compute(t.x()).unwrap();
    (f.ptp, f.rms)
}

fn defect(shape: Shape, depth_mm: f64, length_mm: f64) -> Defect {
    Defect {
        shape,
        depth_mm,
        length_mm,
        ..Defect::liu2023_default()
    }
}

/// Depth (MODEL.md item 8) at the default operating point (120 Hz, 50 N): the PtP of x
/// grows with depth until the drop exceeds the per-ball preload deflection (2.43 µm),
/// then saturates: measured PtP 1.006 (healthy), 1.039, 1.069, 1.118, 1.141, 1.149 µm at
/// H_d = 0, 0.5, 1, 2, 3, 5 µm — +4.6 % from 1 to 2 µm, +0.7 % from 3 to 5 µm. Deeper
/// still, only the edges matter (the ball unloads earlier on the way in): RMS within 2 %
/// from 5 µm to 1 mm.
#[test]
fn depth_matters_until_the_drop_saturates() {
    let depths = [0.0005, 0.001, 0.002, 0.003, 0.005];
    let v: Vec<(f64, f64)> = depths
        .iter()
        .map(|&d| ptp(vec![defect(Shape::HalfSine, d, 5.0)]))
        .collect();
    let healthy = ptp(vec![]);
    assert!(v[0].0 > healthy.0);
    for w in v.windows(2) {
        assert!(
            w[1].0 > w[0].0,
            "PtP rises with depth below saturation: {v:?}"
        );
    }
    let early = v[2].0 / v[1].0 - 1.0; // 1 → 2 µm
    let late = v[4].0 / v[3].0 - 1.0; // 3 → 5 µm
    assert!(late < 0.3 * early, "saturation: {early} then {late}");
    let deep = ptp(vec![defect(Shape::HalfSine, 1.0, 5.0)]);
    assert!(
        (deep.1 / v[4].1 - 1.0).abs() < 0.02,
        "RMS {} vs {}",
        deep.1,
        v[4].1
    );
}

/// Shape matters little: at the paper's default defect the three shapes' PtP differ by
/// 0.16 % (measured 1.2851, 1.2869, 1.2872 µm: rectangle, half-sine, triangle). The paper
/// reports 0.2924/0.2915/0.2880 (1.5 %, rectangle largest); in this model the order is
/// reversed and the spread ten times smaller, because a ball in a deep defect unloads
/// fully whatever the profile: only the edge timing differs.
#[test]
fn shape_matters_little() {
    let v: Vec<f64> = Shape::ALL
        .iter()
        .map(|&s| ptp(vec![defect(s, 1.0, 5.0)]).0)
        .collect();
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!((hi - lo) / lo < 0.01, "{v:?}");
    let healthy = ptp(vec![]).0;
    assert!(
        lo > 1.2 * healthy,
        "every shape adds much more than the shapes differ"
    );
}

/// Length at H_d = 0.05 mm (the paper's length study): every length adds PtP over the
/// healthy machine, but in this model not monotonically (measured PtP 1.448, 1.372, 1.279,
/// 1.392, 1.286, 1.337 µm for L = 1, 2, 3, 4, 5, 8 mm, healthy 1.006). The paper says the
/// abnormal resonance grows with length; at this operating point the model does not show
/// that (see the note on the issue).
#[test]
fn every_length_adds_response() {
    let healthy = ptp(vec![]).0;
    for l in [1.0, 3.0, 8.0] {
        let (p, _) = ptp(vec![defect(Shape::HalfSine, 0.05, l)]);
        assert!(p > 1.2 * healthy, "L = {l}: {p} vs {healthy}");
    }
}

/// The closed-form linear points (`response::linear`, `sweep_with` with every point
/// formed in closed form) against the simulation (DOPRI5, rtol 1e-6) of the same sweep:
/// at F0 = 1 N the model is linear, so the two agree across the first mode, peak
/// included; at the library's 50 N far from the mode too (within 1 %: measured
/// 0.1–0.5 % at 100–140 Hz). The simulation is the independent figure; the linear
/// response's peak also lies at the linearised first natural frequency (eigenvalues of
/// the state-space matrix, `Derived::modal`).
#[test]
fn closed_form_linear_points_agree_with_the_simulation() {
    use feeddiag::response::linear::Linearised;
    use feeddiag::response::{sweep, sweep_with, LinearRule, LinearScope};
    let every = Some(LinearRule {
        below: 1e6,
        scope: LinearScope::Everywhere,
    });
    for (f0, from, to, step, tol) in [
        (1.0, 446.0, 470.0, 6.0, 0.03),
        (50.0, 100.0, 140.0, 20.0, 0.01),
    ] {
        let p = forced(f0);
        let s = spec(from, to, step);
        let sim = sweep(&p, &s, Direction::Up, &|| ()).unwrap();
        let lin = sweep_with(&p, &s, Direction::Up, every, &|| ()).unwrap();
        assert_eq!(sim.len(), lin.len());
        for (a, b) in sim.iter().zip(&lin) {
            assert_eq!(b.settle_reason, feeddiag::response::SettleReason::Linear);
            assert_eq!(b.rhs_evaluations, 0);
            let r = b.rms_m / a.rms_m;
            assert!(
                (r - 1.0).abs() < tol,
                "F0 {f0} N at {} Hz: closed form {:.4e} m, simulated {:.4e} m",
                a.frequency_hz,
                b.rms_m,
                a.rms_m
            );
        }
    }
    let m = forced(1.0).machine;
    let x0 = m.screw.nut_start_m;
    let fn1 = Derived::new(&m)
        .unwrap()
        .modal(&m, x0)
        .unwrap()
        .natural_frequencies_hz[0];
    let l = Linearised::new(&m).unwrap();
    let best = (0..2000)
        .map(|k| 300.0 + 0.1 * f64::from(k))
        .max_by(|a, b| {
            let amp = |f: f64| l.amplification(x0, f).unwrap();
            amp(*a).total_cmp(&amp(*b))
        })
        .unwrap();
    assert!(
        (best - fn1).abs() < 0.01 * fn1,
        "peak {best} Hz, mode {fn1} Hz"
    );
}

/// With a rule over the whole band, the points under the amplification bound are formed
/// in closed form and the rest simulated; with the tail rule only the points after the
/// last one at or above the bound are, and the simulated ones are those of the sweep
/// without a rule, bit for bit. The bound must exceed 1.
#[test]
fn linear_rule_splits_the_band() {
    use feeddiag::response::linear::Linearised;
    use feeddiag::response::{sweep, sweep_with, LinearRule, LinearScope, SettleReason};
    let p = forced(50.0);
    let l = Linearised::new(&p.machine).unwrap();
    let x0 = p.machine.screw.nut_start_m;
    let amp = |f: f64| l.amplification(x0, f).unwrap();
    let rule = |scope| Some(LinearRule { below: 3.0, scope });
    let s = spec(340.0, 420.0, 20.0);
    let pts = sweep_with(&p, &s, Direction::Up, rule(LinearScope::Everywhere), &|| ()).unwrap();
    assert_eq!(pts.len(), 5);
    let mut both = [false, false];
    for q in &pts {
        let closed = amp(q.frequency_hz) < 3.0;
        both[usize::from(closed)] = true;
        assert_eq!(
            q.settle_reason == SettleReason::Linear,
            closed,
            "{} Hz",
            q.frequency_hz
        );
        assert_eq!(q.rhs_evaluations == 0, closed, "{} Hz", q.frequency_hz);
    }
    assert_eq!(both, [true, true], "the band holds both kinds");

    // 420 and 480 Hz above the bound, 540 and 600 Hz under it, after them.
    let s = spec(420.0, 600.0, 60.0);
    let full = sweep(&p, &s, Direction::Up, &|| ()).unwrap();
    let tail = sweep_with(&p, &s, Direction::Up, rule(LinearScope::Tail), &|| ()).unwrap();
    assert_eq!(full.len(), 4);
    assert_eq!(tail.len(), 4);
    for (a, b) in full.iter().zip(&tail) {
        if amp(a.frequency_hz) >= 3.0 {
            assert_eq!(a, b, "{} Hz simulated as without the rule", a.frequency_hz);
        } else {
            assert_eq!(
                b.settle_reason,
                SettleReason::Linear,
                "{} Hz",
                a.frequency_hz
            );
        }
    }
    assert_ne!(tail[1].settle_reason, SettleReason::Linear);
    assert_eq!(tail[3].settle_reason, SettleReason::Linear);
    // The same band down: its tail is the low end, here nothing (420 Hz is above).
    let down = sweep_with(&p, &s, Direction::Down, rule(LinearScope::Tail), &|| ()).unwrap();
    assert!(down.iter().all(|q| q.settle_reason != SettleReason::Linear));

    let bad = LinearRule {
        below: 1.0,
        scope: LinearScope::Tail,
    };
    assert!(sweep_with(&p, &s, Direction::Up, Some(bad), &|| ()).is_err());
}
