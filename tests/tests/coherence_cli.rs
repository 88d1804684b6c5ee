//! Coherence as a user gets it: `ppds run`'s library path (`ppds_host::run::run`, what
//! the command line calls) with `--coherence`, `--moving`, `--net-threshold`,
//! `--motion`, `--local-first` and `--check-against-full` (issue 6; `docs/coherence.md`).
//! The runs go through the printer-port card at 166 KB/s; the harness's fast PC gives
//! the reference figures (the pixels a frame re-traces and its image do not depend on
//! how fast the PC is).

mod coherence_harness;
use coherence_harness as h;
use ppds_host::image::Image;
use ppds_host::run::{self, RunError, RunOptions, RunSummary};
use std::path::PathBuf;

const W: u32 = 64;
const H: u32 = 48;

fn opts(frames: u32) -> RunOptions {
    RunOptions {
        size: Some((W, H)),
        frames: Some(frames),
        keep_frames: true,
        coherence: true,
        ..RunOptions::default()
    }
}

fn ok(o: &RunOptions) -> RunSummary {
    match run::run(o) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

fn err(o: RunOptions) -> String {
    match run::run(&o) {
        Ok(_) => panic!("accepted: {o:?}"),
        Err(RunError::Failed(s)) => panic!("started and failed: {}", RunError::Failed(s)),
        Err(e) => e.to_string(),
    }
}

fn tmp(name: &str, text: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("ppds-coh-cli-{}-{name}", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

fn words(img: &Image) -> Vec<u32> {
    img.data().iter().map(|&v| v as u32).collect()
}

#[test]
fn bad_coherence_options_are_clear_errors() {
    let e = err(RunOptions {
        coherence: false,
        check_against_full: true,
        ..opts(2)
    });
    assert!(
        e.contains("--check-against-full") && e.contains("add --coherence"),
        "{e}"
    );
    let e = err(RunOptions {
        moving: Some(21),
        ..opts(2)
    });
    assert!(
        e.contains("--moving 21: the scene has 20 sphere(s) that can move"),
        "{e}"
    );
    let e = err(RunOptions {
        moving: Some(0),
        ..opts(2)
    });
    assert!(e.contains("--moving 0"), "{e}");
    let e = err(RunOptions {
        net_threshold: Some(-0.5),
        ..opts(2)
    });
    assert!(e.contains("net threshold -0.5"), "{e}");
    let script = tmp("ok.txt", "2 1 at 0 0 0\n");
    let e = err(RunOptions {
        moving: Some(3),
        motion: Some(script.clone()),
        ..opts(2)
    });
    assert!(e.contains("--moving") && e.contains("--motion"), "{e}");
    // Script errors name the file and the line.
    let bad = tmp(
        "bad.txt",
        "# frame object at x y z\n2 1 at 0 0 0\n3 1 at 0 zero 0\n",
    );
    let e = err(RunOptions {
        motion: Some(bad.clone()),
        ..opts(3)
    });
    assert_eq!(
        e,
        format!(
            "{}:3: y \"zero\" is not a finite number of at most 1e18 in size",
            bad.display()
        )
    );
    let e = err(RunOptions {
        motion: Some(script.clone()),
        ..opts(1)
    });
    assert_eq!(
        e,
        format!(
            "{}:1: frame 2, but the run has 1 frame(s) (--frames)",
            script.display()
        )
    );
    let e = err(RunOptions {
        motion: Some(PathBuf::from("/nonexistent/motion.txt")),
        ..opts(2)
    });
    assert!(
        e.starts_with("/nonexistent/motion.txt: cannot read the motion script"),
        "{e}"
    );
    let many: String = (1..=20)
        .map(|i| format!("2 {i} by 0 0 0.5\n2 {i} by 0 0 0.5\n"))
        .collect();
    let twice = tmp("twice.txt", &many);
    let e = err(RunOptions {
        motion: Some(twice.clone()),
        ..opts(2)
    });
    assert_eq!(
        e,
        format!(
            "{}:2: object 1 moves twice in frame 2 (also line 1)",
            twice.display()
        )
    );
    for p in [script, bad, twice] {
        let _ = std::fs::remove_file(p);
    }
}

/// thesis-20 at 64×48, four frames, all twenty spheres moving at speed 1 (seed 0): the
/// report's pixels, coherence and blocks per frame, and the frames, against the
/// harness's run of the same motion.
#[test]
fn a_coherence_run_reports_each_frame_and_matches_the_harness() {
    let s = ok(&opts(4));
    let r = &s.report;
    assert!(r.run.coherence && r.run.motion == "random" && r.run.movers == 20);
    let cfg = h::Config::new(
        h::thesis20(),
        W,
        H,
        4,
        true,
        h::Motion::Random {
            seed: 0,
            speed: 1.0,
            moving: 0,
        },
    );
    let hr = h::run(&cfg);
    let image = (W * H) as u64;
    for (k, f) in r.frames.iter().enumerate() {
        let traced = f.pixels_received.unwrap();
        assert_eq!(
            traced,
            hr.retraced(k) as u64,
            "frame {}: pixels re-traced",
            k + 1
        );
        assert_eq!(f.coherence, Some(1.0 - traced as f64 / image as f64));
        let per_node: u64 = f.nodes.iter().map(|n| n.pixels).sum();
        assert_eq!(
            per_node,
            traced,
            "frame {}: the workers' pixels add up",
            k + 1
        );
        let blocks: u64 = f.nodes.iter().map(|n| n.blocks).sum();
        assert_eq!(f.blocks_received, Some(blocks));
        // The PC's frame persists: blocks update it, every frame is written in full.
        assert_eq!(words(&s.frames[k].image), hr.frames[k], "frame {}", k + 1);
    }
    assert_eq!(
        r.frames[0].coherence,
        Some(0.0),
        "frame 1 is traced in full"
    );
    for f in &r.frames[1..] {
        assert!(f.coherence.unwrap() > 0.8, "{:?}", f.coherence);
        assert!(
            f.seconds < r.frames[0].seconds / 2.0,
            "a coherence frame is quicker"
        );
    }
    let json = r.to_json();
    for key in [
        "\"coherence\": 0.87",
        "\"blocks_received\"",
        "\"motion\": \"random\"",
    ] {
        assert!(json.contains(key), "JSON has {key}");
    }
}

/// A motion script: sphere 5 (on thesis-20's left) moves by 1 in x in frames 2 and 3
/// and to an absolute centre in frame 4; nothing else moves. The PC's MOTION messages
/// give the harness's frames and pixel counts, and `--check-against-full` finds the
/// frames the full re-render of the same motion gives (speed-ups above 1).
#[test]
fn a_motion_script_and_the_check_against_the_full_re_render() {
    let scene = h::thesis20();
    let c5 = scene.objects[4].shape.center();
    let script = tmp(
        "five.txt",
        &format!(
            "# sphere 5\n2 5 by 1 0 0\n3 5 by 1 0 0\n4 5 at {} {} {}\n",
            c5.x - 1.0,
            c5.y + 0.5,
            c5.z
        ),
    );
    let o = RunOptions {
        motion: Some(script.clone()),
        check_against_full: true,
        ..opts(4)
    };
    let s = ok(&o);
    let r = &s.report;
    assert!(r.run.motion.starts_with("script "), "{}", r.run.motion);
    // The harness's script: the centres as the C40 holds them.
    let f = |x: f64| h::f40(x);
    let x1 = f(f(c5.x) + 1.0);
    let x2 = f(x1 + 1.0);
    let moves = vec![
        vec![(5, [x1, f(c5.y), f(c5.z)])],
        vec![(5, [x2, f(c5.y), f(c5.z)])],
        vec![(5, [c5.x - 1.0, c5.y + 0.5, c5.z])],
    ];
    let hc = h::run(&h::Config::new(
        scene.clone(),
        W,
        H,
        4,
        true,
        h::Motion::Script(moves.clone()),
    ));
    let hf = h::run(&h::Config::new(
        scene,
        W,
        H,
        4,
        false,
        h::Motion::Script(moves),
    ));
    for (k, fr) in r.frames.iter().enumerate() {
        assert_eq!(
            fr.pixels_received,
            Some(hc.retraced(k) as u64),
            "frame {}",
            k + 1
        );
        assert_eq!(words(&s.frames[k].image), hc.frames[k], "frame {}", k + 1);
        let c = fr
            .check
            .as_ref()
            .expect("checked against the full re-render");
        assert_eq!(
            c.differing,
            h::differ(&hc.frames[k], &hf.frames[k]) as u64,
            "frame {}",
            k + 1
        );
        assert_eq!(c.psnr_db.is_none(), c.differing == 0);
        if k > 0 {
            assert!(c.speedup.unwrap() > 1.0, "frame {}: {:?}", k + 1, c.speedup);
            assert!(fr.coherence.unwrap() > 0.9, "one small sphere moves");
        }
    }
    let sum = r.check.as_ref().unwrap();
    let own: f64 = r.frames[1..].iter().map(|p| p.seconds).sum();
    assert!((sum.coherence_seconds - own).abs() < 1e-12);
    assert!(sum.speedup.unwrap() > 1.0);
    assert!(r
        .table()
        .contains("against the full re-render of the same motion"));
    let _ = std::fs::remove_file(script);
}

/// `--moving`, `--net-threshold` and `--local-first` reach the board: one sphere moving
/// re-traces fewer pixels than all twenty; the options are in the report.
#[test]
fn moving_threshold_and_local_first_reach_the_board() {
    let all = ok(&opts(2));
    let one = ok(&RunOptions {
        moving: Some(1),
        net_threshold: Some(0.5),
        local_first: true,
        ..opts(2)
    });
    let i = &one.report.run;
    assert_eq!(
        (i.moving, i.net_threshold, i.local_first),
        (Some(1), Some(0.5), true)
    );
    let px = |s: &RunSummary| s.report.frames[1].pixels_received.unwrap();
    assert!(px(&one) < px(&all) / 4, "{} vs {}", px(&one), px(&all));
    let hr = h::run(&h::Config {
        threshold: Some(0.5),
        local_first: true,
        ..h::Config::new(
            h::thesis20(),
            W,
            H,
            2,
            true,
            h::Motion::Random {
                seed: 0,
                speed: 1.0,
                moving: 1,
            },
        )
    });
    assert_eq!(px(&one), hr.retraced(1) as u64);
    assert_eq!(words(&one.frames[1].image), hr.frames[1]);
}
