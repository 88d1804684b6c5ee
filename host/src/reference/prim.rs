//! The four primitives of `docs/ray-tracer.md` ("Intersection"), prepared for tracing.

use glam::DVec3;

use crate::scene::{Aabb, Object, Shape, Surface};

/// A primitive ready for intersection: its object id, surface and precomputed geometry.
#[derive(Debug, Clone)]
pub(crate) struct Prim {
    pub id: u32,
    pub surface: Surface,
    pub bounds: Aabb,
    pub geom: Geom,
}

#[derive(Debug, Clone)]
pub(crate) enum Geom {
    Sphere {
        center: DVec3,
        radius: f64,
    },
    Cone {
        base: DVec3,
        /// Unit axis from base to apex.
        axis: DVec3,
        len: f64,
        base_radius: f64,
        /// Radius change per unit of axis length.
        slope: f64,
    },
    Polygon {
        /// Unit normal of the first three vertices; zero when they are collinear (never hit).
        normal: DVec3,
        /// `normal · v0`.
        offset: f64,
        /// The vertices projected on the two axes that remain after dropping the normal's
        /// largest component.
        points: Vec<(f64, f64)>,
        /// The two remaining axes, in increasing order.
        axes: (usize, usize),
    },
    Patch {
        v0: DVec3,
        e1: DVec3,
        e2: DVec3,
        /// `e1 × e2`, not normalised; zero when degenerate (never hit).
        n: DVec3,
        /// `n · n`.
        nn: f64,
        normals: [DVec3; 3],
    },
}

impl Prim {
    pub fn new(object: &Object, surface: Surface) -> Prim {
        let geom = match &object.shape {
            Shape::Sphere { center, radius } => Geom::Sphere {
                center: *center,
                radius: *radius,
            },
            Shape::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
            } => {
                let d = *apex - *base;
                let len = d.length();
                let axis = if len > 0.0 { d / len } else { DVec3::Z };
                let slope = if len > 0.0 {
                    (apex_radius - base_radius) / len
                } else {
                    0.0
                };
                Geom::Cone {
                    base: *base,
                    axis,
                    len,
                    base_radius: *base_radius,
                    slope,
                }
            }
            Shape::Polygon { vertices } => {
                let (normal, offset, points, axes) = prepare_polygon(vertices);
                Geom::Polygon {
                    normal,
                    offset,
                    points,
                    axes,
                }
            }
            Shape::Patch { vertices, normals } => {
                let v0 = vertices[0];
                let e1 = vertices[1] - v0;
                let e2 = vertices[2] - v0;
                let mut n = e1.cross(e2);
                let mut nn = n.length_squared();
                if !(nn > 0.0 && nn.is_finite()) {
                    n = DVec3::ZERO;
                    nn = 0.0;
                }
                Geom::Patch {
                    v0,
                    e1,
                    e2,
                    n,
                    nn,
                    normals: *normals,
                }
            }
        };
        Prim {
            id: object.id,
            surface,
            bounds: object.bounds(),
            geom,
        }
    }

    /// The nearest `t > eps` at which the ray `o + t·d` hits the primitive.
    pub fn intersect(&self, o: DVec3, d: DVec3, eps: f64) -> Option<f64> {
        match &self.geom {
            Geom::Sphere { center, radius } => {
                let v = *center - o;
                let b = v.dot(d);
                let disc = b * b - v.dot(v) + radius * radius;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                let t = b - s;
                if t > eps {
                    return Some(t);
                }
                let t = b + s;
                (t > eps).then_some(t)
            }
            Geom::Cone {
                base,
                axis,
                len,
                base_radius,
                slope,
            } => {
                let delta = o - *base;
                let wo = delta.dot(*axis);
                let wd = d.dot(*axis);
                let ro = delta - *axis * wo;
                let rd = d - *axis * wd;
                let r0 = base_radius + slope * wo;
                let a = rd.dot(rd) - slope * slope * wd * wd;
                let bh = ro.dot(rd) - slope * r0 * wd;
                let c = ro.dot(ro) - r0 * r0;
                let on_cone = |t: f64| {
                    let w = wo + t * wd;
                    t > eps && (0.0..=*len).contains(&w)
                };
                if a == 0.0 {
                    // The ray runs parallel to a line of the surface: one root at most.
                    if bh == 0.0 {
                        return None;
                    }
                    let t = -c / (2.0 * bh);
                    return on_cone(t).then_some(t);
                }
                let disc = bh * bh - a * c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                let (t1, t2) = ((-bh - s) / a, (-bh + s) / a);
                let (near, far) = if t1 <= t2 { (t1, t2) } else { (t2, t1) };
                if on_cone(near) {
                    Some(near)
                } else if on_cone(far) {
                    Some(far)
                } else {
                    None
                }
            }
            Geom::Polygon {
                normal,
                offset,
                points,
                axes,
            } => {
                let nd = normal.dot(d);
                if nd == 0.0 {
                    return None;
                }
                let t = (offset - normal.dot(o)) / nd;
                if !(t > eps) {
                    return None;
                }
                let p = o + d * t;
                let (px, py) = (p[axes.0], p[axes.1]);
                let mut inside = false;
                let n = points.len();
                for i in 0..n {
                    let (xi, yi) = points[i];
                    let (xj, yj) = points[(i + 1) % n];
                    if (yi > py) != (yj > py) && px < (xj - xi) * (py - yi) / (yj - yi) + xi {
                        inside = !inside;
                    }
                }
                inside.then_some(t)
            }
            Geom::Patch { v0, n, .. } => {
                let nd = n.dot(d);
                if nd == 0.0 {
                    return None;
                }
                let t = n.dot(*v0 - o) / nd;
                if !(t > eps) {
                    return None;
                }
                let (beta, gamma) = self.barycentric(o + d * t)?;
                (beta >= 0.0 && gamma >= 0.0 && beta + gamma <= 1.0).then_some(t)
            }
        }
    }

    /// Barycentric `(β, γ)` of a point in a patch's plane.
    fn barycentric(&self, p: DVec3) -> Option<(f64, f64)> {
        let Geom::Patch {
            v0, e1, e2, n, nn, ..
        } = &self.geom
        else {
            return None;
        };
        let q = p - *v0;
        Some((q.cross(*e2).dot(*n) / nn, e1.cross(q).dot(*n) / nn))
    }

    /// The unit surface normal at a point on the primitive, before any flip towards the
    /// viewer (outward for spheres and cones, the vertices' winding for polygons, the
    /// interpolated vertex normal for patches).
    pub fn normal(&self, p: DVec3) -> DVec3 {
        match &self.geom {
            Geom::Sphere { center, radius } => (p - *center) / *radius,
            Geom::Cone {
                base, axis, slope, ..
            } => {
                let x = p - *base;
                let rho = x - *axis * x.dot(*axis);
                let len = rho.length();
                let g = if len > 0.0 {
                    rho / len - *axis * *slope
                } else {
                    // On the axis (a pointed apex): the axis is the only sensible answer.
                    -*axis * slope.signum()
                };
                g.normalize_or(*axis)
            }
            Geom::Polygon { normal, .. } => *normal,
            Geom::Patch { n, normals, .. } => {
                let geometric = n.normalize_or(DVec3::Z);
                match self.barycentric(p) {
                    Some((beta, gamma)) => {
                        ((1.0 - beta - gamma) * normals[0] + beta * normals[1] + gamma * normals[2])
                            .normalize_or(geometric)
                    }
                    None => geometric,
                }
            }
        }
    }
}

type PreparedPolygon = (DVec3, f64, Vec<(f64, f64)>, (usize, usize));

fn prepare_polygon(vertices: &[DVec3]) -> PreparedPolygon {
    let degenerate = (DVec3::ZERO, 0.0, Vec::new(), (0, 1));
    if vertices.len() < 3 {
        return degenerate;
    }
    let raw = (vertices[1] - vertices[0]).cross(vertices[2] - vertices[0]);
    let len = raw.length();
    if !(len > 0.0 && len.is_finite()) {
        return degenerate;
    }
    let normal = raw / len;
    let a = normal.abs();
    // Drop the largest component (the first of equal ones, in x, y, z order).
    let drop = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let axes = match drop {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let points = vertices.iter().map(|v| (v[axes.0], v[axes.1])).collect();
    (normal, normal.dot(vertices[0]), points, axes)
}
