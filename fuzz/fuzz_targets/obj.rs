//! The OBJ reader on arbitrary bytes.
#![no_main]

use handsim::model::parse_obj;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = parse_obj(std::path::Path::new("fuzz.obj"), data);
});
