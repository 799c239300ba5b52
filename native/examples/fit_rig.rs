//! Fits a rig within a bone budget to a model's shipped cage poses and prints the fit's figures: the quick
//! loop for tuning `skinning::rigid_bones` (scripts/bench_skinning.py is the benchmark of record).
//! `cargo run --release --example fit_rig -- ../shared/data/armadillo 32 4`   (folder, bones, influences)
use stokes_cage::Progress;
use stokes_cage::{fit_skinning, SkinningInput, SkinningOptions};
use stokes_cage::{bind, read_obj, Options};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(&args[1]);
    let bones: usize = args.get(2).map_or(32, |b| b.parse().unwrap());
    let k: usize = args.get(3).map_or(4, |b| b.parse().unwrap());
    let mesh = read_obj(&dir.join("mesh.obj")).unwrap();
    let cage = read_obj(&dir.join("cage.obj")).unwrap();
    let faces: Vec<Vec<i64>> = cage.faces.iter().map(|f| f.iter().map(|&i| i as i64).collect()).collect();
    let b = bind(&cage.vertices, &faces, &mesh.vertices, &Options::default(), &Progress::none()).unwrap();
    let mut poses: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("cage_deformed_")).collect();
    poses.sort();
    let mut frames: Vec<f64> = cage.vertices.iter().flatten().copied().collect();
    for p in &poses {
        frames.extend(read_obj(p).unwrap().vertices.iter().flatten());
    }
    let rest: Vec<f64> = cage.vertices.iter().flatten().copied().collect();
    let points: Vec<f64> = mesh.vertices.iter().flatten().copied().collect();
    let weights: Vec<f64> = b.weights.iter().copied().collect();
    let input = SkinningInput { weights: &weights, vertices: mesh.vertices.len(), cage_vertices: cage.vertices.len(),
                                cage_frames: &frames, rest_cage: &rest, rest_points: Some(&points), targets: None };
    let opts = SkinningOptions { max_influences: k, static_bone: true, max_bones: (bones > 0).then_some(bones), ..Default::default() };
    let fit = fit_skinning(&input, &opts, &Progress::none()).unwrap();
    let r = &fit.report;
    println!("{} frames, {} bones, {k} influences: RMS {:.3e}, max {:.3e} of the diagonal, {:.1} s",
             r.frames, r.bones, r.rms_all, r.max_all, r.seconds);
}
