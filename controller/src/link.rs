//! The acoustic link between the UUV's sensors and the controller (issue #7), for
//! the scenario runner and the controller FMU (both through [`LinkedSensor`]).
//!
//! **Encoder (sensor side).** Every tick the sensor samples the state; the sensor
//! side runs the quantizer of SPEC §7 (same settings and frame as the controller's
//! feedback) and forms a message of the channels whose quantized level changed:
//! `header_bits` (sequence number and channel mask) plus the quantizer's bits for each
//! changed channel (its level index, sign and half-level bit). Every
//! `keyframe_interval`-th message carries all eight channels, so a channel whose
//! update was lost is refreshed even if it stops changing. A message is sent every
//! tick even when nothing changed (a header-only heartbeat: the receiver can then
//! tell "no change" from "lost"). With exact feedback each message carries all eight
//! channels as 64-bit floats.
//!
//! **Channel.** A serial channel of `bandwidth` bit/s (0: unlimited): a message of
//! `b` bits occupies it for `b / bandwidth` s. While it is busy, new samples are
//! merged into one pending message (newest level per channel, newest timestamp;
//! the union of the changed channels is sent), which starts as soon as the channel
//! frees: bandwidth delays and merges updates but never discards them. Each message
//! is lost as a whole, independently (Bernoulli `p`) or by a Gilbert-Elliott chain
//! stepped once per message (good/bad states with transition probabilities and a
//! loss probability per state); a message that is not lost arrives `latency` s
//! after its transmission ends.
//!
//! **Receiver (controller side).** At each tick the receiver applies every message
//! that has arrived, in order, to its copy of the channel levels, and hands the
//! controller the newest state (reconstructed from the frame with the dock state and
//! reference of the newest message's sampling time). A tick at which nothing
//! arrives is a lost sample: the controller holds (or dead-reckons, see `faults`).
//! A delivered state is `age` old (arrival tick minus sampling time, which the
//! message's sequence number gives); with `compensate_latency` the controller side
//! rolls it forward over that age on the nominal model under the thrusts it applied
//! meanwhile ([`roll_forward`]), the usual remedy for a known transport delay;
//! without it the controller acts on the stale state as if it were current.
//!
//! Randomness is explicit: xoshiro256** seeded through splitmix64 from `seed`, so a
//! run is deterministic per seed.

use crate::error::{self, ConfigError};
use crate::feedback::{from_dock_frame, to_dock_frame, DockState, FeedbackSettings, QuantFrame};
use crate::frames::{state_difference, wrap_angle};
use crate::model::{State, Uuv, PSI};
use crate::quantizer::{Quantizer, CHANNELS};
use crate::thrusters::{Thrust, Wrench};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

mod sensor;
pub use sensor::{LinkedSensor, MAX_TICKS};

/// splitmix64 (Steele, Lea, Flood 2014): expands a seed into generator state.
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256** 1.0 (Blackman, Vigna 2018): small, fast, statistically solid; not
/// cryptographic. All randomness of the link comes from one instance.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        Self {
            s: std::array::from_fn(|_| splitmix64(&mut sm)),
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// True with probability `p`.
    pub fn bernoulli(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }
}

/// How messages are lost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum LossModel {
    /// No loss (default).
    #[default]
    None,
    /// Each message lost independently with probability `p` in [0, 1].
    Independent { p: f64 },
    /// Gilbert-Elliott: a two-state Markov chain stepped once per message.
    GilbertElliott {
        /// P(good -> bad) per message, in [0, 1].
        p_good_to_bad: f64,
        /// P(bad -> good) per message, in [0, 1] (mean burst 1/p_bad_to_good messages).
        p_bad_to_good: f64,
        /// Loss probability in the good state, in [0, 1].
        loss_good: f64,
        /// Loss probability in the bad state, in [0, 1].
        loss_bad: f64,
    },
}

impl LossModel {
    pub fn validate(&self) -> Result<(), ConfigError> {
        match *self {
            LossModel::None => Ok(()),
            LossModel::Independent { p } => error::in_range("p", p, 0.0, 1.0),
            LossModel::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                error::in_range("p_good_to_bad", p_good_to_bad, 0.0, 1.0)?;
                error::in_range("p_bad_to_good", p_bad_to_good, 0.0, 1.0)?;
                error::in_range("loss_good", loss_good, 0.0, 1.0)?;
                error::in_range("loss_bad", loss_bad, 0.0, 1.0)
            }
        }
    }

    /// Long-run fraction of messages lost.
    pub fn mean_loss(&self) -> f64 {
        match *self {
            LossModel::None => 0.0,
            LossModel::Independent { p } => p,
            LossModel::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                let total = p_good_to_bad + p_bad_to_good;
                if total == 0.0 {
                    return loss_good;
                }
                let bad = p_good_to_bad / total;
                (1.0 - bad) * loss_good + bad * loss_bad
            }
        }
    }

    /// Gilbert-Elliott with loss only in the bad state (the classic Gilbert
    /// model), mean loss `mean` and mean burst length `burst` messages. At the
    /// largest mean a burst allows, `burst / (1 + burst)`, `P(good -> bad)` is 1
    /// exactly; rounding can put it an ulp above (0.9 with bursts of 9: 1 + 2e-16),
    /// which `validate` would reject, so it is capped at 1.
    pub fn bursty(mean: f64, burst: f64) -> Self {
        let p_bad_to_good = 1.0 / burst;
        LossModel::GilbertElliott {
            p_good_to_bad: (p_bad_to_good * mean / (1.0 - mean)).min(1.0),
            p_bad_to_good,
            loss_good: 0.0,
            loss_bad: 1.0,
        }
    }
}

/// Settings of the acoustic link (default: the ideal link — no loss, no latency,
/// unlimited bandwidth — which leaves a run exactly as without a link).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkSettings {
    /// Seed of the link's random generator (default 1).
    pub seed: u64,
    /// Loss model (default none).
    pub loss: LossModel,
    /// Delay from the end of a message's transmission to its arrival, s (default 0), in [0, 10].
    pub latency: f64,
    /// Channel capacity, bit/s (default 0: unlimited); otherwise in [1, 1e9].
    pub bandwidth: f64,
    /// Bits of every message beyond its channel updates: sequence number and the
    /// 8-bit channel mask (default 16), in [0, 1024].
    pub header_bits: u32,
    /// Every this many messages one carries all channels (default 100; 0: never), in [0, 1000000].
    pub keyframe_interval: u64,
    /// Roll each delivered state forward over its age (default true).
    pub compensate_latency: bool,
}

impl Default for LinkSettings {
    fn default() -> Self {
        Self {
            seed: 1,
            loss: LossModel::None,
            latency: 0.0,
            bandwidth: 0.0,
            header_bits: 16,
            keyframe_interval: 100,
            compensate_latency: true,
        }
    }
}

impl LinkSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.loss.validate().map_err(|e| e.within("loss"))?;
        error::in_range("latency", self.latency, 0.0, 10.0)?;
        if self.bandwidth != 0.0 {
            error::in_range("bandwidth", self.bandwidth, 1.0, 1e9).map_err(|e| {
                ConfigError::new(e.field, format!("{} (or 0 for unlimited)", e.message))
            })?;
        }
        error::int_in_range("header_bits", self.header_bits as usize, 0, 1024)?;
        error::int_in_range(
            "keyframe_interval",
            self.keyframe_interval as usize,
            0,
            1_000_000,
        )
    }

    /// No loss, no latency, unlimited bandwidth.
    pub fn is_ideal(&self) -> bool {
        self.loss.mean_loss() == 0.0 && self.latency == 0.0 && self.bandwidth == 0.0
    }
}

/// Counters of a link since construction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkStats {
    /// Sensor samples offered.
    pub samples: u64,
    /// Messages put on the channel.
    pub messages_sent: u64,
    /// Messages lost.
    pub messages_lost: u64,
    /// Messages that arrived.
    pub messages_delivered: u64,
    /// Samples merged into a pending message while the channel was busy.
    pub samples_merged: u64,
    /// Channel updates carried by the messages sent.
    pub channel_updates: u64,
    /// Bits put on the channel (lost messages included).
    pub bits_sent: u64,
    /// Largest and summed age (arrival minus sampling time) of delivered messages, s.
    pub max_age: f64,
    pub total_age: f64,
    /// Controller ticks at which nothing arrived.
    pub ticks_without_sample: u64,
}

impl LinkStats {
    pub fn mean_age(&self) -> f64 {
        if self.messages_delivered == 0 {
            0.0
        } else {
            self.total_age / self.messages_delivered as f64
        }
    }
}

/// What the receiver hands the controller at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delivered {
    /// The newest state known (quantized unless the feedback is exact).
    pub x: State,
    /// When it was sampled.
    pub t_sample: f64,
}

/// Roll `x` forward on the nominal model, one tick of `dt` per thrust (latency
/// compensation: the thrusts applied since `x` was sampled).
pub fn roll_forward<'a>(
    model: &Uuv,
    x: &State,
    thrusts: impl IntoIterator<Item = &'a Thrust>,
    dt: f64,
) -> State {
    thrusts
        .into_iter()
        .fold(*x, |x, u| model.rk4(&x, u, &Wrench::zeros(), dt))
}

/// One message: the changed channels' values in the quantizer's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Message {
    t_sample: f64,
    mask: u8,
    values: [f64; CHANNELS],
    dock: DockState,
    x_d: State,
}

/// Encoder, channel and receiver (see the module documentation).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Link {
    settings: LinkSettings,
    feedback: FeedbackSettings,
    quantizer: Quantizer,
    bits: [u32; CHANNELS],
    rng: Rng,
    bad_state: bool,
    busy_until: f64,
    pending: Option<Message>,
    in_flight: VecDeque<(f64, Message)>,
    received: [f64; CHANNELS],
    stats: LinkStats,
}

/// Arrival times within this of a tick count as at the tick (rounding of k dt).
const TIME_EPS: f64 = 1e-9;

impl Link {
    /// `feedback` gives the quantizer, its frame and whether to quantize at all.
    pub fn new(settings: LinkSettings, feedback: &FeedbackSettings) -> Result<Self, ConfigError> {
        settings.validate()?;
        let quantizer = Quantizer::new(feedback.quantizer.clone())?;
        let bits = if feedback.quantize {
            quantizer.bits_per_update()
        } else {
            [64; CHANNELS]
        };
        Ok(Self {
            rng: Rng::new(settings.seed),
            settings,
            feedback: feedback.clone(),
            quantizer,
            bits,
            bad_state: false,
            busy_until: f64::NEG_INFINITY,
            pending: None,
            in_flight: VecDeque::new(),
            received: [0.0; CHANNELS],
            stats: LinkStats::default(),
        })
    }

    pub fn settings(&self) -> &LinkSettings {
        &self.settings
    }

    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// Room for `messages` in flight, so that the steady state does not allocate.
    pub fn reserve(&mut self, messages: usize) {
        self.in_flight
            .reserve(messages.saturating_sub(self.in_flight.len()));
    }

    /// Bits of the largest message (a keyframe: every channel).
    pub fn max_message_bits(&self) -> u64 {
        self.message_bits(0xff)
    }

    /// Bits of the message carrying the channels in `mask`.
    fn message_bits(&self, mask: u8) -> u64 {
        let payload: u64 = (0..CHANNELS)
            .filter(|k| mask & (1 << k) != 0)
            .map(|k| self.bits[k] as u64)
            .sum();
        self.settings.header_bits as u64 + payload
    }

    /// The sensor samples `x` at `t` (dock state and reference at `t` alongside).
    pub fn send(&mut self, t: f64, x: &State, dock: &DockState, x_d: &State) {
        self.stats.samples += 1;
        self.pump(t);
        let (mask, values) = self.encode(x, dock, x_d);
        let keyframe = self.settings.keyframe_interval > 0
            && self.stats.samples % self.settings.keyframe_interval == 0;
        let mask = if keyframe { 0xff } else { mask };
        match &mut self.pending {
            Some(p) => {
                self.stats.samples_merged += 1;
                p.mask |= mask;
                p.values = values;
                p.t_sample = t;
                p.dock = *dock;
                p.x_d = *x_d;
            }
            None => {
                self.pending = Some(Message {
                    t_sample: t,
                    mask,
                    values,
                    dock: *dock,
                    x_d: *x_d,
                })
            }
        }
        self.pump(t);
    }

    /// Channel mask of the changed channels and the encoder's current values.
    fn encode(&mut self, x: &State, dock: &DockState, x_d: &State) -> (u8, [f64; CHANNELS]) {
        if !self.feedback.quantize {
            // A non-finite channel is not sent (the sensor has nothing to send).
            let mask = (0..CHANNELS)
                .filter(|&k| x[k].is_finite())
                .fold(0u8, |m, k| m | (1 << k));
            let values = std::array::from_fn(|k| x[k]);
            return (mask, values);
        }
        let y = match self.feedback.frame {
            QuantFrame::Absolute => *x,
            QuantFrame::DockRelative => to_dock_frame(x, dock),
            QuantFrame::Error => state_difference(x_d, x),
        };
        let q = self.quantizer.quantize(&y);
        let mask = self.quantizer.last_sample().transmitted;
        (mask, std::array::from_fn(|k| q[k]))
    }

    /// Start the pending message if the channel is free by `t`.
    fn pump(&mut self, t: f64) {
        let Some(msg) = self.pending else { return };
        if self.busy_until > t + TIME_EPS {
            return;
        }
        self.pending = None;
        let start = self.busy_until.max(msg.t_sample);
        let bits = self.message_bits(msg.mask);
        let duration = if self.settings.bandwidth > 0.0 {
            bits as f64 / self.settings.bandwidth
        } else {
            0.0
        };
        self.busy_until = start + duration;
        self.stats.messages_sent += 1;
        self.stats.bits_sent += bits;
        self.stats.channel_updates += msg.mask.count_ones() as u64;
        if self.lose() {
            self.stats.messages_lost += 1;
        } else {
            let arrival = start + duration + self.settings.latency;
            self.in_flight.push_back((arrival, msg));
        }
    }

    /// Draw the fate of one message (steps the Gilbert-Elliott chain first).
    fn lose(&mut self) -> bool {
        match self.settings.loss {
            LossModel::None => false,
            LossModel::Independent { p } => self.rng.bernoulli(p),
            LossModel::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                let flip = if self.bad_state {
                    p_bad_to_good
                } else {
                    p_good_to_bad
                };
                if self.rng.bernoulli(flip) {
                    self.bad_state = !self.bad_state;
                }
                self.rng
                    .bernoulli(if self.bad_state { loss_bad } else { loss_good })
            }
        }
    }

    /// The controller's tick at `t`: the newest delivered state and its sampling
    /// time, or `None` if nothing arrived since the previous tick.
    pub fn receive(&mut self, t: f64) -> Option<Delivered> {
        self.pump(t);
        let mut newest: Option<Message> = None;
        while let Some(&(arrival, msg)) = self.in_flight.front() {
            if arrival > t + TIME_EPS {
                break;
            }
            self.in_flight.pop_front();
            self.stats.messages_delivered += 1;
            let age = arrival - msg.t_sample;
            self.stats.max_age = self.stats.max_age.max(age);
            self.stats.total_age += age;
            for k in 0..CHANNELS {
                if msg.mask & (1 << k) != 0 {
                    self.received[k] = msg.values[k];
                }
            }
            newest = Some(msg);
        }
        let Some(msg) = newest else {
            self.stats.ticks_without_sample += 1;
            return None;
        };
        Some(Delivered {
            x: self.decode(&msg),
            t_sample: msg.t_sample,
        })
    }

    fn decode(&self, msg: &Message) -> State {
        let y = State::from_column_slice(&self.received);
        if !self.feedback.quantize {
            return y;
        }
        match self.feedback.frame {
            QuantFrame::Absolute => y,
            QuantFrame::DockRelative => from_dock_frame(&y, &msg.dock),
            QuantFrame::Error => {
                let mut x = msg.x_d - y;
                x[PSI] = wrap_angle(x[PSI]);
                x
            }
        }
    }
}

#[cfg(test)]
mod tests;
