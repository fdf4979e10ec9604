//! Xvfb for the tests that open a real window (the viewer's, the docs' `view` commands).

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

pub struct Xvfb {
    child: Child,
    pub display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        // SIGTERM lets Xvfb remove its lock file and socket; SIGKILL would leave them behind and
        // use the display up for later runs.
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(3) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts Xvfb on a display it picks itself (`-displayfd`: no check-then-spawn race with other
/// runs, and no socket of theirs is ever touched), and returns once a real X connection to it
/// has been accepted.
pub fn start_xvfb() -> Xvfb {
    let binary = ["/usr/bin/Xvfb", "/usr/local/bin/Xvfb"]
        .into_iter()
        .find(|p| Path::new(p).exists())
        .expect("Xvfb is not installed: run the README's test command (it installs xvfb)");
    let mut child = Command::new(binary)
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "800x600x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("Xvfb starts");
    let stdout = child.stdout.take().expect("piped");
    // Guarded at once: if the display never comes up, dropping the guard reaps the process.
    let mut guard = Xvfb {
        child,
        display: String::new(),
    };
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut lines = BufReader::new(stdout).lines();
        if let Some(Ok(first)) = lines.next() {
            let _ = tx.send(first);
        }
        // Drained to the end so that Xvfb never writes into a closed pipe.
        for _ in lines {}
    });
    let number: u32 = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("Xvfb announced its display within 30 s")
        .trim()
        .parse()
        .expect("Xvfb's -displayfd line is a display number");
    guard.display = format!(":{number}");
    x_handshake(number).unwrap_or_else(|e| panic!("no X connection to :{number}: {e}"));
    guard
}

/// Connects to display `number` over its Unix socket and completes the X11 connection setup:
/// the server answers Success (1) only once it serves clients.
fn x_handshake(number: u32) -> std::io::Result<()> {
    let mut stream = UnixStream::connect(format!("/tmp/.X11-unix/X{number}"))?;
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    // Little-endian, protocol 11.0, no authorisation.
    stream.write_all(&[b'l', 0, 11, 0, 0, 0, 0, 0, 0, 0, 0, 0])?;
    let mut reply = [0u8; 8];
    stream.read_exact(&mut reply)?;
    if reply[0] == 1 {
        Ok(())
    } else {
        Err(std::io::Error::other(format!(
            "setup refused (status {})",
            reply[0]
        )))
    }
}

/// Runs `volslice view ARGS --script SCRIPT` in `display` under validation; asserts that it
/// succeeded without a validation message and returns its (stdout, stderr).
pub fn scripted_view(display: &str, args: &[&str], script: &Path) -> (String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .arg("view")
        .args(args)
        .args(["--script", script.to_str().unwrap()])
        .env("DISPLAY", display)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success() && !stderr.contains("vulkan:"),
        "{stderr}"
    );
    (stdout, stderr)
}
