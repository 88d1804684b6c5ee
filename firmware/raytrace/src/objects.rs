//! Building object records: MTV's `MakeSphere`, `MakeCone`, `MakePoly` and `MakeTri`.
//!
//! Each constructor checks its geometry (bad data is an [`Error`], never a panic),
//! precomputes what the intersection test needs, computes the three slab extents and
//! writes the record into the arena. All arithmetic goes through the scalar type, so it
//! is charged and rounded as the C40 would.
//!
//! # Extents
//! As MTV (anchors §1.4): a sphere's centre ± radius; a cone's base and apex points ±
//! their radii on every axis (conservative); a polygon's or patch's vertices. Then every
//! extent is widened by [`EXTENT_PAD`] plus `|x|·`[`EXTENT_PAD_REL`]. MTV widens only
//! polygons and triangles, by `rayeps`, so that flat boxes have a thickness; this port
//! widens all of them because with single-precision stores (STF truncates towards −∞) a
//! maximum can come out one unit in the last place *inside* the object, and a box that
//! cuts its object would lose hits at grazing angles. Widening only makes boxes larger:
//! it changes how many slab tests pass, never which object is nearest.
//!
//! A sphere's extents are not stored: [`sphere_slab`] computes them from the stored
//! centre and radius whenever they are read (`layout::slab`), eight words a sphere
//! instead of fourteen.

use crate::arena::Arena;
use crate::error::Error;
use crate::layout::{self, at, obj, ConeData, Kind, PatchData, PolygonData, SphereData};
use crate::vec::Vec3;
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::{Machine, Scalar};

/// Absolute widening of every extent, in scene units.
pub const EXTENT_PAD: f64 = 1e-4;
/// Relative widening of every extent (2^−20, eight units in the last place of a single).
pub const EXTENT_PAD_REL: f64 = 9.5367431640625e-7;

/// The geometry of one object, as the NFF entities give it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape<'a, S> {
    /// `s cx cy cz r`.
    Sphere {
        /// Centre.
        center: Vec3<S>,
        /// Radius, > 0.
        radius: S,
    },
    /// `c`: base and apex with radii; a cylinder when they are equal. No end caps.
    Cone {
        /// Centre of the base disc.
        base: Vec3<S>,
        /// Radius at the base, ≥ 0.
        base_radius: S,
        /// Centre of the apex disc.
        apex: Vec3<S>,
        /// Radius at the apex, ≥ 0 (not both radii 0).
        apex_radius: S,
    },
    /// `p n`: at least 3 vertices; the plane is that of the first three.
    Polygon {
        /// The vertices.
        vertices: &'a [Vec3<S>],
    },
    /// `pp 3`: a triangle with a normal per vertex.
    Patch {
        /// The vertices.
        vertices: [Vec3<S>; 3],
        /// The vertex normals (as read; not necessarily unit length).
        normals: [Vec3<S>; 3],
    },
}

/// Stores `shape` as object `id` (1-based) with surface index `surface` and returns the
/// record's address.
pub fn store_object<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    id: u32,
    surface: u32,
    shape: &Shape<'_, S>,
) -> Result<Addr, Error> {
    match *shape {
        Shape::Sphere { center, radius } => store_sphere(m, arena, id, surface, center, radius),
        Shape::Cone {
            base,
            base_radius,
            apex,
            apex_radius,
        } => store_cone(m, arena, id, surface, base, base_radius, apex, apex_radius),
        Shape::Polygon { vertices } => {
            let n = u32::try_from(vertices.len()).unwrap_or(u32::MAX);
            store_polygon(m, arena, id, surface, n, |_, i| {
                vertices.get(i as usize).copied().unwrap_or_else(Vec3::zero)
            })
        }
        Shape::Patch { vertices, normals } => store_patch(m, arena, id, surface, vertices, normals),
    }
}

fn check_id(id: u32) -> Result<(), Error> {
    if id == 0 {
        Err(Error::Degenerate {
            what: "object ids count from 1",
            id,
        })
    } else {
        Ok(())
    }
}

/// `[min, max]` per axis, widened (see the module docs).
type Extents<S> = [[S; 2]; 3];

/// A sphere's slab on one axis, `[c − r, c + r]` widened as every extent is
/// ([`widen`]), then rounded to the stored single format: the words a record with
/// stored extents had (STF truncation), so that a composite's stored union still
/// contains its spheres word for word and the traversal's keys are unchanged. The
/// arithmetic is charged as the C40 computes it; the rounding is not (a `float`
/// variable the compiler keeps in a register).
pub fn sphere_slab<S: Scalar>(c: S, r: S) -> [S; 2] {
    let mut e = [[c - r, c + r]];
    widen(&mut e);
    [
        S::from_words(e[0][0].to_words()),
        S::from_words(e[0][1].to_words()),
    ]
}

fn widen<S: Scalar>(e: &mut [[S; 2]]) {
    let pad = S::from_f64(EXTENT_PAD);
    let rel = S::from_f64(EXTENT_PAD_REL);
    for axis in e.iter_mut() {
        axis[0] = axis[0] - (pad + axis[0].abs() * rel);
        axis[1] = axis[1] + (pad + axis[1].abs() * rel);
    }
}

/// Writes the common header.
fn store_header<S: Scalar, M: Machine>(
    m: &mut M,
    addr: Addr,
    kind: Kind,
    id: u32,
    surface: u32,
    extents: &Extents<S>,
) {
    let w = layout::w::<S>();
    m.write(at(addr, obj::KIND), kind as u32);
    m.write(at(addr, obj::ID), id);
    m.write(at(addr, obj::SURFACE), surface);
    for (axis, e) in extents.iter().enumerate() {
        m.store(at(addr, obj::extent(w, axis as u32, 0)), e[0]);
        m.store(at(addr, obj::extent(w, axis as u32, 1)), e[1]);
    }
}

/// Stores a sphere (MTV `MakeSphere`: centre, radius and radius² kept).
pub fn store_sphere<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    id: u32,
    surface: u32,
    center: Vec3<S>,
    radius: S,
) -> Result<Addr, Error> {
    check_id(id)?;
    if !(radius > S::zero()) {
        return Err(Error::Degenerate {
            what: "sphere radius must be > 0",
            id,
        });
    }
    let w = layout::w::<S>();
    let addr = arena.alloc(layout::sphere::words(w))?;
    m.charge(Overhead::RtMakeObject);
    // No extents: a sphere's slabs are computed when read (`layout::sphere`).
    m.write(at(addr, obj::KIND), Kind::Sphere as u32);
    m.write(at(addr, obj::ID), id);
    m.write(at(addr, obj::SURFACE), surface);
    SphereData {
        center,
        radius,
        radius2: radius * radius,
    }
    .store(m, addr);
    Ok(addr)
}

/// Moves the sphere whose record is at `addr` to `center`, its radius unchanged: the
/// centre is rewritten in place (its slabs are computed from it), so the record is the
/// one [`store_sphere`] would make at `center`
/// (for the animation: objects move between frames, thesis §4.5).
pub fn move_sphere<S: Scalar, M: Machine>(
    m: &mut M,
    addr: Addr,
    center: Vec3<S>,
) -> Result<(), Error> {
    let kind = m.read(at(addr, obj::KIND));
    if kind != Kind::Sphere as u32 {
        return Err(Error::BadRecord {
            addr,
            word: kind,
            what: "only spheres move",
        });
    }
    m.charge(Overhead::RtMakeObject);
    // Only the centre changes: the slabs follow it (`layout::sphere`).
    let mut data = SphereData::<S>::load(m, addr);
    data.center = center;
    data.store(m, addr);
    Ok(())
}

/// Words of the object record at `addr` (a primitive: sphere, cone, polygon or patch),
/// from its kind (and a polygon's vertex count).
pub fn record_words<S: Scalar, M: Machine>(m: &mut M, addr: Addr) -> Result<u32, Error> {
    let w = layout::w::<S>();
    let kind = m.read(at(addr, obj::KIND));
    match Kind::from_word(kind) {
        Some(Kind::Sphere) => Ok(layout::sphere::words(w)),
        Some(Kind::Cone) => Ok(layout::cone::words(w)),
        Some(Kind::Patch) => Ok(layout::patch::words(w)),
        Some(Kind::Polygon) => {
            let n = m.read(at(addr, layout::polygon::count(w)));
            if !(3..=crate::prim::MAX_POLYGON_VERTICES).contains(&n) {
                return Err(Error::BadRecord {
                    addr,
                    word: n,
                    what: "polygon vertex count",
                });
            }
            Ok(layout::polygon::words(w, n) as u32)
        }
        _ => Err(Error::BadRecord {
            addr,
            word: kind,
            what: "not a primitive kind",
        }),
    }
}

/// Stores a cone or cylinder (MTV `MakeCone`): base, unit axis, length, base radius and
/// slope `(r_apex − r_base)/length`, the form `docs/ray-tracer.md` intersects.
#[allow(clippy::too_many_arguments)]
pub fn store_cone<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    id: u32,
    surface: u32,
    base: Vec3<S>,
    base_radius: S,
    apex: Vec3<S>,
    apex_radius: S,
) -> Result<Addr, Error> {
    check_id(id)?;
    let zero = S::zero();
    if !(base_radius >= zero && apex_radius >= zero) {
        return Err(Error::Degenerate {
            what: "cone radii must be >= 0",
            id,
        });
    }
    if !(base_radius > zero || apex_radius > zero) {
        return Err(Error::Degenerate {
            what: "a cone needs a radius > 0",
            id,
        });
    }
    let d = apex - base;
    let len = d.length();
    if !(len > zero) {
        return Err(Error::Degenerate {
            what: "cone base and apex coincide",
            id,
        });
    }
    let w = layout::w::<S>();
    let addr = arena.alloc(layout::cone::words(w))?;
    m.charge(Overhead::RtMakeObject);
    let mut e = [[zero; 2]; 3];
    for (axis, ext) in e.iter_mut().enumerate() {
        let (b, a) = (base.axis(axis), apex.axis(axis));
        ext[0] = (b - base_radius).min(a - apex_radius);
        ext[1] = (b + base_radius).max(a + apex_radius);
    }
    widen(&mut e);
    store_header(m, addr, Kind::Cone, id, surface, &e);
    ConeData {
        base,
        axis: d / len,
        len,
        base_radius,
        slope: (apex_radius - base_radius) / len,
    }
    .store(m, addr);
    Ok(addr)
}

/// Stores a polygon of `n` vertices, vertex `i` given by `vertex(m, i)` (so that a node
/// can read them from a message buffer in its memory). The normal is that of the first
/// three vertices, `normalize((v1 − v0) × (v2 − v0))`; the vertices are stored projected
/// on the two axes left after dropping the normal's largest component (the first of
/// equal ones, in x, y, z order: `docs/nff.md`). Collinear first vertices make a
/// degenerate polygon: stored with a zero normal, never hit.
pub fn store_polygon<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    id: u32,
    surface: u32,
    n: u32,
    mut vertex: impl FnMut(&mut M, u32) -> Vec3<S>,
) -> Result<Addr, Error> {
    check_id(id)?;
    if n < 3 {
        return Err(Error::Degenerate {
            what: "a polygon needs at least 3 vertices",
            id,
        });
    }
    if n > crate::prim::MAX_POLYGON_VERTICES {
        return Err(Error::Degenerate {
            what: "a polygon has at most 2^20 vertices",
            id,
        });
    }
    let w = layout::w::<S>();
    let words = layout::polygon::words(w, n);
    let words = u32::try_from(words).unwrap_or(u32::MAX);
    let addr = arena.alloc(words)?;
    m.charge(Overhead::RtMakeObject);
    let v0 = vertex(m, 0);
    let v1 = vertex(m, 1);
    let v2 = vertex(m, 2);
    let raw = (v1 - v0).cross(v2 - v0);
    let len = raw.length();
    let zero = S::zero();
    let (normal, offset, drop_axis) = if len > zero && len < S::from_f64(f64::MAX) {
        let normal = raw / len;
        let a = normal.abs();
        let drop_axis = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        (normal, normal.dot(v0), drop_axis)
    } else {
        (Vec3::zero(), zero, 0)
    };
    let (u, v) = projection_axes(drop_axis);
    PolygonData {
        normal,
        offset,
        drop_axis,
        count: n,
    }
    .store(m, addr);
    let mut e = [[S::from_f64(MAX), S::from_f64(-MAX)]; 3];
    for i in 0..n {
        m.charge(Overhead::LoopIteration);
        let p = if i < 3 {
            [v0, v1, v2][i as usize]
        } else {
            vertex(m, i)
        };
        for (axis, ext) in e.iter_mut().enumerate() {
            let c = p.axis(axis);
            ext[0] = ext[0].min(c);
            ext[1] = ext[1].max(c);
        }
        let pa = at(addr, layout::polygon::point(w, i));
        m.store(pa, p.axis(u));
        m.store(at(pa, w), p.axis(v));
    }
    widen(&mut e);
    store_header(m, addr, Kind::Polygon, id, surface, &e);
    Ok(addr)
}

/// The two axes a polygon is projected on when `drop_axis` is dropped, in increasing
/// order.
pub(crate) const fn projection_axes(drop_axis: u32) -> (usize, usize) {
    match drop_axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// The single-precision maximum, MTV's `3.40282347e+38F` sentinel.
pub(crate) const MAX: f64 = 3.402_823_466_385_288_6e38;

/// Stores a triangle patch (MTV `MakeTri`): `v0`, the two edges, `n = e1 × e2`, `n·n`
/// and the vertex normals. Collinear vertices make a degenerate patch: `n = 0`, never
/// hit.
pub fn store_patch<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    id: u32,
    surface: u32,
    vertices: [Vec3<S>; 3],
    normals: [Vec3<S>; 3],
) -> Result<Addr, Error> {
    check_id(id)?;
    let w = layout::w::<S>();
    let addr = arena.alloc(layout::patch::words(w))?;
    m.charge(Overhead::RtMakeObject);
    let v0 = vertices[0];
    let e1 = vertices[1] - v0;
    let e2 = vertices[2] - v0;
    let mut n = e1.cross(e2);
    let mut nn = n.dot(n);
    if !(nn > S::zero() && nn < S::from_f64(f64::MAX)) {
        n = Vec3::zero();
        nn = S::zero();
    }
    let mut e = [[S::zero(); 2]; 3];
    for (axis, ext) in e.iter_mut().enumerate() {
        let (a, b, c) = (
            vertices[0].axis(axis),
            vertices[1].axis(axis),
            vertices[2].axis(axis),
        );
        *ext = [a.min(b).min(c), a.max(b).max(c)];
    }
    widen(&mut e);
    store_header(m, addr, Kind::Patch, id, surface, &e);
    PatchData {
        v0,
        e1,
        e2,
        n,
        nn,
        normals,
    }
    .store(m, addr);
    Ok(addr)
}

/// Stores the stand-in for a remote space that is not in memory: a record with the
/// space's volume (its six extents, already padded by the owner) that the search treats
/// as "objects may be in here" (see [`Kind::Remote`]). Returns it as a one-record
/// hierarchy, to put in the tracer's list where the space's real hierarchy would go.
pub fn store_remote<S: Scalar, M: Machine>(
    m: &mut M,
    arena: &mut Arena,
    space: u32,
    owner: u32,
    extents: &[[S; 2]; 3],
) -> Result<crate::bvh::Hierarchy, Error> {
    let w = layout::w::<S>();
    let addr = arena.alloc(layout::obj::header(w))?;
    m.charge(Overhead::RtMakeObject);
    store_header(m, addr, Kind::Remote, space, owner, extents);
    Ok(crate::bvh::Hierarchy {
        base: arena.base(),
        root: addr - arena.base(),
    })
}
