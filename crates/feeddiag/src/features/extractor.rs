//! The feature extractor: every feature of a window, planned once per stream.
//!
//! Pipeline for a window `x` of `n` samples at `fs` Hz:
//! 1. time features of `x` ([`TimeFeatures`]), in the record's units;
//! 2. optionally cepstral pre-whitening of `x` ([`crate::signal::PrewhitenPlan`]);
//! 3. the demodulation band: Antoni's fast kurtogram of the (whitened) signal, restricted
//!    to bands wide enough to carry the fault harmonics, or the full band, or a fixed one;
//! 4. the squared-envelope spectrum (SES) of that band ([`crate::signal::EnvelopePlan`]);
//! 5. for a known bearing and shaft speed, [`LineMetric`]s of the first `H` harmonics of
//!    BPFO, BPFI, BSF, 2×BSF and FTF within the slip tolerance, with shaft sidebands for
//!    BPFI;
//! 6. optionally, the raw spectrum's lines at the first `K` orders of BPFO
//!    ([`super::orders`]): amplitude, and in-phase and quadrature components referred to
//!    the fundamental's phase.
//!
//! Assumptions, stated: the window is uniformly sampled, finite, and at least
//! [`MIN_SPECTRAL_LEN`] samples; the shaft speed is constant over the window (within the
//! slip tolerance); the SES resolves lines `fs/n` apart, so the window should span many
//! periods of the slowest fault frequency of interest (a 1 s window at BPFO 14 Hz holds 14).
//! Any sample rate works: nothing is tied to 12 kHz or 48 kHz.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::bands::{line_metric, LineMetric};
use super::envelope_orders::EnvelopeOrderPlan;
use super::orders::{MeasureOptions, Measurement, OrderLine, OrderPlan};
use super::series::{FaultSeries, HarmonicMetric, SeriesMetrics};
use super::time::TimeFeatures;
use super::vector::{FeatureSchema, FeatureVector};
use super::FeatureError;
use crate::machine::geometry::{BearingGeometry, FaultFrequencies};
use crate::record::{Record, Units};
use crate::signal::envelope::EnvelopeKind;
use crate::signal::kurtogram::{Kurtogram, KurtogramPlan};
use crate::signal::{Band, EnvelopePlan, PrewhitenPlan};

/// Fewest samples a window may have for the spectral features.
pub const MIN_SPECTRAL_LEN: usize = 64;

/// How the demodulation band of the envelope analysis is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum BandChoice {
    /// The band of largest spectral kurtosis in the fast kurtogram (Antoni 2007),
    /// among bands at least `(H + 1) ×` the highest fault fundamental wide.
    #[default]
    Kurtogram,
    /// The whole band `0..fs/2` (the usual choice after pre-whitening).
    Full,
    /// A given band, Hz.
    Fixed {
        /// Lower edge, Hz.
        low_hz: f64,
        /// Upper edge, Hz.
        high_hz: f64,
    },
}

/// What to compute. `Default` is the configuration the diagnosis uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FeatureConfig {
    /// Bearing whose fault frequencies are measured; `None` gives time features and the
    /// band only. Default `None`.
    pub bearing: Option<BearingGeometry>,
    /// Shaft speed, Hz; overrides the record's `shaft_speed_hz`. Default `None`.
    pub shaft_speed_hz: Option<f64>,
    /// Harmonics of each fault frequency, 1 to 10. Default 3.
    pub harmonics: u32,
    /// Relative slip tolerance of the line search, 0 to 0.1. Default 0.02 (±2 %).
    pub slip_tolerance: f64,
    /// How to choose the demodulation band. Default [`BandChoice::Kurtogram`].
    pub band: BandChoice,
    /// Deepest whole kurtogram level, 0 to 10. Default 6.
    pub kurtogram_max_level: usize,
    /// Cepstral pre-whitening before the kurtogram and the envelope. Default `false`:
    /// whitening discards amplitudes (the envelope features become dimensionless) and,
    /// on a noise-free simulation, lifts round-off to unit level. The diagnosis turns it
    /// on for measured records ([`crate::diagnose::bearing`]).
    pub prewhiten: bool,
    /// Squared envelope (default) or envelope magnitude.
    pub envelope: EnvelopeKind,
    /// Orders of BPFO measured in the raw spectrum ([`super::orders`]), 0 to 20; needs a
    /// bearing. Default 0 (none).
    pub orders: u32,
    /// Orders of BPFO measured in the squared envelope of [`FeatureConfig::ses_band`]
    /// ([`super::envelope_orders`]: the accelerometer's signature), 0 to 20; needs a
    /// bearing and the band. Default 0 (none; not written, so that configurations
    /// without it keep their bytes).
    #[serde(skip_serializing_if = "is_zero")]
    pub ses_orders: u32,
    /// The fixed demodulation band of the squared-envelope orders, Hz. Default `None`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ses_band: Option<Band>,
    /// A second demodulation band, for detection: the magnitudes of the squared
    /// envelope's first [`FeatureConfig::ses_orders`] orders of BPFO in it
    /// (`sesd_bpfo_k{k}_amp`, `sesd_bpfo_noise`; [`super::envelope_orders`], "Detection
    /// band"). Default `None` (not written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ses_detect_band: Option<Band>,
    /// Measure the amplitude of the known excitation's line (`exc_line_amp`, the
    /// matcher's level reference: the defect hardly changes it). Default false (not
    /// written).
    #[serde(skip_serializing_if = "is_false")]
    pub excitation_line: bool,
    /// How the order lines are measured: at the kinematic BPFO (default, as a library's
    /// entries are), or with the fundamental searched, the excitation found, foreign
    /// lines masked and a local noise floor ([`super::orders::OrderPlan::measure`]).
    /// Not written when off, so a library's header is what it was.
    #[serde(skip_serializing_if = "OrderMeasureConfig::is_off")]
    pub order_measure: OrderMeasureConfig,
}

/// How the order lines of a record are measured ([`FeatureConfig::order_measure`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct OrderMeasureConfig {
    /// Relative half-width of the fundamental's search, 0 to 0.1 (0: none).
    pub search: f64,
    /// Find, subtract and mask strong lines that are not the defect's.
    pub foreign_lines: bool,
    /// Each order's noise from the local floor.
    pub local_noise: bool,
    /// When the record states no excitation: look for it among the strong lines in
    /// this band, Hz.
    pub find_excitation: Option<[f64; 2]>,
}

impl OrderMeasureConfig {
    /// Whether everything is off (the lines at the kinematic BPFO).
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

fn is_false(v: &bool) -> bool {
    !*v
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            bearing: None,
            shaft_speed_hz: None,
            harmonics: 3,
            slip_tolerance: 0.02,
            band: BandChoice::Kurtogram,
            kurtogram_max_level: 6,
            prewhiten: false,
            envelope: EnvelopeKind::Squared,
            orders: 0,
            ses_orders: 0,
            ses_band: None,
            ses_detect_band: None,
            excitation_line: false,
            order_measure: OrderMeasureConfig::default(),
        }
    }
}

impl FeatureConfig {
    fn validate(&self, sample_rate_hz: f64) -> Result<(), FeatureError> {
        let bad = |what, got: f64, expected| {
            Err(FeatureError::BadConfig {
                what,
                got,
                expected,
            })
        };
        if !(1..=10).contains(&self.harmonics) {
            return bad("harmonics", f64::from(self.harmonics), "1 to 10");
        }
        if self.orders > 20 {
            return bad("orders", f64::from(self.orders), "0 to 20");
        }
        if self.ses_orders > 20 {
            return bad("ses_orders", f64::from(self.ses_orders), "0 to 20");
        }
        if self.ses_orders > 0 {
            match self.ses_band {
                None => {
                    return bad(
                        "ses_band",
                        f64::NAN,
                        "a band [low_hz, high_hz] for the squared-envelope orders",
                    )
                }
                Some(b) => {
                    if !(b.low_hz >= 0.0
                        && b.high_hz > b.low_hz
                        && b.high_hz <= 0.5 * sample_rate_hz)
                    {
                        return bad("ses_band high_hz", b.high_hz, "0 <= low < high <= fs/2");
                    }
                }
            }
        }
        if let Some(b) = self.ses_detect_band {
            if self.ses_orders == 0 {
                return bad(
                    "ses_detect_band",
                    b.low_hz,
                    "ses_orders > 0 (the detection band measures the same orders)",
                );
            }
            if !(b.low_hz >= 0.0 && b.high_hz > b.low_hz && b.high_hz <= 0.5 * sample_rate_hz) {
                return bad(
                    "ses_detect_band high_hz",
                    b.high_hz,
                    "0 <= low < high <= fs/2",
                );
            }
        }
        if !(0.0..=0.1).contains(&self.order_measure.search) {
            return bad(
                "order_measure.search",
                self.order_measure.search,
                "0 to 0.1",
            );
        }
        if !(0.0..=0.1).contains(&self.slip_tolerance) {
            return bad("slip_tolerance", self.slip_tolerance, "0 to 0.1");
        }
        if self.kurtogram_max_level > 10 {
            return bad(
                "kurtogram_max_level",
                self.kurtogram_max_level as f64,
                "0 to 10",
            );
        }
        if let Some(s) = self.shaft_speed_hz {
            if !(s.is_finite() && s > 0.0) {
                return bad("shaft_speed_hz", s, "a finite speed > 0 Hz");
            }
        }
        if let Some(g) = &self.bearing {
            let r = g.ratio();
            if g.rolling_elements == 0 || !(r.is_finite() && r > 0.0 && r < 1.0) {
                return bad(
                    "bearing d·cosα/D",
                    r,
                    "0 < ratio < 1 and at least one element",
                );
            }
        }
        if let BandChoice::Fixed { low_hz, high_hz } = self.band {
            if !(low_hz >= 0.0 && high_hz > low_hz && high_hz <= 0.5 * sample_rate_hz) {
                return bad("band high_hz", high_hz, "0 <= low < high <= fs/2");
            }
        }
        Ok(())
    }
}

/// Everything one window gave, kept for diagnosis and plots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    /// Time features of the raw window.
    pub time: TimeFeatures,
    /// Shaft speed used, Hz.
    pub shaft_speed_hz: Option<f64>,
    /// Fault frequencies at that speed, Hz.
    pub fault_frequencies: Option<FaultFrequencies>,
    /// Whether the envelope was taken of the pre-whitened signal.
    pub prewhitened: bool,
    /// The demodulation band, Hz.
    pub band: Band,
    /// How it was chosen: `kurtogram`, `full` or `fixed`.
    pub band_source: &'static str,
    /// The kurtogram, when it chose the band.
    pub kurtogram: Option<Kurtogram>,
    /// Bin spacing of the envelope spectrum, Hz.
    pub envelope_resolution_hz: f64,
    /// The (squared) envelope spectrum, bins `0..=n/2`.
    #[serde(skip)]
    pub envelope_spectrum: Vec<f64>,
    /// Metrics of each fault series (empty without a bearing).
    pub series: Vec<SeriesMetrics>,
    /// Raw-spectrum lines at the orders of BPFO (empty unless configured).
    pub orders: Vec<OrderLine>,
    /// Noise standard deviation of one component of those lines (`NaN` unless
    /// configured).
    pub order_noise: f64,
    /// Squared-envelope lines at the orders of BPFO (empty unless configured).
    #[serde(skip)]
    pub ses_orders: Vec<OrderLine>,
    /// Noise standard deviation of one component of those lines (`NaN` unless
    /// configured).
    #[serde(skip)]
    pub ses_noise: f64,
    /// Squared-envelope lines in the detection band (empty unless configured).
    #[serde(skip)]
    pub ses_detect_orders: Vec<OrderLine>,
    /// Noise standard deviation of one component of those lines.
    #[serde(skip)]
    pub ses_detect_noise: f64,
    /// Amplitude of the known excitation's line (`NaN` unless configured and known).
    #[serde(skip)]
    pub excitation_line: f64,
    /// The fundamental, excitation, foreign lines and per-order noise of those lines,
    /// when [`FeatureConfig::order_measure`] is on.
    pub order_measurement: Option<Measurement>,
}

/// All features of windows of one length and rate; built once per stream.
///
/// Owns every FFT plan, window table and scratch buffer; after the first window,
/// [`FeatureExtractor::analyse`] and [`FeatureExtractor::fill`] allocate nothing
/// ([`FeatureExtractor::extract`] allocates the vector it returns). `Send`, so a stream
/// can own one per thread.
pub struct FeatureExtractor {
    config: FeatureConfig,
    n: usize,
    sample_rate_hz: f64,
    schema: Arc<FeatureSchema>,
    prewhiten: Option<PrewhitenPlan>,
    kurtogram: Option<KurtogramPlan>,
    envelope: EnvelopePlan,
    orders: Option<OrderPlan>,
    order_scratch: Vec<f64>,
    ses: Option<EnvelopeOrderPlan>,
    /// Plan of the squared-envelope orders in the detection band, if configured.
    ses_detect: Option<EnvelopeOrderPlan>,
    /// The plan of the excitation line when there is no order plan to share.
    line_plan: Option<OrderPlan>,
    line_scratch: Vec<OrderLine>,
    scratch: Vec<f64>,
    analysis: Analysis,
}

impl std::fmt::Debug for FeatureExtractor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FeatureExtractor")
            .field("n", &self.n)
            .field("sample_rate_hz", &self.sample_rate_hz)
            .field("features", &self.schema.len())
            .finish()
    }
}

impl FeatureExtractor {
    /// Plan for windows of `len` samples at `sample_rate_hz` whose samples are in `units`.
    ///
    /// # Errors
    /// [`FeatureError::TooShort`] below [`MIN_SPECTRAL_LEN`] samples,
    /// [`FeatureError::BadConfig`] for a setting out of range, and signal-layer errors for
    /// a bad rate.
    pub fn new(
        config: FeatureConfig,
        sample_rate_hz: f64,
        len: usize,
        units: &Units,
    ) -> Result<Self, FeatureError> {
        crate::signal::error_check_rate(sample_rate_hz)?;
        if len < MIN_SPECTRAL_LEN {
            return Err(FeatureError::TooShort {
                min: MIN_SPECTRAL_LEN,
                got: len,
            });
        }
        config.validate(sample_rate_hz)?;
        let prewhiten = if config.prewhiten {
            Some(PrewhitenPlan::new(len)?)
        } else {
            None
        };
        let kurtogram = match config.band {
            BandChoice::Kurtogram => Some(KurtogramPlan::new(
                len,
                sample_rate_hz,
                config.kurtogram_max_level,
            )?),
            _ => None,
        };
        let envelope = EnvelopePlan::new(len, sample_rate_hz)?;
        let schema = Arc::new(build_schema(&config, units));
        let series = if config.bearing.is_some() {
            FaultSeries::ALL
                .iter()
                .map(|&s| SeriesMetrics {
                    series: s,
                    base_hz: f64::NAN,
                    harmonics: vec![None; config.harmonics as usize],
                })
                .collect()
        } else {
            Vec::new()
        };
        let analysis = Analysis {
            time: TimeFeatures::compute(&[0.0]).map_err(|_| FeatureError::Empty)?,
            shaft_speed_hz: None,
            fault_frequencies: None,
            prewhitened: config.prewhiten,
            band: Band::new(0.0, 0.5 * sample_rate_hz),
            band_source: "full",
            kurtogram: None,
            envelope_resolution_hz: envelope.resolution_hz(),
            envelope_spectrum: vec![0.0; len / 2 + 1],
            series,
            orders: Vec::with_capacity(config.orders as usize),
            order_noise: f64::NAN,
            ses_orders: Vec::with_capacity(config.ses_orders as usize),
            ses_noise: f64::NAN,
            ses_detect_orders: Vec::with_capacity(config.ses_orders as usize),
            ses_detect_noise: f64::NAN,
            excitation_line: f64::NAN,
            order_measurement: None,
        };
        let orders = if config.bearing.is_some() && config.orders > 0 {
            Some(OrderPlan::new(len, sample_rate_hz)?)
        } else {
            None
        };
        let ses = match (
            config.bearing.is_some() && config.ses_orders > 0,
            config.ses_band,
        ) {
            (true, Some(b)) => Some(EnvelopeOrderPlan::new(len, sample_rate_hz, b)?),
            _ => None,
        };
        let ses_detect = match (
            config.bearing.is_some() && config.ses_orders > 0,
            config.ses_detect_band,
        ) {
            (true, Some(b)) => Some(EnvelopeOrderPlan::new(len, sample_rate_hz, b)?),
            _ => None,
        };
        let line_plan = if config.excitation_line && config.orders == 0 {
            Some(OrderPlan::new(len, sample_rate_hz)?)
        } else {
            None
        };
        Ok(FeatureExtractor {
            ses,
            ses_detect,
            line_plan,
            line_scratch: Vec::with_capacity(1),
            orders,
            order_scratch: Vec::new(),
            n: len,
            sample_rate_hz,
            schema,
            prewhiten,
            kurtogram,
            envelope,
            scratch: Vec::with_capacity(len / 2 + 1),
            analysis,
            config,
        })
    }

    /// Plan for windows as long as `record`, at its rate and in its units.
    ///
    /// # Errors
    /// As [`FeatureExtractor::new`].
    pub fn for_record(config: FeatureConfig, record: &Record) -> Result<Self, FeatureError> {
        Self::new(
            config,
            record.meta.sample_rate_hz,
            record.len(),
            &record.meta.units,
        )
    }

    /// The configuration.
    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// Names and units of the features, shared by every vector this extractor fills.
    pub fn schema(&self) -> &Arc<FeatureSchema> {
        &self.schema
    }

    /// Window length, samples.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Analyse a record of the planned length and rate. The shaft speed is the config's
    /// if set, else the record's.
    ///
    /// # Errors
    /// [`FeatureError::PlanMismatch`] for another length or rate; as
    /// [`FeatureExtractor::analyse_samples`].
    pub fn analyse(&mut self, record: &Record) -> Result<&Analysis, FeatureError> {
        let rate = record.meta.sample_rate_hz;
        if (rate - self.sample_rate_hz).abs() > 1e-9 * self.sample_rate_hz {
            return Err(FeatureError::PlanMismatch {
                what: "sample rate (Hz)",
                expected: self.sample_rate_hz,
                got: rate,
            });
        }
        self.analyse_samples_excited(
            &record.samples,
            record.meta.shaft_speed_hz,
            record.meta.excitation.as_ref().map(|e| e.frequency_hz),
        )
    }

    /// Analyse one window of samples; `shaft_speed_hz` is used unless the config sets one.
    ///
    /// # Errors
    /// [`FeatureError::PlanMismatch`] for another length, [`FeatureError::NonFinite`] for
    /// a NaN or infinite sample, [`FeatureError::MissingShaftSpeed`] when a bearing is
    /// configured but no speed is known, [`FeatureError::BadConfig`] for a speed that is
    /// not finite and positive.
    pub fn analyse_samples(
        &mut self,
        x: &[f64],
        shaft_speed_hz: Option<f64>,
    ) -> Result<&Analysis, FeatureError> {
        self.analyse_samples_excited(x, shaft_speed_hz, None)
    }

    /// As [`FeatureExtractor::analyse_samples`], with the frequency of a known harmonic
    /// excitation, whose first three harmonics are removed before the order lines are
    /// measured ([`super::orders`]).
    ///
    /// # Errors
    /// As [`FeatureExtractor::analyse_samples`].
    pub fn analyse_samples_excited(
        &mut self,
        x: &[f64],
        shaft_speed_hz: Option<f64>,
        excitation_hz: Option<f64>,
    ) -> Result<&Analysis, FeatureError> {
        if x.len() != self.n {
            return Err(FeatureError::PlanMismatch {
                what: "window length (samples)",
                expected: self.n as f64,
                got: x.len() as f64,
            });
        }
        let a = &mut self.analysis;
        a.time = TimeFeatures::compute(x)?;
        let speed = self.config.shaft_speed_hz.or(shaft_speed_hz);
        let faults = match (&self.config.bearing, speed) {
            (Some(_), None) => return Err(FeatureError::MissingShaftSpeed),
            (Some(g), Some(s)) => {
                if !(s.is_finite() && s > 0.0) {
                    return Err(FeatureError::BadConfig {
                        what: "shaft speed (Hz)",
                        got: s,
                        expected: "a finite speed > 0",
                    });
                }
                Some(g.fault_frequencies(s))
            }
            (None, _) => None,
        };
        a.shaft_speed_hz = speed;
        a.fault_frequencies = faults;

        // The order lines are of the raw window: whitening would flatten the pulse's
        // spectrum they measure.
        match (&mut self.orders, faults) {
            (Some(p), Some(f)) if !self.config.order_measure.is_off() => {
                let m = &self.config.order_measure;
                let opts = MeasureOptions {
                    search: m.search,
                    excitation_hz,
                    find_excitation: m.find_excitation.map(|[a, b]| (a, b)),
                    foreign_lines: m.foreign_lines,
                    local_noise: m.local_noise,
                    shaft_hz: Some(f.shaft_hz),
                };
                let meas = p.measure(
                    x,
                    self.sample_rate_hz,
                    f.bpfo_hz,
                    self.config.orders,
                    &opts,
                    &mut self.order_scratch,
                    &mut a.orders,
                )?;
                a.order_noise = meas.global_noise;
                a.order_measurement = Some(meas);
            }
            (Some(p), Some(f)) => {
                a.order_measurement = None;
                let interferers: Vec<f64> = excitation_hz
                    .map(|e| (1..=3).map(|m| f64::from(m) * e).collect())
                    .unwrap_or_default();
                p.lines_without(
                    x,
                    self.sample_rate_hz,
                    f.bpfo_hz,
                    self.config.orders,
                    &interferers,
                    &mut self.order_scratch,
                    &mut a.orders,
                );
                a.order_noise = p.component_noise(x)?;
            }
            _ => {
                a.orders.clear();
                a.order_noise = f64::NAN;
                a.order_measurement = None;
            }
        }
        // The squared-envelope orders, of the raw window in the configured band.
        match (&mut self.ses, faults) {
            (Some(p), Some(f)) => {
                a.ses_noise = p.lines(x, f.bpfo_hz, self.config.ses_orders, &mut a.ses_orders)?;
            }
            _ => {
                a.ses_orders.clear();
                a.ses_noise = f64::NAN;
            }
        }
        match (&mut self.ses_detect, faults) {
            (Some(p), Some(f)) => {
                a.ses_detect_noise = p.lines(
                    x,
                    f.bpfo_hz,
                    self.config.ses_orders,
                    &mut a.ses_detect_orders,
                )?;
            }
            _ => {
                a.ses_detect_orders.clear();
                a.ses_detect_noise = f64::NAN;
            }
        }
        // The excitation's own line: the level reference of the matcher.
        a.excitation_line = match (self.config.excitation_line, excitation_hz) {
            (true, Some(e)) => match self.orders.as_ref().or(self.line_plan.as_ref()) {
                Some(p) => {
                    p.lines(x, self.sample_rate_hz, e, 1, &mut self.line_scratch);
                    self.line_scratch.first().map_or(f64::NAN, |l| l.amplitude)
                }
                None => f64::NAN,
            },
            _ => f64::NAN,
        };
        let signal: &[f64] = match &mut self.prewhiten {
            Some(p) => p.process(x)?,
            None => x,
        };
        let h = f64::from(self.config.harmonics);
        let min_bw = faults.map_or(0.0, |f| {
            let top = f.bpfo_hz.max(f.bpfi_hz + f.shaft_hz).max(2.0 * f.bsf_hz);
            (h + 1.0) * top
        });
        let nyquist = 0.5 * self.sample_rate_hz;
        let (band, source) = match (self.config.band, &mut self.kurtogram) {
            (BandChoice::Kurtogram, Some(k)) => {
                let kg = k.process_limited(signal, min_bw)?;
                match &mut a.kurtogram {
                    Some(old) => old.copy_from(kg),
                    None => a.kurtogram = Some(kg.clone()),
                }
                (kg.best_band, "kurtogram")
            }
            (BandChoice::Fixed { low_hz, high_hz }, _) => (Band::new(low_hz, high_hz), "fixed"),
            _ => (Band::new(0.0, nyquist), "full"),
        };
        a.band = band;
        a.band_source = source;
        let ses = self.envelope.spectrum(signal, band, self.config.envelope)?;
        a.envelope_spectrum.copy_from_slice(ses);
        let df = a.envelope_resolution_hz;
        let tol = self.config.slip_tolerance;
        if let Some(f) = faults {
            for sm in &mut a.series {
                sm.base_hz = sm.series.base_hz(&f);
                for (i, slot) in sm.harmonics.iter_mut().enumerate() {
                    let order = i as u32 + 1;
                    let target = f64::from(order) * sm.base_hz;
                    *slot = line_metric(ses, df, target, tol, &mut self.scratch).map(|line| {
                        let sideband_db = sm
                            .series
                            .has_shaft_sidebands()
                            .then(|| sideband(ses, df, &line, f.shaft_hz, tol, &mut self.scratch));
                        HarmonicMetric {
                            order,
                            line,
                            sideband_db: sideband_db.flatten(),
                        }
                    });
                }
            }
        }
        Ok(&self.analysis)
    }

    /// The last analysis.
    pub fn last_analysis(&self) -> &Analysis {
        &self.analysis
    }

    /// Write the features of the last analysis into `out` (which must have been made
    /// from this extractor's schema; otherwise it is replaced by one that has).
    pub fn fill(&self, out: &mut FeatureVector) {
        if !Arc::ptr_eq(out.schema(), &self.schema) {
            *out = FeatureVector::new(Arc::clone(&self.schema));
        }
        let a = &self.analysis;
        let v = out.values_mut();
        let mut i = 0;
        let mut push = |x: f64| {
            v[i] = x;
            i += 1;
        };
        a.time.values().iter().for_each(|&x| push(x));
        push(a.band.low_hz);
        push(a.band.high_hz);
        let (sk, level) = a
            .kurtogram
            .as_ref()
            .filter(|_| a.band_source == "kurtogram")
            .map_or((f64::NAN, f64::NAN), |k| (k.best_sk, k.best_level));
        push(sk);
        push(level);
        if self.config.bearing.is_some() {
            let f = a.fault_frequencies;
            push(f.map_or(f64::NAN, |f| f.shaft_hz));
            for s in FaultSeries::ALL {
                push(f.map_or(f64::NAN, |f| s.base_hz(&f)));
            }
            for sm in &a.series {
                for hm in &sm.harmonics {
                    let l = hm.as_ref().map(|h| h.line);
                    push(l.map_or(f64::NAN, |l| l.peak_hz));
                    push(l.map_or(f64::NAN, |l| l.peak_amplitude));
                    push(l.map_or(f64::NAN, |l| l.band_energy));
                    push(l.map_or(f64::NAN, |l| l.db_above_floor));
                    if sm.series.has_shaft_sidebands() {
                        push(hm.and_then(|h| h.sideband_db).unwrap_or(f64::NAN));
                    }
                }
            }
            if self.config.orders > 0 {
                push(a.order_noise);
            }
            for k in 0..self.config.orders as usize {
                let l = a.orders.get(k);
                push(l.map_or(f64::NAN, |l| l.amplitude));
                if k > 0 {
                    push(l.map_or(f64::NAN, |l| l.in_phase));
                    push(l.map_or(f64::NAN, |l| l.quadrature));
                }
            }
            if self.config.ses_orders > 0 {
                push(a.ses_noise);
            }
            for k in 0..self.config.ses_orders as usize {
                let l = a.ses_orders.get(k);
                push(l.map_or(f64::NAN, |l| l.amplitude));
                if k > 0 {
                    push(l.map_or(f64::NAN, |l| l.in_phase));
                    push(l.map_or(f64::NAN, |l| l.quadrature));
                }
            }
            if self.config.orders > 0 && self.config.ses_orders > 0 {
                // The raw fundamental referred to the squared envelope's: the two blocks'
                // references tied together (features::envelope_orders, "Both blocks on
                // one reference").
                let (raw, ses) = (a.orders.first(), a.ses_orders.first());
                let (re, im) = match (raw, ses) {
                    (Some(r), Some(e)) => {
                        let (s, c) = (r.phase_rad - e.phase_rad).sin_cos();
                        (r.amplitude * c, r.amplitude * s)
                    }
                    _ => (f64::NAN, f64::NAN),
                };
                push(re);
                push(im);
            }
            if self.config.excitation_line {
                push(a.excitation_line);
            }
            if self.config.ses_detect_band.is_some() && self.config.ses_orders > 0 {
                push(a.ses_detect_noise);
                for k in 0..self.config.ses_orders as usize {
                    push(a.ses_detect_orders.get(k).map_or(f64::NAN, |l| l.amplitude));
                }
            }
        }
    }

    /// Analyse `record` and return its features.
    ///
    /// # Errors
    /// As [`FeatureExtractor::analyse`].
    pub fn extract(&mut self, record: &Record) -> Result<FeatureVector, FeatureError> {
        self.analyse(record)?;
        let mut out = FeatureVector::new(Arc::clone(&self.schema));
        self.fill(&mut out);
        Ok(out)
    }
}

fn sideband(
    ses: &[f64],
    df: f64,
    line: &LineMetric,
    shaft_hz: f64,
    tol: f64,
    scratch: &mut Vec<f64>,
) -> Option<f64> {
    // The sidebands ride on the line actually found; search them as tightly as the line.
    let width = tol * line.target_hz;
    [line.peak_hz - shaft_hz, line.peak_hz + shaft_hz]
        .into_iter()
        .filter(|&c| c > 0.0)
        .filter_map(|c| line_metric(ses, df, c, width / c, scratch))
        .map(|m| m.db_above_floor)
        .reduce(f64::max)
}

fn build_schema(config: &FeatureConfig, units: &Units) -> FeatureSchema {
    let unit = units.symbol().to_string();
    let mut names = Vec::new();
    let mut us = Vec::new();
    let mut add = |n: String, u: &str| {
        names.push(n);
        us.push(u.to_string());
    };
    for (name, dim) in TimeFeatures::NAMES.iter().zip(TimeFeatures::DIMENSIONAL) {
        add(name.to_string(), if dim { &unit } else { "1" });
    }
    add("band_low_hz".into(), "Hz");
    add("band_high_hz".into(), "Hz");
    add("band_sk".into(), "1");
    add("band_level".into(), "1");
    if config.bearing.is_some() {
        let env_unit = match (config.prewhiten, config.envelope) {
            (true, _) => "1".to_string(),
            (false, EnvelopeKind::Squared) => format!("{unit}^2"),
            (false, EnvelopeKind::Magnitude) => unit.clone(),
        };
        let energy_unit = if env_unit == "1" {
            "1".to_string()
        } else {
            format!("({env_unit})^2")
        };
        add("shaft_hz".into(), "Hz");
        for s in FaultSeries::ALL {
            add(format!("{}_hz", s.key()), "Hz");
        }
        for s in FaultSeries::ALL {
            for h in 1..=config.harmonics {
                let p = format!("env_{}_h{h}", s.key());
                add(format!("{p}_hz"), "Hz");
                add(format!("{p}_amp"), &env_unit);
                add(format!("{p}_energy"), &energy_unit);
                add(format!("{p}_db"), "dB");
                if s.has_shaft_sidebands() {
                    add(format!("{p}_sb_db"), "dB");
                }
            }
        }
        if config.orders > 0 {
            add("ord_bpfo_noise".into(), &unit);
        }
        for k in 1..=config.orders {
            add(format!("ord_bpfo_k{k}_amp"), &unit);
            if k > 1 {
                add(format!("ord_bpfo_k{k}_re"), &unit);
                add(format!("ord_bpfo_k{k}_im"), &unit);
            }
        }
        let sq = format!("{unit}^2");
        if config.ses_orders > 0 {
            add("ses_bpfo_noise".into(), &sq);
        }
        for k in 1..=config.ses_orders {
            add(format!("ses_bpfo_k{k}_amp"), &sq);
            if k > 1 {
                add(format!("ses_bpfo_k{k}_re"), &sq);
                add(format!("ses_bpfo_k{k}_im"), &sq);
            }
        }
        if config.orders > 0 && config.ses_orders > 0 {
            add("ord_bpfo_k1_sesref_re".into(), &unit);
            add("ord_bpfo_k1_sesref_im".into(), &unit);
        }
        if config.excitation_line {
            add("exc_line_amp".into(), &unit);
        }
        if config.ses_detect_band.is_some() && config.ses_orders > 0 {
            add("sesd_bpfo_noise".into(), &sq);
            for k in 1..=config.ses_orders {
                add(format!("sesd_bpfo_k{k}_amp"), &sq);
            }
        }
    }
    FeatureSchema { names, units: us }
}

const _: () = {
    const fn assert_send<T: Send>() {}
    assert_send::<FeatureExtractor>();
};

/// Features of a whole record in one call (plans an extractor for its length).
///
/// # Errors
/// As [`FeatureExtractor::new`] and [`FeatureExtractor::analyse`].
pub fn extract(record: &Record, config: &FeatureConfig) -> Result<FeatureVector, FeatureError> {
    FeatureExtractor::for_record(config.clone(), record)?.extract(record)
}
