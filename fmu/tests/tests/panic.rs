//! A panic inside a release FMU binary built with the glue becomes fmi2Fatal and
//! never unwinds into the host, and the binary links nothing outside glibc.
//! Uses the `panic_fixture` cdylib (built by `make fmu`).

use fmi2::types::*;
use fmu_tests::{workspace_root, Fmu, Instance};

#[test]
fn panic_in_do_step_is_fatal_not_a_crash() {
    let fmu = Fmu::fixture("panic_fixture");
    let inst = Instance::new(fmu, "panicky");
    assert_eq!(inst.setup(0.0), Status::Ok);
    assert_eq!(inst.enter_init(), Status::Ok);
    assert_eq!(inst.exit_init(), Status::Ok);
    assert_eq!(inst.set(&["u"], &[1.0]), Status::Ok);
    assert_eq!(inst.step(0.0, 0.1), Status::Ok);
    assert_eq!(inst.set(&["u"], &[-1.0]), Status::Ok);
    assert_eq!(inst.step(0.1, 0.1), Status::Fatal);
    let log = inst.take_log();
    let fatal = log
        .iter()
        .find(|l| l.status == Status::Fatal)
        .expect("logged");
    assert!(
        fatal
            .message
            .contains("deliberate panic: u = -1 (100% on purpose)"),
        "{fatal:?}"
    );
    // Fatal: nothing else is allowed, but the host (this process) is fine.
    assert_eq!(inst.get(&["y"]).0, Status::Error);
    assert_eq!(inst.step(0.2, 0.1), Status::Error);
    unsafe { assert_eq!((inst.api().reset)(inst.c), Status::Error) };
    // Another instance of the same binary is unaffected.
    let other = Instance::new(fmu, "calm");
    other.setup(0.0);
    other.enter_init();
    other.exit_init();
    other.set(&["u"], &[2.0]);
    assert_eq!(other.step(0.0, 0.5), Status::Ok);
    assert_eq!(other.get(&["y"]), (Status::Ok, vec![1.0]));
}

#[test]
fn fmu_binaries_need_only_glibc() {
    let so = workspace_root().join("target/release/libuuv_plant.so");
    let out = match std::process::Command::new("readelf")
        .arg("-d")
        .arg(&so)
        .output()
    {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).into_owned(),
        _ => {
            eprintln!("readelf unavailable or {} missing; skipped", so.display());
            return;
        }
    };
    let needed: Vec<&str> = out
        .lines()
        .filter(|l| l.contains("(NEEDED)"))
        .filter_map(|l| l.split('[').nth(1)?.split(']').next())
        .collect();
    for lib in &needed {
        assert!(
            [
                "libc.so.6",
                "libm.so.6",
                "ld-linux-x86-64.so.2",
                "ld-linux-aarch64.so.1"
            ]
            .contains(lib),
            "{} needs {lib}",
            so.display()
        );
    }
}
