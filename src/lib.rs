//! volslice: slice-based direct volume rendering on Vulkan under a strict, measured
//! device-memory budget (after Yamazaki, Kase & Ikeuchi). See ARCHITECTURE.md for the layers;
//! only `vk` may use `unsafe`, and the CPU modules never touch Vulkan.
#![deny(unsafe_code)]

pub mod animation;
pub mod bench;
pub mod bench_rows;
pub mod blocking;
pub mod camera;
pub mod classify;
pub mod colour_maps;
pub mod composite;
pub mod config;
pub mod draw;
pub mod error;
pub mod fuzzing;
pub mod gradient;
pub mod keyframes;
pub mod metrics;
pub mod occlusion;
pub mod output;
pub mod peers;
pub mod pick;
pub mod plot;
pub mod reference;
pub mod render;
pub mod residency;
pub mod scene;
pub mod schedule;
pub mod slicing;
pub mod sort_last;
pub mod source;
pub mod tf_file;
pub mod transfer;
pub mod units;
pub mod untrusted;
pub mod viewer;
#[allow(unsafe_code)]
pub mod vk;
pub mod volume;
pub mod voxel_frame;

pub use error::Error;
