//! Nodes of other nodes: `mix`, `layers` and `transform`.

use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::de;
use serde::{Deserialize, Serialize};

use super::{
    invalid, is_default_scale, join, scale, triple, Bag, Compiler, Eval, Footprint, Lerp, NodeDef, Scale,
    TextureError, TextureId, TextureLibrary, TextureRef,
};

// ---- mix --------------------------------------------------------------------------------------

/// `mix`: `a·(1 − w) + b·w` with `w = clamp(by, 0, 1)`, for colours and scalars alike.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MixDef {
    /// The texture where `by` is 0. Required.
    pub a: TextureRef,
    /// The texture where `by` is 1. Required.
    pub b: TextureRef,
    /// The weight of `b`: a texture's scalar or a number. Default 0.5.
    #[serde(default = "half_ref")]
    pub by: TextureRef,
}

fn half_ref() -> TextureRef {
    TextureRef::Constant(0.5)
}

impl NodeDef for MixDef {
    const PARAMS: &'static [&'static str] = &["a", "b", "by"];
    type Node = Mix;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        Ok(MixDef {
            a: b.a.ok_or_else(|| E::missing_field("a"))?,
            b: b.b.ok_or_else(|| E::missing_field("b"))?,
            by: b.by.unwrap_or(TextureRef::Constant(0.5)),
        })
    }
    fn compile(&self, c: &mut Compiler, path: &str) -> Result<Mix, TextureError> {
        let a = c.reference(&self.a, &join(path, "a"))?;
        let b = c.reference(&self.b, &join(path, "b"))?;
        let by = c.reference(&self.by, &join(path, "by"))?;
        Ok(Mix { a, b, by })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(MixDef { a: l.child(&self.a, &y.a)?, b: l.child(&self.b, &y.b)?, by: l.child(&self.by, &y.by)? })
    }
    fn each_child<F>(&mut self, mut f: F) -> Result<(), TextureError>
    where
        F: FnMut(&mut TextureRef, &str) -> Result<(), TextureError>,
    {
        f(&mut self.a, "a")?;
        f(&mut self.b, "b")?;
        f(&mut self.by, "by")
    }
}

/// Compiled `mix`.
#[derive(Debug, Clone)]
pub(crate) struct Mix {
    a: TextureId,
    b: TextureId,
    by: TextureId,
}

impl Eval for Mix {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        let w = lib.scalar(self.by, p).clamp(0.0, 1.0);
        let ca = lib.color_f64(self.a, p);
        ca + w * (lib.color_f64(self.b, p) - ca)
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        let w = lib.scalar(self.by, p).clamp(0.0, 1.0);
        let sa = lib.scalar(self.a, p);
        sa + w * (lib.scalar(self.b, p) - sa)
    }
    #[inline]
    fn gradient(&self, lib: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let (sw, gw) = lib.scalar_gradient(self.by, p);
        let w = sw.clamp(0.0, 1.0);
        let gw = if sw > 0.0 && sw < 1.0 { gw } else { DVec3::ZERO };
        let (sa, ga) = lib.scalar_gradient(self.a, p);
        let (sb, gb) = lib.scalar_gradient(self.b, p);
        (sa + w * (sb - sa), ga + w * (gb - ga) + (sb - sa) * gw)
    }
    // The average of `a·(1 − w) + b·w` is the children's averages mixed by the weight's only
    // where the weight is constant, or `a` and `b` are (else it misses their covariance).
    #[inline]
    fn filters_exactly(&self, lib: &TextureLibrary, exact: &[bool]) -> bool {
        let linear = lib.is_constant(self.by) || (lib.is_constant(self.a) && lib.is_constant(self.b));
        linear && [self.a, self.b, self.by].iter().all(|c| exact[c.index()])
    }
    // The children filtered and mixed by the filtered weight: exact where the weight is
    // constant over the footprint, not where it varies with `a` or `b` (the renderers
    // supersample there: `filters_exactly`).
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        let w = lib.scalar_filtered(self.by, p, fp).clamp(0.0, 1.0);
        let ca = lib.color_filtered(self.a, p, fp);
        ca + w * (lib.color_filtered(self.b, p, fp) - ca)
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        let w = lib.scalar_filtered(self.by, p, fp).clamp(0.0, 1.0);
        let sa = lib.scalar_filtered(self.a, p, fp);
        sa + w * (lib.scalar_filtered(self.b, p, fp) - sa)
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        let (sw, gw) = lib.scalar_gradient_filtered(self.by, p, fp);
        let w = sw.clamp(0.0, 1.0);
        let gw = if sw > 0.0 && sw < 1.0 { gw } else { DVec3::ZERO };
        let (sa, ga) = lib.scalar_gradient_filtered(self.a, p, fp);
        let (sb, gb) = lib.scalar_gradient_filtered(self.b, p, fp);
        (sa + w * (sb - sa), ga + w * (gb - ga) + (sb - sa) * gw)
    }
}

// ---- layers -----------------------------------------------------------------------------------

/// `layers`: start from black (scalar 0); each layer, bottom first, is composited over the
/// result with its opacity: `c ← c·(1 − o) + layer·o`, `o = clamp(opacity, 0, 1)`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LayersDef {
    /// The layers, bottom first (at least one). Required.
    #[schemars(length(min = 1))]
    pub stack: Vec<Layer>,
}

/// One layer of a `layers` node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// The layer's texture. Required.
    pub texture: TextureRef,
    /// Its opacity: a texture's scalar or a number. Default 1.
    #[serde(default = "one_ref")]
    pub opacity: TextureRef,
}

fn one_ref() -> TextureRef {
    TextureRef::Constant(1.0)
}

impl NodeDef for LayersDef {
    const PARAMS: &'static [&'static str] = &["stack"];
    type Node = Layers;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        Ok(LayersDef { stack: b.stack.ok_or_else(|| E::missing_field("stack"))? })
    }
    fn compile(&self, c: &mut Compiler, path: &str) -> Result<Layers, TextureError> {
        let sp = join(path, "stack");
        if self.stack.is_empty() {
            return Err(invalid(&sp, "`layers` needs at least one layer `{ texture = ... }`"));
        }
        let mut layers = Vec::with_capacity(self.stack.len());
        for (i, l) in self.stack.iter().enumerate() {
            let lp = format!("{sp}[{i}]");
            let t = c.reference(&l.texture, &join(&lp, "texture"))?;
            let o = c.reference(&l.opacity, &join(&lp, "opacity"))?;
            layers.push((t, o));
        }
        Ok(Layers(layers.into()))
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        if self.stack.len() != y.stack.len() {
            return None;
        }
        let mut stack = Vec::with_capacity(self.stack.len());
        for (p, q) in self.stack.iter().zip(&y.stack) {
            stack.push(Layer {
                texture: l.child(&p.texture, &q.texture)?,
                opacity: l.child(&p.opacity, &q.opacity)?,
            });
        }
        Some(LayersDef { stack })
    }
    fn each_child<F>(&mut self, mut f: F) -> Result<(), TextureError>
    where
        F: FnMut(&mut TextureRef, &str) -> Result<(), TextureError>,
    {
        for (i, layer) in self.stack.iter_mut().enumerate() {
            f(&mut layer.texture, &format!("stack[{i}].texture"))?;
            f(&mut layer.opacity, &format!("stack[{i}].opacity"))?;
        }
        Ok(())
    }
}

/// Compiled `layers`: `(texture, opacity)` ids, bottom first.
#[derive(Debug, Clone)]
pub(crate) struct Layers(Box<[(TextureId, TextureId)]>);

impl Eval for Layers {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        let mut c = DVec3::ZERO;
        for (tex, opacity) in self.0.iter() {
            let o = lib.scalar(*opacity, p).clamp(0.0, 1.0);
            c += o * (lib.color_f64(*tex, p) - c);
        }
        c
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        let mut s = 0.0;
        for (tex, opacity) in self.0.iter() {
            let o = lib.scalar(*opacity, p).clamp(0.0, 1.0);
            s += o * (lib.scalar(*tex, p) - s);
        }
        s
    }
    #[inline]
    fn gradient(&self, lib: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let (mut s, mut g) = (0.0, DVec3::ZERO);
        for (tex, opacity) in self.0.iter() {
            let (so, go) = lib.scalar_gradient(*opacity, p);
            let o = so.clamp(0.0, 1.0);
            let go = if so > 0.0 && so < 1.0 { go } else { DVec3::ZERO };
            let (st, gt) = lib.scalar_gradient(*tex, p);
            g += o * (gt - g) + (st - s) * go;
            s += o * (st - s);
        }
        (s, g)
    }
    // As `mix`: linear where every opacity is constant, or every layer's texture is.
    #[inline]
    fn filters_exactly(&self, lib: &TextureLibrary, exact: &[bool]) -> bool {
        let linear =
            self.0.iter().all(|l| lib.is_constant(l.1)) || self.0.iter().all(|l| lib.is_constant(l.0));
        linear && self.0.iter().all(|(t, o)| exact[t.index()] && exact[o.index()])
    }
    // As `mix`: each layer and its opacity filtered.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        let mut c = DVec3::ZERO;
        for (tex, opacity) in self.0.iter() {
            let o = lib.scalar_filtered(*opacity, p, fp).clamp(0.0, 1.0);
            c += o * (lib.color_filtered(*tex, p, fp) - c);
        }
        c
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        let mut s = 0.0;
        for (tex, opacity) in self.0.iter() {
            let o = lib.scalar_filtered(*opacity, p, fp).clamp(0.0, 1.0);
            s += o * (lib.scalar_filtered(*tex, p, fp) - s);
        }
        s
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        let (mut s, mut g) = (0.0, DVec3::ZERO);
        for (tex, opacity) in self.0.iter() {
            let (so, go) = lib.scalar_gradient_filtered(*opacity, p, fp);
            let o = so.clamp(0.0, 1.0);
            let go = if so > 0.0 && so < 1.0 { go } else { DVec3::ZERO };
            let (st, gt) = lib.scalar_gradient_filtered(*tex, p, fp);
            g += o * (gt - g) + (st - s) * go;
            s += o * (st - s);
        }
        (s, g)
    }
}

// ---- transform --------------------------------------------------------------------------------

/// `transform`: `texture` looked up at `p' = R·(S·p) + offset`, where `S = scale` and
/// `R = Rz·Ry·Rx` (degrees about f, then h, then c). Scale 2 makes the child's features half as
/// large (a stripe of period 1 repeats every 0.5).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TransformDef {
    /// The transformed texture. Required.
    pub texture: TextureRef,
    /// Factor on the coordinates (larger = smaller features). Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// Degrees about f, then h, then c. Default `[0, 0, 0]`.
    #[serde(default)]
    pub rotation: [f64; 3],
    /// Added after scaling and rotating. Default `[0, 0, 0]`.
    #[serde(default)]
    pub offset: [f64; 3],
}

impl NodeDef for TransformDef {
    const PARAMS: &'static [&'static str] = &["texture", "scale", "rotation", "offset"];
    type Node = Transform;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        Ok(TransformDef {
            texture: b.texture.ok_or_else(|| E::missing_field("texture"))?,
            scale: b.scale.unwrap_or_default(),
            rotation: b.rotation.map_or([0.0; 3], |t| t.0),
            offset: b.offset.map_or([0.0; 3], |t| t.0),
        })
    }
    fn compile(&self, c: &mut Compiler, path: &str) -> Result<Transform, TextureError> {
        let s = scale(self.scale, &join(path, "scale"))?;
        let r = triple(self.rotation, &join(path, "rotation"))? * (std::f64::consts::PI / 180.0);
        let offset = triple(self.offset, &join(path, "offset"))?;
        let m = DMat3::from_rotation_z(r.z)
            * DMat3::from_rotation_y(r.y)
            * DMat3::from_rotation_x(r.x)
            * DMat3::from_diagonal(s);
        let child = c.reference(&self.texture, &join(path, "texture"))?;
        Ok(Transform { child, m, offset })
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(TransformDef {
            texture: l.child(&self.texture, &y.texture)?,
            scale: l.scale(self.scale, y.scale),
            rotation: l.v3(self.rotation, y.rotation),
            offset: l.v3(self.offset, y.offset),
        })
    }
    fn each_child<F>(&mut self, mut f: F) -> Result<(), TextureError>
    where
        F: FnMut(&mut TextureRef, &str) -> Result<(), TextureError>,
    {
        f(&mut self.texture, "texture")
    }
}

/// Compiled `transform`: the child at `m · p + offset`.
#[derive(Debug, Clone)]
pub(crate) struct Transform {
    child: TextureId,
    m: DMat3,
    offset: DVec3,
}

impl Eval for Transform {
    #[inline]
    fn color(&self, lib: &TextureLibrary, p: DVec3) -> DVec3 {
        lib.color_f64(self.child, self.m * p + self.offset)
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        lib.scalar(self.child, self.m * p + self.offset)
    }
    #[inline]
    fn gradient(&self, lib: &TextureLibrary, p: DVec3) -> (f64, DVec3) {
        let (v, g) = lib.scalar_gradient(self.child, self.m * p + self.offset);
        (v, self.m.transpose() * g)
    }
    #[inline]
    fn filters_exactly(&self, _: &TextureLibrary, exact: &[bool]) -> bool {
        exact[self.child.index()]
    }
    // The child sees the footprint transformed as its coordinates are.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        lib.color_filtered(self.child, self.m * p + self.offset, &fp.transformed(self.m))
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        lib.scalar_filtered(self.child, self.m * p + self.offset, &fp.transformed(self.m))
    }
    #[inline]
    fn gradient_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> (f64, DVec3) {
        let (v, g) =
            lib.scalar_gradient_filtered(self.child, self.m * p + self.offset, &fp.transformed(self.m));
        (v, self.m.transpose() * g)
    }
}
