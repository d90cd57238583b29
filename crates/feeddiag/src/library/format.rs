//! The library file: JSON Lines, readable without feeddiag.
//!
//! Line 1 is the [`Header`]: `format` (`feeddiag-signature-library`), `format_version`,
//! `engine_version`, `entries` (how many lines follow), `entries_crc32` (CRC-32 of the
//! bytes of those lines, newlines included: the "whole" marker), the grid size, the
//! shard (`null` for a whole library), the window, the feature configuration and schema
//! (names and units), the grid spec and the full machine. Every following line is one
//! entry: a grid point's inputs, its features (values in schema order, `null` where
//! undefined) and its cell's resonances. Entries are in grid order (ascending `index`).
//! Floats are written by serde_json's shortest round-trip formatting, so the bytes are a
//! function of the values.
//!
//! With pandas: `pd.read_json(path, lines=True).iloc[1:]` gives the entries and
//! `json.loads(open(path).readline())["features"]["names"]` their feature names; with
//! jq: `head -1 LIB | jq .features.names`, `tail -n +2 LIB | jq -c '[.shape, .depth_mm]'`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::shard::Shard;
use super::spec::{DefectShape, Grid, GridSpec};
use super::LibraryError;
use crate::features::{
    FeatureConfig, FeatureError, FeatureExtractor, FeatureSchema, FeatureVector,
};
use crate::machine::Machine;
use crate::response::{Resonance, ResonanceKind};
use crate::simulate::Quantity;

/// The `format` field of every library header.
pub const FORMAT: &str = "feeddiag-signature-library";
/// The format version this engine reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// The order of the grid axes, as stated in every header.
pub const GRID_ORDER: &str =
    "shape, depth_mm, length_mm, width_mm, speed_rad_s, excitation_hz, force_n";

/// The first line of a library file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// feeddiag version that built the entries.
    pub engine_version: String,
    /// Entry lines that follow.
    pub entries: usize,
    /// CRC-32 (IEEE) of the entry lines' bytes, newlines included, as 8 hex digits.
    pub entries_crc32: String,
    /// Points of the whole grid.
    pub grid_points: usize,
    /// Cells (defect × speed) of the whole grid.
    pub grid_cells: usize,
    /// The shard these entries are, `None` for a whole library.
    pub shard: Option<Shard>,
    /// Order of the grid axes (the last varies fastest).
    pub grid_order: String,
    /// Sample rate of every simulated record, Hz.
    pub sample_rate_hz: f64,
    /// Samples per record: the features are of windows of this length.
    pub window_samples: usize,
    /// Output quantity of every record.
    pub quantity: Quantity,
    /// Unit symbol of the records' samples (`m`, `m/s`, `m/s^2`).
    pub units: String,
    /// The feature configuration used (the machine's support bearing).
    pub feature_config: FeatureConfig,
    /// Names and units of the features stored in each entry, in order.
    pub features: FeatureSchema,
    /// The grid spec as written.
    pub grid: GridSpec,
    /// The machine, in full.
    pub machine: Machine,
    /// CRC-32 (IEEE) of this header line as written without this field, as 8 hex digits:
    /// with `entries_crc32`, every byte of the file is checked. Absent in libraries
    /// written before it was introduced (still read: their header is then checked for
    /// consistency with its grid and machine only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub header_crc32: Option<String>,
}

impl Header {
    /// The header of a library of `grid` with feature schema `features`; `entries` and
    /// `entries_crc32` are filled in when the file is written.
    pub fn for_grid(grid: &Grid, features: FeatureSchema, shard: Option<Shard>) -> Self {
        let quantity = grid.spec.simulation.quantity;
        Header {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            engine_version: env!("CARGO_PKG_VERSION").into(),
            entries: 0,
            entries_crc32: String::new(),
            grid_points: grid.point_count(),
            grid_cells: grid.cell_count(),
            shard: shard.filter(|s| !s.is_whole()),
            grid_order: GRID_ORDER.into(),
            sample_rate_hz: grid.spec.simulation.sample_rate_hz,
            window_samples: grid.window_samples(),
            quantity,
            units: quantity.units().symbol().to_string(),
            feature_config: grid.feature_config(),
            features,
            grid: grid.spec.clone(),
            machine: grid.machine.clone(),
            header_crc32: None,
        }
    }

    /// The header with the parts that differ between shards of one build blanked: two
    /// files can be merged when these are equal.
    pub fn identity(&self) -> Header {
        Header {
            entries: 0,
            entries_crc32: String::new(),
            shard: None,
            header_crc32: None,
            ..self.clone()
        }
    }
}

/// A resonance of a cell's amplitude–frequency curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResonanceSummary {
    /// Excitation frequency, Hz.
    pub frequency_hz: f64,
    /// Type; `fault_induced` is the paper's abnormal resonance.
    pub kind: ResonanceKind,
    /// RMS of x there, m.
    pub rms_m: f64,
    /// RMS of the healthy curve there, m, for a defect.
    pub healthy_rms_m: Option<f64>,
    /// Half-power width, Hz, where the curve falls that far on both sides.
    pub half_power_width_hz: Option<f64>,
}

impl From<&Resonance> for ResonanceSummary {
    fn from(r: &Resonance) -> Self {
        ResonanceSummary {
            frequency_hz: r.frequency_hz,
            kind: r.kind,
            rms_m: r.rms_m,
            healthy_rms_m: r.healthy_rms_m,
            half_power_width_hz: r.half_power_width_hz,
        }
    }
}

/// What a grid point is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Position in grid order.
    pub index: usize,
    /// Defect shape (`none`: healthy, dimensions 0).
    pub shape: DefectShape,
    /// Depth H_d, mm.
    pub depth_mm: f64,
    /// Length L, mm.
    pub length_mm: f64,
    /// Width B, mm.
    pub width_mm: f64,
    /// Motor speed ω_n, rad/s.
    pub speed_rad_s: f64,
    /// Excitation frequency f, Hz.
    pub excitation_hz: f64,
    /// Excitation amplitude F0, N.
    pub force_n: f64,
    /// Output quantity of the record.
    pub quantity: Quantity,
}

/// One entry line as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntryLine {
    /// Position in grid order.
    pub index: usize,
    /// Defect shape.
    pub shape: DefectShape,
    /// Depth H_d, mm.
    pub depth_mm: f64,
    /// Length L, mm.
    pub length_mm: f64,
    /// Width B, mm.
    pub width_mm: f64,
    /// Motor speed ω_n, rad/s.
    pub speed_rad_s: f64,
    /// Excitation frequency f, Hz.
    pub excitation_hz: f64,
    /// Excitation amplitude F0, N.
    pub force_n: f64,
    /// Output quantity.
    pub quantity: Quantity,
    /// Seed of the measurement noise added, if any.
    pub noise_seed: Option<u64>,
    /// Feature values in the header's schema order; `None` (JSON `null`) where undefined.
    pub features: Vec<Option<f64>>,
    /// Resonances of the cell's sweep, ascending in frequency.
    pub resonances: Vec<ResonanceSummary>,
}

impl EntryLine {
    /// The inputs.
    pub fn inputs(&self) -> Inputs {
        Inputs {
            index: self.index,
            shape: self.shape,
            depth_mm: self.depth_mm,
            length_mm: self.length_mm,
            width_mm: self.width_mm,
            speed_rad_s: self.speed_rad_s,
            excitation_hz: self.excitation_hz,
            force_n: self.force_n,
            quantity: self.quantity,
        }
    }

    /// The line as written in a library file, without its newline.
    ///
    /// # Errors
    /// Only if serialization fails (it cannot for these types).
    pub fn to_line(&self) -> Result<String, LibraryError> {
        serde_json::to_string(self).map_err(|e| LibraryError::Internal {
            message: format!("serializing entry {}: {e}", self.index),
        })
    }
}

/// A library entry in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The grid point.
    pub inputs: Inputs,
    /// Seed of the measurement noise added, if any.
    pub noise_seed: Option<u64>,
    /// Its features, sharing the library's schema.
    pub features: FeatureVector,
    /// Resonances of its cell's sweep.
    pub resonances: Vec<ResonanceSummary>,
}

impl Entry {
    /// Frequencies of the fault-induced (abnormal) resonances, Hz.
    pub fn abnormal_resonances_hz(&self) -> impl Iterator<Item = f64> + '_ {
        self.resonances
            .iter()
            .filter(|r| r.kind == ResonanceKind::FaultInduced)
            .map(|r| r.frequency_hz)
    }
}

/// A signature library read from its file.
#[derive(Debug, Clone)]
pub struct SignatureLibrary {
    path: PathBuf,
    size_bytes: u64,
    header: Header,
    schema: Arc<FeatureSchema>,
    entries: Vec<Entry>,
}

/// Serialize the header line.
pub(crate) fn header_line(h: &Header) -> Result<String, LibraryError> {
    serde_json::to_string(h).map_err(|e| LibraryError::Internal {
        message: format!("serializing the header: {e}"),
    })
}

/// The bytes of a library file: `header` (entries and checksum filled in) and `lines`.
///
/// # Errors
/// Serialization failures only.
pub fn render(header: &Header, lines: &[EntryLine]) -> Result<Vec<u8>, LibraryError> {
    let mut body = Vec::new();
    for l in lines {
        body.extend_from_slice(l.to_line()?.as_bytes());
        body.push(b'\n');
    }
    let mut h = header.clone();
    h.entries = lines.len();
    h.entries_crc32 = format!("{:08x}", crc32fast::hash(&body));
    h.header_crc32 = Some(header_crc(&h)?);
    let mut out = header_line(&h)?.into_bytes();
    out.push(b'\n');
    out.extend_from_slice(&body);
    Ok(out)
}

/// Write a library file atomically (temporary file, then rename).
///
/// # Errors
/// [`LibraryError::Io`].
pub fn write(path: &Path, header: &Header, lines: &[EntryLine]) -> Result<(), LibraryError> {
    let bytes = render(header, lines)?;
    crate::atomic::write_atomic(path, |w| w.write_all(&bytes)).map_err(|e| LibraryError::Io {
        path: e.path,
        source: e.source,
    })
}

/// The `header_crc32` of `h`: CRC-32 of its line written without that field.
fn header_crc(h: &Header) -> Result<String, LibraryError> {
    let blank = Header {
        header_crc32: None,
        ..h.clone()
    };
    Ok(format!(
        "{:08x}",
        crc32fast::hash(header_line(&blank)?.as_bytes())
    ))
}

/// Longest header line read, bytes (the shipped library's is about 20 KB).
pub const MAX_HEADER_LINE_BYTES: usize = 16 << 20;
/// Longest entry line read, bytes (the shipped library's are about 2.5 KB).
pub const MAX_ENTRY_LINE_BYTES: usize = 1 << 20;
/// Memory an entry takes once loaded besides its feature values, bytes (inputs,
/// resonances, vectors' headers), for the memory check before loading.
const ENTRY_OVERHEAD_BYTES: f64 = 512.0;

/// Read one line of at most `limit` bytes into `buf` (cleared first), newline included.
/// `Ok(None)` at the end of input; `Err(None)` for a line over the limit.
fn read_line_bounded(
    r: &mut impl std::io::BufRead,
    buf: &mut Vec<u8>,
    limit: usize,
) -> Result<Option<()>, Option<std::io::Error>> {
    buf.clear();
    loop {
        let chunk = match r.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Some(e)),
        };
        if chunk.is_empty() {
            return Ok((!buf.is_empty()).then_some(()));
        }
        let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (chunk.len(), false),
        };
        buf.extend_from_slice(&chunk[..take]);
        r.consume(take);
        if buf.len() > limit.saturating_add(1) {
            return Err(None);
        }
        if done {
            return Ok(Some(()));
        }
    }
}

/// Check that a header agrees with its own grid and machine (the fields derived from
/// them), and that its window and entries fit in memory: a header edited by hand (say
/// `window_samples = 1e12`) is refused before anything is sized by it.
fn check_header(path: &Path, h: &Header) -> Result<Grid, LibraryError> {
    let bad = |message: String| LibraryError::BadHeader {
        path: path.to_path_buf(),
        message,
    };
    let grid = Grid::new(h.grid.clone(), h.machine.clone())
        .map_err(|e| bad(format!("its grid and machine are not valid: {e}")))?;
    let mismatch = |field: &str, got: String, want: String| {
        bad(format!(
            "{field} is {got}, but its grid and machine give {want} (the header was altered)"
        ))
    };
    if h.grid_points != grid.point_count() {
        return Err(mismatch(
            "grid_points",
            h.grid_points.to_string(),
            grid.point_count().to_string(),
        ));
    }
    if h.grid_cells != grid.cell_count() {
        return Err(mismatch(
            "grid_cells",
            h.grid_cells.to_string(),
            grid.cell_count().to_string(),
        ));
    }
    if h.sample_rate_hz != grid.spec.simulation.sample_rate_hz {
        return Err(mismatch(
            "sample_rate_hz",
            h.sample_rate_hz.to_string(),
            grid.spec.simulation.sample_rate_hz.to_string(),
        ));
    }
    if h.window_samples != grid.window_samples() {
        return Err(mismatch(
            "window_samples",
            h.window_samples.to_string(),
            grid.window_samples().to_string(),
        ));
    }
    let q = grid.spec.simulation.quantity;
    if h.quantity != q || h.units != q.units().symbol() {
        return Err(mismatch(
            "quantity",
            format!("{} in {}", h.quantity.name(), h.units),
            format!("{} in {}", q.name(), q.units().symbol()),
        ));
    }
    if h.feature_config != grid.feature_config() {
        return Err(bad(
            "feature_config differs from what its grid and machine give (the header was altered)"
                .into(),
        ));
    }
    if h.entries > h.grid_points {
        return Err(mismatch(
            "entries",
            h.entries.to_string(),
            format!("at most grid_points = {}", h.grid_points),
        ));
    }
    if let Some(sh) = h.shard {
        // K/N, 1-based: 1 <= K <= N (an index of 0 would underflow in Shard::contains).
        if sh.count == 0 || sh.index == 0 || sh.index > sh.count {
            return Err(bad(format!("shard {sh} is not a part of a grid")));
        }
    }
    let budget = crate::limits::budget();
    budget
        .check(
            format!("its {} entries of {} features", h.entries, h.features.len()),
            h.entries as f64 * (h.features.len() as f64 * 8.0 + ENTRY_OVERHEAD_BYTES),
        )
        .map_err(|e| bad(e.to_string()))?;
    crate::limits::check_window(
        &format!("its window of {} samples", h.window_samples),
        h.window_samples,
    )
    .map_err(|e| bad(e.to_string()))?;
    Ok(grid)
}

/// The header and the grid it states (checked against each other).
fn parse_header(path: &Path, line: &str) -> Result<(Header, Grid), LibraryError> {
    let bad = |message: String| LibraryError::BadHeader {
        path: path.to_path_buf(),
        message,
    };
    let v: serde_json::Value =
        serde_json::from_str(line).map_err(|e| bad(format!("not JSON ({e})")))?;
    if v.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
        return Err(bad(format!("expected \"format\": \"{FORMAT}\"")));
    }
    let version = v
        .get("format_version")
        .and_then(serde_json::Value::as_u64)
        .ok_or_else(|| bad("no integer format_version".into()))?;
    if version != u64::from(FORMAT_VERSION) {
        return Err(LibraryError::FormatVersion {
            path: path.to_path_buf(),
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let h: Header = serde_json::from_str(line).map_err(|e| bad(e.to_string()))?;
    if h.features.names.len() != h.features.units.len() {
        return Err(bad("features: names and units differ in length".into()));
    }
    if let Some(stated) = &h.header_crc32 {
        let found = header_crc(&h)?;
        if &found != stated {
            return Err(LibraryError::Checksum {
                path: path.to_path_buf(),
                what: "header",
                expected: stated.clone(),
                found,
            });
        }
    }
    let grid = check_header(path, &h)?;
    Ok((h, grid))
}

/// Read only the header of a library file, and the file's size in bytes.
///
/// # Errors
/// An unreadable file, a bad header, or another format version.
pub fn read_header(path: &Path) -> Result<(Header, u64), LibraryError> {
    let file = std::fs::File::open(path).map_err(|e| LibraryError::io(path, e))?;
    let size = file
        .metadata()
        .map_err(|e| LibraryError::io(path, e))?
        .len();
    let mut r = std::io::BufReader::new(file);
    let mut first = Vec::new();
    let line = first_line(path, &mut r, &mut first)?;
    Ok((parse_header(path, line)?.0, size))
}

/// The first line of a library (its header), at most [`MAX_HEADER_LINE_BYTES`].
fn first_line<'b>(
    path: &Path,
    r: &mut impl std::io::BufRead,
    buf: &'b mut Vec<u8>,
) -> Result<&'b str, LibraryError> {
    let bad = |message: String| LibraryError::BadHeader {
        path: path.to_path_buf(),
        message,
    };
    match read_line_bounded(r, buf, MAX_HEADER_LINE_BYTES) {
        Ok(Some(())) => {}
        Ok(None) => return Err(bad("empty file".into())),
        Err(Some(e)) => return Err(LibraryError::io(path, e)),
        Err(None) => {
            return Err(bad(format!(
                "its first line goes on past {} (a library header is a few tens of KB)",
                crate::limits::human(MAX_HEADER_LINE_BYTES as u64)
            )))
        }
    }
    let text = std::str::from_utf8(buf).map_err(|e| bad(format!("not UTF-8 text ({e})")))?;
    Ok(text.trim_end_matches('\n'))
}

/// Parse the bytes of a library file into its header and entry lines, checking
/// truncation, every entry, and the checksum.
///
/// # Errors
/// [`LibraryError::BadHeader`], [`LibraryError::FormatVersion`],
/// [`LibraryError::Truncated`], [`LibraryError::BadEntry`], [`LibraryError::Checksum`].
pub fn parse(path: &Path, bytes: &[u8]) -> Result<(Header, Vec<EntryLine>), LibraryError> {
    parse_reader(path, bytes)
}

/// As [`parse`], reading from `r` line by line: the header first (at most
/// [`MAX_HEADER_LINE_BYTES`], checked before anything else is read), then the entries it
/// announces (each at most [`MAX_ENTRY_LINE_BYTES`]), so that neither a huge file nor a
/// device such as `/dev/zero` is read further than a library can be.
///
/// # Errors
/// As [`parse`]; [`LibraryError::Io`] for a read error.
pub fn parse_reader(
    path: &Path,
    mut r: impl std::io::BufRead,
) -> Result<(Header, Vec<EntryLine>), LibraryError> {
    let mut buf = Vec::new();
    let (header, grid) = parse_header(path, first_line(path, &mut r, &mut buf)?)?;
    let bad = |line: usize, message: String| LibraryError::BadEntry {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut crc = crc32fast::Hasher::new();
    let mut lines = Vec::with_capacity(header.entries);
    let mut prev: Option<usize> = None;
    let mut off: Option<LibraryError> = None;
    let nfeat = header.features.len();
    loop {
        let line_no = lines.len() + 2;
        match read_line_bounded(&mut r, &mut buf, MAX_ENTRY_LINE_BYTES) {
            Ok(None) => break,
            Ok(Some(())) => {}
            Err(Some(e)) => return Err(LibraryError::io(path, e)),
            Err(None) => {
                return Err(bad(
                    line_no,
                    format!(
                        "longer than {} (an entry is a few KB)",
                        crate::limits::human(MAX_ENTRY_LINE_BYTES as u64)
                    ),
                ))
            }
        }
        let complete = buf.last() == Some(&b'\n');
        if lines.len() >= header.entries {
            return Err(bad(
                header.entries + 2,
                format!(
                    "the header announces {} entries but more text follows",
                    header.entries
                ),
            ));
        }
        if !complete {
            return Err(LibraryError::Truncated {
                path: path.to_path_buf(),
                expected: header.entries,
                found: lines.len(),
                partial: " and the start of one more",
            });
        }
        crc.update(&buf);
        let text =
            std::str::from_utf8(&buf).map_err(|e| bad(line_no, format!("not UTF-8 text ({e})")))?;
        let e: EntryLine = serde_json::from_str(text.trim_end_matches('\n'))
            .map_err(|e| bad(line_no, e.to_string()))?;
        if e.features.len() != nfeat {
            return Err(bad(
                line_no,
                format!(
                    "{} feature values, the header's schema has {nfeat}",
                    e.features.len()
                ),
            ));
        }
        if e.index >= header.grid_points || prev.is_some_and(|p| e.index <= p) {
            return Err(bad(
                line_no,
                format!(
                    "index {} out of order or outside the grid's {} points",
                    e.index, header.grid_points
                ),
            ));
        }
        // Reported after the checksum: damage is the likelier cause and says more.
        if off.is_none() {
            off = off_grid(&grid, &header, &e).map(|field| bad(line_no, field));
        }
        prev = Some(e.index);
        lines.push(e);
    }
    if lines.len() < header.entries {
        return Err(LibraryError::Truncated {
            path: path.to_path_buf(),
            expected: header.entries,
            found: lines.len(),
            partial: "",
        });
    }
    let found = format!("{:08x}", crc.finalize());
    if found != header.entries_crc32 {
        return Err(LibraryError::Checksum {
            path: path.to_path_buf(),
            what: "entries",
            expected: header.entries_crc32.clone(),
            found,
        });
    }
    if let Some(e) = off {
        return Err(e);
    }
    Ok((header, lines))
}

/// Where entry `e` is not the grid point its index names: the field, its value and the
/// grid's (an entry edited or pasted from another library, its checksum recomputed).
fn off_grid(grid: &Grid, header: &Header, e: &EntryLine) -> Option<String> {
    let at = grid.locate(e.index);
    let (node, speed) = grid.cell(at.cell);
    let expected = [
        ("depth_mm", e.depth_mm, node.depth_mm),
        ("length_mm", e.length_mm, node.length_mm),
        ("width_mm", e.width_mm, node.width_mm),
        ("speed_rad_s", e.speed_rad_s, speed),
        (
            "excitation_hz",
            e.excitation_hz,
            grid.excitations_hz[at.excitation],
        ),
        ("force_n", e.force_n, grid.forces_n[at.force]),
    ];
    let say = |field: &str, got: String, want: String| {
        format!(
            "{field} is {got}, but grid point {} of the header's grid has {want} (the entry was altered or is of another library)",
            e.index
        )
    };
    if e.shape != node.shape {
        return Some(say(
            "shape",
            e.shape.name().into(),
            node.shape.name().into(),
        ));
    }
    if let Some((field, got, want)) = expected.into_iter().find(|&(_, got, want)| got != want) {
        return Some(say(field, got.to_string(), want.to_string()));
    }
    if let Some(sh) = header.shard.filter(|sh| !sh.contains(at.cell)) {
        return Some(format!(
            "grid point {} (cell {}) is not of shard {sh} (the entry is of another shard)",
            e.index, at.cell
        ));
    }
    if e.quantity != header.quantity {
        return Some(say(
            "quantity",
            e.quantity.name().into(),
            header.quantity.name().into(),
        ));
    }
    None
}

/// Open and parse a library file ([`parse_reader`]); its size in bytes too.
///
/// # Errors
/// As [`parse_reader`].
pub fn read_file(path: &Path) -> Result<(Header, Vec<EntryLine>, u64), LibraryError> {
    let f = std::fs::File::open(path).map_err(|e| LibraryError::io(path, e))?;
    let size = f.metadata().map_err(|e| LibraryError::io(path, e))?.len();
    let (h, l) = parse_reader(path, std::io::BufReader::new(f))?;
    Ok((h, l, size))
}

impl SignatureLibrary {
    /// Read and check a library file.
    ///
    /// # Errors
    /// An unreadable file; as [`parse`].
    pub fn load(path: &Path) -> Result<Self, LibraryError> {
        let (header, lines, size_bytes) = read_file(path)?;
        let schema = Arc::new(header.features.clone());
        let entries = lines
            .into_iter()
            .map(|l| {
                let mut features = FeatureVector::new(Arc::clone(&schema));
                for (slot, v) in features.values_mut().iter_mut().zip(&l.features) {
                    *slot = v.unwrap_or(f64::NAN);
                }
                Entry {
                    inputs: l.inputs(),
                    noise_seed: l.noise_seed,
                    features,
                    resonances: l.resonances,
                }
            })
            .collect();
        Ok(SignatureLibrary {
            path: path.to_path_buf(),
            size_bytes,
            header,
            schema,
            entries,
        })
    }

    /// The file it was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Size of the file, bytes.
    pub fn size_bytes(&self) -> u64 {
        self.size_bytes
    }

    /// The header (versions, machine, grid, window, feature configuration).
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Names and units of the stored features, shared by every entry's vector.
    pub fn schema(&self) -> &Arc<FeatureSchema> {
        &self.schema
    }

    /// The feature configuration the entries were computed with.
    pub fn feature_config(&self) -> &FeatureConfig {
        &self.header.feature_config
    }

    /// An extractor that computes features comparable with the entries: the library's
    /// configuration, sample rate, window length and units. Its vectors carry every
    /// feature; [`SignatureLibrary::project`] selects the stored ones.
    ///
    /// # Errors
    /// As [`FeatureExtractor::new`].
    pub fn extractor(&self) -> Result<FeatureExtractor, FeatureError> {
        FeatureExtractor::new(
            self.header.feature_config.clone(),
            self.header.sample_rate_hz,
            self.header.window_samples,
            &self.header.quantity.units(),
        )
    }

    /// `v`'s values of the library's features, by name, in the library's schema (NaN
    /// where `v` lacks one).
    pub fn project(&self, v: &FeatureVector) -> FeatureVector {
        let mut out = FeatureVector::new(Arc::clone(&self.schema));
        for (slot, name) in out.values_mut().iter_mut().zip(&self.schema.names) {
            if let Some(i) = v.schema().index_of(name) {
                *slot = v.values()[i];
            }
        }
        out
    }

    /// The entries, in grid order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Iterate over the entries in grid order.
    pub fn iter(&self) -> std::slice::Iter<'_, Entry> {
        self.entries.iter()
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True without entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// True when the file holds the whole grid (not a shard).
    pub fn is_complete(&self) -> bool {
        self.header.shard.is_none() && self.entries.len() == self.header.grid_points
    }
}

impl<'a> IntoIterator for &'a SignatureLibrary {
    type Item = &'a Entry;
    type IntoIter = std::slice::Iter<'a, Entry>;
    fn into_iter(self) -> Self::IntoIter {
        self.entries.iter()
    }
}
