//! The scene record: view, lights, surfaces, settings, and the shadow cache.
//!
//! What MTV kept in globals (`data.c`: the viewpoint, `Lights[]`, the surfaces,
//! `rayeps`, `minweight`, `maxlevel`, the background colour) lives here in one record
//! in emulated memory, with tables that [`Scene::create`] allocates from an arena. The
//! node program fills it from the scene messages the root sends; tests and the
//! integration adapter fill it from host values.

use crate::arena::Arena;
use crate::error::Error;
use crate::layout::{self, at, scene as rec, Surface, View};
use crate::vec::Vec3;
use c40::memmap::Addr;
use c40::{rts, Machine, Scalar};

/// MTV's `MAXLEVEL`: a ray at this recursion level returns black (the eye ray is level
/// 0, so five levels, SPD's "depth 5").
pub const MAX_LEVEL: u32 = 5;

/// The largest recursion limit a scene may ask for (it bounds the host stack).
pub const MAX_LEVEL_LIMIT: u32 = 16;

/// Most lights a scene may have (SPD's scenes have at most 7; MTV's `MAXLIGHTS` was a
/// small constant too). It bounds the work a corrupt scene record can cause.
pub const MAX_LIGHTS: u32 = 1024;

/// The default self-intersection ε (`docs/ray-tracer.md`, "Intersection").
pub const DEFAULT_EPSILON: f64 = 1e-4;

/// MTV's `minweight`: reflected and transmitted rays are traced only above this weight.
pub const DEFAULT_MIN_WEIGHT: f64 = 0.01;

/// The NFF `v` entity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera<S> {
    /// Eye position.
    pub from: Vec3<S>,
    /// The point at the image centre.
    pub at: Vec3<S>,
    /// Up direction (need not be unit length nor perpendicular to the view).
    pub up: Vec3<S>,
    /// Full vertical field of view in degrees.
    pub angle: S,
}

/// A scene record in emulated memory and the addresses of its tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scene {
    /// Address of the scene record.
    pub addr: Addr,
    /// Address of the view record.
    pub view: Addr,
    /// Number of lights.
    pub nlights: u32,
    /// Address of the light table.
    pub lights: Addr,
    /// Number of surfaces.
    pub nsurfaces: u32,
    /// Address of the surface table.
    pub surfaces: Addr,
    /// Address of the shadow cache (`nlights × max_level` words).
    pub cache: Addr,
    /// Recursion limit.
    pub max_level: u32,
}

impl Scene {
    /// Allocates a scene record with tables for `nlights` lights and `nsurfaces`
    /// surfaces from `arena`, with recursion limit `max_level` (≤ [`MAX_LEVEL_LIMIT`]),
    /// ε = 1e-4, minimum weight 0.01, a black background, brightness `1/√nlights`, all
    /// lights at the origin, all surfaces black, and no view yet.
    pub fn create<S: Scalar, M: Machine>(
        m: &mut M,
        arena: &mut Arena,
        nlights: u32,
        nsurfaces: u32,
        max_level: u32,
    ) -> Result<Scene, Error> {
        if max_level > MAX_LEVEL_LIMIT {
            return Err(Error::BadIndex {
                what: "max level",
                index: max_level,
                count: MAX_LEVEL_LIMIT,
            });
        }
        if nlights > MAX_LIGHTS {
            return Err(Error::BadIndex {
                what: "light count",
                index: nlights,
                count: MAX_LIGHTS,
            });
        }
        let w = layout::w::<S>();
        let words = crate::footprint::scene_words(nlights, nsurfaces, max_level, w);
        if words > arena.available() as u64 {
            return Err(Error::OutOfMemory(crate::arena::ArenaError {
                needed: u32::try_from(words).unwrap_or(u32::MAX),
                available: arena.available(),
            }));
        }
        // The sizes fit in the arena, so none of these products overflows.
        let addr = arena.alloc(rec::words(w))?;
        let view = arena.alloc(layout::view::words(w))?;
        let lights = arena.alloc(nlights * layout::light::words(w))?;
        let surfaces = arena.alloc(nsurfaces * layout::surface::words(w))?;
        let cache = arena.alloc(nlights * max_level)?;
        m.write(at(addr, rec::MAGIC_WORD), rec::MAGIC);
        m.write(at(addr, rec::WORDS_PER_SCALAR), w);
        m.write(at(addr, rec::NLIGHTS), nlights);
        m.write(at(addr, rec::LIGHTS), lights);
        m.write(at(addr, rec::NSURFACES), nsurfaces);
        m.write(at(addr, rec::SURFACES), surfaces);
        m.write(at(addr, rec::CACHE), cache);
        m.write(at(addr, rec::MAX_LEVEL), max_level);
        m.write(at(addr, rec::VIEW), view);
        m.write(at(addr, rec::FLAGS), 0);
        Vec3::<S>::zero().store(m, at(addr, rec::BACKGROUND));
        // MTV: light_brightness = 1/sqrt(nLights), computed once after parsing.
        let brightness = if nlights == 0 {
            S::zero()
        } else {
            S::one() / S::from_i32(nlights.min(i32::MAX as u32) as i32).sqrt()
        };
        m.store(at(addr, rec::brightness(w)), brightness);
        m.store(at(addr, rec::epsilon(w)), S::from_f64(DEFAULT_EPSILON));
        m.store(
            at(addr, rec::min_weight(w)),
            S::from_f64(DEFAULT_MIN_WEIGHT),
        );
        for i in 0..nlights {
            Vec3::<S>::zero().store(m, at(lights, i * layout::light::words(w)));
        }
        let black = Surface {
            color: Vec3::<S>::zero(),
            kd: S::zero(),
            ks: S::zero(),
            shine: S::zero(),
            kt: S::zero(),
            ior: S::one(),
        };
        for i in 0..nsurfaces {
            black.store(m, at(surfaces, i * layout::surface::words(w)));
        }
        for i in 0..nlights * max_level {
            m.write(at(cache, i), 0);
        }
        Ok(Scene {
            addr,
            view,
            nlights,
            lights,
            nsurfaces,
            surfaces,
            cache,
            max_level,
        })
    }

    /// Reads the scene record at `addr`, checking its magic word and that it was
    /// written with the same scalar width as `S`.
    pub fn open<S: Scalar, M: Machine>(m: &mut M, addr: Addr) -> Result<Scene, Error> {
        if m.read(at(addr, rec::MAGIC_WORD)) != rec::MAGIC
            || m.read(at(addr, rec::WORDS_PER_SCALAR)) != layout::w::<S>()
        {
            return Err(Error::NotAScene { addr });
        }
        let max_level = m.read(at(addr, rec::MAX_LEVEL));
        if max_level > MAX_LEVEL_LIMIT {
            return Err(Error::BadRecord {
                addr,
                word: max_level,
                what: "max level above the limit",
            });
        }
        let nlights = m.read(at(addr, rec::NLIGHTS));
        if nlights > MAX_LIGHTS {
            return Err(Error::BadRecord {
                addr,
                word: nlights,
                what: "more lights than MAX_LIGHTS",
            });
        }
        Ok(Scene {
            addr,
            view: m.read(at(addr, rec::VIEW)),
            nlights,
            lights: m.read(at(addr, rec::LIGHTS)),
            nsurfaces: m.read(at(addr, rec::NSURFACES)),
            surfaces: m.read(at(addr, rec::SURFACES)),
            cache: m.read(at(addr, rec::CACHE)),
            max_level,
        })
    }

    /// Sets the view for a `width`×`height` image: the camera of `docs/ray-tracer.md`
    /// (`d = normalize(at − from)`, `r = normalize(d × up)`, `u = r × d`,
    /// `pitch = 2·tan(angle/2)/height`), computed with the scalar type and
    /// `c40::rts::tan`.
    pub fn set_view<S: Scalar, M: Machine>(
        &self,
        m: &mut M,
        camera: &Camera<S>,
        width: u32,
        height: u32,
    ) -> Result<(), Error> {
        const LIMIT: u32 = 65_536;
        if width == 0 || height == 0 || width > LIMIT || height > LIMIT {
            return Err(Error::NoView);
        }
        let zero = S::zero();
        let view = camera.at - camera.from;
        if !(view.length() > zero) {
            return Err(Error::Degenerate {
                what: "view: from and at coincide",
                id: 0,
            });
        }
        let d = view.normalize();
        let right = d.cross(camera.up);
        if !(right.length() > zero) {
            return Err(Error::Degenerate {
                what: "view: up is zero or parallel to the view direction",
                id: 0,
            });
        }
        let r = right.normalize();
        let u = r.cross(d);
        // f64::to_radians multiplies by π/180; the reference halves afterwards.
        let half = camera.angle * S::from_f64(core::f64::consts::PI / 180.0) / S::from_f64(2.0);
        let h = rts::tan(half);
        let two = S::from_f64(2.0);
        let v = View {
            from: camera.from,
            dir: d,
            right: r,
            up: u,
            pitch: two * h / S::from_i32(height as i32),
            x_offset: S::from_f64(0.5) - S::from_i32(width as i32) / two,
            y_offset: S::from_i32(height as i32) / two - S::from_f64(0.5),
            width,
            height,
        };
        v.store(m, self.view);
        let flags = m.read(at(self.addr, rec::FLAGS));
        m.write(at(self.addr, rec::FLAGS), flags | rec::FLAG_VIEW);
        Ok(())
    }

    /// Sets the position of light `index`.
    pub fn set_light<S: Scalar, M: Machine>(
        &self,
        m: &mut M,
        index: u32,
        position: Vec3<S>,
    ) -> Result<(), Error> {
        if index >= self.nlights {
            return Err(Error::BadIndex {
                what: "light",
                index,
                count: self.nlights,
            });
        }
        position.store(m, self.light_addr::<S>(index));
        Ok(())
    }

    /// Sets surface `index`.
    pub fn set_surface<S: Scalar, M: Machine>(
        &self,
        m: &mut M,
        index: u32,
        surface: &Surface<S>,
    ) -> Result<(), Error> {
        if index >= self.nsurfaces {
            return Err(Error::BadIndex {
                what: "surface",
                index,
                count: self.nsurfaces,
            });
        }
        surface.store(m, self.surface_addr::<S>(index));
        Ok(())
    }

    /// Sets the background colour (rays that hit nothing).
    pub fn set_background<S: Scalar, M: Machine>(&self, m: &mut M, color: Vec3<S>) {
        color.store(m, at(self.addr, rec::BACKGROUND));
    }

    /// Sets the self-intersection ε: hits count only at `t > ε`.
    pub fn set_epsilon<S: Scalar, M: Machine>(&self, m: &mut M, epsilon: S) {
        m.store(at(self.addr, rec::epsilon(layout::w::<S>())), epsilon);
    }

    /// Sets the minimum weight of reflected and transmitted rays.
    pub fn set_min_weight<S: Scalar, M: Machine>(&self, m: &mut M, min_weight: S) {
        m.store(at(self.addr, rec::min_weight(layout::w::<S>())), min_weight);
    }

    /// Address of light `index`'s record (not checked).
    pub fn light_addr<S: Scalar>(&self, index: u32) -> Addr {
        at(
            self.lights,
            index.wrapping_mul(layout::light::words(layout::w::<S>())),
        )
    }

    /// Address of surface `index`'s record (not checked).
    pub fn surface_addr<S: Scalar>(&self, index: u32) -> Addr {
        at(
            self.surfaces,
            index.wrapping_mul(layout::surface::words(layout::w::<S>())),
        )
    }

    /// True when the view has been set.
    pub fn has_view<M: Machine>(&self, m: &mut M) -> bool {
        m.read(at(self.addr, rec::FLAGS)) & rec::FLAG_VIEW != 0
    }
}

/// The settings of a scene record, loaded once per block into host locals (the C
/// program's globals).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Settings<S> {
    pub background: Vec3<S>,
    pub brightness: S,
    pub epsilon: S,
    pub min_weight: S,
}

impl<S: Scalar> Settings<S> {
    pub fn load<M: Machine>(m: &mut M, scene: &Scene) -> Self {
        let w = layout::w::<S>();
        Settings {
            background: Vec3::load(m, at(scene.addr, rec::BACKGROUND)),
            brightness: m.load(at(scene.addr, rec::brightness(w))),
            epsilon: m.load(at(scene.addr, rec::epsilon(w))),
            min_weight: m.load(at(scene.addr, rec::min_weight(w))),
        }
    }
}
