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
