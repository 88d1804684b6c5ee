//! What can go wrong, as values: the firmware never panics on scene data.

use crate::arena::ArenaError;
use c40::memmap::Addr;
use core::fmt;

/// An error of scene set-up, hierarchy build or tracing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// The arena has too few words left (the PC side can check first with
    /// [`crate::footprint`]).
    OutOfMemory(ArenaError),
    /// An index outside its table: `what` names the table (`"light"`, `"surface"`).
    BadIndex {
        /// The table.
        what: &'static str,
        /// The index given.
        index: u32,
        /// The table's size.
        count: u32,
    },
    /// Geometry that no renderer can use: `what` says which check failed.
    Degenerate {
        /// The check, e.g. `"sphere radius must be > 0"`.
        what: &'static str,
        /// The object id (0 for the camera).
        id: u32,
    },
    /// A word in a record that is not what its layout allows: an unknown object kind, a
    /// composite with more than `BUNCHINGFACTOR` children, a child link that does not
    /// point below its parent, an object id of 0.
    BadRecord {
        /// The record's address.
        addr: Addr,
        /// The offending word.
        word: u32,
        /// What was wrong.
        what: &'static str,
    },
    /// An object handed to the hierarchy build lies outside the arena the hierarchy is
    /// built in (links are offsets from the arena base, so a hierarchy and its objects
    /// must share one range for a block copy of it to stay valid).
    OutsideArena {
        /// The object's address.
        addr: Addr,
    },
    /// A ray needs a remote space that is not in memory (the search reached its volume
    /// before any nearer hit): the node must fetch that memory and trace the pixel again
    /// (thesis §4.4.2, "Virtual Memory System").
    NeedSpace {
        /// The space's number.
        space: u32,
        /// The node that owns it.
        owner: u32,
    },
    /// The address does not hold a scene record.
    NotAScene {
        /// The address.
        addr: Addr,
    },
    /// The view has not been set, or was set with a size of zero.
    NoView,
    /// A pixel block that is empty-ended wrongly or reaches outside the image.
    BadBlock {
        /// First column.
        x0: u32,
        /// First row.
        y0: u32,
        /// One past the last column.
        x1: u32,
        /// One past the last row.
        y1: u32,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// The traversal's priority queue is full (MTV's "exhausted priority queue space").
    QueueFull {
        /// Entries it holds.
        capacity: u32,
    },
    /// A page request ([`crate::pager`]) names no composite of the owner's hierarchy:
    /// the offset is outside the permanent memory, or the record there is not a
    /// composite, or one of its records is malformed.
    BadPageRequest {
        /// The offset asked for (from the owner's arena base).
        offset: u32,
        /// What was wrong.
        what: &'static str,
    },
    /// The page budget cannot hold the composite at `offset` with its children (the
    /// smallest page there is); the PC side checks the budget against the scene's
    /// largest record before the run.
    PageTooSmall {
        /// The composite's offset.
        offset: u32,
        /// Words its smallest page needs.
        needed: u32,
        /// The budget.
        budget: u32,
    },
}

impl From<ArenaError> for Error {
    fn from(e: ArenaError) -> Error {
        Error::OutOfMemory(e)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::OutOfMemory(e) => write!(f, "{e}"),
            Error::BadIndex { what, index, count } => {
                write!(
                    f,
                    "{what} index {index} out of range (the scene has {count})"
                )
            }
            Error::Degenerate { what, id } => write!(f, "object {id}: {what}"),
            Error::BadRecord { addr, word, what } => {
                write!(f, "record at {addr:#010x}: {what} (word {word:#x})")
            }
            Error::OutsideArena { addr } => write!(
                f,
                "object at {addr:#010x} is outside the arena the hierarchy is built in"
            ),
            Error::NeedSpace { space, owner } => {
                write!(f, "remote space {space} of node {owner} is not in memory")
            }
            Error::NotAScene { addr } => write!(f, "no scene record at {addr:#010x}"),
            Error::NoView => write!(f, "the scene has no view"),
            Error::BadBlock {
                x0,
                y0,
                x1,
                y1,
                width,
                height,
            } => write!(
                f,
                "pixel block [{x0}, {x1}) × [{y0}, {y1}) is not inside the {width}×{height} image"
            ),
            Error::QueueFull { capacity } => {
                write!(f, "priority queue full ({capacity} entries)")
            }
            Error::BadPageRequest { offset, what } => {
                write!(f, "page request for offset {offset:#x}: {what}")
            }
            Error::PageTooSmall {
                offset,
                needed,
                budget,
            } => write!(
                f,
                "the page at offset {offset:#x} needs {needed} words, more than the page budget of {budget}"
            ),
        }
    }
}
