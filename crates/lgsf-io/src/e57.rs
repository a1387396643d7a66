//! ASTM E57 files, read with the `e57` crate.
//!
//! An E57 file holds one or more scans, each in its own sensor frame with a pose (rotation
//! and translation) into the file's world frame. Every scan's points are mapped to world
//! coordinates (f64) and merged into one cloud in file order, scan by scan; spherical scans
//! are converted to Cartesian. The vertex property `scan` says which scan (0-based) a point
//! came from; `intensity` (as stored, not rescaled) and 8-bit `red` / `green` / `blue` are
//! kept where the scans have them. Points the file marks invalid (no return) are left out.
//! Each scan's sensor position (its pose's translation) becomes the cloud's [`Sensors`].

use std::io::{Read, Seek};

use e57::{CartesianCoordinate, E57Reader};

use crate::cloud::{PointCloud, Precision, PropertyValues, Sensors, VertexProperty};
use crate::error::{catch_decoder_panic, IoError, Location};

/// The file signature every E57 file starts with.
pub(crate) const SIGNATURE: &[u8] = b"ASTM-E57";

/// Reads every scan of an E57 file of `len` bytes from `read` into one world-frame cloud
/// (no validation beyond the format).
pub(crate) fn read_e57_cloud<R: Read + Seek>(mut read: R, len: u64, name: &str) -> Result<PointCloud, IoError> {
    check_length(&mut read, len, name)?;
    catch_decoder_panic(name, move || {
        let mut reader = E57Reader::new(read).map_err(|e| malformed(name, Location::File, &e))?;
        let scans = reader.pointclouds();
        if scans.len() > u32::MAX as usize {
            return Err(IoError::malformed(name, Location::File, "more scans than a u32 counts"));
        }
        let any_intensity = scans.iter().any(|s| s.has_intensity());
        let any_color = scans.iter().any(|s| s.has_color());
        let mut positions = Vec::new();
        let mut scan_of = Vec::new();
        let mut intensity = Vec::new();
        let mut rgb: [Vec<u8>; 3] = Default::default();
        let mut record = 0u64;
        // A scan's sensor stands at the origin of its frame: the pose's translation.
        let origins = scans
            .iter()
            .map(|scan| scan.transform.as_ref().map_or([0.0; 3], |t| [t.translation.x, t.translation.y, t.translation.z]))
            .collect();
        for (index, scan) in scans.iter().enumerate() {
            let mut points = reader
                .pointcloud_simple(scan)
                .map_err(|e| malformed(name, Location::Record(record), &e))?;
            points.apply_pose(true);
            points.spherical_to_cartesian(true);
            points.normalize_intensity(false);
            points.intensity_to_color(false);
            points.normalize_color(true);
            for point in points {
                let point = point.map_err(|e| malformed(name, Location::Record(record), &e))?;
                record += 1;
                let CartesianCoordinate::Valid { x, y, z } = point.cartesian else {
                    continue;
                };
                positions.push([x, y, z]);
                scan_of.push(index as u32);
                if any_intensity {
                    intensity.push(point.intensity.unwrap_or(0.0));
                }
                if any_color {
                    let c = point.color.map_or([0.0; 3], |c| [c.red, c.green, c.blue]);
                    for (channel, value) in rgb.iter_mut().zip(c) {
                        channel.push((value.clamp(0.0, 1.0) * 255.0).round() as u8);
                    }
                }
            }
        }
        let sensors = Sensors { origins, of_point: scan_of.clone() };
        let mut extra = vec![VertexProperty::new("scan", PropertyValues::U32(scan_of))];
        if any_intensity {
            extra.push(VertexProperty::new("intensity", PropertyValues::F32(intensity)));
        }
        if any_color {
            let [r, g, b] = rgb;
            extra.push(VertexProperty::new("red", PropertyValues::U8(r)));
            extra.push(VertexProperty::new("green", PropertyValues::U8(g)));
            extra.push(VertexProperty::new("blue", PropertyValues::U8(b)));
        }
        Ok(PointCloud { positions, normals: None, extra, precision: Precision::F64, sensors: Some(sensors) })
    })
}

/// A file shorter than the physical length its header declares is truncated; say so
/// instead of letting the decoder fail somewhere in the middle. Leaves `read` at its start.
fn check_length<R: Read + Seek>(read: &mut R, len: u64, name: &str) -> Result<(), IoError> {
    let mut header = [0u8; 48];
    read.read_exact(&mut header).map_err(|_| {
        IoError::malformed(name, Location::File, format!("truncated: {len} bytes, an E57 header takes 48"))
    })?;
    let declared = u64::from_le_bytes(header[16..24].try_into().expect("8 bytes"));
    if declared > len {
        return Err(IoError::malformed(
            name,
            Location::Byte(len),
            format!("truncated: the header declares {declared} bytes, the file has {len}"),
        ));
    }
    read.rewind().map_err(|e| IoError::io(name, e))
}

fn malformed(name: &str, location: Location, error: &e57::Error) -> IoError {
    IoError::malformed(name, location, format!("not a readable E57 file: {error}"))
}
