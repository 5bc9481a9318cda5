//! The paper's reported figures (SPEC §9), to print beside ours. They are a
//! reference to explain differences against, never a target.

/// MSE per channel `[x, y, z, psi, u, v, w, r]` from Tables 1 (Case I) and 2 (Case II).
pub fn mse(case: u8, controller: &str) -> Option<[f64; 8]> {
    Some(match (case, controller) {
        (1, "etqmpc") => [
            9.502e-5, 5.808e-6, 1.141e-6, 1.015e-6, 6.908e-6, 3.249e-6, 1.500e-6, 9.251e-7,
        ],
        (1, "mpc") => [
            5.777e-5, 2.992e-5, 2.635e-6, 9.163e-7, 1.379e-5, 1.604e-5, 6.328e-7, 8.469e-8,
        ],
        (1, "bsc") => [
            7.043e-4, 1.856e-4, 1.111e-4, 1.402e-5, 5.070e-4, 3.376e-5, 1.443e-5, 2.092e-6,
        ],
        (2, "etqmpc") => [
            7.200e-4, 3.824e-4, 8.255e-5, 1.081e-6, 4.084e-5, 1.230e-4, 5.808e-5, 1.090e-6,
        ],
        (2, "mpc") => [
            1.2e-3, 5.918e-4, 1.294e-4, 1.006e-6, 6.443e-5, 1.383e-4, 6.705e-5, 9.847e-8,
        ],
        (2, "bsc") => [
            1.6e-3, 1.6e-3, 2.4e-3, 4.251e-5, 4.903e-4, 1.169e-4, 9.346e-5, 5.058e-6,
        ],
        _ => return None,
    })
}

/// Solves in 20 s (Table 3): ETQMPC 889 (Case I) and 768 (Case II); MPC 2000.
pub fn solves(case: u8, controller: &str) -> Option<u64> {
    match (case, controller) {
        (1, "etqmpc") => Some(889),
        (2, "etqmpc") => Some(768),
        (_, "mpc") => Some(2000),
        _ => None,
    }
}
