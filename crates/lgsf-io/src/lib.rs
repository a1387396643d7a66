//! lgsf-io owns every file format the service reads or writes: point clouds in PLY
//! (ascii, binary little and big endian), XYZ-style text, LAS/LAZ, E57 and PCD (the last
//! three through the `las`, `e57` and `pcd-rs` crates), the PCPNet benchmark's
//! `.xyz` / `.normals` / `.pidx` / shape-list files, and triangle meshes as PLY and OBJ.
//! Readers validate what they return ([`validate_cloud`]: enough finite points that are not
//! all on one line) and fail with an [`IoError`] whose message starts with the file's name
//! and names the line, byte or point record at fault; [`IoError::kind`] classifies it for HTTP answers.
//! Writers keep positions in the precision they came in and replace files atomically
//! ([`write_atomically`]).
//!
//! Threading: none. Everything here is pure, single-threaded I/O on the calling thread,
//! and nothing is global beyond a counter that keeps temporary file names unique. PLY
//! and XYZ files are read into memory whole and parsed from the bytes; LAS/LAZ, E57 and
//! PCD are decoded from the open file.

mod cloud;
mod e57;
mod error;
mod format;
mod las;
mod pcd;
mod ply;
mod validate;
mod write;
mod xyz;

pub use cloud::{PointCloud, Precision, PropertyValues, Sensors, TriangleMesh, VertexProperty};
pub use error::{ErrorKind, IoError, Location};
pub use format::{detect_format, parse_point_cloud, read_point_cloud, read_point_cloud_as, read_point_cloud_named, Format};
pub use ply::{read_mesh_ply, write_mesh_ply, write_point_cloud_ply, write_point_cloud_ply_with_comments, PlyEncoding};
pub use validate::{validate_cloud, MIN_POINTS};
pub use write::{write_atomically, write_mesh_obj};
pub use xyz::{read_pcpnet_normals, read_pcpnet_pidx, read_pcpnet_points, read_shape_list};
