//! The page-granular virtual memory: a remote node's hierarchy fetched a *page* at a
//! time, next to the thesis's whole-memory transfers (`docs/raytrace-firmware.md`,
//! "Virtual memory").
//!
//! The thesis's virtual memory (§4.4.2) sends "the entire permanent memory of the remote
//! node" on a request and empties the cache when it is full; it cannot work once one
//! remote memory is larger than the cache. Its related work had the finer grains: Priol
//! and Badouel request "the next region of memory required", Green, Paddon and Lewis
//! single objects into an LRU cache (thesis §4.3.3–4.3.4). Here the grain is the top of
//! a subtree of the owner's hierarchy:
//!
//! * A **page** starts at a composite of the owner's hierarchy. Its records are taken
//!   breadth-first up to a word budget: a composite is *expanded* (sent as itself, with
//!   every child in the page) only when all its children fit; a composite that is not
//!   expanded goes as a **stand-in** ([`stand_in`]): a [`Kind::Remote`] record with the
//!   composite's extents, the owner, the composite's offset in the owner's arena, and a
//!   *resident* pair (the local hierarchy of its page once fetched, base 0 while
//!   absent). Primitives always go whole (the budget must hold a composite with four of
//!   the largest records, [`min_budget`]).
//! * **Links inside a page are page-relative offsets**, children below their parents as
//!   the traversal checks: the page is laid out in reverse breadth-first order, so its
//!   root is its last record.
//! * The search ([`crate::tracer`]) asks a [`Pager`] when it pops a stand-in: the node
//!   answers with the page's hierarchy (fetching it first if it is not resident), and the
//!   search goes on from the page's root with the key the stand-in was popped with (the
//!   stand-in's extents are the composite's, so that key is the one the composite would
//!   have had). Records are copied word for word, so a ray meets the same `t`s and ids as
//!   in the owner's memory: the nearest hit, and a pixel, do not depend on which pages
//!   are cached.
//! * The node keeps the pages in **slots** ([`Slots`]) and evicts the least recently
//!   entered page when none is free, never one the current search has entered
//!   ([`Pager::search_begins`] starts a search); evicting a page resets the word that
//!   links to it and evicts the pages reached through it, so no stand-in keeps the base
//!   of a reused slot.
//!
//! [`NoPager`] is the thesis's whole-memory virtual memory: a stand-in means "this
//! space's memory is not here" ([`Error::NeedSpace`]), and the node fetches the whole
//! memory and traces the pixel again.

use crate::bvh::Hierarchy;
use crate::error::Error;
use crate::layout::{self, at, composite, obj, Kind, BUNCHING_FACTOR};
use crate::objects::record_words;
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::{Machine, Scalar};

/// The offset a request gives for "the owner's root" (the top-level stand-in of a remote
/// space knows the space's bounds, from its BV, but not where its root is).
pub const ROOT: u32 = 0xFFFF_FFFF;

/// The largest page budget, in words: it bounds the page builder's record table
/// ([`MAX_PAGE_RECORDS`]).
pub const MAX_PAGE_WORDS: u32 = 8192;

/// Records a page can hold: [`MAX_PAGE_WORDS`] over the smallest record there is (a
/// sphere, 8 words with single-word scalars).
pub const MAX_PAGE_RECORDS: usize = (MAX_PAGE_WORDS / 8) as usize;

/// A page stand-in: the common header (kind [`Kind::Remote`], id and surface words both
/// the owner node, as in the top-level stand-ins of `store_remote`; the composite's
/// extents), then three words.
pub mod stand_in {
    /// The offset, in the owner's arena, of the composite the stand-in is for.
    pub const fn remote(w: u32) -> u32 {
        super::obj::header(w)
    }
    /// The local base of the page once it is here (0: not resident).
    pub const fn base(w: u32) -> u32 {
        super::obj::header(w) + 1
    }
    /// The page's root offset from that base.
    pub const fn root(w: u32) -> u32 {
        super::obj::header(w) + 2
    }
    /// Words of a stand-in.
    pub const fn words(w: u32) -> u32 {
        super::obj::header(w) + 3
    }
}

/// The smallest budget that holds a page of every composite: a composite with
/// [`BUNCHING_FACTOR`] children, each the larger of a stand-in and `largest_record` (the
/// scene's largest primitive record, [`crate::footprint::object_words`]).
pub const fn min_budget(w: u32, largest_record: u32) -> u32 {
    let child = if largest_record > stand_in::words(w) {
        largest_record
    } else {
        stand_in::words(w)
    };
    composite::words(w, BUNCHING_FACTOR) + BUNCHING_FACTOR * child
}

/// Called by the search when it pops a [`Kind::Remote`] record.
pub trait Pager<M: Machine> {
    /// A search begins: the pages it enters from now on are in use until the next one
    /// begins ([`Slots::claim`] never evicts them). Nothing for whole memories.
    #[inline(always)]
    fn search_begins(&mut self, _m: &mut M) {}
    /// The hierarchy of what the stand-in at `stand_in` stands for, in memory now
    /// (fetched first if need be), or an error: [`Error::NeedSpace`] when the pixel must
    /// be traced again (the records the search holds are gone).
    fn page(&mut self, m: &mut M, stand_in: Addr) -> Result<Hierarchy, Error>;
}

/// The thesis's whole-memory virtual memory: a stand-in is a space whose memory is not
/// here; the node fetches all of it and traces the pixel again.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoPager;

impl<M: Machine> Pager<M> for NoPager {
    #[inline(always)]
    fn page(&mut self, m: &mut M, stand_in: Addr) -> Result<Hierarchy, Error> {
        let space = m.read(at(stand_in, obj::ID));
        let owner = m.read(at(stand_in, obj::SURFACE));
        Err(Error::NeedSpace { space, owner })
    }
}

/// A page built by [`build_page`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Page {
    /// Its words.
    pub words: u32,
    /// Its root's offset from the page's first word.
    pub root: u32,
    /// Records in it.
    pub records: u32,
    /// Stand-ins among them.
    pub stand_ins: u32,
}

/// How a record goes into a page.
#[derive(Clone, Copy, PartialEq, Eq)]
enum As {
    /// A primitive, copied.
    Record,
    /// A composite, as a stand-in.
    StandIn,
    /// A composite with all its children in the page.
    Expanded,
}

/// The page builder's table (host locals, as the traversal's heap: scratch that lives
/// for one request and never leaves the node).
struct Table {
    off: [u32; MAX_PAGE_RECORDS],
    words: [u32; MAX_PAGE_RECORDS],
    first: [u32; MAX_PAGE_RECORDS],
    how: [As; MAX_PAGE_RECORDS],
    n: usize,
}

/// Builds the page of the hierarchy `own` (its permanent records in the `used` words
/// from `own.base`) that starts at the composite at offset `offset` ([`ROOT`]: the
/// root), within `budget` words, into the words from `out` (at least `budget` of them),
/// with the stand-ins naming `owner`. Nothing here trusts the request or the records:
/// an offset that is not a composite of the arena, or a malformed record, is an
/// [`Error::BadPageRequest`]; a budget that cannot hold the composite with its children
/// is [`Error::PageTooSmall`].
#[allow(clippy::too_many_arguments)]
pub fn build_page<S: Scalar, M: Machine>(
    m: &mut M,
    own: &Hierarchy,
    used: u32,
    offset: u32,
    budget: u32,
    owner: u32,
    out: Addr,
) -> Result<Page, Error> {
    let w = layout::w::<S>();
    m.charge(Overhead::Call);
    let top = if offset == ROOT { own.root } else { offset };
    let bad = |what| Error::BadPageRequest { offset: top, what };
    if budget > MAX_PAGE_WORDS {
        return Err(bad("page request: page budget larger than MAX_PAGE_WORDS"));
    }
    if top >= used || used - top < composite::words(w, 0) {
        return Err(bad(
            "page request: offset outside the owner's permanent memory",
        ));
    }
    if m.read(at(own.base, top + obj::KIND)) != Kind::Composite as u32 {
        return Err(bad("page request: the record there is not a composite"));
    }
    let mut t = Table {
        off: [0; MAX_PAGE_RECORDS],
        words: [0; MAX_PAGE_RECORDS],
        first: [0; MAX_PAGE_RECORDS],
        how: [As::StandIn; MAX_PAGE_RECORDS],
        n: 1,
    };
    t.off[0] = top;
    t.words[0] = 0;
    let mut total = 0u32;
    // Breadth-first: entry k's children are appended when k is expanded, so the table
    // is in breadth-first order, the page's root first.
    let mut k = 0;
    while k < t.n {
        m.charge(Overhead::LoopIteration);
        if t.how[k] != As::StandIn {
            k += 1;
            continue;
        }
        let parent = t.off[k];
        let addr = at(own.base, parent);
        let count = m.read(at(addr, obj::COUNT));
        if count > BUNCHING_FACTOR || used - parent < composite::words(w, count) {
            return Err(bad("page request: composite with a bad child count"));
        }
        // The words the expansion adds: the composite itself instead of its stand-in,
        // and its children (primitives whole, composites as stand-ins).
        let mut add = composite::words(w, count);
        let mut kids = [(0u32, 0u32, As::Record); BUNCHING_FACTOR as usize];
        for (i, kid) in kids.iter_mut().enumerate().take(count as usize) {
            m.charge(Overhead::LoopIteration);
            let c = m.read(at(addr, composite::child(w, i as u32)));
            if c >= parent {
                return Err(bad("page request: child link not below its parent"));
            }
            let caddr = at(own.base, c);
            let (words, how) = if m.read(at(caddr, obj::KIND)) == Kind::Composite as u32 {
                (stand_in::words(w), As::StandIn)
            } else {
                let words = record_words::<S, M>(m, caddr)
                    .map_err(|_| bad("page request: a child is not a record"))?;
                (words, As::Record)
            };
            if words > used - c {
                return Err(bad(
                    "page request: a child record runs past the permanent memory",
                ));
            }
            *kid = (c, words, how);
            add = add.saturating_add(words);
        }
        let add = add.saturating_sub(t.words[k]);
        if total.saturating_add(add) > budget || t.n + count as usize > MAX_PAGE_RECORDS {
            if k == 0 {
                return Err(Error::PageTooSmall {
                    offset: top,
                    needed: add,
                    budget,
                });
            }
            k += 1;
            continue;
        }
        total += add;
        t.how[k] = As::Expanded;
        t.words[k] = composite::words(w, count);
        t.first[k] = t.n as u32;
        for &(c, words, how) in kids.iter().take(count as usize) {
            let j = t.n;
            t.off[j] = c;
            t.words[j] = words;
            t.how[j] = how;
            t.n += 1;
        }
        k += 1;
    }
    // Reverse breadth-first layout: entry k at `pos[k]`, the last entry first, so every
    // child (appended after its parent) lies below it.
    let mut pos = [0u32; MAX_PAGE_RECORDS];
    let mut p = 0u32;
    for j in (0..t.n).rev() {
        pos[j] = p;
        p += t.words[j];
    }
    let mut stand_ins = 0;
    for j in 0..t.n {
        m.charge(Overhead::LoopIteration);
        let src = at(own.base, t.off[j]);
        let dst = at(out, pos[j]);
        match t.how[j] {
            As::Record => {
                for i in 0..t.words[j] {
                    let v = m.read(at(src, i));
                    m.write(at(dst, i), v);
                }
            }
            As::Expanded => {
                for i in 0..obj::header(w) {
                    let v = m.read(at(src, i));
                    m.write(at(dst, i), v);
                }
                let count = t.words[j] - obj::header(w);
                for i in 0..count {
                    let child = t.first[j] + i;
                    m.write(at(dst, composite::child(w, i)), pos[child as usize]);
                }
            }
            As::StandIn => {
                stand_ins += 1;
                m.write(at(dst, obj::KIND), Kind::Remote as u32);
                m.write(at(dst, obj::ID), owner);
                m.write(at(dst, obj::SURFACE), owner);
                for i in obj::EXTENTS..obj::header(w) {
                    let v = m.read(at(src, i));
                    m.write(at(dst, i), v);
                }
                m.write(at(dst, stand_in::remote(w)), t.off[j]);
                m.write(at(dst, stand_in::base(w)), 0);
                m.write(at(dst, stand_in::root(w)), 0);
            }
        }
    }
    Ok(Page {
        words: p,
        root: pos[0],
        records: t.n as u32,
        stand_ins,
    })
}

/// A slot's header: the words before its page ([`Slots`]).
pub mod slot {
    /// [`FREE`], [`USED`] or [`DYING`] (only while [`super::Slots::evict`] runs).
    pub const STATE: u32 = 0;
    /// The word that says the page is resident, set to 0 when it is evicted: the
    /// resident-base word of the stand-in it was fetched for, or the state word of the
    /// owner's cache-table entry for a root page (0 is `CACHE_EMPTY` there).
    pub const LINK: u32 = 1;
    /// The slot holding [`LINK`] (0: the link is outside the cache).
    pub const UP: u32 = 2;
    /// The search that last entered the page ([`super::Slots::touch`]).
    pub const STAMP: u32 = 3;
    /// Words before the page.
    pub const HEADER: u32 = 4;
    /// [`STATE`]: no page (evicted; reused before a new slot is made below `end`).
    pub const FREE: u32 = 0;
    /// [`STATE`]: a resident page.
    pub const USED: u32 = 1;
    /// [`STATE`]: being evicted.
    pub const DYING: u32 = 2;
}

/// The cache of resident pages: slots of [`slot::HEADER`] + budget words laid out from
/// `base`; the slots below `top` exist, those up to `end` may be made. Pages link to
/// each other (a stand-in in one page holds the resident base of another), so a page
/// is evicted together with every page reached through it, and the word that links to
/// it is reset: no resident base ever points at a reused slot (`docs/raytrace-firmware.md`,
/// "Virtual memory").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slots {
    /// The first slot.
    pub base: Addr,
    /// One past the last slot made.
    pub top: Addr,
    /// One past the last word the cache may use.
    pub end: Addr,
    /// Words of a slot: [`slot::HEADER`] + the page budget.
    pub size: u32,
}

impl Slots {
    /// Marks the page at `page` (a page's base, as a stand-in or the cache table holds
    /// it) in use by the search `clock`.
    /// One STI with a displacement (`STI R0,*-AR0(1)`), charged as the store it is.
    #[inline]
    pub fn touch<M: Machine>(m: &mut M, page: Addr, clock: u32) {
        m.write(page.wrapping_sub(slot::HEADER) + slot::STAMP, clock);
    }

    /// The existing slot whose page holds the word at `addr`, if any.
    pub fn containing<M: Machine>(&self, m: &mut M, addr: Addr) -> Option<Addr> {
        m.charge(Overhead::Call);
        let mut s = self.base;
        while s.saturating_add(self.size) <= self.top {
            // The loop step and the two bound tests.
            m.charge(Overhead::LoopIteration);
            m.charge(Overhead::Branch);
            m.charge(Overhead::Branch);
            if addr >= s + slot::HEADER && addr < s + self.size {
                return Some(s);
            }
            s += self.size;
        }
        None
    }

    /// A slot for a new page, its header written (used, linked from `link` in slot `up`,
    /// entered by search `clock`): a new slot while there is room below `end` (`top`
    /// moves up), else a free one, else the least recently entered page's, evicted
    /// ([`Slots::evict`]) — never one entered by the search `clock`, which may hold its
    /// records. `None` when every slot is in use by this search (it needs more pages
    /// than the cache holds). `shadow` is the shadow cache (address, words): blockers in
    /// evicted pages are forgotten.
    pub fn claim<M: Machine>(
        &mut self,
        m: &mut M,
        clock: u32,
        link: Addr,
        up: Addr,
        shadow: (Addr, u32),
    ) -> Option<Addr> {
        self.claim_counting(m, clock, link, up, shadow)
            .map(|(s, _)| s)
    }

    /// [`claim`](Self::claim), with the pages it evicted to make room (0 when a new or a
    /// free slot served): the same work, for the node's statistics.
    pub fn claim_counting<M: Machine>(
        &mut self,
        m: &mut M,
        clock: u32,
        link: Addr,
        up: Addr,
        shadow: (Addr, u32),
    ) -> Option<(Addr, u32)> {
        m.charge(Overhead::Call);
        let mut evicted = 0;
        let s = if self.top.saturating_add(self.size) <= self.end {
            let s = self.top;
            self.top += self.size;
            s
        } else {
            // One pass: the first free slot, else the oldest stamp not this search's.
            let mut victim: Option<(Addr, u32)> = None;
            let mut free = None;
            let mut s = self.base;
            while s.saturating_add(self.size) <= self.top {
                // Per slot: the loop step (ADDI size,AR0; CMPI; Bcond), the state test
                // and the stamp test (CMPI and Bcond each; the header words are read
                // with displacements, *+AR0(k), no address arithmetic).
                m.charge(Overhead::LoopIteration);
                m.charge(Overhead::Branch);
                if m.read(s + slot::STATE) == slot::FREE {
                    free = Some(s);
                    break;
                }
                let stamp = m.read(s + slot::STAMP);
                m.charge(Overhead::Branch);
                if stamp != clock && victim.is_none_or(|(_, v)| stamp < v) {
                    m.charge(Overhead::Bookkeeping);
                    victim = Some((s, stamp));
                }
                s += self.size;
            }
            match (free, victim) {
                (Some(s), _) => s,
                (None, Some((s, _))) => {
                    evicted = self.evict(m, s, shadow);
                    s
                }
                (None, None) => return None,
            }
        };
        m.write(s + slot::STATE, slot::USED);
        m.write(s + slot::LINK, link);
        m.write(s + slot::UP, up);
        m.write(s + slot::STAMP, clock);
        Some((s, evicted))
    }

    /// Evicts the page in slot `victim` and every page linked from a page evicted (they
    /// can no longer be reached): each goes free, the link to `victim` is reset, and the
    /// shadow cache's words pointing into them are cleared. Returns the pages evicted.
    pub fn evict<M: Machine>(&self, m: &mut M, victim: Addr, shadow: (Addr, u32)) -> u32 {
        m.charge(Overhead::Call);
        m.write(victim + slot::STATE, slot::DYING);
        let link = m.read(victim + slot::LINK);
        m.write(link, 0);
        // The pages below a dying one die too, level by level (a page's slot may lie
        // below its parent's once slots are reused, so one pass is not enough).
        loop {
            let mut more = false;
            let mut s = self.base;
            while s.saturating_add(self.size) <= self.top {
                m.charge(Overhead::LoopIteration);
                m.charge(Overhead::Branch);
                if m.read(s + slot::STATE) == slot::USED {
                    let up = m.read(s + slot::UP);
                    m.charge(Overhead::Branch);
                    if up != 0 && m.read(up + slot::STATE) == slot::DYING {
                        m.write(s + slot::STATE, slot::DYING);
                        more = true;
                    }
                }
                s += self.size;
            }
            if !more {
                break;
            }
        }
        let mut n = 0;
        let mut s = self.base;
        while s.saturating_add(self.size) <= self.top {
            m.charge(Overhead::LoopIteration);
            m.charge(Overhead::Branch);
            if m.read(s + slot::STATE) == slot::DYING {
                m.write(s + slot::STATE, slot::FREE);
                n += 1;
                for i in 0..shadow.1 {
                    // The loop step and the two bound tests.
                    m.charge(Overhead::LoopIteration);
                    m.charge(Overhead::Branch);
                    m.charge(Overhead::Branch);
                    let b = m.read(shadow.0 + i);
                    if b >= s && b < s + self.size {
                        m.write(shadow.0 + i, 0);
                    }
                }
            }
            s += self.size;
        }
        n
    }
}
