//! Deterministic, atomic, hive-partitioned Parquet.
//!
//! Layout under a table directory `DIR` (a run directory or a stage's cache entry):
//!
//! ```text
//! DIR/<table>/scene_id=<scene>/part-0.parquet   partitioned tables: one file per scene, scene_id not stored in it
//! DIR/<table>/part-0.parquet                    unpartitioned tables (variants)
//! ```
//!
//! This is the hive layout DataFusion, polars (`hive_partitioning=True`) and DuckDB (`hive_partitioning=1`)
//! read, with `scene_id` recovered from the directory name. Rows are sorted by the table's key (a stable
//! order written down in each module), files use zstd, and nothing depends on the clock or the machine, so
//! the same rows give byte-identical files. A table is written into a temporary directory beside its
//! destination and renamed into place, so a crash never leaves a half-written table. A partitioned table
//! with no rows is an empty directory.

use std::fs::{self, File};
use std::path::{Path, PathBuf};

use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::table::{META_SCHEMA_VERSION, META_TABLE, PARTITION_COLUMN, Table};

/// The name of the single data file in each partition.
pub const PART_FILE: &str = "part-0.parquet";

/// Whether `scene_id` can name a partition directory: letters, digits, `.`, `_`, `-`, not starting with `.`.
pub fn is_valid_scene_id(scene_id: &str) -> bool {
    !scene_id.is_empty()
        && !scene_id.starts_with('.')
        && scene_id.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
}

/// The directory of table `T` under `dir`.
pub fn table_path<T: Table>(dir: &Path) -> PathBuf {
    dir.join(T::NAME)
}

/// The scenes of partitioned table `T` under `dir`, sorted (empty when the table is absent): for reading a large
/// table one scene at a time with [`read_table`].
pub fn partitions<T: Table>(dir: &Path) -> Result<Vec<String>> {
    let root = table_path::<T>(dir);
    if !root.is_dir() {
        return Ok(Vec::new());
    }
    let mut scenes = Vec::new();
    for entry in fs::read_dir(&root).map_err(table_io::<T>("listing", &root))? {
        let entry = entry.map_err(table_io::<T>("listing", &root))?;
        if let Some(scene) = entry.file_name().to_string_lossy().strip_prefix(&format!("{PARTITION_COLUMN}=")) {
            scenes.push(scene.to_owned());
        }
    }
    scenes.sort();
    Ok(scenes)
}

/// Writes `rows` as table `T` under `dir`, replacing any previous copy atomically.
///
/// Rows are sorted by key; a repeated key is an error, as is a scene id that cannot name a directory.
pub fn write_table<T: Table>(dir: &Path, rows: &[T]) -> Result<()> {
    let mut writer = TableWriter::<T>::begin(dir)?;
    if T::PARTITIONED {
        // Rows go to their scene's partition in the order given (a row most often of the scene before it),
        // and each partition is sorted by key, checked and encoded (and synced) on its own core; the first
        // error in scene order wins. A stable sort of unique keys: the order of one sort of every row.
        let mut by_scene: std::collections::BTreeMap<&str, Vec<&T>> = std::collections::BTreeMap::new();
        for run in rows.chunk_by(|a, b| a.partition() == b.partition()) {
            by_scene.entry(run[0].partition().unwrap_or_default()).or_default().extend(run);
        }
        let mut parts = Vec::with_capacity(by_scene.len());
        for (scene, rows) in by_scene {
            parts.push((writer.claim_dir(scene)?, rows));
        }
        let written: Vec<Result<()>> = parts
            .par_iter_mut()
            .map(|(dir, rows)| {
                rows.sort_by(|a, b| a.cmp_key(b));
                check_unique(rows)?;
                write_file::<T>(&writer.staging, &dir.join(PART_FILE), rows)
            })
            .collect();
        written.into_iter().collect::<Result<()>>()?;
    } else {
        let mut sorted: Vec<&T> = rows.iter().collect();
        sorted.par_sort_by(|a, b| a.cmp_key(b));
        check_unique(&sorted)?;
        writer.write_whole(&sorted)?;
    }
    writer.finish()
}

fn check_unique<T: Table>(sorted: &[&T]) -> Result<()> {
    match sorted.windows(2).find(|w| w[0].partition() == w[1].partition() && w[0].cmp_key(w[1]).is_eq()) {
        Some(w) => Err(Error::DuplicateKey { table: T::NAME, key: w[0].key_display(), columns: T::KEY.join(", ") }),
        None => Ok(()),
    }
}

/// A table written a partition at a time, so a stage never holds every scene's rows (ingest's `frames`): the
/// partitions go into a temporary directory beside the destination, which [`TableWriter::finish`] swaps into
/// place whole. Dropped unfinished, it removes what it wrote and the old copy stays. The files are the bytes
/// [`write_table`] writes for the same rows.
#[derive(Debug)]
pub struct TableWriter<T: Table> {
    staging: sstg_core::fsx::Staging,
    written: std::collections::BTreeSet<String>,
    table: std::marker::PhantomData<T>,
}

impl<T: Table> TableWriter<T> {
    /// Starts table `T` under `dir`.
    pub fn begin(dir: &Path) -> Result<Self> {
        let dest = table_path::<T>(dir);
        let staging = sstg_core::fsx::Staging::beside(&dest).map_err(table_io::<T>("creating", &dest))?;
        Ok(Self { staging, written: std::collections::BTreeSet::new(), table: std::marker::PhantomData })
    }

    /// Writes scene `scene`'s partition from `rows` (all of that scene; any order). A scene written twice, a
    /// row of another scene, or a repeated key is an error.
    pub fn write_partition(&mut self, scene: &str, rows: &[T]) -> Result<()> {
        if let Some(r) = rows.iter().find(|r| r.partition() != Some(scene)) {
            return Err(Error::Column {
                table: T::NAME,
                column: PARTITION_COLUMN,
                problem: format!("a row of scene {:?} in the partition of scene {scene:?}", r.partition()),
                path: None,
            });
        }
        let mut sorted: Vec<&T> = rows.iter().collect();
        sorted.sort_by(|a, b| a.cmp_key(b));
        check_unique(&sorted)?;
        if sorted.is_empty() {
            // As `write_table`: a scene without rows has no partition.
            return self.claim(scene);
        }
        self.write_sorted(scene, &sorted)
    }

    /// Records that `scene` has been written (a second write is an error).
    fn claim(&mut self, scene: &str) -> Result<()> {
        if !is_valid_scene_id(scene) {
            return Err(Error::BadSceneId { table: T::NAME, scene_id: scene.to_owned() });
        }
        if !self.written.insert(scene.to_owned()) {
            return Err(Error::Column {
                table: T::NAME,
                column: PARTITION_COLUMN,
                problem: format!("scene {scene:?} written twice"),
                path: None,
            });
        }
        Ok(())
    }

    fn write_sorted(&mut self, scene: &str, sorted: &[&T]) -> Result<()> {
        let part_dir = self.claim_dir(scene)?;
        write_file::<T>(&self.staging, &part_dir.join(PART_FILE), sorted)
    }

    /// Claims `scene` and creates its partition directory.
    fn claim_dir(&mut self, scene: &str) -> Result<PathBuf> {
        self.claim(scene)?;
        let part_dir = self.staging.path().join(format!("{PARTITION_COLUMN}={scene}"));
        fs::create_dir_all(&part_dir).map_err(table_io::<T>("creating", &part_dir))?;
        Ok(part_dir)
    }

    /// Opens scene `scene`'s partition to be written a batch of rows at a time ([`PartitionStream`]), so a stage
    /// holds one batch, not the scene (ingest's `frames` of a multi-gigabyte capture). The partition is claimed
    /// now; the stream can be written from another thread while this writer starts other partitions.
    pub fn stream_partition(&mut self, scene: &str) -> Result<PartitionStream<T>> {
        self.claim(scene)?;
        let dir = self.staging.path().join(format!("{PARTITION_COLUMN}={scene}"));
        fs::create_dir_all(&dir).map_err(table_io::<T>("creating", &dir))?;
        let path = dir.join(PART_FILE);
        let file = self.staging.file(&path).map_err(table_io::<T>("creating", &path))?;
        let writer = ArrowWriter::try_new(file, T::file_schema(), Some(writer_properties::<T>()?))
            .map_err(|source| Error::Parquet { table: T::NAME, path: path.clone(), source })?;
        Ok(PartitionStream { scene: scene.to_owned(), dir, path, writer: Some(writer), last: None, rows: 0 })
    }

    fn write_whole(&mut self, sorted: &[&T]) -> Result<()> {
        write_file::<T>(&self.staging, &self.staging.path().join(PART_FILE), sorted)
    }

    /// Swaps the table into place: `dest` is always either the old copy or the new one, never half.
    pub fn finish(self) -> Result<()> {
        let dest = self.staging.dest().to_path_buf();
        self.staging.commit().map_err(table_io::<T>("renaming into place", &dest))
    }
}

/// One partition written a batch at a time, in key order ([`TableWriter::stream_partition`]). Each batch becomes
/// its own row group, so the file holds the same rows as [`write_table`] writes but, for more than one batch, not
/// the same bytes; the batches (and so the bytes) depend only on the rows given. A row out of key order, a
/// repeated key or a row of another scene is an error. A partition finished with no rows is removed, as
/// [`write_table`] writes none.
#[derive(Debug)]
pub struct PartitionStream<T: Table> {
    scene: String,
    dir: PathBuf,
    path: PathBuf,
    writer: Option<ArrowWriter<File>>,
    last: Option<T>,
    rows: usize,
}

impl<T: Table> PartitionStream<T> {
    /// Appends `rows` (sorted by key, after every row written before) as one row group.
    pub fn push(&mut self, rows: &[T]) -> Result<()> {
        if rows.is_empty() {
            return Ok(());
        }
        let mut prev = self.last.as_ref();
        for r in rows {
            if r.partition() != Some(self.scene.as_str()) {
                return Err(Error::Column {
                    table: T::NAME,
                    column: PARTITION_COLUMN,
                    problem: format!("a row of scene {:?} in the partition of scene {:?}", r.partition(), self.scene),
                    path: None,
                });
            }
            if let Some(last) = prev {
                match last.cmp_key(r) {
                    std::cmp::Ordering::Less => {}
                    std::cmp::Ordering::Equal => {
                        return Err(Error::DuplicateKey {
                            table: T::NAME,
                            key: r.key_display(),
                            columns: T::KEY.join(", "),
                        });
                    }
                    std::cmp::Ordering::Greater => {
                        return Err(Error::Column {
                            table: T::NAME,
                            column: PARTITION_COLUMN,
                            problem: format!(
                                "row {} after {}: rows must come in key order",
                                r.key_display(),
                                last.key_display()
                            ),
                            path: Some(self.path.clone()),
                        });
                    }
                }
            }
            prev = Some(r);
        }
        let refs: Vec<&T> = rows.iter().collect();
        let batch = file_batch::<T>(&refs, &self.path)?;
        let parquet_err = |source| Error::Parquet { table: T::NAME, path: self.path.clone(), source };
        let writer = self.writer.as_mut().ok_or_else(|| Error::Column {
            table: T::NAME,
            column: PARTITION_COLUMN,
            problem: "written after it was finished".into(),
            path: Some(self.path.clone()),
        })?;
        writer.write(&batch).map_err(parquet_err)?;
        writer.flush().map_err(parquet_err)?;
        self.rows += rows.len();
        self.last = rows.last().cloned();
        Ok(())
    }

    /// Closes the file (or removes the partition when no row was written).
    pub fn finish(mut self) -> Result<()> {
        let Some(writer) = self.writer.take() else { return Ok(()) };
        let parquet_err = |source| Error::Parquet { table: T::NAME, path: self.path.clone(), source };
        let file = writer.into_inner().map_err(parquet_err)?;
        if self.rows == 0 {
            drop(file);
            return fs::remove_dir_all(&self.dir).map_err(table_io::<T>("removing", &self.dir));
        }
        file.sync_all().map_err(|source| Error::Io {
            table: T::NAME,
            action: "syncing",
            path: self.path.clone(),
            source,
        })
    }
}

fn table_io<T: Table>(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Error {
    let path = path.to_path_buf();
    move |source| Error::Io { table: T::NAME, action, path, source }
}

fn writer_properties<T: Table>() -> Result<WriterProperties> {
    let level =
        ZstdLevel::try_new(3).map_err(|source| Error::Parquet { table: T::NAME, path: PathBuf::new(), source })?;
    Ok(WriterProperties::builder()
        .set_compression(Compression::ZSTD(level))
        // A fixed creator string: files do not change when the parquet crate is upgraded.
        .set_created_by(format!("sstg-tables schema {}", T::VERSION))
        .set_key_value_metadata(Some(vec![
            KeyValue::new(META_TABLE.to_owned(), T::NAME.to_owned()),
            KeyValue::new(META_SCHEMA_VERSION.to_owned(), T::VERSION.to_string()),
        ]))
        .build())
}

/// `rows` as a batch of the file schema (the partition column left out); `path` names the file in messages.
fn file_batch<T: Table>(rows: &[&T], path: &Path) -> Result<RecordBatch> {
    let full = T::to_batch(rows)?;
    let file_schema = T::file_schema();
    let columns = file_schema
        .fields()
        .iter()
        .map(|f| full.column_by_name(f.name()).cloned())
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| Error::Column {
            table: T::NAME,
            column: PARTITION_COLUMN,
            problem: "file schema does not match the table schema".to_owned(),
            path: Some(path.to_path_buf()),
        })?;
    RecordBatch::try_new(file_schema, columns).map_err(|source| Error::Arrow { table: T::NAME, source })
}

/// Encodes `rows` (already sorted, one partition) as one Parquet file at `path`.
fn write_file<T: Table>(staging: &sstg_core::fsx::Staging, path: &Path, rows: &[&T]) -> Result<()> {
    let batch = file_batch::<T>(rows, path)?;
    let file_schema = T::file_schema();
    let parquet_err = |source| Error::Parquet { table: T::NAME, path: path.to_path_buf(), source };
    let file = staging.file(path).map_err(|source| Error::Io {
        table: T::NAME,
        action: "creating",
        path: path.to_path_buf(),
        source,
    })?;
    let mut writer = ArrowWriter::try_new(file, file_schema, Some(writer_properties::<T>()?)).map_err(parquet_err)?;
    writer.write(&batch).map_err(parquet_err)?;
    let file = writer.into_inner().map_err(parquet_err)?;
    file.sync_all().map_err(|source| Error::Io { table: T::NAME, action: "syncing", path: path.to_path_buf(), source })
}

/// Reads table `T` from `dir`: every partition, or only `scene` when given. Rows come in key order.
pub fn read_table<T: Table>(dir: &Path, scene: Option<&str>) -> Result<Vec<T>> {
    read_table_skipping(dir, scene, &[])
}

/// [`read_table`] without decoding the binary columns named in `skip`: each comes back empty in every row. For
/// readers that need only some of a wide table (the depth readers of `frames` skip the colour pixels, most of
/// its bytes).
pub fn read_table_skipping<T: Table>(dir: &Path, scene: Option<&str>, skip: &[&str]) -> Result<Vec<T>> {
    read_table_with(dir, scene, skip, None)
}

/// [`read_table`] of only the rows whose string column `column` passes `keep`: that column is decoded for every
/// row and the others only for the rows kept (Parquet's row filter), so a reader of a few rows of a large table
/// (the main lane's outcomes among the studies' two million) pays for those rows.
///
/// # Errors
/// As [`read_table`]; also when `column` is not a string column of the files.
pub fn read_table_where<T: Table>(
    dir: &Path,
    scene: Option<&str>,
    column: &'static str,
    keep: fn(&str) -> bool,
) -> Result<Vec<T>> {
    read_table_with(dir, scene, &[], Some((column, keep)))
}

/// [`read_table_skipping`] of only the rows `keep` keeps, each batch's other rows dropped as it is decoded: a
/// reader of some rows of a table larger than memory (a building's depth frames, for the views with
/// detections) holds those rows and one batch.
pub fn read_table_keeping<T: Table>(
    dir: &Path,
    scene: Option<&str>,
    skip: &[&str],
    keep: &(dyn Fn(&T) -> bool + Sync),
) -> Result<Vec<T>> {
    read_table_filtered(dir, scene, skip, None, Some(keep))
}

/// A string column and the values of it to keep.
type Keep = (&'static str, fn(&str) -> bool);

/// Rows to keep, by their decoded value.
type KeepRow<'a, T> = Option<&'a (dyn Fn(&T) -> bool + Sync)>;

fn read_table_with<T: Table>(dir: &Path, scene: Option<&str>, skip: &[&str], keep: Option<Keep>) -> Result<Vec<T>> {
    read_table_filtered(dir, scene, skip, keep, None)
}

fn read_table_filtered<T: Table>(
    dir: &Path,
    scene: Option<&str>,
    skip: &[&str],
    keep: Option<Keep>,
    keep_row: KeepRow<'_, T>,
) -> Result<Vec<T>> {
    let root = table_path::<T>(dir);
    if !root.is_dir() {
        return Err(Error::Missing { table: T::NAME, path: root, maker: T::MADE_BY });
    }
    let io = |action: &'static str, path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::Io { table: T::NAME, action, path, source }
    };
    let parquet_files = |dir: &Path| -> Result<Vec<PathBuf>> {
        let mut files: Vec<PathBuf> = fs::read_dir(dir)
            .map_err(io("listing", dir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
            .collect();
        files.sort();
        Ok(files)
    };
    let mut files: Vec<(Option<String>, PathBuf)> = Vec::new();
    if T::PARTITIONED {
        let mut parts: Vec<(String, PathBuf)> = Vec::new();
        for entry in fs::read_dir(&root).map_err(io("listing", &root))? {
            let entry = entry.map_err(io("listing", &root))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(value) = name.strip_prefix(&format!("{PARTITION_COLUMN}="))
                && scene.is_none_or(|s| s == value)
            {
                parts.push((value.to_owned(), entry.path()));
            }
        }
        parts.sort();
        for (value, part_dir) in parts {
            for file in parquet_files(&part_dir)? {
                files.push((Some(value.clone()), file));
            }
        }
    } else {
        // A run directory may hold one part per stage that wrote the table (sstg-pipeline).
        files.extend(parquet_files(&root)?.into_iter().map(|f| (None, f)));
    }
    // The files are decoded, and each sorted, in parallel and joined in path order; the first error in that
    // order wins. Files that follow one another in key order (one per partition, as written) are then in
    // order as joined; others (a run directory may hold one file per stage that wrote a table) are merged.
    let order = |a: &T, b: &T| a.partition().cmp(&b.partition()).then_with(|| a.cmp_key(b));
    let per: Vec<Result<Vec<T>>> = files
        .par_iter()
        .map(|(scene, file)| {
            let mut rows = read_file_with::<T>(file, scene.as_deref(), skip, keep, keep_row)?;
            rows.sort_by(order);
            Ok(rows)
        })
        .collect();
    let mut rows = Vec::with_capacity(per.iter().map(|p| p.as_ref().map_or(0, Vec::len)).sum());
    let mut in_order = true;
    for part in per {
        let part = part?;
        if let (Some(last), Some(first)) = (rows.last(), part.first()) {
            in_order &= order(last, first).is_lt();
        }
        rows.extend(part);
    }
    if !in_order {
        rows.par_sort_by(order);
    }
    Ok(rows)
}

/// Reads one Parquet file of table `T`, adding `scene_id` from the partition directory when given.
pub fn read_file<T: Table>(path: &Path, scene: Option<&str>) -> Result<Vec<T>> {
    read_file_with(path, scene, &[], None, None)
}

/// [`read_file`] without decoding the binary columns in `skip` (each read back empty), and of only the rows
/// `keep` keeps.
fn read_file_with<T: Table>(
    path: &Path,
    scene: Option<&str>,
    skip: &[&str],
    keep: Option<Keep>,
    keep_row: KeepRow<'_, T>,
) -> Result<Vec<T>> {
    let io = |action| {
        let path = path.to_path_buf();
        move |source| Error::Io { table: T::NAME, action, path, source }
    };
    // A file read whole is one read instead of one a page; one whose columns are partly skipped (the colour
    // pixels of `frames`, most of its bytes) is read from disk where needed.
    if skip.is_empty() {
        let bytes = fs::read(path).map_err(io("reading"))?;
        decode_file(bytes::Bytes::from(bytes), path, scene, (skip, keep, keep_row))
    } else {
        decode_file(File::open(path).map_err(io("opening"))?, path, scene, (skip, keep, keep_row))
    }
}

/// [`read_file_with`] from `source`, the bytes of the file at `path`.
fn decode_file<T: Table, R: parquet::file::reader::ChunkReader + 'static>(
    source: R,
    path: &Path,
    scene: Option<&str>,
    (skip, keep, keep_row): (&[&str], Option<Keep>, KeepRow<'_, T>),
) -> Result<Vec<T>> {
    let parquet_err = |source| Error::Parquet { table: T::NAME, path: path.to_path_buf(), source };
    let builder = ParquetRecordBatchReaderBuilder::try_new(source).map_err(parquet_err)?;
    if let Some(found) = builder.schema().metadata().get(META_SCHEMA_VERSION)
        && found != &T::VERSION.to_string()
    {
        return Err(Error::SchemaVersion {
            table: T::NAME,
            path: path.to_path_buf(),
            found: found.clone(),
            expected: T::VERSION,
        });
    }
    let full = builder.schema().clone();
    let skipped: Vec<usize> =
        full.fields().iter().enumerate().filter(|(_, f)| skip.contains(&f.name().as_str())).map(|(i, _)| i).collect();
    let builder = if skipped.is_empty() {
        builder
    } else {
        let keep = (0..full.fields().len()).filter(|i| !skipped.contains(i));
        let mask = parquet::arrow::ProjectionMask::roots(builder.parquet_schema(), keep);
        builder.with_projection(mask)
    };
    let builder = match keep {
        None => builder,
        Some((column, keep)) => {
            let Some(index) = full.fields().iter().position(|f| f.name() == column) else {
                return Err(Error::Column {
                    table: T::NAME,
                    column,
                    problem: "not in the file, so rows cannot be selected by it".into(),
                    path: Some(path.to_path_buf()),
                });
            };
            let mask = parquet::arrow::ProjectionMask::roots(builder.parquet_schema(), [index]);
            let name = column.to_owned();
            let predicate = parquet::arrow::arrow_reader::ArrowPredicateFn::new(mask, move |batch: RecordBatch| {
                use arrow::array::{Array as _, AsArray as _};
                let values = batch.column(0);
                let strings = values.as_string_opt::<i32>().ok_or_else(|| {
                    arrow::error::ArrowError::InvalidArgumentError(format!(
                        "column {name} is {}, not a string column",
                        values.data_type()
                    ))
                })?;
                Ok(strings.iter().map(|v| Some(v.is_some_and(keep))).collect())
            });
            builder.with_row_filter(parquet::arrow::arrow_reader::RowFilter::new(vec![Box::new(predicate)]))
        }
    };
    let reader = builder.build().map_err(parquet_err)?;
    let mut rows = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|source| Error::Arrow { table: T::NAME, source })?;
        let batch = if skipped.is_empty() {
            batch
        } else {
            with_empty_columns(&batch, &full, &skipped).map_err(|source| Error::Arrow { table: T::NAME, source })?
        };
        let batch = match scene {
            Some(value) if T::PARTITIONED && batch.column_by_name(PARTITION_COLUMN).is_none() => {
                with_partition_column(&batch, value).map_err(|source| Error::Arrow { table: T::NAME, source })?
            }
            _ => batch,
        };
        let decoded = T::from_batch(&batch, Some(path))?;
        match keep_row {
            None => rows.extend(decoded),
            Some(keep) => rows.extend(decoded.into_iter().filter(|r| keep(r))),
        }
    }
    Ok(rows)
}

/// `batch` (read without the columns at `skipped` of `full`) with those columns back in place, every value empty.
fn with_empty_columns(
    batch: &RecordBatch,
    full: &arrow::datatypes::SchemaRef,
    skipped: &[usize],
) -> Result<RecordBatch, arrow::error::ArrowError> {
    use arrow::array::{ArrayRef, BinaryArray, LargeBinaryArray};
    use arrow::datatypes::DataType;
    let n = batch.num_rows();
    let mut read = batch.columns().iter();
    let mut columns: Vec<ArrayRef> = Vec::with_capacity(full.fields().len());
    for (i, field) in full.fields().iter().enumerate() {
        if skipped.contains(&i) {
            let empty: ArrayRef = match field.data_type() {
                DataType::Binary => std::sync::Arc::new(BinaryArray::from(vec![&[][..]; n])),
                DataType::LargeBinary => std::sync::Arc::new(LargeBinaryArray::from(vec![&[][..]; n])),
                other => {
                    return Err(arrow::error::ArrowError::InvalidArgumentError(format!(
                        "column {} is {other}; only binary columns can be skipped",
                        field.name()
                    )));
                }
            };
            columns.push(empty);
        } else {
            columns.push(read.next().cloned().ok_or_else(|| {
                arrow::error::ArrowError::InvalidArgumentError(format!("column {} was not read", field.name()))
            })?);
        }
    }
    RecordBatch::try_new(full.clone(), columns)
}

fn with_partition_column(batch: &RecordBatch, value: &str) -> Result<RecordBatch, arrow::error::ArrowError> {
    use arrow::array::{ArrayRef, StringArray};
    use arrow::datatypes::{DataType, Field, Schema};
    use std::sync::Arc;
    let mut fields: Vec<Arc<Field>> = batch.schema().fields().iter().cloned().collect();
    fields.push(Arc::new(Field::new(PARTITION_COLUMN, DataType::Utf8, false)));
    let mut columns: Vec<ArrayRef> = batch.columns().to_vec();
    columns.push(Arc::new(StringArray::from(vec![value; batch.num_rows()])));
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns)
}
