//! Record layouts in emulated memory: word offsets and typed views.
//!
//! Every record is a run of 32-bit words. Integers (kinds, ids, counts, links) take one
//! word; a scalar takes [`Scalar::WORDS`] words (`W` below: 1 for the C40 single format
//! and `f32`, 2 for `f64`), stored with [`Scalar::to_words`] — so the same layout holds
//! C40 singles (STF truncates the 40-bit register), IEEE singles or doubles. Offsets
//! are functions of `W`; the tables in `docs/raytrace-firmware.md` list them.
//!
//! Links between records are **word offsets from the base of the arena** the records
//! were built in, never absolute addresses: a node's permanent memory copied to another
//! node's memory at a different address (the thesis's virtual memory, §4.4.2) is a
//! valid hierarchy there without relocation.
//!
//! The typed views ([`ObjectHeader`], [`SphereData`], …) load or store a whole record;
//! the traversal and the primitive tests read single fields through the offset
//! functions, as MTV's C reads `obj->o_dmin[i]`, so that they pay for the words they
//! use and no others.

use crate::vec::Vec3;
use c40::memmap::Addr;
use c40::{Machine, Scalar};

/// MTV's `NSLABS`: three axis-aligned slabs (x, y, z) per bounding volume. MTV tabulates
/// six slab normals but uses only the first three (anchors §1.3).
pub const NSLABS: usize = 3;

/// MTV's `BUNCHINGFACTOR`: at most this many children per composite (anchors §1.3).
pub const BUNCHING_FACTOR: u32 = 4;

/// The kind word of an object record, with MTV's `o_type` codes (`defs.h`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// `T_COMPOSITE`: an interior node of the hierarchy.
    Composite = 0,
    /// `T_SPHERE`.
    Sphere = 1,
    /// `T_POLY`: a planar polygon.
    Polygon = 2,
    /// `T_CONE`: a cone or cylinder without end caps.
    Cone = 3,
    /// `T_TRI`: a triangle patch with vertex normals.
    Patch = 4,
    /// A remote space that is not in memory: the volume of another node's permanent
    /// memory (its BV, thesis §4.4.2), standing in the search for the objects it holds.
    /// The id word holds the space's number, the surface word the node that owns it.
    Remote = 5,
}

impl Kind {
    /// The kind of a kind word, if it is one.
    pub const fn from_word(w: u32) -> Option<Kind> {
        match w {
            0 => Some(Kind::Composite),
            1 => Some(Kind::Sphere),
            2 => Some(Kind::Polygon),
            3 => Some(Kind::Cone),
            4 => Some(Kind::Patch),
            5 => Some(Kind::Remote),
            _ => None,
        }
    }
}

/// Offsets (in words) inside an object record. `w` is [`Scalar::WORDS`].
///
/// ```text
/// 0            kind (Kind)
/// 1            object id, 1-based (a composite: the smallest id below it, a sort key)
/// 2            surface index (a composite: number of children, 0…4)
/// 3            slab extents: min x, max x, min y, max y, min z, max z (6 scalars)
/// 3 + 6w       the kind's data (below)
/// ```
///
/// A sphere is the exception: it keeps no extents, its data starts at word 3 and its
/// slabs are computed from centre and radius when read ([`slab`]). Spheres are most of
/// a large scene (SPD balls), and six stored words of their fourteen decide whether
/// balls-4 fits the PPDS's workers (issue 5, `docs/raytrace-firmware.md`).
pub mod obj {
    /// The kind word.
    pub const KIND: u32 = 0;
    /// The object id.
    pub const ID: u32 = 1;
    /// The surface index; for a composite, its number of children.
    pub const SURFACE: u32 = 2;
    /// For a composite: its number of children (same word as [`SURFACE`]).
    pub const COUNT: u32 = 2;
    /// First extent word.
    pub const EXTENTS: u32 = 3;
    /// Offset of slab `axis`'s minimum (`hi = 0`) or maximum (`hi = 1`).
    pub const fn extent(w: u32, axis: u32, hi: u32) -> u32 {
        EXTENTS + (2 * axis + hi) * w
    }
    /// Words of the common header; the kind's data starts here.
    pub const fn header(w: u32) -> u32 {
        EXTENTS + 6 * w
    }
}

/// Offsets inside a sphere record: kind, id and surface, then centre, radius and
/// radius², with no slab extents (MTV stores `o_dmin`/`o_dmax` for every object; here a
/// sphere's are `centre ± radius`, widened, computed on reading by [`slab`]).
pub mod sphere {
    /// Centre (3 scalars), right after the id and surface words.
    pub const fn center(_w: u32) -> u32 {
        super::obj::EXTENTS
    }
    /// Radius.
    pub const fn radius(w: u32) -> u32 {
        super::obj::EXTENTS + 3 * w
    }
    /// Radius squared (MTV's `sph_radius2`, precomputed).
    pub const fn radius2(w: u32) -> u32 {
        super::obj::EXTENTS + 4 * w
    }
    /// Words of a sphere record.
    pub const fn words(w: u32) -> u32 {
        super::obj::EXTENTS + 5 * w
    }
}

/// What reading a record's slabs needs to know first: a sphere's radius (its slabs are
/// computed, [`sphere`]), or nothing (the extents are stored). One word read for the
/// kind, and for a sphere one scalar load, as C code holding `r` in a register would.
pub fn slab_source<S: Scalar, M: Machine>(m: &mut M, addr: Addr) -> Option<S> {
    let w = w::<S>();
    if m.read(at(addr, obj::KIND)) == Kind::Sphere as u32 {
        Some(m.load(at(addr, sphere::radius(w))))
    } else {
        None
    }
}

/// The `[min, max]` of slab `axis` of the record at `addr`: loaded from its extents, or
/// for a sphere (`radius` from [`slab_source`]) computed from its centre exactly as
/// [`store_sphere`](crate::objects::store_sphere) used to store them.
pub fn slab<S: Scalar, M: Machine>(m: &mut M, addr: Addr, radius: Option<S>, axis: u32) -> [S; 2] {
    let w = w::<S>();
    match radius {
        Some(r) => {
            let c: S = m.load(at(addr, sphere::center(w) + axis * w));
            crate::objects::sphere_slab(c, r)
        }
        None => [
            m.load(at(addr, obj::extent(w, axis, 0))),
            m.load(at(addr, obj::extent(w, axis, 1))),
        ],
    }
}

/// All three slabs of the record at `addr` (see [`slab`]).
pub fn slabs<S: Scalar, M: Machine>(m: &mut M, addr: Addr) -> [[S; 2]; NSLABS] {
    let r = slab_source::<S, M>(m, addr);
    [
        slab(m, addr, r, 0),
        slab(m, addr, r, 1),
        slab(m, addr, r, 2),
    ]
}

/// Offsets inside a cone's data: base centre, unit axis, length, base radius, slope.
pub mod cone {
    /// Centre of the base disc.
    pub const fn base(w: u32) -> u32 {
        super::obj::header(w)
    }
    /// Unit axis from base to apex.
    pub const fn axis(w: u32) -> u32 {
        super::obj::header(w) + 3 * w
    }
    /// Distance from base to apex.
    pub const fn len(w: u32) -> u32 {
        super::obj::header(w) + 6 * w
    }
    /// Radius at the base.
    pub const fn base_radius(w: u32) -> u32 {
        super::obj::header(w) + 7 * w
    }
    /// Radius change per unit of axis length, `(r_apex − r_base)/len`.
    pub const fn slope(w: u32) -> u32 {
        super::obj::header(w) + 8 * w
    }
    /// Words of a cone record.
    pub const fn words(w: u32) -> u32 {
        super::obj::header(w) + 9 * w
    }
}

/// Offsets inside a polygon's data: unit normal, plane offset, projection, vertices.
///
/// The vertices are stored already projected onto the two axes left after dropping the
/// normal's largest component (`docs/nff.md`, "The reference renderer"): two scalars
/// each. A degenerate polygon (first three vertices collinear) has a zero normal and is
/// never hit; its points are stored all the same, so its size depends on the vertex
/// count only.
pub mod polygon {
    /// Unit normal of the first three vertices (zero when degenerate).
    pub const fn normal(w: u32) -> u32 {
        super::obj::header(w)
    }
    /// `normal · v0`.
    pub const fn offset(w: u32) -> u32 {
        super::obj::header(w) + 3 * w
    }
    /// The dropped axis (0, 1 or 2); the points are `(u, v)` = the other two, in
    /// increasing order.
    pub const fn drop_axis(w: u32) -> u32 {
        super::obj::header(w) + 4 * w
    }
    /// Number of vertices.
    pub const fn count(w: u32) -> u32 {
        super::obj::header(w) + 4 * w + 1
    }
    /// Projected vertex `i` (2 scalars). Wrapping: `i` may come from a corrupt record.
    pub const fn point(w: u32, i: u32) -> u32 {
        (super::obj::header(w) + 4 * w + 2).wrapping_add((2 * w).wrapping_mul(i))
    }
    /// Words of a polygon record with `n` vertices (saturating).
    pub const fn words(w: u32, n: u32) -> u64 {
        (super::obj::header(w) + 4 * w + 2) as u64 + 2 * w as u64 * n as u64
    }
}

/// Offsets inside a patch's data: `v0`, `e1 = v1 − v0`, `e2 = v2 − v0`, `n = e1 × e2`
/// (not normalised; zero when degenerate), `n·n`, and the three vertex normals as read.
pub mod patch {
    /// First vertex.
    pub const fn v0(w: u32) -> u32 {
        super::obj::header(w)
    }
    /// First edge.
    pub const fn e1(w: u32) -> u32 {
        super::obj::header(w) + 3 * w
    }
    /// Second edge.
    pub const fn e2(w: u32) -> u32 {
        super::obj::header(w) + 6 * w
    }
    /// `e1 × e2`.
    pub const fn n(w: u32) -> u32 {
        super::obj::header(w) + 9 * w
    }
    /// `n · n`.
    pub const fn nn(w: u32) -> u32 {
        super::obj::header(w) + 12 * w
    }
    /// Vertex normal `i` (0…2).
    pub const fn normal(w: u32, i: u32) -> u32 {
        super::obj::header(w) + 13 * w + 3 * w * i
    }
    /// Words of a patch record.
    pub const fn words(w: u32) -> u32 {
        super::obj::header(w) + 22 * w
    }
}

/// Offsets inside a composite (hierarchy node): the header, then one link word per
/// child (offset of the child's record from the arena base).
pub mod composite {
    /// Link word of child `i`.
    pub const fn child(w: u32, i: u32) -> u32 {
        super::obj::header(w) + i
    }
    /// Words of a composite with `n` children.
    pub const fn words(w: u32, n: u32) -> u32 {
        super::obj::header(w) + n
    }
}

/// The scene record: counts, table addresses and the scalar settings.
///
/// ```text
/// 0   magic 0x4D54_5652 ("MTVR")
/// 1   W, words per scalar the scene was written with
/// 2   number of lights        3   address of the light table
/// 4   number of surfaces      5   address of the surface table
/// 6   address of the shadow cache (lights × max level words)
/// 7   max level (MTV MAXLEVEL)
/// 8   address of the view record
/// 9   flags: bit 0 = the view has been set
/// 10  background colour (3 scalars), brightness, ε, minimum weight
/// ```
pub mod scene {
    /// Magic word.
    pub const MAGIC: u32 = 0x4D54_5652;
    /// Offset of the magic word.
    pub const MAGIC_WORD: u32 = 0;
    /// Offset of W.
    pub const WORDS_PER_SCALAR: u32 = 1;
    /// Number of lights.
    pub const NLIGHTS: u32 = 2;
    /// Light table address.
    pub const LIGHTS: u32 = 3;
    /// Number of surfaces.
    pub const NSURFACES: u32 = 4;
    /// Surface table address.
    pub const SURFACES: u32 = 5;
    /// Shadow cache address.
    pub const CACHE: u32 = 6;
    /// Maximum recursion level.
    pub const MAX_LEVEL: u32 = 7;
    /// View record address.
    pub const VIEW: u32 = 8;
    /// Flags.
    pub const FLAGS: u32 = 9;
    /// Flag: the view is set.
    pub const FLAG_VIEW: u32 = 1;
    /// Background colour.
    pub const BACKGROUND: u32 = 10;
    /// `1/√lights`.
    pub const fn brightness(w: u32) -> u32 {
        BACKGROUND + 3 * w
    }
    /// ε.
    pub const fn epsilon(w: u32) -> u32 {
        BACKGROUND + 4 * w
    }
    /// Minimum ray weight.
    pub const fn min_weight(w: u32) -> u32 {
        BACKGROUND + 5 * w
    }
    /// Words of the scene record.
    pub const fn words(w: u32) -> u32 {
        BACKGROUND + 6 * w
    }
}

/// The view record: the camera basis of `docs/ray-tracer.md`, precomputed.
///
/// ```text
/// 0     from (eye)            3w   d, unit view direction
/// 6w    r, unit right         9w   u = r × d, up
/// 12w   pitch = 2·tan(angle/2)/height
/// 13w   x offset 0.5 − width/2      14w   y offset height/2 − 0.5
/// 15w   width (word)          15w+1 height (word)
/// ```
pub mod view {
    /// Eye position.
    pub const FROM: u32 = 0;
    /// View direction.
    pub const fn dir(w: u32) -> u32 {
        3 * w
    }
    /// Right vector.
    pub const fn right(w: u32) -> u32 {
        6 * w
    }
    /// Up vector.
    pub const fn up(w: u32) -> u32 {
        9 * w
    }
    /// Pixel pitch.
    pub const fn pitch(w: u32) -> u32 {
        12 * w
    }
    /// `0.5 − width/2`.
    pub const fn x_offset(w: u32) -> u32 {
        13 * w
    }
    /// `height/2 − 0.5`.
    pub const fn y_offset(w: u32) -> u32 {
        14 * w
    }
    /// Image width.
    pub const fn width(w: u32) -> u32 {
        15 * w
    }
    /// Image height.
    pub const fn height(w: u32) -> u32 {
        15 * w + 1
    }
    /// Words of the view record.
    pub const fn words(w: u32) -> u32 {
        15 * w + 2
    }
}

/// A light record: its position (3 scalars). Lights are white (`docs/ray-tracer.md`).
pub mod light {
    /// Words of a light record.
    pub const fn words(w: u32) -> u32 {
        3 * w
    }
}

/// A surface record, NFF `f r g b Kd Ks Shine T ior`: colour, kd, ks, shine, kt, ior.
pub mod surface {
    /// Colour (3 scalars).
    pub const COLOR: u32 = 0;
    /// Diffuse coefficient.
    pub const fn kd(w: u32) -> u32 {
        3 * w
    }
    /// Specular (mirror) coefficient.
    pub const fn ks(w: u32) -> u32 {
        4 * w
    }
    /// Phong exponent.
    pub const fn shine(w: u32) -> u32 {
        5 * w
    }
    /// Transmission coefficient.
    pub const fn kt(w: u32) -> u32 {
        6 * w
    }
    /// Index of refraction.
    pub const fn ior(w: u32) -> u32 {
        7 * w
    }
    /// Words of a surface record.
    pub const fn words(w: u32) -> u32 {
        8 * w
    }
}

/// `base + off`, wrapping: addresses come from scene data and must never overflow-panic
/// (an address outside memory is the machine's fault to report, not a Rust panic).
#[inline(always)]
pub const fn at(base: Addr, off: u32) -> Addr {
    base.wrapping_add(off)
}

/// `Scalar::WORDS` as a `u32`.
#[inline(always)]
pub const fn w<S: Scalar>() -> u32 {
    S::WORDS as u32
}

/// The common header of an object record, as a typed view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectHeader<S> {
    /// The kind word (not checked: see [`Kind::from_word`]).
    pub kind: u32,
    /// Object id (a composite: smallest id below it).
    pub id: u32,
    /// Surface index (a composite: number of children).
    pub surface: u32,
    /// `[min, max]` per slab (x, y, z).
    pub extents: [[S; 2]; NSLABS],
}

impl<S: Scalar> ObjectHeader<S> {
    /// Loads the header of the record at `addr`.
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let extents = slabs(m, addr);
        ObjectHeader {
            kind: m.read(at(addr, obj::KIND)),
            id: m.read(at(addr, obj::ID)),
            surface: m.read(at(addr, obj::SURFACE)),
            extents,
        }
    }

    /// Stores the header at `addr` (a sphere's extents are not stored: [`sphere`]).
    pub fn store<M: Machine>(&self, m: &mut M, addr: Addr) {
        let w = w::<S>();
        m.write(at(addr, obj::KIND), self.kind);
        m.write(at(addr, obj::ID), self.id);
        m.write(at(addr, obj::SURFACE), self.surface);
        if self.kind == Kind::Sphere as u32 {
            return;
        }
        for (axis, e) in self.extents.iter().enumerate() {
            for (hi, v) in e.iter().enumerate() {
                m.store(at(addr, obj::extent(w, axis as u32, hi as u32)), *v);
            }
        }
    }
}

/// A sphere's data, as a typed view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereData<S> {
    /// Centre.
    pub center: Vec3<S>,
    /// Radius.
    pub radius: S,
    /// Radius squared.
    pub radius2: S,
}

impl<S: Scalar> SphereData<S> {
    /// Loads the data of the sphere record at `addr`.
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let w = w::<S>();
        SphereData {
            center: Vec3::load(m, at(addr, sphere::center(w))),
            radius: m.load(at(addr, sphere::radius(w))),
            radius2: m.load(at(addr, sphere::radius2(w))),
        }
    }
    /// Stores the data into the sphere record at `addr`.
    pub fn store<M: Machine>(&self, m: &mut M, addr: Addr) {
        let w = w::<S>();
        self.center.store(m, at(addr, sphere::center(w)));
        m.store(at(addr, sphere::radius(w)), self.radius);
        m.store(at(addr, sphere::radius2(w)), self.radius2);
    }
}

/// A cone's data, as a typed view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConeData<S> {
    /// Centre of the base disc.
    pub base: Vec3<S>,
    /// Unit axis, base to apex.
    pub axis: Vec3<S>,
    /// Axis length.
    pub len: S,
    /// Base radius.
    pub base_radius: S,
    /// Radius change per unit length.
    pub slope: S,
}

impl<S: Scalar> ConeData<S> {
    /// Loads the data of the cone record at `addr`.
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let w = w::<S>();
        ConeData {
            base: Vec3::load(m, at(addr, cone::base(w))),
            axis: Vec3::load(m, at(addr, cone::axis(w))),
            len: m.load(at(addr, cone::len(w))),
            base_radius: m.load(at(addr, cone::base_radius(w))),
            slope: m.load(at(addr, cone::slope(w))),
        }
    }
    /// Stores the data into the cone record at `addr`.
    pub fn store<M: Machine>(&self, m: &mut M, addr: Addr) {
        let w = w::<S>();
        self.base.store(m, at(addr, cone::base(w)));
        self.axis.store(m, at(addr, cone::axis(w)));
        m.store(at(addr, cone::len(w)), self.len);
        m.store(at(addr, cone::base_radius(w)), self.base_radius);
        m.store(at(addr, cone::slope(w)), self.slope);
    }
}

/// A polygon's fixed data (the points follow it), as a typed view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolygonData<S> {
    /// Unit normal (zero when degenerate).
    pub normal: Vec3<S>,
    /// `normal · v0`.
    pub offset: S,
    /// Dropped axis.
    pub drop_axis: u32,
    /// Number of vertices.
    pub count: u32,
}

impl<S: Scalar> PolygonData<S> {
    /// Loads the fixed data of the polygon record at `addr`.
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let w = w::<S>();
        PolygonData {
            normal: Vec3::load(m, at(addr, polygon::normal(w))),
            offset: m.load(at(addr, polygon::offset(w))),
            drop_axis: m.read(at(addr, polygon::drop_axis(w))),
            count: m.read(at(addr, polygon::count(w))),
        }
    }
    /// Stores the fixed data into the polygon record at `addr`.
    pub fn store<M: Machine>(&self, m: &mut M, addr: Addr) {
        let w = w::<S>();
        self.normal.store(m, at(addr, polygon::normal(w)));
        m.store(at(addr, polygon::offset(w)), self.offset);
        m.write(at(addr, polygon::drop_axis(w)), self.drop_axis);
        m.write(at(addr, polygon::count(w)), self.count);
    }
    /// Loads projected point `i` of the polygon record at `addr`.
    pub fn point<M: Machine>(m: &mut M, addr: Addr, i: u32) -> (S, S) {
        let w = w::<S>();
        let a = at(addr, polygon::point(w, i));
        (m.load(a), m.load(at(a, w)))
    }
}

/// A patch's data, as a typed view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchData<S> {
    /// First vertex.
    pub v0: Vec3<S>,
    /// `v1 − v0`.
    pub e1: Vec3<S>,
    /// `v2 − v0`.
    pub e2: Vec3<S>,
    /// `e1 × e2` (zero when degenerate).
    pub n: Vec3<S>,
    /// `n · n`.
    pub nn: S,
    /// Vertex normals as given.
    pub normals: [Vec3<S>; 3],
}

impl<S: Scalar> PatchData<S> {
    /// Loads the data of the patch record at `addr`.
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let w = w::<S>();
        PatchData {
            v0: Vec3::load(m, at(addr, patch::v0(w))),
            e1: Vec3::load(m, at(addr, patch::e1(w))),
            e2: Vec3::load(m, at(addr, patch::e2(w))),
            n: Vec3::load(m, at(addr, patch::n(w))),
            nn: m.load(at(addr, patch::nn(w))),
            normals: [
                Vec3::load(m, at(addr, patch::normal(w, 0))),
                Vec3::load(m, at(addr, patch::normal(w, 1))),
                Vec3::load(m, at(addr, patch::normal(w, 2))),
            ],
        }
    }
    /// Stores the data into the patch record at `addr`.
    pub fn store<M: Machine>(&self, m: &mut M, addr: Addr) {
        let w = w::<S>();
        self.v0.store(m, at(addr, patch::v0(w)));
        self.e1.store(m, at(addr, patch::e1(w)));
        self.e2.store(m, at(addr, patch::e2(w)));
        self.n.store(m, at(addr, patch::n(w)));
        m.store(at(addr, patch::nn(w)), self.nn);
        for (i, n) in self.normals.iter().enumerate() {
            n.store(m, at(addr, patch::normal(w, i as u32)));
        }
    }
}

/// A surface, NFF `f r g b Kd Ks Shine T ior`, as a typed view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface<S> {
    /// Colour.
    pub color: Vec3<S>,
    /// Diffuse coefficient.
    pub kd: S,
    /// Specular (mirror) coefficient.
    pub ks: S,
    /// Phong exponent of the white highlight.
    pub shine: S,
    /// Transmission coefficient.
    pub kt: S,
    /// Index of refraction.
    pub ior: S,
}

impl<S: Scalar> Surface<S> {
    /// Loads the surface record at `addr`.
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let w = w::<S>();
        Surface {
            color: Vec3::load(m, at(addr, surface::COLOR)),
            kd: m.load(at(addr, surface::kd(w))),
            ks: m.load(at(addr, surface::ks(w))),
            shine: m.load(at(addr, surface::shine(w))),
            kt: m.load(at(addr, surface::kt(w))),
            ior: m.load(at(addr, surface::ior(w))),
        }
    }
    /// Stores the surface record at `addr`.
    pub fn store<M: Machine>(&self, m: &mut M, addr: Addr) {
        let w = w::<S>();
        self.color.store(m, at(addr, surface::COLOR));
        m.store(at(addr, surface::kd(w)), self.kd);
        m.store(at(addr, surface::ks(w)), self.ks);
        m.store(at(addr, surface::shine(w)), self.shine);
        m.store(at(addr, surface::kt(w)), self.kt);
        m.store(at(addr, surface::ior(w)), self.ior);
    }
}

/// The view record, as a typed view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View<S> {
    /// Eye.
    pub from: Vec3<S>,
    /// Unit view direction.
    pub dir: Vec3<S>,
    /// Unit right vector.
    pub right: Vec3<S>,
    /// Up vector, re-orthogonalised.
    pub up: Vec3<S>,
    /// Pixel pitch on the image plane at distance 1.
    pub pitch: S,
    /// `0.5 − width/2`.
    pub x_offset: S,
    /// `height/2 − 0.5`.
    pub y_offset: S,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl<S: Scalar> View<S> {
    /// Loads the view record at `addr`.
    pub fn load<M: Machine>(m: &mut M, addr: Addr) -> Self {
        let w = w::<S>();
        View {
            from: Vec3::load(m, at(addr, view::FROM)),
            dir: Vec3::load(m, at(addr, view::dir(w))),
            right: Vec3::load(m, at(addr, view::right(w))),
            up: Vec3::load(m, at(addr, view::up(w))),
            pitch: m.load(at(addr, view::pitch(w))),
            x_offset: m.load(at(addr, view::x_offset(w))),
            y_offset: m.load(at(addr, view::y_offset(w))),
            width: m.read(at(addr, view::width(w))),
            height: m.read(at(addr, view::height(w))),
        }
    }
    /// Stores the view record at `addr`.
    pub fn store<M: Machine>(&self, m: &mut M, addr: Addr) {
        let w = w::<S>();
        self.from.store(m, at(addr, view::FROM));
        self.dir.store(m, at(addr, view::dir(w)));
        self.right.store(m, at(addr, view::right(w)));
        self.up.store(m, at(addr, view::up(w)));
        m.store(at(addr, view::pitch(w)), self.pitch);
        m.store(at(addr, view::x_offset(w)), self.x_offset);
        m.store(at(addr, view::y_offset(w)), self.y_offset);
        m.write(at(addr, view::width(w)), self.width);
        m.write(at(addr, view::height(w)), self.height);
    }
}
