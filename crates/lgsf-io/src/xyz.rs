//! Plain-text point lists (`.xyz`, `.txt`, `.pts`, `.xyzn`, `.asc`) and the PCPNet
//! benchmark's `.xyz` / `.normals` / `.pidx` / shape-list files.

use std::path::Path;
use std::str::FromStr;

use crate::cloud::{PointCloud, Precision, PropertyValues, VertexProperty};
use crate::error::{display_name, read_file, IoError, Location};

/// Splits a line into fields separated by spaces, tabs or commas.
fn fields(line: &str) -> impl Iterator<Item = &str> {
    line.split(|c: char| c == ',' || c.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

fn is_comment(line: &str) -> bool {
    line.starts_with('#') || line.starts_with("//")
}

/// Iterates over `(line number, trimmed text)` of the non-blank lines of `data`.
fn lines<'a>(
    data: &'a [u8],
    name: &'a str,
) -> impl Iterator<Item = Result<(usize, &'a str), IoError>> + 'a {
    let data = data.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(data);
    data.split(|&b| b == b'\n')
        .enumerate()
        .filter_map(move |(i, raw)| match std::str::from_utf8(raw) {
            Ok(text) => {
                let text = text.trim();
                (!text.is_empty()).then_some(Ok((i + 1, text)))
            }
            Err(_) => Some(Err(IoError::malformed(
                name,
                Location::Line(i + 1),
                "line is not text (UTF-8)",
            ))),
        })
}

fn number<T: FromStr>(tok: &str, line: usize, name: &str) -> Result<T, IoError> {
    tok.parse().map_err(|_| {
        IoError::malformed(
            name,
            Location::Line(line),
            format!("\"{tok}\" is not a number"),
        )
    })
}

/// Parses an XYZ-style text cloud (no validation beyond the format itself).
pub(crate) fn parse_xyz_cloud(data: &[u8], name: &str) -> Result<PointCloud, IoError> {
    if data.is_empty() {
        return Err(IoError::malformed(name, Location::File, "file is empty"));
    }
    let mut columns: Option<usize> = None;
    let mut first = true;
    let mut positions: Vec<[f64; 3]> = Vec::with_capacity(data.len() / 24);
    let mut normals: Vec<[f32; 3]> = Vec::new();
    let mut extra: Vec<Vec<f64>> = Vec::new();
    let mut toks: Vec<&str> = Vec::with_capacity(8);
    for item in lines(data, name) {
        let (line, text) = item?;
        if is_comment(text) {
            continue;
        }
        toks.clear();
        toks.extend(fields(text));
        if first {
            first = false;
            // A lone count line at the top, as some .pts files have.
            if toks.len() == 1 && toks[0].parse::<u64>().is_ok() {
                continue;
            }
        }
        let n = toks.len();
        let cols = match columns {
            Some(c) if c != n => {
                return Err(IoError::malformed(
                    name,
                    Location::Line(line),
                    format!("expected {c} numbers, found {n}"),
                ))
            }
            Some(c) => c,
            None => {
                if n < 3 {
                    return Err(IoError::malformed(
                        name,
                        Location::Line(line),
                        format!("expected at least 3 numbers (x y z), found {n}"),
                    ));
                }
                if n != 6 {
                    extra = vec![Vec::with_capacity(positions.capacity()); n - 3];
                }
                columns = Some(n);
                n
            }
        };
        positions.push([
            number(toks[0], line, name)?,
            number(toks[1], line, name)?,
            number(toks[2], line, name)?,
        ]);
        if cols == 6 {
            normals.push([
                number(toks[3], line, name)?,
                number(toks[4], line, name)?,
                number(toks[5], line, name)?,
            ]);
        } else {
            for (values, tok) in extra.iter_mut().zip(&toks[3..]) {
                values.push(number(tok, line, name)?);
            }
        }
    }
    Ok(PointCloud {
        positions,
        normals: (columns == Some(6)).then_some(normals),
        extra: extra
            .into_iter()
            .enumerate()
            .map(|(k, values)| VertexProperty {
                name: format!("field{}", k + 3),
                values: PropertyValues::F64(values),
            })
            .collect(),
        precision: Precision::F64,
        sensors: None,
    })
}

/// True when the first data line of `head` (after comments and a lone count line) holds
/// three or more numbers. A last line cut off by the end of `head` still counts.
pub(crate) fn looks_like_xyz(head: &[u8]) -> bool {
    let mut first = true;
    for raw in head.split(|&b| b == b'\n') {
        let text = String::from_utf8_lossy(raw);
        let text = text.trim();
        if text.is_empty() || is_comment(text) {
            continue;
        }
        let toks: Vec<&str> = fields(text).collect();
        if first && toks.len() == 1 && toks[0].parse::<u64>().is_ok() {
            first = false;
            continue;
        }
        return toks.len() >= 3 && toks.iter().all(|t| t.parse::<f64>().is_ok());
    }
    false
}

/// Reads lines of exactly `N` numbers each (blank lines skipped).
fn read_rows<T: FromStr + Copy + Default, const N: usize>(
    path: &Path,
) -> Result<Vec<[T; N]>, IoError> {
    let name = display_name(path);
    let data = read_file(path, &name)?;
    let mut rows = Vec::with_capacity(data.len() / (8 * N));
    for item in lines(&data, &name) {
        let (line, text) = item?;
        let mut row = [T::default(); N];
        let mut found = 0;
        for tok in fields(text) {
            if found < N {
                row[found] = number(tok, line, &name)?;
            }
            found += 1;
        }
        if found != N {
            return Err(IoError::malformed(
                &name,
                Location::Line(line),
                format!(
                    "expected {N} number{}, found {found}",
                    if N == 1 { "" } else { "s" }
                ),
            ));
        }
        rows.push(row);
    }
    Ok(rows)
}

/// Reads a PCPNet `NAME.xyz` file: one `x y z` line per point.
pub fn read_pcpnet_points(path: &Path) -> Result<Vec<[f64; 3]>, IoError> {
    read_rows::<f64, 3>(path)
}

/// Reads a PCPNet `NAME.normals` file: one `nx ny nz` line per point.
pub fn read_pcpnet_normals(path: &Path) -> Result<Vec<[f32; 3]>, IoError> {
    read_rows::<f32, 3>(path)
}

/// Reads a PCPNet `NAME.pidx` file: one 0-based point index per line.
pub fn read_pcpnet_pidx(path: &Path) -> Result<Vec<usize>, IoError> {
    Ok(read_rows::<usize, 1>(path)?
        .into_iter()
        .map(|[i]| i)
        .collect())
}

/// Reads a PCPNet shape list (`list/testset_*.txt`): one shape name per line, surrounding
/// whitespace trimmed, blank lines skipped.
pub fn read_shape_list(path: &Path) -> Result<Vec<String>, IoError> {
    let name = display_name(path);
    let data = read_file(path, &name)?;
    lines(&data, &name)
        .map(|item| item.map(|(_, text)| text.to_owned()))
        .collect()
}
