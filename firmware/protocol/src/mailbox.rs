//! Sending messages with the DMA coprocessor, and receiving them by interrupt.
//!
//! **Why DMA.** A CPU that writes a full output FIFO stalls, and a stalled C40 takes no
//! interrupts (facts §2.1). If two nodes each wrote a long message to the other with the
//! CPU while their input FIFOs were read by interrupt routines, both would stall with
//! full FIFOs and neither would read: a deadlock (the thesis warns that large memory
//! transfers "could deadlock the system", §4.4.2). So every message goes out through a
//! per-port queue served by a DMA channel (channel `n` for port `n`, split mode, primary
//! half; thesis §2.1.2–2.1.3: "it may be beneficial to setup the DMAs to transfer to the
//! communication ports' FIFOs"), and the CPU keeps computing and taking interrupts
//! while its messages leave. Incoming messages are read by the ICRDY interrupt routine
//! (`cpuint`), which never writes a FIFO itself: a message for another node is forwarded
//! by a DMA transfer straight from the input FIFO to the output FIFO of the next hop,
//! with that input port's interrupt masked until the transfer is done.
//!
//! **Memory.** The queues live in node memory at the address given to [`Mailbox::new`]
//! ([`MAILBOX_WORDS`] words): per port a head, a tail and [`QUEUE`] entries of four
//! words — source address, length, the address of a word set to 1 when the entry has been
//! sent (0 for none), and the input port to forward from (or [`FROM_MEMORY`]).

use crate::message::{Header, HEADER_WORDS};
use crate::net::NetConfig;
use c40::cost::Overhead;
use c40::machine::Handler;
use c40::memmap::Addr;
use c40::periph::commport::{input_fifo, output_fifo};
use c40::periph::dma::{ctrl, reg, DmaReg};
use c40::regs::{Iie, Interrupt};
use c40::Machine;

/// Entries per port queue.
pub const QUEUE: u32 = 32;
/// Words per entry.
const ENTRY: u32 = 4;
/// Words per port: head, tail, entries.
const PORT_WORDS: u32 = 2 + QUEUE * ENTRY;
/// Words the mailbox takes in memory: the six queues and the hold mask.
pub const MAILBOX_WORDS: u32 = 6 * PORT_WORDS + 1;
/// Offset of the hold mask: input ports (bit n = port n) whose ICRDY interrupt the
/// program keeps masked for its own reasons; a finished forward does not unmask them.
const HOLD: u32 = 6 * PORT_WORDS;
/// Entry field: the data comes from memory (not forwarded from an input FIFO).
pub const FROM_MEMORY: u32 = 0xFFFF_FFFF;

/// The per-port DMA send queues of a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mailbox {
    base: Addr,
}

impl Mailbox {
    /// A mailbox whose state lives at `base` (`MAILBOX_WORDS` words, cleared here).
    pub fn new<M: Machine>(m: &mut M, base: Addr) -> Mailbox {
        for i in 0..MAILBOX_WORDS {
            m.write(base + i, 0);
        }
        Mailbox { base }
    }

    /// The mailbox at `base`, already initialised (for interrupt routines).
    pub const fn at(base: Addr) -> Mailbox {
        Mailbox { base }
    }

    fn port(&self, p: u8) -> Addr {
        self.base + p as u32 * PORT_WORDS
    }

    /// Enqueues `len` words at `src` for port `port`; `done` (if not 0) is set to 1 when
    /// they have been sent. Never blocks. Returns false when the queue is full.
    pub fn send<M: Machine>(&self, m: &mut M, port: u8, src: Addr, len: u32, done: Addr) -> bool {
        self.push(m, port, [src, len, done, FROM_MEMORY])
    }

    /// Enqueues the forwarding of `len` payload words from input port `from` to `port`,
    /// after the header (already read) stored at `header` (4 words).
    pub fn forward<M: Machine>(
        &self,
        m: &mut M,
        port: u8,
        header: Addr,
        from: u8,
        len: u32,
    ) -> bool {
        m.critical(|m| {
            self.push(m, port, [header, HEADER_WORDS as u32, 0, FROM_MEMORY])
                && self.push(m, port, [0, len, 0, from as u32])
        })
    }

    fn push<M: Machine>(&self, m: &mut M, port: u8, e: [u32; 4]) -> bool {
        m.critical(|m| {
            m.charge(Overhead::Call);
            let q = self.port(port);
            let head = m.read(q);
            let tail = m.read(q + 1);
            if tail.wrapping_sub(head) >= QUEUE {
                return false;
            }
            let slot = q + 2 + (tail % QUEUE) * ENTRY;
            for (i, w) in e.into_iter().enumerate() {
                m.write(slot + i as u32, w);
            }
            m.write(q + 1, tail.wrapping_add(1));
            if head == tail {
                self.start(m, port);
            }
            true
        })
    }

    /// Masks input port `port`'s ICRDY interrupt and holds it masked (a finished forward
    /// will not unmask it) until [`Mailbox::release`].
    pub fn hold<M: Machine>(&self, m: &mut M, port: u8) {
        let hold = m.read(self.base + HOLD);
        m.write(self.base + HOLD, hold | (1 << port));
        let iie = m.iie();
        let mask = Interrupt::IcRdy(port).iie_mask().unwrap_or(0);
        m.set_iie(Iie(iie.bits() & !mask));
    }

    /// Releases a held port: unmasks it unless a forward from it is still in progress.
    pub fn release<M: Machine>(&self, m: &mut M, port: u8) {
        let hold = m.read(self.base + HOLD);
        if hold & (1 << port) == 0 {
            return;
        }
        m.write(self.base + HOLD, hold & !(1 << port));
        let forwarding = (0..6u8).any(|q| {
            let qa = self.port(q);
            let (head, tail) = (m.read(qa), m.read(qa + 1));
            (head..tail).any(|i| m.read(qa + 2 + (i % QUEUE) * ENTRY + 3) == port as u32)
        });
        if !forwarding {
            let iie = m.iie();
            let mask = Interrupt::IcRdy(port).iie_mask().unwrap_or(0);
            m.set_iie(Iie(iie.bits() | mask));
        }
    }

    /// Whether port `port` is held.
    pub fn held<M: Machine>(&self, m: &mut M, port: u8) -> bool {
        m.read(self.base + HOLD) & (1 << port) != 0
    }

    /// Entries waiting or in progress on `port`.
    pub fn pending<M: Machine>(&self, m: &mut M, port: u8) -> u32 {
        let q = self.port(port);
        m.read(q + 1).wrapping_sub(m.read(q))
    }

    /// Starts the DMA transfer of the entry at the head of `port`'s queue (skipping
    /// empty entries).
    fn start<M: Machine>(&self, m: &mut M, port: u8) {
        let q = self.port(port);
        loop {
            let head = m.read(q);
            let tail = m.read(q + 1);
            if head == tail {
                return;
            }
            let slot = q + 2 + (head % QUEUE) * ENTRY;
            let src = m.read(slot);
            let len = m.read(slot + 1);
            let from = m.read(slot + 3);
            if len == 0 {
                self.complete(m, port, slot, from);
                m.write(q, head.wrapping_add(1));
                continue;
            }
            let ch = port;
            m.write(reg(ch, DmaReg::Count), len);
            let mut c = ctrl::set(ctrl::TCC, ctrl::TRANSFER_MODE, 0b01);
            c = ctrl::set(c, ctrl::START, ctrl::start::RUN);
            if from == FROM_MEMORY {
                // Split mode, primary half: memory → the port's output FIFO.
                m.write(reg(ch, DmaReg::Source), src);
                m.write(reg(ch, DmaReg::SourceIndex), 1);
                c |= ctrl::SPLIT_MODE;
                c = ctrl::set(c, ctrl::COM_PORT, port as u32);
            } else {
                // Unified: input FIFO of `from` → output FIFO of `port`.
                m.write(reg(ch, DmaReg::Source), input_fifo(from as u8));
                m.write(reg(ch, DmaReg::SourceIndex), 0);
                m.write(reg(ch, DmaReg::Destination), output_fifo(port));
                m.write(reg(ch, DmaReg::DestinationIndex), 0);
            }
            m.write(reg(ch, DmaReg::Control), c);
            return;
        }
    }

    fn complete<M: Machine>(&self, m: &mut M, _port: u8, slot: Addr, from: u32) {
        let done = m.read(slot + 2);
        if done != 0 {
            m.write(done, 1);
        }
        if from != FROM_MEMORY {
            // The forwarded message has gone: listen on its input port again, unless the
            // program holds it masked.
            let hold = m.read(self.base + HOLD);
            if hold & (1 << from) == 0 {
                let iie = m.iie();
                let mask = Interrupt::IcRdy(from as u8).iie_mask().unwrap_or(0);
                m.set_iie(Iie(iie.bits() | mask));
            }
        }
    }

    /// The DMAINTn routine's work: the head entry of port `port` has been sent; start the
    /// next. Call from the DMAINT handler of channel `port`.
    pub fn on_dmaint<M: Machine>(&self, m: &mut M, port: u8) {
        m.charge(Overhead::Call);
        let q = self.port(port);
        let head = m.read(q);
        let tail = m.read(q + 1);
        if head == tail {
            return;
        }
        // Reading the control register clears TCINT (see the emulator's DMA model).
        let _ = m.read(reg(port, DmaReg::Control));
        let slot = q + 2 + (head % QUEUE) * ENTRY;
        let from = m.read(slot + 3);
        self.complete(m, port, slot, from);
        m.write(q, head.wrapping_add(1));
        self.start(m, port);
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

/// Reads a message header from `port` in an ICRDY routine. A message for another node is
/// forwarded (its header stored at `scratch`, which must be four words private to
/// `port`; its payload by DMA; the input port's interrupt masked until it has gone) and
/// `None` is returned. Otherwise the header is returned with the payload still in the
/// FIFO for the caller to read. Messages for the PC are returned on the root (which
/// relays them) and forwarded towards the root elsewhere.
pub fn receive<M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mailbox: &Mailbox,
    port: u8,
    scratch: Addr,
) -> Option<Header> {
    let h = crate::port::read_header(m, port);
    let dest = if h.destination == crate::PC {
        if net.me == net.root {
            return Some(h);
        }
        net.root
    } else {
        h.destination
    };
    if dest == net.me {
        return Some(h);
    }
    let Some(out) = net.port_to(dest) else {
        m.fault("message for a node with no route", h.destination);
    };
    for (i, w) in h.words().into_iter().enumerate() {
        m.write(scratch + i as u32, w);
    }
    // Mask this port's ICRDY until the payload has been forwarded.
    let iie = m.iie();
    let mask = Interrupt::IcRdy(port).iie_mask().unwrap_or(0);
    m.set_iie(Iie(iie.bits() & !mask));
    if !mailbox.forward(m, out, scratch, port, h.length) {
        m.fault("forwarding queue full", out as u32);
    }
    None
}

/// [`receive`], but a message for another node that fits a free buffer of `pool` is
/// read whole into it here and sent on from memory (store and forward); only a message
/// too long for a buffer, or one that finds every buffer busy, is forwarded straight
/// from the input FIFO by DMA (cut-through, as [`receive`] does).
///
/// **Why.** Links are half-duplex. A cut-through forward holds its input FIFO until its
/// output can take the words, so two nodes forwarding to each other over one link, each
/// waiting for the other's token, can wait in a circle (seen on a 3 × 2 grid when every
/// worker sends to every other at once: FLASH, NETMAP, BV). A stored message frees its
/// input FIFO at once and leaves from memory, so short messages never take part in such
/// a circle. Long messages (IMAGE blocks, memory transfers) still go cut-through.
pub fn receive_stored<M: Machine>(
    m: &mut M,
    net: &NetConfig,
    mailbox: &Mailbox,
    port: u8,
    scratch: Addr,
    pool: &crate::pool::Pool,
) -> Option<Header> {
    let h = crate::port::read_header(m, port);
    let dest = if h.destination == crate::PC {
        if net.me == net.root {
            return Some(h);
        }
        net.root
    } else {
        h.destination
    };
    if dest == net.me {
        return Some(h);
    }
    let Some(out) = net.port_to(dest) else {
        m.fault("message for a node with no route", h.destination);
    };
    let fits = (h.length as u64) + HEADER_WORDS as u64 + 1 <= pool.size as u64;
    if let Some(buf) = if fits { pool.try_take(m) } else { None } {
        for (i, w) in h.words().into_iter().enumerate() {
            m.write(buf + i as u32, w);
        }
        for i in 0..h.length {
            let w = crate::port::in_word(m, port);
            m.write(buf + HEADER_WORDS as u32 + i, w);
        }
        if !mailbox.send(m, out, buf, HEADER_WORDS as u32 + h.length, buf - 1) {
            m.fault("forwarding queue full", out as u32);
        }
        return None;
    }
    for (i, w) in h.words().into_iter().enumerate() {
        m.write(scratch + i as u32, w);
    }
    let iie = m.iie();
    let mask = Interrupt::IcRdy(port).iie_mask().unwrap_or(0);
    m.set_iie(Iie(iie.bits() & !mask));
    if !mailbox.forward(m, out, scratch, port, h.length) {
        m.fault("forwarding queue full", out as u32);
    }
    None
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
