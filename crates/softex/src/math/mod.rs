//! Layer 0: small mathematical and naming tools every other layer may use.
//!
//! [`Aabb`] boxes, integer hashing ([`hash`]) and the one "did you mean" rule ([`suggest`]).

mod aabb;
pub(crate) mod hash;
pub(crate) mod suggest;

pub use aabb::Aabb;
