//! The one error type of `feelforce-schemas`.

use arrow::datatypes::DataType;

/// Why a message could not be encoded or decoded.
///
/// Every variant names the message kind and the field (column or metadata key) at fault, so a
/// log line is enough to find the node that sent it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SchemaError {
    /// The payload's Arrow type is not the one the message kind defines.
    #[error("{kind}: expected Arrow type {expected}, got {actual}")]
    WrongType {
        /// Message kind, e.g. `image`.
        kind: &'static str,
        /// The type the schema defines.
        expected: String,
        /// The type that arrived.
        actual: DataType,
    },
    /// A struct column the message kind needs is absent.
    #[error("{kind}: missing field `{field}`")]
    MissingField {
        /// Message kind.
        kind: &'static str,
        /// Column name.
        field: &'static str,
    },
    /// A struct column that the message kind does not define (likely another kind's payload).
    #[error("{kind}: unexpected field `{field}` (the fields are: {expected})")]
    UnexpectedField {
        /// Message kind.
        kind: &'static str,
        /// The unknown column.
        field: String,
        /// The defined columns.
        expected: String,
    },
    /// A struct column has the wrong Arrow type.
    #[error("{kind}: field `{field}` must be {expected}, got {actual}")]
    WrongFieldType {
        /// Message kind.
        kind: &'static str,
        /// Column name.
        field: &'static str,
        /// Expected type, in words.
        expected: String,
        /// Actual Arrow type.
        actual: DataType,
    },
    /// A required metadata key is absent.
    #[error("{kind}: missing metadata key `{key}` (the sending node must set it)")]
    MissingMeta {
        /// Message kind.
        kind: &'static str,
        /// Metadata key.
        key: &'static str,
    },
    /// A metadata key holds a value of the wrong type or an invalid value.
    #[error("{kind}: metadata key `{key}`: {reason}")]
    BadMeta {
        /// Message kind.
        kind: &'static str,
        /// Metadata key.
        key: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The number of rows or elements does not fit the message's shape.
    #[error("{kind}: field `{field}`: expected {expected}, got {actual}")]
    WrongShape {
        /// Message kind.
        kind: &'static str,
        /// The field (or `rows`) whose length is wrong.
        field: &'static str,
        /// Expected shape, in words.
        expected: String,
        /// Actual length.
        actual: usize,
    },
    /// A value is null where the schema forbids it, or out of its valid range (NaN, negative size).
    #[error("{kind}: field `{field}` row {row}: {reason}")]
    BadValue {
        /// Message kind.
        kind: &'static str,
        /// Column name.
        field: &'static str,
        /// Row index.
        row: usize,
        /// What is wrong.
        reason: String,
    },
    /// The sender declared another message kind in `ff.kind`.
    #[error("expected a `{expected}` message, got `{actual}` (check the dataflow wiring)")]
    WrongKind {
        /// Kind the receiver decodes.
        expected: &'static str,
        /// Kind declared in metadata.
        actual: String,
    },
    /// Arrow itself refused to build an array.
    #[error("{kind}: arrow: {source}")]
    Arrow {
        /// Message kind.
        kind: &'static str,
        /// The Arrow error.
        source: arrow::error::ArrowError,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, SchemaError>;
