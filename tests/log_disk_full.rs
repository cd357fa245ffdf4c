//! The disk under the log fills up (a small tmpfs of the test's own): a lockstep run stops with
//! the cause named and keeps what it wrote; in real time the loop flies on, the frames that could
//! not be written are dropped whole and counted, and the log says so once it can be written again.
mod common;

use aeroloop_runtime::log::Summary;
use aeroloop_schemas::{event_code, NodeRole};
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// A tmpfs of `kib` KiB mounted at a folder of its own, unmounted when dropped (also when the
/// test fails).
struct Tmpfs {
    dir: PathBuf,
    /// The folder of the mount point, removed after the unmount (fields drop after `drop`).
    _scratch: common::Scratch,
}

impl Tmpfs {
    /// `None` when this machine does not let the test mount one (not root).
    fn mount(name: &str, kib: u64) -> Option<Tmpfs> {
        // A scratch folder of its own: the test's scenario folder is made afresh after it.
        let folder = scratch(&format!("{name}-mount"));
        let dir = folder.join("tmpfs");
        std::fs::create_dir_all(&dir).expect("mount point");
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(&dir)
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            return Some(Tmpfs {
                dir,
                _scratch: folder,
            });
        }
        // SAFETY: geteuid has no preconditions.
        let root = unsafe { libc::geteuid() } == 0;
        assert!(
            !root,
            "root, yet a tmpfs could not be mounted at {}",
            dir.display()
        );
        eprintln!("not root: no tmpfs can be mounted here, the disk-full case is not tried");
        None
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.dir).status();
    }
}

fn free_bytes(dir: &Path) -> u64 {
    let c = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes()).expect("path");
    // SAFETY: statvfs writes into the zeroed struct we own; the path is a valid C string.
    unsafe {
        let mut s: libc::statvfs = std::mem::zeroed();
        if libc::statvfs(c.as_ptr(), &mut s) != 0 {
            return 0;
        }
        s.f_bavail as u64 * s.f_frsize as u64
    }
}

#[test]
fn a_full_disk_stops_a_lockstep_run_with_the_cause_named_and_keeps_what_was_written() {
    let Some(fs) = Tmpfs::mount("disk-full-lockstep", 192) else {
        return;
    };
    let dir = scratch("disk-full-lockstep");
    let path = write(
        &dir,
        "scenario.toml",
        &deploy_with_duration("scalar-ocm.toml", 20.0),
    );
    let log = fs.dir.join("run.alog");
    let guard = RunGuard::new("dfls");
    let out = run(&path, &guard.run, &log, &[]);
    let said = text(&out);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(
        said.contains("No space left on device")
            && said.contains(&log.display().to_string())
            && said.contains("node logger failed"),
        "{said}"
    );
    assert_clean(&guard.run);
    // What was written before is a readable log.
    let s = Summary::from_path(&log).expect("the log so far reads");
    assert!(s.ticks > 100, "{} ticks kept", s.ticks);
    assert!(s.ticks < 20_001);
    eprintln!(
        "disk full in lockstep: {} frames kept in {} KiB, tail {}",
        s.ticks,
        std::fs::metadata(&log).map_or(0, |m| m.len()) / 1024,
        s.tail
    );
}

#[test]
fn a_full_disk_in_real_time_drops_whole_frames_the_loop_flies_on_and_the_log_says_how_many() {
    let Some(fs) = Tmpfs::mount("disk-full-rt", 4096) else {
        return;
    };
    // A filler leaves about 300 KiB: the log fills it within the first second.
    let filler = fs.dir.join("filler");
    let room = free_bytes(&fs.dir);
    std::fs::write(&filler, vec![0u8; (room - 300 * 1024) as usize]).expect("filler");
    let dir = scratch("disk-full-rt");
    let scenario = deploy_with_duration("scalar-ocm.toml", 4.0)
        .replace("seed = 1\n", "seed = 1\nmode = \"realtime\"\n");
    let path = write(&dir, "scenario.toml", &scenario);
    let log = fs.dir.join("run.alog");
    let guard = RunGuard::realtime("dfrt");
    let child = spawn_ticking(&path, &guard.run, &log, 1000);
    // Full: less room than the writer's buffer (64 KiB) and the log no longer growing; half a
    // second later the space is given back.
    let deadline = Instant::now() + Duration::from_secs(10);
    let size = || std::fs::metadata(&log).map_or(0, |m| m.len());
    let mut last = (size(), Instant::now());
    loop {
        assert!(Instant::now() < deadline, "the disk never filled");
        std::thread::sleep(Duration::from_millis(5));
        let now = size();
        if now != last.0 {
            last = (now, Instant::now());
        } else if free_bytes(&fs.dir) < 64 * 1024 && last.1.elapsed() > Duration::from_millis(200) {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    std::fs::remove_file(&filler).expect("remove the filler");
    let out = child.wait_with_output().expect("launcher exits");
    let said = text(&out);
    assert!(out.status.success(), "the loop flew on: {said}");
    assert!(
        said.contains("No space left on device")
            && said.contains("frames are dropped until it can be written"),
        "{said}"
    );
    assert_clean(&guard.run);
    let not_written = events_of(&log, NodeRole::Logger, event_code::LOG_FRAMES_NOT_WRITTEN);
    assert!(!not_written.is_empty(), "said once writable again");
    let dropped: f64 = not_written.iter().map(|(_, n, _)| n).sum();
    let s = Summary::from_path(&log).expect("summary");
    // Half a second and more of 1 kHz frames dropped, the rest of the run written, the end
    // frame included; every frame is in the log, dropped and counted, or skipped in real time.
    assert!(dropped >= 400.0, "{dropped} frames not written");
    assert!(s.faults.iter().any(|f| f.name == "log_frames_not_written"));
    let ticks = s
        .streams
        .iter()
        .find(|st| st.topic == "tick")
        .expect("ticks");
    assert!(
        ticks.missing as f64 >= dropped,
        "{} missing, {dropped} dropped",
        ticks.missing
    );
    assert!(s.damaged.is_empty(), "whole frames only: {:?}", s.damaged);
    eprintln!(
        "disk full in real time: {dropped} frames not written, said at frame {}; {} ticks logged",
        not_written[0].0, s.ticks
    );
}
