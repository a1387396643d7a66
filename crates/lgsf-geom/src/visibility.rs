//! Visibility votes on the sign of oriented normals: each point is looked at from many
//! directions, orthographically, through a depth buffer of the cloud itself; where a point
//! lies on (or near) the front surface seen from a direction d, its outward normal must face
//! d, so it gets the vote `n . d`, weighted by how close it lies to that front surface.
//!
//! A point deep behind the front (occluded by other parts) gets almost no weight from that
//! view. On a thin part whose two sides are mixed by noise, the points nearer the top
//! envelope weigh more in the views from above and the points nearer the bottom envelope in
//! the views from below, so the vote tells the two sides apart as far as their positions
//! allow. The votes are evidence only: `lgsf-fit` decides with them where the field's own
//! sign is not to be trusted.

use rayon::prelude::*;

/// How the cloud is looked at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisibilityParams {
    /// Number of view directions (a Fibonacci sphere).
    pub views: usize,
    /// Pixel size of the depth buffers, in units of the point spacing.
    pub pixel: f32,
    /// Depth scale of the weight `exp(-(gap / tolerance)^2)` of a point `gap` behind the front
    /// surface, in units of the point spacing.
    pub depth_tolerance: f32,
}

impl Default for VisibilityParams {
    fn default() -> Self {
        Self { views: 64, pixel: 2.0, depth_tolerance: 1.5 }
    }
}

/// The votes of every point.
#[derive(Debug, Clone, PartialEq)]
pub struct VisibilityVotes {
    /// Sum over views of `w (n . d)`: positive when the views agree with the normal's sign.
    pub vote: Vec<f32>,
    /// Sum over views of `w |n . d|`: the evidence behind the vote (0 for a point no view sees).
    pub weight: Vec<f32>,
}

impl VisibilityVotes {
    /// `vote / weight` of point `i`, in [-1, 1] (0 where no view sees it).
    pub fn ratio(&self, i: usize) -> f32 {
        if self.weight[i] > 0.0 {
            self.vote[i] / self.weight[i]
        } else {
            0.0
        }
    }
}

/// Views whose weights are held in memory at once.
const VIEWS_AT_ONCE: usize = 8;

/// `n` directions spread evenly over the unit sphere (the Fibonacci lattice).
pub fn sphere_directions(n: usize) -> Vec<[f32; 3]> {
    let golden = std::f64::consts::PI * (1.0 + 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let t = golden * (i as f64 + 0.5);
            [(r * t.cos()) as f32, (r * t.sin()) as f32, z as f32]
        })
        .collect()
}

/// The visibility votes of `points` with their (outward, unit) `normals`; `spacing` is the
/// typical distance between neighbouring points (e.g. the median distance to the 4th
/// neighbour), which sets the pixel size and the depth tolerance. Views run on the ambient
/// rayon pool and are summed in view order, so the result is the same for any thread count.
/// Panics if the slices differ in length.
pub fn visibility_votes(points: &[[f32; 3]], normals: &[[f32; 3]], spacing: f32, params: &VisibilityParams) -> VisibilityVotes {
    assert_eq!(points.len(), normals.len(), "visibility_votes: {} points, {} normals", points.len(), normals.len());
    let n = points.len();
    let pixel = (params.pixel * spacing).max(f32::MIN_POSITIVE);
    let tolerance = (params.depth_tolerance * spacing).max(f32::MIN_POSITIVE);
    let directions = sphere_directions(params.views);
    let mut vote = vec![0.0f32; n];
    let mut weight = vec![0.0f32; n];
    // a few views at a time in parallel (bounded memory), summed per point in view order
    for batch in directions.chunks(VIEWS_AT_ONCE) {
        let per_view: Vec<Vec<f32>> = batch.par_iter().map(|d| view_weights(points, *d, pixel, tolerance)).collect();
        for (d, w) in batch.iter().zip(&per_view) {
            for i in 0..n {
                let c = dot(normals[i], *d);
                vote[i] += w[i] * c;
                weight[i] += w[i] * c.abs();
            }
        }
    }
    VisibilityVotes { vote, weight }
}

/// Weight `exp(-(gap / tolerance)^2)` of every point seen from direction `d`, where `gap` is
/// how far behind the front surface of its pixel neighbourhood (3 x 3 pixels) it lies.
fn view_weights(points: &[[f32; 3]], d: [f32; 3], pixel: f32, tolerance: f32) -> Vec<f32> {
    let (u, v) = tangent_basis(d);
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for p in points {
        let (a, b) = (dot(*p, u), dot(*p, v));
        lo = [lo[0].min(a), lo[1].min(b)];
        hi = [hi[0].max(a), hi[1].max(b)];
    }
    // one empty pixel of margin on each side, so the 3 x 3 neighbourhood never leaves the image
    let width = ((hi[0] - lo[0]) / pixel) as usize + 3;
    let height = ((hi[1] - lo[1]) / pixel) as usize + 3;
    let pixel_of = |p: &[f32; 3]| {
        let col = ((dot(*p, u) - lo[0]) / pixel) as usize + 1;
        let row = ((dot(*p, v) - lo[1]) / pixel) as usize + 1;
        row * width + col
    };
    let mut front = vec![f32::NEG_INFINITY; width * height];
    for p in points {
        let k = pixel_of(p);
        front[k] = front[k].max(dot(*p, d));
    }
    let mut dilated = front.clone();
    for row in 1..height - 1 {
        for col in 1..width - 1 {
            let mut m = f32::NEG_INFINITY;
            for r in row - 1..=row + 1 {
                for c in col - 1..=col + 1 {
                    m = m.max(front[r * width + c]);
                }
            }
            dilated[row * width + col] = m;
        }
    }
    points
        .iter()
        .map(|p| {
            let gap = (dilated[pixel_of(p)] - dot(*p, d)).max(0.0) / tolerance;
            (-gap * gap).exp()
        })
        .collect()
}

/// Two unit vectors orthogonal to the unit vector `d` and to each other.
fn tangent_basis(d: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let a = if d[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let u = normalized(cross(d, a));
    (u, cross(d, u))
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalized(a: [f32; 3]) -> [f32; 3] {
    let len = dot(a, a).sqrt();
    a.map(|c| c / len)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` points on the sphere of radius `r` with outward normals (a Fibonacci lattice).
    fn sphere(n: usize, r: f32) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let normals = sphere_directions(n);
        (normals.iter().map(|d| d.map(|c| c * r)).collect(), normals)
    }

    #[test]
    fn directions_are_unit_and_balanced() {
        let dirs = sphere_directions(64);
        let mut sum = [0.0f64; 3];
        for d in &dirs {
            assert!((dot(*d, *d) - 1.0).abs() < 1e-5);
            for c in 0..3 {
                sum[c] += f64::from(d[c]);
            }
        }
        // the mean direction is (nearly) zero: no side of the cloud is looked at more
        assert!(sum.iter().all(|s| s.abs() / 64.0 < 0.005), "{sum:?}");
    }

    #[test]
    fn sphere_votes_for_outward_normals_and_against_inward_ones() {
        let (points, normals) = sphere(4000, 0.4);
        let spacing = 0.4 * (4.0 * std::f32::consts::PI / 4000.0).sqrt();
        let params = VisibilityParams::default();
        let out = visibility_votes(&points, &normals, spacing, &params);
        let inward: Vec<[f32; 3]> = normals.iter().map(|n| n.map(|c| -c)).collect();
        let inv = visibility_votes(&points, &inward, spacing, &params);
        for i in 0..points.len() {
            assert!(out.weight[i] > 1.0, "point {i} is on a convex surface, seen from many views");
            assert!(out.ratio(i) > 0.95, "point {i}: ratio {}", out.ratio(i));
            // the vote is odd in the normal, the weight even
            assert!((inv.vote[i] + out.vote[i]).abs() < 1e-4 && (inv.weight[i] - out.weight[i]).abs() < 1e-4);
        }
    }

    #[test]
    fn occluded_points_get_no_weight() {
        let (mut points, mut normals) = sphere(4000, 0.4);
        let spacing = 0.4 * (4.0 * std::f32::consts::PI / 4000.0).sqrt();
        // a small inner sphere, hidden from every direction by the outer one
        let (inner, inner_n) = sphere(200, 0.1);
        points.extend(&inner);
        normals.extend(&inner_n);
        let out = visibility_votes(&points, &normals, spacing, &VisibilityParams::default());
        for i in 4000..4200 {
            assert!(out.weight[i] < 1e-6, "hidden point {i} has weight {}", out.weight[i]);
        }
    }

    #[test]
    fn two_sides_of_a_plate_are_told_apart() {
        // a square plate 0.6 wide and 0.05 thick, sampled on its two faces at spacing 0.01
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (-0.3 + 0.01 * i as f32, -0.3 + 0.01 * j as f32);
                points.push([x, y, 0.025]);
                normals.push([0.0, 0.0, 1.0]);
                points.push([x, y, -0.025]);
                // the bottom side with the top side's normal: what a field that lost the
                // plate's inside gives; the votes must call it wrong
                normals.push([0.0, 0.0, 1.0]);
            }
        }
        let out = visibility_votes(&points, &normals, 0.01, &VisibilityParams::default());
        for i in 0..points.len() {
            let (x, y) = (points[i][0].abs(), points[i][1].abs());
            if x > 0.25 || y > 0.25 {
                continue; // the rim sees both sides
            }
            if i % 2 == 0 {
                assert!(out.ratio(i) > 0.9, "top point {i}: {}", out.ratio(i));
            } else {
                assert!(out.ratio(i) < -0.9, "bottom point {i}: {}", out.ratio(i));
            }
        }
    }
}
