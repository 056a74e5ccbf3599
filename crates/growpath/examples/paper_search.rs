//! The fast global search of the paper's example (section 5, 4 seed combinations), for profiling:
//!
//!     cargo build --release --example paper_search -p growpath
//!     valgrind --tool=callgrind target/release/examples/paper_search [fast|paper] [threads]
//!
//! Prints J_d, J_o and line searches per combination and the wall time.

use growpath::search::global_search::global_search;
use growpath::optimize::solution::{Method, OptimizerOptions};
use growpath::problem::{paper_example, paper_seed_candidates};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let method = match args.get(1).map(String::as_str) {
        None | Some("fast") => Method::Fast,
        Some("paper") => Method::Paper,
        Some(other) => panic!("method must be fast or paper, got {other}"),
    };
    let threads: usize = args.get(2).map(|t| t.parse().expect("threads")).unwrap_or(1);
    let problem = paper_example(20, 100);
    // Table 3: two seed candidates per obstacle; the combinations in the paper's order.
    let seeds = paper_seed_candidates();
    let combinations = vec![vec![0, 0], vec![1, 1], vec![0, 1], vec![1, 0]];
    let options = OptimizerOptions { method, ..OptimizerOptions::default() };
    let began = std::time::Instant::now();
    let result = global_search(&problem, &seeds, &combinations, &options, threads).expect("valid seeds");
    let wall = began.elapsed().as_secs_f64();
    for path in &result.paths {
        let s = &path.solution;
        let searches: Vec<(usize, growpath::optimize::bfgs::BfgsStatus)> = s.runs.iter().map(|r| (r.bfgs.history.len(), r.bfgs.status)).collect();
        let evaluations: usize = s.runs.iter().map(|r| r.bfgs.evaluations).sum();
        println!("{:?}: J_d = {:.15} J_o = {:.6e} line searches {:?} cost evaluations {} converged {}", path.combination, s.cost.dynamic, s.cost.obstacle, searches, evaluations, s.converged);
    }
    println!("{method:?} on {threads} thread(s): {wall:.3} s");
}
