//! A minimal FMI 2.0 importer for the tests: unpacks a packed `.fmu` from
//! `target/fmu/` (built by `make fmu`), loads `binaries/linux64/<id>.so` with
//! libloading and resolves the 34 Co-Simulation functions, as fmpy or libcosim
//! would. Nothing here links the FMU crates: the tests see only the binary.

pub mod cosim;
pub mod fuzz;

use fmi2::types::{signatures as sig, *};
use libloading::Library;
use std::collections::BTreeMap;
use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

macro_rules! api {
    ($($field:ident: $ty:ident = $sym:literal,)*) => {
        /// The 34 entry points of one loaded binary.
        #[derive(Clone, Copy)]
        pub struct Api { $(pub $field: sig::$ty,)* }

        impl Api {
            /// # Safety
            /// `lib` must be an FMI 2.0 CS binary exporting these symbols with
            /// these signatures.
            unsafe fn load(lib: &Library) -> Result<Self, String> {
                Ok(Self { $($field: unsafe {
                    *lib.get::<sig::$ty>(concat!($sym, "\0").as_bytes())
                        .map_err(|e| format!("{}: {e}", $sym))?
                },)* })
            }
        }
    };
}

api! {
    get_types_platform: GetTypesPlatform = "fmi2GetTypesPlatform",
    get_version: GetVersion = "fmi2GetVersion",
    set_debug_logging: SetDebugLogging = "fmi2SetDebugLogging",
    instantiate: Instantiate = "fmi2Instantiate",
    free_instance: FreeInstance = "fmi2FreeInstance",
    setup_experiment: SetupExperiment = "fmi2SetupExperiment",
    enter_initialization_mode: ComponentOnly = "fmi2EnterInitializationMode",
    exit_initialization_mode: ComponentOnly = "fmi2ExitInitializationMode",
    terminate: ComponentOnly = "fmi2Terminate",
    reset: ComponentOnly = "fmi2Reset",
    get_real: GetReal = "fmi2GetReal",
    get_integer: GetInteger = "fmi2GetInteger",
    get_boolean: GetBoolean = "fmi2GetBoolean",
    get_string: GetString = "fmi2GetString",
    set_real: SetReal = "fmi2SetReal",
    set_integer: SetInteger = "fmi2SetInteger",
    set_boolean: SetBoolean = "fmi2SetBoolean",
    set_string: SetString = "fmi2SetString",
    get_fmu_state: GetFMUstate = "fmi2GetFMUstate",
    set_fmu_state: SetFMUstate = "fmi2SetFMUstate",
    free_fmu_state: FreeFMUstate = "fmi2FreeFMUstate",
    serialized_fmu_state_size: SerializedFMUstateSize = "fmi2SerializedFMUstateSize",
    serialize_fmu_state: SerializeFMUstate = "fmi2SerializeFMUstate",
    deserialize_fmu_state: DeSerializeFMUstate = "fmi2DeSerializeFMUstate",
    get_directional_derivative: GetDirectionalDerivative = "fmi2GetDirectionalDerivative",
    set_real_input_derivatives: SetRealInputDerivatives = "fmi2SetRealInputDerivatives",
    get_real_output_derivatives: GetRealOutputDerivatives = "fmi2GetRealOutputDerivatives",
    do_step: DoStep = "fmi2DoStep",
    cancel_step: ComponentOnly = "fmi2CancelStep",
    get_status: GetStatus = "fmi2GetStatus",
    get_real_status: GetRealStatus = "fmi2GetRealStatus",
    get_integer_status: GetIntegerStatus = "fmi2GetIntegerStatus",
    get_boolean_status: GetBooleanStatus = "fmi2GetBooleanStatus",
    get_string_status: GetStringStatus = "fmi2GetStringStatus",
}

/// A packed FMU, unpacked and loaded once per test process.
pub struct Fmu {
    _lib: Library,
    pub api: Api,
    pub dir: PathBuf,
    pub entries: Vec<String>,
    pub model_description: String,
    pub guid: String,
    /// By name. A BTreeMap, not a HashMap: hashbrown keeps an interior pointer to its
    /// table, which valgrind reports as "possibly lost" for this process-long static.
    vrs: BTreeMap<String, u32>,
}

// SAFETY: the library handle and function pointers are immutable after loading.
unsafe impl Sync for Fmu {}

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"))
}

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    Some(&tag[start..start + tag[start..].find('"')?])
}

impl Fmu {
    fn open(id: &str) -> Result<Self, String> {
        let archive = target_dir().join("fmu").join(format!("{id}.fmu"));
        let file = std::fs::File::open(&archive).map_err(|e| {
            format!(
                "{}: {e}. Run `make fmu` first (make test does).",
                archive.display()
            )
        })?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| e.to_string())?;
        let dir = std::env::temp_dir().join(format!("fmu-tests-{id}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        zip.extract(&dir).map_err(|e| e.to_string())?;
        let entries = zip.file_names().map(str::to_owned).collect();
        let md_path = dir.join("modelDescription.xml");
        let model_description = std::fs::read_to_string(&md_path).map_err(|e| e.to_string())?;
        let so = dir.join("binaries/linux64").join(format!("{id}.so"));
        Self::load(&so, dir, entries, model_description)
    }

    fn load(
        so: &Path,
        dir: PathBuf,
        entries: Vec<String>,
        model_description: String,
    ) -> Result<Self, String> {
        let guid = attr(&model_description, "guid")
            .ok_or("no guid in modelDescription.xml")?
            .to_owned();
        let vrs = model_description
            .split("<ScalarVariable")
            .skip(1)
            .filter_map(|t| {
                let name = attr(t, "name")?.to_owned();
                Some((name, attr(t, "valueReference")?.parse().ok()?))
            })
            .collect();
        // SAFETY: loading the FMU binary under test.
        let lib = unsafe { Library::new(so) }.map_err(|e| e.to_string())?;
        // SAFETY: an FMI 2.0 CS binary.
        let api = unsafe { Api::load(&lib) }?;
        Ok(Self {
            _lib: lib,
            api,
            dir,
            entries,
            model_description,
            guid,
            vrs,
        })
    }

    /// The packed `uuv_plant.fmu`, loaded once.
    pub fn plant() -> &'static Fmu {
        static F: OnceLock<Fmu> = OnceLock::new();
        F.get_or_init(|| Fmu::open("uuv_plant").unwrap_or_else(|e| panic!("{e}")))
    }

    /// The packed `etqmpc.fmu` (the controller), loaded once.
    pub fn controller() -> &'static Fmu {
        static F: OnceLock<Fmu> = OnceLock::new();
        F.get_or_init(|| Fmu::open("etqmpc").unwrap_or_else(|e| panic!("{e}")))
    }

    /// A test-fixture binary, unpacked in `target/release/lib<id>.so`; its model
    /// description comes from the glue's `fmu_glue_model_description` symbol.
    pub fn fixture(id: &str) -> &'static Fmu {
        static F: OnceLock<Fmu> = OnceLock::new();
        F.get_or_init(|| {
            let so = target_dir().join("release").join(format!("lib{id}.so"));
            let md = (|| unsafe {
                let lib = Library::new(&so).map_err(|e| format!("{e}. Run `make fmu` first."))?;
                let f = lib
                    .get::<unsafe extern "C" fn() -> *const c_char>(b"fmu_glue_model_description\0")
                    .map_err(|e| e.to_string())?;
                Ok::<_, String>(CStr::from_ptr(f()).to_string_lossy().into_owned())
            })()
            .unwrap_or_else(|e| panic!("{}: {e}", so.display()));
            let dir = so.parent().unwrap().to_path_buf();
            Fmu::load(&so, dir, Vec::new(), md).unwrap_or_else(|e| panic!("{e}"))
        })
    }

    /// Value reference of a variable, by name, from modelDescription.xml.
    pub fn vr(&self, name: &str) -> u32 {
        *self
            .vrs
            .get(name)
            .unwrap_or_else(|| panic!("no variable `{name}`"))
    }

    /// The archive holds exactly the binary, the documentation and the model
    /// description, and the model description is `id`'s.
    pub fn assert_layout(&self, id: &str) {
        let mut e = self.entries.clone();
        e.sort();
        assert_eq!(
            e,
            [
                format!("binaries/linux64/{id}.so"),
                "documentation/index.html".to_string(),
                "modelDescription.xml".to_string()
            ]
        );
        let identifier = format!(r#"modelIdentifier="{id}""#);
        assert!(self.model_description.contains(&identifier));
    }

    /// Every one of `names` has a `<code>` entry in documentation/index.html.
    pub fn assert_documented<'a>(&self, names: impl IntoIterator<Item = &'a str>) {
        let doc = std::fs::read_to_string(self.dir.join("documentation/index.html")).unwrap();
        for n in names {
            assert!(
                doc.contains(&format!("<code>{n}</code>")),
                "{n} not documented"
            );
        }
    }
}

/// One message the FMU sent to our logger.
#[derive(Debug, Clone)]
pub struct Logged {
    pub instance: String,
    pub status: Status,
    pub category: String,
    pub format: String,
    pub message: String,
}

/// Receives `logger(env, name, status, category, "%s", msg)`. Declared with one
/// fixed `char*` in place of the C `...`: on x86-64 SysV and AArch64 Linux the
/// first variadic pointer argument is passed exactly like a sixth fixed one, and
/// stable Rust cannot define C-variadic functions. We only ever read that one
/// argument, which is right only if the FMU used "%s" (checked by the tests).
unsafe extern "C" fn record(
    env: *mut c_void,
    name: *const c_char,
    status: Status,
    category: *const c_char,
    format: *const c_char,
    arg: *const c_char,
) {
    let s = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    let format = s(format);
    let message = if format == "%s" {
        s(arg)
    } else {
        String::new()
    };
    let sink = unsafe { &*(env as *const Mutex<Vec<Logged>>) };
    sink.lock().unwrap().push(Logged {
        instance: s(name),
        status,
        category: s(category),
        format,
        message,
    });
}

/// An FMU state the FMU made (by [`Instance::get_state`] or
/// [`Instance::deserialize`]): the only kind the safe wrappers hand it back.
#[derive(Debug, Clone, Copy)]
pub struct FmuState(fmi2FMUstate);

/// One FMU instance with its own log sink.
pub struct Instance {
    pub fmu: &'static Fmu,
    pub c: fmi2Component,
    log: Box<Mutex<Vec<Logged>>>,
}

// SAFETY: an FMI instance may be moved to another thread (calls are not concurrent).
unsafe impl Send for Instance {}

/// A logger as stable Rust can define it: the C `...` declared as one fixed
/// `char*` (see `record`).
pub type FixedLogger = unsafe extern "C" fn(
    *mut c_void,
    *const c_char,
    Status,
    *const c_char,
    *const c_char,
    *const c_char,
);

/// The callbacks an instance is made with: `record` into `sink`.
pub fn callbacks(sink: *const Mutex<Vec<Logged>>) -> CallbackFunctions {
    callbacks_with(record, sink as *mut c_void)
}

/// The callbacks with `logger` as the FMU's logger and `env` as its
/// component environment.
pub fn callbacks_with(logger: FixedLogger, env: *mut c_void) -> CallbackFunctions {
    // SAFETY: see `record`; same ABI for the arguments the FMU passes.
    let logger: CallbackLogger = Some(unsafe {
        std::mem::transmute::<
            FixedLogger,
            unsafe extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                Status,
                fmi2String,
                fmi2String,
                ...
            ),
        >(logger)
    });
    CallbackFunctions {
        logger,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: env,
    }
}

impl Instance {
    /// Instantiates with the given GUID and type; `None` if the FMU returned NULL.
    pub fn try_new(
        fmu: &'static Fmu,
        name: &str,
        guid: &str,
        fmu_type: i32,
    ) -> (Option<Self>, Vec<Logged>) {
        let log = Box::new(Mutex::new(Vec::new()));
        let cb = callbacks(&*log);
        let name = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        let res = CString::new(format!("file://{}/resources", fmu.dir.display())).unwrap();
        // SAFETY: valid strings and callbacks; `cb` may be dropped after the call.
        let c = unsafe {
            (fmu.api.instantiate)(
                name.as_ptr(),
                fmu_type,
                guid.as_ptr(),
                res.as_ptr(),
                &cb,
                FMI2_FALSE,
                FMI2_TRUE,
            )
        };
        let logged = log.lock().unwrap().clone();
        if c.is_null() {
            (None, logged)
        } else {
            (Some(Self { fmu, c, log }), logged)
        }
    }

    pub fn new(fmu: &'static Fmu, name: &str) -> Self {
        Self::try_new(fmu, name, &fmu.guid, FMI2_CO_SIMULATION)
            .0
            .expect("fmi2Instantiate returned NULL")
    }

    pub fn api(&self) -> &Api {
        &self.fmu.api
    }

    pub fn take_log(&self) -> Vec<Logged> {
        std::mem::take(&mut *self.log.lock().unwrap())
    }

    pub fn setup(&self, start: f64) -> Status {
        unsafe { (self.api().setup_experiment)(self.c, FMI2_FALSE, 0.0, start, FMI2_FALSE, 0.0) }
    }

    pub fn enter_init(&self) -> Status {
        unsafe { (self.api().enter_initialization_mode)(self.c) }
    }

    pub fn exit_init(&self) -> Status {
        unsafe { (self.api().exit_initialization_mode)(self.c) }
    }

    pub fn set(&self, names: &[&str], values: &[f64]) -> Status {
        let vrs: Vec<u32> = names.iter().map(|n| self.fmu.vr(n)).collect();
        self.set_vr(&vrs, values)
    }

    pub fn set_vr(&self, vrs: &[u32], values: &[f64]) -> Status {
        assert_eq!(vrs.len(), values.len());
        unsafe { (self.api().set_real)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn get(&self, names: &[&str]) -> (Status, Vec<f64>) {
        let vrs: Vec<u32> = names.iter().map(|n| self.fmu.vr(n)).collect();
        self.get_vr(&vrs)
    }

    pub fn get_vr(&self, vrs: &[u32]) -> (Status, Vec<f64>) {
        let mut out = vec![f64::NAN; vrs.len()];
        let s = unsafe { (self.api().get_real)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }

    pub fn set_int(&self, names: &[&str], values: &[i32]) -> Status {
        let vrs: Vec<u32> = names.iter().map(|n| self.fmu.vr(n)).collect();
        assert_eq!(vrs.len(), values.len());
        unsafe { (self.api().set_integer)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn get_int(&self, names: &[&str]) -> (Status, Vec<i32>) {
        let vrs: Vec<u32> = names.iter().map(|n| self.fmu.vr(n)).collect();
        let mut out = vec![i32::MIN; vrs.len()];
        let s =
            unsafe { (self.api().get_integer)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }

    pub fn set_bool(&self, names: &[&str], values: &[bool]) -> Status {
        let vrs: Vec<u32> = names.iter().map(|n| self.fmu.vr(n)).collect();
        let v: Vec<fmi2Boolean> = values.iter().map(|&b| b as fmi2Boolean).collect();
        unsafe { (self.api().set_boolean)(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }

    pub fn get_bool(&self, names: &[&str]) -> (Status, Vec<bool>) {
        let vrs: Vec<u32> = names.iter().map(|n| self.fmu.vr(n)).collect();
        let mut out = vec![-1 as fmi2Boolean; vrs.len()];
        let s =
            unsafe { (self.api().get_boolean)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out.iter().map(|&b| b != 0).collect())
    }

    pub fn terminate(&self) -> Status {
        unsafe { (self.api().terminate)(self.c) }
    }

    pub fn step(&self, t: f64, h: f64) -> Status {
        unsafe { (self.api().do_step)(self.c, t, h, FMI2_TRUE) }
    }

    /// `fmi2GetFMUstate` into a new state (asserted to succeed).
    pub fn get_state(&self) -> FmuState {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let st = unsafe { (self.api().get_fmu_state)(self.c, &mut s) };
        assert_eq!(st, Status::Ok, "{:?}", self.take_log());
        FmuState(s)
    }

    pub fn set_state(&self, s: FmuState) -> Status {
        unsafe { (self.api().set_fmu_state)(self.c, s.0) }
    }

    pub fn free_state(&self, s: FmuState) {
        let mut p = s.0;
        let st = unsafe { (self.api().free_fmu_state)(self.c, &mut p) };
        assert_eq!(st, Status::Ok);
    }

    /// The serialized form of `s` (asserted to succeed).
    pub fn serialize(&self, s: FmuState) -> Vec<u8> {
        let a = self.api();
        let mut size = 0usize;
        let st = unsafe { (a.serialized_fmu_state_size)(self.c, s.0, &mut size) };
        assert_eq!(st, Status::Ok);
        let mut blob = vec![0u8; size];
        let p = blob.as_mut_ptr() as *mut c_char;
        let st = unsafe { (a.serialize_fmu_state)(self.c, s.0, p, size) };
        assert_eq!(st, Status::Ok);
        blob
    }

    /// `fmi2DeSerializeFMUstate` of `blob` into a new state (`None` if refused).
    pub fn deserialize(&self, blob: &[u8]) -> (Status, Option<FmuState>) {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let p = blob.as_ptr() as *const c_char;
        let st = unsafe { (self.api().deserialize_fmu_state)(self.c, p, blob.len(), &mut s) };
        (st, (!s.is_null()).then_some(FmuState(s)))
    }

    /// Deserializes `blob`, sets it as this instance's state and frees the copy,
    /// asserting that each call succeeds.
    pub fn restore(&self, blob: &[u8]) {
        let (st, s) = self.deserialize(blob);
        assert_eq!(st, Status::Ok, "{:?}", self.take_log());
        let s = s.expect("fmi2DeSerializeFMUstate OK but no state");
        assert_eq!(self.set_state(s), Status::Ok, "{:?}", self.take_log());
        self.free_state(s);
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: our live instance; freed exactly once.
        unsafe { (self.fmu.api.free_instance)(self.c) };
    }
}
