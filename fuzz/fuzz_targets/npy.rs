//! The `.npy` reader on arbitrary bytes, as every element type the assets use.
#![no_main]

use handsim::model::parse_npy;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzz.npy");
    let _ = parse_npy::<f64>(path, data);
    let _ = parse_npy::<f32>(path, data);
    let _ = parse_npy::<u32>(path, data);
});
