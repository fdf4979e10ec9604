//! Volumes in memory (dims, spacing, voxels, value range) and where they come from: raw, NRRD,
//! synthetic. Pure CPU.
//!
//! x is the fastest axis of `data`; voxel (i, j, k) is at index `i + dims[0]·(j + dims[1]·k)`.
//! Types the device cannot filter are widened or converted here, once, at load time:
//! i8 → i16, and u32 / i32 / f64 → f32.

pub mod analyze;
pub mod buffer;
pub mod dicom;
pub mod input;
pub mod metaimage;
pub mod nii;
pub mod nii2;
pub mod nrrd;
pub mod ome_zarr;
pub mod orientation;
pub mod raw;
pub mod synthetic;
pub mod tiff_stack;
pub mod voxels;

mod data;
mod load;
mod options;
pub mod reorient;

pub use buffer::{SharedVoxels, VoxelBuffer};
pub use data::{
    check_spacing, chosen_channel, decode_voxels, interleaved_channel, voxel_count, Provenance,
    ScalarType, Selection, Volume, VolumeError, VoxelData, MAX_CHANNELS, MAX_SIDE, MAX_SPACING,
    MIN_SPACING,
};
pub use input::HostLimits;
pub use load::{is_raw, load, Format};
pub use options::{LoadOptions, Progress};
pub use orientation::{Directions, OrientationMode, OrientationNote};
pub use voxels::{Brick, Voxels};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_count_the_voxels_as_held() {
        let v = Volume::new(
            "b",
            [3, 2, 2],
            [1.0; 3],
            VoxelData::U16(vec![0; 12].into()),
            ScalarType::U16,
        )
        .unwrap();
        assert_eq!((v.bytes(), v.voxel_count()), (24, 12));
        assert!(!v.data().is_empty() && VoxelData::F32(vec![].into()).is_empty());
    }

    #[test]
    fn every_cli_type_name_is_known() {
        for (names, ty) in [
            (["u8", "uint8"], ScalarType::U8),
            (["i8", "int8"], ScalarType::I8),
            (["u16", "uint16"], ScalarType::U16),
            (["i16", "int16"], ScalarType::I16),
            (["u32", "uint32"], ScalarType::U32),
            (["i32", "int32"], ScalarType::I32),
            (["f32", "float"], ScalarType::F32),
            (["f64", "double"], ScalarType::F64),
        ] {
            for name in names {
                assert_eq!(ScalarType::from_cli(name), Some(ty), "{name}");
            }
            assert_eq!(ty.to_string(), names[0]);
        }
        assert_eq!(ScalarType::from_cli("u64"), None);
    }

    #[test]
    fn decode_respects_endianness_and_widens() {
        let bytes = [0x01, 0x02, 0xff, 0xfe];
        assert_eq!(
            decode_voxels(&bytes, ScalarType::U16, false),
            VoxelData::U16(vec![0x0201, 0xfeff].into())
        );
        assert_eq!(
            decode_voxels(&bytes, ScalarType::U16, true),
            VoxelData::U16(vec![0x0102, 0xfffe].into())
        );
        assert_eq!(
            decode_voxels(&bytes[2..], ScalarType::I8, false),
            VoxelData::I16(vec![-1, -2].into())
        );
        let f64_bytes = 2.5f64.to_be_bytes();
        assert_eq!(
            decode_voxels(&f64_bytes, ScalarType::F64, true),
            VoxelData::F32(vec![2.5].into())
        );
    }

    #[test]
    fn new_rejects_wrong_counts_and_spacing() {
        let err = Volume::new(
            "x",
            [2, 2, 2],
            [1.0; 3],
            VoxelData::U8(vec![0; 7].into()),
            ScalarType::U8,
        )
        .unwrap_err();
        assert!(err.to_string().contains("8 expected"), "{err}");
        assert!(Volume::new(
            "x",
            [1, 1, 1],
            [0.0, 1.0, 1.0],
            VoxelData::U8(vec![0].into()),
            ScalarType::U8
        )
        .is_err());
        assert!(voxel_count("x", [0, 1, 1]).is_err());
    }

    #[test]
    fn range_and_histogram() {
        let v = Volume::new(
            "x",
            [4, 1, 1],
            [1.0; 3],
            VoxelData::F32(vec![0.0, f32::NAN, 1.0, 3.0].into()),
            ScalarType::F32,
        )
        .unwrap();
        assert_eq!(v.value_range(), (0.0, 3.0));
        assert_eq!(v.data().get(1), 0.0);
        let h = v.histogram(3);
        assert_eq!(h, vec![0.5, 0.25, 0.25]);
        // Bins count from the minimum, not from zero: a range that starts at 10.
        let offset = Volume::new(
            "y",
            [4, 1, 1],
            [1.0; 3],
            VoxelData::U8(vec![10, 11, 12, 13].into()),
            ScalarType::U8,
        )
        .unwrap();
        assert_eq!(offset.histogram(3), vec![0.25, 0.25, 0.5]);
    }
}
