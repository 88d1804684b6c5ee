//! Network topologies as data: which comm port of which node is wired to which, where the
//! PC's interface card hangs, and how messages are forwarded.
//!
//! A topology is a number of nodes, a root node, links between (node, port) pairs and
//! devices on a (node, port) — for now one kind, the PC's printer-port interface card,
//! which must sit on the root (thesis §4.4.1, Figure 18: the root R does the I/O to the
//! PC). It is written as a small TOML file (format, rules and choices:
//! `docs/topology.md`):
//!
//! ```toml
//! name = "ppds"
//! nodes = 4
//! root = 0
//!
//! [[link]]
//! a = [0, 0]    # [node, port]
//! b = [1, 3]
//!
//! [[device]]
//! kind = "printer-port"
//! node = 0
//! port = 3
//! ```
//!
//! Token ownership at reset follows the port number (facts §2.3): ports 0–2 come out of
//! reset owning the token, ports 3–5 do not, so every link must join a port 0–2 to a port
//! 3–5 (usually port k to port k+3). [`Topology`] values are always valid: they are made
//! by [`Topology::new`] (which runs [`TopologySpec::validate`]), by the file readers, or
//! by the generators ([`ppds`], [`grid2d`], [`grid3d`], [`line()`], [`ring`], [`single`],
//! [`generate`]). Nothing here panics on bad input; every error names what is wrong and
//! where (link or device index, node, port, and the file and line when read from a
//! file).
//!
//! Routing ([`Routes`]) is what the thesis's `cpuint()` does with `forward()`: a node
//! passes on any message whose destination is not itself, through the port that
//! [`Routes::next_port`] gives (shortest paths by BFS, ties to the lowest port number).

use crate::error::NodeId;
use serde::Deserialize;
use std::collections::VecDeque;
use std::fmt;
use std::path::Path;
use toml::Spanned;

/// The longest topology file read: far more than any network of `MAX_NODES` nodes needs.
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Comm ports per node.
pub const PORTS: usize = 6;

/// The most nodes a topology may have. The routing table is quadratic in the node count
/// (4096² entries is about 50 MB), and TI's largest networks are far smaller; the cap
/// also keeps a file saying `nodes = 1000000000000` from exhausting memory.
pub const MAX_NODES: usize = 4096;

// ---------------------------------------------------------------------------------------
// Ids
// ---------------------------------------------------------------------------------------

/// A comm port number, 0 to 5.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Port(u8);

impl Port {
    /// The six ports in order.
    pub const ALL: [Port; PORTS] = [Port(0), Port(1), Port(2), Port(3), Port(4), Port(5)];

    /// The port numbered `n`, if `n` is 0 to 5.
    pub const fn new(n: u8) -> Option<Port> {
        if (n as usize) < PORTS {
            Some(Port(n))
        } else {
            None
        }
    }

    /// The port number, 0 to 5.
    pub const fn number(self) -> u8 {
        self.0
    }

    /// The port number as an index, 0 to 5.
    pub const fn index(self) -> usize {
        self.0 as usize
    }

    /// Whether this port owns its link's token at reset: ports 0–2 do, ports 3–5 do not
    /// (facts §2.3; UNCONFIRMED in TI text, supported by the Ariel Hydra code).
    pub const fn owns_token_at_reset(self) -> bool {
        self.0 < 3
    }

    /// The port a link from this one usually lands on at the neighbour: k ↔ k+3 (mod 6).
    pub const fn partner(self) -> Port {
        Port((self.0 + 3) % PORTS as u8)
    }
}

impl fmt::Display for Port {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// One comm port of one node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodePort {
    /// The node.
    pub node: NodeId,
    /// Its port.
    pub port: Port,
}

impl NodePort {
    /// Node `node`, port `port`.
    pub const fn new(node: NodeId, port: Port) -> NodePort {
        NodePort { node, port }
    }
}

impl fmt::Display for NodePort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "node {} port {}", self.node, self.port)
    }
}

/// Which end of a link: the `a` or the `b` of the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum End {
    /// The `a` end.
    A,
    /// The `b` end.
    B,
}

impl fmt::Display for End {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            End::A => "a",
            End::B => "b",
        })
    }
}

/// A comm-port link between two nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Link {
    /// One end.
    pub a: NodePort,
    /// The other end.
    pub b: NodePort,
}

impl Link {
    /// A link from `a` to `b`.
    pub const fn new(a: NodePort, b: NodePort) -> Link {
        Link { a, b }
    }

    /// The end `end`.
    pub const fn end(&self, end: End) -> NodePort {
        match end {
            End::A => self.a,
            End::B => self.b,
        }
    }

    /// The end that owns the token at reset, if exactly one does (always so in a
    /// validated topology).
    pub const fn token_owner_at_reset(&self) -> Option<End> {
        match (
            self.a.port.owns_token_at_reset(),
            self.b.port.owns_token_at_reset(),
        ) {
            (true, false) => Some(End::A),
            (false, true) => Some(End::B),
            _ => None,
        }
    }

    /// The end opposite `at`, if `at` is one of this link's ends.
    pub fn far_end(&self, at: NodePort) -> Option<NodePort> {
        if at == self.a {
            Some(self.b)
        } else if at == self.b {
            Some(self.a)
        } else {
            None
        }
    }
}

/// What kind of device is attached to a port.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum DeviceKind {
    /// The PC's printer-port interface card (166 KB/s; thesis §2.2), the host's only way
    /// into the network. Exactly one, on the root.
    PrinterPort,
}

impl DeviceKind {
    /// Every kind, in order.
    pub const ALL: [DeviceKind; 1] = [DeviceKind::PrinterPort];

    /// The kind's name in files: `"printer-port"`.
    pub const fn name(self) -> &'static str {
        match self {
            DeviceKind::PrinterPort => "printer-port",
        }
    }

    /// The kind named `name` in a file.
    pub fn from_name(name: &str) -> Option<DeviceKind> {
        DeviceKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl fmt::Display for DeviceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A device attached to a port.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Device {
    /// What it is.
    pub kind: DeviceKind,
    /// Where it is attached.
    pub at: NodePort,
}

/// What is on the other side of a port.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Peer {
    /// Link number `link` (an index into [`Topology::links`]) to the port `to`.
    Link {
        /// The link's index.
        link: usize,
        /// The far end.
        to: NodePort,
    },
    /// Device number `device` (an index into [`Topology::devices`]).
    Device {
        /// The device's index.
        device: usize,
        /// Its kind.
        kind: DeviceKind,
    },
}

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Where in a file something is: the file, and the line when known (1-based).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Location {
    /// The file name as given to the reader.
    pub file: String,
    /// The line, 1-based, when the error belongs to one.
    pub line: Option<usize>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}", self.file, line),
            None => f.write_str(&self.file),
        }
    }
}

/// A place in a topology that an error names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Site {
    /// One end of link number `link`.
    LinkEnd {
        /// The link's index (0-based, in file order).
        link: usize,
        /// Which end.
        end: End,
    },
    /// Device number `device` (0-based, in file order).
    Device {
        /// The device's index.
        device: usize,
    },
}

impl fmt::Display for Site {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Site::LinkEnd { link, end } => write!(f, "link {link} end {end}"),
            Site::Device { device } => write!(f, "device {device}"),
        }
    }
}

/// Why a topology could not be read, built or generated.
///
/// Fields named `at` locate the error in its file when it came from one (`None` for
/// topologies built in code); `*_line` fields give the line of a second place the error
/// names. Display messages are lowercase and start with the location.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum TopologyError {
    /// The file could not be read.
    Io {
        /// The file.
        file: String,
        /// The operating system's message.
        message: String,
    },
    /// The file is not TOML of the expected shape (syntax, a wrong type, a missing or
    /// unknown key, a negative number, an end that is not `[node, port]`).
    Parse {
        /// Where.
        at: Location,
        /// The column (1-based, in characters) when known.
        column: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// `nodes = 0`.
    NoNodes {
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// More nodes than [`MAX_NODES`].
    TooManyNodes {
        /// The count asked for (saturated at `usize::MAX`).
        nodes: usize,
        /// [`MAX_NODES`].
        max: usize,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// The root is not one of the nodes.
    RootNotANode {
        /// The root asked for.
        root: NodeId,
        /// The node count.
        nodes: usize,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// A link end or device names a node that does not exist.
    NoSuchNode {
        /// Which link end or device.
        site: Site,
        /// The node it names.
        node: NodeId,
        /// The node count.
        nodes: usize,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// A link end or device names a port above 5 (files only: [`Port`] cannot hold one).
    PortOutOfRange {
        /// Which link end or device.
        site: Site,
        /// The node it names.
        node: NodeId,
        /// The port number it names.
        port: u64,
        /// Where.
        at: Option<Location>,
    },
    /// A device's `kind` is not one this emulator knows.
    UnknownDeviceKind {
        /// The device's index.
        device: usize,
        /// The kind as written.
        kind: String,
        /// Where.
        at: Option<Location>,
    },
    /// A link joins a node to itself.
    SelfLink {
        /// The link's index.
        link: usize,
        /// The node.
        node: NodeId,
        /// The ports of ends a and b.
        ports: [Port; 2],
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// Both ends of a link are ports 0–2, so both would own the token at reset.
    BothOwnToken {
        /// The link's index.
        link: usize,
        /// End a.
        a: NodePort,
        /// End b.
        b: NodePort,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// Both ends of a link are ports 3–5, so neither would own the token at reset.
    NeitherOwnsToken {
        /// The link's index.
        link: usize,
        /// End a.
        a: NodePort,
        /// End b.
        b: NodePort,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// Two link ends, or two devices, on one port.
    PortUsedTwice {
        /// The port.
        port: NodePort,
        /// The first user (in file order: links first, then devices).
        first: Site,
        /// The first user's line, if from a file.
        first_line: Option<usize>,
        /// The second user.
        second: Site,
        /// Where the second user is, if from a file.
        at: Option<Location>,
    },
    /// A device on a port that a link already uses.
    DeviceOnLinkedPort {
        /// The device's index.
        device: usize,
        /// Its kind.
        kind: DeviceKind,
        /// The port.
        port: NodePort,
        /// The link's index.
        link: usize,
        /// Which end of the link is on the port.
        end: End,
        /// The link end's line, if from a file.
        link_line: Option<usize>,
        /// Where the device is, if from a file.
        at: Option<Location>,
    },
    /// No printer-port device: the root has no way to the PC.
    NoPrinterPort {
        /// The root.
        root: NodeId,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// The printer-port device is on a node other than the root.
    PrinterPortNotOnRoot {
        /// The device's index.
        device: usize,
        /// Where it is attached.
        port: NodePort,
        /// The root.
        root: NodeId,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// More than one printer-port device (the PC has one interface card).
    MultiplePrinterPorts {
        /// The first one's index.
        first: usize,
        /// The first one's line, if from a file.
        first_line: Option<usize>,
        /// The second one's index.
        second: usize,
        /// Where the second one is, if from a file.
        at: Option<Location>,
    },
    /// Nodes that no chain of links joins to the root.
    Unreachable {
        /// Every unreachable node, ascending.
        nodes: Vec<NodeId>,
        /// The root.
        root: NodeId,
        /// Where, if from a file.
        at: Option<Location>,
    },
    /// A generator was asked for a size it cannot build.
    BadSize {
        /// The generator ("grid2d", "grid3d", "line", "ring").
        generator: &'static str,
        /// The size asked for.
        size: Vec<usize>,
        /// Why not.
        reason: &'static str,
    },
    /// [`generate`] does not know the name.
    UnknownGenerator {
        /// The name asked for.
        name: String,
    },
}

fn prefix(f: &mut fmt::Formatter<'_>, at: &Option<Location>) -> fmt::Result {
    match at {
        Some(at) => write!(f, "{at}: "),
        None => Ok(()),
    }
}

fn line_note(line: &Option<usize>) -> String {
    match line {
        Some(l) => format!(" (line {l})"),
        None => String::new(),
    }
}

fn node_range(nodes: usize) -> String {
    match nodes {
        0 => "the topology has no nodes".to_string(),
        1 => "the topology has 1 node, node 0".to_string(),
        n => format!("the topology has {n} nodes, 0 to {}", n - 1),
    }
}

impl fmt::Display for TopologyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use TopologyError as E;
        const WIRING: &str = "wire a port 0-2 to a port 3-5, usually port k to port k+3";
        match self {
            E::Io { file, message } => write!(f, "{file}: cannot read the topology: {message}"),
            E::Parse {
                at,
                column,
                message,
            } => {
                match (at.line, column) {
                    (Some(_), Some(c)) => write!(f, "{at}:{c}: ")?,
                    _ => write!(f, "{at}: ")?,
                }
                f.write_str(message)
            }
            E::NoNodes { at } => {
                prefix(f, at)?;
                f.write_str("the topology has no nodes (nodes = 0); it needs at least the root")
            }
            E::TooManyNodes { nodes, max, at } => {
                prefix(f, at)?;
                write!(
                    f,
                    "nodes = {nodes} is more than the {max} a topology may have"
                )
            }
            E::RootNotANode { root, nodes, at } => {
                prefix(f, at)?;
                write!(f, "root {root} is not a node: {}", node_range(*nodes))
            }
            E::NoSuchNode {
                site,
                node,
                nodes,
                at,
            } => {
                prefix(f, at)?;
                write!(
                    f,
                    "{site} names node {node}, which does not exist: {}",
                    node_range(*nodes)
                )
            }
            E::PortOutOfRange {
                site,
                node,
                port,
                at,
            } => {
                prefix(f, at)?;
                write!(
                    f,
                    "{site} names port {port} of node {node}: a c40 has ports 0 to 5"
                )
            }
            E::UnknownDeviceKind { device, kind, at } => {
                prefix(f, at)?;
                write!(
                    f,
                    "device {device} has unknown kind {kind:?} (known kinds: printer-port)"
                )
            }
            E::SelfLink {
                link,
                node,
                ports,
                at,
            } => {
                prefix(f, at)?;
                write!(
                    f,
                    "link {link} connects node {node} to itself (ports {} and {})",
                    ports[0], ports[1]
                )
            }
            E::BothOwnToken { link, a, b, at } => {
                prefix(f, at)?;
                write!(
                    f,
                    "link {link} joins {a} and {b}: both ends own the token at reset \
                     (ports 0-2 do); {WIRING}"
                )
            }
            E::NeitherOwnsToken { link, a, b, at } => {
                prefix(f, at)?;
                write!(
                    f,
                    "link {link} joins {a} and {b}: neither end owns the token at reset \
                     (ports 3-5 do not); {WIRING}"
                )
            }
            E::PortUsedTwice {
                port,
                first,
                first_line,
                second,
                at,
            } => {
                prefix(f, at)?;
                write!(
                    f,
                    "{port} is used twice: by {first}{} and by {second}",
                    line_note(first_line)
                )
            }
            E::DeviceOnLinkedPort {
                device,
                kind,
                port,
                link,
                end,
                link_line,
                at,
            } => {
                prefix(f, at)?;
                write!(
                    f,
                    "device {device} ({kind}) is on {port}, which link {link} end {end}{} \
                     already uses",
                    line_note(link_line)
                )
            }
            E::NoPrinterPort { root, at } => {
                prefix(f, at)?;
                write!(
                    f,
                    "no printer-port device: the root (node {root}) must reach the pc \
                     through a printer-port card on one of its free ports"
                )
            }
            E::PrinterPortNotOnRoot {
                device,
                port,
                root,
                at,
            } => {
                prefix(f, at)?;
                write!(
                    f,
                    "device {device} (printer-port) is on {port}, not on the root \
                     (node {root}): the pc must hang off the root"
                )
            }
            E::MultiplePrinterPorts {
                first,
                first_line,
                second,
                at,
            } => {
                prefix(f, at)?;
                write!(
                    f,
                    "more than one printer-port device: device {first}{} and device \
                     {second}; the pc has one interface card",
                    line_note(first_line)
                )
            }
            E::Unreachable { nodes, root, at } => {
                prefix(f, at)?;
                const SHOWN: usize = 16;
                let list: Vec<String> = nodes.iter().take(SHOWN).map(|n| n.to_string()).collect();
                let more = if nodes.len() > SHOWN {
                    format!(" and {} more", nodes.len() - SHOWN)
                } else {
                    String::new()
                };
                let (noun, verb) = if nodes.len() == 1 {
                    ("node", "is")
                } else {
                    ("nodes", "are")
                };
                write!(
                    f,
                    "{noun} {}{more} {verb} not reachable from the root (node {root}) over \
                     the links",
                    list.join(", ")
                )
            }
            E::BadSize {
                generator,
                size,
                reason,
            } => {
                let size: Vec<String> = size.iter().map(|s| s.to_string()).collect();
                write!(f, "{generator} {}: {reason}", size.join("x"))
            }
            E::UnknownGenerator { name } => write!(
                f,
                "no generated topology is called {name:?} (known: ppds, single, line-N, \
                 ring-N, grid-WxH-corner, grid-WxH-centre, grid-XxYxZ-corner, \
                 grid-XxYxZ-centre)"
            ),
        }
    }
}

impl std::error::Error for TopologyError {}

// ---------------------------------------------------------------------------------------
// The model
// ---------------------------------------------------------------------------------------

/// A topology as written, not yet checked. [`TopologySpec::validate`] checks it;
/// [`Topology::new`] checks it and makes a [`Topology`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopologySpec {
    /// A name for reports and traces.
    pub name: String,
    /// The number of nodes; they are numbered 0 to `nodes - 1`.
    pub nodes: usize,
    /// The root node: the one with the PC's interface card.
    pub root: NodeId,
    /// The links; a link's index in this list is its id.
    pub links: Vec<Link>,
    /// The devices; a device's index in this list is its id.
    pub devices: Vec<Device>,
}

/// Source lines of a spec read from a file, for error locations.
#[derive(Default)]
struct Lines {
    file: String,
    nodes: Option<usize>,
    root: Option<usize>,
    /// Per link, the lines of `a` and `b`.
    links: Vec<[Option<usize>; 2]>,
    /// Per device, the line of `node`.
    devices: Vec<Option<usize>>,
}

impl Lines {
    fn at(src: Option<&Lines>, line: impl FnOnce(&Lines) -> Option<usize>) -> Option<Location> {
        src.map(|s| Location {
            file: s.file.clone(),
            line: line(s),
        })
    }

    fn site_line(src: Option<&Lines>, site: Site) -> Option<usize> {
        let s = src?;
        match site {
            Site::LinkEnd { link, end } => {
                let l = s.links.get(link)?;
                match end {
                    End::A => l[0],
                    End::B => l[1],
                }
            }
            Site::Device { device } => s.devices.get(device).copied().flatten(),
        }
    }

    fn site_at(src: Option<&Lines>, site: Site) -> Option<Location> {
        Lines::at(src, |_| Lines::site_line(src, site))
    }
}

impl TopologySpec {
    /// Checks every rule of `docs/topology.md` and returns the first broken one, in this
    /// order: the node count; the root; each link in order (its ends' nodes exist, it
    /// is not a self-link, exactly one end owns the token); each device's node; ports
    /// used twice (links first, then devices, in order); the printer-port card (exactly
    /// one, on the root); every node reachable from the root.
    pub fn validate(&self) -> Result<(), TopologyError> {
        validate(self, None)
    }

    /// The spec as TOML text, checked or not (for writing deliberately bad files);
    /// [`Topology::from_toml_str`] reads a valid one back equal. Deterministic: links and
    /// devices in order, each `[[link]]` tagged with its index.
    pub fn to_toml(&self) -> String {
        let s = self;
        let mut out = String::new();
        out.push_str(&format!(
            "# {}, root {}, {}, {}. Format: docs/topology.md.\n",
            count(s.nodes, "node"),
            s.root,
            count(s.links.len(), "link"),
            count(s.devices.len(), "device"),
        ));
        out.push_str("# Ports 0-2 own the token at reset, ports 3-5 do not.\n");
        out.push_str(&format!("name = {}\n", toml_string(&s.name)));
        out.push_str(&format!("nodes = {}\nroot = {}\n", s.nodes, s.root));
        for (i, l) in s.links.iter().enumerate() {
            out.push_str(&format!(
                "\n[[link]] # {i}\na = [{}, {}]\nb = [{}, {}]\n",
                l.a.node, l.a.port, l.b.node, l.b.port
            ));
        }
        for (i, d) in s.devices.iter().enumerate() {
            out.push_str(&format!(
                "\n[[device]] # {i}\nkind = {}\nnode = {}\nport = {}\n",
                toml_string(d.kind.name()),
                d.at.node,
                d.at.port
            ));
        }
        out
    }
}

fn validate(spec: &TopologySpec, src: Option<&Lines>) -> Result<(), TopologyError> {
    use TopologyError as E;
    let n = spec.nodes;
    if n == 0 {
        return Err(E::NoNodes {
            at: Lines::at(src, |s| s.nodes),
        });
    }
    if n > MAX_NODES {
        return Err(E::TooManyNodes {
            nodes: n,
            max: MAX_NODES,
            at: Lines::at(src, |s| s.nodes),
        });
    }
    if spec.root >= n {
        return Err(E::RootNotANode {
            root: spec.root,
            nodes: n,
            at: Lines::at(src, |s| s.root),
        });
    }
    for (i, link) in spec.links.iter().enumerate() {
        for end in [End::A, End::B] {
            let np = link.end(end);
            if np.node >= n {
                let site = Site::LinkEnd { link: i, end };
                return Err(E::NoSuchNode {
                    site,
                    node: np.node,
                    nodes: n,
                    at: Lines::site_at(src, site),
                });
            }
        }
        let at = Lines::site_at(
            src,
            Site::LinkEnd {
                link: i,
                end: End::A,
            },
        );
        if link.a.node == link.b.node {
            return Err(E::SelfLink {
                link: i,
                node: link.a.node,
                ports: [link.a.port, link.b.port],
                at,
            });
        }
        match (
            link.a.port.owns_token_at_reset(),
            link.b.port.owns_token_at_reset(),
        ) {
            (true, true) => {
                return Err(E::BothOwnToken {
                    link: i,
                    a: link.a,
                    b: link.b,
                    at,
                })
            }
            (false, false) => {
                return Err(E::NeitherOwnsToken {
                    link: i,
                    a: link.a,
                    b: link.b,
                    at,
                })
            }
            _ => {}
        }
    }
    for (i, dev) in spec.devices.iter().enumerate() {
        if dev.at.node >= n {
            let site = Site::Device { device: i };
            return Err(E::NoSuchNode {
                site,
                node: dev.at.node,
                nodes: n,
                at: Lines::site_at(src, site),
            });
        }
    }
    // Ports used twice.
    let mut users: Vec<[Option<Site>; PORTS]> = vec![[None; PORTS]; n];
    let link_sites = spec.links.iter().enumerate().flat_map(|(i, l)| {
        [
            (
                Site::LinkEnd {
                    link: i,
                    end: End::A,
                },
                l.a,
            ),
            (
                Site::LinkEnd {
                    link: i,
                    end: End::B,
                },
                l.b,
            ),
        ]
    });
    let device_sites = spec
        .devices
        .iter()
        .enumerate()
        .map(|(i, d)| (Site::Device { device: i }, d.at));
    for (site, np) in link_sites.chain(device_sites) {
        let slot = &mut users[np.node][np.port.index()];
        match (*slot, site) {
            (None, _) => *slot = Some(site),
            (Some(Site::LinkEnd { link, end }), Site::Device { device }) => {
                return Err(E::DeviceOnLinkedPort {
                    device,
                    kind: spec.devices[device].kind,
                    port: np,
                    link,
                    end,
                    link_line: Lines::site_line(src, Site::LinkEnd { link, end }),
                    at: Lines::site_at(src, site),
                })
            }
            (Some(first), second) => {
                return Err(E::PortUsedTwice {
                    port: np,
                    first,
                    first_line: Lines::site_line(src, first),
                    second,
                    at: Lines::site_at(src, second),
                })
            }
        }
    }
    // The printer-port card.
    let cards: Vec<usize> = spec
        .devices
        .iter()
        .enumerate()
        .filter(|(_, d)| d.kind == DeviceKind::PrinterPort)
        .map(|(i, _)| i)
        .collect();
    match cards.as_slice() {
        [] => {
            return Err(E::NoPrinterPort {
                root: spec.root,
                at: Lines::at(src, |s| s.root),
            })
        }
        [one] => {
            let at = spec.devices[*one].at;
            if at.node != spec.root {
                return Err(E::PrinterPortNotOnRoot {
                    device: *one,
                    port: at,
                    root: spec.root,
                    at: Lines::site_at(src, Site::Device { device: *one }),
                });
            }
        }
        [first, second, ..] => {
            return Err(E::MultiplePrinterPorts {
                first: *first,
                first_line: Lines::site_line(src, Site::Device { device: *first }),
                second: *second,
                at: Lines::site_at(src, Site::Device { device: *second }),
            })
        }
    }
    // Reachability.
    let adjacency = adjacency(n, &spec.links);
    let dist = bfs(&adjacency, spec.root);
    let unreachable: Vec<NodeId> = (0..n).filter(|&i| dist[i] == UNREACHED).collect();
    if !unreachable.is_empty() {
        return Err(E::Unreachable {
            nodes: unreachable,
            root: spec.root,
            at: Lines::at(src, |_| None),
        });
    }
    Ok(())
}

/// Per node, the node each port leads to over a link (devices are not nodes).
fn adjacency(n: usize, links: &[Link]) -> Vec<[Option<NodeId>; PORTS]> {
    let mut adj = vec![[None; PORTS]; n];
    for l in links {
        if l.a.node < n && l.b.node < n {
            adj[l.a.node][l.a.port.index()] = Some(l.b.node);
            adj[l.b.node][l.b.port.index()] = Some(l.a.node);
        }
    }
    adj
}

const UNREACHED: u16 = u16::MAX;

/// Hop counts from `from` to every node (UNREACHED where there is no path).
fn bfs(adj: &[[Option<NodeId>; PORTS]], from: NodeId) -> Vec<u16> {
    let mut dist = vec![UNREACHED; adj.len()];
    let mut queue = VecDeque::new();
    if from < adj.len() {
        dist[from] = 0;
        queue.push_back(from);
    }
    while let Some(u) = queue.pop_front() {
        for v in adj[u].iter().flatten() {
            if dist[*v] == UNREACHED {
                dist[*v] = dist[u].saturating_add(1);
                queue.push_back(*v);
            }
        }
    }
    dist
}

/// A checked topology: every rule of [`TopologySpec::validate`] holds.
///
/// Two topologies are equal when their specs are (name, nodes, root, links and devices,
/// in order).
#[derive(Clone, Debug)]
pub struct Topology {
    spec: TopologySpec,
    peers: Vec<[Option<Peer>; PORTS]>,
    card: usize,
}

impl PartialEq for Topology {
    fn eq(&self, other: &Topology) -> bool {
        self.spec == other.spec
    }
}

impl Eq for Topology {}

impl Topology {
    /// Checks `spec` ([`TopologySpec::validate`]) and makes a topology of it.
    pub fn new(spec: TopologySpec) -> Result<Topology, TopologyError> {
        spec.validate()?;
        Ok(Topology::from_valid(spec))
    }

    /// Makes a topology of a spec that has passed validation.
    fn from_valid(spec: TopologySpec) -> Topology {
        let mut peers = vec![[None; PORTS]; spec.nodes];
        for (i, l) in spec.links.iter().enumerate() {
            peers[l.a.node][l.a.port.index()] = Some(Peer::Link { link: i, to: l.b });
            peers[l.b.node][l.b.port.index()] = Some(Peer::Link { link: i, to: l.a });
        }
        for (i, d) in spec.devices.iter().enumerate() {
            peers[d.at.node][d.at.port.index()] = Some(Peer::Device {
                device: i,
                kind: d.kind,
            });
        }
        let card = spec
            .devices
            .iter()
            .position(|d| d.kind == DeviceKind::PrinterPort)
            .unwrap_or(0);
        Topology { spec, peers, card }
    }

    /// Reads a topology from TOML text. `file` names the text in error messages.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Topology, TopologyError> {
        let (spec, lines) = parse(text, file)?;
        validate(&spec, Some(&lines))?;
        Ok(Topology::from_valid(spec))
    }

    /// Reads a topology from a TOML file (at most [`MAX_FILE_BYTES`]).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Topology, TopologyError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = crate::input::read_bounded_text(path, MAX_FILE_BYTES).map_err(|e| {
            TopologyError::Io {
                file: file.clone(),
                message: e.to_string(),
            }
        })?;
        Topology::from_toml_str(&text, &file)
    }

    /// The topology as TOML text that [`Topology::from_toml_str`] reads back equal.
    /// Deterministic: links and devices in order, each `[[link]]` tagged with its index.
    pub fn to_toml(&self) -> String {
        self.spec.to_toml()
    }

    /// The name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// The number of nodes (numbered 0 to `node_count() - 1`).
    pub fn node_count(&self) -> usize {
        self.spec.nodes
    }

    /// The root node, which has the PC's interface card.
    pub fn root(&self) -> NodeId {
        self.spec.root
    }

    /// The links; a link's index is its id ([`Peer::Link::link`]).
    pub fn links(&self) -> &[Link] {
        &self.spec.links
    }

    /// The devices; a device's index is its id ([`Peer::Device::device`]).
    pub fn devices(&self) -> &[Device] {
        &self.spec.devices
    }

    /// The spec this topology was made from.
    pub fn spec(&self) -> &TopologySpec {
        &self.spec
    }

    /// The spec, to change and check again with [`Topology::new`].
    pub fn into_spec(self) -> TopologySpec {
        self.spec
    }

    /// What `port` of `node` is wired to; `None` if nothing is (or `node` is not a
    /// node).
    pub fn port_of(&self, node: NodeId, port: Port) -> Option<Peer> {
        self.peers.get(node)?[port.index()]
    }

    /// What each of `node`'s six ports is wired to; `None` if `node` is not a node.
    pub fn ports_of(&self, node: NodeId) -> Option<&[Option<Peer>; PORTS]> {
        self.peers.get(node)
    }

    /// The port of the root that the PC's printer-port card is on.
    pub fn printer_port(&self) -> NodePort {
        match self.spec.devices.get(self.card) {
            Some(d) => d.at,
            // Unreachable for a valid topology; kept total rather than panicking.
            None => NodePort::new(self.spec.root, Port(3)),
        }
    }

    /// The printer-port card's device index.
    pub fn printer_port_device(&self) -> usize {
        self.card
    }

    /// The forwarding table (computed now: O(nodes × (nodes + links))).
    pub fn routes(&self) -> Routes {
        Routes::new(self)
    }
}

/// "1 node", "2 nodes".
fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// A TOML basic string.
fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => {
                out.push_str(&format!("\\u{:04X}", c as u32))
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

// ---------------------------------------------------------------------------------------
// Reading TOML
// ---------------------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    name: String,
    nodes: Spanned<i64>,
    root: Spanned<i64>,
    #[serde(default)]
    link: Vec<RawLink>,
    #[serde(default)]
    device: Vec<RawDevice>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLink {
    a: Spanned<Vec<Spanned<i64>>>,
    b: Spanned<Vec<Spanned<i64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDevice {
    kind: Spanned<String>,
    node: Spanned<i64>,
    port: Spanned<i64>,
}

/// 1-based line and column (in characters) of byte `offset` of `text`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let bytes = text.as_bytes();
    let offset = offset.min(bytes.len());
    let before = &bytes[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |p| p + 1);
    let col = match text.get(start..offset) {
        Some(s) => s.chars().count() + 1,
        None => offset - start + 1,
    };
    (line, col)
}

struct Reader<'a> {
    text: &'a str,
    file: &'a str,
}

impl Reader<'_> {
    fn line<T>(&self, s: &Spanned<T>) -> usize {
        line_col(self.text, s.span().start).0
    }

    fn parse_error<T>(&self, s: &Spanned<T>, message: String) -> TopologyError {
        let (line, col) = line_col(self.text, s.span().start);
        TopologyError::Parse {
            at: Location {
                file: self.file.to_string(),
                line: Some(line),
            },
            column: Some(col),
            message,
        }
    }

    fn location<T>(&self, s: &Spanned<T>) -> Option<Location> {
        Some(Location {
            file: self.file.to_string(),
            line: Some(self.line(s)),
        })
    }

    /// A non-negative integer, or a parse error naming `what`.
    fn unsigned(&self, v: &Spanned<i64>, what: &str) -> Result<u64, TopologyError> {
        u64::try_from(*v.get_ref()).map_err(|_| {
            self.parse_error(
                v,
                format!(
                    "{what} is {}: it must be a non-negative integer",
                    v.get_ref()
                ),
            )
        })
    }

    fn node(&self, v: &Spanned<i64>, what: &str) -> Result<NodeId, TopologyError> {
        let n = self.unsigned(v, what)?;
        Ok(usize::try_from(n).unwrap_or(usize::MAX))
    }

    fn port(
        &self,
        v: &Spanned<i64>,
        what: &str,
        site: Site,
        node: NodeId,
    ) -> Result<Port, TopologyError> {
        let p = self.unsigned(v, what)?;
        u8::try_from(p)
            .ok()
            .and_then(Port::new)
            .ok_or_else(|| TopologyError::PortOutOfRange {
                site,
                node,
                port: p,
                at: self.location(v),
            })
    }

    fn end(
        &self,
        v: &Spanned<Vec<Spanned<i64>>>,
        link: usize,
        end: End,
    ) -> Result<NodePort, TopologyError> {
        let site = Site::LinkEnd { link, end };
        match v.get_ref().as_slice() {
            [node, port] => {
                let node_id = self.node(node, &format!("{site}'s node"))?;
                let port = self.port(port, &format!("{site}'s port"), site, node_id)?;
                Ok(NodePort::new(node_id, port))
            }
            other => Err(self.parse_error(
                v,
                format!(
                    "{site} must be [node, port], two integers; it has {} value{}",
                    other.len(),
                    if other.len() == 1 { "" } else { "s" }
                ),
            )),
        }
    }
}

fn parse(text: &str, file: &str) -> Result<(TopologySpec, Lines), TopologyError> {
    let raw: RawFile = toml::from_str(text).map_err(|e| {
        let (line, column) = match e.span() {
            Some(span) => {
                let (l, c) = line_col(text, span.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        TopologyError::Parse {
            at: Location {
                file: file.to_string(),
                line,
            },
            column,
            message: e.message().trim_end().to_string(),
        }
    })?;
    let r = Reader { text, file };
    let nodes = r.unsigned(&raw.nodes, "nodes")?;
    let root = r.node(&raw.root, "root")?;
    let mut lines = Lines {
        file: file.to_string(),
        nodes: Some(r.line(&raw.nodes)),
        root: Some(r.line(&raw.root)),
        ..Lines::default()
    };
    let mut links = Vec::with_capacity(raw.link.len());
    for (i, l) in raw.link.iter().enumerate() {
        let a = r.end(&l.a, i, End::A)?;
        let b = r.end(&l.b, i, End::B)?;
        links.push(Link::new(a, b));
        lines.links.push([Some(r.line(&l.a)), Some(r.line(&l.b))]);
    }
    let mut devices = Vec::with_capacity(raw.device.len());
    for (i, d) in raw.device.iter().enumerate() {
        let site = Site::Device { device: i };
        let kind = DeviceKind::from_name(d.kind.get_ref()).ok_or_else(|| {
            TopologyError::UnknownDeviceKind {
                device: i,
                kind: d.kind.get_ref().clone(),
                at: r.location(&d.kind),
            }
        })?;
        let node = r.node(&d.node, &format!("{site}'s node"))?;
        let port = r.port(&d.port, &format!("{site}'s port"), site, node)?;
        devices.push(Device {
            kind,
            at: NodePort::new(node, port),
        });
        lines.devices.push(Some(r.line(&d.node)));
    }
    let spec = TopologySpec {
        name: raw.name,
        nodes: usize::try_from(nodes).unwrap_or(usize::MAX),
        root,
        links,
        devices,
    };
    Ok((spec, lines))
}

// ---------------------------------------------------------------------------------------
// Routing
// ---------------------------------------------------------------------------------------

const NO_PORT: u8 = u8::MAX;

/// One step of a route: leave by `port`, arrive at `node`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Hop {
    /// The port to send on.
    pub port: Port,
    /// The node that receives.
    pub node: NodeId,
}

/// The forwarding table of a topology: for every node and destination, the port to send
/// a message on (thesis §4.4.1: a node forwards each message not addressed to it).
///
/// Routes are shortest paths (BFS over the links); where several first hops are equally
/// short, the lowest port number wins. On a generated grid with every mesh link (+x, +y,
/// +z on ports 0, 1, 2 and −x, −y, −z on 3, 4, 5) a route therefore uses its ports in
/// non-decreasing order: the fixed direction order +x, +y, +z, −x, −y, −z (not x-y-z
/// dimension order: a route going −x and +y takes +y first). The PC is
/// reached through the root: the root sends on its printer-port card, every other node
/// towards the root. All lookups are total: a node id out of range gives `None`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Routes {
    nodes: usize,
    root: NodeId,
    pc_port: Port,
    /// `next[from * nodes + to]`: the port number, or NO_PORT when from == to.
    next: Vec<u8>,
    /// `hops[from * nodes + to]`.
    hops: Vec<u16>,
    adjacency: Vec<[Option<NodeId>; PORTS]>,
}

impl Routes {
    /// The table for `topology`.
    pub fn new(topology: &Topology) -> Routes {
        let n = topology.node_count();
        let adjacency = adjacency(n, topology.links());
        let mut next = vec![NO_PORT; n * n];
        let mut hops = vec![UNREACHED; n * n];
        for to in 0..n {
            // Distances to `to` equal distances from it: links are two-way.
            let dist = bfs(&adjacency, to);
            for from in 0..n {
                hops[from * n + to] = dist[from];
                if from == to || dist[from] == UNREACHED {
                    continue;
                }
                let best = Port::ALL.into_iter().find(|p| {
                    adjacency[from][p.index()]
                        .is_some_and(|m| dist[m].saturating_add(1) == dist[from])
                });
                if let Some(p) = best {
                    next[from * n + to] = p.number();
                }
            }
        }
        Routes {
            nodes: n,
            root: topology.root(),
            pc_port: topology.printer_port().port,
            next,
            hops,
            adjacency,
        }
    }

    /// The number of nodes.
    pub fn node_count(&self) -> usize {
        self.nodes
    }

    fn index(&self, from: NodeId, to: NodeId) -> Option<usize> {
        (from < self.nodes && to < self.nodes).then(|| from * self.nodes + to)
    }

    /// The port `from` sends a message for `to` on; `None` when `from == to` (the
    /// message is delivered) or either id is not a node.
    pub fn next_port(&self, from: NodeId, to: NodeId) -> Option<Port> {
        Port::new(self.next[self.index(from, to)?])
    }

    /// The port and the neighbour a message from `from` for `to` goes to next.
    pub fn next_hop(&self, from: NodeId, to: NodeId) -> Option<Hop> {
        let port = self.next_port(from, to)?;
        let node = self.adjacency[from][port.index()]?;
        Some(Hop { port, node })
    }

    /// Links a message from `from` to `to` crosses (0 when `from == to`).
    pub fn hops(&self, from: NodeId, to: NodeId) -> Option<u32> {
        let h = self.hops[self.index(from, to)?];
        (h != UNREACHED).then_some(u32::from(h))
    }

    /// The nodes a message from `from` to `to` visits, both included.
    pub fn path(&self, from: NodeId, to: NodeId) -> Option<Vec<NodeId>> {
        let mut path = vec![from];
        let mut at = from;
        let limit = self.hops(from, to)?;
        for _ in 0..limit {
            at = self.next_hop(at, to)?.node;
            path.push(at);
        }
        (at == to).then_some(path)
    }

    /// The port `from` sends a message for the PC on: the printer-port card's port on
    /// the root, otherwise the next port towards the root.
    pub fn next_port_to_pc(&self, from: NodeId) -> Option<Port> {
        if from == self.root {
            Some(self.pc_port)
        } else {
            self.next_port(from, self.root)
        }
    }

    /// Links a message from `from` to the PC crosses, counting the printer-port link.
    pub fn hops_to_pc(&self, from: NodeId) -> Option<u32> {
        Some(self.hops(from, self.root)? + 1)
    }

    /// The table `next_port[node][destination]` (`None` on the diagonal).
    pub fn table(&self) -> Vec<Vec<Option<Port>>> {
        (0..self.nodes)
            .map(|from| (0..self.nodes).map(|to| self.next_port(from, to)).collect())
            .collect()
    }

    /// The longest route, in links (the network's diameter).
    pub fn diameter(&self) -> u32 {
        self.hops
            .iter()
            .filter(|&&h| h != UNREACHED)
            .map(|&h| u32::from(h))
            .max()
            .unwrap_or(0)
    }
}

// ---------------------------------------------------------------------------------------
// Generators
// ---------------------------------------------------------------------------------------

fn np(node: NodeId, port: u8) -> NodePort {
    NodePort::new(node, Port(port % PORTS as u8))
}

/// The default PPDS board (facts §8, UNCONFIRMED): four nodes fully connected, root 0,
/// the PC's printer-port card on node 0 port 3. Links, in order: node 0 p0 ↔ node 1 p3,
/// node 0 p1 ↔ node 2 p4, node 0 p2 ↔ node 3 p5, node 1 p1 ↔ node 2 p3, node 1 p2 ↔
/// node 3 p4, node 2 p2 ↔ node 3 p3 (end `a` owns the token at reset).
pub fn ppds() -> Topology {
    let links = [
        ((0, 0), (1, 3)),
        ((0, 1), (2, 4)),
        ((0, 2), (3, 5)),
        ((1, 1), (2, 3)),
        ((1, 2), (3, 4)),
        ((2, 2), (3, 3)),
    ]
    .into_iter()
    .map(|((an, ap), (bn, bp))| Link::new(np(an, ap), np(bn, bp)))
    .collect();
    Topology::from_valid(TopologySpec {
        name: "ppds".to_string(),
        nodes: 4,
        root: 0,
        links,
        devices: vec![Device {
            kind: DeviceKind::PrinterPort,
            at: np(0, 3),
        }],
    })
}

/// Where a generated grid's root is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RootAt {
    /// The corner at the origin: node 0.
    Corner,
    /// The centre: coordinates `((x − 1) / 2, (y − 1) / 2, (z − 1) / 2)`, rounded down,
    /// so an even side takes the middle nearer the origin.
    Centre,
}

impl RootAt {
    /// `"corner"` or `"centre"`, as in generated names.
    pub const fn name(self) -> &'static str {
        match self {
            RootAt::Corner => "corner",
            RootAt::Centre => "centre",
        }
    }
}

/// The shape of a generated grid and its node numbering: node id = x + X·(y + Y·z)
/// (x fastest, then y, then z).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct GridShape {
    /// Nodes along x.
    pub x: usize,
    /// Nodes along y.
    pub y: usize,
    /// Nodes along z (1 for a 2-D grid).
    pub z: usize,
}

impl GridShape {
    /// The number of nodes, if it fits in `usize`.
    pub fn node_count(&self) -> Option<usize> {
        self.x.checked_mul(self.y)?.checked_mul(self.z)
    }

    /// The node at coordinates `c`, if inside the grid.
    pub fn node(&self, c: [usize; 3]) -> Option<NodeId> {
        if c[0] < self.x && c[1] < self.y && c[2] < self.z {
            // Checked: a shape too large for usize has no ids, rather than a panic.
            self.y
                .checked_mul(c[2])?
                .checked_add(c[1])?
                .checked_mul(self.x)?
                .checked_add(c[0])
        } else {
            None
        }
    }

    /// The coordinates of `node`, if it is in the grid.
    pub fn coords(&self, node: NodeId) -> Option<[usize; 3]> {
        if node >= self.node_count()? {
            return None;
        }
        Some([
            node % self.x,
            (node / self.x) % self.y,
            node / (self.x * self.y),
        ])
    }

    /// The root's coordinates for `at`.
    pub fn root_coords(&self, at: RootAt) -> [usize; 3] {
        match at {
            RootAt::Corner => [0, 0, 0],
            RootAt::Centre => [
                self.x.saturating_sub(1) / 2,
                self.y.saturating_sub(1) / 2,
                self.z.saturating_sub(1) / 2,
            ],
        }
    }

    /// The Manhattan distance between two nodes, if both are in the grid.
    pub fn manhattan(&self, a: NodeId, b: NodeId) -> Option<usize> {
        let (a, b) = (self.coords(a)?, self.coords(b)?);
        Some((0..3).map(|i| a[i].abs_diff(b[i])).sum())
    }
}

/// The root's port for the PC's card in a generated topology: the lowest free port of
/// 3, 4, 5 (so the root's side is an input at reset and the card holds the token, as on
/// the PPDS), else the lowest free port of 0, 1, 2.
fn free_card_port(links: &[Link], root: NodeId) -> Option<Port> {
    let used = |p: Port| {
        links
            .iter()
            .any(|l| l.a == NodePort::new(root, p) || l.b == NodePort::new(root, p))
    };
    [3u8, 4, 5, 0, 1, 2]
        .into_iter()
        .map(Port)
        .find(|&p| !used(p))
}

/// Attaches the printer-port card to the root; if all six root ports are used, drops
/// the link on root port 3 first (on a grid, the root's −x link).
fn with_card(name: String, nodes: usize, root: NodeId, mut links: Vec<Link>) -> TopologySpec {
    let port = match free_card_port(&links, root) {
        Some(p) => p,
        None => {
            let on3 = NodePort::new(root, Port(3));
            links.retain(|l| l.a != on3 && l.b != on3);
            Port(3)
        }
    };
    TopologySpec {
        name,
        nodes,
        root,
        links,
        devices: vec![Device {
            kind: DeviceKind::PrinterPort,
            at: NodePort::new(root, port),
        }],
    }
}

fn grid(
    generator: &'static str,
    name: String,
    shape: GridShape,
    root_at: RootAt,
) -> Result<Topology, TopologyError> {
    let size = || {
        if generator == "grid2d" {
            vec![shape.x, shape.y]
        } else {
            vec![shape.x, shape.y, shape.z]
        }
    };
    if shape.x == 0 || shape.y == 0 || shape.z == 0 {
        return Err(TopologyError::BadSize {
            generator,
            size: size(),
            reason: "every side must be at least 1",
        });
    }
    let n = match shape.node_count() {
        Some(n) if n <= MAX_NODES => n,
        _ => {
            return Err(TopologyError::BadSize {
                generator,
                size: size(),
                reason: "more nodes than MAX_NODES (4096)",
            })
        }
    };
    let root = shape.node(shape.root_coords(root_at)).unwrap_or(0);
    let mut links = Vec::new();
    for node in 0..n {
        let c = shape.coords(node).unwrap_or([0; 3]);
        for (dim, port) in [(0usize, 0u8), (1, 1), (2, 2)] {
            let mut d = c;
            d[dim] += 1;
            if let Some(m) = shape.node(d) {
                links.push(Link::new(np(node, port), np(m, port + 3)));
            }
        }
    }
    Topology::new(with_card(name, n, root, links))
}

/// A w×h 2-D grid (a mesh, no wrap-around): node id = x + w·y; +x joins port 0 to the
/// neighbour's port 3, +y port 1 to port 4 (ports 2 and 5 stay free). Links are listed
/// node by node in id order, +x before +y. The card goes on the root's lowest free port
/// of 3, 4, 5 (port 3 at the corner, port 5 at an inner centre). Name
/// `grid-{w}x{h}-{corner|centre}`.
pub fn grid2d(w: usize, h: usize, root: RootAt) -> Result<Topology, TopologyError> {
    let name = format!("grid-{w}x{h}-{}", root.name());
    grid("grid2d", name, GridShape { x: w, y: h, z: 1 }, root)
}

/// An x×y×z 3-D grid (a mesh, no wrap-around): node id = x + X·(y + Y·z); +x joins
/// port 0 to the neighbour's port 3, +y port 1 to port 4, +z port 2 to port 5. Links are
/// listed node by node in id order, +x, +y, +z. The card goes on the root's lowest free
/// port of 3, 4, 5, else of 0, 1, 2. A root with all six ports used (the centre when
/// every side is at least 3) loses its −x link (root port 3 ↔ port 0 of the node at
/// x − 1) and the card takes port 3; that grid has one link fewer than the full mesh.
/// Name `grid-{x}x{y}x{z}-{corner|centre}`.
pub fn grid3d(x: usize, y: usize, z: usize, root: RootAt) -> Result<Topology, TopologyError> {
    let name = format!("grid-{x}x{y}x{z}-{}", root.name());
    grid("grid3d", name, GridShape { x, y, z }, root)
}

/// A line of `n` nodes, root at node 0: node i port 0 ↔ node i+1 port 3; the card on
/// node 0 port 3. Name `line-{n}`.
pub fn line(n: usize) -> Result<Topology, TopologyError> {
    if n == 0 || n > MAX_NODES {
        return Err(TopologyError::BadSize {
            generator: "line",
            size: vec![n],
            reason: "a line has 1 to 4096 nodes",
        });
    }
    let shape = GridShape { x: n, y: 1, z: 1 };
    grid("line", format!("line-{n}"), shape, RootAt::Corner)
}

/// A ring of `n ≥ 2` nodes, root at node 0: node i port 0 ↔ node (i+1) mod n port 3
/// (for n = 2, two parallel links); the card on node 0 port 4. Name `ring-{n}`.
pub fn ring(n: usize) -> Result<Topology, TopologyError> {
    if !(2..=MAX_NODES).contains(&n) {
        return Err(TopologyError::BadSize {
            generator: "ring",
            size: vec![n],
            reason: "a ring has 2 to 4096 nodes",
        });
    }
    let links = (0..n)
        .map(|i| Link::new(np(i, 0), np((i + 1) % n, 3)))
        .collect();
    Topology::new(with_card(format!("ring-{n}"), n, 0, links))
}

/// One node, no links, the card on port 3. Name `single`.
pub fn single() -> Topology {
    Topology::from_valid(with_card("single".to_string(), 1, 0, Vec::new()))
}

/// The generated topology called `name`: `ppds`, `single`, `line-N`, `ring-N`,
/// `grid-WxH-corner`, `grid-WxH-centre`, `grid-XxYxZ-corner`, `grid-XxYxZ-centre` (the
/// names the generators give their results).
pub fn generate(name: &str) -> Result<Topology, TopologyError> {
    let unknown = || TopologyError::UnknownGenerator {
        name: name.to_string(),
    };
    let number = |s: &str| -> Result<usize, TopologyError> {
        if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
            return Err(unknown());
        }
        s.parse().map_err(|_| unknown())
    };
    match name {
        "ppds" => return Ok(ppds()),
        "single" => return Ok(single()),
        _ => {}
    }
    if let Some(n) = name.strip_prefix("line-") {
        return line(number(n)?);
    }
    if let Some(n) = name.strip_prefix("ring-") {
        return ring(number(n)?);
    }
    let rest = name.strip_prefix("grid-").ok_or_else(unknown)?;
    let (size, at) = rest.rsplit_once('-').ok_or_else(unknown)?;
    let at = match at {
        "corner" => RootAt::Corner,
        "centre" => RootAt::Centre,
        _ => return Err(unknown()),
    };
    let sides = size.split('x').map(number).collect::<Result<Vec<_>, _>>()?;
    match sides.as_slice() {
        [w, h] => grid2d(*w, *h, at),
        [x, y, z] => grid3d(*x, *y, *z, at),
        _ => Err(unknown()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ppds_validates_and_matches_the_facts() {
        let t = ppds();
        t.spec().validate().unwrap();
        assert_eq!(t.links().len(), 6);
        assert_eq!(t.printer_port(), np(0, 3));
        assert_eq!(
            t.port_of(0, Port(1)),
            Some(Peer::Link {
                link: 1,
                to: np(2, 4)
            })
        );
        assert_eq!(
            t.port_of(0, Port(3)),
            Some(Peer::Device {
                device: 0,
                kind: DeviceKind::PrinterPort
            })
        );
        assert_eq!(t.port_of(0, Port(4)), None);
        assert_eq!(t.port_of(9, Port(0)), None);
    }

    #[test]
    fn single_validates() {
        single().spec().validate().unwrap();
        let r = single().routes();
        assert_eq!(r.next_port_to_pc(0), Some(Port(3)));
        assert_eq!(r.hops_to_pc(0), Some(1));
        assert_eq!(r.next_port(0, 0), None);
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("ab\ncd", 99), (2, 3));
        assert_eq!(line_col("é\nx", 1), (1, 2)); // inside a character
    }

    #[test]
    fn toml_string_escapes() {
        assert_eq!(toml_string("a\"b\\c\n\u{1}"), "\"a\\\"b\\\\c\\n\\u0001\"");
    }

    #[test]
    fn huge_grid_shapes_do_not_overflow() {
        let s = GridShape {
            x: usize::MAX,
            y: usize::MAX,
            z: 2,
        };
        assert_eq!(s.node_count(), None);
        assert_eq!(s.node([0, 0, 1]), None);
        assert_eq!(s.coords(5), None);
        assert_eq!(s.manhattan(0, 1), None);
    }

    #[test]
    fn ports() {
        assert!(Port::new(6).is_none());
        assert_eq!(Port(1).partner(), Port(4));
        assert_eq!(Port(4).partner(), Port(1));
        assert!(Port(2).owns_token_at_reset() && !Port(3).owns_token_at_reset());
    }

    #[test]
    fn centre_of_3x3x3_drops_the_roots_minus_x_link() {
        let t = grid3d(3, 3, 3, RootAt::Centre).unwrap();
        assert_eq!(t.root(), 13);
        assert_eq!(t.links().len(), 54 - 1);
        assert_eq!(t.printer_port(), np(13, 3));
        assert_eq!(t.port_of(12, Port(0)), None);
    }

    #[test]
    fn generate_knows_the_generated_names() {
        for t in [
            ppds(),
            single(),
            line(3).unwrap(),
            ring(5).unwrap(),
            grid2d(4, 3, RootAt::Centre).unwrap(),
            grid3d(2, 3, 4, RootAt::Corner).unwrap(),
        ] {
            assert_eq!(generate(t.name()).unwrap(), t);
        }
        for bad in [
            "",
            "grid-3x3",
            "grid-3x-corner",
            "ring-+3",
            "grid-1x1x1x1-corner",
        ] {
            assert!(matches!(
                generate(bad),
                Err(TopologyError::UnknownGenerator { .. })
            ));
        }
    }
}
