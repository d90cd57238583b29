//! Localized raceway defects and the ball-drop profile H(θ) (Eqs 6–13, MODEL.md items 5–8).
//!
//! A defect is described by its shape, length L (along the race), width B (across it) and
//! depth H_d. A ball passing over it drops by H(B, L) = min(H_d, r_b − √(r_b² − (min(B,L)/2)²))
//! (Eq 8) — the ball cannot reach the bottom of a narrow pit — following the profile of its
//! shape over the angular span 2·asin(L/d) of the race (MODEL.md item 6).

use serde::{Deserialize, Serialize};

/// Profile shape of a defect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// H(B, L) over the whole span (Eq 11): a jump at each edge.
    Rectangle,
    /// Quarter-sine fall over Δt, flat bottom over ΔT, quarter-sine rise over Δt (Eq 9 with
    /// the denominator 2Δt, MODEL.md item 5): continuous, with kinks at the edges.
    HalfSine,
    /// Linear to H(B, L) at mid-span and back (Eq 10 read symmetrically, MODEL.md item 7).
    Triangle,
}

impl Shape {
    /// All shapes, in a fixed order.
    pub const ALL: [Shape; 3] = [Shape::Rectangle, Shape::HalfSine, Shape::Triangle];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Rectangle => "rectangle",
            Shape::HalfSine => "half-sine",
            Shape::Triangle => "triangle",
        }
    }
}

impl std::str::FromStr for Shape {
    type Err = DefectError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "rectangle" | "rect" => Ok(Shape::Rectangle),
            "half-sine" | "halfsine" | "half_sine" => Ok(Shape::HalfSine),
            "triangle" => Ok(Shape::Triangle),
            other => Err(DefectError::UnknownShape {
                given: other.to_string(),
            }),
        }
    }
}

/// Which race carries the defect (Eq 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Race {
    /// Outer race (the paper's case): balls pass at the cage speed ω_c.
    #[default]
    Outer,
    /// Inner race: the defect turns with the shaft, balls pass it at ω_n − ω_c.
    Inner,
}

/// Which row of the double-row bearing carries the defect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Row {
    /// The row whose approach grows with +x_b (Eqs 2, 4): the paper's defective row.
    #[default]
    Left,
    /// The row whose approach shrinks with +x_b (Eqs 3, 5).
    Right,
}

/// A localized defect as a user describes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Defect {
    /// Profile shape.
    pub shape: Shape,
    /// Depth H_d, mm.
    pub depth_mm: f64,
    /// Length L along the race, mm.
    pub length_mm: f64,
    /// Width B across the race, mm.
    pub width_mm: f64,
    /// Race.
    #[serde(default)]
    pub race: Race,
    /// Row.
    #[serde(default)]
    pub row: Row,
    /// Angle θ0 of the defect's leading edge, rad; `None` means π/Z, between balls 1 and 2
    /// at t = 0 (MODEL.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_angle_rad: Option<f64>,
}

impl Defect {
    /// The paper's default defect: half-sine, L = 5 mm, B = 3 mm, H_d = 1 mm, outer race,
    /// left row.
    pub fn liu2023_default() -> Self {
        Defect {
            shape: Shape::HalfSine,
            depth_mm: 1.0,
            length_mm: 5.0,
            width_mm: 3.0,
            race: Race::Outer,
            row: Row::Left,
            start_angle_rad: None,
        }
    }
}

/// A defect description that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DefectError {
    /// An unknown shape name.
    #[error("unknown defect shape '{given}' (expected none, rectangle, half-sine or triangle)")]
    UnknownShape {
        /// The name given.
        given: String,
    },
    /// A dimension outside its range.
    #[error("defect {field} = {value} mm: expected {expected}")]
    OutOfRange {
        /// `depth`, `length` or `width`.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: String,
    },
}

/// The piece of a profile a ball is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Piece {
    /// Falling edge (half-sine, triangle) or the whole span (rectangle).
    Fall,
    /// Flat bottom (half-sine only).
    Bottom,
    /// Rising edge (half-sine, triangle).
    Rise,
}

/// A defect resolved against a race: the drop H(B, L), the angles Δt and ΔT, the span and
/// the profile, as functions of the angle ψ ∈ [0, span) from the defect's leading edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Profile {
    /// Shape.
    pub shape: Shape,
    /// Drop H(B, L), m (Eq 8).
    pub drop_m: f64,
    /// Δt = asin(min(B, L)/d), rad (Eq 12).
    pub edge_rad: f64,
    /// ΔT = 2·asin(L/d) − 2Δt, clamped at 0, rad (Eq 13 as MODEL.md item 6 reads it).
    pub bottom_rad: f64,
    /// Whole span 2Δt + ΔT, rad.
    pub span_rad: f64,
}

impl Profile {
    /// Resolve `defect` for a race of diameter `race_diameter_m` and balls of diameter
    /// `ball_diameter_m`.
    ///
    /// # Errors
    /// [`DefectError::OutOfRange`] for non-positive or non-finite dimensions, or a length
    /// or width not shorter than the race diameter.
    pub fn new(
        defect: &Defect,
        race_diameter_m: f64,
        ball_diameter_m: f64,
    ) -> Result<Self, DefectError> {
        let race_mm = race_diameter_m * 1e3;
        for (field, value) in [
            ("depth", defect.depth_mm),
            ("length", defect.length_mm),
            ("width", defect.width_mm),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DefectError::OutOfRange {
                    field,
                    value,
                    expected: "a finite size > 0 (use shape none for no defect)".into(),
                });
            }
        }
        for (field, value) in [("length", defect.length_mm), ("width", defect.width_mm)] {
            if value >= race_mm {
                return Err(DefectError::OutOfRange {
                    field,
                    value,
                    expected: format!("less than the race diameter {race_mm} mm"),
                });
            }
        }
        if defect.depth_mm >= ball_diameter_m * 1e3 * 10.0 {
            return Err(DefectError::OutOfRange {
                field: "depth",
                value: defect.depth_mm,
                expected: "a depth below ten ball diameters".into(),
            });
        }
        if let Some(a) = defect.start_angle_rad {
            if !a.is_finite() {
                return Err(DefectError::OutOfRange {
                    field: "start angle",
                    value: a,
                    expected: "a finite angle in rad".into(),
                });
            }
        }
        let l = defect.length_mm * 1e-3;
        let b = defect.width_mm * 1e-3;
        let h_d = defect.depth_mm * 1e-3;
        let m = l.min(b);
        let r_b = 0.5 * ball_diameter_m;
        let geometric = if 0.5 * m >= r_b {
            f64::INFINITY
        } else {
            r_b - (r_b * r_b - 0.25 * m * m).sqrt()
        };
        let edge = (m / race_diameter_m).asin();
        let span = 2.0 * (l / race_diameter_m).asin();
        let bottom = (span - 2.0 * edge).max(0.0);
        Ok(Profile {
            shape: defect.shape,
            drop_m: h_d.min(geometric),
            edge_rad: edge,
            bottom_rad: bottom,
            span_rad: 2.0 * edge + bottom,
        })
    }

    /// The piece of the profile at angle ψ from the leading edge; `None` outside [0, span).
    #[inline]
    pub fn piece(&self, psi: f64) -> Option<Piece> {
        if !(0.0..self.span_rad).contains(&psi) {
            return None;
        }
        Some(match self.shape {
            Shape::Rectangle => Piece::Fall,
            Shape::HalfSine => {
                if psi < self.edge_rad {
                    Piece::Fall
                } else if psi < self.edge_rad + self.bottom_rad {
                    Piece::Bottom
                } else {
                    Piece::Rise
                }
            }
            Shape::Triangle => {
                if psi < 0.5 * self.span_rad {
                    Piece::Fall
                } else {
                    Piece::Rise
                }
            }
        })
    }

    /// The drop on a given piece at angle ψ, m: the piece's smooth formula, evaluated
    /// also slightly outside the piece (an integrator step that ends on a breakpoint
    /// evaluates its last stage there, on the piece it started on).
    #[inline]
    pub fn drop_on(&self, piece: Piece, psi: f64) -> f64 {
        let h = self.drop_m;
        match (self.shape, piece) {
            (Shape::Rectangle, _) => h,
            (Shape::HalfSine, Piece::Fall) => {
                h * (std::f64::consts::FRAC_PI_2 * psi / self.edge_rad).sin()
            }
            (Shape::HalfSine, Piece::Bottom) => h,
            (Shape::HalfSine, Piece::Rise) => {
                h * (std::f64::consts::FRAC_PI_2 * (psi - self.bottom_rad) / self.edge_rad).sin()
            }
            (Shape::Triangle, Piece::Fall | Piece::Bottom) => h * psi / (0.5 * self.span_rad),
            (Shape::Triangle, Piece::Rise) => h * (self.span_rad - psi) / (0.5 * self.span_rad),
        }
    }

    /// The drop H at angle ψ from the leading edge, m; 0 outside the span.
    #[inline]
    pub fn drop_at(&self, psi: f64) -> f64 {
        match self.piece(psi) {
            Some(p) => self.drop_on(p, psi),
            None => 0.0,
        }
    }

    /// Angles from the leading edge where the profile is not smooth (jumps or kinks),
    /// ascending; the adaptive solver restarts there.
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut v = match self.shape {
            Shape::Rectangle => vec![0.0, self.span_rad],
            Shape::HalfSine => vec![
                0.0,
                self.edge_rad,
                self.edge_rad + self.bottom_rad,
                self.span_rad,
            ],
            Shape::Triangle => vec![0.0, 0.5 * self.span_rad, self.span_rad],
        };
        v.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const D_BO: f64 = 54.981e-3;
    const D_B: f64 = 8.8e-3;

    fn profile(shape: Shape) -> Profile {
        let mut d = Defect::liu2023_default();
        d.shape = shape;
        Profile::new(&d, D_BO, D_B).unwrap()
    }

    /// MODEL.md "Numbers that follow from the text alone".
    #[test]
    fn model_md_numbers() {
        let p = profile(Shape::HalfSine);
        assert!((p.drop_m - 0.26358e-3).abs() < 1e-8, "{}", p.drop_m);
        assert!((p.edge_rad - 0.054591).abs() < 1e-6, "{}", p.edge_rad);
        assert!((p.span_rad - 0.182133).abs() < 1e-6, "{}", p.span_rad);
        // A shallow defect: the depth limits the drop.
        let mut d = Defect::liu2023_default();
        d.depth_mm = 0.01;
        assert!((Profile::new(&d, D_BO, D_B).unwrap().drop_m - 1e-5).abs() < 1e-18);
    }

    /// Half-sine and triangle are continuous everywhere, including at their edges;
    /// the rectangle jumps by H at both edges.
    #[test]
    fn continuity_and_jumps() {
        let eps = 1e-12;
        for shape in [Shape::HalfSine, Shape::Triangle] {
            let p = profile(shape);
            for &x in &p.breakpoints() {
                let left = p.drop_at(x - eps);
                let right = p.drop_at(x + eps);
                assert!(
                    (left - right).abs() < 1e-12,
                    "{shape:?} at {x}: {left} vs {right}"
                );
            }
            assert!(p.drop_at(p.span_rad - eps) < 1e-9);
            let mid = 0.5 * p.span_rad;
            assert!((p.drop_at(mid) - p.drop_m).abs() < 1e-12);
        }
        let p = profile(Shape::Rectangle);
        assert_eq!(p.drop_at(-1e-12), 0.0);
        assert_eq!(p.drop_at(1e-12), p.drop_m);
        assert_eq!(p.drop_at(p.span_rad - 1e-12), p.drop_m);
        assert_eq!(p.drop_at(p.span_rad + 1e-12), 0.0);
    }

    /// Closed forms of each profile at chosen points.
    #[test]
    fn closed_forms() {
        let p = profile(Shape::HalfSine);
        let psi = 0.5 * p.edge_rad;
        let want = p.drop_m * (std::f64::consts::FRAC_PI_4).sin();
        assert!((p.drop_at(psi) - want).abs() < 1e-15);
        let psi = p.span_rad - 0.5 * p.edge_rad;
        assert!((p.drop_at(psi) - want).abs() < 1e-15);
        let t = profile(Shape::Triangle);
        assert!((t.drop_at(0.25 * t.span_rad) - 0.5 * t.drop_m).abs() < 1e-15);
        assert!((t.drop_at(0.75 * t.span_rad) - 0.5 * t.drop_m).abs() < 1e-15);
    }

    #[test]
    fn length_shorter_than_width() {
        let mut d = Defect::liu2023_default();
        d.length_mm = 2.0;
        let p = Profile::new(&d, D_BO, D_B).unwrap();
        assert_eq!(p.bottom_rad, 0.0);
        assert!((p.span_rad - 2.0 * (2.0 / 54.981f64).asin()).abs() < 1e-15);
    }

    #[test]
    fn bad_sizes_are_named() {
        let mut d = Defect::liu2023_default();
        d.depth_mm = -1.0;
        let e = Profile::new(&d, D_BO, D_B).unwrap_err().to_string();
        assert!(e.contains("depth"), "{e}");
        d.depth_mm = 1.0;
        d.length_mm = 60.0;
        assert!(Profile::new(&d, D_BO, D_B)
            .unwrap_err()
            .to_string()
            .contains("length"));
        assert!("hexagon".parse::<Shape>().is_err());
    }
}
