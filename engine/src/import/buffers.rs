//! Loading a document's buffers: the GLB binary chunk, base64 data URIs, or files next
//! to the `.gltf`, each checked against its declared length. Images' URIs are read
//! the same way.

use std::path::Path;

use base64::Engine as _;
use gltf::buffer::Source;

use super::ImportError;

/// Largest buffer accepted (2 GiB), refused before reading.
const MAX_BUFFER_BYTES: usize = 1 << 31;

/// The bytes of every buffer of `document`, in order.
pub(super) fn load_buffers(
    document: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    base_dir: Option<&Path>,
    file: &str,
) -> Result<Vec<Vec<u8>>, ImportError> {
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let error = |message: String| ImportError::Buffer {
            file: file.to_owned(),
            buffer: buffer.index(),
            message,
        };
        if buffer.length() > MAX_BUFFER_BYTES {
            return Err(ImportError::TooLarge {
                file: file.to_owned(),
                what: format!("the declared length of buffer {}", buffer.index()),
                count: buffer.length(),
                limit: MAX_BUFFER_BYTES,
            });
        }
        let data = match buffer.source() {
            Source::Bin => blob
                .take()
                .ok_or_else(|| error("refers to the GLB binary chunk, which the file does not have".into()))?,
            Source::Uri(uri) => read_uri(uri, base_dir).map_err(error)?,
        };
        if data.len() < buffer.length() {
            return Err(error(format!(
                "holds {} bytes but declares {}",
                data.len(),
                buffer.length()
            )));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// The bytes a buffer's or an image's URI names: a base64 data URI, or a file in the
/// document's folder `base_dir` (none when the document was given as bytes).
pub(super) fn read_uri(uri: &str, base_dir: Option<&Path>) -> Result<Vec<u8>, String> {
    if uri.starts_with("data:") {
        let Some((_, payload)) = uri.split_once(";base64,") else {
            return Err("data URI is not base64-encoded".into());
        };
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| format!("bad base64 in data URI: {e}"));
    }
    let Some(base) = base_dir else {
        return Err(format!(
            "refers to the external file {uri:?}, but the document was given as bytes"
        ));
    };
    let decoded = percent_decode(uri);
    if Path::new(&decoded).is_absolute() || decoded.split(['/', '\\']).any(|part| part == "..") {
        return Err(format!("refers to {uri:?} outside the document's folder"));
    }
    let path = base.join(&decoded);
    std::fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// Decodes `%XX` escapes in a relative URI.
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).unwrap_or("");
            if let Ok(value) = u8::from_str_radix(hex, 16) {
                out.push(value);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::percent_decode;

    #[test]
    fn percent_escapes_decode() {
        assert_eq!(percent_decode("my%20model.bin"), "my model.bin");
        assert_eq!(percent_decode("bad%zz"), "bad%zz");
        assert_eq!(percent_decode("end%2"), "end%2");
    }
}
