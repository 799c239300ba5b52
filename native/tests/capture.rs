//! Cage generation on every shipped model and on generated shapes: each cage must be closed, 2-manifold,
//! outward, free of self-intersections, around every mesh vertex, of the expected genus, and bindable.
mod common;

use glam::DVec3;
use stokes_cage::{clearance, generate_cage, topology, triangles_intersect, CageOptions};
use stokes_cage::validate_cage;
use stokes_cage::Progress;
use stokes_cage::winding_number;

/// Checks every promised property; returns (pieces, genus).
fn check(name: &str, points: &[[f64; 3]], faces: &[Vec<u32>], target: usize) -> (usize, i64) {
    let g = generate_cage(points, faces, &CageOptions { target_vertices: target, ..Default::default() }, &Progress::none())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let r = &g.report;
    println!(
        "{name}: {} points -> cage {} v / {} f, genus {}, {} piece(s), clearance {:.2e} diag, {:.2} s {:.2?} ({} level-set vertices)",
        points.len(), r.vertices, r.faces, r.genus, r.components, r.clearance_over_diagonal, r.seconds, r.stage_seconds, r.level_set_vertices
    );
    assert!(r.vertices <= target, "{name}: {} vertices for target {target}: {:?}", r.vertices, r.warnings);
    // Closed, 2-manifold, consistently oriented: our own cage validation accepts it with nothing to repair
    // and without flipping it (outward already).
    let faces: Vec<Vec<i64>> = g.faces.iter().map(|f| f.iter().map(|&i| i as i64).collect()).collect();
    let cage = validate_cage(&g.vertices, &faces).unwrap_or_else(|e| panic!("{name}: generated cage invalid: {e}"));
    assert!(cage.warnings.is_empty(), "{name}: {:?}", cage.warnings);
    assert_eq!(cage.triangles.iter().map(|t| t.map(|i| i as u32)).collect::<Vec<_>>(), g.faces, "{name}: not outward");
    assert!(cage.signed_volume() > 0.0);
    let (components, euler) = topology(g.vertices.len(), &g.faces);
    assert_eq!((components, (2 * components as i64 - euler) / 2), (r.components, r.genus));
    // No two faces that share no vertex intersect (brute force over all pairs).
    let v: Vec<DVec3> = g.vertices.iter().map(|p| DVec3::from_array(*p)).collect();
    for (i, a) in g.faces.iter().enumerate() {
        for b in &g.faces[i + 1..] {
            if a.iter().any(|x| b.contains(x)) {
                continue;
            }
            let (ta, tb) = (a.map(|k| v[k as usize]), b.map(|k| v[k as usize]));
            assert!(!triangles_intersect(&ta, &tb), "{name}: faces {a:?} and {b:?} intersect");
        }
    }
    // Every mesh vertex inside (winding number 1), with clearance.
    let pts: Vec<DVec3> = points.iter().map(|p| DVec3::from_array(*p)).collect();
    let outside = pts.iter().filter(|p| (winding_number(&cage, **p) - 1.0).abs() > 1e-6).count();
    assert_eq!(outside, 0, "{name}: {outside} mesh vertices are not inside the cage");
    let c = clearance(&v, &g.faces, &pts);
    assert!(c > 0.0 && (c - r.clearance).abs() < 1e-12 && c >= 0.49 * r.offset, "{name}: clearance {c} offset {}", r.offset);
    (r.components, r.genus)
}

fn torus(rr: f64, r: f64, n: usize, m: usize) -> Vec<[f64; 3]> {
    let mut p = Vec::new();
    for i in 0..n {
        for j in 0..m {
            let (u, v) = (i as f64 / n as f64 * std::f64::consts::TAU, j as f64 / m as f64 * std::f64::consts::TAU);
            p.push([(rr + r * v.cos()) * u.cos(), (rr + r * v.cos()) * u.sin(), r * v.sin()]);
        }
    }
    p
}

fn sphere(c: [f64; 3], r: f64, n: usize) -> Vec<[f64; 3]> {
    // Fibonacci sphere.
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let phi = i as f64 * 2.399963229728653;
            let s = (1.0 - z * z).sqrt();
            [c[0] + r * s * phi.cos(), c[1] + r * s * phi.sin(), c[2] + r * z]
        })
        .collect()
}

#[test]
fn generated_cages_on_generated_shapes() {
    assert_eq!(check("torus", &torus(1.0, 0.3, 80, 30), &[], 100), (1, 1));
    // Two spheres joined by a thin neck: one piece of genus 0.
    let mut neck = sphere([-1.2, 0.0, 0.0], 1.0, 3000);
    neck.extend(sphere([1.2, 0.0, 0.0], 1.0, 3000));
    for i in 0..200 {
        let x = -0.4 + 0.8 * i as f64 / 199.0;
        for k in 0..12 {
            let a = k as f64 / 12.0 * std::f64::consts::TAU;
            neck.push([x, 0.12 * a.cos(), 0.12 * a.sin()]);
        }
    }
    assert_eq!(check("two spheres and a neck", &neck, &[], 100), (1, 0));
    // A flat plate (an open sheet, one vertex thick).
    let plate: Vec<[f64; 3]> = (0..60).flat_map(|i| (0..40).map(move |j| [i as f64 / 59.0 * 3.0, j as f64 / 39.0 * 2.0, 0.0])).collect();
    assert_eq!(check("flat plate", &plate, &[], 60), (1, 0));
    // Two far-apart pieces: two cages of genus 0.
    let mut two = sphere([0.0; 3], 1.0, 500);
    two.extend(sphere([5.0, 0.0, 0.0], 1.0, 500));
    assert_eq!(check("two spheres apart", &two, &[], 50), (2, 0));
}

#[test]
#[ignore = "needs ../shared/data"]
fn generated_cages_on_every_shipped_model() {
    let dir = common::data_dir();
    for model in ["armadillo", "arm", "botijo", "cactus", "sphere"] {
        let (mv, mf) = common::load(&dir.join(model), "mesh.obj");
        let mf: Vec<Vec<u32>> = mf.iter().map(|f| f.iter().map(|&i| i as u32).collect()).collect();
        check(model, &mv, &mf, 100);
    }
}

/// A generated cage around a mesh, bound with `outside = refuse`: every vertex inside, weights exact.
fn bind_in_generated_cage(name: &str, mv: &[[f64; 3]], mf: &[Vec<u32>]) {
    let g = generate_cage(mv, mf, &CageOptions::default(), &Progress::none()).unwrap();
    let faces: Vec<Vec<i64>> = g.faces.iter().map(|f| f.iter().map(|&i| i as i64).collect()).collect();
    let opts = stokes_cage::Options { resolution: 32, outside: stokes_cage::Outside::Refuse, ..Default::default() };
    let b = stokes_cage::bind(&g.vertices, &faces, mv, &opts, &Progress::none()).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(b.report.points_outside_cage, 0, "{name}");
    let lp = common::linear_precision_error(&b.weights, &g.vertices, mv);
    assert!(lp < 1e-8, "{name}: linear precision {lp:.3e}");
}

#[test]
fn a_generated_cage_binds_with_every_vertex_inside() {
    // The generated blob's own triangles (an icosphere of 2,562 vertices, bumped), as a mesh with faces.
    let (_, _, mv) = common::blob_in_cage(4);
    let (_, faces) = common::icosphere(4, 1.0, [0.0; 3]);
    let mf: Vec<Vec<u32>> = faces.iter().map(|f| f.iter().map(|&i| i as u32).collect()).collect();
    bind_in_generated_cage("blob", &mv, &mf);
    bind_in_generated_cage("torus points", &torus(1.0, 0.3, 60, 24), &[]);
}

#[test]
#[ignore = "needs ../shared/data"]
fn a_generated_cage_binds_the_cactus_with_every_vertex_inside() {
    let (mv, mf) = common::load(&common::data_dir().join("cactus"), "mesh.obj");
    let mf: Vec<Vec<u32>> = mf.iter().map(|f| f.iter().map(|&i| i as u32).collect()).collect();
    bind_in_generated_cage("cactus", &mv, &mf);
}

#[test]
fn bad_requests_get_clear_errors() {
    let p = sphere([0.0; 3], 1.0, 100);
    let e = generate_cage(&p, &[], &CageOptions { target_vertices: 4, ..Default::default() }, &Progress::none()).unwrap_err();
    assert!(e.to_string().contains("8 to 1,000"), "{e}");
    let e = generate_cage(&[], &[], &CageOptions::default(), &Progress::none()).unwrap_err();
    assert!(e.to_string().contains("no vertices"), "{e}");
    let e = generate_cage(&p, &[], &CageOptions { offset: Some(-1.0), ..Default::default() }, &Progress::none()).unwrap_err();
    assert!(e.to_string().contains("positive"), "{e}");
}
