//! The NFF reader: what it accepts, its warnings, one test per error kind, and never a
//! panic on any input.

use glam::DVec3;
use ppds_host::nff::{self, ErrorKind, NffError, Parsed};
use ppds_host::scene::Shape;
use proptest::prelude::*;

const VIEW: &str = "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\nresolution 64 48\n";

fn ok(text: &str) -> Parsed {
    match nff::parse_str(text, "t.nff") {
        Ok(p) => p,
        Err(e) => panic!("unexpected error: {e}"),
    }
}

fn err(text: &str) -> NffError {
    match nff::parse_str(text, "t.nff") {
        Ok(p) => panic!("expected an error, got {:?}", p.scene),
        Err(e) => e,
    }
}

/// The error is at `line` and its message starts with `t.nff:line: `.
fn at_line(e: &NffError, line: usize) {
    assert_eq!(e.line, line, "{e}");
    assert!(e.to_string().starts_with(&format!("t.nff:{line}: ")), "{e}");
}

fn scene_with(body: &str) -> String {
    format!("{VIEW}l 0 10 10 f 1 1 1 1 0 0 0 1\n{body}")
}

// ---------------------------------------------------------------------------------------
// Accepted input

#[test]
fn every_entity() {
    let p = ok(&scene_with(
        "s 1 2 3 0.5\n\
         c\n0 0 0 1\n0 2 0 0.5\n\
         p 4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\
         pp 3\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n",
    ));
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    let s = &p.scene;
    assert_eq!(s.objects.len(), 4);
    assert_eq!(
        s.objects.iter().map(|o| o.id).collect::<Vec<_>>(),
        [1, 2, 3, 4]
    );
    assert_eq!(
        s.objects[0].shape,
        Shape::Sphere {
            center: DVec3::new(1.0, 2.0, 3.0),
            radius: 0.5
        }
    );
    assert_eq!(
        s.objects[1].shape,
        Shape::Cone {
            base: DVec3::ZERO,
            base_radius: 1.0,
            apex: DVec3::new(0.0, 2.0, 0.0),
            apex_radius: 0.5
        }
    );
    assert!(matches!(&s.objects[2].shape, Shape::Polygon { vertices } if vertices.len() == 4));
    assert!(matches!(&s.objects[3].shape, Shape::Patch { normals, .. } if normals[2] == DVec3::Z));
    assert_eq!(s.camera.resolution, (64, 48));
    assert_eq!(s.camera.angle, 30.0);
    assert_eq!(s.lights.len(), 1);
    assert_eq!(s.surfaces.len(), 1);
}

#[test]
fn background_before_view_as_spd_v3_writes_it() {
    let p = ok(&format!(
        "b 0.078 0.361 0.753\n{VIEW}l 1 1 1\nf 1 1 1 1 0 0 0 1\ns 0 0 0 1\n"
    ));
    assert_eq!(p.scene.background, DVec3::new(0.078, 0.361, 0.753));
    assert!(p.warnings.is_empty());
}

#[test]
fn comments_and_any_layout() {
    // All on one line, tabs, CRLF, comments at line start, after values and inside a `v`.
    let one_line = "v from 0 0 10 at 0 0 0 up 0 1 0 angle 30 hither 1 resolution 64 48 \
                    l 0 10 10 f 1 1 1 1 0 0 0 1 s 0 0 0 1 p 3 0 0 0 1 0 0 0 1 0";
    let a = ok(one_line);
    let spread =
        "# header\r\nv\r\n# inside the view\r\nfrom\t0 0 10\r\nat 0\n0\n0\nup 0 1 0 # trailing\n\
                  angle 30 hither 1\nresolution\n64\n48\n\n\nl 0 10 10\nf 1 1 1\n1 0 0 0 1\n\
                  s 0 0 0 1 #c\np 3\n0 0 0 1 0 0\n0 1 0\n#end";
    let b = ok(spread);
    assert_eq!(a.scene, b.scene);
    assert_eq!(b.scene.objects.len(), 2);
}

#[test]
fn view_fields_in_any_order() {
    let p = ok(
        "v\nresolution 10 20\nangle 40\nup 0 0 1\nhither 0.01\nat 1 1 1\nfrom 5 5 5\n\
                l 0 0 9\nf 1 1 1 1 0 0 0 1\ns 0 0 0 1\n",
    );
    assert_eq!(p.scene.camera.resolution, (10, 20));
    assert_eq!(p.scene.camera.from, DVec3::splat(5.0));
}

#[test]
fn light_colour_is_read_and_ignored_with_a_warning() {
    let p = ok(&format!(
        "{VIEW}l 1 2 3 1 0.5 0.5\nl 4 5 6\nf 1 1 1 1 0 0 0 1\ns 0 0 0 1\n"
    ));
    assert_eq!(p.scene.lights.len(), 2);
    assert_eq!(p.scene.lights[0].position, DVec3::new(1.0, 2.0, 3.0));
    assert_eq!(p.warnings.len(), 1);
    let w = p.warnings[0].to_string();
    assert!(
        w.starts_with("t.nff:8: warning: light colour ignored"),
        "{w}"
    );
}

#[test]
fn patch_with_more_than_three_vertices_keeps_three_with_a_warning() {
    let p = ok(&scene_with(
        "pp 4\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\ns 5 5 5 1\n",
    ));
    assert_eq!(p.scene.objects.len(), 2);
    let Shape::Patch { vertices, .. } = &p.scene.objects[0].shape else {
        panic!()
    };
    assert_eq!(vertices[2], DVec3::new(1.0, 1.0, 0.0));
    assert_eq!(p.warnings.len(), 1);
    assert!(
        p.warnings[0].message.contains("first 3"),
        "{:?}",
        p.warnings
    );
    assert_eq!(p.warnings[0].line, 9);
}

#[test]
fn other_warnings() {
    // Object before any surface, late light, late view, repeated background, no hither,
    // a degenerate polygon.
    let p = ok(
        "s 0 0 0 1\nl 0 0 9\nv\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\n\
                resolution 8 8\nb 0 0 0\nb 1 1 1\np 3\n0 0 0\n1 1 1\n2 2 2\n",
    );
    let msgs: Vec<String> = p.warnings.iter().map(|w| w.to_string()).collect();
    let has = |line: usize, s: &str| {
        assert!(
            msgs.iter()
                .any(|m| m.starts_with(&format!("t.nff:{line}: warning: ")) && m.contains(s)),
            "no warning on line {line} with {s:?}: {msgs:#?}"
        )
    };
    has(1, "before any `f`");
    has(2, "light after the first object");
    has(3, "`v` after the first object");
    has(3, "no `hither`");
    has(10, "second background");
    has(11, "degenerate polygon");
    assert_eq!(p.scene.background, DVec3::ONE);
    assert_eq!(p.scene.surfaces.len(), 1);
}

#[test]
fn no_lights_or_objects_warn() {
    let p = ok(VIEW);
    assert_eq!(p.warnings.len(), 2, "{:?}", p.warnings);
}

#[test]
fn write_reads_back_exactly() {
    let text = scene_with(
        "s 1.1 2.2 3.3 0.1\nf 0.1 0.2 0.3 0.4 0.5 6 0.7 1.5\nc\n0 0 0 1\n0 2 0 0\n\
         p 3\n0 0 0\n1e-7 0 0\n0 1 0\npp 3\n0 0 0 0 0 1\n1 0 0 0 1 1\n0 1 0 1 0 1\n",
    );
    let a = ok(&text).scene;
    let b = ok(&nff::write(&a)).scene;
    assert_eq!(a, b);
    let c = ok(&nff::write_with(&a, true)).scene;
    assert_eq!(a, c);
}

#[test]
fn committed_scenes_read_cleanly() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes");
    let p = nff::read_file(format!("{dir}/thesis-20.nff")).unwrap();
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    let s = &p.scene;
    assert_eq!(s.objects.len(), 20);
    assert_eq!(s.lights.len(), 2);
    assert_eq!(s.camera.resolution, (640, 480));
    assert!(s
        .objects
        .iter()
        .all(|o| matches!(o.shape, Shape::Sphere { radius, .. } if radius == 1.0)));
    // A few reflective surfaces, the rest diffuse.
    let reflective = s
        .objects
        .iter()
        .filter(|o| s.surface_of(o).ks > 0.0)
        .count();
    assert!((3..=8).contains(&reflective), "{reflective}");
    // Small enough to embed in the binary.
    assert!(
        std::fs::metadata(format!("{dir}/thesis-20.nff"))
            .unwrap()
            .len()
            < 2048
    );

    let p = nff::read_file(format!("{dir}/balls-2.nff")).unwrap();
    assert!(p.warnings.is_empty());
    assert_eq!(p.scene.counts(), (91, 0, 1, 0));
}

// ---------------------------------------------------------------------------------------
// One test per error kind

#[test]
fn error_truncated() {
    // Before the next keyword: the error is on the keyword's line.
    let e = err(&scene_with("s 0 0 0\ns 1 1 1 1\n"));
    at_line(&e, 10);
    assert!(
        matches!(&e.kind, ErrorKind::Truncated { entity, expected, found }
        if entity.name == "sphere" && entity.line == 9 && expected == "radius" && found == "`s`")
    );
    assert!(
        e.to_string()
            .contains("sphere `s` (line 9) is truncated: expected radius"),
        "{e}"
    );
    // At the end of the file.
    let e = err(&scene_with("c\n0 0 0 1\n0 1"));
    at_line(&e, 11);
    assert!(matches!(&e.kind, ErrorKind::Truncated { found, .. } if found == "end of file"));
    // Fewer polygon vertices than declared.
    let e = err(&scene_with("p 4\n0 0 0\n1 0 0\n1 1 0\ns 0 0 0 1\n"));
    at_line(&e, 13);
    assert!(
        matches!(&e.kind, ErrorKind::Truncated { expected, .. } if expected == "vertex 4 of 4 x")
    );
    // A view field cut short by the next field.
    let e = err("v\nfrom 0 0\nat 0 0 0\n");
    at_line(&e, 3);
    assert!(matches!(&e.kind, ErrorKind::Truncated { entity, .. } if entity.name == "view"));
    // A light colour with two components.
    let e = err(&format!("{VIEW}l 0 0 0 1 1\n"));
    at_line(&e, 8);
    assert!(
        matches!(&e.kind, ErrorKind::Truncated { expected, .. } if expected == "light colour blue")
    );
}

#[test]
fn error_not_a_number() {
    let e = err(&scene_with("s 0 0 zero 1\n"));
    at_line(&e, 9);
    assert!(
        matches!(&e.kind, ErrorKind::NotANumber { what, token, .. } if what == "centre z" && token == "zero")
    );
    let e = err(&scene_with("f 1 1 1 1 0 0 0 1,5\n"));
    assert!(matches!(&e.kind, ErrorKind::NotANumber { what, .. } if what == "ior"));
    // Bytes that are not UTF-8 are shown, not trusted.
    let e = nff::parse_bytes(b"v\nfrom 0 \xff 0\n", "t.nff").unwrap_err();
    at_line(&e, 2);
    assert!(matches!(&e.kind, ErrorKind::NotANumber { token, .. } if token == "\u{fffd}"));
}

#[test]
fn error_not_finite() {
    for bad in ["nan", "inf", "-infinity", "1e999"] {
        let e = err(&scene_with(&format!("s 0 0 0 {bad}\n")));
        at_line(&e, 9);
        assert!(
            matches!(&e.kind, ErrorKind::NotFinite { what, .. } if what == "radius"),
            "{e}"
        );
    }
}

#[test]
fn error_bad_count() {
    for (body, why) in [
        ("p 2\n0 0 0\n1 0 0\n", "out of range"),
        ("p 0\n", "out of range"),
        ("p -3\n0 0 0\n1 0 0\n0 1 0\n", "not a whole number"),
        ("p 3.0\n0 0 0\n1 0 0\n0 1 0\n", "not a whole number"),
        ("p 99999999999999999999999\n", "too large"),
        ("p 2000000\n", "out of range"),
        ("pp 2\n0 0 0 0 0 1\n1 0 0 0 0 1\n", "out of range"),
    ] {
        let e = err(&scene_with(body));
        at_line(&e, 9);
        assert!(
            matches!(&e.kind, ErrorKind::BadCount { reason, .. } if reason.contains(why)),
            "{body:?}: {e}"
        );
    }
    let e = err("v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nresolution 0 48\n");
    at_line(&e, 6);
    assert!(matches!(&e.kind, ErrorKind::BadCount { what, .. } if what == "resolution x"));
}

#[test]
fn error_out_of_range() {
    for (body, what) in [
        ("s 0 0 0 0\n", "radius"),
        ("s 0 0 0 -1\n", "radius"),
        ("c\n0 0 0 -1\n0 1 0 1\n", "base radius"),
        ("c\n0 0 0 0\n0 1 0 0\n", "each radius"),
        ("f 1 1 1 1 0 0 0 0\n", "ior"),
        ("f 1 1 1 -1 0 0 0 1\n", "Kd"),
        ("f 1 -1 1 1 0 0 0 1\n", "colour"),
    ] {
        let e = err(&scene_with(body));
        assert!(
            matches!(&e.kind, ErrorKind::OutOfRange { what: w, .. } if w == what),
            "{body:?}: {e}"
        );
        assert!(e.to_string().starts_with("t.nff:"), "{e}");
    }
    let e = err("v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 180\n");
    at_line(&e, 5);
    assert!(matches!(&e.kind, ErrorKind::OutOfRange { what, .. } if what == "angle"));
    let e = err("b -0.1 0 0\n");
    at_line(&e, 1);
}

#[test]
fn error_degenerate() {
    let e = err(&scene_with("c\n1 1 1 1\n1 1 1 0.5\n"));
    at_line(&e, 9);
    assert!(matches!(&e.kind, ErrorKind::Degenerate { entity, .. } if entity.name == "cone"));
    let e = err("v\nfrom 1 2 3\nat 1 2 3\nup 0 1 0\nangle 30\nhither 1\nresolution 8 8\n");
    at_line(&e, 1);
    assert!(
        matches!(&e.kind, ErrorKind::Degenerate { reason, .. } if reason.contains("same point"))
    );
    let e = err("v\nfrom 0 5 0\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\nresolution 8 8\n");
    assert!(matches!(&e.kind, ErrorKind::Degenerate { reason, .. } if reason.contains("parallel")));
}

#[test]
fn error_unknown_keyword() {
    let e = err(&scene_with("s 0 0 0 1\nsphere 0 0 0 1\n"));
    at_line(&e, 10);
    assert_eq!(
        e.kind,
        ErrorKind::UnknownKeyword {
            token: "sphere".into()
        }
    );
    assert_eq!(e.to_string(), "t.nff:10: unknown keyword `sphere`");
    // Keywords are case-sensitive; control characters are escaped in the message.
    let e = err("V\n");
    at_line(&e, 1);
    let e = err("\u{1}x\n");
    assert!(e.to_string().contains("\\u{1}x"), "{e}");
}

#[test]
fn error_unexpected_number() {
    // More values than the entity takes.
    let e = err(&scene_with("s 0 0 0 1 2\n"));
    at_line(&e, 9);
    assert!(
        matches!(&e.kind, ErrorKind::UnexpectedNumber { token, after: Some(ent) }
        if token == "2" && ent.name == "sphere")
    );
    // More polygon vertices than declared.
    let e = err(&scene_with("p 3\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n"));
    at_line(&e, 13);
    assert!(
        matches!(&e.kind, ErrorKind::UnexpectedNumber { after: Some(ent), .. } if ent.name == "polygon")
    );
    let e = err("1 2 3\n");
    assert!(matches!(
        &e.kind,
        ErrorKind::UnexpectedNumber { after: None, .. }
    ));
}

#[test]
fn error_missing_view_field() {
    let e = err("v\nfrom 0 0 10\nat 0 0 0\nangle 30\nhither 1\nresolution 8 8\ns 0 0 0 1\n");
    at_line(&e, 7);
    assert!(matches!(
        &e.kind,
        ErrorKind::MissingViewField { field: "up", .. }
    ));
}

#[test]
fn error_duplicate_view_field() {
    let e = err("v\nfrom 0 0 10\nat 0 0 0\nfrom 1 1 1\n");
    at_line(&e, 4);
    assert!(matches!(
        &e.kind,
        ErrorKind::DuplicateViewField {
            field: "from",
            first_line: 2,
            ..
        }
    ));
}

#[test]
fn error_missing_view() {
    let e = err("l 0 0 1\nf 1 1 1 1 0 0 0 1\ns 0 0 0 1\n");
    assert_eq!(e.kind, ErrorKind::MissingView);
    at_line(&e, 3);
    let e = err("");
    assert_eq!(e.kind, ErrorKind::MissingView);
}

#[test]
fn error_duplicate_view() {
    let e = err(&format!("{VIEW}{VIEW}"));
    at_line(&e, 8);
    assert_eq!(e.kind, ErrorKind::DuplicateView { first_line: 1 });
}

#[test]
fn error_io() {
    let e = nff::read_file("/nonexistent/dir/x.nff").unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Io(_)));
    assert!(
        e.to_string()
            .starts_with("/nonexistent/dir/x.nff: cannot read"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------
// Never a panic

const VALID: &str = "b 0.1 0.1 0.2\nv\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\n\
    resolution 8 6\nl 5 5 10\nl -5 5 10 1 1 1\nf 1 0.5 0.5 0.7 0.3 10 0 1\ns 0 0 0 1\n\
    f 0.5 0.5 1 0.5 0.2 5 0.5 1.3\nc\n-2 -1 0 0.5\n-2 1 0 0.2\np 4\n-5 -2 -1\n5 -2 -1\n5 -2 -8\n\
    -5 -2 -8\npp 3\n2 0 0 0 0 1\n3 0 0 0 0 1\n2 1 0 0.3 0 1\n";

const PIECES: &[&str] = &[
    "v",
    "b",
    "l",
    "f",
    "c",
    "s",
    "p",
    "pp",
    "from",
    "at",
    "up",
    "angle",
    "hither",
    "resolution",
    "#",
    "# x\n",
    "\n",
    " ",
    "\t",
    "\r\n",
    "0",
    "1",
    "-1",
    "3",
    "4",
    "0.5",
    "1e308",
    "1e999",
    "nan",
    "inf",
    "-0",
    "2147483648",
    "99999999999999999999",
    "x",
    "\u{0}",
    "\u{ff}",
    "é",
    "+",
    "-",
    ".",
    "1.",
    ".5",
    "1e",
    "0x10",
];

fn tokens(text: &str) -> Vec<String> {
    text.split_inclusive(char::is_whitespace)
        .map(str::to_string)
        .collect()
}

/// Numbers that keep a file's structure but stress the geometry.
const NUMBERS: &[&str] = &[
    "0", "-0", "1", "-1", "0.5", "3", "1e-300", "-1e-300", "1e300", "-1e300", "1e-9", "7e15",
    "179.999", "0.0001",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the i-th numeric token with `NUMBERS[k]`.
    Renumber(usize, usize),
    Delete(usize),
    Duplicate(usize),
    Replace(usize, usize),
    Insert(usize, usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), 0..NUMBERS.len()).prop_map(|(a, b)| Mutation::Renumber(a, b)),
        1 => any::<usize>().prop_map(Mutation::Delete),
        1 => any::<usize>().prop_map(Mutation::Duplicate),
        1 => (any::<usize>(), 0..PIECES.len()).prop_map(|(a, b)| Mutation::Replace(a, b)),
        1 => (any::<usize>(), 0..PIECES.len()).prop_map(|(a, b)| Mutation::Insert(a, b)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn mutate(text: &str, muts: &[Mutation]) -> String {
    let mut t = tokens(text);
    for m in muts {
        if t.is_empty() {
            break;
        }
        let n = t.len();
        match *m {
            Mutation::Renumber(i, k) => {
                let numeric: Vec<usize> = (0..n)
                    .filter(|&j| t[j].trim().parse::<f64>().is_ok())
                    .collect();
                if !numeric.is_empty() {
                    let j = numeric[i % numeric.len()];
                    let ws: String = t[j].chars().filter(|c| c.is_whitespace()).collect();
                    t[j] = format!("{}{ws}", NUMBERS[k]);
                }
            }
            Mutation::Delete(i) => {
                t.remove(i % n);
            }
            Mutation::Duplicate(i) => {
                let x = t[i % n].clone();
                t.insert(i % n, x);
            }
            Mutation::Replace(i, p) => t[i % n] = format!("{} ", PIECES[p]),
            Mutation::Insert(i, p) => t.insert(i % (n + 1), format!("{} ", PIECES[p])),
            Mutation::Truncate(i) => t.truncate(i % (n + 1)),
        }
    }
    t.concat()
}

/// Parses, and when the text is accepted renders it tiny with the reference renderer:
/// neither may panic.
fn exercise(bytes: &[u8]) {
    if let Ok(p) = nff::parse_bytes(bytes, "fuzz.nff") {
        let img = ppds_host::reference::render(&p.scene, 4, 3, &Default::default());
        assert_eq!(img.data().len(), 12);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        exercise(&bytes);
    }

    #[test]
    fn arbitrary_strings_never_panic(s in "\\PC{0,300}") {
        exercise(s.as_bytes());
    }

    #[test]
    fn token_soup_never_panics(ps in proptest::collection::vec(0..PIECES.len(), 0..80)) {
        let text: String = ps.iter().map(|&i| format!("{} ", PIECES[i])).collect();
        exercise(text.as_bytes());
    }

    #[test]
    fn mutated_valid_files_never_panic(muts in proptest::collection::vec(mutation(), 1..6)) {
        exercise(mutate(VALID, &muts).as_bytes());
        let thesis = include_str!("../../scenes/thesis-20.nff");
        exercise(mutate(thesis, &muts).as_bytes());
    }
}

#[test]
fn the_valid_fuzz_seed_is_valid() {
    let p = ok(VALID);
    assert_eq!(p.scene.objects.len(), 4);
}

#[test]
fn a_utf8_byte_order_mark_is_not_a_keyword() {
    let text = "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 30\nresolution 64 48\ns 0 0 0 1\n";
    let with_bom = [b"\xEF\xBB\xBF".as_slice(), text.as_bytes()].concat();
    let a = ppds_host::nff::parse_bytes(&with_bom, "bom.nff").unwrap();
    let b = ppds_host::nff::parse_str(text, "bom.nff").unwrap();
    assert_eq!(a.scene, b.scene);
}
