//! The functional backend's comm ports, DMA and devices: the same programs as on the
//! timed emulator, with the same results and no clock.

use c40::memmap::{MemoryMap, LOCAL_SRAM_BASE};
use c40::periph::commport::{cpcr, input_fifo, output_fifo};
use c40::periph::dma::{ctrl, reg, DmaReg};
use c40::regs::{Iie, Interrupt};
use c40::Machine;
use c40_sim::device::{Device, DevicePort, Next};
use c40_sim::functional::FunctionalNetwork;
use c40_sim::{Network, Program, SimConfig, SimError, WaitReason};

const BUF: u32 = LOCAL_SRAM_BASE + 0x1000;
const OUT: u32 = LOCAL_SRAM_BASE + 0x2000;
const FLAG: u32 = LOCAL_SRAM_BASE + 0x700;

/// Sends `n` words on port 0 with the CPU, then reads `n` answers.
struct Sender(u32);
impl Program for Sender {
    fn run<M: Machine>(self, m: &mut M) {
        for i in 0..self.0 {
            m.write(output_fifo(0), 1000 + i);
        }
        for i in 0..self.0 {
            let v = m.read(input_fifo(0));
            m.write(OUT + i, v);
        }
    }
}

/// Echoes `n` words from port 3, each plus one.
struct Echo(u32);
impl Program for Echo {
    fn run<M: Machine>(self, m: &mut M) {
        for _ in 0..self.0 {
            let v = m.read(input_fifo(3));
            m.write(output_fifo(3), v + 1);
        }
    }
}

#[test]
fn words_cross_a_link_in_order_and_a_full_link_blocks_the_writer() {
    // 30 words: more than the 16 both FIFOs of one direction hold, so the echo blocks
    // on a full link back until the sender has written all and starts reading. (40
    // would deadlock, on the board as here: both directions full, both writers stalled.)
    let mut f = FunctionalNetwork::new();
    f.add_node(MemoryMap::PPDS, Sender(30));
    f.add_node(MemoryMap::PPDS, Echo(30));
    f.connect((0, 0), (1, 3)).unwrap();
    let out = f.run();
    out.result.unwrap();
    let mem = &out.cores[0].memory;
    for i in 0..30 {
        assert_eq!(mem.peek(OUT + i), Some(1001 + i), "word {i}");
    }
    assert_eq!(out.links[0].words, [30, 30]);

    // What the functional backend does not reproduce: the token protocol's deadlock.
    // On the timed emulator (as on the board) the echo takes the token to answer, fills
    // the sender's input FIFO while the sender is still writing, and then holds the
    // token mid-word with a full receiver: neither end can send again. Two untimed
    // queues have no token, so the same 30 words go through. Firmware must not rely on
    // this (the project's firmware drains its inputs by interrupt while it sends).
    let mut t = Network::new(SimConfig::default());
    t.add_node(MemoryMap::PPDS, Sender(30));
    t.add_node(MemoryMap::PPDS, Echo(30));
    t.connect((0, 0), (1, 3), Default::default()).unwrap();
    match t.run().result {
        Err(SimError::Deadlock { blocked, .. }) => assert_eq!(blocked.len(), 2),
        other => panic!("the timed emulator should deadlock: {other:?}"),
    }
    // 40 words fill both directions of the untimed link too: both backends deadlock.
    let mut f = FunctionalNetwork::new();
    f.add_node(MemoryMap::PPDS, Sender(40));
    f.add_node(MemoryMap::PPDS, Echo(40));
    f.connect((0, 0), (1, 3)).unwrap();
    match f.run().result {
        Err(SimError::Deadlock { blocked, .. }) => {
            assert_eq!(blocked[0].reason, WaitReason::OutputFifo { port: 0 });
            assert_eq!(blocked[1].reason, WaitReason::OutputFifo { port: 3 });
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_writer_with_no_reader_deadlocks_on_its_output_fifo() {
    let mut f = FunctionalNetwork::new();
    f.add_node(MemoryMap::PPDS, Sender(17));
    f.add_node(MemoryMap::PPDS, Echo(0));
    f.connect((0, 0), (1, 3)).unwrap();
    match f.run().result.unwrap_err() {
        SimError::Deadlock { blocked, .. } => {
            assert_eq!(blocked.len(), 1, "{blocked:?}");
            assert_eq!(blocked[0].node, 0);
            assert_eq!(blocked[0].reason, WaitReason::OutputFifo { port: 0 });
        }
        other => panic!("{other}"),
    }
}

#[test]
fn connect_refuses_what_the_timed_network_refuses() {
    let mut f = FunctionalNetwork::new();
    f.add_node(MemoryMap::PPDS, Echo(0));
    f.add_node(MemoryMap::PPDS, Echo(0));
    let both = f.connect((0, 0), (1, 1)).unwrap_err().to_string();
    assert!(both.contains("both own the token"), "{both}");
    let neither = f.connect((0, 3), (1, 4)).unwrap_err().to_string();
    assert!(neither.contains("neither owns"), "{neither}");
    f.connect((0, 0), (1, 3)).unwrap();
    let twice = f.connect((0, 0), (1, 4)).unwrap_err().to_string();
    assert!(twice.contains("already connected"), "{twice}");
    let none = f.connect((0, 6), (1, 4)).unwrap_err().to_string();
    assert!(none.contains("no comm port 6"), "{none}");
}

fn on_icrdy3<M: Machine>(m: &mut M) {
    let v = m.read(input_fifo(3));
    let n = m.read(FLAG);
    m.write(OUT + n, v);
    m.write(FLAG, n + 1);
}

/// Receives `n` words by the ICRDY3 interrupt while idling.
struct IrqReceiver(u32);
impl Program for IrqReceiver {
    fn run<M: Machine>(self, m: &mut M) {
        m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
        m.install_handler(Interrupt::IcRdy(3).vector(), on_icrdy3::<M>);
        m.set_iie(Iie(Interrupt::IcRdy(3).iie_mask().unwrap()));
        while m.read(FLAG) < self.0 {
            m.idle();
        }
        m.set_iie(Iie(0));
    }
}

/// Sends `n` words from memory on port 0 by DMA (split mode, primary half), waits for
/// DMAINT0, and notes the control register it read.
struct DmaSender(u32);

fn on_dmaint0<M: Machine>(m: &mut M) {
    let c = m.read(reg(0, DmaReg::Control));
    m.write(FLAG, c | 1);
}

impl Program for DmaSender {
    fn run<M: Machine>(self, m: &mut M) {
        for i in 0..self.0 {
            m.write(BUF + i, 0xA000 + i);
        }
        m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
        m.install_handler(Interrupt::DmaInt(0).vector(), on_dmaint0::<M>);
        m.set_iie(Iie(Interrupt::DmaInt(0).iie_mask().unwrap()));
        m.write(reg(0, DmaReg::Source), BUF);
        m.write(reg(0, DmaReg::SourceIndex), 1);
        m.write(reg(0, DmaReg::Count), self.0);
        let mut c = ctrl::set(ctrl::TCC, ctrl::TRANSFER_MODE, 0b01);
        c = ctrl::set(c, ctrl::START, ctrl::start::RUN);
        c |= ctrl::SPLIT_MODE;
        c = ctrl::set(c, ctrl::COM_PORT, 0);
        m.write(reg(0, DmaReg::Control), c);
        while m.read(FLAG) == 0 {
            m.idle();
        }
        m.set_iie(Iie(0));
    }
}

fn dma_pair<N: NetLike>(net: &mut N, words: u32) {
    net.node(DmaSender(words));
    net.node(IrqReceiver(words));
}

/// Both backends, so one test body builds the same network on each.
trait NetLike {
    fn node<P: Program>(&mut self, p: P);
}
impl NetLike for Network {
    fn node<P: Program>(&mut self, p: P) {
        self.add_node(MemoryMap::PPDS, p);
    }
}
impl NetLike for FunctionalNetwork {
    fn node<P: Program>(&mut self, p: P) {
        self.add_node(MemoryMap::PPDS, p);
    }
}

#[test]
fn a_dma_send_arrives_by_interrupt_on_both_backends_with_the_same_memory() {
    let words = 50;
    let mut f = FunctionalNetwork::new();
    dma_pair(&mut f, words);
    f.connect((0, 0), (1, 3)).unwrap();
    let fo = f.run();
    fo.result.unwrap();

    let mut t = Network::new(SimConfig::default());
    dma_pair(&mut t, words);
    t.connect((0, 0), (1, 3), Default::default()).unwrap();
    let to = t.run();
    to.result.unwrap();

    for i in 0..words {
        assert_eq!(
            fo.cores[1].memory.peek(OUT + i),
            Some(0xA000 + i),
            "word {i}"
        );
        assert_eq!(
            fo.cores[1].memory.peek(OUT + i),
            to.nodes[1].core.memory.peek(OUT + i)
        );
    }
    // The DMAINT0 routine saw the channel halted with TCINT set, on both.
    let (fc, tc) = (
        fo.cores[0].memory.peek(FLAG).unwrap(),
        to.nodes[0].core.memory.peek(FLAG).unwrap(),
    );
    assert_eq!(fc, tc, "{fc:#x} vs {tc:#x}");
    assert!(fc & ctrl::TCINT != 0);
    assert_eq!(ctrl::get(fc, ctrl::START), ctrl::start::HALT_TRANSFER);
}

/// A device that answers every word with its double, on its own clock.
struct Doubler {
    pending: Vec<u32>,
    runs: u32,
    last_now: u64,
}
impl Device for Doubler {
    fn run(&mut self, port: &mut DevicePort<'_>) -> Next {
        self.runs += 1;
        assert!(
            port.now() >= self.last_now,
            "a device's clock never goes back"
        );
        self.last_now = port.now();
        while let Some(w) = port.read() {
            self.pending.push(w * 2);
        }
        while let Some(&w) = self.pending.first() {
            if !port.write(w) {
                break;
            }
            self.pending.remove(0);
        }
        Next {
            // Ask for a time too, so the clock moves.
            at: if self.pending.is_empty() {
                c40_sim::time::NEVER
            } else {
                port.now() + 100
            },
            on_input: true,
            on_output: !self.pending.is_empty(),
        }
    }
    fn as_any(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

#[test]
fn a_device_serves_a_node_on_the_functional_backend() {
    let mut f = FunctionalNetwork::new();
    f.add_node(MemoryMap::PPDS, Sender(30));
    let dev = Doubler {
        pending: vec![],
        runs: 0,
        last_now: 0,
    };
    f.attach_device(0, 0, Box::new(dev)).unwrap();
    let mut out = f.run();
    out.result.unwrap();
    for i in 0..30 {
        assert_eq!(out.cores[0].memory.peek(OUT + i), Some(2 * (1000 + i)));
    }
    let d = out.devices[0].as_any().downcast_mut::<Doubler>().unwrap();
    assert!(d.runs > 1);
}

#[test]
fn halting_a_channel_is_refused_with_a_clear_error() {
    struct Halt;
    impl Program for Halt {
        fn run<M: Machine>(self, m: &mut M) {
            let v = m.read(c40::periph::commport::cpcr(1));
            m.write(c40::periph::commport::cpcr(1), v | cpcr::OCH);
        }
    }
    let mut f = FunctionalNetwork::new();
    f.add_node(MemoryMap::PPDS, Halt);
    let e = f.run().result.unwrap_err().to_string();
    assert!(
        e.contains("node 0") && e.contains("port 1") && e.contains("ICH/OCH"),
        "{e}"
    );
}

#[test]
fn a_spinning_node_is_stopped_by_the_call_limit() {
    struct Spin;
    impl Program for Spin {
        fn run<M: Machine>(self, m: &mut M) {
            while m.read(FLAG) == 0 {}
        }
    }
    let mut f = FunctionalNetwork::new().with_call_limit(100_000);
    f.add_node(MemoryMap::PPDS, Spin);
    match f.run().result.unwrap_err() {
        SimError::Runaway { node: 0, limit, .. } => assert_eq!(limit, 100_000),
        other => panic!("{other}"),
    }
}
