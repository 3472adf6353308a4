//! The paper's complex world, which the repository does not hold: it lies beside the checkout in
//! `../shared/worlds/` (its README describes it). Tests that need it find it here, and skip or
//! fail through one rule, [`complex_yaml_for_test`].

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// Where the paper's complex world is expected: `../shared/worlds/complex.yaml` beside the
/// workspace (the path this crate was built from).
pub const COMPLEX_YAML: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/worlds/complex.yaml");

/// The paper's complex world for the test named `test`, if it is there.
///
/// When it is absent, outside CI the test is skipped: this says so on standard error and returns
/// `None`, and the test returns. Under CI (the environment variable `CI` set to anything but
/// empty, `false` or `0`, as CI services and `.ci/run` set it) it panics instead, so a CI run
/// never passes by skipping.
///
/// ```no_run
/// let Some(yaml) = mmae_sim::shared_worlds::complex_yaml_for_test("my_test") else { return };
/// let world = mmae_sim::World::load(&yaml).unwrap();
/// ```
pub fn complex_yaml_for_test(test: &str) -> Option<PathBuf> {
    found_or_skipped(Path::new(COMPLEX_YAML), test, is_ci(std::env::var_os("CI").as_deref()))
}

/// Whether a value of the `CI` environment variable means a CI run.
fn is_ci(value: Option<&OsStr>) -> bool {
    value.is_some_and(|v| !v.is_empty() && v != "false" && v != "0")
}

fn found_or_skipped(path: &Path, test: &str, ci: bool) -> Option<PathBuf> {
    if path.exists() {
        return Some(path.to_path_buf());
    }
    if ci {
        panic!(
            "{test}: the paper's complex world is not at {} (CI is set, so the test fails rather than skips)",
            path.display()
        );
    }
    eprintln!("skipped {test}: the paper's complex world is not at {}", path.display());
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const ABSENT: &str = "/nonexistent/shared/worlds/complex.yaml";

    #[test]
    fn a_world_that_is_there_is_found_in_ci_or_not() {
        let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
        assert_eq!(found_or_skipped(&here, "t", false), Some(here.clone()));
        assert_eq!(found_or_skipped(&here, "t", true), Some(here));
    }

    #[test]
    fn an_absent_world_skips_outside_ci() {
        assert_eq!(found_or_skipped(Path::new(ABSENT), "t", false), None);
    }

    #[test]
    #[should_panic(expected = "the_test: the paper's complex world is not at /nonexistent/shared/worlds/complex.yaml")]
    fn an_absent_world_fails_under_ci() {
        found_or_skipped(Path::new(ABSENT), "the_test", true);
    }

    #[test]
    fn ci_is_any_value_but_empty_false_or_0() {
        for (value, ci) in [(None, false), (Some(""), false), (Some("false"), false), (Some("0"), false)] {
            assert_eq!(is_ci(value.map(OsStr::new)), ci, "{value:?}");
        }
        for value in ["true", "1", "yes", "github-actions"] {
            assert!(is_ci(Some(OsStr::new(value))), "{value}");
        }
    }
}
