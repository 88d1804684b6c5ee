//! The link layer: sending messages with the DMA coprocessor, receiving them into memory
//! by interrupt without ever waiting for a word, and forwarding with hop-by-hop credits
//! so that no network of half-duplex C40 links can deadlock on its traffic
//! (`docs/protocol.md`, "Routing and flow control", has the argument in full).
//!
//! **Why DMA for sending.** A CPU that writes a full output FIFO stalls, and a stalled
//! C40 takes no interrupts (facts §2.1). If two nodes each wrote a long message to the
//! other with the CPU while their input FIFOs were read by interrupt routines, both would
//! stall with full FIFOs and neither would read: a deadlock (the thesis warns that large
//! memory transfers "could deadlock the system", §4.4.2). So every message goes out
//! through a per-port queue served by a DMA channel (channel `n` for port `n`, split
//! mode, primary half; thesis §2.1.2–2.1.3), and the CPU keeps computing and taking
//! interrupts while its messages leave.
//!
//! **Why the receiver never waits.** A comm-port link is half-duplex: one token, and the
//! token moves only between words (facts §2.3). A word its sender has started holds the
//! token until the receiver's input FIFO has room, so a receiver that stops reading one
//! port also stops the *other* direction of that link. The ICRDY routine
//! ([`drain`]) therefore reads only the words that are in the FIFO (the CPCR input
//! level) and returns; a message is assembled in memory over as many interrupts as it
//! takes. Nothing is forwarded straight from a FIFO (the cut-through forwards of earlier
//! versions held an input FIFO while waiting for an output, and chains of them closed
//! circles on 3 × 3 × 3 grids).
//!
//! **Why credits.** A message for another node is stored whole in a *landing buffer* of
//! the port it came in on, and sent on from there (store and forward). The sender sends
//! a message on a link only while it holds a *credit* for a free landing buffer of the
//! receiver's ([`LANDING`] per port and buffer class); the receiver returns the credit
//! with a header-only [`MsgType::Ack`] once the buffer has been read or sent on. So every
//! word that enters a link is taken by the receiver without it waiting for anything:
//! no word ever holds a token while the network waits, and what is left is the classic
//! store-and-forward condition — the routes' buffer dependencies must have no cycle,
//! which the buffer classes (a message moves to class 1 the first time its route turns
//! back in port order) give on the meshes the generators build (checked over their
//! route tables by `tests/tests/grid_render.rs`).
//!
//! **Memory.** Everything lives in node memory at the address given to [`Mailbox::new`]
//! ([`MAILBOX_WORDS`] words): per port the send queue (entries of four words: source,
//! length, done-word address, and the landing buffer whose credit returns when the entry
//! has gone), the link state (credits, ACKs owed, the neighbour's id), the receive state
//! and the landing buffers.

use crate::message::{stamp, Header, MsgType, HEADER_WORDS};
use crate::net::NetConfig;
use c40::cost::Overhead;
use c40::machine::Handler;
use c40::memmap::Addr;
use c40::periph::commport::{cpcr, input_fifo};
use c40::periph::dma::{ctrl, reg, DmaReg};
use c40::regs::{Iie, Interrupt};
use c40::Machine;

/// Entries per port queue.
pub const QUEUE: u32 = 32;
/// Entries of each queue kept for forwards: one per landing buffer of the node.
pub const FORWARD_RESERVE: u32 = 6 * (LANDING[0] + LANDING[1]);
/// Words per entry.
const ENTRY: u32 = 4;

// ---- per-port send state ----
const HEAD: u32 = 0;
const TAIL: u32 = 1;
/// What the port's DMA channel is doing: one of the `B_*` values.
const BUSY: u32 = 2;
/// Credits: free landing buffers of the neighbour's, classes 0 and 1.
const CREDIT: u32 = 3;
/// ACKs owed to the neighbour, classes 0 and 1.
const ACKS: u32 = 5;
/// The stream packet in progress: its data address and length.
const CUR_SRC: u32 = 7;
const CUR_LEN: u32 = 8;
/// The neighbour's id, from its HELLO (`NO_NEIGHBOUR` until then).
const NEIGH: u32 = 9;
/// A stream packet's header, prefix and offset (4 + 4 + 1 words).
const PKT: u32 = 10;
const ACK_BUF: u32 = 20;
const HELLO_BUF: u32 = 24;
const ENTRIES: u32 = 28;
/// Words per port.
const PORT_WORDS: u32 = ENTRIES + QUEUE * ENTRY;

const B_IDLE: u32 = 0;
const B_MSG: u32 = 1;
const B_STREAM_HEAD: u32 = 2;
const B_STREAM_DATA: u32 = 3;
const B_ACK: u32 = 4;

/// Entry length meaning "the source is a stream descriptor" ([`Mailbox::send_stream`]).
const STREAM: u32 = 0xFFFF_FFFF;
/// Entry field: no credit to return when the entry has gone.
const NO_ACK: u32 = 0xFFFF_FFFF;
/// No HELLO has come on the port.
pub const NO_NEIGHBOUR: u32 = 0xFFFF_FFFF;

// ---- per-port receive state ----
const RX_PHASE: u32 = 0;
const RX_GOT: u32 = 1;
const RX_HDR: u32 = 2;
const RX_DEST: u32 = 6;
const RX_LEFT: u32 = 7;
const RX_BUF: u32 = 8;
const RX_NPREFIX: u32 = 9;
const RX_PREFIX: u32 = 10;
const RX_PAYLOAD: u32 = 14;
const RX_WORDS: u32 = 16;

const P_HEADER: u32 = 0;
const P_PREFIX: u32 = 1;
const P_PAYLOAD: u32 = 2;
const P_HELD: u32 = 3;

/// Landing buffers per port and buffer class: class 0 then class 1.
pub const LANDING: [u32; 2] = [2, 1];
const LANDINGS: u32 = LANDING[0] + LANDING[1];
/// Payload words a landing buffer holds: every message but a long stream (IMAGE, OBJR)
/// fits, and streams are cut into packets of at most this size when forwarded.
pub const LANDING_PAYLOAD: u32 = 43;
/// Words per landing buffer: the done word (1 = free), the header, the payload.
const LANDING_WORDS: u32 = 1 + HEADER_WORDS as u32 + LANDING_PAYLOAD;

const SEND_WORDS: u32 = 6 * PORT_WORDS;
const RX_BASE: u32 = SEND_WORDS;
const LAND_BASE: u32 = RX_BASE + 6 * RX_WORDS;
const PC_PORT: u32 = LAND_BASE + 6 * LANDINGS * LANDING_WORDS;
/// Words the mailbox takes in memory.
pub const MAILBOX_WORDS: u32 = PC_PORT + 1;

/// Where an arriving message's payload goes ([`Receiver::place`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// Into the port's landing buffer (payloads up to [`LANDING_PAYLOAD`] words).
    Landing,
    /// To consecutive words from this address.
    Direct(Addr),
    /// Read this many payload words first (into the receive state), then ask again.
    Prefix(u32),
    /// Not now: stop reading the port until the program calls [`release`].
    Hold,
}

/// The program's side of receiving: where a message for this node goes, and what to do
/// with it once it is all in memory. Both run in the ICRDY routine and must not wait.
pub trait Receiver<M: Machine> {
    /// Where the payload of `h` goes; `prefix` holds the words a [`Place::Prefix`] asked
    /// for (empty at first).
    fn place(&self, m: &mut M, port: u8, h: &Header, prefix: &[u32]) -> Place;
    /// The message is in memory: the payload (after any prefix) starts at `payload`.
    fn deliver(&self, m: &mut M, port: u8, h: &Header, prefix: &[u32], payload: Addr);
}

/// Reads a message's payload from memory, word after word (what `in_word` did from the
/// FIFO in the thesis's `cpuint`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cursor {
    /// The next word.
    pub at: Addr,
}

impl Cursor {
    /// A cursor at `at`.
    pub const fn new(at: Addr) -> Cursor {
        Cursor { at }
    }
    /// The next word.
    #[inline]
    pub fn word<M: Machine>(&mut self, m: &mut M) -> u32 {
        let w = m.read(self.at);
        self.at += 1;
        w
    }
}

/// A stream to send: a message whose payload is a prefix and a long run of words in
/// memory, cut into packets of at most `chunk` data words ([`Mailbox::send_stream`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// OBJR-like: each packet's payload is `prefix`, the data offset, then the words.
    Offset {
        /// Up to four words every packet starts with.
        prefix: [u32; 4],
        /// How many of them.
        k: u32,
    },
    /// IMAGE-like: the data are the pixels of the block `[x0, y0, x1, y1]` row by row;
    /// each packet is a valid IMAGE of a sub-rectangle (whole rows, or a piece of one).
    Rect([u32; 4]),
}

/// Words of a stream descriptor.
pub const STREAM_WORDS: u32 = 13;
const D_DEST: u32 = 0;
const D_KIND: u32 = 1;
const D_SOURCE: u32 = 2;
const D_MODE: u32 = 3;
const D_K: u32 = 4;
const D_PREFIX: u32 = 5;
const D_DATA: u32 = 9;
const D_N: u32 = 10;
const D_CHUNK: u32 = 11;
const D_NEXT: u32 = 12;

/// The per-port DMA send queues, link state and receive state of a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mailbox {
    base: Addr,
}

impl Mailbox {
    /// A mailbox whose state lives at `base` (`MAILBOX_WORDS` words, initialised here)
    /// on a node whose printer-port card (if any) is on `pc_port` (its messages carry no
    /// stamp and no credits: the PC is not a C40).
    pub fn new<M: Machine>(m: &mut M, base: Addr, pc_port: u8) -> Mailbox {
        for i in 0..MAILBOX_WORDS {
            m.write(base + i, 0);
        }
        let mb = Mailbox { base };
        for p in 0..6u8 {
            let q = mb.port(p);
            m.write(q + CREDIT, LANDING[0]);
            m.write(q + CREDIT + 1, LANDING[1]);
            m.write(q + NEIGH, NO_NEIGHBOUR);
            for b in 0..LANDINGS {
                m.write(mb.landing(p, b), 1);
            }
        }
        m.write(base + PC_PORT, pc_port as u32);
        mb
    }

    /// The mailbox at `base`, already initialised (for interrupt routines).
    pub const fn at(base: Addr) -> Mailbox {
        Mailbox { base }
    }

    fn port(&self, p: u8) -> Addr {
        self.base + p as u32 * PORT_WORDS
    }

    fn rx(&self, p: u8) -> Addr {
        self.base + RX_BASE + p as u32 * RX_WORDS
    }

    /// Landing buffer `b` of port `p` (its done word).
    fn landing(&self, p: u8, b: u32) -> Addr {
        self.base + LAND_BASE + (p as u32 * LANDINGS + b) * LANDING_WORDS
    }

    fn credited<M: Machine>(&self, m: &mut M, p: u8) -> bool {
        m.read(self.base + PC_PORT) != p as u32
    }

    /// The neighbour on port `p`, once its HELLO has come.
    pub fn neighbour<M: Machine>(&self, m: &mut M, p: u8) -> Option<u32> {
        match m.read(self.port(p) + NEIGH) {
            NO_NEIGHBOUR => None,
            n => Some(n),
        }
    }

    /// Whether node `d` is known to be the neighbour the route to it starts with (then a
    /// stream to it goes as one message: nobody forwards it).
    pub fn is_neighbour<M: Machine>(&self, m: &mut M, net: &NetConfig, d: u32) -> bool {
        match net.port_to(d) {
            Some(p) if p < 6 => self.neighbour(m, p) == Some(d),
            _ => false,
        }
    }

    /// Sends HELLO on every port the route table uses (not the printer port): the
    /// neighbours learn who is on each of their ports.
    pub fn hello<M: Machine>(&self, m: &mut M, net: &NetConfig) {
        let mut used = 0u8;
        for d in 0..net.nodes {
            if let Some(p) = net.port_to(d) {
                if p < 6 && p != net.pc_port {
                    used |= 1 << p;
                }
            }
        }
        for p in 0..6u8 {
            if used & (1 << p) != 0 {
                let b = self.port(p) + HELLO_BUF;
                let h = Header::new(crate::PC, MsgType::Hello, net.me, 0);
                for (i, w) in h.words().into_iter().enumerate() {
                    m.write(b + i as u32, w);
                }
                if !self.send(m, p, b, HEADER_WORDS as u32, 0) {
                    m.fault("HELLO: send queue full", p as u32);
                }
            }
        }
    }

    /// Enqueues the message of `len` words (header first) at `src` for port `port`;
    /// `done` (if not 0) is set to 1 when it has been sent. Stamps the header for the
    /// link (class 0, no hops: the message starts here). Never blocks. Returns false
    /// when the queue is full.
    pub fn send<M: Machine>(&self, m: &mut M, port: u8, src: Addr, len: u32, done: Addr) -> bool {
        if self.credited(m, port) && len >= HEADER_WORDS as u32 {
            let k = m.read(src + 1) & 0xFFFF;
            m.write(src + 1, k | stamp::new(port, 0, 0) << 16);
        }
        self.push_own(m, port, [src, len, done, NO_ACK])
    }

    /// Enqueues a stream: a message to `dest` of type `kind` whose payload is made from
    /// `stream` and the `n` words at `data`, sent as packets of at most `chunk` data
    /// words (as one message if `chunk >= n`). The descriptor (`STREAM_WORDS` words at
    /// `desc`) must stay untouched until `done` is set. Never blocks.
    #[allow(clippy::too_many_arguments)]
    pub fn send_stream<M: Machine>(
        &self,
        m: &mut M,
        port: u8,
        desc: Addr,
        h: (u32, MsgType, u32),
        stream: Stream,
        data: Addr,
        n: u32,
        chunk: u32,
        done: Addr,
    ) -> bool {
        let (dest, kind, source) = h;
        m.write(desc + D_DEST, dest);
        m.write(desc + D_KIND, kind as u32);
        m.write(desc + D_SOURCE, source);
        match stream {
            Stream::Offset { prefix, k } => {
                m.write(desc + D_MODE, 1);
                m.write(desc + D_K, k.min(4));
                for (i, w) in prefix.into_iter().enumerate() {
                    m.write(desc + D_PREFIX + i as u32, w);
                }
            }
            Stream::Rect(r) => {
                m.write(desc + D_MODE, 2);
                m.write(desc + D_K, 4);
                for (i, w) in r.into_iter().enumerate() {
                    m.write(desc + D_PREFIX + i as u32, w);
                }
            }
        }
        m.write(desc + D_DATA, data);
        m.write(desc + D_N, n);
        m.write(desc + D_CHUNK, chunk.max(1));
        m.write(desc + D_NEXT, 0);
        self.push_own(m, port, [desc, STREAM, done, NO_ACK])
    }

    /// Enqueues one of this node's own messages, leaving [`FORWARD_RESERVE`] entries
    /// free: a forward (pushed from the ICRDY routine, which cannot wait) then always
    /// finds room, since no more messages than there are landing buffers can be
    /// waiting to be forwarded.
    fn push_own<M: Machine>(&self, m: &mut M, port: u8, e: [u32; 4]) -> bool {
        m.critical(|m| {
            let q = self.port(port);
            let used = m.read(q + TAIL).wrapping_sub(m.read(q + HEAD));
            // Nothing is forwarded to the printer port (messages for the PC end at the
            // root), so its queue needs no reserve.
            let reserve = if self.credited(m, port) {
                FORWARD_RESERVE
            } else {
                0
            };
            used + reserve < QUEUE && self.push(m, port, e)
        })
    }

    fn push<M: Machine>(&self, m: &mut M, port: u8, e: [u32; 4]) -> bool {
        m.critical(|m| {
            m.charge(Overhead::Call);
            let q = self.port(port);
            let head = m.read(q + HEAD);
            let tail = m.read(q + TAIL);
            if tail.wrapping_sub(head) >= QUEUE {
                return false;
            }
            let slot = q + ENTRIES + (tail % QUEUE) * ENTRY;
            for (i, w) in e.into_iter().enumerate() {
                m.write(slot + i as u32, w);
            }
            m.write(q + TAIL, tail.wrapping_add(1));
            self.kick(m, port);
            true
        })
    }

    /// Entries waiting or in progress on `port`, and ACKs owed on it.
    pub fn pending<M: Machine>(&self, m: &mut M, port: u8) -> u32 {
        let q = self.port(port);
        m.read(q + TAIL).wrapping_sub(m.read(q + HEAD))
            + m.read(q + ACKS)
            + m.read(q + ACKS + 1)
            + (m.read(q + BUSY) != B_IDLE) as u32
    }

    /// Starts the port's DMA channel on its next piece of work if it is idle: an ACK
    /// first (they need no credit, so they can never wait behind a message that waits for
    /// one), else the head entry if it has the credit it needs.
    fn kick<M: Machine>(&self, m: &mut M, port: u8) {
        let q = self.port(port);
        if m.read(q + BUSY) != B_IDLE {
            return;
        }
        for class in 0..2 {
            let owed = m.read(q + ACKS + class);
            if owed > 0 {
                m.write(q + ACKS + class, owed - 1);
                let mut h = Header::new(0, MsgType::Ack, 0, 0);
                h.route = stamp::new(port, class, 0);
                for (i, w) in h.words().into_iter().enumerate() {
                    m.write(q + ACK_BUF + i as u32, w);
                }
                m.write(q + BUSY, B_ACK);
                self.dma(m, port, q + ACK_BUF, HEADER_WORDS as u32);
                return;
            }
        }
        let credited = self.credited(m, port);
        loop {
            let head = m.read(q + HEAD);
            let tail = m.read(q + TAIL);
            if head == tail {
                return;
            }
            // The first entry that can go now: one that needs no credit, or one whose
            // class has a credit. A message waiting for a credit of one class must not
            // hold up the other class behind it (that would make class 0 wait for class
            // 1 and undo the classes); within a class the order is kept.
            let mut pick = None;
            let mut i = head;
            while i != tail {
                m.charge(Overhead::LoopIteration);
                let slot = q + ENTRIES + (i % QUEUE) * ENTRY;
                match self.needs_credit(m, slot, credited) {
                    None => {
                        pick = Some((i, None));
                        break;
                    }
                    Some(c) if m.read(q + CREDIT + c) > 0 => {
                        pick = Some((i, Some(c)));
                        break;
                    }
                    Some(_) => {}
                }
                i = i.wrapping_add(1);
            }
            let Some((i, class)) = pick else {
                return;
            };
            // Bring it to the head, the ones before it moving back one place.
            let mut k = i;
            while k != head {
                let a = q + ENTRIES + (k % QUEUE) * ENTRY;
                let b = q + ENTRIES + (k.wrapping_sub(1) % QUEUE) * ENTRY;
                for f in 0..ENTRY {
                    let x = m.read(a + f);
                    let y = m.read(b + f);
                    m.write(a + f, y);
                    m.write(b + f, x);
                }
                k = k.wrapping_sub(1);
            }
            let slot = q + ENTRIES + (head % QUEUE) * ENTRY;
            let src = m.read(slot);
            let len = m.read(slot + 1);
            if len == 0 {
                self.complete(m, slot);
                m.write(q + HEAD, head.wrapping_add(1));
                continue;
            }
            if let Some(c) = class {
                let n = m.read(q + CREDIT + c);
                m.write(q + CREDIT + c, n - 1);
            }
            if len == STREAM {
                let head_words = self.packet(m, port, src, credited);
                m.write(q + BUSY, B_STREAM_HEAD);
                self.dma(m, port, q + PKT, head_words);
            } else {
                m.write(q + BUSY, B_MSG);
                self.dma(m, port, src, len);
            }
            return;
        }
    }

    /// The credit class the entry at `slot` needs to start (its next packet, for a
    /// stream), or `None` if it needs none.
    fn needs_credit<M: Machine>(&self, m: &mut M, slot: Addr, credited: bool) -> Option<u32> {
        if !credited {
            return None;
        }
        let src = m.read(slot);
        let len = m.read(slot + 1);
        if len == STREAM {
            return Some(0);
        }
        if len < HEADER_WORDS as u32 {
            return None;
        }
        let kind = m.read(src + 1);
        match MsgType::from_code(kind) {
            Some(MsgType::Ack | MsgType::Hello) => None,
            _ => Some(stamp::class(kind >> 16)),
        }
    }

    /// Builds the next packet of the stream at `d` in the port's packet area: returns the
    /// words of its header part (header, prefix, offset) and leaves the data part in
    /// CUR_SRC / CUR_LEN.
    fn packet<M: Machine>(&self, m: &mut M, port: u8, d: Addr, credited: bool) -> u32 {
        let q = self.port(port);
        let n = m.read(d + D_N);
        let chunk = m.read(d + D_CHUNK);
        let off = m.read(d + D_NEXT);
        let data = m.read(d + D_DATA);
        let mut words = [0u32; 5];
        let (nw, c) = if m.read(d + D_MODE) == 1 {
            let k = m.read(d + D_K);
            for i in 0..k {
                words[i as usize] = m.read(d + D_PREFIX + i);
            }
            words[k as usize] = off;
            (k + 1, chunk.min(n - off))
        } else {
            let (x0, y0, x1, y1) = (
                m.read(d + D_PREFIX),
                m.read(d + D_PREFIX + 1),
                m.read(d + D_PREFIX + 2),
                m.read(d + D_PREFIX + 3),
            );
            let width = x1.wrapping_sub(x0).wrapping_add(1).max(1);
            let rows = y1.wrapping_sub(y0).wrapping_add(1);
            let row = off / width;
            let col = off % width;
            if chunk >= width && col == 0 {
                let r = (chunk / width).min(rows - row);
                words[..4].copy_from_slice(&[x0, y0 + row, x1, y0 + row + r - 1]);
                (4, r * width)
            } else {
                let c = chunk.min(width - col);
                words[..4].copy_from_slice(&[x0 + col, y0 + row, x0 + col + c - 1, y0 + row]);
                (4, c)
            }
        };
        let mut h = Header::new(
            m.read(d + D_DEST),
            MsgType::Image,
            m.read(d + D_SOURCE),
            nw + c,
        );
        h.kind = m.read(d + D_KIND);
        if credited {
            h.route = stamp::new(port, 0, 0);
        }
        for (i, w) in h.words().into_iter().enumerate() {
            m.write(q + PKT + i as u32, w);
        }
        for i in 0..nw {
            m.write(q + PKT + HEADER_WORDS as u32 + i, words[i as usize]);
        }
        m.write(q + CUR_SRC, data + off);
        m.write(q + CUR_LEN, c);
        HEADER_WORDS as u32 + nw
    }

    /// Programs channel `port` to send `len` words from `src` to the port's output FIFO.
    fn dma<M: Machine>(&self, m: &mut M, port: u8, src: Addr, len: u32) {
        let ch = port;
        m.write(reg(ch, DmaReg::Count), len);
        let mut c = ctrl::set(ctrl::TCC, ctrl::TRANSFER_MODE, 0b01);
        c = ctrl::set(c, ctrl::START, ctrl::start::RUN);
        // Split mode, primary half: memory → the port's output FIFO.
        m.write(reg(ch, DmaReg::Source), src);
        m.write(reg(ch, DmaReg::SourceIndex), 1);
        c |= ctrl::SPLIT_MODE;
        c = ctrl::set(c, ctrl::COM_PORT, port as u32);
        m.write(reg(ch, DmaReg::Control), c);
    }

    /// An entry has gone: set its done word, and owe the credit of the landing buffer it
    /// was forwarded from.
    fn complete<M: Machine>(&self, m: &mut M, slot: Addr) {
        let done = m.read(slot + 2);
        if done != 0 {
            m.write(done, 1);
        }
        let ack = m.read(slot + 3);
        if ack != NO_ACK {
            self.owe_ack(m, (ack & 0xFF) as u8, ack >> 8);
        }
    }

    fn owe_ack<M: Machine>(&self, m: &mut M, port: u8, class: u32) {
        if !self.credited(m, port) || port > 5 {
            return;
        }
        let q = self.port(port);
        let a = q + ACKS + (class & 1);
        let owed = m.read(a);
        m.write(a, owed + 1);
        self.kick(m, port);
    }

    /// The DMAINTn routine's work: the channel of port `port` has finished what it was
    /// doing; go on. Call from the DMAINT handler of channel `port`.
    pub fn on_dmaint<M: Machine>(&self, m: &mut M, port: u8) {
        m.charge(Overhead::Call);
        let q = self.port(port);
        // Reading the control register clears TCINT (see the emulator's DMA model).
        let _ = m.read(reg(port, DmaReg::Control));
        let head = m.read(q + HEAD);
        let slot = q + ENTRIES + (head % QUEUE) * ENTRY;
        match m.read(q + BUSY) {
            B_ACK => m.write(q + BUSY, B_IDLE),
            B_MSG => {
                m.write(q + BUSY, B_IDLE);
                self.complete(m, slot);
                m.write(q + HEAD, head.wrapping_add(1));
            }
            B_STREAM_HEAD if m.read(q + CUR_LEN) > 0 => {
                m.write(q + BUSY, B_STREAM_DATA);
                let (src, len) = (m.read(q + CUR_SRC), m.read(q + CUR_LEN));
                self.dma(m, port, src, len);
                return;
            }
            B_STREAM_HEAD | B_STREAM_DATA => {
                m.write(q + BUSY, B_IDLE);
                let d = m.read(slot);
                let next = m.read(d + D_NEXT) + m.read(q + CUR_LEN);
                m.write(d + D_NEXT, next);
                if next >= m.read(d + D_N) {
                    self.complete(m, slot);
                    m.write(q + HEAD, head.wrapping_add(1));
                }
            }
            _ => {}
        }
        self.kick(m, port);
    }

    // ---- receiving ------------------------------------------------------------------

    /// Whether port `port`'s receiving is held ([`Place::Hold`]).
    pub fn held<M: Machine>(&self, m: &mut M, port: u8) -> bool {
        m.read(self.rx(port) + RX_PHASE) == P_HELD
    }

    /// A free landing buffer of `port` for class `class` (its done word cleared).
    fn take_landing<M: Machine>(&self, m: &mut M, port: u8, class: u32) -> Option<Addr> {
        let (first, n) = if class == 0 {
            (0, LANDING[0])
        } else {
            (LANDING[0], LANDING[1])
        };
        for b in first..first + n {
            m.charge(Overhead::LoopIteration);
            let a = self.landing(port, b);
            if m.read(a) == 1 {
                m.write(a, 0);
                return Some(a);
            }
        }
        None
    }
}

fn set_icrdy<M: Machine>(m: &mut M, port: u8, on: bool) {
    let iie = m.iie();
    let mask = Interrupt::IcRdy(port).iie_mask().unwrap_or(0);
    m.set_iie(Iie(if on {
        iie.bits() | mask
    } else {
        iie.bits() & !mask
    }));
}

/// The ICRDY routine's work for port `port`: reads the words that are in the input FIFO
/// (never more: it never waits for a word), assembling messages in memory; a message for
/// this node goes where `recv` places it and is delivered once complete; a message for
/// another node is stored in a landing buffer and queued on the next hop's port. Link
/// messages (ACK, HELLO) are taken at their header.
pub fn drain<M: Machine, R: Receiver<M>>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    port: u8,
    recv: &R,
) {
    m.charge(Overhead::Call);
    let rx = mb.rx(port);
    loop {
        let phase = m.read(rx + RX_PHASE);
        if phase == P_HELD {
            return;
        }
        let level = c40::periph::commport::cpcr::decode_level(
            (m.read(cpcr(port)) & cpcr::INPUT_LEVEL) >> cpcr::INPUT_LEVEL_SHIFT,
        );
        if level == 0 {
            return;
        }
        let mut have = level;
        while have > 0 {
            let phase = m.read(rx + RX_PHASE);
            match phase {
                P_HEADER => {
                    let got = m.read(rx + RX_GOT);
                    let w = m.read(input_fifo(port));
                    have -= 1;
                    m.write(rx + RX_HDR + got, w);
                    if got + 1 < HEADER_WORDS as u32 {
                        m.write(rx + RX_GOT, got + 1);
                        continue;
                    }
                    m.write(rx + RX_GOT, 0);
                    m.write(rx + RX_NPREFIX, 0);
                    header_in(m, net, mb, port, recv);
                }
                P_PREFIX => {
                    let got = m.read(rx + RX_GOT);
                    let want = m.read(rx + RX_LEFT);
                    let w = m.read(input_fifo(port));
                    have -= 1;
                    m.write(rx + RX_PREFIX + got, w);
                    m.write(rx + RX_GOT, got + 1);
                    if got + 1 == want {
                        m.write(rx + RX_NPREFIX, want);
                        m.write(rx + RX_GOT, 0);
                        decide(m, net, mb, port, recv);
                    }
                }
                P_PAYLOAD => {
                    let left = m.read(rx + RX_LEFT);
                    let dest = m.read(rx + RX_DEST);
                    let n = left.min(have);
                    for i in 0..n {
                        let w = m.read(input_fifo(port));
                        m.write(dest + i, w);
                    }
                    have -= n;
                    m.write(rx + RX_DEST, dest + n);
                    m.write(rx + RX_LEFT, left - n);
                    if left == n {
                        finish(m, net, mb, port, recv);
                    }
                }
                _ => return,
            }
        }
    }
}

/// Resumes a held port (the program has made room): decides again where its message
/// goes and reads on. Call with interrupts enabled or not; it runs in a critical section.
pub fn release<M: Machine, R: Receiver<M>>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    port: u8,
    recv: &R,
) {
    if port > 5 {
        return;
    }
    m.critical(|m| {
        if !mb.held(m, port) {
            return;
        }
        // `decide` asks the program again (with the prefix, if one was read).
        m.write(mb.rx(port) + RX_PHASE, P_HEADER);
        decide(m, net, mb, port, recv);
        if !mb.held(m, port) {
            set_icrdy(m, port, true);
            drain(m, net, mb, port, recv);
        }
    });
}

fn header<M: Machine>(m: &mut M, rx: Addr) -> Header {
    Header::from_words([
        m.read(rx + RX_HDR),
        m.read(rx + RX_HDR + 1),
        m.read(rx + RX_HDR + 2),
        m.read(rx + RX_HDR + 3),
    ])
}

/// A header is in: link messages are taken here; a message for another node gets a
/// landing buffer; one for this node is placed by the program.
fn header_in<M: Machine, R: Receiver<M>>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    port: u8,
    recv: &R,
) {
    let rx = mb.rx(port);
    let h = header(m, rx);
    let q = mb.port(port);
    match h.msg_type() {
        // Both are header-only: a payload word would be read as the next header. The
        // checks compare words already read, so a valid message costs no cycle more.
        Some(MsgType::Ack) => {
            if h.length != 0 {
                m.fault("ACK with a payload", h.length);
            }
            let class = stamp::class(h.route);
            let a = q + CREDIT + class;
            let c = m.read(a);
            // An ACK returns a landing buffer this node took on the neighbour: more
            // credits than the neighbour has buffers would let a message arrive with none
            // free there (its "credit lost" fault), so catch it here, at its cause.
            if c >= LANDING[class as usize] {
                m.fault("ACK for a landing buffer that was not taken", port as u32);
            }
            m.write(a, c + 1);
            mb.kick(m, port);
            return;
        }
        Some(MsgType::Hello) => {
            if h.length != 0 {
                m.fault("HELLO with a payload", h.length);
            }
            if h.source as usize >= crate::MAX_NODES {
                m.fault("HELLO from an unknown node", h.source);
            }
            m.write(q + NEIGH, h.source);
            return;
        }
        _ => {}
    }
    let dest = if h.destination == crate::PC {
        net.root
    } else {
        h.destination
    };
    if dest != net.me {
        // Store and forward.
        if h.length > LANDING_PAYLOAD {
            m.fault(
                "a message to forward is longer than a landing buffer",
                h.length,
            );
        }
        let Some(buf) = mb.take_landing(m, port, stamp::class(h.route)) else {
            m.fault(
                "a message came without a free landing buffer (credit lost)",
                port as u32,
            );
        };
        for i in 0..HEADER_WORDS as u32 {
            let w = m.read(rx + RX_HDR + i);
            m.write(buf + 1 + i, w);
        }
        m.write(rx + RX_BUF, buf);
        m.write(rx + RX_DEST, buf + 1 + HEADER_WORDS as u32);
        m.write(rx + RX_LEFT, h.length);
        m.write(rx + RX_PHASE, P_PAYLOAD);
        if h.length == 0 {
            finish(m, net, mb, port, recv);
        }
        return;
    }
    m.write(rx + RX_BUF, 0);
    decide(m, net, mb, port, recv);
}

/// Asks the program where the payload of the message for this node goes.
fn decide<M: Machine, R: Receiver<M>>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    port: u8,
    recv: &R,
) {
    let rx = mb.rx(port);
    let h = header(m, rx);
    let np = m.read(rx + RX_NPREFIX);
    let mut prefix = [0u32; 4];
    for (i, p) in prefix.iter_mut().enumerate().take(np as usize) {
        *p = m.read(rx + RX_PREFIX + i as u32);
    }
    let left = h.length - np;
    match recv.place(m, port, &h, &prefix[..np as usize]) {
        Place::Hold => {
            m.write(rx + RX_PHASE, P_HELD);
            set_icrdy(m, port, false);
        }
        Place::Prefix(k) if k > 0 && np == 0 && k <= 4 && k <= h.length => {
            m.write(rx + RX_LEFT, k);
            m.write(rx + RX_GOT, 0);
            m.write(rx + RX_PHASE, P_PREFIX);
        }
        Place::Prefix(k) => m.fault("a message's prefix does not fit its length", k),
        Place::Landing => {
            if left > LANDING_PAYLOAD {
                m.fault("a message is longer than a landing buffer", h.length);
            }
            let Some(buf) = mb.take_landing(m, port, stamp::class(h.route)) else {
                m.fault(
                    "a message came without a free landing buffer (credit lost)",
                    port as u32,
                );
            };
            for i in 0..HEADER_WORDS as u32 {
                let w = m.read(rx + RX_HDR + i);
                m.write(buf + 1 + i, w);
            }
            m.write(rx + RX_BUF, buf);
            m.write(rx + RX_PAYLOAD, buf + 1 + HEADER_WORDS as u32);
            m.write(rx + RX_DEST, buf + 1 + HEADER_WORDS as u32);
            m.write(rx + RX_LEFT, left);
            m.write(rx + RX_PHASE, P_PAYLOAD);
            if left == 0 {
                finish(m, net, mb, port, recv);
            }
        }
        Place::Direct(a) => {
            m.write(rx + RX_PAYLOAD, a);
            m.write(rx + RX_DEST, a);
            m.write(rx + RX_LEFT, left);
            m.write(rx + RX_PHASE, P_PAYLOAD);
            if left == 0 {
                finish(m, net, mb, port, recv);
            }
        }
    }
}

/// A message's last word is in: forward it, or deliver it and return its credit.
fn finish<M: Machine, R: Receiver<M>>(
    m: &mut M,
    net: &NetConfig,
    mb: &Mailbox,
    port: u8,
    recv: &R,
) {
    let rx = mb.rx(port);
    m.write(rx + RX_PHASE, P_HEADER);
    m.write(rx + RX_GOT, 0);
    let h = header(m, rx);
    let buf = m.read(rx + RX_BUF);
    let class = stamp::class(h.route);
    let dest = if h.destination == crate::PC {
        net.root
    } else {
        h.destination
    };
    if dest != net.me {
        let Some(out) = net.port_to(dest) else {
            m.fault("message for a node with no route", h.destination);
        };
        let Some(new_class) = next_class(class, stamp::port(h.route), out) else {
            m.fault(
                "a route turns back twice (needs a third buffer class)",
                h.destination,
            );
        };
        let mut fwd = h;
        fwd.route = stamp::new(out, new_class, stamp::hops(h.route) + 1);
        if out == net.pc_port && net.me == net.root {
            fwd.route = 0;
        }
        m.write(buf + 2, fwd.words()[1]);
        let len = HEADER_WORDS as u32 + h.length;
        let ack = if mb.credited(m, port) {
            port as u32 | class << 8
        } else {
            NO_ACK
        };
        if !mb.push(m, out, [buf + 1, len, buf, ack]) {
            m.fault("forwarding queue full", out as u32);
        }
        return;
    }
    let np = m.read(rx + RX_NPREFIX);
    let mut prefix = [0u32; 4];
    for (i, p) in prefix.iter_mut().enumerate().take(np as usize) {
        *p = m.read(rx + RX_PREFIX + i as u32);
    }
    let payload = m.read(rx + RX_PAYLOAD);
    recv.deliver(m, port, &h, &prefix[..np as usize], payload);
    if buf != 0 {
        m.write(buf, 1);
    }
    if mb.credited(m, port) {
        mb.owe_ack(m, port, class);
    }
}

/// The buffer class a message in class `class`, which came over a link its last node
/// sent it on from port `prev`, has on the link out of port `out`: the class goes up when
/// the route turns back in port order (on the generators' meshes the ports are the
/// directions +x, +y, +z, −x, −y, −z, so a route in class 0 goes in a fixed direction
/// order and its buffers cannot wait in a circle; a route on the 3-D grid with the root
/// in the centre, which has a link fewer, turns back at most once). `None`: a second
/// turn, for which there is no class.
pub const fn next_class(class: u32, prev: u8, out: u8) -> Option<u32> {
    let c = class + (out < prev) as u32;
    if c < 2 {
        Some(c)
    } else {
        None
    }
}

/// DMAINTn handlers, one per channel, that serve the mailbox at `BASE`.
pub fn dmaint_handler<M: Machine, const BASE: u32, const PORT: u8>(m: &mut M) {
    Mailbox::at(BASE).on_dmaint(m, PORT);
}

/// Installs the six DMAINT handlers for the mailbox at `BASE` and enables them.
pub fn install_dmaint<M: Machine, const BASE: u32>(m: &mut M) {
    let handlers: [Handler<M>; 6] = [
        dmaint_handler::<M, BASE, 0>,
        dmaint_handler::<M, BASE, 1>,
        dmaint_handler::<M, BASE, 2>,
        dmaint_handler::<M, BASE, 3>,
        dmaint_handler::<M, BASE, 4>,
        dmaint_handler::<M, BASE, 5>,
    ];
    let mut mask = 0;
    for (n, h) in handlers.into_iter().enumerate() {
        m.install_handler(Interrupt::DmaInt(n as u8).vector(), h);
        mask |= Interrupt::DmaInt(n as u8).iie_mask().unwrap_or(0);
    }
    let iie = m.iie();
    m.set_iie(Iie(iie.bits() | mask));
}

/// Waits in IDLE until `cond` holds. The condition is checked with interrupts off, and
/// IDLE turns them on as it starts waiting, so a wake-up cannot slip in between the
/// check and the wait (the C40's IDLE sets GIE and waits in one instruction).
pub fn wait_until<M: Machine>(m: &mut M, mut cond: impl FnMut(&mut M) -> bool) {
    m.disable_interrupts();
    loop {
        m.charge(Overhead::Branch);
        if cond(m) {
            m.enable_interrupts();
            return;
        }
        m.idle();
        m.disable_interrupts();
    }
}
