//! The `etqmpc` binary's handling of bad flags and scenario files: exit non-zero,
//! name the flag or field and the allowed range, write nothing to --out.

use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("etqmpc-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn dock_with(file: &str, text: &str) -> (bool, String, bool) {
    let dir = tmp(file);
    let cfg = dir.join(file);
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_etqmpc"))
        .args(["dock", "--controller", "bsc", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out.exists(),
    )
}

#[test]
fn bad_scenario_files_fail_naming_the_field() {
    for (file, text, field) in [
        ("unknown.toml", "[controller.nmpc]\nhorizn = 5\n", "horizn"),
        (
            "sigma.toml",
            "[controller.trigger]\nsigma = -0.006\n",
            "controller.trigger.sigma",
        ),
        (
            "horizon.json",
            r#"{"controller": {"nmpc": {"horizon": 0}}}"#,
            "controller.nmpc.horizon",
        ),
        ("latency.toml", "[link]\nlatency = -1.0\n", "link.latency"),
        (
            "loss.toml",
            "[link.loss]\nmodel = \"independent\"\np = 2.0\n",
            "link.loss.p",
        ),
        (
            "model.toml",
            "[link.loss]\nmodel = \"gilbert\"\n",
            "gilbert",
        ),
        (
            "ge.json",
            r#"{"link": {"loss": {"model": "gilbert_elliott", "p_good_to_bad": 0.1,
                "p_bad_to_good": 1.5, "loss_good": 0, "loss_bad": 1}}}"#,
            "link.loss.p_bad_to_good",
        ),
        ("bw.toml", "[link]\nbandwidth = 0.5\n", "link.bandwidth"),
        (
            "meas.toml",
            "[controller.measurement]\nmax_speed = 0.0\n",
            "controller.measurement.max_speed",
        ),
        (
            "reacq.toml",
            "[controller.measurement]\nreacquire_after = 0\n",
            "controller.measurement.reacquire_after",
        ),
        ("uuv0.toml", "uuv0 = [0, 0, 0, 0, 50, 0, 0, 0]\n", "uuv0[4]"),
        ("dock.toml", "[dock]\nu = 40.0\n", "dock.u"),
        ("steps.toml", "duration = 80000.0\n", "duration"),
        (
            "weight.toml",
            "[controller.nmpc]\nq = [1e3, 2e3, 1e3, 0.0, 1e2, 1e2, 1e2, 1e2]\n",
            "controller.nmpc.q[3]",
        ),
        // Fewer than one tick: it ran zero steps and reported success.
        (
            "zero.toml",
            "duration = 0.01\n[controller.nmpc]\ndt = 1.0\n",
            "invalid `duration`: must be k * controller.nmpc.dt = k * 1 s",
        ),
        // Not a whole number of ticks: 0.015 s ran as 0.02 s.
        (
            "frac.toml",
            "duration = 0.015\n",
            "not a whole number of ticks",
        ),
        // The period is named, not the duration it divides.
        (
            "dt.toml",
            "[controller.nmpc]\ndt = 0.0\n",
            "invalid `controller.nmpc.dt`: must be in [0.0001, 1], got 0",
        ),
        (
            "nan.toml",
            "duration = nan\n",
            "invalid `duration`: must be in [0.01, 86400], got NaN",
        ),
        // Unbounded, 1e5 s took 33 s to plan and 1e300 gave NaN in the results.
        (
            "td.toml",
            "[controller.planner]\ntd = 1e5\n",
            "invalid `controller.planner.td`: must be in (0, 3600], got 100000",
        ),
        // Unbounded, every solve failed.
        (
            "umax.toml",
            "[controller.thrusters]\nu_max = 1e300\n",
            "invalid `controller.thrusters.u_max`: must be in (0, 1000000], got 1e300",
        ),
        // JSON errors name the field (serde_json's message alone does not) and keep
        // the position.
        (
            "neg.json",
            r#"{"controller": {"nmpc": {"horizon": -1}}}"#,
            "`controller.nmpc.horizon`: invalid value: integer `-1`, expected usize at line 1",
        ),
        // An array was taken as the struct's fields in order, and ran.
        (
            "arr.json",
            "[2, 2.0]",
            "the top level must be an object of settings, got an array",
        ),
    ] {
        let (ok, err, wrote) = dock_with(file, text);
        assert!(!ok, "{file} was accepted");
        assert!(
            err.contains(field),
            "{file}: message does not name {field}: {err}"
        );
        assert!(!wrote, "{file}: --out was written");
    }
}

#[test]
fn good_file_runs_and_writes() {
    let (ok, err, wrote) = dock_with("ok.toml", "duration = 0.5\n");
    assert!(ok, "{err}");
    assert!(wrote);
}

#[test]
fn a_setting_measured_to_work_poorly_is_warned_and_runs() {
    // RTI with the event trigger beyond N = 20 (docs/performance.md): warned on
    // stderr, naming the setting, and run as asked; at N = 20 no warning.
    let (ok, err, wrote) = dock_with(
        "rti50.toml",
        "duration = 0.1\n[controller.nmpc]\nrti = true\nhorizon = 50\n",
    );
    assert!(ok && wrote, "{err}");
    assert!(
        err.contains("etqmpc: warning: `nmpc.rti` with the event trigger at N = 50"),
        "{err}"
    );
    let (ok, err, _) = dock_with(
        "rti20.toml",
        "duration = 0.1\n[controller.nmpc]\nrti = true\nhorizon = 20\n",
    );
    assert!(ok && !err.contains("warning"), "{err}");
}

/// Run the binary with `args` and a fresh --out; (success, stderr, the --out path).
fn etqmpc(name: &str, args: &[&str]) -> (bool, String, PathBuf) {
    let out = tmp(name).join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_etqmpc"))
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    )
}

#[test]
fn bad_flags_fail_naming_the_flag_and_range() {
    for (i, (args, needle)) in [
        (
            &["reliability", "--seeds", "0"][..],
            "--seeds must be an integer in [1, 100000]",
        ),
        (
            &["reliability", "--seeds", "many"],
            "--seeds must be an integer",
        ),
        (
            &["reliability", "--first-seed", "-1"],
            "--first-seed must be an integer",
        ),
        (
            &["reliability", "--loss", "0.1,1.5"],
            "--loss entries must be numbers in [0, 1]",
        ),
        (&["reliability", "--loss", "0.1,,0.3"], "--loss entries"),
        (
            &["reliability", "--latency", "-0.2"],
            "--latency entries must be numbers in [0, 10]",
        ),
        (&["reliability", "--latency", "nan"], "--latency entries"),
        (
            &["reliability", "--burst", "0.1"],
            "--burst must be MEAN:LENGTH",
        ),
        (
            &["reliability", "--burst", "1.2:50"],
            "--burst must be MEAN:LENGTH",
        ),
        (
            &["reliability", "--burst", "0.1:0.5"],
            "LENGTH in [1, 100000]",
        ),
        (
            &["reliability", "--bandwidth", "0"],
            "--bandwidth entries must be numbers in [1,",
        ),
        (
            &["reliability", "--controllers", "etqmpc,lqr"],
            "--controllers entries",
        ),
        (&["reliability", "--sigma", "0.1"], "unknown option --sigma"),
        (&["reliability", "--case", "3"], "--case must be 1 or 2"),
        (&["dock", "--case", "0"], "--case must be 1 or 2"),
        (
            &["dock", "--frame", "body"],
            "--frame must be absolute, dock_relative or error",
        ),
        (
            &["dock", "--controller", "pid"],
            "--controller must be etqmpc, mpc, bsc or all",
        ),
        (&["dock", "--config", "/nonexistent/x.toml"], "cannot read"),
        (
            &["sweep", "--sigma", "0.1,-1"],
            "--sigma entries must be numbers > 0",
        ),
        (
            &["dock", "--case", "1", "--case", "2"],
            "--case given twice",
        ),
        (&["dock", "stray"], "unexpected argument `stray`"),
        (&["dock", "--exact", "--case"], "--case needs a value"),
        (
            &["dock", "--seeds", "3"],
            "unknown option --seeds for `dock`",
        ),
        (&["launch"], "unknown command `launch`"),
    ]
    .into_iter()
    .enumerate()
    {
        let (ok, err, out) = etqmpc(&format!("flag{i}"), args);
        assert!(!ok, "{args:?} was accepted");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}: --out was written");
    }
}

#[test]
fn a_small_reliability_table_runs_and_writes() {
    let dir = tmp("rel-ok");
    let cfg = dir.join("short.toml");
    std::fs::write(&cfg, "case = 2\nduration = 0.3\n").unwrap();
    let (ok, err, out) = etqmpc(
        "rel-run",
        &[
            "reliability",
            "--config",
            cfg.to_str().unwrap(),
            "--seeds",
            "2",
            "--loss",
            "0,0.5",
            "--latency",
            "0",
            "--burst",
            "none",
            "--bandwidth",
            "5400",
            "--controllers",
            "etqmpc",
        ],
    );
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(out.join("reliability.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cells = v["cells"].as_array().unwrap();
    // loss 0 (deterministic: one run), loss 50 % (two seeds), bandwidth 5400 (one run).
    let runs: Vec<u64> = cells.iter().map(|c| c["runs"].as_u64().unwrap()).collect();
    assert_eq!(runs, [1, 2, 1]);
    assert!(cells[1]["lost_fraction_mean"].as_f64().unwrap() > 0.2);
}

#[test]
fn reliability_with_a_case_less_file_runs_case_two() {
    // Its documented default is Case II; a file of overrides alone keeps it (it ran
    // Case I before).
    let dir = tmp("rel-case");
    let cfg = dir.join("frame.toml");
    std::fs::write(&cfg, "[controller.feedback]\nframe = \"dock_relative\"\n").unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_etqmpc"))
        .args([
            "reliability",
            "--seeds",
            "1",
            "--loss",
            "0",
            "--latency",
            "0",
        ])
        .args([
            "--burst",
            "none",
            "--bandwidth",
            "none",
            "--controllers",
            "bsc",
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("reliability.json")).unwrap())
            .unwrap();
    assert_eq!(json["case"], 2);
}

/// Every TOML scenario file README.md shows loads, passes validation and runs
/// (with the backstepping law, the quickest: the file's settings are all
/// validated whichever controller runs). The README's example once set an
/// input-rate weight, which the default Riccati QP solver refuses.
#[test]
fn readme_scenario_files_run() {
    let readme = include_str!("../../README.md");
    let blocks: Vec<&str> = readme
        .split("```toml\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap())
        .collect();
    assert!(!blocks.is_empty(), "README.md shows no TOML scenario file");
    for (i, text) in blocks.iter().enumerate() {
        let (ok, stderr, wrote) = dock_with(&format!("readme{i}.toml"), text);
        assert!(
            ok && wrote,
            "README's scenario file {i} fails:\n{text}\n{stderr}"
        );
    }
}

/// `COMMAND --help` prints the usage (it was "--help needs a value", status 2).
#[test]
fn help_after_a_command_prints_the_usage() {
    for command in ["plan", "dock", "sweep", "study", "reliability"] {
        let o = Command::new(env!("CARGO_BIN_EXE_etqmpc"))
            .args([command, "--help"])
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{command}: {o:?}");
        assert!(
            stdout.contains(&format!("etqmpc {command}")),
            "{command}: {stdout}"
        );
    }
}

/// A command line that is not one is answered with the usage; a command that
/// refuses its input with the message alone and a pointer to `etqmpc help`
/// (the usage's fifteen lines under it hid the one that names the field).
#[test]
fn the_usage_follows_a_bad_command_line_not_a_bad_input() {
    let usage = "etqmpc reliability [--case 1|2]";
    for args in [&["dok"][..], &["dock", "stray"], &["dock", "--case"]] {
        let o = Command::new(env!("CARGO_BIN_EXE_etqmpc"))
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(usage), "{args:?}: {stderr}");
    }
    let (ok, err, _) = dock_with("horizon0.toml", "[controller.nmpc]\nhorizon = 0\n");
    assert!(!ok, "{err}");
    assert!(
        err.contains("`controller.nmpc.horizon`") && err.contains("`etqmpc help` lists"),
        "{err}"
    );
    assert!(!err.contains(usage), "{err}");
    let (ok, err, _) = etqmpc("case3", &["dock", "--case", "3"]);
    assert!(
        !ok && err.contains("--case must be 1 or 2") && !err.contains(usage),
        "{err}"
    );
}

/// An `--out` that cannot be written fails before the run, not after it (a
/// Monte Carlo run was lost to a typo).
#[test]
fn an_unwritable_out_fails_before_the_run() {
    for command in ["dock", "sweep", "study", "reliability"] {
        let o = Command::new(env!("CARGO_BIN_EXE_etqmpc"))
            .args([command, "--out", "/dev/null/out"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{command}: {stderr}");
        assert!(
            stderr.contains("--out /dev/null/out: cannot write there"),
            "{command}: {stderr}"
        );
        // Each command announces its run on stdout first thing.
        assert!(o.stdout.is_empty(), "{command} started its run");
    }
}

/// A closed stdout (`etqmpc dock ... | head -1`) panicked in `println!` and lost
/// the results; the run now goes on and writes them.
#[test]
fn a_closed_stdout_loses_nothing() {
    let out = tmp("closed-stdout").join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_etqmpc"))
        .args(["dock", "--controller", "bsc", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("bsc.csv").exists() && out.join("summary.json").exists());
}
