//! `propsonar eval --quick` end to end on the cheap sections: the paper figure and the step test
//! produce their PNG, CSV and report tables; a bad output directory is an input error.

use std::process::Command;

#[test]
fn eval_quick_writes_report_figures_and_csv() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = Command::new(env!("CARGO_BIN_EXE_propsonar"))
        .args(["eval", "--quick", "--only", "paper,step", "--out"])
        .arg(dir.path())
        .output()
        .expect("run propsonar");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report =
        std::fs::read_to_string(dir.path().join("eval-report-paper-step.md")).expect("report");
    assert!(report.contains("## The paper's simulation"), "{report}");
    assert!(report.contains("## Step response"));
    // The paper table: 3 source sets x 2 methods, and in the clean 2-D scene the envelope peak of
    // P0 alone must sit at P0's true echo lag (0.765 ms) within a sample.
    let p0_rows: Vec<&str> = report.lines().filter(|l| l.starts_with("| P0 |")).collect();
    assert_eq!(p0_rows.len(), 2, "{report}");
    for row in p0_rows {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (truth, found): (f64, f64) =
            (cells[3].parse().expect("lag"), cells[4].parse().expect("peak lag"));
        assert!((truth - found).abs() < 0.03, "{row}");
    }
    for f in ["eval-paper-sim.png", "eval-step-snr20.png", "eval-step-hard.png"] {
        let meta = std::fs::metadata(dir.path().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(meta.len() > 1000, "{f} is {} bytes", meta.len());
    }
    let csv = std::fs::read_to_string(dir.path().join("eval-step.csv")).expect("csv");
    assert_eq!(csv.lines().next(), Some("source,condition,config,seed,settle_s"));
    assert_eq!(csv.lines().count(), 1 + 2 * 4, "2 conditions x 4 methods x 1 seed");
}

#[test]
fn eval_rejects_an_unusable_output_directory() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("file");
    std::fs::write(&file, "x").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_propsonar"))
        .args(["eval", "--quick", "--only", "paper", "--out"])
        .arg(file.join("sub"))
        .output()
        .expect("run propsonar");
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}
