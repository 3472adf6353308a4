//! Arbitrary bytes through the map_server loader (`mmae_sim::mapserver::load_from_bytes`): the
//! input up to its first NUL byte is the YAML descriptor, the rest the image (PNG or PGM, found
//! by its contents). Nothing may panic; a map that loads must have the image's size and the
//! descriptor's resolution and origin.

#![no_main]

use libfuzzer_sys::fuzz_target;
use mmae_sim::mapserver::{load_from_bytes, parse_meta};
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let (text, image) = match data.iter().position(|&b| b == 0) {
        Some(nul) => (&data[..nul], &data[nul + 1..]),
        None => (data, &[][..]),
    };
    let text = String::from_utf8_lossy(text);
    let yaml = Path::new("fuzz/map.yaml");
    let Ok(grid) = load_from_bytes(&text, image, yaml) else { return };

    let meta = parse_meta(&text, yaml).expect("a descriptor that loaded must parse");
    let (width, height) = image::ImageReader::new(std::io::Cursor::new(image))
        .with_guessed_format()
        .expect("reads from memory")
        .into_dimensions()
        .expect("an image that decoded must state its size");
    assert_eq!((grid.width(), grid.height()), (width as usize, height as usize), "the grid has the image's size");
    assert_eq!(grid.occupancy().len(), grid.width() * grid.height());
    assert_eq!(grid.resolution(), meta.resolution);
    assert_eq!(grid.origin(), meta.origin);
});
