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

fn pack(id: &str, target: &Path) -> Result<PathBuf, String> {
    let so = target.join("release").join(format!("lib{id}.so"));
    let binary = std::fs::read(&so).map_err(|e| format!("{}: {e}", so.display()))?;
    // SAFETY: loading our own cdylib; its initialisers are Rust's and harmless.
    let lib = unsafe { libloading::Library::new(&so) }
        .map_err(|e| format!("cannot load {}: {e}", so.display()))?;
    let md = text(&lib, fmi2::SYMBOL_MODEL_DESCRIPTION)?;
    let doc = text(&lib, fmi2::SYMBOL_DOCUMENTATION)?;
    if !md.contains(&format!(r#"modelIdentifier="{id}""#)) {
        return Err(format!(
            "{} does not declare modelIdentifier=\"{id}\"",
            so.display()
        ));
    }
    let dir = target.join("fmu");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let out = dir.join(format!("{id}.fmu"));
    let tmp = dir.join(format!(".{id}.fmu.tmp"));
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let entries: [(String, &[u8]); 3] = [
        ("modelDescription.xml".into(), md.as_bytes()),
        (format!("binaries/linux64/{id}.so"), &binary),
        ("documentation/index.html".into(), doc.as_bytes()),
    ];
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), opts)
            .and_then(|_| zip.write_all(bytes).map_err(Into::into))
            .map_err(|e| format!("{name}: {e}"))?;
    }
    zip.finish()
        .map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, &out).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(out)
}

/// `fmu-pack --markdown ID [TARGET_DIR]`: the variable table of the built binary.
fn markdown(id: &str, target: &Path) -> Result<String, String> {
    let so = target.join("release").join(format!("lib{id}.so"));
    // SAFETY: as in `pack`.
    let lib = unsafe { libloading::Library::new(&so) }
        .map_err(|e| format!("cannot load {}: {e}", so.display()))?;
    text(&lib, fmi2::SYMBOL_MARKDOWN)
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--markdown") {
        args.remove(0);
        let target = args
            .get(1)
            .map_or_else(|| PathBuf::from("target"), PathBuf::from);
        return match args.first().map(|id| markdown(id, &target)) {
            Some(Ok(table)) => {
                print!("{table}");
                ExitCode::SUCCESS
            }
            Some(Err(e)) => {
                eprintln!("fmu-pack: {e}");
                ExitCode::FAILURE
            }
            None => {
                eprintln!("usage: fmu-pack --markdown MODEL_ID [TARGET_DIR]");
                ExitCode::from(2)
            }
        };
    }
    let (id, target) = match args.as_slice() {
        [id] => (id.clone(), PathBuf::from("target")),
        [id, t] => (id.clone(), PathBuf::from(t)),
        _ => {
            eprintln!("usage: fmu-pack MODEL_ID [TARGET_DIR]");
            return ExitCode::from(2);
        }
    };
    match pack(&id, &target) {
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
