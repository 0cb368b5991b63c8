//! Layer 0: small mathematical and naming tools every other layer may use.
//!
//! [`Aabb`] boxes, integer hashing ([`hash`]), the one "did you mean" rule ([`suggest`]) and
//! bounded echoes of user text in messages ([`text`]), and a [`floor`] that the compiler inlines.

mod aabb;
pub(crate) mod hash;
pub(crate) mod suggest;
pub(crate) mod text;

pub use aabb::Aabb;

/// `x.floor()`, bit for bit (signed zeros, infinities and NaN included), without the library
/// call: on the baseline x86-64 target `f64::floor` is a call into libm (no SSE4.1 `roundsd`),
/// and the texture nodes take several floors per evaluation (noise: six).
#[inline(always)]
#[must_use]
pub(crate) fn floor(x: f64) -> f64 {
    // Every f64 of magnitude 2⁵² or more is an integer (or not finite): its own floor.
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = (x as i64) as f64;
        if t > x {
            t - 1.0
        } else if t == x {
            // Keeps −0.0 (and an integer) as it is.
            x
        } else {
            t
        }
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn floor_is_std_floor_bit_for_bit() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let special = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            0.999_999_999_999_999_9,
            -1e-300,
            1e-300,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            -4_503_599_627_370_497.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            9.2e18,
            -9.3e18,
        ];
        let random = (0..200_000).map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            // Random bit patterns (every exponent), and values of ordinary size.
            if i % 2 == 0 {
                f64::from_bits(s)
            } else {
                (s >> 11) as f64 / (1u64 << 53) as f64 * 2000.0 - 1000.0
            }
        });
        for x in special.into_iter().chain(random) {
            let (a, b) = (super::floor(x), x.floor());
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()), "{x:e}: {a:e} vs {b:e}");
        }
    }
}
