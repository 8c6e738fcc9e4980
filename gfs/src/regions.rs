//! Connected regions on the design grid: the areas an action names (too little material,
//! an undesired surface), as the study's contour step turned label images into patches.

use nalgebra::Vector3;

use crate::design_grid::DesignGrid;

/// 8-connected components of the cells that carry a key, cells connecting when their keys
/// are equal. Components come in scan order of their first cell, their cells in flood-fill
/// order; `key(i) == None` cells belong to none.
pub fn connected_components<K: Copy + PartialEq>(
    cols: usize,
    rows: usize,
    key: impl Fn(usize) -> Option<K>,
) -> Vec<(K, Vec<u32>)> {
    linked_components(cols, rows, 1, key)
}

/// Components of the cells that carry a key, cells linking when their keys are equal and
/// they lie within `reach` cells of each other along both axes (1: 8-connected; more: cells
/// separated by gaps up to `reach - 1` cells wide join, as patches one tool pass covers
/// together). Order as in [`connected_components`].
pub fn linked_components<K: Copy + PartialEq>(
    cols: usize,
    rows: usize,
    reach: usize,
    key: impl Fn(usize) -> Option<K>,
) -> Vec<(K, Vec<u32>)> {
    let n = cols * rows;
    let reach = reach.max(1) as isize;
    let mut seen = vec![false; n];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..n {
        let Some(k) = key(start) else { continue };
        if seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut cells = Vec::new();
        while let Some(i) = stack.pop() {
            cells.push(i as u32);
            let (c, r) = ((i % cols) as isize, (i / cols) as isize);
            for dr in -reach..=reach {
                for dc in -reach..=reach {
                    let (nc, nr) = (c + dc, r + dr);
                    if nc < 0 || nr < 0 || nc >= cols as isize || nr >= rows as isize {
                        continue;
                    }
                    let j = nr as usize * cols + nc as usize;
                    if !seen[j] && key(j) == Some(k) {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        out.push((k, cells));
    }
    out
}

/// Where a set of design cells lies: area, area-weighted centroid and bounding box of their
/// design points in the base frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RegionGeometry {
    /// Surface area, square metres.
    pub area_m2: f64,
    /// Area-weighted centroid, base frame, metres.
    pub centroid_base_m: [f64; 3],
    /// Bounding box `[min, max]`, base frame, metres.
    pub bounds_base_m: [[f64; 3]; 2],
}

impl RegionGeometry {
    /// The geometry of `cells` on `grid`.
    pub fn of(grid: &DesignGrid, cells: &[u32]) -> Self {
        let mut area = 0.0;
        let mut centroid = Vector3::zeros();
        let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
        for &i in cells {
            let i = i as usize;
            let a = grid.cell_area_m2(i);
            let p = grid.design_point(i).map_or(Vector3::zeros(), |p| p.coords);
            area += a;
            centroid += p * a;
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        let centroid = if area > 0.0 { centroid / area } else { centroid };
        Self {
            area_m2: area,
            centroid_base_m: [centroid.x, centroid.y, centroid.z],
            bounds_base_m: [[lo.x, lo.y, lo.z], [hi.x, hi.y, hi.z]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_connect_diagonally_and_split_by_key() {
        // 4 x 3 grid:  A . B B
        //              . A . B
        //              A . . .
        let keys = [
            Some('a'), None, Some('b'), Some('b'),
            None, Some('a'), None, Some('b'),
            Some('a'), None, None, None,
        ];
        let comps = connected_components(4, 3, |i| keys[i]);
        assert_eq!(comps.len(), 2);
        assert_eq!(comps[0].0, 'a');
        let mut a = comps[0].1.clone();
        a.sort_unstable();
        assert_eq!(a, vec![0, 5, 8]);
        assert_eq!(comps[1].1.len(), 3);
    }

    #[test]
    fn linked_components_bridge_gaps_narrower_than_the_reach() {
        // 8 x 1 grid: A . . A . . . A: gaps of 2 and 3 cells.
        let keys = [Some(()), None, None, Some(()), None, None, None, Some(())];
        let sizes = |reach| linked_components(8, 1, reach, |i| keys[i]).iter().map(|c| c.1.len()).collect::<Vec<_>>();
        assert_eq!(sizes(1), vec![1, 1, 1]);
        assert_eq!(sizes(3), vec![2, 1]);
        assert_eq!(sizes(4), vec![3]);
    }
}
