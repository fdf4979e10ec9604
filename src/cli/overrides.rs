//! `SceneOverrides`: the flags that override a scene file's fields, shared by `render` and
//! `view` and applied to a `Scene` in one place.

use super::{image_size, pair, triple};
use clap::Args;
use volslice::scene::{
    parse_tf_spec, Blend, CameraSpec, Mode, Scene, SceneEdits, TfClassification,
};
use volslice::slicing::Intermediate;
use volslice::Error;

/// Every field of the scene a flag can set; each flag overrides its field.
#[derive(Args, Clone, Default)]
pub struct SceneOverrides {
    #[arg(long, help = super::tf_help())]
    pub tf: Option<String>,
    /// Crop box X0,Y0,Z0,X1,Y1,Z1 in world units (the volume's box is centred on the origin):
    /// only what is inside it is drawn.
    #[arg(long, value_parser = six, allow_hyphen_values = true)]
    pub clip_box: Option<[f64; 6]>,
    /// Clip plane NX,NY,NZ,D: only the points p with n·p ≥ D are drawn.
    #[arg(long, value_parser = four, allow_hyphen_values = true)]
    pub clip_plane: Option<[f64; 4]>,
    /// Value range LO,HI that maps to 0..1 (default: the data's min..max).
    #[arg(long, value_parser = pair, allow_hyphen_values = true)]
    pub range: Option<[f64; 2]>,
    /// Camera eye X,Y,Z (default: an orbit view framing the volume).
    #[arg(long, value_parser = triple::<f64>, allow_hyphen_values = true)]
    pub eye: Option<[f64; 3]>,
    /// Camera target X,Y,Z (default 0,0,0).
    #[arg(long, value_parser = triple::<f64>, allow_hyphen_values = true)]
    pub target: Option<[f64; 3]>,
    /// Camera up X,Y,Z (default 0,0,1).
    #[arg(long, value_parser = triple::<f64>, allow_hyphen_values = true)]
    pub up: Option<[f64; 3]>,
    /// Vertical field of view in degrees (default 30).
    #[arg(long, allow_hyphen_values = true)]
    pub fov: Option<f64>,
    /// Image (or window) size WxH (default 512x512).
    #[arg(long, value_parser = image_size)]
    pub size: Option<[u32; 2]>,
    /// Background R,G,B in 0..1 (default black).
    #[arg(long, value_parser = triple::<f64>, allow_hyphen_values = true)]
    pub background: Option<[f64; 3]>,
    /// Distance between slices in units of the smallest voxel spacing (default 1).
    #[arg(long, allow_hyphen_values = true)]
    pub step: Option<f64>,
    /// Slicing mode: image (image-aligned planes through a 3D image) or object (three stacks of
    /// 2D slices, the one most facing the viewer drawn).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// How the TF classifies samples: post (each plane's value through the TF) or
    /// pre-integrated (each segment between planes through a table of the TF's integral;
    /// 3D blocks, marched or sliced). Default: the scene's, else post.
    #[arg(long, value_enum)]
    pub classification: Option<TfClassification>,
    /// How a ray's samples make its pixel: composite (emission and absorption), max
    /// (maximum-intensity projection) or min (minimum-intensity projection): the TF of the
    /// ray's largest (smallest) value. Max and min draw without early termination.
    #[arg(long, value_enum)]
    pub blend: Option<Blend>,
    /// Object-aligned mode: intermediate slices between stored slices, auto or 0..=15
    /// (auto: about one slice per pixel footprint; 0: none).
    #[arg(long, value_parser = Intermediate::parse)]
    pub inter: Option<Intermediate>,
    /// Gradient shading (§5.2), diffuse and specular (default: the scene's, else off).
    #[arg(long, overrides_with = "no_shading")]
    pub shading: bool,
    /// No shading, whatever the scene says.
    #[arg(long, overrides_with = "shading")]
    pub no_shading: bool,
    /// Direction towards the light X,Y,Z in world space (default: a headlight); turns shading on.
    #[arg(long, value_parser = triple::<f64>, allow_hyphen_values = true)]
    pub light: Option<[f64; 3]>,
}

impl SceneOverrides {
    /// Sets every field a flag names, then checks the scene as a whole.
    pub fn apply(&self, scene: &mut Scene) -> Result<(), Error> {
        let tf = match &self.tf {
            Some(tf) => Some(
                parse_tf_spec(tf, std::path::Path::new(""))
                    .map_err(|e| Error::Scene(format!("--tf {e}")))?,
            ),
            None => None,
        };
        let edits = SceneEdits {
            tf,
            range: self.range,
            crop: self
                .clip_box
                .map(|[x0, y0, z0, x1, y1, z1]| [[x0, y0, z0], [x1, y1, z1]]),
            plane: self.clip_plane,
            camera: self.camera(scene)?,
            image: self.size,
            background: self.background,
            step_voxels: self.step,
            mode: self.mode,
            classification: self.classification,
            blend: self.blend,
            inter: self.inter,
            // --no-shading wins over --shading; --light turns it on again.
            shading: match (self.shading, self.no_shading) {
                (_, true) => Some(false),
                (true, false) => Some(true),
                (false, false) => None,
            },
            light: self.light,
        };
        edits.apply(scene).map_err(Error::Scene)
    }

    /// The camera the flags give, where any camera flag is given: each flag's field, the
    /// others the scene's (or the defaults).
    fn camera(&self, scene: &Scene) -> Result<Option<CameraSpec>, Error> {
        if self.eye.is_none() && self.target.is_none() && self.up.is_none() && self.fov.is_none() {
            return Ok(None);
        }
        let base = scene.camera.clone();
        let eye = match (self.eye, &base) {
            (Some(e), _) => e,
            (None, Some(c)) => c.eye,
            (None, None) => {
                return Err(Error::Usage(
                    "--target/--up/--fov need --eye (or a scene camera)".into(),
                ))
            }
        };
        Ok(Some(CameraSpec {
            eye,
            target: self
                .target
                .or(base.as_ref().map(|c| c.target))
                .unwrap_or([0.0; 3]),
            up: self
                .up
                .or(base.as_ref().map(|c| c.up))
                .unwrap_or([0.0, 0.0, 1.0]),
            fov_y_deg: self
                .fov
                .or(base.as_ref().map(|c| c.fov_y_deg))
                .unwrap_or(30.0),
        }))
    }
}

/// Parses a clip plane `NX,NY,NZ,D`.
fn four(text: &str) -> Result<[f64; 4], String> {
    super::numbers(text, "NX,NY,NZ,D")
}

/// Parses a box `X0,Y0,Z0,X1,Y1,Z1`.
fn six(text: &str) -> Result<[f64; 6], String> {
    super::numbers(text, "X0,Y0,Z0,X1,Y1,Z1")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_override_only_their_fields() {
        let mut scene = Scene {
            step_voxels: 0.5,
            camera: Some(CameraSpec {
                eye: [0.0, -3.0, 0.0],
                target: [0.0; 3],
                up: [0.0, 0.0, 1.0],
                fov_y_deg: 20.0,
            }),
            ..Scene::default()
        };
        let flags = SceneOverrides {
            fov: Some(40.0),
            mode: Some(Mode::ObjectAligned),
            shading: true,
            ..SceneOverrides::default()
        };
        flags.apply(&mut scene).unwrap();
        let camera = scene.camera.unwrap();
        assert_eq!((camera.eye, camera.fov_y_deg), ([0.0, -3.0, 0.0], 40.0));
        assert_eq!(scene.mode, Mode::ObjectAligned);
        assert_eq!(scene.step_voxels, 0.5);
        assert!(scene.shading.is_some());
    }

    #[test]
    fn a_camera_flag_without_an_eye_is_refused() {
        let flags = SceneOverrides {
            up: Some([0.0, 1.0, 0.0]),
            ..SceneOverrides::default()
        };
        let err = flags.apply(&mut Scene::default()).unwrap_err();
        assert!(err.to_string().contains("need --eye"), "{err}");
    }
}
