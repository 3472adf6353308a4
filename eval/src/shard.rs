//! Shards: a run's trial set split into N deterministic parts that run anywhere (a shell loop
//! over ssh, Slurm, a CI matrix) and join again into the results of one run.
//!
//! A run's trials are plain data, listed in a fixed order (settings, then poses); shard K of N
//! holds the trials whose place in that list is K-1 modulo N, so every shard gets a share of
//! every setting. A shard's JSON is the run's JSON with only its trials, each carrying its
//! `index` in the whole run, and a `shard` object; [`merge`] checks that the parts are shards of
//! one run and that together they hold every trial once, and gives that run's JSON.

use anyhow::{Context, Result, bail};
use serde_json::{Map, Value};
use std::str::FromStr;

/// Shard K of N (K from 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 1.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// Whether the trial at `place` in the run's list belongs to this shard.
    pub fn includes(&self, place: usize) -> bool {
        place % self.count == self.index - 1
    }

    /// The shard's JSON object: `{"index": K, "count": N, "trials_in_run": T}`.
    pub fn to_json(&self, trials_in_run: usize) -> Value {
        serde_json::json!({"index": self.index, "count": self.count, "trials_in_run": trials_in_run})
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("shard {s}: expected K/N with 1 <= K <= N, such as 2/4");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// The places in a run's list of `trials` trials that `shard` (all of them for `None`) holds.
pub fn places(trials: usize, shard: Option<Shard>) -> Vec<usize> {
    (0..trials).filter(|&k| shard.is_none_or(|s| s.includes(k))).collect()
}

/// One shard's part of a list of trial records: the records as JSON, each with its `index`
/// (its place in the whole list).
pub fn indexed_trials(records: impl IntoIterator<Item = (usize, Value)>) -> Vec<Value> {
    records
        .into_iter()
        .map(|(place, mut v)| {
            v["index"] = place.into();
            v
        })
        .collect()
}

/// Joins the trials of the shards' `lists` (each trial with its `index`) into the whole list of
/// `total` trials in order, the `index` fields removed; `what` names the list in errors.
pub fn join_trials(lists: &[&Vec<Value>], total: usize, what: &str) -> Result<Vec<Value>> {
    let mut joined: Vec<Option<Value>> = vec![None; total];
    for list in lists {
        for trial in list.iter() {
            let mut trial = trial.clone();
            let index = trial
                .as_object_mut()
                .and_then(|o| o.remove("index"))
                .and_then(|i| i.as_u64())
                .with_context(|| format!("{what}: a trial without its index (is this a shard's JSON?)"))?
                as usize;
            if index >= total {
                bail!("{what}: trial index {index} beyond the run's {total} trials");
            }
            if joined[index].replace(trial).is_some() {
                bail!("{what}: trial {index} is in two parts (the same shard given twice?)");
            }
        }
    }
    let missing: Vec<String> =
        joined.iter().enumerate().filter(|(_, t)| t.is_none()).map(|(k, _)| k.to_string()).collect();
    if !missing.is_empty() {
        bail!("{what}: trials {} are in none of the parts (a shard is missing)", missing.join(", "));
    }
    Ok(joined.into_iter().map(|t| t.expect("checked")).collect())
}

/// The shard object of a part, checked against the others' count and size.
fn shard_of(part: &Value, name: &str) -> Result<(Shard, usize)> {
    let s = part.get("shard").with_context(|| format!("{name}: no \"shard\" object, not the JSON of a shard"))?;
    let field = |k: &str| {
        s.get(k).and_then(Value::as_u64).map(|v| v as usize).with_context(|| format!("{name}: shard.{k} missing"))
    };
    Ok((Shard { index: field("index")?, count: field("count")? }, field("trials_in_run")?))
}

/// Merges the JSON of shards (`(name, value)`, name for errors) of one `mmae eval --json` run
/// or one `mmae eval paper` run (its results.json) into the JSON of the whole run.
pub fn merge(parts: &[(String, Value)]) -> Result<Value> {
    let Some((first_name, first)) = parts.first() else { bail!("nothing to merge: give the shards' JSON files") };
    let (shard, total) = shard_of(first, first_name)?;
    let mut seen = vec![false; shard.count];
    for (name, part) in parts {
        let (s, t) = shard_of(part, name)?;
        if s.count != shard.count || t != total {
            bail!("{name}: shard {s} of a run of {t} trials, but {first_name} is of {} shards of {total}", shard.count);
        }
        if std::mem::replace(&mut seen[s.index - 1], true) {
            bail!("{name}: shard {s} given twice");
        }
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        bail!("shard {}/{} is missing", k + 1, shard.count);
    }
    // Everything but the trials and their counts must be the same in every part.
    let strip = |v: &Value| -> Value {
        let mut v = v.clone();
        if let Some(o) = v.as_object_mut() {
            o.remove("shard");
            for k in ["trials", "successes", "poses"] {
                o.remove(k);
            }
            if let Some(groups) = o.get_mut("groups").and_then(Value::as_array_mut) {
                for g in groups {
                    if let Some(g) = g.as_object_mut() {
                        for k in ["trials", "successes", "trials_in_setting"] {
                            g.remove(k);
                        }
                    }
                }
            }
        }
        v
    };
    let common = strip(first);
    for (name, part) in &parts[1..] {
        if strip(part) != common {
            bail!("{name} has other settings than {first_name}: not shards of the same run");
        }
    }
    let mut merged = common;
    let trials_of = |v: &Value, name: &str| -> Result<Vec<Value>> {
        v.get("trials").and_then(Value::as_array).cloned().with_context(|| format!("{name}: no trials list"))
    };
    if let Some(groups) = merged.get_mut("groups").and_then(Value::as_array_mut) {
        // `mmae eval paper`: the run's list is the groups' trials one after another.
        let mut place = 0;
        for (g, group) in groups.iter_mut().enumerate() {
            let size = first["groups"][g]["trials_in_setting"]
                .as_u64()
                .with_context(|| format!("{first_name}: groups[{g}].trials_in_setting missing"))?
                as usize;
            let lists: Vec<Vec<Value>> =
                parts.iter().map(|(name, p)| trials_of(&p["groups"][g], name)).collect::<Result<_>>()?;
            let shifted: Vec<Vec<Value>> = lists
                .into_iter()
                .map(|l| {
                    l.into_iter()
                        .map(|mut t| {
                            let i = t["index"].as_u64().unwrap_or(u64::MAX);
                            t["index"] = i.wrapping_sub(place as u64).into();
                            t
                        })
                        .collect()
                })
                .collect();
            let refs: Vec<&Vec<Value>> = shifted.iter().collect();
            let trials = join_trials(&refs, size, &format!("groups[{g}]"))?;
            let successes = trials.iter().filter(|t| t["success"] == Value::Bool(true)).count();
            group["successes"] = successes.into();
            group["trials"] = trials.into();
            place += size;
        }
        if place != total {
            bail!("the groups hold {place} trials, the shards say {total}");
        }
    } else {
        let lists: Vec<Vec<Value>> = parts.iter().map(|(name, p)| trials_of(p, name)).collect::<Result<_>>()?;
        let refs: Vec<&Vec<Value>> = lists.iter().collect();
        let trials = join_trials(&refs, total, "trials")?;
        let successes = trials.iter().filter(|t| t["success"] == Value::Bool(true)).count();
        let o: &mut Map<String, Value> = merged.as_object_mut().context("a run's JSON is an object")?;
        o.insert("successes".into(), successes.into());
        o.insert("poses".into(), trials.len().into());
        o.insert("trials".into(), trials.into());
    }
    Ok(merged)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_split_every_trial_once() {
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["0/3", "4/3", "1", "a/b", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let shards: Vec<Vec<usize>> = (1..=3).map(|k| places(10, Some(Shard { index: k, count: 3 }))).collect();
        assert_eq!(shards[0], [0, 3, 6, 9]);
        let mut all: Vec<usize> = shards.concat();
        all.sort_unstable();
        assert_eq!(all, places(10, None));
    }

    #[test]
    fn merge_needs_every_shard_once_of_the_same_run() {
        let part = |k: usize, trials: Vec<(usize, bool)>, seed: u64| {
            let t: Vec<Value> = trials.iter().map(|&(i, s)| serde_json::json!({"index": i, "success": s})).collect();
            let mut v = serde_json::json!({"seed": seed, "trials": t, "successes": 0, "poses": t.len()});
            v["shard"] = Shard { index: k, count: 2 }.to_json(3);
            (format!("part{k}"), v)
        };
        let merged = merge(&[part(2, vec![(1, true)], 0), part(1, vec![(0, false), (2, true)], 0)]).unwrap();
        assert_eq!(
            merged,
            serde_json::json!({"seed": 0, "successes": 2, "poses": 3,
                "trials": [{"success": false}, {"success": true}, {"success": true}]})
        );
        assert!(merge(&[part(1, vec![(0, false), (2, true)], 0)]).unwrap_err().to_string().contains("2/2 is missing"));
        let e = merge(&[part(1, vec![(0, false), (2, true)], 0), part(2, vec![(1, true)], 5)]).unwrap_err();
        assert!(e.to_string().contains("other settings"), "{e}");
        let e = merge(&[part(1, vec![(0, false)], 0), part(2, vec![(1, true)], 0)]).unwrap_err();
        assert!(e.to_string().contains("trials 2 are in none"), "{e}");
    }
}
