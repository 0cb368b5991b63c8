//! The evaluation memo: a shared node (one referenced more than once, e.g. `mix` with
//! `a = b = "t"`) is evaluated once per point, not once per reference.
//!
//! Without it a chain of nodes that each use the previous one twice costs `2^depth` evaluations
//! per point (depth 20: a million). Every evaluation is a pure function of the node, the query
//! (colour, scalar, gradient, filtered or not), the point and the footprint, so a value computed
//! once can be handed back for the same inputs, bit for bit what evaluating again would give:
//! images do not change, only the time. The memo is a small direct-mapped table per thread
//! (each slot keyed by library, node, query and the inputs' bits); a miss or a collision just
//! evaluates. The compiler bounds what the memo cannot help with (`compile.rs`:
//! [`MAX_TEXTURE_COST`](super::MAX_TEXTURE_COST)).

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec3;

use super::filter::Footprint;

/// Which evaluation a memo slot holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Query {
    Color,
    Scalar,
    Gradient,
    ColorFiltered,
    ScalarFiltered,
    GradientFiltered,
}

/// Slots per thread (a power of two). Slot of a (node, query): `(node · 8 + query) mod SLOTS`,
/// so that the nodes of one library up to `SLOTS / 8` never collide.
const SLOTS: usize = 2048;

#[derive(Clone, Copy)]
struct Slot {
    /// The library's `uid` (0: empty slot; libraries' uids start at 1).
    lib: u64,
    /// `node · 8 + query`.
    key: u64,
    /// The point's bits, then the footprint's (zero without one).
    input: [u64; 9],
    out: [f64; 4],
}

const EMPTY: Slot = Slot { lib: 0, key: 0, input: [0; 9], out: [0.0; 4] };

thread_local! {
    static TABLE: RefCell<Vec<Slot>> = const { RefCell::new(Vec::new()) };
}

/// A fresh library identity for the memo.
pub(super) fn next_uid() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

fn bits(p: DVec3, fp: Option<&Footprint>) -> [u64; 9] {
    let (du, dv) = fp.map_or((DVec3::ZERO, DVec3::ZERO), |f| (f.du, f.dv));
    [p.x, p.y, p.z, du.x, du.y, du.z, dv.x, dv.y, dv.z].map(f64::to_bits)
}

/// The value of query `q` of node `node` of library `lib` at `p` (and `fp`): from the memo if
/// this thread computed it last for the same inputs, else `eval()` (remembered).
#[inline]
pub(super) fn cached(
    lib: u64,
    node: usize,
    q: Query,
    p: DVec3,
    fp: Option<&Footprint>,
    eval: impl FnOnce() -> [f64; 4],
) -> [f64; 4] {
    if lib == 0 {
        return eval();
    }
    let key = node as u64 * 8 + q as u64;
    let slot = (key as usize) & (SLOTS - 1);
    let input = bits(p, fp);
    let hit = TABLE.try_with(|t| {
        let t = t.borrow();
        t.get(slot).filter(|s| s.lib == lib && s.key == key && s.input == input).map(|s| s.out)
    });
    if let Ok(Some(out)) = hit {
        return out;
    }
    // Not borrowed while evaluating: the children go through the memo too.
    let out = eval();
    let _ = TABLE.try_with(|t| {
        let mut t = t.borrow_mut();
        if t.is_empty() {
            t.resize(SLOTS, EMPTY);
        }
        t[slot] = Slot { lib, key, input, out };
    });
    out
}
