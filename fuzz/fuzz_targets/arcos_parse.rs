//! Arbitrary bytes through the ARCOS stream parser, the command, SIP and CONFIGpac decoders and
//! the emulated controller: none of them may panic, and what decodes must re-encode to the same.

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    mmae_driver_bridge::arcos::fuzz_parse(data);
});
