//! The trace exporters on a small deterministic run: three nodes exchanging protocol
//! messages, recorded with `FileSink`, then exported as VCD (parsed back with the `vcd`
//! crate's reader and checked against the handshake order), Perfetto JSON (checked for
//! nesting and flows), and the `summary` and `list` tables (snapshots).

use c40::cost::Overhead;
use c40::memmap::{MemoryMap, LOCAL_SRAM_BASE};
use c40::regs::{Iie, Interrupt};
use c40::Machine;
use c40_sim::commport::LinkTiming;
use c40_sim::node::NodeCore;
use c40_sim::trace::file::{FileSink, TraceReader};
use c40_sim::trace::TraceHeader;
use c40_sim::{Network, SimConfig, SimMachine};
use ppds_host::trace::{list, perfetto, summary, vcd as tvcd};
use ppds_protocol::port::{in_word, read_header, send_words};
use ppds_protocol::{Header, MsgType, PC};
use serde_json::Value as Json;
use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::OnceLock;

fn core() -> NodeCore {
    NodeCore::new(MemoryMap::PPDS)
}

fn compute<M: Machine>(m: &mut M, n: u32) {
    m.charge_n(Overhead::Bookkeeping, n);
}

fn read_payload<M: Machine>(m: &mut M, port: u8, h: Header) -> u32 {
    let mut sum = 0u32;
    for _ in 0..h.length {
        sum = sum.wrapping_add(in_word(m, port));
    }
    sum
}

fn on_icrdy4(m: &mut SimMachine<'_>) {
    // Note the arrival and mask the interrupt; the main loop reads the message.
    m.annotate(0x40, 1);
    m.set_iie(Iie(0));
}

/// The run: node 0 (root) ↔ node 1 on ports 0/3, node 0 ↔ node 2 on ports 1/4.
/// Node 1 asks for work while the root is sending it a view, so both directions of that
/// link contend for the token.
fn network() -> Network {
    let mut net = Network::new(SimConfig::reference());
    net.add_node_with(core(), |m| {
        m.annotate(1, 0);
        send_words(
            m,
            0,
            Header::new(1, MsgType::View, 0, 6),
            &[10, 11, 12, 13, 14, 15],
        );
        send_words(m, 1, Header::new(2, MsgType::Pack, 0, 3), &[7, 8, 9]);
        compute(m, 20);
        let rq = read_header(m, 0);
        read_payload(m, 0, rq);
        let image = read_header(m, 0);
        let s = read_payload(m, 0, image);
        m.write(LOCAL_SRAM_BASE, s);
        let go = read_header(m, 1);
        read_payload(m, 1, go);
        send_words(m, 0, Header::new(1, MsgType::Wait, 0, 0), &[]);
        send_words(m, 1, Header::new(PC, MsgType::Image, 0, 2), &[0xAA, 0xBB]);
        m.annotate(2, 0);
    });
    net.add_node_with(core(), |m| {
        send_words(m, 3, Header::new(0, MsgType::Rq, 1, 1), &[1]);
        let view = read_header(m, 3);
        read_payload(m, 3, view);
        compute(m, 40);
        let px: Vec<u32> = (0..10).map(|i| 0x100 + i).collect();
        send_words(
            m,
            3,
            Header::new(0, MsgType::Image, 1, px.len() as u32),
            &px,
        );
        let wait = read_header(m, 3);
        read_payload(m, 3, wait);
    });
    net.add_node_with(core(), |m| {
        m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
        m.install_handler(Interrupt::IcRdy(4).vector(), on_icrdy4);
        m.set_iie(Iie(Iie::ALL_ICRDY));
        m.idle();
        let pack = read_header(m, 4);
        read_payload(m, 4, pack);
        compute(m, 15);
        send_words(m, 4, Header::new(0, MsgType::Go, 2, 0), &[]);
        let img = read_header(m, 4);
        read_payload(m, 4, img);
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    net.connect((0, 1), (2, 4), LinkTiming::default()).unwrap();
    net
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ppds-trace-exports-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The recorded trace (made once per test binary).
fn trace_path() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let path = temp("run.trace");
        let mut net = network();
        let sink = Rc::new(RefCell::new(FileSink::create(&path).unwrap()));
        let header = TraceHeader {
            seed: 0,
            config: vec![
                ("test".into(), "trace_exports".into()),
                ("quantum".into(), "reference".into()),
            ],
            ..TraceHeader::default()
        };
        net.set_trace(Box::new(sink.clone()), header);
        let out = net.run();
        out.result.unwrap();
        sink.borrow_mut().close().unwrap();
        path
    })
}

/// With `PPDS_TRACE_OUT=DIR`, the tests leave their outputs there to look at.
fn save(name: &str, bytes: &[u8]) {
    if let Some(dir) = std::env::var_os("PPDS_TRACE_OUT") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(name), bytes).unwrap();
        std::fs::copy(trace_path(), dir.join("run.trace")).unwrap();
    }
}

fn reader() -> TraceReader {
    TraceReader::open(trace_path()).unwrap()
}

fn vcd_text(opts: &tvcd::VcdOptions) -> (String, tvcd::VcdStats) {
    let mut out = Vec::new();
    let stats = tvcd::write_vcd(&mut reader(), opts, &mut out).unwrap();
    (String::from_utf8(out).unwrap(), stats)
}

// ---- VCD ----------------------------------------------------------------------------------

/// A VCD parsed back with the `vcd` crate: each var's path and its changes.
struct Parsed {
    /// Full path (node0.port0.CREQ) → id.
    vars: BTreeMap<String, vcd::IdCode>,
    /// id → (time, value as a string of bits).
    changes: HashMap<vcd::IdCode, Vec<(u64, String)>>,
}

fn parse(text: &str) -> Parsed {
    let mut p = vcd::Parser::new(text.as_bytes());
    let h = p.parse_header().unwrap();
    assert_eq!(h.timescale, Some((1, vcd::TimescaleUnit::NS)));
    let mut vars = BTreeMap::new();
    fn walk(items: &[vcd::ScopeItem], path: &str, out: &mut BTreeMap<String, vcd::IdCode>) {
        for i in items {
            match i {
                vcd::ScopeItem::Scope(s) => {
                    walk(&s.items, &format!("{path}{}.", s.identifier), out)
                }
                vcd::ScopeItem::Var(v) => {
                    out.insert(format!("{path}{}", v.reference), v.code);
                }
                _ => {}
            }
        }
    }
    walk(&h.items, "", &mut vars);
    let mut changes: HashMap<vcd::IdCode, Vec<(u64, String)>> = HashMap::new();
    let mut t = 0;
    for c in p {
        match c.unwrap() {
            vcd::Command::Timestamp(x) => t = x,
            vcd::Command::ChangeScalar(id, v) => {
                changes.entry(id).or_default().push((t, v.to_string()))
            }
            vcd::Command::ChangeVector(id, v) => changes
                .entry(id)
                .or_default()
                .push((t, v.iter().map(|b| b.to_string()).collect())),
            _ => {}
        }
    }
    Parsed { vars, changes }
}

impl Parsed {
    fn of(&self, path: &str) -> &[(u64, String)] {
        let id = self
            .vars
            .get(path)
            .unwrap_or_else(|| panic!("no var {path}; have {:?}", self.vars.keys()));
        self.changes.get(id).map_or(&[], |v| v.as_slice())
    }
}

/// Checks the handshake of one link's lines: every byte is CSTRB↑, then CRDY↑, then
/// CSTRB↓, then CRDY↓, each strictly later, the data changing only with CSTRB↑; every
/// grant is CREQ↑ before CACK↑, then CREQ↓, then CACK↓. Returns (bytes, grants).
fn check_protocol(p: &Parsed, scope: &str) -> (usize, usize) {
    let events = |line: &str| -> Vec<(u64, char)> {
        p.of(&format!("{scope}.{line}"))
            .iter()
            .map(|(t, v)| (*t, v.chars().next().unwrap()))
            .collect()
    };
    let (strb, rdy) = (events("CSTRB"), events("CRDY"));
    // Dumpvars gives the initial 0: skip it.
    let strb: Vec<_> = strb.into_iter().skip_while(|e| e.1 == '0').collect();
    let rdy: Vec<_> = rdy.into_iter().skip_while(|e| e.1 == '0').collect();
    assert_eq!(strb.len() % 2, 0, "{scope}: CSTRB ends asserted");
    assert_eq!(
        strb.len(),
        rdy.len(),
        "{scope}: as many CRDY as CSTRB edges"
    );
    let data: Vec<u64> = p.of(&format!("{scope}.data")).iter().map(|c| c.0).collect();
    for (i, (s, r)) in strb.chunks(2).zip(rdy.chunks(2)).enumerate() {
        let (s_up, s_down, r_up, r_down) = (s[0], s[1], r[0], r[1]);
        assert_eq!(
            (s_up.1, s_down.1, r_up.1, r_down.1),
            ('1', '0', '1', '0'),
            "{scope} byte {i}"
        );
        assert!(
            s_up.0 < r_up.0,
            "{scope} byte {i}: CSTRB↑ {} before CRDY↑ {}",
            s_up.0,
            r_up.0
        );
        assert!(r_up.0 < s_down.0, "{scope} byte {i}: CRDY↑ before CSTRB↓");
        assert!(s_down.0 < r_down.0, "{scope} byte {i}: CSTRB↓ before CRDY↓");
    }
    for t in data.iter().skip(1) {
        assert!(
            strb.iter().any(|s| s.0 == *t && s.1 == '1'),
            "{scope}: data changed at {t} without a strobe"
        );
    }
    let (req, ack) = (events("CREQ"), events("CACK"));
    let req: Vec<_> = req.into_iter().skip_while(|e| e.1 == '0').collect();
    let ack: Vec<_> = ack.into_iter().skip_while(|e| e.1 == '0').collect();
    assert_eq!(req.len(), ack.len(), "{scope}: as many CREQ as CACK edges");
    for (i, (q, a)) in req.chunks(2).zip(ack.chunks(2)).enumerate() {
        assert_eq!(
            (q[0].1, q[1].1, a[0].1, a[1].1),
            ('1', '0', '1', '0'),
            "{scope} grant {i}"
        );
        assert!(q[0].0 < a[0].0, "{scope} grant {i}: CREQ↑ before CACK↑");
        assert!(
            a[0].0 < q[1].0 && q[1].0 < a[1].0,
            "{scope} grant {i}: CACK↑, CREQ↓, CACK↓"
        );
    }
    (strb.len() / 2, req.len() / 2)
}

fn words_on(link: usize) -> usize {
    reader()
        .read_all()
        .unwrap()
        .iter()
        .filter(|e| matches!(e, c40_sim::trace::TraceEvent::Word { link: l, .. } if *l == link))
        .count()
}

fn handovers_on(link: usize) -> usize {
    reader()
        .read_all()
        .unwrap()
        .iter()
        .filter(|e| matches!(e, c40_sim::trace::TraceEvent::Handover { link: l, .. } if *l == link))
        .count()
}

#[test]
fn the_vcd_parses_back_and_follows_the_handshake_for_every_byte() {
    let (text, stats) = vcd_text(&tvcd::VcdOptions::default());
    save("run.vcd", text.as_bytes());
    let p = parse(&text);
    assert_eq!(stats.links.len(), 2);
    for s in &stats.links {
        assert_eq!(s.mismatches, 0, "{s:?}");
        assert_eq!(s.resumed_at, 0);
    }
    // Both ends of a link show the same lines.
    assert_eq!(p.vars["node0.port0.CREQ"], p.vars["node1.port3.CREQ"]);
    assert_ne!(p.vars["node0.port0.token"], p.vars["node1.port3.token"]);
    for (scope, link) in [("node0.port0", 0), ("node0.port1", 1)] {
        let (bytes, grants) = check_protocol(&p, scope);
        assert_eq!(bytes, 4 * words_on(link), "{scope}");
        assert_eq!(grants, handovers_on(link), "{scope}");
        assert!(bytes > 0);
    }
    assert!(
        handovers_on(0) > 1,
        "the fixture should make the ports contend"
    );
    // FIFO levels stay within 0..=8 and the token alternates between the ends.
    for v in [
        "node0.port0.in_level",
        "node1.port3.out_level",
        "node2.port4.in_level",
    ] {
        assert!(
            p.of(v)
                .iter()
                .all(|(_, b)| u32::from_str_radix(b, 2).unwrap() <= 8),
            "{v}"
        );
        assert!(p.of(v).len() > 1, "{v} never changes");
    }
    // Deterministic.
    assert_eq!(vcd_text(&tvcd::VcdOptions::default()).0, text);
}

#[test]
fn a_late_window_resumes_at_a_quiet_cycle_with_the_same_edges() {
    let (_, all) = vcd_text(&tvcd::VcdOptions::default());
    let to = all.to;
    let mut resumed = 0;
    for from in (0..to).step_by(7) {
        let o = tvcd::VcdOptions {
            from,
            to: Some((from + 60).min(to)),
            ..Default::default()
        };
        let (quick, qs) = vcd_text(&o);
        let (slow, ss) = vcd_text(&tvcd::VcdOptions {
            from_reset: true,
            ..o.clone()
        });
        let body = |t: &str| t[t.find("$enddefinitions").unwrap()..].to_string();
        assert_eq!(body(&quick), body(&slow), "window from {from}");
        assert!(ss
            .links
            .iter()
            .all(|s| s.resumed_at == 0 && s.mismatches == 0));
        assert!(qs.links.iter().all(|s| s.mismatches == 0), "{qs:?}");
        resumed += qs.links.iter().filter(|s| s.resumed_at > 0).count();
        parse(&quick);
    }
    assert!(resumed > 10, "resumed {resumed} times");
}

#[test]
fn the_vcd_models_only_the_chosen_ports() {
    let o = tvcd::VcdOptions {
        nodes: Some(vec![2]),
        ..Default::default()
    };
    let (text, stats) = vcd_text(&o);
    assert_eq!(
        stats.links.iter().map(|s| s.link).collect::<Vec<_>>(),
        vec![1]
    );
    let p = parse(&text);
    assert!(
        p.vars.keys().all(|k| k.starts_with("node2.port4.")),
        "{:?}",
        p.vars.keys()
    );
    let o = tvcd::VcdOptions {
        ports: Some(vec![0, 3]),
        ..Default::default()
    };
    let (text, stats) = vcd_text(&o);
    assert_eq!(
        stats.links.iter().map(|s| s.link).collect::<Vec<_>>(),
        vec![0]
    );
    let p = parse(&text);
    assert!(p.vars.contains_key("node0.port0.CREQ") && p.vars.contains_key("node1.port3.CREQ"));
    assert!(!p.vars.keys().any(|k| k.starts_with("node2")));
    let o = tvcd::VcdOptions {
        from: 50,
        to: Some(10),
        ..Default::default()
    };
    let e = tvcd::write_vcd(&mut reader(), &o, Vec::new()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: the window ends (cycle 10) before it starts (cycle 50)",
            trace_path().display()
        )
    );
}

#[test]
fn streamed_and_held_vcds_are_the_same_bytes() {
    let windows = [
        tvcd::VcdOptions::default(),
        tvcd::VcdOptions {
            from: 100,
            to: Some(400),
            ..Default::default()
        },
        tvcd::VcdOptions {
            nodes: Some(vec![2]),
            from: 300,
            ..Default::default()
        },
        tvcd::VcdOptions {
            ports: Some(vec![0]),
            from_reset: true,
            to: Some(250),
            ..Default::default()
        },
    ];
    for o in &windows {
        let run = |above: u64| {
            let mut out = Vec::new();
            let s = tvcd::write_vcd_streaming_above(&mut reader(), o, &mut out, above).unwrap();
            (out, s)
        };
        let (held, hs) = run(u64::MAX);
        let (streamed, ss) = run(0);
        assert_eq!(hs, ss, "{o:?}");
        assert!(held == streamed, "{o:?}");
        assert_eq!(held, vcd_text(o).0.into_bytes(), "{o:?}");
    }
}

// ---- Perfetto -------------------------------------------------------------------------------

fn perfetto_json(opts: &perfetto::PerfettoOptions) -> (String, perfetto::PerfettoStats) {
    let mut out = Vec::new();
    let stats = perfetto::write_perfetto(&mut reader(), opts, &mut out).unwrap();
    (String::from_utf8(out).unwrap(), stats)
}

/// A timestamp in ns as Perfetto's importer computes it (µs × 1000, truncated).
fn ns(v: &Json) -> i64 {
    (v.as_f64().unwrap() * 1000.0) as i64
}

#[test]
fn the_perfetto_json_is_valid_with_nested_slices_and_paired_flows() {
    for words in [false, true] {
        let (text, stats) = perfetto_json(&perfetto::PerfettoOptions {
            words,
            counters: true,
        });
        if !words {
            save("run.json", text.as_bytes());
        }
        let v: Json = serde_json::from_str(&text).unwrap();
        let events = v["traceEvents"].as_array().unwrap();
        assert_eq!(events.len() as u64, stats.events);
        assert_eq!(v["otherData"]["seed"], 0);
        // Every event has a known phase, a pid, and (but metadata) a timestamp.
        // (pid, tid) → its slices (ts, dur, name); flow id → its (phase, track, ts).
        type Tracks = BTreeMap<(u64, u64), Vec<(i64, i64, String)>>;
        type Flows<'a> = BTreeMap<u64, Vec<(&'a str, (u64, u64), i64)>>;
        let mut tracks: Tracks = BTreeMap::new();
        let mut flows: Flows = BTreeMap::new();
        let mut names = Vec::new();
        for e in events {
            let ph = e["ph"].as_str().unwrap();
            let pid = e["pid"].as_u64().unwrap();
            assert!(["M", "X", "i", "C", "s", "f"].contains(&ph), "{e}");
            if ph != "M" {
                assert!(e["ts"].as_f64().unwrap() >= 0.0, "{e}");
            }
            match ph {
                "M" if e["name"] == "process_name" => {
                    names.push(e["args"]["name"].as_str().unwrap().to_string())
                }
                "X" => {
                    let (s, d) = (ns(&e["ts"]), ns(&e["dur"]));
                    assert!(d > 0, "{e}");
                    assert_eq!(s % 10, 0, "timestamps land on whole ticks: {e}");
                    let tid = e["tid"].as_u64().unwrap();
                    tracks.entry((pid, tid)).or_default().push((
                        s,
                        s + d,
                        e["name"].as_str().unwrap().to_string(),
                    ));
                }
                "s" | "f" => {
                    let tid = e["tid"].as_u64().unwrap();
                    flows.entry(e["id"].as_u64().unwrap()).or_default().push((
                        ph,
                        (pid, tid),
                        ns(&e["ts"]),
                    ));
                }
                "C" => {
                    for k in ["in", "out"] {
                        let n = e["args"][k].as_i64().unwrap();
                        assert!((0..=8).contains(&n), "{e}");
                    }
                }
                _ => {}
            }
        }
        assert_eq!(names, ["node 0", "node 1", "node 2"]);
        // Slices nest per track.
        for (t, slices) in &mut tracks {
            slices.sort_by_key(|s| (s.0, -s.1));
            let mut stack: Vec<i64> = Vec::new();
            for s in slices.iter() {
                while stack.last().is_some_and(|&e| e <= s.0) {
                    stack.pop();
                }
                if let Some(&top) = stack.last() {
                    assert!(
                        s.1 <= top,
                        "track {t:?}: {s:?} overlaps its parent ending at {top}"
                    );
                }
                stack.push(s.1);
            }
        }
        // Every flow has one start and one end, each inside a slice of its track.
        assert_eq!(flows.len() as u64, stats.flows);
        for (id, f) in &flows {
            let phases: Vec<&str> = f.iter().map(|x| x.0).collect();
            assert_eq!(phases, ["s", "f"], "flow {id}");
            for &(_, t, at) in f {
                assert!(
                    tracks
                        .get(&t)
                        .is_some_and(|ss| ss.iter().any(|s| s.0 <= at && at < s.1)),
                    "flow {id} at {at} is not inside a slice of {t:?}"
                );
            }
        }
        // A flow per message, and every message is on a send and a receive track.
        let all = list::messages(&mut reader(), &list::ListOptions::default()).unwrap();
        assert_eq!(stats.flows as usize, all.len());
        let message_slices: usize = tracks
            .values()
            .flatten()
            .filter(|s| MsgType::ALL.iter().any(|m| m.name() == s.2))
            .count();
        assert_eq!(message_slices, 2 * all.len());
        // The CPU tracks: compute, idle and an interrupt on node 2.
        let cpu2: Vec<&str> = tracks[&(3, 1)].iter().map(|s| s.2.as_str()).collect();
        assert!(
            cpu2.contains(&"idle") && cpu2.contains(&"compute"),
            "{cpu2:?}"
        );
        assert!(cpu2.iter().any(|n| n.starts_with("interrupt")), "{cpu2:?}");
        // Deterministic.
        assert_eq!(
            perfetto_json(&perfetto::PerfettoOptions {
                words,
                counters: true
            })
            .0,
            text
        );
    }
}

// ---- summary and list -----------------------------------------------------------------------

fn summary_text() -> String {
    let mut out = Vec::new();
    summary::write_summary(&mut reader(), &mut out).unwrap();
    String::from_utf8(out).unwrap()
}

fn list_text(o: &list::ListOptions) -> String {
    let mut out = Vec::new();
    list::write_list(&mut reader(), o, &mut out).unwrap();
    String::from_utf8(out).unwrap()
}

#[test]
fn the_summary_tables() {
    let s = summary_text();
    save("summary.txt", s.as_bytes());
    insta::assert_snapshot!("summary", s);
}

#[test]
fn the_message_list_and_its_filters() {
    let all = list_text(&list::ListOptions::default());
    save("list.txt", all.as_bytes());
    insta::assert_snapshot!("list_all", all);
    let node2 = list_text(&list::ListOptions {
        nodes: Some(vec![2]),
        ..Default::default()
    });
    insta::assert_snapshot!("list_node2", node2);
    let port3_images = list_text(&list::ListOptions {
        ports: Some(vec![3]),
        types: Some(vec!["image".into()]),
        ..Default::default()
    });
    insta::assert_snapshot!("list_port3_image", port3_images);
    let by_code = list_text(&list::ListOptions {
        types: Some(vec!["0x206".into()]),
        ..Default::default()
    });
    assert!(
        by_code.contains("PACK") && by_code.ends_with("1 message\n"),
        "{by_code}"
    );
    let window = list_text(&list::ListOptions {
        from: 100,
        to: Some(200),
        ..Default::default()
    });
    insta::assert_snapshot!("list_window_100_200", window);
    let e = list::write_list(
        &mut reader(),
        &list::ListOptions {
            types: Some(vec!["PAKC".into()]),
            ..Default::default()
        },
        Vec::new(),
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("unknown message type \"PAKC\": use a code (0x206) or one of "),
        "{e}"
    );
}

#[test]
fn selections_outside_the_trace_are_errors_naming_the_valid_range() {
    let file = trace_path().display().to_string();
    let list_err = |o: list::ListOptions| {
        list::write_list(&mut reader(), &o, Vec::new())
            .unwrap_err()
            .to_string()
    };
    let vcd_err = |o: tvcd::VcdOptions| {
        tvcd::write_vcd(&mut reader(), &o, Vec::new())
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        list_err(list::ListOptions {
            nodes: Some(vec![1, 99]),
            ..Default::default()
        }),
        format!("{file}: --node 99: no such node (the trace has nodes 0 to 2)")
    );
    assert_eq!(
        list_err(list::ListOptions {
            nodes: Some(vec![]),
            ..Default::default()
        }),
        format!("{file}: --node: no nodes given (the trace has nodes 0 to 2)")
    );
    assert_eq!(
        list_err(list::ListOptions {
            ports: Some(vec![]),
            ..Default::default()
        }),
        format!("{file}: no ports given (ports are 0 to 5)")
    );
    // The same window `trace vcd` rejects.
    assert_eq!(
        list_err(list::ListOptions {
            from: 125_000,
            to: Some(25_000),
            ..Default::default()
        }),
        format!("{file}: the window ends (cycle 25000) before it starts (cycle 125000)")
    );
    assert_eq!(
        vcd_err(tvcd::VcdOptions {
            nodes: Some(vec![9]),
            ..Default::default()
        }),
        format!("{file}: --nodes 9: no such node (the trace has nodes 0 to 2)")
    );
    assert_eq!(
        vcd_err(tvcd::VcdOptions {
            nodes: Some(vec![]),
            ..Default::default()
        }),
        format!("{file}: --nodes: no nodes given (the trace has nodes 0 to 2)")
    );
    // A window the signal-level model cannot date names the file too.
    let e = vcd_err(tvcd::VcdOptions {
        from: tvcd::MAX_CYCLE + 1,
        to: Some(tvcd::MAX_CYCLE + 2),
        ..Default::default()
    });
    assert!(
        e.starts_with(&format!("{file}: cycle ")) && e.contains("is beyond"),
        "{e}"
    );
    // In range, both still work.
    assert!(list_text(&list::ListOptions {
        nodes: Some(vec![2]),
        from: 0,
        to: Some(0),
        ..Default::default()
    })
    .ends_with("0 messages\n"));
}

/// A reader that goes away after `n` bytes, as `head` does.
struct Pipe(usize);

impl std::io::Write for Pipe {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        if self.0 == 0 {
            return Err(std::io::ErrorKind::BrokenPipe.into());
        }
        let n = b.len().min(self.0);
        self.0 -= n;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_reader_that_goes_away_is_told_from_a_failing_output() {
    let e = list::write_list(&mut reader(), &list::ListOptions::default(), Pipe(100)).unwrap_err();
    assert!(e.is_broken_pipe(), "{e}");
    let e = tvcd::write_vcd(&mut reader(), &tvcd::VcdOptions::default(), Pipe(100)).unwrap_err();
    assert!(e.is_broken_pipe(), "{e}");
    let e = summary::write_summary(&mut reader(), Pipe(10)).unwrap_err();
    assert!(e.is_broken_pipe(), "{e}");
    // Other errors are errors.
    let e = list::write_list(
        &mut reader(),
        &list::ListOptions {
            nodes: Some(vec![7]),
            ..Default::default()
        },
        Vec::new(),
    )
    .unwrap_err();
    assert!(!e.is_broken_pipe());
}

// ---- bad files ------------------------------------------------------------------------------

#[test]
fn exporters_reject_truncated_and_foreign_files_clearly() {
    let bytes = std::fs::read(trace_path()).unwrap();
    let cut = temp("cut.trace");
    std::fs::write(&cut, &bytes[..bytes.len() - 50]).unwrap();
    let mut r = TraceReader::open(&cut).unwrap();
    let e = summary::write_summary(&mut r, Vec::new())
        .unwrap_err()
        .to_string();
    let at = bytes.len() - 50;
    assert_eq!(
        e,
        format!(
            "{}: byte {at}: truncated: the file ends inside a record (30 of 40 bytes)",
            cut.display()
        )
    );
    let e = tvcd::write_vcd(&mut r, &tvcd::VcdOptions::default(), Vec::new())
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated"), "{e}");
    let foreign = temp("image.png");
    std::fs::write(&foreign, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap();
    let e = TraceReader::open(&foreign).err().unwrap().to_string();
    assert_eq!(
        e,
        format!(
            "{}: byte 0: not a ppds trace file (expected the magic 89 50 50 44 53 54 52 0a, found 89 50 4e 47 0d 0a 1a 0a)",
            foreign.display()
        )
    );
}
