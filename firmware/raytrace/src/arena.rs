//! A bump allocator over a caller-given range of node memory.
//!
//! MTV allocated every object and bounding volume with `malloc` (`sphere.c`, `bound.c`).
//! A node of the PPDS has 64K words of local SRAM (thesis §2.2.2), and the thesis's
//! virtual memory sends "the entire permanent memory of the remote node" as one block
//! (§4.4.2): so records here are carved out of one word range, in order, with no
//! free list. Permanent records grow from the bottom of the range; scratch space (the
//! hierarchy build's work arrays) is taken from the top and given back afterwards, so a
//! build leaves the permanent records contiguous. Running out is an [`ArenaError`]
//! naming the words needed and available, never a panic.
//!
//! Allocation is integer bookkeeping: a pointer bump, charged by the callers (the cost
//! of MTV's `malloc` calls is replaced by it; see `docs/raytrace-firmware.md`).

use c40::memmap::Addr;
use core::fmt;

/// Not enough words left in an [`Arena`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArenaError {
    /// Words the allocation asked for.
    pub needed: u32,
    /// Words that were free.
    pub available: u32,
}

impl fmt::Display for ArenaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "out of node memory: {} words needed, {} available",
            self.needed, self.available
        )
    }
}

/// A word range `[base, base + words)` of emulated memory, allocated from both ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Arena {
    base: Addr,
    /// Offset of the first free word above the permanent records.
    lo: u32,
    /// Offset one past the last free word below the scratch space.
    hi: u32,
    /// Size of the range.
    end: u32,
}

impl Arena {
    /// An empty arena over `words` words starting at `base`. A range that would run past
    /// the end of the address space is cut at its end.
    pub const fn new(base: Addr, words: u32) -> Arena {
        let room = u32::MAX - base;
        let end = if words > room { room } else { words };
        Arena {
            base,
            lo: 0,
            hi: end,
            end,
        }
    }

    /// The arena's state as four words, to keep it in emulated memory between an
    /// interrupt routine that allocates and the code that uses the records (the
    /// firmware's allocator state lives in memory, as C's heap pointers do).
    pub const fn to_words(&self) -> [u32; 4] {
        [self.base, self.lo, self.hi, self.end]
    }

    /// An arena from [`Arena::to_words`]; inconsistent words give an empty arena at the
    /// same base rather than one that could hand out overlapping ranges.
    pub const fn from_words(w: [u32; 4]) -> Arena {
        let (base, lo, hi, end) = (w[0], w[1], w[2], w[3]);
        if lo <= hi && hi <= end && end <= u32::MAX - base {
            Arena { base, lo, hi, end }
        } else {
            Arena {
                base,
                lo: 0,
                hi: 0,
                end: 0,
            }
        }
    }

    /// First address of the range.
    pub const fn base(&self) -> Addr {
        self.base
    }

    /// Size of the range in words.
    pub const fn size(&self) -> u32 {
        self.end
    }

    /// Words taken by permanent records (they occupy `[base, base + used)`).
    pub const fn used(&self) -> u32 {
        self.lo
    }

    /// Words taken by scratch space at the top.
    pub const fn scratch(&self) -> u32 {
        self.end - self.hi
    }

    /// Words still free.
    pub const fn available(&self) -> u32 {
        self.hi - self.lo
    }

    /// True when `addr` lies inside the permanent records.
    pub const fn holds(&self, addr: Addr) -> bool {
        addr >= self.base && addr - self.base < self.lo
    }

    /// Allocates `words` permanent words and returns their first address.
    pub fn alloc(&mut self, words: u32) -> Result<Addr, ArenaError> {
        let available = self.available();
        if words > available {
            return Err(ArenaError {
                needed: words,
                available,
            });
        }
        let addr = self.base + self.lo;
        self.lo += words;
        Ok(addr)
    }

    /// Allocates `words` scratch words from the top and returns their first address.
    pub fn alloc_scratch(&mut self, words: u32) -> Result<Addr, ArenaError> {
        let available = self.available();
        if words > available {
            return Err(ArenaError {
                needed: words,
                available,
            });
        }
        self.hi -= words;
        Ok(self.base + self.hi)
    }

    /// A mark of the scratch space, for [`Arena::release_scratch`].
    pub const fn scratch_mark(&self) -> u32 {
        self.hi
    }

    /// Gives back every scratch allocation made since `mark` was taken.
    pub fn release_scratch(&mut self, mark: u32) {
        if mark >= self.hi && mark <= self.end {
            self.hi = mark;
        }
    }
}
