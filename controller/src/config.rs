//! Loading a scenario from a TOML or JSON file. Unknown keys are rejected and
//! every error names the field; values are then range-checked by `validate`.

use crate::scenario::Scenario;
use std::path::Path;

/// Read a scenario file (`.toml` or `.json`). Keys absent from the file keep the
/// built-in defaults of the file's `case` (1 if absent): the paper's values, and
/// for `case = 2` the Case II current.
pub fn load_scenario(path: &Path) -> Result<Scenario, String> {
    load_scenario_for_case(path, 1)
}

/// As [`load_scenario`], with `default_case` for a file that does not say `case`
/// (the CLI's `--case`), so a file of overrides alone can serve either case.
pub fn load_scenario_for_case(path: &Path, default_case: u8) -> Result<Scenario, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    // (scenario, file sets `current_force`, file sets `case`)
    let (mut scenario, sets_current, sets_case): (Scenario, bool, bool) = match ext {
        "toml" => {
            let err = |e: toml::de::Error| format!("{}: {e}", path.display());
            let table: toml::Table = toml::from_str(&text).map_err(err)?;
            let (cur, case) = (
                table.contains_key("current_force"),
                table.contains_key("case"),
            );
            (toml::from_str(&text).map_err(err)?, cur, case)
        }
        "json" => {
            let err = |e: serde_json::Error| format!("{}: {e}", path.display());
            let value: serde_json::Value = serde_json::from_str(&text).map_err(err)?;
            // serde would take an array as the struct's fields in order.
            let Some(table) = value.as_object() else {
                return Err(format!(
                    "{}: the top level must be an object of settings, got {}",
                    path.display(),
                    json_kind(&value)
                ));
            };
            let (cur, case) = (
                table.contains_key("current_force"),
                table.contains_key("case"),
            );
            // From the text, not the value, so that the error keeps its line and
            // column; the path names the field, which serde_json's message lacks.
            let de = &mut serde_json::Deserializer::from_str(&text);
            let scenario = serde_path_to_error::deserialize(de)
                .map_err(|e| format!("{}: `{}`: {}", path.display(), e.path(), e.inner()))?;
            (scenario, cur, case)
        }
        _ => {
            return Err(format!(
                "{}: unknown file type `.{ext}`; use .toml or .json",
                path.display()
            ))
        }
    };
    if !sets_case {
        scenario.case = default_case;
    }
    // `case` picks the built-in scenario whose defaults the file overrides: a
    // file saying `case = 2` and nothing about the current gets Case II's.
    if !sets_current {
        if let Ok(base) = Scenario::case(scenario.case) {
            scenario.current_force = base.current_force;
        }
    }
    scenario
        .validate()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(scenario)
}

fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(name: &str, text: &str) -> Result<Scenario, String> {
        let dir = std::env::temp_dir().join(format!("etqmpc-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        load_scenario(&p)
    }

    #[test]
    fn partial_file_keeps_defaults() {
        let s = load("a.toml", "case = 2\n[controller.trigger]\nsigma = 0.01\n").unwrap();
        assert_eq!(s.case, 2);
        assert_eq!(s.controller.trigger.sigma, 0.01);
        assert_eq!(s.controller.nmpc.horizon, 5);
    }

    #[test]
    fn case_two_file_gets_the_case_two_current() {
        let s = load("c2.toml", "case = 2\n").unwrap();
        assert_eq!(s.current_force, [100.0; 3]);
        let s = load("c2b.json", r#"{"case": 2, "current_force": [0, 0, 0]}"#).unwrap();
        assert_eq!(s.current_force, [0.0; 3]);
        let s = load("c1.toml", "duration = 1.0\n").unwrap();
        assert_eq!(s.current_force, [0.0; 3]);
    }

    #[test]
    fn file_without_case_takes_the_callers_case() {
        let dir = std::env::temp_dir().join(format!("etqmpc-config-case-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("frame.toml");
        std::fs::write(&p, "[controller.feedback]\nframe = \"dock_relative\"\n").unwrap();
        let s = load_scenario_for_case(&p, 2).unwrap();
        assert_eq!((s.case, s.current_force), (2, [100.0; 3]));
        std::fs::write(&p, "case = 1\n").unwrap();
        assert_eq!(load_scenario_for_case(&p, 2).unwrap().case, 1);
    }

    #[test]
    fn bad_files_name_the_field() {
        let e = load("b.toml", "[controller.trigger]\nsigmaa = 0.01\n").unwrap_err();
        assert!(e.contains("sigmaa"), "{e}");
        let e = load("c.toml", "[controller.trigger]\nsigma = -0.01\n").unwrap_err();
        assert!(e.contains("controller.trigger.sigma"), "{e}");
        let e = load("d.json", r#"{"controller": {"nmpc": {"horizon": 0}}}"#).unwrap_err();
        assert!(e.contains("controller.nmpc.horizon"), "{e}");
        let e = load(
            "e.json",
            r#"{"controller": {"nmpc": {"q": [1,1,1,0,1,1,1,1]}}}"#,
        )
        .unwrap_err();
        assert!(e.contains("controller.nmpc.q[3]"), "{e}");
        let e = load("f.yaml", "").unwrap_err();
        assert!(e.contains("unknown file type"), "{e}");
    }
}
