//! Command-line conventions through the real binary: no colour in logs on a pipe or with NO_COLOR,
//! `--version` names the git revision, range-checked numeric flags of demo/eval (exit 2, nothing
//! run), and the packaging subcommands (completions, man pages).

use std::path::Path;
use std::process::{Command, Output};

const ESC: u8 = 0x1b;

fn propsonar(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_propsonar"));
    cmd.args(args).env_remove("NO_COLOR").env_remove("RUST_LOG");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run propsonar")
}

/// A short simulate run: it logs an info line at the end.
fn simulate_logs(dir: &Path, env: &[(&str, &str)]) -> Vec<u8> {
    let wav = dir.join("s.wav").display().to_string();
    let out = propsonar(
        &["simulate", "--distance", "0.3", "--duration", "0.2", "--source", "white", "--out", &wav],
        env,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out.stderr
}

#[test]
fn logs_on_a_pipe_carry_no_colour_codes() {
    let dir = tempfile::tempdir().expect("tempdir");
    for env in [&[][..], &[("NO_COLOR", "1")][..], &[("RUST_LOG", "debug")][..]] {
        let stderr = simulate_logs(dir.path(), env);
        assert!(String::from_utf8_lossy(&stderr).contains("INFO"), "no log line with {env:?}");
        assert!(!stderr.contains(&ESC), "ESC in logs with {env:?}: {stderr:?}");
    }
}

#[test]
fn version_names_the_git_revision() {
    let out = propsonar(&["--version"], &[]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let expected_prefix = format!("propsonar {} (git ", env!("CARGO_PKG_VERSION"));
    let rev = text
        .trim()
        .strip_prefix(&expected_prefix)
        .and_then(|r| r.strip_suffix(')'))
        .unwrap_or_else(|| panic!("unexpected --version: {text}"));
    // Inside this repository's checkout the revision is the checkout's HEAD (or a newer commit
    // than the build if one was made since); outside one it is "unknown".
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let head = Command::new("git")
        .arg("-C")
        .arg(&workspace)
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success());
    match head {
        Some(_) => {
            assert!(rev.len() >= 7 && rev.chars().all(|c| c.is_ascii_hexdigit()), "rev {rev:?}")
        }
        None => assert_eq!(rev, "unknown"),
    }
}

#[test]
fn out_of_range_threads_are_bad_input_and_run_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out_dir = dir.path().join("demo");
    let out_arg = out_dir.display().to_string();
    for (cmd, threads) in
        [("demo", "1000000"), ("demo", "0"), ("demo", "-3"), ("eval", "0"), ("eval", "4096")]
    {
        // `--threads=-3`: a negative number as a separate word would be read as a flag
        let flag = format!("--threads={threads}");
        let out = propsonar(&[cmd, &flag, "--out", &out_arg], &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd} --threads {threads}: {stderr}");
        assert!(out.stdout.is_empty(), "{cmd} --threads {threads} printed a report");
        let first = stderr.lines().next().unwrap_or_default();
        assert!(first.starts_with("error: ") && first.contains("--threads"), "{stderr}");
        assert!(!out_dir.exists(), "{cmd} --threads {threads} started work");
    }
}

#[test]
fn demo_and_eval_refuse_an_unusable_output_directory_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("file");
    std::fs::write(&file, "x").expect("write");
    let bad = file.join("sub").display().to_string();
    for cmd in ["demo", "eval"] {
        let out = propsonar(&[cmd, "--threads", "1", "--out", &bad], &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{cmd}: one line: {stderr}");
        assert!(stderr.contains("--out"), "{cmd}: {stderr}");
    }
}

#[test]
fn eval_rejects_unknown_heatmap_conditions_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out_dir = dir.path().join("eval");
    let out = propsonar(
        &[
            "eval",
            "--quick",
            "--heatmap-conditions",
            "hard,nope",
            "--out",
            &out_dir.display().to_string(),
        ],
        &[],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--heatmap-conditions: unknown name 'nope'"), "{stderr}");
    assert!(!out_dir.exists(), "work started before the check");
}

#[test]
fn completions_and_man_pages_come_from_the_clap_definitions() {
    for (shell, marker) in
        [("bash", "_propsonar()"), ("zsh", "#compdef propsonar"), ("fish", "complete -c propsonar")]
    {
        let out = propsonar(&["completions", shell], &[]);
        assert!(out.status.success(), "{shell}: {}", String::from_utf8_lossy(&out.stderr));
        let script = String::from_utf8_lossy(&out.stdout);
        assert!(script.contains(marker), "{shell}: {script}");
        for sub in ["estimate", "simulate", "demo", "mission"] {
            assert!(script.contains(sub), "{shell} completion lacks {sub}");
        }
    }
    let out = propsonar(&["completions", "tcsh"], &[]);
    assert_eq!(out.status.code(), Some(2), "an unknown shell is bad input");

    let dir = tempfile::tempdir().expect("tempdir");
    let out = propsonar(&["man", "--out", &dir.path().display().to_string()], &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for sub in ["", "-run", "-estimate", "-simulate", "-eval", "-demo", "-mission", "-sitl"] {
        let page = std::fs::read_to_string(dir.path().join(format!("propsonar{sub}.1")))
            .unwrap_or_else(|e| panic!("propsonar{sub}.1: {e}"));
        assert!(page.contains(".TH"), "propsonar{sub}.1 is not roff");
    }
    let demo = std::fs::read_to_string(dir.path().join("propsonar-demo.1")).expect("demo page");
    assert!(demo.contains("threads"), "{demo}");
    assert!(!dir.path().join("propsonar-man.1").exists(), "hidden subcommands get no page");
}

#[test]
fn enum_flags_take_exactly_their_names_and_list_them_when_wrong() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mission = dir.path().join("m.toml").display().to_string();
    let link = "udp-server:127.0.0.1:0";
    for (args, listed) in [
        (vec!["mission", &mission, "--link", link, "--law", "pid"], "paper, tracking"),
        (vec!["mission", &mission, "--link", link, "--output", "thrust"], "position, velocity"),
        (vec!["mission", &mission, "--link", link, "--feedback", "laser"], "acoustic, rangefinder"),
        (vec!["mission", &mission, "--link", link, "--law", "Paper"], "paper, tracking"),
        (vec!["sitl", "--link", link, "--autopilot", "ardu-pilot"], "ardupilot, px4"),
    ] {
        let out = propsonar(&args, &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        let first = stderr.lines().next().unwrap_or_default();
        assert!(first.starts_with("error: invalid value"), "{args:?}: {stderr}");
        assert!(stderr.contains(&format!("[possible values: {listed}]")), "{args:?}: {stderr}");
    }
    // the help shows the choices with their descriptions
    let help = propsonar(&["mission", "--help"], &[]);
    let help = String::from_utf8_lossy(&help.stdout);
    for name in ["paper", "tracking", "position", "velocity", "acoustic", "rangefinder"] {
        assert!(help.contains(name), "mission --help lacks {name}: {help}");
    }
}
