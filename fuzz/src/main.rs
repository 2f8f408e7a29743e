//! `lanempc-fuzz [--cases N] [--seed S] [TARGET ...]`: runs the fuzz
//! targets of `lanempc_fuzz::TARGETS` (all by default) for N cases each
//! (default 1 000 000) and prints one line per target: cases, accepted
//! inputs, clean errors, panics (0 unless it failed) and the time. Exits 1
//! when a target finds a panic or a broken property (printed with the
//! minimal input), 2 for bad arguments.

use std::process::ExitCode;

use std::sync::Mutex;

use lanempc_fuzz::TARGETS;

static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

fn usage() -> ExitCode {
    let names: Vec<&str> = TARGETS.iter().map(|t| t.name).collect();
    eprintln!(
        "usage: lanempc-fuzz [--cases N] [--seed S] [TARGET ...]\ntargets: {}",
        names.join(", ")
    );
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let mut cases: u32 = 1_000_000;
    let mut seed: u64 = 0;
    let mut chosen = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--cases" => match args.next().and_then(|v| v.replace('_', "").parse().ok()) {
                Some(n) => cases = n,
                None => return usage(),
            },
            "--seed" => match args.next().and_then(|v| v.parse().ok()) {
                Some(s) => seed = s,
                None => return usage(),
            },
            "-h" | "--help" => {
                usage();
                return ExitCode::SUCCESS;
            }
            name => match TARGETS.iter().find(|t| t.name == name) {
                Some(t) => chosen.push(t),
                None => return usage(),
            },
        }
    }
    if chosen.is_empty() {
        chosen = TARGETS.iter().collect();
    }
    // Panics are caught and shrunk by the runner; remember the last one's
    // place and message instead of printing every shrinking step.
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut last) = LAST_PANIC.lock() {
            *last = Some(info.to_string());
        }
    }));
    let mut failed = false;
    println!(
        "| target | cases | accepted | clean errors | panics or broken properties | time (s) |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    for t in chosen {
        let r = (t.run)(cases, seed);
        let bad = u64::from(r.failure.is_some());
        println!(
            "| {} | {} | {} | {} | {} | {:.1} |",
            r.target,
            r.cases,
            r.accepted,
            r.cases.saturating_sub(r.accepted + bad),
            bad,
            r.elapsed.as_secs_f64()
        );
        if let Some(f) = r.failure {
            let panic = LAST_PANIC.lock().ok().and_then(|mut l| l.take());
            eprintln!(
                "lanempc-fuzz: {} failed (seed {seed}):\n{f}\nlast panic: {}",
                r.target,
                panic.as_deref().unwrap_or("none")
            );
            failed = true;
        }
    }
    if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
