//! The 3-DOF feed system of Eq 29 in feed-removed coordinates (MODEL.md item 2), as an
//! [`OdeSystem`] of six states y = [q1, q2, q3, q̇1, q̇2, q̇3]:
//!
//! - q1 = x_b, the bearing inner race;
//! - q2 = x2 − V·t, the screw shaft; δ_s = q2 − q1 (Eq 27);
//! - q3 = x3 − V·t, the nut; x_n = q3 − q2 and the response x of Eq 33 is q3.
//!
//! m_b·q̈1 + c_S(q̇1 − q̇2) + c_B·q̇1 + F_b = K_s(t)(q2 − q1)
//! m_s·q̈2 + c_S(q̇2 − q̇1) + c_N(q̇2 − q̇3) + K_s(t)(q2 − q1) = F_n
//! m_n·q̈3 + c_N(q̇3 − q̇2) + F_n = F0·sin(2πft)
//!
//! Cost of one right-hand side: two bearing-ball and two nut-ball force evaluations (the
//! healthy row and both nut sections are identical balls, MODEL.md item 4), one sine, and
//! one more ball force for each ball currently inside a defect — independent of the number
//! of balls in the bearing.

use crate::defect::{Profile, Race, Row};
use crate::machine::Derived;
use crate::model::contact::AxialContact;
use crate::model::problem::{Problem, ProblemError};
use crate::solve::{Harmonic, OdeSystem};

/// Most balls that may be inside defects at once.
pub const MAX_BALLS_IN_DEFECTS: usize = 32;

/// One defect in motion: its profile, its leading-edge angle θ0 and the angular speed Ω at
/// which the balls pass it (ω_c on the outer race, ω_n − ω_c on the inner, Eq 6).
#[derive(Debug, Clone, PartialEq)]
struct MovingDefect {
    profile: Profile,
    theta0: f64,
    omega: f64,
    race: Race,
    row: Row,
    edges: Vec<f64>,
}

/// The right-hand side of Eq 29 with every constant resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct FeedSystem {
    inv_m: [f64; 3],
    c_b: f64,
    c_s: f64,
    c_n: f64,
    ball: AxialContact,
    nut: AxialContact,
    z: f64,
    z_count: u32,
    n_s: f64,
    x_b0: f64,
    x_n0: f64,
    screw_k_len: f64,
    x0: f64,
    t_x0: f64,
    feed: f64,
    f0: f64,
    w_exc: f64,
    phase: f64,
    pitch: f64,
    defects: Vec<MovingDefect>,
    /// Derived constants the system was built from.
    pub derived: Derived,
}

/// Drop of one ball inside one or more defects.
#[derive(Debug, Clone, Copy, Default)]
struct BallDrop {
    row: Row,
    ball: u32,
    outer_m: f64,
    inner_m: f64,
}

impl FeedSystem {
    /// Resolve `problem` into a right-hand side.
    ///
    /// # Errors
    /// [`ProblemError`] if the machine, a defect or the operating point is invalid.
    pub fn new(problem: &Problem) -> Result<Self, ProblemError> {
        let m = &problem.machine;
        m.validate()?;
        problem.validate_operating()?;
        let d = Derived::new(m)?;
        let op = &problem.operating;
        let geo = m.bearing_geometry();
        let omega_c = geo.cage_speed_rad_s(op.motor_speed_rad_s);
        let z = m.bearing.balls_per_row;
        let pitch = 2.0 * std::f64::consts::PI / f64::from(z);
        let mut defects = Vec::with_capacity(problem.defects.len());
        let mut balls_at_once = 0usize;
        for (index, def) in problem.defects.iter().enumerate() {
            let race_d = match def.race {
                Race::Outer => m.bearing.outer_race_diameter_mm,
                Race::Inner => m.bearing.inner_race_diameter_mm,
            } * 1e-3;
            let profile = Profile::new(def, race_d, m.bearing.ball_diameter_mm * 1e-3)
                .map_err(|source| ProblemError::Defect { index, source })?;
            balls_at_once += (profile.span_rad / pitch).ceil() as usize + 1;
            let omega = match def.race {
                Race::Outer => omega_c,
                Race::Inner => op.motor_speed_rad_s - omega_c,
            };
            defects.push(MovingDefect {
                edges: profile.breakpoints(),
                profile,
                theta0: def.start_angle_rad.unwrap_or(pitch / 2.0),
                omega,
                race: def.race,
                row: def.row,
            });
        }
        if balls_at_once > MAX_BALLS_IN_DEFECTS {
            return Err(ProblemError::TooManyBallsInDefects {
                balls: balls_at_once,
                max: MAX_BALLS_IN_DEFECTS,
            });
        }
        Ok(FeedSystem {
            inv_m: [1.0 / d.m_b_kg, 1.0 / d.m_s_kg, 1.0 / d.m_n_kg],
            c_b: d.c_b_ns_per_m,
            c_s: d.c_s_ns_per_m,
            c_n: d.c_n_ns_per_m,
            ball: d.bearing_ball(m),
            nut: d.nut_ball(m),
            z: f64::from(z),
            z_count: z,
            n_s: f64::from(m.nut.loaded_balls_per_section),
            x_b0: d.x_b0_m,
            x_n0: d.x_n0_m,
            screw_k_len: d.screw_stiffness_length_n,
            x0: m.screw.nut_start_m,
            t_x0: op.nut_start_time_s,
            feed: m.feed_speed_m_s(op.motor_speed_rad_s),
            f0: op.force_n,
            w_exc: 2.0 * std::f64::consts::PI * op.excitation_hz,
            phase: op.excitation_phase_rad,
            pitch,
            defects,
            derived: d,
        })
    }

    /// Nut position X(t) = X0 + ω_n·P·(t − t_X0)/(2π), m (Eq 26; t_X0 = 0 in the paper).
    #[inline]
    pub fn nut_position(&self, t: f64) -> f64 {
        self.x0 + self.feed * (t - self.t_x0)
    }

    /// K_s(t) of Eq 26, N/m.
    #[inline]
    pub fn screw_stiffness(&self, t: f64) -> f64 {
        self.screw_k_len / self.nut_position(t)
    }

    /// Excitation F(t) = F0·sin(2πft + φ), N (φ = 0 in the paper).
    #[inline]
    pub fn excitation(&self, t: f64) -> f64 {
        self.f0 * (self.w_exc * t + self.phase).sin()
    }

    /// Call `f(ball, drop)` for every ball inside defect `d`: the piece of the profile is
    /// chosen at `piece_time` and evaluated at `t`.
    #[inline]
    fn for_each_ball_in<F: FnMut(u32, f64)>(
        &self,
        d: &MovingDefect,
        t: f64,
        piece_time: f64,
        mut f: F,
    ) {
        let phase = d.omega * piece_time - d.theta0;
        let mut psi_min = rem_pitch(phase, self.pitch);
        if psi_min >= self.pitch {
            psi_min -= self.pitch;
        }
        if psi_min >= d.profile.span_rad {
            return; // the common case: no ball inside
        }
        let n0 = ((phase - psi_min) / self.pitch).round() as i64;
        let shift = d.omega * (t - piece_time);
        let mut m = 0i64;
        loop {
            let psi = psi_min + m as f64 * self.pitch;
            let Some(piece) = d.profile.piece(psi) else {
                break;
            };
            let ball = (m - n0).rem_euclid(i64::from(self.z_count)) as u32;
            f(ball, d.profile.drop_on(piece, psi + shift));
            m += 1;
        }
    }

    /// The balls inside defects, with their drops merged per ball: several defects on one
    /// race over one ball count the deepest; defects on both races add. Returns the count
    /// written into `out`.
    fn ball_drops(
        &self,
        t: f64,
        piece_time: f64,
        out: &mut [BallDrop; MAX_BALLS_IN_DEFECTS],
    ) -> usize {
        let mut n = 0usize;
        for d in &self.defects {
            self.for_each_ball_in(d, t, piece_time, |ball, h| {
                let slot = match out[..n]
                    .iter()
                    .position(|b| b.ball == ball && b.row == d.row)
                {
                    Some(s) => s,
                    None => {
                        out[n] = BallDrop {
                            row: d.row,
                            ball,
                            outer_m: 0.0,
                            inner_m: 0.0,
                        };
                        n += 1;
                        n - 1
                    }
                };
                match d.race {
                    Race::Outer => out[slot].outer_m = out[slot].outer_m.max(h),
                    Race::Inner => out[slot].inner_m = out[slot].inner_m.max(h),
                }
            });
        }
        n
    }

    /// Restoring force of the bearing pair F_b (Eq 17 as MODEL.md item 3 reads it), N:
    /// the left row's balls, each with its own drop, minus the right row's.
    #[inline]
    pub fn bearing_force(&self, q1: f64, t: f64, piece_time: f64) -> f64 {
        let u_l = self.x_b0 + q1;
        let u_r = self.x_b0 - q1;
        let f_l = self.ball.force(u_l, 0.0);
        let f_r = self.ball.force(u_r, 0.0);
        let mut left = self.z * f_l;
        let mut right = self.z * f_r;
        match self.defects.len() {
            0 => {}
            1 => {
                // One defect: each ball inside it is corrected directly, no merging.
                let d = &self.defects[0];
                let (u, f, acc) = match d.row {
                    Row::Left => (u_l, f_l, &mut left),
                    Row::Right => (u_r, f_r, &mut right),
                };
                self.for_each_ball_in(d, t, piece_time, |_, h| {
                    *acc += self.ball.force(u, h) - f;
                });
            }
            _ => {
                let mut drops = [BallDrop::default(); MAX_BALLS_IN_DEFECTS];
                let n = self.ball_drops(t, piece_time, &mut drops);
                for b in &drops[..n] {
                    let h = b.outer_m + b.inner_m;
                    match b.row {
                        Row::Left => left += self.ball.force(u_l, h) - f_l,
                        Row::Right => right += self.ball.force(u_r, h) - f_r,
                    }
                }
            }
        }
        left - right
    }

    /// Restoring force of the nut F_n (Eq 25), N, at relative displacement x_n = q3 − q2.
    #[inline]
    pub fn nut_force(&self, x_n: f64) -> f64 {
        self.n_s * (self.nut.force(self.x_n0 + x_n, 0.0) - self.nut.force(self.x_n0 - x_n, 0.0))
    }

    /// Mechanical energy of the state relative to the preloaded equilibrium, J: kinetic,
    /// Hertz (2/5·K·δ^2.5 per ball), and screw ½·K_s·δ_s². Conserved when the damping, the
    /// excitation and the motor speed are zero.
    pub fn energy(&self, t: f64, y: &[f64; 6]) -> f64 {
        let m = [
            1.0 / self.inv_m[0],
            1.0 / self.inv_m[1],
            1.0 / self.inv_m[2],
        ];
        let kinetic = 0.5 * (m[0] * y[3] * y[3] + m[1] * y[4] * y[4] + m[2] * y[5] * y[5]);
        let bearing = |q1: f64| {
            let u_l = self.x_b0 + q1;
            let u_r = self.x_b0 - q1;
            let mut e = self.z * (self.ball.energy(u_l, 0.0) + self.ball.energy(u_r, 0.0));
            let mut drops = [BallDrop::default(); MAX_BALLS_IN_DEFECTS];
            let n = self.ball_drops(t, t, &mut drops);
            for b in &drops[..n] {
                let h = b.outer_m + b.inner_m;
                match b.row {
                    Row::Left => e += self.ball.energy(u_l, h) - self.ball.energy(u_l, 0.0),
                    Row::Right => e += self.ball.energy(u_r, h) - self.ball.energy(u_r, 0.0),
                }
            }
            e
        };
        let nut = |x_n: f64| {
            self.n_s
                * (self.nut.energy(self.x_n0 + x_n, 0.0) + self.nut.energy(self.x_n0 - x_n, 0.0))
        };
        let ds = y[1] - y[0];
        kinetic + bearing(y[0]) - bearing(0.0) + nut(y[2] - y[1]) - nut(0.0)
            + 0.5 * self.screw_stiffness(t) * ds * ds
    }

    /// Acceleration of the three coordinates at (t, y), m/s².
    pub fn accelerations(&self, t: f64, y: &[f64; 6]) -> [f64; 3] {
        let mut dy = [0.0; 6];
        self.rhs(t, y, &mut dy, t);
        [dy[3], dy[4], dy[5]]
    }

    /// Number of defects.
    pub fn defect_count(&self) -> usize {
        self.defects.len()
    }

    /// The analytic Jacobian ∂f/∂y of Eq 29 at state `y` and time `t` on the smooth
    /// piece named by `piece_time`, row-major (`j[i][k]` = ∂fᵢ/∂yₖ): the bearing's
    /// tangent stiffness ball by ball (each ball in a defect at its own drop), the nut's,
    /// K_s(t) of Eq 26, and the damping.
    pub fn jacobian(&self, t: f64, y: &[f64; 6], piece_time: f64) -> [[f64; 6]; 6] {
        let [q1, q2, q3, ..] = *y;
        let k_b = self.bearing_stiffness(q1, t, piece_time);
        let x_n = q3 - q2;
        let k_n =
            self.n_s * (self.nut.stiffness(self.x_n0 + x_n) + self.nut.stiffness(self.x_n0 - x_n));
        let k_s = self.screw_stiffness(t);
        let [ib, is, in_] = self.inv_m;
        let (cb, cs, cn) = (self.c_b, self.c_s, self.c_n);
        [
            [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            [
                -(k_b + k_s) * ib,
                k_s * ib,
                0.0,
                -(cs + cb) * ib,
                cs * ib,
                0.0,
            ],
            [
                k_s * is,
                -(k_s + k_n) * is,
                k_n * is,
                cs * is,
                -(cs + cn) * is,
                cn * is,
            ],
            [0.0, k_n * in_, -k_n * in_, 0.0, cn * in_, -cn * in_],
        ]
    }

    /// dF_b/dq1, N/m: both rows' tangent stiffness, each ball in a defect at its drop.
    fn bearing_stiffness(&self, q1: f64, t: f64, piece_time: f64) -> f64 {
        let u_l = self.x_b0 + q1;
        let u_r = self.x_b0 - q1;
        let (k_l, k_r) = (self.ball.stiffness(u_l), self.ball.stiffness(u_r));
        let mut k = self.z * (k_l + k_r);
        let mut drops = [BallDrop::default(); MAX_BALLS_IN_DEFECTS];
        let n = self.ball_drops(t, piece_time, &mut drops);
        for b in &drops[..n] {
            let h = b.outer_m + b.inner_m;
            match b.row {
                Row::Left => k += self.ball.stiffness_with_drop(u_l, h) - k_l,
                Row::Right => k += self.ball.stiffness_with_drop(u_r, h) - k_r,
            }
        }
        k
    }
}

/// `x.rem_euclid(y)` for y > 0, bit for bit, without the software `fmod` in the common
/// case: for x > 0 and q = ⌊x/y⌋ the remainder x − q·y is exactly representable (as fmod's
/// result always is), so one fused multiply–add gives it exactly; a q that the division
/// rounded to the neighbouring integer puts the result outside [0, y), and then (and for
/// x ≤ 0, a signed zero included, or a non-finite x) `rem_euclid` itself is used. The DOPRI5 output, from which
/// the shipped libraries are built, is therefore unchanged.
#[inline]
fn rem_pitch(x: f64, y: f64) -> f64 {
    if x > 0.0 && x < 1e15 * y {
        // ⌊x/y⌋ by truncation (x/y is positive and below 1e15): one conversion, not the
        // software `floor` of a baseline x86-64 build.
        let q = ((x / y) as i64) as f64;
        let r = (-q).mul_add(y, x);
        if (0.0..y).contains(&r) {
            return r;
        }
    }
    x.rem_euclid(y)
}

impl FeedSystem {
    /// The right-hand side of Eq 29 with the excitation force `f`, N.
    #[inline]
    fn rhs_with(&self, t: f64, y: &[f64; 6], dy: &mut [f64; 6], piece_time: f64, f: f64) {
        let [q1, q2, q3, v1, v2, v3] = *y;
        let fb = self.bearing_force(q1, t, piece_time);
        let fnut = self.nut_force(q3 - q2);
        let fs = self.screw_stiffness(t) * (q2 - q1);
        dy[0] = v1;
        dy[1] = v2;
        dy[2] = v3;
        dy[3] = (-self.c_s * (v1 - v2) - self.c_b * v1 - fb + fs) * self.inv_m[0];
        dy[4] = (-self.c_s * (v2 - v1) - self.c_n * (v2 - v3) - fs + fnut) * self.inv_m[1];
        dy[5] = (-self.c_n * (v3 - v2) - fnut + f) * self.inv_m[2];
    }
}

impl OdeSystem<6> for FeedSystem {
    #[inline]
    fn rhs(&self, t: f64, y: &[f64; 6], dy: &mut [f64; 6], piece_time: f64) {
        self.rhs_with(t, y, dy, piece_time, self.excitation(t));
    }

    /// Eq 29 without the excitation F0·sin(2πft + φ) (the exponential integrator
    /// integrates it exactly): no sine to evaluate.
    #[inline]
    fn rhs_unforced(&self, t: f64, y: &[f64; 6], dy: &mut [f64; 6], piece_time: f64) -> bool {
        self.rhs_with(t, y, dy, piece_time, 0.0);
        true
    }

    /// The Jacobian at the preloaded equilibrium (y = 0) with K_s(t) and the balls in the
    /// defects at their drops on this piece: the stiff linear part of Eq 29 whose three
    /// modes (about 0.46, 2.1 and 6.1 kHz) the exponential integrator propagates exactly.
    fn linear_part(&self, t: f64, piece_time: f64) -> Option<[[f64; 6]; 6]> {
        Some(self.jacobian(t, &[0.0; 6], piece_time))
    }

    /// F0·sin(2πft + φ) on the nut equation.
    fn harmonic_forcing(&self) -> Option<Harmonic<6>> {
        Some(Harmonic {
            amplitude: [0.0, 0.0, 0.0, 0.0, 0.0, self.f0 * self.inv_m[2]],
            omega_rad_s: self.w_exc,
            phase_rad: self.phase,
        })
    }

    fn next_breakpoint(&self, t: f64) -> f64 {
        let mut best = f64::INFINITY;
        let eps = 1e-12 * t.abs().max(1.0);
        for d in &self.defects {
            if d.omega <= 0.0 {
                continue;
            }
            let period = self.pitch / d.omega;
            for &e in &d.edges {
                // Ω·t' − θ0 ≡ e (mod pitch), t' > t.
                let n = ((d.omega * t - d.theta0 - e) / self.pitch).floor() + 1.0;
                let mut tb = (d.theta0 + e + n * self.pitch) / d.omega;
                while tb <= t + eps {
                    tb += period;
                }
                best = best.min(tb);
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::defect::{Defect, Shape};

    #[test]
    fn equilibrium_is_force_free() {
        let sys = FeedSystem::new(&Problem::liu2023(vec![])).unwrap();
        assert!(sys.bearing_force(0.0, 0.3, 0.3).abs() < 1e-9);
        assert!(sys.nut_force(0.0).abs() < 1e-9);
        // Pushing the race towards the left row raises F_b (MODEL.md item 3).
        assert!(sys.bearing_force(1e-7, 0.0, 0.0) > 0.0);
        assert!(sys.nut_force(1e-7) > 0.0);
    }

    /// A ball inside a deep defect carries nothing: F_b at x_b = 0 drops by exactly one
    /// ball's preload share, 290/13 N.
    #[test]
    fn deep_defect_unloads_one_ball() {
        let mut d = Defect::liu2023_default();
        d.shape = Shape::Rectangle;
        // Put the defect's leading edge just behind ball 1 at t = 0.
        d.start_angle_rad = Some(-0.01);
        let sys = FeedSystem::new(&Problem::liu2023(vec![d])).unwrap();
        let fb = sys.bearing_force(0.0, 0.0, 0.0);
        assert!((fb + 290.0 / 13.0).abs() < 1e-9, "{fb}");
    }

    /// The analytic Jacobian agrees with central differences of the right-hand side, with
    /// a ball inside a shallow defect (partly loaded) and away from equilibrium.
    #[test]
    fn jacobian_matches_finite_differences() {
        let mut d = Defect::liu2023_default();
        d.depth_mm = 0.001;
        let sys = FeedSystem::new(&Problem::liu2023(vec![d])).unwrap();
        let (t, p) = (0.05, 0.05);
        let y = [2e-7, -1e-7, 3e-7, 1e-4, -2e-4, 3e-4];
        let j = sys.jacobian(t, &y, p);
        let scale = [1e-10, 1e-10, 1e-10, 1e-6, 1e-6, 1e-6];
        for k in 0..6 {
            let (mut yp, mut ym) = (y, y);
            yp[k] += scale[k];
            ym[k] -= scale[k];
            let (mut fp, mut fm) = ([0.0; 6], [0.0; 6]);
            sys.rhs(t, &yp, &mut fp, p);
            sys.rhs(t, &ym, &mut fm, p);
            for i in 0..6 {
                let fd = (fp[i] - fm[i]) / (2.0 * scale[k]);
                let tol = 1e-5 * fd.abs().max(1.0);
                assert!(
                    (fd - j[i][k]).abs() <= tol,
                    "J[{i}][{k}] = {} vs {fd}",
                    j[i][k]
                );
            }
        }
    }

    /// `rem_pitch` is `rem_euclid` bit for bit, near multiples of the pitch too.
    #[test]
    fn rem_pitch_is_rem_euclid() {
        let y = 2.0 * std::f64::consts::PI / 13.0;
        let mut x: f64 = -1.0;
        for z in [0.0, -0.0, f64::MIN_POSITIVE, y, -y] {
            assert_eq!(rem_pitch(z, y).to_bits(), z.rem_euclid(y).to_bits(), "{z}");
        }
        while x < 2000.0 {
            for v in [x, x.next_up(), x.next_down(), (x / y).round() * y] {
                assert_eq!(rem_pitch(v, y).to_bits(), v.rem_euclid(y).to_bits(), "{v}");
            }
            x += 0.000_123_7 * (1.0 + x.abs());
        }
        for k in 0..20_000 {
            let v = f64::from(k) * y;
            for w in [v, v.next_up(), v.next_down()] {
                assert_eq!(rem_pitch(w, y).to_bits(), w.rem_euclid(y).to_bits(), "{w}");
            }
        }
    }

    /// The breakpoints fall where balls cross the profile's edges, once per ball pass
    /// per edge: four edges of the half-sine every 1/BPFO.
    #[test]
    fn breakpoints_follow_ball_passes() {
        let sys = FeedSystem::new(&Problem::liu2023(vec![Defect::liu2023_default()])).unwrap();
        let mut t = 0.0;
        let mut n = 0;
        while t < 1.0 {
            t = sys.next_breakpoint(t);
            n += 1;
        }
        // BPFO = 14.126 Hz: 14 or 15 passes in the first second, 4 edges each.
        assert!((56..=61).contains(&(n - 1)), "{n}");
    }
}
