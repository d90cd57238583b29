//! The HTML reports (`diagnose --report`, `eval --report`) rendered in a real browser:
//! headless Chromium (Debian's `chromium`) takes a screenshot of each page, the test
//! checks that the screenshot is not blank (its pixels are not one colour) and that the
//! page made no network request: Chromium runs with every host name unresolvable and a
//! proxy that is a socket of this test, so any request (http, https, a font, an image)
//! reaches the socket, which records its host; the browser's own background requests
//! (its update and time services: `BROWSER_HOSTS`, and whatever a blank page asks for)
//! are left out; a control page with a remote image must be caught (the check can
//! fail). The page's HTML is also checked for anything that names a resource (`src=`,
//! `href=`, `url(`, `@import`, `<script`, `http://`, `https://`). The shipped example's
//! report must be under 1 MB.
//!
//! Without Chromium the test says so and passes, except under `CI=true`, where it fails
//! (`.ci/run` installs it). CWRU 130 is read from `../shared/data/` (or
//! `$FEEDDIAG_DATA`), skipped when absent.

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_feeddiag")
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn chromium() -> Option<PathBuf> {
    for name in ["chromium", "chromium-browser"] {
        for dir in std::env::var_os("PATH")
            .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
            .unwrap_or_default()
        {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

fn data_dir() -> Option<PathBuf> {
    let d = std::env::var_os("FEEDDIAG_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo("../shared/data"));
    d.join("cwru/130.mat").is_file().then_some(d)
}

/// Hosts Chromium 156 (Debian) asks for on its own, whatever the page, despite
/// `--disable-background-networking` and `--disable-component-update`: the component
/// updater, network time, account sign-in, safe browsing. Requests to them are the
/// browser's, not the page's (a blank page makes them too); every other host is the
/// page's.
const BROWSER_HOSTS: &[&str] = &[
    "update.googleapis.com",
    "clients1.google.com",
    "clients2.google.com",
    "accounts.google.com",
    "redirector.gvt1.com",
    "safebrowsing.googleapis.com",
    "optimizationguide-pa.googleapis.com",
    "content-autofill.googleapis.com",
    "www.google.com",
];

/// A socket that records the host of each request made to it (Chromium's proxy).
struct Proxy {
    port: u16,
    hosts: Arc<Mutex<Vec<String>>>,
}

/// The host of a proxy request's first line (`CONNECT host:443 …`, `GET http://host/… …`).
fn host_of(line: &str) -> String {
    let target = line.split_whitespace().nth(1).unwrap_or("");
    let t = target
        .trim_start_matches("http://")
        .trim_start_matches("https://")
        .trim_start_matches("ws://");
    let hostport = t.split('/').next().unwrap_or("");
    hostport
        .rsplit_once(':')
        .map_or(hostport, |(h, _)| h)
        .to_ascii_lowercase()
}

impl Proxy {
    fn start() -> Proxy {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = l.local_addr().unwrap().port();
        let hosts = Arc::new(Mutex::new(Vec::new()));
        let h = Arc::clone(&hosts);
        std::thread::spawn(move || {
            for s in l.incoming() {
                let Ok(mut s) = s else { break };
                let _ = s.set_read_timeout(Some(Duration::from_millis(300)));
                let mut buf = [0u8; 2048];
                let n = s.read(&mut buf).unwrap_or(0);
                let text = String::from_utf8_lossy(&buf[..n]);
                let line = text.lines().next().unwrap_or("(no request line)");
                h.lock().unwrap().push(host_of(line));
                // Dropped: the request fails, the page goes on.
            }
        });
        Proxy { port, hosts }
    }
}

/// Chromium's screenshot of `page` (1200 × 2400 px) and the hosts its proxy was asked
/// for, those of [`BROWSER_HOSTS`] and of `baseline` left out.
fn screenshot(
    chrome: &Path,
    page: &Path,
    out: &Path,
    profile: &Path,
    baseline: &[String],
) -> Vec<String> {
    let proxy = Proxy::start();
    let status = Command::new(chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--no-first-run",
            "--no-default-browser-check",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--disable-default-apps",
            "--metrics-recording-only",
            "--window-size=1200,2400",
        ])
        .arg(format!("--proxy-server=http://127.0.0.1:{}", proxy.port))
        .arg("--proxy-bypass-list=<-loopback>")
        .arg("--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1")
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", out.display()))
        .arg(format!("file://{}", page.display()))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("chromium runs");
    assert!(status.success(), "chromium failed on {}", page.display());
    // Let a late connection land before counting.
    std::thread::sleep(Duration::from_millis(400));
    let mut hosts = proxy.hosts.lock().unwrap().clone();
    hosts.retain(|h| !BROWSER_HOSTS.contains(&h.as_str()) && !baseline.contains(h));
    hosts
}

/// The pixels of an 8-bit RGB or RGBA PNG (Chromium's screenshots), decoded here.
fn png_pixels(bytes: &[u8]) -> (usize, usize, Vec<[u8; 3]>) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let (mut w, mut h, mut ct) = (0usize, 0usize, 0u8);
    let mut idat = Vec::new();
    let mut i = 8;
    while i + 8 <= bytes.len() {
        let len = u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
        let kind = &bytes[i + 4..i + 8];
        let body = &bytes[i + 8..i + 8 + len];
        match kind {
            b"IHDR" => {
                w = u32::from_be_bytes(body[0..4].try_into().unwrap()) as usize;
                h = u32::from_be_bytes(body[4..8].try_into().unwrap()) as usize;
                assert_eq!(body[8], 8, "bit depth");
                ct = body[9];
                assert_eq!(body[12], 0, "interlaced PNG");
            }
            b"IDAT" => idat.extend_from_slice(body),
            _ => {}
        }
        i += 12 + len;
    }
    let bpp = match ct {
        2 => 3,
        6 => 4,
        c => panic!("PNG colour type {c}"),
    };
    let mut raw = Vec::new();
    flate2::read::ZlibDecoder::new(&idat[..])
        .read_to_end(&mut raw)
        .unwrap();
    let stride = w * bpp;
    assert_eq!(raw.len(), h * (stride + 1), "PNG data length");
    let mut out = vec![0u8; h * stride];
    for y in 0..h {
        let f = raw[y * (stride + 1)];
        let line = &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        for x in 0..stride {
            let a = if x >= bpp {
                out[y * stride + x - bpp]
            } else {
                0
            };
            let b = if y > 0 { out[(y - 1) * stride + x] } else { 0 };
            let c = if x >= bpp && y > 0 {
                out[(y - 1) * stride + x - bpp]
            } else {
                0
            };
            let v = match f {
                0 => line[x],
                1 => line[x].wrapping_add(a),
                2 => line[x].wrapping_add(b),
                3 => line[x].wrapping_add(((u16::from(a) + u16::from(b)) / 2) as u8),
                4 => {
                    let p = i16::from(a) + i16::from(b) - i16::from(c);
                    let (pa, pb, pc) = (
                        (p - i16::from(a)).abs(),
                        (p - i16::from(b)).abs(),
                        (p - i16::from(c)).abs(),
                    );
                    let pr = if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    };
                    line[x].wrapping_add(pr)
                }
                f => panic!("PNG filter {f}"),
            };
            out[y * stride + x] = v;
        }
    }
    let px = out.chunks(bpp).map(|p| [p[0], p[1], p[2]]).collect();
    (w, h, px)
}

/// The share of pixels unlike the top-left one, and how many colours there are.
fn ink(png: &Path) -> (f64, usize) {
    let (w, h, px) = png_pixels(&std::fs::read(png).unwrap());
    assert!(w > 0 && h > 0);
    let bg = px[0];
    let inked = px.iter().filter(|p| **p != bg).count();
    let mut colours: Vec<[u8; 3]> = px.clone();
    colours.sort_unstable();
    colours.dedup();
    (inked as f64 / px.len() as f64, colours.len())
}

/// What in the HTML could make the browser fetch something.
fn references(html: &str) -> Vec<&'static str> {
    let lower = html.to_ascii_lowercase();
    [
        "src=", "href=", "url(", "@import", "<script", "http://", "https://", "<link", "<iframe",
        "<object", "<embed",
    ]
    .into_iter()
    .filter(|p| lower.contains(p))
    .collect()
}

fn run(args: &[&str]) {
    let out = Command::new(bin()).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "feeddiag {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn check_page(chrome: &Path, dir: &Path, page: &Path, baseline: &[String]) {
    let html = std::fs::read_to_string(page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<svg"), "{}: no chart", page.display());
    let refs = references(&html);
    assert!(
        refs.is_empty(),
        "{}: names resources: {refs:?}",
        page.display()
    );
    let name = page.file_stem().unwrap().to_string_lossy().into_owned();
    let png = dir.join(format!("{name}.png"));
    let hosts = screenshot(
        chrome,
        page,
        &png,
        &dir.join(format!("profile-{name}")),
        baseline,
    );
    assert!(
        hosts.is_empty(),
        "{}: the page made network requests to {hosts:?}",
        page.display()
    );
    let (share, colours) = ink(&png);
    assert!(
        share > 0.03 && colours > 16,
        "{}: the screenshot is blank ({:.2} % inked, {colours} colours)",
        page.display(),
        100.0 * share
    );
}

#[test]
fn reports_render_in_chromium_without_network() {
    let Some(chrome) = chromium() else {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("chromium is not installed (CI=true: .ci/run installs Debian's chromium)");
        }
        eprintln!("skipped: chromium is not installed (apt-get install chromium)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    // The browser's own requests: those of a blank page.
    let blank = d.join("blank.html");
    std::fs::write(
        &blank,
        "<!DOCTYPE html><html><body><p>blank</p></body></html>",
    )
    .unwrap();
    let baseline = screenshot(
        &chrome,
        &blank,
        &d.join("blank.png"),
        &d.join("profile-blank"),
        &[],
    );
    eprintln!("hosts Chromium asks for on its own beyond the known ones: {baseline:?}");
    // The control: a page with a remote image must be caught.
    let control = d.join("control.html");
    std::fs::write(
        &control,
        "<!DOCTYPE html><html><body><p>control</p><img src=\"http://feeddiag-report-test.invalid/x.png\"></body></html>",
    )
    .unwrap();
    let hosts = screenshot(
        &chrome,
        &control,
        &d.join("control.png"),
        &d.join("profile-control"),
        &baseline,
    );
    assert!(
        hosts.iter().any(|h| h == "feeddiag-report-test.invalid"),
        "the network check missed the request of a page that makes one: {hosts:?}"
    );

    // The shipped example against the shipped library.
    let example = d.join("example.html");
    run(&[
        "diagnose",
        repo("signatures/liu2023/examples/half-sine_4.3mm.mcap")
            .to_str()
            .unwrap(),
        "--library",
        repo("signatures/liu2023/library.jsonl").to_str().unwrap(),
        "--report",
        example.to_str().unwrap(),
    ]);
    let size = std::fs::metadata(&example).unwrap().len();
    assert!(
        size < 1_000_000,
        "the example's report is {size} bytes (at most 1 MB)"
    );
    let html = std::fs::read_to_string(&example).unwrap();
    for part in [
        // The example's shapes share too evenly for one to be named (share 0.40 < 2/3).
        "Defect: shape undetermined (half-sine most likely",
        "χ² profile",
        "order lines",
        "Provenance",
        "SHA-256",
        "kurtogram",
    ] {
        assert!(html.contains(part), "the example's report lacks '{part}'");
    }
    check_page(&chrome, d, &example, &baseline);

    // A small evaluation.
    let eval = d.join("eval.html");
    run(&[
        "eval",
        "--library",
        repo("signatures/liu2023/library.jsonl").to_str().unwrap(),
        "--cases",
        "6",
        "--healthy",
        "6",
        "--seed",
        "31",
        "--report",
        eval.to_str().unwrap(),
    ]);
    check_page(&chrome, d, &eval, &baseline);

    // CWRU 130 (outer race, 0.007 in) with the drive-end bearing.
    match data_dir() {
        Some(data) => {
            let cwru = d.join("cwru130.html");
            run(&[
                "diagnose",
                data.join("cwru/130.mat").to_str().unwrap(),
                "--bearing",
                "skf-6205",
                "--report",
                cwru.to_str().unwrap(),
            ]);
            let html = std::fs::read_to_string(&cwru).unwrap();
            assert!(
                html.contains("Fault: outer race"),
                "CWRU 130 is an outer-race fault"
            );
            check_page(&chrome, d, &cwru, &baseline);
        }
        None => eprintln!(
            "CWRU 130 skipped: ../shared/data/cwru/130.mat is absent (or set FEEDDIAG_DATA)"
        ),
    }
}
