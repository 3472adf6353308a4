//! Fixed-size UTF-8 text fields of the messages: NUL-padded, cut at a character boundary.

/// Text up to the first NUL; bytes written by a careless C client stop at the last valid UTF-8.
pub(crate) fn read_text(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    let bytes = &bytes[..end];
    match core::str::from_utf8(bytes) {
        Ok(text) => text,
        // valid_up_to() marks the longest valid prefix, so this second parse cannot fail.
        Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
    }
}

/// Copies `text` NUL-padded, cut at a character boundary; `false` if it was cut.
pub(crate) fn write_text(buffer: &mut [u8], text: &str) -> bool {
    let mut len = text.len().min(buffer.len());
    while !text.is_char_boundary(len) {
        len -= 1;
    }
    buffer[..len].copy_from_slice(&text.as_bytes()[..len]);
    buffer[len..].fill(0);
    len == text.len()
}
