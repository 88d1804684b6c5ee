//! The worker program of the thesis's parallel ray tracer (thesis §4.4; Appendix B, node
//! code: `main()`, `message_init()`, `cpuint()`, `Raytrace()`, `Trace_a_ray()`).
//!
//! A worker:
//! 1. receives the view, lights, surfaces and its *permanent* objects from the root (the
//!    objects in its part of space, thesis §4.4.2), stores them in its local memory and
//!    builds the Kay–Kajiya hierarchy over them;
//! 2. tells every other worker the bounds of its space (BV) and the root that it is
//!    ready (GO);
//! 3. traces the blocks of pixels the root sends (PACK), returns each as an IMAGE, and
//!    asks for more (RQ);
//! 4. when a ray reaches another worker's space before any nearer hit, asks that worker
//!    for its permanent memory (REQMEM), receives the whole of it into a cache (the
//!    thesis's virtual memory: "the entire permanent memory of the remote node was
//!    transferred upon a request"), and traces the pixel again; the memory stays in the
//!    cache for the frame (the thesis's 100 % hit rate after the first request);
//! 5. answers other workers' REQMEM with its own permanent memory, by DMA, from its
//!    interrupt routine.
//!
//! With the page-granular virtual memory ([`Worker::with_pages`]; `docs/raytrace-firmware.md`,
//! "Virtual memory") steps 4 and 5 go by pages instead: the search asks for the page of
//! a remote hierarchy it reaches (REQPAGE), waits for it (PAGE) and goes on, no pixel
//! traced again: a full cache evicts the least recently entered pages that the current
//! search is not in; the owner builds each page into one buffer from its interrupt
//! routine and streams it by DMA.
//!
//! A pixel's value does not depend on which worker traced it: every ray is traced to its
//! true nearest hit over all the spaces it reaches (the thesis's shortcut of searching
//! remote spaces only after a local miss is an option, `START` flag bit 1).
#![no_std]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod anim;
pub mod layout;
pub mod nets;

use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::regs::{Iie, Interrupt};
use c40::{Machine, Scalar};
use core::marker::PhantomData;
use layout::*;
use ppds_protocol::mailbox::{
    self as mailbox, wait_until, Cursor, Mailbox, Place, Receiver, Stream,
};
use ppds_protocol::net::note;
use ppds_protocol::{Header, MsgType, NetConfig, HEADER_WORDS, MAX_NODES, PC};
use ppds_raytrace::pager::{slot, Pager, Slots};
use ppds_raytrace::{
    build, pixel_word, store_remote, Arena, Camera, Error, Hierarchy, Options, PixelFormat, Scene,
    Search, Surface, Tracer, Vec3, MAX_LEVEL,
};

/// How a worker is configured (burnt into its program).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WorkerConfig {
    /// The network as this worker sees it.
    pub net: NetConfig,
    /// The division of space, the same the root's configuration holds
    /// (`ppds_root::RootConfig::tiles`): a moved object's containment checks
    /// (`anim::next_scene`) must cut space where the root assigned the objects, or a
    /// balanced split's objects are transferred by the equal split's edges.
    pub tiles: ppds_protocol::tiles::Tiles,
}

/// The worker program.
#[derive(Debug)]
pub struct Worker<S> {
    cfg: WorkerConfig,
    /// The page budget in words; 0: the thesis's whole-memory virtual memory.
    pages: u32,
    _s: PhantomData<S>,
}

/// An observer that does nothing (static scenes need no nets).
struct Quiet;
impl<S: Scalar> ppds_raytrace::Observer<S> for Quiet {}

impl<S: Scalar> Worker<S> {
    /// The program with its configuration.
    pub fn new(cfg: WorkerConfig) -> Worker<S> {
        Worker {
            cfg,
            pages: 0,
            _s: PhantomData,
        }
    }

    /// The program with the page-granular virtual memory: remote hierarchies fetched in
    /// pages of at most `words` words (`ppds_raytrace::pager`; every worker of a run
    /// must use the same budget). `words` of 0 keeps whole memories.
    pub fn with_pages(mut self, words: u32) -> Worker<S> {
        self.pages = words;
        self
    }

    /// Runs the worker until the root sends STOP.
    pub fn run<M: Machine>(self, m: &mut M) {
        let net = self.cfg.net;
        let tiles = self.cfg.tiles;
        let pages = self.pages;
        net.save(m, CFG);
        for a in G..G + G_WORDS {
            m.write(a, 0);
        }
        let mb = Mailbox::new(m, MAILBOX, net.pc_port);
        SMALL.init(m);
        IMAGE.init(m);
        for n in 0..MAX_NODES as u32 {
            m.write(OBJR_HEADERS + n * OBJR_HEADER_WORDS, 1);
        }
        if pages != 0 {
            m.write(G_PAGE_WORDS, pages);
            for n in 0..MAX_NODES as u32 {
                m.write(OBJR_HEADERS + n * OBJR_HEADER_WORDS + REQ_PAGE_WAITING, 0);
            }
        }
        m.set_ivtp(IVT);
        install::<S, M>(m);
        mailbox::install_dmaint::<M, MAILBOX>(m);
        let dh: [c40::machine::Handler<M>; 6] = if pages == 0 {
            [
                dmaint::<M, 0>,
                dmaint::<M, 1>,
                dmaint::<M, 2>,
                dmaint::<M, 3>,
                dmaint::<M, 4>,
                dmaint::<M, 5>,
            ]
        } else {
            [
                dmaint_paged::<S, M, 0>,
                dmaint_paged::<S, M, 1>,
                dmaint_paged::<S, M, 2>,
                dmaint_paged::<S, M, 3>,
                dmaint_paged::<S, M, 4>,
                dmaint_paged::<S, M, 5>,
            ]
        };
        for (p, f) in dh.into_iter().enumerate() {
            m.install_handler(Interrupt::DmaInt(p as u8).vector(), f);
        }
        let iie = m.iie();
        m.set_iie(Iie(iie.bits() | Iie::ALL_ICRDY));
        m.enable_interrupts();
        // Tell the neighbours who is on each port (long streams to a neighbour go whole).
        mb.hello(m, &net);

        // 1. The scene: everything arrives by interrupt; the last object comes with LOBJ.
        wait_until(m, |m| m.read(G_FLAGS) & FLAG_LOBJ != 0);
        let w = S::WORDS as u32;
        let mut perm = Arena::from_words(load4(m, G_PERM));
        let list = Arena::from_words(load4(m, G_LIST));
        let count = m.read(G_NOBJ);
        let list_addr = list.base() + list.size() - count;
        let flags = m.read(G_RUN_FLAGS);
        let animated = m.read(G_FRAMES) > 1;
        let coherence = flags & 4 != 0 && animated;
        m.write(G_CACHE_END, MEMORY_END);
        if pages != 0 && animated {
            // The page buffer (this worker's pages are built there for the others):
            // when animating, for good at the top of the permanent arena, like the
            // animation tables (the object list above stays for the rebuilds).
            let base = match perm.alloc_scratch(PAGE_BUF_HEADER + pages) {
                Ok(a) => a,
                Err(e) => fail(m, Error::OutOfMemory(e)),
            };
            m.write(base, 1);
            m.write(G_PAGE_BUF, base);
            m.write(G_CACHE_END, base);
        }
        if animated {
            // The animation tables, for good at the top of the permanent arena: the
            // cache must stay below them (and below the object list, kept for the
            // rebuilds).
            let slots = animation_net_slots(coherence, count as u64, perm.available() as u64, w);
            let base = match perm.alloc_scratch(anim_words(slots)) {
                Ok(a) => a,
                Err(e) => fail(m, Error::OutOfMemory(e)),
            };
            m.write(G_ANIM, base);
            m.write(G_NET_SLOTS, slots);
            m.write(G_CACHE_END, base);
            if let Some(nets) = nets::Nets::of(m) {
                nets.clear(m);
            }
        }
        // The list of object addresses sits at the top of the list arena; the build's
        // work arrays come from the top of the permanent arena.
        let h = match build::<S, M>(m, &mut perm, list_addr, count) {
            Ok(h) => h,
            Err(e) => fail(m, e),
        };
        m.write(G_OWN_BASE, h.base);
        m.write(G_OWN_ROOT, h.root);
        store4(m, G_PERM, perm.to_words());
        m.write(G_BUILT, 1);
        let perm_end = perm.base() + perm.used();
        m.write(G_CACHE_BASE, perm_end);
        m.write(G_CACHE_TOP, perm_end);
        if pages != 0 && !animated {
            // A single frame: the page buffer at the top of memory, over the object
            // list (no longer needed once the hierarchy is built); the cache below it.
            let words = PAGE_BUF_HEADER + pages;
            let base = MEMORY_END - words;
            if base < perm_end {
                fail(
                    m,
                    Error::OutOfMemory(ppds_raytrace::ArenaError {
                        needed: words,
                        available: MEMORY_END - perm_end,
                    }),
                );
            }
            m.write(base, 1);
            m.write(G_CACHE_END, base);
            m.write(G_PAGE_BUF, base);
        }
        m.annotate(note::MEMORY_USED, perm_end - MEMORY_BASE);
        // Serve the memory requests that came before the hierarchy was ready.
        serve_pending::<M>(m, &net, &mb);
        if pages != 0 {
            serve_pages::<S, M>(m, &net, &mb);
        }

        // 2. BV to every other worker, then wait for theirs; GO to the root.
        send_bv::<S, M>(m, &net, &mb, h.root_addr());
        let others = net.worker_count().saturating_sub(1);
        wait_until(m, |m| m.read(G_BV_COUNT) >= others);
        SMALL.send(m, &net, &mb, net.root, MsgType::Go, 0, |_, _| 0);

        // 3. Blocks until STOP.
        let scene_addr = m.read(G_SCENE);
        let scene = match Scene::open::<S, M>(m, scene_addr) {
            Ok(s) => s,
            Err(e) => fail(m, e),
        };
        let opts = Options {
            search: if flags & 2 != 0 {
                Search::LocalFirst
            } else {
                Search::Nearest
            },
            format: if flags & 1 != 0 {
                PixelFormat::Rgb
            } else {
                PixelFormat::Grey
            },
            shadow_cache: true,
        };
        let threshold: S = m.load(G_THRESHOLD);
        let mut observer = anim::NetObserver::new(threshold);
        let mut which = 0u32;
        let mut frame = 0u32;
        loop {
            wait_until(m, |m| {
                pending_pack(m) || m.read(G_NFRAME) > frame || m.read(G_FLAGS) & FLAG_STOP != 0
            });
            let Some(block) = pop_pack(m) else {
                let next = m.read(G_NFRAME);
                if next > frame && animated {
                    frame = next;
                    anim::next_scene::<S, M>(m, &net, &tiles, &mb, &scene, frame, coherence);
                    continue;
                }
                break;
            };
            // Double-buffered IMAGE messages: wait until this buffer's last one has gone.
            let buf = IMAGE.base + which * IMAGE.size;
            which ^= 1;
            wait_until(m, |m| m.read(buf) == 1);
            m.write(buf, 0);
            trace_block::<S, M>(
                m,
                &net,
                &mb,
                &scene,
                opts,
                pages,
                block,
                buf + 1 + HEADER_WORDS as u32 + 4,
                coherence.then_some(&mut observer),
            );
            let [x0, y0, x1, y1] = block;
            let pixels = (x1 - x0 + 1) * (y1 - y0 + 1);
            let Some(port) = net.port_to(PC) else {
                m.fault("no route to the root", net.root)
            };
            // One IMAGE to a neighbouring root (the thesis's message); through other
            // nodes, IMAGEs of sub-rectangles that fit their landing buffers.
            let chunk = if mb.is_neighbour(m, &net, net.root) {
                pixels
            } else {
                mailbox::LANDING_PAYLOAD - 4
            };
            let desc = IMAGE_DESC + (which ^ 1) * mailbox::STREAM_WORDS;
            let pix = buf + 1 + HEADER_WORDS as u32 + 4;
            wait_until(m, |m| {
                mb.send_stream(
                    m,
                    port,
                    desc,
                    (PC, MsgType::Image, net.me),
                    Stream::Rect(block),
                    pix,
                    pixels,
                    chunk,
                    buf,
                )
            });
            m.annotate(note::BLOCK_TRACED, pixels);
            SMALL.send(m, &net, &mb, net.root, MsgType::Rq, 0, |_, _| 0);
        }
        // Say BYE to the root, and return once it (and every ACK owed) has left: the
        // root stops the farthest nodes first, so nothing needs this node any more.
        SMALL.send(m, &net, &mb, net.root, MsgType::Bye, 0, |_, _| 0);
        wait_until(m, |m| (0..6).all(|p| mb.pending(m, p) == 0));
        m.disable_interrupts();
    }
}

/// Sends this worker's BV (the bounds of its hierarchy's root at `root_addr`) to every
/// other worker.
pub(crate) fn send_bv<S: Scalar, M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    root_addr: Addr,
) {
    let w = S::WORDS as u32;
    let mut bv = [0u32; 1 + 12];
    bv[0] = net.me;
    for axis in 0..3 {
        for hi in 0..2u32 {
            let v: S = m.load(root_addr + ppds_raytrace::layout::obj::extent(w, axis, hi));
            let words = v.to_words();
            for j in 0..w {
                bv[(1 + (hi * 3 + axis) * w + j) as usize] = words[j as usize];
            }
        }
    }
    for other in net.workers().filter(|&o| o != net.me) {
        SMALL.send(m, net, mb, other, MsgType::Bv, 1 + 6 * w, |_, i| {
            bv[i as usize]
        });
    }
}

pub(crate) fn fail<M: Machine>(m: &mut M, e: Error) -> ! {
    let (what, value) = match e {
        Error::OutOfMemory(a) => ("the worker's memory is full", a.needed),
        Error::BadIndex { what, index, .. } => (what, index),
        Error::Degenerate { what, id } => (what, id),
        Error::BadRecord { what, word, .. } => (what, word),
        Error::OutsideArena { addr } => ("object outside its arena", addr),
        Error::NeedSpace { owner, .. } => ("remote space needed outside a pixel trace", owner),
        Error::NotAScene { addr } => ("no scene record", addr),
        Error::NoView => ("the scene has no view", 0),
        Error::BadBlock { x0, .. } => ("pixel block outside the image", x0),
        Error::QueueFull { capacity } => ("ray-tracer priority queue full", capacity),
        Error::BadPageRequest { what, offset } => (what, offset),
        Error::PageTooSmall { needed, .. } => (
            "the page budget cannot hold a composite with its children (words needed)",
            needed,
        ),
        _ => ("ray-tracer error", 0),
    };
    m.fault(what, value)
}

pub(crate) fn load4<M: Machine>(m: &mut M, a: Addr) -> [u32; 4] {
    [m.read(a), m.read(a + 1), m.read(a + 2), m.read(a + 3)]
}

pub(crate) fn store4<M: Machine>(m: &mut M, a: Addr, w: [u32; 4]) {
    for (i, v) in w.into_iter().enumerate() {
        m.write(a + i as u32, v);
    }
}

fn pending_pack<M: Machine>(m: &mut M) -> bool {
    m.read(G_PACK_HEAD) != m.read(G_PACK_TAIL)
}

fn pop_pack<M: Machine>(m: &mut M) -> Option<[u32; 4]> {
    m.critical(|m| {
        let h = m.read(G_PACK_HEAD);
        if h == m.read(G_PACK_TAIL) {
            return None;
        }
        let slot = PACK_RING + (h % PACK_SLOTS) * 5;
        let b = [
            m.read(slot),
            m.read(slot + 1),
            m.read(slot + 2),
            m.read(slot + 3),
        ];
        m.write(G_PACK_HEAD, h.wrapping_add(1));
        Some(b)
    })
}

/// The spaces a ray may need, own first: for each other worker its cached memory if it
/// is here, else its stand-in. Returns how many.
///
/// With pages (`paged`) always the stand-in: a root page is entered through the pager,
/// which marks it in use by the search (a root page in the tracer's list could be
/// evicted under it).
fn spaces<M: Machine>(
    m: &mut M,
    net: &NetConfig,
    paged: bool,
    out: &mut [Hierarchy; MAX_NODES],
) -> usize {
    let mut n = 0;
    out[n] = Hierarchy {
        base: m.read(G_OWN_BASE),
        root: m.read(G_OWN_ROOT),
    };
    n += 1;
    for other in net.workers().filter(|&o| o != net.me) {
        m.charge(Overhead::LoopIteration);
        let e = CACHE_TABLE + other * CACHE_ENTRY;
        out[n] = if !paged && m.read(e) == CACHE_LOADED {
            Hierarchy {
                base: m.read(e + 1),
                root: m.read(e + 2),
            }
        } else {
            Hierarchy {
                base: m.read(e + 3),
                root: m.read(e + 4),
            }
        };
        n += 1;
    }
    n
}

/// Traces a block (inclusive corners) into `out`, fetching remote memories (or with a
/// page budget `pages`, remote pages) as rays need them; with an observer, every pixel's
/// shadow and illumination events go into the nets.
#[allow(clippy::too_many_arguments)]
fn trace_block<S: Scalar, M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    scene: &Scene,
    opts: Options,
    pages: u32,
    [x0, y0, x1, y1]: [u32; 4],
    out: Addr,
    mut observer: Option<&mut anim::NetObserver<S>>,
) {
    let mut list = [Hierarchy { base: 0, root: 0 }; MAX_NODES];
    // The block comes from a PACK: check it before any arithmetic on it (no C40 work:
    // the corners are already in registers). The image's bounds are checked below,
    // once the tracer has read the view.
    if x0 > x1 || y0 > y1 {
        m.fault(
            "a PACK block with its corners the wrong way round",
            x0.max(y0),
        );
    }
    // In u64: a corner at u32::MAX must not overflow the size meant to refuse it.
    let (w64, h64) = (u64::from(x1 - x0) + 1, u64::from(y1 - y0) + 1);
    if w64 * h64 > u64::from(MAX_BLOCK) {
        m.fault(
            "a PACK block larger than the IMAGE buffer",
            w64.min(u64::from(u32::MAX)) as u32,
        );
    }
    let width = w64 as u32;
    let total = (w64 * h64) as u32;
    // Pixels before `next` are done: a pixel's value depends on the scene only, not on
    // which memories happen to be cached, so a restart resumes where it stopped.
    let mut next = 0u32;
    let mut retries = 0u32;
    // The tracer's counts over every attempt (host-side bookkeeping, no C40 work).
    let mut work = ppds_raytrace::Stats::default();
    'restart: while next < total {
        // A cache emptied to make room leaves the shadow cache pointing at overwritten
        // records: clear it.
        let evictions = m.read(G_EVICTIONS);
        if evictions != m.read(G_EVICTIONS_SEEN) {
            m.write(G_EVICTIONS_SEEN, evictions);
            for i in 0..scene.nlights * scene.max_level {
                m.write(scene.cache + i, 0);
            }
        }
        let n = spaces(m, net, pages != 0, &mut list);
        let mut tracer = match Tracer::<S>::new(m, scene, &list[..n], opts) {
            Ok(t) => t,
            Err(e) => fail(m, e),
        };
        let (image_w, image_h) = tracer.image_size();
        if x1 >= image_w || y1 >= image_h {
            m.fault("a PACK block outside the image", x1.max(y1));
        }
        while next < total {
            // One pixel of `Raytrace()`'s block loop (thesis Appendix B): the arguments
            // of `Trace_a_ray`, `Write_pixel`, `grey_scale`, the store's address, `i++`,
            // `x++` and the loop test and branch (`docs/cost-model.md`, `RtPixel`), as
            // `Tracer::trace_block` charges it. (Until 2026-12-15 the worker charged only
            // a loop iteration here, 105 cycles a pixel short.)
            m.charge(Overhead::RtPixel);
            let (x, y) = (x0 + next % width, y0 + next / width);
            let traced = if pages == 0 {
                match observer.as_deref_mut() {
                    Some(obs) => tracer.trace_pixel(m, obs, x, y),
                    None => tracer.trace_pixel(m, &mut Quiet, x, y),
                }
            } else {
                let mut pager = NodePager::<S> {
                    net,
                    mb,
                    budget: pages,
                    shadow: (scene.cache, scene.nlights * scene.max_level),
                    clock: 0,
                    _s: PhantomData,
                };
                match observer.as_deref_mut() {
                    Some(obs) => tracer.trace_pixel_paged(m, obs, &mut pager, x, y),
                    None => tracer.trace_pixel_paged(m, &mut Quiet, &mut pager, x, y),
                }
            };
            match traced {
                Ok(c) => {
                    let word = pixel_word(c, opts.format);
                    m.write(out + next, word);
                    next += 1;
                    retries = 0;
                    if let Some(obs) = observer.as_deref_mut() {
                        obs.commit(m, net, mb);
                    }
                }
                Err(Error::NeedSpace { owner, .. }) => {
                    if let Some(obs) = observer.as_deref_mut() {
                        obs.discard();
                    }
                    retries += 1;
                    if pages != 0 {
                        // The page cache evicts instead (`NodePager`): it never asks for
                        // a restart.
                        m.fault("a page stand-in the page cache did not answer", owner);
                    }
                    if retries > 2 * net.nodes {
                        // Every memory this pixel needs cannot be in the cache at once.
                        m.fault(
                            "the cache cannot hold the remote memories one pixel needs",
                            owner,
                        );
                    }
                    work.add(&tracer.stats());
                    fetch(m, net, mb, owner);
                    m.annotate(note::RETRACE, 1);
                    continue 'restart;
                }
                Err(e) => fail(m, e),
            }
        }
        work.add(&tracer.stats());
    }
    // For the report's work per pixel. Annotations cost no cycle and are no machine call
    // (no interrupt point), so counting changes no time.
    let clip = |n: u64| n.min(u32::MAX as u64) as u32;
    m.annotate(note::RAYS, clip(work.rays));
    m.annotate(note::SHADOW_RAYS, clip(work.shadow_rays));
    m.annotate(note::SLAB_TESTS, clip(work.slab_tests));
    m.annotate(note::PRIMITIVE_TESTS, clip(work.primitive_tests));
}

/// Asks `owner` for its permanent memory and waits until it is in the cache.
fn fetch<M: Machine>(m: &mut M, net: &NetConfig, mb: &Mailbox, owner: u32) {
    let e = CACHE_TABLE + owner * CACHE_ENTRY;
    if m.read(e) != CACHE_REQUESTED {
        m.write(e, CACHE_REQUESTED);
        m.annotate(note::REQMEM, owner);
        SMALL.send(m, net, mb, owner, MsgType::ReqMem, 1, |_, _| net.me);
    }
    wait_until(m, |m| m.read(e) == CACHE_LOADED);
}

/// Serves the memory requests recorded before the hierarchy was built.
pub(crate) fn serve_pending<M: Machine>(m: &mut M, net: &NetConfig, mb: &Mailbox) {
    m.critical(|m| {
        let pending = [
            m.read(G_REQ_PENDING),
            m.read(G_REQ_PENDING + 1),
            m.read(G_REQ_PENDING + 2),
            m.read(G_REQ_PENDING + 3),
        ];
        // Cleared first: a request whose queue is still full marks itself again.
        for k in 0..4 {
            m.write(G_REQ_PENDING + k, 0);
        }
        for (k, word) in pending.into_iter().enumerate() {
            for b in 0..32 {
                if word & (1 << b) != 0 {
                    serve(m, net, mb, (k * 32 + b) as u32);
                }
            }
        }
    });
}

/// Sends this worker's permanent memory to `requester`: a header and three words
/// (owner, hierarchy root offset, length), then the memory image itself, both queued
/// for DMA (never blocking, so it is safe in an interrupt routine).
fn serve<M: Machine>(m: &mut M, net: &NetConfig, mb: &Mailbox, requester: u32) {
    m.charge(Overhead::Call);
    let Some(port) = net.port_to(requester) else {
        m.fault("REQMEM from a node with no route", requester)
    };
    let perm = Arena::from_words(load4(m, G_PERM));
    let image = perm.base();
    let len = perm.used();
    let hdr = OBJR_HEADERS + (requester % MAX_NODES as u32) * OBJR_HEADER_WORDS;
    if m.read(hdr) != 1 {
        // The previous transfer to this requester is still queued: it has the memory.
        return;
    }
    m.write(hdr, 0);
    // Whole to a neighbour; in packets that fit the landing buffers of the nodes
    // between otherwise (each with its offset: owner, root, n, offset, words).
    let chunk = if mb.is_neighbour(m, net, requester) {
        len
    } else {
        mailbox::LANDING_PAYLOAD - 4
    };
    let prefix = [net.me, m.read(G_OWN_ROOT), len, 0];
    if !mb.send_stream(
        m,
        port,
        hdr + 1,
        (requester, MsgType::RemoteObject, net.me),
        Stream::Offset { prefix, k: 3 },
        image,
        len,
        chunk,
        hdr,
    ) {
        // The port's queue is full (many workers asked at once): serve this request
        // when a transfer has gone (`dmaint`).
        m.write(hdr, 1);
        let k = G_REQ_PENDING + (requester / 32) % 4;
        let word = m.read(k);
        m.write(k, word | (1 << (requester % 32)));
    }
}

/// The page-granular virtual memory's side of the search: the [`Pager`] the tracer asks
/// when it pops a stand-in (`ppds_raytrace::pager`). A resident page is followed at
/// once; an absent one is asked of its owner (REQPAGE) and waited for, interrupts
/// running (this worker keeps serving the others' requests meanwhile), then followed:
/// the search goes on where it was, no pixel restart. The cache is a set of page slots
/// ([`Slots`]): when none is left the least recently entered page goes, with the pages
/// reached through it, never one the current search has entered (Green, Paddon and
/// Lewis's LRU, thesis §4.3.4, by page instead of by object). A search that needs more
/// pages than the cache holds is a fault: it would need them again on any retry.
struct NodePager<'a, S> {
    net: &'a NetConfig,
    mb: &'a Mailbox,
    budget: u32,
    /// The shadow cache (address, words): blockers in evicted pages are forgotten.
    shadow: (Addr, u32),
    /// The current search's number ([`G_PAGE_CLOCK`]).
    clock: u32,
    _s: PhantomData<S>,
}

impl<S: Scalar, M: Machine> Pager<M> for NodePager<'_, S> {
    fn search_begins(&mut self, m: &mut M) {
        m.charge(Overhead::Bookkeeping);
        self.clock = m.read(G_PAGE_CLOCK).wrapping_add(1);
        m.write(G_PAGE_CLOCK, self.clock);
    }

    fn page(&mut self, m: &mut M, stand_in: Addr) -> Result<Hierarchy, Error> {
        use ppds_raytrace::layout::obj;
        use ppds_raytrace::pager::stand_in as si;
        let w = S::WORDS as u32;
        m.charge(Overhead::Call);
        let owner = m.read(stand_in + obj::SURFACE);
        if owner >= self.net.nodes || owner == self.net.me || owner == self.net.root {
            return Err(Error::BadRecord {
                addr: stand_in,
                word: owner,
                what: "stand-in for a node that has no space",
            });
        }
        // A space's top-level stand-in (its BV, made when the BV came) keeps its root
        // page in the cache table; a stand-in inside a page keeps it in its own words.
        let e = CACHE_TABLE + owner * CACHE_ENTRY;
        let top_level = stand_in == m.read(e + 3).wrapping_add(m.read(e + 4));
        m.charge(Overhead::Branch);
        let (remote, link) = if top_level {
            if m.read(e) == CACHE_LOADED {
                let base = m.read(e + 1);
                Slots::touch(m, base, self.clock);
                return Ok(Hierarchy {
                    base,
                    root: m.read(e + 2),
                });
            }
            (ppds_raytrace::pager::ROOT, e)
        } else {
            let base = m.read(stand_in + si::base(w));
            if base != 0 {
                // Only this pager writes a resident base, but the page holding the
                // stand-in came over the network: a base that is not a used slot's page
                // linked from this very stand-in is corrupt data, not a page (and the
                // stamp below must not land anywhere else).
                let hdr = base.wrapping_sub(slot::HEADER);
                let link = stand_in + si::base(w);
                m.charge(Overhead::Branch);
                m.charge(Overhead::Branch);
                m.charge(Overhead::Branch);
                if hdr < m.read(G_CACHE_BASE)
                    || base >= m.read(G_CACHE_TOP)
                    || m.read(hdr + slot::LINK) != link
                {
                    return Err(Error::BadRecord {
                        addr: stand_in,
                        word: base,
                        what: "a page stand-in whose resident base is not its page",
                    });
                }
                Slots::touch(m, base, self.clock);
                return Ok(Hierarchy {
                    base,
                    root: m.read(stand_in + si::root(w)),
                });
            }
            (m.read(stand_in + si::remote(w)), stand_in + si::base(w))
        };
        let mut slots = Slots {
            base: m.read(G_CACHE_BASE),
            top: m.read(G_CACHE_TOP),
            end: m.read(G_CACHE_END),
            size: slot::HEADER + self.budget,
        };
        if slots.base.saturating_add(slots.size) > slots.end {
            m.fault(
                "the cache is smaller than one page (words free)",
                slots.end.saturating_sub(slots.base),
            );
        }
        // The slot of the page holding the stand-in: the new page dies with it.
        let up = if top_level {
            0
        } else {
            match slots.containing(m, stand_in) {
                Some(s) => s,
                None => {
                    return Err(Error::BadRecord {
                        addr: stand_in,
                        word: owner,
                        what: "a page stand-in outside the page cache",
                    })
                }
            }
        };
        let Some((s, evicted)) = slots.claim_counting(m, self.clock, link, up, self.shadow) else {
            m.fault(
                "the cache cannot hold the pages one search needs (pages)",
                (slots.top - slots.base) / slots.size,
            )
        };
        if evicted > 0 {
            // An annotation costs no cycle and is no machine call (no interrupt point).
            m.annotate(note::PAGE_EVICT, evicted);
        }
        m.write(G_CACHE_TOP, slots.top);
        let top = s + slot::HEADER;
        m.write(G_PAGE_DEST, top);
        m.write(G_PAGE_OWNER, owner);
        m.write(G_PAGE_STATE, PAGE_REQUESTED);
        m.annotate(note::PAGE_REQUEST, owner);
        let me = self.net.me;
        SMALL.send(m, self.net, self.mb, owner, MsgType::ReqPage, 2, |_, i| {
            if i == 0 {
                me
            } else {
                remote
            }
        });
        wait_until(m, |m| m.read(G_PAGE_STATE) == PAGE_LOADED);
        m.write(G_PAGE_STATE, PAGE_IDLE);
        let n = m.read(G_PAGE_N);
        let root = m.read(G_PAGE_ROOT);
        m.annotate(note::PAGE_IN, n);
        if top_level {
            m.write(e + 1, top);
            m.write(e + 2, root);
            m.write(e, CACHE_LOADED);
        } else {
            m.write(stand_in + si::base(w), top);
            m.write(stand_in + si::root(w), root);
        }
        Ok(Hierarchy { base: top, root })
    }
}

/// Serves the next waiting page request if the page buffer is free: builds the page
/// into the buffer and queues it for DMA (never blocking: this runs in interrupt
/// routines). Requests are taken round robin; one still waits when the buffer is busy
/// or its port's queue is full, and is served at a later DMA completion
/// ([`dmaint_paged`]).
fn serve_pages<S: Scalar, M: Machine>(m: &mut M, net: &NetConfig, mb: &Mailbox) {
    m.critical(|m| {
        m.charge(Overhead::Call);
        let buf = m.read(G_PAGE_BUF);
        if buf == 0 || m.read(buf) != 1 || m.read(G_PAGE_NPENDING) == 0 {
            return;
        }
        let start = m.read(G_PAGE_NEXT) % net.nodes.max(1);
        let mut requester = None;
        for k in 0..net.nodes {
            m.charge(Overhead::LoopIteration);
            let r = (start + k) % net.nodes;
            if m.read(OBJR_HEADERS + r * OBJR_HEADER_WORDS + REQ_PAGE_WAITING) != 0 {
                requester = Some(r);
                break;
            }
        }
        let Some(r) = requester else {
            m.write(G_PAGE_NPENDING, 0);
            return;
        };
        let hdr = OBJR_HEADERS + r * OBJR_HEADER_WORDS;
        let offset = m.read(hdr + REQ_PAGE_OFFSET);
        let own = Hierarchy {
            base: m.read(G_OWN_BASE),
            root: m.read(G_OWN_ROOT),
        };
        let perm = Arena::from_words(load4(m, G_PERM));
        let budget = m.read(G_PAGE_WORDS);
        let data = buf + PAGE_BUF_HEADER;
        let page = match ppds_raytrace::pager::build_page::<S, M>(
            m,
            &own,
            perm.used(),
            offset,
            budget,
            net.me,
            data,
        ) {
            Ok(p) => p,
            Err(e) => fail(m, e),
        };
        let Some(port) = net.port_to(r) else {
            m.fault("REQPAGE from a node with no route", r)
        };
        // Whole to a neighbour; in packets that fit the landing buffers of the nodes
        // between otherwise (as `serve` sends whole memories).
        let chunk = if mb.is_neighbour(m, net, r) {
            page.words
        } else {
            mailbox::LANDING_PAYLOAD - 4
        };
        m.write(buf, 0);
        if mb.send_stream(
            m,
            port,
            buf + 1,
            (r, MsgType::Page, net.me),
            Stream::Offset {
                prefix: [net.me, page.root, page.words, 0],
                k: 3,
            },
            data,
            page.words,
            chunk,
            buf,
        ) {
            m.write(hdr + REQ_PAGE_WAITING, 0);
            let n = m.read(G_PAGE_NPENDING);
            m.write(G_PAGE_NPENDING, n.saturating_sub(1));
            m.write(G_PAGE_NEXT, r + 1);
        } else {
            // The port's queue is full: the request waits for a DMA completion.
            m.write(buf, 1);
        }
    });
}

/// The DMAINTn routine with pages: [`dmaint`]'s work, then the next waiting page
/// request once the page buffer is free.
fn dmaint_paged<S: Scalar, M: Machine, const PORT: u8>(m: &mut M) {
    dmaint::<M, PORT>(m);
    if m.read(G_BUILT) == 1 && m.read(G_PAGE_NPENDING) != 0 {
        let net = NetConfig::load(m, CFG);
        let mb = Mailbox::at(MAILBOX);
        serve_pages::<S, M>(m, &net, &mb);
    }
}

/// The DMAINTn routine: the link layer's work, then any memory request that found its
/// port's queue full.
fn dmaint<M: Machine, const PORT: u8>(m: &mut M) {
    let mb = Mailbox::at(MAILBOX);
    mb.on_dmaint(m, PORT);
    if m.read(G_BUILT) == 1 && (0..4).any(|k| m.read(G_REQ_PENDING + k) != 0) {
        let net = NetConfig::load(m, CFG);
        serve_pending(m, &net, &mb);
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

fn read_scalar<S: Scalar, M: Machine>(m: &mut M, port: &mut Cursor) -> S {
    let mut w = [0u32; 2];
    for x in w.iter_mut().take(S::WORDS) {
        *x = port.word(m);
    }
    S::from_words(w)
}

fn read_vec<S: Scalar, M: Machine>(m: &mut M, port: &mut Cursor) -> Vec3<S> {
    let x = read_scalar(m, port);
    let y = read_scalar(m, port);
    let z = read_scalar(m, port);
    Vec3 { x, y, z }
}

/// The ICRDY routine of port `PORT`: the thesis's node `cpuint(port)`. The link layer
/// reads what the FIFO holds and forwards what is not for this node; [`NodeRx`] says
/// where this node's messages go and handles each once it is all in memory.
fn cpuint<S: Scalar, M: Machine, const PORT: u8>(m: &mut M) {
    let net = NetConfig::load(m, CFG);
    let mb = Mailbox::at(MAILBOX);
    mailbox::drain(m, &net, &mb, PORT, &NodeRx::<S>(PhantomData));
}

/// The worker's side of receiving.
struct NodeRx<S>(PhantomData<S>);

impl<S: Scalar, M: Machine> Receiver<M> for NodeRx<S> {
    fn place(&self, m: &mut M, _port: u8, h: &Header, prefix: &[u32]) -> Place {
        match h.msg_type() {
            // Owner, root, n, offset first: then the words go straight into the cache.
            Some(MsgType::RemoteObject) if prefix.is_empty() => Place::Prefix(4),
            Some(MsgType::RemoteObject) => place_memory(m, h, prefix),
            // Owner, root, n, offset first: then the words go to the reserved cache words.
            Some(MsgType::Page) if prefix.is_empty() => Place::Prefix(4),
            Some(MsgType::Page) => place_page(m, h, prefix),
            _ => Place::Landing,
        }
    }

    fn deliver(&self, m: &mut M, _port: u8, h: &Header, prefix: &[u32], payload: Addr) {
        if h.msg_type() == Some(MsgType::RemoteObject) {
            memory_in(m, h, prefix);
            return;
        }
        if h.msg_type() == Some(MsgType::Page) {
            page_in(m, h, prefix);
            return;
        }
        let net = NetConfig::load(m, CFG);
        let mb = Mailbox::at(MAILBOX);
        handle::<S, M>(m, &net, &mb, h, payload);
    }
}

/// A message for this worker, its payload at `payload`.
fn handle<S: Scalar, M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    h: &Header,
    payload: Addr,
) {
    use ppds_raytrace::layout as rec;
    let net = *net;
    let mb = *mb;
    let mut c = Cursor::new(payload);
    let w = S::WORDS as u32;
    // Every message whose length its type fixes (or its first words compute) is checked
    // before its payload is read: a short one would otherwise read the stale words of
    // an earlier message in the landing buffer, a long one leave words unread, both
    // silently. The checks compare the header's length with `S::WORDS` only, so a valid
    // message costs not one emulated cycle more. Layouts: `docs/protocol.md`.
    match h.msg_type() {
        Some(MsgType::View) => {
            // "Root → workers", VIEW: from, at, up (v3), angle (s), width, height,
            // background (rgb), lights, surfaces, worker index, workers.
            if h.length != 13 * w + 6 {
                m.fault("VIEW of the wrong length", h.length);
            }
            let from = read_vec::<S, M>(m, &mut c);
            let at = read_vec::<S, M>(m, &mut c);
            let up = read_vec::<S, M>(m, &mut c);
            let angle = read_scalar::<S, M>(m, &mut c);
            let width = c.word(m);
            let height = c.word(m);
            let bg = read_vec::<S, M>(m, &mut c);
            let nl = c.word(m);
            let ns = c.word(m);
            let _index = c.word(m);
            let _workers = c.word(m);
            let mut arena = Arena::new(MEMORY_BASE, MEMORY_END - MEMORY_BASE);
            let scene = match Scene::create::<S, M>(m, &mut arena, nl, ns, MAX_LEVEL) {
                Ok(s) => s,
                Err(e) => fail(m, e),
            };
            if let Err(e) = scene.set_view(
                m,
                &Camera {
                    from,
                    at,
                    up,
                    angle,
                },
                width,
                height,
            ) {
                fail(m, e);
            }
            scene.set_background(m, bg);
            m.write(G_SCENE, scene.addr);
            // Stand-ins for the other workers' spaces (filled when their BVs come).
            let stubs_words = net.nodes * ppds_raytrace::layout::obj::header(w);
            let stubs = match arena.alloc(stubs_words) {
                Ok(a) => a,
                Err(e) => fail(m, Error::OutOfMemory(e)),
            };
            m.write(G_STUBS, stubs);
            // The permanent arena (objects, then the hierarchy over them) and the list
            // of object addresses share the rest; the cache gets what is left after the
            // hierarchy is built.
            let rest = arena.available();
            let base = arena.base() + arena.used();
            let list_words = (rest / 16).max(64);
            let perm = Arena::new(base, rest - list_words);
            let list = Arena::new(base + rest - list_words, list_words);
            store4(m, G_PERM, perm.to_words());
            store4(m, G_LIST, list.to_words());
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_VIEW);
            // BVs that came before VIEW (kept where the object list will go: nothing
            // is there yet).
            for k in 0..m.read(G_EARLY_BV) {
                let a = EARLY_BV + k * EARLY_BV_WORDS;
                let node = m.read(a);
                let mut e = [[S::zero(); 2]; 3];
                for (j, v) in e.iter_mut().flat_map(|p| p.iter_mut()).enumerate() {
                    *v = m.load(a + 1 + j as u32 * w);
                }
                set_stand_in::<S, M>(m, node, &e);
            }
            m.write(G_EARLY_BV, 0);
        }
        Some(MsgType::NodeLight) => {
            // "Root → workers", LITE (node): index, v3.
            if h.length != 1 + 3 * w {
                m.fault("LITE of the wrong length", h.length);
            }
            let i = c.word(m);
            let p = read_vec::<S, M>(m, &mut c);
            if let Some(scene) = open_scene::<S, M>(m) {
                if let Err(e) = scene.set_light(m, i, p) {
                    fail(m, e);
                }
            }
        }
        Some(MsgType::NodeSurface) => {
            // "Root → workers", SURF (node): index, rgb, kd, ks, shine, kt, ior.
            if h.length != 1 + 8 * w {
                m.fault("SURF of the wrong length", h.length);
            }
            let i = c.word(m);
            let color = read_vec::<S, M>(m, &mut c);
            let kd = read_scalar(m, &mut c);
            let ks = read_scalar(m, &mut c);
            let shine = read_scalar(m, &mut c);
            let kt = read_scalar(m, &mut c);
            let ior = read_scalar(m, &mut c);
            if let Some(scene) = open_scene::<S, M>(m) {
                if let Err(e) = scene.set_surface(
                    m,
                    i,
                    &Surface {
                        color,
                        kd,
                        ks,
                        shine,
                        kt,
                        ior,
                    },
                ) {
                    fail(m, e);
                }
            }
        }
        Some(MsgType::Object) => receive_object::<S, M>(m, &mut c, h.length),
        Some(MsgType::ObjectPart) => object_part::<S, M>(m, &mut c, h.length),
        Some(MsgType::LastObject) => {
            // "Root → workers", LOBJ: flags, frames, ε (s), and (the root's `run`, which
            // always sends them) the scene's bounds (min v3, max v3) and the nets'
            // threshold (s). Without them a worker's space and its nets' threshold
            // would be stale words.
            if h.length != 2 + 8 * w {
                m.fault("LOBJ of the wrong length", h.length);
            }
            let flags = c.word(m);
            let frames = c.word(m);
            let eps = read_scalar::<S, M>(m, &mut c);
            m.write(G_RUN_FLAGS, flags);
            m.write(G_FRAMES, frames);
            if let Some(scene) = open_scene::<S, M>(m) {
                scene.set_epsilon(m, eps);
            }
            // The scene's bounds and the nets' threshold (after ε).
            for k in 0..6 {
                let v = read_scalar::<S, M>(m, &mut c);
                m.store(G_BOUNDS + k * w, v);
            }
            let t = read_scalar::<S, M>(m, &mut c);
            m.store(G_THRESHOLD, t);
            let f = m.read(G_FLAGS);
            if f & FLAG_OBJP != 0 {
                // The root sends LOBJ after every object's last part, on the same route.
                let got = m.read(OBJ_STAGE + 1);
                m.fault("LOBJ while an object is still in parts", got);
            }
            m.write(G_FLAGS, f | FLAG_LOBJ);
        }
        Some(MsgType::Bv) => {
            // "Worker ↔ worker", BV: node, min v3, max v3.
            if h.length != 1 + 6 * w {
                m.fault("BV of the wrong length", h.length);
            }
            let node = c.word(m);
            let mut e = [[S::zero(); 2]; 3];
            for hi in 0..2 {
                for axis in e.iter_mut() {
                    axis[hi] = read_scalar::<S, M>(m, &mut c);
                }
            }
            if node >= net.nodes || node == net.me {
                m.fault("BV from an unknown node", node);
            }
            if m.read(G_FLAGS) & FLAG_VIEW == 0 {
                // A BV can overtake the root's VIEW on another path (multi-hop
                // networks): keep it until VIEW has made the stand-ins.
                let n = m.read(G_EARLY_BV);
                if n >= MAX_EARLY_BV {
                    m.fault("more BVs before VIEW than the worker keeps", n);
                }
                let a = EARLY_BV + n * EARLY_BV_WORDS;
                m.write(a, node);
                for (k, v) in e.iter().flat_map(|p| p.iter()).enumerate() {
                    m.store(a + 1 + k as u32 * w, *v);
                }
                m.write(G_EARLY_BV, n + 1);
            } else {
                set_stand_in::<S, M>(m, node, &e);
            }
        }
        Some(MsgType::Pack) => {
            // "Root → workers", PACK: xmin, ymin, xmax, ymax, tile.
            if h.length != 5 {
                m.fault("PACK of the wrong length", h.length);
            }
            let t = m.read(G_PACK_TAIL);
            let slot = PACK_RING + (t % PACK_SLOTS) * 5;
            for k in 0..5 {
                let v = c.word(m);
                m.write(slot + k, v);
            }
            if t.wrapping_sub(m.read(G_PACK_HEAD)) >= PACK_SLOTS {
                m.fault("more blocks queued than the worker holds", t);
            }
            m.write(G_PACK_TAIL, t.wrapping_add(1));
        }
        // "Root → workers": WAIT and STOP have no payload.
        Some(MsgType::Wait) => {
            if h.length != 0 {
                m.fault("WAIT of the wrong length", h.length);
            }
        }
        Some(MsgType::Stop) => {
            if h.length != 0 {
                m.fault("STOP of the wrong length", h.length);
            }
            let f = m.read(G_FLAGS);
            m.write(G_FLAGS, f | FLAG_STOP);
        }
        Some(MsgType::ReqMem) => {
            // "Worker ↔ worker", REQMEM: requester.
            if h.length != 1 {
                m.fault("REQMEM of the wrong length", h.length);
            }
            let requester = c.word(m);
            if m.read(G_BUILT) == 1 {
                serve(m, &net, &mb, requester);
            } else {
                let k = G_REQ_PENDING + (requester / 32) % 4;
                let word = m.read(k);
                m.write(k, word | (1 << (requester % 32)));
            }
        }
        Some(MsgType::ReqPage) => {
            if h.length != 2 {
                m.fault("REQPAGE of the wrong length", h.length);
            }
            let requester = c.word(m);
            let offset = c.word(m);
            if m.read(G_PAGE_WORDS) == 0 {
                m.fault(
                    "REQPAGE to a worker that serves whole memories (every worker must use pages)",
                    requester,
                );
            }
            if requester >= net.nodes || requester == net.me || requester == net.root {
                m.fault("REQPAGE from a node that is not another worker", requester);
            }
            let hdr = OBJR_HEADERS + requester * OBJR_HEADER_WORDS;
            if m.read(hdr + REQ_PAGE_WAITING) != 0 {
                m.fault(
                    "REQPAGE from a node whose last page request is not served yet",
                    requester,
                );
            }
            m.write(hdr + REQ_PAGE_OFFSET, offset);
            m.write(hdr + REQ_PAGE_WAITING, 1);
            let n = m.read(G_PAGE_NPENDING);
            m.write(G_PAGE_NPENDING, n + 1);
            if m.read(G_BUILT) == 1 {
                serve_pages::<S, M>(m, &net, &mb);
            }
        }
        Some(MsgType::MoveData) => {
            // (id, centre) per moved object this worker holds, for the next NFRAME.
            let per = 1 + 3 * w;
            let anim = m.read(G_ANIM);
            if anim == 0 || !h.length.is_multiple_of(per) {
                m.fault("MOVEDATA without animation tables, or malformed", h.length);
            }
            let base = Anim::at(anim).moved;
            for _ in 0..h.length / per {
                let n = m.read(G_MOVED_N);
                if n >= MAX_MOVED {
                    m.fault("more moved objects in a frame than the worker's buffer", n);
                }
                let e = base + n * MOVED_ENTRY;
                for k in 0..per {
                    let v = c.word(m);
                    m.write(e + k, v);
                }
                m.write(G_MOVED_N, n + 1);
            }
        }
        Some(MsgType::NFrame) => {
            // "Root → workers", NFRAME: frame (the root's `run` sends 1 word).
            if h.length != 1 {
                m.fault("NFRAME of the wrong length", h.length);
            }
            let frame = c.word(m);
            m.write(G_NFRAME, frame);
        }
        Some(MsgType::Transfer) => {
            // An object that entered this worker's space: its whole record.
            let anim = m.read(G_ANIM);
            let n = m.read(G_XFER_N);
            if anim == 0 || n >= MAX_XFER || h.length + 1 > XFER_SLOT {
                m.fault("XFER inbox full (or the record too long)", h.length);
            }
            let slot = Anim::at(anim).xfer + n * XFER_SLOT;
            m.write(slot, h.length);
            // The record's size is its kind's (`record_words`, which `anim.rs` sends): the
            // kind and a polygon's count are kept as they pass, so the check reads
            // nothing more. A record of another size would be copied into the object
            // list with its neighbour's words, or cut short.
            let (mut kind, mut count) = (u32::MAX, 0);
            for k in 0..h.length {
                let v = c.word(m);
                m.write(slot + 1 + k, v);
                if k == rec::obj::KIND {
                    kind = v;
                } else if k == rec::polygon::count(w) {
                    count = v;
                }
            }
            let words = match rec::Kind::from_word(kind) {
                Some(rec::Kind::Sphere) => rec::sphere::words(w) as u64,
                Some(rec::Kind::Cone) => rec::cone::words(w) as u64,
                Some(rec::Kind::Patch) => rec::patch::words(w) as u64,
                Some(rec::Kind::Polygon) => rec::polygon::words(w, count),
                // No record of an unknown kind (or an empty XFER, whose kind word never
                // came) has a right length.
                _ => u64::MAX,
            };
            if words != h.length as u64 {
                m.fault("XFER record of the wrong length for its kind", h.length);
            }
            m.write(G_XFER_N, n + 1);
        }
        Some(MsgType::Flash) => {
            // A barrier, header only (`docs/coherence.md`, "Object partitioning during
            // animation"; `anim.rs` sends it with length 0; `docs/protocol.md` has no
            // table for the animation messages).
            if h.length != 0 {
                m.fault("FLASH of the wrong length", h.length);
            }
            let n = m.read(G_FLASH);
            m.write(G_FLASH, n + 1);
        }
        Some(MsgType::NetMap) => {
            // last flag, then ids of objects on moved objects' nets (`anim.rs`, which
            // sends `1 + n` words, n ≥ 0; `docs/coherence.md`): the flag must be there.
            if h.length == 0 {
                m.fault("NETMAP too short to hold its last flag", h.length);
            }
            let last = c.word(m);
            let anim = m.read(G_ANIM);
            if anim == 0 {
                m.fault("NETMAP without animation tables", h.length);
            }
            let base = Anim::at(anim).netmap_in;
            for _ in 1..h.length.max(1) {
                let id = c.word(m);
                let n = m.read(G_NETMAP_N);
                if n >= MAX_NETMAP {
                    m.fault("NETMAP inbox full", id);
                }
                m.write(base + n, id);
                m.write(G_NETMAP_N, n + 1);
            }
            if last != 0 {
                let n = m.read(G_NETMAPS);
                m.write(G_NETMAPS, n + 1);
            }
        }
        Some(k @ (MsgType::Luxes | MsgType::Shadows)) => {
            // (object, related object): an entry for an object of this worker's
            // permanent memory, seen by another worker (`NetObserver::commit` sends
            // exactly these 2 words).
            if h.length != 2 {
                if k == MsgType::Luxes {
                    m.fault("LUXES of the wrong length", h.length);
                }
                m.fault("SHADOWS of the wrong length", h.length);
            }
            let x = c.word(m);
            let y = c.word(m);
            if let Some(nets) = nets::Nets::of(m) {
                let kind = if k == MsgType::Luxes {
                    nets::ILLUM
                } else {
                    nets::SHADOW
                };
                nets.confirm(m, x, kind, y);
            }
        }
        _ => m.fault("the worker received a message it does not handle", h.kind),
    }
    let _ = w;
}

/// Writes the stand-in for `node`'s space (its BV `e`) and counts the BV.
fn set_stand_in<S: Scalar, M: Machine>(m: &mut M, node: u32, e: &[[S; 2]; 3]) {
    let w = S::WORDS as u32;
    let stubs = m.read(G_STUBS);
    let mut arena = Arena::new(
        stubs + node * ppds_raytrace::layout::obj::header(w),
        ppds_raytrace::layout::obj::header(w),
    );
    match store_remote::<S, M>(m, &mut arena, node, node, e) {
        Ok(stand_in) => {
            let t = CACHE_TABLE + node * CACHE_ENTRY;
            m.write(t + 3, stand_in.base);
            m.write(t + 4, stand_in.root);
        }
        Err(err) => fail(m, err),
    }
    let n = m.read(G_BV_COUNT);
    m.write(G_BV_COUNT, n + 1);
}

fn open_scene<S: Scalar, M: Machine>(m: &mut M) -> Option<Scene> {
    if m.read(G_FLAGS) & FLAG_VIEW == 0 {
        m.fault("scene data before the VIEW message", 0);
    }
    let addr = m.read(G_SCENE);
    match Scene::open::<S, M>(m, addr) {
        Ok(s) => Some(s),
        Err(e) => fail(m, e),
    }
}

/// An OBJP (`docs/protocol.md`): offset, the OBJ's length, then up to
/// `OBJ_PART_WORDS` of the OBJ's words. The parts come in order along the root's route
/// (one route, one buffer class); they are put together at [`layout::OBJ_STAGE`] while
/// `FLAG_OBJP` is set, and the whole is taken as an OBJ once its last word is in. LOBJ
/// finds the flag clear, or the scene lost an object (`handle`).
fn object_part<S: Scalar, M: Machine>(m: &mut M, port: &mut Cursor, len: u32) {
    let flags = m.read(G_FLAGS);
    if flags & FLAG_LOBJ != 0 {
        // The stage is an IMAGE buffer from then on.
        m.fault("OBJP after LOBJ", len);
    }
    if len < 3 || len - 2 > ppds_protocol::OBJ_PART_WORDS {
        m.fault("OBJP of the wrong length", len);
    }
    let off = port.word(m);
    let total = port.word(m);
    let n = len - 2;
    let assembling = flags & FLAG_OBJP != 0;
    if off == 0 && assembling {
        m.fault(
            "OBJP begins an object while another is still in parts",
            total,
        );
    }
    // The stage's words: the OBJ's length and the words in so far.
    let (want, got) = if off == 0 {
        (total, 0)
    } else if assembling {
        (m.read(OBJ_STAGE), m.read(OBJ_STAGE + 1))
    } else {
        m.fault("OBJP out of order", off);
    };
    if off != got || total != want {
        m.fault("OBJP out of order", off);
    }
    // An object in parts is one the root could not send as an OBJ (longer than a landing
    // buffer) and fits the stage; written so that corrupt words cannot overflow the
    // checks.
    if total <= ppds_protocol::mailbox::LANDING_PAYLOAD {
        m.fault("OBJP of an object that fits one OBJ", total);
    }
    if total > layout::OBJ_STAGE_WORDS {
        m.fault("OBJP of an object longer than the stage", total);
    }
    if n > total - off {
        m.fault("OBJP past its object's end", off);
    }
    for i in 0..n {
        m.charge(Overhead::LoopIteration);
        let v = port.word(m);
        m.write(OBJ_STAGE + 2 + off + i, v);
    }
    if off + n < total {
        m.write(OBJ_STAGE, total);
        m.write(OBJ_STAGE + 1, off + n);
        if off == 0 {
            m.write(G_FLAGS, flags | FLAG_OBJP);
        }
        return;
    }
    m.write(G_FLAGS, flags & !FLAG_OBJP);
    receive_object::<S, M>(m, &mut Cursor::new(OBJ_STAGE + 2), total);
}

/// OBJ: kind, id, surface, the shape's data → a record in the permanent arena, its address
/// on the list.
///
/// The length is checked before each part is read (`docs/protocol.md`, "Root → workers",
/// OBJ: the kind, then the PC's payload of "Start-up: PC → root"): kind, id and surface
/// first, then the shape's data, whose size the kind fixes (a polygon's, its count).
fn receive_object<S: Scalar, M: Machine>(m: &mut M, port: &mut Cursor, len: u32) {
    use ppds_raytrace::{store_cone, store_patch, store_polygon, store_sphere};
    let w = S::WORDS as u32;
    if len < 3 {
        m.fault("OBJ too short to hold its kind, id and surface", len);
    }
    let kind = port.word(m);
    let id = port.word(m);
    let surface = port.word(m);
    let mut perm = Arena::from_words(load4(m, G_PERM));
    let stored = match MsgType::from_code(kind) {
        Some(MsgType::Sphere) => {
            // SPHRE: centre v3, radius.
            if len != 3 + 4 * w {
                m.fault("OBJ (sphere) of the wrong length", len);
            }
            let c = read_vec::<S, M>(m, port);
            let r = read_scalar(m, port);
            store_sphere(m, &mut perm, id, surface, c, r)
        }
        Some(MsgType::Cone) => {
            // CON: base v3, base radius, apex v3, apex radius.
            if len != 3 + 8 * w {
                m.fault("OBJ (cone) of the wrong length", len);
            }
            let b = read_vec::<S, M>(m, port);
            let rb = read_scalar(m, port);
            let a = read_vec::<S, M>(m, port);
            let ra = read_scalar(m, port);
            store_cone(m, &mut perm, id, surface, b, rb, a, ra)
        }
        Some(MsgType::Polygon) => {
            // POLY: n, n × v3.
            if len < 4 {
                m.fault("OBJ (polygon) too short to hold its vertex count", len);
            }
            let n = port.word(m);
            // Checked: a corrupt count must not overflow the check meant to catch it.
            if n.checked_mul(3 * w).and_then(|x| x.checked_add(4)) != Some(len) {
                m.fault("polygon message length does not match its vertex count", n);
            }
            store_polygon(m, &mut perm, id, surface, n, |m, _| {
                read_vec::<S, M>(m, port)
            })
        }
        Some(MsgType::Patch) => {
            // PATCH: 3 × (vertex v3, normal v3).
            if len != 3 + 18 * w {
                m.fault("OBJ (patch) of the wrong length", len);
            }
            let mut v = [Vec3::zero(); 3];
            let mut nrm = [Vec3::zero(); 3];
            for k in 0..3 {
                v[k] = read_vec::<S, M>(m, port);
                nrm[k] = read_vec::<S, M>(m, port);
            }
            store_patch(m, &mut perm, id, surface, v, nrm)
        }
        _ => m.fault("object of an unknown kind", kind),
    };
    let addr = match stored {
        Ok(a) => a,
        Err(e) => fail(m, e),
    };
    store4(m, G_PERM, perm.to_words());
    let mut list = Arena::from_words(load4(m, G_LIST));
    let slot = match list.alloc_scratch(1) {
        Ok(s) => s,
        Err(e) => fail(m, Error::OutOfMemory(e)),
    };
    m.write(slot, addr);
    store4(m, G_LIST, list.to_words());
    let n = m.read(G_NOBJ);
    m.write(G_NOBJ, n + 1);
}

/// OBJR packet: owner, root offset, n, offset, then words `offset..` of the owner's
/// permanent memory (n words in all). The first packet (offset 0) makes room in the cache:
/// when it is full the cache is emptied first (every cached memory dropped; the pixels
/// that need them fetch them again). Every packet's words go straight to their place.
fn place_memory<M: Machine>(m: &mut M, h: &Header, prefix: &[u32]) -> Place {
    let (owner, root, n, off) = (prefix[0], prefix[1], prefix[2], prefix[3]);
    let chunk = h.length - 4;
    if owner as usize >= MAX_NODES || off.checked_add(chunk).is_none_or(|e| e > n) {
        m.fault("malformed memory transfer", owner);
    }
    let e = CACHE_TABLE + owner * CACHE_ENTRY;
    if off == 0 {
        let base = m.read(G_CACHE_BASE);
        let mut top = m.read(G_CACHE_TOP);
        let end = m.read(G_CACHE_END);
        // `n > end - top` rather than `top + n > end`: a corrupt size must not overflow.
        if n > end.saturating_sub(top) {
            // Evict everything.
            for node in 0..MAX_NODES as u32 {
                let e = CACHE_TABLE + node * CACHE_ENTRY;
                if m.read(e) == CACHE_LOADED {
                    m.write(e, CACHE_EMPTY);
                }
            }
            let ev = m.read(G_EVICTIONS);
            m.write(G_EVICTIONS, ev + 1);
            top = base;
            if n > end.saturating_sub(top) {
                m.fault("a remote memory is larger than the cache", n);
            }
        }
        m.write(e + 1, top);
        m.write(e + 2, root);
        m.write(G_CACHE_TOP, top + n);
    }
    Place::Direct(m.read(e + 1) + off)
}

/// The last words of a memory transfer are in: the memory is in the cache.
fn memory_in<M: Machine>(m: &mut M, h: &Header, prefix: &[u32]) {
    let (owner, n, off) = (prefix[0], prefix[2], prefix[3]);
    if off + (h.length - 4) == n {
        let e = CACHE_TABLE + owner * CACHE_ENTRY;
        m.write(e, CACHE_LOADED);
        m.annotate(note::MEMORY_IN, n);
    }
}

/// PAGE packet: owner, the page's root offset, n, offset, then words `offset..` of the
/// page (n words in all), into the cache words the waiting search reserved
/// ([`NodePager`]). Anything else — no page asked for, another owner, a page larger than
/// the budget, a packet past its end — is a fault.
fn place_page<M: Machine>(m: &mut M, h: &Header, prefix: &[u32]) -> Place {
    let (owner, root, n, off) = (prefix[0], prefix[1], prefix[2], prefix[3]);
    let Some(chunk) = h.length.checked_sub(4) else {
        m.fault("PAGE shorter than its prefix", h.length)
    };
    if m.read(G_PAGE_STATE) != PAGE_REQUESTED || owner != m.read(G_PAGE_OWNER) {
        m.fault("a PAGE that was not asked for (from node)", owner);
    }
    if n > m.read(G_PAGE_WORDS) || root >= n || off.checked_add(chunk).is_none_or(|e| e > n) {
        m.fault("malformed PAGE (words)", n);
    }
    Place::Direct(m.read(G_PAGE_DEST) + off)
}

/// The last words of a page are in: the waiting search may go on.
fn page_in<M: Machine>(m: &mut M, h: &Header, prefix: &[u32]) {
    let (root, n, off) = (prefix[1], prefix[2], prefix[3]);
    if off + (h.length - 4) == n {
        m.write(G_PAGE_N, n);
        m.write(G_PAGE_ROOT, root);
        m.write(G_PAGE_STATE, PAGE_LOADED);
    }
}
