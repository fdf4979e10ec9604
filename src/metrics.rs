//! Image comparisons for tests and benchmarks: PSNR, mean brightness, coverage. Pure CPU.

use image::RgbImage;

/// Peak signal-to-noise ratio over the RGB channels in dB (peak 255); infinite when equal.
pub fn psnr(a: &RgbImage, b: &RgbImage) -> f64 {
    assert_eq!(
        a.dimensions(),
        b.dimensions(),
        "PSNR of images of different sizes"
    );
    let sum: f64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum();
    let mse = sum / a.as_raw().len() as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    }
}

/// The largest difference of any channel of any pixel.
pub fn max_abs_diff(a: &RgbImage, b: &RgbImage) -> u8 {
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(&x, &y)| x.abs_diff(y))
        .max()
        .unwrap_or(0)
}

/// Mean of all channels, 0..255.
pub fn mean_brightness(img: &RgbImage) -> f64 {
    img.as_raw().iter().map(|&x| x as f64).sum::<f64>() / img.as_raw().len().max(1) as f64
}

/// The fraction of pixels that differ from `background` by more than 2/255 in some channel.
pub fn coverage(img: &RgbImage, background: [u8; 3]) -> f64 {
    let differing = img
        .pixels()
        .filter(|p| p.0.iter().zip(background).any(|(&c, b)| c.abs_diff(b) > 2))
        .count();
    differing as f64 / (img.width() * img.height()).max(1) as f64
}
