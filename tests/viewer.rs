//! The windowed viewer in a real X window under Xvfb (scripts/test.sh installs it), on lavapipe
//! with the validation layer: a scripted session orbits, switches mode, changes the budget,
//! resizes the window, saves a screenshot and quits. The screenshot must not be blank and must
//! match the headless render of the same view; the residency never passes the budget.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Xvfb {
    child: Child,
    display: String,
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

/// Removes display `number`'s lock file and socket if the server that made them is gone (one
/// killed without the chance to clean up).
fn reclaim_stale_display(number: u32) {
    let lock = format!("/tmp/.X{number}-lock");
    let Ok(text) = std::fs::read_to_string(&lock) else {
        return;
    };
    let alive = text
        .trim()
        .parse::<u32>()
        .is_ok_and(|pid| Path::new(&format!("/proc/{pid}")).exists());
    if !alive {
        let _ = std::fs::remove_file(&lock);
        let _ = std::fs::remove_file(format!("/tmp/.X11-unix/X{number}"));
    }
}

fn start_xvfb() -> Xvfb {
    let binary = ["/usr/bin/Xvfb", "/usr/local/bin/Xvfb"]
        .into_iter()
        .find(|p| Path::new(p).exists())
        .expect("Xvfb is not installed: run the README's test command (it installs xvfb)");
    for number in 90..110 {
        reclaim_stale_display(number);
        let socket = format!("/tmp/.X11-unix/X{number}");
        if Path::new(&socket).exists() {
            continue;
        }
        let child = Command::new(binary)
            .args([
                format!(":{number}"),
                "-screen".into(),
                "0".into(),
                "800x600x24".into(),
                "-nolisten".into(),
                "tcp".into(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts");
        // Guarded at once: if the display never comes up, dropping the guard reaps the process.
        let guard = Xvfb {
            child,
            display: format!(":{number}"),
        };
        let start = Instant::now();
        while !Path::new(&socket).exists() && start.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(50));
        }
        if Path::new(&socket).exists() {
            return guard;
        }
    }
    panic!("no free X display between :90 and :109");
}

#[test]
fn scripted_session_in_a_real_window() {
    let xvfb = start_xvfb();
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.png");
    let outlined = dir.path().join("outlined.png");
    let script = dir.path().join("session.txt");
    std::fs::write(
        &script,
        format!(
            "wait 2\norbit 30 10\ndrag 4 40 0\nwait 2\nmode object\nwait 2\nbudget 64MiB\nresize 320 240\nwait 3\nscreenshot {}\noutlines on\nwait 1\nscreenshot {}\nshading on\nwait 1\nshading off\nwait 1\nquit\n",
            shot.display(),
            outlined.display()
        ),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "view",
            "synthetic:marschner-lobb:32",
            "--size",
            "256x200",
            "--script",
            script.to_str().unwrap(),
        ])
        .env("DISPLAY", &xvfb.display)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .expect("the viewer runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "viewer failed:\n{stdout}\n{stderr}");
    assert!(
        !stderr.contains("vulkan:"),
        "validation messages:\n{stderr}"
    );
    let summary = stdout
        .lines()
        .find(|l| l.starts_with("viewer:") && l.contains(" frames, median frame"))
        .expect("a summary line");
    println!("{summary}");
    assert!(summary.contains(" 0 budget violations"), "{summary}");
    // Only what changed goes to the device: a new mode re-uploads every block (3D images become
    // stacks) and shading uploads the gradient images, but the budget (with room to spare), the
    // resize and shading off upload nothing.
    let uploads: Vec<(&str, u64)> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("viewer: "))
        .filter_map(|l| l.split_once(" uploaded "))
        .map(|(why, rest)| (why, rest.split(' ').next().unwrap().parse().unwrap()))
        .collect();
    println!("uploads: {uploads:?}");
    let bytes = |why: &str| {
        uploads
            .iter()
            .filter(|u| u.0 == why)
            .map(|u| u.1)
            .collect::<Vec<_>>()
    };
    assert!(bytes("mode")[0] > 0, "{uploads:?}");
    assert_eq!(bytes("budget"), vec![0], "{uploads:?}");
    assert!(
        bytes("resize").iter().all(|&b| b == 0) && !bytes("resize").is_empty(),
        "{uploads:?}"
    );
    let shading = bytes("shading");
    assert!(
        shading.len() == 2 && shading[0] > 0 && shading[1] == 0,
        "{uploads:?}"
    );
    let numbers: Vec<u64> = summary
        .split_whitespace()
        .filter_map(|w| w.trim_end_matches(',').parse().ok())
        .collect();
    // "… peak P of budget B …": the residency stayed under the (last) budget.
    let (peak, budget) = (numbers[numbers.len() - 3], numbers[numbers.len() - 2]);
    assert!(peak <= budget && budget == 64 << 20, "{summary}");

    let image = image::open(&shot).unwrap().to_rgb8();
    assert_eq!(
        image.dimensions(),
        (320, 240),
        "the screenshot follows the resized window"
    );
    let lit = image
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c > 8))
        .count();
    assert!(lit > 320 * 240 / 20, "the screenshot is blank");
    // The same view, headless.
    let headless = dir.path().join("headless.png");
    let render = Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args([
            "render",
            "--scene",
            shot.with_extension("json").to_str().unwrap(),
            "-o",
            headless.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        render.status.success(),
        "{}",
        String::from_utf8_lossy(&render.stderr)
    );
    let expected = image::open(&headless).unwrap().to_rgb8();
    let db = volslice::metrics::psnr(&image, &expected);
    println!("viewer screenshot vs headless render of the same view: {db:.2} dB");
    assert!(db >= 40.0, "{db:.2} dB");
    // B (here `outlines on`) draws the block boxes over the same view.
    let with_outlines = image::open(&outlined).unwrap().to_rgb8();
    let changed = with_outlines
        .pixels()
        .zip(image.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > 200,
        "block outlines changed only {changed} pixels"
    );
}
