//! Inputs found by the fuzz targets in `fuzz/` that once panicked, replayed through the
//! main code paths (the library reader and the `daf replay` command) so they stay fixed.

use daf::recording::RecordingReader;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_daf");

/// `fuzz/` `mcap_reader`, crash-e2fc5914: an MCAP header record followed by a 34-byte
/// attachment record whose header leaves no room for its CRC. mcap 0.26's `parse_record`
/// sliced `body[32..30]` and panicked.
const ATTACHMENT_WITHOUT_CRC: &str = "894d434150300d0a092200000000000000000000001a00000000000000\
     00000000000000000000000000000000000000000000000000000000000000000000000000000000002e3236\
     2e300c05010000000000000006502b0d0a";

fn unhex(s: &str) -> Vec<u8> {
    let s: String = s.split_whitespace().collect();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn short_attachment_record_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("crash-attachment.mcap");
    let bytes = unhex(ATTACHMENT_WITHOUT_CRC);
    assert_eq!(bytes.len(), 90);
    std::fs::write(&file, &bytes).unwrap();

    let err = match RecordingReader::open(&file) {
        Err(e) => e.to_string(),
        Ok(r) => r
            .filter_map(Result::err)
            .map(|e| e.to_string())
            .next()
            .expect("an error for the damaged record"),
    };
    assert!(
        err.contains(
            "attachment record of 34 bytes is shorter than its 32-byte header and 4-byte CRC"
        ),
        "{err}"
    );

    let o = Command::new(BIN).arg("replay").arg(&file).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        matches!(o.status.code(), Some(1 | 2)),
        "exit {:?}: {stderr}",
        o.status.code()
    );
    assert!(stderr.contains(&file.display().to_string()), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
