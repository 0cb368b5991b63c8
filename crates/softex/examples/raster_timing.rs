//! Time the rasterizer alone on the default scene's mesh:
//! `cargo run --release -p softex --example raster_timing -- [WIDTH HEIGHT SAMPLES]`.

use std::time::Instant;

use softex::{auto_cell, polygonize, rasterize, PolygonizeOptions, RasterOptions, Scene};

fn main() {
    let a: Vec<u32> = std::env::args().skip(1).filter_map(|s| s.parse().ok()).collect();
    let (w, h, s) = if a.len() == 3 { (a[0], a[1], a[2]) } else { (640, 480, 16) };
    let scene = Scene::default_scene();
    let field = scene.model.field();
    let view = scene.camera_for(w, h).view(w, h);
    let cell = auto_cell(&scene, &field, &view);
    let opts = cell.map_or(PolygonizeOptions::DEFAULT, |c| PolygonizeOptions::DEFAULT.with_cell(c));
    let (mesh, stats) = polygonize(&field, &opts).unwrap();
    let opts = RasterOptions { width: w, height: h, samples: s };
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let g = rasterize(&mesh, &view, &opts);
        best = best.min(t.elapsed().as_secs_f64());
        std::hint::black_box(g);
    }
    println!("{} triangles, {w}x{h}x{s}: best {:.1} ms", stats.triangles, best * 1e3);
}
