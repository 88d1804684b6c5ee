//! Reader and writer of NFF, Eric Haines's Neutral File Format (SPD `NFF.TXT` v3.9).
//!
//! The reader takes the whole format — `v` (with `from at up angle hither resolution`),
//! `b`, `l` with or without a colour, `f`, `c`, `s`, `p`, `pp` and `#` comments — in any
//! whitespace and line layout, with `b` before `v` as SPD v3 writes it. It returns the
//! [`Scene`] and a list of [`Warning`]s for what it read but ignores, or an [`NffError`]
//! that names `file:line`, the entity and what was wrong. It never panics, whatever the
//! bytes. `docs/nff.md` lists what it accepts and where it departs from MTV's grammar.

// `!(x > 0.0)` is deliberate: it is also true for NaN, which must be rejected.
// Errors carry their context by value; parsing is not a hot path.
#![allow(clippy::result_large_err, clippy::neg_cmp_op_on_partial_ord)]

use std::fmt;
use std::path::Path;

use glam::DVec3;

use crate::scene::{Camera, Light, Scene, Shape, Surface};

/// Most vertices a `p` or `pp` entity may declare (a sanity bound against garbage counts).
pub const MAX_VERTICES: u64 = 1 << 20;

/// Largest image dimension a `resolution` may name.
pub const MAX_RESOLUTION: u64 = 1 << 16;

/// The scene read from a file, with the warnings about what was ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct Parsed {
    /// The scene.
    pub scene: Scene,
    /// Things read and ignored, or accepted against the letter of the spec.
    pub warnings: Vec<Warning>,
}

/// A warning: the input was accepted, but something in it is ignored or unusual.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Warning {
    /// File name as given to the reader.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// What was ignored and why.
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: warning: {}", self.file, self.line, self.message)
    }
}

/// The entity an error is about: its keyword, a readable name and the line it starts on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entity {
    /// The NFF keyword (`s`, `pp`, `v`, …).
    pub keyword: &'static str,
    /// Readable name ("sphere", "patch", "view", …).
    pub name: &'static str,
    /// 1-based line of the keyword.
    pub line: usize,
}

impl fmt::Display for Entity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} `{}` (line {})", self.name, self.keyword, self.line)
    }
}

/// What was wrong with the input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ErrorKind {
    /// The entity ended (next keyword or end of file) before all its values were read.
    #[error("{entity} is truncated: expected {expected}, found {found}")]
    Truncated {
        /// The entity being read.
        entity: Entity,
        /// The value that was expected.
        expected: String,
        /// What came instead (a keyword or "end of file").
        found: String,
    },
    /// A value is not a number.
    #[error("{entity}: {what}: `{token}` is not a number")]
    NotANumber {
        /// The entity being read.
        entity: Entity,
        /// The value being read.
        what: String,
        /// The offending token.
        token: String,
    },
    /// A value is NaN or infinite (or overflows to infinity).
    #[error("{entity}: {what}: `{token}` is not a finite number")]
    NotFinite {
        /// The entity being read.
        entity: Entity,
        /// The value being read.
        what: String,
        /// The offending token.
        token: String,
    },
    /// A vertex count (or resolution) is not a usable integer.
    #[error("{entity}: {what} `{token}` {reason}")]
    BadCount {
        /// The entity being read.
        entity: Entity,
        /// Which count.
        what: String,
        /// The offending token.
        token: String,
        /// What a good count looks like.
        reason: String,
    },
    /// A number outside its allowed range (negative or zero sizes, bad angles…).
    #[error("{entity}: {what} is {value}, but {reason}")]
    OutOfRange {
        /// The entity being read.
        entity: Entity,
        /// The value being read.
        what: String,
        /// The value as written.
        value: String,
        /// The rule it breaks.
        reason: String,
    },
    /// Geometry that cannot be rendered (zero-length cone, eye at the look-at point…).
    #[error("{entity}: {reason}")]
    Degenerate {
        /// The entity.
        entity: Entity,
        /// What is degenerate.
        reason: String,
    },
    /// A token where an entity keyword was expected that is no NFF keyword.
    #[error("unknown keyword `{token}`")]
    UnknownKeyword {
        /// The offending token.
        token: String,
    },
    /// A number where an entity keyword was expected: more values than the entity takes.
    #[error("unexpected number `{token}`{}", after.as_ref().map(|e| format!(": more values than {e} takes")).unwrap_or_default())]
    UnexpectedNumber {
        /// The offending token.
        token: String,
        /// The entity just read, if any.
        after: Option<Entity>,
    },
    /// A field of the `v` entity is missing.
    #[error("{entity} has no `{field}` line")]
    MissingViewField {
        /// The `v` entity.
        entity: Entity,
        /// The missing field.
        field: &'static str,
    },
    /// A field of the `v` entity is given twice.
    #[error("{entity}: `{field}` given twice (first on line {first_line})")]
    DuplicateViewField {
        /// The `v` entity.
        entity: Entity,
        /// The repeated field.
        field: &'static str,
        /// Where it first appeared.
        first_line: usize,
    },
    /// The file has no `v` entity.
    #[error("no `v` (viewpoint) entity in the file")]
    MissingView,
    /// The file has two `v` entities.
    #[error("second `v` entity (the first is on line {first_line})")]
    DuplicateView {
        /// Line of the first `v`.
        first_line: usize,
    },
    /// The file could not be read.
    #[error("cannot read: {0}")]
    Io(String),
}

/// An NFF error: where (`file:line`) and what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NffError {
    /// File name as given to the reader.
    pub file: String,
    /// 1-based line of the offending token (0 when no line applies, as for I/O errors).
    pub line: usize,
    /// What was wrong.
    pub kind: ErrorKind,
}

impl fmt::Display for NffError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}: {}", self.file, self.line, self.kind)
        } else {
            write!(f, "{}: {}", self.file, self.kind)
        }
    }
}

impl std::error::Error for NffError {}

/// The longest scene file read: 256 MiB (the SPD's largest sphereflakes are tens of
/// megabytes); a longer one, or a path such as `/dev/zero`, is an error, not a read until
/// memory runs out.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Reads an NFF file from disk (at most [`MAX_FILE_BYTES`]); messages name the path as
/// given.
pub fn read_file(path: impl AsRef<Path>) -> Result<Parsed, NffError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    match c40_sim::input::read_bounded(path, MAX_FILE_BYTES) {
        Ok(bytes) => parse_bytes(&bytes, &name),
        Err(e) => Err(NffError {
            file: name,
            line: 0,
            kind: ErrorKind::Io(e.to_string()),
        }),
    }
}

/// Parses NFF text; `file` is the name used in messages.
pub fn parse_str(text: &str, file: &str) -> Result<Parsed, NffError> {
    parse_bytes(text.as_bytes(), file)
}

/// Parses NFF bytes (any bytes: tokens that are not ASCII are reported, never trusted).
pub fn parse_bytes(bytes: &[u8], file: &str) -> Result<Parsed, NffError> {
    // A UTF-8 byte-order mark (what some editors put first) is not a token: without
    // this the first keyword reads as an unknown one with an invisible character.
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    Parser::new(bytes, file).run()
}

/// Writes a scene as NFF: `v`, `b`, the lights, then the objects with an `f` line each
/// time the surface changes. Numbers are written in Rust's shortest round-trip form, so
/// reading the text back gives the same numbers bit for bit.
pub fn write(scene: &Scene) -> String {
    write_with(scene, false)
}

/// [`write()`], with the `b` line first when `background_first` (the order SPD v3 uses).
pub fn write_with(scene: &Scene, background_first: bool) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let v3 = |v: DVec3| format!("{} {} {}", v.x, v.y, v.z);
    let c = &scene.camera;
    if background_first {
        let _ = writeln!(s, "b {}", v3(scene.background));
    }
    let _ = writeln!(s, "v");
    let _ = writeln!(s, "from {}", v3(c.from));
    let _ = writeln!(s, "at {}", v3(c.at));
    let _ = writeln!(s, "up {}", v3(c.up));
    let _ = writeln!(s, "angle {}", c.angle);
    let _ = writeln!(s, "hither {}", c.hither);
    let _ = writeln!(s, "resolution {} {}", c.resolution.0, c.resolution.1);
    if !background_first {
        let _ = writeln!(s, "b {}", v3(scene.background));
    }
    for l in &scene.lights {
        let _ = writeln!(s, "l {}", v3(l.position));
    }
    let mut current: Option<usize> = None;
    for o in &scene.objects {
        if current != Some(o.surface) {
            let f = scene.surface_of(o);
            let _ = writeln!(
                s,
                "f {} {} {} {} {} {}",
                v3(f.color),
                f.kd,
                f.ks,
                f.shine,
                f.kt,
                f.ior
            );
            current = Some(o.surface);
        }
        match &o.shape {
            Shape::Sphere { center, radius } => {
                let _ = writeln!(s, "s {} {}", v3(*center), radius);
            }
            Shape::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
            } => {
                let _ = writeln!(
                    s,
                    "c\n{} {}\n{} {}",
                    v3(*base),
                    base_radius,
                    v3(*apex),
                    apex_radius
                );
            }
            Shape::Polygon { vertices } => {
                let _ = writeln!(s, "p {}", vertices.len());
                for v in vertices {
                    let _ = writeln!(s, "{}", v3(*v));
                }
            }
            Shape::Patch { vertices, normals } => {
                let _ = writeln!(s, "pp 3");
                for (v, n) in vertices.iter().zip(normals) {
                    let _ = writeln!(s, "{} {}", v3(*v), v3(*n));
                }
            }
        }
    }
    s
}

// ---------------------------------------------------------------------------------------
// Lexer

#[derive(Clone, Copy)]
struct Token<'a> {
    text: &'a [u8],
    line: usize,
}

struct Lexer<'a> {
    src: &'a [u8],
    pos: usize,
    line: usize,
    /// Line of the last token scanned (where end-of-file errors point).
    last_line: usize,
    peeked: Option<Option<Token<'a>>>,
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

impl<'a> Lexer<'a> {
    fn new(src: &'a [u8]) -> Self {
        Lexer {
            src,
            pos: 0,
            line: 1,
            last_line: 1,
            peeked: None,
        }
    }

    fn bump_newline(&mut self, b: u8) {
        // "\n", "\r\n" and a lone "\r" each end one line.
        if b == b'\n' || (b == b'\r' && self.src.get(self.pos + 1) != Some(&b'\n')) {
            self.line += 1;
        }
    }

    fn scan(&mut self) -> Option<Token<'a>> {
        loop {
            while let Some(&b) = self.src.get(self.pos) {
                if !is_space(b) {
                    break;
                }
                self.bump_newline(b);
                self.pos += 1;
            }
            let start = self.pos;
            match self.src.get(start) {
                None => return None,
                Some(b'#') => {
                    // Comment to the end of the line (the newline itself is left to count).
                    while let Some(&b) = self.src.get(self.pos) {
                        if b == b'\n' || b == b'\r' {
                            break;
                        }
                        self.pos += 1;
                    }
                }
                Some(_) => {
                    while let Some(&b) = self.src.get(self.pos) {
                        if is_space(b) {
                            break;
                        }
                        self.pos += 1;
                    }
                    self.last_line = self.line;
                    return Some(Token {
                        text: &self.src[start..self.pos],
                        line: self.line,
                    });
                }
            }
        }
    }

    fn peek(&mut self) -> Option<Token<'a>> {
        if self.peeked.is_none() {
            let t = self.scan();
            self.peeked = Some(t);
        }
        self.peeked.flatten()
    }

    fn next(&mut self) -> Option<Token<'a>> {
        match self.peeked.take() {
            Some(t) => t,
            None => self.scan(),
        }
    }
}

/// A token as shown in messages: lossy UTF-8, control characters escaped, at most 40
/// characters.
fn show(text: &[u8]) -> String {
    let s = String::from_utf8_lossy(text);
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i == 40 {
            out.push('…');
            break;
        }
        if ch.is_control() {
            out.extend(ch.escape_default());
        } else {
            out.push(ch);
        }
    }
    out
}

const ENTITY_KEYWORDS: [&str; 8] = ["v", "b", "l", "f", "c", "s", "p", "pp"];
const VIEW_FIELDS: [&str; 6] = ["from", "at", "up", "angle", "hither", "resolution"];

fn is_keyword(text: &[u8]) -> bool {
    ENTITY_KEYWORDS
        .iter()
        .chain(VIEW_FIELDS.iter())
        .any(|k| k.as_bytes() == text)
}

fn looks_numeric(text: &[u8]) -> bool {
    matches!(text.first(), Some(b'0'..=b'9' | b'+' | b'-' | b'.'))
}

// ---------------------------------------------------------------------------------------
// Parser

struct Parser<'a> {
    lx: Lexer<'a>,
    file: &'a str,
    warnings: Vec<Warning>,
    scene: Scene,
    view_line: Option<usize>,
    background_line: Option<usize>,
    first_object_line: Option<usize>,
    surface: Option<usize>,
    last_entity: Option<Entity>,
    late_light_warned: bool,
}

type R<T> = Result<T, NffError>;

fn entity(keyword: &'static str, line: usize) -> Entity {
    let name = match keyword {
        "v" => "view",
        "b" => "background",
        "l" => "light",
        "f" => "surface",
        "c" => "cone",
        "s" => "sphere",
        "p" => "polygon",
        _ => "patch",
    };
    Entity {
        keyword,
        name,
        line,
    }
}

impl<'a> Parser<'a> {
    fn new(src: &'a [u8], file: &'a str) -> Self {
        Parser {
            lx: Lexer::new(src),
            file,
            warnings: Vec::new(),
            scene: Scene::default(),
            view_line: None,
            background_line: None,
            first_object_line: None,
            surface: None,
            last_entity: None,
            late_light_warned: false,
        }
    }

    fn err(&self, line: usize, kind: ErrorKind) -> NffError {
        NffError {
            file: self.file.to_string(),
            line,
            kind,
        }
    }

    fn warn(&mut self, line: usize, message: impl Into<String>) {
        self.warnings.push(Warning {
            file: self.file.to_string(),
            line,
            message: message.into(),
        });
    }

    /// The next token as a value of `ent`: fails (without consuming) at a keyword or at
    /// the end of the file.
    fn value_token(&mut self, ent: &Entity, what: &str) -> R<Token<'a>> {
        match self.lx.peek() {
            None => {
                let line = self.lx.last_line;
                Err(self.err(
                    line,
                    ErrorKind::Truncated {
                        entity: ent.clone(),
                        expected: what.to_string(),
                        found: "end of file".to_string(),
                    },
                ))
            }
            Some(t) if is_keyword(t.text) => Err(self.err(
                t.line,
                ErrorKind::Truncated {
                    entity: ent.clone(),
                    expected: what.to_string(),
                    found: format!("`{}`", show(t.text)),
                },
            )),
            Some(_) => Ok(self.lx.next().expect("peeked token")),
        }
    }

    fn number(&mut self, ent: &Entity, what: &str) -> R<f64> {
        let t = self.value_token(ent, what)?;
        let parsed = std::str::from_utf8(t.text)
            .ok()
            .and_then(|s| s.parse::<f64>().ok());
        match parsed {
            None => Err(self.err(
                t.line,
                ErrorKind::NotANumber {
                    entity: ent.clone(),
                    what: what.to_string(),
                    token: show(t.text),
                },
            )),
            Some(v) if !v.is_finite() => Err(self.err(
                t.line,
                ErrorKind::NotFinite {
                    entity: ent.clone(),
                    what: what.to_string(),
                    token: show(t.text),
                },
            )),
            Some(v) => Ok(v),
        }
    }

    fn vec3(&mut self, ent: &Entity, what: &str) -> R<DVec3> {
        let x = self.number(ent, &format!("{what} x"))?;
        let y = self.number(ent, &format!("{what} y"))?;
        let z = self.number(ent, &format!("{what} z"))?;
        Ok(DVec3::new(x, y, z))
    }

    fn color(&mut self, ent: &Entity, what: &str) -> R<DVec3> {
        let line = self.lx.peek().map(|t| t.line).unwrap_or(self.lx.last_line);
        let r = self.number(ent, &format!("{what} red"))?;
        let g = self.number(ent, &format!("{what} green"))?;
        let b = self.number(ent, &format!("{what} blue"))?;
        let c = DVec3::new(r, g, b);
        if c.min_element() < 0.0 {
            return Err(self.err(
                line,
                ErrorKind::OutOfRange {
                    entity: ent.clone(),
                    what: what.to_string(),
                    value: format!("{r} {g} {b}"),
                    reason: "colour components must be ≥ 0".to_string(),
                },
            ));
        }
        Ok(c)
    }

    /// A number with a lower bound (`strict`: must exceed it).
    fn bounded(&mut self, ent: &Entity, what: &str, min: f64, strict: bool, why: &str) -> R<f64> {
        let line = self.lx.peek().map(|t| t.line).unwrap_or(self.lx.last_line);
        let v = self.number(ent, what)?;
        let ok = if strict { v > min } else { v >= min };
        if ok {
            Ok(v)
        } else {
            Err(self.err(
                line,
                ErrorKind::OutOfRange {
                    entity: ent.clone(),
                    what: what.to_string(),
                    value: format!("{v}"),
                    reason: why.to_string(),
                },
            ))
        }
    }

    /// An unsigned integer count in `min..=max`.
    fn count(&mut self, ent: &Entity, what: &str, min: u64, max: u64, why: &str) -> R<u64> {
        let t = self.value_token(ent, what)?;
        let digits = t.text.strip_prefix(b"+").unwrap_or(t.text);
        let value = if !digits.is_empty() && digits.iter().all(u8::is_ascii_digit) {
            std::str::from_utf8(digits)
                .ok()
                .and_then(|s| s.parse::<u64>().ok())
        } else {
            None
        };
        let bad = |reason: String| {
            self.err(
                t.line,
                ErrorKind::BadCount {
                    entity: ent.clone(),
                    what: what.to_string(),
                    token: show(t.text),
                    reason,
                },
            )
        };
        match value {
            None if digits.iter().all(u8::is_ascii_digit) && !digits.is_empty() => {
                Err(bad(format!("is too large: {why}")))
            }
            None => Err(bad(format!("is not a whole number: {why}"))),
            Some(n) if n < min || n > max => Err(bad(format!("is out of range: {why}"))),
            Some(n) => Ok(n),
        }
    }

    fn current_surface(&mut self, line: usize) -> usize {
        if let Some(s) = self.surface {
            return s;
        }
        self.warn(
            line,
            "object before any `f` surface: it gets the default surface \
             (white, kd 1, ks 0, shine 0, kt 0, ior 1)",
        );
        let s = self.scene.add_surface(Surface::default());
        self.surface = Some(s);
        s
    }

    fn push_object(&mut self, line: usize, shape: Shape) {
        let surface = self.current_surface(line);
        if self.first_object_line.is_none() {
            self.first_object_line = Some(line);
        }
        // `add_object` only fails for a bad surface index, which `current_surface` rules out.
        let _ = self.scene.add_object(surface, shape);
    }

    fn run(mut self) -> R<Parsed> {
        while let Some(t) = self.lx.next() {
            let kw = ENTITY_KEYWORDS.iter().find(|k| k.as_bytes() == t.text);
            let Some(&kw) = kw else {
                let kind = if looks_numeric(t.text) {
                    ErrorKind::UnexpectedNumber {
                        token: show(t.text),
                        after: self.last_entity.clone(),
                    }
                } else {
                    ErrorKind::UnknownKeyword {
                        token: show(t.text),
                    }
                };
                return Err(self.err(t.line, kind));
            };
            let ent = entity(kw, t.line);
            match kw {
                "v" => self.view(&ent)?,
                "b" => self.background(&ent)?,
                "l" => self.light(&ent)?,
                "f" => self.surface_entity(&ent)?,
                "c" => self.cone(&ent)?,
                "s" => self.sphere(&ent)?,
                "p" => self.polygon(&ent)?,
                _ => self.patch(&ent)?,
            }
            self.last_entity = Some(ent);
        }
        if self.view_line.is_none() {
            let line = self.lx.last_line;
            return Err(self.err(line, ErrorKind::MissingView));
        }
        if self.scene.lights.is_empty() {
            let line = self.lx.last_line;
            self.warn(line, "no lights: every object will be black");
        }
        if self.scene.objects.is_empty() {
            let line = self.lx.last_line;
            self.warn(line, "no objects: the image is all background");
        }
        Ok(Parsed {
            scene: self.scene,
            warnings: self.warnings,
        })
    }

    fn view(&mut self, ent: &Entity) -> R<()> {
        if let Some(first_line) = self.view_line {
            return Err(self.err(ent.line, ErrorKind::DuplicateView { first_line }));
        }
        if let Some(l) = self.first_object_line {
            self.warn(
                ent.line,
                format!("`v` after the first object (line {l}): the spec puts it before all objects; accepted"),
            );
        }
        let mut seen: [Option<usize>; 6] = [None; 6];
        let mut cam = Camera::default();
        while let Some(t) = self.lx.peek() {
            let Some(i) = VIEW_FIELDS.iter().position(|f| f.as_bytes() == t.text) else {
                break;
            };
            self.lx.next();
            let field = VIEW_FIELDS[i];
            if let Some(first_line) = seen[i] {
                return Err(self.err(
                    t.line,
                    ErrorKind::DuplicateViewField {
                        entity: ent.clone(),
                        field,
                        first_line,
                    },
                ));
            }
            seen[i] = Some(t.line);
            match field {
                "from" => cam.from = self.vec3(ent, "from")?,
                "at" => cam.at = self.vec3(ent, "at")?,
                "up" => cam.up = self.vec3(ent, "up")?,
                "angle" => {
                    let line = self.lx.peek().map(|t| t.line).unwrap_or(self.lx.last_line);
                    let a = self.number(ent, "angle")?;
                    if !(a > 0.0 && a < 180.0) {
                        return Err(self.err(
                            line,
                            ErrorKind::OutOfRange {
                                entity: ent.clone(),
                                what: "angle".into(),
                                value: format!("{a}"),
                                reason: "the field of view must be between 0 and 180 degrees"
                                    .into(),
                            },
                        ));
                    }
                    cam.angle = a;
                }
                "hither" => cam.hither = self.number(ent, "hither")?,
                _ => {
                    let why = "a resolution is a whole number of pixels from 1 to 65536";
                    let x = self.count(ent, "resolution x", 1, MAX_RESOLUTION, why)?;
                    let y = self.count(ent, "resolution y", 1, MAX_RESOLUTION, why)?;
                    cam.resolution = (x as u32, y as u32);
                }
            }
        }
        for (i, field) in VIEW_FIELDS.iter().enumerate() {
            if seen[i].is_none() {
                if *field == "hither" {
                    self.warn(ent.line, "view has no `hither` line; it is ignored anyway");
                    continue;
                }
                let line = self.lx.peek().map(|t| t.line).unwrap_or(self.lx.last_line);
                return Err(self.err(
                    line,
                    ErrorKind::MissingViewField {
                        entity: ent.clone(),
                        field,
                    },
                ));
            }
        }
        let d = cam.at - cam.from;
        if d.length_squared() == 0.0 || !d.length_squared().is_finite() {
            return Err(self.err(
                ent.line,
                ErrorKind::Degenerate {
                    entity: ent.clone(),
                    reason:
                        "`from` and `at` are the same point (or too far apart): no view direction"
                            .into(),
                },
            ));
        }
        let r = d.normalize().cross(cam.up);
        if !(r.length() > 1e-12 * cam.up.length()) || !r.is_finite() {
            return Err(self.err(
                ent.line,
                ErrorKind::Degenerate {
                    entity: ent.clone(),
                    reason: "`up` is zero or parallel to the view direction".into(),
                },
            ));
        }
        self.scene.camera = cam;
        self.view_line = Some(ent.line);
        Ok(())
    }

    fn background(&mut self, ent: &Entity) -> R<()> {
        let c = self.color(ent, "background colour")?;
        if let Some(l) = self.background_line {
            self.warn(
                ent.line,
                format!("second background replaces the one on line {l}"),
            );
        }
        self.background_line = Some(ent.line);
        self.scene.background = c;
        Ok(())
    }

    fn light(&mut self, ent: &Entity) -> R<()> {
        let p = self.vec3(ent, "position")?;
        if let Some(t) = self.lx.peek() {
            if !is_keyword(t.text) {
                self.color(ent, "light colour")?;
                self.warn(
                    ent.line,
                    "light colour ignored: lights are white (docs/ray-tracer.md)",
                );
            }
        }
        if let (Some(l), false) = (self.first_object_line, self.late_light_warned) {
            self.late_light_warned = true;
            self.warn(
                ent.line,
                format!("light after the first object (line {l}): the spec puts lights before all objects; accepted"),
            );
        }
        self.scene.lights.push(Light { position: p });
        Ok(())
    }

    fn surface_entity(&mut self, ent: &Entity) -> R<()> {
        let color = self.color(ent, "colour")?;
        let kd = self.bounded(ent, "Kd", 0.0, false, "coefficients must be ≥ 0")?;
        let ks = self.bounded(ent, "Ks", 0.0, false, "coefficients must be ≥ 0")?;
        let shine = self.bounded(ent, "Shine", 0.0, false, "the Phong exponent must be ≥ 0")?;
        let kt = self.bounded(ent, "T", 0.0, false, "coefficients must be ≥ 0")?;
        let ior = self.bounded(ent, "ior", 0.0, true, "an index of refraction must be > 0")?;
        let s = self.scene.add_surface(Surface {
            color,
            kd,
            ks,
            shine,
            kt,
            ior,
        });
        self.surface = Some(s);
        Ok(())
    }

    fn sphere(&mut self, ent: &Entity) -> R<()> {
        let center = self.vec3(ent, "centre")?;
        let radius = self.bounded(
            ent,
            "radius",
            0.0,
            true,
            "a radius must be > 0 (inside-only spheres are not supported)",
        )?;
        self.push_object(ent.line, Shape::Sphere { center, radius });
        Ok(())
    }

    fn cone(&mut self, ent: &Entity) -> R<()> {
        let why = "a radius must be ≥ 0 (inside-only cones are not supported)";
        let base = self.vec3(ent, "base")?;
        let base_radius = self.bounded(ent, "base radius", 0.0, false, why)?;
        let apex = self.vec3(ent, "apex")?;
        let apex_radius = self.bounded(ent, "apex radius", 0.0, false, why)?;
        if base_radius == 0.0 && apex_radius == 0.0 {
            return Err(self.err(
                ent.line,
                ErrorKind::OutOfRange {
                    entity: ent.clone(),
                    what: "each radius".into(),
                    value: "0".into(),
                    reason: "at least one radius must be > 0".into(),
                },
            ));
        }
        let len2 = (apex - base).length_squared();
        if len2 == 0.0 || !len2.is_finite() {
            return Err(self.err(
                ent.line,
                ErrorKind::Degenerate {
                    entity: ent.clone(),
                    reason: "base and apex are the same point (zero-length axis)".into(),
                },
            ));
        }
        self.push_object(
            ent.line,
            Shape::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
            },
        );
        Ok(())
    }

    fn polygon(&mut self, ent: &Entity) -> R<()> {
        let n = self.count(
            ent,
            "vertex count",
            3,
            MAX_VERTICES,
            "a polygon has 3 to 1048576 vertices",
        )?;
        let mut vertices = Vec::new();
        for i in 1..=n {
            vertices.push(self.vec3(ent, &format!("vertex {i} of {n}"))?);
        }
        let normal = (vertices[1] - vertices[0]).cross(vertices[2] - vertices[0]);
        if !(normal.length_squared() > 0.0) || !normal.is_finite() {
            self.warn(
                ent.line,
                "degenerate polygon (its first three vertices are collinear): it is never hit",
            );
        }
        self.push_object(ent.line, Shape::Polygon { vertices });
        Ok(())
    }

    fn patch(&mut self, ent: &Entity) -> R<()> {
        let n = self.count(
            ent,
            "vertex count",
            3,
            MAX_VERTICES,
            "a patch has 3 vertices (more are read and ignored)",
        )?;
        let mut vertices = [DVec3::ZERO; 3];
        let mut normals = [DVec3::ZERO; 3];
        for i in 1..=n {
            let v = self.vec3(ent, &format!("vertex {i} of {n}"))?;
            let nv = self.vec3(ent, &format!("normal {i} of {n}"))?;
            if i <= 3 {
                vertices[i as usize - 1] = v;
                normals[i as usize - 1] = nv;
            }
        }
        if n > 3 {
            self.warn(
                ent.line,
                format!(
                    "patch with {n} vertices: only triangles are supported, the first 3 are kept"
                ),
            );
        }
        let normal = (vertices[1] - vertices[0]).cross(vertices[2] - vertices[0]);
        if !(normal.length_squared() > 0.0) || !normal.is_finite() {
            self.warn(
                ent.line,
                "degenerate patch (its vertices are collinear): it is never hit",
            );
        }
        if normals.iter().any(|n| n.length_squared() == 0.0) {
            self.warn(
                ent.line,
                "patch has a zero vertex normal: where the interpolated normal vanishes the \
                 triangle's own normal is used",
            );
        }
        self.push_object(ent.line, Shape::Patch { vertices, normals });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_scene() {
        let p = parse_str(
            "b 0.1 0.2 0.3\nv\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\nresolution 64 48\n\
             l 1 2 3\nf 1 0 0 1 0 0 0 1\ns 0 0 0 1\n",
            "t.nff",
        )
        .unwrap();
        assert_eq!(p.scene.objects.len(), 1);
        assert_eq!(p.scene.camera.resolution, (64, 48));
        assert_eq!(p.scene.background, DVec3::new(0.1, 0.2, 0.3));
        assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    }
}
