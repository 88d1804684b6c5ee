//! What recording a trace costs: a busy two-node link run with and without a `FileSink`.
//!
//! Node 0 streams words to node 1 over port 0 ↔ port 3 and node 1 answers every eighth
//! with one word back, so the link carries both directions and token handovers. The same
//! run is timed three ways — no trace, a `FileSink`, and a sink that drops every event
//! (what the emulator's calls cost by themselves) — best of `REPEATS`, and the file's
//! size per event is printed.
//!
//! ```text
//! cargo run --release -p c40-sim --example trace_cost [WORDS]
//! ```

use c40::memmap::{MemoryMap, LOCAL_SRAM_BASE};
use c40::periph::commport::{input_fifo, output_fifo};
use c40::Machine;
use c40_sim::commport::LinkTiming;
use c40_sim::node::NodeCore;
use c40_sim::trace::file::FileSink;
use c40_sim::trace::{TraceEvent, TraceHeader, TraceSink};
use c40_sim::{Network, SimConfig};
use std::cell::RefCell;
use std::rc::Rc;
use std::time::{Duration, Instant};

const REPEATS: usize = 3;

fn network(words: u32) -> Network {
    let mut net = Network::new(SimConfig::reference());
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        for i in 0..words {
            m.write(output_fifo(0), i);
            if i % 8 == 7 {
                let v = m.read(input_fifo(0));
                m.write(LOCAL_SRAM_BASE, v);
            }
        }
    });
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        for i in 0..words {
            let v = m.read(input_fifo(3));
            if i % 8 == 7 {
                m.write(output_fifo(3), v);
            }
        }
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    net
}

/// Counts events and drops them.
#[derive(Default)]
struct Count(u64);

impl TraceSink for Count {
    fn begin(&mut self, _: &TraceHeader) {}
    fn event(&mut self, e: &TraceEvent) {
        std::hint::black_box(e);
        self.0 += 1;
    }
}

fn best(mut f: impl FnMut() -> Duration) -> Duration {
    (0..REPEATS).map(|_| f()).min().unwrap_or_default()
}

fn main() {
    let words: u32 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200_000);
    let path = std::env::temp_dir().join(format!("ppds-trace-cost-{}.trace", std::process::id()));
    let header = || TraceHeader {
        seed: 0,
        config: vec![("example".into(), "trace_cost".into())],
        ..Default::default()
    };

    let plain = best(|| {
        let net = network(words);
        let t = Instant::now();
        let out = net.run();
        let d = t.elapsed();
        out.result.unwrap();
        d
    });
    let mut events = 0;
    let counted = best(|| {
        let mut net = network(words);
        let sink = Rc::new(RefCell::new(Count::default()));
        net.set_trace(Box::new(sink.clone()), header());
        let t = Instant::now();
        net.run().result.unwrap();
        let d = t.elapsed();
        events = sink.borrow().0;
        d
    });
    let mut bytes = 0;
    let filed = best(|| {
        let mut net = network(words);
        let sink = Rc::new(RefCell::new(FileSink::create(&path).unwrap()));
        net.set_trace(Box::new(sink.clone()), header());
        let t = Instant::now();
        net.run().result.unwrap();
        let stats = sink.borrow_mut().close().unwrap();
        let d = t.elapsed();
        bytes = stats.bytes;
        d
    });
    // The writer's own work: read the file back, then encode it again into memory.
    let all = c40_sim::trace::file::TraceReader::open(&path)
        .unwrap()
        .read_all()
        .unwrap();
    let encode = best(|| {
        let mut buf = Vec::with_capacity(bytes as usize);
        let t = Instant::now();
        c40_sim::trace::file::write_trace(&mut buf, &header(), &all).unwrap();
        std::hint::black_box(&buf);
        t.elapsed()
    });
    let _ = std::fs::remove_file(&path);

    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let over = |d: Duration| (d.as_secs_f64() / plain.as_secs_f64() - 1.0) * 100.0;
    println!(
        "trace cost: {words} words one way, {} back, best of {REPEATS}",
        words / 8
    );
    println!("  no trace        {:9.1} ms", ms(plain));
    println!(
        "  counting sink   {:9.1} ms  ({:+.1} %)",
        ms(counted),
        over(counted)
    );
    println!(
        "  FileSink        {:9.1} ms  ({:+.1} %, file closed)",
        ms(filed),
        over(filed)
    );
    println!(
        "  encoding alone  {:9.1} ms  ({:.0} ns/event, into memory)",
        ms(encode),
        encode.as_secs_f64() * 1e9 / events.max(1) as f64
    );
    println!(
        "  {events} events, {bytes} bytes: {:.1} bytes/event, {:.1} bytes/word, {:.0} ns/event recorded",
        bytes as f64 / events.max(1) as f64,
        bytes as f64 / (words + words / 8).max(1) as f64,
        (filed.as_secs_f64() - plain.as_secs_f64()) * 1e9 / events.max(1) as f64
    );
}
