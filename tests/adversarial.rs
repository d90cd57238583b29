//! Adversarial inputs, one table per class of issue 13: each case runs the binary in a
//! child process under a 1 GiB address-space limit (`ulimit -v` in `sh`, so that a
//! regression fails with an allocation error instead of swapping the machine) and a time
//! limit, and must either exit 2 with a message naming the input and the limit (or what
//! was expected), or give the right answer.
//!
//! The limit is set by `sh -c 'ulimit -v …; exec feeddiag …'` rather than by `setrlimit`
//! in a `pre_exec` hook, which would need `unsafe` (the hook runs between fork and exec);
//! `ulimit -v` is POSIX `sh`. The classes:
//! 1. unbounded reads of files that are not recordings (`/dev/zero`, `/dev/urandom`);
//! 2. allocations sized by values the help allows;
//! 3. whole-record feature extraction (`features` must stream);
//! 4. nonsense answered with a confident verdict (dead sensor, unresolvable fault
//!    frequencies, unstable solvers, absurd calibration targets);
//! 5. flags silently ignored or contradicting the file;
//! 6. data lost or overwritten;
//! 7. messages (causes once, negative numbers, names, warnings on stderr, help).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use feeddiag::io::write_record;
use feeddiag::record::{Record, RecordMeta, Units};
use wait_timeout::ChildExt;

/// Address-space limit of every child, KiB (1 GiB).
const AS_LIMIT_KIB: u64 = 1 << 20;
/// Time limit of a child.
const TIMEOUT: Duration = Duration::from_secs(60);

/// What a child did.
struct Out {
    code: i32,
    stdout: String,
    stderr: String,
    secs: f64,
}

impl Out {
    fn says(&self, needle: &str) -> bool {
        self.stderr.contains(needle) || self.stdout.contains(needle)
    }
}

/// Run `feeddiag args` in `dir` under the limits, stdin from `stdin` (a file) or empty.
fn run(dir: &Path, args: &[&str], stdin: Option<&Path>) -> Out {
    let out_path = dir.join(".stdout");
    let err_path = dir.join(".stderr");
    let mut c = Command::new("sh");
    c.arg("-c")
        .arg(format!("ulimit -v {AS_LIMIT_KIB} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_feeddiag"))
        .args(args)
        .current_dir(dir)
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap());
    match stdin {
        Some(p) => c.stdin(std::fs::File::open(p).unwrap()),
        None => c.stdin(Stdio::null()),
    };
    let start = Instant::now();
    let mut child = c.spawn().expect("spawn sh");
    let status = match child.wait_timeout(TIMEOUT).unwrap() {
        Some(s) => s,
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{args:?} did not finish within {TIMEOUT:?}");
        }
    };
    Out {
        code: status.code().unwrap_or(-1),
        stdout: std::fs::read_to_string(&out_path).unwrap_or_default(),
        stderr: std::fs::read_to_string(&err_path).unwrap_or_default(),
        secs: start.elapsed().as_secs_f64(),
    }
}

/// Expect exit 2 with every needle in the message, no panic, no allocation failure.
fn refused(dir: &Path, args: &[&str], stdin: Option<&Path>, needles: &[&str]) -> Out {
    let o = run(dir, args, stdin);
    assert_eq!(
        o.code, 2,
        "{args:?}: exit {} (expected 2) after {:.1} s: {}",
        o.code, o.secs, o.stderr
    );
    for n in needles {
        assert!(
            o.stderr.contains(n),
            "{args:?}: message does not name '{n}': {}",
            o.stderr
        );
    }
    for bad in ["panicked", "memory allocation of", "internal"] {
        assert!(!o.stderr.contains(bad), "{args:?}: {}", o.stderr);
    }
    o
}

/// Expect exit 0.
fn accepted(dir: &Path, args: &[&str], stdin: Option<&Path>) -> Out {
    let o = run(dir, args, stdin);
    assert_eq!(o.code, 0, "{args:?}: exit {}: {}", o.code, o.stderr);
    o
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (2.0 * std::f64::consts::PI * self.uniform()).cos()
    }
}

/// `secs` s at 12 kHz of an SKF 6205 at 1797 rpm: shaft lines and noise, with impacts at
/// BPFO ringing at 3.5 kHz if `fault` (the synthetic outer-race fault of
/// `tests/diagnose_synthetic.rs`), in g, the speed in the metadata.
fn bearing_record(secs: f64, fault: bool, seed: u64) -> Record {
    use std::f64::consts::PI;
    let (fs, shaft) = (12_000.0, 1797.0 / 60.0);
    let bpfo = 3.5848 * shaft;
    let n = (fs * secs) as usize;
    let mut rng = Rng(seed | 1);
    let mut x: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            0.5 * (2.0 * PI * shaft * t).sin() + 0.3 * rng.gauss()
        })
        .collect();
    if fault {
        let mut t0 = 0.003;
        while t0 < secs {
            let start = (t0 * fs) as usize;
            for (j, v) in x.iter_mut().skip(start).take(120).enumerate() {
                let t = j as f64 / fs;
                *v += 2.5 * (-0.04 * 2.0 * PI * 3500.0 * t).exp() * (2.0 * PI * 3500.0 * t).sin();
            }
            t0 += 1.0 / bpfo;
        }
    }
    let mut meta = RecordMeta::new(fs, "DE");
    meta.units = Units::StandardGravity;
    meta.shaft_speed_hz = Some(shaft);
    meta.source = "synthetic".into();
    Record::new(x, meta)
}

fn write(dir: &Path, name: &str, r: &Record) -> PathBuf {
    let p = dir.join(name);
    write_record(&p, r).unwrap();
    p
}

/// Raw little-endian f32 samples.
fn f32le(dir: &Path, name: &str, x: &[f64]) -> PathBuf {
    let p = dir.join(name);
    let b: Vec<u8> = x.iter().flat_map(|v| (*v as f32).to_le_bytes()).collect();
    std::fs::write(&p, b).unwrap();
    p
}

/// A MAT v5 data element.
fn el(typ: u32, d: &[u8]) -> Vec<u8> {
    let mut v = typ.to_le_bytes().to_vec();
    v.extend((d.len() as u32).to_le_bytes());
    v.extend(d);
    while !v.len().is_multiple_of(8) {
        v.push(0);
    }
    v
}

/// A MAT v5 double matrix `name` of `dims` (column-major `re`, optional `im`).
fn mat_var(name: &str, dims: &[i32], re: &[f64], im: Option<&[f64]>) -> Vec<u8> {
    let flags: u8 = if im.is_some() { 0x08 } else { 0 };
    let mut body = el(6, &[6, flags, 0, 0, 0, 0, 0, 0]);
    let d: Vec<u8> = dims.iter().flat_map(|x| x.to_le_bytes()).collect();
    body.extend(el(5, &d));
    body.extend(el(1, name.as_bytes()));
    body.extend(el(
        9,
        &re.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>(),
    ));
    if let Some(im) = im {
        body.extend(el(
            9,
            &im.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>(),
        ));
    }
    el(14, &body)
}

fn mat_file(dir: &Path, name: &str, vars: &[Vec<u8>]) -> PathBuf {
    let mut m = vec![b' '; 128];
    m[..10].copy_from_slice(b"MATLAB 5.0");
    m[124..126].copy_from_slice(&0x0100u16.to_le_bytes());
    m[126..128].copy_from_slice(b"IM");
    for v in vars {
        m.extend(v);
    }
    let p = dir.join(name);
    std::fs::write(&p, m).unwrap();
    p
}

fn link(dir: &Path, name: &str, target: &str) -> PathBuf {
    let p = dir.join(name);
    std::os::unix::fs::symlink(target, &p).unwrap();
    p
}

fn json(o: &Out) -> serde_json::Value {
    serde_json::from_str(o.stdout.trim()).unwrap_or_else(|e| panic!("{e}: {}", o.stdout))
}

/// The shipped library with its header line passed through `edit`.
fn edited_library(dir: &Path, name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string(repo("signatures/liu2023/library.jsonl")).unwrap();
    let (head, body) = text.split_once('\n').unwrap();
    let new = edit(head);
    assert_ne!(new, head, "the edit changed nothing");
    // A library built since the header carries its own checksum (`header_crc32`, last
    // field) refuses any edit on that alone; an editor who also drops the checksum
    // reaches the checks of the fields themselves, which are what is tested here.
    let new = match new.find(",\"header_crc32\":\"") {
        Some(i) => format!("{}}}", &new[..i]),
        None => new,
    };
    let p = dir.join(name);
    std::fs::write(&p, format!("{new}\n{body}")).unwrap();
    p
}

#[test]
fn class1_files_read_whole_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fault = write(d, "fault.csv", &bearing_record(2.0, true, 1));
    let lib = repo("signatures/liu2023/library.jsonl");
    let out = d.join("out.jsonl");
    // Text specs: 1 MiB.
    for args in [
        vec!["simulate", "--machine", "/dev/zero"],
        vec!["machine", "--machine", "/dev/zero"],
        vec![
            "sweep",
            "--machine",
            "/dev/zero",
            "--from",
            "100",
            "--to",
            "101",
        ],
        vec!["library", "build", "/dev/zero", "-o", s(&out)],
    ] {
        refused(d, &args, None, &["/dev/zero", "1.0 MiB"]);
    }
    // Library files: the header line first, 16 MiB.
    for args in [
        vec!["library", "info", "/dev/zero"],
        vec!["library", "merge", "/dev/zero", "-o", s(&out)],
        vec!["diagnose", s(&fault), "--library", "/dev/zero"],
        vec!["eval", "--library", "/dev/zero"],
    ] {
        refused(d, &args, None, &["/dev/zero", "16 MiB"]);
    }
    // Recordings that are not: refused on their first bytes.
    let uw = link(d, "u.wav", "/dev/urandom");
    let um = link(d, "u.mat", "/dev/urandom");
    let zm = link(d, "z.mat", "/dev/zero");
    let zc = link(d, "z.csv", "/dev/zero");
    let zp = link(d, "z.mcap", "/dev/zero");
    refused(d, &["features", s(&uw)], None, &["u.wav", "RIFF"]);
    refused(
        d,
        &["diagnose", s(&uw), "--bearing", "skf-6205"],
        None,
        &["u.wav"],
    );
    refused(d, &["features", s(&um)], None, &["u.mat", "header"]);
    refused(d, &["features", s(&zm)], None, &["z.mat", "header"]);
    refused(
        d,
        &["features", s(&zc), "--fs", "1000"],
        None,
        &["z.csv", "1048576 bytes"],
    );
    refused(d, &["features", s(&zp)], None, &["z.mcap"]);
    refused(
        d,
        &[
            "stream",
            "--format",
            "mcap",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1797",
        ],
        Some(Path::new("/dev/zero")),
        &["stdin"],
    );
    refused(
        d,
        &[
            "stream",
            "--format",
            "csv",
            "--fs",
            "1000",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1797",
        ],
        Some(Path::new("/dev/zero")),
        &["1048576 bytes"],
    );
    refused(
        d,
        &[
            "machine",
            "calibrate",
            "--frf",
            "/dev/zero",
            "-o",
            s(&d.join("cal.toml")),
        ],
        None,
        &["/dev/zero", "64 MiB"],
    );
    // A WAV that declares a 4 GiB data chunk in 44 bytes; a MAT whose compressed
    // variable declares 2 GiB.
    let mut wav = feeddiag::io::wav::encode_pcm(&[0.0; 4], 12_000, 16);
    let n = wav.len();
    wav[n - 12..n - 8].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    std::fs::write(d.join("huge.wav"), &wav).unwrap();
    refused(
        d,
        &["features", "huge.wav"],
        None,
        &["huge.wav", "truncated"],
    );
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    let mut inner = 14u32.to_le_bytes().to_vec();
    inner.extend((2u32 << 30).to_le_bytes());
    inner.extend(vec![0u8; 4096]);
    z.write_all(&inner).unwrap();
    let mut var = 15u32.to_le_bytes().to_vec();
    let zb = z.finish().unwrap();
    var.extend((zb.len() as u32).to_le_bytes());
    var.extend(zb);
    let m = mat_file(d, "bomb.mat", &[var]);
    refused(d, &["features", s(&m), "--fs", "1000"], None, &["bomb.mat"]);
    // A library header edited to claim an absurd window, or entries it does not hold.
    let wide = edited_library(d, "wide.jsonl", |h| {
        h.replace(
            "\"window_samples\":10000",
            "\"window_samples\":1000000000000",
        )
    });
    for args in [
        vec!["library", "info", s(&wide)],
        vec!["diagnose", s(&fault), "--library", s(&wide)],
    ] {
        refused(d, &args, None, &["wide.jsonl", "window_samples"]);
    }
    let more = edited_library(d, "more.jsonl", |h| {
        h.replace("\"entries\":2709", "\"entries\":2000000000")
    });
    refused(d, &["library", "info", s(&more)], None, &["more.jsonl"]);
    let _ = lib;
}

#[test]
fn class2_no_allocation_aborts_on_values_the_help_allows() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fault = bearing_record(2.0, true, 2);
    let wav = write(d, "fault.wav", &fault);
    refused(
        d,
        &["simulate", "--fs", "1e8", "--duration", "9"],
        None,
        &["--fs", "--duration", "memory", "limit"],
    );
    refused(
        d,
        &["simulate", "--duration", "1e5", "--settle", "0"],
        None,
        &["--duration", "memory"],
    );
    refused(
        d,
        &["sweep", "--fs", "1e12"],
        None,
        &["--fs", "memory", "limit"],
    );
    // A window longer than the record: the record is diagnosed whole, in the memory it
    // needs, not the window's.
    let o = accepted(
        d,
        &[
            "diagnose",
            s(&wav),
            "--bearing",
            "skf-6205",
            "--window",
            "2000",
            "--json",
        ],
        None,
    );
    let v = json(&o);
    assert_eq!(v["fault"], "outer_race", "{}", o.stdout);
    assert_eq!(v["summary"]["windows"], 1);
    let raw = f32le(d, "fault.f32", &fault.samples);
    let o = accepted(
        d,
        &[
            "stream",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1797",
            "--fs",
            "12000",
            "--window",
            "2000",
        ],
        Some(&raw),
    );
    assert!(o.stdout.contains("\"outer_race\""), "{}", o.stdout);
    // Windows beyond what any machine holds are refused before a sample is read.
    refused(
        d,
        &[
            "stream",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1797",
            "--fs",
            "1e12",
        ],
        Some(&raw),
        &["window"],
    );
}

#[test]
fn class3_features_stream_in_bounded_memory() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 6 M samples (8 min at 12 kHz) as 16-bit PCM: analysed whole, the extractor alone
    // would need about 1.2 GB, more than the child's address space.
    let n = 6_000_000;
    let mut rng = Rng(5);
    let x: Vec<f64> = (0..n)
        .map(|i| 0.2 * (i as f64 * 0.05).sin() + 0.1 * rng.gauss())
        .collect();
    std::fs::write(
        d.join("long.wav"),
        feeddiag::io::wav::encode_pcm(&x, 12_000, 16),
    )
    .unwrap();
    let o = accepted(d, &["features", "long.wav", "--json"], None);
    let v = json(&o);
    assert_eq!(v["samples"], n);
    assert!(
        v["analysis"]["windows"].as_u64().unwrap() > 1,
        "{}",
        o.stdout
    );
    // The time features are the whole record's.
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    assert!(
        (v["rms"].as_f64().unwrap() / rms - 1.0).abs() < 1e-3,
        "{}",
        v["rms"]
    );
}

#[test]
fn class4_nonsense_is_refused_or_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut dead = bearing_record(3.0, false, 3);
    dead.samples.iter_mut().for_each(|v| *v = 0.0);
    let zero = write(d, "zero.wav", &dead);
    dead.samples.iter_mut().for_each(|v| *v = 0.5);
    let constant = write(d, "const.wav", &dead);
    let mut clip = bearing_record(3.0, true, 3);
    clip.samples
        .iter_mut()
        .for_each(|v| *v = (5.0 * *v).clamp(-1.0, 1.0));
    let clipped = write(d, "clipped.wav", &clip);
    for f in [&zero, &constant, &clipped] {
        let o = accepted(
            d,
            &["diagnose", s(f), "--bearing", "skf-6205", "--json"],
            None,
        );
        let v = json(&o);
        assert_eq!(v["fault"], "no_signal", "{}: {}", f.display(), o.stdout);
        let o = accepted(d, &["diagnose", s(f), "--bearing", "skf-6205"], None);
        assert!(o.stdout.contains("no_signal"), "{}", o.stdout);
    }
    let fault = write(d, "fault.wav", &bearing_record(2.0, true, 4));
    refused(
        d,
        &[
            "diagnose",
            s(&fault),
            "--bearing",
            "skf-6205",
            "--rpm",
            "1e12",
        ],
        None,
        &["fault.wav", "Nyquist"],
    );
    refused(
        d,
        &[
            "diagnose",
            s(&fault),
            "--bearing",
            "skf-6205",
            "--window",
            "0.01",
        ],
        None,
        &["fault.wav", "periods", "0.0931 s"],
    );
    refused(
        d,
        &[
            "stream",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1e12",
            "--fs",
            "12000",
        ],
        Some(&f32le(d, "x.f32", &[0.1; 100])),
        &["Nyquist"],
    );
    refused(
        d,
        &["simulate", "--method", "rk4", "--step", "1"],
        None,
        &["--step", "stability"],
    );
    refused(
        d,
        &["sweep", "--window", "1e-9", "--from", "400", "--to", "402"],
        None,
        &["--window", "too short"],
    );
    let cal = d.join("cal.toml");
    refused(
        d,
        &[
            "machine",
            "calibrate",
            "--natural-frequency",
            "1e-3",
            "-o",
            s(&cal),
        ],
        None,
        &["stiffness_factor", "0.001"],
    );
    assert!(!cal.exists());
    // The library matcher gets the same check: a dead record at the library's rate.
    let mut flat = Record::new(vec![0.0; 30_000], RecordMeta::new(10_000.0, "x"));
    flat.meta.units = Units::Metre;
    flat.meta.shaft_speed_hz = Some(16.0 / (2.0 * std::f64::consts::PI));
    flat.meta.excitation = Some(feeddiag::record::Excitation {
        frequency_hz: 120.0,
        force_n: 50.0,
    });
    let flat = write(d, "flat.mcap", &flat);
    let lib = repo("signatures/liu2023/library.jsonl");
    let o = accepted(
        d,
        &["diagnose", s(&flat), "--library", s(&lib), "--json"],
        None,
    );
    let v = json(&o);
    assert_eq!(v["verdict"], "no_signal", "{}", o.stdout);
    assert_eq!(v["defect"], false);
}

#[test]
fn class5_every_flag_is_used_or_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, needle) in [
        (vec!["simulate", "--depth", "-1"], "--depth"),
        (vec!["simulate", "--race", "inner"], "--race"),
        (
            vec!["simulate", "--length", "3", "--width", "2"],
            "no defect",
        ),
        (vec!["simulate", "--seed", "5"], "--noise-snr"),
        (vec!["simulate", "--step", "1e-5"], "rk4"),
        (
            vec!["simulate", "--method", "rk4", "--rtol", "1e-3"],
            "dopri5",
        ),
        (vec!["simulate", "--rk4-breakpoints"], "rk4"),
        (vec!["simulate", "--kinematics"], "CSV"),
        (vec!["simulate", "-o", "x.txt"], "x.txt"),
        (vec!["sweep", "--freq", "100"], "--freq"),
        (vec!["sweep", "--log"], "--plot"),
        (
            vec![
                "simulate",
                "--shape",
                "rectangle",
                "--defect-angle",
                "1e308",
            ],
            "[-360, 360]",
        ),
        (
            vec!["simulate", "--defect", "shape=rectangle,angle=1e308"],
            "[-360, 360]",
        ),
        (vec!["machine", "--speed", "1e300"], "2000"),
        (
            vec!["sweep", "--window", "0.1", "--min-window", "0.2"],
            "--min-window",
        ),
    ] {
        refused(d, &args, None, &[needle]);
    }
    // A flag that contradicts the file says so (and is used).
    let fault = write(d, "fault.wav", &bearing_record(2.0, true, 5));
    let o = accepted(
        d,
        &[
            "diagnose",
            s(&fault),
            "--bearing",
            "skf-6205",
            "--rpm",
            "1500",
        ],
        None,
    );
    assert!(
        o.stderr.contains("warning") && o.stderr.contains("1500") && o.stderr.contains("1797"),
        "{}",
        o.stderr
    );
    let o = accepted(
        d,
        &[
            "diagnose",
            s(&fault),
            "--bearing",
            "skf-6205",
            "--fs",
            "10000",
        ],
        None,
    );
    assert!(
        o.stderr.contains("--fs 10000") && o.stderr.contains("12000"),
        "{}",
        o.stderr
    );
    let o = accepted(
        d,
        &[
            "features",
            s(&fault),
            "--bearing",
            "skf-6205",
            "--rpm",
            "1500",
        ],
        None,
    );
    assert!(
        o.stderr.contains("1500") && o.stderr.contains("1797"),
        "{}",
        o.stderr
    );
    // Flags of another mode.
    let lib = repo("signatures/liu2023/library.jsonl");
    refused(
        d,
        &[
            "diagnose",
            s(&fault),
            "--library",
            s(&lib),
            "--bearing",
            "skf-6205",
        ],
        None,
        &["--bearing"],
    );
    refused(
        d,
        &[
            "diagnose",
            s(&fault),
            "--bearing",
            "skf-6205",
            "--topic",
            "/x",
        ],
        None,
        &["--topic"],
    );
    refused(
        d,
        &[
            "stream",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1797",
            "--fs",
            "12000",
            "--channel",
            "x",
        ],
        Some(&f32le(d, "x.f32", &[0.1; 100])),
        &["--channel"],
    );
    refused(
        d,
        &["convert", s(&fault), "out.csv", "--salvage"],
        None,
        &["--salvage"],
    );
    // MAT: a matrix is not a vector of samples (its columns are channels), a complex
    // array is not real, an RPM vector is not one speed.
    let cols: Vec<f64> = (0..3000).map(|i| (i as f64 * 0.1).sin()).collect();
    let m = mat_file(d, "m.mat", &[mat_var("x", &[1000, 3], &cols, None)]);
    refused(
        d,
        &["features", s(&m), "--fs", "1000"],
        None,
        &["m.mat", "1000x3", "--channel NAME:K"],
    );
    refused(
        d,
        &["features", s(&m), "--fs", "1000", "--channel", "x"],
        None,
        &["m.mat", "1000x3 matrix"],
    );
    let o = accepted(
        d,
        &[
            "features",
            s(&m),
            "--fs",
            "1000",
            "--channel",
            "x:2",
            "--json",
        ],
        None,
    );
    assert_eq!(json(&o)["samples"], 1000);
    let c = mat_file(
        d,
        "c.mat",
        &[mat_var(
            "x",
            &[1000, 1],
            &cols[..1000],
            Some(&cols[1000..2000]),
        )],
    );
    refused(
        d,
        &["features", s(&c), "--fs", "1000"],
        None,
        &["c.mat", "complex"],
    );
    let rec = bearing_record(2.0, true, 6);
    let de = mat_var("X105_DE_time", &[rec.len() as i32, 1], &rec.samples, None);
    let steady = mat_file(
        d,
        "105.mat",
        &[
            de.clone(),
            mat_var("X105RPM", &[3, 1], &[1796.0, 1797.0, 1798.0], None),
        ],
    );
    let o = accepted(d, &["features", s(&steady), "--json"], None);
    assert_eq!(json(&o)["shaft_speed_hz"], 1797.0 / 60.0);
    assert!(o.says("3 values"), "{}", o.stderr);
    let ramp = mat_file(
        d,
        "106.mat",
        &[de, mat_var("X105RPM", &[2, 1], &[1000.0, 1800.0], None)],
    );
    refused(
        d,
        &["diagnose", s(&ramp), "--bearing", "skf-6205"],
        None,
        &["not constant", "--rpm"],
    );
}

#[test]
fn class6_data_is_never_lost_or_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // An MCAP whose only JSON channel is not /vibration/: all 20 000 samples.
    let mut mw = feeddiag::io::McapWriter::new(Vec::new()).unwrap();
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("sample_rate_hz".to_string(), "1000".to_string());
    let id = mw
        .add_json_channel(
            "/sensors/acc",
            "acc",
            &serde_json::json!({"type": "object"}),
            &meta,
        )
        .unwrap();
    for k in 0..20u64 {
        let samples: Vec<f64> = (0..1000)
            .map(|i| ((k * 1000 + i) as f64 * 0.01).sin())
            .collect();
        mw.write_json(
            id,
            k * 1_000_000_000,
            &serde_json::json!({ "samples": samples }),
        )
        .unwrap();
    }
    std::fs::write(d.join("acc.mcap"), mw.finish().unwrap()).unwrap();
    let o = accepted(d, &["convert", "acc.mcap", "acc.csv", "--json"], None);
    assert_eq!(json(&o)["samples"], 20_000, "{}", o.stdout);
    // Output = input.
    let fault = write(d, "fault.csv", &bearing_record(2.0, true, 7));
    let before = std::fs::read(&fault).unwrap();
    refused(
        d,
        &["convert", "fault.csv", "fault.csv"],
        None,
        &["fault.csv"],
    );
    refused(
        d,
        &["convert", "fault.csv", "./fault.csv"],
        None,
        &["fault.csv"],
    );
    assert_eq!(std::fs::read(&fault).unwrap(), before);
    let mcap = write(d, "fault.mcap", &bearing_record(2.0, true, 7));
    let before = std::fs::read(&mcap).unwrap();
    refused(
        d,
        &[
            "diagnose",
            "fault.mcap",
            "--bearing",
            "skf-6205",
            "--mcap-out",
            "fault.mcap",
        ],
        None,
        &["fault.mcap"],
    );
    assert_eq!(std::fs::read(&mcap).unwrap(), before);
    std::fs::copy(
        repo("signatures/liu2023/machine.toml"),
        d.join("machine.toml"),
    )
    .unwrap();
    let grid = d.join("g.toml");
    std::fs::write(&grid, TINY_GRID).unwrap();
    let before = std::fs::read(&grid).unwrap();
    refused(
        d,
        &["library", "build", "g.toml", "-o", "g.toml"],
        None,
        &["g.toml"],
    );
    refused(
        d,
        &["library", "build", "g.toml", "-o", "machine.toml"],
        None,
        &["machine.toml"],
    );
    assert_eq!(std::fs::read(&grid).unwrap(), before);
    // SIGTERM while an output is being written: the temporary file goes with the process.
    let long = write(d, "long.wav", &bearing_record(400.0, false, 8));
    let mut child = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
        .args(["convert", s(&long), "long.csv"])
        .current_dir(d)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let tmp = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .filter_map(Result::ok)
            .any(|e| e.file_name().to_string_lossy().contains(".tmp-"))
    };
    let t0 = Instant::now();
    while !tmp(d) && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(tmp(d), "no temporary file appeared");
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143), "{status:?}");
    assert!(!tmp(d), "a temporary file was left behind");
    assert!(!d.join("long.csv").exists());
    // --resume keeps every intact journal frame, those after a damaged one included.
    use feeddiag::library::build::{build_cells, journal_header, Plan};
    use feeddiag::library::journal::{journal_path, Journal};
    use feeddiag::library::{Grid, Shard};
    let g = Grid::load(&grid).unwrap();
    let cells: Vec<usize> = (0..g.cell_count()).collect();
    let built = build_cells(&g, &cells).unwrap();
    let lib = d.join("lib.jsonl");
    let header = Plan::new(&g).unwrap().header(&g, Shard::WHOLE);
    let jh = journal_header(&header, Shard::WHOLE).unwrap();
    let jpath = journal_path(&lib);
    let mut j = Journal::create(&jpath, &jh).unwrap();
    for c in &built {
        j.append(c).unwrap();
    }
    drop(j);
    let mut bytes = std::fs::read(&jpath).unwrap();
    let second = bytes
        .windows(9)
        .position(|w| w == b"{\"cell\":1")
        .expect("cell 1's frame");
    bytes[second + 20] ^= 0x01;
    std::fs::write(&jpath, &bytes).unwrap();
    let o = accepted(
        d,
        &[
            "library",
            "build",
            "g.toml",
            "-o",
            s(&lib),
            "--resume",
            "--quiet",
            "--json",
        ],
        None,
    );
    let v = json(&o);
    assert_eq!(v["cells_resumed"], cells.len() - 1, "{}", o.stdout);
    assert_eq!(v["journal_frames_dropped"], 1);
    let fresh = d.join("fresh.jsonl");
    accepted(
        d,
        &["library", "build", "g.toml", "-o", s(&fresh), "--quiet"],
        None,
    );
    assert_eq!(std::fs::read(&lib).unwrap(), std::fs::read(&fresh).unwrap());
}

const TINY_GRID: &str = r#"
machine = "machine.toml"
[simulation]
settle_s = 0.05
duration_s = 0.1
sample_rate_hz = 5000
quantity = "displacement"
rtol = 1e-5
[defects]
shapes = ["none", "rectangle"]
depths_mm = [0.01]
lengths_mm = [2.0, 5.0]
widths_mm = 3.0
[operating]
speeds_rad_s = [16.0, 24.0]
excitations_hz = 120.0
forces_n = 50.0
[features]
keep = ["rms", "kurtosis", "env_bpfo_*"]
"#;

#[test]
fn class7_messages_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = refused(
        d,
        &["diagnose", "/nonexistent.wav", "--bearing", "skf-6205"],
        None,
        &["/nonexistent.wav"],
    );
    assert_eq!(o.stderr.matches("No such file").count(), 1, "{}", o.stderr);
    let o = refused(
        d,
        &["simulate", "--duration", "-1"],
        None,
        &["--duration -1"],
    );
    assert!(!o.stderr.contains("unexpected argument"), "{}", o.stderr);
    refused(
        d,
        &["diagnose", "x.wav", "--bearing", "skf-6205", "--fs", "-1"],
        None,
        &["-1"],
    );
    refused(d, &["sweep", "--from", "-5"], None, &["--from"]);
    // Enum names as the command line spells them.
    let mut v = Record::new(
        (0..30_000).map(|i| (i as f64 * 0.1).sin() * 1e-6).collect(),
        RecordMeta::new(10_000.0, "x"),
    );
    v.meta.units = Units::MetrePerSecond;
    v.meta.shaft_speed_hz = Some(16.0 / (2.0 * std::f64::consts::PI));
    v.meta.excitation = Some(feeddiag::record::Excitation {
        frequency_hz: 120.0,
        force_n: 50.0,
    });
    let vel = write(d, "vel.mcap", &v);
    let lib = repo("signatures/liu2023/library.jsonl");
    let o = refused(
        d,
        &["diagnose", s(&vel), "--library", s(&lib)],
        None,
        &["velocity", "displacement"],
    );
    assert!(!o.stderr.contains("Velocity"), "{}", o.stderr);
    // No placeholder where a name belongs.
    std::fs::write(d.join("t.csv"), "time\n0\n0.001\n0.002\n").unwrap();
    let o = refused(d, &["features", "t.csv"], None, &["t.csv", "time"]);
    assert!(!o.stderr.contains("'a sample column'"), "{}", o.stderr);
    // Warnings on stderr in text mode too.
    let rec = bearing_record(2.0, true, 9);
    let de = mat_var("X105_DE_time", &[rec.len() as i32, 1], &rec.samples, None);
    let m = mat_file(
        d,
        "105.mat",
        &[de, mat_var("X105RPM", &[1, 1], &[1797.0], None)],
    );
    for cmd in ["diagnose", "features"] {
        let o = accepted(d, &[cmd, s(&m), "--bearing", "skf-6205"], None);
        assert!(
            o.stderr.contains("warning") && o.stderr.contains("inferred"),
            "{cmd}: {}",
            o.stderr
        );
    }
    // A closed stdout (`| head -1`) ends a command quietly, not with a panic.
    for args in [
        vec!["simulate", "--duration", "0.05"],
        vec!["machine"],
        vec!["bearings"],
        vec!["library", "info", s(&lib)],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_feeddiag"))
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
    }
    // No default shown where there is none; the limits are stated.
    for cmd in ["diagnose", "features", "stream"] {
        let o = accepted(d, &[cmd, "--help"], None);
        assert!(!o.stdout.contains("[default: 16]"), "{cmd}: {}", o.stdout);
        assert!(o.stdout.contains("Limits on this machine"), "{cmd}");
    }
}

/// Found by a new user's trial (stop 22): a record's units and level, a CSV cut
/// mid-number, a CSV piped as raw samples, outputs where a directory stands.
#[test]
fn class8_units_levels_and_cut_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let library = repo("signatures/liu2023/library.jsonl");
    let lib = s(&library);
    // The shipped healthy example, its excitation's metadata dropped (the force then
    // unknown), written in m, in mm, and in µm mislabelled as m.
    let mut r = feeddiag::io::read_record(
        &repo("signatures/liu2023/examples/healthy.mcap"),
        &Default::default(),
    )
    .unwrap();
    r.meta.excitation = None;
    let scaled = |gain: f64, units: Units| {
        let mut x = r.clone();
        x.samples.iter_mut().for_each(|v| *v *= gain);
        x.meta.units = units;
        x
    };
    let m = write(d, "m.csv", &scaled(1.0, Units::Metre));
    let mm = write(d, "mm.csv", &scaled(1e3, Units::Other("mm".into())));
    let um = write(d, "um_as_m.csv", &scaled(1e6, Units::Metre));
    let verdict = |p: &Path| {
        let o = accepted(d, &["diagnose", s(p), "--library", lib, "--json"], None);
        let j = json(&o);
        (
            j["no_match"].as_bool().unwrap(),
            j["defect"].as_bool().unwrap(),
            o,
        )
    };
    let (nm_m, def_m, _) = verdict(&m);
    assert!(!nm_m && !def_m, "the healthy example in m is healthy");
    // Declared mm: converted, and the same answer.
    let (nm_mm, def_mm, o) = verdict(&mm);
    assert!(!nm_mm && !def_mm, "{}", o.stdout);
    assert!(o.says("converted to m (× 0.001)"), "{}", o.stdout);
    // A million times too strong at an unknown force: not matched, and said why.
    let (nm_um, _, o) = verdict(&um);
    assert!(nm_um, "{}", o.stdout);
    assert!(o.says("another sensor gain or unit"), "{}", o.stdout);

    // A CSV cut mid-number (`-7.8e-08` → `-7.8`) ends without a newline: its last line
    // is left out with a warning, and the verdict is the whole file's.
    let text = std::fs::read_to_string(&m).unwrap();
    let last = text.trim_end().rsplit_once('\n').unwrap().1.to_string();
    let cut_at = text.trim_end().len() - last.len() + last.find('.').unwrap() + 3;
    let cut = d.join("cut.csv");
    std::fs::write(&cut, &text[..cut_at]).unwrap();
    let (nm_cut, def_cut, o) = verdict(&cut);
    assert!(!nm_cut && !def_cut, "{}", o.stdout);
    assert!(o.says("ends without a newline"), "{}", o.stdout);

    // A CSV piped where raw f32 samples are expected: refused, naming the flag.
    refused(
        d,
        &[
            "stream",
            "--bearing",
            "skf-6205",
            "--rpm",
            "1797",
            "--fs",
            "10000",
        ],
        Some(&m),
        &["--format csv"],
    );
    // An output where a directory stands: refused before the work, nothing left.
    std::fs::create_dir(d.join("out.html")).unwrap();
    refused(
        d,
        &["diagnose", s(&m), "--library", lib, "--report", "out.html"],
        None,
        &["out.html", "directory"],
    );
    let left: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The shipped library with entry line `line` (2 = the first entry) passed through `edit`,
/// and the entries' checksum recomputed as a deliberate editor would (the header's own
/// checksum dropped: a library without one is still read).
fn edited_entry(dir: &Path, name: &str, line: usize, edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string(repo("signatures/liu2023/library.jsonl")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let new = edit(&lines[line - 1]);
    assert_ne!(new, lines[line - 1], "the edit changed nothing");
    lines[line - 1] = new;
    let body: String = lines[1..].iter().map(|l| format!("{l}\n")).collect();
    let crc = format!("{:08x}", crc32fast::hash(body.as_bytes()));
    let mut head: serde_json::Value = serde_json::from_str(&lines[0]).unwrap();
    let obj = head.as_object_mut().unwrap();
    obj.remove("header_crc32");
    obj.insert("entries_crc32".into(), serde_json::Value::String(crc));
    let p = dir.join(name);
    std::fs::write(&p, format!("{head}\n{body}")).unwrap();
    p
}

/// An entry whose inputs are not the grid point its index names — a length edited, a
/// shape swapped, a line pasted from another library, each with the checksums made to
/// agree — is refused on load, naming the line and the field; the untouched library with
/// its checksum recomputed the same way is accepted (the check is of the entry, not of
/// the edit).
#[test]
fn class9_library_entries_off_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let record = repo("signatures/liu2023/examples/half-sine_4.3mm.mcap");
    // Line 20 is a defect entry (lines 2–10 are the healthy entries: 3 speeds × 3 excitations).
    let text = std::fs::read_to_string(repo("signatures/liu2023/library.jsonl")).unwrap();
    let entry: serde_json::Value = serde_json::from_str(text.lines().nth(19).unwrap()).unwrap();
    let length = entry["length_mm"].as_f64().unwrap();
    let shape = entry["shape"].as_str().unwrap().to_string();
    assert_ne!(shape, "none", "line 20 is a defect entry");
    let same = edited_entry(d, "same.jsonl", 20, |l| {
        l.replace("\"index\":", "\"index\": ")
    });
    accepted(d, &["diagnose", s(&record), "--library", s(&same)], None);
    let longer = edited_entry(d, "length.jsonl", 20, |l| {
        l.replacen(
            &format!("\"length_mm\":{}", entry["length_mm"]),
            &format!("\"length_mm\":{}", length + 0.5),
            1,
        )
    });
    refused(
        d,
        &["diagnose", s(&record), "--library", s(&longer)],
        None,
        &["length.jsonl", "line 20", "length_mm", "grid point"],
    );
    let other = if shape == "triangle" {
        "rectangle"
    } else {
        "triangle"
    };
    let swapped = edited_entry(d, "shape.jsonl", 20, |l| {
        l.replacen(
            &format!("\"shape\":\"{shape}\""),
            &format!("\"shape\":\"{other}\""),
            1,
        )
    });
    refused(
        d,
        &[
            "eval",
            "--library",
            s(&swapped),
            "--cases",
            "2",
            "--healthy",
            "2",
        ],
        None,
        &["shape.jsonl", "line 20", "shape"],
    );
}
