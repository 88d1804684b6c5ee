//! Remote spaces that are not in memory: the search asks for them exactly when their
//! objects could matter (thesis §4.4.2, virtual memory).

mod common;

use c40::F40;
use common::*;
use ppds_raytrace::*;

/// Two spheres on the view axis: a near one (owned by a remote node) and a far one (local).
fn two_spheres() -> TScene {
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0, 0.0, 0.0], 30.0);
    ts.lights.push([0.0, 0.0, 20.0]);
    ts.surfaces.push(TSurf::diffuse([1.0, 1.0, 1.0], 0.8));
    ts.objects.push((0, TShape::Sphere([0.0, 0.0, -3.0], 1.0))); // id 1: far, local
    ts.objects.push((0, TShape::Sphere([0.0, 0.0, 3.0], 1.0))); // id 2: near, remote
    ts
}

fn setup(remote_near: bool) -> (Flat, Scene, Vec<Hierarchy>, Hierarchy) {
    let ts = two_spheres();
    let mut m = Flat::local();
    let mut top = m.arena();
    let scene = store_scene::<F40>(&mut m, &mut top, &ts, 8, 8);
    let mut local = Arena::new(top.base() + top.used(), 4096);
    let far = store_shape::<F40>(&mut m, &mut local, 1, 0, &ts.objects[0].1).unwrap();
    let h_local = build_from_slice::<F40, _>(&mut m, &mut local, &[far]).unwrap();
    let mut remote = Arena::new(local.base() + local.size(), 4096);
    let near = store_shape::<F40>(&mut m, &mut remote, 2, 0, &ts.objects[1].1).unwrap();
    let h_remote = build_from_slice::<F40, _>(&mut m, &mut remote, &[near]).unwrap();
    // The remote space's volume: around the near sphere, or (for the other case) far
    // behind everything.
    let z = if remote_near { 3.0 } else { -30.0 };
    let e = [
        [F40::from_f64(-1.5), F40::from_f64(1.5)],
        [F40::from_f64(-1.5), F40::from_f64(1.5)],
        [F40::from_f64(z - 1.5), F40::from_f64(z + 1.5)],
    ];
    let mut stubs = Arena::new(remote.base() + remote.size(), 256);
    let placeholder = store_remote::<F40, _>(&mut m, &mut stubs, 7, 2, &e).unwrap();
    (m, scene, vec![h_local, placeholder], h_remote)
}

#[test]
fn a_remote_space_in_front_of_the_local_hit_is_asked_for() {
    let (mut m, scene, spaces, loaded) = setup(true);
    let mut t = Tracer::<F40>::new(&mut m, &scene, &spaces, Options::default()).unwrap();
    let ray = t.primary_ray(4, 4);
    match t.nearest(&mut m, &ray) {
        Err(Error::NeedSpace { space: 7, owner: 2 }) => {}
        other => panic!("{other:?}"),
    }
    // With the space's memory in place of the stand-in, the near sphere is hit.
    let real = vec![spaces[0], loaded];
    let mut t = Tracer::<F40>::new(&mut m, &scene, &real, Options::default()).unwrap();
    let hit = t.nearest(&mut m, &ray).unwrap().unwrap();
    assert_eq!(hit.id, 2);
}

#[test]
fn a_remote_space_behind_the_local_hit_is_not_needed() {
    let (mut m, scene, spaces, _) = setup(false);
    let mut t = Tracer::<F40>::new(&mut m, &scene, &spaces, Options::default()).unwrap();
    let ray = t.primary_ray(4, 4);
    let hit = t.nearest(&mut m, &ray).unwrap().unwrap();
    assert_eq!(hit.id, 1);
}
