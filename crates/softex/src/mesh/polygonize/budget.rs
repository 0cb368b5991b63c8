//! `Budget`: the caps on sampled lattice cells and on triangles at one cell size, and the one
//! place the `TooMany*` errors are built.

use glam::DVec3;

use super::{PolygonizeError, PolygonizeOptions, B};

/// Lattice cells in a brick.
const BRICK_CELLS: u64 = (B * B * B) as u64;

/// Most bound-search candidates sampled between two checks of the caps and the cancel flag
/// (some 4 M cells, a few tens of milliseconds).
const SEARCH_CHUNK: usize = 1024;

/// The caps on sampled lattice cells and on triangles ([`PolygonizeOptions::max_cells`],
/// [`PolygonizeOptions::max_triangles`]) at one cell size, and the errors past them.
#[derive(Debug, Clone, Copy)]
pub(super) struct Budget {
    cell: f64,
    max_cells: u64,
    max_triangles: u64,
}

impl Budget {
    /// The caps of `opts` at cell size `cell`.
    pub(super) fn new(opts: &PolygonizeOptions, cell: f64) -> Budget {
        Budget { cell, max_cells: opts.max_cells, max_triangles: opts.max_triangles }
    }

    fn too_many_cells(&self, estimate: u64) -> PolygonizeError {
        PolygonizeError::TooManyCells { cell: self.cell, limit: self.max_cells, estimate }
    }

    fn too_many_triangles(&self, estimate: u64) -> PolygonizeError {
        PolygonizeError::TooManyTriangles { cell: self.cell, limit: self.max_triangles, estimate }
    }

    /// A lattice axis of `cells` cells (in a clip box of `size`) is past what any cap allows
    /// (more than 2^24 cells).
    pub(super) fn check_axis(&self, cells: f64, size: DVec3) -> Result<(), PolygonizeError> {
        if cells > (1u64 << 24) as f64 {
            let h = self.cell;
            let estimate = (size.x / h) * (size.y / h) * (size.z / h);
            return Err(self.too_many_cells(estimate.min(u64::MAX as f64) as u64));
        }
        Ok(())
    }

    /// Past the cell cap after `visited` cells, with `pending` bricks still to do.
    pub(super) fn check_cells(&self, visited: u64, pending: usize) -> Result<(), PolygonizeError> {
        if visited > self.max_cells {
            return Err(self.too_many_cells(visited + pending as u64 * BRICK_CELLS));
        }
        Ok(())
    }

    /// Past the triangle cap with `tris` triangles in `bricks` bricks, `pending` still to do
    /// (the estimate extrapolates the mean per brick).
    pub(super) fn check_triangles(
        &self,
        tris: u64,
        bricks: usize,
        pending: usize,
    ) -> Result<(), PolygonizeError> {
        if tris > self.max_triangles {
            let per = tris as f64 / bricks.max(1) as f64;
            return Err(self.too_many_triangles((per * (bricks + pending) as f64) as u64));
        }
        Ok(())
    }

    /// More vertices than `u32` indices can number (`triangles` in the mesh).
    pub(super) fn check_vertices(&self, vertices: usize, triangles: usize) -> Result<(), PolygonizeError> {
        if vertices > u32::MAX as usize {
            return Err(self.too_many_triangles(triangles as u64));
        }
        Ok(())
    }

    /// How many bound-search candidates to sample before the caps are checked again, after
    /// `visited` cells: each samples at most a brick, so a chunk passes the cell cap by at most
    /// one brick; at most [`SEARCH_CHUNK`], so that the cancel flag is seen often.
    pub(super) fn search_chunk(&self, visited: u64) -> usize {
        let room = self.max_cells.saturating_sub(visited) / BRICK_CELLS + 1;
        room.min(SEARCH_CHUNK as u64) as usize
    }

    /// How many of `pending` bricks the next wave may take: what the cell cap still allows
    /// after `visited` cells (an error if nothing), and the triangle cap after `tris`
    /// triangles at `densest` triangles a brick.
    pub(super) fn wave(
        &self,
        visited: u64,
        tris: u64,
        densest: u64,
        pending: usize,
    ) -> Result<usize, PolygonizeError> {
        let room = self.max_cells.saturating_sub(visited) / BRICK_CELLS;
        if room == 0 {
            return Err(self.too_many_cells(visited + pending as u64 * BRICK_CELLS));
        }
        let tri_room = self.max_triangles.saturating_sub(tris) / densest + 1;
        Ok((room.min(tri_room) as usize).min(pending))
    }
}
