//! The trace file format: round trips through the writer, the streaming sink and the
//! reader; clear errors for foreign, newer, truncated and corrupt files; never a panic.

use c40::memmap::{MemoryMap, LOCAL_SRAM_BASE};
use c40::periph::commport::{input_fifo, output_fifo};
use c40::Machine;
use c40_sim::commport::{Action, End, HandoverEvent, LinkTiming, WordEvent};
use c40_sim::interconnect::Attach;
use c40_sim::node::NodeCore;
use c40_sim::trace::file::{
    self, FileSink, Record, TraceErrorKind, TraceReader, BATCH_EVENTS, MAGIC, RECORD_BYTES, VERSION,
};
use c40_sim::trace::{MemorySink, TraceEvent, TraceHeader, TraceSink, WaitKind};
use c40_sim::{Network, SimConfig};
use proptest::prelude::*;
use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;

fn header() -> TraceHeader {
    TraceHeader {
        seed: 0xDEAD_BEEF_0123_4567,
        config: vec![
            ("scene".into(), "thesis-20".into()),
            ("quantum".into(), "5".into()),
            ("empty".into(), String::new()),
            ("ünïcödé".into(), "✓".into()),
        ],
        nodes: 3,
        links: vec![
            [
                Attach::Node { node: 0, port: 0 },
                Attach::Node { node: 1, port: 3 },
            ],
            [Attach::Node { node: 1, port: 1 }, Attach::Absent],
            [Attach::Device(0), Attach::Node { node: 2, port: 4 }],
        ],
    }
}

/// One event of every kind and variant.
fn all_kinds() -> Vec<TraceEvent> {
    vec![
        TraceEvent::LinkAction {
            link: 0,
            end: End::A,
            cycle: 3,
            action: Action::Write(0xFFFF_FFFF),
        },
        TraceEvent::LinkAction {
            link: 0,
            end: End::B,
            cycle: 9,
            action: Action::Read,
        },
        TraceEvent::LinkAction {
            link: 1,
            end: End::A,
            cycle: 11,
            action: Action::Halt {
                input: true,
                output: false,
            },
        },
        TraceEvent::LinkAction {
            link: 2,
            end: End::B,
            cycle: 12,
            action: Action::Halt {
                input: false,
                output: true,
            },
        },
        TraceEvent::Word {
            link: 0,
            word: WordEvent {
                from: End::A,
                value: 0x1234_5678,
                start: 3,
                proceed: 4,
                complete: 9,
            },
        },
        TraceEvent::Handover {
            link: 2,
            handover: HandoverEvent {
                to: End::B,
                requested: 5,
                granted: 5,
                complete: 7,
            },
        },
        TraceEvent::Wait {
            node: 0,
            kind: WaitKind::Idle,
            since: 1,
            until: 100,
        },
        TraceEvent::Wait {
            node: 1,
            kind: WaitKind::Input(3),
            since: 2,
            until: 9,
        },
        TraceEvent::Wait {
            node: 2,
            kind: WaitKind::Output(5),
            since: 4,
            until: 4,
        },
        TraceEvent::Wait {
            node: 2,
            kind: WaitKind::Sync,
            since: 6,
            until: 6,
        },
        TraceEvent::Interrupt {
            node: 1,
            vector: 0x2A,
            start: 10,
            end: 30,
        },
        TraceEvent::DmaBusy {
            node: 2,
            channel: 5,
            start: 0,
            end: u64::MAX,
        },
        TraceEvent::Annotation {
            node: 0,
            cycle: 77,
            tag: 7,
            value: u32::MAX,
        },
        TraceEvent::PrinterByte {
            to_board: true,
            byte: 0xA5,
            start: 100,
            end: 251,
        },
        TraceEvent::PrinterByte {
            to_board: false,
            byte: 0,
            start: 300,
            end: 451,
        },
        TraceEvent::Finished {
            node: 2,
            cycle: 1_000_000_000_000,
        },
    ]
}

fn encoded(h: &TraceHeader, events: &[TraceEvent]) -> Vec<u8> {
    let mut v = Vec::new();
    file::write_trace(&mut v, h, events).unwrap();
    v
}

fn read(bytes: &[u8]) -> Result<(TraceHeader, Vec<TraceEvent>), String> {
    let mut r = TraceReader::from_bytes(bytes, "t.trace").map_err(|e| e.to_string())?;
    let ev = r.read_all().map_err(|e| e.to_string())?;
    Ok((r.header().clone(), ev))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ppds-trace-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

// ---- round trips -------------------------------------------------------------------------

#[test]
fn every_event_kind_round_trips() {
    let h = header();
    let ev = all_kinds();
    let bytes = encoded(&h, &ev);
    let (h2, ev2) = read(&bytes).unwrap();
    assert_eq!(h2, h);
    assert_eq!(ev2, ev);
}

#[test]
fn the_layout_is_as_documented() {
    let h = TraceHeader::default();
    let bytes = encoded(&h, &[TraceEvent::Finished { node: 0, cycle: 5 }]);
    assert_eq!(&bytes[..8], &MAGIC);
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()),
        VERSION
    );
    // An empty header: seed, nodes, links, config count = 20 bytes; + prefix 16 + CRC 4 = 40.
    assert_eq!(u32::from_le_bytes(bytes[12..16].try_into().unwrap()), 20);
    let records_at = 40;
    assert_eq!(bytes.len(), records_at + 2 * RECORD_BYTES);
    assert_eq!(
        file::crc32(b"123456789"),
        0xCBF4_3926,
        "the standard CRC-32 check value"
    );
    let r = Record::from_bytes(bytes[records_at..records_at + 40].try_into().unwrap());
    assert_eq!((r.kind, r.t0), (file::kind::FINISHED, 5));
    let end = Record::from_bytes(bytes[records_at + 40..].try_into().unwrap());
    assert_eq!((end.kind, end.t0), (file::kind::END, 1));
    // Header padding: a 1-character config key makes the header end off an 8-byte boundary.
    let h = TraceHeader {
        config: vec![("k".into(), String::new())],
        ..TraceHeader::default()
    };
    let bytes = encoded(&h, &[]);
    assert_eq!(bytes.len() % 8, 0);
    assert_eq!(read(&bytes).unwrap().0, h);
}

#[test]
fn the_crc_matches_a_bit_by_bit_one_at_every_length() {
    fn slow(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let data: Vec<u8> = (0..100u32)
        .map(|i| (i.wrapping_mul(0x9E37_79B9) >> 13) as u8)
        .collect();
    for n in 0..data.len() {
        assert_eq!(file::crc32(&data[..n]), slow(&data[..n]), "length {n}");
    }
    for e in all_kinds() {
        assert_eq!(
            Record::encode(&e),
            Record::from_event(&e).to_bytes(),
            "{e:?}"
        );
    }
}

#[test]
fn the_same_events_give_the_same_bytes() {
    assert_eq!(
        encoded(&header(), &all_kinds()),
        encoded(&header(), &all_kinds())
    );
}

/// Two nodes: node 0 sends `n` words on port 0 and reads them back doubled from node 1.
fn echo_net(n: u32) -> Network {
    let mut net = Network::new(SimConfig::reference());
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        for i in 0..n {
            m.write(output_fifo(0), i);
            if i % 4 == 3 {
                for _ in 0..4 {
                    let v = m.read(input_fifo(0));
                    m.write(LOCAL_SRAM_BASE, v);
                }
            }
        }
    });
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        for _ in 0..n {
            let v = m.read(input_fifo(3));
            m.write(output_fifo(3), v.wrapping_mul(2));
        }
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    net
}

struct Tee(FileSink, Rc<RefCell<MemorySink>>);

impl TraceSink for Tee {
    fn begin(&mut self, h: &TraceHeader) {
        self.0.begin(h);
        self.1.begin(h);
    }
    fn event(&mut self, e: &TraceEvent) {
        self.0.event(e);
        self.1.event(e);
    }
    fn finish(&mut self) {
        self.0.finish();
        self.1.finish();
    }
}

fn record_run(n: u32, path: &std::path::Path) -> (MemorySink, file::FileStats) {
    let mut net = echo_net(n);
    let mem = Rc::new(RefCell::new(MemorySink::default()));
    let sink = Rc::new(RefCell::new(Tee(
        FileSink::create(path).unwrap(),
        mem.clone(),
    )));
    let h = TraceHeader {
        seed: 42,
        config: vec![("test".into(), "echo".into())],
        ..TraceHeader::default()
    };
    net.set_trace(Box::new(sink.clone()), h);
    let out = net.run();
    out.result.unwrap();
    let stats = sink.borrow_mut().0.close().unwrap();
    let mem = mem.borrow().clone();
    (mem, stats)
}

/// A memory sink that declines the per-access events.
struct NoAccesses(MemorySink);

impl TraceSink for NoAccesses {
    fn begin(&mut self, h: &TraceHeader) {
        self.0.begin(h);
    }
    fn event(&mut self, e: &TraceEvent) {
        self.0.event(e);
    }
    fn wants_accesses(&self) -> bool {
        false
    }
}

#[test]
fn a_sink_that_declines_accesses_gets_every_other_event_and_the_same_run() {
    let traced = |declines: bool| {
        let mut net = echo_net(40);
        let all = Rc::new(RefCell::new(MemorySink::default()));
        let some = Rc::new(RefCell::new(NoAccesses(MemorySink::default())));
        if declines {
            net.set_trace(Box::new(some.clone()), TraceHeader::default());
        } else {
            net.set_trace(Box::new(all.clone()), TraceHeader::default());
        }
        let out = net.run();
        let end = out.end_time();
        out.result.unwrap();
        let events = if declines {
            some.borrow().0.events.clone()
        } else {
            all.borrow().events.clone()
        };
        (events, end)
    };
    let (all, end_all) = traced(false);
    let (some, end_some) = traced(true);
    let is_access = |e: &TraceEvent| {
        matches!(
            e,
            TraceEvent::LinkAction { .. } | TraceEvent::DmaBusy { .. }
        )
    };
    // The echo moves 40 words each way: 80 writes and 80 reads at least.
    assert!(all.iter().filter(|e| is_access(e)).count() >= 160);
    assert!(!some.iter().any(is_access));
    let rest: Vec<TraceEvent> = all.into_iter().filter(|e| !is_access(e)).collect();
    assert_eq!(rest, some, "the other events, in the same order");
    assert_eq!(end_all, end_some, "declining changes no time");
}

#[test]
fn a_recorded_run_reads_back_exactly() {
    // Enough words that events span several batches.
    let n = (BATCH_EVENTS as u32) * 2 / 3;
    let path = temp("echo.trace");
    let (mem, stats) = record_run(n, &path);
    assert!(
        mem.events.len() > 2 * BATCH_EVENTS,
        "{} events",
        mem.events.len()
    );
    let mut r = TraceReader::open(&path).unwrap();
    assert_eq!(r.header(), &mem.header);
    assert_eq!(r.header().nodes, 2);
    assert_eq!(r.header().links.len(), 1);
    assert_eq!(r.header().seed, 42);
    let ev = r.read_all().unwrap();
    assert_eq!(ev, mem.events);
    assert_eq!(stats.events, ev.len() as u64);
    assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());
    let words = ev
        .iter()
        .filter(|e| matches!(e, TraceEvent::Word { .. }))
        .count();
    assert_eq!(words, 2 * n as usize);
    // Rewinding gives the same events again.
    r.rewind().unwrap();
    assert_eq!(r.events().count(), ev.len());
    // The same run gives the same file.
    let path2 = temp("echo2.trace");
    record_run(n, &path2);
    assert_eq!(
        std::fs::read(&path).unwrap(),
        std::fs::read(&path2).unwrap()
    );
}

#[test]
fn a_sink_dropped_without_finish_still_completes_its_file() {
    let path = temp("dropped.trace");
    {
        let mut s = FileSink::create(&path).unwrap();
        s.begin(&header());
        for e in all_kinds() {
            s.event(&e);
        }
    }
    let (h, ev) = read(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!((h, ev), (header(), all_kinds()));
}

#[test]
fn a_sink_without_a_header_writes_a_default_one() {
    let path = temp("noheader.trace");
    let mut s = FileSink::create(&path).unwrap();
    s.event(&TraceEvent::PrinterByte {
        to_board: true,
        byte: 1,
        start: 0,
        end: 1,
    });
    s.begin(&header()); // too late: ignored
    let stats = s.close().unwrap();
    assert_eq!(stats.events, 1);
    let (h, ev) = read(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(h, TraceHeader::default());
    assert_eq!(ev.len(), 1);
    // Closing twice is harmless.
    assert_eq!(s.close().unwrap(), stats);
}

#[test]
fn a_failing_writer_is_reported_by_close() {
    struct Full;
    impl std::io::Write for Full {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::Error::other("disk full"))
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let mut s = FileSink::with_writer(Full, "full.trace");
    s.begin(&header());
    for _ in 0..3 * BATCH_EVENTS {
        s.event(&TraceEvent::Finished { node: 0, cycle: 1 });
    }
    let e = s.close().unwrap_err();
    assert!(
        e.to_string().starts_with("full.trace: byte 0: disk full"),
        "{e}"
    );
}

#[test]
fn creating_a_sink_in_a_missing_directory_fails_clearly() {
    let e = FileSink::create("/nonexistent-dir/x.trace").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent-dir/x.trace: byte 0: "),
        "{e}"
    );
}

// ---- errors --------------------------------------------------------------------------------

#[test]
fn foreign_files_are_rejected_by_name() {
    let e = read(b"").unwrap_err();
    assert_eq!(e, "t.trace: byte 0: not a ppds trace file (expected the magic 89 50 50 44 53 54 52 0a, found an empty file)");
    let e = read(b"\x7fELF\x02\x01\x01\x00rest of an executable").unwrap_err();
    assert_eq!(e, "t.trace: byte 0: not a ppds trace file (expected the magic 89 50 50 44 53 54 52 0a, found 7f 45 4c 46 02 01 01 00)");
    let e = read(b"\x89PNG\r\n\x1a\n").unwrap_err();
    assert!(e.contains("not a ppds trace file"), "{e}");
    let e = TraceReader::open("/nonexistent/run.trace")
        .err()
        .unwrap()
        .to_string();
    assert!(e.starts_with("/nonexistent/run.trace: byte 0: "), "{e}");
}

#[test]
fn newer_and_unknown_versions_are_rejected() {
    let mut b = encoded(&header(), &all_kinds());
    b[8..12].copy_from_slice(&(VERSION + 1).to_le_bytes());
    let e = read(&b).unwrap_err();
    assert_eq!(e, format!("t.trace: byte 8: trace format version {} is newer than this ppds reads (versions 1 to {VERSION}): use a newer ppds", VERSION + 1));
    b[8..12].copy_from_slice(&0u32.to_le_bytes());
    let e = read(&b).unwrap_err();
    assert!(e.contains("version 0 is not one this ppds reads"), "{e}");
    let r = TraceReader::from_bytes(&b, "x").err().unwrap();
    assert!(matches!(
        r.kind,
        TraceErrorKind::UnknownVersion { found: 0 }
    ));
}

#[test]
fn every_truncation_is_an_error_with_its_offset() {
    let b = encoded(&header(), &all_kinds());
    for cut in 0..b.len() {
        let e = read(&b[..cut]).unwrap_err();
        assert!(e.starts_with("t.trace: byte "), "cut {cut}: {e}");
        if cut >= 8 {
            assert!(e.contains("truncated"), "cut {cut}: {e}");
        }
    }
    let records_at = b.len() - (all_kinds().len() + 1) * RECORD_BYTES;
    let cut = records_at + 3 * RECORD_BYTES;
    assert_eq!(
        read(&b[..cut]).unwrap_err(),
        format!("t.trace: byte {cut}: truncated: the file ends after 3 events without its end record (the run was stopped before the trace was closed, or the file was cut)")
    );
    assert_eq!(
        read(&b[..cut + 7]).unwrap_err(),
        format!(
            "t.trace: byte {}: truncated: the file ends inside a record (7 of 40 bytes)",
            cut + 7
        )
    );
}

#[test]
fn an_unfinished_file_can_be_read_on_request() {
    let b = encoded(&header(), &all_kinds());
    let cut = b.len() - 2 * RECORD_BYTES + 11;
    let mut r = TraceReader::from_bytes(&b[..cut], "t").unwrap();
    r.allow_unfinished(true);
    let ev = r.read_all().unwrap();
    assert_eq!(ev, all_kinds()[..all_kinds().len() - 1]);
    // It says where the whole records end: before the cut-off record.
    assert_eq!(r.unfinished_at(), Some((cut - 11) as u64));
    // A complete file read the same way is not unfinished.
    let mut whole = TraceReader::from_bytes(&b, "t").unwrap();
    whole.allow_unfinished(true);
    assert_eq!(whole.read_all().unwrap(), all_kinds());
    assert_eq!(whole.unfinished_at(), None);
}

#[test]
fn corrupt_records_name_their_offset() {
    let b = encoded(&header(), &all_kinds());
    let records_at = b.len() - (all_kinds().len() + 1) * RECORD_BYTES;
    // A flipped bit in record 4's value.
    let mut m = b.clone();
    m[records_at + 4 * RECORD_BYTES + 9] ^= 0x10;
    let e = read(&m).unwrap_err();
    assert!(
        e.starts_with(&format!(
            "t.trace: byte {}: corrupt: record 4 (word): checksum mismatch",
            records_at + 4 * RECORD_BYTES
        )),
        "{e}"
    );
    // A well-formed record (good checksum) naming a link that does not exist.
    let mut m = b.clone();
    let mut r = Record::from_event(&TraceEvent::Word {
        link: 9,
        word: WordEvent {
            from: End::A,
            value: 1,
            start: 1,
            proceed: 2,
            complete: 3,
        },
    });
    r.crc = r.checksum();
    m[records_at..records_at + RECORD_BYTES].copy_from_slice(&r.to_bytes());
    let e = read(&m).unwrap_err();
    assert_eq!(e, format!("t.trace: byte {records_at}: corrupt: record 0 (word): link 9 out of range (the header has 3 links)"));
    // Times out of order.
    let mut r = Record::from_event(&TraceEvent::Interrupt {
        node: 0,
        vector: 1,
        start: 9,
        end: 3,
    });
    r.crc = r.checksum();
    m[records_at..records_at + RECORD_BYTES].copy_from_slice(&r.to_bytes());
    let e = read(&m).unwrap_err();
    assert!(
        e.contains("times out of order (start ≤ end: [9, 3])"),
        "{e}"
    );
    // An unknown kind.
    let mut r = Record {
        kind: 0x42,
        ..Record::default()
    };
    r.crc = r.checksum();
    m[records_at..records_at + RECORD_BYTES].copy_from_slice(&r.to_bytes());
    assert!(read(&m).unwrap_err().contains("record kind 0x42 unknown"));
    // Data after the end record; an end record with the wrong count.
    let mut m = b.clone();
    m.push(0);
    assert_eq!(
        read(&m).unwrap_err(),
        format!(
            "t.trace: byte {}: corrupt: data after the end record",
            b.len()
        )
    );
    let mut m = b.clone();
    let end = b.len() - RECORD_BYTES;
    m[end..].copy_from_slice(&Record::end(99).to_bytes());
    assert!(read(&m)
        .unwrap_err()
        .contains("end record counts 99 events but the file holds 16"));
    // A corrupt header.
    let mut m = b.clone();
    m[20] ^= 1;
    assert!(read(&m).unwrap_err().contains("header checksum mismatch"));
}

/// `bytes` with the u32 at `at` (in the header body) set to `v` and the header's CRC
/// fixed, so that only the new value can be objected to.
fn with_header_u32(bytes: &[u8], at: usize, v: u32) -> Vec<u8> {
    let mut m = bytes.to_vec();
    m[at..at + 4].copy_from_slice(&v.to_le_bytes());
    let h = u32::from_le_bytes(m[12..16].try_into().unwrap()) as usize;
    let crc = file::crc32(&m[..16 + h]);
    m[16 + h..20 + h].copy_from_slice(&crc.to_le_bytes());
    m
}

#[test]
fn implausible_counts_are_refused_before_anything_is_allocated() {
    let b = encoded(&header(), &all_kinds());
    // The node count (body offset 8, file offset 24), with a valid header checksum.
    for n in [u32::MAX, 50_000_000, file::MAX_NODES as u32 + 1] {
        let e = read(&with_header_u32(&b, 24, n)).unwrap_err();
        assert_eq!(
            e,
            format!(
                "t.trace: byte 24: corrupt: node count N = {n} is beyond the limit of 4096 (the most nodes the emulator runs)"
            )
        );
    }
    // At the limit the count is accepted (the records still name nodes 0–2).
    let (h, ev) = read(&with_header_u32(&b, 24, file::MAX_NODES as u32)).unwrap();
    assert_eq!((h.nodes, ev.len()), (file::MAX_NODES, all_kinds().len()));
    // Links and config entries that do fit in the header, but beyond what a run has.
    let many_links = TraceHeader {
        nodes: 1,
        links: vec![[Attach::Node { node: 0, port: 0 }, Attach::Absent]; file::MAX_LINKS + 1],
        ..TraceHeader::default()
    };
    let e = read(&encoded(&many_links, &[])).unwrap_err();
    assert_eq!(
        e,
        "t.trace: byte 28: corrupt: link count L = 24577 is beyond the limit of 24576 (one per comm port of 4096 nodes)"
    );
    let many_configs = TraceHeader {
        config: vec![(String::new(), String::new()); file::MAX_CONFIG_ENTRIES + 1],
        ..TraceHeader::default()
    };
    let e = read(&encoded(&many_configs, &[])).unwrap_err();
    assert_eq!(
        e,
        "t.trace: byte 32: corrupt: config count C = 65537 is beyond the limit of 65536"
    );
}

// ---- never a panic ---------------------------------------------------------------------------

fn arb_event() -> impl Strategy<Value = TraceEvent> {
    let end = prop_oneof![Just(End::A), Just(End::B)];
    let t = 0u64..1_000_000;
    prop_oneof![
        (0usize..3, end.clone(), t.clone(), any::<u32>()).prop_map(|(link, end, cycle, v)| {
            TraceEvent::LinkAction {
                link,
                end,
                cycle,
                action: match v % 3 {
                    0 => Action::Write(v),
                    1 => Action::Read,
                    _ => Action::Halt {
                        input: v & 4 != 0,
                        output: v & 8 != 0,
                    },
                },
            }
        }),
        (
            0usize..3,
            end.clone(),
            any::<u32>(),
            t.clone(),
            0u64..10,
            5u64..20
        )
            .prop_map(|(link, from, value, s, st, w)| {
                TraceEvent::Word {
                    link,
                    word: WordEvent {
                        from,
                        value,
                        start: s,
                        proceed: s + st,
                        complete: s + st + w,
                    },
                }
            }),
        (0usize..3, t.clone(), any::<u32>()).prop_map(|(node, cycle, v)| TraceEvent::Annotation {
            node,
            cycle,
            tag: v,
            value: !v
        }),
        (0usize..3, t.clone(), 0u64..1000, 0u8..6).prop_map(|(node, since, d, p)| {
            TraceEvent::Wait {
                node,
                kind: WaitKind::Input(p),
                since,
                until: since + d,
            }
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_events_round_trip(ev in proptest::collection::vec(arb_event(), 0..200)) {
        let b = encoded(&header(), &ev);
        prop_assert_eq!(read(&b).unwrap(), (header(), ev));
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = read(&bytes);
        // The same behind a valid prefix, to get past the magic and version.
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&bytes);
        let _ = read(&b);
    }

    #[test]
    fn every_single_byte_mutation_is_detected(
        ev in proptest::collection::vec(arb_event(), 0..40),
        at in any::<prop::sample::Index>(),
        mask in 1u8..=255,
    ) {
        let mut b = encoded(&header(), &ev);
        let i = at.index(b.len());
        b[i] ^= mask;
        let e = read(&b);
        prop_assert!(e.is_err(), "byte {} ^ {:#x} went unnoticed", i, mask);
        let e = e.unwrap_err();
        prop_assert!(e.starts_with("t.trace: byte "), "{}", e);
    }

    #[test]
    fn random_overwrites_and_cuts_never_panic(
        ev in proptest::collection::vec(arb_event(), 0..40),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8),
        cut in any::<prop::sample::Index>(),
    ) {
        let mut b = encoded(&header(), &ev);
        for (at, v) in edits {
            let i = at.index(b.len());
            b[i] = v;
        }
        let n = cut.index(b.len() + 1);
        let _ = read(&b[..n]);
        let mut r = match TraceReader::from_bytes(&b[..n], "t") { Ok(r) => r, Err(_) => return Ok(()) };
        r.allow_unfinished(true);
        let _ = r.read_all();
    }
}

#[test]
fn annotations_go_to_the_trace_whether_or_not_the_cores_keep_them() {
    let run = |cfg: SimConfig| {
        let mut net = Network::new(cfg);
        net.add_node_with(NodeCore::new(MemoryMap::PPDS), |m| {
            for i in 0..30 {
                m.write(LOCAL_SRAM_BASE, i);
                m.annotate(7, i);
            }
        });
        let sink = Rc::new(RefCell::new(MemorySink::default()));
        net.set_trace(Box::new(sink.clone()), TraceHeader::default());
        let out = net.run();
        let kept = out.nodes[0].core.annotations.clone();
        out.result.unwrap();
        let traced: Vec<(u64, u32, u32)> = sink
            .borrow()
            .events
            .iter()
            .filter_map(|e| match *e {
                TraceEvent::Annotation {
                    cycle, tag, value, ..
                } => Some((cycle, tag, value)),
                _ => None,
            })
            .collect();
        (kept, traced)
    };
    let (kept, traced) = run(SimConfig::default());
    assert_eq!(kept.len(), 30);
    assert_eq!(kept, traced);
    let (kept, traced_without) = run(SimConfig::default().without_annotations());
    assert!(kept.is_empty(), "a streaming run keeps none in memory");
    assert_eq!(
        traced_without, traced,
        "the trace has them all, at the same cycles"
    );
}
