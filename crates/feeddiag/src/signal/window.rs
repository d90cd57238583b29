//! Window functions, tabulated once per length.

/// A periodic Hann window of length `n` (the DFT-even form used for spectral analysis):
/// `w[i] = 0.5 − 0.5·cos(2πi/n)`. Length 1 gives `[1.0]`; length 0 an empty table.
pub fn hann(n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![1.0];
    }
    (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect()
}

/// A rectangular window (all ones) of length `n`.
pub fn rectangular(n: usize) -> Vec<f64> {
    vec![1.0; n]
}

/// Which window a plan applies before its FFT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WindowKind {
    /// No taper.
    Rectangular,
    /// Periodic Hann.
    #[default]
    Hann,
}

impl WindowKind {
    /// The window table of length `n`.
    pub fn table(self, n: usize) -> Vec<f64> {
        match self {
            WindowKind::Rectangular => rectangular(n),
            WindowKind::Hann => hann(n),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hann_sums_to_half_n() {
        for n in [2usize, 3, 8, 101, 1024] {
            let s: f64 = hann(n).iter().sum();
            assert!((s - n as f64 / 2.0).abs() < 1e-9, "n={n}: {s}");
        }
        assert_eq!(hann(1), vec![1.0]);
        assert!(hann(0).is_empty());
    }
}
