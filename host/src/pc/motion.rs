//! The animation's motion as the PC knows it (thesis §4.5; `docs/coherence.md`): a motion
//! script read from a file, sent to the root as `MOTION` messages, and every frame's
//! sphere centres as the firmware holds them — the root's seeded random motion
//! reproduced bit for bit with [`ppds_protocol::motion`], or the script's centres — so
//! the host can render any frame's ground truth.
//!
//! # The motion script (`ppds run --motion FILE`)
//!
//! A text file, one move per line:
//!
//! ```text
//! # comments start with '#'; blank lines are ignored
//! # FRAME OBJECT at X Y Z      the object's centre in that frame
//! # FRAME OBJECT by DX DY DZ   moved by this much from its centre in the frame before
//! 2 5 at 1.5 0 -2
//! 3 5 by 0.5 0 0
//! ```
//!
//! * `FRAME` counts as the report and the PNG files do (`frame-0002.png`): frame 1 is
//!   the scene as the file gives it, so moves start at frame 2, and a frame must not be
//!   past the run's last.
//! * `OBJECT` is the object's id: its place among the scene's objects, from 1 (the order
//!   of the NFF file, as `SPHRE` messages carry it). Only spheres move (the thesis: "right
//!   now, only good for spheres and other objects with a definite center"), and only the
//!   first [`MAX_MOVERS`] spheres of a scene (the root's mover table).
//! * An object moves at most once per frame, and a frame moves at most [`MAX_MOTION`]
//!   objects (one `MOTION` message, the root's buffer).
//! * Lines may come in any order; a frame no line names moves nothing.
//!
//! Every error names the file, the line and what is wrong.

use super::encode::MAX_MOTION;
use crate::scene::{Scene, Shape};
use c40::Scalar;
use glam::DVec3;
use ppds_protocol::motion::{stored, RandomMotion, MAX_MOVERS};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// The largest coordinate a script may give (the C40's single-precision range is about
/// 3.4e38; a centre this far out is a typing error, not an animation).
pub const MAX_COORDINATE: f64 = 1e18;

/// What a script line asks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MoveKind {
    /// `at`: the new centre.
    At,
    /// `by`: a displacement from the centre in the frame before.
    By,
}

/// One line of a motion script.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Move {
    /// The frame, from 1 as the report counts (at least 2).
    pub frame: u32,
    /// The object's id.
    pub object: u32,
    /// `at` or `by`.
    pub kind: MoveKind,
    /// The centre or the displacement.
    pub value: DVec3,
    /// The line it is on, from 1.
    pub line: usize,
}

/// A motion script.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionScript {
    /// The file's name, for errors.
    pub name: String,
    /// The moves, in file order.
    pub moves: Vec<Move>,
}

/// A bad motion script: the file, the line (0 when the file cannot be read) and what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MotionError {
    /// The file.
    pub file: String,
    /// The line, from 1 (0: the file as a whole).
    pub line: usize,
    /// What is wrong.
    pub what: String,
}

impl fmt::Display for MotionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.what)
        } else {
            write!(f, "{}:{}: {}", self.file, self.line, self.what)
        }
    }
}

impl std::error::Error for MotionError {}

/// The motion of an animation, as `ppds run` was asked for it.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// The root's random motion of thesis §4.5 (Figure 22): every frame the first
    /// `moving` spheres (all when `None`) each move by `speed · sin(2πu)` per axis, `u`
    /// from the generator seeded with `seed`.
    Random {
        /// The seed.
        seed: u32,
        /// Scene units per frame.
        speed: f64,
        /// Spheres that move (`None`: all of the mover table).
        moving: Option<u32>,
    },
    /// A motion script, sent by the PC as `MOTION` messages.
    Script(MotionScript),
}

/// Every frame's moves: entry `k − 1` lists, for the firmware's frame `k` (from 1; the
/// report's frame `k + 1`), each sphere that moves and its new centre as the firmware
/// holds it (the value the wire format stores).
pub type FrameMoves = Vec<Vec<(u32, DVec3)>>;

fn err(file: &str, line: usize, what: impl Into<String>) -> MotionError {
    MotionError {
        file: file.to_string(),
        line,
        what: what.into(),
    }
}

/// The longest motion script read.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

impl MotionScript {
    /// Reads a script (at most [`MAX_FILE_BYTES`]).
    ///
    /// # Errors
    /// The file cannot be read, or a line is malformed (see [`MotionScript::parse_str`]).
    pub fn read_file(path: impl AsRef<Path>) -> Result<MotionScript, MotionError> {
        let p = path.as_ref();
        let name = p.display().to_string();
        let text = c40_sim::input::read_bounded_text(p, MAX_FILE_BYTES)
            .map_err(|e| err(&name, 0, format!("cannot read the motion script: {e}")))?;
        MotionScript::parse_str(&text, &name)
    }

    /// Parses a script's text; `name` is what errors call the file. Checks the form of
    /// every line; [`MotionScript::resolve`] checks it against a scene.
    ///
    /// # Errors
    /// The first malformed line: wrong number of fields, a frame or object that is not
    /// a whole number, frame 1 or 0, a keyword other than `at` and `by`, a coordinate
    /// that is not a finite number of at most [`MAX_COORDINATE`].
    pub fn parse_str(text: &str, name: &str) -> Result<MotionScript, MotionError> {
        let mut moves = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let body = raw.split('#').next().unwrap_or("").trim();
            if body.is_empty() {
                continue;
            }
            let f: Vec<&str> = body.split_whitespace().collect();
            if f.len() != 6 {
                return Err(err(
                    name,
                    line,
                    format!(
                        "{} field(s); a move is FRAME OBJECT at X Y Z, or FRAME OBJECT by DX DY DZ",
                        f.len()
                    ),
                ));
            }
            let whole = |s: &str, what: &str| -> Result<u32, MotionError> {
                s.parse::<u32>().map_err(|e| {
                    let why = match e.kind() {
                        std::num::IntErrorKind::PosOverflow => {
                            format!("{what} {s} is too large (at most {})", u32::MAX)
                        }
                        _ => format!("{what} {s:?} is not a whole number"),
                    };
                    err(name, line, why)
                })
            };
            let frame = whole(f[0], "frame")?;
            if frame < 2 {
                return Err(err(
                    name,
                    line,
                    format!("frame {frame}: frame 1 is the scene as given; moves start at frame 2"),
                ));
            }
            let object = whole(f[1], "object")?;
            if object == 0 {
                return Err(err(name, line, "object 0: object ids count from 1"));
            }
            let kind = match f[2] {
                "at" => MoveKind::At,
                "by" => MoveKind::By,
                other => {
                    return Err(err(
                        name,
                        line,
                        format!("{other:?}: write at (the new centre) or by (a displacement)"),
                    ))
                }
            };
            let mut v = [0.0; 3];
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                let s = f[3 + k];
                v[k] = match s.parse::<f64>() {
                    Ok(x) if x.is_finite() && x.abs() <= MAX_COORDINATE => x,
                    _ => {
                        return Err(err(
                            name,
                            line,
                            format!(
                                "{axis} {s:?} is not a finite number of at most {MAX_COORDINATE:e} in size"
                            ),
                        ))
                    }
                };
            }
            moves.push(Move {
                frame,
                object,
                kind,
                value: DVec3::from_array(v),
                line,
            });
        }
        Ok(MotionScript {
            name: name.to_string(),
            moves,
        })
    }

    /// The script against `scene` and a run of `frames` frames: every frame's new
    /// centres, as the firmware will hold them (each centre rounded to the scalar format
    /// `S` the PC sends; a `by` adds to the centre as held in the frame before).
    ///
    /// # Errors
    /// A frame past the last, an object the scene does not have, one that is not a
    /// sphere or not among the first [`MAX_MOVERS`] spheres, an object moved twice in
    /// one frame, more than [`MAX_MOTION`] objects in one frame, a `by` that takes a
    /// centre beyond [`MAX_COORDINATE`].
    pub fn resolve<S: Scalar>(
        &self,
        scene: &Scene,
        frames: u32,
    ) -> Result<FrameMoves, MotionError> {
        let name = &self.name;
        let movers = movers(scene);
        let mut centre: BTreeMap<u32, DVec3> =
            movers.iter().map(|&(id, c)| (id, wire::<S>(c))).collect();
        let mut by_frame: BTreeMap<u32, Vec<&Move>> = BTreeMap::new();
        for m in &self.moves {
            if m.frame > frames {
                return Err(err(
                    name,
                    m.line,
                    format!(
                        "frame {}, but the run has {frames} frame(s) (--frames)",
                        m.frame
                    ),
                ));
            }
            if !centre.contains_key(&m.object) {
                let what = match scene.objects.iter().find(|o| o.id == m.object) {
                    None => format!(
                        "object {}: the scene has {} object(s), ids 1 to {}",
                        m.object,
                        scene.objects.len(),
                        scene.objects.len()
                    ),
                    Some(o) if !matches!(o.shape, Shape::Sphere { .. }) => format!(
                        "object {} is a {}: only spheres move (thesis §4.5)",
                        m.object,
                        o.shape.kind_name()
                    ),
                    Some(_) => format!(
                        "object {} is a sphere after the first {MAX_MOVERS}: the root keeps positions for those only",
                        m.object
                    ),
                };
                return Err(err(name, m.line, what));
            }
            let list = by_frame.entry(m.frame).or_default();
            if let Some(prev) = list.iter().find(|p| p.object == m.object) {
                return Err(err(
                    name,
                    m.line,
                    format!(
                        "object {} moves twice in frame {} (also line {})",
                        m.object, m.frame, prev.line
                    ),
                ));
            }
            if list.len() == MAX_MOTION {
                return Err(err(
                    name,
                    m.line,
                    format!(
                        "frame {} moves more than {MAX_MOTION} objects (one MOTION message, the root's buffer)",
                        m.frame
                    ),
                ));
            }
            list.push(m);
        }
        let mut out = Vec::new();
        for frame in 2..=frames {
            let mut moves = Vec::new();
            for m in by_frame.get(&frame).map(|v| v.as_slice()).unwrap_or(&[]) {
                let c = centre.get_mut(&m.object).expect("checked above");
                let new = match m.kind {
                    MoveKind::At => m.value,
                    MoveKind::By => *c + m.value,
                };
                if !new.is_finite() || new.abs().max_element() > MAX_COORDINATE {
                    return Err(err(
                        name,
                        m.line,
                        format!(
                            "object {} would be at {new} in frame {frame}, beyond {MAX_COORDINATE:e}",
                            m.object
                        ),
                    ));
                }
                *c = wire::<S>(new);
                moves.push((m.object, *c));
            }
            moves.sort_by_key(|&(id, _)| id);
            out.push(moves);
        }
        Ok(out)
    }
}

/// A vector as the firmware holds it after the PC sent it in the format `S`.
fn wire<S: Scalar>(v: DVec3) -> DVec3 {
    let q = |x: f64| stored(S::from_f64(x)).to_f64();
    DVec3::new(q(v.x), q(v.y), q(v.z))
}

/// The spheres that can move: the first [`MAX_MOVERS`] spheres of the scene in id order,
/// with their centres (the root's mover table, built from the `SPHRE` messages).
pub fn movers(scene: &Scene) -> Vec<(u32, DVec3)> {
    let mut v: Vec<(u32, DVec3)> = scene
        .objects
        .iter()
        .filter_map(|o| match o.shape {
            Shape::Sphere { center, .. } => Some((o.id, center)),
            _ => None,
        })
        .collect();
    v.sort_by_key(|&(id, _)| id);
    v.truncate(MAX_MOVERS as usize);
    v
}

/// The root's random motion reproduced with the firmware's scalar `S` (bit for bit, see
/// [`ppds_protocol::motion`]): every frame's new centres of the first `moving` spheres
/// (all when `None` or more than there are).
pub fn random_moves<S: Scalar>(
    scene: &Scene,
    seed: u32,
    speed: f64,
    moving: Option<u32>,
    frames: u32,
) -> FrameMoves {
    let movers = movers(scene);
    let n = moving.map_or(movers.len(), |m| (m as usize).min(movers.len()));
    let mut motion = RandomMotion::<S>::new(seed, S::from_f64(speed));
    let mut centres: Vec<[S; 3]> = movers[..n]
        .iter()
        .map(|&(_, c)| [c.x, c.y, c.z].map(|x| stored(S::from_f64(x))))
        .collect();
    let mut out = Vec::new();
    for _ in 1..frames {
        motion.advance(&mut centres);
        out.push(
            centres
                .iter()
                .zip(&movers)
                .map(|(c, &(id, _))| (id, DVec3::new(c[0].to_f64(), c[1].to_f64(), c[2].to_f64())))
                .collect(),
        );
    }
    out
}

impl Motion {
    /// Every frame's new centres, as the firmware holds them, for `frames` frames of
    /// `scene` with the firmware's scalar `S`.
    ///
    /// # Errors
    /// A script that does not fit the scene or the run ([`MotionScript::resolve`]).
    pub fn frame_moves<S: Scalar>(
        &self,
        scene: &Scene,
        frames: u32,
    ) -> Result<FrameMoves, MotionError> {
        match self {
            Motion::Random {
                seed,
                speed,
                moving,
            } => Ok(random_moves::<S>(scene, *seed, *speed, *moving, frames)),
            Motion::Script(s) => s.resolve::<S>(scene, frames),
        }
    }
}

/// Every frame's scene (frame 1 first): `scene` with the moved spheres' centres set as
/// the firmware holds them (the ground truth's input). Only the moved centres change;
/// everything else stays as given.
pub fn frame_scenes(scene: &Scene, moves: &FrameMoves) -> Vec<Scene> {
    let mut s = scene.clone();
    let mut out = vec![s.clone()];
    for frame in moves {
        for &(id, c) in frame {
            // The ids come from the scene's own spheres.
            let _ = s.set_object_center(id, c);
        }
        out.push(s.clone());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use c40::F40;

    fn scene() -> Scene {
        crate::nff::parse_str(
            "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\nresolution 8 8\n\
             l 1 1 1\nf 1 1 1 1 0 0 0 1\ns 0 0 0 1\np 3 0 0 0 1 0 0 0 1 0\ns 2 0 0 0.5\n",
            "t.nff",
        )
        .unwrap()
        .scene
    }

    fn e(text: &str, frames: u32) -> String {
        match MotionScript::parse_str(text, "m.txt")
            .and_then(|s| s.resolve::<F40>(&scene(), frames))
        {
            Ok(v) => panic!("accepted: {v:?}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_script_gives_each_frames_centres_at_and_by() {
        let s = MotionScript::parse_str(
            "# comment\n\n3 3 by 0.5 0 0  # after\n2 1 at 1 2 3\n3 1 by 0.1 0 0\n",
            "m.txt",
        )
        .unwrap();
        let m = s.resolve::<f64>(&scene(), 4).unwrap();
        assert_eq!(m.len(), 3, "frames 2, 3, 4");
        assert_eq!(m[0], vec![(1, DVec3::new(1.0, 2.0, 3.0))]);
        assert_eq!(
            m[1],
            vec![
                (1, DVec3::new(1.1, 2.0, 3.0)),
                (3, DVec3::new(2.5, 0.0, 0.0))
            ]
        );
        assert!(m[2].is_empty());
        // In the C40's format the centres are the singles the root stores.
        let q = s.resolve::<F40>(&scene(), 4).unwrap();
        // The wire's conversion (`Scalar::from_f64`: the nearest single), not the
        // inherent `F40::from_f64` (the nearest extended value).
        let single = |x: f64| stored(<F40 as Scalar>::from_f64(x)).to_f64();
        assert_eq!(q[1][0].1.x, single(single(1.0) + 0.1));
        assert_ne!(q[1][0].1.x, 1.1, "a C40 single, not the f64");
    }

    #[test]
    fn bad_scripts_name_the_file_line_and_what() {
        assert_eq!(
            e("2 1 at 1 2\n", 3),
            "m.txt:1: 5 field(s); a move is FRAME OBJECT at X Y Z, or FRAME OBJECT by DX DY DZ"
        );
        assert!(e("\n1 1 at 0 0 0\n", 3).starts_with("m.txt:2: frame 1: frame 1 is the scene"));
        assert!(e("x 1 at 0 0 0\n", 3).contains("frame \"x\" is not a whole number"));
        assert!(e("2 -1 at 0 0 0\n", 3).contains("object \"-1\" is not a whole number"));
        assert!(e("99999999999 1 at 0 0 0\n", 3).contains("frame 99999999999 is too large"));
        assert!(e("2 1 to 0 0 0\n", 3).contains("\"to\": write at"));
        assert!(e("2 1 at 0 nan 0\n", 3).contains("m.txt:1: y \"nan\" is not a finite number"));
        assert!(e("2 1 at 0 0 1e30\n", 3).contains("z \"1e30\""));
        assert_eq!(
            e("5 1 at 0 0 0\n", 3),
            "m.txt:1: frame 5, but the run has 3 frame(s) (--frames)"
        );
        assert!(e("2 9 at 0 0 0\n", 3).contains("object 9: the scene has 3 object(s)"));
        assert!(e("2 2 at 0 0 0\n", 3).contains("object 2 is a polygon: only spheres move"));
        assert_eq!(
            e("2 1 at 0 0 0\n3 1 by 1 1 1\n2 1 by 1 0 0\n", 3),
            "m.txt:3: object 1 moves twice in frame 2 (also line 1)"
        );
        assert!(
            e("2 1 at 0 0 9e17\n3 1 by 0 0 9e17\n", 3).starts_with("m.txt:2: object 1 would be at")
        );
        let missing = MotionScript::read_file("/nonexistent/m.txt").unwrap_err();
        assert!(
            missing
                .to_string()
                .starts_with("/nonexistent/m.txt: cannot read"),
            "{missing}"
        );
    }

    #[test]
    fn random_moves_follow_the_shared_generator() {
        let m = random_moves::<F40>(&scene(), 3, 1.0, None, 3);
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 3]);
        let one = random_moves::<F40>(&scene(), 3, 1.0, Some(1), 3);
        assert_eq!(one[0].len(), 1);
        assert_eq!(one[0][0], m[0][0], "the first mover moves the same");
        let mut g = RandomMotion::<F40>::new(3, <F40 as Scalar>::from_f64(1.0));
        let c = g.step([0.0, 0.0, 0.0].map(<F40 as Scalar>::from_f64));
        assert_eq!(m[0][0].1.x, c[0].to_f64());
        let scenes = frame_scenes(&scene(), &m);
        assert_eq!(scenes.len(), 3);
        assert_eq!(scenes[2].objects[0].shape.center(), m[1][0].1);
    }
}
