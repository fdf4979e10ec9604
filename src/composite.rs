//! Sort-last compositing of premultiplied RGBA images (issue 38): "over" in visibility order
//! (eq. 6–7 applied to whole images), and the result over a background. Pure CPU; the MPI
//! reduction that calls it lives with the command line.

use image::RgbImage;

/// `back` ← `front` over `back`, pixel by pixel, both premultiplied RGBA (four f32 a pixel):
/// C = C_f + (1 − A_f)·C_b, A = A_f + (1 − A_f)·A_b. Associative, not commutative, so any
/// bracketing of images in front-to-back order gives the same image.
pub fn over(front: &[f32], back: &mut [f32]) {
    for (f, b) in front.chunks_exact(4).zip(back.chunks_exact_mut(4)) {
        let through = 1.0 - f[3];
        for c in 0..4 {
            b[c] = f[c] + through * b[c];
        }
    }
}

/// Floats a pixel of a max/min image as ranks exchange it: the projected value w, whether the
/// ray met the volume (1 or 0), two unused, then the resolved premultiplied RGBA.
pub const EXTREME_FLOATS: usize = 8;

/// A max/min frame's projected values (`read_back_projection`: w in red, met in alpha) and its
/// resolved colours, interleaved a pixel at a time for `extreme`.
pub fn with_values(projected: &[f32], colour: &[f32]) -> Vec<f32> {
    projected
        .chunks_exact(4)
        .zip(colour.chunks_exact(4))
        .flat_map(|(p, c)| [p[0], p[3], 0.0, 0.0, c[0], c[1], c[2], c[3]])
        .collect()
}

/// `acc` ← the pixel of `x` or of `acc` whose ray kept the larger w (max keeps the largest
/// value, min the largest 1 − v), a pixel whose ray met nothing losing to any: each pixel's
/// colour is then the TF of the whole ray's extreme, as one process draws it. Associative and
/// commutative; equal values have equal colours, so a tie may take either.
pub fn extreme(x: &[f32], acc: &mut [f32]) {
    for (x, a) in x
        .chunks_exact(EXTREME_FLOATS)
        .zip(acc.chunks_exact_mut(EXTREME_FLOATS))
    {
        if x[1] >= 0.5 && (a[1] < 0.5 || x[0] > a[0]) {
            a.copy_from_slice(x);
        }
    }
}

/// The resolved colours of an `extreme` image: premultiplied RGBA, four floats a pixel.
pub fn extreme_colours(image: &[f32]) -> Vec<f32> {
    image
        .chunks_exact(EXTREME_FLOATS)
        .flat_map(|p| [p[4], p[5], p[6], p[7]])
        .collect()
}

/// A premultiplied RGBA image (`width`·`height` pixels, rows top first) over `background`,
/// each pixel as `over_background` makes it.
pub fn onto_background(rgba: &[f32], [width, height]: [u32; 2], background: [f64; 3]) -> RgbImage {
    let mut out = RgbImage::new(width, height);
    for (pixel, p) in out.pixels_mut().zip(rgba.chunks_exact(4)) {
        pixel.0 = over_background([p[0], p[1], p[2], p[3]], background);
    }
    out
}

/// One premultiplied RGBA pixel over `background`: rgb = C + (1 − A)·bg, rounded to 8 bits.
/// What every image volslice writes is made with, in one process (`PendingImage::image`) or
/// composited from several.
pub fn over_background(p: [f32; 4], background: [f64; 3]) -> [u8; 3] {
    let a = p[3].clamp(0.0, 1.0) as f64;
    std::array::from_fn(|c| {
        let v = p[c] as f64 + (1.0 - a) * background[c];
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn over_is_associative_and_not_commutative() {
        let a = [0.5, 0.1, 0.0, 0.6];
        let b = [0.0, 0.3, 0.2, 0.5];
        let c = [0.1, 0.1, 0.4, 0.9];
        // (a over b) over c
        let mut ab = b;
        over(&a, &mut ab);
        let mut left = c;
        over(&ab, &mut left);
        // a over (b over c)
        let mut bc = c;
        over(&b, &mut bc);
        let mut right = bc;
        over(&a, &mut right);
        for i in 0..4 {
            assert!((left[i] - right[i]).abs() < 1e-6, "{left:?} {right:?}");
        }
        let mut ba = a;
        over(&b, &mut ba);
        assert!((ab[0] - ba[0]).abs() > 0.1, "{ab:?} {ba:?}");
    }

    #[test]
    fn the_extreme_keeps_the_larger_value_and_ignores_rays_that_met_nothing() {
        let pixel = |w: f32, met: f32, red: f32| [w, met, 0.0, 0.0, red, 0.0, 0.0, 1.0];
        let mut acc: Vec<f32> = [pixel(0.4, 1.0, 0.4), pixel(0.0, 0.0, 0.0)].concat();
        let x: Vec<f32> = [pixel(0.7, 1.0, 0.7), pixel(0.9, 0.0, 0.9)].concat();
        extreme(&x, &mut acc);
        assert_eq!(
            extreme_colours(&acc),
            vec![0.7, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        );
        let lower: Vec<f32> = [pixel(0.1, 1.0, 0.1), pixel(0.2, 1.0, 0.2)].concat();
        extreme(&lower, &mut acc);
        assert_eq!(
            extreme_colours(&acc),
            vec![0.7, 0.0, 0.0, 1.0, 0.2, 0.0, 0.0, 1.0]
        );
    }

    #[test]
    fn a_transparent_image_leaves_the_background() {
        let image = onto_background(&[0.0; 8], [2, 1], [0.2, 0.4, 1.0]);
        assert_eq!(image.get_pixel(1, 0).0, [51, 102, 255]);
        let opaque = onto_background(&[1.0, 0.0, 0.0, 1.0], [1, 1], [0.2, 0.4, 1.0]);
        assert_eq!(opaque.get_pixel(0, 0).0, [255, 0, 0]);
    }
}
