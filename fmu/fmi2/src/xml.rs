//! `modelDescription.xml`, `documentation/index.html` and the GUID, all generated
//! from the model's variable table and the start values of `Model::new()`.

use crate::model::Model;
use crate::vars::{base_unit, Causality, Initial, Value, Variable};
use std::fmt::Write;

/// Capability flags we declare (and the glue honours). Part of the GUID hash.
pub const CAPABILITIES: &[(&str, &str)] = &[
    ("needsExecutionTool", "false"),
    ("canHandleVariableCommunicationStepSize", "true"),
    ("canInterpolateInputs", "false"),
    ("maxOutputDerivativeOrder", "0"),
    ("canRunAsynchronuously", "false"),
    ("canBeInstantiatedOnlyOncePerProcess", "false"),
    ("canNotUseMemoryManagementFunctions", "true"),
    ("canGetAndSetFMUstate", "true"),
    ("canSerializeFMUstate", "true"),
    ("providesDirectionalDerivative", "false"),
];

/// Log categories (`fmi2SetDebugLogging`): infos go to `logEvents` (off unless
/// enabled), warnings and errors to `logStatusError` (on unless disabled).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "Informational messages from the model"),
    ("logStatusError", "Warnings and errors"),
];

/// One table row with its start value resolved, as used for XML, HTML and GUID.
struct Row<'a, M> {
    index: usize,
    var: &'a Variable<M>,
    start: Option<Value>,
}

fn rows<M: Model>(vars: &[Variable<M>]) -> Vec<Row<'_, M>> {
    let mut fresh = M::new();
    vars.iter()
        .enumerate()
        .map(|(index, var)| Row {
            index,
            var,
            start: var.has_start().then(|| var.read(&mut fresh)),
        })
        .collect()
}

fn canonical<M: Model>(vars: &[Variable<M>]) -> String {
    let i = M::INFO;
    let mut s = format!("fmi2-cs;{};{};", i.model_identifier, i.model_name);
    for (k, v) in CAPABILITIES {
        let _ = write!(s, "{k}={v};");
    }
    for r in rows(vars) {
        let v = r.var;
        let _ = writeln!(
            s,
            "{}|{}|{}|{}|{}|{}|{}|{}",
            v.name,
            r.index,
            v.causality.as_str(),
            v.variability.as_str(),
            v.initial.map_or("", Initial::as_str),
            v.var_type().as_str(),
            v.unit.unwrap_or(""),
            r.start.map(|x| x.to_string()).unwrap_or_default()
        );
    }
    s
}

/// 128-bit FNV-1a, formatted `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`.
pub fn guid_of(text: &str) -> String {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    let h = text
        .bytes()
        .fold(OFFSET, |h, b| (h ^ b as u128).wrapping_mul(PRIME));
    let x = format!("{h:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &x[0..8],
        &x[8..12],
        &x[12..16],
        &x[16..20],
        &x[20..32]
    )
}

/// The model's GUID: a stable hash of its table (names, value references,
/// causality, variability, initial, type, unit, start) and capabilities.
pub fn guid<M: Model>(vars: &[Variable<M>]) -> String {
    guid_of(&canonical(vars))
}

pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

fn units<M>(vars: &[Variable<M>]) -> Vec<&'static str> {
    let mut u: Vec<&'static str> = vars.iter().filter_map(|v| v.unit).collect();
    u.sort_unstable();
    u.dedup();
    u
}

/// 1-based `index` of the ScalarVariables in ModelStructure/Outputs.
pub fn output_indices<M>(vars: &[Variable<M>]) -> Vec<usize> {
    (0..vars.len())
        .filter(|&i| vars[i].causality == Causality::Output)
        .map(|i| i + 1)
        .collect()
}

/// ModelStructure/InitialUnknowns for Co-Simulation (FMI 2.0.4 section 2.2.8):
/// outputs with initial approx or calculated, and calculated parameters.
pub fn initial_unknown_indices<M>(vars: &[Variable<M>]) -> Vec<usize> {
    (0..vars.len())
        .filter(|&i| {
            let v = &vars[i];
            (v.causality == Causality::Output
                && matches!(v.initial, Some(Initial::Approx | Initial::Calculated)))
                || v.causality == Causality::CalculatedParameter
        })
        .map(|i| i + 1)
        .collect()
}

pub fn model_description<M: Model>() -> String {
    let vars = M::variables();
    let info = M::INFO;
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" version="{}" generationTool="etqmpc fmi2 glue" variableNamingConvention="structured" numberOfEventIndicators="0">"#,
        escape(info.model_name),
        guid(&vars),
        escape(info.description),
        escape(info.version)
    );
    let _ = write!(
        x,
        r#"  <CoSimulation modelIdentifier="{}""#,
        info.model_identifier
    );
    for (k, v) in CAPABILITIES {
        let _ = write!(x, r#" {k}="{v}""#);
    }
    let _ = writeln!(x, "/>");
    let us = units(&vars);
    if !us.is_empty() {
        let _ = writeln!(x, "  <UnitDefinitions>");
        for u in us {
            let base = base_unit(u).unwrap_or("");
            let _ = writeln!(
                x,
                r#"    <Unit name="{}"><BaseUnit {base}/></Unit>"#,
                escape(u)
            );
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
    }
    let _ = writeln!(x, "  <LogCategories>");
    for (n, d) in LOG_CATEGORIES {
        let _ = writeln!(x, r#"    <Category name="{n}" description="{d}"/>"#);
    }
    let _ = writeln!(x, "  </LogCategories>");
    let e = info.default_experiment;
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="{:?}" stopTime="{:?}" stepSize="{:?}"/>"#,
        e.start_time, e.stop_time, e.step_size
    );
    let _ = writeln!(x, "  <ModelVariables>");
    for r in rows(&vars) {
        let v = r.var;
        let _ = write!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" causality="{}" variability="{}""#,
            escape(&v.name),
            r.index,
            v.causality.as_str(),
            v.variability.as_str()
        );
        if let Some(i) = v.initial {
            // "calculated" is the default for outputs; still written for clarity.
            let _ = write!(x, r#" initial="{}""#, i.as_str());
        }
        if !v.description.is_empty() {
            let _ = write!(x, r#" description="{}""#, escape(&v.description));
        }
        let _ = write!(x, "><{}", v.var_type().as_str());
        if let Some(u) = v.unit {
            let _ = write!(x, r#" unit="{}""#, escape(u));
        }
        if let Some(s) = r.start {
            let _ = write!(x, r#" start="{s}""#);
        }
        let _ = writeln!(x, "/></ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outs = output_indices(&vars);
    if !outs.is_empty() {
        let _ = writeln!(x, "    <Outputs>");
        for i in outs {
            // No direct feedthrough: an output changes only in fmi2DoStep or
            // initialization, never with an input set between steps.
            let _ = writeln!(x, r#"      <Unknown index="{i}" dependencies=""/>"#);
        }
        let _ = writeln!(x, "    </Outputs>");
    }
    let inits = initial_unknown_indices(&vars);
    if !inits.is_empty() {
        let _ = writeln!(x, "    <InitialUnknowns>");
        for i in inits {
            // No `dependencies` attribute: may depend on every known (conservative).
            let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
        }
        let _ = writeln!(x, "    </InitialUnknowns>");
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// `documentation/index.html`: the variable table as a page.
pub fn documentation<M: Model>() -> String {
    let vars = M::variables();
    let info = M::INFO;
    let mut h = String::new();
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{0}</title>\n<style>table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:2px 6px}}</style></head><body>\n<h1>{0}</h1>\n<p>{1}</p>\n<p>FMI 2.0 Co-Simulation, modelIdentifier <code>{2}</code>, GUID <code>{3}</code>.</p>",
        escape(info.model_name),
        escape(info.description),
        info.model_identifier,
        guid(&vars)
    );
    let _ = writeln!(h, "<table><tr><th>value reference</th><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit</th><th>start</th><th>description</th></tr>");
    for r in rows(&vars) {
        let v = r.var;
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            r.index,
            escape(&v.name),
            v.causality.as_str(),
            v.variability.as_str(),
            v.var_type().as_str(),
            escape(v.unit.unwrap_or("")),
            r.start.map(|s| s.to_string()).unwrap_or_default(),
            escape(&v.description)
        );
    }
    let _ = writeln!(h, "</table>\n</body></html>");
    h
}

/// The variable table as Markdown (for README files), from the same rows as the
/// XML and the HTML page: `fmu-pack --markdown ID` prints it.
pub fn markdown<M: Model>() -> String {
    let vars = M::variables();
    let mut m = String::from(
        "| name | value reference | causality | variability | type | unit | start | description |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows(&vars) {
        let v = r.var;
        let _ = writeln!(
            m,
            "| `{}` | {} | {} | {} | {} | {} | {} | {} |",
            v.name,
            r.index,
            v.causality.as_str(),
            v.variability.as_str(),
            v.var_type().as_str(),
            v.unit.unwrap_or(""),
            r.start.map(|s| s.to_string()).unwrap_or_default(),
            v.description.replace('|', "\\|")
        );
    }
    m
}

/// `Ok` where `doc` (a README) holds [`markdown`]'s table verbatim, as one block;
/// else the table's lines it lacks, for a test that keeps the documented table
/// from drifting from the binary's.
pub fn documented_in<M: Model>(doc: &str) -> Result<(), String> {
    let table = markdown::<M>();
    if doc.contains(&table) {
        return Ok(());
    }
    let stale: Vec<&str> = table.lines().filter(|l| !doc.contains(l)).collect();
    Err(format!(
        "the variable table differs from the documented one (regenerate it with \
         `fmu-pack --markdown ID`); its lines not in the document: {stale:#?}"
    ))
}
