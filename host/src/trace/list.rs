//! `ppds trace list`: every message on every link, decoded from its header, one line
//! each, in the order their first words started.
//!
//! Columns: `start` (cycle the first word's byte 0 was strobed), `µs` (the same in
//! emulated microseconds), `end` (cycle the last word arrived), `link`, `from` and `to`
//! (the sending and receiving ends: `n0.p1` is node 0's port 1), `src` and `dst` (the
//! header's source and destination node ids; `PC` for the PC), `type`, `length` (payload
//! words the header announces), `words` (words that crossed, header included) and a note
//! for a message the trace ends inside.
//!
//! Filters (all optional, combined with *and*):
//! * `nodes`/`ports`: the message's sending or receiving end is one of these nodes'
//!   ports (`--node 1 --port 3`: node 1's port 3; `--port 0`: port 0 of any node);
//! * `types`: its type, by name (case-insensitive: `pack`) or code (`0x206`, `518`);
//! * `from`/`to`: it overlaps the window of cycles `from ..= to`.

use super::messages::{Assembler, Message};
use super::summary::Table;
use super::{each_event, end_label, micros, node_id_label, ExportError, TraceReader};
use c40_sim::commport::End;
use c40_sim::interconnect::Attach;
use c40_sim::trace::TraceEvent;
use c40_sim::Cycle;
use ppds_protocol::MsgType;
use std::io::{Read, Seek, Write};

/// Which messages to list.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ListOptions {
    /// Only messages sent or received by these nodes.
    pub nodes: Option<Vec<usize>>,
    /// Only messages sent or received on these port numbers.
    pub ports: Option<Vec<u8>>,
    /// Only these types: names or codes.
    pub types: Option<Vec<String>>,
    /// Only messages that end at or after this cycle.
    pub from: Cycle,
    /// Only messages that start at or before this cycle.
    pub to: Option<Cycle>,
}

fn type_codes(names: &[String]) -> Result<Vec<u32>, ExportError> {
    let mut out = Vec::new();
    for n in names {
        let t = n.trim();
        let num = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
            Some(h) => u32::from_str_radix(h, 16).ok(),
            None => t.parse::<u32>().ok(),
        };
        if let Some(c) = num {
            out.push(c);
            continue;
        }
        let found: Vec<u32> = MsgType::ALL
            .iter()
            .filter(|m| m.name().eq_ignore_ascii_case(t))
            .map(|&m| m as u32)
            .collect();
        if found.is_empty() {
            let mut known: Vec<&str> = MsgType::ALL.iter().map(|m| m.name()).collect();
            known.sort_unstable();
            known.dedup();
            return Err(ExportError::Options(format!(
                "unknown message type {t:?}: use a code (0x206) or one of {}",
                known.join(", ")
            )));
        }
        out.extend(found);
    }
    Ok(out)
}

/// The messages of the trace in `reader` that pass `opts`, in order of their start.
///
/// # Errors
/// An unreadable trace, an unknown type name, a node the trace does not have, an empty
/// list of nodes or ports, or a window that ends before it starts.
pub fn messages<R: Read + Seek>(
    reader: &mut TraceReader<R>,
    opts: &ListOptions,
) -> Result<Vec<Message>, ExportError> {
    let header = reader.header().clone();
    super::check_selection(
        reader.name(),
        header.nodes,
        "--node",
        opts.nodes.as_deref(),
        opts.ports.as_deref(),
    )?;
    super::check_window(reader.name(), opts.from, opts.to)?;
    let codes = opts.types.as_deref().map(type_codes).transpose()?;
    let to = opts.to.unwrap_or(Cycle::MAX);
    let end_matches = |a: &Attach| match *a {
        Attach::Node { node, port } => {
            opts.nodes.as_ref().is_none_or(|n| n.contains(&node))
                && opts.ports.as_ref().is_none_or(|p| p.contains(&port))
        }
        _ => opts.nodes.is_none() && opts.ports.is_none(),
    };
    let keep = |m: &Message| {
        let ends = header.links[m.link];
        (end_matches(&ends[0]) || end_matches(&ends[1]))
            && codes
                .as_ref()
                .is_none_or(|c| m.header.is_some_and(|h| c.contains(&h.kind)))
            && m.end >= opts.from
            && m.start <= to
    };
    let mut asm = Assembler::new(header.links.len());
    let mut out = Vec::new();
    each_event(reader, |e| {
        if let TraceEvent::Word { link, word } = *e {
            if let Some(m) = asm.word(link, &word) {
                if keep(&m) {
                    out.push(m);
                }
            }
        }
    })?;
    out.extend(asm.finish().into_iter().filter(|m| keep(m)));
    out.sort_by_key(|m| (m.start, m.link, m.from));
    Ok(out)
}

/// Writes the message list of the trace in `reader` to `out` (`ppds trace list`).
/// Returns how many messages it listed.
///
/// # Errors
/// An unreadable trace, an unknown type name, or a failing `out`.
pub fn write_list<R: Read + Seek, W: Write>(
    reader: &mut TraceReader<R>,
    opts: &ListOptions,
    mut out: W,
) -> Result<usize, ExportError> {
    let header = reader.header().clone();
    let ms = messages(reader, opts)?;
    let mut t = Table::new(&[
        "start", "µs", "end", "link", "from", "to", "src", "dst", "type", "length", "words", "note",
    ]);
    for m in &ms {
        let [a, b] = header.links[m.link];
        let (from, to) = if m.from == End::A { (a, b) } else { (b, a) };
        let h = m.header;
        t.row(vec![
            m.start.to_string(),
            format!("{:.2}", micros(m.start)),
            m.end.to_string(),
            m.link.to_string(),
            end_label(&from),
            end_label(&to),
            h.map_or("-".into(), |h| node_id_label(h.source)),
            h.map_or("-".into(), |h| node_id_label(h.destination)),
            m.type_name(),
            h.map_or("-".into(), |h| h.length.to_string()),
            m.words.to_string(),
            if m.complete {
                String::new()
            } else {
                "trace ends inside".to_string()
            },
        ]);
    }
    t.write(&mut out)?;
    writeln!(
        out,
        "{} message{}",
        ms.len(),
        if ms.len() == 1 { "" } else { "s" }
    )?;
    out.flush()?;
    Ok(ms.len())
}
