//! Training the seed method's LSTM: it learns a separable problem, it is deterministic, and
//! what it trains saves and loads.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_learn::seed::SEED_INPUT;
use mmuav_learn::{fit_seed_lstm, SeedLstm, SeedSample, SeedTrainConfig, TrainEvent};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A cluster followed over `t` frames: a UAV is compact (spread ~0.1 m) and moves ~0.3 m a
/// frame; background is wide (spread ~1.5 m) and static. Features: mean, std, range per axis.
fn sample(uav: bool, t: usize, rng: &mut ChaCha8Rng) -> SeedSample {
    let start: [f32; 3] = std::array::from_fn(|_| rng.random_range(-20.0..20.0));
    let vel: [f32; 3] = std::array::from_fn(|_| {
        if uav {
            rng.random_range(-0.4..0.4)
        } else {
            0.0
        }
    });
    let rows = (0..t)
        .map(|k| {
            let mut r = [0f32; SEED_INPUT];
            for a in 0..3 {
                let spread = if uav {
                    rng.random_range(0.05..0.15)
                } else {
                    rng.random_range(1.0..2.0)
                };
                r[a] = start[a] + vel[a] * k as f32 + rng.random_range(-0.05..0.05);
                r[3 + a] = spread;
                r[6 + a] = spread * rng.random_range(2.5..3.5);
            }
            r
        })
        .collect();
    (rows, uav)
}

fn set(n: usize, seed: u64) -> Vec<SeedSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let t = rng.random_range(5..=20);
            sample(i % 3 == 0, t, &mut rng)
        })
        .collect()
}

fn config(epochs: usize, seed: u64) -> SeedTrainConfig {
    SeedTrainConfig {
        epochs,
        seed,
        ..SeedTrainConfig::default()
    }
}

#[test]
fn learns_compact_moving_clusters_from_wide_static_ones() {
    let train = set(600, 1);
    let val = set(120, 2);
    let test = set(200, 3);
    let mut events = Vec::new();
    let (model, report) =
        fit_seed_lstm(&train, &val, &config(20, 5), &mut |e| events.push(e)).unwrap();
    let correct = test
        .iter()
        .filter(|(s, uav)| model.is_uav(s) == *uav)
        .count();
    let acc = correct as f64 / test.len() as f64;
    assert!(acc >= 0.9, "held-out accuracy {acc}; {report:?}");
    assert_eq!((report.n_train, report.n_val), (600, 120));
    assert!(report.val_accuracy.unwrap() >= 0.9, "{report:?}");
    // The kept epoch is the one with the lowest validation loss.
    let epochs: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            TrainEvent::Epoch(r) => Some(r.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(epochs.len(), 20);
    let min = epochs
        .iter()
        .map(|r| r.val_loss.unwrap())
        .fold(f32::INFINITY, f32::min);
    assert_eq!(report.val_loss, Some(min));
    assert_eq!(epochs[report.best_epoch - 1].val_loss, Some(min));
    // Every batch holds samples of one length: the batch count is the sum over lengths.
    let Some(TrainEvent::Start {
        batches_per_epoch, ..
    }) = events.first()
    else {
        panic!("no start event")
    };
    let mut per_len = std::collections::BTreeMap::<usize, usize>::new();
    for (s, _) in &train {
        *per_len.entry(s.len()).or_default() += 1;
    }
    let want: usize = per_len.values().map(|n| n.div_ceil(64)).sum();
    assert_eq!(*batches_per_epoch, want);
}

#[test]
fn same_seed_same_weights_bit_for_bit() {
    let train = set(150, 7);
    let val = set(30, 8);
    let fit = |seed| {
        fit_seed_lstm(&train, &val, &config(2, seed), &mut |_| {})
            .unwrap()
            .0
    };
    let (a, b) = (fit(3), fit(3));
    let bits = |m: &SeedLstm| {
        m.named()
            .into_iter()
            .flat_map(|(_, _, d)| d.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
            .collect::<Vec<u32>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&fit(4)), "another seed, other weights");
}

#[test]
fn trained_weights_save_and_load_unchanged() {
    let (model, _) = fit_seed_lstm(&set(80, 9), &[], &config(1, 1), &mut |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lstm.safetensors");
    model.save(&path).unwrap();
    let back = SeedLstm::load(&path).unwrap();
    assert_eq!(back, model);
    // PyTorch's init: every value of the fresh layers within ±1/8 moved by one epoch of Adam
    // (at most ~lr per step): nothing near the old bound ±1 of other schemes.
    assert!(model
        .named()
        .iter()
        .all(|(_, _, d)| d.iter().all(|v| v.abs() < 0.2)));
}

#[test]
fn one_class_only_is_refused() {
    let only_bg: Vec<SeedSample> = set(30, 1).into_iter().filter(|s| !s.1).collect();
    let e = fit_seed_lstm(&only_bg, &[], &config(1, 1), &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("both classes"), "{e}");
}
