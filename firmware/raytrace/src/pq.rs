//! The traversal's priority queue: MTV's binary heap (`pqueue.c`), keyed by the
//! distance at which a ray enters a bounding volume.
//!
//! MTV's heap is a static array of `PQSIZE` entries, 1-indexed, reset at every
//! `Intersect`. It is scratch that lives for one search and never leaves the node, so
//! here it lives in host locals (where a compiler would keep a per-ray scratch on the
//! stack); its cost is charged as MTV's code would spend it: `RtPqInsert` and
//! `RtPqDelete` per operation and `RtPqSift` per level an entry moves, plus a CMPF per
//! key comparison through the scalar type. Ties between equal keys are broken as MTV's
//! loops do (deterministically; they never change which hit is nearest, see
//! `docs/raytrace-firmware.md`).

use crate::error::Error;
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::{Machine, Scalar};

/// Entries the queue holds (MTV: `PQSIZE` 100, JK's copy 200). A search that needs
/// more fails with [`Error::QueueFull`]; `Stats::max_queue` reports the largest size
/// reached.
pub const PQ_CAPACITY: usize = 1024;

/// One entry: the record's address and the base its links are relative to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Item {
    pub addr: Addr,
    pub base: Addr,
}

pub(crate) struct Heap<S> {
    key: [S; PQ_CAPACITY + 1],
    item: [Item; PQ_CAPACITY + 1],
    size: usize,
    /// Largest size since creation.
    pub max: usize,
}

impl<S: Scalar> Heap<S> {
    pub fn new() -> Self {
        Heap {
            key: [S::zero(); PQ_CAPACITY + 1],
            item: [Item { addr: 0, base: 0 }; PQ_CAPACITY + 1],
            size: 0,
            max: 0,
        }
    }

    /// `PriorityQueueNull()` (its cost is part of `RtIntersect`).
    pub fn clear(&mut self) {
        self.size = 0;
    }

    /// `PriorityQueueInsert(key, obj)`.
    pub fn push<M: Machine>(&mut self, m: &mut M, key: S, item: Item) -> Result<(), Error> {
        m.charge(Overhead::RtPqInsert);
        if self.size >= PQ_CAPACITY {
            return Err(Error::QueueFull {
                capacity: PQ_CAPACITY as u32,
            });
        }
        self.size += 1;
        self.max = self.max.max(self.size);
        let mut i = self.size;
        self.key[i] = key;
        self.item[i] = item;
        while i > 1 && self.key[i] < self.key[i / 2] {
            m.charge(Overhead::RtPqSift);
            self.key.swap(i, i / 2);
            self.item.swap(i, i / 2);
            i /= 2;
        }
        Ok(())
    }

    /// `PriorityQueueDelete(&key, &obj)`, or `None` when empty
    /// (`PriorityQueueEmpty()`).
    pub fn pop<M: Machine>(&mut self, m: &mut M) -> Option<(S, Item)> {
        if self.size == 0 {
            return None;
        }
        m.charge(Overhead::RtPqDelete);
        let top = (self.key[1], self.item[1]);
        self.key[1] = self.key[self.size];
        self.item[1] = self.item[self.size];
        self.size -= 1;
        let mut i = 1;
        while 2 * i <= self.size {
            // MTV's choice of child: the left one when it is the only one or strictly
            // smaller, else the right one.
            let j = if 2 * i == self.size || self.key[2 * i] < self.key[2 * i + 1] {
                2 * i
            } else {
                2 * i + 1
            };
            if self.key[i] > self.key[j] {
                m.charge(Overhead::RtPqSift);
                self.key.swap(i, j);
                self.item.swap(i, j);
                i = j;
            } else {
                break;
            }
        }
        Some(top)
    }
}
