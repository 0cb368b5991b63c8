//! Tracks: one property of the scene as a function of time.

use glam::{DMat3, DQuat, DVec3};

use super::path::DocPath;
use crate::model::{degrees_from_rotation, euler_xyz_degrees};
use crate::spec::anim::{Interpolation, Keyframe, TrackSpec, TrackValue};

/// How a track computes its value.
#[derive(Debug, Clone)]
enum Motion {
    /// Keyframes joined by an interpolation.
    Keys { keys: Vec<Keyframe>, interpolation: Interpolation },
    /// `base + velocity·(t − start)`, clamped to `[start, end]`.
    Velocity(TrackValue),
    /// `center + Rot(axis, 2π(t − start)/period)·(base − center)`.
    Orbit { center: DVec3, axis: DVec3, period: f64 },
}

/// A compiled track: a resolved target and its motion.
#[derive(Debug, Clone)]
pub struct Track {
    /// Where it writes in the scene document.
    pub target: DocPath,
    /// Whether the target is a rotation (three Euler angles in degrees): slerped.
    pub rotation: bool,
    motion: Motion,
    start: f64,
    end: f64,
}

impl Track {
    /// Check a spec against its resolved target. `base` is the document's value there (if
    /// written). Errors name the offending field of the track (`keys`, `velocity`, ...).
    pub fn compile(
        spec: &TrackSpec,
        target: DocPath,
        base: Option<&TrackValue>,
    ) -> Result<Track, (String, String)> {
        let err = |field: &str, m: String| Err((field.to_string(), m));
        let rotation = target.last_field() == Some("rotation");
        let start = spec.start.map_or(0.0, |s| s.0);
        let end = spec.end.map_or(f64::INFINITY, |e| e.0);
        if end < start {
            return err("end", format!("`end` ({end}) is before `start` ({start})"));
        }
        let motion = match (&spec.keys, &spec.velocity, &spec.orbit) {
            (Some(keys), None, None) => {
                if spec.start.is_some() || spec.end.is_some() {
                    return err(
                        "start",
                        "`start` and `end` are for `velocity` and `orbit`; keyframes carry their own times"
                            .into(),
                    );
                }
                let Some(first) = keys.first() else {
                    return err("keys", "a track needs at least one keyframe [time, value]".into());
                };
                for (i, w) in keys.windows(2).enumerate() {
                    if w[1].time <= w[0].time {
                        return err(
                            &format!("keys[{}]", i + 1),
                            format!("keyframe times must increase: {} follows {}", w[1].time, w[0].time),
                        );
                    }
                }
                for (i, k) in keys.iter().enumerate() {
                    let same = match (&k.value, &first.value) {
                        (TrackValue::Number(_), TrackValue::Number(_)) => true,
                        (TrackValue::Array(a), TrackValue::Array(b)) => a.len() == b.len(),
                        _ => false,
                    };
                    if !same {
                        return err(
                            &format!("keys[{i}]"),
                            format!(
                                "every keyframe must be the same kind of value: keys[0] is {}, keys[{i}] is {}",
                                first.value.describe(),
                                k.value.describe()
                            ),
                        );
                    }
                }
                if let Some(b) = base {
                    compatible("keys", &first.value, b)?;
                }
                if rotation {
                    if first.value.components().len() != 3 {
                        return err("keys", "a rotation is three angles in degrees, [x, y, z]".into());
                    }
                    if spec.interpolation == Interpolation::CatmullRom {
                        return err(
                            "interpolation",
                            "rotations are slerped: use \"step\", \"linear\" or \"smooth\" (add keys for a curved path)"
                                .into(),
                        );
                    }
                }
                Motion::Keys { keys: keys.clone(), interpolation: spec.interpolation }
            }
            (None, Some(v), None) => {
                let Some(b) = base else {
                    return err(
                        "velocity",
                        format!("`{target}` is not written in the scene; give it a starting value there (velocity adds to it)"),
                    );
                };
                compatible("velocity", v, b)?;
                Motion::Velocity(v.clone())
            }
            (None, None, Some(o)) => {
                match base {
                    Some(b) if b.components().len() == 3 && !rotation => {}
                    Some(_) => {
                        return err(
                            "orbit",
                            format!("`orbit` moves a position [x, y, z]; `{target}` is not one"),
                        )
                    }
                    None => {
                        return err(
                            "orbit",
                            format!(
                                "`{target}` is not written in the scene; give it a starting position there"
                            ),
                        )
                    }
                }
                let axis = o.axis.0;
                if axis.length_squared() == 0.0 {
                    return err("orbit.axis", "the axis must not be [0, 0, 0]".into());
                }
                Motion::Orbit { center: o.center.0, axis: axis.normalize(), period: o.period.0 }
            }
            (None, None, None) => {
                return err("", "a track needs one of `keys` (keyframes), `velocity` or `orbit`".into())
            }
            _ => return err("", "give only one of `keys`, `velocity` and `orbit`".into()),
        };
        if spec.interpolation != Interpolation::Linear && !matches!(motion, Motion::Keys { .. }) {
            return err("interpolation", "`interpolation` is for keyframes".into());
        }
        Ok(Track { target, rotation, motion, start, end })
    }

    /// The times at which something changes abruptly or that are worth checking (keyframes,
    /// start, end).
    #[must_use]
    pub fn key_times(&self) -> Vec<f64> {
        match &self.motion {
            Motion::Keys { keys, .. } => keys.iter().map(|k| k.time).collect(),
            _ => [self.start, self.end].into_iter().filter(|t| t.is_finite()).collect(),
        }
    }

    /// The value at time `t`; `base` is the document's current value at the target.
    #[must_use]
    pub fn value_at(&self, t: f64, base: Option<&TrackValue>) -> TrackValue {
        match &self.motion {
            Motion::Keys { keys, interpolation } => keyframed(keys, *interpolation, self.rotation, t),
            Motion::Velocity(v) => {
                let b = base.expect("checked at compile: velocity tracks have a base");
                let dt = t.clamp(self.start, self.end) - self.start;
                let c = b.components().iter().zip(v.components()).map(|(b, v)| b + v * dt).collect();
                b.with_components(c)
            }
            Motion::Orbit { center, axis, period } => {
                let b = base.expect("checked at compile: orbit tracks have a base");
                let p = DVec3::from_slice(b.components());
                let dt = t.clamp(self.start, self.end) - self.start;
                let q = DQuat::from_axis_angle(*axis, std::f64::consts::TAU * dt / period);
                let moved = *center + q * (p - *center);
                b.with_components(moved.to_array().to_vec())
            }
        }
    }
}

/// The same kind of value as the document holds (a number for a number, the same length for
/// an array).
fn compatible(field: &str, v: &TrackValue, base: &TrackValue) -> Result<(), (String, String)> {
    let ok = match (v, base) {
        (TrackValue::Number(_), TrackValue::Number(_)) => true,
        (TrackValue::Array(a), TrackValue::Array(b)) => a.len() == b.len(),
        _ => false,
    };
    if ok {
        Ok(())
    } else {
        Err((
            field.into(),
            format!("the scene has {} there, the track gives {}", base.describe(), v.describe()),
        ))
    }
}

fn keyframed(keys: &[Keyframe], interpolation: Interpolation, rotation: bool, t: f64) -> TrackValue {
    let first = &keys[0];
    let last = &keys[keys.len() - 1];
    if keys.len() == 1 || t <= first.time {
        return first.value.clone();
    }
    if t >= last.time {
        return last.value.clone();
    }
    // The segment [i, i + 1] holding t.
    let i = keys.partition_point(|k| k.time <= t) - 1;
    let (a, b) = (&keys[i], &keys[i + 1]);
    let u = (t - a.time) / (b.time - a.time);
    let s = match interpolation {
        Interpolation::Step => return a.value.clone(),
        Interpolation::Linear | Interpolation::CatmullRom => u,
        Interpolation::Smooth => u * u * (3.0 - 2.0 * u),
    };
    if rotation {
        let qa = DQuat::from_mat3(&euler_xyz_degrees(DVec3::from_slice(a.value.components())));
        let qb = DQuat::from_mat3(&euler_xyz_degrees(DVec3::from_slice(b.value.components())));
        let q = qa.slerp(qb, s);
        return a.value.with_components(degrees_from_rotation(DMat3::from_quat(q)).to_array().to_vec());
    }
    let (pa, pb) = (a.value.components(), b.value.components());
    let c: Vec<f64> = if interpolation == Interpolation::CatmullRom {
        // Cubic Hermite with finite-difference tangents (non-uniform Catmull–Rom).
        let h = b.time - a.time;
        let tangent = |k: usize, j: usize| -> f64 {
            let (lo, hi) = (k.saturating_sub(1), (k + 1).min(keys.len() - 1));
            let (vl, vh) = (keys[lo].value.components()[j], keys[hi].value.components()[j]);
            (vh - vl) / (keys[hi].time - keys[lo].time)
        };
        let (h00, h10, h01, h11) = (
            2.0 * u.powi(3) - 3.0 * u * u + 1.0,
            u.powi(3) - 2.0 * u * u + u,
            -2.0 * u.powi(3) + 3.0 * u * u,
            u.powi(3) - u * u,
        );
        (0..pa.len())
            .map(|j| h00 * pa[j] + h10 * h * tangent(i, j) + h01 * pb[j] + h11 * h * tangent(i + 1, j))
            .collect()
    } else {
        pa.iter().zip(pb).map(|(x, y)| x + s * (y - x)).collect()
    };
    a.value.with_components(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kf(time: f64, v: &[f64]) -> Keyframe {
        Keyframe { time, value: TrackValue::Array(v.to_vec()) }
    }

    #[test]
    fn interpolations_hit_their_keys_and_hold_outside() {
        let keys = vec![kf(0.0, &[0.0]), kf(1.0, &[1.0]), kf(3.0, &[5.0])];
        for interp in
            [Interpolation::Step, Interpolation::Linear, Interpolation::Smooth, Interpolation::CatmullRom]
        {
            for k in &keys {
                assert_eq!(keyframed(&keys, interp, false, k.time), k.value, "{interp:?}");
            }
            assert_eq!(keyframed(&keys, interp, false, -1.0).components(), &[0.0]);
            assert_eq!(keyframed(&keys, interp, false, 9.0).components(), &[5.0]);
        }
        assert_eq!(keyframed(&keys, Interpolation::Linear, false, 2.0).components(), &[3.0]);
        assert_eq!(keyframed(&keys, Interpolation::Step, false, 2.9).components(), &[1.0]);
        assert_eq!(keyframed(&keys, Interpolation::Smooth, false, 0.5).components(), &[0.5]);
        // Catmull–Rom is C¹ at an inner key: one-sided slopes agree.
        let f = |t: f64| keyframed(&keys, Interpolation::CatmullRom, false, t).components()[0];
        let e = 1e-6;
        let (left, right) = ((f(1.0) - f(1.0 - e)) / e, (f(1.0 + e) - f(1.0)) / e);
        assert!((left - right).abs() < 1e-4, "{left} vs {right}");
        assert!((left - 5.0 / 3.0).abs() < 1e-4, "tangent (5 − 0)/(3 − 0) = {left}");
    }

    #[test]
    fn rotations_slerp_along_the_shortest_arc() {
        let keys = vec![kf(0.0, &[0.0, 0.0, 0.0]), kf(1.0, &[0.0, 90.0, 0.0])];
        let mid = keyframed(&keys, Interpolation::Linear, true, 0.5);
        let m = euler_xyz_degrees(DVec3::from_slice(mid.components()));
        let want = DMat3::from_rotation_y(std::f64::consts::FRAC_PI_4);
        assert!((m.x_axis - want.x_axis).length() < 1e-12 && (m.z_axis - want.z_axis).length() < 1e-12);
        // Two axes at once: the midpoint is the half rotation, not the Euler average.
        let keys = vec![kf(0.0, &[0.0, 0.0, 0.0]), kf(1.0, &[90.0, 0.0, 90.0])];
        let end = euler_xyz_degrees(DVec3::new(90.0, 0.0, 90.0));
        let half = DQuat::from_mat3(&end).slerp(DQuat::IDENTITY, 0.5);
        let got = euler_xyz_degrees(DVec3::from_slice(
            keyframed(&keys, Interpolation::Linear, true, 0.5).components(),
        ));
        assert!((DQuat::from_mat3(&got).dot(half)).abs() > 1.0 - 1e-12);
    }
}
