//! The `etqmpc` binary's handling of bad scenario files: exit non-zero, name the
//! field, write nothing to --out.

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
        (
            "weight.toml",
            "[controller.nmpc]\nq = [1e3, 2e3, 1e3, 0.0, 1e2, 1e2, 1e2, 1e2]\n",
            "controller.nmpc.q[3]",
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
