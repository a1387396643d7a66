//! Format detection and the point-cloud entry points.

use std::fs::File;
use std::io::{BufReader, Cursor, Read};
use std::path::Path;

use crate::cloud::PointCloud;
use crate::error::{display_name, read_file, IoError, Location};
use crate::validate::validate_cloud;
use crate::{e57, las, pcd, ply, xyz};

/// A point-cloud file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// Stanford PLY, any encoding.
    Ply,
    /// Whitespace- or comma-separated text, one point per line.
    Xyz,
    /// ASPRS LAS, plain or LASzip-compressed (LAZ).
    Las,
    /// ASTM E57, one or more scans with their poses.
    E57,
    /// PCL's PCD, ascii, binary or binary_compressed.
    Pcd,
}

impl Format {
    /// The format an extension (without the dot, any case) stands for.
    pub fn from_extension(ext: &str) -> Option<Format> {
        match ext.to_ascii_lowercase().as_str() {
            "ply" => Some(Format::Ply),
            "xyz" | "txt" | "pts" | "xyzn" | "asc" => Some(Format::Xyz),
            "las" | "laz" => Some(Format::Las),
            "e57" => Some(Format::E57),
            "pcd" => Some(Format::Pcd),
            _ => None,
        }
    }

    /// The format a file's first bytes identify by their signature, if any (text formats
    /// without one, XYZ, are not recognized here).
    fn from_signature(head: &[u8]) -> Option<Format> {
        if head.starts_with(b"ply\n") || head.starts_with(b"ply\r\n") || head == b"ply" {
            Some(Format::Ply)
        } else if head.starts_with(las::SIGNATURE) {
            Some(Format::Las)
        } else if head.starts_with(e57::SIGNATURE) {
            Some(Format::E57)
        } else if pcd::looks_like_pcd(head) {
            Some(Format::Pcd)
        } else {
            None
        }
    }
}

/// Picks the format of a file. `name` is the file name as the user gave it (used for the
/// extension and in messages); `head` is the start of its content (a few hundred bytes is
/// plenty). The content decides first: a `ply` line, the `LASF` or `ASTM-E57` signature,
/// or a PCD header, whatever the name says; then a known extension; then content whose
/// first data line holds three or more numbers is XYZ.
pub fn detect_format(name: &str, head: &[u8]) -> Result<Format, IoError> {
    if let Some(format) = Format::from_signature(head) {
        return Ok(format);
    }
    let ext = Path::new(name).extension().and_then(|e| e.to_str());
    if let Some(format) = ext.and_then(Format::from_extension) {
        return Ok(format);
    }
    if xyz::looks_like_xyz(head) {
        return Ok(Format::Xyz);
    }
    Err(IoError::UnknownFormat {
        name: name.to_owned(),
    })
}

/// Bytes of a file's start that [`read_point_cloud_named`] hands to [`detect_format`].
const HEAD_BYTES: u64 = 4096;

/// Reads and validates (see [`validate_cloud`]) a point cloud; the format comes from
/// [`detect_format`] on the file's name and content.
pub fn read_point_cloud(path: &Path) -> Result<PointCloud, IoError> {
    read_point_cloud_named(path, &display_name(path))
}

/// Like [`read_point_cloud`], with the name the format is detected from and messages use
/// given (the server stores uploads under its own file names).
pub fn read_point_cloud_named(path: &Path, display_name: &str) -> Result<PointCloud, IoError> {
    let mut head = Vec::new();
    File::open(path)
        .and_then(|file| file.take(HEAD_BYTES).read_to_end(&mut head))
        .map_err(|e| IoError::io(display_name, e))?;
    let format = detect_format(display_name, &head)?;
    read_point_cloud_as(path, format, display_name)
}

/// Like [`read_point_cloud_named`], with the format given too. LAS/LAZ, E57 and PCD are decoded from
/// the open file as they are read; PLY and XYZ are read whole, then parsed.
pub fn read_point_cloud_as(
    path: &Path,
    format: Format,
    display_name: &str,
) -> Result<PointCloud, IoError> {
    let name = display_name;
    let cloud = match format {
        Format::Ply | Format::Xyz => return parse_point_cloud(&read_file(path, name)?, format, name),
        Format::Las | Format::E57 | Format::Pcd => {
            let file = File::open(path).map_err(|e| IoError::io(name, e))?;
            let len = file.metadata().map_err(|e| IoError::io(name, e))?.len();
            if len == 0 {
                return Err(IoError::malformed(name, Location::File, "file is empty"));
            }
            let read = BufReader::with_capacity(1 << 16, file);
            match format {
                Format::Las => las::read_las_cloud(read, len, name)?,
                Format::E57 => e57::read_e57_cloud(read, len, name)?,
                _ => pcd::read_pcd_cloud(read, len, name)?,
            }
        }
    };
    validate_cloud(&cloud, name)?;
    Ok(cloud)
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
    let len = data.len() as u64;
    let cloud = match format {
        Format::Ply => ply::parse_ply_cloud(data, display_name)?,
        Format::Xyz => xyz::parse_xyz_cloud(data, display_name)?,
        // The las crate wants a reader it owns for good, hence the copy.
        Format::Las => las::read_las_cloud(Cursor::new(data.to_vec()), len, display_name)?,
        Format::E57 => e57::read_e57_cloud(Cursor::new(data), len, display_name)?,
        Format::Pcd => pcd::read_pcd_cloud(Cursor::new(data), len, display_name)?,
    };
    validate_cloud(&cloud, display_name)?;
    Ok(cloud)
}
