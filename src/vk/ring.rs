//! `Ring`: one host-visible buffer handed out as consecutive regions that the CPU writes and a
//! submission reads, each region tagged with that submission's timeline value. A region is
//! written again only once the device has completed the submission that read it, so the CPU
//! fills the next frame's vertices (or the next batch's texels) while the device reads the last
//! ones. The slice vertices and upload staging go through one.

use super::device::Gpu;
use super::error::GpuError;
use super::memory::{BufferDesc, GpuBuffer};
use std::collections::VecDeque;
use std::sync::Arc;

/// Regions start on multiples of this (a vertex binding's offset, a copy's buffer offset).
const ALIGN: u64 = 256;

/// Where a region goes, and what must be complete before it may be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Placed {
    start: u64,
    /// The newest submission that still reads the room, if any.
    wait_for: Option<u64>,
}

/// The ring's bookkeeping: which byte ranges are handed out, and to which submission.
#[derive(Debug, Default)]
struct Regions {
    capacity: u64,
    head: u64,
    /// Submitted regions, oldest first: (start, end, timeline value).
    in_flight: VecDeque<(u64, u64, u64)>,
    /// Regions handed out since the last `submitted`.
    pending: Vec<(u64, u64)>,
}

impl Regions {
    /// Places `bytes` after the last region (or at the start, when they do not fit before the
    /// end); `None` when that would overwrite a pending region or `bytes` exceed the capacity.
    fn place(&mut self, bytes: u64) -> Option<Placed> {
        if bytes > self.capacity {
            return None;
        }
        let mut start = self.head.next_multiple_of(ALIGN);
        if start + bytes > self.capacity {
            start = 0;
        }
        let end = start + bytes;
        let overlaps = |&(a, b): &(u64, u64)| bytes > 0 && a < end && start < b;
        if self.pending.iter().any(overlaps) {
            return None;
        }
        let wait_for = self
            .in_flight
            .iter()
            .filter(|(a, b, _)| overlaps(&(*a, *b)))
            .map(|&(_, _, value)| value)
            .max();
        if let Some(value) = wait_for {
            self.in_flight.retain(|&(_, _, v)| v > value);
        }
        self.pending.push((start, end));
        self.head = end;
        Some(Placed { start, wait_for })
    }

    fn submitted(&mut self, value: u64) {
        for (a, b) in self.pending.drain(..) {
            self.in_flight.push_back((a, b, value));
        }
    }
}

pub struct Ring {
    gpu: Arc<Gpu>,
    buffer: GpuBuffer,
    regions: Regions,
}

impl Ring {
    pub fn new(gpu: &Arc<Gpu>, desc: BufferDesc) -> Result<Ring, GpuError> {
        let buffer = gpu.create_buffer(desc)?;
        Ok(Ring {
            gpu: gpu.clone(),
            regions: Regions {
                capacity: buffer.size(),
                ..Regions::default()
            },
            buffer,
        })
    }

    pub fn buffer(&self) -> &GpuBuffer {
        &self.buffer
    }

    /// The most bytes one region can hold.
    pub fn capacity(&self) -> u64 {
        self.regions.capacity
    }

    /// A region of `bytes` (at most `capacity`) to write: its offset and its bytes. Waits for
    /// the submissions that still read the room it needs; a region handed out since the last
    /// `submitted` is never overwritten (`None` when it would have to be: submit first).
    pub fn allocate(&mut self, bytes: u64) -> Result<Option<(u64, &mut [u8])>, GpuError> {
        let Some(placed) = self.regions.place(bytes) else {
            return Ok(None);
        };
        if let Some(value) = placed.wait_for {
            self.gpu.wait_for(value)?;
        }
        let (start, end) = (placed.start as usize, (placed.start + bytes) as usize);
        Ok(Some((
            placed.start,
            &mut self.buffer.mapped_mut()[start..end],
        )))
    }

    /// The regions handed out since the last call are read by the submission of `value`.
    pub fn submitted(&mut self, value: u64) {
        self.regions.submitted(value);
    }

    /// The regions handed out since the last `submitted` were not submitted after all (an
    /// error): their room may be handed out again.
    pub fn forget_pending(&mut self) {
        self.regions.pending.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(capacity: u64) -> Regions {
        Regions {
            capacity,
            ..Regions::default()
        }
    }

    #[test]
    fn regions_follow_each_other_and_wrap() {
        let mut r = ring(1024);
        assert_eq!(
            r.place(300).unwrap(),
            Placed {
                start: 0,
                wait_for: None
            }
        );
        r.submitted(1);
        assert_eq!(
            r.place(300).unwrap(),
            Placed {
                start: 512,
                wait_for: None
            }
        );
        r.submitted(2);
        // No room before the end: back to the start, over the first frame's region.
        assert_eq!(
            r.place(300).unwrap(),
            Placed {
                start: 0,
                wait_for: Some(1)
            }
        );
        r.submitted(3);
        assert_eq!(
            r.place(600).unwrap(),
            Placed {
                start: 0,
                wait_for: Some(3)
            }
        );
    }

    #[test]
    fn a_pending_region_is_never_overwritten() {
        let mut r = ring(1024);
        r.place(600).unwrap();
        // Not submitted yet: a second region that would wrap onto it is refused.
        assert_eq!(r.place(600), None);
        r.submitted(7);
        assert_eq!(r.place(600).unwrap().wait_for, Some(7));
        assert_eq!(r.place(2048), None);
    }

    #[test]
    fn the_newest_overlapping_submission_is_waited_for() {
        let mut r = ring(4096);
        for value in 1..=4 {
            r.place(1000).unwrap();
            r.submitted(value);
        }
        // 4 × 1024 fills the ring: the whole of it overlaps all four.
        assert_eq!(
            r.place(4096).unwrap(),
            Placed {
                start: 0,
                wait_for: Some(4)
            }
        );
        assert!(r.in_flight.is_empty());
    }
}
