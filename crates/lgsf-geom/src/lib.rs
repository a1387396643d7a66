//! Geometry for lgsf: bounding-box normalization, the kd-tree over point clouds, query-point
//! sampling for fitting, the noise estimate that picks a fitting profile, local plane fits and adaptive-scale jets,
//! visibility votes on normal signs, winding numbers of an oriented cloud, zero-level-set
//! extraction (sparse marching tetrahedra), mesh topology and point-to-mesh distances, and the
//! evaluation metrics (normal angle RMSE/PGP, Chamfer, point-to-mesh, F-score). It knows
//! nothing about the network: a field is any callback that fills values for a batch of points.
//!
//! Threading: batch queries (kNN batches, point-to-mesh distances, metric nearest-neighbour
//! passes, polygonization of the kept cells) run on the ambient rayon pool, so the caller bounds the
//! threads by installing its own pool. Random sampling runs sequentially from the caller's RNG,
//! so results are deterministic for a given seed whatever the thread count.

pub mod jet_fit;
pub mod knn;
pub mod local_fit;
pub mod marching;
pub mod mesh;
pub mod metrics;
pub mod noise;
pub mod normalize;
pub mod outliers;
pub mod sampling;
pub mod visibility;
pub mod winding;

pub use jet_fit::{adaptive_jets, facing_nearest, LocalJet};
pub use knn::PointIndex;
pub use local_fit::{local_planes, LocalPlane};
pub use marching::{extract_isosurface, GridSpec};
pub use mesh::{point_to_mesh_distances, sample_surface, signed_volume, topology, Topology};
pub use metrics::{
    denoise_errors, normal_errors, surface_errors, DenoiseErrors, NormalErrors, SurfaceErrors,
};
pub use noise::{cloud_noise_ratio, noise_neighbours, noise_ratio};
pub use normalize::{bounding_box, Normalization};
pub use outliers::{find_outliers, OutlierRule};
pub use sampling::{build_query_set, QuerySampling, QuerySet};
pub use visibility::{sphere_directions, splat_parity_votes, splat_visibility_votes, visibility_votes, SplatParams, VisibilityParams, VisibilityVotes};
pub use winding::{point_areas, winding_ambiguity, winding_numbers, WindingParams};
