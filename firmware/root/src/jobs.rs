//! The root's job lists for an animation frame (thesis §4.5.2 Figure 23, §5.2.2;
//! Appendix B `pixel()`, `add_to_node_list()`, `pixalloc2()`, `dpixalloc2()`).
//!
//! Workers send the rectangles of pixels that may have changed (`PIXLIST`). The root adds
//! each rectangle to the job list of the worker that sent it, first cutting away every
//! part that is already on a job list (any worker's), so that no pixel is tagged twice.
//! The thesis does the cutting with sixteen overlap cases, recursing on the new blocks;
//! here it is one rectangle subtraction, `a \ b` as at most four disjoint rectangles
//! (the rows above `b`, the rows below, and the parts left and right of `b` in between),
//! applied against every rectangle already listed. The set of pixels is the same.
//!
//! The lists live in the root's memory: a count, then three words per entry — the owner
//! (the worker whose list it is on; [`DONE`] when handed out entirely), `x0 | x1 << 16`
//! and `y0 | y1 << 16` (inclusive corners; images are at most 65535 wide and high). A
//! frame's entries are appended in the order the rectangles are merged and handed out
//! in that order, each a block of whole rows (`pixalloc2` cuts `MAX_PIXS / width` rows
//! off the top of a rectangle); entries wider than the largest block are split into
//! strips when they are added, so that a block is always whole rows.

use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::Machine;

/// A rectangle of pixels with inclusive corners.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// Last column.
    pub x1: u32,
    /// Last row.
    pub y1: u32,
}

impl Rect {
    /// A rectangle from inclusive corners.
    pub const fn new(x0: u32, y0: u32, x1: u32, y1: u32) -> Rect {
        Rect { x0, y0, x1, y1 }
    }

    /// True when it holds no pixel.
    pub const fn is_empty(&self) -> bool {
        self.x0 > self.x1 || self.y0 > self.y1
    }

    /// Pixels in it.
    pub const fn area(&self) -> u64 {
        if self.is_empty() {
            0
        } else {
            (self.x1 - self.x0 + 1) as u64 * (self.y1 - self.y0 + 1) as u64
        }
    }

    /// True when the two share a pixel.
    pub const fn overlaps(&self, o: &Rect) -> bool {
        !self.is_empty()
            && !o.is_empty()
            && self.x0 <= o.x1
            && o.x0 <= self.x1
            && self.y0 <= o.y1
            && o.y0 <= self.y1
    }

    /// The rectangle cut to the image `width × height`, if anything is left.
    pub fn clamp(&self, width: u32, height: u32) -> Option<Rect> {
        if width == 0 || height == 0 || self.is_empty() || self.x0 >= width || self.y0 >= height {
            return None;
        }
        Some(Rect::new(
            self.x0,
            self.y0,
            self.x1.min(width - 1),
            self.y1.min(height - 1),
        ))
    }
}

/// `a \ b`: the pixels of `a` not in `b`, as at most four disjoint rectangles written to
/// `out` (rows of `a` above `b`, rows below `b`, then the parts of the rows `b` spans to
/// the left and to the right of `b`). Returns how many.
pub fn subtract(a: Rect, b: Rect, out: &mut [Rect; 4]) -> usize {
    if !a.overlaps(&b) {
        out[0] = a;
        return 1;
    }
    let mut n = 0;
    if a.y0 < b.y0 {
        out[n] = Rect::new(a.x0, a.y0, a.x1, b.y0 - 1);
        n += 1;
    }
    if a.y1 > b.y1 {
        out[n] = Rect::new(a.x0, b.y1 + 1, a.x1, a.y1);
        n += 1;
    }
    let (y0, y1) = (a.y0.max(b.y0), a.y1.min(b.y1));
    if a.x0 < b.x0 {
        out[n] = Rect::new(a.x0, y0, b.x0 - 1, y1);
        n += 1;
    }
    if a.x1 > b.x1 {
        out[n] = Rect::new(b.x1 + 1, y0, a.x1, y1);
        n += 1;
    }
    n
}

/// The owner word of an entry handed out entirely.
pub const DONE: u32 = u32::MAX;
/// Words per entry.
const ENTRY: u32 = 3;

/// The job lists did not have room (entries or work space): the frame cannot be merged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Full;

/// Job lists in memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Jobs {
    /// The count word; the entries follow.
    pub base: Addr,
    /// Entries the lists hold.
    pub cap: u32,
    /// Two work arrays of `work_cap` rectangles (two words each) for the subtraction.
    pub work: Addr,
    /// Rectangles per work array.
    pub work_cap: u32,
    /// Per owner (node id), the first entry that may still be on its list.
    pub cursors: Addr,
    /// Owners the cursor table has room for.
    pub owners: u32,
}

fn pack(r: Rect) -> (u32, u32) {
    (r.x0 | r.x1 << 16, r.y0 | r.y1 << 16)
}

fn unpack(xs: u32, ys: u32) -> Rect {
    Rect::new(xs & 0xFFFF, ys & 0xFFFF, xs >> 16, ys >> 16)
}

impl Jobs {
    /// Words the lists take at `base` (count and entries).
    pub const fn words(cap: u32) -> u32 {
        1 + cap * ENTRY
    }

    /// Empties every list.
    pub fn clear<M: Machine>(&self, m: &mut M) {
        m.write(self.base, 0);
        for o in 0..self.owners {
            m.write(self.cursors + o, 0);
        }
    }

    /// Entries listed (handed-out ones included).
    pub fn len<M: Machine>(&self, m: &mut M) -> u32 {
        m.read(self.base)
    }

    /// Entry `i`: its owner and rectangle.
    pub fn entry<M: Machine>(&self, m: &mut M, i: u32) -> (u32, Rect) {
        let e = self.base + 1 + i * ENTRY;
        let owner = m.read(e);
        let r = unpack(m.read(e + 1), m.read(e + 2));
        (owner, r)
    }

    fn set<M: Machine>(&self, m: &mut M, i: u32, owner: u32, r: Rect) {
        let e = self.base + 1 + i * ENTRY;
        let (xs, ys) = pack(r);
        m.write(e, owner);
        m.write(e + 1, xs);
        m.write(e + 2, ys);
    }

    fn work_at(&self, which: u32, i: u32) -> Addr {
        self.work + (which * self.work_cap + i) * 2
    }

    /// `add_to_node_list`: adds the part of `r` not already on a list to `owner`'s list,
    /// in strips at most `max_width` wide. Returns the pixels added. On [`Full`] the
    /// lists may hold part of `r`; the caller gives the frame up.
    pub fn add<M: Machine>(
        &self,
        m: &mut M,
        owner: u32,
        r: Rect,
        max_width: u32,
    ) -> Result<u64, Full> {
        m.charge(Overhead::Call);
        if r.is_empty() {
            return Ok(0);
        }
        // Pieces of `r` still to place, in work array `cur`.
        let mut cur = 0u32;
        let mut n = 1u32;
        let (xs, ys) = pack(r);
        m.write(self.work_at(0, 0), xs);
        m.write(self.work_at(0, 0) + 1, ys);
        let listed = self.len(m);
        let mut out = [Rect::new(1, 1, 0, 0); 4];
        for j in 0..listed {
            m.charge(Overhead::LoopIteration);
            let (_, e) = self.entry(m, j);
            let next = 1 - cur;
            let mut k = 0u32;
            for i in 0..n {
                m.charge(Overhead::LoopIteration);
                let a = self.work_at(cur, i);
                let p = unpack(m.read(a), m.read(a + 1));
                m.charge(Overhead::Branch);
                let pieces = subtract(p, e, &mut out);
                for q in &out[..pieces] {
                    if k >= self.work_cap {
                        return Err(Full);
                    }
                    let (qx, qy) = pack(*q);
                    let b = self.work_at(next, k);
                    m.write(b, qx);
                    m.write(b + 1, qy);
                    k += 1;
                }
            }
            cur = next;
            n = k;
            if n == 0 {
                return Ok(0);
            }
        }
        let mut added = 0u64;
        let mut count = listed;
        let max_width = max_width.max(1);
        for i in 0..n {
            m.charge(Overhead::LoopIteration);
            let a = self.work_at(cur, i);
            let p = unpack(m.read(a), m.read(a + 1));
            added += p.area();
            let mut x = p.x0;
            while x <= p.x1 {
                m.charge(Overhead::LoopIteration);
                if count >= self.cap {
                    m.write(self.base, count);
                    return Err(Full);
                }
                let x1 = p.x1.min(x.saturating_add(max_width - 1));
                self.set(m, count, owner, Rect::new(x, p.y0, x1, p.y1));
                count += 1;
                if x1 == u32::MAX {
                    break;
                }
                x = x1 + 1;
            }
        }
        m.write(self.base, count);
        Ok(added)
    }

    /// `pixalloc2`: the next block of `owner`'s list, at most `max_pixels` (whole rows
    /// of its first rectangle), cut off the list; `None` when the list is empty.
    pub fn take<M: Machine>(&self, m: &mut M, owner: u32, max_pixels: u32) -> Option<Rect> {
        m.charge(Overhead::Call);
        let len = self.len(m);
        let cursor = if owner < self.owners {
            m.read(self.cursors + owner)
        } else {
            0
        };
        for i in cursor..len {
            m.charge(Overhead::LoopIteration);
            let (o, r) = self.entry(m, i);
            if o != owner || r.is_empty() {
                continue;
            }
            if owner < self.owners {
                m.write(self.cursors + owner, i);
            }
            let width = r.x1 - r.x0 + 1;
            let rows = (max_pixels.max(1) / width).max(1);
            let y1 = r.y1.min(r.y0.saturating_add(rows - 1));
            let block = Rect::new(r.x0, r.y0, r.x1, y1);
            if y1 >= r.y1 {
                self.set(m, i, DONE, r);
            } else {
                self.set(m, i, owner, Rect::new(r.x0, y1 + 1, r.x1, r.y1));
            }
            return Some(block);
        }
        if owner < self.owners {
            m.write(self.cursors + owner, len);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::collections::BTreeSet;

    /// Flat test memory from address 0 (`c40::testing`).
    type Flat = c40::testing::FlatMachine;

    fn jobs(cap: u32, work_cap: u32) -> (Flat, Jobs) {
        let j = Jobs {
            base: 0,
            cap,
            work: Jobs::words(cap),
            work_cap,
            cursors: Jobs::words(cap) + 4 * work_cap,
            owners: 8,
        };
        let words = (j.cursors + j.owners) as usize;
        (Flat::new(0, words), j)
    }

    /// A small deterministic generator (xorshift).
    struct Xs(u64);
    impl Xs {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn below(&mut self, n: u32) -> u32 {
            (self.next() % n as u64) as u32
        }
    }

    fn pixels(r: &Rect) -> impl Iterator<Item = (u32, u32)> + '_ {
        (r.y0..=r.y1).flat_map(move |y| (r.x0..=r.x1).map(move |x| (x, y)))
    }

    #[test]
    fn subtraction_leaves_exactly_the_pixels_outside() {
        let mut g = Xs(0x1234_5678);
        for _ in 0..2000 {
            let mk = |g: &mut Xs| {
                let (x0, y0) = (g.below(12), g.below(12));
                Rect::new(x0, y0, x0 + g.below(8), y0 + g.below(8))
            };
            let (a, b) = (mk(&mut g), mk(&mut g));
            let mut out = [Rect::new(1, 1, 0, 0); 4];
            let n = subtract(a, b, &mut out);
            let want: BTreeSet<_> = pixels(&a)
                .filter(|p| !pixels(&b).any(|q| q == *p))
                .collect();
            let mut got = BTreeSet::new();
            for r in &out[..n] {
                assert!(!r.is_empty());
                for p in pixels(r) {
                    assert!(got.insert(p), "pieces overlap: {a:?} \\ {b:?}");
                }
            }
            assert_eq!(got, want, "{a:?} \\ {b:?}");
        }
    }

    #[test]
    fn merging_random_rectangles_tags_each_pixel_once() {
        let mut g = Xs(0x9E37_79B9_7F4A_7C15);
        for round in 0..200 {
            let (w, h) = (1 + g.below(64), 1 + g.below(48));
            let (mut m, j) = jobs(4096, 1024);
            j.clear(&mut m);
            let max_width = 1 + g.below(40);
            let mut want = BTreeSet::new();
            let mut total = 0u64;
            for _ in 0..(1 + g.below(30)) {
                let (x0, y0) = (g.below(w), g.below(h));
                let r = Rect::new(x0, y0, x0 + g.below(w), y0 + g.below(h));
                let r = r.clamp(w, h).unwrap();
                want.extend(pixels(&r));
                let owner = 1 + g.below(3);
                total += j.add(&mut m, owner, r, max_width).unwrap();
            }
            // Every pixel of the union on exactly one list entry.
            let mut got = BTreeSet::new();
            for i in 0..j.len(&mut m) {
                let (o, r) = j.entry(&mut m, i);
                assert!((1..=3).contains(&o));
                assert!(r.x1 - r.x0 < max_width, "strips at most the block width");
                for p in pixels(&r) {
                    assert!(got.insert(p), "round {round}: pixel {p:?} tagged twice");
                }
            }
            assert_eq!(got, want, "round {round}");
            assert_eq!(total, want.len() as u64);
            // Handing out: every pixel once, blocks of whole rows within the limit.
            let max_pixels = max_width + g.below(100);
            let mut handed = BTreeSet::new();
            for owner in 1..=3 {
                while let Some(b) = j.take(&mut m, owner, max_pixels) {
                    assert!(b.area() <= max_pixels as u64 || b.y0 == b.y1);
                    for p in pixels(&b) {
                        assert!(handed.insert(p));
                    }
                }
            }
            assert_eq!(handed, want, "round {round}: handed out");
        }
    }

    #[test]
    fn a_frame_too_large_for_the_lists_is_reported() {
        let (mut m, j) = jobs(4, 64);
        j.clear(&mut m);
        let mut failed = false;
        for k in 0..10 {
            if j.add(&mut m, 1, Rect::new(k * 3, 0, k * 3 + 1, 5), 100)
                .is_err()
            {
                failed = true;
                break;
            }
        }
        assert!(failed);
    }
}
