//! What the page draws besides the mesh, as JSON: the camera, the lights and finish (so the
//! live view is lit as the scene is), the keys' handles, and the animation's timing.

use serde_json::{json, Value};
use softex::{linear_to_srgb8, Animation, Light, Projection, Scene};

use crate::source::KeySource;

/// The scene at `time` for the page, the default camera framing an image of `width × height`:
///
/// ```text
/// { time, animated, duration, fps,
///   camera: { position, look_at, up, fov | height },
///   background: [r, g, b] (sRGB bytes), ambient: [r, g, b] (linear),
///   lights: [{ type: "directional", direction | type: "point", position, radiance }],
///   finish: { diffuse, specular, shininess },
///   render: { width, height, samples, renderer },
///   keys: [{ index, name, position, radius, draggable, start, end }] }
/// ```
///
/// A key is `draggable` when the file's `[[key]]` of the same index writes its position
/// exactly (no track, group or morph moves it at this time); `start`/`end` are where that
/// value is written (UTF-16 offsets), for the page to rewrite.
#[must_use]
pub fn scene_json(
    scene: &Scene,
    anim: &Animation,
    sources: &[KeySource],
    time: f64,
    width: u32,
    height: u32,
) -> Value {
    let timing = anim.timing();
    let camera = scene.camera_for(width.max(1), height.max(1));
    let mut cam = json!({
        "position": camera.position.to_array(),
        "look_at": camera.look_at.to_array(),
        "up": camera.up.to_array(),
    });
    match camera.projection {
        Projection::Perspective { fov_y } => cam["fov"] = json!(fov_y),
        Projection::Orthographic { height } => cam["height"] = json!(height),
    }
    let lights: Vec<Value> = scene
        .lighting
        .lights
        .iter()
        .map(|l| match *l {
            Light::Directional { direction, .. } => json!({
                "type": "directional",
                "direction": direction.to_array(),
                "radiance": l.radiance().to_array(),
            }),
            Light::Point { position, .. } => json!({
                "type": "point",
                "position": position.to_array(),
                "radiance": l.radiance().to_array(),
            }),
        })
        .collect();
    let same_keys = sources.len() == scene.model.keys.len();
    let keys: Vec<Value> = scene
        .model
        .keys
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let src = sources.get(i).filter(|_| same_keys);
            let draggable = src.is_some_and(|s| s.position == k.position.to_array());
            json!({
                "index": i,
                "name": k.name,
                "position": k.position.to_array(),
                "radius": k.radius,
                "draggable": draggable,
                "start": src.map(|s| s.start),
                "end": src.map(|s| s.end),
            })
        })
        .collect();
    let f = &scene.surface.finish;
    let r = &scene.render;
    json!({
        "time": time,
        "animated": anim.is_animated(),
        "duration": timing.duration,
        "fps": timing.fps,
        "camera": cam,
        "background": scene.background.to_array().map(linear_to_srgb8),
        "ambient": scene.lighting.ambient.to_array(),
        "lights": lights,
        "finish": { "diffuse": f.diffuse, "specular": f.specular, "shininess": f.shininess },
        "render": {
            "width": r.width,
            "height": r.height,
            "samples": r.samples,
            "renderer": r.renderer.name(),
        },
        "keys": keys,
    })
}
