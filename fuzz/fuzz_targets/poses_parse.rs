//! Arbitrary bytes through the `.poses` reader (`mmae_sim::poses::parse`, after UTF-8 decoding
//! as `poses::read` does). Nothing may panic; parsed poses must be finite, written out by
//! `poses::format` they must read back as as many poses, and spreading them must work.

#![no_main]

use libfuzzer_sys::fuzz_target;
use mmae_sim::poses;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new("fuzz.poses");
    let Ok(list) = poses::parse(text, path) else { return };
    for p in &list {
        assert!(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite(), "pose {p:?}");
    }
    let written = poses::format(&list);
    let again = poses::parse(&written, path).expect("what format writes must parse");
    assert_eq!(again.len(), list.len());
    let spread = poses::spread(&list, 0, list.len().min(8));
    assert!(spread.len() <= list.len().min(8));
});
