//! Short real fits on shapes with analytic normals, sampled and noised here: orientation,
//! accuracy, denoising, mesh topology, determinism.

use lgsf_fit::{field_from_bytes, field_to_bytes, fit, fit_from, CancelToken, FieldFitted, FitConfig, FitError, FitOutput, Preset, Progress, Stage, StopReason, Task, WeakRefit};
use lgsf_geom::{normal_errors, topology};
use lgsf_io::PointCloud;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::sync::Mutex;

const CENTER: [f64; 3] = [10.0, -5.0, 2.0];

fn gauss(rng: &mut impl Rng, std: f64) -> [f64; 3] {
    let n = Normal::new(0.0, std).unwrap();
    std::array::from_fn(|_| n.sample(rng))
}

/// Points on a sphere of radius `r` around CENTER, noised by `noise` (absolute std), with the
/// exact outward normals of the clean points.
fn sphere(n: usize, r: f64, noise: f64, seed: u64) -> (PointCloud, Vec<[f32; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pts = Vec::new();
    let mut normals = Vec::new();
    while pts.len() < n {
        let d = gauss(&mut rng, 1.0);
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let u = d.map(|v| v / len);
        let e = gauss(&mut rng, noise);
        pts.push(std::array::from_fn(|c| CENTER[c] + r * u[c] + e[c]));
        normals.push(u.map(|v| v as f32));
    }
    (PointCloud::from_positions(pts), normals)
}

/// A torus (major radius `big`, minor `small`) around CENTER in the xy plane, area-uniform.
fn torus(n: usize, big: f64, small: f64, noise: f64, seed: u64) -> (PointCloud, Vec<[f32; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pts = Vec::new();
    let mut normals = Vec::new();
    while pts.len() < n {
        let (u, v): (f64, f64) = (rng.gen_range(0.0..std::f64::consts::TAU), rng.gen_range(0.0..std::f64::consts::TAU));
        // rejection for area-uniform sampling: density proportional to big + small cos v
        if rng.gen_range(0.0..big + small) > big + small * v.cos() {
            continue;
        }
        let nrm = [v.cos() * u.cos(), v.cos() * u.sin(), v.sin()];
        let e = gauss(&mut rng, noise);
        let p = [(big + small * v.cos()) * u.cos(), (big + small * v.cos()) * u.sin(), small * v.sin()];
        pts.push(std::array::from_fn(|c| CENTER[c] + p[c] + e[c]));
        normals.push(nrm.map(|x| x as f32));
    }
    (PointCloud::from_positions(pts), normals)
}

fn config(tasks: &[Task], steps: usize) -> FitConfig {
    let mut c = FitConfig::preset(Preset::Tiny);
    c.tasks = tasks.to_vec();
    c.max_iter = steps;
    c.warm_up = steps / 10;
    c.threads = 2;
    c
}

fn dist_to_sphere(p: &[f64; 3], r: f64) -> f64 {
    ((0..3).map(|c| (p[c] - CENTER[c]).powi(2)).sum::<f64>().sqrt() - r).abs()
}

/// Sphere, radius 2, noise 1% of the radius. PCA on 30 neighbours of 3,000 points on such a
/// sphere has errors of a few degrees; a short fit of a small network must get every normal
/// outward and an RMSE below 8 degrees.
#[test]
fn sphere_normals_outward_denoised_and_meshed() {
    let r = 2.0;
    let (cloud, gt) = sphere(3000, r, 0.02, 1);
    let stages = Mutex::new(Vec::new());
    let progress = |p: &Progress| stages.lock().unwrap().push(p.stage);
    let out = fit(&cloud, &config(&[Task::Normals, Task::Denoise, Task::Mesh], 300), &progress, &CancelToken::new()).unwrap();
    let errors = normal_errors(&out.normals, &gt);
    assert!(!errors.flipped, "normals must point outward");
    let inward = out.normals.iter().zip(&gt).filter(|(n, g)| n[0] * g[0] + n[1] * g[1] + n[2] * g[2] <= 0.0).count();
    assert_eq!(inward, 0, "{inward} normals point inward");
    assert!(errors.rmse_oriented < 8.0, "oriented RMSE {}", errors.rmse_oriented);

    let before: f64 = cloud.positions.iter().map(|p| dist_to_sphere(p, r)).sum::<f64>() / 3000.0;
    let denoised = out.denoised.as_ref().unwrap();
    let after: f64 = denoised.positions.iter().map(|p| dist_to_sphere(p, r)).sum::<f64>() / 3000.0;
    assert!(after < 0.7 * before, "denoising: mean distance {before} -> {after}");

    let mesh = out.mesh.as_ref().unwrap();
    let topo = topology(mesh);
    assert!(topo.is_closed_manifold(), "{topo:?}");
    assert_eq!(topo.genus(), Some(0), "{topo:?}");
    assert!(lgsf_geom::signed_volume(mesh) > 0.0, "faces must wind outward");
    let mean_dev: f64 = mesh.vertices.iter().map(|v| dist_to_sphere(v, r)).sum::<f64>() / mesh.vertices.len() as f64;
    assert!(mean_dev < 0.02 * r, "mesh mean distance to the sphere {mean_dev}");

    let seen = stages.lock().unwrap();
    for stage in [Stage::Sampling, Stage::Fitting, Stage::Inference, Stage::Denoising, Stage::Meshing] {
        assert!(seen.contains(&stage), "no progress for {stage:?}");
    }
}

/// The sphere with 30 scattered points a quarter of its radius or more off its surface and
/// 5 flying points 50 radii away: the 35 are left out of the fit (its frame, its mesh, the
/// denoised cloud), marked, and the sphere's normals are as good as without them.
#[test]
fn outliers_are_left_out_and_marked() {
    let r = 2.0;
    let (clean, gt) = sphere(3000, r, 0.02, 1);
    let mut cloud = clean.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    while cloud.len() < 3030 {
        let p: [f64; 3] = std::array::from_fn(|c| CENTER[c] + rng.gen_range(-2.5..2.5));
        if dist_to_sphere(&p, r) > 0.5 {
            cloud.positions.push(p);
        }
    }
    cloud.positions.extend((0..5).map(|i| [CENTER[0] + 100.0, CENTER[1] + 10.0 * i as f64, CENTER[2]]));
    let tasks = [Task::Normals, Task::Denoise, Task::Mesh];
    let out = fit(&cloud, &config(&tasks, 300), &|_| {}, &CancelToken::new()).unwrap();
    assert!(out.outliers[3000..].iter().all(|&o| o), "every outlier found");
    let wrongly = out.outliers[..3000].iter().filter(|&&o| o).count();
    assert!(wrongly <= 3, "{wrongly} sphere points taken for outliers");
    assert_eq!((out.normals.len(), out.confidence.len(), out.summary.outlier_points), (3035, 3035, 35 + wrongly));
    assert_eq!(out.denoised.as_ref().unwrap().len(), 3000 - wrongly, "outliers are left out of the denoised cloud");
    assert!(out.confidence[3000..].iter().all(|&c| c == 0.5), "no sign evidence for an outlier");
    // The frame is the sphere's: the mesh is the sphere, not a speck in a box 100 radii wide.
    let mesh = out.mesh.as_ref().unwrap();
    let mean_dev: f64 = mesh.vertices.iter().map(|v| dist_to_sphere(v, r)).sum::<f64>() / mesh.vertices.len() as f64;
    assert!(mean_dev < 0.02 * r, "mesh mean distance to the sphere {mean_dev}");
    let without = fit(&clean, &config(&[Task::Normals], 300), &|_| {}, &CancelToken::new()).unwrap();
    let with = normal_errors(&out.normals[..3000], &gt).rmse_oriented;
    let base = normal_errors(&without.normals, &gt).rmse_oriented;
    assert!(with < 1.1 * base, "sphere RMSE {with} with outliers, {base} without");
    // Off, the flying points stretch the frame and the sphere shrinks to a speck of it.
    let mut off = config(&[Task::Normals], 300);
    off.outlier_removal = false;
    let kept = fit(&cloud, &off, &|_| {}, &CancelToken::new()).unwrap();
    assert_eq!((kept.summary.outlier_points, kept.outliers.iter().any(|&o| o)), (0, false));
    let rmse_kept = normal_errors(&kept.normals[..3000], &gt).rmse_oriented;
    assert!(rmse_kept > with, "RMSE {rmse_kept} with the outliers fitted, {with} without");
}

/// One capture of a sphere's upper cap from a sensor above it: an open surface whose
/// sides the field alone cannot tell. With the viewpoint every normal faces the sensor, the
/// way the cap's outward normals do; from a sensor below, every one turns the other way.
#[test]
fn a_viewpoint_turns_every_normal_toward_the_sensor() {
    let r = 2.0;
    let (sphere_cloud, sphere_gt) = sphere(6000, r, 0.01, 4);
    let keep: Vec<bool> = sphere_cloud.positions.iter().map(|p| p[2] - CENTER[2] > 0.3 * r).collect();
    let cap = sphere_cloud.select(&keep);
    let gt: Vec<[f32; 3]> = sphere_gt.iter().zip(&keep).filter(|(_, &k)| k).map(|(g, _)| *g).collect();
    for (height, outward) in [(10.0 * r, true), (-10.0 * r, false)] {
        let mut c = config(&[Task::Normals], 200);
        c.viewpoint = Some([CENTER[0], CENTER[1], CENTER[2] + height]);
        let out = fit(&cap, &c, &|_| {}, &CancelToken::new()).unwrap();
        assert_eq!(out.summary.orientation_source, lgsf_fit::OrientationSource::Viewpoint);
        let agreeing = out.normals.iter().zip(&gt).filter(|(n, g)| (n[0] * g[0] + n[1] * g[1] + n[2] * g[2] > 0.0) == outward).count();
        assert_eq!(agreeing, gt.len(), "sensor at height {height}");
    }
}

#[test]
fn torus_has_genus_one_and_outward_normals() {
    let (cloud, gt) = torus(4000, 1.0, 0.4, 0.004, 2);
    let out = fit(&cloud, &config(&[Task::Normals, Task::Mesh], 400), &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let errors = normal_errors(&out.normals, &gt);
    assert!(!errors.flipped);
    assert!(errors.rmse_oriented < 12.0, "oriented RMSE {}", errors.rmse_oriented);
    let topo = topology(out.mesh.as_ref().unwrap());
    assert!(topo.is_closed_manifold(), "{topo:?}");
    assert_eq!(topo.genus(), Some(1), "{topo:?}");
}

/// An open, noisy, gently curved patch: there is no inside, but the field's sign makes the
/// orientation consistent across the patch.
#[test]
fn open_plane_patch_normals_agree_in_sign() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let pts: Vec<[f64; 3]> = (0..2500)
        .map(|_| {
            let (x, y): (f64, f64) = (rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
            [x, y, 0.1 * (2.0 * x).sin() + gauss(&mut rng, 0.01)[0]]
        })
        .collect();
    let out = fit(&PointCloud::from_positions(pts), &config(&[Task::Normals], 200), &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let up = out.normals.iter().filter(|n| n[2] > 0.0).count();
    let agree = up.max(out.normals.len() - up);
    assert!(agree as f64 >= 0.99 * out.normals.len() as f64, "only {agree} of {} agree", out.normals.len());
}

/// A clean bowl: the lower halves of two spheres (radius 1 and 0.94 around CENTER) and the
/// flat rim between them, area-uniform, with the exact outward normals.
fn bowl(n: usize, seed: u64) -> (PointCloud, Vec<[f32; 3]>) {
    let (outer, inner) = (1.0f64, 0.94f64);
    let areas = [2.0 * std::f64::consts::PI * outer * outer, 2.0 * std::f64::consts::PI * inner * inner, std::f64::consts::PI * (outer * outer - inner * inner)];
    let total: f64 = areas.iter().sum();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut pts, mut normals) = (Vec::new(), Vec::new());
    while pts.len() < n {
        let pick = rng.gen_range(0.0..total);
        let (p, nrm) = if pick < areas[0] + areas[1] {
            let r = if pick < areas[0] { outer } else { inner };
            let d = gauss(&mut rng, 1.0);
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let u = [d[0] / len, d[1] / len, -(d[2] / len).abs()];
            let sign = if r == outer { 1.0 } else { -1.0 };
            (u.map(|c| r * c), u.map(|c| sign * c))
        } else {
            let t = rng.gen_range(0.0..std::f64::consts::TAU);
            let r = (rng.gen_range(inner * inner..outer * outer)).sqrt();
            ([r * t.cos(), r * t.sin(), 0.0], [0.0, 0.0, 1.0])
        };
        pts.push(std::array::from_fn(|c| CENTER[c] + p[c]));
        normals.push(nrm.map(|x| x as f32));
    }
    (PointCloud::from_positions(pts), normals)
}

/// A clean shell 3% of its radius thick: the short fit's field closes it into a solid (without
/// the checks 2,770 of the 6,000 normals point inward, oriented RMSE 115 degrees); with the
/// sheets check and local planes the inner wall points outward too.
#[test]
fn a_clean_bowl_points_outward_inside_and_out() {
    let (cloud, gt) = bowl(6000, 5);
    let c = FitConfig {
        orient_by_visibility: true,
        orientation_evidence: lgsf_fit::SignEvidence::Sheets,
        orientation_threshold: 0.5,
        local_fit: true,
        ..config(&[Task::Normals], 300)
    };
    let out = fit(&cloud, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let inward = out.normals.iter().zip(&gt).filter(|(n, g)| n[0] * g[0] + n[1] * g[1] + n[2] * g[2] <= 0.0).count();
    assert!(inward <= 180, "{inward} of 6000 normals point inward");
    let errors = normal_errors(&out.normals, &gt);
    assert!(errors.rmse_oriented < 30.0, "oriented RMSE {}", errors.rmse_oriented);
    assert!(out.summary.local_fit_points > 0, "the shell is resolved: some directions come from local planes");
    // the same fit with jet directions: every point takes its jet, fitted among the points on
    // its side of the wall (0.06 thick, about 1.3 spacings: every neighbourhood reaches
    // across), on the side the check left; the walls' directions get about 3x closer
    let with_jets = fit(&cloud, &FitConfig { jet_directions: true, ..c }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert_eq!(with_jets.summary.jet_points, 6000);
    let same_side = out.normals.iter().zip(&with_jets.normals).all(|(a, b)| a[0] * b[0] + a[1] * b[1] + a[2] * b[2] >= 0.0);
    assert!(same_side, "jets keep each checked sign");
    let jet_errors = normal_errors(&with_jets.normals, &gt);
    assert!(jet_errors.rmse_unoriented < errors.rmse_unoriented, "jets {} vs {} degrees", jet_errors.rmse_unoriented, errors.rmse_unoriented);
}

/// The blend decides point by point from what it measures: on a sphere with noise about a
/// third of its spacing, and on the same sphere clean, it comes out closer to the better of
/// the field and the jets alone than to the worse, whichever the better is.
#[test]
fn blended_jets_lean_to_the_better_of_field_and_jets() {
    let field = FitConfig { noise_adaptive: false, ..config(&[Task::Normals], 300) };
    let jets = FitConfig { jet_directions: true, ..field.clone() };
    let blend = FitConfig { jet_blend: true, jet_bias_factor: 4.0, ..jets.clone() };
    let with_planes = FitConfig { jet_blend_plane_neighbours: 30, ..blend.clone() };
    for noise in [0.03, 0.0] {
        let (cloud, gt) = sphere(2000, 1.0, noise, 2);
        let rmse = |c: &FitConfig| {
            let out = fit(&cloud, c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
            (normal_errors(&out.normals, &gt).rmse_unoriented, out.summary.jet_points, out.summary.blend_plane_points)
        };
        let ((f, _, _), (j, _, _), (b, taken, no_planes), (bp, _, on_planes)) = (rmse(&field), rmse(&jets), rmse(&blend), rmse(&with_planes));
        assert_eq!(no_planes, 0, "without the plane candidate no point takes a plane");
        assert!(on_planes <= 2000, "{on_planes} of 2000 points took their planes");
        eprintln!("noise {noise}: field {f}, jets {j}, blend {b} ({taken} took mostly their jets), with planes {bp} ({on_planes} mostly their planes)");
        assert!(b < (f + j) / 2.0, "noise {noise}: field {f}, jets {j}, blend {b} degrees");
        assert!(bp < (f + j) / 2.0, "noise {noise}: field {f}, jets {j}, blend with planes {bp} degrees");
    }
}

#[test]
fn same_seed_and_threads_give_identical_output() {
    let (cloud, _) = sphere(1000, 1.0, 0.01, 4);
    let c = config(&[Task::Normals], 40);
    let a = fit(&cloud, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let b = fit(&cloud, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert_eq!(a.normals, b.normals);
    let other = fit(&cloud, &FitConfig { seed: 9, ..c }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert_ne!(a.normals, other.normals);
}

/// A first field weak over more than `weak_refit_share` of the cloud is fitted again from the
/// same start with the eikonal term on, the second fit being the fit with it from the start; of
/// the two fields the one whose signs agree better with one closed surface (the lower winding
/// ambiguity) gives the outputs, both rounds are counted, and at the share itself there is no
/// second fit.
#[test]
fn a_weak_field_is_fitted_again_with_the_eikonal_term() {
    // a thin shell: after 100 steps about half its points have |grad f| under 1 (none under 0.5)
    let (cloud, _) = bowl(2000, 5);
    let c = FitConfig { weak_refit_floor: 1.0, ..config(&[Task::Normals], 100) };
    let plain = fit(&cloud, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let share = plain.summary.weak_share;
    assert!(share > 0.2 && share < 0.8 && !plain.summary.weak_refit, "{share}");
    let at_share = fit(&cloud, &FitConfig { weak_refit_share: Some(share), ..c.clone() }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert_eq!((at_share.normals, at_share.summary.weak_refit, at_share.summary.steps_run), (plain.normals.clone(), false, 100));
    // on this machine the second field is kept at weight 0.01 and the first at 0.5 (their
    // ambiguities differ by 2e-5 and 4e-3); which one is asked of the values themselves
    for weight in [0.01, 0.5] {
        let fits = Mutex::new(0);
        let count_fits = |p: &Progress| {
            if p.stage == Stage::Fitting && p.step == 0 {
                *fits.lock().unwrap() += 1;
            }
        };
        let refit = fit(&cloud, &FitConfig { weak_refit_share: Some(share / 2.0), weak_refit_weight: weight, ..c.clone() }, &count_fits, &CancelToken::new()).unwrap();
        let with_term = fit(&cloud, &FitConfig { eikonal_weight: weight, eikonal_floor: 1.0, ..c.clone() }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
        assert!(refit.summary.weak_refit && refit.summary.weak_share == share);
        assert_ne!(with_term.normals, plain.normals);
        let kept = with_term.summary.winding_ambiguity.unwrap() < plain.summary.winding_ambiguity.unwrap();
        assert_eq!(refit.summary.weak_refit_kept, kept, "weight {weight}");
        let (normals, eikonal_weight) = if kept { (&with_term.normals, weight) } else { (&plain.normals, 0.0) };
        assert_eq!(&refit.normals, normals, "weight {weight}: the field with the lower ambiguity gives the outputs");
        assert_eq!((refit.summary.steps_run, refit.summary.rounds.len(), *fits.lock().unwrap()), (200, 2, 2));
        assert_eq!(refit.summary.config.eikonal_weight, eikonal_weight);
        assert_eq!(refit.summary.winding_ambiguity, if kept { with_term.summary.winding_ambiguity } else { plain.summary.winding_ambiguity });
    }
}

/// Refits run in the order `weak_refits` names them while every field fitted without the
/// eikonal term is weak (a wider field at or under `weak_refit_share` ends them, a field with
/// the term does not), each the fit with its changes from the start; of every field fitted
/// the least ambiguous gives the outputs, the earlier on a tie, and the summary lists each
/// field with its weak share and ambiguity.
#[test]
fn refits_run_in_order_while_the_fields_without_the_term_are_weak_and_the_least_ambiguous_is_kept() {
    let (cloud, _) = bowl(2000, 5);
    // after 100 steps 54% of its points have |grad f| under 1; the refits' spread (here
    // narrower than the first fit's 0.15) and the term's weight are chosen so that each
    // refit's field has fewer (45% and 51%)
    let c = FitConfig { weak_refit_floor: 1.0, weak_refit_weight: 20.0, weak_refit_query_scale: 0.05, ..config(&[Task::Normals], 100) };
    let alone = |c: FitConfig| fit(&cloud, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let plain = alone(c.clone());
    let term = alone(FitConfig { eikonal_weight: 20.0, eikonal_floor: 1.0, ..c.clone() });
    let wider = alone(FitConfig { query_scale: 0.05, ..c.clone() });
    let [plain_share, term_share, wider_share] = [&plain, &term, &wider].map(|f| f.summary.weak_share);
    assert!(wider.normals != plain.normals && wider.normals != term.normals && term.normals != plain.normals);
    assert!(wider_share > 0.0 && wider_share < plain_share && term_share > 0.0 && term_share < plain_share, "{plain_share} {term_share} {wider_share}");
    let (w, e) = (WeakRefit::Wider, WeakRefit::Eikonal);
    let ambiguity = |out: &FitOutput| out.summary.winding_ambiguity.expect("probes clear of the points");
    // the wider field holds: no more refits; below its share: the next; and the term field
    // holding does not end them
    for (share, order, ran) in [((wider_share + plain_share) / 2.0, [w, e], vec![(None, &plain), (Some(w), &wider)]),
        (wider_share.min(term_share) / 2.0, [w, e], vec![(None, &plain), (Some(w), &wider), (Some(e), &term)]),
        ((wider_share.max(term_share) + plain_share) / 2.0, [e, w], vec![(None, &plain), (Some(e), &term), (Some(w), &wider)])]
    {
        let out = alone(FitConfig { weak_refit_share: Some(share), weak_refits: order.to_vec(), ..c.clone() });
        let listed: Vec<FieldFitted> = ran.iter().map(|(refit, f)| FieldFitted { refit: *refit, from_first_field: false, weak_share: f.summary.weak_share, winding_ambiguity: f.summary.winding_ambiguity }).collect();
        assert_eq!(out.summary.fields_fitted, listed, "share {share}, {order:?}");
        let (kept, best) = ran.iter().min_by(|a, b| ambiguity(a.1).total_cmp(&ambiguity(b.1))).expect("fields");
        assert_eq!((&out.normals, out.summary.kept_refit, out.summary.weak_refit_kept), (&best.normals, *kept, kept.is_some()), "share {share}, {order:?}");
        assert_eq!((out.summary.config.query_scale, out.summary.config.eikonal_weight), (best.summary.config.query_scale, best.summary.config.eikonal_weight));
        assert_eq!((out.summary.steps_run, out.summary.rounds.len(), out.summary.weak_share), (100 * ran.len(), ran.len(), plain_share));
    }
}

/// With `weak_refit_warm_steps` the refits run first from the first field, each the fit from
/// that field (as `--init-from` it, with the refit's changes) for those steps at
/// `weak_refit_warm_learning_rate`; only where none of them came out less ambiguous than the
/// first field do they run again from the start. Of all the fields the least ambiguous is kept.
#[test]
fn refits_start_from_the_first_field_and_from_the_start_only_where_that_did_not_help() {
    let (cloud, _) = bowl(2000, 5);
    let c = FitConfig { weak_refit_floor: 1.0, weak_refit_query_scale: 0.05, weak_refits: vec![WeakRefit::Wider], ..config(&[Task::Normals], 100) };
    let alone = |c: &FitConfig, init: Option<&lgsf_fit::StoredField>| fit_from(&cloud, c, init, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let first = alone(&c, None);
    let stored = field_from_bytes(&field_to_bytes(&first.field.net, &first.field.normalization, &Default::default()).unwrap()).unwrap();
    let from_start = alone(&FitConfig { query_scale: 0.05, ..c.clone() }, None);
    let entry = |refit, from_first_field, f: &FitOutput| FieldFitted { refit, from_first_field, weak_share: f.summary.weak_share, winding_ambiguity: f.summary.winding_ambiguity };
    let ambiguity = |f: &FitOutput| f.summary.winding_ambiguity.expect("probes clear of the points");
    let mut helped_or_not = Vec::new();
    for (steps, rate) in [(60, 3e-3), (90, 1e-2)] {
        let warm = FitConfig { weak_refit_share: Some(0.0), weak_refit_warm_steps: Some(steps), weak_refit_warm_learning_rate: rate, ..c.clone() };
        let out = alone(&warm, None);
        let from_first = alone(&FitConfig { query_scale: 0.05, warm_start_max_iter: steps, warm_start_learning_rate: rate, ..c.clone() }, Some(&stored));
        let helped = ambiguity(&from_first) < ambiguity(&first);
        let mut fields = vec![(entry(None, false, &first), &first), (entry(Some(WeakRefit::Wider), true, &from_first), &from_first)];
        if !helped {
            fields.push((entry(Some(WeakRefit::Wider), false, &from_start), &from_start));
        }
        assert_eq!(out.summary.fields_fitted, fields.iter().map(|f| f.0).collect::<Vec<_>>(), "{steps} steps at {rate}");
        let kept = (0..fields.len()).min_by(|&a, &b| ambiguity(fields[a].1).total_cmp(&ambiguity(fields[b].1))).expect("fields");
        assert_eq!((out.summary.kept_field, &out.normals), (kept, &fields[kept].1.normals), "{steps} steps at {rate}");
        assert_eq!((out.summary.steps_run, out.summary.rounds[1].max_iter), (100 + steps + if helped { 0 } else { 100 }, steps));
        helped_or_not.push(helped);
    }
    assert_eq!(helped_or_not, [true, false], "both ways exercised");
    // never more steps than the first fit's
    let long = FitConfig { weak_refit_warm_steps: Some(1_000), ..c.clone() };
    assert_eq!((long.weak_refit(WeakRefit::Eikonal, true).max_iter, long.weak_refit(WeakRefit::Eikonal, true).warm_up), (100, c.warm_up));
}

#[test]
fn a_settled_fit_stops_early_the_same_way_every_time() {
    let (cloud, truth) = sphere(2000, 2.0, 0.02, 6);
    // on a noisy sample the decayed branches differ by a few degrees for thousands of steps
    // (the field's fit to the noise changes), so the test asks for agreement within 4
    let c = FitConfig {
        stop_on_convergence: true,
        warm_up: 200,
        convergence_first: 200,
        convergence_growth: 2.0,
        convergence_threshold_deg: 4.0,
        convergence_decay: 0.2,
        ..config(&[Task::Normals], 20_000)
    };
    let reports = Mutex::new(Vec::new());
    let a = fit(&cloud, &c, &|p: &Progress| reports.lock().unwrap().push(p.clone()), &CancelToken::new()).unwrap();
    let s = &a.summary;
    assert_eq!(s.stop_reason, StopReason::Converged);
    assert!(s.steps_run < 10_000, "a sphere settles long before the cap: {} steps", s.steps_run);
    assert_eq!((s.rounds.len(), s.rounds[0].steps_run, s.rounds[0].max_iter), (1, s.steps_run, 20_000));
    // branches after 200 steps and twice as many each time; only the last agreed
    let branches = &s.rounds[0].probe_changes;
    assert!(branches.iter().enumerate().all(|(i, b)| b.step == 200 << i), "{branches:?}");
    assert!(branches.iter().all(|b| b.decay_steps == (b.step as f64 * 0.2).ceil() as usize));
    assert!(branches[0].mean_deg.is_none() && branches.len() >= 2, "{branches:?}");
    let (last, earlier) = branches.split_last().unwrap();
    assert!(last.mean_deg.unwrap() < 4.0 && earlier[1..].iter().all(|b| b.mean_deg.unwrap() >= 4.0), "{branches:?}");
    // every step counts: the main line up to the last branch, and every branch's decay
    assert_eq!(s.steps_run, last.step + branches.iter().map(|b| b.decay_steps).sum::<usize>());
    let e = normal_errors(&a.normals, &truth);
    assert!(!e.flipped && e.rmse_oriented < 8.0, "{e:?}");
    // progress: the cap as total_steps while fitting, then the reason on every later report
    let reports = reports.into_inner().unwrap();
    let last_fit = reports.iter().rposition(|p| p.stage == Stage::Fitting).unwrap();
    assert!(reports[..last_fit].iter().all(|p| p.stop_reason.is_none() && (p.stage != Stage::Fitting || p.total_steps == 20_000)));
    assert_eq!((reports[last_fit].step, reports[last_fit].total_steps), (s.steps_run as u64, 20_000));
    assert!(reports[last_fit..].iter().all(|p| p.stop_reason == Some(StopReason::Converged)));
    // the same seed and thread count stop at the same step with the same normals
    let b = fit(&cloud, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert_eq!((b.summary.steps_run, &b.normals), (s.steps_run, &a.normals));
    // without the option the cap is run
    let capped = fit(&cloud, &FitConfig { stop_on_convergence: false, max_iter: 300, warm_up: 30, ..c }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert_eq!((capped.summary.steps_run, capped.summary.stop_reason), (300, StopReason::MaxIter));
    assert!(capped.summary.rounds[0].probe_changes.is_empty());
}

#[test]
fn a_time_budget_ends_the_training_in_time() {
    let (cloud, _) = sphere(2000, 2.0, 0.02, 7);
    let c = FitConfig { time_budget_s: Some(0.5), tasks: vec![Task::Normals, Task::Denoise], denoise_rounds: 1, ..config(&[], 1_000_000) };
    let out = fit(&cloud, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let s = &out.summary;
    assert_eq!(s.stop_reason, StopReason::TimeBudget);
    assert_eq!(s.rounds.len(), 2, "the refit shares the budget");
    assert!(s.rounds.iter().all(|r| r.stop_reason == StopReason::TimeBudget && r.steps_run >= 10 && r.steps_run < 1_000_000), "{:?}", s.rounds);
    let fitting: f64 = s.stage_seconds.iter().filter(|(st, _)| *st == Stage::Fitting).map(|(_, secs)| secs).sum();
    // generous: the point is that a million-step cap did not run
    assert!(fitting < 5.0, "{fitting} s of training for a 0.5 s budget");
}

#[test]
fn a_second_capture_starts_from_the_first_captures_field() {
    let c = config(&[Task::Normals], 400);
    let (first, _) = sphere(2000, 2.0, 0.02, 8);
    let earlier = fit(&first, &c, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    // through the file format, as the service and `--init-from` do
    let bytes = field_to_bytes(&earlier.field.net, &earlier.field.normalization, &Default::default()).unwrap();
    let field = field_from_bytes(&bytes).unwrap();
    assert_eq!(field.net, earlier.field.net);
    // another sample of the same sphere, fitted for 30 steps: from the field it is as good as
    // the first fit; from the sphere init it is not
    let (second, truth) = sphere(2000, 2.0, 0.02, 9);
    let short = FitConfig { max_iter: 30, warm_up: 3, warm_start_max_iter: 30, ..c.clone() };
    let warm = fit_from(&second, &short, Some(&field), &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let cold = fit(&second, &short, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert_eq!((warm.summary.steps_run, warm.summary.config.learning_rate), (30, short.warm_start_learning_rate), "the warm schedule");
    let (warm_e, cold_e) = (normal_errors(&warm.normals, &truth), normal_errors(&cold.normals, &truth));
    assert!(!warm_e.flipped && warm_e.rmse_oriented < 6.0, "{warm_e:?}");
    assert!(cold_e.rmse_oriented > 1.5 * warm_e.rmse_oriented, "cold {cold_e:?} warm {warm_e:?}");
    assert_eq!(warm.field.normalization, field.normalization, "fitted in the first capture's frame");
    // a field of another shape, and a cloud somewhere else, are refused
    let wider = FitConfig { hidden_width: 32, ..short.clone() };
    let err = fit_from(&second, &wider, Some(&field), &|_: &Progress| {}, &CancelToken::new()).unwrap_err();
    assert!(matches!(err, FitError::Init(_)) && err.to_string().contains("4x64"), "{err}");
    let moved = PointCloud::from_positions(second.positions.iter().map(|p| [p[0] + 3.0, p[1], p[2]]).collect());
    let err = fit_from(&moved, &short, Some(&field), &|_: &Progress| {}, &CancelToken::new()).unwrap_err();
    assert!(matches!(err, FitError::Init(_)) && err.to_string().contains("does not lie where"), "{err}");
    assert!(field.check_cloud(&moved.positions).is_err() && field.check_cloud(&second.positions).is_ok());
}

#[test]
fn noisy_clouds_get_the_noisy_profile() {
    let c = FitConfig { noise_adaptive: true, noisy_max_iter: 20, noisy_kappa: 16, noisy_denoise_rounds: 1, ..config(&[Task::Normals, Task::Denoise], 40) };
    let (totals, rounds) = (Mutex::new(Vec::new()), Mutex::new(Vec::new()));
    let record = |p: &Progress| match p.stage {
        Stage::Fitting => totals.lock().unwrap().push(p.total_steps),
        Stage::Denoising => rounds.lock().unwrap().push(p.total_steps),
        _ => {}
    };
    let (clean, _) = sphere(3000, 2.0, 0.0, 5);
    let out = fit(&clean, &c, &record, &CancelToken::new()).unwrap();
    assert!(out.summary.noise_ratio < 0.1 && !out.summary.noisy_profile, "clean sphere: {}", out.summary.noise_ratio);
    assert_eq!((out.summary.config.max_iter, out.summary.config.kappa), (40, c.kappa));
    assert!(rounds.lock().unwrap().iter().all(|&r| r == 1), "a clean cloud is projected once");
    // noise of 5% of the radius is about 0.8 of the point spacing of 3,000 points (ratio ~0.57)
    let (noisy, _) = sphere(3000, 2.0, 0.1, 5);
    totals.lock().unwrap().clear();
    let out = fit(&noisy, &c, &record, &CancelToken::new()).unwrap();
    assert!(out.summary.noisy_profile, "noisy sphere: {}", out.summary.noise_ratio);
    assert_eq!((out.summary.config.max_iter, out.summary.config.kappa), (20, 16));
    assert!(totals.lock().unwrap().iter().all(|&t| t == 20), "progress counts the noisy profile's steps");
    assert_eq!(*rounds.lock().unwrap().last().unwrap(), 2, "a noisy cloud is refitted once");
    assert_eq!(totals.lock().unwrap().len(), 2 * 3, "two fits, each reporting 0, 10 and 20 steps");
    // without adaptation the same cloud keeps the configured schedule
    let fixed = fit(&noisy, &FitConfig { noise_adaptive: false, ..c.clone() }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    assert!(!fixed.summary.noisy_profile && fixed.summary.config.max_iter == 40);
    // above 20K points its neighbourhood keeps the extent it has at 20K: 60K points with noise
    // of 0.75% of the radius measure 0.54 with six neighbours (numpy), as noisy as the cloud
    // above, but 0.45 with the 18 that `noise_neighbours` gives
    let (dense, _) = sphere(60_000, 2.0, 0.015, 6);
    let dense = fit(&dense, &FitConfig { tasks: vec![Task::Normals], ..c.clone() }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let ratio = dense.summary.noise_ratio;
    assert!(!dense.summary.noisy_profile && (0.4..0.5).contains(&ratio), "dense sphere: {ratio}");
    // the ratio is measured on the points the field is fitted to: a tenth of them are three
    // times as far apart, so the same noise is a smaller share of the spacing
    let sparse = fit(&noisy, &FitConfig { max_fit_points: 300, ..c }, &|_: &Progress| {}, &CancelToken::new()).unwrap();
    let (dense_ratio, sparse_ratio) = (out.summary.noise_ratio, sparse.summary.noise_ratio);
    assert!(sparse_ratio < 0.8 * dense_ratio && !sparse.summary.noisy_profile, "{sparse_ratio} vs {dense_ratio}");
}

#[test]
fn cancel_stops_a_fit() {
    let (cloud, _) = sphere(1000, 1.0, 0.01, 5);
    let cancel = CancelToken::new();
    let steps = Mutex::new(0u64);
    let progress = |p: &Progress| {
        if p.stage == Stage::Fitting && p.step >= 20 {
            cancel.cancel();
        }
        *steps.lock().unwrap() = p.step;
    };
    let mut c = config(&[Task::Normals], 100_000);
    c.progress_every = 10;
    let result = fit(&cloud, &c, &progress, &cancel);
    assert!(matches!(result, Err(FitError::Canceled)), "{result:?}");
    assert!(*steps.lock().unwrap() <= 30);
}

#[test]
fn degenerate_input_is_rejected() {
    let line: Vec<[f64; 3]> = (0..100).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
    let err = fit(&PointCloud::from_positions(line), &config(&[Task::Normals], 10), &|_: &Progress| {}, &CancelToken::new()).unwrap_err();
    assert!(matches!(err, FitError::InvalidInput(_)), "{err}");
    let few: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, (i * i) as f64, 1.0 / (1 + i) as f64]).collect();
    assert!(fit(&PointCloud::from_positions(few), &config(&[Task::Normals], 10), &|_: &Progress| {}, &CancelToken::new()).is_err());
}
