//! The files of a glTF rig: the GLB container, buffers as `data:` URIs or files beside the
//! `.gltf`, external images; all gathered into one binary buffer so that the output is one
//! self-contained file.

use base64::Engine as _;
use serde_json::Value;
use std::path::Path;

/// The JSON chunk and the BIN chunk (if any) of a GLB.
pub(crate) fn parse_glb(bytes: &[u8]) -> Result<(Value, Option<Vec<u8>>), String> {
    let word = |at: usize| -> Option<u32> {
        let b = bytes.get(at..at + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let bad = |what: &str| format!("malformed GLB: {what}");
    if word(4) != Some(2) {
        return Err(bad("not version 2"));
    }
    let total = word(8).ok_or_else(|| bad("short header"))? as usize;
    if total > bytes.len() {
        return Err(bad("shorter than its header says"));
    }
    let mut at = 12;
    let mut json = None;
    let mut bin = None;
    while at + 8 <= total {
        let len = word(at).ok_or_else(|| bad("short chunk header"))? as usize;
        let kind = word(at + 4).ok_or_else(|| bad("short chunk header"))?;
        let body = bytes
            .get(at + 8..at + 8 + len)
            .filter(|_| at + 8 + len <= total)
            .ok_or_else(|| bad("a chunk runs past the end"))?;
        match kind {
            0x4E4F_534A if json.is_none() => {
                // Padding is spaces; some writers pad with zeros.
                let end = body
                    .iter()
                    .rposition(|&c| c != 0 && c != b' ')
                    .map_or(0, |k| k + 1);
                json = Some(
                    serde_json::from_slice::<Value>(&body[..end])
                        .map_err(|e| bad(&format!("its JSON chunk: {e}")))?,
                );
            }
            0x004E_4942 if bin.is_none() => bin = Some(body.to_vec()),
            _ => {}
        }
        at += 8 + len;
    }
    Ok((json.ok_or_else(|| bad("no JSON chunk"))?, bin))
}

/// The bytes of a `data:` URI's base64 payload.
fn data_uri(uri: &str) -> Option<Result<Vec<u8>, String>> {
    let rest = uri.strip_prefix("data:")?;
    Some(match rest.split_once(";base64,") {
        Some((_, data)) => base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| format!("a data: URI is not base64: {e}")),
        None => Err("a data: URI is not base64".to_string()),
    })
}

/// A URI's `%XX` escapes decoded (external files are named by URI).
fn unescape(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn external(dir: &Path, uri: &str) -> Result<Vec<u8>, String> {
    if let Some(bytes) = data_uri(uri) {
        return bytes;
    }
    let file = dir.join(unescape(uri));
    std::fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))
}

/// Appends `bytes` to `bin` at a 4-byte boundary; gives their offset.
pub(crate) fn append(bin: &mut Vec<u8>, bytes: &[u8]) -> usize {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let at = bin.len();
    bin.extend_from_slice(bytes);
    at
}

/// Every buffer gathered into buffer 0 (views rebased) and external images embedded as views.
pub(crate) fn gather(
    mut json: Value,
    chunk: Option<Vec<u8>>,
    dir: &Path,
) -> Result<(Value, Vec<u8>), String> {
    let Some(root) = json.as_object_mut() else {
        return Err("the glTF JSON is not an object".into());
    };
    let buffers = root
        .get("buffers")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    let mut chunk = chunk;
    let mut bin = Vec::new();
    let mut bases = Vec::with_capacity(buffers.len());
    for (i, b) in buffers.iter().enumerate() {
        let length = b
            .get("byteLength")
            .and_then(Value::as_u64)
            .ok_or_else(|| format!("buffer {i} has no byteLength"))? as usize;
        let data = match b.get("uri").and_then(Value::as_str) {
            Some(uri) => external(dir, uri).map_err(|e| format!("buffer {i}: {e}"))?,
            None if i == 0 => chunk
                .take()
                .ok_or_else(|| "buffer 0 has no data (no GLB binary chunk)".to_string())?,
            None => return Err(format!("buffer {i} has no uri: its data is missing")),
        };
        let data = data
            .get(..length)
            .ok_or_else(|| format!("buffer {i} holds {} of its {length} bytes", data.len()))?;
        bases.push(append(&mut bin, data));
    }
    if let Some(views) = root.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for (k, v) in views.iter_mut().enumerate() {
            let b = v.get("buffer").and_then(Value::as_u64).unwrap_or(u64::MAX) as usize;
            let base = *bases
                .get(b)
                .ok_or_else(|| format!("bufferView {k} names a missing buffer"))?;
            let offset = v.get("byteOffset").and_then(Value::as_u64).unwrap_or(0);
            let rebased = (base as u64)
                .checked_add(offset)
                .ok_or_else(|| format!("bufferView {k} has an impossible byteOffset"))?;
            let view = v
                .as_object_mut()
                .ok_or_else(|| format!("bufferView {k} is not an object"))?;
            view.insert("buffer".into(), Value::from(0));
            view.insert("byteOffset".into(), Value::from(rebased));
            // EXT_meshopt_compression names the buffer of its compressed data too.
            if let Some(meshopt) = view
                .get_mut("extensions")
                .and_then(|e| e.get_mut("EXT_meshopt_compression"))
                .and_then(Value::as_object_mut)
            {
                let b = meshopt
                    .get("buffer")
                    .and_then(Value::as_u64)
                    .unwrap_or(u64::MAX);
                let base = *bases.get(b as usize).ok_or_else(|| {
                    format!("bufferView {k}'s meshopt data names a missing buffer")
                })?;
                let offset = meshopt
                    .get("byteOffset")
                    .and_then(Value::as_u64)
                    .unwrap_or(0);
                meshopt.insert("buffer".into(), Value::from(0));
                meshopt.insert(
                    "byteOffset".into(),
                    Value::from(base as u64 + offset.min(u64::MAX / 2)),
                );
            }
        }
    }
    let mut new_views = Vec::new();
    let first_new = root
        .get("bufferViews")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    if let Some(images) = root.get_mut("images").and_then(Value::as_array_mut) {
        for (k, image) in images.iter_mut().enumerate() {
            let Some(uri) = image.get("uri").and_then(Value::as_str) else {
                continue;
            };
            if uri.starts_with("data:") {
                continue;
            }
            let uri = uri.to_string();
            let bytes = external(dir, &uri).map_err(|e| format!("image {k}: {e}"))?;
            let mime = mime_of(&uri, &bytes)
                .ok_or_else(|| format!("image {k} ({uri}): not PNG, JPEG, WebP or KTX2"))?;
            let at = append(&mut bin, &bytes);
            let obj = image.as_object_mut().ok_or("an image is not an object")?;
            obj.remove("uri");
            obj.insert("mimeType".into(), Value::from(mime));
            obj.insert(
                "bufferView".into(),
                Value::from(first_new + new_views.len()),
            );
            new_views.push(
                serde_json::json!({"buffer": 0, "byteOffset": at, "byteLength": bytes.len()}),
            );
        }
    }
    if !new_views.is_empty() {
        let views = root
            .entry("bufferViews")
            .or_insert_with(|| Value::Array(Vec::new()));
        if let Some(views) = views.as_array_mut() {
            views.extend(new_views);
        }
    }
    let mut buffer0 = buffers
        .first()
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default();
    buffer0.remove("uri");
    buffer0.insert("byteLength".into(), Value::from(bin.len()));
    root.insert("buffers".into(), Value::Array(vec![Value::Object(buffer0)]));
    Ok((json, bin))
}

fn mime_of(uri: &str, bytes: &[u8]) -> Option<&'static str> {
    let lower = uri.to_ascii_lowercase();
    if bytes.starts_with(b"\x89PNG") || lower.ends_with(".png") {
        Some("image/png")
    } else if bytes.starts_with(&[0xFF, 0xD8])
        || lower.ends_with(".jpg")
        || lower.ends_with(".jpeg")
    {
        Some("image/jpeg")
    } else if bytes.get(8..12) == Some(b"WEBP") || lower.ends_with(".webp") {
        Some("image/webp")
    } else if bytes.starts_with(b"\xABKTX 20") || lower.ends_with(".ktx2") {
        Some("image/ktx2")
    } else {
        None
    }
}
