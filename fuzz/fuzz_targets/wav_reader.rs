//! Any bytes as a WAV channel and its JSON sidecar: input = sidecar length (u16 LE),
//! the sidecar, then the WAV file; the batch length is the last byte % 64 (0 is refused).
#![no_main]
use daf::recording::wav::{sidecar_path, WavReader};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() < 3 {
        return;
    }
    let n = u16::from_le_bytes([data[0], data[1]]) as usize;
    let rest = &data[2..];
    let (sidecar, wav) = rest.split_at(n.min(rest.len()));
    let dir = std::env::temp_dir().join(format!("daf-fuzz-wav-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let wav_file = dir.join("strain.wav");
    std::fs::write(&wav_file, wav).unwrap();
    std::fs::write(sidecar_path(&wav_file), sidecar).unwrap();
    let batch_len = (*data.last().unwrap() % 64) as usize;
    if let Ok(reader) = WavReader::open(&wav_file, batch_len) {
        for batch in reader.take(1_000_000) {
            let _ = batch;
        }
    }
});
