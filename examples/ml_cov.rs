//! The coverage study (`validation::coverage_study`) of RUNS runs from seed
//! FIRST as JSON, to compare two builds: `cargo run --release --example
//! ml_cov -- [RUNS] [FIRST]`.
fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(81);
    let first: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(7000);
    let s = rlg_sfc::validation::coverage_study(&rlg_sfc::validation::study_specs(runs, first));
    println!("{}", serde_json::to_string(&s).unwrap());
}
