//! Arbitrary bytes through the `.mmae` loader (`mmae_weights::from_bytes`), twice: as they are,
//! and with the header's length and the CRC-32 made to fit, so that mutations get past the
//! checksum into the postcard decoder and the model validation. Nothing may panic; a model that
//! loads must validate and re-encode to a file that loads to the same bytes again.

#![no_main]

use libfuzzer_sys::fuzz_target;
use mmae_weights::{MAGIC, from_bytes, to_bytes};

/// Magic (8), version (u16), payload length (u64).
const HEADER_LEN: usize = 18;
/// The CRC-32 of the payload (u32).
const TRAILER_LEN: usize = 4;

fuzz_target!(|data: &[u8]| {
    check(data);
    if let Some(framed) = with_fitting_frame(data) {
        check(&framed);
    }
});

fn check(bytes: &[u8]) {
    let Ok(model) = from_bytes(bytes) else { return };
    assert!(model.validate().is_ok(), "a loaded model must validate");
    let encoded = to_bytes(&model).expect("a loaded model must encode");
    let again = from_bytes(&encoded).expect("an encoded model must load");
    assert_eq!(to_bytes(&again).expect("encodes"), encoded, "encoding must be stable");
}

/// The input with the length field set to what follows the header and the trailer's CRC
/// recomputed, if it starts with the magic and is long enough to hold a header and a trailer.
fn with_fitting_frame(data: &[u8]) -> Option<Vec<u8>> {
    if data.len() < HEADER_LEN + TRAILER_LEN || data[..MAGIC.len()] != MAGIC {
        return None;
    }
    let mut out = data.to_vec();
    let payload_end = out.len() - TRAILER_LEN;
    let payload_len = (payload_end - HEADER_LEN) as u64;
    out[10..HEADER_LEN].copy_from_slice(&payload_len.to_le_bytes());
    let crc = crc32fast::hash(&out[HEADER_LEN..payload_end]);
    out[payload_end..].copy_from_slice(&crc.to_le_bytes());
    Some(out)
}
