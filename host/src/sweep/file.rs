//! The sweep file: a small TOML file naming a set of runs (`docs/cost-model.md`,
//! "Sweeps").
//!
//! ```toml
//! name = "nodes-1-27"            # the sweep's name (results carry it)
//! out = "results/sweeps/nodes"   # default output directory, relative to the sweep file
//!
//! [base]                         # what every run starts from
//! size = "160x120"
//! frames = 4
//!
//! [vary]                         # every combination of these lists is one run
//! workers = [1, 2, 3, 7, 26]
//! root = ["corner", "centre"]
//!
//! [[run]]                        # and these runs as well (each overrides [base])
//! topology = "grid-4x4x4-corner"
//! ```
//!
//! Every setting (`scene`, `objects`, `workers`, `topology`, `root`, `size`, `frames`,
//! `seed`, `speed`, `coherence`, `scalar`, `trace`, `vm`) may stand in `[base]`, in a
//! `[[run]]` and, as a list, in `[vary]`. A setting left out is `ppds run`'s default
//! for it; `vm` left out (or `"auto"`) is the virtual memory `ppds run` picks
//! without `--vm` (`run::plan_vm`). Unknown keys are errors; every error names the file and
//! line.

use super::{RootChoice, RunConfig, SceneChoice, TopologyChoice};
use crate::run::{ScalarKind, Vm};
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// What is wrong with a sweep file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SweepFileError {
    /// The file.
    pub file: String,
    /// The line (from 1), when the error has one.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SweepFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.file, l, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for SweepFileError {}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDe {
    name: Option<Spanned<String>>,
    description: Option<String>,
    out: Option<Spanned<String>>,
    base: Option<Spanned<SettingsDe>>,
    vary: Option<Spanned<VaryDe>>,
    #[serde(default)]
    run: Vec<Spanned<SettingsDe>>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SettingsDe {
    scene: Option<Spanned<String>>,
    objects: Option<Spanned<i64>>,
    workers: Option<Spanned<i64>>,
    topology: Option<Spanned<String>>,
    root: Option<Spanned<String>>,
    size: Option<Spanned<String>>,
    frames: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
    speed: Option<Spanned<f64>>,
    coherence: Option<Spanned<bool>>,
    scalar: Option<Spanned<String>>,
    trace: Option<Spanned<bool>>,
    vm: Option<Spanned<String>>,
}

type List<T> = Option<Spanned<Vec<Spanned<T>>>>;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct VaryDe {
    scene: List<String>,
    objects: List<i64>,
    workers: List<i64>,
    topology: List<String>,
    root: List<String>,
    size: List<String>,
    frames: List<i64>,
    seed: List<i64>,
    speed: List<f64>,
    coherence: List<bool>,
    scalar: List<String>,
    trace: List<bool>,
    vm: List<String>,
}

/// A parsed sweep file: its name, where results go by default, and its runs in order.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepFile {
    /// The sweep's name (default: the file's stem).
    pub name: String,
    /// A description, if the file has one.
    pub description: Option<String>,
    /// The default output directory (resolved against the file's directory).
    pub out: Option<PathBuf>,
    /// The runs, in order: the `[vary]` combinations (last key fastest), then `[[run]]`.
    pub runs: Vec<RunConfig>,
}

/// The most runs one sweep file may expand to (a typo such as `seed = [0..]` in a
/// product must not start a million runs).
pub const MAX_RUNS: usize = 10_000;

/// The most frames a run may have: `ppds run --frames`'s bound (1 to 1 000 000), so a
/// sweep file takes every run `ppds run` takes.
pub const MAX_FRAMES: u32 = 1_000_000;

pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

struct Ctx<'a> {
    text: &'a str,
    file: String,
    dir: PathBuf,
}

impl Ctx<'_> {
    fn err<T>(&self, at: &Spanned<T>, message: impl Into<String>) -> SweepFileError {
        SweepFileError {
            file: self.file.clone(),
            line: Some(line_of(self.text, at.span().start)),
            message: message.into(),
        }
    }
}

/// One setting's value with the place it came from, for error messages.
#[derive(Clone, Debug)]
enum Val {
    Str(Spanned<String>),
    Int(Spanned<i64>),
    Float(Spanned<f64>),
    Bool(Spanned<bool>),
}

const KEYS: [&str; 13] = [
    "scene",
    "objects",
    "workers",
    "topology",
    "root",
    "size",
    "frames",
    "seed",
    "speed",
    "coherence",
    "scalar",
    "trace",
    "vm",
];

fn settings_pairs(s: &SettingsDe) -> Vec<(&'static str, Val)> {
    let mut v = Vec::new();
    let mut push = |k: &'static str, x: Option<Val>| {
        if let Some(x) = x {
            v.push((k, x));
        }
    };
    push("scene", s.scene.clone().map(Val::Str));
    push("objects", s.objects.clone().map(Val::Int));
    push("workers", s.workers.clone().map(Val::Int));
    push("topology", s.topology.clone().map(Val::Str));
    push("root", s.root.clone().map(Val::Str));
    push("size", s.size.clone().map(Val::Str));
    push("frames", s.frames.clone().map(Val::Int));
    push("seed", s.seed.clone().map(Val::Int));
    push("speed", s.speed.clone().map(Val::Float));
    push("coherence", s.coherence.clone().map(Val::Bool));
    push("scalar", s.scalar.clone().map(Val::Str));
    push("trace", s.trace.clone().map(Val::Bool));
    push("vm", s.vm.clone().map(Val::Str));
    v
}

fn vary_lists(v: &VaryDe) -> Vec<(&'static str, Spanned<()>, Vec<Val>)> {
    fn list<T: Clone>(
        k: &'static str,
        l: &List<T>,
        f: fn(Spanned<T>) -> Val,
    ) -> Option<(&'static str, Spanned<()>, Vec<Val>)> {
        l.as_ref().map(|l| {
            (
                k,
                Spanned::new(l.span(), ()),
                l.get_ref().iter().cloned().map(f).collect(),
            )
        })
    }
    [
        list("scene", &v.scene, Val::Str),
        list("objects", &v.objects, Val::Int),
        list("workers", &v.workers, Val::Int),
        list("topology", &v.topology, Val::Str),
        list("root", &v.root, Val::Str),
        list("size", &v.size, Val::Str),
        list("frames", &v.frames, Val::Int),
        list("seed", &v.seed, Val::Int),
        list("speed", &v.speed, Val::Float),
        list("coherence", &v.coherence, Val::Bool),
        list("scalar", &v.scalar, Val::Str),
        list("trace", &v.trace, Val::Bool),
        list("vm", &v.vm, Val::Str),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The settings before they are checked: each key's value and where it was written.
#[derive(Clone, Debug, Default)]
struct Raw(Vec<(&'static str, Val)>);

impl Raw {
    fn set(&mut self, k: &'static str, v: Val) {
        self.0.retain(|(x, _)| *x != k);
        self.0.push((k, v));
    }
    fn get(&self, k: &str) -> Option<&Val> {
        self.0.iter().find(|(x, _)| *x == k).map(|(_, v)| v)
    }
}

/// Parses sweep file text. `file` names it in errors; relative paths in it (scenes,
/// topology files, `out`) are resolved against `dir`.
///
/// # Errors
/// A syntax error, an unknown key, a value of the wrong type or out of range, a bad
/// topology, or more than [`MAX_RUNS`] runs, each with the file and line.
pub fn parse(text: &str, file: &str, dir: &Path) -> Result<SweepFile, SweepFileError> {
    let ctx = Ctx {
        text,
        file: file.to_string(),
        dir: dir.to_path_buf(),
    };
    let de: FileDe = toml::from_str(text).map_err(|e| SweepFileError {
        file: file.to_string(),
        line: e.span().map(|s| line_of(text, s.start)),
        message: e.message().trim().to_string(),
    })?;
    let name = match &de.name {
        Some(n) if n.get_ref().trim().is_empty() => {
            return Err(ctx.err(n, "name must not be empty"));
        }
        Some(n) => n.get_ref().clone(),
        None => Path::new(file)
            .file_stem()
            .map_or("sweep".to_string(), |s| s.to_string_lossy().into_owned()),
    };
    let out = de.out.as_ref().map(|o| dir.join(o.get_ref()));
    let mut base = Raw::default();
    if let Some(b) = &de.base {
        for (k, v) in settings_pairs(b.get_ref()) {
            base.set(k, v);
        }
    }
    let mut raws: Vec<(Raw, usize)> = Vec::new();
    let base_line = de
        .base
        .as_ref()
        .map_or(1, |b| line_of(text, b.span().start));
    match &de.vary {
        Some(v) => {
            let lists = vary_lists(v.get_ref());
            let mut total: usize = 1;
            for (k, at, vals) in &lists {
                if vals.is_empty() {
                    return Err(ctx.err(at, format!("vary.{k} is an empty list")));
                }
                total = total.saturating_mul(vals.len());
                if total > MAX_RUNS {
                    return Err(ctx.err(
                        at,
                        format!("[vary] makes more than {MAX_RUNS} runs; split the sweep"),
                    ));
                }
            }
            let vary_line = line_of(text, v.span().start);
            // Cartesian product, the last key fastest.
            let mut idx = vec![0usize; lists.len()];
            for _ in 0..total {
                let mut r = base.clone();
                for (i, (k, _, vals)) in lists.iter().enumerate() {
                    r.set(k, vals[idx[i]].clone());
                }
                raws.push((r, vary_line));
                for i in (0..lists.len()).rev() {
                    idx[i] += 1;
                    if idx[i] < lists[i].2.len() {
                        break;
                    }
                    idx[i] = 0;
                }
            }
        }
        None if de.run.is_empty() => raws.push((base.clone(), base_line)),
        None => {}
    }
    for r in &de.run {
        let mut x = base.clone();
        for (k, v) in settings_pairs(r.get_ref()) {
            x.set(k, v);
        }
        raws.push((x, line_of(text, r.span().start)));
    }
    if raws.len() > MAX_RUNS {
        return Err(SweepFileError {
            file: file.to_string(),
            line: None,
            message: format!("the sweep has {} runs; at most {MAX_RUNS}", raws.len()),
        });
    }
    let runs = raws
        .iter()
        .map(|(r, line)| resolve(&ctx, r, *line))
        .collect::<Result<Vec<_>, _>>()?;
    let _ = KEYS;
    Ok(SweepFile {
        name,
        description: de.description.clone(),
        out,
        runs,
    })
}

/// Reads and parses a sweep file.
///
/// # Errors
/// The file cannot be read, or [`parse`]'s errors.
pub fn read(path: &Path) -> Result<SweepFile, SweepFileError> {
    let text = std::fs::read_to_string(path).map_err(|e| SweepFileError {
        file: path.display().to_string(),
        line: None,
        message: format!("cannot read: {e}"),
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse(&text, &path.display().to_string(), dir)
}

fn int_in(
    ctx: &Ctx<'_>,
    v: &Spanned<i64>,
    k: &str,
    lo: i64,
    hi: i64,
) -> Result<u32, SweepFileError> {
    let x = *v.get_ref();
    if x < lo || x > hi {
        return Err(ctx.err(v, format!("{k} = {x}: must be {lo} to {hi}")));
    }
    Ok(x as u32)
}

fn resolve(ctx: &Ctx<'_>, r: &Raw, line: usize) -> Result<RunConfig, SweepFileError> {
    let mut c = RunConfig::default();
    let wrong = |k: &str, v: &Val, what: &str| -> SweepFileError {
        let (s, got) = match v {
            Val::Str(s) => (s.span(), "a string"),
            Val::Int(s) => (s.span(), "an integer"),
            Val::Float(s) => (s.span(), "a number"),
            Val::Bool(s) => (s.span(), "a boolean"),
        };
        SweepFileError {
            file: ctx.file.clone(),
            line: Some(line_of(ctx.text, s.start)),
            message: format!("{k} must be {what}, not {got}"),
        }
    };
    for (k, v) in &r.0 {
        match (*k, v) {
            ("scene", Val::Str(s)) => {
                c.scene = if s.get_ref() == "thesis-20" {
                    SceneChoice::Thesis20
                } else {
                    let p = ctx.dir.join(s.get_ref());
                    if !p.is_file() {
                        return Err(ctx.err(
                            s,
                            format!(
                                "scene {:?}: no such file ({}); use \"thesis-20\" or an NFF file relative to the sweep file",
                                s.get_ref(),
                                p.display()
                            ),
                        ));
                    }
                    SceneChoice::File(p)
                };
            }
            ("objects", Val::Int(s)) => {
                c.objects = Some(int_in(
                    ctx,
                    s,
                    "objects",
                    1,
                    super::scenes::MAX_OBJECTS as i64,
                )?)
            }
            ("workers", Val::Int(s)) => c.workers = Some(int_in(ctx, s, "workers", 1, 127)?),
            ("topology", Val::Str(s)) => {
                c.topology =
                    TopologyChoice::parse(s.get_ref(), &ctx.dir).map_err(|m| ctx.err(s, m))?;
            }
            ("root", Val::Str(s)) => {
                c.root = match s.get_ref().as_str() {
                    "corner" => RootChoice::Corner,
                    "centre" | "center" => RootChoice::Centre,
                    o => {
                        return Err(ctx.err(s, format!("root {o:?}: use \"corner\" or \"centre\"")))
                    }
                }
            }
            ("size", Val::Str(s)) => {
                c.size = super::parse_size(s.get_ref()).map_err(|m| ctx.err(s, m))?;
            }
            ("frames", Val::Int(s)) => c.frames = int_in(ctx, s, "frames", 1, MAX_FRAMES as i64)?,
            ("seed", Val::Int(s)) => c.seed = int_in(ctx, s, "seed", 0, u32::MAX as i64)?,
            ("speed", Val::Float(s)) => {
                let x = *s.get_ref();
                if !x.is_finite() || x < 0.0 {
                    return Err(ctx.err(s, format!("speed = {x}: must be a finite number ≥ 0")));
                }
                c.speed = x;
            }
            ("coherence", Val::Bool(s)) => c.coherence = *s.get_ref(),
            ("scalar", Val::Str(s)) => {
                c.scalar = s
                    .get_ref()
                    .parse::<ScalarKind>()
                    .map_err(|m| ctx.err(s, m))?;
            }
            ("trace", Val::Bool(s)) => c.trace = *s.get_ref(),
            ("vm", Val::Str(s)) => {
                c.vm = match s.get_ref().as_str() {
                    "auto" => None,
                    o => Some(o.parse::<Vm>().map_err(|_| {
                        ctx.err(
                            s,
                            format!(
                            "vm {o:?}: use \"auto\" (what ppds run picks), \"whole\" or \"pages\""
                        ),
                        )
                    })?),
                }
            }
            (k, v) => {
                let what = match k {
                    "objects" | "workers" | "frames" | "seed" => "an integer",
                    "speed" => "a number",
                    "coherence" | "trace" => "true or false",
                    _ => "a string",
                };
                return Err(wrong(k, v, what));
            }
        }
    }
    let at = |k: &str| -> usize {
        match r.get(k) {
            Some(Val::Str(s)) => line_of(ctx.text, s.span().start),
            Some(Val::Int(s)) => line_of(ctx.text, s.span().start),
            Some(Val::Float(s)) => line_of(ctx.text, s.span().start),
            Some(Val::Bool(s)) => line_of(ctx.text, s.span().start),
            None => line,
        }
    };
    let fail = |k: &str, m: String| SweepFileError {
        file: ctx.file.clone(),
        line: Some(at(k)),
        message: m,
    };
    if c.objects.is_some() && !matches!(c.scene, SceneChoice::Thesis20) {
        return Err(fail(
            "objects",
            "objects = N varies the built-in thesis-20 scene only (scene = \"thesis-20\")".into(),
        ));
    }
    if c.coherence && c.vm == Some(Vm::Pages) {
        return Err(fail(
            "vm",
            "vm = \"pages\" does not go with coherence = true (its nets tell remote records by the whole memory they came in, as ppds run --vm pages --coherence says); use vm = \"whole\" or \"auto\"".into(),
        ));
    }
    if c.coherence && !super::COHERENCE_AVAILABLE {
        return Err(fail(
            "coherence",
            "coherence = true: this build's `ppds run` has no coherence switch yet (issue 6); use coherence = false".into(),
        ));
    }
    super::resolve_topology(&mut c).map_err(|m| {
        let k = if r.get("topology").is_some() {
            "topology"
        } else {
            "workers"
        };
        fail(k, m)
    })?;
    Ok(c)
}
