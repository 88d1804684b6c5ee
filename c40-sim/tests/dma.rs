//! The DMA coprocessor through the emulated machine.

use c40::cost::Overhead;
use c40::memmap::{MemoryMap, LOCAL_SRAM_BASE, RAM0_BASE};
use c40::periph::commport::{input_fifo, output_fifo};
use c40::periph::dma::{ctrl, reg, DmaReg};
use c40::regs::{Die, Iie, Interrupt};
use c40::Machine;
use c40_sim::commport::LinkTiming;
use c40_sim::error::Fault;
use c40_sim::node::NodeCore;
use c40_sim::{Network, SimConfig, SimError, SimMachine};

fn core() -> NodeCore {
    NodeCore::new(MemoryMap::PPDS)
}

const DONE: u32 = LOCAL_SRAM_BASE + 0x700;

fn on_dmaint0(m: &mut SimMachine<'_>) {
    let t = m.now() as u32;
    m.write(DONE, t);
}

/// Facts §3.2 (TI "General-Purpose Applications" note): DMA channel 0 autoinitialises from
/// comm port 0 — the sender pushes the 7-word register image, then 0x20 data words that the
/// channel stores in RAM block 0, synchronised on ICRDY0 — and raises DMAINT0 at the end.
#[test]
fn the_app_note_autoinit_over_port_0_fills_ram_block_0() {
    let mut net = Network::new(SimConfig::reference());
    // Node 0: the sender, on port 3 (no token at reset).
    net.add_node_with(core(), |m| {
        let image = [0x00C4_0047, 0x0010_0041, 0, 0x20, RAM0_BASE, 1, 0x0010_0041];
        for w in image {
            m.write(output_fifo(3), w);
        }
        for i in 0..0x20u32 {
            m.write(output_fifo(3), 0x5A00 + i);
        }
    });
    // Node 1: the app note's receiver.
    net.add_node_with(core(), |m| {
        m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
        m.install_handler(Interrupt::DmaInt(0).vector(), on_dmaint0);
        m.write(reg(0, DmaReg::Control), 0x0004_054B);
        m.write(reg(0, DmaReg::Link), 0x0010_0041);
        m.write(reg(0, DmaReg::Control), 0x00C4_054B);
        m.set_die(Die(0x01));
        m.set_iie(Iie(1 << 25)); // EDMAINT0
        m.idle();
        let control = m.read(reg(0, DmaReg::Control));
        m.write(DONE + 1, control);
        m.set_iie(Iie(0));
    });
    net.connect((1, 0), (0, 3), LinkTiming::default()).unwrap();
    let out = net.run();
    out.result.unwrap();
    let rx = &out.nodes[1].core.memory;
    for i in 0..0x20u32 {
        assert_eq!(rx.peek(RAM0_BASE + i), Some(0x5A00 + i), "word {i}");
    }
    assert_eq!(
        rx.peek(RAM0_BASE + 0x20),
        Some(0),
        "nothing past the 0x20 words"
    );
    let control = rx.peek(DONE + 1).unwrap();
    // Transfer mode 01 stops the channel with START = 10; TCC raised TCINT (cleared by
    // this very read, which returns it set); STATUS shows the halt.
    assert_eq!(
        ctrl::get(control, ctrl::START),
        ctrl::start::HALT_TRANSFER,
        "{control:#x}"
    );
    assert!(control & ctrl::TCINT != 0, "{control:#x}");
    assert_eq!(ctrl::get(control, ctrl::STATUS), ctrl::start::HALT_TRANSFER);
    let done = rx.peek(DONE).unwrap() as u64;
    let last_word = out.links[0].words().map(|w| w.complete).max().unwrap();
    assert_eq!(out.links[0].words().count(), 39);
    assert!(
        done > last_word,
        "DMAINT0 at {done}, after the last word at {last_word}"
    );
}

/// Sends `n` words from memory with DMA channel `ch` in split mode on `port`, while the
/// CPU computes; returns when both are done.
fn dma_send(m: &mut SimMachine<'_>, port: u8, n: u32, compute: u32) {
    let src = LOCAL_SRAM_BASE + 0x1000;
    for i in 0..n {
        m.write(src + i, 0xC000 + i);
    }
    m.write(reg(0, DmaReg::Source), src);
    m.write(reg(0, DmaReg::SourceIndex), 1);
    m.write(reg(0, DmaReg::Count), n);
    let mut c = ctrl::SPLIT_MODE;
    c = ctrl::set(c, ctrl::COM_PORT, port as u32);
    c = ctrl::set(c, ctrl::TRANSFER_MODE, 0b01);
    c = ctrl::set(c, ctrl::START, ctrl::start::RUN);
    m.write(reg(0, DmaReg::Control), c);
    for _ in 0..compute {
        m.charge(Overhead::Bookkeeping);
    }
    // Wait for the channel to finish (poll its START field).
    while ctrl::get(m.read(reg(0, DmaReg::Control)), ctrl::START) == ctrl::start::RUN {
        m.charge(Overhead::Branch);
    }
}

fn dma_receive(m: &mut SimMachine<'_>, port: u8, n: u32, compute: u32) {
    let dst = LOCAL_SRAM_BASE + 0x2000;
    m.write(reg(0, DmaReg::Destination), dst);
    m.write(reg(0, DmaReg::DestinationIndex), 1);
    m.write(reg(0, DmaReg::AuxCount), n);
    let mut c = ctrl::SPLIT_MODE;
    c = ctrl::set(c, ctrl::COM_PORT, port as u32);
    c = ctrl::set(c, ctrl::AUX_TRANSFER_MODE, 0b01);
    c = ctrl::set(c, ctrl::AUX_START, ctrl::start::RUN);
    m.write(reg(0, DmaReg::Control), c);
    for _ in 0..compute {
        m.charge(Overhead::Bookkeeping);
    }
    while ctrl::get(m.read(reg(0, DmaReg::Control)), ctrl::AUX_START) == ctrl::start::RUN {
        m.charge(Overhead::Branch);
    }
}

fn cpu_send(m: &mut SimMachine<'_>, port: u8, n: u32, compute: u32) {
    for i in 0..n {
        m.write(output_fifo(port), 0xC000 + i);
    }
    for _ in 0..compute {
        m.charge(Overhead::Bookkeeping);
    }
}

fn cpu_receive(m: &mut SimMachine<'_>, port: u8, n: u32, compute: u32) {
    for i in 0..n {
        let v = m.read(input_fifo(port));
        m.write(LOCAL_SRAM_BASE + 0x2000 + i, v);
    }
    for _ in 0..compute {
        m.charge(Overhead::Bookkeeping);
    }
}

#[test]
fn a_dma_transfer_overlaps_computing() {
    let n = 200;
    let compute = 400; // 1200 cycles of CPU work on each side
    let run = |dma: bool| {
        let mut net = Network::new(SimConfig::reference());
        if dma {
            net.add_node_with(core(), move |m| dma_send(m, 0, n, compute));
            net.add_node_with(core(), move |m| dma_receive(m, 3, n, compute));
        } else {
            net.add_node_with(core(), move |m| cpu_send(m, 0, n, compute));
            net.add_node_with(core(), move |m| cpu_receive(m, 3, n, compute));
        }
        net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
        let out = net.run();
        out.result.unwrap();
        for i in 0..n {
            assert_eq!(
                out.nodes[1].core.memory.peek(LOCAL_SRAM_BASE + 0x2000 + i),
                Some(0xC000 + i)
            );
        }
        out.nodes.iter().map(|x| x.time).max().unwrap()
    };
    let with_cpu = run(false);
    let with_dma = run(true);
    // The link needs 5 cycles a word: 1000 cycles for 200 words, whoever feeds it. With the
    // CPU doing the copying, the 1200-cycle computations come after it: at least
    // 1000 + 1200. With DMA they run alongside: the sender fills its buffer (200 cycles),
    // then the transfer and the computing overlap, so the run takes about
    // 200 + max(1000, 1200) plus set-up and polling.
    let link = 5 * n as u64;
    let compute_cycles = 3 * compute as u64;
    assert!(with_cpu >= link + compute_cycles, "CPU-driven: {with_cpu}");
    assert!(
        with_dma <= n as u64 + compute_cycles.max(link) + 50,
        "DMA {with_dma} should overlap (CPU-driven {with_cpu})"
    );
    assert!(
        with_dma >= link,
        "DMA {with_dma} cannot beat the link time {link}"
    );
}

#[test]
fn an_undocumented_die_encoding_is_refused() {
    let mut net = Network::new(SimConfig::default());
    net.add_node_with(core(), |m| {
        m.write(reg(2, DmaReg::Source), LOCAL_SRAM_BASE);
        m.write(reg(2, DmaReg::Destination), LOCAL_SRAM_BASE + 100);
        m.write(reg(2, DmaReg::Count), 4);
        m.set_die(Die(0b010 << 8)); // channel 2 read sync = 2: not documented
        let c = ctrl::set(ctrl::READ_SYNC, ctrl::START, ctrl::start::RUN);
        m.write(reg(2, DmaReg::Control), c);
        m.charge(Overhead::Call);
        m.charge(Overhead::Call);
    });
    match net.run().result.unwrap_err() {
        SimError::Fault {
            node: 0,
            fault: Fault::Unsupported { what },
            ..
        } => {
            assert!(
                what.contains("channel 2") && what.contains("encoding 2"),
                "{what}"
            )
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_memory_to_memory_block_copy_takes_two_accesses_a_word() {
    let mut net = Network::new(SimConfig::default());
    net.add_node_with(core(), |m| {
        for i in 0..10 {
            m.write(LOCAL_SRAM_BASE + 0x100 + i, i * 3);
        }
        m.write(reg(1, DmaReg::Source), LOCAL_SRAM_BASE + 0x100);
        m.write(reg(1, DmaReg::SourceIndex), 1);
        m.write(reg(1, DmaReg::Destination), RAM0_BASE);
        m.write(reg(1, DmaReg::DestinationIndex), 1);
        m.write(reg(1, DmaReg::Count), 10);
        let start = m.now();
        let c = ctrl::set(
            ctrl::set(0, ctrl::TRANSFER_MODE, 0b01),
            ctrl::START,
            ctrl::start::RUN,
        );
        m.write(reg(1, DmaReg::Control), c);
        m.write(LOCAL_SRAM_BASE + 0x200, start as u32);
        while ctrl::get(m.read(reg(1, DmaReg::Control)), ctrl::START) == ctrl::start::RUN {}
        let end = m.now();
        m.write(LOCAL_SRAM_BASE + 0x201, end as u32);
    });
    let out = net.run();
    out.result.unwrap();
    let mem = &out.nodes[0].core.memory;
    for i in 0..10 {
        assert_eq!(mem.peek(RAM0_BASE + i), Some(i * 3));
    }
    let start = mem.peek(LOCAL_SRAM_BASE + 0x200).unwrap();
    let end = mem.peek(LOCAL_SRAM_BASE + 0x201).unwrap();
    // The control write (1 cycle + 1 peripheral wait) takes effect at start + 2; then 10
    // transfers of a 1-cycle read and a 1-cycle write, the last write at start + 21. The
    // CPU's poll that sees the channel stopped ends a few cycles later.
    assert!(
        end >= start + 21 && end <= start + 30,
        "start {start} end {end}"
    );
}

/// A slow reader on a comm port, like the PC's printer-port card: one word every
/// `period` cycles.
struct SlowReader {
    period: u64,
    got: Vec<(u64, u32)>,
}

impl c40_sim::device::Device for SlowReader {
    fn run(&mut self, port: &mut c40_sim::device::DevicePort<'_>) -> c40_sim::device::Next {
        let now = port.now();
        if let Some(w) = port.read() {
            self.got.push((now, w));
            return c40_sim::device::Next::at(now + self.period);
        }
        c40_sim::device::Next::on_input()
    }
    fn as_any(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

/// The printer-port pipeline in small: node 0 computes while its DMA sends a block to
/// node 1, whose DMA forwards the words (input FIFO → output FIFO) to a slow device.
/// Every FIFO in the chain is full most of the time, so each word moves only when the
/// device takes one. The coprocessors run at their own times while their CPUs run ahead
/// by the quantum (`sched::DmaSlot`), so the word times are the same at every quantum,
/// and no action reaches a link late.
#[test]
fn a_flow_controlled_dma_pipeline_has_the_same_timing_at_every_quantum() {
    let words = 60u32;
    let run = |q: u64| {
        let mut net = Network::new(SimConfig::default().with_quantum(q));
        net.add_node_with(core(), move |m| {
            dma_send(m, 0, words, 40_000);
        });
        net.add_node_with(core(), move |m| {
            // Channel 0, unified: input FIFO of port 3 → output FIFO of port 4.
            m.write(reg(0, DmaReg::Source), input_fifo(3));
            m.write(reg(0, DmaReg::SourceIndex), 0);
            m.write(reg(0, DmaReg::Destination), output_fifo(4));
            m.write(reg(0, DmaReg::DestinationIndex), 0);
            m.write(reg(0, DmaReg::Count), words);
            let c = ctrl::set(
                ctrl::set(0, ctrl::TRANSFER_MODE, 0b01),
                ctrl::START,
                ctrl::start::RUN,
            );
            m.write(reg(0, DmaReg::Control), c);
            // The CPU computes meanwhile, then waits for the channel to finish.
            for _ in 0..5_000 {
                m.charge(Overhead::Bookkeeping);
            }
            while ctrl::get(m.read(reg(0, DmaReg::Control)), ctrl::START) == ctrl::start::RUN {
                m.charge(Overhead::Branch);
            }
        });
        net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
        net.attach_device(
            1,
            4,
            Box::new(SlowReader {
                period: 600,
                got: vec![],
            }),
        )
        .unwrap();
        let mut out = net.run();
        out.result.unwrap();
        for l in &out.links {
            assert_eq!(
                l.late_actions, 0,
                "quantum {q}: late actions on {:?}",
                l.ends
            );
        }
        let dev = out.devices[0]
            .as_any()
            .downcast_mut::<SlowReader>()
            .unwrap();
        std::mem::take(&mut dev.got)
    };
    let reference = run(5);
    assert_eq!(reference.len(), words as usize);
    assert_eq!(reference[0].1, 0xC000);
    // The device paces the chain: one word every 600 cycles once it is full.
    assert!(reference
        .windows(2)
        .skip(20)
        .all(|w| w[1].0 - w[0].0 == 600));
    for q in [20, 500, 5_000, 100_000] {
        assert_eq!(run(q), reference, "quantum {q}");
    }
}

/// Runs DMA channel 0 (unified, transfer mode 01, TCC) from `src` to `dst` (address,
/// index) for `count` words, and waits in IDLE for its DMAINT0.
fn channel_0_then_idle(m: &mut SimMachine<'_>, src: (u32, u32), dst: (u32, u32), count: u32) {
    m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
    m.install_handler(Interrupt::DmaInt(0).vector(), on_dmaint0);
    m.set_iie(Iie(1 << 25)); // EDMAINT0
    m.write(reg(0, DmaReg::Source), src.0);
    m.write(reg(0, DmaReg::SourceIndex), src.1);
    m.write(reg(0, DmaReg::Destination), dst.0);
    m.write(reg(0, DmaReg::DestinationIndex), dst.1);
    m.write(reg(0, DmaReg::Count), count);
    let c = ctrl::set(
        ctrl::set(ctrl::TCC, ctrl::TRANSFER_MODE, 0b01),
        ctrl::START,
        ctrl::start::RUN,
    );
    m.write(reg(0, DmaReg::Control), c);
    m.idle();
}

/// The same pipeline, timed word by word, with both CPUs in IDLE (as the ray tracer's root
/// waits while it forwards): a stalled channel goes on at the cycle its FIFO changes, not
/// when something else next happens on the machine. Once the chain is full, each word the
/// device takes frees a place in every FIFO upstream, one after the other: node 1's output
/// FIFO, so its channel writes the word it holds and reads the next from port 3, so a word
/// from node 0 completes into that FIFO a fixed few cycles after the device's read. A
/// channel woken late (by a later link change than the one that gave it room) makes that
/// delay grow towards the device's period.
#[test]
fn a_stalled_channel_goes_on_at_the_cycle_its_fifo_has_room() {
    let words = 60u32;
    let period = 600;
    let run = |q: u64| {
        let mut net = Network::new(SimConfig::default().with_quantum(q));
        // Both CPUs wait in IDLE for their channel's DMAINT0 (as the ray tracer's root
        // does while it forwards): nothing else on the machine looks at the links.
        net.add_node_with(core(), move |m| {
            let src = LOCAL_SRAM_BASE + 0x1000;
            for i in 0..words {
                m.write(src + i, 0xC000 + i);
            }
            channel_0_then_idle(m, (src, 1), (output_fifo(0), 0), words);
        });
        net.add_node_with(core(), move |m| {
            channel_0_then_idle(m, (input_fifo(3), 0), (output_fifo(4), 0), words);
        });
        let upstream = net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
        net.attach_device(
            1,
            4,
            Box::new(SlowReader {
                period,
                got: vec![],
            }),
        )
        .unwrap();
        let mut out = net.run();
        out.result.unwrap();
        let arrivals: Vec<u64> = out.links[upstream].words().map(|w| w.complete).collect();
        let dev = out.devices[0]
            .as_any()
            .downcast_mut::<SlowReader>()
            .unwrap();
        let reads: Vec<u64> = dev.got.iter().map(|&(t, _)| t).collect();
        (reads, arrivals)
    };
    let w = LinkTiming::default().word_cycles;
    for q in [0, 5, 2_000] {
        let (reads, arrivals) = run(q);
        assert_eq!(reads.len(), words as usize, "quantum {q}");
        assert_eq!(arrivals.len(), words as usize, "quantum {q}");
        // Once the chain is full (from word 30 on), each upstream word is let in by the
        // device's latest read before it.
        let delays: Vec<u64> = arrivals[30..]
            .iter()
            .map(|&a| {
                let r = reads
                    .iter()
                    .rev()
                    .find(|&&r| r <= a)
                    .expect("a read before");
                a - r
            })
            .collect();
        assert!(
            delays.iter().all(|&d| d == delays[0]),
            "quantum {q}: delays from a read to the upstream arrival it allows: {delays:?}"
        );
        assert!(
            delays[0] < 4 * w,
            "quantum {q}: an upstream word arrives {} cycles after the read that made room \
             (word time {w})",
            delays[0]
        );
    }
}
