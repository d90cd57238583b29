//! A real MQTT broker for the `feeddiag serve` tests: Debian's `mosquitto`, started on a
//! free loopback port with a generated configuration in a temporary directory (session
//! persistence there, optionally a password file made by `mosquitto_passwd` and a TLS
//! listener with certificates made by `openssl`), plus MQTT 5 clients that publish and
//! collect, and the service run as a child process.
//!
//! Without mosquitto the tests are skipped with a message; under `CI=true` that is a
//! failure (`.ci/run` installs it).

#![allow(dead_code)] // each test binary uses a part

use std::io::Write;
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rumqttc::v5::mqttbytes::v5::{Filter, Packet};
use rumqttc::v5::mqttbytes::QoS;
use rumqttc::v5::{Client, Event, MqttOptions};

/// The mosquitto binary, or `None` with a message saying why the test is skipped (a
/// failure under `CI=true`).
pub fn mosquitto() -> Option<PathBuf> {
    let found = ["/usr/sbin/mosquitto", "/usr/bin/mosquitto"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists());
    let tools = ["mosquitto_passwd", "openssl"]
        .iter()
        .all(|t| Command::new(t).arg("--help").output().is_ok());
    if let (Some(p), true) = (&found, tools) {
        return Some(p.clone());
    }
    let msg = "mosquitto, mosquitto_passwd or openssl is not installed (apt-get install mosquitto mosquitto-clients openssl)";
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true and {msg}");
    }
    eprintln!("skipping: {msg}");
    None
}

/// A free TCP port on 127.0.0.1.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn run(cmd: &mut Command) {
    let out = cmd.output().expect("run a tool");
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Test certificates: a CA, a server certificate it signed for 127.0.0.1/localhost, and
/// another CA that signed nothing the broker has.
pub struct Certs {
    /// The broker's CA.
    pub ca: PathBuf,
    /// A CA unrelated to the broker's certificate.
    pub other_ca: PathBuf,
    /// The broker's certificate.
    pub server_cert: PathBuf,
    /// Its key.
    pub server_key: PathBuf,
}

fn make_certs(dir: &Path) -> Certs {
    let p = |n: &str| dir.join(n);
    let ossl = |args: &[&str]| run(Command::new("openssl").args(args).current_dir(dir));
    for ca in ["ca", "other-ca"] {
        ossl(&[
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "2",
            "-subj",
            &format!("/CN=feeddiag test {ca}"),
            "-keyout",
            &format!("{ca}.key"),
            "-out",
            &format!("{ca}.pem"),
        ]);
    }
    ossl(&[
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-subj",
        "/CN=localhost",
        "-keyout",
        "server.key",
        "-out",
        "server.csr",
    ]);
    std::fs::write(
        p("san.ext"),
        "subjectAltName=IP:127.0.0.1,DNS:localhost\nbasicConstraints=CA:FALSE\nkeyUsage=digitalSignature,keyEncipherment\nextendedKeyUsage=serverAuth\n",
    )
    .unwrap();
    ossl(&[
        "x509",
        "-req",
        "-in",
        "server.csr",
        "-CA",
        "ca.pem",
        "-CAkey",
        "ca.key",
        "-CAcreateserial",
        "-days",
        "2",
        "-extfile",
        "san.ext",
        "-out",
        "server.pem",
    ]);
    Certs {
        ca: p("ca.pem"),
        other_ca: p("other-ca.pem"),
        server_cert: p("server.pem"),
        server_key: p("server.key"),
    }
}

/// How to start the broker.
#[derive(Debug, Clone, Default)]
pub struct BrokerOptions {
    /// Require this user and password (anonymous clients refused).
    pub login: Option<(String, String)>,
    /// Also listen with TLS.
    pub tls: bool,
}

/// A running mosquitto.
pub struct Broker {
    /// Its directory (configuration, persistence, log, certificates).
    pub dir: tempfile::TempDir,
    /// Plain listener.
    pub port: u16,
    /// TLS listener, if any.
    pub tls_port: Option<u16>,
    /// Certificates, with TLS.
    pub certs: Option<Certs>,
    /// The login, if required.
    pub login: Option<(String, String)>,
    exe: PathBuf,
    conf: PathBuf,
    child: Option<Child>,
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .map(|l| l.split_whitespace().nth(1) == Some("0"))
        })
        .unwrap_or(false)
}

impl Broker {
    /// Start mosquitto (`None`: not installed, test skipped).
    pub fn start(opts: BrokerOptions) -> Option<Broker> {
        let exe = mosquitto()?;
        let dir = tempfile::tempdir().expect("temp dir");
        let port = free_port();
        let d = dir.path();
        let mut conf = format!(
            "per_listener_settings false\n\
             listener {port} 127.0.0.1\n\
             persistence true\n\
             persistence_location {}/\n\
             autosave_interval 3600\n\
             max_queued_messages 0\n\
             max_inflight_messages 100\n\
             log_dest file {}\n\
             log_type error\nlog_type warning\nlog_type notice\nlog_type information\n\
             connection_messages true\n\
             set_tcp_nodelay true\n",
            d.display(),
            d.join("mosquitto.log").display()
        );
        if is_root() {
            // Else mosquitto drops to the `mosquitto` user, who cannot write here.
            conf.push_str("user root\n");
        }
        match &opts.login {
            Some((u, pw)) => {
                let f = d.join("passwd");
                run(Command::new("mosquitto_passwd")
                    .args(["-b", "-c"])
                    .arg(&f)
                    .args([u, pw]));
                conf.push_str(&format!(
                    "allow_anonymous false\npassword_file {}\n",
                    f.display()
                ));
            }
            None => conf.push_str("allow_anonymous true\n"),
        }
        let (tls_port, certs) = if opts.tls {
            let c = make_certs(d);
            let tp = free_port();
            conf.push_str(&format!(
                "listener {tp} 127.0.0.1\ncafile {}\ncertfile {}\nkeyfile {}\n",
                c.ca.display(),
                c.server_cert.display(),
                c.server_key.display()
            ));
            (Some(tp), Some(c))
        } else {
            (None, None)
        };
        let path = d.join("mosquitto.conf");
        std::fs::write(&path, conf).unwrap();
        let mut b = Broker {
            dir,
            port,
            tls_port,
            certs,
            login: opts.login,
            exe,
            conf: path,
            child: None,
        };
        b.launch();
        Some(b)
    }

    fn launch(&mut self) {
        let child = Command::new(&self.exe)
            .arg("-c")
            .arg(&self.conf)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mosquitto");
        self.child = Some(child);
        let t0 = Instant::now();
        while TcpStream::connect(("127.0.0.1", self.port)).is_err() {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "mosquitto did not listen on {}: {}",
                self.port,
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The broker's process id.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// `mqtt://127.0.0.1:PORT`.
    pub fn url(&self) -> String {
        format!("mqtt://127.0.0.1:{}", self.port)
    }

    /// `mqtts://127.0.0.1:PORT` of the TLS listener.
    pub fn tls_url(&self) -> String {
        format!(
            "mqtts://127.0.0.1:{}",
            self.tls_port.expect("a TLS listener")
        )
    }

    /// Stop it with SIGTERM (it saves its persistence database) and wait.
    pub fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            signal(c.id(), "TERM");
            let _ = c.wait();
        }
    }

    /// Start it again on the same port, with the same database.
    pub fn restart(&mut self) {
        self.stop();
        self.launch();
    }

    /// Its log so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.path().join("mosquitto.log")).unwrap_or_default()
    }
}

impl Drop for Broker {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Send `sig` (`TERM`, `KILL`, ...) to process `pid`.
pub fn signal(pid: u32, sig: &str) {
    let _ = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(pid.to_string())
        .status();
}

/// An MQTT 5 client's options for the test broker (persistent session).
pub fn client_options(broker: &Broker, id: &str) -> MqttOptions {
    let mut o = MqttOptions::new(id, "127.0.0.1", broker.port);
    o.set_clean_start(false)
        .set_session_expiry_interval(Some(3600))
        .set_keep_alive(Duration::from_secs(5))
        .set_max_packet_size(Some(64 << 20));
    let mut net = rumqttc::NetworkOptions::new();
    net.set_tcp_nodelay(true);
    o.set_network_options(net);
    if let Some((u, p)) = &broker.login {
        o.set_credentials(u.clone(), p.clone());
    }
    o
}

/// One message received.
#[derive(Debug, Clone)]
pub struct Msg {
    /// Topic.
    pub topic: String,
    /// Payload.
    pub payload: Vec<u8>,
    /// Flagged as a redelivery.
    pub dup: bool,
    /// Retained.
    pub retain: bool,
}

impl Msg {
    /// The payload as JSON.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.payload).expect("a JSON payload")
    }
}

/// Drive a client's connection on a thread, reconnecting every 50 ms on errors; each
/// event goes to `on`.
fn drive(
    mut conn: rumqttc::v5::Connection,
    stop: Arc<AtomicBool>,
    mut on: impl FnMut(&Event) + Send + 'static,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || loop {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        match conn.recv_timeout(Duration::from_millis(100)) {
            Ok(Ok(ev)) => on(&ev),
            Ok(Err(_)) => std::thread::sleep(Duration::from_millis(50)),
            Err(rumqttc::v5::RecvTimeoutError::Timeout) => {}
            Err(_) => return,
        }
    })
}

/// Subscribes to topic filters (QoS 1, persistent session) and keeps every message.
pub struct Collector {
    msgs: Arc<Mutex<Vec<Msg>>>,
    arrivals: Arc<Mutex<Vec<Instant>>>,
    client: Client,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Collector {
    /// Connect as `id` and subscribe to `filters`.
    pub fn new(broker: &Broker, id: &str, filters: &[&str]) -> Collector {
        let (client, conn) = Client::new(client_options(broker, id), 1000);
        let msgs = Arc::new(Mutex::new(Vec::new()));
        let arrivals = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let filters: Vec<Filter> = filters
            .iter()
            .map(|f| Filter::new(f.to_string(), QoS::AtLeastOnce))
            .collect();
        let subscribed = Arc::new(AtomicBool::new(false));
        let thread = {
            let (msgs, c, sub) = (Arc::clone(&msgs), client.clone(), Arc::clone(&subscribed));
            let times = Arc::clone(&arrivals);
            drive(conn, Arc::clone(&stop), move |ev| match ev {
                Event::Incoming(Packet::ConnAck(_)) => {
                    let _ = c.try_subscribe_many(filters.clone());
                }
                Event::Incoming(Packet::SubAck(_)) => sub.store(true, Ordering::Relaxed),
                Event::Incoming(Packet::Publish(p)) => {
                    let mut m = msgs.lock().unwrap();
                    times.lock().unwrap().push(Instant::now());
                    m.push(Msg {
                        topic: String::from_utf8_lossy(&p.topic).into_owned(),
                        payload: p.payload.to_vec(),
                        dup: p.dup,
                        retain: p.retain,
                    })
                }
                _ => {}
            })
        };
        let t0 = Instant::now();
        while !subscribed.load(Ordering::Relaxed) {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "collector {id} not subscribed"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        Collector {
            msgs,
            arrivals,
            client,
            stop,
            thread: Some(thread),
        }
    }

    /// Every message so far.
    pub fn messages(&self) -> Vec<Msg> {
        self.msgs.lock().unwrap().clone()
    }

    /// Every message so far with the instant it arrived.
    pub fn timed(&self) -> Vec<(Msg, Instant)> {
        let m = self.msgs.lock().unwrap();
        let t = self.arrivals.lock().unwrap();
        m.iter().cloned().zip(t.iter().copied()).collect()
    }

    /// The messages on `topic` so far.
    pub fn on(&self, topic: &str) -> Vec<Msg> {
        self.messages()
            .into_iter()
            .filter(|m| m.topic == topic)
            .collect()
    }

    /// Wait until `pred` holds of the messages (panics after `timeout`, saying `what`).
    pub fn wait(&self, what: &str, timeout: Duration, pred: impl Fn(&[Msg]) -> bool) {
        let t0 = Instant::now();
        loop {
            if pred(&self.msgs.lock().unwrap()) {
                return;
            }
            assert!(t0.elapsed() < timeout, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The latest status document on `topic` with `"state": state`, if any.
    pub fn status(&self, topic: &str, state: &str) -> Option<serde_json::Value> {
        self.on(topic)
            .iter()
            .rev()
            .map(Msg::json)
            .find(|d| d["state"] == state)
    }
}

impl Drop for Collector {
    fn drop(&mut self) {
        let _ = self.client.try_disconnect();
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Publishes QoS 1 messages (persistent session; it rides out a broker restart, sending
/// again what was not acknowledged).
pub struct Publisher {
    client: Client,
    acked: Arc<AtomicU64>,
    sent: u64,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Publisher {
    /// Connect as `id`.
    pub fn new(broker: &Broker, id: &str) -> Publisher {
        let mut o = client_options(broker, id);
        o.set_max_packet_size(Some(256 << 20));
        let (client, conn) = Client::new(o, 100_000);
        let acked = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let connected = Arc::new(AtomicBool::new(false));
        let thread = {
            let (a, c) = (Arc::clone(&acked), Arc::clone(&connected));
            drive(conn, Arc::clone(&stop), move |ev| match ev {
                Event::Incoming(Packet::ConnAck(_)) => c.store(true, Ordering::Relaxed),
                Event::Incoming(Packet::PubAck(_)) => {
                    a.fetch_add(1, Ordering::Relaxed);
                }
                _ => {}
            })
        };
        let t0 = Instant::now();
        while !connected.load(Ordering::Relaxed) {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "publisher {id} not connected"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        Publisher {
            client,
            acked,
            sent: 0,
            stop,
            thread: Some(thread),
        }
    }

    /// Publish (QoS 1).
    pub fn publish(&mut self, topic: &str, payload: impl Into<Vec<u8>>) {
        self.publish_retained(topic, payload, false);
    }

    /// Publish (QoS 1), retained or not.
    pub fn publish_retained(&mut self, topic: &str, payload: impl Into<Vec<u8>>, retain: bool) {
        self.client
            .publish(topic, QoS::AtLeastOnce, retain, payload.into())
            .expect("publish");
        self.sent += 1;
    }

    /// Wait until the broker acknowledged everything published.
    pub fn flush(&self, timeout: Duration) {
        let t0 = Instant::now();
        while self.acked.load(Ordering::Relaxed) < self.sent {
            assert!(
                t0.elapsed() < timeout,
                "broker did not acknowledge the publishes"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Publisher {
    fn drop(&mut self) {
        let _ = self.client.try_disconnect();
        std::thread::sleep(Duration::from_millis(50));
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The messages of the `/vibration/` channel of an MCAP file: (log time ns, JSON bytes).
pub fn vibration_messages(path: &Path) -> Vec<(u64, Vec<u8>)> {
    let bytes = std::fs::read(path).expect("read the MCAP file");
    mcap::MessageStream::new(&bytes)
        .expect("an MCAP file")
        .map(|m| m.expect("a message"))
        .filter(|m| m.channel.topic.starts_with("/vibration/"))
        .map(|m| (m.log_time, m.data.into_owned()))
        .collect()
}

/// `feeddiag serve` as a child process, its stderr kept in a file.
pub struct Service {
    child: Option<Child>,
    stderr: PathBuf,
}

impl Service {
    /// Start `feeddiag serve --config CONFIG`.
    pub fn start(config: &Path) -> Service {
        let stderr = config.with_extension(format!("stderr-{}", free_port()));
        let err = std::fs::File::create(&stderr).unwrap();
        // Integration tests know the binary; the load example is told (or finds the
        // release build).
        let exe = option_env!("CARGO_BIN_EXE_feeddiag")
            .map(String::from)
            .or_else(|| std::env::var("FEEDDIAG").ok())
            .unwrap_or_else(|| "target/release/feeddiag".into());
        let child = Command::new(exe)
            .args(["serve", "--config"])
            .arg(config)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .expect("start feeddiag serve");
        Service {
            child: Some(child),
            stderr,
        }
    }

    /// What it wrote to stderr so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Wait for it to exit by itself (panics after `timeout`).
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let c = self.child.as_mut().expect("running");
        let t0 = Instant::now();
        loop {
            if let Some(s) = c.try_wait().unwrap() {
                self.child = None;
                return s;
            }
            assert!(
                t0.elapsed() < timeout,
                "feeddiag serve did not exit: {}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().expect("running").id()
    }

    /// SIGTERM, and wait for it to exit.
    pub fn terminate(&mut self) -> ExitStatus {
        signal(self.child.as_ref().expect("running").id(), "TERM");
        self.wait(Duration::from_secs(60))
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Write `text` to `dir/name` and return its path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    let mut f = std::fs::File::create(&p).unwrap();
    f.write_all(text.as_bytes()).unwrap();
    p
}
