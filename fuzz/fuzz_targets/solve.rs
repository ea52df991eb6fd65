//! Bytes → `troupe solve` problem → solution: never a panic; a solution that comes back has finite
//! points and increasing times, and serialises.
#![no_main]

use libfuzzer_sys::fuzz_target;
use motion_core::solver::solve_format::Problem;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(problem) = Problem::from_json(text, "fuzz.json") else {
        return;
    };
    let Ok(solution) = problem.solve("fuzz.json") else {
        return;
    };
    for path in &solution.paths {
        assert!(path.points.iter().flatten().all(|v| v.is_finite()));
        assert!(path.times.windows(2).all(|w| w[1] > w[0]), "times do not increase");
    }
    serde_json::to_string(&solution).expect("a solution serialises");
});
