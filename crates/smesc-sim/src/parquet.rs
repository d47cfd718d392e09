//! A trace written as Apache Parquet while the run records it: the CSV's columns with the same
//! names, `direction` a 64-bit integer and every other column a 64-bit float (the types
//! `pandas.read_csv` gives the CSV), in row groups of [`BATCH_ROWS`] rows, so memory stays
//! bounded whatever the length of the run. (Feature `parquet`.)

use std::fs::File;
use std::io;
use std::sync::Arc;

use crate::report::{EndState, TraceLayout, TraceRow, TraceSink};
use arrow_array::{ArrayRef, Float64Array, Int64Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;

/// Rows buffered before they go to the file as one row group.
pub const BATCH_ROWS: usize = 1 << 16;

/// Writes a trace as Parquet into a file.
pub struct ParquetSink {
    file: Option<File>,
    writer: Option<ArrowWriter<File>>,
    schema: Option<SchemaRef>,
    /// One buffer per float column, in the order of the columns (`direction` apart).
    floats: Vec<Vec<f64>>,
    direction: Vec<i64>,
    /// Where `direction` sits among the columns.
    direction_at: usize,
    layout: Option<TraceLayout>,
}

impl ParquetSink {
    /// Writes into `file`.
    #[must_use]
    pub fn new(file: File) -> Self {
        Self {
            file: Some(file),
            writer: None,
            schema: None,
            floats: Vec::new(),
            direction: Vec::new(),
            direction_at: 0,
            layout: None,
        }
    }

    fn flush_batch(&mut self) -> io::Result<()> {
        if self.direction.is_empty() {
            return Ok(());
        }
        let (Some(writer), Some(schema)) = (self.writer.as_mut(), self.schema.as_ref()) else {
            return Err(not_begun());
        };
        let width = self.floats.len() + 1;
        let mut columns: Vec<ArrayRef> = Vec::with_capacity(width);
        let mut floats = self.floats.iter_mut();
        for i in 0..width {
            if i == self.direction_at {
                columns.push(Arc::new(Int64Array::from(std::mem::take(
                    &mut self.direction,
                ))));
            } else if let Some(col) = floats.next() {
                columns.push(Arc::new(Float64Array::from(std::mem::take(col))));
            }
        }
        let batch = RecordBatch::try_new(Arc::clone(schema), columns).map_err(io::Error::other)?;
        writer.write(&batch).map_err(io::Error::other)?;
        // A row group per batch: what is written leaves memory.
        writer.flush().map_err(io::Error::other)?;
        for col in &mut self.floats {
            col.reserve(BATCH_ROWS);
        }
        self.direction.reserve(BATCH_ROWS);
        Ok(())
    }

    fn push(&mut self, values: impl Iterator<Item = f64>, direction: i64) -> io::Result<()> {
        let mut cols = self.floats.iter_mut();
        for v in values {
            cols.next().ok_or_else(not_begun)?.push(v);
        }
        self.direction.push(direction);
        if self.direction.len() >= BATCH_ROWS {
            self.flush_batch()?;
        }
        Ok(())
    }
}

impl TraceSink for ParquetSink {
    fn begin(&mut self, layout: &TraceLayout) -> io::Result<()> {
        let names = layout.columns();
        self.direction_at = names
            .iter()
            .position(|c| c == "direction")
            .expect("a trace has a direction column");
        let fields: Vec<Field> = names
            .iter()
            .map(|name| {
                let ty = if name == "direction" {
                    DataType::Int64
                } else {
                    DataType::Float64
                };
                Field::new(name, ty, false)
            })
            .collect();
        let schema: SchemaRef = Arc::new(Schema::new(fields));
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_max_row_group_row_count(Some(BATCH_ROWS))
            .build();
        let file = self.file.take().ok_or_else(not_begun)?;
        self.writer = Some(
            ArrowWriter::try_new(file, Arc::clone(&schema), Some(props))
                .map_err(io::Error::other)?,
        );
        self.schema = Some(schema);
        self.floats = vec![Vec::with_capacity(BATCH_ROWS); names.len() - 1];
        self.direction = Vec::with_capacity(BATCH_ROWS);
        self.layout = Some(*layout);
        Ok(())
    }

    fn row(&mut self, r: &TraceRow<'_>) -> io::Result<()> {
        let layout = self.layout.ok_or_else(not_begun)?;
        let y_true = layout.noisy.then(|| r.y_true.unwrap_or(f64::NAN));
        let values = [r.t, r.y]
            .into_iter()
            .chain(y_true)
            .chain([r.reference, r.e])
            .chain(r.x.iter().copied().take(layout.n))
            .chain(r.u.iter().copied().take(layout.n))
            .chain([r.signal])
            .chain(r.position.iter().copied().take(layout.position_dim()));
        self.push(values, i64::from(r.direction))
    }

    fn finish(&mut self, end: &EndState) -> io::Result<()> {
        let layout = self.layout.ok_or_else(not_begun)?;
        // As in the CSV: the noise-free y in both y columns, NaN where a step's values would be.
        let y_true = layout.noisy.then_some(end.y);
        let values = [end.t, end.y]
            .into_iter()
            .chain(y_true)
            .chain([f64::NAN, f64::NAN])
            .chain(end.x.iter().copied().take(layout.n))
            .chain(std::iter::repeat(f64::NAN).take(layout.n))
            .chain([f64::NAN])
            .chain(end.position.iter().copied().take(layout.position_dim()));
        self.push(values, 0)?;
        self.flush_batch()?;
        let writer = self.writer.take().ok_or_else(not_begun)?;
        writer.close().map_err(io::Error::other)?;
        Ok(())
    }
}

fn not_begun() -> io::Error {
    io::Error::other("a trace row was written before the trace began")
}
