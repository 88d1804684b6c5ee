//! Shadow and illumination nets (thesis §1.3 Figures 4–5, §5.2.2; Appendix B
//! `add_to_shill()`, `delete_from_shill()`, `update_netlist()`), in the worker's memory.
//!
//! An entry `(X, kind, Y)` says that object `X` shadows object `Y` (a shadow ray from a
//! point of `Y` was blocked by `X`) or illuminates it (a reflected or refracted ray from
//! `Y` hit `X` with a weight above the threshold): "object 2 contains object 1 on its
//! shadow list". Entries live with `X`, on the worker whose permanent memory holds `X`;
//! when `X` moves, its holder re-traces the pixels of every `Y` on its lists.
//!
//! The thesis kept sorted linked lists per object, allocated with `malloc`. Here all of a
//! worker's entries are one open-addressing hash table with linear probing: two words a
//! slot, `X` (0 = empty) and `Y | kind | flags`:
//!
//! ```text
//! bit 31  unconfirmed: X moved; dropped after the frame unless a re-trace sees it again
//! bit 30  kind: 0 shadow, 1 illumination
//! bit 29  remote marker: not an entry but "(X, kind, Y) was already sent to X's owner
//!         this frame" (LUXES/SHADOWS are sent once per frame and entry)
//! 0–28    Y
//! ```
//!
//! Confirming looks the entry up (its key is everything but the unconfirmed bit) and
//! clears the bit, or inserts it. The sweep after a frame (`update_netlist`) removes the
//! unconfirmed entries and the remote markers, closing each gap by moving later entries
//! of its run back (Knuth's Algorithm R), so the table needs no tombstones. The table is kept at most three-quarters full; an entry that
//! does not fit is lost (annotated, [`note::NET_OVERFLOW`]) — a possible image error,
//! never a fault.

use crate::layout::*;
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::Machine;
use ppds_protocol::net::note;

/// Kind: `X` shadows `Y`.
pub const SHADOW: u32 = 0;
/// Kind: `X` illuminates `Y`.
pub const ILLUM: u32 = 1 << 30;
/// The remote-marker bit.
pub const REMOTE: u32 = 1 << 29;
/// The unconfirmed bit.
pub const UNCONFIRMED: u32 = 1 << 31;
/// Object ids the table can hold (29 bits).
pub const ID_MASK: u32 = REMOTE - 1;

/// A net table of `slots` slots (a power of two) at `base`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Nets {
    /// First slot.
    pub base: Addr,
    /// Slots.
    pub slots: u32,
    /// Where the live count is kept.
    pub live: Addr,
}

fn hash(x: u32, key: u32) -> u32 {
    let h = x.wrapping_mul(0x9E37_79B1) ^ key.wrapping_mul(0x85EB_CA77);
    h ^ (h >> 15)
}

impl Nets {
    /// The worker's table, if it keeps nets.
    pub fn of<M: Machine>(m: &mut M) -> Option<Nets> {
        let slots = m.read(G_NET_SLOTS);
        let anim = m.read(G_ANIM);
        (slots != 0 && anim != 0).then(|| Nets {
            base: Anim::at(anim).net,
            slots,
            live: G_NET_LIVE,
        })
    }

    /// Empties the table.
    pub fn clear<M: Machine>(&self, m: &mut M) {
        for i in 0..self.slots {
            m.write(self.base + 2 * i, 0);
        }
        m.write(self.live, 0);
    }

    fn slot(&self, i: u32) -> Addr {
        self.base + 2 * (i & (self.slots - 1))
    }

    /// The slot holding `(x, key)` (key without the unconfirmed bit), or the empty slot
    /// where it would go.
    fn probe<M: Machine>(&self, m: &mut M, x: u32, key: u32) -> (Addr, bool) {
        m.charge(Overhead::Bookkeeping);
        let mut i = hash(x, key);
        for _ in 0..self.slots {
            m.charge(Overhead::LoopIteration);
            let a = self.slot(i);
            let sx = m.read(a);
            if sx == 0 {
                return (a, false);
            }
            if sx == x && m.read(a + 1) & !UNCONFIRMED == key {
                return (a, true);
            }
            i = i.wrapping_add(1);
        }
        (self.base, false)
    }

    fn insert_new<M: Machine>(&self, m: &mut M, a: Addr, x: u32, word: u32) -> bool {
        let live = m.read(self.live);
        if live + 1 > self.slots / 4 * 3 || m.read(a) != 0 {
            m.annotate(note::NET_OVERFLOW, x);
            return false;
        }
        m.write(a, x);
        m.write(a + 1, word);
        m.write(self.live, live + 1);
        true
    }

    /// `add_to_shill`: `x` shadows (`kind` = [`SHADOW`]) or illuminates ([`ILLUM`]) `y`,
    /// seen again: the entry is confirmed, or added. False if it was lost (table full).
    pub fn confirm<M: Machine>(&self, m: &mut M, x: u32, kind: u32, y: u32) -> bool {
        m.charge(Overhead::Call);
        if x == 0 || x > ID_MASK || y > ID_MASK {
            return false;
        }
        let key = y | kind;
        let (a, found) = self.probe(m, x, key);
        if found {
            m.write(a + 1, key);
            true
        } else {
            self.insert_new(m, a, x, key)
        }
    }

    /// Marks `(x, kind, y)` as sent to `x`'s owner this frame; true if it was not marked
    /// yet (it is to be sent now). When the table is full it returns true (sent again
    /// rather than lost).
    pub fn mark_sent<M: Machine>(&self, m: &mut M, x: u32, kind: u32, y: u32) -> bool {
        m.charge(Overhead::Call);
        if x == 0 || x > ID_MASK || y > ID_MASK {
            return false;
        }
        let key = y | kind | REMOTE;
        let (a, found) = self.probe(m, x, key);
        if found {
            return false;
        }
        let live = m.read(self.live);
        if live < self.slots / 4 * 3 && m.read(a) == 0 {
            m.write(a, x);
            m.write(a + 1, key);
            m.write(self.live, live + 1);
        }
        true
    }

    /// True if `(x, kind, y)` is an entry (confirmed or not).
    pub fn contains<M: Machine>(&self, m: &mut M, x: u32, kind: u32, y: u32) -> bool {
        self.probe(m, x, y | kind).1
    }

    /// `update_netlist`: removes the unconfirmed entries, the remote markers and every
    /// entry whose `X` satisfies `drop_x`; returns the live entries left.
    pub fn sweep<M: Machine>(&self, m: &mut M, mut drop_x: impl FnMut(&mut M, u32) -> bool) -> u32 {
        m.charge(Overhead::Call);
        // Start after an empty slot: no run of full slots crosses it, and a deletion only
        // moves entries back within their run, so every entry is looked at once.
        let mut start = None;
        for i in 0..self.slots {
            m.charge(Overhead::LoopIteration);
            if m.read(self.slot(i)) == 0 {
                start = Some(i);
                break;
            }
        }
        let Some(start) = start else {
            return m.read(self.live);
        };
        let mut live = 0;
        let mut k = 1;
        while k < self.slots {
            m.charge(Overhead::LoopIteration);
            let i = start.wrapping_add(k);
            let a = self.slot(i);
            let x = m.read(a);
            if x == 0 {
                k += 1;
                continue;
            }
            let word = m.read(a + 1);
            if word & (UNCONFIRMED | REMOTE) != 0 || drop_x(m, x) {
                // A later entry of the run may move into slot i: look at it again.
                self.delete(m, i);
            } else {
                live += 1;
                k += 1;
            }
        }
        m.write(self.live, live);
        live
    }

    /// Empties slot `i` and closes the gap (Knuth's Algorithm R for linear probing):
    /// every later entry of the run whose home is not between the gap and itself moves
    /// into the gap, which moves on to where it was.
    fn delete<M: Machine>(&self, m: &mut M, i: u32) {
        let mask = self.slots - 1;
        let mut gap = i & mask;
        m.write(self.slot(gap), 0);
        let mut j = gap;
        loop {
            m.charge(Overhead::LoopIteration);
            j = (j + 1) & mask;
            let b = self.slot(j);
            let x = m.read(b);
            if x == 0 {
                return;
            }
            let word = m.read(b + 1);
            let home = hash(x, word & !UNCONFIRMED) & mask;
            // Stays if its home lies cyclically in (gap, j].
            let stays = if gap <= j {
                gap < home && home <= j
            } else {
                gap < home || home <= j
            };
            if stays {
                continue;
            }
            let g = self.slot(gap);
            m.write(g, x);
            m.write(g + 1, word);
            m.write(b, 0);
            gap = j;
        }
    }

    /// For every entry whose `X` satisfies `moved`: marks it unconfirmed and passes its
    /// `Y` to `each` (the objects whose pixels the move may change).
    pub fn mark_moved<M: Machine>(
        &self,
        m: &mut M,
        mut moved: impl FnMut(&mut M, u32) -> bool,
        mut each: impl FnMut(&mut M, u32),
    ) {
        m.charge(Overhead::Call);
        for i in 0..self.slots {
            m.charge(Overhead::LoopIteration);
            let a = self.slot(i);
            let x = m.read(a);
            if x == 0 {
                continue;
            }
            let word = m.read(a + 1);
            if word & REMOTE != 0 || !moved(m, x) {
                continue;
            }
            m.write(a + 1, word | UNCONFIRMED);
            each(m, word & ID_MASK);
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::collections::BTreeSet;

    /// Flat test memory from address 0 (`c40::testing`).
    type Flat = c40::testing::FlatMachine;

    #[test]
    fn entries_are_confirmed_dropped_and_kept_like_a_set() {
        let mut m = Flat::new(0, 1 + 2 * 64);
        let nets = Nets {
            base: 1,
            slots: 64,
            live: 0,
        };
        nets.clear(&mut m);
        let mut model: BTreeSet<(u32, u32, u32)> = BTreeSet::new();
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut rnd = |n: u32| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % n as u64) as u32
        };
        for round in 0..300 {
            // Add or confirm a few entries.
            for _ in 0..rnd(8) {
                let (x, y) = (1 + rnd(12), 1 + rnd(12));
                let kind = if rnd(2) == 0 { SHADOW } else { ILLUM };
                if nets.confirm(&mut m, x, kind, y) {
                    model.insert((x, kind, y));
                }
            }
            // Some objects move: their entries become unconfirmed; some are seen again.
            let moved = 1 + rnd(12);
            let mut on_net = BTreeSet::new();
            nets.mark_moved(
                &mut m,
                |_, x| x == moved,
                |_, y| {
                    on_net.insert(y);
                },
            );
            let want: BTreeSet<u32> = model.iter().filter(|e| e.0 == moved).map(|e| e.2).collect();
            assert_eq!(on_net, want, "round {round}");
            let mut confirmed = BTreeSet::new();
            for e in model.iter().filter(|e| e.0 == moved) {
                if rnd(2) == 0 {
                    assert!(nets.confirm(&mut m, e.0, e.1, e.2));
                    confirmed.insert(*e);
                }
            }
            // Remote markers take room for the frame and go with the sweep.
            let _ = nets.mark_sent(&mut m, 1 + rnd(12), SHADOW, 1 + rnd(12));
            let dropped = 1 + rnd(12);
            let live = nets.sweep(&mut m, |_, x| x == dropped);
            model.retain(|e| (e.0 != moved || confirmed.contains(e)) && e.0 != dropped);
            assert_eq!(live as usize, model.len(), "round {round}");
            for x in 1..=12 {
                for y in 1..=12 {
                    for kind in [SHADOW, ILLUM] {
                        assert_eq!(
                            nets.contains(&mut m, x, kind, y),
                            model.contains(&(x, kind, y)),
                            "round {round}: ({x}, {kind:#x}, {y})"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn remote_markers_last_one_frame() {
        let mut m = Flat::new(0, 1 + 2 * 16);
        let nets = Nets {
            base: 1,
            slots: 16,
            live: 0,
        };
        nets.clear(&mut m);
        assert!(nets.mark_sent(&mut m, 3, ILLUM, 4));
        assert!(!nets.mark_sent(&mut m, 3, ILLUM, 4));
        assert!(nets.mark_sent(&mut m, 3, SHADOW, 4));
        assert!(
            !nets.contains(&mut m, 3, ILLUM, 4),
            "a marker is not an entry"
        );
        nets.sweep(&mut m, |_, _| false);
        assert!(nets.mark_sent(&mut m, 3, ILLUM, 4), "sent again next frame");
    }

    #[test]
    fn a_full_table_loses_entries_without_failing() {
        let mut m = Flat::new(0, 1 + 2 * 8);
        let nets = Nets {
            base: 1,
            slots: 8,
            live: 0,
        };
        nets.clear(&mut m);
        let kept = (1..=20)
            .filter(|&y| nets.confirm(&mut m, 1, SHADOW, y))
            .count();
        assert_eq!(kept, 6);
        assert_eq!(m.mem[0], 6);
    }
}
