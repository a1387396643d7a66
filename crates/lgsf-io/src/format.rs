//! Format detection and the point-cloud entry points.

use std::path::Path;

use crate::cloud::PointCloud;
use crate::error::{display_name, read_file, IoError, Location};
use crate::validate::validate_cloud;
use crate::{ply, xyz};

/// A point-cloud file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// Stanford PLY, any encoding.
    Ply,
    /// Whitespace- or comma-separated text, one point per line.
    Xyz,
}

impl Format {
    /// The format an extension (without the dot, any case) stands for.
    pub fn from_extension(ext: &str) -> Option<Format> {
        match ext.to_ascii_lowercase().as_str() {
            "ply" => Some(Format::Ply),
            "xyz" | "txt" | "pts" | "xyzn" | "asc" => Some(Format::Xyz),
            _ => None,
        }
    }
}

/// Picks the format of a file. `name` is the file name as the user gave it (used for the
/// extension and in messages); `head` is the start of its content (a few hundred bytes is
/// plenty). A known extension decides; otherwise content starting with a `ply` line is
/// PLY and content whose first data line holds three or more numbers is XYZ.
pub fn detect_format(name: &str, head: &[u8]) -> Result<Format, IoError> {
    let ext = Path::new(name).extension().and_then(|e| e.to_str());
    if let Some(format) = ext.and_then(Format::from_extension) {
        return Ok(format);
    }
    if head.starts_with(b"ply\n") || head.starts_with(b"ply\r\n") || head == b"ply" {
        return Ok(Format::Ply);
    }
    if xyz::looks_like_xyz(head) {
        return Ok(Format::Xyz);
    }
    Err(IoError::UnknownFormat {
        name: name.to_owned(),
    })
}

/// Reads and validates (see [`validate_cloud`]) a point cloud; the format comes from
/// [`detect_format`] on the file's name and content.
pub fn read_point_cloud(path: &Path) -> Result<PointCloud, IoError> {
    let name = display_name(path);
    let data = read_file(path, &name)?;
    let format = detect_format(&name, &data[..data.len().min(4096)])?;
    parse_point_cloud(&data, format, &name)
}

/// Like [`read_point_cloud`], with the format and the name used in messages given (the
/// server stores uploads under its own file names).
pub fn read_point_cloud_as(
    path: &Path,
    format: Format,
    display_name: &str,
) -> Result<PointCloud, IoError> {
    let data = read_file(path, display_name)?;
    parse_point_cloud(&data, format, display_name)
}

/// Parses and validates a point cloud already in memory.
pub fn parse_point_cloud(
    data: &[u8],
    format: Format,
    display_name: &str,
) -> Result<PointCloud, IoError> {
    if data.is_empty() {
        return Err(IoError::malformed(
            display_name,
            Location::File,
            "file is empty",
        ));
    }
    let cloud = match format {
        Format::Ply => ply::parse_ply_cloud(data, display_name)?,
        Format::Xyz => xyz::parse_xyz_cloud(data, display_name)?,
    };
    validate_cloud(&cloud, display_name)?;
    Ok(cloud)
}
