//! The VCD exporter's resumption at a quiet cycle gives exactly the edges of a replay from
//! reset, on random traffic: both directions, token contention, full FIFOs, halts, odd
//! link timings, and links with an absent end.

use c40_sim::commport::signal::SignalLink;
use c40_sim::commport::traffic::Rng;
use c40_sim::commport::{Action, End, LinkEvent, LinkTiming, FIFO_WORDS};
use c40_sim::interconnect::Attach;
use c40_sim::trace::file::{write_trace, TraceReader};
use c40_sim::trace::{TraceEvent, TraceHeader};
use ppds_host::trace::vcd::{write_vcd, VcdOptions};
use proptest::prelude::*;

#[derive(Clone, Copy, Debug)]
struct Case {
    seed: u64,
    cycles: u64,
    /// ‰ per cycle and end.
    write: [u32; 2],
    read: [u32; 2],
    halt: u32,
    timing: LinkTiming,
    /// 0: both ends present; 1: end B absent; 2: end A (the owner) absent.
    absent: u8,
}

/// Runs the traffic on the signal-level model, each end deciding on its own view, and
/// records it as a trace file.
fn record(c: &Case) -> Vec<u8> {
    let mut link = SignalLink::new(c.timing, false);
    let mut ends = [
        Attach::Node { node: 0, port: 0 },
        Attach::Node { node: 1, port: 3 },
    ];
    let absent = match c.absent {
        1 => Some(End::B),
        2 => Some(End::A),
        _ => None,
    };
    if let Some(e) = absent {
        link.set_absent(e);
        ends[e.index()] = Attach::Absent;
    }
    let mut rng = Rng::new(c.seed);
    let mut next = [0x1000_0000u32, 0x2000_0000];
    let mut events = Vec::new();
    for cycle in 0..c.cycles {
        for e in [End::A, End::B] {
            if Some(e) == absent {
                continue;
            }
            let i = e.index();
            let mut act = |a: Action, link: &mut SignalLink| {
                link.submit(e, cycle, a);
                events.push(TraceEvent::LinkAction {
                    link: 0,
                    end: e,
                    cycle,
                    action: a,
                });
            };
            if rng.chance(c.halt) {
                let a = Action::Halt {
                    input: rng.chance(400),
                    output: rng.chance(400),
                };
                act(a, &mut link);
            }
            if rng.chance(c.write[i]) && link.view(e).output < FIFO_WORDS {
                next[i] = next[i].wrapping_add(0x0103_0507);
                act(Action::Write(next[i]), &mut link);
            }
            if rng.chance(c.read[i]) && link.view(e).input > 0 {
                act(Action::Read, &mut link);
            }
        }
        link.process_through(cycle);
        for ev in link.take_events() {
            events.push(match ev {
                LinkEvent::Word(word) => TraceEvent::Word { link: 0, word },
                LinkEvent::Handover(handover) => TraceEvent::Handover { link: 0, handover },
            });
        }
    }
    let header = TraceHeader {
        seed: c.seed,
        config: Vec::new(),
        nodes: 2,
        links: vec![ends],
    };
    let mut bytes = Vec::new();
    write_trace(&mut bytes, &header, &events).unwrap();
    bytes
}

fn vcd(bytes: &[u8], o: &VcdOptions) -> (String, ppds_host::trace::vcd::VcdStats) {
    let mut r = TraceReader::from_bytes(bytes, "random.trace").unwrap();
    let mut out = Vec::new();
    let s = write_vcd(&mut r, o, &mut out).unwrap();
    (String::from_utf8(out).unwrap(), s)
}

fn body(t: &str) -> &str {
    &t[t.find("$enddefinitions").unwrap()..]
}

fn check(c: &Case, windows: &[(u64, u64)]) -> Result<usize, TestCaseError> {
    let bytes = record(c);
    let mut resumed = 0;
    for &(from, len) in windows {
        let from = from % c.cycles;
        let o = VcdOptions {
            from,
            to: Some(from + len),
            ..VcdOptions::default()
        };
        let (quick, qs) = vcd(&bytes, &o);
        let (slow, ss) = vcd(
            &bytes,
            &VcdOptions {
                from_reset: true,
                ..o.clone()
            },
        );
        prop_assert_eq!(
            body(&quick),
            body(&slow),
            "{:?}, window {}..={}",
            c,
            from,
            from + len
        );
        prop_assert!(
            qs.links.iter().chain(&ss.links).all(|s| s.mismatches == 0),
            "{:?} / {:?}",
            qs,
            ss
        );
        resumed += qs.links.iter().filter(|s| s.resumed_at > 0).count();
    }
    Ok(resumed)
}

fn arb_case() -> impl Strategy<Value = Case> {
    (
        any::<u64>(),
        200u64..700,
        [0u32..900, 0u32..900],
        [0u32..1000, 0u32..1000],
        0u32..40,
        5u64..9,
        1u64..4,
        prop_oneof![6 => Just(0u8), 1 => Just(1u8), 1 => Just(2u8)],
    )
        .prop_map(|(seed, cycles, write, read, halt, w, h, absent)| Case {
            seed,
            cycles,
            write,
            read,
            halt,
            timing: LinkTiming {
                word_cycles: w,
                handover_cycles: h,
            },
            absent,
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn resuming_at_a_quiet_cycle_equals_a_replay_from_reset(
        c in arb_case(),
        windows in proptest::collection::vec((any::<u64>(), 0u64..120), 4),
    ) {
        check(&c, &windows)?;
    }
}

#[test]
fn light_traffic_resumes_late_windows() {
    let c = Case {
        seed: 7,
        cycles: 2000,
        write: [30, 30],
        read: [500, 500],
        halt: 0,
        timing: LinkTiming::default(),
        absent: 0,
    };
    let windows: Vec<(u64, u64)> = (0..20).map(|i| (100 * i + 37, 50)).collect();
    let resumed = check(&c, &windows).unwrap();
    assert!(resumed >= 15, "only {resumed} of 20 windows resumed");
}

#[test]
fn a_request_to_an_absent_owner_stays_up_across_windows() {
    let c = Case {
        seed: 3,
        cycles: 400,
        write: [0, 20],
        read: [0, 0],
        halt: 0,
        timing: LinkTiming::default(),
        absent: 2,
    };
    let bytes = record(&c);
    let (text, s) = vcd(
        &bytes,
        &VcdOptions {
            from: 300,
            to: Some(320),
            ..VcdOptions::default()
        },
    );
    assert!(s.links[0].resumed_at > 0);
    // CREQ (id "!") is asserted from the window's start.
    let dump = &text[text.find("$dumpvars").unwrap()..];
    assert!(dump.lines().nth(1) == Some("1!"), "{dump}");
    check(&c, &[(300, 20), (5, 300)]).unwrap();
}
