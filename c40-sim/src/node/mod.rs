//! One emulated C40: its memories, control registers, timers and interrupt logic, and
//! the [`Machine`](c40::Machine) implementation its firmware runs against.
//!
//! The node's state is split in two:
//! * [`NodeCore`] — everything private to the processor (memories, register file,
//!   timers, statistics). The node's coroutine owns it outright, so memory accesses on
//!   the fast path touch no shared state.
//! * the shared [`World`](crate::sched::World) — what other nodes can see (global SRAM,
//!   comm-port links), borrowed only inside a machine call.

pub mod dma;
pub mod machine;
pub mod timer;

use crate::memory::NodeMemory;
use crate::time::Cycle;
use c40::memmap::{Addr, MemoryMap, LOCAL_SRAM_BASE};
use c40::regs::{Iif, Interrupt, RegisterFile};
use timer::Timer;

pub use machine::SimMachine;

/// Where interrupt handlers "live": host-compiled handlers have no C40 code, so each
/// installed handler is given a code address in this window and the vector table holds
/// that address, as on the real board. The default is the start of local SRAM, where the
/// program image of a PPDS node is loaded; firmware keeps its data above its code.
pub const DEFAULT_CODE_BASE: Addr = LOCAL_SRAM_BASE;

/// What the node did with its cycles.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// Cycles charged by running firmware (arithmetic, memory accesses, control
    /// overhead), outside interrupt handlers.
    pub compute: Cycle,
    /// Cycles charged inside interrupt handlers (including their entry and exit).
    pub interrupt: Cycle,
    /// Cycles spent waiting (IDLE, empty input FIFO, full output FIFO, bus contention).
    pub wait: Cycle,
    /// Interrupts taken.
    pub interrupts: u64,
    /// Times the node gave control back to the scheduler.
    pub suspensions: u64,
    /// Machine calls made.
    pub calls: u64,
    /// The longest run of cycles between two machine calls: the bound on how late an
    /// interrupt can be taken (interrupts are taken at machine-call boundaries).
    pub max_call_gap: Cycle,
}

/// The processor-private state of a node.
#[derive(Debug)]
pub struct NodeCore {
    /// The node's memories.
    pub memory: NodeMemory,
    /// The register file (control registers are live; the others are for debuggers and
    /// loaders).
    pub regs: RegisterFile,
    /// Timers 0 and 1.
    pub timers: [Timer; 2],
    /// The DMA coprocessor.
    pub dma: dma::Dma,
    /// GBCR and LBCR, kept as plain storage (their fields are not documented, facts §1.2).
    pub bus_control: [u32; 2],
    /// Code address of handler 0 (see [`DEFAULT_CODE_BASE`]).
    pub code_base: Addr,
    /// What the node did with its cycles.
    pub stats: NodeStats,
    /// Annotations left by the firmware: (time, tag, value); empty when the run's
    /// `SimConfig::keep_annotations` is off.
    pub annotations: Vec<(Cycle, u32, u32)>,
}

impl NodeCore {
    /// A node in reset state with memories sized by `map`.
    pub fn new(map: MemoryMap) -> NodeCore {
        NodeCore {
            memory: NodeMemory::new(map),
            regs: RegisterFile::default(),
            timers: [Timer::default(), Timer::default()],
            dma: dma::Dma::default(),
            bus_control: [0; 2],
            code_base: DEFAULT_CODE_BASE,
            stats: NodeStats::default(),
            annotations: Vec::new(),
        }
    }

    /// Advances the timers to `now`, latching their flags in IIF.
    pub(crate) fn advance_timers(&mut self, now: Cycle) {
        if self.timers[0].advance(now) {
            self.regs.iif.0 |= Iif::TINT0_FLAG;
        }
        if self.timers[1].advance(now) {
            self.regs.iif.0 |= Iif::TINT1_FLAG;
        }
    }

    /// The earliest time a timer whose interrupt is enabled expires.
    pub(crate) fn next_timer_interrupt(&self) -> Cycle {
        let mut t = crate::time::NEVER;
        if self.regs.iie.enables(Interrupt::Tint0) {
            t = t.min(self.timers[0].next_expiry());
        }
        if self.regs.iie.enables(Interrupt::Tint1) {
            t = t.min(self.timers[1].next_expiry());
        }
        t
    }

    /// The latched (flag) interrupt sources that are pending and enabled, highest
    /// priority first. Level sources (comm ports) are added by the machine.
    ///
    /// Priority among simultaneous interrupts is not in the sources read (facts §4.5,
    /// §9 item 8); like the C3x, the lowest vector offset wins: NMI, TINT0, IIOF0–3, the
    /// comm-port events, DMAINT0–5, TINT1.
    pub(crate) fn pending_latched(&self) -> Option<Interrupt> {
        /// Every IIF flag bit: each latched source below needs its own (IIOFn also its
        /// FUNC and EIIOF bits), so with none set nothing is pending.
        const FLAGS: u32 = Iif::NMI_FLAG
            | Iif::TINT0_FLAG
            | Iif::TINT1_FLAG
            | Iif::flag(0)
            | Iif::flag(1)
            | Iif::flag(2)
            | Iif::flag(3)
            | Iif::dmaint_flag(0)
            | Iif::dmaint_flag(1)
            | Iif::dmaint_flag(2)
            | Iif::dmaint_flag(3)
            | Iif::dmaint_flag(4)
            | Iif::dmaint_flag(5);
        let iif = self.regs.iif;
        let iie = self.regs.iie;
        if iif.0 & FLAGS == 0 {
            return None;
        }
        if iif.has(Iif::NMI_FLAG) {
            return Some(Interrupt::Nmi);
        }
        if iif.has(Iif::TINT0_FLAG) && iie.enables(Interrupt::Tint0) {
            return Some(Interrupt::Tint0);
        }
        for n in 0..4u8 {
            // An IIOF pin interrupts when configured as an interrupt (FUNC = 1), enabled
            // (EIIOF) and flagged.
            if iif.has(Iif::func(n) | Iif::eiiof(n) | Iif::flag(n)) {
                return Some(Interrupt::Iiof(n));
            }
        }
        for n in 0..6u8 {
            if iif.has(Iif::dmaint_flag(n)) && iie.enables(Interrupt::DmaInt(n)) {
                return Some(Interrupt::DmaInt(n));
            }
        }
        if iif.has(Iif::TINT1_FLAG) && iie.enables(Interrupt::Tint1) {
            return Some(Interrupt::Tint1);
        }
        None
    }
}

/// The interrupt sources `iie` and `iif` enable, for wait reports.
pub(crate) fn enabled_sources(iie: c40::regs::Iie, iif: Iif) -> Vec<Interrupt> {
    let mut v = Vec::new();
    for vec in 0..0x40 {
        if let Some(irq) = Interrupt::from_vector(vec) {
            let on = match irq {
                Interrupt::Nmi => false,
                Interrupt::Iiof(n) => iif.has(Iif::func(n) | Iif::eiiof(n)),
                other => iie.enables(other),
            };
            if on {
                v.push(irq);
            }
        }
    }
    v
}

/// The index of `handler` in a node's handler table, adding it if new: the "code
/// address" a vector holds is the code base plus this index (both backends install
/// handlers this way, so one firmware's vector table reads the same on each).
pub(crate) fn handler_slot<M>(
    handlers: &mut Vec<c40::machine::Handler<M>>,
    handler: c40::machine::Handler<M>,
) -> usize {
    match handlers
        .iter()
        .position(|&h| h as usize == handler as usize)
    {
        Some(i) => i,
        None => {
            handlers.push(handler);
            handlers.len() - 1
        }
    }
}
