//! Features of a record of any length, in bounded memory: what `feeddiag features FILE`
//! prints.
//!
//! A record of at most [`WHOLE_MAX_SAMPLES`] samples is analysed whole, as one window
//! (exactly [`FeatureExtractor::extract`] on the record). A longer one — or any record
//! when a window is asked for — is streamed twice from its source:
//! 1. the first pass sums the samples for the mean;
//! 2. the second computes the time features over the whole record about that mean (the
//!    same sums in the same order as [`TimeFeatures::compute`], so the same values
//!    whatever the record's length), and the spectral features of windows of
//!    [`LONG_WINDOW_SAMPLES`] samples (or the window asked for) every half window, each
//!    through the one [`FeatureExtractor`]; each spectral feature is the mean of its
//!    finite values over the windows, and the spectra (with `spectra`) the mean spectra.
//!
//! Memory: one window of samples and the extractor's plans for it (about 200 bytes per
//! window sample, [`crate::limits::FEATURE_PLAN_BYTES_PER_SAMPLE`]), whatever the record's
//! length: about 60 MB for the default window.

use std::sync::Arc;

use serde::Serialize;

use super::extractor::MIN_SPECTRAL_LEN;
use super::{Analysis, FeatureConfig, FeatureError, FeatureExtractor, FeatureVector, TimeFeatures};
use crate::io::{ReadError, SampleSource};
use crate::record::{Record, RecordMeta};
use crate::signal::window::WindowKind;
use crate::signal::{AmplitudeSpectrumPlan, SpectralKurtosisPlan, WelchPlan};

/// Longest record analysed whole, samples (2¹⁹: 43.7 s at 12 kHz, every CWRU and MFPT
/// file).
pub const WHOLE_MAX_SAMPLES: usize = 1 << 19;
/// Window of a longer record, samples (2¹⁸: 21.8 s at 12 kHz, 0.02–0.05 Hz resolution at
/// the usual rates); the hop is half of it.
pub const LONG_WINDOW_SAMPLES: usize = 1 << 18;
/// Segment of the Welch PSD and frame of the spectral kurtosis in the spectra, samples.
const WELCH_SEGMENT: usize = 4096;
const SK_FRAME: usize = 256;
/// Samples asked of the source per read.
const CHUNK: usize = 1 << 16;

/// What to compute.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceOptions {
    /// The feature configuration.
    pub config: FeatureConfig,
    /// Windows of this many samples, every `.1` samples, whatever the record's length;
    /// `None`: the record whole up to [`WHOLE_MAX_SAMPLES`], else
    /// [`LONG_WINDOW_SAMPLES`] every half window.
    pub window: Option<(usize, usize)>,
    /// Also the spectra ([`Spectra`]).
    pub spectra: bool,
}

/// How the spectral features were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct WindowSummary {
    /// Window length, samples.
    pub window_samples: usize,
    /// Hop between window starts, samples.
    pub hop_samples: usize,
    /// Windows analysed.
    pub windows: u64,
    /// Samples after the last window, which no window covered.
    pub unanalysed_tail_samples: u64,
}

/// One spectrum over its bins.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spectrum {
    /// Bin spacing, Hz.
    pub resolution_hz: f64,
    /// Taper of the amplitude spectrum (`hann`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<&'static str>,
    /// Segment of the Welch PSD, samples.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment_len: Option<usize>,
    /// Frame of the spectral kurtosis, samples.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_len: Option<usize>,
    /// Values, bins 0 up.
    pub values: Vec<f64>,
}

/// The spectra of a record (of a window, or their means over the windows); `None` where
/// the record is too short for one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spectra {
    /// Hann-windowed amplitude spectrum.
    pub amplitude_spectrum: Option<Spectrum>,
    /// Welch power spectral density, 4096-sample segments.
    pub welch_psd: Option<Spectrum>,
    /// STFT spectral kurtosis, 256-sample frames.
    pub spectral_kurtosis: Option<Spectrum>,
    /// The (squared) envelope spectrum of the demodulation band.
    pub envelope_spectrum: Spectrum,
}

/// The features of a source.
#[derive(Debug, Clone)]
pub struct SourceFeatures {
    /// The source's metadata, its warnings included.
    pub meta: RecordMeta,
    /// Samples in the record.
    pub samples: u64,
    /// Every feature: time features over the whole record; the spectral ones of the
    /// record whole, or their means over the windows.
    pub features: FeatureVector,
    /// The analysis of the record whole, or of its first window (band, kurtogram, series).
    pub analysis: Analysis,
    /// The windows, when the record was not analysed whole.
    pub windows: Option<WindowSummary>,
    /// The spectra, when asked for.
    pub spectra: Option<Spectra>,
}

/// Why the features of a source could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// Reading the source failed.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The features cannot be computed (too short, no shaft speed, ...).
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// The record's second reading differs from its first (the file changed meanwhile).
    #[error("the record changed while it was read ({first} samples, then {second})")]
    Changed {
        /// Samples of the first pass.
        first: u64,
        /// Samples of the second.
        second: u64,
    },
    /// The window's plans would take more memory than this machine allows.
    #[error(transparent)]
    TooLarge(#[from] crate::limits::OverBudget),
}

/// Open a source (again): the closure [`features_of_source`] calls once or twice.
pub type Opener<'a> = dyn FnMut() -> Result<Box<dyn SampleSource + Send>, ReadError> + 'a;

/// The features of the record `open` gives (see the module documentation); `first`, if
/// given, is the source already open (it is read first, instead of a call to `open`).
///
/// # Errors
/// [`SourceError`]: the source's, the extractor's (too short a record or window, a
/// missing shaft speed), a memory limit.
pub fn features_of_source(
    first: Option<Box<dyn SampleSource + Send>>,
    open: &mut Opener<'_>,
    opts: &SourceOptions,
) -> Result<SourceFeatures, SourceError> {
    let mut src = match first {
        Some(s) => s,
        None => open()?,
    };
    let mut meta = src.meta().clone();
    let window = match opts.window {
        Some(w) => Some(w),
        None => {
            // Read up to one sample past the whole-record limit: a record that ends
            // first is analysed whole, exactly as before.
            let mut x = Vec::new();
            while x.len() <= WHOLE_MAX_SAMPLES {
                let want = (WHOLE_MAX_SAMPLES + 1 - x.len()).min(CHUNK);
                if src.read_chunk(&mut x, want)? == 0 {
                    break;
                }
            }
            if x.len() <= WHOLE_MAX_SAMPLES {
                meta.warnings.extend(src.warnings().iter().cloned());
                return whole(Record::new(x, meta), opts);
            }
            Some((LONG_WINDOW_SAMPLES, LONG_WINDOW_SAMPLES / 2))
        }
    };
    let (w, hop) = window.unwrap_or((LONG_WINDOW_SAMPLES, LONG_WINDOW_SAMPLES / 2));
    windowed(open, opts, w, hop.max(1))
}

/// The warning for samples without a usable signal ([`crate::diagnose::validity`]):
/// their ratios (crest factor, kurtosis, ...) describe rounding or a rail, not vibration.
fn no_signal_warning(why: &str) -> String {
    format!("{why}; the features describe that, not a vibration")
}

/// A record analysed whole.
fn whole(record: Record, opts: &SourceOptions) -> Result<SourceFeatures, SourceError> {
    crate::limits::check_window(
        &format!("a record of {} samples analysed whole", record.len()),
        record.len(),
    )?;
    let mut record = record;
    if let Some(issue) = crate::diagnose::validity::check_signal(&record.samples) {
        record
            .meta
            .warnings
            .push(no_signal_warning(&issue.describe()));
    }
    let mut ex = FeatureExtractor::for_record(opts.config.clone(), &record)?;
    let features = ex.extract(&record)?;
    let analysis = ex.last_analysis().clone();
    let spectra = if opts.spectra {
        let mut sp = SpectraSums::new(record.len(), record.meta.sample_rate_hz);
        sp.add(&record.samples, &analysis)?;
        Some(sp.mean())
    } else {
        None
    };
    Ok(SourceFeatures {
        samples: record.len() as u64,
        meta: record.meta,
        features,
        analysis,
        windows: None,
        spectra,
    })
}

/// A record analysed in windows of `w` samples every `hop`, in two passes.
fn windowed(
    open: &mut Opener<'_>,
    opts: &SourceOptions,
    w: usize,
    hop: usize,
) -> Result<SourceFeatures, SourceError> {
    if w < MIN_SPECTRAL_LEN {
        return Err(FeatureError::TooShort {
            min: MIN_SPECTRAL_LEN,
            got: w,
        }
        .into());
    }
    crate::limits::check_window(&format!("windows of {w} samples"), w)?;
    // Pass 1: the mean, as TimeFeatures::compute sums it (in order).
    let mut src = open()?;
    let mut buf = Vec::with_capacity(CHUNK);
    let (mut sum, mut n) = (0.0f64, 0u64);
    loop {
        buf.clear();
        if src.read_chunk(&mut buf, CHUNK)? == 0 {
            break;
        }
        for &v in &buf {
            sum += v;
        }
        n += buf.len() as u64;
    }
    if n == 0 {
        return Err(FeatureError::Empty.into());
    }
    let mean = sum / n as f64;
    // Pass 2: the time features about the mean, and the windows.
    let mut src = open()?;
    let mut meta = src.meta().clone();
    let fs = meta.sample_rate_hz;
    let mut time = TimeSums::new(mean);
    let mut ex: Option<FeatureExtractor> = None;
    let mut win = Record::new(Vec::with_capacity(w), meta.clone());
    win.meta.warnings.clear();
    let mut sums: Vec<f64> = Vec::new();
    let mut counts: Vec<u64> = Vec::new();
    let mut first: Option<Analysis> = None;
    let mut spectra = opts.spectra.then(|| SpectraSums::new(w, fs));
    let mut windows = 0u64;
    let mut seen = 0u64;
    let mut next_start = 0u64;
    let mut vec: Option<FeatureVector> = None;
    // Windows without a usable signal: how many, and the first (index and why).
    let mut dead = 0u64;
    let mut no_signal: Option<(u64, String)> = None;
    loop {
        buf.clear();
        if src.read_chunk(&mut buf, CHUNK)? == 0 {
            break;
        }
        time.add(&buf);
        for &v in &buf {
            // Window k covers samples [k·hop, k·hop + w); with hop ≤ w the buffer holds
            // the samples from the current window's start.
            if seen >= next_start {
                win.samples.push(v);
            }
            seen += 1;
            if win.samples.len() == w {
                win.meta.start_time_s = meta.start_time_s + next_start as f64 / fs;
                let e = match &mut ex {
                    Some(e) => e,
                    None => ex.insert(FeatureExtractor::new(
                        opts.config.clone(),
                        fs,
                        w,
                        &meta.units,
                    )?),
                };
                if let Some(issue) = crate::diagnose::validity::check_signal(&win.samples) {
                    no_signal.get_or_insert_with(|| (windows, issue.describe()));
                    dead += 1;
                }
                let a = e.analyse(&win)?;
                if let Some(sp) = &mut spectra {
                    sp.add(&win.samples, a)?;
                }
                if first.is_none() {
                    first = Some(a.clone());
                }
                let v = vec.get_or_insert_with(|| FeatureVector::new(Arc::clone(e.schema())));
                e.fill(v);
                if sums.is_empty() {
                    sums = vec![0.0; v.values().len()];
                    counts = vec![0; v.values().len()];
                }
                for (i, &x) in v.values().iter().enumerate() {
                    if x.is_finite() {
                        sums[i] += x;
                        counts[i] += 1;
                    }
                }
                windows += 1;
                next_start += hop as u64;
                if hop < w {
                    win.samples.drain(..hop);
                } else {
                    win.samples.clear();
                }
            }
        }
    }
    if seen != n {
        return Err(SourceError::Changed {
            first: n,
            second: seen,
        });
    }
    meta.warnings.extend(src.warnings().iter().cloned());
    if let Some((k, why)) = &no_signal {
        meta.warnings.push(no_signal_warning(&format!(
            "{dead} of {windows} windows without a usable signal (the first, window {k}: {why})"
        )));
    }
    let (Some(e), Some(mut v), Some(analysis)) = (ex, vec, first) else {
        // Shorter than one window: the record whole (it fits: it is shorter than w).
        drop(src);
        let mut src = open()?;
        let mut x = Vec::new();
        while src.read_chunk(&mut x, CHUNK)? > 0 {}
        let mut meta = src.meta().clone();
        meta.warnings.extend(src.warnings().iter().cloned());
        return whole(Record::new(x, meta), opts);
    };
    let t = time.features(n);
    let names = &e.schema().names;
    for (i, slot) in v.values_mut().iter_mut().enumerate() {
        *slot = if counts[i] > 0 {
            sums[i] / counts[i] as f64
        } else {
            f64::NAN
        };
    }
    // The time features are the whole record's, not the windows' mean.
    for (name, value) in TimeFeatures::NAMES.iter().zip(t.values()) {
        if let Some(i) = names.iter().position(|n| n == name) {
            v.values_mut()[i] = value;
        }
    }
    let covered = (windows - 1) * hop as u64 + w as u64;
    Ok(SourceFeatures {
        meta,
        samples: n,
        features: v,
        analysis: Analysis {
            time: t,
            ..analysis
        },
        windows: Some(WindowSummary {
            window_samples: w,
            hop_samples: hop,
            windows,
            unanalysed_tail_samples: n.saturating_sub(covered),
        }),
        spectra: spectra.map(|s| s.mean()),
    })
}

/// The sums of [`TimeFeatures::compute`] about a known mean, over chunks.
struct TimeSums {
    mean: f64,
    m2: f64,
    m3: f64,
    m4: f64,
    abs: f64,
    sqrt_abs: f64,
    lo: f64,
    hi: f64,
    peak: f64,
}

impl TimeSums {
    fn new(mean: f64) -> Self {
        TimeSums {
            mean,
            m2: 0.0,
            m3: 0.0,
            m4: 0.0,
            abs: 0.0,
            sqrt_abs: 0.0,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            peak: 0.0,
        }
    }

    fn add(&mut self, x: &[f64]) {
        for &v in x {
            let y = v - self.mean;
            let y2 = y * y;
            self.m2 += y2;
            self.m3 += y2 * y;
            self.m4 += y2 * y2;
            self.abs += y.abs();
            self.sqrt_abs += y.abs().sqrt();
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
            self.peak = self.peak.max(y.abs());
        }
    }

    fn features(&self, n: u64) -> TimeFeatures {
        let n = n as f64;
        let (m2, m3, m4, abs, sqrt_abs) = (
            self.m2 / n,
            self.m3 / n,
            self.m4 / n,
            self.abs / n,
            self.sqrt_abs / n,
        );
        let rms = m2.sqrt();
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        TimeFeatures {
            mean: self.mean,
            rms,
            ptp: self.hi - self.lo,
            peak: self.peak,
            crest_factor: ratio(self.peak, rms),
            kurtosis: ratio(m4, m2 * m2),
            skewness: ratio(m3, m2 * rms),
            impulse_factor: ratio(self.peak, abs),
            shape_factor: ratio(rms, abs),
            clearance_factor: ratio(self.peak, sqrt_abs * sqrt_abs),
        }
    }
}

/// Running sums of the spectra of windows of one length.
struct SpectraSums {
    amp: Option<(AmplitudeSpectrumPlan, Vec<f64>)>,
    welch: Option<(WelchPlan, Vec<f64>, usize)>,
    sk: Option<(SpectralKurtosisPlan, Vec<f64>)>,
    env: Vec<f64>,
    env_df: f64,
    count: usize,
}

impl SpectraSums {
    fn new(len: usize, fs: f64) -> Self {
        let seg = len.min(WELCH_SEGMENT);
        SpectraSums {
            amp: AmplitudeSpectrumPlan::new(len, fs, WindowKind::Hann)
                .ok()
                .map(|p| (p, Vec::new())),
            welch: WelchPlan::new(seg, fs).ok().map(|p| (p, Vec::new(), seg)),
            sk: SpectralKurtosisPlan::new(SK_FRAME, fs)
                .ok()
                .map(|p| (p, Vec::new())),
            env: Vec::new(),
            env_df: f64::NAN,
            count: 0,
        }
    }

    fn add(&mut self, x: &[f64], a: &Analysis) -> Result<(), FeatureError> {
        fn acc(sum: &mut Vec<f64>, v: &[f64]) {
            if sum.len() != v.len() {
                sum.clear();
                sum.resize(v.len(), 0.0);
            }
            for (s, x) in sum.iter_mut().zip(v) {
                *s += x;
            }
        }
        if let Some((p, s)) = &mut self.amp {
            acc(s, p.process(x)?);
        }
        if let Some((p, s, _)) = &mut self.welch {
            acc(s, p.process(x)?);
        }
        if let Some((p, s)) = &mut self.sk {
            match p.process(x) {
                Ok(v) => acc(s, v),
                Err(_) => self.sk = None,
            }
        }
        acc(&mut self.env, &a.envelope_spectrum);
        self.env_df = a.envelope_resolution_hz;
        self.count += 1;
        Ok(())
    }

    fn mean(self) -> Spectra {
        let k = self.count.max(1) as f64;
        let mean = |v: Vec<f64>| v.into_iter().map(|x| x / k).collect::<Vec<f64>>();
        Spectra {
            amplitude_spectrum: self.amp.map(|(p, s)| Spectrum {
                resolution_hz: p.resolution_hz(),
                window: Some("hann"),
                segment_len: None,
                frame_len: None,
                values: mean(s),
            }),
            welch_psd: self.welch.map(|(p, s, seg)| Spectrum {
                resolution_hz: p.resolution_hz(),
                window: None,
                segment_len: Some(seg),
                frame_len: None,
                values: mean(s),
            }),
            spectral_kurtosis: self.sk.map(|(p, s)| Spectrum {
                resolution_hz: p.resolution_hz(),
                window: None,
                segment_len: None,
                frame_len: Some(SK_FRAME),
                values: mean(s),
            }),
            envelope_spectrum: Spectrum {
                resolution_hz: self.env_df,
                window: None,
                segment_len: None,
                frame_len: None,
                values: mean(self.env),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::RecordSource;

    fn record(n: usize) -> Record {
        let mut s = 7u64;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (i as f64 * 0.37).sin() + 0.3 * ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect();
        Record::new(x, RecordMeta::new(10_000.0, "x"))
    }

    #[test]
    fn windows_give_the_whole_records_time_features_and_mean_spectral_ones() {
        let r = record(40_000);
        let opts = SourceOptions {
            config: FeatureConfig::default(),
            window: Some((8192, 4096)),
            spectra: true,
        };
        let mut open = || -> Result<Box<dyn SampleSource + Send>, ReadError> {
            Ok(Box::new(RecordSource::new(r.clone())))
        };
        let f = features_of_source(None, &mut open, &opts).unwrap();
        let whole = TimeFeatures::compute(&r.samples).unwrap();
        assert_eq!(f.analysis.time, whole);
        assert_eq!(f.features.get("kurtosis"), Some(whole.kurtosis));
        let w = f.windows.unwrap();
        assert_eq!(
            (w.windows, w.unanalysed_tail_samples),
            (8, 40_000 - 7 * 4096 - 8192)
        );
        let sp = f.spectra.unwrap();
        assert_eq!(sp.envelope_spectrum.values.len(), 8192 / 2 + 1);
        // A short record without a window asked for is analysed whole, as extract does.
        let short = record(5000);
        let mut open = || -> Result<Box<dyn SampleSource + Send>, ReadError> {
            Ok(Box::new(RecordSource::new(short.clone())))
        };
        let opts = SourceOptions {
            window: None,
            ..opts
        };
        let f = features_of_source(None, &mut open, &opts).unwrap();
        let direct = super::super::extract(&short, &FeatureConfig::default()).unwrap();
        assert!(f
            .features
            .values()
            .iter()
            .zip(direct.values())
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        assert!(f.windows.is_none());
    }
}
