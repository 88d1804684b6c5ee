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
//!    the PC when a frame is complete;
//! 5. animates (§4.5, §5.2; `docs/coherence.md`): before every frame after the first it
//!    moves the spheres (its own seeded random motion, [`ppds_protocol::motion`], or the
//!    PC's `MOTION`), sends each moved sphere to the workers holding it (`MOVEDATA`,
//!    Appendix B `motion()`, `box_send()`) and `NFRAME` to every worker, keeps track of
//!    who holds what from their `UPDATE`s, and waits for every worker's `GO`. With
//!    motion picture coherence it then merges the workers' `PIXLIST` rectangles into
//!    per-worker job lists with no pixel tagged twice ([`jobs`], `add_to_node_list()`)
//!    and hands out blocks from them (`pixalloc2()`, `dpixalloc2()`, `pixhandler()`);
//!    without, it renders every frame in full.
//!
//! Interrupt routines only receive and record; the main loop sends (see
//! [`ppds_protocol::mailbox`] for why).
#![no_std]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod jobs;
pub use ppds_protocol::tiles;

use c40::cost::Overhead;
use c40::memmap::{Addr, LOCAL_SRAM_BASE};
use c40::regs::{Iie, Interrupt};
use c40::{Machine, Scalar};
use core::marker::PhantomData;
use jobs::{Jobs, Rect};
use ppds_protocol::mailbox::{self as mailbox, Cursor, Mailbox, Place, Receiver, MAILBOX_WORDS};
use ppds_protocol::motion::{MotionState, RandomMotion, MAX_MOVERS};
use ppds_protocol::net::note;
use ppds_protocol::pool::Pool;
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
const S_THRESHOLD: u32 = 21;
const FLAG_BOUNDS: u32 = 1;
const FLAG_START: u32 = 2;
const FLAG_STOP: u32 = 4;
// ---- animation state (G + 0x80 …) ----
/// Spheres in the mover table.
const G_MOVERS: Addr = G + 0x80;
/// Spheres the random motion moves (0: all of the table).
const G_MOVING: Addr = G + 0x81;
/// The random motion's state: `rand`'s state, then `random` (2 words).
const G_RAND: Addr = G + 0x82;
const G_RANDOM: Addr = G + 0x83;
/// Rectangles in the PIXLIST inbox, and whether it overflowed.
const G_RECTS: Addr = G + 0x85;
const G_RECTS_OVER: Addr = G + 0x86;
/// The MOTION ring.
const G_MOTION_HEAD: Addr = G + 0x87;
const G_MOTION_TAIL: Addr = G + 0x88;
/// UPDATE messages received (all frames).
const G_UPDATES: Addr = G + 0x89;
/// BYE messages received.
const G_BYES: Addr = G + 0x8A;
/// Words per scalar (`S::WORDS`), for the interrupt routines.
const G_SCALAR_WORDS: Addr = G + 0x8B;
/// START flag bits (bit 0, RGB pixels, and bit 1, the local-first search, are the
/// workers' business).
const START_COHERENCE: u32 = 4;
const START_RANDOM_MOTION: u32 = 8;
/// The default threshold of the illumination nets (START may give another): a
/// reflected or refracted ray's weight above which its source is recorded.
pub const DEFAULT_NET_THRESHOLD: f64 = 0.01;
/// The mailbox.
const MAILBOX: Addr = G + 0x100;
/// Requesters of work (a ring of node ids).
const RQ_RING: Addr = MAILBOX + MAILBOX_WORDS;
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
/// The mover table: per sphere that can move, its id, a moved flag, the workers holding
/// it (a 128-bit mask) and its centre (3 scalars, room for 2-word scalars) — the thesis's
/// `frame[]` buffer and `search_oid` lists.
const MOVERS: Addr = RELAY.base + RELAY.count * RELAY.size;
const MOVER_WORDS: u32 = 12;
const MV_ID: u32 = 0;
const MV_MOVED: u32 = 1;
const MV_HOLDERS: u32 = 2;
const MV_CENTER: u32 = 6;
/// The PIXLIST inbox: sender, `x0 | x1 << 16`, `y0 | y1 << 16`.
const RECTS_IN: Addr = MOVERS + MAX_MOVERS * MOVER_WORDS;
/// Rectangles the PIXLIST inbox holds per frame.
pub const MAX_RECTS_IN: u32 = 2048;
/// Entries of the job lists.
pub const MAX_JOBS: u32 = 3072;
/// Rectangles of each of the merge's two work arrays.
pub const MERGE_WORK: u32 = 1024;
const JOBS: Jobs = Jobs {
    base: RECTS_IN + MAX_RECTS_IN * 3,
    cap: MAX_JOBS,
    work: RECTS_IN + MAX_RECTS_IN * 3 + Jobs::words(MAX_JOBS),
    work_cap: MERGE_WORK,
    cursors: RECTS_IN + MAX_RECTS_IN * 3 + Jobs::words(MAX_JOBS) + 4 * MERGE_WORK,
    owners: MAX_NODES as u32,
};
/// Objects one MOTION message may move.
pub const MAX_MOTION: u32 = 64;
/// MOTION ring slots: length word, then the message (frame, n, n × (id, x, y, z)).
const MOTION_SLOT_WORDS: u32 = 1 + 2 + MAX_MOTION * 7;
const MOTION_SLOTS: u32 = 2;
const MOTION_RING: Addr = JOBS.cursors + MAX_NODES as u32;
/// Each worker's distance from the root in hops (from the stamp of its GO), for
/// stopping the network farthest nodes first.
const HOPS: Addr = MOTION_RING + MOTION_SLOTS * MOTION_SLOT_WORDS;
/// The first word past the root's data.
pub const END: Addr = HOPS + MAX_NODES as u32;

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
const CFG_WORDS: u32 = NetConfig::WORDS;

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
        net.save(m, CFG);
        for a in (G..G + 32).chain(G + 0x80..G + 0x90) {
            m.write(a, 0);
        }
        m.store(
            G_SCALARS + S_THRESHOLD * S::WORDS as u32,
            S::from_f64(DEFAULT_NET_THRESHOLD),
        );
        m.write(G_SCALAR_WORDS, S::WORDS as u32);
        let mb = Mailbox::new(m, MAILBOX, net.pc_port);
        SMALL.init(m);
        RELAY.init(m);
        m.set_ivtp(IVT);
        install::<S, M>(m);
        mailbox::install_dmaint::<M, MAILBOX>(m);
        let iie = m.iie();
        m.set_iie(Iie(iie.bits() | Iie::ALL_ICRDY));
        m.enable_interrupts();
        mb.hello(m, &net);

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
                    // The PC port may have been held while the ring was full.
                    unmask(m, net.pc_port);
                });
            }
            if m.read(G_FLAGS) & FLAG_START != 0 && next_object(m).is_none() {
                break;
            }
            m.idle();
        }
        // LOBJ carries the run's parameters, known now that START has come: flags,
        // frames, ε, the scene's bounds (the workers' spaces are the tiles of them) and
        // the illumination nets' threshold.
        let mut lobj = [0u32; 2 + 8 * 2];
        lobj[0] = m.read(G_FLAGS2);
        lobj[1] = m.read(G_FRAMES);
        for j in 0..w {
            lobj[2 + j as usize] = m.read(G_SCALARS + S_EPS * w + j);
        }
        for j in 0..6 * w {
            lobj[(2 + w + j) as usize] = m.read(G_SCALARS + S_BOUNDS * w + j);
        }
        for j in 0..w {
            lobj[(2 + 7 * w + j) as usize] = m.read(G_SCALARS + S_THRESHOLD * w + j);
        }
        for worker in net.workers() {
            SMALL.send(
                m,
                &net,
                &mb,
                worker,
                MsgType::LastObject,
                2 + 8 * w,
                |_, i| lobj[i as usize],
            );
        }
        // Every worker builds its hierarchy, swaps bounds with the others, says GO.
        wait_for(m, |m| m.read(G_GO) >= workers);

        // 3. Frames.
        let frames = m.read(G_FRAMES).max(1);
        let flags = m.read(G_FLAGS2);
        let coherence = flags & START_COHERENCE != 0;
        let random = flags & START_RANDOM_MOTION != 0;
        let (width, height) = (m.read(G_WIDTH), m.read(G_HEIGHT));
        let block_rows = m.read(G_BLOCK_ROWS).max(1);
        let max_pixels = m.read(G_MAX_PIXS).clamp(1, MAX_BLOCK);
        let image = width as u64 * height as u64;
        if frames > 1 && random {
            let speed: S = m.load(G_SCALARS + S_SPEED * w);
            let seed = m.read(G_SEED);
            save_motion(m, RandomMotion::<S>::new(seed, speed).state());
        }
        for frame in 0..frames {
            m.annotate(note::FRAME_START, frame);
            let mut total = image;
            let mut jobs = false;
            if frame > 0 {
                // Motion, MOVEDATA to the holders, NFRAME to everyone; the workers
                // update, transfer, rebuild, send their PIXLISTs and say GO.
                m.write(G_RECTS, 0);
                m.write(G_RECTS_OVER, 0);
                if random {
                    random_motion::<S, M>(m);
                } else {
                    scripted_motion::<S, M>(m, &net, frame);
                }
                send_moves::<S, M>(m, &net, &mb);
                for worker in net.workers() {
                    SMALL.send(m, &net, &mb, worker, MsgType::NFrame, 1, |_, _| frame);
                }
                wait_for(m, |m| m.read(G_GO) >= workers * (frame + 1));
                if coherence {
                    match merge(m, &net, width, height, max_pixels) {
                        Some(n) => {
                            total = n;
                            jobs = true;
                        }
                        None => m.annotate(note::FULL_FALLBACK, frame),
                    }
                    m.annotate(note::FRAME_PIXELS, total as u32);
                }
            }
            m.write(G_PIXELS, 0);
            if jobs {
                // Each worker's first block from its own job list, else a neighbour's
                // (`pixalloc2`); then one block per request.
                for worker in net.workers() {
                    hand_out_job(m, &net, &mb, &tiles, worker, max_pixels, false);
                }
            } else {
                for t in 0..tiles.count() {
                    let (_, _, y0, _) = tiles.image_rect(t, width, height);
                    m.write(TILE_NEXT + t, y0);
                }
                // Static allocation: each worker's first block from its own tile.
                for worker in net.workers() {
                    hand_out(m, &net, &mb, &tiles, worker, width, height, block_rows);
                }
            }
            while (m.read(G_PIXELS) as u64) < total {
                while let Some(who) = next_request(m) {
                    if jobs {
                        hand_out_job(m, &net, &mb, &tiles, who, max_pixels, true);
                    } else {
                        hand_out(m, &net, &mb, &tiles, who, width, height, block_rows);
                    }
                }
                wait_for(m, |m| {
                    relieve(m, &net);
                    m.read(G_PIXELS) as u64 >= total || m.read(G_RQ_HEAD) != m.read(G_RQ_TAIL)
                });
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
        // A worker that has its STOP says BYE and returns, and forwards nothing more;
        // every route from the root to a node at distance d passes only nodes nearer
        // than d. So: STOP to the farthest nodes first, and the next nearer ones only
        // once every farther one has said BYE.
        let far = net.workers().map(|n| m.read(HOPS + n)).max().unwrap_or(0);
        let mut stopped = 0;
        for d in (0..=far).rev() {
            for worker in net.workers() {
                if m.read(HOPS + worker) == d {
                    SMALL.send(m, &net, &mb, worker, MsgType::Stop, 0, |_, _| 0);
                    stopped += 1;
                }
            }
            wait_for(m, |m| m.read(G_BYES) >= stopped);
        }
        // Let every queued message leave before the program ends.
        wait_for(m, |m| (0..6).all(|p| mb.pending(m, p) == 0));
        m.disable_interrupts();
    }
}

use ppds_protocol::mailbox::wait_until as wait_for;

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

/// The box of an object in the ring slot (kind word, then the PC's payload; `len` words
/// in all, the slot's length word).
fn object_box<S: Scalar, M: Machine>(m: &mut M, slot: Addr, len: u32) -> Bounds<S> {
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
            // `docs/protocol.md`, POLY: id, surface, n, n × v3, so kind and all are
            // 4 + 3nw words. Checked: a corrupt count must not overflow the check (nor a
            // short polygon's box take stale ring words as vertices and send it to the
            // wrong workers, or to none).
            let count = m.read(p);
            if count.checked_mul(3 * w).and_then(|x| x.checked_add(4)) != Some(len) {
                m.fault("POLY length does not match its vertex count", count);
            }
            let n = count.min((MAX_OBJECT_WORDS - 4) / (3 * w));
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
    let b = object_box::<S, M>(m, slot, len);
    let mask = assign(bounds, tiles, &b);
    // Spheres can move: keep their centres and who holds them.
    let movers = m.read(G_MOVERS);
    if m.read(slot) == MsgType::Sphere as u32 && movers < MAX_MOVERS {
        let e = mover(movers);
        let id = m.read(slot + 1);
        m.write(e + MV_ID, id);
        m.write(e + MV_MOVED, 0);
        for k in 0..4 {
            m.write(e + MV_HOLDERS + k, (mask >> (32 * k)) as u32);
        }
        for j in 0..3 * S::WORDS as u32 {
            let v = m.read(slot + 3 + j);
            m.write(e + MV_CENTER + j, v);
        }
        m.write(G_MOVERS, movers + 1);
    }
    for worker in net.workers() {
        m.charge(Overhead::LoopIteration);
        if mask & (1u128 << worker) == 0 {
            continue;
        }
        if len <= ppds_protocol::mailbox::LANDING_PAYLOAD {
            SMALL.send(m, net, mb, worker, MsgType::Object, len, |m, i| {
                m.read(slot + i)
            });
            continue;
        }
        // Longer than a landing buffer (a polygon of many vertices): in parts, each
        // with its offset and the OBJ's length (`docs/protocol.md`, OBJP). They follow
        // one route in order, and the worker takes the whole as an OBJ.
        let mut off = 0;
        while off < len {
            m.charge(Overhead::LoopIteration);
            let n = (len - off).min(ppds_protocol::OBJ_PART_WORDS);
            SMALL.send(
                m,
                net,
                mb,
                worker,
                MsgType::ObjectPart,
                2 + n,
                |m, i| match i {
                    0 => off,
                    1 => len,
                    _ => m.read(slot + off + i - 2),
                },
            );
            off += n;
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
                // A block is whole rows of a tile: a row wider than MAX_BLOCK would not
                // fit a worker's IMAGE buffer nor the root's relay buffer (the host
                // refuses such images first: `check_root_limits`).
                if x1 - x0 > MAX_BLOCK {
                    m.fault("an image tile wider than the largest block", x1 - x0);
                }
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

// ---- animation -----------------------------------------------------------------------

fn save_motion<M: Machine>(m: &mut M, st: MotionState) {
    m.write(G_RAND, st.rand);
    m.write(G_RANDOM, st.random[0]);
    m.write(G_RANDOM + 1, st.random[1]);
}

fn load_motion<M: Machine>(m: &mut M) -> MotionState {
    MotionState {
        rand: m.read(G_RAND),
        random: [m.read(G_RANDOM), m.read(G_RANDOM + 1)],
    }
}

fn mover(i: u32) -> Addr {
    MOVERS + i * MOVER_WORDS
}

fn load_center<S: Scalar, M: Machine>(m: &mut M, i: u32) -> [S; 3] {
    let w = S::WORDS as u32;
    let c = mover(i) + MV_CENTER;
    [m.load(c), m.load(c + w), m.load(c + 2 * w)]
}

/// Stores a new centre for mover `i`; marks it moved when a word changed.
fn set_center<S: Scalar, M: Machine>(m: &mut M, i: u32, c: [S; 3]) {
    let w = S::WORDS as u32;
    let base = mover(i) + MV_CENTER;
    let mut changed = false;
    for (k, v) in c.iter().enumerate() {
        let words = v.to_words();
        for j in 0..w {
            let a = base + k as u32 * w + j;
            if m.read(a) != words[j as usize] {
                changed = true;
            }
        }
        m.store(base + k as u32 * w, *v);
    }
    if changed {
        m.write(mover(i) + MV_MOVED, 1);
    }
}

/// The thesis's `update_frame()`: the first `moving` spheres (all when 0) each move by
/// `SPEED · sin(2π·u)` per axis, from the seeded generator ([`ppds_protocol::motion`]).
fn random_motion<S: Scalar, M: Machine>(m: &mut M) {
    m.charge(Overhead::Call);
    let w = S::WORDS as u32;
    let speed: S = m.load(G_SCALARS + S_SPEED * w);
    let mut motion = RandomMotion::<S>::from_state(load_motion(m), speed);
    let count = m.read(G_MOVERS);
    let moving = match m.read(G_MOVING) {
        0 => count,
        n => n.min(count),
    };
    for i in 0..count {
        m.write(mover(i) + MV_MOVED, 0);
    }
    for i in 0..moving {
        m.charge(Overhead::LoopIteration);
        let c = load_center::<S, M>(m, i);
        let c = motion.step(c);
        set_center::<S, M>(m, i, c);
    }
    save_motion(m, motion.state());
}

/// Motion from the PC: the MOTION message for `frame` (waiting for it), each named
/// sphere put at its new centre.
fn scripted_motion<S: Scalar, M: Machine>(m: &mut M, net: &NetConfig, frame: u32) {
    m.charge(Overhead::Call);
    let w = S::WORDS as u32;
    let count = m.read(G_MOVERS);
    for i in 0..count {
        m.write(mover(i) + MV_MOVED, 0);
    }
    wait_for(m, |m| m.read(G_MOTION_HEAD) != m.read(G_MOTION_TAIL));
    let h = m.read(G_MOTION_HEAD);
    let slot = MOTION_RING + (h % MOTION_SLOTS) * MOTION_SLOT_WORDS;
    let for_frame = m.read(slot + 1);
    if for_frame != frame {
        m.fault("MOTION for another frame than the next", for_frame);
    }
    let n = m.read(slot + 2);
    for k in 0..n {
        m.charge(Overhead::LoopIteration);
        let e = slot + 3 + k * (1 + 3 * w);
        let id = m.read(e);
        let Some(i) = find_mover(m, id) else {
            m.fault(
                "MOTION names an object that cannot move (not one of the spheres)",
                id,
            );
        };
        let c: [S; 3] = [m.load(e + 1), m.load(e + 1 + w), m.load(e + 1 + 2 * w)];
        set_center::<S, M>(m, i, c);
    }
    m.critical(|m| {
        m.write(G_MOTION_HEAD, h.wrapping_add(1));
        unmask(m, net.pc_port);
    });
}

/// The mover-table index of sphere `id`.
fn find_mover<M: Machine>(m: &mut M, id: u32) -> Option<u32> {
    let count = m.read(G_MOVERS);
    // The table is in id order (the PC sends the objects in id order); search it by
    // halves, then check.
    let (mut lo, mut hi) = (0u32, count);
    while lo < hi {
        m.charge(Overhead::LoopIteration);
        let mid = lo + (hi - lo) / 2;
        let v = m.read(mover(mid) + MV_ID);
        if v == id {
            return Some(mid);
        }
        if v < id {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    None
}

/// `motion()` and `box_send()`: to each worker, MOVEDATA with the moved spheres it
/// holds, (id, centre) each, as many messages as it takes.
fn send_moves<S: Scalar, M: Machine>(m: &mut M, net: &NetConfig, mb: &Mailbox) {
    m.charge(Overhead::Call);
    let w = S::WORDS as u32;
    let per = 1 + 3 * w;
    let max = (SMALL.size - 1 - HEADER_WORDS as u32) / per;
    let count = m.read(G_MOVERS);
    for worker in net.workers() {
        let mut buf = [0u32; 48];
        let mut n = 0u32;
        for i in 0..count {
            m.charge(Overhead::LoopIteration);
            let e = mover(i);
            if m.read(e + MV_MOVED) == 0 {
                continue;
            }
            let word = m.read(e + MV_HOLDERS + worker / 32);
            if word & (1 << (worker % 32)) == 0 {
                continue;
            }
            buf[(n * per) as usize] = m.read(e + MV_ID);
            for j in 0..3 * w {
                buf[(n * per + 1 + j) as usize] = m.read(e + MV_CENTER + j);
            }
            n += 1;
            if n == max {
                SMALL.send(m, net, mb, worker, MsgType::MoveData, n * per, |_, k| {
                    buf[k as usize]
                });
                n = 0;
            }
        }
        if n > 0 {
            SMALL.send(m, net, mb, worker, MsgType::MoveData, n * per, |_, k| {
                buf[k as usize]
            });
        }
    }
}

/// Merges the frame's PIXLIST rectangles into the job lists, sender by sender in node
/// order (so the lists do not depend on the order the messages arrived in). Returns the
/// frame's pixels, or `None` when they do not fit (the frame is then rendered in full).
fn merge<M: Machine>(
    m: &mut M,
    net: &NetConfig,
    width: u32,
    height: u32,
    max_pixels: u32,
) -> Option<u64> {
    m.charge(Overhead::Call);
    JOBS.clear(m);
    if m.read(G_RECTS_OVER) != 0 {
        return None;
    }
    let n = m.read(G_RECTS);
    let mut total = 0u64;
    for worker in net.workers() {
        for i in 0..n {
            m.charge(Overhead::LoopIteration);
            let e = RECTS_IN + i * 3;
            if m.read(e) != worker {
                continue;
            }
            let (xs, ys) = (m.read(e + 1), m.read(e + 2));
            let r = Rect::new(xs & 0xFFFF, ys & 0xFFFF, xs >> 16, ys >> 16);
            let Some(r) = r.clamp(width, height) else {
                continue;
            };
            match JOBS.add(m, worker, r, max_pixels) {
                Ok(p) => total += p,
                Err(_) => return None,
            }
        }
    }
    Some(total)
}

/// The next block for `who` in a coherence frame: from its own job list, else from a
/// neighbour's (`pixhandler()`'s order), else WAIT (only in answer to a request).
fn hand_out_job<M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    tiles: &Tiles,
    who: u32,
    max_pixels: u32,
    answer: bool,
) {
    m.charge(Overhead::Call);
    let mut from = who;
    let mut block = JOBS.take(m, who, max_pixels);
    if block.is_none() {
        let mut helpers = [0u32; MAX_NODES];
        let n = tiles.helpers(who, &mut helpers);
        for &h in &helpers[..n] {
            m.charge(Overhead::LoopIteration);
            if let Some(b) = JOBS.take(m, h, max_pixels) {
                block = Some(b);
                from = h;
                break;
            }
        }
    }
    match block {
        Some(b) => {
            let p = [b.x0, b.y0, b.x1, b.y1, from];
            SMALL.send(m, net, mb, who, MsgType::Pack, 5, |_, i| p[i as usize]);
        }
        None if answer => SMALL.send(m, net, mb, who, MsgType::Wait, 0, |_, _| 0),
        None => {}
    }
}

fn unmask<M: Machine>(m: &mut M, port: u8) {
    let net = NetConfig::load(m, CFG);
    mailbox::release(
        m,
        &net,
        &Mailbox::at(MAILBOX),
        port,
        &RootRx::<()>(PhantomData),
    );
}

/// Resumes the worker ports held while every relay buffer was busy, once one is free.
fn relieve<M: Machine>(m: &mut M, net: &NetConfig) {
    let free = (0..RELAY.count).any(|i| m.read(RELAY.base + i * RELAY.size) == 1);
    if free {
        for p in 0..6u8 {
            if p != net.pc_port && Mailbox::at(MAILBOX).held(m, p) {
                unmask(m, p);
            }
        }
    }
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

/// Copies `n` payload words into memory at `to` (the thesis's `in_msgk_float`).
fn read_words<M: Machine>(m: &mut M, c: &mut Cursor, to: Addr, n: u32) {
    for i in 0..n {
        let w = c.word(m);
        m.write(to + i, w);
    }
}

/// The ICRDY routine of port `PORT` (Appendix B `c_int08`… → `cpuint(port)`): the link
/// layer reads what the FIFO holds and forwards what is not for the root; [`RootRx`]
/// places and handles the root's messages.
fn cpuint<S: Scalar, M: Machine, const PORT: u8>(m: &mut M) {
    let net = NetConfig::load(m, CFG);
    let mb = Mailbox::at(MAILBOX);
    mailbox::drain(m, &net, &mb, PORT, &RootRx::<S>(PhantomData));
}

/// The root's side of receiving. Objects and MOTION from the PC go straight into their
/// rings, IMAGE blocks into a relay buffer; a full ring, or no free relay buffer, holds
/// the port until the main loop has made room.
struct RootRx<S>(PhantomData<S>);

impl<S, M: Machine> Receiver<M> for RootRx<S> {
    fn place(&self, m: &mut M, _port: u8, h: &Header, _prefix: &[u32]) -> Place {
        match h.msg_type() {
            Some(MsgType::Sphere | MsgType::Cone | MsgType::Polygon | MsgType::Patch) => {
                // Written so that a corrupt length cannot overflow the check.
                if h.length > MAX_OBJECT_WORDS - 2 {
                    m.fault("object message longer than the root's buffer", h.length);
                }
                let t = m.read(G_OBJ_TAIL);
                if t.wrapping_sub(m.read(G_OBJ_HEAD)) >= OBJ_SLOTS {
                    return Place::Hold;
                }
                Place::Direct(OBJ_RING + (t % OBJ_SLOTS) * MAX_OBJECT_WORDS + 1)
            }
            Some(MsgType::Motion) => {
                // `docs/coherence.md`, "Motion": frame, n, n × (id, centre). The count
                // against the length is checked once the message is in
                // (`root_message`); here only what must hold before it is placed.
                if h.length < 2 {
                    m.fault("MOTION too short to hold its frame and count", h.length);
                }
                if h.length > MOTION_SLOT_WORDS - 1 {
                    m.fault("MOTION message longer than the root's buffer", h.length);
                }
                let t = m.read(G_MOTION_TAIL);
                if t.wrapping_sub(m.read(G_MOTION_HEAD)) >= MOTION_SLOTS {
                    return Place::Hold;
                }
                Place::Direct(MOTION_RING + (t % MOTION_SLOTS) * MOTION_SLOT_WORDS + 1)
            }
            Some(MsgType::Image) => {
                if h.length > 4 + MAX_BLOCK {
                    m.fault("IMAGE block larger than the root's relay buffer", h.length);
                }
                let Some(buf) = (0..RELAY.count)
                    .map(|i| RELAY.base + i * RELAY.size)
                    .find(|&b| m.read(b) == 1)
                else {
                    return Place::Hold;
                };
                m.write(buf, 0);
                let relayed = Header::new(PC, MsgType::Image, h.source, h.length);
                for (i, word) in relayed.words().into_iter().enumerate() {
                    m.write(buf + 1 + i as u32, word);
                }
                Place::Direct(buf + 1 + HEADER_WORDS as u32)
            }
            _ => Place::Landing,
        }
    }

    fn deliver(&self, m: &mut M, port: u8, h: &Header, _prefix: &[u32], payload: Addr) {
        root_message::<M>(m, port, h, payload);
    }
}

/// A message for the root, its payload at `payload`.
fn root_message<M: Machine>(m: &mut M, _port: u8, h: &Header, payload: Addr) {
    let net = NetConfig::load(m, CFG);
    let mb = Mailbox::at(MAILBOX);
    let h = *h;
    let mut c = Cursor::new(payload);
    // The scalar size is the firmware's; the root keeps it in memory for its routines.
    let w = m.read(G_SCALAR_WORDS);
    let scalars =
        |m: &mut M, c: &mut Cursor, k: u32, n: u32| read_words(m, c, G_SCALARS + k * w, n * w);
    // Every message whose length its type fixes (or its first words compute) is checked
    // before its payload is read: a short one would otherwise take the stale words of an
    // earlier message in the landing buffer (or the ring slot), a long one leave words
    // unread, both silently. The checks compare the header's length with `w` (already
    // read above) only, so a valid message costs not one emulated cycle more. Layouts:
    // `docs/protocol.md`, "Start-up: PC → root" and "Workers → root"; MOTION,
    // `docs/coherence.md`.
    let want = |m: &mut M, what: &'static str, words: u32| {
        if h.length != words {
            m.fault(what, h.length);
        }
    };
    match h.msg_type() {
        Some(MsgType::From) => {
            want(m, "FROM of the wrong length", 3 * w);
            scalars(m, &mut c, S_FROM, 3)
        }
        Some(MsgType::At) => {
            want(m, "AT of the wrong length", 3 * w);
            scalars(m, &mut c, S_AT, 3)
        }
        Some(MsgType::Up) => {
            want(m, "UP of the wrong length", 3 * w);
            scalars(m, &mut c, S_UP, 3)
        }
        Some(MsgType::Angle) => {
            want(m, "ANGLE of the wrong length", w);
            scalars(m, &mut c, S_ANGLE, 1)
        }
        Some(MsgType::Resolution) => {
            want(m, "RES of the wrong length", 2);
            let wd = c.word(m);
            let ht = c.word(m);
            m.write(G_WIDTH, wd);
            m.write(G_HEIGHT, ht);
        }
        Some(MsgType::Background) => {
            want(m, "BKGND of the wrong length", 3 * w);
            scalars(m, &mut c, S_BG, 3)
        }
        Some(MsgType::Light) => {
            want(m, "LITE of the wrong length", 3 * w);
            let n = m.read(G_LIGHTS);
            if n >= MAX_LIGHTS {
                m.fault("more lights than the root holds", n + 1);
            }
            read_words(m, &mut c, LIGHTS + n * 3 * w, 3 * w);
            m.write(G_LIGHTS, n + 1);
        }
        Some(MsgType::Surface) => {
            // rgb, kd, ks, shine, kt, ior.
            want(m, "SURF of the wrong length", 8 * w);
            let n = m.read(G_SURFACES);
            if n >= MAX_SURFACES {
                m.fault("more surfaces than the root holds", n + 1);
            }
            read_words(m, &mut c, SURFACES + n * 8 * w, 8 * w);
            m.write(G_SURFACES, n + 1);
        }
        Some(MsgType::Bounds) => {
            want(m, "BOUNDS of the wrong length", 6 * w);
            scalars(m, &mut c, S_BOUNDS, 6);
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_BOUNDS);
        }
        Some(k @ (MsgType::Sphere | MsgType::Cone | MsgType::Polygon | MsgType::Patch)) => {
            // The payload is already in its ring slot (`RootRx::place`); the main loop
            // reads the shape from there for its box (`object_box`). id, surface, then
            // SPHRE: centre v3, radius; CON: base v3, base radius, apex v3, apex
            // radius; PATCH: 3 × (vertex v3, normal v3); POLY: n, n × v3 (its count is
            // checked against the length where `object_box` reads it).
            match k {
                MsgType::Sphere => want(m, "SPHRE of the wrong length", 2 + 4 * w),
                MsgType::Cone => want(m, "CON of the wrong length", 2 + 8 * w),
                MsgType::Patch => want(m, "PATCH of the wrong length", 2 + 18 * w),
                _ => {
                    if h.length < 3 {
                        m.fault("POLY too short to hold its vertex count", h.length);
                    }
                }
            }
            let slot = payload - 1;
            m.write(slot, k as u32);
            m.write(slot + MAX_OBJECT_WORDS - 1, h.length + 1);
            let t = m.read(G_OBJ_TAIL);
            m.write(G_OBJ_TAIL, t.wrapping_add(1));
        }
        Some(MsgType::Start) => {
            // frames, flags, block rows, max pixels, ε (s), seed, speed (s), then
            // optionally the moving count, then optionally the nets' threshold (s)
            // (`ppds_host::pc::encode`): 5 + 2w, 6 + 2w or 6 + 3w words.
            if h.length != 5 + 2 * w && h.length != 6 + 2 * w && h.length != 6 + 3 * w {
                m.fault("START of the wrong length", h.length);
            }
            let frames = c.word(m);
            let flags = c.word(m);
            let rows = c.word(m);
            let max_pixs = c.word(m);
            m.write(G_FRAMES, frames);
            m.write(G_FLAGS2, flags);
            m.write(G_BLOCK_ROWS, rows);
            m.write(G_MAX_PIXS, max_pixs);
            read_words(m, &mut c, G_SCALARS + S_EPS * w, w);
            let seed = c.word(m);
            m.write(G_SEED, seed);
            read_words(m, &mut c, G_SCALARS + S_SPEED * w, w);
            // Optional: the number of spheres the random motion moves (0 = all), then
            // the illumination nets' threshold.
            let mut have = 5 + 2 * w;
            if h.length > have {
                let moving = c.word(m);
                m.write(G_MOVING, moving);
                have += 1;
            }
            if h.length >= have + w {
                read_words(m, &mut c, G_SCALARS + S_THRESHOLD * w, w);
            }
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_START);
        }
        Some(MsgType::Motion) => {
            // The payload is already in its ring slot (`RootRx::place`).
            let slot = payload - 1;
            m.write(slot, h.length);
            let n = m.read(slot + 2);
            let w = m.read(G_SCALAR_WORDS);
            // Checked: a corrupt count must not overflow the check meant to catch it.
            let expected = n.checked_mul(1 + 3 * w).and_then(|x| x.checked_add(2));
            if expected != Some(h.length) {
                m.fault("MOTION length does not match its object count", n);
            }
            let t = m.read(G_MOTION_TAIL);
            m.write(G_MOTION_TAIL, t.wrapping_add(1));
        }
        Some(MsgType::Update) => {
            // Pairs (object id, 1 = now holds it / 0 = dropped it): the holder lists
            // (`docs/coherence.md`, "MOVEDATA"; the workers' `anim.rs` sends whole pairs).
            if !h.length.is_multiple_of(2) {
                m.fault("UPDATE of the wrong length (not whole pairs)", h.length);
            }
            for _ in 0..h.length / 2 {
                let id = c.word(m);
                let holds = c.word(m);
                if let Some(i) = find_mover(m, id) {
                    let k = h.source / 32;
                    if k < 4 {
                        let a = mover(i) + MV_HOLDERS + k;
                        let word = m.read(a);
                        let bit = 1 << (h.source % 32);
                        m.write(a, if holds != 0 { word | bit } else { word & !bit });
                    }
                }
            }
            let n = m.read(G_UPDATES);
            m.write(G_UPDATES, n + 1);
        }
        Some(MsgType::PixList) => {
            // Rectangles (x0, y0, x1, y1), inclusive: recorded here, merged by the main
            // loop once every worker has said GO (`docs/coherence.md`, "Pixels to
            // recalculate": n × (xmin, ymin, xmax, ymax)).
            if !h.length.is_multiple_of(4) {
                m.fault(
                    "PIXLIST of the wrong length (not whole rectangles)",
                    h.length,
                );
            }
            for _ in 0..h.length / 4 {
                let x0 = c.word(m);
                let y0 = c.word(m);
                let x1 = c.word(m);
                let y1 = c.word(m);
                let n = m.read(G_RECTS);
                if n >= MAX_RECTS_IN || x1 > 0xFFFF || y1 > 0xFFFF || x0 > x1 || y0 > y1 {
                    if n >= MAX_RECTS_IN {
                        m.write(G_RECTS_OVER, 1);
                    }
                    continue;
                }
                let e = RECTS_IN + n * 3;
                m.write(e, h.source);
                m.write(e + 1, x0 | x1 << 16);
                m.write(e + 2, y0 | y1 << 16);
                m.write(G_RECTS, n + 1);
            }
        }
        // STOP (PC → root) and the workers' GO, BYE and RQ have no payload.
        Some(MsgType::Stop) => {
            want(m, "STOP of the wrong length", 0);
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_STOP);
        }
        Some(MsgType::Go) => {
            want(m, "GO of the wrong length", 0);
            let n = m.read(G_GO);
            m.write(G_GO, n + 1);
            if (h.source as usize) < MAX_NODES {
                let hops = ppds_protocol::message::stamp::hops(h.route) + 1;
                m.write(HOPS + h.source, hops);
            }
        }
        Some(MsgType::Bye) => {
            want(m, "BYE of the wrong length", 0);
            let n = m.read(G_BYES);
            m.write(G_BYES, n + 1);
        }
        Some(MsgType::Rq) => {
            want(m, "RQ of the wrong length", 0);
            let t = m.read(G_RQ_TAIL);
            m.write(RQ_RING + t % RQ_SLOTS, h.source);
            m.write(G_RQ_TAIL, t.wrapping_add(1));
        }
        Some(MsgType::Image) => {
            // xmin, ymin, xmax, ymax, then the pixels (`relay_image` checks their count).
            if h.length < 4 {
                m.fault("IMAGE too short to hold its corners", h.length);
            }
            relay_image(m, &net, &mb, payload)
        }
        _ => m.fault("the root received a message it does not handle", h.kind),
    }
}

/// An IMAGE block for the PC, already in the relay buffer `RootRx::place` chose: count
/// its pixels and queue it to the printer port. (When no buffer is free the next IMAGE
/// holds its port until the printer port has drained one, `relieve`.)
fn relay_image<M: Machine>(m: &mut M, net: &NetConfig, mb: &Mailbox, payload: Addr) {
    let msg = payload - HEADER_WORDS as u32;
    let buf = msg - 1;
    let length = m.read(msg + 3);
    let x0 = m.read(msg + 4);
    let y0 = m.read(msg + 5);
    let x1 = m.read(msg + 6);
    let y1 = m.read(msg + 7);
    let pixels =
        (x1.wrapping_sub(x0).wrapping_add(1)).wrapping_mul(y1.wrapping_sub(y0).wrapping_add(1));
    // `docs/protocol.md`, "Workers → root": one pixel word per pixel of the inclusive
    // rectangle, no more, no fewer (in u64: corrupt corners must not wrap into a match).
    let area = if x1 < x0 || y1 < y0 {
        None
    } else {
        (u64::from(x1 - x0) + 1).checked_mul(u64::from(y1 - y0) + 1)
    };
    if area.and_then(|a| a.checked_add(4)) != Some(length as u64) {
        m.fault("IMAGE length does not match its corners", length);
    }
    let got = m.read(G_PIXELS);
    m.write(G_PIXELS, got.wrapping_add(pixels));
    if !mb.send(m, net.pc_port, msg, HEADER_WORDS as u32 + length, buf) {
        m.fault("the printer-port queue is full", net.pc_port as u32);
    }
}
