//! The surface: which textures colour and bump it, how per-key textures blend, and its finish.
//! One shading path serves every renderer: they differ only in how they find the visible point.

use glam::{DMat3, DVec3, Vec3};
use schemars::JsonSchema;
use serde::Deserialize;

use super::light::{blinn_phong, Finish, Lighting};
use crate::model::{Field, Key};
use crate::texture::bump::{angular, blinn};
use crate::texture::{Footprint, TextureId, TextureLibrary};

/// How the textures of several keys combine where their fields overlap (`[surface] blend`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum BlendMode {
    /// The paper: blend the keys' `<f,h,c>` by field weight, then look the texture up once.
    #[default]
    Coordinates,
    /// POV-Ray's blob textures: look each key's texture up in that key's own `<f,h,c>` and
    /// blend the resulting colours by field weight. Shown side by side with `coordinates`.
    #[serde(alias = "colors")]
    Colours,
}

/// Where the colour texture is evaluated (`[surface] texture_at`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum TextureAt {
    /// Per visible fragment, in deferred shading (default: exact at every pixel).
    #[default]
    Pixel,
    /// At mesh vertices, Gouraud-interpolated (the paper's vertex colours; coarse meshes blur
    /// fine textures). The ray tracer always evaluates per pixel.
    Vertex,
}

/// A bump map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bump {
    /// No bumps.
    None,
    /// Blinn 1978: perturb the normal by the surface gradient of a height texture.
    Height {
        /// The height texture (its scalar).
        texture: TextureId,
        /// Multiplier on the gradient.
        strength: f64,
    },
    /// The paper's angles: tilt the normal by `α = strength·A`, `β = strength·B` (radians).
    Angles {
        /// Texture A.
        alpha: TextureId,
        /// Texture B.
        beta: TextureId,
        /// Multiplier on both.
        strength: f64,
    },
}

/// Everything about the surface's appearance, compiled.
#[derive(Debug, Clone)]
pub struct Surface {
    /// The textures (named and inline).
    pub textures: TextureLibrary,
    /// The colour texture.
    pub color: TextureId,
    /// Per-key colour textures, used in [`BlendMode::Colours`] (one per key).
    pub key_colors: Vec<TextureId>,
    /// Bump map.
    pub bump: Bump,
    /// Blinn–Phong finish.
    pub finish: Finish,
    /// How overlapping keys' textures combine.
    pub blend: BlendMode,
    /// Where the colour texture is evaluated.
    pub texture_at: TextureAt,
}

/// A visible surface point, as a renderer found it.
#[derive(Debug, Clone, Copy)]
pub struct SurfacePoint {
    /// World position.
    pub position: DVec3,
    /// Unit normal (outward).
    pub normal: DVec3,
    /// Blended `<f,h,c>`.
    pub fhc: DVec3,
    /// `∂<f,h,c>/∂P` (at least its tangential part).
    pub jacobian: DMat3,
    /// Unit direction to the eye.
    pub to_eye: DVec3,
    /// Gouraud vertex colour, when the renderer has one and `texture_at = "vertex"`.
    pub vertex_color: Option<Vec3>,
    /// The pixel's (or sub-pixel sample's) footprint in `<f,h,c>` when textures are filtered
    /// (`[render] texture_filter = "box"`); `None` looks textures up at `fhc` alone.
    pub footprint: Option<Footprint>,
}

impl Surface {
    /// A plain surface of one colour texture, default finish, no bumps.
    #[must_use]
    pub fn plain(textures: TextureLibrary, color: TextureId, keys: usize) -> Surface {
        Surface {
            textures,
            color,
            key_colors: vec![color; keys],
            bump: Bump::None,
            finish: Finish::default(),
            blend: BlendMode::Coordinates,
            texture_at: TextureAt::Pixel,
        }
    }

    /// Whether no texture of the surface reads `<f,h,c>`: every colour texture it can use is
    /// constant and there are no bumps. Its shading then depends on neither `<f,h,c>`, its
    /// Jacobian nor a filter footprint, so a renderer may skip computing them (same pixels).
    #[must_use]
    pub fn ignores_fhc(&self) -> bool {
        let constant = |id: TextureId| self.textures.is_constant(id);
        self.bump == Bump::None
            && constant(self.color)
            && (self.blend == BlendMode::Coordinates || self.key_colors.iter().all(|&id| constant(id)))
    }

    /// Whether every texture the surface reads (its colour, each key's in `colours` mode, its
    /// bump textures) filters exactly ([`TextureLibrary::filters_exactly`]); where not, the
    /// rasterizer supersamples the shading of each fragment adaptively.
    #[must_use]
    pub fn filters_exactly(&self) -> bool {
        let exact = |id: TextureId| self.textures.filters_exactly(id);
        let bumps = match self.bump {
            Bump::None => true,
            Bump::Height { texture, .. } => exact(texture),
            Bump::Angles { alpha, beta, .. } => exact(alpha) && exact(beta),
        };
        bumps
            && exact(self.color)
            && (self.blend == BlendMode::Coordinates || self.key_colors.iter().all(|&id| exact(id)))
    }

    /// The albedo (linear RGB) at `p`. `per_key` yields `(key, weight, key's own <f,h,c>)` for
    /// the keys contributing positively at the point (only called in `colours` mode).
    pub fn albedo(&self, p: &SurfacePoint, per_key: impl FnOnce(&mut dyn FnMut(usize, f64, DVec3))) -> Vec3 {
        if let Some(c) = p.vertex_color {
            return c;
        }
        let color = |id: TextureId, fhc: DVec3| match &p.footprint {
            None => self.textures.color_f64(id, fhc),
            Some(fp) => self.textures.color_filtered(id, fhc, fp),
        };
        match self.blend {
            BlendMode::Coordinates => color(self.color, p.fhc).as_vec3(),
            BlendMode::Colours => {
                let mut sum = DVec3::ZERO;
                let mut weight = 0.0;
                // Each key's own coordinates see about the blended ones' footprint.
                per_key(&mut |key, w, fhc| {
                    let id = self.key_colors.get(key).copied().unwrap_or(self.color);
                    sum += w * color(id, fhc);
                    weight += w;
                });
                if weight > 0.0 {
                    (sum / weight).as_vec3()
                } else {
                    color(self.color, p.fhc).as_vec3()
                }
            }
        }
    }

    /// The shading normal: `p.normal` perturbed by the bump map.
    #[must_use]
    pub fn shading_normal(&self, p: &SurfacePoint) -> DVec3 {
        let t = &self.textures;
        match (self.bump, &p.footprint) {
            (Bump::None, _) => p.normal,
            (Bump::Height { texture, strength }, None) => {
                t.bump_blinn(texture, p.fhc, p.normal, p.jacobian, strength)
            }
            (Bump::Angles { alpha, beta, strength }, None) => {
                t.bump_angular(alpha, beta, p.fhc, p.normal, p.jacobian, strength)
            }
            // Bumps from the filtered heights: detail finer than the pixel flattens instead of
            // sparkling.
            (Bump::Height { texture, strength }, Some(fp)) => {
                blinn(p.normal, p.jacobian, t.scalar_gradient_filtered(texture, p.fhc, fp).1, strength)
            }
            (Bump::Angles { alpha, beta, strength }, Some(fp)) => angular(
                p.normal,
                p.jacobian,
                strength * t.scalar_filtered(alpha, p.fhc, fp),
                strength * t.scalar_filtered(beta, p.fhc, fp),
            ),
        }
    }

    /// Texture, bump and light the point. `shadowed(direction to light, distance)` says whether
    /// a light is blocked (always false for the rasterizer).
    pub fn shade(
        &self,
        p: &SurfacePoint,
        lighting: &Lighting,
        per_key: impl FnOnce(&mut dyn FnMut(usize, f64, DVec3)),
        shadowed: impl FnMut(DVec3, f64) -> bool,
    ) -> Vec3 {
        let albedo = self.albedo(p, per_key);
        let mut n = self.shading_normal(p);
        // Seen from behind (possible with interpolated normals at silhouettes), light the side
        // facing the eye.
        if n.dot(p.to_eye) < 0.0 && p.normal.dot(p.to_eye) < 0.0 {
            n = -n;
        }
        blinn_phong(albedo, n, p.position, p.to_eye, lighting, &self.finish, shadowed)
    }
}

/// Visit `(key, Q⁺, key's own <f,h,c>)` for the keys contributing positively at `p`, through
/// the field's index: what [`Surface::albedo`] needs in [`BlendMode::Colours`]. `keys` are the
/// model's keys, `field` compiled from them.
pub fn per_key_fhc(keys: &[Key], field: &Field, p: DVec3, visit: &mut dyn FnMut(usize, f64, DVec3)) {
    for &i in field.index().candidates(p) {
        let key = &keys[i as usize];
        let q = key.contribution(p);
        if q > 0.0 {
            visit(i as usize, q, key.fhc.eval(key.texture_from_world(p)));
        }
    }
}
