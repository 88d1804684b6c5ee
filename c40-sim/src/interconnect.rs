//! The links of a network as the scheduler holds them: which node port or device sits at
//! each end, lazy processing under the scheduler's ordering rules, and wake-ups.
//!
//! A link may be processed through cycle `c` only when neither end can still act at
//! `c` or earlier. The scheduler knows how far each participant has got:
//! * a runnable node at clock `t` will not act before `t`;
//! * a waiting node, a device and anything woken by an event will not act before the
//!   earliest pending activity of the machine (the earliest runnable clock or event);
//! * a finished node or an absent end never acts.
//!
//! Links are processed by [`Event::LinkStep`](crate::sched::Event) events when the
//! scheduler reaches them, and on demand when a running node looks at its port.

use crate::commport::word::WordLink;
use crate::commport::{End, LinkEvent, LinkTiming, PortView};
use crate::error::NodeId;
use crate::sched::{Event, Status, World};
use crate::time::{Cycle, NEVER};
use crate::trace::TraceEvent;

/// What is attached to one end of a link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Attach {
    /// A node's comm port.
    Node {
        /// The node.
        node: NodeId,
        /// Its port, 0–5.
        port: u8,
    },
    /// A device (the PC's interface card).
    Device(usize),
    /// Nothing: the port is not connected.
    Absent,
}

/// One link and its bookkeeping.
#[derive(Debug)]
pub(crate) struct LinkSlot {
    pub link: WordLink,
    pub ends: [Attach; 2],
    /// Time of the pending LinkStep event, or NEVER.
    pub scheduled: Cycle,
    /// The link's words and handovers, when the run keeps them.
    pub retained: Vec<LinkEvent>,
    /// The link's [revision](WordLink::revision) when `after_link_change` last ran:
    /// while it is current, the wake-ups and the step queued for the link are too.
    pub seen: u64,
}

impl World {
    /// Adds a link and returns its index.
    pub(crate) fn add_link(&mut self, timing: LinkTiming, a: Attach, b: Attach) -> usize {
        let mut link = WordLink::new(timing);
        if a == Attach::Absent {
            link.set_absent(End::A);
        }
        if b == Attach::Absent {
            link.set_absent(End::B);
        }
        let id = self.links.len();
        for (end, at) in [(End::A, a), (End::B, b)] {
            if let Attach::Node { node, port } = at {
                if self.ports.len() <= node {
                    self.ports.resize(node + 1, [None; 6]);
                }
                self.ports[node][port as usize] = Some((id, end));
            }
        }
        self.links.push(LinkSlot {
            link,
            ends: [a, b],
            scheduled: NEVER,
            retained: Vec::new(),
            // Not current: the first settle looks at the link.
            seen: u64::MAX,
        });
        id
    }

    /// The link and end behind a node's port, creating an unconnected one on first use
    /// (ports 0–2 own the token at reset, so the node is end A there).
    #[inline]
    pub(crate) fn port_link(&mut self, node: NodeId, port: u8) -> (usize, End) {
        if let Some(Some(le)) = self.ports.get(node).map(|p| p[port as usize]) {
            return le;
        }
        let timing = self.link_timing;
        let me = Attach::Node { node, port };
        if port < 3 {
            (self.add_link(timing, me, Attach::Absent), End::A)
        } else {
            (self.add_link(timing, Attach::Absent, me), End::B)
        }
    }

    /// The earliest time anything other than `observer` can next act: the earliest clock
    /// of a runnable node and the earliest pending event.
    #[inline]
    pub(crate) fn activity_min(&self, observer: Option<NodeId>) -> Cycle {
        let mut h = self.events.peek_time();
        if let (Some(o), Some((running, others))) = (observer, self.running_others) {
            // The other nodes' clocks do not move while `running` runs: use the minimum
            // the scheduler noted when it resumed it.
            if o == running {
                return h.min(others);
            }
        }
        for (j, s) in self.slots.iter().enumerate() {
            if Some(j) != observer && matches!(s.status, Status::Runnable) {
                h = h.min(s.time);
            }
        }
        h
    }

    /// The earliest cycle at which the participant at `at` can still act.
    #[inline]
    fn participant_horizon(&self, at: Attach, observer: Option<NodeId>) -> Cycle {
        match at {
            Attach::Absent => NEVER,
            Attach::Node { node, .. } => match self.slots.get(node).map(|s| &s.status) {
                // A suspended node's DMA coprocessor may act before its CPU's clock: it
                // acts at a DmaStep event or right after a link change, neither earlier
                // than the rest of the machine's next activity.
                Some(Status::Runnable) if self.slots[node].dma.active => {
                    self.slots[node].time.min(self.activity_min(observer))
                }
                Some(Status::Runnable) | Some(Status::Running) => self.slots[node].time,
                Some(Status::Waiting(_)) => self.activity_min(observer),
                Some(Status::Finished) | Some(Status::Stopped) | None => NEVER,
            },
            Attach::Device(_) => self.activity_min(observer),
        }
    }

    /// Processes link `l` as far as its participants allow, given that `observer` (a
    /// running node at clock `t`) is one of them or not. Then wakes whoever waits on it
    /// and re-schedules its next step.
    #[inline]
    pub(crate) fn settle_link(&mut self, l: usize, observer: Option<(NodeId, Cycle)>) {
        self.settle_link_for(l, observer, None)
    }

    /// [`settle_link`](Self::settle_link), with the device at `device` (an end of `l`)
    /// about to act at the given cycle: the link must not be processed past it.
    pub(crate) fn settle_link_for(
        &mut self,
        l: usize,
        observer: Option<(NodeId, Cycle)>,
        device: Option<(usize, Cycle)>,
    ) {
        let slot = &self.links[l];
        let obs = observer.map(|(n, _)| n);
        let mut limit = NEVER;
        // A participant that waits may be woken by this very link: process one activity
        // at a time and stop at the cycle that would wake it, so that it can act right
        // after (its wake-up comes before the link's next cycle).
        let mut waiters = [End::A; 2];
        let mut waiting_count = 0;
        for (i, at) in slot.ends.iter().enumerate() {
            let h = match (*at, observer, device) {
                (Attach::Node { node, .. }, Some((n, t)), _) if node == n => t,
                (Attach::Device(d), _, Some((dd, t))) if d == dd => t,
                _ => self.participant_horizon(*at, obs),
            };
            limit = limit.min(h);
            let waiting = match at {
                Attach::Node { node, port } => self.slots.get(*node).is_some_and(|s| {
                    matches!(s.status, Status::Waiting(_))
                        || (s.dma.on_input | s.dma.on_output) & (1 << port) != 0
                }),
                Attach::Device(_) => true,
                Attach::Absent => false,
            };
            if waiting {
                waiters[waiting_count] = if i == 0 { End::A } else { End::B };
                waiting_count += 1;
            }
        }
        if limit == 0 {
            self.after_link_change_if_new(l);
            return;
        }
        let mut through = if limit == NEVER { NEVER } else { limit - 1 };
        let waiting_ends = &waiters[..waiting_count];
        if waiting_ends.is_empty() {
            self.links[l].link.process_through(through);
        } else {
            loop {
                let n = self.links[l].link.next_activity();
                if n == NEVER || n > through {
                    if through != NEVER {
                        self.links[l].link.process_through(through);
                    }
                    break;
                }
                self.links[l].link.process_next(n);
                for &end in waiting_ends {
                    if let Some(w) = self.wake_time(l, end) {
                        // The waiter acts at w: nothing at w or later may be processed.
                        through = through.min(w.saturating_sub(1));
                    }
                }
            }
        }
        self.after_link_change_if_new(l);
    }

    /// [`after_link_change`](Self::after_link_change), unless the link has not changed
    /// since it last ran (its [revision](WordLink::revision) is the one it saw) and its
    /// queued step has not been used up ([`link_step`](Self::link_step)).
    ///
    /// Most settles find nothing to process (69 % of them on thesis-20, 160×120,
    /// measured 2026-12-15), and `after_link_change` derives everything it queues from
    /// the link's state: a link step at its next activity, and wake-ups at the times its
    /// projections (`input_ready_at`, `output_room_at`) give, each only if earlier than
    /// one already queued. A waiter that appears later needs no second look: a CPU that
    /// starts to wait takes its deadline from the same projections (`port_ready_at`), a
    /// stalled DMA coprocessor publishes its next cycle from them (`Dma::next_action`),
    /// and a device is re-scheduled from them after each run (`schedule_device`). So a
    /// repeat on an unchanged link queued only events that something else superseded
    /// before they could act: a DMA step pushed while its coprocessor was being served,
    /// replaced by what the coprocessor published at the end, and a device run queued
    /// again for the same cycle. Those did move the resume limits of nodes that run
    /// ahead by the quantum (the earliest queued event bounds them): on the 3×3 grid at
    /// its quantum of 500 (thesis-20, 64×48, 2 coherent frames) the frame times stayed
    /// the same and the nodes' compute, wait and interrupt times moved by up to 600
    /// cycles. At quantum 0 there, and on every PPDS run compared, the runs are
    /// identical (`docs/results.md`).
    #[inline]
    fn after_link_change_if_new(&mut self, l: usize) {
        if self.links[l].link.revision() != self.links[l].seen {
            self.after_link_change(l);
        }
    }

    /// When the participant at `end` of link `l` (a waiting CPU, a stalled DMA channel,
    /// a device) will act because of what the link knows.
    #[inline]
    fn wake_time(&self, l: usize, end: End) -> Option<Cycle> {
        let cpu = self.cpu_wake_time(l, end);
        match (cpu, self.dma_wake_time(l, end)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// When the stalled DMA channels of the node at `end` of link `l` can go on.
    #[inline]
    fn dma_wake_time(&self, l: usize, end: End) -> Option<Cycle> {
        let Attach::Node { node, port } = self.links[l].ends[end.index()] else {
            return None;
        };
        let d = self.slots.get(node)?.dma;
        let bit = 1u8 << port;
        let link = &self.links[l].link;
        let mut at: Option<Cycle> = None;
        if d.on_input & bit != 0 {
            at = link.input_ready_at(end);
        }
        if d.on_output & bit != 0 {
            if let Some(t) = link.output_room_at(end) {
                at = Some(at.map_or(t, |a| a.min(t)));
            }
        }
        at
    }

    /// When the node waiting at `end` of link `l` will be woken by what the link knows.
    #[inline]
    fn cpu_wake_time(&self, l: usize, end: End) -> Option<Cycle> {
        if let Attach::Device(d) = self.links[l].ends[end.index()] {
            let next = self.devices[d].next;
            let link = &self.links[l].link;
            let mut at: Option<Cycle> = None;
            if next.on_input {
                at = link.input_ready_at(end);
            }
            if next.on_output {
                if let Some(t) = link.output_room_at(end) {
                    at = Some(at.map_or(t, |a| a.min(t)));
                }
            }
            return at.map(|t| t.max(self.devices[d].last));
        }
        let Attach::Node { node, port } = self.links[l].ends[end.index()] else {
            return None;
        };
        let Some(Status::Waiting(w)) = self.slots.get(node).map(|s| &s.status) else {
            return None;
        };
        let bit = 1u8 << port;
        let link = &self.links[l].link;
        let mut at: Option<Cycle> = None;
        let mut take = |t: Cycle| at = Some(at.map_or(t, |a: Cycle| a.min(t)));
        if w.on_input & bit != 0 {
            if let Some(t) = link.input_ready_at(end) {
                take(t);
            }
        }
        if w.on_output & bit != 0 {
            if let Some(t) = link.output_room_at(end) {
                take(t);
            }
        }
        if w.on_change & bit != 0 {
            if let Some(t) = link.last_change() {
                if t >= w.since {
                    take(t + 1);
                }
            }
        }
        at.map(|t| t.max(w.since))
    }

    /// Wakes waiters of link `l` whose condition is now known, and schedules its next step.
    pub(crate) fn after_link_change(&mut self, l: usize) {
        // Hand the link's new words and handovers to the trace and the report.
        if !self.links[l].link.events().is_empty() {
            let slot = &mut self.links[l];
            if let Some(t) = self.trace.as_mut() {
                for e in slot.link.events() {
                    t.event(&match *e {
                        LinkEvent::Word(word) => TraceEvent::Word { link: l, word },
                        LinkEvent::Handover(handover) => TraceEvent::Handover { link: l, handover },
                    });
                }
            }
            if self.cfg.keep_link_events {
                slot.retained.extend(slot.link.drain_events());
            } else {
                slot.link.drain_events();
            }
        }
        for end in [End::A, End::B] {
            // Only a node is woken here (a device is re-scheduled below), and only if its
            // DMA channels are stalled on this port or its CPU waits.
            let Attach::Node { node, port } = self.links[l].ends[end.index()] else {
                continue;
            };
            let Some(s) = self.slots.get(node) else {
                continue;
            };
            let dma_stalled = (s.dma.on_input | s.dma.on_output) & (1 << port) != 0;
            let waiting = matches!(s.status, Status::Waiting(_));
            if dma_stalled {
                if let Some(at) = self.dma_wake_time(l, end) {
                    self.schedule_dma(node, at);
                }
            }
            if waiting {
                if let Some(at) = self.cpu_wake_time(l, end) {
                    if let Status::Waiting(w) = &mut self.slots[node].status {
                        if at < w.queued {
                            w.queued = at;
                            let token = w.token;
                            self.events.push(at, Event::Wake { node, token });
                        }
                    }
                }
            }
        }
        self.wake_devices_on(l);
        // Schedule the step that will process the next interesting cycle `n`: at time
        // n + 1, when every participant has passed n. Keep an earlier pending step.
        let next = self.links[l].link.next_activity();
        if next != NEVER && next + 1 < self.links[l].scheduled {
            self.links[l].scheduled = next + 1;
            self.events.push(next + 1, Event::LinkStep { link: l });
        }
        self.links[l].seen = self.links[l].link.revision();
    }

    /// A LinkStep event at `time`: process the link through `time − 1` (everyone is at
    /// `time` or waiting), unless the event is stale.
    pub(crate) fn link_step(&mut self, l: usize, time: Cycle) {
        if self.links[l].scheduled != time {
            return;
        }
        self.links[l].scheduled = NEVER;
        // The step it queued is used up: whatever settling finds, the next one must be
        // queued again.
        self.links[l].seen = u64::MAX;
        self.settle_link(l, None);
    }

    /// What node `node` sees of its port at clock `t` (processing the link first).
    #[inline]
    pub(crate) fn port_view(&mut self, node: NodeId, port: u8, t: Cycle) -> PortView {
        let (l, end) = self.port_link(node, port);
        self.settle_link(l, Some((node, t)));
        self.links[l].link.view(end, t)
    }

    /// Takes the next input word of a node's port at `t`, if there is one.
    pub(crate) fn port_try_read(&mut self, node: NodeId, port: u8, t: Cycle) -> Option<u32> {
        let (l, end) = self.port_link(node, port);
        self.settle_link(l, Some((node, t)));
        let link = &mut self.links[l].link;
        if link.view(end, t).input == 0 {
            return None;
        }
        let v = link.next_input(end, t);
        link.submit(end, t, crate::commport::Action::Read);
        self.trace_access(|| TraceEvent::LinkAction {
            link: l,
            end,
            cycle: t,
            action: crate::commport::Action::Read,
        });
        self.after_link_change(l);
        v
    }

    /// Pushes a word into a node's output FIFO at `t` if there is room.
    pub(crate) fn port_try_write(&mut self, node: NodeId, port: u8, t: Cycle, value: u32) -> bool {
        let (l, end) = self.port_link(node, port);
        self.settle_link(l, Some((node, t)));
        let link = &mut self.links[l].link;
        if link.view(end, t).output >= crate::commport::FIFO_WORDS {
            return false;
        }
        link.submit(end, t, crate::commport::Action::Write(value));
        self.trace_access(|| TraceEvent::LinkAction {
            link: l,
            end,
            cycle: t,
            action: crate::commport::Action::Write(value),
        });
        self.after_link_change(l);
        true
    }

    /// Sets a node port's halt bits at `t`.
    pub(crate) fn port_halt(
        &mut self,
        node: NodeId,
        port: u8,
        t: Cycle,
        input: bool,
        output: bool,
    ) {
        let (l, end) = self.port_link(node, port);
        self.settle_link(l, Some((node, t)));
        let action = crate::commport::Action::Halt { input, output };
        self.links[l].link.submit(end, t, action);
        self.trace_access(|| TraceEvent::LinkAction {
            link: l,
            end,
            cycle: t,
            action,
        });
        self.after_link_change(l);
    }

    /// The earliest cycle at which a node's port can act without arriving late (see
    /// [`WordLink::earliest_action`]).
    #[inline]
    pub(crate) fn port_earliest_action(&mut self, node: NodeId, port: u8) -> Cycle {
        let (l, end) = self.port_link(node, port);
        self.links[l].link.earliest_action(end)
    }

    /// When a waiting node's port condition will hold, as far as is known now.
    #[inline]
    pub(crate) fn port_ready_at(&mut self, node: NodeId, port: u8, input: bool) -> Option<Cycle> {
        let (l, end) = self.port_link(node, port);
        let link = &self.links[l].link;
        if input {
            link.input_ready_at(end)
        } else {
            link.output_room_at(end)
        }
    }
}
