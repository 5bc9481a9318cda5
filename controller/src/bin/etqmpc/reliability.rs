//! `reliability`: Monte Carlo over link settings and seeds.

use controller::link::LinkSettings;
use controller::reliability::LinkCase;
use serde_json::json;

use crate::args::{int_option, parse_burst, parse_controllers, parse_list, prepare_out_dir, Args};
use crate::output::write_json;

/// Monte Carlo over link settings and seeds (issue #7).
pub(crate) fn cmd_reliability(args: &Args) -> Result<(), String> {
    use controller::reliability::{
        default_cases, monte_carlo, DOCK_POSITION_TOL, DOCK_VELOCITY_TOL,
    };
    args.check_known(&[
        "case",
        "config",
        "seeds",
        "first-seed",
        "controllers",
        "loss",
        "latency",
        "burst",
        "bandwidth",
        "out",
    ])?;
    let mut base = args.scenario_or(2)?;
    let out = args.out_dir()?;
    let seeds = int_option(args, "seeds", 100, 1, 100_000)?;
    let seed0 = int_option(args, "first-seed", 1, 0, u64::MAX / 2)?;
    let kinds = parse_controllers(
        args.options
            .get("controllers")
            .map_or("etqmpc,mpc", String::as_str),
    )?;
    let losses = parse_list(
        "loss",
        args.options.get("loss").map_or("0,0.1,0.3", String::as_str),
        0.0,
        1.0,
    )?;
    let latencies = parse_list(
        "latency",
        args.options
            .get("latency")
            .map_or("0,0.2,0.5", String::as_str),
        0.0,
        10.0,
    )?;
    let burst = parse_burst(args.options.get("burst").map_or("0.1:50", String::as_str))?;
    let bandwidths = match args.options.get("bandwidth").map(String::as_str) {
        Some("none") => Vec::new(),
        b => parse_list("bandwidth", b.unwrap_or("14000,5400"), 1.0, 1e9)?,
    };
    // The file's link settings (header, keyframes, compensation) apply to every row.
    let template = base.link.clone();
    let mut cases = default_cases(&losses, &latencies, burst, &bandwidths);
    for c in &mut cases {
        let LinkCase { link, .. } = c;
        *link = LinkSettings {
            loss: link.loss,
            latency: link.latency,
            bandwidth: link.bandwidth,
            ..template.clone()
        };
        link.validate().map_err(|e| e.within("link").to_string())?;
    }
    base.link = template;
    let runs: u64 = cases
        .iter()
        .map(|c| if c.deterministic() { 1 } else { seeds })
        .sum::<u64>()
        * kinds.len() as u64;
    prepare_out_dir(&out)?;
    say!(
        "reliability: Case {}, {} link settings x {} controller(s), {} seed(s) each (1 for \
         a setting without randomness): {runs} runs ...",
        base.case,
        cases.len(),
        kinds.len(),
        seeds
    );
    let started = std::time::Instant::now();
    let cells = monte_carlo(&base, &cases, &kinds, seed0, seeds).map_err(|e| e.to_string())?;
    let wall = started.elapsed().as_secs_f64();
    write_json(
        &out.join("reliability.json"),
        &json!({
            "case": base.case,
            "seeds": seeds,
            "first_seed": seed0,
            "success": format!(
                "final position error < {DOCK_POSITION_TOL} m and velocity error < \
                 {DOCK_VELOCITY_TOL} m/s at t = {} s, thrust finite and within bounds",
                base.duration
            ),
            "wall_seconds": wall,
            "cases": cases,
            "cells": cells,
        }),
    )?;
    say!(
        "\n{:<44}{:>8}{:>6}{:>9}{:>11}{:>11}{:>11}{:>9}{:>9}{:>7}",
        "link",
        "ctrl",
        "runs",
        "docked",
        "pos med",
        "pos p95",
        "vel med",
        "bits/s",
        "solves",
        "s/run"
    );
    for c in &cells {
        say!(
            "{:<44}{:>8}{:>6}{:>8.0}%{:>9.1}mm{:>9.1}mm{:>7.1}cm/s{:>9.0}{:>9.0}{:>7.1}",
            c.case,
            c.controller,
            c.runs,
            c.success_rate * 100.0,
            c.position_error_median * 1e3,
            c.position_error_p95 * 1e3,
            c.velocity_error_median * 1e2,
            c.bits_per_second_mean,
            c.solves_mean,
            c.seconds_per_run
        );
    }
    say!(
        "wall {wall:.0} s; wrote {}",
        out.join("reliability.json").display()
    );
    Ok(())
}
