//! The `ppds trace …` commands: exporters and inspectors of a recorded trace file
//! (`docs/tracing.md` walks through them; `docs/trace-format.md` describes the file).
//!
//! Each command is one function that takes an open [`TraceReader`] and its options and
//! writes to any [`Write`](std::io::Write):
//!
//! | command | function |
//! |---|---|
//! | `ppds trace vcd FILE -o OUT.vcd [--nodes …] [--ports …] [--from T --to T]` | [`vcd::write_vcd`] |
//! | `ppds trace perfetto FILE -o OUT.json` | [`perfetto::write_perfetto`] |
//! | `ppds trace summary FILE` | [`summary::write_summary`] |
//! | `ppds trace list FILE [--node N] [--port P] [--type T] [--from T --to T]` | [`list::write_list`] |
//!
//! Times on the command line go through [`parse_time`]; lists of nodes or ports through
//! [`parse_list`]. Every function reads the trace from its first event (it rewinds the
//! reader), never panics on any input, and gives the same bytes for the same trace.

pub mod list;
pub mod messages;
pub mod perfetto;
pub mod summary;
mod timeline;
pub mod vcd;

pub use c40_sim::trace::file::{TraceError, TraceErrorKind, TraceReader};

use c40_sim::interconnect::Attach;
use c40_sim::trace::{TraceEvent, TraceHeader};
use c40_sim::Cycle;
use std::io::{Read, Seek};

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The trace file is unreadable or invalid (the message names the file and offset).
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// Writing the output failed.
    #[error("writing the output: {0}")]
    Io(#[from] std::io::Error),
    /// The options do not fit the trace.
    #[error("{0}")]
    Options(String),
}

impl ExportError {
    /// Whether writing the output failed because its reader went away (`ppds trace list
    /// … | head`): the command then ends normally, with no message — the reader has all
    /// it wanted.
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, ExportError::Io(e) if e.kind() == std::io::ErrorKind::BrokenPipe)
    }
}

/// Nanoseconds per H1 cycle.
pub const NS_PER_CYCLE: u64 = c40_sim::time::NS_PER_CYCLE;

/// Parses a time for `--from`/`--to`: a number of H1 cycles (`1200`, `1200c`), or a
/// duration with a unit — `ns`, `us` (or `µs`), `ms`, `s` — rounded down to a whole cycle
/// (`12.5us` is cycle 312 at 40 ns a cycle). Exact decimal arithmetic, no float.
///
/// # Errors
/// A malformed number, an unknown unit, or a time beyond 2⁶⁴ cycles.
pub fn parse_time(s: &str) -> Result<Cycle, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let unit_ns: Option<u128> = match unit.trim() {
        "" | "c" | "cyc" | "cycles" => None,
        "ns" => Some(1),
        "us" | "µs" => Some(1_000),
        "ms" => Some(1_000_000),
        "s" => Some(1_000_000_000),
        u => {
            return Err(format!(
                "time {s:?}: unknown unit {u:?} (use cycles, ns, us, ms or s)"
            ))
        }
    };
    let (int, frac) = match num.split_once('.') {
        Some((i, f)) => (i, f),
        None => (num, ""),
    };
    if (int.is_empty() && frac.is_empty())
        || frac.contains('.')
        || frac.len() > 18
        || int.len() > 30
    {
        return Err(format!("time {s:?}: not a number"));
    }
    let mut mantissa: u128 = 0;
    for c in int.chars().chain(frac.chars()) {
        mantissa = mantissa
            .checked_mul(10)
            .and_then(|m| m.checked_add(c.to_digit(10)? as u128))
            .ok_or_else(|| format!("time {s:?}: too large"))?;
    }
    let scale = 10u128.pow(frac.len() as u32);
    let cycles = match unit_ns {
        None => {
            if !frac.is_empty() && !mantissa.is_multiple_of(scale) {
                return Err(format!("time {s:?}: a cycle count must be whole"));
            }
            mantissa / scale
        }
        Some(ns) => {
            let num = mantissa
                .checked_mul(ns)
                .ok_or_else(|| format!("time {s:?}: too large"))?;
            num / (scale * NS_PER_CYCLE as u128)
        }
    };
    Cycle::try_from(cycles).map_err(|_| format!("time {s:?}: too large"))
}

/// Parses a list of numbers such as `0,2-3` for `--nodes` and `--ports`.
///
/// # Errors
/// Anything that is not a comma-separated list of numbers and ranges.
pub fn parse_list(s: &str) -> Result<Vec<usize>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let bad = || format!("{s:?}: {part:?} is not a number or a range such as 2-5");
        match part.split_once('-') {
            Some((a, b)) => {
                let a: usize = a.trim().parse().map_err(|_| bad())?;
                let b: usize = b.trim().parse().map_err(|_| bad())?;
                if b < a || b - a > 1 << 16 {
                    return Err(bad());
                }
                out.extend(a..=b);
            }
            None => out.push(part.parse().map_err(|_| bad())?),
        }
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

/// Checks a selection of nodes (`--nodes`/`--node`, `what`) and port numbers against the
/// trace in `file` with `nodes` nodes: an empty list, or a node the trace does not have,
/// is an error naming the valid range (a selection that silently matches nothing looks
/// like a run without traffic).
///
/// # Errors
/// [`ExportError::Options`] saying what is wrong.
pub fn check_selection(
    file: &str,
    nodes: usize,
    what: &str,
    chosen_nodes: Option<&[usize]>,
    chosen_ports: Option<&[u8]>,
) -> Result<(), ExportError> {
    let range = match nodes {
        0 => "the trace has no nodes".to_string(),
        1 => "the trace has node 0 only".to_string(),
        n => format!("the trace has nodes 0 to {}", n - 1),
    };
    if let Some(ns) = chosen_nodes {
        if ns.is_empty() {
            return Err(ExportError::Options(format!(
                "{file}: {what}: no nodes given ({range})"
            )));
        }
        if let Some(&bad) = ns.iter().find(|&&n| n >= nodes) {
            return Err(ExportError::Options(format!(
                "{file}: {what} {bad}: no such node ({range})"
            )));
        }
    }
    if let Some(ps) = chosen_ports {
        if ps.is_empty() {
            return Err(ExportError::Options(format!(
                "{file}: no ports given (ports are 0 to 5)"
            )));
        }
        if let Some(&bad) = ps.iter().find(|&&p| p > 5) {
            return Err(ExportError::Options(format!(
                "{file}: port {bad}: ports are 0 to 5"
            )));
        }
    }
    Ok(())
}

/// Checks a `--from`/`--to` window given on the command line: it may not end before it
/// starts (`trace list` and `trace vcd` say so alike).
///
/// # Errors
/// [`ExportError::Options`] naming both cycles.
pub fn check_window(file: &str, from: Cycle, to: Option<Cycle>) -> Result<(), ExportError> {
    match to {
        Some(to) if to < from => Err(ExportError::Options(format!(
            "{file}: the window ends (cycle {to}) before it starts (cycle {from})"
        ))),
        _ => Ok(()),
    }
}

/// The short name of a link end: `n2.p4` for node 2's port 4, `dev0` for a device,
/// `-` for nothing.
pub fn end_label(a: &Attach) -> String {
    match *a {
        Attach::Node { node, port } => format!("n{node}.p{port}"),
        Attach::Device(d) => format!("dev{d}"),
        Attach::Absent => "-".to_string(),
    }
}

/// A node id as a message header gives it (`PC` for the PC).
pub fn node_id_label(id: u32) -> String {
    if id == ppds_protocol::PC {
        "PC".to_string()
    } else {
        id.to_string()
    }
}

/// A message type code's name (`0x1234` when the code is unknown).
pub fn type_label(code: u32) -> String {
    match ppds_protocol::MsgType::from_code(code) {
        Some(t) => t.name().to_string(),
        None => format!("{code:#x}"),
    }
}

/// Emulated microseconds of a cycle count (exactly `c / 25` rounded once).
pub fn micros(c: Cycle) -> f64 {
    c as f64 * NS_PER_CYCLE as f64 / 1000.0
}

/// How often a long export shows how far it has read (wall time).
pub const PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_secs(2);

std::thread_local! {
    /// Whether exports on this thread show their progress on stderr ([`show_progress`]),
    /// and the passes over the trace so far.
    static PROGRESS: std::cell::Cell<(bool, u32)> = const { std::cell::Cell::new((false, 0)) };
}

/// Makes the exports on this thread show, every [`PROGRESS_EVERY`], how far they have
/// read the trace (the CLI's `ppds trace` commands: a VCD of a long run reads a
/// gigabyte trace several times over and was silent for minutes).
pub fn show_progress(on: bool) {
    PROGRESS.with(|p| p.set((on, 0)));
}

/// Whether exports on this thread show their progress ([`show_progress`]).
pub(crate) fn progress_on() -> bool {
    PROGRESS.with(|p| p.get().0)
}

/// Every event of the trace from the first, through `f`.
pub(crate) fn each_event<R: Read + Seek>(
    reader: &mut TraceReader<R>,
    mut f: impl FnMut(&TraceEvent),
) -> Result<u64, ExportError> {
    reader.rewind()?;
    let (progress, pass) = PROGRESS.with(|p| {
        let (on, pass) = p.get();
        p.set((on, pass + 1));
        (on, pass + 1)
    });
    let mut shown = std::time::Instant::now();
    let mut n: u64 = 0;
    while let Some(e) = reader.next_event()? {
        f(&e);
        n += 1;
        // The clock is read once every 65 536 events, not per event.
        if progress && n.is_multiple_of(65_536) && shown.elapsed() >= PROGRESS_EVERY {
            shown = std::time::Instant::now();
            let c = event_end(&e);
            eprintln!(
                "ppds: {}: pass {pass} over the trace, {n} events read, up to cycle {c} ({:.3} ms)",
                reader.name(),
                micros(c) / 1000.0
            );
        }
    }
    Ok(n)
}

/// The latest time an event mentions.
pub(crate) fn event_end(e: &TraceEvent) -> Cycle {
    match *e {
        TraceEvent::LinkAction { cycle, .. } => cycle,
        TraceEvent::Word { word, .. } => word.complete,
        TraceEvent::Handover { handover, .. } => handover.complete,
        TraceEvent::Wait { until, .. } => until,
        TraceEvent::Interrupt { end, .. } => end,
        TraceEvent::DmaBusy { end, .. } => end,
        TraceEvent::Annotation { cycle, .. } => cycle,
        TraceEvent::PrinterByte { end, .. } => end,
        TraceEvent::Finished { cycle, .. } => cycle,
    }
}

/// A one-line description of the run for the top of reports.
pub(crate) fn describe(h: &TraceHeader, events: u64, end: Cycle) -> String {
    format!(
        "seed {}, {} nodes, {} links, {} events, cycles 0–{} ({:.3} µs)",
        h.seed,
        h.nodes,
        h.links.len(),
        events,
        end,
        micros(end)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_parse_exactly() {
        assert_eq!(parse_time("1200"), Ok(1200));
        assert_eq!(parse_time("1200c"), Ok(1200));
        assert_eq!(parse_time("40ns"), Ok(1));
        assert_eq!(parse_time("79ns"), Ok(1));
        assert_eq!(parse_time("12.5us"), Ok(312));
        assert_eq!(parse_time("0.12 µs"), Ok(3));
        assert_eq!(parse_time("3ms"), Ok(75_000));
        assert_eq!(parse_time("1s"), Ok(25_000_000));
        assert!(parse_time("1.5").is_err());
        assert!(parse_time("abc").is_err());
        assert!(parse_time("1h").is_err());
        assert!(parse_time("").is_err());
        assert!(parse_time("1..2").is_err());
        assert!(parse_time("99999999999999999999999999s").is_err());
    }

    #[test]
    fn lists_parse() {
        assert_eq!(parse_list("0,2-3, 3"), Ok(vec![0, 2, 3]));
        assert!(parse_list("a").is_err());
        assert!(parse_list("3-1").is_err());
    }
}
