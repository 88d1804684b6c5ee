//! The reference renderer: ground truth for the firmware's images.
//!
//! An independent implementation, in `f64` with `glam`, of the shading model of
//! `docs/ray-tracer.md` — its camera, its four primitives with the nearest hit beyond ε and
//! the lower-object-id tie break, normals flipped towards the ray's origin, MTV's shading
//! (diffuse, white highlight, shadow rays that any object blocks, reflection weighted by
//! `ks`, refraction by `kt`, depth limit 5, minimum weight 0.01, brightness
//! `1/√(lights)`), and its pixel conversion to 8-bit grey or RGB.
//!
//! A bounding-volume hierarchy (module `bvh`) makes large scenes (SPD balls at size factor 4,
//! 7382 primitives) quick; it never changes an answer. Rendering with several threads
//! gives the same bytes as with one: every pixel is computed from its `(x, y)` alone.

// `!(x > 0.0)` is deliberate: it is also true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod bvh;
mod prim;

use glam::DVec3;

use crate::image::{channel_to_u8, grey_from_rgb, Image, PixelFormat};
use crate::scene::Scene;
use prim::Prim;

/// The largest recursion limit [`Options::max_level`] may set (it bounds the stack).
pub const MAX_LEVEL_LIMIT: u32 = 64;

/// Settings of the reference renderer.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Self-intersection epsilon: hits count only at `t > epsilon` (scene units).
    pub epsilon: f64,
    /// Recursion limit: a ray at this level returns black (the eye ray is level 0).
    /// Values above [`MAX_LEVEL_LIMIT`] are taken as that limit.
    pub max_level: u32,
    /// Reflected and transmitted rays are traced only when their weight exceeds this.
    pub min_weight: f64,
    /// Output pixel format.
    pub format: PixelFormat,
    /// Worker threads for [`Renderer::render`] (1 = the calling thread only). The image
    /// does not depend on it.
    pub threads: usize,
}

impl Default for Options {
    /// ε = 1e-4, depth 5, minimum weight 0.01, grey pixels, one thread.
    fn default() -> Self {
        Options {
            epsilon: 1e-4,
            max_level: 5,
            min_weight: 0.01,
            format: PixelFormat::Grey,
            threads: 1,
        }
    }
}

/// A ray: origin and unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: DVec3,
    /// Direction (unit length).
    pub dir: DVec3,
}

/// The nearest hit of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray.
    pub t: f64,
    /// Object id of the primitive hit.
    pub object_id: u32,
    prim: usize,
}

/// Counts of rays traced (for statistics and tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RayCounts {
    /// Rays passed to `trace` (eye, reflected and refracted) below the depth limit.
    pub rays: u64,
    /// Shadow rays cast.
    pub shadow: u64,
}

/// A scene prepared for rendering at one image size.
#[derive(Debug, Clone)]
pub struct Renderer {
    prims: Vec<Prim>,
    bvh: bvh::Bvh,
    lights: Vec<DVec3>,
    brightness: f64,
    background: DVec3,
    from: DVec3,
    view: DVec3,
    right: DVec3,
    up: DVec3,
    pitch: f64,
    width: u32,
    height: u32,
    opts: Options,
}

impl Renderer {
    /// Prepares `scene` for a `width`×`height` image (the scene's own resolution is not
    /// used). The camera follows `docs/ray-tracer.md`: `up` is re-orthogonalised, the
    /// angle spans the image height, pixels are square.
    pub fn new(scene: &Scene, width: u32, height: u32, opts: &Options) -> Renderer {
        let mut prims: Vec<Prim> = scene
            .objects
            .iter()
            .map(|o| Prim::new(o, scene.surface_of(o)))
            .collect();
        let bvh = bvh::Bvh::build(&mut prims);
        let cam = &scene.camera;
        let view = (cam.at - cam.from).normalize();
        let right = view.cross(cam.up).normalize();
        let up = right.cross(view);
        let h = (cam.angle.to_radians() / 2.0).tan();
        Renderer {
            prims,
            bvh,
            lights: scene.lights.iter().map(|l| l.position).collect(),
            brightness: scene.brightness(),
            background: scene.background,
            from: cam.from,
            view,
            right,
            up,
            pitch: 2.0 * h / height as f64,
            width,
            height,
            opts: opts.clone(),
        }
    }

    /// Image width.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The eye ray through the centre of pixel `(x, y)` (x left to right, y top to
    /// bottom), computed from `(x, y)` alone.
    pub fn primary_ray(&self, x: u32, y: u32) -> Ray {
        let px = (x as f64 + 0.5 - self.width as f64 / 2.0) * self.pitch;
        let py = (self.height as f64 / 2.0 - y as f64 - 0.5) * self.pitch;
        Ray {
            origin: self.from,
            dir: (self.view + px * self.right + py * self.up).normalize(),
        }
    }

    /// The colour of pixel `(x, y)` before clamping and conversion.
    pub fn trace_pixel(&self, x: u32, y: u32) -> DVec3 {
        self.trace(&self.primary_ray(x, y), 0, 1.0, &mut RayCounts::default())
    }

    /// The colour of pixel `(x, y)` and the rays it took.
    pub fn trace_pixel_counted(&self, x: u32, y: u32) -> (DVec3, RayCounts) {
        let mut c = RayCounts::default();
        let col = self.trace(&self.primary_ray(x, y), 0, 1.0, &mut c);
        (col, c)
    }

    /// Pixel `(x, y)` as 8-bit RGB.
    pub fn pixel_rgb(&self, x: u32, y: u32) -> [u8; 3] {
        let c = self.trace_pixel(x, y);
        [channel_to_u8(c.x), channel_to_u8(c.y), channel_to_u8(c.z)]
    }

    /// Pixel `(x, y)` as 8-bit grey.
    pub fn pixel_grey(&self, x: u32, y: u32) -> u8 {
        let [r, g, b] = self.pixel_rgb(x, y);
        grey_from_rgb(r, g, b)
    }

    /// The nearest hit of a ray at `t > ε`, ties to the lower object id.
    pub fn nearest(&self, ray: &Ray) -> Option<Hit> {
        let eps = self.opts.epsilon;
        let mut best: Option<Hit> = None;
        let best_t = std::cell::Cell::new(f64::INFINITY);
        self.bvh.traverse(
            ray.origin,
            ray.dir,
            || best_t.get(),
            |i| {
                let p = &self.prims[i];
                if let Some(t) = p.intersect(ray.origin, ray.dir, eps) {
                    if better(t, p.id, best.as_ref()) {
                        best = Some(Hit {
                            t,
                            object_id: p.id,
                            prim: i,
                        });
                        best_t.set(t);
                    }
                }
                false
            },
        );
        best
    }

    /// [`Renderer::nearest`] by testing every primitive, without the hierarchy.
    pub fn nearest_linear(&self, ray: &Ray) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (i, p) in self.prims.iter().enumerate() {
            if let Some(t) = p.intersect(ray.origin, ray.dir, self.opts.epsilon) {
                if better(t, p.id, best.as_ref()) {
                    best = Some(Hit {
                        t,
                        object_id: p.id,
                        prim: i,
                    });
                }
            }
        }
        best
    }

    /// True when some object is hit at `ε < t < dist` along `(origin, dir)`.
    pub fn occluded(&self, origin: DVec3, dir: DVec3, dist: f64) -> bool {
        let eps = self.opts.epsilon;
        let mut hit = false;
        self.bvh.traverse(
            origin,
            dir,
            || dist,
            |i| {
                if let Some(t) = self.prims[i].intersect(origin, dir, eps) {
                    if t < dist {
                        hit = true;
                    }
                }
                hit
            },
        );
        hit
    }

    /// `trace(ray, level, weight)` of `docs/ray-tracer.md`.
    pub fn trace(&self, ray: &Ray, level: u32, weight: f64, counts: &mut RayCounts) -> DVec3 {
        if level >= self.opts.max_level.min(MAX_LEVEL_LIMIT) {
            return DVec3::ZERO;
        }
        counts.rays += 1;
        let Some(hit) = self.nearest(ray) else {
            return self.background;
        };
        let prim = &self.prims[hit.prim];
        let d = ray.dir;
        let p = ray.origin + hit.t * d;
        let n0 = prim.normal(p);
        let entering = n0.dot(d) < 0.0;
        let n = if n0.dot(d) > 0.0 { -n0 } else { n0 };
        let s = &prim.surface;
        let r = d - 2.0 * n.dot(d) * n;

        let mut col = DVec3::ZERO;
        for &lp in &self.lights {
            let lv = lp - p;
            let dist = lv.length();
            if !(dist > 0.0) {
                continue;
            }
            let l = lv / dist;
            let nl = n.dot(l);
            if !(nl > 0.0) {
                continue;
            }
            counts.shadow += 1;
            if self.occluded(p, l, dist) {
                continue;
            }
            col += s.kd * nl * self.brightness * s.color;
            let spec = r.dot(l);
            if s.shine > 1e-6 && spec > 1e-6 {
                col += DVec3::splat(spec.powf(s.shine) * self.brightness);
            }
        }
        if s.ks * weight > self.opts.min_weight {
            let refl = Ray { origin: p, dir: r };
            col += s.ks * self.trace(&refl, level + 1, s.ks * weight, counts);
        }
        if s.kt * weight > self.opts.min_weight {
            let (n1, n2) = if entering { (1.0, s.ior) } else { (s.ior, 1.0) };
            let eta = n1 / n2;
            let c1 = -n.dot(d);
            let c2sq = 1.0 - eta * eta * (1.0 - c1 * c1);
            if c2sq >= 0.0 {
                let t = eta * d + (eta * c1 - c2sq.sqrt()) * n;
                let refr = Ray { origin: p, dir: t };
                col += s.kt * self.trace(&refr, level + 1, s.kt * weight, counts);
            }
        }
        col
    }

    fn render_row(&self, y: u32, out: &mut [u8]) {
        let ch = self.opts.format.channels();
        for x in 0..self.width {
            let [r, g, b] = self.pixel_rgb(x, y);
            let i = x as usize * ch;
            match self.opts.format {
                PixelFormat::Grey => out[i] = grey_from_rgb(r, g, b),
                PixelFormat::Rgb => out[i..i + 3].copy_from_slice(&[r, g, b]),
            }
        }
    }

    /// Renders the whole image in the format of the options, on `options.threads`
    /// threads (rows interleaved; the bytes do not depend on the thread count).
    pub fn render(&self) -> Image {
        let ch = self.opts.format.channels();
        let row_len = self.width as usize * ch;
        let mut data = vec![0u8; row_len * self.height as usize];
        let threads = self
            .opts
            .threads
            .clamp(1, 64)
            .min(self.height.max(1) as usize);
        if threads <= 1 || row_len == 0 {
            for (y, row) in data.chunks_mut(row_len.max(1)).enumerate() {
                self.render_row(y as u32, row);
            }
        } else {
            let mut rows: Vec<(usize, &mut [u8])> = data.chunks_mut(row_len).enumerate().collect();
            let mut groups: Vec<Vec<(usize, &mut [u8])>> =
                (0..threads).map(|_| Vec::new()).collect();
            for (k, row) in rows.drain(..).enumerate() {
                groups[k % threads].push(row);
            }
            std::thread::scope(|s| {
                for group in groups {
                    s.spawn(move || {
                        for (y, row) in group {
                            self.render_row(y as u32, row);
                        }
                    });
                }
            });
        }
        // The buffer length matches by construction.
        Image::from_raw(self.opts.format, self.width, self.height, data)
            .unwrap_or_else(|_| Image::new(self.opts.format, self.width, self.height))
    }
}

/// Is a hit at `t` on object `id` better than `best`? Nearer wins; at equal `t` the lower
/// object id wins.
fn better(t: f64, id: u32, best: Option<&Hit>) -> bool {
    match best {
        None => true,
        Some(b) => t < b.t || (t == b.t && id < b.object_id),
    }
}

/// Renders `scene` at `width`×`height` with `options` (see [`Renderer`]).
pub fn render(scene: &Scene, width: u32, height: u32, options: &Options) -> Image {
    Renderer::new(scene, width, height, options).render()
}
