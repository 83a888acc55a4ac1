//! A mutation fuzzer over the shipped configs. Each case is one of `configs/*.toml` with one to
//! three random edits: a number made extreme (0, -1, 1e12, 1e-9, NaN, ±inf, 2^32 - 1, ...), a
//! string made hostile (empty, "/", under /proc, 5000 characters, a malformed endpoint, a
//! period of 100 ns, ...), an array made empty or 1000 long, a key renamed, a line dropped,
//! doubled or moved, bytes that are not UTF-8, the file cut short.
//!
//! `multicon check` must end within [`CHECK_LIMIT`], with status 0 or 2, and each error it
//! prints must be located (`error: FILE:LINE:COLUMN: ...`): no panic, no abort, no hang. A case
//! it accepts that opens no device or network is then run on simulated time for 20 ticks of its
//! fastest loop: it must end within [`RUN_LIMIT`] with status 0, or 3 when a task faulted (an
//! unstable loop may reach infinity): status 1 or 2 would be a failure check should have found.
//!
//! The suite runs [`SUITE_CASES`] cases; `MULTICON_FUZZ_CASES=5000` (or `scripts/fuzz-configs`)
//! runs a long campaign, `MULTICON_FUZZ_SEED` another one, `MULTICON_FUZZ_CASE=n` case n alone
//! (to reproduce a finding).

use multicon_tests::{build, multicon_bin, workspace_root};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Cases in an ordinary test run: a few seconds on an idle machine.
const SUITE_CASES: u64 = 40;
/// Longer than any check takes, on a loaded machine and a debug build (tens of milliseconds
/// idle): a case past it hangs.
const CHECK_LIMIT: Duration = Duration::from_secs(30);
/// Longer than 20 ticks of any accepted config take (milliseconds idle).
const RUN_LIMIT: Duration = Duration::from_secs(60);

/// SplitMix64: a small, fixed generator, so a seed and a case number name one case for good.
struct Rng(u64);

impl Rng {
    fn new(seed: u64, case: u64) -> Rng {
        let mut rng = Rng(seed ^ case.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        rng.next();
        rng
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "0.5",
    "-0.0",
    "1e12",
    "-1e12",
    "1e-9",
    "1e-10",
    "1e300",
    "-1e300",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "1e11",
    "18446744074",
    "1000000",
    "3.5",
    "1e9",
    "0.000001",
];

const STRINGS: &[&str] = &[
    "",
    "/",
    "/proc/fuzz.csv",
    "/sys/fuzz.csv",
    "tcp/-inf.0.1:7448",
    "tcp/127.0.0.1:99999",
    "udp/1.2.3.4:7447",
    "100ns",
    "1e-9s",
    "1e12s",
    "-5s",
    "0s",
    "fast",
    "auto",
    "manual",
    "realtime",
    "sim",
    "client",
    "router",
    "sub/dir/fuzz.csv",
    "fuzz file.csv",
    "é.csv",
    "x.so",
    "tf",
    "csth",
    "ctf",
    "sum",
    "nope",
    "main",
    "u",
    "y",
    "a.b.c",
    "..",
    "\\u0000",
    "🙂",
];

const ARRAYS: &[&str] = &["[]", "[nan]", "[1.0, inf]", "[[1.0], [2.0, 3.0]]", "[\"a\"]", "[0.0]"];

/// Parameters of the shipped plugins that size state, select models or bound values.
const PARAMETERS: &[&str] = &[
    "delay",
    "dead_time",
    "max_delay",
    "n",
    "noise_std",
    "seed",
    "kf",
    "lo",
    "hi",
    "u_min",
    "u_max",
    "prbs_order",
    "prbs_hold",
    "time_constant",
    "gain",
    "kc",
    "ki",
    "kd",
    "structure",
    "deriv_tau",
    "fade_time",
    "ramp_stop",
    "initial",
    "gains",
    "dead_times",
    "step_times",
    "num",
    "den",
];

/// A config edit, described for the report.
fn mutate(text: &mut Vec<u8>, rng: &mut Rng) -> String {
    // Edits of the text need it to be text; once it is not, only the byte edits apply.
    let Ok(s) = String::from_utf8(text.clone()) else {
        return mutate_bytes(text, rng);
    };
    match rng.below(11) {
        0..=2 => replace_token(text, &s, rng, is_number_start, "number", NUMBERS),
        8..=9 => {
            // A parameter given to an instance, with an extreme value or array.
            let tables: Vec<usize> = s.match_indices("params = {").map(|(i, _)| i + "params = {".len()).collect();
            if tables.is_empty() {
                return "no params".into();
            }
            let at = *rng.pick(&tables);
            let value = if rng.below(3) == 0 { rng.pick(ARRAYS).to_string() } else { rng.pick(NUMBERS).to_string() };
            let entry = format!(" {} = {value},", rng.pick(PARAMETERS));
            let entry =
                if s[at..].trim_start().starts_with('}') { entry.trim_end_matches(',').to_string() } else { entry };
            text.splice(at..at, entry.bytes());
            format!("param{entry} at byte {at}")
        }
        3..=4 => replace_token(text, &s, rng, |c| c == '"', "string", STRINGS),
        5 => {
            let starts: Vec<usize> = s.match_indices('[').map(|(i, _)| i).collect();
            if starts.is_empty() {
                return "no array".into();
            }
            let start = *rng.pick(&starts);
            let end = s[start..].find(']').map_or(s.len(), |e| start + e + 1);
            let long = format!("[{}]", vec!["1.0"; 1000].join(", "));
            let new = if rng.below(3) == 0 { long } else { rng.pick(ARRAYS).to_string() };
            text.splice(start..end, new.bytes());
            format!("array at byte {start} -> {}", &new[..new.len().min(20)])
        }
        6 => {
            let lines: Vec<&str> = s.lines().collect();
            let (i, j) = (rng.below(lines.len()), rng.below(lines.len()));
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            let what = match rng.below(3) {
                0 => {
                    out.remove(i);
                    format!("line {} dropped", i + 1)
                }
                1 => {
                    out.insert(j, lines[i].to_string());
                    format!("line {} copied before line {}", i + 1, j + 1)
                }
                _ => {
                    out.swap(i, j);
                    format!("lines {} and {} swapped", i + 1, j + 1)
                }
            };
            *text = (out.join("\n") + "\n").into_bytes();
            what
        }
        7 => {
            // A key renamed to another key of the file.
            let keys: Vec<(usize, usize)> = s
                .lines()
                .scan(0, |at, l| {
                    let start = *at;
                    *at += l.len() + 1;
                    Some((start, l))
                })
                .filter_map(|(start, l)| {
                    let key = l.split('=').next()?.trim();
                    let indent = l.len() - l.trim_start().len();
                    (l.contains('=') && !key.is_empty() && !key.starts_with('#')).then_some((start + indent, key.len()))
                })
                .collect();
            if keys.len() < 2 {
                return "no keys".into();
            }
            let (at, len) = *rng.pick(&keys);
            let (from, from_len) = *rng.pick(&keys);
            let other = s[from..from + from_len].to_string();
            text.splice(at..at + len, other.bytes());
            format!("key at byte {at} renamed to {other}")
        }
        _ => mutate_bytes(text, rng),
    }
}

/// Bytes that are not UTF-8 (or a NUL) inserted, or the file cut short.
fn mutate_bytes(text: &mut Vec<u8>, rng: &mut Rng) -> String {
    if rng.below(2) == 0 {
        let at = rng.below(text.len() + 1);
        const NOT_UTF8: [&[u8]; 5] = [&[0xff], &[0xc3], &[0xe9, b'x'], &[0xed, 0xa0, 0x80], &[0]];
        let bad = *rng.pick(&NOT_UTF8);
        text.splice(at..at, bad.iter().copied());
        format!("bytes {bad:02x?} at {at}")
    } else {
        let at = rng.below(text.len());
        text.truncate(at);
        format!("cut at byte {at}")
    }
}

fn is_number_start(c: char) -> bool {
    c.is_ascii_digit() || c == '-'
}

/// Replace one token that starts with a character `starts` accepts by one of `pool`.
fn replace_token(
    text: &mut Vec<u8>,
    s: &str,
    rng: &mut Rng,
    starts: fn(char) -> bool,
    what: &str,
    pool: &[&str],
) -> String {
    let candidates: Vec<usize> = s
        .char_indices()
        .filter(|&(i, c)| starts(c) && !s[..i].ends_with(|p: char| p.is_alphanumeric() || p == '.' || p == '_'))
        .map(|(i, _)| i)
        .filter(|&i| !s[..i].rsplit('\n').next().unwrap_or("").contains('#'))
        .collect();
    if candidates.is_empty() {
        return format!("no {what}");
    }
    let start = *rng.pick(&candidates);
    let end = if what == "string" {
        s[start + 1..].find('"').map_or(s.len(), |e| start + e + 2)
    } else {
        s[start..]
            .find(|c: char| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '+' | '_')))
            .map_or(s.len(), |e| start + e)
    };
    let new = rng.pick(pool);
    let new = if what == "string" { format!("\"{new}\"") } else { new.to_string() };
    let old = s[start..end].to_string();
    text.splice(start..end, new.bytes());
    format!("{what} {} -> {}", &old[..old.len().min(30)], &new[..new.len().min(30)])
}

/// What went wrong with one case, if anything.
fn judge(dir: &Path, name: &str) -> Result<Outcome, String> {
    let (status, stderr) = multicon(dir, &["check", name], CHECK_LIMIT).ok_or("check hangs")?;
    let first = |s: &str| s.lines().take(3).collect::<Vec<_>>().join(" | ");
    if stderr.contains("panicked") {
        return Err(format!("check panicked: {}", first(&stderr)));
    }
    match status.code() {
        Some(0) => {}
        Some(2) => {
            let prefix = format!("error: {name}:");
            for line in stderr.lines().filter(|l| l.starts_with("error")) {
                let located = line.strip_prefix(&prefix).and_then(|rest| {
                    let mut parts = rest.splitn(3, ':');
                    let line_no = parts.next()?.parse::<usize>().ok()?;
                    let column = parts.next()?.parse::<usize>().ok()?;
                    (line_no >= 1 && column >= 1 && parts.next().is_some_and(|m| m.starts_with(' '))).then_some(())
                });
                if located.is_none() {
                    return Err(format!("unlocated error: {line}"));
                }
            }
            return Ok(Outcome::Refused);
        }
        code => return Err(format!("check ended with {code:?} ({status:?}): {}", first(&stderr))),
    }
    // Accepted: run it for 20 ticks of its fastest loop, unless it opens a device or the network.
    let text = std::fs::read_to_string(dir.join(name)).expect("an accepted config is text");
    let system = build(&text, dir).map_err(|e| format!("check accepted what build refuses: {e}"))?;
    if system.zenoh.is_some() || !system.serial.is_empty() || system.loops.is_empty() {
        return Ok(Outcome::Accepted);
    }
    let fastest = system.loops.iter().map(|l| l.period).min().expect("a loop");
    let until = format!("{}ns", fastest.as_nanos() * 20);
    let run = ["run", name, "--sim", "--until", &until, "-q"];
    let (status, stderr) = multicon(dir, &run, RUN_LIMIT).ok_or("a run of 20 ticks hangs")?;
    match status.code() {
        Some(0) | Some(3) if !stderr.contains("panicked") => Ok(Outcome::Ran),
        code => Err(format!("accepted, then the run ended with {code:?} ({status:?}): {}", first(&stderr))),
    }
}

enum Outcome {
    Refused,
    Accepted,
    Ran,
}

/// `multicon <args>` in `dir`: its exit status and standard error, or `None` (and the process
/// killed) past `limit`. Standard error is read as it comes, so a talkative process never blocks
/// on a full pipe.
fn multicon(dir: &Path, args: &[&str], limit: Duration) -> Option<(std::process::ExitStatus, String)> {
    let mut child = Command::new(multicon_bin())
        .args(args)
        .current_dir(dir)
        .env_remove("RUST_LOG")
        .env("RUST_BACKTRACE", "0")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stderr.take().expect("stderr piped");
    let reader = std::thread::spawn(move || {
        let mut bytes = Vec::new();
        let _ = std::io::Read::read_to_end(&mut pipe, &mut bytes);
        String::from_utf8_lossy(&bytes).into_owned()
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            break status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Some((status, reader.join().expect("the reader thread")))
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().map(|v| v.parse().unwrap_or_else(|_| panic!("{name} must be a number, got {v}")))
}

#[test]
fn mutated_shipped_configs_are_refused_at_their_place_or_run() {
    let mut configs: Vec<(String, Vec<u8>)> = std::fs::read_dir(workspace_root().join("configs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    configs.sort();
    let seed = env_u64("MULTICON_FUZZ_SEED").unwrap_or(1);
    let cases: Vec<u64> = match env_u64("MULTICON_FUZZ_CASE") {
        Some(one) => vec![one],
        None => (0..env_u64("MULTICON_FUZZ_CASES").unwrap_or(SUITE_CASES)).collect(),
    };
    let dir = tempfile::tempdir().unwrap();
    let started = Instant::now();
    let (mut refused, mut accepted, mut ran) = (0, 0, 0);
    let mut findings = Vec::new();
    for &case in &cases {
        let mut rng = Rng::new(seed, case);
        let (name, original) = rng.pick(&configs).clone();
        let mut text = original.clone();
        let edits: Vec<String> = (0..1 + rng.below(3)).map(|_| mutate(&mut text, &mut rng)).collect();
        // Each case in a directory of its own: what a run writes stays there.
        let case_dir = dir.path().join(format!("case{case}"));
        std::fs::create_dir(&case_dir).unwrap();
        std::fs::write(case_dir.join(&name), &text).unwrap();
        match judge(&case_dir, &name) {
            Ok(Outcome::Refused) => refused += 1,
            Ok(Outcome::Accepted) => accepted += 1,
            Ok(Outcome::Ran) => ran += 1,
            Err(finding) => findings.push(format!("case {case} ({name}: {}): {finding}", edits.join("; "))),
        }
        std::fs::remove_dir_all(&case_dir).unwrap();
    }
    println!(
        "fuzz: {} cases (seed {seed}) in {:.1} s: {refused} refused at their place, {ran} accepted and run, {accepted} \
         accepted (device or network: not run), {} findings",
        cases.len(),
        started.elapsed().as_secs_f64(),
        findings.len()
    );
    assert!(findings.is_empty(), "{} findings:\n{}", findings.len(), findings.join("\n"));
}
