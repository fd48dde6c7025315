//! The motion parsers (CSV and JSON) on arbitrary text, and the frame count
//! of what parses.
#![no_main]

use handsim::runtime::Motion;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = std::path::Path::new("fuzz.motion");
    for m in [Motion::parse_csv(text, path), Motion::parse_json(text, path)].into_iter().flatten() {
        let _ = m.frame_count(30.0, path);
        let _ = m.pose_at(0.5 * (m.start() + m.end()));
    }
});
