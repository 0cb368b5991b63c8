//! Render a scene file (or the default scene) to a PNG through the front door:
//! `cargo run --release -p softex --example render_scene -- [SCENE] OUT.png [WIDTH HEIGHT]`.
//! (The `softex render` command is the user-facing way; this is the library in a few lines.)

use softex::{render, write_png, PngDepth, RenderRequest, Scene, SceneSyntax};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (scene, rest) = match args.first() {
        Some(a) if !a.ends_with(".png") => {
            (Scene::parse(&std::fs::read_to_string(a)?, a, SceneSyntax::from_name(a))?, &args[1..])
        }
        _ => (Scene::default_scene(), &args[..]),
    };
    let out = rest.first().ok_or("usage: render_scene [SCENE] OUT.png [WIDTH HEIGHT]")?;
    let mut request = RenderRequest::for_scene(&scene);
    if rest.len() >= 3 {
        request = request.with_size(rest[1].parse()?, rest[2].parse()?);
    }
    let r = render(&scene, &request, &|_| {})?;
    let s = &r.stats;
    eprintln!(
        "{} triangles; mesh {:?}, raster {:?}, shade {:?}",
        s.mesh.map_or(0, |m| m.triangles),
        s.mesh_time,
        s.raster_time,
        s.shade_time
    );
    write_png(&r.image, PngDepth::Eight, false, std::fs::File::create(out)?)?;
    Ok(())
}
