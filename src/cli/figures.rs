//! The paper's figures as commands: Figure 4 (object-aligned slices without and with
//! intermediate slices), Figure 6 (the block plan over a slice) and Figure 11 (unshaded and
//! shaded side by side).

use super::{triple, write_png, write_report, DeviceArgs, UnitsArgs};
use clap::Args;
use std::path::PathBuf;
use volslice::blocking::Plan;
use volslice::camera::Camera;
use volslice::config::RenderConfig;
use volslice::render::SliceRenderer;
use volslice::scene::{parse_tf, Mode, Scene};
use volslice::slicing::Intermediate;
use volslice::units::format_bytes;
use volslice::volume::{self, LoadOptions, Volume};
use volslice::Error;

#[derive(Args)]
pub struct Figure11Args {
    /// Output PNG (two panels side by side).
    #[arg(short, long, default_value = "figure11.png")]
    output: PathBuf,
    /// The volume.
    #[arg(long, default_value = "synthetic:marschner-lobb:64")]
    volume: String,
    #[arg(long, default_value = "band", help = super::tf_help())]
    tf: String,
    /// Each panel's side in pixels.
    #[arg(long, default_value_t = 360)]
    size: u32,
    /// Slicing mode: image or object.
    #[arg(long, value_enum, default_value_t = Mode::ImageAligned)]
    mode: Mode,
    #[command(flatten)]
    device: DeviceArgs,
    #[command(flatten)]
    units: UnitsArgs,
    /// Write the residency report as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(Args)]
pub struct Figure4Args {
    /// Output PNG (two panels side by side).
    #[arg(short, long, default_value = "figure4.png")]
    output: PathBuf,
    /// The volume.
    #[arg(long, default_value = "synthetic:marschner-lobb:41")]
    volume: String,
    /// Pixels per voxel at the volume's centre.
    #[arg(long, default_value_t = 4.0)]
    magnification: f64,
    /// Each panel's side in pixels.
    #[arg(long, default_value_t = 360)]
    size: u32,
    /// Direction from the volume's centre to the eye.
    #[arg(long, default_value = "0.8,0.3,1.0", value_parser = triple::<f64>)]
    direction: [f64; 3],
    #[command(flatten)]
    device: DeviceArgs,
    /// Write the residency report as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
}

pub fn run_figure4(args: Figure4Args) -> Result<(), Error> {
    super::check_outputs(&[&args.output], &[args.report.as_ref()])?;
    let volume = volume::load(&args.volume, &LoadOptions::default())?;
    let scene = Scene {
        tf: parse_tf("band").map_err(Error::Scene)?,
        image: [args.size, args.size],
        mode: Mode::ObjectAligned,
        ..Scene::default()
    };
    let mut view = scene.view(&volume);
    view.camera = Camera::at_magnification(
        glam::DVec3::from(args.direction),
        glam::DVec3::Y,
        volume.min_spacing(),
        args.magnification,
        args.size,
        args.size,
    );
    let gpu = args.device.open(None)?;
    let config = RenderConfig {
        mode: Mode::ObjectAligned,
        ..RenderConfig::default()
    };
    let mut renderer = SliceRenderer::new(&gpu, &volume, &view, config)?;
    let truth = volslice::reference::render(&volume, &view, 0.1);
    let mut panels = Vec::new();
    for inter in [Intermediate::Fixed(0), Intermediate::Auto] {
        view.inter = inter;
        let stats = renderer.render(&view)?;
        let image = renderer.read_back(view.background)?;
        println!(
            "{}: {} slices per stored slice, PSNR {:.2} dB against the reference",
            if inter == Intermediate::Auto {
                "inter auto"
            } else {
                "inter 0"
            },
            stats.subdivision,
            volslice::metrics::psnr(&image, &truth)
        );
        panels.push(image);
    }
    write_png(&side_by_side(&panels), &args.output)?;
    note!("wrote {}", args.output.display());
    write_report(&gpu, Some(&renderer), None, None, args.report.as_ref())
}

pub fn run_figure11(args: Figure11Args) -> Result<(), Error> {
    super::check_outputs(&[&args.output], &[args.report.as_ref()])?;
    let volume = volume::load(&args.volume, &LoadOptions::default())?;
    let gpu = args.device.open(None)?;
    let mut panels = Vec::new();
    let mut last = None;
    for shaded in [false, true] {
        let scene = Scene {
            tf: parse_tf(&args.tf).map_err(|e| Error::Scene(format!("--tf {e}")))?,
            image: [args.size, args.size],
            step_voxels: 0.5,
            shading: shaded.then(volslice::gradient::Shading::default),
            ..Scene::default()
        };
        let view = scene.view(&volume);
        let config = RenderConfig {
            mode: args.mode,
            units: args.units.units()?,
            ..RenderConfig::default()
        };
        let mut renderer = SliceRenderer::new(&gpu, &volume, &view, config)?;
        renderer.render(&view)?;
        panels.push(renderer.read_back(view.background)?);
        println!(
            "{}: {} of block images",
            if shaded { "shaded" } else { "unshaded" },
            format_bytes(renderer.volume_bytes())
        );
        last = Some(renderer);
    }
    write_png(&side_by_side(&panels), &args.output)?;
    note!("wrote {}", args.output.display());
    write_report(&gpu, last.as_ref(), None, None, args.report.as_ref())
}

/// Figure 6: the middle z-slice of the volume, scaled up, with every block that crosses it
/// outlined in its level's colour (red = coarsest, yellow, green = full; grey = empty).
pub fn block_map(volume: &Volume, plan: &Plan) -> image::RgbImage {
    let [nx, ny, nz] = volume.dims();
    let k = nz / 2;
    let scale = (768 / nx.max(ny)).max(1) as u32;
    let (lo, hi) = volume.value_range();
    let mut img = image::RgbImage::new(nx as u32 * scale, ny as u32 * scale);
    for (x, y, p) in img.enumerate_pixels_mut() {
        let (i, j) = ((x / scale) as usize, ny - 1 - (y / scale) as usize);
        let v = ((volume.data().get(volume.index(i, j, k)) as f64 - lo)
            / (hi - lo).max(f64::MIN_POSITIVE)
            * 200.0) as u8;
        *p = image::Rgb([v, v, v]);
    }
    let grid = &plan.grid;
    let top = grid.log2().max(1) as f64;
    let colour = |level: Option<u32>| match level {
        None => image::Rgb([90, 90, 90]),
        Some(l) => {
            let t = l as f64 / top;
            let (r, g) = if t < 0.5 {
                (255.0, 510.0 * t)
            } else {
                (510.0 * (1.0 - t), 255.0)
            };
            image::Rgb([r as u8, g as u8, 40])
        }
    };
    let bz = grid.owner([0, 0, k])[2];
    for by in 0..grid.counts()[1] {
        for bx in 0..grid.counts()[0] {
            let b = [bx, by, bz];
            let c = colour(plan.levels[grid.id(b)]);
            let o = grid.origin(b);
            let cells = grid.cells(b);
            let (x0, x1) = (
                o[0] as u32 * scale,
                ((o[0] + cells[0]) as u32 * scale).min(img.width() - 1),
            );
            let (y0, y1) = (
                (ny - 1 - (o[1] + cells[1]).min(ny - 1)) as u32 * scale,
                ((ny - 1 - o[1]) as u32 * scale).min(img.height() - 1),
            );
            for inset in 0..2u32 {
                for x in x0..=x1 {
                    img.put_pixel(x, (y0 + inset).min(y1), c);
                    img.put_pixel(x, y1.saturating_sub(inset).max(y0), c);
                }
                for y in y0..=y1 {
                    img.put_pixel((x0 + inset).min(x1), y, c);
                    img.put_pixel(x1.saturating_sub(inset).max(x0), y, c);
                }
            }
        }
    }
    img
}

/// Panels left to right with an 8-pixel white gap.
fn side_by_side(panels: &[image::RgbImage]) -> image::RgbImage {
    let gap = 8;
    let width = panels.iter().map(|p| p.width()).sum::<u32>()
        + gap * (panels.len() as u32).saturating_sub(1);
    let height = panels.iter().map(|p| p.height()).max().unwrap_or(0);
    let mut canvas = image::RgbImage::from_pixel(width, height, image::Rgb([255, 255, 255]));
    let mut x = 0;
    for panel in panels {
        image::imageops::replace(&mut canvas, panel, x as i64, 0);
        x += panel.width() + gap;
    }
    canvas
}
