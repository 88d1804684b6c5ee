//! The DMA coprocessor: six channels that move words between memory and comm-port FIFOs
//! while the CPU computes (thesis §2.1.2; C4x User's Guide, DMA chapter; `c40-facts.md`
//! §3).
//!
//! Each channel has the nine registers of facts §1.2. A *transfer* is one read at the
//! source address and one write at the destination address; then the addresses step by
//! their indices and the transfer counter counts down. When the counter reaches zero the
//! channel raises TCINT (with TCC set, which also flags DMAINTn in IIF) and the TRANSFER
//! MODE decides what follows: go on (00), stop (01, START becomes 10), or reload its
//! registers from the link pointer — *autoinitialise* — and go on (10) or wait for the
//! CPU (11). A channel started with a zero counter in an autoinit mode autoinitialises
//! first (facts §3.3). In split mode the channel is two halves on one comm port: the
//! primary moves memory to the port's output FIFO, the auxiliary the port's input FIFO to
//! memory.
//!
//! # Model (choices where the sources are silent; `docs/dma.md`)
//! * **Timing.** The coprocessor performs one access at a time. A read or a write costs
//!   one cycle plus the wait states of the region it touches, as a CPU access would
//!   (facts §3.3 "suggested model"). Channels take turns (rotating priority), or channel
//!   0 first when PRIORITY MODE (bit 30 of channel 0's control) is 1.
//! * **Synchronisation.** Read sync waits until comm port `n`'s input FIFO holds a word,
//!   write sync until port `n`'s output FIFO has room (DIE field value 1, channel `n`
//!   pairs with port `n`; facts §3.4). Other DIE encodings are not documented and are
//!   refused. An access to an empty input FIFO or a full output FIFO stalls the channel,
//!   not the coprocessor: another channel may run meanwhile.
//! * **CPU/DMA conflicts** are not modelled: the CPU's host-compiled accesses have no
//!   cycle-exact schedule to collide with. Both see the same memory at their own clocks;
//!   the global bus is arbitrated as for any other master. The error is at most one cycle
//!   per access that would have collided on a shared external bus or RAM block (DMA PRI
//!   decides who waits on the real chip).
//! * **TCINT** is cleared by a read of the control register that returns it set
//!   (facts §3.1 "reading the control register can clear it", UNCONFIRMED).
//! * Split-mode autoinitialisation (its register image is UNCONFIRMED, facts §3.2) and
//!   bit-reversed addressing are refused with an error rather than guessed.

use crate::error::Fault;
use crate::time::{Cycle, NEVER};
use c40::periph::commport;
use c40::periph::dma::{ctrl, DmaReg, CHANNELS};
use c40::regs::{Die, DmaSync};

/// What the coprocessor needs from the node: memory and FIFO accesses at a cycle.
pub(crate) trait DmaBus {
    /// Reads `addr` at cycle `t`: the word and the access cost, `None` if the access
    /// stalls (an empty input FIFO).
    fn read(&mut self, addr: u32, t: Cycle) -> Result<Option<(u32, Cycle)>, Fault>;
    /// Writes `addr` at cycle `t`: the access cost, `None` if the access stalls (a full
    /// output FIFO).
    fn write(&mut self, addr: u32, value: u32, t: Cycle) -> Result<Option<Cycle>, Fault>;
    /// Whether port `p`'s input FIFO holds a word at `t`.
    fn input_ready(&mut self, p: u8, t: Cycle) -> bool;
    /// Whether port `p`'s output FIFO has room at `t`.
    fn output_room(&mut self, p: u8, t: Cycle) -> bool;
    /// When port `p`'s input (or output) condition will hold, if known.
    fn ready_at(&mut self, p: u8, input: bool) -> Option<Cycle>;
}

/// Where a channel (or a split half) is in its work.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
enum Phase {
    /// Not running (START 00, or halted).
    #[default]
    Stopped,
    /// About to begin (decides whether to autoinitialise first).
    Start,
    /// Reading word `i` of the 7-word autoinit image.
    Autoinit(u8),
    /// Reading the source.
    Read,
    /// Writing the value read.
    Write(u32),
}

/// One half of a channel: the whole channel in unified mode, or the primary (transmit)
/// or auxiliary (receive) half in split mode.
#[derive(Clone, Copy, Debug, Default)]
struct Half {
    phase: Phase,
    /// Autoinit image being read.
    image: [u32; 7],
    /// Whether to halt after the autoinitialisation in progress (transfer mode 11).
    halt_after_init: bool,
    /// A port the half is stalled on (input?, port), for wake-ups.
    stalled: Option<(bool, u8)>,
    /// Cycle it started running, for the busy trace.
    busy_since: Option<Cycle>,
    /// Where a halted half stopped, so that START = 11 continues from there.
    resume: Option<Phase>,
}

/// One DMA channel.
#[derive(Clone, Copy, Debug, Default)]
struct Channel {
    regs: [u32; 9],
    primary: Half,
    aux: Half,
}

/// Something the coprocessor did that the node must know.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum DmaNote {
    /// Channel `n` raised TCINT (and DMAINTn, if TCC).
    Tcint(u8),
    /// Channel `n` (half `aux`) was busy from `start` to `end`.
    Busy {
        channel: u8,
        start: Cycle,
        end: Cycle,
    },
}

/// The coprocessor.
#[derive(Clone, Debug, Default)]
pub struct Dma {
    ch: [Channel; CHANNELS as usize],
    /// The coprocessor is free from this cycle.
    free_at: Cycle,
    /// Rotating priority: the channel served first next time.
    next: usize,
    pub(crate) notes: Vec<DmaNote>,
    /// Transfers done.
    pub transfers: u64,
    /// The halves that are not stopped: bit `2n` for channel `n`'s primary (or unified)
    /// half, bit `2n + 1` for its auxiliary half. Kept with every phase change, so that
    /// the coprocessor's loop visits only running halves: it runs for every word a
    /// channel moves, and most of the six channels are idle.
    running: u16,
    /// The halves stalled on a FIFO (their `stalled` is set), in the bit layout of
    /// [`running`](Self::running); kept with it, so that the ports stalled halves wait on
    /// are read off the few of them.
    stalled: u16,
}

fn field(w: u32, f: (u32, u32)) -> u32 {
    ctrl::get(w, f)
}

impl Dma {
    /// Whether any channel half is running.
    pub fn active(&self) -> bool {
        self.running != 0
    }

    /// Brings channel `n`'s bits of [`running`](Self::running) and
    /// [`stalled`](Self::stalled) up to date with its halves.
    fn note_phases(&mut self, n: usize) {
        let c = &self.ch[n];
        let bits = (c.primary.phase != Phase::Stopped) as u16
            | ((c.aux.phase != Phase::Stopped) as u16) << 1;
        self.running = (self.running & !(0b11 << (2 * n))) | bits << (2 * n);
        let stalled = c.primary.stalled.is_some() as u16 | (c.aux.stalled.is_some() as u16) << 1;
        self.stalled = (self.stalled & !(0b11 << (2 * n))) | stalled << (2 * n);
    }

    /// The half `aux` of channel `n`.
    fn half(&self, n: usize, aux: bool) -> &Half {
        if aux {
            &self.ch[n].aux
        } else {
            &self.ch[n].primary
        }
    }

    /// The cycle from which the coprocessor is free for its next access.
    pub(crate) fn free_at(&self) -> Cycle {
        self.free_at
    }

    /// The ports the stalled halves wait on, as (input mask, output mask).
    pub(crate) fn stalled_ports(&self) -> (u8, u8) {
        let (mut i, mut o) = (0, 0);
        let mut stalled = self.stalled;
        while stalled != 0 {
            let bit = stalled.trailing_zeros() as usize;
            stalled &= stalled - 1;
            match self.half(bit / 2, bit % 2 == 1).stalled {
                Some((true, p)) => i |= 1 << p,
                Some((false, p)) => o |= 1 << p,
                None => {}
            }
        }
        // The mask must follow every change of a half's `stalled` (`note_phases`): the
        // debug builds, which the test suite runs, check it against all twelve halves.
        debug_assert_eq!((i, o), self.stalled_ports_by_scan(), "stale stalled mask");
        (i, o)
    }

    /// [`stalled_ports`](Self::stalled_ports) from every half, without the mask.
    fn stalled_ports_by_scan(&self) -> (u8, u8) {
        let (mut i, mut o) = (0, 0);
        for c in &self.ch {
            for h in [&c.primary, &c.aux] {
                match h.stalled {
                    Some((true, p)) => i |= 1 << p,
                    Some((false, p)) => o |= 1 << p,
                    None => {}
                }
            }
        }
        (i, o)
    }

    /// Reads a channel register (the CPU's view). Reading control clears TCINT.
    pub(crate) fn read_reg(&mut self, n: u8, reg: DmaReg) -> u32 {
        let c = &mut self.ch[n as usize];
        let v = c.regs[reg as usize];
        if reg == DmaReg::Control {
            let status = status_of(c.primary.phase);
            let aux_status = status_of(c.aux.phase);
            c.regs[0] &= !(ctrl::TCINT | ctrl::AUX_TCINT);
            let v = ctrl::set(v, ctrl::STATUS, status);
            return ctrl::set(v, ctrl::AUX_STATUS, aux_status);
        }
        v
    }

    /// Writes a channel register at cycle `now`. Writing control starts, halts or
    /// resets the channel by its START fields.
    pub(crate) fn write_reg(
        &mut self,
        n: u8,
        reg: DmaReg,
        value: u32,
        now: Cycle,
    ) -> Result<(), Fault> {
        let c = &mut self.ch[n as usize];
        if reg != DmaReg::Control {
            c.regs[reg as usize] = value;
            return Ok(());
        }
        if value & (ctrl::READ_BIT_REV | ctrl::WRITE_BIT_REV) != 0 {
            return Err(Fault::Unsupported {
                what: format!("DMA channel {n}: bit-reversed addressing"),
            });
        }
        // STATUS bits are read-only; keep the TCINT flags the hardware set.
        let keep = c.regs[0] & (ctrl::TCINT | ctrl::AUX_TCINT);
        let written = ctrl::set(ctrl::set(value, ctrl::STATUS, 0), ctrl::AUX_STATUS, 0)
            & !(ctrl::TCINT | ctrl::AUX_TCINT);
        c.regs[0] = written | keep;
        let split = value & ctrl::SPLIT_MODE != 0;
        apply_start(&mut c.primary, field(value, ctrl::START), now);
        if split {
            apply_start(&mut c.aux, field(value, ctrl::AUX_START), now);
        } else {
            c.aux = Half::default();
        }
        self.note_phases(n as usize);
        if self.free_at < now {
            self.free_at = now;
        }
        Ok(())
    }

    /// The earliest cycle at which some half can next act, or NEVER.
    pub(crate) fn next_action<B: DmaBus + ?Sized>(&mut self, bus: &mut B) -> Cycle {
        let mut t = NEVER;
        let mut running = self.running;
        while running != 0 {
            let bit = running.trailing_zeros() as usize;
            running &= running - 1;
            let at = match self.half(bit / 2, bit % 2 == 1).stalled {
                None => self.free_at,
                Some((input, p)) => match bus.ready_at(p, input) {
                    Some(r) => r.max(self.free_at),
                    None => NEVER,
                },
            };
            t = t.min(at);
        }
        t
    }

    /// Runs the coprocessor up to cycle `now`.
    pub(crate) fn advance<B: DmaBus + ?Sized>(
        &mut self,
        now: Cycle,
        die: Die,
        bus: &mut B,
    ) -> Result<(), Fault> {
        const N: usize = CHANNELS as usize;
        let fixed = self.ch[0].regs[0] & ctrl::PRIORITY_MODE != 0;
        loop {
            let t = self.free_at;
            if t > now || self.running == 0 {
                return Ok(());
            }
            // Serve the first half (in priority order) that can act at `t`.
            let mut served = false;
            let first = if fixed { 0 } else { self.next };
            // The running halves in priority order: rotate the mask so that channel
            // `first` comes first, then take its set bits lowest first (a channel's
            // primary half before its auxiliary one, as on the chip's rotation).
            let m = u32::from(self.running);
            let mut order =
                ((m >> (2 * first)) | (m << (2 * N - 2 * first))) & ((1 << (2 * N)) - 1);
            while order != 0 {
                let b = order.trailing_zeros() as usize;
                order &= order - 1;
                let n = if first + b / 2 >= N {
                    first + b / 2 - N
                } else {
                    first + b / 2
                };
                if let Some(cost) = self.step(n, b % 2 == 1, t, die, bus)? {
                    self.free_at = t + cost;
                    self.next = if n + 1 == N { 0 } else { n + 1 };
                    self.transfers += 1;
                    served = true;
                    break;
                }
            }
            if !served {
                // Every running half is stalled: move the coprocessor on to the first
                // cycle one of them can act at (if known and within `now`).
                let mut wake = NEVER;
                let mut running = self.running;
                while running != 0 {
                    let bit = running.trailing_zeros() as usize;
                    running &= running - 1;
                    if let Some((input, p)) = self.half(bit / 2, bit % 2 == 1).stalled {
                        if let Some(r) = bus.ready_at(p, input) {
                            wake = wake.min(r);
                        }
                    }
                }
                if wake == NEVER || wake > now || wake <= t {
                    return Ok(());
                }
                self.free_at = wake;
            }
        }
    }

    /// One access by half `aux` of channel `n` at cycle `t`: its cost, or `None` if it
    /// cannot act (stopped or stalled).
    fn step<B: DmaBus + ?Sized>(
        &mut self,
        n: usize,
        aux: bool,
        t: Cycle,
        die: Die,
        bus: &mut B,
    ) -> Result<Option<Cycle>, Fault> {
        // The registers are read where they are: an access changes them only as it
        // finishes, after its last read of them.
        let control = self.ch[n].regs[0];
        let split = control & ctrl::SPLIT_MODE != 0;
        if aux && !split {
            return Ok(None);
        }
        let port = if split {
            field(control, ctrl::COM_PORT) as u8
        } else {
            n as u8
        };
        if split && port > 5 {
            return Err(Fault::Unsupported {
                what: format!("DMA channel {n}: split mode on comm port {port}"),
            });
        }
        let mut h = if aux {
            self.ch[n].aux
        } else {
            self.ch[n].primary
        };
        // A stalled half retries only once its FIFO is known to be ready: a retry at an
        // older cycle would see the link's present state and act in its past.
        if let (Some((input, p)), false) = (h.stalled, h.phase == Phase::Stopped) {
            match bus.ready_at(p, input) {
                Some(r) if r <= t => {}
                _ => return Ok(None),
            }
        }
        let mode = field(
            control,
            if aux {
                ctrl::AUX_TRANSFER_MODE
            } else {
                ctrl::TRANSFER_MODE
            },
        );
        let count_reg = if aux { DmaReg::AuxCount } else { DmaReg::Count } as usize;
        let link_reg = if aux { DmaReg::AuxLink } else { DmaReg::Link } as usize;
        let sync_of = |f: DmaSync, what: &str| -> Result<bool, Fault> {
            match f {
                DmaSync::None => Ok(false),
                DmaSync::CommPort => Ok(true),
                DmaSync::Unknown(v) => Err(Fault::Unsupported {
                    what: format!("DMA channel {n}: DIE {what}-synchronisation encoding {v}"),
                }),
            }
        };
        let read_sync =
            !split && control & ctrl::READ_SYNC != 0 && sync_of(die.read_sync(n as u8), "read")?;
        let write_sync =
            !split && control & ctrl::WRITE_SYNC != 0 && sync_of(die.write_sync(n as u8), "write")?;
        let result = loop {
            match h.phase {
                Phase::Stopped => break None,
                Phase::Start => {
                    h.busy_since.get_or_insert(t);
                    if self.ch[n].regs[count_reg] == 0 && mode >= 0b10 {
                        if split {
                            return Err(Fault::Unsupported {
                                what: format!("DMA channel {n}: split-mode autoinitialisation"),
                            });
                        }
                        h.phase = Phase::Autoinit(0);
                        h.halt_after_init = mode == 0b11;
                    } else {
                        h.phase = Phase::Read;
                    }
                    continue;
                }
                Phase::Autoinit(i) => {
                    if control & ctrl::AUTOINIT_SYNC != 0 && !bus.input_ready(port, t) {
                        h.stalled = Some((true, port));
                        break None;
                    }
                    let static_link = control & ctrl::AUTOINIT_STATIC != 0;
                    let addr = self.ch[n].regs[link_reg].wrapping_add(if static_link {
                        0
                    } else {
                        i as u32
                    });
                    match bus.read(addr, t)? {
                        None => {
                            h.stalled = stall_port(addr, true);
                            break None;
                        }
                        Some((v, cost)) => {
                            h.stalled = None;
                            h.image[i as usize] = v;
                            if i < 6 {
                                h.phase = Phase::Autoinit(i + 1);
                            } else {
                                // Load control, source, index, count, destination, index, link.
                                let c = &mut self.ch[n];
                                let keep = c.regs[0] & (ctrl::TCINT | ctrl::AUX_TCINT);
                                c.regs[..7].copy_from_slice(&h.image);
                                c.regs[0] = (c.regs[0] & !(ctrl::TCINT | ctrl::AUX_TCINT)) | keep;
                                let start = field(h.image[0], ctrl::START);
                                if h.halt_after_init || start != ctrl::start::RUN {
                                    c.regs[0] = ctrl::set(
                                        c.regs[0],
                                        ctrl::START,
                                        ctrl::start::HALT_TRANSFER,
                                    );
                                    h.phase = Phase::Stopped;
                                    self.finish_busy(n, &mut h, t + cost);
                                } else {
                                    h.phase = Phase::Start;
                                }
                            }
                            break Some(cost);
                        }
                    }
                }
                Phase::Read => {
                    if read_sync && !bus.input_ready(port, t) {
                        h.stalled = Some((true, port));
                        break None;
                    }
                    let src = if aux {
                        commport::input_fifo(port)
                    } else {
                        self.ch[n].regs[DmaReg::Source as usize]
                    };
                    match bus.read(src, t)? {
                        None => {
                            h.stalled = stall_port(src, true);
                            break None;
                        }
                        Some((v, cost)) => {
                            h.stalled = None;
                            h.phase = Phase::Write(v);
                            break Some(cost);
                        }
                    }
                }
                Phase::Write(v) => {
                    if write_sync && !bus.output_room(port, t) {
                        h.stalled = Some((false, port));
                        break None;
                    }
                    let dst = if split && !aux {
                        commport::output_fifo(port)
                    } else {
                        self.ch[n].regs[DmaReg::Destination as usize]
                    };
                    match bus.write(dst, v, t)? {
                        None => {
                            h.stalled = stall_port(dst, false);
                            break None;
                        }
                        Some(cost) => {
                            h.stalled = None;
                            let c = &mut self.ch[n];
                            // Step the addresses the half uses by their indices (signed).
                            if !(split && aux) {
                                let i = c.regs[DmaReg::SourceIndex as usize];
                                c.regs[DmaReg::Source as usize] =
                                    c.regs[DmaReg::Source as usize].wrapping_add(i);
                            }
                            if !split || aux {
                                let i = c.regs[DmaReg::DestinationIndex as usize];
                                c.regs[DmaReg::Destination as usize] =
                                    c.regs[DmaReg::Destination as usize].wrapping_add(i);
                            }
                            let count = c.regs[count_reg].wrapping_sub(1);
                            c.regs[count_reg] = count;
                            h.phase = Phase::Read;
                            if count == 0 {
                                let tcc = if aux { ctrl::AUX_TCC } else { ctrl::TCC };
                                if c.regs[0] & tcc != 0 {
                                    c.regs[0] |= if aux { ctrl::AUX_TCINT } else { ctrl::TCINT };
                                    self.notes.push(DmaNote::Tcint(n as u8));
                                }
                                let c = &mut self.ch[n];
                                match mode {
                                    0b00 => {}
                                    0b01 => {
                                        let f = if aux { ctrl::AUX_START } else { ctrl::START };
                                        c.regs[0] =
                                            ctrl::set(c.regs[0], f, ctrl::start::HALT_TRANSFER);
                                        h.phase = Phase::Stopped;
                                        self.finish_busy(n, &mut h, t + cost);
                                    }
                                    _ => {
                                        if split {
                                            return Err(Fault::Unsupported {
                                                what: format!("DMA channel {n}: split-mode autoinitialisation"),
                                            });
                                        }
                                        h.phase = Phase::Autoinit(0);
                                        h.halt_after_init = mode == 0b11;
                                    }
                                }
                            }
                            break Some(cost);
                        }
                    }
                }
            }
        };
        if aux {
            self.ch[n].aux = h;
        } else {
            self.ch[n].primary = h;
        }
        self.note_phases(n);
        Ok(result)
    }

    fn finish_busy(&mut self, n: usize, h: &mut Half, end: Cycle) {
        if let Some(start) = h.busy_since.take() {
            self.notes.push(DmaNote::Busy {
                channel: n as u8,
                start,
                end,
            });
        }
    }
}

/// The port a stalled FIFO access waits on.
fn stall_port(addr: u32, input: bool) -> Option<(bool, u8)> {
    commport::decode(addr).map(|(p, _)| (input, p))
}

fn status_of(p: Phase) -> u32 {
    match p {
        Phase::Stopped => ctrl::start::HALT_TRANSFER,
        _ => ctrl::start::RUN,
    }
}

fn apply_start(h: &mut Half, start: u32, now: Cycle) {
    match start {
        ctrl::start::RUN => {
            if h.phase == Phase::Stopped {
                h.phase = h.resume.take().unwrap_or(Phase::Start);
                h.busy_since = Some(now);
            }
        }
        ctrl::start::RESET => *h = Half::default(),
        // Halt requests (01 at the next read/write boundary, 10 at a transfer boundary):
        // every access here is atomic, so both halt at once and keep their place.
        _ => {
            if h.phase != Phase::Stopped {
                h.resume = Some(h.phase);
                h.phase = Phase::Stopped;
            }
        }
    }
}
