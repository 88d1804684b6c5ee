//! The header and the message types.

use core::fmt;

/// Words in a message header.
pub const HEADER_WORDS: usize = 4;

/// The node id of the PC (the host behind the root's printer-port card). Messages to the
/// PC are routed to the root, which relays them over the printer port (thesis §4.6).
pub const PC: u32 = 0x00FF_FFFF;

/// A message header (thesis §4.4.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Header {
    /// Destination node id (or [`PC`]).
    pub destination: u32,
    /// Message type: a [`MsgType`] code (kept raw so unknown codes survive).
    pub kind: u32,
    /// Source node id (or [`PC`]).
    pub source: u32,
    /// Payload length in words.
    pub length: u32,
}

impl Header {
    /// A header.
    pub const fn new(destination: u32, kind: MsgType, source: u32, length: u32) -> Header {
        Header {
            destination,
            kind: kind as u32,
            source,
            length,
        }
    }
    /// The header's words in wire order.
    pub const fn words(&self) -> [u32; HEADER_WORDS] {
        [self.destination, self.kind, self.source, self.length]
    }
    /// A header from its words.
    pub const fn from_words(w: [u32; HEADER_WORDS]) -> Header {
        Header {
            destination: w[0],
            kind: w[1],
            source: w[2],
            length: w[3],
        }
    }
    /// The message type, if the code is known.
    pub const fn msg_type(&self) -> Option<MsgType> {
        MsgType::from_code(self.kind)
    }
}

macro_rules! message_types {
    ($( $(#[$doc:meta])* $name:ident = $code:expr, $text:literal; )*) => {
        /// The message types the PC, the root and the nodes exchange.
        ///
        /// Names follow Appendix B's `cpuint()` switch statements (root and node); the
        /// comments say who sends each to whom.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u32)]
        pub enum MsgType {
            $( $(#[$doc])* $name = $code, )*
        }

        impl MsgType {
            /// Every type, in code order.
            pub const ALL: &'static [MsgType] = &[$(MsgType::$name),*];

            /// The type with this code.
            pub const fn from_code(code: u32) -> Option<MsgType> {
                $( if code == $code { return Some(MsgType::$name); } )*
                None
            }

            /// The name used in traces and reports.
            pub const fn name(self) -> &'static str {
                match self {
                    $( MsgType::$name => $text, )*
                }
            }
        }
    };
}

message_types! {
    // ---- PC → root: the scene, as the thesis's root parses it (`c_parse`) ----
    /// PC → root: eye position (`'F'`, NFF `from`).
    From = b'F' as u32, "FROM";
    /// PC → root: look-at point (`'A'`).
    At = b'A' as u32, "AT";
    /// PC → root: up vector (`'U'`).
    Up = b'U' as u32, "UP";
    /// PC → root: view angle (`'G'`).
    Angle = b'G' as u32, "ANGLE";
    /// PC → root: image resolution (`'r'`).
    Resolution = b'r' as u32, "RES";
    /// PC → root: a light (`'L'`).
    Light = b'L' as u32, "LITE";
    /// PC → root: background colour (`'B'`).
    Background = b'B' as u32, "BKGND";
    /// PC → root: a surface (`'s'`, NFF `f`).
    Surface = b's' as u32, "SURF";
    /// PC → root: a cone or cylinder (`'C'`).
    Cone = b'C' as u32, "CON";
    /// PC → root: a polygon (`'P'`).
    Polygon = b'P' as u32, "POLY";
    /// PC → root: a sphere (`'S'`).
    Sphere = b'S' as u32, "SPHRE";
    /// PC → root: a triangle patch (NFF `pp`; MTV's patches; `'T'`).
    Patch = b'T' as u32, "PATCH";
    /// PC → root: the scene is complete; start (the thesis's `START`).
    Start = 0x100, "START";
    /// PC → root: an object's new position for the next frame (scripted motion).
    Motion = 0x101, "MOTION";
    /// PC → root, root → nodes: the run is over.
    Stop = 0x102, "STOP";
    /// PC → root: the scene's bounding box (min, max), before the objects.
    Bounds = 0x103, "BOUNDS";
    /// Root → PC: the last block of a frame has been sent.
    FrameDone = 0x104, "FRAMEDONE";

    // ---- root → nodes ----
    /// Root → node: a camera/view parameter set (the thesis's FROM/AT/UP/ANGLE/RES to
    /// nodes, sent as one message).
    View = 0x200, "VIEW";
    /// Root → node: a light.
    NodeLight = 0x201, "LITE";
    /// Root → node: a surface.
    NodeSurface = 0x202, "SURF";
    /// Root → node: an object for the node's permanent memory (SPHRE, CON, POLY …).
    Object = 0x203, "OBJ";
    /// Root → node: the last initial object has been sent (`LOBJ`).
    LastObject = 0x204, "LOBJ";
    /// Root → node: every node's space bounds (`BV`).
    Bv = 0x205, "BV";
    /// Root → node: a block of pixels to trace (`PACK`, Figures 20–21).
    Pack = 0x206, "PACK";
    /// Root → node: start the frame (`NFRAME`).
    NFrame = 0x207, "NFRAME";
    /// Root → node: moved objects (`MOVEDATA`, Appendix B `box_send()`).
    MoveData = 0x208, "MOVEDATA";
    /// Root → node: no more work this frame.
    Wait = 0x209, "WAIT";

    // ---- nodes → root ----
    /// Node → root: ready (`GO`).
    Go = 0x300, "GO";
    /// Node → root → PC: a traced block of pixels (`IMAGE`, Figure 24).
    Image = 0x301, "IMAGE";
    /// Node → root: request for work (`RQ`).
    Rq = 0x302, "RQ";
    /// Node → root: rectangles of pixels to recalculate (`PIXLIST`, §5.2.2).
    PixList = 0x303, "PIXLIST";
    /// Node → root: objects a node now holds (`UPDATE`).
    Update = 0x304, "UPDATE";

    // ---- node ↔ node ----
    /// Node → node: request the receiver's permanent memory (`REQMEM`, §4.4.2).
    ReqMem = 0x400, "REQMEM";
    /// Node → node: an object of the sender's permanent memory, for the receiver's cache
    /// (the thesis's `…R` object types: SPHRER, CONR, POLYR).
    RemoteObject = 0x401, "OBJR";
    /// Node → node: end of a memory transfer.
    MemEnd = 0x402, "MEMEND";
    /// Node → node: an object entered the receiver's space (`transfer()`).
    Transfer = 0x403, "XFER";
    /// Node → node: delete an object that left (`DELETEOBJ`).
    DeleteObj = 0x404, "DELETEOBJ";
    /// Node → node: an illumination-net entry (`LUXES`, §5.2.2).
    Luxes = 0x405, "LUXES";
    /// Node → node: a shadow-net entry (`SHADOWS`).
    Shadows = 0x406, "SHADOWS";
    /// Node → node: moved objects on the receiver's nets (`NETMAP`).
    NetMap = 0x407, "NETMAP";
    /// Node → node: synchronisation after object transfers (`FLASH`).
    Flash = 0x408, "FLASH";
}

impl fmt::Display for MsgType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_round_trip() {
        for (i, a) in MsgType::ALL.iter().enumerate() {
            assert_eq!(MsgType::from_code(*a as u32), Some(*a));
            for b in &MsgType::ALL[i + 1..] {
                assert_ne!(*a as u32, *b as u32, "{a} and {b}");
            }
        }
        assert_eq!(MsgType::from_code(0xDEAD), None);
    }

    #[test]
    fn headers_round_trip_through_words() {
        let h = Header::new(2, MsgType::Pack, 0, 5);
        assert_eq!(Header::from_words(h.words()), h);
        assert_eq!(h.msg_type(), Some(MsgType::Pack));
    }
}
