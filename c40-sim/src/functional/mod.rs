//! The functional backend: the same firmware on the same memory map, with no time.
//!
//! It is the ground truth for *what* firmware computes (architecture brief §2.8) and the
//! baseline for what timing costs (target `speed-overhead`: the timed emulator against
//! this backend with `f64` arithmetic). It implements [`Machine`] like
//! [`SimMachine`](crate::SimMachine) but:
//!
//! * no clock: costs are not charged, `charge` does nothing, timers do not count (a node
//!   that waits only on a timer interrupt is reported as deadlocked);
//! * nodes run round-robin: a node runs until it waits (IDLE with nothing pending, an
//!   empty input FIFO, a full output FIFO) or for a slice of machine calls, so that spin
//!   loops on shared memory make progress;
//! * shared resources (global SRAM, comm-port links) are plain storage and queues.
//!
//! Faults are reported as in the timed emulator, with a time of 0 and the number of
//! machine calls the node had made in place of cycles.

use crate::error::{Access, Blocked, Fault, NodeId, SimError, WaitReason};
use crate::memory::{GlobalSram, Place};
use crate::network::Program;
use crate::node::NodeCore;
use c40::cost::Overhead;
use c40::machine::Handler;
use c40::memmap::{Addr, MemoryMap};
use c40::periph::PeripheralReg;
use c40::regs::{Die, Iie, Iif, Interrupt, St};
use c40::Machine;
use corosensei::stack::DefaultStack;
use corosensei::{Coroutine, CoroutineResult, Yielder};
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::rc::Rc;

/// Machine calls a node makes before it lets the next node run.
pub const DEFAULT_SLICE: u64 = 4096;

#[derive(Debug)]
enum FResume {
    Go,
    Shutdown,
}

#[derive(Debug)]
enum FYield {
    /// Used its slice; still runnable.
    Slice,
    /// Cannot progress until another node does something.
    Blocked(WaitReason),
    /// Stopped on an error.
    Stop(Box<SimError>),
}

struct FShutdown;

#[derive(Debug, Default)]
struct FWorld {
    global: Option<GlobalSram>,
    finals: Vec<Option<NodeCore>>,
    calls: Vec<u64>,
}

/// A machine without time.
pub struct FunctionalMachine<'y> {
    id: NodeId,
    core: NodeCore,
    calls: u64,
    slice_left: u64,
    slice: u64,
    handlers: Vec<Handler<FunctionalMachine<'y>>>,
    world: Rc<RefCell<FWorld>>,
    yielder: &'y Yielder<FResume, FYield>,
}

impl<'y> FunctionalMachine<'y> {
    /// The node's index.
    pub fn id(&self) -> NodeId {
        self.id
    }

    /// The processor-private state.
    pub fn core(&self) -> &NodeCore {
        &self.core
    }

    #[inline(always)]
    fn enter(&mut self) {
        // Arithmetic charged through a meter has nowhere to go here; the functional
        // backend uses unmetered scalars, but drain anyway so a timed scalar used by
        // mistake cannot leak cycles into a later timed run on this thread.
        let _ = crate::meter::take_pending();
        self.calls += 1;
        self.slice_left -= 1;
        if self.slice_left == 0 {
            self.slice_left = self.slice;
            self.yield_now(FYield::Slice);
        }
        if self.core.regs.st.gie() || self.core.regs.iif.has(Iif::NMI_FLAG) {
            self.take_interrupts();
        }
    }

    fn yield_now(&mut self, y: FYield) {
        self.world.borrow_mut().calls[self.id] = self.calls;
        match self.yielder.suspend(y) {
            FResume::Go => {}
            FResume::Shutdown => self.shutdown(),
        }
    }

    fn shutdown(&mut self) -> ! {
        let core = std::mem::take(&mut self.core);
        let mut w = self.world.borrow_mut();
        w.finals[self.id] = Some(core);
        w.calls[self.id] = self.calls;
        drop(w);
        std::panic::resume_unwind(Box::new(FShutdown))
    }

    fn stop(&mut self, fault: Fault) -> ! {
        let err = SimError::Fault {
            node: self.id,
            time: self.calls,
            fault,
        };
        let _ = self.yielder.suspend(FYield::Stop(Box::new(err)));
        self.shutdown()
    }

    fn take_interrupts(&mut self) {
        loop {
            let Some(irq) = self.core.pending_latched() else {
                return;
            };
            if !self.core.regs.st.gie() && irq != Interrupt::Nmi {
                return;
            }
            if let Some(flag) = irq.iif_flag() {
                self.core.regs.iif.0 &= !flag;
            }
            let st = self.core.regs.st;
            self.core.regs.st = st.with(St::PGIE, st.gie()).with(St::GIE, false);
            let vector_addr = self.core.regs.ivtp.wrapping_add(irq.vector());
            let target = match self.core.memory.place(vector_addr, false) {
                Ok(Place::Local { region, index, .. }) => self.core.memory.get(region, index),
                _ => self.stop(Fault::BadVector {
                    irq,
                    vector_addr,
                    target: 0,
                }),
            };
            let idx = target.wrapping_sub(self.core.code_base) as usize;
            let Some(&h) = self.handlers.get(idx) else {
                self.stop(Fault::BadVector {
                    irq,
                    vector_addr,
                    target,
                })
            };
            h(self);
            let st = self.core.regs.st;
            self.core.regs.st = st.with(St::GIE, st.pgie());
        }
    }

    fn access(&mut self, addr: Addr, write: Option<u32>) -> u32 {
        let access = if write.is_some() {
            Access::Write
        } else {
            Access::Read
        };
        match self.core.memory.place(addr, write.is_some()) {
            Ok(Place::Local { region, index, .. }) => match write {
                Some(v) => {
                    self.core.memory.set(region, index, v);
                    v
                }
                None => self.core.memory.get(region, index),
            },
            Ok(Place::Global { index, .. }) => {
                let mut w = self.world.borrow_mut();
                let Some(g) = w.global.as_mut() else { return 0 };
                match write {
                    Some(v) => {
                        g.set(index, v);
                        v
                    }
                    None => g.get(index),
                }
            }
            Ok(Place::Peripheral { addr, .. }) => match PeripheralReg::decode(addr) {
                Some(PeripheralReg::Gbcr)
                | Some(PeripheralReg::Lbcr)
                | Some(PeripheralReg::Timer(..)) => {
                    // Stored nowhere: without a clock these registers have no behaviour.
                    0
                }
                _ => self.stop(Fault::NoRegister { access, addr }),
            },
            Err(error) => self.stop(Fault::Memory { access, error }),
        }
    }
}

impl Machine for FunctionalMachine<'_> {
    #[inline]
    fn read(&mut self, addr: Addr) -> u32 {
        self.enter();
        self.access(addr, None)
    }
    #[inline]
    fn write(&mut self, addr: Addr, value: u32) {
        self.enter();
        self.access(addr, Some(value));
    }
    #[inline]
    fn charge(&mut self, _cost: Overhead) {}
    fn st(&mut self) -> St {
        self.enter();
        self.core.regs.st
    }
    fn set_st(&mut self, st: St) {
        self.enter();
        self.core.regs.st = st;
    }
    fn iie(&mut self) -> Iie {
        self.enter();
        self.core.regs.iie
    }
    fn set_iie(&mut self, iie: Iie) {
        self.enter();
        self.core.regs.iie = iie;
    }
    fn iif(&mut self) -> Iif {
        self.enter();
        self.core.regs.iif
    }
    fn set_iif(&mut self, iif: Iif) {
        self.enter();
        self.core.regs.iif = iif;
    }
    fn die(&mut self) -> Die {
        self.enter();
        self.core.regs.die
    }
    fn set_die(&mut self, die: Die) {
        self.enter();
        self.core.regs.die = die;
    }
    fn ivtp(&mut self) -> Addr {
        self.enter();
        self.core.regs.ivtp
    }
    fn set_ivtp(&mut self, ivtp: Addr) {
        self.enter();
        if ivtp & 0x1FF != 0 {
            self.stop(Fault::MisalignedVectorTable {
                register: "IVTP",
                value: ivtp,
            });
        }
        self.core.regs.ivtp = ivtp;
    }
    fn tvtp(&mut self) -> Addr {
        self.enter();
        self.core.regs.tvtp
    }
    fn set_tvtp(&mut self, tvtp: Addr) {
        self.enter();
        if tvtp & 0x1FF != 0 {
            self.stop(Fault::MisalignedVectorTable {
                register: "TVTP",
                value: tvtp,
            });
        }
        self.core.regs.tvtp = tvtp;
    }
    fn idle(&mut self) {
        self.enter();
        self.core.regs.st = self.core.regs.st.with(St::GIE, true);
        loop {
            if self.core.pending_latched().is_some() {
                self.take_interrupts();
                return;
            }
            let reason = WaitReason::Idle {
                enabled: self.core.enabled_sources(),
                gie: true,
            };
            self.yield_now(FYield::Blocked(reason));
        }
    }
    fn install_handler(&mut self, vector: u32, handler: Handler<Self>) {
        let idx = match self
            .handlers
            .iter()
            .position(|&h| h as usize == handler as usize)
        {
            Some(i) => i,
            None => {
                self.handlers.push(handler);
                self.handlers.len() - 1
            }
        };
        let code_addr = self.core.code_base.wrapping_add(idx as u32);
        let ivtp = self.core.regs.ivtp;
        self.write(ivtp.wrapping_add(vector), code_addr);
    }
    fn fault(&mut self, reason: &'static str, value: u32) -> ! {
        self.stop(Fault::Firmware { reason, value })
    }
}

type FCoroutine = Coroutine<FResume, FYield, Box<NodeCore>, DefaultStack>;

/// A network run by the functional backend.
pub struct FunctionalNetwork {
    world: Rc<RefCell<FWorld>>,
    coroutines: Vec<Option<FCoroutine>>,
    slice: u64,
    stack_bytes: usize,
}

/// The result of a functional run.
#[derive(Debug)]
pub struct FunctionalOutcome {
    /// `Ok` when every node's firmware returned.
    pub result: Result<(), SimError>,
    /// Each node's core at the end (memories, registers).
    pub cores: Vec<NodeCore>,
    /// Machine calls each node made.
    pub calls: Vec<u64>,
    /// The global SRAM at the end.
    pub global: Option<GlobalSram>,
}

impl Default for FunctionalNetwork {
    fn default() -> Self {
        Self::new()
    }
}

impl FunctionalNetwork {
    /// An empty functional network.
    pub fn new() -> FunctionalNetwork {
        FunctionalNetwork {
            world: Rc::new(RefCell::new(FWorld::default())),
            coroutines: Vec::new(),
            slice: DEFAULT_SLICE,
            stack_bytes: 1 << 20,
        }
    }

    /// Gives the board a global SRAM.
    pub fn with_global_sram(self, words: u32) -> Self {
        self.world.borrow_mut().global = Some(GlobalSram::new(words));
        self
    }

    /// Adds a node running `program`.
    pub fn add_node<P: Program>(&mut self, map: MemoryMap, program: P) -> NodeId {
        self.add_node_with(NodeCore::new(map), move |m: &mut FunctionalMachine<'_>| {
            program.run(m)
        })
    }

    /// Adds a node with a prepared core running `f`.
    pub fn add_node_with<F>(&mut self, core: NodeCore, f: F) -> NodeId
    where
        F: for<'y> FnOnce(&mut FunctionalMachine<'y>) + 'static,
    {
        let id = self.coroutines.len();
        {
            let mut w = self.world.borrow_mut();
            w.finals.push(None);
            w.calls.push(0);
        }
        let world = self.world.clone();
        let core = Box::new(core);
        let slice = self.slice;
        let stack = DefaultStack::new(self.stack_bytes).expect("allocate a coroutine stack");
        let co = Coroutine::with_stack(
            stack,
            move |y: &Yielder<FResume, FYield>, first: FResume| {
                let mut m = FunctionalMachine {
                    id,
                    core: *core,
                    calls: 0,
                    slice_left: slice,
                    slice,
                    handlers: Vec::new(),
                    world,
                    yielder: y,
                };
                if let FResume::Shutdown = first {
                    m.shutdown();
                }
                f(&mut m);
                m.world.borrow_mut().calls[id] = m.calls;
                Box::new(std::mem::take(&mut m.core))
            },
        );
        self.coroutines.push(Some(co));
        id
    }

    /// Runs every node to completion, round-robin.
    pub fn run(mut self) -> FunctionalOutcome {
        let result = self.run_loop();
        for c in self.coroutines.iter_mut().flatten() {
            if c.started() && !c.done() {
                let _ = catch_unwind(AssertUnwindSafe(|| c.resume(FResume::Shutdown)));
            }
        }
        self.coroutines.clear();
        let mut w = self.world.borrow_mut();
        let cores = w
            .finals
            .iter_mut()
            .map(|c| c.take().unwrap_or_default())
            .collect();
        FunctionalOutcome {
            result,
            cores,
            calls: w.calls.clone(),
            global: w.global.take(),
        }
    }

    fn run_loop(&mut self) -> Result<(), SimError> {
        let n = self.coroutines.len();
        let mut blocked: Vec<Option<WaitReason>> = vec![None; n];
        loop {
            let mut alive = 0;
            let mut progressed = false;
            for id in 0..n {
                let Some(co) = self.coroutines[id].as_mut() else {
                    continue;
                };
                alive += 1;
                let before = self.world.borrow().calls[id];
                let r = catch_unwind(AssertUnwindSafe(|| co.resume(FResume::Go)));
                match r {
                    Ok(CoroutineResult::Yield(FYield::Slice)) => {
                        blocked[id] = None;
                        progressed = true;
                    }
                    Ok(CoroutineResult::Yield(FYield::Blocked(why))) => {
                        // It progressed if it made machine calls before blocking again.
                        if self.world.borrow().calls[id] > before {
                            progressed = true;
                        }
                        blocked[id] = Some(why);
                    }
                    Ok(CoroutineResult::Yield(FYield::Stop(e))) => return Err(*e),
                    Ok(CoroutineResult::Return(core)) => {
                        self.world.borrow_mut().finals[id] = Some(*core);
                        self.coroutines[id] = None;
                        blocked[id] = None;
                        progressed = true;
                    }
                    Err(p) => {
                        self.coroutines[id] = None;
                        let message = if let Some(s) = p.downcast_ref::<&str>() {
                            (*s).to_string()
                        } else if let Some(s) = p.downcast_ref::<String>() {
                            s.clone()
                        } else {
                            "panic with a non-string payload".to_string()
                        };
                        let time = self.world.borrow().calls[id];
                        return Err(SimError::FirmwarePanic {
                            node: id,
                            time,
                            message,
                        });
                    }
                }
            }
            if alive == 0 {
                return Ok(());
            }
            if !progressed {
                let calls = self.world.borrow().calls.clone();
                let blocked = blocked
                    .iter()
                    .enumerate()
                    .filter_map(|(node, r)| {
                        r.clone().map(|reason| Blocked {
                            node,
                            time: calls[node],
                            reason,
                        })
                    })
                    .collect();
                return Err(SimError::Deadlock { time: 0, blocked });
            }
        }
    }
}
