//! A volume brought to the closest canonical (RAS) orientation its file states: its voxels
//! permuted and flipped without resampling, and a note of what was done. Pure CPU.

use super::data::{Volume, VolumeError, VoxelData};
use super::orientation::{
    closest_canonical, Directions, OrientationMode, OrientationNote, Reorientation, OBLIQUE_DEG,
};

/// Applies the file's orientation under `mode`: the volume permuted and flipped into RAS, and
/// what was done. Oblique axes are kept as their nearest world axis, with a warning.
pub fn orient(
    volume: Volume,
    directions: &Directions,
    mode: OrientationMode,
) -> Result<(Volume, OrientationNote), VolumeError> {
    let (found, oblique_deg) =
        closest_canonical(directions).map_err(|e| VolumeError::new(volume.label(), e))?;
    if oblique_deg > OBLIQUE_DEG {
        log::warn!(
            "{}: the acquisition is oblique by {oblique_deg:.1}°; shown along the nearest axes, not resampled",
            volume.label()
        );
    }
    let applied = mode == OrientationMode::Ras;
    let note = OrientationNote {
        found,
        oblique_deg,
        applied,
    };
    if !applied || found.identity() {
        return Ok((volume, note));
    }
    Ok((reorient(&volume, found)?, note))
}

/// The volume with RAS axis r taken from voxel axis `axes[r]`, reversed where flipped.
pub fn reorient(volume: &Volume, how: Reorientation) -> Result<Volume, VolumeError> {
    let old = volume.dims();
    let dims = how.axes.map(|a| old[a]);
    let spacing = how.axes.map(|a| volume.spacing()[a]);
    // Stride in the old data of one step along each new axis, and where the new origin sits.
    let old_stride = [1, old[0], old[0] * old[1]];
    let mut start = 0isize;
    let mut step = [0isize; 3];
    for r in 0..3 {
        let stride = old_stride[how.axes[r]] as isize;
        if how.flips[r] {
            start += (dims[r] as isize - 1) * stride;
            step[r] = -stride;
        } else {
            step[r] = stride;
        }
    }
    fn gather<T: Copy + Send + Sync>(
        data: &[T],
        dims: [usize; 3],
        start: isize,
        step: [isize; 3],
    ) -> Vec<T> {
        let mut out = Vec::with_capacity(data.len());
        for z in 0..dims[2] as isize {
            for y in 0..dims[1] as isize {
                let row = start + z * step[2] + y * step[1];
                out.extend((0..dims[0] as isize).map(|x| data[(row + x * step[0]) as usize]));
            }
        }
        out
    }
    let data = match volume.data() {
        VoxelData::U8(v) => VoxelData::U8(gather(v, dims, start, step).into()),
        VoxelData::U16(v) => VoxelData::U16(gather(v, dims, start, step).into()),
        VoxelData::I16(v) => VoxelData::I16(gather(v, dims, start, step).into()),
        VoxelData::F32(v) => VoxelData::F32(gather(v, dims, start, step).into()),
    };
    Volume::new(volume.label(), dims, spacing, data, volume.source_type())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::orientation::from_lps;
    use crate::volume::ScalarType;

    fn ramp(dims: [usize; 3]) -> Volume {
        let n = dims.iter().product::<usize>();
        let data = VoxelData::U16((0..n as u16).collect());
        Volume::new("ramp", dims, [1.0, 2.0, 3.0], data, ScalarType::U16).unwrap()
    }

    #[test]
    fn lps_flips_x_and_y() {
        let d = from_lps([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        let (how, _) = closest_canonical(&d).unwrap();
        assert_eq!(how.code(), "LPS");
        let v = ramp([2, 3, 4]);
        let r = reorient(&v, how).unwrap();
        assert_eq!(r.dims(), [2, 3, 4]);
        // New (0, 0, 0) is old (1, 2, 0).
        assert_eq!(r.data().get(0), v.data().get(v.index(1, 2, 0)));
        assert_eq!(
            r.data().get(r.index(1, 0, 3)),
            v.data().get(v.index(0, 2, 3))
        );
    }

    #[test]
    fn a_permuted_flipped_file_comes_back_to_ras() {
        // Voxel i runs superior→inferior, j runs left→right, k runs posterior→anterior (IRA).
        let d = Directions([[0.0, 0.1, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.05]]);
        let (how, oblique) = closest_canonical(&d).unwrap();
        assert_eq!(how.code(), "IRA");
        assert_eq!((how.axes, how.flips), ([1, 2, 0], [false, false, true]));
        assert!(
            (oblique - 0.1f64.atan().to_degrees()).abs() < 1e-9,
            "{oblique}"
        );
        let v = ramp([4, 5, 6]);
        let r = reorient(&v, how).unwrap();
        assert_eq!((r.dims(), r.spacing()), ([5, 6, 4], [2.0, 3.0, 1.0]));
        for (x, y, z) in [(0, 0, 0), (4, 5, 3), (2, 1, 0), (1, 3, 2)] {
            // RAS x = old j, y = old k, z = reversed old i.
            let old = v.index(3 - z, x, y);
            assert_eq!(
                r.data().get(r.index(x, y, z)),
                v.data().get(old),
                "{x},{y},{z}"
            );
        }
    }
}
