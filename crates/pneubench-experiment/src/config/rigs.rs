//! Built-in rigs: named sets of `[plant]` keys, defined once (in `rigs/*.toml` of this crate)
//! and used by configs (`[plant] rig = "thesis_chapter_5"`) and by the campaigns' profiles.
//!
//! - `thesis_chapter_4`: the rig of the chapter 4 simulations (ideal valves, perfect encoder,
//!   no ADC, static friction 0.8 N);
//! - `thesis_chapter_5`: the realistic rig of chapter 5 (fopdt valves with a 20 ms lag, static
//!   friction 0.9 N, 2000 counts per inch, a 10-bit ADC, 300 Pa and 0.02 N sensor noise);
//! - `thesis_chapter_5_vent_dead_time`: that rig with the valve whose 30 ms dead time applies
//!   only on reopening from vent, its exhaust lag and vent threshold as `pneubench calibrate`
//!   fitted them on the thesis's chapter 5 tables (one of the two candidates it ranks first
//!   and cannot tell apart, with `orifice_vent_dead_time`).
//!
//! A rig's values stand under the `[plant]` keys of the config: a key given in `[plant]` (in
//! any of the merged files) wins over the rig's.

use super::ConfigError;

/// The built-in rigs: name and `[plant]` keys (TOML).
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "thesis_chapter_4",
        include_str!("../../rigs/thesis_chapter_4.toml"),
    ),
    (
        "thesis_chapter_5",
        include_str!("../../rigs/thesis_chapter_5.toml"),
    ),
    (
        "thesis_chapter_5_vent_dead_time",
        include_str!("../../rigs/thesis_chapter_5_vent_dead_time.toml"),
    ),
];

/// The built-in rigs' `[plant]` tables, parsed once (in the order of [`BUILTIN`]): a config
/// that names a rig clones its table instead of parsing the rig's text again.
fn parsed() -> &'static [toml::Table] {
    static PARSED: std::sync::OnceLock<Vec<toml::Table>> = std::sync::OnceLock::new();
    PARSED.get_or_init(|| {
        BUILTIN
            .iter()
            .map(|(_, text)| toml::from_str(text).expect("a built-in rig is valid TOML"))
            .collect()
    })
}

/// The `[plant]` keys of a built-in rig.
pub fn rig(name: &str) -> Option<toml::Table> {
    let index = BUILTIN.iter().position(|(n, _)| *n == name)?;
    Some(parsed()[index].clone())
}

/// The names of the built-in rigs.
pub fn names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// Puts the rig named by `[plant] rig` (if any) under the `[plant]` keys of `table`.
pub fn resolve(table: &mut toml::Table, origin: &str) -> Result<(), ConfigError> {
    let Some(toml::Value::Table(plant)) = table.get_mut("plant") else {
        return Ok(());
    };
    let name = match plant.get("rig") {
        None => return Ok(()),
        Some(toml::Value::String(name)) => name.clone(),
        Some(other) => {
            return Err(ConfigError::Invalid {
                origin: origin.to_string(),
                section: "plant",
                key: "rig".into(),
                value: other.to_string(),
                accepted: format!("the name of a built-in rig ({})", names().join(", ")),
            });
        }
    };
    let Some(mut base) = rig(&name) else {
        return Err(ConfigError::Invalid {
            origin: origin.to_string(),
            section: "plant",
            key: "rig".into(),
            value: format!("\"{name}\""),
            accepted: format!("the name of a built-in rig ({})", names().join(", ")),
        });
    };
    // The config's keys move over the rig's (tables merge, as merge_tables does).
    for (key, value) in std::mem::take(plant) {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(over)) => {
                super::merge_tables(inner, &over)
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
    *plant = base;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn every_builtin_rig_is_a_valid_plant() {
        for (name, _) in BUILTIN {
            let text = format!("[plant]\nrig = \"{name}\"\n");
            let config = Config::from_toml_str(&text, name).unwrap();
            config.validate(name).unwrap();
            assert_eq!(config.plant.rig.as_deref(), Some(*name));
        }
    }

    #[test]
    fn the_config_wins_over_the_rig() {
        let config = Config::from_toml_str(
            "[plant]\nrig = \"thesis_chapter_5\"\npressure_sensor_noise_pa = 5\n",
            "x",
        )
        .unwrap();
        assert_eq!(config.plant.pressure_sensor_noise_pa, 5.0);
        assert_eq!(config.plant.load_cell_noise_n, 0.02);
        assert_eq!(config.plant.adc_bits, 10);
    }

    /// The calibrated rig is the chapter 5 rig but for its valve: every other key the same.
    #[test]
    fn the_calibrated_rig_differs_from_chapter_5_only_in_its_valve() {
        let (five, vent) = (
            rig("thesis_chapter_5").unwrap(),
            rig("thesis_chapter_5_vent_dead_time").unwrap(),
        );
        for (key, value) in &five {
            if !key.starts_with("valve") {
                assert_eq!(vent.get(key), Some(value), "{key}");
            }
        }
        assert_eq!(vent["valve"].as_str(), Some("vent_dead_time"));
        assert_eq!(vent["valve_dead_time_s"].as_float(), Some(0.03));
    }

    #[test]
    fn an_unknown_rig_names_the_known_ones() {
        let e = Config::from_toml_str("[plant]\nrig = \"mine\"\n", "x.toml").unwrap_err();
        let message = e.to_string();
        assert!(message.contains("[plant] rig = \"mine\""), "{message}");
        assert!(message.contains("thesis_chapter_5"), "{message}");
    }
}
