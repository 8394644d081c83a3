//! What `cargo install --path companion` gives a user, without the cost of a release build in CI:
//! the binary `cargo test` built, copied out of the workspace into a temporary folder, run from an
//! empty directory with HOME elsewhere and a minimal environment (no repository around it, no
//! PROPSONAR_* variable). `simulate` must find its built-in propeller recordings and `estimate`
//! must read the file back; nothing may be written beside the binary or in HOME.

use std::path::Path;
use std::process::{Command, Output};

fn run_isolated(bin: &Path, cwd: &Path, home: &Path, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        .current_dir(cwd)
        .env_clear()
        .env("PATH", "/usr/bin:/bin")
        .env("HOME", home)
        .env("NO_COLOR", "1")
        .output()
        .expect("run the copied binary")
}

#[test]
fn the_binary_alone_simulates_and_estimates_in_an_empty_folder() {
    let root = tempfile::tempdir().expect("tempdir");
    let (bin_dir, home, work) =
        (root.path().join("bin"), root.path().join("home"), root.path().join("empty"));
    for d in [&bin_dir, &home, &work] {
        std::fs::create_dir(d).expect("mkdir");
    }
    let bin = bin_dir.join("propsonar");
    std::fs::copy(env!("CARGO_BIN_EXE_propsonar"), &bin).expect("copy the binary");

    let out = run_isolated(
        &bin,
        &work,
        &home,
        &["simulate", "--distance", "0.4", "--duration", "2", "--out", "s.wav"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "simulate in an empty folder: {err}");
    assert!(
        !err.to_lowercase().contains("synthetic"),
        "the recorded propellers are built in: {err}"
    );
    let out = run_isolated(&bin, &work, &home, &["estimate", "s.wav"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut d: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).expect("distance").parse().expect("number"))
        .collect();
    d.sort_by(f64::total_cmp);
    assert!((d[d.len() / 2] - 0.4).abs() < 0.02, "{d:?}");

    let entries = |p: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(p)
            .expect("list")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(entries(&work), ["s.truth.csv", "s.wav"]);
    assert!(entries(&home).is_empty(), "nothing in HOME");
    assert_eq!(entries(&bin_dir), ["propsonar"], "nothing beside the binary");
}
