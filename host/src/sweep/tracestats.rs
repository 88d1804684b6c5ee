//! What a sweep keeps of a run's trace: per message type, how many messages crossed a
//! link, their words, and the sums a straight-line fit of a hop's time on its words needs
//! (the Hockney model, t = α + β·n, of one message on one link; `docs/cost-model.md`,
//! "A resource model"). Traces are large (40 bytes an event, about 120 a link word); these
//! sums are a few hundred bytes and go into the run's result JSON.
//!
//! A hop's time is `end − start` of [`Message`]: from its first word's byte 0 being
//! strobed to its last word entering the receiver's FIFO. Messages on the link to the
//! PC's card are kept apart (`card: true`): their words move at the printer port's rate.

use crate::trace::messages::Message;
use crate::trace::{list, type_label, ExportError, TraceReader};
use c40_sim::interconnect::Attach;
use c40_sim::trace::TraceEvent;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{Read, Seek};

/// One message type's hops, over the whole run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TypeStats {
    /// The type's name (`IMAGE`, `OBJR`, …).
    #[serde(rename = "type")]
    pub kind: String,
    /// Hops on the link to the PC's printer-port card.
    pub card: bool,
    /// Complete messages (one per link crossed).
    pub messages: u64,
    /// Σ words (headers included).
    pub words: u64,
    /// Σ (end − start), cycles.
    pub cycles: u64,
    /// Σ cycles the words waited for the receiver (proceed − start).
    pub stall: u64,
    /// Σ words².
    pub words_sq: f64,
    /// Σ words · cycles.
    pub words_cycles: f64,
    /// Σ cycles².
    pub cycles_sq: f64,
    /// Σ words · stall cycles (so a fit of the transfer time, end − start − stall, on
    /// the words can be made); absent in results written before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub words_stall: Option<f64>,
}

impl TypeStats {
    fn add(&mut self, m: &Message) {
        let w = m.words as f64;
        let t = m.end.saturating_sub(m.start);
        self.messages += 1;
        self.words += m.words;
        self.cycles = self.cycles.saturating_add(t);
        self.stall = self.stall.saturating_add(m.stall);
        self.words_sq += w * w;
        self.words_cycles += w * t as f64;
        self.cycles_sq += (t as f64) * (t as f64);
        *self.words_stall.get_or_insert(0.0) += w * m.stall as f64;
    }

    /// Adds another run's sums of the same type.
    pub fn merge(&mut self, o: &TypeStats) {
        self.messages += o.messages;
        self.words += o.words;
        self.cycles = self.cycles.saturating_add(o.cycles);
        self.stall = self.stall.saturating_add(o.stall);
        self.words_sq += o.words_sq;
        self.words_cycles += o.words_cycles;
        self.cycles_sq += o.cycles_sq;
        self.words_stall = match (self.words_stall, o.words_stall) {
            (Some(a), Some(b)) => Some(a + b),
            // A run without the sum makes the merged sum unknown, unless nothing was
            // merged in yet.
            (None, Some(b)) if self.messages == o.messages => Some(b),
            _ => None,
        };
    }
}

/// A run's trace, boiled down.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TraceStats {
    /// Events in the trace.
    pub events: u64,
    /// Messages the trace ends inside (not counted in `types`).
    pub unfinished: u64,
    /// Per message type and link kind, by name.
    pub types: Vec<TypeStats>,
    /// Printer-port bytes, both ways.
    pub printer_bytes: u64,
    /// Cycles the printer port moved them (Σ end − strobe).
    pub printer_cycles: u64,
}

/// Reads the whole trace in `reader` into [`TraceStats`].
///
/// # Errors
/// An unreadable or invalid trace.
pub fn read<R: Read + Seek>(reader: &mut TraceReader<R>) -> Result<TraceStats, ExportError> {
    let header = reader.header().clone();
    let msgs = list::messages(reader, &list::ListOptions::default())?;
    let card_link = |l: usize| {
        header
            .links
            .get(l)
            .is_some_and(|e| e.iter().any(|a| matches!(a, Attach::Device(_))))
    };
    let mut by: BTreeMap<(bool, String), TypeStats> = BTreeMap::new();
    let mut unfinished = 0;
    for m in &msgs {
        let Some(h) = m.header else {
            unfinished += 1;
            continue;
        };
        if !m.complete {
            unfinished += 1;
            continue;
        }
        let card = card_link(m.link);
        let name = type_label(h.kind);
        by.entry((card, name.clone()))
            .or_insert_with(|| TypeStats {
                kind: name,
                card,
                ..TypeStats::default()
            })
            .add(m);
    }
    let mut s = TraceStats {
        unfinished,
        types: by.into_values().collect(),
        ..TraceStats::default()
    };
    reader.rewind()?;
    while let Some(e) = reader.next_event()? {
        s.events += 1;
        if let TraceEvent::PrinterByte { start, end, .. } = e {
            s.printer_bytes += 1;
            s.printer_cycles = s.printer_cycles.saturating_add(end.saturating_sub(start));
        }
    }
    Ok(s)
}

/// Reads the trace file at `path`.
///
/// # Errors
/// The file cannot be opened, or [`read`]'s errors.
pub fn read_file(path: &std::path::Path) -> Result<TraceStats, String> {
    let mut r = TraceReader::open(path).map_err(|e| e.to_string())?;
    read(&mut r).map_err(|e| e.to_string())
}
