//! Measurement command for the throughput of one comm-port link (issue 4): one
//! direction at full rate, and both directions at once (a token handover per word).
//!
//! `cargo run --release -p c40-sim --example link_throughput`

use c40::memmap::MemoryMap;
use c40::periph::commport::{input_fifo, output_fifo};
use c40::Machine;
use c40_sim::commport::{LinkEvent, LinkTiming};
use c40_sim::node::NodeCore;
use c40_sim::time::seconds;
use c40_sim::{Network, SimConfig};

fn run(words: u32, both: bool) -> (u64, u64, usize) {
    let mut net = Network::new(SimConfig::reference());
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        // Writer and, if `both`, reader too: keep the FIFO full from the start.
        for i in 0..words {
            m.write(output_fifo(0), i);
            if both {
                let _ = m.read(input_fifo(0));
            }
        }
    });
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        for i in 0..words {
            if both {
                m.write(output_fifo(3), i);
            }
            let _ = m.read(input_fifo(3));
        }
    });
    net.connect((0, 0), (1, 3), LinkTiming::default())
        .expect("wiring");
    let out = net.run();
    out.result.as_ref().expect("the transfer runs");
    let words_done = out.links[0]
        .events
        .iter()
        .filter(|e| matches!(e, LinkEvent::Word(_)))
        .count();
    let handovers = out.links[0]
        .events
        .iter()
        .filter(|e| matches!(e, LinkEvent::Handover(_)))
        .count();
    let first = out.links[0].events.iter().find_map(|e| match e {
        LinkEvent::Word(w) => Some(w.start),
        _ => None,
    });
    let last = out.links[0].events.iter().rev().find_map(|e| match e {
        LinkEvent::Word(w) => Some(w.complete),
        _ => None,
    });
    (
        last.unwrap_or(0) - first.unwrap_or(0),
        words_done as u64,
        handovers,
    )
}

fn main() {
    let n = 100_000;
    for (name, both) in [("one direction", false), ("both directions", true)] {
        let (cycles, words, handovers) = run(n, both);
        let mb_s = words as f64 * 4.0 / seconds(cycles) / 1e6;
        println!(
            "{name:16} {words} words in {cycles} cycles ({:.3} ms): {mb_s:.2} MB/s, {handovers} token handovers, {:.2} cycles/word",
            seconds(cycles) * 1e3,
            cycles as f64 / words as f64
        );
    }
}
