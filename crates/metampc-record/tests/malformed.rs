//! Malformed recordings give an error, never a panic or an abort (issue 22).

use metampc_record::{RecordError, read_recording, read_summary};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn scratch(name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("metampc-record-{name}-{}.mcap", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn a_record_of_length_two_to_the_64_is_an_error() {
    let mut bytes = MAGIC.to_vec();
    bytes.push(0x01); // header opcode
    bytes.extend_from_slice(&u64::MAX.to_le_bytes());
    bytes.extend_from_slice(&[0; 16]);
    let path = scratch("huge", &bytes);
    assert!(read_recording(&path).is_err());
    let _ = read_summary(&path);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn truncated_and_garbage_files_are_errors() {
    for (name, bytes) in [("empty", Vec::new()), ("magic", MAGIC.to_vec()), ("garbage", vec![0xab; 300])] {
        let path = scratch(name, &bytes);
        assert!(read_recording(&path).is_err(), "{name}");
        std::fs::remove_file(&path).unwrap();
    }
    assert!(matches!(read_recording("/dev/zero"), Err(RecordError::File(_))));
}
