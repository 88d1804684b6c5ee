//! `ppds trace perfetto`: Chrome trace-event JSON for ui.perfetto.dev (and
//! chrome://tracing), in emulated microseconds.
//!
//! * One process per node (`node N`) and one for the PC (`PC`: the printer port and any
//!   device's link ends).
//! * In each node, threads (tracks): `CPU` (compute, idle, wait input/output port p,
//!   interrupt slices, nested; annotations and the end as instants), `DMA k` for each
//!   channel that was busy, and `port p out` / `port p in` for each connected port.
//! * On `port p out`: one slice per message sent, named by its decoded type, from its
//!   first word's strobe to its last word's arrival, with its header in `args`; the token
//!   handovers to this end; optionally each word. On the receiver's `port q in`: the
//!   same message from its first word's arrival to its last's. A flow arrow joins the two;
//!   every flow has both ends.
//! * Counters `port p FIFO` (`in`, `out`): the FIFO levels of each port.
//!
//! Duration slices nest per track (they are made to: see `timeline::nest`). Timestamps
//! are microseconds with 0.25 ns added, so that Perfetto's import, which truncates
//! `ts × 1000` to whole nanoseconds, gets every cycle boundary exactly (40 ns a cycle).

use super::messages::{Assembler, Message};
use super::timeline::{cpu_spans, nest, Span};
use super::{
    each_event, end_label, event_end, node_id_label, ExportError, TraceReader, NS_PER_CYCLE,
};
use c40_sim::commport::{Action, End, HandoverEvent, WordEvent};
use c40_sim::interconnect::Attach;
use c40_sim::trace::{TraceEvent, WaitKind};
use c40_sim::Cycle;
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use std::io::{Read, Seek, Write};

/// What to put into the JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PerfettoOptions {
    /// A slice per word inside each sent message (large for long runs).
    pub words: bool,
    /// FIFO-level counters.
    pub counters: bool,
}

impl Default for PerfettoOptions {
    fn default() -> Self {
        PerfettoOptions {
            words: false,
            counters: true,
        }
    }
}

/// What [`write_perfetto`] wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PerfettoStats {
    /// Trace events in the JSON (metadata included).
    pub events: u64,
    /// Duration slices.
    pub slices: u64,
    /// Flow arrows (each an `s` and an `f` event).
    pub flows: u64,
    /// Counter samples.
    pub counters: u64,
}

#[derive(Default)]
struct NodeData {
    waits: Vec<(Cycle, Cycle, WaitKind)>,
    interrupts: Vec<(Cycle, Cycle, u32)>,
    dma: BTreeMap<u8, Vec<(Cycle, Cycle, ())>>,
    annotations: Vec<(Cycle, u32, u32)>,
    finished: Option<Cycle>,
}

#[derive(Default)]
struct LinkData {
    words: Vec<WordEvent>,
    handovers: Vec<HandoverEvent>,
    /// (cycle, end, +1 write / −1 read).
    actions: Vec<(Cycle, End, i8)>,
}

/// A track: (pid, tid).
type Track = (u64, u64);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PortSpan {
    Message { msg: usize, rx: bool },
    Word(u32),
    Handover(HandoverEvent),
}

/// Writes the Perfetto JSON of the trace in `reader` to `out` (`ppds trace perfetto`).
///
/// # Errors
/// An unreadable trace or a failing `out`.
pub fn write_perfetto<R: Read + Seek, W: Write>(
    reader: &mut TraceReader<R>,
    opts: &PerfettoOptions,
    out: W,
) -> Result<PerfettoStats, ExportError> {
    let header = reader.header().clone();
    let mut nodes: Vec<NodeData> = (0..header.nodes).map(|_| NodeData::default()).collect();
    let mut links: Vec<LinkData> = (0..header.links.len())
        .map(|_| LinkData::default())
        .collect();
    let mut printer: Vec<(Cycle, Cycle, (bool, u8))> = Vec::new();
    let mut asm = Assembler::new(header.links.len());
    let mut msgs: Vec<Message> = Vec::new();
    let mut trace_end = 0;
    each_event(reader, |e| {
        trace_end = trace_end.max(event_end(e));
        match *e {
            TraceEvent::LinkAction {
                link,
                end,
                cycle,
                action,
            } => match action {
                Action::Write(_) => links[link].actions.push((cycle, end, 1)),
                Action::Read => links[link].actions.push((cycle, end, -1)),
                Action::Halt { .. } => {}
            },
            TraceEvent::Word { link, word } => {
                if opts.words || opts.counters {
                    links[link].words.push(word);
                }
                msgs.extend(asm.word(link, &word));
            }
            TraceEvent::Handover { link, handover } => links[link].handovers.push(handover),
            TraceEvent::Wait {
                node,
                kind,
                since,
                until,
            } => nodes[node].waits.push((since, until, kind)),
            TraceEvent::Interrupt {
                node,
                vector,
                start,
                end,
            } => nodes[node].interrupts.push((start, end, vector)),
            TraceEvent::DmaBusy {
                node,
                channel,
                start,
                end,
            } => nodes[node]
                .dma
                .entry(channel)
                .or_default()
                .push((start, end, ())),
            TraceEvent::Annotation {
                node,
                cycle,
                tag,
                value,
            } => nodes[node].annotations.push((cycle, tag, value)),
            TraceEvent::PrinterByte {
                to_board,
                byte,
                start,
                end,
            } => printer.push((start, end, (to_board, byte))),
            TraceEvent::Finished { node, cycle } => nodes[node].finished = Some(cycle),
        }
    })?;
    msgs.extend(asm.finish());
    msgs.sort_by_key(|m| (m.start, m.link, m.from));

    let pc_pid = header.nodes as u64 + 1;
    let node_pid = |n: usize| n as u64 + 1;
    // Where each link end's tracks are, if it has any.
    let end_tracks = |a: &Attach, link: usize| -> Option<(Track, Track, String)> {
        match *a {
            Attach::Node { node, port } => Some((
                (node_pid(node), 20 + 2 * port as u64),
                (node_pid(node), 21 + 2 * port as u64),
                format!("port {port}"),
            )),
            Attach::Device(d) => Some((
                (pc_pid, 1000 + 2 * link as u64),
                (pc_pid, 1001 + 2 * link as u64),
                format!("dev{d} link {link}"),
            )),
            Attach::Absent => None,
        }
    };

    let mut w = Emitter::new(out)?;
    let mut stats = PerfettoStats::default();

    // Names.
    for (n, node) in nodes.iter().enumerate() {
        w.meta(
            node_pid(n),
            None,
            "process_name",
            json!({ "name": format!("node {n}") }),
        )?;
        w.meta(
            node_pid(n),
            None,
            "process_sort_index",
            json!({ "sort_index": n }),
        )?;
        w.meta(
            node_pid(n),
            Some(1),
            "thread_name",
            json!({ "name": "CPU" }),
        )?;
        w.meta(
            node_pid(n),
            Some(1),
            "thread_sort_index",
            json!({ "sort_index": 1 }),
        )?;
        for &ch in node.dma.keys() {
            let tid = 10 + ch as u64;
            w.meta(
                node_pid(n),
                Some(tid),
                "thread_name",
                json!({ "name": format!("DMA {ch}") }),
            )?;
            w.meta(
                node_pid(n),
                Some(tid),
                "thread_sort_index",
                json!({ "sort_index": tid }),
            )?;
        }
    }
    let has_devices = header
        .links
        .iter()
        .flatten()
        .any(|a| matches!(a, Attach::Device(_)));
    if has_devices || !printer.is_empty() {
        w.meta(pc_pid, None, "process_name", json!({ "name": "PC" }))?;
        w.meta(
            pc_pid,
            None,
            "process_sort_index",
            json!({ "sort_index": pc_pid }),
        )?;
        if !printer.is_empty() {
            w.meta(
                pc_pid,
                Some(1),
                "thread_name",
                json!({ "name": "printer port" }),
            )?;
        }
    }
    let mut named: Vec<Track> = Vec::new();
    for (l, ends) in header.links.iter().enumerate() {
        for a in ends {
            if let Some((out_t, in_t, label)) = end_tracks(a, l) {
                for (t, dir) in [(out_t, "out"), (in_t, "in")] {
                    if !named.contains(&t) {
                        named.push(t);
                        w.meta(
                            t.0,
                            Some(t.1),
                            "thread_name",
                            json!({ "name": format!("{label} {dir}") }),
                        )?;
                        w.meta(
                            t.0,
                            Some(t.1),
                            "thread_sort_index",
                            json!({ "sort_index": t.1 }),
                        )?;
                    }
                }
            }
        }
    }

    // CPU, DMA.
    for (n, d) in nodes.iter().enumerate() {
        let end = d.finished.unwrap_or(trace_end);
        let track = (node_pid(n), 1);
        for s in cpu_spans(&d.waits, &d.interrupts, end) {
            let args = match s.kind {
                super::timeline::Cpu::Interrupt(v) => json!({ "vector": v }),
                _ => json!({}),
            };
            w.slice(track, &s.kind.name(), "cpu", s.start, s.end, args)?;
            stats.slices += 1;
        }
        for &(c, tag, value) in &d.annotations {
            w.instant(
                track,
                "annotation",
                c,
                json!({ "tag": tag, "value": value }),
            )?;
        }
        if let Some(c) = d.finished {
            w.instant(track, "finished", c, json!({}))?;
        }
        for (&ch, busy) in &d.dma {
            for s in nest(busy.clone()) {
                w.slice(
                    (node_pid(n), 10 + ch as u64),
                    "DMA busy",
                    "dma",
                    s.start,
                    s.end,
                    json!({}),
                )?;
                stats.slices += 1;
            }
        }
    }
    if !printer.is_empty() {
        for s in nest(printer.clone()) {
            let (to_board, byte) = s.kind;
            let name = format!(
                "{byte:#04x} {}",
                if to_board { "to board" } else { "to PC" }
            );
            w.slice(
                (pc_pid, 1),
                &name,
                "printer",
                s.start,
                s.end,
                json!({ "byte": byte, "to_board": to_board }),
            )?;
            stats.slices += 1;
        }
    }

    // Ports: messages, words, handovers, per track; then the flows between surviving
    // send and receive slices.
    let mut per_track: BTreeMap<Track, Vec<(Cycle, Cycle, PortSpan)>> = BTreeMap::new();
    for (i, m) in msgs.iter().enumerate() {
        let ends = header.links[m.link];
        let tx = end_tracks(&ends[m.from.index()], m.link);
        let rx = end_tracks(&ends[m.from.other().index()], m.link);
        if let Some((out_t, _, _)) = tx {
            per_track.entry(out_t).or_default().push((
                m.start,
                m.end,
                PortSpan::Message { msg: i, rx: false },
            ));
        }
        if let Some((_, in_t, _)) = rx {
            per_track.entry(in_t).or_default().push((
                m.first_arrival,
                m.end,
                PortSpan::Message { msg: i, rx: true },
            ));
        }
    }
    for (l, d) in links.iter().enumerate() {
        let ends = header.links[l];
        if opts.words {
            for wd in &d.words {
                if let Some((out_t, _, _)) = end_tracks(&ends[wd.from.index()], l) {
                    per_track.entry(out_t).or_default().push((
                        wd.start,
                        wd.complete,
                        PortSpan::Word(wd.value),
                    ));
                }
            }
        }
        for h in &d.handovers {
            if let Some((out_t, _, _)) = end_tracks(&ends[h.to.index()], l) {
                per_track.entry(out_t).or_default().push((
                    h.granted,
                    h.complete,
                    PortSpan::Handover(*h),
                ));
            }
        }
    }
    // msg → (track, span) of its send [0] and receive [1] slices after nesting.
    type Placed = [Option<(Track, Cycle, Cycle)>; 2];
    let mut placed: BTreeMap<usize, Placed> = BTreeMap::new();
    for (track, spans) in per_track {
        for s in nest(spans) {
            let Span {
                start, end, kind, ..
            } = s;
            match kind {
                PortSpan::Message { msg, rx } => {
                    let m = &msgs[msg];
                    let mut args = Map::new();
                    if let Some(h) = m.header {
                        args.insert("destination".into(), json!(node_id_label(h.destination)));
                        args.insert("source".into(), json!(node_id_label(h.source)));
                        args.insert("type".into(), json!(format!("{:#x}", h.kind)));
                        args.insert("length".into(), json!(h.length));
                    }
                    args.insert("words".into(), json!(m.words));
                    args.insert("complete".into(), json!(m.complete));
                    let [a, b] = header.links[m.link];
                    let (from, to) = if m.from == End::A { (a, b) } else { (b, a) };
                    args.insert(
                        "link".into(),
                        json!(format!(
                            "{} {} → {}",
                            m.link,
                            end_label(&from),
                            end_label(&to)
                        )),
                    );
                    w.slice(
                        track,
                        &m.type_name(),
                        "message",
                        start,
                        end,
                        Value::Object(args),
                    )?;
                    placed.entry(msg).or_default()[rx as usize] = Some((track, start, end));
                }
                PortSpan::Word(v) => {
                    w.slice(
                        track,
                        &format!("{v:#010x}"),
                        "word",
                        start,
                        end,
                        json!({ "value": v }),
                    )?;
                }
                PortSpan::Handover(h) => {
                    w.slice(
                        track,
                        "token handover",
                        "token",
                        start,
                        end,
                        json!({ "requested": h.requested, "granted": h.granted, "complete": h.complete }),
                    )?;
                }
            }
            stats.slices += 1;
        }
    }
    for (id, (msg, sides)) in placed.iter().enumerate() {
        if let [Some(tx), Some(rx)] = sides {
            let name = msgs[*msg].type_name();
            w.flow(tx.0, "s", id as u64, &name, mid_ns(tx.1, tx.2))?;
            w.flow(rx.0, "f", id as u64, &name, mid_ns(rx.1, rx.2))?;
            stats.flows += 1;
        }
    }

    // FIFO levels.
    if opts.counters {
        for (l, d) in links.iter().enumerate() {
            let ends = header.links[l];
            // (cycle, order, end, which (0 in, 1 out), delta)
            let mut ch: Vec<(Cycle, u8, End, usize, i64)> = Vec::new();
            for &(c, e, delta) in &d.actions {
                ch.push((c, 0, e, if delta > 0 { 1 } else { 0 }, delta as i64));
            }
            for wd in &d.words {
                ch.push((wd.complete, 1, wd.from, 1, -1));
                ch.push((wd.complete, 1, wd.from.other(), 0, 1));
            }
            ch.sort_by_key(|&(c, o, e, ..)| (e, c, o));
            for e in [End::A, End::B] {
                let (pid, name) = match ends[e.index()] {
                    Attach::Node { node, port } => (node_pid(node), format!("port {port} FIFO")),
                    Attach::Device(dv) => (pc_pid, format!("dev{dv} link {l} FIFO")),
                    Attach::Absent => continue,
                };
                let mut lv = [0i64; 2];
                let mut i = 0;
                let mine: Vec<_> = ch.iter().filter(|x| x.2 == e).collect();
                if !mine.is_empty() {
                    w.counter(pid, &name, 0, 0, 0)?;
                    stats.counters += 1;
                }
                while i < mine.len() {
                    let c = mine[i].0;
                    while i < mine.len() && mine[i].0 == c {
                        lv[mine[i].3] += mine[i].4;
                        i += 1;
                    }
                    w.counter(pid, &name, c, lv[0].max(0), lv[1].max(0))?;
                    stats.counters += 1;
                }
            }
        }
    }

    let mut other = Map::new();
    other.insert("generator".into(), json!("ppds trace perfetto"));
    other.insert("seed".into(), json!(header.seed));
    other.insert("cycle_ns".into(), json!(NS_PER_CYCLE));
    let config: Map<String, Value> = header
        .config
        .iter()
        .map(|(k, v)| (k.clone(), json!(v)))
        .collect();
    other.insert("config".into(), Value::Object(config));
    stats.events = w.finish(Value::Object(other))?;
    Ok(stats)
}

/// Microseconds of `ns` nanoseconds, plus 0.25 ns against truncation.
fn us(ns: u64) -> f64 {
    (ns as f64 + 0.25) / 1000.0
}

fn cyc_ns(c: Cycle) -> u64 {
    c.saturating_mul(NS_PER_CYCLE)
}

fn mid_ns(start: Cycle, end: Cycle) -> u64 {
    let (s, e) = (cyc_ns(start), cyc_ns(end));
    s + (e - s) / 2
}

/// Writes trace events one by one into `{"traceEvents": [...], ...}`.
struct Emitter<W: Write> {
    out: W,
    n: u64,
}

impl<W: Write> Emitter<W> {
    fn new(mut out: W) -> std::io::Result<Self> {
        out.write_all(b"{\"displayTimeUnit\":\"ns\",\"traceEvents\":[\n")?;
        Ok(Emitter { out, n: 0 })
    }

    fn event(&mut self, v: Value) -> std::io::Result<()> {
        if self.n > 0 {
            self.out.write_all(b",\n")?;
        }
        serde_json::to_writer(&mut self.out, &v)?;
        self.n += 1;
        Ok(())
    }

    fn meta(&mut self, pid: u64, tid: Option<u64>, name: &str, args: Value) -> std::io::Result<()> {
        let mut v = json!({ "ph": "M", "pid": pid, "name": name, "args": args });
        if let Some(t) = tid {
            v["tid"] = json!(t);
        }
        self.event(v)
    }

    fn slice(
        &mut self,
        t: Track,
        name: &str,
        cat: &str,
        start: Cycle,
        end: Cycle,
        args: Value,
    ) -> std::io::Result<()> {
        let (s, e) = (cyc_ns(start), cyc_ns(end));
        self.event(json!({
            "ph": "X", "pid": t.0, "tid": t.1, "name": name, "cat": cat,
            "ts": us(s), "dur": us(e - s), "args": args,
        }))
    }

    fn instant(&mut self, t: Track, name: &str, c: Cycle, args: Value) -> std::io::Result<()> {
        self.event(json!({
            "ph": "i", "s": "t", "pid": t.0, "tid": t.1, "name": name, "cat": "firmware",
            "ts": us(cyc_ns(c)), "args": args,
        }))
    }

    fn flow(&mut self, t: Track, ph: &str, id: u64, name: &str, ns: u64) -> std::io::Result<()> {
        let mut v = json!({
            "ph": ph, "pid": t.0, "tid": t.1, "name": name, "cat": "message", "id": id, "ts": us(ns),
        });
        if ph == "f" {
            v["bp"] = json!("e");
        }
        self.event(v)
    }

    fn counter(
        &mut self,
        pid: u64,
        name: &str,
        c: Cycle,
        input: i64,
        output: i64,
    ) -> std::io::Result<()> {
        self.event(json!({
            "ph": "C", "pid": pid, "name": name, "ts": us(cyc_ns(c)),
            "args": { "in": input, "out": output },
        }))
    }

    fn finish(mut self, other: Value) -> std::io::Result<u64> {
        self.out.write_all(b"\n],\"otherData\":")?;
        serde_json::to_writer(&mut self.out, &other)?;
        self.out.write_all(b"}\n")?;
        self.out.flush()?;
        Ok(self.n)
    }
}
