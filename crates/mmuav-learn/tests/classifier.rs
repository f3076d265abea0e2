//! The attention-LSTM classifier on a synthetic separable task, persistence, determinism.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use mmuav_core::features::ClusterSeq;
use mmuav_learn::{
    Classifier, ClassifierConfig, ClassifierTrainConfig, FeatureSet, LearnError, Schedule,
    TrainEvent,
};

fn accuracy(p: &[f32], labels: &[bool]) -> f64 {
    p.iter()
        .zip(labels)
        .filter(|(p, l)| (**p >= 0.5) == **l)
        .count() as f64
        / p.len() as f64
}

#[test]
fn learns_uav_vs_clutter_and_survives_save_load() {
    let data = common::cluster_dataset(1, 800);
    let train = ClassifierTrainConfig {
        schedule: Schedule {
            epochs: 10,
            seed: 3,
            ..Schedule::default()
        },
        ..ClassifierTrainConfig::default()
    };
    let mut last_val = None;
    let mut n_batches = 0;
    let clf = Classifier::fit(
        &data,
        &ClassifierConfig::default(),
        &train,
        &mut |e| match e {
            TrainEvent::Epoch(r) => last_val = r.val_metrics,
            TrainEvent::Batch { .. } => n_batches += 1,
            _ => {}
        },
    )
    .unwrap();
    assert!(n_batches > 0);
    let val = last_val.unwrap();
    assert!(val.accuracy >= 0.95, "validation {val:?}");

    let test = common::cluster_dataset(2, 400);
    let seqs: Vec<ClusterSeq> = test.iter().map(|s| s.0.clone()).collect();
    let labels: Vec<bool> = test.iter().map(|s| s.1).collect();
    let p = clf.predict(&seqs).unwrap();
    assert!(p.iter().all(|p| (0.0..=1.0).contains(p)));
    let acc = accuracy(&p, &labels);
    assert!(acc >= 0.95, "test accuracy {acc}");

    // Time reversal and rotation about z keep the labels.
    let rev: Vec<ClusterSeq> = seqs.iter().map(ClusterSeq::reversed).collect();
    let rot: Vec<ClusterSeq> = seqs.iter().map(|s| s.rotated_z(2.0)).collect();
    assert!(accuracy(&clf.predict(&rev).unwrap(), &labels) >= 0.95);
    assert!(accuracy(&clf.predict(&rot).unwrap(), &labels) >= 0.95);

    // Attention weights on a batch of mixed lengths: sum 1 over real steps, 0 on padding.
    let mut mixed = seqs[..4].to_vec();
    for (k, s) in mixed.iter_mut().enumerate() {
        let n = 20 - 5 * k;
        s.times.truncate(n);
        s.frames.truncate(n);
    }
    let att = clf.attention_weights(&mixed).unwrap();
    for (k, w) in att.iter().enumerate() {
        let n = 20 - 5 * k;
        assert_eq!(w.len(), 20);
        assert!((w[..n].iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!(w[n..].iter().all(|&x| x == 0.0));
    }
    // Batched prediction equals one-by-one prediction of the padded ones.
    let single: Vec<f32> = mixed
        .iter()
        .map(|s| clf.predict(std::slice::from_ref(s)).unwrap()[0])
        .collect();
    let batched = clf.predict(&mixed).unwrap();
    for (a, b) in single.iter().zip(&batched) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
    assert_eq!(clf.predict(&[ClusterSeq::default()]).unwrap(), vec![0.0]);

    // Save -> load -> identical predictions.
    let dir = tempfile::tempdir().unwrap();
    clf.save(dir.path()).unwrap();
    let back = Classifier::load(dir.path()).unwrap();
    assert_eq!(back.predict(&seqs).unwrap(), p);
    assert_eq!(back.config(), clf.config());

    // Broken files: errors name them.
    let w = dir.path().join("classifier.safetensors");
    let bytes = std::fs::read(&w).unwrap();
    std::fs::write(&w, &bytes[..bytes.len() / 2]).unwrap();
    let e = Classifier::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::Safetensors { .. }), "{e}");
    assert!(e.to_string().contains("classifier.safetensors"), "{e}");
    std::fs::remove_file(&w).unwrap();
    let e = Classifier::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::Io { .. }) && e.to_string().contains("classifier.safetensors"));
    // A config asking for other shapes than the weights hold.
    clf.save(dir.path()).unwrap();
    let j = dir.path().join("classifier.json");
    let text = std::fs::read_to_string(&j)
        .unwrap()
        .replace("\"hidden\": 32", "\"hidden\": 16");
    std::fs::write(&j, text).unwrap();
    let e = Classifier::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::BadTensor { .. }), "{e}");
    assert!(e.to_string().contains("classifier.safetensors") && e.to_string().contains("lstm"));
    std::fs::write(&j, "{").unwrap();
    let e = Classifier::load(dir.path()).unwrap_err();
    assert!(matches!(e, LearnError::Json { .. }) && e.to_string().contains("classifier.json"));
}

#[test]
fn same_seed_same_model() {
    let data = common::cluster_dataset(5, 240);
    let cfg = ClassifierConfig {
        features: FeatureSet::Original,
        hidden: 16,
        attention: 8,
        head_hidden: 8,
    };
    let train = ClassifierTrainConfig {
        schedule: Schedule {
            epochs: 2,
            batch_size: 32,
            seed: 9,
            ..Schedule::default()
        },
        ..ClassifierTrainConfig::default()
    };
    let fit = || Classifier::fit(&data, &cfg, &train, &mut |_| {}).unwrap();
    let (a, b) = (fit(), fit());
    let seqs: Vec<ClusterSeq> = data.iter().map(|s| s.0.clone()).collect();
    assert_eq!(a.predict(&seqs).unwrap(), b.predict(&seqs).unwrap());
    assert_eq!(a.norm(), b.norm());
    let other = Classifier::fit(
        &data,
        &cfg,
        &ClassifierTrainConfig {
            schedule: Schedule {
                seed: 10,
                ..train.schedule.clone()
            },
            ..train.clone()
        },
        &mut |_| {},
    )
    .unwrap();
    assert_ne!(a.predict(&seqs).unwrap(), other.predict(&seqs).unwrap());
}

#[test]
fn rejects_single_class_and_bad_config() {
    let data: Vec<_> = common::cluster_dataset(6, 40)
        .into_iter()
        .filter(|s| !s.1)
        .collect();
    let e = Classifier::fit(
        &data,
        &ClassifierConfig::default(),
        &ClassifierTrainConfig::default(),
        &mut |_| {},
    );
    assert!(matches!(e, Err(LearnError::Data(_))));
    let bad = ClassifierTrainConfig {
        schedule: Schedule {
            val_fraction: 1.5,
            ..Schedule::default()
        },
        ..ClassifierTrainConfig::default()
    };
    let e = Classifier::fit(&data, &ClassifierConfig::default(), &bad, &mut |_| {});
    assert!(matches!(e, Err(LearnError::Config(_))));
}
