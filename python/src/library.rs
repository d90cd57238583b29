//! `feeddiag.SignatureLibrary` (load, info, entries, diagnose, streaming) and
//! `feeddiag.build_library`.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use numpy::{PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

use feeddiag::diagnose::matcher::{Matcher, OperatingPoint};
use feeddiag::diagnose::session::{
    library_session_with, LibraryRequest, Origin, RequestField, SessionError,
};
use feeddiag::diagnose::stream::StreamingDiagnoser;
use feeddiag::documents;
use feeddiag::io::{RecordSource, SampleSource};
use feeddiag::library::{self as lib, BuildOptions, Grid, Shard};
use feeddiag::record::RecordMeta;
use feeddiag::simulate::Quantity;

use crate::analysis::{check_hop, READ_CHUNK};
use crate::record::record_of;
use crate::{chain, detached, err, positive, ser_to_py, shaft_hz, to_py};

/// A signature library: simulated defects passed through the one feature path, read from
/// its file (``feeddiag library build`` or :func:`build_library` writes them), checked
/// whole (checksums, header against its own grid and machine).
#[pyclass(module = "feeddiag", name = "SignatureLibrary", frozen)]
pub struct SignatureLibrary {
    inner: Arc<lib::SignatureLibrary>,
    /// The path as given (the documents' `library`).
    name: String,
    /// The matcher, prepared at the first diagnosis and cloned for each (the clones
    /// share its tables), as `feeddiag serve` prepares it once per library.
    matcher: Arc<OnceLock<Matcher>>,
}

/// The library's prepared matcher (prepared once).
fn matcher_of(
    library: &lib::SignatureLibrary,
    cell: &OnceLock<Matcher>,
) -> Result<Matcher, SessionError> {
    if let Some(m) = cell.get() {
        return Ok(m.clone());
    }
    let m = Matcher::new(library).map_err(|e| SessionError::Match {
        field: None,
        origin: Origin::Given,
        source: e,
    })?;
    Ok(cell.get_or_init(|| m).clone())
}

/// What a caller asks, in the binding's keyword arguments.
#[derive(Debug, Clone, Copy)]
struct Asked {
    speed_rad_s: Option<f64>,
    rpm: Option<f64>,
    freq_hz: Option<f64>,
    force_n: Option<f64>,
    quantity: Option<Quantity>,
    window_s: Option<f64>,
    hop_s: Option<f64>,
    sample_rate_hz: Option<f64>,
}

impl Asked {
    fn request(&self) -> PyResult<LibraryRequest> {
        if let Some(w) = self.window_s {
            positive("window_s", Some(w))?;
            check_hop(w, self.hop_s)?;
        }
        positive("hop_s", self.hop_s)?;
        Ok(LibraryRequest {
            shaft_speed_hz: shaft_hz(self.speed_rad_s, self.rpm)?,
            excitation_hz: positive("freq_hz", self.freq_hz)?,
            force_n: positive("force_n", self.force_n)?,
            quantity: self.quantity,
            window_s: self.window_s,
            hop_s: self.hop_s,
        })
    }

    /// The keyword argument of a request field, and its value if given.
    fn arg_of(&self, field: RequestField) -> (&'static str, Option<f64>) {
        match field {
            RequestField::Speed => match (self.rpm, self.speed_rad_s) {
                (Some(r), _) => ("rpm", Some(r)),
                (None, w) => ("speed_rad_s", w),
            },
            RequestField::Excitation => ("freq_hz", self.freq_hz),
            RequestField::Force => ("force_n", self.force_n),
            RequestField::Quantity => ("quantity", None),
            RequestField::SampleRate => ("sample_rate_hz", self.sample_rate_hz),
            RequestField::Window => ("window_s", self.window_s),
        }
    }

    /// A set-up refusal in the binding's words (the command line words the same refusals
    /// in flags).
    fn refusal(&self, e: SessionError, library: &str, meta: &RecordMeta, source: &str) -> PyErr {
        match e {
            SessionError::NotPositive { field, value } => err(format!(
                "{}={value} (expected a finite value > 0)",
                self.arg_of(field).0
            )),
            SessionError::Incomplete { .. } => err(format!(
                "'{source}': the operating point is incomplete (its metadata lacks it; expected speed_rad_s= or rpm=, freq_hz= and force_n=)"
            )),
            SessionError::SampleRate { library: l, .. } => err(format!(
                "'{source}': sampled at {} Hz: the library's entries are at {l} Hz (resample, or use a library built at this rate)",
                meta.sample_rate_hz
            )),
            SessionError::Window { got, library: l } => err(format!(
                "window_s={got}: the library's entries are windows of {l} s"
            )),
            SessionError::Match {
                field: None,
                source: m,
                ..
            } => err(format!("library '{library}': {}", chain(&m))),
            SessionError::Match {
                field: Some(field),
                origin,
                source: m,
            } => {
                let origin = match (field, origin) {
                    (RequestField::Quantity, Origin::Given) => format!("'{source}': quantity"),
                    (RequestField::Quantity, Origin::Metadata) => format!(
                        "'{source}': the quantity of its units (quantity= to state it)"
                    ),
                    (f, Origin::Given) => {
                        let (arg, given) = self.arg_of(f);
                        match given {
                            Some(v) => format!("'{source}': {arg}={v}"),
                            None => format!("'{source}': {arg}"),
                        }
                    }
                    (f, Origin::Metadata) => format!(
                        "'{source}': the operating point of its metadata ({}= to override)",
                        self.arg_of(f).0
                    ),
                };
                err(format!("{origin}: {}", chain(&m)))
            }
            SessionError::Stream(s) => err(format!("'{source}': {}", chain(&s))),
        }
    }
}

fn quantity_of(q: Option<&str>) -> PyResult<Option<Quantity>> {
    q.map(|s| {
        s.parse::<Quantity>()
            .map_err(|e| err(format!("quantity: {e}")))
    })
    .transpose()
}

#[pymethods]
impl SignatureLibrary {
    /// Read and check a library file; a truncated, altered or foreign file raises
    /// :class:`Error` saying which.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let name = path.display().to_string();
        let inner = detached(py, move || {
            lib::SignatureLibrary::load(&path).map_err(|e| err(chain(&e)))
        })?;
        Ok(SignatureLibrary {
            inner: Arc::new(inner),
            name,
            matcher: Arc::new(OnceLock::new()),
        })
    }

    /// The description ``feeddiag library info --json`` prints (format, versions,
    /// entries, checksums, grid, features, machine, ``whole``, ``complete``).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let ctx = documents::LibraryInfoContext {
            file: &self.name,
            size_bytes: self.inner.size_bytes(),
            problem: None,
            complete: self.inner.is_complete(),
        };
        to_py(py, &documents::library_info(&ctx, self.inner.header()))
    }

    /// The path the library was loaded from.
    #[getter]
    fn path(&self) -> String {
        self.name.clone()
    }

    /// The stored features' names, in the order of every entry's ``features``.
    #[getter]
    fn feature_names(&self) -> Vec<String> {
        self.inner.header().features.names.clone()
    }

    /// Every entry as a dict with the keys of the file's entry lines: ``index``,
    /// ``shape``, ``depth_mm``, ``length_mm``, ``width_mm``, ``speed_rad_s``,
    /// ``excitation_hz``, ``force_n``, ``quantity``, ``noise_seed``, ``features`` (a list
    /// in :attr:`feature_names` order, ``None`` where undefined) and ``resonances``.
    /// ``pandas.DataFrame(lib.entries())`` is the file's table.
    fn entries<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for e in self.inner.iter() {
            let d = PyDict::new(py);
            let i = &e.inputs;
            d.set_item("index", i.index)?;
            d.set_item("shape", ser_to_py(py, &i.shape)?)?;
            d.set_item("depth_mm", i.depth_mm)?;
            d.set_item("length_mm", i.length_mm)?;
            d.set_item("width_mm", i.width_mm)?;
            d.set_item("speed_rad_s", i.speed_rad_s)?;
            d.set_item("excitation_hz", i.excitation_hz)?;
            d.set_item("force_n", i.force_n)?;
            d.set_item("quantity", i.quantity.name())?;
            d.set_item("noise_seed", e.noise_seed)?;
            let f: Vec<Option<f64>> = e
                .features
                .values()
                .iter()
                .map(|v| v.is_finite().then_some(*v))
                .collect();
            d.set_item("features", f)?;
            d.set_item("resonances", ser_to_py(py, &e.resonances)?)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The entries' features as a 2-D float64 array (entries × :attr:`feature_names`),
    /// NaN where undefined.
    fn features_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.len();
        let k = self.inner.header().features.names.len();
        let mut flat = Vec::with_capacity(n * k);
        for e in self.inner.iter() {
            let v = e.features.values();
            if v.len() != k {
                return Err(crate::InternalError::new_err(format!(
                    "entry {} has {} features, the header {k}",
                    e.inputs.index,
                    v.len()
                )));
            }
            flat.extend_from_slice(v);
        }
        let a = numpy::PyArray1::from_vec(py, flat);
        a.reshape([n, k])
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "SignatureLibrary({:?}, {} entries, {} features)",
            self.name,
            self.inner.len(),
            self.inner.header().features.names.len()
        )
    }

    /// Diagnose a record against the library, as ``feeddiag diagnose FILE --library LIB
    /// --json`` (the same dict): ``defect``, ``shape``, ``length_mm`` and ``depth_mm``
    /// (``estimate``, ``low``, ``high``; depth ``saturated``), ``match_quality``,
    /// ``shape_share``, ``no_match``, ``statistic``, ``nearest``, ``estimate_basis``,
    /// every window and the ``summary``.
    ///
    /// The operating point is the record's metadata (an MCAP file carries it) unless
    /// ``speed_rad_s``/``rpm``, ``freq_hz``, ``force_n`` give it; ``quantity``
    /// (``displacement``, ``velocity``, ``acceleration``) when the record's units do not
    /// say. ``record``: a :class:`Record`, or an array of samples with
    /// ``sample_rate_hz``.
    #[pyo3(signature = (record, sample_rate_hz = None, speed_rad_s = None, freq_hz = None, force_n = None, quantity = None, *, rpm = None, window_s = None, hop_s = None))]
    #[allow(clippy::too_many_arguments)]
    fn diagnose<'py>(
        &self,
        py: Python<'py>,
        record: &Bound<'py, PyAny>,
        sample_rate_hz: Option<f64>,
        speed_rad_s: Option<f64>,
        freq_hz: Option<f64>,
        force_n: Option<f64>,
        quantity: Option<&str>,
        rpm: Option<f64>,
        window_s: Option<f64>,
        hop_s: Option<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rec = record_of(py, record, sample_rate_hz)?;
        let asked = Asked {
            speed_rad_s,
            rpm,
            freq_hz,
            force_n,
            quantity: quantity_of(quantity)?,
            window_s,
            hop_s,
            sample_rate_hz,
        };
        let request = asked.request()?;
        let library = Arc::clone(&self.inner);
        let cell = Arc::clone(&self.matcher);
        let name = self.name.clone();
        let doc = detached(py, move || {
            let mut src = RecordSource::new(rec);
            let meta = src.meta().clone();
            let source = meta.source.clone();
            let s = matcher_of(&library, &cell)
                .and_then(|m| library_session_with(&library, m, &request, &meta, &source))
                .map_err(|e| asked.refusal(e, &name, &meta, &source))?;
            let (mut diag, op, mut warnings) = (s.diagnoser, s.operating_point, s.warnings);
            let stream = |e: feeddiag::diagnose::stream::StreamError| {
                err(format!("'{source}': {}", chain(&e)))
            };
            let mut windows: Vec<Value> = Vec::new();
            let mut buf = Vec::with_capacity(READ_CHUNK);
            loop {
                buf.clear();
                if src
                    .read_chunk(&mut buf, READ_CHUNK)
                    .map_err(|e| err(chain(&e)))?
                    == 0
                {
                    break;
                }
                let reports = diag.push(&buf).map_err(stream)?;
                windows.extend(reports.iter().map(documents::library_window));
            }
            let reports = diag.finish().map_err(stream)?;
            windows.extend(reports.iter().map(documents::library_window));
            let summary = diag.summary();
            warnings.extend(src.warnings().iter().cloned());
            warnings.extend(summary.notes.iter().cloned());
            let ctx = documents::LibraryDiagnosisContext {
                file: &source,
                library: &name,
                operating_point: &op,
                sample_rate_hz: meta.sample_rate_hz,
                warnings: &warnings,
            };
            documents::library_diagnosis(&ctx, &summary, windows)
                .ok_or_else(|| crate::InternalError::new_err("a finished stream without a window"))
        })?;
        to_py(py, &doc)
    }

    /// A streaming diagnosis against the library, as ``feeddiag stream --library``:
    /// :meth:`LibraryStream.push` takes chunks of samples (any length) and returns the
    /// windows they complete, :meth:`LibraryStream.finish` the summary. The samples are at
    /// ``sample_rate_hz`` (the library's); the operating point is given here (a stream
    /// carries no metadata), the quantity too unless it is the library's;
    /// ``start_time_s`` is the time of the first sample (the windows' ``start_time_s``).
    #[pyo3(signature = (sample_rate_hz, speed_rad_s = None, freq_hz = None, force_n = None, quantity = None, window_s = None, hop_s = None, *, rpm = None, start_time_s = 0.0))]
    #[allow(clippy::too_many_arguments)]
    fn streaming(
        &self,
        py: Python<'_>,
        sample_rate_hz: f64,
        speed_rad_s: Option<f64>,
        freq_hz: Option<f64>,
        force_n: Option<f64>,
        quantity: Option<&str>,
        window_s: Option<f64>,
        hop_s: Option<f64>,
        rpm: Option<f64>,
        start_time_s: f64,
    ) -> PyResult<LibraryStream> {
        if !start_time_s.is_finite() {
            return Err(err(format!(
                "start_time_s={start_time_s} (expected a finite time)"
            )));
        }
        let Some(fs) = positive("sample_rate_hz", Some(sample_rate_hz))? else {
            return Err(err("sample_rate_hz: needed"));
        };
        let asked = Asked {
            speed_rad_s,
            rpm,
            freq_hz,
            force_n,
            quantity: quantity_of(quantity)?,
            window_s,
            hop_s,
            sample_rate_hz: Some(fs),
        };
        let request = asked.request()?;
        let library = Arc::clone(&self.inner);
        let cell = Arc::clone(&self.matcher);
        let name = self.name.clone();
        detached(py, move || {
            let mut meta = RecordMeta::new(fs, "x");
            meta.source = "stream".into();
            meta.start_time_s = start_time_s;
            let s = matcher_of(&library, &cell)
                .and_then(|m| library_session_with(&library, m, &request, &meta, "stream"))
                .map_err(|e| asked.refusal(e, &name, &meta, "stream"))?;
            Ok(LibraryStream {
                diag: s.diagnoser,
                op: s.operating_point,
                warnings: s.warnings,
                sample_rate_hz: fs,
                finished: None,
                buf: Vec::new(),
            })
        })
    }
}

/// A streaming library diagnosis (:meth:`SignatureLibrary.streaming`).
#[pyclass(module = "feeddiag", name = "LibraryStream")]
pub struct LibraryStream {
    diag: StreamingDiagnoser<Matcher>,
    op: OperatingPoint,
    warnings: Vec<String>,
    sample_rate_hz: f64,
    /// The summary, once finished.
    finished: Option<Value>,
    /// The chunk being pushed (kept: no allocation per push).
    buf: Vec<f64>,
}

impl LibraryStream {
    fn summary_doc(&self) -> Value {
        let s = self.diag.summary();
        let mut w = self.warnings.clone();
        w.extend(s.notes.iter().cloned());
        let mut doc = documents::library_summary(&s, self.sample_rate_hz, &self.op, &w);
        doc["complete"] = Value::Bool(true);
        doc
    }
}

#[pymethods]
impl LibraryStream {
    /// Push a chunk of samples (a 1-D array-like of any length); returns the windows it
    /// completed, each the dict of a ``feeddiag stream --library`` line (``estimate``,
    /// ``running``, ``combined``, ...). The windows do not depend on the chunking.
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        samples: numpy::PyArrayLike1<'py, f64, numpy::AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyList>> {
        if self.finished.is_some() {
            return Err(err("push: the stream was finished"));
        }
        self.buf.clear();
        match samples.as_slice() {
            Ok(s) => self.buf.extend_from_slice(s),
            Err(_) => self.buf.extend(samples.as_array().iter().copied()),
        }
        let (diag, buf) = (&mut self.diag, &self.buf);
        let docs = detached(py, || {
            let mut docs = Vec::new();
            diag.push_with(buf, |r| docs.push(documents::library_window(&r)))
                .map_err(|e| err(format!("'stream': {}", chain(&e))))?;
            Ok(docs)
        })?;
        let out = PyList::empty(py);
        for d in &docs {
            out.append(to_py(py, d)?)?;
        }
        Ok(out)
    }

    /// End the stream and return its summary (the dict of the ``"type": "summary"`` line
    /// of ``feeddiag stream --library``). A stream shorter than one window is diagnosed
    /// whole here: with ``windows=True`` the call returns ``(windows, summary)``, the
    /// windows that finishing completed first. Calling it again returns the same summary.
    #[pyo3(signature = (*, windows = false))]
    fn finish<'py>(&mut self, py: Python<'py>, windows: bool) -> PyResult<Bound<'py, PyAny>> {
        let mut last = Vec::new();
        if self.finished.is_none() {
            let diag = &mut self.diag;
            last = detached(py, || {
                let r = diag
                    .finish()
                    .map_err(|e| err(format!("'stream': {}", chain(&e))))?;
                Ok(r.iter().map(documents::library_window).collect::<Vec<_>>())
            })?;
            self.finished = Some(self.summary_doc());
        }
        let summary = to_py(py, self.finished.as_ref().unwrap_or(&Value::Null))?;
        if !windows {
            return Ok(summary);
        }
        let l = PyList::empty(py);
        for d in &last {
            l.append(to_py(py, d)?)?;
        }
        Ok((l, summary).into_pyobject(py)?.into_any())
    }

    /// The running summary so far (as :meth:`finish` would give it, without ending the
    /// stream).
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.finished {
            Some(s) => to_py(py, s),
            None => to_py(py, &self.summary_doc()),
        }
    }

    /// Samples pushed so far.
    #[getter]
    fn samples_pushed(&self) -> u64 {
        self.diag.samples_pushed()
    }

    /// Window length, samples.
    #[getter]
    fn window_samples(&self) -> usize {
        self.diag.window_len()
    }

    /// Hop between windows, samples.
    #[getter]
    fn hop_samples(&self) -> usize {
        self.diag.hop()
    }

    /// The operating point matched at (``speed_rad_s``, ``excitation_hz``, ``force_n``,
    /// ``quantity``).
    #[getter]
    fn operating_point<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        ser_to_py(py, &self.op)
    }

    /// The set-up's warnings (a quantity assumed, ...).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }
}

/// Whether `a` and `b` name the same file (the same inode where both exist).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

fn refuse_same(out: &Path, input: &Path, what: &str) -> PyResult<()> {
    if same_file(out, input) {
        return Err(err(format!(
            "out_path '{}' is the {what} '{}': writing it would destroy what is being read (choose another output)",
            out.display(),
            input.display()
        )));
    }
    Ok(())
}

/// Most worker threads a build starts (the command line's limit).
const MAX_THREADS: usize = 1024;

/// Build a signature library (or one shard of it) from a grid spec, as ``feeddiag
/// library build GRID -o OUT`` — the same bytes. The GIL is released while it works
/// (other Python threads run); ``progress(done, total)``, if given, is called with grid
/// points finished and to do, at the start and after every cell (from the worker
/// threads, holding the GIL while it runs; an exception it raises is re-raised when the
/// build ends). ``threads``: worker threads (default all cores); ``shard``: ``"K/N"`` or
/// ``(K, N)``; ``resume``: continue an interrupted build from ``OUT.journal``. Returns
/// the build report (``entries``, ``cells``, ``cells_resumed``, ``elapsed_s``, ...).
#[pyfunction]
#[pyo3(signature = (grid_path, out_path, threads = None, shard = None, resume = false, progress = None))]
pub fn build_library<'py>(
    py: Python<'py>,
    grid_path: PathBuf,
    out_path: PathBuf,
    threads: Option<usize>,
    shard: Option<&Bound<'py, PyAny>>,
    resume: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let shard = match shard {
        None => Shard::WHOLE,
        Some(s) if s.is_none() => Shard::WHOLE,
        Some(s) => {
            let text = if let Ok(t) = s.extract::<String>() {
                t
            } else if let Ok((k, n)) = s.extract::<(i64, i64)>() {
                format!("{k}/{n}")
            } else {
                return Err(err("shard: expected 'K/N' or a tuple (K, N)"));
            };
            text.parse::<Shard>()
                .map_err(|e| err(format!("shard: {}", chain(&e))))?
        }
    };
    if let Some(n) = threads.filter(|n| !(1..=MAX_THREADS).contains(n)) {
        return Err(err(format!("threads={n}: expected 1 to {MAX_THREADS}")));
    }
    if let Some(cb) = &progress {
        if !cb.bind(py).is_callable() {
            return Err(err("progress: expected a callable progress(done, total)"));
        }
    }
    let report = detached(py, move || {
        refuse_same(&out_path, &grid_path, "grid")?;
        let grid = Grid::load(&grid_path).map_err(|e| err(chain(&e)))?;
        let machine = grid_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default()
            .join(&grid.spec.machine);
        refuse_same(&out_path, &machine, "machine of the grid")?;
        let journal = lib::journal::journal_path(&out_path);
        if same_file(&journal, &grid_path) {
            return Err(err(format!(
                "the journal '{}' is the grid '{}' (choose another output)",
                journal.display(),
                grid_path.display()
            )));
        }
        let failed: Mutex<Option<PyErr>> = Mutex::new(None);
        let report_progress = |done: usize, total: usize| {
            let Some(cb) = &progress else { return };
            if failed.lock().map(|f| f.is_some()).unwrap_or(true) {
                return;
            }
            Python::attach(|py| {
                if let Err(e) = cb.call1(py, (done, total)) {
                    if let Ok(mut f) = failed.lock() {
                        f.get_or_insert(e);
                    }
                }
            });
        };
        let options = BuildOptions {
            shard,
            resume,
            threads,
        };
        let report =
            lib::build_library(&grid, &out_path, &options, &report_progress).map_err(|e| {
                if e.is_internal() {
                    crate::InternalError::new_err(chain(&e))
                } else {
                    err(chain(&e))
                }
            })?;
        if let Some(e) = failed.lock().ok().and_then(|mut f| f.take()) {
            return Err(e);
        }
        serde_json::to_value(&report).map_err(|e| crate::InternalError::new_err(e.to_string()))
    })?;
    to_py(py, &report)
}
