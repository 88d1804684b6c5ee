//! Full-size reference renders, for timing and for looking at (ignored by default):
//!
//! ```sh
//! cargo test --release -p ppds-host --test reference_full -- --ignored --nocapture
//! ```
//!
//! PNGs go to `target/tmp/reference/`.

use std::time::Instant;

use ppds_host::image::PixelFormat;
use ppds_host::nff;
use ppds_host::reference::{render, Options};
use ppds_host::spd;

fn run(name: &str, scene: &ppds_host::scene::Scene, w: u32, h: u32, threads: usize) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("reference");
    std::fs::create_dir_all(&dir).unwrap();
    let opts = Options {
        format: PixelFormat::Rgb,
        threads,
        ..Options::default()
    };
    let t = Instant::now();
    let img = render(scene, w, h, &opts);
    let secs = t.elapsed().as_secs_f64();
    let path = dir.join(format!("{name}-{w}x{h}.png"));
    img.write_png(&path).unwrap();
    img.to_grey()
        .write_png(dir.join(format!("{name}-{w}x{h}-grey.png")))
        .unwrap();
    let bg = scene
        .background
        .to_array()
        .map(ppds_host::image::channel_to_u8);
    let misses = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| img.rgb(x, y) == Some(bg))
        .count();
    println!(
        "{name} {w}x{h}, {} objects, {threads} thread(s): {secs:.3} s, {:.2} % of pixels not background -> {}",
        scene.objects.len(),
        100.0 * (1.0 - misses as f64 / (w as f64 * h as f64)),
        path.display()
    );
}

#[test]
#[ignore]
fn full_size_renders() {
    let threads: usize = std::env::var("THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let thesis = nff::read_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/thesis-20.nff"
    ))
    .unwrap()
    .scene;
    run("thesis-20", &thesis, 640, 480, threads);
    for sf in [2, 3, 4] {
        let s = spd::balls(sf).unwrap();
        run(&format!("balls-{sf}"), &s, 512, 512, threads);
    }
    run("balls-4", &spd::balls(4).unwrap(), 640, 480, threads);
}
