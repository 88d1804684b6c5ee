//! Comm ports through the emulated machine: blocking FIFO access, level interrupts,
//! CPCR, deadlocks, and exactness of the reference quantum on real firmware traffic.

use c40::cost::Overhead;
use c40::memmap::{MemoryMap, LOCAL_SRAM_BASE};
use c40::periph::commport::{cpcr, input_fifo, output_fifo};
use c40::regs::{Iie, Interrupt};
use c40::Machine;
use c40_sim::commport::{LinkEvent, LinkTiming};
use c40_sim::error::WaitReason;
use c40_sim::node::NodeCore;
use c40_sim::{Network, SimConfig, SimError, SimMachine};

fn core() -> NodeCore {
    NodeCore::new(MemoryMap::PPDS)
}

/// Two nodes joined node 0 port 0 ↔ node 1 port 3 (node 0 owns the token).
fn pair(cfg: SimConfig) -> Network {
    let mut net = Network::new(cfg);
    net.add_node_with(core(), |_| {});
    net.add_node_with(core(), |_| {});
    net
}

fn pingpong_net(cfg: SimConfig, rounds: u32) -> Network {
    let mut net = Network::new(cfg);
    net.add_node_with(core(), move |m| {
        for i in 0..rounds {
            m.write(output_fifo(0), i);
            let back = m.read(input_fifo(0));
            m.write(LOCAL_SRAM_BASE + i, back);
        }
    });
    net.add_node_with(core(), move |m| {
        for _ in 0..rounds {
            let v = m.read(input_fifo(3));
            m.write(output_fifo(3), v + 1000);
        }
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    net
}

#[test]
fn a_pingpong_takes_the_hand_computed_time() {
    // Hand computation (W = 5, H = 2; a peripheral access costs 2 cycles and takes effect
    // at its end; a word completing at c is seen by an access at c + 1):
    // round 1: node 0's write lands at 2; it owns the token: the word runs 2–7; node 1 sees
    // it at 8. Node 1's reply lands at 10; it has no token: CREQ at 10, grant at 10, token at
    // 12, word 12–17; node 0's blocked read returns at 18.
    // Later rounds: node 0 stores the answer (1 cycle) and writes (2): CREQ 3 cycles after
    // its read returned; handover 2, word 5, seen 1 later; node 1's write 2, handover 2,
    // word 5, seen 1 later: 21 cycles a round. Ten rounds: 18 + 9·21 = 207, then the tenth
    // store: 208.
    for q in [0, 5] {
        let out = pingpong_net(SimConfig::default().with_quantum(q), 10).run();
        out.result.as_ref().unwrap();
        assert_eq!(out.nodes[0].time, 208, "quantum {q}");
        for i in 0..10 {
            assert_eq!(
                out.nodes[0].core.memory.peek(LOCAL_SRAM_BASE + i),
                Some(i + 1000)
            );
        }
        let words = out.links[0]
            .events
            .iter()
            .filter(|e| matches!(e, LinkEvent::Word(_)))
            .count();
        let handovers = out.links[0].events.len() - words;
        assert_eq!((words, handovers), (20, 19));
    }
}

#[test]
fn blocking_accesses_are_exact_at_any_quantum() {
    let reference = pingpong_net(SimConfig::reference(), 25).run();
    for q in [0, 1, 37, 1000, 100_000] {
        let out = pingpong_net(SimConfig::default().with_quantum(q), 25).run();
        out.result.unwrap();
        assert_eq!(out.nodes[0].time, reference.nodes[0].time, "quantum {q}");
        assert_eq!(
            out.links[0].events, reference.links[0].events,
            "quantum {q}"
        );
    }
}

fn on_icrdy3(m: &mut SimMachine<'_>) {
    let t = m.now();
    let v = m.read(input_fifo(3));
    let n = m.read(LOCAL_SRAM_BASE + 0x500);
    m.write(LOCAL_SRAM_BASE + 0x501 + 2 * n, v);
    m.write(LOCAL_SRAM_BASE + 0x502 + 2 * n, t as u32);
    m.write(LOCAL_SRAM_BASE + 0x500, n + 1);
}

#[test]
fn an_icrdy_interrupt_is_taken_when_a_word_arrives() {
    let mut net = Network::new(SimConfig::reference());
    net.add_node_with(core(), |m| {
        for _ in 0..40 {
            m.charge(Overhead::Bookkeeping); // 120 cycles
        }
        m.write(output_fifo(0), 0xAB); // lands at 122, completes 127
    });
    net.add_node_with(core(), |m| {
        m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
        m.install_handler(Interrupt::IcRdy(3).vector(), on_icrdy3);
        m.set_iie(Iie(Iie::ALL_ICRDY));
        m.idle();
        m.set_iie(Iie(0));
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    let out = net.run();
    out.result.unwrap();
    let mem = &out.nodes[1].core.memory;
    assert_eq!(mem.peek(LOCAL_SRAM_BASE + 0x500), Some(1));
    assert_eq!(mem.peek(LOCAL_SRAM_BASE + 0x501), Some(0xAB));
    // Visible at 128; the IDLE node takes it at once: service 46 + vector fetch 1.
    let service = Overhead::InterruptService.cycles();
    assert_eq!(mem.peek(LOCAL_SRAM_BASE + 0x502), Some(128 + service + 1));
}

fn on_icfull3(m: &mut SimMachine<'_>) {
    let t = m.now();
    // Record the time and drain the FIFO, so that the level goes off again.
    m.write(LOCAL_SRAM_BASE + 0x502, t as u32);
    for k in 0..8 {
        let v = m.read(input_fifo(3));
        m.write(LOCAL_SRAM_BASE + 0x510 + k, v);
    }
    m.set_iie(Iie(0));
}

#[test]
fn an_idle_node_wakes_when_its_input_fifo_fills() {
    // ICFULL is a level with no word of its own: the IDLE node must be woken by the
    // word that fills the FIFO, not only by the deadline it computed when it went idle
    // (when no word was known yet). Node 0 sends 8 words from cycle 122 on; they complete
    // 5 cycles apart, the first at 127: the eighth at 162, seen at 163.
    for cfg in [SimConfig::reference(), SimConfig::default()] {
        let quantum = cfg.quantum;
        let mut net = Network::new(cfg);
        net.add_node_with(core(), |m| {
            for _ in 0..40 {
                m.charge(Overhead::Bookkeeping); // 120 cycles
            }
            for k in 0..8 {
                m.write(output_fifo(0), 0xC0 + k);
            }
        });
        net.add_node_with(core(), |m| {
            m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
            m.install_handler(Interrupt::IcFull(3).vector(), on_icfull3);
            m.set_iie(Iie(Interrupt::IcFull(3).iie_mask().unwrap()));
            m.idle();
        });
        net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
        let out = net.run();
        out.result.as_ref().unwrap();
        let last = out.links[0].words().map(|w| w.complete).max().unwrap();
        let mem = &out.nodes[1].core.memory;
        let service = Overhead::InterruptService.cycles();
        assert_eq!(
            mem.peek(LOCAL_SRAM_BASE + 0x502),
            Some((last + 1) as u32 + service + 1),
            "quantum {quantum}: the handler starts when the eighth word (complete at {last}) is seen"
        );
        for k in 0..8 {
            assert_eq!(mem.peek(LOCAL_SRAM_BASE + 0x510 + k), Some(0xC0 + k));
        }
    }
}

#[test]
fn cpcr_reads_show_the_token_moving() {
    let mut net = Network::new(SimConfig::default().with_quantum(1000));
    net.add_node_with(core(), |m| {
        let before = m.read(c40::periph::commport::cpcr(0));
        m.write(LOCAL_SRAM_BASE, before);
        for _ in 0..20 {
            m.charge(Overhead::Bookkeeping);
        }
        let after = m.read(c40::periph::commport::cpcr(0));
        m.write(LOCAL_SRAM_BASE + 1, after);
    });
    net.add_node_with(core(), |m| {
        m.write(output_fifo(3), 5); // requests the token at 2; it arrives at 4
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    let out = net.run();
    out.result.unwrap();
    let mem = &out.nodes[0].core.memory;
    assert_eq!(
        mem.peek(LOCAL_SRAM_BASE).unwrap() & cpcr::PORT_DIR,
        0,
        "node 0 owns the token at reset"
    );
    let after = mem.peek(LOCAL_SRAM_BASE + 1).unwrap();
    assert_eq!(
        after & cpcr::PORT_DIR,
        cpcr::PORT_DIR,
        "the token moved to node 1: {after:#x}"
    );
    assert_eq!(
        cpcr::decode_level((after & cpcr::INPUT_LEVEL) >> cpcr::INPUT_LEVEL_SHIFT),
        1
    );
}

#[test]
fn two_nodes_reading_each_other_deadlock_with_both_reasons() {
    let mut net = pair(SimConfig::default());
    drop(net);
    net = Network::new(SimConfig::default());
    net.add_node_with(core(), |m| {
        m.read(input_fifo(0));
    });
    net.add_node_with(core(), |m| {
        m.charge(Overhead::Call);
        m.read(input_fifo(3));
    });
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    let out = net.run();
    match out.result.unwrap_err() {
        SimError::Deadlock { blocked, .. } => {
            assert_eq!(blocked.len(), 2);
            assert_eq!(blocked[0].reason, WaitReason::InputFifo { port: 0 });
            assert_eq!(blocked[1].reason, WaitReason::InputFifo { port: 3 });
            assert_eq!(blocked[1].time, 15);
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_full_fifo_to_nowhere_blocks_the_writer() {
    let mut net = Network::new(SimConfig::default());
    net.add_node_with(core(), |m| {
        for i in 0..9 {
            m.write(output_fifo(1), i); // port 1 is not connected
        }
    });
    match net.run().result.unwrap_err() {
        SimError::Deadlock { blocked, .. } => {
            assert_eq!(blocked[0].reason, WaitReason::OutputFifo { port: 1 })
        }
        other => panic!("{other}"),
    }
}

#[test]
fn bad_wiring_is_refused_with_a_clear_message() {
    let mut net = pair(SimConfig::default());
    let e = net
        .connect((0, 0), (1, 1), LinkTiming::default())
        .unwrap_err();
    assert!(e.to_string().contains("both own the token"), "{e}");
    let e = net
        .connect((0, 3), (1, 4), LinkTiming::default())
        .unwrap_err();
    assert!(e.to_string().contains("neither owns the token"), "{e}");
    net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
    let e = net
        .connect((0, 0), (1, 4), LinkTiming::default())
        .unwrap_err();
    assert!(e.to_string().contains("already connected"), "{e}");
    let e = net
        .connect((0, 7), (1, 4), LinkTiming::default())
        .unwrap_err();
    assert!(e.to_string().contains("no comm port 7"), "{e}");
}

/// Firmware that mixes computing, sending, polling and interrupt-driven receiving, from a
/// seed, so that the quantum's effect shows on realistic traffic.
mod mixed {
    use super::*;
    use c40_sim::commport::traffic::Rng;

    fn on_icrdy(m: &mut SimMachine<'_>) {
        let v = m.read(input_fifo(3));
        let sum = m.read(LOCAL_SRAM_BASE + 0x600);
        m.write(LOCAL_SRAM_BASE + 0x600, sum.wrapping_add(v));
        let n = m.read(LOCAL_SRAM_BASE + 0x601);
        m.write(LOCAL_SRAM_BASE + 0x601, n + 1);
    }

    /// Sends `words` words with random computing between them; after every 8th word it
    /// waits for the receiver's answer. Race-free: what is sent and answered does not
    /// depend on timing, only when.
    fn sender(m: &mut SimMachine<'_>, seed: u64, words: u32) {
        let mut r = Rng::new(seed);
        for i in 0..words {
            for _ in 0..(r.next_u64() % 30) {
                m.charge(Overhead::Bookkeeping);
            }
            m.write(output_fifo(0), i.wrapping_mul(2654435761));
            if i % 8 == 7 {
                let _ = m.read(input_fifo(0));
            }
        }
    }

    /// Receives by interrupt while computing; answers each completed group of 8 words.
    fn receiver(m: &mut SimMachine<'_>, seed: u64, words: u32) {
        let mut r = Rng::new(seed ^ 99);
        m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
        m.install_handler(Interrupt::IcRdy(3).vector(), on_icrdy);
        m.set_iie(Iie(Iie::ALL_ICRDY));
        m.enable_interrupts();
        let mut answered = 0;
        loop {
            let n = m.read(LOCAL_SRAM_BASE + 0x601);
            if n >= words && answered == words / 8 {
                break;
            }
            for _ in 0..(r.next_u64() % 50) {
                m.charge(Overhead::Bookkeeping);
            }
            if answered < n / 8 {
                m.write(output_fifo(3), n);
                answered += 1;
            }
        }
        m.disable_interrupts();
    }

    fn run(seed: u64, q: u64) -> c40_sim::RunOutcome {
        let words = 60;
        let mut net = Network::new(SimConfig::default().with_quantum(q));
        net.add_node_with(core(), move |m| sender(m, seed, words));
        net.add_node_with(core(), move |m| receiver(m, seed, words));
        net.connect((0, 0), (1, 3), LinkTiming::default()).unwrap();
        net.run()
    }

    #[test]
    fn the_reference_quantum_is_exact_on_mixed_traffic() {
        // One word time of run-ahead gives bit-identical link traffic and node clocks to
        // strict time order (quantum 0), because the link's lookahead is one word time.
        for seed in 0..12 {
            let exact = run(seed, 0);
            let reference = run(seed, c40_sim::WORD_TIME);
            exact.result.as_ref().unwrap();
            reference.result.as_ref().unwrap();
            assert_eq!(
                exact.result.is_ok(),
                reference.result.is_ok(),
                "seed {seed}"
            );
            assert_eq!(
                exact.links[0].events, reference.links[0].events,
                "seed {seed}"
            );
            let t = |o: &c40_sim::RunOutcome| o.nodes.iter().map(|n| n.time).collect::<Vec<_>>();
            assert_eq!(t(&exact), t(&reference), "seed {seed}");
            assert_eq!(reference.links[0].late_actions, 0);
        }
    }

    #[test]
    fn a_large_quantum_changes_timing_but_not_what_is_computed() {
        let mut differs = 0;
        for seed in 0..12 {
            let exact = run(seed, 0);
            let loose = run(seed, 2000);
            exact.result.as_ref().unwrap();
            loose.result.as_ref().unwrap();
            let words = |o: &c40_sim::RunOutcome| {
                o.links[0]
                    .words()
                    .filter(|w| w.from == c40_sim::commport::End::A)
                    .count()
            };
            assert_eq!(
                words(&exact),
                words(&loose),
                "seed {seed}: the words sent are the same"
            );
            let sum =
                |o: &c40_sim::RunOutcome| o.nodes[1].core.memory.peek(LOCAL_SRAM_BASE + 0x600);
            assert_eq!(sum(&exact), sum(&loose));
            if exact.nodes[1].time != loose.nodes[1].time {
                differs += 1;
            }
        }
        assert!(
            differs > 0,
            "a 2000-cycle quantum should change some timing"
        );
    }
}
