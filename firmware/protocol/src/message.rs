//! The header and the message types.

use core::fmt;

/// Words in a message header.
pub const HEADER_WORDS: usize = 4;

/// The node id of the PC (the host behind the root's printer-port card). Messages to the
/// PC are routed to the root, which relays them over the printer port (thesis §4.6).
pub const PC: u32 = 0x00FF_FFFF;

/// Words of an `OBJ` an `OBJP` carries at most: what a landing buffer holds
/// ([`crate::mailbox::LANDING_PAYLOAD`]) less the part's offset and length words. An OBJ
/// longer than a landing buffer goes as parts, because every node on its way, and the
/// worker itself, takes a message into a landing buffer first.
pub const OBJ_PART_WORDS: u32 = crate::mailbox::LANDING_PAYLOAD - 2;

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
    /// The link-level routing stamp that travels in the type word's upper half on the
    /// links between C40s (`docs/protocol.md`, "Routing"): the port the last hop sent
    /// the message on, its buffer class and the hops it has made. 0 for messages made
    /// here and on the printer port.
    pub route: u32,
}

/// The routing stamp: in the type word, bits 16–18 the port the message was sent on
/// (by the node it just left), bit 19 its buffer class, bits 20–27 the nodes that have
/// forwarded it.
pub mod stamp {
    /// A stamp for a message sent on `port` in buffer class `class` after `hops`
    /// forwards.
    pub const fn new(port: u8, class: u32, hops: u32) -> u32 {
        (port as u32 & 7) | (class & 1) << 3 | (hops & 0xFF) << 4
    }
    /// The port the message was sent on.
    pub const fn port(s: u32) -> u8 {
        (s & 7) as u8
    }
    /// The buffer class.
    pub const fn class(s: u32) -> u32 {
        (s >> 3) & 1
    }
    /// Forwards so far.
    pub const fn hops(s: u32) -> u32 {
        (s >> 4) & 0xFF
    }
}

impl Header {
    /// A header.
    pub const fn new(destination: u32, kind: MsgType, source: u32, length: u32) -> Header {
        Header {
            destination,
            kind: kind as u32,
            source,
            length,
            route: 0,
        }
    }
    /// The header's words in wire order (the type word carries the routing stamp in its
    /// upper half).
    pub const fn words(&self) -> [u32; HEADER_WORDS] {
        [
            self.destination,
            (self.kind & 0xFFFF) | self.route << 16,
            self.source,
            self.length,
        ]
    }
    /// A header from its words (the type word split into the type and the stamp).
    pub const fn from_words(w: [u32; HEADER_WORDS]) -> Header {
        Header {
            destination: w[0],
            kind: w[1] & 0xFFFF,
            source: w[2],
            length: w[3],
            route: w[1] >> 16,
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
            /// (Only the low 16 bits are the code: on the links the upper half of
            /// the type word carries the routing stamp, [`stamp`].)
            pub const fn from_code(code: u32) -> Option<MsgType> {
                let code = code & 0xFFFF;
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
    /// Root → node: a piece of an `OBJ` too long for one landing buffer (a polygon of
    /// many vertices): offset, the OBJ's length, then up to [`OBJ_PART_WORDS`] of its
    /// words. The node puts the pieces together and takes the whole as an OBJ.
    ObjectPart = 0x20A, "OBJP";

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
    /// Node → root: the node has its STOP and will return once this has left (the
    /// root stops the network farthest nodes first, so no STOP has to pass a node that
    /// has returned).
    Bye = 0x305, "BYE";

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
    /// Node → node: request one *page* of the receiver's hierarchy (the page-granular
    /// virtual memory, `docs/raytrace-firmware.md`; after Priol and Badouel's "next
    /// region of memory required", thesis §4.3.3): payload the requester and the
    /// arena offset of the composite the page starts at (`0xFFFF_FFFF`: the root).
    ReqPage = 0x409, "REQPAGE";
    /// Node → node: a page, streamed like OBJR: each packet's payload is the owner, the
    /// page's root offset, the page's words `n`, the packet's offset, then the words.
    Page = 0x40A, "PAGE";

    // ---- link level (one hop, never forwarded; docs/protocol.md, "Routing") ----
    /// Node → neighbour: a landing buffer of the receiver's is free again (one credit of
    /// the class in the stamp). Header only.
    Ack = 0x500, "ACK";
    /// Node → neighbour, once at start: "I am node `source`". Header only.
    Hello = 0x501, "HELLO";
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
        assert_eq!(MsgType::from_code(0x7_0206), Some(MsgType::Pack));
    }

    #[test]
    fn the_stamp_travels_in_the_type_word_and_round_trips() {
        let mut h = Header::new(9, MsgType::Bv, 3, 13);
        h.route = stamp::new(5, 1, 7);
        let w = h.words();
        assert_eq!(w[1] & 0xFFFF, MsgType::Bv as u32);
        let back = Header::from_words(w);
        assert_eq!(back, h);
        assert_eq!(back.msg_type(), Some(MsgType::Bv));
        assert_eq!(
            (
                stamp::port(back.route),
                stamp::class(back.route),
                stamp::hops(back.route)
            ),
            (5, 1, 7)
        );
    }

    #[test]
    fn headers_round_trip_through_words() {
        let h = Header::new(2, MsgType::Pack, 0, 5);
        assert_eq!(Header::from_words(h.words()), h);
        assert_eq!(h.msg_type(), Some(MsgType::Pack));
    }
}
