//! Reading and writing every supported format through the public API, and every rejected
//! input producing the right error kind and a message that names the file and the place.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use lgsf_io::{
    detect_format, parse_point_cloud, read_mesh_ply, read_pcpnet_normals, read_pcpnet_pidx,
    read_pcpnet_points, read_point_cloud, read_point_cloud_as, read_shape_list, validate_cloud,
    write_atomically, write_mesh_obj, write_mesh_ply, write_point_cloud_ply, ErrorKind, Format,
    IoError, PlyEncoding, PointCloud, Precision, PropertyValues, TriangleMesh, VertexProperty,
    MIN_POINTS,
};
use tempfile::TempDir;

const ENCODINGS: [PlyEncoding; 3] = [
    PlyEncoding::Ascii,
    PlyEncoding::BinaryLittleEndian,
    PlyEncoding::BinaryBigEndian,
];

fn write_file(dir: &TempDir, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.path().join(name);
    fs::write(&path, bytes).unwrap();
    path
}

/// `n` points spread over a sphere (f32-exact), unit normals, awkward magnitudes included.
fn sphere(n: usize) -> (Vec<[f64; 3]>, Vec<[f32; 3]>) {
    let mut positions = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for i in 0..n {
        let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
        let r = (1.0 - z * z).sqrt();
        let phi = i as f64 * 2.399_963_229_728_653;
        let d = [r * phi.cos(), r * phi.sin(), z];
        let radius = if i == 1 {
            1.0e-7
        } else if i == 2 {
            3.0e5
        } else {
            1.5
        };
        positions.push(d.map(|c| (c * radius + 0.25) as f32 as f64));
        normals.push(d.map(|c| c as f32));
    }
    (positions, normals)
}

fn rich_cloud(n: usize, precision: Precision) -> PointCloud {
    let (mut positions, normals) = sphere(n);
    if precision == Precision::F64 {
        // Values that need every bit of a double.
        for (i, p) in positions.iter_mut().enumerate() {
            p[0] += (i as f64 + 1.0) * 1.0e-12 + std::f64::consts::PI * 1e-9;
        }
    }
    let u8s =
        |k: usize| PropertyValues::U8((0..n).map(|i| ((i * 37 + k * 91) % 256) as u8).collect());
    PointCloud {
        positions,
        normals: Some(normals),
        extra: vec![
            VertexProperty {
                name: "red".into(),
                values: u8s(0),
            },
            VertexProperty {
                name: "green".into(),
                values: u8s(1),
            },
            VertexProperty {
                name: "blue".into(),
                values: u8s(2),
            },
            VertexProperty {
                name: "intensity".into(),
                values: PropertyValues::F32((0..n).map(|i| i as f32 * 0.1 - 1.0e-3).collect()),
            },
        ],
        precision,
        sensors: None,
    }
}

fn ply_bytes(cloud: &PointCloud, encoding: PlyEncoding) -> Vec<u8> {
    let mut out = Vec::new();
    write_point_cloud_ply(&mut out, cloud, encoding).unwrap();
    out
}

/// Asserts the error's kind and that its message contains every fragment.
#[track_caller]
fn assert_error(result: Result<PointCloud, IoError>, kind: ErrorKind, fragments: &[&str]) {
    let err = result.expect_err("input should be rejected");
    let message = err.to_string();
    assert_eq!(err.kind(), kind, "wrong kind for: {message}");
    for fragment in fragments {
        assert!(
            message.contains(fragment),
            "{message:?} does not contain {fragment:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// PLY point clouds
// ---------------------------------------------------------------------------------------

#[test]
fn point_cloud_round_trips_through_every_encoding_and_precision() {
    let dir = TempDir::new().unwrap();
    for precision in [Precision::F32, Precision::F64] {
        let cloud = rich_cloud(100, precision);
        for encoding in ENCODINGS {
            let bytes = ply_bytes(&cloud, encoding);
            let path = write_file(&dir, "scan.ply", &bytes);
            let back = read_point_cloud(&path)
                .unwrap_or_else(|e| panic!("{encoding:?} {precision:?}: {e}"));
            assert_eq!(back, cloud, "{encoding:?} {precision:?}");
        }
    }
}

#[test]
fn written_header_is_the_documented_one() {
    let cloud = rich_cloud(40, Precision::F64);
    let bytes = ply_bytes(&cloud, PlyEncoding::BinaryLittleEndian);
    let header_end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = std::str::from_utf8(&bytes[..header_end]).unwrap();
    assert_eq!(
        header,
        "ply\nformat binary_little_endian 1.0\ncomment written by lgsf\nelement vertex 40\n\
         property double x\nproperty double y\nproperty double z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float intensity\nend_header\n"
    );
    // 3 doubles + 3 floats + 3 uchars + 1 float per vertex.
    assert_eq!(bytes.len() - header_end, 40 * (24 + 12 + 3 + 4));

    let plain = PointCloud::from_positions(sphere(40).0);
    let bytes = ply_bytes(&plain, PlyEncoding::Ascii);
    let text = String::from_utf8(bytes).unwrap();
    assert!(text.starts_with(
        "ply\nformat ascii 1.0\ncomment written by lgsf\nelement vertex 40\n\
         property float x\nproperty float y\nproperty float z\nend_header\n"
    ));
    assert_eq!(text.lines().count(), 8 + 40);
}

#[test]
fn writer_rejects_inconsistent_clouds() {
    let mut cloud = rich_cloud(40, Precision::F32);
    cloud.normals.as_mut().unwrap().pop();
    let err = write_point_cloud_ply(Vec::new(), &cloud, PlyEncoding::Ascii).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    let mut cloud = rich_cloud(40, Precision::F32);
    cloud.extra[0].name = "nx".into();
    assert!(write_point_cloud_ply(Vec::new(), &cloud, PlyEncoding::Ascii).is_err());
}

/// A hand-written ascii PLY: a face element before the vertices, a list property and
/// assorted scalar types on the vertices, an edge and another element after them.
fn handwritten_ascii(n: usize, line_end: &str) -> String {
    let mut s = String::new();
    for line in [
        "ply",
        "format ascii 1.0",
        "comment made by hand",
        "obj_info generated for a test",
        "element face 2",
        "property list uchar int vertex_indices",
        "property uchar flags",
        &format!("element vertex {n}"),
        "property float32 x",
        "property char tag",
        "property float y",
        "property list uint8 float32 weights",
        "property float z",
        "property float nx",
        "property float ny",
        "property float nz",
        "property ushort id",
        "property int offset",
        "property uint big",
        "property short small",
        "property double quality",
        "element edge 1",
        "property int vertex1",
        "property int vertex2",
        "end_header",
    ] {
        s.push_str(line);
        s.push_str(line_end);
    }
    write!(s, "3 0 1 2 7{line_end}4 0 1 2 3 9{line_end}").unwrap();
    let (positions, normals) = sphere(n);
    for (i, (p, nr)) in positions.iter().zip(&normals).enumerate() {
        let weights = if i % 2 == 0 {
            "0".to_string()
        } else {
            "2 0.5 0.25".to_string()
        };
        write!(
            s,
            "{:?} {} {:?} {weights} {:?}   {:?}\t{:?} {:?} {} {} {} {} {}{line_end}",
            p[0] as f32,
            i as i64 % 100 - 50,
            p[1] as f32,
            p[2] as f32,
            nr[0],
            nr[1],
            nr[2],
            i,
            -(i as i64),
            4_000_000_000u32 - i as u32,
            -300 + i as i64,
            i as f64 / 3.0,
        )
        .unwrap();
    }
    write!(s, "0 1{line_end}").unwrap();
    s
}

#[test]
fn ascii_ply_with_elements_around_the_vertices() {
    let dir = TempDir::new().unwrap();
    let n = 40;
    let (positions, normals) = sphere(n);
    for line_end in ["\n", "\r\n"] {
        let path = write_file(&dir, "hand.ply", handwritten_ascii(n, line_end));
        let cloud = read_point_cloud(&path).unwrap();
        assert_eq!(cloud.positions, positions);
        assert_eq!(cloud.normals.as_deref(), Some(&normals[..]));
        assert_eq!(cloud.precision, Precision::F32);
        let names: Vec<&str> = cloud.extra.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(
            names,
            ["tag", "id", "offset", "big", "small", "quality"],
            "list property is dropped"
        );
        assert_eq!(
            cloud.extra[0].values,
            PropertyValues::I8((0..n as i64).map(|i| (i % 100 - 50) as i8).collect())
        );
        assert_eq!(
            cloud.extra[1].values,
            PropertyValues::U16((0..n as u16).collect())
        );
        assert_eq!(
            cloud.extra[2].values,
            PropertyValues::I32((0..n as i32).map(|i| -i).collect())
        );
        assert_eq!(
            cloud.extra[3].values,
            PropertyValues::U32((0..n as u32).map(|i| 4_000_000_000 - i).collect())
        );
        assert_eq!(
            cloud.extra[4].values,
            PropertyValues::I16((0..n as i16).map(|i| i - 300).collect())
        );
        assert_eq!(
            cloud.extra[5].values,
            PropertyValues::F64((0..n).map(|i| i as f64 / 3.0).collect())
        );

        // The same file re-encoded keeps every kept property.
        for encoding in ENCODINGS {
            let again =
                parse_point_cloud(&ply_bytes(&cloud, encoding), Format::Ply, "again.ply").unwrap();
            assert_eq!(again, cloud, "{encoding:?}");
        }
    }
}

/// Builds a big-endian binary PLY byte by byte: a face element (with a list) before the
/// vertices, double positions, a uchar and a short, a list on the vertices, and a
/// trailing element.
fn handmade_big_endian(n: usize) -> (Vec<u8>, Vec<[f64; 3]>) {
    let mut b = Vec::new();
    b.extend_from_slice(
        format!(
            "ply\r\nformat binary_big_endian 1.0\r\ncomment by hand\r\nelement face 2\r\n\
             property list uchar uint vertex_indices\r\nelement vertex {n}\r\nproperty double x\r\n\
             property uchar label\r\nproperty double y\r\nproperty double z\r\n\
             property list ushort short junk\r\nproperty short temp\r\nelement extra 1\r\n\
             property float value\r\nend_header\r\n"
        )
        .as_bytes(),
    );
    for face in [&[0u32, 1, 2][..], &[3, 4, 5, 6]] {
        b.push(face.len() as u8);
        for v in face {
            b.extend_from_slice(&v.to_be_bytes());
        }
    }
    let (mut positions, _) = sphere(n);
    for (i, p) in positions.iter_mut().enumerate() {
        p[2] += 1.0e-10 * i as f64; // not representable as f32
        b.extend_from_slice(&p[0].to_be_bytes());
        b.push(i as u8);
        b.extend_from_slice(&p[1].to_be_bytes());
        b.extend_from_slice(&p[2].to_be_bytes());
        let junk = (i % 3) as u16;
        b.extend_from_slice(&junk.to_be_bytes());
        for k in 0..junk {
            b.extend_from_slice(&(k as i16 - 7).to_be_bytes());
        }
        b.extend_from_slice(&(-(i as i16) * 100).to_be_bytes());
    }
    b.extend_from_slice(&1.5f32.to_be_bytes());
    (b, positions)
}

#[test]
fn handmade_big_endian_binary_is_read() {
    let dir = TempDir::new().unwrap();
    let n = 50;
    let (bytes, positions) = handmade_big_endian(n);
    let path = write_file(&dir, "be.PLY", &bytes);
    let cloud = read_point_cloud(&path).unwrap();
    assert_eq!(cloud.positions, positions);
    assert_eq!(cloud.precision, Precision::F64);
    assert_eq!(cloud.normals, None);
    assert_eq!(
        cloud.extra,
        vec![
            VertexProperty {
                name: "label".into(),
                values: PropertyValues::U8((0..n).map(|i| i as u8).collect())
            },
            VertexProperty {
                name: "temp".into(),
                values: PropertyValues::I16((0..n).map(|i| -(i as i16) * 100).collect())
            },
        ]
    );
}

#[test]
fn large_binary_cloud_reads_quickly() {
    let n = 300_000;
    let mut cloud = rich_cloud(n, Precision::F32);
    cloud.extra.truncate(3);
    let bytes = ply_bytes(&cloud, PlyEncoding::BinaryLittleEndian);
    let start = std::time::Instant::now();
    let back = parse_point_cloud(&bytes, Format::Ply, "big.ply").unwrap();
    let elapsed = start.elapsed();
    assert_eq!(back.len(), n);
    assert_eq!(back.positions[n - 1], cloud.positions[n - 1]);
    // The dev profile is optimized; release is several times faster still.
    assert!(
        elapsed.as_secs_f64() < 2.0,
        "reading {n} points took {elapsed:?}"
    );
    eprintln!("binary PLY, {n} points: {elapsed:?}");

    let ascii = ply_bytes(&cloud, PlyEncoding::Ascii);
    let start = std::time::Instant::now();
    assert_eq!(
        parse_point_cloud(&ascii, Format::Ply, "big.ply").unwrap(),
        back
    );
    let elapsed = start.elapsed();
    assert!(
        elapsed.as_secs_f64() < 5.0,
        "reading {n} ascii points took {elapsed:?}"
    );
    eprintln!("ascii PLY, {n} points: {elapsed:?}");

    let mut xyz = String::new();
    for p in &cloud.positions {
        writeln!(xyz, "{:?} {:?} {:?}", p[0], p[1], p[2]).unwrap();
    }
    let start = std::time::Instant::now();
    assert_eq!(
        parse_point_cloud(xyz.as_bytes(), Format::Xyz, "big.xyz")
            .unwrap()
            .positions,
        cloud.positions
    );
    let elapsed = start.elapsed();
    assert!(
        elapsed.as_secs_f64() < 5.0,
        "reading {n} xyz points took {elapsed:?}"
    );
    eprintln!("XYZ, {n} points: {elapsed:?}");
}

// ---------------------------------------------------------------------------------------
// XYZ
// ---------------------------------------------------------------------------------------

fn xyz_text(n: usize, sep: &str, columns: usize) -> (String, Vec<[f64; 3]>) {
    let (positions, normals) = sphere(n);
    let mut s = String::new();
    for (i, (p, nr)) in positions.iter().zip(&normals).enumerate() {
        let mut cols: Vec<String> = p.iter().map(|c| format!("{c:?}")).collect();
        match columns {
            3 => {}
            6 => cols.extend(nr.iter().map(|c| format!("{c:?}"))),
            k => cols.extend((3..k).map(|j| format!("{}", i * 10 + j))),
        }
        s.push_str(&cols.join(sep));
        s.push('\n');
    }
    (s, positions)
}

#[test]
fn xyz_separators_comments_and_count_line() {
    let dir = TempDir::new().unwrap();
    for (name, sep) in [
        ("a.xyz", " "),
        ("b.txt", "\t"),
        ("c.pts", ","),
        ("d.asc", ", "),
        ("e.XYZ", "  \t "),
    ] {
        let (body, positions) = xyz_text(40, sep, 3);
        let text = format!(
            "# exported\n// another comment\n\n40\n{}\n\n# trailing\n",
            body.replace('\n', "\r\n")
        );
        let cloud = read_point_cloud(&write_file(&dir, name, text))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(cloud.positions, positions, "{name}");
        assert_eq!(cloud.normals, None);
        assert!(cloud.extra.is_empty());
        assert_eq!(cloud.precision, Precision::F64);
    }
}

#[test]
fn xyz_six_columns_are_normals_and_others_are_extra_fields() {
    let dir = TempDir::new().unwrap();
    let (text, positions) = xyz_text(40, " ", 6);
    let cloud = read_point_cloud(&write_file(&dir, "n.xyzn", text)).unwrap();
    assert_eq!(cloud.positions, positions);
    assert_eq!(cloud.normals.as_deref(), Some(&sphere(40).1[..]));
    assert!(cloud.extra.is_empty());

    let (text, positions) = xyz_text(40, " ", 7);
    let cloud = read_point_cloud(&write_file(&dir, "leica.pts", format!("40\n{text}"))).unwrap();
    assert_eq!(cloud.positions, positions);
    assert_eq!(cloud.normals, None);
    let names: Vec<&str> = cloud.extra.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, ["field3", "field4", "field5", "field6"]);
    assert_eq!(
        cloud.extra[1].values,
        PropertyValues::F64((0..40).map(|i| (i * 10 + 4) as f64).collect())
    );
}

#[test]
fn read_as_uses_the_given_format_and_name() {
    let dir = TempDir::new().unwrap();
    let (text, positions) = xyz_text(40, " ", 3);
    let path = write_file(&dir, "upload-0001", &text);
    let cloud = read_point_cloud_as(&path, Format::Xyz, "scan.xyz").unwrap();
    assert_eq!(cloud.positions, positions);
    let err = read_point_cloud_as(&path, Format::Ply, "scan.ply").unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Malformed);
    assert!(err.to_string().starts_with("scan.ply: line 1: "), "{err}");
    // Without an extension the content decides.
    assert_eq!(read_point_cloud(&path).unwrap().positions, positions);
}

#[test]
fn format_detection() {
    assert_eq!(detect_format("a.PLY", b"").unwrap(), Format::Ply);
    assert_eq!(detect_format("dir.v2/a.Xyz", b"").unwrap(), Format::Xyz);
    for name in ["a.txt", "a.pts", "a.xyzn", "a.asc"] {
        assert_eq!(
            detect_format(name, b"ply\n").unwrap(),
            Format::Ply,
            "a signature in the content wins over the extension"
        );
        assert_eq!(detect_format(name, b"").unwrap(), Format::Xyz);
    }
    assert_eq!(
        detect_format("upload", b"ply\r\nformat ascii 1.0\r\n").unwrap(),
        Format::Ply
    );
    assert_eq!(
        detect_format("scan.dat", b"ply\nformat binary_little_endian 1.0\n").unwrap(),
        Format::Ply
    );
    assert_eq!(
        detect_format("scan.dat", b"# comment\n1.0 2.0 3.0\n4 5 6\n").unwrap(),
        Format::Xyz
    );
    assert_eq!(
        detect_format("scan.dat", b"1000\n1,2,3,4\n").unwrap(),
        Format::Xyz
    );
    assert_eq!(
        detect_format("scan", b"0.1 0.2 0.3 0.4 0.").unwrap(),
        Format::Xyz
    );
    for head in [
        &b""[..],
        b"hello world again",
        b"1 2\n",
        b"\x89PNG\r\n",
        b"plyx\n",
    ] {
        let err = detect_format("scan.dat", head).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::UnknownFormat);
        assert_eq!(
            err.to_string(),
            "scan.dat: unknown point-cloud format (expected PLY, XYZ text, LAS/LAZ, E57 or PCD)"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Rejected input
// ---------------------------------------------------------------------------------------

fn ascii_ply(n_declared: usize, rows: &[String]) -> String {
    format!(
        "ply\nformat ascii 1.0\nelement vertex {n_declared}\nproperty float x\nproperty float y\nproperty float z\nend_header\n{}",
        rows.iter().map(|r| format!("{r}\n")).collect::<String>()
    )
}

fn sphere_rows(n: usize) -> Vec<String> {
    sphere(n)
        .0
        .iter()
        .map(|p| format!("{} {} {}", p[0], p[1], p[2]))
        .collect()
}

#[test]
fn empty_files_and_empty_clouds() {
    let dir = TempDir::new().unwrap();
    for name in ["scan.ply", "scan.xyz"] {
        assert_error(
            read_point_cloud(&write_file(&dir, name, "")),
            ErrorKind::Malformed,
            &[name, "empty"],
        );
    }
    let path = write_file(&dir, "scan.ply", ascii_ply(0, &[]));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Degenerate,
        &["scan.ply: ", "no points"],
    );
    let path = write_file(&dir, "scan.xyz", "# only a comment\n\n");
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Degenerate,
        &["scan.xyz: ", "no points"],
    );
    let path = write_file(&dir, "scan.unknown", "");
    assert_error(
        read_point_cloud(&path),
        ErrorKind::UnknownFormat,
        &["scan.unknown: unknown point-cloud format"],
    );
    let missing = dir.path().join("missing.ply");
    assert_error(
        read_point_cloud(&missing),
        ErrorKind::Io,
        &["missing.ply: "],
    );
}

#[test]
fn missing_coordinates() {
    let dir = TempDir::new().unwrap();
    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n";
    let path = write_file(&dir, "scan.ply", text);
    assert_eq!(
        read_point_cloud(&path).unwrap_err().to_string(),
        "scan.ply: vertex element has no \"z\" property"
    );
    let text = "ply\nformat ascii 1.0\nelement point 1\nproperty float x\nend_header\n1\n";
    assert_error(
        read_point_cloud(&write_file(&dir, "scan.ply", text)),
        ErrorKind::Malformed,
        &["no vertex element"],
    );
}

#[test]
fn non_finite_coordinates_are_counted() {
    let dir = TempDir::new().unwrap();
    let mut rows = sphere_rows(40);
    rows[17] = "nan 0 0".into();
    rows[20] = "0 inf 0".into();
    rows[31] = "0 0 -inf".into();
    let path = write_file(&dir, "scan.ply", ascii_ply(40, &rows));
    let err = read_point_cloud(&path).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Malformed);
    assert_eq!(
        err.to_string(),
        "scan.ply: 3 points have NaN or infinite coordinates (first: point 17)"
    );
    let path = write_file(&dir, "scan.xyz", rows.join("\n"));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.xyz: 3 points have NaN"],
    );
}

#[test]
fn too_few_points() {
    let dir = TempDir::new().unwrap();
    let path = write_file(&dir, "scan.xyz", sphere_rows(12).join("\n"));
    let err = read_point_cloud(&path).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Degenerate);
    assert_eq!(
        err.to_string(),
        "scan.xyz: 12 points, at least 32 are needed"
    );
    let path = write_file(&dir, "ok.xyz", sphere_rows(MIN_POINTS).join("\n"));
    assert_eq!(read_point_cloud(&path).unwrap().len(), MIN_POINTS);
}

#[test]
fn identical_and_collinear_points() {
    let dir = TempDir::new().unwrap();
    let same: Vec<String> = (0..40).map(|_| "1.5 -2 3".to_string()).collect();
    let path = write_file(&dir, "scan.ply", ascii_ply(40, &same));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Degenerate,
        &["scan.ply: all 40 points are identical"],
    );

    // On a line, far from the origin, unevenly spaced; in f32 (PLY) and f64 (XYZ).
    let line: Vec<[f64; 3]> = (0..40)
        .map(|i| (i * i) as f64 * 0.01)
        .map(|t| [1000.0 + t, 2.0 * t - 5.0, -0.5 * t])
        .collect();
    let rows: Vec<String> = line
        .iter()
        .map(|p| format!("{} {} {}", p[0] as f32, p[1] as f32, p[2] as f32))
        .collect();
    let path = write_file(&dir, "scan.ply", ascii_ply(40, &rows));
    let err = read_point_cloud(&path).unwrap_err();
    assert_eq!(
        (err.kind(), err.to_string()),
        (
            ErrorKind::Degenerate,
            "scan.ply: all points lie on one line".into()
        )
    );
    let rows: Vec<String> = line
        .iter()
        .map(|p| format!("{:?} {:?} {:?}", p[0], p[1], p[2]))
        .collect();
    let path = write_file(&dir, "scan.xyz", rows.join("\n"));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Degenerate,
        &["scan.xyz: all points lie on one line"],
    );
    // Two distinct positions are a line too.
    let mut two = PointCloud::from_positions(vec![[0.0; 3]; 40]);
    two.positions[39] = [1.0, 1.0, 1.0];
    assert_eq!(
        validate_cloud(&two, "two").unwrap_err().kind(),
        ErrorKind::Degenerate
    );

    // A thin but real strip, and a plane, are fine.
    let strip: Vec<[f64; 3]> = (0..40)
        .map(|i| [i as f64, 1.0e-4 * (i % 2) as f64, 0.0])
        .collect();
    validate_cloud(&PointCloud::from_positions(strip), "strip").unwrap();
    let plane: Vec<[f64; 3]> = (0..40)
        .map(|i| [(i % 7) as f64, (i / 7) as f64, 0.0])
        .collect();
    validate_cloud(&PointCloud::from_positions(plane), "plane").unwrap();
}

#[test]
fn malformed_headers_name_the_line() {
    let dir = TempDir::new().unwrap();
    let cases: [(&str, &str); 6] = [
        (
            "ply\nformat ascii 1.0\nelement vertex x\nend_header\n",
            "line 3: bad element count \"x\"",
        ),
        (
            "ply\nformat ascii 2.0\nend_header\n",
            "line 2: unsupported PLY version",
        ),
        (
            "ply\nformat utf16 1.0\nend_header\n",
            "line 2: unknown PLY format \"utf16\"",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float\nend_header\n",
            "line 4: bad property line",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nfoo bar\nend_header\n",
            "line 4: unexpected PLY header line",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
            "no end_header",
        ),
    ];
    for (text, fragment) in cases {
        let path = write_file(&dir, "scan.ply", text);
        assert_error(
            read_point_cloud(&path),
            ErrorKind::Malformed,
            &["scan.ply: ", fragment],
        );
    }
    let path = write_file(&dir, "scan.ply", "1 2 3\n");
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.ply: line 1: not a PLY file"],
    );
}

#[test]
fn bad_numbers_name_the_line() {
    let dir = TempDir::new().unwrap();
    let mut rows = sphere_rows(40);
    rows[4] = "0.5 abc 1".into();
    let path = write_file(&dir, "scan.ply", ascii_ply(40, &rows));
    // 7 header lines, so row 4 is line 12.
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.ply: line 12: vertex 4: \"abc\" is not a valid float"],
    );

    let mut text = String::from("# header comment\n");
    text.push_str(&sphere_rows(40).join("\n"));
    let text = text.replacen("0.25", "0.2.5", 1);
    let path = write_file(&dir, "scan.xyz", text);
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.xyz: line 2: \"0.2.5\" is not a number"],
    );

    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nend_header\n1 2 3 256\n";
    let path = write_file(&dir, "scan.ply", text);
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.ply: line 9: vertex 0: \"256\" is not a valid uchar"],
    );
}

#[test]
fn xyz_rows_must_keep_the_column_count() {
    let dir = TempDir::new().unwrap();
    let mut rows = sphere_rows(40);
    rows[11] = "1.0 2.0".into();
    let path = write_file(&dir, "scan.xyz", rows.join("\n"));
    let err = read_point_cloud(&path).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Malformed);
    assert_eq!(
        err.to_string(),
        "scan.xyz: line 12: expected 3 numbers, found 2"
    );
    let path = write_file(&dir, "scan.xyz", "1 2\n3 4\n");
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.xyz: line 1: expected at least 3 numbers"],
    );
}

#[test]
fn ascii_counts_must_match() {
    let dir = TempDir::new().unwrap();
    let rows = sphere_rows(40);
    let path = write_file(&dir, "scan.ply", ascii_ply(41, &rows));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.ply: line 47: file ends after 40 of 41 vertex"],
    );
    let path = write_file(&dir, "scan.ply", ascii_ply(39, &rows));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.ply: line 47: more data than the header declares"],
    );
    let mut short = rows.clone();
    short[2] = "1 2".into();
    let path = write_file(&dir, "scan.ply", ascii_ply(40, &short));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.ply: line 10: vertex 2: expected 3 values, found 2"],
    );
    let mut long = rows;
    long[3] = "1 2 3 4".into();
    let path = write_file(&dir, "scan.ply", ascii_ply(40, &long));
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["scan.ply: line 11: vertex 3: expected 3 values, found 4"],
    );
}

#[test]
fn truncated_and_oversized_binary() {
    let dir = TempDir::new().unwrap();
    let cloud = PointCloud::from_positions(sphere(1000).0);
    let bytes = ply_bytes(&cloud, PlyEncoding::BinaryLittleEndian);
    let header_len = bytes.len() - 1000 * 12;
    // Cut inside vertex 57.
    let cut = header_len + 57 * 12 + 5;
    let path = write_file(&dir, "scan.ply", &bytes[..cut]);
    let err = read_point_cloud(&path).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Malformed);
    assert_eq!(
        err.to_string(),
        format!("scan.ply: byte {cut}: file ends inside vertex 57 of 1000 (truncated binary PLY)")
    );
    // A header declaring far more vertices than any file could hold fails the same way.
    let text =
        String::from_utf8_lossy(&bytes[..header_len]).replace("vertex 1000", "vertex 999999999999");
    let mut huge = text.into_bytes();
    huge.extend_from_slice(&bytes[header_len..]);
    let path = write_file(&dir, "scan.ply", &huge);
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &[
            "scan.ply: byte ",
            "file ends before vertex 1000 of 999999999999",
        ],
    );
    // Data for more vertices than declared.
    let mut long = bytes.clone();
    long.extend_from_slice(&bytes[header_len..header_len + 24]);
    let path = write_file(&dir, "scan.ply", &long);
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &[&format!(
            "scan.ply: byte {}: 24 bytes after the last element",
            bytes.len()
        )],
    );
    // Truncated inside a list of an element before the vertices.
    let (be, _) = handmade_big_endian(50);
    let face_start = be.windows(12).position(|w| w == b"end_header\r\n").unwrap() + 12;
    let path = write_file(&dir, "be.ply", &be[..face_start + 7]);
    assert_error(
        read_point_cloud(&path),
        ErrorKind::Malformed,
        &["be.ply: byte ", "inside face 0 of 2"],
    );
}

// ---------------------------------------------------------------------------------------
// Meshes
// ---------------------------------------------------------------------------------------

fn two_triangles() -> TriangleMesh {
    TriangleMesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.5],
        ],
        faces: vec![[0, 1, 2], [0, 2, 3]],
    }
}

#[test]
fn mesh_ply_round_trip() {
    let dir = TempDir::new().unwrap();
    let mesh = two_triangles();
    let path = dir.path().join("mesh.ply");
    write_atomically(&path, |w| write_mesh_ply(w, &mesh)).unwrap();
    let bytes = fs::read(&path).unwrap();
    assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
    assert!(bytes
        .windows(39)
        .any(|w| w == b"property list uchar int vertex_indices\n"));
    assert_eq!(read_mesh_ply(&path).unwrap(), mesh);

    // A bigger mesh, and f64 vertices narrowed to float.
    let (vertices, _) = sphere(500);
    let faces: Vec<[u32; 3]> = (0..498u32).map(|i| [i, i + 1, i + 2]).collect();
    let big = TriangleMesh {
        vertices: vertices.clone(),
        faces: faces.clone(),
    };
    let mut bytes = Vec::new();
    write_mesh_ply(&mut bytes, &big).unwrap();
    let path = write_file(&dir, "big.ply", &bytes);
    assert_eq!(read_mesh_ply(&path).unwrap(), big);

    let bad = TriangleMesh {
        vertices: vec![[0.0; 3]; 2],
        faces: vec![[0, 1, 2]],
    };
    assert!(write_mesh_ply(Vec::new(), &bad).is_err());
    assert!(write_mesh_obj(Vec::new(), &bad).is_err());
}

#[test]
fn mesh_ply_polygons_become_fans() {
    let dir = TempDir::new().unwrap();
    let text = "ply\nformat ascii 1.0\nelement vertex 5\nproperty double x\nproperty double y\nproperty double z\n\
                element face 2\nproperty uchar flags\nproperty list uchar uint vertex_index\nend_header\n\
                0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 1\n7 4 0 1 2 3\n0 3 0 1 4\n";
    let mesh = read_mesh_ply(&write_file(&dir, "quad.ply", text)).unwrap();
    assert_eq!(mesh.faces, vec![[0, 1, 2], [0, 2, 3], [0, 1, 4]]);
    assert_eq!(mesh.vertices[4], [0.5, 0.5, 1.0]);

    // Faces before vertices, big-endian, with an index out of range.
    let mut b = b"ply\nformat binary_big_endian 1.0\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    b.push(3);
    for v in [0i32, 1, 3] {
        b.extend_from_slice(&v.to_be_bytes());
    }
    for c in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        b.extend_from_slice(&c.to_be_bytes());
    }
    let err = read_mesh_ply(&write_file(&dir, "bad.ply", &b)).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Malformed);
    assert_eq!(
        err.to_string(),
        "bad.ply: triangle 0 refers to vertex 3, but there are only 3 vertices"
    );
    let text = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
                element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n";
    let err = read_mesh_ply(&write_file(&dir, "bad.ply", text)).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("bad.ply: line 13: face 0: face has 2 vertices"),
        "{err}"
    );
}

#[test]
fn obj_text() {
    let mut out = Vec::new();
    write_mesh_obj(&mut out, &two_triangles()).unwrap();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        "# written by lgsf: 4 vertices, 2 triangles\n\
         v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0.5\n\
         f 1 2 3\nf 1 3 4\n"
    );
}

// ---------------------------------------------------------------------------------------
// Atomic writes
// ---------------------------------------------------------------------------------------

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn write_atomically_replaces_and_cleans_up() {
    use std::io::Write;
    let dir = TempDir::new().unwrap();
    let path = dir.path().join("normals.ply");
    write_atomically(&path, |w| w.write_all(b"first")).unwrap();
    assert_eq!(fs::read(&path).unwrap(), b"first");
    write_atomically(&path, |w| w.write_all(b"second, longer")).unwrap();
    assert_eq!(fs::read(&path).unwrap(), b"second, longer");
    assert_eq!(entries(dir.path()), ["normals.ply"]);

    // A failing writer leaves the old file and no temporary.
    let err = write_atomically(&path, |w| {
        w.write_all(b"partial")?;
        Err(std::io::Error::other("boom"))
    })
    .unwrap_err();
    assert_eq!(err.to_string(), "boom");
    assert_eq!(fs::read(&path).unwrap(), b"second, longer");
    assert_eq!(entries(dir.path()), ["normals.ply"]);

    // So does a panicking one.
    let result = std::panic::catch_unwind(|| {
        let _ = write_atomically(&path, |_| panic!("writer panicked"));
    });
    assert!(result.is_err());
    assert_eq!(entries(dir.path()), ["normals.ply"]);

    // A cloud written through it reads back.
    let cloud = rich_cloud(40, Precision::F32);
    let cloud_path = dir.path().join("out.ply");
    write_atomically(&cloud_path, |w| {
        write_point_cloud_ply(w, &cloud, PlyEncoding::BinaryLittleEndian)
    })
    .unwrap();
    assert_eq!(read_point_cloud(&cloud_path).unwrap(), cloud);
    assert_eq!(entries(dir.path()), ["normals.ply", "out.ply"]);

    // Writing into a missing directory fails cleanly.
    assert!(write_atomically(&dir.path().join("nope/x.ply"), |w| w.write_all(b"x")).is_err());
}

// ---------------------------------------------------------------------------------------
// PCPNet
// ---------------------------------------------------------------------------------------

#[test]
fn pcpnet_files() {
    let dir = TempDir::new().unwrap();
    let points = write_file(&dir, "shape.xyz", "0.1 0.2 0.3\n-1 2e-3 4\n\n5 6 7\n");
    assert_eq!(
        read_pcpnet_points(&points).unwrap(),
        vec![[0.1, 0.2, 0.3], [-1.0, 0.002, 4.0], [5.0, 6.0, 7.0]]
    );
    let normals = write_file(&dir, "shape.normals", "1 0 0\r\n0 -1 0\r\n0 0 0.5\r\n");
    assert_eq!(
        read_pcpnet_normals(&normals).unwrap(),
        vec![[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.5]]
    );
    let pidx = write_file(&dir, "shape.pidx", "0\n17\n2\n");
    assert_eq!(read_pcpnet_pidx(&pidx).unwrap(), vec![0, 17, 2]);
    let list = write_file(
        &dir,
        "testset_all.txt",
        "galera100k\n\n  netsuke100k_noise_white_1.00e-02 \nCylinder100k\n\n",
    );
    assert_eq!(
        read_shape_list(&list).unwrap(),
        [
            "galera100k",
            "netsuke100k_noise_white_1.00e-02",
            "Cylinder100k"
        ]
    );

    let bad = write_file(&dir, "bad.xyz", "1 2 3\n4 5\n");
    assert_eq!(
        read_pcpnet_points(&bad).unwrap_err().to_string(),
        "bad.xyz: line 2: expected 3 numbers, found 2"
    );
    let bad = write_file(&dir, "bad.pidx", "3\n-1\n");
    let err = read_pcpnet_pidx(&bad).unwrap_err();
    assert_eq!(
        (err.kind(), err.to_string()),
        (
            ErrorKind::Malformed,
            "bad.pidx: line 2: \"-1\" is not a number".into()
        )
    );
    let err = read_pcpnet_normals(&dir.path().join("none.normals")).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Io);
    assert!(err.to_string().starts_with("none.normals: "));
}

#[test]
fn select_keeps_the_chosen_points_with_their_normals_properties_and_sensors() {
    let cloud = PointCloud {
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
        normals: Some(vec![[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
        extra: vec![VertexProperty { name: "intensity".into(), values: PropertyValues::U16(vec![7, 8, 9]) }],
        precision: Precision::F64,
        sensors: Some(lgsf_io::Sensors { origins: vec![[0.0, 0.0, 5.0], [9.0, 9.0, 9.0]], of_point: vec![0, 1, 1] }),
    };
    let kept = cloud.select(&[true, false, true]);
    assert_eq!(kept.positions, vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]);
    assert_eq!(kept.normals, Some(vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]));
    assert_eq!(kept.extra[0].values, PropertyValues::U16(vec![7, 9]));
    let sensors = kept.sensors.unwrap();
    assert_eq!((sensors.origin_of(1), sensors.of_point), ([9.0, 9.0, 9.0], vec![0, 1]));
}
