//! Arbitrary bytes through the `.mmds` reader (`mmae_sim::dataset::DatasetReader`), twice: as
//! they are, and with the CRC-32 of every record that fits recomputed, so that mutations get
//! past the checksums into the postcard decoders and the value checks. Nothing may panic; every
//! frame read must be storable, and a file read to its end must have been read to its last byte.

#![no_main]

use libfuzzer_sys::fuzz_target;
use mmae_sim::dataset::{DatasetReader, MAGIC};

fuzz_target!(|data: &[u8]| {
    check(data);
    let fixed = with_fitting_crcs(data);
    if fixed != data {
        check(&fixed);
    }
});

fn check(bytes: &[u8]) {
    let Ok(mut reader) = DatasetReader::open(bytes) else { return };
    assert!(reader.header().validate().is_ok(), "an opened header must validate");
    let mut frames = 0u64;
    loop {
        match reader.next_frame() {
            Ok(Some(frame)) => {
                assert_eq!(frame.first_invalid(), None, "a frame read must be storable");
                frames += 1;
                assert_eq!(reader.frames_read(), frames);
            }
            Ok(None) => {
                // There is no trailer: the end is clean only between two records.
                assert_eq!(reader.offset(), bytes.len() as u64, "a clean end must be the end of the input");
                break;
            }
            Err(_) => {
                assert!(reader.offset() < bytes.len() as u64, "an error must come before the end");
                break;
            }
        }
    }
    // After the end or an error the reader stays finished.
    assert!(matches!(reader.next_frame(), Ok(None)));
}

/// The input with the CRC-32 after each record that fits in it recomputed, up to the first that
/// does not.
fn with_fitting_crcs(data: &[u8]) -> Vec<u8> {
    let mut out = data.to_vec();
    if out.len() < MAGIC.len() || out[..MAGIC.len()] != MAGIC {
        return out;
    }
    let mut at = MAGIC.len();
    while let Some(field) = out.get(at..at + 4) {
        let len = u32::from_le_bytes([field[0], field[1], field[2], field[3]]) as usize;
        let payload = at + 4;
        let Some(end) = payload.checked_add(len).filter(|end| end + 4 <= out.len()) else { break };
        let crc = crc32fast::hash(&out[payload..end]);
        out[end..end + 4].copy_from_slice(&crc.to_le_bytes());
        at = end + 4;
    }
    out
}
