//! `SceneEdits`: fields laid over a scene, each replacing its own, as the command line's flags
//! are over a scene file and Python's `render` keywords over a `Scene`; one place for both.

use super::{CameraSpec, Clip, Scene, TfSpec};
use crate::scene::{Blend, Mode, TfClassification};
use crate::slicing::Intermediate;

/// What to change; `None` keeps the scene's field.
#[derive(Clone, Debug, Default)]
pub struct SceneEdits {
    pub tf: Option<TfSpec>,
    pub range: Option<[f64; 2]>,
    /// The crop box's two corners, in world units.
    pub crop: Option<[[f64; 3]; 2]>,
    pub plane: Option<[f64; 4]>,
    pub camera: Option<CameraSpec>,
    pub image: Option<[u32; 2]>,
    pub background: Option<[f64; 3]>,
    pub step_voxels: Option<f64>,
    pub mode: Option<Mode>,
    pub classification: Option<TfClassification>,
    pub blend: Option<Blend>,
    pub inter: Option<Intermediate>,
    /// Shading on (the scene's constants, else the defaults) or off.
    pub shading: Option<bool>,
    /// The direction towards the light; turns shading on.
    pub light: Option<[f64; 3]>,
}

impl SceneEdits {
    /// Sets every field given, then checks the scene as a whole.
    pub fn apply(self, scene: &mut Scene) -> Result<(), String> {
        if let Some(spec) = self.tf {
            scene.set_tf(spec);
        }
        if self.range.is_some() {
            scene.range = self.range;
        }
        if self.crop.is_some() || self.plane.is_some() {
            let clip = scene.clip.get_or_insert(Clip {
                crop: None,
                plane: None,
            });
            clip.crop = self.crop.or(clip.crop);
            clip.plane = self.plane.or(clip.plane);
        }
        if self.camera.is_some() {
            scene.camera = self.camera;
        }
        scene.image = self.image.unwrap_or(scene.image);
        scene.background = self.background.unwrap_or(scene.background);
        scene.step_voxels = self.step_voxels.unwrap_or(scene.step_voxels);
        scene.mode = self.mode.unwrap_or(scene.mode);
        scene.classification = self.classification.unwrap_or(scene.classification);
        scene.blend = self.blend.unwrap_or(scene.blend);
        scene.inter = self.inter.unwrap_or(scene.inter);
        match self.shading {
            Some(true) => scene.shading = Some(scene.shading.unwrap_or_default()),
            Some(false) => scene.shading = None,
            None => {}
        }
        if let Some(light) = self.light {
            let mut shading = scene.shading.unwrap_or_default();
            shading.light_dir = Some(light);
            scene.shading = Some(shading);
        }
        scene.validate()
    }
}
