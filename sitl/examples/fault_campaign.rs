//! Runs the fault campaign (propsonar_sitl::campaign) and writes its Markdown report:
//! `fault_campaign [--runs N] [--seed S] [--out FILE]`. Exit 1 if any run broke the invariant,
//! 2 on bad arguments. scripts/fault-campaign.sh runs it for docs/results/fault-campaign.md.

use std::process::ExitCode;
use std::time::Instant;

use propsonar_sitl::campaign::run_campaign;

/// The committed report's campaign.
const DEFAULT_RUNS: u64 = 1000;
const DEFAULT_SEED: u64 = 0x00c0_ffee;

fn main() -> ExitCode {
    let mut runs = DEFAULT_RUNS;
    let mut seed = DEFAULT_SEED;
    let mut out = None;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args.next();
        let parsed = match (flag.as_str(), value.as_deref()) {
            ("--runs", Some(v)) => v.parse().map(|n| runs = n).is_ok() && runs > 0,
            ("--seed", Some(v)) => v.parse().map(|s| seed = s).is_ok(),
            ("--out", Some(v)) => {
                out = Some(v.to_string());
                true
            }
            _ => false,
        };
        if !parsed {
            eprintln!(
                "error: usage: fault_campaign [--runs N>0] [--seed S] [--out FILE] (bad {flag})"
            );
            return ExitCode::from(2);
        }
    }
    let started = Instant::now();
    let report = run_campaign(seed, runs);
    let command = format!("scripts/fault-campaign.sh --runs {runs} --seed {seed}");
    let md = report.markdown(&command, started.elapsed().as_secs_f64());
    match &out {
        Some(path) => {
            if let Err(e) = std::fs::write(path, &md) {
                eprintln!("error: --out {path}: {e}");
                return ExitCode::from(2);
            }
        }
        None => print!("{md}"),
    }
    if std::env::var_os("CAMPAIGN_DEBUG").is_some() {
        for r in report
            .runs
            .iter()
            .filter(|r| r.implausible && !r.plan.extra.forgers.iter().any(|f| f.sender.0 == 1))
        {
            eprintln!(
                "{:?} {:?} {:?} {:?}",
                r.plan.law, r.plan.mission.segments, r.plan.faults, r.plan.extra
            );
        }
    }
    let bad = report.unsafe_runs().len();
    eprintln!(
        "{} of {runs} runs held the invariant ({:.1} s)",
        runs as usize - bad,
        started.elapsed().as_secs_f64()
    );
    if bad == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
