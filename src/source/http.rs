//! A read-only Zarr store behind HTTP or HTTPS (`https://host/path/NAME.ome.zarr`), as object
//! storage serves chunks: each key is a GET of its URL through `ureq`, 404 means absent; a part
//! of a value (a shard's index, a chunk inside a shard) is a Range request, and a size a HEAD.
//! Every request has deadlines (to connect, to finish, and for the longest wait for a byte), and
//! a 5xx, a 429 or a dropped connection is retried a bounded number of times with a doubling
//! backoff, each retry logged; `HttpActivity` says what is in flight and for how long, for a
//! progress line and the viewer's notice. HTTPS is rustls's, with the system's roots and
//! `--ca-cert`. Pure CPU.

use crate::units::format_bytes;
use rustls_pki_types::pem::PemObject;
use rustls_pki_types::CertificateDer;
use std::collections::HashMap;
use std::io::{ErrorKind, Read};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zarrs::storage::byte_range::{extract_byte_ranges, ByteRange, ByteRangeIterator};
use zarrs::storage::{
    Bytes, MaybeBytes, MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey,
};

/// The largest value one GET may return (a chunk or a metadata document), so that a wrong URL
/// cannot make a giant allocation.
const MAX_VALUE: u64 = 1 << 30;

/// The first retry's wait; each later one doubles it.
const FIRST_BACKOFF: Duration = Duration::from_millis(250);

/// How a remote store is read. The defaults fail a dead server within 10 s (a host that does
/// not answer: 5 s to connect; one that accepts and sends nothing: 10 s without a byte) and a
/// trickling one within 30 s.
#[derive(Clone, Debug)]
pub struct HttpOptions {
    /// The most a connection may take to open (`--http-connect-timeout`).
    pub connect: Duration,
    /// The most one GET may take, answer and body (`--http-timeout`).
    pub request: Duration,
    /// The longest wait for the next byte (`--http-stall-timeout`).
    pub stall: Duration,
    /// How many times a 5xx, a 429 or a dropped connection is tried again (`--http-retries`).
    pub retries: u32,
    /// What is in flight, shared with whoever reports it.
    pub activity: Arc<HttpActivity>,
    /// For `https://`: certificates (PEM) of a private CA trusted beside the system's roots
    /// (`--ca-cert`).
    pub ca_cert: Option<PathBuf>,
}

impl Default for HttpOptions {
    fn default() -> Self {
        HttpOptions {
            connect: Duration::from_secs(5),
            request: Duration::from_secs(30),
            stall: Duration::from_secs(10),
            retries: 3,
            activity: Arc::default(),
            ca_cert: None,
        }
    }
}

/// What a store's GETs have done and what they are waiting for.
#[derive(Debug)]
pub struct HttpActivity {
    started: Instant,
    requests: AtomicU64,
    bytes: AtomicU64,
    retries: AtomicU64,
    next_id: AtomicU64,
    /// The GETs in flight: id → (key, when it started, when its last byte came).
    in_flight: Mutex<HashMap<u64, (String, Instant, Instant)>>,
    /// When the last GET ended.
    last_end: Mutex<Option<Instant>>,
}

impl Default for HttpActivity {
    fn default() -> Self {
        HttpActivity {
            started: Instant::now(),
            requests: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
            retries: AtomicU64::new(0),
            next_id: AtomicU64::new(0),
            in_flight: Mutex::default(),
            last_end: Mutex::default(),
        }
    }
}

/// A moment of `HttpActivity`.
#[derive(Clone, Debug, PartialEq)]
pub struct ActivitySnapshot {
    pub requests: u64,
    pub bytes: u64,
    pub retries: u64,
    pub in_flight: usize,
    /// The GET waiting longest for a byte: its key and how long it has waited.
    pub stalled: Option<(String, Duration)>,
    /// Since the first GET began.
    pub elapsed: Duration,
    /// Since the last GET ended (none in flight), or zero.
    pub idle: Duration,
}

impl std::fmt::Display for ActivitySnapshot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let rate = self.bytes as f64 / self.elapsed.as_secs_f64().max(1e-3);
        write!(
            f,
            "{} GETs, {} at {}/s",
            self.requests,
            format_bytes(self.bytes),
            format_bytes(rate as u64)
        )?;
        if self.retries > 0 {
            write!(f, ", {} retried", self.retries)?;
        }
        if let Some((key, waited)) = &self.stalled {
            write!(
                f,
                "; {} in flight, {:.1} s without a byte for {key}",
                self.in_flight,
                waited.as_secs_f64()
            )?;
        }
        Ok(())
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // The maps hold plain values: one left by a panicking thread is still valid.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl HttpActivity {
    pub(super) fn begin(&self, key: &str) -> u64 {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let now = Instant::now();
        lock(&self.in_flight).insert(id, (key.to_string(), now, now));
        id
    }

    pub(super) fn progress(&self, id: u64, bytes: usize) {
        self.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
        if let Some(entry) = lock(&self.in_flight).get_mut(&id) {
            entry.2 = Instant::now();
        }
    }

    pub(super) fn end(&self, id: u64) {
        lock(&self.in_flight).remove(&id);
        self.requests.fetch_add(1, Ordering::Relaxed);
        *lock(&self.last_end) = Some(Instant::now());
    }

    /// What it has done so far and what it waits for.
    pub fn snapshot(&self) -> ActivitySnapshot {
        let now = Instant::now();
        let in_flight = lock(&self.in_flight);
        let stalled = in_flight
            .values()
            .map(|(key, _, last)| (key.clone(), now.duration_since(*last)))
            .max_by_key(|(_, waited)| *waited);
        let idle = match in_flight.is_empty() {
            true => lock(&self.last_end).map_or(Duration::ZERO, |t| now.duration_since(t)),
            false => Duration::ZERO,
        };
        ActivitySnapshot {
            requests: self.requests.load(Ordering::Relaxed),
            bytes: self.bytes.load(Ordering::Relaxed),
            retries: self.retries.load(Ordering::Relaxed),
            in_flight: in_flight.len(),
            stalled,
            elapsed: now.duration_since(self.started),
            idle,
        }
    }
}

pub struct HttpStore {
    base: String,
    agent: ureq::Agent,
    options: HttpOptions,
}

/// Why one attempt failed, and whether another may succeed.
struct Failure {
    reason: String,
    transient: bool,
}

impl HttpStore {
    pub fn new(url: &str, options: &HttpOptions) -> Result<HttpStore, String> {
        if !url.starts_with("http://") && !url.starts_with("https://") {
            return Err("only http:// and https:// URLs are read".into());
        }
        // ureq's overall timeout would replace its read timeout: the stall is ureq's, the
        // request's deadline is checked here as the body arrives.
        let mut agent = ureq::AgentBuilder::new()
            .timeout_connect(options.connect)
            .timeout_read(options.stall)
            .timeout_write(options.stall);
        if url.starts_with("https://") {
            agent = agent.tls_config(tls_config(options.ca_cert.as_deref())?);
        }
        Ok(HttpStore {
            base: url.trim_end_matches('/').to_string(),
            agent: agent.build(),
            options: options.clone(),
        })
    }

    /// `what` of `key` (the whole value or one range of it), retried as the options say.
    fn fetch(&self, key: &StoreKey, what: Want) -> Result<MaybeBytes, StorageError> {
        let url = format!("{}/{}", self.base, key.as_str());
        let label = match what {
            Want::Whole => key.as_str().to_string(),
            Want::Range(range) => format!("{} ({})", key.as_str(), range_header(range)),
        };
        self.with_retries(&url, &label, |id| self.attempt(&url, id, what))
    }

    /// The size of `key` from a HEAD's Content-Length; a GET where the server gives none.
    fn size_of(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        let url = format!("{}/{}", self.base, key.as_str());
        let head = |_| match self.agent.head(&url).call() {
            Ok(response) => Ok(Some(
                response.header("Content-Length").map(str::parse::<u64>),
            )),
            Err(ureq::Error::Status(404, _)) => Ok(None),
            // A server without HEAD (405, 501) is asked for the value instead.
            Err(ureq::Error::Status(405 | 501, _)) => Ok(Some(None)),
            Err(ureq::Error::Status(code, response)) => Err(status_failure(code, &response)),
            Err(ureq::Error::Transport(t)) => Err(self.transport_failure(&t)),
        };
        match self.with_retries(&url, &format!("{} (HEAD)", key.as_str()), head)? {
            None => Ok(None),
            Some(Some(Ok(size))) => Ok(Some(size)),
            Some(_) => Ok(self.fetch(key, Want::Whole)?.map(|b| b.len() as u64)),
        }
    }

    /// `attempt(id)` until it succeeds, fails for good, or has been retried `retries` times.
    fn with_retries<T>(
        &self,
        url: &str,
        label: &str,
        attempt: impl Fn(u64) -> Result<T, Failure>,
    ) -> Result<T, StorageError> {
        let mut retried = 0;
        loop {
            let id = self.options.activity.begin(label);
            let result = attempt(id);
            self.options.activity.end(id);
            match result {
                Ok(value) => return Ok(value),
                Err(f) if f.transient && retried < self.options.retries => {
                    let wait = FIRST_BACKOFF * 2u32.pow(retried);
                    retried += 1;
                    self.options
                        .activity
                        .retries
                        .fetch_add(1, Ordering::Relaxed);
                    log::warn!(
                        "{url}: {}; retry {retried} of {} in {:.2} s",
                        f.reason,
                        self.options.retries,
                        wait.as_secs_f64()
                    );
                    std::thread::sleep(wait);
                }
                Err(f) => {
                    let after = match retried {
                        0 => String::new(),
                        1 => " (after 1 retry, --http-retries)".to_string(),
                        n => format!(" (after {n} retries, --http-retries)"),
                    };
                    return Err(StorageError::Other(format!("{url}: {}{after}", f.reason)));
                }
            }
        }
    }

    /// One GET of `url` (of one range of it, where `what` says): the bytes, `None` for a 404,
    /// or why not. A server that ignores the Range header (200, the whole value) is served from
    /// the whole value.
    fn attempt(&self, url: &str, id: u64, what: Want) -> Result<MaybeBytes, Failure> {
        let started = Instant::now();
        let mut request = self.agent.get(url);
        if let Want::Range(range) = what {
            request = request.set("Range", &range_header(range));
        }
        let response = match request.call() {
            Ok(response) => response,
            Err(ureq::Error::Status(404, _)) => return Ok(None),
            Err(ureq::Error::Status(code, response)) => {
                return Err(status_failure(code, &response))
            }
            Err(ureq::Error::Transport(t)) => return Err(self.transport_failure(&t)),
        };
        let partial = response.status() == 206;
        let body = self.read_body(response, id, started)?;
        let range = match what {
            Want::Whole => return Ok(Some(Bytes::from(body))),
            Want::Range(range) => range,
        };
        if !partial {
            let part = extract_byte_ranges(&body, std::iter::once(range)).map_err(|e| Failure {
                reason: format!("{}: {e}", range_header(range)),
                transient: false,
            })?;
            return Ok(part.into_iter().next().map(Bytes::from));
        }
        let expected = match range {
            ByteRange::FromStart(_, Some(length)) => Some(length),
            _ => None,
        };
        match expected {
            Some(length) if body.len() as u64 != length => Err(Failure {
                reason: format!(
                    "asked for {} and got {} bytes",
                    range_header(range),
                    body.len()
                ),
                transient: false,
            }),
            _ => Ok(Some(Bytes::from(body))),
        }
    }

    /// The body of `response`, within the request's deadline and `MAX_VALUE`.
    fn read_body(
        &self,
        response: ureq::Response,
        id: u64,
        started: Instant,
    ) -> Result<Vec<u8>, Failure> {
        let mut reader = response.into_reader().take(MAX_VALUE + 1);
        let mut body = Vec::new();
        let mut buffer = [0u8; 64 << 10];
        loop {
            let n = match reader.read(&mut buffer) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.io_failure(&e, "reading the body")),
            };
            self.options.activity.progress(id, n);
            if started.elapsed() > self.options.request {
                return Err(Failure {
                    reason: format!(
                        "not whole within {:.1} s (--http-timeout): {} so far",
                        self.options.request.as_secs_f64(),
                        format_bytes(body.len() as u64)
                    ),
                    transient: false,
                });
            }
            body.try_reserve(n).map_err(|_| Failure {
                reason: format!("no host memory for {} more", format_bytes(n as u64)),
                transient: false,
            })?;
            body.extend_from_slice(&buffer[..n]);
        }
        if body.len() as u64 > MAX_VALUE {
            return Err(Failure {
                reason: "over 1 GiB".into(),
                transient: false,
            });
        }
        Ok(body)
    }

    fn transport_failure(&self, t: &ureq::Transport) -> Failure {
        let connecting = t.kind() == ureq::ErrorKind::ConnectionFailed;
        let io = std::error::Error::source(t).and_then(|s| s.downcast_ref::<std::io::Error>());
        if let Some(e) = io {
            let doing = match connecting {
                true => "connecting",
                false => "waiting for the answer",
            };
            return self.io_failure(e, doing);
        }
        Failure {
            reason: t.to_string(),
            // A refused connection is a server restarting; a bad URL or DNS is not.
            transient: connecting,
        }
    }

    fn io_failure(&self, e: &std::io::Error, doing: &str) -> Failure {
        let timed_out = matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock);
        let reason = match (timed_out, doing) {
            (true, "connecting") => format!(
                "no connection within {:.1} s (--http-connect-timeout)",
                self.options.connect.as_secs_f64()
            ),
            (true, _) => format!(
                "no bytes for {:.1} s (--http-stall-timeout)",
                self.options.stall.as_secs_f64()
            ),
            // rustls's errors reach ureq as I/O errors: an untrusted certificate among them.
            (false, _) if e.to_string().contains("certificate") => format!(
                "{doing}: {e} (a server with a private CA's certificate is trusted with \
                 --ca-cert FILE)"
            ),
            (false, _) => format!("{doing}: {e}"),
        };
        let dropped = matches!(
            e.kind(),
            ErrorKind::ConnectionReset
                | ErrorKind::ConnectionAborted
                | ErrorKind::ConnectionRefused
                | ErrorKind::BrokenPipe
                | ErrorKind::UnexpectedEof
        );
        Failure {
            reason,
            transient: dropped,
        }
    }
}

impl ReadableStorageTraits for HttpStore {
    fn get(&self, key: &StoreKey) -> Result<MaybeBytes, StorageError> {
        self.fetch(key, Want::Whole)
    }

    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        one_request_per_range(byte_ranges, |range| self.fetch(key, Want::Range(range)))
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        self.size_of(key)
    }

    fn supports_get_partial(&self) -> bool {
        true
    }
}

/// The roots an HTTPS store's certificate is checked against: the system's (Debian's
/// /etc/ssl/certs, through rustls-native-certs), Mozilla's where the system has none, and the
/// certificates in `ca_cert`.
fn tls_config(ca_cert: Option<&Path>) -> Result<Arc<rustls::ClientConfig>, String> {
    let mut roots = rustls::RootCertStore::empty();
    let system = rustls_native_certs::load_native_certs().unwrap_or_default();
    let (added, _) = roots.add_parsable_certificates(system);
    if added == 0 {
        roots.extend(webpki_roots::TLS_SERVER_ROOTS.iter().cloned());
    }
    if let Some(file) = ca_cert {
        let name = file.display();
        let certificates = CertificateDer::pem_file_iter(file)
            .map_err(|e| format!("--ca-cert {name}: {e}"))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| format!("--ca-cert {name}: not PEM certificates: {e}"))?;
        if certificates.is_empty() {
            return Err(format!("--ca-cert {name}: holds no PEM certificate"));
        }
        for certificate in certificates {
            roots
                .add(certificate)
                .map_err(|e| format!("--ca-cert {name}: {e}"))?;
        }
    }
    // ring, as ureq builds rustls: aws-lc-rs (rustls's post-quantum default) needs cmake and a
    // C build on every CI machine, for a key exchange that reading image data does not need.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|e| format!("TLS: {e}"))?
        .with_root_certificates(roots)
        .with_no_client_auth();
    Ok(Arc::new(config))
}

/// The parts of one value, each asked for by `fetch` (an empty range asks nothing); `None`
/// where the value is absent. One request a range: object stores (S3 among them) answer one
/// range a request, and the ranges a sharded store asks for (an index, then the chunks it
/// names) come one after the other anyway.
pub(super) fn one_request_per_range<'a>(
    byte_ranges: ByteRangeIterator<'a>,
    mut fetch: impl FnMut(ByteRange) -> Result<MaybeBytes, StorageError>,
) -> Result<MaybeBytesIterator<'a>, StorageError> {
    let mut parts = Vec::new();
    for range in byte_ranges {
        if let ByteRange::FromStart(_, Some(0)) = range {
            parts.push(Ok(Bytes::new()));
            continue;
        }
        match fetch(range)? {
            Some(bytes) => parts.push(Ok(bytes)),
            None => return Ok(None),
        }
    }
    Ok(Some(Box::new(parts.into_iter())))
}

/// What one GET asks for.
#[derive(Clone, Copy, Debug)]
enum Want {
    Whole,
    Range(ByteRange),
}

/// The Range header's value for `range` (RFC 9110 §14.1.2: the last byte is inclusive).
fn range_header(range: ByteRange) -> String {
    match range {
        ByteRange::FromStart(start, None) => format!("bytes={start}-"),
        ByteRange::FromStart(start, Some(length)) => {
            format!("bytes={start}-{}", start + length.max(1) - 1)
        }
        ByteRange::Suffix(length) => format!("bytes=-{length}"),
    }
}

fn status_failure(code: u16, response: &ureq::Response) -> Failure {
    Failure {
        reason: match code {
            416 => "HTTP 416: the range asked for is past the value's end".to_string(),
            _ => format!("HTTP {code} {}", response.status_text()),
        },
        transient: code >= 500 || code == 429,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_activity_line_says_what_is_in_flight_and_for_how_long() {
        let activity = HttpActivity::default();
        let id = activity.begin("0/c/1/2/3");
        activity.progress(id, 1 << 20);
        let later = activity.begin("0/c/0/0/0");
        activity.end(id);
        std::thread::sleep(Duration::from_millis(30));
        let s = activity.snapshot();
        assert_eq!((s.requests, s.bytes, s.in_flight), (1, 1 << 20, 1));
        let (key, waited) = s.stalled.clone().unwrap();
        assert_eq!(key, "0/c/0/0/0");
        assert!(waited >= Duration::from_millis(30));
        let line = s.to_string();
        assert!(line.starts_with("1 GETs, 1.00 MiB at "), "{line}");
        assert!(
            line.contains("1 in flight") && line.contains("for 0/c/0/0/0"),
            "{line}"
        );
        activity.end(later);
        assert_eq!(activity.snapshot().stalled, None);
    }
}
