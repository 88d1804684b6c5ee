//! What a node knows about the network: its id, the root, and where to send a message
//! for each node (the route table the thesis's `forward()` and `routing()` used).

/// The largest network the firmware supports (TI's 27-node network and the larger grids
/// the cost-model sweep uses fit).
pub const MAX_NODES: usize = 128;

/// A route-table entry meaning "no route" (the node itself, or unreachable).
pub const NO_ROUTE: u8 = 0xFF;

/// A node's view of the network, burnt into its program (the thesis hard-codes node ids:
/// "The node ID of each processor in the network is hard-coded", §4.4.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NetConfig {
    /// This node's id.
    pub me: u32,
    /// The root's id.
    pub root: u32,
    /// Number of nodes (ids `0..nodes`).
    pub nodes: u32,
    /// Comm port to send a message for node `d` on (`NO_ROUTE` for this node).
    pub routes: [u8; MAX_NODES],
    /// The root's port to the PC's interface card (`NO_ROUTE` on other nodes).
    pub pc_port: u8,
}

impl NetConfig {
    /// The port towards node `d` (the PC is reached through the root), or `None`.
    pub fn port_to(&self, d: u32) -> Option<u8> {
        let d = if d == crate::PC { self.root } else { d };
        if d == self.me {
            return if d == self.root && self.pc_port != NO_ROUTE {
                Some(self.pc_port)
            } else {
                None
            };
        }
        match self.routes.get(d as usize) {
            Some(&p) if p != NO_ROUTE => Some(p),
            _ => None,
        }
    }

    /// The worker ids (every node but the root), in id order.
    pub fn workers(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.nodes).filter(move |&n| n != self.root)
    }

    /// Number of workers.
    pub fn worker_count(&self) -> u32 {
        self.nodes.saturating_sub(1)
    }

    /// Words [`save`](Self::save) writes: the four ids and ports, then the route table.
    pub const WORDS: u32 = 4 + MAX_NODES as u32;

    /// Stores the configuration at `at` in the node's memory (the program keeps it there
    /// so its interrupt routines can read it): me, root, nodes, the PC port, then one
    /// word per route.
    pub fn save<M: c40::Machine>(&self, m: &mut M, at: c40::memmap::Addr) {
        m.write(at, self.me);
        m.write(at + 1, self.root);
        m.write(at + 2, self.nodes);
        m.write(at + 3, self.pc_port as u32);
        for (i, &p) in self.routes.iter().enumerate() {
            m.write(at + 4 + i as u32, p as u32);
        }
    }

    /// Reads back what [`save`](Self::save) stored at `at` (the route table first, as
    /// the firmware always has).
    pub fn load<M: c40::Machine>(m: &mut M, at: c40::memmap::Addr) -> NetConfig {
        let mut routes = [NO_ROUTE; MAX_NODES];
        for (i, r) in routes.iter_mut().enumerate() {
            *r = m.read(at + 4 + i as u32) as u8;
        }
        NetConfig {
            me: m.read(at),
            root: m.read(at + 1),
            nodes: m.read(at + 2),
            routes,
            pc_port: m.read(at + 3) as u8,
        }
    }
}

/// Tags of the firmware's trace annotations ([`c40::Machine::annotate`]), for reports.
pub mod note {
    /// A frame starts (value: frame number).
    pub const FRAME_START: u32 = 1;
    /// A block was traced (value: pixels).
    pub const BLOCK_TRACED: u32 = 2;
    /// A remote memory was requested (value: owner node).
    pub const REQMEM: u32 = 3;
    /// A remote memory arrived (value: words).
    pub const MEMORY_IN: u32 = 4;
    /// The root sent a frame's last block to the PC (value: frame number).
    pub const FRAME_DONE: u32 = 5;
    /// Words of local memory in use after loading the scene (value: words).
    pub const MEMORY_USED: u32 = 6;
    /// A pixel was traced again after a remote memory arrived (value: 1).
    pub const RETRACE: u32 = 7;

    // ---- animation and motion picture coherence (issue 6, docs/coherence.md) ----
    /// Root: pixels the frame re-traces (value: pixels), once its job lists are merged.
    pub const FRAME_PIXELS: u32 = 8;
    /// Root: the frame's rectangles did not fit the job lists (or the PIXLIST inbox), so
    /// the frame is re-rendered in full (value: frame).
    pub const FULL_FALLBACK: u32 = 9;
    /// Worker: it starts the update for a new frame (value: frame number).
    pub const NEXT_SCENE: u32 = 10;
    /// Worker: it sent an object to a neighbour (XFER; value: object id).
    pub const XFER_SENT: u32 = 11;
    /// Worker: an object left its space and was dropped (value: object id).
    pub const OBJ_DROPPED: u32 = 12;
    /// Worker: a moved object left its space but no neighbour took it, so it stays (the
    /// nearest-neighbour assumption failed; value: object id).
    pub const KEPT_OUTSIDE: u32 = 13;
    /// Worker: rectangles it sent in PIXLIST this frame (value: count).
    pub const RECTS_SENT: u32 = 14;
    /// Worker: live net entries after `update_netlist` (value: entries).
    pub const NET_ENTRIES: u32 = 15;
    /// Worker: a net entry was lost because its table is full (value: object id).
    pub const NET_OVERFLOW: u32 = 16;
    /// Worker: net entries sent to other workers this frame (LUXES and SHADOWS; value:
    /// count), annotated when the next frame's update starts.
    pub const NETS_SENT: u32 = 17;
    /// Worker: its update for the frame is done and GO is sent (value: frame number).
    pub const SCENE_READY: u32 = 18;

    // ---- the page-granular virtual memory (docs/raytrace-firmware.md) ----
    /// Worker: it asked another worker for a page (REQPAGE; value: owner node).
    pub const PAGE_REQUEST: u32 = 19;
    /// Worker: a page arrived (value: words).
    pub const PAGE_IN: u32 = 20;
    /// Worker: a full page cache made room for a page (value: pages evicted, the victim
    /// and the pages reached only through it).
    pub const PAGE_EVICT: u32 = 21;

    // ---- the ray tracer's work (MTV's statistics, `ppds_raytrace::Stats`) ----
    /// Worker: rays a block cast, primary and secondary, shadow rays not counted
    /// (value: rays).
    pub const RAYS: u32 = 22;
    /// Worker: shadow rays of a block (value: rays).
    pub const SHADOW_RAYS: u32 = 23;
    /// Worker: bounding-volume slab tests of a block (value: tests).
    pub const SLAB_TESTS: u32 = 24;
    /// Worker: primitive intersection tests of a block (value: tests).
    pub const PRIMITIVE_TESTS: u32 = 25;
}
