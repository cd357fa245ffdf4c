//! The logger outside the lockstep barrier: whatever its window, and however far it lags behind the
//! loop, a lockstep run writes the same records as the in-process run, and a logger that stops for
//! a while holds the loop back (the window is back-pressure) without losing a sample. The same
//! holds for ticks issued in batches (`tick_batch`).
mod common;

use aeroloop_runtime::log::Summary;
use common::*;

/// scalar-ocm for `seconds` with `[scheduler] log_window = window`.
fn with_window(seconds: f64, window: u32) -> String {
    let text = deploy_with_duration("scalar-ocm.toml", seconds);
    assert!(
        text.contains("[scheduler]\n"),
        "scalar-ocm has a [scheduler] table"
    );
    text.replace(
        "[scheduler]\n",
        &format!("[scheduler]\nlog_window = {window}\n"),
    )
}

#[test]
fn every_window_writes_the_in_process_records() {
    let dir = scratch("log-window");
    let reference = record_bytes(&run_ok(
        &dir,
        "in-process",
        &with_window(3.0, 64),
        &["--in-process"],
    ));
    // One frame (the logger writes each frame before the next tick), an odd width that does not
    // divide the rate groups, the default, and wider than the run.
    for window in [1, 7, 64, 4096] {
        let log = run_ok(&dir, &format!("w{window}"), &with_window(3.0, window), &[]);
        assert!(
            record_bytes(&log) == reference,
            "log_window = {window}: the records differ from the in-process run"
        );
    }
    // A logger that syncs every batch to the disk before reporting it done writes the same.
    let synced = with_window(3.0, 16).replace(
        "log_window = 16\n",
        "log_window = 16\nlog_durability = \"synced\"\n",
    );
    assert!(synced.contains("synced"));
    let log = run_ok(&dir, "synced", &synced, &[]);
    assert!(
        record_bytes(&log) == reference,
        "log_durability = synced: the records differ"
    );
}

#[test]
fn a_stopped_logger_holds_the_loop_back_and_loses_nothing() {
    let dir = scratch("log-stopped");
    let path = write(&dir, "scenario.toml", &with_window(20.0, 16));
    let guard = RunGuard::new("lstop");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 50_000);
    let logger = pid_of(&guard.run, "logger").expect("the logger runs");
    stop_for(logger, std::time::Duration::from_millis(500));
    let out = child.wait_with_output().expect("launcher exits");
    assert!(out.status.success(), "{}", text(&out));
    let s = Summary::from_path(&log).expect("log");
    assert_eq!(s.ticks, 20_001, "every tick written");
    assert!(
        s.streams.iter().all(|st| st.gaps == 0),
        "no sample missing: {:?}",
        s.streams
    );
    assert!(s.tail.is_clean());
    assert_clean(&guard.run);
}

#[test]
fn ticks_issued_in_batches_write_the_in_process_records() {
    let dir = scratch("tick-batch");
    let reference = record_bytes(&run_ok(
        &dir,
        "in-process",
        &with_window(3.0, 64),
        &["--in-process"],
    ));
    // One tick at a time, batches of 8 and of the whole window; a batch as wide as a narrow window (every batch
    // waits for the logger); an odd batch in an odd window.
    for (window, batch) in [(64, 1), (64, 8), (64, 64), (4, 4), (7, 3)] {
        let text = with_window(3.0, window).replace(
            &format!("log_window = {window}\n"),
            &format!("log_window = {window}\ntick_batch = {batch}\n"),
        );
        assert!(text.contains("tick_batch"));
        let log = run_ok(&dir, &format!("w{window}-b{batch}"), &text, &[]);
        assert!(
            record_bytes(&log) == reference,
            "log_window = {window}, tick_batch = {batch}: the records differ from the in-process run"
        );
    }
    // A batch wider than the window is refused by key.
    let wide = with_window(3.0, 4).replace("log_window = 4\n", "log_window = 4\ntick_batch = 5\n");
    let path = write(&dir, "wide.toml", &wide);
    let said = check_refused(&path);
    assert!(
        said.contains("scheduler.tick_batch") && said.contains("<= log_window (4)"),
        "{said}"
    );
}

#[test]
fn batches_span_idle_ticks_and_ticks_only_the_network_needs() {
    // At 10 kHz with every divider ×10 and a random delay on two links: most ticks are idle, and
    // some are issued only for a delivery or a loss (no node runs in them) — inside batches.
    let dir = scratch("tick-batch-fine");
    let text = ten_times_finer(&with_window(2.0, 16)) + TWO_LINK_MODELS;
    assert!(text.contains("base_rate_hz = 10000.0") && text.contains("rate_divider = 100 "));
    let reference = record_bytes(&run_ok(&dir, "in-process", &text, &["--in-process"]));
    let batched = text.replace("log_window = 16\n", "log_window = 16\ntick_batch = 16\n");
    let log = run_ok(&dir, "batched", &batched, &[]);
    assert!(
        record_bytes(&log) == reference,
        "batched: the records differ from the in-process run"
    );
    let s = Summary::from_path(&log).expect("summary");
    assert!(s.ticks_idle > 10_000, "{} idle", s.ticks_idle);
}
