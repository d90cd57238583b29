//! CSV: a streaming reader over any [`BufRead`] and a bit-exact writer.
//!
//! Layout read (and written):
//! ```text
//! # sample_rate_hz=12000.0        optional metadata lines, `# key=value`
//! # units=g
//! time_s,DE [g]                   header: column names, optional ` [unit]` suffix
//! 0.0,-0.08300435129740519
//! ```
//! The delimiter is `,`, else `;` or a tab if the header has one of those and no comma.
//! The sample column is `--channel` (matched against the name without its unit suffix,
//! or the whole header cell), else the first column that is not time. A column named
//! `t`, `time`, `time_s` or `t_s` is the time column. The rate is, in order: `--fs`, the
//! `# sample_rate_hz=` line, the time column (from the first step while streaming; from
//! the whole span when a file is read whole); steps that differ from 1/rate by more than
//! 1 % are reported as warnings. Values are parsed with Rust's `f64` parser; the writer
//! uses `{:?}` (shortest representation that round-trips), so write → read is bit-exact.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use super::stream::{non_finite, SampleSource};
use super::{ReadError, ReadOptions};
use crate::record::{Excitation, Record, RecordMeta, Units};

/// Longest line accepted, bytes.
pub const MAX_LINE_BYTES: usize = 1 << 20;
/// Most warnings kept about irregular time steps (later ones are counted).
const MAX_STEP_WARNINGS: usize = 20;
/// Rows read ahead to take the sample rate from the time column's span (the whole file
/// when it is shorter): 65 536 rows, 1.5 MiB.
pub const RATE_LOOKAHEAD_ROWS: usize = 1 << 16;

/// Names recognised as the time column (compared case-insensitively).
pub const TIME_COLUMNS: [&str; 4] = ["t", "time", "time_s", "t_s"];

/// The resolution of a number as written: `0.00125` → 1e-5, `1.5e-3` → 1e-4, `12` → 1.
fn quantum(cell: &str) -> f64 {
    let (mantissa, exp) = match cell.find(['e', 'E']) {
        Some(i) => (&cell[..i], cell[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (cell, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len() as i32);
    10f64.powi(exp - decimals)
}

/// Split `name [unit]` into its name and unit.
fn split_unit(cell: &str) -> (&str, Option<&str>) {
    let cell = cell.trim();
    if let Some(open) = cell.rfind(" [") {
        if let Some(unit) = cell[open + 2..].strip_suffix(']') {
            return (cell[..open].trim(), Some(unit));
        }
    }
    (cell, None)
}

/// A CSV sample source over any buffered reader (a file, stdin).
pub struct CsvSource<R> {
    reader: R,
    meta: RecordMeta,
    delimiter: char,
    column: usize,
    column_name: String,
    time_column: Option<usize>,
    line_no: u64,
    line: Vec<u8>,
    /// Rows read ahead while deciding the rate: (sample, time, line number).
    pending: std::collections::VecDeque<(f64, Option<f64>, u64)>,
    /// Whether the last line read ended at the end of the input without a newline.
    unterminated: bool,
    position: u64,
    last_t: Option<f64>,
    first_t: Option<f64>,
    rate_from_time: bool,
    /// The time column's own step, s (the reference of the gap check).
    time_step: Option<f64>,
    /// Coarsest resolution of the time column's numbers as written, s.
    time_quantum: f64,
    step_warnings: usize,
    warnings: Vec<String>,
    done: bool,
}

impl<R: BufRead> CsvSource<R> {
    /// Read the metadata lines and the header (and, if the rate comes from the time
    /// column, the first two rows) and prepare to stream the chosen column.
    ///
    /// # Errors
    /// [`ReadError::Malformed`] for a missing header or a bad row,
    /// [`ReadError::NoChannel`], [`ReadError::NoSampleRate`].
    pub fn new(reader: R, opts: &ReadOptions, source_name: &str) -> Result<Self, ReadError> {
        let mut src = CsvSource {
            reader,
            meta: RecordMeta::new(f64::NAN, ""),
            delimiter: ',',
            column: 0,
            column_name: String::new(),
            time_column: None,
            line_no: 0,
            line: Vec::new(),
            pending: Default::default(),
            unterminated: false,
            position: 0,
            last_t: None,
            first_t: None,
            rate_from_time: false,
            time_step: None,
            time_quantum: 0.0,
            step_warnings: 0,
            warnings: Vec::new(),
            done: false,
        };
        src.meta.source = source_name.to_string();
        let mut file_rate = None;
        let header = loop {
            let Some(line) = src.next_line()? else {
                return Err(src.malformed(
                    "header",
                    "a header row of column names",
                    "end of input",
                ));
            };
            // A byte-order mark (spreadsheets write one) is no part of the first name.
            let line = line.trim_start_matches('\u{feff}').trim().to_string();
            if line.is_empty() {
                continue;
            }
            if let Some(kv) = line.strip_prefix('#') {
                if let Some((k, v)) = kv.split_once('=') {
                    src.apply_meta(k.trim(), v.trim(), &mut file_rate);
                }
                continue;
            }
            break line;
        };
        src.delimiter = if header.contains(',') {
            ','
        } else if header.contains(';') {
            ';'
        } else if header.contains('\t') {
            '\t'
        } else {
            ','
        };
        let cells: Vec<&str> = header.split(src.delimiter).collect();
        let names: Vec<(&str, Option<&str>)> = cells.iter().map(|c| split_unit(c)).collect();
        src.time_column = names
            .iter()
            .position(|(n, _)| TIME_COLUMNS.iter().any(|t| t.eq_ignore_ascii_case(n)));
        let column = match &opts.channel {
            Some(ch) => names
                .iter()
                .zip(&cells)
                .position(|((n, _), cell)| n == ch || cell.trim() == ch),
            None => (0..names.len()).find(|i| Some(*i) != src.time_column),
        };
        let Some(column) = column else {
            return Err(ReadError::NoChannel {
                path: PathBuf::from(source_name),
                wanted: opts.channel.clone(),
                looked_for: "sample column besides the time column",
                available: names.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
            });
        };
        src.column = column;
        src.column_name = names[column].0.to_string();
        if src.meta.channel.is_empty() || opts.channel.is_some() {
            src.meta.channel = src.column_name.clone();
        }
        if let Some(unit) = names[column].1 {
            src.meta.units = Units::from_symbol(unit);
        }
        // The time column's own rate, from the span of the rows read ahead.
        let time_rate = if src.time_column.is_some() {
            while src.pending.len() < RATE_LOOKAHEAD_ROWS {
                match src.parse_row()? {
                    Some(row) => src.pending.push_back(row),
                    None => break,
                }
            }
            src.time_column_rate()
        } else {
            None
        };
        let rows = src.pending.len();
        let rate = match (opts.sample_rate_hz, file_rate, time_rate) {
            (Some(fs), file, time) => {
                let (stated, from) = match (file, time) {
                    (Some(r), _) => (Some(r), "its '# sample_rate_hz' line"),
                    (None, Some(r)) => (Some(r), "its time column"),
                    (None, None) => (None, ""),
                };
                if let Some(r) = stated.filter(|r| (r - fs).abs() > 1e-9 * fs) {
                    src.warnings.push(format!(
                        "'{source_name}': --fs {fs} Hz overrides the rate of {r} Hz of {from}"
                    ));
                }
                fs
            }
            (None, Some(r), time) => {
                if let Some(t) = time {
                    let tol = src.rate_tolerance();
                    if (t / r - 1.0).abs() > tol {
                        src.warnings.push(format!(
                            "'{source_name}': '# sample_rate_hz={r}' and the time column \
                             ({t} Hz over its first {rows} rows) disagree by {:.3} %; the \
                             '# sample_rate_hz' line is used",
                            100.0 * (t / r - 1.0)
                        ));
                    }
                }
                r
            }
            (None, None, Some(t)) => {
                src.rate_from_time = true;
                t
            }
            (None, None, None) => {
                if src.time_column.is_none() {
                    return Err(ReadError::NoSampleRate {
                        path: PathBuf::from(source_name),
                        hint: "no time column (t, time, time_s) and no '# sample_rate_hz=' line"
                            .into(),
                    });
                }
                let t: Vec<f64> = src
                    .pending
                    .iter()
                    .take(2)
                    .filter_map(|(_, t, _)| *t)
                    .collect();
                return Err(src.malformed(
                    "time column",
                    "two increasing times to give the sample rate",
                    &format!("{t:?}"),
                ));
            }
        };
        src.meta.sample_rate_hz = rate;
        src.time_step = time_rate.map(|r| 1.0 / r).or(Some(1.0 / rate));
        if let Some((_, Some(t0), _)) = src.pending.front() {
            src.meta.start_time_s = *t0;
        }
        Ok(src)
    }

    fn apply_meta(&mut self, k: &str, v: &str, rate: &mut Option<f64>) {
        let num = v.parse::<f64>().ok();
        match k {
            "sample_rate_hz" => *rate = num,
            "channel" => self.meta.channel = v.to_string(),
            "units" => self.meta.units = Units::from_symbol(v),
            "shaft_speed_hz" => self.meta.shaft_speed_hz = num,
            "start_time_s" => self.meta.start_time_s = num.unwrap_or(0.0),
            "excitation_hz" | "excitation_force_n" => {
                let e = self.meta.excitation.get_or_insert(Excitation {
                    frequency_hz: f64::NAN,
                    force_n: f64::NAN,
                });
                if k == "excitation_hz" {
                    e.frequency_hz = num.unwrap_or(f64::NAN);
                } else {
                    e.force_n = num.unwrap_or(f64::NAN);
                }
            }
            _ => {
                if let Some(a) = k.strip_prefix("attr.") {
                    self.meta.attributes.insert(a.to_string(), v.to_string());
                }
            }
        }
    }

    /// The rate the time column of the rows read ahead gives: one over the least-squares
    /// step of time against row over all of them (so to the full precision of the
    /// column, better than one step or the span), unless the span disagrees with the
    /// median step by more than 1 % and more than the numbers' resolution (a gap or a
    /// restart among them), then `1/median step`. `None` without two increasing times.
    fn time_column_rate(&self) -> Option<f64> {
        let t: Vec<f64> = self.pending.iter().filter_map(|(_, t, _)| *t).collect();
        let (first, last) = (*t.first()?, *t.last()?);
        if t.len() < 2 || last <= first || last.is_nan() || first.is_nan() {
            return None;
        }
        let span_rate = (t.len() - 1) as f64 / (last - first);
        let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let mid = steps.len() / 2;
        let median = *steps.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
        // Steps between numbers written to a resolution q are off by up to q: the median
        // step is then a multiple of q, and only a disagreement beyond q is a gap.
        let off = (median - 1.0 / span_rate).abs();
        if median > 0.0 && off > (0.01 * median).max(self.time_quantum) {
            return Some(1.0 / median);
        }
        // A regular column: the least-squares step over every row, which averages the
        // rounding of the numbers out (the span alone is off by up to a quantum).
        let n = t.len() as f64;
        let mean_k = (n - 1.0) / 2.0;
        let mean_t = t.iter().map(|x| x - first).sum::<f64>() / n;
        let sxy: f64 = t
            .iter()
            .enumerate()
            .map(|(k, x)| (k as f64 - mean_k) * (x - first - mean_t))
            .sum();
        let sxx = n * (n * n - 1.0) / 12.0;
        let step = sxy / sxx;
        if step > 0.0 && (step * span_rate - 1.0).abs() < 0.01 {
            Some(1.0 / step)
        } else if span_rate.is_finite() {
            Some(span_rate)
        } else {
            None
        }
    }

    /// Relative disagreement between two rates that the time column's precision allows
    /// over the rows read ahead: four quanta of its numbers over the span, at least 1e-6.
    fn rate_tolerance(&self) -> f64 {
        let t: Vec<f64> = self.pending.iter().filter_map(|(_, t, _)| *t).collect();
        let span = match (t.first(), t.last()) {
            (Some(a), Some(b)) if b > a => b - a,
            _ => return 1e-6,
        };
        (4.0 * self.time_quantum / span).max(1e-6)
    }

    fn malformed(&self, item: &str, expected: &str, got: &str) -> ReadError {
        ReadError::Malformed {
            path: PathBuf::from(&self.meta.source),
            format: "CSV",
            item: item.to_string(),
            expected: expected.to_string(),
            got: got.to_string(),
        }
    }

    /// The next line (without its terminator), at most [`MAX_LINE_BYTES`] long.
    fn next_line(&mut self) -> Result<Option<String>, ReadError> {
        self.line.clear();
        loop {
            let buf = match self.reader.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(ReadError::io(Path::new(&self.meta.source), e)),
            };
            if buf.is_empty() {
                if self.line.is_empty() {
                    return Ok(None);
                }
                break;
            }
            let (take, found) = match buf.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (buf.len(), false),
            };
            self.line.extend_from_slice(&buf[..take]);
            self.reader.consume(take);
            if self.line.len() > MAX_LINE_BYTES {
                return Err(self.malformed(
                    &format!("line {}", self.line_no + 1),
                    &format!("at most {MAX_LINE_BYTES} bytes"),
                    "a longer line",
                ));
            }
            if found {
                break;
            }
        }
        self.unterminated = !self.line.ends_with(b"\n");
        self.line_no += 1;
        let s = std::str::from_utf8(&self.line).map_err(|_| {
            self.malformed(
                &format!("line {}", self.line_no),
                "UTF-8 text",
                "invalid bytes",
            )
        })?;
        Ok(Some(s.trim_end_matches(['\n', '\r']).to_string()))
    }

    /// The next data row: (sample, time, line number). A last line without a newline
    /// may have been cut mid-number (`-7.8374857` of `-7.8374857e-08`), which no check
    /// of the number can tell: it is left out, with a warning.
    fn parse_row(&mut self) -> Result<Option<(f64, Option<f64>, u64)>, ReadError> {
        loop {
            let Some(line) = self.next_line()? else {
                return Ok(None);
            };
            if line.trim().is_empty() || line.starts_with('#') {
                continue;
            }
            if self.unterminated {
                let shown: String = line.chars().take(60).collect();
                self.warnings.push(format!(
                    "line {}: the input ends without a newline, so its last line ('{shown}') may be cut: it is left out",
                    self.line_no
                ));
                return Ok(None);
            }
            let cells: Vec<&str> = line.split(self.delimiter).collect();
            let get = |i: usize, name: &str| -> Result<f64, ReadError> {
                let cell = cells.get(i).ok_or_else(|| {
                    self.malformed(
                        &format!("line {}", self.line_no),
                        &format!("a value in column '{name}' (column {})", i + 1),
                        &format!("{} columns", cells.len()),
                    )
                })?;
                cell.trim().parse::<f64>().map_err(|_| {
                    self.malformed(
                        &format!("line {}, column '{name}'", self.line_no),
                        "a number",
                        &format!("'{}'", cell.trim()),
                    )
                })
            };
            let x = get(self.column, &self.column_name)?;
            let t = match self.time_column {
                Some(i) => {
                    let t = get(i, "time")?;
                    if let Some(cell) = cells.get(i) {
                        self.time_quantum = self.time_quantum.max(quantum(cell.trim()));
                    }
                    Some(t)
                }
                None => None,
            };
            return Ok(Some((x, t, self.line_no)));
        }
    }

    fn check_step(&mut self, t: f64, line_no: u64) {
        if let Some(prev) = self.last_t {
            // Against the time column's own step: a header rate that disagrees with it
            // is one message (at the start), not one per row.
            let dt = self.time_step.unwrap_or(1.0 / self.meta.sample_rate_hz);
            let step = t - prev;
            // A step between two numbers written to a resolution q is off by up to q.
            if (step - dt).abs() > (0.01 * dt).max(self.time_quantum.min(0.5 * dt)) {
                if self.step_warnings < MAX_STEP_WARNINGS {
                    self.warnings.push(format!(
                        "line {}: time step {step} s, expected {dt} s (gap, overlap or jitter; \
                         samples joined)",
                        line_no
                    ));
                } else if self.step_warnings == MAX_STEP_WARNINGS {
                    self.warnings
                        .push("further irregular time steps not listed".to_string());
                }
                self.step_warnings += 1;
            }
        }
        self.first_t.get_or_insert(t);
        self.last_t = Some(t);
    }

    /// First and last time-column values and the number of rows read, if there is a
    /// time column.
    pub fn time_span(&self) -> Option<(f64, f64, u64)> {
        Some((self.first_t?, self.last_t?, self.position))
    }

    /// Whether the rate was taken from the time column.
    pub fn rate_from_time(&self) -> bool {
        self.rate_from_time
    }
}

impl<R: BufRead> SampleSource for CsvSource<R> {
    fn meta(&self) -> &RecordMeta {
        &self.meta
    }

    fn read_chunk(&mut self, out: &mut Vec<f64>, max: usize) -> Result<usize, ReadError> {
        let mut n = 0;
        while n < max && !self.done {
            let row = match self.pending.pop_front() {
                Some(r) => Some(r),
                None => self.parse_row()?,
            };
            let Some((x, t, line_no)) = row else {
                self.done = true;
                break;
            };
            if !x.is_finite() {
                return Err(non_finite(&self.meta.source, self.position, x));
            }
            if let Some(t) = t {
                self.check_step(t, line_no);
            }
            out.push(x);
            self.position += 1;
            n += 1;
        }
        Ok(n)
    }

    fn warnings(&self) -> &[String] {
        &self.warnings
    }
}

/// Read a CSV file whole into a record (not yet validated). A rate from the time column
/// is that of [`CsvSource`] (the span of its first [`RATE_LOOKAHEAD_ROWS`] rows), so that
/// a file read whole and streamed have the same rate.
///
/// # Errors
/// As [`CsvSource::new`] and [`SampleSource::read_chunk`].
pub fn read_csv_file(path: &Path, opts: &ReadOptions) -> Result<Record, ReadError> {
    let f = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut src = CsvSource::new(
        std::io::BufReader::new(f),
        opts,
        &path.display().to_string(),
    )?;
    let mut samples = Vec::new();
    while src.read_chunk(&mut samples, 1 << 16)? > 0 {}
    let mut meta = src.meta().clone();
    if src.rate_from_time() {
        meta.warnings.push(format!(
            "sample rate {} Hz taken from the time column",
            meta.sample_rate_hz
        ));
    }
    meta.warnings.extend(src.warnings().iter().cloned());
    Ok(Record::new(samples, meta))
}

/// Write `record` as CSV: `# key=value` metadata lines, a header `time_s,<channel> [unit]`,
/// then one row per sample, every number in shortest round-trip form (`{:?}`).
///
/// # Errors
/// Any error of `w`.
pub fn write_csv(w: &mut dyn Write, record: &Record) -> std::io::Result<()> {
    let m = &record.meta;
    let clean = |s: &str| s.replace([',', '\n', '\r', '[', ']'], "_");
    writeln!(w, "# feeddiag record")?;
    writeln!(w, "# sample_rate_hz={:?}", m.sample_rate_hz)?;
    writeln!(w, "# channel={}", clean(&m.channel))?;
    writeln!(w, "# units={}", m.units.symbol())?;
    if let Some(s) = m.shaft_speed_hz {
        writeln!(w, "# shaft_speed_hz={s:?}")?;
    }
    if let Some(e) = m.excitation {
        writeln!(w, "# excitation_hz={:?}", e.frequency_hz)?;
        writeln!(w, "# excitation_force_n={:?}", e.force_n)?;
    }
    writeln!(w, "# start_time_s={:?}", m.start_time_s)?;
    for (k, v) in &m.attributes {
        writeln!(w, "# attr.{}={}", clean(k).replace('=', "_"), clean(v))?;
    }
    let channel = if m.channel.is_empty() {
        "x".to_string()
    } else {
        clean(&m.channel)
    };
    writeln!(w, "time_s,{channel} [{}]", m.units.symbol())?;
    let fs = m.sample_rate_hz;
    for (i, x) in record.samples.iter().enumerate() {
        let t = m.start_time_s + i as f64 / fs;
        writeln!(w, "{t:?},{x:?}")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str, opts: &ReadOptions) -> Result<Record, ReadError> {
        let mut src = CsvSource::new(text.as_bytes(), opts, "mem.csv")?;
        super::super::stream::collect(&mut src)
    }

    /// A file cut mid-number ends without a newline: its last line is left out, said in
    /// a warning naming the line; the time steps' warnings name the rows' own lines
    /// (not the lines read ahead to find the rate).
    #[test]
    fn a_cut_last_line_is_left_out_and_warnings_name_their_lines() {
        let opts = ReadOptions::default();
        let r = read("time_s,x [m]\n0,1e-7\n0.1,2e-7\n0.2,-7.83", &opts).unwrap();
        assert_eq!(r.samples, [1e-7, 2e-7]);
        assert_eq!(r.meta.warnings.len(), 1, "{:?}", r.meta.warnings);
        assert!(
            r.meta.warnings[0].starts_with("line 4:") && r.meta.warnings[0].contains("-7.83"),
            "{:?}",
            r.meta.warnings
        );
        // A byte-order mark before the header is no part of the time column's name.
        let r = read("\u{feff}time_s,x [m]\n0,1\n0.1,2\n", &opts).unwrap();
        assert_eq!(r.samples, [1.0, 2.0]);
        // The same with its newline: every row.
        let r = read("time_s,x [m]\n0,1e-7\n0.1,2e-7\n0.2,-7.83\n", &opts).unwrap();
        assert_eq!(r.samples.len(), 3);
        assert!(r.meta.warnings.is_empty(), "{:?}", r.meta.warnings);
        // A gap between lines 4 and 5 of a file longer than the rows read ahead.
        let mut text = String::from("time_s,x [m]\n");
        for i in 0..(RATE_LOOKAHEAD_ROWS + 50) {
            let t = if i >= 3 { i + 1 } else { i };
            text.push_str(&format!("{},{}\n", t as f64 * 0.001, i));
        }
        let r = read(&text, &opts).unwrap();
        assert_eq!(r.meta.warnings.len(), 1, "{:?}", r.meta.warnings);
        assert!(
            r.meta.warnings[0].starts_with("line 5:"),
            "{:?}",
            r.meta.warnings
        );
    }

    #[test]
    fn time_column_gives_rate_and_channel_by_name() {
        let r = read(
            "t,a,b [m]\n0,1,2\n0.5,3,4\n1.0,5,6\n",
            &ReadOptions {
                channel: Some("b".into()),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.samples, [2.0, 4.0, 6.0]);
        assert_eq!(r.meta.sample_rate_hz, 2.0);
        assert_eq!(r.meta.units, Units::Metre);
        assert!(r.meta.warnings.is_empty());
        let e = read("a;b\n1;2\n", &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, ReadError::NoSampleRate { .. }), "{e}");
        let r = read(
            "a;b\n1;2\n",
            &ReadOptions {
                sample_rate_hz: Some(5.0),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.samples, [1.0]);
        let e = read("time,x\n0,1\n0.1,zz\n", &ReadOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("line 3, column 'x'") && msg.contains("'zz'"),
            "{msg}"
        );
        let e = read("time,x\n0,1\n0.1,NaN\n", &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("sample 1"), "{e}");
        let r = read("t,x\n0,1\n1,2\n2,3\n5,4\n", &ReadOptions::default()).unwrap();
        assert_eq!(r.meta.warnings.len(), 1, "{:?}", r.meta.warnings);
    }

    #[test]
    fn the_rate_is_the_time_columns_span_to_its_full_precision() {
        // 25.6 kHz written with 9 significant digits at t ≈ 1000 s: steps of 3.9 µs
        // written to 10 µs, so one step says 25 kHz or 33 kHz; the span says 25.6 kHz.
        let mut text = String::from("t,x\n");
        for i in 0..30_000 {
            text.push_str(&format!(
                "{:.5},{}\n",
                1000.0 + f64::from(i) / 25_600.0,
                i % 7
            ));
        }
        let r = read(&text, &ReadOptions::default()).unwrap();
        assert!(
            (r.meta.sample_rate_hz / 25_600.0 - 1.0).abs() < 1e-7,
            "{}",
            r.meta.sample_rate_hz
        );
        assert!(r.meta.warnings.is_empty(), "{:?}", r.meta.warnings);
        // A header rate that the time column contradicts: one message, naming both.
        let r = read(
            &format!("# sample_rate_hz=25000\n{text}"),
            &ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(r.meta.sample_rate_hz, 25_000.0);
        assert_eq!(r.meta.warnings.len(), 1, "{:?}", r.meta.warnings);
        let w = &r.meta.warnings[0];
        assert!(w.contains("25000") && w.contains("25600"), "{w}");
        // --fs over both: said so.
        let r = read(
            &text,
            &ReadOptions {
                sample_rate_hz: Some(10_000.0),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            r.meta.warnings[0].contains("--fs 10000"),
            "{:?}",
            r.meta.warnings
        );
    }

    #[test]
    fn write_then_read_is_bit_exact() {
        let mut meta = RecordMeta::new(12_000.0, "DE");
        meta.source = "mem.csv".into();
        meta.units = Units::StandardGravity;
        meta.shaft_speed_hz = Some(1797.0 / 60.0);
        meta.attributes.insert("load_lbf".into(), "25".into());
        let x = vec![0.1, -1e-300, 1.0 / 3.0, f64::MAX, 5e-324, -0.0];
        let rec = Record::new(x, meta);
        let mut b = Vec::new();
        write_csv(&mut b, &rec).unwrap();
        let back = read(std::str::from_utf8(&b).unwrap(), &ReadOptions::default()).unwrap();
        assert_eq!(back.meta, rec.meta);
        assert!(back
            .samples
            .iter()
            .zip(&rec.samples)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
