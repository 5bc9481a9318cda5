//! The FMI misuse fuzzer against both packed FMUs (issue #7): at least 100,000
//! calls per run, every status checked (see `fmu_tests::fuzz`). The seed is fixed
//! so that CI is reproducible; `FMI_FUZZ_SEED` and `FMI_FUZZ_CALLS` override it.

use std::time::{Duration, Instant};

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn a_hundred_thousand_random_calls_neither_crash_hang_nor_break_the_standard() {
    let seed = env_u64("FMI_FUZZ_SEED", 0x00e7_0f00_2026);
    let calls = env_u64("FMI_FUZZ_CALLS", 120_000);
    let start = Instant::now();
    let report = fmu_tests::fuzz::run(seed, calls, 400, Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e}\n(rerun with FMI_FUZZ_SEED={seed})"));
    let s = &report.statuses;
    eprintln!(
        "fuzz seed {seed}: {} calls in {} sequences, {:.1} s; OK {} Warning {} Discard {} \
         Error {}; {} successful steps, {} instances, {} log messages",
        report.calls,
        report.sequences,
        start.elapsed().as_secs_f64(),
        s[0],
        s[1],
        s[2],
        s[3],
        report.successful_steps,
        report.instances,
        report.log_messages
    );
    assert!(report.calls >= calls);
    // The sequences reach deep states: many steps and every kind of answer.
    assert!(report.successful_steps > calls / 50, "{s:?}");
    assert!(s[0] > 0 && s[2] > 0 && s[3] > 0, "{s:?}");
    // Every call in every state a live instance reaches (in a full-length run).
    if calls >= 100_000 {
        assert_eq!(report.untried(), Vec::<String>::new());
    }
}
