//! The trace file: a versioned binary format, a sink that streams a run's events to it off
//! the simulation thread, and a reader that checks every byte it hands out.
//!
//! `docs/trace-format.md` documents the layout byte by byte; in short:
//!
//! ```text
//!  0  magic  89 'P' 'P' 'D' 'S' 'T' 'R' 0A
//!  8  u32    format version (1)
//! 12  u32    header length H
//! 16  H      header: seed, node count, link count, config key/values, each link's ends
//! 16+H u32   CRC-32 of bytes 0 .. 16+H
//!      …     zero padding to a multiple of 8
//!      40·n  event records ([`Record`]), each with its own CRC-32
//!      40    the end record: kind 0xFF and the number of event records
//! ```
//!
//! All integers are little-endian. Records are fixed-size `bytemuck` Pod structs, so
//! writing one is a copy and reading one a copy plus checks.
//!
//! # Recording a run
//! ```no_run
//! use c40_sim::trace::file::FileSink;
//! use c40_sim::trace::TraceHeader;
//! use std::{cell::RefCell, rc::Rc};
//! # let mut net = c40_sim::Network::new(c40_sim::SimConfig::default());
//! let sink = Rc::new(RefCell::new(FileSink::create("run.ppdstrace")?));
//! net.set_trace(Box::new(sink.clone()), TraceHeader { seed: 0, ..Default::default() });
//! let outcome = net.run();
//! let stats = sink.borrow_mut().close()?; // the writer thread's result
//! # Ok::<(), c40_sim::trace::file::TraceError>(())
//! ```

use super::{TraceEvent, TraceHeader, TraceSink, WaitKind};
use crate::commport::{Action, End, HandoverEvent, WordEvent};
use crate::interconnect::Attach;
use bytemuck::{Pod, Zeroable};
use crossbeam_channel::{bounded, Receiver, Sender};
use std::fmt;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;
use std::thread::JoinHandle;

/// The first eight bytes of every trace file. The high-bit first byte and the final line
/// feed catch files mangled by 7-bit or text-mode transfers.
pub const MAGIC: [u8; 8] = [0x89, b'P', b'P', b'D', b'S', b'T', b'R', b'\n'];

/// The format version this code writes, and the newest it reads.
pub const VERSION: u32 = 1;

/// The oldest format version this code reads.
pub const OLDEST_VERSION: u32 = 1;

/// Bytes of one record.
pub const RECORD_BYTES: usize = std::mem::size_of::<Record>();

/// Bytes before the header body: magic, version, header length.
pub const PREFIX_BYTES: usize = 16;

/// The largest header body a reader accepts (a guard against foreign files that happen
/// to start with the magic).
pub const MAX_HEADER_BYTES: u32 = 64 << 20;

/// The most nodes a header may declare: the emulator's own limit on a network's size,
/// [`crate::topology::MAX_NODES`] (ppds itself runs at most
/// `ppds_protocol::MAX_NODES` = 128). A larger count is refused before anything is
/// allocated for it: every consumer keeps a table per node.
pub const MAX_NODES: usize = crate::topology::MAX_NODES;

/// The most links a header may declare: one per comm port of the largest network
/// ([`MAX_NODES`] × 6; every link of a network has a node's port at one end at least,
/// and a port belongs to one link). Consumers keep a table per link.
pub const MAX_LINKS: usize = MAX_NODES * crate::topology::PORTS;

/// The most config entries a header may declare (a run writes about ten).
pub const MAX_CONFIG_ENTRIES: usize = 1 << 16;

/// Record kinds (byte 0 of a record).
pub mod kind {
    /// [`TraceEvent::LinkAction`](crate::trace::TraceEvent::LinkAction).
    pub const LINK_ACTION: u8 = 1;
    /// [`TraceEvent::Word`](crate::trace::TraceEvent::Word).
    pub const WORD: u8 = 2;
    /// [`TraceEvent::Handover`](crate::trace::TraceEvent::Handover).
    pub const HANDOVER: u8 = 3;
    /// [`TraceEvent::Wait`](crate::trace::TraceEvent::Wait).
    pub const WAIT: u8 = 4;
    /// [`TraceEvent::Interrupt`](crate::trace::TraceEvent::Interrupt).
    pub const INTERRUPT: u8 = 5;
    /// [`TraceEvent::DmaBusy`](crate::trace::TraceEvent::DmaBusy).
    pub const DMA_BUSY: u8 = 6;
    /// [`TraceEvent::Annotation`](crate::trace::TraceEvent::Annotation).
    pub const ANNOTATION: u8 = 7;
    /// [`TraceEvent::PrinterByte`](crate::trace::TraceEvent::PrinterByte).
    pub const PRINTER_BYTE: u8 = 8;
    /// [`TraceEvent::Finished`](crate::trace::TraceEvent::Finished).
    pub const FINISHED: u8 = 9;
    /// The end record: the file is complete.
    pub const END: u8 = 0xFF;
}

/// One fixed-size record, as it lies in the file (every field little-endian).
///
/// | bytes | field | meaning |
/// |---|---|---|
/// | 0 | `kind` | a [`kind`] constant |
/// | 1 | `flags` | an end, a wait kind, a direction |
/// | 2–3 | `aux` | an action kind, a port, a DMA channel |
/// | 4–7 | `a` | a link or a node |
/// | 8–11 | `b` | a word, a vector, a tag, a byte |
/// | 12–15 | `crc` | CRC-32 of bytes 0–11 then 16–39 |
/// | 16–23, 24–31, 32–39 | `t0`, `t1`, `t2` | cycles (an annotation's value in `t1`) |
///
/// `docs/trace-format.md` lists the fields of each kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct Record {
    /// What the record is.
    pub kind: u8,
    /// Kind-specific small field.
    pub flags: u8,
    /// Kind-specific 16-bit field.
    pub aux: u16,
    /// A link or node index.
    pub a: u32,
    /// A 32-bit value.
    pub b: u32,
    /// The record's checksum.
    pub crc: u32,
    /// First time.
    pub t0: u64,
    /// Second time.
    pub t1: u64,
    /// Third time.
    pub t2: u64,
}

const _: () = assert!(RECORD_BYTES == 40);

// ---- CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320) ----------------------------

/// Tables for CRC-32 eight bytes at a time ("slicing by 8"): `CRC_TABLES[0]` is the
/// byte-at-a-time table, `CRC_TABLES[k][i]` the CRC of byte `i` followed by `k` zero bytes.
static CRC_TABLES: [[u32; 256]; 8] = {
    let mut t = [[0u32; 256]; 8];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    let mut k = 1;
    while k < 8 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            i += 1;
        }
        k += 1;
    }
    t
};

fn crc_update(mut crc: u32, bytes: &[u8]) -> u32 {
    let t = &CRC_TABLES;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let lo = crc ^ u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        let hi = u32::from_le_bytes([c[4], c[5], c[6], c[7]]);
        crc = t[7][(lo & 0xFF) as usize]
            ^ t[6][((lo >> 8) & 0xFF) as usize]
            ^ t[5][((lo >> 16) & 0xFF) as usize]
            ^ t[4][(lo >> 24) as usize]
            ^ t[3][(hi & 0xFF) as usize]
            ^ t[2][((hi >> 8) & 0xFF) as usize]
            ^ t[1][((hi >> 16) & 0xFF) as usize]
            ^ t[0][(hi >> 24) as usize];
    }
    for &b in chunks.remainder() {
        crc = t[0][((crc ^ b as u32) & 0xFF) as usize] ^ (crc >> 8);
    }
    crc
}

/// CRC-32 (the one of zip and PNG) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    !crc_update(!0, bytes)
}

// ---- records ---------------------------------------------------------------------------

fn idx(v: usize) -> u32 {
    // Indices beyond u32 cannot occur in a run; if one did, the reader would reject it.
    u32::try_from(v).unwrap_or(u32::MAX)
}

fn end_bit(e: End) -> u8 {
    e.index() as u8
}

impl Record {
    /// The record of an event, checksum included.
    pub fn from_event(e: &TraceEvent) -> Record {
        let mut r = Record::from_fields(e);
        r.crc = r.checksum();
        r
    }

    fn from_fields(e: &TraceEvent) -> Record {
        let mut r = Record::default();
        match *e {
            TraceEvent::LinkAction {
                link,
                end,
                cycle,
                action,
            } => {
                r.kind = kind::LINK_ACTION;
                r.flags = end_bit(end);
                r.a = idx(link);
                r.t0 = cycle;
                match action {
                    Action::Write(v) => {
                        r.aux = 0;
                        r.b = v;
                    }
                    Action::Read => r.aux = 1,
                    Action::Halt { input, output } => {
                        r.aux = 2;
                        r.b = input as u32 | (output as u32) << 1;
                    }
                }
            }
            TraceEvent::Word { link, word } => {
                r.kind = kind::WORD;
                r.flags = end_bit(word.from);
                r.a = idx(link);
                r.b = word.value;
                r.t0 = word.start;
                r.t1 = word.proceed;
                r.t2 = word.complete;
            }
            TraceEvent::Handover { link, handover } => {
                r.kind = kind::HANDOVER;
                r.flags = end_bit(handover.to);
                r.a = idx(link);
                r.t0 = handover.requested;
                r.t1 = handover.granted;
                r.t2 = handover.complete;
            }
            TraceEvent::Wait {
                node,
                kind: k,
                since,
                until,
            } => {
                r.kind = kind::WAIT;
                r.a = idx(node);
                let (f, port) = match k {
                    WaitKind::Idle => (0, 0),
                    WaitKind::Input(p) => (1, p),
                    WaitKind::Output(p) => (2, p),
                    WaitKind::Sync => (3, 0),
                };
                r.flags = f;
                r.aux = port as u16;
                r.t0 = since;
                r.t1 = until;
            }
            TraceEvent::Interrupt {
                node,
                vector,
                start,
                end,
            } => {
                r.kind = kind::INTERRUPT;
                r.a = idx(node);
                r.b = vector;
                r.t0 = start;
                r.t1 = end;
            }
            TraceEvent::DmaBusy {
                node,
                channel,
                start,
                end,
            } => {
                r.kind = kind::DMA_BUSY;
                r.a = idx(node);
                r.aux = channel as u16;
                r.t0 = start;
                r.t1 = end;
            }
            TraceEvent::Annotation {
                node,
                cycle,
                tag,
                value,
            } => {
                r.kind = kind::ANNOTATION;
                r.a = idx(node);
                r.b = tag;
                r.t0 = cycle;
                r.t1 = value as u64;
            }
            TraceEvent::PrinterByte {
                to_board,
                byte,
                start,
                end,
            } => {
                r.kind = kind::PRINTER_BYTE;
                r.flags = to_board as u8;
                r.b = byte as u32;
                r.t0 = start;
                r.t1 = end;
            }
            TraceEvent::Finished { node, cycle } => {
                r.kind = kind::FINISHED;
                r.a = idx(node);
                r.t0 = cycle;
            }
        }
        r
    }

    /// The end record after `events` event records.
    pub fn end(events: u64) -> Record {
        let mut r = Record {
            kind: kind::END,
            t0: events,
            ..Record::default()
        };
        r.crc = r.checksum();
        r
    }

    /// The record's bytes as they lie in the file.
    pub fn to_bytes(&self) -> [u8; RECORD_BYTES] {
        let le = Record {
            kind: self.kind,
            flags: self.flags,
            aux: self.aux.to_le(),
            a: self.a.to_le(),
            b: self.b.to_le(),
            crc: self.crc.to_le(),
            t0: self.t0.to_le(),
            t1: self.t1.to_le(),
            t2: self.t2.to_le(),
        };
        let mut out = [0u8; RECORD_BYTES];
        out.copy_from_slice(bytemuck::bytes_of(&le));
        out
    }

    /// A record from its bytes in the file (no checks).
    pub fn from_bytes(bytes: &[u8; RECORD_BYTES]) -> Record {
        let r: Record = bytemuck::pod_read_unaligned(bytes);
        Record {
            kind: r.kind,
            flags: r.flags,
            aux: u16::from_le(r.aux),
            a: u32::from_le(r.a),
            b: u32::from_le(r.b),
            crc: u32::from_le(r.crc),
            t0: u64::from_le(r.t0),
            t1: u64::from_le(r.t1),
            t2: u64::from_le(r.t2),
        }
    }

    /// The checksum the record should carry: CRC-32 of its bytes 0–11 and 16–39.
    pub fn checksum(&self) -> u32 {
        bytes_checksum(&self.to_bytes())
    }

    /// The file bytes of an event's record, checksum included (one copy, no checks).
    pub fn encode(e: &TraceEvent) -> [u8; RECORD_BYTES] {
        let mut r = Record::from_fields(e);
        r.crc = 0;
        let mut b = r.to_bytes();
        let crc = bytes_checksum(&b);
        b[12..16].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// The event of a record, checked against the header: every field in range, every
    /// unused field zero, times in order. The error says what is wrong.
    pub fn to_event(&self, header: &TraceHeader) -> Result<TraceEvent, String> {
        if self.crc != self.checksum() {
            return Err(format!(
                "checksum mismatch (stored {:08x}, computed {:08x})",
                self.crc,
                self.checksum()
            ));
        }
        let r = self;
        let link = |a: u32| -> Result<usize, String> {
            let l = a as usize;
            if l < header.links.len() {
                Ok(l)
            } else {
                Err(format!(
                    "link {a} out of range (the header has {} links)",
                    header.links.len()
                ))
            }
        };
        let node = |a: u32| -> Result<usize, String> {
            let n = a as usize;
            if n < header.nodes {
                Ok(n)
            } else {
                Err(format!(
                    "node {a} out of range (the header has {} nodes)",
                    header.nodes
                ))
            }
        };
        let end = |f: u8| -> Result<End, String> {
            match f {
                0 => Ok(End::A),
                1 => Ok(End::B),
                _ => Err(format!("end flag {f} is neither 0 (A) nor 1 (B)")),
            }
        };
        let zero = |what: &str, v: u64| -> Result<(), String> {
            if v == 0 {
                Ok(())
            } else {
                Err(format!("unused field {what} is {v:#x}, not 0"))
            }
        };
        let ordered = |names: &str, ts: &[u64]| -> Result<(), String> {
            if ts.windows(2).all(|w| w[0] <= w[1]) {
                Ok(())
            } else {
                Err(format!("times out of order ({names}: {ts:?})"))
            }
        };
        let e = match r.kind {
            kind::LINK_ACTION => {
                let action = match r.aux {
                    0 => Action::Write(r.b),
                    1 => {
                        zero("b", r.b as u64)?;
                        Action::Read
                    }
                    2 => {
                        if r.b > 3 {
                            return Err(format!("halt bits {:#x} beyond ICH|OCH", r.b));
                        }
                        Action::Halt {
                            input: r.b & 1 != 0,
                            output: r.b & 2 != 0,
                        }
                    }
                    k => return Err(format!("link action kind {k} unknown")),
                };
                zero("t1", r.t1)?;
                zero("t2", r.t2)?;
                TraceEvent::LinkAction {
                    link: link(r.a)?,
                    end: end(r.flags)?,
                    cycle: r.t0,
                    action,
                }
            }
            kind::WORD => {
                zero("aux", r.aux as u64)?;
                ordered("start ≤ proceed ≤ complete", &[r.t0, r.t1, r.t2])?;
                TraceEvent::Word {
                    link: link(r.a)?,
                    word: WordEvent {
                        from: end(r.flags)?,
                        value: r.b,
                        start: r.t0,
                        proceed: r.t1,
                        complete: r.t2,
                    },
                }
            }
            kind::HANDOVER => {
                zero("aux", r.aux as u64)?;
                zero("b", r.b as u64)?;
                ordered("requested ≤ granted ≤ complete", &[r.t0, r.t1, r.t2])?;
                TraceEvent::Handover {
                    link: link(r.a)?,
                    handover: HandoverEvent {
                        to: end(r.flags)?,
                        requested: r.t0,
                        granted: r.t1,
                        complete: r.t2,
                    },
                }
            }
            kind::WAIT => {
                zero("b", r.b as u64)?;
                zero("t2", r.t2)?;
                ordered("since ≤ until", &[r.t0, r.t1])?;
                let port = || -> Result<u8, String> {
                    if r.aux <= 5 {
                        Ok(r.aux as u8)
                    } else {
                        Err(format!("port {} beyond 5", r.aux))
                    }
                };
                let kind = match r.flags {
                    0 => {
                        zero("aux", r.aux as u64)?;
                        WaitKind::Idle
                    }
                    1 => WaitKind::Input(port()?),
                    2 => WaitKind::Output(port()?),
                    3 => {
                        zero("aux", r.aux as u64)?;
                        WaitKind::Sync
                    }
                    f => return Err(format!("wait kind {f} unknown")),
                };
                TraceEvent::Wait {
                    node: node(r.a)?,
                    kind,
                    since: r.t0,
                    until: r.t1,
                }
            }
            kind::INTERRUPT => {
                zero("flags", r.flags as u64)?;
                zero("aux", r.aux as u64)?;
                zero("t2", r.t2)?;
                ordered("start ≤ end", &[r.t0, r.t1])?;
                TraceEvent::Interrupt {
                    node: node(r.a)?,
                    vector: r.b,
                    start: r.t0,
                    end: r.t1,
                }
            }
            kind::DMA_BUSY => {
                zero("flags", r.flags as u64)?;
                zero("b", r.b as u64)?;
                zero("t2", r.t2)?;
                if r.aux > 5 {
                    return Err(format!("DMA channel {} beyond 5", r.aux));
                }
                ordered("start ≤ end", &[r.t0, r.t1])?;
                TraceEvent::DmaBusy {
                    node: node(r.a)?,
                    channel: r.aux as u8,
                    start: r.t0,
                    end: r.t1,
                }
            }
            kind::ANNOTATION => {
                zero("flags", r.flags as u64)?;
                zero("aux", r.aux as u64)?;
                zero("t2", r.t2)?;
                let value = u32::try_from(r.t1)
                    .map_err(|_| format!("annotation value {:#x} beyond 32 bits", r.t1))?;
                TraceEvent::Annotation {
                    node: node(r.a)?,
                    cycle: r.t0,
                    tag: r.b,
                    value,
                }
            }
            kind::PRINTER_BYTE => {
                if r.flags > 1 {
                    return Err(format!("direction flag {} is neither 0 nor 1", r.flags));
                }
                zero("aux", r.aux as u64)?;
                zero("a", r.a as u64)?;
                zero("t2", r.t2)?;
                if r.b > 0xFF {
                    return Err(format!("printer byte {:#x} beyond 8 bits", r.b));
                }
                ordered("start ≤ end", &[r.t0, r.t1])?;
                TraceEvent::PrinterByte {
                    to_board: r.flags == 1,
                    byte: r.b as u8,
                    start: r.t0,
                    end: r.t1,
                }
            }
            kind::FINISHED => {
                zero("flags", r.flags as u64)?;
                zero("aux", r.aux as u64)?;
                zero("b", r.b as u64)?;
                zero("t1", r.t1)?;
                zero("t2", r.t2)?;
                TraceEvent::Finished {
                    node: node(r.a)?,
                    cycle: r.t0,
                }
            }
            k => return Err(format!("record kind {k:#04x} unknown")),
        };
        Ok(e)
    }
}

/// CRC-32 of record bytes 0–11 and 16–39 (the checksum field itself left out).
fn bytes_checksum(b: &[u8; RECORD_BYTES]) -> u32 {
    !crc_update(crc_update(!0, &b[..12]), &b[16..])
}

fn kind_name(k: u8) -> &'static str {
    match k {
        kind::LINK_ACTION => "link action",
        kind::WORD => "word",
        kind::HANDOVER => "handover",
        kind::WAIT => "wait",
        kind::INTERRUPT => "interrupt",
        kind::DMA_BUSY => "DMA busy",
        kind::ANNOTATION => "annotation",
        kind::PRINTER_BYTE => "printer byte",
        kind::FINISHED => "finished",
        kind::END => "end",
        _ => "unknown",
    }
}

// ---- the header ------------------------------------------------------------------------

fn attach_bytes(a: &Attach, out: &mut Vec<u8>) {
    let (k, port, id) = match *a {
        Attach::Node { node, port } => (0u8, port, idx(node)),
        Attach::Device(d) => (1, 0, idx(d)),
        Attach::Absent => (2, 0, 0),
    };
    out.extend_from_slice(&[k, port, 0, 0]);
    out.extend_from_slice(&id.to_le_bytes());
}

fn put_str(s: &str, out: &mut Vec<u8>) {
    out.extend_from_slice(&idx(s.len()).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// The bytes before the first record: prefix, header, checksum, padding.
pub fn encode_header(h: &TraceHeader) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend_from_slice(&h.seed.to_le_bytes());
    body.extend_from_slice(&idx(h.nodes).to_le_bytes());
    body.extend_from_slice(&idx(h.links.len()).to_le_bytes());
    body.extend_from_slice(&idx(h.config.len()).to_le_bytes());
    for (k, v) in &h.config {
        put_str(k, &mut body);
        put_str(v, &mut body);
    }
    for ends in &h.links {
        for a in ends {
            attach_bytes(a, &mut body);
        }
    }
    let mut out = Vec::with_capacity(PREFIX_BYTES + body.len() + 12);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&idx(body.len()).to_le_bytes());
    out.extend_from_slice(&body);
    let crc = crc32(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    while out.len() % 8 != 0 {
        out.push(0);
    }
    out
}

/// Writes a whole trace synchronously (for tools and tests; a run uses [`FileSink`]).
/// Returns the bytes written.
///
/// # Errors
/// When `w` fails.
pub fn write_trace<'a, W: Write>(
    mut w: W,
    header: &TraceHeader,
    events: impl IntoIterator<Item = &'a TraceEvent>,
) -> io::Result<u64> {
    let h = encode_header(header);
    w.write_all(&h)?;
    let mut n = 0u64;
    for e in events {
        w.write_all(&Record::encode(e))?;
        n += 1;
    }
    w.write_all(&Record::end(n).to_bytes())?;
    w.flush()?;
    Ok(h.len() as u64 + (n + 1) * RECORD_BYTES as u64)
}

// ---- errors ----------------------------------------------------------------------------

/// What is wrong with a trace file.
#[derive(Debug)]
pub enum TraceErrorKind {
    /// The operating system failed to read or write it.
    Io(io::Error),
    /// It does not start with the trace magic.
    NotATrace {
        /// The first bytes found (up to 8).
        found: Vec<u8>,
    },
    /// It was written by a newer ppds.
    NewerVersion {
        /// The file's version.
        found: u32,
    },
    /// Its version is older than any this reader knows (0 is never written).
    UnknownVersion {
        /// The file's version.
        found: u32,
    },
    /// It ends early.
    Truncated {
        /// What was being read.
        what: String,
    },
    /// A header field or record is impossible.
    Corrupt {
        /// What is wrong.
        what: String,
    },
}

/// An error about a trace file: the file, the byte offset and what is wrong.
#[derive(Debug)]
pub struct TraceError {
    /// The file's name (or a description of the source).
    pub file: String,
    /// The byte offset the problem was found at.
    pub offset: u64,
    /// What is wrong.
    pub kind: TraceErrorKind,
}

impl TraceError {
    fn new(file: &str, offset: u64, kind: TraceErrorKind) -> TraceError {
        TraceError {
            file: file.to_string(),
            offset,
            kind,
        }
    }
    fn corrupt(file: &str, offset: u64, what: impl Into<String>) -> TraceError {
        TraceError::new(file, offset, TraceErrorKind::Corrupt { what: what.into() })
    }
    fn truncated(file: &str, offset: u64, what: impl Into<String>) -> TraceError {
        TraceError::new(
            file,
            offset,
            TraceErrorKind::Truncated { what: what.into() },
        )
    }
}

impl fmt::Display for TraceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: byte {}: ", self.file, self.offset)?;
        match &self.kind {
            TraceErrorKind::Io(e) => write!(f, "{e}"),
            TraceErrorKind::NotATrace { found } => {
                write!(f, "not a ppds trace file (expected the magic")?;
                for b in MAGIC {
                    write!(f, " {b:02x}")?;
                }
                write!(f, ", found")?;
                if found.is_empty() {
                    write!(f, " an empty file")?;
                }
                for b in found {
                    write!(f, " {b:02x}")?;
                }
                write!(f, ")")
            }
            TraceErrorKind::NewerVersion { found } => write!(
                f,
                "trace format version {found} is newer than this ppds reads (versions {OLDEST_VERSION} to {VERSION}): use a newer ppds"
            ),
            TraceErrorKind::UnknownVersion { found } => write!(
                f,
                "trace format version {found} is not one this ppds reads (versions {OLDEST_VERSION} to {VERSION})"
            ),
            TraceErrorKind::Truncated { what } => write!(f, "truncated: {what}"),
            TraceErrorKind::Corrupt { what } => write!(f, "corrupt: {what}"),
        }
    }
}

impl std::error::Error for TraceError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            TraceErrorKind::Io(e) => Some(e),
            _ => None,
        }
    }
}

// ---- the reader ------------------------------------------------------------------------

/// Reads `buf.len()` bytes or as many as there are; returns how many.
fn read_full<R: Read>(r: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// A cursor over the header body that reports offsets in the file.
struct Body<'a> {
    bytes: &'a [u8],
    pos: usize,
    file: &'a str,
}

impl Body<'_> {
    fn at(&self) -> u64 {
        (PREFIX_BYTES + self.pos) as u64
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8], TraceError> {
        if self.bytes.len() - self.pos < n {
            return Err(TraceError::corrupt(
                self.file,
                self.at(),
                format!("the header ends inside {what} (header length too small)"),
            ));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, TraceError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, what: &str) -> Result<u64, TraceError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn string(&mut self, what: &str) -> Result<String, TraceError> {
        let at = self.at();
        let n = self.u32(what)? as usize;
        let b = self.take(n, what)?;
        String::from_utf8(b.to_vec())
            .map_err(|_| TraceError::corrupt(self.file, at, format!("{what} is not UTF-8")))
    }
}

fn decode_body(body: &[u8], file: &str) -> Result<TraceHeader, TraceError> {
    let mut c = Body {
        bytes: body,
        pos: 0,
        file,
    };
    let seed = c.u64("the seed")?;
    let at_nodes = c.at();
    let nodes = c.u32("the node count")? as usize;
    let at_links = c.at();
    let links = c.u32("the link count")? as usize;
    let at_config = c.at();
    let configs = c.u32("the config count")? as usize;
    // Every count that sizes a consumer's tables is bounded by what the emulator can
    // produce, before anything is allocated for it.
    if nodes > MAX_NODES {
        return Err(TraceError::corrupt(
            file,
            at_nodes,
            format!(
                "node count N = {nodes} is beyond the limit of {MAX_NODES} (the most nodes the emulator runs)"
            ),
        ));
    }
    if links > MAX_LINKS {
        return Err(TraceError::corrupt(
            file,
            at_links,
            format!(
                "link count L = {links} is beyond the limit of {MAX_LINKS} (one per comm port of {MAX_NODES} nodes)"
            ),
        ));
    }
    if configs > MAX_CONFIG_ENTRIES {
        return Err(TraceError::corrupt(
            file,
            at_config,
            format!("config count C = {configs} is beyond the limit of {MAX_CONFIG_ENTRIES}"),
        ));
    }
    // Each entry takes at least 8 bytes, each link 16: a count beyond the body is corrupt
    // (checked before allocating anything for it).
    if configs > body.len() / 8 {
        return Err(TraceError::corrupt(
            file,
            at_config,
            format!(
                "{configs} config entries cannot fit in a {}-byte header",
                body.len()
            ),
        ));
    }
    if links > body.len() / 16 {
        return Err(TraceError::corrupt(
            file,
            at_links,
            format!("{links} links cannot fit in a {}-byte header", body.len()),
        ));
    }
    let mut config = Vec::with_capacity(configs);
    for i in 0..configs {
        let k = c.string(&format!("config key {i}"))?;
        let v = c.string(&format!("config value {i}"))?;
        config.push((k, v));
    }
    let mut ls = Vec::with_capacity(links);
    for l in 0..links {
        let mut ends = [Attach::Absent; 2];
        for (e, slot) in ends.iter_mut().enumerate() {
            let at = c.at();
            let what = format!("link {l} end {}", if e == 0 { 'A' } else { 'B' });
            let b = c.take(4, &what)?;
            let (k, port, r0, r1) = (b[0], b[1], b[2], b[3]);
            let id = c.u32(&what)?;
            if r0 != 0 || r1 != 0 {
                return Err(TraceError::corrupt(
                    file,
                    at,
                    format!("{what}: reserved bytes are not 0"),
                ));
            }
            *slot = match k {
                0 => {
                    if port > 5 {
                        return Err(TraceError::corrupt(
                            file,
                            at,
                            format!("{what}: port {port} beyond 5"),
                        ));
                    }
                    if id as usize >= nodes {
                        return Err(TraceError::corrupt(
                            file,
                            at,
                            format!("{what}: node {id} out of range ({nodes} nodes)"),
                        ));
                    }
                    Attach::Node {
                        node: id as usize,
                        port,
                    }
                }
                1 if port == 0 => Attach::Device(id as usize),
                2 if port == 0 && id == 0 => Attach::Absent,
                _ => {
                    return Err(TraceError::corrupt(
                        file,
                        at,
                        format!("{what}: attachment {k}/{port}/{id} unknown"),
                    ))
                }
            };
        }
        ls.push(ends);
    }
    if c.pos != body.len() {
        return Err(TraceError::corrupt(
            file,
            c.at(),
            format!(
                "{} bytes left over at the end of the header",
                body.len() - c.pos
            ),
        ));
    }
    Ok(TraceHeader {
        seed,
        config,
        nodes,
        links: ls,
    })
}

/// Reads a trace file: validates the header on opening, then hands out events one at a
/// time, checking each record. Never panics on any input.
pub struct TraceReader<R = BufReader<File>> {
    src: R,
    name: String,
    header: TraceHeader,
    version: u32,
    records_at: u64,
    pos: u64,
    count: u64,
    done: bool,
    failed: bool,
    allow_unfinished: bool,
    /// The events ended without the end record (only with `allow_unfinished`): where.
    unfinished_at: Option<u64>,
}

impl TraceReader<BufReader<File>> {
    /// Opens and checks a trace file.
    ///
    /// # Errors
    /// When it cannot be read or is not a valid trace ([`TraceError`] names the file and
    /// the byte offset).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, TraceError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let f = File::open(path).map_err(|e| TraceError::new(&name, 0, TraceErrorKind::Io(e)))?;
        TraceReader::new(BufReader::with_capacity(1 << 16, f), name)
    }
}

impl<'a> TraceReader<io::Cursor<&'a [u8]>> {
    /// A reader of a trace in memory; `name` is used in errors.
    ///
    /// # Errors
    /// As [`TraceReader::new`].
    pub fn from_bytes(bytes: &'a [u8], name: &str) -> Result<Self, TraceError> {
        TraceReader::new(io::Cursor::new(bytes), name)
    }
}

impl<R: Read + Seek> TraceReader<R> {
    /// A reader of the trace in `src` (at its start); `name` is used in errors.
    ///
    /// # Errors
    /// When the magic, version or header is wrong, or the source fails.
    pub fn new(mut src: R, name: impl Into<String>) -> Result<Self, TraceError> {
        let name = name.into();
        let io = |e: io::Error, at: u64| TraceError::new(&name, at, TraceErrorKind::Io(e));
        let mut prefix = [0u8; PREFIX_BYTES];
        let n = read_full(&mut src, &mut prefix).map_err(|e| io(e, 0))?;
        let magic_len = n.min(8);
        if prefix[..magic_len] != MAGIC[..magic_len] || n == 0 {
            return Err(TraceError::new(
                &name,
                0,
                TraceErrorKind::NotATrace {
                    found: prefix[..magic_len].to_vec(),
                },
            ));
        }
        if n < PREFIX_BYTES {
            return Err(TraceError::truncated(
                &name,
                n as u64,
                format!("the file ends inside its {PREFIX_BYTES}-byte prefix"),
            ));
        }
        let version = u32::from_le_bytes([prefix[8], prefix[9], prefix[10], prefix[11]]);
        if version > VERSION {
            return Err(TraceError::new(
                &name,
                8,
                TraceErrorKind::NewerVersion { found: version },
            ));
        }
        if version < OLDEST_VERSION {
            return Err(TraceError::new(
                &name,
                8,
                TraceErrorKind::UnknownVersion { found: version },
            ));
        }
        let len = u32::from_le_bytes([prefix[12], prefix[13], prefix[14], prefix[15]]);
        if len > MAX_HEADER_BYTES {
            return Err(TraceError::corrupt(
                &name,
                12,
                format!("header length {len} beyond the limit of {MAX_HEADER_BYTES}"),
            ));
        }
        // Read the body without trusting the length for the allocation.
        let mut body = Vec::new();
        (&mut src)
            .take(len as u64 + 4)
            .read_to_end(&mut body)
            .map_err(|e| io(e, PREFIX_BYTES as u64))?;
        if body.len() < len as usize + 4 {
            return Err(TraceError::truncated(
                &name,
                (PREFIX_BYTES + body.len()) as u64,
                format!(
                    "the file ends inside its header ({} of {} bytes, checksum included)",
                    body.len(),
                    len as usize + 4
                ),
            ));
        }
        let crc_at = PREFIX_BYTES as u64 + len as u64;
        let stored = {
            let c = &body[len as usize..];
            u32::from_le_bytes([c[0], c[1], c[2], c[3]])
        };
        let computed = !crc_update(crc_update(!0, &prefix), &body[..len as usize]);
        if stored != computed {
            return Err(TraceError::corrupt(
                &name,
                crc_at,
                format!("header checksum mismatch (stored {stored:08x}, computed {computed:08x})"),
            ));
        }
        let header = decode_body(&body[..len as usize], &name)?;
        let after = crc_at + 4;
        let records_at = after.div_ceil(8) * 8;
        let pad = (records_at - after) as usize;
        let mut zeros = [0u8; 8];
        let got = read_full(&mut src, &mut zeros[..pad]).map_err(|e| io(e, after))?;
        if got < pad {
            return Err(TraceError::truncated(
                &name,
                after + got as u64,
                "the file ends inside the padding after its header",
            ));
        }
        if let Some(i) = zeros[..pad].iter().position(|&b| b != 0) {
            return Err(TraceError::corrupt(
                &name,
                after + i as u64,
                "padding after the header is not zero",
            ));
        }
        Ok(TraceReader {
            src,
            name,
            header,
            version,
            records_at,
            pos: records_at,
            count: 0,
            done: false,
            failed: false,
            allow_unfinished: false,
            unfinished_at: None,
        })
    }

    /// The run's header.
    pub fn header(&self) -> &TraceHeader {
        &self.header
    }

    /// The file's format version.
    pub fn version(&self) -> u32 {
        self.version
    }

    /// The name used in errors.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The byte offset of the next record.
    pub fn offset(&self) -> u64 {
        self.pos
    }

    /// Event records read since the start (or the last [`rewind`](Self::rewind)).
    pub fn events_read(&self) -> u64 {
        self.count
    }

    /// Accepts a file that ends without its end record (a run that was killed): the
    /// events end at the last whole record instead of with a truncation error. Corrupt
    /// records are errors all the same.
    pub fn allow_unfinished(&mut self, yes: bool) -> &mut Self {
        self.allow_unfinished = yes;
        self
    }

    /// With [`allow_unfinished`](Self::allow_unfinished), once the events have ended:
    /// the byte offset of the last whole record's end when the file had no end record
    /// (`None` for a complete file, or before the end is reached).
    pub fn unfinished_at(&self) -> Option<u64> {
        self.unfinished_at
    }

    /// Goes back to the first event.
    ///
    /// # Errors
    /// When the source cannot seek.
    pub fn rewind(&mut self) -> Result<(), TraceError> {
        self.src
            .seek(SeekFrom::Start(self.records_at))
            .map_err(|e| TraceError::new(&self.name, self.records_at, TraceErrorKind::Io(e)))?;
        self.pos = self.records_at;
        self.count = 0;
        self.done = false;
        self.failed = false;
        Ok(())
    }

    /// The next event, `None` after the end record.
    ///
    /// # Errors
    /// A truncated file, a corrupt record, data after the end record, or a read error.
    /// After an error the reader yields nothing more until rewound.
    pub fn next_event(&mut self) -> Result<Option<TraceEvent>, TraceError> {
        if self.done || self.failed {
            return Ok(None);
        }
        let r = self.next_inner();
        match &r {
            Err(_) => self.failed = true,
            Ok(None) => self.done = true,
            Ok(Some(_)) => {}
        }
        r
    }

    fn next_inner(&mut self) -> Result<Option<TraceEvent>, TraceError> {
        let at = self.pos;
        let mut buf = [0u8; RECORD_BYTES];
        let n = read_full(&mut self.src, &mut buf)
            .map_err(|e| TraceError::new(&self.name, at, TraceErrorKind::Io(e)))?;
        if n < RECORD_BYTES {
            if self.allow_unfinished {
                self.unfinished_at = Some(at);
                return Ok(None);
            }
            let what = if n == 0 {
                format!(
                    "the file ends after {} events without its end record (the run was stopped before the trace was closed, or the file was cut)",
                    self.count
                )
            } else {
                format!("the file ends inside a record ({n} of {RECORD_BYTES} bytes)")
            };
            return Err(TraceError::truncated(&self.name, at + n as u64, what));
        }
        self.pos += RECORD_BYTES as u64;
        let rec = Record::from_bytes(&buf);
        if rec.kind == kind::END {
            if rec.crc != rec.checksum() {
                return Err(TraceError::corrupt(
                    &self.name,
                    at,
                    "end record: checksum mismatch",
                ));
            }
            if rec.flags != 0
                || rec.aux != 0
                || rec.a != 0
                || rec.b != 0
                || rec.t1 != 0
                || rec.t2 != 0
            {
                return Err(TraceError::corrupt(
                    &self.name,
                    at,
                    "end record: unused fields are not 0",
                ));
            }
            if rec.t0 != self.count {
                return Err(TraceError::corrupt(
                    &self.name,
                    at,
                    format!(
                        "end record counts {} events but the file holds {}",
                        rec.t0, self.count
                    ),
                ));
            }
            let mut one = [0u8; 1];
            let more = read_full(&mut self.src, &mut one)
                .map_err(|e| TraceError::new(&self.name, self.pos, TraceErrorKind::Io(e)))?;
            if more != 0 {
                return Err(TraceError::corrupt(
                    &self.name,
                    self.pos,
                    "data after the end record",
                ));
            }
            return Ok(None);
        }
        match rec.to_event(&self.header) {
            Ok(e) => {
                self.count += 1;
                Ok(Some(e))
            }
            Err(what) => Err(TraceError::corrupt(
                &self.name,
                at,
                format!("record {} ({}): {what}", self.count, kind_name(rec.kind)),
            )),
        }
    }

    /// The events from here on, as an iterator (it ends after the first error).
    pub fn events(&mut self) -> Events<'_, R> {
        Events { reader: self }
    }

    /// Every remaining event.
    ///
    /// # Errors
    /// As [`next_event`](Self::next_event).
    pub fn read_all(&mut self) -> Result<Vec<TraceEvent>, TraceError> {
        self.events().collect()
    }
}

/// The events of a [`TraceReader`].
pub struct Events<'r, R> {
    reader: &'r mut TraceReader<R>,
}

impl<R: Read + Seek> Iterator for Events<'_, R> {
    type Item = Result<TraceEvent, TraceError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.reader.next_event().transpose()
    }
}

// ---- the sink --------------------------------------------------------------------------

/// Events per batch handed to the writer thread.
pub const BATCH_EVENTS: usize = 4096;

/// Batches that may wait for the writer thread before the simulation waits for it.
pub const BATCHES_IN_FLIGHT: usize = 4;

/// What the writer thread wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FileStats {
    /// Event records (the end record not counted).
    pub events: u64,
    /// Bytes in the file.
    pub bytes: u64,
}

enum Msg {
    Header(Box<TraceHeader>),
    Events(Vec<TraceEvent>),
}

/// A [`TraceSink`] that streams events to a trace file.
///
/// The simulation thread only appends events to a batch; full batches go through a
/// bounded crossbeam channel to a writer thread that encodes and writes them, and empty
/// batches come back to be reused. Memory stays at a few batches however long the run
/// (if the disk is slower than the run, the run waits — its timing and order never
/// change). [`TraceSink::finish`], [`FileSink::close`] and dropping the sink flush the
/// last batch, write the end record and join the thread.
pub struct FileSink {
    name: String,
    tx: Option<Sender<Msg>>,
    recycle: Receiver<Vec<TraceEvent>>,
    batch: Vec<TraceEvent>,
    began: bool,
    thread: Option<JoinHandle<Result<FileStats, TraceError>>>,
    stats: Option<FileStats>,
    error: Option<TraceError>,
}

impl FileSink {
    /// Creates (or truncates) the file at `path` and starts the writer thread.
    ///
    /// # Errors
    /// When the file cannot be created.
    pub fn create(path: impl AsRef<Path>) -> Result<FileSink, TraceError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let f = File::create(path).map_err(|e| TraceError::new(&name, 0, TraceErrorKind::Io(e)))?;
        Ok(FileSink::with_writer(f, name))
    }

    /// A sink writing to any byte stream (`name` is used in errors).
    pub fn with_writer<W: Write + Send + 'static>(w: W, name: impl Into<String>) -> FileSink {
        let name = name.into();
        let (tx, rx) = bounded::<Msg>(BATCHES_IN_FLIGHT);
        let (recycle_tx, recycle) = bounded::<Vec<TraceEvent>>(BATCHES_IN_FLIGHT + 1);
        let thread_name = name.clone();
        let thread = std::thread::Builder::new()
            .name("ppds-trace-writer".into())
            .spawn(move || writer_thread(w, thread_name, rx, recycle_tx));
        let (thread, error) = match thread {
            Ok(t) => (Some(t), None),
            Err(e) => (None, Some(TraceError::new(&name, 0, TraceErrorKind::Io(e)))),
        };
        FileSink {
            name,
            tx: thread.as_ref().map(|_| tx),
            recycle,
            batch: Vec::with_capacity(BATCH_EVENTS),
            began: false,
            thread,
            stats: None,
            error,
        }
    }

    /// The file's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    fn send(&mut self, m: Msg) {
        if let Some(tx) = &self.tx {
            // A writer that has gone away reports why when it is joined.
            let _ = tx.send(m);
        }
    }

    fn send_batch(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let next = self
            .recycle
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(BATCH_EVENTS));
        let full = std::mem::replace(&mut self.batch, next);
        self.send(Msg::Events(full));
    }

    fn finish_inner(&mut self) {
        if !self.began && self.tx.is_some() {
            self.begin(&TraceHeader::default());
        }
        self.send_batch();
        self.tx = None; // closes the channel: the writer writes the end record and stops
        if let Some(t) = self.thread.take() {
            match t.join() {
                Ok(Ok(s)) => self.stats = Some(s),
                Ok(Err(e)) => self.error = Some(e),
                Err(_) => {
                    self.error = Some(TraceError::new(
                        &self.name,
                        0,
                        TraceErrorKind::Io(io::Error::other("the trace writer thread panicked")),
                    ))
                }
            }
        }
    }

    /// Finishes the file (if the run has not) and returns what was written, or the first
    /// error the writer met.
    ///
    /// # Errors
    /// When writing the file failed.
    pub fn close(&mut self) -> Result<FileStats, TraceError> {
        self.finish_inner();
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(self.stats.unwrap_or_default()),
        }
    }
}

impl TraceSink for FileSink {
    /// Sends the header to the writer. A second call is ignored; events that come before
    /// any call get a default header.
    fn begin(&mut self, header: &TraceHeader) {
        if self.began {
            return;
        }
        self.began = true;
        self.send(Msg::Header(Box::new(header.clone())));
    }

    fn event(&mut self, e: &TraceEvent) {
        if !self.began {
            self.begin(&TraceHeader::default());
        }
        self.batch.push(*e);
        if self.batch.len() >= BATCH_EVENTS {
            self.send_batch();
        }
    }

    fn finish(&mut self) {
        self.finish_inner();
    }
}

impl Drop for FileSink {
    fn drop(&mut self) {
        self.finish_inner();
    }
}

impl fmt::Debug for FileSink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FileSink")
            .field("name", &self.name)
            .field("buffered", &self.batch.len())
            .field("open", &self.tx.is_some())
            .finish()
    }
}

/// Counts the bytes the file really took, under the buffer.
struct Counting<W> {
    inner: W,
    bytes: u64,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

fn writer_thread<W: Write>(
    w: W,
    name: String,
    rx: Receiver<Msg>,
    recycle: Sender<Vec<TraceEvent>>,
) -> Result<FileStats, TraceError> {
    let mut out = BufWriter::with_capacity(1 << 18, Counting { inner: w, bytes: 0 });
    let mut events = 0u64;
    let mut error: Option<io::Error> = None;
    let mut header_done = false;
    let mut write = |bytes: &[u8], error: &mut Option<io::Error>| {
        if error.is_none() {
            if let Err(e) = out.write_all(bytes) {
                *error = Some(e);
            }
        }
    };
    // Keep receiving after an error so the simulation never blocks on a full channel.
    for m in rx.iter() {
        match m {
            Msg::Header(h) => {
                if !header_done {
                    header_done = true;
                    write(&encode_header(&h), &mut error);
                }
            }
            Msg::Events(mut v) => {
                if !header_done {
                    header_done = true;
                    write(&encode_header(&TraceHeader::default()), &mut error);
                }
                for e in &v {
                    write(&Record::encode(e), &mut error);
                    events += 1;
                }
                v.clear();
                let _ = recycle.try_send(v);
            }
        }
    }
    if !header_done {
        write(&encode_header(&TraceHeader::default()), &mut error);
    }
    write(&Record::end(events).to_bytes(), &mut error);
    if error.is_none() {
        if let Err(e) = out.flush() {
            error = Some(e);
        }
    }
    let bytes = out.get_ref().bytes;
    match error {
        Some(e) => Err(TraceError::new(&name, bytes, TraceErrorKind::Io(e))),
        None => Ok(FileStats { events, bytes }),
    }
}
