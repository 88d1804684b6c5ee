//! The scene as the PC sends it: the PC → root message stream of `docs/protocol.md`
//! ("Start-up: PC → root"), as words.
//!
//! In order: `FROM`, `AT`, `UP`, `ANGLE`, `RES`, `BKGND`, one `LITE` per light, one
//! `SURF` per surface, `BOUNDS`, the objects in id order (`SPHRE`, `CON`, `POLY`,
//! `PATCH`), then `START` with the run's parameters. Every message is a four-word header
//! (destination = the root, type, source = [`PC`], payload length) and its payload.
//! Scalars are written in the format of the scalar the firmware runs with
//! (`S::from_f64(x).to_words()`, `S::WORDS` words each): encode with the *unmetered*
//! type (`c40::F40` for the C40, `f32`, `f64`), since a metered scalar would charge the
//! encoding to whichever node happens to be running.
//!
//! [`decode`] reads such a stream back (for tests and the trace inspector).

use crate::scene::{Aabb, Scene, Shape};
use c40::Scalar;
use glam::DVec3;
use ppds_protocol::{Header, MsgType, HEADER_WORDS, PC};
use std::fmt;

/// Bits of the `START` flags word (`docs/protocol.md`, "`START` flags").
pub mod flags {
    /// Bit 0: RGB pixels (else grey).
    pub const RGB: u32 = 1 << 0;
    /// Bit 1: the thesis's local-first search shortcut (else the true nearest hit).
    pub const LOCAL_FIRST: u32 = 1 << 1;
    /// Bit 2: motion picture coherence (issue 6).
    pub const COHERENCE: u32 = 1 << 2;
    /// Bit 3: random motion chosen by the root from the seed (else the PC sends it).
    pub const RANDOM_MOTION: u32 = 1 << 3;
}

/// The parameters of `START`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartParams {
    /// Frames to render (at least 1).
    pub frames: u32,
    /// The [`flags`] word.
    pub flags: u32,
    /// Rows per block of the first frame (the thesis's `bk_side`).
    pub block_rows: u32,
    /// Pixels per block afterwards (`MAX_PIXS`).
    pub max_pixels: u32,
    /// Self-intersection epsilon, scene units.
    pub epsilon: f64,
    /// The run's seed.
    pub seed: u32,
    /// Motion speed (scene units per frame) of the random motion.
    pub speed: f64,
    /// START's first optional word: how many spheres the random motion moves (the first
    /// `n` of the root's mover table; 0 means all). `None` leaves it out (all move),
    /// unless `net_threshold` is given, which needs it written (as 0).
    pub moving: Option<u32>,
    /// START's second optional word: the illumination nets' threshold (thesis §5.2.2: a
    /// reflected or refracted contribution above it puts its source on the net). `None`
    /// leaves it out: the root's default (`ppds_root::DEFAULT_NET_THRESHOLD`).
    pub net_threshold: Option<f64>,
}

impl Default for StartParams {
    /// One frame, grey, true nearest hit, no coherence, random motion at speed 1; first
    /// blocks of 4 rows, later blocks of at most 256 pixels; ε = 1e-4 (the reference
    /// renderer's); seed 0.
    fn default() -> Self {
        StartParams {
            frames: 1,
            flags: flags::RANDOM_MOTION,
            block_rows: 4,
            max_pixels: 256,
            epsilon: 1e-4,
            seed: 0,
            speed: 1.0,
            moving: None,
            net_threshold: None,
        }
    }
}

/// What the encoder needs beyond the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EncodeOptions {
    /// The root's node id (the destination of every message).
    pub root: u32,
    /// Image size `(width, height)`; `None` takes the scene camera's resolution.
    pub size: Option<(u32, u32)>,
    /// The `START` parameters.
    pub start: StartParams,
}

/// Why a scene cannot be sent.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// The image has no pixels.
    EmptyImage {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// An object names a surface the scene does not have.
    NoSurface {
        /// The object's id.
        object: u32,
        /// The surface index it names.
        surface: usize,
        /// Surfaces in the scene.
        surfaces: usize,
    },
    /// A message would be longer than a length word can say.
    TooLong {
        /// What.
        what: String,
    },
    /// `START` asks for no frames.
    NoFrames,
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::EmptyImage { width, height } => {
                write!(f, "the image size {width}x{height} has no pixels")
            }
            EncodeError::NoSurface {
                object,
                surface,
                surfaces,
            } => write!(
                f,
                "object {object} uses surface {surface}, but the scene has {surfaces} surfaces"
            ),
            EncodeError::TooLong { what } => write!(f, "{what} is too long for one message"),
            EncodeError::NoFrames => f.write_str("a run needs at least one frame"),
        }
    }
}

impl std::error::Error for EncodeError {}

/// A message being built: payload words in the scalar format `S`.
struct Msg<S> {
    kind: MsgType,
    words: Vec<u32>,
    _s: std::marker::PhantomData<S>,
}

impl<S: Scalar> Msg<S> {
    fn new(kind: MsgType) -> Self {
        Msg {
            kind,
            words: Vec::new(),
            _s: std::marker::PhantomData,
        }
    }
    fn int(mut self, v: u32) -> Self {
        self.words.push(v);
        self
    }
    fn s(mut self, x: f64) -> Self {
        let w = S::from_f64(x).to_words();
        self.words.extend_from_slice(&w[..S::WORDS]);
        self
    }
    fn v3(self, v: DVec3) -> Self {
        self.s(v.x).s(v.y).s(v.z)
    }
    fn put(self, root: u32, out: &mut Vec<u32>) -> Result<(), EncodeError> {
        let len = u32::try_from(self.words.len()).map_err(|_| EncodeError::TooLong {
            what: format!("a {} message", self.kind),
        })?;
        out.extend_from_slice(&Header::new(root, self.kind, PC, len).words());
        out.extend_from_slice(&self.words);
        Ok(())
    }
}

/// A message from the PC to the root with a payload of raw words.
pub fn message(root: u32, kind: MsgType, payload: &[u32]) -> Vec<u32> {
    let mut v = Vec::with_capacity(HEADER_WORDS + payload.len());
    v.extend_from_slice(&Header::new(root, kind, PC, payload.len() as u32).words());
    v.extend_from_slice(payload);
    v
}

/// The `STOP` message that ends a run.
pub fn stop(root: u32) -> [u32; HEADER_WORDS] {
    Header::new(root, MsgType::Stop, PC, 0).words()
}

/// The bounds the PC sends in `BOUNDS`: the scene's bounding box, or a point at the
/// origin for a scene without objects (so the root never divides an infinite box).
pub fn scene_bounds(scene: &Scene) -> Aabb {
    let b = scene.bounds();
    if b.is_empty() || !b.min.is_finite() || !b.max.is_finite() {
        Aabb::new(DVec3::ZERO, DVec3::ZERO)
    } else {
        b
    }
}

/// The whole start-up stream for `scene`, in the scalar format `S`.
///
/// # Errors
/// An image without pixels, no frames, an object whose surface index is out of range,
/// or a polygon too large for one message.
pub fn encode_scene<S: Scalar>(
    scene: &Scene,
    opts: &EncodeOptions,
) -> Result<Vec<u32>, EncodeError> {
    let (width, height) = opts.size.unwrap_or(scene.camera.resolution);
    if width == 0 || height == 0 {
        return Err(EncodeError::EmptyImage { width, height });
    }
    if opts.start.frames == 0 {
        return Err(EncodeError::NoFrames);
    }
    let root = opts.root;
    let mut out = Vec::new();
    let cam = &scene.camera;
    Msg::<S>::new(MsgType::From)
        .v3(cam.from)
        .put(root, &mut out)?;
    Msg::<S>::new(MsgType::At).v3(cam.at).put(root, &mut out)?;
    Msg::<S>::new(MsgType::Up).v3(cam.up).put(root, &mut out)?;
    Msg::<S>::new(MsgType::Angle)
        .s(cam.angle)
        .put(root, &mut out)?;
    Msg::<S>::new(MsgType::Resolution)
        .int(width)
        .int(height)
        .put(root, &mut out)?;
    Msg::<S>::new(MsgType::Background)
        .v3(scene.background)
        .put(root, &mut out)?;
    for l in &scene.lights {
        Msg::<S>::new(MsgType::Light)
            .v3(l.position)
            .put(root, &mut out)?;
    }
    for s in &scene.surfaces {
        Msg::<S>::new(MsgType::Surface)
            .v3(s.color)
            .s(s.kd)
            .s(s.ks)
            .s(s.shine)
            .s(s.kt)
            .s(s.ior)
            .put(root, &mut out)?;
    }
    let b = scene_bounds(scene);
    Msg::<S>::new(MsgType::Bounds)
        .v3(b.min)
        .v3(b.max)
        .put(root, &mut out)?;
    for o in &scene.objects {
        if o.surface >= scene.surfaces.len() {
            return Err(EncodeError::NoSurface {
                object: o.id,
                surface: o.surface,
                surfaces: scene.surfaces.len(),
            });
        }
        let surface = o.surface as u32;
        let m = match &o.shape {
            Shape::Sphere { center, radius } => Msg::<S>::new(MsgType::Sphere)
                .int(o.id)
                .int(surface)
                .v3(*center)
                .s(*radius),
            Shape::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
            } => Msg::<S>::new(MsgType::Cone)
                .int(o.id)
                .int(surface)
                .v3(*base)
                .s(*base_radius)
                .v3(*apex)
                .s(*apex_radius),
            Shape::Polygon { vertices } => {
                let n = u32::try_from(vertices.len()).map_err(|_| EncodeError::TooLong {
                    what: format!("polygon {}", o.id),
                })?;
                vertices.iter().fold(
                    Msg::<S>::new(MsgType::Polygon)
                        .int(o.id)
                        .int(surface)
                        .int(n),
                    |m, v| m.v3(*v),
                )
            }
            Shape::Patch { vertices, normals } => {
                let mut m = Msg::<S>::new(MsgType::Patch).int(o.id).int(surface);
                for i in 0..3 {
                    m = m.v3(vertices[i]).v3(normals[i]);
                }
                m
            }
        };
        m.put(root, &mut out)?;
    }
    let st = &opts.start;
    let mut start = Msg::<S>::new(MsgType::Start)
        .int(st.frames)
        .int(st.flags)
        .int(st.block_rows)
        .int(st.max_pixels)
        .s(st.epsilon)
        .int(st.seed)
        .s(st.speed);
    // The optional words, in the root's order: the moving count, then the threshold.
    if st.moving.is_some() || st.net_threshold.is_some() {
        start = start.int(st.moving.unwrap_or(0));
    }
    if let Some(t) = st.net_threshold {
        start = start.s(t);
    }
    start.put(root, &mut out)?;
    Ok(out)
}

/// The most objects one `MOTION` message may move (the root's buffer,
/// `ppds_root::MAX_MOTION`).
pub const MAX_MOTION: usize = ppds_root::MAX_MOTION as usize;

/// The `MOTION` message for `frame` (the firmware's count, from 0; frame 0 never moves):
/// `frame, n, n × (id, x, y, z)`, the new centres in the scalar format `S`
/// (`docs/protocol.md`, "PC → root during an animation").
///
/// # Errors
/// More than [`MAX_MOTION`] objects.
pub fn motion<S: Scalar>(
    root: u32,
    frame: u32,
    moves: &[(u32, DVec3)],
) -> Result<Vec<u32>, EncodeError> {
    if moves.len() > MAX_MOTION {
        return Err(EncodeError::TooLong {
            what: format!(
                "the motion of frame {} ({} objects, at most {MAX_MOTION})",
                frame + 1,
                moves.len()
            ),
        });
    }
    let mut m = Msg::<S>::new(MsgType::Motion)
        .int(frame)
        .int(moves.len() as u32);
    for &(id, c) in moves {
        m = m.int(id).v3(c);
    }
    let mut out = Vec::new();
    m.put(root, &mut out)?;
    Ok(out)
}

/// One message of a word stream.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    /// Its header.
    pub header: Header,
    /// Its payload (`header.length` words).
    pub payload: Vec<u32>,
}

/// Splits a word stream into messages by their header lengths.
///
/// # Errors
/// When the stream ends inside a message: names the message's index, type and the
/// words missing.
pub fn decode(words: &[u32]) -> Result<Vec<Message>, String> {
    let mut out = Vec::new();
    let mut i = 0usize;
    while i < words.len() {
        if words.len() - i < HEADER_WORDS {
            return Err(format!(
                "message {} at word {i}: the stream ends inside its header ({} of {HEADER_WORDS} words)",
                out.len(),
                words.len() - i
            ));
        }
        let header = Header::from_words([words[i], words[i + 1], words[i + 2], words[i + 3]]);
        i += HEADER_WORDS;
        let len = header.length as usize;
        if words.len() - i < len {
            return Err(format!(
                "message {} ({}) at word {}: payload of {len} words, but only {} remain",
                out.len(),
                type_name(header.kind),
                i - HEADER_WORDS,
                words.len() - i
            ));
        }
        out.push(Message {
            header,
            payload: words[i..i + len].to_vec(),
        });
        i += len;
    }
    Ok(out)
}

/// A message type's name for reports: the protocol's name, with the root → node
/// `LITE` and `SURF` told apart from the PC's (`LITE(node)`, `SURF(node)`), and unknown
/// codes in hex.
pub fn type_name(code: u32) -> String {
    match MsgType::from_code(code) {
        Some(MsgType::NodeLight) => "LITE(node)".to_string(),
        Some(MsgType::NodeSurface) => "SURF(node)".to_string(),
        Some(t) => t.name().to_string(),
        None => format!("{code:#x}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Camera, Light, Surface};
    use c40::F40;

    fn scene() -> Scene {
        let mut sc = Scene::new(Camera {
            from: DVec3::new(0.0, 1.0, 10.0),
            at: DVec3::new(0.0, 0.5, 0.0),
            up: DVec3::Y,
            angle: 30.0,
            hither: 1.0,
            resolution: (64, 48),
        });
        sc.background = DVec3::new(0.1, 0.2, 0.3);
        sc.lights.push(Light {
            position: DVec3::new(-10.0, 10.0, 10.0),
        });
        sc.lights.push(Light {
            position: DVec3::new(10.0, 5.0, 3.0),
        });
        let a = sc.add_surface(Surface::default());
        let b = sc.add_surface(Surface {
            color: DVec3::new(0.9, 0.3, 0.1),
            kd: 0.7,
            ks: 0.3,
            shine: 20.0,
            kt: 0.1,
            ior: 1.5,
        });
        sc.add_object(
            a,
            Shape::Sphere {
                center: DVec3::new(1.0, 2.0, 3.0),
                radius: 0.5,
            },
        )
        .unwrap();
        sc.add_object(
            b,
            Shape::Cone {
                base: DVec3::new(0.0, -1.0, 0.0),
                base_radius: 1.0,
                apex: DVec3::new(0.0, 1.0, 0.0),
                apex_radius: 0.25,
            },
        )
        .unwrap();
        sc.add_object(
            a,
            Shape::Polygon {
                vertices: vec![
                    DVec3::new(-5.0, -2.0, -5.0),
                    DVec3::new(5.0, -2.0, -5.0),
                    DVec3::new(5.0, -2.0, 5.0),
                    DVec3::new(-5.0, -2.0, 5.0),
                ],
            },
        )
        .unwrap();
        sc.add_object(
            b,
            Shape::Patch {
                vertices: [DVec3::ZERO, DVec3::X, DVec3::Y],
                normals: [
                    DVec3::Z,
                    DVec3::new(0.1, 0.0, 1.0),
                    DVec3::new(0.0, 0.1, 1.0),
                ],
            },
        )
        .unwrap();
        sc
    }

    /// Reads scalars back from payload words.
    struct Reader<'a, S> {
        w: &'a [u32],
        i: usize,
        _s: std::marker::PhantomData<S>,
    }

    impl<'a, S: Scalar> Reader<'a, S> {
        fn new(w: &'a [u32]) -> Self {
            Reader {
                w,
                i: 0,
                _s: std::marker::PhantomData,
            }
        }
        fn int(&mut self) -> u32 {
            self.i += 1;
            self.w[self.i - 1]
        }
        fn s(&mut self) -> f64 {
            let mut words = [0u32; 2];
            words[..S::WORDS].copy_from_slice(&self.w[self.i..self.i + S::WORDS]);
            self.i += S::WORDS;
            S::from_words(words).to_f64()
        }
        fn v3(&mut self) -> DVec3 {
            DVec3::new(self.s(), self.s(), self.s())
        }
        fn done(&self) -> bool {
            self.i == self.w.len()
        }
    }

    /// `x` as the scalar format stores it.
    fn q<S: Scalar>(x: f64) -> f64 {
        S::from_words(S::from_f64(x).to_words()).to_f64()
    }
    fn qv<S: Scalar>(v: DVec3) -> DVec3 {
        DVec3::new(q::<S>(v.x), q::<S>(v.y), q::<S>(v.z))
    }

    /// Decodes the stream back into a scene and the START parameters, checking every
    /// header on the way.
    fn decode_scene<S: Scalar>(words: &[u32], root: u32) -> (Scene, (u32, u32), StartParams) {
        let msgs = decode(words).unwrap();
        let mut sc = Scene::default();
        let mut size = (0, 0);
        let mut start = None;
        let mut order = Vec::new();
        for m in &msgs {
            assert_eq!(m.header.destination, root);
            assert_eq!(m.header.source, PC);
            assert!(start.is_none(), "nothing may follow START");
            let t = m.header.msg_type().expect("a known type");
            order.push(t);
            let mut r = Reader::<S>::new(&m.payload);
            match t {
                MsgType::From => sc.camera.from = r.v3(),
                MsgType::At => sc.camera.at = r.v3(),
                MsgType::Up => sc.camera.up = r.v3(),
                MsgType::Angle => sc.camera.angle = r.s(),
                MsgType::Resolution => size = (r.int(), r.int()),
                MsgType::Background => sc.background = r.v3(),
                MsgType::Light => sc.lights.push(Light { position: r.v3() }),
                MsgType::Surface => {
                    sc.surfaces.push(Surface {
                        color: r.v3(),
                        kd: r.s(),
                        ks: r.s(),
                        shine: r.s(),
                        kt: r.s(),
                        ior: r.s(),
                    });
                }
                MsgType::Bounds => {
                    let _ = (r.v3(), r.v3());
                }
                MsgType::Sphere | MsgType::Cone | MsgType::Polygon | MsgType::Patch => {
                    let id = r.int();
                    let surface = r.int() as usize;
                    let shape = match t {
                        MsgType::Sphere => Shape::Sphere {
                            center: r.v3(),
                            radius: r.s(),
                        },
                        MsgType::Cone => Shape::Cone {
                            base: r.v3(),
                            base_radius: r.s(),
                            apex: r.v3(),
                            apex_radius: r.s(),
                        },
                        MsgType::Polygon => {
                            let n = r.int();
                            Shape::Polygon {
                                vertices: (0..n).map(|_| r.v3()).collect(),
                            }
                        }
                        _ => {
                            let mut vertices = [DVec3::ZERO; 3];
                            let mut normals = [DVec3::ZERO; 3];
                            for i in 0..3 {
                                vertices[i] = r.v3();
                                normals[i] = r.v3();
                            }
                            Shape::Patch { vertices, normals }
                        }
                    };
                    assert_eq!(
                        sc.add_object(surface, shape).unwrap(),
                        id,
                        "ids in order from 1"
                    );
                }
                MsgType::Start => {
                    start = Some(StartParams {
                        frames: r.int(),
                        flags: r.int(),
                        block_rows: r.int(),
                        max_pixels: r.int(),
                        epsilon: r.s(),
                        seed: r.int(),
                        speed: r.s(),
                        moving: (!r.done()).then(|| r.int()),
                        net_threshold: (!r.done()).then(|| r.s()),
                    });
                }
                other => panic!("unexpected {other}"),
            }
            assert!(r.done(), "{t}: payload length matches its contents");
        }
        // The documented order: camera, resolution, background, lights, surfaces,
        // bounds, objects, start.
        let head = [
            MsgType::From,
            MsgType::At,
            MsgType::Up,
            MsgType::Angle,
            MsgType::Resolution,
            MsgType::Background,
        ];
        assert_eq!(&order[..6], &head);
        let bounds_at = order.iter().position(|&t| t == MsgType::Bounds).unwrap();
        assert!(order[6..bounds_at]
            .iter()
            .all(|&t| t == MsgType::Light || t == MsgType::Surface));
        assert_eq!(*order.last().unwrap(), MsgType::Start);
        (sc, size, start.expect("a START"))
    }

    fn quantised<S: Scalar>(sc: &Scene) -> Scene {
        let mut out = Scene::default();
        out.camera.from = qv::<S>(sc.camera.from);
        out.camera.at = qv::<S>(sc.camera.at);
        out.camera.up = qv::<S>(sc.camera.up);
        out.camera.angle = q::<S>(sc.camera.angle);
        out.background = qv::<S>(sc.background);
        out.lights = sc
            .lights
            .iter()
            .map(|l| Light {
                position: qv::<S>(l.position),
            })
            .collect();
        out.surfaces = sc
            .surfaces
            .iter()
            .map(|s| Surface {
                color: qv::<S>(s.color),
                kd: q::<S>(s.kd),
                ks: q::<S>(s.ks),
                shine: q::<S>(s.shine),
                kt: q::<S>(s.kt),
                ior: q::<S>(s.ior),
            })
            .collect();
        for o in &sc.objects {
            let mut shape = o.shape.clone();
            match &mut shape {
                Shape::Sphere { center, radius } => {
                    *center = qv::<S>(*center);
                    *radius = q::<S>(*radius);
                }
                Shape::Cone {
                    base,
                    base_radius,
                    apex,
                    apex_radius,
                } => {
                    *base = qv::<S>(*base);
                    *apex = qv::<S>(*apex);
                    *base_radius = q::<S>(*base_radius);
                    *apex_radius = q::<S>(*apex_radius);
                }
                Shape::Polygon { vertices } => vertices.iter_mut().for_each(|v| *v = qv::<S>(*v)),
                Shape::Patch { vertices, normals } => {
                    vertices.iter_mut().for_each(|v| *v = qv::<S>(*v));
                    normals.iter_mut().for_each(|v| *v = qv::<S>(*v));
                }
            }
            out.add_object(o.surface, shape).unwrap();
        }
        out
    }

    fn round_trip<S: Scalar>() {
        let sc = scene();
        let opts = EncodeOptions {
            root: 5,
            size: Some((32, 24)),
            start: StartParams {
                frames: 3,
                flags: flags::RGB | flags::COHERENCE,
                seed: 7,
                speed: 5.0,
                ..StartParams::default()
            },
        };
        let words = encode_scene::<S>(&sc, &opts).unwrap();
        let (back, size, start) = decode_scene::<S>(&words, 5);
        assert_eq!(size, (32, 24));
        assert_eq!(start.frames, 3);
        assert_eq!(start.flags, flags::RGB | flags::COHERENCE);
        assert_eq!(
            (start.block_rows, start.max_pixels, start.seed),
            (4, 256, 7)
        );
        assert_eq!(start.speed, q::<S>(5.0));
        assert_eq!(start.epsilon, q::<S>(1e-4));
        let mut want = quantised::<S>(&sc);
        want.camera.hither = back.camera.hither;
        want.camera.resolution = back.camera.resolution;
        assert_eq!(back, want);
    }

    #[test]
    fn round_trips_in_every_scalar_format() {
        round_trip::<F40>();
        round_trip::<f32>();
        round_trip::<f64>();
    }

    #[test]
    fn f64_takes_two_words_low_first() {
        let sc = scene();
        let w = encode_scene::<f64>(&sc, &EncodeOptions::default()).unwrap();
        // FROM: header, then x = 0.0 (two zero words), y = 1.0, z = 10.0.
        assert_eq!(
            Header::from_words([w[0], w[1], w[2], w[3]]),
            Header::new(0, MsgType::From, PC, 6)
        );
        assert_eq!(&w[4..8], &[0, 0, 0, 0x3FF0_0000]);
        let c = encode_scene::<F40>(&sc, &EncodeOptions::default()).unwrap();
        assert_eq!(c[3], 3, "one word per C40 scalar");
        assert_eq!(c[5], F40::from_f64(1.0).to_words()[0]);
    }

    #[test]
    fn resolution_defaults_to_the_camera_and_bounds_hold_every_object() {
        let sc = scene();
        let w = encode_scene::<f64>(&sc, &EncodeOptions::default()).unwrap();
        let msgs = decode(&w).unwrap();
        let res = msgs
            .iter()
            .find(|m| m.header.kind == MsgType::Resolution as u32)
            .unwrap();
        assert_eq!(res.payload, vec![64, 48]);
        let b = msgs
            .iter()
            .find(|m| m.header.kind == MsgType::Bounds as u32)
            .unwrap();
        let v: Vec<f64> = b
            .payload
            .chunks(2)
            .map(|c| f64::from_words([c[0], c[1]]))
            .collect();
        let bb = sc.bounds();
        assert_eq!(
            v,
            vec![bb.min.x, bb.min.y, bb.min.z, bb.max.x, bb.max.y, bb.max.z]
        );
    }

    #[test]
    fn bad_scenes_are_errors() {
        let mut sc = scene();
        assert_eq!(
            encode_scene::<f32>(
                &sc,
                &EncodeOptions {
                    size: Some((0, 5)),
                    ..Default::default()
                }
            ),
            Err(EncodeError::EmptyImage {
                width: 0,
                height: 5
            })
        );
        let mut o = EncodeOptions::default();
        o.start.frames = 0;
        assert_eq!(encode_scene::<f32>(&sc, &o), Err(EncodeError::NoFrames));
        sc.objects[1].surface = 9;
        let e = encode_scene::<f32>(&sc, &EncodeOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "object 2 uses surface 9, but the scene has 2 surfaces"
        );
    }

    #[test]
    fn empty_scene_sends_a_point_box() {
        let sc = Scene::default();
        let w = encode_scene::<f32>(&sc, &EncodeOptions::default()).unwrap();
        let msgs = decode(&w).unwrap();
        let b = msgs
            .iter()
            .find(|m| m.header.kind == MsgType::Bounds as u32)
            .unwrap();
        assert_eq!(b.payload, vec![0; 6]);
    }

    #[test]
    fn decode_names_truncation() {
        let mut w = message(0, MsgType::Angle, &[1]);
        w.extend_from_slice(&message(0, MsgType::From, &[1, 2, 3]));
        assert_eq!(decode(&w).unwrap().len(), 2);
        let e = decode(&w[..w.len() - 1]).unwrap_err();
        assert!(
            e.contains("message 1 (FROM)") && e.contains("only 2 remain"),
            "{e}"
        );
        let e = decode(&w[..2]).unwrap_err();
        assert!(e.contains("inside its header"), "{e}");
        assert_eq!(stop(3), [3, MsgType::Stop as u32, PC, 0]);
        assert_eq!(type_name(MsgType::NodeLight as u32), "LITE(node)");
        assert_eq!(type_name(0xdead), "0xdead");
    }
}
