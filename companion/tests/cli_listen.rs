//! `propsonar listen -` end to end through the real binary: a simulated recording piped into
//! standard input, as a WAV and as raw PCM. Estimates come out while the input is still open (the
//! test holds back the rest of the file until it has read some), at the simulated distance, and
//! the run ends at the end of the input with a summary line. Bad flags and bad input exit 2 with
//! one line. No sleeps: every wait is a bounded read.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// The same with a 4-mic geometry.
#[path = "cli_listen/array.rs"]
mod array;

const DISTANCE_M: f64 = 0.4;
/// Longest a test waits for the binary's output.
const WAIT: Duration = Duration::from_secs(60);

fn propsonar() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_propsonar"));
    cmd.env("RUST_LOG", "warn").env("NO_COLOR", "1");
    cmd
}

fn simulate(dir: &Path, duration_s: &str) -> Vec<u8> {
    let wav = dir.join("s.wav");
    let out = propsonar()
        .args(["simulate", "--distance", "0.4", "--duration", duration_s, "--out"])
        .arg(&wav)
        .output()
        .expect("simulate");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::read(wav).expect("read wav")
}

/// The samples of a WAV's data chunk (the RIFF chunks walked, as any reader would).
fn data_chunk(wav: &[u8]) -> &[u8] {
    let mut at = 12;
    while at + 8 <= wav.len() {
        let size = u32::from_le_bytes(wav[at + 4..at + 8].try_into().expect("4 bytes")) as usize;
        if &wav[at..at + 4] == b"data" {
            return &wav[at + 8..(at + 8 + size).min(wav.len())];
        }
        at += 8 + size + (size & 1);
    }
    panic!("no data chunk")
}

/// (time_s, distance_m) of CSV lines.
fn distances(lines: &[String]) -> Vec<(f64, f64)> {
    lines
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().expect("time"), f[1].parse().expect("distance"))
        })
        .collect()
}

fn median_of_second_half(rows: &[(f64, f64)]) -> f64 {
    let mut d: Vec<f64> = rows[rows.len() / 2..].iter().map(|r| r.1).collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Runs `listen -` with `args`, feeding `head` first and the rest only once `first_rows` records
/// came out; returns the record lines and stderr.
fn listen_streaming(
    args: &[&str],
    input: &[u8],
    head: usize,
    first_rows: usize,
) -> (Vec<String>, String) {
    let mut child = spawn_piped(&[&["listen"], args].concat());
    let mut stdin = child.stdin.take().expect("stdin");
    let stdout = child.stdout.take().expect("stdout");
    let mut stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { return };
            if tx.send(line).is_err() {
                return;
            }
        }
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    stdin.write_all(&input[..head]).expect("write head");
    stdin.flush().expect("flush");
    let header = rx.recv_timeout(WAIT).expect("the CSV header comes before any audio ends");
    assert_eq!(header, "time_s,distance_m,delay_s,quality");
    let mut lines = Vec::new();
    while lines.len() < first_rows {
        let line = rx
            .recv_timeout(WAIT)
            .expect("estimates come out while the input is still open (frame by frame)");
        lines.push(line);
    }
    stdin.write_all(&input[head..]).expect("write rest");
    drop(stdin);
    lines.extend(rx.iter());
    let status = child.wait().expect("wait");
    let err = err_reader.join().expect("stderr");
    assert!(status.success(), "listen failed: {err}");
    (lines, err)
}

#[test]
fn a_piped_wav_is_estimated_as_it_arrives_and_ends_with_a_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = simulate(dir.path(), "4");
    // the header and 1 s of 16-bit stereo: 21 frames of 2048 samples are complete in it
    let head = 44 + 44_100 * 4;
    let (lines, err) = listen_streaming(&["-"], &wav, head, 10);
    let rows = distances(&lines);
    assert_eq!(rows.len(), 86, "4 s at 44.1 kHz in 2048-sample frames");
    assert!((median_of_second_half(&rows) - DISTANCE_M).abs() < 0.02, "{rows:?}");
    assert!(rows.windows(2).all(|w| w[1].0 > w[0].0), "times increase");
    let summary =
        err.lines().find(|l| l.starts_with("listen: ")).unwrap_or_else(|| panic!("{err}"));
    assert!(summary.contains("4.00 s of audio, 86 estimates, 0 dropouts"), "{summary}");
}

#[test]
fn raw_pcm_on_stdin_gives_the_same_estimates_as_the_wav() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = simulate(dir.path(), "4");
    let raw = data_chunk(&wav);
    let args = ["-", "--sample-format", "S16_LE", "--channels", "2", "--rate", "44100"];
    let (raw_lines, _) = listen_streaming(&args, raw, 44_100 * 4, 5);
    let (wav_lines, _) = listen_streaming(&["-"], &wav, wav.len(), 1);
    assert_eq!(raw_lines, wav_lines);
    // and JSON lines carry the same estimates
    let out = run_with_stdin(&["listen", "-", "--format", "jsonl"], &wav);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 86);
    assert!(text.lines().all(|l| l.starts_with("{\"time_s\":") && l.contains("\"detected\":")));
}

/// The binary with `args` and all three standard streams piped.
fn spawn_piped(args: &[&str]) -> std::process::Child {
    propsonar()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn propsonar")
}

fn run_with_stdin(args: &[&str], input: &[u8]) -> Output {
    let mut child = spawn_piped(args);
    let mut stdin = child.stdin.take().expect("stdin");
    let input = input.to_vec();
    // A child that refuses its input early closes the pipe: the write may then fail.
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&input);
    });
    let out = child.wait_with_output().expect("wait");
    writer.join().expect("writer");
    out
}

fn assert_bad_input(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].contains(needle), "'{}' should name '{needle}'", errors[0]);
}

#[test]
fn bad_flags_and_bad_input_exit_2_with_one_line() {
    let wav_dir = tempfile::tempdir().expect("tempdir");
    let not_wav = b"this is not audio at all, just text".repeat(100);
    let short_wav = simulate(wav_dir.path(), "1");
    // a port that is taken: --web cannot bind it
    let busy = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let busy_addr = busy.local_addr().expect("addr").to_string();
    for (args, input, needle) in [
        (&["listen", "s.wav"][..], &b""[..], "propsonar estimate"),
        (&["listen", "-", "--channels", "2"], &b""[..], "--sample-format"),
        (&["listen", "-"], &not_wav[..], "--sample-format, --channels and --rate"),
        (&["listen", "-"], &b""[..], "empty"),
        (&["listen", "-", "--series-rate", "100"], &b""[..], "--series-rate"),
        (&["listen", "-", "--duration", "0"], &b""[..], "--duration"),
        (&["listen", "-", "--link", "udp-client:nowhere"], &b""[..], "--link"),
        (&["listen", "-", "--no-records"], &b""[..], "no output"),
        (&["listen", "-", "--channels", "1"], &b""[..], "--channels"),
        (&["listen", "-", "--web", "localhost"], &b""[..], "--web"),
        (&["listen", "-", "--web", &busy_addr], &short_wav[..], "--web"),
        (&["listen", "-"], &short_wav[..short_wav.len() / 2], "cut short"),
        (
            &["listen", "-", "--link", &format!("tcp-server:{busy_addr}")],
            &short_wav[..],
            "cannot listen",
        ),
        (&["listen", "-", "--frame-len", "1000"], &short_wav[..], "frame"),
    ] {
        let out = run_with_stdin(args, input);
        assert_bad_input(&out, needle);
    }
}

#[test]
fn listing_devices_never_panics_even_without_a_sound_card() {
    let out = propsonar().args(["listen", "--list-devices"]).output().expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "{err}");
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(
        listed.lines().count() > 0 || err.contains("no capture devices found"),
        "either devices or a message saying there are none: {listed} / {err}"
    );
}
