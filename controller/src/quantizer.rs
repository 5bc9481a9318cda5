//! The hysteresis logarithmic quantizer of SPEC §7 (paper eq. 24, Fig. 4),
//! applied per state channel to the measured state.
//!
//! Levels `X_i = rho^(1-i) Xmin` (i >= 1) grow by the ratio
//! `g = 1/rho = (1 + delta)/(1 - delta)`, and the output set is
//! `{0, +-X_i, +-X_i (1 + delta)}`. For a magnitude `a = |x|` (sign restored after):
//!
//! | output        | up band (a increasing)         | down band (a decreasing)        | cell (union)                    |
//! |---------------|--------------------------------|---------------------------------|---------------------------------|
//! | 0             | `[0, Xmin]`                    | `[0, Xmin/(1+delta)]`           | `[0, Xmin]`                     |
//! | X_i           | `(X_i, X_i/(1-delta)]`         | `(X_i/(1+delta), X_i]`          | `(X_i/(1+delta), X_i/(1-delta)]`|
//! | X_i (1+delta) | `(X_i/(1-delta), X_(i+1)]`     | `(X_i, X_i/(1-delta)]`          | `(X_i, X_(i+1)]`                |
//!
//! The output holds while the input stays inside the cell of the current output;
//! when it leaves, the new output is the band (up or down, from the sign of the
//! change since the previous sample) that contains the new input. A ramp therefore
//! follows the up map on the way up and the down map on the way down (the two paths
//! of Fig. 4), and a signal dithering inside a cell never changes the output.
//!
//! All band edges come from two canonical sequences, `level(i) = X_i` and
//! `mid(i) = X_i/(1-delta) (= X_(i+1)/(1+delta))`, so that adjacent bands share the
//! very same floating-point edge: the logarithm only gives a first guess of the
//! index, which is then corrected against these edges.
//!
//! Relative error: outside the deadband (`|x| > Xmin`) every reachable output
//! satisfies `|q(x) - x| <= delta |x|`. In cell(X_i), `q/x` lies in `[1-delta, 1+delta)`;
//! in cell(X_i(1+delta)), in `[1-delta, 1+delta)` too (`X_i(1+delta)/X_(i+1) = 1-delta`).
//! The bound is attained at the upper cell edges.

use crate::error::{self, ConfigError};
use crate::model::State;
use serde::{Deserialize, Serialize};

/// Number of quantized channels (the state `[x, y, z, psi, u, v, w, r]`).
pub const CHANNELS: usize = 8;

/// Settings of the state quantizer (SPEC §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuantizerSettings {
    /// Smallest non-zero level `Xmin` (also the deadband edge), in the channel's
    /// unit (default 2e-4); > 0.
    pub xmin: f64,
    /// Relative half-width `delta_q` of a level (default 0.001), in (0, 1);
    /// `rho = (1 - delta)/(1 + delta)`.
    pub delta: f64,
    /// Largest magnitude each channel must represent, in its unit (default
    /// `[1000, 1000, 1000, 100, 10, 10, 10, 10]`: m, rad (unwrapped headings),
    /// m/s, rad/s); each > `xmin`. It sizes the level index and so the bits per
    /// update; larger inputs saturate at the top level and are counted.
    pub full_scale: [f64; CHANNELS],
}

impl Default for QuantizerSettings {
    fn default() -> Self {
        Self {
            xmin: 2e-4,
            delta: 0.001,
            full_scale: [1000.0, 1000.0, 1000.0, 100.0, 10.0, 10.0, 10.0, 10.0],
        }
    }
}

/// Bound of a channel's full scale (and so of `xmin`): the ladder's level
/// count grows with its logarithm, so this only keeps the numbers finite.
const MAX_FULL_SCALE: f64 = 1e9;

impl QuantizerSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        error::positive("xmin", self.xmin, MAX_FULL_SCALE)?;
        error::in_open_range("delta", self.delta, 0.0, 1.0)?;
        for (i, &fs) in self.full_scale.iter().enumerate() {
            let field = format!("full_scale[{i}]");
            error::positive(&field, fs, MAX_FULL_SCALE)?;
            if fs <= self.xmin {
                return Err(ConfigError::new(
                    field,
                    format!("must be > xmin = {}, got {fs}", self.xmin),
                ));
            }
            // A tiny delta or a huge range would need more levels than the index holds
            let g = (1.0 + self.delta) / (1.0 - self.delta);
            let needed = (fs / self.xmin).ln() / g.ln() + 2.0;
            if needed >= u32::MAX as f64 {
                return Err(ConfigError::new(
                    field,
                    format!(
                        "needs about {needed:.3e} levels, more than the level index holds \
                         ({}); raise xmin or delta, or lower full_scale",
                        u32::MAX
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// A quantized value: level index, sign and half-level bit. This is what a
/// transmission carries, rather than a float.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Level {
    /// Level index i >= 1 of `X_i`; 0 means the value 0.
    pub index: u32,
    /// Sign of the value (false for zero).
    pub negative: bool,
    /// The value is `X_i (1 + delta)` rather than `X_i` (false for zero).
    pub half: bool,
}

impl Level {
    pub const ZERO: Level = Level {
        index: 0,
        negative: false,
        half: false,
    };

    pub fn is_zero(&self) -> bool {
        self.index == 0
    }
}

/// `g^n` by binary exponentiation in plain multiplications. Not `f64::powi`: LLVM
/// may fold a `powi` with a constant exponent differently from the runtime call, so
/// one edge could come out as two different floats and a cell test would then
/// disagree with the map that produced the output. IEEE multiplication is exact
/// to specification, so this gives the same float wherever it runs, with a
/// relative error of a few tens of ulps at most (2 log2 n roundings).
fn pow_exact(g: f64, mut n: u32) -> f64 {
    let (mut acc, mut base) = (1.0, g);
    while n > 0 {
        if n & 1 == 1 {
            acc *= base;
        }
        base *= base;
        n >>= 1;
    }
    acc
}

/// The level ladder of one channel: canonical edges, maps and cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ladder {
    xmin: f64,
    delta: f64,
    /// Level ratio `g = 1/rho`.
    g: f64,
    ln_g: f64,
    /// Largest index the channel's code holds: the first `n` with `X_n >= full_scale`.
    top: u32,
}

impl Ladder {
    /// Ladder covering `[0, full_scale]`; arguments as validated by [`QuantizerSettings`].
    fn new(xmin: f64, delta: f64, full_scale: f64) -> Self {
        let g = (1.0 + delta) / (1.0 - delta);
        let mut l = Self {
            xmin,
            delta,
            g,
            ln_g: g.ln(),
            top: u32::MAX - 1,
        };
        let guess = ((full_scale / xmin).ln() / l.ln_g).ceil().max(0.0) as u32 + 1;
        let mut n = guess.max(1);
        while n > 1 && l.level(n - 1) >= full_scale {
            n -= 1;
        }
        while l.level(n) < full_scale {
            n += 1;
        }
        l.top = n;
        l
    }

    /// `X_i = Xmin g^(i-1)` for i >= 1: the canonical level (and band edge).
    pub fn level(&self, i: u32) -> f64 {
        self.xmin * pow_exact(self.g, i.saturating_sub(1))
    }

    /// `X_i/(1 - delta)` (equal to `X_(i+1)/(1 + delta)`) for i >= 1, and
    /// `Xmin/(1 + delta)` for i = 0: the canonical mid edge between levels.
    pub fn mid(&self, i: u32) -> f64 {
        if i == 0 {
            self.xmin / (1.0 + self.delta)
        } else {
            self.level(i) / (1.0 - self.delta)
        }
    }

    /// Largest level index the channel can carry.
    pub fn top(&self) -> u32 {
        self.top
    }

    /// Largest representable magnitude `X_top`; inputs beyond saturate here.
    pub fn max_magnitude(&self) -> f64 {
        self.level(self.top)
    }

    /// Bits of one channel update: sign + half bit + `ceil(log2(top + 1))` for the
    /// index (values 0..=top, 0 meaning zero). Fixed-length, so that the count does
    /// not depend on the signal.
    pub fn bits(&self) -> u32 {
        let values = self.top as u64 + 1;
        2 + (64 - (values - 1).leading_zeros())
    }

    /// The index i with `X_i < a <= X_(i+1)`, for `Xmin < a <= X_top`.
    fn bracket(&self, a: f64) -> u32 {
        let guess = ((a / self.xmin).ln() / self.ln_g).ceil();
        let mut i = (guess.max(1.0) as u32).min(self.top);
        // The logarithm can be a rounding off at an edge; settle it on the canonical edges.
        while i > 1 && a <= self.level(i) {
            i -= 1;
        }
        while i < self.top && a > self.level(i + 1) {
            i += 1;
        }
        i
    }

    /// Output magnitude for `a >= 0` when the magnitude is increasing.
    pub fn up_map(&self, a: f64) -> Level {
        if a <= self.xmin {
            return Level::ZERO;
        }
        let i = self.bracket(a);
        Level {
            index: i,
            negative: false,
            half: a > self.mid(i),
        }
    }

    /// Output magnitude for `a >= 0` when the magnitude is decreasing.
    pub fn down_map(&self, a: f64) -> Level {
        if a <= self.mid(0) {
            return Level::ZERO;
        }
        if a <= self.xmin {
            return Level {
                index: 1,
                negative: false,
                half: false,
            };
        }
        let i = self.bracket(a);
        if a <= self.mid(i) {
            Level {
                index: i,
                negative: false,
                half: true,
            }
        } else {
            Level {
                index: i + 1,
                negative: false,
                half: false,
            }
        }
    }

    /// Whether the signed input `x` (magnitude already saturated) lies in the cell of `level`.
    pub fn in_cell(&self, level: &Level, x: f64) -> bool {
        let a = x.abs();
        if level.is_zero() {
            return a <= self.xmin;
        }
        if (x < 0.0) != level.negative || a == 0.0 {
            return false;
        }
        let i = level.index;
        if level.half {
            self.level(i) < a && a <= self.level(i + 1)
        } else {
            self.mid(i - 1) < a && a <= self.mid(i)
        }
    }

    /// The real value of a level.
    pub fn value(&self, level: &Level) -> f64 {
        if level.is_zero() {
            return 0.0;
        }
        let mut v = self.level(level.index);
        if level.half {
            v *= 1.0 + self.delta;
        }
        if level.negative {
            -v
        } else {
            v
        }
    }
}

/// Memory of one channel: the current output and the previous valid sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Channel {
    ladder: Ladder,
    out: Level,
    value: f64,
    prev: Option<f64>,
}

impl Channel {
    /// One sample of a finite input; returns whether the output changed.
    fn sample(&mut self, x: f64) -> bool {
        // A fixed-length code cannot go past its top level: saturate the magnitude.
        let x = x.clamp(-self.ladder.max_magnitude(), self.ladder.max_magnitude());
        let next = match self.prev {
            // Zero change holds (eq. 24, Xdot = 0), and so does staying in the cell.
            Some(p) if x == p || self.ladder.in_cell(&self.out, x) => None,
            Some(p) => {
                // Direction of the magnitude: for negative x, a decreasing x moves
                // away from zero. A sign change moves away from zero too.
                let up = (x - p) * x.signum() > 0.0;
                Some(self.map(x, up))
            }
            // First sample after a reset: no direction known; take the up map, the
            // direction of a signal that leaves zero, and transmit unconditionally.
            None => Some(self.map(x, true)),
        };
        let first = self.prev.is_none();
        self.prev = Some(x);
        match next {
            Some(level) if first || level != self.out => {
                self.out = level;
                self.value = self.ladder.value(&level);
                true
            }
            _ => false,
        }
    }

    fn map(&self, x: f64, up: bool) -> Level {
        let a = x.abs();
        let mut l = if up {
            self.ladder.up_map(a)
        } else {
            self.ladder.down_map(a)
        };
        l.negative = !l.is_zero() && x < 0.0;
        l
    }
}

/// Counters of the quantizer since the last reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct QuantizerStats {
    /// Sampling instants seen by [`Quantizer::quantize`].
    pub samples: u64,
    /// Channel updates transmitted (a channel whose quantized value changed).
    pub transmissions: u64,
    /// Bits those updates cost.
    pub bits: u64,
    /// Whole samples lost ([`Quantizer::hold`]).
    pub lost: u64,
    /// Channel samples dropped because the input was NaN or infinite.
    pub non_finite: u64,
    /// Channel samples beyond the channel's largest level (saturated).
    pub over_range: u64,
}

/// What happened at the latest sampling instant, as channel bit masks
/// (bit k = state channel k).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SampleReport {
    /// Channels transmitted at this instant.
    pub transmitted: u8,
    /// Channels whose input was non-finite (treated as lost; output held).
    pub non_finite: u8,
    /// Channels whose input saturated at the top level.
    pub over_range: u8,
}

/// The eight-channel state quantizer. All memory is allocated at construction.
/// Serde gives its full memory (FMU state snapshots, `docking::ControllerSnapshot`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Quantizer {
    settings: QuantizerSettings,
    channels: [Channel; CHANNELS],
    stats: QuantizerStats,
    last: SampleReport,
}

impl Quantizer {
    pub fn new(settings: QuantizerSettings) -> Result<Self, ConfigError> {
        settings.validate()?;
        let channels = std::array::from_fn(|k| {
            let ladder = Ladder::new(settings.xmin, settings.delta, settings.full_scale[k]);
            Channel {
                ladder,
                out: Level::ZERO,
                value: 0.0,
                prev: None,
            }
        });
        Ok(Self {
            settings,
            channels,
            stats: QuantizerStats::default(),
            last: SampleReport::default(),
        })
    }

    pub fn settings(&self) -> &QuantizerSettings {
        &self.settings
    }

    /// The ladder of channel `k` (edges, maps, bits).
    pub fn ladder(&self, k: usize) -> &Ladder {
        &self.channels[k].ladder
    }

    /// Bits of one update of each channel.
    pub fn bits_per_update(&self) -> [u32; CHANNELS] {
        std::array::from_fn(|k| self.channels[k].ladder.bits())
    }

    /// Forget all memory and counters: the next sample transmits every channel.
    pub fn reset(&mut self) {
        for c in &mut self.channels {
            c.out = Level::ZERO;
            c.value = 0.0;
            c.prev = None;
        }
        self.stats = QuantizerStats::default();
        self.last = SampleReport::default();
    }

    /// Quantize one sampled state; returns the quantized state the controller sees.
    /// A non-finite channel is treated as a lost sample of that channel: its output
    /// and memory are kept, and it is reported in [`Quantizer::last_sample`].
    pub fn quantize(&mut self, x: &State) -> State {
        let mut report = SampleReport::default();
        for (k, c) in self.channels.iter_mut().enumerate() {
            let xk = x[k];
            if !xk.is_finite() {
                report.non_finite |= 1 << k;
                self.stats.non_finite += 1;
                continue;
            }
            if xk.abs() > c.ladder.max_magnitude() {
                report.over_range |= 1 << k;
                self.stats.over_range += 1;
            }
            if c.sample(xk) {
                report.transmitted |= 1 << k;
                self.stats.transmissions += 1;
                self.stats.bits += c.ladder.bits() as u64;
            }
        }
        self.stats.samples += 1;
        self.last = report;
        self.output()
    }

    /// A lost sample: the output is unchanged and nothing is transmitted.
    pub fn hold(&mut self) -> State {
        self.stats.lost += 1;
        self.last = SampleReport::default();
        self.output()
    }

    /// The current quantized state.
    pub fn output(&self) -> State {
        State::from_fn(|k, _| self.channels[k].value)
    }

    /// The current quantized levels (what was last transmitted per channel).
    pub fn levels(&self) -> [Level; CHANNELS] {
        std::array::from_fn(|k| self.channels[k].out)
    }

    pub fn stats(&self) -> &QuantizerStats {
        &self.stats
    }

    /// The report of the latest [`Quantizer::quantize`] or [`Quantizer::hold`].
    pub fn last_sample(&self) -> SampleReport {
        self.last
    }

    /// Whether `saved`, a deserialized copy, is a state of a quantizer built like
    /// this one after at most `instants` sampling instants: the same settings and
    /// ladders, each channel at a level of its ladder holding that level's value
    /// and a previous sample within range, the counters within what the instants
    /// allow. The error names the field. A restored state that passes gives only
    /// outputs a run gives (the ladder's levels), with no counter near overflow
    /// for `instants` up to 2^53.
    pub fn check_restorable(&self, saved: &Quantizer, instants: u64) -> Result<(), ConfigError> {
        if saved.settings != self.settings {
            return Err(ConfigError::new(
                "settings",
                "quantizer settings differ from this quantizer's",
            ));
        }
        for (k, (c, fresh)) in saved.channels.iter().zip(&self.channels).enumerate() {
            let l = &fresh.ladder;
            let zero_is_plain = !c.out.is_zero() || (!c.out.negative && !c.out.half);
            let prev_in_range = match c.prev {
                Some(p) => p.is_finite() && p.abs() <= l.max_magnitude(),
                // Before the first sample (or after a reset) the output is zero.
                None => c.out == Level::ZERO,
            };
            error::first_broken(
                [
                    ("ladder", c.ladder == *l),
                    ("out", c.out.index <= l.top() && zero_is_plain),
                    ("value", c.value.to_bits() == l.value(&c.out).to_bits()),
                    ("prev", prev_in_range),
                ],
                "is no state of this channel's quantizer",
            )
            .map_err(|e| e.within(&format!("channels[{k}]")))?;
        }
        let q = &saved.stats;
        let ch = CHANNELS as u64;
        let update_bits = self.bits_per_update().iter().copied().max().unwrap_or(0) as u64;
        error::first_broken(
            [
                (
                    "stats.samples",
                    q.samples.checked_add(q.lost).is_some_and(|n| n <= instants),
                ),
                // Each sample counts each channel at most once in each.
                (
                    "stats.transmissions",
                    q.transmissions <= q.samples.saturating_mul(ch),
                ),
                (
                    "stats.non_finite",
                    q.non_finite <= q.samples.saturating_mul(ch),
                ),
                (
                    "stats.over_range",
                    q.over_range <= q.samples.saturating_mul(ch),
                ),
                (
                    "stats.bits",
                    q.bits <= q.transmissions.saturating_mul(update_bits),
                ),
            ],
            &format!(
                "does not fit the quantizer's other counters after {instants} sampling instants"
            ),
        )
    }
}

impl Default for Quantizer {
    fn default() -> Self {
        Self::new(QuantizerSettings::default()).expect("default quantizer settings are valid")
    }
}

#[cfg(test)]
mod tests;
