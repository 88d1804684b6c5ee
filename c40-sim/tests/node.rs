//! The emulated node and the scheduler: timers, interrupts, idle, determinism, errors.
//!
//! Firmware here is written as closures on `SimMachine` so the tests can read the node's
//! clock directly; real firmware only sees `c40::Machine`.

use c40::cost::Overhead;
use c40::memmap::{MemoryMap, EPROM_BASE, GLOBAL_SRAM_BASE, LOCAL_SRAM_BASE};
use c40::periph::timer::{self, ctrl};
use c40::regs::{Iie, Interrupt, St};
use c40::Machine;
use c40_sim::error::{Access, Fault, WaitReason};
use c40_sim::node::NodeCore;
use c40_sim::{Network, SimConfig, SimError, SimMachine};

const IVTP: u32 = LOCAL_SRAM_BASE + 0x200;
const COUNTER: u32 = LOCAL_SRAM_BASE + 0x400;
const STAMP: u32 = LOCAL_SRAM_BASE + 0x401;

fn core() -> NodeCore {
    NodeCore::new(MemoryMap::PPDS)
}

/// TINT0 handler: count, and stamp the time of the first instruction.
fn on_tint0(m: &mut SimMachine<'_>) {
    let t = m.now() as u32;
    let n = m.read(COUNTER);
    if n == 0 {
        m.write(STAMP, t);
    }
    m.write(COUNTER, n + 1);
}

/// Starts timer 0 with `period` ticks (2 cycles each) and enables TINT0.
fn start_timer0(m: &mut SimMachine<'_>, period: u32) {
    m.set_ivtp(IVTP);
    m.install_handler(Interrupt::Tint0.vector(), on_tint0);
    m.write(timer::period(0), period);
    m.write(timer::control(0), ctrl::GO | ctrl::HLD | ctrl::CLKSRC);
    m.set_iie(Iie(Iie::ETINT0));
}

fn run_one<F>(cfg: SimConfig, f: F) -> c40_sim::RunOutcome
where
    F: for<'y> FnOnce(&mut SimMachine<'y>) + 'static,
{
    let mut net = Network::new(cfg);
    net.add_node_with(core(), f);
    net.run()
}

mod timers {
    use super::*;

    #[test]
    fn a_timer_interrupt_is_counted_once_per_period_over_a_known_interval() {
        // Period 100 ticks = 200 cycles; idle until 10 000 cycles have passed since GO.
        let out = run_one(SimConfig::default(), |m| {
            start_timer0(m, 100);
            let go = m.now();
            m.write(LOCAL_SRAM_BASE + 0x402, go as u32);
            while m.now() < go + 10_000 {
                m.idle();
            }
            m.set_iie(Iie(0));
        });
        out.result.unwrap();
        let mem = &out.nodes[0].core.memory;
        let go = mem.peek(LOCAL_SRAM_BASE + 0x402).unwrap() as u64;
        // Hand computation: set_ivtp (1 cycle), install_handler (1 write), the period write
        // (1 + 1 peripheral wait) take the clock to 4; the control write takes effect after
        // its 2 cycles, so GO is at 6 and the expiries are at 6 + 200k. set_iie makes go = 7.
        // The loop stops after the first handler that ends at or after go + 10 000 = 10 007:
        // the one for the expiry at 6 + 200·50 = 10 006. So 50 interrupts.
        assert_eq!(go, 7);
        assert_eq!(mem.peek(COUNTER), Some(50));
        assert_eq!(out.nodes[0].stats().interrupts, 50);
        // An IDLE processor takes the interrupt at the expiry itself: the handler's first
        // instruction comes after the service entry (46 cycles) and the vector fetch (1).
        let service = Overhead::InterruptService.cycles();
        assert_eq!(mem.peek(STAMP), Some(206 + service + 1));
    }

    #[test]
    fn an_idle_node_skips_time_without_running() {
        // 10 interrupts 20 000 000 cycles apart: 0.8 emulated seconds each.
        let out = run_one(SimConfig::default(), |m| {
            start_timer0(m, 10_000_000);
            for _ in 0..10 {
                m.idle();
            }
        });
        out.result.unwrap();
        let n = &out.nodes[0];
        assert!(n.time >= 200_000_000, "time {}", n.time);
        // Each IDLE is one suspension, one wake: the scheduler never stepped through the
        // 200 million cycles in between.
        assert_eq!(n.stats().suspensions, 10);
        assert!(n.stats().calls < 100, "calls {}", n.stats().calls);
        assert!(n.stats().wait > 199_000_000);
    }
}

mod interrupts {
    use super::*;
    use c40::Scalar;
    use c40_sim::meter::TimedF64;

    #[test]
    fn latency_is_within_the_documented_bound() {
        // A long stretch of arithmetic between two machine calls: the interrupt that falls
        // inside it is taken at the next call. Bound: the longest gap between machine
        // calls + the interrupt service cost + the vector fetch.
        let out = run_one(SimConfig::default(), |m| {
            start_timer0(m, 50); // expires 100 cycles after GO
            m.enable_interrupts();
            let mut x = TimedF64::from_f64(1.0);
            let k = TimedF64::from_f64(1.000_001);
            for _ in 0..1000 {
                x *= k; // 1000 MPYF between two machine calls
            }
            m.write(LOCAL_SRAM_BASE + 0x403, x.to_f64() as u32);
            m.disable_interrupts();
        });
        out.result.unwrap();
        let n = &out.nodes[0];
        let stamp = n.core.memory.peek(STAMP).unwrap() as u64;
        let go = 2 + 1 + 1 + 1 + 1; // set_ivtp, install (write), period, control, set_iie
        let expiry = go - 1 + 100;
        let latency = stamp - expiry;
        let bound = n.stats().max_call_gap + Overhead::InterruptService.cycles() as u64 + 1;
        assert!(
            n.stats().max_call_gap >= 1000,
            "gap {}",
            n.stats().max_call_gap
        );
        assert!(latency <= bound, "latency {latency} > bound {bound}");
        assert!(
            latency > 900,
            "the interrupt was really deferred to the call boundary: {latency}"
        );
    }

    #[test]
    fn a_critical_section_defers_an_interrupt_until_it_ends() {
        let out = run_one(SimConfig::default(), |m| {
            start_timer0(m, 50); // expires 100 cycles after GO
            m.enable_interrupts();
            let end = m.critical(|m| {
                for _ in 0..40 {
                    m.charge(Overhead::Bookkeeping); // 120 cycles with GIE = 0
                }
                m.now()
            });
            m.write(LOCAL_SRAM_BASE + 0x404, end as u32);
            m.charge(Overhead::Bookkeeping);
            m.disable_interrupts();
        });
        out.result.unwrap();
        let mem = &out.nodes[0].core.memory;
        let end = mem.peek(LOCAL_SRAM_BASE + 0x404).unwrap();
        let stamp = mem.peek(STAMP).unwrap();
        assert_eq!(mem.peek(COUNTER), Some(1));
        assert!(
            stamp > end,
            "handler at {stamp} ran before the critical section ended at {end}"
        );
    }

    #[test]
    fn taking_an_interrupt_clears_gie_and_reti_restores_it() {
        fn check_gie(m: &mut SimMachine<'_>) {
            let st = m.st();
            m.write(LOCAL_SRAM_BASE + 0x405, st.bits());
            on_tint0(m);
        }
        let out = run_one(SimConfig::default(), |m| {
            m.set_ivtp(IVTP);
            m.install_handler(Interrupt::Tint0.vector(), check_gie);
            m.write(timer::period(0), 50);
            m.write(timer::control(0), ctrl::GO | ctrl::HLD | ctrl::CLKSRC);
            m.set_iie(Iie(Iie::ETINT0));
            m.idle();
            let st = m.st();
            m.write(LOCAL_SRAM_BASE + 0x406, st.bits());
            m.set_iie(Iie(0));
        });
        out.result.unwrap();
        let mem = &out.nodes[0].core.memory;
        let inside = St(mem.peek(LOCAL_SRAM_BASE + 0x405).unwrap());
        let after = St(mem.peek(LOCAL_SRAM_BASE + 0x406).unwrap());
        assert!(
            !inside.gie() && inside.pgie(),
            "inside the handler: {inside:?}"
        );
        assert!(after.gie(), "after RETI: {after:?}");
    }
}

mod determinism {
    use super::*;

    fn pingpong(cfg: SimConfig) -> c40_sim::RunOutcome {
        let mut net = Network::new(cfg).with_global_sram(c40::memmap::GLOBAL_SRAM_WORDS);
        net.add_node_with(core(), |m| demo::pingpong(m, 0, 20));
        net.add_node_with(core(), |m| demo::pingpong(m, 1, 20));
        net.add_node_with(core(), |m| {
            start_timer0(m, 37);
            for _ in 0..30 {
                m.idle();
            }
        });
        net.run()
    }

    #[test]
    fn two_runs_give_identical_event_logs() {
        for q in [0, 5, 100] {
            let a = pingpong(SimConfig::default().with_quantum(q).with_log());
            let b = pingpong(SimConfig::default().with_quantum(q).with_log());
            a.result.as_ref().unwrap();
            assert!(!a.log.is_empty());
            assert_eq!(a.log, b.log, "quantum {q}");
            let times =
                |o: &c40_sim::RunOutcome| o.nodes.iter().map(|n| n.time).collect::<Vec<_>>();
            assert_eq!(times(&a), times(&b));
        }
    }
}

/// A pair of firmware programs that exchange values through the global SRAM.
pub mod demo {
    use super::*;

    /// Word the producer writes.
    pub const PING: u32 = GLOBAL_SRAM_BASE;
    /// Word the consumer answers in.
    pub const PONG: u32 = GLOBAL_SRAM_BASE + 1;

    /// Node `me` (0 or 1) plays `rounds` rounds of ping-pong: node 0 writes i to PING and
    /// waits for PONG == i; node 1 waits for PING == i and writes i to PONG.
    pub fn pingpong<M: Machine>(m: &mut M, me: u32, rounds: u32) {
        for i in 1..=rounds {
            if me == 0 {
                m.write(PING, i);
                while m.read(PONG) != i {
                    m.charge(Overhead::Branch);
                }
            } else {
                while m.read(PING) != i {
                    m.charge(Overhead::Branch);
                }
                m.write(PONG, i);
            }
            m.charge(Overhead::LoopIteration);
        }
    }
}

mod global_sram {
    use super::*;

    fn exchange(q: u64) -> (u64, u64) {
        let mut net = Network::new(SimConfig::default().with_quantum(q)).with_global_sram(16);
        // Producer: 10 bookkeeping steps (30 cycles), then one global write at t = 30.
        net.add_node_with(core(), |m| {
            for _ in 0..10 {
                m.charge(Overhead::Bookkeeping);
            }
            m.write(GLOBAL_SRAM_BASE, 0xCAFE);
        });
        // Consumer: poll (read 2 cycles, branch 4 cycles) until the value is there.
        net.add_node_with(core(), |m| {
            while m.read(GLOBAL_SRAM_BASE) != 0xCAFE {
                m.charge(Overhead::Branch);
            }
        });
        let out = net.run();
        out.result.unwrap();
        (out.nodes[0].time, out.nodes[1].time)
    }

    #[test]
    fn the_exchange_takes_the_hand_computed_time_at_the_exact_setting() {
        // Hand computation (docs/execution-model.md, "a worked example"): the consumer
        // reads at 0, 6, 12, 18, 24, 30. At 30 the producer (node 0, first at equal times)
        // writes; the bus is busy 30–32, so the consumer's read runs 32–34 and sees the
        // value: the consumer finishes at 34, the producer at 32.
        assert_eq!(exchange(0), (32, 34));
    }

    #[test]
    fn a_larger_quantum_trades_accuracy_for_fewer_switches() {
        // With a quantum of 5 the consumer runs up to 5 cycles past the producer: its read
        // at 30 takes the bus before the producer's write, so the write waits until 32 and
        // ends at 34, and the consumer sees the value one poll later, ending at 38.
        assert_eq!(exchange(5), (34, 38));
        let (_, late) = exchange(1000);
        assert!(late >= 34);
    }

    #[test]
    fn pingpong_rounds_complete_at_every_quantum() {
        for q in [0, 1, 5, 50, 5000] {
            let mut net = Network::new(SimConfig::default().with_quantum(q)).with_global_sram(16);
            net.add_node_with(core(), |m| demo::pingpong(m, 0, 10));
            net.add_node_with(core(), |m| demo::pingpong(m, 1, 10));
            let out = net.run();
            out.result.unwrap();
            let g = out.global.unwrap();
            assert_eq!((g.get(0), g.get(1)), (10, 10), "quantum {q}");
        }
    }
}

mod errors {
    use super::*;

    #[test]
    fn an_unmapped_access_names_node_time_and_address() {
        let mut net = Network::new(SimConfig::default());
        net.add_node_with(core(), |m| {
            m.write(LOCAL_SRAM_BASE + 7, 1);
        });
        net.add_node_with(core(), |m| {
            m.charge(Overhead::Call); // 13 cycles
            m.read(0x0050_0000);
        });
        let out = net.run();
        let err = out.result.unwrap_err();
        assert_eq!(
            err,
            SimError::Fault {
                node: 1,
                time: 13,
                fault: Fault::Memory {
                    access: Access::Read,
                    error: c40::memmap::MapError::Unmapped { addr: 0x0050_0000 }
                }
            }
        );
        let msg = err.to_string();
        assert!(
            msg.contains("node 1") && msg.contains("cycle 13") && msg.contains("0x00500000"),
            "{msg}"
        );
        // What the other node produced is kept.
        assert_eq!(out.nodes[0].core.memory.peek(LOCAL_SRAM_BASE + 7), Some(1));
    }

    #[test]
    fn a_write_to_eprom_is_a_read_only_fault() {
        let out = run_one(SimConfig::default(), |m| m.write(EPROM_BASE + 3, 9));
        match out.result.unwrap_err() {
            SimError::Fault {
                fault:
                    Fault::Memory {
                        access: Access::Write,
                        error,
                    },
                ..
            } => {
                assert!(
                    matches!(error, c40::memmap::MapError::ReadOnly { addr, .. } if addr == EPROM_BASE + 3)
                );
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn a_missing_vector_names_the_interrupt_and_the_vector_address() {
        let out = run_one(SimConfig::default(), |m| {
            m.set_ivtp(IVTP);
            // Timer 0 started and enabled, but no handler installed.
            m.write(timer::period(0), 4);
            m.write(timer::control(0), ctrl::GO | ctrl::HLD | ctrl::CLKSRC);
            m.set_iie(Iie(Iie::ETINT0));
            m.idle();
        });
        let err = out.result.unwrap_err();
        match &err {
            SimError::Fault {
                node: 0,
                fault:
                    Fault::BadVector {
                        irq,
                        vector_addr,
                        target,
                    },
                time,
            } => {
                assert_eq!(*irq, Interrupt::Tint0);
                assert_eq!(*vector_addr, IVTP + 2);
                assert_eq!(*target, 0);
                assert!(*time >= 8);
            }
            other => panic!("{other}"),
        }
        assert!(err.to_string().contains("TINT0"), "{err}");
    }

    #[test]
    fn a_misaligned_vector_table_is_refused() {
        let out = run_one(SimConfig::default(), |m| {
            m.set_ivtp(LOCAL_SRAM_BASE + 0x100)
        });
        assert!(matches!(
            out.result.unwrap_err(),
            SimError::Fault {
                fault: Fault::MisalignedVectorTable {
                    register: "IVTP",
                    value: 0x0030_0100
                },
                ..
            }
        ));
    }

    #[test]
    fn a_firmware_panic_is_reported_with_node_and_time() {
        let mut net = Network::new(SimConfig::default());
        net.add_node_with(core(), |m| {
            m.charge(Overhead::Call);
        });
        net.add_node_with(core(), |m| {
            m.charge(Overhead::Call);
            let v = m.read(LOCAL_SRAM_BASE);
            if v == 0 {
                panic!("unexpected zero at {:#x}", LOCAL_SRAM_BASE);
            }
        });
        let out = net.run();
        match out.result.unwrap_err() {
            SimError::FirmwarePanic {
                node,
                time,
                message,
            } => {
                assert_eq!((node, time), (1, 14));
                assert!(message.contains("unexpected zero"), "{message}");
            }
            other => panic!("{other}"),
        }
        assert!(out.nodes[0].finished);
    }

    #[test]
    fn a_firmware_check_stops_the_run() {
        let out = run_one(SimConfig::default(), |m| {
            m.charge(Overhead::Branch);
            m.fault("object id not in memory", 17)
        });
        let err = out.result.unwrap_err();
        assert_eq!(
            err,
            SimError::Fault {
                node: 0,
                time: 4,
                fault: Fault::Firmware {
                    reason: "object id not in memory",
                    value: 17
                }
            }
        );
    }

    #[test]
    fn a_runaway_node_is_stopped_at_the_cycle_limit() {
        let out = run_one(SimConfig::default().with_cycle_limit(10_000), |m| loop {
            m.charge(Overhead::LoopIteration);
        });
        match out.result.unwrap_err() {
            SimError::Runaway {
                node: 0,
                time,
                limit: 10_000,
            } => assert!((10_001..10_010).contains(&time)),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn two_idle_nodes_with_nothing_enabled_are_a_deadlock_with_both_reasons() {
        let mut net = Network::new(SimConfig::default());
        net.add_node_with(core(), |m| {
            m.charge(Overhead::Call);
            m.idle();
        });
        net.add_node_with(core(), |m| {
            m.set_iie(Iie(Iie::ETINT1)); // enabled, but timer 1 never started
            m.idle();
        });
        let out = net.run();
        let err = out.result.unwrap_err();
        match &err {
            SimError::Deadlock { blocked, .. } => {
                assert_eq!(blocked.len(), 2);
                assert_eq!(blocked[0].node, 0);
                assert_eq!(blocked[0].time, 14);
                assert_eq!(
                    blocked[0].reason,
                    WaitReason::Idle {
                        enabled: vec![],
                        gie: true
                    }
                );
                assert_eq!(
                    blocked[1].reason,
                    WaitReason::Idle {
                        enabled: vec![Interrupt::Tint1],
                        gie: true
                    }
                );
            }
            other => panic!("{other}"),
        }
        let msg = err.to_string();
        assert!(
            msg.contains("node 0") && msg.contains("node 1") && msg.contains("TINT1"),
            "{msg}"
        );
    }
}

mod functional {
    use super::*;
    use c40_sim::functional::FunctionalNetwork;
    use c40_sim::Program;

    struct Ping(u32);
    impl Program for Ping {
        fn run<M: Machine>(self, m: &mut M) {
            demo::pingpong(m, self.0, 25);
        }
    }

    #[test]
    fn the_same_program_runs_on_both_backends_with_the_same_result() {
        let mut f = FunctionalNetwork::new().with_global_sram(16);
        f.add_node(MemoryMap::PPDS, Ping(0));
        f.add_node(MemoryMap::PPDS, Ping(1));
        let fo = f.run();
        fo.result.unwrap();
        let g = fo.global.unwrap();
        assert_eq!((g.get(0), g.get(1)), (25, 25));

        let mut t = Network::new(SimConfig::default()).with_global_sram(16);
        t.add_node(MemoryMap::PPDS, Ping(0));
        t.add_node(MemoryMap::PPDS, Ping(1));
        let to = t.run();
        to.result.unwrap();
        let g = to.global.unwrap();
        assert_eq!((g.get(0), g.get(1)), (25, 25));
    }

    #[test]
    fn functional_faults_and_deadlocks_are_reported() {
        struct Bad;
        impl Program for Bad {
            fn run<M: Machine>(self, m: &mut M) {
                m.read(0x0060_0000);
            }
        }
        let mut f = FunctionalNetwork::new();
        f.add_node(MemoryMap::PPDS, Bad);
        assert!(matches!(
            f.run().result.unwrap_err(),
            SimError::Fault { node: 0, .. }
        ));

        struct Stuck;
        impl Program for Stuck {
            fn run<M: Machine>(self, m: &mut M) {
                m.idle();
            }
        }
        let mut f = FunctionalNetwork::new();
        f.add_node(MemoryMap::PPDS, Stuck);
        f.add_node(MemoryMap::PPDS, Stuck);
        match f.run().result.unwrap_err() {
            SimError::Deadlock { blocked, .. } => assert_eq!(blocked.len(), 2),
            other => panic!("{other}"),
        }
    }
}
