//! How the renderer draws, beyond the scene, as types: the drawing, the units the volume is held
//! in, the compositing order with its early termination, validated once with an error for every
//! impossible combination (nothing is coerced). Pure CPU; clap's value enums map onto it.

use crate::blocking;
use crate::gradient::Shading;
use crate::scene::{Blend, Mode, TfClassification};

/// The default block side exponent: 32-voxel blocks, as in the paper's Table 1.
pub const DEFAULT_BLOCK_LOG2: u32 = 5;
/// The default cap of the vertex buffer (unless one block alone needs more): a volume of many
/// blocks draws its frame in several passes instead of holding geometry for all at once.
pub const MAX_GEOMETRY: u64 = 8 << 20;

/// How a block's slices reach the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Drawing {
    /// One blended polygon per slice and block (the paper's way).
    Slices,
    /// Each block's slices composited in the fragment shader: the same planes, one fragment
    /// per pixel and block; front to back a ray stops inside a block once it is opaque.
    Marched,
    /// One fragment per pixel marches every block it crosses, front to back, through an atlas
    /// of the resident blocks and a page table over the grid: the marched drawing's samples,
    /// with no fixed cost per block box and no mark pass (image-aligned mode, 3D blocks).
    SinglePass,
}

impl Drawing {
    pub fn label(self) -> &'static str {
        match self {
            Drawing::Slices => "slices",
            Drawing::Marched => "marched",
            Drawing::SinglePass => "single-pass",
        }
    }
}

/// Where marched blocks take their samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Sampling {
    /// Every block at every plane of the frame: the scene's step whatever a block's level.
    #[default]
    Uniform,
    /// Each block at a step matched to its own voxels (cf. Ljung 2006): a block at a level of
    /// voxel step 2^L takes the global planes that are multiples of 2^L (and the first plane a
    /// ray meets in it), each sample's opacity corrected for the planes it stands for (eq. 4),
    /// so a smaller budget draws faster. Neighbours share plane positions: no seams.
    PerBlock,
}

impl Sampling {
    /// The default for `drawing`: marched and single-pass blocks at their own step; slices at
    /// every plane.
    pub fn default_for(drawing: Drawing) -> Sampling {
        match drawing {
            Drawing::Marched | Drawing::SinglePass => DEFAULT_MARCHED_SAMPLING,
            Drawing::Slices => Sampling::Uniform,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Sampling::Uniform => "uniform",
            Sampling::PerBlock => "per-block",
        }
    }
}

/// How the channels of a volume drawn together are stored per block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ChannelLayout {
    /// Layout A: one block image whose texel holds every channel as a component (two
    /// channels in RG, three or four in RGBA: a three-channel block pays for four).
    #[default]
    Packed,
    /// Layout B: one single-component block image per shown channel; a hidden channel holds
    /// no bytes at all, and three channels pay for three.
    Separate,
}

impl ChannelLayout {
    pub fn label(self) -> &'static str {
        match self {
            ChannelLayout::Packed => "packed",
            ChannelLayout::Separate => "separate",
        }
    }
}

/// The sampling `render`, `view` and `demo` give marched drawing unless told otherwise.
pub const DEFAULT_MARCHED_SAMPLING: Sampling = Sampling::PerBlock;

/// What the volume is held in on the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Units {
    /// One block holding the whole volume at full resolution.
    Whole,
    /// Adaptive 2^{3N} blocks of side 2^`log2` (§4). With `decimate`, blocks are lowered in
    /// resolution to fit the budget (and losslessly where it costs nothing); without, every
    /// resident block stays at full resolution and only empty space is skipped.
    Blocks3n { log2: u32, decimate: bool },
    /// The paper's 2^{2N} option for object-aligned mode: every 2D slice of every stack cut
    /// into tiles of side 2^`log2` with levels of their own.
    Tiles2n { log2: u32, decimate: bool },
}

impl Units {
    pub fn blocks(log2: u32) -> Units {
        Units::Blocks3n {
            log2,
            decimate: true,
        }
    }

    /// The block (or tile) side exponent; `None` for the whole volume.
    pub fn log2(self) -> Option<u32> {
        match self {
            Units::Whole => None,
            Units::Blocks3n { log2, .. } | Units::Tiles2n { log2, .. } => Some(log2),
        }
    }

    pub fn decimate(self) -> bool {
        match self {
            Units::Whole => false,
            Units::Blocks3n { decimate, .. } | Units::Tiles2n { decimate, .. } => decimate,
        }
    }

    /// The same kind of units with blocks of side 2^`log2`.
    pub fn with_log2(self, log2: u32) -> Units {
        match self {
            Units::Whole => Units::Whole,
            Units::Blocks3n { decimate, .. } => Units::Blocks3n { log2, decimate },
            Units::Tiles2n { decimate, .. } => Units::Tiles2n { log2, decimate },
        }
    }
}

/// The order slices are blended in. Colour is premultiplied in both.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Order {
    /// Far to near, "over": C' = C_src + (1 − α_src)·C_dst (eq. 7).
    #[default]
    BackToFront,
    /// Near to far, "under": C' = (1 − α_dst)·C_src + C_dst.
    FrontToBack,
}

/// Front to back, stop a pixel once its accumulated opacity reaches `threshold`: a depth mask
/// is marked where it did, so later slices there fail the early depth test. With
/// `cull_blocks`, blocks are drawn in waves and a block whose visible box lies wholly behind
/// opaque pixels (or off the image) is skipped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EarlyTermination {
    pub threshold: f32,
    pub cull_blocks: bool,
}

/// The accumulated opacity past which what is left of a ray can no longer change its 8-bit
/// output (the default stop of `render` and `view`). Behind a pixel of opacity α the rest of the
/// ray, and the background after it, add at most (1 − α)·`brightest`, the brightest colour a
/// sample or the background can add in any component; the output moves by less than half a
/// unit of 8 bits while that is under 0.5/255. `brightest` below 1 counts as 1: the background
/// and an unlit TF's colours reach 1.
pub fn exact_stop_opacity(brightest: f64) -> f32 {
    (1.0 - 0.5 / (255.0 * brightest.max(1.0))) as f32
}

/// How the frame is composited.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Compositing {
    #[default]
    BackToFront,
    FrontToBack {
        early: Option<EarlyTermination>,
    },
}

impl Compositing {
    /// Front to back with early termination exact to 8 bits (`exact_stop_opacity`), for
    /// samples no brighter than `brightest`, and block culling if asked.
    pub fn exact(brightest: f64, cull_blocks: bool) -> Compositing {
        Compositing::early(exact_stop_opacity(brightest), cull_blocks)
    }

    /// Front to back with early termination at `threshold` (and block culling if asked).
    pub fn early(threshold: f32, cull_blocks: bool) -> Compositing {
        Compositing::FrontToBack {
            early: Some(EarlyTermination {
                threshold,
                cull_blocks,
            }),
        }
    }

    /// The default compositing for these units and blend: front to back, stopped exactly at
    /// 8 bits for `shading`'s brightest colour (a headlight's terms where there is none), with
    /// whole blocks culled behind opaque pixels; 2^{2N} tiles have no block culling; max and
    /// min have no opacity to stop at, so they go back to front.
    pub fn default_for(units: Units, blend: Blend, shading: Option<&Shading>) -> Compositing {
        if blend.projects() {
            return Compositing::BackToFront;
        }
        let tiles = matches!(units, Units::Tiles2n { .. });
        Compositing::exact(shading.copied().unwrap_or_default().brightest(), !tiles)
    }

    pub fn order(self) -> Order {
        match self {
            Compositing::BackToFront => Order::BackToFront,
            Compositing::FrontToBack { .. } => Order::FrontToBack,
        }
    }

    pub fn early_termination(self) -> Option<EarlyTermination> {
        match self {
            Compositing::FrontToBack { early } => early,
            Compositing::BackToFront => None,
        }
    }
}

/// Everything about how the renderer draws that is not in the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderConfig {
    pub mode: Mode,
    pub classification: TfClassification,
    /// Composite, or maximum (minimum) intensity projection: the scene's `blend`.
    pub blend: Blend,
    pub drawing: Drawing,
    pub units: Units,
    pub compositing: Compositing,
    /// Marched drawing: every plane, or each block at its own resolution.
    pub sampling: Sampling,
    /// Marched drawing, post-classified: rays leap over the cells of a block that the TF makes
    /// transparent (`classify::leap_mask`). Off by default: on lavapipe the per-sample cell test
    /// costs more than the samples it skips once the 16³ parts have taken the empty space.
    pub leaping: bool,
    /// The vertex buffer's most bytes (unless one block alone needs more); a frame whose
    /// geometry needs more is drawn in several passes.
    pub max_geometry_bytes: u64,
    /// Progressive residency (for streamed stores): the renderer starts with every block at its
    /// coarsest level and `SliceRenderer::refine` raises them towards the plan, most visible
    /// first, so that a first image comes before the plan's voxels are read.
    pub progressive: bool,
    /// Several channels drawn together: packed in one image a block, or one image a channel.
    pub channel_layout: ChannelLayout,
    /// Sort-last rendering (`--distributed`): only the blocks of this region of the grid are
    /// resident and drawn; the others are treated as empty, so that each of several processes
    /// draws the samples its region owns and no other.
    pub region: Option<blocking::split::BlockRegion>,
}

impl RenderConfig {
    /// What `volslice render` draws a scene with when no drawing or compositing flag is given:
    /// the scene's mode, classification and blend; `drawing`, else the default for `units`;
    /// the default compositing and sampling; progressive residency for a streamed source.
    pub fn for_scene(
        scene: &crate::scene::Scene,
        units: Units,
        drawing: Option<Drawing>,
        streamed: bool,
    ) -> RenderConfig {
        let drawing = drawing.unwrap_or(RenderConfig::default_drawing(units));
        RenderConfig {
            mode: scene.mode,
            classification: scene.classification,
            blend: scene.blend,
            units,
            drawing,
            compositing: Compositing::default_for(units, scene.blend, scene.shading.as_ref()),
            sampling: Sampling::default_for(drawing),
            progressive: streamed,
            ..RenderConfig::default()
        }
    }
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            mode: Mode::ImageAligned,
            classification: TfClassification::Post,
            blend: Blend::Composite,
            drawing: Drawing::Marched,
            units: Units::blocks(DEFAULT_BLOCK_LOG2),
            compositing: Compositing::BackToFront,
            sampling: Sampling::Uniform,
            leaping: false,
            max_geometry_bytes: MAX_GEOMETRY,
            progressive: false,
            channel_layout: ChannelLayout::default(),
            region: None,
        }
    }
}

impl RenderConfig {
    /// The default drawing for `units`: marched wherever it exists (not over 2^{2N} tiles).
    pub fn default_drawing(units: Units) -> Drawing {
        match units {
            Units::Tiles2n { .. } => Drawing::Slices,
            _ => Drawing::Marched,
        }
    }

    /// Checks that the renderer can draw this, for a scene shaded or not; the error names the
    /// combination and what would work.
    pub fn validate(&self, shaded: bool) -> Result<(), InvalidConfig> {
        let bad = |text: &str| Err(InvalidConfig(text.to_string()));
        if let Some(n) = self.units.log2() {
            if !(blocking::MIN_LOG2..=blocking::MAX_LOG2).contains(&n) {
                return Err(InvalidConfig(format!(
                    "block size {} is not 2^{}..2^{}",
                    1u64 << n.min(63),
                    blocking::MIN_LOG2,
                    blocking::MAX_LOG2
                )));
            }
        }
        if let Some(early) = self.compositing.early_termination() {
            let t = early.threshold;
            if !(t > 0.0 && t <= 1.0) {
                return Err(InvalidConfig(format!(
                    "early termination at {t}: a threshold in (0, 1]"
                )));
            }
        }
        if self.sampling == Sampling::PerBlock && self.drawing == Drawing::Slices {
            return bad("per-block sampling (--sampling per-block) is built for marched drawing (--drawing marched or single-pass, 3D blocks); slices sample every plane");
        }
        if self.drawing == Drawing::SinglePass {
            self.validate_single_pass()?;
        }
        if self.leaping && (self.drawing != Drawing::Marched || self.preintegrated()) {
            return bad("leaping (--leaping) is built for post-classified marched drawing (--drawing marched, --classification post): a pre-integrated segment between two clear cells can cross a visible value");
        }
        if self.blend.projects() {
            self.validate_projection(shaded)?;
        }
        if self.max_geometry_bytes == 0 {
            return bad("the geometry cap must be above 0 bytes");
        }
        if self.region.is_some() && !matches!(self.units, Units::Blocks3n { .. }) {
            return bad("--distributed divides the volume by 3D blocks (--blocking 3n, a --block-size above 0)");
        }
        if let Units::Tiles2n { .. } = self.units {
            if self.mode == Mode::ImageAligned {
                return bad("2^{2N} tiles (--blocking 2n) are the paper's option for object-aligned mode: use --mode object");
            }
            if shaded {
                return bad("2^{2N} tiles (--blocking 2n) draw unshaded; shading needs 3D blocks (--blocking 3n)");
            }
            if self.preintegrated() {
                return bad("2^{2N} tiles (--blocking 2n) take post-classification; pre-integrated classification needs 3D blocks (--blocking 3n)");
            }
            if self.drawing == Drawing::Marched {
                return bad("marched drawing needs 3D blocks (--blocking 3n): 2^{2N} tiles are drawn as slices (--drawing slices)");
            }
            if self
                .compositing
                .early_termination()
                .is_some_and(|e| e.cull_blocks)
            {
                return bad("block culling needs 3D blocks: 2^{2N} tiles take early termination without it (--no-occlusion-culling)");
            }
        }
        Ok(())
    }

    /// The single pass marches 3D images: image-aligned planes through 3D blocks, without the
    /// leap cells of the marched records.
    fn validate_single_pass(&self) -> Result<(), InvalidConfig> {
        let bad = |text: &str| Err(InvalidConfig(text.to_string()));
        if self.mode == Mode::ObjectAligned {
            return bad("the single pass (--drawing single-pass) marches 3D images in image-aligned mode (--mode image); object-aligned stacks are drawn as slices or marched blocks (--drawing marched)");
        }
        if self.tiles() {
            return bad("the single pass (--drawing single-pass) needs 3D blocks (--blocking 3n)");
        }
        if self.leaping {
            return bad("leaping (--leaping) is built for marched records (--drawing marched); the single pass skips empty space by its page table's 16³ cells");
        }
        Ok(())
    }

    /// Max and min take one value per ray: nothing is composited, so there is no opacity to
    /// stop at, cull by, leap over or pre-integrate, and no colour to light.
    fn validate_projection(&self, shaded: bool) -> Result<(), InvalidConfig> {
        let name = self.blend.label();
        let refuse = |what: &str| {
            Err(InvalidConfig(format!(
                "\"blend\": \"{name}\" takes one value per ray: {what}"
            )))
        };
        if self.compositing.early_termination().is_some() {
            return refuse("early termination and block culling do not apply (--back-to-front)");
        }
        if self.preintegrated() {
            return refuse("pre-integration does not apply (--classification post)");
        }
        if self.leaping {
            return refuse("leaping does not apply (drop --leaping)");
        }
        if shaded {
            return refuse("shading does not apply (turn shading off)");
        }
        if self.tiles() {
            return refuse("2^{2N} tiles are not built for it (--blocking 3n)");
        }
        Ok(())
    }

    pub fn preintegrated(&self) -> bool {
        self.classification == TfClassification::PreIntegrated
    }

    /// Whether blocks are marched along the pixel's ray (marched records, or the single pass).
    pub fn marched(&self) -> bool {
        matches!(self.drawing, Drawing::Marched | Drawing::SinglePass)
    }

    pub fn single_pass(&self) -> bool {
        self.drawing == Drawing::SinglePass
    }

    pub fn tiles(&self) -> bool {
        matches!(self.units, Units::Tiles2n { .. })
    }

    pub fn early_termination(&self) -> Option<f32> {
        self.compositing.early_termination().map(|e| e.threshold)
    }

    pub fn cull_blocks(&self) -> bool {
        self.compositing
            .early_termination()
            .is_some_and(|e| e.cull_blocks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exact_stop_leaves_less_than_half_a_unit_of_8_bits() {
        for brightest in [0.25, 1.0, 1.2, 3.0] {
            let stop = exact_stop_opacity(brightest) as f64;
            let left = (1.0 - stop) * brightest.max(1.0) * 255.0;
            assert!((left - 0.5).abs() < 1e-4, "{brightest}: {left} units left");
        }
        assert!(exact_stop_opacity(1.0) > 0.998 && exact_stop_opacity(1.0) < 0.9981);
        assert!(exact_stop_opacity(1.2) > exact_stop_opacity(1.0));
    }

    fn tiles() -> RenderConfig {
        RenderConfig {
            mode: Mode::ObjectAligned,
            drawing: Drawing::Slices,
            units: Units::Tiles2n {
                log2: 4,
                decimate: true,
            },
            ..RenderConfig::default()
        }
    }

    #[test]
    fn the_default_and_tiles_are_valid() {
        RenderConfig::default().validate(true).unwrap();
        tiles().validate(false).unwrap();
        RenderConfig {
            compositing: Compositing::early(0.95, false),
            ..tiles()
        }
        .validate(false)
        .unwrap();
    }

    #[test]
    fn impossible_combinations_are_refused_by_name() {
        let cases = [
            (
                RenderConfig {
                    mode: Mode::ImageAligned,
                    ..tiles()
                },
                false,
                "object-aligned",
            ),
            (tiles(), true, "unshaded"),
            (
                RenderConfig {
                    drawing: Drawing::Marched,
                    ..tiles()
                },
                false,
                "marched",
            ),
            (
                RenderConfig {
                    compositing: Compositing::early(0.99, true),
                    ..tiles()
                },
                false,
                "culling",
            ),
            (
                RenderConfig {
                    classification: TfClassification::PreIntegrated,
                    ..tiles()
                },
                false,
                "post-classification",
            ),
            (
                RenderConfig {
                    compositing: Compositing::early(1.5, true),
                    ..RenderConfig::default()
                },
                false,
                "threshold",
            ),
            (
                RenderConfig {
                    compositing: Compositing::early(f32::NAN, true),
                    ..RenderConfig::default()
                },
                false,
                "threshold",
            ),
            (
                RenderConfig {
                    units: Units::blocks(9),
                    ..RenderConfig::default()
                },
                false,
                "block size 512",
            ),
        ];
        for (config, shaded, words) in cases {
            let err = config.validate(shaded).unwrap_err().to_string();
            assert!(err.contains(words), "{config:?}: {err}");
        }
    }

    #[test]
    fn sampling_and_leaping_outside_marched_post_drawing_are_refused() {
        let slices = RenderConfig {
            drawing: Drawing::Slices,
            ..RenderConfig::default()
        };
        let cases = [
            (
                RenderConfig {
                    sampling: Sampling::PerBlock,
                    ..slices
                },
                "per-block sampling",
            ),
            (
                RenderConfig {
                    leaping: true,
                    ..slices
                },
                "leaping",
            ),
            (
                RenderConfig {
                    classification: TfClassification::PreIntegrated,
                    leaping: true,
                    ..RenderConfig::default()
                },
                "leaping",
            ),
        ];
        for (config, words) in cases {
            let err = config.validate(false).unwrap_err().to_string();
            assert!(err.contains(words), "{config:?}: {err}");
        }
        RenderConfig {
            sampling: Sampling::PerBlock,
            leaping: true,
            ..RenderConfig::default()
        }
        .validate(true)
        .unwrap();
    }

    #[test]
    fn projections_refuse_what_needs_opacity() {
        let max = RenderConfig {
            blend: Blend::Max,
            ..RenderConfig::default()
        };
        max.validate(false).unwrap();
        RenderConfig {
            blend: Blend::Min,
            sampling: Sampling::PerBlock,
            mode: Mode::ObjectAligned,
            ..RenderConfig::default()
        }
        .validate(false)
        .unwrap();
        let cases = [
            (
                RenderConfig {
                    compositing: Compositing::early(0.99, true),
                    ..max
                },
                false,
                "early termination",
            ),
            (
                RenderConfig {
                    classification: TfClassification::PreIntegrated,
                    ..max
                },
                false,
                "pre-integration",
            ),
            (
                RenderConfig {
                    leaping: true,
                    ..max
                },
                false,
                "leaping",
            ),
            (max, true, "shading"),
            (
                RenderConfig {
                    blend: Blend::Max,
                    ..tiles()
                },
                false,
                "tiles",
            ),
        ];
        for (config, shaded, words) in cases {
            let err = config.validate(shaded).unwrap_err().to_string();
            assert!(err.contains(words), "{config:?}: {err}");
        }
    }

    #[test]
    fn accessors_follow_the_enums() {
        let c = RenderConfig {
            compositing: Compositing::early(0.9, true),
            ..RenderConfig::default()
        };
        assert_eq!(c.early_termination(), Some(0.9));
        assert!(c.cull_blocks());
        assert_eq!(c.compositing.order(), Order::FrontToBack);
        assert_eq!(Compositing::BackToFront.order(), Order::BackToFront);
        assert_eq!(Units::Whole.log2(), None);
        assert!(!Units::Whole.decimate());
        assert_eq!(Units::blocks(5).with_log2(6).log2(), Some(6));
        assert_eq!(
            RenderConfig::default_drawing(tiles().units),
            Drawing::Slices
        );
    }
}

/// A combination of settings that cannot be drawn, and what would work instead.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InvalidConfig(pub String);
