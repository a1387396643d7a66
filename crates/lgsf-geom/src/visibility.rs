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
//!
//! Two ways to draw the cloud: as points, the front of each pixel taken over its 3 x 3
//! neighbourhood and a depth tolerance of a spacing or more, for noisy clouds
//! ([`visibility_votes`]); or as discs in the points' tangent planes, whose depths are
//! compared on the discs' planes so that the tolerance can be a fraction of a spacing and the
//! far side of a clean thin wall stays hidden ([`splat_visibility_votes`]).
//!
//! Points behind the front are evidence too, on a closed surface: along a line of sight the
//! crossings alternate between entering and leaving the solid, so a point on the `k`-th layer
//! of discs from the front (counted from 0) faces the view when `k` is even and faces away
//! when it is odd ([`splat_parity_votes`]). The count depends on the normals' lines (and,
//! for a wall thinner than the depth tolerance, on which way its discs face), and reaches the
//! inner walls of a closed shell that no view sees.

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
    /// No evidence for any of `n` points.
    pub fn unseen(n: usize) -> Self {
        Self { vote: vec![0.0; n], weight: vec![0.0; n] }
    }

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

/// Views whose disc layers are held in memory at once ([`splat_parity_votes`]): each holds
/// every pixel a disc covers, some ten per point.
const PARITY_VIEWS_AT_ONCE: usize = 2;

/// Least `|n . d|` of a disc that counts as facing towards or away from the view in a layer.
const MERGED_MIN_FACING: f32 = 0.3;

/// Discs facing each way a layer needs to count as a merged wall ([`splat_parity_votes`]).
const MERGED_MIN_DISCS: usize = 4;

/// Most pixels along either side of a depth buffer: a cloud whose extent is many thousand
/// spacings (far outliers) gets coarser pixels instead of an image of gigabytes.
const MAX_IMAGE_SIDE: f32 = 2048.0;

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
    let Some((pixel, tolerance)) = buffer_scale(params.pixel, params.depth_tolerance, spacing) else {
        return VisibilityVotes::unseen(points.len());
    };
    summed_votes(normals, params.views, VIEWS_AT_ONCE, |d| view_weights(points, d, pixel, tolerance))
}

/// How a clean cloud is looked at as a surface of small discs ([`splat_visibility_votes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplatParams {
    /// Number of view directions (a Fibonacci sphere).
    pub views: usize,
    /// Pixel size of the depth buffers, in units of the point spacing.
    pub pixel: f32,
    /// Depth scale of the weight `exp(-(gap / tolerance)^2)`, in units of the point spacing.
    pub depth_tolerance: f32,
    /// Least `|n . d|` a disc's depth slope is computed with: a disc seen edge-on is drawn
    /// as if tilted this far towards the view, which bounds its slope.
    pub min_facing: f32,
    /// Least gap, in units of the point spacing, behind a front disc that faces the view at
    /// which a point facing away gets no visibility vote: it is the far side of a wall thinner
    /// than the depth tolerance, signed as such a side should be, not a wrong sign on the
    /// front's surface (whose points lie on the front). Infinite: every point votes. Read by
    /// the visibility votes only ([`splat_parity_votes`] counts layers instead).
    pub far_side_min_gap: f32,
}

impl Default for SplatParams {
    fn default() -> Self {
        Self { views: 64, pixel: 1.0, depth_tolerance: 0.5, min_facing: 0.25, far_side_min_gap: 0.35 }
    }
}

/// The visibility votes of `points` drawn as discs: point `i` is a disc of radius `radii[i]`
/// in the plane through it normal to `normals[i]` (only the line of the normal matters here),
/// and its gap is measured to the front disc at the centre of its own pixel, both depths
/// taken on the discs' planes. A surface seen at a slant is then as flat in the depth buffer
/// as one seen face on, so the depth tolerance can be a fraction of the spacing: a clean
/// cloud's thin wall, two or three spacings thick, hides its far side from every view. The
/// radii must cover the holes between neighbours (e.g. 1.5 times each point's distance to its
/// 4th neighbour) or the far side shows through. A wall thinner than the tolerance shows its
/// far side through the near one: a point that faces away from the view more than
/// `far_side_min_gap` behind a front disc facing it gets no vote. Views are summed in view order (the same
/// result for any thread count). Panics if the slices differ in length.
pub fn splat_visibility_votes(points: &[[f32; 3]], normals: &[[f32; 3]], radii: &[f32], spacing: f32, params: &SplatParams) -> VisibilityVotes {
    let n = points.len();
    assert!(normals.len() == n && radii.len() == n, "splat_visibility_votes: {n} points, {} normals, {} radii", normals.len(), radii.len());
    let Some((pixel, tolerance)) = buffer_scale(params.pixel, params.depth_tolerance, spacing) else {
        return VisibilityVotes::unseen(n);
    };
    let far_side_gap = params.far_side_min_gap * spacing;
    summed_votes(normals, params.views, VIEWS_AT_ONCE, |d| DiscImage::new(points, normals, radii, d, pixel, params.min_facing).front_weights(points, tolerance, far_side_gap))
}

/// The parity votes of `points` drawn as discs (as in [`splat_visibility_votes`]): seen from
/// each direction, the discs that cover a pixel's centre are sorted by depth and grouped into
/// layers (a new layer where the next disc lies more than the depth tolerance behind), and a
/// point with `k` crossings in front of its layer in its own pixel gets the vote
/// `+-layer_decay^k (n . d)`, `+` for even `k`: on a closed surface its outward normal faces
/// the view when an even number of crossings lie in front of it. A layer counts as one
/// crossing, or as two where at least `MERGED_MIN_DISCS` of its discs face the view and as
/// many face away (by `MERGED_MIN_FACING`): a wall thinner than the tolerance, whose two sides
/// merged into one layer, and whose own points get no vote (which side is which is below the
/// tolerance). The weight decays with the crossings in front, each of which may be
/// miscounted (a hole, a rim, a wall whose sides merged with one sign). Negating every normal
/// negates the votes and keeps the weights; views are summed in view order (the same result
/// for any thread count). Panics if the slices differ in length.
pub fn splat_parity_votes(points: &[[f32; 3]], normals: &[[f32; 3]], radii: &[f32], spacing: f32, params: &SplatParams, layer_decay: f32) -> VisibilityVotes {
    let n = points.len();
    assert!(normals.len() == n && radii.len() == n, "splat_parity_votes: {n} points, {} normals, {} radii", normals.len(), radii.len());
    let Some((pixel, tolerance)) = buffer_scale(params.pixel, params.depth_tolerance, spacing) else {
        return VisibilityVotes::unseen(n);
    };
    summed_votes(normals, params.views, PARITY_VIEWS_AT_ONCE, |d| DiscImage::new(points, normals, radii, d, pixel, params.min_facing).parity_weights(points, tolerance, layer_decay))
}

/// The pixel size and depth tolerance for `spacing` (both given in spacings); `None` when they
/// are not positive and finite (no spacing: coincident points), and no view can be drawn.
fn buffer_scale(pixel: f32, depth_tolerance: f32, spacing: f32) -> Option<(f32, f32)> {
    let (pixel, tolerance) = (pixel * spacing, depth_tolerance * spacing);
    (pixel > 0.0 && tolerance > 0.0 && spacing.is_finite()).then_some((pixel, tolerance))
}

/// Sums `w (n . d)` and `|w| |n . d|` over `views` directions, with `weights(d)` the (signed)
/// weight of every point seen from `d`: `at_once` views at a time in parallel (bounded
/// memory), summed per point in view order.
fn summed_votes(normals: &[[f32; 3]], views: usize, at_once: usize, weights: impl Fn([f32; 3]) -> Vec<f32> + Sync) -> VisibilityVotes {
    let n = normals.len();
    let mut vote = vec![0.0f32; n];
    let mut weight = vec![0.0f32; n];
    for batch in sphere_directions(views).chunks(at_once) {
        let per_view: Vec<Vec<f32>> = batch.par_iter().map(|d| weights(*d)).collect();
        for (d, w) in batch.iter().zip(&per_view) {
            for i in 0..n {
                let c = dot(normals[i], *d);
                vote[i] += w[i] * c;
                weight[i] += w[i].abs() * c.abs();
            }
        }
    }
    VisibilityVotes { vote, weight }
}

/// The pixel grid of an orthographic view of a cloud from `d`: the image-plane basis, the
/// grid's origin, pixel size and size in pixels, with `margin` empty pixels on each side.
struct ViewImage {
    u: [f32; 3],
    v: [f32; 3],
    lo: [f32; 2],
    pixel: f32,
    margin: usize,
    width: usize,
    height: usize,
}

impl ViewImage {
    fn new(points: &[[f32; 3]], d: [f32; 3], pixel: f32, margin: usize) -> Self {
        let (u, v) = tangent_basis(d);
        let mut lo = [f32::INFINITY; 2];
        let mut hi = [f32::NEG_INFINITY; 2];
        for p in points {
            let (a, b) = (dot(*p, u), dot(*p, v));
            lo = [lo[0].min(a), lo[1].min(b)];
            hi = [hi[0].max(a), hi[1].max(b)];
        }
        let pixel = pixel.max((hi[0] - lo[0]).max(hi[1] - lo[1]) / MAX_IMAGE_SIDE);
        let width = ((hi[0] - lo[0]) / pixel) as usize + 1 + 2 * margin;
        let height = ((hi[1] - lo[1]) / pixel) as usize + 1 + 2 * margin;
        Self { u, v, lo, pixel, margin, width, height }
    }

    /// Column and row of the pixel holding `p`.
    fn cell(&self, p: [f32; 3]) -> (usize, usize) {
        let col = ((dot(p, self.u) - self.lo[0]) / self.pixel) as usize + self.margin;
        let row = ((dot(p, self.v) - self.lo[1]) / self.pixel) as usize + self.margin;
        (col, row)
    }

    /// Image-plane coordinates of the centre of pixel (`col`, `row`).
    fn centre(&self, col: usize, row: usize) -> [f32; 2] {
        [
            self.lo[0] + (col as f32 - self.margin as f32 + 0.5) * self.pixel,
            self.lo[1] + (row as f32 - self.margin as f32 + 0.5) * self.pixel,
        ]
    }
}

/// One point's disc seen from a view: the disc's depth at image-plane position (a, b) is
/// `depth + slope . ((a, b) - centre)`.
#[derive(Clone, Copy)]
struct Disc {
    centre: [f32; 2],
    depth: f32,
    slope: [f32; 2],
    /// `n . d` of the point's normal.
    facing: f32,
}

/// The cloud drawn as discs in an orthographic view from `d` (see [`splat_visibility_votes`]).
struct DiscImage<'a> {
    image: ViewImage,
    discs: Vec<Disc>,
    radii: &'a [f32],
}

impl<'a> DiscImage<'a> {
    fn new(points: &[[f32; 3]], normals: &[[f32; 3]], radii: &'a [f32], d: [f32; 3], pixel: f32, min_facing: f32) -> Self {
        let max_radius = radii.iter().copied().fold(0.0f32, f32::max);
        let reach = (max_radius / pixel).ceil() as usize;
        let image = ViewImage::new(points, d, pixel, reach + 1);
        let discs = points
            .iter()
            .zip(normals)
            .map(|(&p, &n)| {
                let (nu, nv, nd) = (dot(n, image.u), dot(n, image.v), dot(n, d));
                let facing = if nd < 0.0 { nd.min(-min_facing) } else { nd.max(min_facing) };
                Disc { centre: [dot(p, image.u), dot(p, image.v)], depth: dot(p, d), slope: [-nu / facing, -nv / facing], facing: nd }
            })
            .collect();
        Self { image, discs, radii }
    }

    /// Depth of disc `i` at image-plane position `at`.
    fn depth_at(&self, i: usize, at: [f32; 2]) -> f32 {
        let Disc { centre, depth, slope, .. } = self.discs[i];
        depth + slope[0] * (at[0] - centre[0]) + slope[1] * (at[1] - centre[1])
    }

    /// Calls `visit(pixel, depth)` for every pixel whose centre disc `i` (of `points[i]`)
    /// covers, with the disc's depth there.
    fn cover(&self, points: &[[f32; 3]], i: usize, mut visit: impl FnMut(usize, f32)) {
        let (col, row) = self.image.cell(points[i]);
        let (centre, r) = (self.discs[i].centre, self.radii[i]);
        let cells = (r / self.image.pixel).ceil() as usize;
        for c in col - cells..=col + cells {
            for w in row - cells..=row + cells {
                let at = self.image.centre(c, w);
                let (da, db) = (at[0] - centre[0], at[1] - centre[1]);
                if da * da + db * db <= r * r {
                    visit(w * self.image.width + c, self.depth_at(i, at));
                }
            }
        }
    }

    /// Pixel of `points[i]` and its own disc's depth at that pixel's centre.
    fn own_depth(&self, points: &[[f32; 3]], i: usize) -> (usize, f32) {
        let (col, row) = self.image.cell(points[i]);
        (row * self.image.width + col, self.depth_at(i, self.image.centre(col, row)))
    }

    /// Whether disc `i` covers the centre of the pixel of `points[i]`.
    fn covers_own_pixel(&self, points: &[[f32; 3]], i: usize) -> bool {
        let (col, row) = self.image.cell(points[i]);
        let at = self.image.centre(col, row);
        let (da, db) = (at[0] - self.discs[i].centre[0], at[1] - self.discs[i].centre[1]);
        da * da + db * db <= self.radii[i] * self.radii[i]
    }

    /// Weight `exp(-(gap / tolerance)^2)` of every point, its gap measured to the front disc
    /// at the centre of its own pixel; 0 for a point facing away from the view more than
    /// `far_side_gap` behind a front disc that faces it (by `MERGED_MIN_FACING` both).
    fn front_weights(&self, points: &[[f32; 3]], tolerance: f32, far_side_gap: f32) -> Vec<f32> {
        let pixels = self.image.width * self.image.height;
        let mut front = vec![f32::NEG_INFINITY; pixels];
        let mut front_disc = vec![0u32; pixels];
        for i in 0..points.len() {
            self.cover(points, i, |k, depth| {
                if depth > front[k] {
                    front[k] = depth;
                    front_disc[k] = i as u32;
                }
            });
        }
        (0..points.len())
            .map(|i| {
                // the point's own disc is drawn at its pixel's centre only when it covers it
                let (k, depth) = self.own_depth(points, i);
                let gap = (front[k] - depth).max(0.0);
                let far_side = gap > far_side_gap && self.discs[i].facing < -MERGED_MIN_FACING && self.discs[front_disc[k] as usize].facing > MERGED_MIN_FACING;
                if far_side {
                    0.0
                } else {
                    (-(gap / tolerance).powi(2)).exp()
                }
            })
            .collect()
    }

    /// Signed weight `+-decay^k` of every point with `k` crossings in front of it in its own
    /// pixel (see [`splat_parity_votes`]); 0 for a point whose disc does not cover its pixel's
    /// centre or whose layer is a merged wall.
    fn parity_weights(&self, points: &[[f32; 3]], tolerance: f32, decay: f32) -> Vec<f32> {
        let pixels = self.image.width * self.image.height;
        // every covered pixel's depths and facings, grouped by pixel (a counting sort)
        let mut start = vec![0u32; pixels + 1];
        for i in 0..points.len() {
            self.cover(points, i, |k, _| start[k + 1] += 1);
        }
        for k in 0..pixels {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut entries = vec![(0.0f32, 0i8); start[pixels] as usize];
        for i in 0..points.len() {
            let c = self.discs[i].facing;
            let facing = if c > MERGED_MIN_FACING { 1 } else if c < -MERGED_MIN_FACING { -1 } else { 0 };
            self.cover(points, i, |k, depth| {
                entries[fill[k] as usize] = (depth, facing);
                fill[k] += 1;
            });
        }
        // per entry, front first in each pixel: the crossings in front of its layer, and
        // whether its layer is a merged wall
        let mut crossings = vec![0u16; entries.len()];
        let mut merged = vec![false; entries.len()];
        for k in 0..pixels {
            let (lo, hi) = (start[k] as usize, start[k + 1] as usize);
            entries[lo..hi].sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
            let mut in_front = 0u16;
            let mut first = lo;
            while first < hi {
                let mut end = first + 1;
                while end < hi && entries[end - 1].0 - entries[end].0 <= tolerance {
                    end += 1;
                }
                let count = |sign: i8| entries[first..end].iter().filter(|e| e.1 == sign).count();
                let wall = count(1) >= MERGED_MIN_DISCS && count(-1) >= MERGED_MIN_DISCS;
                crossings[first..end].fill(in_front);
                merged[first..end].fill(wall);
                in_front = in_front.saturating_add(if wall { 2 } else { 1 });
                first = end;
            }
        }
        (0..points.len())
            .map(|i| {
                let (k, own) = self.own_depth(points, i);
                if !self.covers_own_pixel(points, i) {
                    return 0.0;
                }
                let lo = start[k] as usize;
                let e = lo + entries[lo..start[k + 1] as usize].partition_point(|&(depth, _)| depth > own);
                if merged[e] {
                    return 0.0;
                }
                let magnitude = decay.powi(i32::from(crossings[e]));
                if crossings[e] % 2 == 0 {
                    magnitude
                } else {
                    -magnitude
                }
            })
            .collect()
    }
}

/// Weight `exp(-(gap / tolerance)^2)` of every point seen from direction `d`, where `gap` is
/// how far behind the front surface of its pixel neighbourhood (3 x 3 pixels) it lies.
fn view_weights(points: &[[f32; 3]], d: [f32; 3], pixel: f32, tolerance: f32) -> Vec<f32> {
    // one empty pixel of margin on each side, so the 3 x 3 neighbourhood never leaves the image
    let image = ViewImage::new(points, d, pixel, 1);
    let (width, height) = (image.width, image.height);
    let pixel_of = |p: &[f32; 3]| {
        let (col, row) = image.cell(*p);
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

/// The dot product of two f32 vectors.
pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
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
        // a square plate 0.6 wide and 0.05 thick, sampled on its two faces at spacing 0.01, the
        // bottom side with the top side's normal: what a field that lost the plate's inside
        // gives; the votes must call it wrong
        let (points, normals) = plate(0.05);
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

    /// A square plate 0.6 wide and `thickness` thick, its two faces sampled at spacing 0.01
    /// (top and bottom point alternately), both sides given the top side's normal.
    fn plate(thickness: f32) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let mut points = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (-0.3 + 0.01 * i as f32, -0.3 + 0.01 * j as f32);
                points.push([x, y, thickness / 2.0]);
                points.push([x, y, -thickness / 2.0]);
            }
        }
        let normals = vec![[0.0, 0.0, 1.0]; points.len()];
        (points, normals)
    }

    #[test]
    fn discs_see_a_convex_surface_from_every_side() {
        let (points, normals) = sphere(4000, 0.4);
        let spacing = 0.4 * (4.0 * std::f32::consts::PI / 4000.0).sqrt();
        let radii = vec![1.5 * spacing; points.len()];
        let out = splat_visibility_votes(&points, &normals, &radii, spacing, &SplatParams::default());
        for i in 0..points.len() {
            // about half the 64 views see each point (the sum of |n . d| over them is about
            // 16), with weights near 1 even at a slant
            assert!(out.weight[i] > 8.0, "point {i}: weight {}", out.weight[i]);
            assert!(out.ratio(i) > 0.95, "point {i}: ratio {}", out.ratio(i));
        }
    }

    #[test]
    fn discs_keep_the_far_side_of_a_thin_clean_wall_hidden() {
        // one and a half spacings thick, the bottom side with the top side's normals: the
        // views from above must not see the bottom through the top
        let (points, normals) = plate(0.015);
        let radii = vec![0.015; points.len()];
        let discs = splat_visibility_votes(&points, &normals, &radii, 0.01, &SplatParams::default());
        let inner = |i: usize| points[i][0].abs() < 0.25 && points[i][1].abs() < 0.25;
        let bottom: Vec<usize> = (0..points.len()).filter(|&i| i % 2 == 1 && inner(i)).collect();
        let mean = |v: &VisibilityVotes| bottom.iter().map(|&i| v.ratio(i)).sum::<f32>() / bottom.len() as f32;
        assert!(mean(&discs) < -0.95, "the wrong bottom normals are called wrong ({})", mean(&discs));
        for i in (0..points.len()).filter(|&i| i % 2 == 0 && inner(i)) {
            assert!(discs.ratio(i) > 0.95, "top point {i}: {}", discs.ratio(i));
        }
    }

    #[test]
    fn the_far_side_of_a_wall_thinner_than_the_tolerance_does_not_vote_against_itself() {
        // a plate 0.6 spacings thick with its right normals, 0.05 above a wider plate 1.5
        // spacings thick that hides its bottom from below (a fin beside the next): seen from
        // above, the bottom lies 0.6 spacings behind the top, facing away, and no view sees it
        // from its own side
        let (thin, _) = plate(0.006);
        let (wide, _) = plate(0.015);
        let mut points = thin.clone();
        points.extend(wide.iter().map(|p| [1.5 * p[0], 1.5 * p[1], p[2] - 0.05]));
        let normals: Vec<[f32; 3]> = (0..points.len()).map(|i| if i % 2 == 0 { [0.0, 0.0, 1.0] } else { [0.0, 0.0, -1.0] }).collect();
        let radii = vec![0.015; points.len()];
        let bottom: Vec<usize> = (0..thin.len()).filter(|&i| i % 2 == 1 && points[i][0].abs() < 0.25 && points[i][1].abs() < 0.25).collect();
        let mean = |params: &SplatParams| {
            let votes = splat_visibility_votes(&points, &normals, &radii, 0.01, params);
            let n = bottom.len() as f32;
            (bottom.iter().map(|&i| votes.vote[i]).sum::<f32>() / n, bottom.iter().map(|&i| votes.weight[i]).sum::<f32>() / n)
        };
        // (vote, weight) per bottom point, on average
        let kept = mean(&SplatParams::default());
        let every_point_votes = mean(&SplatParams { far_side_min_gap: f32::INFINITY, ..SplatParams::default() });
        assert!(kept.0 > -0.01, "the views from above leave the bottom's sign alone: {kept:?}");
        assert!(every_point_votes.0 < -1.0, "without the rule they call it wrong: {every_point_votes:?}");
    }

    #[test]
    fn wrong_signs_on_the_front_surface_keep_their_votes() {
        // a sphere whose points scatter 0.1 spacings about it, every tenth normal turned
        // inward: those lie on the front of the views that see them and keep their votes
        let (sphere_points, outward) = sphere(4000, 0.4);
        let spacing = 0.4 * (4.0 * std::f32::consts::PI / 4000.0).sqrt();
        let points: Vec<[f32; 3]> = sphere_points.iter().enumerate().map(|(i, p)| p.map(|c| c * (1.0 + 0.1 * spacing / 0.4 * ((i * 7919 % 13) as f32 / 6.0 - 1.0)))).collect();
        let normals: Vec<[f32; 3]> = outward.iter().enumerate().map(|(i, n)| if i % 10 == 0 { n.map(|c| -c) } else { *n }).collect();
        let radii = vec![1.5 * spacing; points.len()];
        let votes = splat_visibility_votes(&points, &normals, &radii, spacing, &SplatParams::default());
        for i in 0..points.len() {
            let expected = if i % 10 == 0 { -1.0 } else { 1.0 };
            assert!(votes.ratio(i) * expected > 0.9 && votes.weight[i] > 4.0, "point {i}: ratio {} weight {}", votes.ratio(i), votes.weight[i]);
        }
    }

    /// A closed shell: the sphere of radius 0.4 (4,000 points, outward normals) around one of
    /// radius 0.36 (3,240 points, about the same spacing) whose normals point to the centre,
    /// out of the solid between the two; with `inner_wrong`, the inner sphere's point outward.
    /// Also the outer sphere's spacing.
    fn shell(inner_wrong: bool) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, f32) {
        let (mut points, mut normals) = sphere(4000, 0.4);
        let (inner, inner_n) = sphere(3240, 0.36);
        points.extend(inner);
        normals.extend(inner_n.iter().map(|n| if inner_wrong { *n } else { n.map(|c| -c) }));
        let spacing = 0.4 * (4.0 * std::f32::consts::PI / 4000.0).sqrt();
        (points, normals, spacing)
    }

    #[test]
    fn parity_reaches_the_hidden_inner_wall_of_a_closed_shell() {
        for inner_wrong in [false, true] {
            let (points, normals, spacing) = shell(inner_wrong);
            let radii = vec![1.5 * spacing; points.len()];
            let parity = splat_parity_votes(&points, &normals, &radii, spacing, &SplatParams::default(), 0.8);
            let front = splat_visibility_votes(&points, &normals, &radii, spacing, &SplatParams::default());
            for i in 0..points.len() {
                if i < 4000 {
                    assert!(parity.ratio(i) > 0.6, "outer point {i}: {}", parity.ratio(i));
                    continue;
                }
                // no view sees the inner sphere; the two layers in front of its far side and
                // the one in front of its near side say which way it faces (views that graze
                // a sphere merge two layers and miscount: a ratio of about 0.84)
                assert!(front.weight[i] < 1e-3, "inner point {i} is hidden: {}", front.weight[i]);
                assert!(parity.weight[i] > 4.0, "inner point {i}: weight {}", parity.weight[i]);
                let sign = if inner_wrong { -1.0f32 } else { 1.0 };
                assert!(parity.ratio(i) * sign > 0.6, "inner point {i} (wrong: {inner_wrong}): {}", parity.ratio(i));
            }
        }
    }

    #[test]
    fn parity_votes_are_odd_in_the_normals_and_tell_a_thin_wall_s_sides_apart() {
        // the plate one and a half spacings thick, its bottom side first with the top side's
        // normals, then with its own
        let (points, merged) = plate(0.015);
        let radii = vec![0.015; points.len()];
        let right: Vec<[f32; 3]> = merged.iter().enumerate().map(|(i, n)| if i % 2 == 1 { n.map(|c| -c) } else { *n }).collect();
        let params = SplatParams::default();
        let wrong = splat_parity_votes(&points, &merged, &radii, 0.01, &params, 0.8);
        let good = splat_parity_votes(&points, &right, &radii, 0.01, &params, 0.8);
        let inner = |i: usize| points[i][0].abs() < 0.25 && points[i][1].abs() < 0.25;
        for i in (0..points.len()).filter(|&i| inner(i)) {
            assert!(good.ratio(i) > 0.95, "point {i}: {}", good.ratio(i));
            // the bottom's merged normal is its right one turned: the votes turn with it
            if i % 2 == 1 {
                assert!((wrong.vote[i] + good.vote[i]).abs() < 1e-4 && (wrong.weight[i] - good.weight[i]).abs() < 1e-4, "point {i}");
            } else {
                assert_eq!((wrong.vote[i], wrong.weight[i]), (good.vote[i], good.weight[i]), "the layers do not depend on the signs");
            }
        }
    }

    #[test]
    fn a_wall_thinner_than_the_tolerance_counts_as_two_crossings() {
        // a wall 0.2 spacings thick above one 1.5 spacings thick, both with their right
        // normals: seen from above, the thin wall's sides merge into one layer of discs facing
        // both ways, which must count twice for the thick wall's top to face the view (counted
        // once, its worst point's ratio is 0.22)
        let (thin, _) = plate(0.002);
        let (thick, _) = plate(0.015);
        let mut points: Vec<[f32; 3]> = thin.iter().map(|p| [p[0], p[1], p[2] + 0.1]).collect();
        points.extend(thick.iter().map(|p| [p[0], p[1], p[2] - 0.1]));
        let normals: Vec<[f32; 3]> = (0..points.len()).map(|i| if i % 2 == 0 { [0.0, 0.0, 1.0] } else { [0.0, 0.0, -1.0] }).collect();
        let radii = vec![0.015; points.len()];
        let votes = splat_parity_votes(&points, &normals, &radii, 0.01, &SplatParams::default(), 0.8);
        let inner = |i: usize| points[i][0].abs() < 0.25 && points[i][1].abs() < 0.25;
        for i in (thin.len()..points.len()).filter(|&i| inner(i)) {
            assert!(votes.ratio(i) > 0.6, "thick wall's point {i}: {}", votes.ratio(i));
        }
    }

    #[test]
    fn no_spacing_means_no_evidence() {
        let (points, normals) = sphere(100, 0.4);
        let radii = vec![0.0; points.len()];
        assert_eq!(visibility_votes(&points, &normals, 0.0, &VisibilityParams::default()), VisibilityVotes::unseen(100));
        assert_eq!(splat_visibility_votes(&points, &normals, &radii, f32::NAN, &SplatParams::default()), VisibilityVotes::unseen(100));
        assert_eq!(splat_parity_votes(&points, &normals, &radii, f32::NAN, &SplatParams::default(), 0.8), VisibilityVotes::unseen(100));
    }
}
