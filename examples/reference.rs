//! Renders a scene with the CPU reference ray caster (no GPU): `reference SCENE.json OUT.png
//! [STEP]`, STEP in smallest spacings (default 0.25). For checking a picture against the
//! independent renderer by eye; the tests compare the two numerically.

use std::process::ExitCode;
use volslice::scene::Scene;
use volslice::volume::{self, LoadOptions};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (scene, out) = match args.as_slice() {
        [scene, out] | [scene, out, _] => (scene, out),
        _ => {
            eprintln!("usage: reference SCENE.json OUT.png [STEP]");
            return ExitCode::from(2);
        }
    };
    let step: f64 = args.get(2).map_or(Ok(0.25), |s| s.parse()).unwrap_or(0.25);
    let run = || -> Result<(), String> {
        let scene = Scene::from_file(std::path::Path::new(scene))?;
        let spec = scene.volume.clone().ok_or("the scene names no volume")?;
        let mut volume = volume::load(&spec, &LoadOptions::default()).map_err(|e| e.to_string())?;
        if let Some(s) = scene.spacing {
            volume.set_spacing(s).map_err(|e| e.to_string())?;
        }
        let view = scene.view(&volume);
        let image = volslice::reference::render(&volume, &view, step);
        image.save(out).map_err(|e| format!("{out}: {e}"))
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("reference: {e}");
            ExitCode::FAILURE
        }
    }
}
