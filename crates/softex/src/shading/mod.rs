//! Layer 4: how a visible surface point looks — textures, bumps, blend modes, lights and the
//! Blinn–Phong finish. One shading path serves every renderer: they differ only in how they
//! find the visible point ([`SurfacePoint`]).

mod light;
mod surface;

pub use light::{blinn_phong, Finish, Light, Lighting};
pub use surface::{per_key_fhc, BlendMode, Bump, Surface, SurfacePoint, TextureAt};
