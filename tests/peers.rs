//! `volslice bench --peer FILE`: another renderer's frame 0 is scored against the bench's own
//! reference, and the bench names its fastest row at the peer's PSNR and its best row within
//! the peer's frame time, with the ratio and the gain computed from the rows it wrote; peers it
//! cannot score are refused by file before the sweep.

use std::path::Path;
use std::process::Command;

const VOLUME: &str = "synthetic:marschner-lobb:32";

fn bench(dir: &Path, peer: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_volslice"))
        .args(["bench", VOLUME, "--frames", "2", "--size", "64x64"])
        .args([
            "--modes",
            "image",
            "--budgets",
            "400",
            "--block-sizes",
            "16",
        ])
        .args([
            "--culling",
            "blocks",
            "--drawing",
            "marched",
            "--steps",
            "1,3",
        ])
        .args(["--samplings", "per-block", "--report"])
        .arg(dir.join("rows.json"))
        .arg("--plot")
        .arg(dir.join("plot.png"))
        .arg("--peer")
        .arg(peer)
        .env("VOLSLICE_VALIDATION", "1")
        .output()
        .unwrap()
}

/// A peer's JSON beside a PNG of `size`² (every pixel `grey`).
fn peer(
    dir: &Path,
    name: &str,
    volume: &str,
    size: u32,
    grey: u8,
    median_ms: f64,
) -> std::path::PathBuf {
    let png = format!("{name}.png");
    image::RgbImage::from_pixel(size, size, image::Rgb([grey; 3]))
        .save(dir.join(&png))
        .unwrap();
    let json = dir.join(format!("{name}.json"));
    // The same frame stands for its view turned by 30° (`frame_oblique`).
    let figures = serde_json::json!({
        "peer": format!("test peer {name}"), "volume": volume, "size": size,
        "median_ms": median_ms, "frame0": png, "frame_oblique": png,
    });
    std::fs::write(&json, figures.to_string()).unwrap();
    json
}

#[test]
fn a_peer_is_scored_and_compared_at_equal_quality() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A black frame scores below every row; at 1e6 ms every row is within its time.
    let slow = peer(d, "slow", VOLUME, 64, 0, 1e6);
    let out = bench(d, &slow);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(d.join("rows.json")).unwrap()).unwrap();
    assert_eq!(rows.len(), 2, "{rows:?}");
    let wall = |r: &serde_json::Value| r["wall_ms_median"].as_f64().unwrap();
    let db = |r: &serde_json::Value| r["psnr_db"].as_f64().unwrap();
    let turned = |r: &serde_json::Value| r["psnr_oblique_db"].as_f64().unwrap();
    let fastest = rows
        .iter()
        .min_by(|a, b| wall(a).total_cmp(&wall(b)))
        .unwrap();
    let line = stdout
        .lines()
        .find(|l| l.starts_with("test peer slow"))
        .unwrap_or_else(|| panic!("no peer line in:\n{stdout}"));
    println!("{line}");
    // The black frame's PSNR, as the table prints it, is a blank image's: low, and finite.
    let fields: Vec<&str> = line.split(" | ").collect();
    let (peer_db, peer_turned) = fields[3]
        .split_once(" (")
        .map(|(a, b)| {
            (
                a.parse::<f64>().unwrap(),
                b.trim_end_matches(')').parse::<f64>().unwrap(),
            )
        })
        .unwrap_or_else(|| panic!("no PSNR (30°) in {line}"));
    assert!((0.0..20.0).contains(&peer_db), "{line}");
    assert!((0.0..20.0).contains(&peer_turned), "{line}");
    let ratio = format!(
        "{:.1}, {:.2} ({:.2}) ({:.2}×)",
        wall(fastest),
        db(fastest),
        turned(fastest),
        wall(fastest) / 1e6
    );
    // The gain is the lesser of the two views'.
    let least = |r: &serde_json::Value| (db(r) - peer_db).min(turned(r) - peer_turned);
    let best = rows
        .iter()
        .max_by(|a, b| least(a).total_cmp(&least(b)))
        .unwrap();
    let gain = format!(
        "{:.2} ({:.2}) ({:+.2} dB)",
        db(best),
        turned(best),
        least(best)
    );
    assert!(fields[4].ends_with(&ratio), "{} against {ratio}", fields[4]);
    assert!(fields[5].ends_with(&gain), "{} against {gain}", fields[5]);
    assert!(
        fields[4].contains(&format!("step {}", fastest["step"].as_f64().unwrap())),
        "{line}"
    );
    // With a peer the plot's sixth cell (bottom right) holds the wall-clock frontier.
    let figure = image::open(d.join("plot.png")).unwrap().to_rgb8();
    let inked = (1200..1800)
        .flat_map(|y| (800..1600).map(move |x| (x, y)))
        .filter(|&(x, y)| figure.get_pixel(x, y).0 != [255, 255, 255])
        .count();
    assert!(inked > 20_000, "the peer panel holds {inked} inked pixels");

    // A peer as good as nothing the bench drew, and faster than every row: neither exists.
    let unbeatable = peer(d, "unbeatable", VOLUME, 64, 0, 1e-3);
    let figures = std::fs::read_to_string(&unbeatable).unwrap();
    let out = bench(d, &unbeatable);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{figures}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("test peer unbeatable"))
        .unwrap();
    assert!(line.ends_with("none"), "{line}");
}

#[test]
fn peers_the_bench_cannot_score_are_refused_by_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            peer(d, "other", "synthetic:sphere:32", 64, 0, 10.0),
            "which the sweep does not",
        ),
        (peer(d, "small", VOLUME, 32, 0, 10.0), "drawn at 32²"),
    ];
    for (json, words) in cases {
        let out = bench(d, &json);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{}: accepted", json.display());
        assert!(
            err.contains(&json.display().to_string()) && err.contains(words),
            "{err}"
        );
    }
    let missing = peer(d, "missing", VOLUME, 64, 0, 10.0);
    std::fs::remove_file(d.join("missing.png")).unwrap();
    let out = bench(d, &missing);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("missing.png"),
        "{err}"
    );
    std::fs::write(&missing, "{\"peer\": 1}").unwrap();
    let out = bench(d, &missing);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("missing.json"),
        "{err}"
    );
}
