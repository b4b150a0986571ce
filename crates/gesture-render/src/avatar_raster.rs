//! `render --avatar`: the skinned avatar drawn in software, a front and a side view side by
//! side: linear blend skinning on the CPU, triangles filled with a z-buffer, Lambert shading of
//! each triangle's normal, the same orthographic framing for every frame (the rest box of
//! frame 0 fits the view).

use gesture_core::rig::Avatar;

/// Background, as the viewer page's.
pub(crate) const BACKGROUND: [u8; 3] = [232, 237, 242];

/// Draws frame `k` (clamped to the avatar's frames) into `rgb`, RGB24 of `2 w × h` pixels.
pub(crate) fn draw(avatar: &Avatar, k: usize, (w, h): (u32, u32), rgb: &mut [u8]) {
    let width = 2 * w as usize;
    let h = h as usize;
    for px in rgb.chunks_exact_mut(3) {
        px.copy_from_slice(&BACKGROUND);
    }
    let frames = avatar.frames();
    if frames == 0 {
        return;
    }
    let k = k.min(frames - 1);
    let (lo, hi) = avatar.bounds(0).unwrap_or(([0.0; 3], [0.0; 3]));
    let centre = [0, 1, 2].map(|a| (lo[a] + hi[a]) / 2.0);
    let extent = (0..3)
        .map(|a| (hi[a] - lo[a]).powi(2))
        .sum::<f64>()
        .sqrt()
        .max(1e-9);
    let skinned: Vec<[f64; 3]> = (0..avatar.vertex_count())
        .map(|v| avatar.skinned(k, v).unwrap_or(centre))
        .collect();
    let mut depth = vec![f64::NEG_INFINITY; width * h];
    let scale = 0.9 * (w as usize).min(h) as f64 / extent;
    for (panel, yaw) in [0.0f64, std::f64::consts::FRAC_PI_2]
        .into_iter()
        .enumerate()
    {
        let (cy, sy) = (yaw.cos(), yaw.sin());
        let x0 = (panel * w as usize) as f64;
        // Camera space: x right, y up, z towards the viewer; then pixels.
        let screen: Vec<[f64; 3]> = skinned
            .iter()
            .map(|p| {
                let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
                let x = cy * d[0] + sy * d[2];
                let z = -sy * d[0] + cy * d[2];
                [
                    x0 + w as f64 / 2.0 + scale * x,
                    h as f64 / 2.0 - scale * d[1],
                    z,
                ]
            })
            .collect();
        for tri in avatar.indices.chunks_exact(3) {
            let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| screen[i as usize]);
            // Lambert on the triangle's normal (screen space has y down: flip it back).
            let u = [b[0] - a[0], a[1] - b[1], (b[2] - a[2]) * scale];
            let v = [c[0] - a[0], a[1] - c[1], (c[2] - a[2]) * scale];
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if len < 1e-12 {
                continue;
            }
            let light = [-0.4, 0.6, 0.7];
            let l = (light[0] * n[0] + light[1] * n[1] + light[2] * n[2]) / len / 1.0296;
            let shade = 0.3 + 0.7 * l.abs();
            let first = tri[0] as usize;
            let colour: Vec<u8> = avatar.colours[4 * first..4 * first + 3]
                .iter()
                .map(|&c| (f64::from(c) * shade * 255.0).round().clamp(0.0, 255.0) as u8)
                .collect();
            fill(
                &[a, b, c],
                &colour,
                panel,
                w as usize,
                width,
                h,
                &mut depth,
                rgb,
            );
        }
    }
}

/// Fills a screen-space triangle into its panel where it is nearer than what is there.
#[allow(clippy::too_many_arguments)]
fn fill(
    p: &[[f64; 3]; 3],
    colour: &[u8],
    panel: usize,
    w: usize,
    width: usize,
    h: usize,
    depth: &mut [f64],
    rgb: &mut [u8],
) {
    let area =
        (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
    if area.abs() < 1e-12 {
        return;
    }
    let x_lo = (panel * w) as f64;
    let x_hi = ((panel + 1) * w) as f64 - 1.0;
    let min = |a: usize| p.iter().map(|q| q[a]).fold(f64::INFINITY, f64::min);
    let max = |a: usize| p.iter().map(|q| q[a]).fold(f64::NEG_INFINITY, f64::max);
    let (xa, xb) = (min(0).floor().max(x_lo), max(0).ceil().min(x_hi));
    let (ya, yb) = (min(1).floor().max(0.0), max(1).ceil().min(h as f64 - 1.0));
    if xa > xb || ya > yb {
        return;
    }
    for y in ya as usize..=yb as usize {
        for x in xa as usize..=xb as usize {
            let (sx, sy) = (x as f64 + 0.5, y as f64 + 0.5);
            let edge = |i: usize, j: usize| {
                (p[j][0] - p[i][0]) * (sy - p[i][1]) - (sx - p[i][0]) * (p[j][1] - p[i][1])
            };
            let (w0, w1, w2) = (edge(1, 2) / area, edge(2, 0) / area, edge(0, 1) / area);
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let z = w0 * p[0][2] + w1 * p[1][2] + w2 * p[2][2];
            let at = y * width + x;
            if z > depth[at] {
                depth[at] = z;
                rgb[3 * at..3 * at + 3].copy_from_slice(colour);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nearer_triangle_hides_a_farther_one() {
        let (w, h) = (20usize, 20usize);
        let mut depth = vec![f64::NEG_INFINITY; 2 * w * h];
        let mut rgb = vec![0u8; 2 * w * h * 3];
        let big = [[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [0.0, 20.0, 0.0]];
        let near = [[0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [0.0, 10.0, 1.0]];
        fill(&near, &[9, 9, 9], 0, w, 2 * w, h, &mut depth, &mut rgb);
        fill(&big, &[5, 5, 5], 0, w, 2 * w, h, &mut depth, &mut rgb);
        let px = |x: usize, y: usize| rgb[3 * (y * 2 * w + x)];
        assert_eq!(px(2, 2), 9);
        assert_eq!(px(12, 3), 5);
        assert_eq!(px(25, 3), 0, "the other panel is untouched");
    }
}
