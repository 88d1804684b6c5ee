//! The four primitives: intersection and normal (`docs/ray-tracer.md`, "Intersection";
//! MTV `sphere.c`, `cone.c`, `poly.c`, `tri.c`).
//!
//! Each test reads the fields it needs from the record in emulated memory (charged by
//! the machine) and computes with the scalar type (charged as C40 arithmetic); each
//! executed conditional test is charged as a [`Overhead::Branch`]. The formulas and
//! their evaluation order are those of the contract, written so that with `f64` they
//! give the reference renderer's bits (`host/src/reference/prim.rs`): the contract fixes
//! the formulas, and `docs/nff.md` the choices it left open (projection axes, the
//! patch's unnormalised plane normal, the cone solved in `t` directly with the nearer
//! root first, degenerate polygons and patches never hit, the patch normal's fallback).

use crate::error::Error;
use crate::layout::{self, at, cone, obj, patch, polygon, sphere, Kind};
use crate::objects::projection_axes;
use crate::vec::{is_zero, Ray, Vec3};
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::{Machine, Scalar};

/// Most vertices a polygon may have (the NFF reader's limit, `docs/nff.md`).
pub const MAX_POLYGON_VERTICES: u32 = 1 << 20;

/// The nearest `t > eps` at which `ray` hits the primitive record at `addr` of kind
/// `kind`. A composite or unknown kind is an error.
pub(crate) fn intersect<S: Scalar, M: Machine>(
    m: &mut M,
    addr: Addr,
    kind: u32,
    ray: &Ray<S>,
    eps: S,
) -> Result<Option<S>, Error> {
    match Kind::from_word(kind) {
        Some(Kind::Sphere) => Ok(sphere_hit(m, addr, ray, eps)),
        Some(Kind::Cone) => Ok(cone_hit(m, addr, ray, eps)),
        Some(Kind::Polygon) => polygon_hit(m, addr, ray, eps),
        Some(Kind::Patch) => Ok(patch_hit(m, addr, ray, eps)),
        Some(Kind::Composite) | Some(Kind::Remote) | None => Err(Error::BadRecord {
            addr,
            word: kind,
            what: "not a primitive kind",
        }),
    }
}

/// `if`: charge the branch that tests `cond`, and pass it on.
#[inline(always)]
fn test<M: Machine>(m: &mut M, cond: bool) -> bool {
    m.charge(Overhead::Branch);
    cond
}

fn sphere_hit<S: Scalar, M: Machine>(m: &mut M, addr: Addr, ray: &Ray<S>, eps: S) -> Option<S> {
    let w = layout::w::<S>();
    let c = Vec3::<S>::load(m, at(addr, sphere::center(w)));
    let r2: S = m.load(at(addr, sphere::radius2(w)));
    // The contract's geometric form (V = c − o, b = V·D, disc = b² − V·V + r²)
    // assumes |D| = 1. The C40 runtime's division and square root round to single
    // precision (RND), so a normalised direction is up to ~1e-7 off unit length, and
    // at the distances of the scenes (t ≈ 60) that error, times b², swamps a grazing
    // hit's discriminant: hit points land inside the sphere by more than ε and shadow
    // themselves. So the quadratic keeps a = D·D: disc = b² − a·(V·V − r²), t = (b ∓ √disc)/a,
    // exact for any direction length (for unit D it is the contract's formula).
    let d = ray.dir;
    let v = c - ray.origin;
    let a = d.dot(d);
    let b = v.dot(d);
    let disc = b * b - a * (v.dot(v) - r2);
    if test(m, disc < S::zero()) {
        return None;
    }
    let s = disc.sqrt();
    let t = (b - s) / a;
    if test(m, t > eps) {
        return Some(t);
    }
    let t = (b + s) / a;
    test(m, t > eps).then_some(t)
}

fn cone_hit<S: Scalar, M: Machine>(m: &mut M, addr: Addr, ray: &Ray<S>, eps: S) -> Option<S> {
    let w = layout::w::<S>();
    let base = Vec3::<S>::load(m, at(addr, cone::base(w)));
    let axis = Vec3::<S>::load(m, at(addr, cone::axis(w)));
    let len: S = m.load(at(addr, cone::len(w)));
    let rb: S = m.load(at(addr, cone::base_radius(w)));
    let slope: S = m.load(at(addr, cone::slope(w)));
    let (o, d) = (ray.origin, ray.dir);
    let delta = o - base;
    let wo = delta.dot(axis);
    let wd = d.dot(axis);
    let ro = delta - axis * wo;
    let rd = d - axis * wd;
    let r0 = rb + slope * wo;
    let a = rd.dot(rd) - slope * slope * wd * wd;
    let bh = ro.dot(rd) - slope * r0 * wd;
    let c = ro.dot(ro) - r0 * r0;
    let zero = S::zero();
    // A root counts when t > ε and the point lies between the base and apex planes.
    let on_cone = |m: &mut M, t: S| {
        let wt = wo + t * wd;
        test(m, t > eps) && test(m, wt >= zero) && test(m, wt <= len)
    };
    if test(m, is_zero(a)) {
        // The ray runs parallel to a line of the surface: at most one root.
        if test(m, is_zero(bh)) {
            return None;
        }
        let t = -c / (S::from_f64(2.0) * bh);
        return on_cone(m, t).then_some(t);
    }
    let disc = bh * bh - a * c;
    if test(m, disc < zero) {
        return None;
    }
    let s = disc.sqrt();
    let t1 = (-bh - s) / a;
    let t2 = (-bh + s) / a;
    let (near, far) = if test(m, t1 <= t2) {
        (t1, t2)
    } else {
        (t2, t1)
    };
    if on_cone(m, near) {
        Some(near)
    } else if on_cone(m, far) {
        Some(far)
    } else {
        None
    }
}

fn polygon_hit<S: Scalar, M: Machine>(
    m: &mut M,
    addr: Addr,
    ray: &Ray<S>,
    eps: S,
) -> Result<Option<S>, Error> {
    let w = layout::w::<S>();
    let normal = Vec3::<S>::load(m, at(addr, polygon::normal(w)));
    let nd = normal.dot(ray.dir);
    if test(m, is_zero(nd)) {
        return Ok(None);
    }
    let offset: S = m.load(at(addr, polygon::offset(w)));
    let t = (offset - normal.dot(ray.origin)) / nd;
    if test(m, !(t > eps)) {
        return Ok(None);
    }
    let (u, v) = projection_axes(m.read(at(addr, polygon::drop_axis(w))));
    // Only the two projected coordinates of the hit point are needed.
    let px = ray.origin.axis(u) + ray.dir.axis(u) * t;
    let py = ray.origin.axis(v) + ray.dir.axis(v) * t;
    let n = m.read(at(addr, polygon::count(w)));
    if !(3..=MAX_POLYGON_VERTICES).contains(&n) {
        return Err(Error::BadRecord {
            addr,
            word: n,
            what: "polygon vertex count out of range",
        });
    }
    // Crossing number over the edges (a, b) = (v[i−1], v[i]), edge (n−1, 0) first: the
    // same edges as the contract's (i, (i+1) mod n) with the same endpoint roles, so the
    // same arithmetic (the parity of the count does not depend on the edges' order), and
    // no `%` runtime call.
    let point = |m: &mut M, i: u32| -> (S, S) {
        let a = at(addr, polygon::point(w, i));
        (m.load(a), m.load(at(a, w)))
    };
    let mut inside = false;
    let (mut xa, mut ya) = point(m, n - 1);
    for i in 0..n {
        m.charge(Overhead::RtPolygonEdge);
        let (xb, yb) = point(m, i);
        if (ya > py) != (yb > py) && test(m, px < (xb - xa) * (py - ya) / (yb - ya) + xa) {
            inside = !inside;
        }
        (xa, ya) = (xb, yb);
    }
    Ok(inside.then_some(t))
}

fn patch_hit<S: Scalar, M: Machine>(m: &mut M, addr: Addr, ray: &Ray<S>, eps: S) -> Option<S> {
    let w = layout::w::<S>();
    let n = Vec3::<S>::load(m, at(addr, patch::n(w)));
    let nd = n.dot(ray.dir);
    if test(m, is_zero(nd)) {
        return None;
    }
    let v0 = Vec3::<S>::load(m, at(addr, patch::v0(w)));
    let t = n.dot(v0 - ray.origin) / nd;
    if test(m, !(t > eps)) {
        return None;
    }
    let p = Vec3::new(
        ray.origin.x + ray.dir.x * t,
        ray.origin.y + ray.dir.y * t,
        ray.origin.z + ray.dir.z * t,
    );
    let (beta, gamma) = barycentric(m, addr, p, v0, n);
    let zero = S::zero();
    (test(m, beta >= zero) && test(m, gamma >= zero) && test(m, beta + gamma <= S::one()))
        .then_some(t)
}

/// Barycentric `(β, γ)` of a point in a patch's plane: `β = ((p − v0) × e2)·n / n·n`,
/// `γ = (e1 × (p − v0))·n / n·n`.
fn barycentric<S: Scalar, M: Machine>(
    m: &mut M,
    addr: Addr,
    p: Vec3<S>,
    v0: Vec3<S>,
    n: Vec3<S>,
) -> (S, S) {
    let w = layout::w::<S>();
    let e1 = Vec3::<S>::load(m, at(addr, patch::e1(w)));
    let e2 = Vec3::<S>::load(m, at(addr, patch::e2(w)));
    let nn: S = m.load(at(addr, patch::nn(w)));
    let q = p - v0;
    (q.cross(e2).dot(n) / nn, e1.cross(q).dot(n) / nn)
}

/// The unit normal at point `p` on the primitive at `addr`, before any flip towards
/// the ray's origin: outward for spheres and cones, the winding's for polygons, the
/// interpolated vertex normal for patches.
pub(crate) fn normal<S: Scalar, M: Machine>(
    m: &mut M,
    addr: Addr,
    kind: u32,
    p: Vec3<S>,
) -> Result<Vec3<S>, Error> {
    let w = layout::w::<S>();
    match Kind::from_word(kind) {
        Some(Kind::Sphere) => {
            let c = Vec3::<S>::load(m, at(addr, sphere::center(w)));
            let r: S = m.load(at(addr, sphere::radius(w)));
            Ok((p - c) / r)
        }
        Some(Kind::Cone) => {
            let base = Vec3::<S>::load(m, at(addr, cone::base(w)));
            let axis = Vec3::<S>::load(m, at(addr, cone::axis(w)));
            let slope: S = m.load(at(addr, cone::slope(w)));
            let x = p - base;
            let rho = x - axis * x.dot(axis);
            let len = rho.length();
            let g = if test(m, len > S::zero()) {
                rho / len - axis * slope
            } else if test(m, slope < S::zero()) {
                // On the axis (a pointed apex): the axis is the only sensible answer.
                axis
            } else {
                -axis
            };
            Ok(g.normalize_or(axis))
        }
        Some(Kind::Polygon) => Ok(Vec3::load(m, at(addr, polygon::normal(w)))),
        Some(Kind::Patch) => {
            let n = Vec3::<S>::load(m, at(addr, patch::n(w)));
            let v0 = Vec3::<S>::load(m, at(addr, patch::v0(w)));
            let geometric = n.normalize_or(Vec3::from_f64(0.0, 0.0, 1.0));
            let (beta, gamma) = barycentric(m, addr, p, v0, n);
            let n0 = Vec3::<S>::load(m, at(addr, patch::normal(w, 0)));
            let n1 = Vec3::<S>::load(m, at(addr, patch::normal(w, 1)));
            let n2 = Vec3::<S>::load(m, at(addr, patch::normal(w, 2)));
            let alpha = S::one() - beta - gamma;
            Ok((n0 * alpha + n1 * beta + n2 * gamma).normalize_or(geometric))
        }
        Some(Kind::Composite) | Some(Kind::Remote) | None => Err(Error::BadRecord {
            addr,
            word: kind,
            what: "not a primitive kind",
        }),
    }
}

/// The object id word of a record.
#[inline]
pub(crate) fn object_id<M: Machine>(m: &mut M, addr: Addr) -> u32 {
    m.read(at(addr, obj::ID))
}
