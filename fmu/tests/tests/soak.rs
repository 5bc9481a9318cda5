//! The soak of issue #7: docking and station-keeping behind the moving HOV through
//! the controller FMU and the plant FMU (Case II current): one simulated hour of
//! 0.01 s steps (360,000; about 30 s in release; `FMU_SOAK_STEPS` overrides the
//! count). Resident memory must stay flat after warm-up (the first 10 %), the
//! work per step must not grow, and the vehicle must stay docked.
//!
//! Step times are printed, not asserted (speed is measured in `make bench`): on
//! this shared machine the median step flips between two levels about 1.7x apart
//! within one run, in wall and in thread CPU time alike, and a bound of 1.5x on
//! it failed at random. What would make steps slower over an hour is state that
//! grows with time, which the RSS check sees, or more NMPC work, which the solve
//! count per window shows deterministically: the last 10 % of the run may trigger
//! no more solves than the 10 % after warm-up (both are station keeping).

use controller::scenario::Scenario;
use fmu_tests::cosim::Cosim;
use std::time::Instant;

const REF: [&str; 3] = ["ref.x", "ref.y", "ref.z"];

/// Resident set size of this process, bytes (`VmRSS` in /proc/self/status).
fn rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .expect("VmRSS in /proc/self/status");
    kb * 1024
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Median of `src` sorted in `scratch`, which is allocated before the run: a
/// fresh copy per report would itself show as resident-memory growth.
fn median_in(src: &[f64], scratch: &mut Vec<f64>) -> f64 {
    scratch.clear();
    scratch.extend_from_slice(src);
    median(scratch)
}

#[test]
fn an_hour_behind_the_moving_hov_with_flat_memory_and_steady_work() {
    let steps: usize = std::env::var("FMU_SOAK_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(360_000);
    assert!(
        steps >= 100,
        "FMU_SOAK_STEPS must be at least 100, got {steps}"
    );
    // Tenth i of the run: steps i * steps / 10 .. (i + 1) * steps / 10, every step in
    // one of them whatever the step count.
    let tenth = |i: usize| i * steps / 10..(i + 1) * steps / 10;
    let s = Scenario::case(2).unwrap();
    let [fx, fy, fz] = s.current_force;
    // Quantized relative to the dock: in the absolute frame the logarithmic
    // quantizer's error grows with the distance from the NED origin (delta_q |x|,
    // ~0.5 m after 20 minutes at 0.5 m/s), which is the quantizer's design, not a
    // fault. `FMU_SOAK_FRAME=0` runs it in the absolute frame.
    let frame: i32 = std::env::var("FMU_SOAK_FRAME")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let sim = Cosim::with_setup([fx, fy, fz, s.current_moment], |c| {
        match c.set_int(&["quant.frame"], &[frame]) {
            fmi2::types::Status::Ok => Ok(()),
            st => Err(format!("quant.frame: {st:?}")),
        }
    })
    .unwrap();
    // The master's HOV is the scenario's dock (checked again at the end).
    let same_dock = |sim: &Cosim| {
        let d = s.dock_state(sim.t()).pose;
        (0..4).all(|i| (d[i] - sim.hov_pose()[i]).abs() < 1e-6)
    };
    assert!(same_dock(&sim));
    let umax = sim.controller.get(&["thrustMax"]).1[0];
    let warm = tenth(0).end;
    // Written through before the run, so that its pages are resident before
    // warm-up and do not show as growth.
    let mut step_s = vec![f64::NAN; steps];
    let mut solved = vec![true; steps];
    let mut scratch = vec![f64::NAN; steps / 10 + 1];
    // Solves so far at the end of each tenth of the run.
    let mut solves_at = [0_i32; 10];
    let mut done_tenths = 0;
    let (mut rss_warm, mut rss_max) = (0, 0);
    let mut err_max = 0.0_f64;
    let start = Instant::now();
    for k in 0..steps {
        let w = Instant::now();
        let (x, u) = sim.step().unwrap_or_else(|e| panic!("step {k}: {e}"));
        step_s[k] = w.elapsed().as_secs_f64();
        solved[k] = sim.controller.get_bool(&["triggered"]).1[0];
        assert!(u.iter().all(|v| v.is_finite() && v.abs() <= umax), "{u:?}");
        if k >= warm {
            let (_, r) = sim.controller.get(&REF);
            let e = ((x[0] - r[0]).powi(2) + (x[1] - r[1]).powi(2) + (x[2] - r[2]).powi(2)).sqrt();
            err_max = err_max.max(e);
        }
        if k == warm {
            rss_warm = rss_bytes();
        }
        if k > warm && k % 1000 == 0 {
            rss_max = rss_max.max(rss_bytes());
        }
        if k + 1 == tenth(done_tenths).end {
            let (_, c) = sim.controller.get_int(&["solves"]);
            solves_at[done_tenths] = c[0];
            let m = median_in(&step_s[tenth(done_tenths)], &mut scratch);
            done_tenths += 1;
            eprintln!(
                "soak: t = {:6.0} s: RSS {:.3} MiB, median step {:.1} us, {} solves, \
                 position error after warm-up <= {err_max:.4} m",
                sim.t(),
                rss_bytes() as f64 / 1048576.0,
                m * 1e6,
                c[0]
            );
        }
    }
    assert!(same_dock(&sim));
    let rss_end = rss_bytes();
    rss_max = rss_max.max(rss_end);
    assert_eq!(done_tenths, 10);
    let first = median(&mut step_s[tenth(0)].to_vec());
    let last = median(&mut step_s[tenth(9)].to_vec());
    let solve_times = |r: std::ops::Range<usize>| -> Vec<f64> {
        r.filter(|&k| solved[k]).map(|k| step_s[k]).collect()
    };
    let solve_first = median(&mut solve_times(tenth(0)));
    let solve_last = median(&mut solve_times(tenth(9)));
    let (_, counts) = sim.controller.get_int(&["solves", "solverFailures"]);
    let after_warm_up = solves_at[1] - solves_at[0];
    let at_end = solves_at[9] - solves_at[8];
    eprintln!(
        "soak: {steps} steps ({:.0} s simulated) in {:.1} s; RSS {:.2} MiB at warm-up, \
         {:.2} MiB at the end, {:.2} MiB at most after warm-up; median step {:.1} us \
         (first 10 %) / {:.1} us (last 10 %), of a step with a solve {:.1} / {:.1} us; {} solves, {} failures ({after_warm_up} in the tenth after warm-up, \
         {at_end} in the last); position error after warm-up <= {err_max:.4} m",
        steps as f64 * sim.dt,
        start.elapsed().as_secs_f64(),
        rss_warm as f64 / 1048576.0,
        rss_end as f64 / 1048576.0,
        rss_max as f64 / 1048576.0,
        first * 1e6,
        last * 1e6,
        solve_first * 1e6,
        solve_last * 1e6,
        counts[0],
        counts[1],
    );
    assert!(
        rss_max <= rss_warm + (1 << 20),
        "RSS grew from {rss_warm} to {rss_max} bytes after warm-up"
    );
    // Measured: 8625 solves in both windows (a deterministic count, so equality
    // is expected; 1.1x leaves room for a changed trigger to fire a few times more).
    assert!(
        at_end * 10 <= after_warm_up * 11,
        "solves per tenth of the run: {after_warm_up} after warm-up, {at_end} at the end"
    );
    assert!(err_max < 0.1, "left the dock: {err_max} m");
}
