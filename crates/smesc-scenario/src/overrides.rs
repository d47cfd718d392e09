//! Changing a scenario's keys from outside the file (`--set`, sweep grids, a study's variants):
//! the change is made to the keys as read ([`Scenario::document`]) and the result checked again,
//! so an override meets exactly the checks and error messages a value written in the file would.
//! The text is not parsed again.

use crate::error::ScenarioError;
use crate::scenario::Scenario;

/// Parses `KEY=VALUE` (e.g. `controller.mu=0.2`). The value is read as TOML (`0.2`, `[1, 2]`,
/// `"min"`), and as a plain string when it is not valid TOML (`min`).
pub fn parse_assignment(text: &str) -> Result<(String, toml::Value), String> {
    let (key, value) = text
        .split_once('=')
        .ok_or_else(|| format!("`{text}` is not KEY=VALUE (e.g. controller.mu=0.2)"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(format!(
            "`{text}`: the key must be a dotted name like controller.mu"
        ));
    }
    Ok((key.to_string(), parse_value(value.trim())))
}

/// Reads one TOML value, falling back to a string.
#[must_use]
pub fn parse_value(text: &str) -> toml::Value {
    let doc = format!("v = {text}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.into())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

impl Scenario {
    /// This scenario with the dotted keys set to the given values, checked as if written in the
    /// file. Tables on the way are created as needed.
    pub fn with_overrides(&self, sets: &[(String, toml::Value)]) -> Result<Self, ScenarioError> {
        let mut doc = self.document().clone();
        for (key, value) in sets {
            let mut parts: Vec<&str> = key.split('.').collect();
            let last = parts.pop().expect("split yields at least one part");
            let mut table = &mut doc;
            for part in parts {
                let entry = table
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                table = entry.as_table_mut().ok_or_else(|| ScenarioError::Invalid {
                    file: self.file.clone(),
                    key: crate::error::clip(key, crate::error::MAX_KEY_QUOTE),
                    message: crate::error::clip(
                        &format!("`{part}` is a value, not a table"),
                        crate::error::MAX_MESSAGE_LINE,
                    ),
                })?;
            }
            table.insert(last.to_string(), value.clone());
        }
        self.variant(doc, &format!("{} (with {})", self.file, describe(sets)))
    }

    /// This scenario without the dotted keys, checked as if the file did not give them; a key
    /// the scenario does not give is passed over.
    pub fn without_keys(&self, keys: &[&str]) -> Result<Self, ScenarioError> {
        let mut doc = self.document().clone();
        for key in keys {
            let mut parts: Vec<&str> = key.split('.').collect();
            let last = parts.pop().unwrap_or_default();
            let mut table = Some(&mut doc);
            for part in parts {
                table = table.and_then(|t| t.get_mut(part)?.as_table_mut());
            }
            if let Some(t) = table {
                t.remove(last);
            }
        }
        self.variant(doc, &format!("{} (without {})", self.file, keys.join(", ")))
    }
}

/// `key=value, key=value` for messages and labels.
#[must_use]
pub fn describe(sets: &[(String, toml::Value)]) -> String {
    sets.iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
name = "x"
t_end = 1.0
[plant]
kind = "static"
objective = "-(x1^2 + x2^2)"
x0 = [1.0, 1.0]
[controller]
method = "monitoring"
"#;

    #[test]
    fn values_are_read_as_toml_or_strings() {
        assert_eq!(parse_value("0.2"), toml::Value::Float(0.2));
        assert_eq!(parse_value("3"), toml::Value::Integer(3));
        assert_eq!(parse_value("min"), toml::Value::String("min".into()));
        assert_eq!(parse_value("\"min\""), toml::Value::String("min".into()));
        assert!(parse_assignment("mu").is_err());
        assert!(parse_assignment("controller..mu=1").is_err());
    }

    #[test]
    fn overrides_go_through_the_same_checks() {
        let s = Scenario::from_toml(BASE, "base.toml").unwrap();
        let set = |t: &str| vec![parse_assignment(t).unwrap()];
        let s2 = s.with_overrides(&set("controller.mu=0.25")).unwrap();
        let spec = s2.controller_spec(crate::Method::Monitoring).unwrap();
        assert_eq!(spec.monitoring().unwrap().mu, 0.25);
        let s3 = s
            .with_overrides(&set("controller.modulation.lh=0.5"))
            .unwrap_err();
        assert!(
            s3.to_string().contains("controller.modulation.gamma"),
            "{s3}"
        );
        let e = s
            .with_overrides(&set("controller.muu=1"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("muu") && e.contains("base.toml"), "{e}");
        let e = s
            .with_overrides(&set("controller.mu=-1"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("controller.mu") && e.contains("> 0"), "{e}");
        // An integer where a float is expected is accepted as TOML would not: say so clearly.
        let s4 = s.with_overrides(&set("t_end=2.0")).unwrap();
        assert_eq!(s4.t_end_s, 2.0);
        // The variant's text is its keys, and reads back as the same scenario.
        let again = Scenario::from_toml(s4.source_text(), "again.toml").unwrap();
        assert_eq!(again.document(), s4.document());
        assert_eq!(again.t_end_s, 2.0);
        let e = s
            .with_overrides(&set("plant.x0.first=1"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plant.x0.first") && e.contains("not a table"),
            "{e}"
        );
    }

    #[test]
    fn keys_removed_are_as_if_the_file_did_not_give_them() {
        let text = format!("{BASE}mu = 0.3\n");
        let s = Scenario::from_toml(&text, "base.toml").unwrap();
        let mu = |s: &Scenario| {
            s.controller_spec(crate::Method::Monitoring)
                .unwrap()
                .monitoring()
                .unwrap()
                .mu
        };
        let plain = Scenario::from_toml(BASE, "base.toml").unwrap();
        let removed = s
            .without_keys(&["controller.mu", "controller.absent", "none.such"])
            .unwrap();
        assert_eq!(mu(&s), 0.3);
        assert_eq!(mu(&removed), mu(&plain));
        assert_ne!(mu(&removed), 0.3);
        assert_eq!(removed.document(), plain.document());
        assert!(
            removed.file.contains("without controller.mu"),
            "{}",
            removed.file
        );
        // A key the scenario needs, removed, is reported as missing.
        let e = s.without_keys(&["t_end"]).unwrap_err().to_string();
        assert!(e.contains("t_end") && e.contains("missing"), "{e}");
    }

    #[test]
    fn a_variant_reads_its_plant_again_only_when_the_plant_table_changed() {
        let mut s = Scenario::from_toml(BASE, "base.toml").unwrap();
        let set = |t: &str| vec![parse_assignment(t).unwrap()];
        let same = s.with_overrides(&set("controller.mu=0.25")).unwrap();
        assert!(std::sync::Arc::ptr_eq(&same.plant_read, &s.plant_read));
        let moved = s.with_overrides(&set("plant.x0=[0.5, 0.5]")).unwrap();
        assert!(!std::sync::Arc::ptr_eq(&moved.plant_read, &s.plant_read));
        assert_eq!(moved.plant.x0, [0.5, 0.5]);
        // The plant as read, not as a caller changed it: a variant is made from the keys.
        s.plant.x0 = vec![9.0, 9.0];
        let again = s.with_overrides(&set("controller.mu=0.3")).unwrap();
        assert_eq!(again.plant.x0, [1.0, 1.0]);
        let y = |s: &Scenario| s.plant.map.eval(&[0.5, -0.5]);
        assert_eq!(y(&again), y(&Scenario::from_toml(BASE, "b.toml").unwrap()));
    }
}
