//! The Kay–Kajiya slab hierarchy, built in emulated memory as MTV builds it
//! (`bound.c`: `BuildBoundingSlabs`, `SortAndSplit`, `FindAxis`; anchors §1.4).
//!
//! # The build
//! * The object addresses are copied into a work array in the arena's scratch space
//!   (MTV's `Prims[]`) and sorted by object id, so that the tree depends on the set of
//!   objects only, not on the order a node received them in (the thesis's nodes get
//!   their permanent objects in whatever order the root sends them).
//! * `SortAndSplit(first, last)` chooses an axis with `FindAxis`, sorts the range by
//!   slab centre `o_dmin + o_dmax` on that axis, and either makes one composite of the
//!   range (at most `BUNCHINGFACTOR` = 4 entries), appended to the work array, or splits
//!   it at the median `(first + last)/2` and recurses on both halves.
//! * `BuildBoundingSlabs` repeats that over the composites the previous pass appended,
//!   until a pass makes a single composite: the root. The tree is built bottom-up, level
//!   by level, with fan-out ≤ 4.
//!
//! # FindAxis's quirk, reproduced
//! MTV's `FindAxis` tracks the range's minimum and maximum per axis, but its maximum test
//! compares the object's **minimum** with the running maximum and then stores the
//! object's **maximum**: `if (o_dmin[j] > maxs[j]) maxs[j] = o_dmax[j]`. The "extent"
//! it compares is therefore not the range's true extent, and the axis it picks can
//! differ from the longest one. The port keeps this so that its trees are MTV's trees.
//!
//! # Sorting
//! MTV sorts with `qsort`, which is not stable: equal slab centres could come out in any
//! order. Here the sort is a stable bottom-up merge sort in emulated memory, and equal
//! centres are ordered by object id (a composite's id word holds the smallest id below
//! it), so the result depends on the objects alone.
//!
//! # Links
//! Child links are offsets from the arena base ([`Hierarchy::base`]), and every
//! composite is allocated after its children, so a child's offset is always below its
//! parent's: the traversal checks that, which also rules out cycles in corrupt data.

use crate::arena::Arena;
use crate::error::Error;
use crate::footprint;
use crate::layout::{self, at, composite, obj, Kind, BUNCHING_FACTOR, NSLABS};
use crate::objects::MAX;
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::{Machine, Scalar};
use core::cmp::Ordering;

/// A hierarchy in memory: the base its links are relative to, and its root composite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Hierarchy {
    /// Base address of the arena it was built in (links are offsets from here).
    pub base: Addr,
    /// Offset of the root composite from `base`.
    pub root: u32,
}

impl Hierarchy {
    /// Address of the root composite.
    pub const fn root_addr(&self) -> Addr {
        self.base.wrapping_add(self.root)
    }

    /// The same hierarchy after its arena's words were copied to `base` (a remote
    /// node's permanent memory received into this node's cache).
    pub const fn relocated(&self, base: Addr) -> Hierarchy {
        Hierarchy {
            base,
            root: self.root,
        }
    }
}

struct Build {
    base: Addr,
    /// Work array: entries (absolute addresses), MTV's `Prims[]`.
    prims: Addr,
    /// Entries in use.
    nprims: u32,
    /// Entries the work array holds.
    cap: u32,
    /// Merge buffer.
    buf: Addr,
    root: Addr,
}

/// Builds the hierarchy over the `count` object addresses stored at `list` (one word
/// each) in `arena`, where the objects must already be. The composites are permanent
/// records of the arena; the work arrays are scratch, given back before returning.
pub fn build<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    list: Addr,
    count: u32,
) -> Result<Hierarchy, Error> {
    build_with::<S, M>(m, arena, count, |m, i| m.read(at(list, i)))
}

/// [`build`] over a host slice of object addresses.
pub fn build_from_slice<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    objects: &[Addr],
) -> Result<Hierarchy, Error> {
    let count = u32::try_from(objects.len()).map_err(|_| {
        Error::OutOfMemory(crate::arena::ArenaError {
            needed: u32::MAX,
            available: arena.available(),
        })
    })?;
    build_with::<S, M>(m, arena, count, |_, i| objects[i as usize])
}

fn build_with<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    count: u32,
    mut object: impl FnMut(&mut M, u32) -> Addr,
) -> Result<Hierarchy, Error> {
    let w = layout::w::<S>();
    let n = count as u64;
    let (composites, words) = footprint::hierarchy_words(n, w);
    let scratch = footprint::build_scratch_words(n, w);
    // Refuse up front if the build cannot finish (the PC side can ask
    // `footprint` first; this is the node's own check).
    let need = words + scratch;
    if need > arena.available() as u64 {
        return Err(Error::OutOfMemory(crate::arena::ArenaError {
            needed: u32::try_from(need).unwrap_or(u32::MAX),
            available: arena.available(),
        }));
    }
    let mark = arena.scratch_mark();
    // `need` fits in the arena, so these fit in u32.
    let cap = (n + composites) as u32;
    let prims = arena.alloc_scratch(cap)?;
    let buf = arena.alloc_scratch(count.max(1))?;
    let mut b = Build {
        base: arena.base(),
        prims,
        nprims: count,
        cap,
        buf,
        root: 0,
    };
    let result = (|| {
        for i in 0..count {
            m.charge(Overhead::LoopIteration);
            let addr = object(m, i);
            if !arena.holds(addr) {
                return Err(Error::OutsideArena { addr });
            }
            let kind = m.read(at(addr, obj::KIND));
            if !matches!(
                Kind::from_word(kind),
                Some(Kind::Sphere | Kind::Polygon | Kind::Cone | Kind::Patch)
            ) {
                return Err(Error::BadRecord {
                    addr,
                    word: kind,
                    what: "not a primitive kind",
                });
            }
            if m.read(at(addr, obj::ID)) == 0 {
                return Err(Error::BadRecord {
                    addr,
                    word: 0,
                    what: "object id 0",
                });
            }
            m.write(at(prims, i), addr);
        }
        // Order by id first: the tree must not depend on the order of the list.
        merge_sort(m, prims, buf, count, |m, a, b| {
            m.charge(Overhead::RtSortCompare);
            m.read(at(a, obj::ID)) < m.read(at(b, obj::ID))
        });
        // BuildBoundingSlabs: pass after pass over the entries the last pass appended.
        let (mut low, mut high) = (0u32, count);
        while !sort_and_split::<S, M>(m, arena, &mut b, low, high)? {
            low = high;
            high = b.nprims;
        }
        Ok(())
    })();
    arena.release_scratch(mark);
    result?;
    Ok(Hierarchy {
        base: b.base,
        root: b.root.wrapping_sub(b.base),
    })
}

/// `FindAxis(first, last)` with MTV's compare-min/store-max quirk (module docs).
fn find_axis<S: Scalar, M: Machine>(m: &mut M, b: &Build, first: u32, last: u32) -> u32 {
    let mut mins = [S::from_f64(MAX); NSLABS];
    let mut maxs = [S::from_f64(-MAX); NSLABS];
    for i in first..last {
        m.charge(Overhead::RtFindAxisObject);
        let addr = m.read(at(b.prims, i));
        let radius = layout::slab_source::<S, M>(m, addr);
        for j in 0..NSLABS {
            let [lo, hi] = layout::slab(m, addr, radius, j as u32);
            if lo < mins[j] {
                mins[j] = lo;
            }
            // The quirk: compare the minimum, store the maximum.
            if lo > maxs[j] {
                maxs[j] = hi;
            }
        }
    }
    let mut which = None;
    let mut d = S::from_f64(-MAX);
    for (i, (hi, lo)) in maxs.iter().zip(mins.iter()).enumerate() {
        let e = *hi - *lo;
        if e > d {
            d = e;
            which = Some(i as u32);
        }
    }
    // MTV reports an error and goes on with -1; no axis wins only for NaN extents.
    which.unwrap_or(0)
}

/// The sort key of an entry: `o_dmin + o_dmax` on `axis` (MTV `compslabs`), ties by id.
fn key_less<S: Scalar, M: Machine>(m: &mut M, axis: u32, a: Addr, b: Addr) -> bool {
    m.charge(Overhead::RtSortCompare);
    let ka = {
        let r = layout::slab_source::<S, M>(m, a);
        let [lo, hi] = layout::slab(m, a, r, axis);
        lo + hi
    };
    let kb = {
        let r = layout::slab_source::<S, M>(m, b);
        let [lo, hi] = layout::slab(m, b, r, axis);
        lo + hi
    };
    match ka.partial_cmp(&kb) {
        Some(Ordering::Less) => true,
        Some(Ordering::Greater) => false,
        _ => m.read(at(a, obj::ID)) < m.read(at(b, obj::ID)),
    }
}

/// `SortAndSplit(first, last)`: true when the range became a single composite.
fn sort_and_split<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    b: &mut Build,
    first: u32,
    last: u32,
) -> Result<bool, Error> {
    m.charge(Overhead::RtSplit);
    let axis = find_axis::<S, M>(m, b, first, last);
    let size = last - first;
    merge_sort(m, at(b.prims, first), b.buf, size, |m, x, y| {
        key_less::<S, M>(m, axis, x, y)
    });
    if size <= BUNCHING_FACTOR {
        let cp = make_composite::<S, M>(m, arena, b, first, size)?;
        if b.nprims >= b.cap {
            // Cannot happen: the work array is sized by `footprint::hierarchy_words`.
            return Err(Error::BadRecord {
                addr: cp,
                word: b.nprims,
                what: "hierarchy work array full",
            });
        }
        m.write(at(b.prims, b.nprims), cp);
        b.nprims += 1;
        b.root = cp;
        Ok(true)
    } else {
        let mid = ((first as u64 + last as u64) / 2) as u32;
        sort_and_split::<S, M>(m, arena, b, first, mid)?;
        sort_and_split::<S, M>(m, arena, b, mid, last)?;
        Ok(false)
    }
}

/// A composite over entries `first .. first + size` of the work array.
fn make_composite<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    b: &Build,
    first: u32,
    size: u32,
) -> Result<Addr, Error> {
    let w = layout::w::<S>();
    let cp = arena.alloc(composite::words(w, size))?;
    m.charge(Overhead::RtBuildComposite);
    let mut ext = [[S::from_f64(MAX), S::from_f64(-MAX)]; NSLABS];
    let mut min_id = u32::MAX;
    for i in 0..size {
        m.charge(Overhead::RtBuildChild);
        let child = m.read(at(b.prims, first + i));
        m.write(at(cp, composite::child(w, i)), child.wrapping_sub(b.base));
        min_id = min_id.min(m.read(at(child, obj::ID)));
        let radius = layout::slab_source::<S, M>(m, child);
        for (axis, e) in ext.iter_mut().enumerate() {
            let [lo, hi] = layout::slab(m, child, radius, axis as u32);
            if lo < e[0] {
                e[0] = lo;
            }
            if hi > e[1] {
                e[1] = hi;
            }
        }
    }
    m.write(at(cp, obj::KIND), Kind::Composite as u32);
    m.write(at(cp, obj::ID), if size == 0 { 0 } else { min_id });
    m.write(at(cp, obj::COUNT), size);
    for (axis, e) in ext.iter().enumerate() {
        m.store(at(cp, obj::extent(w, axis as u32, 0)), e[0]);
        m.store(at(cp, obj::extent(w, axis as u32, 1)), e[1]);
    }
    Ok(cp)
}

/// Stable bottom-up merge sort of the `n` words at `arr` (using `n` words at `buf`),
/// by `less`. Each comparison and each word moved is charged.
fn merge_sort<M: Machine>(
    m: &mut M,
    arr: Addr,
    buf: Addr,
    n: u32,
    mut less: impl FnMut(&mut M, Addr, Addr) -> bool,
) {
    if n < 2 {
        return;
    }
    let (mut src, mut dst) = (arr, buf);
    let mut width = 1u32;
    while width < n {
        let mut lo = 0u32;
        while lo < n {
            let mid = lo.saturating_add(width).min(n);
            let hi = lo.saturating_add(width.saturating_mul(2)).min(n);
            let (mut i, mut j, mut k) = (lo, mid, lo);
            while k < hi {
                m.charge(Overhead::RtSortMove);
                // Take from the right run only when it is strictly smaller: stable.
                let take_right = if i >= mid {
                    true
                } else if j >= hi {
                    false
                } else {
                    let (a, b) = (m.read(at(src, i)), m.read(at(src, j)));
                    less(m, b, a)
                };
                let v = if take_right {
                    j += 1;
                    m.read(at(src, j - 1))
                } else {
                    i += 1;
                    m.read(at(src, i - 1))
                };
                m.write(at(dst, k), v);
                k += 1;
            }
            lo = hi;
        }
        core::mem::swap(&mut src, &mut dst);
        width = width.saturating_mul(2);
    }
    if src != arr {
        for i in 0..n {
            m.charge(Overhead::RtSortMove);
            let v = m.read(at(src, i));
            m.write(at(arr, i), v);
        }
    }
}

/// What [`check`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct HierarchyInfo {
    /// Composites reached.
    pub composites: u32,
    /// Primitives reached (an object reached twice counts twice).
    pub primitives: u32,
    /// Levels of composites on the longest path (1 for a root over primitives).
    pub depth: u32,
}

/// Deepest hierarchy [`check`] follows (MTV's trees over 2^32 objects are 17 deep).
pub const CHECK_DEPTH_LIMIT: usize = 48;

/// Walks the hierarchy and checks it: every record a known kind, composites with at
/// most `BUNCHINGFACTOR` children linked below themselves, and every child's extents
/// inside its parent's. `visit(addr, id)` is called for each primitive reached.
pub fn check<S: Scalar, M: Machine>(
    m: &mut M,
    h: &Hierarchy,
    mut visit: impl FnMut(Addr, u32),
) -> Result<HierarchyInfo, Error> {
    let w = layout::w::<S>();
    let mut info = HierarchyInfo::default();
    // Explicit stack of (record, depth, next child).
    let mut stack = [(0u32, 0u32, 0u32); CHECK_DEPTH_LIMIT];
    let root = h.root_addr();
    if Kind::from_word(m.read(at(root, obj::KIND))) != Some(Kind::Composite) {
        return Err(Error::BadRecord {
            addr: root,
            word: m.read(at(root, obj::KIND)),
            what: "the root is not a composite",
        });
    }
    stack[0] = (root, 1, 0);
    let mut sp = 1usize;
    info.composites = 1;
    info.depth = 1;
    while sp > 0 {
        let (parent, depth, next) = stack[sp - 1];
        let count = m.read(at(parent, obj::COUNT));
        if count > BUNCHING_FACTOR {
            return Err(Error::BadRecord {
                addr: parent,
                word: count,
                what: "composite with more than BUNCHINGFACTOR children",
            });
        }
        if next >= count {
            sp -= 1;
            continue;
        }
        stack[sp - 1].2 += 1;
        let off = m.read(at(parent, composite::child(w, next)));
        if off >= parent.wrapping_sub(h.base) {
            return Err(Error::BadRecord {
                addr: parent,
                word: off,
                what: "child link not below its parent",
            });
        }
        let child = h.base.wrapping_add(off);
        let radius = layout::slab_source::<S, M>(m, child);
        for axis in 0..NSLABS as u32 {
            let (plo, phi): (S, S) = (
                m.load(at(parent, obj::extent(w, axis, 0))),
                m.load(at(parent, obj::extent(w, axis, 1))),
            );
            let [clo, chi] = layout::slab(m, child, radius, axis);
            if clo < plo || chi > phi {
                return Err(Error::BadRecord {
                    addr: child,
                    word: axis,
                    what: "child extents outside the parent's",
                });
            }
        }
        let kind = m.read(at(child, obj::KIND));
        match Kind::from_word(kind) {
            Some(Kind::Composite) => {
                if sp >= CHECK_DEPTH_LIMIT {
                    return Err(Error::BadRecord {
                        addr: child,
                        word: depth + 1,
                        what: "hierarchy deeper than the check follows",
                    });
                }
                info.composites += 1;
                info.depth = info.depth.max(depth + 1);
                stack[sp] = (child, depth + 1, 0);
                sp += 1;
            }
            Some(_) => {
                info.primitives += 1;
                visit(child, m.read(at(child, obj::ID)));
            }
            None => {
                return Err(Error::BadRecord {
                    addr: child,
                    word: kind,
                    what: "unknown object kind",
                })
            }
        }
    }
    Ok(info)
}
