//! The classifications a renderer has made, by (time point, what they depend on): a time
//! point of a series seen again under the same TF is not classified again.

use crate::classify::Classification;
use std::collections::VecDeque;

/// How many (TF, time point) classifications are kept.
const CACHED_CLASSIFICATIONS: usize = 64;

/// Classifications by (time point, what they depend on), the oldest dropped first.
#[derive(Default)]
pub(super) struct ClassCache {
    entries: VecDeque<((usize, String), Classification)>,
    pub(super) hits: u64,
}

impl ClassCache {
    pub(super) fn get(&mut self, key: &(usize, String)) -> Option<Classification> {
        let found = self.entries.iter().find(|(k, _)| k == key)?.1.clone();
        self.hits += 1;
        Some(found)
    }

    pub(super) fn put(&mut self, key: (usize, String), classes: &Classification) {
        if self.entries.iter().any(|(k, _)| *k == key) {
            return;
        }
        if self.entries.len() == CACHED_CLASSIFICATIONS {
            self.entries.pop_front();
        }
        self.entries.push_back((key, classes.clone()));
    }
}
