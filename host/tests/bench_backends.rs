//! `ppds run --backend functional`: the same firmware, the same frames, no time.

use ppds_host::run::{self, Backend, RunError, RunOptions, ScalarKind};

fn opts(backend: Backend, scalar: ScalarKind) -> RunOptions {
    RunOptions {
        size: Some((64, 48)),
        frames: Some(1),
        keep_frames: true,
        backend,
        scalar,
        ..RunOptions::default()
    }
}

#[test]
fn the_functional_backend_gives_the_timed_frames_and_says_it_is_untimed() {
    let timed = run::run(&opts(Backend::Timed, ScalarKind::C40)).unwrap();
    let untimed = run::run(&opts(Backend::Functional, ScalarKind::C40)).unwrap();
    assert_eq!(untimed.frames.len(), 1);
    for (a, b) in timed.frames.iter().zip(&untimed.frames) {
        assert_eq!(a.image, b.image, "frame {}", a.index);
    }
    let r = &untimed.report;
    assert_eq!(r.run.backend, "functional");
    assert_eq!(timed.report.run.backend, "timed");
    assert_eq!(r.outcome.frames_completed, 1);
    assert!(r.outcome.ok);
    assert_eq!(
        (r.host.emulated_seconds, r.host.real_time_factor),
        (0.0, 0.0)
    );
    assert_eq!(r.totals.cycles, 0);
    assert!(r.frames.is_empty(), "no emulated frame times");
    assert_eq!(r.card.bytes_to_pc, timed.report.card.bytes_to_pc);
    assert!(untimed.table().contains("untimed"));
    assert!(r.to_json().contains("\"backend\": \"functional\""));
}

#[test]
fn f64_on_the_functional_backend_renders_close_to_the_c40() {
    let c40 = run::run(&opts(Backend::Timed, ScalarKind::C40)).unwrap();
    let f64 = run::run(&opts(Backend::Functional, ScalarKind::F64)).unwrap();
    let c = c40.frames[0].image.compare(&f64.frames[0].image).unwrap();
    assert!(c.psnr >= 40.0, "{c:?}");
}

#[test]
fn settings_without_meaning_untimed_are_refused() {
    let e = |o: RunOptions| match run::run(&o) {
        Err(RunError::Options(m)) => m,
        other => panic!("{other:?}"),
    };
    let mut o = opts(Backend::Functional, ScalarKind::F64);
    o.trace = Some(std::env::temp_dir().join("never-written.ppdstrace"));
    assert!(e(o).contains("--trace needs the timed backend"));
    let mut o = opts(Backend::Functional, ScalarKind::F64);
    o.quantum = Some(100);
    assert!(e(o).contains("--quantum"));
    let mut o = opts(Backend::Timed, ScalarKind::C40);
    o.epsilon = f64::NAN;
    assert!(e(o).contains("epsilon"));
}

#[test]
fn epsilon_reaches_the_firmware() {
    // An epsilon longer than the gaps between the spheres loses their shadows and
    // reflections: a different frame.
    let a = run::run(&opts(Backend::Functional, ScalarKind::C40)).unwrap();
    let mut o = opts(Backend::Functional, ScalarKind::C40);
    o.epsilon = 20.0;
    let b = run::run(&o).unwrap();
    assert_eq!(b.report.run.epsilon, 20.0);
    assert_ne!(a.frames[0].image, b.frames[0].image);
}
