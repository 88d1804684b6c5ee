//! [`SimMachine`]: the timed [`Machine`] a node's firmware runs against.
//!
//! Every call first brings the node's clock up to date (the arithmetic charged since the
//! previous call, through [`SimMeter`](crate::meter::SimMeter)), then — only when the
//! clock has reached `next_sync` — takes the slow path: advance the timers, take pending
//! interrupts, and give control back to the scheduler if the clock passed the node's
//! limit. So interrupts are taken at machine-call boundaries, and the fast path of a
//! local-SRAM access is a compare, a load and an add.

use super::dma::{DmaBus, DmaNote};
use super::{NodeCore, NodeStats};
use crate::error::{Access, Fault, NodeId, SimError};
use crate::memory::NodeMemory;
use crate::memory::Place;
use crate::meter::take_pending;
use crate::sched::{LogEntry, Status, Wait, WaitCause, World};
use crate::time::Cycle;
use crate::trace::{TraceEvent, WaitKind};
use c40::cost::Overhead;
use c40::machine::Handler;
use c40::memmap::{Addr, MapError, LOCAL_SRAM_BASE};
use c40::periph::commport::PortReg;
use c40::periph::PeripheralReg;
use c40::regs::{Die, Iie, Iif, Interrupt, RegisterFile, St};
use c40::Machine;
use corosensei::Yielder;
use std::cell::RefCell;
use std::rc::Rc;

/// What the scheduler sends a node's coroutine when it resumes it.
#[derive(Debug)]
pub(crate) enum Resume {
    /// Run from `now` until the clock passes `limit`.
    Go { now: Cycle, limit: Cycle },
    /// Run only the DMA coprocessor, up to `until`, and stay suspended.
    Dma { until: Cycle },
    /// The run is over: hand the core back and unwind.
    Shutdown,
}

/// What a node's coroutine tells the scheduler when it gives control back.
#[derive(Debug)]
pub(crate) enum Yield {
    /// Its clock passed its limit; it is runnable (its status says so).
    Sync,
    /// It is waiting (its status holds the wait).
    Wait,
    /// It stopped on an error.
    Stop(Box<SimError>),
    /// It ran its DMA coprocessor as asked and is suspended as before.
    Served,
}

/// The payload of the unwinding that ends a suspended node's coroutine at shutdown. It is
/// never a panic of the firmware: the scheduler recognises and swallows it.
pub(crate) struct ShutdownUnwind;

/// A C40 node as its firmware sees it: a [`Machine`] with a clock.
pub struct SimMachine<'y> {
    id: NodeId,
    core: NodeCore,
    /// The node's clock.
    now: Cycle,
    /// The node may run until its clock passes this.
    limit: Cycle,
    /// The limit less the quantum: up to here the node is in exact order with the rest.
    exact_until: Cycle,
    quantum: Cycle,
    /// The next clock value at which the slow path must run.
    next_sync: Cycle,
    /// Cost of a local SRAM access (1 + wait states).
    sram_cost: Cycle,
    cycle_limit: Cycle,
    /// Interrupt-handler nesting depth (cycles charged inside go to `stats.interrupt`).
    depth: u32,
    /// Comm ports with something on the other end: the others can never raise a level
    /// interrupt, so the slow path does not look at them.
    connected: u8,
    /// Clock at the end of the previous machine call (for `max_call_gap`).
    last_call: Cycle,
    handlers: Vec<Handler<SimMachine<'y>>>,
    world: Rc<RefCell<World>>,
    yielder: &'y Yielder<Resume, Yield>,
}

impl<'y> SimMachine<'y> {
    pub(crate) fn new(
        id: NodeId,
        core: NodeCore,
        world: Rc<RefCell<World>>,
        yielder: &'y Yielder<Resume, Yield>,
        first: Resume,
    ) -> SimMachine<'y> {
        let (cycle_limit, quantum) = {
            let w = world.borrow();
            (w.cfg.cycle_limit, w.cfg.quantum)
        };
        let sram_cost = 1 + core.memory.map().local_sram_wait as Cycle;
        let mut m = SimMachine {
            id,
            core,
            now: 0,
            limit: 0,
            exact_until: 0,
            quantum,
            next_sync: 0,
            sram_cost,
            cycle_limit,
            depth: 0,
            connected: 0,
            last_call: 0,
            handlers: Vec::new(),
            world,
            yielder,
        };
        {
            let w = m.world.borrow();
            if let Some(ports) = w.ports.get(id) {
                for (p, le) in ports.iter().enumerate() {
                    if let Some((l, end)) = le {
                        let other = w.links[*l].ends[end.other().index()];
                        if other != crate::interconnect::Attach::Absent {
                            m.connected |= 1 << p;
                        }
                    }
                }
            }
        }
        match first {
            Resume::Go { now, limit } => {
                m.now = now;
                m.last_call = now;
                m.limit = limit;
                m.exact_until = limit.saturating_sub(quantum);
            }
            Resume::Shutdown | Resume::Dma { .. } => m.shutdown(),
        }
        m
    }

    /// The node's index.
    pub fn id(&self) -> NodeId {
        self.id
    }

    /// The node's clock (host-side inspection and tests; C40 firmware reads a timer).
    pub fn now(&mut self) -> Cycle {
        self.drain();
        self.now
    }

    /// The node's statistics so far.
    pub fn stats(&self) -> &NodeStats {
        &self.core.stats
    }

    /// The processor-private state (memories, registers), for tests and host-side tools.
    pub fn core(&self) -> &NodeCore {
        &self.core
    }

    /// Publishes the node's clock to the scheduler (used when the firmware panics).
    pub(crate) fn publish_time(&mut self) {
        self.drain();
        if let Ok(mut w) = self.world.try_borrow_mut() {
            w.slots[self.id].time = self.now;
        }
    }

    /// Hands the core back when the firmware returns.
    pub(crate) fn finish(mut self) -> NodeCore {
        self.drain();
        let mut w = self.world.borrow_mut();
        w.slots[self.id].time = self.now;
        w.slots[self.id].status = Status::Finished;
        w.publish_dma(self.id, false, (0, 0), crate::time::NEVER, 0);
        w.trace(TraceEvent::Finished {
            node: self.id,
            cycle: self.now,
        });
        drop(w);
        std::mem::take(&mut self.core)
    }

    // ---- time -------------------------------------------------------------------------

    #[inline(always)]
    fn spend(&mut self, c: Cycle) {
        self.now += c;
        if self.depth == 0 {
            self.core.stats.compute += c;
        } else {
            self.core.stats.interrupt += c;
        }
    }

    /// Charges the arithmetic done since the last call.
    #[inline(always)]
    fn drain(&mut self) {
        let p = take_pending();
        self.spend(p);
    }

    /// The start of every machine call.
    #[inline(always)]
    fn enter(&mut self) {
        self.drain();
        let gap = self.now - self.last_call;
        if gap > self.core.stats.max_call_gap {
            self.core.stats.max_call_gap = gap;
        }
        self.core.stats.calls += 1;
        if self.now >= self.next_sync {
            self.sync();
        }
    }

    /// The end of a machine call (for the call-gap statistic).
    #[inline(always)]
    fn leave(&mut self) {
        self.last_call = self.now;
    }

    /// The slow path: timers, interrupts, the quantum, the runaway limit.
    #[cold]
    fn sync(&mut self) {
        if self.now > self.cycle_limit {
            let err = SimError::Runaway {
                node: self.id,
                time: self.now,
                limit: self.cycle_limit,
            };
            self.stop(err);
        }
        self.core.advance_timers(self.now);
        self.advance_dma();
        self.take_interrupts();
        if self.now > self.limit {
            self.suspend();
        }
        self.plan_sync();
    }

    /// Works out when the slow path must next run.
    fn plan_sync(&mut self) {
        self.cap_limit();
        let mut t = self
            .limit
            .saturating_add(1)
            .min(self.cycle_limit.saturating_add(1));
        if self.core.regs.st.gie() {
            t = t.min(self.core.next_timer_interrupt());
            t = t.min(self.next_port_level_change());
        }
        if self.core.dma.active() {
            t = t.min(self.dma_next_action());
        }
        self.next_sync = t;
    }

    // ---- DMA ----------------------------------------------------------------------

    /// Runs the DMA coprocessor up to the node's clock, then handles what it reported.
    fn advance_dma(&mut self) {
        if !self.core.dma.active() {
            return;
        }
        let die = self.core.regs.die;
        let peripheral_wait = self.core.memory.map().peripheral_wait as Cycle;
        let mut bus = NodeBus {
            id: self.id,
            memory: &mut self.core.memory,
            world: &self.world,
            peripheral_wait,
        };
        let r = self.core.dma.advance(self.now, die, &mut bus);
        self.dma_notes();
        if let Err(fault) = r {
            self.fault_here(fault);
        }
    }

    fn dma_next_action(&mut self) -> Cycle {
        let peripheral_wait = self.core.memory.map().peripheral_wait as Cycle;
        let mut bus = NodeBus {
            id: self.id,
            memory: &mut self.core.memory,
            world: &self.world,
            peripheral_wait,
        };
        self.core.dma.next_action(&mut bus).max(self.now)
    }

    fn dma_notes(&mut self) {
        if self.core.dma.notes.is_empty() {
            return;
        }
        let notes = std::mem::take(&mut self.core.dma.notes);
        for note in notes {
            match note {
                DmaNote::Tcint(n) => self.core.regs.iif.0 |= Iif::dmaint_flag(n),
                DmaNote::Busy {
                    channel,
                    start,
                    end,
                } => {
                    let node = self.id;
                    self.world
                        .borrow_mut()
                        .trace_access(|| TraceEvent::DmaBusy {
                            node,
                            channel,
                            start,
                            end,
                        });
                }
            }
        }
        self.resync_soon();
    }

    /// IIE bits 1–24: the four comm-port events of port `port` (ICFULL, ICRDY, OCRDY,
    /// OCEMPTY in bits 0–3 of the result).
    fn port_irq_bits(&self, port: u8) -> u32 {
        if self.connected & (1 << port) == 0 {
            return 0;
        }
        (self.core.regs.iie.0 >> (1 + 4 * port as u32)) & 0xF
    }

    /// The earliest known time an enabled comm-port level may turn on. Conservative: a
    /// sync that finds nothing costs only host time.
    fn next_port_level_change(&mut self) -> Cycle {
        if self.core.regs.iie.0 & 0x01FF_FFFE == 0 {
            return crate::time::NEVER;
        }
        let mut t = crate::time::NEVER;
        let mut w = self.world.borrow_mut();
        for port in 0..6u8 {
            // ICRDY and OCRDY turn on when a word is ready or there is room, which the
            // link can tell in advance. ICFULL and OCEMPTY have no such time: they wake
            // the node on every word completion (`on_change`). Timing them by ICRDY's
            // or OCRDY's time, as until 2026-12-15, woke an IDLE node at once, and for
            // ever, while a word sat in its input FIFO (no firmware of the project
            // enables them).
            let bits = self.port_irq_bits(port);
            if bits & 0b0010 != 0 {
                if let Some(at) = w.port_ready_at(self.id, port, true) {
                    t = t.min(at);
                }
            }
            if bits & 0b0100 != 0 {
                if let Some(at) = w.port_ready_at(self.id, port, false) {
                    t = t.min(at);
                }
            }
        }
        t.max(self.now)
    }

    /// The highest-priority enabled comm-port level that is on now, if it beats `best`.
    fn pending_port_level(&mut self, best: Option<Interrupt>) -> Option<Interrupt> {
        if self.core.regs.iie.0 & 0x01FF_FFFE == 0 {
            return best;
        }
        let mut best = best;
        for port in 0..6u8 {
            let bits = self.port_irq_bits(port);
            if bits == 0 {
                continue;
            }
            // Ports' vectors rise with the port number: stop once they cannot win.
            if best.is_some_and(|b| b.vector() < Interrupt::IcFull(port).vector()) {
                break;
            }
            let v = self.world.borrow_mut().port_view(self.id, port, self.now);
            if let Some(irq) = v.level_interrupt(port, bits) {
                if best.is_none_or(|b| irq.vector() < b.vector()) {
                    best = Some(irq);
                }
            }
        }
        best
    }

    /// Lowers the limit after this node's own action scheduled an event (a link step):
    /// the scheduler must get control back in time to process it, or a node waiting on
    /// that link would never be woken while this one runs on.
    fn cap_limit(&mut self) {
        let next_event = self.world.borrow().events.peek_time();
        let cap = next_event.saturating_sub(1).saturating_add(self.quantum);
        if cap < self.limit {
            self.limit = cap;
            self.exact_until = self.exact_until.min(next_event.saturating_sub(1));
        }
    }

    /// A CPU register read (LDI from a control register: one cycle).
    fn read_control<T>(&mut self, get: impl FnOnce(&RegisterFile) -> T) -> T {
        self.enter();
        self.spend(1);
        self.leave();
        get(&self.core.regs)
    }

    /// A CPU register write (one cycle); the change may enable an interrupt or a DMA
    /// synchronisation, so the next call takes the slow path.
    fn write_control(&mut self, set: impl FnOnce(&mut RegisterFile)) {
        self.enter();
        self.spend(1);
        set(&mut self.core.regs);
        self.resync_soon();
        self.leave();
    }

    /// Forces the slow path at the next call (after a control-register change).
    fn resync_soon(&mut self) {
        self.cap_limit();
        self.next_sync = 0;
    }

    /// Gives control back while staying runnable.
    fn suspend(&mut self) {
        {
            let mut w = self.world.borrow_mut();
            w.slots[self.id].time = self.now;
            w.slots[self.id].status = Status::Runnable;
            w.log(LogEntry::Suspend {
                node: self.id,
                time: self.now,
                waiting: false,
            });
        }
        self.core.stats.suspensions += 1;
        let r = self.yield_to_scheduler(Yield::Sync);
        self.resumed(r);
    }

    /// Gives control to the scheduler; serves DMA steps until it resumes the CPU.
    fn yield_to_scheduler(&mut self, y: Yield) -> Resume {
        self.publish_dma();
        let mut r = self.yielder.suspend(y);
        while let Resume::Dma { until } = r {
            self.serve_dma(until);
            r = self.yielder.suspend(Yield::Served);
        }
        r
    }

    /// Tells the scheduler what the DMA coprocessor will do while the CPU is suspended.
    fn publish_dma(&mut self) {
        let active = self.core.dma.active();
        let (next, ports) = if active {
            let peripheral_wait = self.core.memory.map().peripheral_wait as Cycle;
            let mut bus = NodeBus {
                id: self.id,
                memory: &mut self.core.memory,
                world: &self.world,
                peripheral_wait,
            };
            (
                self.core.dma.next_action(&mut bus),
                self.core.dma.stalled_ports(),
            )
        } else {
            (crate::time::NEVER, (0, 0))
        };
        self.world
            .borrow_mut()
            .publish_dma(self.id, active, ports, next, self.core.dma.free_at());
    }

    /// A DmaStep: runs the coprocessor up to `until` at its own times while the CPU
    /// stays where it is (ahead, or waiting). DMAINT flags are latched; a CPU in IDLE
    /// whose interrupt became pending is woken at `until`.
    fn serve_dma(&mut self, mut until: Cycle) {
        loop {
            self.serve_dma_once(until);
            // Its next step may be the scheduler's next move: take it here.
            match self.world.borrow_mut().take_next_dma_step_of(self.id) {
                Some(t) => until = t,
                None => return,
            }
        }
    }

    /// One DmaStep of [`serve_dma`](Self::serve_dma).
    fn serve_dma_once(&mut self, until: Cycle) {
        if self.core.dma.active() {
            let die = self.core.regs.die;
            let peripheral_wait = self.core.memory.map().peripheral_wait as Cycle;
            let mut bus = NodeBus {
                id: self.id,
                memory: &mut self.core.memory,
                world: &self.world,
                peripheral_wait,
            };
            let r = self.core.dma.advance(until, die, &mut bus);
            self.dma_notes();
            if let Err(fault) = r {
                self.fault_here(fault);
            }
        }
        self.publish_dma();
        let wake = {
            let w = self.world.borrow();
            match &w.slots[self.id].status {
                Status::Waiting(wait)
                    if matches!(wait.reason, WaitCause::Idle { .. })
                        && self.core.pending_latched().is_some() =>
                {
                    Some(wait.token)
                }
                _ => None,
            }
        };
        if let Some(token) = wake {
            self.world.borrow_mut().wake(self.id, token, until);
        }
    }

    fn resumed(&mut self, r: Resume) {
        match r {
            Resume::Go { now, limit } => {
                if now > self.now {
                    self.core.stats.wait += now - self.now;
                    self.now = now;
                }
                self.last_call = self.now;
                self.limit = limit;
                self.exact_until = limit.saturating_sub(self.quantum);
                // Other nodes ran: what the ports show may have changed.
                self.next_sync = 0;
            }
            Resume::Shutdown | Resume::Dma { .. } => self.shutdown(),
        }
    }

    /// Waits until `deadline` or a wake-up; returns with the clock at the wake time.
    fn wait(
        &mut self,
        deadline: Cycle,
        reason: WaitCause,
        on_input: u8,
        on_output: u8,
        on_change: u8,
    ) {
        let kind = match reason {
            WaitCause::Input(port) => WaitKind::Input(port),
            WaitCause::Output(port) => WaitKind::Output(port),
            WaitCause::Idle { .. } => WaitKind::Idle,
        };
        let since = self.now;
        {
            let mut w = self.world.borrow_mut();
            let wait = Wait {
                since: self.now,
                deadline,
                reason,
                on_input,
                on_output,
                on_change,
                token: 0,
                queued: crate::time::NEVER,
            };
            w.begin_wait(self.id, self.now, wait);
            w.log(LogEntry::Suspend {
                node: self.id,
                time: self.now,
                waiting: true,
            });
        }
        self.core.stats.suspensions += 1;
        let r = self.yield_to_scheduler(Yield::Wait);
        self.resumed(r);
        let (node, until) = (self.id, self.now);
        self.world.borrow_mut().trace(TraceEvent::Wait {
            node,
            kind,
            since,
            until,
        });
    }

    /// Stops the run with an error. Does not return.
    fn stop(&mut self, err: SimError) -> ! {
        {
            let mut w = self.world.borrow_mut();
            w.slots[self.id].time = self.now;
            w.slots[self.id].status = Status::Stopped;
        }
        let _ = self.yielder.suspend(Yield::Stop(Box::new(err)));
        self.shutdown()
    }

    fn fault_here(&mut self, fault: Fault) -> ! {
        let err = SimError::Fault {
            node: self.id,
            time: self.now,
            fault,
        };
        self.stop(err)
    }

    /// Hands the core to the scheduler and unwinds the coroutine's stack.
    fn shutdown(&mut self) -> ! {
        let core = std::mem::take(&mut self.core);
        self.world
            .borrow_mut()
            .final_cores_push(self.id, core, self.now);
        std::panic::resume_unwind(Box::new(ShutdownUnwind))
    }

    // ---- interrupts ---------------------------------------------------------------

    /// The highest-priority pending enabled interrupt: latched flags in IIF, and the
    /// comm-port levels (which have no flags; facts §2.1).
    fn pending_interrupt(&mut self) -> Option<Interrupt> {
        let latched = self.core.pending_latched();
        self.pending_port_level(latched)
    }

    fn take_interrupts(&mut self) {
        loop {
            let Some(irq) = self.pending_interrupt() else {
                return;
            };
            if !self.core.regs.st.gie() && irq != Interrupt::Nmi {
                return;
            }
            self.take(irq);
        }
    }

    /// Takes one interrupt: acknowledge, save GIE in PGIE, clear GIE, fetch the vector,
    /// run the handler, RETI (facts §4.2 describes this C4x behaviour; UNCONFIRMED there
    /// and chosen here).
    fn take(&mut self, irq: Interrupt) {
        if let Some(flag) = irq.iif_flag() {
            self.core.regs.iif.0 &= !flag;
        }
        let st = self.core.regs.st;
        self.core.regs.st = st.with(St::PGIE, st.gie()).with(St::GIE, false);
        self.core.stats.interrupts += 1;
        {
            let mut w = self.world.borrow_mut();
            w.log(LogEntry::Interrupt {
                node: self.id,
                time: self.now,
                vector: irq.vector(),
            });
        }
        self.depth += 1;
        let start = self.now;
        self.spend(Overhead::InterruptService.cycles() as Cycle);
        let vector_addr = self.core.regs.ivtp.wrapping_add(irq.vector());
        let target = match self.memory_read(vector_addr) {
            Ok(v) => v,
            Err(_) => self.fault_here(Fault::BadVector {
                irq,
                vector_addr,
                target: 0,
            }),
        };
        let idx = target.wrapping_sub(self.core.code_base) as usize;
        let Some(&handler) = self.handlers.get(idx) else {
            self.fault_here(Fault::BadVector {
                irq,
                vector_addr,
                target,
            })
        };
        self.leave();
        handler(self);
        self.drain();
        self.depth -= 1;
        let (node, vector, end) = (self.id, irq.vector(), self.now);
        self.world.borrow_mut().trace(TraceEvent::Interrupt {
            node,
            vector,
            start,
            end,
        });
        // RETI: GIE from PGIE.
        let st = self.core.regs.st;
        self.core.regs.st = st.with(St::GIE, st.pgie());
        self.plan_sync();
    }

    // ---- memory -------------------------------------------------------------------

    /// A memory read without the call bookkeeping (used for vector fetches).
    fn memory_read(&mut self, addr: Addr) -> Result<u32, MapError> {
        match self.core.memory.place(addr, false)? {
            Place::Local {
                region,
                index,
                wait,
            } => {
                self.spend(1 + wait as Cycle);
                Ok(self.core.memory.get(region, index))
            }
            Place::Global { index, wait } => Ok(self.global_access(index, wait, None)),
            Place::Peripheral { addr, .. } => Err(MapError::Unmapped { addr }),
        }
    }

    /// A global-SRAM access: arbitrate for the shared bus, then read (or write).
    fn global_access(&mut self, index: usize, wait: u32, write: Option<u32>) -> u32 {
        let mut w = self.world.borrow_mut();
        let Some(g) = w.global.as_mut() else { return 0 };
        let done = g.arbitrate(self.now, 1 + wait as Cycle);
        let v = match write {
            Some(v) => {
                g.set(index, v);
                v
            }
            None => g.get(index),
        };
        drop(w);
        let busy = done - self.now - (1 + wait as Cycle);
        self.core.stats.wait += busy;
        self.now += busy;
        self.spend(1 + wait as Cycle);
        v
    }

    #[cold]
    fn read_slow(&mut self, addr: Addr) -> u32 {
        match self.core.memory.place(addr, false) {
            Ok(Place::Local {
                region,
                index,
                wait,
            }) => {
                self.spend(1 + wait as Cycle);
                self.core.memory.get(region, index)
            }
            Ok(Place::Global { index, wait }) => self.global_access(index, wait, None),
            Ok(Place::Peripheral { addr, wait }) => {
                self.spend(1 + wait as Cycle);
                self.peripheral_read(addr)
            }
            Err(error) => self.fault_here(Fault::Memory {
                access: Access::Read,
                error,
            }),
        }
    }

    #[cold]
    fn write_slow(&mut self, addr: Addr, value: u32) {
        match self.core.memory.place(addr, true) {
            Ok(Place::Local {
                region,
                index,
                wait,
            }) => {
                self.spend(1 + wait as Cycle);
                self.core.memory.set(region, index, value);
            }
            Ok(Place::Global { index, wait }) => {
                self.global_access(index, wait, Some(value));
            }
            Ok(Place::Peripheral { addr, wait }) => {
                self.spend(1 + wait as Cycle);
                self.peripheral_write(addr, value);
            }
            Err(error) => self.fault_here(Fault::Memory {
                access: Access::Write,
                error,
            }),
        }
    }

    fn peripheral_read(&mut self, addr: Addr) -> u32 {
        match PeripheralReg::decode(addr) {
            Some(PeripheralReg::Gbcr) => self.core.bus_control[0],
            Some(PeripheralReg::Lbcr) => self.core.bus_control[1],
            Some(PeripheralReg::Timer(n, reg)) => {
                self.core.advance_timers(self.now);
                self.core.timers[n as usize].read(reg, self.now)
            }
            Some(PeripheralReg::CommPort(port, reg)) => match reg {
                PortReg::InputFifo => self.port_read(port),
                PortReg::Cpcr => self.port_cpcr(port),
                PortReg::OutputFifo => 0, // write-only: reads as 0
            },
            Some(PeripheralReg::Dma(n, reg)) => {
                self.advance_dma();
                self.core.dma.read_reg(n, reg)
            }
            None => self.fault_here(Fault::NoRegister {
                access: Access::Read,
                addr,
            }),
        }
    }

    fn peripheral_write(&mut self, addr: Addr, value: u32) {
        match PeripheralReg::decode(addr) {
            Some(PeripheralReg::Gbcr) => self.core.bus_control[0] = value,
            Some(PeripheralReg::Lbcr) => self.core.bus_control[1] = value,
            Some(PeripheralReg::Timer(n, reg)) => {
                self.core.advance_timers(self.now);
                self.core.timers[n as usize].write(reg, value, self.now);
                self.resync_soon();
            }
            Some(PeripheralReg::CommPort(port, reg)) => match reg {
                PortReg::OutputFifo => self.port_write(port, value),
                PortReg::Cpcr => {
                    use c40::periph::commport::cpcr;
                    let (ich, och) = (value & cpcr::ICH != 0, value & cpcr::OCH != 0);
                    self.world
                        .borrow_mut()
                        .port_halt(self.id, port, self.now, ich, och);
                    self.resync_soon();
                }
                PortReg::InputFifo => {} // read-only: writes are ignored
            },
            Some(PeripheralReg::Dma(n, reg)) => {
                self.advance_dma();
                if let Err(fault) = self.core.dma.write_reg(n, reg, value, self.now) {
                    self.fault_here(fault);
                }
                self.resync_soon();
            }
            None => self.fault_here(Fault::NoRegister {
                access: Access::Write,
                addr,
            }),
        }
    }

    // ---- comm ports ---------------------------------------------------------------

    /// Reads a port's input FIFO; an empty FIFO stalls the access until a word arrives
    /// (facts §2.1 "Blocking"). A stalled processor takes no interrupts.
    fn port_read(&mut self, port: u8) -> u32 {
        loop {
            self.advance_dma();
            let got = self
                .world
                .borrow_mut()
                .port_try_read(self.id, port, self.now);
            if let Some(v) = got {
                self.resync_soon();
                return v;
            }
            let deadline = self.world.borrow_mut().port_ready_at(self.id, port, true);
            let deadline = deadline.unwrap_or(crate::time::NEVER).max(self.now);
            // The DMA coprocessor goes on by itself meanwhile (DmaStep events).
            self.wait(deadline, WaitCause::Input(port), 1 << port, 0, 0);
        }
    }

    /// Writes a port's output FIFO; a full FIFO stalls the access until there is room.
    fn port_write(&mut self, port: u8, value: u32) {
        loop {
            self.advance_dma();
            let done = self
                .world
                .borrow_mut()
                .port_try_write(self.id, port, self.now, value);
            if done {
                self.resync_soon();
                return;
            }
            let deadline = self.world.borrow_mut().port_ready_at(self.id, port, false);
            let deadline = deadline.unwrap_or(crate::time::NEVER).max(self.now);
            self.wait(deadline, WaitCause::Output(port), 0, 1 << port, 0);
        }
    }

    /// Reads CPCR. The token bit changes a handover time after the grant, which can be
    /// sooner than the one-word lookahead of the link, so the read first waits until the
    /// rest of the machine has caught up with this node's clock (exact at any quantum).
    fn port_cpcr(&mut self, port: u8) -> u32 {
        while self.now > self.exact_until {
            self.suspend();
        }
        self.world
            .borrow_mut()
            .port_view(self.id, port, self.now)
            .cpcr()
    }

    fn set_vector_table(&mut self, register: &'static str, value: u32) {
        if value & 0x1FF != 0 {
            self.fault_here(Fault::MisalignedVectorTable { register, value });
        }
    }
}

impl Machine for SimMachine<'_> {
    #[inline]
    fn read(&mut self, addr: Addr) -> u32 {
        self.enter();
        let off = addr.wrapping_sub(LOCAL_SRAM_BASE) as usize;
        let v = match self.core.memory.local_sram().get(off) {
            Some(&v) => {
                let c = self.sram_cost;
                self.spend(c);
                v
            }
            None => self.read_slow(addr),
        };
        self.leave();
        v
    }

    #[inline]
    fn write(&mut self, addr: Addr, value: u32) {
        self.enter();
        let off = addr.wrapping_sub(LOCAL_SRAM_BASE) as usize;
        match self.core.memory.local_sram_mut().get_mut(off) {
            Some(w) => {
                *w = value;
                let c = self.sram_cost;
                self.spend(c);
            }
            None => self.write_slow(addr, value),
        }
        self.leave();
    }

    #[inline]
    fn charge(&mut self, cost: Overhead) {
        self.enter();
        self.spend(cost.cycles() as Cycle);
        self.leave();
    }

    fn st(&mut self) -> St {
        self.read_control(|r| r.st)
    }
    fn set_st(&mut self, st: St) {
        self.write_control(|r| r.st = st);
    }
    fn iie(&mut self) -> Iie {
        self.read_control(|r| r.iie)
    }
    fn set_iie(&mut self, iie: Iie) {
        self.write_control(|r| r.iie = iie);
    }
    fn iif(&mut self) -> Iif {
        self.enter();
        self.spend(1);
        self.core.advance_timers(self.now);
        self.leave();
        self.core.regs.iif
    }
    fn set_iif(&mut self, iif: Iif) {
        self.enter();
        self.spend(1);
        self.core.advance_timers(self.now);
        self.core.regs.iif = iif;
        self.resync_soon();
        self.leave();
    }
    fn die(&mut self) -> Die {
        self.read_control(|r| r.die)
    }
    fn set_die(&mut self, die: Die) {
        self.write_control(|r| r.die = die);
    }
    fn ivtp(&mut self) -> Addr {
        self.read_control(|r| r.ivtp)
    }
    fn set_ivtp(&mut self, ivtp: Addr) {
        self.enter();
        self.spend(1);
        self.set_vector_table("IVTP", ivtp);
        self.core.regs.ivtp = ivtp;
        self.leave();
    }
    fn tvtp(&mut self) -> Addr {
        self.read_control(|r| r.tvtp)
    }
    fn set_tvtp(&mut self, tvtp: Addr) {
        self.enter();
        self.spend(1);
        self.set_vector_table("TVTP", tvtp);
        self.core.regs.tvtp = tvtp;
        self.leave();
    }

    fn idle(&mut self) {
        self.enter();
        self.spend(1);
        let st = self.core.regs.st;
        self.core.regs.st = st.with(St::GIE, true);
        loop {
            self.core.advance_timers(self.now);
            self.advance_dma();
            if let Some(irq) = self.pending_interrupt() {
                self.take(irq);
                break;
            }
            // A DMAINT wakes the node from its DmaStep (`serve_dma`).
            let deadline = self
                .core
                .next_timer_interrupt()
                .min(self.next_port_level_change());
            let (mut on_input, mut on_output, mut on_change) = (0u8, 0u8, 0u8);
            for port in 0..6u8 {
                let bits = self.port_irq_bits(port);
                if bits & 0b0010 != 0 {
                    on_input |= 1 << port;
                }
                if bits & 0b0100 != 0 {
                    on_output |= 1 << port;
                }
                if bits & 0b1001 != 0 {
                    on_change |= 1 << port;
                }
            }
            let reason = WaitCause::Idle {
                iie: self.core.regs.iie.0,
                iif: self.core.regs.iif.0,
            };
            self.wait(deadline, reason, on_input, on_output, on_change);
        }
        self.plan_sync();
        self.leave();
    }

    fn install_handler(&mut self, vector: u32, handler: Handler<Self>) {
        let idx = crate::node::handler_slot(&mut self.handlers, handler);
        let code_addr = self.core.code_base.wrapping_add(idx as u32);
        let ivtp = self.core.regs.ivtp;
        // install_int_vector stores the handler's address into the table: one write.
        self.write(ivtp.wrapping_add(vector), code_addr);
    }

    fn fault(&mut self, reason: &'static str, value: u32) -> ! {
        self.drain();
        self.fault_here(Fault::Firmware { reason, value })
    }

    fn annotate(&mut self, tag: u32, value: u32) {
        self.drain();
        let (node, cycle) = (self.id, self.now);
        let mut w = self.world.borrow_mut();
        if w.cfg.keep_annotations {
            self.core.annotations.push((cycle, tag, value));
        }
        w.trace(TraceEvent::Annotation {
            node,
            cycle,
            tag,
            value,
        });
    }
}

impl Default for NodeCore {
    /// An empty core (no memory): what a machine holds after handing its core back.
    fn default() -> Self {
        let empty = c40::memmap::MemoryMap {
            local_sram_words: 0,
            eprom_words: 0,
            global_sram_words: 0,
            ..c40::memmap::MemoryMap::PPDS
        };
        NodeCore::new(empty)
    }
}

/// The node as its DMA coprocessor sees it: memory and comm-port FIFOs at a cycle.
struct NodeBus<'a> {
    id: NodeId,
    memory: &'a mut NodeMemory,
    world: &'a RefCell<World>,
    peripheral_wait: Cycle,
}

impl DmaBus for NodeBus<'_> {
    fn read(&mut self, addr: u32, t: Cycle) -> Result<Option<(u32, Cycle)>, Fault> {
        match self.memory.place(addr, false) {
            Ok(Place::Local {
                region,
                index,
                wait,
            }) => Ok(Some((self.memory.get(region, index), 1 + wait as Cycle))),
            Ok(Place::Global { index, wait }) => {
                let mut w = self.world.borrow_mut();
                let Some(g) = w.global.as_mut() else {
                    return Ok(Some((0, 1)));
                };
                let done = g.arbitrate(t, 1 + wait as Cycle);
                Ok(Some((g.get(index), done - t)))
            }
            Ok(Place::Peripheral { addr, .. }) => match c40::periph::commport::decode(addr) {
                Some((p, PortReg::InputFifo)) => {
                    // The coprocessor may run behind its CPU's clock and behind the link
                    // (its CPU ran ahead, or its DmaStep came after the link moved on):
                    // it acts no earlier than the link allows, and waits until then.
                    let mut w = self.world.borrow_mut();
                    let at = t.max(w.port_earliest_action(self.id, p));
                    let v = w.port_try_read(self.id, p, at);
                    Ok(v.map(|v| (v, (at - t) + 1 + self.peripheral_wait)))
                }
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

    fn write(&mut self, addr: u32, value: u32, t: Cycle) -> Result<Option<Cycle>, Fault> {
        match self.memory.place(addr, true) {
            Ok(Place::Local {
                region,
                index,
                wait,
            }) => {
                self.memory.set(region, index, value);
                Ok(Some(1 + wait as Cycle))
            }
            Ok(Place::Global { index, wait }) => {
                let mut w = self.world.borrow_mut();
                let Some(g) = w.global.as_mut() else {
                    return Ok(Some(1));
                };
                let done = g.arbitrate(t, 1 + wait as Cycle);
                g.set(index, value);
                Ok(Some(done - t))
            }
            Ok(Place::Peripheral { addr, .. }) => match c40::periph::commport::decode(addr) {
                Some((p, PortReg::OutputFifo)) => {
                    let mut w = self.world.borrow_mut();
                    let at = t.max(w.port_earliest_action(self.id, p));
                    let ok = w.port_try_write(self.id, p, at, value);
                    Ok(ok.then_some((at - t) + 1 + self.peripheral_wait))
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

    fn input_ready(&mut self, p: u8, t: Cycle) -> bool {
        let mut w = self.world.borrow_mut();
        let at = t.max(w.port_earliest_action(self.id, p));
        w.port_view(self.id, p, at).input > 0
    }

    fn output_room(&mut self, p: u8, t: Cycle) -> bool {
        let mut w = self.world.borrow_mut();
        let at = t.max(w.port_earliest_action(self.id, p));
        w.port_view(self.id, p, at).output < crate::commport::FIFO_WORDS
    }

    fn ready_at(&mut self, p: u8, input: bool) -> Option<Cycle> {
        self.world.borrow_mut().port_ready_at(self.id, p, input)
    }
}
