//! The exporters never panic, whatever a valid trace file holds: random events of every
//! kind with times anywhere in 0..2⁶⁴, out of order, overlapping, on links with absent
//! and device ends. They may refuse (an error), never crash.

use c40_sim::commport::{Action, End, HandoverEvent, WordEvent};
use c40_sim::interconnect::Attach;
use c40_sim::trace::file::{write_trace, TraceReader};
use c40_sim::trace::{TraceEvent, TraceHeader, WaitKind};
use ppds_host::trace::{list, perfetto, summary, vcd};
use proptest::prelude::*;

fn header() -> TraceHeader {
    TraceHeader {
        seed: 1,
        config: vec![("link.word_cycles".into(), "x".into())],
        nodes: 3,
        links: vec![
            [
                Attach::Node { node: 0, port: 0 },
                Attach::Node { node: 1, port: 3 },
            ],
            [Attach::Node { node: 1, port: 1 }, Attach::Absent],
            [Attach::Absent, Attach::Node { node: 2, port: 5 }],
            [Attach::Device(0), Attach::Node { node: 0, port: 4 }],
        ],
    }
}

fn time() -> impl Strategy<Value = u64> {
    prop_oneof![4 => 0u64..2_000, 1 => any::<u64>(), 1 => (u64::MAX - 100)..=u64::MAX, 1 => Just(1u64 << 56)]
}

fn three() -> impl Strategy<Value = (u64, u64, u64)> {
    (time(), time(), time()).prop_map(|(a, b, c)| {
        let mut v = [a, b, c];
        v.sort_unstable();
        (v[0], v[1], v[2])
    })
}

fn end() -> impl Strategy<Value = End> {
    prop_oneof![Just(End::A), Just(End::B)]
}

fn event() -> impl Strategy<Value = TraceEvent> {
    prop_oneof![
        (0usize..4, end(), time(), any::<u32>(), 0u8..3).prop_map(|(link, end, cycle, v, k)| {
            TraceEvent::LinkAction {
                link,
                end,
                cycle,
                action: match k {
                    0 => Action::Write(v),
                    1 => Action::Read,
                    _ => Action::Halt {
                        input: v & 1 != 0,
                        output: v & 2 != 0,
                    },
                },
            }
        }),
        (0usize..4, end(), any::<u32>(), three(), 0u8..4).prop_map(
            |(link, from, value, (s, p, c), small)| {
                // Mostly plausible words (5 cycles from proceed), sometimes anything.
                let (proceed, complete) = if small > 0 {
                    (p.min(u64::MAX - 5), p.min(u64::MAX - 5) + 5)
                } else {
                    (p, c)
                };
                TraceEvent::Word {
                    link,
                    word: WordEvent {
                        from,
                        value,
                        start: s.min(proceed),
                        proceed,
                        complete,
                    },
                }
            }
        ),
        (0usize..4, end(), three()).prop_map(|(link, to, (r, g, c))| TraceEvent::Handover {
            link,
            handover: HandoverEvent {
                to,
                requested: r,
                granted: g,
                complete: c
            },
        }),
        (0usize..3, 0u8..4, 0u8..6, three()).prop_map(|(node, k, p, (a, b, _))| TraceEvent::Wait {
            node,
            kind: match k {
                0 => WaitKind::Idle,
                1 => WaitKind::Input(p),
                2 => WaitKind::Output(p),
                _ => WaitKind::Sync,
            },
            since: a,
            until: b,
        }),
        (0usize..3, any::<u32>(), three()).prop_map(|(node, vector, (a, b, _))| {
            TraceEvent::Interrupt {
                node,
                vector,
                start: a,
                end: b,
            }
        }),
        (0usize..3, 0u8..6, three()).prop_map(|(node, channel, (a, b, _))| TraceEvent::DmaBusy {
            node,
            channel,
            start: a,
            end: b
        }),
        (0usize..3, time(), any::<u32>(), any::<u32>()).prop_map(|(node, cycle, tag, value)| {
            TraceEvent::Annotation {
                node,
                cycle,
                tag,
                value,
            }
        }),
        (any::<bool>(), any::<u8>(), three()).prop_map(|(to_board, byte, (a, b, _))| {
            TraceEvent::PrinterByte {
                to_board,
                byte,
                start: a,
                end: b,
            }
        }),
        (0usize..3, time()).prop_map(|(node, cycle)| TraceEvent::Finished { node, cycle }),
    ]
}

fn run_all(bytes: &[u8], from: u64, to: Option<u64>) {
    let mut r = TraceReader::from_bytes(bytes, "random.trace").unwrap();
    let _ = summary::write_summary(&mut r, Vec::new());
    let _ = list::write_list(&mut r, &list::ListOptions::default(), Vec::new());
    let _ = list::write_list(
        &mut r,
        &list::ListOptions {
            nodes: Some(vec![1]),
            types: Some(vec!["pack".into()]),
            from,
            to,
            ..Default::default()
        },
        Vec::new(),
    );
    let _ = perfetto::write_perfetto(
        &mut r,
        &perfetto::PerfettoOptions {
            words: true,
            counters: true,
        },
        Vec::new(),
    );
    // A bounded window, so that plausible traces are modelled rather than refused.
    let o = vcd::VcdOptions {
        from,
        to: Some(to.unwrap_or(from).min(from.saturating_add(3000))),
        ..Default::default()
    };
    let _ = vcd::write_vcd(&mut r, &o, Vec::new());
    let _ = vcd::write_vcd(
        &mut r,
        &vcd::VcdOptions {
            from_reset: true,
            ..o
        },
        Vec::new(),
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn exporters_never_panic(
        events in proptest::collection::vec(event(), 0..60),
        from in prop_oneof![0u64..3000, any::<u64>()],
        len in proptest::option::of(0u64..5000),
    ) {
        let mut bytes = Vec::new();
        write_trace(&mut bytes, &header(), &events).unwrap();
        run_all(&bytes, from, len.map(|l| from.saturating_add(l)));
    }
}

#[test]
fn a_trace_with_no_events_exports_cleanly() {
    let mut bytes = Vec::new();
    write_trace(&mut bytes, &header(), &[]).unwrap();
    let mut r = TraceReader::from_bytes(&bytes, "empty.trace").unwrap();
    let mut out = Vec::new();
    summary::write_summary(&mut r, &mut out).unwrap();
    assert!(String::from_utf8(out)
        .unwrap()
        .starts_with("trace: seed 1, 3 nodes, 4 links, 0 events"));
    let mut out = Vec::new();
    let s = vcd::write_vcd(&mut r, &vcd::VcdOptions::default(), &mut out).unwrap();
    assert_eq!(s.links.len(), 4);
    let mut out = Vec::new();
    perfetto::write_perfetto(&mut r, &perfetto::PerfettoOptions::default(), &mut out).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
    assert!(v["traceEvents"].is_array());
}

#[test]
fn printer_bytes_draw_strobe_busy_and_data() {
    let events = [
        TraceEvent::PrinterByte {
            to_board: true,
            byte: 0x41,
            start: 10,
            end: 161,
        },
        TraceEvent::PrinterByte {
            to_board: false,
            byte: 0x0F,
            start: 200,
            end: 351,
        },
    ];
    // No links: the printer port alone (an empty selection of ports is an error).
    let h = TraceHeader {
        links: Vec::new(),
        ..header()
    };
    let mut bytes = Vec::new();
    write_trace(&mut bytes, &h, &events).unwrap();
    let mut r = TraceReader::from_bytes(&bytes, "printer.trace").unwrap();
    let o = vcd::VcdOptions::default();
    let mut out = Vec::new();
    let s = vcd::write_vcd(&mut r, &o, &mut out).unwrap();
    assert_eq!((s.links.len(), s.printer_bytes), (0, 2));
    let text = String::from_utf8(out).unwrap();
    let mut p = ::vcd::Parser::new(text.as_bytes());
    let h = p.parse_header().unwrap();
    let id = |n: &str| h.find_var(&["printer", n]).unwrap().code;
    let (strobe, busy, data) = (id("strobe"), id("busy"), id("data"));
    let mut t = 0;
    let mut seen = Vec::new();
    for c in p {
        match c.unwrap() {
            ::vcd::Command::Timestamp(x) => t = x,
            ::vcd::Command::ChangeScalar(i, v) if i == strobe => {
                seen.push((t, "strobe", v.to_string()))
            }
            ::vcd::Command::ChangeScalar(i, v) if i == busy => {
                seen.push((t, "busy", v.to_string()))
            }
            ::vcd::Command::ChangeVector(i, v) if i == data => {
                seen.push((t, "data", v.iter().map(|b| b.to_string()).collect()))
            }
            _ => {}
        }
    }
    // The dump at 0, then per byte: data, strobe and busy up at its start (40 ns a cycle),
    // strobe down 1 µs later at most, busy down at its end.
    let want: Vec<(u64, &str, String)> = vec![
        (0, "strobe", "0".into()),
        (0, "busy", "0".into()),
        (0, "data", "xxxxxxxx".into()),
        (400, "strobe", "1".into()),
        (400, "busy", "1".into()),
        (400, "data", "01000001".into()),
        (1400, "strobe", "0".into()),
        (6440, "busy", "0".into()),
        (8000, "strobe", "1".into()),
        (8000, "busy", "1".into()),
        (8000, "data", "00001111".into()),
        (9000, "strobe", "0".into()),
        (14040, "busy", "0".into()),
    ];
    let mut got = seen.clone();
    got.sort();
    let mut want = want;
    want.sort();
    assert_eq!(got, want);
}
