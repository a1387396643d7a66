//! PLY 1.0 (ascii, binary little and big endian): point-cloud and mesh reading and writing.
//!
//! Files are read into memory whole and parsed from the byte slice. ASCII bodies are read
//! one element per line (blank lines skipped), so errors name the line; binary errors name
//! the byte offset from the start of the file. Element indices in messages are 0-based.

use std::fmt;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::cloud::{PointCloud, Precision, PropertyValues, TriangleMesh, VertexProperty};
use crate::error::{display_name, read_file, IoError, Location};

/// Body encoding of a PLY file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlyEncoding {
    /// `format ascii 1.0`: text, one element per line.
    Ascii,
    /// `format binary_little_endian 1.0`.
    BinaryLittleEndian,
    /// `format binary_big_endian 1.0`.
    BinaryBigEndian,
}

impl PlyEncoding {
    fn header_name(self) -> &'static str {
        match self {
            PlyEncoding::Ascii => "ascii",
            PlyEncoding::BinaryLittleEndian => "binary_little_endian",
            PlyEncoding::BinaryBigEndian => "binary_big_endian",
        }
    }
}

// ---------------------------------------------------------------------------------------
// Header
// ---------------------------------------------------------------------------------------

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn from_name(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    /// The classic PLY name, which every reader accepts.
    fn name(self) -> &'static str {
        match self {
            Scalar::I8 => "char",
            Scalar::U8 => "uchar",
            Scalar::I16 => "short",
            Scalar::U16 => "ushort",
            Scalar::I32 => "int",
            Scalar::U32 => "uint",
            Scalar::F32 => "float",
            Scalar::F64 => "double",
        }
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Scalar::F32 | Scalar::F64)
    }

    fn of_values(values: &PropertyValues) -> Self {
        match values {
            PropertyValues::I8(_) => Scalar::I8,
            PropertyValues::U8(_) => Scalar::U8,
            PropertyValues::I16(_) => Scalar::I16,
            PropertyValues::U16(_) => Scalar::U16,
            PropertyValues::I32(_) => Scalar::I32,
            PropertyValues::U32(_) => Scalar::U32,
            PropertyValues::F32(_) => Scalar::F32,
            PropertyValues::F64(_) => Scalar::F64,
        }
    }

    fn empty_values(self, capacity: usize) -> PropertyValues {
        match self {
            Scalar::I8 => PropertyValues::I8(Vec::with_capacity(capacity)),
            Scalar::U8 => PropertyValues::U8(Vec::with_capacity(capacity)),
            Scalar::I16 => PropertyValues::I16(Vec::with_capacity(capacity)),
            Scalar::U16 => PropertyValues::U16(Vec::with_capacity(capacity)),
            Scalar::I32 => PropertyValues::I32(Vec::with_capacity(capacity)),
            Scalar::U32 => PropertyValues::U32(Vec::with_capacity(capacity)),
            Scalar::F32 => PropertyValues::F32(Vec::with_capacity(capacity)),
            Scalar::F64 => PropertyValues::F64(Vec::with_capacity(capacity)),
        }
    }
}

impl fmt::Display for Scalar {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One decoded scalar, in its file type.
#[derive(Debug, Clone, Copy)]
enum Val {
    I8(i8),
    U8(u8),
    I16(i16),
    U16(u16),
    I32(i32),
    U32(u32),
    F32(f32),
    F64(f64),
}

impl Val {
    fn f64(self) -> f64 {
        match self {
            Val::I8(v) => v.into(),
            Val::U8(v) => v.into(),
            Val::I16(v) => v.into(),
            Val::U16(v) => v.into(),
            Val::I32(v) => v.into(),
            Val::U32(v) => v.into(),
            Val::F32(v) => v.into(),
            Val::F64(v) => v,
        }
    }

    fn f32(self) -> f32 {
        match self {
            Val::F32(v) => v,
            other => other.f64() as f32,
        }
    }

    /// The value as a non-negative integer; `None` for negative or floating values.
    fn index(self) -> Option<u64> {
        match self {
            Val::I8(v) => u64::try_from(v).ok(),
            Val::U8(v) => Some(v.into()),
            Val::I16(v) => u64::try_from(v).ok(),
            Val::U16(v) => Some(v.into()),
            Val::I32(v) => u64::try_from(v).ok(),
            Val::U32(v) => Some(v.into()),
            Val::F32(_) | Val::F64(_) => None,
        }
    }

    fn push_to(self, values: &mut PropertyValues) {
        match (values, self) {
            (PropertyValues::I8(v), Val::I8(x)) => v.push(x),
            (PropertyValues::U8(v), Val::U8(x)) => v.push(x),
            (PropertyValues::I16(v), Val::I16(x)) => v.push(x),
            (PropertyValues::U16(v), Val::U16(x)) => v.push(x),
            (PropertyValues::I32(v), Val::I32(x)) => v.push(x),
            (PropertyValues::U32(v), Val::U32(x)) => v.push(x),
            (PropertyValues::F32(v), Val::F32(x)) => v.push(x),
            (PropertyValues::F64(v), Val::F64(x)) => v.push(x),
            _ => unreachable!("property storage is created from the property's own type"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PropType {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    ty: PropType,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
    /// 1-based header line of the `element` line.
    line: usize,
}

impl Element {
    /// Bytes per binary row when every property is a scalar.
    fn stride(&self) -> Option<usize> {
        self.props
            .iter()
            .map(|p| match p.ty {
                PropType::Scalar(s) => Some(s.size()),
                PropType::List { .. } => None,
            })
            .sum()
    }

    /// The smallest number of bytes a binary row can take (lists may be empty).
    fn min_row_size(&self) -> usize {
        self.props
            .iter()
            .map(|p| match p.ty {
                PropType::Scalar(s) => s.size(),
                PropType::List { count, .. } => count.size(),
            })
            .sum()
    }

    fn scalar_property(&self, name: &str) -> Option<(usize, Scalar)> {
        self.props.iter().enumerate().find_map(|(i, p)| match p.ty {
            PropType::Scalar(s) if p.name == name => Some((i, s)),
            _ => None,
        })
    }
}

#[derive(Debug)]
struct Header {
    encoding: PlyEncoding,
    elements: Vec<Element>,
    /// Byte offset of the first body byte.
    body_start: usize,
    /// Number of header lines (the body's first line is `lines + 1`).
    lines: usize,
}

impl Header {
    fn element(&self, name: &str) -> Option<usize> {
        self.elements.iter().position(|e| e.name == name)
    }
}

fn parse_header(data: &[u8], name: &str) -> Result<Header, IoError> {
    let err = |line: usize, msg: String| IoError::malformed(name, Location::Line(line), msg);
    if data.is_empty() {
        return Err(IoError::malformed(name, Location::File, "file is empty"));
    }
    let mut pos = 0;
    let mut line_no = 0;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= data.len() {
            return Err(err(
                line_no,
                "file ends inside the PLY header (no end_header line)".into(),
            ));
        }
        let (raw, next) = match data[pos..].iter().position(|&b| b == b'\n') {
            Some(i) => (&data[pos..pos + i], pos + i + 1),
            None => (&data[pos..], data.len()),
        };
        pos = next;
        line_no += 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        if line_no == 1 {
            if raw.trim_ascii_end() != b"ply" {
                return Err(err(
                    1,
                    "not a PLY file (the first line is not \"ply\")".into(),
                ));
            }
            continue;
        }
        let Ok(line) = std::str::from_utf8(raw) else {
            return Err(err(line_no, "PLY header line is not text".into()));
        };
        let mut tokens = line.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        let rest: Vec<&str> = tokens.collect();
        match keyword {
            "comment" | "obj_info" => {}
            "format" => {
                if encoding.is_some() {
                    return Err(err(line_no, "second format line".into()));
                }
                let [enc, version] = rest[..] else {
                    return Err(err(line_no, format!("bad format line \"{line}\"")));
                };
                encoding = Some(match enc {
                    "ascii" => PlyEncoding::Ascii,
                    "binary_little_endian" => PlyEncoding::BinaryLittleEndian,
                    "binary_big_endian" => PlyEncoding::BinaryBigEndian,
                    other => return Err(err(line_no, format!("unknown PLY format \"{other}\""))),
                });
                if version != "1.0" && version != "1" {
                    return Err(err(
                        line_no,
                        format!("unsupported PLY version \"{version}\""),
                    ));
                }
            }
            "element" => {
                let [elem_name, count] = rest[..] else {
                    return Err(err(line_no, format!("bad element line \"{line}\"")));
                };
                let Ok(count) = count.parse::<usize>() else {
                    return Err(err(line_no, format!("bad element count \"{count}\"")));
                };
                if elements.iter().any(|e| e.name == elem_name) {
                    return Err(err(line_no, format!("second \"{elem_name}\" element")));
                }
                elements.push(Element {
                    name: elem_name.to_owned(),
                    count,
                    props: Vec::new(),
                    line: line_no,
                });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(err(line_no, "property line before any element line".into()));
                };
                let scalar = |s: &str| {
                    Scalar::from_name(s)
                        .ok_or_else(|| err(line_no, format!("unknown property type \"{s}\"")))
                };
                let (prop_name, ty) = match rest[..] {
                    ["list", count, item, prop_name] => {
                        let count = scalar(count)?;
                        if count.is_float() {
                            return Err(err(
                                line_no,
                                format!("list count type \"{count}\" is not an integer type"),
                            ));
                        }
                        (
                            prop_name,
                            PropType::List {
                                count,
                                item: scalar(item)?,
                            },
                        )
                    }
                    [ty, prop_name] if ty != "list" => (prop_name, PropType::Scalar(scalar(ty)?)),
                    _ => return Err(err(line_no, format!("bad property line \"{line}\""))),
                };
                if element.props.iter().any(|p| p.name == prop_name) {
                    return Err(err(
                        line_no,
                        format!(
                            "element \"{}\" has a second \"{prop_name}\" property",
                            element.name
                        ),
                    ));
                }
                element.props.push(Property {
                    name: prop_name.to_owned(),
                    ty,
                });
            }
            "end_header" => {
                if !rest.is_empty() {
                    return Err(err(line_no, format!("bad end_header line \"{line}\"")));
                }
                break;
            }
            other => {
                return Err(err(
                    line_no,
                    format!("unexpected PLY header line starting with \"{other}\""),
                ))
            }
        }
    }
    let Some(encoding) = encoding else {
        return Err(err(line_no, "PLY header has no format line".into()));
    };
    for e in &elements {
        if e.count > 0 && e.props.is_empty() {
            return Err(err(
                e.line,
                format!("element \"{}\" has no properties", e.name),
            ));
        }
    }
    Ok(Header {
        encoding,
        elements,
        body_start: pos,
        lines: line_no,
    })
}

// ---------------------------------------------------------------------------------------
// Bodies
// ---------------------------------------------------------------------------------------

/// The element being read, for error messages.
struct RowCtx {
    elem: String,
    count: usize,
    index: usize,
    /// Number of values per ASCII row when the element has no lists.
    fixed: Option<usize>,
    stride: Option<usize>,
    min_row: usize,
}

impl RowCtx {
    fn new() -> Self {
        RowCtx {
            elem: String::new(),
            count: 0,
            index: 0,
            fixed: None,
            stride: None,
            min_row: 0,
        }
    }

    fn set(&mut self, e: &Element) {
        self.elem.clone_from(&e.name);
        self.count = e.count;
        self.index = 0;
        self.stride = e.stride();
        self.fixed = self.stride.map(|_| e.props.len());
        self.min_row = e.min_row_size();
    }

    /// An error about the current row (`vertex 12: ...`), found at `location` of file `name`.
    fn row_error(&self, name: &str, location: Location, message: &str) -> IoError {
        IoError::malformed(
            name,
            location,
            format!("{} {}: {message}", self.elem, self.index),
        )
    }
}

/// A cursor over an element body, ASCII or binary.
trait Body {
    /// Prepares to read `e` (checks, for binary, that the file can hold it).
    fn start_element(&mut self, e: &Element) -> Result<(), IoError>;
    /// A safe `Vec` capacity for the element's rows.
    fn capacity(&self) -> usize;
    fn begin_row(&mut self, index: usize) -> Result<(), IoError>;
    fn scalar(&mut self, ty: Scalar) -> Result<Val, IoError>;
    fn end_row(&mut self) -> Result<(), IoError>;
    /// Called after the file's last element: rejects data the header does not account for.
    fn finish(&mut self) -> Result<(), IoError>;
    /// An error located at the current row.
    fn error(&self, message: &str) -> IoError;

    fn list_len(&mut self, ty: Scalar) -> Result<usize, IoError> {
        let v = self.scalar(ty)?;
        match v.index().and_then(|n| usize::try_from(n).ok()) {
            Some(n) => Ok(n),
            None => Err(self.error(&format!("invalid list length {}", v.f64()))),
        }
    }

    fn skip_scalars(&mut self, ty: Scalar, n: usize) -> Result<(), IoError> {
        for _ in 0..n {
            self.scalar(ty)?;
        }
        Ok(())
    }

    fn skip_property(&mut self, ty: PropType) -> Result<(), IoError> {
        match ty {
            PropType::Scalar(s) => self.scalar(s).map(drop),
            PropType::List { count, item } => {
                let n = self.list_len(count)?;
                self.skip_scalars(item, n)
            }
        }
    }

    fn skip_element(&mut self, e: &Element) -> Result<(), IoError> {
        self.start_element(e)?;
        if e.props.is_empty() {
            return Ok(());
        }
        for i in 0..e.count {
            self.begin_row(i)?;
            for p in &e.props {
                self.skip_property(p.ty)?;
            }
            self.end_row()?;
        }
        Ok(())
    }
}

struct AsciiBody<'a> {
    name: &'a str,
    data: &'a [u8],
    pos: usize,
    /// Line number of the current row (1-based, counting header lines).
    line: usize,
    tokens: Vec<&'a str>,
    next: usize,
    ctx: RowCtx,
}

impl<'a> AsciiBody<'a> {
    fn new(data: &'a [u8], header: &Header, name: &'a str) -> Self {
        AsciiBody {
            name,
            data,
            pos: header.body_start,
            line: header.lines,
            tokens: Vec::new(),
            next: 0,
            ctx: RowCtx::new(),
        }
    }

    /// The next non-blank line, tokenized into `self.tokens`; false at the end of the file.
    fn next_line(&mut self) -> Result<bool, IoError> {
        while self.pos < self.data.len() {
            let rest = &self.data[self.pos..];
            let (raw, advance) = match rest.iter().position(|&b| b == b'\n') {
                Some(i) => (&rest[..i], i + 1),
                None => (rest, rest.len()),
            };
            self.pos += advance;
            self.line += 1;
            let Ok(text) = std::str::from_utf8(raw) else {
                return Err(IoError::malformed(
                    self.name,
                    Location::Line(self.line),
                    "line is not text",
                ));
            };
            self.tokens.clear();
            self.tokens.extend(text.split_ascii_whitespace());
            self.next = 0;
            if !self.tokens.is_empty() {
                return Ok(true);
            }
        }
        Ok(false)
    }

    fn wrong_count(&self) -> IoError {
        match self.ctx.fixed {
            Some(n) => self.error(&format!("expected {n} values, found {}", self.tokens.len())),
            None => self.error(&format!(
                "{} values do not match the element's properties",
                self.tokens.len()
            )),
        }
    }
}

fn parse_ascii(tok: &str, ty: Scalar) -> Option<Val> {
    match ty {
        Scalar::F32 => tok.parse().ok().map(Val::F32),
        Scalar::F64 => tok.parse().ok().map(Val::F64),
        _ => {
            let v: i64 = tok.parse().ok()?;
            match ty {
                Scalar::I8 => v.try_into().ok().map(Val::I8),
                Scalar::U8 => v.try_into().ok().map(Val::U8),
                Scalar::I16 => v.try_into().ok().map(Val::I16),
                Scalar::U16 => v.try_into().ok().map(Val::U16),
                Scalar::I32 => v.try_into().ok().map(Val::I32),
                Scalar::U32 => v.try_into().ok().map(Val::U32),
                Scalar::F32 | Scalar::F64 => None,
            }
        }
    }
}

impl Body for AsciiBody<'_> {
    fn start_element(&mut self, e: &Element) -> Result<(), IoError> {
        self.ctx.set(e);
        Ok(())
    }

    fn capacity(&self) -> usize {
        // Every ASCII row takes at least two bytes ("0\n").
        self.ctx.count.min((self.data.len() - self.pos) / 2 + 1)
    }

    fn begin_row(&mut self, index: usize) -> Result<(), IoError> {
        self.ctx.index = index;
        if self.next_line()? {
            Ok(())
        } else {
            Err(IoError::malformed(
                self.name,
                Location::Line(self.line),
                format!(
                    "file ends after {index} of {} {} elements (the header declares more than the file has)",
                    self.ctx.count, self.ctx.elem
                ),
            ))
        }
    }

    fn scalar(&mut self, ty: Scalar) -> Result<Val, IoError> {
        let Some(&tok) = self.tokens.get(self.next) else {
            return Err(match self.ctx.fixed {
                Some(_) => self.wrong_count(),
                None => self.error(&format!("too few values (found {})", self.tokens.len())),
            });
        };
        self.next += 1;
        parse_ascii(tok, ty).ok_or_else(|| self.error(&format!("\"{tok}\" is not a valid {ty}")))
    }

    fn end_row(&mut self) -> Result<(), IoError> {
        if self.next == self.tokens.len() {
            Ok(())
        } else if self.ctx.fixed.is_some() {
            Err(self.wrong_count())
        } else {
            Err(self.error(&format!(
                "expected {} values, found {}",
                self.next,
                self.tokens.len()
            )))
        }
    }

    fn finish(&mut self) -> Result<(), IoError> {
        if self.next_line()? {
            Err(IoError::malformed(
                self.name,
                Location::Line(self.line),
                format!(
                    "more data than the header declares (it ends after {} {} elements)",
                    self.ctx.count, self.ctx.elem
                ),
            ))
        } else {
            Ok(())
        }
    }

    fn error(&self, message: &str) -> IoError {
        self.ctx
            .row_error(self.name, Location::Line(self.line), message)
    }
}

struct BinaryBody<'a, const BIG: bool> {
    name: &'a str,
    data: &'a [u8],
    pos: usize,
    row_start: usize,
    ctx: RowCtx,
}

impl<'a, const BIG: bool> BinaryBody<'a, BIG> {
    fn new(data: &'a [u8], header: &Header, name: &'a str) -> Self {
        BinaryBody {
            name,
            data,
            pos: header.body_start,
            row_start: header.body_start,
            ctx: RowCtx::new(),
        }
    }

    fn truncated(&self, inside: bool) -> IoError {
        IoError::malformed(
            self.name,
            Location::Byte(self.data.len() as u64),
            format!(
                "file ends {} {} {} of {} (truncated binary PLY)",
                if inside { "inside" } else { "before" },
                self.ctx.elem,
                self.ctx.index,
                self.ctx.count
            ),
        )
    }

    #[inline]
    fn take<const N: usize>(&mut self) -> Result<[u8; N], IoError> {
        match self.data.get(self.pos..self.pos + N) {
            Some(bytes) => {
                self.pos += N;
                Ok(bytes.try_into().expect("slice of length N"))
            }
            None => Err(self.truncated(self.pos > self.row_start)),
        }
    }
}

macro_rules! decode {
    ($self:ident, $t:ty, $n:literal) => {{
        let b = $self.take::<$n>()?;
        if BIG {
            <$t>::from_be_bytes(b)
        } else {
            <$t>::from_le_bytes(b)
        }
    }};
}

impl<const BIG: bool> Body for BinaryBody<'_, BIG> {
    fn start_element(&mut self, e: &Element) -> Result<(), IoError> {
        self.ctx.set(e);
        self.row_start = self.pos;
        let remaining = self.data.len() - self.pos;
        if let Some(stride) = self.ctx.stride.filter(|&s| s > 0) {
            if e.count
                .checked_mul(stride)
                .is_none_or(|need| need > remaining)
            {
                self.ctx.index = remaining / stride;
                return Err(self.truncated(remaining % stride != 0));
            }
        }
        Ok(())
    }

    fn capacity(&self) -> usize {
        let remaining = self.data.len() - self.pos;
        self.ctx.count.min(remaining / self.ctx.min_row.max(1))
    }

    #[inline]
    fn begin_row(&mut self, index: usize) -> Result<(), IoError> {
        self.ctx.index = index;
        self.row_start = self.pos;
        Ok(())
    }

    #[inline]
    fn scalar(&mut self, ty: Scalar) -> Result<Val, IoError> {
        Ok(match ty {
            Scalar::I8 => Val::I8(i8::from_ne_bytes(self.take::<1>()?)),
            Scalar::U8 => Val::U8(self.take::<1>()?[0]),
            Scalar::I16 => Val::I16(decode!(self, i16, 2)),
            Scalar::U16 => Val::U16(decode!(self, u16, 2)),
            Scalar::I32 => Val::I32(decode!(self, i32, 4)),
            Scalar::U32 => Val::U32(decode!(self, u32, 4)),
            Scalar::F32 => Val::F32(decode!(self, f32, 4)),
            Scalar::F64 => Val::F64(decode!(self, f64, 8)),
        })
    }

    #[inline]
    fn end_row(&mut self) -> Result<(), IoError> {
        Ok(())
    }

    fn finish(&mut self) -> Result<(), IoError> {
        let trailing = self.data.len() - self.pos;
        // Less than one row may be padding; a whole row or more means the counts are wrong.
        if trailing > 0 && trailing >= self.ctx.min_row.max(1) {
            Err(IoError::malformed(
                self.name,
                Location::Byte(self.pos as u64),
                format!(
                    "{trailing} bytes after the last element (the header's element counts do not match the body; it declares {} {} elements)",
                    self.ctx.count, self.ctx.elem
                ),
            ))
        } else {
            Ok(())
        }
    }

    fn error(&self, message: &str) -> IoError {
        self.ctx
            .row_error(self.name, Location::Byte(self.row_start as u64), message)
    }

    fn skip_scalars(&mut self, ty: Scalar, n: usize) -> Result<(), IoError> {
        let need = n.saturating_mul(ty.size());
        if self.data.len() - self.pos < need {
            return Err(self.truncated(true));
        }
        self.pos += need;
        Ok(())
    }

    fn skip_element(&mut self, e: &Element) -> Result<(), IoError> {
        self.start_element(e)?;
        match e.stride() {
            // start_element checked that the rows fit.
            Some(stride) => {
                self.pos += stride * e.count;
                Ok(())
            }
            None => {
                for i in 0..e.count {
                    self.begin_row(i)?;
                    for p in &e.props {
                        self.skip_property(p.ty)?;
                    }
                }
                Ok(())
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Point clouds
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
enum Target {
    Pos(usize),
    Normal(usize),
    Extra(usize),
    Skip,
}

/// Evaluates `$read` with `$body` bound to a `&mut` body cursor of `$header`'s encoding. A
/// macro rather than a function taking a closure, so that each encoding's reader is
/// monomorphized (no dynamic dispatch per scalar).
macro_rules! with_body {
    ($data:expr, $header:expr, $name:expr, $body:ident => $read:expr) => {
        match $header.encoding {
            PlyEncoding::Ascii => {
                let $body = &mut AsciiBody::new($data, $header, $name);
                $read
            }
            PlyEncoding::BinaryLittleEndian => {
                let $body = &mut BinaryBody::<false>::new($data, $header, $name);
                $read
            }
            PlyEncoding::BinaryBigEndian => {
                let $body = &mut BinaryBody::<true>::new($data, $header, $name);
                $read
            }
        }
    };
}

/// Index of the `vertex` element, which clouds and meshes both need.
fn vertex_element(header: &Header, name: &str) -> Result<usize, IoError> {
    header
        .element("vertex")
        .ok_or_else(|| IoError::malformed(name, Location::File, "PLY file has no vertex element"))
}

/// Parses a PLY point cloud from bytes (no validation beyond the format itself).
pub(crate) fn parse_ply_cloud(data: &[u8], name: &str) -> Result<PointCloud, IoError> {
    let header = parse_header(data, name)?;
    let vi = vertex_element(&header, name)?;
    with_body!(data, &header, name, body => read_cloud(body, &header, vi, name))
}

/// Finds the scalar x, y, z properties of `elem`.
fn xyz_properties(elem: &Element, name: &str) -> Result<[(usize, Scalar); 3], IoError> {
    let mut out = [(0, Scalar::F32); 3];
    for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
        out[k] = match elem.props.iter().position(|p| p.name == axis) {
            Some(i) => match elem.props[i].ty {
                PropType::Scalar(s) => (i, s),
                PropType::List { .. } => {
                    return Err(IoError::malformed(
                        name,
                        Location::File,
                        format!("{} element's \"{axis}\" property is a list", elem.name),
                    ))
                }
            },
            None => {
                return Err(IoError::malformed(
                    name,
                    Location::File,
                    format!("{} element has no \"{axis}\" property", elem.name),
                ))
            }
        };
    }
    Ok(out)
}

fn read_cloud<B: Body>(
    body: &mut B,
    header: &Header,
    vi: usize,
    name: &str,
) -> Result<PointCloud, IoError> {
    let elem = &header.elements[vi];
    let xyz = xyz_properties(elem, name)?;
    let precision = if xyz.iter().all(|&(_, s)| s == Scalar::F32) {
        Precision::F32
    } else {
        Precision::F64
    };
    let normal_props: Option<Vec<usize>> = ["nx", "ny", "nz"]
        .iter()
        .map(|n| elem.scalar_property(n).map(|(i, _)| i))
        .collect();

    let mut targets = vec![Target::Skip; elem.props.len()];
    for (k, &(i, _)) in xyz.iter().enumerate() {
        targets[i] = Target::Pos(k);
    }
    if let Some(ns) = &normal_props {
        for (k, &i) in ns.iter().enumerate() {
            targets[i] = Target::Normal(k);
        }
    }
    let mut extra_types = Vec::new();
    for (i, p) in elem.props.iter().enumerate() {
        if let (Target::Skip, PropType::Scalar(s)) = (targets[i], p.ty) {
            targets[i] = Target::Extra(extra_types.len());
            extra_types.push((p.name.clone(), s));
        }
    }

    for e in &header.elements[..vi] {
        body.skip_element(e)?;
    }
    body.start_element(elem)?;
    let cap = body.capacity();
    let mut positions = Vec::with_capacity(cap);
    let mut normals = normal_props.as_ref().map(|_| Vec::with_capacity(cap));
    let mut extra: Vec<VertexProperty> = extra_types
        .into_iter()
        .map(|(name, s)| VertexProperty {
            name,
            values: s.empty_values(cap),
        })
        .collect();

    for index in 0..elem.count {
        body.begin_row(index)?;
        let mut p = [0.0f64; 3];
        let mut n = [0.0f32; 3];
        for (prop, target) in elem.props.iter().zip(&targets) {
            match (prop.ty, *target) {
                (PropType::Scalar(s), Target::Pos(k)) => p[k] = body.scalar(s)?.f64(),
                (PropType::Scalar(s), Target::Normal(k)) => n[k] = body.scalar(s)?.f32(),
                (PropType::Scalar(s), Target::Extra(k)) => {
                    body.scalar(s)?.push_to(&mut extra[k].values)
                }
                (ty, _) => body.skip_property(ty)?,
            }
        }
        body.end_row()?;
        positions.push(p);
        if let Some(ns) = normals.as_mut() {
            ns.push(n);
        }
    }
    if vi + 1 == header.elements.len() {
        body.finish()?;
    }
    Ok(PointCloud {
        positions,
        normals,
        extra,
        precision,
        sensors: None,
    })
}

// ---------------------------------------------------------------------------------------
// Meshes
// ---------------------------------------------------------------------------------------

/// Reads a triangle mesh from a PLY file in any encoding. Polygons are split into fans
/// `(v0, vi, vi+1)`; the face list may be called `vertex_indices` or `vertex_index`.
pub fn read_mesh_ply(path: &Path) -> Result<TriangleMesh, IoError> {
    let name = display_name(path);
    let data = read_file(path, &name)?;
    parse_ply_mesh(&data, &name)
}

/// Parses a PLY triangle mesh from bytes.
pub(crate) fn parse_ply_mesh(data: &[u8], name: &str) -> Result<TriangleMesh, IoError> {
    let header = parse_header(data, name)?;
    let vi = vertex_element(&header, name)?;
    with_body!(data, &header, name, body => read_mesh(body, &header, vi, name))
}

fn read_mesh<B: Body>(
    body: &mut B,
    header: &Header,
    vi: usize,
    name: &str,
) -> Result<TriangleMesh, IoError> {
    let xyz = xyz_properties(&header.elements[vi], name)?;
    let fi = header.element("face");
    let face_list = match fi {
        None => None,
        Some(fi) => {
            let face = &header.elements[fi];
            let found = face
                .props
                .iter()
                .position(|p| p.name == "vertex_indices" || p.name == "vertex_index");
            match found.map(|i| (i, face.props[i].ty)) {
                Some((i, PropType::List { item, .. })) if !item.is_float() => Some(i),
                Some(_) => {
                    return Err(IoError::malformed(
                        name,
                        Location::Line(face.line),
                        "face element's vertex index property is not a list of integers",
                    ))
                }
                None => {
                    return Err(IoError::malformed(
                        name,
                        Location::Line(face.line),
                        "face element has no \"vertex_indices\" list property",
                    ))
                }
            }
        }
    };
    let last = vi.max(fi.unwrap_or(0));
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    let mut polygon: Vec<u32> = Vec::new();
    for (ei, elem) in header.elements[..=last].iter().enumerate() {
        if ei == vi {
            body.start_element(elem)?;
            vertices.reserve(body.capacity());
            for index in 0..elem.count {
                body.begin_row(index)?;
                let mut p = [0.0f64; 3];
                for (pi, prop) in elem.props.iter().enumerate() {
                    match (prop.ty, xyz.iter().position(|&(i, _)| i == pi)) {
                        (PropType::Scalar(s), Some(k)) => p[k] = body.scalar(s)?.f64(),
                        (ty, _) => body.skip_property(ty)?,
                    }
                }
                body.end_row()?;
                vertices.push(p);
            }
        } else if Some(ei) == fi {
            body.start_element(elem)?;
            faces.reserve(body.capacity());
            for index in 0..elem.count {
                body.begin_row(index)?;
                for (pi, prop) in elem.props.iter().enumerate() {
                    match (prop.ty, Some(pi) == face_list) {
                        (PropType::List { count, item }, true) => {
                            let n = body.list_len(count)?;
                            polygon.clear();
                            for _ in 0..n {
                                let v = body.scalar(item)?;
                                match v.index().and_then(|i| u32::try_from(i).ok()) {
                                    Some(i) => polygon.push(i),
                                    None => {
                                        return Err(body
                                            .error(&format!("invalid vertex index {}", v.f64())))
                                    }
                                }
                            }
                            if n < 3 {
                                return Err(body.error(&format!(
                                    "face has {n} vertices, at least 3 are needed"
                                )));
                            }
                            for k in 1..n - 1 {
                                faces.push([polygon[0], polygon[k], polygon[k + 1]]);
                            }
                        }
                        (ty, _) => body.skip_property(ty)?,
                    }
                }
                body.end_row()?;
            }
        } else {
            body.skip_element(elem)?;
        }
    }
    if last + 1 == header.elements.len() {
        body.finish()?;
    }
    let n = vertices.len();
    if let Some((f, v)) = faces
        .iter()
        .enumerate()
        .find_map(|(f, t)| t.iter().find(|&&v| v as usize >= n).map(|&v| (f, v)))
    {
        return Err(IoError::malformed(
            name,
            Location::File,
            format!("triangle {f} refers to vertex {v}, but there are only {n} vertices"),
        ));
    }
    Ok(TriangleMesh { vertices, faces })
}

// ---------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

fn check_cloud(cloud: &PointCloud) -> io::Result<()> {
    let n = cloud.len();
    if let Some(normals) = &cloud.normals {
        if normals.len() != n {
            return Err(invalid(format!("{} normals for {n} points", normals.len())));
        }
    }
    let mut names: Vec<&str> = vec!["x", "y", "z"];
    if cloud.normals.is_some() {
        names.extend(["nx", "ny", "nz"]);
    }
    for e in &cloud.extra {
        if e.values.len() != n {
            return Err(invalid(format!(
                "property \"{}\" has {} values for {n} points",
                e.name,
                e.values.len()
            )));
        }
        if e.name.is_empty() || e.name.bytes().any(|b| !b.is_ascii_graphic()) {
            return Err(invalid(format!(
                "property name \"{}\" cannot be written to a PLY header",
                e.name
            )));
        }
        if names.contains(&e.name.as_str()) {
            return Err(invalid(format!("property \"{}\" appears twice", e.name)));
        }
        names.push(&e.name);
    }
    Ok(())
}

/// Writes `cloud` as a PLY file: `x y z` as `float` or `double` per [`PointCloud::precision`],
/// `nx ny nz` as `float` when the cloud has normals, then the extra properties with their
/// own names and types. The writer is buffered internally and flushed at the end.
pub fn write_point_cloud_ply<W: Write>(w: W, cloud: &PointCloud, encoding: PlyEncoding) -> io::Result<()> {
    write_point_cloud_ply_with_comments(w, cloud, encoding, &[])
}

/// [`write_point_cloud_ply`] with extra header `comment` lines (single lines of text).
pub fn write_point_cloud_ply_with_comments<W: Write>(
    w: W,
    cloud: &PointCloud,
    encoding: PlyEncoding,
    comments: &[String],
) -> io::Result<()> {
    check_cloud(cloud)?;
    if comments.iter().any(|c| c.contains(['\n', '\r'])) {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "a PLY comment must be one line"));
    }
    let mut w = BufWriter::with_capacity(1 << 16, w);
    let pos_type = match cloud.precision {
        Precision::F32 => Scalar::F32,
        Precision::F64 => Scalar::F64,
    };
    write!(w, "ply\nformat {} 1.0\ncomment written by lgsf\n", encoding.header_name())?;
    for comment in comments {
        writeln!(w, "comment {comment}")?;
    }
    writeln!(w, "element vertex {}", cloud.len())?;
    for axis in ["x", "y", "z"] {
        writeln!(w, "property {pos_type} {axis}")?;
    }
    if cloud.normals.is_some() {
        w.write_all(b"property float nx\nproperty float ny\nproperty float nz\n")?;
    }
    for e in &cloud.extra {
        writeln!(w, "property {} {}", Scalar::of_values(&e.values), e.name)?;
    }
    w.write_all(b"end_header\n")?;
    match encoding {
        PlyEncoding::Ascii => write_ascii_body(&mut w, cloud)?,
        PlyEncoding::BinaryLittleEndian => write_binary_body::<false, _>(&mut w, cloud)?,
        PlyEncoding::BinaryBigEndian => write_binary_body::<true, _>(&mut w, cloud)?,
    }
    w.flush()
}

fn write_ascii_body<W: Write>(w: &mut W, cloud: &PointCloud) -> io::Result<()> {
    // `{:?}` prints the shortest text that parses back to the same value, switching to
    // exponent notation for very large or small magnitudes.
    for (i, p) in cloud.positions.iter().enumerate() {
        match cloud.precision {
            Precision::F32 => write!(w, "{:?} {:?} {:?}", p[0] as f32, p[1] as f32, p[2] as f32)?,
            Precision::F64 => write!(w, "{:?} {:?} {:?}", p[0], p[1], p[2])?,
        }
        if let Some(normals) = &cloud.normals {
            let n = normals[i];
            write!(w, " {:?} {:?} {:?}", n[0], n[1], n[2])?;
        }
        for e in &cloud.extra {
            match &e.values {
                PropertyValues::I8(v) => write!(w, " {}", v[i])?,
                PropertyValues::U8(v) => write!(w, " {}", v[i])?,
                PropertyValues::I16(v) => write!(w, " {}", v[i])?,
                PropertyValues::U16(v) => write!(w, " {}", v[i])?,
                PropertyValues::I32(v) => write!(w, " {}", v[i])?,
                PropertyValues::U32(v) => write!(w, " {}", v[i])?,
                PropertyValues::F32(v) => write!(w, " {:?}", v[i])?,
                PropertyValues::F64(v) => write!(w, " {:?}", v[i])?,
            }
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}

macro_rules! encode {
    ($buf:ident, $v:expr) => {
        if BIG {
            $buf.extend_from_slice(&$v.to_be_bytes())
        } else {
            $buf.extend_from_slice(&$v.to_le_bytes())
        }
    };
}

fn write_binary_body<const BIG: bool, W: Write>(w: &mut W, cloud: &PointCloud) -> io::Result<()> {
    let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
    for (i, p) in cloud.positions.iter().enumerate() {
        match cloud.precision {
            Precision::F32 => {
                for c in p {
                    encode!(buf, *c as f32);
                }
            }
            Precision::F64 => {
                for c in p {
                    encode!(buf, *c);
                }
            }
        }
        if let Some(normals) = &cloud.normals {
            for c in normals[i] {
                encode!(buf, c);
            }
        }
        for e in &cloud.extra {
            match &e.values {
                PropertyValues::I8(v) => encode!(buf, v[i]),
                PropertyValues::U8(v) => encode!(buf, v[i]),
                PropertyValues::I16(v) => encode!(buf, v[i]),
                PropertyValues::U16(v) => encode!(buf, v[i]),
                PropertyValues::I32(v) => encode!(buf, v[i]),
                PropertyValues::U32(v) => encode!(buf, v[i]),
                PropertyValues::F32(v) => encode!(buf, v[i]),
                PropertyValues::F64(v) => encode!(buf, v[i]),
            }
        }
        if buf.len() >= (1 << 16) - 256 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}

/// Checks that every face refers to an existing vertex whose index is at most `max_index`
/// (the largest the output format can store).
pub(crate) fn check_faces(mesh: &TriangleMesh, max_index: u64) -> io::Result<()> {
    let n = mesh.vertices.len() as u64;
    for (f, t) in mesh.faces.iter().enumerate() {
        for &v in t {
            if u64::from(v) >= n || u64::from(v) > max_index {
                return Err(invalid(format!(
                    "triangle {f} refers to vertex {v}, but the mesh has {n} vertices"
                )));
            }
        }
    }
    Ok(())
}

/// Writes a triangle mesh as binary little-endian PLY: `float x y z` vertices and faces as
/// `list uchar int vertex_indices`.
pub fn write_mesh_ply<W: Write>(w: W, mesh: &TriangleMesh) -> io::Result<()> {
    check_faces(mesh, i32::MAX as u64)?;
    let mut w = BufWriter::with_capacity(1 << 16, w);
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment written by lgsf\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.faces.len()
    )?;
    let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
    for v in &mesh.vertices {
        for c in v {
            buf.extend_from_slice(&(*c as f32).to_le_bytes());
        }
        if buf.len() >= (1 << 16) - 64 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    for t in &mesh.faces {
        buf.push(3);
        for &v in t {
            buf.extend_from_slice(&(v as i32).to_le_bytes());
        }
        if buf.len() >= (1 << 16) - 64 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_keeps_element_order_and_types() {
        let h = parse_header(
            b"ply\r\nformat ascii 1.0\r\ncomment hi\r\nobj_info x\r\nelement face 0\r\nproperty list uchar int vertex_indices\r\nelement vertex 2\r\nproperty double x\r\nend_header\r\n",
            "t.ply",
        )
        .unwrap();
        assert_eq!(h.encoding, PlyEncoding::Ascii);
        assert_eq!(h.elements.len(), 2);
        assert_eq!(h.elements[0].name, "face");
        assert_eq!(
            h.elements[0].props[0].ty,
            PropType::List {
                count: Scalar::U8,
                item: Scalar::I32
            }
        );
        assert_eq!(h.elements[1].props[0].ty, PropType::Scalar(Scalar::F64));
        assert_eq!(h.lines, 9);
    }

    #[test]
    fn header_errors_name_the_line() {
        let e = parse_header(
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty quad x\nend_header\n",
            "h.ply",
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "h.ply: line 4: unknown property type \"quad\""
        );
        let e = parse_header(
            b"ply\nelement vertex 3\nproperty float x\nend_header\n",
            "h.ply",
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "h.ply: line 4: PLY header has no format line"
        );
        let e = parse_header(b"ply\nformat ascii 1.0\nelement vertex 3\n", "h.ply").unwrap_err();
        assert!(e.to_string().contains("no end_header"), "{e}");
        let e = parse_header(
            b"ply\nformat ascii 1.0\nproperty float x\nend_header\n",
            "h.ply",
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "h.ply: line 3: property line before any element line"
        );
    }
}
