//! softex core: soft objects (blobby implicit surfaces) whose solid textures follow their keys.
//!
//! Pipeline, one module per stage: [`model`] (keys, kernels, the field) → [`texspace`]
//! (per-key abstract texture space `<f,h,c>`) → [`mesh`] (the polygonizer) → [`export`]
//! (PLY, OBJ, glTF), [`render`] (rasterizer, ray tracer, deferred shading); [`anim`] makes
//! scenes functions of time. [`scene`] reads the scene file format.
//! The crate does maths only: no terminal, no files, no processes.
#![warn(missing_docs)]

pub mod anim;
mod de;
pub mod export;
mod math;
pub mod mesh;
pub mod model;
mod par;
pub mod render;
pub mod scene;
pub mod texspace;
pub mod texture;
