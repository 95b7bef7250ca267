//! Page compression for the Parquet tables: what polars-parquet's `Compressor` does, but
//! with one zstd compression context per thread, reused page after page, instead of a
//! context created (and its tables set up) for every page. A zstd frame depends only on
//! the input, the level and the library version, not on the context's history, so every
//! page is the same, byte for byte (tested against polars' own compressor). Codecs other
//! than zstd, and dictionary pages, go through polars' `compress`.

use std::cell::RefCell;

use polars_parquet::parquet::CowBuffer;
use polars_parquet::parquet::error::{ParquetError, ParquetResult};
use polars_parquet::parquet::page::{CompressedDataPage, DataPageHeader};
use polars_parquet::parquet::write::compress;
use polars_parquet::write::{CompressedPage, CompressionOptions, FallibleStreamingIterator, Page};

thread_local! {
    /// This thread's zstd context and the level it is set to.
    static ZSTD: RefCell<Option<(i32, zstd::bulk::Compressor<'static>)>> =
        const { RefCell::new(None) };
}

/// Appends the zstd frame of `input` at `level` to `out`, with this thread's context.
fn zstd_into(level: i32, input: &[u8], out: &mut Vec<u8>) -> ParquetResult<()> {
    let io = |e: std::io::Error| ParquetError::OutOfSpec(format!("zstd: {e}"));
    ZSTD.with(|cell| {
        let mut cell = cell.borrow_mut();
        let ctx = match &mut *cell {
            Some((l, ctx)) if *l == level => ctx,
            slot => {
                &mut slot
                    .insert((level, zstd::bulk::Compressor::new(level).map_err(io)?))
                    .1
            }
        };
        let old_len = out.len();
        out.resize(old_len + zstd::zstd_safe::compress_bound(input.len()), 0);
        let written = ctx
            .compress_to_buffer(input, &mut out[old_len..])
            .map_err(io)?;
        out.truncate(old_len + written);
        Ok(())
    })
}

/// One page compressed as polars-parquet's `compress` does it.
fn compress_page(page: Page, compression: CompressionOptions) -> ParquetResult<CompressedPage> {
    let (CompressionOptions::Zstd(level), Page::Data(page)) = (compression, &page) else {
        return compress(page, Vec::new(), compression);
    };
    let level = level.map(|v| v.compression_level()).unwrap_or_default();
    let buffer = page.buffer();
    let mut out = Vec::new();
    match page.header() {
        DataPageHeader::V1(_) => zstd_into(level, buffer, &mut out)?,
        DataPageHeader::V2(h) => {
            let levels =
                (h.repetition_levels_byte_length + h.definition_levels_byte_length) as usize;
            let (head, values) = buffer.split_at(levels.min(buffer.len()));
            out.extend_from_slice(head);
            zstd_into(level, values, &mut out)?;
        }
    }
    let num_rows = page
        .num_rows()
        .ok_or_else(|| ParquetError::OutOfSpec("a data page without its row count".into()))?;
    Ok(CompressedPage::Data(CompressedDataPage::new(
        page.header().clone(),
        CowBuffer::Owned(out),
        compression.into(),
        buffer.len(),
        page.descriptor.clone(),
        num_rows,
    )))
}

/// The pages of one column chunk, compressed one at a time as the writer asks for them.
pub(super) struct PageCompressor<I> {
    pages: I,
    compression: CompressionOptions,
    current: Option<CompressedPage>,
}

impl<I> PageCompressor<I> {
    pub(super) fn new(pages: I, compression: CompressionOptions) -> Self {
        Self {
            pages,
            compression,
            current: None,
        }
    }
}

impl<I: Iterator<Item = ParquetResult<Page>>> FallibleStreamingIterator for PageCompressor<I> {
    type Item = CompressedPage;
    type Error = ParquetError;

    fn advance(&mut self) -> ParquetResult<()> {
        self.current = match self.pages.next() {
            Some(page) => Some(compress_page(page?, self.compression)?),
            None => None,
        };
        Ok(())
    }

    fn get(&self) -> Option<&CompressedPage> {
        self.current.as_ref()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use polars::error::PolarsError;
    use polars_arrow::array::{Array, PrimitiveArray, Utf8Array};
    use polars_arrow::datatypes::{ArrowSchema, Field};
    use polars_parquet::write::{
        Compressor, DynIter, DynStreamingIterator, Encoding, FileWriter, StatisticsOptions,
        Version, WriteOptions, ZstdLevel, array_to_columns, to_parquet_schema,
    };

    /// A Parquet file of `arrays` (one column each), written in memory in two row groups,
    /// its pages compressed by polars' compressor or by ours.
    fn file_of(
        arrays: &[Box<dyn Array>],
        compression: CompressionOptions,
        version: Version,
        ours: bool,
    ) -> Vec<u8> {
        let fields = (0..arrays.len())
            .map(|k| Field::new(format!("c{k}").into(), arrays[k].dtype().clone(), true));
        let schema = ArrowSchema::from_iter(fields);
        let parquet = to_parquet_schema(&schema).unwrap();
        let types = parquet.fields().to_vec();
        let opts = WriteOptions {
            statistics: StatisticsOptions::default(),
            version,
            compression,
            data_page_size: Some(4096),
        };
        let mut w = FileWriter::new_with_parquet_schema(Vec::new(), schema, parquet, opts);
        for _ in 0..2 {
            let mut columns = Vec::new();
            for (a, ty) in arrays.iter().zip(&types) {
                let pages = array_to_columns(a.clone(), ty.clone(), opts, &[Encoding::Plain]);
                for pages in pages.unwrap() {
                    let pages =
                        pages.map(|p| p.map_err(|e| ParquetError::OutOfSpec(e.to_string())));
                    let it: DynStreamingIterator<_, _> = if ours {
                        DynStreamingIterator::new(PageCompressor::new(pages, compression))
                    } else {
                        DynStreamingIterator::new(Compressor::new(pages, compression, Vec::new()))
                    };
                    columns.push(Ok::<_, PolarsError>(DynStreamingIterator::new(it.map_err(
                        |e: ParquetError| PolarsError::ComputeError(e.to_string().into()),
                    ))));
                }
            }
            w.write(arrays[0].len() as u64, DynIter::new(columns.into_iter()))
                .unwrap();
        }
        w.end(None).unwrap();
        w.into_inner()
    }

    /// Floats with and without nulls and strings, several pages per column chunk, two row
    /// groups, data pages V1 and V2, zstd at its default and at two levels (this thread's
    /// context reused across them, the columns and the files), and lz4 through polars' own
    /// path: the same file, byte for byte, as with polars' compressor.
    #[test]
    fn files_equal_those_of_polars_compressor() {
        let n = 20_000;
        let dense: Vec<f64> = (0..n).map(|i| (i as f64 * 0.01).sin()).collect();
        let sparse: Vec<Option<f64>> = dense
            .iter()
            .enumerate()
            .map(|(i, v)| (i % 7 != 0).then_some(*v))
            .collect();
        let arrays: Vec<Box<dyn Array>> = vec![
            Box::new(PrimitiveArray::<f64>::from_vec(dense)),
            Box::new(PrimitiveArray::<f64>::from(sparse)),
            Box::new(Utf8Array::<i64>::from_iter_values(
                (0..n).map(|i| format!("row {i}")),
            )),
        ];
        let codecs = [
            CompressionOptions::Zstd(None),
            CompressionOptions::Zstd(Some(ZstdLevel::try_new(3).unwrap())),
            CompressionOptions::Zstd(Some(ZstdLevel::try_new(9).unwrap())),
            CompressionOptions::Lz4Raw,
        ];
        for version in [Version::V1, Version::V2] {
            for c in codecs {
                let want = file_of(&arrays, c, version, false);
                let got = file_of(&arrays, c, version, true);
                assert!(
                    got == want,
                    "{c:?} {version:?}: {} against {} bytes",
                    got.len(),
                    want.len()
                );
            }
        }
    }
}
