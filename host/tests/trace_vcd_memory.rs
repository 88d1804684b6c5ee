//! `ppds trace vcd` streams: the line changes of the window go to the output a stretch of
//! cycles at a time instead of being collected for the whole window first, so its memory
//! does not grow with the edges it writes. Measured with a counting allocator (this test
//! binary's only test, so nothing else allocates meanwhile).

use c40::cost::Overhead;
use c40::memmap::MemoryMap;
use c40::Machine;
use c40_sim::commport::LinkTiming;
use c40_sim::node::NodeCore;
use c40_sim::trace::file::{FileSink, TraceReader};
use c40_sim::trace::TraceHeader;
use c40_sim::{Network, SimConfig};
use ppds_host::trace::vcd as tvcd;
use ppds_protocol::port::{in_word, read_header, send_words};
use ppds_protocol::{Header, MsgType};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::RefCell;
use std::io::Write;
use std::rc::Rc;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = System.alloc(l);
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l);
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Counts the bytes written (the VCD itself is not kept).
#[derive(Default)]
struct Bytes(u64);

impl Write for Bytes {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0 += b.len() as u64;
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Node 0 sends `messages` IMAGE messages of 1000 words to node 1 on ports 0/3.
fn record(messages: u32, path: &std::path::Path) {
    let mut net = Network::new(SimConfig::reference());
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        let px: Vec<u32> = (0..1000).map(|i| 0x0101_0101 * (i % 200)).collect();
        for _ in 0..messages {
            send_words(m, 0, Header::new(1, MsgType::Image, 0, 1000), &px);
            m.charge_n(Overhead::Bookkeeping, 50);
        }
    });
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        for _ in 0..messages {
            let h = read_header(m, 3);
            for _ in 0..h.length {
                in_word(m, 3);
            }
        }
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    let sink = Rc::new(RefCell::new(FileSink::create(path).unwrap()));
    net.set_trace(Box::new(sink.clone()), TraceHeader::default());
    net.run().result.unwrap();
    sink.borrow_mut().close().unwrap();
}

#[test]
fn the_vcd_export_does_not_hold_the_windows_changes() {
    let dir = std::env::temp_dir().join(format!("ppds-trace-vcd-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("long.trace");
    // Enough that the window's changes are well above what the export holds back
    // (`vcd::STREAM_ABOVE_BYTES`).
    record(150, &path);
    let mut reader = TraceReader::open(&path).unwrap();
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let mut out = Bytes::default();
    let stats = tvcd::write_vcd(&mut reader, &tvcd::VcdOptions::default(), &mut out).unwrap();
    let peak = PEAK.load(Ordering::Relaxed) - before;
    let words: u64 = stats.links.iter().map(|l| l.words).sum();
    let edges: u64 = stats.links.iter().map(|l| l.edges).sum();
    assert_eq!(words, 150 * 1004);
    assert_eq!(stats.links[0].mismatches, 0);
    // Collected, each written line change took at least 32 bytes, all at once (here
    // about 2.5 million of them); streamed, what is held is the recorded actions and words of
    // the window (under 150 bytes a word, Vec slack included) and one stretch of changes.
    eprintln!(
        "{words} words, {edges} line changes, {} VCD bytes: peak {peak} bytes",
        out.0
    );
    assert!(edges * 32 > tvcd::STREAM_ABOVE_BYTES, "{edges}");
    assert!(
        (peak as u64) < edges * 32 / 2,
        "peak {peak} bytes for {edges} line changes ({words} words)"
    );
    std::fs::remove_dir_all(&dir).ok();
}
