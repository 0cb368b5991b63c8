//! A key compiled for evaluation: its normalised frame, support, and `<f,h,c>` map.

use glam::{DMat3, DVec3};

use crate::math::Aabb;
use crate::model::{Kernel, Key, KeyShape};
use crate::texspace::FhcMap;

/// How a key's `<f,h,c>` is computed from a world point.
#[derive(Debug, Clone)]
pub(super) enum KeyFhc {
    /// Affine map folded with the key's rotation: `fhc = m·(P − center) + b`.
    World(DMat3, DVec3),
    /// The same with `m` exactly the identity (an unrotated key with the default texture
    /// space, the common case): `fhc = (P − center) + b`, without the product.
    Offset(DVec3),
    /// General map of the texture frame's coordinates `t = m·(P − center)`.
    Local(Box<FhcMap>, DMat3),
}

/// A key prepared for evaluation: its support is the unit ball of `q = m·(P − center)`
/// (less the clamped segment part along x).
///
/// Laid out for point queries, which visit keys in no particular order: what locating and
/// weighting an unrotated key needs fills its first 64-byte line.
#[derive(Debug, Clone)]
#[repr(C, align(64))]
pub(super) struct CompiledKey {
    pub(super) kernel: Kernel,
    /// `m` is diagonal (an unrotated key): `q = diag ⊙ (P − centre)`.
    pub(super) aligned: bool,
    pub(super) strength: f64,
    pub(super) center: DVec3,
    /// The diagonal of `m`.
    pub(super) diag: DVec3,
    /// Half segment length in `q` units (0 for a point key).
    pub(super) half: f64,
    /// `diag(1/(R·axes)) · key_from_world`.
    pub(super) m: DMat3,
    pub(super) fhc: KeyFhc,
    /// `R·axes`: recovers local coordinates as `scale ⊙ q`.
    pub(super) scale: DVec3,
    pub(super) bounds: Aabb,
}

impl CompiledKey {
    /// Compile `k` (assumed valid).
    pub(super) fn new(k: &Key) -> CompiledKey {
        let world_from_key = k.world_from_key();
        let key_from_world = world_from_key.transpose();
        let scale = k.axes * k.radius;
        let m = DMat3::from_diagonal(scale.recip()) * key_from_world;
        let texture_from_world = k.world_from_texture().transpose();
        let fhc = match k.fhc.affine() {
            // fhc = (A·Tᵀ)·(P − c) + b; an identity A keeps Tᵀ exactly.
            Some((a, b)) => match a * texture_from_world {
                m if m == DMat3::IDENTITY => KeyFhc::Offset(b),
                m => KeyFhc::World(m, b),
            },
            None => KeyFhc::Local(Box::new(k.fhc.clone()), texture_from_world),
        };
        let half = match k.shape {
            KeyShape::Point => 0.0,
            KeyShape::Segment { length } => 0.5 * length / scale.x,
        };
        let aligned = m.x_axis.y == 0.0
            && m.x_axis.z == 0.0
            && m.y_axis.x == 0.0
            && m.y_axis.z == 0.0
            && m.z_axis.x == 0.0
            && m.z_axis.y == 0.0;
        CompiledKey {
            aligned,
            diag: DVec3::new(m.x_axis.x, m.y_axis.y, m.z_axis.z),
            center: k.position,
            m,
            scale,
            half,
            strength: k.strength,
            kernel: k.kernel,
            fhc,
            bounds: k.support_bounds(),
        }
    }
}

/// The `<f,h,c>` map of a key, as [`KeyView::fhc_map`] lends it.
#[derive(Debug, Clone, Copy)]
pub(super) enum FhcRef<'a> {
    /// [`KeyFhc::World`].
    World(&'a DMat3, DVec3),
    /// [`KeyFhc::Offset`].
    Offset(DVec3),
    /// [`KeyFhc::Local`].
    Local(&'a FhcMap, &'a DMat3),
}

/// What every sampling path reads of a compiled key, whichever form holds it: the general
/// [`CompiledKey`] or a compact [`PointKey`] ([`PointView`]). The paths are written once,
/// generic over this, and each form gives back exactly the numbers the general form of the same
/// key holds, so the sums are bitwise the same.
pub(super) trait KeyView {
    fn center(&self) -> DVec3;
    fn strength(&self) -> f64;
    fn kernel(&self) -> Kernel;
    /// `m` is diagonal.
    fn aligned(&self) -> bool;
    /// The diagonal of `m`.
    fn diag(&self) -> DVec3;
    /// `diag(1/(R·axes)) · key_from_world`.
    fn m(&self) -> DMat3;
    /// Half segment length in `q` units (0 for a point key).
    fn half(&self) -> f64;
    /// `R·axes`.
    fn scale(&self) -> DVec3;
    /// The support's box.
    fn bounds(&self) -> Aabb;
    fn fhc_map(&self) -> FhcRef<'_>;

    /// `(u, q_clamped)` at `p`: `u = |q_clamped|²` is `(d/R)²`.
    #[inline(always)]
    fn locate(&self, p: DVec3) -> (f64, DVec3) {
        let d = p - self.center();
        // The diagonal product is the full one less its exact zero terms.
        let q = if self.aligned() { self.diag() * d } else { self.m() * d };
        let half = self.half();
        let qc = DVec3::new(q.x - q.x.clamp(-half, half), q.y, q.z);
        (qc.length_squared(), qc)
    }

    /// `∂u/∂P / 2 = mᵀ·q_clamped`.
    #[inline(always)]
    fn half_du(&self, qc: DVec3) -> DVec3 {
        if self.aligned() {
            self.diag() * qc
        } else {
            self.m().transpose() * qc
        }
    }

    /// The key's `<f,h,c>` at `p`.
    #[inline(always)]
    fn fhc(&self, p: DVec3) -> DVec3 {
        match self.fhc_map() {
            FhcRef::World(m, b) => *m * (p - self.center()) + b,
            FhcRef::Offset(b) => (p - self.center()) + b,
            FhcRef::Local(map, m) => map.eval(*m * (p - self.center())),
        }
    }
}

impl KeyView for CompiledKey {
    #[inline(always)]
    fn center(&self) -> DVec3 {
        self.center
    }
    #[inline(always)]
    fn strength(&self) -> f64 {
        self.strength
    }
    #[inline(always)]
    fn kernel(&self) -> Kernel {
        self.kernel
    }
    #[inline(always)]
    fn aligned(&self) -> bool {
        self.aligned
    }
    #[inline(always)]
    fn diag(&self) -> DVec3 {
        self.diag
    }
    #[inline(always)]
    fn m(&self) -> DMat3 {
        self.m
    }
    #[inline(always)]
    fn half(&self) -> f64 {
        self.half
    }
    #[inline(always)]
    fn scale(&self) -> DVec3 {
        self.scale
    }
    #[inline(always)]
    fn bounds(&self) -> Aabb {
        self.bounds
    }
    #[inline(always)]
    fn fhc_map(&self) -> FhcRef<'_> {
        match &self.fhc {
            KeyFhc::World(m, b) => FhcRef::World(m, *b),
            KeyFhc::Offset(b) => FhcRef::Offset(*b),
            KeyFhc::Local(map, m) => FhcRef::Local(map, m),
        }
    }
}

/// A round, unrotated point key with an affine `<f,h,c>` map: every particle, and most written
/// keys. 80 bytes where the general [`CompiledKey`] takes 320: `m = (1/R)·I`, `R·axes = R·(1,1,1)`,
/// the support box is `centre ± R`, no segment part. A rotated texture map (`fhc = M·(P − c) + b`
/// with `M ≠ I`, as particles that turned with the flow have) keeps its matrix in a side table.
///
/// Made only by [`PointKey::compact`], which checks that each of these reconstructions is
/// bitwise the general form's number.
#[derive(Debug, Clone)]
#[repr(C)]
pub(super) struct PointKey {
    center: DVec3,
    /// `1/R`: the diagonal of `m`.
    inv: f64,
    strength: f64,
    /// `R`.
    radius: f64,
    kernel: Kernel,
    /// [`Keys`]' side tables: [`NO_MAP`] (an offset map), an index into `maps`, or
    /// [`GENERAL`] with an index into `general` (then the other fields are unused).
    extra: u32,
    /// `b` of the map.
    offset: DVec3,
}

// The point of the compact form: a fourth of the general one.
const _: () = assert!(std::mem::size_of::<PointKey>() == 80);

/// [`PointKey::extra`] of an offset map `fhc = (P − c) + b`.
const NO_MAP: u32 = u32::MAX;
/// [`PointKey::extra`]'s flag of a general key.
const GENERAL: u32 = 1 << 31;

impl PointKey {
    /// `c` in the compact form, with its map's matrix apart (`None` for an offset map), where
    /// the compact form gives back exactly `c`'s numbers.
    fn compact(c: &CompiledKey) -> Option<(PointKey, Option<DMat3>)> {
        let bits = |v: DVec3| v.to_array().map(f64::to_bits);
        let (inv, radius) = (c.diag.x, c.scale.x);
        let r = DVec3::splat(radius);
        let exact = c.half.to_bits() == 0
            && c.aligned
            && bits(c.diag) == bits(DVec3::splat(inv))
            && c.m.to_cols_array().map(f64::to_bits)
                == DMat3::from_diagonal(DVec3::splat(inv)).to_cols_array().map(f64::to_bits)
            && bits(c.scale) == bits(r)
            && bits(c.bounds.min) == bits(c.center - r)
            && bits(c.bounds.max) == bits(c.center + r);
        let (offset, map) = match &c.fhc {
            KeyFhc::Offset(b) => (*b, None),
            KeyFhc::World(m, b) => (*b, Some(*m)),
            KeyFhc::Local(..) => return None,
        };
        exact.then_some((
            PointKey {
                center: c.center,
                inv,
                strength: c.strength,
                radius,
                kernel: c.kernel,
                extra: NO_MAP,
                offset,
            },
            map,
        ))
    }
}

/// A compact key with its map's matrix, if it has one: the [`KeyView`] of a [`PointKey`].
#[derive(Debug, Clone, Copy)]
pub(super) struct PointView<'a> {
    key: &'a PointKey,
    map: Option<&'a DMat3>,
}

impl KeyView for PointView<'_> {
    #[inline(always)]
    fn center(&self) -> DVec3 {
        self.key.center
    }
    #[inline(always)]
    fn strength(&self) -> f64 {
        self.key.strength
    }
    #[inline(always)]
    fn kernel(&self) -> Kernel {
        self.key.kernel
    }
    #[inline(always)]
    fn aligned(&self) -> bool {
        true
    }
    #[inline(always)]
    fn diag(&self) -> DVec3 {
        DVec3::splat(self.key.inv)
    }
    #[inline(always)]
    fn m(&self) -> DMat3 {
        DMat3::from_diagonal(DVec3::splat(self.key.inv))
    }
    #[inline(always)]
    fn half(&self) -> f64 {
        0.0
    }
    #[inline(always)]
    fn scale(&self) -> DVec3 {
        DVec3::splat(self.key.radius)
    }
    #[inline(always)]
    fn bounds(&self) -> Aabb {
        let r = DVec3::splat(self.key.radius);
        Aabb::new(self.key.center - r, self.key.center + r)
    }
    #[inline(always)]
    fn fhc_map(&self) -> FhcRef<'_> {
        match self.map {
            Some(m) => FhcRef::World(m, self.key.offset),
            None => FhcRef::Offset(self.key.offset),
        }
    }
}

/// One key of [`Keys`], in whichever form it is held.
#[derive(Debug, Clone, Copy)]
pub(super) enum KeyRef<'a> {
    Point(PointView<'a>),
    General(&'a CompiledKey),
}

/// Run `$body` with `$k` bound to key `$i` of `$keys` (a [`Keys`]) as a `&impl KeyView`:
/// the body is compiled once for each form of key.
macro_rules! with_key {
    ($keys:expr, $i:expr, |$k:ident| $body:expr) => {
        match $keys.get($i) {
            $crate::model::field::compiled::KeyRef::Point(view) => {
                let $k = &view;
                $body
            }
            $crate::model::field::compiled::KeyRef::General(general) => {
                let $k = general;
                $body
            }
        }
    };
}
pub(super) use with_key;

/// A field's compiled keys, in key order: one compact [`PointKey`] slot each, and side tables
/// for what only some keys need (the matrices of rotated texture maps; whole general keys for
/// rotated, elliptic, segment or expression-mapped keys).
///
/// A million particles so take 80 bytes each, not 320. Sampling reads a key through
/// [`with_key!`], which runs its body once per form (each compiled for that form, the compact
/// one with the constants of a round, unrotated point key folded in).
#[derive(Debug, Clone, Default)]
pub(super) struct Keys {
    slots: Vec<PointKey>,
    maps: Vec<DMat3>,
    general: Vec<CompiledKey>,
}

impl Keys {
    /// Room for `n` keys.
    pub(super) fn with_capacity(n: usize) -> Keys {
        Keys { slots: Vec::with_capacity(n), ..Keys::default() }
    }

    /// Room for `n` more keys.
    pub(super) fn reserve(&mut self, n: usize) {
        self.slots.reserve_exact(n);
    }

    /// Append `c`, compact where it can be.
    pub(super) fn push(&mut self, c: CompiledKey) {
        let slot = match PointKey::compact(&c) {
            Some((mut key, map)) => {
                if let Some(m) = map {
                    key.extra = u32::try_from(self.maps.len()).expect("fewer than 2³¹ keys");
                    self.maps.push(m);
                }
                key
            }
            None => {
                let i = u32::try_from(self.general.len())
                    .ok()
                    .filter(|&i| i < GENERAL)
                    .expect("fewer than 2³¹ keys");
                self.general.push(c);
                PointKey {
                    center: DVec3::ZERO,
                    inv: 0.0,
                    strength: 0.0,
                    radius: 0.0,
                    kernel: Kernel::default(),
                    extra: GENERAL | i,
                    offset: DVec3::ZERO,
                }
            }
        };
        self.slots.push(slot);
    }

    /// Append `c` in the general form, even where it has a compact one: the reference the
    /// compact form is tested against.
    #[cfg(test)]
    pub(super) fn push_general(&mut self, c: CompiledKey) {
        let i = u32::try_from(self.general.len()).expect("few keys in tests");
        self.general.push(c);
        self.slots.push(PointKey {
            center: DVec3::ZERO,
            inv: 0.0,
            strength: 0.0,
            radius: 0.0,
            kernel: Kernel::default(),
            extra: GENERAL | i,
            offset: DVec3::ZERO,
        });
    }

    /// Keys held in the general form.
    #[cfg(test)]
    pub(super) fn general_count(&self) -> usize {
        self.general.len()
    }

    /// Reverse the key order (the side tables are indexed, so they stay).
    pub(super) fn reverse(&mut self) {
        self.slots.reverse();
    }

    /// Give back spare capacity.
    pub(super) fn shrink_to_fit(&mut self) {
        self.slots.shrink_to_fit();
        self.maps.shrink_to_fit();
        self.general.shrink_to_fit();
    }

    /// Number of keys.
    #[inline(always)]
    pub(super) fn len(&self) -> usize {
        self.slots.len()
    }

    /// Key `i`.
    #[inline(always)]
    pub(super) fn get(&self, i: usize) -> KeyRef<'_> {
        let key = &self.slots[i];
        match key.extra {
            NO_MAP => KeyRef::Point(PointView { key, map: None }),
            e if e & GENERAL != 0 => KeyRef::General(&self.general[(e & !GENERAL) as usize]),
            e => KeyRef::Point(PointView { key, map: Some(&self.maps[e as usize]) }),
        }
    }

    /// Key `i`'s support box.
    #[inline(always)]
    pub(super) fn bounds(&self, i: usize) -> Aabb {
        with_key!(self, i, |k| k.bounds())
    }
}
