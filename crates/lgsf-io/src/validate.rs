//! Checks that a cloud can be fitted: consistent lengths, finite coordinates, enough
//! points, and a spread that is not a single point or a line.

use crate::cloud::{PointCloud, Precision};
use crate::error::{IoError, Location};

/// The fewest points a cloud may have.
pub const MIN_POINTS: usize = 32;

/// A cloud counts as a line when the RMS distance of its points from their best line is
/// below this fraction of their RMS distance from their centroid. (Lines written as text
/// with six decimals are only straight to about 1e-7 of their length, so the bound is
/// looser than machine precision.)
const LINE_TOLERANCE: f64 = 1e-6;

/// Checks `cloud` and explains the first problem found, naming `display_name`:
/// per-point arrays of the wrong length, no points, NaN or infinite coordinates (counted),
/// fewer than [`MIN_POINTS`] points, all points identical, or all points on one line.
/// Planar clouds are accepted.
pub fn validate_cloud(cloud: &PointCloud, display_name: &str) -> Result<(), IoError> {
    let name = display_name;
    let n = cloud.len();
    if let Some(normals) = &cloud.normals {
        if normals.len() != n {
            return Err(IoError::malformed(
                name,
                Location::File,
                format!("{} normals for {n} points", normals.len()),
            ));
        }
    }
    for e in &cloud.extra {
        if e.values.len() != n {
            return Err(IoError::malformed(
                name,
                Location::File,
                format!(
                    "property \"{}\" has {} values for {n} points",
                    e.name,
                    e.values.len()
                ),
            ));
        }
    }
    if n == 0 {
        return Err(IoError::degenerate(name, "the cloud has no points"));
    }
    let mut bad = 0usize;
    let mut first_bad = None;
    for (i, p) in cloud.positions.iter().enumerate() {
        if !p.iter().all(|c| c.is_finite()) {
            bad += 1;
            first_bad.get_or_insert(i);
        }
    }
    if let Some(first) = first_bad {
        let what = if bad == 1 { "point has" } else { "points have" };
        return Err(IoError::malformed(
            name,
            Location::File,
            format!("{bad} {what} NaN or infinite coordinates (first: point {first})"),
        ));
    }
    if n < MIN_POINTS {
        return Err(IoError::degenerate(
            name,
            format!("{n} points, at least {MIN_POINTS} are needed"),
        ));
    }
    match spread(&cloud.positions, cloud.precision) {
        Spread::Point => Err(IoError::degenerate(
            name,
            format!("all {n} points are identical"),
        )),
        Spread::Line => Err(IoError::degenerate(name, "all points lie on one line")),
        Spread::Ok => Ok(()),
    }
}

enum Spread {
    Point,
    Line,
    Ok,
}

fn spread(points: &[[f64; 3]], precision: Precision) -> Spread {
    let first = points[0];
    if points.iter().all(|p| *p == first) {
        return Spread::Point;
    }
    // Work in coordinates scaled to [-1, 1] so squares cannot overflow.
    let scale = points.iter().flatten().fold(0.0f64, |m, c| m.max(c.abs()));
    let inv = 1.0 / scale;
    let n = points.len() as f64;
    let mut centroid = [0.0f64; 3];
    for p in points {
        for k in 0..3 {
            centroid[k] += p[k] * inv;
        }
    }
    centroid = centroid.map(|c| c / n);
    let rel = |p: &[f64; 3]| {
        [
            p[0] * inv - centroid[0],
            p[1] * inv - centroid[1],
            p[2] * inv - centroid[2],
        ]
    };
    // For points on a line, the point farthest from the centroid lies on it, so the
    // direction to it is the line's direction; for any other cloud, distances from any
    // line through the centroid are at least those from the best one.
    let mut total = 0.0;
    let mut far = [0.0f64; 3];
    let mut far_d2 = 0.0;
    for p in points {
        let d = rel(p);
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        total += d2;
        if d2 > far_d2 {
            far_d2 = d2;
            far = d;
        }
    }
    let len = far_d2.sqrt();
    let dir = far.map(|c| c / len);
    let mut off_line = 0.0;
    for p in points {
        let d = rel(p);
        let t = d[0] * dir[0] + d[1] * dir[1] + d[2] * dir[2];
        let r = [d[0] - t * dir[0], d[1] - t * dir[1], d[2] - t * dir[2]];
        off_line += r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    }
    // Rounding of the stored coordinates (relative to `scale`, i.e. 1 here) alone moves
    // points off their line by about one machine epsilon.
    let eps = match precision {
        Precision::F32 => f64::from(f32::EPSILON),
        Precision::F64 => f64::EPSILON,
    };
    let rms_off = (off_line / n).sqrt();
    let rms = (total / n).sqrt();
    if rms_off <= (LINE_TOLERANCE * rms).max(2.0 * eps) {
        Spread::Line
    } else {
        Spread::Ok
    }
}
