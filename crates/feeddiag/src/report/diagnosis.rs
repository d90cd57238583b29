//! The report of one diagnosed file: the verdict card, the record, the library
//! diagnosis (order lines and the `χ²` profile), the library-free diagnosis (envelope
//! spectrum and kurtogram), the running estimate and the provenance.

use crate::diagnose::bearing::SeriesEvidence;
use crate::diagnose::matcher::{Estimate, MatchDetail, OperatingPoint};
use crate::diagnose::plot::envelope_chart;
use crate::diagnose::stream::StreamSummary;
use crate::plot::{self, Axis, Cell, Chart, Colour, ColourBar, ErrorBar, Layer, Legend, Ticks};
use crate::signal::window::WindowKind;
use crate::signal::AmplitudeSpectrumPlan;

use super::collect::{BearingView, Provenance, RecordView, WindowRow};
use super::html::Page;

/// What the report of a library diagnosis is made of.
#[derive(Debug, Clone, Copy)]
pub struct LibraryReport<'a> {
    /// Where it comes from.
    pub provenance: &'a Provenance,
    /// The record.
    pub record: &'a RecordView,
    /// The stream's summary.
    pub summary: &'a StreamSummary<Estimate>,
    /// The file-level estimate and its basis ([`crate::documents::library_verdict`]).
    pub verdict: (&'a Estimate, &'a str),
    /// Whether most windows held no usable signal.
    pub no_signal: bool,
    /// The match's components and `χ²` profile (order-line libraries).
    pub detail: Option<&'a MatchDetail>,
    /// The operating point matched at.
    pub operating_point: &'a OperatingPoint,
    /// BPFO of the library's support bearing at that point, Hz.
    pub bpfo_hz: f64,
    /// Orders of BPFO in the library's features.
    pub orders: u32,
    /// The library-free diagnosis of the representative window with the library's
    /// support bearing.
    pub library_free: Option<&'a BearingView>,
    /// Every window.
    pub windows: &'a [WindowRow],
    /// Every warning.
    pub warnings: &'a [String],
}

/// What the report of a library-free (bearing) diagnosis is made of.
#[derive(Debug, Clone, Copy)]
pub struct BearingReport<'a> {
    /// Where it comes from.
    pub provenance: &'a Provenance,
    /// The record.
    pub record: &'a RecordView,
    /// The verdict's class (`healthy`, `outer_race`, …) and confidence of the windows' vote.
    pub fault: &'a str,
    /// Its confidence, 0–1.
    pub confidence: f64,
    /// Windows diagnosed.
    pub window_count: u64,
    /// Windows without a usable signal.
    pub no_signal_windows: u64,
    /// The bearing's name.
    pub bearing: &'a str,
    /// The representative window's diagnosis and analyses.
    pub view: &'a BearingView,
    /// Every window.
    pub windows: &'a [WindowRow],
    /// Every warning.
    pub warnings: &'a [String],
}

fn file_name(p: &str) -> &str {
    p.rsplit(['/', '\\']).next().unwrap_or(p)
}

fn figure(page: &mut Page, chart: Result<Chart, &'static str>, what: &str, caption: &str) {
    match chart
        .map_err(|e| e.to_string())
        .and_then(|c| plot::svg(&c).map_err(|e| e.to_string()))
    {
        Ok(svg) => page.figure(&svg, caption),
        Err(e) => page.missing(what, &e),
    }
}

fn fmt_interval(i: &crate::diagnose::matcher::Interval, digits: usize) -> String {
    format!(
        "{:.d$} mm [{:.d$}, {:.d$}]",
        i.estimate,
        i.low,
        i.high,
        d = digits
    )
}

/// The waveform overview.
fn waveform_chart(record: &RecordView) -> Result<Chart, &'static str> {
    let meta = &record.window.meta;
    let pts = record
        .overview
        .polyline(meta.sample_rate_hz, record.start_time_s);
    if pts.is_empty() {
        return Err("no samples");
    }
    let start = record.window.meta.start_time_s;
    let end = start + record.window.len() as f64 / meta.sample_rate_hz;
    Ok(Chart::new(
        format!(
            "waveform ({} samples, min–max per {} samples)",
            record.overview.samples, record.overview.bucket
        ),
        Axis::linear("time (s)"),
        Axis::linear(format!("{} ({})", meta.channel, meta.units.symbol())),
    )
    .size(1000, 380)
    .legend(Legend::UpperRight)
    .with(Layer::Span {
        label: Some("representative window".into()),
        from: start,
        to: end,
        colour: Colour::ORANGE,
    })
    .with(Layer::Line {
        label: None,
        points: pts,
        colour: Colour::BLUE,
        dashed: false,
        width: 1,
    }))
}

/// The amplitude spectrum of the representative window up to `fmax`, peak-held into at
/// most 1600 points.
/// Points of a spectrum, and its bin width, Hz.
type Spectrum = (Vec<(f64, f64)>, f64);

fn spectrum_points(record: &RecordView, fmax: f64) -> Result<Spectrum, &'static str> {
    let w = &record.window;
    let fs = w.meta.sample_rate_hz;
    let mut plan = AmplitudeSpectrumPlan::new(w.len(), fs, WindowKind::Hann)
        .map_err(|_| "the window is too short for a spectrum")?;
    let df = plan.resolution_hz();
    let amp = plan
        .process(&w.samples)
        .map_err(|_| "the window holds a non-finite sample")?;
    let last = ((fmax / df).floor() as usize).min(amp.len().saturating_sub(1));
    let per = (last / 1600).max(1);
    let mut pts = Vec::with_capacity(last / per + 1);
    let mut k = 1;
    while k <= last {
        let end = (k + per).min(last + 1);
        let (mut best, mut at) = (f64::NEG_INFINITY, k);
        for (i, &a) in amp[k..end].iter().enumerate() {
            if a > best {
                best = a;
                at = k + i;
            }
        }
        if best > 0.0 {
            pts.push((at as f64 * df, best));
        }
        k = end;
    }
    Ok((pts, df))
}

fn library_spectrum_chart(r: &LibraryReport<'_>) -> Result<Chart, &'static str> {
    let fs = r.record.window.meta.sample_rate_hz;
    let exc = r.operating_point.excitation_hz;
    let fmax = (f64::from(r.orders + 1) * r.bpfo_hz)
        .max(3.4 * exc)
        .min(0.5 * fs);
    let (pts, df) = spectrum_points(r.record, fmax)?;
    let meta = &r.record.window.meta;
    Ok(Chart::new(
        format!(
            "spectrum of window {:.2}–{:.2} s (Hann, {:.2} Hz bins)",
            meta.start_time_s,
            meta.start_time_s + r.record.window.len() as f64 / fs,
            df
        ),
        Axis::linear("frequency (Hz)").range(0.0, fmax),
        Axis::log(format!("amplitude ({})", meta.units.symbol())),
    )
    .legend(Legend::UpperRight)
    .with(Layer::Guides {
        label: Some(format!("BPFO {:.2} Hz, orders 1–{}", r.bpfo_hz, r.orders)),
        at: (1..=r.orders)
            .map(|k| (f64::from(k) * r.bpfo_hz, k.to_string()))
            .collect(),
        colour: Colour::RED,
        dashed: true,
    })
    .with(Layer::Guides {
        label: Some(format!("excitation {exc} Hz and harmonics")),
        at: (1..=3)
            .map(|m| (f64::from(m) * exc, format!("{m}f")))
            .collect(),
        colour: Colour::ORANGE,
        dashed: false,
    })
    .with(Layer::Line {
        label: Some("amplitude spectrum".into()),
        points: pts,
        colour: Colour::BLUE,
        dashed: false,
        width: 1,
    }))
}

fn bearing_spectrum_chart(record: &RecordView, view: &BearingView) -> Result<Chart, &'static str> {
    let fs = record.window.meta.sample_rate_hz;
    let (pts, df) = spectrum_points(record, 0.5 * fs)?;
    let meta = &record.window.meta;
    let band = view.kurtogram.band;
    Ok(Chart::new(
        format!(
            "spectrum of window {:.2}–{:.2} s (Hann, {:.2} Hz bins, peak per point)",
            meta.start_time_s,
            meta.start_time_s + record.window.len() as f64 / fs,
            df
        ),
        Axis::linear("frequency (Hz)").range(0.0, 0.5 * fs),
        Axis::log(format!("amplitude ({})", meta.units.symbol())),
    )
    .legend(Legend::UpperRight)
    .with(Layer::Span {
        label: Some(format!(
            "kurtogram band {:.0}–{:.0} Hz",
            band.low_hz, band.high_hz
        )),
        from: band.low_hz,
        to: band.high_hz,
        colour: Colour::ORANGE,
    })
    .with(Layer::Line {
        label: Some("amplitude spectrum".into()),
        points: pts,
        colour: Colour::BLUE,
        dashed: false,
        width: 1,
    }))
}

/// The record's components against the best fit's (x: order of BPFO; `Re` left of it,
/// `Im` right).
fn orders_chart(d: &MatchDetail, units: &str) -> Chart {
    let pos = |c: &crate::diagnose::matcher::ComponentFit| {
        f64::from(c.order)
            + match c.part {
                "re" => -0.2,
                "im" => 0.2,
                _ => 0.0,
            }
    };
    let bar = |x: f64, y: f64, sd: f64| ErrorBar {
        x,
        y,
        low: y - 2.0 * sd,
        high: y + 2.0 * sd,
    };
    let compared: Vec<_> = d.components.iter().filter(|c| c.compared).collect();
    let skipped: Vec<_> = d.components.iter().filter(|c| !c.compared).collect();
    let kmax = d.components.iter().map(|c| c.order).max().unwrap_or(1);
    let mut c = Chart::new(
        format!(
            "order lines: record against the best fit ({} {:.1} mm, {:.4} mm deep)",
            d.least_at.0, d.least_at.1, d.least_at.2
        ),
        Axis::linear("order of BPFO k (|X1| at 1; Re Y_k left, Im Y_k right of k)")
            .range(0.4, f64::from(kmax) + 0.6)
            .ticks(Ticks::Integer),
        Axis::linear(format!("component ({units})")),
    )
    .legend(Legend::UpperRight);
    c.push(Layer::Level {
        label: None,
        y: 0.0,
        colour: Colour::LIGHT,
    });
    c.push(Layer::Points {
        label: Some("healthy entry".into()),
        points: compared
            .iter()
            .map(|x| (pos(x) + 0.06, x.healthy))
            .collect(),
        colour: Colour::GREY,
        radius: 4,
    });
    c.push(Layer::ErrorBars {
        label: Some("best fit ±2σ (library noise and model error)".into()),
        bars: compared
            .iter()
            .map(|x| bar(pos(x) + 0.06, x.fit, x.fit_sd))
            .collect(),
        colour: Colour::RED,
        radius: 5,
    });
    c.push(Layer::ErrorBars {
        label: Some("record ±2σ (its noise)".into()),
        bars: compared
            .iter()
            .map(|x| bar(pos(x) - 0.06, x.record, x.record_sd))
            .collect(),
        colour: Colour::BLUE,
        radius: 5,
    });
    if !skipped.is_empty() {
        c.push(Layer::Guides {
            label: Some("not compared (under an excitation line)".into()),
            at: skipped.iter().map(|x| (pos(x), String::new())).collect(),
            colour: Colour::ORANGE,
            dashed: true,
        });
    }
    c
}

/// The `χ²` profile over length, the 95 % interval shaded.
fn profile_chart(d: &MatchDetail, e: &Estimate) -> Chart {
    let mut c = Chart::new(
        format!(
            "χ² profile over length (least over depth; {} components)",
            d.dof
        ),
        Axis::linear("defect length L (mm)"),
        Axis::log("χ² (least over depth)"),
    )
    .legend(Legend::UpperRight);
    if e.defect {
        c.push(Layer::Span {
            label: Some(format!(
                "95 % interval {:.1}–{:.1} mm",
                e.length_mm.low, e.length_mm.high
            )),
            from: e.length_mm.low,
            to: e.length_mm.high,
            colour: Colour::ORANGE,
        });
    }
    for p in &d.profiles {
        c.push(Layer::Line {
            label: Some(p.shape.to_string()),
            points: p.points.clone(),
            colour: Colour::of_shape(p.shape),
            dashed: false,
            width: 2,
        });
    }
    c.push(Layer::Level {
        label: Some(format!("95 % set: χ² ≤ {:.1}", d.interval_cut)),
        y: d.interval_cut,
        colour: Colour::GREY,
    });
    if let Some(s) = &e.statistic {
        c.push(Layer::Level {
            label: Some(format!("healthy entry χ² {:.1}", s.chi2_healthy)),
            y: s.chi2_healthy,
            colour: Colour::GREEN,
        });
    }
    c.push(Layer::Points {
        label: Some(format!(
            "least χ² {:.1} at {:.1} mm",
            d.chi2_least, d.least_at.1
        )),
        points: vec![(d.least_at.1, d.chi2_least)],
        colour: Colour::BLACK,
        radius: 6,
    });
    c
}

/// The envelope spectrum of the winning evidence's spectrum.
fn ses_chart(view: &BearingView) -> Chart {
    let d = &view.diagnosis;
    let spectrum = d
        .evidence
        .first()
        .map_or("prewhitened_full_band", |e| e.spectrum);
    let a = if spectrum == "prewhitened_kurtogram_band" {
        &view.kurtogram
    } else {
        &view.full
    };
    let ev: Vec<&SeriesEvidence> = d
        .evidence
        .iter()
        .filter(|e| e.spectrum == spectrum)
        .collect();
    envelope_chart(
        a,
        &d.fault_frequencies,
        view.harmonics,
        &format!(
            "squared envelope spectrum, {} ({:.0}–{:.0} Hz)",
            spectrum.replace('_', " "),
            a.band.low_hz,
            a.band.high_hz
        ),
        &ev,
    )
}

/// The kurtogram with the chosen band outlined.
fn kurtogram_chart(view: &BearingView) -> Result<Chart, &'static str> {
    let k = view.kurtogram.kurtogram.as_ref().ok_or("no kurtogram")?;
    let h = 0.2;
    let cells: Vec<Cell> = k
        .levels
        .iter()
        .flat_map(|l| {
            l.sk.iter().enumerate().map(move |(i, &v)| Cell {
                x0: i as f64 * l.bandwidth_hz,
                x1: (i + 1) as f64 * l.bandwidth_hz,
                y0: l.level - h,
                y1: l.level + h,
                value: v,
            })
        })
        .collect();
    let mut c = Chart::new(
        format!(
            "fast kurtogram: band {:.0}–{:.0} Hz, level {:.1}, SK {:.2}",
            k.best_band.low_hz, k.best_band.high_hz, k.best_level, k.best_sk
        ),
        Axis::linear("frequency (Hz)"),
        Axis::linear("level (log2 of the band count)"),
    )
    .legend(Legend::UpperRight)
    .with(Layer::Cells { cells })
    .with(Layer::Outline {
        label: Some("chosen band".into()),
        from: (k.best_band.low_hz, k.best_level - h),
        to: (k.best_band.high_hz, k.best_level + h),
        colour: Colour::BLACK,
    });
    c.colour_bar = Some(ColourBar {
        label: "spectral kurtosis".into(),
        log: false,
        range: None,
    });
    Ok(c.size(1000, 460))
}

fn evidence_table(page: &mut Page, view: &BearingView) {
    let rows: Vec<Vec<String>> = view
        .diagnosis
        .evidence
        .iter()
        .map(|e| {
            vec![
                e.series.key().to_string(),
                e.spectrum.replace('_', " "),
                format!("{:.2}", e.base_hz),
                e.harmonics
                    .iter()
                    .map(|h| {
                        format!(
                            "{}×: {:+.1} dB{}",
                            h.order,
                            h.db_above_floor,
                            if h.detected && h.nearer_to.is_none() {
                                "*"
                            } else {
                                ""
                            }
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
                e.harmonics
                    .first()
                    .map_or(String::new(), |h| format!("{:.1}", h.threshold_db)),
                e.harmonics_found.to_string(),
                if e.present { "yes" } else { "no" }.to_string(),
            ]
        })
        .collect();
    page.table(
        &[
            "series",
            "spectrum",
            "fundamental (Hz)",
            "lines above the local floor (* counted)",
            "threshold (dB)",
            "found",
            "present",
        ],
        &rows,
    );
}

fn library_free_section(page: &mut Page, view: &BearingView, intro: &str) {
    page.heading(2, "Library-free diagnosis");
    let d = &view.diagnosis;
    page.para(
        Some("sub"),
        &format!(
            "{intro} Verdict: {} (confidence {:.2}, severity {}), window at {:.2} s. Method: {}.",
            d.fault.as_str(),
            d.confidence,
            d.severity.level,
            view.start_time_s,
            d.method
        ),
    );
    figure(
        page,
        Ok(ses_chart(view)),
        "envelope spectrum",
        "Squared envelope spectrum over its median, with the first harmonics of BPFO, BPFI and 2×BSF (dashed). \
         A line counts when it stands above the threshold over its local floor (purple marks: the threshold at each searched line; \
         grey dashed: the same threshold over the median floor); a fault needs its fundamental and a second harmonic.",
    );
    figure(
        page,
        kurtogram_chart(view),
        "kurtogram",
        "Spectral kurtosis of the whitened window by band and level (Antoni's fast kurtogram). The outlined band, demodulated for the kurtogram-band spectrum, is the one of largest SK among the bands wide enough for the envelope analysis of the fault frequencies (narrower bands may show a larger SK).",
    );
    evidence_table(page, view);
}

fn running_library_chart(windows: &[WindowRow]) -> Result<Chart, &'static str> {
    let bars: Vec<ErrorBar> = windows
        .iter()
        .filter_map(|w| {
            w.length_mm.map(|l| ErrorBar {
                x: w.start_time_s,
                y: l.estimate,
                low: l.low,
                high: l.high,
            })
        })
        .collect();
    let comb: Vec<(f64, crate::diagnose::matcher::Interval)> = windows
        .iter()
        .filter_map(|w| w.combined_length_mm.map(|c| (w.start_time_s, c)))
        .collect();
    if bars.is_empty() && comb.is_empty() {
        return Err("no window found a defect");
    }
    Ok(Chart::new(
        "running estimate of the length over the windows",
        Axis::linear("window start (s)"),
        Axis::linear("defect length L (mm)"),
    )
    .legend(Legend::UpperRight)
    .with(Layer::ErrorBars {
        label: Some("each window, 95 % interval".into()),
        bars,
        colour: Colour::BLUE,
        radius: 5,
    })
    .with(Layer::Line {
        label: Some("all windows so far, estimate".into()),
        points: comb.iter().map(|(t, c)| (*t, c.estimate)).collect(),
        colour: Colour::RED,
        dashed: false,
        width: 3,
    })
    .with(Layer::Line {
        label: Some("all windows so far, 95 % interval".into()),
        points: comb.iter().map(|(t, c)| (*t, c.low)).collect(),
        colour: Colour::RED,
        dashed: true,
        width: 2,
    })
    .with(Layer::Line {
        label: None,
        points: comb.iter().map(|(t, c)| (*t, c.high)).collect(),
        colour: Colour::RED,
        dashed: true,
        width: 2,
    }))
}

fn running_vote_chart(windows: &[WindowRow]) -> Result<Chart, &'static str> {
    if windows.is_empty() {
        return Err("no window");
    }
    let mut classes: Vec<&str> = windows.iter().map(|w| w.class.as_str()).collect();
    classes.sort_unstable();
    classes.dedup();
    let mut c = Chart::new(
        "running estimate over the windows",
        Axis::linear("window start (s)"),
        Axis::linear("confidence, vote share (0–1)").range(-0.02, 1.05),
    )
    .legend(Legend::LowerRight);
    for (i, class) in classes.iter().enumerate() {
        c.push(Layer::Points {
            label: Some(format!("window called {class}: its confidence")),
            points: windows
                .iter()
                .filter(|w| w.class == *class)
                .map(|w| (w.start_time_s, w.confidence))
                .collect(),
            colour: Colour::palette(i),
            radius: 4,
        });
    }
    let last = windows
        .last()
        .and_then(|w| w.running_class.clone())
        .unwrap_or_default();
    c.push(Layer::Line {
        label: Some(format!(
            "vote share of the leading class (at the end: {last})"
        )),
        points: windows
            .iter()
            .map(|w| (w.start_time_s, w.running_share))
            .collect(),
        colour: Colour::BLACK,
        dashed: false,
        width: 2,
    });
    Ok(c)
}

fn provenance_section(page: &mut Page, p: &Provenance) {
    page.heading(2, "Provenance");
    let mut rows = vec![("file".to_string(), p.file.clone())];
    match &p.file_sha256 {
        Some((h, n)) => {
            rows.push(("file SHA-256".into(), h.clone()));
            rows.push(("file size".into(), format!("{n} bytes")));
        }
        None => rows.push(("file SHA-256".into(), "(could not be read again)".into())),
    }
    if let Some(l) = &p.library {
        rows.push(("library".into(), l.file.clone()));
        rows.push((
            "library SHA-256".into(),
            l.sha256
                .clone()
                .unwrap_or_else(|| "(could not be read again)".into()),
        ));
        for (k, v) in &l.grid {
            rows.push((format!("library {k}"), v.clone()));
        }
    }
    for (k, v) in p.machine.iter().chain(&p.operating_point) {
        rows.push((k.clone(), v.clone()));
    }
    rows.push(("engine".into(), format!("feeddiag {}", p.engine_version)));
    rows.push(("command line".into(), p.command_line.clone()));
    page.facts_table(&rows, true);
}

fn record_facts(page: &mut Page, record: &RecordView) {
    let m = &record.window.meta;
    let n = record.overview.samples;
    page.facts_table(
        &[
            ("channel".into(), m.channel.clone()),
            ("units".into(), m.units.symbol().to_string()),
            ("sample rate".into(), format!("{} Hz", m.sample_rate_hz)),
            (
                "samples".into(),
                format!("{n} ({:.3} s)", n as f64 / m.sample_rate_hz),
            ),
        ],
        false,
    );
}

/// The HTML page of a library diagnosis.
pub fn library_html(r: &LibraryReport<'_>) -> String {
    let (e, basis) = r.verdict;
    let file = &r.provenance.file;
    let mut page = Page::new(&format!("feeddiag report: {}", file_name(file)));
    page.heading(1, &format!("Diagnosis of {}", file_name(file)));
    page.para(
        Some("sub"),
        &format!(
            "Matched against the signature library {} ({} windows; the verdict is of {basis}).",
            r.provenance
                .library
                .as_ref()
                .map_or("", |l| l.file.as_str()),
            r.summary.running.windows
        ),
    );
    let (kind, verdict) = if r.no_signal {
        (
            "unknown",
            "No usable signal (a dead or clipped sensor in most windows)".to_string(),
        )
    } else if e.no_match {
        ("unknown", "No good match in the library".to_string())
    } else if e.defect {
        ("defect", format!("Defect: {}", e.shape_phrase()))
    } else {
        ("healthy", "Healthy: no defect detected".to_string())
    };
    let mut facts = Vec::new();
    if e.defect {
        facts.push((
            "length L, 95 % interval".to_string(),
            fmt_interval(&e.length_mm, 1),
        ));
        facts.push((
            "depth H_d, 95 % interval".to_string(),
            format!(
                "{:.4} mm [{:.4}, {:.4}]{}",
                e.depth_mm.estimate,
                e.depth_mm.low,
                e.depth_mm.high,
                if e.depth_mm.saturated {
                    " saturated: at least the low bound"
                } else {
                    ""
                }
            ),
        ));
    }
    facts.push((
        "match quality".to_string(),
        format!("{:.2} (χ² tail probability of the fit)", e.match_quality),
    ));
    if let Some(s) = &e.statistic {
        facts.push((
            "detection".to_string(),
            format!(
                "χ² vs healthy {:.1} {} threshold {:.1} ({} components)",
                s.chi2_healthy,
                if s.chi2_healthy > s.threshold {
                    ">"
                } else {
                    "≤"
                },
                s.threshold,
                s.dof
            ),
        ));
        facts.push((
            "level ratio (RMS / healthy entry's)".to_string(),
            format!("{:.3}", s.level_ratio),
        ));
    }
    facts.push((
        "windows".to_string(),
        format!(
            "{} ({} without signal)",
            r.summary.running.windows, r.summary.no_signal_windows
        ),
    ));
    page.card(kind, &verdict, &facts, r.warnings);

    page.heading(2, "The record");
    record_facts(&mut page, r.record);
    figure(
        &mut page,
        waveform_chart(r.record),
        "waveform",
        "The whole record (minimum and maximum of each bucket of samples); shaded: the representative window, whose spectrum follows.",
    );
    figure(
        &mut page,
        library_spectrum_chart(r),
        "spectrum",
        "Amplitude spectrum of the representative window with the orders of BPFO (red, dashed) the library matches and the excitation's first three harmonics (orange), whose lines the extractor subtracts before measuring the orders. Foreign lines (other machines' tones) are not identified by this engine version.",
    );

    page.heading(2, "Library diagnosis");
    if let Some(d) = r.detail {
        figure(
            &mut page,
            Ok(orders_chart(d, r.record.window.meta.units.symbol())),
            "order lines",
            "The components the matcher compares: |X1| and the in-phase and quadrature parts of X2…XK referred to the fundamental's phase. Blue: the record (±2σ of its own noise); red: the library interpolated at the least-χ² point (±2σ of the library's noise and the model error); grey: the healthy entry.",
        );
        figure(
            &mut page,
            Ok(profile_chart(d, e)),
            "χ² profile",
            "χ² of the record against the library over the defect length, the least over depth for each shape; the length interval (shaded) is every point below the 95 % cut, one search step wider. Flat, overlapping shape curves mean the shapes cannot be told apart.",
        );
    } else {
        page.para(
            Some("note"),
            "This library has no order-line features: the generic feature distance was used, and it has no components or χ² profile to show.",
        );
    }
    let rows: Vec<Vec<String>> = e
        .nearest
        .iter()
        .map(|n| {
            vec![
                n.shape.to_string(),
                format!("{:.1}", n.length_mm),
                format!("{:.4}", n.depth_mm),
                format!("{:.2}", n.distance),
                n.index.to_string(),
            ]
        })
        .collect();
    page.heading(3, "Nearest library entries (at the operating point)");
    page.table(
        &[
            "shape",
            "length (mm)",
            "depth (mm)",
            "distance √χ²",
            "entry",
        ],
        &rows,
    );

    if let Some(v) = r.library_free {
        library_free_section(
            &mut page,
            v,
            "The same representative window through the envelope diagnosis with the library machine's support bearing (no library): an independent view of the same record.",
        );
    }

    page.heading(2, "Running estimate");
    figure(
        &mut page,
        running_library_chart(r.windows),
        "running estimate",
        "Each window's length estimate with its interval (blue), and all the windows so far matched together (red): its noise shrinks with the windows, the library's model error does not.",
    );
    figure(
        &mut page,
        running_vote_chart(r.windows),
        "window votes",
        "Each window's class and confidence, and the vote share of the leading class as the windows accumulate.",
    );
    provenance_section(&mut page, r.provenance);
    page.finish()
}

/// The HTML page of a library-free (bearing) diagnosis.
pub fn bearing_html(r: &BearingReport<'_>) -> String {
    let file = &r.provenance.file;
    let mut page = Page::new(&format!("feeddiag report: {}", file_name(file)));
    page.heading(1, &format!("Diagnosis of {}", file_name(file)));
    page.para(
        Some("sub"),
        &format!(
            "Envelope analysis for the bearing {} ({} windows; the verdict is the windows' vote).",
            r.bearing, r.window_count
        ),
    );
    let d = &r.view.diagnosis;
    let (kind, verdict) = match r.fault {
        "healthy" => ("healthy", "Healthy: no fault series present".to_string()),
        "no_signal" => (
            "unknown",
            "No usable signal (a dead or clipped sensor)".to_string(),
        ),
        f => ("defect", format!("Fault: {}", f.replace('_', " "))),
    };
    let best = d.evidence.first();
    let mut facts = vec![
        ("confidence".to_string(), format!("{:.2}", r.confidence)),
        (
            "severity (representative window)".to_string(),
            format!(
                "{} ({:.1} dB above the floor)",
                d.severity.level, d.severity.peak_db_above_floor
            ),
        ),
        (
            "kurtosis (Pearson, 3 Gaussian)".to_string(),
            format!("{:.2}", d.time.kurtosis),
        ),
        (
            "shaft speed".to_string(),
            format!(
                "{:.2} Hz ({:.0} rpm)",
                d.shaft_speed_hz,
                d.shaft_speed_hz * 60.0
            ),
        ),
    ];
    if let Some(b) = best.filter(|b| b.present) {
        facts.push((
            "evidence".to_string(),
            format!(
                "{} {:.2} Hz: {} harmonics, {:.1} dB over threshold",
                b.series.key(),
                b.base_hz,
                b.harmonics_found,
                b.score_db
            ),
        ));
    }
    facts.push((
        "windows".to_string(),
        format!(
            "{} ({} without signal)",
            r.window_count, r.no_signal_windows
        ),
    ));
    page.card(kind, &verdict, &facts, r.warnings);

    page.heading(2, "The record");
    record_facts(&mut page, r.record);
    figure(
        &mut page,
        waveform_chart(r.record),
        "waveform",
        "The whole record (minimum and maximum of each bucket of samples); shaded: the representative window (the most confident of the verdict's class).",
    );
    figure(
        &mut page,
        bearing_spectrum_chart(r.record, r.view),
        "spectrum",
        "Amplitude spectrum of the representative window; shaded: the band the kurtogram chose for demodulation.",
    );
    let f = &d.fault_frequencies;
    page.facts_table(
        &[
            ("shaft".into(), format!("{:.3} Hz", f.shaft_hz)),
            ("BPFO".into(), format!("{:.3} Hz", f.bpfo_hz)),
            ("BPFI".into(), format!("{:.3} Hz", f.bpfi_hz)),
            (
                "BSF (2×BSF)".into(),
                format!("{:.3} Hz ({:.3} Hz)", f.bsf_hz, 2.0 * f.bsf_hz),
            ),
            ("FTF".into(), format!("{:.3} Hz", f.ftf_hz)),
        ],
        false,
    );
    library_free_section(&mut page, r.view, "The representative window's evidence.");
    page.heading(2, "Running estimate");
    figure(
        &mut page,
        running_vote_chart(r.windows),
        "window votes",
        "Each window's verdict and confidence, and the vote share of the leading class as the windows accumulate.",
    );
    provenance_section(&mut page, r.provenance);
    page.finish()
}

#[cfg(test)]
mod tests {
    use super::super::collect::Overview;
    use super::*;
    use crate::record::{Record, RecordMeta};

    /// A file whose clock starts at 0.5 s (the MCAP examples: the settle is cut off):
    /// the waveform and the representative window are drawn on one clock, the window
    /// inside the record.
    #[test]
    fn waveform_and_window_share_the_file_clock() {
        let fs = 10_000.0;
        let mut overview = Overview::new(256);
        overview.push(&vec![0.0; 30_000]);
        let mut meta = RecordMeta::new(fs, "x");
        meta.start_time_s = 2.5;
        let view = RecordView {
            overview,
            start_time_s: 0.5,
            window: Record::new(vec![0.0; 10_000], meta),
        };
        let chart = waveform_chart(&view).unwrap();
        let (mut t_min, mut t_max, mut span) = (f64::INFINITY, f64::NEG_INFINITY, None);
        for layer in &chart.layers {
            match layer {
                Layer::Line { points, .. } => {
                    for &(t, _) in points {
                        t_min = t_min.min(t);
                        t_max = t_max.max(t);
                    }
                }
                Layer::Span { from, to, .. } => span = Some((*from, *to)),
                _ => {}
            }
        }
        let (from, to) = span.unwrap();
        assert!((0.5..0.51).contains(&t_min), "waveform starts at {t_min}");
        assert!((3.49..=3.5).contains(&t_max), "waveform ends at {t_max}");
        assert_eq!((from, to), (2.5, 3.5));
    }
}
