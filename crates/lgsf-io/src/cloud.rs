//! In-memory point clouds and triangle meshes, independent of any file format.

/// A point cloud as read from a file: positions in the file's own coordinates and order,
/// optional normals, and every other per-vertex property kept so it can be written back.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Point positions, in input order and input coordinates (doubles keep double input exact).
    pub positions: Vec<[f64; 3]>,
    /// Per-point normals (`nx ny nz`), when the file carried them or a fit produced them.
    pub normals: Option<Vec<[f32; 3]>>,
    /// Other vertex properties (colors, intensity, ...), in file order, one value per point.
    pub extra: Vec<VertexProperty>,
    /// Scalar type the positions came in; writers use it so double input stays double.
    pub precision: Precision,
    /// Where the scanner stood, when the file says (E57 scan poses, a PCD `VIEWPOINT`).
    pub sensors: Option<Sensors>,
}

/// The positions a cloud was scanned from, in the cloud's coordinates, and which of them saw
/// each point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sensors {
    /// Sensor positions (one per scan).
    pub origins: Vec<[f64; 3]>,
    /// Per point, the index into `origins` of the sensor that recorded it.
    pub of_point: Vec<u32>,
}

impl Sensors {
    /// One sensor that recorded all `n` points.
    pub fn single(origin: [f64; 3], n: usize) -> Self {
        Self { origins: vec![origin], of_point: vec![0; n] }
    }

    /// The sensor position that recorded point `i`.
    pub fn origin_of(&self, i: usize) -> [f64; 3] {
        self.origins[self.of_point[i] as usize]
    }
}

/// Scalar type of stored positions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Precision {
    /// 32-bit floats (`float`).
    #[default]
    F32,
    /// 64-bit floats (`double`).
    F64,
}

impl PointCloud {
    /// A cloud with positions only.
    pub fn from_positions(positions: Vec<[f64; 3]>) -> Self {
        Self {
            positions,
            ..Self::default()
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True when the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The points whose `keep` entry is true (one per point), with their normals and
    /// properties, in order.
    pub fn select(&self, keep: &[bool]) -> PointCloud {
        assert_eq!(keep.len(), self.len(), "one keep flag per point");
        PointCloud {
            positions: kept(&self.positions, keep),
            normals: self.normals.as_ref().map(|n| kept(n, keep)),
            extra: self
                .extra
                .iter()
                .map(|p| VertexProperty { name: p.name.clone(), values: p.values.select(keep) })
                .collect(),
            precision: self.precision,
            sensors: self.sensors.as_ref().map(|s| Sensors { origins: s.origins.clone(), of_point: kept(&s.of_point, keep) }),
        }
    }
}

/// The values whose `keep` entry is true.
fn kept<T: Copy>(values: &[T], keep: &[bool]) -> Vec<T> {
    values.iter().zip(keep).filter(|(_, &k)| k).map(|(v, _)| *v).collect()
}

/// One named per-vertex property that is neither a position nor a normal.
#[derive(Debug, Clone, PartialEq)]
pub struct VertexProperty {
    /// The property name as it appeared in the file (`red`, `intensity`, ...).
    pub name: String,
    /// One value per point, in the file's scalar type.
    pub values: PropertyValues,
}

impl VertexProperty {
    /// A property named `name` with `values`.
    pub fn new(name: &str, values: PropertyValues) -> Self {
        Self { name: name.to_owned(), values }
    }
}

/// Typed storage for one vertex property; the variant is the PLY scalar type.
#[derive(Debug, Clone, PartialEq)]
pub enum PropertyValues {
    /// `char` / `int8`
    I8(Vec<i8>),
    /// `uchar` / `uint8`
    U8(Vec<u8>),
    /// `short` / `int16`
    I16(Vec<i16>),
    /// `ushort` / `uint16`
    U16(Vec<u16>),
    /// `int` / `int32`
    I32(Vec<i32>),
    /// `uint` / `uint32`
    U32(Vec<u32>),
    /// `float` / `float32`
    F32(Vec<f32>),
    /// `double` / `float64`
    F64(Vec<f64>),
}

/// A triangle mesh: vertex positions and counter-clockwise (outward, seen from outside) faces.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as indices into `vertices`, wound counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
}

impl PropertyValues {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            PropertyValues::I8(v) => v.len(),
            PropertyValues::U8(v) => v.len(),
            PropertyValues::I16(v) => v.len(),
            PropertyValues::U16(v) => v.len(),
            PropertyValues::I32(v) => v.len(),
            PropertyValues::U32(v) => v.len(),
            PropertyValues::F32(v) => v.len(),
            PropertyValues::F64(v) => v.len(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values whose `keep` entry is true, in the same type.
    pub fn select(&self, keep: &[bool]) -> PropertyValues {
        match self {
            PropertyValues::I8(v) => PropertyValues::I8(kept(v, keep)),
            PropertyValues::U8(v) => PropertyValues::U8(kept(v, keep)),
            PropertyValues::I16(v) => PropertyValues::I16(kept(v, keep)),
            PropertyValues::U16(v) => PropertyValues::U16(kept(v, keep)),
            PropertyValues::I32(v) => PropertyValues::I32(kept(v, keep)),
            PropertyValues::U32(v) => PropertyValues::U32(kept(v, keep)),
            PropertyValues::F32(v) => PropertyValues::F32(kept(v, keep)),
            PropertyValues::F64(v) => PropertyValues::F64(kept(v, keep)),
        }
    }

    /// Value `i` converted to `f64` (exact for every type).
    pub fn get_f64(&self, i: usize) -> Option<f64> {
        Some(match self {
            PropertyValues::I8(v) => (*v.get(i)?).into(),
            PropertyValues::U8(v) => (*v.get(i)?).into(),
            PropertyValues::I16(v) => (*v.get(i)?).into(),
            PropertyValues::U16(v) => (*v.get(i)?).into(),
            PropertyValues::I32(v) => (*v.get(i)?).into(),
            PropertyValues::U32(v) => (*v.get(i)?).into(),
            PropertyValues::F32(v) => (*v.get(i)?).into(),
            PropertyValues::F64(v) => *v.get(i)?,
        })
    }
}
