//! `FitConfig`: every hyperparameter of the method in one plain struct, with presets.

use crate::train::scaled_warm_up;
use serde::{Deserialize, Serialize};

/// Most refits a denoising run may ask for (`denoise_rounds`, `noisy_denoise_rounds`): each
/// costs a whole fit.
const MAX_DENOISE_ROUNDS: usize = 10;

/// Longest `time_budget_s`: 30 days.
const MAX_TIME_BUDGET_S: f64 = 30.0 * 86_400.0;

/// The fields the noisy profile replaces, with their `noisy_*` counterparts.
const NOISY_COUNTERPARTS: [(&str, &str); 20] = [
    ("max_iter", "noisy_max_iter"),
    ("knn_k", "noisy_knn_k"),
    ("kappa", "noisy_kappa"),
    ("theta_deg", "noisy_theta_deg"),
    ("denoise_rounds", "noisy_denoise_rounds"),
    ("orient_by_visibility", "noisy_orient_by_visibility"),
    ("orientation_evidence", "noisy_orientation_evidence"),
    ("orientation_threshold", "noisy_orientation_threshold"),
    ("orient_globally", "noisy_orient_globally"),
    ("orient_stacked_layers", "noisy_orient_stacked_layers"),
    ("orient_by_parity", "noisy_orient_by_parity"),
    ("orient_lone_points", "noisy_orient_lone_points"),
    ("orient_weak_field", "noisy_orient_weak_field"),
    ("orient_zero_set_sides", "noisy_orient_zero_set_sides"),
    ("zero_set_side_gap_share", "noisy_zero_set_side_gap_share"),
    ("zero_set_side_region_kurtosis", "noisy_zero_set_side_region_kurtosis"),
    ("local_fit", "noisy_local_fit"),
    ("jet_directions", "noisy_jet_directions"),
    ("eikonal_weight", "noisy_eikonal_weight"),
    ("weak_refit_share", "noisy_weak_refit_share"),
];

/// What a fit produces beyond the fitted field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Oriented outward unit normals for every input point (`normals.ply`).
    Normals,
    /// Every input point projected onto the fitted surface (`denoised.ply`).
    Denoise,
    /// The zero level set as a triangle mesh (`mesh.ply`, optionally `mesh.obj`).
    Mesh,
}

/// The evidence the visibility check weighs each normal's sign with (`lgsf-fit`'s
/// orientation module; BENCHMARKS.md, "Orientation on thin parts").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SignEvidence {
    /// Points in depth buffers with a depth tolerance of 1.5 spacings, pooled over the 16
    /// nearest points: for noisy clouds, whose thin parts' two sides are mixed.
    Neighbours,
    /// Discs in depth buffers with a tolerance of half a spacing, pooled over each sheet of
    /// agreeing normals: for clean and low-noise clouds, whose walls are resolved.
    Sheets,
    /// Points in depth buffers as `Neighbours`, pooled over the 32 nearest points on the
    /// point's own side of the field's zero set: where the field put one zero crossing
    /// through both sides of a thin part, each side's views decide for that side alone
    /// (where the views of the point's 16 nearest do not clearly confirm its sign); a point
    /// the views leave undecided follows the decided points near it on its side.
    Sides,
}

/// Where the training of a fit starts (when it does not start from an earlier fit's field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// The geometric initialisation: a sphere of radius `init_radius`.
    Sphere,
    /// The learned initialization that ships with lgsf (`lgsf meta-train`; BENCHMARKS.md,
    /// "A learned initialization"), for the 8x128 network of `default` and `fast`.
    Meta,
}

/// A refit of a field that came out weak (`FitConfig::weak_refits`), from the first fit's start
/// or from the first field (`FitConfig::weak_refit_warm_steps`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeakRefit {
    /// The eikonal term on (`weak_refit_weight`, floor `weak_refit_floor`): for a field flat
    /// over much of the shape.
    Eikonal,
    /// The queries spread wider (`weak_refit_query_scale`), no eikonal term: for a field weak
    /// between a wall's two close sides.
    Wider,
    /// Both.
    WiderEikonal,
}

impl WeakRefit {
    /// Whether the refit fits with the eikonal term on.
    pub fn has_term(self) -> bool {
        matches!(self, Self::Eikonal | Self::WiderEikonal)
    }
}

/// Named hyperparameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The paper's schedule: 8x256 network, 5,000 + 2,500 points per step, 20,000 steps.
    Paper,
    /// The measured best accuracy-per-CPU-second trade-off (see BENCHMARKS.md).
    Default,
    /// A cheaper budget for previews (see BENCHMARKS.md).
    Fast,
    /// A few hundred steps of a small network: for tests and smoke checks only.
    Tiny,
}

impl std::str::FromStr for Preset {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        serde_json::from_value(serde_json::Value::String(s.to_owned()))
            .map_err(|_| ConfigError(format!("unknown preset `{s}` (expected paper, default, fast or tiny)")))
    }
}

/// An invalid configuration, with a message naming the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid fit configuration: {0}")]
pub struct ConfigError(pub String);

/// All hyperparameters of a fit. Defaults are the paper's values (method.md), except where
/// a preset says otherwise; every field is also a CLI flag and a JSON override.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitConfig {
    /// Outputs to produce.
    pub tasks: Vec<Task>,
    /// Hidden layers of the MLP (paper: 8).
    pub hidden_layers: usize,
    /// Width of every hidden layer (paper: 256).
    pub hidden_width: usize,
    /// The input is concatenated (and the sum scaled by 1/sqrt 2) before this hidden layer
    /// (paper: hidden_layers / 2 = 4). 0 disables the skip.
    pub skip_layer: usize,
    /// Bias of the output layer at initialisation, i.e. the radius of the initial sphere
    /// (positive inside; paper 0.5). Presets other than `paper` use 0.9, which encloses the
    /// whole normalized bounding box: every point then starts inside, and open surfaces
    /// (scans, patches) get one consistent orientation instead of flipping near their rims.
    pub init_radius: f32,
    /// Where training starts: `sphere` (the sphere of `init_radius`) or `meta` (the shipped
    /// learned initialization, for its architecture only).
    pub init: Init,
    /// xi: sigma_i is the distance to the xi-th nearest neighbour (paper: 25 for 100K points).
    pub dis_k: usize,
    /// Base scale of the query noise; multiplied by max(1, sqrt(N / 20000)) (paper: 0.15).
    pub query_scale: f64,
    /// Target size of the query set Q; copies = clamp(floor(query_pool / N), 1, 10 if N >= 100K).
    pub query_pool: usize,
    /// K: nearest raw points kept per query for the multi-scale L_v (scales {1, K/2, K}; paper 8).
    pub knn_k: usize,
    /// Clouds larger than this are subsampled for fitting (paper: 300,000).
    pub max_fit_points: usize,
    /// Leave the cloud's outliers (`lgsf_geom::find_outliers`: points far from everything,
    /// a few spacings off the sheet their neighbours sample, or off their neighbours' plane
    /// by more than its noise) out of the fit, the
    /// normalization, the orientation and `denoised.ply`; they still get the field's normal
    /// and are marked by the `outlier` property of `normals.ply` (BENCHMARKS.md, "Outliers").
    pub outlier_removal: bool,
    /// Nearest points whose mean distance is a point's isolation in `outlier_removal` (4 to 64).
    pub outlier_neighbours: usize,
    /// Isolation, in medians of the cloud's, above which a point is an outlier (2 to 100).
    pub outlier_global_ratio: f64,
    /// Isolation, in medians of its neighbours', above which a point is an outlier (1.5 to 100).
    pub outlier_local_ratio: f64,
    /// Distance from the plane of its `2 * outlier_neighbours` nearest, in their RMS
    /// distances from it, above which a point is an outlier (2 to 100).
    pub outlier_plane_ratio: f64,
    /// Queries q drawn per step (paper: 5,000).
    pub queries_per_step: usize,
    /// Raw points p drawn per step (paper: 2,500).
    pub points_per_step: usize,
    /// Weight of f(q')^2 in L_sd (paper: 10).
    pub sd_projected_weight: f32,
    /// lambda1, weight of L_d (paper: one of 0.05, 0.1, 0.3).
    pub lambda_d: f32,
    /// lambda2, weight of L_n (paper: 0.01).
    pub lambda_n: f32,
    /// Weight of NeuralGF's point-distance term on the batch's raw points, mean |f(p)|
    /// (method.md section 3; not in the paper's equations: 0 leaves it out).
    pub raw_distance_weight: f32,
    /// Weight of the eikonal term, the mean squared distance of |grad f| from the band
    /// [`eikonal_floor`, 1] over the batch's queries and raw points, which holds the field's
    /// slope up where LGSF's losses let it flatten (BENCHMARKS.md, "Holding |grad f| up"; not
    /// in the paper's equations: 0 leaves it out).
    pub eikonal_weight: f32,
    /// `eikonal_weight` for a noisy cloud.
    pub noisy_eikonal_weight: f32,
    /// The lower end of the eikonal term's band, in (0, 1]: 1 holds |grad f| at 1, as for a
    /// signed distance; lower only keeps the field from flattening.
    pub eikonal_floor: f32,
    /// Fit a cloud again (`weak_refits`), each fit from the same start, when more than this
    /// share of its points came out of the first field with |grad f| below `weak_refit_floor`
    /// (a field that flattened; BENCHMARKS.md, "A second fit for a field that flattened"); of
    /// all the fields fitted, the one whose oriented normals' signs agree best with one closed
    /// surface (the lowest `winding_ambiguity`) gives the outputs. `None` never refits, nor
    /// does a fit with a `time_budget_s`.
    pub weak_refit_share: Option<f64>,
    /// `weak_refit_share` for a noisy cloud.
    pub noisy_weak_refit_share: Option<f64>,
    /// The fits `weak_refit_share` asks for, in order: each runs while every field fitted so
    /// far without the eikonal term (the first, and the `Wider` refits) came out more than
    /// `weak_refit_share` weak, so a wider field that holds ends them. A field fitted with the
    /// term does not: the term holds its slope up, and its weak share did not tell a good field
    /// from a bad one (BENCHMARKS.md, "Three refits for a weak field").
    pub weak_refits: Vec<WeakRefit>,
    /// The eikonal term's weight in the refits that have it (`WeakRefit::Eikonal`,
    /// `WeakRefit::WiderEikonal`).
    pub weak_refit_weight: f32,
    /// The |grad f| below which a point of a field is weak, and the eikonal term's floor in
    /// the refits that have it, in (0, 1].
    pub weak_refit_floor: f32,
    /// The query spread (`query_scale`) of the wider refits (`WeakRefit::Wider`,
    /// `WeakRefit::WiderEikonal`). Wider queries (0.5) rescued the fields of some walls one or
    /// two spacings thick, and not those of fins under a spacing or of fields flat over the
    /// whole shape (BENCHMARKS.md, "Wider queries for a field that flattened").
    pub weak_refit_query_scale: f64,
    /// Run the refits (`weak_refits`, the same rule) from the first field first, each for this
    /// many steps (at most the first fit's; peak rate `weak_refit_warm_learning_rate`, the
    /// warm-up's share of the steps kept), and from the first fit's start only where none of
    /// them came out less ambiguous than the first field; `None` refits from the start only.
    /// A refit from the first field keeps what that field got right at a fraction of a fit's
    /// steps, and also the thin parts it merged (BENCHMARKS.md, "Refits from the first
    /// field").
    pub weak_refit_warm_steps: Option<usize>,
    /// Peak learning rate of a refit from the first field (`weak_refit_warm_steps`).
    pub weak_refit_warm_learning_rate: f64,
    /// Differentiate L_d through n_p, the field's normal at each query's nearest raw point
    /// (one more backward pass per step); false holds n_p constant within each step.
    pub near_normal_gradient: bool,
    /// rho in the L_n confidence weight exp(-rho |f(q)|) (paper: 60).
    pub rho: f32,
    /// Adam learning rate at the end of warm-up (paper: 1e-3).
    pub learning_rate: f64,
    /// Adam beta1.
    pub adam_beta1: f64,
    /// Adam beta2.
    pub adam_beta2: f64,
    /// Adam epsilon.
    pub adam_eps: f64,
    /// Training steps (paper: 20,000).
    pub max_iter: usize,
    /// Linear warm-up steps before the half-cosine decay (paper: 10,000). Given `max_iter`
    /// without `warm_up`, [`FitConfig::from_params`] scales the preset's warm-up with it.
    pub warm_up: usize,
    /// Stop once more steps no longer change the answer, with `max_iter` as a cap: after
    /// `convergence_first` steps (at least the warm-up) and then after every
    /// `convergence_growth` times as many, the fit is branched and the branch's learning
    /// rate decays to 0 (half cosine) over `convergence_decay` times the steps so far; when
    /// the normals of `convergence_probes` fitted points in two successive branches differ by
    /// less than `convergence_threshold_deg` on average, the last branch is the field
    /// (BENCHMARKS.md, "Stopping on convergence"). Branch steps count in `steps_run`.
    pub stop_on_convergence: bool,
    /// Steps before the first branch (at least 100; the warm-up if longer).
    pub convergence_first: usize,
    /// Factor between successive branch points (1.1 to 4).
    pub convergence_growth: f64,
    /// Fitted points whose normals the branches are compared on (16 to 100,000).
    pub convergence_probes: usize,
    /// Mean angle in degrees (0 to 90) below which two branches agree.
    pub convergence_threshold_deg: f64,
    /// Length of a branch's decay as a share of the steps before it (0 to 1].
    pub convergence_decay: f64,
    /// Training steps of a fit that starts from an earlier field (`lgsf fit --init-from`, a
    /// job's `init_from`), for every cloud, in place of `max_iter` and `noisy_max_iter`, with
    /// the same share of warm-up (BENCHMARKS.md, "Warm starts from an earlier fit").
    pub warm_start_max_iter: usize,
    /// Peak learning rate of a fit that starts from an earlier field.
    pub warm_start_learning_rate: f64,
    /// Wall-clock seconds (at most 30 days) for the training steps of all rounds together
    /// (none: no limit). The step count is chosen from the pace of each round's first 20
    /// steps, which always run, and re-checked every 50, keeping the schedule's decay at the
    /// end; the other stages come on top. A fit with a budget depends on the machine's
    /// speed, so it is not reproducible step for step.
    pub time_budget_s: Option<f64>,
    /// kappa: neighbours in P u Q aggregated into each normal (Eq. 12; paper 8).
    pub kappa: usize,
    /// theta in degrees for the angular weight of Eq. 12 (paper: 15, i.e. pi/12).
    pub theta_deg: f64,
    /// Fit noisy clouds with the `noisy_*` values below: when the input's noise ratio
    /// (`lgsf_geom::cloud_noise_ratio`, recorded in the summary) is at least `noisy_threshold`.
    /// A deep field that keeps training follows the noise; fewer steps, a wider L_v filter
    /// and a wider Eq. 12 aggregation are more accurate there (BENCHMARKS.md, "Noisy clouds").
    pub noise_adaptive: bool,
    /// Noise ratio from which a cloud counts as noisy (with 6 neighbours, 0.6%-of-diagonal noise
    /// measures 0.55-0.59 on the 20K-point benchmark, 0.12% at most 0.39, clean shapes at most
    /// 0.17; at 100K points, with 30, 0.71-0.82, 0.12% at most 0.41, clean at most 0.20).
    pub noisy_threshold: f64,
    /// Training steps for a noisy cloud; `warm_up` is scaled by `noisy_max_iter / max_iter`.
    pub noisy_max_iter: usize,
    /// K of the multi-scale L_v for a noisy cloud.
    pub noisy_knn_k: usize,
    /// kappa of Eq. 12 for a noisy cloud.
    pub noisy_kappa: usize,
    /// theta of Eq. 12, in degrees, for a noisy cloud.
    pub noisy_theta_deg: f64,
    /// `denoise_rounds` for a noisy cloud: one refit on the projected points roughly halves
    /// what is left of 2-3% noise (BENCHMARKS.md, "Denoising").
    pub noisy_denoise_rounds: usize,
    /// `orient_by_visibility` for a noisy cloud.
    pub noisy_orient_by_visibility: bool,
    /// `orientation_evidence` for a noisy cloud.
    pub noisy_orientation_evidence: SignEvidence,
    /// `orientation_threshold` for a noisy cloud.
    pub noisy_orientation_threshold: f64,
    /// `local_fit` for a noisy cloud.
    pub noisy_local_fit: bool,
    /// `orient_globally` for a noisy cloud.
    pub noisy_orient_globally: bool,
    /// `orient_stacked_layers` for a noisy cloud.
    pub noisy_orient_stacked_layers: bool,
    /// `orient_lone_points` for a noisy cloud.
    pub noisy_orient_lone_points: bool,
    /// `orient_by_parity` for a noisy cloud.
    pub noisy_orient_by_parity: bool,
    /// `orient_weak_field` for a noisy cloud.
    pub noisy_orient_weak_field: bool,
    /// `orient_zero_set_sides` for a noisy cloud.
    pub noisy_orient_zero_set_sides: bool,
    /// `zero_set_side_gap_share` for a noisy cloud.
    pub noisy_zero_set_side_gap_share: f64,
    /// `zero_set_side_region_kurtosis` for a noisy cloud.
    pub noisy_zero_set_side_region_kurtosis: Option<f64>,
    /// Refits on the denoised cloud after the first projection (at most 10).
    pub denoise_rounds: usize,
    /// Flip the normals whose sign the cloud's visibility contradicts: each point is looked
    /// at from `orientation_views` directions through a depth buffer of the cloud, and a
    /// normal is flipped when the evidence pooled over its neighbours or its sheet
    /// (`orientation_evidence`) says it faces away from the views that see it (ratio below
    /// `-orientation_threshold`). Either way every point gets a `confidence` in its sign from
    /// the same evidence (BENCHMARKS.md, "Orientation on thin parts").
    pub orient_by_visibility: bool,
    /// How the visibility check takes and pools its votes: `neighbours`, `sheets` or `sides`.
    pub orientation_evidence: SignEvidence,
    /// Where the check looks at discs (`orientation_evidence` `sheets`), a point facing away
    /// from a view more than 0.35 spacings behind a disc that faces it gets no vote from that
    /// view: it is the far side of a wall thinner than the depth tolerance, and would vote
    /// against its own right sign (BENCHMARKS.md, "The far side of walls thinner than the
    /// depth tolerance"). On in `default`; off in `fast`, whose fields it did not help.
    pub drop_far_side_votes: bool,
    /// Take the direction of a local plane fit instead of the field's where the local surface
    /// is resolved: the `local_fit_neighbours` nearest points lie on a plane (surface
    /// variation below `local_fit_max_variation`) and the field's direction differs from the
    /// plane's by more than `local_fit_min_disagreement_deg`. The sign stays the field's,
    /// checked by the visibility check afterwards (BENCHMARKS.md, "Clean and low-noise clouds: discs, sheets and
    /// local planes").
    pub local_fit: bool,
    /// After the sign check, give points the direction of their adaptive-scale jet
    /// (`lgsf_geom::adaptive_jets`: a degree-2 fit at the largest of 10 to 64 nearest points
    /// that face its way whose residual the local noise explains), on the side of its
    /// checked normal: every point that has one, or weighed against the field's direction
    /// with `jet_blend`; points without a jet keep theirs (BENCHMARKS.md, "Local jets" and
    /// "Field or jet, point by point").
    pub jet_directions: bool,
    /// `jet_directions` for a noisy cloud.
    pub noisy_jet_directions: bool,
    /// How many times the local noise level a jet's residual variance may be (1 to 100).
    pub jet_noise_factor: f64,
    /// With `jet_directions`, average each point's direction with its jet's by inverse
    /// error variances instead of taking the jet's: the jet's error variance is
    /// `jet_bias_factor` times the variance its fit says the noise leaves, the field's what
    /// is left of their squared disagreement, both pooled over the 64 nearest points that
    /// face its way. The jets win where the field smooths what the points resolve, the field
    /// where the noise is large against the spacing.
    pub jet_blend: bool,
    /// How many times its noise variance a jet's error variance is taken to be in
    /// `jet_blend` (1 to 100).
    pub jet_bias_factor: f64,
    /// In `jet_blend`, the squared point spacings (0 to 100) by which the points' mean
    /// squared distance from the field's zero set, pooled like the rest, may exceed what a
    /// field that follows the surface leaves (0.8 of the jets' noise level) before the jets'
    /// bias factor falls halfway to 1: where the points lie further from the field than their
    /// noise explains, the field smooths detail the jets resolve, as on a dense scan (0: the
    /// factor everywhere).
    pub jet_bias_field_excess: f64,
    /// In `jet_blend`, the least number of points (the point included, 4 to 128) of a third
    /// candidate, each point's local plane, weighed with the field's and the jet's directions
    /// by error variances measured from how the three disagree (0: no plane candidate). A
    /// denser cloud's planes take `lgsf_geom::noise_neighbours` points if that is more (30
    /// at 100K points), so that they cover about the same area as at 20K.
    pub jet_blend_plane_neighbours: usize,
    /// Points in each local plane fit, the point included (4 to 64).
    pub local_fit_neighbours: usize,
    /// Largest surface variation `lambda_min / sum lambda` (0 to 1/3) of a resolved patch.
    pub local_fit_max_variation: f64,
    /// Least angle (degrees, 0 to 90) between the field's direction and the plane's for the
    /// plane's to be taken: below it the two agree and the field's detail is kept.
    pub local_fit_min_disagreement_deg: f64,
    /// Flip all normals when the visibility evidence of the whole cloud says they point
    /// inward (a field that came out inside-out); independent of `orient_by_visibility`.
    /// Off for noisy clouds in every preset (`noisy_orient_globally`): there the points no
    /// view decides keep the field's sign.
    pub orient_globally: bool,
    /// After the visibility check (when it flips), turn the normals of a layer that points
    /// into another layer just in front of it facing the same way: along a line through a
    /// closed surface the crossings alternate in direction, so of two stacked layers that
    /// face the same way one is wrong, and it is the one that points into the other where
    /// a field merged the two sides of a thin part or filled a thin gap between parts
    /// (BENCHMARKS.md, "Stacked layers"). Off for noisy clouds in every preset
    /// (`noisy_orient_stacked_layers`), whose noise puts points in front of each other.
    pub orient_stacked_layers: bool,
    /// In `orient_stacked_layers`, the share (0 to 1) of two stacked points' distance along
    /// their normals below which their distances from the field's zero set must add up: each
    /// must lie on a crossing of its own, where two overlapping scans of one surface, which
    /// the field passes between, add up to about their distance (BENCHMARKS.md, "Stacked
    /// layers on their own crossings").
    pub stacked_layer_field_share: f64,
    /// Then (when the visibility check flips), turn the normals whose layer the parity of the
    /// cloud's layers in front of it contradicts: seen from each of the check's views through
    /// a depth buffer of discs, a point of a closed surface with an even number of layers in
    /// front faces the view, with an odd number faces away, whether or not the view sees it
    /// (BENCHMARKS.md, "Parity of the layers in front"). Off for noisy clouds in every preset
    /// (`noisy_orient_by_parity`), whose discs do not lie on their surface.
    pub orient_by_parity: bool,
    /// Last (when the visibility check flips), turn a normal whose nearest points nearly all
    /// face the other way, about its own tangent plane and with signs the views back: a point
    /// left over in a rough place of a dense scan or on the edge of a region the checks
    /// turned, where a thin wall's far side would lie behind it (BENCHMARKS.md, "Lone signs").
    /// Off for noisy clouds in every preset (`noisy_orient_lone_points`).
    pub orient_lone_points: bool,
    /// After those (when the visibility check flips), the points where the field is weak
    /// (`|grad f|` under 0.3 of a signed distance's, as between the close sides of a thin part
    /// it flattened) take the sign of their layer, grown out from the points where it is
    /// strong and the views back the sign (BENCHMARKS.md, "Signs where the field is weak").
    /// Off for noisy clouds in every preset (`noisy_orient_weak_field`): not measured there.
    pub orient_weak_field: bool,
    /// Last (when the visibility check flips), turn a normal that faces the field's zero set
    /// where it runs through a wall whose two sides it merged into one sheet: the point lies
    /// off the zero set and its nearest points lie off it on both sides, with a gap around it
    /// that a single surface's points, clean or noisy, fill (BENCHMARKS.md, "The gap about the
    /// zero set"). A noisy cloud's points lie on both sides of their own surface, where the gap
    /// alone would turn a single surface's points too: `default` turns them there only with
    /// a wider gap and the region kurtosis gate (`noisy_zero_set_side_region_kurtosis`;
    /// BENCHMARKS.md, "Noisy merged walls: two layers in the field's values").
    pub orient_zero_set_sides: bool,
    /// The zero-set side rule's gap: the largest share, in [0, 1], of a point's 128 nearest
    /// points that may lie on the zero set (within 0.06 spacings of it) for the rule to turn it.
    pub zero_set_side_gap_share: f64,
    /// With a value, the zero-set side rule turns only connected regions (over 10 nearest
    /// neighbours) of at least 50 of its candidates whose mean kurtosis of the field's values
    /// over each point's 128 nearest is under it: a wall's two sides make those values
    /// bimodal (under 3), a single noisy surface's scatter as the noise does (about 3).
    pub zero_set_side_region_kurtosis: Option<f64>,
    /// Where the scanner stood, in the input's coordinates: every normal is turned to face
    /// it (`n . (viewpoint - p) >= 0`) instead of taking the visibility check's sign. For a
    /// single capture, an open surface whose sides the field alone cannot tell.
    pub viewpoint: Option<[f64; 3]>,
    /// Without a `viewpoint`, turn every normal to face the sensor that recorded it when the
    /// file says where its sensors stood (E57 scan poses, a PCD `VIEWPOINT`).
    pub orient_to_sensors: bool,
    /// View directions of the visibility check (8 to 1024).
    pub orientation_views: usize,
    /// Pooled evidence ratio (0 to 1) past which a normal is flipped.
    pub orientation_threshold: f64,
    /// Marching-cubes cells along the longest side of the padded bounding box.
    pub mesh_resolution: usize,
    /// Padding of the normalized bounding box for meshing (paper: 0.05).
    pub mesh_padding: f64,
    /// Also write `mesh.obj` next to `mesh.ply`.
    pub mesh_obj: bool,
    /// Seed of every random choice; same seed and thread count give identical output.
    pub seed: u64,
    /// Threads for this fit (0 = all cores).
    pub threads: usize,
    /// Report progress every this many training steps (cancellation is checked every step).
    pub progress_every: usize,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self::preset(Preset::Default)
    }
}

impl FitConfig {
    /// The paper's hyperparameters (method.md), unchanged.
    pub fn paper() -> Self {
        Self {
            tasks: vec![Task::Normals, Task::Denoise, Task::Mesh],
            hidden_layers: 8,
            hidden_width: 256,
            skip_layer: 4,
            init_radius: 0.5,
            init: Init::Sphere,
            dis_k: 25,
            query_scale: 0.15,
            query_pool: 1_000_000,
            knn_k: 8,
            max_fit_points: 300_000,
            outlier_removal: false,
            outlier_neighbours: 8,
            outlier_global_ratio: 4.0,
            outlier_local_ratio: 2.5,
            outlier_plane_ratio: 6.0,
            queries_per_step: 5_000,
            points_per_step: 2_500,
            sd_projected_weight: 10.0,
            lambda_d: 0.1,
            lambda_n: 0.01,
            raw_distance_weight: 0.0,
            eikonal_weight: 0.0,
            noisy_eikonal_weight: 0.0,
            eikonal_floor: 1.0,
            weak_refit_share: None,
            noisy_weak_refit_share: None,
            weak_refits: vec![WeakRefit::Eikonal],
            weak_refit_weight: 0.5,
            // weak as the weak-field sign rule counts it
            weak_refit_floor: crate::orientation::WEAK_FIELD_GRADIENT,
            weak_refit_query_scale: 0.5,
            weak_refit_warm_steps: None,
            weak_refit_warm_learning_rate: 2e-3,
            near_normal_gradient: false,
            rho: 60.0,
            learning_rate: 1e-3,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            max_iter: 20_000,
            warm_up: 10_000,
            stop_on_convergence: false,
            convergence_first: 2_000,
            convergence_growth: 1.5,
            convergence_probes: 1024,
            convergence_threshold_deg: 1.0,
            convergence_decay: 0.2,
            warm_start_max_iter: 20_000,
            warm_start_learning_rate: 1e-3,
            time_budget_s: None,
            kappa: 8,
            theta_deg: 15.0,
            noise_adaptive: false,
            noisy_threshold: 0.5,
            noisy_max_iter: 20_000,
            noisy_knn_k: 8,
            noisy_kappa: 8,
            noisy_theta_deg: 15.0,
            noisy_denoise_rounds: 0,
            noisy_orient_by_visibility: false,
            noisy_orientation_evidence: SignEvidence::Neighbours,
            noisy_orientation_threshold: 0.3,
            noisy_local_fit: false,
            noisy_orient_globally: false,
            denoise_rounds: 0,
            orient_by_visibility: false,
            orientation_evidence: SignEvidence::Neighbours,
            drop_far_side_votes: false,
            local_fit: false,
            jet_directions: false,
            noisy_jet_directions: false,
            jet_noise_factor: 1.5,
            jet_blend: false,
            jet_bias_factor: 4.0,
            jet_bias_field_excess: 0.0,
            jet_blend_plane_neighbours: 0,
            local_fit_neighbours: 10,
            local_fit_max_variation: 0.005,
            local_fit_min_disagreement_deg: 15.0,
            orient_globally: false,
            orient_stacked_layers: false,
            noisy_orient_stacked_layers: false,
            stacked_layer_field_share: 0.3,
            orient_by_parity: false,
            noisy_orient_by_parity: false,
            orient_lone_points: false,
            noisy_orient_lone_points: false,
            orient_weak_field: false,
            noisy_orient_weak_field: false,
            orient_zero_set_sides: false,
            noisy_orient_zero_set_sides: false,
            zero_set_side_gap_share: 0.1,
            noisy_zero_set_side_gap_share: 0.1,
            zero_set_side_region_kurtosis: None,
            noisy_zero_set_side_region_kurtosis: None,
            viewpoint: None,
            orient_to_sensors: false,
            orientation_views: 64,
            orientation_threshold: 0.3,
            mesh_resolution: 256,
            mesh_padding: 0.05,
            mesh_obj: false,
            seed: 0,
            threads: 0,
            progress_every: 10,
        }
    }

    /// The configuration of a named preset.
    pub fn preset(preset: Preset) -> Self {
        let paper = Self::paper();
        // Every preset but the paper's turns a clean or low-noise cloud that came out
        // inside-out as a whole outward (BENCHMARKS.md, "Orientation on thin parts"); a
        // noisy one keeps its field's sign where no view decides, as the views of a noisy
        // thin part can outvote a field that is right on its hidden half (BENCHMARKS.md,
        // "Noisy thin parts: votes pooled on each side of the zero set").
        // Every preset but the paper's also leaves outliers out of the fit (BENCHMARKS.md,
        // "Outliers"; the paper suggests removing them first) and turns normals toward the
        // sensors a file names.
        let ours = Self { init_radius: 0.9, orient_globally: true, outlier_removal: true, orient_to_sensors: true, ..paper.clone() };
        // Eight layers of width 128 (the paper's depth and skip, half its width): at equal CPU
        // time they beat 4x256 on clean and variable-density clouds (BENCHMARKS.md, "Depth
        // against width").
        let small_batch = Self {
            hidden_width: 128,
            queries_per_step: 250,
            points_per_step: 125,
            learning_rate: 2e-3,
            // Twice NeuralGF's query spread: on the 20K-point benchmark it made clean detailed
            // shapes sharper at no cost on high noise (BENCHMARKS.md, "query spread").
            query_scale: 0.3,
            // Noisy clouds (medium and high noise) get the `fast` schedule, a 4x wider L_v
            // filter and a wider aggregation: more accurate there than the full budget, at a
            // third of its cost (BENCHMARKS.md, "Noisy clouds"); their denoised cloud is
            // refitted once (BENCHMARKS.md, "Denoising").
            noise_adaptive: true,
            noisy_max_iter: 8_500,
            noisy_knn_k: 32,
            noisy_kappa: 64,
            noisy_theta_deg: 45.0,
            noisy_denoise_rounds: 1,
            // A field can lose the inside of thin parts and point whole regions inward; the
            // signs are checked against the cloud's visibility (BENCHMARKS.md, "Orientation
            // on thin parts"): sheet by sheet with discs for clean and low-noise clouds, with
            // points pooled over neighbours on the same side of the zero set for noisy ones,
            // whose two sides are mixed.
            orient_by_visibility: true,
            orientation_evidence: SignEvidence::Sheets,
            orientation_threshold: 0.5,
            // Where a clean cloud's field merged the two sides of a wall about a spacing thick
            // or filled a gap of a few, one side points into the other; the views cannot see
            // it (BENCHMARKS.md, "Stacked layers").
            orient_stacked_layers: true,
            // Then the walls no view reaches take the sign the parity of the layers in front
            // of them gives (BENCHMARKS.md, "Parity of the layers in front").
            orient_by_parity: true,
            // Then a point whose trusted neighbours nearly all face the other way about its own
            // tangent plane takes their sign (BENCHMARKS.md, "Lone signs").
            orient_lone_points: true,
            // Last the points where the field is weak take their layer's sign, grown out from
            // where it is strong (BENCHMARKS.md, "Signs where the field is weak").
            orient_weak_field: true,
            noisy_orient_by_visibility: true,
            noisy_orientation_evidence: SignEvidence::Sides,
            noisy_orientation_threshold: 0.3,
            // Where a clean cloud's surface is resolved by its nearest points and the field
            // disagrees with their plane, the plane is right (BENCHMARKS.md, "Clean and
            // low-noise clouds: discs, sheets and local planes"); noisy clouds keep the
            // field's directions.
            local_fit: true,
            noisy_local_fit: false,
            // From an earlier fit's field, 2,000 steps at a quarter of the rate match or beat a
            // fit from the sphere on clean and noisy second captures (BENCHMARKS.md, "Warm
            // starts from an earlier fit").
            warm_start_max_iter: 2_000,
            warm_start_learning_rate: 5e-4,
            ..ours.clone()
        };
        match preset {
            Preset::Paper => paper,
            // Measured on the 20K-point benchmark (BENCHMARKS.md): at a fixed CPU budget, many
            // small-batch steps beat fewer large-batch steps. About 240 s of one core for a clean
            // cloud and 60 s for a noisy one (`fast`: 60 s for every cloud). Clean and low-noise
            // clouds match the field against the 1, 2 and 4 nearest raw points (K 4): sharper
            // detail over 35,000 steps (BENCHMARKS.md, "K 4 for clean and low-noise clouds").
            // After the sign check, a clean or low-noise cloud's directions are averaged with
            // their jets' by what each is measured to miss: the jets win
            // where a dense cloud resolves what the field smooths, the field where the noise
            // is large against the spacing (BENCHMARKS.md, "Field or jet, point by point"),
            // and where the points lie further from the field than their noise explains, as on
            // a dense scan's detail (BENCHMARKS.md, "Field or jet on a dense scan"); each
            // point's plane through 10 points (30 at 100K) is weighed with the two
            // (BENCHMARKS.md, "A third candidate: the local plane").
            Preset::Default => Self {
                // the far side of a wall thinner than the discs' depth tolerance keeps its
                // sign (BENCHMARKS.md, "The far side of walls thinner than the depth tolerance")
                drop_far_side_votes: true,
                max_iter: 35_000,
                warm_up: 3_500,
                knn_k: 4,
                jet_directions: true,
                jet_blend: true,
                jet_bias_field_excess: 0.001,
                jet_blend_plane_neighbours: 10,
                // a clean or low-noise cloud whose field flattened over more than a tenth of
                // its points is fitted again with wider queries, and where that field is weak
                // too, with the eikonal term at both spreads; the field whose signs agree best
                // with one closed surface is kept (BENCHMARKS.md, "Which of the two fields to
                // keep", "Three refits for a weak field")
                weak_refit_share: Some(0.1),
                weak_refits: vec![WeakRefit::Wider, WeakRefit::Eikonal, WeakRefit::WiderEikonal],
                // last, a clean or low-noise wall the field merged into one sheet has its two
                // sides face away from it (BENCHMARKS.md, "The gap about the zero set"); `fast`'s
                // fields lie further from their points. On a noisy cloud a region of such points
                // is turned only where the field's values about it fall in two layers
                // (BENCHMARKS.md, "Noisy merged walls: two layers in the field's values").
                orient_zero_set_sides: true,
                noisy_orient_zero_set_sides: true,
                noisy_zero_set_side_gap_share: 0.2,
                noisy_zero_set_side_region_kurtosis: Some(2.65),
                ..small_batch.clone()
            },
            // 1,500 steps for every cloud from the learned initialization; on clean and
            // low-noise clouds the signs are checked on the planes of every flat neighbourhood
            // and the directions are then the adaptive jets' (BENCHMARKS.md, "Local jets").
            Preset::Fast => Self {
                max_iter: 1_500,
                warm_up: 150,
                noisy_max_iter: 1_500,
                init: Init::Meta,
                local_fit_max_variation: 0.05,
                local_fit_min_disagreement_deg: 0.0,
                jet_directions: true,
                // its 1,500-step field lies further from the points (BENCHMARKS.md, "Stacked
                // layers on their own crossings")
                stacked_layer_field_share: 0.5,
                warm_start_max_iter: 1_000,
                ..small_batch
            },
            Preset::Tiny => Self {
                hidden_layers: 4,
                hidden_width: 64,
                skip_layer: 2,
                queries_per_step: 1_000,
                points_per_step: 500,
                max_iter: 300,
                warm_up: 30,
                learning_rate: 3e-3,
                warm_start_max_iter: 100,
                query_pool: 100_000,
                mesh_resolution: 64,
                ..ours
            },
        }
    }

    /// Resolves API/CLI parameters: `{"preset": "fast", "tasks": [...], <any field>: value}`.
    /// Starts from the preset (default: `default`), applies every other key as a field
    /// override, rejects unknown keys and invalid values. `max_iter` given without `warm_up`
    /// scales the preset's warm-up by the same factor. A field the noisy profile replaces
    /// (`max_iter`, `knn_k`, `kappa`, `theta_deg`, `denoise_rounds`, `orient_by_visibility`,
    /// `orientation_evidence`, `orientation_threshold`, `orient_globally`, `orient_stacked_layers`,
    /// `orient_by_parity`, `orient_lone_points`, `orient_weak_field`, `orient_zero_set_sides`, `zero_set_side_gap_share`, `zero_set_side_region_kurtosis`, `local_fit`, `jet_directions`), given without its `noisy_*` counterpart, sets both: an explicit
    /// value is meant for every cloud.
    pub fn from_params(params: &serde_json::Value) -> Result<Self, ConfigError> {
        let obj = match params {
            serde_json::Value::Null => return Ok(Self::default()),
            serde_json::Value::Object(obj) => obj,
            _ => return Err(ConfigError("params must be a JSON object".into())),
        };
        let preset = match obj.get("preset") {
            None | Some(serde_json::Value::Null) => Preset::Default,
            Some(serde_json::Value::String(s)) => s.parse()?,
            Some(other) => return Err(ConfigError(format!("preset must be a string, got {other}"))),
        };
        let base = Self::preset(preset);
        let mut merged = serde_json::to_value(&base).expect("config serializes");
        let target = merged.as_object_mut().expect("config is an object");
        // a cap given alone keeps the preset's share of warm-up steps
        if let (Some(max_iter), false) = (obj.get("max_iter").and_then(serde_json::Value::as_u64), obj.contains_key("warm_up")) {
            let max_iter = usize::try_from(max_iter).unwrap_or(usize::MAX);
            target.insert("warm_up".into(), scaled_warm_up(base.warm_up, base.max_iter, max_iter).into());
        }
        for (key, value) in obj {
            if key == "preset" {
                continue;
            }
            if !target.contains_key(key) {
                return Err(ConfigError(format!("unknown parameter `{key}`")));
            }
            target.insert(key.clone(), value.clone());
        }
        for (field, noisy) in NOISY_COUNTERPARTS {
            if let (Some(value), false) = (obj.get(field), obj.contains_key(noisy)) {
                target.insert(noisy.to_owned(), value.clone());
            }
        }
        let config: Self = serde_json::from_value(merged).map_err(|e| ConfigError(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// Checks ranges and consistency of every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let fail = |msg: &str| Err(ConfigError(msg.to_owned()));
        if self.tasks.is_empty() {
            return fail("tasks must name at least one of normals, denoise, mesh");
        }
        if self.hidden_layers < 1 || self.hidden_layers > 32 {
            return fail("hidden_layers must be in 1..=32");
        }
        if self.hidden_width < 8 || self.hidden_width > 2048 {
            return fail("hidden_width must be in 8..=2048");
        }
        if self.skip_layer >= self.hidden_layers {
            return fail("skip_layer must be below hidden_layers (0 disables it)");
        }
        if self.dis_k < 1 || self.knn_k < 1 || self.kappa < 1 {
            return fail("dis_k, knn_k and kappa must be at least 1");
        }
        if self.queries_per_step < 1 || self.points_per_step < 1 || self.max_iter < 1 {
            return fail("queries_per_step, points_per_step and max_iter must be at least 1");
        }
        if self.warm_up > self.max_iter {
            return fail("warm_up must not exceed max_iter");
        }
        let convergence_ok = self.convergence_first >= 100
            && (1.1..=4.0).contains(&self.convergence_growth)
            && (16..=100_000).contains(&self.convergence_probes)
            && self.convergence_threshold_deg > 0.0
            && self.convergence_threshold_deg <= 90.0
            && self.convergence_decay > 0.0
            && self.convergence_decay <= 1.0;
        if !convergence_ok {
            return fail("convergence_first must be at least 100, convergence_growth in [1.1, 4], convergence_probes in 16..=100000, convergence_threshold_deg in (0, 90] and convergence_decay in (0, 1]");
        }
        if self.init == Init::Meta {
            self.check_shipped_init()?;
        }
        let warm_ok = self.warm_start_max_iter >= 1 && self.warm_start_learning_rate > 0.0 && self.warm_start_learning_rate < 1.0;
        if !warm_ok {
            return fail("warm_start_max_iter must be at least 1 and warm_start_learning_rate in (0, 1)");
        }
        let warm_refit_ok = self.weak_refit_warm_steps != Some(0) && self.weak_refit_warm_learning_rate > 0.0 && self.weak_refit_warm_learning_rate < 1.0;
        if !warm_refit_ok {
            return fail("weak_refit_warm_steps must be at least 1 and weak_refit_warm_learning_rate in (0, 1)");
        }
        if self.time_budget_s.is_some_and(|s| !(s > 0.0 && s <= MAX_TIME_BUDGET_S)) {
            return fail(&format!("time_budget_s must be a positive number of seconds, at most {MAX_TIME_BUDGET_S}"));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate < 1.0) {
            return fail("learning_rate must be in (0, 1)");
        }
        let scale_ok = [self.query_scale, self.weak_refit_query_scale].into_iter().all(|s| s > 0.0 && s.is_finite());
        let angle_ok = |deg: f64| deg > 0.0 && deg < 180.0;
        let theta_ok = angle_ok(self.theta_deg);
        if !scale_ok || !theta_ok {
            return fail("query_scale and weak_refit_query_scale must be positive and theta_deg in (0, 180)");
        }
        if self.mesh_resolution < 8 || self.mesh_resolution > 1024 {
            return fail("mesh_resolution must be in 8..=1024");
        }
        if self.max_fit_points < 32 || self.query_pool < 1 {
            return fail("max_fit_points must be at least 32 and query_pool at least 1");
        }
        if self.noisy_max_iter < 1 || self.noisy_knn_k < 1 || self.noisy_kappa < 1 {
            return fail("noisy_max_iter, noisy_knn_k and noisy_kappa must be at least 1");
        }
        if !angle_ok(self.noisy_theta_deg) || !(0.0..=1.0).contains(&self.noisy_threshold) {
            return fail("noisy_theta_deg must be in (0, 180) and noisy_threshold in [0, 1]");
        }
        if self.denoise_rounds > MAX_DENOISE_ROUNDS || self.noisy_denoise_rounds > MAX_DENOISE_ROUNDS {
            return fail(&format!("denoise_rounds and noisy_denoise_rounds must be at most {MAX_DENOISE_ROUNDS}"));
        }
        let shares = [self.orientation_threshold, self.noisy_orientation_threshold, self.stacked_layer_field_share, self.zero_set_side_gap_share, self.noisy_zero_set_side_gap_share];
        if !(8..=1024).contains(&self.orientation_views) || !shares.iter().all(|t| (0.0..=1.0).contains(t)) {
            return fail("orientation_views must be in 8..=1024 and orientation_threshold, noisy_orientation_threshold, stacked_layer_field_share, zero_set_side_gap_share and noisy_zero_set_side_gap_share in [0, 1]");
        }
        let local_ok = (4..=64).contains(&self.local_fit_neighbours)
            && (0.0..=1.0 / 3.0).contains(&self.local_fit_max_variation)
            && (0.0..=90.0).contains(&self.local_fit_min_disagreement_deg)
            && (1.0..=100.0).contains(&self.jet_noise_factor)
            && (1.0..=100.0).contains(&self.jet_bias_factor)
            && (0.0..=100.0).contains(&self.jet_bias_field_excess)
            && (self.jet_blend_plane_neighbours == 0 || (4..=128).contains(&self.jet_blend_plane_neighbours));
        if !local_ok {
            return fail("local_fit_neighbours must be in 4..=64, local_fit_max_variation in [0, 1/3], local_fit_min_disagreement_deg in [0, 90], jet_noise_factor and jet_bias_factor in [1, 100], jet_bias_field_excess in [0, 100], and jet_blend_plane_neighbours 0 or in 4..=128");
        }
        let outliers_ok = (4..=64).contains(&self.outlier_neighbours)
            && (2.0..=100.0).contains(&self.outlier_global_ratio)
            && (1.5..=100.0).contains(&self.outlier_local_ratio)
            && (2.0..=100.0).contains(&self.outlier_plane_ratio);
        if !outliers_ok {
            return fail("outlier_neighbours must be in 4..=64, outlier_global_ratio and outlier_plane_ratio in [2, 100] and outlier_local_ratio in [1.5, 100]");
        }
        if self.viewpoint.is_some_and(|v| !v.iter().all(|c| c.is_finite())) {
            return fail("viewpoint must be three finite coordinates");
        }
        if self.progress_every < 1 {
            return fail("progress_every must be at least 1");
        }
        let weights = [
            self.sd_projected_weight,
            self.lambda_d,
            self.lambda_n,
            self.raw_distance_weight,
            self.eikonal_weight,
            self.noisy_eikonal_weight,
            self.weak_refit_weight,
            self.rho,
        ];
        if !weights.iter().all(|w| w.is_finite() && *w >= 0.0) {
            return fail("sd_projected_weight, lambda_d, lambda_n, raw_distance_weight, eikonal_weight, noisy_eikonal_weight, weak_refit_weight and rho must be finite and non-negative");
        }
        if !(self.eikonal_floor > 0.0 && self.eikonal_floor <= 1.0) {
            return fail("eikonal_floor must be in (0, 1]");
        }
        if !(self.weak_refit_floor > 0.0 && self.weak_refit_floor <= 1.0) {
            return fail("weak_refit_floor must be in (0, 1]");
        }
        if [self.weak_refit_share, self.noisy_weak_refit_share].iter().flatten().any(|s| !(0.0..=1.0).contains(s)) {
            return fail("weak_refit_share and noisy_weak_refit_share must be in [0, 1]");
        }
        if self.weak_refits.iter().enumerate().any(|(i, r)| self.weak_refits[..i].contains(r)) {
            return fail("weak_refits must not name a refit twice (it would fit the same field again)");
        }
        if [self.zero_set_side_region_kurtosis, self.noisy_zero_set_side_region_kurtosis].iter().flatten().any(|k| !(k.is_finite() && *k > 1.0)) {
            return fail("zero_set_side_region_kurtosis and noisy_zero_set_side_region_kurtosis must be finite and above 1 (the least kurtosis there is)");
        }
        Ok(())
    }

    /// Whether a cloud whose noise ratio is `noise` gets the noisy profile.
    pub fn is_noisy(&self, noise: f64) -> bool {
        self.noise_adaptive && noise >= self.noisy_threshold
    }

    /// The configuration a cloud with noise ratio `noise` is fitted with: `self`, or with the
    /// `noisy_*` values in place of the fields in `NOISY_COUNTERPARTS` (and `warm_up` scaled
    /// to keep its share of the steps) when [`FitConfig::is_noisy`].
    pub fn adapted_to_noise(&self, noise: f64) -> Self {
        if !self.is_noisy(noise) {
            return self.clone();
        }
        Self {
            max_iter: self.noisy_max_iter,
            warm_up: scaled_warm_up(self.warm_up, self.max_iter, self.noisy_max_iter),
            knn_k: self.noisy_knn_k,
            kappa: self.noisy_kappa,
            theta_deg: self.noisy_theta_deg,
            denoise_rounds: self.noisy_denoise_rounds,
            orient_by_visibility: self.noisy_orient_by_visibility,
            orientation_evidence: self.noisy_orientation_evidence,
            orientation_threshold: self.noisy_orientation_threshold,
            local_fit: self.noisy_local_fit,
            orient_globally: self.noisy_orient_globally,
            orient_stacked_layers: self.noisy_orient_stacked_layers,
            orient_by_parity: self.noisy_orient_by_parity,
            orient_lone_points: self.noisy_orient_lone_points,
            orient_weak_field: self.noisy_orient_weak_field,
            orient_zero_set_sides: self.noisy_orient_zero_set_sides,
            zero_set_side_gap_share: self.noisy_zero_set_side_gap_share,
            zero_set_side_region_kurtosis: self.noisy_zero_set_side_region_kurtosis,
            jet_directions: self.noisy_jet_directions,
            eikonal_weight: self.noisy_eikonal_weight,
            weak_refit_share: self.noisy_weak_refit_share,
            ..self.clone()
        }
    }

    /// Whether a field with `weak_share` of its points weak is to be fitted again
    /// (`weak_refit_share`, `weak_refits`).
    pub fn refits_after(&self, weak_share: f64) -> bool {
        self.time_budget_s.is_none() && self.weak_refit_share.is_some_and(|share| weak_share > share)
    }

    /// The configuration of the refit `refit`: the eikonal term on at `weak_refit_weight` with
    /// floor `weak_refit_floor` where it has the term, the queries spread by
    /// `weak_refit_query_scale` where it is wider, and `weak_refit_warm_steps`' schedule for a
    /// refit from the first field.
    pub fn weak_refit(&self, refit: WeakRefit, from_first_field: bool) -> Self {
        let (eikonal, wider) = (refit.has_term(), refit != WeakRefit::Eikonal);
        let changed = Self {
            eikonal_weight: if eikonal { self.weak_refit_weight } else { self.eikonal_weight },
            eikonal_floor: if eikonal { self.weak_refit_floor } else { self.eikonal_floor },
            query_scale: if wider { self.weak_refit_query_scale } else { self.query_scale },
            ..self.clone()
        };
        match self.weak_refit_warm_steps.filter(|_| from_first_field) {
            Some(steps) => changed.rescheduled(steps.min(self.max_iter), self.weak_refit_warm_learning_rate),
            None => changed,
        }
    }

    /// The network shape this configuration asks for.
    pub fn architecture(&self) -> crate::network::Architecture {
        crate::network::Architecture { hidden: self.hidden_layers, width: self.hidden_width, skip: self.skip_layer }
    }

    /// Checks that the shipped learned initialization fits this configuration's network.
    fn check_shipped_init(&self) -> Result<(), ConfigError> {
        crate::meta::shipped_init()
            .check_architecture(self)
            .map_err(|e| ConfigError(format!("init `meta` cannot be used: {e} (the shipped initialization is for `default` and `fast`; use init `sphere`)")))
    }

    /// The configuration of a fit that starts from an earlier field: `warm_start_max_iter`
    /// steps, the warm-up's share of them kept, peak rate `warm_start_learning_rate`.
    pub fn warm_started(&self) -> Self {
        self.rescheduled(self.warm_start_max_iter, self.warm_start_learning_rate)
    }

    /// This configuration run for `max_iter` steps at peak rate `learning_rate`, the warm-up's
    /// share of the steps kept.
    fn rescheduled(&self, max_iter: usize, learning_rate: f64) -> Self {
        let warm_up = scaled_warm_up(self.warm_up, self.max_iter, max_iter);
        Self { max_iter, warm_up, learning_rate, ..self.clone() }
    }

    /// The threads a fit runs on: `threads`, or every core when it is 0.
    pub fn thread_count(&self) -> usize {
        if self.threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { self.threads }
    }

    /// True when `task` is requested.
    pub fn wants(&self, task: Task) -> bool {
        self.tasks.contains(&task)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_preset_matches_method_md() {
        let c = FitConfig::preset(Preset::Paper);
        assert_eq!((c.hidden_layers, c.hidden_width, c.skip_layer), (8, 256, 4));
        assert_eq!((c.queries_per_step, c.points_per_step), (5_000, 2_500));
        assert_eq!((c.max_iter, c.warm_up), (20_000, 10_000));
        assert_eq!((c.lambda_n, c.rho, c.kappa), (0.01, 60.0, 8));
        c.validate().unwrap();
    }

    #[test]
    fn params_override_fields_and_reject_unknown_keys() {
        let c = FitConfig::from_params(&serde_json::json!({"preset": "fast", "max_iter": 7, "warm_up": 2,
            "tasks": ["normals"]}))
        .unwrap();
        assert_eq!(c.max_iter, 7);
        assert_eq!(c.tasks, vec![Task::Normals]);
        assert_eq!(c.hidden_layers, FitConfig::preset(Preset::Fast).hidden_layers);
        let err = FitConfig::from_params(&serde_json::json!({"max_iters": 7})).unwrap_err();
        assert!(err.0.contains("max_iters"), "{err}");
        assert!(FitConfig::from_params(&serde_json::json!({"preset": "slow"})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"max_iter": 0})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"max_iter": 100, "warm_up": 200})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"tasks": ["paint"]})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"raw_distance_weight": -0.1})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"lambda_d": -1.0})).is_err());
        assert_eq!(FitConfig::from_params(&serde_json::json!({"raw_distance_weight": 0.1})).unwrap().raw_distance_weight, 0.1);
        assert!(FitConfig::from_params(&serde_json::json!({"eikonal_weight": -0.1})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"noisy_eikonal_weight": f32::NAN})).is_err());
        for floor in [0.0, 1.5, f64::NAN] {
            assert!(FitConfig::from_params(&serde_json::json!({"eikonal_floor": floor})).is_err(), "{floor}");
        }
        assert_eq!(FitConfig::from_params(&serde_json::json!({"eikonal_floor": 0.3})).unwrap().eikonal_floor, 0.3);
    }

    #[test]
    fn the_eikonal_term_is_off_in_every_preset_and_can_spare_noisy_clouds() {
        for preset in [Preset::Paper, Preset::Tiny, Preset::Fast, Preset::Default] {
            let c = FitConfig::preset(preset);
            assert_eq!((c.eikonal_weight, c.noisy_eikonal_weight), (0.0, 0.0), "{preset:?}");
        }
        let c = FitConfig::from_params(&serde_json::json!({"eikonal_weight": 0.1})).unwrap();
        assert_eq!((c.eikonal_weight, c.adapted_to_noise(1.0).eikonal_weight), (0.1, 0.1), "given alone, for every cloud");
        let c = FitConfig::from_params(&serde_json::json!({"eikonal_weight": 0.1, "noisy_eikonal_weight": 0.0})).unwrap();
        assert_eq!((c.adapted_to_noise(0.0).eikonal_weight, c.adapted_to_noise(1.0).eikonal_weight), (0.1, 0.0));
    }

    #[test]
    fn the_zero_set_side_region_gate_is_for_noisy_clouds_and_checked() {
        let c = FitConfig::default();
        assert_eq!((c.zero_set_side_region_kurtosis, c.adapted_to_noise(1.0).zero_set_side_region_kurtosis), (None, Some(2.65)));
        let c = FitConfig::from_params(&serde_json::json!({"zero_set_side_region_kurtosis": 2.5})).unwrap();
        assert_eq!((c.zero_set_side_region_kurtosis, c.adapted_to_noise(1.0).zero_set_side_region_kurtosis), (Some(2.5), Some(2.5)), "given alone, for every cloud");
        let c = FitConfig::from_params(&serde_json::json!({"noisy_zero_set_side_region_kurtosis": null})).unwrap();
        assert_eq!(c.adapted_to_noise(1.0).zero_set_side_region_kurtosis, None, "null lifts the gate");
        for k in [1.0, 0.5, -3.0, f64::NAN, f64::INFINITY] {
            assert!(FitConfig { zero_set_side_region_kurtosis: Some(k), ..FitConfig::default() }.validate().is_err(), "{k}");
            assert!(FitConfig { noisy_zero_set_side_region_kurtosis: Some(k), ..FitConfig::default() }.validate().is_err(), "noisy {k}");
        }
    }

    #[test]
    fn the_zero_set_side_rule_has_its_own_gap_for_noisy_clouds() {
        let c = FitConfig::from_params(&serde_json::json!({"zero_set_side_gap_share": 0.3})).unwrap();
        assert_eq!((c.zero_set_side_gap_share, c.adapted_to_noise(1.0).zero_set_side_gap_share), (0.3, 0.3), "given alone, for every cloud");
        let c = FitConfig::from_params(&serde_json::json!({"zero_set_side_gap_share": 0.1, "noisy_zero_set_side_gap_share": 0.2})).unwrap();
        assert_eq!((c.adapted_to_noise(0.0).zero_set_side_gap_share, c.adapted_to_noise(1.0).zero_set_side_gap_share), (0.1, 0.2));
        for share in [-0.1, 1.5, f64::NAN] {
            assert!(FitConfig { zero_set_side_gap_share: share, ..FitConfig::default() }.validate().is_err(), "{share}");
            assert!(FitConfig { noisy_zero_set_side_gap_share: share, ..FitConfig::default() }.validate().is_err(), "noisy {share}");
        }
    }

    #[test]
    fn a_field_is_fitted_again_only_above_its_weak_share() {
        let c = FitConfig::from_params(&serde_json::json!({"weak_refit_share": 0.1})).unwrap();
        assert!(!c.refits_after(0.1), "at the share itself: no refit");
        assert!(c.refits_after(0.11), "above it: a refit");
        assert_eq!(c.weak_refits, [WeakRefit::Wider, WeakRefit::Eikonal, WeakRefit::WiderEikonal], "`default`'s three");
        assert_eq!(FitConfig::preset(Preset::Paper).weak_refits, [WeakRefit::Eikonal], "one refit unless named");
        assert!(FitConfig::from_params(&serde_json::json!({"weak_refit_share": 0.0})).unwrap().refits_after(0.01));
        assert!(!FitConfig::from_params(&serde_json::json!({"weak_refit_share": 0.0})).unwrap().refits_after(0.0), "share 0 refits a field with any weak point, not one with none");
        let budgeted = FitConfig::from_params(&serde_json::json!({"weak_refit_share": 0.1, "time_budget_s": 60.0})).unwrap();
        assert!(!budgeted.refits_after(1.0), "a budget is planned for one field");
        let off = FitConfig::from_params(&serde_json::json!({"weak_refit_share": null})).unwrap();
        assert!(!off.refits_after(1.0));
        let c = FitConfig::from_params(&serde_json::json!({"weak_refit_share": 0.0})).unwrap();
        assert_eq!(c.adapted_to_noise(1.0).weak_refit_share, Some(0.0), "given alone, for every cloud");
        let c = FitConfig::from_params(&serde_json::json!({"weak_refit_share": 0.1, "noisy_weak_refit_share": null})).unwrap();
        assert_eq!((c.adapted_to_noise(0.0).weak_refit_share, c.adapted_to_noise(1.0).weak_refit_share), (Some(0.1), None));
        for bad in [serde_json::json!({"weak_refit_share": 1.5}), serde_json::json!({"noisy_weak_refit_share": -0.1}), serde_json::json!({"weak_refit_floor": 0.0}),
            serde_json::json!({"weak_refit_floor": 1.5}), serde_json::json!({"weak_refit_weight": -1.0}), serde_json::json!({"weak_refit_query_scale": 0.0}),
            serde_json::json!({"weak_refit_query_scale": -0.5}), serde_json::json!({"weak_refits": ["wider", "eikonal", "wider"]}),
            serde_json::json!({"weak_refits": ["narrower"]})]
        {
            assert!(FitConfig::from_params(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn each_refit_changes_the_term_or_the_spread_it_names_and_nothing_else() {
        let c = FitConfig::from_params(&serde_json::json!({"weak_refit_share": 0.1, "weak_refit_weight": 0.2, "weak_refit_floor": 0.4, "weak_refit_query_scale": 0.6,
            "weak_refits": ["wider", "wider_eikonal", "eikonal"], "weak_refit_warm_steps": null}))
        .unwrap();
        assert_eq!((c.query_scale, c.eikonal_weight, c.eikonal_floor), (0.3, 0.0, 1.0), "the first fit as the preset's");
        let changed = |r: WeakRefit| {
            let refit = c.weak_refit(r, false);
            let (q, w, f) = (refit.query_scale, refit.eikonal_weight, refit.eikonal_floor);
            assert_eq!(FitConfig { query_scale: c.query_scale, eikonal_weight: c.eikonal_weight, eikonal_floor: c.eikonal_floor, ..refit }, c, "{r:?}: nothing else changes");
            (q, w, f)
        };
        assert_eq!(changed(WeakRefit::Eikonal), (0.3, 0.2, 0.4));
        assert_eq!(changed(WeakRefit::Wider), (0.6, 0.0, 1.0));
        assert_eq!(changed(WeakRefit::WiderEikonal), (0.6, 0.2, 0.4));
    }

    #[test]
    fn a_refit_from_the_first_field_runs_its_own_schedule() {
        let c = FitConfig::from_params(&serde_json::json!({"weak_refit_warm_steps": 14_000, "weak_refit_warm_learning_rate": 4e-3})).unwrap();
        assert_eq!((c.max_iter, c.warm_up, c.learning_rate), (35_000, 3_500, 2e-3), "the first fit as the preset's");
        for refit in [WeakRefit::Wider, WeakRefit::Eikonal, WeakRefit::WiderEikonal] {
            let r = c.weak_refit(refit, true);
            assert_eq!((r.max_iter, r.warm_up, r.learning_rate), (14_000, 1_400, 4e-3), "{refit:?}: the warm-up's share kept");
            let fresh = FitConfig { weak_refit_warm_steps: None, ..c.clone() };
            assert_eq!(FitConfig { max_iter: c.max_iter, warm_up: c.warm_up, learning_rate: c.learning_rate, weak_refit_warm_steps: None, ..r }, fresh.weak_refit(refit, true), "{refit:?}: nothing else");
            assert_eq!(c.weak_refit(refit, false), FitConfig { weak_refit_warm_steps: c.weak_refit_warm_steps, ..fresh.weak_refit(refit, false) }, "{refit:?}: from the start, the first fit's schedule");
        }
        let noisy = c.adapted_to_noise(1.0).weak_refit(WeakRefit::Wider, true);
        assert_eq!((noisy.max_iter, noisy.warm_up), (8_500, 850), "at most the first fit's steps");
        for bad in [serde_json::json!({"weak_refit_warm_steps": 0}), serde_json::json!({"weak_refit_warm_learning_rate": 0.0}), serde_json::json!({"weak_refit_warm_learning_rate": 1.0})] {
            assert!(FitConfig::from_params(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn explicit_values_reach_noisy_clouds_unless_their_noisy_field_is_given() {
        let c = FitConfig::from_params(&serde_json::json!({"max_iter": 9_000, "kappa": 20, "denoise_rounds": 2,
            "noisy_kappa": 30}))
        .unwrap();
        assert_eq!((c.noisy_max_iter, c.noisy_kappa, c.noisy_denoise_rounds), (9_000, 30, 2));
        let noisy = c.adapted_to_noise(1.0);
        assert_eq!((noisy.max_iter, noisy.kappa, noisy.denoise_rounds), (9_000, 30, 2));
        let preset = FitConfig::preset(Preset::Default);
        assert_eq!((c.noisy_knn_k, c.noisy_theta_deg), (preset.noisy_knn_k, preset.noisy_theta_deg), "untouched fields keep the preset's");
    }

    #[test]
    fn noisy_profile_replaces_schedule_filter_and_aggregation() {
        let c = FitConfig::preset(Preset::Default);
        assert_eq!(c.adapted_to_noise(c.noisy_threshold - 0.01), c, "below the threshold nothing changes");
        let noisy = c.adapted_to_noise(c.noisy_threshold);
        assert_eq!((noisy.max_iter, noisy.knn_k, noisy.kappa), (c.noisy_max_iter, c.noisy_knn_k, c.noisy_kappa));
        assert_eq!((noisy.theta_deg, noisy.denoise_rounds), (c.noisy_theta_deg, 1));
        assert_eq!((c.knn_k, noisy.knn_k), (4, 32), "a narrow L_v filter for clean clouds, a wide one for noisy ones");
        assert_eq!(c.denoise_rounds, 0, "clean clouds are projected once");
        // warm-up keeps its 10% share: 3,500 of 35,000 becomes 850 of 8,500
        assert_eq!((c.warm_up, c.max_iter, noisy.warm_up), (3_500, 35_000, 850));
        assert_eq!(noisy.hidden_width, c.hidden_width);
        noisy.validate().unwrap();
        let paper = FitConfig::paper();
        assert_eq!(paper.adapted_to_noise(1.0), paper, "the paper's schedule never adapts");
        assert!(FitConfig::from_params(&serde_json::json!({"noisy_threshold": 1.5})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"noisy_denoise_rounds": 11})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"denoise_rounds": 10})).is_ok());
    }

    #[test]
    fn a_cap_given_alone_shrinks_the_warm_up_with_it() {
        let c = FitConfig::from_params(&serde_json::json!({"preset": "fast", "max_iter": 300})).unwrap();
        assert_eq!((c.max_iter, c.warm_up), (300, 30), "fast warms up over 10% of its steps");
        let c = FitConfig::from_params(&serde_json::json!({"max_iter": 70_000})).unwrap();
        assert_eq!(c.warm_up, 7_000);
        let c = FitConfig::from_params(&serde_json::json!({"max_iter": 300, "warm_up": 5})).unwrap();
        assert_eq!(c.warm_up, 5, "an explicit warm-up is kept");
        let c = FitConfig::from_params(&serde_json::json!({"preset": "tiny", "max_iter": 1})).unwrap();
        assert_eq!((c.max_iter, c.warm_up), (1, 0));
    }

    #[test]
    fn fast_is_a_short_fit_from_the_learned_init_with_jets_on_clean_clouds() {
        let c = FitConfig::preset(Preset::Fast);
        assert_eq!((c.max_iter, c.warm_up, c.noisy_max_iter, c.init), (1_500, 150, 1_500, Init::Meta));
        assert_eq!((c.local_fit, c.local_fit_max_variation, c.local_fit_min_disagreement_deg, c.jet_directions), (true, 0.05, 0.0, true));
        let noisy = c.adapted_to_noise(1.0);
        assert_eq!((noisy.max_iter, noisy.warm_up, noisy.local_fit, noisy.jet_directions), (1_500, 150, false, false), "noisy clouds keep the field's directions");
        assert!(!c.jet_blend, "every point takes its jet");
        c.validate().unwrap();
        for factor in [0.5, 101.0] {
            assert!(FitConfig::from_params(&serde_json::json!({"jet_noise_factor": factor})).is_err());
        }
        let jet = FitConfig::from_params(&serde_json::json!({"jet_directions": true, "jet_noise_factor": 3.0})).unwrap();
        assert_eq!((jet.jet_directions, jet.noisy_jet_directions, jet.jet_noise_factor), (true, true, 3.0), "an explicit value is meant for every cloud");
    }

    #[test]
    fn default_takes_jets_where_they_resolve_the_surface() {
        let c = FitConfig::preset(Preset::Default);
        assert_eq!((c.jet_directions, c.jet_blend, c.jet_bias_factor, c.jet_bias_field_excess, c.jet_blend_plane_neighbours), (true, true, 4.0, 0.001, 10));
        for neighbours in [0, 4, 128] {
            assert!(FitConfig { jet_blend_plane_neighbours: neighbours, ..c.clone() }.validate().is_ok(), "{neighbours}");
        }
        for neighbours in [3, 129] {
            assert!(FitConfig::from_params(&serde_json::json!({"jet_blend_plane_neighbours": neighbours})).is_err(), "{neighbours}");
        }
        assert!(!c.adapted_to_noise(1.0).jet_directions, "noisy clouds keep the field's directions");
        for factor in [0.5, 101.0] {
            assert!(FitConfig::from_params(&serde_json::json!({"jet_bias_factor": factor})).is_err());
        }
        for excess in [-0.001, 101.0, f64::NAN] {
            assert!(FitConfig { jet_bias_field_excess: excess, ..c.clone() }.validate().is_err(), "{excess}");
        }
        assert_eq!(FitConfig::preset(Preset::Fast).jet_bias_field_excess, 0.0, "fast does not blend");
    }

    #[test]
    fn every_preset_but_the_papers_leaves_outliers_out() {
        assert!(!FitConfig::paper().outlier_removal);
        for preset in [Preset::Default, Preset::Fast, Preset::Tiny] {
            let c = FitConfig::preset(preset);
            assert_eq!((c.outlier_removal, c.outlier_neighbours, c.outlier_global_ratio, c.outlier_local_ratio, c.outlier_plane_ratio), (true, 8, 4.0, 2.5, 6.0));
        }
        for bad in [serde_json::json!({"outlier_neighbours": 2}), serde_json::json!({"outlier_global_ratio": 1.0}), serde_json::json!({"outlier_local_ratio": 1.0}), serde_json::json!({"outlier_plane_ratio": 1.0})] {
            assert!(FitConfig::from_params(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_viewpoint_is_three_finite_coordinates() {
        let c = FitConfig::from_params(&serde_json::json!({"viewpoint": [1.0, -2.5, 1e6]})).unwrap();
        assert_eq!((c.viewpoint, c.orient_to_sensors), (Some([1.0, -2.5, 1e6]), true));
        assert!(!FitConfig::paper().orient_to_sensors);
        for bad in [serde_json::json!({"viewpoint": [1.0, 2.0]}), serde_json::json!({"viewpoint": "here"})] {
            assert!(FitConfig::from_params(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_learned_init_is_only_for_its_network() {
        for preset in ["default", "fast"] {
            let config = FitConfig::from_params(&serde_json::json!({"preset": preset, "init": "meta"})).unwrap();
            assert_eq!(config.init, Init::Meta);
        }
        let err = FitConfig::from_params(&serde_json::json!({"preset": "tiny", "init": "meta"})).unwrap_err().to_string();
        assert!(err.contains("init `meta`") && err.contains("4x64") && err.contains("8x128"), "{err}");
        let err = FitConfig::from_params(&serde_json::json!({"init": "meta", "hidden_width": 256})).unwrap_err().to_string();
        assert!(err.contains("use init `sphere`"), "{err}");
        assert!(FitConfig::from_params(&serde_json::json!({"init": "learned"})).is_err());
        assert_eq!(FitConfig::paper().init, Init::Sphere);
    }

    #[test]
    fn a_warm_start_runs_its_own_short_schedule() {
        let c = FitConfig::preset(Preset::Default);
        for config in [c.clone(), c.adapted_to_noise(1.0)] {
            let warm = config.warm_started();
            assert_eq!((warm.max_iter, warm.warm_up, warm.learning_rate), (2_000, 200, 5e-4), "clean and noisy alike");
        }
        assert_eq!(FitConfig::preset(Preset::Fast).warm_started().max_iter, 1_000);
        let paper = FitConfig::paper();
        let warm = paper.warm_started();
        assert_eq!((warm.max_iter, warm.warm_up, warm.learning_rate), (paper.max_iter, paper.warm_up, paper.learning_rate), "the paper's schedule is kept");
        assert!(FitConfig::from_params(&serde_json::json!({"warm_start_max_iter": 0})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"warm_start_learning_rate": 0.0})).is_err());
    }

    #[test]
    fn convergence_and_budget_settings_are_checked() {
        let c = FitConfig::from_params(&serde_json::json!({"stop_on_convergence": true, "time_budget_s": 30.0})).unwrap();
        assert!(c.stop_on_convergence && c.time_budget_s == Some(30.0));
        for bad in [
            serde_json::json!({"convergence_first": 99}),
            serde_json::json!({"time_budget_s": 1e20}),
            serde_json::json!({"convergence_growth": 1.0}),
            serde_json::json!({"convergence_probes": 8}),
            serde_json::json!({"convergence_threshold_deg": 0.0}),
            serde_json::json!({"convergence_decay": 1.5}),
            serde_json::json!({"time_budget_s": 0.0}),
            serde_json::json!({"time_budget_s": -3.0}),
        ] {
            assert!(FitConfig::from_params(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn visibility_check_settings() {
        let off = FitConfig::from_params(&serde_json::json!({"orient_by_visibility": false})).unwrap();
        assert!(!off.adapted_to_noise(1.0).orient_by_visibility, "an explicit value reaches noisy clouds too");
        let on = FitConfig::from_params(&serde_json::json!({"orient_by_visibility": true})).unwrap();
        assert!(on.orient_by_visibility && on.adapted_to_noise(0.0).orient_by_visibility);
        assert!(!FitConfig::paper().adapted_to_noise(1.0).orient_by_visibility, "the paper's method is unchanged");
        assert!(!FitConfig::paper().orient_globally);
        assert!([Preset::Default, Preset::Fast, Preset::Tiny].iter().all(|p| FitConfig::preset(*p).orient_globally));
        assert!(FitConfig::from_params(&serde_json::json!({"orientation_views": 4})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"orientation_threshold": 1.5})).is_err());
        assert!(FitConfig::from_params(&serde_json::json!({"orientation_threshold": -0.1})).is_err());
    }

    #[test]
    fn far_side_votes_are_dropped_in_default_only() {
        let on = |preset| FitConfig::preset(preset).drop_far_side_votes;
        assert!(on(Preset::Default) && !on(Preset::Fast) && !on(Preset::Paper));
        assert!(FitConfig::from_params(&serde_json::json!({"preset": "fast", "drop_far_side_votes": true})).unwrap().drop_far_side_votes);
        assert!(FitConfig::from_params(&serde_json::json!({"drop_far_side_votes": 1})).is_err(), "a flag is a boolean");
    }

    #[test]
    fn clean_and_noisy_clouds_get_their_own_sign_check_and_directions() {
        for preset in [Preset::Default, Preset::Fast] {
            let c = FitConfig::preset(preset);
            assert!(c.orient_by_visibility && c.local_fit);
            assert_eq!((c.orientation_evidence, c.orientation_threshold), (SignEvidence::Sheets, 0.5));
            let noisy = c.adapted_to_noise(1.0);
            assert!(noisy.orient_by_visibility && !noisy.local_fit);
            assert_eq!((noisy.orientation_evidence, noisy.orientation_threshold), (SignEvidence::Sides, 0.3));
            assert!(c.orient_globally && !noisy.orient_globally, "a noisy cloud keeps its field's sign where no view decides");
            assert!(c.orient_stacked_layers && !noisy.orient_stacked_layers, "noise puts points in front of each other");
            assert!(c.orient_lone_points && !noisy.orient_lone_points);
            assert!(c.orient_by_parity && !noisy.orient_by_parity, "a noisy cloud's discs do not lie on its surface");
            assert!(c.orient_weak_field && !noisy.orient_weak_field);
            assert_eq!((c.orient_zero_set_sides, noisy.orient_zero_set_sides), (preset == Preset::Default, preset == Preset::Default), "`fast`'s fields lie further from their points");
            let gate = (preset == Preset::Default).then_some(2.65);
            assert_eq!((c.zero_set_side_region_kurtosis, noisy.zero_set_side_region_kurtosis), (None, gate), "the gate for noisy clouds only");
            assert_eq!(noisy.zero_set_side_gap_share, if preset == Preset::Default { 0.2 } else { 0.1 });
            assert_eq!(c.stacked_layer_field_share, if preset == Preset::Fast { 0.5 } else { 0.3 });
        }
        for share in [-0.1, 1.5, f64::NAN] {
            assert!(FitConfig { stacked_layer_field_share: share, ..FitConfig::default() }.validate().is_err(), "{share}");
        }
        let paper = FitConfig::paper();
        assert!(!paper.orient_stacked_layers && !paper.orient_lone_points && !paper.orient_by_parity && !paper.orient_weak_field && !paper.orient_zero_set_sides);
        let on = FitConfig::from_params(&serde_json::json!({"orient_stacked_layers": true, "orient_lone_points": true, "orient_by_parity": true, "orient_weak_field": true, "orient_zero_set_sides": true})).unwrap();
        let noisy = on.adapted_to_noise(1.0);
        assert!(noisy.orient_stacked_layers && noisy.orient_lone_points && noisy.orient_by_parity && noisy.orient_weak_field && noisy.orient_zero_set_sides, "an explicit value reaches noisy clouds");
        assert!(!paper.local_fit && !paper.adapted_to_noise(1.0).local_fit, "the paper's method is unchanged");
        let c = FitConfig::from_params(&serde_json::json!({"orientation_evidence": "neighbours", "local_fit": true})).unwrap();
        let noisy = c.adapted_to_noise(1.0);
        assert_eq!((noisy.orientation_evidence, noisy.local_fit), (SignEvidence::Neighbours, true), "explicit values reach noisy clouds");
        assert!(FitConfig::from_params(&serde_json::json!({"orientation_evidence": "faces"})).is_err());
        let sides = FitConfig::from_params(&serde_json::json!({"orientation_evidence": "sides", "orient_globally": true})).unwrap();
        assert_eq!((sides.orientation_evidence, sides.adapted_to_noise(1.0).orient_globally), (SignEvidence::Sides, true), "explicit values reach noisy clouds");
        for bad in [
            serde_json::json!({"local_fit_neighbours": 3}),
            serde_json::json!({"local_fit_max_variation": 0.5}),
            serde_json::json!({"local_fit_min_disagreement_deg": 91.0}),
            serde_json::json!({"noisy_orientation_threshold": 2.0}),
        ] {
            assert!(FitConfig::from_params(&bad).is_err(), "{bad}");
        }
    }
}
