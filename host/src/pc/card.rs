//! The PC's printer-port interface card (thesis §2.2.3): a C40 comm-port end on one
//! side, a bidirectional PC printer port on the other.
//!
//! ```text
//!   PC program ──bytes──▶ ┌──────── card ────────┐ ──words──▶ root's comm port
//!   (PcSide)   ◀──bytes── │ byte latch · FIFOs   │ ◀──words──
//!                         └──────────────────────┘
//! ```
//!
//! # Timing model (`docs/host.md`, "The interface card")
//! * The printer port moves one byte at a time, at `bytes_per_second` (166 000 by
//!   default, the thesis's figure). Byte times are never accumulated from a rounded
//!   period: within a *run* of back-to-back bytes that started at cycle `s`, byte `k`
//!   (from 0) occupies `[s + ⌈k·P⌉, s + ⌈(k+1)·P⌉)` with `P = 25 000 000 / rate` cycles
//!   exactly ([`rational_tick`]). So `N` back-to-back bytes take `⌈N·P⌉` cycles: `N/rate`
//!   seconds to within one cycle, however long the run. A run ends when the port finds
//!   nothing to move at a byte boundary; the next byte starts a new run when it is ready.
//! * Half-duplex: a word is moved as four bytes, least significant first, without
//!   interleaving. At each word boundary the card picks the next word: PC → board when
//!   the PC has a word and the card's byte latch is free, board → PC when the card's
//!   input FIFO holds a word. When both can go, they **alternate per word** (the
//!   direction that did not move the last word goes), so neither direction starves the
//!   other and the root is never blocked behind a long upload. Turning the port round
//!   costs nothing extra (no source gives a figure).
//! * PC → board: the four bytes cross into the card's latch; when the fourth is done the
//!   word is pushed into the card's output FIFO (towards the root). If the FIFO is full
//!   the word stays in the latch and the PC cannot send another byte (the printer port's
//!   BUSY line stays high) until there is room; board → PC words still flow meanwhile.
//! * Board → PC: when the port is free the card takes a word from its input FIFO (the
//!   FIFO slot frees at once, as the word moves into the card's shift register) and sends
//!   its four bytes; the PC program has the word when the fourth byte is done.
//!
//! Every byte is recorded as a [`TraceEvent::PrinterByte`] (emitted when its word
//! completes, with the byte's own start and end cycles).

use c40_sim::device::{Device, DevicePort, Next};
use c40_sim::time::{rational_tick, Cycle, CYCLES_PER_SECOND, NEVER};
use c40_sim::trace::TraceEvent;

/// The thesis's printer-port rate: 166 KB/s.
pub const PRINTER_PORT_BYTES_PER_SECOND: u64 = 166_000;

/// The PC side of the card: the program that sends and receives words.
pub trait PcSide: 'static {
    /// The next word the PC sends, asked at a word boundary when the card can take one
    /// (`None`: nothing to send now). A word handed over is the card's: it will be sent.
    fn next_word(&mut self, now: Cycle) -> Option<u32>;
    /// A word from the board, whose fourth byte was done at `now`.
    fn receive(&mut self, word: u32, now: Cycle);
}

/// Which way a word moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Direction {
    /// PC → board.
    ToBoard,
    /// Board → PC.
    ToPc,
}

/// What the card did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CardStats {
    /// Bytes PC → board.
    pub bytes_to_board: u64,
    /// Bytes board → PC.
    pub bytes_to_pc: u64,
    /// Cycles the printer port was moving a byte.
    pub busy_cycles: Cycle,
    /// Cycles a received PC word waited in the latch for room in the output FIFO (BUSY).
    pub stall_cycles: Cycle,
    /// Start of the first byte, if any.
    pub first_byte: Option<Cycle>,
    /// End of the last byte (0 if none).
    pub last_byte: Cycle,
    /// Runs of back-to-back bytes.
    pub runs: u64,
}

impl CardStats {
    /// Bytes both ways.
    pub fn bytes(&self) -> u64 {
        self.bytes_to_board + self.bytes_to_pc
    }
}

/// A word on the printer port.
#[derive(Clone, Copy, Debug)]
struct Flight {
    dir: Direction,
    word: u32,
    /// Start of the run it belongs to.
    run_start: Cycle,
    /// Index of its first byte in the run.
    first: u64,
    /// When its fourth byte is done.
    end: Cycle,
}

/// The interface card, with the PC program `P` behind it.
pub struct Card<P> {
    pc: P,
    rate: u64,
    /// The current (or last) run of back-to-back bytes: its start, bytes so far, and
    /// the end of its last byte.
    run_start: Cycle,
    run_bytes: u64,
    run_end: Option<Cycle>,
    flight: Option<Flight>,
    /// A word taken from the PC, not yet started.
    pending: Option<u32>,
    /// A PC word whose bytes have crossed, waiting for room in the output FIFO, and
    /// since when.
    latch: Option<(u32, Cycle)>,
    last: Option<Direction>,
    stats: CardStats,
}

impl<P: PcSide> Card<P> {
    /// A card at `bytes_per_second` in front of `pc`.
    ///
    /// # Errors
    /// A rate of 0, or one faster than a byte per H1 cycle (25 MB/s).
    pub fn new(pc: P, bytes_per_second: u64) -> Result<Card<P>, String> {
        if bytes_per_second == 0 || bytes_per_second > CYCLES_PER_SECOND {
            return Err(format!(
                "a printer-port rate of {bytes_per_second} bytes/s is not possible (1 to {CYCLES_PER_SECOND}: at most a byte per 40-ns cycle)"
            ));
        }
        Ok(Card {
            pc,
            rate: bytes_per_second,
            run_start: 0,
            run_bytes: 0,
            run_end: None,
            flight: None,
            pending: None,
            latch: None,
            last: None,
            stats: CardStats::default(),
        })
    }

    /// The rate in bytes per second.
    pub fn rate(&self) -> u64 {
        self.rate
    }

    /// Cycles that `bytes` back-to-back bytes take: `⌈bytes · 25e6 / rate⌉`.
    pub fn cycles_for(&self, bytes: u64) -> Cycle {
        rational_tick(bytes, CYCLES_PER_SECOND, self.rate)
    }

    /// The PC program.
    pub fn pc(&self) -> &P {
        &self.pc
    }

    /// The PC program, mutably.
    pub fn pc_mut(&mut self) -> &mut P {
        &mut self.pc
    }

    /// The PC program, taking the card apart.
    pub fn into_pc(self) -> P {
        self.pc
    }

    /// What the card did so far.
    pub fn stats(&self) -> CardStats {
        self.stats
    }

    fn tick(&self, k: u64) -> Cycle {
        rational_tick(k, CYCLES_PER_SECOND, self.rate)
    }

    /// Pushes the latched PC word into the output FIFO if there is room.
    fn push_latch(&mut self, port: &mut DevicePort<'_>) {
        if let Some((w, since)) = self.latch {
            if port.write(w) {
                self.stats.stall_cycles += port.now() - since;
                self.latch = None;
            }
        }
    }

    /// The word in flight is done: record its bytes and hand it on.
    fn complete(&mut self, f: Flight, port: &mut DevicePort<'_>) {
        let to_board = f.dir == Direction::ToBoard;
        // Byte i ends where byte i + 1 starts: five boundaries for four bytes.
        let mut start = f.run_start + self.tick(f.first);
        for i in 0..4u64 {
            let end = f.run_start + self.tick(f.first + i + 1);
            let byte = (f.word >> (8 * i)) as u8;
            port.trace(TraceEvent::PrinterByte {
                to_board,
                byte,
                start,
                end,
            });
            self.stats.busy_cycles += end - start;
            if self.stats.first_byte.is_none() {
                self.stats.first_byte = Some(start);
            }
            start = end;
        }
        self.stats.last_byte = f.end;
        if to_board {
            self.stats.bytes_to_board += 4;
        } else {
            self.stats.bytes_to_pc += 4;
        }
        self.run_end = Some(f.end);
        self.last = Some(f.dir);
        match f.dir {
            Direction::ToBoard => self.latch = Some((f.word, f.end)),
            Direction::ToPc => self.pc.receive(f.word, f.end),
        }
    }
}

impl<P: PcSide> Device for Card<P> {
    fn run(&mut self, port: &mut DevicePort<'_>) -> Next {
        let now = port.now();
        if let Some(f) = self.flight {
            if now < f.end {
                // Woken early (room in the output FIFO): only the latch can move.
                self.push_latch(port);
                return Next {
                    at: f.end,
                    on_input: false,
                    on_output: self.latch.is_some(),
                };
            }
            self.flight = None;
            self.complete(f, port);
        }
        self.push_latch(port);
        if self.pending.is_none() && self.latch.is_none() {
            self.pending = self.pc.next_word(now);
        }
        let down = self.latch.is_none() && self.pending.is_some();
        let up = port.input_words() > 0;
        let dir = match (down, up) {
            (true, true) if self.last == Some(Direction::ToBoard) => Direction::ToPc,
            (true, _) => Direction::ToBoard,
            (false, true) => Direction::ToPc,
            (false, false) => {
                return Next {
                    at: NEVER,
                    on_input: true,
                    on_output: self.latch.is_some(),
                };
            }
        };
        let word = match dir {
            Direction::ToBoard => self.pending.take(),
            Direction::ToPc => port.read(),
        };
        let Some(word) = word else {
            return Next {
                at: NEVER,
                on_input: true,
                on_output: self.latch.is_some(),
            };
        };
        if self.run_end != Some(now) {
            self.run_start = now;
            self.run_bytes = 0;
            self.stats.runs += 1;
        }
        let first = self.run_bytes;
        self.run_bytes += 4;
        let end = self.run_start + self.tick(first + 4);
        self.flight = Some(Flight {
            dir,
            word,
            run_start: self.run_start,
            first,
            end,
        });
        Next {
            at: end,
            on_input: false,
            on_output: self.latch.is_some(),
        }
    }

    fn as_any(&mut self) -> &mut dyn std::any::Any {
        self
    }
}
