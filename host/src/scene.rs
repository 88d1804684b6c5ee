//! Host-side scene description: what an NFF file (or the SPD generator) says.
//!
//! A [`Scene`] holds the camera, the background colour, the lights, the surfaces (one per
//! NFF `f` entity, in file order) and the objects. Every object carries its **object id**
//! — its position in the file counting from 1 (`docs/ray-tracer.md`, "Scene") — and the
//! index of the surface that was current when it was read.
//!
//! The types are plain data: the NFF reader (`crate::nff`) checks what it reads, the
//! renderers read it, and the animation code moves objects with [`Scene::move_object`] and
//! friends. Ids never change when objects move.

use glam::DVec3;

/// The viewpoint of NFF's `v` entity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub from: DVec3,
    /// The point at the centre of the image.
    pub at: DVec3,
    /// Up direction (need not be unit length nor perpendicular to the view).
    pub up: DVec3,
    /// Full vertical field of view in degrees.
    pub angle: f64,
    /// The hither (near) plane distance, read and ignored by the renderers
    /// (`docs/ray-tracer.md`, "Camera").
    pub hither: f64,
    /// Resolution named in the file, `(x, y)`; a run's `--size` overrides it.
    pub resolution: (u32, u32),
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            from: DVec3::new(0.0, 0.0, 10.0),
            at: DVec3::ZERO,
            up: DVec3::Y,
            angle: 45.0,
            hither: 1.0,
            resolution: (512, 512),
        }
    }
}

/// A positional white light (an NFF light colour is read and ignored).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Position in scene units.
    pub position: DVec3,
}

/// Shading parameters of NFF's `f` entity: `f r g b Kd Ks Shine T ior`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// Surface colour, components usually in 0…1.
    pub color: DVec3,
    /// Diffuse coefficient.
    pub kd: f64,
    /// Specular (mirror reflection) coefficient.
    pub ks: f64,
    /// Phong exponent of the white highlight.
    pub shine: f64,
    /// Transmission coefficient.
    pub kt: f64,
    /// Index of refraction.
    pub ior: f64,
}

impl Default for Surface {
    /// White, fully diffuse, no highlight, opaque: the surface the NFF reader gives objects
    /// that come before any `f` entity (with a warning).
    fn default() -> Self {
        Surface {
            color: DVec3::ONE,
            kd: 1.0,
            ks: 0.0,
            shine: 0.0,
            kt: 0.0,
            ior: 1.0,
        }
    }
}

/// The geometry of one object.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// `s cx cy cz r`.
    Sphere {
        /// Centre.
        center: DVec3,
        /// Radius, > 0.
        radius: f64,
    },
    /// `c` base and apex with radii; a cylinder when the radii are equal. No end caps.
    Cone {
        /// Centre of the base disc.
        base: DVec3,
        /// Radius at the base, ≥ 0.
        base_radius: f64,
        /// Centre of the apex disc.
        apex: DVec3,
        /// Radius at the apex, ≥ 0.
        apex_radius: f64,
    },
    /// `p n` with `n ≥ 3` vertices; the plane is that of the first three.
    Polygon {
        /// Vertices in file order.
        vertices: Vec<DVec3>,
    },
    /// `pp 3`: a triangle with a normal per vertex (Phong-interpolated).
    Patch {
        /// The three vertices.
        vertices: [DVec3; 3],
        /// The normal given at each vertex (as read, not normalised).
        normals: [DVec3; 3],
    },
}

impl Shape {
    /// The entity keyword of this shape in NFF (`s`, `c`, `p`, `pp`).
    pub fn keyword(&self) -> &'static str {
        match self {
            Shape::Sphere { .. } => "s",
            Shape::Cone { .. } => "c",
            Shape::Polygon { .. } => "p",
            Shape::Patch { .. } => "pp",
        }
    }

    /// A readable name of the shape kind ("sphere", "cone", "polygon", "patch").
    pub fn kind_name(&self) -> &'static str {
        match self {
            Shape::Sphere { .. } => "sphere",
            Shape::Cone { .. } => "cone",
            Shape::Polygon { .. } => "polygon",
            Shape::Patch { .. } => "patch",
        }
    }

    /// The point the animation code moves: a sphere's centre, the midpoint of a cone's
    /// axis, the mean of a polygon's or patch's vertices.
    pub fn center(&self) -> DVec3 {
        match self {
            Shape::Sphere { center, .. } => *center,
            Shape::Cone { base, apex, .. } => (*base + *apex) * 0.5,
            Shape::Polygon { vertices } => {
                if vertices.is_empty() {
                    DVec3::ZERO
                } else {
                    vertices.iter().copied().sum::<DVec3>() / vertices.len() as f64
                }
            }
            Shape::Patch { vertices, .. } => (vertices[0] + vertices[1] + vertices[2]) / 3.0,
        }
    }

    /// Moves the shape by `delta` (normals are unchanged).
    pub fn translate(&mut self, delta: DVec3) {
        match self {
            Shape::Sphere { center, .. } => *center += delta,
            Shape::Cone { base, apex, .. } => {
                *base += delta;
                *apex += delta;
            }
            Shape::Polygon { vertices } => vertices.iter_mut().for_each(|v| *v += delta),
            Shape::Patch { vertices, .. } => vertices.iter_mut().for_each(|v| *v += delta),
        }
    }

    /// The tight axis-aligned bounding box of the shape. A cone's box is the union of the
    /// boxes of its two end discs, which is exact for a truncated cone.
    pub fn bounds(&self) -> Aabb {
        match self {
            Shape::Sphere { center, radius } => {
                let r = DVec3::splat(radius.abs());
                Aabb::new(*center - r, *center + r)
            }
            Shape::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
            } => {
                let axis = (*apex - *base).normalize_or_zero();
                // Half-extent of a disc of radius 1 perpendicular to `axis`, per world axis.
                let disc = if axis == DVec3::ZERO {
                    DVec3::ONE
                } else {
                    (DVec3::ONE - axis * axis).max(DVec3::ZERO).map(f64::sqrt)
                };
                let b = disc * base_radius.abs();
                let a = disc * apex_radius.abs();
                Aabb::new(*base - b, *base + b).union(&Aabb::new(*apex - a, *apex + a))
            }
            Shape::Polygon { vertices } => Aabb::from_points(vertices.iter().copied()),
            Shape::Patch { vertices, .. } => Aabb::from_points(vertices.iter().copied()),
        }
    }
}

/// One object of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Object id: position in the file, counting from 1.
    pub id: u32,
    /// Index into [`Scene::surfaces`] of the surface that applies to this object.
    pub surface: usize,
    /// The geometry.
    pub shape: Shape,
}

impl Object {
    /// See [`Shape::center`].
    pub fn center(&self) -> DVec3 {
        self.shape.center()
    }

    /// See [`Shape::bounds`].
    pub fn bounds(&self) -> Aabb {
        self.shape.bounds()
    }
}

/// An axis-aligned box. The empty box has `min = +∞`, `max = −∞`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: DVec3,
    /// Upper corner.
    pub max: DVec3,
}

impl Aabb {
    /// The empty box (the identity of [`Aabb::union`]).
    pub const EMPTY: Aabb = Aabb {
        min: DVec3::INFINITY,
        max: DVec3::NEG_INFINITY,
    };

    /// A box from two corners (taken component-wise, so their order does not matter).
    pub fn new(a: DVec3, b: DVec3) -> Aabb {
        Aabb {
            min: a.min(b),
            max: a.max(b),
        }
    }

    /// The smallest box holding every point (empty for no points).
    pub fn from_points(points: impl IntoIterator<Item = DVec3>) -> Aabb {
        points.into_iter().fold(Aabb::EMPTY, |b, p| b.with_point(p))
    }

    /// True when the box holds no point.
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y && self.min.z <= self.max.z)
    }

    /// The box grown to hold `p`.
    pub fn with_point(&self, p: DVec3) -> Aabb {
        Aabb {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// The smallest box holding both boxes.
    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    /// Centre point (meaningless for the empty box).
    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    /// Edge lengths (zero for the empty box).
    pub fn size(&self) -> DVec3 {
        if self.is_empty() {
            DVec3::ZERO
        } else {
            self.max - self.min
        }
    }

    /// True when `p` is inside or on the boundary.
    pub fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// True when the boxes share at least one point (touching counts).
    pub fn overlaps(&self, other: &Aabb) -> bool {
        self.min.cmple(other.max).all() && other.min.cmple(self.max).all()
    }

    /// The box grown by `margin` on every side.
    pub fn expanded(&self, margin: f64) -> Aabb {
        Aabb {
            min: self.min - DVec3::splat(margin),
            max: self.max + DVec3::splat(margin),
        }
    }
}

/// Why a scene edit was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SceneError {
    /// No object has this id.
    #[error("no object with id {0} (the scene has objects 1..={1})")]
    NoSuchObject(u32, usize),
    /// The surface index is out of range.
    #[error("no surface with index {0} (the scene has {1} surfaces)")]
    NoSuchSurface(usize, usize),
}

/// A whole scene.
///
/// Invariant kept by [`Scene::add_object`] and the NFF reader: `objects[i].id == i + 1`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The viewpoint.
    pub camera: Camera,
    /// Colour of rays that hit nothing (NFF default black).
    pub background: DVec3,
    /// Lights in file order.
    pub lights: Vec<Light>,
    /// Surfaces in file order, one per `f` entity.
    pub surfaces: Vec<Surface>,
    /// Objects in file order; `objects[i].id == i + 1`.
    pub objects: Vec<Object>,
}

impl Scene {
    /// An empty scene with the given camera.
    pub fn new(camera: Camera) -> Scene {
        Scene {
            camera,
            ..Scene::default()
        }
    }

    /// Appends a surface and returns its index.
    pub fn add_surface(&mut self, surface: Surface) -> usize {
        self.surfaces.push(surface);
        self.surfaces.len() - 1
    }

    /// Appends an object with the next id and returns that id.
    pub fn add_object(&mut self, surface: usize, shape: Shape) -> Result<u32, SceneError> {
        if surface >= self.surfaces.len() {
            return Err(SceneError::NoSuchSurface(surface, self.surfaces.len()));
        }
        let id = self.objects.len() as u32 + 1;
        self.objects.push(Object { id, surface, shape });
        Ok(id)
    }

    /// The object with this id.
    pub fn object(&self, id: u32) -> Option<&Object> {
        let i = (id as usize).checked_sub(1)?;
        match self.objects.get(i) {
            Some(o) if o.id == id => Some(o),
            _ => self.objects.iter().find(|o| o.id == id),
        }
    }

    /// The object with this id, mutably.
    pub fn object_mut(&mut self, id: u32) -> Option<&mut Object> {
        let i = (id as usize).checked_sub(1)?;
        if self.objects.get(i).is_some_and(|o| o.id == id) {
            self.objects.get_mut(i)
        } else {
            self.objects.iter_mut().find(|o| o.id == id)
        }
    }

    fn object_mut_or_err(&mut self, id: u32) -> Result<&mut Object, SceneError> {
        let n = self.objects.len();
        self.object_mut(id).ok_or(SceneError::NoSuchObject(id, n))
    }

    /// The surface of an object (the default surface if the index is out of range, which
    /// a scene built by this crate never has).
    pub fn surface_of(&self, object: &Object) -> Surface {
        self.surfaces
            .get(object.surface)
            .copied()
            .unwrap_or_default()
    }

    /// Moves object `id` by `delta`.
    pub fn move_object(&mut self, id: u32, delta: DVec3) -> Result<(), SceneError> {
        self.object_mut_or_err(id)?.shape.translate(delta);
        Ok(())
    }

    /// Moves object `id` so that its [`Shape::center`] is `center`.
    pub fn set_object_center(&mut self, id: u32, center: DVec3) -> Result<(), SceneError> {
        let o = self.object_mut_or_err(id)?;
        let delta = center - o.shape.center();
        o.shape.translate(delta);
        Ok(())
    }

    /// Bounding box of object `id`.
    pub fn object_bounds(&self, id: u32) -> Option<Aabb> {
        self.object(id).map(Object::bounds)
    }

    /// Bounding box of all objects (empty for a scene with no objects).
    pub fn bounds(&self) -> Aabb {
        self.objects
            .iter()
            .fold(Aabb::EMPTY, |b, o| b.union(&o.bounds()))
    }

    /// Light brightness of the shading model: `1/√(number of lights)`; 0 with no lights.
    pub fn brightness(&self) -> f64 {
        if self.lights.is_empty() {
            0.0
        } else {
            1.0 / (self.lights.len() as f64).sqrt()
        }
    }

    /// Number of objects of each kind: `(spheres, cones, polygons, patches)`.
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        let mut c = (0, 0, 0, 0);
        for o in &self.objects {
            match o.shape {
                Shape::Sphere { .. } => c.0 += 1,
                Shape::Cone { .. } => c.1 += 1,
                Shape::Polygon { .. } => c.2 += 1,
                Shape::Patch { .. } => c.3 += 1,
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_bounds_are_exact_for_axis_aligned_cylinder() {
        let s = Shape::Cone {
            base: DVec3::new(0.0, 0.0, 0.0),
            base_radius: 1.0,
            apex: DVec3::new(0.0, 2.0, 0.0),
            apex_radius: 1.0,
        };
        let b = s.bounds();
        assert_eq!(b.min, DVec3::new(-1.0, 0.0, -1.0));
        assert_eq!(b.max, DVec3::new(1.0, 2.0, 1.0));
    }

    #[test]
    fn move_and_lookup_by_id() {
        let mut sc = Scene::default();
        let f = sc.add_surface(Surface::default());
        let a = sc
            .add_object(
                f,
                Shape::Sphere {
                    center: DVec3::ZERO,
                    radius: 1.0,
                },
            )
            .unwrap();
        let b = sc
            .add_object(
                f,
                Shape::Polygon {
                    vertices: vec![DVec3::ZERO, DVec3::X, DVec3::Y],
                },
            )
            .unwrap();
        assert_eq!((a, b), (1, 2));
        sc.move_object(1, DVec3::new(1.0, 2.0, 3.0)).unwrap();
        assert_eq!(sc.object(1).unwrap().center(), DVec3::new(1.0, 2.0, 3.0));
        sc.set_object_center(2, DVec3::splat(5.0)).unwrap();
        assert!((sc.object(2).unwrap().center() - DVec3::splat(5.0)).length() < 1e-12);
        assert!(sc.move_object(3, DVec3::ONE).is_err());
        assert!(sc.object(0).is_none());
        assert_eq!(
            sc.object_bounds(1).unwrap(),
            Aabb::new(DVec3::new(0.0, 1.0, 2.0), DVec3::new(2.0, 3.0, 4.0))
        );
        assert!(sc
            .add_object(
                7,
                Shape::Sphere {
                    center: DVec3::ZERO,
                    radius: 1.0
                }
            )
            .is_err());
    }
}
