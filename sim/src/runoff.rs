//! Run-off (sagging) of a fresh layer on steep slopes.
//!
//! Model (assumption, the shallow-layer Bingham yield criterion, e.g. Liu & Mei, "Slow spreading
//! of a sheet of Bingham fluid on an inclined plane", J. Fluid Mech. 207, 1989): a fresh layer
//! of depth `d` whose free surface slopes at `theta` is at rest while the shear stress at its
//! base, `rho g d sin(theta)`, stays below the mix's yield stress, i.e. below the critical
//! depth `d_c = tau_y / (rho g sin(theta))`. Material above it flows down the free surface.
//! The flow is an explicit redistribution on the grid: each iteration moves half of every
//! cell's excess to its downslope neighbours, split between the x and y neighbour by the
//! gradient components, until nothing moves or an iteration cap is reached. Material leaving
//! the grid is lost (counted).

use rayon::prelude::*;

use crate::grid::GridSpec;
#[cfg(doc)]
use crate::material::LayerMaterial;

const MAX_ITERATIONS: usize = 200;

/// Volumes moved and lost by [`run_off`], cubic metres.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct RunOff {
    pub(crate) moved_m3: f64,
    pub(crate) lost_m3: f64,
}

/// Redistributes the fresh deposit `fresh_m` (vertical thickness) on top of the base surface
/// `base_m` (heights relative to the grid datum) where it exceeds the critical thickness;
/// `yield_depth_m` is the mix's [`LayerMaterial::yield_depth_m`].
pub(crate) fn run_off(grid: &GridSpec, base_m: &[f32], fresh_m: &mut [f32], yield_depth_m: f64) -> RunOff {
    let (nx, ny) = (grid.nx, grid.ny);
    let depth_c = yield_depth_m as f32;
    let mut total = RunOff::default();
    // Nothing can flow where the deposit is below the critical depth on a vertical face.
    if !fresh_m.par_iter().any(|d| *d > depth_c) {
        return total;
    }
    let initial = fresh_m.to_vec();
    let area = grid.cell_area_m2();
    let mut out_x = vec![0.0f32; nx * ny];
    let mut out_y = vec![0.0f32; nx * ny];
    let mut height = vec![0.0f32; nx * ny];
    for _ in 0..MAX_ITERATIONS {
        height
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, h)| *h = base_m[i] + fresh_m[i]);
        // Outflow of every cell: signed amounts towards -x/+x (sign of the flow) and -y/+y.
        let fresh: &[f32] = fresh_m;
        let height_ref: &[f32] = &height;
        let moved: f64 = out_x
            .par_chunks_mut(nx)
            .zip(out_y.par_chunks_mut(nx))
            .enumerate()
            .map(|(iy, (ox, oy))| {
                let mut row_moved = 0.0f64;
                for ix in 0..nx {
                    let i = iy * nx + ix;
                    ox[ix] = 0.0;
                    oy[ix] = 0.0;
                    let d = fresh[i];
                    if d <= 0.0 {
                        continue;
                    }
                    let (gx, gy) = grid.gradient(height_ref, ix, iy);
                    let g2 = gx * gx + gy * gy;
                    if g2 < 1e-8 {
                        continue;
                    }
                    let sin = (g2 / (1.0 + g2)).sqrt();
                    let excess = d - depth_c / sin;
                    if excess <= 0.0 {
                        continue;
                    }
                    let q = 0.5 * excess;
                    let g = g2.sqrt();
                    // Flow goes down the gradient: towards -sign(g) on each axis.
                    ox[ix] = -q * gx.abs() / g * gx.signum();
                    oy[ix] = -q * gy.abs() / g * gy.signum();
                    row_moved += f64::from(ox[ix].abs() + oy[ix].abs());
                }
                row_moved
            })
            .collect::<Vec<f64>>()
            .into_iter()
            .sum();
        if moved * area < 1e-12 {
            break;
        }
        let (oxr, oyr): (&[f32], &[f32]) = (&out_x, &out_y);
        let lost: f64 = fresh_m
            .par_chunks_mut(nx)
            .enumerate()
            .map(|(iy, row)| {
                let mut row_lost = 0.0f64;
                for (ix, cell) in row.iter_mut().enumerate() {
                    let i = iy * nx + ix;
                    let mut v = *cell - oxr[i].abs() - oyr[i].abs();
                    // Inflow from the left neighbour flowing +x, the right one flowing -x, ...
                    if ix > 0 && oxr[i - 1] > 0.0 {
                        v += oxr[i - 1];
                    }
                    if ix + 1 < nx && oxr[i + 1] < 0.0 {
                        v -= oxr[i + 1];
                    }
                    if iy > 0 && oyr[i - nx] > 0.0 {
                        v += oyr[i - nx];
                    }
                    if iy + 1 < ny && oyr[i + nx] < 0.0 {
                        v -= oyr[i + nx];
                    }
                    // Outflow over the grid edge is lost.
                    if (ix == 0 && oxr[i] < 0.0) || (ix + 1 == nx && oxr[i] > 0.0) {
                        row_lost += f64::from(oxr[i].abs());
                    }
                    if (iy == 0 && oyr[i] < 0.0) || (iy + 1 == ny && oyr[i] > 0.0) {
                        row_lost += f64::from(oyr[i].abs());
                    }
                    *cell = v.max(0.0);
                }
                row_lost
            })
            .collect::<Vec<f64>>()
            .into_iter()
            .sum();
        total.lost_m3 += lost * area;
    }
    // Net displaced volume: half the total change (what left some cells arrived in others or
    // left the grid).
    let change: f64 = initial.iter().zip(fresh_m.iter()).map(|(a, b)| f64::from((a - b).abs())).sum();
    total.moved_m3 = 0.5 * (change * area + total.lost_m3);
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn slope_grid(slope: f32) -> (GridSpec, Vec<f32>) {
        let g = GridSpec::new(Vector3::zeros(), 0.002, 60, 40).expect("grid");
        let base = (0..g.len()).map(|i| slope * (i % g.nx) as f32 * 0.002).collect();
        (g, base)
    }

    #[test]
    fn thin_layer_stays_thick_layer_flows_and_mass_is_conserved() {
        let (g, base) = slope_grid(1.0); // 45 deg
        // Critical depth for 400 Pa, 2000 kg/m^3: 20.4 mm / sin(theta), at least 20.4 mm even
        // at the block's steep edges; 15 mm stays, 36 mm flows.
        let mut thin = vec![0.0f32; g.len()];
        for iy in 10..30 {
            for ix in 20..40 {
                thin[iy * g.nx + ix] = 0.015;
            }
        }
        let before = thin.clone();
        let r = run_off(&g, &base, &mut thin, 400.0 / (2000.0 * 9.81));
        assert_eq!(r.moved_m3, 0.0);
        assert_eq!(thin, before);
        let mut thick: Vec<f32> = before.iter().map(|v| v * 2.4).collect();
        let sum_before: f64 = thick.iter().map(|v| f64::from(*v)).sum::<f64>() * g.cell_area_m2();
        let r = run_off(&g, &base, &mut thick, 400.0 / (2000.0 * 9.81));
        let sum_after: f64 = thick.iter().map(|v| f64::from(*v)).sum::<f64>() * g.cell_area_m2();
        assert!(r.moved_m3 > 0.0);
        assert!((sum_before - sum_after - r.lost_m3).abs() < 1e-6 * sum_before, "{sum_before} {sum_after} {r:?}");
        // Material went downslope (towards -x).
        let centroid = |f: &[f32]| {
            let s: f64 = f.iter().map(|v| f64::from(*v)).sum();
            f.iter().enumerate().map(|(i, v)| (i % g.nx) as f64 * f64::from(*v)).sum::<f64>() / s
        };
        assert!(centroid(&thick) < centroid(&before) - 1.0, "centroid {} -> {} moved {:?}", centroid(&before), centroid(&thick), r);
    }
}
