//! Range and consistency checks that run after a file has parsed.
//!
//! serde catches unknown keys and wrong types; it cannot know that a mass must be positive or that a
//! release threshold must sit inside its engage threshold. Every config type implements [`Validate`]
//! and reports each violation with the dotted key it belongs to, so an operator reading
//! `robot.toml: motor.lag_s: 0.5 is outside [0.001, 0.2]` knows exactly what to edit.

use std::fmt::Display;

/// A config type that can check its own values.
pub trait Validate {
    /// Record every violation in `v`; keys are relative to this value (the caller adds the prefix).
    fn validate(&self, v: &mut Validator);
}

/// One failed check: the dotted key and why it was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    pub key: String,
    pub reason: String,
}

/// Collects violations while walking a config tree, tracking the dotted key prefix.
#[derive(Debug, Default)]
pub struct Validator {
    prefix: Vec<String>,
    violations: Vec<Violation>,
}

impl Validator {
    pub fn new() -> Self {
        Self::default()
    }

    /// The full dotted key of `name` under the current prefix.
    pub fn key(&self, name: &str) -> String {
        let mut k = self.prefix.join(".");
        if !name.is_empty() {
            if !k.is_empty() {
                k.push('.');
            }
            k.push_str(name);
        }
        k
    }

    /// Record a violation of `name` with a free-form reason.
    pub fn fail(&mut self, name: &str, reason: impl Display) {
        let key = self.key(name);
        self.violations.push(Violation {
            key,
            reason: reason.to_string(),
        });
    }

    /// `value` must be finite and inside `[lo, hi]`.
    pub fn range(&mut self, name: &str, value: f64, lo: f64, hi: f64) {
        if !value.is_finite() {
            self.fail(name, format!("{value} is not a finite number"));
        } else if value < lo || value > hi {
            self.fail(name, format!("{value} is outside [{lo}, {hi}]"));
        }
    }

    /// Integer `value` must be inside `[lo, hi]`.
    pub fn range_int<T: Into<i128> + Copy + Display>(&mut self, name: &str, value: T, lo: T, hi: T) {
        let (x, l, h) = (value.into(), lo.into(), hi.into());
        if x < l || x > h {
            self.fail(name, format!("{value} is outside [{lo}, {hi}]"));
        }
    }

    /// `value` must be finite and strictly positive.
    pub fn positive(&mut self, name: &str, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            self.fail(name, format!("{value} must be a finite number above 0"));
        }
    }

    /// `cond` must hold; `reason` says what was expected.
    pub fn ensure(&mut self, name: &str, cond: bool, reason: impl Display) {
        if !cond {
            self.fail(name, reason);
        }
    }

    /// Validate a nested value under `name`.
    pub fn section(&mut self, name: &str, value: &impl Validate) {
        self.prefix.push(name.to_string());
        value.validate(self);
        self.prefix.pop();
    }

    /// Validate each element of a list as `name[i]`.
    pub fn each<T: Validate>(&mut self, name: &str, items: &[T]) {
        for (i, item) in items.iter().enumerate() {
            self.section(&format!("{name}[{i}]"), item);
        }
    }

    pub fn violations(&self) -> &[Violation] {
        &self.violations
    }

    pub fn into_violations(self) -> Vec<Violation> {
        self.violations
    }
}

/// Run the checks of `value` and return what failed (empty when valid).
pub fn check(value: &impl Validate) -> Vec<Violation> {
    let mut v = Validator::new();
    value.validate(&mut v);
    v.into_violations()
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Inner {
        gain: f64,
    }
    impl Validate for Inner {
        fn validate(&self, v: &mut Validator) {
            v.positive("gain", self.gain);
        }
    }
    struct Outer {
        rate_hz: f64,
        inner: Inner,
        list: Vec<Inner>,
    }
    impl Validate for Outer {
        fn validate(&self, v: &mut Validator) {
            v.range("rate_hz", self.rate_hz, 1.0, 1000.0);
            v.section("inner", &self.inner);
            v.each("list", &self.list);
        }
    }

    #[test]
    fn nested_keys_are_dotted_and_indexed() {
        let o = Outer {
            rate_hz: 2000.0,
            inner: Inner { gain: -1.0 },
            list: vec![Inner { gain: 1.0 }, Inner { gain: f64::NAN }],
        };
        let keys: Vec<_> = check(&o).into_iter().map(|x| x.key).collect();
        assert_eq!(keys, ["rate_hz", "inner.gain", "list[1].gain"]);
    }

    #[test]
    fn valid_value_has_no_violations() {
        let o = Outer {
            rate_hz: 30.0,
            inner: Inner { gain: 1.0 },
            list: vec![],
        };
        assert!(check(&o).is_empty());
    }

    #[test]
    fn nan_is_refused_by_range() {
        let mut v = Validator::new();
        v.range("x", f64::NAN, 0.0, 1.0);
        assert_eq!(v.violations().len(), 1);
        assert!(v.violations()[0].reason.contains("not a finite"));
    }
}
