//! Abstract texture space (the paper's `<f,h,c>`).
//!
//! Every key carries a map `[F, H, C]` from its local coordinates `(x, y, z)` to a point of
//! abstract texture space. A surface point's `<f,h,c>` is the blend
//! `Σ fhc_i·Q_i⁺ / Σ Q_i⁺` over the keys with positive contribution `Q_i⁺ = max(Q_i, 0)`; see
//! [`crate::model::Field::fhc`]. Textures are functions of `<f,h,c>`, so they follow the keys.

pub mod expr;

use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

pub use expr::{Affine, Expr, ExprError, MAX_EXPR_CHARS, MAX_EXPR_DEPTH};

/// Where a surface point's texture coordinate comes from (scene field `texture_space`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum TextureSpaceMode {
    /// The paper's method: the field-weighted blend of each key's own `[F, H, C]` map.
    #[default]
    Keys,
    /// World coordinates: a texture fixed in space that objects move through (the paper's
    /// Figure 1 failure). Defined everywhere.
    World,
    /// World coordinates relative to the strength-weighted centre of the keys (keys with
    /// positive strength only): a texture tied to "the object" (the paper's Figure 2 failure).
    /// Defined everywhere.
    Centroid,
}

impl TextureSpaceMode {
    /// The name used in scene files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            TextureSpaceMode::Keys => "keys",
            TextureSpaceMode::World => "world",
            TextureSpaceMode::Centroid => "centroid",
        }
    }
}

/// A key's map from local coordinates `(x, y, z)` to `<f,h,c>`: three compiled expressions,
/// with the affine ones (the common case) also held as a matrix for a fast path.
///
/// A map made by [`FhcMap::from_affine`] (a key's rest pose, a particle's texture frame) holds
/// only its matrix; its expressions are written out the first time [`FhcMap::exprs`] asks, so
/// that a million particles cost no string formatting and parsing. The expressions are shared
/// between clones (an animation's untracked keys are cloned into every time's scene).
#[derive(Debug, Clone)]
pub struct FhcMap {
    exprs: std::sync::OnceLock<std::sync::Arc<[Expr; 3]>>,
    /// `fhc = matrix·local + offset` when all three expressions are affine.
    affine: Option<(DMat3, DVec3)>,
}

/// Which of the three components of a map failed to compile, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{} map: {error}", ["F", "H", "C"][*component])]
pub struct FhcError {
    /// 0 for F, 1 for H, 2 for C.
    pub component: usize,
    /// The compile error, with its column inside that expression.
    pub error: ExprError,
}

impl FhcMap {
    /// The paper's default `F = x, H = y, C = z`.
    #[must_use]
    pub fn identity() -> FhcMap {
        FhcMap::parse(["x", "y", "z"], &[]).expect("identity map compiles")
    }

    /// Compile three expressions of the local `x, y, z`. `constants` are extra named constants
    /// (a key passes its radius as `R`).
    pub fn parse(srcs: [&str; 3], constants: &[(&str, f64)]) -> Result<FhcMap, FhcError> {
        let mut exprs = Vec::with_capacity(3);
        for (component, src) in srcs.iter().enumerate() {
            exprs.push(Expr::parse(src, constants).map_err(|error| FhcError { component, error })?);
        }
        let exprs: std::sync::Arc<[Expr; 3]> =
            std::sync::Arc::new(exprs.try_into().expect("three expressions"));
        let affine = match (exprs[0].as_affine(), exprs[1].as_affine(), exprs[2].as_affine()) {
            (Some(f), Some(h), Some(c)) => Some((
                // Rows are the components: fhc_k = coeffs_k · local + offset_k.
                DMat3::from_cols_array_2d(&[f.coeffs, h.coeffs, c.coeffs]).transpose(),
                DVec3::new(f.offset, h.offset, c.offset),
            )),
            _ => None,
        };
        Ok(FhcMap { exprs: exprs.into(), affine })
    }

    /// The affine map `fhc = matrix·local + offset` (e.g. a key's rest pose).
    #[must_use]
    pub fn from_affine(matrix: DMat3, offset: DVec3) -> FhcMap {
        FhcMap { exprs: std::sync::OnceLock::new(), affine: Some((matrix, offset)) }
    }

    /// The expressions of an affine map, written out with round-trip number formatting, so
    /// that the compiled map is exact.
    fn affine_exprs(matrix: DMat3, offset: DVec3) -> std::sync::Arc<[Expr; 3]> {
        let row = |k: usize| {
            let r = matrix.row(k);
            format!("({:?})*x + ({:?})*y + ({:?})*z + ({:?})", r.x, r.y, r.z, offset[k])
        };
        let (f, h, c) = (row(0), row(1), row(2));
        FhcMap::parse([f.as_str(), h.as_str(), c.as_str()], &[])
            .expect("an affine map of finite numbers compiles")
            .exprs
            .into_inner()
            .expect("a parsed map has its expressions")
    }

    /// `(1 − s)·a + s·b`, component by component (shape in-betweening of two keys' maps).
    #[must_use]
    pub fn blend(a: &FhcMap, b: &FhcMap, s: f64) -> FhcMap {
        let (ea, eb) = (a.exprs(), b.exprs());
        let exprs = std::sync::Arc::new([0, 1, 2].map(|k| Expr::blend(&ea[k], &eb[k], s)));
        let affine = match (a.affine, b.affine) {
            (Some((ma, oa)), Some((mb, ob))) => Some((ma * (1.0 - s) + mb * s, oa * (1.0 - s) + ob * s)),
            _ => None,
        };
        FhcMap { exprs: exprs.into(), affine }
    }

    /// `<f,h,c>` at local point `local`.
    #[inline]
    #[must_use]
    pub fn eval(&self, local: DVec3) -> DVec3 {
        match &self.affine {
            Some((m, b)) => *m * local + *b,
            None => {
                let p = local.to_array();
                let e = self.exprs();
                DVec3::new(e[0].eval(p), e[1].eval(p), e[2].eval(p))
            }
        }
    }

    /// `(matrix, offset)` with `fhc = matrix·local + offset`, if every component is affine.
    #[must_use]
    pub fn affine(&self) -> Option<(DMat3, DVec3)> {
        self.affine
    }

    /// The three compiled expressions.
    #[must_use]
    pub fn exprs(&self) -> &[Expr; 3] {
        self.exprs.get_or_init(|| {
            let (m, b) = self.affine.expect("a map without expressions is affine");
            FhcMap::affine_exprs(m, b)
        })
    }
}

impl PartialEq for FhcMap {
    /// The same expressions (which, for affine maps, means the same matrix and offset).
    fn eq(&self, other: &FhcMap) -> bool {
        match (self.exprs.get(), other.exprs.get()) {
            (Some(a), Some(b)) => a == b,
            _ => {
                self.affine.is_some() && self.affine == other.affine && {
                    // One side has not written its expressions yet: compare them written out.
                    self.exprs() == other.exprs()
                }
            }
        }
    }
}

impl Default for FhcMap {
    fn default() -> Self {
        FhcMap::identity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_is_exact() {
        let m = FhcMap::identity();
        let p = DVec3::new(0.1, -2.5, 1e-7);
        assert_eq!(m.eval(p), p);
        assert_eq!(m.affine().unwrap().0, DMat3::IDENTITY);
    }

    #[test]
    fn affine_and_general_paths_agree() {
        let a = FhcMap::parse(["2*x + y", "y - R", "z/4 + 1"], &[("R", 1.5)]).unwrap();
        assert!(a.affine().is_some());
        let p = DVec3::new(0.3, 0.7, -0.2);
        let want = DVec3::new(2.0 * 0.3 + 0.7, 0.7 - 1.5, -0.2 / 4.0 + 1.0);
        assert!((a.eval(p) - want).length() < 1e-14);
        let g = FhcMap::parse(["2*x + sin(z)", "y", "z"], &[]).unwrap();
        assert!(g.affine().is_none());
        assert!((g.eval(p).x - (0.6 + (-0.2f64).sin())).abs() < 1e-14);
    }

    #[test]
    fn from_affine_is_exact() {
        let m = DMat3::from_cols_array(&[0.1, -2.0, 1e-7, 3.5, 0.0, -0.0, 1.0 / 3.0, 7.0, -1e300]);
        let b = DVec3::new(0.85, -1.0 / 7.0, 0.0);
        let f = FhcMap::from_affine(m, b);
        assert_eq!(f.affine(), Some((m, b)));
        let p = DVec3::new(0.3, -0.2, 0.0);
        let general = DVec3::new(
            f.exprs()[0].eval(p.to_array()),
            f.exprs()[1].eval(p.to_array()),
            f.exprs()[2].eval(p.to_array()),
        );
        assert!((general - (m * p + b)).length() < 1e-12 * (m * p + b).length().max(1.0));
    }

    #[test]
    fn blend_mixes_general_and_affine_maps() {
        let a = FhcMap::parse(["x + R", "sin(y)", "z"], &[("R", 2.0)]).unwrap();
        let b = FhcMap::parse(["2*x", "y*y", "R"], &[("R", 5.0)]).unwrap();
        let s = 0.25;
        let m = FhcMap::blend(&a, &b, s);
        let p = DVec3::new(0.3, 0.7, -0.2);
        let want = a.eval(p) * (1.0 - s) + b.eval(p) * s;
        assert!((m.eval(p) - want).length() < 1e-14);
        assert!(m.affine().is_none());
        let m0 = FhcMap::blend(&FhcMap::identity(), &b, 0.0);
        assert!((m0.eval(p) - p).length() < 1e-15);
        let both = FhcMap::blend(
            &FhcMap::identity(),
            &FhcMap::parse(["x", "y - R", "z"], &[("R", 1.5)]).unwrap(),
            0.5,
        );
        let (mat, off) = both.affine().unwrap();
        assert_eq!(mat, DMat3::IDENTITY);
        assert_eq!(off, DVec3::new(0.0, -0.75, 0.0));
        // The general path agrees with the affine one.
        let g = DVec3::new(
            both.exprs()[0].eval(p.to_array()),
            both.exprs()[1].eval(p.to_array()),
            both.exprs()[2].eval(p.to_array()),
        );
        assert!((g - both.eval(p)).length() < 1e-15);
    }

    #[test]
    fn errors_name_the_component() {
        let e = FhcMap::parse(["x", "y", "z +"], &[]).unwrap_err();
        assert_eq!(e.component, 2);
        assert!(e.to_string().starts_with("C map:"), "{e}");
    }
}
