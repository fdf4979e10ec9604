//! The slice pipelines' descriptor bindings (set 0), the Rust side of
//! `shaders-glsl/include/bindings.glsl`; a test reads that file to keep the two equal.

/// The block's scalar image (3D image or 2D-array stack), or a slab's first tile image.
pub const VOLUME: u32 = 0;
/// The transfer function's LUT.
pub const LUT: u32 = 1;
/// Shaded: the gradient image; 2^{2N} tiles: the slab's second tile image.
pub const SECOND: u32 = 2;
/// Shaded: the lighting uniform buffer.
pub const LIGHTING: u32 = 3;
/// Layout B (channels in images of their own): channels 1, 2 and 3 (channel 0 is `VOLUME`).
pub const CHANNELS: [u32; 3] = [4, 5, 6];
/// The single pass: the frame's rays and page-table grid (a uniform buffer at a dynamic offset).
pub const FRAME: u32 = 7;
/// The single pass: the page table, the boxes and the resident blocks' slots (storage buffers).
pub const PAGES: u32 = 8;
pub const BOXES: u32 = 9;
pub const BLOCKS: u32 = 10;

#[cfg(test)]
mod tests {
    #[test]
    fn the_glsl_header_names_the_same_numbers() {
        let header = include_str!("../../shaders-glsl/include/bindings.glsl");
        let defined = |name: &str| -> u32 {
            header
                .lines()
                .find_map(|l| l.strip_prefix(&format!("#define BINDING_{name} ")))
                .unwrap_or_else(|| panic!("bindings.glsl defines no BINDING_{name}"))
                .trim()
                .parse()
                .unwrap()
        };
        assert_eq!(defined("VOLUME"), super::VOLUME);
        assert_eq!(defined("LUT"), super::LUT);
        assert_eq!(defined("SECOND"), super::SECOND);
        assert_eq!(defined("LIGHTING"), super::LIGHTING);
        assert_eq!(
            ["CHANNEL1", "CHANNEL2", "CHANNEL3"].map(defined),
            super::CHANNELS
        );
        assert_eq!(
            ["FRAME", "PAGES", "BOXES", "BLOCKS"].map(defined),
            [super::FRAME, super::PAGES, super::BOXES, super::BLOCKS]
        );
    }
}
