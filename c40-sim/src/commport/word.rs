//! The word-level link model: the emulator's default.
//!
//! It keeps each end's FIFOs and pending actions, and processes the link lazily, one
//! *interesting* cycle at a time: a cycle with an end action, a word completion, the
//! owner's CREQ sample, or the end of a handover. Between those nothing can change, so
//! nothing is computed. The rules are those of the module docs of [`super`]; the
//! signal-level model in [`super::signal`] implements the same rules edge by edge, and the
//! equivalence tests hold the two to identical word and handover times.
//!
//! # Lazy processing and views
//! The link has a *frontier*: every cycle before it has been processed. An end that acts
//! at cycle `t ≥ frontier` submits its action; it is applied when the link processes
//! `t`, which it may do only once neither end can still submit an action at `t` or
//! earlier (the scheduler guarantees that). In between, an end asks for its [`PortView`]
//! at its own cycle: the processed state, its own pending actions, and the word in flight
//! if it completes before that cycle. A word's completion is fixed `W` cycles before it
//! happens, so an end up to one word time ahead of its peer sees exactly what it would
//! see with no run-ahead at all — the reason one word time is the reference quantum.

use super::{Action, End, HandoverEvent, LinkEvent, LinkTiming, PortView, WordEvent, FIFO_WORDS};
use crate::time::{Cycle, NEVER};
use std::collections::VecDeque;

#[derive(Clone, Debug, Default)]
struct EndState {
    out: VecDeque<u32>,
    /// Words with the cycle they completed.
    inp: VecDeque<(u32, Cycle)>,
    ich: bool,
    och: bool,
    pending: VecDeque<(Cycle, Action)>,
    pending_writes: usize,
    pending_reads: usize,
    /// Halt actions among `pending` (a view applies the last one).
    pending_halts: usize,
    /// Nothing is attached: the end never acts, never grants, never acknowledges.
    absent: bool,
    /// Completion cycle of the last word that left the output FIFO.
    last_departure: Cycle,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bus {
    Idle,
    Busy {
        from: End,
        start: Cycle,
        proceed: Option<Cycle>,
        sampled: bool,
        captured: bool,
    },
    Handover {
        to: End,
        requested: Cycle,
        granted: Cycle,
        until: Cycle,
    },
}

/// A link modelled at word granularity.
#[derive(Clone, Debug)]
pub struct WordLink {
    timing: LinkTiming,
    ends: [EndState; 2],
    owner: End,
    bus: Bus,
    /// When the non-owner raised CREQ.
    creq: Option<Cycle>,
    frontier: Cycle,
    events: Vec<LinkEvent>,
    late: u64,
    /// Cycle of the last word completion.
    last_change: Option<Cycle>,
    /// Counts the link's processed cycles and submitted actions. Only these change what
    /// the link projects (its views, ready times, next activity, events); the frontier
    /// also moves over cycles with nothing to do, which changes none of that. So an
    /// unchanged revision tells the scheduler that its wake-ups and steps for this link
    /// are still up to date (a processed cycle may change nothing, which costs only a
    /// repeated pass).
    revision: u64,
}

impl WordLink {
    /// A link at reset: FIFOs empty, `A` owns the token.
    pub fn new(timing: LinkTiming) -> WordLink {
        WordLink {
            timing,
            ends: [EndState::default(), EndState::default()],
            owner: End::A,
            bus: Bus::Idle,
            creq: None,
            frontier: 0,
            events: Vec::new(),
            late: 0,
            last_change: None,
            revision: 0,
        }
    }

    /// Marks an end as having nothing attached (an unconnected port's far side).
    pub fn set_absent(&mut self, end: End) {
        self.ends[end.index()].absent = true;
    }

    /// The timing parameters.
    pub fn timing(&self) -> LinkTiming {
        self.timing
    }

    /// The first cycle not yet processed.
    pub fn frontier(&self) -> Cycle {
        self.frontier
    }

    /// Actions that arrived for a cycle already processed (only possible when nodes run
    /// ahead of each other by more than a word time) and were applied at the frontier.
    pub fn late_actions(&self) -> u64 {
        self.late
    }

    /// The earliest cycle at which `end` can submit its next action without breaking the
    /// link's order: the frontier, or its last pending action's cycle if later.
    #[inline]
    pub fn earliest_action(&self, end: End) -> Cycle {
        let s = &self.ends[end.index()];
        s.pending
            .back()
            .map_or(self.frontier, |&(t, _)| t.max(self.frontier))
    }

    /// Submits an end's action at cycle `t`. Actions of one end must come in
    /// non-decreasing cycle order.
    #[inline]
    pub fn submit(&mut self, end: End, t: Cycle, action: Action) {
        let t = if t < self.frontier {
            self.late += 1;
            self.frontier
        } else {
            t
        };
        self.revision += 1;
        let s = &mut self.ends[end.index()];
        match action {
            Action::Write(_) => s.pending_writes += 1,
            Action::Read => s.pending_reads += 1,
            Action::Halt { .. } => s.pending_halts += 1,
        }
        s.pending.push_back((t, action));
    }

    /// Takes the events produced so far.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, LinkEvent> {
        self.events.drain(..)
    }

    /// The events produced so far, without taking them.
    #[inline]
    pub fn events(&self) -> &[LinkEvent] {
        &self.events
    }

    #[inline]
    fn sendable(&self, e: End) -> bool {
        let s = &self.ends[e.index()];
        !s.absent && !s.och && !s.out.is_empty()
    }

    #[inline]
    fn receiver_accepts(&self, r: End) -> bool {
        let s = &self.ends[r.index()];
        !s.absent && !s.ich && s.inp.len() < FIFO_WORDS
    }

    /// The next cycle ≥ the frontier at which the link's state can change.
    #[inline]
    pub fn next_activity(&self) -> Cycle {
        let mut n = NEVER;
        for s in &self.ends {
            if let Some(&(t, _)) = s.pending.front() {
                n = n.min(t);
            }
        }
        match self.bus {
            Bus::Busy {
                proceed: Some(p),
                sampled,
                ..
            } => {
                n = n.min(p + self.timing.word_cycles);
                if !sampled {
                    n = n.min(p + self.timing.creq_sample_offset());
                }
            }
            Bus::Handover { until, .. } => n = n.min(until),
            Bus::Busy { proceed: None, .. } | Bus::Idle => {}
        }
        n.max(self.frontier)
    }

    /// Processes every cycle up to and including `t`.
    #[inline]
    pub fn process_through(&mut self, t: Cycle) {
        if t == NEVER {
            // Process everything that is determined.
            loop {
                let n = self.next_activity();
                if n == NEVER {
                    return;
                }
                self.step(n);
                self.frontier = n + 1;
            }
        }
        while self.frontier <= t {
            let n = self.next_activity();
            if n > t {
                self.frontier = t + 1;
                return;
            }
            self.step(n);
            self.frontier = n + 1;
        }
    }

    /// Processes cycle `n`, which is the link's [`next_activity`](Self::next_activity):
    /// what `process_through(n)` does, without looking for that cycle again.
    #[inline]
    pub fn process_next(&mut self, n: Cycle) {
        debug_assert_eq!(n, self.next_activity());
        self.step(n);
        self.frontier = n + 1;
    }

    fn apply(&mut self, e: End, a: Action) {
        let s = &mut self.ends[e.index()];
        match a {
            Action::Write(w) => {
                s.pending_writes -= 1;
                s.out.push_back(w);
            }
            Action::Read => {
                s.pending_reads -= 1;
                s.inp.pop_front();
            }
            Action::Halt { input, output } => {
                s.pending_halts -= 1;
                s.ich = input;
                s.och = output;
            }
        }
    }

    /// One cycle: actions, completion, handover end, CREQ, the owner's decision, the
    /// receiver's acknowledgement — in that order (the order of the module docs).
    fn step(&mut self, t: Cycle) {
        self.revision += 1;
        for e in [End::A, End::B] {
            while let Some(&(at, a)) = self.ends[e.index()].pending.front() {
                if at > t {
                    break;
                }
                self.ends[e.index()].pending.pop_front();
                self.apply(e, a);
            }
        }
        let w = self.timing.word_cycles;
        let mut captured_at_boundary = false;
        if let Bus::Busy {
            from,
            start,
            proceed: Some(p),
            captured,
            ..
        } = self.bus
        {
            if p + w == t {
                let value = self.ends[from.index()].out.pop_front().unwrap_or(0);
                self.ends[from.index()].last_departure = t;
                self.ends[from.other().index()].inp.push_back((value, t));
                // Both FIFO levels change here: a node waiting in IDLE for a level that
                // has no word of its own (ICFULL, OCEMPTY) is woken by it.
                self.last_change = Some(t);
                self.events.push(LinkEvent::Word(WordEvent {
                    from,
                    value,
                    start,
                    proceed: p,
                    complete: t,
                }));
                captured_at_boundary = captured;
                self.bus = Bus::Idle;
            }
        }
        if let Bus::Handover { to, until, .. } = self.bus {
            if until == t {
                self.owner = to;
                self.bus = Bus::Idle;
            }
        }
        if !matches!(self.bus, Bus::Handover { .. }) {
            if self.sendable(self.owner.other()) {
                if self.creq.is_none() {
                    self.creq = Some(t);
                }
            } else {
                self.creq = None;
            }
        }
        let creq_up = self.creq.is_some();
        let offset = self.timing.creq_sample_offset();
        if let Bus::Busy {
            proceed: Some(p),
            ref mut sampled,
            ref mut captured,
            ..
        } = self.bus
        {
            if !*sampled && t == p + offset {
                *captured = creq_up;
                *sampled = true;
            }
        }
        if self.bus == Bus::Idle {
            let owner_present = !self.ends[self.owner.index()].absent;
            let release = owner_present
                && self.creq.is_some()
                && (captured_at_boundary || !self.sendable(self.owner));
            if let (true, Some(requested)) = (release, self.creq) {
                let to = self.owner.other();
                let until = t + self.timing.handover_cycles;
                self.events.push(LinkEvent::Handover(HandoverEvent {
                    to,
                    requested,
                    granted: t,
                    complete: until,
                }));
                self.bus = Bus::Handover {
                    to,
                    requested,
                    granted: t,
                    until,
                };
                self.creq = None;
            } else if self.sendable(self.owner) {
                self.bus = Bus::Busy {
                    from: self.owner,
                    start: t,
                    proceed: None,
                    sampled: false,
                    captured: false,
                };
            }
        }
        if let Bus::Busy {
            from,
            proceed: None,
            ..
        } = self.bus
        {
            if self.receiver_accepts(from.other()) {
                if let Bus::Busy {
                    ref mut proceed, ..
                } = self.bus
                {
                    *proceed = Some(t);
                }
            }
        }
    }

    /// The word in flight and the cycle it completes, if its completion is determined.
    #[inline]
    fn in_flight(&self) -> Option<(End, Cycle)> {
        match self.bus {
            Bus::Busy {
                from,
                proceed: Some(p),
                ..
            } => Some((from, p + self.timing.word_cycles)),
            _ => None,
        }
    }

    /// What `end` sees of its port at cycle `t` (≥ the frontier), after its own actions
    /// submitted so far.
    #[inline]
    pub fn view(&self, end: End, t: Cycle) -> PortView {
        let s = &self.ends[end.index()];
        let mut input = s.inp.len() as isize - s.pending_reads as isize;
        let mut output = (s.out.len() + s.pending_writes) as isize;
        if let Some((from, c)) = self.in_flight() {
            if c < t {
                if from == end {
                    output -= 1;
                } else {
                    input += 1;
                }
            }
        }
        let token = match self.bus {
            Bus::Handover { to, until, .. } if until < t => to == end,
            _ => self.owner == end,
        };
        let (mut ich, mut och) = (s.ich, s.och);
        if s.pending_halts > 0 {
            for &(_, a) in &s.pending {
                if let Action::Halt { input, output } = a {
                    ich = input;
                    och = output;
                }
            }
        }
        PortView {
            input: input.max(0) as usize,
            output: output.max(0) as usize,
            token,
            input_halted: ich,
            output_halted: och,
        }
    }

    /// The word `end` would read next at cycle `t`, if there is one.
    #[inline]
    pub fn next_input(&self, end: End, t: Cycle) -> Option<u32> {
        let s = &self.ends[end.index()];
        if let Some(&(v, _)) = s.inp.get(s.pending_reads) {
            return Some(v);
        }
        let extra = s.pending_reads - s.inp.len().min(s.pending_reads);
        match self.in_flight() {
            Some((from, c)) if from != end && c < t && extra == 0 => {
                self.ends[from.index()].out.front().copied()
            }
            _ => None,
        }
    }

    /// The first cycle at which `end`'s view will show a word to read, if it is known.
    #[inline]
    pub fn input_ready_at(&self, end: End) -> Option<Cycle> {
        let s = &self.ends[end.index()];
        if let Some(&(_, c)) = s.inp.get(s.pending_reads) {
            return Some(c + 1);
        }
        match self.in_flight() {
            Some((from, c)) if from != end && s.inp.len() <= s.pending_reads => Some(c + 1),
            _ => None,
        }
    }

    /// The first cycle at which `end`'s view will show room in its output FIFO, if known.
    #[inline]
    pub fn output_room_at(&self, end: End) -> Option<Cycle> {
        let s = &self.ends[end.index()];
        if s.out.len() + s.pending_writes < FIFO_WORDS {
            return Some(s.last_departure + 1);
        }
        match self.in_flight() {
            Some((from, c)) if from == end && s.out.len() + s.pending_writes == FIFO_WORDS => {
                Some(c + 1)
            }
            _ => None,
        }
    }

    /// The link's revision: it counts the processed cycles and the submitted actions,
    /// the only changes to what the link projects (see the field).
    #[inline]
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// The cycle of the last word completion processed.
    #[inline]
    pub fn last_change(&self) -> Option<Cycle> {
        self.last_change
    }

    /// Whether `end` owns the token in the processed state.
    pub fn owner(&self) -> End {
        self.owner
    }
}
