//! A uniform-grid spatial index over the keys' supports.
//!
//! Each cell lists (in ascending key order, so sums are deterministic) the keys whose support
//! box overlaps it. A point query reads one cell, so its cost depends on how many supports
//! overlap there, not on the total key count.

use glam::DVec3;

use crate::math::Aabb;

/// Upper bound on the number of cells, whatever the key layout.
const MAX_CELLS: usize = 1 << 22;

/// Uniform grid of cells listing the keys whose support box overlaps each cell (CSR layout).
#[derive(Debug, Clone)]
pub struct KeyIndex {
    origin: DVec3,
    inv_cell: f64,
    dims: [usize; 3],
    /// `starts[c]..starts[c + 1]` is cell `c`'s range in `items`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl KeyIndex {
    /// Build from the support boxes, one per key (index = key number).
    #[must_use]
    pub fn new(boxes: &[Aabb]) -> KeyIndex {
        KeyIndex::from_boxes(boxes.len(), |i| boxes[i])
    }

    /// [`KeyIndex::new`] over `count` boxes given by `bx(key)`, without a slice of them.
    pub(crate) fn from_boxes(count: usize, bx: impl Fn(usize) -> Aabb) -> KeyIndex {
        let boxes = (0..count).map(&bx);
        let bounds = boxes.clone().fold(Aabb::EMPTY, |b, k| b.union(&k));
        if count == 0 || bounds.is_empty() {
            return KeyIndex {
                origin: DVec3::ZERO,
                inv_cell: 1.0,
                dims: [0; 3],
                starts: vec![0],
                items: Vec::new(),
            };
        }
        // A third of the median support diameter: a query then tests only a few keys more
        // than actually contain it, while each key is listed in about 3³–4³ cells.
        let mut diam: Vec<f64> = boxes.clone().map(|b| b.size().max_element()).collect();
        diam.sort_by(f64::total_cmp);
        let mut cell = (diam[diam.len() / 2] / 3.0).max(bounds.size().max_element() * 1e-6);
        let limit = (32 * count + 4096).min(MAX_CELLS);
        let dims_for = |cell: f64| -> [usize; 3] {
            let s = bounds.size() / cell;
            [0, 1, 2].map(|a| (s[a].ceil() as usize).max(1))
        };
        let mut dims = dims_for(cell);
        while dims.iter().product::<usize>() > limit {
            cell *= 1.25;
            dims = dims_for(cell);
        }
        let inv_cell = 1.0 / cell;
        let origin = bounds.min;
        let range = |b: &Aabb| -> [std::ops::RangeInclusive<usize>; 3] {
            [0, 1, 2].map(|a| {
                let lo = ((b.min[a] - origin[a]) * inv_cell).floor().max(0.0) as usize;
                let hi = ((b.max[a] - origin[a]) * inv_cell).floor().max(0.0) as usize;
                lo.min(dims[a] - 1)..=hi.min(dims[a] - 1)
            })
        };
        let ncells = dims.iter().product::<usize>();
        let mut counts = vec![0u32; ncells + 1];
        for b in boxes.clone() {
            let [rx, ry, rz] = range(&b);
            for k in rz {
                for j in ry.clone() {
                    for i in rx.clone() {
                        counts[i + dims[0] * (j + dims[1] * k)] += 1;
                    }
                }
            }
        }
        let mut starts = Vec::with_capacity(ncells + 1);
        let mut total = 0u32;
        for c in &counts[..ncells] {
            starts.push(total);
            total += c;
        }
        starts.push(total);
        let mut fill = starts.clone();
        let mut items = vec![0u32; total as usize];
        for (key, b) in boxes.enumerate() {
            let [rx, ry, rz] = range(&b);
            for k in rz {
                for j in ry.clone() {
                    for i in rx.clone() {
                        let c = i + dims[0] * (j + dims[1] * k);
                        items[fill[c] as usize] = key as u32;
                        fill[c] += 1;
                    }
                }
            }
        }
        KeyIndex { origin, inv_cell, dims, starts, items }
    }

    /// The keys whose support box may contain `p`, in ascending order.
    #[inline]
    #[must_use]
    pub fn candidates(&self, p: DVec3) -> &[u32] {
        let g = (p - self.origin) * self.inv_cell;
        // The comparisons are false for NaN, so a NaN point finds no key.
        if !(g.x >= 0.0 && g.y >= 0.0 && g.z >= 0.0) {
            return &[];
        }
        let (i, j, k) = (g.x as usize, g.y as usize, g.z as usize);
        // A point exactly on the upper face of the bounds belongs to the last cell.
        let clampd = |v: usize, d: usize, x: f64| {
            if v < d {
                Some(v)
            } else if v == d && x == d as f64 {
                Some(d - 1)
            } else {
                None
            }
        };
        let (Some(i), Some(j), Some(k)) =
            (clampd(i, self.dims[0], g.x), clampd(j, self.dims[1], g.y), clampd(k, self.dims[2], g.z))
        else {
            return &[];
        };
        let c = i + self.dims[0] * (j + self.dims[1] * k);
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    /// Number of cells along x, y, z.
    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Total number of (cell, key) entries.
    #[must_use]
    pub fn entries(&self) -> usize {
        self.items.len()
    }
}
