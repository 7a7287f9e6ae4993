//! Fuzzes the caustic volume decoder. Half the inputs get a valid magic, version and
//! checksum wrapped around them, so the fuzzer reaches the header and data parsing
//! behind the checksum; any bytes must decode or give an error, never panic.
#![no_main]

use engine::caustics::{CausticVolume, FORMAT_VERSION};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = CausticVolume::decode(data);
    let mut wrapped = b"CAUSTVOL".to_vec();
    wrapped.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    wrapped.extend_from_slice(data);
    let checksum = blake3::hash(&wrapped);
    wrapped.extend_from_slice(checksum.as_bytes());
    let _ = CausticVolume::decode(&wrapped);
});
