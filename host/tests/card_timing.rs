//! The printer-port interface card on the emulator: byte timing from exact rational
//! arithmetic (N bytes take N/166 000 s to within a cycle, however many), both
//! directions, per-word alternation when both have data, and BUSY when the board does
//! not read.

use c40::cost::Overhead;
use c40::memmap::MemoryMap;
use c40::periph::commport::{input_fifo, output_fifo};
use c40::Machine;
use c40_sim::node::NodeCore;
use c40_sim::time::{rational_tick, seconds, Cycle, CYCLES_PER_SECOND};
use c40_sim::trace::{MemorySink, TraceEvent, TraceHeader};
use c40_sim::{Network, SimConfig};
use ppds_host::pc::card::{Card, CardStats, PcSide, PRINTER_PORT_BYTES_PER_SECOND};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

/// A PC that sends its words and keeps what it receives.
struct TestPc {
    out: VecDeque<u32>,
    got: Vec<(u32, Cycle)>,
}

impl PcSide for TestPc {
    fn next_word(&mut self, _now: Cycle) -> Option<u32> {
        self.out.pop_front()
    }
    fn receive(&mut self, word: u32, now: Cycle) {
        self.got.push((word, now));
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Byte {
    to_board: bool,
    byte: u8,
    start: Cycle,
    end: Cycle,
}

/// Runs one node (on port 3 of which the card sits) with the PC sending `send`.
fn run<F>(send: Vec<u32>, rate: u64, node: F) -> (Vec<Byte>, Vec<(u32, Cycle)>, CardStats)
where
    F: for<'y> FnOnce(&mut c40_sim::SimMachine<'y>) + 'static,
{
    let mut net = Network::new(SimConfig::default());
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), node);
    let pc = TestPc {
        out: send.into(),
        got: Vec::new(),
    };
    net.attach_device(0, 3, Box::new(Card::new(pc, rate).unwrap()))
        .unwrap();
    let sink = Rc::new(RefCell::new(MemorySink::default()));
    net.set_trace(Box::new(sink.clone()), TraceHeader::default());
    let mut out = net.run();
    out.result.as_ref().unwrap();
    let card = out.devices[0]
        .as_any()
        .downcast_mut::<Card<TestPc>>()
        .unwrap();
    let stats = card.stats();
    let got = std::mem::take(&mut card.pc_mut().got);
    let bytes = sink
        .borrow()
        .events
        .iter()
        .filter_map(|e| match *e {
            TraceEvent::PrinterByte {
                to_board,
                byte,
                start,
                end,
            } => Some(Byte {
                to_board,
                byte,
                start,
                end,
            }),
            _ => None,
        })
        .collect();
    (bytes, got, stats)
}

fn tick(k: u64) -> Cycle {
    rational_tick(k, CYCLES_PER_SECOND, PRINTER_PORT_BYTES_PER_SECOND)
}

#[test]
fn pc_to_board_bytes_take_n_over_166000_seconds() {
    let words: Vec<u32> = (0..1000u32).map(|i| i.wrapping_mul(0x9E37_79B9)).collect();
    let expect = words.clone();
    let (bytes, _, stats) = run(words, PRINTER_PORT_BYTES_PER_SECOND, move |m| {
        for w in expect {
            assert_eq!(m.read(input_fifo(3)), w, "words arrive whole and in order");
        }
    });
    let n = bytes.len() as u64;
    assert_eq!(n, 4000);
    assert!(bytes.iter().all(|b| b.to_board));
    // Bytes back to back from cycle 0, each at its exact rational place.
    for (k, b) in bytes.iter().enumerate() {
        assert_eq!(
            (b.start, b.end),
            (tick(k as u64), tick(k as u64 + 1)),
            "byte {k}"
        );
        assert!((150..=151).contains(&(b.end - b.start)));
    }
    let last = bytes.last().unwrap().end;
    assert_eq!(last, 602_410); // ⌈4000 · 25e6 / 166e3⌉
    assert!((seconds(last) - n as f64 / 166_000.0).abs() < seconds(1));
    // Least significant byte first.
    assert_eq!(bytes[4].byte, (0x9E37_79B9u32) as u8);
    assert_eq!(stats.bytes_to_board, 4000);
    assert_eq!(stats.busy_cycles, last);
    assert_eq!(stats.runs, 1);
}

#[test]
fn board_to_pc_bytes_take_n_over_rate_and_arrive_whole() {
    let (bytes, got, stats) = run(Vec::new(), PRINTER_PORT_BYTES_PER_SECOND, |m| {
        for i in 0..500u32 {
            m.write(output_fifo(3), 0xA5A5_0000 | i);
        }
    });
    assert_eq!(got.len(), 500);
    assert!(got
        .iter()
        .enumerate()
        .all(|(i, (w, _))| *w == 0xA5A5_0000 | i as u32));
    assert_eq!(bytes.len(), 2000);
    assert!(bytes.iter().all(|b| !b.to_board));
    let first = bytes[0].start;
    assert!(
        first < 20,
        "the first word reaches the card within a few link word times: {first}"
    );
    // One run: byte k ends at first + ⌈(k+1)·P⌉.
    for (k, b) in bytes.iter().enumerate() {
        assert_eq!(b.end, first + tick(k as u64 + 1), "byte {k}");
    }
    assert_eq!(
        got[499].1, bytes[1999].end,
        "the PC has a word when its fourth byte is done"
    );
    assert_eq!(stats.bytes_to_pc, 2000);
    assert_eq!(stats.runs, 1);
}

#[test]
fn directions_alternate_per_word_when_both_have_data() {
    let send: Vec<u32> = (0..10).map(|i| 0x100 + i).collect();
    let (bytes, got, _) = run(send, PRINTER_PORT_BYTES_PER_SECOND, |m| {
        for i in 0..10u32 {
            m.write(output_fifo(3), 0x200 + i);
        }
        for i in 0..10u32 {
            assert_eq!(m.read(input_fifo(3)), 0x100 + i);
        }
    });
    assert_eq!(
        got.iter().map(|g| g.0).collect::<Vec<_>>(),
        (0..10).map(|i| 0x200 + i).collect::<Vec<_>>()
    );
    let dirs: Vec<bool> = bytes
        .chunks(4)
        .map(|w| {
            assert!(
                w.iter().all(|b| b.to_board == w[0].to_board),
                "a word is never interleaved"
            );
            w[0].to_board
        })
        .collect();
    assert_eq!(dirs.len(), 20);
    // The card starts at cycle 0, before the node has written: a PC word goes first; from
    // then on both sides have words and the directions alternate.
    assert!(dirs[0]);
    for k in 1..dirs.len() {
        assert_ne!(dirs[k], dirs[k - 1], "word {k}: {dirs:?}");
    }
    // Half-duplex: bytes never overlap.
    for w in bytes.windows(2) {
        assert!(w[1].start >= w[0].end);
    }
}

#[test]
fn a_full_fifo_holds_the_pc_back_as_busy_would() {
    let send: Vec<u32> = (0..40).collect();
    let (bytes, _, stats) = run(send, PRINTER_PORT_BYTES_PER_SECOND, |m| {
        // Busy for a long time (far longer than the 40 words take), then read.
        for _ in 0..200_000 {
            m.charge(Overhead::LoopIteration);
        }
        for i in 0..40u32 {
            assert_eq!(m.read(input_fifo(3)), i);
        }
    });
    assert_eq!(bytes.len(), 160);
    assert!(stats.stall_cycles > 0, "{stats:?}");
    // The card's FIFO (8) and the node's (8) fill, the 17th word waits in the latch;
    // the 18th word's bytes start only once the node reads.
    let gap = bytes
        .windows(2)
        .map(|w| w[1].start - w[0].end)
        .max()
        .unwrap();
    assert!(
        gap > 100_000,
        "BUSY held the port: largest gap {gap} cycles"
    );
    assert!(stats.runs >= 2);
}

#[test]
fn other_rates_and_bad_rates() {
    // 1 MB/s: exactly 25 cycles a byte.
    let (bytes, _, _) = run(vec![1, 2], 1_000_000, |m| {
        m.read(input_fifo(3));
        m.read(input_fifo(3));
    });
    assert_eq!(
        bytes.iter().map(|b| b.end - b.start).collect::<Vec<_>>(),
        vec![25; 8]
    );
    assert!(Card::new(
        TestPc {
            out: VecDeque::new(),
            got: Vec::new()
        },
        0
    )
    .is_err());
    let e = Card::new(
        TestPc {
            out: VecDeque::new(),
            got: Vec::new(),
        },
        26_000_000,
    )
    .err()
    .unwrap();
    assert!(e.contains("26000000 bytes/s"), "{e}");
    let c = Card::new(
        TestPc {
            out: VecDeque::new(),
            got: Vec::new(),
        },
        166_000,
    )
    .unwrap();
    assert_eq!(c.cycles_for(166_000), CYCLES_PER_SECOND);
}
