//! The TMS320C40 memory map as wired on the TI PPDS board.
//!
//! All addresses are **word** addresses (a C40 word is 32 bits; the address space is
//! 4G words, 16 GB). Sources: `c40-facts.md` §1.1 (global layout, from the Helios C40
//! memory-map macros and the C4x User's Guide boot-loader chapter) and the thesis §2.2.2
//! (64K words of zero-wait local SRAM per processor, 128K words of one-wait shared global
//! SRAM, an 8 KB EPROM on each local bus).
//!
//! ```text
//!  0x0000_0000 ┌──────────────────────┐ boot-loader ROM, 4K words (ROMEN high)
//!  0x0000_1000 ├──────────────────────┤ (external local bus, not decoded on the PPDS)
//!  0x0010_0000 ├──────────────────────┤ on-chip peripherals: memory interface control,
//!              │                      │ timers, 6 comm ports, 6 DMA channels
//!  0x0010_0100 ├──────────────────────┤ reserved
//!  0x002F_F800 ├──────────────────────┤ RAM block 0, 1K words, dual access
//!  0x002F_FC00 ├──────────────────────┤ RAM block 1, 1K words, dual access
//!  0x0030_0000 ├──────────────────────┤ PPDS local SRAM, 64K words, 0 wait states
//!  0x0031_0000 ├──────────────────────┤ (not decoded)
//!  0x0040_0000 ├──────────────────────┤ PPDS local EPROM, 8K bytes, one byte per word
//!  0x0040_2000 ├──────────────────────┤ (not decoded) … up to 0x7FFF_FFFF: local bus
//!  0x8000_0000 ├──────────────────────┤ PPDS global SRAM, 128K words, 1 wait state,
//!              │                      │ shared by the four processors
//!  0x8002_0000 └──────────────────────┘ (not decoded) … up to 0xFFFF_FFFF: global bus
//! ```
//!
//! # Choices (UNCONFIRMED items of `c40-facts.md`)
//!
//! No public source gives the PPDS address decode (facts §1.1 "PPDS decode", §9 item 1).
//! The choices below are made here, once, and recorded in `docs/memory-map.md`:
//!
//! * local SRAM at the first local-bus address after on-chip RAM, 0x0030_0000 (the Helios
//!   `LocalBus` constant);
//! * global SRAM at the first global-bus address, 0x8000_0000 (the Helios `GlobalBus`
//!   constant);
//! * the EPROM at 0x0040_0000, one byte per word address (a byte-wide device on the
//!   32-bit local bus, read by the boot loader in 8-bit mode), with 4 wait states
//!   (a 200 ns EPROM on a 40 ns bus);
//! * on-chip peripheral registers cost 1 wait state (the peripheral bus is slower than
//!   the dual-access RAM blocks; the exact figure is not documented in the sources read);
//! * anything else is not decoded: an access there is an error, never a silent zero.
//!
//! A [`MemoryMap`] value carries the board-level sizes so that networks larger than the
//! PPDS (which have no shared global SRAM) can use the same lookup.

use core::fmt;

/// A C40 word address.
pub type Addr = u32;

/// Boot-loader ROM (4K words), visible when ROMEN is high. Facts §1.1, UG4-hk 282.
pub const BOOT_ROM_BASE: Addr = 0x0000_0000;
/// Size of the boot-loader ROM in words.
pub const BOOT_ROM_WORDS: u32 = 0x1000;
/// First on-chip peripheral register. Facts §1.2 (`HiPeriAddr` = 0x0010).
pub const PERIPHERAL_BASE: Addr = 0x0010_0000;
/// Size of the on-chip peripheral window in words.
pub const PERIPHERAL_WORDS: u32 = 0x100;
/// On-chip RAM block 0 (1K words, dual access). Facts §1.1 (`OnChipRAM`).
pub const RAM0_BASE: Addr = 0x002F_F800;
/// On-chip RAM block 1 (1K words, dual access). Facts §1.1 (Helios boot loads it here).
pub const RAM1_BASE: Addr = 0x002F_FC00;
/// Size of each on-chip RAM block in words.
pub const RAM_BLOCK_WORDS: u32 = 0x400;
/// PPDS local SRAM (choice, see module docs).
pub const LOCAL_SRAM_BASE: Addr = 0x0030_0000;
/// PPDS local SRAM size: 64K words per processor (thesis §2.2.2).
pub const LOCAL_SRAM_WORDS: u32 = 0x1_0000;
/// PPDS local EPROM (choice, see module docs).
pub const EPROM_BASE: Addr = 0x0040_0000;
/// PPDS EPROM size: 8K bytes, one byte per word address (thesis §2.2.2).
pub const EPROM_WORDS: u32 = 0x2000;
/// PPDS global SRAM (choice, see module docs).
pub const GLOBAL_SRAM_BASE: Addr = 0x8000_0000;
/// PPDS global SRAM size: 128K words shared by all processors (thesis §2.2.2).
pub const GLOBAL_SRAM_WORDS: u32 = 0x2_0000;

/// A decoded memory region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Region {
    /// The on-chip boot-loader ROM.
    BootRom,
    /// The on-chip peripheral registers (timers, comm ports, DMA, bus control).
    Peripherals,
    /// On-chip RAM block 0.
    Ram0,
    /// On-chip RAM block 1.
    Ram1,
    /// The node's private local SRAM.
    LocalSram,
    /// The node's byte-wide local EPROM.
    Eprom,
    /// The global SRAM shared by all processors of the board.
    GlobalSram,
}

impl Region {
    /// The name used in error messages and documentation.
    pub const fn name(self) -> &'static str {
        match self {
            Region::BootRom => "boot ROM",
            Region::Peripherals => "peripherals",
            Region::Ram0 => "RAM block 0",
            Region::Ram1 => "RAM block 1",
            Region::LocalSram => "local SRAM",
            Region::Eprom => "EPROM",
            Region::GlobalSram => "global SRAM",
        }
    }

    /// Whether the processor may write the region. ROM and EPROM are read-only: a write
    /// is reported as an error rather than ignored, because firmware that writes there
    /// has a bug the real board would hide.
    pub const fn writable(self) -> bool {
        !matches!(self, Region::BootRom | Region::Eprom)
    }

    /// Whether more than one processor sees the region (only the global SRAM).
    pub const fn shared(self) -> bool {
        matches!(self, Region::GlobalSram)
    }
}

impl fmt::Display for Region {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The region an address falls in, with what an access there costs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decoded {
    /// The region.
    pub region: Region,
    /// The region's first address.
    pub base: Addr,
    /// Offset of the address from `base`, in words.
    pub offset: u32,
    /// Wait states added to every access in this region.
    pub wait_states: u32,
}

/// Why an address could not be accessed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum MapError {
    /// Nothing is decoded at the address.
    Unmapped {
        /// The address accessed.
        addr: Addr,
    },
    /// The address is in a read-only region and was written.
    ReadOnly {
        /// The address written.
        addr: Addr,
        /// The region it belongs to.
        region: Region,
    },
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MapError::Unmapped { addr } => write!(f, "nothing is mapped at address {addr:#010x}"),
            MapError::ReadOnly { addr, region } => {
                write!(f, "write to read-only {region} at address {addr:#010x}")
            }
        }
    }
}

impl core::error::Error for MapError {}

/// Board-level decode: which regions exist, their sizes and wait states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryMap {
    /// Local SRAM size in words (0 = none).
    pub local_sram_words: u32,
    /// Wait states of the local SRAM.
    pub local_sram_wait: u32,
    /// EPROM size in words (0 = none).
    pub eprom_words: u32,
    /// Wait states of the EPROM.
    pub eprom_wait: u32,
    /// Global SRAM size in words (0 = none).
    pub global_sram_words: u32,
    /// Wait states of the global SRAM.
    pub global_sram_wait: u32,
    /// Wait states of an on-chip peripheral register access.
    pub peripheral_wait: u32,
}

impl MemoryMap {
    /// The TI PPDS as described in thesis §2.2.2 (see the module docs for the choices).
    pub const PPDS: MemoryMap = MemoryMap {
        local_sram_words: LOCAL_SRAM_WORDS,
        local_sram_wait: 0,
        eprom_words: EPROM_WORDS,
        eprom_wait: 4,
        global_sram_words: GLOBAL_SRAM_WORDS,
        global_sram_wait: 1,
        peripheral_wait: 1,
    };

    /// A node of a larger emulated network: the PPDS node without the shared global SRAM
    /// (TI's 27-node network and the grids beyond it have no memory shared by all nodes).
    pub const NETWORK_NODE: MemoryMap = MemoryMap {
        global_sram_words: 0,
        ..MemoryMap::PPDS
    };

    /// Decodes an address.
    ///
    /// # Errors
    /// [`MapError::Unmapped`] when nothing is decoded at `addr`.
    #[inline]
    pub const fn decode(&self, addr: Addr) -> Result<Decoded, MapError> {
        // Most accesses are to local SRAM: test it first.
        let off = addr.wrapping_sub(LOCAL_SRAM_BASE);
        if off < self.local_sram_words {
            return Ok(Decoded {
                region: Region::LocalSram,
                base: LOCAL_SRAM_BASE,
                offset: off,
                wait_states: self.local_sram_wait,
            });
        }
        let off = addr.wrapping_sub(RAM0_BASE);
        if off < 2 * RAM_BLOCK_WORDS {
            let (region, base, offset) = if off < RAM_BLOCK_WORDS {
                (Region::Ram0, RAM0_BASE, off)
            } else {
                (Region::Ram1, RAM1_BASE, off - RAM_BLOCK_WORDS)
            };
            return Ok(Decoded {
                region,
                base,
                offset,
                wait_states: 0,
            });
        }
        let off = addr.wrapping_sub(PERIPHERAL_BASE);
        if off < PERIPHERAL_WORDS {
            return Ok(Decoded {
                region: Region::Peripherals,
                base: PERIPHERAL_BASE,
                offset: off,
                wait_states: self.peripheral_wait,
            });
        }
        let off = addr.wrapping_sub(GLOBAL_SRAM_BASE);
        if off < self.global_sram_words {
            return Ok(Decoded {
                region: Region::GlobalSram,
                base: GLOBAL_SRAM_BASE,
                offset: off,
                wait_states: self.global_sram_wait,
            });
        }
        let off = addr.wrapping_sub(EPROM_BASE);
        if off < self.eprom_words {
            return Ok(Decoded {
                region: Region::Eprom,
                base: EPROM_BASE,
                offset: off,
                wait_states: self.eprom_wait,
            });
        }
        if addr < BOOT_ROM_WORDS {
            return Ok(Decoded {
                region: Region::BootRom,
                base: BOOT_ROM_BASE,
                offset: addr,
                wait_states: 0,
            });
        }
        Err(MapError::Unmapped { addr })
    }

    /// Decodes an address for a write: as [`MemoryMap::decode`], and read-only regions
    /// are refused.
    ///
    /// # Errors
    /// [`MapError::Unmapped`] or [`MapError::ReadOnly`].
    #[inline]
    pub const fn decode_write(&self, addr: Addr) -> Result<Decoded, MapError> {
        match self.decode(addr) {
            Ok(d) if !d.region.writable() => Err(MapError::ReadOnly {
                addr,
                region: d.region,
            }),
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_region_decodes_at_its_edges() {
        let m = MemoryMap::PPDS;
        let cases = [
            (0x0000_0000, Region::BootRom, 0),
            (0x0000_0FFF, Region::BootRom, 0),
            (0x0010_0000, Region::Peripherals, 1),
            (0x0010_00FF, Region::Peripherals, 1),
            (0x002F_F800, Region::Ram0, 0),
            (0x002F_FBFF, Region::Ram0, 0),
            (0x002F_FC00, Region::Ram1, 0),
            (0x002F_FFFF, Region::Ram1, 0),
            (0x0030_0000, Region::LocalSram, 0),
            (0x0030_FFFF, Region::LocalSram, 0),
            (0x0040_0000, Region::Eprom, 4),
            (0x0040_1FFF, Region::Eprom, 4),
            (0x8000_0000, Region::GlobalSram, 1),
            (0x8001_FFFF, Region::GlobalSram, 1),
        ];
        for (addr, region, waits) in cases {
            let d = m.decode(addr).unwrap();
            assert_eq!((d.region, d.wait_states), (region, waits), "{addr:#x}");
            assert_eq!(d.base + d.offset, addr);
        }
    }

    #[test]
    fn holes_are_errors_not_panics() {
        let m = MemoryMap::PPDS;
        for addr in [
            0x0000_1000,
            0x000F_FFFF,
            0x0010_0100,
            0x002F_F7FF,
            0x0031_0000,
            0x0040_2000,
            0x7FFF_FFFF,
            0x8002_0000,
            0xFFFF_FFFF,
        ] {
            assert_eq!(
                m.decode(addr),
                Err(MapError::Unmapped { addr }),
                "{addr:#x}"
            );
        }
    }

    #[test]
    fn read_only_regions_refuse_writes() {
        let m = MemoryMap::PPDS;
        assert_eq!(
            m.decode_write(EPROM_BASE),
            Err(MapError::ReadOnly {
                addr: EPROM_BASE,
                region: Region::Eprom
            })
        );
        assert!(matches!(
            m.decode_write(0x10),
            Err(MapError::ReadOnly { .. })
        ));
        assert!(m.decode_write(LOCAL_SRAM_BASE).is_ok());
    }

    #[test]
    fn network_nodes_have_no_global_sram() {
        assert!(MemoryMap::NETWORK_NODE.decode(GLOBAL_SRAM_BASE).is_err());
    }
}
