//! The DFT of one window at many arbitrary frequencies from one zero-padded real FFT
//! (a type-2 non-uniform FFT with a Gaussian kernel; Greengard & Lee, SIAM Review 46,
//! 2004): what the fundamental search of [`super::OrderPlan::measure`] evaluates its
//! comb grid with, before the exact kernel ([`super::kernel::dft_lanes`]) takes the
//! values its decisions rest on.
//!
//! With the samples centred, `m = n − c`, `Z(ω) = e^{−iωc} Σ_m u_m e^{−iωm}`. Writing
//! `u_m = a_m e^{−τm²}` and `e^{−τm²}` as the Fourier integral of a Gaussian,
//! `Σ_m u_m e^{−iωm} = (4πτ)^{−1/2} ∫ e^{−ξ²/4τ} A(ω − ξ) dξ` with
//! `A(ν) = Σ_m a_m e^{−iνm}`, which the `P`-point FFT of `a` samples at `ν_j = 2πj/P`;
//! the integral, taken by the trapezoid rule on that grid over the `2K` nodes nearest
//! `ω`, errs by about `e^{−τ(P − M)²}` (the rule's aliasing, `M` = the largest `|m|`)
//! plus `e^{−(2πK/P)²/4τ}` (the kernel's truncation). With `P = 2N` and
//! `τ = πK / (3N²)` both are `e^{−3πK/4}`: 4·10⁻¹⁷ for `K = 16`, below the rounding
//! (the deconvolution `1/e^{−τm²}` is at most `e^{πK/12}` = 66 at the window's ends).
//! Measured against the exact kernel on 1 s windows at 10 kHz: relative error below
//! 1e-11 of the window's energy (`tests.rs`, `zoom_matches_kernel`).

use realfft::num_complex::Complex;

use crate::signal::fft::RealFftPlan;
use crate::signal::SignalError;

/// Kernel nodes on each side of a frequency.
const K: usize = 16;

/// A plan for windows of `n` samples: the FFT of twice their length, the deconvolution
/// and, once [`ZoomPlan::load`] has been given a window, its padded spectrum.
#[derive(Debug)]
pub(super) struct ZoomPlan {
    n: usize,
    p: usize,
    centre: usize,
    tau: f64,
    deconvolve: Vec<f64>,
    fft: RealFftPlan,
    padded: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
}

impl ZoomPlan {
    /// Plan for windows of `n` samples.
    ///
    /// # Errors
    /// [`SignalError`] for `n == 0`.
    pub(super) fn new(n: usize) -> Result<Self, SignalError> {
        let p = 2 * n.max(1);
        let centre = n / 2;
        let nf = n.max(1) as f64;
        let tau = std::f64::consts::PI * K as f64 / (3.0 * nf * nf);
        let deconvolve = (0..n)
            .map(|i| {
                let m = i as f64 - centre as f64;
                (tau * m * m).exp()
            })
            .collect();
        let fft = RealFftPlan::new(p)?;
        Ok(ZoomPlan {
            n,
            p,
            centre,
            tau,
            deconvolve,
            spectrum: vec![Complex::new(0.0, 0.0); fft.bins()],
            fft,
            padded: vec![0.0; p],
        })
    }

    /// Take window `v` (already tapered; `n` samples): its padded spectrum.
    ///
    /// # Errors
    /// [`SignalError`] for another length than planned.
    pub(super) fn load(&mut self, v: &[f64]) -> Result<(), SignalError> {
        if v.len() != self.n {
            return Err(SignalError::LengthMismatch {
                what: "zoom window",
                expected: self.n,
                got: v.len(),
            });
        }
        self.padded.iter_mut().for_each(|x| *x = 0.0);
        // a_m at index m mod P.
        for (i, (&x, &d)) in v.iter().zip(&self.deconvolve).enumerate() {
            let m = i as isize - self.centre as isize;
            let at = m.rem_euclid(self.p as isize) as usize;
            self.padded[at] = x * d;
        }
        let padded = std::mem::take(&mut self.padded);
        let r = self.fft.process(&padded, &mut self.spectrum);
        self.padded = padded;
        r
    }

    /// `A_j` for any integer `j` (the spectrum is `P`-periodic and Hermitian).
    fn a(&self, j: i64) -> Complex<f64> {
        let p = self.p as i64;
        let j = j.rem_euclid(p);
        if j as usize <= self.p / 2 {
            self.spectrum[j as usize]
        } else {
            self.spectrum[(p - j) as usize].conj()
        }
    }

    /// `Σ_n v_n e^{−2πi f n/fs}` of the loaded window, as `(re, im)` (the sum the
    /// exact kernel forms, to about 1e-11 of the window's energy).
    pub(super) fn line(&self, f_hz: f64, fs: f64) -> (f64, f64) {
        let omega = 2.0 * std::f64::consts::PI * f_hz / fs;
        let x = f_hz / fs * self.p as f64;
        let j0 = x.floor() as i64;
        let h = 2.0 * std::f64::consts::PI / self.p as f64;
        let alpha = h * h / (4.0 * self.tau);
        let mut s = Complex::new(0.0, 0.0);
        for j in (j0 - K as i64 + 1)..=(j0 + K as i64) {
            let d = x - j as f64;
            s += self.a(j) * (-alpha * d * d).exp();
        }
        let scale = h / (4.0 * std::f64::consts::PI * self.tau).sqrt();
        let (sn, cs) = (omega * self.centre as f64).sin_cos();
        // e^{−iωc} · s · scale
        let re = scale * (s.re * cs + s.im * sn);
        let im = scale * (s.im * cs - s.re * sn);
        (re, im)
    }
}
