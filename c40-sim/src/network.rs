//! A network of emulated C40 nodes and the run loop that drives it.
//!
//! ```no_run
//! use c40::Machine;
//! use c40_sim::{Network, Program, SimConfig};
//!
//! struct Hello;
//! impl Program for Hello {
//!     fn run<M: Machine>(self, m: &mut M) {
//!         m.write(0x0030_1000, 42);
//!     }
//! }
//!
//! let mut net = Network::new(SimConfig::default());
//! net.add_node(c40::memmap::MemoryMap::PPDS, Hello);
//! let outcome = net.run();
//! assert!(outcome.result.is_ok());
//! ```

use crate::commport::{End, LinkEvent, LinkTiming};
use crate::error::{Blocked, NodeId, SimError};
use crate::interconnect::Attach;
use crate::memory::GlobalSram;
use crate::node::machine::{Resume, ShutdownUnwind, Yield};
use crate::node::{NodeCore, NodeStats, SimMachine};
use crate::sched::{Event, LogEntry, SimConfig, Slot, Status, World};
use crate::time::{Cycle, NEVER};
use c40::memmap::MemoryMap;
use c40::Machine;
use corosensei::stack::DefaultStack;
use corosensei::{Coroutine, CoroutineResult};
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A firmware entry point: what one node runs from reset.
///
/// Generic over the machine, so the same program runs on the timed emulator and on the
/// functional backend.
pub trait Program: 'static {
    /// Runs the program on `m`. Returning ends the node (the real firmware loops forever;
    /// returning is how tests and bounded runs finish).
    fn run<M: Machine>(self, m: &mut M);
}

type NodeCoroutine = Coroutine<Resume, Yield, Box<NodeCore>, DefaultStack>;

/// A network of nodes ready to run.
pub struct Network {
    world: Rc<RefCell<World>>,
    coroutines: Vec<Option<NodeCoroutine>>,
    stack_bytes: usize,
    stop: Option<Arc<AtomicBool>>,
}

/// What a node ended as.
#[derive(Debug)]
pub struct NodeReport {
    /// The node's clock when the run ended (when it finished, stopped or blocked).
    pub time: Cycle,
    /// Whether its firmware returned.
    pub finished: bool,
    /// The processor-private state at the end: memories and registers.
    pub core: NodeCore,
}

impl NodeReport {
    /// The node's statistics.
    pub fn stats(&self) -> &NodeStats {
        &self.core.stats
    }
}

/// The result of a run: the error that stopped it, if any, and everything the nodes
/// produced up to then.
pub struct RunOutcome {
    /// `Ok` when every node's firmware returned.
    pub result: Result<(), SimError>,
    /// Each node at the end of the run.
    pub nodes: Vec<NodeReport>,
    /// The scheduler's decision log (empty unless [`SimConfig::keep_log`]).
    pub log: Vec<LogEntry>,
    /// The global SRAM at the end, if the board has one.
    pub global: Option<GlobalSram>,
    /// What crossed each link.
    pub links: Vec<LinkReport>,
    /// The devices, handed back (downcast with [`Device::as_any`](crate::device::Device::as_any)).
    pub devices: Vec<Box<dyn crate::device::Device>>,
}

/// What crossed one link during a run.
#[derive(Debug)]
pub struct LinkReport {
    /// What sits at end A (the token owner at reset) and end B.
    pub ends: [Attach; 2],
    /// Every word and handover, in order.
    pub events: Vec<LinkEvent>,
    /// Actions that reached the link after it had processed their cycle (possible only
    /// when nodes run ahead by more than a word time; 0 at the reference quantum).
    pub late_actions: u64,
}

impl LinkReport {
    /// The words that crossed the link, in order (the handovers left out).
    pub fn words(&self) -> impl Iterator<Item = &crate::commport::WordEvent> {
        self.events.iter().filter_map(|e| match e {
            LinkEvent::Word(w) => Some(w),
            LinkEvent::Handover(_) => None,
        })
    }
}

impl std::fmt::Debug for RunOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOutcome")
            .field("result", &self.result)
            .field("nodes", &self.nodes)
            .field("links", &self.links.len())
            .field("devices", &self.devices.len())
            .finish_non_exhaustive()
    }
}

impl RunOutcome {
    /// The latest clock any node reached.
    pub fn end_time(&self) -> Cycle {
        self.nodes.iter().map(|n| n.time).max().unwrap_or(0)
    }
}

impl Network {
    /// An empty network.
    pub fn new(cfg: SimConfig) -> Network {
        let stack_bytes = cfg.stack_bytes;
        Network {
            world: Rc::new(RefCell::new(World::new(cfg))),
            coroutines: Vec::new(),
            stack_bytes,
            stop: None,
        }
    }

    /// Gives the board a global SRAM of `words` words shared by all nodes (the PPDS has
    /// 128K, [`c40::memmap::GLOBAL_SRAM_WORDS`]).
    pub fn with_global_sram(self, words: u32) -> Network {
        self.world.borrow_mut().global = Some(GlobalSram::new(words));
        self
    }

    /// Joins two node ports with a link. Exactly one of the two ports must own the token
    /// at reset (ports 0–2 do, facts §2.3): that end becomes the link's end `A`.
    ///
    /// # Errors
    /// A port number above 5, a port already connected, or two ports that both own (or
    /// both lack) the token at reset.
    pub fn connect(
        &mut self,
        a: (NodeId, u8),
        b: (NodeId, u8),
        timing: LinkTiming,
    ) -> Result<usize, SimError> {
        timing.validate().map_err(SimError::Config)?;
        for (node, port) in [a, b] {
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
        }
        let (owner, other) = match (a.1 < 3, b.1 < 3) {
            (true, false) => (a, b),
            (false, true) => (b, a),
            (true, true) => {
                return Err(SimError::Config(format!(
                    "link between node {} port {} and node {} port {}: both own the token at reset (ports 0–2); wire port k to port k+3",
                    a.0, a.1, b.0, b.1
                )))
            }
            (false, false) => {
                return Err(SimError::Config(format!(
                    "link between node {} port {} and node {} port {}: neither owns the token at reset (ports 3–5); wire port k to port k+3",
                    a.0, a.1, b.0, b.1
                )))
            }
        };
        let mut w = self.world.borrow_mut();
        Ok(w.add_link(
            timing,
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

    /// Connects the links of `topology` (its nodes must have been added, in id order).
    /// Devices are attached separately with [`Network::attach_device`], since what sits
    /// behind them (the PC program) is the caller's.
    ///
    /// # Errors
    /// When the network has a different number of nodes, or a link cannot be made.
    pub fn wire(
        &mut self,
        topology: &crate::topology::Topology,
        timing: LinkTiming,
    ) -> Result<(), SimError> {
        let have = self.coroutines.len();
        if have != topology.node_count() {
            return Err(SimError::Config(format!(
                "topology {} has {} nodes but the network has {have}",
                topology.name(),
                topology.node_count()
            )));
        }
        self.world.borrow_mut().link_timing = timing;
        for link in topology.links() {
            self.connect(
                (link.a.node, link.a.port.number()),
                (link.b.node, link.b.port.number()),
                timing,
            )?;
        }
        Ok(())
    }

    /// Attaches a device (such as the PC's interface card) to a node's comm port. The
    /// device owns the token at reset when the node's port does not (ports 3–5).
    ///
    /// # Errors
    /// A port number above 5 or a port already connected.
    pub fn attach_device(
        &mut self,
        node: NodeId,
        port: u8,
        device: Box<dyn crate::device::Device>,
    ) -> Result<usize, SimError> {
        if port > 5 {
            return Err(SimError::Config(format!(
                "node {node} has no comm port {port} (ports are 0–5)"
            )));
        }
        let mut w = self.world.borrow_mut();
        if w.ports.get(node).and_then(|p| p[port as usize]).is_some() {
            return Err(SimError::Config(format!(
                "node {node} port {port} is already connected"
            )));
        }
        let device_end = if port < 3 { End::B } else { End::A };
        Ok(w.add_device(device, Attach::Node { node, port }, device_end))
    }

    /// The events of every link so far, in link order (for tests and reports).
    pub fn link_count(&self) -> usize {
        self.world.borrow().links.len()
    }

    /// Adds a node that runs `program` from reset, with memories sized by `map`.
    ///
    /// # Errors
    /// When the host cannot allocate the node's coroutine stack.
    pub fn add_node<P: Program>(&mut self, map: MemoryMap, program: P) -> NodeId {
        self.add_node_with(NodeCore::new(map), move |m: &mut SimMachine<'_>| {
            program.run(m)
        })
    }

    /// Adds a node with a prepared core (memories already loaded) running `f`. This is
    /// the lower-level form of [`Network::add_node`], for tests and loaders.
    pub fn add_node_with<F>(&mut self, core: NodeCore, f: F) -> NodeId
    where
        F: for<'y> FnOnce(&mut SimMachine<'y>) + 'static,
    {
        let id = self.coroutines.len();
        self.world.borrow_mut().slots.push(Slot {
            time: 0,
            status: Status::Runnable,
            dma: Default::default(),
        });
        let world = self.world.clone();
        // The closure is moved onto the coroutine stack, which takes at most 1 KB: box the core.
        let core = Box::new(core);
        // A stack the host cannot allocate is a host problem, not an emulated one.
        let stack = DefaultStack::new(self.stack_bytes).expect("allocate a coroutine stack");
        let co = Coroutine::with_stack(
            stack,
            move |y: &corosensei::Yielder<Resume, Yield>, first| {
                let mut m = SimMachine::new(id, *core, world, y, first);
                if let Err(payload) = catch_unwind(AssertUnwindSafe(|| f(&mut m))) {
                    // A firmware panic: publish the node's clock so the report says when, then
                    // let the panic continue to the scheduler. (The shutdown unwinding passes
                    // through here too and is re-raised untouched.)
                    if !payload.is::<ShutdownUnwind>() {
                        m.publish_time();
                    }
                    std::panic::resume_unwind(payload);
                }
                Box::new(m.finish())
            },
        );
        self.coroutines.push(Some(co));
        id
    }

    /// Streams the run's trace to `sink`, with `header` describing the run (its links
    /// are filled in when the run starts).
    pub fn set_trace(
        &mut self,
        sink: Box<dyn crate::trace::TraceSink>,
        header: crate::trace::TraceHeader,
    ) {
        let mut w = self.world.borrow_mut();
        w.trace_accesses = sink.wants_accesses();
        w.trace = Some(sink);
        w.trace_header = Some(header);
    }

    /// Stops the run, as [`SimError::Interrupted`], once `flag` is set (from another
    /// thread or a signal handler); the outcome keeps everything, as after any error.
    pub fn set_stop(&mut self, flag: Arc<AtomicBool>) {
        self.stop = Some(flag);
    }

    /// Runs until every node's firmware has returned, or an error stops the run.
    pub fn run(mut self) -> RunOutcome {
        {
            let mut w = self.world.borrow_mut();
            if let Some(mut header) = w.trace_header.take() {
                header.nodes = w.slots.len();
                header.links = w.links.iter().map(|s| s.ends).collect();
                if let Some(t) = w.trace.as_mut() {
                    t.begin(&header);
                }
            }
        }
        let result = self.run_loop();
        self.shutdown(result)
    }

    fn run_loop(&mut self) -> Result<(), SimError> {
        loop {
            let (next, ev_time) = {
                let w = self.world.borrow();
                (w.next_runnable(), w.events.peek_time())
            };
            // Every step: a resumed node may run a whole quantum, so counting steps
            // would not bound the host time before the flag is seen (one relaxed load).
            if self
                .stop
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
            {
                let time = next.map_or(ev_time, |(_, t)| t.min(ev_time));
                return Err(SimError::Interrupted { time });
            }
            match next {
                Some((_, t)) if ev_time <= t => self.process_event()?,
                None if ev_time != NEVER => self.process_event()?,
                Some((node, _)) => self.resume(node)?,
                None => return self.finished_or_deadlock(),
            }
        }
    }

    fn process_event(&mut self) -> Result<(), SimError> {
        let mut w = self.world.borrow_mut();
        let Some((time, ev)) = w.events.pop() else {
            return Ok(());
        };
        match ev {
            Event::Wake { node, token } => w.wake(node, token, time),
            Event::LinkStep { link } => w.link_step(link, time),
            Event::DeviceRun { device, token } => w.run_device(device, token, time),
            Event::DmaStep { node, token } => {
                if !w.take_dma_step(node, token) {
                    return Ok(());
                }
                drop(w);
                return self.serve_dma(node, time);
            }
        }
        Ok(())
    }

    /// Runs node `node`'s DMA coprocessor up to `until` on its (suspended) coroutine.
    fn serve_dma(&mut self, node: NodeId, until: Cycle) -> Result<(), SimError> {
        let Some(co) = self.coroutines[node].as_mut() else {
            return Ok(());
        };
        if !co.started() || co.done() {
            return Ok(());
        }
        let r = catch_unwind(AssertUnwindSafe(|| co.resume(Resume::Dma { until })));
        match r {
            Ok(CoroutineResult::Yield(Yield::Served)) => Ok(()),
            Ok(CoroutineResult::Yield(Yield::Stop(err))) => Err(*err),
            Ok(CoroutineResult::Yield(other)) => Err(SimError::Config(format!(
                "internal: node {node}'s coroutine answered a DMA step with {other:?}"
            ))),
            Ok(CoroutineResult::Return(core)) => {
                let mut w = self.world.borrow_mut();
                let t = w.slots[node].time;
                w.final_cores_push(node, *core, t);
                self.coroutines[node] = None;
                Ok(())
            }
            Err(payload) => {
                self.coroutines[node] = None;
                let mut w = self.world.borrow_mut();
                w.slots[node].status = Status::Stopped;
                Err(SimError::FirmwarePanic {
                    node,
                    time: until,
                    message: panic_message(&payload),
                })
            }
        }
    }

    fn resume(&mut self, node: NodeId) -> Result<(), SimError> {
        let (now, limit) = {
            let mut w = self.world.borrow_mut();
            let now = w.slots[node].time;
            let limit = w.horizon_for(node).saturating_add(w.cfg.quantum);
            w.slots[node].status = Status::Running;
            // While the CPU runs, it drives its DMA coprocessor itself.
            w.slots[node].dma.on_input = 0;
            w.slots[node].dma.on_output = 0;
            let others = w
                .slots
                .iter()
                .enumerate()
                .filter(|(j, s)| *j != node && matches!(s.status, Status::Runnable))
                .map(|(_, s)| s.time)
                .min()
                .unwrap_or(NEVER);
            w.running_others = Some((node, others));
            w.log(LogEntry::Resume {
                node,
                time: now,
                limit,
            });
            (now, limit)
        };
        let co = self.coroutines[node]
            .as_mut()
            .expect("a runnable node has a coroutine");
        let r = catch_unwind(AssertUnwindSafe(|| co.resume(Resume::Go { now, limit })));
        self.world.borrow_mut().running_others = None;
        match r {
            Ok(CoroutineResult::Yield(Yield::Sync))
            | Ok(CoroutineResult::Yield(Yield::Wait))
            | Ok(CoroutineResult::Yield(Yield::Served)) => Ok(()),
            Ok(CoroutineResult::Yield(Yield::Stop(err))) => Err(*err),
            Ok(CoroutineResult::Return(core)) => {
                let mut w = self.world.borrow_mut();
                let t = w.slots[node].time;
                w.final_cores_push(node, *core, t);
                self.coroutines[node] = None;
                Ok(())
            }
            Err(payload) => {
                self.coroutines[node] = None;
                let mut w = self.world.borrow_mut();
                w.slots[node].status = Status::Stopped;
                let time = w.slots[node].time;
                Err(SimError::FirmwarePanic {
                    node,
                    time,
                    message: panic_message(&payload),
                })
            }
        }
    }

    fn finished_or_deadlock(&self) -> Result<(), SimError> {
        let w = self.world.borrow();
        let mut blocked = Vec::new();
        for (node, s) in w.slots.iter().enumerate() {
            if let Status::Waiting(wait) = &s.status {
                blocked.push(Blocked {
                    node,
                    time: wait.since,
                    reason: wait.reason.reason(),
                });
            }
        }
        if blocked.is_empty() {
            Ok(())
        } else {
            let time = w.slots.iter().map(|s| s.time).max().unwrap_or(0);
            Err(SimError::Deadlock { time, blocked })
        }
    }

    /// Ends every coroutine still alive (resuming it with `Shutdown` makes it hand its
    /// core back and unwind), then collects the reports.
    fn shutdown(mut self, result: Result<(), SimError>) -> RunOutcome {
        for co in self.coroutines.iter_mut() {
            if let Some(c) = co.as_mut() {
                if c.started() && !c.done() {
                    let r = catch_unwind(AssertUnwindSafe(|| c.resume(Resume::Shutdown)));
                    if let Err(p) = r {
                        debug_assert!(
                            p.is::<ShutdownUnwind>(),
                            "a coroutine unwound with a foreign payload"
                        );
                    }
                }
            }
            // A coroutine never started has nothing to give back; dropping it is enough.
            *co = None;
        }
        let mut w = self.world.borrow_mut();
        let n = w.slots.len();
        let mut nodes = Vec::with_capacity(n);
        for id in 0..n {
            let finished = matches!(w.slots[id].status, Status::Finished);
            let (core, time) = match w.finals.get_mut(id).and_then(Option::take) {
                Some((core, t)) => (core, t),
                None => (NodeCore::default(), w.slots[id].time),
            };
            nodes.push(NodeReport {
                time,
                finished,
                core,
            });
        }
        let end_time = w.slots.iter().map(|s| s.time).max().unwrap_or(0);
        let mut devices = Vec::new();
        for d in w.devices.iter_mut() {
            if let Some(mut dev) = d.device.take() {
                dev.finish(end_time.max(d.last));
                devices.push(dev);
            }
        }
        if let Some(t) = w.trace.as_mut() {
            t.finish();
        }
        let log = std::mem::take(&mut w.log);
        let global = w.global.take();
        let links = w
            .links
            .iter_mut()
            .map(|s| {
                let mut events = std::mem::take(&mut s.retained);
                events.extend(s.link.drain_events());
                LinkReport {
                    ends: s.ends,
                    events,
                    late_actions: s.link.late_actions(),
                }
            })
            .collect();
        RunOutcome {
            result,
            nodes,
            log,
            global,
            links,
            devices,
        }
    }
}

fn panic_message(payload: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".to_string()
    }
}
