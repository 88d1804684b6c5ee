//! `Network::set_stop` and `FunctionalNetwork::set_stop`: a run asked to stop from
//! outside (the CLI's Ctrl-C) ends with `SimError::Interrupted`, keeping every node's
//! report, instead of running on.

use c40::Machine;
use c40_sim::functional::FunctionalNetwork;
use c40_sim::{Network, Program, SimConfig, SimError};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A node that never ends on its own: it counts in a loop, charging a cycle a turn.
struct Forever;
impl Program for Forever {
    fn run<M: Machine>(self, m: &mut M) {
        let mut i = 0u32;
        loop {
            m.write(0x0030_1000, i);
            i = i.wrapping_add(1);
        }
    }
}

#[test]
fn a_timed_run_stops_when_its_flag_is_set_and_keeps_its_nodes() {
    let flag = Arc::new(AtomicBool::new(false));
    let mut net = Network::new(SimConfig::default().with_cycle_limit(2_000_000_000));
    net.add_node(c40::memmap::MemoryMap::PPDS, Forever);
    net.add_node(c40::memmap::MemoryMap::PPDS, Forever);
    net.set_stop(flag.clone());
    // Set from another thread while the run goes on, as the Ctrl-C handler does.
    let setter = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(50));
        flag.store(true, Ordering::Relaxed);
    });
    let out = net.run();
    setter.join().unwrap();
    match out.result {
        Err(SimError::Interrupted { time }) => {
            assert!(time > 0);
            assert_eq!(out.nodes.len(), 2, "every node's report is kept");
            assert!(out.nodes.iter().all(|n| !n.finished && n.time > 0));
            assert!(SimError::Interrupted { time }
                .to_string()
                .starts_with("interrupted at cycle"));
        }
        other => panic!("expected an interrupted run, got {other:?}"),
    }
}

#[test]
fn a_functional_run_stops_when_its_flag_is_set() {
    let flag = Arc::new(AtomicBool::new(true));
    let mut net = FunctionalNetwork::new();
    net.add_node(c40::memmap::MemoryMap::PPDS, Forever);
    net.set_stop(flag);
    let out = net.run();
    assert!(
        matches!(out.result, Err(SimError::Interrupted { .. })),
        "{:?}",
        out.result
    );
}
