//! FMU states that hold non-finite values, and forged ones, against the packed
//! `etqmpc.fmu` and `uuv_plant.fmu` (run `make fmu` first; `make test` does).
//!
//! FMI 2.0 §2.1.3: after an fmi2Error a master may restart from a state saved
//! earlier in a non-erroneous state. Such a state may legitimately hold NaN or
//! infinities (an input as set, the link's initial busy time), so it must
//! restore bit for bit; and a state that passes the blob's checksum but was
//! forged must be refused with fmi2Error, never abort or panic the host.

use controller::scenario::Scenario;
use fmi2::blob;
use fmi2::types::*;
use fmu_tests::cosim::{PLANT_IN, PLANT_STATE, THRUST, UUV};

mod common;
use common::controller_of;
use fmu_tests::{Fmu, Instance};

/// A NaN with a payload: the bits, not only NaN-ness, must come back.
const NAN: u64 = 0x7ff8_0000_0000_0bad;
const DT: f64 = 0.01;

/// A controller initialized on Case I's start; `configure` runs in
/// InitializationMode.
fn controller(name: &str, configure: impl Fn(&Instance)) -> Instance {
    controller_of(name, &Scenario::case(1).unwrap(), configure)
}

/// Steps ticks `k0..k0 + n` with finite inputs that move with `k` (UUV drifting
/// north); returns every thrust and counter, as bits.
fn drive(c: &Instance, k0: usize, n: usize) -> Vec<u64> {
    let s = Scenario::case(1).unwrap();
    let mut out = Vec::new();
    for k in k0..k0 + n {
        let mut x = s.uuv0;
        x[0] += 0.002 * k as f64;
        assert_eq!(c.set(&UUV, &x), Status::Ok);
        let st = c.step(k as f64 * DT, DT);
        assert_eq!(st, Status::Ok, "tick {k}: {:?}", c.take_log());
        out.extend(c.get(&THRUST).1.iter().map(|v| v.to_bits()));
        let counters = ["solves", "transmissions", "rejectedSamples"];
        out.extend(c.get_int(&counters).1.iter().map(|&v| v as u64));
    }
    out
}

/// A state saved while an input holds NaN (a lost sample, a
/// supported case) restores, in the same and in a fresh instance, with the
/// input's bits, and the run goes on as it would have.
#[test]
fn controller_state_with_a_nan_input_restores_bit_for_bit() {
    let c = controller("nan-state", |_| {});
    drive(&c, 0, 20);
    assert_eq!(c.set(&["uuv.x"], &[f64::from_bits(NAN)]), Status::Ok);
    assert_eq!(c.step(20.0 * DT, DT), Status::Warning);
    let saved = c.get_state();
    let first = drive(&c, 21, 30);
    assert_eq!(c.set_state(saved), Status::Ok, "{:?}", c.take_log());
    assert_eq!(c.get(&["uuv.x"]).1[0].to_bits(), NAN);
    assert_eq!(drive(&c, 21, 30), first);
    let fresh = Instance::new(Fmu::controller(), "nan-state-fresh");
    fresh.restore(&c.serialize(saved));
    assert_eq!(fresh.get(&["uuv.x"]).1[0].to_bits(), NAN);
    assert_eq!(drive(&fresh, 21, 30), first);
    c.free_state(saved);
}

/// With any link parameter set, a state saved right after
/// fmi2ExitInitializationMode (the link's channel busy until -inf) restores.
#[test]
fn controller_state_with_a_link_restores_right_after_initialization() {
    for (name, value) in [
        ("link.latency", 0.2),
        ("link.loss", 0.3),
        ("link.bandwidth", 2000.0),
    ] {
        let c = controller(name, |c| assert_eq!(c.set(&[name], &[value]), Status::Ok));
        let saved = c.get_state();
        let first = drive(&c, 0, 40);
        assert_eq!(c.set_state(saved), Status::Ok, "{name}: {:?}", c.take_log());
        assert_eq!(drive(&c, 0, 40), first, "{name}");
        let fresh = Instance::new(Fmu::controller(), "link-fresh");
        fresh.restore(&c.serialize(saved));
        assert_eq!(drive(&fresh, 0, 40), first, "{name}, fresh instance");
        c.free_state(saved);
    }
}

fn plant(name: &str) -> Instance {
    let p = Instance::new(Fmu::plant(), name);
    assert_eq!(p.setup(0.0), Status::Ok);
    assert_eq!(p.enter_init(), Status::Ok);
    assert_eq!(p.set(&["init.u", "init.psi"], &[0.4, 0.3]), Status::Ok);
    assert_eq!(p.exit_init(), Status::Ok);
    p
}

/// One plant step at tick `k` with finite inputs; the state after it, as bits.
fn plant_step(p: &Instance, k: usize) -> Vec<u64> {
    let u: Vec<f64> = (0..10).map(|i| 50.0 * ((k + i) as f64).sin()).collect();
    assert_eq!(p.set(&PLANT_IN, &u), Status::Ok);
    assert_eq!(p.step(k as f64 * DT, DT), Status::Ok, "{:?}", p.take_log());
    p.get(&PLANT_STATE).1.iter().map(|v| v.to_bits()).collect()
}

/// The §2.1.3 restart: a plant state saved with a NaN input
/// restores after the step that refused the NaN (fmi2Error, Terminated), and the
/// instance steps on with finite inputs exactly as a twin that never saw the NaN.
#[test]
fn plant_state_with_a_nan_input_restores_and_steps_on() {
    let (p, twin) = (plant("plant-nan"), plant("plant-twin"));
    for k in 0..5 {
        assert_eq!(plant_step(&p, k), plant_step(&twin, k));
    }
    assert_eq!(p.set(&["thrust[1]"], &[f64::from_bits(NAN)]), Status::Ok);
    let saved = p.get_state();
    assert_eq!(p.step(5.0 * DT, DT), Status::Error);
    assert_eq!(p.set_state(saved), Status::Ok, "{:?}", p.take_log());
    assert_eq!(p.get(&["thrust[1]"]).1[0].to_bits(), NAN);
    for k in 5..10 {
        assert_eq!(plant_step(&p, k), plant_step(&twin, k), "tick {k}");
    }
    let fresh = plant("plant-fresh");
    fresh.restore(&p.serialize(saved));
    assert_eq!(fresh.get(&["thrust[1]"]).1[0].to_bits(), NAN);
    let twin2 = plant("plant-twin2");
    for k in 0..5 {
        plant_step(&twin2, k);
    }
    assert_eq!(plant_step(&fresh, 5), plant_step(&twin2, 5));
    p.free_state(saved);
}

/// Every occurrence of the MessagePack map key `key` (at most 31 bytes) in
/// `payload` with the unsigned integer after it: (where the integer starts, its
/// encoded length, its value).
fn uints_after(payload: &[u8], key: &str) -> Vec<(usize, usize, u64)> {
    let mut pat = vec![0xa0 | key.len() as u8];
    pat.extend_from_slice(key.as_bytes());
    let starts = (0..payload.len() - pat.len()).filter(|&i| payload[i..].starts_with(&pat));
    starts
        .map(|i| {
            let at = i + pat.len();
            let be = |n: usize| {
                payload[at + 1..at + 1 + n]
                    .iter()
                    .fold(0u64, |v, &b| v << 8 | b as u64)
            };
            let (len, value) = match payload[at] {
                m @ 0x00..=0x7f => (1, m as u64),
                0xcc => (2, be(1)),
                0xcd => (3, be(2)),
                0xce => (5, be(4)),
                0xcf => (9, be(8)),
                m => panic!("`{key}` is followed by marker {m:#x}, not an unsigned integer"),
            };
            (at, len, value)
        })
        .collect()
}

/// `blob` with the integer at `at` (encoded in `len` bytes) replaced by `value`,
/// re-sealed with a valid checksum: a forged state, not a corrupted one.
fn forge(guid: &str, blob: &[u8], at: usize, len: usize, value: u64) -> Vec<u8> {
    let (header, payload) = blob::decode(guid, blob).unwrap();
    let mut p = payload[..at].to_vec();
    p.push(0xcf);
    p.extend_from_slice(&value.to_be_bytes());
    p.extend_from_slice(&payload[at + len..]);
    blob::encode(guid, header, &p)
}

/// `forged` passes fmi2DeSerializeFMUstate (its header is sound) and is refused
/// by fmi2SetFMUstate with a message naming `field`; the instance lives on and
/// takes `genuine` back.
fn assert_refused(c: &Instance, forged: &[u8], genuine: &[u8], field: &str, k: usize) {
    c.take_log();
    let (st, s) = c.deserialize(forged);
    assert_eq!(st, Status::Ok, "{:?}", c.take_log());
    let s = s.unwrap();
    assert_eq!(c.set_state(s), Status::Error, "{field}");
    let log = c.take_log();
    assert!(
        log.iter()
            .any(|l| l.status == Status::Error && l.message.contains(field)),
        "{field}: {log:?}"
    );
    c.free_state(s);
    c.restore(genuine);
    drive(c, k, 3);
}

/// A forged link state with a valid checksum is refused with
/// fmi2Error naming the field, and the host process survives (a ring capacity
/// of 1e10 aborted it in `reserve_exact`, 1e18 panicked; ticks 0 wrapped a
/// subtraction and panicked in fmi2DoStep).
#[test]
fn a_forged_link_state_with_a_valid_checksum_is_refused() {
    let c = controller("forged", |c| {
        assert_eq!(c.set(&["link.latency"], &[0.2]), Status::Ok)
    });
    let guid = c.fmu.guid.clone();
    // Right after initialization: an empty thrust ring of 0.2 s + 1 s margin.
    let s0 = c.get_state();
    let at_init = c.serialize(s0);
    c.free_state(s0);
    let payload = blob::decode(&guid, &at_init).unwrap().1;
    let rings = uints_after(payload, "capacity");
    // The link's ring (0.2 s latency + 1 s margin at 0.01 s ticks), the only one.
    let [(at, len, capacity)] = rings[..] else {
        panic!("{rings:?}")
    };
    assert!((100..200).contains(&capacity), "{capacity}");
    for forged in [10_000_000_000, 1_000_000_000_000_000_000] {
        let bad = forge(&guid, &at_init, at, len, forged);
        assert_refused(&c, &bad, &at_init, "snapshot.link.capacity", 0);
    }
    // After 5 ticks: 5 thrusts in the ring, and `ticks` 5 twice (the controller's
    // count, then the link's: `Saved` is data, controller, link).
    let c = controller("forged-ticks", |c| {
        assert_eq!(c.set(&["link.latency"], &[0.2]), Status::Ok)
    });
    drive(&c, 0, 5);
    let s5 = c.get_state();
    let at5 = c.serialize(s5);
    c.free_state(s5);
    let ticks = uints_after(blob::decode(&guid, &at5).unwrap().1, "ticks");
    let [(data_at, data_len, 5), (link_at, link_len, 5)] = ticks[..] else {
        panic!("{ticks:?}")
    };
    let bad = forge(&guid, &at5, link_at, link_len, 0);
    assert_refused(&c, &bad, &at5, "snapshot.link.ticks", 5);
    // The controller's count too, so that the link's own check must catch it.
    let both = forge(&guid, &bad, data_at, data_len, 0);
    assert_refused(&c, &both, &at5, "snapshot.link.ticks", 5);
}

/// The FMU's tick count, from which every tick's time `j * Ts` follows, must be
/// its controller's: a forged one (4 or 2^60 where 5 ran) is refused naming
/// `ticks` (2^60 was refused only by a bound of its own before, 4 not at all).
#[test]
fn a_forged_tick_count_is_refused() {
    let c = controller("forged-count", |_| {});
    let guid = c.fmu.guid.clone();
    drive(&c, 0, 5);
    let s5 = c.get_state();
    let at5 = c.serialize(s5);
    c.free_state(s5);
    // Without a link the FMU's count is the only `ticks` (the controller's is `tick`).
    let ticks = uints_after(blob::decode(&guid, &at5).unwrap().1, "ticks");
    let [(at, len, 5)] = ticks[..] else {
        panic!("{ticks:?}")
    };
    for forged in [4, 1 << 60] {
        let bad = forge(&guid, &at5, at, len, forged);
        assert_refused(&c, &bad, &at5, "invalid `ticks`", 5);
    }
}
