//! The root program of the thesis's parallel ray tracer (thesis §4.4, §4.6; Appendix B,
//! root code: `main()`, `cpuint()`, `pixalloc()`, `dpixalloc()`, `pixhandler()`).
//!
//! The root is the C40 the PC's interface card is on. It traces nothing (§4.4.4). It:
//! 1. receives the scene from the PC (`c_parse`), and sends every worker the view, the
//!    lights and the surfaces;
//! 2. divides space among the nodes ([`tiles`], Figure 19) and forwards each object, as
//!    it arrives, to every worker whose space it overlaps — it never holds the scene, so
//!    scenes larger than one node's memory go through;
//! 3. allocates pixels: each worker's first block from its own image tile (static load
//!    balancing, Figure 20), then a block per request, from the requester's tile while it
//!    lasts and then from other tiles (dynamic load balancing, Figure 21);
//! 4. relays each traced block to the PC without storing the frame (§4.6, Figure 24),
//!    through a small pool of block buffers drained to the printer port by DMA, and tells
//!    the PC when a frame is complete.
//!
//! Interrupt routines only receive and record; the main loop sends (see
//! [`ppds_protocol::mailbox`] for why).
#![no_std]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod tiles;

use c40::cost::Overhead;
use c40::memmap::{Addr, LOCAL_SRAM_BASE};
use c40::regs::{Iie, Interrupt};
use c40::{Machine, Scalar};
use core::marker::PhantomData;
use ppds_protocol::mailbox::{self, Mailbox, MAILBOX_WORDS};
use ppds_protocol::net::note;
use ppds_protocol::pool::Pool;
use ppds_protocol::port::in_word;
use ppds_protocol::{Header, MsgType, NetConfig, HEADER_WORDS, MAX_NODES, PC};
pub use tiles::{assign, Bounds, Tiles};

/// Pixels in the largest block the root hands out (its relay buffers are this big).
pub const MAX_BLOCK: u32 = 2048;
/// Lights the root can hold before sending them on.
pub const MAX_LIGHTS: u32 = 64;
/// Surfaces the root can hold before sending them on.
pub const MAX_SURFACES: u32 = 64;
/// Words of the largest object message (kind word plus payload) the root buffers.
pub const MAX_OBJECT_WORDS: u32 = 260;

/// How the root is configured (burnt into its program).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RootConfig {
    /// The network as the root sees it.
    pub net: NetConfig,
    /// The division of space and image.
    pub tiles: Tiles,
}

// ---- memory layout -------------------------------------------------------------------

/// The program image (code) occupies the first words of local SRAM.
pub const CODE_WORDS: u32 = 0x2000;
/// The interrupt vector table (512-word aligned).
pub const IVT: Addr = LOCAL_SRAM_BASE + CODE_WORDS;
/// Variables shared by the interrupt routines and the main loop.
const G: Addr = IVT + 0x40;
const G_FLAGS: Addr = G;
const G_LIGHTS: Addr = G + 1;
const G_SURFACES: Addr = G + 2;
const G_OBJ_HEAD: Addr = G + 3;
const G_OBJ_TAIL: Addr = G + 4;
const G_RQ_HEAD: Addr = G + 5;
const G_RQ_TAIL: Addr = G + 6;
const G_GO: Addr = G + 7;
const G_PIXELS: Addr = G + 8;
const G_WIDTH: Addr = G + 10;
const G_HEIGHT: Addr = G + 11;
const G_FRAMES: Addr = G + 12;
const G_FLAGS2: Addr = G + 13;
const G_BLOCK_ROWS: Addr = G + 14;
const G_MAX_PIXS: Addr = G + 15;
const G_SEED: Addr = G + 16;
/// Scalars: from, at, up (3 each), angle, background (3), bounds (6), ε, speed.
const G_SCALARS: Addr = G + 32;
const S_FROM: u32 = 0;
const S_AT: u32 = 3;
const S_UP: u32 = 6;
const S_ANGLE: u32 = 9;
const S_BG: u32 = 10;
const S_BOUNDS: u32 = 13;
const S_EPS: u32 = 19;
const S_SPEED: u32 = 20;
const FLAG_BOUNDS: u32 = 1;
const FLAG_START: u32 = 2;
const FLAG_STOP: u32 = 4;
/// The mailbox.
const MAILBOX: Addr = G + 0x100;
/// Per-port forwarding scratch (4 words each).
const SCRATCH: Addr = MAILBOX + MAILBOX_WORDS;
/// Requesters of work (a ring of node ids).
const RQ_RING: Addr = SCRATCH + 24;
const RQ_SLOTS: u32 = MAX_NODES as u32;
/// Next row of each image tile.
const TILE_NEXT: Addr = RQ_RING + RQ_SLOTS;
/// Lights (3 scalars each) and surfaces (8 scalars each): sized for 2-word scalars.
const LIGHTS: Addr = TILE_NEXT + MAX_NODES as u32;
const SURFACES: Addr = LIGHTS + MAX_LIGHTS * 3 * 2;
/// The object ring.
const OBJ_RING: Addr = SURFACES + MAX_SURFACES * 8 * 2;
const OBJ_SLOTS: u32 = 16;
/// Small message buffers.
const SMALL: Pool = Pool {
    base: OBJ_RING + OBJ_SLOTS * MAX_OBJECT_WORDS,
    count: 32,
    size: 48,
};
/// Block relay buffers: done word, header, 4 coordinates, pixels.
const RELAY: Pool = Pool {
    base: SMALL.base + SMALL.count * SMALL.size,
    count: 6,
    size: 1 + 4 + 4 + MAX_BLOCK,
};
/// The first word past the root's data.
pub const END: Addr = RELAY.base + RELAY.count * RELAY.size;

const _: () = assert!(
    END <= LOCAL_SRAM_BASE + 0x1_0000,
    "the root's data must fit local SRAM"
);

/// The root program.
#[derive(Debug)]
pub struct Root<S> {
    cfg: RootConfig,
    _s: PhantomData<S>,
}

/// The root's configuration, where its interrupt routines can find it: the routines are
/// plain functions (entries of the vector table), so they read it from memory, as the
/// thesis's C code read its globals.
const CFG: Addr = END;
const CFG_WORDS: u32 = 4 + MAX_NODES as u32;

impl<S: Scalar> Root<S> {
    /// The program with its configuration.
    pub fn new(cfg: RootConfig) -> Root<S> {
        Root {
            cfg,
            _s: PhantomData,
        }
    }

    /// Runs the root until the PC sends STOP.
    pub fn run<M: Machine>(self, m: &mut M) {
        let net = self.cfg.net;
        let tiles = self.cfg.tiles;
        save_net(m, &net);
        for a in G..G + 32 {
            m.write(a, 0);
        }
        let mb = Mailbox::new(m, MAILBOX);
        SMALL.init(m);
        RELAY.init(m);
        m.set_ivtp(IVT);
        install::<S, M>(m);
        mailbox::install_dmaint::<M, MAILBOX>(m);
        let iie = m.iie();
        m.set_iie(Iie(iie.bits() | Iie::ALL_ICRDY));
        m.enable_interrupts();

        // 1. The view, lights and surfaces, then the bounds.
        wait_for(m, |m| m.read(G_FLAGS) & FLAG_BOUNDS != 0);
        let w = S::WORDS as u32;
        let workers = net.worker_count();
        let nl = m.read(G_LIGHTS);
        let ns = m.read(G_SURFACES);
        for (index, worker) in net.workers().enumerate() {
            let (view, len) = view_payload(m, w, index as u32, workers);
            SMALL.send(m, &net, &mb, worker, MsgType::View, len, |_, i| {
                view[i as usize]
            });
            for l in 0..nl {
                SMALL.send(
                    m,
                    &net,
                    &mb,
                    worker,
                    MsgType::NodeLight,
                    1 + 3 * w,
                    |m, i| {
                        if i == 0 {
                            l
                        } else {
                            m.read(LIGHTS + l * 3 * w + (i - 1))
                        }
                    },
                );
            }
            for s in 0..ns {
                SMALL.send(
                    m,
                    &net,
                    &mb,
                    worker,
                    MsgType::NodeSurface,
                    1 + 8 * w,
                    |m, i| {
                        if i == 0 {
                            s
                        } else {
                            m.read(SURFACES + s * 8 * w + (i - 1))
                        }
                    },
                );
            }
        }

        // 2. Objects, as they come.
        let bounds = load_bounds::<S, M>(m);
        loop {
            while let Some(slot) = next_object(m) {
                forward_object::<S, M>(m, &net, &mb, &tiles, &bounds, slot);
                m.critical(|m| {
                    let h = m.read(G_OBJ_HEAD);
                    m.write(G_OBJ_HEAD, h.wrapping_add(1));
                    // The PC port may have been masked while the ring was full.
                    unmask(m, net.pc_port);
                });
            }
            if m.read(G_FLAGS) & FLAG_START != 0 && next_object(m).is_none() {
                break;
            }
            m.idle();
        }
        // LOBJ carries the run's parameters, known now that START has come: flags,
        // frames, ε.
        let mut lobj = [0u32; 4];
        lobj[0] = m.read(G_FLAGS2);
        lobj[1] = m.read(G_FRAMES);
        for j in 0..w {
            lobj[2 + j as usize] = m.read(G_SCALARS + S_EPS * w + j);
        }
        for worker in net.workers() {
            SMALL.send(m, &net, &mb, worker, MsgType::LastObject, 2 + w, |_, i| {
                lobj[i as usize]
            });
        }
        // Every worker builds its hierarchy, swaps bounds with the others, says GO.
        wait_for(m, |m| m.read(G_GO) >= workers);

        // 3. Frames.
        let frames = m.read(G_FRAMES).max(1);
        let (width, height) = (m.read(G_WIDTH), m.read(G_HEIGHT));
        let block_rows = m.read(G_BLOCK_ROWS).max(1);
        let total = width as u64 * height as u64;
        for frame in 0..frames {
            m.annotate(note::FRAME_START, frame);
            m.write(G_PIXELS, 0);
            for t in 0..tiles.count() {
                let (_, _, y0, _) = tiles.image_rect(t, width, height);
                m.write(TILE_NEXT + t, y0);
            }
            // Static allocation: each worker's first block from its own tile.
            for worker in net.workers() {
                hand_out(m, &net, &mb, &tiles, worker, width, height, block_rows);
            }
            loop {
                while let Some(who) = next_request(m) {
                    hand_out(m, &net, &mb, &tiles, who, width, height, block_rows);
                }
                if m.read(G_PIXELS) as u64 >= total {
                    break;
                }
                relieve(m, &net);
                m.idle();
            }
            SMALL.send(m, &net, &mb, PC, MsgType::FrameDone, 2, |_, i| {
                if i == 0 {
                    frame
                } else {
                    total as u32
                }
            });
            m.annotate(note::FRAME_DONE, frame);
            // Requests that came with the last blocks get WAIT.
            while let Some(who) = next_request(m) {
                SMALL.send(m, &net, &mb, who, MsgType::Wait, 0, |_, _| 0);
            }
        }

        // 4. The PC ends the run.
        wait_for(m, |m| {
            relieve(m, &net);
            m.read(G_FLAGS) & FLAG_STOP != 0
        });
        for worker in net.workers() {
            SMALL.send(m, &net, &mb, worker, MsgType::Stop, 0, |_, _| 0);
        }
        // Let every queued message leave before the program ends.
        wait_for(m, |m| (0..6).all(|p| mb.pending(m, p) == 0));
        m.disable_interrupts();
    }
}

use ppds_protocol::mailbox::wait_until as wait_for;

fn save_net<M: Machine>(m: &mut M, net: &NetConfig) {
    m.write(CFG, net.me);
    m.write(CFG + 1, net.root);
    m.write(CFG + 2, net.nodes);
    m.write(CFG + 3, net.pc_port as u32);
    for (i, &p) in net.routes.iter().enumerate() {
        m.write(CFG + 4 + i as u32, p as u32);
    }
}

fn load_net<M: Machine>(m: &mut M) -> NetConfig {
    let mut routes = [ppds_protocol::NO_ROUTE; MAX_NODES];
    for (i, r) in routes.iter_mut().enumerate() {
        *r = m.read(CFG + 4 + i as u32) as u8;
    }
    NetConfig {
        me: m.read(CFG),
        root: m.read(CFG + 1),
        nodes: m.read(CFG + 2),
        routes,
        pc_port: m.read(CFG + 3) as u8,
    }
}

const _: () = assert!(CFG + CFG_WORDS <= LOCAL_SRAM_BASE + 0x1_0000);

/// The VIEW payload for worker `index` of `workers`: from, at, up, angle, width,
/// height, background, lights, surfaces, worker index, workers (`docs/protocol.md`).
fn view_payload<M: Machine>(m: &mut M, w: u32, index: u32, workers: u32) -> ([u32; 40], u32) {
    let mut p = [0u32; 40];
    let mut n = 0;
    let mut put = |v: u32| {
        p[n] = v;
        n += 1;
    };
    for k in 0..10 * w {
        put(m.read(G_SCALARS + S_FROM * w + k)); // from, at, up, angle
    }
    put(m.read(G_WIDTH));
    put(m.read(G_HEIGHT));
    for k in 0..3 * w {
        put(m.read(G_SCALARS + S_BG * w + k));
    }
    put(m.read(G_LIGHTS));
    put(m.read(G_SURFACES));
    put(index);
    put(workers);
    (p, n as u32)
}

fn load_bounds<S: Scalar, M: Machine>(m: &mut M) -> Bounds<S> {
    let w = S::WORDS as u32;
    let mut b = [[S::zero(); 2]; 3];
    for (axis, pair) in b.iter_mut().enumerate() {
        pair[0] = m.load(G_SCALARS + (S_BOUNDS + axis as u32) * w);
        pair[1] = m.load(G_SCALARS + (S_BOUNDS + 3 + axis as u32) * w);
    }
    b
}

fn next_object<M: Machine>(m: &mut M) -> Option<Addr> {
    let h = m.read(G_OBJ_HEAD);
    let t = m.read(G_OBJ_TAIL);
    (h != t).then(|| OBJ_RING + (h % OBJ_SLOTS) * MAX_OBJECT_WORDS)
}

fn next_request<M: Machine>(m: &mut M) -> Option<u32> {
    m.critical(|m| {
        let h = m.read(G_RQ_HEAD);
        let t = m.read(G_RQ_TAIL);
        if h == t {
            return None;
        }
        let who = m.read(RQ_RING + h % RQ_SLOTS);
        m.write(G_RQ_HEAD, h.wrapping_add(1));
        Some(who)
    })
}

/// The box of an object in the ring slot (kind word, then the PC's payload).
fn object_box<S: Scalar, M: Machine>(m: &mut M, slot: Addr) -> Bounds<S> {
    let w = S::WORDS as u32;
    let kind = m.read(slot);
    let p = slot + 3; // after kind, id, surface
    let v = |m: &mut M, a: Addr| -> [S; 3] { [m.load(a), m.load(a + w), m.load(a + 2 * w)] };
    let mut b = [[S::from_f64(f64::MAX), S::from_f64(-f64::MAX)]; 3];
    let grow = |b: &mut Bounds<S>, c: [S; 3], r: S| {
        for k in 0..3 {
            b[k][0] = b[k][0].min(c[k] - r);
            b[k][1] = b[k][1].max(c[k] + r);
        }
    };
    match MsgType::from_code(kind) {
        Some(MsgType::Sphere) => {
            let c = v(m, p);
            let r = m.load::<S>(p + 3 * w).abs();
            grow(&mut b, c, r);
        }
        Some(MsgType::Cone) => {
            let c0 = v(m, p);
            let r0 = m.load::<S>(p + 3 * w).abs();
            let c1 = v(m, p + 4 * w);
            let r1 = m.load::<S>(p + 7 * w).abs();
            grow(&mut b, c0, r0);
            grow(&mut b, c1, r1);
        }
        Some(MsgType::Polygon) => {
            let n = m.read(p).min((MAX_OBJECT_WORDS - 4) / (3 * w));
            for k in 0..n {
                m.charge(Overhead::LoopIteration);
                let c = v(m, p + 1 + 3 * w * k);
                grow(&mut b, c, S::zero());
            }
        }
        Some(MsgType::Patch) => {
            for k in 0..3 {
                let c = v(m, p + 6 * w * k);
                grow(&mut b, c, S::zero());
            }
        }
        _ => m.fault("object of unknown kind in the root's ring", kind),
    }
    b
}

/// Sends the object in ring slot `slot` to every worker whose tile it overlaps.
fn forward_object<S: Scalar, M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    tiles: &Tiles,
    bounds: &Bounds<S>,
    slot: Addr,
) {
    m.charge(Overhead::Call);
    let len = m.read(slot + MAX_OBJECT_WORDS - 1);
    let b = object_box::<S, M>(m, slot);
    let mask = assign(bounds, tiles, &b);
    for worker in net.workers() {
        m.charge(Overhead::LoopIteration);
        if mask & (1u128 << worker) != 0 {
            SMALL.send(m, net, mb, worker, MsgType::Object, len, |m, i| {
                m.read(slot + i)
            });
        }
    }
}

/// The next block for `who` (from its own tile, else the nearest tile with rows left):
/// PACK, or WAIT if the frame's pixels are all handed out.
#[allow(clippy::too_many_arguments)]
fn hand_out<M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    tiles: &Tiles,
    who: u32,
    width: u32,
    height: u32,
    block_rows: u32,
) {
    m.charge(Overhead::Call);
    let n = tiles.count();
    let home = (0..n)
        .find(|&t| tiles.owner[t as usize] as u32 == who)
        .unwrap_or(0);
    // Own tiles first, then the others in order from the requester's.
    let mut chosen = None;
    for pass in 0..2 {
        for k in 0..n {
            m.charge(Overhead::LoopIteration);
            let t = (home + k) % n;
            let own = tiles.owner[t as usize] as u32 == who;
            if (pass == 0) != own {
                continue;
            }
            let (x0, x1, _, y1) = tiles.image_rect(t, width, height);
            let next = m.read(TILE_NEXT + t);
            if next < y1 && x1 > x0 {
                let rows = block_rows.min(MAX_BLOCK / (x1 - x0)).max(1).min(y1 - next);
                m.write(TILE_NEXT + t, next + rows);
                chosen = Some((x0, next, x1 - 1, next + rows - 1, t));
                break;
            }
        }
        if chosen.is_some() {
            break;
        }
    }
    match chosen {
        Some((x0, y0, x1, y1, t)) => {
            let p = [x0, y0, x1, y1, t];
            SMALL.send(m, net, mb, who, MsgType::Pack, 5, |_, i| p[i as usize]);
        }
        None => SMALL.send(m, net, mb, who, MsgType::Wait, 0, |_, _| 0),
    }
}

fn unmask<M: Machine>(m: &mut M, port: u8) {
    if port > 5 {
        return;
    }
    Mailbox::at(MAILBOX).release(m, port);
}

/// Unmasks the worker ports that were masked while every relay buffer was busy, once
/// one is free again.
fn relieve<M: Machine>(m: &mut M, net: &NetConfig) {
    m.critical(|m| {
        let free = (0..RELAY.count).any(|i| m.read(RELAY.base + i * RELAY.size) == 1);
        if free {
            for p in 0..6u8 {
                if p != net.pc_port {
                    unmask(m, p);
                }
            }
        }
    });
}

// ---- interrupt routines ------------------------------------------------------------

fn install<S: Scalar, M: Machine>(m: &mut M) {
    let h: [c40::machine::Handler<M>; 6] = [
        cpuint::<S, M, 0>,
        cpuint::<S, M, 1>,
        cpuint::<S, M, 2>,
        cpuint::<S, M, 3>,
        cpuint::<S, M, 4>,
        cpuint::<S, M, 5>,
    ];
    for (p, f) in h.into_iter().enumerate() {
        m.install_handler(Interrupt::IcRdy(p as u8).vector(), f);
    }
}

/// Reads `n` words from `port` into memory at `to` (the thesis's `in_msgk_float`).
fn read_words<M: Machine>(m: &mut M, port: u8, to: Addr, n: u32) {
    for i in 0..n {
        let w = in_word(m, port);
        m.write(to + i, w);
    }
}

/// The ICRDY routine of port `PORT` (Appendix B `c_int08`… → `cpuint(port)`).
fn cpuint<S: Scalar, M: Machine, const PORT: u8>(m: &mut M) {
    let net = load_net(m);
    let mb = Mailbox::at(MAILBOX);
    let Some(h) = mailbox::receive(m, &net, &mb, PORT, SCRATCH + 4 * PORT as u32) else {
        return;
    };
    let w = S::WORDS as u32;
    let scalars = |m: &mut M, k: u32, n: u32| read_words(m, PORT, G_SCALARS + k * w, n * w);
    match h.msg_type() {
        Some(MsgType::From) => scalars(m, S_FROM, 3),
        Some(MsgType::At) => scalars(m, S_AT, 3),
        Some(MsgType::Up) => scalars(m, S_UP, 3),
        Some(MsgType::Angle) => scalars(m, S_ANGLE, 1),
        Some(MsgType::Resolution) => {
            let wd = in_word(m, PORT);
            let ht = in_word(m, PORT);
            m.write(G_WIDTH, wd);
            m.write(G_HEIGHT, ht);
        }
        Some(MsgType::Background) => scalars(m, S_BG, 3),
        Some(MsgType::Light) => {
            let n = m.read(G_LIGHTS);
            if n >= MAX_LIGHTS {
                m.fault("more lights than the root holds", n + 1);
            }
            read_words(m, PORT, LIGHTS + n * 3 * w, 3 * w);
            m.write(G_LIGHTS, n + 1);
        }
        Some(MsgType::Surface) => {
            let n = m.read(G_SURFACES);
            if n >= MAX_SURFACES {
                m.fault("more surfaces than the root holds", n + 1);
            }
            read_words(m, PORT, SURFACES + n * 8 * w, 8 * w);
            m.write(G_SURFACES, n + 1);
        }
        Some(MsgType::Bounds) => {
            scalars(m, S_BOUNDS, 6);
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_BOUNDS);
        }
        Some(k @ (MsgType::Sphere | MsgType::Cone | MsgType::Polygon | MsgType::Patch)) => {
            if h.length + 1 > MAX_OBJECT_WORDS - 1 {
                m.fault("object message longer than the root's buffer", h.length);
            }
            let t = m.read(G_OBJ_TAIL);
            let slot = OBJ_RING + (t % OBJ_SLOTS) * MAX_OBJECT_WORDS;
            m.write(slot, k as u32);
            read_words(m, PORT, slot + 1, h.length);
            m.write(slot + MAX_OBJECT_WORDS - 1, h.length + 1);
            m.write(G_OBJ_TAIL, t.wrapping_add(1));
            if t.wrapping_add(1).wrapping_sub(m.read(G_OBJ_HEAD)) >= OBJ_SLOTS {
                // Ring full: stop listening to the PC until the main loop catches up.
                mask(m, PORT);
            }
        }
        Some(MsgType::Start) => {
            let frames = in_word(m, PORT);
            let flags = in_word(m, PORT);
            let rows = in_word(m, PORT);
            let max_pixs = in_word(m, PORT);
            m.write(G_FRAMES, frames);
            m.write(G_FLAGS2, flags);
            m.write(G_BLOCK_ROWS, rows);
            m.write(G_MAX_PIXS, max_pixs);
            read_words(m, PORT, G_SCALARS + S_EPS * w, w);
            let seed = in_word(m, PORT);
            m.write(G_SEED, seed);
            read_words(m, PORT, G_SCALARS + S_SPEED * w, w);
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_START);
        }
        Some(MsgType::Stop) => {
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_STOP);
        }
        Some(MsgType::Go) => {
            let n = m.read(G_GO);
            m.write(G_GO, n + 1);
        }
        Some(MsgType::Rq) => {
            let t = m.read(G_RQ_TAIL);
            m.write(RQ_RING + t % RQ_SLOTS, h.source);
            m.write(G_RQ_TAIL, t.wrapping_add(1));
        }
        Some(MsgType::Image) => relay_image(m, &net, &mb, PORT, h),
        _ => m.fault("the root received a message it does not handle", h.kind),
    }
}

fn mask<M: Machine>(m: &mut M, port: u8) {
    Mailbox::at(MAILBOX).hold(m, port);
}

/// An IMAGE block for the PC: read into a free relay buffer and queue it to the printer
/// port. If that was the last free buffer, stop listening to the workers until the
/// printer port has drained one (`relieve`).
fn relay_image<M: Machine>(m: &mut M, net: &NetConfig, mb: &Mailbox, port: u8, h: Header) {
    if h.length > 4 + MAX_BLOCK {
        m.fault("IMAGE block larger than the root's relay buffer", h.length);
    }
    let Some(buf) = (0..RELAY.count)
        .map(|i| RELAY.base + i * RELAY.size)
        .find(|&b| m.read(b) == 1)
    else {
        m.fault(
            "no free relay buffer (the port should have been masked)",
            port as u32,
        );
    };
    m.write(buf, 0);
    let msg = buf + 1;
    let relayed = Header {
        destination: PC,
        ..h
    };
    for (i, word) in relayed.words().into_iter().enumerate() {
        m.write(msg + i as u32, word);
    }
    read_words(m, port, msg + HEADER_WORDS as u32, h.length);
    let x0 = m.read(msg + 4);
    let y0 = m.read(msg + 5);
    let x1 = m.read(msg + 6);
    let y1 = m.read(msg + 7);
    let pixels =
        (x1.wrapping_sub(x0).wrapping_add(1)).wrapping_mul(y1.wrapping_sub(y0).wrapping_add(1));
    let got = m.read(G_PIXELS);
    m.write(G_PIXELS, got.wrapping_add(pixels));
    if !mb.send(m, net.pc_port, msg, HEADER_WORDS as u32 + h.length, buf) {
        m.fault("the printer-port queue is full", net.pc_port as u32);
    }
    let free = (0..RELAY.count).any(|i| m.read(RELAY.base + i * RELAY.size) == 1);
    if !free {
        for p in 0..6u8 {
            if p != net.pc_port {
                mask(m, p);
            }
        }
    }
}
