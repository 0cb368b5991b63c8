//! The compiled field: `F(P) = Σ Q_i(P)`, its analytic gradient, and the `<f,h,c>` blend.
//!
//! A [`Field`] is its compiled keys (`compiled`) and their [`KeyIndex`]. Here: compiling, and the
//! point queries (one point: [`Field::value`], [`Field::value_gradient`], [`Field::sample`],
//! [`Field::fhc`]; over a given key list: [`Field::sample_with`], [`Field::value_slope_with`]).
//! Beside them: `lattice` (values on a [`GridSpec`]), `batch` (the key-list queries at many
//! points at once), `segment` (the field along a segment, [`SegmentField`]) and `reach`
//! (conservative per-key bounds, [`KeyReach`]).

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::{Centroid, Kernel, Key, KeyIndex, Model};
use crate::math::Aabb;
use crate::texspace::TextureSpaceMode;

mod batch;
mod compiled;
mod lattice;
mod reach;
mod segment;

use compiled::{with_key, CompiledKey, FhcRef, KeyView, Keys};
pub use lattice::GridSpec;
pub use reach::KeyReach;
pub use segment::SegmentField;

/// Everything known about the field at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// `F(P)`.
    pub value: f64,
    /// `∇F(P)`, analytic.
    pub gradient: DVec3,
    /// `<f,h,c>`; `None` where it is undefined (in `"keys"` mode: no key contributes positively).
    pub fhc: Option<DVec3>,
}

/// A texture coordinate `<f,h,c>` that is not a finite number (NaN or ±∞) at a surface
/// point: an expression such as `sqrt(y)`, `y/0`, `ln(0)` or `asin(2*y)` left its domain there.
/// `check` cannot know this in advance (it depends on where the surface lies), so rendering,
/// meshing and `eval` refuse at the first such point, naming the key and the expression.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{} is not finite at ({}, {}, {}): {value} (texture coordinates must be finite; see docs/limits.md)",
    self.culprit(),
    point[0],
    point[1],
    point[2]
)]
pub struct NonFiniteFhc {
    /// The key whose map went non-finite (its index in the model), when one alone did; `None`
    /// when each key's coordinates are finite and only their blend overflowed.
    pub key: Option<usize>,
    /// The key's name, when it has one and the caller knew it ([`NonFiniteFhc::named`]).
    pub name: Option<String>,
    /// 0 for f, 1 for h, 2 for c.
    pub component: usize,
    /// The component's expression, when known.
    pub expr: Option<String>,
    /// The world point.
    pub point: [f64; 3],
    /// The value there (NaN or ±∞).
    pub value: f64,
}

impl NonFiniteFhc {
    fn culprit(&self) -> String {
        let c = self.component;
        let mut s = match (self.key, &self.name) {
            (Some(i), Some(n)) => format!("key[{i}] (`{n}`).fhc[{c}]"),
            (Some(i), None) => format!("key[{i}].fhc[{c}]"),
            (None, _) => format!("the blended fhc[{c}]"),
        };
        if let Some(e) = &self.expr {
            s += &format!(" = {e:?}");
        }
        s
    }

    /// Fill in the key's name and expression from `model` (the model the field was compiled
    /// from), for the message.
    #[must_use]
    pub fn named(mut self, model: &Model) -> NonFiniteFhc {
        if let Some(k) = self.key.and_then(|i| model.keys.get(i)) {
            self.name.clone_from(&k.name);
            if self.expr.is_none() {
                self.expr = Some(k.fhc.exprs()[self.component].source().to_string());
            }
        }
        self
    }
}

/// A compiled key's frame ([`Field::key_frames`]): its support is `u < 1` for
/// `u = |q less the clamped segment part along x|²`, `q = m·(P − center)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KeyFrame {
    pub(crate) center: DVec3,
    /// `diag(1/(R·axes)) · key_from_world`.
    pub(crate) m: DMat3,
    /// The diagonal of `m` where `m` is diagonal (an unrotated key).
    pub(crate) diag: Option<DVec3>,
    /// Half segment length in `q` units (0 for a point key).
    pub(crate) half: f64,
    /// `R·axes`.
    pub(crate) scale: DVec3,
    pub(crate) strength: f64,
    pub(crate) kernel: Kernel,
    /// The support's box.
    pub(crate) bounds: Aabb,
}

/// A [`Field`] compiled from keys handed over one at a time, in key order, each compiled as it
/// comes: a front end that generates a million particle keys never holds them as [`Key`]s
/// (a third of a kilobyte each) at once. The same field as [`Field::new`] of the same keys.
pub(crate) struct FieldBuilder {
    keys: Keys,
    centroid: Centroid,
    magic: f64,
    mode: TextureSpaceMode,
}

impl FieldBuilder {
    /// A builder for a model with iso-value `magic` and texture space `mode`, room for
    /// `capacity` keys.
    pub(crate) fn new(magic: f64, mode: TextureSpaceMode, capacity: usize) -> FieldBuilder {
        FieldBuilder { keys: Keys::with_capacity(capacity), centroid: Centroid::default(), magic, mode }
    }

    /// Room for `n` more keys.
    pub(crate) fn reserve(&mut self, n: usize) {
        self.keys.reserve(n);
    }

    /// Compile `k`, the next key.
    pub(crate) fn push(&mut self, k: &Key) {
        self.centroid.add(k);
        self.keys.push(CompiledKey::new(k));
    }

    /// The field of the keys pushed.
    pub(crate) fn finish(self) -> Field {
        Field::from_keys(self.keys, self.magic, self.mode, self.centroid.get())
    }
}

/// The compiled, indexed field of a [`Model`]. Cheap to share between threads.
///
/// Guarantees: every query touches only the keys whose support box contains the point (through
/// [`KeyIndex`]); contributions are summed in key order, so results do not depend on threads.
///
/// The index is built on the first point query ([`Field::index`]): the polygonizer finds its
/// keys by its own bins and never asks, so meshing a million particles neither spends the time
/// nor holds the memory (a quarter of a kilobyte per key) for it.
#[derive(Debug, Clone)]
pub struct Field {
    keys: Keys,
    index: std::sync::OnceLock<KeyIndex>,
    magic: f64,
    mode: TextureSpaceMode,
    centroid: DVec3,
    bounds: Aabb,
}

impl Field {
    /// Compile `model`. Assumes it is valid (see [`Model::validate`]).
    #[must_use]
    pub fn new(model: &Model) -> Field {
        let mut keys = Keys::with_capacity(model.keys.len());
        for k in &model.keys {
            keys.push(CompiledKey::new(k));
        }
        Field::from_keys(keys, model.magic, model.texture_space, model.centroid())
    }

    /// The field of compiled `keys` (shrunk to fit; its bounds and an index not yet built):
    /// the one place every way of compiling a field ends.
    fn from_keys(mut keys: Keys, magic: f64, mode: TextureSpaceMode, centroid: DVec3) -> Field {
        keys.shrink_to_fit();
        Field {
            index: std::sync::OnceLock::new(),
            bounds: (0..keys.len()).fold(Aabb::EMPTY, |b, i| b.union(&keys.bounds(i))),
            keys,
            magic,
            mode,
            centroid,
        }
    }

    /// [`Field::new`] with every key in the general form: the reference for the compact one.
    #[cfg(test)]
    fn new_general(model: &Model) -> Field {
        let mut keys = Keys::with_capacity(model.keys.len());
        for k in &model.keys {
            keys.push_general(CompiledKey::new(k));
        }
        Field::from_keys(keys, model.magic, model.texture_space, model.centroid())
    }

    /// [`Field::new`], consuming `model` (see [`Model::into_field`]).
    pub(crate) fn from_model(mut model: Model) -> Field {
        /// Keys compiled between two shrinks of the key list.
        const STEP: usize = 1 << 14;
        let centroid = model.centroid();
        let mut keys = std::mem::take(&mut model.keys);
        let mut compiled = Keys::with_capacity(keys.len());
        while let Some(k) = keys.pop() {
            compiled.push(CompiledKey::new(&k));
            if keys.len() % STEP == 0 {
                // A large list is its own mapping, which the allocator shrinks in place.
                keys.shrink_to_fit();
            }
        }
        compiled.reverse();
        Field::from_keys(compiled, model.magic, model.texture_space, centroid)
    }

    /// The iso-value.
    #[must_use]
    pub fn magic(&self) -> f64 {
        self.magic
    }

    /// The texture-space mode.
    #[must_use]
    pub fn texture_space(&self) -> TextureSpaceMode {
        self.mode
    }

    /// Number of keys.
    #[must_use]
    pub fn key_count(&self) -> usize {
        self.keys.len()
    }

    /// Union of the keys' support boxes: `F = 0` outside.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The spatial index.
    #[must_use]
    pub fn index(&self) -> &KeyIndex {
        self.index.get_or_init(|| KeyIndex::from_boxes(self.keys.len(), |i| self.keys.bounds(i)))
    }

    /// Each key's frame as compiled here, in key order: for the ray tracer, whose sweeps
    /// along rays must see the very numbers the field sums.
    pub(crate) fn key_frames(&self) -> impl ExactSizeIterator<Item = KeyFrame> + '_ {
        (0..self.keys.len()).map(|i| {
            with_key!(self.keys, i, |k| KeyFrame {
                center: k.center(),
                m: k.m(),
                diag: k.aligned().then_some(k.diag()),
                half: k.half(),
                scale: k.scale(),
                strength: k.strength(),
                kernel: k.kernel(),
                bounds: k.bounds(),
            })
        })
    }

    /// `F(p)`.
    #[inline]
    #[must_use]
    pub fn value(&self, p: DVec3) -> f64 {
        let mut sum = 0.0;
        for &i in self.index().candidates(p) {
            with_key!(self.keys, i as usize, |k| {
                let (u, _) = k.locate(p);
                if u < 1.0 {
                    sum += k.strength() * k.kernel().value_sq(u);
                }
            });
        }
        sum
    }

    /// `(F(p), ∇F(p))`.
    #[inline]
    #[must_use]
    pub fn value_gradient(&self, p: DVec3) -> (f64, DVec3) {
        let mut sum = 0.0;
        let mut grad = DVec3::ZERO;
        for &i in self.index().candidates(p) {
            with_key!(self.keys, i as usize, |k| {
                let (u, qc) = k.locate(p);
                if u < 1.0 {
                    let (kv, ku) = k.kernel().value_deriv_sq(u);
                    sum += k.strength() * kv;
                    // ∂u/∂P = 2·mᵀ·q_clamped
                    grad += (2.0 * k.strength() * ku) * (k.m().transpose() * qc);
                }
            });
        }
        (sum, grad)
    }

    /// `<f,h,c>` at `p`, or `None` where it is undefined: in `"keys"` mode, where no key has a
    /// positive contribution (outside every positive key's support). `"world"` and
    /// `"centroid"` modes are defined everywhere.
    #[must_use]
    pub fn fhc(&self, p: DVec3) -> Option<DVec3> {
        // The same as `sample(p).fhc`, without a pass over the keys where it does not need one.
        match self.mode {
            TextureSpaceMode::Keys => self.sample(p).fhc,
            TextureSpaceMode::World => Some(p),
            TextureSpaceMode::Centroid => Some(p - self.centroid),
        }
    }

    /// Why `<f,h,c>` is not finite at `p` (the caller found it so): the first key contributing
    /// positively there whose own map is not finite, or the blend itself. Only on the error
    /// path, so the hot queries stay free of checks.
    #[must_use]
    pub fn non_finite_fhc(&self, p: DVec3) -> NonFiniteFhc {
        let first_bad = |v: DVec3| v.to_array().into_iter().enumerate().find(|(_, x)| !x.is_finite());
        for &i in self.index().candidates(p) {
            let bad = with_key!(self.keys, i as usize, |k| {
                let (u, _) = k.locate(p);
                if u < 1.0 && k.strength() * k.kernel().value_deriv_sq(u).0 > 0.0 {
                    first_bad(k.fhc(p)).map(|(component, value)| {
                        let expr = match k.fhc_map() {
                            FhcRef::Local(map, _) => Some(map.exprs()[component].source().to_string()),
                            _ => None,
                        };
                        (component, value, expr)
                    })
                } else {
                    None
                }
            });
            if let Some((component, value, expr)) = bad {
                let key = Some(i as usize);
                return NonFiniteFhc { key, name: None, component, expr, point: p.to_array(), value };
            }
        }
        let v = self.sample(p).fhc.unwrap_or(DVec3::ZERO);
        let (component, value) = first_bad(v).unwrap_or((0, v.x));
        NonFiniteFhc { key: None, name: None, component, expr: None, point: p.to_array(), value }
    }

    /// Value, gradient and `<f,h,c>` in one pass over the keys.
    #[must_use]
    pub fn sample(&self, p: DVec3) -> Sample {
        let mut sum = 0.0;
        let mut grad = DVec3::ZERO;
        let mut weight = 0.0;
        let mut fhc = DVec3::ZERO;
        let mut contributors = 0u32;
        let mut single = DVec3::ZERO;
        let keys_mode = self.mode == TextureSpaceMode::Keys;
        for &i in self.index().candidates(p) {
            with_key!(self.keys, i as usize, |k| {
                let (u, qc) = k.locate(p);
                if u < 1.0 {
                    let (kv, ku) = k.kernel().value_deriv_sq(u);
                    let contribution = k.strength() * kv;
                    sum += contribution;
                    grad += (2.0 * k.strength() * ku) * (k.m().transpose() * qc);
                    if keys_mode && contribution > 0.0 {
                        let v = k.fhc(p);
                        // A lone contributor's coordinates are returned exactly, not as (Q·v)/Q.
                        if contributors == 0 {
                            single = v;
                        }
                        fhc += contribution * v;
                        weight += contribution;
                        contributors += 1;
                    }
                }
            });
        }
        let fhc = match self.mode {
            TextureSpaceMode::Keys if contributors == 1 => Some(single),
            TextureSpaceMode::Keys => (weight > 0.0).then(|| fhc / weight),
            TextureSpaceMode::World => Some(p),
            TextureSpaceMode::Centroid => Some(p - self.centroid),
        };
        Sample { value: sum, gradient: grad, fhc }
    }

    /// `F(p)` summing over every key, without the index (a reference for tests and benchmarks).
    #[must_use]
    pub fn value_brute_force(&self, p: DVec3) -> f64 {
        let mut sum = 0.0;
        for i in 0..self.keys.len() {
            with_key!(self.keys, i, |k| {
                let (u, _) = k.locate(p);
                if u < 1.0 {
                    sum += k.strength() * k.kernel().value_sq(u);
                }
            });
        }
        sum
    }

    /// `F` at many points, in parallel: `out[i] = F(points[i])`.
    ///
    /// # Panics
    /// If `out.len() != points.len()`.
    pub fn values(&self, points: &[DVec3], out: &mut [f64]) {
        assert_eq!(points.len(), out.len(), "one output per point");
        out.par_chunks_mut(4096).zip(points.par_chunks(4096)).for_each(|(o, p)| {
            for (o, p) in o.iter_mut().zip(p) {
                *o = self.value(*p);
            }
        });
    }

    /// [`Field::sample`] summed over the listed keys only.
    ///
    /// Bitwise equal to [`Field::sample`] when `keys` is ascending and holds every key whose
    /// support contains `p` (the others contribute exactly nothing).
    #[must_use]
    pub fn sample_with(&self, keys: &[u32], p: DVec3) -> Sample {
        let mut sum = 0.0;
        let mut grad = DVec3::ZERO;
        let mut weight = 0.0;
        let mut fhc = DVec3::ZERO;
        let mut contributors = 0u32;
        let mut single = DVec3::ZERO;
        let keys_mode = self.mode == TextureSpaceMode::Keys;
        // Branch-free over the keys (most listed keys do not reach `p`, unpredictably): a key
        // outside its support gets strength 0, so it adds exact zeros, and the sums are those
        // of `Field::sample` bit for bit.
        for &i in keys {
            with_key!(self.keys, i as usize, |k| {
                let (u, qc) = k.locate(p);
                let (kv, ku) = k.kernel().value_deriv_sq_unchecked(u.min(1.0));
                let s = if u < 1.0 { k.strength() } else { 0.0 };
                let contribution = s * kv;
                sum += contribution;
                grad += (2.0 * s * ku) * k.half_du(qc);
                if keys_mode {
                    let positive = contribution > 0.0;
                    let v = match k.fhc_map() {
                        // Cheap enough to compute for every key; weighted by 0 where it does not count.
                        FhcRef::World(m, b) => *m * (p - k.center()) + b,
                        FhcRef::Offset(b) => (p - k.center()) + b,
                        FhcRef::Local(..) if positive => k.fhc(p),
                        FhcRef::Local(..) => DVec3::ZERO,
                    };
                    let w = if positive { contribution } else { 0.0 };
                    single = if positive && contributors == 0 { v } else { single };
                    fhc += w * v;
                    weight += w;
                    contributors += u32::from(positive);
                }
            });
        }
        let fhc = match self.mode {
            TextureSpaceMode::Keys if contributors == 1 => Some(single),
            TextureSpaceMode::Keys => (weight > 0.0).then(|| fhc / weight),
            TextureSpaceMode::World => Some(p),
            TextureSpaceMode::Centroid => Some(p - self.centroid),
        };
        Sample { value: sum, gradient: grad, fhc }
    }

    /// `(F(p), ∂F/∂p_axis)` summed over the listed keys only: the value and one component of
    /// the gradient, without the rest of [`Field::sample_with`] (for root finding along a
    /// lattice edge). Equal to [`Field::value_gradient`]'s value and gradient component to
    /// rounding when `keys` holds every key whose support contains `p`.
    ///
    /// # Panics
    /// If `axis > 2`.
    #[inline]
    #[must_use]
    pub fn value_slope_with(&self, keys: &[u32], p: DVec3, axis: usize) -> (f64, f64) {
        let mut sum = 0.0;
        let mut slope = 0.0;
        // Branch-free, as in `sample_with`.
        for &i in keys {
            with_key!(self.keys, i as usize, |k| {
                let (u, qc) = k.locate(p);
                let (kv, ku) = k.kernel().value_deriv_sq_unchecked(u.min(1.0));
                let s = if u < 1.0 { k.strength() } else { 0.0 };
                sum += s * kv;
                // ∂u/∂p_axis = 2·q_clamped·(m·e_axis)
                slope += (2.0 * s * ku) * qc.dot(k.m().col(axis));
            });
        }
        (sum, slope)
    }
}

#[cfg(test)]
mod tests;
