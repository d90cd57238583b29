//! Lines of the squared envelope at whole orders of BPFO, in a fixed resonance band: the
//! accelerometer's signature of a localized defect's length.
//!
//! (Module documentation with the measured comparison of the candidates: see the end of
//! this comment block, "Choice".)
//!
//! In the nut's displacement the defect's quasi-static pulse train carries the length in
//! its low BPFO orders ([`super::orders`]). In acceleration those orders are weighted by
//! `(2πf)²`: at BPFO ≈ 14 Hz the first order is 37 dB weaker relative to the 120 Hz
//! excitation than in displacement, and under white measurement noise set by the
//! record's (excitation- and resonance-dominated) variance it sinks. What acceleration
//! shows instead is the *transients*: the ball unloading as it enters the defect and
//! reloading as it leaves it ring the structure's resonances, once each per ball pass,
//! `τ = L/v` apart (Sawalhi & Randall 2011). The squared envelope `e = |z|²` of the
//! record band-passed around the excited resonances is a train of those bursts at
//! BPFO; its order lines
//!
//! `E_k = 2/Σw · Σ_n w_n (e_n − ē) e^{−2πi k f n/fs}`  (Hann, as [`super::orders`])
//!
//! are, for an entry burst `a` and an exit burst `b` of envelope spectra `A(f)`, `B(f)`,
//! `E_k ∝ A(kf) + B(kf)·e^{−2πi k f τ}`: the delay `τ` appears as a modulation across
//! the orders, and, referred to the fundamental's phase (`Y_k = E_k e^{−i k φ_1}`, which
//! removes the window's start time), in both magnitude and phase. As `f ∝ ω` and
//! `τ ∝ 1/ω`, `k f τ` depends on the length, not on the speed.
//!
//! The band is fixed by the configuration (`[features] ses_band_hz`), not chosen per
//! window by the kurtogram: a library entry and a record must be demodulated in the same
//! band to be comparable.
//!
//! The noise of one component is the median of `|E(f)|²` over the bins from 1 Hz to
//! `(K + ½)·f` (at most half the band's width, where the squared envelope of band
//! noise is still flat), leaving out two bins either side of every order, over `2 ln 2`
//! (as [`super::orders`]: a Gaussian component's squared modulus is exponential). It is
//! the record's own floor, signal-times-noise cross terms included.
//!
//! # Choice, measured
//! `feeddiag eval --library LIB --cases 100 --healthy 100 --seed S [--components C]
//! [--no-integrate]` at 20 dB, operating points between the nodes, one 1 s window
//! (development seeds 201–205; `--components` picks the blocks the matcher compares, of
//! those the library holds). Detection: drop ≥ 5 µm; length error over the detected
//! defects; coverage: the length interval holds the truth.
//!
//! | library (acceleration, 10 kHz, 3 speeds) | components | detection | false alarms | length error median / p90 | coverage | `no_match` |
//! |---|---|---|---|---|---|---|
//! | 1 mm length nodes, 20 raw + 20 SES orders, seed 201 | raw orders as measured | 85/85 | 0/100 | 1.99 / 6.13 mm | 96.9 % | 0 % |
//! | same | raw orders ÷ (2πkf)² (integrated) | 85/85 | 0/100 | 1.76 / 5.96 mm | 95.9 % | 0 % |
//! | same | SES orders | 84/85 | 0/100 | 0.48 / 4.08 mm | 63 % | 15 % |
//! | same | both | 85/85 | 0/100 | 0.64 / 4.50 mm | 68 % | 13 % |
//! | 0.5 mm length nodes, 8 raw + 8 SES orders, seed 204 | raw ÷ (2πkf)² | 34/76 | 0/100 | 1.43 / 7.65 mm | 100 % | 0 % |
//! | same | SES orders | 75/76 | 0/100 | 0.045 / 4.88 mm | 93.3 % | 2 % |
//! | same | both (chosen) | 75/76 | 1/100 | 0.053 / 4.70 mm | 95.6 % | 1 % |
//!
//! Band (seed 205, 150 + 60 cases, a one-node library at 16 rad/s and 120 Hz, 0.5 mm
//! nodes): 1000–3000 Hz 105/106 detected, median / p90 0.15 / 4.45 mm, coverage 83 %;
//! 1700–2400 Hz (the second mode alone) 105/106, 0.15 / 4.67 mm, 85 %; 350–3000 Hz (the
//! first mode too) 106/106, 0.69 / 5.48 mm, 71 %. The shipped library uses 1000–3000 Hz.
//!
//! What the measurements say:
//! - **Integrating the raw orders** (÷ (2πkf)², with their noise: `MatcherConfig::
//!   integrate`) changes the χ² only through the interpolation between speed nodes (a
//!   per-component rescaling by a known constant, whose noise rescales the same way,
//!   leaves χ² as it was): the median error moved from 1.99 to 1.76 mm. The raw orders
//!   carry little in acceleration at 20 dB: the record's variance is the excitation's
//!   line and the defect's own ringing, and the first orders lie 20–40 dB under the
//!   noise that variance sets. With 8 orders they detect under half the defects.
//! - **The squared-envelope orders** carry the length (every defect deeper than the
//!   saturation depth reads 50–200× above its floor in the library's 30 dB entries), but
//!   change fast with it: order
//!   `k` turns through `π k f τ`, about 0.24·k rad per mm, so 1 mm nodes under-sample
//!   them (15 % `no_match`, coverage 63 %) and 0.5 mm nodes with 8 orders interpolate
//!   (coverage 93–96 %). Both blocks together are no worse than the envelope alone and
//!   detect a little more: the shipped accelerometer library holds both, on 0.5 mm length
//!   nodes and 2 rad/s speed nodes.
//! - The entry–exit delay from the envelope's autocorrelation or cepstrum was not built:
//!   it is the same information as the phases of these lines (the autocorrelation of
//!   the periodic squared envelope is `Σ |E_k|² cos(2πkfτ')`), and a scalar delay would
//!   need its own noise model in the χ².
//!
//! # Both blocks on one reference (issue 11, third pass)
//! The squared envelope cannot tell a defect of length `L` from one of about
//! `13.25 mm − L` (measured; 13.25 mm is the ball spacing in defect length): a burst
//! pair `τ` apart and one `T − τ` apart differ only in which burst comes first, and
//! entry and exit ring the mode nearly alike (burst heights 0.95 and 1.0 in the
//! noise-free records of a 5 mm rectangle at 14 rad/s). Referred to the fundamental,
//! the mirror's lines are nearly the complex conjugates of the truth's (`L` = 3.5 and
//! 9.75 mm at 16 rad/s: `Y_2` = −0.0078 − 0.0054i against −0.0071 + 0.0050i), which a
//! rotation `e^{ikδ}` of 0.1–0.15 rad nearly reaches. So wherever the phase reference
//! is loose (between operating nodes, where it jitters: `diagnose::matcher`'s `align`)
//! the match chose the mirror: in development seed 9150 (150 cases), 20 of the 30
//! largest length errors had `L + L̂` = 13.1–13.4 mm. What tells them apart is the
//! sign of the defect's displacement pulse: the mirror is the truth's train with its
//! sign flipped. The raw orders carry it, but each block was referred to its own
//! fundamental, and the raw one lies under the noise in acceleration, so the raw
//! block's fitted rotation absorbed the sign (a rotation by π is `(−1)^k`). Now the
//! raw fundamental referred to the squared envelope's, `X_1 e^{−iφ_1,ses}`, is a
//! feature (`ord_bpfo_k1_sesref_re`, `_im`, wherever both blocks are configured); the
//! matcher refers the raw lines to the envelope's reference with it (exactly: the raw
//! fundamental's phase, however noisy, is the one the raw lines were referred to) and
//! fits one rotation for both blocks. Integrated, the raw orders 4–8 of a deep
//! rectangle stand 2–2.6 σ above a 20 dB record's noise, so the sign is worth about 20
//! in `χ²` against the mirror. Measured (`feeddiag eval`, development seed 9151, 400
//! defects + 50 healthy, between nodes): length error p90 3.79 → 0.83 mm, rectangles
//! 3.27 → 0.08 mm (with the alignment of the envelope's references in both).
//!
//! # Detection band (issue 11, fourth pass)
//! `[features] ses_detect_band_hz` (the shipped accelerometer library: 300–1000 Hz,
//! the first mode, ≈ 450 Hz) measures the same orders' magnitudes in a second squared
//! envelope (`sesd_bpfo_k{k}_amp`, `sesd_bpfo_noise`), used for detection only
//! (`diagnose::matcher`'s `orders/band.rs`). Measured first (`cargo run --release
//! --example detection_information`, seed 9171's four defects ≥ 5 µm that the
//! library missed, all triangles 6–14 µm deep, 7.6–9.8 mm long, three at 12–13 rad/s):
//! the ideal observer's deflection against the healthy record at 20 dB is `d²` =
//! 7 300–33 000, 93–98 % of it in 300–1000 Hz, in lines at whole orders 35–46 of BPFO
//! (the first mode rung once per ball pass), 90–500 in 0–300 Hz and 90–150 in 1–3
//! kHz. The matcher's test saw a non-centrality λ of 17–51 (all blocks; 5–8 from the
//! 1–3 kHz envelope, 14–45 from the 8 raw orders), against the 30 above the degrees
//! of freedom that its threshold asks: so the record holds the defect plainly, and the
//! length block's band (the second mode, which a gentle ramp hardly rings) lost it.
//! In the 300–1000 Hz squared envelope the same records read `T = Σ|E_k|²/σ²` (8
//! orders) 250–3 700, healthy records at the same operating points 4–50 (noise alone:
//! χ²₁₆). The band is not used for the length: a single band wide enough for both
//! modes sized worse (the "Choice" table's 350–3000 Hz row).
//!
//! # What it cannot tell
//! - **Weak defects**: a defect shallower than the saturation depth (≈ 2.4 µm), or a
//!   triangle or half-sine whose ramps ease the ball in and out, rings the structure
//!   weakly; its lines then sit a few times above the floor, the fundamental's phase
//!   (the reference of the others) is noisy, and the length interval spans most of the
//!   grid (honestly: the truth is inside it), with an estimate anywhere in it. These
//!   make the p90 of the length error (README, "Accelerometer records"). Those the
//!   order lines do not tell from healthy at all are detected by the detection band,
//!   with a warning that their length and shape are not determined.
//! - **Shape**, beyond rectangle against ramped shapes: as in displacement, a defect
//!   deeper than the saturation depth unloads the ball whatever its profile.
//! - **Depth** above the saturation depth: bounded from below only (`saturated`).
//! - **A slipping bearing or an unknown speed**: the lines are taken at the computed
//!   orders; the speed must be right to about 0.2 %, as for displacement.
//! - **Another structure**: the band is the model machine's second mode (≈ 2 kHz); a
//!   machine whose resonances lie elsewhere needs a library built with its band.

use super::orders::{OrderLine, OrderPlan};
use crate::signal::window::WindowKind;
use crate::signal::{AmplitudeSpectrumPlan, Band, EnvelopePlan, SignalError};

/// Plan for the squared-envelope order lines of windows of one length and rate.
#[derive(Debug)]
pub struct EnvelopeOrderPlan {
    band: Band,
    sample_rate_hz: f64,
    envelope: EnvelopePlan,
    orders: OrderPlan,
    spectrum: AmplitudeSpectrumPlan,
    squared: Vec<f64>,
    scratch: Vec<f64>,
}

impl EnvelopeOrderPlan {
    /// Plan for windows of `n` samples at `sample_rate_hz`, demodulated in `band`.
    ///
    /// # Errors
    /// [`SignalError`] for a bad length, rate, or a band outside `0..fs/2`.
    pub fn new(n: usize, sample_rate_hz: f64, band: Band) -> Result<Self, SignalError> {
        band.bins(n, sample_rate_hz)?;
        Ok(EnvelopeOrderPlan {
            band,
            sample_rate_hz,
            envelope: EnvelopePlan::new(n, sample_rate_hz)?,
            orders: OrderPlan::new(n, sample_rate_hz)?,
            spectrum: AmplitudeSpectrumPlan::new(n, sample_rate_hz, WindowKind::Hann)?,
            squared: Vec::with_capacity(n),
            scratch: Vec::with_capacity(n / 2 + 1),
        })
    }

    /// The demodulation band.
    pub fn band(&self) -> Band {
        self.band
    }

    /// The lines of orders `1..=orders` of `base_hz` in the squared envelope of window
    /// `x`, into `out`; returns the noise standard deviation of one component.
    ///
    /// # Errors
    /// [`SignalError::LengthMismatch`] for another length than planned.
    pub fn lines(
        &mut self,
        x: &[f64],
        base_hz: f64,
        orders: u32,
        out: &mut Vec<OrderLine>,
    ) -> Result<f64, SignalError> {
        let e =
            self.envelope
                .envelope(x, self.band, crate::signal::envelope::EnvelopeKind::Squared)?;
        self.squared.clear();
        self.squared.extend_from_slice(e);
        let fs = self.sample_rate_hz;
        self.orders.lines(&self.squared, fs, base_hz, orders, out);
        // The noise floor: the envelope's spectrum (mean removed) between 1 Hz and just
        // past the last order, away from the orders.
        let mean = self.squared.iter().sum::<f64>() / self.squared.len() as f64;
        self.squared.iter_mut().for_each(|v| *v -= mean);
        let a = self.spectrum.process(&self.squared)?;
        let df = fs / self.squared.len() as f64;
        let top = ((f64::from(orders) + 0.5) * base_hz)
            .min(0.5 * self.band.width_hz())
            .min(0.5 * fs);
        let (first, last) = ((1.0 / df).ceil().max(1.0) as usize, (top / df) as usize);
        self.scratch.clear();
        for (k, v) in a.iter().enumerate().take(last + 1).skip(first) {
            let f = k as f64 * df;
            let order = (f / base_hz).round();
            if order >= 1.0 && (f - order * base_hz).abs() <= 2.0 * df {
                continue;
            }
            self.scratch.push(v * v);
        }
        if self.scratch.len() < 8 || !base_hz.is_finite() || base_hz <= 0.0 {
            return Ok(f64::NAN);
        }
        let mid = self.scratch.len() / 2;
        let (_, median, _) = self.scratch.select_nth_unstable_by(mid, f64::total_cmp);
        Ok((*median / (2.0 * std::f64::consts::LN_2)).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A carrier in the band, amplitude-modulated by two bursts per period `τ` apart:
    /// the squared envelope's lines follow `1 + e^{−2πikfτ}` across the orders.
    #[test]
    fn two_bursts_give_the_delay_across_orders() {
        let (fs, n, f0, fc) = (10_000.0, 10_000, 13.7, 2_000.0);
        let tau = 0.012;
        let period = 1.0 / f0;
        // A Gaussian burst of 2 ms at t ≡ 0 and t ≡ τ (mod the period).
        let burst = |t: f64| (-(t / 0.002).powi(2)).exp();
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                let p = t.rem_euclid(period);
                let env = (-1..=1)
                    .map(|m| {
                        let q = p + f64::from(m) * period;
                        burst(q - 0.02) + burst(q - 0.02 - tau)
                    })
                    .sum::<f64>();
                env.sqrt() * (2.0 * PI * fc * t).cos()
            })
            .collect();
        let mut plan = EnvelopeOrderPlan::new(n, fs, Band::new(1_000.0, 3_000.0)).unwrap();
        let mut out = Vec::new();
        let noise = plan.lines(&x, f0, 10, &mut out).unwrap();
        // The squared envelope is the sum of the two burst trains: E_k ∝ G(kf)·|1 + e^{−2πikfτ}|.
        let g = |f: f64| (-(PI * f * 0.002).powi(2)).exp();
        let want = |k: usize| {
            let w = 2.0 * PI * k as f64 * f0 * tau;
            g(k as f64 * f0) * (2.0 + 2.0 * w.cos()).sqrt()
        };
        for k in [1usize, 2, 3, 5] {
            let ratio = out[k - 1].amplitude / out[0].amplitude;
            let r_want = want(k) / want(1);
            assert!(
                (ratio - r_want).abs() < 0.02,
                "order {k}: {ratio} vs {r_want}"
            );
        }
        // No noise: the floor (the lines' Hann leakage) is far below the lines.
        assert!(
            noise < 1e-2 * out[0].amplitude,
            "{noise} vs {}",
            out[0].amplitude
        );
    }

    /// Band noise alone: the floor estimate matches the spread of the components.
    #[test]
    fn floor_of_band_noise() {
        let (fs, n) = (10_000.0, 10_000);
        let mut plan = EnvelopeOrderPlan::new(n, fs, Band::new(1_000.0, 3_000.0)).unwrap();
        let mut g = crate::noise::Gaussian::new(11);
        let (mut est, mut re) = (Vec::new(), Vec::new());
        let mut out = Vec::new();
        for _ in 0..60 {
            let x: Vec<f64> = (0..n).map(|_| g.sample()).collect();
            est.push(plan.lines(&x, 17.3, 8, &mut out).unwrap());
            re.extend(out.iter().skip(1).map(|l| l.in_phase));
        }
        let floor = est.iter().sum::<f64>() / est.len() as f64;
        let spread = (re.iter().map(|v| v * v).sum::<f64>() / re.len() as f64).sqrt();
        assert!((floor / spread - 1.0).abs() < 0.15, "{floor} vs {spread}");
    }
}
