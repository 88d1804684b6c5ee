//! The interface firmware is written against: one C40 processor and its board.
//!
//! The firmware of this project is Rust compiled for the host, running *on* an emulated
//! C40 the way SystemC virtual platforms run host-compiled software (architecture brief
//! §2.1). Everything a program does to its machine goes through [`Machine`]: memory and
//! memory-mapped peripherals (comm ports, DMA, timers), the control registers, IDLE,
//! interrupt handlers and the cost of control flow. The emulator (`c40-sim`) implements
//! it with timing; a functional backend implements it without.
//!
//! The machine is passed to firmware as a value (`&mut M`), never a global, so many
//! nodes run in one process.
//!
//! # Panic and fault contract
//! Methods never return an error to firmware. An access the hardware would not complete
//! (an unmapped address, a write to ROM, a bad vector, a DMA descriptor the model cannot
//! honour) is a *fault*: the machine stops the node and the run reports what, where and
//! when — the node, the emulated time and the address or vector. A faulting call does
//! not return. This mirrors a bus error on the real board, and keeps firmware code as
//! direct as the thesis's C.

use crate::cost::Overhead;
use crate::memmap::Addr;
use crate::regs::{Die, Iie, Iif, St};
use crate::scalar::Scalar;

/// An interrupt handler: a function the machine calls when the interrupt whose vector
/// points at it is taken.
pub type Handler<M> = fn(&mut M);

/// One C40 processor as firmware sees it.
///
/// # What implementations must guarantee
/// * Memory reads and writes at mapped addresses behave as C40 memory: a word written is
///   the word read back (peripheral registers behave as their hardware block does).
/// * Each call charges its own cost (one cycle plus wait states for a memory access, one
///   cycle for a control-register access) to the processor's clock, if the machine keeps
///   time.
/// * Interrupts are taken only inside machine calls ("at machine-call boundaries"), and
///   only when ST.GIE is set and the interrupt is enabled; taking one clears GIE (copying
///   it to PGIE), runs the handler, then restores GIE from PGIE as RETI does.
/// * Calls are deterministic: the same firmware, inputs and settings give the same
///   results and times.
pub trait Machine: Sized {
    /// Reads the word at `addr` (memory, or a peripheral register: reading an input FIFO
    /// pops a word and stalls until one is there).
    fn read(&mut self, addr: Addr) -> u32;

    /// Writes the word at `addr` (writing an output FIFO pushes a word and stalls while
    /// the FIFO is full).
    fn write(&mut self, addr: Addr, value: u32);

    /// Charges one entry of the control-overhead table.
    fn charge(&mut self, cost: Overhead);

    /// Charges `n` times one entry of the control-overhead table.
    #[inline]
    fn charge_n(&mut self, cost: Overhead, n: u32) {
        for _ in 0..n {
            self.charge(cost);
        }
    }

    /// Reads ST.
    fn st(&mut self) -> St;
    /// Writes ST.
    fn set_st(&mut self, st: St);
    /// Reads IIE.
    fn iie(&mut self) -> Iie;
    /// Writes IIE.
    fn set_iie(&mut self, iie: Iie);
    /// Reads IIF.
    fn iif(&mut self) -> Iif;
    /// Writes IIF (writing 0 to a flag clears it).
    fn set_iif(&mut self, iif: Iif);
    /// Reads DIE.
    fn die(&mut self) -> Die;
    /// Writes DIE.
    fn set_die(&mut self, die: Die);
    /// Reads IVTP (LDEP).
    fn ivtp(&mut self) -> Addr;
    /// Writes IVTP (LDPE). The vector table must be aligned on a 512-word boundary
    /// (facts §4.5, UG4-hk 182): a misaligned value is a fault.
    fn set_ivtp(&mut self, ivtp: Addr);
    /// Reads TVTP.
    fn tvtp(&mut self) -> Addr;
    /// Writes TVTP (512-word aligned, like IVTP).
    fn set_tvtp(&mut self, tvtp: Addr);

    /// IDLE: sets GIE and waits until an enabled interrupt is pending, takes it, and
    /// returns after its handler (C3x/C4x IDLE semantics). A waiting processor costs the
    /// emulator no host time.
    fn idle(&mut self);

    /// Installs `handler` for the interrupt whose vector is at offset `vector` from IVTP:
    /// the handler's code address is written into the vector table in memory, as the
    /// thesis's `install_int_vector(isr, vector)` does.
    fn install_handler(&mut self, vector: u32, handler: Handler<Self>);

    /// Stops the node because the firmware found an error it cannot recover from (the
    /// thesis's `while(1);` traps). `reason` names the check; `value` is the offending
    /// value.
    fn fault(&mut self, reason: &'static str, value: u32) -> !;

    /// Leaves an annotation in the emulator's trace at the current time: a firmware
    /// event such as "frame started" or "block traced". It costs no cycles and does
    /// not change the machine; a machine without a trace ignores it.
    #[inline]
    fn annotate(&mut self, _tag: u32, _value: u32) {}

    /// A critical section: GIE cleared around `f`, then restored (the thesis's
    /// INT_DISABLE / INT_ENABLE, `ANDN 2000h,ST` and `OR 2000h,ST`).
    #[inline]
    fn critical<R>(&mut self, f: impl FnOnce(&mut Self) -> R) -> R {
        let st = self.st();
        self.set_st(st.with(St::GIE, false));
        let r = f(self);
        let now = self.st();
        self.set_st(now.with(St::GIE, st.gie()));
        r
    }

    /// Enables interrupts (GIE = 1).
    #[inline]
    fn enable_interrupts(&mut self) {
        let st = self.st();
        self.set_st(st.with(St::GIE, true));
    }

    /// Disables interrupts (GIE = 0).
    #[inline]
    fn disable_interrupts(&mut self) {
        let st = self.st();
        self.set_st(st.with(St::GIE, false));
    }

    /// Reads `out.len()` consecutive words starting at `addr`.
    #[inline]
    fn read_block(&mut self, addr: Addr, out: &mut [u32]) {
        for (i, w) in out.iter_mut().enumerate() {
            *w = self.read(addr.wrapping_add(i as u32));
        }
    }

    /// Writes `words` to consecutive addresses starting at `addr`.
    #[inline]
    fn write_block(&mut self, addr: Addr, words: &[u32]) {
        for (i, &w) in words.iter().enumerate() {
            self.write(addr.wrapping_add(i as u32), w);
        }
    }

    /// Loads a scalar stored at `addr` (LDF: one memory read per word).
    #[inline]
    fn load<S: Scalar>(&mut self, addr: Addr) -> S {
        let mut w = [0u32; 2];
        w[0] = self.read(addr);
        if S::WORDS > 1 {
            w[1] = self.read(addr.wrapping_add(1));
        }
        S::from_words(w)
    }

    /// Stores a scalar at `addr` (STF: one memory write per word; the C40 single format
    /// truncates the extended register's low mantissa bits).
    #[inline]
    fn store<S: Scalar>(&mut self, addr: Addr, v: S) {
        let w = v.to_words();
        self.write(addr, w[0]);
        if S::WORDS > 1 {
            self.write(addr.wrapping_add(1), w[1]);
        }
    }
}
