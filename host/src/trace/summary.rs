//! `ppds trace summary`: what crossed each link, what the messages were, and how each
//! node spent its time, as plain-text tables.
//!
//! * **Links**, per direction: words, bytes (4 a word), busy share (Σ over its words of
//!   complete − start, over the trace's length), token handovers to the sending end, and
//!   stall cycles (Σ proceed − start: cycles byte 0 waited for a full or halted receiver).
//! * **Message types**: messages, their words, and their share of link time (their words'
//!   busy cycles over those of every word on every link). `?` is a message cut off
//!   before its header was complete.
//! * **Nodes**: from cycle 0 to the node's end (its firmware returning, else the trace's
//!   end): compute, idle (IDLE), waiting on an input or output FIFO, and in interrupt
//!   handlers (waits inside a handler count as handler time). Each with its share.

use super::messages::Assembler;
use super::timeline::{cpu_spans, cpu_totals};
use super::{describe, each_event, end_label, event_end, type_label, ExportError, TraceReader};
use c40_sim::trace::{TraceEvent, WaitKind};
use c40_sim::Cycle;
use std::collections::BTreeMap;
use std::io::{Read, Seek, Write};

#[derive(Clone, Copy, Default)]
struct Dir {
    words: u64,
    busy: Cycle,
    stall: Cycle,
    handovers: u64,
}

#[derive(Clone, Copy, Default)]
struct TypeRow {
    count: u64,
    words: u64,
    busy: Cycle,
}

/// Writes the summary of the trace in `reader` to `out` (`ppds trace summary`).
///
/// # Errors
/// An unreadable trace or a failing `out`.
pub fn write_summary<R: Read + Seek, W: Write>(
    reader: &mut TraceReader<R>,
    mut out: W,
) -> Result<(), ExportError> {
    let header = reader.header().clone();
    let mut dirs = vec![[Dir::default(); 2]; header.links.len()];
    let mut types: BTreeMap<Option<u32>, TypeRow> = BTreeMap::new();
    let mut asm = Assembler::new(header.links.len());
    let mut waits: Vec<Vec<(Cycle, Cycle, WaitKind)>> = vec![Vec::new(); header.nodes];
    let mut irqs: Vec<Vec<(Cycle, Cycle, u32)>> = vec![Vec::new(); header.nodes];
    let mut finished: Vec<Option<Cycle>> = vec![None; header.nodes];
    let mut trace_end = 0;
    let add_msg = |types: &mut BTreeMap<Option<u32>, TypeRow>, m: super::messages::Message| {
        let r = types.entry(m.header.map(|h| h.kind)).or_default();
        r.count += 1;
        r.words += m.words;
        r.busy = r.busy.saturating_add(m.busy);
    };
    let events = each_event(reader, |e| {
        trace_end = trace_end.max(event_end(e));
        match *e {
            TraceEvent::Word { link, word } => {
                let d = &mut dirs[link][word.from.index()];
                d.words += 1;
                d.busy = d
                    .busy
                    .saturating_add(word.complete.saturating_sub(word.start));
                d.stall = d
                    .stall
                    .saturating_add(word.proceed.saturating_sub(word.start));
                if let Some(m) = asm.word(link, &word) {
                    add_msg(&mut types, m);
                }
            }
            TraceEvent::Handover { link, handover } => {
                dirs[link][handover.to.index()].handovers += 1
            }
            TraceEvent::Wait {
                node,
                kind,
                since,
                until,
            } => waits[node].push((since, until, kind)),
            TraceEvent::Interrupt {
                node,
                vector,
                start,
                end,
            } => irqs[node].push((start, end, vector)),
            TraceEvent::Finished { node, cycle } => finished[node] = Some(cycle),
            _ => {}
        }
    })?;
    for m in asm.finish() {
        add_msg(&mut types, m);
    }

    writeln!(out, "trace: {}", describe(&header, events, trace_end))?;
    if !header.config.is_empty() {
        let c: Vec<String> = header
            .config
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        writeln!(out, "config: {}", c.join(", "))?;
    }

    writeln!(out, "\nlinks (per direction)")?;
    let mut t = Table::new(&[
        "link",
        "from",
        "to",
        "words",
        "bytes",
        "busy",
        "handovers",
        "stall cycles",
    ]);
    for (l, ends) in header.links.iter().enumerate() {
        for from in 0..2 {
            let d = dirs[l][from];
            t.row(vec![
                l.to_string(),
                end_label(&ends[from]),
                end_label(&ends[1 - from]),
                d.words.to_string(),
                (4 * d.words).to_string(),
                pct(d.busy, trace_end),
                d.handovers.to_string(),
                d.stall.to_string(),
            ]);
        }
    }
    t.write(&mut out)?;

    writeln!(out, "\nmessage types")?;
    let total_busy: Cycle = dirs
        .iter()
        .flatten()
        .fold(0, |a: Cycle, d| a.saturating_add(d.busy));
    let mut t = Table::new(&["type", "code", "count", "words", "link time"]);
    for (code, r) in &types {
        t.row(vec![
            code.map_or("?".to_string(), type_label),
            code.map_or("-".to_string(), |c| format!("{c:#x}")),
            r.count.to_string(),
            r.words.to_string(),
            pct(r.busy, total_busy),
        ]);
    }
    t.write(&mut out)?;

    writeln!(out, "\nnodes")?;
    let mut t = Table::new(&[
        "node",
        "end",
        "finished",
        "compute",
        "idle",
        "wait in",
        "wait out",
        "interrupt",
    ]);
    for n in 0..header.nodes {
        let end = finished[n].unwrap_or(trace_end);
        let totals = cpu_totals(&cpu_spans(&waits[n], &irqs[n], end));
        let mut row = vec![
            n.to_string(),
            end.to_string(),
            if finished[n].is_some() { "yes" } else { "no" }.to_string(),
        ];
        row.extend(totals.iter().map(|&c| format!("{c} ({})", pct(c, end))));
        t.row(row);
    }
    t.write(&mut out)?;
    out.flush()?;
    Ok(())
}

/// `part` as a percentage of `whole`, one decimal.
pub(crate) fn pct(part: Cycle, whole: Cycle) -> String {
    if whole == 0 {
        return "-".to_string();
    }
    // Exact integer rounding: tenths of a percent, half up.
    let tenths = (part as u128 * 2000 / whole as u128).div_ceil(2);
    format!("{}.{}%", tenths / 10, tenths % 10)
}

/// A plain-text table: text columns left-aligned, numeric ones right-aligned.
pub(crate) struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new(head: &[&str]) -> Table {
        Table {
            head: head.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    pub fn row(&mut self, r: Vec<String>) {
        self.rows.push(r);
    }

    pub fn write<W: Write>(&self, out: &mut W) -> std::io::Result<()> {
        let n = self.head.len();
        let mut width: Vec<usize> = self.head.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            for (i, c) in r.iter().enumerate().take(n) {
                width[i] = width[i].max(c.chars().count());
            }
        }
        let numeric: Vec<bool> = (0..n)
            .map(|i| {
                !self.rows.is_empty()
                    && self.rows.iter().all(|r| {
                        r.get(i).is_some_and(|c| {
                            c.starts_with(|ch: char| ch.is_ascii_digit()) || c == "-"
                        })
                    })
            })
            .collect();
        let line = |cells: &[String], out: &mut W| -> std::io::Result<()> {
            let mut s = String::new();
            for (i, c) in cells.iter().enumerate().take(n) {
                if i > 0 {
                    s.push_str("  ");
                }
                let pad = width[i] - c.chars().count();
                if numeric[i] {
                    s.extend(std::iter::repeat_n(' ', pad));
                    s.push_str(c);
                } else {
                    s.push_str(c);
                    s.extend(std::iter::repeat_n(' ', pad));
                }
            }
            writeln!(out, "{}", s.trim_end())
        };
        line(&self.head, out)?;
        for r in &self.rows {
            line(r, out)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentages_round_half_up() {
        assert_eq!(pct(1, 3), "33.3%");
        assert_eq!(pct(2, 3), "66.7%");
        assert_eq!(pct(1, 2000), "0.1%");
        assert_eq!(pct(0, 5), "0.0%");
        assert_eq!(pct(5, 5), "100.0%");
        assert_eq!(pct(1, 0), "-");
    }
}
