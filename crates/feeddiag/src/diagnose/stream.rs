//! Streaming diagnosis: samples pushed in chunks of any size, one estimate per analysis
//! window, and a running estimate that tightens as windows accumulate.
//!
//! Offline diagnosis of a file is a stream that happens to end (`feeddiag diagnose FILE`
//! and `feeddiag stream < FILE` both go through [`StreamingDiagnoser`]), so the results
//! cannot depend on how the samples were chunked: window `k` covers samples
//! `[k·hop, k·hop + window)` by sample index alone, and is estimated the moment its last
//! sample arrives, whatever the chunk boundaries.
//!
//! # Windows
//! [`StreamConfig::default`]: 1 s windows with a 50 % hop (0.5 s). One second gives a
//! 1 Hz envelope-spectrum resolution, enough to separate the BPFO/BPFI/2×BSF series of the
//! catalogue bearings at shaft speeds above about 5 Hz, and holds tens of impacts of every
//! series; the 50 % hop uses every sample in two windows. A stream that ends before its
//! first window is complete is diagnosed whole, as one shorter window, at
//! [`StreamingDiagnoser::finish`] (so a 0.3 s file still gets a diagnosis); otherwise the
//! samples after the last complete window are not analysed (the summary counts them).
//!
//! # Gaps
//! A stream that loses samples upstream (a gap in its blocks' times) can restart its
//! windows at the first sample after the gap ([`StreamingDiagnoser::restart`]): the samples
//! of the window in progress are dropped, the running estimate goes on.
//!
//! # Memory
//! A ring buffer of one window, one window record, the estimator's plans (built once), and
//! per fault class a tally and the best window's estimate: nothing grows with the
//! stream's length.
//!
//! # Running estimate
//! Every window votes for its class with its confidence. The running verdict is the class
//! with the largest summed confidence (ties: the class first in name order); its
//! `confidence` is that class's share of the summed confidence times its windows' mean
//! confidence; `share_interval` is the 95 % Wilson interval of the fraction of windows
//! that class won, which narrows as 1/√n. See [`RunningEstimate`].
//!
//! # Running size estimate
//! An estimate may also give named scalar quantities of its window
//! ([`WindowEstimate::quantities`]: for the library matcher, `length_mm` and `depth_mm`
//! of a defect). Per class and quantity the diagnoser keeps Welford's running mean and
//! sum of squared deviations (three numbers, whatever the stream's length); the running
//! estimate reports, over the windows of the leading class that gave the quantity, their
//! mean and the 95 % interval of that mean, `mean ± 1.96·sd/√n`, which narrows as 1/√n
//! ([`QuantityTally`]). It is the interval of the mean of the window estimates: it says
//! how well the windows agree, not how far the estimator's own per-window interval
//! reaches (that stays in each window's estimate).
//!
//! # Validity
//! Before an estimator sees a window, [`super::validity::check_signal`] looks at its
//! samples: a dead sensor (a constant, a few stuck values) or a clipped one makes the
//! window a `no_signal` window for the estimators that say what that is
//! ([`WindowEstimator::no_signal`]: the bearing diagnosis and the library matcher): its
//! report's `validity` says why, its class in the running estimate is `no_signal`, with
//! confidence 1, and the estimator does not analyse it.
//! When the diagnoser is planned, [`WindowEstimator::check_plan`] is asked whether the
//! windows can resolve what the estimator looks for (the bearing diagnosis: fault
//! frequencies below Nyquist and at least [`super::validity::MIN_PERIODS`] periods in a
//! window); if not, the diagnoser is not built ([`StreamError::Unresolvable`]).
//!
//! # Plugging in an estimator
//! [`WindowEstimator`] is the per-window step: [`BearingEstimator`] (the library-free
//! envelope diagnosis of [`super::bearing`]) is the first; a signature-library matcher
//! implements the same trait, with an estimate type that implements [`WindowEstimate`].

use serde::Serialize;

use super::bearing::{BearingDiagnoser, Diagnosis, DiagnosisConfig};
use super::validity::{check_signal, PlanCheck, SignalIssue};
use crate::features::{Analysis, FeatureError};
use crate::record::{Record, RecordMeta};

/// What a per-window estimate must tell the running estimate.
pub trait WindowEstimate: Clone + Serialize {
    /// The class the window votes for (`healthy`, `outer_race`, ...; for a library
    /// matcher, e.g. a shape). A short, stable name.
    fn class(&self) -> &str;
    /// Confidence in that class, 0–1.
    fn confidence(&self) -> f64;
    /// Named scalar estimates of the window (`length_mm`, `depth_mm`, ...), averaged over
    /// the windows of the running verdict's class ([`RunningEstimate::quantities`]). A
    /// name must stand for the same quantity, in the same unit, in every window; a
    /// non-finite value is skipped. Default: none.
    fn quantities(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// The per-window step of a [`StreamingDiagnoser`]: planned for windows of one length and
/// rate, called once per completed window.
pub trait WindowEstimator {
    /// The estimate of one window.
    type Estimate: WindowEstimate;
    /// Why a window could not be estimated.
    type Error: std::error::Error + Send + Sync + 'static;

    /// Estimate one window. `window.samples` has the planned length;
    /// `window.meta` is the stream's metadata with `start_time_s` of the window's first
    /// sample.
    ///
    /// # Errors
    /// The estimator's own (wrong length, non-finite sample, unknown speed, ...).
    fn estimate(&mut self, window: &Record) -> Result<Self::Estimate, Self::Error>;

    /// The same estimator planned for windows of `len` samples (used once, for a stream
    /// shorter than one window).
    ///
    /// # Errors
    /// As the estimator's constructor (too short, ...).
    fn replan(&self, len: usize) -> Result<Self, Self::Error>
    where
        Self: Sized;

    /// The estimate of all the windows estimated so far taken together, where the
    /// estimator can combine them (a library matcher averages their features); `None`
    /// otherwise. `independent_windows` is how many independent windows' worth of noise
    /// they hold (fewer than their number when they overlap).
    fn combined(&self, independent_windows: f64) -> Option<Self::Estimate> {
        let _ = independent_windows;
        None
    }

    /// The estimate of a window that holds no usable signal (a dead or clipped sensor:
    /// [`super::validity::check_signal`]), instead of estimating it: the window's class in
    /// the running estimate is then `no_signal`. `None` (the default: an estimator that
    /// takes any window as it is) estimates it as usual, with its own class.
    fn no_signal(&mut self, window: &Record, issue: &SignalIssue) -> Option<Self::Estimate> {
        let _ = (window, issue);
        None
    }

    /// Whether windows of `len` samples of a stream with `meta` can resolve what this
    /// estimator looks for ([`super::validity::check_resolution`]); default: they can.
    fn check_plan(&self, len: usize, meta: &RecordMeta) -> PlanCheck {
        let _ = (len, meta);
        PlanCheck::default()
    }
}

/// Window length and hop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StreamConfig {
    /// Window length, s. Default 1.
    pub window_s: f64,
    /// Hop between window starts, s; `None`: half the window. Default `None`.
    pub hop_s: Option<f64>,
}

impl Default for StreamConfig {
    fn default() -> Self {
        StreamConfig {
            window_s: 1.0,
            hop_s: None,
        }
    }
}

impl StreamConfig {
    /// Window and hop in samples at `sample_rate_hz`: `round(s · fs)`, at least 1.
    ///
    /// # Errors
    /// [`StreamError::BadConfig`] for a non-finite or non-positive length, rate or hop, or
    /// a window over [`MAX_WINDOW_LEN`] samples.
    pub fn lengths(&self, sample_rate_hz: f64) -> Result<(usize, usize), StreamError> {
        let bad = |what, got| StreamError::BadConfig {
            what,
            got,
            expected: "a finite value > 0",
        };
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(bad("sample rate (Hz)", sample_rate_hz));
        }
        if !(self.window_s.is_finite() && self.window_s > 0.0) {
            return Err(bad("window (s)", self.window_s));
        }
        let hop_s = self.hop_s.unwrap_or(self.window_s / 2.0);
        if !(hop_s.is_finite() && hop_s > 0.0) {
            return Err(bad("hop (s)", hop_s));
        }
        let w = (self.window_s * sample_rate_hz).round();
        if w > MAX_WINDOW_LEN as f64 {
            return Err(StreamError::BadConfig {
                what: "window (samples)",
                got: w,
                expected: "at most 2^26 samples",
            });
        }
        let h = (hop_s * sample_rate_hz).round().clamp(1.0, u32::MAX as f64);
        Ok(((w as usize).max(1), h as usize))
    }
}

/// A number for a message: exponent notation when very large or small.
fn short(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e12).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Largest window, samples (2²⁶, 512 MiB of `f64` per buffer).
pub const MAX_WINDOW_LEN: usize = 1 << 26;

/// Why a stream could not be diagnosed.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// A setting outside its domain.
    #[error("{what} = {} (expected {expected})", short(*got))]
    BadConfig {
        /// The setting.
        what: &'static str,
        /// The value given.
        got: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// A NaN or infinite sample.
    #[error("sample {index} of the stream is {value} (expected a finite number)")]
    NonFinite {
        /// Index of the sample in the stream.
        index: u64,
        /// Its value.
        value: f64,
    },
    /// The stream ended without a sample.
    #[error("the stream has no samples (expected at least one window)")]
    Empty,
    /// The windows cannot resolve what the estimator looks for (fault frequencies beyond
    /// Nyquist, or too few periods of them in a window).
    #[error("{0}")]
    Unresolvable(String),
    /// The window's plans would take more memory than this machine allows.
    #[error(transparent)]
    TooLarge(#[from] crate::limits::OverBudget),
    /// Samples pushed after [`StreamingDiagnoser::finish`].
    #[error("samples pushed after the stream was finished")]
    Finished,
    /// The estimator refused a window.
    #[error("window {window} (samples {start_sample}..{end_sample}): {source}")]
    Estimator {
        /// Index of the window.
        window: u64,
        /// Its first sample.
        start_sample: u64,
        /// One past its last sample.
        end_sample: u64,
        /// The estimator's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// One window's estimate and where it lies in the stream.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowReport<T> {
    /// Index of the window, from 0.
    pub window: u64,
    /// Index of its first sample in the stream.
    pub start_sample: u64,
    /// Its length, samples.
    pub samples: usize,
    /// Time of its first sample, s (the stream's `start_time_s` plus `start_sample / fs`).
    pub start_time_s: f64,
    /// Its length, s.
    pub duration_s: f64,
    /// The estimator's output.
    pub estimate: T,
    /// The running estimate over this window and all before it.
    pub running: RunningEstimate,
    /// The estimator's estimate of this window and all before it taken together
    /// ([`WindowEstimator::combined`]; absent when the estimator cannot combine).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub combined: Option<T>,
    /// Why the window holds no usable signal, if it does not (its class is then
    /// `no_signal`; see the module documentation).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validity: Option<SignalIssue>,
}

/// The running tally of one class.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassTally {
    /// The class.
    pub class: String,
    /// Windows that voted for it.
    pub windows: u64,
    /// Their summed confidence.
    pub score: f64,
    /// Their mean confidence, 0–1.
    pub mean_confidence: f64,
}

/// The running estimate of one quantity over the windows of the leading class (see the
/// module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QuantityTally {
    /// The quantity, as [`WindowEstimate::quantities`] names it.
    pub name: String,
    /// Windows of the leading class that gave it.
    pub windows: u64,
    /// Their mean, in the quantity's unit.
    pub mean: f64,
    /// Their sample standard deviation (0 for one window).
    pub sd: f64,
    /// `mean − 1.96·sd/√n`, at least the least window's value; `-∞` (`null` in JSON)
    /// with fewer than two windows.
    pub low: f64,
    /// `mean + 1.96·sd/√n`, at most the greatest window's value; `+∞` (`null` in JSON)
    /// with fewer than two windows.
    pub high: f64,
}

/// Welford's running mean and sum of squared deviations of one quantity of one class.
#[derive(Debug, Clone)]
struct Welford {
    name: &'static str,
    n: u64,
    mean: f64,
    m2: f64,
    /// The least and the greatest value seen: the mean lies between them.
    min: f64,
    max: f64,
}

impl Welford {
    fn add(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    fn tally(&self) -> QuantityTally {
        let z = 1.959_963_984_540_054_f64;
        let (sd, low, high) = if self.n < 2 {
            (0.0, f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let sd = (self.m2.max(0.0) / (self.n - 1) as f64).sqrt();
            let half = z * sd / (self.n as f64).sqrt();
            // Within the values seen (the mean of the windows cannot leave them: a
            // depth's interval never below its least window's, nor below 0).
            (
                sd,
                (self.mean - half).max(self.min),
                (self.mean + half).min(self.max),
            )
        };
        QuantityTally {
            name: self.name.to_string(),
            windows: self.n,
            mean: self.mean,
            sd,
            low,
            high,
        }
    }
}

/// The running estimate over the windows so far (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunningEstimate {
    /// Windows estimated so far.
    pub windows: u64,
    /// The leading class; `None` before the first window.
    pub class: Option<String>,
    /// Its confidence-weighted vote share times its mean confidence, 0–1.
    pub confidence: f64,
    /// Its share of the summed confidence, 0–1.
    pub vote_share: f64,
    /// 95 % Wilson interval of the fraction of windows it won, `[low, high]`.
    pub share_interval: [f64; 2],
    /// Every class seen, in name order.
    pub classes: Vec<ClassTally>,
    /// The quantities of the leading class's windows, in the order they first appeared
    /// (empty before the first window, and for estimators without quantities).
    pub quantities: Vec<QuantityTally>,
}

/// The end of a stream: the running estimate and what it rests on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamSummary<T> {
    /// Samples pushed.
    pub samples: u64,
    /// Planned window length, samples.
    pub window_samples: usize,
    /// Hop, samples.
    pub hop_samples: usize,
    /// Samples after the end of the last window, which no window covered (0 when the
    /// whole stream was one short window).
    pub unanalysed_tail_samples: u64,
    /// The final running estimate.
    pub running: RunningEstimate,
    /// The most confident window of the verdict class (the first on ties): its evidence
    /// stands for the stream's.
    pub representative: Option<WindowReport<T>>,
    /// Every window taken together ([`WindowEstimator::combined`]), if the estimator can
    /// combine them.
    pub combined: Option<T>,
    /// Windows without a usable signal ([`WindowReport::validity`]).
    pub no_signal_windows: u64,
    /// What the plan cannot see (a fault series beyond Nyquist, ...), from
    /// [`WindowEstimator::check_plan`].
    pub notes: Vec<String>,
}

#[derive(Debug, Clone)]
struct Tally<T> {
    class: String,
    windows: u64,
    score: f64,
    best_confidence: f64,
    best: Option<WindowReport<T>>,
    quantities: Vec<Welford>,
}

/// The streaming diagnoser: push samples, get one [`WindowReport`] per completed window.
///
/// ```
/// use feeddiag::diagnose::bearing::DiagnosisConfig;
/// use feeddiag::diagnose::stream::{StreamConfig, StreamingDiagnoser};
/// use feeddiag::machine::catalogue::lookup;
/// use feeddiag::record::RecordMeta;
///
/// let mut meta = RecordMeta::new(2000.0, "x");
/// meta.shaft_speed_hz = Some(25.0);
/// let cfg = DiagnosisConfig::new(lookup("skf-6205").unwrap().geometry);
/// let mut d = StreamingDiagnoser::bearing(meta, StreamConfig::default(), cfg).unwrap();
/// let x: Vec<f64> = (0..3000).map(|i| (i as f64 * 0.37).sin()).collect();
/// let mut windows = d.push(&x).unwrap(); // 0-1 s and 0.5-1.5 s
/// windows.extend(d.finish().unwrap());
/// assert_eq!(windows.len(), 2);
/// assert_eq!(d.summary().running.windows, 2);
/// ```
#[derive(Debug)]
pub struct StreamingDiagnoser<E: WindowEstimator> {
    estimator: E,
    window_len: usize,
    hop: usize,
    sample_rate_hz: f64,
    start_time_s: f64,
    /// Sample `i` of the stream is at `ring[i % window_len]`.
    ring: Vec<f64>,
    window: Record,
    total: u64,
    next_start: u64,
    /// One past the last sample of the last completed window, or where the windows were
    /// last restarted ([`StreamingDiagnoser::restart`]).
    analysed_end: u64,
    windows: u64,
    tallies: Vec<Tally<E::Estimate>>,
    finished: bool,
    short_window: bool,
    no_signal_windows: u64,
    notes: Vec<String>,
}

/// The class of a window without a usable signal.
pub const NO_SIGNAL: &str = "no_signal";

/// The library-free bearing diagnosis ([`BearingDiagnoser`]) as a [`WindowEstimator`].
///
/// Its plans for the full window are made when the first full window arrives, so that a
/// stream shorter than its window (diagnosed whole at its end) never plans for the long
/// window: memory follows the stream, not the window asked for.
#[derive(Debug)]
pub struct BearingEstimator {
    config: DiagnosisConfig,
    sample_rate_hz: f64,
    len: usize,
    inner: Option<BearingDiagnoser>,
    /// A minimal plan: the configuration checked at construction, and an analysis to
    /// report before the first window.
    probe: BearingDiagnoser,
}

impl BearingEstimator {
    /// Plan for windows of `len` samples at `sample_rate_hz` (the FFT plans themselves
    /// on the first window).
    ///
    /// # Errors
    /// As [`BearingDiagnoser::new`].
    pub fn new(
        config: DiagnosisConfig,
        sample_rate_hz: f64,
        len: usize,
    ) -> Result<Self, FeatureError> {
        let min = crate::features::extractor::MIN_SPECTRAL_LEN;
        if len < min {
            return Err(FeatureError::TooShort { min, got: len });
        }
        let probe = BearingDiagnoser::new(config.clone(), sample_rate_hz, min)?;
        Ok(BearingEstimator {
            config,
            sample_rate_hz,
            len,
            inner: None,
            probe,
        })
    }

    /// The analysis behind a spectrum of the last window (see
    /// [`BearingDiagnoser::analysis`]).
    pub fn analysis(&self, spectrum: &str) -> &Analysis {
        self.inner
            .as_ref()
            .unwrap_or(&self.probe)
            .analysis(spectrum)
    }
}

impl WindowEstimate for Diagnosis {
    fn class(&self) -> &str {
        self.fault.as_str()
    }
    fn confidence(&self) -> f64 {
        self.confidence
    }
}

impl WindowEstimator for BearingEstimator {
    type Estimate = Diagnosis;
    type Error = FeatureError;

    fn estimate(&mut self, window: &Record) -> Result<Diagnosis, FeatureError> {
        let inner = match &mut self.inner {
            Some(d) => d,
            None => {
                // Two extractors (the full band and the kurtogram band) at this length.
                crate::limits::check_window(
                    &format!(
                        "windows of {} samples at {} Hz ({} s, two analyses each)",
                        self.len,
                        self.sample_rate_hz,
                        self.len as f64 / self.sample_rate_hz
                    ),
                    self.len.saturating_mul(2),
                )?;
                self.inner.insert(BearingDiagnoser::new(
                    self.config.clone(),
                    self.sample_rate_hz,
                    self.len,
                )?)
            }
        };
        inner.diagnose(window)
    }

    fn replan(&self, len: usize) -> Result<Self, FeatureError> {
        BearingEstimator::new(self.config.clone(), self.sample_rate_hz, len)
    }

    fn no_signal(&mut self, window: &Record, issue: &SignalIssue) -> Option<Diagnosis> {
        Diagnosis::no_signal(&self.config, window, issue)
    }

    fn check_plan(&self, len: usize, meta: &RecordMeta) -> PlanCheck {
        let Some(speed) = self.config.shaft_speed_hz.or(meta.shaft_speed_hz) else {
            return PlanCheck::default();
        };
        if !(speed.is_finite() && speed > 0.0) {
            return PlanCheck::default();
        }
        super::validity::check_resolution(
            &self.config.bearing.fault_frequencies(speed),
            &super::bearing::DECISION_SERIES,
            self.sample_rate_hz,
            len,
            self.config.harmonics,
            self.config.min_harmonics,
            self.config.slip_tolerance,
        )
    }
}

impl StreamingDiagnoser<BearingEstimator> {
    /// A bearing diagnoser for a stream with metadata `meta` (sample rate, shaft speed
    /// unless `diagnosis.shaft_speed_hz` overrides it, units, source).
    ///
    /// # Errors
    /// [`StreamError::BadConfig`] for bad window settings; [`StreamError::Estimator`]
    /// (window 0) if the bearing diagnosis cannot be planned for the window (too short,
    /// ...).
    pub fn bearing(
        meta: RecordMeta,
        stream: StreamConfig,
        diagnosis: DiagnosisConfig,
    ) -> Result<Self, StreamError> {
        let (w, _) = stream.lengths(meta.sample_rate_hz)?;
        let est = BearingEstimator::new(diagnosis, meta.sample_rate_hz, w).map_err(|e| {
            StreamError::Estimator {
                window: 0,
                start_sample: 0,
                end_sample: w as u64,
                source: Box::new(e),
            }
        })?;
        StreamingDiagnoser::new(meta, stream, est)
    }
}

impl<E: WindowEstimator> StreamingDiagnoser<E> {
    /// A diagnoser over `estimator`, which must be planned for windows of
    /// `stream.lengths(meta.sample_rate_hz).0` samples at `meta.sample_rate_hz`.
    ///
    /// # Errors
    /// [`StreamError::BadConfig`] for bad window settings or sample rate.
    pub fn new(meta: RecordMeta, stream: StreamConfig, estimator: E) -> Result<Self, StreamError> {
        let (window_len, hop) = stream.lengths(meta.sample_rate_hz)?;
        // The ring and the window record, once the stream has a window's worth.
        crate::limits::budget().check(
            format!(
                "windows of {} s ({window_len} samples at {} Hz)",
                stream.window_s, meta.sample_rate_hz
            ),
            window_len as f64 * 16.0,
        )?;
        let plan = estimator.check_plan(window_len, &meta);
        if let Some(why) = plan.unresolvable {
            return Err(StreamError::Unresolvable(why));
        }
        let mut wmeta = meta;
        wmeta.warnings.clear();
        let start_time_s = wmeta.start_time_s;
        Ok(StreamingDiagnoser {
            estimator,
            window_len,
            hop,
            sample_rate_hz: wmeta.sample_rate_hz,
            start_time_s,
            // Both grow with the samples up to one window: a short stream never holds
            // a long window's worth.
            ring: Vec::new(),
            window: Record::new(Vec::new(), wmeta),
            total: 0,
            next_start: 0,
            analysed_end: 0,
            windows: 0,
            tallies: Vec::new(),
            finished: false,
            short_window: false,
            no_signal_windows: 0,
            notes: plan.notes,
        })
    }

    /// Window length, samples.
    pub fn window_len(&self) -> usize {
        self.window_len
    }

    /// Hop, samples.
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// Samples pushed so far.
    pub fn samples_pushed(&self) -> u64 {
        self.total
    }

    /// The estimator (for its last analysis, say).
    pub fn estimator(&self) -> &E {
        &self.estimator
    }

    /// Restart the windows after a gap in the stream (samples lost upstream): a window
    /// that straddled the gap would join two stretches of signal, so the samples pushed
    /// after the last completed window (or the last restart) are dropped, and the next
    /// window starts with the next sample pushed, whose time is `start_time_s`. Windows
    /// keep their numbering, `start_sample` keeps counting the samples pushed, and the
    /// running estimate keeps its tallies (the machine did not change). Returns how many
    /// samples were dropped. Used by `feeddiag serve` on a gap in the blocks' times.
    pub fn restart(&mut self, start_time_s: f64) -> u64 {
        let dropped = self.total.saturating_sub(self.analysed_end);
        self.next_start = self.total;
        self.analysed_end = self.total;
        self.start_time_s = start_time_s - self.total as f64 / self.sample_rate_hz;
        dropped
    }

    /// Push a chunk of samples (any length, 0 included); returns the windows completed by
    /// it, in order.
    ///
    /// # Errors
    /// [`StreamError::NonFinite`] at the first NaN or infinity (the samples before it are
    /// taken; windows they completed in this chunk are dropped with the `Err`, while
    /// [`StreamingDiagnoser::push_with`] has handed them out already);
    /// [`StreamError::Estimator`] if a window cannot be estimated;
    /// [`StreamError::Finished`] after [`StreamingDiagnoser::finish`].
    pub fn push(&mut self, chunk: &[f64]) -> Result<Vec<WindowReport<E::Estimate>>, StreamError> {
        let mut out = Vec::new();
        self.push_with(chunk, |r| out.push(r))?;
        Ok(out)
    }

    /// As [`StreamingDiagnoser::push`], handing each completed window to `sink` instead of
    /// collecting them (no allocation per push).
    ///
    /// # Errors
    /// As [`StreamingDiagnoser::push`].
    pub fn push_with(
        &mut self,
        chunk: &[f64],
        mut sink: impl FnMut(WindowReport<E::Estimate>),
    ) -> Result<(), StreamError> {
        if self.finished {
            return Err(StreamError::Finished);
        }
        let w = self.window_len as u64;
        let mut rest = chunk;
        while !rest.is_empty() {
            // Take samples up to the end of the next window (or all of them).
            let end = self.next_start + w;
            let room = end.saturating_sub(self.total).max(1);
            let k = usize::try_from(room).unwrap_or(usize::MAX).min(rest.len());
            let (take, after) = rest.split_at(k);
            for &v in take {
                if !v.is_finite() {
                    return Err(StreamError::NonFinite {
                        index: self.total,
                        value: v,
                    });
                }
                if self.ring.len() < self.window_len {
                    // Until the ring is full, sample i goes to ring[i].
                    self.ring.push(v);
                } else {
                    let pos = (self.total % w) as usize;
                    self.ring[pos] = v;
                }
                self.total += 1;
            }
            rest = after;
            if self.total == end {
                sink(self.emit(self.next_start, self.window_len)?);
                self.next_start += self.hop as u64;
                self.analysed_end = end;
            }
        }
        Ok(())
    }

    /// Estimate the window of `len` samples from `start` (all in the ring).
    fn emit(&mut self, start: u64, len: usize) -> Result<WindowReport<E::Estimate>, StreamError> {
        let w = self.ring.len().max(1);
        let s = (start % w as u64) as usize;
        let samples = &mut self.window.samples;
        samples.resize(len, 0.0);
        // Samples start..start+len lie at ring[s..] then ring[..].
        let first = (w - s).min(len);
        samples[..first].copy_from_slice(&self.ring[s..s + first]);
        samples[first..].copy_from_slice(&self.ring[..len - first]);
        let start_time_s = self.start_time_s + start as f64 / self.sample_rate_hz;
        self.window.meta.start_time_s = start_time_s;
        // A window without a usable signal, for an estimator that says what that is.
        let mut validity = check_signal(&self.window.samples);
        let given = match &validity {
            Some(issue) => self.estimator.no_signal(&self.window, issue),
            None => None,
        };
        if given.is_none() {
            validity = None;
        }
        let estimate = match given {
            Some(e) => e,
            None => self
                .estimator
                .estimate(&self.window)
                .map_err(|e| StreamError::Estimator {
                    window: self.windows,
                    start_sample: start,
                    end_sample: start + len as u64,
                    source: Box::new(e),
                })?,
        };
        let (class, c) = if validity.is_some() {
            self.no_signal_windows += 1;
            (NO_SIGNAL.to_string(), 1.0)
        } else {
            let c = estimate.confidence();
            (
                estimate.class().to_string(),
                if c.is_finite() {
                    c.clamp(0.0, 1.0)
                } else {
                    0.0
                },
            )
        };
        self.windows += 1;
        let idx = match self.tallies.iter().position(|t| t.class == class) {
            Some(i) => i,
            None => {
                self.tallies.push(Tally {
                    class,
                    windows: 0,
                    score: 0.0,
                    best_confidence: f64::NEG_INFINITY,
                    best: None,
                    quantities: Vec::new(),
                });
                self.tallies.len() - 1
            }
        };
        let t = &mut self.tallies[idx];
        t.windows += 1;
        t.score += c;
        let quantities = if validity.is_some() {
            Vec::new()
        } else {
            estimate.quantities()
        };
        for (name, x) in quantities {
            if !x.is_finite() {
                continue;
            }
            let i = match t.quantities.iter().position(|q| q.name == name) {
                Some(i) => i,
                None => {
                    t.quantities.push(Welford {
                        name,
                        n: 0,
                        mean: 0.0,
                        m2: 0.0,
                        min: f64::INFINITY,
                        max: f64::NEG_INFINITY,
                    });
                    t.quantities.len() - 1
                }
            };
            t.quantities[i].add(x);
        }
        let is_best = c > t.best_confidence;
        let report = WindowReport {
            window: self.windows - 1,
            start_sample: start,
            samples: len,
            start_time_s,
            duration_s: len as f64 / self.sample_rate_hz,
            estimate,
            running: self.running(),
            combined: self.estimator.combined(self.independent_windows()),
            validity,
        };
        if is_best {
            let t = &mut self.tallies[idx];
            t.best_confidence = c;
            t.best = Some(report.clone());
        }
        Ok(report)
    }

    /// End the stream. If no window was completed, the samples pushed are diagnosed as
    /// one shorter window (returned); otherwise nothing more is estimated. Idempotent.
    ///
    /// # Errors
    /// [`StreamError::Empty`] if no sample was pushed; [`StreamError::Estimator`] if the
    /// short stream cannot be diagnosed (e.g. fewer samples than the spectral minimum).
    pub fn finish(&mut self) -> Result<Vec<WindowReport<E::Estimate>>, StreamError> {
        if self.finished {
            return Ok(Vec::new());
        }
        self.finished = true;
        if self.total == 0 {
            return Err(StreamError::Empty);
        }
        if self.windows > 0 || self.total == self.next_start {
            return Ok(Vec::new());
        }
        // Fewer than window_len samples since the (re)start: they are ring positions
        // next_start..total.
        let len = usize::try_from(self.total - self.next_start).unwrap_or(self.window_len);
        let est = self
            .estimator
            .replan(len)
            .map_err(|e| StreamError::Estimator {
                window: 0,
                start_sample: 0,
                end_sample: self.total,
                source: Box::new(e),
            })?;
        let mut meta = self.window.meta.clone();
        meta.start_time_s = self.start_time_s;
        if let Some(why) = est.check_plan(len, &meta).unresolvable {
            return Err(StreamError::Unresolvable(format!(
                "the stream ended after {len} samples, before its first window of {}: {why}",
                self.window_len
            )));
        }
        // The stream is over: the short plan replaces the full one, so that `estimator()`
        // reports the analysis of this last window.
        self.estimator = est;
        self.short_window = true;
        let r = self.emit(self.next_start, len);
        Ok(vec![r?])
    }

    /// How many independent windows' worth of noise the windows so far hold: with a hop
    /// `h` shorter than the window `w`, `1 + (n − 1)·h/w` (each new window brings `h`
    /// new samples), else `n`.
    pub fn independent_windows(&self) -> f64 {
        let n = self.windows as f64;
        if n <= 1.0 {
            return n;
        }
        1.0 + (n - 1.0) * (self.hop as f64 / self.window_len.max(1) as f64).min(1.0)
    }

    /// The running estimate over the windows so far.
    pub fn running(&self) -> RunningEstimate {
        let total_score: f64 = self.tallies.iter().map(|t| t.score).sum();
        let mut order: Vec<&Tally<E::Estimate>> = self.tallies.iter().collect();
        order.sort_by(|a, b| a.class.cmp(&b.class));
        let classes: Vec<ClassTally> = order
            .iter()
            .map(|t| ClassTally {
                class: t.class.clone(),
                windows: t.windows,
                score: t.score,
                mean_confidence: t.score / t.windows.max(1) as f64,
            })
            .collect();
        // Largest score; ties go to the first in name order.
        let lead = order
            .iter()
            .copied()
            .fold(None::<&Tally<E::Estimate>>, |best, t| match best {
                Some(b) if b.score >= t.score => Some(b),
                _ => Some(t),
            });
        let n = self.windows;
        match lead {
            None => RunningEstimate {
                windows: n,
                class: None,
                confidence: 0.0,
                vote_share: 0.0,
                share_interval: [0.0, 1.0],
                classes,
                quantities: Vec::new(),
            },
            Some(t) => {
                let share = if total_score > 0.0 {
                    t.score / total_score
                } else {
                    t.windows as f64 / n.max(1) as f64
                };
                let mean = t.score / t.windows.max(1) as f64;
                RunningEstimate {
                    windows: n,
                    class: Some(t.class.clone()),
                    confidence: (share * mean).clamp(0.0, 1.0),
                    vote_share: share,
                    share_interval: wilson(t.windows, n),
                    classes,
                    quantities: t.quantities.iter().map(Welford::tally).collect(),
                }
            }
        }
    }

    /// The summary so far (final after [`StreamingDiagnoser::finish`]).
    pub fn summary(&self) -> StreamSummary<E::Estimate> {
        let running = self.running();
        let representative = running
            .class
            .as_ref()
            .and_then(|c| self.tallies.iter().find(|t| &t.class == c))
            .and_then(|t| t.best.clone());
        let covered = if self.short_window || self.windows == 0 {
            self.total
        } else {
            self.analysed_end
        };
        StreamSummary {
            samples: self.total,
            window_samples: self.window_len,
            hop_samples: self.hop,
            unanalysed_tail_samples: self.total.saturating_sub(covered),
            running,
            representative,
            combined: self.estimator.combined(self.independent_windows()),
            no_signal_windows: self.no_signal_windows,
            notes: self.notes.clone(),
        }
    }

    /// What the plan cannot see ([`WindowEstimator::check_plan`]'s notes).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }
}

/// 95 % Wilson score interval of `k` successes in `n` trials.
pub(crate) fn wilson(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2n = z * z / n;
    let centre = (p + z2n / 2.0) / (1.0 + z2n);
    let half = z * (p * (1.0 - p) / n + z2n / (4.0 * n)).sqrt() / (1.0 + z2n);
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Votes by the sign of the window's mean; records every window it saw.
    #[derive(Debug, Clone, Serialize)]
    struct Sign {
        class: &'static str,
        first: f64,
        len: usize,
    }
    impl WindowEstimate for Sign {
        fn class(&self) -> &str {
            self.class
        }
        fn confidence(&self) -> f64 {
            0.5
        }
    }
    #[derive(Debug)]
    struct SignEst;
    impl WindowEstimator for SignEst {
        type Estimate = Sign;
        type Error = FeatureError;
        fn estimate(&mut self, w: &Record) -> Result<Sign, FeatureError> {
            let m: f64 = w.samples.iter().sum();
            Ok(Sign {
                class: if m >= 0.0 { "pos" } else { "neg" },
                first: w.samples[0],
                len: w.len(),
            })
        }
        fn replan(&self, _len: usize) -> Result<Self, FeatureError> {
            Ok(SignEst)
        }
    }

    fn diag(window_s: f64, hop_s: f64) -> StreamingDiagnoser<SignEst> {
        let cfg = StreamConfig {
            window_s,
            hop_s: Some(hop_s),
        };
        StreamingDiagnoser::new(RecordMeta::new(10.0, "x"), cfg, SignEst).unwrap()
    }

    #[test]
    fn windows_by_index_with_hops_shorter_and_longer_than_the_window() {
        let x: Vec<f64> = (0..100).map(f64::from).collect();
        for (w, h) in [(1.0, 0.5), (1.0, 1.0), (1.0, 2.5), (0.1, 0.1), (3.0, 0.1)] {
            let mut d = diag(w, h);
            let (wl, hl) = (d.window_len(), d.hop());
            let r = d.push(&x).unwrap();
            let want: Vec<f64> = (0..)
                .map(|k| (k * hl) as f64)
                .take_while(|&s| s as usize + wl <= 100)
                .collect();
            let got: Vec<f64> = r.iter().map(|r| r.estimate.first).collect();
            assert_eq!(got, want, "w {w} h {h}");
            assert!(r.iter().all(|r| r.estimate.len == wl));
        }
    }

    #[test]
    fn short_stream_is_one_window_and_empty_is_an_error() {
        let mut d = diag(1.0, 0.5);
        assert!(d.push(&[1.0, 2.0, 3.0]).unwrap().is_empty());
        let r = d.finish().unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].estimate.len, 3);
        assert!(d.finish().unwrap().is_empty());
        assert!(matches!(d.push(&[1.0]), Err(StreamError::Finished)));
        let mut e = diag(1.0, 0.5);
        assert!(matches!(e.finish(), Err(StreamError::Empty)));
    }

    #[test]
    fn non_finite_is_named_by_index() {
        let mut d = diag(1.0, 0.5);
        d.push(&[1.0; 7]).unwrap();
        let e = d.push(&[1.0, f64::NAN]).unwrap_err();
        assert!(matches!(e, StreamError::NonFinite { index: 8, .. }), "{e}");
    }

    #[test]
    fn restart_drops_the_window_in_progress_and_keeps_the_running_estimate() {
        // 10 Hz, windows of 10 samples, hop 5.
        let mut d = diag(1.0, 0.5);
        let x: Vec<f64> = (0..17).map(f64::from).collect();
        let first = d.push(&x).unwrap(); // windows from samples 0 and 5
        assert_eq!(first.len(), 2);
        // Samples 15, 16 were after the last window's end: dropped.
        assert_eq!(d.restart(100.0), 2);
        let y: Vec<f64> = (0..12).map(|i| -1.0 - f64::from(i)).collect();
        let after = d.push(&y).unwrap(); // one window, from the first sample after the gap
        assert_eq!(after.len(), 1);
        let w = &after[0];
        assert_eq!((w.window, w.start_sample), (2, 17));
        assert_eq!(w.estimate.first, -1.0);
        assert!((w.start_time_s - 100.0).abs() < 1e-12, "{}", w.start_time_s);
        assert_eq!(w.running.windows, 3);
        assert_eq!(d.running().classes.len(), 2);
        // Two samples after that window's end are the tail.
        assert_eq!(d.summary().unanalysed_tail_samples, 2);
        // A restart before the first window: the short window at the end holds only the
        // samples after it.
        let mut e = diag(1.0, 0.5);
        e.push(&[5.0; 4]).unwrap();
        assert_eq!(e.restart(3.0), 4);
        e.push(&[-2.0, -3.0, -4.0]).unwrap();
        let r = e.finish().unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].estimate.len, r[0].estimate.first), (3, -2.0));
        assert!((r[0].start_time_s - 3.0).abs() < 1e-12);
        // Nothing after a restart: nothing to finish.
        let mut f = diag(1.0, 0.5);
        f.push(&[1.0; 3]).unwrap();
        f.restart(1.0);
        assert!(f.finish().unwrap().is_empty());
    }

    #[test]
    fn bad_settings_are_refused() {
        for (w, h) in [(0.0, 0.5), (f64::NAN, 0.5), (1.0, -1.0), (1e12, 1.0)] {
            let cfg = StreamConfig {
                window_s: w,
                hop_s: Some(h),
            };
            assert!(matches!(
                cfg.lengths(10.0),
                Err(StreamError::BadConfig { .. })
            ));
        }
    }

    #[test]
    fn running_estimate_votes_and_tightens() {
        let mut d = diag(1.0, 1.0);
        let mut x = vec![1.0; 70];
        x.extend([-1.0; 30]);
        d.push(&x).unwrap();
        let r = d.running();
        assert_eq!(r.windows, 10);
        assert_eq!(r.class.as_deref(), Some("pos"));
        assert!((r.vote_share - 0.7).abs() < 1e-12);
        let narrow = {
            let mut d = diag(1.0, 1.0);
            for _ in 0..10 {
                d.push(&x).unwrap();
            }
            d.running().share_interval
        };
        assert!(narrow[1] - narrow[0] < r.share_interval[1] - r.share_interval[0]);
        assert_eq!(d.summary().representative.unwrap().window, 0);
    }

    /// Votes by the sign of the window's first sample and reports its absolute value as
    /// `size` (and `twice` = 2·size for positive windows only).
    #[derive(Debug, Clone, Serialize)]
    struct Measured {
        class: &'static str,
        size: f64,
    }
    impl WindowEstimate for Measured {
        fn class(&self) -> &str {
            self.class
        }
        fn confidence(&self) -> f64 {
            0.5
        }
        fn quantities(&self) -> Vec<(&'static str, f64)> {
            if self.class == "pos" {
                vec![("size", self.size), ("twice", 2.0 * self.size)]
            } else {
                vec![("size", self.size)]
            }
        }
    }
    #[derive(Debug)]
    struct MeasuredEst;
    impl WindowEstimator for MeasuredEst {
        type Estimate = Measured;
        type Error = FeatureError;
        fn estimate(&mut self, w: &Record) -> Result<Measured, FeatureError> {
            let x = w.samples[0];
            Ok(Measured {
                class: if x >= 0.0 { "pos" } else { "neg" },
                size: x.abs(),
            })
        }
        fn replan(&self, _len: usize) -> Result<Self, FeatureError> {
            Ok(MeasuredEst)
        }
    }

    /// `windows` windows of 10 constant samples: positive windows of sizes 1, 2, 3, 1,
    /// 2, 3, ..., every fourth window negative with size 100.
    fn sized_stream(windows: usize) -> Vec<f64> {
        (0..windows)
            .flat_map(|k| {
                let v = if k % 4 == 3 {
                    -100.0
                } else {
                    1.0 + (k % 3) as f64
                };
                std::iter::repeat_n(v, 10)
            })
            .collect()
    }

    fn sized_diag() -> StreamingDiagnoser<MeasuredEst> {
        let cfg = StreamConfig {
            window_s: 1.0,
            hop_s: Some(1.0),
        };
        StreamingDiagnoser::new(RecordMeta::new(10.0, "x"), cfg, MeasuredEst).unwrap()
    }

    /// Two windows far apart: the normal interval of their mean would reach below 0; it
    /// is kept within the values seen.
    #[test]
    fn a_quantity_interval_stays_within_the_windows() {
        let mut w = Welford {
            name: "depth_mm",
            n: 0,
            mean: 0.0,
            m2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        };
        w.add(0.01);
        w.add(1.0);
        let t = w.tally();
        assert!(t.mean - 1.96 * t.sd / 2f64.sqrt() < 0.0);
        assert_eq!((t.low, t.high), (0.01, 1.0));
    }

    #[test]
    fn running_quantities_follow_the_leading_class_and_narrow() {
        let mut d = sized_diag();
        let first = d.push(&sized_stream(1)).unwrap();
        let q = &first[0].running.quantities;
        assert_eq!(q.len(), 2);
        assert_eq!(
            (q[0].name.as_str(), q[0].windows, q[0].mean),
            ("size", 1, 1.0)
        );
        assert!(q[0].low == f64::NEG_INFINITY && q[0].high == f64::INFINITY);

        let mut width = Vec::new();
        for n in [12, 48, 192] {
            let mut d = sized_diag();
            d.push(&sized_stream(n)).unwrap();
            let r = d.running();
            assert_eq!(r.class.as_deref(), Some("pos"));
            let size = &r.quantities[0];
            // Only the positive windows (3 in 4) count: sizes 1, 2, 3 equally often.
            assert_eq!(size.windows, (n / 4 * 3) as u64);
            assert!((size.mean - 2.0).abs() < 1e-12, "{size:?}");
            assert!(size.low < 2.0 && 2.0 < size.high);
            let twice = &r.quantities[1];
            assert_eq!(twice.name, "twice");
            assert!((twice.mean - 4.0).abs() < 1e-12);
            assert!(((twice.high - twice.low) - 2.0 * (size.high - size.low)).abs() < 1e-9);
            width.push(size.high - size.low);
        }
        // 4× the windows, half the width (to within the sd's small-sample bias).
        for w in width.windows(2) {
            assert!(w[1] < w[0] * 0.55 && w[1] > w[0] * 0.45, "{width:?}");
        }

        // The negative class keeps its own tally: it leads once it has the most votes.
        let mut d = sized_diag();
        d.push(&[-100.0; 30]).unwrap();
        d.push(&[-50.0; 10]).unwrap();
        let r = d.running();
        assert_eq!(r.class.as_deref(), Some("neg"));
        assert_eq!(r.quantities.len(), 1);
        assert_eq!((r.quantities[0].windows, r.quantities[0].mean), (4, 87.5));
    }

    #[test]
    fn running_quantities_do_not_depend_on_chunking() {
        let x = sized_stream(40);
        let whole = {
            let mut d = sized_diag();
            let r = d.push(&x).unwrap();
            (serde_json::to_string(&r).unwrap(), d.summary().running)
        };
        let mut state = 7u64;
        for max in [1usize, 3, 17, 64] {
            let mut d = sized_diag();
            let mut reports = Vec::new();
            let mut rest = &x[..];
            while !rest.is_empty() {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let k = (1 + (state as usize) % max).min(rest.len());
                reports.extend(d.push(&rest[..k]).unwrap());
                rest = &rest[k..];
            }
            assert_eq!(
                serde_json::to_string(&reports).unwrap(),
                whole.0,
                "chunks ≤ {max}"
            );
            assert_eq!(d.summary().running, whole.1);
        }
        assert_eq!(whole.1.quantities[0].windows, 30);
    }

    #[test]
    fn wilson_bounds() {
        assert_eq!(wilson(0, 0), [0.0, 1.0]);
        let [lo, hi] = wilson(5, 10);
        assert!(lo < 0.5 && hi > 0.5 && lo > 0.2 && hi < 0.8);
    }
}
