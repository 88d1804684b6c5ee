//! A [`Machine`] over a flat array of words, for the unit tests of firmware code (the
//! `testing` feature; tests enable it as a dev-dependency).
//!
//! No time passes and no interrupt is ever taken: the control registers are plain
//! storage, `IDLE` returns at once and handlers are not recorded. What the tests need is
//! counted: every word read or written (one cycle each, local SRAM's zero wait states,
//! facts §1.1) and every [`Overhead`] charge, so a test can check what a routine costs.
//! An access outside the array fails the test, unless [`FlatMachine::lenient`] is set
//! (corruption tests: stray reads give 0, stray writes are dropped, both counted).

use crate::cost::Overhead;
use crate::machine::{Handler, Machine};
use crate::memmap::{Addr, LOCAL_SRAM_BASE, LOCAL_SRAM_WORDS};
use crate::regs::{Die, Iie, Iif, St};
use alloc::vec;
use alloc::vec::Vec;

/// A node's memory as `mem.len()` words from `base`, with counters.
#[derive(Clone, Debug)]
pub struct FlatMachine {
    /// Address of `mem[0]`.
    pub base: Addr,
    /// The words.
    pub mem: Vec<u32>,
    /// Cycles: one per memory access plus every overhead charge's cycles.
    pub cycles: u64,
    /// Memory accesses (reads and writes).
    pub accesses: u64,
    /// Charges per [`Overhead`] entry, indexed as [`Overhead::ALL`].
    pub charges: Vec<u64>,
    /// When set, accesses outside the array are counted in [`FlatMachine::stray`] instead
    /// of failing the test (reads give 0, writes are dropped).
    pub lenient: bool,
    /// Accesses outside the array while [`FlatMachine::lenient`].
    pub stray: u64,
    /// ST, IIE, IIF, DIE, IVTP, TVTP as plain storage.
    pub st: St,
    /// IIE.
    pub iie: Iie,
    /// IIF.
    pub iif: Iif,
    /// DIE.
    pub die: Die,
    /// IVTP.
    pub ivtp: Addr,
    /// TVTP.
    pub tvtp: Addr,
}

impl FlatMachine {
    /// `words` zero words from `base`.
    pub fn new(base: Addr, words: usize) -> FlatMachine {
        FlatMachine {
            base,
            mem: vec![0; words],
            cycles: 0,
            accesses: 0,
            charges: vec![0; Overhead::ALL.len()],
            lenient: false,
            stray: 0,
            st: St::default(),
            iie: Iie::default(),
            iif: Iif::default(),
            die: Die::default(),
            ivtp: 0,
            tvtp: 0,
        }
    }

    /// A node's whole local SRAM (64K words at its PPDS address, [`crate::memmap`]).
    pub fn local_sram() -> FlatMachine {
        FlatMachine::new(LOCAL_SRAM_BASE, LOCAL_SRAM_WORDS as usize)
    }

    /// The `n` words from `addr` (they must be inside the array).
    pub fn words(&self, addr: Addr, n: usize) -> Vec<u32> {
        let i = self.slot(addr).unwrap_or_else(|| outside(addr));
        self.mem[i..i + n].to_vec()
    }

    /// How often `o` was charged.
    pub fn count(&self, o: Overhead) -> u64 {
        self.charges[index(o)]
    }

    /// The cycles charged for `o`.
    pub fn overhead_cycles(&self, o: Overhead) -> u64 {
        self.count(o) * o.cycles() as u64
    }

    fn slot(&self, addr: Addr) -> Option<usize> {
        let i = addr.wrapping_sub(self.base) as usize;
        (i < self.mem.len()).then_some(i)
    }

    fn access(&mut self, addr: Addr) -> Option<usize> {
        self.cycles += 1;
        self.accesses += 1;
        match self.slot(addr) {
            Some(i) => Some(i),
            None if self.lenient => {
                self.stray += 1;
                None
            }
            None => outside(addr),
        }
    }
}

fn index(o: Overhead) -> usize {
    Overhead::ALL
        .iter()
        .position(|&x| x == o)
        .unwrap_or_else(|| panic!("{o:?} is not in Overhead::ALL"))
}

fn outside(addr: Addr) -> ! {
    panic!("access outside test memory: {addr:#010x}")
}

impl Machine for FlatMachine {
    fn read(&mut self, addr: Addr) -> u32 {
        match self.access(addr) {
            Some(i) => self.mem[i],
            None => 0,
        }
    }
    fn write(&mut self, addr: Addr, value: u32) {
        if let Some(i) = self.access(addr) {
            self.mem[i] = value;
        }
    }
    fn charge(&mut self, cost: Overhead) {
        self.cycles += cost.cycles() as u64;
        self.charges[index(cost)] += 1;
    }
    fn st(&mut self) -> St {
        self.st
    }
    fn set_st(&mut self, st: St) {
        self.st = st;
    }
    fn iie(&mut self) -> Iie {
        self.iie
    }
    fn set_iie(&mut self, v: Iie) {
        self.iie = v;
    }
    fn iif(&mut self) -> Iif {
        self.iif
    }
    fn set_iif(&mut self, v: Iif) {
        self.iif = v;
    }
    fn die(&mut self) -> Die {
        self.die
    }
    fn set_die(&mut self, v: Die) {
        self.die = v;
    }
    fn ivtp(&mut self) -> Addr {
        self.ivtp
    }
    fn set_ivtp(&mut self, v: Addr) {
        self.ivtp = v;
    }
    fn tvtp(&mut self) -> Addr {
        self.tvtp
    }
    fn set_tvtp(&mut self, v: Addr) {
        self.tvtp = v;
    }
    fn idle(&mut self) {}
    fn install_handler(&mut self, _vector: u32, _handler: Handler<Self>) {}
    fn fault(&mut self, reason: &'static str, value: u32) -> ! {
        panic!("fault: {reason} ({value:#x})")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_accesses_and_charges_and_refuses_strays_unless_lenient() {
        let mut m = FlatMachine::new(0x100, 4);
        m.write(0x101, 7);
        assert_eq!(m.read(0x101), 7);
        m.charge(Overhead::Call);
        assert_eq!(m.accesses, 2);
        assert_eq!(m.count(Overhead::Call), 1);
        assert_eq!(m.cycles, 2 + Overhead::Call.cycles() as u64);
        assert_eq!(m.words(0x100, 2), [0, 7]);
        m.lenient = true;
        assert_eq!(m.read(0x200), 0);
        m.write(0x99, 1);
        assert_eq!(m.stray, 2);
        m.lenient = false;
        let stray = std::panic::catch_unwind(move || m.read(0x200));
        assert!(stray.is_err());
    }
}
