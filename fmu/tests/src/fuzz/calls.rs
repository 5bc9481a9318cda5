//! One random call of any of the 34 functions, with its expected status.

use super::*;

impl Fuzzer {
    pub(super) fn random_call(&mut self, i: usize, f: Func) -> Res {
        let c = self.insts[i].c;
        let api = *self.api(i);
        let fmu = self.insts[i].fmu;
        let time = self.insts[i].shadow.1;
        unsafe {
            match f {
                Func::GetTypesPlatform | Func::GetVersion => {
                    let (p, want) = if f == Func::GetVersion {
                        ((api.get_version)(), "2.0")
                    } else {
                        ((api.get_types_platform)(), "default")
                    };
                    self.report.calls += 1;
                    if p.is_null() || CStr::from_ptr(p).to_bytes() != want.as_bytes() {
                        return Err(self.fail(format!("{} is not {want}", f.name())));
                    }
                }
                Func::SetDebugLogging => {
                    let cats: &[&CStr] = match self.rng.below(5) {
                        0 => &[],
                        1 => &[c"logEvents"],
                        2 => &[c"logStatusError", c"logEvents"],
                        3 => &[c"logEvents", c"noSuchCategory"],
                        _ => &[c""],
                    };
                    let ptrs: Vec<fmi2String> = cats.iter().map(|s| s.as_ptr()).collect();
                    let bogus = cats.iter().any(|s| !s.to_bytes().starts_with(b"log"));
                    let p = if ptrs.is_empty() {
                        std::ptr::null()
                    } else {
                        ptrs.as_ptr()
                    };
                    let on = self.rng.pick(&[0, 1, 7]);
                    let st = (api.set_debug_logging)(c, on, ptrs.len(), p);
                    self.check(i, f, st, if bogus { Must::Error } else { Must::Ok })?;
                }
                Func::Instantiate => return self.instantiate(),
                Func::FreeInstance => return self.free_instance(i),
                Func::SetupExperiment => {
                    let start = if self.rng.chance(0.6) {
                        0.0
                    } else {
                        self.real()
                    };
                    let stop_def = self.rng.pick(&[0, 1]);
                    let stop = if self.rng.chance(0.5) {
                        start + 10.0
                    } else {
                        self.real()
                    };
                    let bad =
                        !start.is_finite() || (stop_def != 0 && (stop.is_nan() || stop < start));
                    let st = (api.setup_experiment)(
                        c,
                        self.rng.pick(&[0, 1]),
                        1e-6,
                        start,
                        stop_def,
                        stop,
                    );
                    let must = if bad { Must::Error } else { Must::Ok };
                    if self.check(i, f, st, must)? {
                        self.insts[i].shadow = (FmiState::Instantiated, start);
                    }
                }
                Func::EnterInitializationMode => {
                    let st = (api.enter_initialization_mode)(c);
                    if self.check(i, f, st, Must::Ok)? {
                        self.set_state(i, FmiState::InitializationMode);
                    }
                }
                Func::ExitInitializationMode => {
                    let st = (api.exit_initialization_mode)(c);
                    if self.check(i, f, st, Must::Any)? {
                        self.set_state(i, FmiState::StepComplete);
                    }
                }
                Func::Terminate => {
                    let st = (api.terminate)(c);
                    if self.check(i, f, st, Must::Ok)? {
                        self.set_state(i, FmiState::Terminated);
                    }
                }
                Func::Reset => {
                    let st = (api.reset)(c);
                    if self.check(i, f, st, Must::Ok)? {
                        self.insts[i].shadow = (FmiState::Instantiated, 0.0);
                    }
                }
                Func::GetReal | Func::GetInteger | Func::GetBoolean | Func::GetString => {
                    let ty = match f {
                        Func::GetReal => 0,
                        Func::GetInteger => 1,
                        _ => 2,
                    };
                    let (vrs, mut valid) = self.vrs(fmu, ty);
                    let n = vrs.len();
                    let vp = if n == 0 {
                        std::ptr::null()
                    } else {
                        vrs.as_ptr()
                    };
                    let st = match f {
                        Func::GetReal => {
                            let mut out = vec![0.0; n];
                            (api.get_real)(
                                c,
                                vp,
                                n,
                                if n == 0 {
                                    std::ptr::null_mut()
                                } else {
                                    out.as_mut_ptr()
                                },
                            )
                        }
                        Func::GetInteger => {
                            let mut out = vec![0; n];
                            (api.get_integer)(c, vp, n, out.as_mut_ptr())
                        }
                        Func::GetBoolean => {
                            let mut out = vec![0; n];
                            (api.get_boolean)(c, vp, n, out.as_mut_ptr())
                        }
                        _ => {
                            valid = n == 0; // neither FMU has String variables
                            let mut out = vec![std::ptr::null(); n];
                            (api.get_string)(c, vp, n, out.as_mut_ptr())
                        }
                    };
                    self.check(i, f, st, if valid { Must::Ok } else { Must::Error })?;
                }
                Func::SetReal | Func::SetInteger | Func::SetBoolean | Func::SetString => {
                    let ty = match f {
                        Func::SetReal => 0,
                        Func::SetInteger => 1,
                        _ => 2,
                    };
                    let (vrs, mut valid) = self.vrs(fmu, ty);
                    let n = vrs.len();
                    let vp = if n == 0 {
                        std::ptr::null()
                    } else {
                        vrs.as_ptr()
                    };
                    let st = match f {
                        Func::SetReal => {
                            let v: Vec<f64> = (0..n).map(|_| self.real()).collect();
                            (api.set_real)(c, vp, n, v.as_ptr())
                        }
                        Func::SetInteger => {
                            let v: Vec<i32> = (0..n).map(|_| self.rng.pick(&INTS)).collect();
                            (api.set_integer)(c, vp, n, v.as_ptr())
                        }
                        Func::SetBoolean => {
                            let v: Vec<i32> =
                                (0..n).map(|_| self.rng.pick(&[0, 1, 2, -1])).collect();
                            (api.set_boolean)(c, vp, n, v.as_ptr())
                        }
                        _ => {
                            valid = n == 0;
                            let v: Vec<fmi2String> = (0..n).map(|_| c"x".as_ptr()).collect();
                            (api.set_string)(c, vp, n, v.as_ptr())
                        }
                    };
                    // Valid references may still be refused (not settable now).
                    self.check(i, f, st, if valid { Must::Any } else { Must::Error })?;
                }
                Func::GetFMUstate => {
                    let Some((target, mut slot)) = self.state_target(i, 0.4) else {
                        return self.random_call(i, Func::FreeFMUstate);
                    };
                    let st = (api.get_fmu_state)(c, &mut slot);
                    let shadow = self.insts[i].shadow;
                    let ok = self.check(i, f, st, Must::Ok)?;
                    self.keep_state(i, f, ok, target, slot, shadow)?;
                }
                Func::SetFMUstate => {
                    let Some(k) = self.own_state(i) else {
                        return Ok(());
                    };
                    let s = self.insts[i].states[k].shadow;
                    let st = (api.set_fmu_state)(c, self.insts[i].states[k].ptr);
                    if self.check(i, f, st, Must::Any)? {
                        self.insts[i].shadow = s;
                    }
                }
                Func::FreeFMUstate => {
                    if self.insts[i].states.is_empty() || self.rng.chance(0.2) {
                        let mut null: fmi2FMUstate = std::ptr::null_mut();
                        let st = (api.free_fmu_state)(c, &mut null);
                        self.check(i, f, st, Must::Ok)?;
                    } else {
                        let k = self.rng.below(self.insts[i].states.len());
                        let mut p = self.insts[i].states[k].ptr;
                        let st = (api.free_fmu_state)(c, &mut p);
                        if self.check(i, f, st, Must::Ok)? {
                            if !p.is_null() {
                                return Err(self.fail("fmi2FreeFMUstate left the pointer".into()));
                            }
                            self.insts[i].states.swap_remove(k);
                        }
                    }
                }
                Func::SerializedFMUstateSize => {
                    let Some(k) = self.own_state(i) else {
                        return Ok(());
                    };
                    let mut size = 0usize;
                    let st =
                        (api.serialized_fmu_state_size)(c, self.insts[i].states[k].ptr, &mut size);
                    if self.check(i, f, st, Must::Ok)? && size < fmi2_blob_header() {
                        return Err(self.fail(format!("serialized size {size} is too small")));
                    }
                }
                Func::SerializeFMUstate => return self.serialize(i),
                Func::DeSerializeFMUstate => return self.deserialize(i),
                Func::GetDirectionalDerivative => {
                    let (vrs, _) = self.vrs(fmu, 0);
                    let n = vrs.len();
                    let dv = vec![1.0; n];
                    let mut out = vec![0.0; n];
                    let st = (api.get_directional_derivative)(
                        c,
                        vrs.as_ptr(),
                        n,
                        vrs.as_ptr(),
                        n,
                        dv.as_ptr(),
                        out.as_mut_ptr(),
                    );
                    self.check(i, f, st, Must::Error)?;
                }
                Func::SetRealInputDerivatives | Func::GetRealOutputDerivatives => {
                    let (vrs, _) = self.vrs(fmu, 0);
                    let n = vrs.len();
                    let order = vec![1; n];
                    let mut v = vec![self.real(); n];
                    let st = if f == Func::SetRealInputDerivatives {
                        (api.set_real_input_derivatives)(
                            c,
                            vrs.as_ptr(),
                            n,
                            order.as_ptr(),
                            v.as_ptr(),
                        )
                    } else {
                        (api.get_real_output_derivatives)(
                            c,
                            vrs.as_ptr(),
                            n,
                            order.as_ptr(),
                            v.as_mut_ptr(),
                        )
                    };
                    self.check(i, f, st, Must::Error)?;
                }
                Func::DoStep => return self.step(i, false),
                Func::CancelStep => {
                    let st = (api.cancel_step)(c);
                    self.check(i, f, st, Must::Error)?;
                }
                Func::GetStatus
                | Func::GetRealStatus
                | Func::GetIntegerStatus
                | Func::GetBooleanStatus
                | Func::GetStringStatus => {
                    let kind = self.rng.pick(&STATUS_KINDS);
                    let valid = (0..=3).contains(&kind);
                    let (st, real) = match f {
                        Func::GetStatus => {
                            let mut v = Status::Ok;
                            ((api.get_status)(c, kind, &mut v), None)
                        }
                        Func::GetRealStatus => {
                            let mut v = f64::NAN;
                            ((api.get_real_status)(c, kind, &mut v), Some(v))
                        }
                        Func::GetIntegerStatus => {
                            let mut v = 0;
                            ((api.get_integer_status)(c, kind, &mut v), None)
                        }
                        Func::GetBooleanStatus => {
                            let mut v = 0;
                            ((api.get_boolean_status)(c, kind, &mut v), None)
                        }
                        _ => {
                            let mut v = std::ptr::null();
                            ((api.get_string_status)(c, kind, &mut v), None)
                        }
                    };
                    let must = if valid {
                        Must::OkOrDiscard
                    } else {
                        Must::Error
                    };
                    let ok = self.check(i, f, st, must)?;
                    if ok
                        && st == Status::Ok
                        && f == Func::GetRealStatus
                        && kind == FMI2_LAST_SUCCESSFUL_TIME
                    {
                        if let Some(v) = real {
                            if v != time {
                                return Err(self
                                    .fail(format!("fmi2LastSuccessfulTime {v}, expected {time}")));
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }
}
