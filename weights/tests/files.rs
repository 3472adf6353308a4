//! Saving and loading `.mmae` files on disk.
#![cfg(feature = "std")]

use mmae_weights::{LoadError, Model, ModelKind, SaveError, load_path, save_path, to_bytes};

#[test]
fn save_then_load() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mmae.mmae");
    let model = Model::random(ModelKind::Mmae, false, (8, 4, 3), 1);
    save_path(&path, &model).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), to_bytes(&model).unwrap());
    assert_eq!(load_path(&path).unwrap(), model);
}

#[test]
fn save_replaces_and_leaves_no_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.mmae");
    let first = Model::random(ModelKind::Smae, false, (4, 2, 2), 1);
    let second = Model::random(ModelKind::Smae, true, (6, 3, 2), 2);
    save_path(&path, &first).unwrap();
    save_path(&path, &second).unwrap();
    assert_eq!(load_path(&path).unwrap(), second);
    let names: Vec<_> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert_eq!(names, ["model.mmae"]);
}

#[test]
fn concurrent_saves_to_one_path_leave_a_whole_model() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.mmae");
    let models: Vec<_> = (0..4).map(|seed| Model::random(ModelKind::Mmae, false, (4, 2, 2), seed)).collect();
    std::thread::scope(|s| {
        for model in &models {
            let path = &path;
            s.spawn(move || save_path(path, model).unwrap());
        }
    });
    let loaded = load_path(&path).unwrap();
    assert!(models.contains(&loaded));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn an_invalid_model_is_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.mmae");
    let good = Model::random(ModelKind::Mmae, false, (4, 2, 2), 1);
    save_path(&path, &good).unwrap();
    let mut bad = good.clone();
    bad.normalisation.laser_std = 0.0;
    assert!(matches!(save_path(&path, &bad), Err(SaveError::Invalid(_))));
    assert_eq!(load_path(&path).unwrap(), good);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn io_errors_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.mmae");
    let err = load_path(&missing).unwrap_err();
    assert!(matches!(err, LoadError::Io { .. }));
    assert!(err.to_string().contains("missing.mmae"), "{err}");

    let model = Model::random(ModelKind::Mmae, false, (4, 2, 2), 1);
    let nowhere = dir.path().join("no-such-folder").join("m.mmae");
    let err = save_path(&nowhere, &model).unwrap_err();
    assert!(matches!(err, SaveError::Io { .. }));
    assert!(err.to_string().contains("no-such-folder"), "{err}");

    let err = save_path(dir.path().join(".."), &model).unwrap_err();
    assert!(matches!(err, SaveError::Io { .. }), "{err}");
}

#[test]
fn damaged_file_on_disk_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.mmae");
    let model = Model::random(ModelKind::Mmae, false, (4, 2, 2), 1);
    save_path(&path, &model).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() - 10);
    std::fs::write(&path, &bytes).unwrap();
    assert!(matches!(load_path(&path), Err(LoadError::Truncated { .. })));
}

#[test]
fn every_model_in_the_repository_loads_as_the_kind_its_name_says() {
    use mmae_weights::shipped::{Shipped, paper_recipe_path, workspace_path};
    for model in Shipped::ALL {
        for path in [workspace_path(model), paper_recipe_path(model)] {
            let loaded = load_path(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!((loaded.kind, loaded.frame_dropout), model.kind(), "{}", path.display());
            assert_eq!((loaded.beams, loaded.sequence_length), (181, 5), "{}", path.display());
        }
    }
}

#[test]
fn the_shipped_models_are_stored_compacted_and_found_by_the_resolver() {
    use mmae_weights::ElementType;
    use mmae_weights::shipped::{Shipped, path, workspace_path};
    for model in Shipped::ALL {
        let file = workspace_path(model);
        // The resolver finds the checkout's copy (from here, the crate's folder, or through
        // the compile-time path); an installed copy is not looked at before it.
        let found = path(model).unwrap();
        assert_eq!(std::fs::canonicalize(&found).unwrap(), std::fs::canonicalize(&file).unwrap());
        let loaded = load_path(&file).unwrap();
        // `mmae weights compact` stored the large matrices as halves: each shipped model has
        // its laser encoder (1358 x 905) in f16 and is smaller on disk than in f32.
        let laser_encoder = loaded.layer(mmae_weights::LASER_ENCODER).unwrap();
        assert_eq!(laser_encoder.element_type(), Some(ElementType::F16), "{}", file.display());
        let f32_bytes: usize = loaded.layers.iter().map(|l| 4 * l.weights.len()).sum();
        assert!(loaded.stored_weight_bytes() < f32_bytes, "{}", file.display());
        assert_eq!(std::fs::metadata(&file).unwrap().len() as usize, to_bytes(&loaded).unwrap().len());
    }
}
