//! `lgsf fit` and `lgsf eval` through the real binary: outputs that parse, rejected inputs
//! that leave nothing behind.

use std::path::Path;
use std::process::Command;

fn lgsf() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lgsf"))
}

/// A noisy unit sphere around (3, 4, 5) as ASCII PLY with a color per point.
fn write_sphere_ply(path: &Path, n: usize) {
    let mut text = format!(
        "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nend_header\n"
    );
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    for i in 0..n {
        let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
        let r = (1.0 - z * z).sqrt();
        let t = golden * i as f64;
        let wobble = 1.0 + 0.01 * ((i * 7919) % 13) as f64 / 13.0;
        text.push_str(&format!("{} {} {} {}\n", 3.0 + wobble * r * t.cos(), 4.0 + wobble * r * t.sin(), 5.0 + wobble * z, i % 256));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn fit_writes_every_result_in_input_coordinates() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("sphere.ply");
    write_sphere_ply(&input, 1500);
    let out = dir.path().join("out");
    let status = lgsf()
        .args(["fit", input.to_str().unwrap(), "-o", out.to_str().unwrap(), "--quiet", "--preset", "tiny", "--max-iter", "150"])
        .args(["--mesh-obj", "true", "--threads", "2"])
        .status()
        .unwrap();
    assert!(status.success());
    let normals = lgsf_io::read_point_cloud(&out.join("normals.ply")).unwrap();
    assert_eq!(normals.len(), 1500);
    assert_eq!(normals.extra.len(), 3, "the color property is kept, the confidence and the outlier marks added");
    assert_eq!(normals.extra[2].values, lgsf_io::PropertyValues::U8(vec![0; 1500]), "a sphere without outliers");
    assert_eq!(normals.extra[0].name, "red");
    let lgsf_io::PropertyValues::F32(confidence) = &normals.extra[1].values else { panic!("confidence is a float property") };
    assert_eq!((normals.extra[1].name.as_str(), confidence.len()), ("confidence", 1500));
    // a sphere is seen from every side: its outward normals are confirmed
    assert!(confidence.iter().all(|c| (0.0..=1.0).contains(c)));
    let trusted = confidence.iter().filter(|&&c| c > 0.75).count();
    assert!(trusted >= 1450, "{trusted} of 1500 normals trusted");
    let n = normals.normals.as_ref().unwrap();
    let outward = normals.positions.iter().zip(n).filter(|(p, n)| (p[0] - 3.0) * n[0] as f64 + (p[1] - 4.0) * n[1] as f64 + (p[2] - 5.0) * n[2] as f64 > 0.0).count();
    assert!(outward >= 1490, "{outward} of 1500 normals point outward");
    let denoised = lgsf_io::read_point_cloud(&out.join("denoised.ply")).unwrap();
    assert_eq!(denoised.len(), 1500);
    let mesh = lgsf_io::read_mesh_ply(&out.join("mesh.ply")).unwrap();
    let radius: f64 = mesh.vertices.iter().map(|v| ((v[0] - 3.0).powi(2) + (v[1] - 4.0).powi(2) + (v[2] - 5.0).powi(2)).sqrt()).sum::<f64>() / mesh.vertices.len() as f64;
    assert!((radius - 1.005).abs() < 0.03, "mesh mean radius {radius}");
    assert!(out.join("mesh.obj").exists());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!((&summary["input_points"], &summary["outlier_points"]), (&1500.into(), &0.into()));
    assert_eq!(summary["config"]["max_iter"], 150);
    assert!(summary["stage_seconds"].as_array().unwrap().len() >= 4);
    assert_eq!(summary["orientation_flipped"], 0, "the tiny preset only rates the signs of an outward sphere");
    assert_eq!(summary["orientation_inverted"], false);
    assert_eq!((&summary["local_fit_points"], &summary["jet_points"]), (&0.into(), &0.into()), "the tiny preset keeps the field's directions");
    assert_eq!(summary["stacked_layer_turns"], 0, "the tiny preset turns no stacked layers");
    assert_eq!(summary["lone_point_turns"], 0, "nor lone signs");
    assert_eq!(summary["zero_set_side_turns"], 0, "nor sides of the zero set");
    let mean = summary["mean_confidence"].as_f64().unwrap();
    let expected = confidence.iter().map(|&c| f64::from(c)).sum::<f64>() / 1500.0;
    assert!((mean - expected).abs() < 1e-6, "{mean} vs {expected}");
}

/// The scanner-format test files of lgsf-io (see `scripts/make_format_fixtures.py`).
fn scanner_fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../lgsf-io/tests/data/formats").join(name)
}

#[test]
fn rejected_input_writes_nothing_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let las = std::fs::read(scanner_fixture("georef.las")).unwrap();
    let pcd = std::fs::read(scanner_fixture("open3d_binary.pcd")).unwrap();
    let e57 = std::fs::read(scanner_fixture("two_scans.e57")).unwrap();
    let cases: [(&str, &[u8], &str); 7] = [
        ("nan.xyz", b"0 0 0\n1 nan 0\n", "NaN"),
        ("few.xyz", b"0 0 0\n1 0 0\n0 1 0\n", "at least 32"),
        ("bad.dat", b"\x00\x01\x02", "unknown point-cloud format"),
        ("cut.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00", "truncated"),
        // Scanner formats name the point record or byte where the data stops.
        ("cut.las", &las[..las.len() - 100], "cut.las: point record 297: truncated"),
        ("cut.pcd", &pcd[..pcd.len() - 100], "cut.pcd: point record 246: truncated"),
        ("cut.e57", &e57[..5000], "cut.e57: byte 5000: truncated"),
    ];
    for (name, body, expected) in cases {
        let input = dir.path().join(name);
        std::fs::write(&input, body).unwrap();
        let out = dir.path().join(format!("out-{name}"));
        let result = lgsf().args(["fit", input.to_str().unwrap(), "-o", out.to_str().unwrap(), "--quiet"]).output().unwrap();
        assert!(!result.status.success(), "{name} was accepted");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(stderr.contains(name) && stderr.contains(expected), "{name}: {stderr}");
        assert!(!out.exists(), "{name}: the output directory was created");
    }
    let result = lgsf().args(["fit", "x.ply", "-o", "y", "--max-iters", "3"]).output().unwrap();
    assert!(!result.status.success());
}

#[test]
fn scanner_formats_fit_and_keep_georeferenced_coordinates_and_attributes() {
    let dir = tempfile::tempdir().unwrap();
    for file in ["georef.laz", "two_scans.e57", "open3d_binary.pcd"] {
        let input = scanner_fixture(file);
        let out = dir.path().join(file);
        let status = lgsf()
            .args(["fit", input.to_str().unwrap(), "-o", out.to_str().unwrap(), "--quiet", "--preset", "tiny"])
            .args(["--max-iter", "30", "--tasks", "normals,denoise"])
            .status()
            .unwrap();
        assert!(status.success(), "{file}");
        let input = lgsf_io::read_point_cloud(&input).unwrap();
        let normals = lgsf_io::read_point_cloud(&out.join("normals.ply")).unwrap();
        // Every coordinate written back bit for bit (LAS: millions of metres at 1 mm).
        assert_eq!((normals.positions == input.positions, normals.precision), (true, input.precision), "{file}");
        for property in &input.extra {
            let kept = normals.extra.iter().find(|p| p.name == property.name);
            assert_eq!(kept, Some(property), "{file}: {} carried into normals.ply", property.name);
        }
        // E57 scans carry their sensors' positions: each normal faces the one that saw it.
        let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        let source = if file.ends_with(".e57") { "sensors" } else { "field" };
        assert_eq!(summary["orientation_source"], source, "{file}");
        if let Some(sensors) = &input.sensors {
            for (i, (p, n)) in normals.positions.iter().zip(normals.normals.as_ref().unwrap()).enumerate() {
                let v = sensors.origin_of(i);
                assert!((0..3).map(|k| (v[k] - p[k]) * f64::from(n[k])).sum::<f64>() >= 0.0, "{file}: normal {i} faces away from its sensor");
            }
        }
        let denoised = lgsf_io::read_point_cloud(&out.join("denoised.ply")).unwrap();
        assert_eq!((denoised.len(), denoised.precision), (input.len(), input.precision), "{file}");
        // Denoised in input coordinates: a 30-step field moves points by a fraction of the
        // cloud's size, never by the millions of metres of a lost offset.
        let distance = |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
        let (lo, hi) = lgsf_geom::bounding_box(&input.positions).unwrap();
        let diagonal = distance(&lo, &hi);
        let mean_move = denoised.positions.iter().zip(&input.positions).map(|(a, b)| distance(a, b)).sum::<f64>() / input.len() as f64;
        assert!(mean_move < 0.05 * diagonal, "{file}: denoised points moved {mean_move} on average, the diagonal is {diagonal}");
    }
}

#[test]
fn eval_reports_rmse_per_variant() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("normals");
    std::fs::create_dir_all(data.join("list")).unwrap();
    // a clean and a noisy sphere in PCPNet layout, with exact normals
    let n = 1200;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    for (name, noise) in [("ball", 0.0), ("ball_noise_white_1.00e-01", 0.01)] {
        let (mut xyz, mut nrm) = (String::new(), String::new());
        for i in 0..n {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let t = golden * i as f64;
            let p = [r * t.cos(), r * t.sin(), z];
            let s = 1.0 + noise * (((i * 104729) % 17) as f64 / 8.0 - 1.0);
            xyz.push_str(&format!("{} {} {}\n", s * p[0], s * p[1], s * p[2]));
            nrm.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
        }
        std::fs::write(data.join(format!("{name}.xyz")), xyz).unwrap();
        std::fs::write(data.join(format!("{name}.normals")), nrm).unwrap();
    }
    std::fs::write(data.join("list/all.txt"), "ball\nball_noise_white_1.00e-01\n").unwrap();
    let report = dir.path().join("report");
    let kept = dir.path().join("kept");
    let status = lgsf()
        .args(["eval", "--data", data.to_str().unwrap(), "--list", data.join("list/all.txt").to_str().unwrap()])
        .args(["-o", report.to_str().unwrap(), "--preset", "tiny", "--max-iter", "120", "--threads", "2"])
        .args(["--keep-outputs", kept.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(status.success());
    // each cloud's own outputs, as `lgsf fit` writes them
    for name in ["ball", "ball_noise_white_1.00e-01"] {
        let normals = lgsf_io::read_point_cloud(&kept.join(name).join("normals.ply")).unwrap();
        assert_eq!(normals.normals.unwrap().len(), n, "{name}");
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(kept.join(name).join("summary.json")).unwrap()).unwrap();
        assert!(summary["steps_run"].as_u64().unwrap() > 0, "{name}");
        assert!(lgsf_fit::read_field(&kept.join(name).join("field.safetensors")).is_ok(), "{name}");
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(report.join("report.json")).unwrap()).unwrap();
    for variant in ["none", "high"] {
        let rmse = json["per_variant"][variant]["rmse_oriented"].as_f64().unwrap();
        assert!(rmse < 10.0, "{variant}: oriented RMSE {rmse} on a sphere");
    }
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(md.contains("| oriented RMSE (deg) |"), "{md}");
}

#[test]
fn meta_train_learns_an_init_that_a_fit_starts_from() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("corpus");
    std::fs::create_dir(&corpus).unwrap();
    write_sphere_ply(&corpus.join("a.ply"), 600);
    write_sphere_ply(&corpus.join("b.ply"), 700);
    std::fs::write(corpus.join("notes.md"), "not a cloud").unwrap();
    let init = dir.path().join("init.safetensors");
    let train = |outer: &str, extra: &[&str]| {
        lgsf()
            .args(["meta-train", "--corpus", corpus.to_str().unwrap(), "-o", init.to_str().unwrap(), "--outer-steps", outer])
            .args(["--clouds-per-step", "2", "--meta-query-pool", "3000", "--preset", "tiny", "--max-iter", "20", "--checkpoint-every", "1"])
            .args(extra)
            .output()
            .unwrap()
    };
    let first = train("2", &[]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    // `fast` starts its fits from the shipped initialization; meta-training with it starts from
    // the sphere, and an explicit `--init meta` is refused
    let from_fast = |extra: &[&str]| {
        let out = dir.path().join("from-fast.safetensors");
        lgsf()
            .args(["meta-train", "--corpus", corpus.to_str().unwrap(), "-o", out.to_str().unwrap(), "--outer-steps", "1"])
            .args(["--clouds-per-step", "1", "--meta-query-pool", "3000", "--preset", "fast", "--max-iter", "2"])
            .args(extra)
            .output()
            .unwrap()
    };
    let fast = from_fast(&[]);
    assert!(fast.status.success(), "{}", String::from_utf8_lossy(&fast.stderr));
    let refused = from_fast(&["--init", "meta"]);
    assert!(!refused.status.success() && String::from_utf8_lossy(&refused.stderr).contains("--init meta does not apply"), "{}", String::from_utf8_lossy(&refused.stderr));
    let whole = std::fs::read(&init).unwrap();
    let field = lgsf_fit::field_from_bytes(&whole).unwrap();
    assert!(field.is_learned_init());
    assert_eq!(field.provenance["outer_done"], "2");
    let corpus: Vec<String> = serde_json::from_str(&field.provenance["corpus"]).unwrap();
    assert_eq!(corpus.len(), 2, "only the clouds, in name order: {corpus:?}");
    assert!(corpus[0].starts_with("a 600 ") && corpus[1].starts_with("b 700 "), "{corpus:?}");
    assert!(field.provenance["command"].contains("meta-train"));
    // a finished run resumed does nothing more; another run's settings are refused
    let again = train("2", &["--resume"]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert!(std::fs::read(&init).unwrap() == whole, "left as it was");
    let other = train("3", &["--resume"]);
    assert!(!other.status.success());
    assert!(String::from_utf8_lossy(&other.stderr).contains("cannot resume"), "{}", String::from_utf8_lossy(&other.stderr));
    // a learned init is used in the cloud's own frame: its file's frame (the identity) is far
    // from this cloud, which a field of one cloud would refuse
    let cloud = dir.path().join("far.ply");
    write_sphere_ply(&cloud, 800);
    let out = dir.path().join("out");
    let fit = lgsf()
        .args(["fit", cloud.to_str().unwrap(), "-o", out.to_str().unwrap(), "--quiet", "--preset", "tiny", "--max-iter", "40", "--tasks", "normals"])
        .args(["--init-from", init.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(fit.status.success(), "{}", String::from_utf8_lossy(&fit.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["steps_run"], 40, "the configured schedule, not a warm start's");
    // `init meta`, the shipped initialization, gives another fit than the sphere (the field's
    // own normals: on a sphere the jets would give both the same directions); a network it
    // was not made for is refused
    let normals_with = |init: &str| {
        let dir_out = dir.path().join(format!("out-{init}"));
        let status = lgsf()
            .args(["fit", cloud.to_str().unwrap(), "-o", dir_out.to_str().unwrap(), "--quiet", "--preset", "fast", "--max-iter", "20", "--tasks", "normals"])
            .args(["--init", init, "--local-fit", "false", "--jet-directions", "false"])
            .status()
            .unwrap();
        assert!(status.success());
        lgsf_io::read_point_cloud(&dir_out.join("normals.ply")).unwrap().normals.unwrap()
    };
    assert_ne!(normals_with("meta"), normals_with("sphere"));
    let tiny = lgsf().args(["fit", cloud.to_str().unwrap(), "-o", out.to_str().unwrap(), "--preset", "tiny", "--init", "meta"]).output().unwrap();
    assert!(!tiny.status.success());
    assert!(String::from_utf8_lossy(&tiny.stderr).contains("use init `sphere`"), "{}", String::from_utf8_lossy(&tiny.stderr));
    // the field of one cloud is not a learned initialization for a whole benchmark
    let report = dir.path().join("report");
    let data = dir.path().join("data");
    std::fs::create_dir_all(data.join("list")).unwrap();
    std::fs::write(data.join("list/all.txt"), "x\n").unwrap();
    let eval = lgsf()
        .args(["eval", "--data", data.to_str().unwrap(), "--list", data.join("list/all.txt").to_str().unwrap(), "-o", report.to_str().unwrap()])
        .args(["--preset", "tiny", "--init-from", out.join("field.safetensors").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!eval.status.success());
    assert!(String::from_utf8_lossy(&eval.stderr).contains("not a learned initialization"), "{}", String::from_utf8_lossy(&eval.stderr));
}

#[test]
fn bench_scale_prints_every_stage_for_every_size() {
    let out = lgsf().args(["bench", "scale", "--points", "1500,3000", "--preset", "tiny", "--max-iter", "5", "--threads", "2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("| points | parse | sampling | fitting | inference | denoising | meshing | write | total s | peak MiB |"), "{table}");
    for n in ["1500", "3000"] {
        let row = table.lines().find(|l| l.starts_with(&format!("| {n} |"))).unwrap_or_else(|| panic!("no row for {n}: {table}"));
        // every stage ran and has seconds and a peak
        assert_eq!(row.matches(" (").count(), 7, "{row}");
    }
}
