//! LAS, LAZ, E57 and PCD files written by other programs (laspy / lazrs, pye57 /
//! libE57Format, Open3D, and a byte-by-byte PCL-style writer; see
//! `scripts/make_format_fixtures.py`), checked against what those programs say the files
//! hold (`expected.json`), written back as PLY without losing a digit, recognized by their
//! content, and rejected cleanly when truncated or corrupted (mutations of every reader's
//! input: `fuzz_readers.rs`).

use std::fs;
use std::path::{Path, PathBuf};

use lgsf_io::{
    detect_format, parse_point_cloud, read_point_cloud, read_point_cloud_as, write_point_cloud_ply, ErrorKind,
    Format, PlyEncoding, PointCloud, Precision,
};
use serde_json::Value;
use tempfile::TempDir;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/formats")
}

fn expected(file: &str) -> Value {
    let all: Value = serde_json::from_slice(&fs::read(fixtures().join("expected.json")).unwrap()).unwrap();
    all[file].clone()
}

const FILES: [&str; 7] = [
    "georef.las",
    "georef.laz",
    "two_scans.e57",
    "open3d_ascii.pcd",
    "open3d_binary.pcd",
    "open3d_compressed.pcd",
    "organized.pcd",
];

fn property<'a>(cloud: &'a PointCloud, name: &str) -> &'a lgsf_io::PropertyValues {
    &cloud
        .extra
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no property {name} in {:?}", cloud.extra.iter().map(|p| &p.name).collect::<Vec<_>>()))
        .values
}

fn rows(value: &Value) -> Vec<[f64; 3]> {
    value
        .as_array()
        .unwrap()
        .iter()
        .map(|r| std::array::from_fn(|k| r[k].as_f64().unwrap()))
        .collect()
}

/// Checks a read cloud against `expected.json`: positions within `tolerance` (metres, or
/// the file's units), normals, and every listed property value exactly.
fn check_against_expected(file: &str, cloud: &PointCloud, tolerance: f64) {
    let want = expected(file);
    let n = want["points"].as_u64().unwrap() as usize;
    assert_eq!(cloud.len(), n, "{file}");
    for (i, (got, want)) in cloud.positions.iter().zip(rows(&want["positions"])).enumerate() {
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() <= tolerance, "{file} point {i}: {got:?} vs {want:?}");
        }
    }
    if let Some(normals) = want.get("normals") {
        let got = cloud.normals.as_ref().expect("normals");
        for (g, w) in got.iter().zip(rows(normals)) {
            for k in 0..3 {
                assert!((f64::from(g[k]) - w[k]).abs() < 1e-6, "{file}: normal {g:?} vs {w:?}");
            }
        }
    }
    for (name, values) in want["properties"].as_object().unwrap() {
        let got = property(cloud, name);
        let values = values.as_array().unwrap();
        assert_eq!(got.len(), values.len(), "{file} {name}");
        for (i, v) in values.iter().enumerate() {
            let g = got.get_f64(i).unwrap();
            let w = v.as_f64().unwrap();
            // f32 properties (E57 intensity) hold the writer's f64 values rounded to f32.
            assert!((g - w).abs() <= 1e-6 * w.abs().max(1.0), "{file} {name}[{i}]: {g} vs {w}");
        }
    }
}

#[test]
fn georeferenced_las_and_laz_read_exactly_what_laspy_wrote() {
    for file in ["georef.las", "georef.laz"] {
        let cloud = read_point_cloud(&fixtures().join(file)).unwrap();
        assert_eq!(cloud.precision, Precision::F64);
        // Both sides compute integer * scale + offset in f64 (at most an ulp apart).
        check_against_expected(file, &cloud, 1e-9);
        let names: Vec<_> = cloud.extra.iter().map(|p| p.name.as_str()).collect();
        for wanted in ["intensity", "return_number", "classification", "gps_time", "red", "green", "blue"] {
            assert!(names.contains(&wanted), "{file}: {names:?}");
        }
    }
}

#[test]
fn e57_scans_are_merged_in_world_coordinates() {
    let cloud = read_point_cloud(&fixtures().join("two_scans.e57")).unwrap();
    assert_eq!(cloud.precision, Precision::F64);
    // pye57 stored each scan in its own frame with its pose; the world coordinates were
    // computed by the fixture script with its own rotation matrices.
    check_against_expected("two_scans.e57", &cloud, 1e-9);
    assert_eq!(property(&cloud, "red").len(), 300);
    // Each scan's sensor stood at its pose's translation.
    let sensors = cloud.sensors.as_ref().expect("E57 scans know their sensor");
    assert_eq!(sensors.origins, rows(&expected("two_scans.e57")["sensors"]));
    assert_eq!(sensors.of_point, (0..300).map(|i| u32::from(i >= 150)).collect::<Vec<_>>());
}

#[test]
fn pcd_from_open3d_and_organized_pcl_clouds() {
    // Open3D writes ascii with ten digits, which an f32 field holds to about 2e-7; binary
    // values are exact (the tolerance covers serde_json's last-digit parsing).
    for (file, tolerance) in [("open3d_ascii.pcd", 5e-7), ("open3d_binary.pcd", 1e-12), ("open3d_compressed.pcd", 1e-12)] {
        let cloud = read_point_cloud(&fixtures().join(file)).unwrap();
        assert_eq!(cloud.precision, Precision::F32, "{file}");
        check_against_expected(file, &cloud, tolerance);
    }
    // 240 pixels of which the NaN ones (no return) are left out.
    let cloud = read_point_cloud(&fixtures().join("organized.pcd")).unwrap();
    check_against_expected("organized.pcd", &cloud, 1e-12);
    assert!(cloud.len() < 240);
    let sensors = cloud.sensors.as_ref().expect("a VIEWPOINT other than the identity");
    assert_eq!((sensors.origins.clone(), sensors.of_point.len()), (rows(&expected("organized.pcd")["sensors"]), cloud.len()));
    assert_eq!(read_point_cloud(&fixtures().join("open3d_binary.pcd")).unwrap().sensors, None, "Open3D writes PCL's default viewpoint");
}

#[test]
fn read_from_memory_equals_read_from_file() {
    for file in FILES {
        let path = fixtures().join(file);
        let bytes = fs::read(&path).unwrap();
        let format = detect_format(file, &bytes).unwrap();
        assert_eq!(parse_point_cloud(&bytes, format, file).unwrap(), read_point_cloud(&path).unwrap(), "{file}");
    }
}

#[test]
fn formats_are_recognized_by_content_whatever_the_name() {
    let dir = TempDir::new().unwrap();
    let cases = [
        ("georef.las", Format::Las),
        ("georef.laz", Format::Las),
        ("two_scans.e57", Format::E57),
        ("open3d_ascii.pcd", Format::Pcd),
        ("open3d_binary.pcd", Format::Pcd),
        ("organized.pcd", Format::Pcd),
    ];
    for (file, format) in cases {
        let bytes = fs::read(fixtures().join(file)).unwrap();
        for misleading in ["upload", "scan.xyz", "scan.ply"] {
            assert_eq!(detect_format(misleading, &bytes[..bytes.len().min(4096)]).unwrap(), format, "{file} as {misleading}");
        }
        let path = dir.path().join("upload-0001");
        fs::write(&path, &bytes).unwrap();
        assert_eq!(read_point_cloud(&path).unwrap().len(), expected(file)["points"].as_u64().unwrap() as usize);
    }
    for (name, format) in [("a.LAS", Format::Las), ("a.laz", Format::Las), ("a.E57", Format::E57), ("a.pcd", Format::Pcd)] {
        assert_eq!(detect_format(name, b"").unwrap(), format);
    }
}

#[test]
fn every_format_round_trips_through_ply_without_losing_a_digit() {
    for file in FILES {
        let cloud = read_point_cloud(&fixtures().join(file)).unwrap();
        for encoding in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
            let mut bytes = Vec::new();
            write_point_cloud_ply(&mut bytes, &cloud, encoding).unwrap();
            let back = parse_point_cloud(&bytes, Format::Ply, "back.ply").unwrap();
            // PLY has no place for the sensor positions; everything else comes back.
            assert_eq!(back, PointCloud { sensors: None, ..cloud.clone() }, "{file} {encoding:?}");
        }
    }
}

/// Reads `bytes` as `file` would be read and checks the outcome is a clean answer: a cloud
/// that passed validation, or a malformed/degenerate error naming the file.
fn read_outcome(dir: &TempDir, file: &str, bytes: &[u8]) -> Result<PointCloud, lgsf_io::IoError> {
    let path = dir.path().join("broken");
    fs::write(&path, bytes).unwrap();
    let format = detect_format(file, &bytes[..bytes.len().min(4096)]).unwrap_or(Format::Xyz);
    let result = read_point_cloud_as(&path, format, file);
    if let Err(e) = &result {
        assert!(matches!(e.kind(), ErrorKind::Malformed | ErrorKind::Degenerate | ErrorKind::UnknownFormat), "{e}");
        assert!(e.to_string().starts_with(&format!("{file}: ")), "{e}");
    }
    result
}

#[test]
fn truncated_files_are_malformed_and_say_where() {
    let dir = TempDir::new().unwrap();
    for file in FILES {
        let bytes = fs::read(fixtures().join(file)).unwrap();
        for cut in [0, 3, 40, 200, bytes.len() / 2, bytes.len() - 7] {
            let err = match read_outcome(&dir, file, &bytes[..cut]) {
                Ok(cloud) => panic!("{file} cut at {cut} of {}: read {} points", bytes.len(), cloud.len()),
                Err(e) => e,
            };
            let message = err.to_string();
            assert!(!message.contains("decoder gave up"), "{file} cut at {cut}: the decoder panicked: {message}");
        }
    }
    // Binary formats whose sizes we check name the record or byte where the data stops.
    let las = fs::read(fixtures().join("georef.las")).unwrap();
    let err = read_outcome(&dir, "georef.las", &las[..las.len() - 100]).unwrap_err().to_string();
    assert!(err.contains("point record 297: truncated"), "{err}");
    let pcd = fs::read(fixtures().join("open3d_binary.pcd")).unwrap();
    let err = read_outcome(&dir, "b.pcd", &pcd[..pcd.len() - 100]).unwrap_err().to_string();
    assert!(err.contains("point record 246: truncated"), "{err}");
    let e57 = fs::read(fixtures().join("two_scans.e57")).unwrap();
    let err = read_outcome(&dir, "s.e57", &e57[..5000]).unwrap_err().to_string();
    assert!(err.contains("byte 5000: truncated"), "{err}");
}

#[test]
fn headers_that_claim_more_than_the_file_holds_are_rejected_before_allocating() {
    let dir = TempDir::new().unwrap();
    // LAS: a point count of 2^32 - 1 in a 11 KB file.
    let mut las = fs::read(fixtures().join("georef.las")).unwrap();
    las[107..111].copy_from_slice(&u32::MAX.to_le_bytes());
    if las[25] >= 4 {
        // LAS 1.4 also keeps a 64-bit count at byte 247.
        las[247..255].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    }
    let err = read_outcome(&dir, "big.las", &las).unwrap_err().to_string();
    assert!(err.contains("truncated: the header declares"), "{err}");
    // PCD: POINTS far beyond the data.
    let pcd = fs::read_to_string(fixtures().join("open3d_ascii.pcd")).unwrap();
    let huge = pcd.replacen("POINTS 250", "POINTS 4000000000", 1).replacen("WIDTH 250", "WIDTH 4000000000", 1);
    assert!(read_outcome(&dir, "big.pcd", huge.as_bytes()).is_err());
    let bin = fs::read(fixtures().join("open3d_compressed.pcd")).unwrap();
    let at = bin.windows(23).position(|w| w == b"DATA binary_compressed\n").unwrap() + 23;
    let mut claims = bin.clone();
    claims[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let err = read_outcome(&dir, "c.pcd", &claims).unwrap_err().to_string();
    assert!(err.contains("compressed bytes declared"), "{err}");
    let mut claims = bin;
    claims[at + 4..at + 8].copy_from_slice(&u32::MAX.to_le_bytes());
    let err = read_outcome(&dir, "c.pcd", &claims).unwrap_err().to_string();
    assert!(err.contains("unpacks to 4294967295 bytes"), "{err}");
    // PCD: a COUNT of billions would make as many columns (found by tests/fuzz_readers.rs).
    let counts = pcd.replacen("COUNT 1 1 1 1 1 1 1", "COUNT 1 1 1 1 1 1 4294967295", 1);
    assert_ne!(counts, pcd, "the fixture's COUNT line");
    let err = read_outcome(&dir, "counts.pcd", counts.as_bytes()).unwrap_err().to_string();
    assert!(err.contains("values per point (COUNT); at most 4096"), "{err}");
    // E57: a physical length beyond the file.
    let mut e57 = fs::read(fixtures().join("two_scans.e57")).unwrap();
    e57[16..24].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let err = read_outcome(&dir, "s.e57", &e57).unwrap_err().to_string();
    assert!(err.contains("truncated: the header declares 1099511627776 bytes"), "{err}");
}
