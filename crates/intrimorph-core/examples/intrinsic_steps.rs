//! A frame of `intrinsic` split into its steps (issue 26): the plan's time,
//! then per step the median over many frames at distinct t, and the whole
//! evaluation's median, all on the calling process's rayon pool
//! (`RAYON_NUM_THREADS`).
//!
//! Usage: `cargo run --release --example intrinsic_steps -- PREFIX [FRAMES [REFINE]]`
//! with `PREFIX.a.npy`, `PREFIX.b.npy` ((V, 3) float64) and
//! `PREFIX.faces.npy` ((F, 3) int64), as `benchmarks/bench_frame_steps.py`
//! writes them (it also runs this and keeps the table).

use intrimorph_core::interpolate::{IntrinsicPlan, Plan, VolumeTarget};
use intrimorph_core::{Interpolator, Mesh, MorphPair, Vec3};
use std::sync::Arc;
use std::time::Instant;

/// The little-endian array of an `.npy` file (C order) with its shape.
fn npy(path: &str) -> (Vec<usize>, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert_eq!(&bytes[..6], b"\x93NUMPY", "{path}: not an .npy file");
    let (length, start) = if bytes[6] == 1 {
        (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
    } else {
        let word = [bytes[8], bytes[9], bytes[10], bytes[11]];
        (u32::from_le_bytes(word) as usize, 12)
    };
    let header = std::str::from_utf8(&bytes[start..start + length]).expect("a text header");
    assert!(header.contains("'fortran_order': False"), "{path}: C order");
    let shape = header
        .split("'shape': (")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .expect("a shape");
    let shape = shape
        .split(',')
        .filter_map(|x| x.trim().parse().ok())
        .collect();
    (shape, bytes[start + length..].to_vec())
}

fn words(bytes: &[u8]) -> impl Iterator<Item = [u8; 8]> + '_ {
    bytes
        .chunks_exact(8)
        .map(|w| w.try_into().expect("eight bytes"))
}

fn positions(path: &str) -> Vec<Vec3> {
    let (shape, data) = npy(path);
    assert_eq!(shape[1], 3, "{path}: (V, 3)");
    let values: Vec<f64> = words(&data).map(f64::from_le_bytes).collect();
    values.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
}

/// The median and the least of `values` (the least is what a loaded
/// machine disturbs least).
/// This process's resident memory now and at its peak (VmRSS, VmHWM), in GB.
fn memory() -> String {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb * 1024.0 / 1e9)
    };
    format!(
        "{:.3} GB now, {:.3} GB peak",
        field("VmRSS:"),
        field("VmHWM:")
    )
}

/// The CPU time this process has used (user and system, all threads), in
/// seconds, from `/proc/self/stat` (clock ticks of 1/100 s); NaN elsewhere.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // The fields after the command's closing parenthesis; utime and stime
    // are the 14th and 15th of the whole line.
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or(vec![], |(_, rest)| rest.split_whitespace().collect());
    let ticks = |k: usize| fields.get(k).and_then(|f| f.parse::<f64>().ok());
    match (ticks(11), ticks(12)) {
        (Some(user), Some(system)) => (user + system) / 100.0,
        _ => f64::NAN,
    }
}

fn median_and_least(mut values: Vec<f64>) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    (values[values.len() / 2], values[0])
}

fn main() {
    let arguments: Vec<String> = std::env::args().collect();
    let prefix = arguments.get(1).expect("a file prefix");
    let frames: usize = arguments.get(2).map_or(41, |n| n.parse().expect("a count"));
    let refine: usize = arguments.get(3).map_or(0, |n| n.parse().expect("a count"));
    let (shape, data) = npy(&format!("{prefix}.faces.npy"));
    let face_vertices: Vec<i64> = words(&data).map(i64::from_le_bytes).collect();
    let offsets: Vec<i64> = (0..=shape[0] as i64).map(|f| shape[1] as i64 * f).collect();
    let (a, _) = Mesh::from_csr(
        positions(&format!("{prefix}.a.npy")),
        &offsets,
        &face_vertices,
    )
    .expect("a valid mesh");
    let b = Mesh::with_connectivity(
        a.connectivity().clone(),
        positions(&format!("{prefix}.b.npy")),
    )
    .expect("a valid second pose");
    let pair = MorphPair::new(Arc::new(a), Arc::new(b)).expect("a pair");
    let _ = (pair.a.face_normals(), pair.b.face_normals());
    eprintln!("inputs: {}", memory());
    let start = Instant::now();
    let plan = IntrinsicPlan::new(&pair, refine, VolumeTarget::Lerp);
    let plan_seconds = start.elapsed().as_secs_f64();
    eprintln!("plan: {}", memory());
    let mut scratch = plan.scratch();
    let mut out = vec![[0.0; 3]; pair.a.vertex_count()];
    plan.step_seconds(0.5, &mut scratch, &mut out);
    eprintln!("a frame: {}", memory());
    let times: Vec<f64> = (0..frames)
        .map(|k| (k as f64 + 0.5) / frames as f64)
        .collect();
    let mut steps: Vec<(&str, Vec<f64>)> = Vec::new();
    for &t in &times {
        for (k, (name, seconds)) in plan
            .step_seconds(t, &mut scratch, &mut out)
            .into_iter()
            .enumerate()
        {
            if steps.len() <= k {
                steps.push((name, Vec::new()));
            }
            steps[k].1.push(seconds);
        }
    }
    let mut workspace = plan.workspace();
    let cpu_start = cpu_seconds();
    let whole: Vec<f64> = times
        .iter()
        .map(|&t| {
            let start = Instant::now();
            plan.evaluate_with(t, &mut workspace, &mut out);
            start.elapsed().as_secs_f64()
        })
        .collect();
    let cpu_per_frame = (cpu_seconds() - cpu_start) / times.len() as f64;
    println!(
        "{} vertices, {} faces, {} threads: plan {:.3} s",
        pair.a.vertex_count(),
        pair.a.face_count(),
        rayon::current_num_threads(),
        plan_seconds
    );
    // The frames' bits, to tell a reorganisation that changes none from one
    // that changes rounding.
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for t in [0.25, 0.5, 0.75] {
        plan.evaluate_with(t, &mut workspace, &mut out);
        for x in out.iter().flatten() {
            hash = (hash ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    println!("frames' hash {hash:016x}");
    println!("{:>14} {:>9} {:>9}", "ms", "median", "least");
    let mut total = [0.0; 2];
    for (name, seconds) in &steps {
        let (median, least) = median_and_least(seconds.clone());
        total = [total[0] + median, total[1] + least];
        println!("{name:>14} {:>9.3} {:>9.3}", 1e3 * median, 1e3 * least);
    }
    println!(
        "{:>14} {:>9.3} {:>9.3}",
        "sum",
        1e3 * total[0],
        1e3 * total[1]
    );
    let (median, least) = median_and_least(whole);
    println!(
        "{:>14} {:>9.3} {:>9.3}",
        "evaluate",
        1e3 * median,
        1e3 * least
    );
    println!("CPU per frame: {:.3} ms", 1e3 * cpu_per_frame);
}
