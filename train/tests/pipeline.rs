//! A tiny end-to-end training run: recorded simulator data in, loadable weights files out,
//! resumable, and continuable from a weights file.

use mmae_sim::World;
use mmae_sim::dataset::{Dataset, DatasetReader};
use mmae_sim::record::{self, RecordConfig};
use mmae_train::config::TrainConfig;
use mmae_train::pipeline::{Pipeline, Silent, Stage, Target};

fn recorded(world: &str, seconds: f64, seed: u64) -> Dataset {
    let world = World::resolve(world).unwrap();
    let config = RecordConfig { duration_s: seconds, seed, ..Default::default() };
    let (_, bytes) = record::record(&world, &config, None, Vec::new(), |_| {}).unwrap();
    let mut reader = DatasetReader::open(&bytes[..]).unwrap();
    let header = reader.header().clone();
    let frames = reader.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    Dataset { header, frames }
}

fn tiny_config() -> TrainConfig {
    TrainConfig::from_toml(
        r#"
        seed = 3
        [laser_rbm]
        hidden = 24
        max_epochs = 2
        [laser_rbm.pcd]
        chains = 20
        batch_size = 20
        [command_rbm]
        hidden = 6
        max_epochs = 2
        [command_rbm.pcd]
        chains = 20
        batch_size = 20
        [joint_rbm]
        hidden = 32
        max_epochs = 2
        [joint_rbm.pcd]
        chains = 20
        batch_size = 20
        [finetune]
        max_epochs = 3
        batch_size = 20
        "#,
    )
    .unwrap()
}

#[test]
fn tiny_pipeline_trains_exports_and_resumes() {
    let out = tempfile::tempdir().unwrap();
    let pre = [recorded("endless", 60.0, 1)];
    let fine = [recorded("short", 60.0, 2)];
    let pipeline = Pipeline {
        config: tiny_config(),
        out: out.path().to_path_buf(),
        pretrain_data: &pre,
        finetune_data: &fine,
        init: None,
        targets: Target::ALL.to_vec(),
    };
    let report = pipeline.run(Stage::All, &mut Silent).unwrap();
    assert_eq!(report.rbms.len(), 3);
    assert_eq!(report.finetune.len(), 3);
    // 600 frames, 17 % held out: 498 training frames -> 494 windows, 102 -> 98.
    assert_eq!(report.pretrain_windows, (494, 98));
    for target in Target::ALL {
        let model = mmae_weights::load_path(out.path().join(format!("{}.mmae", target.stem()))).unwrap();
        assert_eq!(Target::of_model(&model), target);
        assert_eq!(model.hidden_sizes(), Some((24, 6, 32)));
        assert!(model.metadata.validation_errors.iter().any(|(k, v)| k == "command_newest" && v.is_finite()));
        assert_eq!(model.metadata.dataset_digests, vec![pre[0].digest(), fine[0].digest()]);
    }
    assert!(out.path().join("report.json").exists());

    // Run again: every stage resumes from its finished checkpoint, and the result is the same.
    let first = std::fs::read(out.path().join("smae.mmae")).unwrap();
    let again = pipeline.run(Stage::All, &mut Silent).unwrap();
    assert_eq!(again.finetune[1].epochs.len(), report.finetune[1].epochs.len());
    let second = std::fs::read(out.path().join("smae.mmae")).unwrap();
    assert_eq!(model_payload(&first), model_payload(&second));

    // Continue fine-tuning the SMAE on other data.
    let robot = [recorded("short", 40.0, 9)];
    let init = mmae_weights::load_path(out.path().join("smae.mmae")).unwrap();
    let out2 = tempfile::tempdir().unwrap();
    let cont = Pipeline {
        config: tiny_config(),
        out: out2.path().to_path_buf(),
        pretrain_data: &[],
        finetune_data: &robot,
        init: Some(init.clone()),
        targets: vec![],
    };
    let report = cont.run(Stage::Finetune, &mut Silent).unwrap();
    assert_eq!(report.finetune.len(), 1);
    let tuned = mmae_weights::load_path(out2.path().join("smae.mmae")).unwrap();
    assert_eq!(tuned.normalisation, init.normalisation);
}

/// The model without the creation time, which differs between runs.
fn model_payload(bytes: &[u8]) -> Vec<f32> {
    let m = mmae_weights::from_bytes(bytes).unwrap();
    m.layers.iter().flat_map(|l| l.weights.iter().chain(&l.bias).copied()).collect()
}

#[test]
fn finetune_without_pretraining_says_what_is_missing() {
    let out = tempfile::tempdir().unwrap();
    let fine = [recorded("short", 20.0, 2)];
    let pipeline = Pipeline {
        config: tiny_config(),
        out: out.path().to_path_buf(),
        pretrain_data: &[],
        finetune_data: &fine,
        init: None,
        targets: Target::ALL.to_vec(),
    };
    let err = pipeline.run(Stage::Finetune, &mut Silent).unwrap_err().to_string();
    assert!(err.contains("pretrained.rbms"), "{err}");
}
