//! The controller FMU's state (`fmi2GetFMUstate`, `fmi2SetFMUstate` and the
//! serialized form): the variables, the controller's run-time memory and the
//! link's. On restore, everything the parameters fix (the planned reference, the
//! link's settings, period and thrust ring) is rebuilt from them, or kept where
//! the instance already holds that run, and only the memory is taken from the
//! state, after checks: the glue's checksum catches corruption, not a forged
//! state, and no restored value may size an allocation or wrap unchecked.

use crate::{Controller, Run};
use controller::docking::ControllerSnapshot;
use controller::link::LinkedSensor;
use serde::{Deserialize, Serialize};

/// The serialized FMU state.
#[derive(Serialize, Deserialize)]
struct Saved {
    data: crate::Data,
    controller: Option<ControllerSnapshot>,
    link: Option<LinkedSensor>,
}

pub(crate) fn save(c: &Controller) -> Result<Vec<u8>, String> {
    // Before `fmi2ExitInitializationMode` the instance may hold a run planned for
    // the InitialUnknowns; it has no memory yet and is planned again on demand.
    let run = c.run.as_ref().filter(|_| c.data.start.is_some());
    fmi2::blob::to_bytes(&Saved {
        data: c.data.clone(),
        controller: run.map(|r| r.ctrl.snapshot()),
        link: run.and_then(|r| r.link.clone()),
    })
}

pub(crate) fn load(c: &mut Controller, bytes: &[u8]) -> Result<(), String> {
    let mut saved: Saved = fmi2::blob::from_bytes(bytes)?;
    let run = restore_run(c.run.take(), &mut saved)?;
    c.data = saved.data;
    c.run = run;
    Ok(())
}

/// The run of the saved parameters and initial inputs with the saved memory in
/// it (`held` if the instance holds that very run). `None` for a state saved
/// before initialization.
fn restore_run(held: Option<Run>, saved: &mut Saved) -> Result<Option<Run>, String> {
    let data = &saved.data;
    let (snap, start) = match (&saved.controller, &data.start) {
        (Some(snap), Some(start)) => (snap, start),
        // Nothing has run before initialization.
        (None, None) if data.ticks == 0 => return Ok(None),
        (None, None) => {
            return Err(format!(
                "FMU state is inconsistent: {} ticks run before initialization",
                data.ticks
            ))
        }
        _ => {
            return Err("FMU state is inconsistent (controller without start or vice versa)".into())
        }
    };
    let mut run = Run::reuse_or_build(held, &data.params, start)?;
    run.ctrl
        .restore(snap)
        .map_err(|e| format!("cannot restore the controller: {e}"))?;
    match (&mut run.link, saved.link.take()) {
        (Some(sensor), Some(link)) => {
            // The sensor records one thrust per controller tick.
            if link.ticks() != data.ticks {
                return Err(format!(
                    "cannot restore the link: invalid `snapshot.link.ticks`: is {}, the \
                     controller ran {} ticks",
                    link.ticks(),
                    data.ticks
                ));
            }
            sensor
                .restore(link)
                .map_err(|e| format!("cannot restore the link: {e}"))?;
        }
        (None, None) => {}
        _ => {
            return Err(
                "FMU state is inconsistent (link without a link parameter set or vice versa)"
                    .into(),
            )
        }
    }
    // One controller tick per FMU tick (tick j runs at `j * Ts`); the
    // controller's count passed its own checks (at most 2^53, exact in f64).
    // Last, so that a link whose count was forged with it is named by its own.
    if run.ctrl.ticks() != data.ticks {
        return Err(format!(
            "FMU state is inconsistent: invalid `ticks`: is {}, the controller ran {} ticks",
            data.ticks,
            run.ctrl.ticks()
        ));
    }
    Ok(Some(run))
}
