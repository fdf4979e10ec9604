//! tests/fixtures/faulty_http.py as a child process: a store served over HTTP (or HTTPS with a
//! certificate the test made), killed when dropped.

use std::io::BufRead;
use std::path::Path;
use std::process::{Child, Command, Stdio};

pub struct FaultyServer {
    child: Child,
    pub port: u16,
    scheme: &'static str,
}

impl FaultyServer {
    /// `None` (and the test says it skipped) where there is no python3.
    pub fn start(root: &Path) -> Option<FaultyServer> {
        Self::start_with(root, &[], "http")
    }

    /// HTTPS with the certificate chain `cert` and its key `key` (PEM).
    pub fn start_tls(root: &Path, cert: &Path, key: &Path) -> Option<FaultyServer> {
        let args = ["--tls", cert.to_str().unwrap(), key.to_str().unwrap()];
        Self::start_with(root, &args, "https")
    }

    fn start_with(root: &Path, args: &[&str], scheme: &'static str) -> Option<FaultyServer> {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/faulty_http.py");
        let Ok(mut child) = Command::new("python3")
            .arg(script)
            .arg(root)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
        else {
            eprintln!("skipped: no python3 to serve the store");
            return None;
        };
        let mut line = String::new();
        let stdout = child.stdout.take().unwrap();
        std::io::BufReader::new(stdout)
            .read_line(&mut line)
            .unwrap();
        let port = line
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("no port in {line:?}"));
        Some(FaultyServer {
            child,
            port,
            scheme,
        })
    }

    /// The store `served.ome.zarr` through `mode` (see faulty_http.py).
    pub fn url(&self, mode: &str) -> String {
        self.url_of(mode, "served.ome.zarr")
    }

    pub fn url_of(&self, mode: &str, name: &str) -> String {
        format!("{}://127.0.0.1:{}/{mode}/{name}", self.scheme, self.port)
    }

    /// The body bytes sent since the last call (plain HTTP only).
    pub fn bytes_sent(&self) -> u64 {
        let url = format!("http://127.0.0.1:{}/bytes-sent", self.port);
        ureq::get(&url)
            .call()
            .unwrap()
            .into_string()
            .unwrap()
            .parse()
            .unwrap()
    }
}

impl Drop for FaultyServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
