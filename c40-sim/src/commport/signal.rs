//! The signal-level reference model of a link: the byte handshake stepped tick by tick.
//!
//! A tick is a quarter of an H1 cycle (10 ns on a 'C40-50). Every tick the model
//! evaluates the two ends' port arbitration units and byte machines and records each
//! change of the link's lines as an [`Edge`]:
//!
//! ```text
//!            byte 0 ─────────────── byte 1 ────────────── … byte 3 ──────────── done
//! CSTRB  ‾‾‾‾\__________/‾‾‾‾‾‾‾‾‾‾‾\__________/‾‾‾‾‾ …      (active = low on the pin;
//! CRDY   ‾‾‾‾‾‾‾‾‾\__________/‾‾‾‾‾‾‾‾\_________/‾‾‾‾ …       the model records
//! data   ====< byte 0 >=========< byte 1 >=========  …        "asserted" as 1)
//!             s   p+2 p+3 p+4  p+W…
//! ```
//!
//! Tick offsets within a byte of `W` ticks (the link's word time in cycles equals its
//! byte time in ticks): CSTRB asserted with the data at 0, CRDY asserted at +2, CSTRB
//! released at +3, CRDY released at +4, next byte at +W. Byte 0 may be strobed early and
//! wait: the receiver asserts CRDY 2 ticks after the first tick at which it has room and
//! its input is not halted. The owner samples CREQ at the last byte's CRDY. A grant
//! asserts CACK at the grant tick, the requester releases CREQ one tick later, the owner
//! releases CACK the tick after, and the token moves at the first tick of cycle
//! `grant cycle + H`.
//!
//! The rules are those of [`super`]'s module docs; the word-level model computes the
//! same times in closed form, and the equivalence tests hold them to identical results.

use super::{Action, End, HandoverEvent, LinkEvent, LinkTiming, PortView, WordEvent, FIFO_WORDS};
use crate::time::Cycle;
use std::collections::VecDeque;

/// Ticks per H1 cycle.
pub const TICKS_PER_CYCLE: u64 = 4;

/// A line of the link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Line {
    /// Token request, driven by the end without the token.
    Creq,
    /// Token acknowledge, driven by the owner.
    Cack,
    /// Data strobe, driven by the sender.
    Cstrb,
    /// Data ready, driven by the receiver.
    Crdy,
    /// The eight data lines CxD(7–0), driven by the sender.
    Data,
}

/// A change of a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Edge {
    /// When, in ticks.
    pub tick: u64,
    /// Which line.
    pub line: Line,
    /// The end driving it.
    pub driver: End,
    /// The new value: 1/0 for the control lines ("asserted"), the byte for the data.
    pub value: u8,
}

#[derive(Clone, Debug, Default)]
struct EndState {
    out: VecDeque<u32>,
    inp: VecDeque<(u32, Cycle)>,
    ich: bool,
    och: bool,
    pending: VecDeque<(Cycle, Action)>,
    absent: bool,
}

/// The byte machine of the word on the bus.
#[derive(Clone, Copy, Debug)]
struct Transfer {
    from: End,
    value: u32,
    byte: u8,
    /// Start cycle (byte 0 strobed).
    start: Cycle,
    /// Cycle byte 0 was acknowledged, once known.
    proceed: Option<Cycle>,
    /// Tick CSTRB of the current byte rises (byte 0: already up, waiting).
    strobe_at: u64,
    /// Tick CRDY of the current byte rises, once the receiver decided.
    ready_at: Option<u64>,
    /// Tick of the last byte's CRDY, when the owner samples CREQ.
    sample_at: Option<u64>,
    /// Whether CREQ was captured at the last byte's CRDY.
    captured: bool,
    /// Tick the word completes, once known.
    done_at: Option<u64>,
}

#[derive(Clone, Copy, Debug)]
struct Grant {
    to: End,
    token_tick: u64,
}

/// A link modelled at signal level.
#[derive(Clone, Debug)]
pub struct SignalLink {
    timing: LinkTiming,
    ends: [EndState; 2],
    owner: End,
    transfer: Option<Transfer>,
    grant: Option<Grant>,
    /// Tick CREQ rose, while it is asserted.
    creq_rise: Option<u64>,
    /// The next tick to evaluate.
    tick: u64,
    events: Vec<LinkEvent>,
    edges: Vec<Edge>,
    record_edges: bool,
    /// Pending edges scheduled for later ticks: (tick, line, driver, value).
    scheduled: Vec<(u64, Line, End, u8)>,
}

impl SignalLink {
    /// A link at reset. `record_edges` keeps every line change (for waveforms).
    pub fn new(timing: LinkTiming, record_edges: bool) -> SignalLink {
        SignalLink {
            timing,
            ends: [EndState::default(), EndState::default()],
            owner: End::A,
            transfer: None,
            grant: None,
            creq_rise: None,
            tick: 0,
            events: Vec::new(),
            edges: Vec::new(),
            record_edges,
            scheduled: Vec::new(),
        }
    }

    /// Marks an end as having nothing attached.
    pub fn set_absent(&mut self, end: End) {
        self.ends[end.index()].absent = true;
    }

    /// The first cycle not yet processed.
    pub fn frontier(&self) -> Cycle {
        self.tick / TICKS_PER_CYCLE
    }

    /// Submits an action at cycle `t` (≥ the frontier).
    pub fn submit(&mut self, end: End, t: Cycle, action: Action) {
        let t = t.max(self.frontier());
        self.ends[end.index()].pending.push_back((t, action));
    }

    /// The events so far.
    pub fn events(&self) -> &[LinkEvent] {
        &self.events
    }

    /// The line changes so far (empty unless recording).
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// What `end` sees at the frontier (its pending actions included).
    pub fn view(&self, end: End) -> PortView {
        let s = &self.ends[end.index()];
        let mut input = s.inp.len();
        let mut output = s.out.len();
        let (mut ich, mut och) = (s.ich, s.och);
        for &(_, a) in &s.pending {
            match a {
                Action::Write(_) => output += 1,
                Action::Read => input = input.saturating_sub(1),
                Action::Halt { input, output } => {
                    ich = input;
                    och = output;
                }
            }
        }
        PortView {
            input,
            output,
            token: self.owner == end,
            input_halted: ich,
            output_halted: och,
        }
    }

    /// The word `end` would read next.
    pub fn next_input(&self, end: End) -> Option<u32> {
        let s = &self.ends[end.index()];
        let reads = s
            .pending
            .iter()
            .filter(|(_, a)| matches!(a, Action::Read))
            .count();
        s.inp.get(reads).map(|&(v, _)| v)
    }

    fn edge(&mut self, tick: u64, line: Line, driver: End, value: u8) {
        if self.record_edges {
            self.edges.push(Edge {
                tick,
                line,
                driver,
                value,
            });
        }
    }

    fn schedule(&mut self, tick: u64, line: Line, driver: End, value: u8) {
        self.scheduled.push((tick, line, driver, value));
    }

    fn sendable(&self, e: End) -> bool {
        let s = &self.ends[e.index()];
        !s.absent && !s.och && !s.out.is_empty()
    }

    /// Steps every tick of the cycles up to and including `t`.
    pub fn process_through(&mut self, t: Cycle) {
        let end = (t + 1) * TICKS_PER_CYCLE;
        while self.tick < end {
            let k = self.tick;
            self.step(k);
            self.tick += 1;
        }
    }

    fn step(&mut self, k: u64) {
        let w = self.timing.word_cycles;
        // CREQ as it stood during the previous tick: what a sample taken at this tick sees
        // (a registered input, so a change at this very tick is not seen yet).
        let creq_before = self.creq_rise.is_some_and(|r| r < k);
        // Scheduled line changes due now.
        if !self.scheduled.is_empty() {
            let mut due = Vec::new();
            self.scheduled.retain(|&(at, line, drv, v)| {
                if at == k {
                    due.push((line, drv, v));
                    false
                } else {
                    true
                }
            });
            for (line, drv, v) in due {
                self.edge(k, line, drv, v);
            }
        }
        // 1. End actions at the first tick of their cycle.
        if k.is_multiple_of(TICKS_PER_CYCLE) {
            let c = k / TICKS_PER_CYCLE;
            for e in [End::A, End::B] {
                while let Some(&(at, a)) = self.ends[e.index()].pending.front() {
                    if at > c {
                        break;
                    }
                    self.ends[e.index()].pending.pop_front();
                    let s = &mut self.ends[e.index()];
                    match a {
                        Action::Write(v) => s.out.push_back(v),
                        Action::Read => {
                            s.inp.pop_front();
                        }
                        Action::Halt { input, output } => {
                            s.ich = input;
                            s.och = output;
                        }
                    }
                }
            }
        }
        // 2. Completion of the word on the bus.
        let mut boundary_captured = false;
        if let Some(tr) = self.transfer {
            if tr.done_at == Some(k) {
                let c = k / TICKS_PER_CYCLE;
                let value = self.ends[tr.from.index()].out.pop_front().unwrap_or(0);
                self.ends[tr.from.other().index()].inp.push_back((value, c));
                self.events.push(LinkEvent::Word(WordEvent {
                    from: tr.from,
                    value,
                    start: tr.start,
                    proceed: tr.proceed.unwrap_or(tr.start),
                    complete: c,
                }));
                boundary_captured = tr.captured;
                self.transfer = None;
            }
        }
        // 3. End of a handover.
        if let Some(g) = self.grant {
            if g.token_tick == k {
                self.owner = g.to;
                self.grant = None;
            }
        }
        // 4. The requester's CREQ follows whether it has a word it may send.
        if self.grant.is_none() {
            let req = self.owner.other();
            let want = self.sendable(req);
            match (want, self.creq_rise) {
                (true, None) => {
                    self.creq_rise = Some(k);
                    self.edge(k, Line::Creq, req, 1);
                }
                (false, Some(_)) => {
                    self.creq_rise = None;
                    self.edge(k, Line::Creq, req, 0);
                }
                _ => {}
            }
        }
        // 5. The owner's arbitration unit, when the bus is free.
        if self.transfer.is_none() && self.grant.is_none() {
            let owner = self.owner;
            let owner_present = !self.ends[owner.index()].absent;
            let creq_seen = self.creq_rise.is_some_and(|r| r < k);
            let creq_now = self.creq_rise.is_some();
            if owner_present && creq_now && boundary_captured {
                self.begin_grant(k);
            } else if self.sendable(owner) {
                let value = self.ends[owner.index()].out.front().copied().unwrap_or(0);
                let c = k / TICKS_PER_CYCLE;
                self.transfer = Some(Transfer {
                    from: owner,
                    value,
                    byte: 0,
                    start: c,
                    proceed: None,
                    strobe_at: k,
                    ready_at: None,
                    sample_at: None,
                    captured: false,
                    done_at: None,
                });
                self.edge(k, Line::Data, owner, value as u8);
                self.edge(k, Line::Cstrb, owner, 1);
            } else if owner_present && creq_seen {
                self.begin_grant(k);
            }
        }
        // 6. The byte machine of the word on the bus.
        if let Some(mut tr) = self.transfer {
            let recv = tr.from.other();
            if tr.sample_at == Some(k) {
                // The owner samples CREQ at the last byte's CRDY: a request asserted
                // before this tick is captured (facts §2.3).
                tr.captured = creq_before;
            }
            if tr.ready_at.is_none() && k >= tr.strobe_at {
                let rs = &self.ends[recv.index()];
                let ok = tr.byte > 0 || (!rs.absent && !rs.ich && rs.inp.len() < FIFO_WORDS);
                if ok {
                    let ready = k + 2;
                    tr.ready_at = Some(ready);
                    if tr.byte == 0 {
                        tr.proceed = Some(k / TICKS_PER_CYCLE);
                    }
                    self.schedule(ready, Line::Crdy, recv, 1);
                    self.schedule(ready + 1, Line::Cstrb, tr.from, 0);
                    self.schedule(ready + 2, Line::Crdy, recv, 0);
                    let base = ready - 2;
                    if tr.byte == 3 {
                        tr.sample_at = Some(ready);
                        tr.done_at = Some(base + w);
                    } else {
                        let next = base + w;
                        let b = ((tr.value >> (8 * (tr.byte as u32 + 1))) & 0xFF) as u8;
                        self.schedule(next, Line::Data, tr.from, b);
                        self.schedule(next, Line::Cstrb, tr.from, 1);
                        tr.byte += 1;
                        tr.strobe_at = next;
                        tr.ready_at = None;
                    }
                }
            }
            self.transfer = Some(tr);
        }
    }

    fn begin_grant(&mut self, k: u64) {
        let to = self.owner.other();
        let requested_tick = self.creq_rise.unwrap_or(k);
        let requested = requested_tick / TICKS_PER_CYCLE;
        let granted = k / TICKS_PER_CYCLE;
        let token_tick = (granted + self.timing.handover_cycles) * TICKS_PER_CYCLE;
        self.edge(k, Line::Cack, self.owner, 1);
        self.schedule(k + 1, Line::Creq, to, 0);
        self.schedule(k + 2, Line::Cack, self.owner, 0);
        self.events.push(LinkEvent::Handover(HandoverEvent {
            to,
            requested,
            granted,
            complete: granted + self.timing.handover_cycles,
        }));
        self.grant = Some(Grant { to, token_tick });
        self.creq_rise = None;
    }
}

/// One end of a link at a quiet cycle, for [`SignalLink::resume`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct QuietEnd {
    /// The output FIFO, oldest word first.
    pub output: Vec<u32>,
    /// The input FIFO, oldest word first.
    pub input: Vec<u32>,
    /// ICH.
    pub input_halted: bool,
    /// OCH.
    pub output_halted: bool,
    /// Nothing is attached ([`SignalLink::set_absent`]).
    pub absent: bool,
}

impl SignalLink {
    /// A link resumed at the first tick of cycle `at` from a *quiet* state: no word on the
    /// bus, no handover under way, `owner` holding the token, the FIFOs and halt bits as
    /// `ends` give them (actions before `at` applied, none at or after it), and CREQ
    /// asserted since cycle `creq_since` if it is (only possible while the owner is absent:
    /// a present owner grants a request as soon as its bus is free). From there it steps
    /// exactly as a link run from reset would, so a waveform window late in a long run
    /// need not replay the run's start. Words already in an input FIFO are dated `at`.
    pub fn resume(
        timing: LinkTiming,
        record_edges: bool,
        at: Cycle,
        owner: End,
        ends: [QuietEnd; 2],
        creq_since: Option<Cycle>,
    ) -> SignalLink {
        let mut link = SignalLink::new(timing, record_edges);
        for (s, q) in link.ends.iter_mut().zip(ends) {
            s.out = q.output.into_iter().collect();
            s.inp = q.input.into_iter().map(|v| (v, at)).collect();
            s.ich = q.input_halted;
            s.och = q.output_halted;
            s.absent = q.absent;
        }
        link.owner = owner;
        link.creq_rise = creq_since.map(|c| c.min(at.saturating_sub(1)) * TICKS_PER_CYCLE);
        link.tick = at * TICKS_PER_CYCLE;
        link
    }

    /// The end holding the token at the frontier (during a handover: the granting end).
    pub fn owner(&self) -> End {
        self.owner
    }

    /// Takes the line changes recorded so far; recording goes on (so a long replay can
    /// keep only the edges it needs).
    pub fn take_edges(&mut self) -> Vec<Edge> {
        std::mem::take(&mut self.edges)
    }

    /// Takes the events so far.
    pub fn take_events(&mut self) -> Vec<LinkEvent> {
        std::mem::take(&mut self.events)
    }
}
