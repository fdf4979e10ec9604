// The slice pipelines' descriptor bindings (set 0), one name each. src/vk/bindings.rs holds the
// same numbers for the Rust side, and a test there reads this file to keep the two equal.
#ifndef BINDINGS_GLSL
#define BINDINGS_GLSL
// The block's scalar image (3D image or 2D-array stack), or a slab's first tile image.
#define BINDING_VOLUME 0
// The transfer function's LUT (colour and optical depth).
#define BINDING_LUT 1
// Shaded: the gradient image; 2^{2N} tiles: the slab's second tile image.
#define BINDING_SECOND 2
// Shaded: the lighting uniform buffer.
#define BINDING_LIGHTING 3
// Layout B (channels in images of their own): channels 1, 2 and 3 (channel 0 is VOLUME).
#define BINDING_CHANNEL1 4
#define BINDING_CHANNEL2 5
#define BINDING_CHANNEL3 6
// The single pass (--drawing single-pass): the frame's rays and page-table grid (uniform), the
// page table (a box per cell), the boxes and the resident blocks' slots (storage buffers).
#define BINDING_FRAME 7
#define BINDING_PAGES 8
#define BINDING_BOXES 9
#define BINDING_BLOCKS 10
#endif
