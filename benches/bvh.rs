//! BVH parsing throughput (MB/s) on the shared mocap files, and on the project's own clips. IDs end
//! with the input set (`parse_all_files/shared`, or `/assets` without `../shared`).
//!
//! Run with `cargo bench --bench bvh`. Each file is parsed from memory (no disk I/O in the timing):
//! `parse` is the text-to-raw stage, `import` the whole read (raw + validation, unit detection, T-pose
//! check, quaternion conversion).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use motion_core::io::bvh::{self, BvhOptions};

fn inputs() -> Vec<(String, String)> {
    let mut files = troupe::shared_bvh_files();
    let own = troupe::workspace_root().join("assets").join("clips");
    if let Ok(rd) = std::fs::read_dir(own) {
        let mut v: Vec<_> = rd
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
            .collect();
        v.sort();
        files.extend(v.into_iter().take(1));
    }
    assert!(!files.is_empty(), "no BVH file to measure");
    // A file that cannot be read fails the bench (it is not measured without it under the same ID).
    files
        .into_iter()
        .map(|p| {
            let text =
                std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            (name, text)
        })
        .collect()
}

fn bench_bvh(c: &mut Criterion) {
    let inputs = inputs();
    let total: usize = inputs.iter().map(|(_, t)| t.len()).sum();
    let mut group = c.benchmark_group("bvh");
    group.sample_size(10);
    group.throughput(Throughput::Bytes(total as u64));
    group.bench_function(troupe::bench_id("parse_all_files"), |b| {
        b.iter(|| {
            for (name, text) in &inputs {
                let raw = bvh::parse_raw(text, name).expect("shared files parse");
                std::hint::black_box(raw);
            }
        });
    });
    group.bench_function(troupe::bench_id("import_all_files"), |b| {
        b.iter(|| {
            for (name, text) in &inputs {
                let imp =
                    bvh::read_str(text, name, &BvhOptions::default()).expect("shared files import");
                std::hint::black_box(imp);
            }
        });
    });
    group.finish();
    // The largest single file, on its own.
    if let Some((name, text)) = inputs.iter().max_by_key(|(_, t)| t.len()) {
        let mut group = c.benchmark_group("bvh_largest");
        group.sample_size(10);
        group.throughput(Throughput::Bytes(text.len() as u64));
        group.bench_function(name.as_str(), |b| {
            b.iter(|| std::hint::black_box(bvh::parse_raw(text, name).expect("parses")));
        });
        group.finish();
    }
}

criterion_group!(benches, bench_bvh);
criterion_main!(benches);
