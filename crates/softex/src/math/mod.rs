//! Layer 0: small mathematical and naming tools every other layer may use.
//!
//! [`Aabb`] boxes, integer hashing ([`hash`]), the one "did you mean" rule ([`suggest`]) and
//! bounded echoes of user text in messages ([`text`]).

mod aabb;
pub(crate) mod hash;
pub(crate) mod suggest;
pub(crate) mod text;

pub use aabb::Aabb;
