//! The worker's side of an animation frame (thesis §4.5.1, §5.2.2; Appendix B node
//! `next_scene()`, `update_all()`, `update_sphere()`, `still_contained()`,
//! `nearest_neighbors()`, `remove_obj()`, `update_netlist()`, `create_moved_net()`,
//! `dnext_pix()`, `new_frame()`), and the nets' observer. `docs/coherence.md` is the
//! design; the steps of [`next_scene`] are its steps 3–5.

use crate::layout::*;
use crate::nets::{Nets, ILLUM, SHADOW};
use crate::{fail, load4, send_bv, serve_pending, store4};
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::{Machine, Scalar};
use ppds_protocol::mailbox::{wait_until, Mailbox};
use ppds_protocol::net::note;
use ppds_protocol::tiles::{assign, Tiles};
use ppds_protocol::{MsgType, NetConfig, HEADER_WORDS, MAX_NODES};
use ppds_raytrace::layout::obj;
use ppds_raytrace::{build, move_sphere, record_words, Arena, Observer, Path, Scene, Vec3, View};

/// Pixels of margin around a projected box (see [`project`]): the projection is computed
/// in the firmware's scalar, and a pixel centre that lies on the box's outline to within
/// rounding is included.
pub const PROJECTION_MARGIN: f64 = 1.0 / 32.0;

/// A box corner closer to the eye plane than this (in scene units along the view
/// direction) makes the projection the whole image.
pub const NEAR: f64 = 1e-3;

/// Moved-entry flag: the worker does not hold the object.
const ABSENT: u32 = 1;
/// Moved-entry flag: the object left the worker's space and is dropped.
const DROP: u32 = 2;

/// The pixels whose centre ray can pass through the box `e` (thesis Figure 25): the
/// eight corners are projected through the camera of `docs/ray-tracer.md` — pixel
/// `(x, y)`'s ray has direction `d + r·px + u·py` with `px = (x + x_offset)·pitch`,
/// `py = (y_offset − y)·pitch` — and the result is every pixel whose centre lies in the
/// corners' bounding rectangle, widened by [`PROJECTION_MARGIN`], cut to the image:
/// `x ∈ [⌈min x − m⌉, ⌊max x + m⌋]`, likewise for y. A box reaching behind the eye
/// plane ([`NEAR`]) gives the whole image. `None` when no pixel centre is inside.
pub fn project<S: Scalar, M: Machine>(m: &mut M, v: &View<S>, e: &[[S; 2]; 3]) -> Option<[u32; 4]> {
    m.charge(Overhead::Call);
    let (w, h) = (v.width, v.height);
    if w == 0 || h == 0 {
        return None;
    }
    let whole = Some([0, 0, w - 1, h - 1]);
    let near = S::from_f64(NEAR);
    let big = S::from_f64(3.0e38);
    let (mut x0, mut x1, mut y0, mut y1) = (big, -big, big, -big);
    for c in 0..8usize {
        m.charge(Overhead::LoopIteration);
        let p = Vec3 {
            x: e[0][c & 1],
            y: e[1][(c >> 1) & 1],
            z: e[2][(c >> 2) & 1],
        };
        let d = p - v.from;
        let depth = d.dot(v.dir);
        // Not `depth <= near`: a NaN depth gives the whole image too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(depth > near) {
            return whole;
        }
        let q = depth * v.pitch;
        let x = d.dot(v.right) / q - v.x_offset;
        let y = v.y_offset - d.dot(v.up) / q;
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let margin = S::from_f64(PROJECTION_MARGIN);
    // ⌈a⌉ = −⌊−a⌋; FIX saturates, so far-off values clamp.
    let lo = |a: S| -((-(a - margin)).floor_to_i32().max(-i32::MAX));
    let hi = |a: S| (a + margin).floor_to_i32();
    let (ax, bx, ay, by) = (lo(x0), hi(x1), lo(y0), hi(y1));
    let (wi, hi_) = (w.min(i32::MAX as u32) as i32, h.min(i32::MAX as u32) as i32);
    if bx < 0 || by < 0 || ax > wi - 1 || ay > hi_ - 1 || ax > bx || ay > by {
        return None;
    }
    Some([
        ax.max(0) as u32,
        ay.max(0) as u32,
        bx.min(wi - 1) as u32,
        by.min(hi_ - 1) as u32,
    ])
}

/// The slab extents of the record at `addr` (a sphere's computed from its centre,
/// `ppds_raytrace::layout::sphere`).
pub(crate) fn extents<S: Scalar, M: Machine>(m: &mut M, addr: Addr) -> [[S; 2]; 3] {
    ppds_raytrace::layout::slabs(m, addr)
}

/// The object list: its top (entries below it, in address order downwards) and count.
fn object_list<M: Machine>(m: &mut M) -> (Addr, u32, u32) {
    let list = Arena::from_words(load4(m, G_LIST));
    (list.base() + list.size(), m.read(G_NOBJ), list.size())
}

/// The record of object `id` in this worker's permanent memory.
pub(crate) fn find_object<M: Machine>(m: &mut M, id: u32) -> Option<Addr> {
    let (top, count, _) = object_list(m);
    for k in 0..count {
        m.charge(Overhead::LoopIteration);
        let a = m.read(top - 1 - k);
        if m.read(a + obj::ID) == id {
            return Some(a);
        }
    }
    None
}

/// Words sent in batches: PIXLIST rectangles or UPDATE pairs, flushed when a message is
/// full.
struct Batch {
    buf: [u32; 40],
    n: usize,
    kind: MsgType,
    dest: u32,
    sent: u32,
}

impl Batch {
    fn new(kind: MsgType, dest: u32) -> Batch {
        Batch {
            buf: [0; 40],
            n: 0,
            kind,
            dest,
            sent: 0,
        }
    }
    fn push<M: Machine>(&mut self, m: &mut M, net: &NetConfig, mb: &Mailbox, words: &[u32]) {
        if self.n + words.len() > self.buf.len() {
            self.flush(m, net, mb);
        }
        self.buf[self.n..self.n + words.len()].copy_from_slice(words);
        self.n += words.len();
        self.sent += 1;
    }
    fn flush<M: Machine>(&mut self, m: &mut M, net: &NetConfig, mb: &Mailbox) {
        if self.n == 0 {
            return;
        }
        let buf = self.buf;
        SMALL.send(m, net, mb, self.dest, self.kind, self.n as u32, |_, i| {
            buf[i as usize]
        });
        self.n = 0;
    }
}

/// Inserts `id` into the sorted set of `len` ids at `set` (capacity [`MAX_NETMAP`]);
/// returns the new length.
fn set_insert<M: Machine>(m: &mut M, set: Addr, len: u32, id: u32) -> u32 {
    m.charge(Overhead::Call);
    let (mut lo, mut hi) = (0u32, len);
    while lo < hi {
        m.charge(Overhead::LoopIteration);
        let mid = lo + (hi - lo) / 2;
        let v = m.read(set + mid);
        if v == id {
            return len;
        }
        if v < id {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    if len >= MAX_NETMAP {
        m.fault(
            "more objects on the moved objects' nets than a NETMAP set holds",
            id,
        );
    }
    let mut i = len;
    while i > lo {
        m.charge(Overhead::LoopIteration);
        let v = m.read(set + i - 1);
        m.write(set + i, v);
        i -= 1;
    }
    m.write(set + lo, id);
    len + 1
}

/// The frame's update on a worker, after NFRAME `frame` (≥ 1): the steps of
/// `docs/coherence.md`, in order.
#[allow(clippy::too_many_arguments)]
pub(crate) fn next_scene<S: Scalar, M: Machine>(
    m: &mut M,
    net: &NetConfig,
    tiles: &Tiles,
    mb: &Mailbox,
    scene: &Scene,
    frame: u32,
    coherence: bool,
) {
    m.charge(Overhead::Call);
    m.annotate(note::NEXT_SCENE, frame);
    let sent = m.read(G_NETS_SENT);
    m.annotate(note::NETS_SENT, sent);
    m.write(G_NETS_SENT, 0);
    let w = S::WORDS as u32;
    let others = net.worker_count().saturating_sub(1);
    let anim = Anim::at(m.read(G_ANIM));
    // No remote memory is served or used while the objects change.
    m.write(G_BUILT, 0);
    for node in 0..MAX_NODES as u32 {
        m.write(CACHE_TABLE + node * CACHE_ENTRY, CACHE_EMPTY);
    }
    let view = View::<S>::load(m, scene.view);
    let mut bounds = [[S::zero(); 2]; 3];
    for (axis, pair) in bounds.iter_mut().enumerate() {
        pair[0] = m.load(G_BOUNDS + axis as u32 * w);
        pair[1] = m.load(G_BOUNDS + (3 + axis as u32) * w);
    }
    let me_bit = 1u128 << net.me;
    let neighbours = tiles.neighbours(net.me);
    let mut rects = Batch::new(MsgType::PixList, net.root);
    let push_rect = |m: &mut M, rects: &mut Batch, r: Option<[u32; 4]>| {
        if let Some(r) = r {
            rects.push(m, net, mb, &r);
        }
    };

    // 1. Moved objects (`next_scene`, `update_sphere`, `still_contained`): previous and
    //    current boxes projected; sent to every neighbour whose space the object now
    //    overlaps and did not; dropped if it left this worker's space for a neighbour's.
    let moved = m.read(G_MOVED_N);
    let mut remaining = m.read(G_NOBJ);
    for k in 0..moved {
        m.charge(Overhead::LoopIteration);
        let e = anim.moved + k * MOVED_ENTRY;
        let id = m.read(e);
        let center = Vec3::<S> {
            x: m.load(e + 1),
            y: m.load(e + 1 + w),
            z: m.load(e + 1 + 2 * w),
        };
        let Some(addr) = find_object(m, id) else {
            m.write(e + 1, ABSENT);
            continue;
        };
        let old = extents::<S, M>(m, addr);
        if coherence {
            let r = project(m, &view, &old);
            push_rect(m, &mut rects, r);
        }
        if let Err(err) = move_sphere(m, addr, center) {
            fail(m, err);
        }
        let new = extents::<S, M>(m, addr);
        if coherence {
            let r = project(m, &view, &new);
            push_rect(m, &mut rects, r);
        }
        let was = assign(&bounds, tiles, &old);
        let now = assign(&bounds, tiles, &new);
        let targets = now & neighbours & !was & !me_bit;
        if targets != 0 {
            let len = match record_words::<S, M>(m, addr) {
                Ok(n) => n,
                Err(err) => fail(m, err),
            };
            for t in 0..MAX_NODES as u32 {
                if targets & (1u128 << t) != 0 {
                    m.annotate(note::XFER_SENT, id);
                    SMALL.send(m, net, mb, t, MsgType::Transfer, len, |m, i| {
                        m.read(addr + i)
                    });
                }
            }
        }
        let mut flags = 0;
        if now & me_bit == 0 {
            // `remove_obj`: only if a neighbour's space has it now (it was sent there,
            // or that neighbour held it already). If it went further than the
            // neighbours, no one took it: it stays here, outside this space (the
            // nearest-neighbour assumption failed).
            let elsewhere = now & neighbours & !me_bit != 0;
            if !elsewhere {
                m.annotate(note::KEPT_OUTSIDE, id);
            } else if remaining > 1 {
                flags |= DROP;
                remaining -= 1;
                m.annotate(note::OBJ_DROPPED, id);
            }
            // (Else it is this worker's last object: kept, as the thesis keeps one.)
        }
        m.write(e + 1, flags);
    }

    // 2. FLASH: this worker's transfers (and last frame's net messages) are sent; wait
    //    for everyone's.
    for other in net.workers().filter(|&o| o != net.me) {
        SMALL.send(m, net, mb, other, MsgType::Flash, 0, |_, _| 0);
    }
    wait_until(m, |m| m.read(G_FLASH) >= others * frame);

    let is_moved = |m: &mut M, x: u32, flag: u32| -> bool {
        for k in 0..moved {
            m.charge(Overhead::LoopIteration);
            let e = anim.moved + k * MOVED_ENTRY;
            if m.read(e) == x {
                return m.read(e + 1) & ABSENT == 0 && (flag == 0 || m.read(e + 1) & flag != 0);
            }
        }
        false
    };

    // 3–4. `update_netlist` (entries not confirmed since their object moved are
    //      dropped), then the entries of this frame's moved objects are marked
    //      unconfirmed and the objects on them collected (`create_moved_net`) and sent to
    //      every other worker (NETMAP, the last one flagged).
    let mut out_len = 0u32;
    if coherence {
        if let Some(nets) = Nets::of(m) {
            let live = m.critical(|m| nets.sweep(m, |_, _| false));
            m.annotate(note::NET_ENTRIES, live);
            m.critical(|m| {
                nets.mark_moved(
                    m,
                    |m, x| is_moved(m, x, 0),
                    |m, y| out_len = set_insert(m, anim.netmap_out, out_len, y),
                )
            });
        }
        let per = SMALL.size - 2 - HEADER_WORDS as u32;
        for other in net.workers().filter(|&o| o != net.me) {
            let mut start = 0;
            loop {
                let n = (out_len - start).min(per);
                let last = start + n >= out_len;
                let base = anim.netmap_out + start;
                SMALL.send(m, net, mb, other, MsgType::NetMap, 1 + n, |m, i| {
                    if i == 0 {
                        last as u32
                    } else {
                        m.read(base + i - 1)
                    }
                });
                start += n;
                if last {
                    break;
                }
            }
        }
    }

    // 5. The objects now held: the kept ones compacted, the received ones added
    //    (`remove_obj`, the transfers' receiving side); UPDATE to the root.
    let mut updates = Batch::new(MsgType::Update, net.root);
    let (top, count, cap) = object_list(m);
    let mut perm = Arena::from_words(load4(m, G_PERM));
    let mut dst = perm.base();
    let mut kept = 0u32;
    for k in 0..count {
        m.charge(Overhead::LoopIteration);
        let a = m.read(top - 1 - k);
        let id = m.read(a + obj::ID);
        if is_moved(m, id, DROP) {
            updates.push(m, net, mb, &[id, 0]);
            continue;
        }
        let len = match record_words::<S, M>(m, a) {
            Ok(n) => n,
            Err(err) => fail(m, err),
        };
        if dst != a {
            for i in 0..len {
                let v = m.read(a + i);
                m.write(dst + i, v);
            }
        }
        m.write(top - 1 - kept, dst);
        kept += 1;
        dst += len;
    }
    let scratch_top = perm.base() + perm.size() - perm.scratch();
    let xfers = m.read(G_XFER_N);
    for j in 0..xfers {
        m.charge(Overhead::LoopIteration);
        let slot = anim.xfer + j * XFER_SLOT;
        let len = m.read(slot);
        let rec = slot + 1;
        let id = m.read(rec + obj::ID);
        let mut held = false;
        for k in 0..kept {
            m.charge(Overhead::LoopIteration);
            let a = m.read(top - 1 - k);
            if m.read(a + obj::ID) == id {
                held = true;
                break;
            }
        }
        if held {
            continue;
        }
        if kept >= cap || dst + len > scratch_top {
            m.fault("no room for an object transferred from a neighbour", id);
        }
        for i in 0..len {
            let v = m.read(rec + i);
            m.write(dst + i, v);
        }
        m.write(top - 1 - kept, dst);
        kept += 1;
        dst += len;
        updates.push(m, net, mb, &[id, 1]);
    }
    m.write(G_XFER_N, 0);
    m.write(G_NOBJ, kept);
    updates.flush(m, net, mb);

    // 6. The hierarchy rebuilt over the objects held now (`new_frame`), its BV to every
    //    other worker; the shadow cache cleared (it holds record addresses).
    let w4 = perm.to_words();
    perm = Arena::from_words([w4[0], dst - perm.base(), w4[2], w4[3]]);
    let h = match build::<S, M>(m, &mut perm, top - kept, kept) {
        Ok(h) => h,
        Err(e) => fail(m, e),
    };
    m.write(G_OWN_BASE, h.base);
    m.write(G_OWN_ROOT, h.root);
    store4(m, G_PERM, perm.to_words());
    let perm_end = perm.base() + perm.used();
    m.write(G_CACHE_BASE, perm_end);
    m.write(G_CACHE_TOP, perm_end);
    for i in 0..scene.nlights * scene.max_level {
        m.write(scene.cache + i, 0);
    }
    m.write(G_BUILT, 1);
    serve_pending(m, net, mb);
    send_bv::<S, M>(m, net, mb, h.root_addr());

    // 7. Every other worker's new BV, and (with coherence) every NETMAP.
    wait_until(m, |m| {
        m.read(G_BV_COUNT) >= others * (frame + 1)
            && (!coherence || m.read(G_NETMAPS) >= others * frame)
    });

    // 8. Pixels to recalculate for the objects on the nets (`dnext_pix`): each object
    //    named in a NETMAP (this worker's own or another's) that this worker holds and
    //    has not projected as a moved object, its box projected once.
    if coherence {
        let n_in = m.read(G_NETMAP_N);
        let mut all = out_len;
        for i in 0..n_in {
            let id = m.read(anim.netmap_in + i);
            all = set_insert(m, anim.netmap_out, all, id);
        }
        for i in 0..all {
            m.charge(Overhead::LoopIteration);
            let id = m.read(anim.netmap_out + i);
            if is_moved(m, id, 0) {
                continue;
            }
            if let Some(addr) = find_object(m, id) {
                let e = extents::<S, M>(m, addr);
                let r = project(m, &view, &e);
                push_rect(m, &mut rects, r);
            }
        }
        m.write(G_NETMAP_N, 0);
        rects.flush(m, net, mb);
        m.annotate(note::RECTS_SENT, rects.sent);
    }
    m.write(G_MOVED_N, 0);

    // 9. Ready.
    SMALL.send(m, net, mb, net.root, MsgType::Go, 0, |_, _| 0);
    m.annotate(note::SCENE_READY, frame);
}

/// One event the observer saw while a pixel was traced.
#[derive(Clone, Copy, Debug)]
struct Event {
    kind: u32,
    x: u32,
    y: u32,
    addr: Addr,
}

/// Events one pixel may record; more are lost (and annotated).
const EVENTS: usize = 64;

/// The nets' observer: records, while a pixel is traced, which object shadows which and
/// which illuminates which (above the threshold); [`NetObserver::commit`] then enters
/// them in the nets once the pixel is done (a pixel traced again after a remote memory
/// arrived is observed again from the start).
pub(crate) struct NetObserver<S> {
    events: [Event; EVENTS],
    n: usize,
    lost: bool,
    threshold: S,
}

impl<S: Scalar> NetObserver<S> {
    pub fn new(threshold: S) -> NetObserver<S> {
        NetObserver {
            events: [Event {
                kind: 0,
                x: 0,
                y: 0,
                addr: 0,
            }; EVENTS],
            n: 0,
            lost: false,
            threshold,
        }
    }

    fn record(&mut self, kind: u32, x: u32, y: u32, addr: Addr) {
        if x == y {
            return;
        }
        if self.n < EVENTS {
            self.events[self.n] = Event { kind, x, y, addr };
            self.n += 1;
        } else {
            self.lost = true;
        }
    }

    /// Enters the pixel's events: an entry whose `X` was found in this worker's own
    /// memory goes into its nets; one found in a cached remote memory is sent to the
    /// node that owns it (SHADOWS / LUXES), once per frame.
    pub fn commit<M: Machine>(&mut self, m: &mut M, net: &NetConfig, mb: &Mailbox) {
        if self.lost {
            m.annotate(note::NET_OVERFLOW, 0);
        }
        let Some(nets) = Nets::of(m) else {
            self.n = 0;
            return;
        };
        let perm = Arena::from_words(load4(m, G_PERM));
        for i in 0..self.n {
            m.charge(Overhead::LoopIteration);
            let Event { kind, x, y, addr } = self.events[i];
            let owner = if perm.holds(addr) {
                net.me
            } else {
                match cache_owner(m, net, addr) {
                    Some(o) => o,
                    None => continue,
                }
            };
            if owner == net.me {
                m.critical(|m| nets.confirm(m, x, kind, y));
            } else if m.critical(|m| nets.mark_sent(m, x, kind, y)) {
                let t = if kind == ILLUM {
                    MsgType::Luxes
                } else {
                    MsgType::Shadows
                };
                SMALL.send(m, net, mb, owner, t, 2, |_, i| if i == 0 { x } else { y });
                let n = m.read(G_NETS_SENT);
                m.write(G_NETS_SENT, n + 1);
            }
        }
        self.n = 0;
        self.lost = false;
    }

    /// Forgets the events of a pixel that will be traced again.
    pub fn discard(&mut self) {
        self.n = 0;
        self.lost = false;
    }
}

/// The node whose cached memory holds the record at `addr`: the loaded memory with the
/// highest base at or below it (the cache fills upwards, memory after memory).
fn cache_owner<M: Machine>(m: &mut M, net: &NetConfig, addr: Addr) -> Option<u32> {
    let mut best: Option<(Addr, u32)> = None;
    for node in 0..net.nodes {
        m.charge(Overhead::LoopIteration);
        let e = CACHE_TABLE + node * CACHE_ENTRY;
        if node == net.me || m.read(e) != CACHE_LOADED {
            continue;
        }
        let base = m.read(e + 1);
        if base <= addr && best.is_none_or(|(b, _)| base > b) {
            best = Some((base, node));
        }
    }
    best.map(|(_, n)| n)
}

impl<S: Scalar> Observer<S> for NetObserver<S> {
    fn shadowed_at(&mut self, object: u32, _light: u32, blocker: u32, addr: Addr) {
        self.record(SHADOW, blocker, object, addr);
    }
    fn reached_at(&mut self, object: u32, source: u32, addr: Addr, _path: Path, weight: S) {
        if weight > self.threshold {
            self.record(ILLUM, source, object, addr);
        }
    }
}
