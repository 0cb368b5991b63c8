//! The rasterizer on meshes with known answers.

use glam::{DVec3, Vec3};
use softex::{rasterize, shade_gbuffer, Camera, Mesh, Projection, RasterOptions, ShadePoint};

/// A sphere: an octahedron subdivided `level` times, projected to radius `r`; outward CCW.
/// `fhc` is the position.
fn icosphere(center: DVec3, r: f64, level: u32) -> Mesh {
    let mut pos: Vec<DVec3> = vec![DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z];
    let mut tris: Vec<[u32; 3]> =
        vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::new();
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<DVec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push((pos[a as usize] + pos[b as usize]).normalize());
                pos.len() as u32 - 1
            })
        };
        for [a, b, c] in tris {
            let ab = midpoint(a, b, &mut pos);
            let bc = midpoint(b, c, &mut pos);
            let ca = midpoint(c, a, &mut pos);
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = next;
    }
    let f = |v: DVec3| v.as_vec3().to_array();
    Mesh {
        positions: pos.iter().map(|&p| f(center + p * r)).collect(),
        normals: pos.iter().map(|&p| f(p)).collect(),
        fhc: pos.iter().map(|&p| f(center + p * r)).collect(),
        colors: None,
        origin: [0.0; 3],
        triangles: tris,
    }
}

/// A flat grid of `n × n` quads (two triangles each) in the plane z = 0 over [-1, 1]², facing +z.
fn grid(n: u32) -> Mesh {
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let p = [2.0 * i as f32 / n as f32 - 1.0, 2.0 * j as f32 / n as f32 - 1.0, 0.0];
            m.positions.push(p);
            m.normals.push([0.0, 0.0, 1.0]);
            m.fhc.push(p);
        }
    }
    for j in 0..n {
        for i in 0..n {
            let v = |a: u32, b: u32| a + (n + 1) * b;
            m.triangles.push([v(i, j), v(i + 1, j), v(i + 1, j + 1)]);
            m.triangles.push([v(i, j), v(i + 1, j + 1), v(i, j + 1)]);
        }
    }
    m
}

fn ortho_camera(height: f64) -> Camera {
    Camera {
        position: DVec3::new(0.0, 0.0, 5.0),
        look_at: DVec3::ZERO,
        up: DVec3::Y,
        projection: Projection::Orthographic { height },
    }
}

#[test]
fn a_sphere_covers_a_disc_of_the_known_area() {
    let r = 0.8;
    let mesh = icosphere(DVec3::ZERO, r, 6);
    let opts = RasterOptions { width: 200, height: 200, samples: 16 };
    let view = ortho_camera(2.0).view(200, 200);
    let g = rasterize(&mesh, &view, &opts);
    let mut area = 0.0f64;
    for y in 0..200 {
        for x in 0..200 {
            area += f64::from(g.coverage(x, y));
        }
    }
    let px = 100.0; // pixels per world unit
    let want = std::f64::consts::PI * (r * px) * (r * px);
    assert!((area - want).abs() / want < 0.003, "area {area} vs {want}");
    // Centre and corners.
    assert_eq!(g.coverage(100, 100), 1.0);
    assert_eq!(g.coverage(2, 2), 0.0);
    // Every visible fragment's normal faces the camera (back faces are culled).
    assert!(g.fragments().all(|f| f.normal.z > -1e-3));
}

#[test]
fn shared_edges_leave_no_cracks_and_no_double_coverage() {
    // A grid filling the whole view: every sub-sample must be owned exactly once.
    for samples in [1, 4, 16, 64] {
        let mesh = grid(37);
        let opts = RasterOptions { width: 97, height: 61, samples };
        let view = Camera {
            position: DVec3::new(0.1, 0.05, 3.0),
            look_at: DVec3::ZERO,
            up: DVec3::Y,
            projection: Projection::Perspective { fov_y: 20.0 },
        }
        .view(97, 61);
        let g = rasterize(&mesh, &view, &opts);
        for y in 0..61 {
            for x in 0..97 {
                let covered: f32 = g.pixel(x, y).iter().map(|f| f.coverage).sum();
                assert!((covered - 1.0).abs() < 1e-6, "samples {samples}: pixel ({x},{y}) covered {covered}");
                // The coverage masks: disjoint, each as large as its fraction, together every sample.
                let mut union = 0u64;
                for f in g.pixel(x, y) {
                    assert_eq!(union & f.mask, 0, "samples {samples}: pixel ({x},{y}) masks overlap");
                    assert_eq!(f.mask.count_ones() as f32 / samples as f32, f.coverage);
                    union |= f.mask;
                }
                let all = if samples == 64 { u64::MAX } else { (1u64 << samples) - 1 };
                assert_eq!(union, all, "samples {samples}: pixel ({x},{y})");
            }
        }
    }
}

#[test]
fn coverage_masks_name_the_covered_sub_samples() {
    // Orthographic, one world unit a pixel: pixel (0, 24) spans x from -24 to -23 and y from 0
    // down to -1. Its 4×4 samples sit at 1/8, 3/8, 5/8, 7/8 of the pixel; bit `i + 4·j` is
    // column `i`, row `j` (down).
    let view = ortho_camera(48.0).view(48, 48);
    let half_plane = |a: [f32; 2], b: [f32; 2], c: [f32; 2]| Mesh {
        positions: vec![[a[0], a[1], 0.0], [b[0], b[1], 0.0], [c[0], c[1], 0.0]],
        normals: vec![[0.0, 0.0, 1.0]; 3],
        fhc: vec![[0.0; 3]; 3],
        colors: None,
        origin: [0.0; 3],
        triangles: vec![[0, 1, 2]],
    };
    let mask = |mesh: &Mesh| {
        let g = rasterize(mesh, &view, &RasterOptions { width: 48, height: 48, samples: 16 });
        let f = g.pixel(0, 24);
        assert_eq!(f.len(), 1, "{f:?}");
        assert_eq!(f[0].coverage, f[0].mask.count_ones() as f32 / 16.0);
        f[0].mask
    };
    // x < 0.45 px into the pixel: columns 0 and 1.
    let left = half_plane([-50.0, -50.0], [-23.55, -50.0], [-23.55, 50.0]);
    assert_eq!(mask(&left), 0b0011_0011_0011_0011, "{:#b}", mask(&left));
    // World y > -0.3, the top 0.3 px of the pixel: row 0 only (its samples at y = -1/8).
    let top = half_plane([-50.0, -0.3], [50.0, -0.3], [50.0, 50.0]);
    assert_eq!(mask(&top), 0b0000_0000_0000_1111, "{:#b}", mask(&top));
}

#[test]
fn edge_antialiasing_follows_the_true_area() {
    // A half-plane edge at a slant: each pixel's coverage is within one sub-sample (plus the
    // grid's discretisation) of the exact area to the left of the line.
    let mut m = Mesh::default();
    // A big triangle whose right edge runs from (0.1, -1) to (0.35, 1): slope 0.125 across.
    for p in [[-3.0f32, -1.0, 0.0], [0.1, -1.0, 0.0], [0.35, 1.0, 0.0], [-3.0, 1.0, 0.0]] {
        m.positions.push(p);
        m.normals.push([0.0, 0.0, 1.0]);
        m.fhc.push(p);
    }
    m.triangles = vec![[0, 1, 2], [0, 2, 3]];
    let (w, h) = (64u32, 64u32);
    let view = ortho_camera(2.0).view(w, h);
    let g = rasterize(&m, &view, &RasterOptions { width: w, height: h, samples: 16 });
    let mut worst = 0.0f64;
    for y in 0..h {
        for x in 0..w {
            // Exact area of the pixel left of the line x_world = 0.1 + 0.125 (y_world + 1).
            let mut exact = 0.0;
            let steps = 64;
            for k in 0..steps {
                let sy = y as f64 + (k as f64 + 0.5) / steps as f64;
                let yw = 1.0 - 2.0 * sy / h as f64;
                let xw = 0.1 + 0.125 * (yw + 1.0);
                let sx_edge = (xw + 1.0) * 0.5 * w as f64;
                exact += (sx_edge - x as f64).clamp(0.0, 1.0) / steps as f64;
            }
            worst = worst.max((f64::from(g.coverage(x, y)) - exact).abs());
        }
    }
    assert!(worst <= 1.0 / 16.0 + 0.07, "worst coverage error {worst}");
}

#[test]
fn attributes_are_interpolated_perspective_correctly() {
    // A plane seen at a grazing angle: <f,h,c> = position must match the ray–plane hit.
    let mesh = grid(4);
    let cam = Camera {
        position: DVec3::new(0.0, -2.5, 1.0),
        look_at: DVec3::new(0.0, 0.0, 0.0),
        up: DVec3::Z,
        projection: Projection::Perspective { fov_y: 50.0 },
    };
    let (w, h) = (80u32, 60u32);
    let view = cam.view(w, h);
    let g = rasterize(&mesh, &view, &RasterOptions { width: w, height: h, samples: 1 });
    let mut checked = 0;
    for y in 0..h {
        for x in 0..w {
            for f in g.pixel(x, y) {
                let (o, d) = view.ray(x as f64 + 0.5, y as f64 + 0.5);
                let t = -o.z / d.z;
                let hit = o + d * t;
                assert!((f.fhc.as_dvec3() - hit).length() < 1e-4, "({x},{y}): {} vs {hit}", f.fhc);
                assert!((f.depth as f64 - (hit - o).dot(view.forward)).abs() < 1e-4);
                checked += 1;
            }
        }
    }
    assert!(checked > 1000);
}

#[test]
fn depth_is_resolved_per_sample() {
    // Two spheres, the nearer one partly in front of the other.
    let mut a = icosphere(DVec3::new(-0.2, 0.0, 0.0), 0.5, 4);
    let b = icosphere(DVec3::new(0.3, 0.0, 1.0), 0.5, 4);
    let base = a.positions.len() as u32;
    a.positions.extend(&b.positions);
    a.normals.extend(&b.normals);
    a.fhc.extend(&b.fhc);
    a.triangles.extend(b.triangles.iter().map(|t| t.map(|i| i + base)));
    let view = ortho_camera(2.0).view(100, 100);
    let g = rasterize(&a, &view, &RasterOptions { width: 100, height: 100, samples: 16 });
    // At the centre of the nearer sphere (x = 0.3), its surface (z = 1.5) is what we see.
    let f = g.pixel(65, 50);
    assert!((f[0].position.z - 1.5).abs() < 0.01, "{:?}", f[0].position);
}

#[test]
fn rendering_is_the_same_on_one_and_two_threads() {
    let mesh = icosphere(DVec3::new(0.1, 0.0, 0.0), 0.7, 5);
    let cam = Camera::framing(&softex::Aabb::new(DVec3::splat(-0.7), DVec3::splat(0.7)), 1.5);
    let view = cam.view(150, 100);
    let opts = RasterOptions { width: 150, height: 100, samples: 16 };
    let shade =
        |p: &ShadePoint<'_>| Vec3::splat(p.fragment.normal.dot(Vec3::Z).max(0.0)) + p.fragment.fhc * 0.1;
    let render = |threads| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let g = rasterize(&mesh, &view, &opts);
            shade_gbuffer(&g, &mesh, &view, Vec3::new(0.1, 0.2, 0.3), &shade)
        })
    };
    let (a, b) = (render(1), render(2));
    assert!(a
        .pixels
        .iter()
        .zip(&b.pixels)
        .all(|(x, y)| x.to_array().map(f32::to_bits) == y.to_array().map(f32::to_bits)));
}

#[test]
fn near_plane_clipping_keeps_what_is_in_front() {
    // The eye inside a big sphere: every pixel sees the inside? No — back faces are culled, so a
    // camera inside a closed mesh sees nothing; a plane crossing the eye's plane is clipped.
    let mesh = grid(8);
    let cam = Camera {
        position: DVec3::new(0.0, -0.5, 0.3),
        look_at: DVec3::new(0.0, 1.0, 0.0),
        up: DVec3::Z,
        projection: Projection::Perspective { fov_y: 90.0 },
    };
    let view = cam.view(64, 64);
    let g = rasterize(&mesh, &view, &RasterOptions { width: 64, height: 64, samples: 4 });
    // The lower half of the image looks down at the plane (part of it behind the eye).
    assert_eq!(g.coverage(32, 63), 1.0);
    assert_eq!(g.coverage(32, 2), 0.0);
    assert!(g.fragments().all(|f| f.depth > 0.0));
}

#[test]
fn hidden_layers_stay_hidden_whatever_the_triangle_order() {
    // Four grids seen from +z, each a height field z(x, y): a flat one far behind (z = −0.8,
    // listed first), two tilted ones crossing along x = 0.1 (z = 0.3x and z = 0.06 − 0.3x),
    // both overfilling the view, and a small flat one in front (z = 0.5 over [−0.3, 0.3]²).
    // Every tile is soon covered, and tiles skip the triangles behind their farthest covered
    // depth: each fragment must still be of the highest layer where it lies, and reversing the
    // triangle list (indices mapped) must change no fragment.
    type Height = fn(f32, f32) -> f32;
    let layers: [(f32, u32, Height); 4] = [
        (1.1, 24, |_, _| -0.8),
        (1.1, 17, |x, _| 0.3 * x),
        (1.1, 19, |x, _| 0.06 - 0.3 * x),
        (0.3, 9, |_, _| 0.5),
    ];
    let top = |x: f32, y: f32| {
        layers
            .iter()
            .filter(|l| x.abs() <= l.0 && y.abs() <= l.0)
            .map(|l| (l.2)(x, y))
            .fold(f32::MIN, f32::max)
    };
    let mut mesh = Mesh::default();
    for &(scale, n, z) in &layers {
        let g = grid(n);
        let base = mesh.positions.len() as u32;
        for p in &g.positions {
            let (x, y) = (p[0] * scale, p[1] * scale);
            let q = [x, y, z(x, y)];
            mesh.positions.push(q);
            mesh.normals.push([0.0, 0.0, 1.0]);
            mesh.fhc.push(q);
        }
        mesh.triangles.extend(g.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    let (w, h) = (80u32, 80u32);
    let view = ortho_camera(2.0).view(w, h);
    let opts = RasterOptions { width: w, height: h, samples: 16 };
    let g = rasterize(&mesh, &view, &opts);
    let mut reversed = mesh.clone();
    reversed.triangles.reverse();
    let nt = mesh.triangles.len() as u32;
    let r = rasterize(&reversed, &view, &opts);
    let mut near = 0;
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (g.pixel(x, y), r.pixel(x, y));
            // The same fragments; those at equal depth are listed by triangle index.
            let key =
                |f: &softex::Fragment, t: u32| (t, f.coverage.to_bits(), f.depth.to_bits(), f.fhc.to_array());
            let mut fa: Vec<_> = a.iter().map(|f| key(f, f.triangle)).collect();
            let mut fb: Vec<_> = b.iter().map(|f| key(f, nt - 1 - f.triangle)).collect();
            fa.sort_by(|p, q| p.partial_cmp(q).unwrap());
            fb.sort_by(|p, q| p.partial_cmp(q).unwrap());
            assert_eq!(fa, fb, "pixel ({x}, {y})");
            let covered: f32 = a.iter().map(|f| f.coverage).sum();
            assert!((covered - 1.0).abs() < 1e-6, "pixel ({x}, {y}) covered {covered}");
            for f in a {
                // A fragment is the mean of its samples: where the top layer changes inside
                // the pixel, it may lie up to a slope difference times a pixel below the top.
                let want = top(f.fhc.x, f.fhc.y);
                assert!(
                    f.fhc.z > want - 0.02,
                    "pixel ({x}, {y}): a hidden layer shows ({} < {want})",
                    f.fhc.z
                );
            }
            near += usize::from(a.iter().all(|f| f.fhc.z == 0.5));
        }
    }
    assert!(near > 300, "{near} pixels of the near layer: a poor test");
}
