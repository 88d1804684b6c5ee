//! The SPD sphereflake generator: counts per size factor and the committed scene file.

use ppds_host::nff;
use ppds_host::scene::Shape;
use ppds_host::spd::{balls, balls_nff, balls_sphere_count, SpdError, MAX_SIZE_FACTOR};

#[test]
fn sphere_counts_per_size_factor() {
    for (sf, spheres) in [(0, 1), (1, 10), (2, 91), (3, 820), (4, 7381)] {
        assert_eq!(balls_sphere_count(sf), spheres);
        let s = balls(sf).unwrap();
        let (sp, cones, polys, patches) = s.counts();
        assert_eq!(
            (sp, cones, polys, patches),
            (spheres as usize, 0, 1, 0),
            "sf {sf}"
        );
        assert_eq!(s.objects.len(), spheres as usize + 1);
        assert_eq!(s.lights.len(), 3);
        // Ids are 1-based in order: the floor first.
        assert!(matches!(s.objects[0].shape, Shape::Polygon { .. }));
        assert!(s
            .objects
            .iter()
            .enumerate()
            .all(|(i, o)| o.id == i as u32 + 1));
    }
}

#[test]
fn too_large_is_an_error() {
    assert_eq!(
        balls(MAX_SIZE_FACTOR + 1).unwrap_err(),
        SpdError::TooLarge(MAX_SIZE_FACTOR + 1)
    );
}

#[test]
fn the_flake_fits_in_the_unit_sphere_and_sits_above_the_floor() {
    let s = balls(3).unwrap();
    for o in &s.objects[1..] {
        let Shape::Sphere { center, radius } = o.shape else {
            panic!("object {} is not a sphere", o.id)
        };
        assert!(center.length() + radius <= 1.0 + 1e-9, "object {}", o.id);
    }
    // SPD's floor is at z = -1/2, where the big sphere (object 2) rests; no sphere
    // reaches below it.
    let lowest = s.objects[1..]
        .iter()
        .map(|o| o.bounds().min.z)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(lowest, -0.5);
    assert_eq!(s.objects[1].bounds().min.z, -0.5);
}

#[test]
fn nff_text_reads_back_to_the_same_scene() {
    for sf in 0..=3 {
        let text = balls_nff(sf).unwrap();
        assert!(text.starts_with('#'));
        // SPD v3 order: the background comes before the view.
        let first = text.lines().find(|l| !l.starts_with('#')).unwrap();
        assert!(first.starts_with("b "), "{first}");
        let parsed = nff::parse_str(&text, "balls.nff").unwrap();
        assert!(parsed.warnings.is_empty(), "{:?}", parsed.warnings);
        assert_eq!(parsed.scene, balls(sf).unwrap(), "sf {sf}");
    }
}

/// `scenes/balls-2.nff` is the generator's output; `UPDATE_SCENES=1 cargo test` rewrites it.
#[test]
fn committed_balls_2_matches_the_generator() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/balls-2.nff");
    let text = balls_nff(2).unwrap();
    if std::env::var_os("UPDATE_SCENES").is_some() {
        std::fs::write(path, &text).unwrap();
    }
    let committed = std::fs::read_to_string(path).expect("scenes/balls-2.nff");
    assert_eq!(committed, text, "regenerate with UPDATE_SCENES=1");
}
