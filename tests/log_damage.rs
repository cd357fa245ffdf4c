//! A damaged byte loses only what it touches: one byte flipped at random places in a real run's
//! log (a process group's), and the reader resynchronises at the next intact record — only the
//! record holding the byte is lost, listed as damaged with its offset, and the tail is torn only
//! when the byte is in the last record.
mod common;

use aeroloop_runtime::log::{LogEntry, LogReader, TailState};
use common::*;

fn read(path: &std::path::Path) -> (Vec<LogEntry>, TailState, Vec<u64>) {
    let mut r = LogReader::open(path).expect("the header is intact");
    let entries = r
        .records()
        .collect::<Result<Vec<_>, _>>()
        .expect("no I/O error");
    let tail = r.tail().cloned().expect("read to the end");
    let damaged = r.damaged().iter().map(|d| d.offset).collect();
    (entries, tail, damaged)
}

#[test]
fn a_flipped_byte_anywhere_loses_only_its_record() {
    let dir = scratch("log-damage");
    let log = run_ok(
        &dir,
        "scalar",
        &deploy_with_duration("scalar-ocm.toml", 2.0),
        &[],
    );
    let bytes = std::fs::read(&log).expect("log");
    let (full, tail, damaged) = read(&log);
    assert_eq!(tail, TailState::Clean);
    assert!(damaged.is_empty());
    assert!(full.len() > 10_000, "a real log: {} records", full.len());
    let first = full[0].offset as usize;
    let damaged_path = dir.join("damaged.alog");
    // A fixed sequence of places (xorshift), so the test is the same every time.
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for round in 0..40 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let at = first + (x as usize) % (bytes.len() - first);
        let mut b = bytes.clone();
        b[at] ^= 1 << (round % 8);
        std::fs::write(&damaged_path, &b).expect("write");
        // The record holding the byte.
        let hit = full.partition_point(|e| e.offset as usize <= at) - 1;
        let (entries, tail, damaged) = read(&damaged_path);
        let mut expected = full.clone();
        expected.remove(hit);
        assert_eq!(
            entries.len(),
            expected.len(),
            "byte {at} (record {hit} of {}): {} records read",
            full.len(),
            entries.len()
        );
        assert!(entries == expected, "byte {at}: other records changed");
        if hit == full.len() - 1 {
            assert!(
                matches!(tail, TailState::Torn { offset, .. } if offset == full[hit].offset),
                "byte {at} in the last record: {tail:?}"
            );
        } else {
            assert_eq!(tail, TailState::Clean, "byte {at}: {tail:?}");
            assert_eq!(damaged, vec![full[hit].offset], "byte {at}");
        }
    }
    // The command a user runs reads it too, and says where the damage was.
    let mut b = bytes.clone();
    let mid = full[full.len() / 2].offset as usize;
    b[mid] ^= 0x80; // the length field's low byte
    std::fs::write(&damaged_path, &b).expect("write");
    let out = aeroloop()
        .args(["log", "summary"])
        .arg(&damaged_path)
        .output()
        .expect("aeroloop runs");
    assert!(out.status.success(), "{}", text(&out));
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("tail        clean"), "{s}");
    assert!(
        s.contains("damaged     1 places skipped") && s.contains(&format!("at byte {mid}")),
        "{s}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
