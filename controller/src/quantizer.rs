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
mod tests {
    use super::*;

    const XMIN: f64 = 2e-4;
    const DELTA: f64 = 0.001;

    /// Analytic level `X_i = rho^(1-i) Xmin`, computed independently of the ladder.
    fn analytic_level(i: u32) -> f64 {
        let rho = (1.0 - DELTA) / (1.0 + DELTA);
        XMIN * rho.powf(1.0 - i as f64)
    }

    fn next_above(a: f64) -> f64 {
        f64::from_bits(a.to_bits() + 1) // a > 0
    }

    fn single() -> Channel {
        Channel {
            ladder: Ladder::new(XMIN, DELTA, 1000.0),
            out: Level::ZERO,
            value: 0.0,
            prev: None,
        }
    }

    /// Every output of the ladder is 0, +-X_i or +-X_i (1 + delta).
    fn assert_in_level_set(v: f64) {
        if v == 0.0 {
            return;
        }
        let a = v.abs();
        let i = ((a / XMIN).ln() / ((1.0 + DELTA) / (1.0 - DELTA)).ln()).round() as u32 + 1;
        let ok = [i.saturating_sub(1).max(1), i, i + 1].iter().any(|&j| {
            let l = analytic_level(j);
            (a - l).abs() <= 1e-12 * l || (a - l * (1.0 + DELTA)).abs() <= 1e-12 * l
        });
        assert!(ok, "{v} is not in the level set");
    }

    #[test]
    fn ladder_matches_analytic_levels() {
        let l = Ladder::new(XMIN, DELTA, 1000.0);
        for i in [1, 2, 3, 10, 100, 1000, 7000] {
            let x = analytic_level(i);
            assert!((l.level(i) - x).abs() <= 1e-12 * x, "X_{i}");
            assert!((l.mid(i) - x / (1.0 - DELTA)).abs() <= 1e-12 * x);
            // mid(i) is also X_(i+1)/(1+delta): the two band edges coincide.
            assert!((l.mid(i) - analytic_level(i + 1) / (1.0 + DELTA)).abs() <= 1e-12 * x);
        }
        assert_eq!(l.mid(0), XMIN / (1.0 + DELTA));
        assert!(l.max_magnitude() >= 1000.0 && l.level(l.top() - 1) < 1000.0);
    }

    #[test]
    fn bits_for_default_settings() {
        let q = Quantizer::default();
        // ln(1000/2e-4)/ln(1.001/0.999) = 15.425/0.0020000007 = 7712.5, so X_7714
        // is the first level >= 1000 m: 7715 index values (0 = zero) need 13 bits,
        // plus sign and half bit.
        assert_eq!(q.ladder(0).top(), 7714);
        // The smallest default range (10 m/s) still needs 13 index bits (5410 levels).
        assert_eq!(q.ladder(4).top(), 5411);
        assert_eq!(q.bits_per_update(), [15; 8]);
        // A code just covering its range: top + 1 = 2^k values -> k bits.
        let l = Ladder::new(XMIN, DELTA, XMIN); // top = 1: values {0, 1}
        assert_eq!(l.top(), 1);
        assert_eq!(l.bits(), 3);
    }

    #[test]
    fn outputs_lie_in_level_set_and_error_is_bounded() {
        let mut q = Quantizer::default();
        let mut seed = 0x9e3779b97f4a7c15_u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut x = State::zeros();
        for _ in 0..20000 {
            for k in 0..8 {
                if rnd() < 0.7 {
                    // Small moves, up and down, so that the hysteresis holds outputs.
                    x[k] *= 1.0 + 0.004 * (rnd() - 0.5);
                } else {
                    // Jumps over every decade in range, either sign.
                    let mag = 10f64.powf(-5.0 + 5.0 * rnd()); // within every full scale
                    x[k] = if rnd() < 0.5 { -mag } else { mag };
                }
            }
            let y = q.quantize(&x);
            for k in 0..8 {
                assert_in_level_set(y[k]);
                if x[k].abs() > XMIN {
                    // The bound derived in the module doc, to rounding.
                    let rel = (y[k] - x[k]).abs() / x[k].abs();
                    assert!(
                        rel <= DELTA * (1.0 + 1e-9),
                        "x {} q {} rel {rel}",
                        x[k],
                        y[k]
                    );
                    assert_eq!(y[k] < 0.0, x[k] < 0.0);
                }
            }
        }
    }

    #[test]
    fn oscillation_inside_a_cell_never_changes_output() {
        let mut c = single();
        let l = c.ladder.clone();
        let i = 50;
        // Enter X_i from below (up band), then dither across its whole cell.
        assert!(c.sample(0.5 * (l.level(i) + l.mid(i))));
        assert_eq!(c.out.index, i);
        assert!(!c.out.half);
        let (lo, hi) = (next_above(l.mid(i - 1)), l.mid(i));
        for k in 0..1000 {
            let x = if k % 2 == 0 { lo } else { hi };
            assert!(!c.sample(x), "chattered at sample {k}");
        }
        // Same for a half level X_i (1 + delta), cell (X_i, X_(i+1)].
        let mut c = single();
        c.sample(0.5 * (l.mid(i) + l.level(i + 1)));
        assert!(c.out.half && c.out.index == i);
        for k in 0..1000 {
            let x = if k % 2 == 0 {
                next_above(l.level(i))
            } else {
                l.level(i + 1)
            };
            assert!(!c.sample(x), "chattered at sample {k}");
        }
    }

    /// The output a fine ramp should give, from the analytic bands of eq. 24.
    fn expected(a: f64, up: bool) -> f64 {
        let g = (1.0 + DELTA) / (1.0 - DELTA);
        if up {
            if a <= XMIN {
                return 0.0;
            }
            let i = ((a / XMIN).ln() / g.ln()).ceil() as u32; // X_i < a <= X_(i+1)
            let xi = analytic_level(i);
            if a <= xi / (1.0 - DELTA) {
                xi
            } else {
                xi * (1.0 + DELTA)
            }
        } else {
            if a <= XMIN / (1.0 + DELTA) {
                return 0.0;
            }
            // X_j/(1+delta) < a <= X_j/(1-delta): X_j below or at a... pick j.
            let j = ((a * (1.0 + DELTA) / XMIN).ln() / g.ln()).ceil() as u32;
            let xj = analytic_level(j);
            if a <= xj {
                xj
            } else {
                xj * (1.0 + DELTA)
            }
        }
    }

    #[test]
    fn ramp_reproduces_fig4_up_and_down_paths() {
        // Up from inside the deadband to between X_6 and X_6/(1-delta), then back down,
        // in steps of 1e-5 Xmin (about 100 samples per band).
        let mut c = single();
        let (a0, h) = (0.99 * XMIN, 1e-5 * XMIN);
        let top = analytic_level(6) * (1.0 + 0.5 * DELTA);
        let n = ((top - a0) / h) as usize;
        let ramp = |k: usize| a0 + k as f64 * h;
        let near_edge = |a: f64| (a - edge_near(a)).abs() <= 1e-12 * a;
        let mut changes_up = 0;
        for k in 0..=n {
            let a = ramp(k);
            if c.sample(a) {
                changes_up += 1;
            }
            let e = expected(a, true);
            if !near_edge(a) {
                assert!(
                    (c.value - e).abs() <= 1e-12 * a,
                    "up a={a}: {} vs {e}",
                    c.value
                );
            }
        }
        // First sample (0), then X_1, X_1(1+d), ..., X_5(1+d), X_6.
        assert_eq!(changes_up, 12);
        assert_eq!((c.out.index, c.out.half), (6, false));
        // Down: X_6 holds until the input leaves its cell at X_5/(1-d) = X_6/(1+d);
        // from there on the output is the down map of eq. 24.
        let leave = analytic_level(5) / (1.0 - DELTA);
        let mut differs = 0;
        for k in (0..n).rev() {
            let a = ramp(k);
            c.sample(a);
            if near_edge(a) {
                continue;
            }
            let e = if a > leave {
                analytic_level(6)
            } else {
                expected(a, false)
            };
            assert!(
                (c.value - e).abs() <= 1e-12 * a,
                "down a={a}: {} vs {e}",
                c.value
            );
            if (expected(a, true) - e).abs() > 1e-12 * a {
                differs += 1;
            }
        }
        // The paths differ everywhere above Xmin/(1+d): most of this ramp.
        assert!(
            differs > n / 2,
            "paths differ on only {differs} of {n} samples"
        );
        assert_eq!(c.value, 0.0);
    }

    /// The analytic edge (X_i, X_i/(1-d), X_i/(1+d)) nearest to `a`.
    fn edge_near(a: f64) -> f64 {
        let mut best = f64::INFINITY;
        for i in 1..12 {
            let x = analytic_level(i);
            for e in [x, x / (1.0 - DELTA), x / (1.0 + DELTA)] {
                if (e - a).abs() < (best - a).abs() {
                    best = e;
                }
            }
        }
        best
    }

    #[test]
    fn ramp_changes_exactly_at_cell_edges() {
        let l = Ladder::new(XMIN, DELTA, 1000.0);
        for i in [1u32, 2, 37, 4000] {
            // The canonical edges are the analytic ones (to rounding) ...
            let x = analytic_level(i);
            assert!((l.level(i) - x).abs() <= 1e-12 * x);
            assert!((l.mid(i) - x / (1.0 - DELTA)).abs() <= 1e-12 * x);
            // ... and the output switches between the edge and the next float above.
            // Up through X_i: from X_(i-1)(1+d) (or 0) to X_i.
            let mut c = single();
            c.sample(l.level(i) * (1.0 - 1e-7));
            let below = if i == 1 { (0, false) } else { (i - 1, true) };
            assert_eq!((c.out.index, c.out.half), below);
            assert!(!c.sample(l.level(i)), "up: switched on X_{i}");
            assert!(c.sample(next_above(l.level(i))), "up: held past X_{i}");
            assert_eq!((c.out.index, c.out.half), (i, false));
            // Up through X_i/(1-d): to X_i(1+d).
            assert!(!c.sample(l.mid(i)), "up: switched on mid({i})");
            assert!(c.sample(next_above(l.mid(i))), "up: held past mid({i})");
            assert_eq!((c.out.index, c.out.half), (i, true));
            // Down from X_(i+1): it leaves its cell at X_(i+1)/(1+d) = mid(i) and
            // becomes X_i(1+d), which leaves its cell at X_i and becomes X_i.
            let mut c = single();
            c.sample(l.level(i + 1) * (1.0 + 1e-7));
            assert_eq!((c.out.index, c.out.half), (i + 1, false));
            assert!(
                !c.sample(next_above(l.mid(i))),
                "down: switched above mid({i})"
            );
            assert!(c.sample(l.mid(i)), "down: held on mid({i})");
            assert_eq!((c.out.index, c.out.half), (i, true));
            assert!(
                !c.sample(next_above(l.level(i))),
                "down: switched above X_{i}"
            );
            assert!(c.sample(l.level(i)), "down: held on X_{i}");
            assert_eq!((c.out.index, c.out.half), (i, false));
            if i == 1 {
                // The deadband edge Xmin/(1+d), down from X_1.
                assert!(!c.sample(next_above(l.mid(0))));
                assert!(c.sample(l.mid(0)));
                assert!(c.out.is_zero());
            }
        }
    }

    #[test]
    fn deadband_maps_to_zero() {
        let mut q = Quantizer::default();
        let x = State::from_fn(|k, _| if k % 2 == 0 { 1e-4 } else { -XMIN });
        assert_eq!(q.quantize(&x), State::zeros());
        // Rising through the deadband up to Xmin stays 0 ...
        let mut c = single();
        for k in 0..=100 {
            c.sample(XMIN * k as f64 / 100.0);
            assert_eq!(c.value, 0.0);
        }
        // ... and just past it becomes X_1.
        c.sample(next_above(XMIN));
        assert_eq!(c.out.index, 1);
        // Falling, X_1 holds down to Xmin/(1+delta) and then drops to 0.
        c.sample(next_above(XMIN / (1.0 + DELTA)));
        assert_eq!(c.out.index, 1);
        c.sample(XMIN / (1.0 + DELTA));
        assert!(c.out.is_zero());
        assert!(!c.sample(0.0));
    }

    #[test]
    fn negative_values_are_symmetric() {
        let mut pos = single();
        let mut neg = single();
        let mut seed = 5u64;
        let mut x = 0.0;
        for _ in 0..20000 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let r = (seed >> 11) as f64 / (1u64 << 53) as f64;
            x = (x + (r - 0.45) * 1e-5).abs();
            let a = pos.sample(x);
            let b = neg.sample(-x);
            assert_eq!(a, b);
            assert_eq!(pos.value, -neg.value);
            assert_eq!(neg.out.negative, !neg.out.is_zero());
        }
        // Crossing zero: from +X to -X flips the sign and moves away from zero.
        let mut c = single();
        c.sample(0.01);
        let v = c.value;
        c.sample(-0.01);
        assert!(c.out.negative);
        assert_eq!(c.value, -v);
    }

    #[test]
    fn transmissions_and_bits_are_counted() {
        let mut q = Quantizer::default();
        let mut x = State::from_column_slice(&[1.0, 2.0, 3.0, 0.5, 0.5, 0.0, 0.0, 0.0]);
        q.quantize(&x); // first sample transmits every channel
        assert_eq!(q.stats().transmissions, 8);
        assert_eq!(q.stats().bits, 8 * 15);
        assert_eq!(q.last_sample().transmitted, 0xff);
        // A change far below a level's width transmits nothing.
        x[0] += 1e-7;
        q.quantize(&x);
        assert_eq!(q.stats().transmissions, 8);
        assert_eq!(q.last_sample().transmitted, 0);
        // Leaving the cell in x and u transmits two channels.
        x[0] *= 1.01;
        x[4] *= 1.01;
        q.quantize(&x);
        assert_eq!(q.stats().transmissions, 10);
        assert_eq!(q.stats().bits, 10 * 15);
        assert_eq!(q.last_sample().transmitted, 0b1_0001);
        // A lost sample holds and transmits nothing.
        let before = q.output();
        x[1] = 50.0;
        assert_eq!(q.hold(), before);
        assert_eq!(q.stats().transmissions, 10);
        assert_eq!(q.stats().lost, 1);
        assert_eq!(q.stats().samples, 3);
        q.reset();
        assert_eq!(*q.stats(), QuantizerStats::default());
        assert_eq!(q.output(), State::zeros());
    }

    #[test]
    fn non_finite_inputs_do_not_poison_memory() {
        let mut q = Quantizer::default();
        let x = State::from_column_slice(&[1.0, -2.0, 3.0, 0.5, 0.5, 0.1, 0.2, 0.0]);
        let y = q.quantize(&x);
        let mut bad = x;
        bad[0] = f64::NAN;
        bad[3] = f64::INFINITY;
        bad[5] = 0.3; // a real change beside the bad channels still goes through
        let y2 = q.quantize(&bad);
        assert_eq!(q.last_sample().non_finite, 0b1001);
        assert_eq!(q.last_sample().transmitted, 0b10_0000);
        assert_eq!(q.stats().non_finite, 2);
        assert_eq!(y2[0], y[0]);
        assert_eq!(y2[3], y[3]);
        assert!(y2.iter().all(|v| v.is_finite()));
        // The memory is the last finite sample: returning to it changes nothing.
        q.quantize(&State::from_column_slice(&[
            1.0, -2.0, 3.0, 0.5, 0.5, 0.3, 0.2, 0.0,
        ]));
        assert_eq!(q.last_sample().transmitted, 0);
    }

    #[test]
    fn over_range_saturates_and_is_counted() {
        let mut q = Quantizer::default();
        let mut x = State::zeros();
        x[4] = 25.0; // u full scale is 10 m/s
        let y = q.quantize(&x);
        assert_eq!(q.last_sample().over_range, 1 << 4);
        let top = q.ladder(4).max_magnitude();
        assert!(top >= 10.0 && (y[4] - top).abs() <= DELTA * top);
        assert!(q.levels()[4].index <= q.ladder(4).top());
        // A steady over-range input does not chatter.
        q.quantize(&x);
        assert_eq!(q.last_sample().transmitted, 0);
    }

    #[test]
    fn invalid_settings_name_field() {
        let s = QuantizerSettings {
            xmin: 0.0,
            ..Default::default()
        };
        assert_eq!(Quantizer::new(s).unwrap_err().field, "xmin");
        let s = QuantizerSettings {
            delta: 1.0,
            ..Default::default()
        };
        assert_eq!(s.validate().unwrap_err().field, "delta");
        let s = QuantizerSettings {
            delta: 1e-12,
            ..Default::default()
        };
        assert_eq!(s.validate().unwrap_err().field, "full_scale[0]");
        let mut s = QuantizerSettings::default();
        s.full_scale[6] = 1e-4;
        assert_eq!(s.validate().unwrap_err().field, "full_scale[6]");
        let e = serde_json::from_str::<QuantizerSettings>(r#"{"xmn": 1}"#).unwrap_err();
        assert!(e.to_string().contains("xmn"));
    }
}
