//! The device-memory ledger: a byte budget, what each category holds, the peak, and a typed
//! refusal when an allocation would pass the budget. Pure CPU: it knows bytes, not Vulkan.
//!
//! Invariant: `held() ≤ budget()` at every moment. A `Reservation` is move-only and must be
//! handed back with `release`, so bytes cannot be returned twice.

use crate::units::format_bytes;
use serde::Serialize;
use std::fmt;

/// What device memory is for; the residency report breaks the totals down by these.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    /// The 3D image of image-aligned mode.
    Volume,
    /// The three 2D-array stacks of object-aligned mode.
    Stacks,
    /// Gradient images for shading, beside the scalar images of either mode.
    Gradients,
    Lut,
    Target,
    Staging,
    Geometry,
    /// The viewer's on-screen controls: their font atlas, its staging copy and their vertices.
    Ui,
}

impl Category {
    pub const ALL: [Category; 8] = [
        Category::Volume,
        Category::Stacks,
        Category::Gradients,
        Category::Lut,
        Category::Target,
        Category::Staging,
        Category::Geometry,
        Category::Ui,
    ];

    fn slot(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Category::Volume => "volume",
            Category::Stacks => "stacks",
            Category::Gradients => "gradients",
            Category::Lut => "lut",
            Category::Target => "target",
            Category::Staging => "staging",
            Category::Geometry => "geometry",
            Category::Ui => "ui",
        }
    }
}

/// An allocation the ledger refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct OverBudget {
    pub what: String,
    pub category: Category,
    pub requested: u64,
    pub held: u64,
    pub budget: u64,
}

impl fmt::Display for OverBudget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "over budget: {} ({}) asks {} while {} is held of a {} budget",
            self.what,
            self.category.name(),
            format_bytes(self.requested),
            format_bytes(self.held),
            format_bytes(self.budget)
        )
    }
}

/// Bytes held for one allocation; give it back with [`Ledger::release`].
#[derive(Debug)]
#[must_use = "a reservation must be released, or its bytes stay held"]
pub struct Reservation {
    bytes: u64,
    category: Category,
}

impl Reservation {
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
    pub fn category(&self) -> Category {
        self.category
    }
}

#[derive(Debug)]
pub struct Ledger {
    budget: u64,
    held: [u64; Category::ALL.len()],
    peak: u64,
    allocations: u64,
    /// Reservations ever made: a frame that adds none allocated (and uploaded) nothing.
    reservations_made: u64,
}

impl Ledger {
    pub fn new(budget: u64) -> Self {
        Ledger {
            budget,
            held: [0; Category::ALL.len()],
            peak: 0,
            allocations: 0,
            reservations_made: 0,
        }
    }

    pub fn budget(&self) -> u64 {
        self.budget
    }
    pub fn held(&self) -> u64 {
        self.held.iter().sum()
    }
    pub fn held_by(&self, category: Category) -> u64 {
        self.held[category.slot()]
    }
    pub fn peak(&self) -> u64 {
        self.peak
    }
    /// How many reservations are outstanding.
    pub fn allocations(&self) -> u64 {
        self.allocations
    }
    /// How many reservations were ever made, released or not.
    pub fn reservations_made(&self) -> u64 {
        self.reservations_made
    }
    pub fn available(&self) -> u64 {
        self.budget - self.held()
    }

    /// A new budget, if what is held fits under it; otherwise nothing changes.
    pub fn set_budget(&mut self, budget: u64) -> bool {
        if self.held() > budget {
            return false;
        }
        self.budget = budget;
        self.peak = self.peak.min(budget).max(self.held());
        true
    }

    /// Reserves `bytes` for `what`, or refuses without changing anything.
    pub fn try_reserve(
        &mut self,
        bytes: u64,
        category: Category,
        what: &str,
    ) -> Result<Reservation, OverBudget> {
        let held = self.held();
        if bytes > self.budget - held {
            return Err(OverBudget {
                what: what.to_string(),
                category,
                requested: bytes,
                held,
                budget: self.budget,
            });
        }
        self.held[category.slot()] += bytes;
        self.peak = self.peak.max(held + bytes);
        self.allocations += 1;
        self.reservations_made += 1;
        Ok(Reservation { bytes, category })
    }

    pub fn release(&mut self, reservation: Reservation) {
        self.held[reservation.category.slot()] -= reservation.bytes;
        self.allocations -= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn each_category_holds_its_own_bytes() {
        let mut ledger = Ledger::new(1000);
        let _a = ledger.try_reserve(100, Category::Volume, "a").unwrap();
        let _b = ledger.try_reserve(30, Category::Lut, "b").unwrap();
        let _c = ledger.try_reserve(7, Category::Lut, "c").unwrap();
        assert_eq!(ledger.held_by(Category::Volume), 100);
        assert_eq!(ledger.held_by(Category::Lut), 37);
        assert_eq!(ledger.held_by(Category::Target), 0);
    }

    #[test]
    fn refusal_says_what_and_changes_nothing() {
        let mut ledger = Ledger::new(100);
        let a = ledger.try_reserve(60, Category::Volume, "volume").unwrap();
        let err = ledger
            .try_reserve(41, Category::Target, "target")
            .unwrap_err();
        assert_eq!((err.requested, err.held, err.budget), (41, 60, 100));
        assert!(err.to_string().contains("target"));
        assert_eq!(ledger.held(), 60);
        ledger.release(a);
        assert_eq!(
            (ledger.held(), ledger.peak(), ledger.allocations()),
            (0, 60, 0)
        );
    }

    proptest! {
        #[test]
        fn never_exceeds_budget(ops in proptest::collection::vec((0u64..300, any::<bool>()), 1..60)) {
            let mut ledger = Ledger::new(1000);
            let mut live = Vec::new();
            for (bytes, release) in ops {
                if release && !live.is_empty() {
                    ledger.release(live.swap_remove(0));
                } else if let Ok(r) = ledger.try_reserve(bytes, Category::Staging, "x") {
                    live.push(r);
                }
                prop_assert!(ledger.held() <= ledger.budget());
                prop_assert!(ledger.peak() <= ledger.budget());
                prop_assert_eq!(ledger.held(), live.iter().map(|r| r.bytes()).sum::<u64>());
            }
        }
    }
}
