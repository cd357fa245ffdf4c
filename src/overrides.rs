//! Changes to a scenario's text before it is loaded: a dotted key set to a TOML value, or removed.
//! `aeroloop margin --set/--unset` and the study manifests' variants (`set`, `unset`) edit the
//! scenario this way, so a variant is its base scenario plus the keys it names.

/// One `--set KEY=VALUE` (a dotted key into the scenario's tables, `name[k]` for the k-th table
/// of an array of tables; a TOML value) or, with no value, an `--unset KEY`.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// The dotted key, e.g. `controller.l1.gamma`.
    pub key: String,
    /// The value (`None`: remove the key).
    pub value: Option<toml::Value>,
}

impl Override {
    /// Parses `KEY=VALUE` (`VALUE` as TOML: `1e4`, `"text"`, `{ kind = "x" }`, `[1, 2]`).
    pub fn set(s: &str) -> Result<Self, String> {
        let (key, value) = s
            .split_once('=')
            .ok_or_else(|| format!("--set {s:?}: write KEY=VALUE, e.g. controller.l1.gamma=1e4"))?;
        let key = key.trim();
        let parsed: toml::Table =
            format!("v = {}", value.trim())
                .parse()
                .map_err(|e: toml::de::Error| {
                    format!("--set {key}: the value is not TOML: {}", e.message())
                })?;
        let value = parsed
            .get("v")
            .cloned()
            .ok_or_else(|| format!("--set {key}: no value"))?;
        Ok(Override {
            key: key.to_string(),
            value: Some(value),
        })
    }

    /// `--unset KEY`.
    #[must_use]
    pub fn unset(key: &str) -> Self {
        Override {
            key: key.trim().to_string(),
            value: None,
        }
    }
}

/// The scenario `original` with each override applied in order; a key whose parent tables do not
/// exist is refused (a typo would otherwise add a table the loader refuses far from its cause),
/// as is unsetting a key that is not there.
pub fn apply_overrides(original: &str, overrides: &[Override]) -> Result<String, String> {
    let mut doc: toml::Table = original
        .parse()
        .map_err(|e: toml::de::Error| format!("the scenario's TOML: {e}"))?;
    for o in overrides {
        let parts: Vec<&str> = o.key.split('.').collect();
        let (last, parents) = parts
            .split_last()
            .filter(|(l, _)| !l.is_empty())
            .ok_or_else(|| format!("--set/--unset {:?}: an empty key", o.key))?;
        let mut table = &mut doc;
        for (i, p) in parents.iter().enumerate() {
            // `name[k]` is the k-th table of an array of tables (`[[estimator.ident]]`), spelt as
            // the loader's errors spell it.
            let (name, index) = split_index(p);
            let value = table.get_mut(name);
            let found = match (value, index) {
                (Some(toml::Value::Table(t)), None) => Some(t),
                (Some(toml::Value::Array(a)), Some(k)) => match a.get_mut(k) {
                    Some(toml::Value::Table(t)) => Some(t),
                    _ => None,
                },
                _ => None,
            };
            table = found.ok_or_else(|| {
                format!(
                    "--set/--unset {}: the scenario has no table [{}]",
                    o.key,
                    parts[..=i].join(".")
                )
            })?;
        }
        match &o.value {
            Some(v) => {
                table.insert((*last).to_string(), v.clone());
            }
            None => {
                if table.remove(*last).is_none() {
                    return Err(format!("--unset {}: the scenario has no such key", o.key));
                }
            }
        }
    }
    toml::to_string(&doc).map_err(|e| format!("the scenario's TOML: {e}"))
}

/// `ident[0]` → (`ident`, Some(0)); anything else is a plain key.
fn split_index(part: &str) -> (&str, Option<usize>) {
    part.strip_suffix(']')
        .and_then(|head| head.split_once('['))
        .and_then(|(name, k)| k.parse().ok().map(|k| (name, Some(k))))
        .unwrap_or((part, None))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_set_and_unset_keys_and_refuse_what_is_not_there() {
        let text =
            "[controller]\nkind = \"l1\"\n[controller.l1]\ngamma = 100000.0\nlipschitz = 3.0\n";
        let out = apply_overrides(
            text,
            &[
                Override::set("controller.l1.gamma=1e4").expect("parses"),
                Override::set("controller.l1.filter = { kind = \"first_order\" }").expect("parses"),
                Override::unset("controller.l1.lipschitz"),
            ],
        )
        .expect("applied");
        let doc: toml::Table = out.parse().expect("toml");
        let l1 = &doc["controller"]["l1"];
        assert_eq!(l1["gamma"].as_float(), Some(1e4));
        assert_eq!(l1["filter"]["kind"].as_str(), Some("first_order"));
        assert!(l1.get("lipschitz").is_none());
        let e = apply_overrides(
            text,
            &[Override::set("controler.l1.gamma=1").expect("parses")],
        )
        .expect_err("refused");
        assert!(e.contains("[controler]"), "{e}");
        let e = apply_overrides(text, &[Override::unset("controller.l1.k")]).expect_err("refused");
        assert!(e.contains("controller.l1.k"), "{e}");
        assert!(Override::set("controller.l1.gamma").is_err());
        assert!(Override::set("controller.l1.gamma=[1,").is_err());
    }

    #[test]
    fn an_indexed_key_reaches_into_an_array_of_tables_and_a_missing_index_is_refused() {
        let text = "[[estimator.ident]]\noutput = 1\n[[estimator.ident]]\noutput = 6\n";
        let out = apply_overrides(
            text,
            &[Override::set("estimator.ident[1].na=1").expect("parses")],
        )
        .expect("applied");
        let doc: toml::Table = out.parse().expect("toml");
        let ident = doc["estimator"]["ident"].as_array().expect("array");
        assert_eq!(ident[1]["na"].as_integer(), Some(1));
        assert!(ident[0].get("na").is_none());
        for key in [
            "estimator.ident[2].na=1",
            "estimator.ident.na=1",
            "estimator[0].na=1",
        ] {
            let e =
                apply_overrides(text, &[Override::set(key).expect("parses")]).expect_err("refused");
            assert!(e.contains("has no table"), "{key}: {e}");
        }
    }
}
