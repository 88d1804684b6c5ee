//! Spans on a track, made to nest, and a node's CPU timeline.

use c40_sim::trace::WaitKind;
use c40_sim::Cycle;

/// A span after nesting: `start < end`, and any two spans of a track are disjoint or one
/// holds the other.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Span<K> {
    pub start: Cycle,
    pub end: Cycle,
    /// 0 for a top-level span.
    pub depth: u32,
    pub kind: K,
}

/// Sorts spans by start (longest first on ties, then input order), drops empty ones and
/// clips each to the span that holds its start, so that the result nests whatever the
/// input was.
pub(crate) fn nest<K>(mut spans: Vec<(Cycle, Cycle, K)>) -> Vec<Span<K>> {
    spans.retain(|s| s.0 < s.1);
    spans.sort_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
    let mut stack: Vec<Cycle> = Vec::new();
    let mut out = Vec::with_capacity(spans.len());
    for (s, mut e, kind) in spans {
        while stack.last().is_some_and(|&top| top <= s) {
            stack.pop();
        }
        if let Some(&top) = stack.last() {
            e = e.min(top);
        }
        if e <= s {
            continue;
        }
        out.push(Span {
            start: s,
            end: e,
            depth: stack.len() as u32,
            kind,
        });
        stack.push(e);
    }
    out
}

/// What a node's CPU was doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Cpu {
    /// Running firmware (anything that is not one of the others).
    Compute,
    /// IDLE, waiting for an interrupt.
    Idle,
    /// Stalled on an empty input FIFO.
    Input(u8),
    /// Stalled on a full output FIFO.
    Output(u8),
    /// In an interrupt handler.
    Interrupt(u32),
}

impl Cpu {
    pub fn name(&self) -> String {
        match *self {
            Cpu::Compute => "compute".into(),
            Cpu::Idle => "idle".into(),
            Cpu::Input(p) => format!("wait input port {p}"),
            Cpu::Output(p) => format!("wait output port {p}"),
            Cpu::Interrupt(v) => format!("interrupt {v:#04x}"),
        }
    }
}

/// A node's CPU timeline from cycle 0 to `end`: its waits (synchronisation pauses
/// dropped: they cost no emulated time) and interrupt handlers, nested, with the gaps at
/// the top level filled with `Compute`. Sorted by start.
pub(crate) fn cpu_spans(
    waits: &[(Cycle, Cycle, WaitKind)],
    interrupts: &[(Cycle, Cycle, u32)],
    end: Cycle,
) -> Vec<Span<Cpu>> {
    let mut raw = Vec::with_capacity(waits.len() + interrupts.len());
    // Handlers first: a wait as long as a handler nests inside it.
    for &(s, e, v) in interrupts {
        raw.push((s, e, Cpu::Interrupt(v)));
    }
    for &(s, e, k) in waits {
        let kind = match k {
            WaitKind::Idle => Cpu::Idle,
            WaitKind::Input(p) => Cpu::Input(p),
            WaitKind::Output(p) => Cpu::Output(p),
            WaitKind::Sync => continue,
        };
        raw.push((s, e, kind));
    }
    let nested = nest(raw);
    let mut out = Vec::with_capacity(nested.len() * 2 + 1);
    let mut at = 0;
    for s in nested {
        if s.depth == 0 {
            if s.start > at && at < end {
                out.push(Span {
                    start: at,
                    end: s.start.min(end),
                    depth: 0,
                    kind: Cpu::Compute,
                });
            }
            at = at.max(s.end);
        }
        out.push(s);
    }
    if at < end {
        out.push(Span {
            start: at,
            end,
            depth: 0,
            kind: Cpu::Compute,
        });
    }
    out
}

/// Cycles per top-level kind: compute, idle, input wait, output wait, interrupt.
pub(crate) fn cpu_totals(spans: &[Span<Cpu>]) -> [Cycle; 5] {
    let mut t: [Cycle; 5] = [0; 5];
    for s in spans.iter().filter(|s| s.depth == 0) {
        let i = match s.kind {
            Cpu::Compute => 0,
            Cpu::Idle => 1,
            Cpu::Input(_) => 2,
            Cpu::Output(_) => 3,
            Cpu::Interrupt(_) => 4,
        };
        t[i] = t[i].saturating_add(s.end - s.start);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_nested<K>(s: &[Span<K>]) {
        for (i, a) in s.iter().enumerate() {
            assert!(a.start < a.end);
            for b in &s[i + 1..] {
                let disjoint = a.end <= b.start || b.end <= a.start;
                let holds = (a.start <= b.start && b.end <= a.end)
                    || (b.start <= a.start && a.end <= b.end);
                assert!(disjoint || holds);
            }
        }
    }

    #[test]
    fn overlapping_spans_are_clipped_to_nest() {
        let s = nest(vec![
            (0, 10, 'a'),
            (5, 15, 'b'),
            (2, 4, 'c'),
            (12, 20, 'd'),
            (3, 3, 'e'),
            (2, 4, 'f'),
        ]);
        check_nested(&s);
        let got: Vec<_> = s
            .iter()
            .map(|s| (s.start, s.end, s.depth, s.kind))
            .collect();
        assert_eq!(
            got,
            vec![
                (0, 10, 0, 'a'),
                (2, 4, 1, 'c'),
                (2, 4, 2, 'f'),
                (5, 10, 1, 'b'),
                (12, 20, 0, 'd')
            ]
        );
    }

    #[test]
    fn the_cpu_timeline_fills_gaps_with_compute() {
        let waits = [
            (10, 20, WaitKind::Idle),
            (22, 25, WaitKind::Input(3)),
            (30, 30, WaitKind::Sync),
        ];
        let irqs = [(20, 28, 0x2A)];
        let s = cpu_spans(&waits, &irqs, 40);
        check_nested(&s);
        let got: Vec<_> = s
            .iter()
            .map(|s| (s.start, s.end, s.depth, s.kind))
            .collect();
        assert_eq!(
            got,
            vec![
                (0, 10, 0, Cpu::Compute),
                (10, 20, 0, Cpu::Idle),
                (20, 28, 0, Cpu::Interrupt(0x2A)),
                (22, 25, 1, Cpu::Input(3)),
                (28, 40, 0, Cpu::Compute),
            ]
        );
        assert_eq!(cpu_totals(&s), [22, 10, 0, 0, 8]);
    }
}
