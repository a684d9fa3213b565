//! Value checks that record every problem with its dotted key path.

/// Collects problems while the sections check their values; the loader turns them into a
/// [`crate::ConfigError`] naming the file that set each key.
#[derive(Debug, Default)]
pub struct Checker {
    path: Vec<String>,
    problems: Vec<(String, String)>,
}

/// A section of the config that can check its own values once, at start-up.
pub trait Validate {
    fn validate(&self, check: &mut Checker);
}

impl Checker {
    /// Checks a nested section under `key`.
    pub fn section(&mut self, key: &str, section: &dyn Validate) {
        self.path.push(key.to_owned());
        section.validate(self);
        self.path.pop();
    }

    /// The full dotted path of `key` inside the current section.
    pub fn key_path(&self, key: &str) -> String {
        let mut path = self.path.join(".");
        if !key.is_empty() {
            if !path.is_empty() {
                path.push('.');
            }
            path.push_str(key);
        }
        path
    }

    pub fn fail(&mut self, key: &str, message: impl Into<String>) {
        let path = self.key_path(key);
        self.problems.push((path, message.into()));
    }

    /// `value` must be finite and > 0; `unit` reads like "metres" or "Hz".
    pub fn positive(&mut self, key: &str, value: f64, unit: &str) {
        if !(value.is_finite() && value > 0.0) {
            self.fail(key, format!("expected {unit} > 0, got {value}"));
        }
    }

    /// `value` must be finite and >= 0.
    pub fn non_negative(&mut self, key: &str, value: f64, unit: &str) {
        if !(value.is_finite() && value >= 0.0) {
            self.fail(key, format!("expected {unit} >= 0, got {value}"));
        }
    }

    /// `value` must lie in `[low, high]`.
    pub fn within(&mut self, key: &str, value: f64, low: f64, high: f64, unit: &str) {
        if !(value.is_finite() && value >= low && value <= high) {
            self.fail(
                key,
                format!("expected {unit} in [{low}, {high}], got {value}"),
            );
        }
    }

    /// `value` must be a whole number >= 1.
    pub fn at_least_one(&mut self, key: &str, value: u64, what: &str) {
        if value == 0 {
            self.fail(key, format!("expected {what} >= 1, got 0"));
        }
    }

    pub fn into_problems(self) -> Vec<(String, String)> {
        self.problems
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Inner {
        size: f64,
    }
    impl Validate for Inner {
        fn validate(&self, check: &mut Checker) {
            check.positive("size", self.size, "metres");
        }
    }

    #[test]
    fn nested_sections_name_the_full_key() {
        let mut check = Checker::default();
        check.section("planner", &Inner { size: -3.0 });
        check.section("mapping", &Inner { size: 1.0 });
        assert_eq!(
            check.into_problems(),
            vec![(
                "planner.size".to_owned(),
                "expected metres > 0, got -3".to_owned()
            )]
        );
    }

    #[test]
    fn nan_is_never_positive() {
        let mut check = Checker::default();
        check.positive("x", f64::NAN, "metres");
        check.within("y", f64::NAN, 0.0, 1.0, "a fraction");
        assert_eq!(check.into_problems().len(), 2);
    }
}
