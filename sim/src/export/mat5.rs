//! A trace as a MATLAB MAT-file, level 5 (MATLAB 5.0 and later, Octave, scipy.io.loadmat), written
//! by hand: no maintained Rust crate writes MAT v5 (`matfile` 0.5 only reads numeric arrays).
//!
//! The file holds one variable per numeric column, named as the column, an N×1 double vector
//! (empty cells: NaN); the `event` text column, if any, as an N×1 cell array of char rows; and
//! three 1×1 structs with one field per column: `units` (the unit, a char row), `meanings` and
//! `timings`. Loading it: `s = load('trace.mat'); plot(s.t_s, s.y1_m); s.units.y1_m`.
//!
//! The format (MathWorks, "MAT-File Format", level 5): a 128-byte header (116 bytes of text,
//! 8 bytes of subsystem offset, version 0x0100, endian indicator `IM` for little-endian), then
//! data elements, each an 8-byte tag (type, byte count) and its data padded to 8 bytes. A variable
//! is a `miMATRIX` element holding array flags (`miUINT32`: class, flags), dimensions
//! (`miINT32`), name (`miINT8`) and the class's data: real part (`miDOUBLE`) for a double,
//! UTF-16 code units (`miUINT16`) for a char, the field-name length, names and one `miMATRIX` per
//! field for a struct, one `miMATRIX` per cell for a cell array.

use super::{ExportError, io_err, trace_columns};
use crate::trace::TraceReader;
use std::path::Path;

/// Data types of the tags.
const MI_INT8: u32 = 1;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_DOUBLE: u32 = 9;
const MI_MATRIX: u32 = 14;
/// Array classes.
const MX_CELL: u8 = 1;
const MX_STRUCT: u8 = 2;
const MX_CHAR: u8 = 4;
const MX_DOUBLE: u8 = 6;

/// Longest variable name MATLAB accepts (`namelengthmax`).
pub const MAX_NAME: usize = 63;
/// Field-name slot of the structs [bytes]: names up to 63 characters and their NUL.
const FIELD_SLOT: usize = 64;

/// A MAT v5 value (the classes this writer uses).
#[derive(Clone, Debug, PartialEq)]
pub enum MatValue {
    /// A column vector of doubles (N×1).
    Column(Vec<f64>),
    /// A char row (1×len, UTF-16 code units).
    Text(String),
    /// A 1×1 struct: fields in order.
    Struct(Vec<(String, MatValue)>),
    /// An N×1 cell array.
    Cells(Vec<MatValue>),
}

/// Whether `name` is a MATLAB identifier: a letter, then letters, digits or `_`, at most
/// [`MAX_NAME`] characters.
pub fn is_matlab_name(name: &str) -> bool {
    let mut c = name.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic())
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
        && name.len() <= MAX_NAME
}

fn push_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}

fn pad8(b: &mut Vec<u8>) {
    while !b.len().is_multiple_of(8) {
        b.push(0);
    }
}

/// One data element: tag and data, padded to 8 bytes.
fn element(b: &mut Vec<u8>, ty: u32, data: &[u8]) {
    push_u32(b, ty);
    push_u32(b, data.len() as u32);
    b.extend_from_slice(data);
    pad8(b);
}

/// A `miMATRIX` element named `name` holding `v`.
fn matrix(b: &mut Vec<u8>, name: &str, v: &MatValue) {
    let mut body = Vec::new();
    let (class, dims): (u8, [u32; 2]) = match v {
        MatValue::Column(x) => (MX_DOUBLE, [x.len() as u32, 1]),
        MatValue::Text(s) => (MX_CHAR, [1, s.encode_utf16().count() as u32]),
        MatValue::Struct(_) => (MX_STRUCT, [1, 1]),
        MatValue::Cells(c) => (MX_CELL, [c.len() as u32, 1]),
    };
    let mut flags = Vec::new();
    push_u32(&mut flags, class as u32);
    push_u32(&mut flags, 0);
    element(&mut body, MI_UINT32, &flags);
    let mut d = Vec::new();
    push_u32(&mut d, dims[0]);
    push_u32(&mut d, dims[1]);
    element(&mut body, MI_INT32, &d);
    element(&mut body, MI_INT8, name.as_bytes());
    match v {
        MatValue::Column(x) => {
            let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
            element(&mut body, MI_DOUBLE, &bytes);
        }
        MatValue::Text(s) => {
            let bytes: Vec<u8> = s.encode_utf16().flat_map(|u| u.to_le_bytes()).collect();
            element(&mut body, MI_UINT16, &bytes);
        }
        MatValue::Struct(fields) => {
            element(&mut body, MI_INT32, &(FIELD_SLOT as u32).to_le_bytes());
            let mut names = Vec::with_capacity(fields.len() * FIELD_SLOT);
            for (n, _) in fields {
                let mut slot = [0u8; FIELD_SLOT];
                let k = n.len().min(FIELD_SLOT - 1);
                slot[..k].copy_from_slice(&n.as_bytes()[..k]);
                names.extend_from_slice(&slot);
            }
            element(&mut body, MI_INT8, &names);
            for (_, f) in fields {
                matrix(&mut body, "", f);
            }
        }
        MatValue::Cells(cells) => {
            for c in cells {
                matrix(&mut body, "", c);
            }
        }
    }
    element(b, MI_MATRIX, &body);
}

/// The bytes of a MAT v5 file holding `vars` (names must be [`is_matlab_name`]s; struct field
/// names too). `description` goes into the header text (cut at 116 bytes).
pub fn encode(description: &str, vars: &[(String, MatValue)]) -> Vec<u8> {
    let mut b = Vec::new();
    let mut text = format!("MATLAB 5.0 MAT-file, {description}").into_bytes();
    text.truncate(116);
    text.resize(116, b' ');
    b.extend_from_slice(&text);
    b.extend_from_slice(&[0u8; 8]);
    b.extend_from_slice(&0x0100u16.to_le_bytes());
    b.extend_from_slice(b"IM");
    for (name, v) in vars {
        matrix(&mut b, name, v);
    }
    b
}

/// What [`write`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct MatSummary {
    /// Numeric columns written as variables.
    pub columns: usize,
    /// Rows of each.
    pub rows: usize,
}

/// Writes the trace at `trace_path` as a MAT v5 file at `out` ([module docs](self)).
pub fn write(trace_path: &Path, out: &Path) -> Result<MatSummary, ExportError> {
    let trace = TraceReader::open(trace_path)?;
    let cols = trace_columns(trace_path, trace.names())?;
    let bad = |message: String| ExportError::Content {
        path: trace_path.display().to_string(),
        message,
    };
    let mut vars: Vec<(String, MatValue)> = Vec::new();
    let (mut units, mut meanings, mut timings) = (Vec::new(), Vec::new(), Vec::new());
    let mut numeric = 0;
    for c in &cols {
        if !is_matlab_name(&c.name) {
            return Err(bad(format!(
                "column `{}` is not a MATLAB name (a letter, then letters, digits or _, at most \
                 {MAX_NAME} characters)",
                c.name
            )));
        }
        if ["units", "meanings", "timings"].contains(&c.name.as_str()) {
            return Err(bad(format!(
                "column `{}` would clash with the dictionary's struct of that name",
                c.name
            )));
        }
        let v = if c.unit == "text" {
            let cells = trace.text_column(&c.name).unwrap_or_default();
            MatValue::Cells(cells.iter().map(|s| MatValue::Text(s.clone())).collect())
        } else {
            numeric += 1;
            MatValue::Column(trace.require(&c.name)?.to_vec())
        };
        vars.push((c.name.clone(), v));
        units.push((c.name.clone(), MatValue::Text(c.unit.clone())));
        meanings.push((c.name.clone(), MatValue::Text(c.meaning.clone())));
        timings.push((c.name.clone(), MatValue::Text(c.timing.clone())));
    }
    vars.push(("units".into(), MatValue::Struct(units)));
    vars.push(("meanings".into(), MatValue::Struct(meanings)));
    vars.push(("timings".into(), MatValue::Struct(timings)));
    let desc = format!(
        "rig trace {} ({} rows; SI units, see units/meanings/timings)",
        trace_path
            .file_name()
            .map_or(String::new(), |f| f.to_string_lossy().into_owned()),
        trace.len()
    );
    std::fs::write(out, encode(&desc, &vars)).map_err(io_err(out, controller::FileOp::Write))?;
    Ok(MatSummary {
        columns: numeric,
        rows: trace.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The format's bytes, checked against the specification by hand: a 2×1 double `x`.
    #[test]
    fn a_double_column_has_the_documented_bytes() {
        let b = encode("t", &[("x".into(), MatValue::Column(vec![1.0, -2.5]))]);
        assert_eq!(b.len(), 128 + 8 + 16 + 16 + 16 + 8 + 16);
        assert_eq!(&b[..22], b"MATLAB 5.0 MAT-file, t");
        assert_eq!(&b[124..128], &[0x00, 0x01, b'I', b'M']);
        let u32_at = |k: usize| u32::from_le_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
        assert_eq!((u32_at(128), u32_at(132)), (MI_MATRIX, 72));
        assert_eq!((u32_at(136), u32_at(140), u32_at(144)), (MI_UINT32, 8, 6));
        assert_eq!((u32_at(152), u32_at(156)), (MI_INT32, 8));
        assert_eq!((u32_at(160), u32_at(164)), (2, 1));
        assert_eq!((u32_at(168), u32_at(172), b[176]), (MI_INT8, 1, b'x'));
        assert_eq!((u32_at(184), u32_at(188)), (MI_DOUBLE, 16));
        assert_eq!(&b[192..200], &1.0f64.to_le_bytes());
        assert_eq!(&b[200..208], &(-2.5f64).to_le_bytes());
    }

    /// The independent reader (`matfile`) reads every double back, across structs and cells it
    /// skips by their byte counts.
    #[test]
    fn an_independent_reader_reads_the_doubles() {
        let vars = vec![
            ("a".to_string(), MatValue::Column(vec![0.5, f64::NAN, 3.0])),
            (
                "s".to_string(),
                MatValue::Struct(vec![
                    ("a".into(), MatValue::Text("m/s θ".into())),
                    ("b".into(), MatValue::Column(vec![7.0])),
                ]),
            ),
            (
                "c".to_string(),
                MatValue::Cells(vec![
                    MatValue::Text("".into()),
                    MatValue::Text("x=1".into()),
                ]),
            ),
            ("long_name_b2".to_string(), MatValue::Column(vec![-1e-9])),
        ];
        let bytes = encode("test", &vars);
        let f = matfile::MatFile::parse(bytes.as_slice()).unwrap();
        let a = f.find_by_name("a").unwrap();
        assert_eq!(a.size(), &vec![3, 1]);
        match a.data() {
            matfile::NumericData::Double { real, imag } => {
                assert!(imag.is_none());
                assert_eq!(real[0], 0.5);
                assert!(real[1].is_nan());
                assert_eq!(real[2], 3.0);
            }
            d => panic!("{d:?}"),
        }
        let b = f.find_by_name("long_name_b2").unwrap();
        assert!(
            matches!(b.data(), matfile::NumericData::Double { real, .. } if real == &vec![-1e-9])
        );
    }

    #[test]
    fn names_are_checked() {
        assert!(is_matlab_name("y1_m"));
        assert!(is_matlab_name("b11_mm_per_v"));
        assert!(!is_matlab_name("1y"));
        assert!(!is_matlab_name("_x"));
        assert!(!is_matlab_name("a-b"));
        assert!(!is_matlab_name(&"x".repeat(64)));
    }
}
