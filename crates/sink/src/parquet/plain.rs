//! The data pages of a required Float64 column, plain-encoded, without copying its values.
//!
//! polars-parquet encodes a Float64 column byte by byte (`flat_map` over each value's
//! `to_le_bytes`) into a fresh buffer per page: on the response table, 50 columns at the
//! full rate, that loop, the buffer's page faults and its free were the largest single
//! cost of a one-recording `simulate`. The plain encoding of a required column without
//! nulls is the values' little-endian bytes and nothing else, so on a little-endian target
//! each page here borrows its rows of the column's own memory, and an uncompressed one is
//! written from there ([`PlainPage::into_uncompressed`]: polars' compressor would copy it
//! into a buffer of its own first). The pages (headers, statistics, row ranges, buffers)
//! are the ones polars-parquet's `array_to_columns` and `compress` make, byte for byte
//! (tested against them); a column this path does not cover (nullable, NaN in a column with
//! min/max statistics, a big-endian target) is handed back for polars' path.
//!
//! An all-null Float64 column (a mass the run does not solve, an exposure figure the run
//! does not have) is written here too ([`null_f64_pages`]): polars-parquet would rebuild its
//! validity with `Bitmap::new_zeroed`, whose first call in a process zero-fills an 8 MiB
//! shared buffer, page by page (about 6 ms of page faults on a virtual machine) for a
//! column that is nothing but definition levels.

use polars::error::PolarsError;
use polars_arrow::array::PrimitiveArray;
use polars_parquet::parquet::CowBuffer;
use polars_parquet::parquet::compression::Compression;
use polars_parquet::parquet::encoding::hybrid_rle;
use polars_parquet::parquet::metadata::Descriptor;
use polars_parquet::parquet::page::{
    CompressedDataPage, DataPage, DataPageHeader, DataPageHeaderV1, DataPageHeaderV2,
};
use polars_parquet::parquet::schema::Repetition;
use polars_parquet::parquet::schema::types::PrimitiveType;
use polars_parquet::parquet::statistics::{ParquetStatistics, PrimitiveStatistics};
use polars_parquet::write::{
    CompressedPage, CompressionOptions, Encoding, FallibleStreamingIterator, Page, ParquetType,
    Version, WriteOptions,
};

/// polars-parquet's page size when `WriteOptions::data_page_size` is unset, bytes.
const DEFAULT_PAGE_SIZE: usize = 1024 * 1024;

/// One data page, its buffer borrowed from the column.
pub(super) struct PlainPage {
    header: DataPageHeader,
    buffer: CowBuffer,
    descriptor: Descriptor,
    rows: usize,
}

impl PlainPage {
    /// The page as polars-parquet's encoder makes it, to be compressed.
    pub(super) fn into_page(self) -> Page {
        Page::Data(DataPage::new(
            self.header,
            self.buffer,
            self.descriptor,
            self.rows,
        ))
    }

    /// The page as polars-parquet's `compress` makes it without compression, its buffer
    /// still the column's.
    pub(super) fn into_uncompressed(self) -> CompressedPage {
        let size = self.buffer.len();
        CompressedPage::Data(CompressedDataPage::new(
            self.header,
            self.buffer,
            Compression::Uncompressed,
            size,
            self.descriptor,
            self.rows,
        ))
    }
}

/// A column's uncompressed pages, handed to the writer one at a time.
pub(super) struct Uncompressed {
    pages: std::vec::IntoIter<PlainPage>,
    current: Option<CompressedPage>,
}

impl Uncompressed {
    pub(super) fn new(pages: Vec<PlainPage>) -> Self {
        Self {
            pages: pages.into_iter(),
            current: None,
        }
    }
}

impl FallibleStreamingIterator for Uncompressed {
    type Item = CompressedPage;
    type Error = PolarsError;

    fn advance(&mut self) -> Result<(), PolarsError> {
        self.current = self.pages.next().map(PlainPage::into_uncompressed);
        Ok(())
    }

    fn get(&self) -> Option<&CompressedPage> {
        self.current.as_ref()
    }
}

/// The pages polars-parquet would write for `values` as a required Float64 column of type
/// `type_`, or `values` back when this path does not cover the column.
pub(super) fn f64_pages(
    values: Vec<f64>,
    type_: &ParquetType,
    opts: WriteOptions,
) -> Result<Vec<PlainPage>, Vec<f64>> {
    let ParquetType::PrimitiveType(type_) = type_ else {
        return Err(values);
    };
    let stats = opts.statistics;
    let needs_min_max = opts.has_statistics() && (stats.min_value || stats.max_value);
    if !cfg!(target_endian = "little")
        || type_.field_info.repetition != Repetition::Required
        || values.is_empty()
        // NaN's place in the min/max statistics is polars' to say.
        || (needs_min_max && values.iter().fold(false, |any, v| any | v.is_nan()))
    {
        return Err(values);
    }
    let n = values.len();
    let column = PrimitiveArray::from_vec(values).values().clone();
    let Ok(bytes) = column.clone().try_transmute::<u8>() else {
        return Err(column.to_vec());
    };
    let mut pages = Vec::new();
    for (offset, len) in row_slice_ranges(n, n * size_of::<f64>(), opts) {
        let rows = &column[offset..offset + len];
        let statistics = opts.has_statistics().then(|| {
            let (min, max) = if needs_min_max {
                min_max(rows)
            } else {
                (0.0, 0.0)
            };
            PrimitiveStatistics::<f64> {
                primitive_type: type_.clone(),
                null_count: stats.null_count.then_some(0),
                distinct_count: None,
                min_value: stats.min_value.then_some(min),
                max_value: stats.max_value.then_some(max),
            }
            .serialize()
        });
        let buffer = bytes
            .clone()
            .sliced(offset * size_of::<f64>()..(offset + len) * size_of::<f64>());
        // A column without nulls or levels.
        pages.push(plain_page(
            type_,
            opts,
            (len, 0, 0),
            statistics,
            CowBuffer::Borrowed(buffer),
        ));
    }
    Ok(pages)
}

/// The pages polars-parquet would write for `rows` nulls as an optional Float64 column of
/// type `type_`: the definition levels of every row (0, hybrid-RLE encoded at one bit,
/// after a 4-byte length in V1 pages) and no values; the statistics count the nulls and
/// have no minimum or maximum. `None` when this path does not cover the column (a required
/// one, no rows): polars' path takes it.
pub(super) fn null_f64_pages(
    rows: usize,
    type_: &ParquetType,
    opts: WriteOptions,
) -> Option<Vec<PlainPage>> {
    let ParquetType::PrimitiveType(type_) = type_ else {
        return None;
    };
    if type_.field_info.repetition != Repetition::Optional || rows == 0 {
        return None;
    }
    // polars estimates a column's size from its buffers: the values and the validity bitmap.
    let byte_size = rows * size_of::<f64>() + rows.div_ceil(8);
    let mut pages = Vec::new();
    for (_, len) in row_slice_ranges(rows, byte_size, opts) {
        let mut buffer = Vec::new();
        if opts.version == Version::V1 {
            buffer.extend_from_slice(&[0; 4]);
        }
        let start = buffer.len();
        // The encoder polars runs over the validity's bits, given the same bits.
        hybrid_rle::encode::<bool, _, _>(&mut buffer, std::iter::repeat_n(false, len), 1).ok()?;
        let levels_len = buffer.len() - start;
        if opts.version == Version::V1 {
            let prefix = i32::try_from(levels_len).ok()?.to_le_bytes();
            buffer[..4].copy_from_slice(&prefix);
        }
        let stats = opts.statistics;
        let statistics = opts.has_statistics().then(|| {
            PrimitiveStatistics::<f64> {
                primitive_type: type_.clone(),
                null_count: stats.null_count.then_some(len as i64),
                distinct_count: None,
                min_value: None,
                max_value: None,
            }
            .serialize()
        });
        let levels = buffer.len();
        pages.push(plain_page(
            type_,
            opts,
            (len, len, levels),
            statistics,
            CowBuffer::Owned(buffer),
        ));
    }
    Some(pages)
}

/// One page as polars-parquet's `build_plain_page` makes it, for `(rows, nulls, levels)`:
/// its rows (each one value or null), how many are null, and the bytes of definition levels
/// at the front of `buffer` (a V2 header says how many; a V1 page's levels carry their own
/// length).
fn plain_page(
    type_: &PrimitiveType,
    opts: WriteOptions,
    (rows, nulls, levels): (usize, usize, usize),
    statistics: Option<ParquetStatistics>,
    buffer: CowBuffer,
) -> PlainPage {
    let header = match opts.version {
        Version::V1 => DataPageHeader::V1(DataPageHeaderV1 {
            num_values: rows as i32,
            encoding: Encoding::Plain.into(),
            definition_level_encoding: Encoding::Rle.into(),
            repetition_level_encoding: Encoding::Rle.into(),
            statistics,
        }),
        Version::V2 => DataPageHeader::V2(DataPageHeaderV2 {
            num_values: rows as i32,
            encoding: Encoding::Plain.into(),
            num_nulls: nulls as i32,
            num_rows: rows as i32,
            definition_levels_byte_length: levels as i32,
            repetition_levels_byte_length: 0,
            is_compressed: Some(opts.compression != CompressionOptions::Uncompressed),
            statistics,
        }),
    };
    PlainPage {
        header,
        buffer,
        descriptor: Descriptor {
            primitive_type: type_.clone(),
            max_def_level: 0,
            max_rep_level: 0,
        },
        rows,
    }
}

/// polars-parquet's split of a column chunk into pages (`row_slice_ranges`): rows per page
/// from the page size and the column's bytes per row.
fn row_slice_ranges(
    rows: usize,
    byte_size: usize,
    opts: WriteOptions,
) -> impl Iterator<Item = (usize, usize)> {
    let max_page_size = opts
        .data_page_size
        .unwrap_or(DEFAULT_PAGE_SIZE)
        .min(2usize.pow(31) - 2usize.pow(25));
    let bytes_per_row = if rows == 0 {
        0
    } else {
        ((byte_size as f64) / (rows as f64)) as usize
    };
    let rows_per_page = (max_page_size / (bytes_per_row + 1)).max(1);
    (0..rows)
        .step_by(rows_per_page)
        .map(move |offset| (offset, (offset + rows_per_page).min(rows) - offset))
}

/// The min/max statistics of rows without NaN, normalised as Parquet asks (and polars-parquet
/// does): a zero minimum is −0.0, a zero maximum +0.0.
fn min_max(rows: &[f64]) -> (f64, f64) {
    let (min, max) = rows
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    (
        if min == 0.0 { -0.0 } else { min },
        if max == 0.0 { 0.0 } else { max },
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use polars_arrow::datatypes::{ArrowDataType, Field};
    use polars_parquet::write::{
        StatisticsOptions, ZstdLevel, array_to_columns, compress, to_parquet_type,
    };

    /// The Parquet type of a Float64 column, as the tables' schemas make it.
    fn f64_type(nullable: bool) -> ParquetType {
        to_parquet_type(&Field::new("x".into(), ArrowDataType::Float64, nullable)).unwrap()
    }

    /// Null counts only: the response table's signal columns.
    fn null_counts_only() -> StatisticsOptions {
        StatisticsOptions {
            min_value: false,
            max_value: false,
            distinct_count: false,
            null_count: true,
            binary_statistics_truncate_length: None,
        }
    }

    /// No statistics at all.
    fn no_statistics() -> StatisticsOptions {
        StatisticsOptions {
            null_count: false,
            ..null_counts_only()
        }
    }

    /// A page's header (by its Debug form: every field), buffer, descriptor and row count.
    fn summary(page: &Page) -> (String, Vec<u8>, String, Option<usize>) {
        let Page::Data(p) = page else {
            panic!("a dictionary page");
        };
        (
            format!("{:?}", p.header()),
            p.buffer().to_vec(),
            format!("{:?}", p.descriptor),
            p.num_rows(),
        )
    }

    /// A compressed page's header, buffer, size, codec and row count (its descriptor is
    /// compared in the file it is written to, `files_equal_those_polars_writes`).
    fn compressed(mut page: CompressedPage) -> (String, Vec<u8>, usize, String, Option<usize>) {
        let CompressedPage::Data(p) = &mut page else {
            panic!("a dictionary page");
        };
        (
            format!("{:?}", p.header()),
            p.slice_mut().to_vec(),
            p.uncompressed_size(),
            format!("{:?}", p.compression()),
            p.num_rows(),
        )
    }

    fn polars_pages(values: &[f64], type_: &ParquetType, opts: WriteOptions) -> Vec<Page> {
        let array = PrimitiveArray::<f64>::from_vec(values.to_vec()).boxed();
        let mut columns = array_to_columns(array, type_.clone(), opts, &[Encoding::Plain]).unwrap();
        assert_eq!(columns.len(), 1);
        columns.remove(0).map(|p| p.unwrap()).collect()
    }

    /// Every statistics choice of `stats`, both page versions, uncompressed and zstd, and the
    /// default page size, plus (for short columns) a `small` one and pages of one row.
    fn option_grid(
        stats: &[StatisticsOptions],
        large: bool,
        small: Option<usize>,
    ) -> Vec<WriteOptions> {
        let sizes: &[Option<usize>] = if large {
            &[None]
        } else {
            &[None, small, Some(1)]
        };
        let mut grid = Vec::new();
        for &statistics in stats {
            for version in [Version::V1, Version::V2] {
                for compression in [
                    CompressionOptions::Uncompressed,
                    CompressionOptions::Zstd(Some(ZstdLevel::try_new(3).unwrap())),
                ] {
                    for &data_page_size in sizes {
                        grid.push(WriteOptions {
                            statistics,
                            version,
                            compression,
                            data_page_size,
                        });
                    }
                }
            }
        }
        grid
    }

    /// Our pages against polars': uncompressed, as `compress` leaves them (every byte the
    /// writer takes); to be compressed, as the pages handed to the compressor.
    fn assert_same_pages(got: Vec<PlainPage>, want: Vec<Page>, opts: WriteOptions, case: &str) {
        assert_eq!(got.len(), want.len(), "{case}");
        for (g, w) in got.into_iter().zip(want) {
            if opts.compression == CompressionOptions::Uncompressed {
                let w = compress(w, Vec::new(), opts.compression).unwrap();
                assert!(compressed(g.into_uncompressed()) == compressed(w), "{case}");
            } else {
                assert!(summary(&g.into_page()) == summary(&w), "{case}");
            }
        }
    }

    /// Lengths around the page boundaries, every statistics choice, both page versions,
    /// compressed or not, the default page size and small ones, values with both zeros,
    /// infinities, subnormals and a repeated minimum: the same pages as polars-parquet's.
    #[test]
    fn pages_equal_those_of_polars() {
        let ty = f64_type(false);
        let stats = [
            StatisticsOptions::default(),
            null_counts_only(),
            StatisticsOptions {
                min_value: true,
                max_value: false,
                distinct_count: false,
                null_count: false,
                binary_statistics_truncate_length: None,
            },
            no_statistics(),
        ];
        let specials = [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            5e-324,
            -1.5,
            -1.5,
        ];
        // The default page size holds 116 508 rows: the last two lengths are one page and two.
        for n in [1, 2, 7, 1000, 116_508, 116_509] {
            let large = n > 1000;
            let values: Vec<f64> = (0..n)
                .map(|i| {
                    if i % 97 < specials.len() {
                        specials[i % 97]
                    } else {
                        (i as f64 * 0.37).sin() * 1e-3
                    }
                })
                .collect();
            let stats = if large { &stats[..2] } else { &stats[..] };
            for opts in option_grid(stats, large, Some(4096)) {
                let want = polars_pages(&values, &ty, opts);
                let got = f64_pages(values.clone(), &ty, opts).unwrap();
                assert_same_pages(got, want, opts, &format!("n {n} {opts:?}"));
            }
        }
    }

    /// An all-null column, as `PrimitiveArray::new_null` makes it or as nulls pushed one by
    /// one: lengths around the hybrid-RLE runs (8 values) and the page boundaries, every
    /// statistics choice, both page versions, compressed or not, the default page size and
    /// small ones: the same pages as polars-parquet's.
    #[test]
    fn null_pages_equal_those_of_polars() {
        let ty = f64_type(true);
        let stats = [
            StatisticsOptions::default(),
            null_counts_only(),
            no_statistics(),
        ];
        // The default page size holds 116 508 rows of nulls (9 bytes a row, by polars'
        // estimate): the last two lengths are one page and two.
        for n in [
            1, 2, 3, 7, 8, 9, 15, 16, 17, 63, 64, 65, 1000, 116_508, 116_509,
        ] {
            let large = n > 1000;
            let arrays = [
                PrimitiveArray::<f64>::new_null(ArrowDataType::Float64, n).boxed(),
                PrimitiveArray::<f64>::from(vec![None; n]).boxed(),
            ];
            for opts in option_grid(&stats, large, Some(64)) {
                for array in &arrays {
                    let mut columns =
                        array_to_columns(array.clone(), ty.clone(), opts, &[Encoding::Plain])
                            .unwrap();
                    let want: Vec<Page> = columns.remove(0).map(|p| p.unwrap()).collect();
                    let got = null_f64_pages(n, &ty, opts).unwrap();
                    assert_same_pages(got, want, opts, &format!("n {n} {opts:?}"));
                }
            }
        }
        // Not covered: a required column, no rows.
        let opts = WriteOptions {
            statistics: StatisticsOptions::default(),
            version: Version::V1,
            compression: CompressionOptions::Uncompressed,
            data_page_size: None,
        };
        assert!(null_f64_pages(3, &f64_type(false), opts).is_none());
        assert!(null_f64_pages(0, &ty, opts).is_none());
    }

    /// Only zeros of both signs: the statistics' −0.0 minimum and +0.0 maximum, as polars'.
    #[test]
    fn zero_statistics_are_normalised_as_polars_normalises_them() {
        let ty = f64_type(false);
        let opts = WriteOptions {
            statistics: StatisticsOptions::default(),
            version: Version::V1,
            compression: CompressionOptions::Uncompressed,
            data_page_size: None,
        };
        for values in [vec![0.0, -0.0], vec![-0.0, 0.0], vec![0.0], vec![-0.0]] {
            let want = polars_pages(&values, &ty, opts);
            let got = f64_pages(values.clone(), &ty, opts).unwrap().remove(0);
            assert!(summary(&got.into_page()) == summary(&want[0]), "{values:?}");
        }
    }

    /// What this path does not cover comes back whole, for polars' path.
    #[test]
    fn uncovered_columns_are_handed_back() {
        let opts = WriteOptions {
            statistics: StatisticsOptions::default(),
            version: Version::V1,
            compression: CompressionOptions::Uncompressed,
            data_page_size: None,
        };
        let with_nan = vec![1.0, f64::NAN, 2.0];
        let back = f64_pages(with_nan.clone(), &f64_type(false), opts)
            .err()
            .unwrap();
        assert_eq!(back.len(), 3);
        assert!(back[1].is_nan() && back[0] == 1.0 && back[2] == 2.0);
        // NaN without min/max statistics is plain bytes like any other value.
        let no_min_max = WriteOptions {
            statistics: null_counts_only(),
            ..opts
        };
        let want = polars_pages(&with_nan, &f64_type(false), no_min_max);
        let got = f64_pages(with_nan.clone(), &f64_type(false), no_min_max).unwrap();
        assert!(summary(&got.into_iter().next().unwrap().into_page()) == summary(&want[0]));
        // A nullable column.
        assert_eq!(
            f64_pages(vec![1.0], &f64_type(true), opts).err().unwrap(),
            vec![1.0]
        );
        assert!(
            f64_pages(Vec::new(), &f64_type(false), opts)
                .err()
                .unwrap()
                .is_empty()
        );
    }

    /// Two row groups of two required Float64 columns (one with min/max statistics, one
    /// with null counts only, as the response table's), pages V1 and V2, through polars'
    /// encoder and compressor or through this path: the same file, byte for byte.
    #[test]
    fn files_equal_those_polars_writes() {
        use polars_arrow::datatypes::ArrowSchema;
        use polars_parquet::parquet::error::ParquetError;
        use polars_parquet::write::{
            Compressor, DynIter, DynStreamingIterator, FileWriter, to_parquet_schema,
        };
        let n = 5_000;
        let cols: Vec<Vec<f64>> = (0..2)
            .map(|k| (0..n).map(|i| ((i + k) as f64 * 0.3).cos()).collect())
            .collect();
        let schema = ArrowSchema::from_iter(
            ["t_s", "x"].map(|c| Field::new(c.into(), ArrowDataType::Float64, false)),
        );
        let parquet = to_parquet_schema(&schema).unwrap();
        let types = parquet.fields().to_vec();
        let file = |version: Version, ours: bool| {
            let base = WriteOptions {
                statistics: StatisticsOptions::default(),
                version,
                compression: CompressionOptions::Uncompressed,
                data_page_size: Some(8192),
            };
            let col_opts = [
                base,
                WriteOptions {
                    statistics: null_counts_only(),
                    ..base
                },
            ];
            let mut w = FileWriter::new_with_parquet_schema(
                Vec::new(),
                schema.clone(),
                parquet.clone(),
                base,
            );
            for _ in 0..2 {
                let mut columns = Vec::new();
                for ((values, ty), opts) in cols.iter().zip(&types).zip(col_opts) {
                    let it: DynStreamingIterator<'static, CompressedPage, PolarsError> = if ours {
                        let pages = f64_pages(values.clone(), ty, opts).unwrap();
                        DynStreamingIterator::new(Uncompressed::new(pages))
                    } else {
                        let pages = polars_pages(values, ty, opts).into_iter().map(Ok);
                        DynStreamingIterator::new(
                            Compressor::new(DynIter::new(pages), opts.compression, Vec::new())
                                .map_err(|e: ParquetError| {
                                    PolarsError::ComputeError(e.to_string().into())
                                }),
                        )
                    };
                    columns.push(Ok::<_, PolarsError>(it));
                }
                w.write(n as u64, DynIter::new(columns.into_iter()))
                    .unwrap();
            }
            w.end(None).unwrap();
            w.into_inner()
        };
        for version in [Version::V1, Version::V2] {
            let (want, got) = (file(version, false), file(version, true));
            assert!(want.len() > 2 * 2 * 8 * n, "{} bytes", want.len());
            assert!(
                got == want,
                "{version:?}: {} against {} bytes",
                got.len(),
                want.len()
            );
        }
    }
}
