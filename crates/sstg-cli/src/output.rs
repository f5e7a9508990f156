//! Printing query results: a pretty table, CSV, JSON or Parquet.

use std::io::Write;

use anyhow::Result;
use arrow::datatypes::SchemaRef;
use arrow::record_batch::RecordBatch;

/// How results are printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// A boxed table for the terminal.
    Table,
    /// CSV with a header row.
    Csv,
    /// A JSON array of objects, one per row.
    Json,
    /// Parquet (zstd), to standard output: `sstg sql ... --format parquet > result.parquet`.
    Parquet,
}

/// Writes `batches` to `out` as a boxed table for the terminal (an empty result still prints its header), text
/// cells escaped ([`printable`]). The other formats stream ([`StreamWriter`]).
pub fn write_table(out: &mut dyn Write, schema: &SchemaRef, batches: &[RecordBatch]) -> Result<()> {
    let text = if batches.iter().all(|b| b.num_rows() == 0) {
        arrow::util::pretty::pretty_format_batches(&[RecordBatch::new_empty(schema.clone())])?
    } else {
        let shown = batches.iter().map(printable).collect::<Result<Vec<_>>>()?;
        arrow::util::pretty::pretty_format_batches(&shown)?
    };
    writeln!(out, "{text}")?;
    Ok(())
}

/// Writes a result batch by batch in csv, json or parquet, holding one batch (parquet: one row group) at a time.
pub enum StreamWriter<W: Write + Send> {
    /// CSV with a header row.
    Csv(arrow::csv::Writer<W>, bool),
    /// A JSON array, and whether a row was written.
    Json(arrow::json::ArrayWriter<W>, bool),
    /// Parquet (zstd).
    Parquet(parquet::arrow::ArrowWriter<W>),
}

impl<W: Write + Send> StreamWriter<W> {
    /// A writer of `format` (not the table format, which needs every row to size its columns) into `out`.
    pub fn new(out: W, schema: &SchemaRef, format: Format) -> Result<Self> {
        Ok(match format {
            Format::Csv => Self::Csv(arrow::csv::WriterBuilder::new().with_header(true).build(out), false),
            Format::Json => Self::Json(arrow::json::ArrayWriter::new(out), false),
            Format::Parquet => {
                let props = parquet::file::properties::WriterProperties::builder()
                    .set_compression(parquet::basic::Compression::ZSTD(parquet::basic::ZstdLevel::default()))
                    .build();
                Self::Parquet(parquet::arrow::ArrowWriter::try_new(out, schema.clone(), Some(props))?)
            }
            Format::Table => anyhow::bail!("the table format is not streamed"),
        })
    }

    /// Writes one batch.
    pub fn write(&mut self, b: &RecordBatch) -> Result<()> {
        match self {
            Self::Csv(w, any) => {
                w.write(b)?;
                *any = true;
            }
            // Empty batches are not written: the writer would open the array for them.
            Self::Json(w, any) if b.num_rows() > 0 => {
                w.write(b)?;
                *any = true;
            }
            Self::Json(..) => {}
            Self::Parquet(w) => w.write(b)?,
        }
        Ok(())
    }

    /// Ends the output (an empty CSV still has its header, an empty JSON result is `[]`).
    pub fn finish(self, schema: &SchemaRef) -> Result<()> {
        match self {
            Self::Csv(mut w, any) => {
                if !any {
                    w.write(&RecordBatch::new_empty(schema.clone()))?;
                }
            }
            Self::Json(mut w, true) => {
                w.finish()?;
                writeln!(w.into_inner())?;
            }
            // Nothing was written: the array is empty (the writer is not asked, its empty output has varied).
            Self::Json(w, false) => writeln!(w.into_inner(), "[]")?,
            Self::Parquet(w) => {
                w.close()?;
            }
        }
        Ok(())
    }
}

/// `b` with the control characters, bidi overrides, newlines and tabs of its text cells escaped, for the
/// terminal: a cell's text may come from outside (an endpoint's raw answer, a bag's frame id).
fn printable(b: &RecordBatch) -> Result<RecordBatch> {
    use arrow::array::{Array, ArrayRef, StringArray};
    use arrow::datatypes::{DataType, Field, Schema};
    let mut columns: Vec<ArrayRef> = Vec::with_capacity(b.num_columns());
    let mut fields = Vec::with_capacity(b.num_columns());
    for (column, field) in b.columns().iter().zip(b.schema().fields()) {
        if !matches!(column.data_type(), DataType::Utf8 | DataType::LargeUtf8 | DataType::Utf8View) {
            columns.push(column.clone());
            fields.push(field.clone());
            continue;
        }
        let text = arrow::compute::cast(column, &DataType::Utf8)?;
        let Some(text) = text.as_any().downcast_ref::<StringArray>() else {
            columns.push(column.clone());
            fields.push(field.clone());
            continue;
        };
        let escaped: StringArray =
            text.iter().map(|v| v.map(|s| sstg_core::text::printable_cell(s).into_owned())).collect();
        columns.push(std::sync::Arc::new(escaped));
        fields.push(std::sync::Arc::new(Field::new(field.name(), DataType::Utf8, field.is_nullable())));
    }
    Ok(RecordBatch::try_new(std::sync::Arc::new(Schema::new(fields)), columns)?)
}
