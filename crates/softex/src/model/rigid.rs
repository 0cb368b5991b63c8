//! Rigid bodies of keys (a scene's `[[group]]`s) and the poses that define rest-pose texture
//! spaces.

use std::collections::HashMap;

use glam::{DMat3, DVec3};

use super::key::{euler_xyz_degrees, Key, TextureFrame};

/// Keys moved as one rigid body: `P' = pivot + translation + R·(P − pivot)`, the body rotation
/// `R` composed after each key's own.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidGroup {
    /// Names of the member keys; `None`: every key. Names no key has are skipped (a morph's
    /// keys exist only at some times).
    pub keys: Option<Vec<String>>,
    /// The point the body turns about.
    pub pivot: DVec3,
    /// Degrees about X, then Y, then Z (`Rz·Ry·Rx`), about the pivot.
    pub rotation: DVec3,
    /// Added after the rotation.
    pub translation: DVec3,
    /// Which frame the members' texture spaces read: [`TextureFrame::Key`] turns them with
    /// the body, [`TextureFrame::Unrotated`] keeps their orientation.
    pub texture_frame: TextureFrame,
}

/// A key named by two groups.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("key `{key}` is already in group[{other}]; a key belongs to at most one group")]
pub struct GroupConflict {
    /// The group that named the key second.
    pub group: usize,
    /// The group that named it first.
    pub other: usize,
    /// The key ([`Key::id`]).
    pub key: String,
}

/// Move the keys of each group as one rigid body (see [`RigidGroup`]).
pub fn apply_groups(keys: &mut [Key], groups: &[RigidGroup]) -> Result<(), GroupConflict> {
    let mut owner: Vec<Option<usize>> = vec![None; keys.len()];
    for (gi, g) in groups.iter().enumerate() {
        let members: Vec<usize> = match &g.keys {
            None => (0..keys.len()).collect(),
            Some(names) => names
                .iter()
                .filter_map(|n| keys.iter().position(|k| k.name.as_deref() == Some(n.as_str())))
                .collect(),
        };
        let r = euler_xyz_degrees(g.rotation);
        for i in members {
            if let Some(other) = owner[i] {
                return Err(GroupConflict { group: gi, other, key: keys[i].id(i) });
            }
            owner[i] = Some(gi);
            let k = &mut keys[i];
            k.position = g.pivot + g.translation + r * (k.position - g.pivot);
            k.body = r;
            k.texture_frame = g.texture_frame;
        }
    }
    Ok(())
}

/// Where each key is at the rest time: `(position, world_from_texture)`, by [`Key::id`].
pub type RestPoses = HashMap<String, (DVec3, DMat3)>;

/// The rest poses of `keys` ([`RestPoses`]).
#[must_use]
pub fn rest_poses(keys: &[Key]) -> RestPoses {
    keys.iter().enumerate().map(|(i, k)| (k.id(i), (k.position, k.world_from_texture()))).collect()
}
