//! Config errors and the checks every block config shares.
//!
//! Why: configs are validated once, at load, and a scenario author wants to see every problem of a
//! file in one go, not the first one per run. So each config's `validate` returns all its problems
//! as [`ConfigError`]s naming the offending key (relative to the config, dotted for nested tables);
//! the scenario loader prefixes the table the config sits in ([`ConfigError::within`]). Cores'
//! constructors run the same validation and refuse to build from a bad config ([`InvalidConfig`]),
//! so no core ever meets a value it cannot handle.

/// One problem with one config value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{key}`: {reason}")]
pub struct ConfigError {
    /// The offending key, relative to the config and dotted for nested tables
    /// (e.g. `"epsilon"`, `"reference.frequency_rad_s"`).
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

impl ConfigError {
    /// An error for `key`.
    #[must_use]
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The same error with its key placed under `parent` (`"epsilon"` within `"actuator"` becomes
    /// `"actuator.epsilon"`).
    #[must_use]
    pub fn within(mut self, parent: &str) -> Self {
        if !parent.is_empty() {
            self.key = format!("{parent}.{}", self.key);
        }
        self
    }
}

/// A config failed validation: every problem found, in field order.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid config: {}", join(.errors))]
pub struct InvalidConfig {
    /// The problems; never empty.
    pub errors: Vec<ConfigError>,
}

fn join(errors: &[ConfigError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

/// `Ok(())` when `errors` is empty, the [`InvalidConfig`] otherwise (what constructors return).
pub(crate) fn into_result(errors: Vec<ConfigError>) -> Result<(), InvalidConfig> {
    if errors.is_empty() {
        Ok(())
    } else {
        Err(InvalidConfig { errors })
    }
}

/// Collects the problems of one config. Each check reports at most one error per key: a
/// non-finite value is reported as such, and only a finite one is checked against its range.
#[derive(Debug, Default)]
pub(crate) struct Checks {
    errors: Vec<ConfigError>,
}

impl Checks {
    /// The collected problems.
    pub(crate) fn finish(self) -> Vec<ConfigError> {
        self.errors
    }

    /// Records an error for `key`.
    pub(crate) fn fail(&mut self, key: &str, reason: &str) {
        self.errors.push(ConfigError::new(key, reason));
    }

    /// Appends the errors of a nested config, placed under `parent`.
    pub(crate) fn nested(&mut self, parent: &str, errors: Vec<ConfigError>) {
        self.errors
            .extend(errors.into_iter().map(|e| e.within(parent)));
    }

    /// `v` must be finite; returns whether it is.
    pub(crate) fn finite(&mut self, key: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.fail(key, &format!("must be a finite number, got {v}"));
            false
        }
    }

    /// `v` must be finite and satisfy `ok`; `reason` says what `ok` demands.
    pub(crate) fn finite_and(&mut self, key: &str, v: f64, ok: bool, reason: &str) {
        if self.finite(key, v) && !ok {
            self.fail(key, &format!("{reason}, got {v}"));
        }
    }

    /// `v` must be finite and > 0.
    pub(crate) fn positive(&mut self, key: &str, v: f64) {
        self.finite_and(key, v, v > 0.0, "must be > 0");
    }

    /// `v` must be finite and ≥ 0.
    pub(crate) fn non_negative(&mut self, key: &str, v: f64) {
        self.finite_and(key, v, v >= 0.0, "must be >= 0");
    }

    /// `v` must be finite and nonzero.
    pub(crate) fn nonzero(&mut self, key: &str, v: f64) {
        self.finite_and(key, v, v != 0.0, "must be nonzero");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_display_the_key_and_nest() {
        let e = ConfigError::new("frequency_rad_s", "must be >= 0").within("reference");
        assert_eq!(e.key, "reference.frequency_rad_s");
        assert_eq!(e.to_string(), "`reference.frequency_rad_s`: must be >= 0");
        let all = InvalidConfig {
            errors: vec![e, ConfigError::new("gamma", "must be > 0")],
        };
        assert_eq!(
            all.to_string(),
            "invalid config: `reference.frequency_rad_s`: must be >= 0; `gamma`: must be > 0"
        );
    }

    #[test]
    fn checks_report_one_error_per_key() {
        let mut c = Checks::default();
        c.positive("a", f64::NAN);
        c.positive("b", 0.0);
        c.non_negative("c", 0.0);
        c.nonzero("d", 0.0);
        let keys: Vec<_> = c.finish().into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["a", "b", "d"]);
    }
}
