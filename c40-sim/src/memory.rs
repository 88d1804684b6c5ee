//! A node's memories: on-chip RAM blocks, local SRAM, EPROM and boot ROM; and the global
//! SRAM the PPDS's four processors share.
//!
//! The decode and wait states come from [`c40::memmap::MemoryMap`]; this module only
//! stores words. Peripheral registers are not memory: the node's machine routes the
//! peripheral window to its peripheral models.

use c40::memmap::{self, Addr, MapError, MemoryMap, Region};

/// The memories private to one node.
#[derive(Clone, Debug)]
pub struct NodeMemory {
    map: MemoryMap,
    local_sram: Box<[u32]>,
    /// RAM block 0 followed by RAM block 1 (they are contiguous in the address space).
    on_chip: Box<[u32]>,
    eprom: Box<[u32]>,
    boot_rom: Box<[u32]>,
}

/// Where an address of a node's own memory is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// Index into one of the node's memories, with the wait states of an access.
    Local {
        /// Which memory.
        region: Region,
        /// Word index inside it.
        index: usize,
        /// Wait states.
        wait: u32,
    },
    /// The global SRAM, shared with the other processors.
    Global {
        /// Word index inside the global SRAM.
        index: usize,
        /// Wait states.
        wait: u32,
    },
    /// A peripheral register.
    Peripheral {
        /// The address.
        addr: Addr,
        /// Wait states.
        wait: u32,
    },
}

impl NodeMemory {
    /// Memories sized by `map`, all zero. The EPROM and ROM start erased to zero too; a
    /// board loads them with [`NodeMemory::load_eprom`].
    pub fn new(map: MemoryMap) -> NodeMemory {
        NodeMemory {
            map,
            local_sram: vec![0; map.local_sram_words as usize].into_boxed_slice(),
            on_chip: vec![0; 2 * memmap::RAM_BLOCK_WORDS as usize].into_boxed_slice(),
            eprom: vec![0; map.eprom_words as usize].into_boxed_slice(),
            boot_rom: vec![0; memmap::BOOT_ROM_WORDS as usize].into_boxed_slice(),
        }
    }

    /// The board decode this memory follows.
    pub fn map(&self) -> &MemoryMap {
        &self.map
    }

    /// Stores bytes into the EPROM, one byte per word as the byte-wide device appears on
    /// the 32-bit bus.
    ///
    /// # Errors
    /// When the image is larger than the EPROM.
    pub fn load_eprom(&mut self, bytes: &[u8]) -> Result<(), String> {
        if bytes.len() > self.eprom.len() {
            return Err(format!(
                "EPROM image of {} bytes does not fit the {}-byte EPROM",
                bytes.len(),
                self.eprom.len()
            ));
        }
        for (w, &b) in self.eprom.iter_mut().zip(bytes) {
            *w = b as u32;
        }
        Ok(())
    }

    /// The local SRAM, for the fast path of the machine and for host-side inspection.
    #[inline]
    pub fn local_sram(&self) -> &[u32] {
        &self.local_sram
    }

    /// The local SRAM, mutable.
    #[inline]
    pub fn local_sram_mut(&mut self) -> &mut [u32] {
        &mut self.local_sram
    }

    /// Decodes `addr` for the given direction.
    ///
    /// # Errors
    /// An unmapped address, or a write to ROM or EPROM.
    #[inline]
    pub fn place(&self, addr: Addr, write: bool) -> Result<Place, MapError> {
        let d = if write {
            self.map.decode_write(addr)?
        } else {
            self.map.decode(addr)?
        };
        let index = d.offset as usize;
        let wait = d.wait_states;
        Ok(match d.region {
            Region::GlobalSram => Place::Global { index, wait },
            Region::Peripherals => Place::Peripheral { addr, wait },
            Region::Ram1 => Place::Local {
                region: Region::Ram0,
                index: index + memmap::RAM_BLOCK_WORDS as usize,
                wait,
            },
            region => Place::Local {
                region,
                index,
                wait,
            },
        })
    }

    /// Reads a word of a local memory. `region` and `index` come from [`NodeMemory::place`].
    #[inline]
    pub fn get(&self, region: Region, index: usize) -> u32 {
        let mem = match region {
            Region::LocalSram => &self.local_sram,
            Region::Ram0 | Region::Ram1 => &self.on_chip,
            Region::Eprom => &self.eprom,
            Region::BootRom => &self.boot_rom,
            // `place` never returns these as local.
            Region::GlobalSram | Region::Peripherals => return 0,
        };
        mem.get(index).copied().unwrap_or(0)
    }

    /// Writes a word of a local memory. `region` and `index` come from
    /// [`NodeMemory::place`] (so read-only regions were refused already).
    #[inline]
    pub fn set(&mut self, region: Region, index: usize, value: u32) {
        let mem = match region {
            Region::LocalSram => &mut self.local_sram,
            Region::Ram0 | Region::Ram1 => &mut self.on_chip,
            Region::Eprom | Region::BootRom | Region::GlobalSram | Region::Peripherals => return,
        };
        if let Some(w) = mem.get_mut(index) {
            *w = value;
        }
    }

    /// Host-side read of any local address (for tests and reports; no timing).
    pub fn peek(&self, addr: Addr) -> Option<u32> {
        match self.place(addr, false).ok()? {
            Place::Local { region, index, .. } => Some(self.get(region, index)),
            _ => None,
        }
    }

    /// Host-side write of any local writable address (for loaders and tests).
    ///
    /// # Errors
    /// When the address is not a writable local memory.
    pub fn poke(&mut self, addr: Addr, value: u32) -> Result<(), MapError> {
        match self.place(addr, true)? {
            Place::Local { region, index, .. } => {
                self.set(region, index, value);
                Ok(())
            }
            _ => Err(MapError::Unmapped { addr }),
        }
    }
}

/// The PPDS global SRAM: 128K words on the shared global bus, one wait state (thesis
/// §2.2.2).
///
/// Bus arbitration between the four processors is not documented (facts §8): the model
/// serialises accesses in the order the scheduler presents them (time order, ties by node
/// index) and lets one access use the bus at a time, which is the "single shared memory
/// with 1 wait state plus arbitration" the facts file suggests as a first step.
#[derive(Clone, Debug)]
pub struct GlobalSram {
    words: Box<[u32]>,
    /// The bus is busy until this time.
    busy_until: u64,
    /// Accesses that had to wait for the bus, and the cycles they waited.
    pub contention: (u64, u64),
}

impl GlobalSram {
    /// A zeroed global SRAM of `words` words.
    pub fn new(words: u32) -> GlobalSram {
        GlobalSram {
            words: vec![0; words as usize].into_boxed_slice(),
            busy_until: 0,
            contention: (0, 0),
        }
    }

    /// An access by a processor whose clock reads `now` and whose access takes
    /// `duration` cycles when the bus is free. Returns the time the access completes.
    pub fn arbitrate(&mut self, now: u64, duration: u64) -> u64 {
        let start = now.max(self.busy_until);
        if start > now {
            self.contention.0 += 1;
            self.contention.1 += start - now;
        }
        self.busy_until = start + duration;
        self.busy_until
    }

    /// The word at `index`.
    pub fn get(&self, index: usize) -> u32 {
        self.words.get(index).copied().unwrap_or(0)
    }

    /// Sets the word at `index`.
    pub fn set(&mut self, index: usize, value: u32) {
        if let Some(w) = self.words.get_mut(index) {
            *w = value;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ram_blocks_are_separate_words_and_rom_refuses_writes() {
        let mut m = NodeMemory::new(MemoryMap::PPDS);
        m.poke(memmap::RAM0_BASE + 0x3FF, 7).unwrap();
        m.poke(memmap::RAM1_BASE, 9).unwrap();
        assert_eq!(m.peek(memmap::RAM0_BASE + 0x3FF), Some(7));
        assert_eq!(m.peek(memmap::RAM1_BASE), Some(9));
        assert!(m.poke(memmap::EPROM_BASE, 1).is_err());
        assert!(m.poke(0x0050_0000, 1).is_err());
        m.load_eprom(&[0xAB, 0xCD]).unwrap();
        assert_eq!(m.peek(memmap::EPROM_BASE + 1), Some(0xCD));
        assert!(m.load_eprom(&vec![0; 9000]).is_err());
    }

    #[test]
    fn global_bus_serialises_overlapping_accesses() {
        let mut g = GlobalSram::new(16);
        assert_eq!(g.arbitrate(10, 2), 12);
        assert_eq!(g.arbitrate(11, 2), 14); // waited one cycle
        assert_eq!(g.arbitrate(20, 2), 22);
        assert_eq!(g.contention, (1, 1));
    }
}
