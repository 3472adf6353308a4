//! Test support: whether a documented configuration names every key of its struct.
//!
//! `serde(default)` fills in a key the documentation leaves out, so parsing the documented
//! defaults back cannot tell that one is missing; comparing the key sets can.

use std::collections::BTreeSet;

/// Every key of `table` as a dotted path (`limits.max_linear_mps`); a table is no key.
pub(crate) fn key_paths(table: &toml::Table) -> BTreeSet<String> {
    let mut keys = BTreeSet::new();
    for (key, value) in table {
        match value {
            toml::Value::Table(t) => keys.extend(key_paths(t).into_iter().map(|k| format!("{key}.{k}"))),
            _ => _ = keys.insert(key.clone()),
        }
    }
    keys
}

/// Panics unless `documented` (TOML) names exactly the keys `defaults` serializes to, naming
/// the keys left out and the keys it has too many; returns the keys.
pub(crate) fn assert_documents_every_key(defaults: &impl serde::Serialize, documented: &str) -> BTreeSet<String> {
    let Ok(toml::Value::Table(config)) = toml::Value::try_from(defaults) else {
        panic!("the configuration does not serialize to a TOML table");
    };
    let config = key_paths(&config);
    let documented = key_paths(&documented.parse::<toml::Table>().expect("the documented defaults are TOML"));
    let undocumented: Vec<_> = config.difference(&documented).collect();
    let unknown: Vec<_> = documented.difference(&config).collect();
    assert!(undocumented.is_empty() && unknown.is_empty(), "undocumented: {undocumented:?}, unknown: {unknown:?}");
    config
}
