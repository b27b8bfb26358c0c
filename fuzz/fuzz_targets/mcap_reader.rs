//! Any bytes as a recording: `RecordingReader` must return items or errors, never panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("daf-fuzz-{}.mcap", std::process::id()));
    std::fs::write(&path, data).unwrap();
    if let Ok(reader) = daf::recording::RecordingReader::open(&path) {
        // Bounded: a reader that never ends is a bug too (libFuzzer's -timeout reports it).
        for item in reader.take(1_000_000) {
            let _ = item;
        }
    }
});
