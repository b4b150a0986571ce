//! The binary buffer (views and accessors appended to one `Vec<u8>`) and the two containers:
//! GLB (12-byte header, a JSON chunk padded with spaces, a BIN chunk padded with zeros) and
//! `.gltf` with the buffer as a base64 data URI.

use super::GltfError;
use base64::Engine as _;
use gltf_json::accessor::{ComponentType, GenericComponentType, Type};
use gltf_json::buffer::{Target, View};
use gltf_json::validation::{Checked, USize64};
use gltf_json::{Accessor, Buffer, Index, Root, Value};

/// `glTF`, little-endian.
const GLB_MAGIC: u32 = 0x4654_6C67;
/// `JSON`, little-endian.
const CHUNK_JSON: u32 = 0x4E4F_534A;
/// `BIN\0`, little-endian.
const CHUNK_BIN: u32 = 0x004E_4942;
/// Length of the GLB header.
pub(super) const HEADER_LEN: usize = 12;
/// Length of a chunk header (length + type).
pub(super) const CHUNK_HEADER_LEN: usize = 8;

/// The buffer being filled, and the glTF document whose views and accessors point into it.
pub(super) struct Builder {
    /// The document (buffer 0 is added by [`Builder::finish`]).
    pub root: Root,
    bin: Vec<u8>,
}

/// How an accessor's elements look.
#[derive(Clone, Copy)]
pub(super) struct Layout {
    /// The element type (`SCALAR`, `VEC3`, …).
    pub kind: Type,
    /// The component type.
    pub component: ComponentType,
    /// The view's target, for vertex attributes and indices.
    pub target: Option<Target>,
}

impl Builder {
    /// An empty document and buffer.
    pub fn new(root: Root) -> Builder {
        Builder {
            root,
            bin: Vec::new(),
        }
    }

    /// Appends `bytes` (one view, 4-byte aligned) holding `count` elements of `layout`, and an
    /// accessor over them with `bounds` (`(min, max)`, where glTF requires them).
    pub fn accessor(
        &mut self,
        bytes: &[u8],
        count: usize,
        layout: Layout,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
    ) -> Index<Accessor> {
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let view = self.root.push(View {
            buffer: Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: layout.target.map(Checked::Valid),
            extensions: None,
            extras: Default::default(),
        });
        let (min, max) = match bounds {
            Some((lo, hi)) => (Some(json_numbers(&lo)), Some(json_numbers(&hi))),
            None => (None, None),
        };
        self.root.push(Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Checked::Valid(GenericComponentType(layout.component)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(layout.kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// Adds buffer 0 over everything appended; gives the document and the buffer's bytes.
    pub fn finish(mut self) -> Result<(Root, Vec<u8>), GltfError> {
        let len = self.bin.len() as u64;
        if len > u64::from(u32::MAX) - 4096 {
            return Err(GltfError::TooLarge(len));
        }
        self.root.push(Buffer {
            byte_length: USize64(len),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        });
        Ok((self.root, self.bin))
    }
}

/// `[f32]` as little-endian bytes.
pub(super) fn f32_bytes(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

/// `[u16]` as little-endian bytes.
pub(super) fn u16_bytes(values: impl IntoIterator<Item = u16>) -> Vec<u8> {
    values.into_iter().flat_map(u16::to_le_bytes).collect()
}

/// `[u32]` as little-endian bytes.
pub(super) fn u32_bytes(values: impl IntoIterator<Item = u32>) -> Vec<u8> {
    values.into_iter().flat_map(u32::to_le_bytes).collect()
}

/// Component-wise bounds of `items` as f32 (the values the accessor holds), for accessor
/// `min`/`max`.
pub(super) fn bounds<const N: usize>(items: &[[f32; N]]) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![f64::INFINITY; N];
    let mut hi = vec![f64::NEG_INFINITY; N];
    for item in items {
        for (k, &v) in item.iter().enumerate() {
            lo[k] = lo[k].min(f64::from(v));
            hi[k] = hi[k].max(f64::from(v));
        }
    }
    (lo, hi)
}

fn json_numbers(values: &[f64]) -> Value {
    Value::Array(values.iter().map(|&v| Value::from(v)).collect())
}

/// The GLB of a document whose buffer 0 is `bin`.
pub(super) fn glb(root: &Root, bin: Vec<u8>) -> Result<Vec<u8>, GltfError> {
    glb_of_json(root.to_vec()?, bin)
}

/// The GLB of a serialised document whose buffer 0 is `bin` (for documents with extensions
/// the typed [`Root`] does not hold).
pub(super) fn glb_of_json(mut json: Vec<u8>, mut bin: Vec<u8>) -> Result<Vec<u8>, GltfError> {
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = HEADER_LEN + CHUNK_HEADER_LEN + json.len() + CHUNK_HEADER_LEN + bin.len();
    let total32 = u32::try_from(total).map_err(|_| GltfError::TooLarge(total as u64))?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(&GLB_MAGIC.to_le_bytes());
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    // Both chunk lengths are below the total, which fits in u32.
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
    out.extend_from_slice(&bin);
    Ok(out)
}

/// The `.gltf` JSON of a document whose buffer 0 is `bin`, embedded as a base64 data URI.
pub(super) fn embedded(mut root: Root, bin: &[u8]) -> Result<Vec<u8>, GltfError> {
    let data = base64::engine::general_purpose::STANDARD.encode(bin);
    if let Some(buffer) = root.buffers.first_mut() {
        buffer.uri = Some(format!("data:application/octet-stream;base64,{data}"));
    }
    let mut json = root.to_vec_pretty()?;
    json.push(b'\n');
    Ok(json)
}
