//! Render a scene file (or the default scene) to a PNG with the rasterizer:
//! `cargo run --release -p softex --example render_scene -- [SCENE] OUT.png [WIDTH HEIGHT]`.
//! (The `softex render` command is the user-facing way; this is the library in a few lines.)

use softex::render::image::{write_png, PngDepth};
use softex::render::pipeline::{render_raster, RenderOptions};
use softex::scene::{Format, Scene};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (scene, rest) = match args.first() {
        Some(a) if !a.ends_with(".png") => {
            (Scene::parse(&std::fs::read_to_string(a)?, a, Format::from_name(a))?, &args[1..])
        }
        _ => (Scene::default_scene(), &args[..]),
    };
    let out = rest.first().ok_or("usage: render_scene [SCENE] OUT.png [WIDTH HEIGHT]")?;
    let mut opts = RenderOptions::from_scene(&scene);
    if rest.len() >= 3 {
        opts.width = rest[1].parse()?;
        opts.height = rest[2].parse()?;
    }
    let field = scene.model.try_field()?;
    let r = render_raster(&scene, &field, &opts, &|_| {})?;
    eprintln!(
        "{} triangles; mesh {:?}, raster {:?}, shade {:?}",
        r.mesh_stats.triangles, r.mesh_time, r.raster_time, r.shade_time
    );
    write_png(&r.image, PngDepth::Eight, false, std::fs::File::create(out)?)?;
    Ok(())
}
