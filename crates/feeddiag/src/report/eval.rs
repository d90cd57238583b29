//! The report of an evaluation (`feeddiag eval --report`): its settings, the scores as
//! tables (overall, by shape, the shape confusion) and the charts of `eval --plot` with
//! the length error against the depth.

use crate::diagnose::eval::EvalReport;
use crate::diagnose::plot::eval_charts;
use crate::library::DefectShape;
use crate::plot::{self, Axis, Chart, Colour, Layer, Legend};

use super::collect::Provenance;
use super::html::Page;

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1} %", 100.0 * x)
    } else {
        "–".into()
    }
}

fn mm(x: f64, d: usize) -> String {
    if x.is_finite() {
        format!("{x:.d$}")
    } else {
        "–".into()
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[(v.len() - 1) / 2]
    }
}

fn error_chart(r: &EvalReport) -> Chart {
    let mut c = Chart::new(
        "length error against depth (detected defects)",
        Axis::log("true depth H_d (mm)"),
        Axis::linear("length estimate − truth (mm)"),
    )
    .size(1000, 460)
    .legend(Legend::UpperRight);
    c.push(Layer::Level {
        label: None,
        y: 0.0,
        colour: Colour::GREY,
    });
    c.push(Layer::Guides {
        label: Some("saturation depth 0.0024 mm".into()),
        at: vec![(crate::diagnose::matcher::SATURATION_DEPTH_MM, String::new())],
        colour: Colour::GREY,
        dashed: true,
    });
    for shape in [
        DefectShape::Rectangle,
        DefectShape::HalfSine,
        DefectShape::Triangle,
    ] {
        c.push(Layer::Points {
            label: Some(shape.name().to_string()),
            points: r
                .cases
                .iter()
                .filter(|x| x.case.shape == shape && x.defect)
                .map(|x| (x.case.depth_mm, x.length_mm[0] - x.case.length_mm))
                .collect(),
            colour: Colour::of_shape(shape.name()),
            radius: 4,
        });
    }
    c
}

/// The HTML page of an evaluation.
pub fn eval_html(r: &EvalReport, provenance: &Provenance) -> String {
    let s = &r.spec;
    let lib = provenance.library.as_ref().map_or("", |l| l.file.as_str());
    let mut page = Page::new(&format!("feeddiag evaluation: {lib}"));
    page.heading(1, "Evaluation of the library matcher");
    page.para(
        Some("sub"),
        &format!(
            "{} defect and {} healthy simulated cases off the grid nodes, matched against {lib}.",
            s.cases, s.healthy
        ),
    );
    page.facts_table(
        &[
            ("seed".into(), s.seed.to_string()),
            ("SNR".into(), format!("{} dB", s.snr_db)),
            (
                "operating points".into(),
                format!("{:?}", s.operating).to_lowercase(),
            ),
            ("windows per case".into(), s.windows.to_string()),
            (
                "detection counted from a drop of".into(),
                format!("{} mm", s.min_drop_mm),
            ),
        ],
        false,
    );
    page.heading(2, "Scores");
    let e = &r.length_error_mm;
    let d = &r.depth_error_mm;
    page.table(
        &["measure", "value", "note"],
        &[
            vec![
                "detection".into(),
                pct(r.detection_rate),
                format!(
                    "{} defects with drop ≥ {} mm; all defects {}",
                    r.detection_cases,
                    s.min_drop_mm,
                    pct(r.detection_rate_all)
                ),
            ],
            vec![
                "false alarms".into(),
                pct(r.false_alarm_rate),
                format!("95 % upper bound {}", pct(r.false_alarm_upper95)),
            ],
            vec![
                "length error median (mm)".into(),
                mm(e.median, 3),
                format!(
                    "p90 {} mm, max {} mm, n {}",
                    mm(e.p90, 3),
                    mm(e.max, 3),
                    e.n
                ),
            ],
            vec![
                "length interval holds the truth".into(),
                pct(r.length_coverage),
                String::new(),
            ],
            vec![
                "depth error median (mm)".into(),
                mm(d.median, 4),
                format!("p90 {} mm, n {} (below saturation)", mm(d.p90, 4), d.n),
            ],
            vec![
                "depth interval holds the truth".into(),
                pct(r.depth_coverage),
                String::new(),
            ],
            vec![
                "reported saturated".into(),
                pct(r.saturated_share),
                String::new(),
            ],
            vec![
                "shape right".into(),
                pct(r.shape_accuracy),
                format!("below saturation {}", pct(r.shape_accuracy_unsaturated)),
            ],
            vec!["no good match".into(), pct(r.no_match_rate), String::new()],
        ],
    );
    page.heading(3, "By true shape");
    let mut rows = Vec::new();
    for shape in [
        DefectShape::Rectangle,
        DefectShape::HalfSine,
        DefectShape::Triangle,
    ] {
        let cases: Vec<_> = r.cases.iter().filter(|c| c.case.shape == shape).collect();
        let det: Vec<_> = cases.iter().filter(|c| c.defect).collect();
        let errs: Vec<f64> = det
            .iter()
            .map(|c| (c.length_mm[0] - c.case.length_mm).abs())
            .collect();
        let cover = det
            .iter()
            .filter(|c| c.length_mm[1] <= c.case.length_mm && c.case.length_mm <= c.length_mm[2])
            .count();
        let right = det.iter().filter(|c| c.shape == shape.name()).count();
        let frac = |k: usize| {
            if det.is_empty() {
                f64::NAN
            } else {
                k as f64 / det.len() as f64
            }
        };
        rows.push(vec![
            shape.name().to_string(),
            cases.len().to_string(),
            det.len().to_string(),
            mm(median(errs), 3),
            pct(frac(cover)),
            pct(frac(right)),
        ]);
    }
    page.table(
        &[
            "shape",
            "cases",
            "detected",
            "length error median (mm)",
            "interval holds truth",
            "shape right",
        ],
        &rows,
    );
    page.heading(
        3,
        "Shape confusion (detected defects: true by row, estimated by column)",
    );
    let rows: Vec<Vec<String>> = r
        .shapes
        .iter()
        .zip(&r.shape_confusion)
        .map(|(s, row)| {
            std::iter::once((*s).to_string())
                .chain(row.iter().map(ToString::to_string))
                .collect()
        })
        .collect();
    let mut head = vec!["true \\ estimated"];
    head.extend(r.shapes.iter().copied());
    page.table(&head, &rows);

    page.heading(2, "Charts");
    let [left, right] = eval_charts(r);
    for (c, caption) in [
        (left, "Estimated against true length with the reported 95 % intervals, by true shape; the grey line is the truth."),
        (right, "Called defective (1) or healthy (0) against the drop H(B, L) of the defect (jittered); healthy cases at the left edge."),
        (error_chart(r), "The length error of each detected defect against its depth: beyond the saturation depth the ball leaves the ramps of half-sine and triangle profiles."),
    ] {
        match plot::svg(&c.size(1000, 560)) {
            Ok(svg) => page.figure(&svg, caption),
            Err(e) => page.missing(caption, &e.to_string()),
        }
    }
    page.heading(2, "Provenance");
    let mut rows = Vec::new();
    if let Some(l) = &provenance.library {
        rows.push(("library".to_string(), l.file.clone()));
        rows.push((
            "library SHA-256".to_string(),
            l.sha256
                .clone()
                .unwrap_or_else(|| "(could not be read again)".into()),
        ));
        for (k, v) in &l.grid {
            rows.push((format!("library {k}"), v.clone()));
        }
    }
    rows.push((
        "engine".into(),
        format!("feeddiag {}", provenance.engine_version),
    ));
    rows.push(("command line".into(), provenance.command_line.clone()));
    page.facts_table(&rows, true);
    page.finish()
}
