//! One host loop's view of the link: what the scenario runner and the controller
//! FMU both do each tick when the controller sits behind a [`Link`].
//!
//! The true state is sampled into the link at tick k; the newest state it
//! delivers is rolled forward over its age on the nominal model under the thrusts
//! applied since it was sampled ([`roll_forward`], with `compensate_latency`),
//! and a tick with nothing delivered is a lost sample (a non-finite state, which
//! the controller's measurement guard treats as lost). The thrusts are kept in a
//! ring of fixed capacity: the oldest age a delivered state can have is the
//! latency plus the channel time of two keyframes (one on the channel, one
//! pending), so the ring never needs to grow and the loop does not allocate.

use super::{roll_forward, Link, LinkSettings, LinkStats};
use crate::error::{self, ConfigError};
use crate::feedback::{DockState, FeedbackSettings};
use crate::model::{State, Uuv};
use crate::quantizer::CHANNELS;
use crate::thrusters::Thrust;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Extra seconds of thrust history beyond the worst-case age (rounding, margin).
const HISTORY_MARGIN_S: f64 = 1.0;

/// Most ticks a restored sensor may have run (2.8 million years at 100 Hz): up to
/// 2^53 a tick count converts to f64 exactly (tick time `ticks dt`), and no counter
/// of a link that passed [`LinkedSensor::restore`]'s checks can reach u64 overflow.
pub const MAX_TICKS: u64 = 1 << 53;

/// The link plus the thrust history its latency compensation needs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinkedSensor {
    link: Link,
    dt: f64,
    capacity: usize,
    /// Thrust applied over each of the last ticks, oldest first.
    history: VecDeque<Thrust>,
    /// Ticks recorded so far: `history.back()` is the thrust of tick `ticks - 1`.
    ticks: u64,
}

impl LinkedSensor {
    /// A link with `settings` whose sensor side quantizes per `sensor`, for a loop
    /// of period `dt`.
    pub fn new(
        settings: LinkSettings,
        sensor: &FeedbackSettings,
        dt: f64,
    ) -> Result<Self, ConfigError> {
        let link = Link::new(settings, sensor)?;
        let s = link.settings();
        let channel_time = if s.bandwidth > 0.0 {
            2.0 * link.max_message_bits() as f64 / s.bandwidth
        } else {
            0.0
        };
        let capacity = ((s.latency + channel_time + HISTORY_MARGIN_S) / dt).ceil() as usize + 1;
        let mut sensor = Self {
            link,
            dt,
            capacity,
            history: VecDeque::new(),
            ticks: 0,
        };
        sensor.reserve();
        Ok(sensor)
    }

    /// Establish the fixed capacities (at construction and on restore).
    fn reserve(&mut self) {
        self.history
            .reserve_exact(self.capacity.saturating_sub(self.history.len()));
        self.link.reserve(self.capacity);
    }

    pub fn stats(&self) -> &LinkStats {
        self.link.stats()
    }

    /// Ticks recorded so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Take over the run-time memory of `saved`, a deserialized copy of a sensor
    /// built like this one (same link settings, sensor quantizer and period, so the
    /// same ring). Refuses, changing nothing, a copy built otherwise or whose memory
    /// no run of this loop produces: its sizes would outgrow the buffers reserved
    /// here (a forged `capacity` would size the ring) or its arithmetic wrap (a
    /// `ticks` below the history's length). The error names the field.
    pub fn restore(&mut self, saved: LinkedSensor) -> Result<(), ConfigError> {
        saved
            .check_restorable(self)
            .map_err(|e| e.within("snapshot.link"))?;
        *self = saved;
        self.reserve();
        Ok(())
    }

    fn check_restorable(&self, fresh: &LinkedSensor) -> Result<(), ConfigError> {
        self.check_built_like(fresh)?;
        self.check_counters()?;
        // Its counters bounded by the link's samples, checked above.
        fresh
            .link
            .quantizer
            .check_restorable(&self.link.quantizer, self.link.stats.samples)
            .map_err(|e| e.within("quantizer"))
    }

    fn check_built_like(&self, fresh: &LinkedSensor) -> Result<(), ConfigError> {
        if self.dt.to_bits() != fresh.dt.to_bits() {
            return Err(ConfigError::new(
                "dt",
                format!("is {} s, this link's period is {} s", self.dt, fresh.dt),
            ));
        }
        if self.capacity != fresh.capacity {
            return Err(ConfigError::new(
                "capacity",
                format!(
                    "is {} ticks of thrust history, this link keeps {}",
                    self.capacity, fresh.capacity
                ),
            ));
        }
        let (l, f) = (&self.link, &fresh.link);
        if l.settings != f.settings {
            return Err(ConfigError::new(
                "settings",
                "link settings differ from this link's",
            ));
        }
        // The quantizer itself is checked with its memory (`check_restorable`).
        if l.feedback != f.feedback || l.bits != f.bits {
            return Err(ConfigError::new(
                "quantizer",
                "the sensor's quantizer differs from this link's",
            ));
        }
        Ok(())
    }

    /// Sizes and counters against what the loop does: each tick records one thrust,
    /// sends at most one sample and receives once; each sample starts a message or
    /// joins the pending one; each message sent is lost, delivered or in flight,
    /// for at most the latency plus the channel time the ring covers. With
    /// `ticks <= MAX_TICKS` every counter is then far from u64 overflow.
    fn check_counters(&self) -> Result<(), ConfigError> {
        let n = self.history.len();
        if n > self.capacity {
            return Err(ConfigError::new(
                "history",
                format!("holds {n} thrusts, more than the ring's {}", self.capacity),
            ));
        }
        if !(n as u64..=MAX_TICKS).contains(&self.ticks) {
            return Err(ConfigError::new(
                "ticks",
                format!(
                    "is {}, must be in [{n} (the thrusts in the history), 2^53]",
                    self.ticks
                ),
            ));
        }
        let link = &self.link;
        let s = &link.stats;
        let sum = |xs: [u64; 3]| xs.iter().try_fold(0u64, |a, &x| a.checked_add(x));
        let ch = CHANNELS as u64;
        let in_flight = link.in_flight.len();
        let rules = [
            ("stats.samples", s.samples <= self.ticks),
            (
                "stats.messages_sent",
                sum([
                    s.messages_sent,
                    s.samples_merged,
                    link.pending.is_some() as u64,
                ]) == Some(s.samples),
            ),
            ("in_flight", in_flight <= self.capacity),
            (
                "stats.messages_delivered",
                sum([s.messages_lost, s.messages_delivered, in_flight as u64])
                    == Some(s.messages_sent),
            ),
            (
                "stats.ticks_without_sample",
                s.ticks_without_sample <= self.ticks,
            ),
            (
                "stats.channel_updates",
                s.channel_updates <= s.messages_sent.saturating_mul(ch),
            ),
            (
                "stats.bits_sent",
                s.bits_sent <= s.messages_sent.saturating_mul(link.max_message_bits()),
            ),
        ];
        error::first_broken(
            rules,
            &format!(
                "does not fit the link's other counters after {} ticks",
                self.ticks
            ),
        )
    }

    /// The next tick (number [`Self::record`] has been called so far, time
    /// `ticks dt`): sample the true state `x` (with the dock state and reference of
    /// that instant) and return what the controller gets: the newest delivered
    /// state, rolled forward on `nominal` when compensating, or a non-finite state
    /// if nothing arrived. A non-finite `x` is not sent. Call [`Self::record`] with
    /// the tick's thrust before the next tick.
    pub fn sample(&mut self, x: &State, dock: &DockState, x_d: &State, nominal: &Uuv) -> State {
        let t = self.ticks as f64 * self.dt;
        // A sensor with a non-finite reading has nothing to send this tick.
        if x.iter().all(|v| v.is_finite()) {
            self.link.send(t, x, dock, x_d);
        }
        match self.link.receive(t) {
            None => State::from_element(f64::NAN),
            Some(d) if self.link.settings().compensate_latency => {
                let k_sample = (d.t_sample / self.dt).round() as u64;
                self.roll_forward(&d.x, k_sample, nominal)
            }
            Some(d) => d.x,
        }
    }

    /// The thrust applied over the tick just sampled.
    pub fn record(&mut self, thrust: &Thrust) {
        if self.history.len() == self.capacity {
            self.history.pop_front();
        }
        self.history.push_back(*thrust);
        self.ticks += 1;
    }

    /// `x`, sampled at tick `k_sample`, rolled forward to the current tick. A sample
    /// older than the ring starts from the oldest thrust kept (cannot happen with
    /// the capacity chosen in `new`).
    fn roll_forward(&self, x: &State, k_sample: u64, nominal: &Uuv) -> State {
        let first = self.ticks - self.history.len() as u64;
        let from = (k_sample.clamp(first, self.ticks) - first) as usize;
        roll_forward(nominal, x, self.history.range(from..), self.dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{roll_forward, LossModel};
    use crate::thrusters::Wrench;

    fn settings(latency: f64, bandwidth: f64) -> LinkSettings {
        LinkSettings {
            latency,
            bandwidth,
            loss: LossModel::Independent { p: 0.2 },
            seed: 5,
            ..Default::default()
        }
    }

    #[test]
    fn ring_rolls_forward_like_the_full_log() {
        // Against a roll-forward over the whole thrust log, bit for bit: the ring
        // holds every thrust a delivered sample can need (latency 0.5 s and a
        // 2000 bit/s channel that merges and queues).
        let nominal = Uuv::default();
        let dt = 0.01;
        let fb = FeedbackSettings::default();
        let mut sensor = LinkedSensor::new(settings(0.5, 2000.0), &fb, dt).unwrap();
        let mut link = Link::new(settings(0.5, 2000.0), &fb).unwrap();
        let mut log: Vec<Thrust> = Vec::new();
        let mut x = State::zeros();
        for k in 0..3000u64 {
            let t = k as f64 * dt;
            let u = Thrust::from_fn(|i, _| 100.0 * ((k as f64 * 0.01 + i as f64).sin()));
            let got = sensor.sample(&x, &DockState::default(), &State::zeros(), &nominal);
            link.send(t, &x, &DockState::default(), &State::zeros());
            let want = match link.receive(t) {
                None => State::from_element(f64::NAN),
                Some(d) => {
                    let ks = (d.t_sample / dt).round() as usize;
                    roll_forward(&nominal, &d.x, &log[ks.min(k as usize)..], dt)
                }
            };
            assert!(
                got == want || (got[0].is_nan() && want[0].is_nan()),
                "tick {k}: {got:?} vs {want:?}"
            );
            sensor.record(&u);
            log.push(u);
            x = nominal.rk4(&x, &u, &Wrench::zeros(), dt);
        }
        assert!(sensor.stats().max_age > 0.5);
        assert_eq!(sensor.history.len(), sensor.capacity);
    }

    #[test]
    fn a_saved_sensor_continues_identically() {
        let nominal = Uuv::default();
        let fb = FeedbackSettings::default();
        let mut a = LinkedSensor::new(settings(0.2, 0.0), &fb, 0.01).unwrap();
        let drive = |s: &mut LinkedSensor, ks: std::ops::Range<u64>| -> Vec<State> {
            ks.map(|k| {
                let x = State::from_element(0.01 * k as f64);
                let y = s.sample(&x, &DockState::default(), &State::zeros(), &nominal);
                s.record(&Thrust::from_element(10.0));
                y
            })
            .collect()
        };
        drive(&mut a, 0..100);
        let json = serde_json::to_string(&a).unwrap();
        let mut b = LinkedSensor::new(settings(0.2, 0.0), &fb, 0.01).unwrap();
        b.restore(serde_json::from_str(&json).unwrap()).unwrap();
        let (ya, yb) = (drive(&mut a, 100..300), drive(&mut b, 100..300));
        for (p, q) in ya.iter().zip(&yb) {
            assert!(p == q || (p[0].is_nan() && q[0].is_nan()));
        }
    }

    /// A saved sensor whose sizes or counters do not fit the
    /// instance's link (a forged capacity would size the ring: 1e10 aborts the
    /// process; ticks below the history's length wrapped and then panicked in
    /// `clamp`) is refused with the field named, and the sensor is unchanged.
    #[test]
    fn a_saved_sensor_that_does_not_fit_is_refused() {
        let nominal = Uuv::default();
        let fb = FeedbackSettings::default();
        let mut a = LinkedSensor::new(settings(0.2, 2000.0), &fb, 0.01).unwrap();
        for k in 0..50 {
            let x = State::from_element(0.01 * k as f64);
            a.sample(&x, &DockState::default(), &State::zeros(), &nominal);
            a.record(&Thrust::from_element(10.0));
        }
        type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);
        let good = serde_json::to_value(&a).unwrap();
        let forged = |edit: Edit| {
            let mut v = good.clone();
            edit(&mut v);
            serde_json::from_value::<LinkedSensor>(v).unwrap()
        };
        let cases: [(&str, Edit); 9] = [
            ("snapshot.link.capacity", &|v| {
                v["capacity"] = 10_000_000_000u64.into()
            }),
            ("snapshot.link.capacity", &|v| {
                v["capacity"] = 1_000_000_000_000_000_000u64.into()
            }),
            ("snapshot.link.ticks", &|v| v["ticks"] = 0.into()),
            ("snapshot.link.ticks", &|v| v["ticks"] = u64::MAX.into()),
            ("snapshot.link.dt", &|v| v["dt"] = 0.0.into()),
            ("snapshot.link.settings", &|v| {
                v["link"]["settings"]["latency"] = 0.3.into()
            }),
            ("snapshot.link.stats.samples", &|v| {
                v["link"]["stats"]["samples"] = u64::MAX.into()
            }),
            ("snapshot.link.quantizer.channels[0].value", &|v| {
                v["link"]["quantizer"]["channels"][0]["value"] = 0.123.into()
            }),
            ("snapshot.link.in_flight", &|v| {
                let m = v["link"]["in_flight"][0].clone();
                v["link"]["in_flight"] = vec![m; 1000].into();
            }),
        ];
        let mut b = LinkedSensor::new(settings(0.2, 2000.0), &fb, 0.01).unwrap();
        let before = serde_json::to_value(&b).unwrap();
        for (field, edit) in cases {
            let err = b.restore(forged(edit)).unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert_eq!(serde_json::to_value(&b).unwrap(), before, "{field}");
        }
        b.restore(forged(&|_| {})).unwrap();
        assert_eq!(b.ticks(), 50);
        // Built from other settings: refused whatever it holds.
        let mut c = LinkedSensor::new(settings(0.5, 2000.0), &fb, 0.01).unwrap();
        assert_eq!(
            c.restore(a.clone()).unwrap_err().field,
            "snapshot.link.capacity"
        );
    }

    /// The other side of the checks above: every state a run passes through is
    /// accepted (lossy, late and bandwidth-limited links, quantized or exact
    /// feedback, with non-finite sensor readings among the samples).
    #[test]
    fn every_state_of_a_run_passes_the_restore_checks() {
        let nominal = Uuv::default();
        let exact = FeedbackSettings {
            quantize: false,
            ..Default::default()
        };
        for (fb, latency, bandwidth) in [
            (FeedbackSettings::default(), 0.5, 2000.0),
            (FeedbackSettings::default(), 0.0, 0.0),
            (exact, 0.2, 5400.0),
        ] {
            let mut s = LinkedSensor::new(settings(latency, bandwidth), &fb, 0.01).unwrap();
            let fresh = s.clone();
            for k in 0..1500u64 {
                let mut x = State::from_element((k as f64 * 0.01).sin());
                if k % 97 == 0 {
                    x[2] = f64::NAN;
                }
                s.sample(&x, &DockState::default(), &State::zeros(), &nominal);
                s.record(&Thrust::from_element(10.0));
                let checked = s.check_restorable(&fresh);
                assert!(checked.is_ok(), "tick {k}: {checked:?}");
            }
        }
    }
}
