//! `fmu-pack MODEL_ID [TARGET_DIR]`: packs `TARGET_DIR/release/libMODEL_ID.so` into
//! `TARGET_DIR/fmu/MODEL_ID.fmu` (TARGET_DIR defaults to `target`):
//!
//! ```text
//! modelDescription.xml          from the binary's own variable table
//! binaries/linux64/MODEL_ID.so  the cdylib, without the `lib` prefix
//! documentation/index.html      the variable table as a page
//! ```
//!
//! The two text files are read from the library itself (the `fmu_glue_*` symbols
//! that `fmi2::export_fmi2!` adds), so they always describe the packed binary.
//! Any FMU built with the glue packs with one more `fmu-pack ID` line.
//! `fmu-pack --markdown ID` prints the binary's variable table as Markdown instead.
//!
//! `fmu-pack --ssp DIR [TARGET_DIR]` packs an SSP 1.0 system: `DIR/SystemStructure.ssd`,
//! the FMUs its components name as `source="resources/ID.fmu"` (taken from
//! `TARGET_DIR/fmu/`, so pack those first) and the other files under `DIR/resources/`
//! (parameter sets) into `TARGET_DIR/fmu/NAME.ssp`, NAME being DIR's last component.

use std::ffi::{c_char, CStr};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

type TextFn = unsafe extern "C" fn() -> *const c_char;

fn text(lib: &libloading::Library, symbol: &str) -> Result<String, String> {
    // SAFETY: the symbol is the glue's `extern "C" fn() -> *const c_char`,
    // returning a NUL-terminated string owned by the library (or NULL).
    unsafe {
        let f: libloading::Symbol<TextFn> = lib
            .get(symbol.as_bytes())
            .map_err(|e| format!("{symbol}: {e} (not built with fmi2::export_fmi2!?)"))?;
        let p = f();
        if p.is_null() {
            return Err(format!("{symbol} returned NULL (model table panicked?)"));
        }
        CStr::from_ptr(p)
            .to_str()
            .map(str::to_owned)
            .map_err(|e| format!("{symbol}: not UTF-8: {e}"))
    }
}

/// `TARGET_DIR/release/libID.so`, loaded, and its path.
fn load(id: &str, target: &Path) -> Result<(libloading::Library, PathBuf), String> {
    let so = target.join("release").join(format!("lib{id}.so"));
    // SAFETY: loading our own cdylib; its initialisers are Rust's and harmless.
    let lib = unsafe { libloading::Library::new(&so) }
        .map_err(|e| format!("cannot load {}: {e}", so.display()))?;
    Ok((lib, so))
}

/// `TARGET_DIR/fmu/FILE`, the folder created where it is missing.
fn output(target: &Path, file: &str) -> Result<PathBuf, String> {
    let dir = target.join("fmu");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(dir.join(file))
}

fn pack(id: &str, target: &Path) -> Result<PathBuf, String> {
    let (lib, so) = load(id, target)?;
    let binary = std::fs::read(&so).map_err(|e| format!("{}: {e}", so.display()))?;
    let md = text(&lib, fmi2::SYMBOL_MODEL_DESCRIPTION)?;
    let doc = text(&lib, fmi2::SYMBOL_DOCUMENTATION)?;
    if !md.contains(&format!(r#"modelIdentifier="{id}""#)) {
        return Err(format!(
            "{} does not declare modelIdentifier=\"{id}\"",
            so.display()
        ));
    }
    let out = output(target, &format!("{id}.fmu"))?;
    let entries = [
        ("modelDescription.xml".to_string(), md.into_bytes()),
        (format!("binaries/linux64/{id}.so"), binary),
        ("documentation/index.html".to_string(), doc.into_bytes()),
    ];
    write_zip(&out, &entries)?;
    Ok(out)
}

/// Writes `entries` (archive name, bytes) as a deflated zip to `out`, through a
/// temporary file beside it, so a failed pack never leaves a partial archive.
fn write_zip(out: &Path, entries: &[(String, Vec<u8>)]) -> Result<(), String> {
    let tmp = out.with_extension("tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), opts)
            .and_then(|_| zip.write_all(bytes).map_err(Into::into))
            .map_err(|e| format!("{name}: {e}"))?;
    }
    zip.finish()
        .map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, out).map_err(|e| format!("{}: {e}", out.display()))
}

/// The FMU ids the SSD's components name as `source="resources/ID.fmu"`, in order.
fn ssd_fmus(ssd: &str) -> Vec<&str> {
    ssd.split("source=\"resources/")
        .skip(1)
        .filter_map(|rest| rest.split('"').next()?.strip_suffix(".fmu"))
        .collect()
}

/// `fmu-pack --ssp DIR [TARGET_DIR]`: the SSP archive of the system in DIR.
fn pack_ssp(dir: &Path, target: &Path) -> Result<PathBuf, String> {
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| format!("{}: no folder name to call the .ssp", dir.display()))?;
    let ssd_path = dir.join("SystemStructure.ssd");
    let ssd =
        std::fs::read_to_string(&ssd_path).map_err(|e| format!("{}: {e}", ssd_path.display()))?;
    let ids = ssd_fmus(&ssd);
    if ids.is_empty() {
        return Err(format!(
            "{} names no component source=\"resources/ID.fmu\"",
            ssd_path.display()
        ));
    }
    let read = |p: &Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
    let fmus = target.join("fmu");
    let mut entries = Vec::new();
    for id in ids {
        let bytes = read(&fmus.join(format!("{id}.fmu")))
            .map_err(|e| format!("{e} (pack it first: fmu-pack {id})"))?;
        entries.push((format!("resources/{id}.fmu"), bytes));
    }
    entries.insert(0, ("SystemStructure.ssd".to_string(), ssd.into_bytes()));
    let resources = dir.join("resources");
    if resources.is_dir() {
        let listing =
            std::fs::read_dir(&resources).map_err(|e| format!("{}: {e}", resources.display()))?;
        let mut files: Vec<PathBuf> = listing
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        files.sort();
        for p in files {
            let file = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            if file.ends_with(".fmu") {
                return Err(format!(
                    "{}: FMUs come from {}, not the system folder",
                    p.display(),
                    fmus.display()
                ));
            }
            entries.push((format!("resources/{file}"), read(&p)?));
        }
    }
    let out = output(target, &format!("{name}.ssp"))?;
    write_zip(&out, &entries)?;
    Ok(out)
}

/// `fmu-pack --markdown ID [TARGET_DIR]`: the variable table of the built binary.
fn markdown(id: &str, target: &Path) -> Result<String, String> {
    text(&load(id, target)?.0, fmi2::SYMBOL_MARKDOWN)
}

const USAGE: &str = "usage: fmu-pack MODEL_ID [TARGET_DIR] | --markdown MODEL_ID [TARGET_DIR] \
                     | --ssp SYSTEM_DIR [TARGET_DIR]";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // An optional mode flag, then the operand and an optional target folder.
    let (mode, rest) = match args.first().map(String::as_str) {
        Some(flag @ ("--markdown" | "--ssp")) => (flag, &args[1..]),
        _ => ("", &args[..]),
    };
    let (operand, target) = match rest {
        [op] => (op.as_str(), PathBuf::from("target")),
        [op, t] => (op.as_str(), PathBuf::from(t)),
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    match mode {
        "--markdown" => match markdown(operand, &target) {
            Ok(table) => {
                print!("{table}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("fmu-pack: {e}");
                ExitCode::FAILURE
            }
        },
        "--ssp" => report(pack_ssp(Path::new(operand), &target)),
        _ => report(pack(operand, &target)),
    }
}

/// "packed PATH" on success, the reason on stderr otherwise.
fn report(packed: Result<PathBuf, String>) -> ExitCode {
    match packed {
        Ok(p) => {
            println!("packed {}", p.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("fmu-pack: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ssd_fmus;

    #[test]
    fn the_components_fmus_are_read_in_order() {
        let ssd = r#"<ssd:Component name="c" source="resources/etqmpc.fmu">
            <ssd:Component name="p" source="resources/uuv_plant.fmu">
            <ssd:Component name="q" source="other/x.fmu"><x source="resources/a.ssv"/>"#;
        assert_eq!(ssd_fmus(ssd), ["etqmpc", "uuv_plant"]);
        assert!(ssd_fmus("<ssd:System/>").is_empty());
    }
}
