//! The variable table: the single source of truth for value references, get/set
//! dispatch, `modelDescription.xml`, the documentation page and the GUID.
//!
//! A model returns `Vec<Variable<Self>>` from [`crate::Model::variables`]; the value
//! reference of a variable is its index in that vector (per type uniqueness, as
//! FMI 2.0 asks, follows). Each variable carries an accessor to the field that holds
//! its value, so a get or set is `*(access)(model)`; start values in the XML are read
//! through the same accessors from a freshly constructed model.

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
}

/// A value read through an accessor (used for start values and the GUID).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            // `{:?}` keeps every digit needed to round-trip and writes exponents as
            // `1e-5`, both valid xs:double.
            Value::Real(x) => write!(f, "{x:?}"),
            Value::Integer(i) => write!(f, "{i}"),
            Value::Boolean(b) => write!(f, "{b}"),
        }
    }
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

impl VarType {
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
        }
    }
}

type Place<M, T> = Box<dyn for<'a> Fn(&'a mut M) -> &'a mut T + Send + Sync>;

/// Where a variable's value lives in the model.
pub enum Access<M> {
    Real(Place<M, f64>),
    Integer(Place<M, i32>),
    Boolean(Place<M, bool>),
}

/// One row of the table. Build with [`Variable::real`] & co. and the builder methods.
pub struct Variable<M> {
    pub name: String,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` where the standard forbids the attribute (inputs).
    pub initial: Option<Initial>,
    pub unit: Option<&'static str>,
    pub description: String,
    pub access: Access<M>,
}

impl<M> Variable<M> {
    fn new(name: impl Into<String>, variability: Variability, access: Access<M>) -> Self {
        Self {
            name: name.into(),
            causality: Causality::Local,
            variability,
            initial: Some(Initial::Calculated),
            unit: None,
            description: String::new(),
            access,
        }
    }

    /// A continuous Real stored at `place(model)`.
    pub fn real<F>(name: impl Into<String>, place: F) -> Self
    where
        F: for<'a> Fn(&'a mut M) -> &'a mut f64 + Send + Sync + 'static,
    {
        Self::new(name, Variability::Continuous, Access::Real(Box::new(place)))
    }

    /// A discrete Integer stored at `place(model)`.
    pub fn integer<F>(name: impl Into<String>, place: F) -> Self
    where
        F: for<'a> Fn(&'a mut M) -> &'a mut i32 + Send + Sync + 'static,
    {
        Self::new(
            name,
            Variability::Discrete,
            Access::Integer(Box::new(place)),
        )
    }

    /// A discrete Boolean stored at `place(model)`.
    pub fn boolean<F>(name: impl Into<String>, place: F) -> Self
    where
        F: for<'a> Fn(&'a mut M) -> &'a mut bool + Send + Sync + 'static,
    {
        Self::new(
            name,
            Variability::Discrete,
            Access::Boolean(Box::new(place)),
        )
    }

    /// Input: set by the master, held over a step (no `initial`, start required).
    pub fn input(mut self) -> Self {
        self.causality = Causality::Input;
        self.initial = None;
        self
    }

    /// Output: computed by the model (`initial="calculated"`).
    pub fn output(mut self) -> Self {
        self.causality = Causality::Output;
        self.initial = Some(Initial::Calculated);
        self
    }

    /// Fixed parameter (`initial="exact"`): settable before `fmi2ExitInitializationMode`.
    pub fn parameter(mut self) -> Self {
        self.causality = Causality::Parameter;
        self.variability = Variability::Fixed;
        self.initial = Some(Initial::Exact);
        self
    }

    /// Tunable parameter: also settable in StepComplete.
    pub fn tunable(mut self) -> Self {
        self = self.parameter();
        self.variability = Variability::Tunable;
        self
    }

    pub fn unit(mut self, unit: &'static str) -> Self {
        self.unit = Some(unit);
        self
    }

    pub fn describe(mut self, description: impl Into<String>) -> Self {
        self.description = description.into();
        self
    }

    pub fn var_type(&self) -> VarType {
        match self.access {
            Access::Real(_) => VarType::Real,
            Access::Integer(_) => VarType::Integer,
            Access::Boolean(_) => VarType::Boolean,
        }
    }

    /// Whether the XML carries a `start` (inputs, parameters, exact/approx).
    pub fn has_start(&self) -> bool {
        matches!(self.causality, Causality::Input | Causality::Parameter)
            || matches!(self.initial, Some(Initial::Exact | Initial::Approx))
    }

    /// Whether the master may set it in the given phase (before or after
    /// `fmi2ExitInitializationMode`). Outputs and calculated values never.
    pub fn settable(&self, initialized: bool) -> bool {
        if self.variability == Variability::Constant {
            return false;
        }
        if initialized {
            self.causality == Causality::Input
                || (self.causality == Causality::Parameter
                    && self.variability == Variability::Tunable)
        } else {
            self.has_start()
        }
    }

    /// Current value, read through the accessor.
    pub fn read(&self, model: &mut M) -> Value {
        match &self.access {
            Access::Real(p) => Value::Real(*p(model)),
            Access::Integer(p) => Value::Integer(*p(model)),
            Access::Boolean(p) => Value::Boolean(*p(model)),
        }
    }
}

/// Base-unit exponents (`kg m s A K mol cd rad`) of the units the tables may use.
pub fn base_unit(unit: &str) -> Option<&'static str> {
    Some(match unit {
        "m" => r#"m="1""#,
        "s" => r#"s="1""#,
        "rad" => r#"rad="1""#,
        "m/s" => r#"m="1" s="-1""#,
        "rad/s" => r#"s="-1" rad="1""#,
        "m/s2" => r#"m="1" s="-2""#,
        "rad/s2" => r#"s="-2" rad="1""#,
        "N" => r#"kg="1" m="1" s="-2""#,
        "N.m" => r#"kg="1" m="2" s="-2""#,
        "kg" => r#"kg="1""#,
        // A bit is a count (dimensionless), so a bit rate is 1/s.
        "bit/s" => r#"s="-1""#,
        _ => return None,
    })
}

/// Structured name check (FMI 2.0 `variableNamingConvention="structured"`, simplified:
/// dot-separated identifiers, each optionally followed by `[n]` indices).
fn structured_name_ok(name: &str) -> bool {
    !name.is_empty()
        && name.split('.').all(|part| {
            let (ident, rest) = part.split_at(part.find('[').unwrap_or(part.len()));
            let ident_ok = ident
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && ident.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            let idx_ok = rest.is_empty()
                || (rest.starts_with('[')
                    && rest.ends_with(']')
                    && rest[1..rest.len() - 1]
                        .split(',')
                        .all(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit())));
            ident_ok && idx_ok
        })
}

/// Checks a table against the standard's causality/variability/initial rules
/// (FMI 2.0.4 section 2.2.7) and our own conventions. Run by the unit tests of every
/// model and at `fmi2Instantiate` (a bad table fails instantiation with a message).
pub fn validate<M>(vars: &[Variable<M>]) -> Result<(), String> {
    use Causality as C;
    use Variability as V;
    let mut names = std::collections::HashSet::new();
    for v in vars {
        let err = |m: &str| Err(format!("variable `{}`: {m}", v.name));
        if !structured_name_ok(&v.name) {
            return err("not a structured name");
        }
        if !names.insert(v.name.as_str()) {
            return err("duplicate name");
        }
        let allowed_initial: &[Option<Initial>] = match (v.causality, v.variability) {
            (C::Parameter, V::Fixed | V::Tunable) => &[Some(Initial::Exact)],
            (C::CalculatedParameter, V::Fixed | V::Tunable) => {
                &[Some(Initial::Approx), Some(Initial::Calculated)]
            }
            (C::Input, V::Discrete | V::Continuous) => &[None],
            (C::Output | C::Local, V::Constant) => &[Some(Initial::Exact)],
            (C::Output | C::Local, V::Discrete | V::Continuous) => &[
                Some(Initial::Exact),
                Some(Initial::Approx),
                Some(Initial::Calculated),
            ],
            (C::Local, V::Fixed | V::Tunable) => {
                &[Some(Initial::Approx), Some(Initial::Calculated)]
            }
            _ => return err("causality/variability combination not allowed by FMI 2.0"),
        };
        if !allowed_initial.contains(&v.initial) {
            return err("initial not allowed for this causality/variability");
        }
        if v.var_type() != VarType::Real && v.variability == V::Continuous {
            return err("only Real variables may be continuous");
        }
        if let Some(u) = v.unit {
            if v.var_type() != VarType::Real {
                return err("unit on a non-Real variable");
            }
            if base_unit(u).is_none() {
                return err("unit not in vars::base_unit");
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    struct M {
        a: f64,
        n: i32,
    }

    #[test]
    fn structured_names() {
        for ok in ["x", "thrust[1]", "dist.X", "quant.xmin", "a_b.c[2,3]"] {
            assert!(structured_name_ok(ok), "{ok}");
        }
        for bad in ["", "1x", "a..b", "t[", "t[]", "a b", "x[1]y"] {
            assert!(!structured_name_ok(bad), "{bad}");
        }
    }

    #[test]
    fn validate_catches_bad_rows() {
        let good: Vec<Variable<M>> = vec![
            Variable::real("a", |m: &mut M| &mut m.a).input().unit("N"),
            Variable::integer("n", |m: &mut M| &mut m.n).parameter(),
        ];
        assert!(validate(&good).is_ok());
        let dup: Vec<Variable<M>> = vec![
            Variable::real("a", |m: &mut M| &mut m.a).output(),
            Variable::real("a", |m: &mut M| &mut m.a).input(),
        ];
        assert!(validate(&dup).unwrap_err().contains("duplicate"));
        let unit: Vec<Variable<M>> = vec![Variable::real("a", |m: &mut M| &mut m.a)
            .output()
            .unit("furlong")];
        assert!(validate(&unit).is_err());
        let mut bad_initial = Variable::real("a", |m: &mut M| &mut m.a).input();
        bad_initial.initial = Some(Initial::Exact);
        assert!(validate(&[bad_initial]).is_err());
        let cont_int = Variable::integer("n", |m: &mut M| &mut m.n).output();
        let mut cont_int = cont_int;
        cont_int.variability = Variability::Continuous;
        assert!(validate(&[cont_int]).is_err());
    }

    #[test]
    fn settable_rules() {
        let input = Variable::real("a", |m: &mut M| &mut m.a).input();
        let out = Variable::real("a", |m: &mut M| &mut m.a).output();
        let fixed = Variable::real("a", |m: &mut M| &mut m.a).parameter();
        let tun = Variable::real("a", |m: &mut M| &mut m.a).tunable();
        assert!(input.settable(false) && input.settable(true));
        assert!(!out.settable(false) && !out.settable(true));
        assert!(fixed.settable(false) && !fixed.settable(true));
        assert!(tun.settable(false) && tun.settable(true));
    }
}
