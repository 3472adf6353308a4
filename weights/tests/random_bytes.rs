//! The `.mmae` loader fed random and mutated bytes on stable, as the `weights_load` fuzz target
//! in `fuzz/` feeds it under libFuzzer, so that CI exercises the same entry point: it must never
//! panic, and a model that loads must validate and re-encode stably.

use mmae_weights::{FORMAT_VERSION, MAGIC, Model, ModelKind, from_bytes, to_bytes};

/// Cases per test.
const CASES: usize = 3000;
/// Magic, version, payload length.
const HEADER_LEN: usize = 18;

/// SplitMix64: a fixed, seeded stream of cases, the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn bytes(&mut self, len: usize) -> Vec<u8> {
        (0..len).map(|_| self.next() as u8).collect()
    }
}

/// Loads; checks what the fuzz target checks. Tells whether the bytes loaded.
fn check(bytes: &[u8]) -> bool {
    let Ok(model) = from_bytes(bytes) else { return false };
    assert!(model.validate().is_ok());
    let encoded = to_bytes(&model).expect("a loaded model encodes");
    let again = from_bytes(&encoded).expect("an encoded model loads");
    assert_eq!(to_bytes(&again).unwrap(), encoded);
    true
}

/// The length field and the CRC made to fit the bytes, so that an edit reaches the decoder.
fn fit_frame(bytes: &mut [u8]) {
    let end = bytes.len() - 4;
    bytes[10..HEADER_LEN].copy_from_slice(&((end - HEADER_LEN) as u64).to_le_bytes());
    let crc = crc32fast::hash(&bytes[HEADER_LEN..end]);
    bytes[end..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng(17);
    for _ in 0..CASES {
        let len = rng.below(300);
        let mut bytes = rng.bytes(len);
        assert!(!check(&bytes));
        // With the magic, the version and a fitting frame the bytes reach the payload decoder.
        if bytes.len() >= HEADER_LEN + 4 {
            bytes[..8].copy_from_slice(&MAGIC);
            bytes[8..10].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
            fit_frame(&mut bytes);
            check(&bytes);
        }
    }
}

#[test]
fn edited_models_never_panic() {
    let mut rng = Rng(23);
    let models = [
        to_bytes(&Model::random_sized(ModelKind::Mmae, true, 3, 2, (2, 2, 1), 5)).unwrap(),
        to_bytes(&Model::random_sized(ModelKind::Smae, false, 2, 3, (1, 2, 2), 6)).unwrap(),
    ];
    let mut loaded = 0;
    for case in 0..CASES {
        let mut bytes = models[case % models.len()].clone();
        for _ in 0..1 + rng.below(4) {
            let at = HEADER_LEN + rng.below(bytes.len() - HEADER_LEN - 4);
            match rng.below(3) {
                0 => bytes[at] ^= 1 << rng.below(8),
                1 => bytes[at] = rng.next() as u8,
                _ => {
                    let value = rng.next() as u8;
                    bytes.insert(at, value);
                }
            }
        }
        if rng.below(4) == 0 {
            // Cut inside the payload, keeping room for the trailer.
            let keep = HEADER_LEN + 4 + rng.below(bytes.len() - HEADER_LEN - 4);
            bytes.truncate(keep);
        }
        fit_frame(&mut bytes);
        loaded += usize::from(check(&bytes));
    }
    // Edits of the weights themselves load: the cases reach past the decoder into validation.
    assert!(loaded > 0, "no edited model loaded");
}
