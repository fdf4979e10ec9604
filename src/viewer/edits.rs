//! The script's edits without a key: the TF, the crop box and clip plane, the classification,
//! the blend (also on X), and the scene saved. Each changes only what it must: a TF or crop box re-classifies and
//! re-plans (uploading only blocks whose texels changed), a clip plane is a push constant, a
//! classification rebuilds keeping the blocks.

use super::actions::{ChannelEdit, Edit};
use super::app::App;
use crate::config::Compositing;
use crate::error::Error;
use crate::scene::{Blend, Scene};
use std::path::Path;

impl App {
    pub(super) fn edit(&mut self, edit: Edit) -> Result<(), Error> {
        match edit {
            Edit::Tf(tf) => {
                self.view.tf = tf;
                self.replan()
            }
            Edit::TfFile(spec) => {
                self.view.tf = spec.resolve(self.view.range).map_err(Error::Scene)?;
                self.replan()
            }
            Edit::ClipBox(lo, hi) => {
                self.view.clip_box = Some((lo, hi));
                self.replan()
            }
            Edit::ClipPlane([x, y, z, d]) => {
                // Unit length, as a scene's plane is resolved.
                let length = (x * x + y * y + z * z).sqrt();
                self.view.clip_plane = Some([x / length, y / length, z / length, d / length]);
                Ok(())
            }
            Edit::ClipOff => {
                self.view.clip_plane = None;
                match self.view.clip_box.take() {
                    Some(_) => self.replan(),
                    None => Ok(()),
                }
            }
            Edit::Classification(classification) => {
                self.options.classification = classification;
                // Leaping, where the session started with it, applies to post-classification only.
                self.options.leaping = self.config.render.leaping && !self.options.preintegrated();
                self.options.validate(self.view.shading.enabled)?;
                self.rebuild("classification")
            }
            Edit::Blend(blend) => self.set_blend(blend),
            Edit::Channel(c, edit) => {
                let count = self.view.channels.len();
                let Some(channel) = self.view.channels.get_mut(c) else {
                    return Err(Error::Scene(format!(
                        "channel {c}: the view draws {count} channels together (open the volume with --channel all)"
                    )));
                };
                match edit {
                    ChannelEdit::Visible(shown) => channel.visible = shown,
                    ChannelEdit::Tf(tf) => channel.tf = tf,
                    ChannelEdit::Range(lo, hi) => {
                        crate::scene::check_range(lo, hi).map_err(Error::Scene)?;
                        channel.range = (lo, hi);
                    }
                    ChannelEdit::Colour(rgb) => channel.colour = rgb,
                }
                self.replan()
            }
            Edit::Step(step) => {
                if !(0.05..=16.0).contains(&step) {
                    return Err(Error::Scene(format!("step {step}: 0.05 to 16 voxels")));
                }
                self.view.step_voxels = step;
                self.replan()
            }
            Edit::EarlyTermination(on) => {
                self.options.compositing = match on {
                    true => {
                        Compositing::exact(self.view.shading.brightest(), !self.options.tiles())
                    }
                    false => Compositing::BackToFront,
                };
                self.options.validate(self.view.shading.enabled)?;
                self.rebuild("early termination")
            }
            Edit::Light(direction) => {
                let length = glam::DVec3::from(direction).length();
                if !(length > 1e-9 && length.is_finite()) {
                    return Err(Error::Scene("the light needs a direction".into()));
                }
                self.view.shading.light_dir = Some(direction.map(|c| c / length));
                Ok(())
            }
            Edit::Range(lo, hi) => {
                crate::scene::check_range(lo, hi).map_err(Error::Scene)?;
                self.view.range = (lo, hi);
                // Shaded, the gradient images were made for the old range.
                match self.view.shading.enabled {
                    true => self.rebuild("range"),
                    false => self.replan(),
                }
            }
            Edit::SaveScene(path) => {
                let free = self.free_area().map(|[_, _, w, h]| [w, h]);
                self.save_scene(&path, free)
            }
            Edit::SaveTf(path) => {
                let preset =
                    crate::tf_file::to_paraview(&self.view.tf, self.view.range, "volslice");
                crate::output::write_text(&path, &preset)?;
                println!("viewer: wrote the TF to {}", path.display());
                Ok(())
            }
        }
    }

    /// Composite, max or min (the next of the three for `None`): a rebuild keeping the blocks.
    /// Max and min draw without early termination and leaping; composite gets back the
    /// session's own compositing.
    fn set_blend(&mut self, blend: Option<Blend>) -> Result<(), Error> {
        let blend = blend.unwrap_or(match self.view.blend {
            Blend::Composite => Blend::Max,
            Blend::Max => Blend::Min,
            Blend::Min => Blend::Composite,
        });
        let session = self.config.render;
        self.view.blend = blend;
        self.options.blend = blend;
        (self.options.compositing, self.options.leaping) = match blend.projects() {
            true => (Compositing::BackToFront, false),
            false => (
                session.compositing,
                session.leaping && !self.options.preintegrated(),
            ),
        };
        self.options.validate(self.view.shading.enabled)?;
        self.rebuild(blend.label())
    }

    /// Re-classifies the blocks for the view's TF and crop box and re-plans, as a TF change;
    /// says how long it took and what it uploaded.
    fn replan(&mut self) -> Result<(), Error> {
        let Some(r) = self.running.as_mut().and_then(|r| r.renderer.as_mut()) else {
            return Ok(());
        };
        let started = std::time::Instant::now();
        let before = r.uploaded_bytes();
        let blocks = r.set_transfer_function(&*self.config.volume, &self.view)?;
        println!(
            "viewer: re-plan in {:.1} ms, {blocks} blocks ({} texel bytes) to the device",
            started.elapsed().as_secs_f64() * 1e3,
            r.uploaded_bytes() - before
        );
        Ok(())
    }

    pub(super) fn screenshot(&mut self, path: &Path) -> Result<(), Error> {
        if !self.write_shown(path)? {
            return Ok(());
        }
        let free = self.free_area();
        // The view beside it, as a scene file: `volslice render --scene` redraws it headless.
        let scene_path = path.with_extension("json");
        self.save_scene(&scene_path, free.map(|[_, _, w, h]| [w, h]))?;
        println!(
            "screenshot {} (view in {})",
            path.display(),
            scene_path.display()
        );
        Ok(())
    }

    /// `--record`: the frame just presented as the next numbered PNG of `dir`.
    pub(super) fn record_frame(&mut self, dir: &Path) -> Result<(), Error> {
        let path = crate::animation::AnimationTarget::frame_path(dir, self.recorded);
        if self.write_shown(&path)? {
            self.recorded += 1;
        }
        Ok(())
    }

    /// The last frame drawn, read back and cropped to the area the panel leaves (where the
    /// volume is centred: what a render of that size draws, to the pixel), as a PNG at `path`.
    /// False when there is no renderer to read.
    fn write_shown(&mut self, path: &Path) -> Result<bool, Error> {
        let free = self.free_area();
        let Some(renderer) = self.running.as_mut().and_then(|r| r.renderer.as_mut()) else {
            return Ok(false);
        };
        let mut image = renderer.read_back(self.view.background)?;
        if let Some([x, y, w, h]) = free {
            image = image::imageops::crop_imm(&image, x, y, w, h).to_image();
        }
        crate::output::write_png(&image, path)?;
        Ok(true)
    }

    /// The view and budget as a scene file that `volslice render --scene` (or `view --scene`)
    /// redraws, at `image`'s size where it is not the frame's.
    pub(super) fn save_scene(&self, path: &Path, image: Option<[u32; 2]>) -> Result<(), Error> {
        let mut scene = Scene::from_view(
            &self.view,
            (
                self.config.volume_spec.clone(),
                self.config.volume.source_provenance(),
            ),
            self.options.mode,
            self.options.classification,
        );
        // The budget the volume is drawn under (less what the controls hold), so that the same
        // plan (and image) comes back headless.
        scene.budget = self.running.as_ref().map(|r| {
            let controls = r.controls.as_ref().map_or(0, |c| c.held_bytes());
            r.gpu.memory_stats().budget - controls
        });
        if let Some(image) = image {
            scene.image = image;
        }
        Ok(crate::output::write_text(path, &scene.to_json())?)
    }
}
