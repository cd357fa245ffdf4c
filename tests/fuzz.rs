//! Fuzzing the two readers of outside input with proptest: the scenario loader (with what
//! `check` does after it — the cores built, the topology formed) and the log reader (with the
//! summary). Every deploy scenario and a real log are mutated at random — numbers replaced by
//! extreme values, lines deleted or doubled, bytes flipped, files cut short — and each must give a
//! value or an error, never a panic (proptest reports a panic as a failure, shrunk to the smallest
//! mutation that causes it).
mod common;

use aeroloop::scenario::load_text;
use aeroloop_runtime::log::{LogReader, Summary};
use common::*;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

/// Every scenario under deploy/ (and deploy/margin/), as (path, text).
fn deploy_scenarios() -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    for dir in ["deploy", "deploy/margin"] {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
            .expect("deploy dir")
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        paths.sort();
        for p in paths {
            let text = std::fs::read_to_string(&p).expect("scenario");
            out.push((p, text));
        }
    }
    assert!(out.len() >= 15, "{} scenarios", out.len());
    out
}

/// Values a number of a scenario is replaced by: TOML's own non-finite floats, signs, zero,
/// extremes, subnormals, integers where floats are expected and back.
const EXTREMES: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-320",
    "0.5",
    "4096",
    "999999999999",
    "18446744073709551615",
    "-9223372036854775808",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the n-th number (mod their count) by an extreme value.
    Number(usize, usize),
    /// Delete the n-th line (mod the line count).
    DeleteLine(usize),
    /// Write the n-th line twice.
    DoubleLine(usize),
    /// Replace the byte at a position (mod the length) by another.
    Byte(usize, u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0..EXTREMES.len()).prop_map(|(n, v)| Mutation::Number(n, v)),
        1 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => any::<usize>().prop_map(Mutation::DoubleLine),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(n, b)| Mutation::Byte(n, b)),
    ]
}

/// The byte ranges of the numbers in `text` (a digit run, with a leading '-' and a fraction or
/// exponent if present), outside comments.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut in_comment = false;
    while i < b.len() {
        match b[i] {
            b'#' => in_comment = true,
            b'\n' => in_comment = false,
            c if !in_comment
                && c.is_ascii_digit()
                && (i == 0 || !b[i - 1].is_ascii_alphanumeric() && b[i - 1] != b'_') =>
            {
                let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
                let mut j = i;
                while j < b.len()
                    && (b[j].is_ascii_digit() || matches!(b[j], b'.' | b'e' | b'E' | b'+' | b'-'))
                {
                    j += 1;
                }
                out.push((start, j));
                i = j;
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    out
}

fn apply(text: &str, m: &Mutation) -> String {
    match *m {
        Mutation::Number(n, v) => {
            let nums = numbers(text);
            if nums.is_empty() {
                return text.to_string();
            }
            let (a, b) = nums[n % nums.len()];
            format!("{}{}{}", &text[..a], EXTREMES[v], &text[b..])
        }
        Mutation::DeleteLine(n) | Mutation::DoubleLine(n) => {
            let lines: Vec<&str> = text.lines().collect();
            let k = n % lines.len().max(1);
            let mut out = Vec::with_capacity(lines.len() + 1);
            for (i, l) in lines.iter().enumerate() {
                if i != k || matches!(m, Mutation::DoubleLine(_)) {
                    out.push(*l);
                }
                if i == k && matches!(m, Mutation::DoubleLine(_)) {
                    out.push(*l);
                }
            }
            out.join("\n")
        }
        Mutation::Byte(n, byte) => {
            let mut bytes = text.as_bytes().to_vec();
            if !bytes.is_empty() {
                let k = n % bytes.len();
                bytes[k] = byte;
            }
            String::from_utf8_lossy(&bytes).into_owned()
        }
    }
}

/// What `aeroloop check` does with a text: load and validate, then build the cores and the
/// topology. Errors are fine; a panic fails the property. Says whether it all went through.
fn check(path: &Path, text: &str) -> bool {
    match load_text(path, text) {
        Ok(loaded) => {
            let cores = aeroloop::wiring::all_cores(&loaded.value);
            let topology = loaded.value.topology();
            cores.is_ok() && topology.is_ok()
        }
        Err(_) => false,
    }
}

/// The fuzzing's configuration: `cases` cases from a fixed seed, so that CI tries the same
/// inputs on every machine and a failure it reports is reproduced by running the test again; set
/// `PROPTEST_RNG_SEED` to try others.
fn fuzz_config(cases: u32) -> ProptestConfig {
    let mut config = ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        config.rng_seed = proptest::test_runner::RngSeed::Fixed(0xae70_100b);
    }
    config
}

#[test]
fn every_deploy_scenario_passes_the_check_unmutated() {
    for (path, text) in deploy_scenarios() {
        assert!(check(&path, &text), "{}", path.display());
    }
}

#[test]
fn mutated_scenarios_are_refused_or_loaded_never_panic() {
    let scenarios = deploy_scenarios();
    const CASES: u32 = 256;
    let mut runner = proptest::test_runner::TestRunner::new(fuzz_config(CASES));
    let accepted = std::sync::atomic::AtomicUsize::new(0);
    // The slowest case, said at the end: a check that takes long on some input is a finding.
    let slowest = std::sync::Mutex::new((std::time::Duration::ZERO, String::new()));
    let strategy = (any::<usize>(), proptest::collection::vec(mutation(), 1..4));
    let result = runner.run(&strategy, |(which, mutations)| {
        let (path, text) = &scenarios[which % scenarios.len()];
        let mut t = text.clone();
        for m in &mutations {
            t = apply(&t, m);
        }
        let start = std::time::Instant::now();
        if check(path, &t) {
            accepted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        let took = start.elapsed();
        if let Ok(mut s) = slowest.lock() {
            if took > s.0 {
                *s = (took, format!("{} with {mutations:?}", path.display()));
            }
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    // The mutations reach past the parser: a good share still loads and builds, so the cores'
    // constructors see extreme values too, not only the loader's first check.
    let accepted = accepted.into_inner();
    eprintln!("{accepted} of {CASES} mutated scenarios loaded and built");
    if let Ok((took, what)) = slowest.into_inner() {
        eprintln!("slowest check: {took:?}, {what}");
    }
    assert!(accepted >= 20, "{accepted} of {CASES} accepted");
}

proptest! {
    #![proptest_config(fuzz_config(256))]

    #[test]
    fn arbitrary_text_is_refused_never_panics(text in "\\PC{0,400}") {
        check(Path::new("fuzz.toml"), &text);
    }
}

/// A real log of a short lockstep run, written once for the log properties.
fn real_log() -> Vec<u8> {
    static LOG: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    LOG.get_or_init(|| {
        let dir = scratch("fuzz-log");
        let text = deploy_with_duration("scalar-ocm.toml", 0.3);
        let log = run_ok(&dir, "run", &text, &["--in-process"]);
        std::fs::read(log).expect("log bytes")
    })
    .clone()
}

#[derive(Debug, Clone)]
enum Damage {
    /// Replace the byte at a position (mod the length).
    Flip(usize, u8),
    /// Cut the file at a position.
    Cut(usize),
    /// Insert bytes at a position.
    Insert(usize, Vec<u8>),
    /// Copy a span of the file over another place.
    Copy(usize, usize, usize),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        4 => (any::<usize>(), any::<u8>()).prop_map(|(n, b)| Damage::Flip(n, b)),
        1 => any::<usize>().prop_map(Damage::Cut),
        1 => (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..64))
            .prop_map(|(n, b)| Damage::Insert(n, b)),
        1 => (any::<usize>(), any::<usize>(), 1usize..512)
            .prop_map(|(a, b, n)| Damage::Copy(a, b, n)),
    ]
}

fn damaged(bytes: &[u8], d: &Damage) -> Vec<u8> {
    let mut v = bytes.to_vec();
    let len = v.len().max(1);
    match d {
        Damage::Flip(n, b) => {
            if !v.is_empty() {
                let k = n % len;
                v[k] = *b;
            }
        }
        Damage::Cut(n) => v.truncate(n % len),
        Damage::Insert(n, b) => {
            let k = n % len;
            v.splice(k..k, b.iter().copied());
        }
        Damage::Copy(a, b, n) => {
            let (a, b) = (a % len, b % len);
            let n = (*n).min(v.len() - a).min(v.len() - b);
            let span = v[a..a + n].to_vec();
            v[b..b + n].copy_from_slice(&span);
        }
    }
    v
}

proptest! {
    #![proptest_config(fuzz_config(256))]

    #[test]
    fn damaged_logs_are_read_or_refused_never_panic(
        damages in proptest::collection::vec(damage(), 1..6),
    ) {
        let mut bytes = real_log();
        for d in &damages {
            bytes = damaged(&bytes, d);
        }
        let dir = std::env::temp_dir().join(format!("aeroloop-fuzz-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join(format!("{:016x}.alog", {
            use std::hash::{Hash, Hasher};
            let mut h = std::collections::hash_map::DefaultHasher::new();
            bytes.hash(&mut h);
            h.finish()
        }));
        std::fs::write(&path, &bytes).expect("write");
        if let Ok(mut r) = LogReader::open(&path) {
            for e in r.records() {
                if e.is_err() {
                    break;
                }
            }
        }
        let _ = Summary::from_path(&path);
        let _ = std::fs::remove_file(&path);
    }
}
