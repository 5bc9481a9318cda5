//! `cost`: our objective (`Nmpc::cost`) of given plans, so that the harness's shared
//! evaluator (`bench/ocp.py`, `cost_function`) can be checked against it on any plan,
//! including plans that violate the velocity box or leave the terminal set.

use crate::{nmpc_settings, Args};
use controller::model::State;
use controller::nmpc::{rollout, Nmpc};
use controller::thrusters::Thrust;
use controller::Uuv;
use serde::Deserialize;
use serde_json::json;
use std::io::Read;

/// One plan to price: the initial state, the N+1 references and the N thrusts (flat,
/// `[U_0, U_1, ...]`).
#[derive(Deserialize)]
struct Plan {
    x0: [f64; 8],
    refs: Vec<[f64; 8]>,
    u: Vec<f64>,
}

/// stdin: `{"plans": [Plan, ...]}`; stdout: `{"costs": [...], "xs": [[[8]; N+1], ...]}`,
/// each plan rolled out on the nominal model as `Nmpc` does and priced by `Nmpc::cost`
/// with the default settings at horizon `--n`.
pub fn cmd_cost(args: &Args) -> Result<(), String> {
    let n: usize = args.get("n", 5)?;
    #[derive(Deserialize)]
    struct Input {
        plans: Vec<Plan>,
    }
    let mut text = String::new();
    std::io::stdin()
        .read_to_string(&mut text)
        .map_err(|e| format!("stdin: {e}"))?;
    let input: Input = serde_json::from_str(&text).map_err(|e| format!("stdin: {e}"))?;
    let settings = nmpc_settings(&[("horizon", json!(n))])?;
    let dt = settings.dt;
    let mut nmpc = Nmpc::new(settings, Uuv::default()).map_err(|e| e.to_string())?;
    let (mut costs, mut rollouts) = (Vec::new(), Vec::new());
    for (i, p) in input.plans.iter().enumerate() {
        if p.refs.len() != n + 1 || p.u.len() != 6 * n {
            return Err(format!(
                "plan {i}: needs {} references and {} thrusts, got {} and {}",
                n + 1,
                6 * n,
                p.refs.len(),
                p.u.len()
            ));
        }
        for (r, v) in nmpc.references_mut().iter_mut().zip(&p.refs) {
            *r = State::from(*v);
        }
        let us: Vec<Thrust> = p.u.chunks(6).map(Thrust::from_column_slice).collect();
        let mut xs = vec![State::zeros(); n + 1];
        rollout(nmpc.model(), dt, &State::from(p.x0), &us, &mut xs);
        // The thrust before enters only through the rate weight, off by default.
        costs.push(nmpc.cost(&xs, &us, &Thrust::zeros()));
        rollouts.push(
            xs.iter()
                .map(|x| x.iter().copied().collect::<Vec<f64>>())
                .collect::<Vec<_>>(),
        );
    }
    println!("{}", json!({"costs": costs, "xs": rollouts}));
    Ok(())
}
