//! `feeddiag.Record`, `feeddiag.read_record` and the conversion of Python samples (a
//! `Record` or any 1-D array-like) into the engine's [`feeddiag::record::Record`].

use std::path::PathBuf;

use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use feeddiag::io::ReadOptions;
use feeddiag::record::{Excitation, Record as EngineRecord, RecordMeta, Units};

use crate::{detached, err, positive, ser_to_py, shaft_hz};

/// Samples of one channel with their metadata, as the engine's readers and the model give
/// them.
///
/// `samples` is a numpy float64 array (the record's own: the engine's buffer handed to
/// numpy without a copy); the metadata travels with it. Build one from your own samples
/// with ``Record(samples, sample_rate_hz, units="m", ...)``, read one with
/// :func:`read_record`, simulate one with :func:`simulate`.
#[pyclass(module = "feeddiag", name = "Record")]
pub struct Record {
    samples: Py<PyArray1<f64>>,
    meta: RecordMeta,
}

impl Record {
    /// Wrap an engine record (its samples become the numpy array without a copy).
    pub(crate) fn from_engine(py: Python<'_>, r: EngineRecord) -> Self {
        let EngineRecord { samples, meta } = r;
        Record {
            samples: PyArray1::from_vec(py, samples).unbind(),
            meta,
        }
    }

    /// The engine record (a copy of the samples: Python may change the array later).
    pub(crate) fn to_engine(&self, py: Python<'_>) -> PyResult<EngineRecord> {
        let a = self.samples.bind(py);
        let samples = match a.try_readonly() {
            Ok(ro) => ro.as_array().iter().copied().collect(),
            Err(e) => return Err(err(format!("Record.samples: {e}"))),
        };
        Ok(EngineRecord::new(samples, self.meta.clone()))
    }
}

/// Units from a symbol as the files write them (`m`, `m/s`, `m/s^2`, `g`, `1`, ...).
fn units_of(s: &str) -> Units {
    Units::from_symbol(s)
}

#[pymethods]
impl Record {
    /// A record of your own samples (a DAQ's, a file feeddiag does not read).
    ///
    /// ``units``: ``"m"``, ``"m/s"``, ``"m/s^2"``, ``"g"`` or ``"1"`` (unknown);
    /// ``speed_rad_s`` or ``rpm``: the shaft (motor) speed; ``excitation_hz`` and
    /// ``force_n``: the harmonic excitation, if any (a library diagnosis takes its
    /// operating point from them).
    #[new]
    #[pyo3(signature = (samples, sample_rate_hz, *, units = "1", channel = "x", speed_rad_s = None, rpm = None, excitation_hz = None, force_n = None, source = "array", start_time_s = 0.0, attributes = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        samples: PyArrayLike1<'_, f64, AllowTypeChange>,
        sample_rate_hz: f64,
        units: &str,
        channel: &str,
        speed_rad_s: Option<f64>,
        rpm: Option<f64>,
        excitation_hz: Option<f64>,
        force_n: Option<f64>,
        source: &str,
        start_time_s: f64,
        attributes: Option<std::collections::BTreeMap<String, String>>,
    ) -> PyResult<Self> {
        let mut meta = RecordMeta::new(sample_rate_hz, channel);
        meta.units = units_of(units);
        meta.shaft_speed_hz = shaft_hz(speed_rad_s, rpm)?;
        meta.excitation =
            match (
                positive("excitation_hz", excitation_hz)?,
                positive("force_n", force_n)?,
            ) {
                (Some(f), Some(n)) => Some(Excitation {
                    frequency_hz: f,
                    force_n: n,
                }),
                (None, None) => None,
                _ => return Err(err(
                    "excitation_hz and force_n: give both (the excitation F0·sin(2πft)) or neither",
                )),
            };
        meta.source = source.to_string();
        if !start_time_s.is_finite() {
            return Err(err(format!(
                "start_time_s={start_time_s} (expected a finite time)"
            )));
        }
        meta.start_time_s = start_time_s;
        meta.attributes = attributes.unwrap_or_default();
        let x: Vec<f64> = samples.as_array().iter().copied().collect();
        let r = EngineRecord::new(x, meta);
        r.validate().map_err(err)?;
        Ok(Record::from_engine(py, r))
    }

    /// The samples: a numpy float64 array.
    #[getter]
    fn samples(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.samples.clone_ref(py)
    }

    /// Sample rate, Hz.
    #[getter]
    fn sample_rate_hz(&self) -> f64 {
        self.meta.sample_rate_hz
    }

    /// Unit symbol of the samples (``m``, ``m/s``, ``m/s^2``, ``g``; ``1`` when unknown).
    #[getter]
    fn units(&self) -> String {
        self.meta.units.symbol().to_string()
    }

    /// Channel name (``DE``, ``x``, ``/vibration/x`` ...).
    #[getter]
    fn channel(&self) -> String {
        self.meta.channel.clone()
    }

    /// Where the samples came from (the path, ``simulation``, ``array``).
    #[getter]
    fn source(&self) -> String {
        self.meta.source.clone()
    }

    /// Shaft (motor) speed, Hz, if known.
    #[getter]
    fn shaft_speed_hz(&self) -> Option<f64> {
        self.meta.shaft_speed_hz
    }

    /// Duration covered by the samples, s.
    #[getter]
    fn duration_s(&self, py: Python<'_>) -> f64 {
        self.samples.bind(py).len() as f64 / self.meta.sample_rate_hz
    }

    /// The metadata as a dict: ``sample_rate_hz``, ``channel``, ``units`` (the engine's
    /// name: ``metre``, ``metre_per_second`` ...), ``shaft_speed_hz``, ``excitation``
    /// (``frequency_hz``, ``force_n``), ``source``, ``start_time_s``, ``attributes``
    /// (what the file or the model adds: ``machine``, ``sensor``, ``defects`` ...) and
    /// ``warnings`` (what the reader noticed).
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let d = ser_to_py(py, &self.meta)?;
        let d = d.cast_into::<PyDict>()?;
        if !d.contains("attributes")? {
            d.set_item("attributes", PyDict::new(py))?;
        }
        if !d.contains("warnings")? {
            d.set_item("warnings", pyo3::types::PyList::empty(py))?;
        }
        Ok(d.into_any())
    }

    /// Write the record to ``path``; the extension picks the format (``.mcap``, ``.wav``,
    /// ``.csv``). Atomic: a temporary file renamed into place. Every sample is kept bit for
    /// bit.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let r = self.to_engine(py)?;
        detached(py, move || {
            feeddiag::io::write_record(&path, &r).map_err(|e| err(crate::chain(&e)))
        })
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.samples.bind(py).len()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Record({} samples at {} Hz, {}, channel {:?}, source {:?})",
            self.samples.bind(py).len(),
            self.meta.sample_rate_hz,
            self.meta.units.symbol(),
            self.meta.channel,
            self.meta.source
        )
    }
}

/// Read one channel of a recording into a :class:`Record` (MAT v5, WAV, CSV, MCAP; the
/// format from the extension or the content), as ``feeddiag`` reads it for every command.
///
/// ``channel``: ``DE``/``FE``/``BA`` (CWRU), a CSV column, an MCAP channel;
/// ``topic`` and ``field``: MCAP's; ``sample_rate_hz``: for files that carry none (CWRU
/// MAT, a CSV without a rate), or to override the file's (with a warning).
#[pyfunction]
#[pyo3(signature = (path, channel = None, topic = None, *, field = None, sample_rate_hz = None))]
pub fn read_record(
    py: Python<'_>,
    path: PathBuf,
    channel: Option<String>,
    topic: Option<String>,
    field: Option<String>,
    sample_rate_hz: Option<f64>,
) -> PyResult<Record> {
    let opts = ReadOptions {
        channel,
        sample_rate_hz: positive("sample_rate_hz", sample_rate_hz)?,
        topic,
        field,
    };
    let r = detached(py, move || {
        feeddiag::io::read_record(&path, &opts).map_err(|e| err(crate::chain(&e)))
    })?;
    Ok(Record::from_engine(py, r))
}

/// A record from a :class:`Record`, or from an array of samples at `sample_rate_hz`
/// (metadata otherwise unknown; its source is `array`).
pub(crate) fn record_of(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    sample_rate_hz: Option<f64>,
) -> PyResult<EngineRecord> {
    if let Ok(r) = obj.cast::<Record>() {
        let r = r.borrow();
        if let Some(fs) = sample_rate_hz {
            if fs != r.meta.sample_rate_hz {
                return Err(err(format!(
                    "sample_rate_hz={fs}: the record carries its own rate ({} Hz); build a Record with another rate to override it",
                    r.meta.sample_rate_hz
                )));
            }
        }
        let rec = r.to_engine(py)?;
        rec.validate().map_err(err)?;
        return Ok(rec);
    }
    let arr: PyArrayLike1<'_, f64, AllowTypeChange> = obj.extract().map_err(|_| {
        err(format!(
            "expected a feeddiag.Record or a 1-D array of samples, got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "an object".into())
        ))
    })?;
    let Some(fs) = positive("sample_rate_hz", sample_rate_hz)? else {
        return Err(err(
            "sample_rate_hz: needed with an array of samples (a Record carries its own)",
        ));
    };
    let mut meta = RecordMeta::new(fs, "x");
    meta.source = "array".into();
    let rec = EngineRecord::new(arr.as_array().iter().copied().collect(), meta);
    rec.validate().map_err(err)?;
    Ok(rec)
}
