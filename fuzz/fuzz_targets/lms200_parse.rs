//! Arbitrary bytes through the LMS200 stream parsers, the scan decoder, the reply decoders and
//! the emulator: none of them may panic.

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    mmae_driver_bridge::lms200::fuzz_parse(data);
});
