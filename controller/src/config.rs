//! Loading a scenario from a TOML or JSON file. Unknown keys are rejected and
//! every error names the field; values are then range-checked by `validate`.

use crate::scenario::Scenario;
use std::path::Path;

/// Read a scenario file (`.toml` or `.json`) over the defaults of `base`.
/// Keys absent from the file keep the built-in (paper) defaults.
pub fn load_scenario(path: &Path) -> Result<Scenario, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let scenario: Scenario = match ext {
        "toml" => toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?,
        "json" => serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?,
        _ => {
            return Err(format!(
                "{}: unknown file type `.{ext}`; use .toml or .json",
                path.display()
            ))
        }
    };
    scenario
        .validate()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(scenario)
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
