//! TIFF stacks through the `tiff` crate: a multi-page file (one page per z slice) or a folder of
//! single-page slices in natural order (`s2` before `s10`). Grey pages of u8, i8, u16, i16, u32,
//! i32, f32 or f64, all of one size and type. Spacing from ImageJ's metadata (XResolution,
//! YResolution, `spacing=` in the description) where present, else `--spacing`, else 1 with a
//! warning. Pages are counted and the total checked against the host-memory limit before any
//! is decoded. TIFF says nothing about the patient: the voxel order is kept. Pure CPU.

use super::input::{open_regular, HostLimits};
use super::{voxel_count, LoadOptions, Provenance, ScalarType, Volume, VolumeError, VoxelData};
use std::io::BufReader;
use std::path::{Path, PathBuf};
use tiff::decoder::{ifd::Value, Decoder, DecodingResult, Limits};
use tiff::tags::Tag;
use tiff::ColorType;

type TiffDecoder = Decoder<BufReader<std::fs::File>>;

/// Reads a multi-page TIFF, or a directory of single-page ones.
pub fn read(path: &Path, options: &LoadOptions) -> Result<Volume, VolumeError> {
    let name = path.display().to_string();
    let fail = |reason: String| VolumeError::new(&name, reason);
    let files = if path.is_dir() {
        slice_files(path).map_err(&fail)?
    } else {
        vec![path.to_path_buf()]
    };
    let mut decoders = Vec::with_capacity(files.len());
    let mut pages = 0usize;
    for file in &files {
        let mut decoder = open(file, &options.host).map_err(&fail)?;
        let count = count_pages(&mut decoder).map_err(|e| fail(at(file, &e)))?;
        if files.len() > 1 && count != 1 {
            return Err(fail(format!(
                "{}: {count} pages in a folder of slices (one page each)",
                file.display()
            )));
        }
        pages += count;
        decoders.push((file, decoder));
    }
    let (first_file, first) = &mut decoders[0];
    let (width, height) = first
        .dimensions()
        .map_err(|e| fail(at(first_file, &e.to_string())))?;
    let ty = page_type(first).map_err(|e| fail(at(first_file, &e)))?;
    // An ImageJ hyperstack interleaves channels and time points with the slices (pages in
    // ImageJ's order: channel fastest, then slice, then time point); one (c, t) is read.
    let hyper = match files.len() {
        1 => imagej_hyperstack(first, pages).map_err(&fail)?,
        _ => None,
    };
    let [channels, slices, times] = hyper.unwrap_or([1, pages, 1]);
    let (channel, time) = (options.channel.unwrap_or(0), options.frame.unwrap_or(0));
    for (asked, n, flag, what) in [
        (channel, channels, "--channel", "channels"),
        (time, times, "--time", "time points"),
    ] {
        if asked >= n {
            return Err(fail(format!(
                "{flag} {asked}: the TIFF holds {n} {what} (0..={})",
                n - 1
            )));
        }
    }
    if options.channel.is_none() && channels > 1 {
        log::warn!("{name}: {channels} channels; 0 is read (--channel C picks another)");
    }
    let wanted = |page: usize| page % channels == channel && page / (channels * slices) == time;
    let dims = [width as usize, height as usize, slices];
    let count = voxel_count(&name, dims)?;
    options.host.check(count, ty).map_err(&fail)?;
    let spacing = imagej_spacing(first);

    let mut voxels = Stack::new(ty);
    let (mut done, mut page_index) = (0, 0);
    for (file, decoder) in &mut decoders {
        loop {
            let at_page = |e: String| fail(at(file, &e));
            if decoder.dimensions().map_err(|e| at_page(e.to_string()))? != (width, height) {
                return Err(at_page(format!(
                    "a page of {:?} pixels in a stack of {width}×{height}",
                    decoder.dimensions().ok()
                )));
            }
            if wanted(page_index) {
                check_page_data(decoder, file, [width, height], ty).map_err(&at_page)?;
                let page = decoder.read_image().map_err(|e| at_page(e.to_string()))?;
                voxels
                    .push(page, width as usize * height as usize)
                    .map_err(&at_page)?;
                done += 1;
                options.progress.report(done, slices as u64);
            }
            page_index += 1;
            if !decoder.more_images() {
                break;
            }
            decoder.next_image().map_err(|e| at_page(e.to_string()))?;
        }
    }
    let mut provenance = Provenance {
        format: if files.len() > 1 {
            format!("TIFF slices ({} files)", files.len())
        } else {
            "TIFF stack".into()
        },
        frames: (times > 1).then_some((time, times)),
        channels: (channels > 1).then_some((channel, channels)),
        ..Provenance::default()
    };
    let spacing = chosen_spacing(&name, spacing, options.spacing, &mut provenance);
    Ok(Volume::new(&name, dims, spacing, voxels.data, ty)?.with_provenance(provenance))
}

/// ImageJ's spacing, else the command line's, else 1 with a warning; the choice noted.
fn chosen_spacing(
    name: &str,
    imagej: Option<[f64; 3]>,
    given: Option<[f64; 3]>,
    provenance: &mut Provenance,
) -> [f64; 3] {
    let note = |text: &str| ("spacing".to_string(), text.to_string());
    match (imagej, given) {
        (Some(s), _) => {
            provenance.details.push(note("from ImageJ's metadata"));
            s
        }
        (None, Some(s)) => s,
        (None, None) => {
            log::warn!("{name}: the TIFF states no spacing; 1 × 1 × 1 assumed (give --spacing)");
            provenance.details.push(note(
                "assumed 1 × 1 × 1 (no ImageJ metadata; give --spacing)",
            ));
            [1.0; 3]
        }
    }
}

fn at(file: &Path, reason: &str) -> String {
    format!("{}: {reason}", file.display())
}

fn open(file: &Path, host: &HostLimits) -> Result<TiffDecoder, String> {
    let (handle, _) = open_regular(file).map_err(|e| at(file, &e))?;
    let mut limits = Limits::default();
    // The stack's total is checked against the host limit before decoding; one page may use it.
    limits.decoding_buffer_size = usize::try_from(host.max_bytes).unwrap_or(usize::MAX);
    Decoder::new(BufReader::new(handle))
        .map(|d| d.with_limits(limits))
        .map_err(|e| at(file, &format!("not a TIFF: {e}")))
}

/// How many bytes one byte of data in each compression can decode to, at most: a page whose
/// strips (or tiles) cannot hold what its size declares is refused before it is decoded.
fn expansion(compression: u16) -> (u64, &'static str) {
    match compression {
        1 => (1, "uncompressed"),
        // PackBits: a two-byte run of up to 128 copies.
        0x8005 => (64, "PackBits"),
        // LZW: a 12-bit code stands for up to 4096 bytes.
        5 => (2731, "LZW"),
        // Deflate's longest match, 258 bytes, from about two bits: 1032:1.
        8 | 0x80B2 => (1032, "Deflate"),
        _ => (4096, "compressed"),
    }
}

/// The current page's pixels against what its strips or tiles hold: their byte counts must fit
/// the file, and decode to at least the page's `size` in `ty` samples.
fn check_page_data(
    decoder: &mut TiffDecoder,
    file: &Path,
    [width, height]: [u32; 2],
    ty: ScalarType,
) -> Result<(), String> {
    let counts = match decoder
        .find_tag(Tag::StripByteCounts)
        .map_err(|e| e.to_string())?
    {
        Some(v) => ("StripByteCounts", v),
        None => match decoder
            .find_tag(Tag::TileByteCounts)
            .map_err(|e| e.to_string())?
        {
            Some(v) => ("TileByteCounts", v),
            None => return Err("neither StripByteCounts nor TileByteCounts: no pixel data".into()),
        },
    };
    let (field, value) = counts;
    let stored = value
        .into_u64_vec()
        .map_err(|e| format!("{field}: {e}"))?
        .iter()
        .fold(0u64, |sum, &n| sum.saturating_add(n));
    let length = std::fs::metadata(file).map_or(u64::MAX, |m| m.len());
    if stored > length {
        return Err(format!(
            "{field} add up to {stored} bytes, more than the file's {length}"
        ));
    }
    let compression = decoder
        .find_tag_unsigned::<u16>(Tag::Compression)
        .map_err(|e| e.to_string())?
        .unwrap_or(1);
    let (ratio, name) = expansion(compression);
    let declared = width as u64 * height as u64 * ty.size() as u64;
    if declared > stored.saturating_mul(ratio) {
        return Err(format!(
            "ImageWidth × ImageLength = {width} × {height} {ty} samples need {declared} bytes, but {field} hold {stored} bytes of {name} data (Compression = {compression}), which decode to at most {}",
            stored.saturating_mul(ratio)
        ));
    }
    Ok(())
}

/// The file's pages, walked by their directories without decoding any; the decoder is left at
/// the first page.
fn count_pages(decoder: &mut TiffDecoder) -> Result<usize, String> {
    let mut pages = 1;
    while decoder.more_images() {
        decoder.next_image().map_err(|e| e.to_string())?;
        pages += 1;
    }
    decoder.seek_to_image(0).map_err(|e| e.to_string())?;
    Ok(pages)
}

fn page_type(decoder: &mut TiffDecoder) -> Result<ScalarType, String> {
    let colour = decoder.colortype().map_err(|e| e.to_string())?;
    let ColorType::Gray(bits) = colour else {
        return Err(format!(
            "pages of {colour:?}: only grey (one-sample) pages form a volume"
        ));
    };
    let format = decoder
        .find_tag_unsigned::<u16>(Tag::SampleFormat)
        .map_err(|e| e.to_string())?
        .unwrap_or(1);
    Ok(match (format, bits) {
        (1, 8) => ScalarType::U8,
        (2, 8) => ScalarType::I8,
        (1, 16) => ScalarType::U16,
        (2, 16) => ScalarType::I16,
        (1, 32) => ScalarType::U32,
        (2, 32) => ScalarType::I32,
        (3, 32) => ScalarType::F32,
        (3, 64) => ScalarType::F64,
        _ => return Err(format!("{bits}-bit samples of format {format}: u8, i8, u16, i16, u32, i32, f32 or f64 are read")),
    })
}

/// The decoded voxels, as `VoxelData` holds them, page after page.
struct Stack {
    ty: ScalarType,
    data: VoxelData,
}

impl Stack {
    /// An empty stack: it grows a page at a time, as pages decode, never by what the tags
    /// declare.
    fn new(ty: ScalarType) -> Stack {
        let data = match ty {
            ScalarType::U8 => VoxelData::U8(Vec::new().into()),
            ScalarType::U16 => VoxelData::U16(Vec::new().into()),
            ScalarType::I8 | ScalarType::I16 => VoxelData::I16(Vec::new().into()),
            _ => VoxelData::F32(Vec::new().into()),
        };
        Stack { ty, data }
    }

    fn push(&mut self, page: DecodingResult, pixels: usize) -> Result<(), String> {
        let ty = self.ty;
        let refused = |_| {
            format!("the host refused room for one more page of {pixels} pixels (memory exhausted)")
        };
        match &mut self.data {
            VoxelData::U8(v) => v.try_reserve(pixels).map_err(refused)?,
            VoxelData::U16(v) => v.try_reserve(pixels).map_err(refused)?,
            VoxelData::I16(v) => v.try_reserve(pixels).map_err(refused)?,
            VoxelData::F32(v) => v.try_reserve(pixels).map_err(refused)?,
        }
        let wrong = || format!("a page whose samples are not {ty} like the first");
        match (&mut self.data, page) {
            (VoxelData::U8(v), DecodingResult::U8(p)) if ty == ScalarType::U8 => v.extend(p),
            (VoxelData::U16(v), DecodingResult::U16(p)) => v.extend(p),
            (VoxelData::I16(v), DecodingResult::I16(p)) if ty == ScalarType::I16 => v.extend(p),
            (VoxelData::I16(v), DecodingResult::I8(p)) => v.extend(p.into_iter().map(i16::from)),
            (VoxelData::F32(v), DecodingResult::U32(p)) => {
                v.extend(p.into_iter().map(|x| x as f32))
            }
            (VoxelData::F32(v), DecodingResult::I32(p)) => {
                v.extend(p.into_iter().map(|x| x as f32))
            }
            (VoxelData::F32(v), DecodingResult::F32(p)) => v.extend(p),
            (VoxelData::F32(v), DecodingResult::F64(p)) => {
                v.extend(p.into_iter().map(|x| x as f32))
            }
            _ => return Err(wrong()),
        }
        if !self.data.len().is_multiple_of(pixels) {
            return Err("a page holds fewer samples than its size".into());
        }
        Ok(())
    }
}

/// (x, y, z) spacing from ImageJ's metadata: pixels per unit in X/YResolution, and `spacing=`
/// in the description for z. None unless the description says ImageJ wrote it.
/// An ImageJ hyperstack's [channels, slices, frames], from its description, when it has more
/// than one channel or frame; its pages must be exactly their product.
fn imagej_hyperstack(
    decoder: &mut TiffDecoder,
    pages: usize,
) -> Result<Option<[usize; 3]>, String> {
    let description = match decoder.find_tag(Tag::ImageDescription).ok().flatten() {
        Some(Value::Ascii(text)) if text.starts_with("ImageJ=") => text,
        _ => return Ok(None),
    };
    let count = |key: &str| -> Result<Option<usize>, String> {
        let Some(line) = description.lines().find_map(|l| l.strip_prefix(key)) else {
            return Ok(None);
        };
        match line.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(Some(n)),
            _ => Err(format!("ImageJ's '{key}{line}' is not a count")),
        }
    };
    let (channels, frames) = (
        count("channels=")?.unwrap_or(1),
        count("frames=")?.unwrap_or(1),
    );
    // Without `slices=`, ImageJ would show one plane per channel or frame; a volume renderer
    // reads the pages as slices instead (what a stack written without axes means).
    let Some(slices) = count("slices=")? else {
        return Ok(None);
    };
    if channels == 1 && frames == 1 {
        return Ok(None);
    }
    if channels.saturating_mul(slices).saturating_mul(frames) != pages {
        return Err(format!(
            "ImageJ's channels={channels}, slices={slices}, frames={frames} need {} pages; the file has {pages}",
            channels.saturating_mul(slices).saturating_mul(frames)
        ));
    }
    Ok(Some([channels, slices, frames]))
}

fn imagej_spacing(decoder: &mut TiffDecoder) -> Option<[f64; 3]> {
    let description = match decoder.find_tag(Tag::ImageDescription).ok()?? {
        Value::Ascii(text) => text,
        _ => return None,
    };
    if !description.starts_with("ImageJ=") {
        return None;
    }
    let mut z = 1.0;
    for line in description.lines() {
        if let Some(value) = line.strip_prefix("spacing=") {
            z = value.trim().parse::<f64>().ok().filter(|s| *s > 0.0)?;
        }
    }
    let mut per_pixel = |tag| match decoder.find_tag(tag).ok()? {
        Some(Value::Rational(n, d)) if n > 0 && d > 0 => Some(d as f64 / n as f64),
        _ => Some(1.0),
    };
    Some([
        per_pixel(Tag::XResolution)?,
        per_pixel(Tag::YResolution)?,
        z,
    ])
}

/// The `.tif`/`.tiff` files of a folder in natural order.
fn slice_files(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| e.to_string())?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff"))
        })
        .collect();
    if files.is_empty() {
        return Err(
            "a folder without .tif or .tiff files (volslice reads a folder as TIFF slices)".into(),
        );
    }
    files.sort_by_cached_key(|p| natural_key(&p.file_name().unwrap_or_default().to_string_lossy()));
    Ok(files)
}

/// A sort key that orders runs of digits by their value: "s2" < "s10".
fn natural_key(name: &str) -> Vec<(String, u128)> {
    let mut key = Vec::new();
    let mut text = String::new();
    let mut chars = name.chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_ascii_digit() {
            let mut digits = c.to_string();
            while let Some(d) = chars.next_if(char::is_ascii_digit) {
                digits.push(d);
            }
            let value = digits.parse::<u128>().unwrap_or(u128::MAX);
            key.push((std::mem::take(&mut text), value));
        } else {
            text.push(c);
        }
    }
    key.push((text, 0));
    key
}

#[cfg(test)]
mod tests {
    use super::natural_key;

    #[test]
    fn natural_order_reads_numbers_as_numbers() {
        let mut names = vec![
            "s10.tif", "s2.tif", "s1.tif", "t1.tif", "s02b.tif", "s2a.tif",
        ];
        names.sort_by_key(|n| natural_key(n));
        assert_eq!(
            names,
            ["s1.tif", "s2.tif", "s2a.tif", "s02b.tif", "s10.tif", "t1.tif"]
        );
    }
}
