//! The design surface's parameter grid: where views are fused and thickness is judged.
//!
//! The design mesh is seen from its dominant direction `n` (the area-weighted mean face
//! normal): a plane perpendicular to `n` is divided into square cells, and every cell whose
//! centre lies over a face pointing towards `n` gets that face's point and unit normal (the
//! top-most face if several overlap). This makes the fusion 2.5D: a measured point is
//! binned by its foot on the design along the local normal and keeps one number, its
//! signed distance along that normal. Moulds are heightfield-like (a panel, peaks and
//! valleys); overhangs are not represented (see README, Limitations).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use crate::design::DesignMesh;

/// Most cells a grid may have (about 1 m x 1 m at 0.14 mm); guards against unit mistakes.
const MAX_CELLS: usize = 64_000_000;

/// The fewest cells a grid may have across the design's narrower extent: with fewer, the
/// cells that the outline clips, each counted whole, make up most of the mapped area (an
/// assumption: a practical floor, not a standard). Before, `gfs thickness --cell-mm 1000`
/// mapped a 0.6 m panel as one cell of 1 m².
pub const MIN_CELLS_ACROSS: usize = 4;

/// Errors of building a design grid.
#[derive(Debug, Error)]
pub enum DesignGridError {
    /// The cell size is not a positive finite number.
    #[error("cell size {cell_size_m} m is invalid (expected a finite value > 0)")]
    CellSize {
        /// The value given.
        cell_size_m: f64,
    },
    /// The grid would be too large.
    #[error("a design grid of {cols} x {rows} cells at {cell_size_m} m exceeds {max} cells (is the mesh in metres?)")]
    TooManyCells {
        /// Columns.
        cols: usize,
        /// Rows.
        rows: usize,
        /// The cell size.
        cell_size_m: f64,
        /// The limit.
        max: usize,
    },
    /// The mesh has no dominant direction (a closed solid): it cannot be a 2.5D surface.
    #[error(
        "design mesh has no dominant normal direction (|mean normal| = {ratio:.3} of its area, need >= 0.3): the thickness check needs an open, heightfield-like design surface"
    )]
    NoDominantDirection {
        /// Norm of the area-weighted normal sum divided by the area.
        ratio: f64,
    },
    /// The cells are too coarse to map the part: fewer than [`MIN_CELLS_ACROSS`] across
    /// its narrower extent, each cell counting its whole area.
    #[error(
        "a design grid cell of {cell_size_m} m is too coarse for a design {extent_m:.4} m across (at least {MIN_CELLS_ACROSS} cells across its narrower extent are needed)"
    )]
    TooCoarse {
        /// The cell size.
        cell_size_m: f64,
        /// The design's narrower extent in the grid plane.
        extent_m: f64,
    },
    /// No cell centre lies on the design surface.
    #[error("no cell of {cell_size_m} m lies on the design surface (cell size larger than the mesh?)")]
    NoCells {
        /// The cell size.
        cell_size_m: f64,
    },
}

/// One grid cell on the design: the surface point and unit normal, in the grid frame.
#[derive(Debug, Clone, Copy)]
struct Cell {
    point: Vector3<f64>,
    normal: Vector3<f64>,
    point_base: Point3<f64>,
    triangle: u32,
}

/// The parameter grid of a design mesh.
#[derive(Debug, Clone)]
pub struct DesignGrid {
    base_from_grid: Isometry3<f64>,
    grid_from_base: Isometry3<f64>,
    cell_size_m: f64,
    cols: usize,
    rows: usize,
    cells: Vec<Option<Cell>>,
    /// Surface area per cell, square metres, 0 off the design (compact, for the check).
    areas_m2: Vec<f32>,
    /// Per cell `[point, normal]` in the grid frame as f32, NaN off the design: the
    /// compact copy that binning reads for every observation.
    hot: Vec<[f32; 6]>,
    /// `1 / cell_size_m`.
    inv_cell_m: f64,
}

impl DesignGrid {
    /// Rasterises `mesh` into cells of `cell_size_m` along its dominant direction.
    pub fn new(mesh: &DesignMesh, cell_size_m: f64) -> Result<Self, DesignGridError> {
        if !(cell_size_m.is_finite() && cell_size_m > 0.0) {
            return Err(DesignGridError::CellSize { cell_size_m });
        }
        let weighted: Vector3<f64> = (0..mesh.triangles().len())
            .map(|i| mesh.face_normal(i) * mesh.face_area_m2(i))
            .sum();
        let ratio = weighted.norm() / mesh.area_m2();
        if ratio < 0.3 {
            return Err(DesignGridError::NoDominantDirection { ratio });
        }
        let n = weighted.normalize();
        let x_axis = [Vector3::x(), Vector3::y()]
            .into_iter()
            .map(|a| a - n * a.dot(&n))
            .find(|a| a.norm() > 0.1)
            .unwrap_or_else(Vector3::x)
            .normalize();
        let y_axis = n.cross(&x_axis);
        let rotation = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
            x_axis, y_axis, n,
        ]));
        let rotation_only = Isometry3::from_parts(Translation3::identity(), rotation);
        let up: Vec<usize> = (0..mesh.triangles().len()).filter(|&i| mesh.face_normal(i).dot(&n) > 1e-9).collect();
        let local = |p: &Point3<f64>| rotation_only.inverse_transform_point(p);
        let (mut min, mut max) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
        for &t in &up {
            for &v in &mesh.triangles()[t] {
                let q = local(&mesh.vertices()[v as usize]).coords;
                min = min.inf(&q);
                max = max.sup(&q);
            }
        }
        let extent_m = (max.x - min.x).min(max.y - min.y);
        if extent_m < MIN_CELLS_ACROSS as f64 * cell_size_m {
            return Err(DesignGridError::TooCoarse { cell_size_m, extent_m });
        }
        let cols = (((max.x - min.x) / cell_size_m).ceil() as usize).max(1);
        let rows = (((max.y - min.y) / cell_size_m).ceil() as usize).max(1);
        if cols.saturating_mul(rows) > MAX_CELLS {
            return Err(DesignGridError::TooManyCells { cols, rows, cell_size_m, max: MAX_CELLS });
        }
        let origin = rotation_only * Point3::new(min.x, min.y, 0.0);
        let base_from_grid = Isometry3::from_parts(Translation3::from(origin.coords), rotation);
        let grid_from_base = base_from_grid.inverse();

        let mut cells: Vec<Option<Cell>> = vec![None; cols * rows];
        for &t in &up {
            let [a, b, c] = mesh.triangles()[t].map(|v| grid_from_base * mesh.vertices()[v as usize]);
            let normal = grid_from_base.rotation * mesh.face_normal(t);
            let (lo_u, hi_u) = (a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x));
            let (lo_v, hi_v) = (a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y));
            let span = |lo: f64, hi: f64, count: usize| {
                let first = (lo / cell_size_m - 0.5).ceil().max(0.0) as usize;
                let last = ((hi / cell_size_m - 0.5).floor() + 1.0).clamp(0.0, count as f64) as usize;
                first..last.max(first)
            };
            let area2 = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
            if area2 <= 0.0 {
                continue;
            }
            let tolerance = -1e-9 * area2;
            for r in span(lo_v, hi_v, rows) {
                let v = (r as f64 + 0.5) * cell_size_m;
                for col in span(lo_u, hi_u, cols) {
                    let u = (col as f64 + 0.5) * cell_size_m;
                    let wa = (b.x - u) * (c.y - v) - (c.x - u) * (b.y - v);
                    let wb = (c.x - u) * (a.y - v) - (a.x - u) * (c.y - v);
                    let wc = (a.x - u) * (b.y - v) - (b.x - u) * (a.y - v);
                    if wa < tolerance || wb < tolerance || wc < tolerance {
                        continue;
                    }
                    let h = (wa * a.z + wb * b.z + wc * c.z) / area2;
                    let slot = &mut cells[r * cols + col];
                    if slot.is_none_or(|cell| h > cell.point.z) {
                        *slot = Some(Cell { point: Vector3::new(u, v, h), normal, point_base: Point3::origin(), triangle: t as u32 });
                    }
                }
            }
        }
        if cells.iter().all(Option::is_none) {
            return Err(DesignGridError::NoCells { cell_size_m });
        }
        for cell in cells.iter_mut().flatten() {
            cell.point_base = base_from_grid * Point3::from(cell.point);
        }
        let areas_m2 = cells
            .iter()
            .map(|c| c.map_or(0.0, |c| (cell_size_m * cell_size_m / c.normal.z.max(1e-3)) as f32))
            .collect();
        let hot = cells
            .iter()
            .map(|c| match c {
                Some(c) => [c.point.x, c.point.y, c.point.z, c.normal.x, c.normal.y, c.normal.z].map(|v| v as f32),
                None => [f32::NAN; 6],
            })
            .collect();
        Ok(DesignGrid {
            base_from_grid,
            grid_from_base,
            cell_size_m,
            cols,
            rows,
            cells,
            areas_m2,
            hot,
            inv_cell_m: 1.0 / cell_size_m,
        })
    }

    /// Number of columns (along the grid's x axis).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Number of rows (along the grid's y axis).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Total number of cells, `cols * rows`; cell index = `row * cols + col`.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the grid has no cells (never true for a built grid).
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Cell edge length in metres.
    pub fn cell_size_m(&self) -> f64 {
        self.cell_size_m
    }

    /// Grid frame: origin at the corner of cell (0, 0), x along columns, y along rows, z the
    /// design's dominant normal.
    pub fn base_from_grid(&self) -> &Isometry3<f64> {
        &self.base_from_grid
    }

    /// Whether cell `index` lies on the design surface.
    pub fn is_on_design(&self, index: usize) -> bool {
        self.areas_m2.get(index).is_some_and(|&a| a > 0.0)
    }

    /// Per cell: whether it lies on the design and at least `margin_m` (measured in the
    /// grid plane, cell centre to cell centre) from every cell off the design and from
    /// the grid's border, i.e. whether a neighbourhood of radius `margin_m` around it lies
    /// on the part.
    pub fn interior(&self, margin_m: f64) -> Vec<bool> {
        let reach = (margin_m / self.cell_size_m).ceil().max(0.0) as isize;
        let (cols, rows) = (self.cols as isize, self.rows as isize);
        let r2 = margin_m * margin_m;
        let offsets: Vec<(isize, isize)> = (-reach..=reach)
            .flat_map(|dy| (-reach..=reach).map(move |dx| (dx, dy)))
            .filter(|&(dx, dy)| ((dx * dx + dy * dy) as f64) * self.cell_size_m * self.cell_size_m <= r2)
            .collect();
        (0..self.len())
            .map(|i| {
                let (x, y) = ((i % self.cols) as isize, (i / self.cols) as isize);
                self.is_on_design(i)
                    && offsets.iter().all(|&(dx, dy)| {
                        let (xx, yy) = (x + dx, y + dy);
                        (0..cols).contains(&xx) && (0..rows).contains(&yy) && self.is_on_design((yy * cols + xx) as usize)
                    })
            })
            .collect()
    }

    /// Number of cells on the design surface.
    pub fn cells_on_design(&self) -> usize {
        self.cells.iter().filter(|c| c.is_some()).count()
    }

    /// The design point of cell `index` in the base frame (`None` off the design).
    pub fn design_point(&self, index: usize) -> Option<Point3<f64>> {
        self.cell(index).map(|c| c.point_base)
    }

    /// The design's unit normal at cell `index` in the base frame.
    pub fn design_normal(&self, index: usize) -> Option<Vector3<f64>> {
        self.cell(index).map(|c| self.base_from_grid.rotation * c.normal)
    }

    /// Index of the design triangle under cell `index`.
    pub fn triangle(&self, index: usize) -> Option<u32> {
        self.cell(index).map(|c| c.triangle)
    }

    /// Area of the design surface in cell `index`, square metres (cell area over the cosine
    /// of the local slope).
    pub fn cell_area_m2(&self, index: usize) -> f64 {
        self.areas_m2.get(index).map_or(0.0, |&a| f64::from(a))
    }

    /// The point at signed distance `distance_m` along the design normal of cell `index`.
    pub fn point_at(&self, index: usize, distance_m: f64) -> Option<Point3<f64>> {
        self.cell(index).map(|c| self.base_from_grid * Point3::from(c.point + c.normal * distance_m))
    }

    /// Bins a base-frame point: its cell (by its foot along the local design normal) and its
    /// signed distance from the design along that normal. `None` off the design.
    pub fn locate(&self, point_base: &Point3<f64>) -> Option<(usize, f64)> {
        self.locate_in_grid(&(self.grid_from_base * point_base).coords).map(|(i, d, _)| (i, d))
    }

    /// [`locate`](Self::locate) for a point already in the grid frame; also returns the
    /// cell's unit normal in the grid frame. Inlined: fusion calls it for every
    /// observation.
    #[inline]
    pub fn locate_in_grid(&self, p: &Vector3<f64>) -> Option<(usize, f64, Vector3<f64>)> {
        let p = *p;
        let signed = |index: usize| {
            let h = &self.hot[index];
            let n = Vector3::new(f64::from(h[3]), f64::from(h[4]), f64::from(h[5]));
            let d = (p.x - f64::from(h[0])) * n.x + (p.y - f64::from(h[1])) * n.y + (p.z - f64::from(h[2])) * n.z;
            (d, n)
        };
        // Near the edge of the design, a point above a sloped face can project off the
        // grid while its foot along the face normal lies on it: start from the nearest
        // on-design cell within a few cells then.
        let first = self.cell_index(p.x, p.y).or_else(|| self.nearest_cell(p.x, p.y, 3))?;
        let (d, n) = signed(first);
        let foot = p - n * d;
        let index = self.cell_index(foot.x, foot.y)?;
        if index == first {
            return Some((index, d, n));
        }
        let (d, n) = signed(index);
        Some((index, d, n))
    }

    /// The transform from the base frame to the grid frame.
    pub fn grid_from_base(&self) -> &Isometry3<f64> {
        &self.grid_from_base
    }

    fn cell(&self, index: usize) -> Option<&Cell> {
        self.cells.get(index).and_then(Option::as_ref)
    }

    fn nearest_cell(&self, u: f64, v: f64, radius: isize) -> Option<usize> {
        let (c, r) = ((u / self.cell_size_m).floor() as isize, (v / self.cell_size_m).floor() as isize);
        if c < -radius || r < -radius || c >= self.cols as isize + radius || r >= self.rows as isize + radius {
            return None;
        }
        let mut best: Option<(isize, usize)> = None;
        for dr in -radius..=radius {
            for dc in -radius..=radius {
                let (nc, nr) = (c + dc, r + dr);
                if nc < 0 || nr < 0 || nc >= self.cols as isize || nr >= self.rows as isize {
                    continue;
                }
                let index = nr as usize * self.cols + nc as usize;
                let d = dr * dr + dc * dc;
                if self.cells[index].is_some() && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, index));
                }
            }
        }
        best.map(|(_, index)| index)
    }

    #[inline]
    fn cell_index(&self, u: f64, v: f64) -> Option<usize> {
        let (c, r) = (u * self.inv_cell_m, v * self.inv_cell_m);
        // Also rejects NaN.
        if !(c >= 0.0 && r >= 0.0 && c < self.cols as f64 && r < self.rows as f64) {
            return None;
        }
        // In range (checked above, and `MAX_CELLS` < 2^32), so the cheaper conversion to
        // u32 truncates exactly as one to usize would.
        let index = r as u32 as usize * self.cols + c as u32 as usize;
        self.hot[index][0].is_finite().then_some(index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::test_meshes::{cube, panel};

    #[test]
    fn grid_agrees_with_mesh_signed_distance_near_the_surface() {
        let mesh = panel(41, 1.0, |x, y| 0.03 * (6.0 * x).sin() + 0.02 * (4.0 * y).cos());
        let grid = DesignGrid::new(&mesh, 0.002).expect("grid");
        assert!(grid.cells_on_design() as f64 > 0.95 * grid.len() as f64);
        let mut worst: f64 = 0.0;
        for k in 0..2000 {
            let i = (k * 7919) % grid.len();
            let Some(n) = grid.design_normal(i) else { continue };
            let offset = ((k % 21) as f64 - 10.0) * 1e-3;
            let p = grid.point_at(i, offset).expect("on design");
            let (_, d) = grid.locate(&p).expect("located");
            let exact = mesh.signed_distance(&p);
            worst = worst.max((d - exact).abs());
            assert!(n.z > 0.9);
        }
        // Within 0.05 mm of the exact distance for points within 10 mm of the surface.
        assert!(worst < 5e-5, "worst grid vs mesh difference {worst} m");
    }

    #[test]
    fn the_interior_leaves_out_a_band_of_the_margin_along_the_outline() {
        let mesh = panel(3, 1.0, |_, _| 0.0);
        let grid = DesignGrid::new(&mesh, 0.01).expect("grid");
        let all = grid.interior(0.0);
        assert_eq!(all.iter().filter(|&&b| b).count(), grid.cells_on_design());
        let interior = grid.interior(0.03);
        let (cols, rows) = (grid.cols(), grid.rows());
        let row = rows / 2;
        // Along a middle row: out within 3 cells of the border, in from the fourth.
        let along: Vec<bool> = (0..cols).map(|c| interior[row * cols + c]).collect();
        let first = along.iter().position(|&b| b).expect("an interior");
        let last = along.iter().rposition(|&b| b).expect("an interior");
        assert_eq!((first, cols - 1 - last), (3, 3), "{cols} columns");
        assert!(along[first..=last].iter().all(|&b| b));
        let lost = grid.cells_on_design() - interior.iter().filter(|&&b| b).count();
        assert_eq!(lost, cols * rows - (cols - 6) * (rows - 6));
    }

    #[test]
    fn bad_cell_sizes_and_closed_meshes_are_rejected() {
        let mesh = panel(3, 1.0, |_, _| 0.0);
        assert!(matches!(DesignGrid::new(&mesh, 0.0), Err(DesignGridError::CellSize { .. })));
        assert!(matches!(DesignGrid::new(&mesh, f64::NAN), Err(DesignGridError::CellSize { .. })));
        assert!(matches!(DesignGrid::new(&mesh, 10.0), Err(DesignGridError::TooCoarse { .. })));
        assert!(matches!(DesignGrid::new(&mesh, 1e-5), Err(DesignGridError::TooManyCells { .. })));
        let cube = cube();
        assert!(matches!(DesignGrid::new(&cube, 0.01), Err(DesignGridError::NoDominantDirection { .. })));
    }
}
