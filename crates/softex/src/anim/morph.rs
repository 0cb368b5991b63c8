//! In-betweening: key sets (shape morphs) and textures (feature interpolation).

use std::collections::BTreeMap;

use glam::{DMat3, DQuat, DVec3};

use crate::model::{degrees_from_rotation, euler_xyz_degrees, Kernel, KeyShape};
use crate::spec::anim::TextureMorphSpec;
use crate::spec::key::KeyDef;
use crate::texspace::FhcMap;
use crate::texture::{inline_names, lerp_defs, MixDef, TextureDef, TextureError, TextureRef};

/// How the keys of two sets were paired, for one morph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pairing {
    /// Source key `a` becomes target key `b`.
    Matched(usize, usize),
    /// Source key `a` has no partner: its strength fades to 0.
    FadesOut(usize),
    /// Target key `b` has no partner: its strength grows from 0.
    FadesIn(usize),
}

/// Pair keys of `from` and `to`: by name; unnamed keys in order (the i-th unnamed key of
/// `from` with the i-th unnamed key of `to`). A pair whose kernels differ (after the scene's
/// default `kernel`) cannot be interpolated and becomes a fade-out plus a fade-in.
#[must_use]
pub fn pair_keys(from: &[KeyDef], to: &[KeyDef], kernel: Kernel) -> Vec<Pairing> {
    let k = |d: &KeyDef| d.kernel.unwrap_or(kernel);
    let mut target_used = vec![false; to.len()];
    let unnamed_to: Vec<usize> = (0..to.len()).filter(|&j| to[j].key.name.is_none()).collect();
    let mut next_unnamed = 0;
    let mut out = Vec::with_capacity(from.len() + to.len());
    for (i, a) in from.iter().enumerate() {
        let partner = match &a.key.name {
            Some(n) => to.iter().position(|b| b.key.name.as_ref() == Some(n)),
            None => {
                let j = unnamed_to.get(next_unnamed).copied();
                next_unnamed += 1;
                j
            }
        };
        match partner {
            Some(j) if k(a) == k(&to[j]) => {
                target_used[j] = true;
                out.push(Pairing::Matched(i, j));
            }
            _ => out.push(Pairing::FadesOut(i)),
        }
    }
    out.extend((0..to.len()).filter(|&j| !target_used[j]).map(Pairing::FadesIn));
    out
}

/// The key set a fraction `s` (0 < s < 1) of the way from `from` to `to`.
///
/// Matched keys interpolate position, radius, strength, axes and segment length linearly,
/// rotation by slerp, and their `<f,h,c>` maps as `(1 − s)·a + s·b`; a point key becomes a
/// segment by growing its length from 0. Unmatched keys fade their strength: the field, and
/// so the surface, changes continuously. Per-key textures switch at `s = ½` (use a
/// `[[texture_morph]]` to in-between textures). A `"rest"` map stays `"rest"` only if both
/// keys have one; otherwise the error names the pair.
pub fn blend_keys(from: &[KeyDef], to: &[KeyDef], kernel: Kernel, s: f64) -> Result<Vec<KeyDef>, String> {
    let mut out = Vec::with_capacity(from.len() + to.len());
    for p in pair_keys(from, to, kernel) {
        match p {
            Pairing::FadesOut(i) => {
                let mut d = from[i].clone();
                d.key.strength *= 1.0 - s;
                out.push(d);
            }
            Pairing::FadesIn(j) => {
                let mut d = to[j].clone();
                d.key.strength *= s;
                out.push(d);
            }
            Pairing::Matched(i, j) => out.push(blend_pair(&from[i], &to[j], s)?),
        }
    }
    Ok(out)
}

fn blend_pair(a: &KeyDef, b: &KeyDef, s: f64) -> Result<KeyDef, String> {
    let l = |x: f64, y: f64| x + s * (y - x);
    let lv = |x: DVec3, y: DVec3| x + s * (y - x);
    if a.rest != b.rest {
        let name = a.key.name.as_deref().unwrap_or("(unnamed)");
        return Err(format!(
            "key `{name}` has fhc = \"rest\" on one side of the morph and expressions on the other; \
             use \"rest\" on both or on neither"
        ));
    }
    let mut d = a.clone();
    let (ka, kb) = (&a.key, &b.key);
    d.key.position = lv(ka.position, kb.position);
    d.key.radius = l(ka.radius, kb.radius);
    d.key.strength = l(ka.strength, kb.strength);
    d.key.axes = lv(ka.axes, kb.axes);
    let qa = DQuat::from_mat3(&euler_xyz_degrees(ka.rotation));
    let qb = DQuat::from_mat3(&euler_xyz_degrees(kb.rotation));
    d.key.rotation = if ka.rotation == kb.rotation {
        ka.rotation
    } else {
        degrees_from_rotation(DMat3::from_quat(qa.slerp(qb, s)))
    };
    let length = l(ka.half_length(), kb.half_length()) * 2.0;
    d.key.shape = if length > 0.0 { KeyShape::Segment { length } } else { KeyShape::Point };
    if !a.rest {
        d.key.fhc = if ka.fhc == kb.fhc { ka.fhc.clone() } else { FhcMap::blend(&ka.fhc, &kb.fhc, s) };
    }
    d.uses_time = a.uses_time || b.uses_time;
    if d.key.name.is_none() {
        d.key.name.clone_from(&kb.name);
    }
    if s >= 0.5 {
        d.texture.clone_from(&b.texture);
    }
    Ok(d)
}

/// Apply a texture morph at progress `s` to the library `defs`: the texture named
/// `spec.texture` becomes the in-between of its definition and `spec.to`.
///
/// When the two trees have the same shape (see [`lerp_defs`]: the same node types,
/// discrete choices and list lengths, after inlining names), their *features* are
/// interpolated — every number, colour, direction and scale, `v = (1 − s)·v₁ + s·v₂`, the
/// paper's `((n − i)·v₁ + i·v₂)/n` at frame `i` of `n`. Otherwise the two are cross-faded: a
/// `mix` node with weight `s`.
pub fn morph_texture(
    defs: &mut BTreeMap<String, TextureDef>,
    spec: &TextureMorphSpec,
    s: f64,
) -> Result<(), TextureError> {
    if s <= 0.0 {
        return Ok(());
    }
    let from = defs.get(&spec.texture).cloned().expect("checked at parse: the texture exists");
    let from = inline_names(&from, defs, "")?;
    let to = match &spec.to {
        TextureRef::Name(n) => {
            inline_names(defs.get(n).expect("checked at parse: the target texture exists"), defs, "")?
        }
        TextureRef::Inline(d) => inline_names(d, defs, "")?,
        TextureRef::Constant(c) => TextureDef::Constant(crate::texture::ConstantDef { value: *c }),
    };
    let out = if s >= 1.0 {
        to
    } else {
        lerp_defs(&from, &to, s).unwrap_or_else(|| {
            TextureDef::Mix(MixDef {
                a: TextureRef::inline(from),
                b: TextureRef::inline(to),
                by: TextureRef::Constant(s),
            })
        })
    };
    defs.insert(spec.texture.clone(), out);
    Ok(())
}
