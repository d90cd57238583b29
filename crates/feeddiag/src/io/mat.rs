//! MATLAB level-5 (v5) MAT-file parser core: bytes in, variables out, no I/O.
//!
//! Reads what the CWRU and MFPT data sets use and a little more: the 128-byte header
//! (either byte order), data element tags including the small-element format,
//! `miCOMPRESSED` (zlib) elements, and `miMATRIX` elements of numeric classes (every
//! integer class, single and double, converted to `f64`), char arrays, structs and cells.
//! Sparse arrays, objects and function handles are skipped (kept as
//! [`MatValue::Skipped`]). Nothing is printed.
//!
//! Bounded: every length field is checked against the bytes that remain, decompressed
//! sizes are capped by [`MatOptions::max_decompressed_bytes`], nesting is capped by
//! [`MAX_DEPTH`], and no allocation is sized from a dimension field alone. A malformed file
//! gives a [`MatError`] naming the variable and what was expected. The file layer over
//! this core is [`crate::io::mat_record`].

use std::io::Read;

use flate2::read::ZlibDecoder;

/// Deepest nesting of structs and cells accepted.
pub const MAX_DEPTH: usize = 16;

/// Default cap on the decompressed size of one `miCOMPRESSED` element: 1 GiB.
pub const DEFAULT_MAX_DECOMPRESSED_BYTES: usize = 1 << 30;

/// Length of the MAT v5 header, bytes.
pub const HEADER_LEN: usize = 128;

// Data types (MAT-file format, table 1-1).
const MI_INT8: u32 = 1;
const MI_UINT8: u32 = 2;
const MI_INT16: u32 = 3;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_SINGLE: u32 = 7;
const MI_DOUBLE: u32 = 9;
const MI_INT64: u32 = 12;
const MI_UINT64: u32 = 13;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;
const MI_UTF8: u32 = 16;
const MI_UTF16: u32 = 17;
const MI_UTF32: u32 = 18;

// Array classes (table 1-3).
const MX_CELL: u8 = 1;
const MX_STRUCT: u8 = 2;
const MX_CHAR: u8 = 4;

/// Default cap on the `f64` values of all the numeric variables of a file: 1 GiB.
pub const DEFAULT_MAX_VALUE_BYTES: usize = 1 << 30;

/// Parser limits. `Default` gives the documented defaults.
#[derive(Debug, Clone)]
pub struct MatOptions {
    /// Largest decompressed size of one compressed variable, bytes. Default
    /// [`DEFAULT_MAX_DECOMPRESSED_BYTES`] (1 GiB).
    pub max_decompressed_bytes: usize,
    /// Largest total of the numeric variables' values as `f64` (8 bytes each, whatever
    /// their stored type), bytes, over the whole file. Default
    /// [`DEFAULT_MAX_VALUE_BYTES`] (1 GiB).
    pub max_value_bytes: usize,
}

impl Default for MatOptions {
    fn default() -> Self {
        MatOptions {
            max_decompressed_bytes: DEFAULT_MAX_DECOMPRESSED_BYTES,
            max_value_bytes: DEFAULT_MAX_VALUE_BYTES,
        }
    }
}

/// The limits and what has been spent of them while parsing one file.
struct Ctx<'a> {
    opts: &'a MatOptions,
    values: std::cell::Cell<usize>,
}

impl Ctx<'_> {
    /// Spend `n` values (as `f64`) for `item`.
    fn spend(&self, n: usize, item: &str) -> Result<(), MatError> {
        let total = self.values.get().saturating_add(n.saturating_mul(8));
        if total > self.opts.max_value_bytes {
            return Err(err(
                item,
                format!(
                    "numeric variables of at most {} bytes as f64 in all",
                    self.opts.max_value_bytes
                ),
                format!("{total} bytes with this one"),
            ));
        }
        self.values.set(total);
        Ok(())
    }
}

/// A parsed MAT-file value.
#[derive(Debug, Clone, PartialEq)]
pub enum MatValue {
    /// A numeric (or logical) array, real part converted to `f64`, column-major.
    Numeric {
        /// Dimensions.
        dims: Vec<usize>,
        /// Real parts, column-major.
        data: Vec<f64>,
        /// True when the array had an imaginary part (dropped).
        complex: bool,
    },
    /// A char array, decoded to text (column-major order of the characters).
    Char {
        /// Dimensions.
        dims: Vec<usize>,
        /// The characters.
        text: String,
    },
    /// A struct array: `values[element * fields.len() + field]`.
    Struct {
        /// Dimensions of the struct array.
        dims: Vec<usize>,
        /// Field names.
        fields: Vec<String>,
        /// Field values, element-major.
        values: Vec<MatValue>,
    },
    /// A cell array, column-major.
    Cell {
        /// Dimensions.
        dims: Vec<usize>,
        /// The cells.
        values: Vec<MatValue>,
    },
    /// A class this reader does not interpret (sparse, object, function handle, ...).
    Skipped {
        /// The MATLAB array class number.
        class: u8,
    },
}

impl MatValue {
    /// For a struct, the value of `field` in its first element.
    pub fn field(&self, field: &str) -> Option<&MatValue> {
        match self {
            MatValue::Struct { fields, values, .. } => {
                let i = fields.iter().position(|f| f == field)?;
                values.get(i)
            }
            _ => None,
        }
    }

    /// The numeric data, if this is a numeric array.
    pub fn numeric(&self) -> Option<&[f64]> {
        match self {
            MatValue::Numeric { data, .. } => Some(data),
            _ => None,
        }
    }

    /// A short description for messages: `double 121265x1`, `struct 1x1`, ...
    pub fn describe(&self) -> String {
        let d = |dims: &[usize]| {
            dims.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join("x")
        };
        match self {
            MatValue::Numeric {
                dims,
                complex: true,
                ..
            } => format!("complex numeric {}", d(dims)),
            MatValue::Numeric { dims, .. } => format!("numeric {}", d(dims)),
            MatValue::Char { dims, .. } => format!("char {}", d(dims)),
            MatValue::Struct { dims, .. } => format!("struct {}", d(dims)),
            MatValue::Cell { dims, .. } => format!("cell {}", d(dims)),
            MatValue::Skipped { class } => format!("unsupported class {class}"),
        }
    }
}

/// A named top-level variable.
#[derive(Debug, Clone, PartialEq)]
pub struct MatVariable {
    /// Variable name.
    pub name: String,
    /// Its value.
    pub value: MatValue,
}

/// A parsed MAT-file.
#[derive(Debug, Clone, PartialEq)]
pub struct MatFile {
    /// The descriptive text of the header (`MATLAB 5.0 MAT-file, ...`), trimmed.
    pub header_text: String,
    /// The variables in file order.
    pub variables: Vec<MatVariable>,
}

impl MatFile {
    /// The variable called `name`.
    pub fn get(&self, name: &str) -> Option<&MatValue> {
        self.variables
            .iter()
            .find(|v| v.name == name)
            .map(|v| &v.value)
    }
}

/// A malformed MAT-file: which item, what was expected, what was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{item}: expected {expected}, got {got}")]
pub struct MatError {
    /// The variable (and field) or header part concerned.
    pub item: String,
    /// What the format requires there.
    pub expected: String,
    /// What the file holds.
    pub got: String,
}

fn err(item: &str, expected: impl Into<String>, got: impl Into<String>) -> MatError {
    MatError {
        item: item.to_string(),
        expected: expected.into(),
        got: got.into(),
    }
}

/// A read cursor over a byte slice with the file's byte order.
#[derive(Clone, Copy)]
struct Cur<'a> {
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> Cur<'a> {
    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn take(&mut self, n: usize, item: &str, what: &str) -> Result<&'a [u8], MatError> {
        if n > self.remaining() {
            return Err(err(
                item,
                format!("{n} bytes of {what}"),
                format!("{} bytes left in the file", self.remaining()),
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u32(&mut self, item: &str, what: &str) -> Result<u32, MatError> {
        let b = self.take(4, item, what)?;
        let a = [b[0], b[1], b[2], b[3]];
        Ok(if self.big_endian {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        })
    }
}

/// One data element: its type and its data bytes.
struct Element<'a> {
    typ: u32,
    data: &'a [u8],
}

/// Read one data element tag and its data, advancing past the padding.
fn read_element<'a>(c: &mut Cur<'a>, item: &str) -> Result<Element<'a>, MatError> {
    let first = c.u32(item, "a data element tag")?;
    if first >> 16 != 0 {
        // Small data element: type and size packed into 4 bytes, data in the next 4.
        let typ = first & 0xffff;
        let n = (first >> 16) as usize;
        if n > 4 {
            return Err(err(
                item,
                "a small data element of at most 4 bytes",
                format!("{n} bytes"),
            ));
        }
        let data = c.take(4, item, "small element data")?;
        return Ok(Element {
            typ,
            data: &data[..n],
        });
    }
    let typ = first;
    let n = c.u32(item, "a data element size")? as usize;
    let data = c.take(n, item, &format!("element data (type {typ})"))?;
    if typ != MI_COMPRESSED {
        // Pad to an 8-byte boundary; tolerate a file that ends without the padding.
        let pad = (8 - n % 8) % 8;
        c.pos += pad.min(c.remaining());
    }
    Ok(Element { typ, data })
}

/// Check the 128-byte MAT v5 header at the start of `bytes` (at least
/// [`HEADER_LEN`] of them); `true` for a big-endian file.
///
/// # Errors
/// [`MatError`] naming the header part that is wrong.
pub fn check_header(bytes: &[u8]) -> Result<bool, MatError> {
    if bytes.len() < HEADER_LEN {
        return Err(err(
            "header",
            "a 128-byte MAT v5 header",
            format!("{} bytes", bytes.len()),
        ));
    }
    if bytes[..4].contains(&0) {
        return Err(err(
            "header",
            "a MAT v5 header (text, not a v4 file)",
            "zero bytes in the first 4 bytes",
        ));
    }
    // v7.3 files carry a v5-like text header but are HDF5 inside (version 0x0200).
    let version = if &bytes[126..128] == b"MI" {
        u16::from_be_bytes([bytes[124], bytes[125]])
    } else {
        u16::from_le_bytes([bytes[124], bytes[125]])
    };
    if bytes.starts_with(b"MATLAB 7.3") || version == 0x0200 {
        return Err(err(
            "header",
            "a MAT v5–v7 file (v7.3 is HDF5 inside and is not read: save it with `save(..., '-v7')` in MATLAB, or `scipy.io.savemat`)",
            "a v7.3 (HDF5) file",
        ));
    }
    match &bytes[126..128] {
        b"IM" => Ok(false),
        b"MI" => Ok(true),
        other => Err(err(
            "header",
            "endian indicator 'IM' or 'MI' at byte 126",
            format!("{other:?}"),
        )),
    }
}

/// Parse a MAT v5 file held in memory.
///
/// # Errors
/// [`MatError`] naming the header or variable that is malformed.
pub fn parse(bytes: &[u8], opts: &MatOptions) -> Result<MatFile, MatError> {
    let big_endian = check_header(bytes)?;
    let header_text = String::from_utf8_lossy(&bytes[..116])
        .trim_end_matches(['\0', ' '])
        .to_string();
    let mut c = Cur {
        data: bytes,
        pos: HEADER_LEN,
        big_endian,
    };
    let ctx = Ctx {
        opts,
        values: std::cell::Cell::new(0),
    };
    let mut variables = Vec::new();
    while c.remaining() > 0 {
        let item = format!("variable #{}", variables.len() + 1);
        let el = read_element(&mut c, &item)?;
        match el.typ {
            MI_MATRIX => {
                let (name, value) = parse_matrix(el.data, big_endian, &item, 0, &ctx)?;
                variables.push(MatVariable { name, value });
            }
            MI_COMPRESSED => {
                let inner = decompress(el.data, big_endian, &item, opts)?;
                let mut ic = Cur {
                    data: &inner,
                    pos: 0,
                    big_endian,
                };
                let iel = read_element(&mut ic, &item)?;
                if iel.typ == MI_MATRIX {
                    let (name, value) = parse_matrix(iel.data, big_endian, &item, 0, &ctx)?;
                    variables.push(MatVariable { name, value });
                }
            }
            _ => {} // Other top-level elements carry no variable: skip.
        }
    }
    Ok(MatFile {
        header_text,
        variables,
    })
}

/// Decompress one `miCOMPRESSED` element, reading its inner tag first so that the
/// declared size is checked against the cap before anything large is allocated.
fn decompress(
    data: &[u8],
    big_endian: bool,
    item: &str,
    opts: &MatOptions,
) -> Result<Vec<u8>, MatError> {
    let mut dec = ZlibDecoder::new(data);
    let mut tag = [0u8; 8];
    dec.read_exact(&mut tag).map_err(|e| {
        err(
            item,
            "a zlib stream starting with a data element tag",
            e.to_string(),
        )
    })?;
    let word = |b: &[u8]| {
        let a = [b[0], b[1], b[2], b[3]];
        if big_endian {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        }
    };
    let first = word(&tag[..4]);
    let body = if first >> 16 != 0 {
        0
    } else {
        word(&tag[4..]) as usize
    };
    let total = body.saturating_add(8);
    if total > opts.max_decompressed_bytes {
        return Err(err(
            item,
            format!(
                "a compressed variable of at most {} bytes",
                opts.max_decompressed_bytes
            ),
            format!("a declared size of {body} bytes"),
        ));
    }
    // zlib expands at most about 1032:1, so a declared size beyond that is a lie: refuse it
    // before allocating, and size the buffer by what the stream can really produce.
    let most = data.len().saturating_mul(1032).saturating_add(1024);
    if total > most {
        return Err(err(
            item,
            format!(
                "a decompressed size possible from {} compressed bytes (at most {most})",
                data.len()
            ),
            format!("a declared size of {body} bytes"),
        ));
    }
    let mut out = Vec::with_capacity(total.min(most).min(64 << 20));
    out.extend_from_slice(&tag);
    let mut body_reader = dec.take(body as u64);
    body_reader
        .read_to_end(&mut out)
        .map_err(|e| err(item, "a valid zlib stream", e.to_string()))?;
    if out.len() != total {
        return Err(err(
            item,
            format!("{body} decompressed bytes"),
            format!("{} (stream ended early)", out.len() - 8),
        ));
    }
    Ok(out)
}

fn dims_desc(dims: &[usize]) -> String {
    dims.iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join("x")
}

/// Parse the body of an `miMATRIX` element: flags, dimensions, name, then the class data.
fn parse_matrix(
    data: &[u8],
    big_endian: bool,
    item: &str,
    depth: usize,
    ctx: &Ctx<'_>,
) -> Result<(String, MatValue), MatError> {
    if depth > MAX_DEPTH {
        return Err(err(
            item,
            format!("structs and cells nested at most {MAX_DEPTH} deep"),
            "deeper nesting",
        ));
    }
    if data.is_empty() {
        // An empty miMATRIX (e.g. an empty cell): a 0x0 double.
        return Ok((
            String::new(),
            MatValue::Numeric {
                dims: vec![0, 0],
                data: Vec::new(),
                complex: false,
            },
        ));
    }
    let mut c = Cur {
        data,
        pos: 0,
        big_endian,
    };
    let flags_el = read_element(&mut c, item)?;
    if flags_el.typ != MI_UINT32 || flags_el.data.len() != 8 {
        return Err(err(
            item,
            "array flags (miUINT32, 8 bytes)",
            format!("type {} with {} bytes", flags_el.typ, flags_el.data.len()),
        ));
    }
    let flags = Cur {
        data: flags_el.data,
        pos: 0,
        big_endian,
    }
    .u32(item, "array flags")?;
    let class = (flags & 0xff) as u8;
    let complex = flags & 0x0800 != 0;

    let dims_el = read_element(&mut c, item)?;
    if dims_el.typ != MI_INT32 || dims_el.data.len() < 8 || !dims_el.data.len().is_multiple_of(4) {
        return Err(err(
            item,
            "dimensions (miINT32, at least 2)",
            format!("type {} with {} bytes", dims_el.typ, dims_el.data.len()),
        ));
    }
    let mut dc = Cur {
        data: dims_el.data,
        pos: 0,
        big_endian,
    };
    let mut dims = Vec::with_capacity(dims_el.data.len() / 4);
    for _ in 0..dims_el.data.len() / 4 {
        let d = dc.u32(item, "a dimension")? as i32;
        if d < 0 {
            return Err(err(item, "non-negative dimensions", d.to_string()));
        }
        dims.push(d as usize);
    }
    let count = dims
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| err(item, "dimensions whose product fits", dims_desc(&dims)))?;

    let name_el = read_element(&mut c, item)?;
    if !matches!(name_el.typ, MI_INT8 | MI_UINT8 | MI_UTF8) {
        return Err(err(
            item,
            "an array name (miINT8)",
            format!("type {}", name_el.typ),
        ));
    }
    let name = String::from_utf8_lossy(name_el.data)
        .trim_end_matches('\0')
        .to_string();
    let item = if name.is_empty() {
        item.to_string()
    } else if depth == 0 {
        format!("variable '{name}'")
    } else {
        format!("{item}.{name}")
    };
    let item = item.as_str();

    let value = match class {
        6..=15 => {
            let re = read_element(&mut c, item)?;
            ctx.spend(re.data.len() / type_size(re.typ).unwrap_or(1), item)?;
            let values = to_f64(re.typ, re.data, big_endian, item)?;
            if values.len() != count {
                return Err(err(
                    item,
                    format!("{count} values for dimensions {}", dims_desc(&dims)),
                    format!("{} values", values.len()),
                ));
            }
            if complex {
                // The imaginary part must be present and well formed, but is dropped.
                read_element(&mut c, item)?;
            }
            MatValue::Numeric {
                dims,
                data: values,
                complex,
            }
        }
        MX_CHAR => {
            let el = read_element(&mut c, item)?;
            let text = decode_text(el.typ, el.data, big_endian, item)?;
            MatValue::Char { dims, text }
        }
        MX_STRUCT => {
            let len_el = read_element(&mut c, item)?;
            let name_len = to_f64(len_el.typ, len_el.data, big_endian, item)?;
            let name_len = match name_len.as_slice() {
                [n] if *n >= 0.0 && n.fract() == 0.0 => *n as usize,
                other => return Err(err(item, "one field-name length", format!("{other:?}"))),
            };
            let names_el = read_element(&mut c, item)?;
            let fields: Vec<String> = if name_len == 0 {
                Vec::new()
            } else {
                if !names_el.data.len().is_multiple_of(name_len) {
                    return Err(err(
                        item,
                        format!("field names of {name_len} bytes each"),
                        format!("{} bytes", names_el.data.len()),
                    ));
                }
                names_el
                    .data
                    .chunks_exact(name_len)
                    .map(|n| {
                        String::from_utf8_lossy(n)
                            .split('\0')
                            .next()
                            .unwrap_or_default()
                            .to_string()
                    })
                    .collect()
            };
            let n = count
                .checked_mul(fields.len())
                .ok_or_else(|| err(item, "a struct array whose size fits", dims_desc(&dims)))?;
            let mut values = Vec::new();
            for i in 0..n {
                let field_item = format!("{item}.{}", fields[i % fields.len()]);
                values.push(parse_child(&mut c, &field_item, depth, ctx)?);
            }
            MatValue::Struct {
                dims,
                fields,
                values,
            }
        }
        MX_CELL => {
            let mut values = Vec::new();
            for i in 0..count {
                let cell_item = format!("{item}{{{}}}", i + 1);
                values.push(parse_child(&mut c, &cell_item, depth, ctx)?);
            }
            MatValue::Cell { dims, values }
        }
        other => MatValue::Skipped { class: other },
    };
    Ok((name, value))
}

/// A struct field or cell: an `miMATRIX` sub-element.
fn parse_child(
    c: &mut Cur<'_>,
    item: &str,
    depth: usize,
    ctx: &Ctx<'_>,
) -> Result<MatValue, MatError> {
    let el = read_element(c, item)?;
    if el.typ != MI_MATRIX {
        return Err(err(item, "an miMATRIX element", format!("type {}", el.typ)));
    }
    parse_matrix(el.data, c.big_endian, item, depth + 1, ctx).map(|(_, v)| v)
}

/// Bytes per value of a numeric data type.
fn type_size(typ: u32) -> Option<usize> {
    match typ {
        MI_INT8 | MI_UINT8 => Some(1),
        MI_INT16 | MI_UINT16 => Some(2),
        MI_INT32 | MI_UINT32 | MI_SINGLE => Some(4),
        MI_DOUBLE | MI_INT64 | MI_UINT64 => Some(8),
        _ => None,
    }
}

/// Convert a numeric data element to `f64`s.
fn to_f64(typ: u32, data: &[u8], be: bool, item: &str) -> Result<Vec<f64>, MatError> {
    fn conv<const N: usize>(data: &[u8], be: bool, f: impl Fn([u8; N], bool) -> f64) -> Vec<f64> {
        data.chunks_exact(N)
            .map(|ch| {
                let mut a = [0u8; N];
                a.copy_from_slice(ch);
                f(a, be)
            })
            .collect()
    }
    let Some(size) = type_size(typ) else {
        return Err(err(
            item,
            "numeric data (miINT8..miUINT64, miSINGLE, miDOUBLE)",
            format!("data type {typ}"),
        ));
    };
    if !data.len().is_multiple_of(size) {
        return Err(err(
            item,
            format!("a multiple of {size} bytes"),
            format!("{} bytes", data.len()),
        ));
    }
    macro_rules! num {
        ($t:ty, $n:literal) => {
            conv::<$n>(data, be, |a, be| {
                (if be {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            })
        };
    }
    Ok(match typ {
        MI_INT8 => num!(i8, 1),
        MI_UINT8 => num!(u8, 1),
        MI_INT16 => num!(i16, 2),
        MI_UINT16 => num!(u16, 2),
        MI_INT32 => num!(i32, 4),
        MI_UINT32 => num!(u32, 4),
        MI_SINGLE => num!(f32, 4),
        MI_DOUBLE => num!(f64, 8),
        MI_INT64 => num!(i64, 8),
        _ => num!(u64, 8),
    })
}

/// Decode the data of a char array.
fn decode_text(typ: u32, data: &[u8], be: bool, item: &str) -> Result<String, MatError> {
    let units = |n: usize| {
        data.chunks_exact(n).map(move |c| {
            if n == 2 {
                let a = [c[0], c[1]];
                u32::from(if be {
                    u16::from_be_bytes(a)
                } else {
                    u16::from_le_bytes(a)
                })
            } else {
                let a = [c[0], c[1], c[2], c[3]];
                if be {
                    u32::from_be_bytes(a)
                } else {
                    u32::from_le_bytes(a)
                }
            }
        })
    };
    match typ {
        MI_INT8 | MI_UINT8 | MI_UTF8 => Ok(String::from_utf8_lossy(data).into_owned()),
        MI_UINT16 | MI_INT16 | MI_UTF16 => {
            let u: Vec<u16> = units(2).map(|u| u as u16).collect();
            Ok(String::from_utf16_lossy(&u))
        }
        MI_UINT32 | MI_INT32 | MI_UTF32 => Ok(units(4)
            .map(|u| char::from_u32(u).unwrap_or(char::REPLACEMENT_CHARACTER))
            .collect()),
        other => Err(err(
            item,
            "character data (miUINT16, miUTF8, ...)",
            format!("data type {other}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Vec<u8> {
        let mut h = vec![b' '; 128];
        h[..10].copy_from_slice(b"MATLAB 5.0");
        h[124..126].copy_from_slice(&0x0100u16.to_le_bytes());
        h[126..128].copy_from_slice(b"IM");
        h
    }

    /// A v7.3 file (HDF5 inside) is refused saying how to save a readable one.
    #[test]
    fn v73_is_refused_with_the_way_out() {
        let mut h = vec![b' '; 512];
        h[..19].copy_from_slice(b"MATLAB 7.3 MAT-file");
        h[124..126].copy_from_slice(&0x0200u16.to_le_bytes());
        h[126..128].copy_from_slice(b"IM");
        let e = check_header(&h).unwrap_err().to_string();
        assert!(e.contains("v7.3") && e.contains("-v7"), "{e}");
        assert_eq!(check_header(&header()).ok(), Some(false));
    }

    fn el(typ: u32, data: &[u8]) -> Vec<u8> {
        let mut v = typ.to_le_bytes().to_vec();
        v.extend((data.len() as u32).to_le_bytes());
        v.extend(data);
        while !v.len().is_multiple_of(8) {
            v.push(0);
        }
        v
    }

    fn matrix(class: u8, dims: &[i32], name: &str, body: &[u8]) -> Vec<u8> {
        let mut m = el(MI_UINT32, &[class, 0, 0, 0, 0, 0, 0, 0]);
        let d: Vec<u8> = dims.iter().flat_map(|d| d.to_le_bytes()).collect();
        m.extend(el(MI_INT32, &d));
        m.extend(el(MI_INT8, name.as_bytes()));
        m.extend(body);
        el(MI_MATRIX, &m)
    }

    #[test]
    fn small_elements_structs_and_compression() {
        // A struct s with fields a (int16 [1 2 3] as a small element? no: 6 bytes > 4)
        // and b (uint8 7, small element), compressed.
        let a = matrix(6, &[1, 3], "", &el(MI_INT16, &[1, 0, 2, 0, 3, 0]));
        let mut small = ((1u32 << 16) | MI_UINT8).to_le_bytes().to_vec();
        small.extend([7, 0, 0, 0]);
        let b = matrix(6, &[1, 1], "", &small);
        let mut body = Vec::new();
        let mut len_el = ((4u32 << 16) | MI_INT32).to_le_bytes().to_vec();
        len_el.extend(8i32.to_le_bytes());
        body.extend(len_el);
        body.extend(el(MI_INT8, b"a\0\0\0\0\0\0\0b\0\0\0\0\0\0\0"));
        body.extend(a);
        body.extend(b);
        let s = matrix(MX_STRUCT, &[1, 1], "s", &body);
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut z, &s).unwrap();
        let z = z.finish().unwrap();
        let mut file = header();
        file.extend(MI_COMPRESSED.to_le_bytes());
        file.extend((z.len() as u32).to_le_bytes());
        file.extend(&z);
        let chars = matrix(MX_CHAR, &[1, 2], "c", &el(MI_UINT16, &[b'h', 0, b'i', 0]));
        file.extend(chars);
        let m = parse(&file, &MatOptions::default()).unwrap();
        let s = m.get("s").unwrap();
        assert_eq!(s.field("a").unwrap().numeric().unwrap(), &[1.0, 2.0, 3.0]);
        assert_eq!(s.field("b").unwrap().numeric().unwrap(), &[7.0]);
        assert_eq!(
            m.get("c"),
            Some(&MatValue::Char {
                dims: vec![1, 2],
                text: "hi".into()
            })
        );
        // Every truncation is an error, never a panic.
        for n in 0..file.len() {
            let _ = parse(&file[..n], &MatOptions::default());
        }
        // The decompression cap holds.
        let tight = MatOptions {
            max_decompressed_bytes: 16,
            ..MatOptions::default()
        };
        let e = parse(&file, &tight).unwrap_err();
        assert!(e.expected.contains("at most 16 bytes"), "{e}");
    }

    #[test]
    fn big_endian_files_read() {
        let mut f = header();
        f[126..128].copy_from_slice(b"MI");
        let be_el = |typ: u32, data: &[u8]| {
            let mut v = typ.to_be_bytes().to_vec();
            v.extend((data.len() as u32).to_be_bytes());
            v.extend(data);
            while !v.len().is_multiple_of(8) {
                v.push(0);
            }
            v
        };
        let mut m = be_el(MI_UINT32, &[0, 0, 0, 6, 0, 0, 0, 0]);
        let dims: Vec<u8> = [2i32, 1].iter().flat_map(|d| d.to_be_bytes()).collect();
        m.extend(be_el(MI_INT32, &dims));
        m.extend(be_el(MI_INT8, b"x"));
        let vals: Vec<u8> = [1.5f64, -2.0]
            .iter()
            .flat_map(|d| d.to_be_bytes())
            .collect();
        m.extend(be_el(MI_DOUBLE, &vals));
        f.extend(be_el(MI_MATRIX, &m));
        let parsed = parse(&f, &MatOptions::default()).unwrap();
        assert_eq!(parsed.get("x").unwrap().numeric().unwrap(), &[1.5, -2.0]);
    }

    #[test]
    fn lying_lengths_are_errors() {
        let mut file = header();
        file.extend(MI_MATRIX.to_le_bytes());
        file.extend(u32::MAX.to_le_bytes());
        let e = parse(&file, &MatOptions::default()).unwrap_err();
        assert!(e.got.contains("bytes left"), "{e}");
        let mut file = header();
        file.extend(matrix(6, &[1000, 1000], "x", &el(MI_DOUBLE, &[0; 8])));
        let e = parse(&file, &MatOptions::default()).unwrap_err();
        assert_eq!(e.item, "variable 'x'");
        assert!(e.expected.contains("1000000 values"), "{e}");
    }
}
