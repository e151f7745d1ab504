//! A checkpoint: named arrays plus JSON attributes, stored as one plain Zarr v3 group.
//!
//! # The group format (whirl group format 2)
//!
//! ```text
//! <group>/zarr.json            {"zarr_format": 3, "node_type": "group", "attributes": {...}}
//! <group>/<array>/zarr.json    a Zarr v3 array: one chunk holding the whole array,
//!                              codecs [bytes (little endian), crc32c], fill value 0
//! <group>/<array>/c/0/0        the chunk (one index per dimension; `c` for a 0-d array);
//!                              absent only for an array with no elements
//! ```
//!
//! The group attributes are the caller's JSON object plus two reserved members:
//!
//! - `"whirl": {"format": 2, "kind": "<kind>", "provenance": {...}, "attributes_blake3": "<hex>"}`:
//!   the format version, what the group is (`checkpoint`, `result`, `series-segment`,
//!   `trajectory`, ...), who wrote it ([`Provenance`]: whirl's version, source commit, host,
//!   threads, command line, date; absent in groups of a whirl before it), and the digest of every
//!   attribute value: blake3 of `whirl-attributes-v1\n` followed by the canonical JSON
//!   ([`super::key`]) of the whole attributes object without `whirl.attributes_blake3` itself (so
//!   the caller's values, the kind, the provenance and the `digests` below);
//! - `"digests": {"<array>": {"blake3": "<hex>", "dtype": "float64", "shape": [n, 3]}, ...}`:
//!   for every array, blake3 of its raw little-endian element bytes in C order (what
//!   `numpy.ascontiguousarray(a).astype('<f8').tobytes()` gives), its data type and shape.
//!
//! Data types: `float64`, `uint32`, `uint64`, `int64`, `uint8` ([`ArrayData`]).
//! zarrs' `_zarrs` version attribute is not written, so the bytes do not depend on the zarrs
//! version. zarr-python 3 opens such a group with `zarr.open_group(path, mode="r")`.
//!
//! Format 1 (whirl before the attribute digest) is not read: its attributes are not covered.
//!
//! Reading ([`read_checkpoint`]) verifies everything: the group metadata and its attribute digest
//! (also [`read_header`], which every reader of a group's attributes goes through), that the set
//! of array folders equals the set of digests, each array's data type, shape, chunk presence,
//! chunk length, crc32c, and blake3 digest. Any failure is a [`StoreError::Corrupt`] naming the group folder,
//! the array and the problem; nothing from a damaged group is returned.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;
use std::sync::Arc;

use ndarray::{ArrayD, ArrayView2, ArrayViewD, Dimension, Ix2, IxDyn};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use zarrs::array::codec::{BytesCodec, Crc32cCodec};
use zarrs::array::{
    data_type, Array, ArrayBuilder, ArrayMetadata, CodecOptions, DataType, FillValue,
};
use zarrs::array::{ArrayMetadataOptions, Element, ElementOwned};
use zarrs::filesystem::FilesystemStore;

use super::error::{io_err, Damage, Problem, StoreError};
use super::key::canonical_json_value;
use super::provenance::Provenance;

/// The group format version written in the `whirl` attribute. 2: the attributes are covered by
/// `whirl.attributes_blake3`.
pub const GROUP_FORMAT: u64 = 2;

/// Hashed before the canonical attributes text in `whirl.attributes_blake3`.
pub const ATTRIBUTES_PREFIX: &str = "whirl-attributes-v1\n";

/// The member of the `whirl` attribute holding the attribute digest.
const ATTRIBUTES_DIGEST: &str = "attributes_blake3";

/// The member of the `whirl` attribute holding the writer's [`Provenance`].
const PROVENANCE: &str = "provenance";

/// Attribute names reserved by the store (the caller's attributes may not use them).
pub const RESERVED_ATTRS: [&str; 2] = ["whirl", "digests"];

/// The data type of an array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DType {
    /// IEEE 754 binary64.
    F64,
    /// Unsigned 32-bit integer.
    U32,
    /// Unsigned 64-bit integer.
    U64,
    /// Signed 64-bit integer.
    I64,
    /// Unsigned byte (for opaque state such as an RNG's).
    U8,
}

impl DType {
    /// The Zarr v3 data type name.
    pub fn name(self) -> &'static str {
        match self {
            DType::F64 => "float64",
            DType::U32 => "uint32",
            DType::U64 => "uint64",
            DType::I64 => "int64",
            DType::U8 => "uint8",
        }
    }

    /// Bytes per element.
    pub fn size(self) -> u64 {
        match self {
            DType::F64 | DType::U64 | DType::I64 => 8,
            DType::U32 => 4,
            DType::U8 => 1,
        }
    }

    /// The data type with this Zarr v3 name.
    pub fn from_name(name: &str) -> Option<DType> {
        [DType::F64, DType::U32, DType::U64, DType::I64, DType::U8]
            .into_iter()
            .find(|d| d.name() == name)
    }
}

/// The values of one array, in C (row-major) order, with its shape: exactly the elements of the
/// array's one chunk in the store.
///
/// This is the store's own form, a shape and a flat `Vec` (which may disagree: writing checks
/// them and refuses the pair, [`write_group`]). Callers build and read it as `ndarray` arrays
/// without copying: [`ArrayData::from`] an owned [`ndarray::Array`] (of any dimension, in C
/// order) takes its buffer, and [`ArrayData::view`] / [`ArrayData::view2`] look at the values
/// with their shape. The store hands the same arrays to zarrs ([`write_group`],
/// [`read_checkpoint`] go through zarrs' ndarray support).
///
/// Equality is bitwise: same data type, same shape, same element bits (so `NaN == NaN` with the
/// same payload, and `0.0 != -0.0`).
#[derive(Debug, Clone)]
pub enum ArrayData {
    /// float64 values.
    F64 {
        /// The shape, e.g. `[n, 3]` for positions.
        shape: Vec<u64>,
        /// The values, `shape.iter().product()` of them.
        data: Vec<f64>,
    },
    /// uint32 values.
    U32 {
        /// The shape.
        shape: Vec<u64>,
        /// The values.
        data: Vec<u32>,
    },
    /// uint64 values.
    U64 {
        /// The shape.
        shape: Vec<u64>,
        /// The values.
        data: Vec<u64>,
    },
    /// int64 values.
    I64 {
        /// The shape.
        shape: Vec<u64>,
        /// The values.
        data: Vec<i64>,
    },
    /// uint8 values.
    U8 {
        /// The shape.
        shape: Vec<u64>,
        /// The values.
        data: Vec<u8>,
    },
}

/// Dispatches over the variants of [`ArrayData`] with `shape` and `data` bound.
macro_rules! each {
    ($self:expr, $shape:ident, $data:ident => $body:expr) => {
        match $self {
            ArrayData::F64 {
                shape: $shape,
                data: $data,
            } => $body,
            ArrayData::U32 {
                shape: $shape,
                data: $data,
            } => $body,
            ArrayData::U64 {
                shape: $shape,
                data: $data,
            } => $body,
            ArrayData::I64 {
                shape: $shape,
                data: $data,
            } => $body,
            ArrayData::U8 {
                shape: $shape,
                data: $data,
            } => $body,
        }
    };
}

/// Runs `$body` with the type `$t` the element type of data type `$dtype` (a [`DType`]): the one
/// place the store goes from a data type named at run time to the generic code of each
/// element type ([`StoreElement`]).
macro_rules! with_element {
    ($dtype:expr, $t:ident => $body:expr) => {
        match $dtype {
            DType::F64 => {
                type $t = f64;
                $body
            }
            DType::U32 => {
                type $t = u32;
                $body
            }
            DType::U64 => {
                type $t = u64;
                $body
            }
            DType::I64 => {
                type $t = i64;
                $body
            }
            DType::U8 => {
                type $t = u8;
                $body
            }
        }
    };
}

/// An element type the store holds: one per [`ArrayData`] variant, with its Zarr data type and
/// fill value (0), its little-endian bytes (for the digests), and zarrs' encoding and decoding.
pub trait StoreElement: Element + ElementOwned + Copy + 'static {
    /// The data type.
    const DTYPE: DType;
    /// The array of this element type with this shape and C-order values (no copy).
    fn wrap(shape: Vec<u64>, data: Vec<Self>) -> ArrayData;
    /// The values of `a`, if its elements are of this type.
    fn slice(a: &ArrayData) -> Option<&[Self]>;
    /// The Zarr v3 data type.
    fn zarr_type() -> DataType;
    /// The fill value written in the array metadata: 0.
    fn fill() -> FillValue;
    /// Appends the little-endian bytes of `self` to `out`.
    fn put_le(self, out: &mut Vec<u8>);
}

macro_rules! store_element {
    ($($t:ty => $variant:ident, $dtype:ident, $zarr:ident;)*) => {$(
        impl StoreElement for $t {
            const DTYPE: DType = DType::$dtype;
            fn wrap(shape: Vec<u64>, data: Vec<$t>) -> ArrayData {
                ArrayData::$variant { shape, data }
            }
            fn slice(a: &ArrayData) -> Option<&[$t]> {
                match a {
                    ArrayData::$variant { data, .. } => Some(data),
                    _ => None,
                }
            }
            fn zarr_type() -> DataType {
                data_type::$zarr()
            }
            fn fill() -> FillValue {
                <$t>::default().into()
            }
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
store_element! {
    f64 => F64, F64, float64;
    u32 => U32, U32, uint32;
    u64 => U64, U64, uint64;
    i64 => I64, I64, int64;
    u8 => U8, U8, uint8;
}

/// blake3 hex of the little-endian bytes of `data`.
fn digest_le<T: StoreElement>(data: &[T]) -> String {
    let mut h = blake3::Hasher::new();
    let mut buf = Vec::with_capacity(8 * 8192);
    for block in data.chunks(8192) {
        buf.clear();
        for &x in block {
            x.put_le(&mut buf);
        }
        h.update(&buf);
    }
    h.finalize().to_hex().to_string()
}

/// An owned ndarray array as the store's array: its shape, and its buffer taken as it is when
/// the array is in C order and spans its whole buffer (every array built by ndarray's
/// constructors, [`ndarray::stack`], or read by zarrs), else its elements copied in C order.
impl<T: StoreElement, D: Dimension> From<ndarray::Array<T, D>> for ArrayData {
    fn from(a: ndarray::Array<T, D>) -> ArrayData {
        let shape = a.shape().iter().map(|&d| d as u64).collect();
        let n = a.len();
        let a = if a.is_standard_layout() {
            a
        } else {
            a.as_standard_layout().into_owned()
        };
        let (mut data, offset) = a.into_raw_vec_and_offset();
        let offset = offset.unwrap_or(0);
        if offset != 0 || data.len() != n {
            data = data[offset..offset + n].to_vec();
        }
        T::wrap(shape, data)
    }
}

impl ArrayData {
    /// A float64 array of shape `[points.len(), 3]`.
    pub fn vec3(points: &[[f64; 3]]) -> ArrayData {
        ndarray::arr2(points).into()
    }

    /// A 1-D float64 array.
    pub fn f64_1d(data: Vec<f64>) -> ArrayData {
        ndarray::Array1::from(data).into()
    }

    /// A 1-D uint32 array.
    pub fn u32_1d(data: Vec<u32>) -> ArrayData {
        ndarray::Array1::from(data).into()
    }

    /// A 1-D uint64 array.
    pub fn u64_1d(data: Vec<u64>) -> ArrayData {
        ndarray::Array1::from(data).into()
    }

    /// A 1-D int64 array.
    pub fn i64_1d(data: Vec<i64>) -> ArrayData {
        ndarray::Array1::from(data).into()
    }

    /// A 1-D uint8 array.
    pub fn u8_1d(data: Vec<u8>) -> ArrayData {
        ndarray::Array1::from(data).into()
    }

    /// The data type.
    pub fn dtype(&self) -> DType {
        match self {
            ArrayData::F64 { .. } => DType::F64,
            ArrayData::U32 { .. } => DType::U32,
            ArrayData::U64 { .. } => DType::U64,
            ArrayData::I64 { .. } => DType::I64,
            ArrayData::U8 { .. } => DType::U8,
        }
    }

    /// The shape.
    pub fn shape(&self) -> &[u64] {
        each!(self, shape, _data => shape)
    }

    /// The number of elements stored.
    pub fn len(&self) -> usize {
        each!(self, _shape, data => data.len())
    }

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// blake3 hex of the raw little-endian element bytes.
    pub fn digest(&self) -> String {
        each!(self, _shape, data => digest_le(data))
    }

    /// The record stored in the group's `digests` attribute.
    pub fn array_digest(&self) -> ArrayDigest {
        ArrayDigest {
            blake3: self.digest(),
            dtype: self.dtype().name().to_string(),
            shape: self.shape().to_vec(),
        }
    }

    /// The values in C order, if the elements are of type `T` (whatever the shape).
    pub fn as_slice<T: StoreElement>(&self) -> Option<&[T]> {
        T::slice(self)
    }

    /// The float64 values in C order, if this is a float64 array: `as_slice::<f64>()`.
    pub fn as_f64(&self) -> Option<&[f64]> {
        self.as_slice()
    }

    /// The values with their shape (no copy), if the elements are of type `T` and the shape
    /// matches their number.
    pub fn view<T: StoreElement>(&self) -> Option<ArrayViewD<'_, T>> {
        let shape: Vec<usize> = self
            .shape()
            .iter()
            .map(|&d| usize::try_from(d).ok())
            .collect::<Option<_>>()?;
        ArrayViewD::from_shape(IxDyn(&shape), self.as_slice()?).ok()
    }

    /// The values of a 2-D array of `T` as rows and columns (no copy).
    pub fn view2<T: StoreElement>(&self) -> Option<ArrayView2<'_, T>> {
        self.view()?.into_dimensionality::<Ix2>().ok()
    }

    /// The points of a float64 array of shape `[n, 3]`, in the form the model computes with.
    pub fn to_vec3(&self) -> Option<Vec<[f64; 3]>> {
        let v = self.view2::<f64>()?;
        // A view of C-order values is contiguous.
        let flat = v.as_slice()?;
        (v.ncols() == 3).then(|| flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
    }

    /// The element count the shape implies, if it fits in memory.
    fn shape_len(shape: &[u64]) -> Option<usize> {
        shape
            .iter()
            .try_fold(1u64, |acc, &d| acc.checked_mul(d))
            .and_then(|n| usize::try_from(n).ok())
    }

    /// Checks that the shape matches the number of values.
    fn check(&self, name: &str) -> Result<(), StoreError> {
        match Self::shape_len(self.shape()) {
            Some(n) if n == self.len() => Ok(()),
            _ => Err(StoreError::BadInput(format!(
                "array `{name}`: shape {:?} does not match its {} values",
                self.shape(),
                self.len()
            ))),
        }
    }
}

impl PartialEq for ArrayData {
    fn eq(&self, other: &Self) -> bool {
        fn bits<T: StoreElement>(a: &[T]) -> Vec<u8> {
            let mut v = Vec::with_capacity(a.len() * 8);
            for &x in a {
                x.put_le(&mut v);
            }
            v
        }
        self.dtype() == other.dtype()
            && self.shape() == other.shape()
            && each!(self, _s, a => bits(a)) == each!(other, _s, b => bits(b))
    }
}

impl Eq for ArrayData {}

/// One array's entry in the group's `digests` attribute.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArrayDigest {
    /// blake3 hex of the raw little-endian element bytes.
    pub blake3: String,
    /// The Zarr v3 data type name.
    pub dtype: String,
    /// The shape.
    pub shape: Vec<u64>,
}

/// Named arrays plus JSON attributes: the unit the store writes and reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The caller's attributes: a JSON object (e.g. the key struct, step, time). The names in
    /// [`RESERVED_ATTRS`] are not allowed.
    pub attrs: Value,
    /// The arrays. Names must be unique and valid ([`check_name`]). [`read_checkpoint`] returns
    /// them sorted by name.
    pub arrays: Vec<(String, ArrayData)>,
}

impl Checkpoint {
    /// A checkpoint with these attributes and no arrays.
    pub fn new(attrs: Value) -> Checkpoint {
        Checkpoint {
            attrs,
            arrays: Vec::new(),
        }
    }

    /// Adds an array (builder style).
    pub fn with(mut self, name: impl Into<String>, data: ArrayData) -> Checkpoint {
        self.arrays.push((name.into(), data));
        self
    }

    /// The array named `name`.
    pub fn array(&self, name: &str) -> Option<&ArrayData> {
        self.arrays.iter().find(|(n, _)| n == name).map(|(_, a)| a)
    }

    /// The arrays sorted by name (as [`read_checkpoint`] returns them).
    pub fn sorted(mut self) -> Checkpoint {
        self.arrays.sort_by(|a, b| a.0.cmp(&b.0));
        self
    }

    /// The digest record of every array, by name.
    pub fn digests(&self) -> BTreeMap<String, ArrayDigest> {
        self.arrays
            .iter()
            .map(|(n, a)| (n.clone(), a.array_digest()))
            .collect()
    }

    /// The content digest: blake3 hex of the canonical JSON of [`Checkpoint::digests`]. It covers
    /// the arrays' names, data types, shapes and bytes, not the attributes, so two checkpoints with
    /// identical arrays have the same content digest whatever key produced them. Downstream stage
    /// keys use it for their inputs.
    pub fn content_digest(&self) -> String {
        content_digest_of(&self.digests())
    }
}

/// The content digest of a digests map (see [`Checkpoint::content_digest`]).
pub fn content_digest_of(digests: &BTreeMap<String, ArrayDigest>) -> String {
    let v = serde_json::to_value(digests).unwrap_or(Value::Null);
    let mut h = blake3::Hasher::new();
    h.update(b"whirl-content-v1\n");
    h.update(canonical_json_value(&v).as_bytes());
    h.finalize().to_hex().to_string()
}

/// Checks an array (or time-series column) name: non-empty, at most 255 bytes, no `/`, `\`,
/// NUL or control characters, not `.`/`..`, not starting with `.` or `__`, not `zarr.json`.
pub fn check_name(name: &str) -> Result<(), StoreError> {
    let bad = name.is_empty()
        || name.len() > 255
        || name.starts_with('.')
        || name.starts_with("__")
        || name == "zarr.json"
        || name
            .chars()
            .any(|c| c == '/' || c == '\\' || c.is_control());
    if bad {
        Err(StoreError::BadInput(format!(
            "`{name}` is not a valid array name: use a non-empty name without `/`, `\\` or \
             control characters, not starting with `.` or `__`"
        )))
    } else {
        Ok(())
    }
}

/// Checks that `attrs` is an object without reserved names, and all arrays are valid.
fn check_checkpoint(cp: &Checkpoint) -> Result<&Map<String, Value>, StoreError> {
    let Value::Object(attrs) = &cp.attrs else {
        return Err(StoreError::BadInput(format!(
            "checkpoint attributes must be a JSON object, not `{}`",
            cp.attrs
        )));
    };
    for r in RESERVED_ATTRS {
        if attrs.contains_key(r) {
            return Err(StoreError::BadInput(format!(
                "checkpoint attribute `{r}` is reserved by the store; rename it"
            )));
        }
    }
    let mut seen = std::collections::HashSet::new();
    for (name, a) in &cp.arrays {
        check_name(name)?;
        if !seen.insert(name.as_str()) {
            return Err(StoreError::BadInput(format!(
                "array `{name}` appears twice in one checkpoint"
            )));
        }
        a.check(name)?;
    }
    Ok(attrs)
}

/// Writes `cp` as a Zarr v3 group (format above) into `dir`, which must not exist or be empty.
///
/// This is the raw, non-atomic writer: it does not fsync and a crash leaves a partial folder. Use
/// it only inside an atomic commit ([`super::Store::write_checkpoint`], [`super::fsio::commit_dir`]).
/// `kind` is recorded in the `whirl` attribute (`checkpoint`, `result`, `series-segment`).
pub fn write_group(dir: &Path, cp: &Checkpoint, kind: &str) -> Result<(), StoreError> {
    let attrs = check_checkpoint(cp)?;
    fs::create_dir_all(dir).map_err(io_err("cannot create folder", dir))?;
    let store = Arc::new(FilesystemStore::new(dir).map_err(|e| StoreError::zarr(dir, e))?);
    let meta_opts = ArrayMetadataOptions::default().with_include_zarrs_metadata(false);
    let codec_opts = CodecOptions::default().with_store_empty_chunks(true);

    for (name, a) in &cp.arrays {
        let path = dir.join(name);
        with_element!(a.dtype(), T => write_array::<T>(&store, name, a, &meta_opts, &codec_opts))
            .map_err(|e| StoreError::zarr(&path, e))?;
    }

    let mut all = Map::new();
    all.insert("whirl".into(), group_tag(kind));
    for (k, v) in attrs {
        all.insert(k.clone(), v.clone());
    }
    all.insert(
        "digests".into(),
        serde_json::to_value(cp.digests()).unwrap_or(Value::Null),
    );
    write_plain_group(dir, all)
}

/// Writes array `name` of `a` (whose elements are `T`) into `store`: its metadata, and its one
/// chunk (one chunk covering the array; zero extents get chunk extent 1, so an array without
/// elements has no chunk), handed to zarrs as an ndarray view of `a`'s values (no copy: zarrs
/// encodes the contiguous view's slice as it is).
fn write_array<T: StoreElement>(
    store: &Arc<FilesystemStore>,
    name: &str,
    a: &ArrayData,
    meta_opts: &ArrayMetadataOptions,
    codec_opts: &CodecOptions,
) -> Result<(), Box<dyn std::error::Error>> {
    let shape = a.shape().to_vec();
    let chunk: Vec<u64> = shape.iter().map(|&d| d.max(1)).collect();
    let array = ArrayBuilder::new(shape.clone(), chunk, T::zarr_type(), T::fill())
        .array_to_bytes_codec(Arc::new(BytesCodec::little()))
        .bytes_to_bytes_codecs(vec![Arc::new(Crc32cCodec::new())])
        .build(store.clone(), &format!("/{name}"))?;
    array.store_metadata_opt(meta_opts)?;
    if !a.is_empty() {
        let values = a.view::<T>().ok_or("the values do not fill the shape")?;
        array.store_chunk_opt(&vec![0u64; shape.len()], &values, codec_opts)?;
    }
    Ok(())
}

/// The `whirl` attribute of a group of `kind`, without its attribute digest (which
/// [`write_plain_group`] adds).
pub fn group_tag(kind: &str) -> Value {
    serde_json::json!({"format": GROUP_FORMAT, "kind": kind})
}

/// blake3 hex of [`ATTRIBUTES_PREFIX`] and the canonical JSON of `attrs` (a group's whole
/// attributes object, without `whirl.attributes_blake3`).
fn attributes_digest(attrs: &Map<String, Value>) -> String {
    let mut h = blake3::Hasher::new();
    h.update(ATTRIBUTES_PREFIX.as_bytes());
    h.update(canonical_json_value(&Value::Object(attrs.clone())).as_bytes());
    h.finalize().to_hex().to_string()
}

/// Writes a Zarr v3 group `zarr.json` with these attributes into `dir` (not atomic), adding to
/// their `whirl` member (an object, [`group_tag`]) this process's [`Provenance`] and then the
/// attribute digest, which covers it.
pub fn write_plain_group(dir: &Path, mut attrs: Map<String, Value>) -> Result<(), StoreError> {
    let Some(Value::Object(tag)) = attrs.get_mut("whirl") else {
        return Err(StoreError::BadInput(
            "a group's attributes need a `whirl` object".into(),
        ));
    };
    tag.insert(
        PROVENANCE.into(),
        serde_json::to_value(Provenance::current()).unwrap_or(Value::Null),
    );
    let digest = attributes_digest(&attrs);
    if let Some(Value::Object(tag)) = attrs.get_mut("whirl") {
        tag.insert(ATTRIBUTES_DIGEST.into(), Value::String(digest));
    }
    fs::create_dir_all(dir).map_err(io_err("cannot create folder", dir))?;
    let store = Arc::new(FilesystemStore::new(dir).map_err(|e| StoreError::zarr(dir, e))?);
    let group = zarrs::group::GroupBuilder::new()
        .attributes(attrs)
        .build(store, "/")
        .map_err(|e| StoreError::zarr(dir, e))?;
    group.store_metadata().map_err(|e| StoreError::zarr(dir, e))
}

/// The parsed `whirl` attribute and the rest of a group's attributes.
#[derive(Debug, Clone)]
pub struct GroupHeader {
    /// The `whirl.kind` value.
    pub kind: String,
    /// The `digests` attribute, if present and well formed.
    pub digests: Option<BTreeMap<String, ArrayDigest>>,
    /// Who wrote the group (`whirl.provenance`); `None` for a group of a whirl before it, or one
    /// whose record this build cannot read (a later whirl's).
    pub provenance: Option<Provenance>,
    /// The caller's attributes (everything but the reserved names).
    pub attrs: Map<String, Value>,
}

/// Reads and checks a group's `zarr.json` and its `whirl` attribute, without touching arrays.
/// A group that fails is reported as damage of `dir`.
pub fn read_header(dir: &Path) -> Result<GroupHeader, StoreError> {
    let meta_path = dir.join("zarr.json");
    let bytes = match fs::read(&meta_path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if dir.is_dir() {
                return Err(StoreError::corrupt(Damage::group(
                    dir,
                    Problem::GroupMetadata("zarr.json is missing".into()),
                )));
            }
            return Err(StoreError::NotFound {
                what: "stored group".into(),
                path: dir.to_path_buf(),
            });
        }
        Err(e) => return Err(io_err("cannot read", &meta_path)(e)),
    };
    let bad = |m: String| StoreError::corrupt(Damage::group(dir, Problem::GroupMetadata(m)));
    let meta: Value = serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
    if meta.get("zarr_format") != Some(&Value::from(3)) {
        return Err(bad("zarr_format is not 3".into()));
    }
    if meta.get("node_type").and_then(Value::as_str) != Some("group") {
        return Err(bad("node_type is not \"group\"".into()));
    }
    let mut attrs = match meta.get("attributes") {
        Some(Value::Object(m)) => m.clone(),
        None => Map::new(),
        Some(_) => return Err(bad("attributes is not an object".into())),
    };
    let fmt_bad = |m: &str| StoreError::corrupt(Damage::group(dir, Problem::Format(m.into())));
    let Some(Value::Object(tag)) = attrs.get_mut("whirl") else {
        return Err(fmt_bad("no `whirl` attribute"));
    };
    let format = tag.get("format").and_then(Value::as_u64);
    if format != Some(GROUP_FORMAT) {
        return Err(fmt_bad(&format!(
            "format {} (this build reads format {GROUP_FORMAT})",
            tag.get("format").unwrap_or(&Value::Null)
        )));
    }
    let stored = tag.remove(ATTRIBUTES_DIGEST);
    let computed = attributes_digest(&attrs);
    match stored {
        Some(Value::String(s)) if s == computed => {}
        stored => {
            return Err(StoreError::corrupt(Damage::group(
                dir,
                Problem::AttributesMismatch {
                    stored: stored.map(|s| s.as_str().unwrap_or("(not a string)").to_string()),
                    computed,
                },
            )))
        }
    }
    let whirl = attrs.remove("whirl").unwrap_or_default();
    let provenance = whirl
        .get(PROVENANCE)
        .and_then(|p| serde_json::from_value(p.clone()).ok());
    let kind = whirl
        .get("kind")
        .and_then(Value::as_str)
        .ok_or_else(|| fmt_bad("no `whirl.kind`"))?
        .to_string();
    let digests = match attrs.remove("digests") {
        None => None,
        Some(v) => Some(serde_json::from_value(v).map_err(|e| {
            StoreError::corrupt(Damage::group(dir, Problem::Digests(e.to_string())))
        })?),
    };
    Ok(GroupHeader {
        kind,
        digests,
        provenance,
        attrs,
    })
}

/// Reads the group at `dir` and verifies it completely (see the module docs).
///
/// Guarantees: either every array's bytes match their recorded blake3 digests (and data types and
/// shapes) and the checkpoint is returned with arrays sorted by name, or an error is returned:
/// [`StoreError::NotFound`] if `dir` does not exist, [`StoreError::Corrupt`] naming the array and
/// problem if anything is damaged or torn, [`StoreError::Io`] for a read failure.
pub fn read_checkpoint(dir: &Path) -> Result<Checkpoint, StoreError> {
    read_group(dir).map(|(_, cp)| cp)
}

/// Like [`read_checkpoint`], also returning the group's `whirl.kind`.
pub fn read_group(dir: &Path) -> Result<(String, Checkpoint), StoreError> {
    let header = read_header(dir)?;
    let digests = header.digests.ok_or_else(|| {
        StoreError::corrupt(Damage::group(
            dir,
            Problem::Digests("no `digests` attribute".into()),
        ))
    })?;
    // The array folders present must be exactly those listed.
    for (name, _) in super::fsio::subdirs(dir)? {
        if !digests.contains_key(&name) {
            return Err(StoreError::corrupt(Damage::array(
                dir,
                &name,
                Problem::ArrayUnlisted,
            )));
        }
    }
    let store = Arc::new(FilesystemStore::new(dir).map_err(|e| StoreError::zarr(dir, e))?);
    let mut arrays = Vec::with_capacity(digests.len());
    for (name, digest) in &digests {
        let data = read_array(dir, &store, name, digest)
            .map_err(|p| StoreError::corrupt(Damage::array(dir, name, p)))?;
        arrays.push((name.clone(), data));
    }
    Ok((
        header.kind,
        Checkpoint {
            attrs: Value::Object(header.attrs),
            arrays,
        },
    ))
}

/// Reads and verifies one array; the error is the problem found.
fn read_array(
    dir: &Path,
    store: &Arc<FilesystemStore>,
    name: &str,
    digest: &ArrayDigest,
) -> Result<ArrayData, Problem> {
    if check_name(name).is_err() {
        return Err(Problem::Digests(format!("invalid array name `{name}`")));
    }
    let adir = dir.join(name);
    if !adir.is_dir() {
        return Err(Problem::ArrayMissing);
    }
    if !adir.join("zarr.json").is_file() {
        return Err(Problem::ArrayMetadata("zarr.json is missing".into()));
    }
    let array = Array::open(store.clone(), &format!("/{name}"))
        .map_err(|e| Problem::ArrayMetadata(e.to_string()))?;
    let found_dtype = match array.metadata() {
        ArrayMetadata::V3(m) => m.data_type.name().to_string(),
        ArrayMetadata::V2(_) => return Err(Problem::ArrayMetadata("a Zarr v2 array".into())),
    };
    let dtype = DType::from_name(&digest.dtype).ok_or_else(|| Problem::DtypeMismatch {
        stored: digest.dtype.clone(),
        found: found_dtype.clone(),
    })?;
    if found_dtype != digest.dtype {
        return Err(Problem::DtypeMismatch {
            stored: digest.dtype.clone(),
            found: found_dtype,
        });
    }
    if array.shape() != digest.shape.as_slice() {
        return Err(Problem::ShapeMismatch {
            stored: digest.shape.clone(),
            found: array.shape().to_vec(),
        });
    }
    let n = ArrayData::shape_len(&digest.shape)
        .ok_or_else(|| Problem::Chunking(format!("shape {:?} too large", digest.shape)))?;
    let data = if n == 0 {
        with_element!(dtype, T => T::wrap(digest.shape.clone(), Vec::new()))
    } else {
        with_element!(dtype, T => read_chunk::<T>(&array, &digest.shape, n)?)
    };
    check_digest(data, digest)
}

/// Reads and decodes the one chunk of `array` (of `n > 0` elements of `T`, shape `shape`), its
/// crc32c checked, through zarrs' ndarray support: the decoded [`ArrayD`] becomes the
/// [`ArrayData`] without a copy. The error is the problem found.
fn read_chunk<T: StoreElement>(
    array: &Array<FilesystemStore>,
    shape: &[u64],
    n: usize,
) -> Result<ArrayData, Problem> {
    if array.chunk_grid_shape().iter().any(|&c| c != 1) {
        return Err(Problem::Chunking(format!(
            "chunk grid {:?}, expected one chunk",
            array.chunk_grid_shape()
        )));
    }
    let origin = vec![0u64; shape.len()];
    // Check the encoded length before decoding, so a damaged shape cannot make us allocate wildly.
    let encoded = array
        .retrieve_encoded_chunk(&origin)
        .map_err(|e| Problem::ChunkUnreadable(e.to_string()))?
        .ok_or(Problem::ChunkMissing)?;
    let expected = (n as u64) * T::DTYPE.size() + 4;
    if encoded.len() as u64 != expected {
        return Err(Problem::ChunkSize {
            expected,
            found: encoded.len() as u64,
        });
    }
    drop(encoded);
    let opts = CodecOptions::default().with_validate_checksums(true);
    // zarrs should not panic on bad bytes; guard anyway so damage is reported, not fatal.
    let decoded: ArrayD<T> = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        array.retrieve_chunk_opt::<ArrayD<T>>(&origin, &opts)
    }))
    .map_err(|_| Problem::ChunkUnreadable("the decoder panicked".into()))?
    .map_err(|e| Problem::ChunkUnreadable(e.to_string()))?;
    let data = ArrayData::from(decoded);
    if data.shape() != shape {
        return Err(Problem::ChunkUnreadable(format!(
            "decoded shape {:?}, expected {shape:?}",
            data.shape()
        )));
    }
    Ok(data)
}

fn check_digest(data: ArrayData, digest: &ArrayDigest) -> Result<ArrayData, Problem> {
    let computed = data.digest();
    if computed == digest.blake3 {
        Ok(data)
    } else {
        Err(Problem::DigestMismatch {
            stored: digest.blake3.clone(),
            computed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{s, Array2};

    /// An array not in C order (transposed) or not spanning its buffer (sliced) comes into the
    /// store in C order, like one that does; the view gives back its shape and values.
    #[test]
    fn an_ndarray_array_of_any_layout_comes_in_c_order() {
        let a = Array2::from_shape_vec((2, 3), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        let f64_2d = |shape: Vec<u64>, data: Vec<f64>| ArrayData::F64 { shape, data };
        let c = ArrayData::from(a.clone());
        assert_eq!(c, f64_2d(vec![2, 3], vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]));
        assert_eq!(c.view2::<f64>().unwrap(), a);
        let t = ArrayData::from(a.t().to_owned());
        assert_eq!(t, f64_2d(vec![3, 2], vec![0.0, 3.0, 1.0, 4.0, 2.0, 5.0]));
        let mut sliced = a.clone();
        sliced.slice_collapse(s![1.., 1..]);
        assert_eq!(ArrayData::from(sliced), f64_2d(vec![1, 2], vec![4.0, 5.0]));
        assert!(c.view::<u64>().is_none());
        assert!(f64_2d(vec![2, 3], vec![0.0; 5]).view::<f64>().is_none());
    }
}
