//! The deterministic scheduler's shared state: the event queue, each node's published
//! status, and the resources nodes share (global SRAM; links and devices arrive with the
//! comm ports).
//!
//! # Execution model (see `docs/execution-model.md`)
//! Each node runs its firmware on its own coroutine with its own clock. The scheduler
//! always resumes the runnable node with the earliest clock (ties: lowest node index),
//! after first processing every pending event at or before that time (ties: insertion
//! order). A resumed node runs until its clock passes its *limit* — the earliest clock of
//! any other runnable node or pending event, plus the **quantum** — or until it waits.
//! Cross-node effects are therefore ordered by (time, sequence), and a node runs ahead of
//! the rest of the machine by at most the quantum (temporal decoupling, as SystemC
//! TLM-2.0's quantum keeper). Nothing depends on host threads or host time.

use crate::error::{NodeId, WaitReason};
use crate::memory::GlobalSram;
use crate::time::{Cycle, NEVER};

/// Settings of a run that do not change what the firmware computes, only how exactly
/// and how fast time is modelled.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct SimConfig {
    /// How far (in cycles) a node may run ahead of the earliest other activity before it
    /// synchronises. 0 orders every shared access exactly; the reference setting is one
    /// comm-port word time (5 cycles), for which comm-port traffic is exact as well
    /// (`docs/execution-model.md` §"The quantum").
    pub quantum: Cycle,
    /// A node whose clock passes this is stopped as a runaway.
    pub cycle_limit: Cycle,
    /// Host stack size of each node's coroutine, in bytes.
    pub stack_bytes: usize,
    /// Whether to keep the scheduler's decision log (for determinism tests).
    pub keep_log: bool,
    /// Whether to keep every link's words and handovers in memory for the
    /// [`RunOutcome`](crate::RunOutcome). Long runs turn this off and stream a trace.
    pub keep_link_events: bool,
    /// Whether to keep each node's firmware annotations in its core
    /// ([`NodeCore::annotations`](crate::node::NodeCore)) for the outcome. They go to the
    /// trace either way; a long run that streams its trace turns this off, so that
    /// nothing it keeps grows with the run (one annotation per block traced, and more).
    pub keep_annotations: bool,
}

/// One comm-port word time at the peak rate: 5 H1 cycles (20 MB/s at 25 MHz H1; facts
/// §2.4, DERIVED).
pub const WORD_TIME: Cycle = 5;

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            quantum: DEFAULT_QUANTUM,
            cycle_limit: 250_000_000_000, // 10 000 emulated seconds
            stack_bytes: 1 << 20,
            keep_log: false,
            keep_link_events: true,
            keep_annotations: true,
        }
    }
}

/// The default quantum, and the largest `ppds run` chooses: 100 000 H1 cycles (4 ms).
/// At 640×480 it keeps the per-frame time within 1 % of the reference (architecture
/// brief §2.3) on a fully connected network with whole-memory virtual memory: thesis-20
/// full frames (0.121 %), its coherence frames at speed 1 and 5 (0.54 %, 0.72 %), 160
/// moving spheres with coherence at 160×120 (0.34 %), balls-3 (0.004 %); 300 000 gives
/// 1.35 % on thesis-20's coherence frames. Smaller images need a smaller quantum (a frame's
/// few interrupt-driven exchanges each come up to a quantum late, whatever its size), so
/// `ppds run` takes a cycle per 8 pixels within [`EXCHANGE_QUANTUM`] … this
/// (`ppds_host::run::plan_quantum`). Firmware that waits on round trips through busy
/// nodes' interrupt routines (page requests, messages forwarded by intermediate nodes)
/// needs [`EXCHANGE_QUANTUM`]. The measurements are
/// in `docs/execution-model.md` ("The default quantum"); the fidelity chart (`ppds
/// bench`, `docs/results.md`) re-measures thesis-20's; the reference is [`WORD_TIME`]
/// ([`SimConfig::reference`]).
pub const DEFAULT_QUANTUM: Cycle = 100_000;

/// The quantum for firmware whose exchanges are answered by interrupt routines on nodes
/// that are computing: 500 H1 cycles (20 µs). A node that runs ahead takes an interrupt
/// up to a quantum late (`docs/execution-model.md`), and a worker that waits for a page,
/// or a message forwarded hop by hop, waits that long at every exchange. Measured
/// against the reference: balls-4 with pages at 64×48 is 0.37 % longer at 500, 1.27 %
/// at 2 000, 41.5 % at 100 000. On a 3×3 grid (root and 8 workers) at 160×120 no
/// quantum above 10 stays within 1 % (thesis-20 at 500: 1.24 % full, 4.99 % coherence;
/// 2 000: 1.66 %, 1.85 %): which worker gets which block moves with the quantum, and the
/// grid's short frames feel one block more or less.
pub const EXCHANGE_QUANTUM: Cycle = 500;

impl SimConfig {
    /// The reference fidelity setting: one comm-port word time.
    pub fn reference() -> SimConfig {
        SimConfig {
            quantum: WORD_TIME,
            ..SimConfig::default()
        }
    }
    /// A copy with another quantum.
    pub fn with_quantum(mut self, quantum: Cycle) -> SimConfig {
        self.quantum = quantum;
        self
    }
    /// A copy that keeps the decision log.
    pub fn with_log(mut self) -> SimConfig {
        self.keep_log = true;
        self
    }
    /// A copy that does not keep link events in memory.
    pub fn without_link_events(mut self) -> SimConfig {
        self.keep_link_events = false;
        self
    }
    /// A copy that does not keep the nodes' annotations in memory.
    pub fn without_annotations(mut self) -> SimConfig {
        self.keep_annotations = false;
        self
    }
    /// A copy with another runaway limit.
    pub fn with_cycle_limit(mut self, limit: Cycle) -> SimConfig {
        self.cycle_limit = limit;
        self
    }
}

/// What a node is doing, as the scheduler sees it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Status {
    /// Ready to run from its published time.
    Runnable,
    /// Its coroutine is executing.
    Running,
    /// Waiting for a wake-up.
    Waiting(Wait),
    /// The firmware returned.
    Finished,
    /// Stopped by an error.
    Stopped,
}

/// A node's wait: what wakes it and when it started.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Wait {
    /// When the wait began.
    pub since: Cycle,
    /// Wake at this time whatever else happens (a timer or DMA deadline), or NEVER.
    pub deadline: Cycle,
    /// Why, for deadlock reports (compact: the list of enabled interrupts is only built
    /// when a report needs it).
    pub reason: WaitCause,
    /// The earliest wake-up already queued for this wait (to avoid queueing duplicates).
    pub queued: Cycle,
    /// Comm ports whose input becoming non-empty wakes the node (bit n = port n).
    pub on_input: u8,
    /// Comm ports whose output gaining room wakes the node.
    pub on_output: u8,
    /// Comm ports on which any word completion wakes the node (ICFULL, OCEMPTY).
    pub on_change: u8,
    /// Distinguishes this wait from earlier ones, so stale wake events are ignored.
    pub token: u64,
}

/// Why a node waits, compactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum WaitCause {
    /// IDLE, with the node's IIE and IIF at the time.
    Idle { iie: u32, iif: u32 },
    /// An empty input FIFO.
    Input(u8),
    /// A full output FIFO.
    Output(u8),
}

impl WaitCause {
    /// The reason as reports show it.
    pub fn reason(self) -> WaitReason {
        match self {
            WaitCause::Idle { iie, iif } => WaitReason::Idle {
                enabled: crate::node::enabled_sources(c40::regs::Iie(iie), c40::regs::Iif(iif)),
                gie: true,
            },
            WaitCause::Input(port) => WaitReason::InputFifo { port },
            WaitCause::Output(port) => WaitReason::OutputFifo { port },
        }
    }
}

/// A node's scheduling slot.
#[derive(Clone, Debug)]
pub(crate) struct Slot {
    /// The node's clock as last published (exact while not running).
    pub time: Cycle,
    pub status: Status,
    /// The node's DMA coprocessor as the scheduler sees it while the CPU is not running.
    pub dma: DmaSlot,
}

/// A node's DMA coprocessor between CPU runs.
///
/// The coprocessor is a bus master of its own: while its CPU is suspended (ahead of the
/// rest of the machine by up to the quantum, or waiting), a running channel goes on at
/// its own times, served by [`Event::DmaStep`] events. So a transfer stalled on a FIFO
/// resumes at the cycle the FIFO changes, not when its CPU next syncs, and the quantum
/// does not slow a flow-controlled pipeline down (`docs/execution-model.md`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct DmaSlot {
    /// A channel is running (it may act on its ports before the CPU's clock).
    pub active: bool,
    /// Ports whose input FIFO a stalled channel waits on (bit n = port n).
    pub on_input: u8,
    /// Ports whose output FIFO a stalled channel waits for room in.
    pub on_output: u8,
    /// Time of the pending DmaStep, or NEVER.
    pub queued: Cycle,
    /// Identifies the current DmaStep (older ones are stale).
    pub token: u64,
    /// The coprocessor is busy with its current access until this cycle: a link change
    /// cannot make it act earlier, so no DmaStep is queued before it.
    pub free_at: Cycle,
}

/// Something that happens at a time, independently of any node's code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Event {
    /// Wake a waiting node if its wait still has this token.
    Wake { node: NodeId, token: u64 },
    /// Process a link through the previous cycle.
    LinkStep { link: usize },
    /// Run a device if its schedule still has this token.
    DeviceRun { device: usize, token: u64 },
    /// Run a node's DMA coprocessor up to this time while its CPU is suspended.
    DmaStep { node: NodeId, token: u64 },
}

/// The event queue, ordered by (time, insertion sequence): simultaneous events run in
/// the order they were scheduled, so every run is reproducible (NeXosim's
/// `PriorityQueue` rule).
///
/// It holds a handful of events (a link step per busy link, a wake-up, DMA step or
/// device run per participant: at most 14 on the PPDS, 68 on a 27-node grid, measured),
/// so a sorted vector serves it with fewer host instructions than a heap: the earliest
/// event is the last element, and a new one goes in front of every event at its time or
/// earlier (after them in the order), found by binary search; new events mostly fall
/// near the end, so the insertion moves few of them.
#[derive(Debug, Default)]
pub(crate) struct EventQueue {
    /// Latest first: the next event is the last.
    queue: Vec<(Cycle, Event)>,
}

impl EventQueue {
    #[inline]
    pub fn push(&mut self, time: Cycle, ev: Event) {
        let i = self.queue.partition_point(|&(t, _)| t > time);
        self.queue.insert(i, (time, ev));
    }
    #[inline]
    pub fn peek_time(&self) -> Cycle {
        self.queue.last().map_or(NEVER, |&(t, _)| t)
    }
    #[inline]
    pub fn peek(&self) -> Option<(Cycle, Event)> {
        self.queue.last().copied()
    }
    #[inline]
    pub fn pop(&mut self) -> Option<(Cycle, Event)> {
        self.queue.pop()
    }
}

/// One decision of the scheduler, for determinism tests and debugging.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LogEntry {
    /// A node was resumed at a time with a limit.
    Resume {
        /// The node.
        node: NodeId,
        /// Its clock.
        time: Cycle,
        /// How far it may run.
        limit: Cycle,
    },
    /// A node gave control back at a time.
    Suspend {
        /// The node.
        node: NodeId,
        /// Its clock.
        time: Cycle,
        /// Whether it is now waiting (rather than still runnable).
        waiting: bool,
    },
    /// A node took an interrupt.
    Interrupt {
        /// The node.
        node: NodeId,
        /// Its clock.
        time: Cycle,
        /// The vector offset.
        vector: u32,
    },
    /// A waiting node was woken.
    Wake {
        /// The node.
        node: NodeId,
        /// The wake time.
        time: Cycle,
    },
}

/// Everything nodes share. Owned by the scheduler; a running node borrows it only inside
/// a machine call and never across a suspension.
pub(crate) struct World {
    pub cfg: SimConfig,
    pub slots: Vec<Slot>,
    pub events: EventQueue,
    pub global: Option<GlobalSram>,
    pub log: Vec<LogEntry>,
    /// Cores handed back by nodes that finished or were shut down, with their final time.
    pub finals: Vec<Option<(crate::node::NodeCore, Cycle)>>,
    /// The comm-port links.
    pub links: Vec<crate::interconnect::LinkSlot>,
    /// For each node and port, its link and end.
    pub ports: Vec<[Option<(usize, crate::commport::End)>; 6]>,
    /// Timing of links created for unconnected ports.
    pub link_timing: crate::commport::LinkTiming,
    /// Where trace events go, if anywhere.
    pub trace: Option<Box<dyn crate::trace::TraceSink>>,
    /// Whether the trace takes the per-access events (`TraceSink::wants_accesses`).
    pub trace_accesses: bool,
    /// The trace header, until the run starts.
    pub trace_header: Option<crate::trace::TraceHeader>,
    /// Devices on comm ports.
    pub devices: Vec<crate::device::DeviceSlot>,
    /// While a node runs: it, and the earliest clock of the other runnable nodes.
    pub running_others: Option<(NodeId, Cycle)>,
    pub(crate) next_token: u64,
}

impl World {
    pub fn new(cfg: SimConfig) -> World {
        World {
            cfg,
            slots: Vec::new(),
            events: EventQueue::default(),
            global: None,
            log: Vec::new(),
            finals: Vec::new(),
            links: Vec::new(),
            ports: Vec::new(),
            link_timing: crate::commport::LinkTiming::default(),
            trace: None,
            trace_accesses: false,
            trace_header: None,
            devices: Vec::new(),
            running_others: None,
            next_token: 0,
        }
    }

    pub fn final_cores_push(&mut self, node: NodeId, core: crate::node::NodeCore, time: Cycle) {
        if self.finals.len() <= node {
            self.finals.resize_with(node + 1, || None);
        }
        self.finals[node] = Some((core, time));
    }

    /// Sends an event to the trace, if there is one.
    #[inline]
    pub fn trace(&mut self, e: crate::trace::TraceEvent) {
        if let Some(t) = self.trace.as_mut() {
            t.event(&e);
        }
    }

    /// Sends a per-access event ([`TraceEvent::LinkAction`](crate::trace::TraceEvent),
    /// `DmaBusy`) to the trace, if it takes them; `e` is built only then.
    #[inline]
    pub fn trace_access(&mut self, e: impl FnOnce() -> crate::trace::TraceEvent) {
        if self.trace_accesses {
            if let Some(t) = self.trace.as_mut() {
                t.event(&e());
            }
        }
    }

    pub fn token(&mut self) -> u64 {
        self.next_token += 1;
        self.next_token
    }

    pub fn log(&mut self, e: LogEntry) {
        if self.cfg.keep_log {
            self.log.push(e);
        }
    }

    /// The last clock value at which node `n` may still act before it would overtake the
    /// rest of the machine, not counting the quantum.
    ///
    /// Everything is ordered by (time, kind, node): at equal times pending events come
    /// before nodes, and nodes go in index order. So `n` may act at `t` while `t` is
    /// before every pending event, and before every other runnable node `j` — or at the
    /// same time as `j` when `n < j`. With a quantum of 0 this gives the exact order.
    /// The caller guarantees `n` is the next node in that order (so nothing underflows).
    pub fn horizon_for(&self, n: NodeId) -> Cycle {
        let mut h = self.events.peek_time().saturating_sub(1);
        for (j, s) in self.slots.iter().enumerate() {
            if j != n && matches!(s.status, Status::Runnable) {
                let t = if j < n {
                    s.time.saturating_sub(1)
                } else {
                    s.time
                };
                h = h.min(t);
            }
        }
        h
    }

    /// The runnable node with the earliest clock (ties: lowest index).
    #[inline]
    pub fn next_runnable(&self) -> Option<(NodeId, Cycle)> {
        let mut best: Option<(NodeId, Cycle)> = None;
        for (i, s) in self.slots.iter().enumerate() {
            if matches!(s.status, Status::Runnable) && best.is_none_or(|(_, t)| s.time < t) {
                best = Some((i, s.time));
            }
        }
        best
    }

    /// Puts a node to wait; schedules its deadline.
    pub fn begin_wait(&mut self, node: NodeId, time: Cycle, mut wait: Wait) -> u64 {
        let token = self.token();
        wait.token = token;
        wait.queued = NEVER;
        if wait.deadline != NEVER {
            wait.queued = wait.deadline.max(time);
            self.events.push(wait.queued, Event::Wake { node, token });
        }
        self.slots[node].time = time;
        self.slots[node].status = Status::Waiting(wait);
        token
    }

    /// Wakes a waiting node at `time` if its wait still carries `token`.
    #[inline]
    pub fn wake(&mut self, node: NodeId, token: u64, time: Cycle) {
        let slot = &mut self.slots[node];
        if let Status::Waiting(w) = &slot.status {
            if w.token == token {
                slot.time = slot.time.max(time);
                slot.status = Status::Runnable;
                let t = slot.time;
                self.log(LogEntry::Wake { node, time: t });
            }
        }
    }
}

impl Default for DmaSlot {
    fn default() -> Self {
        DmaSlot {
            active: false,
            on_input: 0,
            on_output: 0,
            queued: NEVER,
            token: 0,
            free_at: 0,
        }
    }
}

impl World {
    /// Publishes node `node`'s DMA state: whether it runs, the ports its stalled
    /// channels wait on, and its next action if known (`next`, NEVER if it waits for a
    /// FIFO change), as a DmaStep event.
    pub fn publish_dma(
        &mut self,
        node: NodeId,
        active: bool,
        ports: (u8, u8),
        next: Cycle,
        free_at: Cycle,
    ) {
        let slot = &mut self.slots[node].dma;
        slot.active = active;
        slot.free_at = free_at;
        (slot.on_input, slot.on_output) = if active { ports } else { (0, 0) };
        // What the coprocessor publishes is exact for what the links know now: it
        // replaces any step queued before (by a link change during its own accesses,
        // when its next cycle was not yet known), which would find nothing to do.
        slot.queued = NEVER;
        if !active {
            return;
        }
        self.schedule_dma(node, next);
    }

    /// Queues a DmaStep for `node` at `at` (no earlier than the coprocessor is free)
    /// unless one at or before that is pending.
    #[inline]
    pub fn schedule_dma(&mut self, node: NodeId, at: Cycle) {
        if at == NEVER {
            return;
        }
        let at = at.max(self.slots[node].dma.free_at);
        let queued = self.slots[node].dma.queued;
        if queued != NEVER && queued <= at {
            return;
        }
        self.next_token += 1;
        let token = self.next_token;
        let slot = &mut self.slots[node].dma;
        slot.queued = at;
        slot.token = token;
        self.events.push(at, Event::DmaStep { node, token });
    }

    /// If the scheduler's next move would be to serve `node`'s current DmaStep, takes it
    /// (as [`take_dma_step`](Self::take_dma_step) does) and returns its time.
    ///
    /// The run loop processes the earliest event unless a runnable node's clock is
    /// earlier (`Network::run_loop`); a DmaStep it takes resumes the node's coroutine
    /// only to run the coprocessor. A coprocessor that has just been served and finds its
    /// own next step at the head of the queue can therefore go on at once, without the
    /// round trip through the scheduler: the same step at the same time, in the same
    /// order with everything else.
    #[inline]
    pub fn take_next_dma_step_of(&mut self, node: NodeId) -> Option<Cycle> {
        let Some((time, Event::DmaStep { node: n, token })) = self.events.peek() else {
            return None;
        };
        if n != node || self.next_runnable().is_some_and(|(_, t)| t < time) {
            return None;
        }
        // The run loop would pop this event next and serve it if `take_dma_step` says so
        // (a stale one it drops the same way).
        self.events.pop();
        self.take_dma_step(node, token).then_some(time)
    }

    /// A DmaStep event is current (its token matches): mark it taken.
    #[inline]
    pub fn take_dma_step(&mut self, node: NodeId, token: u64) -> bool {
        let slot = &mut self.slots[node].dma;
        if slot.token != token || slot.queued == NEVER {
            return false;
        }
        slot.queued = NEVER;
        matches!(
            self.slots[node].status,
            Status::Runnable | Status::Waiting(_)
        )
    }
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("slots", &self.slots)
            .field("links", &self.links.len())
            .field("traced", &self.trace.is_some())
            .finish_non_exhaustive()
    }
}
