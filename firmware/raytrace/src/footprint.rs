//! How many words a scene will take, computed without a machine.
//!
//! Pure integer functions, for the PC side to refuse a scene that does not fit a
//! node's memory before rendering (issue 5, item 5: "a scene that does not fit fails
//! before rendering with a message that names the node, the words needed and the words
//! available"). The figures are exact: the hierarchy build's composite count depends
//! only on the number of objects (MTV's median split halves counts, whatever the
//! geometry), and the tests check every figure against what the arena hands out.

use crate::layout::{self, BUNCHING_FACTOR};

/// The size class of one object, for [`footprint`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShapeSize {
    /// A sphere.
    Sphere,
    /// A cone or cylinder.
    Cone,
    /// A polygon with this many vertices.
    Polygon {
        /// Vertex count.
        vertices: u32,
    },
    /// A triangle patch.
    Patch,
}

/// Words one object record takes with `w` words per scalar.
pub const fn object_words(shape: ShapeSize, w: u32) -> u64 {
    match shape {
        ShapeSize::Sphere => layout::sphere::words(w) as u64,
        ShapeSize::Cone => layout::cone::words(w) as u64,
        ShapeSize::Polygon { vertices } => layout::polygon::words(w, vertices),
        ShapeSize::Patch => layout::patch::words(w) as u64,
    }
}

/// Number of composites MTV's `SortAndSplit` makes from one level of `c` entries: a
/// range of at most `BUNCHINGFACTOR` becomes one composite, a larger one is split at
/// `(first + last)/2` into `⌊c/2⌋` and `⌈c/2⌉`. The two halves differ by at most one,
/// so each depth of the recursion has at most two distinct sizes; counting them keeps
/// this O(log c).
pub const fn composites_for(c: u64) -> u64 {
    let bf = BUNCHING_FACTOR as u64;
    // Ranges at the current depth: `na` of size `a` and `nb` of size `a + 1`. The
    // children of both sizes are of size ⌊a/2⌋ or ⌊a/2⌋ + 1.
    let (mut a, mut na, mut nb) = (c, 1u64, 0u64);
    let mut leaves = 0u64;
    while na + nb > 0 {
        let q = a / 2;
        let (mut cq, mut cq1) = (0u64, 0u64);
        let sizes = [(a, na), (a + 1, nb)];
        let mut k = 0;
        while k < 2 {
            let (s, n) = sizes[k];
            k += 1;
            if n == 0 {
                continue;
            }
            if s <= bf {
                leaves += n;
                continue;
            }
            let lo = s / 2;
            let hi = s - lo;
            if lo == q {
                cq += n
            } else {
                cq1 += n
            }
            if hi == q {
                cq += n
            } else {
                cq1 += n
            }
        }
        a = q;
        na = cq;
        nb = cq1;
    }
    leaves
}

/// The hierarchy over `n` objects: `(composites, words)` with `w` words per scalar.
///
/// Level by level, as MTV's `BuildBoundingSlabs`: the `n` objects are grouped into
/// composites, then those composites, and so on until one composite holds the level (an
/// empty scene still gets one composite with no children). Each composite takes a
/// header and one link word per child, and the children of one level are the entries
/// of that level, so a level of `c` entries making `g` composites takes
/// `g·header + c` words.
pub const fn hierarchy_words(n: u64, w: u32) -> (u64, u64) {
    let header = layout::obj::header(w) as u64;
    let mut c = n;
    let mut composites = 0u64;
    let mut words = 0u64;
    loop {
        let g = composites_for(c);
        composites += g;
        words += g * header + c;
        if c <= BUNCHING_FACTOR as u64 {
            return (composites, words);
        }
        c = g;
    }
}

/// Scratch words the hierarchy build over `n` objects takes while it runs (given back
/// afterwards): the work array of entries (the objects, then every composite as it is
/// made: MTV's `Prims[]`) and a merge buffer for the stable sort.
pub const fn build_scratch_words(n: u64, w: u32) -> u64 {
    let (composites, _) = hierarchy_words(n, w);
    (n + composites) + if n > 0 { n } else { 1 }
}

/// What a set of objects and a hierarchy over them take in a node's memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Footprint {
    /// Objects counted.
    pub objects: u64,
    /// Words of the object records.
    pub object_words: u64,
    /// Composites of the hierarchy.
    pub composites: u64,
    /// Words of the composites.
    pub hierarchy_words: u64,
    /// Scratch words the build needs on top, at its peak.
    pub build_scratch_words: u64,
}

impl Footprint {
    /// Words that stay allocated: object records and hierarchy (what a node's
    /// "permanent memory" block is, and what a remote node receives).
    pub const fn permanent(&self) -> u64 {
        self.object_words + self.hierarchy_words
    }

    /// Words the arena must have free before the objects are stored, for the build to
    /// succeed: the permanent words plus the build's scratch.
    pub const fn peak(&self) -> u64 {
        self.permanent() + self.build_scratch_words
    }
}

/// The footprint of `shapes` and the hierarchy over them, with `w` words per scalar
/// (`Scalar::WORDS`).
pub fn footprint(shapes: impl IntoIterator<Item = ShapeSize>, w: u32) -> Footprint {
    let mut f = Footprint::default();
    for s in shapes {
        f.objects += 1;
        f.object_words += object_words(s, w);
    }
    let (composites, words) = hierarchy_words(f.objects, w);
    f.composites = composites;
    f.hierarchy_words = words;
    f.build_scratch_words = build_scratch_words(f.objects, w);
    f
}

/// Words of the scene record, the view, `lights` light records, `surfaces` surface
/// records and the shadow cache (`lights × max_level` words), as
/// [`Scene::create`](crate::scene::Scene::create) allocates them.
pub const fn scene_words(lights: u32, surfaces: u32, max_level: u32, w: u32) -> u64 {
    layout::scene::words(w) as u64
        + layout::view::words(w) as u64
        + lights as u64 * layout::light::words(w) as u64
        + surfaces as u64 * layout::surface::words(w) as u64
        + lights as u64 * max_level as u64
}
