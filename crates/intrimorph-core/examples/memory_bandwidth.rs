//! What a machine's memory allows a frame (issue 26, docs/large-meshes.md):
//! the read bandwidth of arrays from 2 MB (cache) to 1 GB (memory) on one
//! and two threads (each thread its own half), and the time of reading a
//! solve's rows at random (ascending runs, as a supernode's rows below are)
//! from a solution of 655 k rows of three and six columns.
//!
//! Usage: `cargo run --release --example memory_bandwidth`

use std::time::Instant;

/// The sum of `values`, in sixteen partial sums so that the additions do not
/// wait on each other and the loop is bound by the reads.
fn sum(values: &[f64]) -> f64 {
    let mut sums = [0.0f64; 16];
    for chunk in values.chunks_exact(16) {
        for (s, v) in sums.iter_mut().zip(chunk) {
            *s += v;
        }
    }
    sums.iter().sum()
}

/// The least and the median of `values`.
fn least_and_median(mut values: Vec<f64>) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    (values[0], values[values.len() / 2])
}

/// Read bandwidth in GB/s (best, median) of `bytes` split over `threads`.
fn bandwidth(bytes: usize, threads: usize, repeats: usize) -> (f64, f64) {
    let per_thread = bytes / 8 / threads;
    let arrays: Vec<Vec<f64>> = (0..threads)
        .map(|t| (0..per_thread).map(|i| (i + t) as f64 * 1e-9).collect())
        .collect();
    let mut seconds = Vec::with_capacity(repeats);
    let mut total = 0.0;
    for _ in 0..repeats {
        let start = Instant::now();
        total += std::thread::scope(|scope| {
            let sums: Vec<_> = arrays.iter().map(|a| scope.spawn(|| sum(a))).collect();
            sums.into_iter()
                .map(|s| s.join().expect("a sum"))
                .sum::<f64>()
        });
        seconds.push(start.elapsed().as_secs_f64());
    }
    // The sums are used, so that the reads are not optimised away.
    assert!(total.is_finite());
    let gigabytes = (per_thread * threads * 8) as f64 / 1e9;
    let (least, median) = least_and_median(seconds);
    (gigabytes / least, gigabytes / median)
}

/// The least time in ms of reading 3.6 M rows of `columns` values at random
/// from a solution of 655 k rows, in ascending runs of twelve rows.
fn random_rows(columns: usize) -> f64 {
    let rows = 655_000usize;
    let solution: Vec<f64> = (0..rows * columns).map(|i| i as f64 * 1e-9).collect();
    let mut state = 12345u64;
    let mut random = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut read = Vec::with_capacity(3_600_000);
    while read.len() < 3_600_000 {
        let mut row = (random() % rows as u64) as usize;
        for _ in 0..12 {
            row = (row + 1 + (random() % 2000) as usize) % rows;
            read.push(row as u32);
        }
    }
    let mut seconds = Vec::new();
    let mut total = [0.0f64; 6];
    for _ in 0..15 {
        let start = Instant::now();
        for &r in &read {
            let row = &solution[r as usize * columns..][..columns];
            for (t, v) in total.iter_mut().zip(row) {
                *t += v;
            }
        }
        seconds.push(start.elapsed().as_secs_f64());
    }
    assert!(total.iter().all(|t| t.is_finite()));
    1e3 * least_and_median(seconds).0
}

fn main() {
    println!(
        "{:>8} {:>8} {:>10} {:>10}",
        "MB", "threads", "best GB/s", "median"
    );
    for (megabytes, repeats) in [
        (1000, 9),
        (400, 15),
        (200, 21),
        (100, 31),
        (40, 51),
        (8, 201),
        (2, 801),
    ] {
        for threads in [1, 2] {
            let (best, median) = bandwidth(megabytes * 1_000_000, threads, repeats);
            println!("{megabytes:>8} {threads:>8} {best:>10.1} {median:>10.1}");
        }
    }
    for columns in [3, 6] {
        let ms = random_rows(columns);
        println!(
            "3.6 M random rows of {columns} columns (655 k rows, {} MB): {ms:.1} ms, {:.1} ns a row",
            655_000 * columns * 8 / 1_000_000,
            ms * 1e6 / 3.6e6
        );
    }
}
