//! DoStep and what must hold after it; serialized FMU states, genuine, foreign
//! and damaged.

use super::*;

impl Fuzzer {
    /// DoStep with a step size that is valid (`sane`) or drawn from the misuse pool.
    pub(super) fn step(&mut self, i: usize, sane: bool) -> Res {
        let fmu = self.insts[i].fmu;
        let (c, api) = (self.insts[i].c, *self.api(i));
        let t_known = self.insts[i].shadow.1;
        // The controller's Ts (a parameter, readable once initialized).
        let ts = match self.targets[fmu].ts {
            Some(vr) => {
                let mut v = f64::NAN;
                let st = unsafe { (api.get_real)(c, &vr, 1, &mut v) };
                self.check(i, Func::GetReal, st, Must::Any)?;
                if v.is_finite() && v > 0.0 {
                    v
                } else {
                    0.01
                }
            }
            None => 0.01,
        };
        let h = if sane || self.rng.chance(0.5) {
            ts * (1 + self.rng.below(3)) as f64
        } else {
            self.rng.pick(&[
                0.0,
                -0.0,
                -0.01,
                -1e300,
                1e300,
                f64::MAX,
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                5e-324,
                0.0137,
                1e9,
            ])
        };
        let t = if sane || self.rng.chance(0.8) {
            t_known
        } else {
            self.rng.pick(&[
                t_known + 1.0,
                t_known - 0.01,
                f64::NAN,
                f64::INFINITY,
                1e300,
            ])
        };
        let bad = !(h.is_finite() && h > 0.0 && t.is_finite() && (t + h).is_finite())
            || (t - t_known).abs() > 1e-9 * t_known.abs().max(1.0);
        let nsp = self.rng.pick(&[0, 1]);
        let st = unsafe { (api.do_step)(c, t, h, nsp) };
        let must = if bad { Must::Error } else { Must::Any };
        if !self.check(i, Func::DoStep, st, must)? {
            return Ok(());
        }
        self.insts[i].shadow.1 = t + h;
        self.report.successful_steps += 1;
        self.check_outputs(i)
    }

    /// After a successful step: every Real output finite, thrust within bounds.
    fn check_outputs(&mut self, i: usize) -> Res {
        let t = &self.targets[self.insts[i].fmu];
        let mut vrs = t.real_outputs.clone();
        vrs.extend(t.thrust_max);
        let mut out = vec![f64::NAN; vrs.len()];
        let st = unsafe {
            (self.api(i).get_real)(self.insts[i].c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        let thrust = t.thrust.clone();
        let has_max = t.thrust_max.is_some();
        self.check(i, Func::GetReal, st, Must::Ok)?;
        if st != Status::Ok {
            return Ok(()); // shadow unknown: nothing more to say
        }
        if let Some(k) = out.iter().position(|v| !v.is_finite()) {
            return Err(self.fail(format!("output vr {} is {} after a step", vrs[k], out[k])));
        }
        if has_max {
            let umax = out[out.len() - 1];
            for vr in thrust {
                let u = out[vrs.iter().position(|&v| v == vr).unwrap_or(0)];
                if u.abs() > umax {
                    return Err(self.fail(format!("thrust vr {vr} = {u} beyond +-{umax}")));
                }
            }
        }
        Ok(())
    }

    pub(super) fn serialize(&mut self, i: usize) -> Res {
        let Some(k) = self.own_state(i) else {
            return Ok(());
        };
        let (c, api) = (self.insts[i].c, *self.api(i));
        let ptr = self.insts[i].states[k].ptr;
        let mut size = 0usize;
        let st = unsafe { (api.serialized_fmu_state_size)(c, ptr, &mut size) };
        if !self.check(i, Func::SerializedFMUstateSize, st, Must::Ok)? {
            return Ok(());
        }
        let wrong = self.rng.chance(0.2);
        let len = if wrong {
            self.rng
                .pick(&[0, 1, size.saturating_sub(1), size + 1, size / 2])
        } else {
            size
        };
        let must = if len != size { Must::Error } else { Must::Ok };
        let mut buf = vec![0u8; len];
        let p = if len == 0 {
            std::ptr::null_mut()
        } else {
            buf.as_mut_ptr() as *mut c_char
        };
        let st = unsafe { (api.serialize_fmu_state)(c, ptr, p, len) };
        if self.check(i, Func::SerializeFMUstate, st, must)? && len == size {
            if self.blobs.len() >= MAX_BLOBS {
                let j = self.rng.below(self.blobs.len());
                self.blobs.swap_remove(j);
            }
            let shadow = self.insts[i].states[k].shadow;
            self.blobs.push(Blob {
                fmu: self.insts[i].fmu,
                bytes: buf,
                shadow,
            });
        }
        Ok(())
    }

    pub(super) fn deserialize(&mut self, i: usize) -> Res {
        let fmu = self.insts[i].fmu;
        let (c, api) = (self.insts[i].c, *self.api(i));
        let header = fmi2_blob_header();
        // The blob and what the FMU must answer: Some(shadow) = accept, None = refuse.
        let (bytes, accept) = if self.blobs.is_empty() || self.rng.chance(0.1) {
            let n = self.rng.pick(&[0, 1, 8, header, header + 40]);
            (
                (0..n)
                    .map(|_| self.rng.next_u64() as u8)
                    .collect::<Vec<_>>(),
                None,
            )
        } else {
            let b = &self.blobs[self.rng.below(self.blobs.len())];
            let mut bytes = b.bytes.clone();
            let own = b.fmu == fmu;
            let shadow = b.shadow;
            match self.rng.below(6) {
                0 | 1 => (bytes, own.then_some(shadow)),
                2 => {
                    bytes.truncate(self.rng.below(bytes.len()));
                    (bytes, None)
                }
                3 => {
                    bytes.extend_from_slice(&[0, 1, 2][..1 + self.rng.below(3)]);
                    (bytes, None)
                }
                4 => {
                    // A header bit: refused by the header's checks or its checksum.
                    let k = self.rng.below(header);
                    bytes[k] ^= 1 << self.rng.below(8);
                    (bytes, None)
                }
                _ => {
                    // A payload bit: the checksum refuses every one.
                    let k = header + self.rng.below(bytes.len() - header);
                    bytes[k] ^= 1 << self.rng.below(8);
                    (bytes, None)
                }
            }
        };
        let Some((target, mut slot)) = self.state_target(i, 0.3) else {
            return self.random_call(i, Func::FreeFMUstate);
        };
        let p = if bytes.is_empty() {
            std::ptr::null()
        } else {
            bytes.as_ptr() as *const c_char
        };
        let st = unsafe { (api.deserialize_fmu_state)(c, p, bytes.len(), &mut slot) };
        let must = if accept.is_some() {
            Must::Ok
        } else {
            Must::Error
        };
        // `check` fails a blob accepted where it must be refused (`must` is Error).
        let ok = self.check(i, Func::DeSerializeFMUstate, st, must)?;
        let shadow = accept.unwrap_or(self.insts[i].shadow);
        self.keep_state(i, Func::DeSerializeFMUstate, ok, target, slot, shadow)
    }
}
