//! What the emulator records as it runs, for the trace file and its exporters.
//!
//! The emulator calls a [`TraceSink`] with a [`TraceEvent`] for every comm-port action,
//! every word and token handover on every link, every wait and interrupt of every node,
//! and every firmware annotation, in the order it learns of them. (Link events come when
//! the link is processed, which may be after later node events: consumers sort by time.)
//! A run without a sink pays nothing but a branch.

pub mod file;

use crate::commport::{Action, End, HandoverEvent, WordEvent};
use crate::error::NodeId;
use crate::interconnect::Attach;
use crate::time::Cycle;

/// Why a node waited.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WaitKind {
    /// IDLE, waiting for an interrupt.
    Idle,
    /// Stalled reading an empty input FIFO of a port.
    Input(u8),
    /// Stalled writing a full output FIFO of a port.
    Output(u8),
    /// Suspended to let the rest of the machine catch up (an exact CPCR read, or the
    /// quantum). Not emulated waiting: it costs the node no emulated time.
    Sync,
}

/// One thing that happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TraceEvent {
    /// An end of a link acted at a cycle (the CPU or DMA accessed a FIFO or set halts).
    LinkAction {
        /// The link.
        link: usize,
        /// Which end.
        end: End,
        /// When.
        cycle: Cycle,
        /// What.
        action: Action,
    },
    /// A word crossed a link.
    Word {
        /// The link.
        link: usize,
        /// The word and its times.
        word: WordEvent,
    },
    /// A token moved.
    Handover {
        /// The link.
        link: usize,
        /// The handover and its times.
        handover: HandoverEvent,
    },
    /// A node waited from `since` to `until`.
    Wait {
        /// The node.
        node: NodeId,
        /// Why.
        kind: WaitKind,
        /// Start.
        since: Cycle,
        /// End.
        until: Cycle,
    },
    /// A node ran an interrupt handler from `start` (the interrupt was taken) to `end`
    /// (RETI).
    Interrupt {
        /// The node.
        node: NodeId,
        /// The vector offset.
        vector: u32,
        /// Taken.
        start: Cycle,
        /// Returned.
        end: Cycle,
    },
    /// A DMA channel was busy from `start` to `end`.
    DmaBusy {
        /// The node.
        node: NodeId,
        /// The channel.
        channel: u8,
        /// Start.
        start: Cycle,
        /// End.
        end: Cycle,
    },
    /// The firmware left an annotation ([`c40::Machine::annotate`]).
    Annotation {
        /// The node.
        node: NodeId,
        /// When.
        cycle: Cycle,
        /// The firmware's tag.
        tag: u32,
        /// Its value.
        value: u32,
    },
    /// A byte crossed the PC's printer port.
    PrinterByte {
        /// True for PC → board, false for board → PC.
        to_board: bool,
        /// The byte.
        byte: u8,
        /// When the strobe started.
        start: Cycle,
        /// When the byte was done.
        end: Cycle,
    },
    /// A node's firmware returned (or the node stopped).
    Finished {
        /// The node.
        node: NodeId,
        /// When.
        cycle: Cycle,
    },
}

/// What a trace starts with: how the run was set up.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct TraceHeader {
    /// The seed of the run.
    pub seed: u64,
    /// The run's settings as `key=value` lines (scene, topology, quantum, link timing…).
    pub config: Vec<(String, String)>,
    /// Number of nodes.
    pub nodes: usize,
    /// Each link's two ends, in link order (end A owns the token at reset).
    pub links: Vec<[Attach; 2]>,
}

/// Where trace events go.
pub trait TraceSink {
    /// Called once when the links are known, before any event.
    fn begin(&mut self, header: &TraceHeader);
    /// One event.
    fn event(&mut self, e: &TraceEvent);
    /// Called when the run ends (also after an error).
    fn finish(&mut self) {}
    /// Whether the sink wants the per-access events, [`TraceEvent::LinkAction`] and
    /// [`TraceEvent::DmaBusy`]: one per FIFO access, the most frequent events of a run.
    /// A sink that only counts words, waits and annotations (the run report) declines
    /// them, and the emulator then does not build them. Asked once, when the run starts.
    fn wants_accesses(&self) -> bool {
        true
    }
}

/// A sink that keeps everything in memory (tests, small runs).
#[derive(Clone, Debug, Default)]
pub struct MemorySink {
    /// The header.
    pub header: TraceHeader,
    /// Every event, in emission order.
    pub events: Vec<TraceEvent>,
}

impl TraceSink for MemorySink {
    fn begin(&mut self, header: &TraceHeader) {
        self.header = header.clone();
    }
    fn event(&mut self, e: &TraceEvent) {
        self.events.push(*e);
    }
}

/// A sink shared between the run and its owner (so the owner can read it afterwards).
impl<T: TraceSink> TraceSink for std::rc::Rc<std::cell::RefCell<T>> {
    fn begin(&mut self, header: &TraceHeader) {
        self.borrow_mut().begin(header);
    }
    fn event(&mut self, e: &TraceEvent) {
        self.borrow_mut().event(e);
    }
    fn finish(&mut self) {
        self.borrow_mut().finish();
    }
    fn wants_accesses(&self) -> bool {
        self.borrow().wants_accesses()
    }
}
