//! softex core: soft objects (blobby implicit surfaces) whose solid textures follow their keys.
//!
//! A soft object is the iso-surface `F = magic` of a field summed from **keys**; every key
//! carries its own abstract texture space `<f,h,c>`, and a surface point's texture coordinate
//! is the field-weighted blend of its keys' coordinates (Wyvill, Wyvill, Pearce and
//! McPheeters, *Solid Texturing of Soft Objects*, 1987). This crate does the maths only — no
//! terminal, no files, no processes — so that the `softex` command line, the Python package
//! and the browser build are thin layers over what is re-exported here.
//!
//! # From a scene file to a mesh and an image
//!
//! ```
//! use softex::{polygonize, render, MeshFormat, PolygonizeOptions, RenderRequest, SceneSyntax};
//!
//! // Load: every error names the file, line, column and field.
//! let scene = softex::parse_scene(softex::DEFAULT_SCENE_TOML, "default.toml", SceneSyntax::Toml)?;
//!
//! // The field and its point queries.
//! let field = scene.model.field();
//! let s = field.sample(glam::DVec3::new(0.0, 0.8, 0.0));
//! assert!(s.value > scene.model.magic); // inside the upper droplet
//!
//! // Mesh: closed, oriented, vertices on the surface, with normals and <f,h,c>.
//! let (mesh, stats) = polygonize(&field, &PolygonizeOptions::DEFAULT)?;
//! assert_eq!(stats.components, 1);
//! let mut glb = Vec::new();
//! softex::write_mesh(&mesh, MeshFormat::Glb, &softex::ExportOptions::default(), &mut glb)?;
//!
//! // Render: one entry for both renderers; the request starts from the scene's [render].
//! let request = RenderRequest::for_scene(&scene).with_size(80, 60);
//! let out = render(&scene, &request, &|_stage| {})?;
//! assert_eq!((out.image.width, out.image.height), (80, 60));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Layers
//!
//! One folder or file per stage of the pipeline; each imports only from the layers below it
//! (a test, `tests/layers.rs`, fails on any upward import):
//!
//! ```text
//! L8  anim      scenes as functions of time (Animation), reading scenes (parse_scene)
//! L7  spec      the scene-file format: serde types, located errors (SceneError), schema
//! L6  render    render(): RenderRequest → raster/ (mesh, A-buffer, deferred shading) | trace/
//! L5  scene     Scene: plain data; RendererKind and the image limits, defined once
//! L4  camera · shading (surface, lights) · export (PLY, OBJ, glTF)
//! L3  mesh      the polygonizer and the Mesh it fills
//! L2  model (keys, kernels, field) · texture (nodes, library, noise, bumps)
//! L1  texspace  per-key texture space: fhc expressions, maps, modes
//! L0  math · de · par
//! ```
//!
//! ARCHITECTURE.md in the repository says where each concept lives and what to touch to add
//! a kernel, a texture node, a renderer or an output format.
#![warn(missing_docs)]

mod anim;
mod camera;
mod de;
mod export;
mod math;
mod mesh;
mod model;
mod par;
mod render;
mod scene;
mod shading;
mod spec;
mod texspace;
pub mod texture;

// Scenes: reading, time, and the data a renderer draws.
pub use anim::{
    parse_scene, Animation, Timing, DEFAULT_ANIMATION_TOML, DEFAULT_DURATION, DEFAULT_FPS, MAX_FRAMES,
};
/// The numeric-range rule (docs/limits.md): what magnitudes a scene may use.
pub use de::{MAX_MAGNITUDE, MAX_POSITION_RATIO, MIN_POSITIVE};
pub use scene::{
    image_size_ok, RenderSettings, RendererKind, Scene, TextureFilter, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE,
};
pub use spec::{
    json_schema, read_particles, ErrorSnippet, NoFiles, ParticleData, ParticleFormat, SceneError, SceneFiles,
    SceneSyntax, DEFAULT_BACKGROUND, DEFAULT_SCENE_NAME, DEFAULT_SCENE_TOML, DEFAULT_SURFACE_COLOR,
};

// The model: keys, kernels, the field and its point queries; texture space.
pub use math::text::clip as clip_text;
pub use math::Aabb;
pub use model::{
    apply_groups, degrees_from_rotation, euler_xyz_degrees, particle_rotations, rest_poses, Field, GridSpec,
    GroupConflict, Kernel, Key, KeyIndex, KeyReach, KeyShape, KeyShapeName, Model, ModelError, NonFiniteFhc,
    RestPoses, RigidGroup, Sample, SegmentField, TextureFrame, BLINN_EXPONENT, DEFAULT_MAGIC,
};
pub use texspace::{Affine, Expr, ExprError, FhcMap, TextureSpaceMode, MAX_EXPR_CHARS, MAX_EXPR_DEPTH};
pub use texture::{Color, TextureDef, TextureError, TextureId, TextureLibrary, TextureRef};

// Meshes and their files.
pub use export::{write_mesh, ExportError, ExportOptions, MeshFormat, PlyEncoding, UnknownFormat};
pub use mesh::{
    polygonize, polygonize_into, ColorFn, Mesh, MeshTopology, PolygonizeError, PolygonizeOptions,
    PolygonizeStats, VisibleFn,
};

// Cameras, shading and rendering.
pub use camera::{Camera, Projection, View, DEFAULT_FOV_Y, DEFAULT_VIEW_FROM};
pub use render::{
    linear_to_srgb, linear_to_srgb8, render, render_cancellable, srgb_to_linear, write_exr, write_png,
    AovPlanes, Image, PngDepth, RenderError, RenderOverrides, RenderRequest, RenderSetting, RenderStats,
    Rendered, Stage, DEFAULT_AA_THRESHOLD, EXR_BACKGROUND_DEPTH,
};
pub use shading::{
    blinn_phong, per_key_fhc, BlendMode, Bump, Finish, Light, Lighting, Surface, SurfacePoint, TextureAt,
};

// Lower-level building blocks: each renderer on its own, the rasterizer on any mesh, and the
// ray tracer's intersection queries.
pub use render::{
    auto_cell, jitter, rasterize, render_raster, render_trace, shade_gbuffer, triangle_jacobian, Fragment,
    GBuffer, RasterOptions, RasterOutput, RayHit, RayQuery, RayScratch, ShadePoint, Shader, TraceOutput,
    TraceStats, Tracer, Walk,
};
