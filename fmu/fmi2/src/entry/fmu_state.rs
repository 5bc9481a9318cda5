//! The six FMU-state functions (get, set, free, and the serialized form's
//! size, serialize, deserialize). An `fmi2FMUstate` points at the serialized
//! blob itself, so both pairs share one validated format ([`crate::blob`]).
//!
//! # Safety
//! As [`super`]: the FMI 2.0 contract of each C counterpart.

#![allow(clippy::missing_safety_doc)]

use crate::blob::{self, Header};
use crate::instance::{guarded, slice, slice_mut};
use crate::model::Model;
use crate::state::Func;
use crate::types::*;

const SAVED_MAGIC: u64 = 0x4554_514d_5043_5354; // "ETQMPCST"

/// What an `fmi2FMUstate` points at: the serialized form itself, so that
/// get/set and serialize/deserialize share one validated format.
struct Saved {
    magic: u64,
    blob: Vec<u8>,
}

unsafe fn saved<'a>(p: fmi2FMUstate) -> Result<&'a mut Saved, String> {
    let s = p as *mut Saved;
    if s.is_null() {
        return Err("FMUstate is NULL".into());
    }
    // SAFETY: the host passes back a pointer we created; the magic rejects others
    // that happen to be readable.
    let s = unsafe { &mut *s };
    if s.magic != SAVED_MAGIC {
        return Err("FMUstate was not created by this FMU".into());
    }
    Ok(s)
}

unsafe fn store(out: *mut fmi2FMUstate, blob: Vec<u8>) -> Result<(), String> {
    if out.is_null() {
        return Err("FMUstate* is NULL".into());
    }
    // SAFETY: non-null out pointer from the host.
    let slot = unsafe { &mut *out };
    if !slot.is_null() {
        // The standard lets the host pass a previous state to be overwritten.
        let s = unsafe { saved(*slot) }?;
        s.blob = blob;
    } else {
        let b = Box::new(Saved {
            magic: SAVED_MAGIC,
            blob,
        });
        *slot = Box::into_raw(b) as fmi2FMUstate;
    }
    Ok(())
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, out: *mut fmi2FMUstate) -> Status {
    unsafe {
        guarded::<M>(c, Func::GetFMUstate, |inst| {
            let payload = inst.model.save_state()?;
            let header = Header {
                state: inst.state,
                time: inst.time,
            };
            store(out, blob::encode(&inst.guid, header, &payload))?;
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> Status {
    unsafe {
        guarded::<M>(c, Func::SetFMUstate, |inst| {
            let s = saved(state)?;
            let (header, payload) = blob::decode(&inst.guid, &s.blob)?;
            inst.model.load_state(payload)?;
            inst.time = header.time;
            inst.state = header.state;
            inst.stopped_by = None;
            inst.dirty = true;
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    unsafe {
        guarded::<M>(c, Func::FreeFMUstate, |_| {
            if state.is_null() {
                return Err("FMUstate* is NULL".into());
            }
            if (*state).is_null() {
                return Ok(Status::Ok);
            }
            let s = saved(*state)?;
            s.magic = 0;
            drop(Box::from_raw(s as *mut Saved));
            *state = std::ptr::null_mut();
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::SerializedFMUstateSize, |_| {
            let s = saved(state)?;
            if size.is_null() {
                return Err("size* is NULL".into());
            }
            *size = s.blob.len();
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::SerializeFMUstate, |_| {
            let s = saved(state)?;
            if size != s.blob.len() {
                return Err(format!(
                    "size is {size}, fmi2SerializedFMUstateSize said {}",
                    s.blob.len()
                ));
            }
            let out = slice_mut(bytes as *mut u8, size, "serializedState[]")?;
            out.copy_from_slice(&s.blob);
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    out: *mut fmi2FMUstate,
) -> Status {
    unsafe {
        guarded::<M>(c, Func::DeSerializeFMUstate, |inst| {
            let b = slice(bytes as *const u8, size, "serializedState[]")?;
            blob::decode(&inst.guid, b)?;
            store(out, b.to_vec())?;
            Ok(Status::Ok)
        })
    }
}
