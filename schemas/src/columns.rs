//! Column access on struct payloads, with errors that name the message kind and field.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, AsArray, BooleanArray, FixedSizeListArray, Float32Array, Float64Array,
    ListArray, StringArray, StructArray, UInt32Array,
};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Field, Fields};

use crate::{Result, SchemaError};

/// Reads the columns of a struct payload.
pub(crate) struct Columns<'a> {
    kind: &'static str,
    array: &'a StructArray,
}

impl<'a> Columns<'a> {
    /// Downcasts `array` to a struct array, checking the row count when `rows` is given.
    pub fn new(kind: &'static str, array: &'a dyn Array, fields: &Fields) -> Result<Self> {
        let Some(s) = array.as_struct_opt() else {
            return Err(SchemaError::WrongType {
                kind,
                expected: DataType::Struct(fields.clone()).to_string(),
                actual: array.data_type().clone(),
            });
        };
        if s.null_count() > 0 {
            let row = (0..s.len()).find(|&i| s.is_null(i)).unwrap_or(0);
            return Err(SchemaError::BadValue {
                kind,
                field: "rows",
                row,
                reason: "row is null".into(),
            });
        }
        if let Some(extra) = s.fields().iter().find(|f| fields.find(f.name()).is_none()) {
            return Err(SchemaError::UnexpectedField {
                kind,
                field: extra.name().clone(),
                expected: fields
                    .iter()
                    .map(|f| f.name().as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        Ok(Self { kind, array: s })
    }

    pub fn len(&self) -> usize {
        self.array.len()
    }

    /// Requires exactly `n` rows.
    pub fn expect_rows(&self, n: usize) -> Result<()> {
        if self.len() != n {
            return Err(SchemaError::WrongShape {
                kind: self.kind,
                field: "rows",
                expected: format!("{n} row(s)"),
                actual: self.len(),
            });
        }
        Ok(())
    }

    fn column(&self, field: &'static str) -> Result<&'a ArrayRef> {
        self.array
            .column_by_name(field)
            .ok_or(SchemaError::MissingField {
                kind: self.kind,
                field,
            })
    }

    fn wrong(&self, field: &'static str, expected: &str, col: &dyn Array) -> SchemaError {
        SchemaError::WrongFieldType {
            kind: self.kind,
            field,
            expected: expected.into(),
            actual: col.data_type().clone(),
        }
    }

    fn no_nulls(&self, field: &'static str, col: &dyn Array) -> Result<()> {
        if col.null_count() > 0 {
            let row = (0..col.len()).find(|&i| col.is_null(i)).unwrap_or(0);
            return Err(SchemaError::BadValue {
                kind: self.kind,
                field,
                row,
                reason: "null is not allowed here".into(),
            });
        }
        Ok(())
    }

    pub fn f64(&self, field: &'static str) -> Result<Vec<f64>> {
        let col = self.column(field)?;
        let a = col
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or_else(|| self.wrong(field, "Float64", col))?;
        self.no_nulls(field, a)?;
        Ok(a.values().to_vec())
    }

    /// Like [`Self::f64`], and every value must be finite.
    pub fn finite_f64(&self, field: &'static str) -> Result<Vec<f64>> {
        let v = self.f64(field)?;
        self.check_finite(field, v.iter().copied())?;
        Ok(v)
    }

    pub fn check_finite(&self, field: &'static str, v: impl Iterator<Item = f64>) -> Result<()> {
        for (row, x) in v.enumerate() {
            if !x.is_finite() {
                return Err(SchemaError::BadValue {
                    kind: self.kind,
                    field,
                    row,
                    reason: format!("must be finite, got {x}"),
                });
            }
        }
        Ok(())
    }

    pub fn opt_f64(&self, field: &'static str) -> Result<Vec<Option<f64>>> {
        let col = self.column(field)?;
        let a = col
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or_else(|| self.wrong(field, "Float64", col))?;
        Ok(a.iter().collect())
    }

    pub fn f32(&self, field: &'static str) -> Result<Vec<f32>> {
        let col = self.column(field)?;
        let a = col
            .as_any()
            .downcast_ref::<Float32Array>()
            .ok_or_else(|| self.wrong(field, "Float32", col))?;
        self.no_nulls(field, a)?;
        Ok(a.values().to_vec())
    }

    pub fn u32(&self, field: &'static str) -> Result<Vec<u32>> {
        let col = self.column(field)?;
        let a = col
            .as_any()
            .downcast_ref::<UInt32Array>()
            .ok_or_else(|| self.wrong(field, "UInt32", col))?;
        self.no_nulls(field, a)?;
        Ok(a.values().to_vec())
    }

    pub fn bool(&self, field: &'static str) -> Result<Vec<bool>> {
        let col = self.column(field)?;
        let a = col
            .as_any()
            .downcast_ref::<BooleanArray>()
            .ok_or_else(|| self.wrong(field, "Boolean", col))?;
        self.no_nulls(field, a)?;
        Ok(a.iter().map(|v| v.unwrap_or(false)).collect())
    }

    pub fn utf8(&self, field: &'static str) -> Result<Vec<String>> {
        let col = self.column(field)?;
        let a = col
            .as_any()
            .downcast_ref::<StringArray>()
            .ok_or_else(|| self.wrong(field, "Utf8", col))?;
        self.no_nulls(field, a)?;
        Ok(a.iter().map(|v| v.unwrap_or_default().to_owned()).collect())
    }

    /// A `List<Float64>` column; every inner value must be non-null.
    pub fn list_f64(&self, field: &'static str) -> Result<Vec<Vec<f64>>> {
        let col = self.column(field)?;
        let a = col
            .as_any()
            .downcast_ref::<ListArray>()
            .ok_or_else(|| self.wrong(field, "List<Float64>", col))?;
        self.no_nulls(field, a)?;
        let values = a
            .values()
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or_else(|| self.wrong(field, "List<Float64>", col))?;
        self.no_nulls(field, values)?;
        let offsets = a.value_offsets();
        Ok(offsets
            .windows(2)
            .map(|w| values.values()[w[0] as usize..w[1] as usize].to_vec())
            .collect())
    }

    /// A `FixedSizeList<Float64, n>` column.
    pub fn fixed_f64(&self, field: &'static str, n: usize) -> Result<Vec<Vec<f64>>> {
        let col = self.column(field)?;
        let expected = format!("FixedSizeList<Float64, {n}>");
        let a = col
            .as_any()
            .downcast_ref::<FixedSizeListArray>()
            .ok_or_else(|| self.wrong(field, &expected, col))?;
        if a.value_length() as usize != n {
            return Err(self.wrong(field, &expected, col));
        }
        self.no_nulls(field, a)?;
        let values = a
            .values()
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or_else(|| self.wrong(field, &expected, col))?;
        self.no_nulls(field, values)?;
        Ok(values.values().chunks(n).map(<[f64]>::to_vec).collect())
    }
}

/// Assembles a struct payload from named columns (all non-nullable unless listed in `nullable`).
pub(crate) fn build_struct(
    kind: &'static str,
    fields: Fields,
    columns: Vec<ArrayRef>,
) -> Result<ArrayRef> {
    StructArray::try_new(fields, columns, None)
        .map(|s| Arc::new(s) as ArrayRef)
        .map_err(|source| SchemaError::Arrow { kind, source })
}

pub(crate) fn f64_col(v: impl IntoIterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(v))
}
pub(crate) fn opt_f64_col(v: impl IntoIterator<Item = Option<f64>>) -> ArrayRef {
    Arc::new(Float64Array::from_iter(v))
}
pub(crate) fn f32_col(v: impl IntoIterator<Item = f32>) -> ArrayRef {
    Arc::new(Float32Array::from_iter_values(v))
}
pub(crate) fn u32_col(v: impl IntoIterator<Item = u32>) -> ArrayRef {
    Arc::new(UInt32Array::from_iter_values(v))
}
pub(crate) fn bool_col(v: impl IntoIterator<Item = bool>) -> ArrayRef {
    Arc::new(BooleanArray::from_iter(v.into_iter().map(Some)))
}
pub(crate) fn utf8_col<S: AsRef<str>>(v: impl IntoIterator<Item = S>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(v))
}

/// `List<Float64>` with non-nullable items.
pub(crate) fn list_f64_type() -> DataType {
    DataType::List(Arc::new(Field::new("item", DataType::Float64, false)))
}

pub(crate) fn list_f64_col(kind: &'static str, rows: &[Vec<f64>]) -> Result<ArrayRef> {
    let values = Float64Array::from_iter_values(rows.iter().flatten().copied());
    let offsets = OffsetBuffer::from_lengths(rows.iter().map(Vec::len));
    ListArray::try_new(
        Arc::new(Field::new("item", DataType::Float64, false)),
        offsets,
        Arc::new(values),
        None,
    )
    .map(|a| Arc::new(a) as ArrayRef)
    .map_err(|source| SchemaError::Arrow { kind, source })
}

/// `FixedSizeList<Float64, n>` with non-nullable items.
pub(crate) fn fixed_f64_type(n: i32) -> DataType {
    DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Float64, false)), n)
}

pub(crate) fn fixed_f64_col(kind: &'static str, n: i32, values: &[f64]) -> Result<ArrayRef> {
    FixedSizeListArray::try_new(
        Arc::new(Field::new("item", DataType::Float64, false)),
        n,
        Arc::new(Float64Array::from_iter_values(values.iter().copied())),
        None,
    )
    .map(|a| Arc::new(a) as ArrayRef)
    .map_err(|source| SchemaError::Arrow { kind, source })
}

/// Shorthand for a non-nullable field.
pub(crate) fn field(name: &str, dt: DataType) -> Field {
    Field::new(name, dt, false)
}
