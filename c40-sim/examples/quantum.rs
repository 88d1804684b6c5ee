//! Measurement command for the quantum knob (issue 3): the same firmware at several
//! quanta, with its emulated timing error against the exact order (quantum 0) and its
//! host time.
//!
//! Two workloads: the global-SRAM ping-pong of the scheduler tests (shared memory is
//! exact only at quantum 0), and interrupt-driven comm-port traffic between two
//! computing nodes (exact up to one word time, the link's lookahead).
//!
//! `cargo run --release -p c40-sim --example quantum`

use c40::cost::Overhead;
use c40::memmap::{MemoryMap, GLOBAL_SRAM_BASE, LOCAL_SRAM_BASE};
use c40::periph::commport::{input_fifo, output_fifo};
use c40::regs::{Iie, Interrupt};
use c40::Machine;
use c40_sim::commport::traffic::Rng;
use c40_sim::commport::LinkTiming;
use c40_sim::node::NodeCore;
use c40_sim::{Network, SimConfig, SimMachine};
use std::time::Instant;

fn pingpong<M: Machine>(m: &mut M, me: u32, rounds: u32) {
    for i in 1..=rounds {
        if me == 0 {
            m.write(GLOBAL_SRAM_BASE, i);
            while m.read(GLOBAL_SRAM_BASE + 1) != i {
                m.charge(Overhead::Branch);
            }
        } else {
            while m.read(GLOBAL_SRAM_BASE) != i {
                m.charge(Overhead::Branch);
            }
            m.write(GLOBAL_SRAM_BASE + 1, i);
        }
        for _ in 0..20 {
            m.charge(Overhead::Bookkeeping);
        }
    }
}

fn sram(q: u64) -> u64 {
    let mut net = Network::new(SimConfig::default().with_quantum(q)).with_global_sram(16);
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), |m| pingpong(m, 0, 2000));
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), |m| pingpong(m, 1, 2000));
    let out = net.run();
    out.result.as_ref().expect("the ping-pong runs");
    out.end_time()
}

fn on_icrdy(m: &mut SimMachine<'_>) {
    let v = m.read(input_fifo(3));
    let n = m.read(LOCAL_SRAM_BASE + 0x601);
    m.write(LOCAL_SRAM_BASE + 0x600, v);
    m.write(LOCAL_SRAM_BASE + 0x601, n + 1);
}

fn traffic(q: u64) -> u64 {
    let words = 20_000u32;
    let mut net = Network::new(SimConfig::default().with_quantum(q).without_link_events());
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        let mut r = Rng::new(1);
        for i in 0..words {
            for _ in 0..(r.next_u64() % 40) {
                m.charge(Overhead::Bookkeeping);
            }
            m.write(output_fifo(0), i);
        }
    });
    net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
        let mut r = Rng::new(2);
        m.set_ivtp(LOCAL_SRAM_BASE + 0x200);
        m.install_handler(Interrupt::IcRdy(3).vector(), on_icrdy);
        m.set_iie(Iie(Iie::ALL_ICRDY));
        m.enable_interrupts();
        while m.read(LOCAL_SRAM_BASE + 0x601) < words {
            for _ in 0..(r.next_u64() % 60) {
                m.charge(Overhead::Bookkeeping);
            }
        }
        m.disable_interrupts();
    });
    net.connect((0, 0), (1, 3), LinkTiming::default())
        .expect("wiring");
    let out = net.run();
    out.result.as_ref().expect("the traffic runs");
    out.end_time()
}

fn main() {
    for (name, f) in [
        ("global SRAM ping-pong", sram as fn(u64) -> u64),
        ("comm-port traffic with interrupts", traffic),
    ] {
        println!("{name}");
        println!(
            "{:>10} {:>14} {:>10} {:>10}",
            "quantum", "end (cycles)", "error", "host ms"
        );
        let mut exact = 0;
        for q in [0u64, 1, 5, 20, 100, 1000, 10_000, 100_000] {
            let t = Instant::now();
            let end = f(q);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            if q == 0 {
                exact = end;
            }
            let err = (end as f64 - exact as f64) / exact as f64 * 100.0;
            println!("{q:>10} {end:>14} {err:>9.3}% {ms:>10.1}");
        }
        println!();
    }
}
