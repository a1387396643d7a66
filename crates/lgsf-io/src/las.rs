//! ASPRS LAS and LAZ (LASzip-compressed LAS) clouds, read with the `las` crate.
//!
//! Coordinates are the file's scaled integers times their scale plus their offset, in f64,
//! so georeferenced clouds (offsets of millions of metres, millimetre scales) keep every
//! digit and are written back as doubles. The per-point attributes a scanner records
//! (intensity, returns, classification, scan angle, user data, point source, GPS time,
//! colour, near infrared) become vertex properties carried into `normals.ply`.

use std::io::{Read, Seek, SeekFrom};

use las::{PointData, PointDataBuilder, Reader};

use crate::cloud::{PointCloud, Precision, PropertyValues, VertexProperty};
use crate::error::{bytes_at, catch_decoder_panic, IoError, Location};

/// Points decoded per batch, at most: the buffer stays small whatever the file's size.
const BATCH: u64 = 1 << 16;

/// Bytes of point records decoded per batch, at most (the header's record length, up to
/// 65,535, times [`BATCH`] would be 4 GiB).
const BATCH_BYTES: u64 = 16 << 20;

/// The file signature every LAS and LAZ file starts with.
pub(crate) const SIGNATURE: &[u8] = b"LASF";

/// Reads a LAS or LAZ cloud of `len` bytes from `read` (no validation beyond the format).
pub(crate) fn read_las_cloud<R>(mut read: R, len: u64, name: &str) -> Result<PointCloud, IoError>
where
    R: Read + Seek + Send + Sync + 'static,
{
    check_sizes(&mut read, len, name)?;
    catch_decoder_panic(name, move || {
        let mut reader = Reader::new(read).map_err(|e| malformed(name, Location::File, &e))?;
        let header = reader.header();
        let total = header.number_of_points();
        let format = *header.point_format();
        // reserve by what the file can hold (a compressed point takes at least a byte in
        // practice; the columns grow past it if need be), not by the header's count alone
        let mut columns = Columns::new(&format, total.min(len).min(1 << 22) as usize);
        let batch_points = (BATCH_BYTES / u64::from(format.len()).max(1)).clamp(1, BATCH);
        let mut batch: PointData = PointDataBuilder::new().for_header(header).build();
        let mut done = 0u64;
        while done < total {
            let got = reader
                .fill_points(batch_points, &mut batch)
                .map_err(|e| malformed(name, Location::Record(done), &e))?;
            if got == 0 {
                return Err(IoError::malformed(
                    name,
                    Location::Record(done),
                    format!("the header declares {total} points, the data ends after {done}"),
                ));
            }
            columns.push(&batch);
            done += got;
        }
        Ok(columns.into_cloud())
    })
}

/// Rejects, before the decoder allocates anything from them, sizes in the header that the
/// file cannot hold: point records running past its end (uncompressed files) and extended
/// variable-length records longer than the file. Leaves `read` at its start.
fn check_sizes<R: Read + Seek>(read: &mut R, len: u64, name: &str) -> Result<(), IoError> {
    let raw = las::raw::Header::read_from(&mut *read).map_err(|e| malformed(name, Location::File, &e))?;
    let data_start = u64::from(raw.offset_to_point_data);
    if data_start > len {
        return Err(IoError::malformed(
            name,
            Location::File,
            format!("the point data starts at byte {data_start}, past the end of the file ({len} bytes)"),
        ));
    }
    let compressed = raw.point_data_record_format & 0xC0 != 0;
    let record_len = u64::from(raw.point_data_record_length);
    let legacy = u64::from(raw.number_of_point_records);
    let points = raw.large_file.map_or(legacy, |l| l.number_of_point_records.max(legacy));
    if !compressed && record_len > 0 {
        let complete = (len - data_start) / record_len;
        if complete < points {
            return Err(IoError::malformed(
                name,
                Location::Record(complete),
                format!(
                    "truncated: the header declares {points} points of {record_len} bytes from byte {data_start}, \
                     the file ({len} bytes) holds {complete}"
                ),
            ));
        }
    }
    if compressed {
        check_chunk_table(read, data_start, len, name)?;
    }
    if let Some(evlr) = raw.evlr.filter(|e| e.number_of_evlrs > 0) {
        // An extended record header is 60 bytes, its length a u64 at byte 20 of it.
        let start = evlr.start_of_first_evlr;
        let fits = start.checked_add(60).is_some_and(|end| end <= len) && {
            let length = bytes_at(read, SeekFrom::Start(start + 20)).map_err(|e| IoError::io(name, e))?;
            u64::from_le_bytes(length).checked_add(start + 60).is_some_and(|end| end <= len)
        };
        if !fits {
            return Err(IoError::malformed(
                name,
                Location::Byte(start),
                "the extended variable-length record runs past the end of the file",
            ));
        }
    }
    read.seek(SeekFrom::Start(0)).map_err(|e| IoError::io(name, e))?;
    Ok(())
}

/// A LAZ file's chunk table (found as the laz crate finds it: through the offset at the
/// start of the point data, or the file's last 8 bytes when the writer could not update
/// that) must lie inside the file and count no more chunks than the file has bytes.
fn check_chunk_table<R: Read + Seek>(read: &mut R, data_start: u64, len: u64, name: &str) -> Result<(), IoError> {
    let mut i64_at = |at: SeekFrom| -> Result<i64, IoError> {
        bytes_at(read, at).map(i64::from_le_bytes).map_err(|_| {
            IoError::malformed(name, Location::Byte(data_start), "truncated: the LAZ chunk table offset is missing")
        })
    };
    let mut offset = i64_at(SeekFrom::Start(data_start))?;
    if offset <= data_start as i64 {
        offset = i64_at(SeekFrom::End(-8))?;
        if offset <= data_start as i64 {
            return Ok(()); // No chunk table: the decoder says so itself.
        }
    }
    let table = offset as u64;
    let chunks = if table.checked_add(8).is_some_and(|end| end <= len) {
        let count = bytes_at(read, SeekFrom::Start(table + 4)).map_err(|e| IoError::io(name, e))?;
        Some(u64::from(u32::from_le_bytes(count)))
    } else {
        None
    };
    match chunks {
        Some(chunks) if chunks <= len => Ok(()),
        _ => Err(IoError::malformed(
            name,
            Location::Byte(table),
            "the LAZ chunk table lies past the end of the file or counts more chunks than it has bytes",
        )),
    }
}

fn malformed(name: &str, location: Location, error: &las::Error) -> IoError {
    IoError::malformed(name, location, format!("not a readable LAS/LAZ file: {error}"))
}

/// The cloud being assembled, one vector per attribute the point format has.
struct Columns {
    positions: Vec<[f64; 3]>,
    intensity: Vec<u16>,
    return_number: Vec<u8>,
    number_of_returns: Vec<u8>,
    classification: Vec<u8>,
    scan_angle: Vec<f32>,
    user_data: Vec<u8>,
    point_source_id: Vec<u16>,
    gps_time: Option<Vec<f64>>,
    rgb: Option<[Vec<u16>; 3]>,
    nir: Option<Vec<u16>>,
}

impl Columns {
    fn new(format: &las::point::Format, capacity: usize) -> Self {
        Self {
            positions: Vec::with_capacity(capacity),
            intensity: Vec::with_capacity(capacity),
            return_number: Vec::with_capacity(capacity),
            number_of_returns: Vec::with_capacity(capacity),
            classification: Vec::with_capacity(capacity),
            scan_angle: Vec::with_capacity(capacity),
            user_data: Vec::with_capacity(capacity),
            point_source_id: Vec::with_capacity(capacity),
            gps_time: format.has_gps_time.then(|| Vec::with_capacity(capacity)),
            rgb: format.has_color.then(|| std::array::from_fn(|_| Vec::with_capacity(capacity))),
            nir: format.has_nir.then(|| Vec::with_capacity(capacity)),
        }
    }

    fn push(&mut self, batch: &PointData) {
        self.positions
            .extend(batch.x().zip(batch.y()).zip(batch.z()).map(|((x, y), z)| [x, y, z]));
        self.intensity.extend(batch.intensity());
        self.return_number.extend(batch.return_number());
        self.number_of_returns.extend(batch.number_of_returns());
        self.classification.extend(batch.classification());
        self.scan_angle.extend(batch.scan_angle_degrees());
        self.user_data.extend(batch.user_data());
        self.point_source_id.extend(batch.point_source_id());
        if let (Some(out), Some(values)) = (&mut self.gps_time, batch.gps_time()) {
            out.extend(values);
        }
        if let (Some([r, g, b]), Some(values)) = (&mut self.rgb, batch.rgb()) {
            for (red, green, blue) in values {
                r.push(red);
                g.push(green);
                b.push(blue);
            }
        }
        if let (Some(out), Some(values)) = (&mut self.nir, batch.nir()) {
            out.extend(values);
        }
    }

    fn into_cloud(self) -> PointCloud {
        let mut extra = vec![
            VertexProperty::new("intensity", PropertyValues::U16(self.intensity)),
            VertexProperty::new("return_number", PropertyValues::U8(self.return_number)),
            VertexProperty::new("number_of_returns", PropertyValues::U8(self.number_of_returns)),
            VertexProperty::new("classification", PropertyValues::U8(self.classification)),
            VertexProperty::new("scan_angle", PropertyValues::F32(self.scan_angle)),
            VertexProperty::new("user_data", PropertyValues::U8(self.user_data)),
            VertexProperty::new("point_source_id", PropertyValues::U16(self.point_source_id)),
        ];
        if let Some(values) = self.gps_time {
            extra.push(VertexProperty::new("gps_time", PropertyValues::F64(values)));
        }
        if let Some([r, g, b]) = self.rgb {
            extra.push(VertexProperty::new("red", PropertyValues::U16(r)));
            extra.push(VertexProperty::new("green", PropertyValues::U16(g)));
            extra.push(VertexProperty::new("blue", PropertyValues::U16(b)));
        }
        if let Some(values) = self.nir {
            extra.push(VertexProperty::new("nir", PropertyValues::U16(values)));
        }
        PointCloud {
            positions: self.positions,
            normals: None,
            extra,
            precision: Precision::F64,
            sensors: None,
        }
    }
}
