//! The CPU register file and the typed control registers ST, IIE, IIF and DIE.
//!
//! Sources: `c40-facts.md` §4.1 (register numbers from the binutils tic4x table), §4.2
//! (ST, from Helios `c40.m`, agreeing with MAME for bits 0–13), §4.3 (IIE), §4.4 (IIF),
//! §3.4 (DIE, from Helios `cats_c40.h`) and §4.5 (vector offsets, Helios `c40intr.m`).
//!
//! Every control register is a `#[repr(transparent)]` newtype over its raw 32 bits.
//! Raw values round-trip unchanged, reserved bits included: the emulator stores what the
//! firmware wrote, and reading back gives the same word (the C4x User's Guide calls the
//! reserved bits "reserved", and the sources read do not say they read as zero).

use crate::float::F40;
use core::fmt;

macro_rules! raw_register {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
        #[repr(transparent)]
        pub struct $name(pub u32);

        impl $name {
            /// The raw register value.
            #[inline]
            pub const fn bits(self) -> u32 {
                self.0
            }
            /// The register with `mask` set or cleared.
            #[inline]
            #[must_use]
            pub const fn with(self, mask: u32, on: bool) -> Self {
                if on { $name(self.0 | mask) } else { $name(self.0 & !mask) }
            }
            /// Whether every bit of `mask` is set.
            #[inline]
            pub const fn has(self, mask: u32) -> bool {
                self.0 & mask == mask
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!(stringify!($name), "({:#010x})"), self.0)
            }
        }

        impl fmt::LowerHex for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                fmt::LowerHex::fmt(&self.0, f)
            }
        }
    };
}

raw_register!(
    /// Status register (CPU register 21). Bit layout in facts §4.2.
    St
);
raw_register!(
    /// Internal interrupt enable register (CPU register 23). Facts §4.3.
    Iie
);
raw_register!(
    /// IIOF pins and interrupt flags register (CPU register 24). Facts §4.4.
    Iif
);
raw_register!(
    /// DMA interrupt-enable register (CPU register 22): the synchronisation interrupts
    /// each DMA channel waits on. Facts §3.4.
    Die
);

impl St {
    /// Carry / borrow.
    pub const C: u32 = 1 << 0;
    /// Overflow.
    pub const V: u32 = 1 << 1;
    /// Zero.
    pub const Z: u32 = 1 << 2;
    /// Negative.
    pub const N: u32 = 1 << 3;
    /// Floating-point underflow.
    pub const UF: u32 = 1 << 4;
    /// Latched overflow (stays set until cleared by software).
    pub const LV: u32 = 1 << 5;
    /// Latched floating-point underflow.
    pub const LUF: u32 = 1 << 6;
    /// Overflow mode: saturate integer results.
    pub const OVM: u32 = 1 << 7;
    /// Repeat mode active.
    pub const RM: u32 = 1 << 8;
    /// Prefetch-counter flag (C4x).
    pub const PCF: u32 = 1 << 9;
    /// Cache freeze.
    pub const CF: u32 = 1 << 10;
    /// Cache enable.
    pub const CE: u32 = 1 << 11;
    /// Cache clear.
    pub const CC: u32 = 1 << 12;
    /// Global interrupt enable.
    pub const GIE: u32 = 1 << 13;
    /// Previous GIE (C4x): GIE is copied here when an interrupt is taken.
    pub const PGIE: u32 = 1 << 14;
    /// SET COND (C4x): also set condition flags for non-extended destinations.
    pub const SET_COND: u32 = 1 << 15;
    /// Analysis-module bit (Helios `ST_ANALYSIS`).
    pub const ANALYSIS: u32 = 1 << 16;
    /// The condition flags an arithmetic instruction can change.
    pub const COND_FLAGS: u32 =
        Self::C | Self::V | Self::Z | Self::N | Self::UF | Self::LV | Self::LUF;
    /// Bits 17–31, reserved (their behaviour is not documented in the sources read).
    pub const RESERVED: u32 = !0x1_FFFF;

    /// Whether interrupts are globally enabled.
    #[inline]
    pub const fn gie(self) -> bool {
        self.0 & Self::GIE != 0
    }
    /// Whether the previous-GIE bit is set.
    #[inline]
    pub const fn pgie(self) -> bool {
        self.0 & Self::PGIE != 0
    }
}

/// What an interrupt source is, independent of its bit positions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Interrupt {
    /// Non-maskable interrupt.
    Nmi,
    /// Timer 0.
    Tint0,
    /// External pin IIOF0–IIOF3.
    Iiof(u8),
    /// Comm port input FIFO full (level).
    IcFull(u8),
    /// Comm port input FIFO has a word (level).
    IcRdy(u8),
    /// Comm port output FIFO has room (level).
    OcRdy(u8),
    /// Comm port output FIFO empty (level).
    OcEmpty(u8),
    /// DMA channel 0–5 finished (transfer counter reached 0 with TCC set).
    DmaInt(u8),
    /// Timer 1.
    Tint1,
}

/// Number of comm ports and of DMA channels on a C40.
pub const PORTS: u8 = 6;

impl Interrupt {
    /// Offset of the interrupt's vector from IVTP (facts §4.5).
    pub const fn vector(self) -> u32 {
        match self {
            Interrupt::Nmi => 0x01,
            Interrupt::Tint0 => 0x02,
            Interrupt::Iiof(n) => 0x03 + n as u32,
            Interrupt::IcFull(n) => 0x0D + 4 * n as u32,
            Interrupt::IcRdy(n) => 0x0E + 4 * n as u32,
            Interrupt::OcRdy(n) => 0x0F + 4 * n as u32,
            Interrupt::OcEmpty(n) => 0x10 + 4 * n as u32,
            Interrupt::DmaInt(n) => 0x25 + n as u32,
            Interrupt::Tint1 => 0x2B,
        }
    }

    /// The interrupt whose vector is at `offset` from IVTP, if any.
    pub const fn from_vector(offset: u32) -> Option<Interrupt> {
        Some(match offset {
            0x01 => Interrupt::Nmi,
            0x02 => Interrupt::Tint0,
            0x03..=0x06 => Interrupt::Iiof((offset - 0x03) as u8),
            0x0D..=0x24 => {
                let n = ((offset - 0x0D) / 4) as u8;
                match (offset - 0x0D) % 4 {
                    0 => Interrupt::IcFull(n),
                    1 => Interrupt::IcRdy(n),
                    2 => Interrupt::OcRdy(n),
                    _ => Interrupt::OcEmpty(n),
                }
            }
            0x25..=0x2A => Interrupt::DmaInt((offset - 0x25) as u8),
            0x2B => Interrupt::Tint1,
            _ => return None,
        })
    }

    /// The IIE bit that enables this interrupt, or `None` for NMI and the IIOF pins
    /// (which are enabled through IIF). Facts §4.3: bit 0 is timer 0; bits 1–24 are the
    /// four comm-port events of each port; 25–30 the DMA channels; 31 timer 1.
    pub const fn iie_mask(self) -> Option<u32> {
        match self {
            Interrupt::Nmi | Interrupt::Iiof(_) => None,
            Interrupt::Tint0 => Some(1 << 0),
            Interrupt::IcFull(n) => Some(1 << (1 + 4 * n as u32)),
            Interrupt::IcRdy(n) => Some(1 << (2 + 4 * n as u32)),
            Interrupt::OcRdy(n) => Some(1 << (3 + 4 * n as u32)),
            Interrupt::OcEmpty(n) => Some(1 << (4 + 4 * n as u32)),
            Interrupt::DmaInt(n) => Some(1 << (25 + n as u32)),
            Interrupt::Tint1 => Some(1 << 31),
        }
    }

    /// The IIF flag bit of a latched (edge) interrupt, or `None` for the comm-port
    /// events, which are levels with no flag (facts §2.1, §4.4, UG4-hk 184).
    pub const fn iif_flag(self) -> Option<u32> {
        match self {
            Interrupt::Nmi => Some(Iif::NMI_FLAG),
            Interrupt::Iiof(n) => Some(1 << (4 * n as u32 + 2)),
            Interrupt::Tint0 => Some(Iif::TINT0_FLAG),
            Interrupt::DmaInt(n) => Some(1 << (25 + n as u32)),
            Interrupt::Tint1 => Some(Iif::TINT1_FLAG),
            Interrupt::IcFull(_)
            | Interrupt::IcRdy(_)
            | Interrupt::OcRdy(_)
            | Interrupt::OcEmpty(_) => None,
        }
    }
}

impl fmt::Display for Interrupt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Interrupt::Nmi => write!(f, "NMI"),
            Interrupt::Tint0 => write!(f, "TINT0"),
            Interrupt::Iiof(n) => write!(f, "IIOF{n}"),
            Interrupt::IcFull(n) => write!(f, "ICFULL{n}"),
            Interrupt::IcRdy(n) => write!(f, "ICRDY{n}"),
            Interrupt::OcRdy(n) => write!(f, "OCRDY{n}"),
            Interrupt::OcEmpty(n) => write!(f, "OCEMPTY{n}"),
            Interrupt::DmaInt(n) => write!(f, "DMAINT{n}"),
            Interrupt::Tint1 => write!(f, "TINT1"),
        }
    }
}

impl Iie {
    /// Timer 0 enable.
    pub const ETINT0: u32 = 1 << 0;
    /// Timer 1 enable.
    pub const ETINT1: u32 = 1 << 31;

    /// The mask enabling ICRDY on every port (the thesis's `iieval` for `cpuint`).
    pub const ALL_ICRDY: u32 = {
        let mut m = 0;
        let mut n = 0;
        while n < PORTS as u32 {
            m |= 1 << (2 + 4 * n);
            n += 1;
        }
        m
    };

    /// Whether the interrupt is enabled here (NMI and IIOF pins are not enabled by IIE
    /// and report `false`).
    #[inline]
    pub const fn enables(self, irq: Interrupt) -> bool {
        match irq.iie_mask() {
            Some(m) => self.0 & m != 0,
            None => false,
        }
    }
}

impl Iif {
    /// NMI flag.
    pub const NMI_FLAG: u32 = 1 << 16;
    /// Timer 0 interrupt flag.
    pub const TINT0_FLAG: u32 = 1 << 24;
    /// Timer 1 interrupt flag.
    pub const TINT1_FLAG: u32 = 1 << 31;
    /// Bits 17–23, reserved.
    pub const RESERVED: u32 = 0x00FE_0000;

    /// FUNCn: 1 = IIOFn is an interrupt pin, 0 = general-purpose I/O.
    pub const fn func(n: u8) -> u32 {
        1 << (4 * n as u32)
    }
    /// TYPEn: as an interrupt 1 = level, 0 = edge; as I/O 1 = output, 0 = input.
    pub const fn type_(n: u8) -> u32 {
        1 << (4 * n as u32 + 1)
    }
    /// FLAGn: the pin's interrupt flag, or its data value in I/O mode.
    pub const fn flag(n: u8) -> u32 {
        1 << (4 * n as u32 + 2)
    }
    /// EIIOFn: the pin's interrupt enable.
    pub const fn eiiof(n: u8) -> u32 {
        1 << (4 * n as u32 + 3)
    }
    /// DMAINTn flag.
    pub const fn dmaint_flag(n: u8) -> u32 {
        1 << (25 + n as u32)
    }
}

/// What a DMA channel waits on before a read or a write (one DIE field).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DmaSync {
    /// No synchronisation (field value 0).
    None,
    /// The channel's comm port: ICRDYn for a read field, OCRDYn for a write field
    /// (field value 1; facts §3.4, Helios `UDIE_ENABLE_COMPORTREADY`).
    CommPort,
    /// Any other encoding. The sources read do not define them (facts §3.4, §9 item 5):
    /// the emulator reports them as an error instead of guessing.
    Unknown(u8),
}

impl Die {
    /// `(lsb, width)` of the read-sync field of DMA channel `ch` (facts §3.4).
    pub const fn read_field(ch: u8) -> (u32, u32) {
        match ch {
            0 => (0, 2),
            1 => (4, 2),
            2 => (8, 3),
            3 => (14, 3),
            4 => (20, 3),
            _ => (26, 3),
        }
    }
    /// `(lsb, width)` of the write-sync field of DMA channel `ch` (facts §3.4).
    pub const fn write_field(ch: u8) -> (u32, u32) {
        match ch {
            0 => (2, 2),
            1 => (6, 2),
            2 => (11, 3),
            3 => (17, 3),
            4 => (23, 3),
            _ => (29, 3),
        }
    }

    const fn field(self, (lsb, width): (u32, u32)) -> DmaSync {
        match (self.0 >> lsb) & ((1 << width) - 1) {
            0 => DmaSync::None,
            1 => DmaSync::CommPort,
            v => DmaSync::Unknown(v as u8),
        }
    }

    /// What channel `ch` waits on before each read.
    pub const fn read_sync(self, ch: u8) -> DmaSync {
        self.field(Self::read_field(ch))
    }
    /// What channel `ch` waits on before each write.
    pub const fn write_sync(self, ch: u8) -> DmaSync {
        self.field(Self::write_field(ch))
    }
}

/// Register numbers of the primary register file, as the binutils tic4x table numbers
/// them (facts §4.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
#[allow(missing_docs)]
pub enum RegNo {
    R0 = 0,
    R1,
    R2,
    R3,
    R4,
    R5,
    R6,
    R7,
    Ar0,
    Ar1,
    Ar2,
    Ar3,
    Ar4,
    Ar5,
    Ar6,
    Ar7,
    Dp,
    Ir0,
    Ir1,
    Bk,
    Sp,
    St,
    Die,
    Iie,
    Iif,
    Rs,
    Re,
    Rc,
    R8,
    R9,
    R10,
    R11,
}

/// The C40 CPU register file (facts §4.1): twelve 40-bit extended-precision registers,
/// eight auxiliary registers, the control registers and the expansion registers IVTP and
/// TVTP.
///
/// The emulator runs firmware as host code, so most of these registers live in host
/// registers while firmware runs; the file holds what the machine itself needs (control
/// registers) and what a debugger or a boot loader shows or sets.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RegisterFile {
    /// R0–R11 (R8–R11 are C4x only).
    pub r: [F40; 12],
    /// AR0–AR7.
    pub ar: [u32; 8],
    /// Data-page pointer.
    pub dp: u32,
    /// Index register 0.
    pub ir0: u32,
    /// Index register 1.
    pub ir1: u32,
    /// Circular-buffer size.
    pub bk: u32,
    /// System stack pointer.
    pub sp: u32,
    /// Status register.
    pub st: St,
    /// DMA interrupt enable.
    pub die: Die,
    /// Internal interrupt enable.
    pub iie: Iie,
    /// Interrupt flags.
    pub iif: Iif,
    /// Repeat start address.
    pub rs: u32,
    /// Repeat end address.
    pub re: u32,
    /// Repeat count.
    pub rc: u32,
    /// Interrupt vector table pointer (expansion register 0).
    pub ivtp: u32,
    /// Trap vector table pointer (expansion register 1).
    pub tvtp: u32,
}

impl Default for RegisterFile {
    /// The reset state: all registers zero, except the extended registers, which hold
    /// the value zero (exponent −128), and interrupts disabled.
    fn default() -> Self {
        RegisterFile {
            r: [F40::ZERO; 12],
            ar: [0; 8],
            dp: 0,
            ir0: 0,
            ir1: 0,
            bk: 0,
            sp: 0,
            st: St(0),
            die: Die(0),
            iie: Iie(0),
            iif: Iif(0),
            rs: 0,
            re: 0,
            rc: 0,
            ivtp: 0,
            tvtp: 0,
        }
    }
}

impl RegisterFile {
    /// Reads a 32-bit primary register. An extended register reads as its low 32 bits
    /// (the mantissa field), as integer instructions use it (facts §4.1).
    pub fn get(&self, reg: RegNo) -> u32 {
        use RegNo::*;
        match reg {
            R0 | R1 | R2 | R3 | R4 | R5 | R6 | R7 => self.r[reg as usize].man(),
            R8 | R9 | R10 | R11 => self.r[reg as usize - RegNo::R8 as usize + 8].man(),
            Ar0 | Ar1 | Ar2 | Ar3 | Ar4 | Ar5 | Ar6 | Ar7 => self.ar[reg as usize - Ar0 as usize],
            Dp => self.dp,
            Ir0 => self.ir0,
            Ir1 => self.ir1,
            Bk => self.bk,
            Sp => self.sp,
            St => self.st.0,
            Die => self.die.0,
            Iie => self.iie.0,
            Iif => self.iif.0,
            Rs => self.rs,
            Re => self.re,
            Rc => self.rc,
        }
    }

    /// Writes a 32-bit primary register. Writing an extended register as an integer sets
    /// its low 32 bits and leaves the exponent field alone.
    pub fn set(&mut self, reg: RegNo, value: u32) {
        use RegNo::*;
        let ext = |r: &mut F40| *r = F40::from_parts(r.exp(), value);
        match reg {
            R0 | R1 | R2 | R3 | R4 | R5 | R6 | R7 => ext(&mut self.r[reg as usize]),
            R8 | R9 | R10 | R11 => ext(&mut self.r[reg as usize - RegNo::R8 as usize + 8]),
            Ar0 | Ar1 | Ar2 | Ar3 | Ar4 | Ar5 | Ar6 | Ar7 => {
                self.ar[reg as usize - Ar0 as usize] = value
            }
            Dp => self.dp = value,
            Ir0 => self.ir0 = value,
            Ir1 => self.ir1 = value,
            Bk => self.bk = value,
            Sp => self.sp = value,
            St => self.st = crate::regs::St(value),
            Die => self.die = crate::regs::Die(value),
            Iie => self.iie = crate::regs::Iie(value),
            Iif => self.iif = crate::regs::Iif(value),
            Rs => self.rs = value,
            Re => self.re = value,
            Rc => self.rc = value,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_match_the_helios_table() {
        // Facts §4.5: ICRDY0..5 at 0x0E, 0x12, 0x16, 0x1A, 0x1E, 0x22 — the vectors the
        // thesis's message_init() installs.
        let icrdy: [u32; 6] = core::array::from_fn(|n| Interrupt::IcRdy(n as u8).vector());
        assert_eq!(icrdy, [0x0E, 0x12, 0x16, 0x1A, 0x1E, 0x22]);
        assert_eq!(Interrupt::DmaInt(0).vector(), 0x25);
        assert_eq!(Interrupt::Tint1.vector(), 0x2B);
        for v in 0..0x40 {
            if let Some(irq) = Interrupt::from_vector(v) {
                assert_eq!(irq.vector(), v);
            }
        }
    }

    #[test]
    fn iie_bits_are_vector_minus_0x0c() {
        // DERIVED in facts §4.3: for IIE bits 1..31 the vector is bit + 0x0C.
        for v in 0x0D..=0x2B {
            let irq = Interrupt::from_vector(v).unwrap();
            let bit = irq.iie_mask().unwrap().trailing_zeros();
            assert_eq!(bit + 0x0C, v, "{irq}");
        }
        assert_eq!(Interrupt::Tint0.iie_mask(), Some(1));
    }

    #[test]
    fn all_icrdy_enables_exactly_the_six_icrdy_bits() {
        let iie = Iie(Iie::ALL_ICRDY);
        for n in 0..6 {
            assert!(iie.enables(Interrupt::IcRdy(n)));
            assert!(!iie.enables(Interrupt::OcRdy(n)));
        }
        assert_eq!(Iie::ALL_ICRDY.count_ones(), 6);
    }

    #[test]
    fn die_fields_decode_the_app_note_value() {
        // Facts §3.2: DIE = 0x01 makes DMA0 read-synchronise on ICRDY0.
        let die = Die(0x01);
        assert_eq!(die.read_sync(0), DmaSync::CommPort);
        assert_eq!(die.write_sync(0), DmaSync::None);
        assert_eq!(Die(0b10).read_sync(0), DmaSync::Unknown(2));
        assert_eq!(Die(1 << 29).write_sync(5), DmaSync::CommPort);
    }

    #[test]
    fn raw_values_round_trip_through_the_register_file() {
        let mut rf = RegisterFile::default();
        let all = [
            RegNo::Ar3,
            RegNo::Dp,
            RegNo::Ir0,
            RegNo::Ir1,
            RegNo::Bk,
            RegNo::Sp,
            RegNo::St,
            RegNo::Die,
            RegNo::Iie,
            RegNo::Iif,
            RegNo::Rs,
            RegNo::Re,
            RegNo::Rc,
            RegNo::R5,
            RegNo::R10,
        ];
        for (i, reg) in all.into_iter().enumerate() {
            let v = 0xDEAD_0000 ^ (i as u32 * 0x0101_0101);
            rf.set(reg, v);
            assert_eq!(rf.get(reg), v, "{reg:?}");
        }
        // Reserved ST bits are kept as written.
        rf.set(RegNo::St, St::RESERVED | St::GIE);
        assert_eq!(rf.st.bits(), St::RESERVED | St::GIE);
        assert!(rf.st.gie());
    }
}
