//! `fmi-fuzz [CALLS [SEED [STEPS]]]`: a short FMI misuse fuzz of both packed FMUs,
//! then one Gauss-Seidel run of controller + plant FMU of STEPS steps. Made to run
//! under `valgrind` (`make fmu-valgrind`); the full fuzz runs in `cargo test`.

use std::time::Duration;

fn main() {
    let arg = |k: usize, d: u64| {
        std::env::args()
            .nth(k)
            .map(|v| v.parse().expect("CALLS, SEED and STEPS are integers"))
            .unwrap_or(d)
    };
    let (calls, seed, steps) = (arg(1, 2_000), arg(2, 7), arg(3, 300));
    // Valgrind runs ~50x slower: a generous bound per sequence.
    let report =
        fmu_tests::fuzz::run(seed, calls, 200, Duration::from_secs(300)).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        });
    eprintln!(
        "fmi-fuzz seed {seed}: {} calls, statuses {:?}, {} successful steps",
        report.calls, report.statuses, report.successful_steps
    );
    let sim = fmu_tests::cosim::Cosim::new();
    for _ in 0..steps {
        sim.step().unwrap_or_else(|e| {
            eprintln!("closed loop: {e}");
            std::process::exit(2)
        });
    }
    eprintln!("closed loop: {steps} steps, t = {} s", sim.t());
}
