//! A [`TraceSink`] that aggregates a run's events into per-frame figures as the run goes,
//! so that memory depends on the number of frames, nodes and links, never on the run's
//! length.
//!
//! Frame boundaries come from the printer port itself: the sink decodes the board → PC
//! bytes ([`TraceEvent::PrinterByte`]) into words and messages, and a frame ends at the
//! last byte of each FRAMEDONE — the cycle the PC has the whole frame. Frame `k` is the
//! half-open interval from the end of frame `k − 1` (cycle 0 for the first, so frame 1
//! includes loading the scene) to its own end; what follows the last FRAMEDONE (STOP
//! and shutdown, or a frame cut short by an error) is the *tail*.
//!
//! With the printer port as the bottleneck the board runs ahead of the PC: the root
//! starts frame `k + 1` as soon as it has every pixel of frame `k`, while the PC is
//! still receiving frame `k`. So the work annotations — pixels and blocks traced,
//! remote memories requested and received, pixels retraced — are counted by the
//! *root's* frames instead (from its `note::FRAME_START` annotations: frame `k`'s work
//! is what the workers did from the root's start of frame `k` to its start of frame
//! `k + 1`), and sum to each frame's pixels.
//!
//! Events reach the sink in the order the emulator learns of them, not in time order:
//! link words come when the link is processed, which may be after later node events.
//! Each event is put in the frame its cycle belongs to, given the boundaries known when
//! it arrives. An event later than a boundary the PC has not reached yet goes to the
//! frame still open; a node runs ahead of the card by at most the quantum, so at most a
//! quantum's worth of activity per boundary can land in the frame before its own (5
//! cycles at the default quantum, against frames of millions).

use crate::pc::encode::type_name;
use c40_sim::interconnect::Attach;
use c40_sim::trace::{TraceEvent, TraceHeader, TraceSink, WaitKind};
use c40_sim::Cycle;
use ppds_protocol::net::note;
use ppds_protocol::{Header, MsgType, HEADER_WORDS, PC};
use std::collections::BTreeMap;

/// Most nodes and links the sink keeps figures for (a guard against corrupt indices).
const MAX_INDEX: usize = 1 << 16;

/// Messages and words of one message type.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Count {
    /// Messages whose header crossed.
    pub messages: u64,
    /// Words (header and payload).
    pub words: u64,
}

/// One node's figures over a period.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NodeAcc {
    /// Cycles waiting (IDLE, empty input FIFO, full output FIFO).
    pub wait: Cycle,
    /// Cycles in interrupt handlers.
    pub interrupt: Cycle,
    /// Pixels traced (`note::BLOCK_TRACED`).
    pub pixels: u64,
    /// Blocks traced.
    pub blocks: u64,
    /// Remote memories requested (`note::REQMEM`).
    pub reqmem: u64,
    /// Words of remote memory received (`note::MEMORY_IN`).
    pub memory_in_words: u64,
    /// Pixels traced again after a remote memory arrived (`note::RETRACE`).
    pub retraced: u64,
    /// Pages requested (`note::PAGE_REQUEST`).
    pub page_requests: u64,
    /// Words of pages received (`note::PAGE_IN`).
    pub page_words: u64,
    /// Pages evicted from a full cache (`note::PAGE_EVICT`).
    pub page_evictions: u64,
    /// The ray tracer's work (`note::RAYS`, `SHADOW_RAYS`, `SLAB_TESTS`,
    /// `PRIMITIVE_TESTS`, counted per block like `pixels`).
    pub work: TracerWork,
}

/// What the ray tracer did for a period's pixels (MTV's statistics).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct TracerWork {
    /// Rays: eye, reflected and refracted.
    pub rays: u64,
    /// Shadow rays.
    pub shadow_rays: u64,
    /// Bounding-volume slab tests.
    pub slab_tests: u64,
    /// Primitive intersection tests.
    pub primitive_tests: u64,
}

impl TracerWork {
    fn add(&mut self, o: &TracerWork) {
        self.rays += o.rays;
        self.shadow_rays += o.shadow_rays;
        self.slab_tests += o.slab_tests;
        self.primitive_tests += o.primitive_tests;
    }
}

/// One link's figures over a period.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LinkAcc {
    /// Words sent by end A and by end B.
    pub words: [u64; 2],
    /// Cycles the link was moving a word (from the receiver's acknowledgement of byte 0
    /// to the word's completion).
    pub busy: Cycle,
    /// Token handovers.
    pub handovers: u64,
    /// Per sending end and message type code.
    pub messages: BTreeMap<(u8, u32), Count>,
}

/// The printer port over a period.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PrinterAcc {
    /// Bytes PC → board.
    pub bytes_to_board: u64,
    /// Bytes board → PC.
    pub bytes_to_pc: u64,
    /// Cycles moving a byte.
    pub busy: Cycle,
}

/// Everything aggregated for one period (a frame, or the tail).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PeriodAcc {
    /// Per node.
    pub nodes: Vec<NodeAcc>,
    /// Per link.
    pub links: Vec<LinkAcc>,
    /// The printer port.
    pub printer: PrinterAcc,
}

fn slot<T: Default>(v: &mut Vec<T>, i: usize) -> Option<&mut T> {
    if i >= MAX_INDEX {
        return None;
    }
    if v.len() <= i {
        v.resize_with(i + 1, T::default);
    }
    v.get_mut(i)
}

impl PeriodAcc {
    fn node(&mut self, n: usize) -> Option<&mut NodeAcc> {
        slot(&mut self.nodes, n)
    }
    fn link(&mut self, l: usize) -> Option<&mut LinkAcc> {
        slot(&mut self.links, l)
    }

    /// Adds `other` into `self`.
    pub fn add(&mut self, other: &PeriodAcc) {
        for (i, o) in other.nodes.iter().enumerate() {
            if let Some(n) = self.node(i) {
                n.wait += o.wait;
                n.interrupt += o.interrupt;
                n.pixels += o.pixels;
                n.blocks += o.blocks;
                n.reqmem += o.reqmem;
                n.memory_in_words += o.memory_in_words;
                n.retraced += o.retraced;
                n.page_requests += o.page_requests;
                n.page_words += o.page_words;
                n.page_evictions += o.page_evictions;
                n.work.add(&o.work);
            }
        }
        for (i, o) in other.links.iter().enumerate() {
            if let Some(l) = self.link(i) {
                l.words[0] += o.words[0];
                l.words[1] += o.words[1];
                l.busy += o.busy;
                l.handovers += o.handovers;
                for (k, c) in &o.messages {
                    let e = l.messages.entry(*k).or_default();
                    e.messages += c.messages;
                    e.words += c.words;
                }
            }
        }
        self.printer.bytes_to_board += other.printer.bytes_to_board;
        self.printer.bytes_to_pc += other.printer.bytes_to_pc;
        self.printer.busy += other.printer.busy;
    }

    /// Words per message type over all links, by report name.
    pub fn messages_by_type(&self) -> BTreeMap<String, Count> {
        let mut m = BTreeMap::new();
        for l in &self.links {
            for (&(_, kind), c) in &l.messages {
                let e: &mut Count = m.entry(type_name(kind)).or_default();
                e.messages += c.messages;
                e.words += c.words;
            }
        }
        m
    }
}

/// A streaming message framer: follows headers and lengths word by word, keeping
/// nothing of the payloads.
#[derive(Clone, Copy, Debug, Default)]
struct Framer {
    hdr: [u32; HEADER_WORDS],
    have: usize,
    left: u64,
    kind: u32,
}

/// What a word was, for a [`Framer`].
enum Step {
    /// A header word, the header not complete yet.
    Partial,
    /// The header's last word: the header.
    Header(Header),
    /// A payload word of a message of this type; `true` if it was the last.
    Payload(u32, bool),
}

impl Framer {
    fn push(&mut self, w: u32) -> Step {
        if self.left > 0 {
            self.left -= 1;
            return Step::Payload(self.kind, self.left == 0);
        }
        self.hdr[self.have] = w;
        self.have += 1;
        if self.have < HEADER_WORDS {
            return Step::Partial;
        }
        self.have = 0;
        let h = Header::from_words(self.hdr);
        self.kind = h.kind;
        self.left = h.length as u64;
        Step::Header(h)
    }
}

/// The aggregating sink. Share it with the run as `Rc<RefCell<ReportSink>>` and read it
/// afterwards.
#[derive(Debug, Default)]
pub struct ReportSink {
    header: TraceHeader,
    /// Frame ends (cycle the PC had each FRAMEDONE), in order.
    ends: Vec<Cycle>,
    /// Root frame numbers of those FRAMEDONEs.
    root_frames: Vec<u32>,
    /// One per frame, plus the open one: `periods.len() == ends.len() + 1`.
    periods: Vec<PeriodAcc>,
    framers: Vec<[Framer; 2]>,
    printer_word: (u32, u8),
    printer_framer: Framer,
    printer_frame_done: bool,
    printer_root_frame: Option<u32>,
    memory_used: Vec<Option<u32>>,
    finished: Vec<Option<Cycle>>,
    /// The root's frame starts and ends (`note::FRAME_START`, `note::FRAME_DONE`).
    root_starts: Vec<Cycle>,
    root_dones: Vec<Cycle>,
    /// The work annotations per root frame (only the nodes' work counters are used).
    work: Vec<PeriodAcc>,
    /// Per node, its waits since its last interrupt ended (see `interrupt`).
    recent_waits: Vec<std::collections::VecDeque<(Cycle, Cycle)>>,
    events: u64,
}

/// Waits of a node remembered between two interrupts (older ones cannot be inside a
/// handler unless the handler waited this often).
const RECENT_WAITS: usize = 1 << 14;

impl ReportSink {
    /// An empty sink.
    pub fn new() -> ReportSink {
        ReportSink {
            periods: vec![PeriodAcc::default()],
            work: vec![PeriodAcc::default()],
            ..ReportSink::default()
        }
    }

    /// The header the run began with.
    pub fn header(&self) -> &TraceHeader {
        &self.header
    }

    /// The frame ends seen so far.
    pub fn frame_ends(&self) -> &[Cycle] {
        &self.ends
    }

    /// The root's frame number in each FRAMEDONE.
    pub fn root_frames(&self) -> &[u32] {
        &self.root_frames
    }

    /// The periods: one per finished frame, then the tail.
    pub fn periods(&self) -> &[PeriodAcc] {
        &self.periods
    }

    /// The work annotations by the root's frames: one per frame the root started
    /// (at least one).
    pub fn work(&self) -> &[PeriodAcc] {
        &self.work
    }

    /// Cycles of the root's `note::FRAME_START` annotations.
    pub fn root_starts(&self) -> &[Cycle] {
        &self.root_starts
    }

    /// Cycles of the root's `note::FRAME_DONE` annotations.
    pub fn root_dones(&self) -> &[Cycle] {
        &self.root_dones
    }

    /// Each node's `note::MEMORY_USED` (the largest reported).
    pub fn memory_used(&self) -> &[Option<u32>] {
        &self.memory_used
    }

    /// When each node's firmware returned, if it did.
    pub fn finished(&self) -> &[Option<Cycle>] {
        &self.finished
    }

    /// Events received.
    pub fn events(&self) -> u64 {
        self.events
    }

    /// The period a point event at cycle `t` belongs to.
    fn period_of(&self, t: Cycle) -> usize {
        // Frame k holds (ends[k-1], ends[k]].
        self.ends.partition_point(|&e| e < t)
    }

    fn at(&mut self, t: Cycle) -> &mut PeriodAcc {
        let k = self.period_of(t);
        &mut self.periods[k]
    }

    /// Splits `[a, b)` over the periods: calls `f(period, cycles)` for each piece.
    fn split(&mut self, a: Cycle, b: Cycle, mut f: impl FnMut(&mut PeriodAcc, Cycle)) {
        if b <= a {
            return;
        }
        // Period k holds [ends[k-1], ends[k]); the first boundary after `a` closes the
        // period `a` is in.
        let mut k = self.ends.partition_point(|&e| e <= a);
        let mut from = a;
        loop {
            let to = self.ends.get(k).map_or(b, |&e| e.min(b));
            f(&mut self.periods[k], to.saturating_sub(from));
            if to >= b {
                return;
            }
            from = to;
            k += 1;
        }
    }

    fn printer_byte(&mut self, to_board: bool, byte: u8, start: Cycle, end: Cycle) {
        let p = &mut self.at(end).printer;
        if to_board {
            p.bytes_to_board += 1;
        } else {
            p.bytes_to_pc += 1;
        }
        // A byte is one period's: frame boundaries fall on byte ends.
        p.busy += end.saturating_sub(start);
        if to_board {
            return;
        }
        let (w, n) = self.printer_word;
        let w = w | (byte as u32) << (8 * n);
        if n < 3 {
            self.printer_word = (w, n + 1);
            return;
        }
        self.printer_word = (0, 0);
        match self.printer_framer.push(w) {
            Step::Header(h) => {
                self.printer_frame_done =
                    h.kind == MsgType::FrameDone as u32 && h.destination == PC;
                self.printer_root_frame = None;
                if self.printer_frame_done && h.length == 0 {
                    self.close_frame(end, 0);
                }
            }
            Step::Payload(_, last) => {
                // The first payload word of a FRAMEDONE is the root's frame number.
                if self.printer_frame_done && self.printer_root_frame.is_none() {
                    self.printer_root_frame = Some(w);
                }
                if last && self.printer_frame_done {
                    self.printer_frame_done = false;
                    let root_frame = self.printer_root_frame.take().unwrap_or(0);
                    self.close_frame(end, root_frame);
                }
            }
            Step::Partial => {}
        }
    }

    /// An interrupt handler ran on `node` from `start` to `end`. Its cycles count as
    /// interrupt time except those it spent waiting (already counted as waiting), as
    /// `NodeStats` counts them. The node's events come in its own order, so the waits
    /// inside the handler are the ones since `start` among those since its last
    /// interrupt.
    fn interrupt(&mut self, node: usize, start: Cycle, end: Cycle) {
        self.split(start, end, |p, c| {
            if let Some(n) = p.node(node) {
                n.interrupt += c;
            }
        });
        let Some(r) = slot(&mut self.recent_waits, node) else {
            return;
        };
        let inside: Vec<(Cycle, Cycle)> = r
            .iter()
            .rev()
            .take_while(|w| w.0 >= start)
            .copied()
            .collect();
        r.clear();
        for (since, until) in inside {
            self.split(since, until.min(end), |p, c| {
                if let Some(n) = p.node(node) {
                    n.interrupt = n.interrupt.saturating_sub(c);
                }
            });
        }
    }

    fn close_frame(&mut self, end: Cycle, root_frame: u32) {
        self.ends.push(end);
        self.root_frames.push(root_frame);
        self.periods.push(PeriodAcc::default());
    }
}

impl TraceSink for ReportSink {
    fn begin(&mut self, header: &TraceHeader) {
        self.header = header.clone();
        let (n, l) = (
            header.nodes.min(MAX_INDEX),
            header.links.len().min(MAX_INDEX),
        );
        for p in &mut self.periods {
            p.nodes.resize_with(n, NodeAcc::default);
            p.links.resize_with(l, LinkAcc::default);
        }
        self.framers = vec![[Framer::default(); 2]; l];
        self.memory_used = vec![None; n];
        self.finished = vec![None; n];
    }

    fn event(&mut self, e: &TraceEvent) {
        self.events += 1;
        match *e {
            TraceEvent::Word { link, word } => {
                let end = word.from.index();
                let step = match slot(&mut self.framers, link) {
                    Some(f) => f[end].push(word.value),
                    None => return,
                };
                let Some(l) = self.at(word.complete).link(link) else {
                    return;
                };
                l.words[end] += 1;
                l.busy += word.complete.saturating_sub(word.proceed);
                match step {
                    Step::Partial => {}
                    Step::Header(h) => {
                        let c = l.messages.entry((end as u8, h.kind)).or_default();
                        c.messages += 1;
                        c.words += HEADER_WORDS as u64;
                    }
                    Step::Payload(kind, _) => {
                        l.messages.entry((end as u8, kind)).or_default().words += 1
                    }
                }
            }
            TraceEvent::Handover { link, handover } => {
                if let Some(l) = self.at(handover.complete).link(link) {
                    l.handovers += 1;
                }
            }
            TraceEvent::Wait {
                node,
                kind,
                since,
                until,
            } => {
                if kind != WaitKind::Sync {
                    self.split(since, until, |p, c| {
                        if let Some(n) = p.node(node) {
                            n.wait += c;
                        }
                    });
                    if let Some(r) = slot(&mut self.recent_waits, node) {
                        if r.len() >= RECENT_WAITS {
                            r.pop_front();
                        }
                        r.push_back((since, until));
                    }
                }
            }
            TraceEvent::Interrupt {
                node, start, end, ..
            } => self.interrupt(node, start, end),
            TraceEvent::Annotation {
                node,
                cycle,
                tag,
                value,
            } => {
                if tag == note::MEMORY_USED {
                    if let Some(m) = slot(&mut self.memory_used, node) {
                        *m = Some(m.map_or(value, |v| v.max(value)));
                    }
                    return;
                }
                match tag {
                    note::FRAME_START => {
                        if self.root_starts.len() < MAX_INDEX {
                            self.root_starts.push(cycle);
                        }
                        return;
                    }
                    note::FRAME_DONE => {
                        if self.root_dones.len() < MAX_INDEX {
                            self.root_dones.push(cycle);
                        }
                        return;
                    }
                    _ => {}
                }
                let k = self
                    .root_starts
                    .partition_point(|&s| s <= cycle)
                    .saturating_sub(1);
                let Some(w) = slot(&mut self.work, k) else {
                    return;
                };
                let Some(n) = w.node(node) else {
                    return;
                };
                match tag {
                    note::BLOCK_TRACED => {
                        n.pixels += value as u64;
                        n.blocks += 1;
                    }
                    note::REQMEM => n.reqmem += 1,
                    note::MEMORY_IN => n.memory_in_words += value as u64,
                    note::RETRACE => n.retraced += value as u64,
                    note::PAGE_REQUEST => n.page_requests += 1,
                    note::PAGE_IN => n.page_words += value as u64,
                    note::PAGE_EVICT => n.page_evictions += value as u64,
                    note::RAYS => n.work.rays += value as u64,
                    note::SHADOW_RAYS => n.work.shadow_rays += value as u64,
                    note::SLAB_TESTS => n.work.slab_tests += value as u64,
                    note::PRIMITIVE_TESTS => n.work.primitive_tests += value as u64,
                    _ => {}
                }
            }
            TraceEvent::PrinterByte {
                to_board,
                byte,
                start,
                end,
            } => self.printer_byte(to_board, byte, start, end),
            TraceEvent::Finished { node, cycle } => {
                if let Some(f) = slot(&mut self.finished, node) {
                    *f = Some(cycle);
                }
            }
            TraceEvent::LinkAction { .. } | TraceEvent::DmaBusy { .. } => {}
        }
    }

    /// The report counts words, waits, interrupts and annotations, not FIFO accesses.
    fn wants_accesses(&self) -> bool {
        false
    }
}

/// A readable name of a link end.
pub fn end_name(a: Attach) -> String {
    match a {
        Attach::Node { node, port } => format!("node {node} port {port}"),
        Attach::Device(d) => format!("card {d}"),
        Attach::Absent => "unconnected".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use c40_sim::commport::{End, WordEvent};

    fn byte_events(sink: &mut ReportSink, words: &[u32], mut t: Cycle) -> Cycle {
        for &w in words {
            for i in 0..4 {
                sink.event(&TraceEvent::PrinterByte {
                    to_board: false,
                    byte: (w >> (8 * i)) as u8,
                    start: t,
                    end: t + 150,
                });
                t += 150;
            }
        }
        t
    }

    #[test]
    fn frames_end_at_framedone_and_intervals_split() {
        let mut s = ReportSink::new();
        s.begin(&TraceHeader {
            nodes: 2,
            links: vec![[
                Attach::Node { node: 0, port: 0 },
                Attach::Node { node: 1, port: 3 },
            ]],
            ..Default::default()
        });
        let mut fd = Header::new(PC, MsgType::FrameDone, 0, 2).words().to_vec();
        fd.extend([7, 100]);
        let t = byte_events(&mut s, &fd, 0);
        assert_eq!(s.frame_ends(), &[t]);
        assert_eq!(s.root_frames(), &[7]);
        // A wait across the boundary is split.
        s.event(&TraceEvent::Wait {
            node: 1,
            kind: WaitKind::Input(3),
            since: t - 100,
            until: t + 50,
        });
        assert_eq!(s.periods()[0].nodes[1].wait, 100);
        assert_eq!(s.periods()[1].nodes[1].wait, 50);
        // A late link word lands in the frame of its cycle; headers are decoded.
        let img = Header::new(PC, MsgType::Image, 1, 1).words();
        for (i, &w) in img.iter().chain([9u32].iter()).enumerate() {
            let c = 10 + 5 * i as u64;
            s.event(&TraceEvent::Word {
                link: 0,
                word: WordEvent {
                    from: End::B,
                    value: w,
                    start: c,
                    proceed: c,
                    complete: c + 5,
                },
            });
        }
        let l = &s.periods()[0].links[0];
        assert_eq!(l.words, [0, 5]);
        assert_eq!(l.busy, 25);
        assert_eq!(
            l.messages[&(1, MsgType::Image as u32)],
            Count {
                messages: 1,
                words: 5
            }
        );
        // An interrupt handler's own waits count as waiting, not as interrupt time.
        s.event(&TraceEvent::Wait {
            node: 0,
            kind: WaitKind::Idle,
            since: t + 10,
            until: t + 20,
        });
        s.event(&TraceEvent::Wait {
            node: 0,
            kind: WaitKind::Input(1),
            since: t + 25,
            until: t + 30,
        });
        s.event(&TraceEvent::Interrupt {
            node: 0,
            vector: 0x0d,
            start: t + 20,
            end: t + 40,
        });
        assert_eq!(s.periods()[1].nodes[0].interrupt, 15);
        assert_eq!(s.periods()[1].nodes[0].wait, 15);
        // Work counts by the root's frames.
        let note = |s: &mut ReportSink, node, cycle, tag, value| {
            s.event(&TraceEvent::Annotation {
                node,
                cycle,
                tag,
                value,
            })
        };
        note(&mut s, 1, 2, note::BLOCK_TRACED, 8);
        note(&mut s, 0, 5, note::FRAME_START, 0);
        note(&mut s, 1, 9, note::BLOCK_TRACED, 16);
        note(&mut s, 0, t - 50, note::FRAME_START, 1);
        note(&mut s, 1, t - 10, note::BLOCK_TRACED, 64);
        note(&mut s, 1, t - 5, note::REQMEM, 2);
        note(&mut s, 1, 3, note::MEMORY_USED, 1000);
        assert_eq!(s.work()[0].nodes[1].pixels, 24);
        let w = &s.work()[1].nodes[1];
        assert_eq!((w.pixels, w.blocks, w.reqmem), (64, 1, 1));
        assert_eq!(s.root_starts(), &[5, t - 50]);
        assert_eq!(s.memory_used()[1], Some(1000));
        assert_eq!(s.periods()[0].printer.bytes_to_pc, 24);
        assert_eq!(s.periods()[0].messages_by_type()["IMAGE"].words, 5);
        // Out-of-range indices are ignored, not a panic.
        s.event(&TraceEvent::Annotation {
            node: usize::MAX,
            cycle: 0,
            tag: note::BLOCK_TRACED,
            value: 1,
        });
        s.event(&TraceEvent::Word {
            link: usize::MAX,
            word: WordEvent {
                from: End::A,
                value: 0,
                start: 0,
                proceed: 0,
                complete: 0,
            },
        });
    }
}
