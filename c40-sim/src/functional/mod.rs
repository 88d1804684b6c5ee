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
//! * shared resources are plain storage and queues: the global SRAM, and comm-port
//!   links as two bounded queues each ([`links`]);
//! * the DMA coprocessor is the timed emulator's own channel model ([`crate::node::dma`])
//!   run without a clock: a started transfer goes as far as its FIFOs let it at once,
//!   and goes on whenever the node is resumed;
//! * devices (the PC's interface card) run on their own clock, which jumps to whatever
//!   time they ask to run at next.
//!
//! Interrupts are taken at machine-call boundaries as in the timed emulator. Since
//! nothing else runs while a node runs, the pending state can only change through the
//! node's own calls or while it was suspended; the machine re-evaluates it only then.
//!
//! Faults are reported as in the timed emulator, with a time of 0 and the number of
//! machine calls the node had made in place of cycles.

pub mod links;

use crate::commport::{End, FIFO_WORDS};
use crate::device::{Device, DevicePort, Next};
use crate::error::{Access, Blocked, Fault, NodeId, SimError};
use crate::interconnect::Attach;
use crate::memory::{GlobalSram, NodeMemory, Place};
use crate::network::Program;
use crate::node::dma::{DmaBus, DmaNote};
use crate::node::NodeCore;
use crate::sched::WaitCause;
use crate::time::{Cycle, NEVER};
use c40::cost::Overhead;
use c40::machine::Handler;
use c40::memmap::{Addr, MemoryMap};
use c40::periph::commport::PortReg;
use c40::periph::PeripheralReg;
use c40::regs::{Die, Iie, Iif, Interrupt, St};
use c40::Machine;
use corosensei::stack::DefaultStack;
use corosensei::{Coroutine, CoroutineResult, Yielder};
use links::UntimedLink;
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
    /// Cannot progress until another node does something. The cause is kept compact
    /// (IIE and IIF, not the list of sources they enable) because a blocked node yields
    /// once per round of the scheduler; the list is built only for a deadlock report.
    Blocked(WaitCause),
    /// Stopped on an error.
    Stop(Box<SimError>),
}

struct FShutdown;

/// Rounds in which only device clocks moved before the run is declared stuck.
const IDLE_ROUNDS: u32 = 1 << 16;

/// A device and its scheduling state.
struct FDevice {
    device: Option<Box<dyn Device>>,
    link: usize,
    end: End,
    next: Next,
    /// The device's own clock.
    now: Cycle,
}

#[derive(Default)]
struct FWorld {
    global: Option<GlobalSram>,
    finals: Vec<Option<NodeCore>>,
    calls: Vec<u64>,
    links: Vec<UntimedLink>,
    /// `ports[node][p]`: the link and end behind node `node`'s port `p`.
    ports: Vec<[Option<(usize, End)>; 6]>,
    devices: Vec<FDevice>,
    /// Words moved through links so far (a round with no change and no node running
    /// code is a deadlock).
    moved: u64,
}

impl FWorld {
    fn add_link(&mut self, a: Attach, b: Attach) -> usize {
        let id = self.links.len();
        for (end, at) in [(End::A, a), (End::B, b)] {
            if let Attach::Node { node, port } = at {
                if self.ports.len() <= node {
                    self.ports.resize(node + 1, [None; 6]);
                }
                self.ports[node][port as usize] = Some((id, end));
            }
        }
        self.links.push(UntimedLink::new(a, b));
        id
    }

    /// The link and end behind a node's port, creating an unconnected one on first use.
    fn port_link(&mut self, node: NodeId, port: u8) -> (usize, End) {
        if let Some(Some(le)) = self.ports.get(node).map(|p| p[port as usize]) {
            return le;
        }
        let (a, b) = if port < 3 {
            (Attach::Node { node, port }, Attach::Absent)
        } else {
            (Attach::Absent, Attach::Node { node, port })
        };
        let id = self.add_link(a, b);
        (id, if port < 3 { End::A } else { End::B })
    }

    fn port_read(&mut self, node: NodeId, port: u8) -> Option<u32> {
        let (l, e) = self.port_link(node, port);
        let v = self.links[l].read(e)?;
        self.moved += 1;
        Some(v)
    }

    fn port_write(&mut self, node: NodeId, port: u8, v: u32) -> bool {
        let (l, e) = self.port_link(node, port);
        let ok = self.links[l].write(e, v);
        self.moved += ok as u64;
        ok
    }

    fn port_view(&mut self, node: NodeId, port: u8) -> crate::commport::PortView {
        let (l, e) = self.port_link(node, port);
        self.links[l].view(e)
    }
}

/// A machine without time.
pub struct FunctionalMachine<'y> {
    id: NodeId,
    core: NodeCore,
    calls: u64,
    slice_left: u64,
    slice: u64,
    /// The pending-interrupt state may have changed since it was last evaluated.
    check_irq: bool,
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
        if self.check_irq {
            self.take_interrupts();
        }
    }

    fn yield_now(&mut self, y: FYield) {
        self.world.borrow_mut().calls[self.id] = self.calls;
        match self.yielder.suspend(y) {
            FResume::Go => {}
            FResume::Shutdown => self.shutdown(),
        }
        // Other nodes and devices ran: FIFOs may have changed under the DMA channels
        // and the comm-port levels.
        self.advance_dma();
        self.check_irq = true;
    }

    /// Runs the DMA coprocessor as far as its FIFOs let it, then latches the DMAINT
    /// flags it raised.
    fn advance_dma(&mut self) {
        if !self.core.dma.active() {
            return;
        }
        let die = self.core.regs.die;
        let r = {
            let mut bus = UntimedBus {
                id: self.id,
                memory: &mut self.core.memory,
                world: &self.world,
            };
            // No clock: "up to now" is "as far as it can go".
            self.core.dma.advance(NEVER - 1, die, &mut bus)
        };
        for note in std::mem::take(&mut self.core.dma.notes) {
            if let DmaNote::Tcint(n) = note {
                self.core.regs.iif.0 |= Iif::dmaint_flag(n);
            }
        }
        self.check_irq = true;
        if let Err(fault) = r {
            self.stop(fault);
        }
    }

    /// The highest-priority interrupt that is pending and enabled now, latched flags
    /// and comm-port levels together (as `SimMachine::pending_interrupt`).
    fn pending_interrupt(&mut self) -> Option<Interrupt> {
        let mut best = self.core.pending_latched();
        let iie = self.core.regs.iie.0;
        if iie & 0x01FF_FFFE == 0 {
            return best;
        }
        let connected = {
            let w = self.world.borrow();
            w.ports.get(self.id).copied().unwrap_or([None; 6])
        };
        for port in 0..6u8 {
            if connected[port as usize].is_none() {
                continue;
            }
            let bits = (iie >> (1 + 4 * port as u32)) & 0xF;
            if bits == 0 {
                continue;
            }
            if best.is_some_and(|b| b.vector() < Interrupt::IcFull(port).vector()) {
                break;
            }
            let v = self.world.borrow_mut().port_view(self.id, port);
            if let Some(irq) = v.level_interrupt(port, bits) {
                if best.is_none_or(|b| irq.vector() < b.vector()) {
                    best = Some(irq);
                }
            }
        }
        best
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
            self.check_irq = false;
            if !self.core.regs.st.gie() && !self.core.regs.iif.has(Iif::NMI_FLAG) {
                return;
            }
            let Some(irq) = self.pending_interrupt() else {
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

    // ---- comm ports ---------------------------------------------------------------

    /// Reads a port's input FIFO; an empty FIFO blocks the node until a word arrives.
    fn port_read(&mut self, port: u8) -> u32 {
        loop {
            self.advance_dma();
            if let Some(v) = self.world.borrow_mut().port_read(self.id, port) {
                self.check_irq = true;
                return v;
            }
            self.yield_now(FYield::Blocked(WaitCause::Input(port)));
        }
    }

    /// Writes a port's output FIFO; a full link blocks the node until there is room.
    fn port_write(&mut self, port: u8, value: u32) {
        loop {
            self.advance_dma();
            if self.world.borrow_mut().port_write(self.id, port, value) {
                self.check_irq = true;
                return;
            }
            self.yield_now(FYield::Blocked(WaitCause::Output(port)));
        }
    }

    fn peripheral_read(&mut self, addr: Addr) -> u32 {
        match PeripheralReg::decode(addr) {
            Some(PeripheralReg::Gbcr) => self.core.bus_control[0],
            Some(PeripheralReg::Lbcr) => self.core.bus_control[1],
            // Without a clock the timers do not count; their registers read as 0.
            Some(PeripheralReg::Timer(..)) => 0,
            Some(PeripheralReg::CommPort(port, reg)) => match reg {
                PortReg::InputFifo => self.port_read(port),
                PortReg::Cpcr => self.world.borrow_mut().port_view(self.id, port).cpcr(),
                PortReg::OutputFifo => 0,
            },
            Some(PeripheralReg::Dma(n, reg)) => {
                self.advance_dma();
                self.core.dma.read_reg(n, reg)
            }
            None => self.stop(Fault::NoRegister {
                access: Access::Read,
                addr,
            }),
        }
    }

    fn peripheral_write(&mut self, addr: Addr, value: u32) {
        match PeripheralReg::decode(addr) {
            Some(PeripheralReg::Gbcr) => self.core.bus_control[0] = value,
            Some(PeripheralReg::Lbcr) => self.core.bus_control[1] = value,
            Some(PeripheralReg::Timer(..)) => {}
            Some(PeripheralReg::CommPort(port, reg)) => match reg {
                PortReg::OutputFifo => self.port_write(port, value),
                PortReg::Cpcr => {
                    use c40::periph::commport::cpcr;
                    if value & (cpcr::ICH | cpcr::OCH) != 0 {
                        self.stop(Fault::Unsupported {
                            what: format!(
                                "port {port}: halting a channel (ICH/OCH) on the functional backend, which has no token protocol"
                            ),
                        });
                    }
                }
                PortReg::InputFifo => {}
            },
            Some(PeripheralReg::Dma(n, reg)) => {
                self.advance_dma();
                if let Err(fault) = self.core.dma.write_reg(n, reg, value, 0) {
                    self.stop(fault);
                }
                self.advance_dma();
            }
            None => self.stop(Fault::NoRegister {
                access: Access::Write,
                addr,
            }),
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
            Ok(Place::Peripheral { addr, .. }) => match write {
                Some(v) => {
                    self.peripheral_write(addr, v);
                    v
                }
                None => self.peripheral_read(addr),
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
        self.check_irq = true;
    }
    fn iie(&mut self) -> Iie {
        self.enter();
        self.core.regs.iie
    }
    fn set_iie(&mut self, iie: Iie) {
        self.enter();
        self.core.regs.iie = iie;
        self.check_irq = true;
    }
    fn iif(&mut self) -> Iif {
        self.enter();
        self.core.regs.iif
    }
    fn set_iif(&mut self, iif: Iif) {
        self.enter();
        self.core.regs.iif = iif;
        self.check_irq = true;
    }
    fn die(&mut self) -> Die {
        self.enter();
        self.core.regs.die
    }
    fn set_die(&mut self, die: Die) {
        self.enter();
        self.core.regs.die = die;
        self.check_irq = true;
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
            self.advance_dma();
            if self.pending_interrupt().is_some() {
                self.take_interrupts();
                return;
            }
            let cause = WaitCause::Idle {
                iie: self.core.regs.iie.0,
                iif: self.core.regs.iif.0,
            };
            self.yield_now(FYield::Blocked(cause));
        }
    }
    fn install_handler(&mut self, vector: u32, handler: Handler<Self>) {
        let idx = crate::node::handler_slot(&mut self.handlers, handler);
        let code_addr = self.core.code_base.wrapping_add(idx as u32);
        let ivtp = self.core.regs.ivtp;
        self.write(ivtp.wrapping_add(vector), code_addr);
    }
    fn fault(&mut self, reason: &'static str, value: u32) -> ! {
        self.stop(Fault::Firmware { reason, value })
    }
}

/// The node as its DMA coprocessor sees it without a clock: every access costs one
/// (the coprocessor model needs a cost to move on; there is no time to spend it in).
struct UntimedBus<'a> {
    id: NodeId,
    memory: &'a mut NodeMemory,
    world: &'a RefCell<FWorld>,
}

impl DmaBus for UntimedBus<'_> {
    fn read(&mut self, addr: u32, _t: Cycle) -> Result<Option<(u32, Cycle)>, Fault> {
        match self.memory.place(addr, false) {
            Ok(Place::Local { region, index, .. }) => Ok(Some((self.memory.get(region, index), 1))),
            Ok(Place::Global { index, .. }) => {
                let w = self.world.borrow();
                Ok(Some((w.global.as_ref().map_or(0, |g| g.get(index)), 1)))
            }
            Ok(Place::Peripheral { addr, .. }) => match c40::periph::commport::decode(addr) {
                Some((p, PortReg::InputFifo)) => Ok(self
                    .world
                    .borrow_mut()
                    .port_read(self.id, p)
                    .map(|v| (v, 1))),
                _ => Err(Fault::Unsupported {
                    what: format!("DMA read of peripheral register {addr:#010x}"),
                }),
            },
            Err(error) => Err(Fault::Memory {
                access: Access::Read,
                error,
            }),
        }
    }

    fn write(&mut self, addr: u32, value: u32, _t: Cycle) -> Result<Option<Cycle>, Fault> {
        match self.memory.place(addr, true) {
            Ok(Place::Local { region, index, .. }) => {
                self.memory.set(region, index, value);
                Ok(Some(1))
            }
            Ok(Place::Global { index, .. }) => {
                if let Some(g) = self.world.borrow_mut().global.as_mut() {
                    g.set(index, value);
                }
                Ok(Some(1))
            }
            Ok(Place::Peripheral { addr, .. }) => match c40::periph::commport::decode(addr) {
                Some((p, PortReg::OutputFifo)) => {
                    let ok = self.world.borrow_mut().port_write(self.id, p, value);
                    Ok(ok.then_some(1))
                }
                _ => Err(Fault::Unsupported {
                    what: format!("DMA write of peripheral register {addr:#010x}"),
                }),
            },
            Err(error) => Err(Fault::Memory {
                access: Access::Write,
                error,
            }),
        }
    }

    fn input_ready(&mut self, p: u8, _t: Cycle) -> bool {
        self.world.borrow_mut().port_view(self.id, p).input > 0
    }

    fn output_room(&mut self, p: u8, _t: Cycle) -> bool {
        self.world.borrow_mut().port_view(self.id, p).output < FIFO_WORDS
    }

    fn ready_at(&mut self, p: u8, input: bool) -> Option<Cycle> {
        // Ready now or not known: a stalled channel is retried when the node resumes.
        let v = self.world.borrow_mut().port_view(self.id, p);
        let ready = if input {
            v.input > 0
        } else {
            v.output < FIFO_WORDS
        };
        ready.then_some(0)
    }
}

type FCoroutine = Coroutine<FResume, FYield, Box<NodeCore>, DefaultStack>;

/// A network run by the functional backend.
pub struct FunctionalNetwork {
    world: Rc<RefCell<FWorld>>,
    coroutines: Vec<Option<FCoroutine>>,
    slice: u64,
    stack_bytes: usize,
    call_limit: u64,
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What crossed one link of a functional run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UntimedLinkReport {
    /// What sits at end A (the token owner at reset) and end B.
    pub ends: [Attach; 2],
    /// Words read at end A and at end B.
    pub words: [u64; 2],
}

/// The result of a functional run.
pub struct FunctionalOutcome {
    /// `Ok` when every node's firmware returned.
    pub result: Result<(), SimError>,
    /// Each node's core at the end (memories, registers).
    pub cores: Vec<NodeCore>,
    /// Machine calls each node made.
    pub calls: Vec<u64>,
    /// The global SRAM at the end.
    pub global: Option<GlobalSram>,
    /// What crossed each link, in link order.
    pub links: Vec<UntimedLinkReport>,
    /// The devices, handed back (downcast with [`Device::as_any`]).
    pub devices: Vec<Box<dyn Device>>,
}

impl std::fmt::Debug for FunctionalOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FunctionalOutcome")
            .field("result", &self.result)
            .field("calls", &self.calls)
            .field("links", &self.links)
            .field("devices", &self.devices.len())
            .finish_non_exhaustive()
    }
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
            call_limit: u64::MAX,
            stop: None,
        }
    }

    /// Stops the run with [`SimError::CycleLimit`]-style report once any node has made
    /// `calls` machine calls (a firmware that spins forever on a flag no one sets makes
    /// calls without end; there is no clock to limit).
    pub fn with_call_limit(mut self, calls: u64) -> Self {
        self.call_limit = calls;
        self
    }

    /// Joins two node ports with a link, with the rules of
    /// [`Network::connect`](crate::Network::connect): exactly one of the two ports owns
    /// the token at reset.
    ///
    /// # Errors
    /// A port number above 5, a port already connected, or two ports that both own (or
    /// both lack) the token at reset.
    pub fn connect(&mut self, a: (NodeId, u8), b: (NodeId, u8)) -> Result<usize, SimError> {
        for (node, port) in [a, b] {
            self.free_port(node, port)?;
        }
        let (owner, other) = match (a.1 < 3, b.1 < 3) {
            (true, false) => (a, b),
            (false, true) => (b, a),
            (both, _) => {
                return Err(SimError::Config(format!(
                    "link between node {} port {} and node {} port {}: {} the token at reset (ports 0–2 do); wire port k to port k+3",
                    a.0,
                    a.1,
                    b.0,
                    b.1,
                    if both { "both own" } else { "neither owns" }
                )))
            }
        };
        Ok(self.world.borrow_mut().add_link(
            Attach::Node {
                node: owner.0,
                port: owner.1,
            },
            Attach::Node {
                node: other.0,
                port: other.1,
            },
        ))
    }

    fn free_port(&self, node: NodeId, port: u8) -> Result<(), SimError> {
        if port > 5 {
            return Err(SimError::Config(format!(
                "node {node} has no comm port {port} (ports are 0–5)"
            )));
        }
        let w = self.world.borrow();
        if w.ports.get(node).and_then(|p| p[port as usize]).is_some() {
            return Err(SimError::Config(format!(
                "node {node} port {port} is already connected"
            )));
        }
        Ok(())
    }

    /// Connects the links of `topology` (its nodes must have been added, in id order).
    ///
    /// # Errors
    /// When the network has a different number of nodes, or a link cannot be made.
    pub fn wire(&mut self, topology: &crate::topology::Topology) -> Result<(), SimError> {
        let have = self.coroutines.len();
        if have != topology.node_count() {
            return Err(SimError::Config(format!(
                "topology {} has {} nodes but the network has {have}",
                topology.name(),
                topology.node_count()
            )));
        }
        for link in topology.links() {
            self.connect(
                (link.a.node, link.a.port.number()),
                (link.b.node, link.b.port.number()),
            )?;
        }
        Ok(())
    }

    /// Attaches a device to a node's comm port (as [`Network::attach_device`](crate::Network::attach_device)).
    ///
    /// # Errors
    /// A port number above 5 or a port already connected.
    pub fn attach_device(
        &mut self,
        node: NodeId,
        port: u8,
        device: Box<dyn Device>,
    ) -> Result<usize, SimError> {
        self.free_port(node, port)?;
        let mut w = self.world.borrow_mut();
        let id = w.devices.len();
        let device_end = if port < 3 { End::B } else { End::A };
        let (a, b) = match device_end {
            End::A => (Attach::Device(id), Attach::Node { node, port }),
            End::B => (Attach::Node { node, port }, Attach::Device(id)),
        };
        let link = w.add_link(a, b);
        w.devices.push(FDevice {
            device: Some(device),
            link,
            end: device_end,
            next: Next::at(0),
            now: 0,
        });
        Ok(id)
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
                    check_irq: true,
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

    /// Stops the run, as [`SimError::Interrupted`], once `flag` is set (as
    /// [`Network::set_stop`](crate::Network::set_stop)).
    pub fn set_stop(&mut self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>) {
        self.stop = Some(flag);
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
        let mut devices = Vec::new();
        for d in w.devices.iter_mut() {
            if let Some(mut dev) = d.device.take() {
                dev.finish(d.now);
                devices.push(dev);
            }
        }
        FunctionalOutcome {
            result,
            cores,
            calls: w.calls.clone(),
            global: w.global.take(),
            links: w
                .links
                .iter()
                .map(|l| UntimedLinkReport {
                    ends: l.ends,
                    words: l.delivered,
                })
                .collect(),
            devices,
        }
    }

    /// Runs every device that can run: one whose FIFO condition holds runs at its own
    /// clock, one that asked for a time runs at that time. Returns whether any ran with
    /// an effect (words moved) and whether any still waits for a time.
    fn run_devices(&mut self) -> (bool, bool) {
        let mut w = self.world.borrow_mut();
        let w = &mut *w;
        let mut moved_any = false;
        let mut timed = false;
        for d in w.devices.iter_mut() {
            let Some(dev) = d.device.as_mut() else {
                continue;
            };
            let link = &mut w.links[d.link];
            let ready = (d.next.on_input && link.can_read(d.end))
                || (d.next.on_output && link.can_write(d.end));
            let now = if ready {
                d.now
            } else if d.next.at != NEVER {
                timed = true;
                d.now.max(d.next.at)
            } else {
                continue;
            };
            let before = link.delivered[0]
                + link.delivered[1]
                + link.in_flight().iter().sum::<usize>() as u64;
            let mut port = DevicePort::untimed(link, d.end, now);
            d.next = dev.run(&mut port);
            d.now = now;
            let after = link.delivered[0]
                + link.delivered[1]
                + link.in_flight().iter().sum::<usize>() as u64;
            if after != before {
                moved_any = true;
                w.moved += 1;
            }
        }
        (moved_any, timed)
    }

    fn run_loop(&mut self) -> Result<(), SimError> {
        let n = self.coroutines.len();
        let mut blocked: Vec<Option<WaitCause>> = vec![None; n];
        let mut idle_rounds = 0u32;
        loop {
            // Once a round (each node runs a slice): the untimed run has no clock.
            if self
                .stop
                .as_ref()
                .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
            {
                return Err(SimError::Interrupted { time: 0 });
            }
            let mut alive = 0;
            let mut progressed = false;
            let moved_before = self.world.borrow().moved;
            // `id` names a node in three tables (coroutines, the world's call counts,
            // `blocked`): an index reads better than zipping them.
            #[allow(clippy::needless_range_loop)]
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
                let calls = self.world.borrow().calls[id];
                if calls >= self.call_limit {
                    // Reported like the timed emulator's cycle limit, counted in calls.
                    return Err(SimError::Runaway {
                        node: id,
                        time: calls,
                        limit: self.call_limit,
                    });
                }
            }
            let (device_moved, device_timed) = self.run_devices();
            let moved = self.world.borrow().moved != moved_before;
            if alive == 0 && !device_moved && !device_timed {
                return Ok(());
            }
            if progressed || moved || device_moved {
                idle_rounds = 0;
                continue;
            }
            // Only device clocks moved (or nothing at all): allow a device some rounds
            // of waiting for its own time before calling the network stuck.
            idle_rounds += 1;
            if alive == 0 && idle_rounds >= IDLE_ROUNDS {
                return Ok(());
            }
            if !device_timed || idle_rounds >= IDLE_ROUNDS {
                let calls = self.world.borrow().calls.clone();
                let blocked = blocked
                    .iter()
                    .enumerate()
                    .filter_map(|(node, cause)| {
                        cause.map(|cause| Blocked {
                            node,
                            time: calls[node],
                            reason: cause.reason(),
                        })
                    })
                    .collect();
                return Err(SimError::Deadlock { time: 0, blocked });
            }
        }
    }
}
