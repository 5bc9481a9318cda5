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
use crate::error::ConfigError;
use crate::feedback::{DockState, FeedbackSettings};
use crate::model::{State, Uuv};
use crate::thrusters::Thrust;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Extra seconds of thrust history beyond the worst-case age (rounding, margin).
const HISTORY_MARGIN_S: f64 = 1.0;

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

    /// Re-establish the fixed capacities (after deserializing a saved state).
    pub fn reserve(&mut self) {
        self.history
            .reserve_exact(self.capacity.saturating_sub(self.history.len()));
        self.link.reserve(self.capacity);
    }

    pub fn stats(&self) -> &LinkStats {
        self.link.stats()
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
        let mut b: LinkedSensor = serde_json::from_str(&json).unwrap();
        b.reserve();
        let (ya, yb) = (drive(&mut a, 100..300), drive(&mut b, 100..300));
        for (p, q) in ya.iter().zip(&yb) {
            assert!(p == q || (p[0].is_nan() && q[0].is_nan()));
        }
    }
}
