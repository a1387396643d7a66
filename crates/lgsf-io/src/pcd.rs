//! PCL's PCD clouds (ascii, binary and binary_compressed), read with the `pcd-rs` crate.
//!
//! `x y z` become positions (f32 or f64 as stored), `normal_x normal_y normal_z` normals,
//! a packed `rgb` / `rgba` field (float or unsigned, PCL's layout) 8-bit `red` / `green` /
//! `blue` (and `alpha`), and every other field a vertex property of its own type (a field
//! with several values per point gives `name_0`, `name_1`, ...; 64-bit integers are kept as
//! doubles, which PLY can hold). Points whose x, y or z is NaN, PCL's marker for a pixel
//! without a return in an organized cloud, are left out. A `VIEWPOINT` other than PCL's
//! default (the identity) gives the sensor's position ([`Sensors`]).

use std::io::{BufRead, Read, Seek, SeekFrom};

use pcd_rs::{DataKind, DynReader, DynRecord, Field, PcdMeta, ValueKind, ViewPoint};

use crate::cloud::{PointCloud, Precision, PropertyValues, Sensors, VertexProperty};
use crate::error::{bytes_at, catch_decoder_panic, IoError, Location};

/// True when `head` starts like a PCD header: PCL's `# .PCD` comment or a `VERSION` line.
pub(crate) fn looks_like_pcd(head: &[u8]) -> bool {
    head.starts_with(b"# .PCD") || head.starts_with(b"VERSION ") || head.starts_with(b"VERSION\t")
}

/// Reads a PCD cloud of `len` bytes from `read` (no validation beyond the format).
pub(crate) fn read_pcd_cloud<R: BufRead + Seek>(mut read: R, len: u64, name: &str) -> Result<PointCloud, IoError> {
    catch_decoder_panic(name, move || {
        let meta = PcdMeta::from_reader(&mut read).map_err(|e| malformed(name, Location::File, &e))?;
        let data_start = read.stream_position().map_err(|e| IoError::io(name, e))?;
        let layout = Layout::of(&meta, name)?;
        check_sizes(&mut read, &meta, &layout, data_start, len, name)?;
        let header_lines = count_lines(&mut read, data_start, name)?;
        read.rewind().map_err(|e| IoError::io(name, e))?;
        let records = DynReader::from_reader(read).map_err(|e| malformed(name, Location::File, &e))?;
        let mut columns = Columns::new(&meta, &layout);
        for (k, record) in records.enumerate() {
            let record = record.map_err(|e| {
                let location = match meta.data {
                    DataKind::Ascii => Location::Line(header_lines + k + 1),
                    DataKind::Binary | DataKind::BinaryCompressed => Location::Record(k as u64),
                };
                malformed(name, location, &e)
            })?;
            columns.push(&record, &layout);
        }
        let mut cloud = columns.into_cloud(&layout);
        // PCL writes the identity when it knows no viewpoint: only another one says where
        // the sensor stood.
        if meta.viewpoint != ViewPoint::default() {
            let v = &meta.viewpoint;
            cloud.sensors = Some(Sensors::single([v.tx, v.ty, v.tz], cloud.len()));
        }
        Ok(cloud)
    })
}

/// The most values one point may declare (all fields' `COUNT`s together): each becomes a
/// column, so a header asking for billions would allocate them before any data is read.
const MAX_VALUES_PER_POINT: u64 = 4096;

/// Where the fields a cloud needs sit among a record's (non-padding) fields.
struct Layout {
    xyz: [usize; 3],
    normals: Option<[usize; 3]>,
    /// Index of the packed colour field and whether it carries alpha.
    color: Option<(usize, bool)>,
    /// Bytes per record, padding included.
    record_bytes: u64,
}

impl Layout {
    fn of(meta: &PcdMeta, name: &str) -> Result<Self, IoError> {
        let fields: Vec<_> = meta.field_defs.iter().filter(|f| !f.is_padding()).collect();
        // padding never becomes a column (its bytes are bounded by the size checks)
        let values: u64 = fields.iter().map(|f| f.count).fold(0, u64::saturating_add);
        if values > MAX_VALUES_PER_POINT {
            return Err(IoError::malformed(
                name,
                Location::File,
                format!("the PCD declares {values} values per point (COUNT); at most {MAX_VALUES_PER_POINT} are read"),
            ));
        }
        let scalar = |wanted: &str| {
            fields
                .iter()
                .position(|f| f.name == wanted && f.count == 1 && matches!(f.kind, ValueKind::F32 | ValueKind::F64))
        };
        let three = |names: [&str; 3]| -> Option<[usize; 3]> { Some([scalar(names[0])?, scalar(names[1])?, scalar(names[2])?]) };
        let xyz = three(["x", "y", "z"]).ok_or_else(|| {
            IoError::malformed(name, Location::File, "the PCD has no float x, y and z fields with one value each")
        })?;
        let color = fields.iter().position(|f| {
            (f.name == "rgb" || f.name == "rgba") && f.count == 1 && matches!(f.kind, ValueKind::F32 | ValueKind::U32)
        });
        let record_bytes = meta.field_defs.iter().try_fold(0u64, |sum, f| {
            (f.kind.byte_size() as u64).checked_mul(f.count).and_then(|b| sum.checked_add(b))
        });
        let record_bytes = record_bytes
            .ok_or_else(|| IoError::malformed(name, Location::File, "the PCD's field sizes overflow"))?;
        Ok(Self {
            xyz,
            normals: three(["normal_x", "normal_y", "normal_z"]),
            color: color.map(|i| (i, fields[i].name == "rgba")),
            record_bytes,
        })
    }
}

/// Rejects binary data shorter than the header's point count needs, and compressed data
/// whose declared sizes the file or the schema cannot hold, before the decoder allocates
/// from them.
fn check_sizes<R: Read + Seek>(
    read: &mut R,
    meta: &PcdMeta,
    layout: &Layout,
    data_start: u64,
    len: u64,
    name: &str,
) -> Result<(), IoError> {
    let needed = meta.num_points.checked_mul(layout.record_bytes);
    let available = len.saturating_sub(data_start);
    match meta.data {
        DataKind::Ascii => Ok(()),
        DataKind::Binary => match needed {
            Some(needed) if needed <= available => Ok(()),
            _ => {
                let complete = available / layout.record_bytes.max(1);
                Err(IoError::malformed(
                    name,
                    Location::Record(complete),
                    format!(
                        "truncated: the header declares {} points of {} bytes, the data holds {complete}",
                        meta.num_points, layout.record_bytes
                    ),
                ))
            }
        },
        DataKind::BinaryCompressed => {
            let size_at = |read: &mut R, at: u64| {
                bytes_at(read, SeekFrom::Start(at)).map(|b| u64::from(u32::from_le_bytes(b))).map_err(|_| {
                    IoError::malformed(name, Location::Byte(data_start), "truncated: the compressed data's sizes are missing")
                })
            };
            let compressed = size_at(read, data_start)?;
            let uncompressed = size_at(read, data_start + 4)?;
            if compressed > available - 8 {
                return Err(IoError::malformed(
                    name,
                    Location::Byte(len),
                    format!("truncated: {compressed} compressed bytes declared, {} present", available - 8),
                ));
            }
            if needed != Some(uncompressed) {
                return Err(IoError::malformed(
                    name,
                    Location::Byte(data_start + 4),
                    format!(
                        "the compressed data unpacks to {uncompressed} bytes, {} points of {} bytes need {}",
                        meta.num_points,
                        layout.record_bytes,
                        needed.map_or_else(|| "more".to_owned(), |n| n.to_string())
                    ),
                ));
            }
            Ok(())
        }
    }
}

/// The number of lines in the first `end` bytes (the header), for ascii error locations.
fn count_lines<R: Read + Seek>(read: &mut R, end: u64, name: &str) -> Result<usize, IoError> {
    read.rewind().map_err(|e| IoError::io(name, e))?;
    let mut header = Vec::new();
    read.take(end).read_to_end(&mut header).map_err(|e| IoError::io(name, e))?;
    Ok(header.iter().filter(|&&b| b == b'\n').count())
}

fn malformed(name: &str, location: Location, error: &pcd_rs::Error) -> IoError {
    IoError::malformed(name, location, format!("not a readable PCD file: {error}"))
}

/// The cloud being assembled.
struct Columns {
    positions: Vec<[f64; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    rgba: Option<[Vec<u8>; 4]>,
    /// One column per remaining (field index, value index) pair.
    extra: Vec<(usize, usize, VertexProperty)>,
    precision: Precision,
}

impl Columns {
    fn new(meta: &PcdMeta, layout: &Layout) -> Self {
        let fields: Vec<_> = meta.field_defs.iter().filter(|f| !f.is_padding()).collect();
        let taken = |i: usize| {
            layout.xyz.contains(&i)
                || layout.normals.is_some_and(|n| n.contains(&i))
                || layout.color.is_some_and(|(c, _)| c == i)
        };
        let mut extra = Vec::new();
        for (i, field) in fields.iter().enumerate().filter(|(i, _)| !taken(*i)) {
            for j in 0..field.count as usize {
                let name = if field.count == 1 { field.name.clone() } else { format!("{}_{j}", field.name) };
                extra.push((i, j, VertexProperty { name, values: empty_values(field.kind) }));
            }
        }
        Self {
            positions: Vec::new(),
            normals: layout.normals.map(|_| Vec::new()),
            rgba: layout.color.map(|_| Default::default()),
            extra,
            precision: if fields[layout.xyz[0]].kind == ValueKind::F64 { Precision::F64 } else { Precision::F32 },
        }
    }

    fn push(&mut self, record: &DynRecord, layout: &Layout) {
        let fields = &record.0;
        let p = layout.xyz.map(|i| first_f64(&fields[i]));
        if p.iter().any(|c| c.is_nan()) {
            return;
        }
        self.positions.push(p);
        if let (Some(out), Some(idx)) = (&mut self.normals, layout.normals) {
            out.push(idx.map(|i| first_f64(&fields[i]) as f32));
        }
        if let (Some(out), Some((i, _))) = (&mut self.rgba, layout.color) {
            let packed = match &fields[i] {
                Field::F32(v) => v[0].to_bits(),
                Field::U32(v) => v[0],
                _ => 0,
            };
            for (k, channel) in out.iter_mut().enumerate() {
                // PCL packs 0xAARRGGBB: red in bits 16-23, green 8-15, blue 0-7, alpha 24-31.
                let shift = [16, 8, 0, 24][k];
                channel.push((packed >> shift) as u8);
            }
        }
        for (i, j, property) in &mut self.extra {
            push_value(&mut property.values, &fields[*i], *j);
        }
    }

    fn into_cloud(self, layout: &Layout) -> PointCloud {
        let mut extra: Vec<VertexProperty> = Vec::new();
        if let Some([r, g, b, a]) = self.rgba {
            for (name, values) in [("red", r), ("green", g), ("blue", b)] {
                extra.push(VertexProperty::new(name, PropertyValues::U8(values)));
            }
            if layout.color.is_some_and(|(_, alpha)| alpha) {
                extra.push(VertexProperty::new("alpha", PropertyValues::U8(a)));
            }
        }
        extra.extend(self.extra.into_iter().map(|(_, _, p)| p));
        PointCloud { positions: self.positions, normals: self.normals, extra, precision: self.precision, sensors: None }
    }
}

/// The first value of a float field (the layout only picks float fields with one value).
fn first_f64(field: &Field) -> f64 {
    match field {
        Field::F32(v) => f64::from(v[0]),
        Field::F64(v) => v[0],
        _ => f64::NAN,
    }
}

fn empty_values(kind: ValueKind) -> PropertyValues {
    match kind {
        ValueKind::I8 => PropertyValues::I8(Vec::new()),
        ValueKind::U8 => PropertyValues::U8(Vec::new()),
        ValueKind::I16 => PropertyValues::I16(Vec::new()),
        ValueKind::U16 => PropertyValues::U16(Vec::new()),
        ValueKind::I32 => PropertyValues::I32(Vec::new()),
        ValueKind::U32 => PropertyValues::U32(Vec::new()),
        ValueKind::F32 => PropertyValues::F32(Vec::new()),
        ValueKind::F64 | ValueKind::I64 | ValueKind::U64 => PropertyValues::F64(Vec::new()),
    }
}

/// Appends value `j` of `field` to `out`, whose type [`empty_values`] chose for the field.
fn push_value(out: &mut PropertyValues, field: &Field, j: usize) {
    match (out, field) {
        (PropertyValues::I8(o), Field::I8(v)) => o.push(v[j]),
        (PropertyValues::U8(o), Field::U8(v)) => o.push(v[j]),
        (PropertyValues::I16(o), Field::I16(v)) => o.push(v[j]),
        (PropertyValues::U16(o), Field::U16(v)) => o.push(v[j]),
        (PropertyValues::I32(o), Field::I32(v)) => o.push(v[j]),
        (PropertyValues::U32(o), Field::U32(v)) => o.push(v[j]),
        (PropertyValues::F32(o), Field::F32(v)) => o.push(v[j]),
        (PropertyValues::F64(o), Field::F64(v)) => o.push(v[j]),
        (PropertyValues::F64(o), Field::I64(v)) => o.push(v[j] as f64),
        (PropertyValues::F64(o), Field::U64(v)) => o.push(v[j] as f64),
        _ => unreachable!("columns are typed from the same schema as the records"),
    }
}
