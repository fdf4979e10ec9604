//! Animations out: the frames of an orbit (or of any sequence of views) as numbered PNGs in a
//! folder, one animated GIF, or one APNG. A GIF or APNG is encoded frame by frame into a file
//! beside its target and renamed over it when whole (`output::PartialFile`), so a failed or
//! interrupted run leaves no partial animation. Pure CPU.

use crate::output::{self, OutputError, PartialFile};
use image::RgbImage;
use std::path::{Path, PathBuf};

/// Where an animation goes, from the output's name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AnimationTarget {
    /// `frame-0000.png`, `frame-0001.png`, … in this folder (made if absent).
    Folder(PathBuf),
    /// One animated GIF (256 colours a frame, looping).
    Gif(PathBuf),
    /// One animated PNG (lossless, looping).
    Apng(PathBuf),
}

impl AnimationTarget {
    /// `*.gif`: a GIF; `*.png` with `animate`: an APNG; any other name: a folder of frames.
    pub fn from_output(path: &Path, animate: bool) -> Result<Self, OutputError> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let fail = |reason: &str| OutputError {
            path: path.display().to_string(),
            reason: reason.into(),
        };
        let target = match extension.as_deref() {
            _ if output::is_stdout(path) => {
                return Err(fail("an animation is written to a file or a folder"))
            }
            Some("gif") => AnimationTarget::Gif(path.into()),
            Some("png") if animate => AnimationTarget::Apng(path.into()),
            Some("png") => {
                return Err(fail(
                    "several frames to one .png need --animate (an APNG); name a folder for \
                     numbered PNGs, or a .gif",
                ))
            }
            _ => AnimationTarget::Folder(path.into()),
        };
        target.check()?;
        Ok(target)
    }

    /// Checks before any work that the target can be written.
    fn check(&self) -> Result<(), OutputError> {
        match self {
            AnimationTarget::Gif(p) | AnimationTarget::Apng(p) => output::check_target(p),
            AnimationTarget::Folder(folder) if folder.is_dir() => Ok(()),
            AnimationTarget::Folder(folder) => {
                // Made when the frames come, in a folder that must exist now.
                output::check_target(&folder.join("frame-0000.png")).or_else(|_| {
                    output::check_target(folder).map_err(|e| OutputError {
                        reason: format!("a folder of frames: {}", e.reason),
                        ..e
                    })
                })
            }
        }
    }

    /// What the note after writing says.
    pub fn describe(&self, frames: u32) -> String {
        match self {
            AnimationTarget::Folder(f) => format!(
                "{}/frame-0000.png … frame-{:04}.png",
                f.display(),
                frames.saturating_sub(1)
            ),
            AnimationTarget::Gif(p) | AnimationTarget::Apng(p) => p.display().to_string(),
        }
    }

    /// The PNG frame `k` of a folder goes to.
    pub fn frame_path(folder: &Path, k: u32) -> PathBuf {
        folder.join(format!("frame-{k:04}.png"))
    }
}

/// Writes `frames` frames from `frame(k)` (k = 0, 1, …; every frame the same size) to `target`
/// at `fps` frames a second (GIF and APNG; a GIF's delay is in hundredths of a second).
pub fn write<E: From<OutputError>>(
    target: &AnimationTarget,
    frames: u32,
    fps: f64,
    mut frame: impl FnMut(u32) -> Result<RgbImage, E>,
) -> Result<(), E> {
    let fail = |path: &Path, e: &dyn std::fmt::Display| OutputError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    match target {
        AnimationTarget::Folder(folder) => {
            std::fs::create_dir_all(folder).map_err(|e| fail(folder, &e))?;
            for k in 0..frames {
                output::write_png(&frame(k)?, &AnimationTarget::frame_path(folder, k))?;
            }
        }
        AnimationTarget::Gif(path) => {
            use image::codecs::gif::{GifEncoder, Repeat};
            let mut file = PartialFile::create(path)?;
            {
                let mut gif = GifEncoder::new_with_speed(file.writer(), 10);
                gif.set_repeat(Repeat::Infinite)
                    .map_err(|e| fail(path, &e))?;
                let delay = image::Delay::from_numer_denom_ms(1000, fps.round().max(1.0) as u32);
                for k in 0..frames {
                    let rgba = image::DynamicImage::ImageRgb8(frame(k)?).into_rgba8();
                    let frame = image::Frame::from_parts(rgba, 0, 0, delay);
                    gif.encode_frame(frame).map_err(|e| fail(path, &e))?;
                }
            }
            file.commit()?;
        }
        AnimationTarget::Apng(path) => {
            let first = frame(0)?;
            let mut file = PartialFile::create(path)?;
            {
                let mut encoder = png::Encoder::new(file.writer(), first.width(), first.height());
                encoder.set_color(png::ColorType::Rgb);
                encoder.set_depth(png::BitDepth::Eight);
                encoder
                    .set_animated(frames, 0)
                    .map_err(|e| fail(path, &e))?;
                let per_second = fps.round().clamp(1.0, u16::MAX as f64) as u16;
                encoder
                    .set_frame_delay(1, per_second)
                    .map_err(|e| fail(path, &e))?;
                let mut writer = encoder.write_header().map_err(|e| fail(path, &e))?;
                writer
                    .write_image_data(first.as_raw())
                    .map_err(|e| fail(path, &e))?;
                for k in 1..frames {
                    let image = frame(k)?;
                    if image.dimensions() != first.dimensions() {
                        return Err(fail(path, &"the frames differ in size").into());
                    }
                    writer
                        .write_image_data(image.as_raw())
                        .map_err(|e| fail(path, &e))?;
                }
                writer.finish().map_err(|e| fail(path, &e))?;
            }
            file.commit()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(k: u32) -> Result<RgbImage, OutputError> {
        Ok(RgbImage::from_fn(8, 6, |x, y| {
            image::Rgb([(x * 30) as u8, (y * 40) as u8, (k * 60) as u8])
        }))
    }

    #[test]
    fn each_target_decodes_to_its_frames() {
        use image::AnimationDecoder;
        let dir = tempfile::tempdir().unwrap();
        let apng = AnimationTarget::from_output(&dir.path().join("a.png"), true).unwrap();
        write(&apng, 3, 12.0, frame).unwrap();
        let file = std::io::BufReader::new(std::fs::File::open(dir.path().join("a.png")).unwrap());
        let decoded: Vec<_> = image::codecs::png::PngDecoder::new(file)
            .unwrap()
            .apng()
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap();
        assert_eq!(decoded.len(), 3);
        for (k, f) in decoded.iter().enumerate() {
            let rgb = image::DynamicImage::ImageRgba8(f.buffer().clone()).into_rgb8();
            assert_eq!(rgb, frame(k as u32).unwrap(), "APNG frame {k} is lossless");
        }
        let gif = AnimationTarget::from_output(&dir.path().join("a.gif"), false).unwrap();
        write(&gif, 4, 25.0, frame).unwrap();
        let file = std::io::BufReader::new(std::fs::File::open(dir.path().join("a.gif")).unwrap());
        let decoded = image::codecs::gif::GifDecoder::new(file)
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap();
        assert_eq!(decoded.len(), 4);
        assert_eq!(decoded[1].delay().numer_denom_ms(), (40, 1));
        let folder = AnimationTarget::from_output(&dir.path().join("frames"), false).unwrap();
        write(&folder, 2, 1.0, frame).unwrap();
        let second = image::open(dir.path().join("frames/frame-0001.png")).unwrap();
        assert_eq!(second.into_rgb8(), frame(1).unwrap());
        // Nothing partial is left beside the files.
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.contains("partial")), "{names:?}");
    }

    #[test]
    fn a_failed_frame_leaves_no_animation() {
        let dir = tempfile::tempdir().unwrap();
        let gif = AnimationTarget::from_output(&dir.path().join("a.gif"), false).unwrap();
        let failing = |k: u32| match k {
            2 => Err(OutputError {
                path: "frame".into(),
                reason: "the device was lost".into(),
            }),
            k => frame(k),
        };
        assert!(write(&gif, 4, 10.0, failing).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let e = AnimationTarget::from_output(&dir.path().join("a.png"), false).unwrap_err();
        assert!(e.to_string().contains("--animate"), "{e}");
        let e =
            AnimationTarget::from_output(&dir.path().join("no/such/frames"), false).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
    }
}
