use super::*;

fn ramp(k: usize) -> State {
    let t = k as f64 * 0.01;
    State::from_column_slice(&[0.5 * t, 0.1 * t, 0.2, 0.3, 0.5, 0.0, 0.0, 0.01])
}

fn link(settings: LinkSettings) -> Link {
    Link::new(settings, &FeedbackSettings::default()).unwrap()
}

fn drive(l: &mut Link, n: usize) -> Vec<Option<State>> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.01;
            l.send(t, &ramp(k), &DockState::default(), &State::zeros());
            l.receive(t).map(|d| d.x)
        })
        .collect()
}

#[test]
fn reference_outputs_of_the_generators() {
    // splitmix64 from 1234567 (Vigna's reference C code).
    let mut s = 1234567u64;
    assert_eq!(splitmix64(&mut s), 6457827717110365317);
    assert_eq!(splitmix64(&mut s), 3203168211198807973);
    let mut r = Rng::new(42);
    let mean = (0..100_000).map(|_| r.next_f64()).sum::<f64>() / 1e5;
    assert!((mean - 0.5).abs() < 0.005, "{mean}");
    assert_eq!(Rng::new(7), Rng::new(7));
}

#[test]
fn ideal_link_delivers_the_quantized_state_at_once() {
    let mut l = link(LinkSettings::default());
    let mut q = Quantizer::default();
    for (k, got) in drive(&mut l, 300).into_iter().enumerate() {
        assert_eq!(got, Some(q.quantize(&ramp(k))), "tick {k}");
    }
    let s = l.stats();
    assert_eq!(
        (s.messages_sent, s.messages_delivered, s.messages_lost),
        (300, 300, 0)
    );
    // Bits: a header per message, the quantizer's bits per update, and the
    // keyframes (ticks 100, 200, 300 count samples 100, 200, 300).
    let per = l.bits;
    let updates: u64 = q.stats().bits;
    assert!(
        s.bits_sent >= 300 * 16 + updates,
        "{} {}",
        s.bits_sent,
        updates
    );
    assert!(s.bits_sent <= 300 * 16 + updates + 3 * per.iter().sum::<u32>() as u64);
}

#[test]
fn latency_delays_every_sample() {
    let mut l = link(LinkSettings {
        latency: 0.2,
        ..Default::default()
    });
    let mut q = Quantizer::default();
    let expected: Vec<State> = (0..300).map(|k| q.quantize(&ramp(k))).collect();
    let got = drive(&mut l, 300);
    assert!(got[..20].iter().all(Option::is_none));
    for k in 20..300 {
        assert_eq!(got[k], Some(expected[k - 20]), "tick {k}");
    }
    assert!((l.stats().max_age - 0.2).abs() < 1e-9);
}

#[test]
fn independent_loss_rate_and_determinism() {
    let set = LinkSettings {
        loss: LossModel::Independent { p: 0.3 },
        seed: 9,
        ..Default::default()
    };
    let mut a = link(set.clone());
    let ra = drive(&mut a, 20_000);
    let lost = ra.iter().filter(|r| r.is_none()).count() as f64 / 20_000.0;
    assert!((lost - 0.3).abs() < 0.015, "{lost}");
    let mut b = link(set.clone());
    assert_eq!(drive(&mut b, 20_000), ra);
    let mut c = link(LinkSettings { seed: 10, ..set });
    assert_ne!(drive(&mut c, 20_000), ra);
}

#[test]
fn gilbert_elliott_losses_come_in_bursts() {
    let loss = LossModel::bursty(0.1, 50.0);
    assert!((loss.mean_loss() - 0.1).abs() < 1e-12);
    let mut l = link(LinkSettings {
        loss,
        ..Default::default()
    });
    let r = drive(&mut l, 200_000);
    let lost: Vec<bool> = r.iter().map(Option::is_none).collect();
    let rate = lost.iter().filter(|&&x| x).count() as f64 / lost.len() as f64;
    assert!((rate - 0.1).abs() < 0.02, "{rate}");
    let bursts = lost.windows(2).filter(|w| !w[0] && w[1]).count() as f64;
    let mean_burst = rate * lost.len() as f64 / bursts;
    assert!((mean_burst - 50.0).abs() < 8.0, "{mean_burst}");
}

#[test]
fn the_largest_bursty_loss_is_a_valid_model() {
    // loss = burst / (1 + burst) is allowed (the FMU's `link.loss` rule); at 0.9
    // with bursts of 9 the division gives P(good -> bad) = 1 + 2e-16 uncapped.
    for (mean, burst) in [
        (0.9, 9.0),
        (0.5, 1.0),
        (0.99, 99.0),
        (1e6 / (1.0 + 1e6), 1e6),
    ] {
        let m = LossModel::bursty(mean, burst);
        assert!(m.validate().is_ok(), "{mean} with bursts of {burst}: {m:?}");
        // Every message is lost in the bad state and the chain always enters it:
        // the mean is still the one asked for.
        assert!((m.mean_loss() - mean).abs() < 1e-12, "{}", m.mean_loss());
    }
}

#[test]
fn bandwidth_merges_updates_and_delays_them() {
    // A full keyframe-sized message is a few hundred bits; 2000 bit/s carries
    // fewer than the 100 messages a second offered.
    let mut l = link(LinkSettings {
        bandwidth: 2000.0,
        ..Default::default()
    });
    let got = drive(&mut l, 1000);
    let s = *l.stats();
    assert!(
        s.bits_sent as f64 <= 2000.0 * 10.0 + 200.0,
        "{}",
        s.bits_sent
    );
    assert!(s.samples_merged > 0 && s.messages_sent < 1000);
    assert!(s.max_age > 0.0);
    // Whatever arrives is the encoder's state at some earlier tick.
    let mut q = Quantizer::default();
    let expected: Vec<State> = (0..1000).map(|k| q.quantize(&ramp(k))).collect();
    for (k, g) in got.iter().enumerate() {
        if let Some(x) = g {
            assert!(expected[..=k].contains(x), "tick {k}: {x:?}");
        }
    }
}

#[test]
fn lost_update_is_refreshed_by_a_keyframe() {
    // Every message lost until tick 50, then none: the channels that stopped
    // changing (z, psi, u) come back with the keyframe, the 100th sample.
    let mut l = link(LinkSettings {
        loss: LossModel::Independent { p: 1.0 },
        ..Default::default()
    });
    drive(&mut l, 50);
    l.settings.loss = LossModel::None;
    let mut last = None;
    for k in 50..99 {
        let t = k as f64 * 0.01;
        l.send(t, &ramp(k), &DockState::default(), &State::zeros());
        last = l.receive(t).map(|d| d.x);
    }
    let x = last.unwrap();
    assert_eq!(x[2], 0.0, "z was only sent in the lost first message");
    let t = 0.99;
    l.send(t, &ramp(99), &DockState::default(), &State::zeros());
    let x = l.receive(t).unwrap().x;
    assert!((x[2] - 0.2).abs() < 1e-3, "{x:?}");
}

#[test]
fn bad_settings_name_the_field() {
    let bad = |s: LinkSettings| s.validate().unwrap_err().to_string();
    let e = bad(LinkSettings {
        loss: LossModel::Independent { p: 1.5 },
        ..Default::default()
    });
    assert!(e.contains("loss.p") && e.contains("[0, 1]"), "{e}");
    let e = bad(LinkSettings {
        latency: -0.1,
        ..Default::default()
    });
    assert!(e.contains("latency"), "{e}");
    let e = bad(LinkSettings {
        bandwidth: 0.5,
        ..Default::default()
    });
    assert!(e.contains("bandwidth") && e.contains("unlimited"), "{e}");
    assert!(LinkSettings::default().is_ideal());
}
