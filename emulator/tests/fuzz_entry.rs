//! The emulators' fuzz entry points on random bytes: no panic, and the laser's counters are the
//! driver parser's own (the emulated scanner only listens).

use mmae_driver_bridge::lms200::{Units, scan};
use proptest::prelude::*;

proptest! {
    #[test]
    fn lms200_fuzz_parse_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..3000)) {
        let stats = mmae_emulator::lms200::fuzz_parse(&bytes);
        prop_assert_eq!(stats, mmae_driver_bridge::lms200::fuzz_parse(&bytes));
    }

    #[test]
    fn arcos_fuzz_parse_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        mmae_emulator::arcos::fuzz_parse(&bytes);
    }
}

#[test]
fn lms200_fuzz_parse_decodes_a_scan() {
    let mut telegram = Vec::new();
    scan::encode_scan(&[1.5; scan::BEAMS], Units::Mm, 0, &mut telegram);
    let stats = mmae_emulator::lms200::fuzz_parse(&telegram);
    assert_eq!((stats.telegrams, stats.dropped_bytes), (1, 0));
}
