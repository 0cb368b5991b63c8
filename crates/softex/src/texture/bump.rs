//! Bump mapping: perturbed normals from scalar textures of `<f,h,c>`.
//!
//! Both forms take the unit surface normal `n` and the Jacobian `J = ∂<f,h,c>/∂P` of the
//! texture coordinates with respect to world position, as a glam matrix acting on world
//! displacements: `J · dP = d<f,h,c>`, so `J.row(0)` is `∇f`, `J.row(1)` is `∇h` and
//! `J.row(2)` is `∇c` (world-space gradients). For the identity map `<f,h,c> = P`, `J = I`.

use glam::{DMat3, DVec3};

use super::library::{TextureId, TextureLibrary};

/// Blinn's (1978) bump mapping: `n' = normalize(n − strength · (g − (g·n) n))` with
/// `g = Jᵀ ∇h`, the world-space gradient of the height texture `h` (`grad_fhc` is its gradient
/// in `<f,h,c>` space), projected onto the tangent plane.
///
/// A height rising along a tangent direction tilts the normal away from that direction: on a
/// plane with `J = I` and `h = k·f`, the normal leans towards −f by `atan(strength · k)`.
/// Returns `n` itself (bit for bit) where the texture is flat or `strength` is 0, and `n` if the
/// result is not a finite non-zero vector.
#[must_use]
pub fn blinn(n: DVec3, jacobian: DMat3, grad_fhc: DVec3, strength: f64) -> DVec3 {
    let g = jacobian.transpose() * grad_fhc;
    let tangential = g - g.dot(n) * n;
    if strength == 0.0 || tangential == DVec3::ZERO {
        return n;
    }
    (n - strength * tangential).try_normalize().unwrap_or(n)
}

/// The tangent frame `(u, v)` of the angular form: `u` is the direction of increasing `f` in
/// the tangent plane (`∇f = J.row(0)` projected onto it and normalised; if that vanishes, `∇h`'s;
/// if that vanishes too, any unit vector perpendicular to `n`), and `v = n × u`. For `J = I`
/// and `n = +z`: `u = +f`, `v = +h`.
#[must_use]
pub fn tangent_frame(n: DVec3, jacobian: DMat3) -> (DVec3, DVec3) {
    let project = |g: DVec3| {
        let t = g - g.dot(n) * n;
        // Ignore a gradient that is numerically normal to the surface.
        (t.length_squared() > 1e-20 * g.length_squared().max(f64::MIN_POSITIVE)).then(|| t.normalize())
    };
    let u = project(jacobian.row(0))
        .or_else(|| project(jacobian.row(1)))
        .unwrap_or_else(|| n.any_orthonormal_vector());
    (u, n.cross(u))
}

/// The paper's angular form: the normal is tilted by `alpha` (radians) in the `u` direction and
/// by `beta` in the `v` direction of [`tangent_frame`]:
/// `n' = normalize(cos α cos β · n − sin α cos β · u − cos α sin β · v)`.
///
/// `α` is the slope angle of the virtual surface along `u`: positive α means the surface rises
/// along `u`, so the normal leans back towards −u (the same sense as [`blinn`]; a height
/// `h = k·f` with strength 1 gives the same normal as `α = atan(k)`). With `β = 0`, `n'` makes
/// the angle exactly `α` with `n`. In-betweening two bump textures interpolates α and β (the
/// paper's `α = ((n − i)·A₁ + i·A₂) / n`), not normals.
#[must_use]
pub fn angular(n: DVec3, jacobian: DMat3, alpha: f64, beta: f64) -> DVec3 {
    if alpha == 0.0 && beta == 0.0 {
        return n;
    }
    let (u, v) = tangent_frame(n, jacobian);
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    (ca * cb * n - sa * cb * u - ca * sb * v).try_normalize().unwrap_or(n)
}

impl TextureLibrary {
    /// [`blinn`] with the height texture `height` at `fhc` (its [`scalar_gradient`]).
    ///
    /// [`scalar_gradient`]: TextureLibrary::scalar_gradient
    #[must_use]
    pub fn bump_blinn(
        &self,
        height: TextureId,
        fhc: DVec3,
        n: DVec3,
        jacobian: DMat3,
        strength: f64,
    ) -> DVec3 {
        let (_, g) = self.scalar_gradient(height, fhc);
        blinn(n, jacobian, g, strength)
    }

    /// [`angular`] with `α = strength · A(fhc)` and `β = strength · B(fhc)`, the scalars of
    /// textures `alpha` and `beta` (radians).
    #[must_use]
    pub fn bump_angular(
        &self,
        alpha: TextureId,
        beta: TextureId,
        fhc: DVec3,
        n: DVec3,
        jacobian: DMat3,
        strength: f64,
    ) -> DVec3 {
        angular(n, jacobian, strength * self.scalar(alpha, fhc), strength * self.scalar(beta, fhc))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_for_a_skewed_jacobian() {
        let n = DVec3::new(0.3, -0.2, 0.9).normalize();
        let j = DMat3::from_cols(
            DVec3::new(1.0, 0.4, 0.0),
            DVec3::new(0.2, 2.0, -0.3),
            DVec3::new(0.0, 0.1, 0.7),
        );
        let (u, v) = tangent_frame(n, j);
        assert!(u.dot(n).abs() < 1e-12 && v.dot(n).abs() < 1e-12 && u.dot(v).abs() < 1e-12);
        assert!((u.length() - 1.0).abs() < 1e-12 && (v.length() - 1.0).abs() < 1e-12);
        // u points where f increases.
        assert!(j.row(0).dot(u) > 0.0);
    }

    #[test]
    fn degenerate_gradient_falls_back() {
        // f varies only along the normal: u comes from h.
        let j =
            DMat3::from_cols(DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 0.0, 0.0));
        let (u, _) = tangent_frame(DVec3::Z, j);
        assert!((u - DVec3::Y).length() < 1e-12, "{u}");
        let (u, _) = tangent_frame(DVec3::Z, DMat3::ZERO);
        assert!(u.dot(DVec3::Z).abs() < 1e-12 && (u.length() - 1.0).abs() < 1e-12);
    }
}
