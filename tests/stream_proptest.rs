//! Property: for any window, hop, stream length and chunking, the streaming diagnoser
//! emits the same windows — window k holds exactly samples [k·hop, k·hop + window) — and
//! the same running estimate as when the stream is pushed whole.

use feeddiag::diagnose::stream::{
    StreamConfig, StreamingDiagnoser, WindowEstimate, WindowEstimator, WindowReport,
};
use feeddiag::record::{Record, RecordMeta};
use proptest::prelude::*;

/// Keeps the window's samples; votes by the sign of their sum.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
struct Kept {
    samples: Vec<f64>,
}
impl WindowEstimate for Kept {
    fn class(&self) -> &str {
        if self.samples.iter().sum::<f64>() >= 0.0 {
            "pos"
        } else {
            "neg"
        }
    }
    fn confidence(&self) -> f64 {
        self.samples.first().map_or(0.0, |v| v.abs().min(1.0))
    }
}
struct KeepEst;
impl WindowEstimator for KeepEst {
    type Estimate = Kept;
    type Error = std::convert::Infallible;
    fn estimate(&mut self, w: &Record) -> Result<Kept, Self::Error> {
        Ok(Kept {
            samples: w.samples.clone(),
        })
    }
    fn replan(&self, _len: usize) -> Result<Self, Self::Error> {
        Ok(KeepEst)
    }
}

fn run(x: &[f64], w: usize, h: usize, chunks: &[usize]) -> Vec<WindowReport<Kept>> {
    let cfg = StreamConfig {
        window_s: w as f64,
        hop_s: Some(h as f64),
    };
    let mut d = StreamingDiagnoser::new(RecordMeta::new(1.0, "x"), cfg, KeepEst).unwrap();
    let mut out = Vec::new();
    let mut pos = 0;
    let mut i = 0;
    while pos < x.len() {
        let k = chunks
            .get(i % chunks.len().max(1))
            .copied()
            .unwrap_or(x.len())
            .clamp(1, x.len() - pos);
        out.extend(d.push(&x[pos..pos + k]).unwrap());
        pos += k;
        i += 1;
    }
    out.extend(d.finish().unwrap());
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]
    #[test]
    fn chunking_never_changes_the_windows(
        w in 1usize..50,
        h in 1usize..70,
        n in 1usize..400,
        chunks in prop::collection::vec(1usize..120, 1..20),
    ) {
        let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 200) as f64 / 100.0 - 1.0).collect();
        let whole = run(&x, w, h, &[]);
        let chunked = run(&x, w, h, &chunks);
        prop_assert_eq!(&whole, &chunked);
        if n < w {
            prop_assert_eq!(whole.len(), 1);
            prop_assert_eq!(&whole[0].estimate.samples, &x);
        } else {
            prop_assert_eq!(whole.len(), (n - w) / h + 1);
            for r in &whole {
                let s = r.start_sample as usize;
                prop_assert_eq!(s, r.window as usize * h);
                prop_assert_eq!(&r.estimate.samples[..], &x[s..s + w]);
            }
        }
    }
}
