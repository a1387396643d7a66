//! `preview.ply`, the small copy of a job's clouds that the dashboard's 3D view loads: at
//! most [`MAX_LAYER_POINTS`] points of the input cloud with their fitted normals (layer 0)
//! and as many of the denoised cloud with its normals (layer 1), float32, so that a cloud of
//! millions of points is looked at through a few megabytes.

use lgsf_io::{PointCloud, Precision, PropertyValues, VertexProperty};
use std::path::Path;

/// The result file's name.
pub const PREVIEW_FILE: &str = "preview.ply";

/// Points kept of each cloud.
pub const MAX_LAYER_POINTS: usize = 60_000;

/// The vertex property telling the layers apart: 0 input, 1 denoised.
pub const LAYER_PROPERTY: &str = "layer";

/// At most `keep` indices of `0..n`, evenly spread over the input order, ascending.
fn evenly_spread(n: usize, keep: usize) -> Vec<usize> {
    if n <= keep {
        return (0..n).collect();
    }
    (0..keep).map(|j| j * n / keep).collect()
}

/// The center of the bounding box of `points` (the origin for none).
fn box_center(points: &[[f64; 3]]) -> [f64; 3] {
    if points.is_empty() {
        return [0.0; 3];
    }
    let mut center = [0.0; 3];
    for (axis, c) in center.iter_mut().enumerate() {
        let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[axis]), hi.max(p[axis])));
        *c = 0.5 * (lo + hi);
    }
    center
}

/// The preview cloud of a fit: the input `positions` with their `normals`, then the
/// `denoised` cloud if there is one, each cut to [`MAX_LAYER_POINTS`], moved by minus the
/// returned offset (the center of the input's bounding box), so that float32 keeps them
/// exact however far from the origin the cloud lies.
pub fn preview_cloud(positions: &[[f64; 3]], normals: &[[f32; 3]], denoised: Option<&PointCloud>) -> (PointCloud, [f64; 3]) {
    let offset = box_center(positions);
    let mut cloud = PointCloud { precision: Precision::F32, ..PointCloud::default() };
    let (mut kept_normals, mut layers) = (Vec::new(), Vec::new());
    let mut add = |points: &[[f64; 3]], directions: Option<&[[f32; 3]]>, layer: u8| {
        for i in evenly_spread(points.len(), MAX_LAYER_POINTS) {
            let p = points[i];
            cloud.positions.push([p[0] - offset[0], p[1] - offset[1], p[2] - offset[2]]);
            kept_normals.push(directions.and_then(|d| d.get(i).copied()).unwrap_or([0.0; 3]));
            layers.push(layer);
        }
    };
    add(positions, Some(normals), 0);
    if let Some(denoised) = denoised {
        add(&denoised.positions, denoised.normals.as_deref(), 1);
    }
    cloud.normals = Some(kept_normals);
    cloud.extra.push(VertexProperty { name: LAYER_PROPERTY.to_owned(), values: PropertyValues::U8(layers) });
    (cloud, offset)
}

/// The header comment that records the preview's offset.
fn offset_comment(offset: [f64; 3]) -> String {
    format!("offset {:?} {:?} {:?}", offset[0], offset[1], offset[2])
}

/// Writes `preview.ply` of a fit into `dir`; returns the artifact to list with the results.
pub fn write_preview(input: &PointCloud, output: &lgsf_fit::FitOutput, dir: &Path) -> std::io::Result<lgsf_fit::Artifact> {
    let (cloud, offset) = preview_cloud(&input.positions, &output.normals, output.denoised.as_ref());
    let path = dir.join(PREVIEW_FILE);
    let comments = [offset_comment(offset)];
    lgsf_io::write_atomically(&path, |w| {
        lgsf_io::write_point_cloud_ply_with_comments(w, &cloud, lgsf_io::PlyEncoding::BinaryLittleEndian, &comments)
    })?;
    Ok(lgsf_fit::Artifact { name: PREVIEW_FILE.to_owned(), bytes: std::fs::metadata(&path)?.len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evenly_spread_keeps_all_of_a_small_cloud_and_spreads_over_a_big_one() {
        assert_eq!(evenly_spread(3, 10), vec![0, 1, 2]);
        assert_eq!(evenly_spread(10, 5), vec![0, 2, 4, 6, 8]);
        let picked = evenly_spread(1_000_003, 1000);
        assert_eq!(picked.len(), 1000);
        assert!(picked.windows(2).all(|w| w[1] > w[0] && w[1] - w[0] <= 1001));
        assert!(*picked.last().unwrap() >= 1_000_003 - 1001);
    }

    #[test]
    fn a_far_away_cloud_is_centered_and_its_offset_recorded() {
        // UTM-like coordinates: float32 alone would round them to half a metre
        let positions = vec![[500_000.125, 5_400_000.25, 100.0], [500_002.125, 5_400_004.25, 102.0]];
        let (cloud, offset) = preview_cloud(&positions, &[[0.0, 0.0, 1.0]; 2], None);
        assert_eq!(offset, [500_001.125, 5_400_002.25, 101.0]);
        assert_eq!(cloud.positions, vec![[-1.0, -2.0, -1.0], [1.0, 2.0, 1.0]]);
        let mut bytes = Vec::new();
        let comments = [offset_comment(offset)];
        lgsf_io::write_point_cloud_ply_with_comments(&mut bytes, &cloud, lgsf_io::PlyEncoding::BinaryLittleEndian, &comments).unwrap();
        let header = String::from_utf8_lossy(&bytes[..200]);
        assert!(header.contains("comment offset 500001.125 5400002.25 101.0\n"), "{header}");
    }

    #[test]
    fn the_preview_holds_both_layers_with_their_normals_and_reads_back() {
        let positions: Vec<[f64; 3]> = (0..100_000).map(|i| [f64::from(i), 0.0, 1.0]).collect();
        let normals = vec![[0.0f32, 0.0, 1.0]; positions.len()];
        let denoised = PointCloud {
            positions: vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
            normals: Some(vec![[1.0, 0.0, 0.0]; 2]),
            ..PointCloud::default()
        };
        let (cloud, offset) = preview_cloud(&positions, &normals, Some(&denoised));
        assert_eq!(offset, [49_999.5, 0.0, 1.0]);
        let mut bytes = Vec::new();
        lgsf_io::write_point_cloud_ply(&mut bytes, &cloud, lgsf_io::PlyEncoding::BinaryLittleEndian).unwrap();
        let back = lgsf_io::parse_point_cloud(&bytes, lgsf_io::Format::Ply, "p.ply").unwrap();
        assert_eq!(back.len(), MAX_LAYER_POINTS + 2);
        let layers = back.extra.iter().find(|p| p.name == LAYER_PROPERTY).expect("layer property");
        let PropertyValues::U8(layers) = &layers.values else { panic!("layer is uchar") };
        assert_eq!(layers.iter().filter(|&&l| l == 0).count(), MAX_LAYER_POINTS);
        assert_eq!(&layers[MAX_LAYER_POINTS..], &[1, 1]);
        let back_normals = back.normals.unwrap();
        assert_eq!(back_normals[0], [0.0, 0.0, 1.0]);
        assert_eq!(back_normals[MAX_LAYER_POINTS + 1], [1.0, 0.0, 0.0]);
        assert_eq!(back.positions[MAX_LAYER_POINTS], [1.0 - 49_999.5, 2.0, 2.0]);
        // every kept input point is an input point, spread to the end of the cloud
        assert!(back.positions[..MAX_LAYER_POINTS].iter().all(|p| (p[0] + 49_999.5).fract() == 0.0 && p[2] == 0.0));
        assert!(back.positions[MAX_LAYER_POINTS - 1][0] + 49_999.5 > 99_000.0);
        // float32: 3 positions + 3 normals + 1 layer byte per point, after the header
        assert!(bytes.len() < (MAX_LAYER_POINTS + 2) * 25 + 400);
    }
}
