//! `ppds trace vcd`: edge-level waveforms of the comm ports for GTKWave and Surfer.
//!
//! The trace holds what each end of each link *did* (FIFO writes, reads, halt bits, at
//! whole cycles) and the words and handovers that resulted. The edges of CREQ, CACK,
//! CSTRB, CRDY and the data lines are not in it: they come from the signal-level
//! reference model ([`SignalLink`]) re-run on the recorded actions, for the chosen links
//! and the chosen window only. A window late in a long run does not replay the run from
//! reset: the link is resumed at the latest *quiet* cycle at or before the window (no
//! word on the bus, no handover under way) from the state the recorded events give at
//! that cycle ([`SignalLink::resume`]). The words and handovers of the re-run are compared
//! with the recorded ones; the count of differences is written into the VCD's comments
//! and returned (0 for every run at the reference quantum).
//!
//! Those counts come before the value changes, so a window whose changes would take
//! more than [`STREAM_ABOVE_BYTES`] is re-run twice: first without edges for the counts,
//! then streaming its changes to the output a stretch of cycles at a time; a smaller one
//! is re-run once and its changes held until the head is written. The same bytes either
//! way (`docs/tracing.md`, "Memory").
//!
//! # What the file holds (timescale 1 ns; a cycle is 40 ns, a model tick 10 ns)
//! ```text
//! node<N>                         one scope per node with a chosen port
//!   port<P>                       one scope per chosen link end
//!     CREQ CACK CSTRB CRDY        the link's lines (1 = asserted), shared by both ends
//!     data [7:0]                  the eight data lines (x until a byte is driven)
//!     token                       1 while this end holds the token
//!     in_level [3:0]              words in this end's input FIFO (0–8)
//!     out_level [3:0]             words in this end's output FIFO (0–8)
//! device<D>                       a device (the PC's interface card) on a chosen link
//!   link<L>                       the same signals for the device's end
//! printer                         the PC's printer port, from the recorded bytes
//!   strobe busy to_board data [7:0]
//! ```

use super::{each_event, end_label, event_end, ExportError, TraceReader, NS_PER_CYCLE};
use c40_sim::commport::signal::{Edge, Line, QuietEnd, SignalLink, TICKS_PER_CYCLE};
use c40_sim::commport::{Action, End, LinkEvent, LinkTiming};
use c40_sim::interconnect::Attach;
use c40_sim::trace::{TraceEvent, TraceHeader};
use c40_sim::Cycle;
use std::collections::VecDeque;
use std::io::{Read, Seek, Write};
use vcd::{IdCode, ReferenceIndex, SimulationCommand, TimescaleUnit, Value, VarType};

/// Nanoseconds per model tick.
const NS_PER_TICK: u64 = NS_PER_CYCLE / TICKS_PER_CYCLE;

/// The longest stretch of cycles one link is re-run over (about 12 emulated hours): a
/// guard against windows no one could look at, and against overflow.
pub const MAX_REPLAY_CYCLES: Cycle = 1 << 40;

/// The longest word or handover time the model is run with.
pub const MAX_TIMING_CYCLES: Cycle = 1 << 16;

/// The latest cycle the model is run to (its ticks and the VCD's nanoseconds then fit in
/// 64 bits with room to spare).
pub const MAX_CYCLE: Cycle = 1 << 56;

/// Cycles replayed between two takes of the model's events when counting them.
const CHUNK_CYCLES: Cycle = 1 << 16;

/// Cycles all the links are re-run over before the changes up to there are written: the
/// VCD export holds one such stretch of changes, however long the window.
const STREAM_CYCLES: Cycle = 1 << 12;

/// Bytes of the window's value changes (estimated from its recorded words, handovers,
/// actions and printer bytes) above which the export streams them rather than holding
/// them: the memory the export takes for them at most, beside the recorded events.
pub const STREAM_ABOVE_BYTES: u64 = 64 << 20;

/// Bytes a held value change takes.
const CHANGE_BYTES: u64 = std::mem::size_of::<(u64, u64, usize, Val)>() as u64;

/// What to put into the VCD.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VcdOptions {
    /// Only these nodes' ports (`--nodes`); `None` for all.
    pub nodes: Option<Vec<usize>>,
    /// Only these port numbers (`--ports`); `None` for all.
    pub ports: Option<Vec<u8>>,
    /// First cycle of the window (`--from`).
    pub from: Cycle,
    /// Last cycle of the window (`--to`); `None` for the end of the trace.
    pub to: Option<Cycle>,
    /// Include the printer-port scope when the trace has printer-port bytes.
    pub printer: bool,
    /// Re-run every chosen link from reset instead of from its latest quiet cycle before
    /// the window (slower; the result is the same — a check of the resumption).
    pub from_reset: bool,
}

impl Default for VcdOptions {
    fn default() -> Self {
        VcdOptions {
            nodes: None,
            ports: None,
            from: 0,
            to: None,
            printer: true,
            from_reset: false,
        }
    }
}

/// What one link's re-run gave.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LinkStats {
    /// The link.
    pub link: usize,
    /// The cycle the model started from (0: reset).
    pub resumed_at: Cycle,
    /// The timing the model ran with (from the recorded words and handovers).
    pub timing: LinkTiming,
    /// Line changes written in the window.
    pub edges: u64,
    /// Words the re-run completed from `resumed_at` to the window's end.
    pub words: u64,
    /// Words and handovers of the re-run that differ from the recorded ones (or are
    /// missing from either).
    pub mismatches: u64,
}

/// What [`write_vcd`] wrote.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct VcdStats {
    /// The window, in cycles (inclusive).
    pub from: Cycle,
    /// The window's last cycle.
    pub to: Cycle,
    /// Each modelled link.
    pub links: Vec<LinkStats>,
    /// Printer-port bytes drawn.
    pub printer_bytes: u64,
}

/// Writes the VCD of the trace in `reader` to `out` (`ppds trace vcd`).
///
/// # Errors
/// An unreadable trace, a node the trace does not have or an empty list of nodes or
/// ports, a window that ends before it starts or is too long to model, a link whose
/// recorded timing the model cannot run (these name the file), or a failing `out`.
pub fn write_vcd<R: Read + Seek, W: Write>(
    reader: &mut TraceReader<R>,
    opts: &VcdOptions,
    out: W,
) -> Result<VcdStats, ExportError> {
    let name = reader.name().to_string();
    super::check_selection(
        &name,
        reader.header().nodes,
        "--nodes",
        opts.nodes.as_deref(),
        opts.ports.as_deref(),
    )?;
    super::check_window(&name, opts.from, opts.to)?;
    // What the window or the recorded timing makes impossible names the file.
    write_vcd_of(reader, opts, out, STREAM_ABOVE_BYTES).map_err(|e| match e {
        ExportError::Options(what) => ExportError::Options(format!("{name}: {what}")),
        e => e,
    })
}

/// [`write_vcd`], streaming whenever the window's changes would take more than
/// `stream_above` bytes (for tests: 0 always streams, `u64::MAX` never). The same bytes
/// either way.
#[doc(hidden)]
pub fn write_vcd_streaming_above<R: Read + Seek, W: Write>(
    reader: &mut TraceReader<R>,
    opts: &VcdOptions,
    out: W,
    stream_above: u64,
) -> Result<VcdStats, ExportError> {
    write_vcd_of(reader, opts, out, stream_above)
}

fn write_vcd_of<R: Read + Seek, W: Write>(
    reader: &mut TraceReader<R>,
    opts: &VcdOptions,
    out: W,
    stream_above: u64,
) -> Result<VcdStats, ExportError> {
    let header = reader.header().clone();
    let selected = |a: &Attach| match *a {
        Attach::Node { node, port } => {
            opts.nodes.as_ref().is_none_or(|n| n.contains(&node))
                && opts.ports.as_ref().is_none_or(|p| p.contains(&port))
        }
        _ => false,
    };
    let chosen: Vec<usize> = (0..header.links.len())
        .filter(|&l| header.links[l].iter().any(selected))
        .collect();
    let mut slot = vec![usize::MAX; header.links.len()];
    for (i, &l) in chosen.iter().enumerate() {
        slot[l] = i;
    }

    // Pass 1: the trace's end, each chosen link's timing, last activity and latest quiet
    // cycle at or before the window.
    let from = opts.from;
    let mut scans: Vec<Scan> = chosen.iter().map(|_| Scan::default()).collect();
    let mut trace_end = 0;
    let mut printer = Vec::new();
    each_event(reader, |e| {
        trace_end = trace_end.max(event_end(e));
        match *e {
            TraceEvent::Word { link, word } if slot[link] != usize::MAX => {
                let s = &mut scans[slot[link]];
                s.interval(word.start, word.complete, from);
                s.word_cycles.get_or_insert(word.complete - word.proceed);
                s.last = s.last.max(word.complete);
            }
            TraceEvent::Handover { link, handover } if slot[link] != usize::MAX => {
                let s = &mut scans[slot[link]];
                s.interval(handover.granted, handover.complete, from);
                s.handover_cycles
                    .get_or_insert(handover.complete - handover.granted);
                s.last = s.last.max(handover.complete);
            }
            TraceEvent::LinkAction { link, cycle, .. } if slot[link] != usize::MAX => {
                let s = &mut scans[slot[link]];
                s.last = s.last.max(cycle);
            }
            TraceEvent::PrinterByte {
                to_board,
                byte,
                start,
                end,
            } if opts.printer && end >= from => {
                printer.push((start, end, to_board, byte));
            }
            _ => {}
        }
    })?;
    // The window ends with the trace: the run moved nothing after its last event.
    let to = opts.to.unwrap_or(trace_end).min(trace_end.max(from));
    if to > MAX_CYCLE {
        return Err(ExportError::Options(format!(
            "cycle {to} is beyond the {MAX_CYCLE} cycles (about 91 emulated years) the signal-level model can date: choose a window with --from and --to"
        )));
    }
    if to < from {
        return Err(ExportError::Options(format!(
            "the window ends (cycle {to}) before it starts (cycle {from})"
        )));
    }
    let timings = chosen
        .iter()
        .zip(&scans)
        .map(|(&l, s)| link_timing(&header, l, s))
        .collect::<Result<Vec<_>, _>>()?;

    // Pass 2: each link's state at its quiet cycle and its actions from there on; links
    // whose state turns out inconsistent are done again from reset.
    let mut starts: Vec<Cycle> = scans
        .iter()
        .map(|s| if opts.from_reset { 0 } else { s.quiet(from) })
        .collect();
    let mut folds = fold_pass(reader, &slot, &starts, to)?;
    let redo: Vec<usize> = (0..chosen.len())
        .filter(|&i| starts[i] != 0 && !folds[i].consistent(&header.links[chosen[i]]))
        .collect();
    if !redo.is_empty() {
        for &i in &redo {
            starts[i] = 0;
        }
        let again = fold_pass(reader, &slot, &starts, to)?;
        for (i, f) in again.into_iter().enumerate() {
            if redo.contains(&i) {
                folds[i] = f;
            }
        }
    }

    // The vars: the shared lines of each link, then each shown end's own.
    let mut sheet = Sheet::default();
    let mut models = Vec::with_capacity(chosen.len());
    for &l in &chosen {
        let lines = [
            sheet.var(1, Val::Bit(0)),
            sheet.var(1, Val::Bit(0)),
            sheet.var(1, Val::Bit(0)),
            sheet.var(1, Val::Bit(0)),
            sheet.var(8, Val::Unknown),
        ];
        let ends = [End::A, End::B].map(|e| {
            let shown = match header.links[l][e.index()] {
                Attach::Node { .. } => selected(&header.links[l][e.index()]),
                Attach::Device(_) => true,
                Attach::Absent => false,
            };
            shown.then(|| EndVars {
                token: sheet.var(1, Val::Bit(0)),
                in_level: sheet.var(4, Val::Num(0)),
                out_level: sheet.var(4, Val::Num(0)),
            })
        });
        models.push(LinkVars {
            link: l,
            lines,
            ends,
        });
    }
    let printer_vars = (!printer.is_empty()).then(|| PrinterVars {
        strobe: sheet.var(1, Val::Bit(0)),
        busy: sheet.var(1, Val::Bit(0)),
        to_board: sheet.var(1, Val::Bit(0)),
        data: sheet.var(8, Val::Unknown),
    });

    let from_ns = from.saturating_mul(NS_PER_CYCLE);
    let end_ns = to.saturating_add(1).saturating_mul(NS_PER_CYCLE);
    let mut stats = VcdStats {
        from,
        to,
        links: Vec::new(),
        printer_bytes: 0,
    };
    for (m, f) in models.iter().zip(&folds) {
        check_replay_length(m.link, f.start, to)?;
    }
    if printer_vars.is_some() {
        printer.retain(|&(start, _, _, _)| start <= to);
        printer.sort_unstable();
        stats.printer_bytes = printer.len() as u64;
    }
    // The VCD's comments, which come before its changes, give each link's counts of the
    // re-run. A window with few changes is re-run once, its changes held until the counts
    // are written; one with more is re-run once without edges for the counts, then again
    // streaming its changes to the output (twice the model's time, a stretch's memory).
    let estimate: u64 = folds
        .iter()
        .map(|f| {
            let words = f
                .recorded
                .iter()
                .filter(|e| matches!(e, LinkEvent::Word(_)))
                .count() as u64;
            let handovers = f.recorded.len() as u64 - words;
            let actions = f.actions.iter().map(|a| a.len() as u64).sum::<u64>();
            words * 24 + handovers * 6 + actions
        })
        .sum::<u64>()
        .saturating_add(printer.len() as u64 * 6)
        .saturating_mul(CHANGE_BYTES);
    let stream_it = estimate > stream_above;
    let mut counters = vec![Counter::default(); models.len()];
    if stream_it {
        if super::progress_on() {
            eprintln!(
                "ppds: {}: counting the changes of {} links first (the VCD's head gives them), then writing",
                reader.name(),
                models.len()
            );
        }
        let tally = Tally::new(reader.name(), &folds, to);
        for counted in count_links(&models, &folds, &timings, &header, to, &tally) {
            stats.links.push(counted?);
        }
    }
    let mut stream = Stream::new(&sheet, from_ns, end_ns);
    let mut runs: Vec<Replay<'_>> = models
        .iter()
        .enumerate()
        .map(|(i, m)| Replay::new(m, &folds[i], timings[i], &header, true))
        .collect();
    for (r, m) in runs.iter().zip(&models) {
        r.initial(m, &header, &mut stream);
    }
    // The output, before (Err) and after (Ok) its head is written.
    let mut sink: Result<vcd::Writer<W>, W> = Err(out);
    if stream_it {
        if let Err(o) = sink {
            let (writer, defined) = write_head(o, &header, &stats, &models, &printer_vars, &sheet)?;
            stream.defined = defined;
            sink = Ok(writer);
        }
    }
    // Every link, a stretch of cycles at a time; the changes up to each stretch's end go
    // out as they come when streaming.
    let mut printed = 0;
    let mut next = runs.iter().map(|r| r.start).filter(|&s| s <= to).min();
    // The re-run is most of a long export's time (a 250 MB trace of two 640×480 frames:
    // 98 s for node 0's links): it says how far it has got, every PROGRESS_EVERY.
    let progress = super::progress_on();
    let mut shown = std::time::Instant::now();
    while let Some(t) = next {
        if progress && shown.elapsed() >= super::PROGRESS_EVERY {
            shown = std::time::Instant::now();
            eprintln!(
                "ppds: {}: VCD up to cycle {t} of {to} ({:.0} %)",
                reader.name(),
                100.0 * t.saturating_sub(from) as f64 / to.saturating_sub(from).max(1) as f64
            );
        }
        let stop = to.min(t.saturating_add(STREAM_CYCLES - 1));
        for ((r, m), c) in runs.iter_mut().zip(&models).zip(&mut counters) {
            if r.start <= stop {
                r.stream_through(m, stop, to, &mut stream, (!stream_it).then_some(c));
            }
        }
        if let Ok(w) = &mut sink {
            let limit = stop.saturating_add(1).saturating_mul(NS_PER_CYCLE);
            if let Some(p) = &printer_vars {
                printed = printer_changes(&printer, printed, limit, p, &mut stream);
            }
            stream.flush(w, limit)?;
        }
        next = (stop < to).then_some(stop + 1);
    }
    let mut w = match sink {
        Ok(w) => w,
        Err(out) => {
            stats.links = models
                .iter()
                .zip(&folds)
                .zip(&timings)
                .zip(&counters)
                .map(|(((m, f), &t), c)| c.stats(m.link, f, t, to))
                .collect();
            let (writer, defined) =
                write_head(out, &header, &stats, &models, &printer_vars, &sheet)?;
            stream.defined = defined;
            writer
        }
    };
    if let Some(p) = &printer_vars {
        printer_changes(&printer, printed, u64::MAX, p, &mut stream);
    }
    let written = stream.finish(&mut w)?;
    for (s, n) in stats.links.iter_mut().zip(written.per_link(&models)) {
        s.edges = n;
    }
    w.flush()?;
    Ok(stats)
}

/// Writes the VCD's head: version, comments (the run, each link's re-run), timescale and
/// scopes. Returns the writer and which vars it defined.
fn write_head<W: Write>(
    out: W,
    header: &TraceHeader,
    stats: &VcdStats,
    models: &[LinkVars],
    printer_vars: &Option<PrinterVars>,
    sheet: &Sheet,
) -> std::io::Result<(vcd::Writer<W>, Vec<bool>)> {
    let (from, to) = (stats.from, stats.to);
    let mut w = vcd::Writer::new(out);
    w.version(concat!("ppds trace vcd ", env!("CARGO_PKG_VERSION")))?;
    w.comment(&format!(
        "seed {}; window cycles {from}..={to}; 1 cycle = {NS_PER_CYCLE} ns; CREQ/CACK/CSTRB/CRDY/data from the signal-level link model re-run on the recorded port actions",
        header.seed
    ))?;
    for (k, v) in &header.config {
        w.comment(&format!("config {k} = {v}"))?;
    }
    for s in &stats.links {
        let [a, b] = header.links[s.link];
        w.comment(&format!(
            "link {} ({} <-> {}): {}; word {} cycles, handover {} cycles; {} words re-run, {} differ from the recording",
            s.link,
            end_label(&a),
            end_label(&b),
            if s.resumed_at == 0 { "modelled from reset".to_string() } else { format!("resumed at quiet cycle {}", s.resumed_at) },
            s.timing.word_cycles,
            s.timing.handover_cycles,
            s.words,
            s.mismatches
        ))?;
    }
    w.timescale(1, TimescaleUnit::NS)?;
    let defined = define_scopes(&mut w, header, models, printer_vars, sheet)?;
    w.enddefinitions()?;
    Ok((w, defined))
}

/// Adds the changes of the printer-port bytes from `at` on that start before `limit_ns`
/// (strobe, busy, direction and data); returns the first byte not added.
fn printer_changes(
    printer: &[(Cycle, Cycle, bool, u8)],
    mut at: usize,
    limit_ns: u64,
    p: &PrinterVars,
    stream: &mut Stream,
) -> usize {
    while let Some(&(start, end, to_board, byte)) = printer.get(at) {
        let s = start.saturating_mul(NS_PER_CYCLE);
        if s >= limit_ns {
            break;
        }
        let e = end.saturating_mul(NS_PER_CYCLE).max(s.saturating_add(20));
        let pulse = ((e - s) / 2).clamp(10, 1000);
        stream.change(s, p.data, Val::Num(byte as u32));
        stream.change(s, p.to_board, Val::Bit(to_board as u8));
        stream.change(s, p.strobe, Val::Bit(1));
        stream.change(s, p.busy, Val::Bit(1));
        stream.change(s.saturating_add(pulse), p.strobe, Val::Bit(0));
        stream.change(e, p.busy, Val::Bit(0));
        at += 1;
    }
    at
}

// ---- pass 1: the quiet cycle ------------------------------------------------------------

#[derive(Clone, Debug, Default)]
struct Scan {
    /// Latest end of a bus interval that started before the window.
    covered_to: Cycle,
    /// Latest uncovered cycle found before the last interval.
    best: Cycle,
    word_cycles: Option<Cycle>,
    handover_cycles: Option<Cycle>,
    /// Latest time of the link's activity.
    last: Cycle,
}

impl Scan {
    /// A bus interval: a word occupies the bus at cycles `start+1 ..= complete` as seen
    /// before each cycle's first tick; a handover at `granted+1 ..= complete`.
    fn interval(&mut self, s: Cycle, e: Cycle, from: Cycle) {
        if s >= from {
            return;
        }
        if s > self.covered_to {
            self.best = self.best.max(s);
        }
        self.covered_to = self.covered_to.max(e);
    }

    fn quiet(&self, from: Cycle) -> Cycle {
        if from > self.covered_to {
            from
        } else {
            self.best
        }
    }
}

fn link_timing(header: &TraceHeader, l: usize, s: &Scan) -> Result<LinkTiming, ExportError> {
    let config = |k: &str| {
        header
            .config
            .iter()
            .find(|(key, _)| key == k)
            .and_then(|(_, v)| v.trim().parse().ok())
    };
    let d = LinkTiming::default();
    let t = LinkTiming {
        word_cycles: s
            .word_cycles
            .or_else(|| config("link.word_cycles"))
            .unwrap_or(d.word_cycles),
        handover_cycles: s
            .handover_cycles
            .or_else(|| config("link.handover_cycles"))
            .unwrap_or(d.handover_cycles),
    };
    t.validate().map_err(|e| {
        ExportError::Options(format!(
            "link {l}: the recorded timing cannot be modelled: {e}"
        ))
    })?;
    if t.word_cycles > MAX_TIMING_CYCLES || t.handover_cycles > MAX_TIMING_CYCLES {
        return Err(ExportError::Options(format!(
            "link {l}: the recorded timing (word {} cycles, handover {} cycles) is beyond the {MAX_TIMING_CYCLES} cycles the model runs",
            t.word_cycles, t.handover_cycles
        )));
    }
    Ok(t)
}

// ---- pass 2: the state at the quiet cycle ------------------------------------------------

#[derive(Clone, Debug, Default)]
struct Fold {
    start: Cycle,
    out: [VecDeque<u32>; 2],
    out_pops: [u64; 2],
    inp: [VecDeque<u32>; 2],
    in_pops: [u64; 2],
    halts: [(bool, bool); 2],
    owner: Option<(Cycle, End)>,
    last_word: Option<(Cycle, u32)>,
    /// A word or handover under way at `start`.
    covered: bool,
    /// A recorded word or handover starts at or after `start`.
    later_bus: bool,
    /// Actions at `start ..= to`, per end.
    actions: [Vec<(Cycle, Action)>; 2],
    /// The recorded words and handovers that complete at `start ..= to`.
    recorded: Vec<LinkEvent>,
}

impl Fold {
    fn settle(&mut self) {
        for e in 0..2 {
            while self.out_pops[e] > 0 && self.out[e].pop_front().is_some() {
                self.out_pops[e] -= 1;
            }
            while self.in_pops[e] > 0 && self.inp[e].pop_front().is_some() {
                self.in_pops[e] -= 1;
            }
        }
    }

    fn owner(&self) -> End {
        self.owner.map_or(End::A, |(_, e)| e)
    }

    /// Whether the state is one the model can resume from.
    fn consistent(&self, ends: &[Attach; 2]) -> bool {
        if self.covered || self.out_pops.iter().chain(&self.in_pops).any(|&p| p > 0) {
            return false;
        }
        let sendable = |e: End| {
            ends[e.index()] != Attach::Absent
                && !self.halts[e.index()].1
                && !self.out[e.index()].is_empty()
        };
        let owner = self.owner();
        // A word on the bus stays at the head of its sender's output FIFO until it
        // completes; one that never completes in the recording has no event, but then no
        // later word or handover does either.
        if ends[owner.index()] != Attach::Absent
            && !self.out[owner.index()].is_empty()
            && !self.later_bus
        {
            return false;
        }
        // A present owner with a word it may send would have put it on the bus (a word the
        // recording ends before completing: no event shows it), and one with a pending
        // request would have granted it already.
        ends[owner.index()] == Attach::Absent || !(sendable(owner) || sendable(owner.other()))
    }

    fn creq_since(&self, ends: &[Attach; 2]) -> Option<Cycle> {
        let req = self.owner().other();
        let sendable = ends[req.index()] != Attach::Absent
            && !self.halts[req.index()].1
            && !self.out[req.index()].is_empty();
        (sendable && self.start > 0).then(|| self.start - 1)
    }
}

fn fold_pass<R: Read + Seek>(
    reader: &mut TraceReader<R>,
    slot: &[usize],
    starts: &[Cycle],
    to: Cycle,
) -> Result<Vec<Fold>, ExportError> {
    let mut folds: Vec<Fold> = starts
        .iter()
        .map(|&s| Fold {
            start: s,
            ..Fold::default()
        })
        .collect();
    each_event(reader, |e| match *e {
        TraceEvent::LinkAction {
            link,
            end,
            cycle,
            action,
        } if slot[link] != usize::MAX => {
            let f = &mut folds[slot[link]];
            let i = end.index();
            if cycle < f.start {
                match action {
                    Action::Write(v) => f.out[i].push_back(v),
                    Action::Read => f.in_pops[i] += 1,
                    Action::Halt { input, output } => f.halts[i] = (input, output),
                }
                f.settle();
            } else if cycle <= to {
                f.actions[i].push((cycle, action));
            }
        }
        TraceEvent::Word { link, word } if slot[link] != usize::MAX => {
            let f = &mut folds[slot[link]];
            if word.complete < f.start {
                f.out_pops[word.from.index()] += 1;
                f.inp[word.from.other().index()].push_back(word.value);
                f.settle();
                if f.last_word.is_none_or(|(c, _)| word.complete >= c) {
                    f.last_word = Some((word.complete, word.value));
                }
            } else {
                if word.start < f.start {
                    f.covered = true;
                } else {
                    f.later_bus = true;
                }
                if word.complete <= to {
                    f.recorded.push(LinkEvent::Word(word));
                }
            }
        }
        TraceEvent::Handover { link, handover } if slot[link] != usize::MAX => {
            let f = &mut folds[slot[link]];
            if handover.complete < f.start {
                if f.owner.is_none_or(|(c, _)| handover.complete >= c) {
                    f.owner = Some((handover.complete, handover.to));
                }
            } else {
                if handover.granted < f.start {
                    f.covered = true;
                } else {
                    f.later_bus = true;
                }
                if handover.complete <= to {
                    f.recorded.push(LinkEvent::Handover(handover));
                }
            }
        }
        _ => {}
    })?;
    for f in &mut folds {
        for a in &mut f.actions {
            a.sort_by_key(|&(c, _)| c);
        }
    }
    Ok(folds)
}

// ---- the re-run -------------------------------------------------------------------------

struct EndVars {
    token: usize,
    in_level: usize,
    out_level: usize,
}

struct LinkVars {
    link: usize,
    /// CREQ, CACK, CSTRB, CRDY, data.
    lines: [usize; 5],
    ends: [Option<EndVars>; 2],
}

struct PrinterVars {
    strobe: usize,
    busy: usize,
    to_board: usize,
    data: usize,
}

/// One link's signal-level re-run from its fold's start cycle: the model, fed the
/// recorded actions a stretch at a time.
struct Replay<'f> {
    link: SignalLink,
    fold: &'f Fold,
    start: Cycle,
    /// The next action of each end to submit.
    next_action: [usize; 2],
    /// Words in each end's [input, output] FIFO, as drawn so far.
    level: [[i64; 2]; 2],
}

impl<'f> Replay<'f> {
    fn new(
        m: &LinkVars,
        f: &'f Fold,
        timing: LinkTiming,
        header: &TraceHeader,
        edges: bool,
    ) -> Replay<'f> {
        let ends = header.links[m.link];
        let start = f.start;
        let link = if start == 0 {
            let mut l = SignalLink::new(timing, edges);
            for e in [End::A, End::B] {
                if ends[e.index()] == Attach::Absent {
                    l.set_absent(e);
                }
            }
            l
        } else {
            let q = [End::A, End::B].map(|e| QuietEnd {
                output: f.out[e.index()].iter().copied().collect(),
                input: f.inp[e.index()].iter().copied().collect(),
                input_halted: f.halts[e.index()].0,
                output_halted: f.halts[e.index()].1,
                absent: ends[e.index()] == Attach::Absent,
            });
            SignalLink::resume(timing, edges, start, f.owner(), q, f.creq_since(&ends))
        };
        let level = [End::A, End::B]
            .map(|e| [f.inp[e.index()].len() as i64, f.out[e.index()].len() as i64]);
        Replay {
            link,
            fold: f,
            start,
            next_action: [0; 2],
            level,
        }
    }

    /// The state at the start: lines, levels, token.
    fn initial(&self, m: &LinkVars, header: &TraceHeader, stream: &mut Stream) {
        let f = self.fold;
        let ends = header.links[m.link];
        let at = self.start.saturating_mul(NS_PER_CYCLE);
        let creq = f.creq_since(&ends).is_some() as u8;
        stream.change(at, m.lines[0], Val::Bit(creq));
        for v in &m.lines[1..4] {
            stream.change(at, *v, Val::Bit(0));
        }
        stream.change(
            at,
            m.lines[4],
            f.last_word.map_or(Val::Unknown, |(_, w)| Val::Num(w >> 24)),
        );
        let owner = f.owner();
        for e in [End::A, End::B] {
            if let Some(v) = &m.ends[e.index()] {
                let l = self.level[e.index()];
                stream.change(at, v.token, Val::Bit((owner == e) as u8));
                stream.change(at, v.in_level, Val::level(l[0]));
                stream.change(at, v.out_level, Val::level(l[1]));
            }
        }
    }

    /// Submits the actions at cycles up to `stop` (and `run_to`), each through
    /// `on_action`, steps the model through `stop` and returns its new events.
    fn step(
        &mut self,
        stop: Cycle,
        run_to: Cycle,
        mut on_action: impl FnMut(Cycle, End, Action),
    ) -> Vec<LinkEvent> {
        for e in [End::A, End::B] {
            let actions = &self.fold.actions[e.index()];
            let next = &mut self.next_action[e.index()];
            while let Some(&(c, a)) = actions.get(*next) {
                if c > stop || c > run_to {
                    break;
                }
                on_action(c, e, a);
                self.link.submit(e, c, a);
                *next += 1;
            }
        }
        self.link.process_through(stop);
        self.link.take_events()
    }

    /// Steps through `stop`, adding the line, level and token changes to `stream`.
    fn stream_through(
        &mut self,
        m: &LinkVars,
        stop: Cycle,
        run_to: Cycle,
        stream: &mut Stream,
        counter: Option<&mut Counter>,
    ) {
        // Level changes from the actions (at their cycle, before the link reacts), then
        // from the words.
        let mut level_changes: Vec<(Cycle, u8, End, usize, i64)> = Vec::new();
        let events = self.step(stop, run_to, |c, e, a| match a {
            Action::Write(_) => level_changes.push((c, 0, e, 1, 1)),
            Action::Read => level_changes.push((c, 0, e, 0, -1)),
            Action::Halt { .. } => {}
        });
        for Edge {
            tick, line, value, ..
        } in self.link.take_edges()
        {
            let v = match line {
                Line::Creq => (m.lines[0], Val::Bit(value)),
                Line::Cack => (m.lines[1], Val::Bit(value)),
                Line::Cstrb => (m.lines[2], Val::Bit(value)),
                Line::Crdy => (m.lines[3], Val::Bit(value)),
                Line::Data => (m.lines[4], Val::Num(value as u32)),
            };
            stream.change(tick.saturating_mul(NS_PER_TICK), v.0, v.1);
        }
        if let Some(c) = counter {
            for ev in &events {
                c.see(ev, self.fold, run_to);
            }
        }
        let mut token_changes: Vec<(Cycle, End)> = Vec::new();
        for ev in events {
            match ev {
                LinkEvent::Word(w) => {
                    level_changes.push((w.complete, 1, w.from, 1, -1));
                    level_changes.push((w.complete, 1, w.from.other(), 0, 1));
                }
                // A handover is reported when it is granted; its token changes hands
                // later, possibly after `stop`: the stream keeps it until then.
                LinkEvent::Handover(h) => token_changes.push((h.complete, h.to)),
            }
        }
        level_changes.sort_by_key(|&(c, order, ..)| (c, order));
        for (c, _, e, which, d) in level_changes {
            let l = &mut self.level[e.index()][which];
            *l += d;
            if let Some(v) = &m.ends[e.index()] {
                let var = if which == 0 { v.in_level } else { v.out_level };
                stream.change(c.saturating_mul(NS_PER_CYCLE), var, Val::level(*l));
            }
        }
        for (c, to) in token_changes {
            for e in [End::A, End::B] {
                if let Some(v) = &m.ends[e.index()] {
                    stream.change(
                        c.saturating_mul(NS_PER_CYCLE),
                        v.token,
                        Val::Bit((e == to) as u8),
                    );
                }
            }
        }
    }
}

/// How far the counting re-runs have got, shown every `PROGRESS_EVERY` when the export
/// shows progress: the cycles re-run over all links against those to re-run.
struct Tally<'a> {
    name: &'a str,
    total: u64,
    done: std::sync::atomic::AtomicU64,
    shown: std::sync::Mutex<std::time::Instant>,
    on: bool,
}

impl<'a> Tally<'a> {
    fn new(name: &'a str, folds: &[Fold], run_to: Cycle) -> Tally<'a> {
        Tally {
            name,
            total: folds
                .iter()
                .map(|f| run_to.saturating_sub(f.start) + 1)
                .sum(),
            done: std::sync::atomic::AtomicU64::new(0),
            shown: std::sync::Mutex::new(std::time::Instant::now()),
            on: super::progress_on(),
        }
    }

    /// `cycles` more re-run (on any thread).
    fn add(&self, cycles: u64) {
        let done = self
            .done
            .fetch_add(cycles, std::sync::atomic::Ordering::Relaxed)
            + cycles;
        if !self.on {
            return;
        }
        // Only one thread prints; one that finds the lock taken goes on.
        if let Ok(mut shown) = self.shown.try_lock() {
            if shown.elapsed() >= super::PROGRESS_EVERY {
                *shown = std::time::Instant::now();
                eprintln!(
                    "ppds: {}: counted {:.0} % of the links' cycles",
                    self.name,
                    100.0 * done as f64 / self.total.max(1) as f64
                );
            }
        }
    }
}

/// [`rerun_counts`] of every link, in link order, on as many threads as the machine has
/// cores (the links are independent; the results do not depend on the threads).
fn count_links(
    models: &[LinkVars],
    folds: &[Fold],
    timings: &[LinkTiming],
    header: &TraceHeader,
    run_to: Cycle,
    tally: &Tally<'_>,
) -> Vec<Result<LinkStats, ExportError>> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(models.len());
    let count = |i: usize| rerun_counts(&models[i], &folds[i], timings[i], header, run_to, tally);
    if threads <= 1 {
        return (0..models.len()).map(count).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut done: Vec<(usize, Result<LinkStats, ExportError>)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= models.len() {
                            break mine;
                        }
                        mine.push((i, count(i)));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    done.sort_by_key(|d| d.0);
    done.into_iter().map(|d| d.1).collect()
}

/// Refuses to re-run a link over more than [`MAX_REPLAY_CYCLES`].
fn check_replay_length(link: usize, start: Cycle, run_to: Cycle) -> Result<(), ExportError> {
    if run_to >= start && run_to - start > MAX_REPLAY_CYCLES {
        return Err(ExportError::Options(format!(
            "link {link}: cycles {start} to {run_to} are too many to model edge by edge (more than {MAX_REPLAY_CYCLES}): choose a window with --from and --to"
        )));
    }
    Ok(())
}

/// The re-run's events that complete by the window's end, position by position against
/// the recorded ones.
#[derive(Clone, Copy, Debug, Default)]
struct Counter {
    rerun: usize,
    same: usize,
    words: u64,
}

impl Counter {
    fn see(&mut self, ev: &LinkEvent, f: &Fold, run_to: Cycle) {
        if complete_of(ev) > run_to {
            return;
        }
        if f.recorded.get(self.rerun) == Some(ev) {
            self.same += 1;
        }
        self.rerun += 1;
        self.words += matches!(ev, LinkEvent::Word(_)) as u64;
    }

    fn stats(&self, link: usize, f: &Fold, timing: LinkTiming, run_to: Cycle) -> LinkStats {
        let recorded = f
            .recorded
            .iter()
            .filter(|e| complete_of(e) <= run_to)
            .count();
        LinkStats {
            link,
            resumed_at: f.start,
            timing,
            edges: 0,
            words: self.words,
            mismatches: (self.rerun.max(recorded) - self.same) as u64,
        }
    }
}

/// Re-runs one link from its fold's start to `run_to` without its edges, and compares
/// its words and handovers with the recorded ones.
fn rerun_counts(
    m: &LinkVars,
    f: &Fold,
    timing: LinkTiming,
    header: &TraceHeader,
    run_to: Cycle,
    tally: &Tally<'_>,
) -> Result<LinkStats, ExportError> {
    let start = f.start;
    check_replay_length(m.link, start, run_to)?;
    let mut r = Replay::new(m, f, timing, header, false);
    let mut c = Counter::default();
    let mut t = start;
    if run_to >= start {
        loop {
            let stop = run_to.min(t.saturating_add(CHUNK_CYCLES - 1));
            for ev in r.step(stop, run_to, |_, _, _| {}) {
                c.see(&ev, f, run_to);
            }
            tally.add(stop - t + 1);
            if stop >= run_to {
                break;
            }
            t = stop + 1;
        }
    }
    Ok(c.stats(m.link, f, timing, run_to))
}

fn complete_of(e: &LinkEvent) -> Cycle {
    match e {
        LinkEvent::Word(w) => w.complete,
        LinkEvent::Handover(h) => h.complete,
    }
}

// ---- the vars and their changes ----------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Val {
    Bit(u8),
    Num(u32),
    Unknown,
}

impl Val {
    fn level(n: i64) -> Val {
        Val::Num(n.clamp(0, 15) as u32)
    }
}

/// The vars: width and initial value of each.
#[derive(Default)]
struct Sheet {
    vars: Vec<(u32, Val)>,
}

struct Written {
    per_var: Vec<u64>,
}

impl Written {
    /// Line changes written per link (its shared lines only).
    fn per_link(&self, models: &[LinkVars]) -> Vec<u64> {
        models
            .iter()
            .map(|m| m.lines.iter().map(|&v| self.per_var[v]).sum())
            .collect()
    }
}

impl Sheet {
    fn var(&mut self, width: u32, init: Val) -> usize {
        self.vars.push((width, init));
        self.vars.len() - 1
    }
}

/// The value changes on their way to the VCD. Changes come in any order, each with a
/// sequence number; [`Stream::flush`] writes those before a time no later change can
/// precede, in time order: the changes up to the window's start folded into the initial
/// values (dumped at its start), then at each later time one value per var (the last
/// change to it there), only real changes, up to `end_ns`.
struct Stream {
    widths: Vec<u32>,
    /// Which vars the head defined (set once it is written).
    defined: Vec<bool>,
    cur: Vec<Val>,
    per_var: Vec<u64>,
    /// (ns, sequence, var, value).
    pending: Vec<(u64, u64, usize, Val)>,
    seq: u64,
    from_ns: u64,
    end_ns: u64,
    dumped: bool,
    group: Vec<(usize, Val)>,
}

impl Stream {
    fn new(sheet: &Sheet, from_ns: u64, end_ns: u64) -> Stream {
        Stream {
            defined: vec![false; sheet.vars.len()],
            widths: sheet.vars.iter().map(|v| v.0).collect(),
            cur: sheet.vars.iter().map(|v| v.1).collect(),
            per_var: vec![0; sheet.vars.len()],
            pending: Vec::new(),
            seq: 0,
            from_ns,
            end_ns,
            dumped: false,
            group: Vec::new(),
        }
    }

    fn change(&mut self, ns: u64, var: usize, v: Val) {
        self.pending.push((ns, self.seq, var, v));
        self.seq += 1;
    }

    /// Writes every change before `limit_ns`: the caller promises no change added later
    /// is before it.
    fn flush<W: Write>(&mut self, w: &mut vcd::Writer<W>, limit_ns: u64) -> std::io::Result<()> {
        self.pending
            .sort_unstable_by_key(|&(ns, seq, _, _)| (ns, seq));
        let n = self.pending.partition_point(|c| c.0 < limit_ns);
        let mut i = 0;
        // Changes up to the window's start (inclusive) belong to its initial values.
        while i < n && self.pending[i].0 <= self.from_ns {
            let (_, _, var, v) = self.pending[i];
            self.cur[var] = v;
            i += 1;
        }
        if !self.dumped && limit_ns > self.from_ns {
            self.dumped = true;
            w.timestamp(self.from_ns)?;
            w.begin(SimulationCommand::Dumpvars)?;
            for (var, v) in self.cur.iter().enumerate() {
                if self.defined[var] {
                    put(w, var_id(var), self.widths[var], *v)?;
                }
            }
            w.end()?;
        }
        while i < n {
            let ns = self.pending[i].0;
            if ns >= self.end_ns {
                break;
            }
            self.group.clear();
            while i < n && self.pending[i].0 == ns {
                let (_, _, var, v) = self.pending[i];
                match self.group.iter_mut().find(|g| g.0 == var) {
                    Some(g) => g.1 = v,
                    None => self.group.push((var, v)),
                }
                i += 1;
            }
            let (cur, defined) = (&self.cur, &self.defined);
            self.group.retain(|&(var, v)| cur[var] != v && defined[var]);
            if self.group.is_empty() {
                continue;
            }
            self.group.sort_by_key(|g| g.0);
            w.timestamp(ns)?;
            for &(var, v) in &self.group {
                self.cur[var] = v;
                self.per_var[var] += 1;
                put(w, var_id(var), self.widths[var], v)?;
            }
        }
        self.pending.drain(..n);
        Ok(())
    }

    /// Writes the rest (up to `end_ns`) and the closing timestamp.
    fn finish<W: Write>(mut self, w: &mut vcd::Writer<W>) -> std::io::Result<Written> {
        self.flush(w, u64::MAX)?;
        w.timestamp(self.end_ns.max(self.from_ns))?;
        Ok(Written {
            per_var: self.per_var,
        })
    }
}

fn put<W: Write>(w: &mut vcd::Writer<W>, id: IdCode, width: u32, v: Val) -> std::io::Result<()> {
    if width == 1 {
        return w.change_scalar(
            id,
            match v {
                Val::Bit(0) | Val::Num(0) => Value::V0,
                Val::Unknown => Value::X,
                _ => Value::V1,
            },
        );
    }
    let bits: Vec<Value> = (0..width)
        .rev()
        .map(|i| match v {
            Val::Unknown => Value::X,
            Val::Bit(b) => bit(b as u32, i),
            Val::Num(n) => bit(n, i),
        })
        .collect();
    w.change_vector(id, bits)
}

fn bit(n: u32, i: u32) -> Value {
    if i < 32 && (n >> i) & 1 != 0 {
        Value::V1
    } else {
        Value::V0
    }
}

fn define_scopes<W: Write>(
    w: &mut vcd::Writer<W>,
    header: &TraceHeader,
    models: &[LinkVars],
    printer: &Option<PrinterVars>,
    sheet: &Sheet,
) -> std::io::Result<Vec<bool>> {
    // A var's id is its index: the lines a link's two ends share are one var, one id.
    let mut defined = vec![false; sheet.vars.len()];
    let mut def = |w: &mut vcd::Writer<W>, var: usize, name: &str| -> std::io::Result<()> {
        defined[var] = true;
        let width = sheet.vars[var].0;
        let index = (width > 1).then(|| ReferenceIndex::Range(width as i32 - 1, 0));
        w.var_def(VarType::Wire, width, var_id(var), name, index)
    };
    // Every shown end, grouped by node (then devices), in port order.
    let mut shown: Vec<(u8, usize, u8, usize, End)> = Vec::new(); // (0 node/1 device, id, port, model, end)
    for (mi, m) in models.iter().enumerate() {
        for e in [End::A, End::B] {
            if m.ends[e.index()].is_none() {
                continue;
            }
            match header.links[m.link][e.index()] {
                Attach::Node { node, port } => shown.push((0, node, port, mi, e)),
                Attach::Device(d) => shown.push((1, d, 0, mi, e)),
                Attach::Absent => {}
            }
        }
    }
    shown.sort_by_key(|&(k, id, port, mi, e)| (k, id, port, models[mi].link, e));
    let mut i = 0;
    while i < shown.len() {
        let (k, id, ..) = shown[i];
        w.add_module(&if k == 0 {
            format!("node{id}")
        } else {
            format!("device{id}")
        })?;
        while i < shown.len() && shown[i].0 == k && shown[i].1 == id {
            let (_, _, port, mi, e) = shown[i];
            let m = &models[mi];
            w.add_module(&if k == 0 {
                format!("port{port}")
            } else {
                format!("link{}", m.link)
            })?;
            for (var, name) in m
                .lines
                .iter()
                .zip(["CREQ", "CACK", "CSTRB", "CRDY", "data"])
            {
                def(w, *var, name)?;
            }
            if let Some(v) = &m.ends[e.index()] {
                def(w, v.token, "token")?;
                def(w, v.in_level, "in_level")?;
                def(w, v.out_level, "out_level")?;
            }
            w.upscope()?;
            i += 1;
        }
        w.upscope()?;
    }
    if let Some(p) = printer {
        w.add_module("printer")?;
        def(w, p.strobe, "strobe")?;
        def(w, p.busy, "busy")?;
        def(w, p.to_board, "to_board")?;
        def(w, p.data, "data")?;
        w.upscope()?;
    }
    Ok(defined)
}

fn var_id(var: usize) -> IdCode {
    IdCode::from(var as u64)
}
