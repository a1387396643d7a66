//! The sign of the fitted normals, checked against what the cloud looks like from outside.
//!
//! A field fitted to a noisy cloud can lose the inside of a part thinner than the noise (a
//! shell, a plate, a fin): it puts one zero crossing through both sides, and the normals of
//! one side point inward, often with a whole region beyond. The field cannot see this; the
//! cloud's visibility can ([`lgsf_geom::visibility_votes`]): a point on the front surface seen
//! from a direction d has an outward normal facing d. Each point's evidence is pooled over its
//! nearest neighbours (with each neighbour's vote turned into the point's frame by the sign
//! of their normals' dot product), and a normal is flipped where the pooled evidence clearly
//! says it points inward. Before that, a cloud whose evidence as a whole says it points
//! inward (a field that came out inside-out) is flipped as a whole. Every point also gets a
//! confidence in its sign from the same evidence.
//!
//! A clean cloud's field fails differently: without noise the two sides of a wall are
//! resolved as points, but the field can still close a shell or a cup into a solid and point
//! a whole inner wall the wrong way, a region far larger than any neighbourhood and mostly
//! hidden from outside. There the evidence is [`SignEvidence::Sheets`]: the cloud is drawn as
//! discs ([`lgsf_geom::splat_visibility_votes`]), whose tight depth tolerance keeps a wall's far
//! side hidden, and the votes are pooled over whole sheets, the chains of neighbours whose
//! normals agree and lie in each other's tangent planes, so that the part of an inner wall
//! seen through an opening decides for the rest of it.
//!
//! Pooling over neighbours mixes the two sides of a thin part whose field put one zero
//! crossing through both: the inner wall of a noisy shell, seen only through the opening, is
//! outvoted by the outer wall's points among its neighbours, whose normals the field gives
//! the same direction. Its points lie on the other side of the zero set, though (the field
//! is positive there), so with [`SignEvidence::Sides`] the votes are pooled only over
//! neighbours on the point's own side, and each side's views decide for that side (unless
//! the views of its whole neighbourhood clearly confirm the point's sign). A point
//! whose evidence decides nothing then follows the decided points near it on its side: a
//! region the field signed wrong is turned beyond what the views reach, and where the field
//! is right and unseen it stays (a whole-cloud sign, kept for clean clouds, cannot tell the
//! two apart on a noisy one).
//!
//! What no view tells apart is a wall about a spacing thick whose two sides the field merged
//! (or a gap of a few spacings it filled): the views that reach the inner side see it through
//! the outer one and agree with the wrong sign. Geometry does: along a line through a closed
//! surface the crossings alternate between leaving and entering, so the layers next to a
//! point along its normal face the other way. A layer that points into another just in front
//! of it facing the same way is the wrong one of the two ([`stacked_layer_turns`], for clean
//! and low-noise clouds, whose points do not lie in front of each other by noise), when each
//! of the two lies on its own crossing of the field: two overlapping scans of one surface,
//! which the field passes between, are no wall.
//!
//! The same alternation holds along every line of sight: a point with an even number of
//! layers of the cloud in front of it faces the view, one with an odd number faces away,
//! whether or not any view sees it. Counted through a depth buffer of discs and pooled over
//! each point's own layer, it turns the walls the field signed wrong and the views cannot
//! reach ([`parity_turns`], after the stacked layers, for clean and low-noise clouds).
//!
//! Then a point that stands alone against a neighbourhood facing the other way, in its own
//! tangent plane and trusted by the views, takes its neighbours' sign ([`lone_sign_turns`]).
//!
//! Then, where the field is weak (its gradient far below a signed distance's, as where it
//! flattened between the close sides of a thin part) its sign says little, and the points
//! there take the sign of their layer, grown out from where the field is strong
//! ([`weak_field_turns`]).
//!
//! After them, on a clean wall whose two sides the field merged into one sheet, the two sides
//! lie on either side of its zero set, and each side's outward normal points away from it; a
//! point that faces it is turned where its neighbours lie off the zero set on both sides with
//! a gap between, which no single surface's points leave ([`zero_set_side_turns`]). Under
//! noise a single surface's points scatter about their zero set too; there a region of such
//! points is turned only where the field's values about it fall in two layers, which a
//! single surface's do not ([`bimodal_regions`]).

use lgsf_geom::{splat_parity_votes, splat_visibility_votes, visibility_votes, LocalPlane, PointIndex, SplatParams, VisibilityParams, VisibilityVotes};
use rayon::prelude::*;

use crate::config::SignEvidence;

/// Neighbours (the point included) whose votes are pooled for each point.
const POOLED_NEIGHBOURS: usize = 16;

/// Nearest points (the point included) among which those on the point's side of the zero set
/// are pooled with [`SignEvidence::Sides`]: about as many as [`POOLED_NEIGHBOURS`] on a
/// single surface, whose noise puts half of them on each side.
const SIDE_POOLED_NEIGHBOURS: usize = 32;

/// The neighbour whose distance measures the point spacing for the depth buffers.
const SPACING_NEIGHBOUR: usize = 4;

/// At most this many evenly strided points give the spacing (the median of their distances
/// to that neighbour): every point of the 20K-point benchmark clouds, a bounded cost for
/// million-point scans.
const SPACING_SAMPLES: usize = 100_000;

/// Neighbours (the point excluded) a point may join its sheet through.
const SHEET_NEIGHBOURS: usize = 8;

/// Least dot product of two neighbours' normals on one sheet (about 37 degrees).
const SHEET_MIN_COSINE: f32 = 0.8;

/// Largest distance, in point spacings, of a neighbour from a point's tangent plane (and of
/// the point from the neighbour's) on one sheet: less than the gap between a clean wall's two
/// sides.
const SHEET_MAX_OFFSET: f32 = 0.5;

/// Least `|n . plane normal|` (about 25 degrees) of a point that joins a sheet when local
/// planes are given: where the normal crosses its own neighbourhood's plane, as a wrongly
/// signed region's normals do where they turn against the right ones, the point is a
/// border, not a bridge.
const SHEET_MIN_PLANE_AGREEMENT: f32 = 0.9;

/// Ratio of the votes pooled over all `POOLED_NEIGHBOURS` nearest points above which the
/// sides evidence flips no point: where a point's whole neighbourhood's views confirm its
/// sign, its side's weaker contrary evidence is the noise envelope of a single surface (the
/// side the field is positive on, seen less), not the far side of a thin part.
const CONFIRMED_RATIO: f32 = 0.5;

/// Nearest points among which a point the views leave undecided looks for decided ones to
/// follow (sides evidence).
const FOLLOW_NEIGHBOURS: usize = 64;

/// Least number of decided points on its side an undecided point follows.
const FOLLOW_MIN_DECIDED: usize = 4;

/// Share of its decided neighbours above which an undecided point is flipped with them.
const FOLLOW_SHARE: f64 = 0.7;

/// Disc radius in units of each point's distance to its `SPACING_NEIGHBOUR`-th neighbour,
/// enough to close the holes between neighbours.
const DISC_RADIUS: f32 = 1.5;

/// Bounds of the disc radius, in units of the median spacing: at least as wide as the
/// typical hole, at most what a sparse stripe of a variable-density cloud needs.
const DISC_RADIUS_RANGE: (f32, f32) = (1.5, 4.0);

/// Pooled evidence a flip needs at least: about one view that sees one of the neighbours
/// face on.
const MIN_FLIP_WEIGHT: f32 = 1.0;

/// Nearest points (the point excluded) searched for another layer in front of a point.
const STACK_NEIGHBOURS: usize = 16;

/// Least distance, in point spacings, along a point's normal of a neighbour on another layer:
/// more than the half spacing a sheet's own points keep to each other's tangent planes.
const STACK_MIN_OFFSET: f32 = 0.6;

/// Largest distance from a point's normal line of a neighbour on the layer in front, per
/// unit of its distance along the normal (within about 37 degrees of the line): a curved
/// surface's own points lie off to the side.
const STACK_MAX_SLANT: f32 = 0.75;

/// Nearest points (the point excluded) among which a point's own layer is found: those that
/// would share its sheet, within `SHEET_MAX_OFFSET` spacings of its tangent plane and facing
/// its way by `SHEET_MIN_COSINE`.
const LAYER_NEIGHBOURS: usize = 32;

/// Fewest points of its own layer (the point included) for a point's layer to decide.
const LAYER_MIN_POINTS: usize = 6;

/// Share of its layer whose points point into a same-facing layer above which a point is
/// turned: a lone point in front of a curved neighbourhood turns nothing, and where a
/// field's thin folds face each other across a gap (lucy's, buddha's) and the flags are
/// patchy, fewer wrong turns are made than at a half (BENCHMARKS.md, "Stacked layers").
const STACKED_SHARE: f32 = 0.75;

/// Weight of a parity vote per layer in front of the point ([`splat_parity_votes`]): each
/// layer counted may be a miscount.
const PARITY_LAYER_DECAY: f32 = 0.8;

/// Share of the pooled parity evidence against a sign above which it is turned: at 0.2 or
/// 0.3 the stress set's walls gain a little more, but the public shapes' thin folds, whose
/// meshes touch and cross themselves (no closed surface to count crossings on), lose
/// (BENCHMARKS.md, "Parity of the layers in front").
const PARITY_FLIP_RATIO: f32 = 0.4;

/// Nearest points (the point excluded) that a point's sign is set against by [`lone_sign_turns`].
const LONE_NEIGHBOURS: usize = 16;

/// Fewest of the `LONE_NEIGHBOURS` that must face away from a point (negative dot product)
/// for it to be turned, and how far behind it along its normal, in spacings, their median may
/// then lie: more than four fifths about its own tangent plane, where they are its own
/// surface signed the other way (a thin wall's far side lies behind it, and splits the
/// neighbours about evenly with the point's own side); or all but one within a rough scan's
/// scatter, which no thin wall's far side outnumbers fifteen to one.
const LONE_TIERS: [(usize, f32); 2] = [(13, 0.35), (15, 1.5)];

/// Least mean confidence of the neighbours facing away from a point for it to take their
/// sign: the views must back them (where a whole region is wrong, its neighbours are no
/// better than the point).
const LONE_MIN_TRUST: f32 = 0.65;

/// `|grad f|` (in the fit's normalized frame, where a signed distance has 1) below which the
/// field is weak at a point: flattened between the close sides of a thin part, its sign
/// there says little (BENCHMARKS.md, "Signs where the field is weak").
pub(crate) const WEAK_FIELD_GRADIENT: f32 = 0.3;

/// Nearest points (the point excluded) among which a weak point's layer mates are found.
const WEAK_NEIGHBOURS: usize = 16;

/// Largest distance, in point spacings, of a weak point's layer mate from its tangent plane:
/// tighter than a sheet's half spacing, since the mates' facing is not asked (it is what is
/// decided), and a second layer facing the other way half a spacing off would be a mate.
const WEAK_MAX_OFFSET: f32 = 0.25;

/// Fewest agreeing decided mates, and the least share of the decided mates that agree, for a
/// weak point to take their sign.
const WEAK_MIN_VOTES: i32 = 2;
const WEAK_AGREEMENT: f32 = 0.8;

/// Least confidence of a point where the field is strong for its sign to grow into the weak
/// points: a strong field can be wrong too, and where the views do not back it (a striped
/// buddha's folds) it would carry its wrong sign into them.
const WEAK_SOURCE_MIN_CONFIDENCE: f32 = 0.55;

/// Least distance of a point from the field's zero set (`|f|`, a signed distance in the fit's
/// normalized frame), in point spacings, for the zero-set side rule to turn it, and the distance
/// under which a neighbour counts as lying on the zero set.
const ZERO_SIDE_MIN_OFFSET: f32 = 0.06;

/// Nearest points (the point excluded) that show whether the zero set runs between two layers
/// of points: a wall's two sides, merged into one sheet.
const ZERO_SIDE_NEIGHBOURS: usize = 128;

/// Range (both ends excluded) of the share of those on the positive side: the two sides there.
const ZERO_SIDE_SHARE_RANGE: (f32, f32) = (0.2, 0.8);

/// Nearest points whose links join the zero-set side rule's candidates into regions, and the
/// fewest points of a region that its kurtosis gate ([`ZeroSetSideParams::region_kurtosis`])
/// may turn: the mean of a few dozen points' kurtosis is too loose to tell two layers from one.
const ZERO_SIDE_REGION_NEIGHBOURS: usize = 10;
const ZERO_SIDE_REGION_MIN_POINTS: usize = 50;

/// Pooled evidence at which the confidence is halfway between "no evidence" (0.5) and the
/// share of agreeing evidence: about one view's worth for each pooled neighbour.
const EVIDENCE_SCALE: f32 = POOLED_NEIGHBOURS as f32;

/// How a fit checks its normals' signs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OrientationParams {
    /// View directions of the visibility votes.
    pub views: usize,
    /// How the votes are taken and pooled.
    pub evidence: SignEvidence,
    /// Flip every normal when the whole cloud's evidence says it points inward.
    pub global_sign: bool,
    /// Flip a normal when its pooled evidence ratio is below `-threshold` (`None`: only rate).
    pub flip_threshold: Option<f64>,
    /// With sheets evidence, the far side of a wall thinner than the discs' depth tolerance
    /// gets no vote from the views that see its near side ([`SplatParams::far_side_min_gap`]).
    pub drop_far_side_votes: bool,
}

/// The result of the check.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct OrientationCheck {
    /// Per point: confidence in the sign of its (possibly flipped) normal, in [0, 1]; 0.5 where
    /// no view sees the point's neighbourhood, towards 1 where the views agree with the sign
    /// and towards 0 where they contradict it.
    pub confidence: Vec<f32>,
    /// Whether the whole cloud was flipped first (its evidence said it points inward).
    pub inverted: bool,
    /// Normals that were flipped in the end (when `inverted`, all of them but those the
    /// per-point check flipped back).
    pub flipped: usize,
}

/// What the check knows of the points besides their positions and normals.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PointContext<'a> {
    /// The points' local plane fits: sheets do not join through points whose normals cross
    /// their own neighbourhood (sheets evidence).
    pub planes: Option<&'a [LocalPlane]>,
    /// The field's value at each point, whose sign tells the two sides of the zero set apart
    /// (sides evidence; without it the sides evidence pools over all neighbours).
    pub field: Option<&'a [f32]>,
    /// The points' neighbourhoods when the final sign rules have them: the sheets evidence
    /// takes its disc radii from there instead of finding them again.
    pub near: Option<&'a Neighbourhoods>,
}

/// Checks (and with `params.global_sign` or `params.flip_threshold`, corrects) the signs of
/// the outward unit `normals` of `points` (normalized coordinates; `index` indexes exactly
/// these points), with what `context` gives.
pub(crate) fn check_orientation(points: &[[f32; 3]], normals: &mut [[f32; 3]], index: &PointIndex, params: OrientationParams, context: PointContext<'_>) -> OrientationCheck {
    let n = points.len();
    let (mut votes, spacing) = match params.evidence {
        SignEvidence::Neighbours | SignEvidence::Sides => {
            let spacing = median_spacing(points, index);
            (visibility_votes(points, normals, spacing, &VisibilityParams { views: params.views, ..VisibilityParams::default() }), spacing)
        }
        SignEvidence::Sheets => {
            let own;
            let (radii, spacing) = match context.near {
                Some(near) => (near.radii.as_slice(), near.spacing),
                None => {
                    own = disc_radii(&index.kth_neighbor_distances(points, SPACING_NEIGHBOUR));
                    (own.0.as_slice(), own.1)
                }
            };
            let splat = SplatParams { views: params.views, ..SplatParams::default() };
            let splat = if params.drop_far_side_votes { splat } else { SplatParams { far_side_min_gap: f32::INFINITY, ..splat } };
            (splat_visibility_votes(points, normals, radii, spacing, &splat), spacing)
        }
    };
    // the votes are odd in the normals: a cloud that points inward as a whole is turned
    // outward by negating both
    let inverted = params.global_sign && votes.vote.iter().map(|&v| f64::from(v)).sum::<f64>() < 0.0;
    if inverted {
        normals.iter_mut().for_each(|n| *n = n.map(|c| -c));
        votes.vote.iter_mut().for_each(|v| *v = -*v);
    }
    // pooled evidence ratio and weight per point, in the frame of the point's current normal
    // with sides evidence, also the votes around each point on both sides
    let (pooled, around): (Vec<(f32, f32)>, Vec<(f32, f32)>) = match params.evidence {
        SignEvidence::Neighbours => (pooled_over_neighbours(points, normals, index, &votes, POOLED_NEIGHBOURS, None).into_iter().map(|[all, _]| all).collect(), Vec::new()),
        SignEvidence::Sides => pooled_over_neighbours(points, normals, index, &votes, SIDE_POOLED_NEIGHBOURS, context.field).into_iter().map(|[on_side, around]| (on_side, around)).unzip(),
        SignEvidence::Sheets => (pooled_over_sheets(&sheets(points, normals, index, spacing, context.planes), &votes), Vec::new()),
    };
    let mut flips: Vec<bool> = pooled.iter().map(|&(ratio, weight)| params.flip_threshold.is_some_and(|t| f64::from(ratio) < -t && weight >= MIN_FLIP_WEIGHT)).collect();
    if let (SignEvidence::Sides, Some(threshold)) = (params.evidence, params.flip_threshold) {
        // a point whose whole neighbourhood's views clearly confirm its sign keeps it
        flips.iter_mut().zip(&around).filter(|(_, &(ratio, _))| ratio > CONFIRMED_RATIO).for_each(|(flip, _)| *flip = false);
        flips = with_undecided_following(points, index, &pooled, &flips, threshold, context.field);
    }
    let mut point_flips = 0;
    let confidence = pooled
        .iter()
        .zip(normals.iter_mut())
        .zip(&flips)
        .map(|((&(ratio, weight), normal), &flip)| {
            let agreement = if flip {
                *normal = normal.map(|c| -c);
                point_flips += 1;
                -ratio
            } else {
                ratio
            };
            confidence_of(agreement, weight)
        })
        .collect();
    let flipped = if inverted { n - point_flips } else { point_flips };
    OrientationCheck { confidence, inverted, flipped }
}

/// `flips` with every point the views leave undecided (pooled weight below
/// `MIN_FLIP_WEIGHT`, or a pooled ratio within `threshold` of 0) following the decided points
/// among its `FOLLOW_NEIGHBOURS` nearest on its side of the zero set (with `field`): flipped
/// when at least `FOLLOW_MIN_DECIDED` of them are decided and more than `FOLLOW_SHARE` of
/// those were flipped. A region whose sign the field got wrong is then turned as far as it
/// reaches past the points the views see, and a field right where no view looks is kept
/// (what a whole-cloud sign cannot tell apart). Every point follows the first decisions, so
/// the result does not depend on the order of the points.
fn with_undecided_following(points: &[[f32; 3]], index: &PointIndex, pooled: &[(f32, f32)], flips: &[bool], threshold: f64, field: Option<&[f32]>) -> Vec<bool> {
    let decided = |i: usize| {
        let (ratio, weight) = pooled[i];
        weight >= MIN_FLIP_WEIGHT && f64::from(ratio.abs()) >= threshold
    };
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            if decided(i) {
                return flips[i];
            }
            let (mut flipped, mut kept) = (0usize, 0usize);
            for (j, _) in index.nearest(points[i], FOLLOW_NEIGHBOURS) {
                let j = j as usize;
                if j != i && side_of(field, j) == side_of(field, i) && decided(j) {
                    if flips[j] {
                        flipped += 1;
                    } else {
                        kept += 1;
                    }
                }
            }
            let count = flipped + kept;
            count >= FOLLOW_MIN_DECIDED && flipped as f64 > FOLLOW_SHARE * count as f64
        })
        .collect()
}

/// Each point's votes pooled over its `k` nearest points (each neighbour's vote turned into the
/// point's frame by the sign of their normals' dot product), with `field` only over those on
/// the point's side of its zero set (the same sign of f), and from the same neighbours over
/// the first `POOLED_NEIGHBOURS` of them whatever their side: [on its side, around it], each
/// (ratio, weight). Without `field` and with `k` = `POOLED_NEIGHBOURS` the two are equal.
fn pooled_over_neighbours(points: &[[f32; 3]], normals: &[[f32; 3]], index: &PointIndex, votes: &VisibilityVotes, k: usize, field: Option<&[f32]>) -> Vec<[(f32, f32); 2]> {
    let ratio = |(vote, weight): (f32, f32)| (if weight > 0.0 { vote / weight } else { 0.0 }, weight);
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            let (mut on_side, mut around) = ((0.0f32, 0.0f32), (0.0f32, 0.0f32));
            for (rank, (j, _)) in index.nearest(points[i], k).into_iter().enumerate() {
                let j = j as usize;
                let facing = dot(normals[i], normals[j]) >= 0.0;
                let vote = if facing { votes.vote[j] } else { -votes.vote[j] };
                if side_of(field, j) == side_of(field, i) {
                    on_side = (on_side.0 + vote, on_side.1 + votes.weight[j]);
                }
                if rank < POOLED_NEIGHBOURS {
                    around = (around.0 + vote, around.1 + votes.weight[j]);
                }
            }
            [ratio(on_side), ratio(around)]
        })
        .collect()
}

/// The side of the zero set point `i` lies on (the sign of `field[i]`; `None` without a field).
fn side_of(field: Option<&[f32]>, i: usize) -> Option<bool> {
    field.map(|f| f[i] >= 0.0)
}

/// Each point's votes pooled over its whole sheet (`sheet[i]` labels point i's): (ratio,
/// weight). The normals of one sheet agree by construction, so the votes add as they are.
fn pooled_over_sheets(sheet: &[u32], votes: &VisibilityVotes) -> Vec<(f32, f32)> {
    let count = sheet.iter().map(|&s| s as usize + 1).max().unwrap_or(0);
    let mut sums = vec![(0.0f64, 0.0f64); count];
    for (i, &s) in sheet.iter().enumerate() {
        sums[s as usize].0 += f64::from(votes.vote[i]);
        sums[s as usize].1 += f64::from(votes.weight[i]);
    }
    sheet
        .iter()
        .map(|&s| {
            let (vote, weight) = sums[s as usize];
            ((if weight > 0.0 { vote / weight } else { 0.0 }) as f32, weight as f32)
        })
        .collect()
}

/// The root of `i` in the union-find forest `parent`, halving the path on the way.
fn root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let up = parent[parent[i as usize] as usize];
        parent[i as usize] = up;
        i = up;
    }
    i
}

/// Joins the trees of `i` and `j` in `parent`, under the smaller root.
fn join(parent: &mut [u32], i: u32, j: u32) {
    let (a, b) = (root(parent, i), root(parent, j));
    if a != b {
        parent[a.max(b) as usize] = a.min(b);
    }
}

/// Labels every point with its sheet (0, 1, ...): two of the `SHEET_NEIGHBOURS` nearest
/// points share a sheet when their normals agree (dot product above `SHEET_MIN_COSINE`) and
/// each lies within `SHEET_MAX_OFFSET` spacings of the other's tangent plane; sheets are the
/// connected components of that graph. A wall's two sides, a spacing or more apart and facing
/// opposite ways, never join; a wrongly signed region ends where its normals turn against
/// the right ones, and with `planes` so does every point whose normal is more than about 25
/// degrees off its local plane.
fn sheets(points: &[[f32; 3]], normals: &[[f32; 3]], index: &PointIndex, spacing: f32, planes: Option<&[LocalPlane]>) -> Vec<u32> {
    let n = points.len();
    let joins: Vec<bool> = match planes {
        Some(planes) => normals.iter().zip(planes).map(|(n, p)| dot(*n, p.normal).abs() > SHEET_MIN_PLANE_AGREEMENT).collect(),
        None => vec![true; n],
    };
    let k = SHEET_NEIGHBOURS + 1;
    let neighbours = index.nearest_batch(points, k);
    let max_offset = SHEET_MAX_OFFSET * spacing;
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for i in (0..n).filter(|&i| joins[i]) {
        for &j in &neighbours[i * k..(i + 1) * k] {
            let j = j as usize;
            if j == i || !joins[j] || dot(normals[i], normals[j]) <= SHEET_MIN_COSINE {
                continue;
            }
            let d = offset(points, i, j);
            if dot(d, normals[i]).abs() >= max_offset || dot(d, normals[j]).abs() >= max_offset {
                continue;
            }
            join(&mut parent, i as u32, j as u32);
        }
    }
    // compact labels in order of each sheet's first point
    let mut label = vec![u32::MAX; n];
    let mut next = 0u32;
    (0..n)
        .map(|i| {
            let r = root(&mut parent, i as u32) as usize;
            if label[r] == u32::MAX {
                label[r] = next;
                next += 1;
            }
            label[r]
        })
        .collect()
}

/// The disc radius of each point from its `distances` to its `SPACING_NEIGHBOUR`-th neighbour
/// (`DISC_RADIUS` times it, within `DISC_RADIUS_RANGE`) and the median of those distances over
/// at most `SPACING_SAMPLES` evenly strided points, the spacing.
fn disc_radii(distances: &[f32]) -> (Vec<f32>, f32) {
    let stride = (distances.len() / SPACING_SAMPLES).max(1);
    let spacing = median(&mut distances.iter().step_by(stride).copied().collect::<Vec<_>>());
    let (lo, hi) = (DISC_RADIUS_RANGE.0 * spacing, DISC_RADIUS_RANGE.1 * spacing);
    (distances.iter().map(|d| (DISC_RADIUS * d).clamp(lo, hi)).collect(), spacing)
}

/// The median distance of `points` to their `SPACING_NEIGHBOUR`-th neighbour, over at most
/// `SPACING_SAMPLES` evenly strided ones.
fn median_spacing(points: &[[f32; 3]], index: &PointIndex) -> f32 {
    let sample: Vec<[f32; 3]> = points.iter().step_by((points.len() / SPACING_SAMPLES).max(1)).copied().collect();
    median(&mut index.kth_neighbor_distances(&sample, SPACING_NEIGHBOUR))
}

/// Each point's nearest points, its disc radius and the median spacing, found once for the
/// final sign rules ([`turn_stacked_layers`], [`turn_by_parity`], [`turn_lone_signs`],
/// [`turn_weak_field_signs`], [`turn_to_zero_set_sides`]), which all look at the same
/// neighbourhoods.
#[derive(Debug)]
pub(crate) struct Neighbourhoods {
    /// Points per row.
    k: usize,
    /// Row-major, each point's `k` nearest points, nearest first, the point itself among them.
    rows: Vec<u32>,
    /// Each point's disc radius ([`disc_radii`]).
    radii: Vec<f32>,
    /// The median distance to the `SPACING_NEIGHBOUR`-th neighbour ([`disc_radii`]).
    spacing: f32,
}

impl Neighbourhoods {
    /// Nearest points (the point included) that every rule's neighbourhood fits in.
    const K: usize = 1 + max_of(&[STACK_NEIGHBOURS, LAYER_NEIGHBOURS, POOLED_NEIGHBOURS, LONE_NEIGHBOURS, WEAK_NEIGHBOURS]);

    /// The neighbourhoods of `points` (`index` indexes exactly these points).
    pub(crate) fn new(points: &[[f32; 3]], index: &PointIndex) -> Self {
        let k = Self::K.min(points.len());
        let found: Vec<Vec<(u32, f32)>> = points.par_iter().map(|p| index.nearest(*p, k)).collect();
        // the point itself is the nearest at distance 0, so the SPACING_NEIGHBOUR-th neighbour
        // is the next one in line (as `PointIndex::kth_neighbor_distances` counts)
        let distances: Vec<f32> = found.iter().map(|row| row.get(SPACING_NEIGHBOUR.min(row.len().saturating_sub(1))).map_or(0.0, |n| n.1)).collect();
        let (radii, spacing) = disc_radii(&distances);
        Self { k, rows: found.into_iter().flatten().map(|n| n.0).collect(), radii, spacing }
    }

    /// The median distance to the `SPACING_NEIGHBOUR`-th neighbour.
    pub(crate) fn spacing(&self) -> f32 {
        self.spacing
    }

    /// The nearest points of point `i`, nearest first, `i` itself left out.
    fn of(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.rows[i * self.k..(i + 1) * self.k].iter().map(|&j| j as usize).filter(move |&j| j != i)
    }
}

/// The largest of `values` (0 when empty), for constants.
const fn max_of(values: &[usize]) -> usize {
    let mut largest = 0;
    let mut i = 0;
    while i < values.len() {
        if values[i] > largest {
            largest = values[i];
        }
        i += 1;
    }
    largest
}

/// The field's values at the points, and the share of two stacked points' distance along
/// their normals below which their distances from its zero set (`|value|`) must add up for
/// each to lie on a crossing of its own (`FitConfig::stacked_layer_field_share`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FieldCrossings<'a> {
    /// The field's value at each point.
    pub values: &'a [f32],
    /// The largest share of the two points' distance.
    pub max_share: f32,
}

/// Turns the outward unit `normals` of `points` (`near` their neighbourhoods, `field` the
/// field's values at them) that point into another layer facing their way just in front of
/// them ([`stacked_layer_turns`]), each point's `confidence` with its sign; returns how many
/// were turned. Run after the directions are final, whose sharper agreement across a layer
/// finds more of them.
pub(crate) fn turn_stacked_layers(points: &[[f32; 3]], normals: &mut [[f32; 3]], near: &Neighbourhoods, field: FieldCrossings<'_>, confidence: &mut [f32]) -> usize {
    let turns = stacked_layer_turns(points, normals, near, field);
    turn_where(normals, confidence, &turns)
}

/// Turns the outward unit `normals` of `points` (`near` their neighbourhoods) whose layer's
/// parity votes contradict them ([`parity_turns`]), each point's `confidence` with its sign;
/// returns how many were turned. Run after the directions are final: the votes are counted on
/// discs in the normals' tangent planes.
pub(crate) fn turn_by_parity(points: &[[f32; 3]], normals: &mut [[f32; 3]], near: &Neighbourhoods, views: usize, confidence: &mut [f32]) -> usize {
    let turns = parity_turns(points, normals, near, views);
    turn_where(normals, confidence, &turns)
}

/// Turns the outward unit `normals` of `points` (`near` their neighbourhoods) whose sign
/// stands alone against their neighbourhood ([`lone_sign_turns`]), each point's `confidence`
/// with its sign; returns how many were turned.
pub(crate) fn turn_lone_signs(points: &[[f32; 3]], normals: &mut [[f32; 3]], near: &Neighbourhoods, confidence: &mut [f32]) -> usize {
    let turns = lone_sign_turns(points, normals, near, confidence);
    turn_where(normals, confidence, &turns)
}

/// Turns the outward unit `normals` of `points` (`near` their neighbourhoods) where the field
/// is weak (`gradient_norms`, its `|grad f|` at them) and their layer, grown out from where it
/// is not, says so ([`weak_field_turns`]), each point's `confidence` with its sign; returns how
/// many were turned.
pub(crate) fn turn_weak_field_signs(points: &[[f32; 3]], normals: &mut [[f32; 3]], near: &Neighbourhoods, gradient_norms: &[f32], confidence: &mut [f32]) -> usize {
    let turns = weak_field_turns(points, normals, near, gradient_norms, confidence);
    turn_where(normals, confidence, &turns)
}

/// How the zero-set side rule ([`zero_set_side_turns`]) tells a merged wall.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ZeroSetSideParams {
    /// The largest share of a point's nearest points on the zero set.
    pub gap_share: f32,
    /// With a value, only regions of the candidates whose mean kurtosis of the field's values
    /// over each point's nearest is under it are turned ([`bimodal_regions`]): for noisy clouds.
    pub region_kurtosis: Option<f32>,
}

/// Turns the outward unit `normals` of `points` (`index` indexing them, `near` their
/// neighbourhoods) that face the zero set of the field, where it runs through a wall between
/// two layers of points ([`zero_set_side_turns`]; `values` the field at the points,
/// `directions` its gradient's there, either sign), each point's `confidence` with its sign;
/// returns how many were turned.
pub(crate) fn turn_to_zero_set_sides(points: &[[f32; 3]], normals: &mut [[f32; 3]], index: &PointIndex, near: &Neighbourhoods, field: (&[f32], &[[f32; 3]]), params: ZeroSetSideParams, confidence: &mut [f32]) -> usize {
    let turns = zero_set_side_turns(points, normals, index, near, field, params);
    turn_where(normals, confidence, &turns)
}

/// Turns the `normals` where `turns` says so, each one's `confidence` becoming the views'
/// agreement with its new sign (`1 - c`); returns how many were turned.
fn turn_where(normals: &mut [[f32; 3]], confidence: &mut [f32], turns: &[bool]) -> usize {
    let mut turned = 0;
    for ((normal, c), _) in normals.iter_mut().zip(confidence.iter_mut()).zip(turns).filter(|(_, &turn)| turn) {
        *normal = normal.map(|v| -v);
        *c = 1.0 - *c;
        turned += 1;
    }
    turned
}

/// Which of the outward unit `normals` of `points` (`near` their neighbourhoods, `field` the
/// field's values at them) to turn because they point into another layer that faces their way. A
/// point is flagged when one of its `STACK_NEIGHBOURS` nearest lies more than
/// `STACK_MIN_OFFSET` spacings in front of it along its normal, within `STACK_MAX_SLANT` of
/// the normal line, with a normal that agrees with its own (`SHEET_MIN_COSINE`), and the two
/// lie on crossings of their own (their distances from the zero set add up to less than
/// `field.max_share` of their distance along the normal); it is turned when
/// more than `STACKED_SHARE` of its own layer is flagged (its `LAYER_NEIGHBOURS` nearest
/// within `SHEET_MAX_OFFSET` spacings of its tangent plane and facing its way, itself
/// included, at least `LAYER_MIN_POINTS` of them). Of two stacked layers facing the same way
/// exactly one is wrong: the one that points into the other where they enclose a wall, as
/// where a field merged a wall's sides. Where they enclose a gap the rule would turn the
/// right one; but a field that fills a gap gets both of its sides wrong, and each then
/// points into the far side of its own wall.
fn stacked_layer_turns(points: &[[f32; 3]], normals: &[[f32; 3]], near: &Neighbourhoods, field: FieldCrossings<'_>) -> Vec<bool> {
    let spacing = near.spacing;
    let flagged: Vec<bool> = (0..points.len())
        .into_par_iter()
        .map(|i| {
            near.of(i).take(STACK_NEIGHBOURS).any(|j| {
                let d = offset(points, i, j);
                let along = dot(d, normals[i]);
                let across = (dot(d, d) - along * along).max(0.0).sqrt();
                along > STACK_MIN_OFFSET * spacing
                    && across < STACK_MAX_SLANT * along
                    && dot(normals[i], normals[j]) > SHEET_MIN_COSINE
                    && field.values[i].abs() + field.values[j].abs() < field.max_share * along
            })
        })
        .collect();
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            let layer = near.of(i).take(LAYER_NEIGHBOURS).filter(|&j| on_layer_of(points, normals, spacing, i, j));
            let (members, in_front) = layer.fold((1usize, usize::from(flagged[i])), |(m, f), j| (m + 1, f + usize::from(flagged[j])));
            members >= LAYER_MIN_POINTS && in_front as f32 > STACKED_SHARE * members as f32
        })
        .collect()
}

/// Which of the outward unit `normals` of `points` (`near` their neighbourhoods, `confidence`
/// in their signs) stand alone against their neighbourhood: enough of a point's `LONE_NEIGHBOURS`
/// nearest face away from it with their median close enough behind it along its normal (one
/// of `LONE_TIERS`: about its own tangent plane, not a thin wall's far side), and the views
/// back them (their mean confidence above `LONE_MIN_TRUST`). Such points are left over in
/// rough places of a dense scan and on the edges of regions the checks turned.
fn lone_sign_turns(points: &[[f32; 3]], normals: &[[f32; 3]], near: &Neighbourhoods, confidence: &[f32]) -> Vec<bool> {
    let spacing = near.spacing;
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            let opposite = near.of(i).take(LONE_NEIGHBOURS).filter(|&j| dot(normals[i], normals[j]) < 0.0);
            let (mut along, trust): (Vec<f32>, f32) = opposite.fold((Vec::with_capacity(LONE_NEIGHBOURS), 0.0), |(mut along, trust), j| {
                along.push(dot(offset(points, i, j), normals[i]));
                (along, trust + confidence[j])
            });
            let count = along.len();
            let behind = -median(&mut along) / spacing;
            trust > LONE_MIN_TRUST * count as f32 && LONE_TIERS.iter().any(|&(least, max_behind)| count >= least && behind < max_behind)
        })
        .collect()
}

/// Which of the outward unit `normals` of `points` (`near` their neighbourhoods) to turn
/// because the parity of the layers in front of them, seen from `views` directions
/// ([`splat_parity_votes`]), says they face the wrong way: the votes of each point and of the points of its layer among its
/// `POOLED_NEIGHBOURS` nearest (within `SHEET_MAX_OFFSET` spacings of its tangent plane and
/// facing its way by `SHEET_MIN_COSINE`), pooled, below `-PARITY_FLIP_RATIO` of their weight
/// with a weight of at least `MIN_FLIP_WEIGHT`. Pooling over the layer keeps a thin wall's two
/// sides apart, where pooling over every neighbour would mix their votes.
fn parity_turns(points: &[[f32; 3]], normals: &[[f32; 3]], near: &Neighbourhoods, views: usize) -> Vec<bool> {
    let spacing = near.spacing;
    let params = SplatParams { views, ..SplatParams::default() };
    let votes = splat_parity_votes(points, normals, &near.radii, spacing, &params, PARITY_LAYER_DECAY);
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            let layer = near.of(i).take(POOLED_NEIGHBOURS);
            let on_layer = layer.filter(|&j| on_layer_of(points, normals, spacing, i, j));
            let (vote, weight) = on_layer.fold((votes.vote[i], votes.weight[i]), |(v, w), j| (v + votes.vote[j], w + votes.weight[j]));
            weight >= MIN_FLIP_WEIGHT && vote < -PARITY_FLIP_RATIO * weight
        })
        .collect()
}

/// Which of the outward unit `normals` of `points` (`near` their neighbourhoods) to turn
/// because the field is weak at them (`gradient_norms` below `WEAK_FIELD_GRADIENT`) and their
/// layer says otherwise. The signs of the points where the field is strong and the views back
/// them (`confidence` above `WEAK_SOURCE_MIN_CONFIDENCE`) are grown into the weak ones, in
/// rounds (the other strong points keep their signs and take no part): a weak point takes
/// the sign of its mates (of its `WEAK_NEIGHBOURS` nearest, those within `WEAK_MAX_OFFSET`
/// spacings of its tangent plane whose line agrees with its own by `SHEET_MIN_COSINE`, either
/// way) that are decided, each in the point's frame, when at least `WEAK_MIN_VOTES` more
/// agree than disagree and that is `WEAK_AGREEMENT` of them; decided, it counts for its own
/// weak mates in the next round.
/// Each round decides from the previous rounds' decisions only, so the result does not depend
/// on the order of the points. Weak points no strong region reaches keep their signs.
fn weak_field_turns(points: &[[f32; 3]], normals: &[[f32; 3]], near: &Neighbourhoods, gradient_norms: &[f32], confidence: &[f32]) -> Vec<bool> {
    let n = points.len();
    let weak: Vec<bool> = gradient_norms.iter().map(|&g| g < WEAK_FIELD_GRADIENT).collect();
    // each weak point's mates and whether they face its way
    let mates: Vec<Vec<(u32, bool)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            if !weak[i] {
                return Vec::new();
            }
            near.of(i)
                .take(WEAK_NEIGHBOURS)
                .filter_map(|j| {
                    let cosine = dot(normals[i], normals[j]);
                    let in_plane = dot(offset(points, i, j), normals[i]).abs() < WEAK_MAX_OFFSET * near.spacing;
                    (in_plane && cosine.abs() > SHEET_MIN_COSINE).then_some((j as u32, cosine > 0.0))
                })
                .collect()
        })
        .collect();
    // the weak points each point is a mate of, to revisit when it is decided
    let mut mate_of: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (i, row) in mates.iter().enumerate() {
        for &(j, _) in row {
            mate_of[j as usize].push(i as u32);
        }
    }
    // +1: keeps its sign (a source, or decided so), -1: turned, 0: no sign to give
    let mut sign: Vec<i8> = weak.iter().zip(confidence).map(|(&w, &c)| i8::from(!w && c > WEAK_SOURCE_MIN_CONFIDENCE)).collect();
    let mut candidates: Vec<usize> = (0..n).filter(|&i| weak[i]).collect();
    let mut seen = vec![usize::MAX; n];
    let mut round = 0;
    while !candidates.is_empty() {
        let decided: Vec<(usize, i8)> = candidates
            .iter()
            .filter_map(|&i| {
                let (mut vote, mut count) = (0i32, 0i32);
                for &(j, same) in &mates[i] {
                    let s = i32::from(sign[j as usize]);
                    if s != 0 {
                        vote += if same { s } else { -s };
                        count += 1;
                    }
                }
                (vote.abs() >= WEAK_MIN_VOTES && vote.abs() as f32 >= WEAK_AGREEMENT * count as f32).then(|| (i, vote.signum() as i8))
            })
            .collect();
        for &(i, s) in &decided {
            sign[i] = s;
        }
        round += 1;
        candidates = Vec::new();
        for &(i, _) in &decided {
            for &k in &mate_of[i] {
                let k = k as usize;
                if sign[k] == 0 && seen[k] != round {
                    seen[k] = round;
                    candidates.push(k);
                }
            }
        }
    }
    sign.iter().map(|&s| s < 0).collect()
}

/// Which of the outward unit `normals` of `points` to turn because they face the field's zero
/// set across a wall whose two sides it merged into one sheet. There the two sides lie on
/// either side of the zero set and each side's outward normal points away from it:
/// `sign(f) grad f` (`values`, `directions`), up to one sign for the whole cloud, taken from
/// its agreement with `normals`. A normal that disagrees with it is a candidate where the point
/// lies at least `ZERO_SIDE_MIN_OFFSET` spacings (`near`'s) off the zero set and its
/// `ZERO_SIDE_NEIGHBOURS` nearest (`index`) show a wall: at most a share `params.gap_share` of
/// them on the zero set and a share within `ZERO_SIDE_SHARE_RANGE` on its positive side. A
/// single clean surface's points lie on its zero set, which fills the gap (BENCHMARKS.md, "The
/// gap about the zero set"); a noisy one's scatter about it, and `params.region_kurtosis` then
/// keeps only the candidates of regions whose values fall in two layers (BENCHMARKS.md, "Noisy
/// merged walls").
fn zero_set_side_turns(points: &[[f32; 3]], normals: &[[f32; 3]], index: &PointIndex, near: &Neighbourhoods, (values, directions): (&[f32], &[[f32; 3]]), params: ZeroSetSideParams) -> Vec<bool> {
    let away: Vec<[f32; 3]> = values.iter().zip(directions).map(|(&f, d)| d.map(|v| if f < 0.0 { -v } else { v })).collect();
    let agreement: f64 = away.iter().zip(normals).map(|(a, n)| f64::from(dot(*a, *n))).sum();
    let sign = if agreement < 0.0 { -1.0 } else { 1.0 };
    let least = ZERO_SIDE_MIN_OFFSET * near.spacing();
    let judged: Vec<Option<f32>> = (0..points.len())
        .into_par_iter()
        .map(|i| {
            if values[i].abs() < least || sign * dot(away[i], normals[i]) >= 0.0 {
                return None;
            }
            let nearest = index.nearest(points[i], ZERO_SIDE_NEIGHBOURS + 1);
            let others: Vec<f32> = nearest.iter().map(|&(j, _)| j as usize).filter(|&j| j != i).take(ZERO_SIDE_NEIGHBOURS).map(|j| values[j]).collect();
            let count = others.len() as f32;
            let on = others.iter().filter(|f| f.abs() < least).count() as f32;
            let share = others.iter().filter(|&&f| f > 0.0).count() as f32 / count.max(1.0);
            let wall = count > 0.0 && on <= params.gap_share * count && share > ZERO_SIDE_SHARE_RANGE.0 && share < ZERO_SIDE_SHARE_RANGE.1;
            // the kurtosis only where a region gate will read it
            wall.then(|| params.region_kurtosis.map_or(0.0, |_| kurtosis(&others)))
        })
        .collect();
    match params.region_kurtosis {
        None => judged.iter().map(Option::is_some).collect(),
        Some(gate) => bimodal_regions(&judged, near, gate),
    }
}

/// The kurtosis of `values` (the fourth central moment over the squared variance: 3 for a
/// normal distribution, 1 for two equal spikes); infinite where they do not vary.
fn kurtosis(values: &[f32]) -> f32 {
    let n = values.len() as f64;
    let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let (m2, m4) = values.iter().fold((0.0, 0.0), |(m2, m4), &v| {
        let d2 = (f64::from(v) - mean).powi(2);
        (m2 + d2 / n, m4 + d2 * d2 / n)
    });
    if m2 > 0.0 { (m4 / (m2 * m2)) as f32 } else { f32::INFINITY }
}

/// Which of the points with a kurtosis in `kurtosis` (the zero-set side rule's candidates; the
/// others `None`) lie in a connected region, over the links to each one's
/// `ZERO_SIDE_REGION_NEIGHBOURS` nearest (`near`), of at least `ZERO_SIDE_REGION_MIN_POINTS`
/// candidates whose mean kurtosis is under `gate`. A wall's two sides make the field's values
/// about a point bimodal (kurtosis under 3, down to 1); a single noisy surface's scatter about
/// it as the noise does (about 3), and their regions' means stay near it.
fn bimodal_regions(kurtosis: &[Option<f32>], near: &Neighbourhoods, gate: f32) -> Vec<bool> {
    let mut parent: Vec<u32> = (0..kurtosis.len() as u32).collect();
    for i in (0..kurtosis.len()).filter(|&i| kurtosis[i].is_some()) {
        for j in near.of(i).take(ZERO_SIDE_REGION_NEIGHBOURS).filter(|&j| kurtosis[j].is_some()) {
            join(&mut parent, i as u32, j as u32);
        }
    }
    let mut regions = vec![(0usize, 0.0f64); kurtosis.len()];
    let roots: Vec<Option<usize>> = (0..kurtosis.len()).map(|i| kurtosis[i].map(|_| root(&mut parent, i as u32) as usize)).collect();
    for (r, k) in roots.iter().zip(kurtosis) {
        if let (Some(r), Some(k)) = (r, k) {
            regions[*r].0 += 1;
            regions[*r].1 += f64::from(*k);
        }
    }
    roots
        .iter()
        .map(|r| r.is_some_and(|r| {
            let (count, sum) = regions[r];
            count >= ZERO_SIDE_REGION_MIN_POINTS && sum / (count as f64) < f64::from(gate)
        }))
        .collect()
}

/// Whether `points[j]` lies on the layer of `points[i]` (`spacing` apart, unit `normals`):
/// within `SHEET_MAX_OFFSET` spacings of its tangent plane and facing its way by
/// `SHEET_MIN_COSINE`.
fn on_layer_of(points: &[[f32; 3]], normals: &[[f32; 3]], spacing: f32, i: usize, j: usize) -> bool {
    dot(offset(points, i, j), normals[i]).abs() < SHEET_MAX_OFFSET * spacing && dot(normals[i], normals[j]) > SHEET_MIN_COSINE
}

/// The vector from `points[i]` to `points[j]`.
fn offset(points: &[[f32; 3]], i: usize, j: usize) -> [f32; 3] {
    [points[j][0] - points[i][0], points[j][1] - points[i][1], points[j][2] - points[i][2]]
}

/// Confidence from the pooled evidence ratio `agreement` (in [-1, 1], positive when the views
/// agree with the sign) and its weight: 0.5 without evidence, `(1 + agreement) / 2` with much.
fn confidence_of(agreement: f32, weight: f32) -> f32 {
    let certainty = weight / (weight + EVIDENCE_SCALE);
    0.5 + 0.5 * agreement.clamp(-1.0, 1.0) * certainty
}

/// The median of `values` (reordered; 0 when empty).
fn median(values: &mut [f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    *values.select_nth_unstable_by(mid, f32::total_cmp).1
}

/// Turns each of the unit `normals` of `points` to face its viewpoint (`n . (v - p) >= 0`;
/// `viewpoints` holds one per point), as a scan's normals face the sensor that saw them.
/// The confidence in a sign is 0.5 + 0.5 |cos| of the angle between the normal and the line
/// of sight: certain head-on, no evidence at grazing incidence.
pub(crate) fn face_viewpoints(points: &[[f32; 3]], normals: &mut [[f32; 3]], viewpoints: &[[f32; 3]]) -> OrientationCheck {
    let mut flipped = 0;
    let confidence = points
        .iter()
        .zip(normals.iter_mut())
        .zip(viewpoints)
        .map(|((p, n), v)| {
            let sight = [v[0] - p[0], v[1] - p[1], v[2] - p[2]];
            let length = dot(sight, sight).sqrt();
            let cos = if length > 0.0 { dot(*n, sight) / length } else { 0.0 };
            if cos < 0.0 {
                *n = n.map(|c| -c);
                flipped += 1;
            }
            0.5 + 0.5 * cos.abs().min(1.0)
        })
        .collect();
    OrientationCheck { confidence, inverted: false, flipped }
}

/// The dot product of two vectors.
pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {

    #[test]
    fn normals_face_their_viewpoints_with_the_cosine_as_confidence() {
        let points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]];
        let h = 0.5f32.sqrt();
        let mut normals = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [h, 0.0, -h], [1.0, 0.0, 0.0]];
        // The first three see a sensor above the plane, the last one its own at (0, 0, 3).
        let viewpoints = [[0.0, 0.0, 5.0], [1.0, 0.0, 5.0], [5.0, 1.0, 5.0], [0.0, 0.0, 3.0]];
        let check = face_viewpoints(&points, &mut normals, &viewpoints);
        assert_eq!(normals, [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [h, 0.0, -h], [1.0, 0.0, 0.0]]);
        // Point 2 sees the sensor along (5, 0, 5)/|..|: its normal is at 90 degrees to that
        // line, so no sign evidence; point 3 looks along +z, perpendicular to its normal.
        assert_eq!((check.flipped, check.inverted), (1, false));
        let expected = [1.0, 1.0, 0.5, 0.5];
        for (c, e) in check.confidence.iter().zip(expected) {
            assert!((c - e).abs() < 1e-6, "{:?}", check.confidence);
        }
        let mut tilted = [[0.0, h, h]];
        let check = face_viewpoints(&[[0.0, 0.0, 0.0]], &mut tilted, &[[0.0, 0.0, 1.0]]);
        assert!((check.confidence[0] - (0.5 + 0.5 * h)).abs() < 1e-6, "45 degrees: {:?}", check.confidence);
    }

    use super::*;
    use lgsf_geom::sphere_directions;

    fn sphere(n: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let normals = sphere_directions(n);
        (normals.iter().map(|d| d.map(|c| 0.4 * c)).collect(), normals)
    }

    const FLIP: OrientationParams = OrientationParams { views: 64, evidence: SignEvidence::Neighbours, global_sign: true, flip_threshold: Some(0.3), drop_far_side_votes: true };
    const RATE: OrientationParams = OrientationParams { global_sign: false, flip_threshold: None, ..FLIP };

    #[test]
    fn correct_signs_are_kept_and_trusted() {
        let (points, mut normals) = sphere(3000);
        let before = normals.clone();
        let index = PointIndex::new(&points);
        let check = check_orientation(&points, &mut normals, &index, FLIP, PointContext::default());
        assert_eq!(check.flipped, 0);
        assert_eq!(normals, before);
        assert!(check.confidence.iter().all(|&c| c > 0.85), "min {:?}", check.confidence.iter().cloned().fold(1.0, f32::min));
    }

    #[test]
    fn an_inverted_cap_is_flipped_back() {
        // a field that got a whole region inward: the cap z > 0.2 of a sphere
        let (points, truth) = sphere(3000);
        let mut normals: Vec<[f32; 3]> = points.iter().zip(&truth).map(|(p, n)| if p[2] > 0.2 { n.map(|c| -c) } else { *n }).collect();
        let index = PointIndex::new(&points);
        let rated = check_orientation(&points, &mut normals.clone(), &index, RATE, PointContext::default());
        for (i, p) in points.iter().enumerate() {
            if p[2] > 0.25 {
                assert!(rated.confidence[i] < 0.15, "an inward normal is distrusted: {}", rated.confidence[i]);
            }
        }
        let check = check_orientation(&points, &mut normals, &index, FLIP, PointContext::default());
        assert_eq!(normals, truth, "every normal of the cap flipped back, and no other");
        assert_eq!(check.flipped, points.iter().filter(|p| p[2] > 0.2).count());
    }

    #[test]
    fn rating_alone_changes_nothing() {
        let (points, truth) = sphere(2000);
        let mut normals: Vec<[f32; 3]> = truth.iter().map(|n| n.map(|c| -c)).collect();
        let inward = normals.clone();
        let index = PointIndex::new(&points);
        let check = check_orientation(&points, &mut normals, &index, RATE, PointContext::default());
        assert_eq!((check.flipped, check.inverted, &normals), (0, false, &inward));
        assert!(check.confidence.iter().all(|&c| c < 0.15));
    }

    #[test]
    fn an_inside_out_cloud_is_turned_outward() {
        // all normals inward but a small outward cap: the cloud is flipped as a whole, and
        // with per-point flips the cap is flipped back
        let (points, truth) = sphere(3000);
        let inside_out: Vec<[f32; 3]> = points.iter().zip(&truth).map(|(p, n)| if p[2] > 0.3 { *n } else { n.map(|c| -c) }).collect();
        let index = PointIndex::new(&points);
        let mut normals = inside_out.clone();
        let global_only = OrientationParams { global_sign: true, ..RATE };
        let check = check_orientation(&points, &mut normals, &index, global_only, PointContext::default());
        assert!(check.inverted);
        assert_eq!(check.flipped, points.len());
        assert!(normals.iter().zip(&inside_out).all(|(a, b)| *a == b.map(|c| -c)));
        let mut normals = inside_out;
        let check = check_orientation(&points, &mut normals, &index, FLIP, PointContext::default());
        assert_eq!(normals, truth);
        assert_eq!(check.flipped, points.iter().filter(|p| p[2] <= 0.3).count());
    }

    /// A plate's two sides: square grids of 40 x 40 points 0.01 apart, at z = 0 and z = `gap`.
    fn plate(gap: f32) -> Vec<[f32; 3]> {
        [0.0, gap].iter().flat_map(|&z| (0..1600).map(move |k| [0.01 * (k % 40) as f32, 0.01 * (k / 40) as f32, z])).collect()
    }

    /// The neighbourhoods of `points`.
    fn neighbourhoods(points: &[[f32; 3]]) -> Neighbourhoods {
        Neighbourhoods::new(points, &PointIndex::new(points))
    }

    /// `turn_stacked_layers` at `default`'s field share.
    fn stacked_turns(points: &[[f32; 3]], normals: &mut [[f32; 3]], field: &[f32], confidence: &mut [f32]) -> usize {
        turn_stacked_layers(points, normals, &neighbourhoods(points), FieldCrossings { values: field, max_share: 0.3 }, confidence)
    }

    #[test]
    fn neighbourhoods_are_each_point_s_nearest_and_the_check_s_disc_radii() {
        let (points, _) = sphere(2000);
        let index = PointIndex::new(&points);
        let near = Neighbourhoods::new(&points, &index);
        for i in (0..points.len()).step_by(97) {
            let row: Vec<usize> = near.of(i).collect();
            assert_eq!(row.len(), Neighbourhoods::K - 1, "point {i}");
            // nearest first: each rule's first k are the k nearest others
            let ranked: Vec<f32> = row.iter().map(|&j| dot(offset(&points, i, j), offset(&points, i, j)).sqrt()).collect();
            assert!(ranked.windows(2).all(|w| w[0] <= w[1] + 1e-6), "point {i}: {ranked:?}");
            let farthest = *ranked.last().unwrap();
            let closer = (0..points.len()).filter(|&j| j != i && dot(offset(&points, i, j), offset(&points, i, j)).sqrt() < farthest - 1e-6).count();
            assert!(closer < row.len(), "point {i}: {closer} others closer than its farthest row member");
        }
        let (radii, spacing) = disc_radii(&index.kth_neighbor_distances(&points, SPACING_NEIGHBOUR));
        assert_eq!((near.radii, near.spacing), (radii, spacing));
        assert_eq!(Neighbourhoods::K, 1 + [STACK_NEIGHBOURS, LAYER_NEIGHBOURS, POOLED_NEIGHBOURS, LONE_NEIGHBOURS, WEAK_NEIGHBOURS].into_iter().max().unwrap());
        // a cloud smaller than a row
        let few = &points[..5];
        let near = Neighbourhoods::new(few, &PointIndex::new(few));
        assert!((0..5).all(|i| near.of(i).count() == 4));
    }

    /// `turn_to_zero_set_sides` on `points` with the field's `values` and `directions` there,
    /// at the clean clouds' gap share.
    fn zero_set_side_turned(points: &[[f32; 3]], normals: &mut [[f32; 3]], values: &[f32], directions: &[[f32; 3]], confidence: &mut [f32]) -> usize {
        zero_set_side_turned_at(points, normals, (values, directions), crate::FitConfig::default().zero_set_side_gap_share as f32, confidence)
    }

    /// `turn_to_zero_set_sides` at gap share `gap_share`, without a region gate.
    fn zero_set_side_turned_at(points: &[[f32; 3]], normals: &mut [[f32; 3]], field: (&[f32], &[[f32; 3]]), gap_share: f32, confidence: &mut [f32]) -> usize {
        zero_set_side_turned_with(points, normals, field, ZeroSetSideParams { gap_share, region_kurtosis: None }, confidence)
    }

    /// `turn_to_zero_set_sides` with `params`.
    fn zero_set_side_turned_with(points: &[[f32; 3]], normals: &mut [[f32; 3]], field: (&[f32], &[[f32; 3]]), params: ZeroSetSideParams, confidence: &mut [f32]) -> usize {
        let index = PointIndex::new(points);
        let near = Neighbourhoods::new(points, &index);
        turn_to_zero_set_sides(points, normals, &index, &near, field, params, confidence)
    }

    #[test]
    fn the_sides_of_a_merged_wall_face_away_from_its_zero_set() {
        // a plate 1.1 spacings thick whose field put one sheet through its middle (f = z -
        // 0.0055), so both sides face +z; far off, a plane on the zero set facing +z, right
        let mut points = plate(0.011);
        points.extend((0..1600).map(|k| [0.01 * (k % 40) as f32, 0.01 * (k / 40) as f32, 1.0]));
        let values: Vec<f32> = points.iter().map(|p| if p[2] > 0.5 { 0.0 } else { p[2] - 0.0055 }).collect();
        for gradient in [1.0f32, -1.0] {
            // either sign convention of the field: the cloud's own normals fix the sign
            let directions = vec![[0.0, 0.0, gradient]; points.len()];
            let mut normals = vec![[0.0f32, 0.0, 1.0]; points.len()];
            let mut confidence = vec![0.8f32; points.len()];
            assert_eq!(zero_set_side_turned(&points, &mut normals, &values, &directions, &mut confidence), 1600, "gradient {gradient}");
            for (i, (n, c)) in normals.iter().zip(&confidence).enumerate() {
                let lower = i < 1600;
                assert_eq!(*n, [0.0, 0.0, if lower { -1.0 } else { 1.0 }], "point {i}, gradient {gradient}");
                assert!((c - if lower { 0.2 } else { 0.8 }).abs() < 1e-6, "point {i}: confidence {c}");
            }
        }
    }

    #[test]
    fn points_about_their_own_zero_set_or_on_one_side_of_it_are_not_turned() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        // a plane under noise of a fifth of a spacing, its field's zero set through it: the
        // points below it face away from the zero set's positive side, but their neighbours
        // fill the gap about it
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let jitter = Normal::new(0.0f32, 0.002).unwrap();
        let points: Vec<[f32; 3]> = (0..1600).map(|k| [0.01 * (k % 40) as f32, 0.01 * (k / 40) as f32, jitter.sample(&mut rng)]).collect();
        let values: Vec<f32> = points.iter().map(|p| p[2]).collect();
        let directions = vec![[0.0f32, 0.0, 1.0]; points.len()];
        let mut normals = directions.clone();
        let mut confidence = vec![0.8f32; points.len()];
        assert!(values.iter().filter(|&&f| f < -0.0006).count() > 500, "candidates below the zero set");
        assert_eq!(zero_set_side_turned(&points, &mut normals, &values, &directions, &mut confidence), 0);
        // about a quarter of each point's nearest lie on the zero set: a gap share above that
        // no longer spares the plane, and one side of it is turned
        let turned = zero_set_side_turned_at(&points, &mut normals.clone(), (&values, &directions), 0.5, &mut confidence.clone());
        assert!((400..1000).contains(&turned), "{turned} turned at a gap share of 0.5");
        // a clean plane whose zero set lies a third of a spacing below it, half of its normals
        // facing down: off the zero set with a gap about it, but all on one side, no wall
        let points = plate(0.011)[..1600].to_vec();
        let values = vec![0.0033f32; points.len()];
        let mut normals: Vec<[f32; 3]> = (0..points.len()).map(|i| [0.0, 0.0, if i % 2 == 0 { 1.0 } else { -1.0 }]).collect();
        let before = normals.clone();
        assert_eq!(zero_set_side_turned(&points, &mut normals, &values, &directions, &mut confidence), 0);
        assert_eq!(normals, before);
    }

    #[test]
    fn kurtosis_matches_closed_forms() {
        // two equal spikes 1; three equal spikes at -1, 0, 1: (2/3) / (2/3)^2 = 1.5; a normal
        // sample about 3; no spread: infinite
        assert!((kurtosis(&[-1.0, 1.0, -1.0, 1.0]) - 1.0).abs() < 1e-6);
        assert!((kurtosis(&[-1.0, 0.0, 1.0]) - 1.5).abs() < 1e-6);
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let sample: Vec<f32> = (0..200_000).map(|_| Normal::new(2.0f32, 0.5).unwrap().sample(&mut rng)).collect();
        assert!((kurtosis(&sample) - 3.0).abs() < 0.05, "{}", kurtosis(&sample));
        assert_eq!(kurtosis(&[0.3; 8]), f32::INFINITY);
    }

    /// A noisy plate: two 40 x 40 grids a spacing apart (`side` points a row) 1.1 spacings
    /// apart under noise of `noise` spacings across, the field's zero set through its middle
    /// (f = z - 0.0055) and every normal facing +z, so the lower side faces the zero set.
    fn noisy_merged_wall(side: usize, noise: f32, seed: u64) -> (Vec<[f32; 3]>, Vec<f32>) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let jitter = Normal::new(0.0f32, 0.01 * noise).unwrap();
        let points: Vec<[f32; 3]> = [0.0f32, 0.011]
            .iter()
            .flat_map(|&z| (0..side * side).map(move |k| [0.01 * (k % side) as f32, 0.01 * (k / side) as f32, z]))
            .map(|p| [p[0], p[1], p[2] + jitter.sample(&mut rng)])
            .collect();
        let values = points.iter().map(|p| p[2] - 0.0055).collect();
        (points, values)
    }

    #[test]
    fn under_noise_only_regions_whose_field_values_fall_in_two_layers_are_turned() {
        let gated = |gate: f32| ZeroSetSideParams { gap_share: 0.2, region_kurtosis: Some(gate) };
        // a merged wall under noise of a fifth of a spacing: the values about its lower side are
        // bimodal (kurtosis near 1.3), and the lower side is turned
        let (points, values) = noisy_merged_wall(40, 0.2, 7);
        let directions = vec![[0.0f32, 0.0, 1.0]; points.len()];
        let normals = directions.clone();
        let confidence = vec![0.8f32; points.len()];
        let mut turned_normals = normals.clone();
        let turned = zero_set_side_turned_with(&points, &mut turned_normals, (&values, &directions), gated(2.65), &mut confidence.clone());
        assert!(turned > 1400, "{turned} of the lower side's 1600 turned");
        assert!(turned_normals.iter().zip(&points).all(|(n, p)| n[2] > 0.0 || p[2] < 0.0055), "only points below the zero set turned");
        // a gate no mixture can pass turns nothing, nor does a wall too small for a region
        assert_eq!(zero_set_side_turned_with(&points, &mut normals.clone(), (&values, &directions), gated(1.0), &mut confidence.clone()), 0);
        let (small, small_values) = noisy_merged_wall(6, 0.2, 7);
        let small_directions = vec![[0.0f32, 0.0, 1.0]; small.len()];
        let mut small_normals = small_directions.clone();
        let mut small_confidence = vec![0.8f32; small.len()];
        assert!(zero_set_side_turned_at(&small, &mut small_normals.clone(), (&small_values, &small_directions), 0.2, &mut small_confidence.clone()) > 0, "the small wall's candidates");
        assert_eq!(zero_set_side_turned_with(&small, &mut small_normals, (&small_values, &small_directions), gated(2.65), &mut small_confidence), 0, "36 points a side: too few");
        // one plane under the same noise, its zero set through it: at a gap share of 0.5 the
        // gap alone turns the points below it; their field values scatter as the noise does
        // (kurtosis near 3), and the gate spares them
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let jitter = Normal::new(0.0f32, 0.002).unwrap();
        let plane: Vec<[f32; 3]> = (0..1600).map(|k| [0.01 * (k % 40) as f32, 0.01 * (k / 40) as f32, jitter.sample(&mut rng)]).collect();
        let plane_values: Vec<f32> = plane.iter().map(|p| p[2]).collect();
        let plane_directions = vec![[0.0f32, 0.0, 1.0]; plane.len()];
        let plane_confidence = vec![0.8f32; plane.len()];
        let loose = ZeroSetSideParams { gap_share: 0.5, region_kurtosis: None };
        assert!(zero_set_side_turned_with(&plane, &mut plane_directions.clone(), (&plane_values, &plane_directions), loose, &mut plane_confidence.clone()) > 400);
        let gate = ZeroSetSideParams { region_kurtosis: Some(2.65), ..loose };
        assert_eq!(zero_set_side_turned_with(&plane, &mut plane_directions.clone(), (&plane_values, &plane_directions), gate, &mut plane_confidence.clone()), 0);
    }

    #[test]
    fn the_side_that_points_into_a_same_facing_side_is_turned() {
        // a field that merged a plate 1.1 spacings thick: both sides face +z, so the lower one
        // points into the upper one; the field passes through both (its values 0 there)
        let points = plate(0.011);
        let on_zero_set = vec![0.0f32; points.len()];
        let mut normals = vec![[0.0f32, 0.0, 1.0]; points.len()];
        let mut confidence = vec![0.8f32; points.len()];
        assert_eq!(stacked_turns(&points, &mut normals, &on_zero_set, &mut confidence), 1600);
        for (i, (n, c)) in normals.iter().zip(&confidence).enumerate() {
            let lower = i < 1600;
            assert_eq!(*n, if lower { [0.0, 0.0, -1.0] } else { [0.0, 0.0, 1.0] }, "point {i}");
            assert!((c - if lower { 0.2 } else { 0.8 }).abs() < 1e-6, "a turned sign keeps the views' agreement with it");
        }
        // the right signs, and two sides too far apart to be one wall's, turn nothing
        assert_eq!(stacked_turns(&points, &mut normals, &on_zero_set, &mut confidence), 0);
        let apart = plate(0.2);
        let mut normals = vec![[0.0f32, 0.0, 1.0]; apart.len()];
        assert_eq!(stacked_turns(&apart, &mut normals, &vec![0.0; apart.len()], &mut vec![0.5; apart.len()]), 0);
    }

    #[test]
    fn two_samplings_of_one_surface_that_the_field_passes_between_are_no_wall() {
        // the same two same-facing layers, but the field's zero set runs midway between them
        // (two overlapping scans of one surface): each lies half their distance from it
        let points = plate(0.011);
        let between: Vec<f32> = (0..points.len()).map(|i| if i < 1600 { -0.0055 } else { 0.0055 }).collect();
        let mut normals = vec![[0.0f32, 0.0, 1.0]; points.len()];
        assert_eq!(stacked_turns(&points, &mut normals, &between, &mut vec![0.8; points.len()]), 0);
        // at a fifth of that distance each (0.4 of their separation together) still none; a
        // field within a tenth of it of each layer (0.2 together) makes them a wall
        for (scale, turned) in [(0.4f32, 0), (0.2, 1600)] {
            let near: Vec<f32> = between.iter().map(|v| v * scale).collect();
            assert_eq!(stacked_turns(&points, &mut normals, &near, &mut vec![0.8; points.len()]), turned, "scale {scale}");
        }
    }

    #[test]
    fn parity_turns_a_closed_shell_s_hidden_inner_wall() {
        // a sphere of radius 0.4 around one of 0.36, the solid between them: a field that
        // filled the cavity points the inner sphere's normals outward, where no view reaches
        let (mut points, mut truth) = sphere(4000);
        let inner: Vec<[f32; 3]> = sphere_directions(3240);
        points.extend(inner.iter().map(|d| d.map(|c| 0.36 * c)));
        truth.extend(inner.iter().map(|d| d.map(|c| -c)));
        let wrong: Vec<[f32; 3]> = truth.iter().enumerate().map(|(i, n)| if i < 4000 { *n } else { n.map(|c| -c) }).collect();
        let near = neighbourhoods(&points);
        let mut normals = wrong.clone();
        let mut confidence = vec![0.5f32; points.len()];
        let turned = turn_by_parity(&points, &mut normals, &near, 64, &mut confidence);
        let right = (4000..points.len()).filter(|&i| dot(normals[i], truth[i]) > 0.0).count();
        assert!(right as f64 > 0.99 * 3240.0, "{right} of the inner 3,240 right");
        assert!((0..4000).all(|i| normals[i] == truth[i]), "the outer sphere keeps its signs");
        assert_eq!(turned, right);
        // the right signs turn nothing
        let mut normals = truth.clone();
        assert_eq!(turn_by_parity(&points, &mut normals, &near, 64, &mut confidence), 0);
    }

    #[test]
    fn a_single_curved_surface_has_no_stacked_layers() {
        // a sphere, outward or inward, and its cap folded tight: no point has its own
        // surface in front of it along its normal
        let (points, outward) = sphere(3000);
        let on_zero_set = vec![0.0f32; points.len()];
        for sign in [1.0f32, -1.0] {
            let mut normals: Vec<[f32; 3]> = outward.iter().map(|n| n.map(|c| sign * c)).collect();
            assert_eq!(stacked_turns(&points, &mut normals, &on_zero_set, &mut vec![0.5; points.len()]), 0, "sign {sign}");
        }
        let small: Vec<[f32; 3]> = outward.iter().map(|d| d.map(|c| 0.05 * c)).collect();
        let mut normals = outward.clone();
        assert_eq!(stacked_turns(&small, &mut normals, &on_zero_set, &mut vec![0.5; small.len()]), 0, "a sphere of 15 spacings radius");
    }

    fn lone_turns(points: &[[f32; 3]], normals: &mut [[f32; 3]], confidence: &mut [f32]) -> usize {
        turn_lone_signs(points, normals, &neighbourhoods(points), confidence)
    }

    #[test]
    fn a_sign_alone_in_a_trusted_plane_takes_its_neighbours() {
        // a 40 x 40 grid facing +z, two points of it turned
        let mut points = plate(0.0);
        points.truncate(1600);
        let lone = [5 * 40 + 5, 20 * 40 + 30];
        let mut normals = vec![[0.0f32, 0.0, 1.0]; points.len()];
        for &i in &lone {
            normals[i] = [0.0, 0.0, -1.0];
        }
        // neighbours without evidence decide nothing
        assert_eq!(lone_turns(&points, &mut normals.clone(), &mut vec![0.5; points.len()]), 0);
        let mut confidence = vec![0.9f32; points.len()];
        confidence[lone[0]] = 0.6;
        assert_eq!(lone_turns(&points, &mut normals, &mut confidence), 2);
        assert!(normals.iter().all(|n| *n == [0.0, 0.0, 1.0]));
        assert!((confidence[lone[0]] - 0.4).abs() < 1e-6, "a turned sign keeps the views' agreement with it");
        // right signs turn nothing
        assert_eq!(lone_turns(&points, &mut normals, &mut confidence), 0);
    }

    #[test]
    fn a_thin_wall_s_far_side_behind_a_point_is_no_reason_to_turn_it() {
        // a plate 0.4 spacings thick, its sides facing away from each other: every point has
        // about half of its neighbours on the far side, behind it
        let points = plate(0.004);
        let mut normals: Vec<[f32; 3]> = (0..points.len()).map(|i| if i < 1600 { [0.0, 0.0, -1.0] } else { [0.0, 0.0, 1.0] }).collect();
        assert_eq!(lone_turns(&points, &mut normals, &mut vec![0.9; points.len()]), 0);
        // a side four times sparser half a spacing above a plate facing -z, facing +z: 12 or
        // 13 of each of its points' 16 nearest face away, but behind it
        let mut points = plate(0.0);
        points.truncate(1600);
        points.extend((0..100).map(|k| [0.02 * (k % 10) as f32 + 0.1, 0.02 * (k / 10) as f32 + 0.1, 0.005]));
        let mut normals: Vec<[f32; 3]> = (0..points.len()).map(|i| if i < 1600 { [0.0, 0.0, -1.0] } else { [0.0, 0.0, 1.0] }).collect();
        assert_eq!(lone_turns(&points, &mut normals, &mut vec![0.9; points.len()]), 0);
    }

    #[test]
    fn a_point_scattered_off_a_surface_signed_the_other_way_takes_its_sign() {
        // one point above a plate facing -z, facing +z itself: in the plate's own plane, or
        // scattered half a spacing off it with all of its nearest facing away, it takes their
        // sign; two spacings off it is a surface of its own
        for (height, turned) in [(0.0f32, 1), (0.005, 1), (0.02, 0)] {
            let mut points = plate(0.0);
            points.truncate(1600);
            points.push([0.205, 0.205, height]);
            let mut normals = vec![[0.0f32, 0.0, -1.0]; points.len()];
            normals[1600] = [0.0, 0.0, 1.0];
            assert_eq!(lone_turns(&points, &mut normals, &mut vec![0.9; points.len()]), turned, "height {height}");
        }
    }

    #[test]
    fn where_the_field_is_weak_the_layer_s_sign_grows_in_from_where_it_is_strong() {
        // a 40 x 40 grid facing +z, the field weak on its right half, where a region came out
        // facing -z
        let mut points = plate(0.0);
        points.truncate(1600);
        let near = neighbourhoods(&points);
        let gradient: Vec<f32> = (0..1600).map(|i| if i % 40 < 20 { 1.0 } else { 0.1 }).collect();
        let wrong = |i: usize| i % 40 >= 25 && (10..30).contains(&(i / 40));
        let wrongly_signed: Vec<[f32; 3]> = (0..1600).map(|i| if wrong(i) { [0.0, 0.0, -1.0] } else { [0.0, 0.0, 1.0] }).collect();
        let mut normals = wrongly_signed.clone();
        let mut confidence = vec![0.7f32; 1600];
        assert_eq!(turn_weak_field_signs(&points, &mut normals, &near, &gradient, &mut confidence), 15 * 20);
        assert!(normals.iter().all(|n| *n == [0.0, 0.0, 1.0]));
        assert!((0..1600).all(|i| (confidence[i] - if wrong(i) { 0.3 } else { 0.7 }).abs() < 1e-6));
        // strong points the views do not back give no sign
        let mut normals = wrongly_signed.clone();
        assert_eq!(turn_weak_field_signs(&points, &mut normals, &near, &gradient, &mut vec![0.5; 1600]), 0);
        // the same region where the field is strong keeps its sign (the other rules' to decide),
        // and with no strong region anywhere nothing is decided
        for gradient in [vec![1.0f32; 1600], vec![0.1; 1600]] {
            let mut normals = wrongly_signed.clone();
            assert_eq!(turn_weak_field_signs(&points, &mut normals, &near, &gradient, &mut vec![0.7; 1600]), 0);
        }
        // a wall's far side half a spacing away, facing the other way, is no layer mate: the
        // weak lower side, facing -z, keeps its sign next to the strong upper one
        let wall = plate(0.005);
        let near = neighbourhoods(&wall);
        let mut normals: Vec<[f32; 3]> = (0..3200).map(|i| if i < 1600 { [0.0, 0.0, -1.0] } else { [0.0, 0.0, 1.0] }).collect();
        let gradient: Vec<f32> = (0..3200).map(|i| if i < 1600 { 0.1 } else { 1.0 }).collect();
        assert_eq!(turn_weak_field_signs(&wall, &mut normals, &near, &gradient, &mut vec![0.7; 3200]), 0);
    }

    #[test]
    fn confidence_hand_cases() {
        assert_eq!(confidence_of(1.0, 0.0), 0.5);
        assert!((confidence_of(1.0, EVIDENCE_SCALE) - 0.75).abs() < 1e-6);
        assert!((confidence_of(-1.0, EVIDENCE_SCALE) - 0.25).abs() < 1e-6);
        assert!(confidence_of(1.0, 1e9) > 0.999);
    }

    /// A bowl: the lower halves of spheres of radius 0.4 (outside) and 0.35 (inside) joined by
    /// a flat rim, about 0.015 apart, with the true outward normals and each point's part
    /// (0 outer, 1 inner, 2 rim).
    fn bowl() -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u8>) {
        let (mut points, mut normals, mut part) = (Vec::new(), Vec::new(), Vec::new());
        for (r, count, sign, id) in [(0.4f32, 9000, 1.0f32, 0u8), (0.35, 6900, -1.0, 1)] {
            for d in sphere_directions(count).into_iter().filter(|d| d[2] < 0.0) {
                points.push(d.map(|c| r * c));
                normals.push(d.map(|c| sign * c));
                part.push(id);
            }
        }
        for ring in 0..4 {
            let r = 0.355 + 0.0125 * ring as f32;
            let count = (2.0 * std::f32::consts::PI * r / 0.015) as usize;
            for k in 0..count {
                let t = 2.0 * std::f32::consts::PI * k as f32 / count as f32;
                points.push([r * t.cos(), r * t.sin(), 0.0]);
                normals.push([0.0, 0.0, 1.0]);
                part.push(2);
            }
        }
        (points, normals, part)
    }

    #[test]
    fn sheets_turn_a_whole_inner_wall_outward() {
        // a field that closed the bowl into a solid: the inner wall's normals point into the
        // wall, as the outer wall's do
        let (points, truth, part) = bowl();
        let wrong: Vec<[f32; 3]> = truth.iter().zip(&part).map(|(n, &p)| if p == 1 { n.map(|c| -c) } else { *n }).collect();
        let index = PointIndex::new(&points);
        let sheets_check = OrientationParams { evidence: SignEvidence::Sheets, flip_threshold: Some(0.5), ..FLIP };
        let mut normals = wrong.clone();
        let check = check_orientation(&points, &mut normals, &index, sheets_check, PointContext::default());
        assert!(!check.inverted);
        let right = |normals: &[[f32; 3]], id: u8| {
            let of_part: Vec<usize> = (0..points.len()).filter(|&i| part[i] == id).collect();
            of_part.iter().filter(|&&i| dot(normals[i], truth[i]) > 0.0).count() as f64 / of_part.len() as f64
        };
        assert_eq!((right(&normals, 0), right(&normals, 2)), (1.0, 1.0), "the outside and the rim keep their signs");
        assert!(right(&normals, 1) > 0.99, "inner wall: {} right", right(&normals, 1));
        // the disc radii of the final rules' neighbourhoods are the check's own
        let near = Neighbourhoods::new(&points, &index);
        let mut shared = wrong.clone();
        let with_near = check_orientation(&points, &mut shared, &index, sheets_check, PointContext { near: Some(&near), ..PointContext::default() });
        assert_eq!((with_near, shared), (check, normals.clone()), "the same check with the neighbourhoods' radii");
        // the same check on the right normals flips nothing
        let mut normals = truth.clone();
        assert_eq!(check_orientation(&points, &mut normals, &index, sheets_check, PointContext::default()).flipped, 0);
        assert_eq!(normals, truth);
    }

    #[test]
    fn sheets_follow_agreeing_neighbours_only() {
        // the bowl's right normals: the outer and the inner wall are separate sheets (they
        // face opposite ways); the rim, at right angles to both, is a third
        let (points, truth, part) = bowl();
        let index = PointIndex::new(&points);
        let spacing = median(&mut index.kth_neighbor_distances(&points, SPACING_NEIGHBOUR));
        let label = sheets(&points, &truth, &index, spacing, None);
        for id in 0..3u8 {
            let labels: std::collections::BTreeSet<u32> = (0..points.len()).filter(|&i| part[i] == id).map(|i| label[i]).collect();
            let main = *labels.iter().max_by_key(|&&l| label.iter().filter(|&&m| m == l).count()).unwrap();
            let members = (0..points.len()).filter(|&i| label[i] == main).collect::<Vec<_>>();
            assert!(members.iter().all(|&i| part[i] == id), "part {id}'s main sheet holds only part {id}");
            let share = members.len() as f64 / part.iter().filter(|&&p| p == id).count() as f64;
            assert!(share > 0.9, "part {id}: its main sheet holds {share} of it");
        }
    }

    /// A noisy bowl whose walls are `gap` apart (radii 0.4 and 0.4 - gap, lower halves, about
    /// 0.015 between points on each), each point moved radially by N(0, `noise`): the points,
    /// their true outward normals, whether each is on the inner wall, and the values of a field
    /// that closed the shell into a solid with one zero crossing between the walls (positive
    /// inside radius 0.4 - gap / 2), whose outward normals point away from the cavity on
    /// both walls.
    fn merged_bowl(gap: f32, noise: f32) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<bool>, Vec<f32>, Vec<[f32; 3]>) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let jitter = Normal::new(0.0f32, noise).unwrap();
        let middle = 0.4 - gap / 2.0;
        let (mut points, mut truth, mut inner, mut f, mut field_normals) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (r, count, sign) in [(0.4f32, 9000, 1.0f32), (0.4 - gap, (9000.0 * ((0.4 - gap) / 0.4).powi(2)) as usize, -1.0)] {
            for d in sphere_directions(count).into_iter().filter(|d| d[2] < 0.0) {
                let radius = r + jitter.sample(&mut rng);
                points.push(d.map(|c| radius * c));
                truth.push(d.map(|c| sign * c));
                inner.push(sign < 0.0);
                f.push(middle - radius);
                field_normals.push(d);
            }
        }
        (points, truth, inner, f, field_normals)
    }

    #[test]
    fn sides_tell_a_merged_shell_s_inner_wall_from_its_outer_one() {
        // walls two spacings apart under noise of a third of a spacing: pooled over all
        // neighbours, the inner wall's hidden half is outvoted by the outer wall's points;
        // pooled on its own side of the zero set, its views through the opening decide
        let (points, truth, inner, f, field_normals) = merged_bowl(0.03, 0.005);
        let index = PointIndex::new(&points);
        let share_right = |normals: &[[f32; 3]], of_inner: bool| {
            let of_part: Vec<usize> = (0..points.len()).filter(|&i| inner[i] == of_inner).collect();
            of_part.iter().filter(|&&i| dot(normals[i], truth[i]) > 0.0).count() as f64 / of_part.len() as f64
        };
        let run = |evidence, field| {
            let mut normals = field_normals.clone();
            let params = OrientationParams { evidence, global_sign: false, ..FLIP };
            check_orientation(&points, &mut normals, &index, params, PointContext { planes: None, field, near: None });
            (share_right(&normals, false), share_right(&normals, true))
        };
        let (neighbours_outer, neighbours_inner) = run(SignEvidence::Neighbours, None);
        let (sides_outer, sides_inner) = run(SignEvidence::Sides, Some(&f));
        assert!(sides_outer > 0.99 && neighbours_outer > 0.99, "the outer wall stays right: {sides_outer}, {neighbours_outer}");
        assert!(sides_inner > 0.95, "sides: {sides_inner} of the inner wall right");
        assert!(sides_inner > neighbours_inner + 0.3, "sides {sides_inner} against neighbours {neighbours_inner}");
        // without the field's values the sides evidence is the neighbours' over 32 points
        let (_, unsided_inner) = run(SignEvidence::Sides, None);
        assert!(unsided_inner < sides_inner - 0.3, "no sides: {unsided_inner}");
    }

    #[test]
    fn undecided_points_follow_their_decided_neighbours_on_their_side() {
        // a 30 x 10 grid 0.01 apart: flipped by the views for x < 0.1, kept for x >= 0.2, no
        // evidence between
        let points: Vec<[f32; 3]> = (0..300).map(|k| [(k % 30) as f32 * 0.01, (k / 30) as f32 * 0.01, 0.0]).collect();
        let index = PointIndex::new(&points);
        let pooled: Vec<(f32, f32)> = points.iter().map(|p| if p[0] < 0.095 { (-0.8, 5.0) } else if p[0] > 0.195 { (0.8, 5.0) } else { (0.0, 0.0) }).collect();
        let flips: Vec<bool> = points.iter().map(|p| p[0] < 0.095).collect();
        let column = |flips: &[bool], c: usize| (0..10).filter(|&r| flips[r * 30 + c]).count();
        let followed = with_undecided_following(&points, &index, &pooled, &flips, 0.3, None);
        assert_eq!(followed[..], followed.iter().enumerate().map(|(i, &f)| if pooled[i].1 > 0.0 { flips[i] } else { f }).collect::<Vec<_>>()[..], "decided points keep their decision");
        assert_eq!(column(&followed, 10), 10, "the undecided column next to the flipped region flips with it");
        assert_eq!(column(&followed, 19), 0, "the one next to the kept region stays");
        assert!((11..19).all(|c| column(&followed, c) >= column(&followed, c + 1)), "the flips fade towards the kept region");
        // on the other side of the zero set the decided points are no one to follow
        let field: Vec<f32> = pooled.iter().map(|&(_, w)| if w > 0.0 { 1.0 } else { -1.0 }).collect();
        assert_eq!(with_undecided_following(&points, &index, &pooled, &flips, 0.3, Some(&field)), flips);
        // weak evidence is no decision: contradicted within the threshold, the left region
        // follows its decided neighbours (the kept ones, or none) instead of its own flips
        let weak: Vec<(f32, f32)> = pooled.iter().map(|&(r, w)| if r < 0.0 { (-0.2, w) } else { (r, w) }).collect();
        let followed = with_undecided_following(&points, &index, &weak, &flips, 0.3, None);
        assert!(followed.iter().all(|&f| !f), "nothing is flipped without a decided point to follow");
    }
}
