//! Where a worker keeps what in its 64K words of local SRAM (thesis §2.2.2), and how much
//! room a scene leaves — the pre-flight check the PC runs before rendering.
//!
//! ```text
//! 0x30_0000  program image (code)                       CODE_WORDS
//! 0x30_2000  interrupt vector table (512-word aligned)  64
//! 0x30_2040  variables shared by interrupts and main    G_WORDS
//!            configuration (node ids, route table)      CFG_WORDS
//!            link layer (send queues, receive state,    MAILBOX_WORDS
//!            landing buffers)
//!            IMAGE stream descriptors, PACK ring, cache table, request headers
//!            small message buffers, two IMAGE buffers
//! MEMORY_BASE  scene record, lights, surfaces, stand-ins for remote spaces,
//!              then the permanent objects and their hierarchy,
//!              then the cache of remote memories              … up to 0x31_0000
//! ```

use c40::memmap::{Addr, LOCAL_SRAM_BASE, LOCAL_SRAM_WORDS};
use ppds_protocol::mailbox::{MAILBOX_WORDS, STREAM_WORDS};
use ppds_protocol::net::NetConfig;
use ppds_protocol::pool::Pool;
use ppds_protocol::MAX_NODES;

/// Words reserved for the program image (the thesis's code listing "would have taken
/// over 200 pages"; 8K words is a generous C40 code size for it).
pub const CODE_WORDS: u32 = 0x2000;
/// The interrupt vector table.
pub const IVT: Addr = LOCAL_SRAM_BASE + CODE_WORDS;
/// Shared variables.
pub const G: Addr = IVT + 0x40;
/// Words of shared variables.
pub const G_WORDS: u32 = 64;
pub(crate) const G_FLAGS: Addr = G;
pub(crate) const G_NOBJ: Addr = G + 1;
pub(crate) const G_PERM: Addr = G + 2; // 4 words
pub(crate) const G_LIST: Addr = G + 6; // 4 words
pub(crate) const G_OWN_BASE: Addr = G + 10;
pub(crate) const G_OWN_ROOT: Addr = G + 11;
pub(crate) const G_BUILT: Addr = G + 12;
pub(crate) const G_CACHE_BASE: Addr = G + 13;
pub(crate) const G_CACHE_TOP: Addr = G + 14;
pub(crate) const G_BV_COUNT: Addr = G + 15;
pub(crate) const G_SCENE: Addr = G + 16;
pub(crate) const G_RUN_FLAGS: Addr = G + 17;
pub(crate) const G_FRAMES: Addr = G + 18;
pub(crate) const G_PACK_HEAD: Addr = G + 19;
pub(crate) const G_PACK_TAIL: Addr = G + 20;
pub(crate) const G_STUBS: Addr = G + 21;
pub(crate) const G_REQ_PENDING: Addr = G + 22; // 4 words: a bit per node
                                               // ---- animation (docs/coherence.md) ----
/// The latest NFRAME's frame number.
pub(crate) const G_NFRAME: Addr = G + 26;
/// FLASH messages received (all frames).
pub(crate) const G_FLASH: Addr = G + 27;
/// Last NETMAP messages received (all frames).
pub(crate) const G_NETMAPS: Addr = G + 28;
/// Entries in the MOVEDATA inbox.
pub(crate) const G_MOVED_N: Addr = G + 29;
/// Records in the XFER inbox.
pub(crate) const G_XFER_N: Addr = G + 30;
/// Ids in the NETMAP inbox.
pub(crate) const G_NETMAP_N: Addr = G + 31;
/// One past the last word the cache may use (`MEMORY_END` for a single frame; below the
/// animation tables and the object list when animating).
pub(crate) const G_CACHE_END: Addr = G + 32;
/// Base of the animation tables (0: none).
pub(crate) const G_ANIM: Addr = G + 33;
/// Slots of the net table (a power of two; 0: no nets).
pub(crate) const G_NET_SLOTS: Addr = G + 34;
/// Live entries of the net table.
pub(crate) const G_NET_LIVE: Addr = G + 35;
/// Times the cache was emptied to make room (the shadow cache is cleared after one).
pub(crate) const G_EVICTIONS: Addr = G + 36;
/// Net entries sent to other workers since the last frame's update.
pub(crate) const G_NETS_SENT: Addr = G + 37;
/// [`G_EVICTIONS`] when the shadow cache was last cleared.
pub(crate) const G_EVICTIONS_SEEN: Addr = G + 38;
/// BVs received before VIEW.
pub(crate) const G_EARLY_BV: Addr = G + 39;
/// The scene's bounds (6 scalars, room for 2-word scalars): the workers' spaces are
/// the root's tiles of them.
pub(crate) const G_BOUNDS: Addr = G + 40;
/// The illumination nets' threshold (a scalar).
pub(crate) const G_THRESHOLD: Addr = G + 52;
// ---- the page-granular virtual memory (docs/raytrace-firmware.md, "Virtual memory";
// written only when the worker runs with pages: 0 everywhere for whole memories) ----
/// The page budget in words (0: whole-memory virtual memory, the thesis's).
pub(crate) const G_PAGE_WORDS: Addr = G + 54;
/// The page this worker waits for: one of the `PAGE_*` states.
pub(crate) const G_PAGE_STATE: Addr = G + 55;
/// The node it was asked of.
pub(crate) const G_PAGE_OWNER: Addr = G + 56;
/// Where it goes: the cache words reserved for it (the budget's worth).
pub(crate) const G_PAGE_DEST: Addr = G + 57;
/// Its words and its root's offset, once it is in.
pub(crate) const G_PAGE_N: Addr = G + 58;
pub(crate) const G_PAGE_ROOT: Addr = G + 59;
/// The owner's page buffer: a done word (1 = free), the stream descriptor, the page.
pub(crate) const G_PAGE_BUF: Addr = G + 60;
/// Page requests received and not served yet.
pub(crate) const G_PAGE_NPENDING: Addr = G + 61;
/// The requester to look at first next time (requests are served round robin).
pub(crate) const G_PAGE_NEXT: Addr = G + 62;
/// Searches begun with pages (the page cache's clock: a page entered by the current
/// search is not evicted, `ppds_raytrace::pager::Slots`).
pub(crate) const G_PAGE_CLOCK: Addr = G + 63;
pub(crate) const PAGE_IDLE: u32 = 0;
pub(crate) const PAGE_REQUESTED: u32 = 1;
pub(crate) const PAGE_LOADED: u32 = 2;
/// Words of the owner's page buffer before the page: the done word and the stream
/// descriptor.
pub const PAGE_BUF_HEADER: u32 = 1 + STREAM_WORDS;
/// With pages, a requester's entry of [`OBJR_HEADERS`] (unused: no whole memory is
/// sent) keeps its page request: word 1 set while one waits, word 2 its offset.
pub(crate) const REQ_PAGE_WAITING: u32 = 1;
pub(crate) const REQ_PAGE_OFFSET: u32 = 2;
pub(crate) const FLAG_VIEW: u32 = 1;
pub(crate) const FLAG_LOBJ: u32 = 2;
pub(crate) const FLAG_STOP: u32 = 4;
/// An OBJ is being put together from OBJP parts at [`OBJ_STAGE`].
pub(crate) const FLAG_OBJP: u32 = 8;
/// The node's configuration, for the interrupt routines.
pub(crate) const CFG: Addr = G + G_WORDS;
const CFG_WORDS: u32 = NetConfig::WORDS;
pub(crate) const MAILBOX: Addr = CFG + CFG_WORDS;
/// The stream descriptors of the two IMAGE buffers.
pub(crate) const IMAGE_DESC: Addr = MAILBOX + MAILBOX_WORDS;
pub(crate) const PACK_RING: Addr = IMAGE_DESC + 2 * STREAM_WORDS;
pub(crate) const PACK_SLOTS: u32 = 8;
/// Per node: state, cached base, cached root, stand-in base, stand-in root.
pub(crate) const CACHE_TABLE: Addr = PACK_RING + PACK_SLOTS * 5;
pub(crate) const CACHE_ENTRY: u32 = 5;
pub(crate) const CACHE_EMPTY: u32 = 0;
pub(crate) const CACHE_REQUESTED: u32 = 1;
pub(crate) const CACHE_LOADED: u32 = 2;
/// Per requester: done word, then the memory transfer's stream descriptor.
pub(crate) const OBJR_HEADERS: Addr = CACHE_TABLE + MAX_NODES as u32 * CACHE_ENTRY;
pub(crate) const OBJR_HEADER_WORDS: u32 = 1 + STREAM_WORDS;
/// Small message buffers.
pub(crate) const SMALL: Pool = Pool {
    base: OBJR_HEADERS + MAX_NODES as u32 * OBJR_HEADER_WORDS,
    count: 16,
    size: 48,
};
/// The largest block the root hands out (`ppds_root::MAX_BLOCK`).
pub const MAX_BLOCK: u32 = 2048;
/// IMAGE buffers: done word, header, four corners, pixels.
pub(crate) const IMAGE: Pool = Pool {
    base: SMALL.base + SMALL.count * SMALL.size,
    count: 2,
    size: 1 + 4 + 4 + MAX_BLOCK,
};
/// Where the parts of an OBJ too long for one landing buffer (`OBJP`) are put together:
/// the OBJ's length, the words in so far, then the OBJ (valid while `FLAG_OBJP` is set). It overlays the first IMAGE
/// buffer past its done word, which nothing uses before the worker's main loop traces its
/// first block, and that waits for LOBJ, after which no OBJP is taken.
pub(crate) const OBJ_STAGE: Addr = IMAGE.base + 1;
/// Words of an OBJ the stage holds.
pub const OBJ_STAGE_WORDS: u32 = IMAGE.size - 1 - 2;

/// MOVEDATA entries one frame may bring (moved objects this worker holds): id and the
/// centre (room for 2-word scalars).
pub const MAX_MOVED: u32 = 256;
pub(crate) const MOVED_ENTRY: u32 = 7;
/// Objects the XFER inbox holds per frame, and the words of each slot (a length word
/// and the record: a sphere's record with 2-word scalars is 25 words).
pub const MAX_XFER: u32 = 32;
pub(crate) const XFER_SLOT: u32 = 26;
/// Object ids a frame's NETMAPs may name, in (from the other workers) and out (this
/// worker's own moved objects' nets).
pub const MAX_NETMAP: u32 = 512;
/// Net-table slots when memory allows ([`MIN_NET_SLOTS`] otherwise). Two words a slot;
/// the table is kept at most three-quarters full.
pub const NET_SLOTS: u32 = 1024;
/// The smallest net table.
pub const MIN_NET_SLOTS: u32 = 256;

/// Words of the animation tables (taken from the top of the permanent arena when a run
/// has more than one frame): the MOVEDATA, XFER and NETMAP inboxes, the outgoing NETMAP
/// set and, with coherence, the net table of `net_slots` slots.
pub const fn anim_words(net_slots: u32) -> u32 {
    MAX_MOVED * MOVED_ENTRY + MAX_XFER * XFER_SLOT + 2 * MAX_NETMAP + 2 * net_slots
}

/// The net-table slots a worker takes when it animates: [`NET_SLOTS`] with coherence,
/// halved down to [`MIN_NET_SLOTS`] while the tables and a rebuild's hierarchy over
/// `objects` and a frame's [`MAX_XFER`] arrivals would not fit `available` words of the
/// permanent arena; 0 without coherence (no nets). One rule for the worker and for the
/// PC's check before a run (`ppds_host::run::worker_memory_run`).
pub const fn animation_net_slots(coherence: bool, objects: u64, available: u64, w: u32) -> u32 {
    use ppds_raytrace::footprint::{build_scratch_words, hierarchy_words};
    let n = objects + MAX_XFER as u64;
    let need = hierarchy_words(n, w).1 + build_scratch_words(n, w);
    let mut slots = if coherence { NET_SLOTS } else { 0 };
    while slots > MIN_NET_SLOTS && anim_words(slots) as u64 + need > available {
        slots /= 2;
    }
    slots
}

/// The animation tables at `base`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Anim {
    pub moved: Addr,
    pub xfer: Addr,
    pub netmap_in: Addr,
    pub netmap_out: Addr,
    pub net: Addr,
}

impl Anim {
    pub const fn at(base: Addr) -> Anim {
        let xfer = base + MAX_MOVED * MOVED_ENTRY;
        let netmap_in = xfer + MAX_XFER * XFER_SLOT;
        let netmap_out = netmap_in + MAX_NETMAP;
        Anim {
            moved: base,
            xfer,
            netmap_in,
            netmap_out,
            net: netmap_out + MAX_NETMAP,
        }
    }
}

/// First word of the scene memory.
pub const MEMORY_BASE: Addr = IMAGE.base + IMAGE.count * IMAGE.size;
/// One past the last word of local SRAM.
pub const MEMORY_END: Addr = LOCAL_SRAM_BASE + LOCAL_SRAM_WORDS;
/// BVs that arrive before VIEW (another worker's BV can overtake the root's VIEW on a
/// multi-hop network) wait at the top of memory, where the object list goes once VIEW
/// has come: node, then the six extents (room for 2-word scalars).
pub(crate) const MAX_EARLY_BV: u32 = MAX_NODES as u32;
pub(crate) const EARLY_BV_WORDS: u32 = 13;
pub(crate) const EARLY_BV: Addr = MEMORY_END - MAX_EARLY_BV * EARLY_BV_WORDS;

const _: () = assert!(MEMORY_BASE < MEMORY_END);

/// Words left for the scene, the permanent objects, their hierarchy and the cache.
pub const fn available_words() -> u32 {
    MEMORY_END - MEMORY_BASE
}

/// Words a worker needs before it can trace: the scene record (`scene_words`), the
/// stand-ins for `nodes` spaces (`header` words each), the list of object addresses
/// (the larger of `objects` and 64, sized as a sixteenth of what is left), and the
/// permanent objects with the hierarchy's build at its peak (`peak`).
pub fn required_words(scene_words: u64, nodes: u32, header: u32, objects: u32, peak: u64) -> u64 {
    scene_words + nodes as u64 * header as u64 + (objects.max(64) as u64) + peak
}
